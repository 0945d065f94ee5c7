/* SPDX-License-Identifier: GPL-3.0-or-later */
/* track.c: Blender's zero rules, axis-angle continuity, the gimbal snap and slerp refinement.
 * Oracles: closed forms (half turns, rotations about one axis) and rotation.h's own scalar
 * functions, which test_rotation.c checks against independent formulas. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "check.h"
#include "track.h"

/* The angle between two rotations given as quaternions of any sign. */
static double rot_angle(const double a[4], const double b[4])
{
    double angle = NAN;
    (void)mr_quat_angle(a, b, &angle);
    return angle;
}

static void test_zero_quaternion_reads_as_a_half_turn_about_x_as_blender(void)
{
    /* Blender's normalize_qt: a zero quaternion becomes (0, 1, 0, 0), not the identity. */
    double q[12] = {0, 0, 0, 0, 2, 0, 0, 0, 1e-30, 0, 0, 0};
    double out[12];
    size_t bad = 99;
    CHECK_STATUS(mr_track_pose_quat_n(q, 3, out, &bad), MR_OK);
    const double half_x[4] = {0, 1, 0, 0}, id[4] = {1, 0, 0, 0};
    CHECK(check_quat_diff(out, half_x) == 0.0);
    CHECK(check_quat_diff(out + 4, id) == 0.0);
    /* 1e-30 squares to 0 in float32: Blender sees zero, and so does the kernel. */
    CHECK(check_quat_diff(out + 8, half_x) == 0.0);
    double nan_row[8] = {1, 0, 0, 0, NAN, 0, 0, 0};
    CHECK_STATUS(mr_track_pose_quat_n(nan_row, 2, out, &bad), MR_ERR_NONFINITE);
    CHECK(bad == 1);
    CHECK_STATUS(mr_track_pose_quat_n(NULL, 1, out, NULL), MR_ERR_ARG);
    CHECK_STATUS(mr_track_pose_quat_n(q, 0, out, NULL), MR_OK);
    /* in place */
    double ip[4] = {0, 0, 3, 4};
    CHECK_STATUS(mr_track_pose_quat_n(ip, 1, ip, NULL), MR_OK);
    CHECK_NEAR(ip[2], 0.6, 1e-15);
    CHECK_NEAR(ip[3], 0.8, 1e-15);
}

static void test_axis_angle_rows_zero_axis_is_identity_and_axis_is_normalized(void)
{
    double aa[12] = {MR_PI, 0, 0, 2,      /* a half turn about z, axis not unit */
                     1.0, 0, 0, 0,       /* zero axis: no rotation */
                     1.0, 1e-18, 0, 0};  /* squared 1e-36 <= 1e-35: zero to Blender */
    double out[12];
    CHECK_STATUS(mr_track_axis_angle_to_quat_n(aa, 3, out, NULL), MR_OK);
    const double half_z[4] = {cos(MR_PI / 2), 0, 0, 1}, id[4] = {1, 0, 0, 0};
    CHECK(check_quat_diff(out, half_z) < 1e-15);
    CHECK(check_quat_diff(out + 4, id) == 0.0);
    CHECK(check_quat_diff(out + 8, id) == 0.0);
    double inf_row[4] = {INFINITY, 1, 0, 0};
    size_t bad = 9;
    CHECK_STATUS(mr_track_axis_angle_to_quat_n(inf_row, 1, out, &bad), MR_ERR_NONFINITE);
    CHECK(bad == 0);
}

static void test_axis_angle_track_has_no_jumps_through_pi_and_zero(void)
{
    /* A rotation about z from 0 to 3 turns: angles must rise steadily (no wrap to [0, pi]),
     * the axis must stay +z (no flip to -z at pi), and the zero-angle start keeps the seed's
     * axis. */
    enum { N = 61 };
    double q[4 * N], out[4 * N];
    for (int i = 0; i < N; i++) {
        double t = 6.0 * MR_PI * i / (N - 1);
        double qi[4] = {cos(t / 2), 0, 0, sin(t / 2)};
        memcpy(q + 4 * i, qi, sizeof qi);
    }
    const double seed[4] = {0.0, 0.0, 0.0, 1.0};
    CHECK_STATUS(mr_track_quat_to_axis_angle_n(q, N, seed, out, NULL), MR_OK);
    int steady = 1;
    for (int i = 0; i < N; i++) {
        double t = 6.0 * MR_PI * i / (N - 1);
        if (fabs(out[4 * i] - t) > 1e-9 || fabs(out[4 * i + 3] - 1.0) > 1e-12)
            steady = 0;
        /* and every row is still the same rotation */
        double back[4];
        CHECK_STATUS(mr_track_axis_angle_to_quat_n(out + 4 * i, 1, back, NULL), MR_OK);
        if (rot_angle(back, q + 4 * i) > 1e-9)
            steady = 0;
    }
    CHECK_MSG(steady, "axis-angle track jumps");
    /* Without a seed the first row is the plain conversion (angle in [0, pi]). */
    double q1[4] = {cos(2.0), 0, sin(2.0), 0}; /* 4 rad about y = 2pi - 4 about -y */
    double o1[4];
    CHECK_STATUS(mr_track_quat_to_axis_angle_n(q1, 1, NULL, o1, NULL), MR_OK);
    CHECK_NEAR(o1[0], 2.0 * MR_PI - 4.0, 1e-12);
    CHECK_NEAR(o1[2], -1.0, 1e-12);
    double notunit[4] = {2, 0, 0, 0};
    CHECK_STATUS(mr_track_quat_to_axis_angle_n(notunit, 1, NULL, o1, NULL), MR_ERR_NOT_UNIT);
}

