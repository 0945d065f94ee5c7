/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * fk.c -- Blender's pose rules and FK, exact to Blender (see skeleton.h); the derivations of the
 * Jacobians (jacobian.c) are here too, beside the rules they differentiate.
 *
 * Storage: 4x4 matrices row-major acting on column vectors (m[4*r + c]); the translation is column 3.
 * Blender stores float[4][4] column-major (mat[col][row]), so Blender's mat[i] (axis i) is our
 * column i, and Blender's "normalize_m4" / "mat4_to_size" / "rescale_m4" act on our columns.
 *
 * ---- FK, as Blender 3.4 computes pose_bone.matrix (BKE_pose_where_is_bone) -------------------------
 * chan  = T(loc) * R(normalize(q)) * S(scale)          BKE_pchan_to_mat4; loc ignored if connected
 * offs  = parent.rest^-1 * rest (root: rest)          BKE_bone_offset_matrix_get builds the same
 *         matrix from bone_mat, head and the parent's length along Y; arm_mat = parent.arm_mat *
 *         offs, so offs = parent.arm_mat^-1 * arm_mat exactly. We invert the stored rest (a true
 *         3x3 inverse, so float-stored rests that are orthonormal only to ~1e-7 stay exact).
 * BKE_bone_parent_transform_calc_from_matrices gives (rotscale, loc_mat, post_scale), applied by
 * BKE_bone_parent_transform_apply:
 *         pose.3x3 = rotscale.3x3 * chan.3x3 * diag(post_scale)
 *         pose.t   = loc_mat * chan.t            (a point: loc_mat.3x3 * loc + loc_mat.t)
 * With P the parent's pose matrix, O = offs:
 *   root:                    rotscale = O; loc_mat = O, or [I | O.t] with NO_LOCAL_LOCATION.
 *   FULL, inherit rotation:  rotscale = P * O                        (the plain chain rule)
 *   otherwise T is built from P (inherit rotation) or from parent.rest (hinge) and
 *                            rotscale = T * O, by mode:
 *     inherit rotation, FULL / FIX_SHEAR: T = P (keep scale and shear)
 *                       NONE / AVERAGE:   T = orthogonalize_stable(P, axis Y, normalize)
 *                       ALIGNED:          T = orthogonalize_stable(P, Y, keep volume), then its
 *                                         column lengths move to post_scale and T is normalized
 *                       NONE_LEGACY:      T = P with normalized columns (shear kept: "bad legacy")
 *     hinge (no inherit rotation): T = parent.rest, and
 *                       FULL:      columns scaled by P's column lengths (shear ignored)
 *                       FIX_SHEAR: columns scaled by P's column lengths corrected to P's volume
 *                       ALIGNED:   post_scale = those volume-corrected lengths
 *                       NONE / AVERAGE / NONE_LEGACY: unscaled
 *     AVERAGE (either branch): T *= cbrt(|det P|)
 *     FIX_SHEAR (either branch): rotscale = orthogonalize_stable(T * O, Y, keep volume)
 *   loc_mat: NO_LOCAL_LOCATION: [P.3x3 | P * O.t] (location along the parent's posed axes);
 *            otherwise P * O (the bone's own rest axes under the full parent matrix, even when the
 *            rotation or scale is not inherited).
 * So every case is pose.3x3 = A * R * S * diag(post), pose.t = h + L * loc, with A = rotscale.3x3,
 * h = P * O.t (the head when loc = 0), L = loc_mat.3x3; bone_frame() computes (A, post, L, h).
 * orthogonalize_stable reproduces Blender's thresholds (it only straightens the two secondary axes
 * when their angle is sheared by more than MR_ORTHO_MIN_COS), since skipping or not skipping that
 * step changes the result by up to ~1e-4 of the bone's size.
 *
 * ---- DOFs and Jacobians ---------------------------------------------------------------------------
 * A rotational DOF right-multiplies R by exp(d [e]x) (e the local axis), so
 *   d pose.3x3 = A R [e]x S P d = (G [e]x G^-1) pose.3x3 d,   G = A R = pose.3x3 * (S P)^-1,
 * and pose.t is unchanged: every point of the bone moves by dp = M (p - o) d, M = G [e]x G^-1,
 * o = the head. A fully inheriting child (P_c = P * stuff) carries the same field. When G is a
 * similarity (G = g Q with Q a rotation: no non-uniform scale inherited), M = [Q e]x, the rigid
 * rotation w x (p - o) with w = G e / |G e|. A rigid motion of a parent moves its child rigidly in
 * every inherit mode (orthogonalize, normalize, column lengths and determinants are all invariant
 * or equivariant under a rotation applied on the left), except that a hinge child's 3x3 ignores it:
 * below the first hinge on the path, everything translates with the hinge's head. (A mirrored G,
 * det < 0 from a negative scale upstream, has M = -[Q e]x: w flips.) When G is not a similarity,
 * M is no rotation and the non-FULL modes and hinges respond to it non-linearly (orthogonalize,
 * normalize, column lengths, cube roots of determinants): there the column is computed by
 * propagating the tangent dP = M P down the path with the forward-mode derivative of every step of
 * bone_frame() (bone_pose_tangent()).
 * Prismatic: loc += axis d moves pose.t by L axis d and nothing else: the column is L axis.
 * Stretch: scale *= f (uniform, so pose.3x3 *= f: the bone's points scale about o), children that
 * inherit scale divide it out again (FULL, FIX_SHEAR, ALIGNED, AVERAGE all make the child's 3x3
 * homogeneous of degree 1 in the parent's 3x3, NONE and NONE_LEGACY of degree 0): the children's
 * 3x3 stay, their heads move by (f - 1)(h_c - o). Hence the column (p - o) on the bone itself and
 * (h_c - o) below its child c, and nothing on the orientation rows.
 */
#include "skeleton_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* ---- Blender's matrix helpers (the generic vec3 / mat3 / quaternion math is mr_math.h) ---- */

/* Blender's orthogonalize_stable(v1, v2, v3, normalize): v1 the primary axis. */
static void orthogonalize_stable(double v1[3], double v2[3], double v3[3], int normalize)
{
    double len_sq_v1 = mr_vec3_dot(v1, v1);
    if (len_sq_v1 > 0.0) {
        /* Project the secondary axes onto v1's normal plane: keeps the determinant. */
        double f2 = mr_vec3_dot(v2, v1) / len_sq_v1, f3 = mr_vec3_dot(v3, v1) / len_sq_v1;
        for (int i = 0; i < 3; i++) {
            v2[i] -= v1[i] * f2;
            v3[i] -= v1[i] * f3;
        }
        if (normalize) {
            double inv = 1.0 / sqrt(len_sq_v1);
            for (int i = 0; i < 3; i++) v1[i] *= inv;
        }
    }
    double n2[3], n3[3], tmp[3];
    double len2 = mr_vec3_normalize_min(v2, MR_NORMALIZE_TINY_SQ, n2);
    double len3 = mr_vec3_normalize_min(v3, MR_NORMALIZE_TINY_SQ, n3);
    double cos_angle = mr_vec3_dot(n2, n3);
    double abs_cos = fabs(cos_angle);
    if (abs_cos > MR_ORTHO_MIN_COS && abs_cos < MR_ORTHO_MAX_COS) {
        /* Turn v2 by half the correction (so both axes move by the same angle), then make v3
         * orthogonal to it in their common plane. */
        double angle = acos(cos_angle);
        double target = angle + (0.5 * MR_PI - angle) / 2;
        for (int i = 0; i < 3; i++) n2[i] -= n3[i] * cos_angle;
        double l = sqrt(mr_vec3_dot(n2, n2));
        double fs = sin(target) / l, fc = cos(target);
        for (int i = 0; i < 3; i++) n2[i] = n2[i] * fs + n3[i] * fc;
        mr_vec3_cross(n2, n3, tmp);
        mr_vec3_cross(tmp, n2, n3);
        mr_vec3_normalize_min(n3, MR_NORMALIZE_TINY_SQ, n3);
        if (!normalize) {
            /* Re-apply the lengths, scaled so the area len2 * len3 * sin(angle) is kept. */
            double sf = sqrt(sin(angle));
            for (int i = 0; i < 3; i++) {
                v2[i] = n2[i] * len2 * sf;
                v3[i] = n3[i] * len3 * sf;
            }
        }
    }
    if (normalize) {
        memcpy(v2, n2, sizeof n2);
        memcpy(v3, n3, sizeof n3);
    }
}

/* orthogonalize_m4_stable(M, axis = 1 (Y), normalize) on our column layout. */
static void orthogonalize_y(double m[9], int normalize)
{
    double x[3], y[3], z[3];
    mr_mat3_col_get(m, 0, x);
    mr_mat3_col_get(m, 1, y);
    mr_mat3_col_get(m, 2, z);
    orthogonalize_stable(y, x, z, normalize);
    mr_mat3_col_set(m, 0, x);
    mr_mat3_col_set(m, 1, y);
    mr_mat3_col_set(m, 2, z);
}

/* mat4_to_size_fix_shear: column lengths, rescaled so their product is |det|. */
static void size_fix_shear(const double m[9], double size[3])
{
    size[0] = mr_mat3_col_len(m, 0);
    size[1] = mr_mat3_col_len(m, 1);
    size[2] = mr_mat3_col_len(m, 2);
    double volume = size[0] * size[1] * size[2];
    if (volume != 0.0) {
        double f = cbrt(fabs(mr_mat3_det(m) / volume));
        size[0] *= f;
        size[1] *= f;
        size[2] *= f;
    }
}

/* The parent transform of bone b (see the top of this file): pose.3x3 = A R S diag(post),
 * pose.t = h + L loc. mats holds the pose matrices of b's ancestors. */
void mr_sk_bone_frame(const mr_skel *s, size_t b, const double *mats, double A[9], double post[3],
                       double L[9], double h[3])
{
    const double *o = s->offs + 12 * b;
    double O3[9] = {o[0], o[1], o[2], o[4], o[5], o[6], o[8], o[9], o[10]};
    double Ot[3] = {o[3], o[7], o[11]};
    unsigned fl = s->flags[b];
    int mode = s->inherit[b];
    int p = s->parent[b];
    post[0] = post[1] = post[2] = 1.0;
    if (p < 0) {
        memcpy(A, O3, sizeof O3);
        memcpy(h, Ot, sizeof Ot);
        if (fl & MR_BONE_NO_LOCAL_LOCATION) {
            static const double I[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
            memcpy(L, I, sizeof I);
        } else {
            memcpy(L, O3, sizeof O3);
        }
        return;
    }
    const double *P = mats + 16 * (size_t)p;
    double P3[9];
    mr_mat4_to_mat3(P, P3);
    mr_mat3_mul_vec3(P3, Ot, h);
    h[0] += P[3];
    h[1] += P[7];
    h[2] += P[11];
    int hinge = (fl & MR_BONE_NO_INHERIT_ROT) != 0;
    if (fl & MR_BONE_NO_LOCAL_LOCATION)
        memcpy(L, P3, sizeof P3);
    else
        mr_mat3_mul(P3, O3, L);
    if (!hinge && mode == MR_INHERIT_FULL) {
        mr_mat3_mul(P3, O3, A);
        return;
    }
    double T[9], sz[3];
    if (!hinge) {
        memcpy(T, P3, sizeof P3);
        switch (mode) {
        case MR_INHERIT_NONE:
        case MR_INHERIT_AVERAGE:
            orthogonalize_y(T, 1);
            break;
        case MR_INHERIT_ALIGNED:
            orthogonalize_y(T, 0);
            for (int c = 0; c < 3; c++) {
                double v[3];
                mr_mat3_col_get(T, c, v);
                post[c] = mr_vec3_normalize_min(v, MR_NORMALIZE_TINY_SQ, v);
                mr_mat3_col_set(T, c, v);
            }
            break;
        case MR_INHERIT_NONE_LEGACY:
            for (int c = 0; c < 3; c++) {
                double v[3];
                mr_mat3_col_get(T, c, v);
                mr_vec3_normalize_min(v, MR_NORMALIZE_TINY_SQ, v);
                mr_mat3_col_set(T, c, v);
            }
            break;
        default: /* FIX_SHEAR keeps scale and shear here */
            break;
        }
    } else {
        mr_mat4_to_mat3(s->rest + 16 * (size_t)p, T);
        switch (mode) {
        case MR_INHERIT_FULL:
            for (int c = 0; c < 3; c++) mr_mat3_col_scale(T, c, mr_mat3_col_len(P3, c));
            break;
        case MR_INHERIT_FIX_SHEAR:
            size_fix_shear(P3, sz);
            for (int c = 0; c < 3; c++) mr_mat3_col_scale(T, c, sz[c]);
            break;
        case MR_INHERIT_ALIGNED:
            size_fix_shear(P3, post);
            break;
        default: /* NONE, AVERAGE, NONE_LEGACY: unscaled */
            break;
        }
    }
    if (mode == MR_INHERIT_AVERAGE) {
        double f = cbrt(fabs(mr_mat3_det(P3)));
        for (int i = 0; i < 9; i++) T[i] *= f;
    }
    mr_mat3_mul(T, O3, A);
    if (mode == MR_INHERIT_FIX_SHEAR) orthogonalize_y(A, 0);
}

/* ---- pairs of doubles -------------------------------------------------------------------------
 * The FK hot path works on rows of 4 as two pairs. With GCC or Clang a pair is a 2-lane vector
 * (SSE2 on x86-64, NEON on arm64): each operation is the IEEE operation on both lanes, so results
 * are bit for bit those of the scalar code; elsewhere it is a struct and the same scalar operations.
 * Only these five functions differ between the two. */
#if defined(__GNUC__) || defined(__clang__)
typedef double mr_v2 __attribute__((vector_size(16)));
static inline mr_v2 v2_set(double a, double b) { return (mr_v2){a, b}; }
static inline mr_v2 v2_add(mr_v2 a, mr_v2 b) { return a + b; }
static inline mr_v2 v2_mul(mr_v2 a, mr_v2 b) { return a * b; }
static inline mr_v2 v2_scale(mr_v2 a, double f) { return a * f; }
static inline void v2_store(double *p, mr_v2 a) { memcpy(p, &a, sizeof a); }
#else
typedef struct mr_v2 { double a, b; } mr_v2;
static inline mr_v2 v2_set(double a, double b) { mr_v2 r = {a, b}; return r; }
static inline mr_v2 v2_add(mr_v2 x, mr_v2 y) { return v2_set(x.a + y.a, x.b + y.b); }
static inline mr_v2 v2_mul(mr_v2 x, mr_v2 y) { return v2_set(x.a * y.a, x.b * y.b); }
static inline mr_v2 v2_scale(mr_v2 x, double f) { return v2_set(x.a * f, x.b * f); }
static inline void v2_store(double *p, mr_v2 x) { p[0] = x.a; p[1] = x.b; }
#endif

/* ---- poses and FK ------------------------------------------------------------------------------ */

/* The exact check of one bone's pose values (mr_skel_check_pose's rules); MR_OK when they pass. */
static mr_status check_bone(const double *v)
{
    if (!mr_finite_n(v, MR_POSE_STRIDE)) return MR_ERR_NONFINITE;
    double qn = sqrt(v[3] * v[3] + v[4] * v[4] + v[5] * v[5] + v[6] * v[6]);
    if (qn == 0.0) return MR_ERR_ZERO;
    if (fabs(qn - 1.0) > MR_UNIT_EPS) return MR_ERR_NOT_UNIT;
    if (fabs(v[7]) < MR_SCALE_MIN || fabs(v[8]) < MR_SCALE_MIN || fabs(v[9]) < MR_SCALE_MIN)
        return MR_ERR_ZERO;
    return MR_OK;
}

/* The fast test of the hot path: bounds on |q|^2 inside which |q| is surely within MR_UNIT_EPS of 1,
 * (1 -+ MR_UNIT_EPS)^2 pulled inwards by the relative MR_UNIT_SQ_MARGIN (1e-12), far more than the
 * few ulps by which the squares and sqrt() of check_bone() can round. A quaternion between these
 * and the exact bounds is not rejected: it takes check_bone(), which decides. */
#define MR_UNIT_SQ_MARGIN 1e-12
static const double unit_sq_lo = (1.0 - MR_UNIT_EPS) * (1.0 - MR_UNIT_EPS) * (1.0 + MR_UNIT_SQ_MARGIN);
static const double unit_sq_hi = (1.0 + MR_UNIT_EPS) * (1.0 + MR_UNIT_EPS) * (1.0 - MR_UNIT_SQ_MARGIN);

/* 1 when the bone's values surely pass check_bone(), without branches or sqrt. Finiteness: the sum
 * t of the ten values is NaN or +-inf whenever one of them is, and t - t is then NaN, else 0; a sum
 * of finite values that overflows only sends the bone to check_bone() (as does an overflowing
 * |q|^2, which fails the upper bound). 0 means "take check_bone()", not "bad". */
static inline int bone_surely_ok(const double *v)
{
    double t = (((v[0] + v[1]) + (v[2] + v[3])) + ((v[4] + v[5]) + (v[6] + v[7]))) + (v[8] + v[9]);
    double d = v[3] * v[3] + v[4] * v[4] + v[5] * v[5] + v[6] * v[6];
    return (t - t == 0.0) & (d >= unit_sq_lo) & (d <= unit_sq_hi) & (fabs(v[7]) >= MR_SCALE_MIN) &
           (fabs(v[8]) >= MR_SCALE_MIN) & (fabs(v[9]) >= MR_SCALE_MIN);
}

mr_status mr_skel_check_pose(const mr_skel *s, const double *pose, size_t *bad_bone)
{
    mr_sk_set_bad(bad_bone, (size_t)-1);
    if (!s || !pose) return MR_ERR_ARG;
    for (size_t b = 0; b < s->n; b++) {
        const double *v = pose + MR_POSE_STRIDE * b;
        if (bone_surely_ok(v)) continue;
        mr_status st = check_bone(v);
        if (st) {
            mr_sk_set_bad(bad_bone, b);
            return st;
        }
    }
    return MR_OK;
}

/* The hot path: a bone with FULL inheritance, inherited rotation and local location (or a root with
 * local location): pose = P * O * chan with P the parent's pose (NULL for a root: identity), O the
 * rest offset (s->offs, precomputed by mr_skel_create) and chan = [R(q) diag(scale) | loc] (loc = 0
 * when connected). Evaluated as P * (O * chan): O * chan does not depend on the parent, so only one
 * product per bone waits for the parent (Blender's order, (P * O) * chan, differs by rounding only,
 * a few ulps). All three are 3x4 affine maps with an implied last row (0, 0, 0, 1): row r of
 * A * B = sum_k A[r][k] B[k] + (0, 0, 0, A[r][3]). Rows of 4 are (lo, hi) pairs: lo = columns 0-1,
 * hi = columns 2-3; unrolled by hand so that the pairs stay in registers (measured against the
 * scalar code it replaced, GCC 12 -O2: ~30 % fewer instructions, ~8 % less time on the iiwa chain).
 * restrict: P (the parent's matrix) and M (this bone's) are disjoint parts of mats. */
#define MR_ROW_LO(a, u0, u1, u2)                                                                   \
    v2_add(v2_add(v2_scale(u0, (a)[0]), v2_scale(u1, (a)[1])), v2_scale(u2, (a)[2]))
#define MR_ROW_HI(a, u0, u1, u2) v2_add(MR_ROW_LO(a, u0, u1, u2), v2_set(0.0, (a)[3]))
static inline void fk_bone_fast(const double *restrict o, const double *restrict P,
                                const double *restrict v, int use_loc, double *restrict M)
{
    double R[9];
    mr_quat_to_mat3_unchecked(v + 3, R);
    /* chan's rows as pairs; the usual unit scale skips its 9 products (bit for bit the same, x * 1
     * being x; the hot path is bound by the multiplier, measured ~7 % faster on the iiwa chain). */
    mr_v2 c0l = v2_set(R[0], R[1]), c1l = v2_set(R[3], R[4]), c2l = v2_set(R[6], R[7]);
    double r2 = R[2], r5 = R[5], r8 = R[8];
    if (!(v[7] == 1.0 && v[8] == 1.0 && v[9] == 1.0)) {
        const mr_v2 s01 = v2_set(v[7], v[8]);
        c0l = v2_mul(c0l, s01);
        c1l = v2_mul(c1l, s01);
        c2l = v2_mul(c2l, s01);
        r2 *= v[9];
        r5 *= v[9];
        r8 *= v[9];
    }
    const mr_v2 c0h = v2_set(r2, use_loc ? v[0] : 0.0);
    const mr_v2 c1h = v2_set(r5, use_loc ? v[1] : 0.0);
    const mr_v2 c2h = v2_set(r8, use_loc ? v[2] : 0.0);
    const mr_v2 x0l = MR_ROW_LO(o, c0l, c1l, c2l), x0h = MR_ROW_HI(o, c0h, c1h, c2h);
    const mr_v2 x1l = MR_ROW_LO(o + 4, c0l, c1l, c2l), x1h = MR_ROW_HI(o + 4, c0h, c1h, c2h);
    const mr_v2 x2l = MR_ROW_LO(o + 8, c0l, c1l, c2l), x2h = MR_ROW_HI(o + 8, c0h, c1h, c2h);
    if (P) {
        v2_store(M, MR_ROW_LO(P, x0l, x1l, x2l));
        v2_store(M + 2, MR_ROW_HI(P, x0h, x1h, x2h));
        v2_store(M + 4, MR_ROW_LO(P + 4, x0l, x1l, x2l));
        v2_store(M + 6, MR_ROW_HI(P + 4, x0h, x1h, x2h));
        v2_store(M + 8, MR_ROW_LO(P + 8, x0l, x1l, x2l));
        v2_store(M + 10, MR_ROW_HI(P + 8, x0h, x1h, x2h));
    } else {
        v2_store(M, x0l);
        v2_store(M + 2, x0h);
        v2_store(M + 4, x1l);
        v2_store(M + 6, x1h);
        v2_store(M + 8, x2l);
        v2_store(M + 10, x2h);
    }
    M[12] = M[13] = M[14] = 0.0;
    M[15] = 1.0;
}
#undef MR_ROW_LO
#undef MR_ROW_HI

/* Every other bone: Blender's parent transform by cases (mr_sk_bone_frame()). */
static void fk_bone_general(const mr_skel *s, size_t b, const double *v, const double *mats, double *M)
{
    double R[9], A[9], post[3], L[9], h[3], RS[9], B[9], t[3];
    mr_quat_to_mat3_unchecked(v + 3, R);
    mr_sk_bone_frame(s, b, mats, A, post, L, h);
    for (int r = 0; r < 3; r++) {
        RS[3 * r] = R[3 * r] * v[7] * post[0];
        RS[3 * r + 1] = R[3 * r + 1] * v[8] * post[1];
        RS[3 * r + 2] = R[3 * r + 2] * v[9] * post[2];
    }
    mr_mat3_mul(A, RS, B);
    if (s->flags[b] & MR_BONE_CONNECTED) {
        t[0] = t[1] = t[2] = 0.0;
    } else {
        mr_mat3_mul_vec3(L, v, t);
    }
    for (int r = 0; r < 3; r++) {
        M[4 * r] = B[3 * r];
        M[4 * r + 1] = B[3 * r + 1];
        M[4 * r + 2] = B[3 * r + 2];
        M[4 * r + 3] = h[r] + t[r];
    }
    M[12] = M[13] = M[14] = 0.0;
    M[15] = 1.0;
}

/* FK of one bone (v its basis), its parent's matrix already in mats. */
static inline void fk_one(const mr_skel *s, size_t b, const double *v, double *mats)
{
    double *M = mats + 16 * b;
    if (s->fast[b]) {
        int p = s->parent[b];
        fk_bone_fast(s->offs + 12 * b, p >= 0 ? mats + 16 * (size_t)p : NULL, v,
                     !(s->flags[b] & MR_BONE_CONNECTED), M);
    } else {
        fk_bone_general(s, b, v, mats, M);
    }
}

/* FK of one pose, unchecked. */
static inline void fk_pose(const mr_skel *s, const double *pose, double *mats)
{
    for (size_t b = 0; b < s->n; b++)
        fk_one(s, b, pose + MR_POSE_STRIDE * b, mats);
}

void mr_skel_fk_unchecked(const mr_skel *s, const double *pose, double *mats)
{
    fk_pose(s, pose, mats);
}

mr_status mr_skel_fk(const mr_skel *s, const double *pose, double *mats)
{
    if (!s || !pose || !mats) return MR_ERR_ARG;
    /* Checked first (mats is written only on MR_OK, marey.h's rule); the pose is ~10 doubles a
     * bone and stays in cache for the FK pass. */
    mr_status st = mr_skel_check_pose(s, pose, NULL);
    if (st) return st;
    mr_skel_fk_unchecked(s, pose, mats);
    return MR_OK;
}

mr_status mr_skel_fk_batch(const mr_skel *s, size_t n_poses, const double *poses, double *mats,
                           size_t *bad_pose, size_t *bad_bone)
{
    mr_sk_set_bad(bad_pose, (size_t)-1);
    mr_sk_set_bad(bad_bone, (size_t)-1);
    if (!s || (n_poses && (!poses || !mats))) return MR_ERR_ARG;
    const size_t n = s->n, nb = n * n_poses;
    /* Every pose is checked before anything is written (marey.h's rule: outputs only on MR_OK).
     * The check is its own pass over the poses: bone_surely_ok() (branch-free, no sqrt) over all
     * n * n_poses bones as one flat run, the exact check_bone() only for those it does not clear. */
    for (size_t i = 0; i < nb; i++) {
        const double *v = poses + MR_POSE_STRIDE * i;
        if (bone_surely_ok(v)) continue;
        mr_status st = check_bone(v);
        if (st) {
            mr_sk_set_bad(bad_pose, i / n);
            mr_sk_set_bad(bad_bone, i % n);
            return st;
        }
    }
    for (size_t k = 0; k < n_poses; k++)
        fk_pose(s, poses + k * n * MR_POSE_STRIDE, mats + k * n * 16);
    return MR_OK;
}

void mr_skel_point(const double *mats, size_t bone, const double local[3], double out[3])
{
    const double *M = mats + 16 * bone;
    double x = M[0] * local[0] + M[1] * local[1] + M[2] * local[2] + M[3];
    double y = M[4] * local[0] + M[5] * local[1] + M[6] * local[2] + M[7];
    double z = M[8] * local[0] + M[9] * local[1] + M[10] * local[2] + M[11];
    out[0] = x;
    out[1] = y;
    out[2] = z;
}

/* ---- inverse FK: pose matrices -> basis (mr_skel_basis_from_matrices) -------------------------
 * One FK step (mr_sk_bone_frame) is pose.3x3 = A R S diag(post), pose.t = h + L loc, where A, post,
 * L, h depend only on the parent's pose and the bone's flags. Given the pose matrix M of the bone
 * and its parent's pose (FK of the already converted basis, so the child's FK uses exactly the
 * parent marey computes), the basis FK maps to M is:
 *   X   = A^-1 M.3x3 diag(post)^-1      (= R S)
 *   s_c = |X column c|, all three negated when det X < 0 (Blender's mat3_to_rot_size convention:
 *         a mirror is a negative uniform sign, the rotation stays proper)
 *   R   = X diag(s)^-1,  q = the quaternion of R (Shepperd, normalized)
 *   loc = L^-1 (M.t - h)                (a connected bone's loc is ignored by FK: kept as given)
 * Exact whenever X is a rotation times a diagonal (no shear) and a connected bone's head is where
 * FK puts it; the residual reported measures anything else. */

/* The last row of an affine matrix is (0, 0, 0, 1); Blender stores it exactly. This tolerates
 * float32 rounding of a matrix computed elsewhere and still rejects a projective matrix. */
#define MR_AFFINE_EPS 1e-6
/* A 3x3 whose |det| is below this fraction of the product of its column lengths is treated as
 * singular: its inverse FK would amplify float32 noise beyond any use (a column within ~1e-12 rad
 * of the plane of the others). */
#define MR_BASIS_DET_REL_MIN 1e-12

/* Element (r, c) of matrix k of the input, whichever its type and layout. */
static inline double basis_in(const float *mf, const double *md, int column_major, size_t k,
                              int r, int c)
{
    size_t i = 16 * k + (size_t)(column_major ? 4 * c + r : 4 * r + c);
    return mf ? (double)mf[i] : md[i];
}

/* The input matrix k as row-major doubles; MR_OK, or why it cannot be inverted. */
static mr_status basis_read(const float *mf, const double *md, int column_major, size_t k,
                            double M[16])
{
    for (int r = 0; r < 4; r++)
        for (int c = 0; c < 4; c++) M[4 * r + c] = basis_in(mf, md, column_major, k, r, c);
    if (!mr_finite_n(M, 16)) return MR_ERR_NONFINITE;
    if (fabs(M[12]) > MR_AFFINE_EPS || fabs(M[13]) > MR_AFFINE_EPS || fabs(M[14]) > MR_AFFINE_EPS ||
        fabs(M[15] - 1.0) > MR_AFFINE_EPS)
        return MR_ERR_SINGULAR;
    double M3[9];
    mr_mat4_to_mat3(M, M3);
    double vol = mr_mat3_col_len(M3, 0) * mr_mat3_col_len(M3, 1) * mr_mat3_col_len(M3, 2);
    if (!(vol > 0.0) || !(fabs(mr_mat3_det(M3)) > MR_BASIS_DET_REL_MIN * vol))
        return MR_ERR_SINGULAR;
    return MR_OK;
}


/* The basis of bone b that FK maps to M (the derivation above); mats holds its ancestors' poses. */
static mr_status basis_of(const mr_skel *s, size_t b, const double *mats, const double M[16],
                          double *v)
{
    double A[9], post[3], L[9], h[3], Ai[9], M3[9], X[9], R[9], q[4];
    mr_sk_bone_frame(s, b, mats, A, post, L, h);
    if (!mr_mat3_inverse_unchecked(A, Ai)) return MR_ERR_SINGULAR;
    mr_mat4_to_mat3(M, M3);
    for (int c = 0; c < 3; c++) {
        if (!(fabs(post[c]) >= MR_SCALE_MIN)) return MR_ERR_SINGULAR;
        mr_mat3_col_scale(M3, c, 1.0 / post[c]);
    }
    mr_mat3_mul(Ai, M3, X);
    double sgn = mr_mat3_det(X) < 0.0 ? -1.0 : 1.0, sc[3];
    memcpy(R, X, sizeof X);
    for (int c = 0; c < 3; c++) {
        sc[c] = sgn * mr_mat3_col_len(X, c);
        if (!(fabs(sc[c]) >= MR_SCALE_MIN) || !isfinite(sc[c])) return MR_ERR_SINGULAR;
        mr_mat3_col_scale(R, c, 1.0 / sc[c]);
    }
    mr_mat3_to_quat_unchecked(R, q);
    mr_quat_normalize_unchecked(q, q);
    if (!(s->flags[b] & MR_BONE_CONNECTED)) {
        double Li[9], d[3] = {M[3] - h[0], M[7] - h[1], M[11] - h[2]};
        if (!mr_mat3_inverse_unchecked(L, Li)) return MR_ERR_SINGULAR;
        mr_mat3_mul_vec3(Li, d, v);
    }
    memcpy(v + 3, q, sizeof q);
    memcpy(v + 7, sc, sizeof sc);
    return mr_finite_n(v, MR_POSE_STRIDE) ? MR_OK : MR_ERR_SINGULAR;
}

mr_status mr_skel_basis_from_matrices(const mr_skel *s, size_t n_frames, const float *mats_f,
                                      const double *mats_d, int column_major,
                                      size_t rows_per_frame, size_t n_list, const size_t *bones,
                                      const size_t *rows, double *base, double *max_residual,
                                      size_t *bad_frame, size_t *bad_bone)
{
    mr_sk_set_bad(bad_frame, (size_t)-1);
    mr_sk_set_bad(bad_bone, (size_t)-1);
    if (max_residual) *max_residual = 0.0;
    if (!s || (!mats_f) == (!mats_d) || (n_list && !bones) || (n_frames && !base))
        return MR_ERR_ARG;
    const size_t n = s->n;
    if (!rows && n_list && rows_per_frame < n) return MR_ERR_ARG;
    for (size_t j = 0; j < n_list; j++) {
        size_t row = rows ? rows[j] : bones[j];
        if (bones[j] >= n || (j && bones[j] <= bones[j - 1]) || row >= rows_per_frame) {
            mr_sk_set_bad(bad_bone, j);
            return MR_ERR_ARG;
        }
    }
    if (n_frames == 0 || n_list == 0) return MR_OK;
    if (n_frames > (size_t)-1 / (n * MR_POSE_STRIDE * sizeof(double)) ||
        n_frames > (size_t)-1 / (rows_per_frame * 16))
        return MR_ERR_ARG; /* sizes no buffer can have */
    /* Everything checked before anything is written: the base poses, then the listed matrices. */
    for (size_t i = 0; i < n_frames * n; i++) {
        const double *v = base + MR_POSE_STRIDE * i;
        if (bone_surely_ok(v)) continue;
        mr_status st = check_bone(v);
        if (st) {
            mr_sk_set_bad(bad_frame, i / n);
            mr_sk_set_bad(bad_bone, i % n);
            return st;
        }
    }
    double M[16];
    for (size_t k = 0; k < n_frames; k++)
        for (size_t j = 0; j < n_list; j++) {
            mr_status st = basis_read(mats_f, mats_d, column_major,
                                      k * rows_per_frame + (rows ? rows[j] : bones[j]), M);
            if (st) {
                mr_sk_set_bad(bad_frame, k);
                mr_sk_set_bad(bad_bone, bones[j]);
                return st;
            }
        }
    /* Converted into a copy: a failure half way (a parent whose converted pose makes its child's
     * frame singular) leaves base untouched. */
    double *work = malloc(n_frames * n * MR_POSE_STRIDE * sizeof *work);
    double *mats = malloc(n * 16 * sizeof *mats);
    if (!work || !mats) {
        free(work);
        free(mats);
        return MR_ERR_NOMEM;
    }
    memcpy(work, base, n_frames * n * MR_POSE_STRIDE * sizeof *work);
    double worst = 0.0;
    mr_status st = MR_OK;
    for (size_t k = 0; k < n_frames && !st; k++) {
        double *pose = work + k * n * MR_POSE_STRIDE;
        size_t j = 0;
        /* Bones after the last listed one cannot change a listed bone's parent: stop there. */
        for (size_t b = 0; b <= bones[n_list - 1]; b++) {
            double *v = pose + MR_POSE_STRIDE * b;
            int listed = j < n_list && bones[j] == b;
            if (listed) {
                basis_read(mats_f, mats_d, column_major,
                           k * rows_per_frame + (rows ? rows[j] : bones[j]), M);
                st = basis_of(s, b, mats, M, v);
                if (st) {
                    mr_sk_set_bad(bad_frame, k);
                    mr_sk_set_bad(bad_bone, b);
                    break;
                }
                j++;
            }
            fk_one(s, b, v, mats);
            if (listed) {
                const double *F = mats + 16 * b;
                for (int e = 0; e < 12; e++) {
                    double d = fabs(F[e] - M[e]);
                    if (d > worst) worst = d;
                }
            }
        }
    }
    if (!st) {
        memcpy(base, work, n_frames * n * MR_POSE_STRIDE * sizeof *work);
        if (max_residual) *max_residual = worst;
    }
    free(work);
    free(mats);
    return st;
}
