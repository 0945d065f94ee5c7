/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * jacobian.c -- analytic Jacobians of effector points (skeleton.h): the general path (the rigid
 * formula, linear fields below non-similar frames, forward-mode tangents of Blender's parent
 * transform for the other modes and hinges) and the fast path for the common rigid case, decided
 * per call. Derivations: fk.c's header comment.
 */
#include "skeleton_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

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
        mr_sk_bone_frame(s, b, mats, A, post, L, h);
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
        mr_sk_bone_frame(s, b, mats, A, post, L, h);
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
