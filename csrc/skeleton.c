/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * skeleton.c -- bone tree, Blender-exact FK, joint DOFs and analytic Jacobians (see skeleton.h).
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
#include "skeleton.h"
#include "mr_math.h"

#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Blender's orthogonalize_stable() corrects the angle between the two secondary axes only when
 * |cos| is above 1e-4 and below 1 - FLT_EPSILON (degenerate); the same thresholds here. */
#define MR_ORTHO_MIN_COS 1e-4
#define MR_ORTHO_MAX_COS (1.0 - (double)FLT_EPSILON)
/* A DOF's frame G counts as a similarity (the rigid formula w x (p - o)) when its columns' squared
 * lengths agree and their dot products vanish within this, relative to the squared length; the
 * rigid formula then errs by the same relative amount, far below what the solvers notice. Frames
 * further off (a real non-uniform scale, or Blender's float-built rests of deep chains, measured up
 * to 2.5e-5 off orthonormal) take the linear field M (p - o), exact but a little slower. */
#define MR_SIMILARITY_EPS 1e-6

/* The Jacobian's fast path skips the similarity test of a DOF bone's frame G (and uses a Taylor
 * step for 1 / |G e|) when mr_skel_create has proven ||G^T G - I||_2 <= MR_JAC_PROVEN_DEV for
 * every pose in which the bone and its ancestors have unit scale (see frame_bound in
 * mr_skel_create). 1e-9 is a thousand times inside the similarity test's MR_SIMILARITY_EPS (which
 * then surely passes: |n_i - n_j| <= 2e-9, |d_ij| <= 1e-9, det G > 0) and makes the Taylor step's
 * error (3/8) t^2 (t = |G e|^2 - 1, |t| <= 1e-9 + rounding) below 1e-18, far under one ulp.
 * Rests given in double (robot descriptions, generated rigs) have frames off by rounding only
 * (~1e-15); Blender's float-stored rests (~1e-7 each) are not proven and take the test. */
#define MR_JAC_PROVEN_DEV 1e-9
/* What one level of the chain may add to a frame's singular values by rounding alone: the FK
 * products (two 3-term dot products an entry, entries <= ~1: < 1e-15 each, < 3e-15 in norm),
 * the quaternion's matrix (orthonormal up to a few ulps for any non-zero q: mr_quat_to_mat3_unchecked divides
 * by |q|^2) and the computation of the offset's own bound; 1e-13 allows thirty times that. */
#define MR_FRAME_ROUND 1e-13

/* mr_skel.dof_fast values. */
#define MR_FAST_GENERIC_AXIS 3
#define MR_FAST_PROVEN 4


struct mr_skel {
    size_t n;
    int *parent;
    int *depth;             /* root = 0 */
    size_t *pre;            /* depth-first preorder position: a is b or an ancestor of b iff */
    size_t *sub_end;        /*   pre[a] <= pre[b] < sub_end[a] (the Jacobian's O(1) test) */
    int *hinge_up;          /* the nearest of b and its ancestors with MR_BONE_NO_INHERIT_ROT, or -1 */
    double *rest;           /* n*16 */
    double *offs;           /* n*12: 3x4 of parent.rest^-1 * rest (root: rest) */
    double *length;
    unsigned *flags;
    int *inherit;
    unsigned char *fast;    /* fk_bone_fast(): FULL, inherits rotation, local location, or a root
                               with local location: rotscale = loc_mat = P*O */
    unsigned char *jac_proven; /* the bone's frame is within MR_JAC_PROVEN_DEV of a rotation whenever
                                  it and its ancestors have unit scale (mr_skel_create) */
    double *frame_bound;    /* the bound behind jac_proven: max |singular value - 1| of the frame */
    size_t *child_start;    /* n+1, CSR of direct children */
    size_t *child;          /* n */
    mr_joint_def *joint;
    size_t *first_dof;
    size_t *n_dof_bone;
    mr_dof *dofs;           /* capacity 4n */
    signed char *dof_fast;  /* capacity 4n: per DOF, what the Jacobian's fast path needs to know
                               (one load): -1 when it never applies (prismatic, stretch, a bone
                               ALIGNED under a parent), else MR_FAST_PROVEN if the bone's
                               jac_proven, or'ed with c (0..2) when the local rotation axis is
                               exactly the basis vector e_c (G e is then G's column c), else
                               MR_FAST_GENERIC_AXIS */
    size_t n_dofs;
};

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
static void bone_frame(const mr_skel *s, size_t b, const double *mats, double A[9], double post[3],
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

/* ---- creation and accessors ------------------------------------------------------------------- */

static int finite_n(const double *v, size_t n)
{
    for (size_t i = 0; i < n; i++)
        if (!isfinite(v[i])) return 0;
    return 1;
}

static void set_bad(size_t *bad, size_t i)
{
    if (bad) *bad = i;
}

/* A rest matrix must be a proper rigid transform: R^T R = I and det R = 1 within MR_RIGID_EPS, last
 * row (0, 0, 0, 1). */
static int is_rigid(const double *m)
{
    double R[9];
    mr_mat4_to_mat3(m, R);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j <= i; j++) {
            double d = R[i] * R[j] + R[3 + i] * R[3 + j] + R[6 + i] * R[6 + j];
            if (fabs(d - (i == j ? 1.0 : 0.0)) > MR_RIGID_EPS) return 0;
        }
    if (fabs(mr_mat3_det(R) - 1.0) > MR_RIGID_EPS) return 0;
    if (fabs(m[12]) > MR_RIGID_EPS || fabs(m[13]) > MR_RIGID_EPS || fabs(m[14]) > MR_RIGID_EPS ||
        fabs(m[15] - 1.0) > MR_RIGID_EPS)
        return 0;
    return 1;
}

mr_joint_def mr_joint_def_default(void)
{
    mr_joint_def j;
    memset(&j, 0, sizeof j);
    j.kind = MR_JOINT_SPHERICAL;
    j.axis[2] = 1.0;
    j.limit_model = MR_LIMIT_BLENDER;
    for (int i = 0; i < 3; i++) {
        j.limit_min[i] = -MR_PI;
        j.limit_max[i] = MR_PI;
    }
    return j;
}

static void rebuild_dofs(mr_skel *s)
{
    size_t k = 0;
    for (size_t b = 0; b < s->n; b++) {
        const mr_joint_def *j = &s->joint[b];
        s->first_dof[b] = k;
        mr_dof d;
        d.bone = (int)b;
        switch (j->kind) {
        case MR_JOINT_SPHERICAL:
            for (int a = 0; a < 3; a++) {
                if (j->lock[a]) continue;
                d.kind = MR_JOINT_SPHERICAL;
                d.axis = a;
                d.stiffness = j->stiffness[a];
                s->dof_fast[k] = (signed char)a;
                s->dofs[k++] = d;
            }
            break;
        case MR_JOINT_REVOLUTE:
        case MR_JOINT_PRISMATIC:
            d.kind = j->kind;
            d.axis = -1;
            d.stiffness = j->stiffness[0];
            s->dof_fast[k] = j->kind == MR_JOINT_PRISMATIC ? -1 : MR_FAST_GENERIC_AXIS;
            for (int c = 0; c < 3 && j->kind == MR_JOINT_REVOLUTE; c++)
                if (j->axis[c] == 1.0 && j->axis[(c + 1) % 3] == 0.0 && j->axis[(c + 2) % 3] == 0.0)
                    s->dof_fast[k] = (signed char)c;
            s->dofs[k++] = d;
            break;
        default:
            break;
        }
        if (j->stretch > 0.0) {
            d.kind = MR_DOF_STRETCH;
            d.axis = 3;
            d.stiffness = 1.0 - j->stretch * j->stretch;
            s->dof_fast[k] = -1;
            s->dofs[k++] = d;
        }
        s->n_dof_bone[b] = k - s->first_dof[b];
        /* The bone's own part of the fast path's conditions (rigid_axis()). */
        const int aligned = s->inherit[b] == MR_INHERIT_ALIGNED && s->parent[b] >= 0;
        for (size_t i = s->first_dof[b]; i < k; i++) {
            if (aligned) s->dof_fast[i] = -1;
            if (s->dof_fast[i] >= 0 && s->jac_proven[b]) s->dof_fast[i] |= MR_FAST_PROVEN;
        }
    }
    s->n_dofs = k;
}

