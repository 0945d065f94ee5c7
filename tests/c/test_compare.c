/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * test_compare.c -- mr_compare_frames (compare.h): tip errors and angles between two solutions.
 *
 * Oracles: matrices are built from known rotations (axis-angle), scales and translations, so the
 * tip is known independently (translation + length * scale_y * (R e_y), with R e_y from
 * mr_quat_rotate, not from the matrix) and the angle between two rotations is the angle they
 * were made apart (b = a * rot(axis, phi) is phi from a).
 */
#include <stdint.h>
#include <string.h>

#include "check.h"
#include "compare.h"
#include "rotation.h"

/* Distances and angles from a handful of double operations on O(1) numbers: a few ulps. */
#define TIGHT 1e-12

/* A 4x4 bone matrix R * diag(scale) with translation t, row-major, or column-major when
 * `column_major`. */
static void bone_matrix(const double q[4], const double scale[3], const double t[3],
                        int column_major, double out[16])
{
    double r[9];
    CHECK_STATUS(mr_quat_to_mat3(q, r), MR_OK);
    double m[16] = {0};
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++)
            m[4 * i + j] = r[3 * i + j] * scale[j];
        m[4 * i + 3] = t[i];
    }
    m[15] = 1.0;
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++)
            out[column_major ? 4 * j + i : 4 * i + j] = m[4 * i + j];
}

static void axis_angle(double x, double y, double z, double angle, double q[4])
{
    const double axis[3] = {x, y, z};
    CHECK_STATUS(mr_axis_angle_to_quat(axis, angle, q), MR_OK);
}

enum { N = 3, BA = 2, BB = 3, G = 2, R = 2, TS = 10 };

typedef struct fixture {
    double pose_a[N * BA * 16], pose_b[N * BB * 16], targets[N * G * TS];
    size_t tip_a[G], tip_b[G], rot_a[R], rot_b[R];
    double length[G];
    double want_err_a[N], want_err_b[N], want_angle[N];
    mr_compare_dims dims;
} fixture;

/* Frame k: a's bone i and b's bone i+1 are the same bones (b has an extra bone 0 first, as a
 * full rig has bones a subset leaves out); b's bone i+1 is a's turned by phi_k,i about an axis
 * and scaled differently; targets sit at known offsets from a's tips. */
static void make_fixture(fixture *f, int column_major_b)
{
    memset(f, 0, sizeof *f);
    f->dims = (mr_compare_dims){N, BA, BB, G, R, TS, MR_COMPARE_ROW_MAJOR,
                                column_major_b ? MR_COMPARE_COLUMN_MAJOR : MR_COMPARE_ROW_MAJOR};
    for (size_t i = 0; i < G; i++) {
        f->tip_a[i] = i;
        f->tip_b[i] = i + 1;
        f->rot_a[i] = i;
        f->rot_b[i] = i + 1;
        f->length[i] = 0.5 + 0.75 * (double)i;
    }
    for (size_t k = 0; k < N; k++) {
        double worst = 0.0, err_a = 0.0, err_b = 0.0;
        const double unit[3] = {1.0, 1.0, 1.0};
        double q0[4];
        axis_angle(1, 1, 1, 0.1, q0);
        const double t0[3] = {9, 9, 9};
        bone_matrix(q0, unit, t0, column_major_b, f->pose_b + (k * BB) * 16); /* unused bone */
        for (size_t i = 0; i < BA; i++) {
            double qa[4], d[4], qb[4];
            axis_angle(0.3, -0.2 + (double)i, 0.9, 0.4 + 0.3 * (double)k + (double)i, qa);
            double phi = 0.01 + 0.2 * (double)k + 0.05 * (double)i;
            axis_angle(-0.5, 0.7, 0.1 * (double)k, phi, d);
            mr_quat_mul(qa, d, qb);
            worst = fmax(worst, phi);
            const double sa[3] = {1.5, 0.8 + 0.1 * (double)k, 1.2};
            const double sb[3] = {0.7, 1.3, 2.0 - 0.2 * (double)i};
            const double ta[3] = {(double)k, 0.5 * (double)i, -1.0};
            const double tb[3] = {(double)k + 0.1, 0.5 * (double)i, -0.9};
            bone_matrix(qa, sa, ta, 0, f->pose_a + (k * BA + i) * 16);
            bone_matrix(qb, sb, tb, column_major_b, f->pose_b + (k * BB + i + 1) * 16);
            /* the tips from the rotations themselves: t + L * s_y * (R e_y) */
            const double ey[3] = {0.0, 1.0, 0.0};
            double ya[3], yb[3], tip_a[3], tip_b[3];
            CHECK_STATUS(mr_quat_rotate(qa, ey, ya), MR_OK);
            CHECK_STATUS(mr_quat_rotate(qb, ey, yb), MR_OK);
            double *target = f->targets + (k * G + i) * TS;
            double e_a = 0.0, e_b = 0.0;
            for (int c = 0; c < 3; c++) {
                tip_a[c] = ta[c] + f->length[i] * sa[1] * ya[c];
                tip_b[c] = tb[c] + f->length[i] * sb[1] * yb[c];
                target[c] = tip_a[c] + (c == 0 ? 0.25 * (double)(k + 1) * (double)(i + 1) : 0.0);
            }
            for (int c = 3; c < TS; c++)
                target[c] = 7.0; /* orientation and pole: not read */
            for (int c = 0; c < 3; c++) {
                e_a += (tip_a[c] - target[c]) * (tip_a[c] - target[c]);
                e_b += (tip_b[c] - target[c]) * (tip_b[c] - target[c]);
            }
            err_a = fmax(err_a, sqrt(e_a));
            err_b = fmax(err_b, sqrt(e_b));
        }
        f->want_err_a[k] = err_a;
        f->want_err_b[k] = err_b;
        f->want_angle[k] = worst;
    }
}

