/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * test_interp.c -- cubic from constraints, Hermite, tangents, Bezier handles and keyed tracks
 * (csrc/interp.h) against independent computations: constraints re-evaluated, central finite
 * differences, de Casteljau on the Bezier points, closed-form tangents, and a geodesic track.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "check.h"
#include "interp.h"
#include "rotation.h"


/* ~45 ulps of a unit-size value (DBL_EPSILON ~2.2e-16): chains of slerps and logs. */
#define ULP_CHAIN 1e-14
/* C1 check of the quaternion spline by one-sided differences of step C1_STEP (in key time) on
 * each side of a key: their truncation error is O(C1_STEP * |q''|), ~1e-5 here, so a velocity
 * jump below C1_JUMP_TOL is continuity; a real kink (uniform squad on non-uniform keys) jumps by
 * more than NOT_C1_JUMP, which is what shows the check can fail. */
#define C1_STEP 1e-5
#define C1_JUMP_TOL 1e-3
#define NOT_C1_JUMP 1e-1

static uint64_t rng_state = 0x2545F4914F6CDD1Dull;
static double urand(void)
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return (double)((rng_state * 2685821657736338717ull) >> 11) * (1.0 / 9007199254740992.0);
}
static double srand_(double lo, double hi) { return lo + (hi - lo) * urand(); }

/* ---------------------------------------------------------------------------------------------
 * Cubic from constraints
 * ------------------------------------------------------------------------------------------- */

static void test_cubic_reproduces_constraints(void)
{
    int solved = 0;
    for (int n = 0; n < 500; n++) {
        mr_cubic_constraint c[4];
        /* distinct u for value constraints; derivative orders mixed */
        for (int i = 0; i < 4; i++) {
            c[i].u = i + srand_(-0.4, 0.4);
            c[i].deriv = (n % 4 == 0) ? 0 : (int)(urand() * 4.0);
            c[i].value = srand_(-5, 5);
        }
        double a[4];
        mr_status st = mr_cubic_from_constraints(c, a);
        if (st == MR_ERR_SINGULAR)
            continue; /* e.g. two constraints on the 3rd derivative: checked below */
        CHECK_STATUS(st, MR_OK);
        solved++;
        for (int i = 0; i < 4; i++) {
            double got = mr_cubic_eval_deriv(a, c[i].deriv, c[i].u);
            CHECK_MSG(fabs(got - c[i].value) < 1e-10 * (1 + fabs(c[i].value)),
                      "constraint %d (u %g, d%d): %.17g vs %.17g", i, c[i].u, c[i].deriv, got,
                      c[i].value);
        }
    }
    CHECK_MSG(solved > 250, "too few regular constraint sets: %d", solved);
    /* the Hermite conditions give the Hermite cubic */
    for (int n = 0; n < 50; n++) {
        double p0 = srand_(-3, 3), m0 = srand_(-3, 3), p1 = srand_(-3, 3), m1 = srand_(-3, 3);
        mr_cubic_constraint c[4] = {{0.0, 0, p0}, {0.0, 1, m0}, {1.0, 0, p1}, {1.0, 1, m1}};
        double a[4];
        CHECK_STATUS(mr_cubic_from_constraints(c, a), MR_OK);
        for (int k = 0; k <= 10; k++) {
            double u = k / 10.0;
            CHECK_NEAR(mr_cubic_eval(a, u), mr_hermite(p0, m0, p1, m1, u), 1e-13);
        }
    }
    /* value, slope, curvature and jerk at one point: the Taylor coefficients */
    mr_cubic_constraint t[4] = {{2.0, 0, 1.0}, {2.0, 1, -1.0}, {2.0, 2, 4.0}, {2.0, 3, 6.0}};
    double a[4];
    CHECK_STATUS(mr_cubic_from_constraints(t, a), MR_OK);
    /* p(u) = 1 - (u-2) + 2 (u-2)^2 + (u-2)^3, expanded: a0 = 1+2+8-8 = 3, a1 = -1-8+12 = 3,
     * a2 = 2-6 = -4, a3 = 1 */
    CHECK_NEAR(a[0], 3.0, 1e-12);
    CHECK_NEAR(a[1], 3.0, 1e-12);
    CHECK_NEAR(a[2], -4.0, 1e-12);
    CHECK_NEAR(a[3], 1.0, 1e-12);
}

