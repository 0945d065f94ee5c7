/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * rotation.c -- quaternions, rotation matrices, axis-angle, exp/log, Euler angles (12 orders),
 * slerp/squad (the batch loops: rotation_batch.c). Declarations and conventions: rotation.h; the
 * helpers both files share: rotation_internal.h.
 */
#include "rotation_internal.h"

#include <float.h>
#include <math.h>
#include <string.h>


/* ---------------------------------------------------------------------------------------------
 * Small internal helpers
 * ------------------------------------------------------------------------------------------- */

mr_status mr_rot_check_rotation(const double m[9])
{
    if (!finite9(m))
        return MR_ERR_NONFINITE;
    /* M^T M - I, entry (i, j) = column i . column j - delta_ij */
    for (int i = 0; i < 3; i++) {
        for (int j = i; j < 3; j++) {
            double d = m[i] * m[j] + m[3 + i] * m[3 + j] + m[6 + i] * m[6 + j];
            if (fabs(d - (i == j ? 1.0 : 0.0)) > MR_ORTHO_EPS)
                return MR_ERR_NOT_ROTATION;
        }
    }
    /* Orthonormal, so det = +-1: the sign separates rotations from reflections. */
    double det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6])
               + m[2] * (m[3] * m[7] - m[4] * m[6]);
    if (det <= 0.0)
        return MR_ERR_NOT_ROTATION;
    return MR_OK;
}

/* x shifted by a multiple of 2 pi to lie nearest to ref. */
static inline double wrap_near(double x, double ref)
{
    return x + MR_TWO_PI * floor((ref - x) / MR_TWO_PI + 0.5);
}

/* x wrapped into [-pi, pi). */
static inline double wrap_pi(double x)
{
    return x - MR_TWO_PI * floor(x / MR_TWO_PI + 0.5);
}

/* ---------------------------------------------------------------------------------------------
 * Quaternions and matrices, checked
 * ------------------------------------------------------------------------------------------- */

mr_status mr_quat_check_unit(const double q[4])
{
    if (q == NULL)
        return MR_ERR_ARG;
    return check_unit_quat(q);
}

mr_status mr_quat_normalize(const double q[4], double out[4])
{
    if (q == NULL || out == NULL)
        return MR_ERR_ARG;
    if (!finite4(q))
        return MR_ERR_NONFINITE;
    double n = mr_quat_norm(q);
    if (!(n >= MR_NORM_TINY))
        return MR_ERR_ZERO;
    /* |q| may overflow for components near DBL_MAX; then n = inf and the result would be 0. */
    if (!isfinite(n))
        return MR_ERR_RANGE;
    double s = 1.0 / n;
    for (int i = 0; i < 4; i++)
        out[i] = q[i] * s;
    return MR_OK;
}

mr_status mr_quat_inverse(const double q[4], double out[4])
{
    if (q == NULL || out == NULL)
        return MR_ERR_ARG;
    if (!finite4(q))
        return MR_ERR_NONFINITE;
    double n2 = mr_quat_dot(q, q);
    if (!(n2 >= MR_NORM_TINY * MR_NORM_TINY))
        return MR_ERR_ZERO;
    if (!isfinite(n2))
        return MR_ERR_RANGE;
    double s = 1.0 / n2;
    out[0] = q[0] * s;
    out[1] = -q[1] * s;
    out[2] = -q[2] * s;
    out[3] = -q[3] * s;
    return MR_OK;
}

mr_status mr_quat_rotate(const double q[4], const double v[3], double out[3])
{
    if (q == NULL || v == NULL || out == NULL)
        return MR_ERR_ARG;
    mr_status st = check_unit_quat(q);
    if (st)
        return st;
    if (!finite3(v))
        return MR_ERR_NONFINITE;
    mr_quat_rotate_unchecked(q, v, out);
    return MR_OK;
}

mr_status mr_quat_angle(const double a[4], const double b[4], double *angle)
{
    if (a == NULL || b == NULL || angle == NULL)
        return MR_ERR_ARG;
    mr_status st = check_unit_quat(a);
    if (st)
        return st;
    if ((st = check_unit_quat(b)))
        return st;
    double ac[4], r[4];
    mr_quat_conjugate(a, ac);
    mr_quat_mul(ac, b, r);
    double s = sqrt(r[1] * r[1] + r[2] * r[2] + r[3] * r[3]);
    *angle = 2.0 * atan2(s, fabs(r[0]));
    return MR_OK;
}

mr_status mr_quat_to_mat3(const double q[4], double m[9])
{
    if (q == NULL || m == NULL)
        return MR_ERR_ARG;
    mr_status st = check_unit_quat(q);
    if (st)
        return st;
    mr_quat_to_mat3_unchecked(q, m);
    return MR_OK;
}

mr_status mr_mat3_check_rotation(const double m[9])
{
    if (m == NULL)
        return MR_ERR_ARG;
    return mr_rot_check_rotation(m);
}

mr_status mr_mat3_to_quat(const double m[9], double q[4])
{
    if (m == NULL || q == NULL)
        return MR_ERR_ARG;
    mr_status st = mr_rot_check_rotation(m);
    if (st)
        return st;
    mr_mat3_to_quat_unchecked(m, q);
    return MR_OK;
}

