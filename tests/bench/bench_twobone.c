/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * bench_twobone.c -- the two-bone closed form (csrc/ik_twobone.c) against the iterative solver
 * (mr_ik_solve, pinv) on the same limb: nanoseconds per solve, and the worst tip error of each.
 *
 * Build and run (-O2 without sanitizers, the module's flags): make -C tests/c bench_twobone
 *
 * Three parts. (1) mr_twobone_solve alone. (2) mr_ik_solve with analytic off (the iterative pinv).
 * (3) Per frame through mr_ik_solve_frames, the way a bake calls the core: N frames of the same
 * targets and poles, one base pose (the rest), the workspace's closed form (analytic on, what a
 * two-bone goal gets by default) against pinv (analytic off), same options otherwise, one line
 * each, both from this run. The frames' timing is the stats column (each frame's own time).
 *
 * The limb: a Rigify-style arm (bone 1 along +Y, bone 2 bent 0.6 rad about X, lengths 0.3 and
 * 0.27), the middle joint a hinge about X, a pole with pole_angle -90 degrees. N random reachable
 * targets (5 % margin inside the annulus) and poles. pinv: each solve from the rest pose (what
 * Blender does every frame), tolerance 1e-9 of the chain, at most 100 iterations, the core's own
 * pole. Timing: CLOCK_MONOTONIC around the whole loop, divided by N (one thread).
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "ik.h"
#include "ik_twobone.h"
#include "rotation.h"
#include "skeleton.h"
#include "../c/twobone_fixtures.h"

#define N 20000

static uint64_t state = 12345;

static double rnd(void)
{
    uint64_t z = (state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    z ^= z >> 31;
    return (double)(z >> 11) * (1.0 / 9007199254740992.0);
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void rand_dir(double v[3])
{
    double n;
    do {
        for (int k = 0; k < 3; k++)
            v[k] = 2.0 * rnd() - 1.0;
        n = mr_vec3_norm(v);
    } while (n < 0.1 || n > 1.0);
    for (int k = 0; k < 3; k++)
        v[k] /= n;
}

static double targets[N][3], poles[N][3];

int main(void)
{
    const double l1 = 0.3, l2 = 0.27, bend0 = 0.6, L = l1 + l2;
    for (int i = 0; i < N; i++) {
        double u[3], w[3];
        rand_dir(u);
        double d = fabs(l1 - l2) + 0.05 * L + rnd() * (0.9 * L - fabs(l1 - l2));
        for (int k = 0; k < 3; k++)
            targets[i][k] = d * u[k];
        do
            rand_dir(w);
        while (fabs(mr_vec3_dot(w, u)) > 0.8);
        for (int k = 0; k < 3; k++)
            poles[i][k] = 0.5 * w[k];
    }

    /* closed form */
    mr_twobone c = tb_limb(l1, l2, bend0);
    mr_twobone_goal g;
    memset(&g, 0, sizeof g);
    g.use_pole = 1;
    g.pole_angle = -1.5707963267948966;
    double worst_cf = 0.0, sink = 0.0;
    double t0 = now_s();
    for (int i = 0; i < N; i++) {
        memcpy(g.target, targets[i], sizeof g.target);
        memcpy(g.pole, poles[i], sizeof g.pole);
        mr_twobone_result r;
        if (mr_twobone_solve(&c, &g, &r) != MR_OK)
            return 1;
        double e[3] = {r.tip[0] - targets[i][0], r.tip[1] - targets[i][1], r.tip[2] - targets[i][2]};
        worst_cf = fmax(worst_cf, mr_vec3_norm(e));
        sink += r.q1[0];
    }
    double t_cf = (now_s() - t0) / N;

    /* pinv */
    mr_skel *s = tb_limb_skel(l1, l2, bend0);
    if (!s)
        return 1;
    mr_ik_goal goal = mr_ik_goal_default();
    goal.bone = 1;
    goal.chain_count = 2;
    goal.use_pole = 1;
    goal.pole_angle = g.pole_angle;
    mr_ik *ik = NULL;
    if (mr_ik_create(s, 1, &goal, &ik, NULL) != MR_OK)
        return 1;
    mr_ik_opts o = mr_ik_opts_default();
    o.method = MR_IK_PINV;
    o.tol = 1e-9 * L;
    o.max_iter = 100;
    o.analytic = 0; /* the iterative solver (the default would take the closed form) */
    int converged = 0;
    double worst_pinv = 0.0, iters = 0.0;
    t0 = now_s();
    for (int i = 0; i < N; i++) {
        double tg[10] = {0}, pose[20] = {0};
        memcpy(tg, targets[i], 3 * sizeof(double));
        tg[3] = 1.0;
        memcpy(tg + 7, poles[i], 3 * sizeof(double));
        for (int b = 0; b < 2; b++)
            pose[10 * b + 3] = 1.0, pose[10 * b + 7] = pose[10 * b + 8] = pose[10 * b + 9] = 1.0;
        mr_ik_result r;
        if (mr_ik_solve(ik, tg, pose, &o, &r, NULL) != MR_OK)
            return 1;
        converged += r.converged;
        iters += r.iterations;
        worst_pinv = fmax(worst_pinv, r.pos_err);
    }
    double t_pinv = (now_s() - t0) / N;
    printf("two-bone limb, %d random reachable targets with a pole:\n", N);
    printf("  closed form   %8.0f ns/solve  worst tip error %.2g of the chain\n", 1e9 * t_cf, worst_cf / L);
    printf("  pinv (core)   %8.0f ns/solve  worst tip error %.2g of the chain, converged %d/%d, "
           "mean %.1f iterations  (%.0fx the closed form)\n",
           1e9 * t_pinv, worst_pinv / L, converged, N, iters / N, t_pinv / t_cf);

    /* (3) per frame through solve_frames: analytic on vs off */
    static double tgs[N * 10], quats[N * 8], stats[N * MR_IK_STATS_STRIDE];
    for (int i = 0; i < N; i++) {
        memset(tgs + 10 * i, 0, 10 * sizeof(double));
        memcpy(tgs + 10 * i, targets[i], 3 * sizeof(double));
        tgs[10 * i + 3] = 1.0;
        memcpy(tgs + 10 * i + 7, poles[i], 3 * sizeof(double));
    }
    double base[20] = {0};
    for (int b = 0; b < 2; b++)
        base[10 * b + 3] = 1.0, base[10 * b + 7] = base[10 * b + 8] = base[10 * b + 9] = 1.0;
    printf("twobone analytic vs pinv, %d frames (mr_ik_solve_frames, one rest base, pole):\n", N);
    for (int an = 1; an >= 0; an--) {
        o.analytic = an;
        mr_ik_summary sum;
        t0 = now_s();
        if (mr_ik_solve_frames(ik, N, tgs, 1, base, quats, NULL, stats, &o, &sum, NULL) != MR_OK)
            return 1;
        double wall = (now_s() - t0) / N;
        printf("  %-9s %8.0f ns/frame  worst tip error %.2g of the chain, converged %zu/%d, mean %.1f "
               "iterations\n", an ? "analytic" : "pinv", 1e9 * wall, sum.max_pos_err / L, sum.converged, N,
               sum.mean_iterations);
    }
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
    return sink == 12345.678; /* keep the closed-form loop from being optimized away */
}
