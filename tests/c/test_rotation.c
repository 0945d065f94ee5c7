/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * test_rotation.c -- the rotation core (csrc/rotation.h) against independent oracles: matrices
 * multiplied out from elementary axis rotations, long-double closed forms, quaternion sandwich
 * products, brute-force searches over the Euler solution families, and round trips.
 */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "check.h"
#include "rotation.h"


/* Tolerances of these tests: a few hundred ulps of results of size ~1. */
#define TOL 1e-12
/* Round trips through atan2/sqrt chains: still far below anything single precision could hold. */
#define TOL_RT 1e-11
/* Bounds for results a handful of roundings from exact (DBL_EPSILON ~2.2e-16): ~4.5, ~9 and ~45
 * ulps of a unit-size value; the last for chains of trigonometric calls (acos, sin, exp/log). */
#define ULP_FEW 1e-15
#define ULP_FEW2 2e-15
#define ULP_CHAIN 1e-14
/* Below this angle (rad) the constant-speed check is skipped: the step angle h * ang is then
 * within a few ulps of mr_quat_angle's own rounding near 0. */
#define SPEED_MIN_ANGLE 1e-3

/* --- deterministic random numbers (xorshift64*) --- */
static uint64_t rng_state = 0x9E3779B97F4A7C15ull;
static double urand(void) /* [0, 1) */
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return (double)((rng_state * 2685821657736338717ull) >> 11) * (1.0 / 9007199254740992.0);
}
static double srand_(double lo, double hi) { return lo + (hi - lo) * urand(); }

static void rand_quat(double q[4])
{
    double n;
    do {
        for (int i = 0; i < 4; i++)
            q[i] = srand_(-1.0, 1.0);
        n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    } while (n < 0.1 || n > 1.0);
    for (int i = 0; i < 4; i++)
        q[i] /= n;
}

static void rand_axis(double a[3])
{
    double n;
    do {
        for (int i = 0; i < 3; i++)
            a[i] = srand_(-1.0, 1.0);
        n = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    } while (n < 0.1 || n > 1.0);
    for (int i = 0; i < 3; i++)
        a[i] /= n;
}

/* --- oracles --- */

/* The elementary rotation about axis (0 = X, 1 = Y, 2 = Z), written out from the definition. */
static void axis_rot(int axis, double ang, double m[9])
{
    double c = cos(ang), s = sin(ang);
    mr_mat3_identity(m);
    int i = (axis + 1) % 3, j = (axis + 2) % 3;
    m[3 * i + i] = c;
    m[3 * i + j] = -s;
    m[3 * j + i] = s;
    m[3 * j + j] = c;
}

/* Blender's Euler storage (marey.h), written out from its definition: the index in a stored
 * triple of the angle about the k-th letter's axis: that axis for Tait-Bryan orders (stored by
 * axis, x y z), k for proper ones (stored first, middle, last). */
static int slot(const char *name, int k)
{
    return name[0] == name[2] ? k : name[k] - 'X';
}

/* The tests reason about the first, middle and last letter's angles (l[0], l[1], l[2]): these
 * move such a triple into storage and back. */
static void to_storage(const char *name, const double l[3], double e[3])
{
    for (int k = 0; k < 3; k++)
        e[slot(name, k)] = l[k];
}

static void to_letters(const char *name, const double e[3], double l[3])
{
    for (int k = 0; k < 3; k++)
        l[k] = e[slot(name, k)];
}

/* Euler matrix of a stored triple: R_third(c) R_second(b) R_first(a), a b c the letters' angles. */
static void euler_oracle(const double e[3], const char *name, double m[9])
{
    double r[9];
    mr_mat3_identity(m);
    for (int k = 0; k < 3; k++) {
        axis_rot(name[k] - 'X', e[slot(name, k)], r);
        mr_mat3_mul(r, m, m);
    }
}