static void test_cubic_rejects_singular_sets(void)
{
    double a[4] = {7, 7, 7, 7};
    mr_cubic_constraint same_u[4] = {{0.5, 0, 1.0}, {0.5, 0, 2.0}, {0.0, 0, 0.0}, {1.0, 0, 0.0}};
    CHECK_STATUS(mr_cubic_from_constraints(same_u, a), MR_ERR_SINGULAR);
    CHECK(a[0] == 7.0); /* untouched */
    mr_cubic_constraint jerk[4] = {{0.0, 3, 1.0}, {1.0, 3, 1.0}, {2.0, 3, 1.0}, {3.0, 3, 1.0}};
    CHECK_STATUS(mr_cubic_from_constraints(jerk, a), MR_ERR_SINGULAR);
    mr_cubic_constraint curv[4] = {{0.0, 2, 1.0}, {1.0, 2, 1.0}, {2.0, 2, 1.0}, {0.0, 0, 1.0}};
    CHECK_STATUS(mr_cubic_from_constraints(curv, a), MR_ERR_SINGULAR); /* 3 on a line */
    mr_cubic_constraint close[4] = {{0.5, 0, 1.0}, {0.5 + 1e-14, 0, 2.0}, {0.0, 0, 0.0}, {1.0, 0, 0.0}};
    CHECK_STATUS(mr_cubic_from_constraints(close, a), MR_ERR_SINGULAR);
    mr_cubic_constraint ok[4] = {{0.5, 0, 1.0}, {0.5 + 1e-3, 0, 2.0}, {0.0, 0, 0.0}, {1.0, 0, 0.0}};
    CHECK_STATUS(mr_cubic_from_constraints(ok, a), MR_OK);
    mr_cubic_constraint bad[4] = {{0.0, 4, 1.0}, {1.0, 0, 1.0}, {2.0, 0, 1.0}, {3.0, 0, 1.0}};
    CHECK_STATUS(mr_cubic_from_constraints(bad, a), MR_ERR_ARG);
    bad[0].deriv = -1;
    CHECK_STATUS(mr_cubic_from_constraints(bad, a), MR_ERR_ARG);
    mr_cubic_constraint nan_[4] = {{NAN, 0, 1.0}, {1.0, 0, 1.0}, {2.0, 0, 1.0}, {3.0, 0, 1.0}};
    CHECK_STATUS(mr_cubic_from_constraints(nan_, a), MR_ERR_NONFINITE);
    nan_[0].u = 0.0;
    nan_[2].value = INFINITY;
    CHECK_STATUS(mr_cubic_from_constraints(nan_, a), MR_ERR_NONFINITE);
    CHECK_STATUS(mr_cubic_from_constraints(NULL, a), MR_ERR_ARG);
    CHECK_STATUS(mr_cubic_from_constraints(ok, NULL), MR_ERR_ARG);
}

/* ---------------------------------------------------------------------------------------------
 * Hermite and Bezier
 * ------------------------------------------------------------------------------------------- */

