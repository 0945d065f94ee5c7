/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * test_rotation.c -- the rotation core (csrc/rotation.h): quaternions, matrices, the exp/log maps,
 * batches and huge inputs, against the independent oracles of rotation_oracle.h (long-double
 * closed forms, sandwich products, round trips). Euler angles are test_euler.c, interpolation
 * test_slerp.c.
 */
#include "check.h"
#include "rotation.h"
#include "rotation_oracle.h"


static void test_quat_product_inverse_and_rotate_agree_with_the_sandwich(void)
{
    for (int n = 0; n < 200; n++) {
        double a[4], b[4], ab[4], ma[9], mb[9], mab[9], mm[9];
        rand_quat(a);
        rand_quat(b);
        mr_quat_mul(a, b, ab);
        /* the product composes rotations: R(ab) = R(a) R(b) */
        quat_mat_oracle(a, ma);
        quat_mat_oracle(b, mb);
        quat_mat_oracle(ab, mab);
        mr_mat3_mul(ma, mb, mm);
        CHECK_MSG(mat_diff(mm, mab) < TOL, "R(ab) != R(a)R(b): %g", mat_diff(mm, mab));
        /* a a^-1 = 1 for a non-unit a too */
        double s[4] = {3 * a[0], 3 * a[1], 3 * a[2], 3 * a[3]}, si[4], one[4], id[4];
        CHECK_STATUS(mr_quat_inverse(s, si), MR_OK);
        mr_quat_mul(s, si, one);
        mr_quat_identity(id);
        CHECK(check_quat_diff(one, id) < TOL);
        CHECK_NEAR(mr_quat_norm(s), 3.0, TOL);
        double nq[4];
        CHECK_STATUS(mr_quat_normalize(s, nq), MR_OK);
        CHECK(check_quat_diff(nq, a) < TOL);
        /* rotate = sandwich = matrix */
        double v[3] = {srand_(-2, 2), srand_(-2, 2), srand_(-2, 2)}, r1[3], r2[3], r3[3];
        CHECK_STATUS(mr_quat_rotate(a, v, r1), MR_OK);
        sandwich(a, v, r2);
        mr_mat3_mul_vec3(ma, v, r3);
        CHECK(fabs(r1[0] - r2[0]) + fabs(r1[1] - r2[1]) + fabs(r1[2] - r2[2]) < TOL);
        CHECK(fabs(r1[0] - r3[0]) + fabs(r1[1] - r3[1]) + fabs(r1[2] - r3[2]) < TOL);
        /* angle: between a and a * rot(axis, th) is th (for th in [0, pi]) */
        double ax[3], rq[4], ar[4], ang;
        rand_axis(ax);
        double th = srand_(0.0, MR_PI);
        CHECK_STATUS(mr_axis_angle_to_quat(ax, th, rq), MR_OK);
        mr_quat_mul(a, rq, ar);
        CHECK_STATUS(mr_quat_angle(a, ar, &ang), MR_OK);
        CHECK_NEAR(ang, th, TOL);
        double neg[4] = {-ar[0], -ar[1], -ar[2], -ar[3]};
        CHECK_STATUS(mr_quat_angle(a, neg, &ang), MR_OK);
        CHECK_NEAR(ang, th, TOL);
    }
    /* mul aliasing: out = a */
    double a[4] = {0.5, 0.5, 0.5, 0.5}, b[4] = {0, 1, 0, 0}, c[4];
    mr_quat_mul(a, b, c);
    mr_quat_mul(a, b, a);
    CHECK(check_quat_diff(a, c) == 0.0);
    /* angle near 0 is accurate (acos of a dot would give ~1e-8) */
    double ax[3] = {0, 0, 1}, q[4], id[4] = {1, 0, 0, 0}, ang;
    mr_axis_angle_to_quat(ax, 1e-10, q);
    CHECK_STATUS(mr_quat_angle(id, q, &ang), MR_OK);
    CHECK_NEAR(ang, 1e-10, 1e-24);
}

