/* SPDX-License-Identifier: GPL-3.0-or-later */
/* test_ik.c -- the IK solvers of csrc/ik.c on chains and trees built with csrc/skeleton.c.
 *
 * Oracles: reachable goals are made by FK of a random pose (so an exact solution exists), and a
 * solve is judged by FK of its answer (not by the solver's own report); limits are checked by
 * re-deriving each bone's swing/twist or angle from the output quaternion; the null-space term
 * by J h = 0 with J from the skeleton's analytic Jacobian; batches by the loop of single solves. */
#define _POSIX_C_SOURCE 199309L /* clock_gettime: the per-frame times against the call's own */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "check.h"
#include "ik.h"
#include "ik_fixtures.h"
#include "ik_internal.h" /* mr_ik_null_space_term, the test hook */
#include "rotation.h"
#include "skeleton.h"

#define MAXB 40
/* A solve converges when the solver's own error is <= tol (default 1e-5). `reached` re-measures
 * the error with a separate FK call whose rounding differs in the last bits, so it accepts a
 * relative REACH_SLACK above tol: 1e-4 of 1e-5 is 1e-9, far above double rounding (~1e-15) and
 * far below any real miss. */
#define REACH_SLACK 1e-4
#define REACH_TOL (1e-5 * (1.0 + REACH_SLACK))

static uint64_t rng = 0x243f6a8885a308d3ull;
static double urand(void) /* [0, 1) */
{
    uint64_t z = (rng += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    z ^= z >> 31;
    return (double)(z >> 11) * (1.0 / 9007199254740992.0);
}
static double srand1(void) { return 2.0 * urand() - 1.0; }

static void random_quat(double q[4], double amp)
{
    double v[3] = {srand1() * amp, srand1() * amp, srand1() * amp};
    mr_rotvec_to_quat_unchecked(v, q);
}

/* A skeleton of n bones with parents[], random lengths in [0.5, 1.5] and random rest
 * orientations; a child's head sits at its parent's tail (connected). All joints spherical. */
static mr_skel *build(size_t n, const int *parents, double *lengths_out)
{
    static double rest[MAXB * 16], len[MAXB];
    static unsigned flags[MAXB];
    for (size_t i = 0; i < n; i++) {
        len[i] = 0.5 + urand();
        double q[4], R[9];
        random_quat(q, 1.2);
        mr_quat_to_mat3_unchecked(q, R);
        double head[3] = {0, 0, 0};
        if (parents[i] >= 0) {
            const double *P = rest + 16 * parents[i];
            double L = len[parents[i]];
            head[0] = P[3] + P[1] * L, head[1] = P[7] + P[5] * L, head[2] = P[11] + P[9] * L;
        }
        double *M = rest + 16 * i;
        memset(M, 0, 16 * sizeof(double));
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 3; c++)
                M[4 * r + c] = R[3 * r + c];
        M[3] = head[0], M[7] = head[1], M[11] = head[2], M[15] = 1.0;
        flags[i] = parents[i] >= 0 ? MR_BONE_CONNECTED : 0;
    }
    mr_skel_def def = {n, parents, rest, len, flags, NULL};
    mr_skel *s = NULL;
    mr_status st = mr_skel_create(&def, &s, NULL);
    if (st) {
        printf("mr_skel_create failed: %s\n", mr_status_str(st));
        return NULL;
    }
    mr_joint_def j = mr_joint_def_default();
    j.kind = MR_JOINT_SPHERICAL;
    for (size_t i = 0; i < n; i++)
        mr_skel_set_joint(s, i, &j);
    if (lengths_out)
        memcpy(lengths_out, len, n * sizeof(double));
    return s;
}

static mr_skel *build_chain(size_t n, double *lengths)
{
    int parents[MAXB];
    for (size_t i = 0; i < n; i++)
        parents[i] = (int)i - 1;
    return build(n, parents, lengths);
}

static void rest_pose(size_t n, double *pose)
{
    for (size_t b = 0; b < n; b++) {
        double *p = pose + 10 * b;
        memset(p, 0, 10 * sizeof(double));
        p[3] = 1.0, p[7] = p[8] = p[9] = 1.0;
    }
}

static void random_pose(size_t n, double *pose, double amp)
{
    rest_pose(n, pose);
    for (size_t b = 0; b < n; b++)
        random_quat(pose + 10 * b + 3, amp);
}

static void tail_of(const mr_skel *s, const double *pose, size_t bone, double out[3])
{
    static double mats[MAXB * 16];
    mr_skel_fk(s, pose, mats);
    double loc[3] = {0, mr_skel_length(s, bone), 0};
    mr_skel_point(mats, bone, loc, out);
}

static void bone_quat(const mr_skel *s, const double *pose, size_t bone, double q[4])
{
    static double mats[MAXB * 16];
    mr_skel_fk(s, pose, mats);
    mr_mat4_to_quat_unchecked(mats + 16 * bone, q);
}

/* The angle between two unit quaternions' rotations (rotation.h's mr_quat_angle). */
static double quat_angle(const double a[4], const double b[4])
{
    double angle = NAN;
    CHECK_STATUS(mr_quat_angle(a, b, &angle), MR_OK);
    return angle;
}

static double dist3(const double a[3], const double b[3])
{
    return sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                (a[2] - b[2]) * (a[2] - b[2]));
}

static int pose_finite(size_t n, const double *pose)
{
    for (size_t i = 0; i < 10 * n; i++)
        if (!isfinite(pose[i]))
            return 0;
    return 1;
}

/* The IK workspace of one default goal (position of `bone`'s tail, the chain to the root), the
 * goal itself in *goal; NULL if mr_ik_create fails. */
static mr_ik *ik_for_tip(const mr_skel *s, int bone, mr_ik_goal *goal)
{
    *goal = mr_ik_goal_default();
    goal->bone = bone;
    mr_ik *ik = NULL;
    mr_ik_create(s, 1, goal, &ik, NULL);
    return ik;
}

/* Targets for goals from FK of `pose`: tail (or head) position and orientation of each goal bone. */
static void targets_from_pose(const mr_skel *s, const double *pose, size_t G, const mr_ik_goal *goals,
                              double *targets)
{
    static double mats[MAXB * 16];
    mr_skel_fk(s, pose, mats);
    for (size_t g = 0; g < G; g++) {
        double *t = targets + 10 * g;
        double loc[3] = {0, goals[g].use_tail ? mr_skel_length(s, (size_t)goals[g].bone) : 0, 0};
        mr_skel_point(mats, (size_t)goals[g].bone, loc, t);
        bone_quat(s, pose, (size_t)goals[g].bone, t + 3);
        t[7] = t[8] = t[9] = 0.0;
    }
}

/* Judge a solution by FK: every goal within tol (and tol in radians for orientation). */
static int reached(const mr_skel *s, const double *pose, size_t G, const mr_ik_goal *goals,
                   const double *targets, double tol, double *worst)
{
    static double mats[MAXB * 16];
    mr_skel_fk(s, pose, mats);
    double w = 0.0;
    for (size_t g = 0; g < G; g++) {
        const double *t = targets + 10 * g;
        double loc[3] = {0, goals[g].use_tail ? mr_skel_length(s, (size_t)goals[g].bone) : 0, 0}, p[3];
        mr_skel_point(mats, (size_t)goals[g].bone, loc, p);
        double e = dist3(p, t);
        if (e > w)
            w = e;
        if (goals[g].use_rotation) {
            double q[4];
            bone_quat(s, pose, (size_t)goals[g].bone, q);
            double a = quat_angle(q, t + 3);
            if (a > w)
                w = a;
        }
    }
    if (worst)
        *worst = w;
    return w <= tol;
}

/* ------------------------------------------------------------------------------------------ */

/* Required solve rates on random reachable goals (FK of a random pose with joint rotations up to
 * ~1.5 rad, start at rest). Newton-type methods (pinv, dls, sdls) converge quadratically or
 * nearly so wherever they do not hit a local minimum of the distance; with 2 random restarts they
 * should solve essentially everything: we require 95 %, so a regression that breaks a class of
 * poses (a sign, a wrong column) fails while the rare local minimum does not. Transpose and CCD
 * converge linearly (slowly on long chains at tol 1e-5 within the iteration budget), so we
 * require 80 % for them with a larger budget: that still fails outright if they diverge or stall. */
