/* SPDX-License-Identifier: GPL-3.0-or-later */
/* test_skeleton.c -- csrc/skeleton.c: Blender-exact FK, DOF steps, Jacobians, validation.
 *
 * Oracles:
 *   - an independent reference FK written here with plain 4x4 matrices and an explicit general
 *     4x4 inverse, following Blender 3.4's BKE_bone_parent_transform_calc_from_matrices and
 *     BKE_bone_parent_transform_apply line by line (pose = parent.pose * parent.rest^-1 * rest *
 *     basis, extended per flag and inherit-scale mode), on random trees, flags, modes and poses;
 *   - properties that need no implementation at all (rest pose gives the rest matrices, connected
 *     bones ignore location, hinge children keep their orientation, NONE drops the parent's scale,
 *     AVERAGE gives the cube root of the volume, FIX_SHEAR leaves no shear and keeps the volume);
 *   - central finite differences of mr_skel_apply_step for every Jacobian column kind.
 * Final line: "N passed, N failed". */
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
static double urand(void) /* splitmix64 -> [-1, 1) */
{
    uint64_t z = (rng_state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    z ^= z >> 31;
    return (double)(z >> 11) * (2.0 / 9007199254740992.0) - 1.0;
}
static int irand(int n) { return (int)((urand() + 1.0) * 0.5 * n) % n; }

/* ---- reference 4x4 math (row-major, column vectors; independent of skeleton.c) ------------------- */

typedef struct { double m[4][4]; } M4; /* m[row][col] */

static M4 m4_id(void)
{
    M4 r;
    memset(&r, 0, sizeof r);
    for (int i = 0; i < 4; i++) r.m[i][i] = 1.0;
    return r;
}
static M4 m4_mul(M4 a, M4 b)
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
static M4 m4_inv(M4 a)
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
static M4 m4_from(const double *v)
{
    M4 r;
    memcpy(r.m, v, sizeof r.m);
    return r;
}
static void m4_axis(const M4 *a, int c, double v[3])
{
    for (int i = 0; i < 3; i++) v[i] = a->m[i][c];
}
static void m4_set_axis(M4 *a, int c, const double v[3])
{
    for (int i = 0; i < 3; i++) a->m[i][c] = v[i];
}
static double m4_det3(const M4 *a)
{
    const double(*m)[4] = a->m;
    return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
           m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
           m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
}
/* Blender's orthogonalize_m4_stable(R, 1, normalize), written on 4x4 axes. */
static void ref_ortho_y(M4 *R, int normalize)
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
static void ref_sizes(const M4 *a, double s[3])
{
    for (int c = 0; c < 3; c++) {
        double v[3];
        m4_axis(a, c, v);
        s[c] = mr_vec3_norm(v);
    }
}
static void ref_sizes_fix_shear(const M4 *a, double s[3])
{
    ref_sizes(a, s);
    double vol = s[0] * s[1] * s[2];
    if (vol != 0) {
        double f = cbrt(fabs(m4_det3(a) / vol));
        for (int i = 0; i < 3; i++) s[i] *= f;
    }
}
static void ref_rescale(M4 *a, const double s[3])
{
    for (int c = 0; c < 3; c++)
        for (int r = 0; r < 3; r++) a->m[r][c] *= s[c];
}

/* Basis T * R * S as BKE_pchan_to_mat4 builds it (quaternion normalized; loc dropped if connected). */
static M4 ref_basis(const double *v, int connected)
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
static void ref_fk(size_t n, const int *parents, const double *rest, const unsigned *flags,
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

static void rand_quat(double q[4])
{
    double n;
    do {
        for (int i = 0; i < 4; i++) q[i] = urand();
        n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    } while (n < 0.1 || n > 1.0);
    for (int i = 0; i < 4; i++) q[i] /= n;
}

/* A random rigid matrix with translation in [-2, 2]^3. */
static void rand_rigid(double *m)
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
static void rand_tree(tree *t, size_t n, unsigned flag_mask, int any_mode)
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

static mr_skel *make_skel(const tree *t)
{
    mr_skel_def d = {t->n, t->parents, t->rest, t->lengths, t->flags, t->modes};
    mr_skel *s = NULL;
    size_t bad = 0;
    mr_status st = mr_skel_create(&d, &s, &bad);
    EXPECT(st == MR_OK, "create status %d bad %zu", (int)st, bad);
    return s;
}

/* Random pose; scale_kind 0: all 1, 1: uniform per bone, 2: non-uniform (some negative). */
static void rand_pose(size_t n, double *pose, int scale_kind)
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

static double max_diff(size_t n, const double *a, const double *b)
{
    double m = 0;
    for (size_t i = 0; i < n; i++)
        if (fabs(a[i] - b[i]) > m) m = fabs(a[i] - b[i]);
    return m;
}

/* ---- FK against the reference ------------------------------------------------------------------ */

/* Tolerance: both sides compute the same products in double; the reference uses a general inverse
 * and a different evaluation order, so they agree to a few hundred ulps of the coordinates (~1e-14
 * for trees this size); 1e-10 leaves margin and still catches any wrong case (errors of 1e-3+). */
#define FK_TOL 1e-10

static void test_fk_matches_reference_every_flag_and_mode(void)
{
    static double pose[40 * 10], a[40 * 16], b[40 * 16];
    double worst = 0;
    int fails = 0;
    for (int trial = 0; trial < 400; trial++) {
        tree t;
        rand_tree(&t, 2 + (size_t)irand(30), MR_BONE_FLAGS_ALL, 1);
        mr_skel *s = make_skel(&t);
        if (!s) return;
        rand_pose(t.n, pose, trial % 3);
        mr_status st = mr_skel_fk(s, pose, a);
        ref_fk(t.n, t.parents, t.rest, t.flags, t.modes, pose, b);
        double d = max_diff(16 * t.n, a, b);
        if (st != MR_OK || d > FK_TOL) fails++;
        if (d > worst) worst = d;
        mr_skel_destroy(s);
    }
    EXPECT(fails == 0, "fk vs reference: %d of 400 trees differ, worst %.3g", fails, worst);
}

/* Each mode alone on a deep chain, with non-uniform scales: a wrong mode shows clearly. */
static void test_fk_matches_reference_per_mode_chain(void)
{
    static double pose[40 * 10], a[40 * 16], b[40 * 16];
    for (int mode = 0; mode < MR_INHERIT_COUNT; mode++)
        for (unsigned fl = 0; fl < 8; fl++) {
            tree t;
            rand_tree(&t, 12, 0, 0);
            for (size_t i = 0; i < t.n; i++) {
                t.parents[i] = (int)i - 1;
                t.modes[i] = mode;
                t.flags[i] = i ? fl : 0;
            }
            mr_skel *s = make_skel(&t);
            if (!s) return;
            rand_pose(t.n, pose, 2);
            EXPECT(mr_skel_fk(s, pose, a) == MR_OK, "fk status");
            ref_fk(t.n, t.parents, t.rest, t.flags, t.modes, pose, b);
            double d = max_diff(16 * t.n, a, b);
            EXPECT(d <= FK_TOL, "mode %d flags %u: fk vs reference %.3g", mode, fl, d);
            mr_skel_destroy(s);
        }
}

/* Blender itself as the oracle (skeleton_blender_cases.h): 40 random rigs evaluated by Blender 3.4.1,
 * every flag, inherit-scale and rotation mode. Blender works in float32, so agreement is ~1e-7 of the
 * rig's size; issue #4 requires 1e-5. */
#define BLENDER_FK_REL_TOL 1e-5

/* One rig of skeleton_blender_cases.h unpacked: each bone's row holds parent, flags, rotation
 * mode, length, rest (16), pose (10) and Blender's pose_bone.matrix (16). */
typedef struct blender_rig {
    size_t n;
    int par[8], md[8];
    unsigned fl[8];
    double len[8], rest[8 * 16], pose[8 * 10], ref[8 * 16];
} blender_rig;

/* Rig k, whose rows start at *row (advanced past them). */
static void read_blender_rig(size_t k, size_t *row, blender_rig *g)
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

static void test_fk_matches_blender_pose_bone_matrix(void)
{
    size_t n_rigs = sizeof BLENDER_RIG_BONES / sizeof BLENDER_RIG_BONES[0], row = 0;
    double worst = 0;
    int bad = 0;
    for (size_t k = 0; k < n_rigs; k++) {
        blender_rig g;
        double out[8 * 16], size = 0, d = 0;
        read_blender_rig(k, &row, &g);
        size_t n = g.n;
        for (size_t i = 0; i < n; i++)
            for (int c = 0; c < 3; c++) size = fmax(size, fabs(g.ref[16 * i + 4 * c + 3]));
        mr_skel_def def = {n, g.par, g.rest, g.len, g.fl, g.md};
        mr_skel *s = NULL;
        size_t bb = 0;
        mr_status st = mr_skel_create(&def, &s, &bb);
        EXPECT(st == MR_OK, "Blender rig %zu rejected: status %d at bone %zu", k, (int)st, bb);
        if (st) continue;
        st = mr_skel_fk(s, g.pose, out);
        EXPECT(st == MR_OK, "Blender rig %zu pose rejected: status %d", k, (int)st);
        d = max_diff(16 * n, out, g.ref) / size;
        if (d > BLENDER_FK_REL_TOL) bad++;
        if (d > worst) worst = d;
        mr_skel_destroy(s);
    }
    EXPECT(bad == 0 && row == sizeof BLENDER_RIG_ROWS / sizeof BLENDER_RIG_ROWS[0],
           "fk vs Blender: %d of %zu rigs off by more than %g of their size (worst %.3g)", bad, n_rigs,
           BLENDER_FK_REL_TOL, worst);
    printf("  fk vs Blender 3.4.1 pose_bone.matrix: %zu rigs, worst %.2g of the rig's size\n", n_rigs, worst);
}

static void rest_pose(size_t n, double *pose)
{
    for (size_t b = 0; b < n; b++) {
        double v[10] = {0, 0, 0, 1, 0, 0, 0, 1, 1, 1};
        memcpy(pose + 10 * b, v, sizeof v);
    }
}

static void test_fk_rest_pose_gives_rest_matrices(void)
{
    static double pose[40 * 10], a[40 * 16];
    double worst = 0;
    for (int trial = 0; trial < 100; trial++) {
        tree t;
        rand_tree(&t, 1 + (size_t)irand(30), MR_BONE_FLAGS_ALL, 1);
        mr_skel *s = make_skel(&t);
        if (!s) return;
        rest_pose(t.n, pose);
        mr_skel_fk(s, pose, a);
        double d = max_diff(16 * t.n, a, t.rest);
        if (d > worst) worst = d;
        mr_skel_destroy(s);
    }
    EXPECT(worst < 1e-12, "rest pose -> rest matrices, worst %.3g", worst);
}

/* A two-bone chain, parent at the origin along +Y (length 1), child along +X from the tail. */
static void two_bones(tree *t, unsigned child_flags, int child_mode, int child_rot)
{
    memset(t, 0, sizeof *t);
    t->n = 2;
    t->parents[0] = -1;
    t->parents[1] = 0;
    t->lengths[0] = t->lengths[1] = 1.0;
    t->flags[1] = child_flags;
    t->modes[1] = child_mode;
    double id[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    memcpy(t->rest, id, sizeof id);
    double c[16] = {1, 0, 0, 0, 0, 1, 0, 1, 0, 0, 1, 0, 0, 0, 0, 1};
    if (child_rot) { /* child rotated 45 degrees about Z, head at the parent's tail */
        double h = sqrt(0.5);
        double r[16] = {h, -h, 0, 0, h, h, 0, 1, 0, 0, 1, 0, 0, 0, 0, 1};
        memcpy(c, r, sizeof r);
    }
    memcpy(t->rest + 16, c, sizeof c);
}

static void test_fk_connected_bone_ignores_location(void)
{
    tree t;
    two_bones(&t, MR_BONE_CONNECTED, MR_INHERIT_FULL, 0);
    mr_skel *s = make_skel(&t);
    double pose[20], a[32], b[32];
    rand_pose(2, pose, 1);
    mr_skel_fk(s, pose, a);
    pose[10] += 0.7;
    pose[11] -= 0.3;
    pose[12] += 1.1;
    mr_skel_fk(s, pose, b);
    EXPECT(max_diff(32, a, b) == 0.0, "connected bone moved by its location");
    /* And its head sits on the parent's tail. */
    double tail[3], loc[3] = {0, 1, 0};
    mr_skel_point(a, 0, loc, tail);
    EXPECT(fabs(tail[0] - a[16 + 3]) + fabs(tail[1] - a[16 + 7]) + fabs(tail[2] - a[16 + 11]) < 1e-14,
           "connected head not on the parent's tail");
    mr_skel_destroy(s);
}

static void test_fk_hinge_child_keeps_orientation(void)
{
    tree t;
    two_bones(&t, MR_BONE_NO_INHERIT_ROT, MR_INHERIT_FULL, 1);
    mr_skel *s = make_skel(&t);
    double pose[20], a[32];
    rest_pose(2, pose);
    rand_quat(pose + 3); /* rotate the parent only */
    mr_skel_fk(s, pose, a);
    double R0[9], R1[9];
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++) {
            R0[3 * r + c] = t.rest[16 + 4 * r + c];
            R1[3 * r + c] = a[16 + 4 * r + c];
        }
    EXPECT(max_diff(9, R0, R1) < 1e-14, "hinge child turned with its parent");
    double tail[3], loc[3] = {0, 1, 0};
    mr_skel_point(a, 0, loc, tail);
    EXPECT(fabs(tail[0] - a[16 + 3]) + fabs(tail[1] - a[16 + 7]) + fabs(tail[2] - a[16 + 11]) < 1e-14,
           "hinge child's head left the parent's tail");
    mr_skel_destroy(s);
}

static void test_fk_no_local_location_moves_along_parent_axes(void)
{
    tree t;
    two_bones(&t, MR_BONE_NO_LOCAL_LOCATION, MR_INHERIT_FULL, 1);
    mr_skel *s = make_skel(&t);
    double pose[20], a[32], b[32];
    rest_pose(2, pose);
    mr_skel_fk(s, pose, a);
    pose[10] = 0.5; /* +X of the parent (= armature X), although the child is turned 45 degrees */
    mr_skel_fk(s, pose, b);
    EXPECT(fabs(b[16 + 3] - a[16 + 3] - 0.5) < 1e-15 && fabs(b[16 + 7] - a[16 + 7]) < 1e-15,
           "local location off: moved (%g, %g) instead of (0.5, 0)", b[16 + 3] - a[16 + 3],
           b[16 + 7] - a[16 + 7]);
    /* With local location on, the same loc follows the child's own rest X = (h, h, 0). */
    mr_skel_destroy(s);
    two_bones(&t, 0, MR_INHERIT_FULL, 1);
    s = make_skel(&t);
    mr_skel_fk(s, pose, b);
    double h = sqrt(0.5) * 0.5;
    EXPECT(fabs(b[16 + 3] - h) < 1e-15 && fabs(b[16 + 7] - 1.0 - h) < 1e-15,
           "local location on: head (%g, %g)", b[16 + 3], b[16 + 7]);
    mr_skel_destroy(s);
}

static void test_fk_inherit_scale_modes_by_their_definition(void)
{
    double pose[20], a[32];
    tree t;
    /* Parent scaled (1, 2, 4) (volume 8), child turned 45 degrees about Z. */
    for (int mode = 0; mode < MR_INHERIT_COUNT; mode++) {
        two_bones(&t, 0, mode, 1);
        mr_skel *s = make_skel(&t);
        rest_pose(2, pose);
        pose[7] = 1;
        pose[8] = 2;
        pose[9] = 4;
        mr_skel_fk(s, pose, a);
        const double *c = a + 16;
        double r3[9], c0[3], c1[3], c2[3];
        mr_mat4_to_mat3(c, r3);
        mr_mat3_col_get(r3, 0, c0), mr_mat3_col_get(r3, 1, c1), mr_mat3_col_get(r3, 2, c2);
        double n0 = mr_vec3_norm(c0), n1 = mr_vec3_norm(c1), n2 = mr_vec3_norm(c2);
        double shear = fabs(mr_vec3_dot(c0, c1)) + fabs(mr_vec3_dot(c0, c2)) + fabs(mr_vec3_dot(c1, c2));
        double det = mr_mat3_det(r3);
        switch (mode) {
        case MR_INHERIT_FULL: /* the child sees the parent's non-uniform scale: sheared */
            EXPECT(shear > 0.1 && fabs(det - 8) < 1e-12, "FULL: shear %g det %g", shear, det);
            break;
        case MR_INHERIT_FIX_SHEAR: /* no shear, same volume */
            EXPECT(shear < 1e-12 && fabs(det - 8) < 1e-12, "FIX_SHEAR: shear %g det %g", shear, det);
            break;
        case MR_INHERIT_ALIGNED: /* parent's per-axis scale on the child's own axes */
            EXPECT(shear < 1e-12 && fabs(n0 - 1) < 1e-12 && fabs(n1 - 2) < 1e-12 &&
                       fabs(n2 - 4) < 1e-12,
                   "ALIGNED: sizes %g %g %g shear %g", n0, n1, n2, shear);
            break;
        case MR_INHERIT_AVERAGE: /* uniform cube root of the volume: 2 */
            EXPECT(shear < 1e-12 && fabs(n0 - 2) < 1e-12 && fabs(n1 - 2) < 1e-12 &&
                       fabs(n2 - 2) < 1e-12,
                   "AVERAGE: sizes %g %g %g", n0, n1, n2);
            break;
        case MR_INHERIT_NONE:
            EXPECT(shear < 1e-12 && fabs(n0 - 1) < 1e-12 && fabs(n1 - 1) < 1e-12 &&
                       fabs(n2 - 1) < 1e-12,
                   "NONE: sizes %g %g %g", n0, n1, n2);
            break;
        case MR_INHERIT_NONE_LEGACY: /* parent's axes normalized: unit, and here unsheared */
            EXPECT(fabs(det - 1) < 1e-12, "NONE_LEGACY: det %g", det);
            break;
        }
        /* Whatever the mode, the head follows the scaled parent's tail: (0, 2, 0). */
        EXPECT(fabs(c[3]) < 1e-15 && fabs(c[7] - 2) < 1e-15 && fabs(c[11]) < 1e-15,
               "mode %d: head (%g %g %g)", mode, c[3], c[7], c[11]);
        mr_skel_destroy(s);
    }
}

/* Blender's orthogonalize_stable only straightens the two secondary axes when their shear is
 * |cos| > 1e-4: a parent scaled (1 + eps, 1, 1) and a child turned 45 degrees about Y shears the
 * child's X and Z by cos = ((1 + eps)^2 - 1) / ((1 + eps)^2 + 1) ~ eps. FIX_SHEAR must keep a 5e-5 shear
 * and remove a 1e-3 one. */
static void test_fk_fix_shear_keeps_blenders_small_shear_threshold(void)
{
    double h = sqrt(0.5);
    for (int big = 0; big < 2; big++) {
        tree t;
        two_bones(&t, 0, MR_INHERIT_FIX_SHEAR, 0);
        double r[16] = {h, 0, h, 0, 0, 1, 0, 1, -h, 0, h, 0, 0, 0, 0, 1};
        memcpy(t.rest + 16, r, sizeof r);
        mr_skel *s = make_skel(&t);
        double pose[20], a[32];
        rest_pose(2, pose);
        double eps = big ? 1e-3 : 5e-5;
        pose[7] = 1 + eps;
        mr_skel_fk(s, pose, a);
        double m3[9], x[3], z[3];
        mr_mat4_to_mat3(a + 16, m3);
        mr_mat3_col_get(m3, 0, x), mr_mat3_col_get(m3, 2, z);
        double c = mr_vec3_dot(x, z) / (mr_vec3_norm(x) * mr_vec3_norm(z));
        if (big)
            EXPECT(fabs(c) < 1e-12, "FIX_SHEAR left a shear cos %g above the threshold", c);
        else
            EXPECT(fabs(fabs(c) - ((1 + eps) * (1 + eps) - 1) / ((1 + eps) * (1 + eps) + 1)) < 1e-12,
                   "FIX_SHEAR removed a shear (cos %g) below Blender's threshold", c);
        mr_skel_destroy(s);
    }
}

static void test_fk_normalizes_non_unit_quaternion(void)
{
    tree t;
    rand_tree(&t, 6, MR_BONE_FLAGS_ALL, 1);
    mr_skel *s = make_skel(&t);
    double pose[60], a[96], b[96];
    rand_pose(6, pose, 2);
    mr_skel_fk(s, pose, a);
    for (size_t k = 0; k < 6; k++)
        for (int i = 0; i < 4; i++) pose[10 * k + 3 + i] *= 1.000009; /* within MR_UNIT_EPS */
    EXPECT(mr_skel_fk(s, pose, b) == MR_OK, "fk rejected a quaternion within MR_UNIT_EPS");
    EXPECT(max_diff(96, a, b) < 1e-13, "non-unit quaternion not normalized: %g", max_diff(96, a, b));
    mr_skel_destroy(s);
}

/* Blender's normalize_qt turns a zero quaternion into (0, 1, 0, 0): Blender 3.4.1 shows a root bone
 * with rotation_quaternion (0, 0, 0, 0) as diag(1, -1, -1). The checked FK rejects it; the
 * unchecked one must still agree with Blender. */
static void test_fk_unchecked_zero_quaternion_is_blenders_half_turn(void)
{
    tree t;
    rand_tree(&t, 1, 0, 0);
    double id[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    memcpy(t.rest, id, sizeof id);
    mr_skel *s = make_skel(&t);
    double pose[10] = {0, 0, 0, 0, 0, 0, 0, 1, 1, 1}, m[16];
    EXPECT(mr_skel_fk(s, pose, m) == MR_ERR_ZERO, "checked fk accepted a zero quaternion");
    mr_skel_fk_unchecked(s, pose, m);
    double want[16] = {1, 0, 0, 0, 0, -1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1};
    EXPECT(max_diff(16, m, want) == 0.0, "zero quaternion: not Blender's half turn about X");
    mr_skel_destroy(s);
}

static void test_fk_batch_equals_loop(void)
{
    tree t;
    rand_tree(&t, 9, MR_BONE_FLAGS_ALL, 1);
    mr_skel *s = make_skel(&t);
    double poses[5 * 90], a[5 * 144], b[144];
    for (int k = 0; k < 5; k++) rand_pose(9, poses + 90 * k, k % 3);
    size_t bad_pose = 0, bad_bone = 0;
    EXPECT(mr_skel_fk_batch(s, 5, poses, a, &bad_pose, &bad_bone) == MR_OK, "batch status");
    EXPECT(bad_pose == (size_t)-1 && bad_bone == (size_t)-1, "batch OK but blames pose %zu bone %zu",
           bad_pose, bad_bone);
    double worst = 0;
    for (int k = 0; k < 5; k++) {
        mr_skel_fk(s, poses + 90 * k, b);
        double d = max_diff(144, a + 144 * k, b);
        if (d > worst) worst = d;
    }
    EXPECT(worst == 0.0, "batch differs from the loop by %g", worst);
    /* Each error of mr_skel_check_pose, in a later pose and bone, is found by the batch's check,
     * with the same status and the bad pose and bone named; nothing at all is written (marey.h's
     * rule), not even the poses before it: every entry keeps its sentinel. */
    static const struct { int field; double value; mr_status st; } bad[] = {
        {4, NAN, MR_ERR_NONFINITE},       {0, INFINITY, MR_ERR_NONFINITE},
        {9, -INFINITY, MR_ERR_NONFINITE}, {3, 0.0, MR_ERR_NOT_UNIT}, /* |q| = 0 -> see below */
        {8, 1e-13, MR_ERR_ZERO},          {7, -1e-13, MR_ERR_ZERO},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        double p2[5 * 90];
        memcpy(p2, poses, sizeof p2);
        size_t k = 3, bone = 1 + i % 8;
        double *v = p2 + 90 * k + 10 * bone;
        mr_status want = bad[i].st;
        if (bad[i].field == 3) {
            /* q = (0, 0.6, 0, 0.8 * (1 + 3e-5)): |q| off 1 by 2.4e-5 > MR_UNIT_EPS. */
            v[3] = 0.0;
            v[4] = 0.6;
            v[5] = 0.0;
            v[6] = 0.8 * (1 + 3e-5);
        } else {
            v[bad[i].field] = bad[i].value;
        }
        size_t cb = 0;
        EXPECT(mr_skel_check_pose(s, p2 + 90 * k, &cb) == want && cb == bone,
               "case %zu: check_pose status/bone mismatch", i);
        /* A sentinel no FK can produce (the last row is always (0, 0, 0, 1), and no rig here
         * reaches 12345). */
        for (size_t j = 0; j < sizeof a / sizeof a[0]; j++) a[j] = -12345.0;
        mr_status st = mr_skel_fk_batch(s, 5, p2, a, &bad_pose, &bad_bone);
        EXPECT(st == want && bad_pose == k && bad_bone == bone,
               "case %zu: batch gave status %d pose %zu bone %zu, want %d pose %zu bone %zu", i, (int)st,
               bad_pose, bad_bone, (int)want, k, bone);
        size_t written = 0;
        for (size_t j = 0; j < sizeof a / sizeof a[0]; j++) written += a[j] != -12345.0;
        EXPECT(written == 0, "case %zu: %zu output entries written on failure", i, written);
    }
    /* A zero quaternion is MR_ERR_ZERO, as in mr_skel_check_pose. */
    poses[90 * 2 + 10 * 5 + 3] = poses[90 * 2 + 10 * 5 + 4] = 0.0;
    poses[90 * 2 + 10 * 5 + 5] = poses[90 * 2 + 10 * 5 + 6] = 0.0;
    /* With two bad poses, the first in pose order is named (pose 2 bone 5 before pose 4 bone 0). */
    poses[90 * 4 + 7] = NAN;
    for (size_t j = 0; j < sizeof a / sizeof a[0]; j++) a[j] = -12345.0;
    EXPECT(mr_skel_fk_batch(s, 5, poses, a, &bad_pose, &bad_bone) == MR_ERR_ZERO && bad_pose == 2 &&
               bad_bone == 5,
           "batch with a zero quaternion: pose %zu bone %zu", bad_pose, bad_bone);
    size_t written = 0;
    for (size_t j = 0; j < sizeof a / sizeof a[0]; j++) written += a[j] != -12345.0;
    EXPECT(written == 0, "zero quaternion: %zu output entries written on failure", written);
    EXPECT(mr_skel_fk_batch(s, 5, poses, a, NULL, NULL) == MR_ERR_ZERO, "NULL bad_pose/bad_bone");
    EXPECT(mr_skel_fk_batch(s, 0, NULL, NULL, NULL, NULL) == MR_OK, "empty batch");
    mr_skel_destroy(s);
}

/* ---- DOFs, steps, Jacobians --------------------------------------------------------------------- */

static void test_dof_table_layout(void)
{
    tree t;
    rand_tree(&t, 4, 0, 0);
    for (size_t i = 0; i < 4; i++) t.parents[i] = (int)i - 1;
    mr_skel *s = make_skel(&t);
    EXPECT(mr_skel_dof_count(s) == 0, "new skeleton has DOFs");
    mr_joint_def j = mr_joint_def_default();
    j.lock[1] = 1;
    j.stiffness[2] = 0.25;
    EXPECT(mr_skel_set_joint(s, 0, &j) == MR_OK, "spherical");
    j = mr_joint_def_default();
    j.kind = MR_JOINT_REVOLUTE;
    j.axis[0] = 0;
    j.axis[1] = 0;
    j.axis[2] = 3; /* normalized by set_joint */
    j.stretch = 0.5;
    EXPECT(mr_skel_set_joint(s, 2, &j) == MR_OK, "revolute");
    j = mr_joint_def_default();
    j.kind = MR_JOINT_PRISMATIC;
    EXPECT(mr_skel_set_joint(s, 3, &j) == MR_OK, "prismatic");
    const mr_dof *d = mr_skel_dofs(s);
    EXPECT(mr_skel_dof_count(s) == 5, "dof count %zu", mr_skel_dof_count(s));
    EXPECT(d[0].bone == 0 && d[0].axis == 0 && d[1].bone == 0 && d[1].axis == 2 &&
               d[1].stiffness == 0.25,
           "spherical DOFs skip the locked Y");
    EXPECT(d[2].bone == 2 && d[2].kind == MR_JOINT_REVOLUTE && d[2].axis == -1, "revolute DOF");
    EXPECT(d[3].bone == 2 && d[3].kind == MR_DOF_STRETCH && d[3].axis == 3 &&
               fabs(d[3].stiffness - 0.75) < 1e-15,
           "stretch DOF after the bone's rotation, stiffness 1 - s^2");
    EXPECT(d[4].bone == 3 && d[4].kind == MR_JOINT_PRISMATIC, "prismatic DOF");
    EXPECT(mr_skel_bone_first_dof(s, 2) == 2 && mr_skel_bone_dof_count(s, 2) == 2 &&
               mr_skel_bone_dof_count(s, 1) == 0,
           "per-bone DOF ranges");
    EXPECT(fabs(mr_skel_joint(s, 2)->axis[2] - 1.0) < 1e-15, "axis normalized");
    EXPECT(mr_skel_bone_count(s) == 4 && mr_skel_parent(s, 3) == 2 && mr_skel_length(s, 1) == t.lengths[1] &&
               mr_skel_rest(s, 2)[7] == t.rest[32 + 7] && mr_skel_flags(s, 1) == 0 &&
               mr_skel_inherit_scale(s, 1) == MR_INHERIT_FULL,
           "accessors");
    mr_skel_destroy(s);
}

static void test_apply_step_spherical_is_right_multiplied_exp(void)
{
    tree t;
    rand_tree(&t, 1, 0, 0);
    mr_skel *s = make_skel(&t);
    mr_joint_def j = mr_joint_def_default();
    mr_skel_set_joint(s, 0, &j);
    double pose[10];
    rand_pose(1, pose, 0);
    double q0[4] = {pose[3], pose[4], pose[5], pose[6]};
    double d[3] = {0.3, -0.2, 0.5};
    mr_skel_apply_step(s, pose, 3, NULL, d);
    /* Expected: q0 * (cos(t/2), sin(t/2) d/t). */
    double th = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    double r[4] = {cos(th / 2), sin(th / 2) * d[0] / th, sin(th / 2) * d[1] / th, sin(th / 2) * d[2] / th};
    double e[4] = {q0[0] * r[0] - q0[1] * r[1] - q0[2] * r[2] - q0[3] * r[3],
                   q0[0] * r[1] + q0[1] * r[0] + q0[2] * r[3] - q0[3] * r[2],
                   q0[0] * r[2] - q0[1] * r[3] + q0[2] * r[0] + q0[3] * r[1],
                   q0[0] * r[3] + q0[1] * r[2] - q0[2] * r[1] + q0[3] * r[0]};
    double n = sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2] + e[3] * e[3]);
    double err = 0;
    for (int i = 0; i < 4; i++) err = fmax(err, fabs(pose[3 + i] - e[i] / n));
    EXPECT(err < 1e-15, "spherical step: %g", err);
    mr_skel_destroy(s);
}

static void test_apply_step_stretch_compensates_children(void)
{
    tree t;
    rand_tree(&t, 3, 0, 0);
    t.parents[1] = 0;
    t.parents[2] = 1;
    t.modes[1] = MR_INHERIT_FULL;
    t.modes[2] = MR_INHERIT_FULL;
    mr_skel *s = make_skel(&t);
    mr_joint_def j = mr_joint_def_default();
    j.stretch = 1.0;
    mr_skel_set_joint(s, 0, &j);
    double pose[30], a[48], b[48];
    rand_pose(3, pose, 1);
    mr_skel_fk(s, pose, a);
    size_t col = 3; /* bone 0: X Y Z then stretch */
    double d = 0.5;
    mr_skel_apply_step(s, pose, 1, &col, &d);
    mr_skel_fk(s, pose, b);
    /* Bone 0's tail moved to 1.5x its distance from the head; bone 1 kept its 3x3. */
    double loc[3] = {0, t.lengths[0], 0}, ta[3], tb[3];
    mr_skel_point(a, 0, loc, ta);
    mr_skel_point(b, 0, loc, tb);
    double err = 0;
    for (int i = 0; i < 3; i++) err = fmax(err, fabs((tb[i] - b[4 * i + 3]) - 1.5 * (ta[i] - a[4 * i + 3])));
    EXPECT(err < 1e-13, "stretch: tail not at 1.5x (%g)", err);
    double R1a[9], R1b[9], R2a[9], R2b[9];
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++) {
            R1a[3 * r + c] = a[16 + 4 * r + c];
            R1b[3 * r + c] = b[16 + 4 * r + c];
            R2a[3 * r + c] = a[32 + 4 * r + c];
            R2b[3 * r + c] = b[32 + 4 * r + c];
        }
    EXPECT(max_diff(9, R1a, R1b) < 1e-13 && max_diff(9, R2a, R2b) < 1e-13,
           "stretch changed the children's 3x3 (%g, %g)", max_diff(9, R1a, R1b), max_diff(9, R2a, R2b));
    mr_skel_destroy(s);
}