static void test_quat_bad_input_gets_a_status(void)
{
    double z[4] = {0, 0, 0, 0}, o[4], v[3] = {1, 2, 3}, m[9], ang;
    double tiny[4] = {1e-120, 0, 0, 0}, small[4] = {1e-90, 0, 0, 1e-90};
    double nan4[4] = {1, NAN, 0, 0}, inf4[4] = {INFINITY, 0, 0, 0};
    double nonunit[4] = {1.001, 0, 0, 0}, unit[4] = {1, 0, 0, 0};
    CHECK_STATUS(mr_quat_normalize(z, o), MR_ERR_ZERO);
    CHECK_STATUS(mr_quat_normalize(tiny, o), MR_ERR_ZERO);
    CHECK_STATUS(mr_quat_normalize(small, o), MR_OK);
    CHECK_NEAR(o[0], sqrt(0.5), 1e-15);
    CHECK_STATUS(mr_quat_normalize(nan4, o), MR_ERR_NONFINITE);
    CHECK_STATUS(mr_quat_normalize(inf4, o), MR_ERR_NONFINITE);
    CHECK_STATUS(mr_quat_normalize(NULL, o), MR_ERR_ARG);
    CHECK_STATUS(mr_quat_normalize(unit, NULL), MR_ERR_ARG);
    CHECK_STATUS(mr_quat_inverse(z, o), MR_ERR_ZERO);
    CHECK_STATUS(mr_quat_inverse(tiny, o), MR_ERR_ZERO);
    CHECK_STATUS(mr_quat_inverse(nan4, o), MR_ERR_NONFINITE);
    CHECK_STATUS(mr_quat_inverse(NULL, o), MR_ERR_ARG);
    CHECK_STATUS(mr_quat_check_unit(nonunit), MR_ERR_NOT_UNIT);
    CHECK_STATUS(mr_quat_check_unit(z), MR_ERR_NOT_UNIT);
    CHECK_STATUS(mr_quat_check_unit(nan4), MR_ERR_NONFINITE);
    CHECK_STATUS(mr_quat_check_unit(NULL), MR_ERR_ARG);
    double nearly[4] = {1.0 + 0.5 * MR_UNIT_EPS, 0, 0, 0};
    CHECK_STATUS(mr_quat_check_unit(nearly), MR_OK);
    CHECK_STATUS(mr_quat_rotate(nonunit, v, v), MR_ERR_NOT_UNIT);
    double vn[3] = {NAN, 0, 0};
    CHECK_STATUS(mr_quat_rotate(unit, vn, o), MR_ERR_NONFINITE);
    CHECK_STATUS(mr_quat_rotate(unit, NULL, o), MR_ERR_ARG);
    CHECK_STATUS(mr_quat_to_mat3(z, m), MR_ERR_NOT_UNIT);
    CHECK_STATUS(mr_quat_to_mat3(nan4, m), MR_ERR_NONFINITE);
    CHECK_STATUS(mr_quat_to_mat3(NULL, m), MR_ERR_ARG);
    CHECK_STATUS(mr_quat_angle(unit, nonunit, &ang), MR_ERR_NOT_UNIT);
    CHECK_STATUS(mr_quat_angle(unit, unit, NULL), MR_ERR_ARG);
    CHECK_STATUS(mr_quat_log(nonunit, o), MR_ERR_NOT_UNIT);
    CHECK_STATUS(mr_quat_log(nan4, o), MR_ERR_NONFINITE);
    CHECK_STATUS(mr_quat_pow(unit, NAN, o), MR_ERR_NONFINITE);
    CHECK_STATUS(mr_quat_pow(z, 0.5, o), MR_ERR_NOT_UNIT);
    CHECK_STATUS(mr_quat_exp(nan4, o), MR_ERR_NONFINITE);
    double big[4] = {1000.0, 0, 0, 0};
    CHECK_STATUS(mr_quat_exp(big, o), MR_ERR_RANGE);
    CHECK_STATUS(mr_quat_exp(NULL, o), MR_ERR_ARG);
    CHECK(strlen(mr_status_str(MR_ERR_ZERO)) > 0);
}

/* Every element of the rotation group of the cube (24 axis-aligned rotations), from Euler
 * multiples of pi/2; plus negation, plus near-180-degree rotations. */