/* Rotate v by the sandwich q [0, v] q* (quaternion products only). */
static void sandwich(const double q[4], const double v[3], double out[3])
{
    double p[4] = {0.0, v[0], v[1], v[2]}, c[4], t[4];
    mr_quat_conjugate(q, c);
    mr_quat_mul(q, p, t);
    mr_quat_mul(t, c, t);
    out[0] = t[1]; out[1] = t[2]; out[2] = t[3];
}

/* Matrix of q from the sandwich applied to the basis (column j = q e_j q*). */
static void quat_mat_oracle(const double q[4], double m[9])
{
    for (int j = 0; j < 3; j++) {
        double e[3] = {0, 0, 0}, r[3];
        e[j] = 1.0;
        sandwich(q, e, r);
        m[j] = r[0]; m[3 + j] = r[1]; m[6 + j] = r[2];
    }
}

static double mat_diff(const double a[9], const double b[9])
{
    double d = 0.0;
    for (int i = 0; i < 9; i++)
        d = fmax(d, fabs(a[i] - b[i]));
    return d;
}

/* |q - p| up to sign */
static double quat_diff_sign(const double q[4], const double p[4])
{
    double dp = 0.0, dm = 0.0;
    for (int i = 0; i < 4; i++) {
        dp = fmax(dp, fabs(q[i] - p[i]));
        dm = fmax(dm, fabs(q[i] + p[i]));
    }
    return fmin(dp, dm);
}

/* ================================================================================ */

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

/* ---------------------------------------------------------------------------------------------
 * Euler angles
 * ------------------------------------------------------------------------------------------- */

/* The principal ranges of the plain conversion */
static int in_principal(const double e[3], int proper, double margin)
{
    if (fabs(e[0]) > MR_PI - margin || fabs(e[2]) > MR_PI - margin)
        return 0;
    /* branch 1 is the plain answer when its |a| + |b| + |c| is the smaller (Blender's rule):
     * for Tait-Bryan when it is below 3 pi / 2, for proper orders when |a| + |c| < pi */
    if (proper)
        return e[1] > margin && e[1] < MR_PI - margin && fabs(e[0]) + fabs(e[2]) < MR_PI - margin;
    if (fabs(e[0]) + fabs(e[1]) + fabs(e[2]) > 1.5 * MR_PI - margin)
        return 0;
    return fabs(e[1]) < MR_PI / 2 - margin;
}

static void test_euler_order_names_parse_and_bad_input_gets_a_status(void)
{
    const char *names[12] = {"XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX",
                             "XYX", "XZX", "YXY", "YZY", "ZXZ", "ZYZ"};
    for (int o = 0; o < 12; o++) {
        mr_euler_order ord;
        CHECK_STATUS(mr_euler_order_parse(names[o], &ord), MR_OK);
        CHECK(ord == (mr_euler_order)o);
        CHECK(strcmp(mr_euler_order_name(ord), names[o]) == 0);
        CHECK(mr_euler_order_is_proper(ord) == (o >= 6));
    }
    mr_euler_order ord;
    CHECK_STATUS(mr_euler_order_parse("xyz", &ord), MR_ERR_ARG);
    CHECK_STATUS(mr_euler_order_parse("XXY", &ord), MR_ERR_ARG);
    CHECK_STATUS(mr_euler_order_parse("XYZW", &ord), MR_ERR_ARG);
    CHECK_STATUS(mr_euler_order_parse("", &ord), MR_ERR_ARG);
    CHECK_STATUS(mr_euler_order_parse(NULL, &ord), MR_ERR_ARG);
    CHECK_STATUS(mr_euler_order_parse("XYZ", NULL), MR_ERR_ARG);
    CHECK(mr_euler_order_name(MR_EULER_COUNT) == NULL);
    CHECK(mr_euler_order_name((mr_euler_order)-1) == NULL);
    double e[3] = {0.1, 0.2, 0.3}, m[9], q[4], c[3] = {0, 0, 0};
    CHECK_STATUS(mr_euler_to_mat3(e, MR_EULER_COUNT, m), MR_ERR_ARG);
    CHECK_STATUS(mr_euler_to_quat(e, (mr_euler_order)99, q), MR_ERR_ARG);
    CHECK_STATUS(mr_euler_compatible(e, MR_EULER_COUNT, c, c), MR_ERR_ARG);
    double en[3] = {0.1, NAN, 0.3};
    CHECK_STATUS(mr_euler_to_mat3(en, MR_EULER_XYZ, m), MR_ERR_NONFINITE);
    CHECK_STATUS(mr_euler_to_quat(en, MR_EULER_XYZ, q), MR_ERR_NONFINITE);
    CHECK_STATUS(mr_euler_to_quat(NULL, MR_EULER_XYZ, q), MR_ERR_ARG);
    mr_mat3_identity(m);
    CHECK_STATUS(mr_mat3_to_euler(m, MR_EULER_XYZ, en, e, NULL), MR_ERR_NONFINITE);
    CHECK_STATUS(mr_mat3_to_euler(m, MR_EULER_COUNT, NULL, e, NULL), MR_ERR_ARG);
    CHECK_STATUS(mr_mat3_to_euler(NULL, MR_EULER_XYZ, NULL, e, NULL), MR_ERR_ARG);
    double z[4] = {0, 0, 0, 0};
    CHECK_STATUS(mr_quat_to_euler(z, MR_EULER_XYZ, NULL, e, NULL), MR_ERR_NOT_UNIT);
    CHECK_STATUS(mr_euler_compatible(en, MR_EULER_XYZ, c, e), MR_ERR_NONFINITE);
}

