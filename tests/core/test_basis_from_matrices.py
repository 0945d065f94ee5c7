# SPDX-License-Identifier: GPL-3.0-or-later
"""Skeleton.basis_from_matrices: inverse FK (evaluated pose matrices -> the basis FK reproduces).

The round trip FK -> basis_from_matrices -> FK on random trees with every flag and inherit-scale
mode, checked against the numpy model of Blender's evaluation (skeleton_oracle.py, itself checked
against Blender 3.4 in test_skeleton_blender.py); float32 column-major input (Blender's
pose.bones.foreach_get("matrix") storage); a subset of bones through `rows`; and the validation.
"""
import itertools
from array import array

import numpy as np
import pytest

import _marey
import skeleton_oracle as O

MODES = O.INHERIT_NAMES
# Round trip in double: the inverse FK is a 3x3 inverse, a column normalization and Shepperd's
# quaternion, each exact to a few ulps; errors compound down the tree (a child's frame is
# computed from its converted parent), so a few hundred ulps of the matrices' magnitude: 1e-10.
ROUND_TRIP_ATOL = 1e-10
# float32 input: each entry carries ~6e-8 relative rounding; the inverse and its FK bring it back
# within a few float32 ulps of magnitude-~3 entries on trees 9 deep: 2e-5.
F32_ATOL = 2e-5


def build(parents, rest, lengths, connected, inherit_rot, modes, local_loc):
    return _marey.Skeleton(parents, np.ascontiguousarray(rest).ravel(), list(lengths),
                           connected=connected, inherit_rotation=inherit_rot,
                           inherit_scale=[MODES[m] for m in modes], local_location=local_loc)


def identity_frames(N, n):
    return np.tile(O.identity_pose(n), (N, 1, 1))


@pytest.mark.parametrize("mode", range(6), ids=MODES)
@pytest.mark.parametrize("connected,inherit_rot,local_loc",
                         list(itertools.product([False, True], repeat=3)),
                         ids=lambda v: str(int(v)))
def test_round_trip_reproduces_fk_for_every_flag_and_mode(mode, connected, inherit_rot, local_loc):
    rng = np.random.default_rng(3000 + mode * 8 + connected * 4 + inherit_rot * 2 + local_loc)
    n, N = 9, 3
    parents, rest, lengths = O.random_tree(rng, n)
    flags = ([connected] * n, [inherit_rot] * n, [mode] * n, [local_loc] * n)
    sk = build(parents, rest, lengths, *flags)
    poses = np.stack([O.random_pose(rng, n) for _ in range(N)])
    mats = np.asarray(sk.fk_batch(poses.ravel())).reshape(N, n, 4, 4)
    base = identity_frames(N, n)
    residual = sk.basis_from_matrices(mats.ravel(), list(range(n)), base)
    assert residual < ROUND_TRIP_ATOL
    again = np.asarray(sk.fk_batch(base.ravel())).reshape(N, n, 4, 4)
    np.testing.assert_allclose(again, mats, rtol=0, atol=ROUND_TRIP_ATOL)
    for k in range(N):  # the independent model agrees with what the converted basis gives
        want = O.fk(parents, rest, base[k], *flags)
        np.testing.assert_allclose(want, mats[k], rtol=0, atol=ROUND_TRIP_ATOL)
    # unit quaternions, and the location of connected bones left as given (FK ignores it)
    np.testing.assert_allclose(np.linalg.norm(base[..., 3:7], axis=-1), 1.0, atol=1e-12)
    if connected:
        assert np.all(base[:, 1:, 0:3] == 0.0)


def test_float32_column_major_input_as_blender_stores_it():
    rng = np.random.default_rng(11)
    n, N = 12, 4
    parents, rest, lengths = O.random_tree(rng, n)
    flags = ([False] * n, [True] * n, [0] * n, [True] * n)
    sk = build(parents, rest, lengths, *flags)
    poses = np.stack([O.random_pose(rng, n, scale=False) for _ in range(N)])
    mats = np.asarray(sk.fk_batch(poses.ravel())).reshape(N, n, 4, 4)
    blender = np.ascontiguousarray(mats.transpose(0, 1, 3, 2)).astype(np.float32)  # mat[col][row]
    base = identity_frames(N, n)
    residual = sk.basis_from_matrices(array('f', blender.ravel().tobytes()), range(n), base,
                                      layout="column")
    assert residual < F32_ATOL
    again = np.asarray(sk.fk_batch(base.ravel())).reshape(N, n, 4, 4)
    np.testing.assert_allclose(again, mats, rtol=0, atol=F32_ATOL)
    # read as row-major the same buffer is other matrices: the layout matters
    base2 = identity_frames(N, n)
    with pytest.raises(ValueError):  # a transposed affine matrix has a non-(0,0,0,1) last row
        sk.basis_from_matrices(blender.ravel(), range(n), base2)


def test_subset_through_rows_converts_only_the_listed_bones():
    # The add-on's case: the matrices of every pose bone in pose.bones order (another order, more
    # rows than the skeleton's bones); only the ancestors are converted, the chain's basis stays.
    rng = np.random.default_rng(5)
    n, N, extra = 8, 2, 5
    parents, rest, lengths = O.random_tree(rng, n, chain=True)
    flags = ([False] * n, [True] * n, [0] * n, [True] * n)
    sk = build(parents, rest, lengths, *flags)
    poses = np.stack([O.random_pose(rng, n) for _ in range(N)])
    mats = np.asarray(sk.fk_batch(poses.ravel())).reshape(N, n, 4, 4)
    order = rng.permutation(n + extra)  # row of skeleton bone i: order[i]
    big = np.tile(np.eye(4), (N, n + extra, 1, 1))
    big[:, order[:n]] = mats
    base = poses.copy()
    base[:, :5] = O.identity_pose(5)   # the ancestors' basis lost; the chain (5..7) kept
    kept = base[:, 5:].copy()
    sk.basis_from_matrices(big.ravel(), [0, 1, 2, 3, 4], base,
                           rows=[int(order[i]) for i in range(5)])
    np.testing.assert_array_equal(base[:, 5:], kept)
    again = np.asarray(sk.fk_batch(base.ravel())).reshape(N, n, 4, 4)
    np.testing.assert_allclose(again, mats, rtol=0, atol=ROUND_TRIP_ATOL)