static void test_mat3_quat_round_trip_axis_aligned_negated_and_near_180(void)
{
    int count = 0;
    for (int i = 0; i < 4; i++)
        for (int j = 0; j < 4; j++)
            for (int k = 0; k < 4; k++) {
                double e[3] = {i * MR_PI / 2, j * MR_PI / 2, k * MR_PI / 2}, m[9], q[4], m2[9];
                euler_oracle(e, "XYZ", m);
                /* make it exactly axis-aligned (cos(pi/2) is 6e-17, not 0) */
                for (int t = 0; t < 9; t++)
                    m[t] = nearbyint(m[t]);
                CHECK_STATUS(mr_mat3_to_quat(m, q), MR_OK);
                CHECK(q[0] >= 0.0);
                CHECK_NEAR(mr_quat_norm(q), 1.0, 1e-15);
                quat_mat_oracle(q, m2);
                CHECK_MSG(mat_diff(m, m2) < 1e-15, "axis-aligned %d %d %d: %g", i, j, k,
                          mat_diff(m, m2));
                count++;
            }
    CHECK(count == 64);
    for (int n = 0; n < 500; n++) {
        double q[4], m[9], mn[9], q2[4], qneg[4];
        rand_quat(q);
        for (int i = 0; i < 4; i++)
            qneg[i] = -q[i];
        CHECK_STATUS(mr_quat_to_mat3(q, m), MR_OK);
        CHECK_STATUS(mr_quat_to_mat3(qneg, mn), MR_OK);
        CHECK(mat_diff(m, mn) == 0.0); /* q and -q: the same matrix */
        double mo[9];
        quat_mat_oracle(q, mo);
        CHECK(mat_diff(m, mo) < TOL);
        CHECK_STATUS(mr_mat3_check_rotation(m), MR_OK);
        CHECK_STATUS(mr_mat3_to_quat(m, q2), MR_OK);
        CHECK(q2[0] >= 0.0);
        CHECK_MSG(quat_diff_sign(q, q2) < TOL, "q->m->q %g", quat_diff_sign(q, q2));
    }
    /* near 180 degrees: angle pi - 10^-k about random axes; the quaternion must come back with
     * full precision in every component (the tiny w included, to absolute accuracy). */
    for (int k = 1; k <= 12; k++) {
        for (int rep = 0; rep < 20; rep++) {
            double ax[3], q[4], m[9], q2[4];
            rand_axis(ax);
            double th = MR_PI - pow(10.0, -k);
            CHECK_STATUS(mr_axis_angle_to_quat(ax, th, q), MR_OK);
            CHECK_STATUS(mr_quat_to_mat3(q, m), MR_OK);
            CHECK_STATUS(mr_mat3_to_quat(m, q2), MR_OK);
            CHECK_MSG(quat_diff_sign(q, q2) < 1e-15, "near pi k=%d: %g", k,
                      quat_diff_sign(q, q2));
            double axis[3], ang;
            CHECK_STATUS(mr_mat3_to_axis_angle(m, axis, &ang), MR_OK);
            CHECK_MSG(fabs(ang - th) < 1e-14, "near-pi angle k=%d: %.17g vs %.17g", k, ang, th);
        }
    }
    /* exactly 180 degrees about an axis-aligned axis: the sign rule of w == 0 */
    double m180[9] = {1, 0, 0, 0, -1, 0, 0, 0, -1}, q[4];
    CHECK_STATUS(mr_mat3_to_quat(m180, q), MR_OK);
    CHECK(q[0] == 0.0 && q[1] == 1.0 && q[2] == 0.0 && q[3] == 0.0);
    /* validation */
    double refl[9] = {-1, 0, 0, 0, 1, 0, 0, 0, 1}, scaled[9] = {1.01, 0, 0, 0, 1, 0, 0, 0, 1};
    double shear[9] = {1, 1e-3, 0, 0, 1, 0, 0, 0, 1}, nanm[9] = {1, 0, 0, 0, 1, 0, 0, 0, NAN};
    double almost[9] = {1 + 2e-6, 0, 0, 0, 1, 0, 0, 0, 1}, ok[4];
    CHECK_STATUS(mr_mat3_to_quat(refl, q), MR_ERR_NOT_ROTATION);
    CHECK_STATUS(mr_mat3_to_quat(scaled, q), MR_ERR_NOT_ROTATION);
    CHECK_STATUS(mr_mat3_to_quat(shear, q), MR_ERR_NOT_ROTATION);
    CHECK_STATUS(mr_mat3_to_quat(nanm, q), MR_ERR_NONFINITE);
    CHECK_STATUS(mr_mat3_to_quat(NULL, q), MR_ERR_ARG);
    CHECK_STATUS(mr_mat3_check_rotation(NULL), MR_ERR_ARG);
    CHECK_STATUS(mr_mat3_to_quat(almost, ok), MR_OK); /* float-stored rotations pass */
    CHECK_NEAR(mr_quat_norm(ok), 1.0, 1e-15);
}

/* Long-double closed forms as the oracle of the exponential map. */
static void rotvec_mat_oracle(const double v[3], double m[9])
{
    long double th = sqrtl((long double)v[0] * v[0] + (long double)v[1] * v[1] +
                           (long double)v[2] * v[2]);
    long double n[3] = {v[0] / th, v[1] / th, v[2] / th};
    long double c = cosl(th), s = sinl(th), h = sinl(th / 2), k = 2 * h * h;
    m[0] = (double)(c + k * n[0] * n[0]);
    m[1] = (double)(k * n[0] * n[1] - s * n[2]);
    m[2] = (double)(k * n[0] * n[2] + s * n[1]);
    m[3] = (double)(k * n[1] * n[0] + s * n[2]);
    m[4] = (double)(c + k * n[1] * n[1]);
    m[5] = (double)(k * n[1] * n[2] - s * n[0]);
    m[6] = (double)(k * n[2] * n[0] - s * n[1]);
    m[7] = (double)(k * n[2] * n[1] + s * n[0]);
    m[8] = (double)(c + k * n[2] * n[2]);
}

