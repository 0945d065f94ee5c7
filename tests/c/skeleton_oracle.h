/* SPDX-License-Identifier: GPL-3.0-or-later */
/* skeleton_oracle.h -- what the skeleton test programs (test_skeleton.c, test_fk.c,
 * test_jacobian.c) share: deterministic random numbers, random trees, joints and poses, and an
 * independent reference FK (the oracle). Test-only; each program includes it once.
 *
 * The reference FK is written here with plain 4x4 matrices and an explicit general 4x4 inverse,
 * following Blender 3.4's BKE_bone_parent_transform_calc_from_matrices and
 * BKE_bone_parent_transform_apply line by line (pose = parent.pose * parent.rest^-1 * rest *
 * basis, extended per flag and inherit-scale mode). Helpers are static inline so a program that
 * uses only some of them compiles warning-free. */
#ifndef MAREY_TESTS_SKELETON_ORACLE_H
#define MAREY_TESTS_SKELETON_ORACLE_H

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "mr_math.h"
#include "skeleton.h"
#include "skeleton_internal.h" /* mr_skel_jacobian_general, the test hook */
#include "skeleton_blender_cases.h"


/* EXPECT(cond, fmt, ...): check.h's CHECK_MSG, one pass or one failure with context. */
#define EXPECT(cond, ...) CHECK_MSG(cond, __VA_ARGS__)


