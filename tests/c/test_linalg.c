/* SPDX-License-Identifier: GPL-3.0-or-later */
/* test_linalg.c -- SVD, pseudo-inverse, damped solves and Cholesky of csrc/linalg.c.
 * Oracles: the defining identities (A = U S V^t, orthonormality, the four Penrose conditions,
 * normal equations of the damped problem), closed forms (2x2 singular values, diagonal matrices),
 * and two independent implementations of the damped step that must agree. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "linalg.h"

static uint64_t rng_state = 0x1234567887654321ull;
static double urand(void) /* splitmix64 -> [-1, 1) */
{
    uint64_t z = (rng_state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    z ^= z >> 31;
    return (double)(z >> 11) * (2.0 / 9007199254740992.0) - 1.0;
}

#define MAXM 18
#define MAXN 90
/* Tolerances: one-sided Jacobi is backward stable, so |A - U S V^t| <= c * eps * |A| with c a
 * small multiple of the sweep count times sqrt(mn); 1e-12 relative leaves a factor ~50 margin over
 * what a 18 x 90 matrix shows and still catches any real bug (wrong sign, wrong index: O(1)). */
#define TOL_REL 1e-12

static double maxabs(size_t n, const double *a)
{
    double m = 0.0;
    for (size_t i = 0; i < n; i++)
        if (fabs(a[i]) > m)
            m = fabs(a[i]);
    return m;
}

static void check_factors(size_t m, size_t n, const double *A, const double *U, const double *S,
                          const double *V, const char *what);

/* Check an SVD of A: reconstruction relative to max|A|, order, orthonormality. */
static void check_svd(size_t m, size_t n, const double *A, const char *what)
{
    static double U[MAXM * MAXN], S[MAXN], V[MAXN * MAXN], W[MAXM * MAXN + MAXN * MAXN + MAXN];
    mr_status st = mr_lin_svd(m, n, A, U, S, V, W);
    CHECK_MSG(st == MR_OK, "%s: svd %zux%zu status %d", what, m, n, (int)st);
    if (st)
        return;
    check_factors(m, n, A, U, S, V, what);
}

/* The SVD identities for factors U (m x k), S (k), V (n x k) of A. */
static void check_factors(size_t m, size_t n, const double *A, const double *U, const double *S,
                          const double *V, const char *what)
{
    size_t k = m < n ? m : n;
    static double R[MAXM * MAXN];
    double scale = maxabs(m * n, A);
    if (scale == 0.0)
        scale = 1.0;
    for (size_t r = 0; r < m; r++)
        for (size_t c = 0; c < n; c++) {
            double s = 0.0;
            for (size_t i = 0; i < k; i++)
                s += U[k * r + i] * S[i] * V[k * c + i];
            R[n * r + c] = s - A[n * r + c];
        }
    double err = maxabs(m * n, R) / scale;
    CHECK_MSG(err <= TOL_REL, "%s: %zux%zu reconstruction error %g", what, m, n, err);
    int sorted = 1;
    for (size_t i = 0; i + 1 < k; i++)
        if (S[i] < S[i + 1] || S[i + 1] < 0.0)
            sorted = 0;
    CHECK_MSG(sorted, "%s: singular values not descending", what);
    /* orthonormality of the columns with non-zero singular values */
    size_t r = mr_lin_svd_rank(k, S, 1e-12);
    double eu = 0.0, ev = 0.0;
    for (size_t i = 0; i < r; i++)
        for (size_t j = 0; j < r; j++) {
            double su = 0.0, sv = 0.0;
            for (size_t p = 0; p < m; p++)
                su += U[k * p + i] * U[k * p + j];
            for (size_t p = 0; p < n; p++)
                sv += V[k * p + i] * V[k * p + j];
            double want = i == j ? 1.0 : 0.0;
            if (fabs(su - want) > eu)
                eu = fabs(su - want);
            if (fabs(sv - want) > ev)
                ev = fabs(sv - want);
        }
    CHECK_MSG(eu <= 1e-12 && ev <= 1e-12, "%s: %zux%zu U^tU-I %g V^tV-I %g", what, m, n, eu, ev);
}

static void test_svd_reconstructs_random_matrices(void)
{
    static double A[MAXM * MAXN];
    static const size_t ms[] = {1, 2, 3, 6, 12, 18};
    static const size_t ns[] = {1, 3, 7, 18, 45, 90};
    for (size_t a = 0; a < sizeof ms / sizeof ms[0]; a++)
        for (size_t b = 0; b < sizeof ns / sizeof ns[0]; b++) {
            size_t m = ms[a], n = ns[b];
            for (size_t i = 0; i < m * n; i++)
                A[i] = urand();
            check_svd(m, n, A, "random");
            /* the transposed shape takes the other branch (orthogonalize columns) */
            if (n <= MAXM && m <= MAXN) {
                static double T[MAXM * MAXN];
                for (size_t r = 0; r < m; r++)
                    for (size_t c = 0; c < n; c++)
                        T[m * c + r] = A[n * r + c];
                check_svd(n, m, T, "random transposed");
            }
        }
}

static void test_svd_rank_deficient_matrices(void)
{
    static double A[MAXM * MAXN], P[MAXM * 4], Q[4 * MAXN];
    static double U[MAXM * MAXN], S[MAXN], V[MAXN * MAXN], W[MAXM * MAXN + MAXN * MAXN + MAXN];
    static const size_t shapes[][3] = {{6, 7, 1}, {6, 7, 3}, {12, 30, 2}, {18, 90, 4}, {7, 6, 2},
                                       {3, 3, 1}, {6, 3, 2}};
    for (size_t t = 0; t < sizeof shapes / sizeof shapes[0]; t++) {
        size_t m = shapes[t][0], n = shapes[t][1], r = shapes[t][2];
        for (size_t i = 0; i < m * r; i++)
            P[i] = urand();
        for (size_t i = 0; i < r * n; i++)
            Q[i] = urand();
        mr_lin_matmul(m, r, n, P, Q, A);
        check_svd(m, n, A, "rank-deficient");
        size_t k = m < n ? m : n;
        mr_lin_svd(m, n, A, U, S, V, W);
        size_t rank = mr_lin_svd_rank(k, S, MR_LIN_RCOND);
        CHECK_MSG(rank == r, "rank-deficient %zux%zu: rank %zu, built with %zu (S[r]=%g)", m, n, rank,
                  r, r < k ? S[r] : 0.0);
    }
    /* an exactly zero matrix and a matrix with a zero row */
    memset(A, 0, sizeof(double) * 6 * 7);
    check_svd(6, 7, A, "zero");
    for (size_t i = 0; i < 6 * 7; i++)
        A[i] = i >= 14 && i < 21 ? 0.0 : urand();
    check_svd(6, 7, A, "zero row");
}

static void test_svd_matches_closed_forms(void)
{
    /* 2x2 [[a, b], [0, d]]: s1 s2 = |ad|, s1^2 + s2^2 = a^2 + b^2 + d^2 */
    double A[4] = {3.0, 4.0, 0.0, 5.0}, U[4], S[2], V[4], W[16];
    mr_lin_svd(2, 2, A, U, S, V, W);
    double sum = 9.0 + 16.0 + 25.0, prod = 15.0;
    double s1 = sqrt((sum + sqrt(sum * sum - 4.0 * prod * prod)) / 2.0);
    double s2 = prod / s1;
    CHECK_MSG(fabs(S[0] - s1) < 1e-14 * s1 && fabs(S[1] - s2) < 1e-14 * s1, "2x2 %g %g vs %g %g",
              S[0], S[1], s1, s2);
    /* a diagonal 3x5 with entries spanning 16 orders of magnitude: relative accuracy kept */
    double D[15] = {0}, U3[9], S3[3], V3[15], W3[64];
    D[0] = 1e-8;
    D[5 + 1] = 1.0;
    D[10 + 2] = 1e8;
    mr_lin_svd(3, 5, D, U3, S3, V3, W3);
    CHECK_MSG(S3[0] == 1e8 && S3[1] == 1.0 && S3[2] == 1e-8, "diagonal %g %g %g", S3[0], S3[1], S3[2]);
    /* graded matrix: the small singular value of a nearly-straight 2-link arm's Jacobian. J = rows
     * of a 2x2 with sigma_min ~ 1e-9 built as R1 diag(1, 1e-9) R2: relative error of sigma_min
     * stays ~1e-7 or better (the Gram route loses it entirely: 1e-18 is below eps). */
    double c1 = cos(0.3), s_1 = sin(0.3), c2 = cos(1.1), s_2 = sin(1.1), smin = 1e-9;
    double G[4];
    /* G = R(0.3) diag(1, smin) R(1.1)^t */
    double R1[4] = {c1, -s_1, s_1, c1}, Dg[4] = {1.0, 0.0, 0.0, smin}, R2t[4] = {c2, s_2, -s_2, c2};
    double T[4];
    mr_lin_matmul(2, 2, 2, R1, Dg, T);
    mr_lin_matmul(2, 2, 2, T, R2t, G);
    mr_lin_svd(2, 2, G, U, S, V, W);
    CHECK_MSG(fabs(S[1] - smin) <= 1e-6 * smin, "graded: sigma_min %.17g vs %g", S[1], smin);
}

/* Regression: the 3x6 Jacobian of a straight 2-bone chain (two spherical joints, the target on
 * the chain's line) is exactly rank 2, its third row a combination of the others up to rounding;
 * the sweep rotated that noise row against the large ones forever (MR_ERR_SINGULAR). */
static void test_svd_converges_on_a_straight_chain_jacobian(void)
{
    static const double J[18] = {
        -1.9530328433647692, 0, 0.1854783236306721, -0.97651642168238462, 0, 0.092739161815336049,
        0.40877431605309122, 0, 0.22669572888193268, 0.20438715802654561, 0, 0.11334786444096634,
        -0.13625810535103039, 0, -1.9784354520605028, -0.068129052675515195, 0, -0.98921772603025138};
    double U[9], S[3], V[18], W[18 + 9 + 3];
    CHECK_MSG(mr_lin_svd(3, 6, J, U, S, V, W) == MR_OK, "straight-chain Jacobian: SVD converges");
    check_svd(3, 6, J, "straight-chain Jacobian");
    CHECK_MSG(mr_lin_svd_rank(3, S, MR_LIN_RCOND) == 2, "straight-chain Jacobian: rank 2 (S %g %g %g)",
              S[0], S[1], S[2]);
}

/* mr_lin_svd_warm from the U of a nearby matrix (consecutive IK iterations), of an unrelated one,
 * and of a rank-deficient one: a valid SVD every time, with the cold SVD's singular values; for
 * m > n it is the cold SVD exactly. */
static void test_warm_svd_equals_the_cold_one(void)
{
    static const size_t shapes[][2] = {{6, 7}, {3, 36}, {6, 6}, {12, 30}, {1, 5}, {7, 6}, {18, 90}};
    static double A0[MAXM * MAXN], A1[MAXM * MAXN], U[MAXM * MAXN], S[MAXN], V[MAXN * MAXN];
    static double Uc[MAXM * MAXN], Sc[MAXN], Vc[MAXN * MAXN], W[MAXM * MAXN + MAXN * MAXN + MAXN];
    for (size_t si = 0; si < sizeof shapes / sizeof shapes[0]; si++) {
        size_t m = shapes[si][0], n = shapes[si][1], k = m < n ? m : n;
        for (int kind = 0; kind < 3; kind++) {
            for (size_t i = 0; i < m * n; i++)
                A0[i] = urand();
            if (kind == 2) /* rank 1: U0 has columns of zero singular values (still orthogonal) */
                for (size_t r = 0; r < m; r++)
                    for (size_t c = 0; c < n; c++)
                        A0[n * r + c] = A0[c] * (r + 1.0);
            for (size_t i = 0; i < m * n; i++)
                A1[i] = kind == 1 ? urand() : A0[i] + 1e-2 * urand();
            CHECK_MSG(mr_lin_svd(m, n, A0, U, S, V, W) == MR_OK, "warm: cold SVD of A0");
            mr_status st = mr_lin_svd_warm(m, n, A1, U, S, V, W);
            CHECK_MSG(st == MR_OK, "warm %zux%zu kind %d: status %d", m, n, kind, (int)st);
            check_factors(m, n, A1, U, S, V, kind == 0 ? "warm, nearby" : kind == 1 ? "warm, unrelated" : "warm, from rank 1");
            CHECK_MSG(mr_lin_svd(m, n, A1, Uc, Sc, Vc, W) == MR_OK, "warm: cold SVD of A1");
            double d = 0.0;
            for (size_t i = 0; i < k; i++)
                d = fmax(d, fabs(S[i] - Sc[i]));
            CHECK_MSG(d <= TOL_REL * Sc[0], "warm %zux%zu kind %d: singular values differ by %g", m, n, kind, d);
            if (m > n) {
                int same = memcmp(U, Uc, sizeof(double) * m * k) == 0 && memcmp(V, Vc, sizeof(double) * n * k) == 0;
                CHECK_MSG(same, "warm %zux%zu: m > n is the cold SVD", m, n);
            }
        }
    }
}

static void test_pinv_penrose_conditions(void)
{
    static double A[MAXM * MAXN], Ap[MAXN * MAXM], W[MAXM * MAXN * 4 + 4 * MAXN * MAXN];
    static double AAp[MAXM * MAXM], ApA[MAXN * MAXN], X[MAXM * MAXN], Y[MAXN * MAXM];
    static double P[MAXM * 3], Q[3 * MAXN];
    static const size_t shapes[][3] = {{3, 7, 0}, {6, 7, 0}, {6, 7, 4}, {12, 30, 0}, {18, 90, 3},
                                       {7, 3, 0}, {9, 6, 2}};
    for (size_t t = 0; t < sizeof shapes / sizeof shapes[0]; t++) {
        size_t m = shapes[t][0], n = shapes[t][1], r = shapes[t][2];
        if (r) {
            for (size_t i = 0; i < m * r; i++)
                P[i] = urand();
            for (size_t i = 0; i < r * n; i++)
                Q[i] = urand();
            mr_lin_matmul(m, r, n, P, Q, A);
        } else {
            for (size_t i = 0; i < m * n; i++)
                A[i] = urand();
        }
        CHECK_MSG(mr_lin_pinv_work_size(m, n) <= sizeof W / sizeof W[0], "work size");
        mr_status st = mr_lin_pinv(m, n, A, MR_LIN_RCOND, Ap, W);
        CHECK_MSG(st == MR_OK, "pinv status %d", (int)st);
        mr_lin_matmul(m, n, m, A, Ap, AAp);
        mr_lin_matmul(n, m, n, Ap, A, ApA);
        mr_lin_matmul(m, m, n, AAp, A, X);   /* A A+ A */
        mr_lin_matmul(n, m, m, Ap, AAp, Y);  /* A+ A A+ */
        double e1 = 0, e2 = 0, e3 = 0, e4 = 0;
        for (size_t i = 0; i < m * n; i++)
            e1 = fmax(e1, fabs(X[i] - A[i]));
        for (size_t i = 0; i < n * m; i++)
            e2 = fmax(e2, fabs(Y[i] - Ap[i]));
        for (size_t i = 0; i < m; i++)
            for (size_t j = 0; j < m; j++)
                e3 = fmax(e3, fabs(AAp[m * i + j] - AAp[m * j + i]));
        for (size_t i = 0; i < n; i++)
            for (size_t j = 0; j < n; j++)
                e4 = fmax(e4, fabs(ApA[n * i + j] - ApA[n * j + i]));
        /* scale: |A| ~ 1..r (random entries), |A+| ~ 1 / sigma_min; products of well-scaled random
         * matrices of these sizes keep the identities to ~1e-13; 1e-9 allows ill-conditioning
         * (sigma_min ~ 1e-2 for random 18 x 18 blocks) and still fails on any real error. */
        double na = maxabs(m * n, A), np = maxabs(n * m, Ap);
        CHECK_MSG(e1 <= 1e-9 * na && e2 <= 1e-9 * np && e3 <= 1e-9 && e4 <= 1e-9,
                  "penrose %zux%zu rank %zu: %g %g %g %g", m, n, r, e1, e2, e3, e4);
    }
}

static void test_damped_apply_matches_cholesky_normal_equations(void)
{
    static double A[18 * 60], U[18 * 18], S[18], V[60 * 18], W[18 * 60 + 18 * 18 + 18];
    static double x1[60], x2[60], b[18], Wd[18 * 18 * 2 + 18];
    static const size_t shapes[][2] = {{3, 4}, {6, 7}, {12, 36}, {18, 60}};
    static const double lambdas[] = {1e-3, 0.1, 1.0};
    for (size_t t = 0; t < 4; t++)
        for (size_t l = 0; l < 3; l++) {
            size_t m = shapes[t][0], n = shapes[t][1];
            for (size_t i = 0; i < m * n; i++)
                A[i] = urand();
            for (size_t i = 0; i < m; i++)
                b[i] = urand();
            mr_lin_svd(m, n, A, U, S, V, W);
            mr_lin_damped_apply(m, n, m, U, S, V, lambdas[l], b, x1);
            mr_status st = mr_lin_dls_solve(m, n, A, lambdas[l], b, x2, Wd);
            CHECK_MSG(st == MR_OK, "dls status");
            double e = 0.0, nx = maxabs(n, x1);
            for (size_t c = 0; c < n; c++)
                e = fmax(e, fabs(x1[c] - x2[c]));
            CHECK_MSG(e <= 1e-10 * (1.0 + nx), "damped %zux%zu lambda %g: svd vs cholesky %g", m, n,
                      lambdas[l], e);
            /* normal equations of argmin |Ax-b|^2 + l^2|x|^2: A^t(Ax - b) + l^2 x = 0 */
            double r[18], g[60];
            mr_lin_matvec(m, n, A, x1, r);
            for (size_t i = 0; i < m; i++)
                r[i] -= b[i];
            mr_lin_matvec_t(m, n, A, r, g);
            double eg = 0.0;
            for (size_t c = 0; c < n; c++)
                eg = fmax(eg, fabs(g[c] + lambdas[l] * lambdas[l] * x1[c]));
            CHECK_MSG(eg <= 1e-11, "damped normal equations %g", eg);
        }
}

static void test_pinv_apply_solves_least_squares(void)
{
    /* tall full-rank: x = A+ b satisfies A^t (A x - b) = 0 */
    double A[9 * 4], U[9 * 4], S[4], V[16], W[9 * 4 + 16 + 4], b[9], x[4], r[9], g[4];
    for (size_t i = 0; i < 36; i++)
        A[i] = urand();
    for (size_t i = 0; i < 9; i++)
        b[i] = urand();
    mr_lin_svd(9, 4, A, U, S, V, W);
    mr_lin_pinv_apply(9, 4, 4, U, S, V, MR_LIN_RCOND, b, x);
    mr_lin_matvec(9, 4, A, x, r);
    for (size_t i = 0; i < 9; i++)
        r[i] -= b[i];
    mr_lin_matvec_t(9, 4, A, r, g);
    CHECK_MSG(maxabs(4, g) < 1e-13, "least squares normal equations %g", maxabs(4, g));
}

static void test_cholesky_solves_spd_systems(void)
{
    double M[6 * 6], A[36], L[36], b[6], x[6], r[6];
    for (size_t i = 0; i < 36; i++)
        M[i] = urand();
    for (size_t i = 0; i < 6; i++)
        for (size_t j = 0; j < 6; j++) {
            double s = i == j ? 0.5 : 0.0;
            for (size_t p = 0; p < 6; p++)
                s += M[6 * i + p] * M[6 * j + p];
            A[6 * i + j] = s;
        }
    for (size_t i = 0; i < 6; i++)
        b[i] = urand();
    CHECK_MSG(mr_lin_cholesky(6, A, L) == MR_OK, "cholesky of SPD");
    mr_lin_cholesky_solve(6, L, b, x);
    mr_lin_matvec(6, 6, A, x, r);
    for (size_t i = 0; i < 6; i++)
        r[i] -= b[i];
    CHECK_MSG(maxabs(6, r) < 1e-12, "cholesky residual %g", maxabs(6, r));
    double Z[4] = {1.0, 2.0, 2.0, 4.0}; /* singular */
    CHECK_MSG(mr_lin_cholesky(2, Z, L) == MR_ERR_SINGULAR, "singular -> MR_ERR_SINGULAR");
}

static void test_bad_input_gets_a_status(void)
{
    double A[6] = {1, 2, 3, 4, NAN, 6}, U[6], S[2], V[6], W[32];
    CHECK_MSG(mr_lin_svd(2, 3, A, U, S, V, W) == MR_ERR_NONFINITE, "NaN -> MR_ERR_NONFINITE");
    A[4] = INFINITY;
    CHECK_MSG(mr_lin_svd(2, 3, A, U, S, V, W) == MR_ERR_NONFINITE, "inf -> MR_ERR_NONFINITE");
    CHECK_MSG(mr_lin_svd(0, 3, A, U, S, V, W) == MR_ERR_ARG, "m = 0 -> MR_ERR_ARG");
    CHECK_MSG(mr_lin_svd(2, 3, NULL, U, S, V, W) == MR_ERR_ARG, "NULL -> MR_ERR_ARG");
    CHECK_MSG(mr_lin_pinv(2, 3, A, -1.0, U, W) == MR_ERR_ARG, "negative rcond -> MR_ERR_ARG");
}

int main(void)
{
    test_svd_reconstructs_random_matrices();
    test_svd_rank_deficient_matrices();
    test_svd_matches_closed_forms();
    test_svd_converges_on_a_straight_chain_jacobian();
    test_warm_svd_equals_the_cold_one();
    test_pinv_penrose_conditions();
    test_damped_apply_matches_cholesky_normal_equations();
    test_pinv_apply_solves_least_squares();
    test_cholesky_solves_spd_systems();
    test_bad_input_gets_a_status();
    return CHECK_SUMMARY();
}