static void test_exp_map_and_log_exact_near_0_and_pi(void)
{
    /* angles across the Taylor threshold, near 0 and near pi */
    const double angles[] = {1e-12, 1e-9, 1e-6, 0.5 * MR_SMALL_ANGLE, 0.999 * MR_SMALL_ANGLE,
                             1.001 * MR_SMALL_ANGLE, 1e-3, 0.3, 1.0, 2.0, 3.0,
                             MR_PI - 1e-3, MR_PI - 1e-6, MR_PI - 1e-9, MR_PI - 1e-12};
    for (size_t ia = 0; ia < sizeof angles / sizeof angles[0]; ia++) {
        for (int rep = 0; rep < 10; rep++) {
            double ax[3], th = angles[ia];
            rand_axis(ax);
            double v[3] = {th * ax[0], th * ax[1], th * ax[2]};
            double m[9], mo[9], ma[9], q[4], qa[4], mq[9];
            CHECK_STATUS(mr_rotvec_to_mat3(v, m), MR_OK);
            rotvec_mat_oracle(v, mo);
            CHECK_MSG(mat_diff(m, mo) < 1e-15, "exp map th=%g: %g", th, mat_diff(m, mo));
            CHECK_STATUS(mr_axis_angle_to_mat3(ax, th, ma), MR_OK);
            CHECK(mat_diff(ma, mo) < 1e-15);
            CHECK_STATUS(mr_rotvec_to_quat(v, q), MR_OK);
            CHECK_STATUS(mr_axis_angle_to_quat(ax, th, qa), MR_OK);
            /* two roundings; near pi |v| differs from th by rounding (ulp(pi) = 4.4e-16) */
            CHECK_MSG(check_quat_diff(q, qa) < 1e-15, "rotvec vs axis-angle quat th=%g: %g", th, check_quat_diff(q, qa));
            quat_mat_oracle(q, mq);
            CHECK(mat_diff(mq, mo) < 1e-15);
            /* log of the matrix and of the quaternion: back to v (|v| < pi) */
            double lv[3], lq[3];
            CHECK_STATUS(mr_mat3_to_rotvec(m, lv), MR_OK);
            CHECK_STATUS(mr_quat_to_rotvec(q, lq), MR_OK);
            /* the log of a matrix near pi is conditioned like 1/(pi - th) in the angle's
             * direction split; compare the rotation it gives rather than v itself there */
            double tol = th > 3.0 ? 1e-15 / (MR_PI - th) + 1e-14 : 1e-15 * (1.0 + th);
            CHECK_MSG(fabs(lv[0] - v[0]) + fabs(lv[1] - v[1]) + fabs(lv[2] - v[2]) < 3 * tol,
                      "mat log th=%.17g: %g", th,
                      fabs(lv[0] - v[0]) + fabs(lv[1] - v[1]) + fabs(lv[2] - v[2]));
            CHECK_MSG(fabs(lq[0] - v[0]) + fabs(lq[1] - v[1]) + fabs(lq[2] - v[2]) < 3e-15 * (1 + th),
                      "quat log th=%.17g: %g", th,
                      fabs(lq[0] - v[0]) + fabs(lq[1] - v[1]) + fabs(lq[2] - v[2]));
            /* Rodrigues for a vector = matrix form applied */
            double x[3] = {srand_(-1, 1), srand_(-1, 1), srand_(-1, 1)}, r[3], rm[3];
            double axs[3] = {5 * ax[0], 5 * ax[1], 5 * ax[2]}; /* non-unit axis normalized */
            CHECK_STATUS(mr_axis_angle_rotate(axs, th, x, r), MR_OK);
            mr_mat3_mul_vec3(mo, x, rm);
            CHECK(fabs(r[0] - rm[0]) + fabs(r[1] - rm[1]) + fabs(r[2] - rm[2]) < 1e-14);
            /* axis-angle back */
            double aq[3], angq;
            CHECK_STATUS(mr_quat_to_axis_angle(q, aq, &angq), MR_OK);
            CHECK_NEAR(angq, th, 1e-15 * (1 + th));
            if (th > 1e-6)
                CHECK(fabs(aq[0] - ax[0]) + fabs(aq[1] - ax[1]) + fabs(aq[2] - ax[2]) < 1e-9);
        }
    }
    /* the log at exactly pi returns the angle pi */
    double mpi[9] = {-1, 0, 0, 0, 1, 0, 0, 0, -1}, v[3], ax[3], ang;
    CHECK_STATUS(mr_mat3_to_rotvec(mpi, v), MR_OK);
    CHECK_NEAR(mr_vec3_norm(v), MR_PI, 1e-15);
    CHECK_NEAR(fabs(v[1]), MR_PI, 1e-15);
    CHECK_STATUS(mr_mat3_to_axis_angle(mpi, ax, &ang), MR_OK);
    CHECK_NEAR(ang, MR_PI, 1e-15);
    CHECK(ax[1] == 1.0);
    /* a generic 180-degree rotation */
    double axr[3], m[9], v2[3];
    rand_axis(axr);
    mr_axis_angle_to_mat3(axr, MR_PI, m);
    CHECK_STATUS(mr_mat3_to_rotvec(m, v2), MR_OK);
    CHECK_NEAR(mr_vec3_norm(v2), MR_PI, 1e-14);
    double m2[9];
    mr_rotvec_to_mat3(v2, m2);
    CHECK(mat_diff(m, m2) < 1e-14);
    /* identity: axis (0, 1, 0), angle 0 (Blender's convention) */
    double id[9], q1[4] = {1, 0, 0, 0};
    mr_mat3_identity(id);
    CHECK_STATUS(mr_mat3_to_axis_angle(id, ax, &ang), MR_OK);
    CHECK(ang == 0.0 && ax[0] == 0.0 && ax[1] == 1.0 && ax[2] == 0.0);
    CHECK_STATUS(mr_quat_to_axis_angle(q1, ax, &ang), MR_OK);
    CHECK(ang == 0.0 && ax[1] == 1.0);
    double zero3[3] = {0, 0, 0}, mz[9], qz[4];
    CHECK_STATUS(mr_rotvec_to_mat3(zero3, mz), MR_OK);
    CHECK(mat_diff(mz, id) == 0.0);
    CHECK_STATUS(mr_rotvec_to_quat(zero3, qz), MR_OK);
    CHECK(check_quat_diff(qz, q1) == 0.0);
    /* errors */
    double nan3[3] = {0, NAN, 0}, out[3], qo[4];
    CHECK_STATUS(mr_axis_angle_to_quat(zero3, 1.0, qo), MR_ERR_ZERO);
    CHECK_STATUS(mr_axis_angle_to_mat3(zero3, 1.0, m), MR_ERR_ZERO);
    CHECK_STATUS(mr_axis_angle_rotate(zero3, 1.0, ax, out), MR_ERR_ZERO);
    CHECK_STATUS(mr_axis_angle_to_quat(nan3, 1.0, qo), MR_ERR_NONFINITE);
    CHECK_STATUS(mr_axis_angle_to_quat(ax, NAN, qo), MR_ERR_NONFINITE);
    CHECK_STATUS(mr_axis_angle_rotate(ax, 1.0, nan3, out), MR_ERR_NONFINITE);
    CHECK_STATUS(mr_rotvec_to_mat3(nan3, m), MR_ERR_NONFINITE);
    CHECK_STATUS(mr_rotvec_to_quat(NULL, qo), MR_ERR_ARG);
    CHECK_STATUS(mr_mat3_to_rotvec(NULL, out), MR_ERR_ARG);
    double notrot[9] = {2, 0, 0, 0, 1, 0, 0, 0, 1};
    CHECK_STATUS(mr_mat3_to_rotvec(notrot, out), MR_ERR_NOT_ROTATION);
    CHECK_STATUS(mr_mat3_to_axis_angle(notrot, out, &ang), MR_ERR_NOT_ROTATION);
    CHECK_STATUS(mr_quat_to_axis_angle(NULL, out, &ang), MR_ERR_ARG);
}