static void fd_jacobian(mr_skel *s, const double *pose, const double *mats0, size_t n_eff,
                        const size_t *eb, const double *el, const unsigned char *orient, double h,
                        double *J)
{
    size_t n = mr_skel_bone_count(s), nd = mr_skel_dof_count(s);
    double *pp = malloc(n * 10 * sizeof *pp), *pm = malloc(n * 10 * sizeof *pm);
    double *mp = malloc(n * 16 * sizeof *mp), *mm = malloc(n * 16 * sizeof *mm);
    for (size_t k = 0; k < nd; k++) {
        memcpy(pp, pose, n * 10 * sizeof *pp);
        memcpy(pm, pose, n * 10 * sizeof *pm);
        double dp = h, dm = -h;
        mr_skel_apply_step(s, pp, 1, &k, &dp);
        mr_skel_apply_step(s, pm, 1, &k, &dm);
        mr_skel_fk_unchecked(s, pp, mp);
        mr_skel_fk_unchecked(s, pm, mm);
        size_t r = 0;
        for (size_t e = 0; e < n_eff; e++) {
            double a[3], b[3];
            mr_skel_point(mp, eb[e], el + 3 * e, a);
            mr_skel_point(mm, eb[e], el + 3 * e, b);
            for (int i = 0; i < 3; i++) J[(r + (size_t)i) * nd + k] = (a[i] - b[i]) / (2 * h);
            if (orient[e]) {
                /* Angular velocity: the skew part of dB B^-1, dB the central difference of the
                 * effector's 3x3 (for a rigidly moving frame, dB B^-1 = [w]x exactly). */
                double B[9], dB[9], W[9];
                for (int i = 0; i < 3; i++)
                    for (int j = 0; j < 3; j++) {
                        B[3 * i + j] = mats0[16 * eb[e] + 4 * i + j];
                        dB[3 * i + j] = (mp[16 * eb[e] + 4 * i + j] - mm[16 * eb[e] + 4 * i + j]) / (2 * h);
                    }
                double Bi[9];
                mr_mat3_inverse_unchecked(B, Bi);
                for (int i = 0; i < 3; i++)
                    for (int j = 0; j < 3; j++)
                        W[3 * i + j] = dB[3 * i] * Bi[j] + dB[3 * i + 1] * Bi[3 + j] + dB[3 * i + 2] * Bi[6 + j];
                J[(r + 3) * nd + k] = 0.5 * (W[7] - W[5]);
                J[(r + 4) * nd + k] = 0.5 * (W[2] - W[6]);
                J[(r + 5) * nd + k] = 0.5 * (W[3] - W[1]);
            }
            r += orient[e] ? 6 : 3;
        }
    }
    free(pp);
    free(pm);
    free(mp);
    free(mm);
}