/* ---------------------------------------------------------------------------------------------
 * Axis-angle and the exponential map
 * ------------------------------------------------------------------------------------------- */

/* Huge finite vectors (rotation.h): |v| overflows once a component's square does (~1e154), so
 * then the angle is measured on v scaled by its largest component first: th = s |v/s| is exact
 * to rounding up to DBL_MAX. A vector whose length itself exceeds DBL_MAX has no finite angle:
 * 0 (the caller's MR_ERR_RANGE). Otherwise n = unit direction, *th the angle, 1. */
static int huge_rotvec(const double v[3], double *th, double n[3])
{
    double s = fmax(fabs(v[0]), fmax(fabs(v[1]), fabs(v[2])));
    double u[3] = {v[0] / s, v[1] / s, v[2] / s};
    double l = mr_vec3_norm(u);
    *th = s * l;
    if (!isfinite(*th))
        return 0;
    n[0] = u[0] / l; n[1] = u[1] / l; n[2] = u[2] / l;
    return 1;
}

/* n = axis/|axis| (checked finite and nonzero). */
static mr_status unit_axis(const double axis[3], double n[3])
{
    if (!finite3(axis))
        return MR_ERR_NONFINITE;
    double len = mr_vec3_norm(axis);
    if (!(len >= MR_NORM_TINY))
        return MR_ERR_ZERO;
    if (!isfinite(len))
        return MR_ERR_RANGE;
    n[0] = axis[0] / len; n[1] = axis[1] / len; n[2] = axis[2] / len;
    return MR_OK;
}

/* The checks of an (axis, angle) input: n = axis/|axis| (unit_axis), then a finite angle. */
static mr_status unit_axis_angle(const double axis[3], double angle, double n[3])
{
    mr_status st = unit_axis(axis, n);
    if (st)
        return st;
    if (!isfinite(angle))
        return MR_ERR_NONFINITE;
    return MR_OK;
}

/* m = c I + s [n]x + k n n^T with k = 1 - c (given separately, computed without cancellation). */
static void rodrigues_mat3(const double n[3], double c, double s, double k, double m[9])
{
    m[0] = c + k * n[0] * n[0];
    m[1] = k * n[0] * n[1] - s * n[2];
    m[2] = k * n[0] * n[2] + s * n[1];
    m[3] = k * n[1] * n[0] + s * n[2];
    m[4] = c + k * n[1] * n[1];
    m[5] = k * n[1] * n[2] - s * n[0];
    m[6] = k * n[2] * n[0] - s * n[1];
    m[7] = k * n[2] * n[1] + s * n[0];
    m[8] = c + k * n[2] * n[2];
}

mr_status mr_axis_angle_rotate(const double axis[3], double angle, const double v[3],
                               double out[3])
{
    if (axis == NULL || v == NULL || out == NULL)
        return MR_ERR_ARG;
    double n[3];
    mr_status st = unit_axis_angle(axis, angle, n);
    if (st)
        return st;
    if (!finite3(v))
        return MR_ERR_NONFINITE;
    double c = cos(angle), s = sin(angle);
    double h = sin(0.5 * angle);
    double k = 2.0 * h * h; /* 1 - cos, without cancellation near 0 */
    double nxv[3];
    mr_vec3_cross(n, v, nxv);
    double nv = mr_vec3_dot(n, v);
    double r[3];
    for (int i = 0; i < 3; i++)
        r[i] = c * v[i] + s * nxv[i] + k * nv * n[i];
    out[0] = r[0]; out[1] = r[1]; out[2] = r[2];
    return MR_OK;
}

mr_status mr_axis_angle_to_mat3(const double axis[3], double angle, double m[9])
{
    if (axis == NULL || m == NULL)
        return MR_ERR_ARG;
    double n[3];
    mr_status st = unit_axis_angle(axis, angle, n);
    if (st)
        return st;
    double h = sin(0.5 * angle);
    rodrigues_mat3(n, cos(angle), sin(angle), 2.0 * h * h, m);
    return MR_OK;
}

mr_status mr_axis_angle_to_quat(const double axis[3], double angle, double q[4])
{
    if (axis == NULL || q == NULL)
        return MR_ERR_ARG;
    double n[3];
    mr_status st = unit_axis_angle(axis, angle, n);
    if (st)
        return st;
    double s = sin(0.5 * angle);
    q[0] = cos(0.5 * angle);
    q[1] = s * n[0]; q[2] = s * n[1]; q[3] = s * n[2];
    return MR_OK;
}

mr_status mr_quat_to_rotvec(const double q[4], double v[3])
{
    if (q == NULL || v == NULL)
        return MR_ERR_ARG;
    mr_status st = check_unit_quat(q);
    if (st)
        return st;
    mr_quat_to_rotvec_unchecked(q, v);
    return MR_OK;
}

/* A checked rotation matrix -> theta n, theta in [0, pi], through Shepperd's quaternion. */
static void mat3_to_rotvec_unchecked(const double m[9], double v[3])
{
    double q[4];
    mr_mat3_to_quat_unchecked(m, q);
    mr_quat_to_rotvec_unchecked(q, v);
}

