# SPDX-License-Identifier: GPL-3.0-or-later
"""_marey.bvh_basis (csrc/bvh_pose.c): a BVH motion as pose-bone bases, against scipy.

The oracle: scipy's intrinsic Euler sequence (uppercase letters, in the file's channel order,
degrees=True) is exactly BVH's meaning of a joint's rotation channels; the basis must be
rest^-1 R rest as rotations and rest^-1 (scale (position - offset)) as location. Plus sign
continuity over the frames and the argument errors.
"""
import math
import random
from array import array

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import _marey

CH = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
# float64 rounding of a few products of unit quaternions and degree conversions
TOL = 1e-12


def _random_layout(rng, joints):
    channels = []
    for _ in range(joints):
        rot = rng.sample(CH[3:], rng.choice((0, 1, 2, 3, 3, 3)))
        pos = rng.sample(CH[:3], rng.choice((0, 0, 3)))
        chans = pos + rot
        rng.shuffle(chans)
        channels.append(tuple(chans))
    return channels


def _unit_quats(rng, n):
    q = np.array([[rng.gauss(0, 1) for _ in range(4)] for _ in range(n)])
    return q / np.linalg.norm(q, axis=1, keepdims=True)


@pytest.mark.parametrize("seed", range(8))
def test_basis_matches_scipy_intrinsic_euler(seed):
    rng = random.Random(seed)
    joints, frames, scale = rng.randint(1, 6), rng.randint(1, 7), rng.uniform(0.01, 3)
    channels = _random_layout(rng, joints)
    width = sum(map(len, channels))
    offsets = array("d", [rng.uniform(-10, 10) for _ in range(3 * joints)])
    motion = array("d", [rng.uniform(-400, 400) for _ in range(frames * width)])
    rest = _unit_quats(rng, joints)
    out = np.asarray(_marey.bvh_basis(channels, offsets, motion, frames,
                                      array("d", rest.ravel()), scale=scale)).reshape(frames, joints, 10)
    m = np.asarray(motion).reshape(frames, width)
    for f in range(frames):
        col = 0
        for j, chans in enumerate(channels):
            vals = m[f, col:col + len(chans)]
            col += len(chans)
            rot = [(c[0], v) for c, v in zip(chans, vals) if c.endswith("rotation")]
            r = (Rotation.from_euler("".join(a for a, _ in rot), [v for _, v in rot], degrees=True)
                 if rot else Rotation.identity())
            pos = np.array(offsets[3 * j:3 * j + 3])
            for c, v in zip(chans, vals):
                if c.endswith("position"):
                    pos["XYZ".index(c[0])] = v
            q = Rotation.from_quat(np.r_[rest[j, 1:], rest[j, 0]])
            want_rot = (q.inv() * r * q).as_matrix()
            got = out[f, j]
            got_rot = Rotation.from_quat(np.r_[got[4:7], got[3]]).as_matrix()
            assert np.abs(got_rot - want_rot).max() < TOL
            want_loc = q.inv().apply(scale * (pos - np.array(offsets[3 * j:3 * j + 3])))
            assert np.abs(got[:3] - want_loc).max() < TOL * 1e3 * scale  # |loc| up to ~1e3
            assert list(got[7:]) == [1.0, 1.0, 1.0]
            assert abs(np.linalg.norm(got[3:7]) - 1) < TOL


def test_basis_is_sign_continuous_through_a_full_turn():
    # Z rotation from 0 to 720 degrees in 10-degree steps: the plain quaternion of 190 degrees
    # has w < 0 relative to 180's choice; each frame must stay on the previous frame's side.
    frames = 73
    motion = array("d", [10.0 * f for f in range(frames)])
    out = _marey.bvh_basis((("Zrotation",),), array("d", [0, 0, 0]), motion, frames,
                           array("d", [1, 0, 0, 0]))
    q = np.asarray(out).reshape(frames, 10)[:, 3:7]
    dots = np.einsum("ij,ij->i", q[1:], q[:-1])
    assert (dots > 0).all()
    # and it is the rotation: at 720 degrees the quaternion is the negated identity's opposite
    assert np.allclose(q[-1], [1, 0, 0, 0], atol=1e-12) or np.allclose(q[-1], [-1, 0, 0, 0], atol=1e-12)
    assert np.allclose(q[18], [math.cos(math.radians(90)), 0, 0, math.sin(math.radians(90))], atol=1e-12)


