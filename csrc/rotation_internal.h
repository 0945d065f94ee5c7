/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * rotation_internal.h -- private to rotation.c and rotation_batch.c: the validation helpers, the
 * Euler order table and the scalar kernels that the batch loops share with the scalar API (so a
 * batch element is computed by the very code of its scalar function). Not a public header.
 */
#ifndef MAREY_ROTATION_INTERNAL_H
#define MAREY_ROTATION_INTERNAL_H

#include <math.h>

#include "rotation.h"
#include "simd.h"

/* ---------------------------------------------------------------------------------------------
 * Validation (the checks without the NULL tests, for loops whose arrays were tested once)
 * ------------------------------------------------------------------------------------------- */

static inline int finite4(const double q[4])
{
    return isfinite(q[0]) && isfinite(q[1]) && isfinite(q[2]) && isfinite(q[3]);
}

static inline int finite3(const double v[3])
{
    return isfinite(v[0]) && isfinite(v[1]) && isfinite(v[2]);
}

static inline int finite9(const double m[9])
{
    for (int i = 0; i < 9; i++)
        if (!isfinite(m[i]))
            return 0;
    return 1;
}

/* The checks without the NULL test (for batch loops, whose arrays were tested once). */
static inline mr_status check_unit_quat(const double q[4])
{
    if (!finite4(q))
        return MR_ERR_NONFINITE;
    /* | |q|^2 - 1 | = | |q| - 1 | (|q| + 1) ~ 2 | |q| - 1 |: compare squared norms. */
    double n2 = mr_quat_dot(q, q);
    if (fabs(n2 - 1.0) > 2.0 * MR_UNIT_EPS)
        return MR_ERR_NOT_UNIT;
    return MR_OK;
}

/* MR_OK if m is finite, orthonormal within MR_ORTHO_EPS and det m > 0 (mr_mat3_check_rotation). */
mr_status mr_rot_check_rotation(const double m[9]);

/* Both unit quaternions and a finite t (slerp's inputs). */
mr_status mr_rot_check_pair(const double q0[4], const double q1[4], double t);

/* ---------------------------------------------------------------------------------------------
 * Euler orders (rotation.c explains the canonical problems)
 * ------------------------------------------------------------------------------------------- */

typedef struct euler_info {
    char name[4];
    int p[3];     /* canonical axis r is the actual axis p[r] */
    int slot[3];  /* Blender's storage (marey.h): the angle of letter r is e[slot[r]] */
    double sign;  /* +1 for an even permutation, -1 for odd */
    int proper;
} euler_info;

/* The 12 orders, indexed by mr_euler_order (rotation.c). */
extern const euler_info mr_euler_info[MR_EULER_COUNT];

/* Stored angles -> the letter-order triple (a, b, c) the canonical formulas use. */
static inline void euler_letters(const euler_info *I, const double e[3], double out[3])
{
    double a = e[I->slot[0]], b = e[I->slot[1]], c = e[I->slot[2]];
    out[0] = a; out[1] = b; out[2] = c;
}

/* A letter-order triple -> Blender's storage (the inverse of euler_letters). */
static inline void euler_store(const euler_info *I, const double l[3], double e[3])
{
    double a = l[0], b = l[1], c = l[2];
    e[I->slot[0]] = a; e[I->slot[1]] = b; e[I->slot[2]] = c;
}

static inline int order_ok(mr_euler_order order)
{
    return (int)order >= 0 && order < MR_EULER_COUNT;
}

/* q = q_c q_b q_a from half angles. Canonical products (derivation: q_y(b) q_x(a) =
 * (cb ca, cb sa, sb ca, -sb sa) with half-angle sines/cosines, then q_z(c) or q_x(c) on the
 * left):
 *   XYZ: w = cc cb ca + sc sb sa, x = cc cb sa - sc sb ca, y = cc sb ca + sc cb sa,
 *        z = sc cb ca - cc sb sa
 *   XYX: w = cb cos((a+c)/2), x = cb sin((a+c)/2), y = sb cos((c-a)/2), z = sb sin((c-a)/2),
 *        the sum/difference cosines and sines expanded from those of a/2 and c/2 */
