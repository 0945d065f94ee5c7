# SPDX-License-Identifier: GPL-3.0-or-later
"""Algebraic properties of the rotation functions of `_marey`, checked with hypothesis.

These need no oracle: each property (round trip, homomorphism, associativity, exp/log inverse)
holds for the true functions, so a wrong formula breaks it for most random inputs.
"""
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import _marey as mr
from euler_storage import slot, stored
from strategies import finite, unit_quats

ORDERS = tuple(mr.EULER_ORDERS)
TAIT_BRYAN = ORDERS[:6]
PROPER = ORDERS[6:]

# Round trips go through a few dozen flops on values of size 1: 1e-9 leaves three orders of
# magnitude of room above double rounding while still catching any wrong sign or index. The
# Euler round trips (matrix/quat -> Euler -> matrix/quat, with and without compat, at gimbal
# lock too) and the compat distance comparisons use it as well: their worst error over 3000
# random quaternions x 12 orders was 1.7e-15 (measured 2026-12-15).
TOL = 1e-9
# Euler angles recovered by atan2 lose precision near gimbal lock (the derivative of the angle
# with respect to the matrix entries grows like 1/cos(middle)); the strategies below keep the
# middle angle at least this far (rad) from the lock so angle-level comparisons stay at TOL/GAP.
GAP = 1e-3