def test_sheared_matrix_is_the_nearest_basis_and_says_how_far():
    # A Copy Transforms with a sheared target gives a matrix no basis makes: the residual says so.
    parents, rest, lengths = O.chain(2)
    sk = _marey.Skeleton(parents, rest.ravel(), list(lengths))
    mats = np.tile(np.eye(4), (1, 2, 1, 1))
    mats[0, 1, 1, 3] = 1.0
    mats[0, 1, 0, 1] = 0.3   # shear
    base = identity_frames(1, 2)
    residual = sk.basis_from_matrices(mats.ravel(), [0, 1], base)
    assert residual > 0.1


def _setup():
    parents, rest, lengths = O.chain(3)
    sk = _marey.Skeleton(parents, rest.ravel(), list(lengths), names=["a", "b", "c"])
    mats = np.asarray(sk.fk_batch(identity_frames(2, 3).ravel())).reshape(2, 3, 4, 4)
    return sk, mats


@pytest.mark.parametrize("bad,match", [
    ("nan", "NaN or infinity"), ("inf", "NaN or infinity"), ("singular", "singular"),
    ("projective", "singular"),
])
def test_bad_matrices_raise_and_leave_base_untouched(bad, match):
    sk, mats = _setup()
    if bad == "nan":
        mats[1, 2, 0, 0] = np.nan
    elif bad == "inf":
        mats[1, 2, 1, 3] = np.inf
    elif bad == "singular":
        mats[1, 2, :3, 0] = 0.0
    else:
        mats[1, 2, 3, 0] = 0.5
    base = identity_frames(2, 3) * 1.0
    base[:, :, 0] = 0.25
    before = base.copy()
    with pytest.raises(ValueError, match=match) as err:
        sk.basis_from_matrices(mats.ravel(), [0, 1, 2], base)
    assert "frame 1" in str(err.value) and "'c'" in str(err.value)
    np.testing.assert_array_equal(base, before)


def test_bad_arguments_are_clear_errors():
    sk, mats = _setup()
    base = identity_frames(2, 3)
    f = sk.basis_from_matrices
    with pytest.raises(ValueError, match="strictly increasing"):
        f(mats.ravel(), [1, 0], base)
    with pytest.raises(ValueError, match="strictly increasing"):
        f(mats.ravel(), [1, 1], base)
    with pytest.raises(ValueError, match="out of range"):
        f(mats.ravel(), [3], base)
    with pytest.raises(ValueError, match="out of range"):
        f(mats.ravel(), [-1], base)
    with pytest.raises(ValueError, match="out of range"):
        f(mats.ravel(), [0], base, rows=[3])
    with pytest.raises(ValueError, match="one item per bone"):
        f(mats.ravel(), [0, 1], base, rows=[0])
    with pytest.raises(ValueError, match="frames x"):
        f(mats.ravel()[:-16], [0], base)          # not a whole number of frames
    with pytest.raises(ValueError, match="n_bones"):
        f(np.zeros(2 * 4 * 16), [0], base)         # 4 rows a frame without rows=
    with pytest.raises(ValueError, match="multiple"):
        f(mats.ravel(), [0], base.ravel()[:-1])
    with pytest.raises(TypeError, match="float32 .'f'. or float64"):
        f(array('i', [0] * 96), [0], base)
    with pytest.raises(TypeError, match="buffer"):
        f("abc", [0], base)
    with pytest.raises(TypeError, match="writable"):
        f(mats.ravel(), [0], memoryview(base.ravel().tobytes()).cast('d'))
    with pytest.raises(TypeError):
        f(mats.ravel(), [0.5], base)
    with pytest.raises(ValueError, match="layout"):
        f(mats.ravel(), [0], base, layout="diagonal")
    with pytest.raises(ValueError, match="overlap"):
        f(base.ravel(), [0], base)
    bad = base.copy()
    bad[0, 1, 3:7] = 0.0
    with pytest.raises(ValueError, match="base|zero"):
        f(mats.ravel(), [0], bad)
    nan = base.copy()
    nan[1, 2, 7] = np.nan
    with pytest.raises(ValueError):
        f(mats.ravel(), [0], nan)


def test_empty_inputs_are_fine():
    sk, mats = _setup()
    assert sk.basis_from_matrices(array('d'), [0], array('d')) == 0.0
    base = identity_frames(2, 3)
    assert sk.basis_from_matrices(mats.ravel(), [], base) == 0.0
    np.testing.assert_array_equal(base, identity_frames(2, 3))


def test_huge_index_is_rejected_not_wrapped():
    sk, mats = _setup()
    base = identity_frames(2, 3)
    with pytest.raises((ValueError, OverflowError)):
        sk.basis_from_matrices(mats.ravel(), [2 ** 63], base)
    with pytest.raises((ValueError, OverflowError)):
        sk.basis_from_matrices(mats.ravel(), [0], base, rows=[2 ** 70])