static void run_reach(int method, size_t nb, int orient, int trials, double need, int max_iter)
{
    double len[MAXB];
    mr_skel *s = build_chain(nb, len);
    if (!s) {
        CHECK_MSG(0, "build");
        return;
    }
    mr_ik_goal goal = mr_ik_goal_default();
    goal.bone = (int)nb - 1;
    goal.use_rotation = orient;
    mr_ik *ik = NULL;
    mr_status st = mr_ik_create(s, 1, &goal, &ik, NULL);
    CHECK_MSG(st == MR_OK, "create %s", mr_status_str(st));
    if (st) {
        mr_skel_destroy(s);
        return;
    }
    mr_ik_opts o = mr_ik_opts_default();
    o.method = method;
    o.max_iter = max_iter;
    o.restarts = 2;
    o.seed = 7;
    static double truth[MAXB * 10], pose[MAXB * 10], tg[10];
    int ok = 0, honest = 1, finite = 1;
    double worst_ok = 0.0;
    for (int t = 0; t < trials; t++) {
        random_pose(nb, truth, 1.5 / sqrt((double)nb) + 0.3);
        targets_from_pose(s, truth, 1, &goal, tg);
        rest_pose(nb, pose);
        mr_ik_result r;
        st = mr_ik_solve(ik, tg, pose, &o, &r, NULL);
        if (st) {
            CHECK_MSG(0, "solve status %s", mr_status_str(st));
            break;
        }
        finite &= pose_finite(nb, pose);
        double w;
        int really = reached(s, pose, 1, &goal, tg, REACH_TOL, &w);
        ok += really;
        if (really && w > worst_ok)
            worst_ok = w;
        /* the report must agree with FK of the answer */
        if (r.converged != really)
            honest = 0;
    }
    double rate = (double)ok / trials;
    printf("  %-9s %2zu joints %s: %5.1f %% solved\n", mr_ik_method_name(method), nb,
           orient ? "pos+rot" : "pos    ", 100.0 * rate);
    CHECK_MSG(rate >= need, "%s on %zu joints (orient %d): solve rate %.3f < %.3f",
              mr_ik_method_name(method), nb, orient, rate, need);
    CHECK_MSG(honest, "%s: converged flag disagrees with FK of the result", mr_ik_method_name(method));
    CHECK_MSG(finite, "%s: non-finite pose", mr_ik_method_name(method));
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
}

static void test_every_solver_reaches_random_reachable_goals_on_chains(void)
{
    static const size_t sizes[] = {2, 3, 6, 12, 30};
    for (size_t i = 0; i < sizeof sizes / sizeof sizes[0]; i++) {
        size_t nb = sizes[i];
        int trials = nb >= 30 ? 10 : 30;
        run_reach(MR_IK_PINV, nb, 0, trials, 0.95, 100);
        run_reach(MR_IK_DLS, nb, 0, trials, 0.95, 200);
        run_reach(MR_IK_SDLS, nb, 0, trials, 0.95, 200);
        run_reach(MR_IK_TRANSPOSE, nb, 0, trials, 0.80, 2000);
        run_reach(MR_IK_CCD, nb, 0, trials, 0.80, 1000);
    }
    /* position and orientation (6 rows): 3 joints = 9 DOFs, 6 = 18 */
    static const size_t osz[] = {3, 6};
    for (size_t i = 0; i < 2; i++) {
        run_reach(MR_IK_PINV, osz[i], 1, 30, 0.95, 100);
        run_reach(MR_IK_DLS, osz[i], 1, 30, 0.95, 200);
        run_reach(MR_IK_SDLS, osz[i], 1, 30, 0.95, 300);
        run_reach(MR_IK_TRANSPOSE, osz[i], 1, 20, 0.80, 3000);
        run_reach(MR_IK_CCD, osz[i], 1, 20, 0.80, 2000);
    }
}


/* Both hands and both feet sharing one spine: hands chain to the root (through the spine), feet
 * chain 2. Targets from FK of one random pose, so all four are reachable at once. Required rates:
 * 90 % for the Newton-type methods (a 4-goal tree has more local minima than a chain; restarts
 * help), 70 % for transpose/CCD (linear convergence with 4 coupled goals). */
static void test_every_solver_reaches_several_goals_on_a_tree(void)
{
    static const int parents[13] = {-1, 0, 1, 2, 3, 4, 2, 6, 7, 0, 9, 0, 11};
    mr_skel *s = build(13, parents, NULL);
    mr_ik_goal goals[4];
    static const int tips[4] = {5, 8, 10, 12};
    for (int g = 0; g < 4; g++) {
        goals[g] = mr_ik_goal_default();
        goals[g].bone = tips[g];
        goals[g].chain_count = g < 2 ? 0 : 2;
    }
    mr_ik *ik = NULL;
    mr_status st = mr_ik_create(s, 4, goals, &ik, NULL);
    CHECK_MSG(st == MR_OK, "tree create %s", mr_status_str(st));
    CHECK_MSG(mr_ik_active_dof_count(ik) == 3 * 13, "tree: every bone is in some chain (%zu DOFs)",
              mr_ik_active_dof_count(ik));
    static const int methods[5] = {MR_IK_PINV, MR_IK_DLS, MR_IK_SDLS, MR_IK_TRANSPOSE, MR_IK_CCD};
    static const double need[5] = {0.9, 0.9, 0.9, 0.75, 0.7};
    static const int iters[5] = {100, 200, 300, 3000, 2000};
    /* transpose converges linearly at a rate set by cond(J J^t): on this 39-DOF, 4-goal tree it
     * takes 300..2000 iterations to reach 1e-3 (measured) and rarely reaches 1e-5 within 3000,
     * so it is held to 1e-3 here (still a real bar: a wrong step length or sign never gets
     * there); the others to 1e-5. */
    static const double tols[5] = {1e-5, 1e-5, 1e-5, 1e-3, 1e-5};
    for (int mi = 0; mi < 5; mi++) {
        mr_ik_opts o = mr_ik_opts_default();
        o.method = methods[mi];
        o.max_iter = iters[mi];
        o.tol = tols[mi];
        o.restarts = 2;
        int ok = 0, trials = 20, goal_err_ok = 1;
        for (int t = 0; t < trials; t++) {
            double truth[13 * 10], pose[13 * 10], tg[40];
            random_pose(13, truth, 0.6);
            targets_from_pose(s, truth, 4, goals, tg);
            rest_pose(13, pose);
            mr_ik_result r;
            double gerr[8];
            mr_ik_solve(ik, tg, pose, &o, &r, gerr);
            ok += reached(s, pose, 4, goals, tg, tols[mi] * (1.0 + REACH_SLACK), NULL);
            /* the per-goal report is FK's distance for each goal, and the max is their max */
            double mx = 0.0;
            for (int g = 0; g < 4; g++) {
                double one;
                reached(s, pose, 1, goals + g, tg + 10 * g, 0.0, &one);
                if (fabs(one - gerr[2 * g]) > 1e-12)
                    goal_err_ok = 0;
                mx = fmax(mx, one);
            }
            if (fabs(mx - r.pos_err) > 1e-12)
                goal_err_ok = 0;
        }
        double rate = (double)ok / trials;
        printf("  %-9s tree, 4 goals: %5.1f %% solved to %g\n", mr_ik_method_name(methods[mi]),
               100 * rate, tols[mi]);
        CHECK_MSG(goal_err_ok, "%s tree: per-goal errors agree with FK", mr_ik_method_name(methods[mi]));
        CHECK_MSG(rate >= need[mi], "tree %s: rate %.2f < %.2f", mr_ik_method_name(methods[mi]), rate,
                  need[mi]);
    }
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
}

/* ---- limits ------------------------------------------------------------------------------ */

/* Independent re-derivation of Blender's swing/twist parameters of q (w >= 0): twist about Y
 * 2 atan2(y, w); swing q * twist^-1 = (sw, sx, 0, sz). */
static void swing_twist(const double q0[4], double *sx, double *sz, double *tau)
{
    double q[4] = {q0[0], q0[1], q0[2], q0[3]};
    if (q[0] < 0)
        q[0] = -q[0], q[1] = -q[1], q[2] = -q[2], q[3] = -q[3];
    *tau = 2.0 * atan2(q[2], q[0]);
    double c = cos(*tau / 2), sn = sin(*tau / 2);
    /* q * conj(t), t = (c, 0, sn, 0) */
    double w = q[0] * c + q[2] * sn;
    double x = q[1] * c + q[3] * sn;
    double z = q[3] * c - q[1] * sn;
    if (w < 0)
        x = -x, z = -z;
    *sx = x, *sz = z;
}

#define LIMIT_EPS 1e-9 /* rounding of the clamped quaternion's trigonometry */