/* rotvec v = theta n -> unit axis, angle; the zero vector -> (0, 1, 0), 0 (Blender). For the
 * angle pi (from w == 0) the axis has the sign of the quaternion, whose first nonzero component
 * is positive (mat3_to_quat_unchecked). */
static void rotvec_to_axis_angle(const double v[3], double axis[3], double *angle)
{
    double th = mr_vec3_norm(v);
    if (th == 0.0) {
        axis[0] = 0.0; axis[1] = 1.0; axis[2] = 0.0;
        *angle = 0.0;
        return;
    }
    axis[0] = v[0] / th; axis[1] = v[1] / th; axis[2] = v[2] / th;
    *angle = th;
}

mr_status mr_quat_to_axis_angle(const double q[4], double axis[3], double *angle)
{
    if (q == NULL || axis == NULL || angle == NULL)
        return MR_ERR_ARG;
    mr_status st = check_unit_quat(q);
    if (st)
        return st;
    double v[3];
    mr_quat_to_rotvec_unchecked(q, v);
    rotvec_to_axis_angle(v, axis, angle);
    return MR_OK;
}

mr_status mr_mat3_to_axis_angle(const double m[9], double axis[3], double *angle)
{
    if (m == NULL || axis == NULL || angle == NULL)
        return MR_ERR_ARG;
    mr_status st = mr_rot_check_rotation(m);
    if (st)
        return st;
    /* Through Shepperd's quaternion: near pi its largest component is x, y or z, computed from
     * the largest diagonal entry of the symmetric part (M + M^T)/2 = cos I + (1 - cos) n n^T,
     * which is exactly "the axis from the symmetric part"; the antisymmetric part only sets the
     * tiny w, so the angle approaches pi smoothly and reaches it. */
    double v[3];
    mat3_to_rotvec_unchecked(m, v);
    rotvec_to_axis_angle(v, axis, angle);
    return MR_OK;
}

mr_status mr_rotvec_to_mat3(const double v[3], double m[9])
{
    if (v == NULL || m == NULL)
        return MR_ERR_ARG;
    if (!finite3(v))
        return MR_ERR_NONFINITE;
    if (!isfinite(mr_vec3_dot(v, v))) { /* huge: the axis-angle form on the scaled direction */
        double th, n[3];
        if (!huge_rotvec(v, &th, n))
            return MR_ERR_RANGE;
        double c = cos(th), s = sin(th);
        rodrigues_mat3(n, c, s, 1.0 - c, m);
        return MR_OK;
    }
    /* exp([v]x) = I + A [v]x + B [v]x^2, A = sin(th)/th, B = (1 - cos th)/th^2; written as
     * c I + s [n]x + k n n^T with n = v/th, which is the same matrix ([v]x^2 = v v^T - th^2 I). */
    double th = mr_vec3_norm(v);
    double A, B;
    if (th < MR_SMALL_ANGLE) {
        double t2 = th * th;
        A = 1.0 - t2 / 6.0;
        B = 0.5 - t2 / 24.0;
    } else {
        double h = sin(0.5 * th);
        A = sin(th) / th;
        B = 2.0 * h * h / (th * th);
    }
    /* I + A [v]x + B (v v^T - th^2 I) */
    double c = 1.0 - B * th * th;
    if (th >= MR_SMALL_ANGLE)
        c = cos(th);
    m[0] = c + B * v[0] * v[0];
    m[1] = B * v[0] * v[1] - A * v[2];
    m[2] = B * v[0] * v[2] + A * v[1];
    m[3] = B * v[1] * v[0] + A * v[2];
    m[4] = c + B * v[1] * v[1];
    m[5] = B * v[1] * v[2] - A * v[0];
    m[6] = B * v[2] * v[0] - A * v[1];
    m[7] = B * v[2] * v[1] + A * v[0];
    m[8] = c + B * v[2] * v[2];
    return MR_OK;
}

mr_status mr_mat3_to_rotvec(const double m[9], double v[3])
{
    if (m == NULL || v == NULL)
        return MR_ERR_ARG;
    mr_status st = mr_rot_check_rotation(m);
    if (st)
        return st;
    mat3_to_rotvec_unchecked(m, v);
    return MR_OK;
}

mr_status mr_rotvec_to_quat(const double v[3], double q[4])
{
    if (v == NULL || q == NULL)
        return MR_ERR_ARG;
    if (!finite3(v))
        return MR_ERR_NONFINITE;
    if (!isfinite(mr_vec3_dot(v, v))) { /* huge: angle and axis apart, libm reduces the angle */
        double th, n[3];
        if (!huge_rotvec(v, &th, n))
            return MR_ERR_RANGE;
        double s = sin(0.5 * th);
        q[0] = cos(0.5 * th);
        q[1] = s * n[0]; q[2] = s * n[1]; q[3] = s * n[2];
        return MR_OK;
    }
    mr_rotvec_to_quat_unchecked(v, q);
    return MR_OK;
}

/* ---------------------------------------------------------------------------------------------
 * Quaternion exp, log, pow
 * ------------------------------------------------------------------------------------------- */

