# SPDX-License-Identifier: GPL-3.0-or-later
"""_marey's quaternion, matrix, axis-angle, exponential-map and slerp functions (scalar and batch)
against Blender's mathutils (issue #2, section 5, layer 3).

As in test_mathutils_euler.py: inputs are rounded to float32 first and the same values go to
both sides; tolerances are FLT_EPS (2^-23) times a factor stated per quantity from what mathutils
computes in float. q and -q are the same rotation, so quaternions are compared up to sign where
either sign is a correct answer.
"""
import math
from array import array

import pytest
from mathutils import Euler, Matrix, Quaternion, Vector

import _marey
from tolerances import FLT_EPS

# Quaternion -> matrix: mathutils (quat_to_mat3) works in double and rounds each entry once
# (eps/2), but its formula assumes |q| = 1, and a float32-rounded unit quaternion has |q|^2 off 1
# by up to ~2 eps (four components, each rounded by eps/2 relative): entries of a formula that
# normalizes and of one that does not differ by up to ~2 |q|^2 - 1| ~ 4 eps. Total ~4.5 eps.
TOL_QUAT_TO_MATRIX = 8 * FLT_EPS
# Matrix -> quaternion: float sqrtf of a trace >= 1/4 and a division by it, then products and a
# normalization: ~8 roundings on values <= 1 (the largest component >= 1/2 divides).
TOL_MATRIX_TO_QUAT = 16 * FLT_EPS
# Quaternion product: each component is a float sum of four products of unit-range values.
TOL_QUAT_MUL = 8 * FLT_EPS
# Rotating a vector: two float quaternion products, so twice TOL_QUAT_MUL, relative to |v|.
TOL_QUAT_ROTATE = 16 * FLT_EPS
# Slerp: float acosf/sinf weights and a weighted sum of two unit quaternions; the weights'
# dependence on the angle is weak (dw/dW ~ W), so ~8 ulps of the result.
TOL_SLERP = 16 * FLT_EPS
# mathutils' slerp falls back to plain (unnormalized) lerp when |q0.q1| >= 1 - 1e-4
# (interp_dot_slerp's eps), whose result is off the unit sphere by up to ~(1 - cos(W/2)) ~ 2.5e-5:
# not an oracle there. Pairs within this margin of that threshold are left out.
MATHUTILS_SLERP_LERP_DOT = 1.0 - 2e-4
# Euler -> quaternion (the batch and track tests here): as test_mathutils_euler.py.
TOL_EULER_TO_QUAT = 8 * FLT_EPS
# Axis-angle -> quaternion / matrix: float normalization of the axis, sinf/cosf, products.
TOL_AXIS_ANGLE = 8 * FLT_EPS
# Quaternion -> axis-angle: mathutils' angle is 2 acosf(w), ill-conditioned where |w| -> 1 (error
# ~eps / sin(angle/2)). Its axis is the vector part divided by sinf(acosf(w)) and, in Blender 3.4,
# not normalized again, so its length is off by ~eps / sin^2(angle/2) (measured: 3e-5 at 0.1 rad);
# its direction is good to ~eps / sin(angle/2). So the axis is compared after normalizing
# mathutils' one, with TOL_AXIS_ANGLE / sin(angle/2), for angles >= MIN_AXIS_ANGLE only.
MIN_AXIS_ANGLE = 1e-2

N = 5000
TWO_PI = 2.0 * math.pi


def f32(values):
    return tuple(array("f", values))


def rows(m):
    return tuple(tuple(m[r][c] for c in range(3)) for r in range(3))


def max_diff(a, b):
    return max(abs(x - y) for x, y in zip(a, b))


def max_matrix_diff(a, b):
    return max(abs(a[r][c] - b[r][c]) for r in range(3) for c in range(3))


def quat_diff_up_to_sign(a, b):
    return min(max_diff(a, b), max(abs(x + y) for x, y in zip(a, b)))


