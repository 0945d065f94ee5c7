# SPDX-License-Identifier: GPL-3.0-or-later
"""addon/bvh_clip.py in plain Python (no Blender): the clip's armature-space pose (Clip.world(),
marey's FK of the pose-bone basis on the io_anim_bvh rest armature) against the BVH itself.

The oracle is BVH's definition evaluated with scipy: a joint's world transform is its parent's
times a translation by its offset (or its position channels) times the product of its rotation
channels in file order (scipy's intrinsic uppercase sequence, degrees); heads must be those
joint positions, scaled and turned by the axis conversion, and every bone's rotation must be the
joint's world rotation times the bone's rest rotation. (In Blender, tests/blender/
test_bvh_import.py compares the same pose with Blender's own importer.)
"""
import os
import pathlib

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import _marey
import bvh_clip

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
# float64 FK through ~20 bones of ~1e2 units: rounding ~1e-12 of the size
TOL = 1e-9


@pytest.fixture(scope="module")
def bvh_files():
    path = os.environ.get("MAREY_BVH_DIR") or os.path.join(os.path.dirname(ROOT), "shared", "data", "bvh")
    files = sorted(pathlib.Path(path).glob("*.bvh")) if os.path.isdir(path) else []
    if not files:
        pytest.skip(f"no BVH data at {path} (set MAREY_BVH_DIR or put ../shared/data/bvh beside the repo)")
    return files


def _bvh_world(bvh, frames):
    """Per frame: joint world positions (n x 3) and rotations (scipy), by BVH's definition."""
    n, nc = len(bvh.names), bvh.channel_count
    motion = np.asarray(bvh.motion).reshape(bvh.frames, nc)
    offsets = np.asarray(bvh.offsets).reshape(n, 3)
    out = []
    for f in frames:
        pos, rot, col = np.zeros((n, 3)), [None] * n, 0
        for j in range(n):
            chans = bvh.channels[j]
            vals = motion[f, col:col + len(chans)]
            col += len(chans)
            local = offsets[j].copy()
            for c, v in zip(chans, vals):
                if c.endswith("position"):
                    local["XYZ".index(c[0])] = v
            rc = [(c[0], v) for c, v in zip(chans, vals) if c.endswith("rotation")]
            r = Rotation.from_euler("".join(a for a, _ in rc), [v for _, v in rc], degrees=True) \
                if rc else Rotation.identity()
            p = bvh.parents[j]
            if p < 0:
                pos[j], rot[j] = local, r
            else:
                pos[j], rot[j] = pos[p] + rot[p].apply(local), rot[p] * r
        out.append((pos, rot))
    return out