mr_status mr_quat_exp(const double q[4], double out[4])
{
    if (q == NULL || out == NULL)
        return MR_ERR_ARG;
    if (!finite4(q))
        return MR_ERR_NONFINITE;
    double e = exp(q[0]);
    if (!isfinite(e))
        return MR_ERR_RANGE;
    const double *v = q + 1;
    if (!isfinite(mr_vec3_dot(v, v))) { /* huge vector part: e^w [cos th, sin th n] */
        double th, n[3];
        if (!huge_rotvec(v, &th, n))
            return MR_ERR_RANGE;
        double s = e * sin(th);
        out[0] = e * cos(th);
        out[1] = s * n[0]; out[2] = s * n[1]; out[3] = s * n[2];
        return MR_OK;
    }
    double th = sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    double f; /* sin(th)/th */
    if (th < MR_SMALL_ANGLE)
        f = 1.0 - th * th / 6.0;
    else
        f = sin(th) / th;
    double c = cos(th);
    out[0] = e * c;
    out[1] = e * f * q[1]; out[2] = e * f * q[2]; out[3] = e * f * q[3];
    return MR_OK;
}

/* log of a unit q: phi/s * vec(q), phi = atan2(s, w), s = |vec(q)|. */
static void quat_log_unchecked(const double q[4], double out[4])
{
    double s = sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    double w = q[0];
    if (s == 0.0) {
        out[0] = 0.0;
        out[1] = w < 0.0 ? MR_PI : 0.0; /* log(-1) = [0, pi (1, 0, 0)], by convention */
        out[2] = 0.0; out[3] = 0.0;
        return;
    }
    double f; /* phi / s */
    if (s < MR_SMALL_ANGLE && w > 0.0) {
        double r = s / w;
        f = (1.0 - r * r / 3.0) / w; /* atan(r)/s, Taylor */
    } else {
        f = atan2(s, w) / s;
    }
    out[0] = 0.0;
    out[1] = f * q[1]; out[2] = f * q[2]; out[3] = f * q[3];
}

/* exp of a pure quaternion [0, v] (unit result). */
static void quat_exp_pure(const double v[3], double out[4])
{
    double th = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    double f = th < MR_SMALL_ANGLE ? 1.0 - th * th / 6.0 : sin(th) / th;
    out[0] = cos(th);
    out[1] = f * v[0]; out[2] = f * v[1]; out[3] = f * v[2];
}

mr_status mr_quat_log(const double q[4], double out[4])
{
    if (q == NULL || out == NULL)
        return MR_ERR_ARG;
    mr_status st = check_unit_quat(q);
    if (st)
        return st;
    quat_log_unchecked(q, out);
    return MR_OK;
}

mr_status mr_quat_pow(const double q[4], double t, double out[4])
{
    if (q == NULL || out == NULL)
        return MR_ERR_ARG;
    mr_status st = check_unit_quat(q);
    if (st)
        return st;
    if (!isfinite(t))
        return MR_ERR_NONFINITE;
    double l[4];
    quat_log_unchecked(q, l);
    double v[3] = {t * l[1], t * l[2], t * l[3]};
    /* |t| phi beyond DBL_MAX (|t| > ~5.7e307 for a half turn) has no finite angle */
    if (!isfinite(v[0]) || !isfinite(v[1]) || !isfinite(v[2]))
        return MR_ERR_RANGE;
    if (!isfinite(mr_vec3_dot(v, v))) { /* huge finite angle: as mr_quat_exp */
        double th, n[3];
        if (!huge_rotvec(v, &th, n))
            return MR_ERR_RANGE;
        double s = sin(th);
        out[0] = cos(th);
        out[1] = s * n[0]; out[2] = s * n[1]; out[3] = s * n[2];
        return MR_OK;
    }
    quat_exp_pure(v, out);
    return MR_OK;
}

/* ---------------------------------------------------------------------------------------------
 * Euler angles
 *
 * Every order maps to one of two canonical problems by relabelling axes: Tait-Bryan orders to
 * 'XYZ' (M' = Rz(c) Ry(b) Rx(a)), proper orders to 'XYX' (M' = Rx(c) Ry(b) Rx(a)). With
 * p = (i, j, k) the order's axes (k the unused axis for proper orders) and P the permutation
 * matrix with P e_r = e_{p[r]}, M' = P^T M P, i.e. M'[r][c] = M[p[r]][p[c]]. Conjugating a
 * rotation by P keeps its angle when P is even (det +1) and negates it when P is odd (det -1,
 * a reflection flips orientation), so for odd orders the canonical angles are the negated ones.
 * A quaternion maps likewise: q = (w', det(P) P v').
 * ------------------------------------------------------------------------------------------- */

/* Tait-Bryan orders store by axis, so letter r (axis p[r]) sits at slot p[r]; proper orders have
 * no axis order (an axis appears twice) and store (first, middle, last). */