void mr_skel_destroy(mr_skel *s)
{
    if (!s) return;
    free(s->parent);
    free(s->depth);
    free(s->pre);
    free(s->sub_end);
    free(s->hinge_up);
    free(s->rest);
    free(s->offs);
    free(s->length);
    free(s->flags);
    free(s->inherit);
    free(s->fast);
    free(s->jac_proven);
    free(s->frame_bound);
    free(s->child_start);
    free(s->child);
    free(s->joint);
    free(s->first_dof);
    free(s->n_dof_bone);
    free(s->dofs);
    free(s->dof_fast);
    free(s);
}

mr_status mr_skel_create(const mr_skel_def *def, mr_skel **out, size_t *bad_bone)
{
    set_bad(bad_bone, (size_t)-1);
    if (!def || !out || !def->parents || !def->rest || !def->lengths || def->n_bones == 0)
        return MR_ERR_ARG;
    size_t n = def->n_bones;
    if (n > (size_t)0x7fffffff) return MR_ERR_ARG; /* bone indices are ints */
    for (size_t i = 0; i < n; i++) {
        int p = def->parents[i];
        if (p < -1 || (p >= 0 && (size_t)p >= i)) {
            set_bad(bad_bone, i);
            return MR_ERR_TOPOLOGY;
        }
        if (!finite_n(def->rest + 16 * i, 16) || !isfinite(def->lengths[i])) {
            set_bad(bad_bone, i);
            return MR_ERR_NONFINITE;
        }
        if (def->lengths[i] == 0.0) {
            set_bad(bad_bone, i);
            return MR_ERR_ZERO;
        }
        if (def->lengths[i] < 0.0) {
            set_bad(bad_bone, i);
            return MR_ERR_RANGE;
        }
        if (!is_rigid(def->rest + 16 * i)) {
            /* scale, shear, a reflection or a projective last row: the matrix is not a rigid
             * rotation (plus translation), which MR_ERR_NOT_ROTATION names (marey.h) */
            set_bad(bad_bone, i);
            return MR_ERR_NOT_ROTATION;
        }
        if (def->flags && (def->flags[i] & ~(unsigned)MR_BONE_FLAGS_ALL)) {
            set_bad(bad_bone, i);
            return MR_ERR_ARG;
        }
        if (def->inherit_scale &&
            (def->inherit_scale[i] < 0 || def->inherit_scale[i] >= MR_INHERIT_COUNT)) {
            set_bad(bad_bone, i);
            return MR_ERR_ARG;
        }
    }
    mr_skel *s = calloc(1, sizeof *s);
    if (!s) return MR_ERR_NOMEM;
    s->n = n;
    s->parent = malloc(n * sizeof *s->parent);
    s->depth = malloc(n * sizeof *s->depth);
    s->pre = malloc(n * sizeof *s->pre);
    s->sub_end = malloc(n * sizeof *s->sub_end);
    s->hinge_up = malloc(n * sizeof *s->hinge_up);
    s->rest = malloc(16 * n * sizeof *s->rest);
    s->offs = malloc(12 * n * sizeof *s->offs);
    s->length = malloc(n * sizeof *s->length);
    s->flags = malloc(n * sizeof *s->flags);
    s->inherit = malloc(n * sizeof *s->inherit);
    s->fast = malloc(n);
    s->jac_proven = malloc(n);
    s->frame_bound = malloc(n * sizeof *s->frame_bound);
    s->child_start = calloc(n + 1, sizeof *s->child_start);
    s->child = malloc(n * sizeof *s->child);
    s->joint = malloc(n * sizeof *s->joint);
    s->first_dof = malloc(n * sizeof *s->first_dof);
    s->n_dof_bone = malloc(n * sizeof *s->n_dof_bone);
    s->dofs = malloc(4 * n * sizeof *s->dofs);
    s->dof_fast = malloc(4 * n);
    if (!s->parent || !s->depth || !s->pre || !s->sub_end || !s->hinge_up || !s->rest || !s->offs || !s->length || !s->flags || !s->inherit ||
        !s->fast || !s->jac_proven || !s->frame_bound || !s->child_start || !s->child || !s->joint || !s->first_dof || !s->n_dof_bone ||
        !s->dofs || !s->dof_fast) {
        mr_skel_destroy(s);
        return MR_ERR_NOMEM;
    }
    memcpy(s->rest, def->rest, 16 * n * sizeof(double));
    memcpy(s->length, def->lengths, n * sizeof(double));
    mr_joint_def fixed = mr_joint_def_default();
    fixed.kind = MR_JOINT_FIXED;
    for (size_t i = 0; i < n; i++) {
        int p = def->parents[i];
        s->parent[i] = p;
        s->depth[i] = p < 0 ? 0 : s->depth[p] + 1;
        s->flags[i] = def->flags ? def->flags[i] : 0u;
        s->hinge_up[i] = (s->flags[i] & MR_BONE_NO_INHERIT_ROT) ? (int)i : p < 0 ? -1 : s->hinge_up[p];
        s->inherit[i] = def->inherit_scale ? def->inherit_scale[i] : MR_INHERIT_FULL;
        /* fk_bone_fast(): pose = P * O * chan (a root: O * chan, its O being its rest). */
        s->fast[i] = (p < 0 && !(s->flags[i] & MR_BONE_NO_LOCAL_LOCATION)) ||
                     (p >= 0 && s->inherit[i] == MR_INHERIT_FULL &&
                      !(s->flags[i] & (MR_BONE_NO_INHERIT_ROT | MR_BONE_NO_LOCAL_LOCATION)));
        s->joint[i] = fixed;
        /* offs = parent.rest^-1 * rest (root: rest), 3x4. */
        const double *r = s->rest + 16 * i;
        double *o = s->offs + 12 * i;
        if (p < 0) {
            memcpy(o, r, 12 * sizeof(double));
        } else {
            const double *pr = s->rest + 16 * (size_t)p;
            double P3[9], Pi[9], R3[9], O3[9], d[3], Ot[3];
            mr_mat4_to_mat3(pr, P3);
            mr_mat4_to_mat3(r, R3);
            mr_mat3_inverse_unchecked(P3, Pi); /* cannot fail: pr passed is_rigid */
            mr_mat3_mul(Pi, R3, O3);
            d[0] = r[3] - pr[3];
            d[1] = r[7] - pr[7];
            d[2] = r[11] - pr[11];
            mr_mat3_mul_vec3(Pi, d, Ot);
            for (int row = 0; row < 3; row++) {
                o[4 * row] = O3[3 * row];
                o[4 * row + 1] = O3[3 * row + 1];
                o[4 * row + 2] = O3[3 * row + 2];
                o[4 * row + 3] = Ot[row];
            }
        }
        /* The Jacobian's proof (MR_JAC_PROVEN_DEV). With unit scales, a bone whose ancestors all
         * inherit FULL with rotation has the frame G = G_parent O R (a root: O R, O its rest),
         * R a rotation. Singular values multiply within bounds: if every singular value of X
         * lies in [1 - x, 1 + x] and of Y in [1 - y, 1 + y], those of XY lie in
         * [1 - z, 1 + z], 1 + z = (1 + x)(1 + y). For O, with f = ||O^T O - I||_F >= the spectral
         * norm, sigma^2 lies in [1 - f, 1 + f], so |sigma - 1| <= f. Rounding adds
         * MR_FRAME_ROUND a level. Then ||G^T G - I||_2 <= (1 + bound)^2 - 1. */
        {
            double O3[9] = {o[0], o[1], o[2], o[4], o[5], o[6], o[8], o[9], o[10]};
            double f2 = 0.0;
            for (int a = 0; a < 3; a++)
                for (int c = 0; c < 3; c++) {
                    double d = O3[a] * O3[c] + O3[3 + a] * O3[3 + c] + O3[6 + a] * O3[6 + c] -
                               (a == c ? 1.0 : 0.0);
                    f2 += d * d;
                }
            /* A negative bound marks a bone whose chain breaks the product form (another inherit
             * mode or a hinge on the way up): so do all its descendants'. */
            int chain_ok = p < 0 || (s->frame_bound[p] >= 0.0 && s->inherit[i] == MR_INHERIT_FULL &&
                                     !(s->flags[i] & MR_BONE_NO_INHERIT_ROT));
            double up = p < 0 ? 0.0 : s->frame_bound[p];
            double bound = (1.0 + up) * (1.0 + sqrt(f2)) * (1.0 + MR_FRAME_ROUND) - 1.0;
            s->frame_bound[i] = chain_ok ? bound : -1.0;
            s->jac_proven[i] = chain_ok && (1.0 + bound) * (1.0 + bound) - 1.0 <= MR_JAC_PROVEN_DEV;
        }
    }
    /* Children in CSR form, in index order. */
    for (size_t i = 0; i < n; i++)
        if (s->parent[i] >= 0) s->child_start[s->parent[i] + 1]++;
    for (size_t i = 0; i < n; i++) s->child_start[i + 1] += s->child_start[i];
    {
        size_t *fill = s->first_dof; /* borrowed as scratch; rebuilt by rebuild_dofs below */
        for (size_t i = 0; i < n; i++) fill[i] = s->child_start[i];
        for (size_t i = 0; i < n; i++)
            if (s->parent[i] >= 0) s->child[fill[s->parent[i]]++] = i;
    }
    /* Depth-first preorder: subtree sizes bottom-up (children follow parents), then each root and
     * each bone's children (in index order) take consecutive ranges. */
    for (size_t i = 0; i < n; i++) s->sub_end[i] = 1;
    for (size_t i = n; i-- > 0;)
        if (s->parent[i] >= 0) s->sub_end[s->parent[i]] += s->sub_end[i];
    {
        size_t next_root = 0;
        for (size_t i = 0; i < n; i++) {
            if (s->parent[i] < 0) {
                s->pre[i] = next_root;
                next_root += s->sub_end[i];
            }
            size_t pos = s->pre[i] + 1;
            for (size_t c = s->child_start[i]; c < s->child_start[i + 1]; c++) {
                s->pre[s->child[c]] = pos;
                pos += s->sub_end[s->child[c]];
            }
        }
        for (size_t i = 0; i < n; i++) s->sub_end[i] += s->pre[i];
    }
    rebuild_dofs(s);
    *out = s;
    return MR_OK;
}

