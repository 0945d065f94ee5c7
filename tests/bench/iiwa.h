/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * iiwa.h -- the KUKA LBR iiwa 14 R820 as a marey skeleton of 7 revolute joints, shared by the FK
 * and IK benchmarks (tests/bench/bench_fk.c, bench_ik_core.c) so both measure the same model.
 *
 * Source: iiwa_stack (IFL-CAMP), iiwa_description/urdf/iiwa14.xacro. Each joint's <origin> (xyz,
 * rpy) places joint i's frame in link i-1's frame; every joint turns about its own z; the tool
 * flange sits 0.045 along link 7's z (joint "iiwa_joint_ee"). URDF rpy means R = Rz(y) Ry(p) Rx(r).
 * At zero angles the flange is 1.306 m above the base (0.1575 + 0.2025 + 0.2045 + 0.2155 + 0.1845
 * + 0.2155 + 0.081 + 0.045), which iiwa_check_zero_height() asserts.
 *
 * Mapping: bone i = joint i+1. Its rest matrix (armature space) is the joint frame at zero angles,
 * rest_i = rest_{i-1} * T(xyz_i) * R(rpy_i) (link 0 = armature space); the joint is revolute about
 * the bone's local z. marey bones have their tail along local Y, which a URDF frame does not: the
 * bone lengths here are only the (positive) distances to the next joint, and the effector is the
 * flange point IIWA_FLANGE_LOCAL of bone 6, not a tail. A joint angle t is the basis quaternion
 * (cos t/2, 0, 0, sin t/2).
 *
 *   iiwa_rest(rest)                  7 x 16 rest matrices
 *   iiwa_create(&skel)               the skeleton with its 7 revolute joints and URDF limits
 *   iiwa_pose_from_angles(t, pose)   7 angles -> 7 x MR_POSE_STRIDE pose
 *   iiwa_random_angles(state, t)     uniform within the limits (splitmix64, deterministic)
 */
#ifndef MAREY_BENCH_IIWA_H
#define MAREY_BENCH_IIWA_H

#include <math.h>
#include <stdint.h>
#include <string.h>

#include "skeleton.h"

#define IIWA_N 7
#define IIWA_PI 3.14159265358979323846

static const double IIWA_ORIGIN_XYZ[IIWA_N][3] = {
    {0, 0, 0.1575}, {0, 0, 0.2025}, {0, 0.2045, 0}, {0, 0, 0.2155},
    {0, 0.1845, 0}, {0, 0, 0.2155}, {0, 0.081, 0},
};
static const double IIWA_ORIGIN_RPY[IIWA_N][3] = {
    {0, 0, 0},
    {IIWA_PI / 2, 0, IIWA_PI},
    {IIWA_PI / 2, 0, IIWA_PI},
    {IIWA_PI / 2, 0, 0},
    {-IIWA_PI / 2, IIWA_PI, 0},
    {IIWA_PI / 2, 0, 0},
    {-IIWA_PI / 2, IIWA_PI, 0},
};
static const double IIWA_LIMIT_DEG[IIWA_N] = {170, 120, 170, 120, 170, 120, 175};
static const double IIWA_FLANGE_LOCAL[3] = {0, 0, 0.045}; /* on bone 6 (link 7) */
#define IIWA_FLANGE_BONE 6
/* Bone lengths: distance to the next joint's origin (the flange for the last). */
static const double IIWA_LENGTH[IIWA_N] = {0.2025, 0.2045, 0.2155, 0.1845, 0.2155, 0.081, 0.045};

static void iiwa_mul4(const double *a, const double *b, double *out)
{
    double r[16];
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++)
            r[4 * i + j] = a[4 * i] * b[j] + a[4 * i + 1] * b[4 + j] + a[4 * i + 2] * b[8 + j] +
                           a[4 * i + 3] * b[12 + j];
    memcpy(out, r, sizeof r);
}