const euler_info mr_euler_info[MR_EULER_COUNT] = {
    {"XYZ", {0, 1, 2}, {0, 1, 2}, 1.0, 0},  {"XZY", {0, 2, 1}, {0, 2, 1}, -1.0, 0},
    {"YXZ", {1, 0, 2}, {1, 0, 2}, -1.0, 0}, {"YZX", {1, 2, 0}, {1, 2, 0}, 1.0, 0},
    {"ZXY", {2, 0, 1}, {2, 0, 1}, 1.0, 0},  {"ZYX", {2, 1, 0}, {2, 1, 0}, -1.0, 0},
    {"XYX", {0, 1, 2}, {0, 1, 2}, 1.0, 1},  {"XZX", {0, 2, 1}, {0, 1, 2}, -1.0, 1},
    {"YXY", {1, 0, 2}, {0, 1, 2}, -1.0, 1}, {"YZY", {1, 2, 0}, {0, 1, 2}, 1.0, 1},
    {"ZXZ", {2, 0, 1}, {0, 1, 2}, 1.0, 1},  {"ZYZ", {2, 1, 0}, {0, 1, 2}, -1.0, 1},
};

mr_status mr_euler_order_parse(const char *name, mr_euler_order *order)
{
    if (name == NULL || order == NULL)
        return MR_ERR_ARG;
    for (int o = 0; o < MR_EULER_COUNT; o++) {
        if (strcmp(name, mr_euler_info[o].name) == 0) {
            *order = (mr_euler_order)o;
            return MR_OK;
        }
    }
    return MR_ERR_ARG;
}

const char *mr_euler_order_name(mr_euler_order order)
{
    return order_ok(order) ? mr_euler_info[order].name : NULL;
}

/* Canonical matrix for canonical angles (a, b, c); derivation: the products written out
 * (Ry Rx = [[cb, sb sa, sb ca], [0, ca, -sa], [-sb, cb sa, cb ca]], then Rz or Rx on the left). */
static void canonical_mat3(const double ang[3], int proper, double m[9])
{
    double sa, ca, sb, cb, sc, cc;
    fast_sincos(ang[0], &sa, &ca);
    fast_sincos(ang[1], &sb, &cb);
    fast_sincos(ang[2], &sc, &cc);
    if (!proper) { /* Rz(c) Ry(b) Rx(a) */
        m[0] = cc * cb; m[1] = cc * sb * sa - sc * ca; m[2] = cc * sb * ca + sc * sa;
        m[3] = sc * cb; m[4] = sc * sb * sa + cc * ca; m[5] = sc * sb * ca - cc * sa;
        m[6] = -sb;     m[7] = cb * sa;                m[8] = cb * ca;
    } else {       /* Rx(c) Ry(b) Rx(a) */
        m[0] = cb;      m[1] = sb * sa;                m[2] = sb * ca;
        m[3] = sc * sb; m[4] = cc * ca - sc * cb * sa; m[5] = -cc * sa - sc * cb * ca;
        m[6] = -cc * sb; m[7] = sc * ca + cc * cb * sa; m[8] = -sc * sa + cc * cb * ca;
    }
}

static void euler_to_mat3_unchecked(const double e[3], mr_euler_order order, double m[9])
{
    const euler_info *I = &mr_euler_info[order];
    double ang[3];
    euler_letters(I, e, ang);
    ang[0] *= I->sign; ang[1] *= I->sign; ang[2] *= I->sign;
    double c[9];
    canonical_mat3(ang, I->proper, c);
    for (int r = 0; r < 3; r++)
        for (int k = 0; k < 3; k++)
            m[3 * I->p[r] + I->p[k]] = c[3 * r + k];
}

mr_status mr_euler_to_mat3(const double e[3], mr_euler_order order, double m[9])
{
    if (e == NULL || m == NULL || !order_ok(order))
        return MR_ERR_ARG;
    if (!finite3(e))
        return MR_ERR_NONFINITE;
    euler_to_mat3_unchecked(e, order, m);
    return MR_OK;
}

mr_status mr_euler_to_quat(const double e[3], mr_euler_order order, double q[4])
{
    if (e == NULL || q == NULL || !order_ok(order))
        return MR_ERR_ARG;
    if (!finite3(e))
        return MR_ERR_NONFINITE;
    euler_to_quat_unchecked(e, order, q);
    return MR_OK;
}

static inline double l1_dist(const double a[3], const double b[3])
{
    return fabs(a[0] - b[0]) + fabs(a[1] - b[1]) + fabs(a[2] - b[2]);
}

/* The canonical solve. c is M' (canonical matrix); cc (may be NULL) the canonical compat.
 * Writes canonical angles (branch 1) and the lock flag.
 *
 * Tait-Bryan (M' = Rz(c) Ry(b) Rx(a), rows [cc cb, cc sb sa - sc ca, cc sb ca + sc sa],
 * [sc cb, sc sb sa + cc ca, sc sb ca - cc sa], [-sb, cb sa, cb ca]):
 *   a = atan2(M'21, M'22) (branch cos b >= 0); then N = M' Rx(a)^T = Rz(c) Ry(b) gives
 *   b = atan2(-M'20, M'21 sa + M'22 ca) and c = atan2(M'02 sa - M'01 ca, M'11 ca - M'12 sa).
 *   c is derived from a, not read independently, so near the lock the noise of a (~eps/cos b)
 *   is compensated by c and the triple reproduces M' to rounding.
 *   Lock (|cos b| < MR_GIMBAL_EPS): M' depends only on a - sigma c, sigma = sign(sin b). Given c,
 *   N = Rz(c)^T M' = Ry(b) Rx(a) gives a = atan2(sc M'02 - cc M'12, cc M'11 - sc M'01).
 * Proper (M' = Rx(c) Ry(b) Rx(a), row 0 [cb, sb sa, sb ca], column 0 [cb, sc sb, -cc sb]):
 *   a = atan2(g M'01, g M'02) (branch g sin b >= 0, g = +1 for even orders and -1 for odd
 *   ones, so the actual middle angle -b of an odd order is in [0, pi] too); N = M' Rx(a)^T =
 *   Rx(c) Ry(b) gives
 *   b = atan2(M'01 sa + M'02 ca, M'00), c = atan2(M'21 ca - M'22 sa, M'11 ca - M'12 sa).
 *   Lock (|sin b| < MR_GIMBAL_EPS): M' depends only on a + c (b = 0) or c - a (b = pi), i.e. on
 *   a - sigma c with sigma = -sign(cos b). Given c, N = Rx(c)^T M' = Ry(b) Rx(a) gives
 *   a = atan2(-(cc M'12 + sc M'22), cc M'11 + sc M'21).
 * In lock, without compat c = 0; with compat the solution family (a0' + t, c + sigma t) is
 * searched for the point nearest compat: take c = compat_c, solve a1, then split the residual
 * r = wrap(a1 - compat_a) evenly: a = compat_a + r/2, c = compat_c - sigma r/2. */