static mr_status run(const fixture *f, double *ea, double *eb, double *an, size_t *bad)
{
    return mr_compare_frames(&f->dims, f->pose_a, f->pose_b, f->targets, f->tip_a, f->tip_b,
                             f->length, f->rot_a, f->rot_b, ea, eb, an, bad);
}

static void test_tip_errors_and_angles_match_the_known_ones(void)
{
    for (int layout = 0; layout < 2; layout++) {
        fixture f;
        make_fixture(&f, layout);
        double ea[N], eb[N], an[N];
        CHECK_STATUS(run(&f, ea, eb, an, NULL), MR_OK);
        for (size_t k = 0; k < N; k++) {
            CHECK_NEAR(ea[k], f.want_err_a[k], TIGHT);
            CHECK_NEAR(eb[k], f.want_err_b[k], TIGHT);
            CHECK_NEAR(an[k], f.want_angle[k], TIGHT);
            CHECK(f.want_angle[k] > 0.0 && f.want_err_a[k] > 0.0); /* not trivially zero */
        }
    }
}

static void test_identical_solutions_give_zero_angle(void)
{
    fixture f;
    make_fixture(&f, 0);
    /* b := a (same bones, same layout) */
    f.dims.bones_b = BA;
    f.dims.layout_b = MR_COMPARE_ROW_MAJOR;
    for (size_t i = 0; i < G; i++)
        f.tip_b[i] = f.rot_b[i] = i;
    double ea[N], eb[N], an[N];
    CHECK_STATUS(mr_compare_frames(&f.dims, f.pose_a, f.pose_a, f.targets, f.tip_a, f.tip_b,
                                   f.length, f.rot_a, f.rot_b, ea, eb, an, NULL), MR_OK);
    for (size_t k = 0; k < N; k++) {
        CHECK(an[k] == 0.0 || an[k] < 1e-7); /* 2 atan2(|vec|, |w|) of rounding noise */
        CHECK(ea[k] == eb[k]);
    }
}

static void test_no_goals_and_no_rotations_give_zeros_and_null_outputs_are_skipped(void)
{
    fixture f;
    make_fixture(&f, 0);
    f.dims.goals = 0;
    f.dims.rotations = 0;
    double ea[N] = {5, 5, 5}, an[N] = {5, 5, 5};
    CHECK_STATUS(mr_compare_frames(&f.dims, f.pose_a, f.pose_b, NULL, NULL, NULL, NULL, NULL,
                                   NULL, ea, NULL, an, NULL), MR_OK);
    for (size_t k = 0; k < N; k++)
        CHECK(ea[k] == 0.0 && an[k] == 0.0);
    mr_compare_dims none = f.dims;
    none.frames = 0;
    CHECK_STATUS(mr_compare_frames(&none, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL, NULL,
                                   NULL, NULL, NULL), MR_OK);
}

