# SPDX-License-Identifier: GPL-3.0-or-later
"""Skeleton FK and Jacobians against independent references.

FK: the numpy model of Blender's evaluation in test_skeleton_oracle.py (itself checked against
Blender 3.4 in test_skeleton_blender.py), on random trees, for every flag and inherit-scale mode.
Jacobians: central finite differences of the oracle's FK under the DOF perturbations skeleton.h
defines (applied in numpy, not through the solver).
"""
import itertools

import numpy as np
import pytest
from hypothesis import given, strategies as st

import _marey
import skeleton_oracle as O

# FK is computed in double both here and in C, along the same formula, but not with the same
# operation order (C composes 4x4 products its own way): agreement to a few hundred ulps of the
# matrices' magnitude (~10 for random trees of 12 bones) is the expected rounding, 1e-11 absolute.
FK_ATOL = 1e-11
# Central differences with step H have truncation error ~H^2 * |third derivative| (~1e-12 for
# these sizes) and rounding ~eps * |p| / H (~1e-10): 1e-7 absolute separates a right Jacobian
# from a wrong one (a wrong column is off by O(1)) with a wide margin.
FD_H = 1e-6
FD_ATOL = 1e-7

MODES = O.INHERIT_NAMES


def build(parents, rest, lengths, connected, inherit_rot, modes, local_loc):
    return _marey.Skeleton(parents, np.ascontiguousarray(rest).ravel(), list(lengths),
                           connected=connected, inherit_rotation=inherit_rot,
                           inherit_scale=[MODES[m] for m in modes], local_location=local_loc)


def random_flags(rng, n):
    connected = [bool(rng.random() < 0.3) for _ in range(n)]
    inherit_rot = [bool(rng.random() < 0.7) for _ in range(n)]
    local_loc = [bool(rng.random() < 0.7) for _ in range(n)]
    modes = [int(rng.integers(0, 6)) for _ in range(n)]
    return connected, inherit_rot, modes, local_loc


def oracle_fk(parents, rest, pose, connected, inherit_rot, modes, local_loc):
    return O.fk(parents, rest, pose, connected, inherit_rot, modes, local_loc)


# --- FK -----------------------------------------------------------------------------------

@pytest.mark.parametrize("mode", range(6), ids=MODES)
@pytest.mark.parametrize("connected,inherit_rot,local_loc",
                         list(itertools.product([False, True], repeat=3)),
                         ids=lambda v: str(int(v)))
def test_fk_matches_blender_model_for_every_flag_and_mode(mode, connected, inherit_rot,
                                                          local_loc):
    # Every bone of a random tree gets the same flags, so each combination is exercised at every
    # depth, with random non-uniform (and some negative) scales on every ancestor.
    rng = np.random.default_rng(1000 + mode * 8 + connected * 4 + inherit_rot * 2 + local_loc)
    n = 9
    parents, rest, lengths = O.random_tree(rng, n)
    flags = ([connected] * n, [inherit_rot] * n, [mode] * n, [local_loc] * n)
    sk = build(parents, rest, lengths, *flags)
    for _ in range(3):
        pose = O.random_pose(rng, n)
        got = np.asarray(sk.fk(pose.ravel())).reshape(n, 4, 4)
        want = oracle_fk(parents, rest, pose, *flags)
        np.testing.assert_allclose(got, want, rtol=0, atol=FK_ATOL)


def test_fk_matches_blender_model_on_random_mixed_trees():
    rng = np.random.default_rng(7)
    for trial in range(40):
        n = int(rng.integers(1, 16))
        parents, rest, lengths = O.random_tree(rng, n)
        flags = random_flags(rng, n)
        sk = build(parents, rest, lengths, *flags)
        pose = O.random_pose(rng, n)
        got = np.asarray(sk.fk(pose.ravel())).reshape(n, 4, 4)
        want = oracle_fk(parents, rest, pose, *flags)
        np.testing.assert_allclose(got, want, rtol=0, atol=FK_ATOL, err_msg=f"trial {trial}")


def test_heads_and_tails_are_the_pose_matrix_origin_and_y_axis_times_length():
    rng = np.random.default_rng(3)
    n = 10
    parents, rest, lengths = O.random_tree(rng, n)
    flags = random_flags(rng, n)
    sk = build(parents, rest, lengths, *flags)
    pose = O.random_pose(rng, n)
    m = oracle_fk(parents, rest, pose, *flags)
    heads = np.asarray(sk.heads(pose.ravel())).reshape(n, 3)
    tails = np.asarray(sk.tails(pose.ravel())).reshape(n, 3)
    np.testing.assert_allclose(heads, m[:, :3, 3], atol=FK_ATOL)
    np.testing.assert_allclose(tails, O.tails(m, lengths), atol=FK_ATOL)


def test_fk_normalizes_quaternions_like_blender():
    # Blender normalizes the stored quaternion before use; a quaternion off unit by 1e-6 (what
    # float storage gives) must give the same matrices as its normalized self.
    rng = np.random.default_rng(11)
    n = 5
    parents, rest, lengths = O.random_tree(rng, n)
    sk = _marey.Skeleton(parents, rest.ravel(), lengths)
    pose = O.random_pose(rng, n)
    scaled = pose.copy()
    scaled[:, 3:7] *= 1 + 1e-6
    np.testing.assert_allclose(np.asarray(sk.fk(scaled.ravel())),
                               np.asarray(sk.fk(pose.ravel())), atol=1e-14)


