/* SPDX-License-Identifier: GPL-3.0-or-later */
/* test_ik.c -- the IK solvers of csrc/ik.c on chains and trees: reachability, hard cases
 * (unreachable, singular), batches against the loop of single solves, no allocation per solve,
 * validation. Limits and the null space are test_ik_limits.c; poles, stretch, stiffness,
 * influence and point effectors test_ik_goals.c; the shared helpers ik_oracle.h. */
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
#include "ik_internal.h"
#include "rotation.h"
#include "skeleton.h"
#include "ik_oracle.h"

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
        o.restarts = 0; /* one iteration of one attempt (a restart would start elsewhere) */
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
    test_unreachable_targets_end_pointing_at_the_target();
    test_singular_straight_chain_stays_finite_without_jumps();
    test_newton_methods_converge_at_a_near_singular_target();
    test_batch_equals_the_loop_of_single_solves();
    test_batch_keeps_bones_outside_the_chains_at_each_frames_base();
    test_solves_and_batches_allocate_nothing();
    test_bad_input_gets_a_status();
    return CHECK_SUMMARY();
}
