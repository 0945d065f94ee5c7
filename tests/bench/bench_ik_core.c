/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * bench_ik_core.c -- issue #3 benchmarks 1 and 2 for the C IK core (csrc/ik.c).
 *
 *   make -C tests/c bench        (-O2, no sanitizers: the flags of the module build)
 *
 * 1. TRAC-IK's setting: the KUKA LBR iiwa 14 (tests/bench/iiwa.h: 7 revolute joints, URDF link
 *    offsets and limits), random reachable poses (FK of joint vectors uniform within the limits),
 *    position + orientation of the flange, tolerance 1e-5 (metres and radians), seed pose
 *    mid-range (all angles 0, the middle of the symmetric limits). Per solver: solve rate, median
 *    and 95th percentile microseconds per solve (wall clock, one solve at a time). Random restarts
 *    within the limits while not converged, up to a time cap per solve (TRAC-IK's own setting
 *    is a 5 ms timeout): stated on each line. Anchors (TRAC-IK README, same robot class and
 *    tolerance): KDL NR_JL 37.6 % at 3.38 ms, TRAC-IK 99.84 % at 0.31 ms.
 *    A solve counts as solved only if FK of the returned pose is within tolerance (checked here,
 *    independently of the solver's own flag).
 * 2. Character chains of 3, 6, 12, 30 spherical joints (unit bones, straight rest along +Y with a
 *    small zig-zag so the rest pose is not singular), a position goal moving smoothly inside the
 *    reach, each frame warm-started from the previous solution (what solve_frames does):
 *    median microseconds per frame, max final error over the frames, tolerance 1e-6 x chain length.
 *    Anchor: Blender's own IK on a 12-bone chain, ~100 us per frame and 2.7e-3 error (issue #3).
 *    The solve_frames() time for the whole run is printed too (it must match the loop).
 * 3. The iiwa baked over unrelated random 6-D goals with the default options (restarts on) and
 *    with restarts = 0: solved %, time per frame (issue #9 item 4).
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "../c/ik_fixtures.h"
#include "iiwa.h"
#include "ik.h"

#ifndef N_IIWA
#define N_IIWA 10000      /* poses for pinv, dls, sdls */
#endif
#define N_IIWA_SLOW 1000  /* transpose and ccd: first-order, ~100x slower per solve */
#define TIME_CAP 5e-3     /* seconds per solve for restarts (TRAC-IK's default timeout) */
#define FRAMES 1000

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static void bench_iiwa(void)
{
    mr_skel *s = NULL;
    if (iiwa_create(&s) != MR_OK) {
        printf("bench_ik_core: cannot build the iiwa\n");
        return;
    }
    if (iiwa_check_zero_height(s) > 1e-12) {
        printf("bench_ik_core: iiwa flange at zero angles is not at the published 1.306 m\n");
        return;
    }
    mr_ik_goal goal = mr_ik_goal_default();
    goal.bone = IIWA_FLANGE_BONE;
    goal.use_point = 1;
    memcpy(goal.point, IIWA_FLANGE_LOCAL, sizeof goal.point);
    goal.use_rotation = 1;
    mr_ik *ik = NULL;
    if (mr_ik_create(s, 1, &goal, &ik, NULL) != MR_OK) {
        printf("bench_ik_core: cannot build the iiwa IK workspace\n");
        return;
    }
    double *targets = malloc(sizeof(double) * N_IIWA * 10);
    double *times = malloc(sizeof(double) * N_IIWA);
    uint64_t state = 2024;
    for (int k = 0; k < N_IIWA; k++) {
        double t[IIWA_N], pose[IIWA_N * 10], mats[IIWA_N * 16];
        iiwa_random_angles(&state, t);
        iiwa_pose_from_angles(t, pose);
        mr_skel_fk_unchecked(s, pose, mats);
        double *tg = targets + 10 * k;
        mr_skel_point(mats, IIWA_FLANGE_BONE, IIWA_FLANGE_LOCAL, tg);
        mr_mat4_to_quat_unchecked(mats + 16 * IIWA_FLANGE_BONE, tg + 3);
        tg[7] = tg[8] = tg[9] = 0.0;
    }
    printf("1. KUKA iiwa 14, position+orientation, tol 1e-5, seed mid-range, restarts within %g ms "
           "(anchors cited from the TRAC-IK README, not measured here: KDL NR_JL 37.6 %% @ 3.38 ms, "
           "TRAC-IK 99.84 %% @ 0.31 ms; goal >= 99.9 %% @ <= 50 us median)\n",
           TIME_CAP * 1e3);
    for (int method = 0; method < MR_IK_METHOD_COUNT; method++) {
        int n = (method == MR_IK_TRANSPOSE || method == MR_IK_CCD) ? N_IIWA_SLOW : N_IIWA;
        mr_ik_opts o = mr_ik_opts_default();
        o.method = method;
        o.tol = 1e-5;
        /* iterations per attempt: Newton-type 100; sdls converges more slowly far from the
         * solution (its per-direction clamps), 300; first-order methods 1000 */
        o.max_iter = (method == MR_IK_TRANSPOSE || method == MR_IK_CCD) ? 1000
                     : method == MR_IK_SDLS                          ? 300
                                                                     : 100;
        o.restarts = 1000;
        o.time_cap = TIME_CAP;
        int solved = 0;
        long restarts = 0, iters = 0;
        for (int k = 0; k < n; k++) {
            double zero[IIWA_N] = {0}, pose[IIWA_N * 10], mats[IIWA_N * 16], p[3], q[4];
            iiwa_pose_from_angles(zero, pose);
            o.seed = (uint64_t)k;
            mr_ik_result r;
            double t0 = now_s();
            mr_ik_solve(ik, targets + 10 * k, pose, &o, &r, NULL);
            times[k] = now_s() - t0;
            restarts += r.attempts - 1;
            iters += r.iterations;
            mr_skel_fk(s, pose, mats);
            mr_skel_point(mats, IIWA_FLANGE_BONE, IIWA_FLANGE_LOCAL, p);
            mr_mat4_to_quat_unchecked(mats + 16 * IIWA_FLANGE_BONE, q);
            const double *tg = targets + 10 * k;
            double dp = sqrt((p[0] - tg[0]) * (p[0] - tg[0]) + (p[1] - tg[1]) * (p[1] - tg[1]) +
                             (p[2] - tg[2]) * (p[2] - tg[2]));
            double d = fabs(q[0] * tg[3] + q[1] * tg[4] + q[2] * tg[5] + q[3] * tg[6]);
            double ang = 2.0 * acos(d > 1.0 ? 1.0 : d);
            solved += dp <= 1e-5 && ang <= 1e-5;
        }
        qsort(times, (size_t)n, sizeof(double), cmp_double);
        printf("   iiwa14 %-9s %6d poses: solved %6.2f %%  median %8.1f us  p95 %8.1f us  "
               "(max_iter %d, %.1f iterations/solve, restarts within %g ms: mean %.3f; "
               "cited: KDL NR_JL 37.6 %% @ 3380 us, TRAC-IK 99.84 %% @ 310 us)\n",
               mr_ik_method_name(method), n, 100.0 * solved / n, 1e6 * times[n / 2],
               1e6 * times[(size_t)(0.95 * n)], o.max_iter, (double)iters / n, TIME_CAP * 1e3,
               (double)restarts / n);
        fflush(stdout);
    }
    free(targets);
    free(times);
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
}

static void bench_chains(void)
{
    static const size_t sizes[4] = {3, 6, 12, 30};
    printf("2. chains of spherical joints, moving position goal, %d frames warm-started, tol 1e-6 x length "
           "(goal: <= 10 us/frame on 12 joints; Blender's IK on 12 bones: ~100 us/frame, error 2.7e-3)\n",
           FRAMES);
    for (int si = 0; si < 4; si++) {
        size_t n = sizes[si];
        mr_skel *s = fx_chain(n, 0.15); /* unit bones, 0.15 rad zig-zag about X */
        mr_ik_goal goal = mr_ik_goal_default();
        goal.bone = (int)n - 1;
        mr_ik *ik = NULL;
        mr_ik_create(s, 1, &goal, &ik, NULL);
        double L = (double)n;
        double *tg = calloc(FRAMES * 10, sizeof(double));
        for (int k = 0; k < FRAMES; k++) { /* a Lissajous path at 0.5..0.8 of the reach */
            double u = 2.0 * IIWA_PI * k / FRAMES;
            double *t = tg + 10 * k;
            t[0] = 0.3 * L * sin(2 * u);
            t[1] = 0.6 * L + 0.15 * L * cos(u);
            t[2] = 0.3 * L * sin(3 * u);
            t[3] = 1.0;
        }
        double *base = calloc(n * 10, sizeof(double));
        for (size_t b = 0; b < n; b++)
            base[10 * b + 3] = base[10 * b + 7] = base[10 * b + 8] = base[10 * b + 9] = 1.0;
        double *times = malloc(sizeof(double) * FRAMES), *pose = malloc(sizeof(double) * n * 10);
        double *outq = malloc(sizeof(double) * FRAMES * n * 4);
        static const int methods[3] = {MR_IK_PINV, MR_IK_DLS, MR_IK_SDLS};
        for (int mi = 0; mi < 3; mi++) {
            mr_ik_opts o = mr_ik_opts_default();
            o.method = methods[mi];
            o.tol = 1e-6 * L;
            o.max_iter = 100;
            memcpy(pose, base, sizeof(double) * n * 10);
            double maxerr = 0.0, mean = 0.0;
            int conv = 0;
            for (int k = 0; k < FRAMES; k++) {
                mr_ik_result r;
                double t0 = now_s();
                mr_ik_solve(ik, tg + 10 * k, pose, &o, &r, NULL);
                times[k] = now_s() - t0;
                mean += times[k] / FRAMES;
                if (r.pos_err > maxerr)
                    maxerr = r.pos_err;
                conv += r.converged;
            }
            qsort(times, FRAMES, sizeof(double), cmp_double);
            /* best of 3: one timing of a whole batch also catches the other processes sharing
             * this machine, which the per-frame median filters out */
            double tb = INFINITY;
            for (int rep = 0; rep < 3; rep++) {
                double t0 = now_s();
                mr_ik_summary sum;
                mr_ik_solve_frames(ik, FRAMES, tg, 1, base, outq, NULL, NULL, &o, &sum, NULL);
                double dt = now_s() - t0;
                if (dt < tb)
                    tb = dt;
            }
            printf("   chain %2zu joints %-4s: median %6.2f us/frame  p95 %6.2f  mean %6.2f  max error %.2e "
                   "(%.1e x length)  converged %4d/%d  solve_frames mean %6.2f us/frame "
                   "(cited from issue #3: Blender 12 bones ~100 us, 2.7e-3; measured by bench_ik.py)\n",
                   n, mr_ik_method_name(methods[mi]), 1e6 * times[FRAMES / 2],
                   1e6 * times[(size_t)(0.95 * FRAMES)], 1e6 * mean, maxerr, maxerr / L, conv, FRAMES,
                   1e6 * tb / FRAMES);
            fflush(stdout);
        }
        free(tg), free(base), free(times), free(pose), free(outq);
        mr_ik_destroy(ik);
        mr_skel_destroy(s);
    }
}

/* 3. Issue #9 item 4: the iiwa baked over FRAMES_RANDOM frames of unrelated random reachable 6-D
 * goals with mr_solve_frames and the default options (each frame warm-started from the previous
 * one's answer, which is no help here: the restarts are what solves), against the same with
 * restarts = 0. Solved = FK of the answer within tol (checked here). */
#define FRAMES_RANDOM 2000
static void bench_iiwa_random_frames(void)
{
    mr_skel *s = NULL;
    if (iiwa_create(&s) != MR_OK)
        return;
    mr_ik_goal goal = mr_ik_goal_default();
    goal.bone = IIWA_FLANGE_BONE;
    goal.use_point = 1;
    memcpy(goal.point, IIWA_FLANGE_LOCAL, sizeof goal.point);
    goal.use_rotation = 1;
    mr_ik *ik = NULL;
    if (mr_ik_create(s, 1, &goal, &ik, NULL) != MR_OK)
        return;
    double *tg = calloc(FRAMES_RANDOM * 10, sizeof(double));
    double *outq = malloc(sizeof(double) * FRAMES_RANDOM * IIWA_N * 4);
    double *outp = malloc(sizeof(double) * FRAMES_RANDOM * IIWA_N * 10);
    double *stats = malloc(sizeof(double) * FRAMES_RANDOM * MR_IK_STATS_STRIDE);
    double *times = malloc(sizeof(double) * FRAMES_RANDOM);
    uint64_t state = 20261222;
    for (int k = 0; k < FRAMES_RANDOM; k++) {
        double t[IIWA_N], pose[IIWA_N * 10], mats[IIWA_N * 16];
        iiwa_random_angles(&state, t);
        iiwa_pose_from_angles(t, pose);
        mr_skel_fk_unchecked(s, pose, mats);
        mr_skel_point(mats, IIWA_FLANGE_BONE, IIWA_FLANGE_LOCAL, tg + 10 * k);
        mr_mat4_to_quat_unchecked(mats + 16 * IIWA_FLANGE_BONE, tg + 10 * k + 3);
    }
    double zero[IIWA_N] = {0}, base[IIWA_N * 10];
    iiwa_pose_from_angles(zero, base);
    printf("3. KUKA iiwa 14 baked (solve_frames) over %d unrelated random 6-D goals, default options "
           "(issue #9: >= 99.9 %% with the defaults; the add-on solved 77 %% without restarts)\n", FRAMES_RANDOM);
    for (int variant = 0; variant < 2; variant++) {
        mr_ik_opts o = mr_ik_opts_default();
        if (variant)
            o.restarts = 0;
        double t0 = now_s();
        mr_ik_solve_frames(ik, FRAMES_RANDOM, tg, 1, base, outq, outp, stats, &o, NULL, NULL);
        double dt = now_s() - t0;
        int solved = 0;
        double attempts = 0.0;
        for (int k = 0; k < FRAMES_RANDOM; k++) {
            double mats[IIWA_N * 16], p[3], q[4];
            mr_skel_fk(s, outp + (size_t)k * IIWA_N * 10, mats);
            mr_skel_point(mats, IIWA_FLANGE_BONE, IIWA_FLANGE_LOCAL, p);
            mr_mat4_to_quat_unchecked(mats + 16 * IIWA_FLANGE_BONE, q);
            const double *g = tg + 10 * k;
            double dp = sqrt((p[0] - g[0]) * (p[0] - g[0]) + (p[1] - g[1]) * (p[1] - g[1]) + (p[2] - g[2]) * (p[2] - g[2]));
            double d = fabs(q[0] * g[3] + q[1] * g[4] + q[2] * g[5] + q[3] * g[6]);
            solved += dp <= o.tol && 2.0 * acos(d > 1.0 ? 1.0 : d) <= o.tol;
            times[k] = stats[k * MR_IK_STATS_STRIDE + 4];
            attempts += stats[k * MR_IK_STATS_STRIDE + 1];
        }
        qsort(times, FRAMES_RANDOM, sizeof(double), cmp_double);
        printf("   iiwa14 random frames %-4s restarts %2d: solved %6.2f %%  mean %7.1f us/frame  median %7.1f  "
               "p95 %7.1f  max %8.1f  (%.1f iterations/frame)\n",
               mr_ik_method_name(o.method), o.restarts, 100.0 * solved / FRAMES_RANDOM, 1e6 * dt / FRAMES_RANDOM,
               1e6 * times[FRAMES_RANDOM / 2], 1e6 * times[(size_t)(0.95 * FRAMES_RANDOM)],
               1e6 * times[FRAMES_RANDOM - 1], attempts / FRAMES_RANDOM);
        fflush(stdout);
    }
    free(tg), free(outq), free(outp), free(stats), free(times);
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
}

int main(void)
{
    double t0 = now_s();
    bench_iiwa();
    bench_chains();
    bench_iiwa_random_frames();
    printf("bench_ik_core: %.1f s\n", now_s() - t0);
    return 0;
}