/* Blender's storage pinned by Blender itself: mathutils.Euler((0.125, -0.75, 1.375),
 * order).to_quaternion() printed by Blender 3.4.1 (the angles are exact in float32, mathutils'
 * float arithmetic is within ~8 float eps of exact, the sign is mathutils'). The same stored
 * triple goes to every order, so a letter-order reading would fail all but 'XYZ'. */
static void test_euler_storage_is_blenders_by_axis(void)
{
    static const struct { const char *name; double q[4]; } mu[6] = {
        {"XYZ", {0.703206718, 0.276901603, -0.245632872, 0.607034028}},
        {"XZY", {0.732242703, -0.187069014, -0.245632872, 0.607034028}},
        {"YXZ", {0.732242703, 0.276901603, -0.245632872, 0.571673512}},
        {"YZX", {0.703206718, 0.276901603, -0.319398165, 0.571673512}},
        {"ZXY", {0.703206718, -0.187069014, -0.319398165, 0.607034028}},
        {"ZYX", {0.732242703, -0.187069014, -0.319398165, 0.571673512}},
    };
    const double e[3] = {0.125, -0.75, 1.375};
    for (int k = 0; k < 6; k++) {
        mr_euler_order o;
        double q[4], m[9], back[3];
        CHECK_STATUS(mr_euler_order_parse(mu[k].name, &o), MR_OK);
        CHECK_STATUS(mr_euler_to_quat(e, o, q), MR_OK);
        for (int i = 0; i < 4; i++)
            CHECK_MSG(fabs(q[i] - mu[k].q[i]) < 1e-6, "%s: q[%d] %.9f, mathutils %.9f",
                      mu[k].name, i, q[i], mu[k].q[i]);
        /* and back: the plain conversion returns the stored triple (inside the principal range) */
        CHECK_STATUS(mr_euler_to_mat3(e, o, m), MR_OK);
        CHECK_STATUS(mr_mat3_to_euler(m, o, NULL, back, NULL), MR_OK);
        for (int i = 0; i < 3; i++)
            CHECK_MSG(fabs(back[i] - e[i]) < 1e-12, "%s: angle %d back %.17g", mu[k].name, i,
                      back[i]);
    }
}

/* Euler -> matrix (against the product of elementary rotations), Euler -> quaternion (against
 * the matrix), and matrix -> Euler -> matrix on sweeps, in all 12 orders. */
