/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * skeleton.c -- the bone tree: creation from arrays (validated), accessors, joints and their DOF
 * table, and DOF steps (see skeleton.h). Blender's pose rules and FK: fk.c; Jacobians: jacobian.c;
 * shared struct and constants: skeleton_internal.h.
 */
#include "skeleton_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* ---- creation and accessors ------------------------------------------------------------------- */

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
    mr_sk_set_bad(bad_bone, (size_t)-1);
    if (!def || !out || !def->parents || !def->rest || !def->lengths || def->n_bones == 0)
        return MR_ERR_ARG;
    size_t n = def->n_bones;
    if (n > (size_t)0x7fffffff) return MR_ERR_ARG; /* bone indices are ints */
    for (size_t i = 0; i < n; i++) {
        int p = def->parents[i];
        if (p < -1 || (p >= 0 && (size_t)p >= i)) {
            mr_sk_set_bad(bad_bone, i);
            return MR_ERR_TOPOLOGY;
        }
        if (!mr_finite_n(def->rest + 16 * i, 16) || !isfinite(def->lengths[i])) {
            mr_sk_set_bad(bad_bone, i);
            return MR_ERR_NONFINITE;
        }
        if (def->lengths[i] == 0.0) {
            mr_sk_set_bad(bad_bone, i);
            return MR_ERR_ZERO;
        }
        if (def->lengths[i] < 0.0) {
            mr_sk_set_bad(bad_bone, i);
            return MR_ERR_RANGE;
        }
        if (!is_rigid(def->rest + 16 * i)) {
            /* scale, shear, a reflection or a projective last row: the matrix is not a rigid
             * rotation (plus translation), which MR_ERR_NOT_ROTATION names (marey.h) */
            mr_sk_set_bad(bad_bone, i);
            return MR_ERR_NOT_ROTATION;
        }
        if (def->flags && (def->flags[i] & ~(unsigned)MR_BONE_FLAGS_ALL)) {
            mr_sk_set_bad(bad_bone, i);
            return MR_ERR_ARG;
        }
        if (def->inherit_scale &&
            (def->inherit_scale[i] < 0 || def->inherit_scale[i] >= MR_INHERIT_COUNT)) {
            mr_sk_set_bad(bad_bone, i);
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
    if (!mr_finite_n(j->axis, 3) || !mr_finite_n(j->limit_min, 3) || !mr_finite_n(j->limit_max, 3) ||
        !mr_finite_n(j->stiffness, 3) || !isfinite(j->stretch))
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
