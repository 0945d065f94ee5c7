/* SPDX-License-Identifier: GPL-3.0-or-later */
/* ik_oracle.h -- what the IK test programs (test_ik.c, test_ik_limits.c, test_ik_goals.c) share:
 * deterministic random numbers and poses, chains and trees built with csrc/skeleton.c, and the
 * judge of a solve: FK of its answer (not the solver's own report). Reachable goals are made by FK
 * of a random pose, so an exact solution exists. Test-only; static inline so a program that uses
 * only some helpers compiles warning-free. */
#ifndef MAREY_TESTS_IK_ORACLE_H
#define MAREY_TESTS_IK_ORACLE_H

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
static inline double urand(void) /* [0, 1) */
{
    uint64_t z = (rng += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    z ^= z >> 31;
    return (double)(z >> 11) * (1.0 / 9007199254740992.0);
}
static inline double srand1(void) { return 2.0 * urand() - 1.0; }

static inline void random_quat(double q[4], double amp)
{
    double v[3] = {srand1() * amp, srand1() * amp, srand1() * amp};
    mr_rotvec_to_quat_unchecked(v, q);
}

/* A skeleton of n bones with parents[], random lengths in [0.5, 1.5] and random rest
 * orientations; a child's head sits at its parent's tail (connected). All joints spherical. */
static inline mr_skel *build(size_t n, const int *parents, double *lengths_out)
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

static inline mr_skel *build_chain(size_t n, double *lengths)
{
    int parents[MAXB];
    for (size_t i = 0; i < n; i++)
        parents[i] = (int)i - 1;
    return build(n, parents, lengths);
}

static inline void rest_pose(size_t n, double *pose)
{
    for (size_t b = 0; b < n; b++) {
        double *p = pose + 10 * b;
        memset(p, 0, 10 * sizeof(double));
        p[3] = 1.0, p[7] = p[8] = p[9] = 1.0;
    }
}

static inline void random_pose(size_t n, double *pose, double amp)
{
    rest_pose(n, pose);
    for (size_t b = 0; b < n; b++)
        random_quat(pose + 10 * b + 3, amp);
}

static inline void tail_of(const mr_skel *s, const double *pose, size_t bone, double out[3])
{
    static double mats[MAXB * 16];
    mr_skel_fk(s, pose, mats);
    double loc[3] = {0, mr_skel_length(s, bone), 0};
    mr_skel_point(mats, bone, loc, out);
}

static inline void bone_quat(const mr_skel *s, const double *pose, size_t bone, double q[4])
{
    static double mats[MAXB * 16];
    mr_skel_fk(s, pose, mats);
    mr_mat4_to_quat_unchecked(mats + 16 * bone, q);
}

/* The angle between two unit quaternions' rotations (rotation.h's mr_quat_angle). */
static inline double quat_angle(const double a[4], const double b[4])
{
    double angle = NAN;
    CHECK_STATUS(mr_quat_angle(a, b, &angle), MR_OK);
    return angle;
}

static inline double dist3(const double a[3], const double b[3])
{
    return sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                (a[2] - b[2]) * (a[2] - b[2]));
}

static inline int pose_finite(size_t n, const double *pose)
{
    for (size_t i = 0; i < 10 * n; i++)
        if (!isfinite(pose[i]))
            return 0;
    return 1;
}

/* The IK workspace of one default goal (position of `bone`'s tail, the chain to the root), the
 * goal itself in *goal; NULL if mr_ik_create fails. */
static inline mr_ik *ik_for_tip(const mr_skel *s, int bone, mr_ik_goal *goal)
{
    *goal = mr_ik_goal_default();
    goal->bone = bone;
    mr_ik *ik = NULL;
    mr_ik_create(s, 1, goal, &ik, NULL);
    return ik;
}

/* Targets for goals from FK of `pose`: tail (or head) position and orientation of each goal bone. */
static inline void targets_from_pose(const mr_skel *s, const double *pose, size_t G, const mr_ik_goal *goals,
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
static inline int reached(const mr_skel *s, const double *pose, size_t G, const mr_ik_goal *goals,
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

/* A Rigify-like limb of n (2 or 3) bones of lengths len[], bone 0 at the origin along +Y, each
 * next bone bent by `bend` about X (the rest bend the IK needs to know which way to fold). Joint 0
 * spherical; the others spherical (hinge == 0) or hinges about X (hinge == 1, Rigify's forearm and
 * shin: lock_ik_y + lock_ik_z). Every bone has ik_stretch `stretch` (0: none). NULL on failure. */
static inline mr_skel *limb_skel(size_t n, const double *len, double bend, int hinge, double stretch)
{
    double rest[3 * 16], head[3] = {0, 0, 0}, ang = 0.0;
    int parents[3] = {-1, 0, 1};
    unsigned flags[3] = {0, MR_BONE_CONNECTED, MR_BONE_CONNECTED};
    for (size_t i = 0; i < n; i++) {
        double *M = rest + 16 * i;
        memset(M, 0, 16 * sizeof(double));
        ang += i ? bend : 0.0;
        double c = cos(ang), sn = sin(ang);
        M[0] = 1.0, M[5] = c, M[6] = -sn, M[9] = sn, M[10] = c, M[15] = 1.0;
        M[3] = head[0], M[7] = head[1], M[11] = head[2];
        head[1] += c * len[i], head[2] += sn * len[i];
    }
    mr_skel_def def = {n, parents, rest, len, flags, NULL};
    mr_skel *s = NULL;
    if (mr_skel_create(&def, &s, NULL) != MR_OK)
        return NULL;
    for (size_t i = 0; i < n; i++) {
        mr_joint_def j = mr_joint_def_default();
        j.kind = (hinge && i > 0) ? MR_JOINT_REVOLUTE : MR_JOINT_SPHERICAL;
        j.axis[0] = 1.0, j.axis[1] = j.axis[2] = 0.0;
        j.stretch = stretch;
        if (mr_skel_set_joint(s, i, &j) != MR_OK) {
            mr_skel_destroy(s);
            return NULL;
        }
    }
    return s;
}

/* random unit vector */
static inline void random_dir(double d[3])
{
    double n;
    do {
        d[0] = srand1(), d[1] = srand1(), d[2] = srand1();
        n = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    } while (n < 0.1 || n > 1.0);
    d[0] /= n, d[1] /= n, d[2] /= n;
}

#endif /* MAREY_TESTS_IK_ORACLE_H */
