/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * bench_fk.c -- issue #3 benchmark 3: FK and Jacobian of the 7-DOF KUKA iiwa 14 chain (iiwa.h),
 * against a textbook reference implementation measured in the same run.
 *
 *   make -C tests/c bench        (-O2, no sanitizers: the flags of the module build)
 *
 * Each figure is the best of RUNS runs of this thread's CPU time (best-of and CPU time, so a busy
 * shared machine shows what the code costs); a run evaluates BATCH random joint vectors (uniform within
 * the URDF limits) cycling through a pool of POOL precomputed poses, so the pose buffer stays in
 * cache and the figure is the cost of the arithmetic, not of memory traffic. Cases:
 *   fk batch     mr_skel_fk_batch over CHUNK poses a call, every pose checked (what Skeleton.fk_batch
 *                runs): the "FK in batch", per evaluation
 *   fk one pose  mr_skel_fk_unchecked, one call per pose (what a solver iteration pays)
 *   jacobian     the 6x7 position + orientation Jacobian of the flange alone, from precomputed FK
 *                (mr_skel_jacobian, which takes its fast path here: revolute joints, unit scales)
 *   jacobian general path   the same with mr_skel_jacobian_general (the path any other rig takes)
 *   fk+jacobian  both together, as one solver iteration
 *
 * The baseline ("reference", ref_* below) is the textbook way, written here without marey: per joint
 * the 4x4 local transform T_i = O_i * R_i, O_i the joint's fixed offset T(xyz) Rz(y) Ry(p) Rx(r)
 * straight from the URDF origin (iiwa.h's tables, each rotation built and multiplied as a matrix)
 * and R_i the joint rotation from the angle by sin/cos and Rodrigues' formula about the joint's axis;
 * then M_i = M_{i-1} * T_i, 4x4 by 4x4 down the chain. Jacobian column j: w_j x (p - o_j), w_j the
 * joint axis in armature space (M_j's 3x3 times the local axis), o_j M_j's origin, p the flange; w_j
 * on the orientation rows. It takes the joint angles (it pays sin/cos per joint, as the textbook
 * does); marey takes the same angles as the basis quaternions (cos t/2, 0, 0, sin t/2) of its pose
 * format, built once outside the timing, as Blender stores them. Each reference case is timed like
 * the marey one, in the same run (interleaved, so both see the same machine load), on the same joint
 * vectors, with its outputs fed into the same checksum. Before timing, reference and marey are
 * compared on every pose of the pool: FK matrices and Jacobians must agree to REF_TOL relative, or
 * the benchmark fails -- the reference doubles as an oracle nobody wrote marey's code with.
 *
 * Every output feeds a checksum that is printed, and the core is a separate translation unit, so
 * nothing can be optimised away (the reference is in this file: its checksum use keeps it).
 */
/* clock_gettime and CLOCK_THREAD_CPUTIME_ID are POSIX, not C11. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "iiwa.h"
#include "skeleton_internal.h" /* mr_skel_jacobian_general, the test hook */

#define POOL 4096
#define BATCH 100000
#define RUNS 25
#define CHUNK 64 /* poses per mr_skel_fk_batch call (POOL is a multiple; CHUNK * 7 * 16 doubles = 57 kB) */

/* Agreement required between marey and the reference: the largest entry difference over the
 * largest |entry| of the reference's output for that pose (all 7 matrices, or the 6x7 Jacobian).
 * Both compute the same products in a different order; after 7 joints the rounding is a few 1e-16
 * of entries of size ~1 (rotation entries, metres), so 1e-12 leaves a margin of ~1000 and still
 * catches any wrong sign, axis, offset or convention (those are errors of order 1). */
#define REF_TOL 1e-12

/* This thread's CPU time: on a machine shared with other jobs, wall time also counts the time the
 * scheduler gives to others; CPU time is what the evaluations cost us. */
static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

/* ---- the reference ---------------------------------------------------------------------------- */

/* Every joint turns about its own z (iiwa.h, from the URDF's <axis xyz="0 0 1"/>). */
static const double REF_AXIS[3] = {0, 0, 1};

static void ref_mul4(const double *a, const double *b, double *out) /* out = a b; out may not alias */
{
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++) {
            double acc = 0;
            for (int k = 0; k < 4; k++) acc += a[4 * i + k] * b[4 * k + j];
            out[4 * i + j] = acc;
        }
}

/* 4x4 rotation about unit axis a by angle t (Rodrigues: R = I + sin t [a]x + (1 - cos t) [a]x^2,
 * written out: R = cos t I + sin t [a]x + (1 - cos t) a a^T). */
static void ref_rot4(const double a[3], double t, double *m)
{
    double c = cos(t), s = sin(t), v = 1 - c;
    double x = a[0], y = a[1], z = a[2];
    double r[16] = {c + x * x * v,     x * y * v - z * s, x * z * v + y * s, 0,
                    y * x * v + z * s, c + y * y * v,     y * z * v - x * s, 0,
                    z * x * v - y * s, z * y * v + x * s, c + z * z * v,     0,
                    0,                 0,                 0,                 1};
    memcpy(m, r, sizeof r);
}

/* The fixed offset of joint i from the URDF origin: T(xyz) Rz(yaw) Ry(pitch) Rx(roll), as matrix
 * products of the three elementary rotations (Rodrigues about the basis axes). */
static void ref_offsets(double off[IIWA_N * 16])
{
    static const double X[3] = {1, 0, 0}, Y[3] = {0, 1, 0}, Z[3] = {0, 0, 1};
    for (int i = 0; i < IIWA_N; i++) {
        double rz[16], ry[16], rx[16], zy[16], zyx[16];
        ref_rot4(Z, IIWA_ORIGIN_RPY[i][2], rz);
        ref_rot4(Y, IIWA_ORIGIN_RPY[i][1], ry);
        ref_rot4(X, IIWA_ORIGIN_RPY[i][0], rx);
        ref_mul4(rz, ry, zy);
        ref_mul4(zy, rx, zyx);
        for (int r = 0; r < 3; r++) zyx[4 * r + 3] = IIWA_ORIGIN_XYZ[i][r];
        memcpy(off + 16 * i, zyx, sizeof zyx);
    }
}

/* FK: the 7 armature-space joint frames M_i = M_{i-1} O_i R_i(t_i) (M_{-1} = I). */
static void ref_fk(const double *off, const double t[IIWA_N], double *mats)
{
    double local[16], rot[16];
    for (int i = 0; i < IIWA_N; i++) {
        ref_rot4(REF_AXIS, t[i], rot);
        ref_mul4(off + 16 * i, rot, local);
        if (i == 0)
            memcpy(mats, local, sizeof local);
        else
            ref_mul4(mats + 16 * (i - 1), local, mats + 16 * i);
    }
}

/* 6x7 Jacobian of the flange point (IIWA_FLANGE_LOCAL on the last frame), row-major: rows 0-2
 * position (w_j x (p - o_j)), rows 3-5 angular velocity (w_j). */
static void ref_jacobian(const double *mats, double *J)
{
    const double *m6 = mats + 16 * IIWA_FLANGE_BONE, *f = IIWA_FLANGE_LOCAL;
    double p[3];
    for (int r = 0; r < 3; r++) p[r] = m6[4 * r] * f[0] + m6[4 * r + 1] * f[1] + m6[4 * r + 2] * f[2] + m6[4 * r + 3];
    for (int j = 0; j < IIWA_N; j++) {
        const double *m = mats + 16 * j;
        double w[3], d[3];
        for (int r = 0; r < 3; r++) {
            w[r] = m[4 * r] * REF_AXIS[0] + m[4 * r + 1] * REF_AXIS[1] + m[4 * r + 2] * REF_AXIS[2];
            d[r] = p[r] - m[4 * r + 3];
        }
        J[0 * IIWA_N + j] = w[1] * d[2] - w[2] * d[1];
        J[1 * IIWA_N + j] = w[2] * d[0] - w[0] * d[2];
        J[2 * IIWA_N + j] = w[0] * d[1] - w[1] * d[0];
        for (int r = 0; r < 3; r++) J[(3 + r) * IIWA_N + j] = w[r];
    }
}

/* max |a - b| / max |b| over n entries (b the reference's, never all zero here: rotation rows). */
static double rel_diff(size_t n, const double *a, const double *b)
{
    double d = 0, scale = 0;
    for (size_t i = 0; i < n; i++) {
        if (fabs(a[i] - b[i]) > d) d = fabs(a[i] - b[i]);
        if (fabs(b[i]) > scale) scale = fabs(b[i]);
    }
    return d / scale;
}

static void print_case(const char *name, double ours, double ref, const char *goal)
{
    printf("%s: marey %.1f ns/eval | reference %.1f ns/eval | ratio %.2f | goal %s\n", name, ours, ref,
           ref / ours, goal);
}

/* One Jacobian case: `jac` (mr_skel_jacobian or its general path) on BATCH poses of the pool with
 * their precomputed FK, then the reference on the same poses; ns per evaluation of each into
 * *t_marey and *t_ref, results fed into *sum so that neither loop can be optimised away. */
typedef size_t (*jacobian_fn)(const mr_skel *, const double *, const double *, size_t,
                              const size_t *, const double *, const unsigned char *, size_t,
                              const size_t *, double *);
static void time_jacobians(jacobian_fn jac, const mr_skel *s, const double *poses,
                           const double *pmats, const double *rmats, double *t_marey,
                           double *t_ref, double *sum)
{
    const size_t eff = IIWA_FLANGE_BONE;
    const unsigned char orient = 1;
    double J[6 * IIWA_N];
    double t0 = now_ns();
    for (int i = 0; i < BATCH; i++) {
        jac(s, poses + (size_t)(i % POOL) * IIWA_N * MR_POSE_STRIDE,
            pmats + (size_t)(i % POOL) * IIWA_N * 16, 1, &eff, IIWA_FLANGE_LOCAL, &orient, IIWA_N,
            NULL, J);
        *sum += J[13];
    }
    double t1 = now_ns();
    for (int i = 0; i < BATCH; i++) {
        ref_jacobian(rmats + (size_t)(i % POOL) * IIWA_N * 16, J);
        *sum += J[13];
    }
    double t2 = now_ns();
    *t_marey = (t1 - t0) / BATCH;
    *t_ref = (t2 - t1) / BATCH;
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
    double off[IIWA_N * 16];
    ref_offsets(off);
    double *angles = malloc(sizeof(double) * POOL * IIWA_N);
    double *poses = malloc(sizeof(double) * POOL * IIWA_N * MR_POSE_STRIDE);
    double *pmats = malloc(sizeof(double) * POOL * IIWA_N * 16);
    double *rmats = malloc(sizeof(double) * POOL * IIWA_N * 16);
    double *bmats = malloc(sizeof(double) * CHUNK * IIWA_N * 16);
    if (!angles || !poses || !pmats || !rmats || !bmats) return 1;
    size_t eff = IIWA_FLANGE_BONE;
    unsigned char orient = 1;
    uint64_t rng = 42;
    double worst_fk = 0, worst_j = 0, worst_g = 0;
    for (int k = 0; k < POOL; k++) {
        double *t = angles + (size_t)k * IIWA_N;
        double *pose = poses + (size_t)k * IIWA_N * MR_POSE_STRIDE;
        double *pm = pmats + (size_t)k * IIWA_N * 16, *rm = rmats + (size_t)k * IIWA_N * 16;
        iiwa_random_angles(&rng, t);
        iiwa_pose_from_angles(t, pose);
        mr_skel_fk_unchecked(s, pose, pm);
        ref_fk(off, t, rm);
        double Jm[6 * IIWA_N], Jr[6 * IIWA_N];
        mr_skel_jacobian(s, pose, pm, 1, &eff, IIWA_FLANGE_LOCAL, &orient, IIWA_N, NULL, Jm);
        ref_jacobian(rm, Jr);
        /* The fast path (taken here: revolute joints, unit scales) must give the general path's
         * columns to rounding (its contract, skeleton.c: within 1e-15 relative). */
        double Jg[6 * IIWA_N];
        mr_skel_jacobian_general(s, pose, pm, 1, &eff, IIWA_FLANGE_LOCAL, &orient, IIWA_N, NULL, Jg);
        double dg = rel_diff(6 * IIWA_N, Jm, Jg);
        if (!(dg <= 1e-15)) {
            printf("bench_fk: mr_skel_jacobian and mr_skel_jacobian_general differ by %g on pose %d\n",
                   dg, k);
            return 1;
        }
        if (!(dg <= worst_g)) worst_g = dg;
        double dfk = rel_diff(IIWA_N * 16, pm, rm), dj = rel_diff(6 * IIWA_N, Jm, Jr);
        if (!(dfk <= worst_fk)) worst_fk = dfk; /* written so that a NaN sticks */
        if (!(dj <= worst_j)) worst_j = dj;
    }
    printf("reference check over %d random poses: max relative difference FK %.3g, Jacobian %.3g (tolerance %g)\n",
           POOL, worst_fk, worst_j, REF_TOL);
    printf("fast path vs general path (mr_skel_jacobian_general): max relative difference %.3g\n", worst_g);
    if (!(worst_fk <= REF_TOL) || !(worst_j <= REF_TOL)) {
        printf("bench_fk: marey and the reference disagree\n");
        return 1;
    }

    double mats[IIWA_N * 16], J[6 * IIWA_N], sum = 0;
    enum { BATCHED, ONE, JAC, JAC_GEN, BOTH, NCASES };
    double best[NCASES], best_ref[NCASES];
    for (int c = 0; c < NCASES; c++) best[c] = best_ref[c] = 1e30;
    for (int run = 0; run < RUNS; run++) {
        double tm[NCASES], tr[NCASES];
        double t0 = now_ns();
        for (int i = 0; i < BATCH / CHUNK; i++) {
            size_t k = (size_t)(i * CHUNK) % POOL;
            if (mr_skel_fk_batch(s, CHUNK, poses + k * IIWA_N * MR_POSE_STRIDE, bmats, NULL, NULL) != MR_OK) {
                printf("bench_fk: mr_skel_fk_batch rejected a valid pose\n");
                return 1;
            }
            sum += bmats[(size_t)(i % CHUNK) * IIWA_N * 16 + 16 * 6 + 3];
        }
        double t1 = now_ns();
        /* The reference's batch: its FK pose after pose into the same CHUNK buffer (it has no
         * checks to fuse, so this is its one-pose loop with marey's batch memory traffic). */
        for (int i = 0; i < BATCH / CHUNK; i++) {
            size_t k = (size_t)(i * CHUNK) % POOL;
            for (int c = 0; c < CHUNK; c++)
                ref_fk(off, angles + (k + (size_t)c) * IIWA_N, bmats + (size_t)c * IIWA_N * 16);
            sum += bmats[(size_t)(i % CHUNK) * IIWA_N * 16 + 16 * 6 + 3];
        }
        double t2 = now_ns();
        tm[BATCHED] = (t1 - t0) / ((BATCH / CHUNK) * CHUNK);
        tr[BATCHED] = (t2 - t1) / ((BATCH / CHUNK) * CHUNK);

        t0 = now_ns();
        for (int i = 0; i < BATCH; i++) {
            mr_skel_fk_unchecked(s, poses + (size_t)(i % POOL) * IIWA_N * MR_POSE_STRIDE, mats);
            sum += mats[16 * 6 + 3];
        }
        t1 = now_ns();
        for (int i = 0; i < BATCH; i++) {
            ref_fk(off, angles + (size_t)(i % POOL) * IIWA_N, mats);
            sum += mats[16 * 6 + 3];
        }
        t2 = now_ns();
        tm[ONE] = (t1 - t0) / BATCH;
        tr[ONE] = (t2 - t1) / BATCH;

        time_jacobians(mr_skel_jacobian, s, poses, pmats, rmats, &tm[JAC], &tr[JAC], &sum);
        /* The general path alone (what mr_skel_jacobian does when its fast path does not apply),
         * against the same reference loop. */
        time_jacobians(mr_skel_jacobian_general, s, poses, pmats, rmats, &tm[JAC_GEN], &tr[JAC_GEN],
                       &sum);

        t0 = now_ns();
        for (int i = 0; i < BATCH; i++) {
            const double *p = poses + (size_t)(i % POOL) * IIWA_N * MR_POSE_STRIDE;
            mr_skel_fk_unchecked(s, p, mats);
            mr_skel_jacobian(s, p, mats, 1, &eff, IIWA_FLANGE_LOCAL, &orient, IIWA_N, NULL, J);
            sum += J[20];
        }
        t1 = now_ns();
        for (int i = 0; i < BATCH; i++) {
            ref_fk(off, angles + (size_t)(i % POOL) * IIWA_N, mats);
            ref_jacobian(mats, J);
            sum += J[20];
        }
        t2 = now_ns();
        tm[BOTH] = (t1 - t0) / BATCH;
        tr[BOTH] = (t2 - t1) / BATCH;

        for (int c = 0; c < NCASES; c++) {
            if (tm[c] < best[c]) best[c] = tm[c];
            if (tr[c] < best_ref[c]) best_ref[c] = tr[c];
        }
    }
    char name[96];
    snprintf(name, sizeof name, "fk iiwa7 batch (mr_skel_fk_batch, %d poses a call, each checked)", CHUNK);
    print_case(name, best[BATCHED], best_ref[BATCHED], "150");
    print_case("fk iiwa7 one pose (mr_skel_fk_unchecked)", best[ONE], best_ref[ONE], "150");
    print_case("jacobian iiwa7 6x7 (from precomputed FK)", best[JAC], best_ref[JAC], "300");
    print_case("jacobian iiwa7 6x7, general path (mr_skel_jacobian_general)", best[JAC_GEN],
               best_ref[JAC_GEN], "300");
    print_case("fk+jacobian iiwa7", best[BOTH], best_ref[BOTH], "450 (150 + 300)");
    printf("(thread CPU time, best of %d runs of %d random joint vectors; ratio = reference / marey; "
           "checksum %.6g)\n", RUNS, BATCH, sum);
    free(angles);
    free(poses);
    free(pmats);
    free(rmats);
    free(bmats);
    mr_skel_destroy(s);
    return 0;
}