static int within_limits(const mr_joint_def *j, const double *bp, char *why, size_t nwhy)
{
    const double *q = bp + 3;
    if (j->kind == MR_JOINT_SPHERICAL && j->limit_model == MR_LIMIT_BLENDER) {
        double sx, sz, tau;
        swing_twist(q, &sx, &sz, &tau);
        if (j->use_limit[1] && (tau < j->limit_min[1] - LIMIT_EPS || tau > j->limit_max[1] + LIMIT_EPS)) {
            snprintf(why, nwhy, "twist %g outside [%g, %g]", tau, j->limit_min[1], j->limit_max[1]);
            return 0;
        }
        double xlo = sin(j->limit_min[0] / 2), xhi = sin(j->limit_max[0] / 2);
        double zlo = sin(j->limit_min[2] / 2), zhi = sin(j->limit_max[2] / 2);
        if (j->use_limit[0] && j->use_limit[2]) {
            double xl = sx >= 0 ? xhi : -xlo, zl = sz >= 0 ? zhi : -zlo;
            double r = (sx / xl) * (sx / xl) + (sz / zl) * (sz / zl);
            if (r > 1 + LIMIT_EPS) {
                snprintf(why, nwhy, "swing (%g, %g) outside the ellipse (%g)", sx, sz, r);
                return 0;
            }
        } else if (j->use_limit[0] && (sx < xlo - LIMIT_EPS || sx > xhi + LIMIT_EPS)) {
            snprintf(why, nwhy, "swing x %g outside [%g, %g]", sx, xlo, xhi);
            return 0;
        } else if (j->use_limit[2] && (sz < zlo - LIMIT_EPS || sz > zhi + LIMIT_EPS)) {
            snprintf(why, nwhy, "swing z %g outside [%g, %g]", sz, zlo, zhi);
            return 0;
        }
        return 1;
    }
    if (j->kind == MR_JOINT_SPHERICAL && j->limit_model == MR_LIMIT_BOX) {
        double w = q[0], x = q[1], y = q[2], z = q[3];
        if (w < 0)
            w = -w, x = -x, y = -y, z = -z;
        double sn = sqrt(x * x + y * y + z * z), ang = 2 * atan2(sn, w);
        double v[3] = {0, 0, 0};
        if (sn > 0)
            v[0] = x / sn * ang, v[1] = y / sn * ang, v[2] = z / sn * ang;
        for (int a = 0; a < 3; a++)
            if (j->use_limit[a] && (v[a] < j->limit_min[a] - LIMIT_EPS || v[a] > j->limit_max[a] + LIMIT_EPS)) {
                snprintf(why, nwhy, "box axis %d: %g outside [%g, %g]", a, v[a], j->limit_min[a], j->limit_max[a]);
                return 0;
            }
        return 1;
    }
    if (j->kind == MR_JOINT_REVOLUTE) {
        /* pure rotation about the axis: angle 2 atan2(q.v . axis, w), no other component */
        double w = q[0], p = q[1] * j->axis[0] + q[2] * j->axis[1] + q[3] * j->axis[2];
        if (w < 0)
            w = -w, p = -p;
        double ang = 2 * atan2(p, w);
        if (j->use_limit[0] && (ang < j->limit_min[0] - LIMIT_EPS || ang > j->limit_max[0] + LIMIT_EPS)) {
            snprintf(why, nwhy, "revolute %g outside [%g, %g]", ang, j->limit_min[0], j->limit_max[0]);
            return 0;
        }
        return 1;
    }
    return 1;
}

static void test_limits_never_violated_after_a_solve(void)
{
    mr_skel *s = build_chain(5, NULL);
    mr_joint_def j0 = mr_joint_def_default(); /* Blender model: X/Z ellipse, Y twist */
    j0.use_limit[0] = j0.use_limit[1] = j0.use_limit[2] = 1;
    j0.limit_min[0] = -0.5, j0.limit_max[0] = 0.8;
    j0.limit_min[1] = -0.2, j0.limit_max[1] = 0.3;
    j0.limit_min[2] = -0.3, j0.limit_max[2] = 0.6;
    mr_joint_def j1 = mr_joint_def_default(); /* box model */
    j1.limit_model = MR_LIMIT_BOX;
    j1.use_limit[0] = j1.use_limit[2] = 1;
    j1.limit_min[0] = -0.4, j1.limit_max[0] = 0.4;
    j1.limit_min[2] = 0.0, j1.limit_max[2] = 1.0;
    mr_joint_def j2 = mr_joint_def_default(); /* revolute hinge, an elbow */
    j2.kind = MR_JOINT_REVOLUTE;
    j2.axis[0] = 1, j2.axis[1] = 0, j2.axis[2] = 0;
    j2.use_limit[0] = 1;
    j2.limit_min[0] = 0.0, j2.limit_max[0] = 2.0;
    mr_joint_def j3 = mr_joint_def_default(); /* Blender model, X only, Y locked */
    j3.use_limit[0] = 1;
    j3.limit_min[0] = -1.0, j3.limit_max[0] = 0.2;
    j3.lock[1] = 1;
    mr_joint_def j4 = mr_joint_def_default(); /* Blender model, Z only and twist */
    j4.use_limit[2] = j4.use_limit[1] = 1;
    j4.limit_min[2] = -0.7, j4.limit_max[2] = 0.7;
    j4.limit_min[1] = -0.1, j4.limit_max[1] = 0.1;
    const mr_joint_def *js[5] = {&j0, &j1, &j2, &j3, &j4};
    for (int b = 0; b < 5; b++) {
        mr_status st = mr_skel_set_joint(s, (size_t)b, js[b]);
        CHECK_MSG(st == MR_OK, "set_joint %d: %s", b, mr_status_str(st));
    }
    mr_ik_goal goal;
    mr_ik *ik = ik_for_tip(s, 4, &goal);
    int violations = 0, improved = 0, trials = 0;
    for (int mi = 0; mi < MR_IK_METHOD_COUNT; mi++) {
        mr_ik_opts o = mr_ik_opts_default();
        o.method = mi;
        o.max_iter = 60;
        o.restarts = mi == 0 ? 2 : 0;
        for (int t = 0; t < 20; t++) {
            double pose[50], tg[10] = {0}, start_tip[3];
            rest_pose(5, pose);
            tail_of(s, pose, 4, start_tip);
            /* anywhere within 1.2x the reach: some reachable within limits, some not */
            for (int i = 0; i < 3; i++)
                tg[i] = srand1() * 3.0;
            tg[3] = 1.0;
            mr_ik_solve(ik, tg, pose, &o, NULL, NULL);
            for (int b = 0; b < 5; b++) {
                char why[160];
                if (!within_limits(js[b], pose + 10 * b, why, sizeof why)) {
                    if (violations++ < 5)
                        printf("  %s bone %d: %s\n", mr_ik_method_name(mi), b, why);
                }
            }
            double tip[3];
            tail_of(s, pose, 4, tip);
            improved += dist3(tip, tg) <= dist3(start_tip, tg) + 1e-12;
            trials++;
        }
    }
    CHECK_MSG(violations == 0, "%d limit violations", violations);
    CHECK_MSG(improved == trials, "the limited solve never ends farther than it started (%d/%d)",
              improved, trials);
    /* a limited chain can still reach targets made from poses inside its limits */
    mr_ik_opts o = mr_ik_opts_default();
    o.method = MR_IK_SDLS;
    o.restarts = 4;
    o.max_iter = 200;
    int ok = 0;
    for (int t = 0; t < 20; t++) {
        double truth[50], pose[50], tg[10];
        random_pose(5, truth, 0.8);
        for (int b = 0; b < 5; b++) {
            double *bp = truth + 10 * b;
            /* project the random pose into the limits by solving towards itself is circular: use
             * simple in-range poses instead: small rotations about the free axes */
            if (js[b]->kind == MR_JOINT_REVOLUTE) {
                double v[3] = {urand() * 2.0, 0, 0};
                mr_rotvec_to_quat_unchecked(v, bp + 3);
            } else {
                double v[3] = {srand1() * 0.25, (js[b]->lock[1] ? 0.0 : srand1() * 0.09), srand1() * 0.25};
                mr_rotvec_to_quat_unchecked(v, bp + 3);
            }
        }
        targets_from_pose(s, truth, 1, &goal, tg);
        rest_pose(5, pose);
        mr_ik_solve(ik, tg, pose, &o, NULL, NULL);
        ok += reached(s, pose, 1, &goal, tg, REACH_TOL, NULL);
    }
    printf("  sdls      limited chain: %d/20 in-limit targets reached\n", ok);
    CHECK_MSG(ok >= 16, "limited chain: %d / 20 in-limit targets reached (need 16: 80 %%, limits "
                     "create local minima)", ok);
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
}

/* ---- null space ------------------------------------------------------------------------- */

/* Trials 20..23 are a straight chain at rest: a singular Jacobian (no motion along the chain),
 * where the pinv step leaves its Cholesky fast path for the SVD (ik.c, pinv_cholesky) -- both
 * paths must give a null-space term with J h = 0. */
static void test_null_space_term_leaves_the_primary_task_alone(void)
{
    for (int trial = 0; trial < 24; trial++) {
        size_t nb = 3 + (size_t)(trial % 4) * 3; /* 3, 6, 9, 12 joints: 9..36 DOFs, 3 or 6 rows */
        int straight = trial >= 20;
        mr_skel *s = straight ? fx_chain(nb, 0.0) : build_chain(nb, NULL);
        if (trial % 5 == 0) { /* stiffness changes the column weights: still in the null space */
            mr_joint_def j = mr_joint_def_default();
            j.stiffness[0] = 0.5, j.stiffness[2] = 0.9;
            mr_skel_set_joint(s, 0, &j);
        }
        mr_ik_goal goal = mr_ik_goal_default();
        goal.bone = (int)nb - 1;
        goal.use_rotation = trial % 2;
        mr_ik *ik = NULL;
        mr_ik_create(s, 1, &goal, &ik, NULL);
        size_t nA = mr_ik_active_dof_count(ik);
        double pose[MAXB * 10], pref[MAXB * 10], tg[10], h[MAXB * 3], J[6 * MAXB * 3],
            mats[MAXB * 16];
        if (straight)
            rest_pose(nb, pose);
        else
            random_pose(nb, pose, 1.0);
        random_pose(nb, pref, 1.0);
        rest_pose(1, tg); /* a unit quaternion at 3..6 */
        tg[0] = 1.0, tg[1] = 2.0, tg[2] = 0.5;
        mr_status st = mr_ik_null_space_term(ik, tg, pose, pref, 1.0, h);
        CHECK_MSG(st == MR_OK, "null space term status %s", mr_status_str(st));
        mr_skel_fk(s, pose, mats);
        size_t eb = nb - 1;
        double loc[3] = {0, mr_skel_length(s, eb), 0};
        unsigned char orient = (unsigned char)goal.use_rotation;
        size_t rows = mr_skel_jacobian(s, pose, mats, 1, &eb, loc, &orient, nA, mr_ik_active_dofs(ik), J);
        double jh = 0.0, nh = 0.0, nj = 0.0;
        for (size_t c = 0; c < nA; c++)
            nh += h[c] * h[c];
        for (size_t r = 0; r < rows; r++) {
            double v = 0.0;
            for (size_t c = 0; c < nA; c++) {
                v += J[nA * r + c] * h[c];
                nj += J[nA * r + c] * J[nA * r + c];
            }
            jh = fmax(jh, fabs(v));
        }
        nh = sqrt(nh), nj = sqrt(nj);
        CHECK_MSG(nh > 1e-3, "null-space term is not trivially zero (|h| = %g)", nh);
        /* rounding: SVD of a ~|J| matrix gives a projector accurate to ~1e-15 |J|; 1e-12 margin */
        CHECK_MSG(jh <= 1e-12 * nj * nh, "|J h_null| = %g vs |J||h| = %g", jh, nj * nh);
        mr_ik_destroy(ik);
        mr_skel_destroy(s);
    }
}

