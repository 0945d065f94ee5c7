/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * mr_math.h -- the one math base of the core: static inline vec3 / mat3 / mat4 / quaternion
 * helpers, one pi and the named small-value epsilons. Every part of csrc/ (rotation, interp,
 * skeleton, ik) and the C tests use these and nothing else; no file keeps a private copy.
 *
 * Conventions (marey.h): double; quaternions (w, x, y, z); mat3 double[9] and mat4 double[16]
 * row-major acting on column vectors (m[3*r + c], m[4*r + c]). Helpers here cannot fail and check
 * nothing (suffix _unchecked where rotation.h has a checked twin); outputs may alias inputs
 * (every helper reads all inputs before writing) unless a comment says otherwise.
 *
 * Table of contents
 *   constants   MR_PI, MR_TWO_PI, MR_NORM_TINY, MR_ORTHO_EPS, MR_GIMBAL_EPS, MR_SLERP_EPS,
 *               MR_SMALL_ANGLE, MR_NORMALIZE_TINY_SQ
 *   scalars     mr_clamp, mr_finite_n
 *   vec3        mr_vec3_add, mr_vec3_sub, mr_vec3_scale, mr_vec3_dot, mr_vec3_cross, mr_vec3_norm,
 *               mr_vec3_normalize_min
 *   mat3 / mat4 mr_mat3_identity, mr_mat3_mul, mr_mat3_transpose, mr_mat3_mul_vec3, mr_mat3_det,
 *               mr_mat3_inverse_unchecked, mr_mat3_col_get, mr_mat3_col_set, mr_mat3_col_len,
 *               mr_mat3_col_scale, mr_mat4_to_mat3, mr_mat4_rotation
 *   quaternion  mr_quat_identity, mr_quat_mul, mr_quat_conjugate, mr_quat_dot, mr_quat_norm,
 *               mr_quat_align, mr_quat_normalize_unchecked, mr_quat_rotate_unchecked,
 *               mr_quat_to_mat3_unchecked, mr_mat3_to_quat_unchecked (Shepperd),
 *               mr_mat4_to_quat_unchecked, mr_rotvec_to_quat_unchecked,
 *               mr_quat_to_rotvec_unchecked, mr_quat_from_unit_axis_angle_unchecked
 *   slerp       mr_slerp_weights (rotation.h's mr_slerp is the one slerp)
 */
#ifndef MAREY_MR_MATH_H
#define MAREY_MR_MATH_H

#include <math.h>
#include <stddef.h>

#include "marey.h"

/* ---------------------------------------------------------------------------------------------
 * Constants
 * ------------------------------------------------------------------------------------------- */

/* pi to double precision (M_PI is POSIX, not strict C11). */
#define MR_PI 3.14159265358979323846
#define MR_TWO_PI (2.0 * MR_PI)

/* A quaternion or vector whose norm is below this is "zero" (MR_ERR_ZERO): components below
 * ~1e-154 square to below DBL_MIN and the computed norm loses accuracy (denormals) or underflows
 * to 0; 1e-100 keeps every accepted square >= 1e-200, so the norm of an accepted value is exact
 * to the last bits, and no real rotation data is anywhere near it. */
#define MR_NORM_TINY 1e-100

/* A matrix is a rotation when every entry of M^T M - I is within this of 0 and det M > 0. The same
 * reasoning as MR_UNIT_EPS: matrices that went through Blender's float storage pass, sheared or
 * scaled matrices (errors >= 1e-4 in practice) do not. */
#define MR_ORTHO_EPS 1e-5

/* Gimbal lock: the middle Euler angle within this (radians) of +-pi/2 (Tait-Bryan) or of 0 / pi
 * (proper), measured as |cos(middle)| (resp. |sin(middle)|) < MR_GIMBAL_EPS. There only the sum
 * (or difference) of the first and last angles is determined. Kept small because inside the band
 * the deterministic split moves the matrix by up to ~MR_GIMBAL_EPS; outside it the conversion is
 * exact to rounding (the last angle is derived from the first, so their noise cancels). */
#define MR_GIMBAL_EPS 1e-9

/* Slerp falls back to normalized lerp when the angle between the endpoints is below this:
 * sin(W) ~ W there, and the slerp weights sin((1-t)W)/sin W ~ (1-t) agree with lerp's to
 * ~W^2/6 ~ 1.7e-13, below the rounding of the weights themselves. (Blender's interp_dot_slerp
 * uses the same fallback in single precision.) */
#define MR_SLERP_EPS 1e-6

/* Below this angle the exp/log maps use Taylor series for sin(x)/x, (1-cos x)/x^2 and
 * atan(x)/x: with x < 1e-4 the first neglected terms (x^4/120, x^4/720, x^4/5) are < 2e-17
 * relative, below double rounding. The closed forms are 0/0 at x = 0 and 1 - cos x cancels
 * (~eps/x^2 relative error); the series avoid both. */
#define MR_SMALL_ANGLE 1e-4

/* Blender's normalize_v3_v3 threshold on the SQUARED length (1e-35f in BLI_math_vector): below it
 * the result is the zero vector. FK follows Blender's rules, so it keeps Blender's threshold. */
#define MR_NORMALIZE_TINY_SQ 1e-35

/* ---------------------------------------------------------------------------------------------
 * scalars
 * ------------------------------------------------------------------------------------------- */

static inline double mr_clamp(double x, double lo, double hi)
{
    return x < lo ? lo : (x > hi ? hi : x);
}

/* 1 when the n values are all finite. */
static inline int mr_finite_n(const double *v, size_t n)
{
    for (size_t i = 0; i < n; i++)
        if (!isfinite(v[i]))
            return 0;
    return 1;
}

/* ---------------------------------------------------------------------------------------------
 * vec3
 * ------------------------------------------------------------------------------------------- */

static inline void mr_vec3_add(const double a[3], const double b[3], double out[3])
{
    out[0] = a[0] + b[0]; out[1] = a[1] + b[1]; out[2] = a[2] + b[2];
}

static inline void mr_vec3_sub(const double a[3], const double b[3], double out[3])
{
    out[0] = a[0] - b[0]; out[1] = a[1] - b[1]; out[2] = a[2] - b[2];
}

static inline void mr_vec3_scale(const double a[3], double s, double out[3])
{
    out[0] = a[0] * s; out[1] = a[1] * s; out[2] = a[2] * s;
}

static inline double mr_vec3_dot(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/* out = a x b. */
static inline void mr_vec3_cross(const double a[3], const double b[3], double out[3])
{
    double x = a[1] * b[2] - a[2] * b[1];
    double y = a[2] * b[0] - a[0] * b[2];
    double z = a[0] * b[1] - a[1] * b[0];
    out[0] = x; out[1] = y; out[2] = z;
}

static inline double mr_vec3_norm(const double a[3])
{
    return sqrt(mr_vec3_dot(a, a));
}

/* out = v / |v| and returns |v|, when |v|^2 > min_sq; otherwise out = 0 and returns 0 (Blender's
 * normalize_v3_v3 with min_sq = MR_NORMALIZE_TINY_SQ). */
static inline double mr_vec3_normalize_min(const double v[3], double min_sq, double out[3])
{
    double d = mr_vec3_dot(v, v);
    if (d > min_sq) {
        d = sqrt(d);
        out[0] = v[0] / d; out[1] = v[1] / d; out[2] = v[2] / d;
        return d;
    }
    out[0] = out[1] = out[2] = 0.0;
    return 0.0;
}

/* ---------------------------------------------------------------------------------------------
 * mat3 and mat4
 * ------------------------------------------------------------------------------------------- */

static inline void mr_mat3_identity(double out[9])
{
    for (int i = 0; i < 9; i++)
        out[i] = (i % 4 == 0) ? 1.0 : 0.0;
}

/* out = a * b. */
static inline void mr_mat3_mul(const double a[9], const double b[9], double out[9])
{
    double r[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            r[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
    for (int i = 0; i < 9; i++)
        out[i] = r[i];
}

/* out = m^T. */
static inline void mr_mat3_transpose(const double m[9], double out[9])
{
    double r[9] = {m[0], m[3], m[6], m[1], m[4], m[7], m[2], m[5], m[8]};
    for (int i = 0; i < 9; i++)
        out[i] = r[i];
}

/* out = m v. */
static inline void mr_mat3_mul_vec3(const double m[9], const double v[3], double out[3])
{
    double x = m[0] * v[0] + m[1] * v[1] + m[2] * v[2];
    double y = m[3] * v[0] + m[4] * v[1] + m[5] * v[2];
    double z = m[6] * v[0] + m[7] * v[1] + m[8] * v[2];
    out[0] = x; out[1] = y; out[2] = z;
}

static inline double mr_mat3_det(const double m[9])
{
    return m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) +
           m[2] * (m[3] * m[7] - m[4] * m[6]);
}

/* out = m^-1 by cofactors (a true inverse, not a transpose: float-stored rests are orthonormal
 * only to ~1e-7). Returns 0 (out untouched) for a singular or non-finite determinant, else 1. */
static inline int mr_mat3_inverse_unchecked(const double m[9], double out[9])
{
    double d = mr_mat3_det(m);
    if (d == 0.0 || !isfinite(d))
        return 0;
    double id = 1.0 / d;
    double r[9] = {
        (m[4] * m[8] - m[5] * m[7]) * id, (m[2] * m[7] - m[1] * m[8]) * id,
        (m[1] * m[5] - m[2] * m[4]) * id, (m[5] * m[6] - m[3] * m[8]) * id,
        (m[0] * m[8] - m[2] * m[6]) * id, (m[2] * m[3] - m[0] * m[5]) * id,
        (m[3] * m[7] - m[4] * m[6]) * id, (m[1] * m[6] - m[0] * m[7]) * id,
        (m[0] * m[4] - m[1] * m[3]) * id,
    };
    for (int i = 0; i < 9; i++)
        out[i] = r[i];
    return 1;
}

/* Column c of m (Blender's axis c: Blender stores mat[col][row]). */
static inline void mr_mat3_col_get(const double m[9], int c, double v[3])
{
    v[0] = m[c]; v[1] = m[3 + c]; v[2] = m[6 + c];
}

static inline void mr_mat3_col_set(double m[9], int c, const double v[3])
{
    m[c] = v[0]; m[3 + c] = v[1]; m[6 + c] = v[2];
}

static inline double mr_mat3_col_len(const double m[9], int c)
{
    return sqrt(m[c] * m[c] + m[3 + c] * m[3 + c] + m[6 + c] * m[6 + c]);
}

static inline void mr_mat3_col_scale(double m[9], int c, double f)
{
    m[c] *= f; m[3 + c] *= f; m[6 + c] *= f;
}

/* The upper-left 3x3 of a 4x4. */
static inline void mr_mat4_to_mat3(const double m[16], double out[9])
{
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++)
            out[3 * r + c] = m[4 * r + c];
}

/* The rotation part of a 4x4 pose matrix: its 3x3 with every column normalized (drops the bone's
 * scale; a zero column stays zero). */
static inline void mr_mat4_rotation(const double m[16], double r[9])
{
    for (int c = 0; c < 3; c++) {
        double a = m[c], b = m[4 + c], d = m[8 + c];
        double n = sqrt(a * a + b * b + d * d);
        n = n > 0.0 ? 1.0 / n : 0.0;
        r[c] = a * n; r[3 + c] = b * n; r[6 + c] = d * n;
    }
}

/* ---------------------------------------------------------------------------------------------
 * Quaternions
 * ------------------------------------------------------------------------------------------- */

static inline void mr_quat_identity(double out[4])
{
    out[0] = 1.0; out[1] = 0.0; out[2] = 0.0; out[3] = 0.0;
}

/* out = a b = [sa sb - va.vb, sa vb + sb va + va x vb] (a applied after b as rotations). */
static inline void mr_quat_mul(const double a[4], const double b[4], double out[4])
{
    double w = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
    double x = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
    double y = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
    double z = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
    out[0] = w; out[1] = x; out[2] = y; out[3] = z;
}

/* out = q* = [w, -v]. */
static inline void mr_quat_conjugate(const double q[4], double out[4])
{
    out[0] = q[0]; out[1] = -q[1]; out[2] = -q[2]; out[3] = -q[3];
}

static inline double mr_quat_dot(const double a[4], const double b[4])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3];
}

