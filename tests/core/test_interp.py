# SPDX-License-Identifier: GPL-3.0-or-later
"""Interpolation in `_marey`: slerp's two forms, its constant angular speed (and lerp's lack of
it), squad, Hermite segments and Bezier handles, the cubic from constraints, tangents, and keyed
tracks. Oracles: finite differences, scipy.interpolate, numpy polynomial algebra, and the
defining formulas written independently in numpy.
"""
import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from scipy.interpolate import CubicHermiteSpline

import _marey as mr
from strategies import finite, unit_quats

unit_t = st.floats(0.0, 1.0)


def same_rotation(q1, q2, tol):
    q1, q2 = np.asarray(q1), np.asarray(q2)
    return min(np.abs(q1 - q2).max(), np.abs(q1 + q2).max()) < tol


def quat_about(axis, angle):
    n = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * n])


# --- slerp ---------------------------------------------------------------------------------------

@given(unit_quats(), unit_quats(), st.floats(-0.5, 1.5))
def test_two_slerp_forms_agree(q0, q1, t):
    """(sin((1-t)W) q0 + sin(tW) q1)/sin W == (q1 q0^-1)^t q0, extrapolation included."""
    a = mr.slerp(q0, q1, t)
    b = mr.slerp_pow(q0, q1, t)
    assert np.allclose(a, b, atol=1e-8, rtol=0)


@given(unit_quats(), unit_quats())
def test_slerp_end_points(q0, q1):
    assert np.allclose(mr.slerp(q0, q1, 0.0), q0, atol=1e-12, rtol=0)
    q1s = np.array(q1) if np.dot(q0, q1) >= 0 else -np.array(q1)  # the short way round
    assert np.allclose(mr.slerp(q0, q1, 1.0), q1s, atol=1e-9, rtol=0)
    if np.dot(q0, q1) > -0.999:  # q1 = -q0 without the flip is a documented ValueError
        assert np.allclose(mr.slerp(q0, q1, 1.0, shortest=False), q1, atol=1e-9, rtol=0)


@given(unit_quats(), unit_quats(), unit_t)
def test_slerp_goes_the_short_way(q0, q1, t):
    """With shortest, the rotation angle to q0 never exceeds the one between the end points."""
    q = mr.slerp(q0, q1, t)
    total = mr.quat_angle(q0, q1)
    assert mr.quat_angle(q0, q) <= total + 1e-9
    assert mr.quat_angle(q0, q) == pytest.approx(t * total, abs=1e-7)


def test_slerp_small_angle_fallback_is_continuous():
    """Below MR_SLERP_EPS slerp is a normalized lerp; the result must stay close to exact slerp."""
    q0 = quat_about((1, 2, 3), 0.4)
    for d in (1e-3, 1e-6, 2e-7, 1e-9, 0.0):
        q1 = mr.quat_mul(tuple(quat_about((0, 0, 1), d)), tuple(q0))
        for t in (0.0, 0.3, 0.5, 1.0):
            exact = mr.quat_mul(tuple(quat_about((0, 0, 1), t * d)), tuple(q0))
            assert np.allclose(mr.slerp(tuple(q0), q1, t), exact, atol=1e-13, rtol=0)


def _speeds(fn, q0, q1, h=1e-6):
    """|dq/dt| by central differences at interior t, and the rotation's angular speed."""
    ts = np.linspace(0.02, 0.98, 49)
    quat_speed, rot_speed = [], []
    for t in ts:
        a, b = np.array(fn(q0, q1, t - h)), np.array(fn(q0, q1, t + h))
        quat_speed.append(np.linalg.norm(b - a) / (2 * h))
        rot_speed.append(mr.quat_angle(tuple(a), tuple(b)) / (2 * h))
    return np.array(quat_speed), np.array(rot_speed)