def test_fk_batch_equals_fk_of_each_pose_bit_for_bit():
    rng = np.random.default_rng(5)
    n = 12
    parents, rest, lengths = O.random_tree(rng, n)
    flags = random_flags(rng, n)
    sk = build(parents, rest, lengths, *flags)
    poses = np.stack([O.random_pose(rng, n) for _ in range(20)])
    batch = np.asarray(sk.fk_batch(poses.ravel())).reshape(20, n * 16)
    for k in range(20):
        assert np.array_equal(batch[k], np.asarray(sk.fk(poses[k].ravel())))


@given(st.integers(min_value=1, max_value=20), st.integers(min_value=0, max_value=2**32 - 1))
def test_fk_matches_model_on_hypothesis_trees(n, seed):
    rng = np.random.default_rng(seed)
    parents, rest, lengths = O.random_tree(rng, n, chain=bool(seed % 2))
    flags = random_flags(rng, n)
    sk = build(parents, rest, lengths, *flags)
    pose = O.random_pose(rng, n)
    got = np.asarray(sk.fk(pose.ravel())).reshape(n, 4, 4)
    np.testing.assert_allclose(got, oracle_fk(parents, rest, pose, *flags), atol=FK_ATOL)


# --- Jacobians ----------------------------------------------------------------------------

def setup_joints(sk, rng, n, kinds, connected):
    """Random joints (kinds drawn from `kinds`) on every bone; returns {bone: joint axis}.
    Connected bones cannot be prismatic (Blender ignores their location): revolute instead."""
    axes = {}
    for b in range(n):
        kind = kinds[int(rng.integers(0, len(kinds)))]
        if kind == "prismatic" and connected[b]:
            kind = "revolute"
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        if kind == "spherical":
            lock = tuple(bool(rng.random() < 0.2) for _ in range(3))
            sk.set_joint(b, "spherical", lock=lock)
        elif kind == "fixed":
            sk.set_joint(b, "fixed")
        else:
            sk.set_joint(b, kind, axis=tuple(axis))
        axes[b] = axis
    return axes


def fd_jacobian(parents, rest, lengths, flags, pose, effectors, dofs, axes, tail, orientation):
    modes = flags[2]
    rows = 6 if orientation else 3
    J = np.zeros((rows * len(effectors), len(dofs)))
    for c, dof in enumerate(dofs):
        ms = []
        for h in (FD_H, -FD_H):
            p = O.perturb(pose, dof, h, parents, modes, axes.get(dof[0]))
            ms.append(oracle_fk(parents, rest, p, *flags))
        for e, b in enumerate(effectors):
            pts = [m[b][:3, 3] + (m[b][:3, 1] * lengths[b] if tail else 0) for m in ms]
            J[rows * e:rows * e + 3, c] = (pts[0] - pts[1]) / (2 * FD_H)
            if orientation:
                r = [m[b][:3, :3] / np.linalg.norm(m[b][:3, :3], axis=0) for m in ms]
                J[rows * e + 3:rows * e + 6, c] = O.rotation_log(r[0] @ r[1].T) / (2 * FD_H)
    return J


def uniform_positive_scales(pose, rng):
    """Each bone's scale made uniform and positive (s, s, s), s in [0.5, 1.8]."""
    pose = pose.copy()
    pose[:, 7:10] = rng.uniform(0.5, 1.8, size=(len(pose), 1))
    return pose


def check_position_jacobian(rng, kinds, tail, trials, scales, flags_fn):
    for trial in range(trials):
        n = int(rng.integers(2, 10))
        parents, rest, lengths = O.random_tree(rng, n)
        flags = flags_fn(rng, n)
        sk = build(parents, rest, lengths, *flags)
        axes = setup_joints(sk, rng, n, kinds, flags[0])
        dofs = sk.dofs()
        if not dofs:
            continue
        pose = scales(O.random_pose(rng, n), rng)
        effectors = sorted(set(int(x) for x in rng.integers(0, n, size=3)))
        got = np.asarray(sk.jacobian(pose.ravel(), effectors, tail=tail)).reshape(
            3 * len(effectors), len(dofs))
        want = fd_jacobian(parents, rest, lengths, flags, pose, effectors, dofs, axes, tail,
                           False)
        np.testing.assert_allclose(got, want, rtol=0, atol=FD_ATOL,
                                   err_msg=f"trial {trial} dofs {dofs} flags {flags}")


KINDS = [("spherical",), ("revolute",), ("prismatic", "revolute"),
         ("spherical", "revolute", "prismatic", "fixed")]
KIND_IDS = ["spherical", "revolute", "prismatic", "mixed"]