static void test_preferred_pose_pulls_the_redundant_dofs(void)
{
    /* a 6-joint chain reaching a point has 15 redundant DOFs: with prefer = the pose that made the
     * target, the solution ends closer to that pose than without, in most trials */
    mr_skel *s = build_chain(6, NULL);
    mr_ik_goal goal;
    mr_ik *ik = ik_for_tip(s, 5, &goal);
    int closer = 0, conv = 0, trials = 20;
    for (int t = 0; t < trials; t++) {
        double truth[60], start[60], a[60], b[60], tg[10];
        random_pose(6, truth, 0.5);
        targets_from_pose(s, truth, 1, &goal, tg);
        random_pose(6, start, 0.5);
        memcpy(a, start, sizeof a);
        memcpy(b, start, sizeof b);
        mr_ik_opts o = mr_ik_opts_default();
        o.method = MR_IK_PINV;
        mr_ik_result ra, rb;
        mr_ik_solve(ik, tg, a, &o, &ra, NULL);
        o.prefer = MR_IK_PREFER_POSE;
        o.prefer_pose = truth;
        o.prefer_weight = 0.5;
        mr_ik_solve(ik, tg, b, &o, &rb, NULL);
        conv += rb.converged && reached(s, b, 1, &goal, tg, REACH_TOL, NULL);
        double da = 0, db = 0;
        for (int bone = 0; bone < 6; bone++) {
            da += quat_angle(a + 10 * bone + 3, truth + 10 * bone + 3);
            db += quat_angle(b + 10 * bone + 3, truth + 10 * bone + 3);
        }
        closer += db <= da;
    }
    CHECK_MSG(conv == trials, "secondary task: %d/%d converged (it must not hurt the primary task)",
              conv, trials);
    CHECK_MSG(closer >= trials * 8 / 10, "secondary task: closer to the preferred pose in %d/%d",
              closer, trials);
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
}

/* ---- hard cases -------------------------------------------------------------------------- */

static double pointing_angle(const mr_skel *s, const double *pose, size_t tip, const double tg[3])
{
    double mats[MAXB * 16], o[3], p[3], zero[3] = {0, 0, 0};
    mr_skel_fk(s, pose, mats);
    mr_skel_point(mats, 0, zero, o);
    double loc[3] = {0, mr_skel_length(s, tip), 0};
    mr_skel_point(mats, tip, loc, p);
    double a[3] = {p[0] - o[0], p[1] - o[1], p[2] - o[2]}, b[3] = {tg[0] - o[0], tg[1] - o[1], tg[2] - o[2]};
    double c = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) /
               sqrt((a[0] * a[0] + a[1] * a[1] + a[2] * a[2]) * (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]));
    return acos(c > 1 ? 1 : (c < -1 ? -1 : c));
}

static void test_unreachable_targets_end_pointing_at_the_target(void)
{
    for (int mi = 0; mi < MR_IK_METHOD_COUNT; mi++) {
        mr_skel *s = build_chain(4, NULL);
        mr_ik_goal goal;
        mr_ik *ik = ik_for_tip(s, 3, &goal);
        mr_ik_opts o = mr_ik_opts_default();
        o.method = mi;
        o.max_iter = mi >= MR_IK_TRANSPOSE ? 2000 : 300;
        double worst = 0.0;
        int finite = 1, honest = 1;
        for (int t = 0; t < 10; t++) {
            double pose[40], tg[10] = {0};
            random_pose(4, pose, 0.5);
            double d[3] = {srand1(), srand1(), srand1()};
            double nd = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
            for (int i = 0; i < 3; i++)
                tg[i] = d[i] / nd * 20.0; /* reach <= 6 */
            tg[3] = 1.0;
            mr_ik_result r;
            mr_ik_solve(ik, tg, pose, &o, &r, NULL);
            finite &= pose_finite(4, pose) && isfinite(r.pos_err);
            honest &= !r.converged;
            double a = pointing_angle(s, pose, 3, tg);
            if (a > worst)
                worst = a;
        }
        printf("  %-9s unreachable: worst pointing angle %.2e rad\n", mr_ik_method_name(mi), worst);
        CHECK_MSG(finite, "%s unreachable: finite", mr_ik_method_name(mi));
        CHECK_MSG(honest, "%s unreachable: reported as not converged", mr_ik_method_name(mi));
        /* 1e-3 rad: the straight arm points at the target to a millimetre per metre */
        CHECK_MSG(worst < 1e-3, "%s unreachable: pointing angle %g", mr_ik_method_name(mi), worst);
        mr_ik_destroy(ik);
        mr_skel_destroy(s);
    }
}

static void test_singular_straight_chain_stays_finite_without_jumps(void)
{
    for (int mi = 0; mi < MR_IK_METHOD_COUNT; mi++) {
        mr_skel *s = fx_chain(3, 0.0);
        mr_ik_goal goal;
        mr_ik *ik = ik_for_tip(s, 2, &goal);
        mr_ik_opts o = mr_ik_opts_default();
        o.method = mi;
        o.max_iter = 500;
        /* (a) further along the same line: stays straight, finite, nothing moves much */
        double pose[30], tg[10] = {0, 5.0, 0, 1, 0, 0, 0, 0, 0, 0};
        rest_pose(3, pose);
        mr_ik_result r;
        mr_ik_solve(ik, tg, pose, &o, &r, NULL);
        CHECK_MSG(pose_finite(3, pose), "%s straight, beyond: finite", mr_ik_method_name(mi));
        CHECK_MSG(fabs(r.pos_err - 2.0) < 1e-9, "%s straight, beyond: error %g (closest is 2)",
                  mr_ik_method_name(mi), r.pos_err);
        /* (b) back towards the root on the line: J^t E = 0 exactly; finite, no jump (no rotation
         * beyond max_step per iteration); the fold is found (the Jacobian methods kick out of the
         * stall, see MR_IK_KICK) */
        double tg2[10] = {0, 1.5, 0, 1, 0, 0, 0, 0, 0, 0};
        rest_pose(3, pose);
        o.max_iter = 1;
        mr_ik_solve(ik, tg2, pose, &o, &r, NULL);
        double jump = 0.0;
        for (int b = 0; b < 3; b++) {
            double id[4] = {1, 0, 0, 0};
            jump = fmax(jump, quat_angle(pose + 10 * b + 3, id));
        }
        CHECK_MSG(pose_finite(3, pose) && jump <= MR_IK_MAX_STEP * 1.7320508075688772 + 1e-12,
                  "%s straight, back: one iteration turns a joint by %g", mr_ik_method_name(mi), jump);
        rest_pose(3, pose);
        o.max_iter = mi >= MR_IK_TRANSPOSE ? 2000 : 200;
        o.restarts = 0; /* no restarts: the stall kick alone must leave the singular pose */
        mr_ik_solve(ik, tg2, pose, &o, &r, NULL);
        CHECK_MSG(pose_finite(3, pose), "%s straight, back: finite", mr_ik_method_name(mi));
        CHECK_MSG(reached(s, pose, 1, &goal, tg2, REACH_TOL, NULL), "%s straight, back: folded (err %g)",
                  mr_ik_method_name(mi), r.pos_err);
        mr_ik_destroy(ik);
        mr_skel_destroy(s);
    }
}

/* ---- batches ----------------------------------------------------------------------------- */

/* DLS at a near-singular target: a 3-bone straight chain reaching a point it meets with bends of
 * ~2e-3 rad (FK of that pose: exactly reachable), where s_min / s_0 ~ 1e-3 at the solution. The
 * singularity damping must not stay on once the steps are small (ik.c, the DLS rule): held at
 * ~1e-2 s_0 it makes the last stretch converge at a rate near 1 per iteration (with it, dls
 * ended all 10 trials ~2e-5 short after 100 iterations). Every Newton-type method must reach
 * tol 1e-5 from a bent start. */