static void test_quat_exp_log_pow_round_trip_near_0_and_pi(void)
{
    const double angles[] = {0.0, 1e-12, 1e-8, 0.5 * MR_SMALL_ANGLE, 2 * MR_SMALL_ANGLE, 0.1,
                             1.0, 2.5, MR_PI - 1e-4, MR_PI - 1e-8, MR_PI - 1e-12};
    for (size_t ia = 0; ia < sizeof angles / sizeof angles[0]; ia++) {
        for (int rep = 0; rep < 10; rep++) {
            double ax[3], phi = angles[ia]; /* phi: half the rotation angle, in [0, pi) */
            rand_axis(ax);
            double v[4] = {0.0, phi * ax[0], phi * ax[1], phi * ax[2]}, q[4], l[4];
            CHECK_STATUS(mr_quat_exp(v, q), MR_OK);
            /* oracle: [cos phi, sin phi n] in long double */
            /* the oracle from v as stored (|v| is phi only to rounding, and sin near pi
             * amplifies that) */
            long double th = sqrtl((long double)v[1] * v[1] + (long double)v[2] * v[2] +
                                   (long double)v[3] * v[3]);
            long double f = th > 0 ? sinl(th) / th : 1.0L;
            double qo[4] = {(double)cosl(th), (double)(f * v[1]), (double)(f * v[2]),
                            (double)(f * v[3])};
            CHECK_MSG(check_quat_diff(q, qo) < 3e-16,
                      "exp phi=%g: %g", phi, check_quat_diff(q, qo));
            CHECK_STATUS(mr_quat_log(q, l), MR_OK);
            double tol = phi > 3.0 ? 1e-16 / (MR_PI - phi) + 1e-15 : 1e-15;
            CHECK_MSG(check_quat_diff(l, v) < tol,
                      "log(exp) phi=%.17g: %g", phi, check_quat_diff(l, v));
            /* pow: q^t has half angle t phi about the same axis */
            double t = srand_(-2.0, 2.0), p[4], vt[4] = {0, t * v[1], t * v[2], t * v[3]}, po[4];
            CHECK_STATUS(mr_quat_pow(q, t, p), MR_OK);
            mr_quat_exp(vt, po);
            CHECK_MSG(check_quat_diff(p, po) < 1e-14,
                      "pow phi=%g: %g", phi, check_quat_diff(p, po));
            /* (q^(1/2))^2 = q */
            double h[4], hh[4];
            mr_quat_pow(q, 0.5, h);
            mr_quat_mul(h, h, hh);
            CHECK(check_quat_diff(hh, q) < 1e-15);
        }
    }
    /* general exp with a scalar part: e^w scaling */
    double g[4] = {0.7, 0.1, -0.2, 0.3}, e[4];
    CHECK_STATUS(mr_quat_exp(g, e), MR_OK);
    CHECK_NEAR(mr_quat_norm(e), exp(0.7), 1e-15);
    /* log(-1) = [0, pi, 0, 0]; log(1) = 0 */
    double m1[4] = {-1, 0, 0, 0}, one[4] = {1, 0, 0, 0}, l[4];
    CHECK_STATUS(mr_quat_log(m1, l), MR_OK);
    CHECK(l[0] == 0.0 && l[1] == MR_PI && l[2] == 0.0 && l[3] == 0.0);
    CHECK_STATUS(mr_quat_log(one, l), MR_OK);
    CHECK(l[0] == 0.0 && l[1] == 0.0 && l[2] == 0.0 && l[3] == 0.0);
    double p[4];
    CHECK_STATUS(mr_quat_pow(one, 3.7, p), MR_OK);
    CHECK(check_quat_diff(p, one) == 0.0);
}