@pytest.mark.parametrize("degrees", [10.0, 90.0, 170.0])
def test_slerp_has_constant_angular_speed(degrees):
    """|dq/dt| = W (the angle between q0 and q1 on S^3) and the rotation turns at 2W = theta."""
    q0 = tuple(quat_about((0.2, -1.0, 0.5), 0.7))
    q1 = mr.quat_mul(tuple(quat_about((1.0, 0.3, -0.2), math.radians(degrees))), q0)
    w = math.acos(min(1.0, abs(np.dot(q0, q1))))
    quat_speed, rot_speed = _speeds(mr.slerp, q0, q1)
    # Central differences with h = 1e-6 on unit-size values: truncation ~h^2 W^3, rounding
    # ~1e-16/h = 1e-10: 1e-6 relative is far above both and far below lerp's variation.
    assert np.allclose(quat_speed, w, rtol=1e-6, atol=0)
    assert np.allclose(rot_speed, 2 * w, rtol=1e-5, atol=0)
    assert mr.quat_angle(q0, q1) == pytest.approx(2 * w, abs=1e-12)


def test_normalized_lerp_does_not_have_constant_speed():
    """For a large angle nlerp is fastest in the middle: the chord's normalization speeds it up
    by 1/cos^2(W/2) at t = 1/2 relative to the ends (1/cos^2(70 deg) ~ 8.5 for W = 140 deg)."""
    q0 = tuple(quat_about((0, 0, 1), 0.0))
    q1 = tuple(quat_about((0, 0, 1), math.radians(280.0)))  # W = 140 deg, the long way round
    quat_speed, _ = _speeds(lambda a, b, t: mr.nlerp(a, b, t, shortest=False), q0, q1)
    variation = quat_speed.max() / quat_speed.min()
    assert variation > 5.0
    slerp_speed, _ = _speeds(lambda a, b, t: mr.slerp(a, b, t, shortest=False), q0, q1)
    assert slerp_speed.max() / slerp_speed.min() < 1.0 + 1e-6
    # A moderate angle still shows it: W = 80 deg gives 1/cos^2(40 deg) ~ 1.70 at most.
    q1 = tuple(quat_about((0, 0, 1), math.radians(160.0)))
    quat_speed, _ = _speeds(mr.nlerp, q0, q1)
    assert quat_speed.max() / quat_speed.min() > 1.4


@given(st.lists(finite, min_size=1, max_size=7), st.data(), st.floats(-2, 2))
def test_lerp_is_affine(a, data, t):
    b = data.draw(st.lists(finite, min_size=len(a), max_size=len(a)))
    expected = (1 - t) * np.array(a) + t * np.array(b)
    assert np.allclose(mr.lerp(a, b, t), expected, atol=1e-12, rtol=0)


# --- squad --------------------------------------------------------------------------------------

def sign_chain(q0, a, b, q1):
    """squad's own sign chain: q1 and a to q0's hemisphere, b to (the aligned) q1's."""
    def to(x, ref):
        return np.asarray(x) if np.dot(x, ref) >= 0 else -np.asarray(x)
    p1 = to(q1, q0)
    return np.asarray(q0), to(a, q0), to(b, p1), p1


@given(unit_quats(), unit_quats(), unit_quats(), unit_quats())
def test_squad_end_points(q0, a, b, q1):
    # Any signs: squad brings the four into one hemisphere chain itself (q1, a to q0's side, b
    # to q1's), so its outer slerp joins q0-a at t = 0 and q1-b at t = 1, never opposite. Only
    # the inner a-b slerp can still be (nearly) opposite: controls a half turn from their keys.
    _, pa, pb, _ = sign_chain(q0, a, b, q1)
    assume(np.dot(pa, pb) > -0.99)
    assert np.allclose(mr.squad(q0, a, b, q1, 0.0), q0, atol=1e-9, rtol=0)
    assert same_rotation(mr.squad(q0, a, b, q1, 1.0), q1, tol=1e-9)


@given(unit_quats(), unit_quats(), unit_t)
def test_squad_with_end_points_as_controls_is_slerp(q0, q1, t):
    """slerp(slerp(q0,q1,t), slerp(q0,q1,t), .) is slerp(q0,q1,t) whatever the outer weight; with
    squad's sign chain it is the short-way slerp, in value and sign."""
    assert np.allclose(mr.squad(q0, q0, q1, q1, t), mr.slerp(q0, q1, t), atol=1e-8, rtol=0)