# Properties parametrized over the 12 orders draw a third of the profile's examples per order
# (still 4x the profile per property overall), to keep the suite fast on a shared machine.
per_order = settings(max_examples=max(10, settings.default.max_examples // 3))



@st.composite
def vec3s(draw, scale=10.0):
    return tuple(draw(st.floats(-scale, scale, allow_nan=False)) for _ in range(3))


angle = st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False)
triples = st.tuples(angle, angle, angle)


def as_np(m):
    return np.array(m, dtype=float)


def same_rotation(q1, q2, tol=TOL):
    """q and -q are the same rotation."""
    q1, q2 = np.asarray(q1), np.asarray(q2)
    return min(np.abs(q1 - q2).max(), np.abs(q1 + q2).max()) < tol


def middle_gap(angles, order):
    """Distance (rad) of the middle angle from gimbal lock for `order` (stored angles)."""
    b = angles[slot(order, 1)]
    if order in TAIT_BRYAN:
        return abs(abs(math.remainder(b, math.pi)) - math.pi / 2)  # lock at +-pi/2
    return abs(math.sin(b))  # proper orders lock at 0 and pi (|sin| ~ distance there)


def l1(a, b):
    return sum(abs(x - y) for x, y in zip(a, b))


# --- quaternion algebra -------------------------------------------------------------------

@given(unit_quats(), unit_quats(), unit_quats())
def test_quat_mul_is_associative(a, b, c):
    left = mr.quat_mul(mr.quat_mul(a, b), c)
    right = mr.quat_mul(a, mr.quat_mul(b, c))
    assert np.allclose(left, right, atol=TOL, rtol=0)


@given(unit_quats(), unit_quats())
def test_quat_to_matrix_is_a_homomorphism(a, b):
    """R(ab) = R(a) R(b): the product composes rotations (b first, then a)."""
    lhs = as_np(mr.quat_to_matrix(mr.quat_mul(a, b)))
    rhs = as_np(mr.quat_to_matrix(a)) @ as_np(mr.quat_to_matrix(b))
    assert np.allclose(lhs, rhs, atol=TOL, rtol=0)


@given(unit_quats(), vec3s())
def test_quat_rotate_equals_matrix_times_vector(q, v):
    rotated = np.array(mr.quat_rotate(q, v))
    expected = as_np(mr.quat_to_matrix(q)) @ np.array(v)
    assert np.allclose(rotated, expected, atol=TOL * 10, rtol=0)  # |v| up to 10


@given(unit_quats())
def test_quat_to_matrix_is_a_rotation(q):
    m = as_np(mr.quat_to_matrix(q))
    assert np.allclose(m @ m.T, np.eye(3), atol=TOL, rtol=0)
    assert abs(np.linalg.det(m) - 1.0) < TOL


@given(unit_quats())
def test_matrix_to_quat_inverts_quat_to_matrix_up_to_sign(q):
    back = mr.matrix_to_quat(mr.quat_to_matrix(q))
    assert same_rotation(back, q)
    assert back[0] >= 0.0  # the stub's contract: w >= 0


def test_matrix_to_quat_is_robust_near_180_degrees():
    """Trace near -1 is where the naive w = sqrt(1 + trace)/2 formula breaks down."""
    for axis in [(1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (1, -2, 3)]:
        n = np.array(axis, dtype=float) / np.linalg.norm(axis)
        for eps in (0.0, 1e-12, 1e-8, 1e-5):
            q = mr.axis_angle_to_quat(tuple(n), math.pi - eps)
            back = mr.matrix_to_quat(mr.quat_to_matrix(q))
            assert same_rotation(back, q, tol=1e-7), (axis, eps, back, q)


@given(unit_quats())
def test_quat_inverse_of_unit_is_conjugate_and_undoes_it(q):
    inv = mr.quat_inverse(q)
    assert np.allclose(inv, mr.quat_conjugate(q), atol=TOL, rtol=0)
    assert np.allclose(mr.quat_mul(q, inv), (1, 0, 0, 0), atol=TOL, rtol=0)


@given(st.tuples(finite, finite, finite, finite))
def test_quat_normalize_gives_unit_norm(q):
    assume(np.linalg.norm(q) > 1e-6)
    n = mr.quat_normalize(q)
    assert abs(mr.quat_norm(n) - 1.0) < TOL
    assert abs(mr.quat_norm(q) - np.linalg.norm(q)) < TOL
    assert abs(mr.quat_dot(q, q) - np.dot(q, q)) < TOL


# --- exp, log, pow, axis-angle ------------------------------------------------------------

@given(unit_quats())
def test_exp_of_log_is_identity(q):
    assert np.allclose(mr.quat_exp(mr.quat_log(q)), q, atol=1e-8, rtol=0)


@given(unit_quats())
def test_log_of_unit_quaternion_is_pure(q):
    lg = mr.quat_log(q)
    assert lg[0] == pytest.approx(0.0, abs=TOL)


@given(unit_quats())
def test_pow_one_is_identity_and_pow_zero_is_one(q):
    assert np.allclose(mr.quat_pow(q, 1.0), q, atol=1e-8, rtol=0)
    assert np.allclose(mr.quat_pow(q, 0.0), (1, 0, 0, 0), atol=TOL, rtol=0)


@given(unit_quats(), st.floats(-3, 3), st.floats(-3, 3))
def test_pow_adds_exponents(q, s, t):
    lhs = mr.quat_mul(mr.quat_pow(q, s), mr.quat_pow(q, t))
    rhs = mr.quat_pow(q, s + t)
    assert np.allclose(lhs, rhs, atol=1e-8, rtol=0)


@given(vec3s(scale=1.0), st.floats(-2 * math.pi, 2 * math.pi))
def test_axis_angle_matrix_matches_quaternion_and_rodrigues(axis, theta):
    assume(np.linalg.norm(axis) > 1e-3)
    q = mr.axis_angle_to_quat(axis, theta)
    m = as_np(mr.axis_angle_to_matrix(axis, theta))
    assert np.allclose(m, as_np(mr.quat_to_matrix(q)), atol=TOL, rtol=0)
    v = (0.3, -1.2, 2.0)
    assert np.allclose(mr.rodrigues(axis, theta, v), m @ np.array(v), atol=TOL * 10, rtol=0)


@given(unit_quats())
def test_quat_to_axis_angle_round_trips_with_angle_in_0_pi(q):
    axis, theta = mr.quat_to_axis_angle(q)
    assert 0.0 <= theta <= math.pi + TOL
    assert abs(np.linalg.norm(axis) - 1.0) < TOL
    assert same_rotation(mr.axis_angle_to_quat(axis, theta), q, tol=1e-8)


@given(unit_quats())
def test_rotvec_round_trips_through_quaternion_and_matrix(q):
    v = mr.quat_to_rotvec(q)
    assert np.linalg.norm(v) <= math.pi + TOL
    assert same_rotation(mr.rotvec_to_quat(v), q, tol=1e-8)
    m = mr.quat_to_matrix(q)
    assert np.allclose(mr.rotvec_to_matrix(mr.matrix_to_rotvec(m)), m, atol=1e-8, rtol=0)
    axis, theta = mr.matrix_to_axis_angle(m)
    assert np.allclose(mr.axis_angle_to_matrix(axis, theta), m, atol=1e-8, rtol=0)


@given(vec3s(scale=1e-6))
def test_rotvec_small_angles_are_stable(v):
    """Near theta = 0 the naive sin(theta)/theta is 0/0; the result must stay finite and exact."""
    q = mr.rotvec_to_quat(v)
    th = np.linalg.norm(v)
    expected = np.concatenate([[math.cos(th / 2)], np.array(v) * 0.5])  # sin(x)/x -> 1
    assert np.allclose(q, expected, atol=1e-15, rtol=0)
    assert np.allclose(mr.quat_to_rotvec(q), v, atol=1e-15, rtol=0)


def test_quat_angle_is_geodesic_angle():
    a = mr.axis_angle_to_quat((0, 0, 1), 0.3)
    b = mr.axis_angle_to_quat((0, 0, 1), 1.0)
    assert mr.quat_angle(a, b) == pytest.approx(0.7, abs=TOL)
    # q and -q are the same rotation: the angle is 0, not 2 pi.
    assert mr.quat_angle(a, tuple(-x for x in a)) == pytest.approx(0.0, abs=TOL)


# --- Euler angles, all 12 orders ----------------------------------------------------------

@pytest.mark.parametrize("order", ORDERS)
@given(q=unit_quats())
@per_order
def test_matrix_to_euler_to_matrix_round_trips(order, q):
    m = mr.quat_to_matrix(q)
    e = mr.matrix_to_euler(m, order)
    assert np.allclose(mr.euler_to_matrix(e, order), m, atol=TOL, rtol=0)
    e2 = mr.quat_to_euler(q, order)
    assert same_rotation(mr.euler_to_quat(e2, order), q, tol=TOL)


@pytest.mark.parametrize("order", ORDERS)
@given(angles=triples)
@per_order
def test_euler_to_quat_agrees_with_euler_to_matrix(order, angles):
    q = mr.euler_to_quat(angles, order)
    assert np.allclose(mr.quat_to_matrix(q), mr.euler_to_matrix(angles, order), atol=TOL, rtol=0)


@pytest.mark.parametrize("order", ORDERS)
@given(angles=triples)
@per_order
def test_euler_to_matrix_applies_first_letter_first(order, angles):
    """The issue's rule: order 'ABC' is R_C(c) R_B(b) R_A(a), with Blender's storage: a Tait-Bryan
    triple holds the angle about X, Y, Z in that order whatever the order, a proper one (a, b, c)."""
    axes = {"X": (1, 0, 0), "Y": (0, 1, 0), "Z": (0, 0, 1)}
    m = np.eye(3)
    for k, letter in enumerate(order):
        theta = angles["XYZ".index(letter)] if order in TAIT_BRYAN else angles[k]
        m = as_np(mr.axis_angle_to_matrix(axes[letter], theta)) @ m
    assert np.allclose(mr.euler_to_matrix(angles, order), m, atol=TOL, rtol=0)


@pytest.mark.parametrize("order", ORDERS)
@given(angles=triples)
@per_order
def test_euler_compat_with_itself_returns_the_same_angles(order, angles):
    """Among all triples giving the rotation, the closest to `angles` is `angles`."""
    assume(middle_gap(angles, order) > GAP)
    m = mr.euler_to_matrix(angles, order)
    back = mr.matrix_to_euler(m, order, compat=angles)
    assert np.allclose(back, angles, atol=TOL / GAP, rtol=0)


@pytest.mark.parametrize("order", ORDERS)
@given(q=unit_quats(), compat=triples)
@per_order
def test_compatible_euler_is_same_rotation_and_no_farther(order, q, compat):
    plain = mr.quat_to_euler(q, order)
    near = mr.quat_to_euler(q, order, compat=compat)
    assert same_rotation(mr.euler_to_quat(near, order), q, tol=TOL)
    assert l1(near, compat) <= l1(plain, compat) + TOL
    m = mr.quat_to_matrix(q)
    near_m = mr.matrix_to_euler(m, order, compat=compat)
    assert np.allclose(mr.euler_to_matrix(near_m, order), m, atol=TOL, rtol=0)
    assert l1(near_m, compat) <= l1(mr.matrix_to_euler(m, order), compat) + TOL


@pytest.mark.parametrize("order", ORDERS)
@given(angles=triples, compat=triples)
@per_order
def test_euler_compatible_keeps_the_rotation(order, angles, compat):
    near = mr.euler_compatible(angles, order, compat)
    assert np.allclose(mr.euler_to_matrix(near, order), mr.euler_to_matrix(angles, order),
                       atol=TOL, rtol=0)
    assert l1(near, compat) <= l1(angles, compat) + TOL


def test_compat_solves_the_seed_non_uniqueness():
    """[0,0,0], [pi,0,0] and [0,pi,pi] ... the seed's example: two triples, one rotation.

    XYZ (pi, pi, pi) is Rz(pi) Ry(pi) Rx(pi) = identity; with compat near (pi, pi, pi) the
    conversion of the identity must come back near it, not as (0, 0, 0).
    """
    ident = ((1, 0, 0), (0, 1, 0), (0, 0, 1))
    assert np.allclose(mr.euler_to_matrix((math.pi, math.pi, math.pi), "XYZ"), ident, atol=TOL)
    assert np.allclose(mr.matrix_to_euler(ident, "XYZ"), (0, 0, 0), atol=TOL)
    near = mr.matrix_to_euler(ident, "XYZ", compat=(3.1, 3.1, 3.1))
    assert np.allclose(near, (math.pi, math.pi, math.pi), atol=TOL)


@pytest.mark.parametrize("order", TAIT_BRYAN)
def test_gimbal_lock_is_reported_and_still_reconstructs(order):
    angles = stored((0.4, math.pi / 2, -0.7), order)  # the middle letter's angle at the lock
    m = mr.euler_to_matrix(angles, order)
    e, locked = mr.matrix_to_euler_info(m, order)
    assert locked is True
    assert np.allclose(mr.euler_to_matrix(e, order), m, atol=TOL)
    e, locked = mr.matrix_to_euler_info(mr.euler_to_matrix((0.4, 0.3, -0.7), order), order)
    assert locked is False


@pytest.mark.parametrize("order", PROPER)
def test_gimbal_lock_of_proper_orders_is_reported(order):
    for b in (0.0, math.pi):
        m = mr.euler_to_matrix((0.4, b, -0.7), order)
        e, locked = mr.matrix_to_euler_info(m, order)
        assert locked is True
        assert np.allclose(mr.euler_to_matrix(e, order), m, atol=TOL)


def test_euler_orders_constant_lists_the_twelve_orders():
    assert ORDERS == ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX",
                      "XYX", "XZX", "YXY", "YZY", "ZXZ", "ZYZ")