@pytest.mark.parametrize("kinds", KINDS, ids=KIND_IDS)
@pytest.mark.parametrize("tail", [True, False], ids=["tail", "head"])
def test_position_jacobian_matches_finite_differences_for_every_flag_and_mode(kinds, tail):
    # Random flags and inherit-scale modes; each bone's scale uniform and positive, so every
    # bone's frame is a similarity and the rotations are rigid (skeleton.h's exact case).
    rng = np.random.default_rng(len(kinds) * 10 + len(kinds[-1]) + 2 * tail)
    check_position_jacobian(rng, kinds, tail, 8, uniform_positive_scales, random_flags)


def full_inheritance(rng, n):
    connected, _, _, local_loc = random_flags(rng, n)
    return connected, [True] * n, [O.FULL] * n, local_loc


@pytest.mark.parametrize("kinds", KINDS, ids=KIND_IDS)
def test_position_jacobian_matches_finite_differences_under_nonuniform_scale(kinds):
    # Non-uniform and negative scales on every bone, every bone inheriting rotation and scale
    # fully: the exact linear field of skeleton.h.
    rng = np.random.default_rng(300 + len(kinds))
    check_position_jacobian(rng, kinds, True, 8, lambda p, r: p, full_inheritance)


@pytest.mark.parametrize("kinds", KINDS, ids=KIND_IDS)
def test_position_jacobian_matches_finite_differences_under_nonuniform_scale_and_any_mode(kinds):
    # Non-uniform (and negative) scales with hinge bones and every inherit-scale mode: the
    # children's frames are then non-linear functions of the parent's (orthogonalized,
    # normalized), and the Jacobian must follow them exactly to first order.
    rng = np.random.default_rng(500 + len(kinds))
    check_position_jacobian(rng, kinds, True, 12, lambda p, r: p, random_flags)


def test_position_jacobian_matches_finite_differences_under_negative_uniform_scale():
    # A negative uniform scale is a reflection: rotation columns must keep their sign.
    def negative_uniform(pose, rng):
        pose = pose.copy()
        pose[:, 7:10] = -rng.uniform(0.5, 1.8, size=(len(pose), 1))
        return pose
    rng = np.random.default_rng(6)
    check_position_jacobian(rng, ("revolute",), True, 40, negative_uniform, random_flags)


@pytest.mark.parametrize("kinds", [("spherical",), ("revolute", "prismatic")],
                         ids=["spherical", "revolute+prismatic"])
def test_orientation_jacobian_matches_finite_differences(kinds):
    # Orientation rows are angular velocities of the bone's rotation: defined when the bone's
    # frame is a rotation, so unit scales here (locations random).
    rng = np.random.default_rng(42 + len(kinds))
    for trial in range(6):
        n = int(rng.integers(2, 9))
        parents, rest, lengths = O.random_tree(rng, n)
        connected, inherit_rot, _, local_loc = random_flags(rng, n)
        flags = (connected, inherit_rot, [O.FULL] * n, local_loc)
        sk = build(parents, rest, lengths, *flags)
        axes = setup_joints(sk, rng, n, kinds, connected)
        dofs = sk.dofs()
        pose = O.random_pose(rng, n, scale=False)
        effectors = [n - 1, int(rng.integers(0, n))]
        got = np.asarray(sk.jacobian(pose.ravel(), effectors, orientation=True)).reshape(
            6 * len(effectors), len(dofs))
        want = fd_jacobian(parents, rest, lengths, flags, pose, effectors, dofs, axes, True, True)
        np.testing.assert_allclose(got, want, rtol=0, atol=FD_ATOL, err_msg=f"trial {trial}")


def test_stretch_jacobian_matches_finite_differences():
    rng = np.random.default_rng(99)
    for trial in range(5):
        n = int(rng.integers(2, 8))
        parents, rest, lengths = O.random_tree(rng, n, chain=True)
        connected = [False] * n
        modes = [int(rng.integers(0, 6)) for _ in range(n)]
        flags = (connected, [True] * n, modes, [True] * n)
        sk = build(parents, rest, lengths, *flags)
        for b in range(n):
            sk.set_joint(b, "spherical", stretch=float(rng.uniform(0.1, 1.0)))
        dofs = sk.dofs()
        assert sum(1 for d in dofs if d[1] == "stretch") == n
        pose = O.random_pose(rng, n, scale=False)
        got = np.asarray(sk.jacobian(pose.ravel(), [n - 1])).reshape(3, len(dofs))
        want = fd_jacobian(parents, rest, lengths, flags, pose, [n - 1], dofs, {}, True, False)
        np.testing.assert_allclose(got, want, rtol=0, atol=FD_ATOL,
                                   err_msg=f"trial {trial} modes {modes}")


def test_jacobian_columns_of_non_ancestors_are_zero():
    parents = [-1, 0, 0, 2]
    _, rest, lengths = O.chain(4)
    sk = _marey.Skeleton(parents, rest.ravel(), lengths)
    for b in range(4):
        sk.set_joint(b, "spherical")
    J = np.asarray(sk.jacobian(sk.rest_pose(), [1])).reshape(3, 12)
    assert np.all(J[:, 6:] == 0.0)       # bones 2 and 3 are not ancestors of bone 1
    assert np.any(J[:, 3:6] != 0.0)