static void test_euler_matrix_quat_round_trips_in_all_12_orders(void)
{
    for (int o = 0; o < MR_EULER_COUNT; o++) {
        const char *name = mr_euler_order_name((mr_euler_order)o);
        int proper = mr_euler_order_is_proper((mr_euler_order)o);
        double worst_m = 0, worst_q = 0, worst_rt = 0, worst_ang = 0;
        int n_principal = 0;
        for (int n = 0; n < 2000; n++) {
            double l[3], e[3]; /* the letters' angles, and stored */
            if (n < 1000) { /* a grid sweep over [-pi, pi]^3 (off the lock planes) */
                l[0] = -MR_PI + 2 * MR_PI * ((n % 10) + 0.37) / 10.0;
                l[1] = -MR_PI + 2 * MR_PI * (((n / 10) % 10) + 0.41) / 10.0;
                l[2] = -MR_PI + 2 * MR_PI * ((n / 100) + 0.53) / 10.0;
            } else {
                l[0] = srand_(-4, 4); l[1] = srand_(-4, 4); l[2] = srand_(-4, 4);
            }
            to_storage(name, l, e);
            double m[9], mo[9], q[4], mq[9], e2[3], m2[9];
            CHECK_STATUS(mr_euler_to_mat3(e, (mr_euler_order)o, m), MR_OK);
            euler_oracle(e, name, mo);
            worst_m = fmax(worst_m, mat_diff(m, mo));
            CHECK_STATUS(mr_euler_to_quat(e, (mr_euler_order)o, q), MR_OK);
            CHECK_NEAR(mr_quat_norm(q), 1.0, 1e-15);
            quat_mat_oracle(q, mq);
            worst_q = fmax(worst_q, mat_diff(mq, mo));
            int lock = -1;
            CHECK_STATUS(mr_mat3_to_euler(m, (mr_euler_order)o, NULL, e2, &lock), MR_OK);
            CHECK(lock == 0);
            euler_oracle(e2, name, m2);
            worst_rt = fmax(worst_rt, mat_diff(m, m2));
            /* away from lock and inside the principal range the angles themselves come back */
            if (in_principal(l, proper, 1e-3)) {
                n_principal++;
                for (int i = 0; i < 3; i++)
                    worst_ang = fmax(worst_ang, fabs(e2[i] - e[i]));
            }
            /* quat -> euler agrees with matrix -> euler */
            double e3[3];
            CHECK_STATUS(mr_quat_to_euler(q, (mr_euler_order)o, NULL, e3, NULL), MR_OK);
            /* (modulo 2 pi: an angle at +-pi may come out on either side) */
            double d3 = 0;
            for (int i = 0; i < 3; i++)
                d3 += fabs(remainder(e3[i] - e2[i], 2 * MR_PI));
            /* the first/last angles are conditioned like 1/|cos b| (TB) or 1/|sin b| (proper) */
            double mid = proper ? fabs(sin(l[1])) : fabs(cos(l[1]));
            CHECK_MSG(d3 < 1e-12 + 1e-15 / mid, "%s quat->euler vs mat->euler: %g", name, d3);
            /* the plain conversion's ranges */
            CHECK(fabs(e2[0]) <= MR_PI && fabs(e2[1]) <= MR_PI && fabs(e2[2]) <= MR_PI);
            if (proper)
                CHECK(fabs(e2[0]) + fabs(e2[2]) <= MR_PI + 1e-12);
            else
                CHECK(fabs(e2[0]) + fabs(e2[1]) + fabs(e2[2]) <= 1.5 * MR_PI + 1e-12);
        }
        CHECK_MSG(worst_m < TOL, "%s euler->mat vs product: %g", name, worst_m);
        CHECK_MSG(worst_q < TOL, "%s euler->quat vs matrix: %g", name, worst_q);
        CHECK_MSG(worst_rt < TOL, "%s mat->euler->mat: %g", name, worst_rt);
        CHECK_MSG(worst_ang < TOL, "%s angles back: %g", name, worst_ang);
        CHECK_MSG(n_principal > 200, "%s: too few principal samples (%d)", name, n_principal);
    }
}

