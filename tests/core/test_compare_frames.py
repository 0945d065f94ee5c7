# SPDX-License-Identifier: GPL-3.0-or-later
"""_marey.compare_frames (compare_ik's per-frame tip errors and angles) against scipy, and its
errors.

Oracle: scipy's Rotation builds the bone matrices (random rotations, scales, translations) and
measures the angle between two rotations (magnitude of a^-1 b); tips come from numpy's matrix
product with (0, length, 0, 1).
"""
from array import array

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import _marey

# Float64 arithmetic on O(1) numbers through two different routes (Shepperd + atan2 here,
# scipy's own conversion there): a few hundred ulps at most.
TOL = 1e-12


def _matrices(rng, count, scale=True):
    """count random bone matrices (count x 4 x 4, row-major) and their rotations."""
    rot = Rotation.random(count, random_state=rng)
    m = np.zeros((count, 4, 4))
    s = rng.uniform(0.5, 2.0, (count, 3)) if scale else np.ones((count, 3))
    m[:, :3, :3] = rot.as_matrix() * s[:, None, :]  # R diag(s): scales the columns
    m[:, :3, 3] = rng.uniform(-2, 2, (count, 3))
    m[:, 3, 3] = 1.0
    return m, rot


def _case(seed, frames=5, bones_a=4, bones_b=6, goals=2):
    rng = np.random.default_rng(seed)
    ma, ra = _matrices(rng, frames * bones_a)
    mb, rb = _matrices(rng, frames * bones_b)
    targets = rng.uniform(-3, 3, (frames, goals, 10))
    tips_a, tips_b = [3, 1], [0, 5]
    lengths = [0.7, 1.3]
    rot_a, rot_b = [0, 2, 3], [4, 1, 0]
    return dict(frames=frames, ma=ma.reshape(frames, bones_a, 4, 4), mb=mb.reshape(frames, bones_b, 4, 4),
                ra=ra, rb=rb, targets=targets, tips_a=tips_a, tips_b=tips_b, lengths=lengths,
                rot_a=rot_a, rot_b=rot_b, bones_a=bones_a, bones_b=bones_b)


def _expected(c):
    err_a, err_b, ang = [], [], []
    for k in range(c["frames"]):
        ea = eb = an = 0.0
        for g, (ta, tb, L) in enumerate(zip(c["tips_a"], c["tips_b"], c["lengths"])):
            t = c["targets"][k, g, :3]
            ea = max(ea, np.linalg.norm((c["ma"][k, ta] @ [0, L, 0, 1])[:3] - t))
            eb = max(eb, np.linalg.norm((c["mb"][k, tb] @ [0, L, 0, 1])[:3] - t))
        for a, b in zip(c["rot_a"], c["rot_b"]):
            qa = c["ra"][k * c["bones_a"] + a]
            qb = c["rb"][k * c["bones_b"] + b]
            an = max(an, (qa.inv() * qb).magnitude())
        err_a.append(ea)
        err_b.append(eb)
        ang.append(an)
    return err_a, err_b, ang


def _call(c, column_major_b=False, **kw):
    mb = c["mb"].transpose(0, 1, 3, 2) if column_major_b else c["mb"]
    return _marey.compare_frames(
        c["frames"], np.ascontiguousarray(c["ma"]), np.ascontiguousarray(mb),
        np.ascontiguousarray(c["targets"]), c["tips_a"], c["tips_b"], c["lengths"],
        c["rot_a"], c["rot_b"], layout_b="column" if column_major_b else "row", **kw)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("column_major_b", [False, True])
def test_compare_frames_matches_scipy(seed, column_major_b):
    c = _case(seed)
    got = _call(c, column_major_b)
    want = _expected(c)
    for g, w in zip(got, want):
        assert isinstance(g, array) and len(g) == c["frames"]
        assert max(abs(x - y) for x, y in zip(g, w)) <= TOL
    assert min(want[2]) > 0.1  # random rotations: the angles are not trivially 0


def test_compare_frames_without_rotations_gives_zero_angles():
    c = _case(7)
    c["rot_a"], c["rot_b"] = [], []
    ea, eb, an = _call(c)
    assert list(an) == [0.0] * c["frames"] and min(ea) > 0.0


@pytest.mark.parametrize("change,message", [
    (dict(tips_b=[0, 6]), "index beyond"),
    (dict(rot_a=[0, 2, 4]), "index beyond"),
    (dict(lengths=[0.7, -1.0]), "negative"),
    (dict(tips_b=[0]), "tips_b must have 2 items"),
    (dict(lengths=[1.0]), "tip_lengths must have 2 items"),
    (dict(rot_b=[4, 1]), "rotations_b must have 3 items"),
    (dict(tips_a=[-1, 0]), r"tips_a\[0\] is negative"),
])
def test_compare_frames_refuses_bad_indices_and_counts(change, message):
    c = _case(1)
    c.update(change)
    with pytest.raises(ValueError, match=r"^compare_frames\(\): .*" + message):
        _call(c)


def test_compare_frames_names_the_frame_of_a_nan_or_a_sheared_matrix():
    c = _case(2)
    c["targets"][3, 1, 2] = np.nan
    with pytest.raises(ValueError, match=r"^compare_frames\(\): .*element 3 of the frames"):
        _call(c)
    c = _case(2)
    c["ma"][2, 0, 0, 1] += 0.5  # shear the rotation of a compared bone of frame 2
    with pytest.raises(ValueError, match=r"^compare_frames\(\): .*element 2 of the frames"):
        _call(c)


def test_compare_frames_refuses_buffers_that_do_not_fit():
    c = _case(3)
    with pytest.raises(ValueError, match=r"^compare_frames\(\): pose_a holds .* not a multiple"):
        _marey.compare_frames(c["frames"], array('d', [0.0] * 16 * 7), np.ascontiguousarray(c["mb"]),
                              np.ascontiguousarray(c["targets"]), c["tips_a"], c["tips_b"],
                              c["lengths"])
    with pytest.raises(ValueError, match=r"^compare_frames\(\): targets must hold"):
        _marey.compare_frames(c["frames"], np.ascontiguousarray(c["ma"]), np.ascontiguousarray(c["mb"]),
                              array('d', [0.0] * 10), c["tips_a"], c["tips_b"], c["lengths"])
    with pytest.raises(TypeError, match=r"^compare_frames\(\): pose_a must be"):
        _marey.compare_frames(1, [0.0] * 16, array('d'), array('d'), [], [], [])
    with pytest.raises(ValueError, match=r"^compare_frames\(\): unknown layout_b 'rows'"):
        _marey.compare_frames(0, array('d'), array('d'), array('d'), [], [], [], layout_b="rows")
    with pytest.raises(ValueError, match=r"^compare_frames\(\): frames"):
        _marey.compare_frames(2 ** 80, array('d'), array('d'), array('d'), [], [], [])


def test_compare_frames_index_callbacks_cannot_resize_a_buffer_under_it():
    """An index whose __index__ empties the pose buffer: the buffers are taken after every index
    is parsed, so the call sees the emptied buffer and refuses it (no read past its end)."""
    c = _case(4)
    pose_a = array('d', np.ascontiguousarray(c["ma"]).ravel())

    class Shrinking:
        def __index__(self):
            del pose_a[:]
            return 0

    with pytest.raises(ValueError, match=r"^compare_frames\(\): "):
        _marey.compare_frames(c["frames"], pose_a, np.ascontiguousarray(c["mb"]),
                              np.ascontiguousarray(c["targets"]), [Shrinking(), 1], c["tips_b"],
                              c["lengths"])