/* Random joints: every kind, locks, stretch (not prismatic on connected bones). */
static void rand_joints(mr_skel *s, const tree *t)
{
    for (size_t b = 0; b < t->n; b++) {
        mr_joint_def j = mr_joint_def_default();
        int k = irand(4);
        j.kind = k == 0 ? MR_JOINT_SPHERICAL : k == 1 ? MR_JOINT_REVOLUTE : k == 2 ? MR_JOINT_PRISMATIC : MR_JOINT_SPHERICAL;
        if (j.kind == MR_JOINT_PRISMATIC && (t->flags[b] & MR_BONE_CONNECTED)) j.kind = MR_JOINT_REVOLUTE;
        for (int i = 0; i < 3; i++) {
            j.axis[i] = urand();
            j.lock[i] = urand() < -0.6;
        }
        if (urand() < -0.3) j.stretch = 0.3 + 0.5 * (urand() + 1.0) * 0.7;
        mr_status st = mr_skel_set_joint(s, b, &j);
        EXPECT(st == MR_OK, "set_joint %d", (int)st);
    }
}

/* Step h = 1e-5: central differences err by ~h^2 |f'''| / 6 (f''' ~ extent^3 for these trees, a
 * few units) plus rounding ~eps |f| / h; so 1e-7 is ~100x both, and a wrong column is off by O(1). */