/* A non-rotation 3x3 has its own status and text, not the quaternion one it was aliased to. */
static void test_non_rotation_matrix_has_its_own_status(void)
{
    CHECK(MR_ERR_NOT_ROTATION != MR_ERR_NOT_UNIT);
    CHECK(strcmp(mr_status_str(MR_ERR_NOT_ROTATION), mr_status_str(MR_ERR_NOT_UNIT)) != 0);
    CHECK(strstr(mr_status_str(MR_ERR_NOT_ROTATION), "rotation") != NULL);
    /* det 2 (scaled), det 1 but sheared, det -1 (a reflection), orthogonal but scaled by 0.5 */
    double scaled[9] = {2, 0, 0, 0, 1, 0, 0, 0, 1}, shear[9] = {1, 0.5, 0, 0, 1, 0, 0, 0, 1};
    double refl[9] = {0, 1, 0, 1, 0, 0, 0, 0, 1}, half[9] = {0.5, 0, 0, 0, 0.5, 0, 0, 0, 0.5};
    const double *bad[4] = {scaled, shear, refl, half};
    for (int k = 0; k < 4; k++) {
        double q[4], e[3], v[3], ang;
        CHECK_STATUS(mr_mat3_check_rotation(bad[k]), MR_ERR_NOT_ROTATION);
        CHECK_STATUS(mr_mat3_to_quat(bad[k], q), MR_ERR_NOT_ROTATION);
        CHECK_STATUS(mr_mat3_to_euler(bad[k], MR_EULER_XYZ, NULL, e, NULL), MR_ERR_NOT_ROTATION);
        CHECK_STATUS(mr_mat3_to_rotvec(bad[k], v), MR_ERR_NOT_ROTATION);
        CHECK_STATUS(mr_mat3_to_axis_angle(bad[k], v, &ang), MR_ERR_NOT_ROTATION);
    }
    double ms[18] = {1, 0, 0, 0, 1, 0, 0, 0, 1, 2, 0, 0, 0, 1, 0, 0, 0, 1}, q[8];
    size_t badi = 99;
    CHECK_STATUS(mr_mat3_to_quat_n(ms, 2, q, &badi), MR_ERR_NOT_ROTATION);
    CHECK(badi == 1);
}

/* ---------------------------------------------------------------------------------------------
 * Batches
 * ------------------------------------------------------------------------------------------- */