@pytest.mark.parametrize("scale, forward, up", [(1.0, "-Z", "Y"), (0.01, "Y", "Z"), (2.5, "X", "-Y")])
def test_world_pose_is_the_bvh_motion(bvh_files, scale, forward, up):
    for path in bvh_files:
        clip = bvh_clip.load(str(path), scale=scale, axis_forward=forward, axis_up=up)
        bvh = _marey.read_bvh(str(path))
        n = clip.n_bones
        world = np.asarray(clip.world()).reshape(clip.n_frames, n, 4, 4)
        rest = np.asarray(clip.rest).reshape(n, 4, 4)
        axis = np.asarray(clip.axis)
        frames = sorted(set(range(0, clip.n_frames, max(1, clip.n_frames // 40))) | {clip.n_frames - 1})
        size = np.ptp(np.asarray(clip.heads).reshape(n, 3), axis=0).max()
        for f, (pos, rots) in zip(frames, _bvh_world(bvh, frames)):
            heads = world[f, :, :3, 3]
            assert np.abs(heads - scale * pos @ axis.T).max() <= TOL * size, (path.name, f)
            for j in range(n):
                # rest rotation R0 in armature space; the joint's rotation W acts in the file's
                # frame: the bone's pose rotation is A W A^-1 R0
                want = axis @ rots[j].as_matrix() @ axis.T @ rest[j, :3, :3]
                assert np.abs(world[f, j, :3, :3] - want).max() <= TOL, (path.name, f, clip.names[j])


def test_rest_is_blenders_bone_matrix_of_head_tail_roll(bvh_files):
    """rest, heads, tails, rolls and lengths describe the same bones: each rest matrix is
    bone_matrix(tail - head normalized, roll) at the head (what Blender's edit bones make of
    head, tail and roll), orthonormal, and the length is |tail - head|."""
    for path in bvh_files:
        clip = bvh_clip.load(str(path))
        for j in range(clip.n_bones):
            h = np.asarray(clip.heads[3 * j:3 * j + 3])
            t = np.asarray(clip.tails[3 * j:3 * j + 3])
            m = np.asarray(clip.rest[16 * j:16 * j + 16]).reshape(4, 4)
            d = t - h
            assert abs(np.linalg.norm(d) - clip.lengths[j]) < 1e-12 * max(1.0, clip.lengths[j])
            want = np.asarray(bvh_clip.bone_matrix(tuple(d / np.linalg.norm(d)), clip.rolls[j]))
            assert np.abs(m[:3, :3] - want).max() < 1e-12
            assert np.abs(m[:3, :3] @ m[:3, :3].T - np.eye(3)).max() < 1e-12
            assert np.abs(m[:3, 3] - h).max() == 0.0


def test_bone_matrix_is_the_smallest_turn_from_y():
    rng = np.random.default_rng(7)
    # random directions, and directions near -Y (Blender's series branch: 1 + y < 6.1e-3)
    near = [np.array([rng.uniform(-0.1, 0.1), -1.0, rng.uniform(-0.1, 0.1)]) for _ in range(50)]
    for v in [rng.normal(size=3) for _ in range(200)] + near:
        v /= np.linalg.norm(v)
        m = np.asarray(bvh_clip.bone_matrix(tuple(v)))
        assert np.abs(m[:, 1] - v).max() < 1e-12  # Y column is the bone's direction
        # the smallest rotation taking Y to v: about Y x v by the angle between them (scipy)
        axis = np.cross([0.0, 1.0, 0.0], v)
        r = Rotation.from_rotvec(axis / np.linalg.norm(axis) * np.arccos(np.clip(v[1], -1, 1)))
        assert np.abs(r.as_matrix() - m).max() < 1e-9
    # straight down: Blender's half turn about Z
    assert np.allclose(bvh_clip.bone_matrix((0.0, -1.0, 0.0)), np.diag([-1.0, -1.0, 1.0]))


def test_no_frames_and_channel_tracks():
    text = (b"HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation "
            b"Xrotation Yrotation\nJOINT b\n{\nOFFSET 0 2 0\nCHANNELS 1 Xrotation\nEnd Site\n{\n"
            b"OFFSET 0 1 0\n}\n}\n}\nMOTION\nFrames: 0\nFrame Time: 0.5\n")
    clip = bvh_clip.load(text)
    assert clip.n_frames == 0 and len(clip.basis) == 0 and len(clip.world()) == 0
    assert clip.fps == 2.0 and clip.names == ("a", "b") and clip.parents == (-1, 0)
    assert clip.has_location == (True, False) and clip.has_rotation == (True, True)
    assert clip.euler_orders == ("YXZ", "YZX")  # b: missing axes (zero angles) first
    moving = bvh_clip.load(text.replace(b"Frames: 0\nFrame Time: 0.5\n",
                                        b"Frames: 2\nFrame Time: 0.5\n1 2 3 0 0 90 10\n1 2 3 0 0 -90 20\n"),
                           rotate_mode="NATIVE")
    assert moving.rotation_modes == ("ZXY", "XZY")
    q = moving.quaternions(0)
    assert len(q) == 8 and sum(a * b for a, b in zip(q[:4], q[4:])) > -1.0
    e = moving.rotations(1)
    assert len(e) == 6
    assert np.allclose(Rotation.from_euler("xyz", e[3:]).as_matrix(),
                       Rotation.from_quat(np.r_[moving.quaternions(1)[5:8], moving.quaternions(1)[4]]).as_matrix())
    assert list(moving.locations(1)) == [0.0] * 6


@pytest.mark.parametrize("kwargs, message", [
    ({"scale": 0}, "scale must be"), ({"scale": float("nan")}, "scale must be"),
    ({"rotate_mode": "XYZW"}, "rotate_mode must be"), ({"axis_forward": "W"}, "axis_forward and axis_up must be among"),
    ({"axis_forward": "Z", "axis_up": "-Z"}, "axis_forward and axis_up must be different axes"),
])
def test_bad_options_are_value_errors(kwargs, message):
    with pytest.raises(ValueError, match=r"^bvh_clip.load\(\): " + message):
        bvh_clip.load(b"HIERARCHY\n", **kwargs)


def test_a_malformed_file_is_read_bvhs_value_error():
    with pytest.raises(ValueError, match=r"^read_bvh\(\): line 2: "):
        bvh_clip.load(b"HIERARCHY\nROOT\n")