static inline double mr_quat_norm(const double q[4])
{
    return sqrt(mr_quat_dot(q, q));
}

/* out = q, negated if it is on the other hemisphere from ref (q . ref < 0): the same rotation,
 * the sign closest to ref. */
static inline void mr_quat_align(const double q[4], const double ref[4], double out[4])
{
    double s = mr_quat_dot(q, ref) < 0.0 ? -1.0 : 1.0;
    for (int i = 0; i < 4; i++)
        out[i] = s * q[i];
}

/* Blender's normalize_qt_qt: out = q / |q| (times the reciprocal, as Blender), and (0, 1, 0, 0),
 * a half turn about X, for a zero quaternion (mr_quat_normalize is the checked twin, which
 * refuses zero). */
static inline void mr_quat_normalize_unchecked(const double q[4], double out[4])
{
    double d = mr_quat_dot(q, q);
    if (d > 0.0) {
        d = 1.0 / sqrt(d);
        out[0] = q[0] * d; out[1] = q[1] * d; out[2] = q[2] * d; out[3] = q[3] * d;
    } else {
        out[1] = 1.0;
        out[0] = out[2] = out[3] = 0.0;
    }
}

/* out = q v q^-1 for a unit q, as v + 2w (u x v) + 2 u x (u x v) with u = vec(q) (15 mul,
 * cheaper than two products). */