#define FD_H 1e-5
#define FD_TOL 1e-7

static void check_jacobian_trees(const char *what, unsigned flag_mask, int any_mode, int scale_kind,
                                 int with_orient, int trials)
{
    static double pose[40 * 10], mats[40 * 16];
    double worst = 0;
    int fails = 0;
    for (int trial = 0; trial < trials; trial++) {
        tree t;
        rand_tree(&t, 2 + (size_t)irand(12), flag_mask, any_mode);
        mr_skel *s = make_skel(&t);
        if (!s) return;
        rand_joints(s, &t);
        rand_pose(t.n, pose, scale_kind);
        mr_skel_fk(s, pose, mats);
        size_t n_eff = 1 + (size_t)irand(3), eb[3];
        double el[9];
        unsigned char orient[3];
        for (size_t e = 0; e < n_eff; e++) {
            eb[e] = (size_t)irand((int)t.n);
            el[3 * e] = 0.3 * urand();
            el[3 * e + 1] = t.lengths[eb[e]];
            el[3 * e + 2] = 0.3 * urand();
            orient[e] = (unsigned char)(with_orient && urand() > 0);
        }
        size_t nd = mr_skel_dof_count(s), rows = 0;
        for (size_t e = 0; e < n_eff; e++) rows += orient[e] ? 6 : 3;
        double *J = malloc(rows * nd * sizeof *J + 8), *F = malloc(rows * nd * sizeof *F + 8);
        size_t got = mr_skel_jacobian(s, pose, mats, n_eff, eb, el, orient, nd, NULL, J);
        fd_jacobian(s, pose, mats, n_eff, eb, el, orient, FD_H, F);
        double d = max_diff(rows * nd, J, F);
        if (got != rows || d > FD_TOL) {
            fails++;
            if (fails <= 3) printf("  %s trial %d: rows %zu/%zu, max |J - FD| = %.3g\n", what, trial, got, rows, d);
#ifdef JDEBUG
            for (size_t i = 0; i < rows * nd; i++)
                if (fabs(J[i] - F[i]) > FD_TOL) {
                    size_t k = i % nd, r = i / nd;
                    const mr_dof *dd = &mr_skel_dofs(s)[k];
                    int b = 0; size_t rr = 0;
                    for (size_t e = 0; e < n_eff; e++) { size_t w = orient[e] ? 6 : 3; if (r < rr + w) { b = (int)eb[e]; break; } rr += w; }
                    printf("    row %zu col %zu (bone %d kind %d axis %d) eff bone %d: J %.6g FD %.6g; path:", r - rr, k, dd->bone, dd->kind, dd->axis, b, J[i], F[i]);
                    for (int c = b; c >= 0; c = t.parents[c]) printf(" %d[f%u m%d s%.2f,%.2f,%.2f]", c, t.flags[c], t.modes[c], pose[10*c+7], pose[10*c+8], pose[10*c+9]);
                    printf("\n");
                }
#endif
        }
        if (d > worst) worst = d;
        free(J);
        free(F);
        mr_skel_destroy(s);
    }
    EXPECT(fails == 0, "%s: %d of %d trees, worst %.3g", what, fails, trials, worst);
}