static void test_gimbal_snap_keeps_outer_angles_from_the_previous_frame(void)
{
    /* XYZ: a rotation with the middle (Y) angle 2e-7 off the lock. Unsnapped, its outer angles
     * are set by the 2e-7; snapped, they split the determined difference from the previous
     * frame's, so x stays near the previous x. */
    mr_euler_order xyz = MR_EULER_XYZ;
    double e0[3] = {0.3, 1.2, -0.2};          /* letters = axes for XYZ */
    double e1[3] = {0.31, MR_PI / 2 - 2e-7, -0.21};
    double q[8];
    CHECK_STATUS(mr_euler_to_quat(e0, xyz, q), MR_OK);
    CHECK_STATUS(mr_euler_to_quat(e1, xyz, q + 4), MR_OK);
    double out[6];
    CHECK_STATUS(mr_track_quat_to_euler_snap_n(q, xyz, NULL, 2, out, NULL), MR_OK);
    CHECK(fabs(out[4] - MR_PI / 2) < 1e-12); /* exactly in lock */
    CHECK(fabs(out[3] - 0.3) < 0.05 && fabs(out[5] + 0.2) < 0.05);
    double back[4];
    CHECK_STATUS(mr_euler_to_quat(out + 3, xyz, back), MR_OK);
    CHECK(rot_angle(back, q + 4) < 1e-6); /* the same rotation to within the snap */
    /* Away from the lock the result is exactly mr_quat_track_to_euler_n's. */
    double ref[6];
    CHECK_STATUS(mr_quat_track_to_euler_n(q, xyz, NULL, 1, ref, NULL), MR_OK);
    CHECK(memcmp(ref, out, 3 * sizeof(double)) == 0);
    CHECK_STATUS(mr_track_quat_to_euler_snap_n(q, (mr_euler_order)99, NULL, 2, out, NULL),
                 MR_ERR_ARG);
    /* ZXY stores by axis (x, y, z): the middle letter X is slot 0, snapped there. */
    double z0[3] = {1.2, 0.3, -0.2}, z1[3] = {MR_PI / 2 - 2e-7, 0.31, -0.21};
    CHECK_STATUS(mr_euler_to_quat(z0, MR_EULER_ZXY, q), MR_OK);
    CHECK_STATUS(mr_euler_to_quat(z1, MR_EULER_ZXY, q + 4), MR_OK);
    CHECK_STATUS(mr_track_quat_to_euler_snap_n(q, MR_EULER_ZXY, NULL, 2, out, NULL), MR_OK);
    CHECK(fabs(out[3] - MR_PI / 2) < 1e-12);
    CHECK_STATUS(mr_euler_to_quat(out + 3, MR_EULER_ZXY, back), MR_OK);
    CHECK(rot_angle(back, q + 4) < 1e-6);
}

