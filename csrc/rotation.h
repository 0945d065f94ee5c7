/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * rotation.h -- quaternions, 3x3 rotation matrices, axis-angle and the exponential map, Euler
 * angles in all 12 orders, quaternion exp/log/pow, lerp/nlerp/slerp/squad, and batch loops.
 *
 * Conventions (marey.h): double; quat (w, x, y, z); radians; mat3 double[9] row-major acting on
 * column vectors (m[3*r + c]); Euler orders as mathutils ('XYZ' = Rz*Ry*Rx), angles stored as
 * Blender stores them (marey.h: by axis (x, y, z) for Tait-Bryan, (first, middle, last) for
 * proper orders). Names: mr_<type>_<verb>(inputs..., outputs...), outputs last (cglm's grammar).
 * static inline helpers cannot fail and check nothing (suffix _unchecked where a checked twin
 * exists); everything else returns an mr_status and writes its outputs only on MR_OK.
 * Outputs may alias inputs everywhere (every function reads all inputs before writing).
 *
 * Table of contents
 *   mr_math.h            (included) the inline vec3 / mat3 / quaternion helpers, MR_PI and the
 *                        epsilons MR_NORM_TINY, MR_ORTHO_EPS, MR_GIMBAL_EPS, MR_SLERP_EPS,
 *                        MR_SMALL_ANGLE (a matrix that fails MR_ORTHO_EPS is MR_ERR_NOT_ROTATION)
 *   quaternion checked   mr_quat_check_unit, mr_quat_normalize, mr_quat_inverse, mr_quat_rotate,
 *                        mr_quat_angle, mr_quat_to_mat3, mr_mat3_check_rotation, mr_mat3_to_quat
 *   axis-angle, exp map  mr_axis_angle_rotate (Rodrigues), mr_axis_angle_to_mat3,
 *                        mr_axis_angle_to_quat, mr_quat_to_axis_angle, mr_mat3_to_axis_angle,
 *                        mr_rotvec_to_mat3, mr_mat3_to_rotvec, mr_rotvec_to_quat, mr_quat_to_rotvec
 *   quaternion exp/log   mr_quat_exp, mr_quat_log, mr_quat_pow
 *   Euler angles         mr_euler_order, mr_euler_order_parse, mr_euler_order_name,
 *                        mr_euler_order_is_proper, mr_euler_to_mat3, mr_euler_to_quat,
 *                        mr_mat3_to_euler, mr_quat_to_euler, mr_euler_compatible
 *   interpolation        mr_lerp, mr_nlerp, mr_slerp, mr_slerp_pow,
 *                        mr_squad_control, mr_squad
 *   batches              mr_slerp_n, mr_euler_to_quat_n, mr_quat_to_euler_n, mr_quat_to_mat3_n,
 *                        mr_mat3_to_quat_n, mr_quat_make_continuous_n, mr_euler_track_to_quat_n,
 *                        mr_quat_track_to_euler_n
 *
 * Python mapping (addon/_marey.pyi): quat_mul -> mr_quat_mul, quat_to_matrix -> mr_quat_to_mat3,
 * matrix_to_quat -> mr_mat3_to_quat, rodrigues -> mr_axis_angle_rotate, matrix_to_euler(_info) ->
 * mr_mat3_to_euler, euler_compatible -> mr_euler_compatible, slerp_batch -> mr_slerp_n,
 * <name>_batch -> mr_<name>_n, euler_track_to_quat -> mr_euler_track_to_quat_n, etc.
 */
#ifndef MAREY_ROTATION_H
#define MAREY_ROTATION_H

#include <math.h>
#include <stddef.h>

#include "marey.h"
#include "mr_math.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---------------------------------------------------------------------------------------------
 * Quaternions and matrices, checked
 * ------------------------------------------------------------------------------------------- */

/* MR_OK if q is finite and | |q| - 1 | <= MR_UNIT_EPS; MR_ERR_ARG (NULL), MR_ERR_NONFINITE,
 * MR_ERR_NOT_UNIT otherwise. */
mr_status mr_quat_check_unit(const double q[4]);

/* out = q/|q|. MR_ERR_ZERO when |q| < MR_NORM_TINY. */
mr_status mr_quat_normalize(const double q[4], double out[4]);

/* out = q* / |q|^2 (any nonzero q). MR_ERR_ZERO when |q| < MR_NORM_TINY. */
mr_status mr_quat_inverse(const double q[4], double out[4]);

/* out = q v q^-1, q unit (checked). */
mr_status mr_quat_rotate(const double q[4], const double v[3], double out[3]);

/* The geodesic angle between the rotations of unit a and b, in [0, pi] (q and -q are the same
 * rotation): 2 atan2(|vec(a* b)|, |w(a* b)|), accurate near 0 and near pi. */
mr_status mr_quat_angle(const double a[4], const double b[4], double *angle);

/* The rotation matrix of a unit q (checked). */
mr_status mr_quat_to_mat3(const double q[4], double m[9]);

/* MR_OK if m is finite, orthonormal within MR_ORTHO_EPS and det m > 0; MR_ERR_NONFINITE or
 * MR_ERR_NOT_ROTATION otherwise (MR_ERR_ARG for NULL). */
mr_status mr_mat3_check_rotation(const double m[9]);

/* The unit quaternion of a rotation matrix (checked), with w >= 0 (for w == 0 the first nonzero
 * of x, y, z is positive). Shepperd's method: the largest of 4w^2, 4x^2, 4y^2, 4z^2 (from the
 * trace and the diagonal) is computed by a square root, the other three from off-diagonal sums
 * divided by it, so no square root of a small, cancelled number is ever taken (exact near 180
 * degrees). */
mr_status mr_mat3_to_quat(const double m[9], double q[4]);

/* ---------------------------------------------------------------------------------------------
 * Axis-angle and the exponential map. An axis need not be unit (it is normalized; a zero axis
 * is MR_ERR_ZERO). A rotation vector ("rotvec") is theta*n (any length; the zero vector is the
 * identity).
 * Huge finite inputs: an angle is never reduced by hand; libm's sin and cos reduce any finite
 * angle exactly. A rotation vector whose squared length overflows (components beyond ~1e154)
 * is scaled by its largest component first, so (1e160, 1e160, 0) is the finite rotation of angle
 * sqrt(2) 1e160 (mod 2 pi, as libm computes it) about (1, 1, 0)/sqrt(2); only a vector whose
 * length itself exceeds DBL_MAX (no finite angle) is MR_ERR_RANGE. The same for mr_quat_exp's
 * vector part and for mr_quat_pow's angle t phi (MR_ERR_RANGE once |t| phi exceeds DBL_MAX, e.g.
 * t = -1e308 with a half rotation angle phi above ~1.8).
 * ------------------------------------------------------------------------------------------- */

/* Rodrigues: out = cos(a) v + sin(a) n x v + (1 - cos(a)) (n.v) n, n = axis/|axis|. */
mr_status mr_axis_angle_rotate(const double axis[3], double angle, const double v[3],
                               double out[3]);

/* m = cos(a) I + sin(a) [n]x + (1 - cos(a)) n n^T. */
mr_status mr_axis_angle_to_mat3(const double axis[3], double angle, double m[9]);

/* q = [cos(a/2), sin(a/2) n]. */
mr_status mr_axis_angle_to_quat(const double axis[3], double angle, double q[4]);

/* Unit q (checked) -> unit axis and angle in [0, pi] (q and -q give the same answer). For the
 * identity (angle 0) the axis is (0, 1, 0), as Blender's quat_to_axis_angle. */
mr_status mr_quat_to_axis_angle(const double q[4], double axis[3], double *angle);

/* Rotation matrix (checked) -> unit axis and angle in [0, pi]; identity -> (0, 1, 0), 0. At
 * angle pi the axis comes from the symmetric part (n n^T = (M + I)/2, largest diagonal column),
 * its sign chosen so its first nonzero component is positive. */
mr_status mr_mat3_to_axis_angle(const double m[9], double axis[3], double *angle);

/* m = exp([v]x): Rodrigues with theta = |v|, sin(theta)/theta and (1-cos theta)/theta^2 by
 * Taylor series below MR_SMALL_ANGLE. MR_ERR_NONFINITE / MR_ERR_ARG, MR_ERR_RANGE only for
 * |v| > DBL_MAX (see above). */
mr_status mr_rotvec_to_mat3(const double v[3], double m[9]);

/* The log of a rotation matrix (checked): v = theta n with theta in [0, pi]; at theta = pi the
 * sign convention of mr_mat3_to_axis_angle. */
mr_status mr_mat3_to_rotvec(const double m[9], double v[3]);

/* q = [cos(|v|/2), sin(|v|/2) v/|v|] (Taylor series near 0); huge v as above (MR_ERR_RANGE
 * only for |v| > DBL_MAX). */
mr_status mr_rotvec_to_quat(const double v[3], double q[4]);

/* Unit q (checked) -> theta n with theta in [0, pi] (the shorter of q and -q). */
mr_status mr_quat_to_rotvec(const double q[4], double v[3]);

/* ---------------------------------------------------------------------------------------------
 * Quaternion exp, log, pow
 * ------------------------------------------------------------------------------------------- */

/* exp([w, v]) = e^w [cos|v|, sin|v| v/|v|] for any finite q (sin|v|/|v| by Taylor series near
 * 0). MR_ERR_RANGE if e^w overflows or |v| > DBL_MAX; a huge finite |v| as above. */
mr_status mr_quat_exp(const double q[4], double out[4]);

/* log of a unit q (checked) = [0, phi n] with q = [cos phi, sin phi n], phi = atan2(|v|, w) in
 * [0, pi] (phi is the HALF rotation angle; q and -q have different logs). For v = 0 and w = -1
 * (phi = pi, no axis) the axis is (1, 0, 0). */
mr_status mr_quat_log(const double q[4], double out[4]);

/* q^t = exp(t log q) for a unit q (checked), any finite t; MR_ERR_RANGE when the angle |t| phi
 * (phi = |log q|) exceeds DBL_MAX (huge finite angles are reduced by libm, as above). */
mr_status mr_quat_pow(const double q[4], double t, double out[4]);

/* ---------------------------------------------------------------------------------------------
 * Euler angles, 12 orders. The rotation about the first letter is applied first. Storage is
 * Blender's (marey.h): a Tait-Bryan triple e holds the angle about X in e[0], Y in e[1], Z in
 * e[2] whatever the order ('ZXY' e = Ry(e[1]) Rx(e[0]) Rz(e[2]), as mathutils.Euler(e, 'ZXY') and
 * pose_bone.rotation_euler); a proper triple is (first, middle, last): 'ZYZ' (a, b, c) =
 * Rz(c) Ry(b) Rz(a). Below, (a, b, c) are the angles of the first, middle and last letter, i.e.
 * (e[axis of letter 1], e[axis of letter 2], e[axis of letter 3]) for Tait-Bryan, and "the last
 * angle" is the one about the last letter's axis. compat triples are stored the same way.
 * ------------------------------------------------------------------------------------------- */

/* Same order (and, Tait-Bryan, same meaning) as Blender's eRotationModes XYZ..ZYX (1..6) minus
 * one, and as _marey.EULER_ORDERS. */
typedef enum mr_euler_order {
    MR_EULER_XYZ = 0, MR_EULER_XZY, MR_EULER_YXZ, MR_EULER_YZX, MR_EULER_ZXY, MR_EULER_ZYX,
    MR_EULER_XYX, MR_EULER_XZX, MR_EULER_YXY, MR_EULER_YZY, MR_EULER_ZXZ, MR_EULER_ZYZ,
    MR_EULER_COUNT
} mr_euler_order;

/* "XYZ" ... "ZYZ" (exactly three upper-case letters, as mathutils) -> order; MR_ERR_ARG for
 * NULL or an unknown name. */
mr_status mr_euler_order_parse(const char *name, mr_euler_order *order);

/* The 3-letter name of an order; NULL for a value outside the enum. */
const char *mr_euler_order_name(mr_euler_order order);

/* 1 for the six proper orders (first letter == last letter), 0 for Tait-Bryan. */
static inline int mr_euler_order_is_proper(mr_euler_order order)
{
    return order >= MR_EULER_XYX && order < MR_EULER_COUNT;
}

/* The rotation matrix of Euler angles e in an order. */
mr_status mr_euler_to_mat3(const double e[3], mr_euler_order order, double m[9]);

/* The unit quaternion of Euler angles, directly from the half-angle sines and cosines
 * (q = q_c q_b q_a expanded, no matrix). Same sign as mathutils' Euler.to_quaternion(). */
mr_status mr_euler_to_quat(const double e[3], mr_euler_order order, double q[4]);

/* Euler angles of a rotation matrix (checked). The rotation has two branches, (a, b, c) and
 * (a+pi, pi-b, c+pi) (Tait-Bryan) or (a+pi, -b, c+pi) (proper), each angle up to multiples of
 * 2 pi. Without compat (NULL), as mathutils' to_euler(order): both branches with every angle in
 * [-pi, pi], the one with the smaller |a| + |b| + |c| (ties: the one with |b| <= pi/2, resp.
 * b in [0, pi]); so a plain Tait-Bryan result has |a| + |b| + |c| <= 3 pi / 2, a proper one
 * |a| + |c| <= pi. With compat (a
 * previous triple): among all triples giving the rotation, the one closest to compat in the sum
 * of absolute differences (per angle the nearest 2 pi shift, then the closer branch). This is
 * mathutils' to_euler(order, compat) whenever compat is within pi of the answer per angle; farther
 * away Blender 3.x only unwraps differences above 5.1 rad (compatible_eul) and may return a
 * farther triple, never a closer one.
 * gimbal (may be NULL) is set to 1 in gimbal lock (see MR_GIMBAL_EPS), else 0. In lock, without
 * compat the last angle c is 0 and the first carries the whole sum/difference (as Blender);
 * with compat the determined combination is split evenly between a and c from compat's values
 * (the closest triple). */
mr_status mr_mat3_to_euler(const double m[9], mr_euler_order order, const double compat[3],
                           double e[3], int *gimbal);

/* The same from a unit quaternion (checked). */
mr_status mr_quat_to_euler(const double q[4], mr_euler_order order, const double compat[3],
                           double e[3], int *gimbal);

/* Among all triples giving the same rotation as e (both branches, 2 pi shifts) the one closest
 * to compat. (mathutils' Euler.make_compatible only shifts by 2 pi; this also switches branch.) */
mr_status mr_euler_compatible(const double e[3], mr_euler_order order, const double compat[3],
                              double out[3]);

/* ---------------------------------------------------------------------------------------------
 * Interpolation. Unit quaternion inputs are checked (MR_UNIT_EPS). "shortest" (nonzero) flips
 * q1 to -q1 when q0.q1 < 0, so the path is the short way round (the default everywhere).
 * ------------------------------------------------------------------------------------------- */

/* out = (1-t) a + t b for n-vectors (n >= 1); MR_ERR_NONFINITE on NaN. */
mr_status mr_lerp(const double *a, const double *b, size_t n, double t, double *out);

/* mr_slerp_weights (the weights alone, for callers with a cosine) is in mr_math.h. */

/* Normalized lerp of unit q0, q1. MR_ERR_ZERO if the lerp passes through 0 (q1 = -q0, t = 1/2,
 * shortest off). */
mr_status mr_nlerp(const double q0[4], const double q1[4], double t, int shortest, double out[4]);

/* (sin((1-t)W) q0 + sin(tW) q1) / sin W, W = angle between q0 and q1 (after the shortest flip),
 * lerp + normalize below MR_SLERP_EPS. Any finite t (extrapolates outside [0, 1]). Without
 * shortest, q1 = -q0 (W = pi, no unique great circle) is MR_ERR_RANGE. */
mr_status mr_slerp(const double q0[4], const double q1[4], double t, int shortest, double out[4]);

/* The same curve as (q1 q0^-1)^t q0 through mr_quat_pow (the seed's first form). */
mr_status mr_slerp_pow(const double q0[4], const double q1[4], double t, int shortest,
                       double out[4]);

/* Squad's inner control point at q: s = q exp(-(log(q^-1 q_next) + log(q^-1 q_prev))/4), with
 * q_prev and q_next first flipped to the hemisphere of q. */
mr_status mr_squad_control(const double q_prev[4], const double q[4], const double q_next[4],
                           double out[4]);

/* squad(q0, a, b, q1, t) = slerp(slerp(q0, q1, t), slerp(a, b, t), 2t(1-t)) (Shoemake), after
 * making the four sign-consistent: q1 flipped to q0's hemisphere, a to q0's, b to q1's. With
 * inputs that already are (as mr_squad_control and continuous keys give) nothing changes; the
 * flips make squad a function of the rotations (any input may be negated, the result is the
 * same rotation), so exactly opposite keys (q1 = -q0, the same rotation) are no longer a 0/0
 * without a great circle (that was MR_ERR_RANGE). The signs do not depend on t, so the curve
 * is smooth in t. MR_ERR_RANGE remains only for slerp(q0, q1, t) and slerp(a, b, t) exactly
 * opposite (controls about a half turn from their keys). One tie stays sign-dependent: keys
 * exactly a half turn apart as rotations (q0 . q1 == 0) have two equally short arcs, and the
 * stored signs pick one, as in slerp. Any finite t. */
mr_status mr_squad(const double q0[4], const double a[4], const double b[4], const double q1[4],
                   double t, double out[4]);

/* ---------------------------------------------------------------------------------------------
 * Batch loops (for the binding, which releases the GIL around them). Every one validates the
 * whole input before writing any output; on failure it returns the status of the first bad
 * element and, if bad_index is not NULL, stores that element's index there (n on success).
 * n = 0 is valid and does nothing. Arrays are packed: quats n*4, Euler n*3, matrices n*9,
 * scalars n. out may be the input array itself where sizes match (in place).
 * Speed: mr_slerp_n, mr_euler_to_quat_n and mr_quat_to_mat3_n work four elements at a time
 * (GCC/Clang vector extensions; on Linux x86-64 also an AVX2 clone chosen at load time): packed
 * elements are transposed to lane-wise vectors and back with shuffles, the validation pass is
 * vectorized too (rescanned by the scalar checks only on failure, so statuses and indices are
 * exact), slerp runs two blocks side by side to hide its long dependency chain, and sincos and
 * atan are polynomials in place of libm (~1 ulp). Results are bit-identical to the scalar
 * mr_slerp, mr_euler_to_quat and mr_quat_to_mat3 on every machine (tests/c checks).
 * ------------------------------------------------------------------------------------------- */

/* out[i] = slerp(q0[i], q1[i], t[i]), shortest way. */
mr_status mr_slerp_n(const double *q0, const double *q1, const double *t, size_t n, double *out,
                     size_t *bad_index);

/* n Euler triples -> n quaternions (each as mr_euler_to_quat; not made sign-continuous). */
mr_status mr_euler_to_quat_n(const double *e, mr_euler_order order, size_t n, double *out,
                             size_t *bad_index);

/* n unit quaternions -> n Euler triples, element 0 compatible with compat (or plain if NULL),
 * element i compatible with element i-1's result. */
mr_status mr_quat_to_euler_n(const double *q, mr_euler_order order, const double compat[3],
                             size_t n, double *out, size_t *bad_index);

/* n unit quaternions -> n row-major matrices. */
mr_status mr_quat_to_mat3_n(const double *q, size_t n, double *out, size_t *bad_index);

/* n rotation matrices -> n quaternions (w >= 0, not sign-continuous). */
mr_status mr_mat3_to_quat_n(const double *m, size_t n, double *out, size_t *bad_index);

/* out[0] = q[0]; out[i] = -q[i] when q[i] . out[i-1] < 0, else q[i]. Inputs must be finite and
 * nonzero (MR_NORM_TINY); unit-ness is not required. In place allowed. */
mr_status mr_quat_make_continuous_n(const double *q, size_t n, double *out, size_t *bad_index);

/* A Euler track -> sign-continuous unit quaternions (mr_euler_to_quat then make_continuous). */
mr_status mr_euler_track_to_quat_n(const double *e, mr_euler_order order, size_t n, double *out,
                                   size_t *bad_index);

/* A quaternion track -> a Euler track without 2 pi jumps or branch flips: frame 0 compatible
 * with compat (plain if NULL), frame i with frame i-1 (the same as mr_quat_to_euler_n; named for
 * the track use). */
mr_status mr_quat_track_to_euler_n(const double *q, mr_euler_order order, const double compat[3],
                                   size_t n, double *out, size_t *bad_index);

#ifdef __cplusplus
}
#endif

#endif /* MAREY_ROTATION_H */