static inline void mr_quat_rotate_unchecked(const double q[4], const double v[3], double out[3])
{
    const double u[3] = {q[1], q[2], q[3]};
    double t[3], s[3];
    mr_vec3_cross(u, v, t);
    t[0] *= 2.0; t[1] *= 2.0; t[2] *= 2.0;
    mr_vec3_cross(u, t, s);
    out[0] = v[0] + q[0] * t[0] + s[0];
    out[1] = v[1] + q[0] * t[1] + s[1];
    out[2] = v[2] + q[0] * t[2] + s[2];
}

/* The rotation matrix of q / |q| straight from q: the unit formula with 2 replaced by f = 2 / |q|^2,
 * so no square root and a slightly non-unit q still gives an orthonormal matrix to first order.
 * fx = f x, ...: 12 products instead of 18. A zero quaternion gives the half turn about X, as
 * Blender's normalize_qt makes of it (checked inputs never hold one). */
static inline void mr_quat_to_mat3_unchecked(const double q[4], double m[9])
{
    static const double half_turn_x[4] = {0.0, 1.0, 0.0, 0.0};
    double d = mr_quat_dot(q, q);
    if (!(d > 0.0)) {
        q = half_turn_x;
        d = 1.0;
    }
    double f = 2.0 / d;
    double w = q[0], x = q[1], y = q[2], z = q[3];
    double fx = f * x, fy = f * y, fz = f * z;
    double xx = fx * x, yy = fy * y, zz = fz * z;
    double xy = fx * y, xz = fx * z, yz = fy * z;
    double wx = fx * w, wy = fy * w, wz = fz * w;
    m[0] = 1.0 - yy - zz; m[1] = xy - wz;       m[2] = xz + wy;
    m[3] = xy + wz;       m[4] = 1.0 - xx - zz; m[5] = yz - wx;
    m[6] = xz - wy;       m[7] = yz + wx;       m[8] = 1.0 - xx - yy;
}