static uint64_t rng_state = 0x5eed5eed12345678ull;
static inline double urand(void) /* splitmix64 -> [-1, 1) */
{
    uint64_t z = (rng_state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    z ^= z >> 31;
    return (double)(z >> 11) * (2.0 / 9007199254740992.0) - 1.0;
}
static inline int irand(int n) { return (int)((urand() + 1.0) * 0.5 * n) % n; }

/* ---- reference 4x4 math (row-major, column vectors; independent of skeleton.c) ------------------- */

typedef struct { double m[4][4]; } M4; /* m[row][col] */

static inline M4 m4_id(void)
{
    M4 r;
    memset(&r, 0, sizeof r);
    for (int i = 0; i < 4; i++) r.m[i][i] = 1.0;
    return r;
}
static inline M4 m4_mul(M4 a, M4 b)
{
    M4 r;
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++) {
            double s = 0;
            for (int k = 0; k < 4; k++) s += a.m[i][k] * b.m[k][j];
            r.m[i][j] = s;
        }
    return r;
}
/* General inverse by Gauss-Jordan with partial pivoting. */
static inline M4 m4_inv(M4 a)
{
    M4 r = m4_id();
    for (int c = 0; c < 4; c++) {
        int piv = c;
        for (int i = c + 1; i < 4; i++)
            if (fabs(a.m[i][c]) > fabs(a.m[piv][c])) piv = i;
        for (int j = 0; j < 4; j++) {
            double t = a.m[c][j];
            a.m[c][j] = a.m[piv][j];
            a.m[piv][j] = t;
            t = r.m[c][j];
            r.m[c][j] = r.m[piv][j];
            r.m[piv][j] = t;
        }
        double d = a.m[c][c];
        for (int j = 0; j < 4; j++) {
            a.m[c][j] /= d;
            r.m[c][j] /= d;
        }
        for (int i = 0; i < 4; i++) {
            if (i == c) continue;
            double f = a.m[i][c];
            for (int j = 0; j < 4; j++) {
                a.m[i][j] -= f * a.m[c][j];
                r.m[i][j] -= f * r.m[c][j];
            }
        }
    }
    return r;
}
static inline M4 m4_from(const double *v)
{
    M4 r;
    memcpy(r.m, v, sizeof r.m);
    return r;
}
static inline void m4_axis(const M4 *a, int c, double v[3])
{
    for (int i = 0; i < 3; i++) v[i] = a->m[i][c];
}
static inline void m4_set_axis(M4 *a, int c, const double v[3])
{
    for (int i = 0; i < 3; i++) a->m[i][c] = v[i];
}
static inline double m4_det3(const M4 *a)
{
    const double(*m)[4] = a->m;
    return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
           m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
           m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
}
/* Blender's orthogonalize_m4_stable(R, 1, normalize), written on 4x4 axes. */
static inline void ref_ortho_y(M4 *R, int normalize)
{
    double v1[3], v2[3], v3[3];
    m4_axis(R, 1, v1);
    m4_axis(R, 0, v2);
    m4_axis(R, 2, v3);
    double l1 = mr_vec3_dot(v1, v1);
    if (l1 > 0) {
        double a = mr_vec3_dot(v2, v1) / l1, b = mr_vec3_dot(v3, v1) / l1;
        for (int i = 0; i < 3; i++) {
            v2[i] -= a * v1[i];
            v3[i] -= b * v1[i];
        }
        if (normalize)
            for (int i = 0; i < 3; i++) v1[i] /= sqrt(l1);
    }
    double n2[3] = {v2[0], v2[1], v2[2]}, n3[3] = {v3[0], v3[1], v3[2]};
    double len2 = mr_vec3_normalize_min(n2, MR_NORMALIZE_TINY_SQ, n2), len3 = mr_vec3_normalize_min(n3, MR_NORMALIZE_TINY_SQ, n3);
    double c = mr_vec3_dot(n2, n3);
    if (fabs(c) > 1e-4 && fabs(c) < 1.0 - FLT_EPSILON) {
        double ang = acos(c), target = ang + (MR_PI / 2 - ang) / 2;
        double t[3];
        for (int i = 0; i < 3; i++) n2[i] -= n3[i] * c;
        double l = mr_vec3_norm(n2);
        for (int i = 0; i < 3; i++) n2[i] = n2[i] * sin(target) / l + n3[i] * cos(target);
        mr_vec3_cross(n2, n3, t);
        mr_vec3_cross(t, n2, n3);
        mr_vec3_normalize_min(n3, MR_NORMALIZE_TINY_SQ, n3);
        if (!normalize) {
            double sf = sqrt(sin(ang));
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
    m4_set_axis(R, 1, v1);
    m4_set_axis(R, 0, v2);
    m4_set_axis(R, 2, v3);
}
static inline void ref_sizes(const M4 *a, double s[3])
{
    for (int c = 0; c < 3; c++) {
        double v[3];
        m4_axis(a, c, v);
        s[c] = mr_vec3_norm(v);
    }
}
static inline void ref_sizes_fix_shear(const M4 *a, double s[3])
{
    ref_sizes(a, s);
    double vol = s[0] * s[1] * s[2];
    if (vol != 0) {
        double f = cbrt(fabs(m4_det3(a) / vol));
        for (int i = 0; i < 3; i++) s[i] *= f;
    }
}
static inline void ref_rescale(M4 *a, const double s[3])
{
    for (int c = 0; c < 3; c++)
        for (int r = 0; r < 3; r++) a->m[r][c] *= s[c];
}

/* Basis T * R * S as BKE_pchan_to_mat4 builds it (quaternion normalized; loc dropped if connected). */
static inline M4 ref_basis(const double *v, int connected)
{
    double q[4] = {v[3], v[4], v[5], v[6]};
    double n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (int i = 0; i < 4; i++) q[i] /= n;
    double w = q[0], x = q[1], y = q[2], z = q[3];
    M4 R = m4_id();
    R.m[0][0] = w * w + x * x - y * y - z * z;
    R.m[0][1] = 2 * (x * y - w * z);
    R.m[0][2] = 2 * (x * z + w * y);
    R.m[1][0] = 2 * (x * y + w * z);
    R.m[1][1] = w * w - x * x + y * y - z * z;
    R.m[1][2] = 2 * (y * z - w * x);
    R.m[2][0] = 2 * (x * z - w * y);
    R.m[2][1] = 2 * (y * z + w * x);
    R.m[2][2] = w * w - x * x - y * y + z * z;
    M4 S = m4_id();
    S.m[0][0] = v[7];
    S.m[1][1] = v[8];
    S.m[2][2] = v[9];
    M4 T = m4_id();
    if (!connected) {
        T.m[0][3] = v[0];
        T.m[1][3] = v[1];
        T.m[2][3] = v[2];
    }
    return m4_mul(T, m4_mul(R, S));
}

/* Reference FK: Blender's parent transform, 4x4 throughout. */
static inline void ref_fk(size_t n, const int *parents, const double *rest, const unsigned *flags,
                   const int *modes, const double *pose, double *out)
{
    M4 *P = malloc(n * sizeof *P);
    for (size_t b = 0; b < n; b++) {
        M4 chan = ref_basis(pose + 10 * b, (flags[b] & MR_BONE_CONNECTED) != 0);
        M4 rest_b = m4_from(rest + 16 * b);
        M4 rotscale, loc_mat;
        double post[3] = {1, 1, 1};
        int p = parents[b];
        unsigned fl = flags[b];
        int mode = modes[b];
        if (p < 0) {
            rotscale = rest_b;
            if (fl & MR_BONE_NO_LOCAL_LOCATION) {
                loc_mat = m4_id();
                for (int i = 0; i < 3; i++) loc_mat.m[i][3] = rest_b.m[i][3];
            } else {
                loc_mat = rest_b;
            }
        } else {
            M4 prest = m4_from(rest + 16 * (size_t)p);
            M4 offs = m4_mul(m4_inv(prest), rest_b); /* parent.rest^-1 * rest */
            M4 ppose = P[p];
            int use_rot = !(fl & MR_BONE_NO_INHERIT_ROT);
            int full = use_rot && mode == MR_INHERIT_FULL;
            if (full) {
                rotscale = m4_mul(ppose, offs);
            } else {
                M4 tmat;
                double ts[3];
                if (use_rot) {
                    tmat = ppose;
                    switch (mode) {
                    case MR_INHERIT_NONE:
                    case MR_INHERIT_AVERAGE:
                        ref_ortho_y(&tmat, 1);
                        break;
                    case MR_INHERIT_ALIGNED:
                        ref_ortho_y(&tmat, 0);
                        for (int c = 0; c < 3; c++) {
                            double v[3];
                            m4_axis(&tmat, c, v);
                            post[c] = mr_vec3_normalize_min(v, MR_NORMALIZE_TINY_SQ, v);
                            m4_set_axis(&tmat, c, v);
                        }
                        break;
                    case MR_INHERIT_NONE_LEGACY:
                        for (int c = 0; c < 3; c++) {
                            double v[3];
                            m4_axis(&tmat, c, v);
                            mr_vec3_normalize_min(v, MR_NORMALIZE_TINY_SQ, v);
                            m4_set_axis(&tmat, c, v);
                        }
                        break;
                    default:
                        break;
                    }
                } else {
                    tmat = prest;
                    switch (mode) {
                    case MR_INHERIT_FULL:
                        ref_sizes(&ppose, ts);
                        ref_rescale(&tmat, ts);
                        break;
                    case MR_INHERIT_FIX_SHEAR:
                        ref_sizes_fix_shear(&ppose, ts);
                        ref_rescale(&tmat, ts);
                        break;
                    case MR_INHERIT_ALIGNED:
                        ref_sizes_fix_shear(&ppose, post);
                        break;
                    default:
                        break;
                    }
                }
                if (mode == MR_INHERIT_AVERAGE) {
                    double f = cbrt(fabs(m4_det3(&ppose)));
                    for (int r = 0; r < 3; r++)
                        for (int c = 0; c < 3; c++) tmat.m[r][c] *= f;
                }
                rotscale = m4_mul(tmat, offs);
                if (mode == MR_INHERIT_FIX_SHEAR) ref_ortho_y(&rotscale, 0);
            }
            if (fl & MR_BONE_NO_LOCAL_LOCATION) {
                M4 bone_loc = m4_id(), rs = ppose;
                for (int i = 0; i < 3; i++) {
                    double s = ppose.m[i][3];
                    for (int k = 0; k < 3; k++) s += ppose.m[i][k] * offs.m[k][3];
                    bone_loc.m[i][3] = s;
                    rs.m[i][3] = 0;
                }
                loc_mat = m4_mul(bone_loc, rs);
            } else if (!full) {
                loc_mat = m4_mul(ppose, offs);
            } else {
                loc_mat = rotscale;
            }
        }
        /* BKE_bone_parent_transform_apply */
        M4 o = m4_mul(rotscale, chan);
        for (int i = 0; i < 3; i++) {
            double s = loc_mat.m[i][3];
            for (int k = 0; k < 3; k++) s += loc_mat.m[i][k] * chan.m[k][3];
            o.m[i][3] = s;
        }
        ref_rescale(&o, post);
        P[b] = o;
        memcpy(out + 16 * b, o.m, sizeof o.m);
    }
    free(P);
}

/* ---- random skeletons and poses ----------------------------------------------------------------- */

static inline void rand_quat(double q[4])
{
    double n;
    do {
        for (int i = 0; i < 4; i++) q[i] = urand();
        n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    } while (n < 0.1 || n > 1.0);
    for (int i = 0; i < 4; i++) q[i] /= n;
}

/* A random rigid matrix with translation in [-2, 2]^3. */
static inline void rand_rigid(double *m)
{
    double q[4];
    rand_quat(q);
    double p[10] = {2 * urand(), 2 * urand(), 2 * urand(), q[0], q[1], q[2], q[3], 1, 1, 1};
    M4 b = ref_basis(p, 0);
    memcpy(m, b.m, sizeof b.m);
}

typedef struct {
    size_t n;
    int parents[40];
    double rest[40 * 16];
    double lengths[40];
    unsigned flags[40];
    int modes[40];
} tree;

/* Random tree; flag_mask / any_mode control which Blender options appear. */
static inline void rand_tree(tree *t, size_t n, unsigned flag_mask, int any_mode)
{
    t->n = n;
    for (size_t i = 0; i < n; i++) {
        t->parents[i] = i == 0 ? -1 : (urand() < -0.8 ? -1 : irand((int)i));
        t->lengths[i] = 0.2 + (urand() + 1.0);
        t->flags[i] = t->parents[i] < 0 ? 0u : ((unsigned)irand(8) & flag_mask);
        t->modes[i] = any_mode ? irand(MR_INHERIT_COUNT) : MR_INHERIT_FULL;
        rand_rigid(t->rest + 16 * i);
        int p = t->parents[i];
        if (p >= 0 && (t->flags[i] & MR_BONE_CONNECTED)) {
            /* Connected: the head sits on the parent's tail, as Blender enforces. */
            const double *pr = t->rest + 16 * (size_t)p;
            for (int r = 0; r < 3; r++) t->rest[16 * i + 4 * r + 3] = pr[4 * r + 3] + pr[4 * r + 1] * t->lengths[p];
        }
    }
}

static inline mr_skel *make_skel(const tree *t)
{
    mr_skel_def d = {t->n, t->parents, t->rest, t->lengths, t->flags, t->modes};
    mr_skel *s = NULL;
    size_t bad = 0;
    mr_status st = mr_skel_create(&d, &s, &bad);
    EXPECT(st == MR_OK, "create status %d bad %zu", (int)st, bad);
    return s;
}

/* Random pose; scale_kind 0: all 1, 1: uniform per bone, 2: non-uniform (some negative). */
static inline void rand_pose(size_t n, double *pose, int scale_kind)
{
    for (size_t b = 0; b < n; b++) {
        double *v = pose + 10 * b, q[4];
        rand_quat(q);
        v[0] = urand();
        v[1] = urand();
        v[2] = urand();
        /* Blender stores floats: a quaternion off unit by ~1e-7 must be normalized, not rejected. */
        double f = 1.0 + 1e-7 * urand();
        for (int i = 0; i < 4; i++) v[3 + i] = q[i] * f;
        double u = 0.5 + 0.5 * (urand() + 1.0);
        for (int i = 0; i < 3; i++) {
            if (scale_kind == 0)
                v[7 + i] = 1.0;
            else if (scale_kind == 1)
                v[7 + i] = u;
            else
                v[7 + i] = (0.4 + 0.8 * (urand() + 1.0)) * (urand() < -0.9 ? -1.0 : 1.0);
        }
    }
}

static inline double max_diff(size_t n, const double *a, const double *b)
{
    double m = 0;
    for (size_t i = 0; i < n; i++)
        if (fabs(a[i] - b[i]) > m) m = fabs(a[i] - b[i]);
    return m;
}


/* One rig of skeleton_blender_cases.h unpacked: each bone's row holds parent, flags, rotation
 * mode, length, rest (16), pose (10) and Blender's pose_bone.matrix (16). */
typedef struct blender_rig {
    size_t n;
    int par[8], md[8];
    unsigned fl[8];
    double len[8], rest[8 * 16], pose[8 * 10], ref[8 * 16];
} blender_rig;

/* Rig k, whose rows start at *row (advanced past them). */
static inline void read_blender_rig(size_t k, size_t *row, blender_rig *g)
{
    g->n = (size_t)BLENDER_RIG_BONES[k];
    for (size_t i = 0; i < g->n; i++, (*row)++) {
        const double *r = BLENDER_RIG_ROWS[*row];
        g->par[i] = (int)r[0];
        g->fl[i] = (unsigned)r[1];
        g->md[i] = (int)r[2];
        g->len[i] = r[3];
        memcpy(g->rest + 16 * i, r + 4, 16 * sizeof(double));
        memcpy(g->pose + 10 * i, r + 20, 10 * sizeof(double));
        memcpy(g->ref + 16 * i, r + 30, 16 * sizeof(double));
    }
}

static inline void rest_pose(size_t n, double *pose)
{
    for (size_t b = 0; b < n; b++) {
        double v[10] = {0, 0, 0, 1, 0, 0, 0, 1, 1, 1};
        memcpy(pose + 10 * b, v, sizeof v);
    }
}

#endif /* MAREY_TESTS_SKELETON_ORACLE_H */