/* Euler -> quaternion to the last bits: against the product of the three axis quaternions
 * (long double), including huge angles (the libm path of the sincos). */
static void test_euler_to_quat_is_exact_to_the_last_bits(void)
{
    for (int o = 0; o < MR_EULER_COUNT; o++) {
        const char *name = mr_euler_order_name((mr_euler_order)o);
        double worst = 0.0;
        for (int n = 0; n < 3000; n++) {
            double scale = n < 2500 ? 4.0 : (n < 2900 ? 3e4 : 1e6);
            double e[3] = {srand_(-scale, scale), srand_(-scale, scale), srand_(-scale, scale)};
            long double q[4] = {1, 0, 0, 0};
            for (int k = 0; k < 3; k++) { /* q = q_k q (the k-th rotation applied after) */
                int ax = name[k] - 'X';
                long double c = cosl(0.5L * e[slot(name, k)]), s = sinl(0.5L * e[slot(name, k)]);
                long double a[4] = {c, 0, 0, 0}, r[4];
                a[1 + ax] = s;
                r[0] = a[0] * q[0] - a[1] * q[1] - a[2] * q[2] - a[3] * q[3];
                r[1] = a[0] * q[1] + a[1] * q[0] + a[2] * q[3] - a[3] * q[2];
                r[2] = a[0] * q[2] - a[1] * q[3] + a[2] * q[0] + a[3] * q[1];
                r[3] = a[0] * q[3] + a[1] * q[2] - a[2] * q[1] + a[3] * q[0];
                memcpy(q, r, sizeof q);
            }
            double got[4];
            CHECK_STATUS(mr_euler_to_quat(e, (mr_euler_order)o, got), MR_OK);
            double d = 0.0;
            for (int i = 0; i < 4; i++)
                d = fmax(d, (double)fabsl(got[i] - q[i]));
            worst = fmax(worst, d);
        }
        /* sign included (same as the product: mathutils' sign). Error budget of a component
         * (values <= 1, ulp 1.1e-16): three sincos (<= 1 ulp each), two products and a sum of
         * two terms: <= ~6 ulp = 6.7e-16. (Under valgrind, whose long double is really double,
         * the oracle adds its own few ulps; measured there: <= 5.6e-16.) */
        CHECK_MSG(worst < 6.7e-16, "%s euler->quat vs long double: %g", name, worst);
    }
}