static void test_hermite_end_values_and_end_tangents(void)
{
    for (int n = 0; n < 200; n++) {
        double p0 = srand_(-3, 3), m0 = srand_(-3, 3), p1 = srand_(-3, 3), m1 = srand_(-3, 3);
        CHECK_NEAR(mr_hermite(p0, m0, p1, m1, 0.0), p0, 1e-15);
        CHECK_NEAR(mr_hermite(p0, m0, p1, m1, 1.0), p1, 1e-14);
        CHECK_NEAR(mr_hermite_deriv(p0, m0, p1, m1, 0.0), m0, 1e-15);
        CHECK_NEAR(mr_hermite_deriv(p0, m0, p1, m1, 1.0), m1, 1e-14);
        /* the derivative against a central difference (error ~h^2 |p'''| + eps/h) */
        double h = 1e-5;
        for (int k = 0; k <= 4; k++) {
            double u = 0.1 + 0.2 * k;
            double fd = (mr_hermite(p0, m0, p1, m1, u + h) - mr_hermite(p0, m0, p1, m1, u - h)) / (2 * h);
            CHECK_NEAR(mr_hermite_deriv(p0, m0, p1, m1, u), fd, 1e-8);
        }
        /* end tangents by one-sided differences of the values */
        double fd0 = (mr_hermite(p0, m0, p1, m1, h) - p0) / h;
        double fd1 = (p1 - mr_hermite(p0, m0, p1, m1, 1.0 - h)) / h;
        CHECK_NEAR(fd0, m0, 1e-4 * (1 + fabs(p0) + fabs(p1) + fabs(m0) + fabs(m1))); /* O(h |p''|) */
        CHECK_NEAR(fd1, m1, 1e-4 * (1 + fabs(p0) + fabs(p1) + fabs(m0) + fabs(m1)));
    }
    double h[4];
    mr_hermite_basis(0.37, h);
    CHECK_NEAR(h[0] + h[2], 1.0, 1e-15); /* partition of unity of the position basis */
}

static double bezier_decasteljau(const double p[4], double s)
{
    double a = p[0] + s * (p[1] - p[0]), b = p[1] + s * (p[2] - p[1]), c = p[2] + s * (p[3] - p[2]);
    double d = a + s * (b - a), e = b + s * (c - b);
    return d + s * (e - d);
}

static void test_bezier_handles_give_the_hermite_curve(void)
{
    for (int n = 0; n < 100; n++) {
        double t0 = srand_(-5, 5), t1 = t0 + srand_(0.1, 4);
        double p0 = srand_(-3, 3), m0 = srand_(-3, 3), p1 = srand_(-3, 3), m1 = srand_(-3, 3);
        double b[8];
        CHECK_STATUS(mr_hermite_to_bezier(t0, p0, m0, t1, p1, m1, b), MR_OK);
        double bt[4] = {b[0], b[2], b[4], b[6]}, bv[4] = {b[1], b[3], b[5], b[7]};
        double dt = t1 - t0;
        for (int k = 0; k <= 8; k++) {
            double s = k / 8.0;
            /* handles at thirds: Bezier time is linear in s */
            CHECK_NEAR(bezier_decasteljau(bt, s), t0 + s * dt, 1e-13);
            CHECK_NEAR(bezier_decasteljau(bv, s), mr_hermite(p0, m0 * dt, p1, m1 * dt, s), 1e-12);
        }
    }
}

/* ---------------------------------------------------------------------------------------------
 * Tangents and scalar tracks
 * ------------------------------------------------------------------------------------------- */