static void test_newton_methods_converge_at_a_near_singular_target(void)
{
    mr_skel *s = fx_chain(3, 0.0);
    mr_ik_goal goal;
    mr_ik *ik = ik_for_tip(s, 2, &goal);
    static const int methods[3] = {MR_IK_PINV, MR_IK_DLS, MR_IK_SDLS};
    for (int mi = 0; mi < 3; mi++) {
        int conv = 0, trials = 10;
        double worst = 0.0;
        for (int t = 0; t < trials; t++) {
            double truth[30], pose[30], tg[10];
            rest_pose(3, truth);
            for (int b = 0; b < 3; b++) { /* bends of ~2e-3 rad about X or Z */
                double v[3] = {2e-3 * srand1(), 0.0, 2e-3 * srand1()};
                mr_rotvec_to_quat_unchecked(v, truth + 10 * b + 3);
            }
            targets_from_pose(s, truth, 1, &goal, tg);
            random_pose(3, pose, 0.4);
            mr_ik_opts o = mr_ik_opts_default();
            o.method = methods[mi];
            o.max_iter = 100;
            mr_ik_result r;
            mr_ik_solve(ik, tg, pose, &o, &r, NULL);
            double w = 0.0;
            conv += reached(s, pose, 1, &goal, tg, REACH_TOL, &w);
            worst = fmax(worst, w);
        }
        printf("  %-9s near-singular target: %d/%d reached, worst error %.1e\n",
               mr_ik_method_name(methods[mi]), conv, trials, worst);
        CHECK_MSG(conv == trials, "%s near-singular target: %d/%d reached (worst error %g)",
                  mr_ik_method_name(methods[mi]), conv, trials, worst);
    }
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
}

static void test_batch_equals_the_loop_of_single_solves(void)
{
    for (int mi = 0; mi < MR_IK_METHOD_COUNT; mi++) {
        mr_skel *s = build_chain(6, NULL);
        mr_ik_goal goal;
        mr_ik *ik = ik_for_tip(s, 5, &goal);
        enum { N = 24 };
        static double tg[N * 10], base[60], outq[N * 60], outp[N * 60];
        static double stats[N * MR_IK_STATS_STRIDE];
        double truth[60];
        random_pose(6, truth, 0.6);
        double c[10];
        targets_from_pose(s, truth, 1, &goal, c);
        for (int k = 0; k < N; k++) { /* a circle of radius 0.5 around a reachable point */
            double a = 2 * MR_PI * k / N;
            double *t = tg + 10 * k;
            memcpy(t, c, sizeof c);
            t[0] += 0.5 * cos(a), t[1] += 0.5 * sin(a);
        }
        random_pose(6, base, 0.3);
        mr_ik_opts o = mr_ik_opts_default();
        o.method = mi;
        o.max_iter = mi >= MR_IK_TRANSPOSE ? 500 : 100;
        o.prefer = MR_IK_PREFER_PREVIOUS;
        mr_ik_summary sum;
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        mr_status st = mr_ik_solve_frames(ik, N, tg, 1, base, outq, outp, stats, &o, &sum, NULL);
        clock_gettime(CLOCK_MONOTONIC, &t1);
        CHECK_MSG(st == MR_OK, "solve_frames: %s", mr_status_str(st));
        /* the 5th column: each frame's time, positive (a solve is microseconds, the clock
         * nanoseconds), and together within the call's own time (the same monotonic clock) */
        double call = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
        double frames_total = 0.0;
        int times_ok = 1;
        for (int k = 0; k < N; k++) {
            double t = stats[MR_IK_STATS_STRIDE * k + 4];
            times_ok &= isfinite(t) && t > 0.0;
            frames_total += t;
        }
        CHECK_MSG(MR_IK_STATS_STRIDE == 5 && times_ok, "%s: a frame time not positive",
                  mr_ik_method_name(mi));
        CHECK_MSG(frames_total <= call, "%s: frame times sum %g s > the call's %g s",
                  mr_ik_method_name(mi), frames_total, call);
        double pose[60], maxd = 0.0;
        int same_stats = 1, continuous = 1;
        memcpy(pose, base, sizeof pose);
        for (int k = 0; k < N; k++) {
            mr_ik_result r;
            mr_ik_solve(ik, tg + 10 * k, pose, &o, &r, NULL);
            for (int b = 0; b < 6; b++) {
                const double *q = outq + (k * 6 + b) * 4, *p = pose + 10 * b + 3;
                double d = fabs(fabs(q[0] * p[0] + q[1] * p[1] + q[2] * p[2] + q[3] * p[3]) - 1.0);
                maxd = fmax(maxd, d);
                for (int i = 0; i < 4; i++)
                    maxd = fmax(maxd, fabs(fabs(outp[k * 60 + 10 * b + 3 + i]) - fabs(q[i])));
                if (k > 0) {
                    const double *qp = outq + ((k - 1) * 6 + b) * 4;
                    if (q[0] * qp[0] + q[1] * qp[1] + q[2] * qp[2] + q[3] * qp[3] < 0)
                        continuous = 0;
                }
            }
            const double *sk = stats + MR_IK_STATS_STRIDE * k;
            if (sk[0] != r.converged || sk[1] != r.iterations || fabs(sk[2] - r.pos_err) > 1e-12)
                same_stats = 0;
        }
        /* identical arithmetic up to quaternion signs: 1e-12 allows the last bits of a sign flip
         * passing through normalisation */
        CHECK_MSG(maxd < 1e-12, "%s: batch differs from the loop by %g", mr_ik_method_name(mi), maxd);
        CHECK_MSG(same_stats, "%s: batch stats differ from the loop", mr_ik_method_name(mi));
        CHECK_MSG(continuous, "%s: output quaternions not sign-continuous", mr_ik_method_name(mi));
        CHECK_MSG(sum.frames == N && sum.converged <= N, "summary frames");
        if (mi <= MR_IK_SDLS)
            CHECK_MSG(sum.converged == N, "%s: moving reachable goal, %zu/%d frames converged",
                      mr_ik_method_name(mi), sum.converged, N);
        mr_ik_destroy(ik);
        mr_skel_destroy(s);
    }
}

static void test_batch_keeps_bones_outside_the_chains_at_each_frames_base(void)
{
    static const int parents[4] = {-1, 0, 1, 0}; /* bone 3 is a sibling outside the chain */
    mr_skel *s = build(4, parents, NULL);
    mr_ik_goal goal = mr_ik_goal_default();
    goal.bone = 2;
    goal.chain_count = 2; /* bones 2 and 1; the root stays at its base */
    mr_ik *ik = NULL;
    mr_ik_create(s, 1, &goal, &ik, NULL);
    enum { N = 5 };
    double tg[N * 10], base[N * 40], outq[N * 16], outp[N * 40];
    for (int k = 0; k < N; k++) {
        random_pose(4, base + 40 * k, 0.5);
        double tmp[40];
        memcpy(tmp, base + 40 * k, sizeof tmp);
        random_quat(tmp + 13, 0.5);
        random_quat(tmp + 23, 0.5);
        targets_from_pose(s, tmp, 1, &goal, tg + 10 * k);
    }
    mr_ik_opts o = mr_ik_opts_default();
    mr_ik_summary sum;
    mr_status st = mr_ik_solve_frames(ik, N, tg, N, base, outq, outp, NULL, &o, &sum, NULL);
    CHECK_MSG(st == MR_OK, "per-frame base: %s", mr_status_str(st));
    double d = 0.0;
    for (int k = 0; k < N; k++)
        for (int b = 0; b < 4; b += 3) /* bones 0 and 3 */
            for (int i = 0; i < 10; i++)
                d = fmax(d, fabs(outp[40 * k + 10 * b + i] - base[40 * k + 10 * b + i]) *
                                (i >= 3 && i < 7 ? 0.0 : 1.0) +
                                (i >= 3 && i < 7 ? fabs(fabs(outp[40 * k + 10 * b + i]) - fabs(base[40 * k + 10 * b + i])) : 0.0));
    CHECK_MSG(d == 0.0, "bones outside the chain keep their base exactly (diff %g)", d);
    CHECK_MSG(sum.converged == N, "per-frame base: %zu/%d converged", sum.converged, N);
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
}

/* ---- nothing allocated per solve or per frame ----------------------------------------------
 * Under AddressSanitizer (the `make check` build) its allocator hooks count every malloc; the
 * workspace is built first (mr_ik_create allocates), then solves and batches of every method,
 * with limits, a pole, stiffness, a secondary task of every kind, restarts and two goals, must
 * not allocate at all. Without ASan (the valgrind build) the hooks do not exist: skipped. */
#if defined(__SANITIZE_ADDRESS__) /* gcc */
#define TEST_ASAN 1
#elif defined(__has_feature) /* clang */
#if __has_feature(address_sanitizer)
#define TEST_ASAN 1
#endif
#endif
#ifdef TEST_ASAN
extern int __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void *, size_t),
                                                     void (*free_hook)(const volatile void *));
static volatile long n_allocs;
static volatile int counting_allocs;
static void count_malloc(const volatile void *p, size_t size)
{
    (void)p, (void)size;
    if (counting_allocs)
        n_allocs++;
}
static void ignore_free(const volatile void *p) { (void)p; }
#endif