def test_squad_with_exactly_opposite_keys_does_not_fail():
    """Regression: q1 = -q0 (the same rotation) made squad's slerp a 0/0 without a great circle
    and squad raised ValueError ("value out of range"). Now it is the constant rotation."""
    q = tuple(quat_about((0.3, -0.8, 0.2), 1.1))
    nq = tuple(-c for c in q)
    s_out, s_in = mr.squad_control(q, q, nq), mr.squad_control(q, nq, nq)
    for t in np.linspace(0.0, 1.0, 11):
        assert same_rotation(mr.squad(q, s_out, s_in, nq, t), q, tol=1e-15)
        assert same_rotation(mr.squad(q, q, nq, nq, t), q, tol=1e-15)
        assert same_rotation(mr.squad(nq, q, q, q, t), q, tol=1e-15)
    # a track through keys that flip sign: same curve as through the continuous keys
    times = np.array([0.0, 1.0, 2.0, 3.0])
    keys = np.array([quat_about((0, 0, 1), a) for a in (0.0, 0.4, 0.9, 1.2)])
    flipped = keys * np.array([[1.0], [-1.0], [1.0], [-1.0]])
    at = np.linspace(0.0, 3.0, 31)
    a = np.asarray(mr.quat_track_eval(times, keys.ravel(), at)).reshape(-1, 4)
    b = np.asarray(mr.quat_track_eval(times, flipped.ravel(), at)).reshape(-1, 4)
    assert all(same_rotation(x, y, tol=1e-14) for x, y in zip(a, b))


@given(unit_quats(), unit_quats(), unit_quats(), unit_quats(), unit_t,
       st.lists(st.booleans(), min_size=4, max_size=4))
def test_squad_is_a_function_of_the_rotations(p0, q0, q1, p3, t, flips):
    """Negating any input (the same rotation) gives the same rotation (controls from random
    keys, as a spline makes them)."""
    a, b = mr.squad_control(p0, q0, q1), mr.squad_control(q0, q1, p3)
    _, pa, pb, _ = sign_chain(q0, a, b, q1)
    assume(np.dot(pa, pb) > -0.99)  # the documented error case, see test_squad_end_points
    # Keys exactly a half turn apart (dot exactly 0) have two equally short arcs between them,
    # and which one squad takes depends on the stored signs, as slerp's does: there the result
    # is not a function of the rotations (found by hypothesis: q0 = (0, 0, 1, 0),
    # q1 = (0, 0, 0, -1)). Any other dot, however small, picks the same arc for q and -q.
    assume(np.dot(q0, q1) != 0.0 and np.dot(q0, a) != 0.0 and np.dot(q1, b) != 0.0)
    ref = mr.squad(q0, a, b, q1, t)
    args = [tuple(-c for c in q) if f else q for q, f in zip((q0, a, b, q1), flips)]
    assert same_rotation(mr.squad(*args, t), ref, tol=1e-12)


def test_squad_control_on_a_geodesic_is_the_key_itself():
    """Equally spaced keys on one great circle: log(q^-1 q_next) = -log(q^-1 q_prev), so the
    control point exp(-(sum)/4) is q."""
    base = quat_about((0.3, 0.4, -1.0), 0.5)
    step = quat_about((1.0, 2.0, 0.5), 0.6)
    q_prev = tuple(base)
    q = mr.quat_mul(tuple(step), q_prev)
    q_next = mr.quat_mul(tuple(step), q)
    assert np.allclose(mr.squad_control(q_prev, q, q_next), q, atol=1e-12, rtol=0)


# --- Hermite, Bezier, cubic ---------------------------------------------------------------------

coef = st.floats(-10, 10)