static void test_tangents_match_their_closed_forms(void)
{
    double t[5] = {0.0, 0.5, 2.0, 2.5, 4.0}, p[5], m[5];
    for (int i = 0; i < 5; i++)
        p[i] = t[i] * t[i]; /* p = t^2 on non-uniform keys */
    CHECK_STATUS(mr_tangents(t, p, 5, MR_TANGENT_CATMULL_ROM, 0.0, m), MR_OK);
    /* for t^2, (p_{i+1} - p_{i-1})/(t_{i+1} - t_{i-1}) = t_{i+1} + t_{i-1} */
    for (int i = 1; i < 4; i++)
        CHECK_NEAR(m[i], t[i + 1] + t[i - 1], 1e-14);
    CHECK_NEAR(m[0], t[1] + t[0], 1e-14); /* one-sided at the ends */
    CHECK_NEAR(m[4], t[4] + t[3], 1e-14);
    CHECK_STATUS(mr_tangents(t, p, 5, MR_TANGENT_FINITE, 0.0, m), MR_OK);
    for (int i = 1; i < 4; i++) /* mean of one-sided slopes (t_{i-1} + t_i + t_i + t_{i+1})/2 */
        CHECK_NEAR(m[i], 0.5 * (t[i - 1] + 2 * t[i] + t[i + 1]), 1e-14);
    CHECK_STATUS(mr_tangents(t, p, 5, MR_TANGENT_CARDINAL, 0.25, m), MR_OK);
    for (int i = 1; i < 4; i++)
        CHECK_NEAR(m[i], 0.75 * (t[i + 1] + t[i - 1]), 1e-14);
    CHECK_STATUS(mr_tangents(t, p, 5, MR_TANGENT_CARDINAL, 1.0, m), MR_OK);
    CHECK(m[0] == 0.0 && m[2] == 0.0 && m[4] == 0.0);
    /* a line: every kind gives its slope */
    double l[5];
    for (int i = 0; i < 5; i++)
        l[i] = 3.0 * t[i] - 1.0;
    for (int k = 0; k < 2; k++) {
        CHECK_STATUS(mr_tangents(t, l, 5, (mr_tangent_kind)k, 0.0, m), MR_OK);
        for (int i = 0; i < 5; i++)
            CHECK_NEAR(m[i], 3.0, 1e-14);
    }
    CHECK_STATUS(mr_tangents(t, l, 1, MR_TANGENT_FINITE, 0.0, m), MR_OK);
    CHECK(m[0] == 0.0);
    /* names */
    mr_tangent_kind kind;
    CHECK_STATUS(mr_tangent_kind_parse("catmull_rom", &kind), MR_OK);
    CHECK(kind == MR_TANGENT_CATMULL_ROM);
    CHECK_STATUS(mr_tangent_kind_parse("cardinal", &kind), MR_OK);
    CHECK_STATUS(mr_tangent_kind_parse("finite", &kind), MR_OK);
    CHECK(strcmp(mr_tangent_kind_name(kind), "finite") == 0);
    CHECK_STATUS(mr_tangent_kind_parse("bezier", &kind), MR_ERR_ARG);
    CHECK_STATUS(mr_tangent_kind_parse(NULL, &kind), MR_ERR_ARG);
    CHECK(mr_tangent_kind_name(MR_TANGENT_COUNT) == NULL);
    /* errors */
    double bad_t[3] = {0.0, 1.0, 1.0}, v[3] = {0, 1, 2};
    CHECK_STATUS(mr_tangents(bad_t, v, 3, MR_TANGENT_FINITE, 0.0, m), MR_ERR_RANGE);
    double nan_t[3] = {0.0, NAN, 2.0};
    CHECK_STATUS(mr_tangents(nan_t, v, 3, MR_TANGENT_FINITE, 0.0, m), MR_ERR_NONFINITE);
    CHECK_STATUS(mr_tangents(t, v, 0, MR_TANGENT_FINITE, 0.0, m), MR_ERR_ARG);
    CHECK_STATUS(mr_tangents(t, v, 3, MR_TANGENT_COUNT, 0.0, m), MR_ERR_ARG);
    CHECK_STATUS(mr_tangents(t, v, 3, MR_TANGENT_CARDINAL, NAN, m), MR_ERR_NONFINITE);
    CHECK_STATUS(mr_tangents(NULL, v, 3, MR_TANGENT_FINITE, 0.0, m), MR_ERR_ARG);
}