static void test_slerp_refine_inserts_keys_until_linear_follows_slerp(void)
{
    /* Two keys 170 degrees apart about a tilted axis: linear quaternion curves between them
     * deviate from slerp by far more than 0.1 degree, so keys are inserted; the keys stay. */
    double kf[2] = {1.0, 21.0};
    double h = 0.5 * 170.0 * MR_PI / 180.0, ax[3] = {0.6, 0.0, 0.8};
    double kq[8] = {1, 0, 0, 0, cos(h), sin(h) * ax[0], sin(h) * ax[1], sin(h) * ax[2]};
    double tol = 0.1 * MR_PI / 180.0;
    mr_track_refine r;
    CHECK_STATUS(mr_track_slerp_refine(kf, kq, 2, MR_TRACK_TARGET_QUAT, NULL, tol, 1.0 / 256, 16,
                                       &r, NULL), MR_OK);
    CHECK(r.n > 2);
    CHECK(r.frames[0] == 1.0 && r.frames[r.n - 1] == 21.0);
    CHECK(r.max_error <= tol && r.unmet == 0);
    CHECK(rot_angle(r.quats, kq) < 1e-12 && rot_angle(r.quats + 4 * (r.n - 1), kq + 4) < 1e-12);
    int ok = 1;
    for (size_t i = 1; i < r.n; i++) {
        if (!(r.frames[i] > r.frames[i - 1]))
            ok = 0;
        /* every inserted key lies on the slerp between the source keys */
        double u = (r.frames[i] - 1.0) / 20.0, ref[4];
        CHECK_STATUS(mr_slerp(kq, kq + 4, u, 1, ref), MR_OK);
        if (rot_angle(ref, r.quats + 4 * i) > 1e-9)
            ok = 0;
    }
    CHECK(ok);
    mr_track_refine_free(&r);
    /* Euler target, the same keys; a single key comes back as it is. */
    CHECK_STATUS(mr_track_slerp_refine(kf, kq, 2, MR_EULER_ZXY, NULL, tol, 1.0 / 256, 16, &r,
                                       NULL), MR_OK);
    CHECK(r.n > 2 && r.max_error <= tol);
    mr_track_refine_free(&r);
    CHECK_STATUS(mr_track_slerp_refine(kf, kq, 1, MR_TRACK_TARGET_QUAT, NULL, tol, 1.0 / 256, 16,
                                       &r, NULL), MR_OK);
    CHECK(r.n == 1 && r.frames[0] == 1.0);
    mr_track_refine_free(&r);
    /* A tolerance no segment can meet stops at the minimum spacing and says so. */
    CHECK_STATUS(mr_track_slerp_refine(kf, kq, 2, MR_EULER_XYZ, NULL, 1e-300, 1.0, 16, &r, NULL),
                 MR_OK);
    CHECK(r.unmet > 0 && r.max_error > 1e-300);
    mr_track_refine_free(&r);
    /* bad input */
    double dup[2] = {1.0, 1.0};
    size_t bad = 9;
    CHECK_STATUS(mr_track_slerp_refine(dup, kq, 2, MR_TRACK_TARGET_QUAT, NULL, tol, 0.1, 16, &r,
                                       &bad), MR_ERR_RANGE);
    CHECK(bad == 1 && r.frames == NULL && r.n == 0);
    CHECK_STATUS(mr_track_slerp_refine(kf, kq, 2, 42, NULL, tol, 0.1, 16, &r, NULL), MR_ERR_ARG);
    CHECK_STATUS(mr_track_slerp_refine(kf, kq, 2, MR_TRACK_TARGET_QUAT, NULL, -1.0, 0.1, 16, &r,
                                       NULL), MR_ERR_RANGE);
    double nu[8] = {1, 0, 0, 0, 3, 0, 0, 0};
    CHECK_STATUS(mr_track_slerp_refine(kf, nu, 2, MR_TRACK_TARGET_QUAT, NULL, tol, 0.1, 16, &r,
                                       &bad), MR_ERR_NOT_UNIT);
    CHECK(bad == 1);
}

static void test_merge_frames_sorts_and_drops_frames_closer_than_eps(void)
{
    double f[7] = {5.0, 1.0, 3.0, 1.005, 3.0, 2.999, 10.0};
    double out[7];
    size_t n = 0, bad = 9;
    CHECK_STATUS(mr_track_merge_frames(f, 7, 0.01, out, &n, NULL), MR_OK);
    const double want[5] = {1.0, 2.999, 5.0, 10.0, 0.0};
    CHECK(n == 4);
    CHECK(out[0] == want[0] && out[1] == want[1] && out[2] == want[2] && out[3] == want[3]);
    CHECK_STATUS(mr_track_merge_frames(f, 7, 0.0, out, &n, NULL), MR_OK);
    CHECK(n == 7 && out[0] == 1.0 && out[6] == 10.0); /* eps 0: every frame, sorted */
    CHECK_STATUS(mr_track_merge_frames(f, 7, 0.01, f, &n, NULL), MR_OK); /* in place */
    CHECK(n == 4 && f[3] == 10.0);
    double g[2] = {1.0, NAN};
    CHECK_STATUS(mr_track_merge_frames(g, 2, 0.01, out, &n, &bad), MR_ERR_NONFINITE);
    CHECK(bad == 1);
    CHECK_STATUS(mr_track_merge_frames(g, 1, -1.0, out, &n, NULL), MR_ERR_RANGE);
    CHECK_STATUS(mr_track_merge_frames(NULL, 0, 0.01, NULL, &n, NULL), MR_OK);
    CHECK(n == 0);
}

int main(void)
{
    test_zero_quaternion_reads_as_a_half_turn_about_x_as_blender();
    test_axis_angle_rows_zero_axis_is_identity_and_axis_is_normalized();
    test_axis_angle_track_has_no_jumps_through_pi_and_zero();
    test_gimbal_snap_keeps_outer_angles_from_the_previous_frame();
    test_slerp_refine_inserts_keys_until_linear_follows_slerp();
    test_merge_frames_sorts_and_drops_frames_closer_than_eps();
    return CHECK_SUMMARY();
}