static int canonical_solve(const double *M, int proper, double g, const double *cc, double out[3])
{
    double a, b, c;
    if (!proper) {
        double cb = sqrt(M[7] * M[7] + M[8] * M[8]); /* entries <= 1: no overflow */
        if (cb >= MR_GIMBAL_EPS) {
            a = atan2(M[7], M[8]);
            double sa, ca;
            fast_sincos(a, &sa, &ca);
            b = atan2(-M[6], M[7] * sa + M[8] * ca);
            c = atan2(M[2] * sa - M[1] * ca, M[4] * ca - M[5] * sa);
            out[0] = a; out[1] = b; out[2] = c;
            return 0;
        }
        double sigma = M[6] < 0.0 ? 1.0 : -1.0; /* sign(sin b), sin b = -M'20 */
        b = atan2(-M[6], cb);
        c = cc ? cc[2] : 0.0;
        double sc, cs;
        fast_sincos(c, &sc, &cs);
        a = atan2(sc * M[2] - cs * M[5], cs * M[4] - sc * M[1]);
        if (cc) {
            double r = wrap_pi(a - cc[0]);
            a = cc[0] + 0.5 * r;
            c = cc[2] - sigma * 0.5 * r;
        }
    } else {
        double sb = sqrt(M[1] * M[1] + M[2] * M[2]);
        if (sb >= MR_GIMBAL_EPS) {
            a = atan2(g * M[1], g * M[2]);
            double sa, ca;
            fast_sincos(a, &sa, &ca);
            b = atan2(M[1] * sa + M[2] * ca, M[0]);
            c = atan2(M[7] * ca - M[8] * sa, M[4] * ca - M[5] * sa);
            out[0] = a; out[1] = b; out[2] = c;
            return 0;
        }
        double sigma = M[0] < 0.0 ? 1.0 : -1.0; /* -sign(cos b), cos b = M'00 */
        b = atan2(g * sb, M[0]);
        c = cc ? cc[2] : 0.0;
        double sc, cs;
        fast_sincos(c, &sc, &cs);
        a = atan2(-(cs * M[5] + sc * M[8]), cs * M[4] + sc * M[7]);
        if (cc) {
            double r = wrap_pi(a - cc[0]);
            a = cc[0] + 0.5 * r;
            c = cc[2] - sigma * 0.5 * r;
        }
    }
    out[0] = a; out[1] = b; out[2] = c;
    return 1;
}

/* Euler angles of a checked rotation matrix; see mr_mat3_to_euler. */
int mr_rot_mat3_to_euler(const double m[9], mr_euler_order order, const double compat[3],
                                   double e[3])
{
    const euler_info *I = &mr_euler_info[order];
    double s = I->sign;
    double M[9];
    for (int r = 0; r < 3; r++)
        for (int k = 0; k < 3; k++)
            M[3 * r + k] = m[3 * I->p[r] + I->p[k]];
    double cl[3], ccan[3], *ccp = NULL; /* compat in letter order, and canonical */
    if (compat) {
        euler_letters(I, compat, cl);
        ccan[0] = s * cl[0]; ccan[1] = s * cl[1]; ccan[2] = s * cl[2];
        ccp = ccan;
    }
    double ang[3];
    int lock = canonical_solve(M, I->proper, s, ccp, ang);
    double e1[3] = {s * ang[0], s * ang[1], s * ang[2]};
    if (compat == NULL) {
        /* Blender's rule (mat3_normalized_to_eulO): of the two branches, each in [-pi, pi], the
         * one with the smaller |a| + |b| + |c|, ties to the first (|b| <= pi/2 for Tait-Bryan).
         * (For Tait-Bryan that keeps branch 1 iff |a| + |b| + |c| <= 3 pi / 2, for proper orders
         * iff |a| + |c| <= pi.) In lock: branch 1 (last angle 0). */
        double e2[3] = {wrap_pi(e1[0] + MR_PI), wrap_pi(I->proper ? -e1[1] : MR_PI - e1[1]),
                        wrap_pi(e1[2] + MR_PI)};
        const double zero[3] = {0.0, 0.0, 0.0};
        const double *best = (lock || l1_dist(e1, zero) <= l1_dist(e2, zero)) ? e1 : e2;
        euler_store(I, best, e);
        return lock;
    }
    /* The second branch: (a + pi, pi - b, c + pi) for Tait-Bryan, (a + pi, -b, c + pi) for
     * proper (the same rotation: R_k(c+pi) R_j(pi-b) R_i(a+pi) = R_k(c) R_j(b) R_i(a), since
     * R_k(pi) R_j(pi - b) R_i(pi) = R_j(b) for distinct axes, and R_i(pi) R_j(-b) R_i(pi) = R_j(b)). In
     * actual angles the same form (shifts by s*pi are shifts by pi modulo 2 pi). In lock both
     * branches are the same one-parameter family, already solved nearest to compat. */
    double e2[3];
    e2[0] = e1[0] + MR_PI;
    e2[1] = I->proper ? -e1[1] : MR_PI - e1[1];
    e2[2] = e1[2] + MR_PI;
    for (int i = 0; i < 3; i++) {
        e1[i] = wrap_near(e1[i], cl[i]);
        e2[i] = wrap_near(e2[i], cl[i]);
    }
    const double *best = (lock || l1_dist(e1, cl) <= l1_dist(e2, cl)) ? e1 : e2;
    euler_store(I, best, e);
    return lock;
}

