/* SPDX-License-Identifier: GPL-3.0-or-later */
/* linalg.c -- one-sided Jacobi SVD, pseudo-inverse, damped solves, Cholesky (see linalg.h). */
#include <math.h>
#include <string.h>

#include "linalg.h"

size_t mr_lin_svd_work_size(size_t m, size_t n)
{
    size_t k = m < n ? m : n;
    /* B (k x l, the orthogonalized short side), Q (k x k), order (k) */
    return m * n + k * k + k;
}

/*
 * Hestenes' one-sided Jacobi on the k rows of B (k x l, k <= l): plane rotations Q applied on the
 * left until the rows are mutually orthogonal. Then B = Q B0 = diag(s) W^t with s_i = |row i| and
 * W^t's rows the normalized rows, so B0 = Q^t diag(s) W^t.
 * The rotation zeroing <ri, rj>: with a = |ri|^2, b = |rj|^2, g = <ri, rj>, zeta = (b - a) / 2g,
 * t = sign(zeta) / (|zeta| + sqrt(1 + zeta^2)) (the smaller root of t^2 + 2 zeta t - 1 = 0, for
 * stability), c = 1 / sqrt(1 + t^2), s = c t: ri' = c ri - s rj, rj' = s ri + c rj gives
 * <ri', rj'> = cs(a - b) + (c^2 - s^2) g = 0.
 */
static mr_status jacobi_rows(size_t k, size_t l, double *B, double *Q, double *nrm)
{
    /* Q holds the rotations applied to B so far on entry (identity, or a warm start's) */
    /* the Frobenius norm is invariant under the rotations: rows below MR_LIN_NEGLIGIBLE of it are
     * rounding noise with no direction to orthogonalize (rotating them against a large row only
     * reshuffles that noise, and the sweep never ends) */
    double frob2 = 0.0;
    for (size_t i = 0; i < k * l; i++)
        frob2 += B[i] * B[i];
    double tiny = MR_LIN_NEGLIGIBLE * frob2;
    for (int sweep = 0; sweep < MR_LIN_JACOBI_MAX_SWEEPS; sweep++) {
        int rotated = 0;
        /* Squared row norms, recomputed each sweep and updated within it by the exact identities
         * of the zeroing rotation, |ri'|^2 = a - t g and |rj'|^2 = b + t g (expand c^2 a - 2cs g
         * + s^2 b with t^2 + 2 zeta t = 1): one dot product per pair instead of three. The
         * per-sweep recomputation keeps their rounding drift to one sweep's worth. */
        for (size_t i = 0; i < k; i++) {
            const double *ri = B + l * i;
            double a = 0.0;
            for (size_t c = 0; c < l; c++)
                a += ri[c] * ri[c];
            nrm[i] = a;
        }
        for (size_t i = 0; i + 1 < k; i++) {
            double *ri = B + l * i;
            for (size_t j = i + 1; j < k; j++) {
                double *rj = B + l * j;
                double a = nrm[i], b = nrm[j], g = 0.0;
                for (size_t c = 0; c < l; c++)
                    g += ri[c] * rj[c];
                /* a zero (or negligible) row is orthogonal to everything */
                if (a <= tiny || b <= tiny || fabs(g) <= MR_LIN_JACOBI_EPS * sqrt(a * b))
                    continue;
                rotated = 1;
                double zeta = (b - a) / (2.0 * g);
                double t = (zeta >= 0.0 ? 1.0 : -1.0) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
                double cs = 1.0 / sqrt(1.0 + t * t), sn = cs * t;
                for (size_t c = 0; c < l; c++) {
                    double x = ri[c], y = rj[c];
                    ri[c] = cs * x - sn * y;
                    rj[c] = sn * x + cs * y;
                }
                nrm[i] = a - t * g;
                nrm[j] = b + t * g;
                double *qi = Q + k * i, *qj = Q + k * j;
                for (size_t c = 0; c < k; c++) {
                    double x = qi[c], y = qj[c];
                    qi[c] = cs * x - sn * y;
                    qj[c] = sn * x + cs * y;
                }
            }
        }
        if (!rotated)
            return MR_OK;
    }
    return MR_ERR_SINGULAR;
}