static void test_track_passes_through_keys_is_c1_and_clamps(void)
{
    enum { K = 7, M = 400 };
    double t[K], p[K], at[M], out[M], out2[M];
    double acc = 0.0;
    for (int i = 0; i < K; i++) {
        acc += srand_(0.2, 1.5); /* non-uniform */
        t[i] = acc;
        p[i] = srand_(-2, 2);
    }
    for (int kind = 0; kind < MR_TANGENT_COUNT; kind++) {
        /* through the keys */
        CHECK_STATUS(mr_track_eval(t, p, K, (mr_tangent_kind)kind, 0.3, t, K, out, NULL), MR_OK);
        for (int i = 0; i < K; i++)
            CHECK_NEAR(out[i], p[i], 1e-14);
        /* C1 at interior keys: one-sided slopes on both sides agree with the tangent */
        double m[K];
        mr_tangents(t, p, K, (mr_tangent_kind)kind, 0.3, m);
        for (int i = 1; i < K - 1; i++) {
            double h = 1e-6, x[3] = {t[i] - h, t[i], t[i] + h}, y[3];
            mr_track_eval(t, p, K, (mr_tangent_kind)kind, 0.3, x, 3, y, NULL);
            CHECK_NEAR((y[1] - y[0]) / h, m[i], 1e-4);
            CHECK_NEAR((y[2] - y[1]) / h, m[i], 1e-4);
        }
        /* clamped outside; unsorted queries give the same values as sorted ones */
        for (int j = 0; j < M; j++)
            at[j] = t[0] - 1.0 + (t[K - 1] - t[0] + 2.0) * j / (M - 1.0);
        size_t bad = 77;
        CHECK_STATUS(mr_track_eval(t, p, K, (mr_tangent_kind)kind, 0.3, at, M, out, &bad), MR_OK);
        CHECK(bad == M);
        CHECK(out[0] == p[0] && out[M - 1] == p[K - 1]);
        double rev[M];
        for (int j = 0; j < M; j++)
            rev[j] = at[M - 1 - j];
        mr_track_eval(t, p, K, (mr_tangent_kind)kind, 0.3, rev, M, out2, NULL);
        for (int j = 0; j < M; j++)
            CHECK(out2[M - 1 - j] == out[j]);
    }
    /* a line is reproduced exactly by Catmull-Rom (tangents = slope) */
    double l[K];
    for (int i = 0; i < K; i++)
        l[i] = 2.0 * t[i] + 1.0;
    double x[5] = {t[0] + 0.1, t[1] + 0.05, t[3] - 0.01, t[5] + 0.2, t[K - 1] - 1e-3}, y[5];
    mr_track_eval(t, l, K, MR_TANGENT_CATMULL_ROM, 0.0, x, 5, y, NULL);
    for (int j = 0; j < 5; j++)
        CHECK_NEAR(y[j], 2.0 * x[j] + 1.0, 1e-13);
    /* errors: reported with the index */
    size_t bad = 0;
    at[123] = NAN;
    for (int j = 0; j < M; j++)
        out[j] = -9.0;
    CHECK_STATUS(mr_track_eval(t, p, K, MR_TANGENT_FINITE, 0.0, at, M, out, &bad), MR_ERR_NONFINITE);
    CHECK(bad == 123);
    CHECK(out[0] == -9.0);
    double tt[3] = {0, 2, 1}, pp[3] = {0, 0, 0};
    CHECK_STATUS(mr_track_eval(tt, pp, 3, MR_TANGENT_FINITE, 0.0, x, 1, y, &bad), MR_ERR_RANGE);
    CHECK(bad == 2);
    CHECK_STATUS(mr_track_eval(t, p, 0, MR_TANGENT_FINITE, 0.0, x, 1, y, &bad), MR_ERR_ARG);
    CHECK_STATUS(mr_track_eval(t, p, K, MR_TANGENT_FINITE, 0.0, NULL, 1, y, &bad), MR_ERR_ARG);
    CHECK_STATUS(mr_track_eval(t, p, K, MR_TANGENT_FINITE, 0.0, NULL, 0, NULL, &bad), MR_OK);
    /* one key: constant */
    CHECK_STATUS(mr_track_eval(t, p, 1, MR_TANGENT_FINITE, 0.0, x, 5, y, NULL), MR_OK);
    CHECK(y[0] == p[0] && y[4] == p[0]);
}

/* ---------------------------------------------------------------------------------------------
 * Quaternion tracks
 * ------------------------------------------------------------------------------------------- */

/* Body angular velocity (quaternion-log units per time) from a one-sided difference. */
static void body_velocity(const double a[4], const double b[4], double h, double v[3])
{
    double c[4], d[4], l[4];
    mr_quat_conjugate(a, c);
    mr_quat_mul(c, b, d);
    double n = mr_quat_norm(d);
    for (int i = 0; i < 4; i++)
        d[i] /= n;
    mr_quat_log(d, l);
    v[0] = l[1] / h; v[1] = l[2] / h; v[2] = l[3] / h;
}