/* The unit quaternion of a rotation matrix (no check), w >= 0 (for w == 0 the first nonzero of
 * x, y, z positive, so the answer is a function of the matrix). Shepperd's method: the largest
 * of 4w^2 = 1 + tr, 4x^2 = 1 + m00 - m11 - m22, ... (>= 1 for a rotation, since the four sum
 * to 4) comes from a square root, the other three from off-diagonal sums divided by it, so no
 * square root of a small, cancelled number is taken (exact near 180 degrees); then renormalized:
 * a matrix within MR_ORTHO_EPS of orthonormal gives |q| within ~MR_ORTHO_EPS of 1, and the
 * nearest unit quaternion is the useful answer. */
static inline void mr_mat3_to_quat_unchecked(const double m[9], double q[4])
{
    double tr = m[0] + m[4] + m[8];
    double c0 = tr, c1 = m[0] - m[4] - m[8], c2 = m[4] - m[0] - m[8], c3 = m[8] - m[0] - m[4];
    double w, x, y, z, s;
    if (c0 >= c1 && c0 >= c2 && c0 >= c3) {
        s = 2.0 * sqrt(1.0 + c0); /* = 4w */
        w = 0.25 * s;
        x = (m[7] - m[5]) / s;
        y = (m[2] - m[6]) / s;
        z = (m[3] - m[1]) / s;
    } else if (c1 >= c2 && c1 >= c3) {
        s = 2.0 * sqrt(1.0 + c1); /* = 4x */
        x = 0.25 * s;
        w = (m[7] - m[5]) / s;
        y = (m[1] + m[3]) / s;
        z = (m[2] + m[6]) / s;
    } else if (c2 >= c3) {
        s = 2.0 * sqrt(1.0 + c2); /* = 4y */
        y = 0.25 * s;
        w = (m[2] - m[6]) / s;
        x = (m[1] + m[3]) / s;
        z = (m[5] + m[7]) / s;
    } else {
        s = 2.0 * sqrt(1.0 + c3); /* = 4z */
        z = 0.25 * s;
        w = (m[3] - m[1]) / s;
        x = (m[2] + m[6]) / s;
        y = (m[5] + m[7]) / s;
    }
    int flip = w < 0.0 || (w == 0.0 && (x < 0.0 || (x == 0.0 && (y < 0.0 || (y == 0.0 && z < 0.0)))));
    if (flip) {
        w = -w; x = -x; y = -y; z = -z;
    }
    double n = 1.0 / sqrt(w * w + x * x + y * y + z * z);
    q[0] = w * n; q[1] = x * n; q[2] = y * n; q[3] = z * n;
}

