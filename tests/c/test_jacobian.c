/* SPDX-License-Identifier: GPL-3.0-or-later */
/* test_jacobian.c -- the Jacobians of csrc/jacobian.c: central finite differences of
 * mr_skel_apply_step for every column kind, and the fast path against the general one
 * (mr_skel_jacobian_general, the test hook of skeleton_internal.h).
 * Final line: "N passed, N failed". */
#include "check.h"
#include "mr_math.h"
#include "skeleton.h"
#include "skeleton_internal.h" /* mr_skel_jacobian_general, the test hook */
#include "skeleton_oracle.h"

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

int main(void)
{
    test_jacobian_matches_finite_differences();
    test_jacobian_every_dof_kind_against_finite_differences();
    test_jacobian_subset_columns_and_non_ancestors();
    test_jacobian_fast_path_equals_general_path();
    return CHECK_SUMMARY();
}