static double vdiff(const double a[3], const double b[3])
{
    return fabs(a[0] - b[0]) + fabs(a[1] - b[1]) + fabs(a[2] - b[2]);
}

static void test_quat_track_is_c1_at_nonuniform_keys(void)
{
    enum { K = 8 };
    double t[K], q[4 * K];
    double acc = 0.0;
    for (int i = 0; i < K; i++) {
        acc += (i % 2) ? 0.3 : 1.7; /* strongly non-uniform */
        t[i] = acc;
        double ax[3] = {srand_(-1, 1), srand_(-1, 1), srand_(-1, 1)};
        mr_axis_angle_to_quat(ax, srand_(0.2, 1.2), q + 4 * i);
        if (i > 0) { /* keys that wander: each a rotation away from the previous */
            double r[4];
            mr_quat_mul(q + 4 * i, q + 4 * (i - 1), r);
            memcpy(q + 4 * i, r, sizeof r);
        }
    }
    mr_quat_make_continuous_n(q, K, q, NULL);
    double out[4 * K];
    CHECK_STATUS(mr_quat_track_eval(t, q, K, t, K, out, NULL), MR_OK);
    for (int i = 0; i < K; i++)
        CHECK_MSG(check_quat_diff(out + 4 * i, q + 4 * i) < ULP_CHAIN, "key %d not interpolated", i);
    /* velocities from both sides of each interior key: the one-sided differences estimate the
     * velocity at t_i -+ h/2, so they agree to O(h) exactly when the curve is C1; a corner
     * would leave an O(1) jump. */
    double h = C1_STEP, worst = 0.0, worst_squad = 0.0;
    for (int i = 1; i < K - 1; i++) {
        double x[3] = {t[i] - h, t[i], t[i] + h}, y[12], vl[3], vr[3];
        CHECK_STATUS(mr_quat_track_eval(t, q, K, x, 3, y, NULL), MR_OK);
        body_velocity(y, y + 4, h, vl);
        body_velocity(y + 4, y + 8, h, vr);
        worst = fmax(worst, vdiff(vl, vr));
        /* the same test on Shoemake's uniform squad controls (C1 only for uniform times):
         * it must detect the corner, or the test above proves nothing */
        double s_prev[4], s_i[4], s_next[4], yl[4], yr[4], ul[3], ur[3];
        mr_squad_control(q + 4 * (i - 1), q + 4 * i, q + 4 * (i + 1), s_i);
        if (i >= 2)
            mr_squad_control(q + 4 * (i - 2), q + 4 * (i - 1), q + 4 * i, s_prev);
        else
            memcpy(s_prev, q + 4 * (i - 1), sizeof s_prev);
        if (i + 2 < K)
            mr_squad_control(q + 4 * i, q + 4 * (i + 1), q + 4 * (i + 2), s_next);
        else
            memcpy(s_next, q + 4 * (i + 1), sizeof s_next);
        double dl = t[i] - t[i - 1], dr = t[i + 1] - t[i];
        mr_squad(q + 4 * (i - 1), s_prev, s_i, q + 4 * i, 1.0 - h / dl, yl);
        mr_squad(q + 4 * i, s_i, s_next, q + 4 * (i + 1), h / dr, yr);
        body_velocity(yl, q + 4 * i, h, ul);
        body_velocity(q + 4 * i, yr, h, ur);
        worst_squad = fmax(worst_squad, vdiff(ul, ur));
    }
    printf("C1 check: velocity jump %.3g (ours) vs %.3g (uniform squad)\n", worst, worst_squad);
    CHECK_MSG(worst < C1_JUMP_TOL, "quaternion spline not C1: velocity jump %g", worst);
    CHECK_MSG(worst_squad > NOT_C1_JUMP, "uniform squad on non-uniform keys looked C1 (%g)", worst_squad);
    /* unit everywhere, and continuous in between */
    enum { M = 1000 };
    static double at[M], o[4 * M];
    for (int j = 0; j < M; j++)
        at[j] = t[0] + (t[K - 1] - t[0]) * j / (M - 1.0);
    CHECK_STATUS(mr_quat_track_eval(t, q, K, at, M, o, NULL), MR_OK);
    double maxstep = 0.0;
    for (int j = 0; j < M; j++) {
        CHECK_NEAR(mr_quat_norm(o + 4 * j), 1.0, ULP_CHAIN);
        if (j > 0)
            maxstep = fmax(maxstep, check_quat_diff(o + 4 * j, o + 4 * (j - 1)));
    }
    CHECK_MSG(maxstep < 0.05, "quaternion track jumps by %g", maxstep);
}

