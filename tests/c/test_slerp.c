/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * test_slerp.c -- interpolation of csrc/rotation.h: slerp (ends, constant speed, both forms) and
 * squad, against the oracles of rotation_oracle.h.
 */
#include "check.h"
#include "rotation.h"
#include "rotation_oracle.h"

/* ---------------------------------------------------------------------------------------------
 * Interpolation
 * ------------------------------------------------------------------------------------------- */

/* slerp in long double from the definition, sine form (short way) */
static void slerp_oracle(const double a[4], const double b0[4], double t, double out[4])
{
    long double b[4], d = 0;
    for (int i = 0; i < 4; i++)
        d += (long double)a[i] * b0[i];
    long double s = d < 0 ? -1 : 1;
    for (int i = 0; i < 4; i++)
        b[i] = s * b0[i];
    d *= s;
    long double dm = 0, dp = 0;
    for (int i = 0; i < 4; i++) {
        dm += (b[i] - a[i]) * (b[i] - a[i]);
        dp += (b[i] + a[i]) * (b[i] + a[i]);
    }
    long double W = 2 * atan2l(sqrtl(dm), sqrtl(dp));
    for (int i = 0; i < 4; i++)
        out[i] = (double)((sinl((1 - t) * W) * a[i] + sinl(t * W) * b[i]) / sinl(W));
}

