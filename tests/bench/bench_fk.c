/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * bench_fk.c -- issue #3 benchmark 3: FK and Jacobian of the 7-DOF KUKA iiwa 14 chain (iiwa.h).
 *
 *   make -C tests/c bench        (-O2, no sanitizers: the flags of the module build)
 *
 * Each figure is the best of RUNS runs of this thread's CPU time (best-of and CPU time, so a busy
 * shared machine shows what the code costs); a run evaluates BATCH random joint vectors (uniform within
 * the URDF limits) cycling through a pool of POOL precomputed poses, so the pose buffer stays in
 * cache and the figure is the cost of the arithmetic, not of memory traffic. Lines:
 *   fk batch     mr_skel_fk_batch over CHUNK poses a call, every pose checked (what Skeleton.fk_batch
 *                runs): the "FK in batch", per evaluation
 *   fk one pose  mr_skel_fk_unchecked, one call per pose (what a solver iteration pays)
 *   jacobian     the 6x7 position + orientation Jacobian of the flange alone, from precomputed FK
 *   fk+jacobian  both together, as one solver iteration
 * Every output feeds a checksum that is printed, and the core is a separate translation unit, so
 * nothing can be optimised away.
 */
/* clock_gettime and CLOCK_THREAD_CPUTIME_ID are POSIX, not C11. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "iiwa.h"

#define POOL 4096
#define BATCH 100000
#define RUNS 25
#define CHUNK 64 /* poses per mr_skel_fk_batch call (POOL is a multiple; CHUNK * 7 * 16 doubles = 57 kB) */

/* This thread's CPU time: on a machine shared with other jobs, wall time also counts the time the
 * scheduler gives to others; CPU time is what the evaluations cost us. */
static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

int main(void)
{
    mr_skel *s = NULL;
    if (iiwa_create(&s) != MR_OK) {
        printf("bench_fk: cannot build the iiwa skeleton\n");
        return 1;
    }
    double herr = iiwa_check_zero_height(s);
    if (herr > 1e-12) {
        printf("bench_fk: iiwa flange at zero angles is off the published 1.306 m by %g\n", herr);
        return 1;
    }
    double *poses = malloc(sizeof(double) * POOL * IIWA_N * MR_POSE_STRIDE);
    double *pmats = malloc(sizeof(double) * POOL * IIWA_N * 16);
    if (!poses || !pmats) return 1;
    uint64_t rng = 42;
    for (int k = 0; k < POOL; k++) {
        double t[IIWA_N];
        iiwa_random_angles(&rng, t);
        iiwa_pose_from_angles(t, poses + (size_t)k * IIWA_N * MR_POSE_STRIDE);
        mr_skel_fk_unchecked(s, poses + (size_t)k * IIWA_N * MR_POSE_STRIDE, pmats + (size_t)k * IIWA_N * 16);
    }
    double mats[IIWA_N * 16], J[6 * IIWA_N], sum = 0;
    double *bmats = malloc(sizeof(double) * CHUNK * IIWA_N * 16);
    if (!bmats) return 1;
    size_t eff = IIWA_FLANGE_BONE;
    unsigned char orient = 1;
    double best_batch = 1e30, best_fk = 1e30, best_j = 1e30, best_both = 1e30;
    for (int run = 0; run < RUNS; run++) {
        double tb = now_ns();
        for (int i = 0; i < BATCH / CHUNK; i++) {
            size_t k = (size_t)(i * CHUNK) % POOL;
            if (mr_skel_fk_batch(s, CHUNK, poses + k * IIWA_N * MR_POSE_STRIDE, bmats, NULL, NULL) != MR_OK) {
                printf("bench_fk: mr_skel_fk_batch rejected a valid pose\n");
                return 1;
            }
            sum += bmats[(size_t)(i % CHUNK) * IIWA_N * 16 + 16 * 6 + 3];
        }
        double batch = (now_ns() - tb) / ((BATCH / CHUNK) * CHUNK);
        if (batch < best_batch) best_batch = batch;
        double t0 = now_ns();
        for (int i = 0; i < BATCH; i++) {
            mr_skel_fk_unchecked(s, poses + (size_t)(i % POOL) * IIWA_N * MR_POSE_STRIDE, mats);
            sum += mats[16 * 6 + 3];
        }
        double t1 = now_ns();
        for (int i = 0; i < BATCH; i++) {
            mr_skel_jacobian(s, poses + (size_t)(i % POOL) * IIWA_N * MR_POSE_STRIDE,
                             pmats + (size_t)(i % POOL) * IIWA_N * 16, 1, &eff, IIWA_FLANGE_LOCAL,
                             &orient, IIWA_N, NULL, J);
            sum += J[13];
        }
        double t2 = now_ns();
        for (int i = 0; i < BATCH; i++) {
            const double *p = poses + (size_t)(i % POOL) * IIWA_N * MR_POSE_STRIDE;
            mr_skel_fk_unchecked(s, p, mats);
            mr_skel_jacobian(s, p, mats, 1, &eff, IIWA_FLANGE_LOCAL, &orient, IIWA_N, NULL, J);
            sum += J[20];
        }
        double t3 = now_ns();
        double fk = (t1 - t0) / BATCH, jac = (t2 - t1) / BATCH, both = (t3 - t2) / BATCH;
        if (fk < best_fk) best_fk = fk;
        if (jac < best_j) best_j = jac;
        if (both < best_both) best_both = both;
    }
    printf("fk iiwa7 batch (mr_skel_fk_batch, %d poses a call, each checked): %.1f ns/eval (goal 150)\n",
           CHUNK, best_batch);
    printf("fk iiwa7 one pose (mr_skel_fk_unchecked): %.1f ns/eval (goal 150)\n", best_fk);
    printf("jacobian iiwa7 6x7: %.1f ns/eval (goal 300)\n", best_j);
    printf("fk+jacobian iiwa7: %.1f ns/eval (thread CPU time, best of %d runs of %d random joint vectors; checksum %.6g)\n",
           best_both, RUNS, BATCH, sum);
    free(poses);
    free(pmats);
    free(bmats);
    mr_skel_destroy(s);
    return 0;
}