@given(coef, coef, coef, coef, unit_t)
def test_hermite_matches_scipy_cubic_hermite_spline(p0, m0, p1, m1, u):
    spline = CubicHermiteSpline([0.0, 1.0], [p0, p1], [m0, m1])
    assert mr.hermite(p0, m0, p1, m1, u) == pytest.approx(float(spline(u)), abs=1e-11)
    assert mr.hermite_derivative(p0, m0, p1, m1, u) == pytest.approx(float(spline(u, 1)),
                                                                      abs=1e-10)


@given(coef, coef, coef, coef)
def test_hermite_end_values_and_tangents(p0, m0, p1, m1):
    assert mr.hermite(p0, m0, p1, m1, 0.0) == p0
    assert mr.hermite(p0, m0, p1, m1, 1.0) == pytest.approx(p1, abs=1e-12)
    assert mr.hermite_derivative(p0, m0, p1, m1, 0.0) == m0
    assert mr.hermite_derivative(p0, m0, p1, m1, 1.0) == pytest.approx(m1, abs=1e-12)


def _bezier(points, s):
    """de Casteljau on (time, value) control points."""
    pts = [np.array(p, dtype=float) for p in points]
    while len(pts) > 1:
        pts = [(1 - s) * a + s * b for a, b in zip(pts, pts[1:])]
    return pts[0]


@given(st.floats(-5, 5), coef, coef, st.floats(0.1, 10), coef, coef, unit_t)
def test_hermite_to_bezier_is_the_same_curve(t0, p0, m0, dt, p1, m1, s):
    """Tangents per unit time: the Hermite in u uses m * dt; the Bezier's time is linear in s."""
    t1 = t0 + dt
    pts = mr.hermite_to_bezier(t0, p0, m0, t1, p1, m1)
    assert pts[0] == (t0, p0) and pts[3] == (t1, p1)
    time, value = _bezier(pts, s)
    assert time == pytest.approx(t0 + s * (t1 - t0), abs=1e-9)
    assert value == pytest.approx(mr.hermite(p0, m0 * dt, p1, m1 * dt, s), abs=1e-9)


def _constraint_value(a, u, k):
    return float(np.polyval(np.polyder(np.array(a[::-1]), k), u)) if k else float(
        np.polyval(np.array(a[::-1]), u))


@pytest.mark.parametrize("spec", [
    [(0.0, 0), (1.0, 0), (0.0, 1), (1.0, 1)],      # Hermite
    [(0.0, 0), (1 / 3, 0), (2 / 3, 0), (1.0, 0)],  # Lagrange
    [(0.5, 0), (0.5, 1), (0.5, 2), (0.5, 3)],      # Taylor at 0.5
    [(-1.0, 0), (2.0, 0), (0.0, 2), (3.0, 1)],     # mixed
])
@given(a=st.tuples(coef, coef, coef, coef))
def test_cubic_from_constraints_recovers_the_cubic(spec, a):
    constraints = [(u, k, _constraint_value(a, u, k)) for u, k in spec]
    got = mr.cubic_from_constraints(constraints)
    assert np.allclose(got, a, atol=1e-8, rtol=0)


@pytest.mark.parametrize("spec", [
    [(0.0, 0), (0.0, 0), (0.5, 0), (1.0, 0)],   # two value constraints at one u
    [(0.0, 3), (1.0, 3), (0.5, 3), (2.0, 3)],   # only the cubic coefficient is constrained
    [(0.0, 2), (1.0, 2), (0.5, 3), (0.0, 0)],   # a2, a3 over-determined, a1 free
])
def test_cubic_from_constraints_rejects_singular_sets(spec):
    with pytest.raises(ValueError, match=r"^cubic_from_constraints\(\): singular"):
        mr.cubic_from_constraints([(u, k, 1.0) for u, k in spec])


# --- tangents and tracks ------------------------------------------------------------------------

TIMES = np.array([0.0, 1.0, 2.5, 3.0, 5.0, 8.0])
VALUES = np.array([0.0, 2.0, -1.0, 0.5, 0.5, 3.0])