/* Within 1e-7..1e-3 of gimbal lock, and at it: the matrix must come back. */
static void test_euler_near_gimbal_lock_reproduces_the_matrix(void)
{
    for (int o = 0; o < MR_EULER_COUNT; o++) {
        const char *name = mr_euler_order_name((mr_euler_order)o);
        int proper = mr_euler_order_is_proper((mr_euler_order)o);
        double locks[2] = {proper ? 0.0 : MR_PI / 2, proper ? MR_PI : -MR_PI / 2};
        for (int L = 0; L < 2; L++) {
            for (int k = 3; k <= 13; k++) {
                for (int side = -1; side <= 1; side += 2) {
                    for (int rep = 0; rep < 5; rep++) {
                        double d = (k == 13) ? 0.0 : side * pow(10.0, -k);
                        double l[3] = {srand_(-3, 3), locks[L] + d, srand_(-3, 3)}, e[3];
                        double m[9], e2[3], m2[9];
                        to_storage(name, l, e);
                        int lock;
                        mr_euler_to_mat3(e, (mr_euler_order)o, m);
                        CHECK_STATUS(mr_mat3_to_euler(m, (mr_euler_order)o, NULL, e2, &lock), MR_OK);
                        euler_oracle(e2, name, m2);
                        /* outside the lock band exact; inside it the forced split (last angle
                         * 0) moves the matrix: the entries that depend on a and c separately
                         * carry a factor |cos b| (|sin b|), and change by at most a chord <= 2
                         * times that, so the bound is 2 |cos b| plus rounding */
                        double mid = proper ? fabs(sin(l[1])) : fabs(cos(l[1]));
                        double tol = TOL + (lock ? 2.0 * mid + 1e-15 : 0.0);
                        CHECK_MSG(mat_diff(m, m2) < tol, "%s near lock d=%g: %g", name, d,
                                  mat_diff(m, m2));
                        /* the flag: set exactly inside the band */
                        if (mid < 0.5 * MR_GIMBAL_EPS)
                            CHECK_MSG(lock == 1, "%s lock not flagged at d=%g", name, d);
                        if (mid > 2.0 * MR_GIMBAL_EPS)
                            CHECK_MSG(lock == 0, "%s lock flagged at d=%g", name, d);
                        if (lock)
                            CHECK(e2[slot(name, 2)] == 0.0); /* deterministic: the last
                                                              * letter's angle is 0 */
                        /* with the exact value as compat, near-lock inputs come back exactly
                         * (the two branches and wraps contain the original) */
                        double e3[3];
                        mr_mat3_to_euler(m, (mr_euler_order)o, e, e3, NULL);
                        if (!lock) {
                            double err = fabs(e3[0] - e[0]) + fabs(e3[1] - e[1]) + fabs(e3[2] - e[2]);
                            /* the first/last angles near lock are conditioned like 1/|d| */
                            CHECK_MSG(err < 1e-15 / fabs(d) + TOL, "%s compat near lock d=%g: %g",
                                      name, d, err);
                        }
                    }
                }
            }
        }
    }
}

/* Brute force: the L1-closest among both branches with wraps k in -3..3 for each angle (stored
 * triples; the branches are formed on the letters' angles). */
static double closest_brute(const double es[3], const char *name, const double cs[3])
{
    int proper = name[0] == name[2];
    double e[3], compat[3];
    to_letters(name, es, e);
    to_letters(name, cs, compat);
    double best = INFINITY;
    for (int br = 0; br < 2; br++) {
        double b[3] = {e[0], e[1], e[2]};
        if (br) {
            b[0] += MR_PI;
            b[1] = proper ? -b[1] : MR_PI - b[1];
            b[2] += MR_PI;
        }
        for (int i = -3; i <= 3; i++)
            for (int j = -3; j <= 3; j++)
                for (int k = -3; k <= 3; k++) {
                    double d = fabs(b[0] + 2 * MR_PI * i - compat[0]) +
                               fabs(b[1] + 2 * MR_PI * j - compat[1]) +
                               fabs(b[2] + 2 * MR_PI * k - compat[2]);
                    best = fmin(best, d);
                }
    }
    return best;
}