def random_quat(rng):
    """A uniformly distributed unit quaternion (Shoemake's subgroup algorithm), float32-rounded."""
    u1, u2, u3 = rng.random(), rng.random(), rng.random()
    a, b = math.sqrt(1.0 - u1), math.sqrt(u1)
    return f32((a * math.sin(TWO_PI * u2), a * math.cos(TWO_PI * u2),
                b * math.sin(TWO_PI * u3), b * math.cos(TWO_PI * u3)))


def random_axis(rng):
    """A random non-unit direction (both sides normalize it), float32-rounded."""
    while True:
        v = [rng.gauss(0.0, 1.0) for _ in range(3)]
        if math.sqrt(sum(x * x for x in v)) > 0.1:
            return f32([x * rng.uniform(0.5, 3.0) for x in v])


def special_quats():
    """Axis-aligned, negated and near-180-degree rotations: the branches of matrix -> quaternion."""
    out = []
    for axis in ((1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 0), (0, 1, 1), (1, 0, 1), (1, 1, 1)):
        for angle in (0.0, math.pi / 2, math.pi, math.pi - 1e-3, math.pi - 1e-6, -math.pi / 2, 3.0):
            q = tuple(Quaternion(Vector(axis).normalized(), angle))
            out.append(f32(q))
            out.append(f32([-c for c in q]))
    return out


def test_quat_to_matrix_matches_mathutils(rng):
    worst = 0.0
    for q in [random_quat(rng) for _ in range(N)] + special_quats():
        worst = max(worst, max_matrix_diff(_marey.quat_to_matrix(q), rows(Quaternion(q).to_matrix())))
    assert worst <= TOL_QUAT_TO_MATRIX, f"max entry difference {worst:.3g}"


def test_matrix_to_quat_matches_mathutils_up_to_sign(rng):
    worst = 0.0
    for q in [random_quat(rng) for _ in range(N)] + special_quats():
        m = rows(Quaternion(q).to_matrix())  # float32 entries
        ours = _marey.matrix_to_quat(m)
        assert ours[0] >= 0.0  # the stub's canonical sign
        worst = max(worst, quat_diff_up_to_sign(ours, tuple(Matrix(m).to_quaternion())))
    assert worst <= TOL_MATRIX_TO_QUAT, f"max component difference {worst:.3g}"


def test_quat_mul_matches_mathutils(rng):
    worst = 0.0
    for _ in range(N):
        a, b = random_quat(rng), random_quat(rng)
        worst = max(worst, max_diff(_marey.quat_mul(a, b), tuple(Quaternion(a) @ Quaternion(b))))
    assert worst <= TOL_QUAT_MUL, f"max component difference {worst:.3g}"


def test_quat_rotate_matches_mathutils(rng):
    worst = 0.0
    for _ in range(N):
        q = random_quat(rng)
        v = f32([rng.uniform(-10.0, 10.0) for _ in range(3)])
        scale = max(1.0, max(abs(x) for x in v))
        worst = max(worst, max_diff(_marey.quat_rotate(q, v), tuple(Quaternion(q) @ Vector(v))) / scale)
    assert worst <= TOL_QUAT_ROTATE, f"max relative difference {worst:.3g}"


def slerp_pairs(rng, n):
    """Random pairs over all angles, plus pairs 0.03..0.3 rad apart (small angles, still outside
    mathutils' lerp fallback) and nearly opposite pairs (the short-way-round sign flip)."""
    for i in range(n):
        q0 = random_quat(rng)
        kind = i % 3
        if kind == 0:
            q1 = random_quat(rng)
        else:
            angle = rng.uniform(0.03, 0.3) if kind == 1 else rng.uniform(math.pi - 0.3, math.pi - 0.03)
            d = Quaternion(Vector(random_axis(rng)).normalized(), angle)
            q1 = f32(tuple(Quaternion(q0) @ d))
            if rng.random() < 0.5:
                q1 = f32([-c for c in q1])  # the other sign: the short way must still be taken
        yield q0, q1