def test_no_frames_and_no_channels():
    assert len(_marey.bvh_basis(((), ()), array("d", [0] * 6), array("d"), 0, array("d", [1, 0, 0, 0] * 2))) == 0
    out = _marey.bvh_basis(((), ()), array("d", [0] * 6), array("d"), 3, array("d", [1, 0, 0, 0] * 2))
    assert list(out) == [0, 0, 0, 1, 0, 0, 0, 1, 1, 1] * 6


@pytest.mark.parametrize("args, message", [
    (((("Xrotation",),), [0, 0, 0], [1.0, 2.0], 1, [1, 0, 0, 0]), "motion must hold"),
    (((("Wrotation",),), [0, 0, 0], [1.0], 1, [1, 0, 0, 0]), "must be one of"),
    (((("Xrotation",),), [0, 0, 0] * 2, [1.0], 1, [1, 0, 0, 0]), "offsets and rest"),
    (((("Xrotation",),), [0, 0, 0], [1.0], 1, [2, 0, 0, 0]), "rest"),
    (((("Xrotation",),), [0, 0, 0], [math.nan], 1, [1, 0, 0, 0]), "motion"),
    (((("Xrotation",),), [0, 0, 0], [1.0], -1, [1, 0, 0, 0]), "frames must be"),
])
def test_bad_arguments_are_value_errors_naming_the_function(args, message):
    channels, offsets, motion, frames, rest = args
    with pytest.raises(ValueError, match=r"^bvh_basis\(\): .*" + message):
        _marey.bvh_basis(channels, array("d", offsets), array("d", motion), frames, array("d", rest))


def test_scale_must_be_positive_and_out_is_untouched_on_error():
    out = array("d", [7.0] * 10)
    with pytest.raises(ValueError, match="scale"):
        _marey.bvh_basis((("Xrotation",),), array("d", [0, 0, 0]), array("d", [1.0]), 1,
                         array("d", [1, 0, 0, 0]), scale=0.0, out=out)
    assert list(out) == [7.0] * 10


def test_on_a_shared_file_against_read_bvh(tmp_path):
    # A small file through read_bvh: the two functions agree on the layout they share.
    text = ("HIERARCHY\nROOT a\n{\nOFFSET 1 2 3\nCHANNELS 6 Xposition Yposition Zposition "
            "Zrotation Xrotation Yrotation\nJOINT b\n{\nOFFSET 0 5 0\nCHANNELS 3 Yrotation "
            "Xrotation Zrotation\nEnd Site\n{\nOFFSET 0 1 0\n}\n}\n}\nMOTION\nFrames: 2\n"
            "Frame Time: 0.5\n4 5 6 10 20 30 40 50 60\n1 2 3 0 0 0 90 0 0\n")
    bvh = _marey.read_bvh(text.encode())
    out = np.asarray(_marey.bvh_basis(bvh.channels, bvh.offsets, bvh.motion, bvh.frames,
                                      array("d", [1, 0, 0, 0] * 2), scale=2.0)).reshape(2, 2, 10)
    assert np.allclose(out[0, 0, :3], [2 * 3, 2 * 3, 2 * 3]) and np.allclose(out[1, 0, :3], 0)
    want = Rotation.from_euler("YXZ", [40, 50, 60], degrees=True).as_quat()
    got = out[0, 1, 3:7]
    assert min(np.abs(np.r_[want[3], want[:3]] - got).max(), np.abs(np.r_[want[3], want[:3]] + got).max()) < TOL