static void test_batches_equal_scalar_and_report_the_first_bad_index(void)
{
    enum { N = 67 }; /* blocks of four and a scalar tail */
    static double q0[4 * N], q1[4 * N], t[N], out[9 * N], e[3 * N], m[9 * N];
    for (int i = 0; i < N; i++) {
        rand_quat(q0 + 4 * i);
        rand_quat(q1 + 4 * i);
        t[i] = srand_(0, 1);
        e[3 * i] = srand_(-3, 3); e[3 * i + 1] = srand_(-3, 3); e[3 * i + 2] = srand_(-3, 3);
    }
    /* lanes needing the lerp fallback inside a block, opposite hemispheres, extrapolated t */
    memcpy(q1 + 4 * 9, q0 + 4 * 9, 4 * sizeof(double));
    for (int k = 0; k < 4; k++)
        q1[4 * 10 + k] = -q0[4 * 10 + k];
    t[11] = 1.7;
    t[12] = -0.4;
    size_t bad = 12345;
    CHECK_STATUS(mr_slerp_n(q0, q1, t, N, out, &bad), MR_OK);
    CHECK(bad == N);
    for (int i = 0; i < N; i++) {
        double r[4];
        mr_slerp(q0 + 4 * i, q1 + 4 * i, t[i], 1, r);
        CHECK_MSG(check_quat_diff(r, out + 4 * i) == 0.0, "slerp_n[%d] != slerp: %g", i,
                  check_quat_diff(r, out + 4 * i)); /* bit-identical: the same arithmetic */
    }
    /* in place: out = q0, and out = q1 */
    static double inplace[4 * N];
    memcpy(inplace, q0, sizeof inplace);
    CHECK_STATUS(mr_slerp_n(inplace, q1, t, N, inplace, NULL), MR_OK);
    CHECK(memcmp(inplace, out, sizeof inplace) == 0);
    memcpy(inplace, q1, sizeof inplace);
    CHECK_STATUS(mr_slerp_n(q0, inplace, t, N, inplace, NULL), MR_OK);
    CHECK(memcmp(inplace, out, sizeof inplace) == 0);
    for (int o = 0; o < MR_EULER_COUNT; o++) {
        CHECK_STATUS(mr_euler_to_quat_n(e, (mr_euler_order)o, N, out, &bad), MR_OK);
        for (int i = 0; i < N; i++) {
            double r[4];
            mr_euler_to_quat(e + 3 * i, (mr_euler_order)o, r);
            CHECK_MSG(check_quat_diff(r, out + 4 * i) == 0.0, "euler_to_quat_n[%d] order %d", i, o);
        }
    }
    CHECK_STATUS(mr_quat_to_mat3_n(q0, N, m, &bad), MR_OK);
    for (int i = 0; i < N; i++) {
        double r[9];
        mr_quat_to_mat3(q0 + 4 * i, r);
        CHECK(mat_diff(r, m + 9 * i) == 0.0);
    }
    CHECK_STATUS(mr_mat3_to_quat_n(m, N, out, &bad), MR_OK);
    for (int i = 0; i < N; i++)
        CHECK(quat_diff_sign(out + 4 * i, q0 + 4 * i) < TOL);
    /* make_continuous in place */
    static double c[4 * N];
    memcpy(c, q0, sizeof c);
    CHECK_STATUS(mr_quat_make_continuous_n(c, N, c, &bad), MR_OK);
    for (int i = 0; i < N; i++) {
        CHECK(quat_diff_sign(c + 4 * i, q0 + 4 * i) == 0.0);
        if (i > 0)
            CHECK(mr_quat_dot(c + 4 * i, c + 4 * (i - 1)) >= 0.0);
    }
    CHECK(check_quat_diff(c, q0) == 0.0); /* the first is kept */
    /* bad elements: reported by index, output untouched */
    for (int i = 0; i < 9 * N; i++)
        out[i] = -7.0;
    q1[4 * 17 + 2] = NAN;
    CHECK_STATUS(mr_slerp_n(q0, q1, t, N, out, &bad), MR_ERR_NONFINITE);
    CHECK(bad == 17);
    CHECK(out[0] == -7.0 && out[4 * N - 1] == -7.0);
    q1[4 * 17 + 2] = 0.0;
    t[5] = INFINITY;
    CHECK_STATUS(mr_slerp_n(q0, q1, t, N, out, &bad), MR_ERR_NONFINITE);
    CHECK(bad == 5);
    t[5] = 0.5;
    q0[4 * 30] *= 2.0;
    CHECK_STATUS(mr_quat_to_mat3_n(q0, N, out, &bad), MR_ERR_NOT_UNIT);
    CHECK(bad == 30);
    CHECK_STATUS(mr_quat_to_euler_n(q0, MR_EULER_XYZ, NULL, N, out, &bad), MR_ERR_NOT_UNIT);
    CHECK(bad == 30);
    CHECK(out[0] == -7.0);
    m[9 * 40 + 4] = 3.0;
    CHECK_STATUS(mr_mat3_to_quat_n(m, N, out, &bad), MR_ERR_NOT_ROTATION);
    CHECK(bad == 40);
    e[3 * 63 + 1] = NAN;
    CHECK_STATUS(mr_euler_to_quat_n(e, MR_EULER_ZYX, N, out, &bad), MR_ERR_NONFINITE);
    CHECK(bad == 63);
    CHECK_STATUS(mr_euler_track_to_quat_n(e, MR_EULER_ZYX, N, out, &bad), MR_ERR_NONFINITE);
    CHECK(bad == 63);
    CHECK(out[0] == -7.0);
    double zq[8] = {1, 0, 0, 0, 0, 0, 0, 0};
    CHECK_STATUS(mr_quat_make_continuous_n(zq, 2, zq, &bad), MR_ERR_ZERO);
    CHECK(bad == 1);
    /* n = 0 and NULL */
    CHECK_STATUS(mr_slerp_n(NULL, NULL, NULL, 0, NULL, &bad), MR_OK);
    CHECK(bad == 0);
    CHECK_STATUS(mr_slerp_n(q0, NULL, t, 1, out, NULL), MR_ERR_ARG);
    CHECK_STATUS(mr_euler_to_quat_n(e, MR_EULER_COUNT, 1, out, NULL), MR_ERR_ARG);
    CHECK_STATUS(mr_quat_to_euler_n(q1, MR_EULER_XYZ, NULL, 1, NULL, NULL), MR_ERR_ARG);
}