/* A failing call leaves every output as it was and names the frame. */
static void expect_failure(const fixture *f, mr_status want, size_t want_frame, const char *what)
{
    double ea[N] = {-1, -1, -1}, eb[N] = {-1, -1, -1}, an[N] = {-1, -1, -1};
    size_t bad = 12345;
    mr_status st = run(f, ea, eb, an, &bad);
    CHECK_MSG(st == want, "%s: status %d, want %d", what, (int)st, (int)want);
    CHECK_MSG(bad == want_frame, "%s: bad frame %zu, want %zu", what, bad, want_frame);
    for (size_t k = 0; k < N; k++)
        CHECK_MSG(ea[k] == -1 && eb[k] == -1 && an[k] == -1, "%s: output written", what);
}

static void test_bad_input_gets_a_status_and_writes_nothing(void)
{
    fixture f;
    make_fixture(&f, 1);
    f.tip_b[1] = BB;
    expect_failure(&f, MR_ERR_ARG, N, "tip index out of range");
    make_fixture(&f, 1);
    f.rot_a[0] = BA;
    expect_failure(&f, MR_ERR_ARG, N, "rotation index out of range");
    make_fixture(&f, 1);
    f.length[0] = -1.0;
    expect_failure(&f, MR_ERR_ARG, N, "negative length");
    make_fixture(&f, 1);
    f.dims.target_stride = 2;
    expect_failure(&f, MR_ERR_ARG, N, "target stride 2");
    make_fixture(&f, 1);
    f.dims.layout_b = (mr_compare_layout)7;
    expect_failure(&f, MR_ERR_ARG, N, "unknown layout");
    make_fixture(&f, 1);
    f.dims.bones_a = SIZE_MAX / 8; /* N * bones_a * 16 overflows */
    expect_failure(&f, MR_ERR_ARG, N, "size overflow");
    make_fixture(&f, 1);
    f.targets[(2 * G + 1) * TS + 2] = NAN;
    expect_failure(&f, MR_ERR_NONFINITE, 2, "NaN target");
    make_fixture(&f, 1);
    f.pose_a[(1 * BA + 0) * 16 + 5] = INFINITY;
    expect_failure(&f, MR_ERR_NONFINITE, 1, "inf in a matrix");
    make_fixture(&f, 1);
    for (int r = 0; r < 3; r++)
        f.pose_b[(1 * BB + 2) * 16 + 4 * 0 + r] = 0.0; /* column-major: column 0 of b's bone 2 */
    expect_failure(&f, MR_ERR_ZERO, 1, "zero column");
    make_fixture(&f, 0);
    f.pose_a[(2 * BA + 1) * 16 + 1] += 0.5; /* shear: columns no longer orthogonal */
    expect_failure(&f, MR_ERR_NOT_ROTATION, 2, "sheared matrix");
    make_fixture(&f, 0);
    double ea[N];
    CHECK_STATUS(mr_compare_frames(NULL, f.pose_a, f.pose_b, f.targets, f.tip_a, f.tip_b,
                                   f.length, f.rot_a, f.rot_b, ea, NULL, NULL, NULL), MR_ERR_ARG);
    CHECK_STATUS(mr_compare_frames(&f.dims, f.pose_a, f.pose_b, NULL, f.tip_a, f.tip_b, f.length,
                                   f.rot_a, f.rot_b, ea, NULL, NULL, NULL), MR_ERR_ARG);
    CHECK_STATUS(mr_compare_frames(&f.dims, f.pose_a, f.pose_b, f.targets, f.tip_a, f.tip_b,
                                   f.length, NULL, f.rot_b, ea, NULL, NULL, NULL), MR_ERR_ARG);
}

int main(void)
{
    test_tip_errors_and_angles_match_the_known_ones();
    test_identical_solutions_give_zero_angle();
    test_no_goals_and_no_rotations_give_zeros_and_null_outputs_are_skipped();
    test_bad_input_gets_a_status_and_writes_nothing();
    return CHECK_SUMMARY();
}