static void test_quat_track_reproduces_a_geodesic(void)
{
    /* keys sampled from q(t) = exp(t w) q0 at non-uniform times: the spline is that curve */
    enum { K = 6 };
    double w[3] = {0.3, -0.2, 0.5}, q0[4] = {0.5, 0.5, -0.5, 0.5}, t[K] = {0, 0.2, 1.1, 1.3, 2.9, 3.0};
    double q[4 * K];
    for (int i = 0; i < K; i++) {
        double v[4] = {0, t[i] * w[0], t[i] * w[1], t[i] * w[2]}, e[4];
        mr_quat_exp(v, e);
        mr_quat_mul(q0, e, q + 4 * i);
    }
    for (int j = 0; j <= 60; j++) {
        double x = 3.0 * j / 60.0, r[4], want[4];
        CHECK_STATUS(mr_quat_track_eval(t, q, K, &x, 1, r, NULL), MR_OK);
        double v[4] = {0, x * w[0], x * w[1], x * w[2]}, e[4];
        mr_quat_exp(v, e);
        mr_quat_mul(q0, e, want);
        CHECK_MSG(check_quat_diff(r, want) < 1e-13,
                  "geodesic at t=%g: %g", x, check_quat_diff(r, want));
    }
}

static void test_quat_track_uniform_is_shoemake_squad(void)
{
    enum { K = 5 };
    double t[K] = {0, 1, 2, 3, 4}, q[4 * K];
    for (int i = 0; i < K; i++) {
        double ax[3] = {srand_(-1, 1), srand_(-1, 1), srand_(-1, 1)};
        mr_axis_angle_to_quat(ax, srand_(-1.5, 1.5), q + 4 * i);
    }
    mr_quat_make_continuous_n(q, K, q, NULL);
    double s1[4], s2[4];
    mr_squad_control(q, q + 4, q + 8, s1);
    mr_squad_control(q + 4, q + 8, q + 12, s2);
    for (int j = 0; j <= 10; j++) {
        double u = j / 10.0, x = 1.0 + u, r[4], want[4];
        mr_quat_track_eval(t, q, K, &x, 1, r, NULL);
        mr_squad(q + 4, s1, s2, q + 8, u, want);
        CHECK_MSG(check_quat_diff(r, want) < 1e-14, "uniform track vs squad u=%g: %g", u,
                  check_quat_diff(r, want));
    }
}

static void test_quat_track_bad_input_gets_a_status_and_index(void)
{
    double t[3] = {0, 1, 2}, q[12] = {1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0}, x[2] = {0.5, 1.5}, o[8];
    size_t bad = 0;
    CHECK_STATUS(mr_quat_track_eval(t, q, 3, x, 2, o, &bad), MR_OK);
    CHECK(bad == 2);
    q[4] = 2.0;
    CHECK_STATUS(mr_quat_track_eval(t, q, 3, x, 2, o, &bad), MR_ERR_NOT_UNIT);
    CHECK(bad == 1);
    q[4] = 1.0;
    q[9] = NAN;
    CHECK_STATUS(mr_quat_track_eval(t, q, 3, x, 2, o, &bad), MR_ERR_NONFINITE);
    CHECK(bad == 2);
    q[9] = 0.0;
    t[2] = 1.0;
    CHECK_STATUS(mr_quat_track_eval(t, q, 3, x, 2, o, &bad), MR_ERR_RANGE);
    t[2] = 2.0;
    x[1] = INFINITY;
    CHECK_STATUS(mr_quat_track_eval(t, q, 3, x, 2, o, &bad), MR_ERR_NONFINITE);
    CHECK(bad == 1);
    CHECK_STATUS(mr_quat_track_eval(t, q, 0, x, 2, o, &bad), MR_ERR_ARG);
    CHECK_STATUS(mr_quat_track_eval(NULL, q, 3, x, 2, o, &bad), MR_ERR_ARG);
    /* one key: constant */
    x[1] = 5.0;
    CHECK_STATUS(mr_quat_track_eval(t, q, 1, x, 2, o, NULL), MR_OK);
    CHECK(o[0] == 1.0 && o[4] == 1.0);
}