static void test_slerp_ends_constant_speed_and_both_forms_agree(void)
{
    for (int n = 0; n < 300; n++) {
        double q0[4], q1[4], r[4], rp[4], ro[4];
        rand_quat(q0);
        if (n % 3 == 0) {
            rand_quat(q1);
        } else { /* small and tiny angles, across MR_SLERP_EPS */
            double ax[3], d[4];
            rand_axis(ax);
            double th = pow(10.0, -srand_(1.0, 9.0));
            mr_axis_angle_to_quat(ax, th, d);
            mr_quat_mul(d, q0, q1);
        }
        double ang;
        mr_quat_angle(q0, q1, &ang);
        /* end points */
        CHECK_STATUS(mr_slerp(q0, q1, 0.0, 1, r), MR_OK);
        CHECK(check_quat_diff(r, q0) < 1e-15);
        CHECK_STATUS(mr_slerp(q0, q1, 1.0, 1, r), MR_OK);
        CHECK(quat_diff_sign(r, q1) < 1e-15);
        if (mr_quat_dot(q0, q1) < 0)
            CHECK(check_quat_diff(r, q1) > 1.0); /* shortest: ends at -q1 */
        for (int k = 0; k <= 10; k++) {
            double t = k / 10.0 + (k == 10 ? 0.25 : 0.0); /* and one extrapolated */
            CHECK_STATUS(mr_slerp(q0, q1, t, 1, r), MR_OK);
            CHECK_STATUS(mr_slerp_pow(q0, q1, t, 1, rp), MR_OK);
            slerp_oracle(q0, q1, t, ro);
            double tol = ang < MR_SLERP_EPS ? ULP_FEW : ULP_FEW2;
            CHECK_MSG(check_quat_diff(r, ro) < tol,
                      "slerp vs oracle ang=%g: %g", ang, check_quat_diff(r, ro));
            CHECK_MSG(check_quat_diff(r, rp) < ULP_CHAIN,
                      "two forms ang=%g: %g", ang, check_quat_diff(r, rp));
            CHECK_NEAR(mr_quat_norm(r), 1.0, ULP_FEW);
        }
        /* constant angular speed: angle(slerp(t), slerp(t + h)) = h * angle(q0, q1) */
        if (ang > SPEED_MIN_ANGLE) {
            double h = 0.05, worst = 0;
            for (int k = 0; k < 20; k++) {
                double a[4], b[4], st;
                mr_slerp(q0, q1, k * h, 1, a);
                mr_slerp(q0, q1, (k + 1) * h, 1, b);
                mr_quat_angle(a, b, &st);
                worst = fmax(worst, fabs(st - h * ang));
            }
            CHECK_MSG(worst < 1e-13, "slerp speed not constant: %g", worst);
            /* nlerp is not constant speed (it is faster in the middle) for large angles */
            if (ang > 1.0) {
                double a[4], b[4], c[4], d[4], s_end, s_mid;
                mr_nlerp(q0, q1, 0.0, 1, a);
                mr_nlerp(q0, q1, h, 1, b);
                mr_nlerp(q0, q1, 0.5, 1, c);
                mr_nlerp(q0, q1, 0.5 + h, 1, d);
                mr_quat_angle(a, b, &s_end);
                mr_quat_angle(c, d, &s_mid);
                CHECK(s_mid > s_end * 1.01);
            }
        }
    }
    /* shortest off: the long way round (rotation angle covered = 2 pi - angle) */
    double q0[4] = {1, 0, 0, 0}, ax[3] = {0, 0, 1}, q1[4], r[4], r2[4], ang;
    mr_axis_angle_to_quat(ax, 1.0, q1);
    double nq1[4] = {-q1[0], -q1[1], -q1[2], -q1[3]};
    CHECK_STATUS(mr_slerp(q0, nq1, 0.5, 0, r), MR_OK);
    mr_quat_angle(q0, r, &ang);
    CHECK_NEAR(ang, MR_PI - 0.5, 1e-14);
    CHECK_STATUS(mr_slerp_pow(q0, nq1, 0.5, 0, r2), MR_OK);
    CHECK(check_quat_diff(r, r2) < 1e-14);
    CHECK_STATUS(mr_slerp(q0, nq1, 0.5, 1, r), MR_OK);
    mr_quat_angle(q0, r, &ang);
    CHECK_NEAR(ang, 0.5, 1e-14);
    /* opposite quaternions without the flip: no great circle */
    double m0[4] = {-1, 0, 0, 0};
    CHECK_STATUS(mr_slerp(q0, m0, 0.5, 0, r), MR_ERR_RANGE);
    CHECK_STATUS(mr_slerp_pow(q0, m0, 0.5, 0, r), MR_ERR_RANGE);
    CHECK_STATUS(mr_nlerp(q0, m0, 0.5, 0, r), MR_ERR_ZERO);
    CHECK_STATUS(mr_slerp(q0, m0, 0.5, 1, r), MR_OK); /* with the flip: the same point */
    CHECK(check_quat_diff(r, q0) < 1e-15);
    /* errors */
    double z[4] = {0, 0, 0, 0}, nanq[4] = {NAN, 0, 0, 0};
    CHECK_STATUS(mr_slerp(q0, z, 0.5, 1, r), MR_ERR_NOT_UNIT);
    CHECK_STATUS(mr_slerp(nanq, q0, 0.5, 1, r), MR_ERR_NONFINITE);
    CHECK_STATUS(mr_slerp(q0, q1, NAN, 1, r), MR_ERR_NONFINITE);
    CHECK_STATUS(mr_slerp(q0, q1, 0.5, 1, NULL), MR_ERR_ARG);
    CHECK_STATUS(mr_slerp_pow(NULL, q1, 0.5, 1, r), MR_ERR_ARG);
    CHECK_STATUS(mr_nlerp(q0, z, 0.5, 1, r), MR_ERR_NOT_UNIT);
    /* lerp */
    double a[3] = {1, 2, 3}, b[3] = {3, 2, 1}, o[3];
    CHECK_STATUS(mr_lerp(a, b, 3, 0.25, o), MR_OK);
    CHECK(o[0] == 1.5 && o[1] == 2.0 && o[2] == 2.5);
    CHECK_STATUS(mr_lerp(a, b, 0, 0.25, o), MR_ERR_ARG);
    CHECK_STATUS(mr_lerp(a, b, 3, INFINITY, o), MR_ERR_NONFINITE);
    /* the weights helper agrees with the definition, and falls back to lerp */
    double w[2];
    mr_slerp_weights(cos(0.8), 0.3, w);
    CHECK_NEAR(w[0], sin(0.7 * 0.8) / sin(0.8), 1e-15);
    CHECK_NEAR(w[1], sin(0.3 * 0.8) / sin(0.8), 1e-15);
    mr_slerp_weights(1.0, 0.3, w);
    CHECK(w[0] == 0.7 && w[1] == 0.3);
}