static void test_jacobian_matches_finite_differences(void)
{
    /* Rigid frames (unit or uniform scales): every flag and mode, positions and orientations. */
    check_jacobian_trees("unit scale, all flags and modes", MR_BONE_FLAGS_ALL, 1, 0, 1, 150);
    check_jacobian_trees("uniform scales, all flags and modes", MR_BONE_FLAGS_ALL, 1, 1, 1, 150);
    /* Non-uniform scales through fully inheriting bones: the linear field M (p - o). */
    check_jacobian_trees("non-uniform scales, FULL", MR_BONE_CONNECTED | MR_BONE_NO_LOCAL_LOCATION, 0, 2, 1, 150);
    /* Non-uniform scales through every mode and hinge: the tangent propagation (slow path). */
    check_jacobian_trees("non-uniform scales, all flags and modes", MR_BONE_FLAGS_ALL, 1, 2, 1, 200);
}

/* Every DOF kind by name, on a chain built for it, so none depends on a random draw: spherical free,
 * spherical with one and with two axes locked, revolute, prismatic, stretch on a spherical, a
 * revolute and a fixed joint. Each kind's columns are checked against central differences (rows
 * of two effectors, one at the tip and one half way, both with orientation) and must be non-zero
 * for the tip effector (an all-zero column would match a zero difference without testing
 * anything). Unit, uniform and non-uniform scales. */
static void test_jacobian_every_dof_kind_against_finite_differences(void)
{
    enum { NB = 8 };
    static const char *const kind_name[] = {"fixed", "spherical", "revolute", "prismatic", "stretch"};
    double worst[5] = {0}, weakest[5] = {1e30, 1e30, 1e30, 1e30, 1e30};
    int seen[5] = {0};
    for (int trial = 0; trial < 30; trial++) {
        tree t;
        rand_tree(&t, NB, 0, 0);
        for (size_t b = 0; b < NB; b++) t.parents[b] = (int)b - 1; /* one chain */
        mr_skel *s = make_skel(&t);
        if (!s) return;
        for (size_t b = 0; b < NB; b++) {
            mr_joint_def j = mr_joint_def_default();
            for (int i = 0; i < 3; i++) j.axis[i] = urand();
            switch (b) {
            case 0: break;                                          /* spherical, free */
            case 1: j.lock[0] = 1; break;                           /* spherical, X locked */
            case 2: j.lock[1] = j.lock[2] = 1; break;               /* spherical, only X */
            case 3: j.kind = MR_JOINT_REVOLUTE; break;
            case 4: j.kind = MR_JOINT_PRISMATIC; break;
            case 5: j.stretch = 0.6; break;                         /* spherical + stretch */
            case 6: j.kind = MR_JOINT_REVOLUTE; j.stretch = 0.3; break;
            default: j.kind = MR_JOINT_FIXED; j.stretch = 0.9; break; /* stretch alone */
            }
            EXPECT(mr_skel_set_joint(s, b, &j) == MR_OK, "set_joint bone %zu", b);
        }
        EXPECT(mr_skel_dof_count(s) == 3 + 2 + 1 + 1 + 1 + 4 + 2 + 1, "dof count %zu",
               mr_skel_dof_count(s));
        double pose[NB * 10], mats[NB * 16];
        rand_pose(NB, pose, trial % 3);
        EXPECT(mr_skel_fk(s, pose, mats) == MR_OK, "fk status");
        size_t eb[2] = {NB - 1, 3};
        double el[6] = {0.2, t.lengths[NB - 1], -0.1, 0.1, 0.5 * t.lengths[3], 0.3};
        unsigned char orient[2] = {1, 1};
        size_t nd = mr_skel_dof_count(s);
        double J[12 * 15], F[12 * 15];
        size_t rows = mr_skel_jacobian(s, pose, mats, 2, eb, el, orient, nd, NULL, J);
        EXPECT(rows == 12, "rows %zu", rows);
        fd_jacobian(s, pose, mats, 2, eb, el, orient, FD_H, F);
        const mr_dof *dofs = mr_skel_dofs(s);
        for (size_t k = 0; k < nd; k++) {
            int kind = dofs[k].kind;
            seen[kind]++;
            double col = 0;
            for (size_t r = 0; r < rows; r++) {
                double d = fabs(J[r * nd + k] - F[r * nd + k]);
                if (d > worst[kind]) worst[kind] = d;
            }
            for (size_t r = 0; r < 3; r++) col += J[r * nd + k] * J[r * nd + k];
            if (sqrt(col) < weakest[kind]) weakest[kind] = sqrt(col);
        }
        mr_skel_destroy(s);
    }
    for (int kind = 1; kind < 5; kind++) {
        EXPECT(seen[kind] > 0, "no %s column was tested", kind_name[kind]);
        EXPECT(worst[kind] <= FD_TOL, "%s columns: max |J - FD| = %.3g", kind_name[kind], worst[kind]);
        EXPECT(weakest[kind] > 1e-6, "%s: a tip column is zero (%.3g)", kind_name[kind], weakest[kind]);
    }
    printf("  jacobian vs central differences by DOF kind: spherical %.2g, revolute %.2g, prismatic %.2g, "
           "stretch %.2g (max |J - FD|, %d/%d/%d/%d columns)\n",
           worst[1], worst[2], worst[3], worst[4], seen[1], seen[2], seen[3], seen[4]);
}