static void iiwa_rest(double rest[IIWA_N * 16])
{
    double acc[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    for (int i = 0; i < IIWA_N; i++) {
        double r = IIWA_ORIGIN_RPY[i][0], p = IIWA_ORIGIN_RPY[i][1], y = IIWA_ORIGIN_RPY[i][2];
        double cr = cos(r), sr = sin(r), cp = cos(p), sp = sin(p), cy = cos(y), sy = sin(y);
        /* Rz(y) Ry(p) Rx(r) with the translation xyz. */
        double m[16] = {cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr, IIWA_ORIGIN_XYZ[i][0],
                        sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr, IIWA_ORIGIN_XYZ[i][1],
                        -sp,     cp * sr,                cp * cr,                IIWA_ORIGIN_XYZ[i][2],
                        0,       0,                      0,                      1};
        iiwa_mul4(acc, m, acc);
        memcpy(rest + 16 * i, acc, sizeof acc);
    }
}

/* The skeleton: a chain, every bone FULL-inheriting, revolute about local z with the URDF limits. */
static mr_status iiwa_create(mr_skel **out)
{
    int parents[IIWA_N];
    double rest[IIWA_N * 16];
    for (int i = 0; i < IIWA_N; i++) parents[i] = i - 1;
    iiwa_rest(rest);
    mr_skel_def def = {IIWA_N, parents, rest, IIWA_LENGTH, NULL, NULL};
    mr_status st = mr_skel_create(&def, out, NULL);
    if (st) return st;
    for (int i = 0; i < IIWA_N; i++) {
        mr_joint_def j = mr_joint_def_default();
        j.kind = MR_JOINT_REVOLUTE;
        j.axis[0] = 0;
        j.axis[1] = 0;
        j.axis[2] = 1;
        j.use_limit[0] = 1;
        j.limit_min[0] = -IIWA_LIMIT_DEG[i] * IIWA_PI / 180;
        j.limit_max[0] = IIWA_LIMIT_DEG[i] * IIWA_PI / 180;
        st = mr_skel_set_joint(*out, (size_t)i, &j);
        if (st) {
            mr_skel_destroy(*out);
            *out = NULL;
            return st;
        }
    }
    return MR_OK;
}

static void iiwa_pose_from_angles(const double t[IIWA_N], double pose[IIWA_N * MR_POSE_STRIDE])
{
    for (int i = 0; i < IIWA_N; i++) {
        double *v = pose + MR_POSE_STRIDE * i;
        v[0] = v[1] = v[2] = 0;
        v[3] = cos(0.5 * t[i]);
        v[4] = v[5] = 0;
        v[6] = sin(0.5 * t[i]);
        v[7] = v[8] = v[9] = 1;
    }
}

static double iiwa_unit_rand(uint64_t *state) /* splitmix64 -> [0, 1) */
{
    uint64_t z = (*state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    z ^= z >> 31;
    return (double)(z >> 11) * (1.0 / 9007199254740992.0);
}

static void iiwa_random_angles(uint64_t *state, double t[IIWA_N])
{
    for (int i = 0; i < IIWA_N; i++) {
        double lim = IIWA_LIMIT_DEG[i] * IIWA_PI / 180;
        t[i] = -lim + 2 * lim * iiwa_unit_rand(state);
    }
}

/* The flange height at zero angles must be the published 1.306 m; returns |error|. */
static double iiwa_check_zero_height(const mr_skel *s)
{
    double t[IIWA_N] = {0}, pose[IIWA_N * MR_POSE_STRIDE], mats[IIWA_N * 16], p[3];
    iiwa_pose_from_angles(t, pose);
    mr_skel_fk_unchecked(s, pose, mats);
    mr_skel_point(mats, IIWA_FLANGE_BONE, IIWA_FLANGE_LOCAL, p);
    return fabs(p[0]) + fabs(p[1]) + fabs(p[2] - 1.306);
}

#endif /* MAREY_BENCH_IIWA_H */