static void test_compatible_euler_is_the_closest_triple(void)
{
    for (int o = 0; o < MR_EULER_COUNT; o++) {
        const char *name = mr_euler_order_name((mr_euler_order)o);
        for (int n = 0; n < 500; n++) {
            double e[3] = {srand_(-MR_PI, MR_PI), srand_(-MR_PI, MR_PI), srand_(-MR_PI, MR_PI)};
            double compat[3] = {srand_(-8, 8), srand_(-8, 8), srand_(-8, 8)};
            double m[9], r[3], mr_[9];
            mr_euler_to_mat3(e, (mr_euler_order)o, m);
            CHECK_STATUS(mr_mat3_to_euler(m, (mr_euler_order)o, compat, r, NULL), MR_OK);
            euler_oracle(r, name, mr_);
            CHECK(mat_diff(m, mr_) < 1e-11);
            double got = fabs(r[0] - compat[0]) + fabs(r[1] - compat[1]) + fabs(r[2] - compat[2]);
            double want = closest_brute(e, name, compat);
            CHECK_MSG(fabs(got - want) < 1e-9, "%s compat: %.15g vs brute %.15g", name, got, want);
            /* euler_compatible: the same from angles */
            double r2[3];
            CHECK_STATUS(mr_euler_compatible(e, (mr_euler_order)o, compat, r2), MR_OK);
            CHECK(fabs(r2[0] - r[0]) + fabs(r2[1] - r[1]) + fabs(r2[2] - r[2]) < 1e-9);
            /* compat a small perturbation of angles outside the principal range: get them back */
            double big[3] = {e[0] + 2 * MR_PI * (n % 3 - 1), e[1] + 2 * MR_PI * ((n / 3) % 3 - 1),
                             e[2] + 4 * MR_PI};
            double near[3] = {big[0] + 1e-3, big[1] - 1e-3, big[2] + 2e-3}, r3[3];
            mr_euler_to_mat3(big, (mr_euler_order)o, m);
            mr_mat3_to_euler(m, (mr_euler_order)o, near, r3, NULL);
            CHECK_MSG(fabs(r3[0] - big[0]) + fabs(r3[1] - big[1]) + fabs(r3[2] - big[2]) < 1e-9,
                      "%s big angles not recovered", name);
        }
    }
    /* the seed's problem: [pi, 0, 0] and [0, pi, pi] are one matrix ('XYZ'); compat picks */
    double a[3] = {MR_PI, 0, 0}, b[3] = {0, MR_PI, MR_PI}, ma[9], mb[9], r[3];
    mr_euler_to_mat3(a, MR_EULER_XYZ, ma);
    mr_euler_to_mat3(b, MR_EULER_XYZ, mb);
    CHECK(mat_diff(ma, mb) < 1e-15);
    double ca[3] = {3.0, 0.1, -0.1}, cb[3] = {0.1, 3.0, 3.0};
    mr_mat3_to_euler(ma, MR_EULER_XYZ, ca, r, NULL);
    CHECK(fabs(r[0] - MR_PI) + fabs(r[1]) + fabs(r[2]) < 1e-12);
    mr_mat3_to_euler(ma, MR_EULER_XYZ, cb, r, NULL);
    CHECK(fabs(r[0]) + fabs(r[1] - MR_PI) + fabs(r[2] - MR_PI) < 1e-12);
    /* identity vs [pi, pi, pi]: same matrix, compat decides */
    double cpi[3] = {3.1, 3.1, 3.1}, id[9];
    mr_mat3_identity(id);
    mr_mat3_to_euler(id, MR_EULER_XYZ, cpi, r, NULL);
    CHECK(fabs(r[0] - MR_PI) + fabs(r[1] - MR_PI) + fabs(r[2] - MR_PI) < 1e-12);
    /* in gimbal lock with compat: the determined combination split evenly from compat */
    for (int o = 0; o < MR_EULER_COUNT; o++) {
        const char *name = mr_euler_order_name((mr_euler_order)o);
        int proper = mr_euler_order_is_proper((mr_euler_order)o);
        for (int n = 0; n < 50; n++) {
            double l[3] = {srand_(-3, 3), proper ? (n % 2 ? MR_PI : 0.0) : (n % 2 ? MR_PI / 2 : -MR_PI / 2),
                           srand_(-3, 3)};
            double lc[3] = {l[0] + srand_(-0.5, 0.5), l[1] + srand_(-0.1, 0.1),
                            l[2] + srand_(-0.5, 0.5)};
            double e[3], compat[3], m[9], rs[3], r2[3], m2[9];
            int lock;
            to_storage(name, l, e);
            to_storage(name, lc, compat);
            mr_euler_to_mat3(e, (mr_euler_order)o, m);
            mr_mat3_to_euler(m, (mr_euler_order)o, compat, rs, &lock);
            CHECK(lock == 1);
            euler_oracle(rs, name, m2);
            CHECK(mat_diff(m, m2) < 1e-12);
            /* first and last letters' angles from here on */
            to_letters(name, rs, r2);
            memcpy(e, l, sizeof e);
            memcpy(compat, lc, sizeof compat);
            /* the split is even: |a - a0| == |c - c0| */
            CHECK_NEAR(fabs(r2[0] - compat[0]), fabs(r2[2] - compat[2]), 1e-9);
            /* and no farther than the original triple (which is one solution) */
            double dr = fabs(r2[0] - compat[0]) + fabs(r2[2] - compat[2]);
            double de = fabs(e[0] - compat[0]) + fabs(e[2] - compat[2]);
            CHECK_MSG(dr <= de + 1e-9, "%s lock compat farther: %g > %g", name, dr, de);
        }
    }
}