/* ---- the Jacobian's fast path against its general path -----------------------------------------
 * mr_skel_jacobian takes a fast path in the common case (rotational DOFs on unit-scaled, similar
 * frames, no hinge cutting a column; skeleton.c, jacobian_rigid()) and must then give the general
 * path's columns (mr_skel_jacobian_general) within 1e-15 relative: bit for bit when the frames are
 * tested, to an ulp or two when the rest chain is proven rigid (double rests: a Taylor step replaces
 * 1 / sqrt). Relative to the largest |entry| of the general path's Jacobian. */
#define FAST_REL_TOL 1e-15

/* Spherical and revolute joints only (random axes, some exactly a basis axis, some locks). */
static void rand_rot_joints(mr_skel *s, size_t n)
{
    for (size_t b = 0; b < n; b++) {
        mr_joint_def j = mr_joint_def_default();
        j.kind = urand() < 0 ? MR_JOINT_SPHERICAL : MR_JOINT_REVOLUTE;
        int basis = irand(4); /* 0-2: the axis e_basis exactly, 3: a random axis */
        for (int i = 0; i < 3; i++) {
            j.axis[i] = basis == 3 ? urand() : (i == basis ? 1.0 : 0.0);
            j.lock[i] = urand() < -0.7;
        }
        mr_status st = mr_skel_set_joint(s, b, &j);
        EXPECT(st == MR_OK, "set_joint %d", (int)st);
    }
}

/* Fast vs general on one posed skeleton, random effectors, all columns and a random subset; returns
 * max |fast - general| / max |general| over both, and counts in *exact_miss the entries that are not
 * bit-equal (as values). Checks against finite differences too when fd is set. */
static double fast_vs_general(mr_skel *s, size_t n, const double *lengths, const double *pose,
                              int fd, size_t *exact_miss)
{
    static double mats[40 * 16];
    EXPECT(mr_skel_fk(s, pose, mats) == MR_OK, "fk");
    size_t n_eff = 1 + (size_t)irand(3), eb[3];
    double el[9];
    unsigned char orient[3];
    for (size_t e = 0; e < n_eff; e++) {
        eb[e] = (size_t)irand((int)n);
        el[3 * e] = 0.3 * urand();
        el[3 * e + 1] = lengths[eb[e]];
        el[3 * e + 2] = 0.3 * urand();
        orient[e] = (unsigned char)(urand() > 0);
    }
    size_t nd = mr_skel_dof_count(s), rows = 0, cols[160], nc = 0;
    for (size_t e = 0; e < n_eff; e++) rows += orient[e] ? 6 : 3;
    for (size_t k = 0; k < nd; k++)
        if (urand() > -0.3) cols[nc++] = k;
    double *J = malloc(rows * nd * sizeof *J + 8), *G = malloc(rows * nd * sizeof *G + 8);
    double worst = 0;
    for (int pass = 0; pass < 2; pass++) {
        const size_t *cl = pass ? cols : NULL;
        size_t m = pass ? nc : nd;
        size_t r1 = mr_skel_jacobian(s, pose, mats, n_eff, eb, el, orient, m, cl, J);
        size_t r2 = mr_skel_jacobian_general(s, pose, mats, n_eff, eb, el, orient, m, cl, G);
        EXPECT(r1 == rows && r2 == rows, "rows %zu %zu, want %zu", r1, r2, rows);
        double scale = 0;
        for (size_t i = 0; i < rows * m; i++) scale = fmax(scale, fabs(G[i]));
        double d = max_diff(rows * m, J, G);
        for (size_t i = 0; i < rows * m; i++) *exact_miss += !(J[i] == G[i]);
        d = scale > 0 ? d / scale : (d > 0 ? INFINITY : 0.0);
        if (!(d <= worst)) worst = d;
    }
    if (fd) {
        double *F = malloc(rows * nd * sizeof *F + 8);
        mr_skel_jacobian(s, pose, mats, n_eff, eb, el, orient, nd, NULL, J);
        fd_jacobian(s, pose, mats, n_eff, eb, el, orient, FD_H, F);
        double dfd = max_diff(rows * nd, J, F);
        EXPECT(dfd <= FD_TOL, "fast path vs central differences: %.3g", dfd);

        free(F);
    }
    free(J);
    free(G);
    return worst;
}

static void test_jacobian_fast_path_equals_general_path(void)
{
    static double pose[40 * 10];
    /* (a) The common case, proven: FULL, no hinge, double rests; rotational DOFs (2-13 bones, as
     * check_jacobian_trees: FD_TOL assumes their extent).
     * Some entry must differ in its last bits (the Taylor step), or the fast path never ran. */
    double worst_a = 0;
    size_t miss_a = 0;
    for (int trial = 0; trial < 200; trial++) {
        tree t;
        rand_tree(&t, 2 + (size_t)irand(12), MR_BONE_CONNECTED | MR_BONE_NO_LOCAL_LOCATION, 0);
        mr_skel *s = make_skel(&t);
        if (!s) return;
        rand_rot_joints(s, t.n);
        /* A third unit scales; the others uniform or non-uniform scales with about half the
         * bones at unit scale (then a unit-scaled bone below a scaled one is not proven). */
        rand_pose(t.n, pose, trial % 3);
        if (trial % 3)
            for (size_t i = 0; i < t.n; i++)
                if (urand() < 0) pose[10 * i + 7] = pose[10 * i + 8] = pose[10 * i + 9] = 1.0;
        worst_a = fmax(worst_a, fast_vs_general(s, t.n, t.lengths, pose, trial < 90, &miss_a));
        mr_skel_destroy(s);
    }
    EXPECT(worst_a <= FAST_REL_TOL, "proven rigid chains: fast vs general %.3g", worst_a);
    EXPECT(miss_a > 0, "proven rigid chains: fast path bit-equal everywhere (did it run?)");
    /* (b) The same with rests rounded to float, as Blender stores them: not proven, the frames are
     * tested as the general path does, and the columns are the same values exactly. */
    size_t miss_b = 0;
    double worst_b = 0;
    for (int trial = 0; trial < 200; trial++) {
        tree t;
        rand_tree(&t, 2 + (size_t)irand(12), MR_BONE_CONNECTED | MR_BONE_NO_LOCAL_LOCATION, 0);
        for (size_t i = 0; i < 16 * t.n; i++) t.rest[i] = (double)(float)t.rest[i];
        mr_skel *s = make_skel(&t);
        if (!s) return;
        rand_rot_joints(s, t.n);
        rand_pose(t.n, pose, 0);
        /* No finite differences here: frames ~1e-7 off a similarity take the rigid formula
         * (MR_SIMILARITY_EPS), which then errs by that relative amount, above FD_TOL. */
        worst_b = fmax(worst_b, fast_vs_general(s, t.n, t.lengths, pose, 0, &miss_b));
        mr_skel_destroy(s);
    }
    EXPECT(miss_b == 0 && worst_b == 0.0, "float rests: %zu entries differ (worst %.3g)", miss_b,
           worst_b);
    /* (c) Everything else: every flag (hinges), mode (ALIGNED) and scale kind, every DOF kind: the
     * fast path must bail out (or agree) wherever the common case does not hold. */
    double worst_c = 0;
    size_t miss_c = 0;
    for (int trial = 0; trial < 300; trial++) {
        tree t;
        rand_tree(&t, 2 + (size_t)irand(20), MR_BONE_FLAGS_ALL, 1);
        mr_skel *s = make_skel(&t);
        if (!s) return;
        if (trial % 2) rand_joints(s, &t); else rand_rot_joints(s, t.n);
        rand_pose(t.n, pose, trial % 3);
        if (trial % 4 == 3) /* unit-scaled bones below scaled ones (ALIGNED then differs) */
            for (size_t i = 0; i < t.n; i++)
                if (urand() < 0) pose[10 * i + 7] = pose[10 * i + 8] = pose[10 * i + 9] = 1.0;
        worst_c = fmax(worst_c, fast_vs_general(s, t.n, t.lengths, pose, 0, &miss_c));
        mr_skel_destroy(s);
    }
    EXPECT(worst_c <= FAST_REL_TOL, "all flags, modes, scales and kinds: fast vs general %.3g",
           worst_c);
    /* (d) The 40 Blender rigs (float rests, Blender's flags and modes), rotational joints, with
     * Blender's own pose (non-uniform scales) and with its scales set to 1. */
    size_t n_rigs = sizeof BLENDER_RIG_BONES / sizeof BLENDER_RIG_BONES[0], row = 0, miss_d = 0;
    double worst_d = 0;
    for (size_t k = 0; k < n_rigs; k++) {
        blender_rig g;
        read_blender_rig(k, &row, &g);
        size_t n = g.n;
        memcpy(pose, g.pose, 10 * n * sizeof(double));
        const double *len = g.len;
        mr_skel_def def = {n, g.par, g.rest, g.len, g.fl, g.md};
        mr_skel *s = NULL;
        if (mr_skel_create(&def, &s, NULL) != MR_OK) {
            EXPECT(0, "Blender rig %zu rejected", k);
            continue;
        }
        rand_rot_joints(s, n);
        worst_d = fmax(worst_d, fast_vs_general(s, n, len, pose, 0, &miss_d));
        for (size_t i = 0; i < n; i++) pose[10 * i + 7] = pose[10 * i + 8] = pose[10 * i + 9] = 1.0;
        worst_d = fmax(worst_d, fast_vs_general(s, n, len, pose, 0, &miss_d));
        mr_skel_destroy(s);
    }
    EXPECT(worst_d <= FAST_REL_TOL, "Blender rigs: fast vs general %.3g", worst_d);
    printf("  jacobian fast vs general path: proven chains %.2g (%zu entries not bit-equal), float "
           "rests %zu not bit-equal, all cases %.2g, %zu Blender rigs %.2g (%zu not bit-equal)\n",
           worst_a, miss_a, miss_b, worst_c, n_rigs, worst_d, miss_d);
}