def test_slerp_matches_mathutils_up_to_sign(rng):
    """mathutils negates q0 when q0.q1 < 0 (short way round); an implementation may negate q1
    instead, giving -q for the same rotation: compared up to sign."""
    worst, compared = 0.0, 0
    for q0, q1 in slerp_pairs(rng, N):
        if abs(sum(a * b for a, b in zip(q0, q1))) >= MATHUTILS_SLERP_LERP_DOT:
            continue
        for t in (0.0, 1.0, rng.random(), rng.random()):
            t = f32([t])[0]
            ours = _marey.slerp(q0, q1, t)
            theirs = tuple(Quaternion(q0).slerp(Quaternion(q1), t))
            worst = max(worst, quat_diff_up_to_sign(ours, theirs))
            compared += 1
    assert compared > 3 * N
    assert worst <= TOL_SLERP, f"max component difference {worst:.3g}"


def test_slerp_batch_matches_mathutils_up_to_sign(rng):
    pairs = [p for p in slerp_pairs(rng, N)
             if abs(sum(a * b for a, b in zip(*p))) < MATHUTILS_SLERP_LERP_DOT]
    ts = f32([rng.random() for _ in pairs])
    q0 = array("d", [c for p in pairs for c in p[0]])
    q1 = array("d", [c for p in pairs for c in p[1]])
    out = _marey.slerp_batch(q0, q1, array("d", ts))
    assert len(out) == 4 * len(pairs)
    worst = max(quat_diff_up_to_sign(out[4 * i:4 * i + 4],
                                     tuple(Quaternion(a).slerp(Quaternion(b), t)))
                for i, ((a, b), t) in enumerate(zip(pairs, ts)))
    assert worst <= TOL_SLERP, f"max component difference {worst:.3g}"