static void test_solves_and_batches_allocate_nothing(void)
{
#ifdef TEST_ASAN
    static const int parents[6] = {-1, 0, 1, 2, 1, 4}; /* a spine bone with two 2-bone arms */
    mr_skel *s = build(6, parents, NULL);
    mr_joint_def j = mr_joint_def_default();
    j.use_limit[0] = j.use_limit[2] = 1; /* Blender's ellipse swing limit */
    j.limit_min[0] = -1.0, j.limit_max[0] = 1.2, j.limit_min[2] = -0.8, j.limit_max[2] = 0.9;
    j.stiffness[1] = 0.5;
    mr_skel_set_joint(s, 2, &j);
    mr_ik_goal goals[2] = {mr_ik_goal_default(), mr_ik_goal_default()};
    goals[0].bone = 3, goals[0].use_rotation = 1;
    goals[1].bone = 5, goals[1].chain_count = 2, goals[1].use_pole = 1;
    mr_ik *ik = NULL;
    CHECK_MSG(mr_ik_create(s, 2, goals, &ik, NULL) == MR_OK, "alloc test workspace");
    enum { N = 8 };
    double truth[60], base[60], tg[N * 20], outq[N * 24], outp[N * 60], pose[60];
    double stats[N * MR_IK_STATS_STRIDE];
    random_pose(6, truth, 0.5);
    rest_pose(6, base);
    for (int k = 0; k < N; k++) {
        double *q = truth + 10 * 1 + 3; /* a moving pose */
        q[1] += 0.02;
        double nq = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
        for (int i = 0; i < 4; i++)
            q[i] /= nq;
        targets_from_pose(s, truth, 2, goals, tg + 20 * k);
        tg[20 * k + 17] = 1.0, tg[20 * k + 18] = 2.0, tg[20 * k + 19] = 0.5; /* goal 1's pole */
    }
    if (__sanitizer_install_malloc_and_free_hooks(count_malloc, ignore_free) == 0) {
        CHECK_MSG(0, "ASan build without allocator hooks: the allocation test cannot run");
        mr_ik_destroy(ik);
        mr_skel_destroy(s);
        return;
    }
    /* the counter itself: one malloc while counting is one */
    n_allocs = 0;
    counting_allocs = 1;
    void *volatile probe = malloc(16);
    counting_allocs = 0;
    free(probe);
    CHECK_MSG(n_allocs == 1, "allocator hook counted %ld allocations of 1", n_allocs);
    long worst = 0;
    for (int mi = 0; mi < MR_IK_METHOD_COUNT; mi++)
        for (int pi = MR_IK_PREFER_NONE; pi <= MR_IK_PREFER_PREVIOUS; pi++) {
            mr_ik_opts o = mr_ik_opts_default();
            o.method = mi, o.prefer = pi, o.prefer_pose = truth, o.max_iter = 30, o.restarts = 2;
            mr_ik_summary sum;
            n_allocs = 0;
            counting_allocs = 1;
            mr_status st = mr_ik_solve_frames(ik, N, tg, 1, base, outq, outp, stats, &o, &sum, NULL);
            memcpy(pose, base, sizeof pose);
            mr_ik_result r;
            mr_status st2 = mr_ik_solve(ik, tg, pose, &o, &r, NULL);
            counting_allocs = 0;
            CHECK_MSG(st == MR_OK && st2 == MR_OK, "alloc test solves: %s %s", mr_status_str(st),
                      mr_status_str(st2));
            if (n_allocs > worst)
                worst = n_allocs;
            CHECK_MSG(n_allocs == 0, "%s prefer %d: %ld allocations in a batch and a solve",
                      mr_ik_method_name(mi), pi, n_allocs);
        }
    printf("  allocations during solves and batches (5 methods x 4 preferences): %ld\n", worst);
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
#else
    printf("  (not an AddressSanitizer build: allocation count skipped)\n");
#endif
}

/* ---- poles, stretch, stiffness, influence ----------------------------------------------- */

static void test_pole_puts_the_root_x_axis_in_the_pole_plane(void)
{
    mr_skel *s = build_chain(2, NULL);
    double angles[3] = {0.0, 0.7, -1.9};
    for (int ai = 0; ai < 3; ai++) {
        mr_ik_goal goal = mr_ik_goal_default();
        goal.bone = 1;
        goal.use_pole = 1;
        goal.pole_angle = angles[ai];
        mr_ik *ik = NULL;
        mr_ik_create(s, 1, &goal, &ik, NULL);
        mr_ik_opts o = mr_ik_opts_default();
        double worst = 0.0;
        int conv = 0;
        for (int t = 0; t < 10; t++) {
            double truth[20], pose[20], tg[10];
            random_pose(2, truth, 1.0);
            targets_from_pose(s, truth, 1, &goal, tg);
            for (int i = 0; i < 3; i++)
                tg[7 + i] = srand1() * 3.0;
            rest_pose(2, pose);
            mr_ik_result r;
            mr_ik_solve(ik, tg, pose, &o, &r, NULL);
            conv += reached(s, pose, 1, &goal, tg, REACH_TOL, NULL);
            double mats[32];
            mr_skel_fk(s, pose, mats); /* the root's axes are normalized: rest is rigid, scale 1 */
            const double *M = mats;
            double oo[3] = {M[3], M[7], M[11]}, x[3], z[3];
            for (int i = 0; i < 3; i++) {
                x[i] = M[4 * i], z[i] = M[4 * i + 2];
            }
            double u[3], dir[3], pv[3], tip[3];
            tail_of(s, pose, 1, tip);
            for (int i = 0; i < 3; i++) {
                u[i] = x[i] * cos(angles[ai]) + z[i] * sin(angles[ai]);
                dir[i] = tip[i] - oo[i];
                pv[i] = tg[7 + i] - oo[i];
            }
            double nd = sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
            for (int i = 0; i < 3; i++)
                dir[i] /= nd;
            double ud = u[0] * dir[0] + u[1] * dir[1] + u[2] * dir[2];
            double pd = pv[0] * dir[0] + pv[1] * dir[1] + pv[2] * dir[2];
            double up[3], pp[3];
            for (int i = 0; i < 3; i++) {
                up[i] = u[i] - ud * dir[i];
                pp[i] = pv[i] - pd * dir[i];
            }
            /* atan2(|a x b|, a.b): acos of a cosine near 1 cannot resolve below ~2e-8 */
            double cr[3] = {up[1] * pp[2] - up[2] * pp[1], up[2] * pp[0] - up[0] * pp[2],
                            up[0] * pp[1] - up[1] * pp[0]};
            double a = atan2(sqrt(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]),
                             up[0] * pp[0] + up[1] * pp[1] + up[2] * pp[2]);
            worst = fmax(worst, a);
        }
        printf("  pole angle %+.1f: worst angle between turned root X and the pole %.2e rad\n",
               angles[ai], worst);
        CHECK_MSG(conv == 10, "pole: %d/10 converged", conv);
        /* the final turn about the root->tip line makes it exact: rounding only */
        CHECK_MSG(worst < 1e-9, "pole angle %g: X axis off the pole plane by %g rad", angles[ai], worst);
        mr_ik_destroy(ik);
    }
    mr_skel_destroy(s);
}

/* The chain plane (root head, second bone's head, tip) normal of a 2-bone chain. */
static void chain_plane(const mr_skel *s, const double *pose, double n[3])
{
    double mats[32], tip[3];
    mr_skel_fk(s, pose, mats);
    tail_of(s, pose, 1, tip);
    double a[3] = {mats[3], mats[7], mats[11]}, b[3] = {mats[16 + 3], mats[16 + 7], mats[16 + 11]};
    double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v[3] = {tip[0] - a[0], tip[1] - a[1], tip[2] - a[2]};
    n[0] = u[1] * v[2] - u[2] * v[1], n[1] = u[2] * v[0] - u[0] * v[2], n[2] = u[0] * v[1] - u[1] * v[0];
    double l = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    for (int i = 0; i < 3; i++)
        n[i] /= l;
}

/* Regression (tests/blender/test_compare_ik.py, prefer PREVIOUS): a 2-bone arm with a moving pole,
 * baked with the secondary task pulling to the previous frame (or to rest), must bend in the
 * plane the pole gives, i.e. the plane it bends in without a secondary task. Before the fix the
 * pull undid the pre-solve pole turn in the null space (the root's twist about its own Y moves no
 * effector but carries the X axis the pole is about), and the final pole turn then swung the
 * chain into a plane ~30 degrees off (Blender's own IK agrees with the NONE plane within a few
 * degrees). The arm is Blender's: the rest matrices of upper (0,0,0)->(0,1,0.05), roll 0.3, and
 * lower ->(0,2,0), roll -0.2, connected, as Blender computes them (float32). */
