# SPDX-License-Identifier: GPL-3.0-or-later
"""scipy.spatial.transform.Rotation as an independent oracle for `_marey`'s rotations.

Mapping between the two libraries (checked by the tests below, not assumed):
  - quaternions: marey (w, x, y, z), scipy (x, y, z, w) (scipy 1.10 has no scalar_first).
  - matrices: both act on column vectors (v' = M v), so marey's 3 rows are scipy's as_matrix().
  - Euler: marey's order 'ABC' means R_C(c) R_B(b) R_A(a), rotations about the fixed axes A, then
    B, then C (mathutils' meaning). That is scipy's *extrinsic* sequence, written in lowercase,
    which takes the angles in the order of the letters: (a, b, c). marey stores them as Blender
    does (Tait-Bryan by axis, x y z; proper orders (a, b, c)), so the tests map explicitly
    (euler_storage.letters / stored): marey 'ZXY' (x, y, z) == scipy 'zxy' (z, x, y). scipy's
    uppercase 'XYZ' is intrinsic, i.e. extrinsic 'zyx' with the angles reversed: marey 'ZYX'
    with the same (x, y, z), which one test pins as a cross-check of the mapping.
  - rotation vectors: both v = theta * n with |v| in [0, pi].
"""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import _marey as mr
from euler_storage import letters

ORDERS = tuple(mr.EULER_ORDERS)
N = 400  # random samples per order: enough to hit every sign branch, fast
# Element-wise agreement of two independent double-precision implementations on unit-size values.
TOL = 1e-10


def to_scipy_quat(q):
    w, x, y, z = q
    return np.array([x, y, z, w])


def from_scipy_quat(q):
    x, y, z, w = q
    return np.array([w, x, y, z])


@pytest.fixture(scope="module")
def rotations():
    return Rotation.random(N, random_state=np.random.default_rng(20261212))


def same_rotation(q1, q2, tol):
    q1, q2 = np.asarray(q1), np.asarray(q2)
    return min(np.abs(q1 - q2).max(), np.abs(q1 + q2).max()) < tol


def test_quat_to_matrix_matches_scipy(rotations):
    for r in rotations:
        q = from_scipy_quat(r.as_quat())
        assert np.allclose(mr.quat_to_matrix(q), r.as_matrix(), atol=TOL, rtol=0)


def test_matrix_to_quat_matches_scipy(rotations):
    for r in rotations:
        q = mr.matrix_to_quat(r.as_matrix().tolist())
        assert same_rotation(q, from_scipy_quat(r.as_quat()), TOL)


def test_quat_mul_composes_like_scipy(rotations):
    rs = list(rotations)
    for a, b in zip(rs[::2], rs[1::2]):
        ab = mr.quat_mul(from_scipy_quat(a.as_quat()), from_scipy_quat(b.as_quat()))
        assert same_rotation(ab, from_scipy_quat((a * b).as_quat()), TOL)


def test_quat_rotate_matches_scipy_apply(rotations):
    v = np.array([0.3, -1.7, 2.2])
    for r in rotations:
        assert np.allclose(mr.quat_rotate(from_scipy_quat(r.as_quat()), v), r.apply(v),
                           atol=TOL, rtol=0)


@pytest.mark.parametrize("order", ORDERS)
def test_euler_to_matrix_matches_scipy_extrinsic(order):
    rng = np.random.default_rng(1000 + ORDERS.index(order))
    for angles in rng.uniform(-2 * math.pi, 2 * math.pi, size=(N, 3)):
        seq = letters(angles, order)  # scipy's extrinsic sequence takes the letters' order
        expected = Rotation.from_euler(order.lower(), seq).as_matrix()
        assert np.allclose(mr.euler_to_matrix(angles, order), expected, atol=TOL, rtol=0)
        q = mr.euler_to_quat(angles, order)
        expected_q = from_scipy_quat(Rotation.from_euler(order.lower(), seq).as_quat())
        assert same_rotation(q, expected_q, TOL)


@pytest.mark.parametrize("order", ORDERS)
def test_matrix_to_euler_matches_scipy_rotation(order, rotations):
    """Euler triples are not unique, so compare the rotations they describe via scipy."""
    for r in rotations:
        e = mr.matrix_to_euler(r.as_matrix(), order)
        assert np.allclose(Rotation.from_euler(order.lower(), letters(e, order)).as_matrix(),
                           r.as_matrix(), atol=1e-9, rtol=0)
        e = mr.quat_to_euler(from_scipy_quat(r.as_quat()), order)
        assert np.allclose(Rotation.from_euler(order.lower(), letters(e, order)).as_matrix(),
                           r.as_matrix(), atol=1e-9, rtol=0)


def test_scipy_uppercase_is_intrinsic_reversed():
    """Pins the mapping stated above: scipy 'XYZ' (intrinsic, angles about X, Y, Z) == marey 'ZYX'
    with the same stored (x, y, z), and scipy 'zyx' (extrinsic) with them reversed."""
    angles = (0.3, -1.1, 2.4)
    expected = Rotation.from_euler("XYZ", angles).as_matrix()
    assert np.allclose(mr.euler_to_matrix(angles, "ZYX"), expected, atol=TOL, rtol=0)
    assert np.allclose(Rotation.from_euler("zyx", angles[::-1]).as_matrix(), expected,
                       atol=TOL, rtol=0)


def test_rotvec_matches_scipy(rotations):
    for r in rotations:
        q = from_scipy_quat(r.as_quat())
        assert np.allclose(mr.quat_to_rotvec(q), r.as_rotvec(), atol=1e-9, rtol=0)
        assert np.allclose(mr.matrix_to_rotvec(r.as_matrix()), r.as_rotvec(), atol=1e-9, rtol=0)
        v = r.as_rotvec()
        assert np.allclose(mr.rotvec_to_matrix(v), r.as_matrix(), atol=TOL, rtol=0)
        assert same_rotation(mr.rotvec_to_quat(v), q, TOL)


def test_axis_angle_matches_scipy(rotations):
    for r in rotations:
        v = r.as_rotvec()
        theta = np.linalg.norm(v)
        axis, angle = mr.quat_to_axis_angle(from_scipy_quat(r.as_quat()))
        assert angle == pytest.approx(theta, abs=1e-9)
        assert np.allclose(np.array(axis) * angle, v, atol=1e-9, rtol=0)
        assert np.allclose(mr.axis_angle_to_matrix(v / theta, theta), r.as_matrix(),
                           atol=TOL, rtol=0)


def test_slerp_matches_scipy_slerp():
    from scipy.spatial.transform import Slerp
    rng = np.random.default_rng(7)
    keys = Rotation.random(2, random_state=rng)
    q0, q1 = (from_scipy_quat(q) for q in keys.as_quat())
    if np.dot(q0, q1) < 0:  # scipy interpolates along the shorter arc too
        q1 = -q1
    interp = Slerp([0.0, 1.0], keys)
    for t in np.linspace(0, 1, 21):
        assert same_rotation(mr.slerp(q0, q1, t), from_scipy_quat(interp([t]).as_quat()[0]),
                             1e-9)