def test_euler_and_matrix_batches_match_mathutils(rng):
    """The batch conversions the benchmark times, element by element against mathutils."""
    orders = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
    for order in orders:
        angles = [f32([rng.uniform(-math.pi, math.pi) for _ in range(3)]) for _ in range(N // 6)]
        out = _marey.euler_to_quat_batch(array("d", [c for a in angles for c in a]), order)
        # both store (x, y, z) whatever the order (Blender's storage): the same triples
        mu = [Euler(a, order) for a in angles]
        worst = max(quat_diff_up_to_sign(out[4 * i:4 * i + 4], tuple(mu[i].to_quaternion()))
                    for i in range(len(angles)))
        assert worst <= TOL_EULER_TO_QUAT, f"{order}: max component difference {worst:.3g}"
    quats = [random_quat(rng) for _ in range(N)] + special_quats()
    mats = _marey.quat_to_matrix_batch(array("d", [c for q in quats for c in q]))
    assert len(mats) == 9 * len(quats)
    worst = 0.0
    for i, q in enumerate(quats):
        theirs = rows(Quaternion(q).to_matrix())
        worst = max(worst, max_diff(mats[9 * i:9 * i + 9], [x for r in theirs for x in r]))
    assert worst <= TOL_QUAT_TO_MATRIX, f"quat_to_matrix_batch: max entry difference {worst:.3g}"
    flat = [x for q in quats for r in rows(Quaternion(q).to_matrix()) for x in r]
    back = _marey.matrix_to_quat_batch(array("d", flat))
    worst = max(quat_diff_up_to_sign(back[4 * i:4 * i + 4],
                                     tuple(Matrix(rows(Quaternion(q).to_matrix())).to_quaternion()))
                for i, q in enumerate(quats))
    assert worst <= TOL_MATRIX_TO_QUAT, f"matrix_to_quat_batch: max component difference {worst:.3g}"


def canonical_axis_angle(axis, angle):
    """(unit axis, angle) with the angle in [0, pi] (mathutils returns [0, 2 pi] and, see
    above, an axis whose length is off by its float rounding)."""
    n = math.sqrt(sum(c * c for c in axis))
    axis = tuple(c / n for c in axis)
    if angle > math.pi:
        return tuple(-c for c in axis), TWO_PI - angle
    return axis, angle


def test_axis_angle_to_quat_and_matrix_match_mathutils(rng):
    worst_q = worst_m = 0.0
    for _ in range(N):
        axis = random_axis(rng)
        angle = f32([rng.uniform(-TWO_PI, TWO_PI)])[0]
        theirs_q = tuple(Quaternion(axis, angle))
        worst_q = max(worst_q, quat_diff_up_to_sign(_marey.axis_angle_to_quat(axis, angle), theirs_q))
        theirs_m = rows(Matrix.Rotation(angle, 3, axis))
        worst_m = max(worst_m, max_matrix_diff(_marey.axis_angle_to_matrix(axis, angle), theirs_m))
    assert worst_q <= TOL_AXIS_ANGLE, f"quaternion: max component difference {worst_q:.3g}"
    assert worst_m <= TOL_AXIS_ANGLE, f"matrix: max entry difference {worst_m:.3g}"


def test_quat_and_matrix_to_axis_angle_match_mathutils(rng):
    compared = 0
    for _ in range(N):
        q = random_quat(rng)
        axis, angle = canonical_axis_angle(*Quaternion(q).to_axis_angle())
        if angle < MIN_AXIS_ANGLE:
            continue
        tol = TOL_AXIS_ANGLE / math.sin(angle / 2)
        ours_axis, ours_angle = _marey.quat_to_axis_angle(q)
        assert 0.0 <= ours_angle <= math.pi
        assert abs(math.sqrt(sum(c * c for c in ours_axis)) - 1.0) <= 1e-12  # double: unit axis
        assert abs(ours_angle - angle) <= tol, f"{q}: angle {ours_angle} vs mathutils {angle}"
        # At pi, axis and -axis are the same rotation.
        sign_free = math.pi - angle < tol
        d = max_diff(ours_axis, axis)
        if sign_free:
            d = min(d, max(abs(x + y) for x, y in zip(ours_axis, axis)))
        assert d <= tol, f"{q}: axis {ours_axis} vs mathutils {axis}"
        m = rows(Quaternion(q).to_matrix())
        m_axis, m_angle = _marey.matrix_to_axis_angle(m)
        t_axis, t_angle = canonical_axis_angle(*Matrix(m).to_quaternion().to_axis_angle())
        # The float matrix adds its own rounding (TOL_MATRIX_TO_QUAT on the quaternion).
        tol_m = (TOL_AXIS_ANGLE + TOL_MATRIX_TO_QUAT) / math.sin(angle / 2)
        assert abs(m_angle - t_angle) <= tol_m
        d = max_diff(m_axis, t_axis)
        if math.pi - t_angle < tol_m:
            d = min(d, max(abs(x + y) for x, y in zip(m_axis, t_axis)))
        assert d <= tol_m, f"matrix of {q}: axis {m_axis} vs mathutils {t_axis}"
        compared += 1
    assert compared > N * 0.99


def test_rotvec_conversions_match_mathutils_exponential_map(rng):
    worst_to_q = worst_to_m = worst_from_q = 0.0
    for _ in range(N):
        direction = random_axis(rng)
        norm = math.sqrt(sum(x * x for x in direction))
        angle = rng.uniform(0.0, math.pi - 1e-2)
        v = f32([x / norm * angle for x in direction])
        theirs_q = tuple(Quaternion(v))  # a 3-vector builds the quaternion by the exponential map
        worst_to_q = max(worst_to_q, quat_diff_up_to_sign(_marey.rotvec_to_quat(v), theirs_q))
        worst_to_m = max(worst_to_m, max_matrix_diff(_marey.rotvec_to_matrix(v),
                                                     rows(Quaternion(v).to_matrix())))
        q = random_quat(rng)
        # mathutils' exponential map is its axis times its angle (up to 2 pi): the same axis
        # length error as to_axis_angle, so it is rebuilt from the normalized, canonical pair.
        axis_q, angle_q = canonical_axis_angle(*Quaternion(q).to_axis_angle())
        if MIN_AXIS_ANGLE <= angle_q <= math.pi - MIN_AXIS_ANGLE:
            theirs_v = [c * angle_q for c in axis_q]
            # |v| error ~ angle error, direction error ~ axis error * |v|: both / sin(angle/2).
            d = max_diff(_marey.quat_to_rotvec(q), theirs_v) * math.sin(angle_q / 2) / (1 + angle_q)
            worst_from_q = max(worst_from_q, d)
    assert worst_to_q <= TOL_AXIS_ANGLE, f"rotvec_to_quat: {worst_to_q:.3g}"
    assert worst_to_m <= TOL_AXIS_ANGLE + TOL_QUAT_TO_MATRIX, f"rotvec_to_matrix: {worst_to_m:.3g}"
    assert worst_from_q <= TOL_AXIS_ANGLE, f"quat_to_rotvec (scaled): {worst_from_q:.3g}"


def test_euler_track_to_quat_matches_mathutils_and_is_sign_continuous(rng):
    """A Euler track through gimbal lock and past +-pi (the demo's case): per frame the same
    rotation as mathutils' Euler.to_quaternion(), and no sign flips between frames."""
    n = 2000
    angles = [f32((0.3 * math.sin(0.01 * i), -2.0 + 4.0 * i / n, 5.0 * math.cos(0.003 * i)))
              for i in range(n)]
    out = _marey.euler_track_to_quat(array("d", [c for a in angles for c in a]), "XYZ")
    assert len(out) == 4 * n
    for i, a in enumerate(angles):
        q = out[4 * i:4 * i + 4]
        assert quat_diff_up_to_sign(q, tuple(Euler(a, "XYZ").to_quaternion())) <= TOL_EULER_TO_QUAT
        if i:
            assert sum(x * y for x, y in zip(q, out[4 * i - 4:4 * i])) >= 0.0, f"sign flip at frame {i}"


def test_track_batches_match_mathutils_row_by_row(rng):
    """The add-on's track kernels (csrc/track.c) against mathutils, on Blender's layouts:
    axis-angle rows (angle, x, y, z) -> quaternions as Quaternion(axis, angle); quaternion
    channels normalized as Quaternion.normalized(); and quaternions -> continuous axis-angle rows
    that mathutils turns back into the same rotations."""
    n = 500
    aa, qs = array("d"), array("d")
    for _ in range(n):
        axis = random_axis(rng)
        angle = f32([rng.uniform(-TWO_PI, TWO_PI)])[0]
        aa.extend((angle,) + tuple(axis))
        qs.extend(f32([c * rng.uniform(0.5, 2.0) for c in random_quat(rng)]))
    ours = _marey.axis_angle_track_to_quat(aa)
    worst = max(quat_diff_up_to_sign(ours[4 * k:4 * k + 4], tuple(Quaternion(aa[4 * k + 1:4 * k + 4], aa[4 * k])))
                for k in range(n))
    assert worst <= TOL_AXIS_ANGLE, worst
    normed = _marey.pose_quat_normalize(qs)
    worst = max(max_diff(normed[4 * k:4 * k + 4], tuple(Quaternion(qs[4 * k:4 * k + 4]).normalized()))
                for k in range(n))
    assert worst <= 4 * FLT_EPS, worst
    unit = _marey.quat_make_continuous(normed)
    rows_aa = _marey.quat_track_to_axis_angle(unit)
    worst = max(quat_diff_up_to_sign(tuple(Quaternion(rows_aa[4 * k + 1:4 * k + 4], rows_aa[4 * k])),
                                     unit[4 * k:4 * k + 4]) for k in range(n))
    assert worst <= TOL_AXIS_ANGLE, worst