static void test_pole_and_secondary_task_agree_on_the_chain_plane(void)
{
    static const double rest[32] = {
        0.95533651113510132, 0, 0.29552018642425537, 0,
        0.01475757360458374, 0.99875229597091675, -0.047707229852676392, 0,
        -0.2951514720916748, 0.049937617033720016, 0.95414465665817261, 0,
        0, 0, 0, 1,
        0.98006659746170044, -1.862645149230957e-09, -0.19866937398910522, 0,
        0.0099210701882839203, 0.99875229597091675, 0.048942167311906815, 0.99999994039535522,
        0.19842150807380676, -0.049937613308429718, 0.9788438081741333, 0.049999997019767761,
        0, 0, 0, 1};
    static const int parents[2] = {-1, 0};
    static const double len[2] = {1.0012491941452026, 1.0012491941452026};
    static const unsigned flags[2] = {0, MR_BONE_CONNECTED};
    mr_skel_def def = {2, parents, rest, len, flags, NULL};
    mr_skel *s = NULL;
    CHECK_MSG(mr_skel_create(&def, &s, NULL) == MR_OK, "arm skeleton");
    if (!s)
        return;
    mr_joint_def j = mr_joint_def_default();
    j.kind = MR_JOINT_SPHERICAL;
    mr_skel_set_joint(s, 0, &j);
    mr_skel_set_joint(s, 1, &j);
    mr_ik_goal goal = mr_ik_goal_default();
    goal.bone = 1;
    goal.use_pole = 1;
    mr_ik *ik = NULL;
    CHECK_MSG(mr_ik_create(s, 1, &goal, &ik, NULL) == MR_OK, "arm workspace");
    /* target and pole keyed at frames 1, 6, 12 (the Blender test's keys), linear in between */
    static const double keys[3][7] = {{1, 0.3, 1.4, 0.2, 0.0, 1.0, 2.0},
                                      {6, -0.4, 1.2, 0.6, 1.5, 1.0, 1.0},
                                      {12, 0.5, 1.6, -0.3, -1.0, 0.8, 1.5}};
    enum { N = 12 };
    double tg[N * 10], base[20], outp[3][N * 20], outq[N * 8];
    for (int k = 0; k < N; k++) {
        double f = k + 1;
        int seg = f <= 6 ? 0 : 1;
        double u = (f - keys[seg][0]) / (keys[seg + 1][0] - keys[seg][0]);
        double *t = tg + 10 * k;
        memset(t, 0, 10 * sizeof(double));
        t[3] = 1.0;
        for (int i = 0; i < 3; i++) {
            t[i] = keys[seg][1 + i] + u * (keys[seg + 1][1 + i] - keys[seg][1 + i]);
            t[7 + i] = keys[seg][4 + i] + u * (keys[seg + 1][4 + i] - keys[seg][4 + i]);
        }
    }
    rest_pose(2, base);
    const int prefs[3] = {MR_IK_PREFER_NONE, MR_IK_PREFER_PREVIOUS, MR_IK_PREFER_REST};
    for (int pi = 0; pi < 3; pi++) {
        mr_ik_opts o = mr_ik_opts_default();
        o.prefer = prefs[pi];
        mr_ik_summary sum;
        CHECK_MSG(mr_ik_solve_frames(ik, N, tg, 1, base, outq, outp[pi], NULL, &o, &sum, NULL) == MR_OK,
                  "arm bake");
        CHECK_MSG(sum.converged == N, "prefer %d: %zu/%d frames converged", prefs[pi], sum.converged, N);
    }
    /* the oracle of REST: every frame solved alone from the rest pose, no secondary task (what
     * Blender's IK does: it starts each frame from the rest pose) */
    double alone[N * 20];
    for (int k = 0; k < N; k++) {
        mr_ik_opts o = mr_ik_opts_default();
        rest_pose(2, alone + 20 * k);
        mr_ik_solve(ik, tg + 10 * k, alone + 20 * k, &o, NULL, NULL);
    }
    for (int pi = 1; pi < 3; pi++) {
        double worst = 0.0;
        for (int k = 0; k < N; k++) {
            double a[3], b[3];
            chain_plane(s, pi == 1 ? outp[0] + 20 * k : alone + 20 * k, a);
            chain_plane(s, outp[pi] + 20 * k, b);
            double c = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
            worst = fmax(worst, acos(c > 1.0 ? 1.0 : c) * 180.0 / MR_PI);
        }
        printf("  pole + prefer %s: worst chain-plane angle to %s %.3f deg\n",
               pi == 1 ? "previous" : "rest", pi == 1 ? "prefer none" : "solving alone from rest", worst);
        /* The pole fixes the root's X axis; the spherical elbow's bend direction about it is
         * still free, so a warm-started bake and a solve from rest may tilt the plane by a
         * little (REST pulls the warm start towards rest but not all the way: ~1 degree here).
         * The bug was 40 (previous) and 140 (rest) degrees; 0.5 and 2 degrees bound what the
         * pull may legitimately change, below the 3 degrees the Blender comparison allows. */
        double allow = pi == 1 ? 0.5 : 2.0;
        CHECK_MSG(worst < allow, "pole + prefer %d: chain plane %.2f deg off the pole's", prefs[pi], worst);
    }
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
}

static void test_stretch_reaches_beyond_the_rest_length(void)
{
    mr_skel *s = fx_chain(2, 0.0);
    mr_joint_def j = mr_joint_def_default();
    j.stretch = 1.0;
    mr_skel_set_joint(s, 0, &j);
    mr_skel_set_joint(s, 1, &j);
    mr_ik_goal goal = mr_ik_goal_default();
    goal.bone = 1;
    mr_ik *ik = NULL;
    mr_status st = mr_ik_create(s, 1, &goal, &ik, NULL);
    CHECK_MSG(st == MR_OK && mr_ik_active_dof_count(ik) == 8, "stretch DOFs active (%zu)",
              mr_ik_active_dof_count(ik));
    double pose[20], tg[10] = {1.2, 2.2, 0.3, 1, 0, 0, 0, 0, 0, 0}; /* |.| = 2.52 > 2 */
    rest_pose(2, pose);
    mr_ik_opts o = mr_ik_opts_default();
    o.method = MR_IK_DLS;
    mr_ik_result r;
    mr_ik_solve(ik, tg, pose, &o, &r, NULL);
    CHECK_MSG(reached(s, pose, 1, &goal, tg, REACH_TOL, NULL), "stretch: reached (err %g)", r.pos_err);
    mr_ik_destroy(ik);
    goal.use_stretch = 0;
    mr_ik_create(s, 1, &goal, &ik, NULL);
    CHECK_MSG(mr_ik_active_dof_count(ik) == 6, "use_stretch = 0 leaves the stretch DOFs out");
    rest_pose(2, pose);
    o.method = MR_IK_PINV; /* DLS creeps to the workspace boundary (damped singular direction) */
    mr_ik_solve(ik, tg, pose, &o, &r, NULL);
    CHECK_MSG(!r.converged && fabs(r.pos_err - (sqrt(1.44 + 4.84 + 0.09) - 2.0)) < 1e-6,
              "no stretch: closest reachable (err %g)", r.pos_err);
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
}

static void test_stiff_dof_moves_less(void)
{
    int less = 0, trials = 20;
    for (int t = 0; t < trials; t++) {
        mr_skel *s = build_chain(3, NULL);
        mr_skel *s2 = NULL;
        (void)s2;
        mr_ik_goal goal = mr_ik_goal_default();
        goal.bone = 2;
        double truth[30], pose[30], tg[10];
        random_pose(3, truth, 0.6);
        targets_from_pose(s, truth, 1, &goal, tg);
        mr_ik *ik = NULL;
        mr_ik_opts o = mr_ik_opts_default();
        o.method = MR_IK_PINV;
        mr_ik_create(s, 1, &goal, &ik, NULL);
        rest_pose(3, pose);
        mr_ik_solve(ik, tg, pose, &o, NULL, NULL);
        double id[4] = {1, 0, 0, 0};
        double free_turn = quat_angle(pose + 3, id);
        mr_ik_destroy(ik);
        mr_joint_def j = mr_joint_def_default();
        j.stiffness[0] = j.stiffness[1] = j.stiffness[2] = 0.9;
        mr_skel_set_joint(s, 0, &j);
        mr_ik_create(s, 1, &goal, &ik, NULL);
        rest_pose(3, pose);
        mr_ik_result r;
        mr_ik_solve(ik, tg, pose, &o, &r, NULL);
        double stiff_turn = quat_angle(pose + 3, id);
        less += stiff_turn < free_turn && r.converged;
        mr_ik_destroy(ik);
        mr_skel_destroy(s);
    }
    CHECK_MSG(less >= trials * 8 / 10, "a stiff root turns less (and still converges) in %d/%d", less,
              trials);
}

static void test_influence_blends_the_target_from_the_start(void)
{
    mr_skel *s = build_chain(3, NULL);
    mr_ik_goal goal = mr_ik_goal_default();
    goal.bone = 2;
    goal.influence = 0.0;
    mr_ik *ik = NULL;
    mr_ik_create(s, 1, &goal, &ik, NULL);
    double pose[30], start[30], tg[10] = {2, 1, 0, 1, 0, 0, 0, 0, 0, 0};
    random_pose(3, pose, 0.5);
    memcpy(start, pose, sizeof pose);
    mr_ik_opts o = mr_ik_opts_default();
    mr_ik_result r;
    mr_ik_solve(ik, tg, pose, &o, &r, NULL);
    CHECK_MSG(memcmp(pose, start, sizeof pose) == 0 && r.converged && r.iterations == 0,
              "influence 0: nothing moves");
    mr_ik_destroy(ik);
    goal.influence = 0.5;
    mr_ik_create(s, 1, &goal, &ik, NULL);
    double p0[3], p1[3];
    tail_of(s, start, 2, p0);
    double truth[30];
    random_pose(3, truth, 0.5);
    targets_from_pose(s, truth, 1, &goal, tg);
    mr_ik_solve(ik, tg, pose, &o, &r, NULL);
    tail_of(s, pose, 2, p1);
    double mid[3] = {0.5 * (p0[0] + tg[0]), 0.5 * (p0[1] + tg[1]), 0.5 * (p0[2] + tg[2])};
    CHECK_MSG(dist3(p1, mid) < REACH_TOL, "influence 0.5: tip at the midpoint (off by %g)", dist3(p1, mid));
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
}