static void test_euler_track_round_trip_has_no_flips_or_jumps(void)
{
    /* A smooth Euler track through and beyond gimbal lock and past +-pi: to quaternions
     * (sign-continuous) and back (compatible) reproduces the track. Steps avoid exact lock. */
    enum { N = 400 };
    static double e[N * 3], q[N * 4], back[N * 3];
    for (int o = 0; o < MR_EULER_COUNT; o++) {
        const char *name = mr_euler_order_name((mr_euler_order)o);
        int proper = mr_euler_order_is_proper((mr_euler_order)o);
        for (int i = 0; i < N; i++) {
            double t = i / (double)(N - 1);
            double l[3] = {-1.0 + 9.0 * t,                                  /* past pi and 2 pi */
                           (proper ? 0.0 : MR_PI / 2) + 1.3 * sin(7.1 * t + 0.1), /* crosses lock */
                           2.0 - 5.0 * t * t};
            to_storage(name, l, e + 3 * i);
        }
        size_t bad = 99;
        CHECK_STATUS(mr_euler_track_to_quat_n(e, (mr_euler_order)o, N, q, &bad), MR_OK);
        CHECK(bad == N);
        for (int i = 1; i < N; i++)
            CHECK_MSG(mr_quat_dot(q + 4 * i, q + 4 * (i - 1)) >= 0.0, "%s sign jump at %d", name, i);
        CHECK_STATUS(mr_quat_track_to_euler_n(q, (mr_euler_order)o, e, N, back, &bad), MR_OK);
        double worst = 0;
        for (int i = 0; i < 3 * N; i++)
            worst = fmax(worst, fabs(back[i] - e[i]));
        /* near the lock crossings the first/last angles are conditioned like 1/cos(b) */
        CHECK_MSG(worst < 1e-8, "%s track round trip: %g", name, worst);
        /* without compat frame 0 is plain, and still no jumps afterwards */
        CHECK_STATUS(mr_quat_to_euler_n(q, (mr_euler_order)o, NULL, N, back, &bad), MR_OK);
        double maxstep = 0;
        for (int i = 1; i < N; i++)
            for (int k = 0; k < 3; k++)
                maxstep = fmax(maxstep, fabs(back[3 * i + k] - back[3 * (i - 1) + k]));
        CHECK_MSG(maxstep < 0.2, "%s compatible track jumps by %g", name, maxstep);
    }
}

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
    test_euler_order_names_parse_and_bad_input_gets_a_status();
    test_euler_storage_is_blenders_by_axis();
    test_euler_matrix_quat_round_trips_in_all_12_orders();
    test_euler_to_quat_is_exact_to_the_last_bits();
    test_euler_near_gimbal_lock_reproduces_the_matrix();
    test_compatible_euler_is_the_closest_triple();
    test_euler_track_round_trip_has_no_flips_or_jumps();
    test_slerp_ends_constant_speed_and_both_forms_agree();
    test_squad_interpolates_keys_and_is_slerp_on_a_geodesic();
    test_squad_with_exactly_opposite_keys_does_not_fail();
    test_non_rotation_matrix_has_its_own_status();
    test_batches_equal_scalar_and_report_the_first_bad_index();
    return CHECK_SUMMARY();
}