static void test_jacobian_subset_columns_and_non_ancestors(void)
{
    tree t;
    rand_tree(&t, 5, 0, 0);
    int par[5] = {-1, 0, 1, 0, 3}; /* two branches */
    memcpy(t.parents, par, sizeof par);
    mr_skel *s = make_skel(&t);
    mr_joint_def j = mr_joint_def_default();
    for (size_t b = 0; b < 5; b++) mr_skel_set_joint(s, b, &j);
    double pose[50], mats[80];
    rand_pose(5, pose, 0);
    mr_skel_fk(s, pose, mats);
    size_t eb = 2;
    double el[3] = {0, t.lengths[2], 0};
    double Jall[3 * 15], Jsub[3 * 4];
    mr_skel_jacobian(s, pose, mats, 1, &eb, el, NULL, 15, NULL, Jall);
    size_t cols[4] = {13, 4, 0, 8};
    mr_skel_jacobian(s, pose, mats, 1, &eb, el, NULL, 4, cols, Jsub);
    double err = 0;
    for (int r = 0; r < 3; r++)
        for (int k = 0; k < 4; k++) err = fmax(err, fabs(Jsub[4 * r + k] - Jall[15 * r + (int)cols[k]]));
    EXPECT(err == 0.0, "subset columns differ from the full Jacobian: %g", err);
    double other = 0; /* bones 3 and 4 are not ancestors of bone 2 */
    for (int r = 0; r < 3; r++)
        for (int k = 9; k < 15; k++) other = fmax(other, fabs(Jall[15 * r + k]));
    EXPECT(other == 0.0, "non-ancestor columns not zero: %g", other);
    mr_skel_destroy(s);
}

/* ---- validation -------------------------------------------------------------------------------- */

static void test_create_rejects_bad_input_with_bone_index(void)
{
    tree t;
    rand_tree(&t, 4, 0, 0);
    for (size_t i = 0; i < 4; i++) t.parents[i] = (int)i - 1;
    mr_skel *s = NULL;
    size_t bad = 0;
    mr_skel_def d = {t.n, t.parents, t.rest, t.lengths, t.flags, t.modes};
    EXPECT(mr_skel_create(NULL, &s, &bad) == MR_ERR_ARG, "NULL def");
    EXPECT(mr_skel_create(&d, NULL, &bad) == MR_ERR_ARG, "NULL out");
    mr_skel_def z = d;
    z.n_bones = 0;
    EXPECT(mr_skel_create(&z, &s, &bad) == MR_ERR_ARG, "zero bones");
    z = d;
    z.parents = NULL;
    EXPECT(mr_skel_create(&z, &s, &bad) == MR_ERR_ARG, "NULL parents");

#define EXPECT_BAD(field_stmt, undo_stmt, status, index, what)                                 \
    do {                                                                                     \
        field_stmt;                                                                          \
        s = NULL;                                                                            \
        bad = 99;                                                                            \
        mr_status st_ = mr_skel_create(&d, &s, &bad);                                        \
        EXPECT(st_ == (status) && bad == (size_t)(index) && s == NULL,                       \
               "%s: status %d bad %zu", what, (int)st_, bad);                                \
        undo_stmt;                                                                           \
    } while (0)

    EXPECT_BAD(t.parents[2] = 2, t.parents[2] = 1, MR_ERR_TOPOLOGY, 2, "self parent");
    EXPECT_BAD(t.parents[2] = 3, t.parents[2] = 1, MR_ERR_TOPOLOGY, 2, "parent after child");
    EXPECT_BAD(t.parents[3] = -2, t.parents[3] = 2, MR_ERR_TOPOLOGY, 3, "parent -2");
    EXPECT_BAD(t.lengths[1] = 0.0, t.lengths[1] = 1.0, MR_ERR_ZERO, 1, "zero length");
    EXPECT_BAD(t.lengths[1] = -1.0, t.lengths[1] = 1.0, MR_ERR_RANGE, 1, "negative length");
    EXPECT_BAD(t.lengths[3] = NAN, t.lengths[3] = 1.0, MR_ERR_NONFINITE, 3, "NaN length");
    double keep[16], keep5 = t.rest[16 * 2 + 5];
    EXPECT_BAD(t.rest[16 * 2 + 5] = INFINITY, t.rest[16 * 2 + 5] = keep5, MR_ERR_NONFINITE, 2, "inf rest");
    memcpy(keep, t.rest + 16, sizeof keep);
    EXPECT_BAD(for (int c = 0; c < 3; c++) t.rest[16 + c] *= 1.01, memcpy(t.rest + 16, keep, sizeof keep),
               MR_ERR_NOT_ROTATION, 1, "scaled rest");
    EXPECT_BAD(t.rest[16 + 1] += 1e-2, memcpy(t.rest + 16, keep, sizeof keep), MR_ERR_NOT_ROTATION, 1,
               "sheared rest");
    EXPECT_BAD(for (int c = 0; c < 3; c++) t.rest[16 + c] = -t.rest[16 + c],
               memcpy(t.rest + 16, keep, sizeof keep), MR_ERR_NOT_ROTATION, 1, "mirrored rest (det -1)");
    EXPECT_BAD(t.rest[16 + 12] = 0.5, memcpy(t.rest + 16, keep, sizeof keep), MR_ERR_NOT_ROTATION, 1,
               "projective last row");
    EXPECT_BAD(t.flags[2] = 8, t.flags[2] = 0, MR_ERR_ARG, 2, "unknown flag");
    EXPECT_BAD(t.modes[3] = MR_INHERIT_COUNT, t.modes[3] = 0, MR_ERR_ARG, 3, "bad inherit mode");
    EXPECT_BAD(t.modes[0] = -1, t.modes[0] = 0, MR_ERR_ARG, 0, "negative inherit mode");
    /* Float-stored rest matrices (orthonormal only to ~1e-7) are accepted. */
    for (int c = 0; c < 3; c++) t.rest[16 + c] = (double)(float)t.rest[16 + c];
    EXPECT(mr_skel_create(&d, &s, &bad) == MR_OK, "float-rounded rest rejected");
    mr_skel_destroy(s);
    mr_skel_destroy(NULL);
#undef EXPECT_BAD
}