mr_status mr_skel_set_joint(mr_skel *s, size_t bone, const mr_joint_def *j)
{
    if (!s || !j || bone >= s->n) return MR_ERR_ARG;
    if (j->kind < 0 || j->kind >= MR_JOINT_KIND_COUNT) return MR_ERR_ARG;
    if (j->limit_model < 0 || j->limit_model >= MR_LIMIT_MODEL_COUNT) return MR_ERR_ARG;
    if (!finite_n(j->axis, 3) || !finite_n(j->limit_min, 3) || !finite_n(j->limit_max, 3) ||
        !finite_n(j->stiffness, 3) || !isfinite(j->stretch))
        return MR_ERR_NONFINITE;
    mr_joint_def c = *j;
    if (c.kind == MR_JOINT_REVOLUTE || c.kind == MR_JOINT_PRISMATIC) {
        double l = sqrt(mr_vec3_dot(c.axis, c.axis));
        if (!(l > 0.0)) return MR_ERR_ZERO;
        for (int i = 0; i < 3; i++) c.axis[i] /= l;
    }
    for (int i = 0; i < 3; i++) {
        if (c.use_limit[i] && c.limit_min[i] > c.limit_max[i]) return MR_ERR_RANGE;
        if (c.stiffness[i] < 0.0 || c.stiffness[i] >= 1.0) return MR_ERR_RANGE;
        c.lock[i] = c.lock[i] ? 1 : 0;
        c.use_limit[i] = c.use_limit[i] ? 1 : 0;
    }
    if (c.stretch < 0.0 || c.stretch > 1.0) return MR_ERR_RANGE;
    /* Blender ignores a connected bone's location, so a prismatic DOF there could never move it. */
    if (c.kind == MR_JOINT_PRISMATIC && (s->flags[bone] & MR_BONE_CONNECTED)) return MR_ERR_ARG;
    s->joint[bone] = c;
    rebuild_dofs(s);
    return MR_OK;
}

