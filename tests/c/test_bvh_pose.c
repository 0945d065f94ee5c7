/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * test_bvh_pose.c -- mr_bvh_basis (csrc/bvh_pose.c): BVH motion -> pose-bone bases.
 *
 * The oracle is the Euler matrix code of rotation.c (mr_euler_to_mat3, a different path from the
 * quaternion products of bvh_pose.c): three rotation channels in file order A B C mean the matrix
 * R_A R_B R_C, which is mathutils' order "CBA" with the angles stored by axis. The basis must be
 * rest^-1 R rest as a matrix (mr_quat_to_mat3 of the result against the matrix product), the
 * location rest^-1 (scale (position - offset)); sign-continuous in time; every error leaves out
 * untouched and names the bad frame or joint.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "bvh.h"
#include "check.h"
#include "mr_math.h"
#include "rotation.h"

/* float64 rounding of a few products, sines of degree angles */
#define TOL 1e-12

static uint64_t rng = 0x2545F4914F6CDD1Dull;
static double urand(double lo, double hi)
{
    rng ^= rng >> 12;
    rng ^= rng << 25;
    rng ^= rng >> 27;
    return lo + (hi - lo) * (double)((rng * 2685821657736338717ull) >> 11) / 9007199254740992.0;
}

static void random_unit_quat(double q[4])
{
    double n;
    do {
        for (int i = 0; i < 4; i++)
            q[i] = urand(-1, 1);
        n = mr_quat_norm(q);
    } while (n < 0.1);
    for (int i = 0; i < 4; i++)
        q[i] /= n;
}

/* Each of the six Tait-Bryan file orders of three rotation channels (kinds 3..5), after three
 * position channels, at two joints, random rests, offsets and motion. */
static void test_matches_euler_matrices(void)
{
    static const char *const orders[6] = {"XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"};
    for (int o = 0; o < 6; o++) {
        const char *file = orders[o];
        char reversed[4] = {file[2], file[1], file[0], 0};
        mr_euler_order order;
        CHECK_STATUS(mr_euler_order_parse(reversed, &order), MR_OK);
        enum { J = 2, F = 5, W = 12 };
        int start[J + 1] = {0, 6, 12};
        unsigned char kinds[W];
        for (int j = 0; j < J; j++) {
            kinds[6 * j + 0] = MR_BVH_ZPOSITION; /* positions in a scrambled order too */
            kinds[6 * j + 1] = MR_BVH_XPOSITION;
            kinds[6 * j + 2] = MR_BVH_YPOSITION;
            for (int c = 0; c < 3; c++)
                kinds[6 * j + 3 + c] = (unsigned char)(MR_BVH_XROTATION + (file[c] - 'X'));
        }
        double offsets[3 * J], rest[4 * J], motion[F * W], out[F * J * 10];
        for (int i = 0; i < 3 * J; i++)
            offsets[i] = urand(-10, 10);
        for (int j = 0; j < J; j++)
            random_unit_quat(rest + 4 * j);
        for (int i = 0; i < F * W; i++)
            motion[i] = urand(-200, 200);
        double scale = urand(0.1, 3);
        CHECK_STATUS(mr_bvh_basis(J, start, kinds, offsets, rest, scale, F, motion, out, NULL), MR_OK);
        for (int f = 0; f < F; f++) {
            for (int j = 0; j < J; j++) {
                const double *row = motion + f * W + 6 * j;
                double by_axis[3]; /* stored by axis, radians */
                for (int c = 0; c < 3; c++)
                    by_axis[file[c] - 'X'] = row[3 + c] * MR_PI / 180.0;
                double r[9], q[9], qi[9], t[9], want[9], got[9];
                CHECK_STATUS(mr_euler_to_mat3(by_axis, order, r), MR_OK);
                CHECK_STATUS(mr_quat_to_mat3(rest + 4 * j, q), MR_OK);
                mr_mat3_transpose(q, qi);
                mr_mat3_mul(qi, r, t);
                mr_mat3_mul(t, q, want);
                const double *b = out + (f * J + j) * 10;
                CHECK_STATUS(mr_quat_to_mat3(b + 3, got), MR_OK);
                double err = 0;
                for (int i = 0; i < 9; i++)
                    err = fmax(err, fabs(got[i] - want[i]));
                CHECK_MSG(err < TOL, "order %s frame %d joint %d: rotation off by %g", file, f, j, err);
                /* position channels Z X Y: the file's values, minus the offset, scaled, in the
                 * bone's frame */
                double pos[3] = {row[1], row[2], row[0]}, d[3], loc[3];
                for (int k = 0; k < 3; k++)
                    d[k] = scale * (pos[k] - offsets[3 * j + k]);
                mr_mat3_mul_vec3(qi, d, loc);
                for (int k = 0; k < 3; k++)
                    CHECK_NEAR(b[k], loc[k], 1e-9);
                CHECK(b[7] == 1.0 && b[8] == 1.0 && b[9] == 1.0);
            }
        }
    }
}

/* Partial and empty channel sets: one rotation channel is a rotation about that axis; no
 * channel at all is the identity at rest location. */