static void test_set_joint_rejects_bad_input(void)
{
    tree t;
    rand_tree(&t, 2, 0, 0);
    t.parents[1] = 0;
    t.flags[1] = MR_BONE_CONNECTED;
    mr_skel *s = make_skel(&t);
    mr_joint_def j;
#define EXPECT_JOINT(bone, stmt, status, what)                                                 \
    do {                                                                                       \
        j = mr_joint_def_default();                                                            \
        stmt;                                                                                  \
        mr_status st_ = mr_skel_set_joint(s, bone, &j);                                        \
        EXPECT(st_ == (status), "%s: status %d", what, (int)st_);                              \
    } while (0)
    EXPECT_JOINT(0, (void)0, MR_OK, "default");
    EXPECT_JOINT(2, (void)0, MR_ERR_ARG, "bone out of range");
    EXPECT_JOINT(0, j.kind = 7, MR_ERR_ARG, "bad kind");
    EXPECT_JOINT(0, j.kind = -1, MR_ERR_ARG, "negative kind");
    EXPECT_JOINT(0, j.limit_model = 5, MR_ERR_ARG, "bad limit model");
    EXPECT_JOINT(0, (j.use_limit[1] = 1, j.limit_min[1] = 1, j.limit_max[1] = 0), MR_ERR_RANGE, "min > max");
    EXPECT_JOINT(0, (j.use_limit[1] = 0, j.limit_min[1] = 1, j.limit_max[1] = 0), MR_OK, "min > max unused");
    EXPECT_JOINT(0, j.limit_max[0] = NAN, MR_ERR_NONFINITE, "NaN limit");
    EXPECT_JOINT(0, j.stiffness[2] = 1.0, MR_ERR_RANGE, "stiffness 1");
    EXPECT_JOINT(0, j.stiffness[0] = -0.1, MR_ERR_RANGE, "negative stiffness");
    EXPECT_JOINT(0, j.stretch = 1.5, MR_ERR_RANGE, "stretch > 1");
    EXPECT_JOINT(0, j.stretch = INFINITY, MR_ERR_NONFINITE, "inf stretch");
    EXPECT_JOINT(0, (j.kind = MR_JOINT_REVOLUTE, j.axis[2] = 0), MR_ERR_ZERO, "zero axis");
    EXPECT_JOINT(0, (j.kind = MR_JOINT_PRISMATIC, j.axis[0] = NAN), MR_ERR_NONFINITE, "NaN axis");
    EXPECT_JOINT(1, j.kind = MR_JOINT_PRISMATIC, MR_ERR_ARG, "prismatic on a connected bone");
    EXPECT(mr_skel_set_joint(NULL, 0, &j) == MR_ERR_ARG && mr_skel_set_joint(s, 0, NULL) == MR_ERR_ARG,
           "NULL skeleton or joint");
#undef EXPECT_JOINT
    mr_skel_destroy(s);
}

static void test_check_pose_rejects_bad_input(void)
{
    tree t;
    rand_tree(&t, 3, 0, 0);
    mr_skel *s = make_skel(&t);
    double pose[30], mats[48];
    size_t bad = 0;
    rest_pose(3, pose);
    EXPECT(mr_skel_check_pose(s, pose, &bad) == MR_OK, "rest pose");
    pose[10 + 1] = NAN;
    EXPECT(mr_skel_check_pose(s, pose, &bad) == MR_ERR_NONFINITE && bad == 1, "NaN loc");
    EXPECT(mr_skel_fk(s, pose, mats) == MR_ERR_NONFINITE, "fk with NaN");
    rest_pose(3, pose);
    pose[20 + 3] = 0;
    EXPECT(mr_skel_check_pose(s, pose, &bad) == MR_ERR_ZERO && bad == 2, "zero quaternion");
    pose[20 + 3] = 1.001;
    EXPECT(mr_skel_check_pose(s, pose, &bad) == MR_ERR_NOT_UNIT && bad == 2, "non-unit quaternion");
    rest_pose(3, pose);
    pose[8] = 0;
    EXPECT(mr_skel_check_pose(s, pose, &bad) == MR_ERR_ZERO && bad == 0, "zero scale");
    EXPECT(mr_skel_check_pose(s, NULL, &bad) == MR_ERR_ARG && mr_skel_fk(s, NULL, mats) == MR_ERR_ARG,
           "NULL pose");
    mr_skel_destroy(s);
}

/* mr_skel_check_pose and the fused check of mr_skel_fk_batch take a fast test first and the exact
 * rules only when it fails: at the edges of those rules they must still decide exactly as the rules
 * say (|q| within MR_UNIT_EPS of 1, every value finite, |scale| >= MR_SCALE_MIN). */
static void test_check_pose_fast_test_agrees_with_exact_rules(void)
{
    tree t;
    rand_tree(&t, 3, 0, 0);
    t.flags[2] = MR_BONE_CONNECTED; /* its location is ignored by FK but must still be finite */
    for (int r = 0; r < 3; r++) t.rest[16 * 2 + 4 * r + 3] = t.rest[16 * 1 + 4 * r + 3] + t.rest[16 * 1 + 4 * r + 1] * t.lengths[1];
    mr_skel *s = make_skel(&t);
    if (!s) return;
    static const struct { double qn; mr_status st; } qcases[] = {
        {1.0 + MR_UNIT_EPS * (1 - 1e-6), MR_OK}, {1.0 - MR_UNIT_EPS * (1 - 1e-6), MR_OK},
        {1.0 + MR_UNIT_EPS * (1 + 1e-6), MR_ERR_NOT_UNIT}, {1.0 - MR_UNIT_EPS * (1 + 1e-6), MR_ERR_NOT_UNIT},
        {1.0 + 1e-3, MR_ERR_NOT_UNIT}, {0.5, MR_ERR_NOT_UNIT},
    };
    double pose[30], mats[48];
    for (size_t i = 0; i < sizeof qcases / sizeof qcases[0]; i++) {
        rand_pose(3, pose, 0);
        double *q = pose + 10 * 1 + 3, n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
        for (int k = 0; k < 4; k++) q[k] *= qcases[i].qn / n;
        size_t bad = 0, bp = 0, bb = 0;
        mr_status a = mr_skel_check_pose(s, pose, &bad);
        mr_status b = mr_skel_fk_batch(s, 1, pose, mats, &bp, &bb);
        EXPECT(a == qcases[i].st && b == qcases[i].st, "|q| = 1 %+.9g: check %d, batch %d, want %d",
               qcases[i].qn - 1.0, (int)a, (int)b, (int)qcases[i].st);
        if (qcases[i].st != MR_OK) EXPECT(bad == 1 && bp == 0 && bb == 1, "bad bone %zu / %zu", bad, bb);
    }
    /* Non-finite location of a connected bone: ignored by FK, still rejected. */
    rand_pose(3, pose, 0);
    pose[10 * 2 + 1] = INFINITY;
    EXPECT(mr_skel_fk_batch(s, 1, pose, mats, NULL, NULL) == MR_ERR_NONFINITE, "inf location accepted");
    /* Huge finite values overflow the fast test's sums: the exact rules then accept them. */
    rand_pose(3, pose, 0);
    pose[0] = pose[1] = 1e308;
    pose[7] = 1e308;
    EXPECT(mr_skel_check_pose(s, pose, NULL) == MR_OK && mr_skel_fk_batch(s, 1, pose, mats, NULL, NULL) == MR_OK,
           "huge finite values rejected");
    /* Scale exactly at MR_SCALE_MIN passes, just below fails. */
    rand_pose(3, pose, 0);
    pose[10 * 2 + 8] = -MR_SCALE_MIN;
    EXPECT(mr_skel_fk_batch(s, 1, pose, mats, NULL, NULL) == MR_OK, "|scale| = MR_SCALE_MIN rejected");
    pose[10 * 2 + 8] = -MR_SCALE_MIN * (1 - 1e-9);
    EXPECT(mr_skel_fk_batch(s, 1, pose, mats, NULL, NULL) == MR_ERR_ZERO, "|scale| < MR_SCALE_MIN accepted");
    mr_skel_destroy(s);
}

int main(void)
{
    test_fk_matches_reference_every_flag_and_mode();
    test_fk_matches_reference_per_mode_chain();
    test_fk_matches_blender_pose_bone_matrix();
    test_fk_rest_pose_gives_rest_matrices();
    test_fk_connected_bone_ignores_location();
    test_fk_hinge_child_keeps_orientation();
    test_fk_no_local_location_moves_along_parent_axes();
    test_fk_inherit_scale_modes_by_their_definition();
    test_fk_fix_shear_keeps_blenders_small_shear_threshold();
    test_fk_normalizes_non_unit_quaternion();
    test_fk_unchecked_zero_quaternion_is_blenders_half_turn();
    test_fk_batch_equals_loop();
    test_dof_table_layout();
    test_apply_step_spherical_is_right_multiplied_exp();
    test_apply_step_stretch_compensates_children();
    test_jacobian_matches_finite_differences();
    test_jacobian_every_dof_kind_against_finite_differences();
    test_jacobian_subset_columns_and_non_ancestors();
    test_jacobian_fast_path_equals_general_path();
    test_check_pose_fast_test_agrees_with_exact_rules();
    test_create_rejects_bad_input_with_bone_index();
    test_set_joint_rejects_bad_input();
    test_check_pose_rejects_bad_input();
    return CHECK_SUMMARY();
}
