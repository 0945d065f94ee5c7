/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * test_euler.c -- Euler angles of csrc/rotation.h: order names, Blender's by-axis storage, round
 * trips in all 12 orders, gimbal lock, compatible Euler against a brute-force search over the
 * solution families, tracks without flips. Oracles: rotation_oracle.h.
 */
#include "check.h"
#include "rotation.h"
#include "rotation_oracle.h"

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

int main(void)
{
    test_euler_order_names_parse_and_bad_input_gets_a_status();
    test_euler_storage_is_blenders_by_axis();
    test_euler_matrix_quat_round_trips_in_all_12_orders();
    test_euler_to_quat_is_exact_to_the_last_bits();
    test_euler_near_gimbal_lock_reproduces_the_matrix();
    test_compatible_euler_is_the_closest_triple();
    test_euler_track_round_trip_has_no_flips_or_jumps();
    return CHECK_SUMMARY();
}