static void test_point_effector_equals_the_tail_effector(void)
{
    mr_skel *s = build_chain(4, NULL);
    mr_ik_goal a = mr_ik_goal_default(), b;
    a.bone = 3;
    b = a;
    b.use_tail = 0;
    b.use_point = 1;
    b.point[0] = 0.0, b.point[1] = mr_skel_length(s, 3), b.point[2] = 0.0;
    mr_ik *ia = NULL, *ib = NULL;
    mr_ik_create(s, 1, &a, &ia, NULL);
    mr_ik_create(s, 1, &b, &ib, NULL);
    CHECK_MSG(mr_ik_active_dof_count(ia) == mr_ik_active_dof_count(ib), "point goal: same chain");
    double truth[40], pa[40], pb[40], tg[10];
    random_pose(4, truth, 0.7);
    targets_from_pose(s, truth, 1, &a, tg);
    rest_pose(4, pa);
    rest_pose(4, pb);
    mr_ik_opts o = mr_ik_opts_default();
    mr_ik_solve(ia, tg, pa, &o, NULL, NULL);
    mr_ik_solve(ib, tg, pb, &o, NULL, NULL);
    CHECK_MSG(memcmp(pa, pb, sizeof pa) == 0, "point (0, length, 0) solves exactly as the tail");
    mr_ik_destroy(ia);
    mr_ik_destroy(ib);
    /* orientation weight 0: no orientation rows, converges on position alone */
    a.use_rotation = 1;
    a.orient_weight = 0.0;
    mr_ik_create(s, 1, &a, &ia, NULL);
    tg[3] = 0.0, tg[4] = 1.0, tg[5] = 0.0, tg[6] = 0.0; /* some other orientation */
    rest_pose(4, pa);
    mr_ik_result r;
    mr_ik_solve(ia, tg, pa, &o, &r, NULL);
    CHECK_MSG(r.converged && r.orient_err == 0.0, "orient_weight 0: position only (conv %d)", r.converged);
    mr_ik_destroy(ia);
    mr_skel_destroy(s);
}

/* ---- validation -------------------------------------------------------------------------- */

static void test_bad_input_gets_a_status(void)
{
    mr_skel *s = build_chain(3, NULL);
    mr_ik_goal goal = mr_ik_goal_default();
    mr_ik *ik = NULL;
    size_t bad = 0;
    goal.bone = 3;
    CHECK_MSG(mr_ik_create(s, 1, &goal, &ik, &bad) == MR_ERR_ARG && bad == 0, "bone out of range");
    goal.bone = -1;
    CHECK_MSG(mr_ik_create(s, 1, &goal, &ik, &bad) == MR_ERR_ARG, "negative bone");
    goal.bone = 0;
    goal.use_tail = 0;
    CHECK_MSG(mr_ik_create(s, 1, &goal, &ik, &bad) == MR_ERR_ZERO, "head goal on the root: zero-length chain");
    goal = mr_ik_goal_default();
    goal.bone = 2;
    goal.weight = 0.0;
    CHECK_MSG(mr_ik_create(s, 1, &goal, &ik, &bad) == MR_ERR_ARG, "weight 0");
    goal.weight = NAN;
    CHECK_MSG(mr_ik_create(s, 1, &goal, &ik, &bad) == MR_ERR_ARG, "weight NaN");
    goal.weight = 1.0;
    goal.influence = 1.5;
    CHECK_MSG(mr_ik_create(s, 1, &goal, &ik, &bad) == MR_ERR_ARG, "influence > 1");
    goal.influence = 1.0;
    goal.chain_count = -2;
    CHECK_MSG(mr_ik_create(s, 1, &goal, &ik, &bad) == MR_ERR_ARG, "negative chain count");
    goal.chain_count = 1;
    mr_joint_def fixed = mr_joint_def_default();
    fixed.kind = MR_JOINT_FIXED;
    mr_skel_set_joint(s, 2, &fixed);
    CHECK_MSG(mr_ik_create(s, 1, &goal, &ik, &bad) == MR_ERR_ZERO, "chain without a DOF");
    mr_joint_def locked = mr_joint_def_default();
    locked.lock[0] = locked.lock[1] = locked.lock[2] = 1;
    mr_skel_set_joint(s, 2, &locked);
    CHECK_MSG(mr_ik_create(s, 1, &goal, &ik, &bad) == MR_ERR_ZERO, "chain of a fully locked bone");
    goal.chain_count = 99; /* longer than the depth: clamped to the root, like Blender */
    CHECK_MSG(mr_ik_create(s, 1, &goal, &ik, &bad) == MR_OK && mr_ik_chain_root(ik, 0) == 0,
              "chain longer than the depth is clamped");
    CHECK_MSG(mr_ik_create(s, 0, &goal, &ik, &bad) == MR_ERR_ARG, "no goals");
    CHECK_MSG(mr_ik_create(NULL, 1, &goal, &ik, &bad) == MR_ERR_ARG, "NULL skeleton");
    double pose[30], tg[10] = {1, 1, 1, 1, 0, 0, 0, 0, 0, 0};
    rest_pose(3, pose);
    mr_ik_opts o = mr_ik_opts_default();
    tg[1] = NAN;
    CHECK_MSG(mr_ik_solve(ik, tg, pose, &o, NULL, NULL) == MR_ERR_NONFINITE, "NaN target");
    tg[1] = 1.0;
    tg[8] = INFINITY;
    CHECK_MSG(mr_ik_solve(ik, tg, pose, &o, NULL, NULL) == MR_ERR_NONFINITE, "inf pole (unused) target");
    tg[8] = 0.0;
    pose[4] = 2.0;
    CHECK_MSG(mr_ik_solve(ik, tg, pose, &o, NULL, NULL) == MR_ERR_NOT_UNIT, "non-unit pose quaternion");
    pose[4] = 0.0;
    o.method = 99;
    CHECK_MSG(mr_ik_solve(ik, tg, pose, &o, NULL, NULL) == MR_ERR_ARG, "unknown method");
    o = mr_ik_opts_default();
    o.tol = 0.0;
    CHECK_MSG(mr_ik_solve(ik, tg, pose, &o, NULL, NULL) == MR_ERR_ARG, "tol 0");
    o = mr_ik_opts_default();
    o.prefer = MR_IK_PREFER_POSE;
    CHECK_MSG(mr_ik_solve(ik, tg, pose, &o, NULL, NULL) == MR_ERR_ARG, "prefer pose without a pose");
    mr_ik_destroy(ik);
    goal.use_rotation = 1;
    mr_ik_create(s, 1, &goal, &ik, &bad);
    o = mr_ik_opts_default();
    tg[3] = 0.5;
    CHECK_MSG(mr_ik_solve(ik, tg, pose, &o, NULL, NULL) == MR_ERR_NOT_UNIT, "non-unit target rotation");
    double tgs[20], outq[24];
    memcpy(tgs, tg, sizeof(double) * 10);
    memcpy(tgs + 10, tg, sizeof(double) * 10);
    tgs[3] = 1.0;
    size_t bf = 0;
    CHECK_MSG(mr_ik_solve_frames(ik, 2, tgs, 1, pose, outq, NULL, NULL, &o, NULL, &bf) == MR_ERR_NOT_UNIT && bf == 1,
              "solve_frames names the bad frame (%zu)", bf);
    tgs[13] = 1.0;
    CHECK_MSG(mr_ik_solve_frames(ik, 2, tgs, 3, pose, outq, NULL, NULL, &o, NULL, &bf) == MR_ERR_ARG,
              "solve_frames: n_base neither 1 nor n_frames");
    CHECK_MSG(mr_ik_method_from_name("sdls") == MR_IK_SDLS && mr_ik_method_from_name("x") == -1 &&
               mr_ik_method_name(MR_IK_CCD) && !mr_ik_method_name(7),
              "method names");
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
}

int main(void)
{
    test_every_solver_reaches_random_reachable_goals_on_chains();
    test_every_solver_reaches_several_goals_on_a_tree();
    test_limits_never_violated_after_a_solve();
    test_null_space_term_leaves_the_primary_task_alone();
    test_preferred_pose_pulls_the_redundant_dofs();
    test_unreachable_targets_end_pointing_at_the_target();
    test_singular_straight_chain_stays_finite_without_jumps();
    test_newton_methods_converge_at_a_near_singular_target();
    test_batch_equals_the_loop_of_single_solves();
    test_batch_keeps_bones_outside_the_chains_at_each_frames_base();
    test_solves_and_batches_allocate_nothing();
    test_pole_puts_the_root_x_axis_in_the_pole_plane();
    test_pole_and_secondary_task_agree_on_the_chain_plane();
    test_stretch_reaches_beyond_the_rest_length();
    test_stiff_dof_moves_less();
    test_influence_blends_the_target_from_the_start();
    test_point_effector_equals_the_tail_effector();
    test_bad_input_gets_a_status();
    return CHECK_SUMMARY();
}