static mr_status svd_impl(size_t m, size_t n, const double *A, int warm, double *U, double *S,
                          double *V, double *work)
{
    if (!A || !U || !S || !V || !work || m == 0 || n == 0)
        return MR_ERR_ARG;
    for (size_t i = 0; i < m * n; i++)
        if (!isfinite(A[i]))
            return MR_ERR_NONFINITE;
    int rows = m <= n;              /* orthogonalize the rows of A, else the rows of A^t */
    size_t k = rows ? m : n, l = rows ? n : m;
    double *B = work, *Q = work + m * n;
    if (rows && warm) {
        /* start from Q = U0^t (orthogonal: a product of rotations, see mr_lin_svd_warm) and
         * B = Q A, whose rows are already nearly orthogonal when A is near the matrix U0 came
         * from: the sweeps only finish the job */
        for (size_t i = 0; i < k; i++)
            for (size_t j = 0; j < k; j++)
                Q[k * i + j] = U[k * j + i];
        for (size_t i = 0; i < k; i++) {
            double *bi = B + n * i;
            for (size_t c = 0; c < n; c++)
                bi[c] = 0.0;
            for (size_t j = 0; j < k; j++) {
                double q = Q[k * i + j];
                const double *aj = A + n * j;
                for (size_t c = 0; c < n; c++)
                    bi[c] += q * aj[c];
            }
        }
    } else {
        for (size_t i = 0; i < k; i++)
            for (size_t j = 0; j < k; j++)
                Q[k * i + j] = (i == j) ? 1.0 : 0.0;
    }
    if (rows) {
        if (!warm)
            memcpy(B, A, sizeof(double) * m * n);
    } else {
        for (size_t r = 0; r < m; r++)
            for (size_t c = 0; c < n; c++)
                B[m * c + r] = A[n * r + c];
    }
    mr_status st = jacobi_rows(k, l, B, Q, work + m * n + k * k);
    if (st)
        return st;
    /* B0 = Q^t diag(s) W^t with W (l x k) columns the normalized rows of B.
     * rows:  A = B0:   U = Q^t (m x k, U[r][i] = Q[i][r]), V = W (n x k).
     * !rows: A = B0^t = W diag(s) Q: U = W (m x k), V = Q^t (n x k). */
    double *L = rows ? V : U;       /* receives W (l x k) */
    double *R = rows ? U : V;       /* receives Q^t (k x k) */
    double *tail = work + m * n + k * k; /* k scratch doubles */
    for (size_t i = 0; i < k; i++) {
        const double *ri = B + l * i;
        double s = 0.0;
        for (size_t c = 0; c < l; c++)
            s += ri[c] * ri[c];
        s = sqrt(s);
        tail[i] = s;
        double inv = s > 0.0 ? 1.0 / s : 0.0; /* zero singular value: zero vector (see header) */
        for (size_t c = 0; c < l; c++)
            L[k * c + i] = ri[c] * inv;
        for (size_t c = 0; c < k; c++)
            R[k * c + i] = Q[k * i + c];
    }
    /* sort descending by selection, swapping columns of both factors (k <= 18: k^2 is nothing) */
    for (size_t i = 0; i < k; i++) {
        size_t best = i;
        for (size_t j = i + 1; j < k; j++)
            if (tail[j] > tail[best])
                best = j;
        S[i] = tail[best];
        if (best != i) {
            tail[best] = tail[i];
            for (size_t c = 0; c < l; c++) {
                double x = L[k * c + i];
                L[k * c + i] = L[k * c + best];
                L[k * c + best] = x;
            }
            for (size_t c = 0; c < k; c++) {
                double x = R[k * c + i];
                R[k * c + i] = R[k * c + best];
                R[k * c + best] = x;
            }
        }
    }
    return MR_OK;
}

mr_status mr_lin_svd(size_t m, size_t n, const double *A, double *U, double *S, double *V,
                     double *work)
{
    return svd_impl(m, n, A, 0, U, S, V, work);
}

mr_status mr_lin_svd_warm(size_t m, size_t n, const double *A, double *U, double *S, double *V,
                          double *work)
{
    return svd_impl(m, n, A, m <= n, U, S, V, work);
}

size_t mr_lin_svd_rank(size_t k, const double *S, double rcond)
{
    if (k == 0 || !(S[0] > 0.0))
        return 0;
    size_t r = 0;
    while (r < k && S[r] > rcond * S[0])
        r++;
    return r;
}

void mr_lin_pinv_apply(size_t m, size_t n, size_t k, const double *U, const double *S,
                       const double *V, double rcond, const double *b, double *x)
{
    size_t r = mr_lin_svd_rank(k, S, rcond);
    for (size_t c = 0; c < n; c++)
        x[c] = 0.0;
    for (size_t i = 0; i < r; i++) {
        double ub = 0.0;
        for (size_t j = 0; j < m; j++)
            ub += U[k * j + i] * b[j];
        ub /= S[i];
        for (size_t c = 0; c < n; c++)
            x[c] += V[k * c + i] * ub;
    }
}

