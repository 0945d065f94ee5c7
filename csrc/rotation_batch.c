/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * rotation_batch.c -- the batch loops of rotation.h (mr_*_n, the tracks): validation of the whole
 * input first, then four elements at a time where simd.h has lane kernels, bit-identical to the
 * scalar functions of rotation.c (they share rotation_internal.h's kernels).
 */
#include "rotation_internal.h"

#include <math.h>
#include <string.h>

/* ---------------------------------------------------------------------------------------------
 * Batches
 * ------------------------------------------------------------------------------------------- */

/* One element of mr_slerp_n on validated input: the shortest flip, the sine form, and for an
 * nlerp fallback that vanishes (|t| beyond 1/MR_SLERP_EPS) the plain lerp. out may alias. */
static inline void slerp_one_shortest(const double *a, const double *q1, double t, double *out)
{
    double b[4] = {q1[0], q1[1], q1[2], q1[3]};
    double a0[4] = {a[0], a[1], a[2], a[3]};
    if (mr_quat_dot(a0, b) < 0.0)
        for (int k = 0; k < 4; k++)
            b[k] = -b[k];
    if (slerp_unchecked(a0, b, t, out) != MR_OK)
        for (int k = 0; k < 4; k++)
            out[k] = (1.0 - t) * a0[k] + t * b[k];
}

static inline mr_status fail_at(mr_status st, size_t i, size_t *bad_index)
{
    if (bad_index)
        *bad_index = i;
    return st;
}

static inline mr_status ok_n(size_t n, size_t *bad_index)
{
    if (bad_index)
        *bad_index = n;
    return MR_OK;
}

/* The batch contract's validation of n quaternions before any output is written (it also keeps
 * in-place callers' data intact on failure): MR_OK, or the status of the first one that fails
 * check_unit_quat with its index in *bad_index. The vector pass accumulates the unit masks of
 * all blocks without a branch per block; on any failure the scalar scan below starts over to
 * find the first bad element and its status. It reads the input once more than a fused loop
 * would, which costs ~1 ns per element only when the input streams from memory. Always inlined,
 * so the vector pass is compiled for the target of each MR_BATCH_CLONES caller. */
static inline MR_ALWAYS_INLINE mr_status check_unit_quats(const double *q, size_t n,
                                                          size_t *bad_index)
{
    size_t i = 0;
#ifdef MR_HAVE_V4
    v4u all = {~0ull, ~0ull, ~0ull, ~0ull};
    for (; i + 4 <= n; i += 4) {
        v4d c[4];
        v4u ok;
        v4_load_quats(q + 4 * i, c);
        v4_unit_mask(c, &ok);
        all &= ok;
    }
    if (!V4_ALL(all))
        i = 0;
#endif
    for (; i < n; i++) {
        mr_status st = check_unit_quat(q + 4 * i);
        if (st)
            return fail_at(st, i, bad_index);
    }
    return MR_OK;
}

MR_BATCH_CLONES
mr_status mr_slerp_n(const double *q0, const double *q1, const double *t, size_t n, double *out,
                     size_t *bad_index)
{
    if (n > 0 && (q0 == NULL || q1 == NULL || t == NULL || out == NULL))
        return MR_ERR_ARG;
    size_t i = 0;
#ifdef MR_HAVE_V4
    /* Validation of all elements before any output (see check_unit_quats): the unit masks of
     * both quaternions and t * 0 == 0 (true only for a finite t), accumulated without a branch;
     * any failure sends the scalar scan below from the start to name the first bad element. */
    v4u all = {~0ull, ~0ull, ~0ull, ~0ull};
    for (; i + 4 <= n; i += 4) {
        v4d a[4], b[4], tv;
        v4u ma, mb;
        v4_load_quats(q0 + 4 * i, a);
        v4_load_quats(q1 + 4 * i, b);
        memcpy(&tv, t + i, sizeof tv);
        v4_unit_mask(a, &ma);
        v4_unit_mask(b, &mb);
        all &= ma & mb & (v4u)(tv * 0.0 == 0.0);
    }
    if (!V4_ALL(all))
        i = 0;
#endif
    for (; i < n; i++) {
        mr_status st = mr_rot_check_pair(q0 + 4 * i, q1 + 4 * i, t[i]);
        if (st)
            return fail_at(st, i, bad_index);
    }
    /* After the shortest flip W <= pi/2, so MR_ERR_RANGE cannot happen; the nlerp fallback (W
     * below MR_SLERP_EPS) cannot vanish for |t| < 1/MR_SLERP_EPS, as |(1-t) q0 + t b| >= 1 - |t| W,
     * and beyond that extrapolation is meaningless: such an element is left as lerp computed it
     * (not normalized). */
    i = 0;
#ifdef MR_HAVE_V4
    /* Two blocks of four per iteration, stage by stage: one block is a single chain of two
     * divisions, a square root, atan and sincos (~150 cycles of latency, longer than the
     * out-of-order window can hide), so each stage is done for both blocks side by side.
     * slerp_unchecked's arithmetic, lane-wise; a pair with a lane that needs the lerp fallback
     * is redone by the scalar code (the same results, rare). Every input of a pair is loaded
     * before its outputs are stored, so out may be q0 or q1 (in place). */
#define MR_PAIR _Pragma("GCC unroll 2") for (int h = 0; h < 2; h++)
    for (; i + 8 <= n; i += 8) {
        v4d a[2][4], b[2][4], tv[2], dm[2], dp[2], ratio[2], sW[2], cW[2], half[2], tw[2];
        v4d st[2], ct[2];
        v4u ok = {~0ull, ~0ull, ~0ull, ~0ull};
        MR_PAIR {
            v4_load_quats(q0 + 4 * (i + 4 * h), a[h]);
            v4_load_quats(q1 + 4 * (i + 4 * h), b[h]);
            memcpy(&tv[h], t + i + 4 * h, sizeof tv[h]);
        }
        MR_PAIR {
            v4d dot = a[h][0] * b[h][0] + a[h][1] * b[h][1] + a[h][2] * b[h][2] + a[h][3] * b[h][3];
            v4u neg = (v4u)(dot < 0.0) & V4_SIGN;
            /* the shortest flip: b negated (its sign bits flipped) where the dot is negative */
            b[h][0] = (v4d)((v4u)b[h][0] ^ neg);
            b[h][1] = (v4d)((v4u)b[h][1] ^ neg);
            b[h][2] = (v4d)((v4u)b[h][2] ^ neg);
            b[h][3] = (v4d)((v4u)b[h][3] ^ neg);
            v4d m0 = b[h][0] - a[h][0], m1 = b[h][1] - a[h][1];
            v4d m2 = b[h][2] - a[h][2], m3 = b[h][3] - a[h][3];
            v4d p0 = b[h][0] + a[h][0], p1 = b[h][1] + a[h][1];
            v4d p2 = b[h][2] + a[h][2], p3 = b[h][3] + a[h][3];
            /* the scalar sums start from 0.0: 0 + x*x is x*x exactly, so the same bits */
            dm[h] = ((m0 * m0 + m1 * m1) + m2 * m2) + m3 * m3;
            dp[h] = ((p0 * p0 + p1 * p1) + p2 * p2) + p3 * p3;
        }
        MR_PAIR {
            v4d q = dm[h] / dp[h];
            v4_sqrt(&q, &q);
            ratio[h] = q; /* <= 1: after the flip W/2 <= pi/4 */
            sW[h] = 0.5 * ratio[h] * dp[h];
            cW[h] = 0.25 * (dp[h] - dm[h]);
        }
        MR_PAIR fast_atan_01_4(&ratio[h], &half[h]);
        MR_PAIR {
            tw[h] = tv[h] * (2.0 * half[h]);
            /* lanes that need the lerp fallback, or t W beyond the polynomial sincos */
            ok &= (v4u)(sW[h] >= MR_SLERP_EPS) & V4_TRIG_SMALL(tw[h]);
        }
        if (!FAST_TRIG_OK || !V4_ALL(ok)) {
            for (int l = 0; l < 8; l++)
                slerp_one_shortest(q0 + 4 * (i + l), q1 + 4 * (i + l), t[i + l], out + 4 * (i + l));
            continue;
        }
        MR_PAIR fast_sincos4_core(&tw[h], &st[h], &ct[h]);
        MR_PAIR {
            v4d w1 = st[h] / sW[h];
            v4d w0 = ct[h] - cW[h] * w1;
            v4d o[4] = {w0 * a[h][0] + w1 * b[h][0], w0 * a[h][1] + w1 * b[h][1],
                        w0 * a[h][2] + w1 * b[h][2], w0 * a[h][3] + w1 * b[h][3]};
            v4_store_quats(o, out + 4 * (i + 4 * h));
        }
    }
#undef MR_PAIR
#endif
    for (; i < n; i++)
        slerp_one_shortest(q0 + 4 * i, q1 + 4 * i, t[i], out + 4 * i);
    return ok_n(n, bad_index);
}

MR_BATCH_CLONES
mr_status mr_euler_to_quat_n(const double *e, mr_euler_order order, size_t n, double *out,
                             size_t *bad_index)
{
    if (!order_ok(order) || (n > 0 && (e == NULL || out == NULL)))
        return MR_ERR_ARG;
    size_t i = 0;
#ifdef MR_HAVE_V4
    /* Validation first (x * 0 == 0 only for finite x), branch-free as in mr_slerp_n. */
    v4u all = {~0ull, ~0ull, ~0ull, ~0ull};
    for (; i + 4 <= n; i += 4) {
        v4d l0, l1, l2;
        memcpy(&l0, e + 3 * i, sizeof l0);
        memcpy(&l1, e + 3 * i + 4, sizeof l1);
        memcpy(&l2, e + 3 * i + 8, sizeof l2);
        all &= (v4u)(l0 * 0.0 == 0.0) & (v4u)(l1 * 0.0 == 0.0) & (v4u)(l2 * 0.0 == 0.0);
    }
    if (!V4_ALL(all))
        i = 0;
#endif
    for (; i < n; i++)
        if (!finite3(e + 3 * i))
            return fail_at(MR_ERR_NONFINITE, i, bad_index);
    i = 0;
#ifdef MR_HAVE_V4
    /* Blocks of four elements: the same formulas as euler_to_quat_unchecked, lane-wise. */
    const euler_info *I = &mr_euler_info[order];
    const double s = I->sign;
    const int perm = 100 * I->p[0] + 10 * I->p[1] + I->p[2];
    for (; i + 4 <= n; i += 4) {
        v4d c[3];
        v4_load_triples(e + 3 * i, c);
        v4d w, v0, v1, v2;
        v4d sa, ca, sb, cb, sc, cc;
        /* letter order from Blender's storage, as euler_letters */
        v4d ha = 0.5 * s * c[I->slot[0]], hb = 0.5 * s * c[I->slot[1]];
        v4d hc = 0.5 * s * c[I->slot[2]];
        v4u small = V4_TRIG_SMALL(ha) & V4_TRIG_SMALL(hb) & V4_TRIG_SMALL(hc);
        if (!FAST_TRIG_OK || !V4_ALL(small)) {
            /* an angle beyond FAST_TRIG_MAX: this block through the scalar code (libm) */
            for (int l = 0; l < 4; l++)
                euler_to_quat_unchecked(e + 3 * (i + l), order, out + 4 * (i + l));
            continue;
        }
        fast_sincos4_core(&ha, &sa, &ca);
        fast_sincos4_core(&hb, &sb, &cb);
        fast_sincos4_core(&hc, &sc, &cc);
        if (!I->proper) {
            v4d cccb = cc * cb, scsb = sc * sb, ccsb = cc * sb, sccb = sc * cb;
            w = cccb * ca + scsb * sa;
            v0 = cccb * sa - scsb * ca;
            v1 = ccsb * ca + sccb * sa;
            v2 = sccb * ca - ccsb * sa;
        } else {
            w = cb * (cc * ca - sc * sa);
            v0 = cb * (sc * ca + cc * sa);
            v1 = sb * (cc * ca + sc * sa);
            v2 = sb * (sc * ca - cc * sa);
        }
        /* q[1 + p[k]] = s v_k: a switch on the order's axis permutation (predictable, one
         * per block) keeps Q in registers, where variable indices would send it through the
         * stack */
        v4d u0 = s * v0, u1 = s * v1, u2 = s * v2;
        v4d Q[4] = {w, u0, u1, u2};
        switch (perm) {
        case 12: break;                                         /* (0, 1, 2) */
        case 21: Q[1] = u0; Q[3] = u1; Q[2] = u2; break;       /* (0, 2, 1) */
        case 102: Q[2] = u0; Q[1] = u1; Q[3] = u2; break;      /* (1, 0, 2) */
        case 120: Q[2] = u0; Q[3] = u1; Q[1] = u2; break;      /* (1, 2, 0) */
        case 201: Q[3] = u0; Q[1] = u1; Q[2] = u2; break;      /* (2, 0, 1) */
        default: Q[3] = u0; Q[2] = u1; Q[1] = u2; break;       /* (2, 1, 0) */
        }
        v4_store_quats(Q, out + 4 * i);
    }
#endif
    for (; i < n; i++) {
        double q[4];
        euler_to_quat_unchecked(e + 3 * i, order, q);
        out[4 * i] = q[0]; out[4 * i + 1] = q[1]; out[4 * i + 2] = q[2]; out[4 * i + 3] = q[3];
    }
    return ok_n(n, bad_index);
}

mr_status mr_quat_to_euler_n(const double *q, mr_euler_order order, const double compat[3],
                             size_t n, double *out, size_t *bad_index)
{
    if (!order_ok(order) || (n > 0 && (q == NULL || out == NULL)))
        return MR_ERR_ARG;
    if (compat && !finite3(compat))
        return MR_ERR_NONFINITE;
    mr_status st = check_unit_quats(q, n, bad_index);
    if (st)
        return st;
    double prev[3];
    const double *c = NULL;
    if (compat) {
        prev[0] = compat[0]; prev[1] = compat[1]; prev[2] = compat[2];
        c = prev;
    }
    for (size_t i = 0; i < n; i++) {
        double m[9], e[3];
        mr_quat_to_mat3_unchecked(q + 4 * i, m);
        mr_rot_mat3_to_euler(m, order, c, e);
        out[3 * i] = e[0]; out[3 * i + 1] = e[1]; out[3 * i + 2] = e[2];
        prev[0] = e[0]; prev[1] = e[1]; prev[2] = e[2];
        c = prev;
    }
    return ok_n(n, bad_index);
}

MR_BATCH_CLONES
mr_status mr_quat_to_mat3_n(const double *q, size_t n, double *out, size_t *bad_index)
{
    if (n > 0 && (q == NULL || out == NULL))
        return MR_ERR_ARG;
    mr_status st = check_unit_quats(q, n, bad_index);
    if (st)
        return st;
    size_t i = 0;
#ifdef MR_HAVE_V4
    /* mr_quat_to_mat3_unchecked, four lanes (the same arithmetic, so the same bits) */
    for (; i + 4 <= n; i += 4) {
        v4d c[4];
        v4_load_quats(q + 4 * i, c);
        v4d w = c[0], x = c[1], y = c[2], z = c[3];
        v4d f = 2.0 / (((w * w + x * x) + y * y) + z * z);
        v4d fx = f * x, fy = f * y, fz = f * z;
        v4d xx = fx * x, yy = fy * y, zz = fz * z;
        v4d xy = fx * y, xz = fx * z, yz = fy * z;
        v4d wx = fx * w, wy = fy * w, wz = fz * w;
        v4d m[9] = {1.0 - yy - zz, xy - wz, xz + wy,
                    xy + wz, 1.0 - xx - zz, yz - wx,
                    xz - wy, yz + wx, 1.0 - xx - yy};
        v4_store_mat3s(m, out + 9 * i);
    }
#endif
    for (; i < n; i++)
        mr_quat_to_mat3_unchecked(q + 4 * i, out + 9 * i);
    return ok_n(n, bad_index);
}

mr_status mr_mat3_to_quat_n(const double *m, size_t n, double *out, size_t *bad_index)
{
    if (n > 0 && (m == NULL || out == NULL))
        return MR_ERR_ARG;
    for (size_t i = 0; i < n; i++) {
        mr_status st = mr_rot_check_rotation(m + 9 * i);
        if (st)
            return fail_at(st, i, bad_index);
    }
    for (size_t i = 0; i < n; i++) {
        double q[4];
        mr_mat3_to_quat_unchecked(m + 9 * i, q);
        out[4 * i] = q[0]; out[4 * i + 1] = q[1]; out[4 * i + 2] = q[2]; out[4 * i + 3] = q[3];
    }
    return ok_n(n, bad_index);
}

/* The sign pass on validated input; q == out allowed. */
static void make_continuous_unchecked(const double *q, size_t n, double *out)
{
    for (size_t i = 0; i < n; i++) {
        const double *a = q + 4 * i;
        double s = (i > 0 && mr_quat_dot(a, out + 4 * (i - 1)) < 0.0) ? -1.0 : 1.0;
        double r0 = s * a[0], r1 = s * a[1], r2 = s * a[2], r3 = s * a[3];
        out[4 * i] = r0; out[4 * i + 1] = r1; out[4 * i + 2] = r2; out[4 * i + 3] = r3;
    }
}

mr_status mr_quat_make_continuous_n(const double *q, size_t n, double *out, size_t *bad_index)
{
    if (n > 0 && (q == NULL || out == NULL))
        return MR_ERR_ARG;
    for (size_t i = 0; i < n; i++) {
        const double *a = q + 4 * i;
        if (!finite4(a))
            return fail_at(MR_ERR_NONFINITE, i, bad_index);
        if (!(mr_quat_norm(a) >= MR_NORM_TINY))
            return fail_at(MR_ERR_ZERO, i, bad_index);
    }
    make_continuous_unchecked(q, n, out);
    return ok_n(n, bad_index);
}

mr_status mr_euler_track_to_quat_n(const double *e, mr_euler_order order, size_t n, double *out,
                                   size_t *bad_index)
{
    mr_status st = mr_euler_to_quat_n(e, order, n, out, bad_index);
    if (st)
        return st;
    make_continuous_unchecked(out, n, out);
    return MR_OK;
}

mr_status mr_quat_track_to_euler_n(const double *q, mr_euler_order order, const double compat[3],
                                   size_t n, double *out, size_t *bad_index)
{
    return mr_quat_to_euler_n(q, order, compat, n, out, bad_index);
}