static inline void euler_to_quat_unchecked(const double e[3], mr_euler_order order, double q[4])
{
    const euler_info *I = &mr_euler_info[order];
    double s = I->sign;
    double v[3], w, l[3];
    euler_letters(I, e, l);
    if (!I->proper) {
        double sa, ca, sb, cb, sc, cc;
        fast_sincos(0.5 * s * l[0], &sa, &ca);
        fast_sincos(0.5 * s * l[1], &sb, &cb);
        fast_sincos(0.5 * s * l[2], &sc, &cc);
        double cccb = cc * cb, scsb = sc * sb, ccsb = cc * sb, sccb = sc * cb;
        w = cccb * ca + scsb * sa;
        v[0] = cccb * sa - scsb * ca;
        v[1] = ccsb * ca + sccb * sa;
        v[2] = sccb * ca - ccsb * sa;
    } else {
        /* the sum and difference angles by addition theorems, not sincos((a +- c)/2): a + c
         * would round for large angles */
        double sa, ca, sb, cb, sc, cc;
        fast_sincos(0.5 * s * l[0], &sa, &ca);
        fast_sincos(0.5 * s * l[1], &sb, &cb);
        fast_sincos(0.5 * s * l[2], &sc, &cc);
        w = cb * (cc * ca - sc * sa);
        v[0] = cb * (sc * ca + cc * sa);
        v[1] = sb * (cc * ca + sc * sa);
        v[2] = sb * (sc * ca - cc * sa);
    }
    q[0] = w;
    q[1 + I->p[0]] = s * v[0];
    q[1 + I->p[1]] = s * v[1];
    q[1 + I->p[2]] = s * v[2];
}

/* Euler angles of a checked rotation matrix (mr_mat3_to_euler without checks); returns the lock
 * flag. */
int mr_rot_mat3_to_euler(const double m[9], mr_euler_order order, const double compat[3],
                         double e[3]);

/* ---------------------------------------------------------------------------------------------
 * Interpolation kernels
 * ------------------------------------------------------------------------------------------- */

/* out = normalize((1-t) q0 + t q1); MR_ERR_ZERO when it vanishes. */
static inline mr_status nlerp_unchecked(const double q0[4], const double q1[4], double t, double out[4])
{
    double r[4];
    for (int i = 0; i < 4; i++)
        r[i] = (1.0 - t) * q0[i] + t * q1[i];
    double n = mr_quat_norm(r);
    if (!(n >= MR_NORM_TINY))
        return MR_ERR_ZERO;
    for (int i = 0; i < 4; i++)
        out[i] = r[i] / n;
    return MR_OK;
}

/* The sine form on checked unit inputs, b already on q0's side if shortest was asked.
 * With sm = |b - q0| = 2 sin(W/2) and sp = |b + q0| = 2 cos(W/2) (exact at both ends, unlike
 * acos of the dot): W = 2 atan(sm/sp), sin W = sm sp / 2, cos W = (sp^2 - sm^2)/4. Then
 * w0 = sin((1-t)W)/sin W = cos(tW) - cos W sin(tW)/sin W and w1 = sin(tW)/sin W: one sincos. */
static inline mr_status slerp_unchecked(const double q0[4], const double b[4], double t,
                                        double out[4])
{
    double dm = 0.0, dp = 0.0;
    for (int i = 0; i < 4; i++) {
        double m = b[i] - q0[i], p = b[i] + q0[i];
        dm += m * m;
        dp += p * p;
    }
    /* tan(W/2) = sm/sp = sqrt(dm/dp) and sin W = sm sp / 2 = tan(W/2) dp / 2: one square root
     * (dp >= 2 after the shortest flip; without it dp = 0 only for b = -q0, caught below as
     * sin W = 0 or NaN) */
    double ratio = sqrt(dm / dp);
    double sW = 0.5 * ratio * dp;
    double cW = 0.25 * (dp - dm);
    if (!(sW >= MR_SLERP_EPS)) {
        if (cW > 0.0)
            return nlerp_unchecked(q0, b, t, out); /* LERP: endpoints (nearly) equal */
        return MR_ERR_RANGE; /* opposite endpoints: no unique great circle */
    }
    double W = 2.0 * fast_atan_pos(ratio);
    double st, ct;
    fast_sincos(t * W, &st, &ct);
    double w1 = st / sW;
    double w0 = ct - cW * w1;
    for (int i = 0; i < 4; i++)
        out[i] = w0 * q0[i] + w1 * b[i];
    return MR_OK;
}

#endif /* MAREY_ROTATION_INTERNAL_H */