void mr_lin_damped_apply(size_t m, size_t n, size_t k, const double *U, const double *S,
                         const double *V, double lambda, const double *b, double *x)
{
    double l2 = lambda * lambda;
    for (size_t c = 0; c < n; c++)
        x[c] = 0.0;
    for (size_t i = 0; i < k; i++) {
        double den = S[i] * S[i] + l2;
        if (!(den > 0.0))
            continue; /* S_i = lambda = 0: a null direction, no step along it */
        double ub = 0.0;
        for (size_t j = 0; j < m; j++)
            ub += U[k * j + i] * b[j];
        ub *= S[i] / den;
        for (size_t c = 0; c < n; c++)
            x[c] += V[k * c + i] * ub;
    }
}

size_t mr_lin_pinv_work_size(size_t m, size_t n)
{
    size_t k = m < n ? m : n;
    return m * k + k + n * k + mr_lin_svd_work_size(m, n);
}

mr_status mr_lin_pinv(size_t m, size_t n, const double *A, double rcond, double *Ap, double *work)
{
    if (!Ap || !(rcond >= 0.0))
        return MR_ERR_ARG;
    size_t k = m < n ? m : n;
    double *U = work, *S = U + m * k, *V = S + k, *w = V + n * k;
    mr_status st = mr_lin_svd(m, n, A, U, S, V, w);
    if (st)
        return st;
    size_t r = mr_lin_svd_rank(k, S, rcond);
    for (size_t c = 0; c < n; c++)
        for (size_t j = 0; j < m; j++) {
            double s = 0.0;
            for (size_t i = 0; i < r; i++)
                s += V[k * c + i] * U[k * j + i] / S[i];
            Ap[m * c + j] = s;
        }
    return MR_OK;
}

mr_status mr_lin_cholesky(size_t n, const double *A, double *L)
{
    for (size_t i = 0; i < n; i++) {
        for (size_t j = 0; j <= i; j++) {
            double s = A[n * i + j];
            for (size_t p = 0; p < j; p++)
                s -= L[n * i + p] * L[n * j + p];
            if (i == j) {
                if (!(s > 0.0))
                    return MR_ERR_SINGULAR;
                L[n * i + i] = sqrt(s);
            } else {
                L[n * i + j] = s / L[n * j + j];
            }
        }
        for (size_t j = i + 1; j < n; j++)
            L[n * i + j] = 0.0;
    }
    return MR_OK;
}

void mr_lin_cholesky_solve(size_t n, const double *L, const double *b, double *x)
{
    /* L y = b, then L^t x = y, both in x */
    for (size_t i = 0; i < n; i++) {
        double s = b[i];
        for (size_t p = 0; p < i; p++)
            s -= L[n * i + p] * x[p];
        x[i] = s / L[n * i + i];
    }
    for (size_t ii = n; ii-- > 0;) {
        double s = x[ii];
        for (size_t p = ii + 1; p < n; p++)
            s -= L[n * p + ii] * x[p];
        x[ii] = s / L[n * ii + ii];
    }
}

mr_status mr_lin_dls_solve(size_t m, size_t n, const double *A, double lambda, const double *b,
                           double *x, double *work)
{
    double *G = work, *L = work + m * m, *y = L + m * m;
    double l2 = lambda * lambda;
    for (size_t i = 0; i < m; i++)
        for (size_t j = 0; j <= i; j++) {
            double s = 0.0;
            for (size_t c = 0; c < n; c++)
                s += A[n * i + c] * A[n * j + c];
            G[m * i + j] = s + (i == j ? l2 : 0.0);
        }
    mr_status st = mr_lin_cholesky(m, G, L);
    if (st)
        return st;
    mr_lin_cholesky_solve(m, L, b, y);
    mr_lin_matvec_t(m, n, A, y, x);
    return MR_OK;
}

void mr_lin_matmul(size_t m, size_t n, size_t p, const double *A, const double *B, double *C)
{
    for (size_t i = 0; i < m; i++)
        for (size_t j = 0; j < p; j++) {
            double s = 0.0;
            for (size_t c = 0; c < n; c++)
                s += A[n * i + c] * B[p * c + j];
            C[p * i + j] = s;
        }
}

void mr_lin_matvec(size_t m, size_t n, const double *A, const double *x, double *y)
{
    for (size_t i = 0; i < m; i++) {
        double s = 0.0;
        for (size_t c = 0; c < n; c++)
            s += A[n * i + c] * x[c];
        y[i] = s;
    }
}

void mr_lin_matvec_t(size_t m, size_t n, const double *A, const double *x, double *y)
{
    for (size_t c = 0; c < n; c++)
        y[c] = 0.0;
    for (size_t i = 0; i < m; i++) {
        double xi = x[i];
        for (size_t c = 0; c < n; c++)
            y[c] += A[n * i + c] * xi;
    }
}