static void test_squad_interpolates_keys_and_is_slerp_on_a_geodesic(void)
{
    double q0[4], q1[4], q2[4], q3[4], s1[4], s2[4], r[4];
    rand_quat(q0);
    double ax[3] = {0.3, 0.5, -0.2}, d[4];
    mr_axis_angle_to_quat(ax, 0.7, d);
    mr_quat_mul(d, q0, q1);
    mr_quat_mul(d, q1, q2);
    mr_quat_mul(d, q2, q3);
    CHECK_STATUS(mr_squad_control(q0, q1, q2, s1), MR_OK);
    CHECK_STATUS(mr_squad_control(q1, q2, q3, s2), MR_OK);
    /* keys on one geodesic at equal steps: the controls are the keys, squad is slerp */
    CHECK(check_quat_diff(s1, q1) < 1e-15);
    CHECK(check_quat_diff(s2, q2) < 1e-15);
    CHECK_STATUS(mr_squad(q1, s1, s2, q2, 0.0, r), MR_OK);
    CHECK(check_quat_diff(r, q1) < 1e-15);
    CHECK_STATUS(mr_squad(q1, s1, s2, q2, 1.0, r), MR_OK);
    CHECK(check_quat_diff(r, q2) < 1e-15);
    double sl[4];
    mr_squad(q1, s1, s2, q2, 0.3, r);
    mr_slerp(q1, q2, 0.3, 1, sl);
    CHECK(check_quat_diff(r, sl) < 1e-15);
    /* general keys: end points still interpolated */
    double p0[4], p1[4], p2[4], p3[4], c1[4], c2[4];
    rand_quat(p0); rand_quat(p1); rand_quat(p2); rand_quat(p3);
    if (mr_quat_dot(p1, p2) < 0)
        for (int i = 0; i < 4; i++)
            p2[i] = -p2[i];
    mr_squad_control(p0, p1, p2, c1);
    mr_squad_control(p1, p2, p3, c2);
    mr_squad(p1, c1, c2, p2, 0.0, r);
    CHECK(check_quat_diff(r, p1) < 1e-15);
    mr_squad(p1, c1, c2, p2, 1.0, r);
    CHECK(check_quat_diff(r, p2) < 1e-14);
    double z[4] = {0, 0, 0, 0};
    CHECK_STATUS(mr_squad_control(z, p1, p2, c1), MR_ERR_NOT_UNIT);
    CHECK_STATUS(mr_squad(p1, c1, c2, p2, NAN, r), MR_ERR_NONFINITE);
    CHECK_STATUS(mr_squad(p1, NULL, c2, p2, 0.5, r), MR_ERR_ARG);
}

/* Regression: squad with a pair of keys exactly opposite (q1 = -q0, the same rotation) failed
 * with MR_ERR_RANGE (its slerp without the shortest flip had no great circle). Now squad makes
 * its inputs sign-consistent, so the opposite key is the same key: with all four one rotation the
 * curve is that rotation, and in general negating any input gives the same rotation. */
static void test_squad_with_exactly_opposite_keys_does_not_fail(void)
{
    double q[4], nq[4], r[4];
    rand_quat(q);
    for (int i = 0; i < 4; i++)
        nq[i] = -q[i];
    double s0[4], s1[4];
    CHECK_STATUS(mr_squad_control(q, q, nq, s0), MR_OK);
    CHECK_STATUS(mr_squad_control(q, nq, nq, s1), MR_OK);
    for (int k = 0; k <= 10; k++) {
        double t = 0.1 * k;
        CHECK_STATUS(mr_squad(q, s0, s1, nq, t, r), MR_OK);
        CHECK_MSG(quat_diff_sign(r, q) < 1e-15, "opposite keys t=%g: %g", t, quat_diff_sign(r, q));
        CHECK_STATUS(mr_squad(q, q, nq, nq, t, r), MR_OK);
        CHECK(quat_diff_sign(r, q) < 1e-15);
    }
    /* general keys: each of the 16 sign patterns of (q0, a, b, q1) gives the same rotation */
    double p0[4], p1[4], p2[4], p3[4], c1[4], c2[4], ref[4];
    rand_quat(p0); rand_quat(p1); rand_quat(p2); rand_quat(p3);
    mr_squad_control(p0, p1, p2, c1);
    mr_squad_control(p1, p2, p3, c2);
    for (int k = 1; k < 10; k++) {
        double t = 0.1 * k;
        CHECK_STATUS(mr_squad(p1, c1, c2, p2, t, ref), MR_OK);
        for (int pat = 1; pat < 16; pat++) {
            double in[4][4];
            const double *src[4] = {p1, c1, c2, p2};
            for (int j = 0; j < 4; j++)
                for (int i = 0; i < 4; i++)
                    in[j][i] = ((pat >> j) & 1) ? -src[j][i] : src[j][i];
            CHECK_STATUS(mr_squad(in[0], in[1], in[2], in[3], t, r), MR_OK);
            CHECK_MSG(quat_diff_sign(r, ref) < 1e-15, "sign pattern %d t=%g: %g", pat, t,
                      quat_diff_sign(r, ref));
        }
    }
}

int main(void)
{
    test_slerp_ends_constant_speed_and_both_forms_agree();
    test_squad_interpolates_keys_and_is_slerp_on_a_geodesic();
    test_squad_with_exactly_opposite_keys_does_not_fail();
    return CHECK_SUMMARY();
}