/* Huge finite keys and times (issue #7): a status or a finite value, never NaN or inf. */
static void test_huge_finite_keys_give_range_or_finite_values(void)
{
    size_t bad = 99;
    double out[3];
    /* keys at +-1e308: the segment length overflows */
    const double tw[2] = {-1e308, 1e308}, v01[2] = {0.0, 1.0};
    const double at1[1] = {0.0};
    CHECK_STATUS(mr_track_eval(tw, v01, 2, MR_TANGENT_FINITE, 0.0, at1, 1, out, &bad), MR_ERR_RANGE);
    CHECK(bad == 1);
    /* values at +-1e308: their difference (the tangent) overflows */
    const double t01[2] = {0.0, 1.0}, vw[2] = {-1e308, 1e308};
    CHECK_STATUS(mr_track_eval(t01, vw, 2, MR_TANGENT_FINITE, 0.0, at1, 1, out, &bad), MR_ERR_RANGE);
    /* query times +-1e308 on ordinary keys: clamped to the end values */
    const double at[3] = {-1e308, 1e308, 0.5};
    CHECK_STATUS(mr_track_eval(t01, v01, 2, MR_TANGENT_FINITE, 0.0, at, 3, out, &bad), MR_OK);
    CHECK(out[0] == 0.0 && out[1] == 1.0);
    CHECK_NEAR(out[2], 0.5, 1e-15);
    /* the quaternion track: keys at +-1e308 too */
    const double qk[8] = {1, 0, 0, 0, 0, 1, 0, 0};
    double qo[4];
    CHECK_STATUS(mr_quat_track_eval(tw, qk, 2, at1, 1, qo, &bad), MR_ERR_RANGE);
    CHECK(bad == 1);
    /* Bezier handles of a segment from -1e308 to 1e308: finite (dt/3 = t1/3 - t0/3) ... */
    double b[8];
    CHECK_STATUS(mr_hermite_to_bezier(-1e308, 0.0, 0.0, 1e308, 1.0, 0.0, b), MR_OK);
    CHECK_NEAR(b[2] / (-1e308 / 3.0), 1.0, 1e-15);
    CHECK_NEAR(b[4] / (1e308 / 3.0), 1.0, 1e-15);
    /* ... unless a handle itself is beyond DBL_MAX (10 * 2e308/3) */
    CHECK_STATUS(mr_hermite_to_bezier(-1e308, 0.0, 10.0, 1e308, 1.0, 0.0, b), MR_ERR_RANGE);
    CHECK_STATUS(mr_hermite_to_bezier(1.0, 0.0, 0.0, 1.0, 1.0, 0.0, b), MR_ERR_RANGE);
    CHECK_STATUS(mr_hermite_to_bezier(0.0, NAN, 0.0, 1.0, 1.0, 0.0, b), MR_ERR_NONFINITE);
}

int main(void)
{
    test_cubic_reproduces_constraints();
    test_cubic_rejects_singular_sets();
    test_hermite_end_values_and_end_tangents();
    test_bezier_handles_give_the_hermite_curve();
    test_tangents_match_their_closed_forms();
    test_track_passes_through_keys_is_c1_and_clamps();
    test_quat_track_is_c1_at_nonuniform_keys();
    test_quat_track_reproduces_a_geodesic();
    test_quat_track_uniform_is_shoemake_squad();
    test_quat_track_bad_input_gets_a_status_and_index();
    test_huge_finite_keys_give_range_or_finite_values();
    return CHECK_SUMMARY();
}