def _expected_tangents(times, values, kind, tension=0.0):
    n = len(times)
    m = np.zeros(n)
    slope = np.diff(values) / np.diff(times)
    for i in range(n):
        if i == 0:
            m[i] = slope[0]
        elif i == n - 1:
            m[i] = slope[-1]
        elif kind == "finite":
            m[i] = (slope[i - 1] + slope[i]) / 2
        else:
            m[i] = (values[i + 1] - values[i - 1]) / (times[i + 1] - times[i - 1])
    if kind == "cardinal":
        m *= 1 - tension
    return m


@pytest.mark.parametrize("kind,tension", [("finite", 0.0), ("catmull_rom", 0.0),
                                          ("cardinal", 0.5), ("cardinal", 1.0)])
def test_tangents_follow_their_definitions(kind, tension):
    got = mr.tangents(TIMES, VALUES, kind, tension)
    assert np.allclose(got, _expected_tangents(TIMES, VALUES, kind, tension), atol=1e-12, rtol=0)


def test_tangents_default_is_catmull_rom():
    assert mr.tangents(TIMES, VALUES) == mr.tangents(TIMES, VALUES, "catmull_rom", 0.0)


@pytest.mark.parametrize("kind,tension", [("finite", 0.0), ("catmull_rom", 0.0),
                                          ("cardinal", 0.3)])
def test_track_eval_matches_scipy_hermite_spline(kind, tension):
    m = np.array(mr.tangents(TIMES, VALUES, kind, tension))
    spline = CubicHermiteSpline(TIMES, VALUES, m)
    at = np.linspace(TIMES[0], TIMES[-1], 301)
    got = np.asarray(mr.track_eval(TIMES, VALUES, at, kind, tension))
    assert np.allclose(got, spline(at), atol=1e-11, rtol=0)


def test_track_eval_passes_through_keys_and_clamps_outside():
    got = np.asarray(mr.track_eval(TIMES, VALUES, TIMES))
    assert np.allclose(got, VALUES, atol=1e-12, rtol=0)
    outside = np.asarray(mr.track_eval(TIMES, VALUES, np.array([-3.0, -1e-9, 8.0 + 1e-9, 99.0])))
    assert np.allclose(outside, [VALUES[0], VALUES[0], VALUES[-1], VALUES[-1]], atol=1e-12)


def test_track_eval_is_c1_at_keys():
    """One-sided difference quotients agree at interior keys (the tangent is shared)."""
    h = 1e-6
    for tk in TIMES[1:-1]:
        v = np.asarray(mr.track_eval(TIMES, VALUES, np.array([tk - h, tk, tk + h])))
        left, right = (v[1] - v[0]) / h, (v[2] - v[1]) / h
        assert left == pytest.approx(right, abs=1e-4)  # O(h) one-sided truncation


def test_track_eval_accepts_unsorted_times_to_evaluate():
    at = np.array([7.0, 0.5, 3.3, 0.5, 2.0])
    got = np.asarray(mr.track_eval(TIMES, VALUES, at))
    one_by_one = [mr.track_eval(TIMES, VALUES, np.array([x]))[0] for x in at]
    assert np.allclose(got, one_by_one, atol=1e-14, rtol=0)


def _quat_keys():
    rng = np.random.default_rng(3)
    q = [quat_about((0, 0, 1), 0.0)]
    for _ in range(5):
        step = quat_about(rng.normal(size=3), rng.uniform(0.3, 1.2))
        q.append(np.array(mr.quat_mul(tuple(step), tuple(q[-1]))))
    times = np.array([0.0, 1.0, 1.5, 3.5, 4.0, 6.0])  # non-uniform on purpose
    return times, np.array(q)


def test_quat_track_eval_interpolates_keys_with_unit_quaternions():
    times, keys = _quat_keys()
    at = np.linspace(-1.0, 7.0, 161)
    out = np.asarray(mr.quat_track_eval(times, keys.ravel(), at)).reshape(-1, 4)
    assert np.allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-12)
    at_keys = np.asarray(mr.quat_track_eval(times, keys.ravel(), times)).reshape(-1, 4)
    for got, key in zip(at_keys, keys):
        assert same_rotation(got, key, 1e-12)
    assert same_rotation(out[0], keys[0], 1e-12) and same_rotation(out[-1], keys[-1], 1e-12)