/* The rest of mr_mat3_to_euler / mr_quat_to_euler once m (or q) passed its check: compat must
 * be finite if given; gimbal (may be NULL) gets the lock flag. */
static mr_status mat3_to_euler_compat(const double m[9], mr_euler_order order,
                                      const double compat[3], double e[3], int *gimbal)
{
    if (compat && !finite3(compat))
        return MR_ERR_NONFINITE;
    int lock = mr_rot_mat3_to_euler(m, order, compat, e);
    if (gimbal)
        *gimbal = lock;
    return MR_OK;
}

mr_status mr_mat3_to_euler(const double m[9], mr_euler_order order, const double compat[3],
                           double e[3], int *gimbal)
{
    if (m == NULL || e == NULL || !order_ok(order))
        return MR_ERR_ARG;
    mr_status st = mr_rot_check_rotation(m);
    if (st)
        return st;
    return mat3_to_euler_compat(m, order, compat, e, gimbal);
}

mr_status mr_quat_to_euler(const double q[4], mr_euler_order order, const double compat[3],
                           double e[3], int *gimbal)
{
    if (q == NULL || e == NULL || !order_ok(order))
        return MR_ERR_ARG;
    mr_status st = check_unit_quat(q);
    if (st)
        return st;
    double m[9];
    mr_quat_to_mat3_unchecked(q, m);
    return mat3_to_euler_compat(m, order, compat, e, gimbal);
}

mr_status mr_euler_compatible(const double e[3], mr_euler_order order, const double compat[3],
                              double out[3])
{
    if (e == NULL || compat == NULL || out == NULL || !order_ok(order))
        return MR_ERR_ARG;
    if (!finite3(e) || !finite3(compat))
        return MR_ERR_NONFINITE;
    double m[9];
    euler_to_mat3_unchecked(e, order, m);
    mr_rot_mat3_to_euler(m, order, compat, out);
    return MR_OK;
}

/* ---------------------------------------------------------------------------------------------
 * Interpolation
 * ------------------------------------------------------------------------------------------- */

mr_status mr_lerp(const double *a, const double *b, size_t n, double t, double *out)
{
    if (a == NULL || b == NULL || out == NULL || n == 0)
        return MR_ERR_ARG;
    if (!isfinite(t))
        return MR_ERR_NONFINITE;
    for (size_t i = 0; i < n; i++)
        if (!isfinite(a[i]) || !isfinite(b[i]))
            return MR_ERR_NONFINITE;
    for (size_t i = 0; i < n; i++)
        out[i] = (1.0 - t) * a[i] + t * b[i];
    return MR_OK;
}

mr_status mr_rot_check_pair(const double q0[4], const double q1[4], double t)
{
    mr_status st = check_unit_quat(q0);
    if (st)
        return st;
    if ((st = check_unit_quat(q1)))
        return st;
    if (!isfinite(t))
        return MR_ERR_NONFINITE;
    return MR_OK;
}

/* The checks of mr_nlerp / mr_slerp / mr_slerp_pow (NULL pointers, out included, then
 * check_pair), and b = q1, negated onto q0's hemisphere if `shortest` and q0 . q1 < 0. */
static mr_status interp_args(const double q0[4], const double q1[4], double t, int shortest,
                             const double out[4], double b[4])
{
    if (q0 == NULL || q1 == NULL || out == NULL)
        return MR_ERR_ARG;
    mr_status st = mr_rot_check_pair(q0, q1, t);
    if (st)
        return st;
    for (int i = 0; i < 4; i++)
        b[i] = q1[i];
    if (shortest && mr_quat_dot(q0, b) < 0.0)
        for (int i = 0; i < 4; i++)
            b[i] = -b[i];
    return MR_OK;
}