/* The quaternion of a 4x4 pose matrix's rotation (mr_mat4_rotation, then Shepperd). */
static inline void mr_mat4_to_quat_unchecked(const double m[16], double q[4])
{
    double r[9];
    mr_mat4_rotation(m, r);
    mr_mat3_to_quat_unchecked(r, q);
}

/* exp of the rotation vector v = theta n: [cos(theta/2), sin(theta/2) n]; sin(theta/2)/theta by
 * its series 1/2 (1 - h^2/6), h = theta/2, below MR_SMALL_ANGLE (0/0 at 0). No range reduction:
 * rotation.h's mr_rotvec_to_quat handles huge vectors. */
static inline void mr_rotvec_to_quat_unchecked(const double v[3], double q[4])
{
    double th = mr_vec3_norm(v);
    double h = 0.5 * th;
    double f = th < MR_SMALL_ANGLE ? 0.5 * (1.0 - h * h / 6.0) : sin(h) / th;
    double w = cos(h);
    q[1] = f * v[0]; q[2] = f * v[1]; q[3] = f * v[2];
    q[0] = w;
}

/* [cos(angle/2), sin(angle/2) n] for a unit axis n (rotation.h's mr_axis_angle_to_quat checks
 * and normalizes the axis first). */
static inline void mr_quat_from_unit_axis_angle_unchecked(const double n[3], double angle, double q[4])
{
    double s = sin(0.5 * angle);
    q[0] = cos(0.5 * angle); q[1] = s * n[0]; q[2] = s * n[1]; q[3] = s * n[2];
}

/* Unit q (any sign) -> theta n with theta in [0, pi] (the hemisphere w >= 0). theta / sin(theta/2)
 * = 2 atan2(s, w) / s; below MR_SMALL_ANGLE by the series 2/w (1 - (s/w)^2 / 3) (w ~ 1 there). */
static inline void mr_quat_to_rotvec_unchecked(const double q[4], double v[3])
{
    double sg = q[0] < 0.0 ? -1.0 : 1.0;
    double w = sg * q[0];
    double x = sg * q[1], y = sg * q[2], z = sg * q[3];
    double s = sqrt(x * x + y * y + z * z); /* sin(theta/2) */
    double f;                               /* theta / s */
    if (s < MR_SMALL_ANGLE) {
        double r = s / w;
        f = 2.0 / w * (1.0 - r * r / 3.0);
    } else {
        f = 2.0 * atan2(s, w) / s;
    }
    v[0] = f * x; v[1] = f * y; v[2] = f * z;
}

/* ---------------------------------------------------------------------------------------------
 * Slerp
 * ------------------------------------------------------------------------------------------- */

/* The slerp weights (w0, w1) for cos W = c (c in [-1, 1], clamped) at t:
 * w0 = sin((1-t)W)/sin W, w1 = sin(tW)/sin W; below MR_SLERP_EPS (|W| tiny) the lerp weights
 * (1-t, t). The caller normalizes the lerp fallback (as Blender's interp_dot_slerp). W is the
 * angle between the two quaternions (half the rotation angle). */
static inline void mr_slerp_weights(double c, double t, double w[2])
{
    if (c > 1.0)
        c = 1.0;
    if (c < -1.0)
        c = -1.0;
    double s = sqrt((1.0 - c) * (1.0 + c)); /* sin W, accurate near both ends */
    if (s < MR_SLERP_EPS) {
        /* LERP: endpoints (nearly) equal; slerp's weights tend to lerp's. (c ~ -1, endpoints
         * opposite, is a 0/0 the caller avoids with shortest; lerp weights keep it finite.) */
        w[0] = 1.0 - t;
        w[1] = t;
        return;
    }
    double omega = atan2(s, c);
    w[0] = sin((1.0 - t) * omega) / s;
    w[1] = sin(t * omega) / s;
}

#endif /* MAREY_MR_MATH_H */