def test_quat_track_eval_is_c1_in_time_at_keys():
    """The angular velocity (body frame, from one-sided differences) is continuous at keys even
    though the keys are not evenly spaced in time."""
    times, keys = _quat_keys()
    h = 1e-6
    for tk in times[1:-1]:
        q = np.asarray(mr.quat_track_eval(times, keys.ravel(),
                                          np.array([tk - h, tk, tk + h]))).reshape(-1, 4)
        qm, q0, qp = (tuple(x) for x in q)
        left = np.array(mr.quat_log(mr.quat_mul(mr.quat_conjugate(qm), q0)))[1:] / h
        right = np.array(mr.quat_log(mr.quat_mul(mr.quat_conjugate(q0), qp)))[1:] / h
        assert np.allclose(left, right, atol=1e-4), (tk, left, right)


def test_quat_track_eval_with_two_keys_is_slerp():
    q0, q1 = quat_about((1, 0, 0), 0.2), quat_about((0, 1, 1), 1.3)
    times = np.array([2.0, 4.0])
    at = np.linspace(2.0, 4.0, 11)
    out = np.asarray(mr.quat_track_eval(times, np.concatenate([q0, q1]), at)).reshape(-1, 4)
    for t, q in zip(at, out):
        assert same_rotation(q, mr.slerp(tuple(q0), tuple(q1), (t - 2.0) / 2.0), 1e-9)


def test_quat_make_continuous_flips_only_hemisphere_jumps():
    rng = np.random.default_rng(11)
    keys = [quat_about((0, 0, 1), 0.1 * i) for i in range(40)]
    signs = rng.choice([-1.0, 1.0], size=40)
    q = np.concatenate([s * k for s, k in zip(signs, keys)])
    out = np.asarray(mr.quat_make_continuous(q)).reshape(-1, 4)
    assert np.allclose(out[0], q[:4])
    assert all(np.dot(a, b) >= 0 for a, b in zip(out, out[1:]))
    assert np.allclose(np.abs(out), np.abs(q.reshape(-1, 4)))  # each is +-its input


def test_euler_track_through_gimbal_lock_round_trips_without_jumps():
    """XYZ with the middle angle sweeping through +90 deg (gimbal lock) while the first angle
    crosses pi: the plain per-frame conversion wraps (a 2 pi jump) and switches branch where
    mathutils' smallest-|a|+|b|+|c| rule says so; the track conversion follows the input."""
    n = 121
    b = np.linspace(math.radians(60), math.radians(120), n)
    angles = np.stack([np.linspace(2.8, 3.6, n), b, np.linspace(-0.4, 0.2, n)], axis=1)
    q = np.asarray(mr.euler_track_to_quat(angles.ravel(), "XYZ")).reshape(-1, 4)
    assert all(np.dot(x, y) > 0 for x, y in zip(q, q[1:]))
    back = np.asarray(mr.quat_track_to_euler(q.ravel(), "XYZ",
                                             compat=tuple(angles[0]))).reshape(-1, 3)
    for e, qq in zip(back, q):
        assert same_rotation(mr.euler_to_quat(tuple(e), "XYZ"), qq, 1e-9)
    plain = np.array([mr.quat_to_euler(tuple(x), "XYZ") for x in q])
    assert np.abs(np.diff(plain, axis=0)).max() > 3.0  # the jump the plain conversion makes
    # Input steps are <= 0.009 rad per frame: the track has no 2 pi or branch jumps, and away
    # from the lock frame it is the input itself (compat picks the input's own branch).
    assert np.abs(np.diff(back, axis=0)).max() < 0.1
    away = np.abs(b - math.pi / 2) > 1e-3
    assert np.allclose(back[away], angles[away], atol=1e-9)