/* Huge finite inputs (issue #7): a finite rotation wherever the angle is a finite double (libm's
 * sin/cos reduce it exactly), MR_ERR_RANGE where it is not; never NaN or inf. Oracles: hypot()
 * for the angle of the scaled vector, cos/sin of it, the quaternion's own matrix. */
static void test_huge_finite_inputs_give_a_finite_rotation_or_range(void)
{
    const double v[3] = {1e160, 1e160, 0.0};
    double th = hypot(v[0], v[1]), q[4], m[9], mq[9];
    CHECK_STATUS(mr_rotvec_to_quat(v, q), MR_OK);
    CHECK_NEAR(q[0], cos(0.5 * th), 1e-15);
    CHECK_NEAR(q[1], sin(0.5 * th) * sqrt(0.5), 1e-15);
    CHECK(q[1] == q[2] && q[3] == 0.0);
    CHECK_NEAR(mr_quat_norm(q), 1.0, 1e-15);
    CHECK_STATUS(mr_rotvec_to_mat3(v, m), MR_OK);
    mr_quat_to_mat3_unchecked(q, mq);
    CHECK(mat_diff(m, mq) < 1e-14);
    /* the vector part of an exp the same way: e^0 [cos th, sin th n] */
    const double p[4] = {0.0, 1e160, 1e160, 0.0};
    double e[4];
    CHECK_STATUS(mr_quat_exp(p, e), MR_OK);
    CHECK_NEAR(e[0], cos(th), 1e-15);
    CHECK_NEAR(e[1], sin(th) * sqrt(0.5), 1e-15);
    /* no finite angle: |v| > DBL_MAX */
    const double big[3] = {DBL_MAX, DBL_MAX, 0.0};
    CHECK_STATUS(mr_rotvec_to_quat(big, q), MR_ERR_RANGE);
    CHECK_STATUS(mr_rotvec_to_mat3(big, m), MR_ERR_RANGE);
    const double pb[4] = {0.0, DBL_MAX, DBL_MAX, 0.0};
    CHECK_STATUS(mr_quat_exp(pb, e), MR_ERR_RANGE);
    /* quat_pow(q, -1e308): half angle phi = 1 about x gives the finite angle -1e308 ... */
    double q1[4] = {cos(1.0), sin(1.0), 0.0, 0.0}, r[4];
    CHECK_STATUS(mr_quat_pow(q1, -1e308, r), MR_OK);
    CHECK_NEAR(r[0], cos(1e308), 1e-15);
    CHECK_NEAR(r[1], -sin(1e308), 1e-15);
    CHECK(r[2] == 0.0 && r[3] == 0.0);
    /* ... phi = 2.5 gives -2.5e308, beyond DBL_MAX */
    double q2[4] = {cos(2.5), 0.0, sin(2.5), 0.0};
    CHECK_STATUS(mr_quat_pow(q2, -1e308, r), MR_ERR_RANGE);
    /* and a merely large exponent stays on the ordinary path: q^1e6 = rotation by 1e6 phi */
    CHECK_STATUS(mr_quat_pow(q1, 1e6, r), MR_OK);
    CHECK_NEAR(r[0], cos(1e6), 1e-9);
}

int main(void)
{
    test_quat_product_inverse_and_rotate_agree_with_the_sandwich();
    test_quat_bad_input_gets_a_status();
    test_mat3_quat_round_trip_axis_aligned_negated_and_near_180();
    test_exp_map_and_log_exact_near_0_and_pi();
    test_quat_exp_log_pow_round_trip_near_0_and_pi();
    test_huge_finite_inputs_give_a_finite_rotation_or_range();
    test_non_rotation_matrix_has_its_own_status();
    test_batches_equal_scalar_and_report_the_first_bad_index();
    return CHECK_SUMMARY();
}