mr_status mr_nlerp(const double q0[4], const double q1[4], double t, int shortest, double out[4])
{
    double b[4];
    mr_status st = interp_args(q0, q1, t, shortest, out, b);
    if (st)
        return st;
    return nlerp_unchecked(q0, b, t, out);
}

mr_status mr_slerp(const double q0[4], const double q1[4], double t, int shortest, double out[4])
{
    double b[4];
    mr_status st = interp_args(q0, q1, t, shortest, out, b);
    if (st)
        return st;
    return slerp_unchecked(q0, b, t, out);
}

mr_status mr_slerp_pow(const double q0[4], const double q1[4], double t, int shortest,
                       double out[4])
{
    double b[4];
    mr_status st = interp_args(q0, q1, t, shortest, out, b);
    if (st)
        return st;
    /* (q1 q0^-1)^t q0, q0^-1 = q0* for unit q0. The relative rotation d is renormalized so its
     * log sees a unit quaternion even for inputs at the edge of MR_UNIT_EPS. */
    double c[4], d[4], l[4], p[4];
    mr_quat_conjugate(q0, c);
    mr_quat_mul(b, c, d);
    double n = mr_quat_norm(d);
    for (int i = 0; i < 4; i++)
        d[i] /= n;
    if (!shortest && d[0] < -1.0 + 0.5 * MR_SLERP_EPS * MR_SLERP_EPS)
        return MR_ERR_RANGE; /* q1 = -q0 without the flip: the log's axis is arbitrary */
    quat_log_unchecked(d, l);
    double v[3] = {t * l[1], t * l[2], t * l[3]};
    quat_exp_pure(v, p);
    mr_quat_mul(p, q0, out);
    return MR_OK;
}

/* s = q exp(-(log(q^-1 q_next) + log(q^-1 q_prev))/4), prev/next flipped to q's side. */
static void squad_control_unchecked(const double prev[4], const double q[4], const double next[4],
                                    double out[4])
{
    double qc[4], a[4], b[4], la[4], lb[4], e[4];
    double pp[4], nn[4];
    double sp = mr_quat_dot(prev, q) < 0.0 ? -1.0 : 1.0;
    double sn = mr_quat_dot(next, q) < 0.0 ? -1.0 : 1.0;
    for (int i = 0; i < 4; i++) {
        pp[i] = sp * prev[i];
        nn[i] = sn * next[i];
    }
    mr_quat_conjugate(q, qc);
    mr_quat_mul(qc, nn, a);
    mr_quat_mul(qc, pp, b);
    double na = mr_quat_norm(a), nb = mr_quat_norm(b);
    for (int i = 0; i < 4; i++) {
        a[i] /= na;
        b[i] /= nb;
    }
    quat_log_unchecked(a, la);
    quat_log_unchecked(b, lb);
    double v[3] = {-0.25 * (la[1] + lb[1]), -0.25 * (la[2] + lb[2]), -0.25 * (la[3] + lb[3])};
    quat_exp_pure(v, e);
    mr_quat_mul(q, e, out);
}

mr_status mr_squad_control(const double q_prev[4], const double q[4], const double q_next[4],
                           double out[4])
{
    if (q_prev == NULL || q == NULL || q_next == NULL || out == NULL)
        return MR_ERR_ARG;
    mr_status st;
    if ((st = check_unit_quat(q_prev)) || (st = check_unit_quat(q)) ||
        (st = check_unit_quat(q_next)))
        return st;
    squad_control_unchecked(q_prev, q, q_next, out);
    return MR_OK;
}

/* out = q, negated when it lies on the other hemisphere from ref (q.ref < 0). */
/* Shoemake's squad after a sign chain: q1 to q0's hemisphere, a to q0's, b to (aligned) q1's
 * (rotation.h). The signs depend only on the inputs, not on t, so the curve stays smooth in t
 * (a shortest flip inside the outer slerp would jump wherever slerp(q0, q1, t) . slerp(a, b, t)
 * changes sign). The outer slerp has no flip; its endpoints can only be opposite for controls
 * about a half turn from their keys (MR_ERR_RANGE, as slerp without shortest). */
static mr_status squad_unchecked(const double q0[4], const double a[4], const double b[4],
                                 const double q1[4], double t, double out[4])
{
    double p1[4], pa[4], pb[4], x[4], y[4];
    mr_status st;
    mr_quat_align(q1, q0, p1);
    mr_quat_align(a, q0, pa);
    mr_quat_align(b, p1, pb);
    if ((st = slerp_unchecked(q0, p1, t, x)))
        return st;
    if ((st = slerp_unchecked(pa, pb, t, y)))
        return st;
    return slerp_unchecked(x, y, 2.0 * t * (1.0 - t), out);
}

mr_status mr_squad(const double q0[4], const double a[4], const double b[4], const double q1[4],
                   double t, double out[4])
{
    if (q0 == NULL || a == NULL || b == NULL || q1 == NULL || out == NULL)
        return MR_ERR_ARG;
    mr_status st;
    if ((st = check_unit_quat(q0)) || (st = check_unit_quat(a)) || (st = check_unit_quat(b)) ||
        (st = check_unit_quat(q1)))
        return st;
    if (!isfinite(t))
        return MR_ERR_NONFINITE;
    return squad_unchecked(q0, a, b, q1, t, out);
}