size_t mr_skel_bone_count(const mr_skel *s) { return s ? s->n : 0; }
size_t mr_skel_dof_count(const mr_skel *s) { return s ? s->n_dofs : 0; }
int mr_skel_parent(const mr_skel *s, size_t bone) { return s->parent[bone]; }
double mr_skel_length(const mr_skel *s, size_t bone) { return s->length[bone]; }
const double *mr_skel_rest(const mr_skel *s, size_t bone) { return s->rest + 16 * bone; }
unsigned mr_skel_flags(const mr_skel *s, size_t bone) { return s->flags[bone]; }
int mr_skel_inherit_scale(const mr_skel *s, size_t bone) { return s->inherit[bone]; }
const mr_dof *mr_skel_dofs(const mr_skel *s) { return s->dofs; }
const mr_joint_def *mr_skel_joint(const mr_skel *s, size_t bone) { return &s->joint[bone]; }
size_t mr_skel_bone_first_dof(const mr_skel *s, size_t bone) { return s->first_dof[bone]; }
size_t mr_skel_bone_dof_count(const mr_skel *s, size_t bone) { return s->n_dof_bone[bone]; }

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
    if (!finite_n(v, MR_POSE_STRIDE)) return MR_ERR_NONFINITE;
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
    set_bad(bad_bone, (size_t)-1);
    if (!s || !pose) return MR_ERR_ARG;
    for (size_t b = 0; b < s->n; b++) {
        const double *v = pose + MR_POSE_STRIDE * b;
        if (bone_surely_ok(v)) continue;
        mr_status st = check_bone(v);
        if (st) {
            set_bad(bad_bone, b);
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

/* Every other bone: Blender's parent transform by cases (bone_frame()). */
static void fk_bone_general(const mr_skel *s, size_t b, const double *v, const double *mats, double *M)
{
    double R[9], A[9], post[3], L[9], h[3], RS[9], B[9], t[3];
    mr_quat_to_mat3_unchecked(v + 3, R);
    bone_frame(s, b, mats, A, post, L, h);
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

/* FK of one pose, unchecked. */
static inline void fk_pose(const mr_skel *s, const double *pose, double *mats)
{
    for (size_t b = 0; b < s->n; b++) {
        const double *v = pose + MR_POSE_STRIDE * b;
        double *M = mats + 16 * b;
        if (s->fast[b]) {
            int p = s->parent[b];
            fk_bone_fast(s->offs + 12 * b, p >= 0 ? mats + 16 * (size_t)p : NULL, v,
                         !(s->flags[b] & MR_BONE_CONNECTED), M);
        } else {
            fk_bone_general(s, b, v, mats, M);
        }
    }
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
    set_bad(bad_pose, (size_t)-1);
    set_bad(bad_bone, (size_t)-1);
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
            set_bad(bad_pose, i / n);
            set_bad(bad_bone, i % n);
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

/* ---- DOF steps ---------------------------------------------------------------------------------- */

static inline int scale_compensated(int mode)
{
    return mode == MR_INHERIT_FULL || mode == MR_INHERIT_FIX_SHEAR || mode == MR_INHERIT_ALIGNED ||
           mode == MR_INHERIT_AVERAGE;
}

static void rotate_basis(double *v, const double r[4])
{
    double q[4];
    mr_quat_mul(v + 3, r, q);
    mr_quat_normalize_unchecked(q, v + 3);
}

void mr_skel_apply_step(const mr_skel *s, double *pose, size_t n_cols, const size_t *cols,
                        const double *delta)
{
    size_t k = 0;
    while (k < n_cols) {
        const mr_dof *d = &s->dofs[cols ? cols[k] : k];
        size_t b = (size_t)d->bone;
        double *v = pose + MR_POSE_STRIDE * b;
        const mr_joint_def *j = &s->joint[b];
        switch (d->kind) {
        case MR_JOINT_SPHERICAL: {
            /* One rotation vector from this bone's consecutive spherical columns. */
            double rv[3] = {0, 0, 0}, r[4];
            rv[d->axis] += delta[k];
            while (k + 1 < n_cols) {
                const mr_dof *e = &s->dofs[cols ? cols[k + 1] : k + 1];
                if (e->bone != d->bone || e->kind != MR_JOINT_SPHERICAL) break;
                k++;
                rv[e->axis] += delta[k];
            }
            mr_rotvec_to_quat_unchecked(rv, r);
            rotate_basis(v, r);
            break;
        }
        case MR_JOINT_REVOLUTE: {
            double rv[3] = {j->axis[0] * delta[k], j->axis[1] * delta[k], j->axis[2] * delta[k]}, r[4];
            mr_rotvec_to_quat_unchecked(rv, r);
            rotate_basis(v, r);
            break;
        }
        case MR_JOINT_PRISMATIC:
            for (int i = 0; i < 3; i++) v[i] += j->axis[i] * delta[k];
            break;
        case MR_DOF_STRETCH: {
            double f = 1.0 + delta[k];
            if (f < MR_STRETCH_MIN_FACTOR) f = MR_STRETCH_MIN_FACTOR;
            v[7] *= f;
            v[8] *= f;
            v[9] *= f;
            for (size_t c = s->child_start[b]; c < s->child_start[b + 1]; c++) {
                size_t ch = s->child[c];
                if (!scale_compensated(s->inherit[ch])) continue;
                double *w = pose + MR_POSE_STRIDE * ch;
                w[7] /= f;
                w[8] /= f;
                w[9] /= f;
            }
            break;
        }
        default:
            break;
        }
        k++;
    }
}

/* ---- Jacobian ---------------------------------------------------------------------------------- */

enum { GEN_RIGID, GEN_LINEAR, GEN_TRANS, GEN_SCALE };

typedef struct gen {
    int type;
    int bone;      /* the DOF's bone */
    double w[3];   /* rigid: unit axis; trans: direction */
    double M[9];   /* linear field */
    double o[3];   /* head of the DOF's bone */
} gen;

/* The rotation frame G = pose.3x3 * (S post)^-1 of bone b. */
static void rotation_frame(const mr_skel *s, size_t b, const double *pose, const double *mats,
                           double G[9])
{
    const double *v = pose + MR_POSE_STRIDE * b;
    const double *M = mats + 16 * b;
    double post[3] = {1, 1, 1};
    int aligned = s->inherit[b] == MR_INHERIT_ALIGNED && s->parent[b] >= 0;
    if (!aligned && v[7] == 1.0 && v[8] == 1.0 && v[9] == 1.0) {
        /* The usual unit scale: G is the pose's 3x3 (a copy, no arithmetic). */
        G[0] = M[0], G[1] = M[1], G[2] = M[2];
        G[3] = M[4], G[4] = M[5], G[5] = M[6];
        G[6] = M[8], G[7] = M[9], G[8] = M[10];
        return;
    }
    if (aligned) {
        double A[9], L[9], h[3];
        bone_frame(s, b, mats, A, post, L, h);
    }
    for (int c = 0; c < 3; c++) {
        double f = 1.0 / (v[7 + c] * post[c]);
        G[c] = M[c] * f;
        G[3 + c] = M[4 + c] * f;
        G[6 + c] = M[8 + c] * f;
    }
}

/* The rotation frame of the last bone seen, shared by its (up to 3) rotational columns. */
typedef struct frame_cache {
    int bone;       /* -1: empty */
    int similar;    /* G is a similarity (within MR_SIMILARITY_EPS) */
    int mirrored;   /* det G < 0 (when similar) */
    double G[9];
    double Gi[9];   /* G^-1, when not similar */
} frame_cache;

/* Whether the frame G is a similarity within MR_SIMILARITY_EPS: its columns' squared lengths agree
 * and their dot products vanish, relative to the first's squared length. */
static inline int frame_similar(const double G[9])
{
    double n0 = G[0] * G[0] + G[3] * G[3] + G[6] * G[6];
    double n1 = G[1] * G[1] + G[4] * G[4] + G[7] * G[7];
    double n2 = G[2] * G[2] + G[5] * G[5] + G[8] * G[8];
    double d01 = G[0] * G[1] + G[3] * G[4] + G[6] * G[7];
    double d02 = G[0] * G[2] + G[3] * G[5] + G[6] * G[8];
    double d12 = G[1] * G[2] + G[4] * G[5] + G[7] * G[8];
    double tol = MR_SIMILARITY_EPS * n0;
    return fabs(n1 - n0) <= tol && fabs(n2 - n0) <= tol && fabs(d01) <= tol && fabs(d02) <= tol &&
           fabs(d12) <= tol;
}

/* GCC's basic-block vectorizer (on at -O2 since GCC 12) packs make_gen()'s scalars into pairs
 * through the stack, and the processor then waits on the reloads: measured on the iiwa chain with
 * GCC 12.2 -O2, the 6x7 Jacobian takes ~125 ns with it off for this one function and ~215 ns with
 * it on. The attribute only changes GCC's code generation, never a result; other compilers skip it. */
#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ >= 12
#define MR_NO_SLP __attribute__((optimize("no-tree-slp-vectorize")))
#else
#define MR_NO_SLP
#endif

MR_NO_SLP static void make_gen(const mr_skel *s, const mr_dof *d, const double *pose,
                               const double *mats, frame_cache *fc, gen *g)
{
    size_t b = (size_t)d->bone;
    const double *Mb = mats + 16 * b;
    g->bone = d->bone;
    g->o[0] = Mb[3];
    g->o[1] = Mb[7];
    g->o[2] = Mb[11];
    if (d->kind == MR_DOF_STRETCH) {
        g->type = GEN_SCALE;
        return;
    }
    if (d->kind == MR_JOINT_PRISMATIC) {
        double A[9], post[3], L[9], h[3];
        bone_frame(s, b, mats, A, post, L, h);
        mr_mat3_mul_vec3(L, s->joint[b].axis, g->w);
        g->type = GEN_TRANS;
        return;
    }
    /* The local axis e as scalars, and the frame G in a local array copied to and from the cache
     * whole: a store followed at once by a load of another width or offset (a scalar e[axis] = 1
     * read back as a pair, a cached G stored element by element and read back as pairs, as GCC's
     * vectorizer does) stalls the processor until the store retires; avoiding that pattern halved
     * this function's time on the iiwa chain. */
    double e0, e1, e2;
    if (d->kind == MR_JOINT_SPHERICAL) {
        e0 = d->axis == 0 ? 1.0 : 0.0;
        e1 = d->axis == 1 ? 1.0 : 0.0;
        e2 = d->axis == 2 ? 1.0 : 0.0;
    } else {
        e0 = s->joint[b].axis[0];
        e1 = s->joint[b].axis[1];
        e2 = s->joint[b].axis[2];
    }
    double G[9];
    if (fc->bone != (int)b) {
        rotation_frame(s, b, pose, mats, G);
        fc->similar = frame_similar(G);
        if (fc->similar)
            fc->mirrored = mr_mat3_det(G) < 0.0;
        else
            mr_mat3_inverse_unchecked(G, fc->Gi); /* G is regular: a checked pose has non-zero scales */
        memcpy(fc->G, G, sizeof G);
        fc->bone = (int)b;
    } else {
        memcpy(G, fc->G, sizeof G);
    }
    if (fc->similar) {
        /* G = g Q: M = Q [e]x Q^T = det(Q) [Q e]x (a mirrored frame, from a negative scale
         * upstream, turns the other way). */
        double ge0 = G[0] * e0 + G[1] * e1 + G[2] * e2;
        double ge1 = G[3] * e0 + G[4] * e1 + G[5] * e2;
        double ge2 = G[6] * e0 + G[7] * e1 + G[8] * e2;
        double il = 1.0 / sqrt(ge0 * ge0 + ge1 * ge1 + ge2 * ge2);
        if (fc->mirrored) il = -il;
        g->w[0] = ge0 * il;
        g->w[1] = ge1 * il;
        g->w[2] = ge2 * il;
        g->type = GEN_RIGID;
        return;
    }
    /* M = G [e]x G^-1: the exact linear velocity field of the rotation in armature space. */
    double E[9] = {0, -e2, e1, e2, 0, -e0, -e1, e0, 0}, T[9];
    mr_mat3_mul(G, E, T);
    mr_mat3_mul(T, fc->Gi, g->M);
    g->type = GEN_LINEAR;
}

/* ---- tangents of the parent transform (the slow path of the Jacobian) ----------------------------
 * A non-rigid field (GEN_LINEAR: an ancestor's non-uniform scale) changes the parent's 3x3 by
 * dP = M P, which the non-FULL modes and hinges do not pass on as M: their orthogonalizations,
 * normalizations, column lengths and determinants respond non-linearly. These functions are the
 * forward-mode derivatives (value, tangent) of the functions above, step by step, so the
 * Jacobian stays exact there too. */

static void t_normalize3(const double v[3], const double dv[3], double n[3], double dn[3],
                         double *len, double *dlen)
{
    double l = sqrt(mr_vec3_dot(v, v));
    if (l * l > MR_NORMALIZE_TINY_SQ) {
        double u[3] = {v[0] / l, v[1] / l, v[2] / l};
        double dl = mr_vec3_dot(u, dv);
        for (int i = 0; i < 3; i++) {
            dn[i] = (dv[i] - u[i] * dl) / l; /* d(v/|v|) = (I - u u^T) dv / |v| */
            n[i] = u[i];
        }
        if (len) *len = l;
        if (dlen) *dlen = dl;
    } else {
        for (int i = 0; i < 3; i++) n[i] = dn[i] = 0.0;
        if (len) *len = 0.0;
        if (dlen) *dlen = 0.0;
    }
}

/* d(a x b) = da x b + a x db */
static void t_cross3(const double a[3], const double da[3], const double b[3], const double db[3],
                     double c[3], double dc[3])
{
    double x[3], y[3], z[3];
    mr_vec3_cross(da, b, x);
    mr_vec3_cross(a, db, y);
    mr_vec3_cross(a, b, z);
    for (int i = 0; i < 3; i++) {
        dc[i] = x[i] + y[i];
        c[i] = z[i];
    }
}

/* The derivative of orthogonalize_stable(), following it line by line. */
static void t_orthogonalize_stable(double v1[3], double dv1[3], double v2[3], double dv2[3],
                                   double v3[3], double dv3[3], int normalize)
{
    double l1 = mr_vec3_dot(v1, v1);
    if (l1 > 0.0) {
        double dl1 = 2.0 * mr_vec3_dot(v1, dv1);
        double f2 = mr_vec3_dot(v2, v1) / l1, f3 = mr_vec3_dot(v3, v1) / l1;
        double df2 = (mr_vec3_dot(dv2, v1) + mr_vec3_dot(v2, dv1) - f2 * dl1) / l1;
        double df3 = (mr_vec3_dot(dv3, v1) + mr_vec3_dot(v3, dv1) - f3 * dl1) / l1;
        for (int i = 0; i < 3; i++) {
            dv2[i] -= df2 * v1[i] + f2 * dv1[i];
            dv3[i] -= df3 * v1[i] + f3 * dv1[i];
            v2[i] -= f2 * v1[i];
            v3[i] -= f3 * v1[i];
        }
        if (normalize) t_normalize3(v1, dv1, v1, dv1, NULL, NULL);
    }
    double n2[3], dn2[3], n3[3], dn3[3], len2, dlen2, len3, dlen3;
    t_normalize3(v2, dv2, n2, dn2, &len2, &dlen2);
    t_normalize3(v3, dv3, n3, dn3, &len3, &dlen3);
    double c = mr_vec3_dot(n2, n3), dc = mr_vec3_dot(dn2, n3) + mr_vec3_dot(n2, dn3);
    if (fabs(c) > MR_ORTHO_MIN_COS && fabs(c) < MR_ORTHO_MAX_COS) {
        double angle = acos(c), dangle = -dc / sqrt(1.0 - c * c);
        double target = angle + (0.5 * MR_PI - angle) / 2, dtarget = 0.5 * dangle;
        double m[3], dm[3], u[3], du[3];
        for (int i = 0; i < 3; i++) {
            m[i] = n2[i] - n3[i] * c;
            dm[i] = dn2[i] - dn3[i] * c - n3[i] * dc;
        }
        t_normalize3(m, dm, u, du, NULL, NULL);
        double st = sin(target), ct = cos(target);
        for (int i = 0; i < 3; i++) {
            n2[i] = u[i] * st + n3[i] * ct;
            dn2[i] = du[i] * st + u[i] * ct * dtarget + dn3[i] * ct - n3[i] * st * dtarget;
        }
        double t[3], dt[3], w[3], dw[3];
        t_cross3(n2, dn2, n3, dn3, t, dt);
        t_cross3(t, dt, n2, dn2, w, dw);
        t_normalize3(w, dw, n3, dn3, NULL, NULL);
        if (!normalize) {
            double sa = sin(angle), sf = sqrt(sa), dsf = cos(angle) * dangle / (2.0 * sf);
            for (int i = 0; i < 3; i++) {
                v2[i] = n2[i] * len2 * sf;
                dv2[i] = dn2[i] * len2 * sf + n2[i] * (dlen2 * sf + len2 * dsf);
                v3[i] = n3[i] * len3 * sf;
                dv3[i] = dn3[i] * len3 * sf + n3[i] * (dlen3 * sf + len3 * dsf);
            }
        }
    }
    if (normalize) {
        memcpy(v2, n2, sizeof n2);
        memcpy(dv2, dn2, sizeof dn2);
        memcpy(v3, n3, sizeof n3);
        memcpy(dv3, dn3, sizeof dn3);
    }
}

static void t_orthogonalize_y(double m[9], double dm[9], int normalize)
{
    double x[3], y[3], z[3], dx[3], dy[3], dz[3];
    mr_mat3_col_get(m, 0, x);
    mr_mat3_col_get(m, 1, y);
    mr_mat3_col_get(m, 2, z);
    mr_mat3_col_get(dm, 0, dx);
    mr_mat3_col_get(dm, 1, dy);
    mr_mat3_col_get(dm, 2, dz);
    t_orthogonalize_stable(y, dy, x, dx, z, dz, normalize);
    mr_mat3_col_set(m, 0, x);
    mr_mat3_col_set(m, 1, y);
    mr_mat3_col_set(m, 2, z);
    mr_mat3_col_set(dm, 0, dx);
    mr_mat3_col_set(dm, 1, dy);
    mr_mat3_col_set(dm, 2, dz);
}

/* d det(m) = the sum of the determinants with one column replaced by its tangent. */
static double t_det3(const double m[9], const double dm[9])
{
    double c[3][3], d[3][3], x[3];
    for (int k = 0; k < 3; k++) {
        mr_mat3_col_get(m, k, c[k]);
        mr_mat3_col_get(dm, k, d[k]);
    }
    double r = 0.0;
    mr_vec3_cross(c[1], c[2], x);
    r += mr_vec3_dot(d[0], x);
    mr_vec3_cross(d[1], c[2], x);
    r += mr_vec3_dot(c[0], x);
    mr_vec3_cross(c[1], d[2], x);
    r += mr_vec3_dot(c[0], x);
    return r;
}

static void t_col_len(const double m[9], const double dm[9], int c, double *len, double *dlen)
{
    double v[3], dv[3], n[3], dn[3];
    mr_mat3_col_get(m, c, v);
    mr_mat3_col_get(dm, c, dv);
    t_normalize3(v, dv, n, dn, len, dlen);
}

static void t_size_fix_shear(const double m[9], const double dm[9], double size[3], double dsize[3])
{
    for (int c = 0; c < 3; c++) t_col_len(m, dm, c, &size[c], &dsize[c]);
    double vol = size[0] * size[1] * size[2];
    if (vol != 0.0) {
        double dvol = dsize[0] * size[1] * size[2] + size[0] * dsize[1] * size[2] +
                      size[0] * size[1] * dsize[2];
        double det = mr_mat3_det(m), ddet = t_det3(m, dm);
        double x = fabs(det / vol);
        /* x = |det| / vol, f = cbrt(x): df = f / 3 * (ddet / det - dvol / vol) */
        double f = cbrt(x), df = f / 3.0 * (ddet / det - dvol / vol);
        for (int c = 0; c < 3; c++) {
            dsize[c] = dsize[c] * f + size[c] * df;
            size[c] *= f;
        }
    }
}

/* Tangent of bone c's pose (dB 3x3, dt) given its parent's pose tangent (dP3, dPt). */
static void bone_pose_tangent(const mr_skel *s, size_t c, const double *pose, const double *mats,
                              const double dP3[9], const double dPt[3], double dB[9], double dt[3])
{
    const double *o = s->offs + 12 * c;
    double O3[9] = {o[0], o[1], o[2], o[4], o[5], o[6], o[8], o[9], o[10]};
    double Ot[3] = {o[3], o[7], o[11]};
    unsigned fl = s->flags[c];
    int mode = s->inherit[c];
    size_t p = (size_t)s->parent[c];
    const double *P = mats + 16 * p;
    double P3[9];
    mr_mat4_to_mat3(P, P3);
    double A[9], dA[9], post[3] = {1, 1, 1}, dpost[3] = {0, 0, 0}, dL[9];
    mr_mat3_mul_vec3(dP3, Ot, dt);
    for (int i = 0; i < 3; i++) dt[i] += dPt[i];
    if (fl & MR_BONE_NO_LOCAL_LOCATION)
        memcpy(dL, dP3, sizeof dL);
    else
        mr_mat3_mul(dP3, O3, dL);
    int hinge = (fl & MR_BONE_NO_INHERIT_ROT) != 0;
    if (!hinge && mode == MR_INHERIT_FULL) {
        mr_mat3_mul(P3, O3, A);
        mr_mat3_mul(dP3, O3, dA);
    } else {
        double T[9], dT[9], sz[3], dsz[3];
        if (!hinge) {
            memcpy(T, P3, sizeof T);
            memcpy(dT, dP3, sizeof dT);
            if (mode == MR_INHERIT_NONE || mode == MR_INHERIT_AVERAGE) {
                t_orthogonalize_y(T, dT, 1);
            } else if (mode == MR_INHERIT_ALIGNED || mode == MR_INHERIT_NONE_LEGACY) {
                if (mode == MR_INHERIT_ALIGNED) t_orthogonalize_y(T, dT, 0);
                for (int k = 0; k < 3; k++) {
                    double v[3], dv[3], l, dl;
                    mr_mat3_col_get(T, k, v);
                    mr_mat3_col_get(dT, k, dv);
                    t_normalize3(v, dv, v, dv, &l, &dl);
                    mr_mat3_col_set(T, k, v);
                    mr_mat3_col_set(dT, k, dv);
                    if (mode == MR_INHERIT_ALIGNED) {
                        post[k] = l;
                        dpost[k] = dl;
                    }
                }
            }
        } else {
            mr_mat4_to_mat3(s->rest + 16 * p, T);
            memset(dT, 0, sizeof dT);
            if (mode == MR_INHERIT_FULL || mode == MR_INHERIT_FIX_SHEAR) {
                if (mode == MR_INHERIT_FULL)
                    for (int k = 0; k < 3; k++) t_col_len(P3, dP3, k, &sz[k], &dsz[k]);
                else
                    t_size_fix_shear(P3, dP3, sz, dsz);
                for (int k = 0; k < 3; k++)
                    for (int r = 0; r < 3; r++) {
                        dT[3 * r + k] = T[3 * r + k] * dsz[k];
                        T[3 * r + k] *= sz[k];
                    }
            } else if (mode == MR_INHERIT_ALIGNED) {
                t_size_fix_shear(P3, dP3, post, dpost);
            }
        }
        if (mode == MR_INHERIT_AVERAGE) {
            double det = mr_mat3_det(P3), f = cbrt(fabs(det)), df = f / 3.0 * t_det3(P3, dP3) / det;
            for (int i = 0; i < 9; i++) {
                dT[i] = dT[i] * f + T[i] * df;
                T[i] *= f;
            }
        }
        mr_mat3_mul(T, O3, A);
        mr_mat3_mul(dT, O3, dA);
        if (mode == MR_INHERIT_FIX_SHEAR) t_orthogonalize_y(A, dA, 0);
    }
    /* pose.3x3 = A R S diag(post): dB = dA R S post + A R S dpost; pose.t = h + L loc. */
    const double *v = pose + MR_POSE_STRIDE * c;
    double R[9], RS[9], dRS[9], X[9], Y[9];
    mr_quat_to_mat3_unchecked(v + 3, R);
    for (int r = 0; r < 3; r++)
        for (int k = 0; k < 3; k++) {
            RS[3 * r + k] = R[3 * r + k] * v[7 + k] * post[k];
            dRS[3 * r + k] = R[3 * r + k] * v[7 + k] * dpost[k];
        }
    mr_mat3_mul(dA, RS, X);
    mr_mat3_mul(A, dRS, Y);
    for (int i = 0; i < 9; i++) dB[i] = X[i] + Y[i];
    if (!(fl & MR_BONE_CONNECTED)) {
        double dl[3];
        mr_mat3_mul_vec3(dL, v, dl);
        for (int i = 0; i < 3; i++) dt[i] += dl[i];
    }
}

/* The exact column entries of effector (b, local) for a GEN_LINEAR DOF of bone a, through bones that
 * do not carry the field: propagate the tangent down the path a -> b (found top-down by walking up
 * from b once per depth level: O(depth^2), allocation-free; this is the rare slow path). */
static void linear_column_exact(const mr_skel *s, const double *pose, const double *mats,
                                const gen *g, int a, int b, const double local[3], double dp[3],
                                double om[3])
{
    double dP3[9], dPt[3] = {0, 0, 0}, P3[9];
    mr_mat4_to_mat3(mats + 16 * (size_t)a, P3);
    mr_mat3_mul(g->M, P3, dP3); /* the DOF bone itself: d pose.3x3 = M pose.3x3, head fixed */
    for (int level = s->depth[a] + 1; level <= s->depth[b]; level++) {
        int c = b;
        while (s->depth[c] > level) c = s->parent[c];
        double dB[9], dt[3];
        bone_pose_tangent(s, (size_t)c, pose, mats, dP3, dPt, dB, dt);
        memcpy(dP3, dB, sizeof dB);
        memcpy(dPt, dt, sizeof dt);
    }
    mr_mat3_mul_vec3(dP3, local, dp);
    for (int i = 0; i < 3; i++) dp[i] += dPt[i];
    /* Orientation rows: the skew part of dB B^-1 (the angular velocity when B moves rigidly). */
    double B[9], Bi[9], W[9];
    mr_mat4_to_mat3(mats + 16 * (size_t)b, B);
    if (!mr_mat3_inverse_unchecked(B, Bi)) {
        om[0] = om[1] = om[2] = 0.0;
        return;
    }
    mr_mat3_mul(dP3, Bi, W);
    om[0] = 0.5 * (W[7] - W[5]);
    om[1] = 0.5 * (W[2] - W[6]);
    om[2] = 0.5 * (W[3] - W[1]);
}

/* Columns are taken in blocks of this many: their generators are computed once (make_gen()) into a
 * stack array and shared by every effector, and each effector's point is computed once per block
 * (no allocation, any number of columns). */
#define MR_JAC_BLOCK 16

/* The child of a on the path from a down to b (a a strict ancestor of b). */
static int child_toward(const mr_skel *s, int a, int b)
{
    int c = b;
    while (s->parent[c] != a) c = s->parent[c];
    return c;
}

/* Whether a bone strictly below a on the path to b breaks the linear field (a hinge or an inherit
 * mode other than FULL): then GEN_LINEAR columns take the exact tangent propagation. */
static int field_breaks_below(const mr_skel *s, int a, int b)
{
    for (int c = b; c != a; c = s->parent[c])
        if ((s->flags[c] & MR_BONE_NO_INHERIT_ROT) || s->inherit[c] != MR_INHERIT_FULL) return 1;
    return 0;
}

/* ---- the Jacobian's fast path -------------------------------------------------------------------
 * The common case, decided per call while computing: every requested DOF is rotational (spherical
 * or revolute) on a bone of unit scale that is not ALIGNED under a parent (so its rotation frame G
 * is its pose 3x3, as in rotation_frame()), every such G is a similarity (frame_similar(), the
 * general path's test), and no hinge cuts a column (no MR_BONE_NO_INHERIT_ROT bone strictly below
 * a DOF's bone on the path to an effector that bone moves). Then every column is the general
 * path's GEN_RIGID one, w x (p - o) and w, with w the same expression of G (make_gen()), so the
 * columns are the general path's, bit for bit: only the bookkeeping differs (no generator structs,
 * no frame cache copies, no per-column dispatch, each entry of J written once). Where
 * mr_skel_create proved the frame a rotation (MR_JAC_PROVEN_DEV: double rests, unit scales up the
 * chain) the similarity test and det G are skipped and 1 / |G e| is a Taylor step: the columns
 * then differ from the general path's by an ulp or two. On the iiwa chain (tests/bench/bench_fk.c)
 * this takes the 6x7 Jacobian from ~2500 to ~1100 instructions (callgrind). Returns 0 as soon
 * as the call is not the common case; the general path then redoes it all (it clears J first, so
 * entries written here before that are overwritten). */
typedef struct rigid_state {
    int last;     /* the bone of the previous DOF (-1: none): a spherical joint's DOFs share G */
    int mirrored; /* det G < 0 */
    int proven;   /* G is a rotation within MR_JAC_PROVEN_DEV (no test, Taylor step for 1/|G e|) */
    int verified; /* the last bone whose chain was found unit-scaled (-1: none) */
} rigid_state;

/* The axis w (armature space, as make_gen() computes it) and the head o of DOF k; 0 when the DOF
 * is not the common case. */
/* Forced inline: GCC 12 -O2 keeps rigid_axis() out of line (two call sites), and the call with
 * its spills of w, o and the state made the fast path ~76 ns instead of ~52 ns on the iiwa chain
 * (tests/bench/bench_fk.c). */
#if defined(__GNUC__)
#define MR_ALWAYS_INLINE __attribute__((always_inline)) inline
#else
#define MR_ALWAYS_INLINE inline
#endif

static MR_ALWAYS_INLINE int rigid_axis(const mr_skel *s, const double *pose, const double *mats, size_t k,
                             rigid_state *st, double w[3], double o[3], int *bone)
{
    const int f = s->dof_fast[k];
    if (f < 0) return 0; /* prismatic, stretch, ALIGNED */
    const int b = s->dofs[k].bone;
    /* G is M's 3x3 (rotation_frame() with unit scale, not ALIGNED): G[3r + c] = M[4r + c]. */
    const double *M = mats + 16 * (size_t)b;
    if (b != st->last) {
        const double *v = pose + MR_POSE_STRIDE * (size_t)b;
        if (!(v[7] == 1.0 && v[8] == 1.0 && v[9] == 1.0)) return 0;
        /* Proven (mr_skel_create) when b and its ancestors have unit scale: walk up to the last
         * bone whose whole chain was found so (DOFs come parents first, so the walk is usually
         * one step). */
        int proven = (f & MR_FAST_PROVEN) != 0;
        for (int x = s->parent[b]; proven && x >= 0 && x != st->verified; x = s->parent[x]) {
            const double *u = pose + MR_POSE_STRIDE * (size_t)x;
            proven = u[7] == 1.0 && u[8] == 1.0 && u[9] == 1.0;
        }
        if (proven) {
            st->verified = b;
            st->mirrored = 0; /* det G > 0: G is within 1e-9 of a product of rotations */
        } else {
            const double G[9] = {M[0], M[1], M[2], M[4], M[5], M[6], M[8], M[9], M[10]};
            if (!frame_similar(G)) return 0;
            st->mirrored = mr_mat3_det(G) < 0.0;
        }
        st->proven = proven;
        st->last = b;
    }
    /* G e: for a basis axis e_c, G's column c (make_gen()'s products by 1 and 0 give the same
     * values: x * 1 = x, and the zero terms add nothing). */
    const int c = f & 3;
    double ge0, ge1, ge2;
    if (c != MR_FAST_GENERIC_AXIS) {
        ge0 = M[c];
        ge1 = M[4 + c];
        ge2 = M[8 + c];
    } else {
        const double *e = s->joint[b].axis;
        ge0 = M[0] * e[0] + M[1] * e[1] + M[2] * e[2];
        ge1 = M[4] * e[0] + M[5] * e[1] + M[6] * e[2];
        ge2 = M[8] * e[0] + M[9] * e[1] + M[10] * e[2];
    }
    double x = ge0 * ge0 + ge1 * ge1 + ge2 * ge2, il;
    if (st->proven) {
        /* 1 / sqrt(x) = 1 - t/2 + (3/8) t^2 - ..., t = x - 1, |t| <= ~1e-9: the first two terms
         * are within 1e-18 of it (MR_JAC_PROVEN_DEV), so this differs from the general path's
         * 1 / sqrt(x) by rounding only (an ulp or two). */
        il = 1.5 - 0.5 * x;
    } else {
        il = 1.0 / sqrt(x);
        if (st->mirrored) il = -il;
    }
    w[0] = ge0 * il;
    w[1] = ge1 * il;
    w[2] = ge2 * il;
    o[0] = M[3];
    o[1] = M[7];
    o[2] = M[11];
    *bone = b;
    return 1;
}

/* One effector's entries of a column (DOF bone a, axis w, head o; J0 its first row's entry, rows
 * n_cols apart): w x (pe - o) and w when a moves the effector, else 0; 0 when a hinge cuts it. */
static inline int rigid_entries(const mr_skel *s, int a, const double w[3], const double o[3],
                                const double pe[3], size_t pre_b, int hinge_depth, int with_om,
                                size_t n_cols, double *J0)
{
    double dp[3] = {0, 0, 0}, om[3] = {0, 0, 0};
    if (pre_b >= s->pre[a] && pre_b < s->sub_end[a]) {
        if (hinge_depth > s->depth[a]) return 0;
        double rel[3] = {pe[0] - o[0], pe[1] - o[1], pe[2] - o[2]};
        mr_vec3_cross(w, rel, dp);
        memcpy(om, w, sizeof om);
    }
    J0[0] = dp[0];
    J0[n_cols] = dp[1];
    J0[2 * n_cols] = dp[2];
    if (with_om) {
        J0[3 * n_cols] = om[0];
        J0[4 * n_cols] = om[1];
        J0[5 * n_cols] = om[2];
    }
    return 1;
}

/* An effector's point pe, its preorder position and the depth of its nearest hinge (-1: none;
 * a column of a DOF bone above that depth has a hinge strictly below it on the path). */
static inline void rigid_effector(const mr_skel *s, const double *mats, size_t b,
                                  const double local[3], double pe[3], size_t *pre_b,
                                  int *hinge_depth)
{
    mr_skel_point(mats, b, local, pe);
    *pre_b = s->pre[b];
    const int h = s->hinge_up[b];
    *hinge_depth = h >= 0 ? s->depth[h] : -1;
}

static int jacobian_rigid(const mr_skel *s, const double *pose, const double *mats, size_t n_eff,
                          const size_t *eff_bone, const double *eff_local,
                          const unsigned char *orient, size_t n_cols, const size_t *cols, double *J)
{
    rigid_state st = {-1, 0, 0, -1};
    double w[MR_JAC_BLOCK][3], o[MR_JAC_BLOCK][3], pe[3];
    int bone[MR_JAC_BLOCK], hinge_depth;
    size_t pre_b;
    if (n_eff == 1) {
        /* One effector (the usual IK goal): each column straight into J, no axis buffer. */
        rigid_effector(s, mats, eff_bone[0], eff_local, pe, &pre_b, &hinge_depth);
        const int with_om = orient && orient[0];
        for (size_t i = 0; i < n_cols; i++)
            if (!rigid_axis(s, pose, mats, cols ? cols[i] : i, &st, w[0], o[0], &bone[0]) ||
                !rigid_entries(s, bone[0], w[0], o[0], pe, pre_b, hinge_depth, with_om, n_cols,
                               J + i))
                return 0;
        return 1;
    }
    /* Several: the axes of a block of columns first, shared by every effector. */
    for (size_t k0 = 0; k0 < n_cols; k0 += MR_JAC_BLOCK) {
        size_t nb = n_cols - k0 < MR_JAC_BLOCK ? n_cols - k0 : MR_JAC_BLOCK;
        for (size_t i = 0; i < nb; i++)
            if (!rigid_axis(s, pose, mats, cols ? cols[k0 + i] : k0 + i, &st, w[i], o[i], &bone[i]))
                return 0;
        size_t r = 0;
        for (size_t e = 0; e < n_eff; r += (orient && orient[e]) ? 6 : 3, e++) {
            rigid_effector(s, mats, eff_bone[e], eff_local + 3 * e, pe, &pre_b, &hinge_depth);
            const int with_om = orient && orient[e];
            double *J0 = J + r * n_cols + k0;
            for (size_t i = 0; i < nb; i++)
                if (!rigid_entries(s, bone[i], w[i], o[i], pe, pre_b, hinge_depth, with_om, n_cols,
                                   J0 + i))
                    return 0;
        }
    }
    return 1;
}

size_t mr_skel_jacobian(const mr_skel *s, const double *pose, const double *mats, size_t n_eff,
                        const size_t *eff_bone, const double *eff_local,
                        const unsigned char *orient, size_t n_cols, const size_t *cols, double *J)
{
    size_t rows = 0;
    for (size_t e = 0; e < n_eff; e++) rows += (orient && orient[e]) ? 6 : 3;
    if (jacobian_rigid(s, pose, mats, n_eff, eff_bone, eff_local, orient, n_cols, cols, J))
        return rows;
    return mr_skel_jacobian_general(s, pose, mats, n_eff, eff_bone, eff_local, orient, n_cols, cols,
                                    J);
}

size_t mr_skel_jacobian_general(const mr_skel *s, const double *pose, const double *mats,
                                size_t n_eff, const size_t *eff_bone, const double *eff_local,
                                const unsigned char *orient, size_t n_cols, const size_t *cols,
                                double *J)
{
    size_t rows = 0;
    for (size_t e = 0; e < n_eff; e++) rows += (orient && orient[e]) ? 6 : 3;
    memset(J, 0, rows * n_cols * sizeof(double));
    gen gs[MR_JAC_BLOCK];
    frame_cache fc;
    fc.bone = -1;
    for (size_t k0 = 0; k0 < n_cols; k0 += MR_JAC_BLOCK) {
        size_t nb = n_cols - k0 < MR_JAC_BLOCK ? n_cols - k0 : MR_JAC_BLOCK;
        for (size_t i = 0; i < nb; i++)
            make_gen(s, &s->dofs[cols ? cols[k0 + i] : k0 + i], pose, mats, &fc, &gs[i]);
        size_t r = 0;
        for (size_t e = 0; e < n_eff; r += (orient && orient[e]) ? 6 : 3, e++) {
            const int b = (int)eff_bone[e];
            const int with_om = orient && orient[e];
            const size_t pre_b = s->pre[b];
            double pe[3];
            mr_skel_point(mats, (size_t)b, eff_local + 3 * e, pe);
            for (size_t i = 0; i < nb; i++) {
                const gen *g = &gs[i];
                const int a = g->bone;
                /* Only a's descendants (and a itself) move. */
                if (pre_b < s->pre[a] || pre_b >= s->sub_end[a]) continue;
                double dp[3], om[3] = {0, 0, 0};
                switch (g->type) {
                case GEN_TRANS:
                    memcpy(dp, g->w, sizeof dp);
                    break;
                case GEN_SCALE: {
                    /* The bone itself scales about its head; below its child c on the path,
                     * everything moves with c's head. */
                    const double *ref = pe, *H;
                    double hc[3];
                    if (a != b) {
                        H = mats + 16 * (size_t)child_toward(s, a, b);
                        hc[0] = H[3];
                        hc[1] = H[7];
                        hc[2] = H[11];
                        ref = hc;
                    }
                    dp[0] = ref[0] - g->o[0];
                    dp[1] = ref[1] - g->o[1];
                    dp[2] = ref[2] - g->o[2];
                    break;
                }
                default: {
                    if (g->type == GEN_LINEAR && field_breaks_below(s, a, b)) {
                        linear_column_exact(s, pose, mats, g, a, b, eff_local + 3 * e, dp, om);
                        break;
                    }
                    /* The highest hinge strictly below a on the path cuts the rotation: below it,
                     * everything translates with its head. Found by hopping from hinge to hinge. */
                    int cut = -1;
                    for (int h = s->hinge_up[b]; h >= 0 && s->depth[h] > s->depth[a];) {
                        cut = h;
                        h = s->parent[h] < 0 ? -1 : s->hinge_up[s->parent[h]];
                    }
                    double p[3];
                    if (cut >= 0) {
                        const double *H = mats + 16 * (size_t)cut;
                        p[0] = H[3];
                        p[1] = H[7];
                        p[2] = H[11];
                    } else {
                        memcpy(p, pe, sizeof p);
                    }
                    double rel[3] = {p[0] - g->o[0], p[1] - g->o[1], p[2] - g->o[2]};
                    if (g->type == GEN_RIGID) {
                        mr_vec3_cross(g->w, rel, dp);
                        if (cut < 0) memcpy(om, g->w, sizeof om);
                    } else {
                        mr_mat3_mul_vec3(g->M, rel, dp);
                        if (cut < 0) {
                            /* Angular velocity of the field: the skew part of M. */
                            om[0] = 0.5 * (g->M[7] - g->M[5]);
                            om[1] = 0.5 * (g->M[2] - g->M[6]);
                            om[2] = 0.5 * (g->M[3] - g->M[1]);
                        }
                    }
                    break;
                }
                }
                const size_t k = k0 + i;
                J[(r + 0) * n_cols + k] = dp[0];
                J[(r + 1) * n_cols + k] = dp[1];
                J[(r + 2) * n_cols + k] = dp[2];
                if (with_om) {
                    J[(r + 3) * n_cols + k] = om[0];
                    J[(r + 4) * n_cols + k] = om[1];
                    J[(r + 5) * n_cols + k] = om[2];
                }
            }
        }
    }
    return rows;
}