static void test_partial_channels(void)
{
    int start[3] = {0, 1, 1};
    unsigned char kinds[1] = {MR_BVH_YROTATION};
    double offsets[6] = {1, 2, 3, 4, 5, 6}, rest[8] = {1, 0, 0, 0, 1, 0, 0, 0};
    double motion[1] = {60.0}, out[20];
    CHECK_STATUS(mr_bvh_basis(2, start, kinds, offsets, rest, 1.0, 1, motion, out, NULL), MR_OK);
    CHECK_NEAR(out[3], cos(MR_PI / 6), TOL);
    CHECK_NEAR(out[5], sin(MR_PI / 6), TOL);
    CHECK(out[4] == 0.0 && out[6] == 0.0 && out[0] == 0.0 && out[1] == 0.0 && out[2] == 0.0);
    const double identity[10] = {0, 0, 0, 1, 0, 0, 0, 1, 1, 1};
    CHECK(memcmp(out + 10, identity, sizeof identity) == 0);
}

/* A Z rotation turning by 10 degrees a frame through two full turns: every frame's quaternion
 * on the previous one's side (dot > 0), though the plain conversion would flip at 360 degrees. */
static void test_sign_continuity(void)
{
    enum { F = 73 };
    int start[2] = {0, 1};
    unsigned char kinds[1] = {MR_BVH_ZROTATION};
    double offsets[3] = {0, 0, 0}, rest[4] = {0.5, 0.5, 0.5, 0.5}, motion[F], out[F * 10];
    for (int f = 0; f < F; f++)
        motion[f] = 10.0 * f;
    CHECK_STATUS(mr_bvh_basis(1, start, kinds, offsets, rest, 1.0, F, motion, out, NULL), MR_OK);
    int flips = 0;
    for (int f = 1; f < F; f++)
        flips += mr_quat_dot(out + 10 * f + 3, out + 10 * (f - 1) + 3) <= 0.0;
    CHECK_MSG(flips == 0, "%d sign flips", flips);
    /* 720 degrees later the quaternion is back where it started (q, not -q: continuous) */
    CHECK(check_quat_diff(out + 10 * (F - 1) + 3, out + 3) < 1e-12);
}

static void test_errors_leave_out_untouched(void)
{
    int start[2] = {0, 1};
    unsigned char kinds[1] = {MR_BVH_XROTATION};
    double offsets[3] = {0, 0, 0}, rest[4] = {1, 0, 0, 0}, motion[3] = {1, 2, 3};
    double out[30], sentinel[30];
    for (int i = 0; i < 30; i++)
        out[i] = sentinel[i] = -7.0;
    size_t bad = 99;
    CHECK_STATUS(mr_bvh_basis(1, NULL, kinds, offsets, rest, 1.0, 3, motion, out, &bad), MR_ERR_ARG);
    CHECK_STATUS(mr_bvh_basis(1, start, kinds, offsets, rest, 0.0, 3, motion, out, &bad), MR_ERR_RANGE);
    CHECK_STATUS(mr_bvh_basis(1, start, kinds, offsets, rest, NAN, 3, motion, out, &bad), MR_ERR_RANGE);
    unsigned char bad_kind[1] = {MR_BVH_CHANNEL_KINDS};
    CHECK_STATUS(mr_bvh_basis(1, start, bad_kind, offsets, rest, 1.0, 3, motion, out, &bad), MR_ERR_ARG);
    int bad_start[2] = {1, 0};
    CHECK_STATUS(mr_bvh_basis(1, bad_start, kinds, offsets, rest, 1.0, 3, motion, out, &bad), MR_ERR_ARG);
    double long_rest[4] = {2, 0, 0, 0};
    CHECK_STATUS(mr_bvh_basis(1, start, kinds, offsets, long_rest, 1.0, 3, motion, out, &bad),
                 MR_ERR_NOT_UNIT);
    CHECK(bad == 0);
    double nan_motion[3] = {1, 2, NAN};
    CHECK_STATUS(mr_bvh_basis(1, start, kinds, offsets, rest, 1.0, 3, nan_motion, out, &bad),
                 MR_ERR_NONFINITE);
    CHECK(bad == 2);
    double inf_offsets[3] = {0, INFINITY, 0};
    CHECK_STATUS(mr_bvh_basis(1, start, kinds, inf_offsets, rest, 1.0, 3, motion, out, &bad),
                 MR_ERR_NONFINITE);
    CHECK(memcmp(out, sentinel, sizeof out) == 0);
    /* zero frames, zero joints: nothing to do, nothing written */
    CHECK_STATUS(mr_bvh_basis(1, start, kinds, offsets, rest, 1.0, 0, NULL, NULL, NULL), MR_OK);
    int none[1] = {0};
    CHECK_STATUS(mr_bvh_basis(0, none, NULL, offsets, rest, 1.0, 3, NULL, NULL, NULL), MR_OK);
}

int main(void)
{
    test_matches_euler_matrices();
    test_partial_channels();
    test_sign_continuity();
    test_errors_leave_out_untouched();
    return CHECK_SUMMARY();
}
