/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * linalg.h -- small dense linear algebra for the IK solvers: SVD, pseudo-inverse, damped solves,
 * Cholesky. Sizes of interest: 3..18 rows x 3..90 columns (Jacobians).
 *
 * Conventions: matrices are row-major double arrays (a[n*r + c] is row r, column c of a matrix
 * with n columns), as everywhere in marey. Nothing here allocates: callers pass workspace of the
 * size the *_work_size function gives. Functions that cannot fail return void.
 *
 * Why one-sided Jacobi (Hestenes) for the SVD, and not an eigen-decomposition of J J^t or J^t J:
 * the Gram matrix squares the condition number, so near a singular pose (a straight arm, where IK
 * lives) the small singular values -- exactly the ones a damped or pseudo-inverse step is most
 * sensitive to -- come out with absolute error ~ eps * sigma_max^2 / sigma_i, i.e. lose half the
 * digits. One-sided Jacobi orthogonalizes the rows (or columns) of J itself and finds every singular
 * value to high *relative* accuracy (Demmel & Veselic 1992). Its cost is k^2/2 * l * sweeps with
 * k = min(m, n), l = max(m, n): we always orthogonalize the *short* side (the 6 or 12 rows of a
 * Jacobian, not its 90 columns), which keeps rotations cheap (rows of length l are contiguous) and
 * gives a thin SVD directly. For 6 x 7 it converges in 5-7 sweeps, a few microseconds.
 *
 * Table of contents:
 *   mr_lin_svd_work_size, mr_lin_svd     thin SVD A = U diag(S) V^t, S descending
 *   mr_lin_svd_warm                      the same, warm-started from an earlier U
 *   mr_lin_svd_rank                      number of singular values above a relative cutoff
 *   mr_lin_pinv_apply                    x = A+ b from an SVD, with a relative cutoff
 *   mr_lin_damped_apply                  x = sum s/(s^2 + l^2) v (u.b): damped least squares
 *   mr_lin_pinv                          the explicit pseudo-inverse n x m
 *   mr_lin_cholesky, mr_lin_cholesky_solve   SPD factor and solve
 *   mr_lin_dls_solve                     x = A^t (A A^t + l^2 I)^-1 b through Cholesky (fast DLS)
 *   mr_lin_matmul, mr_lin_matvec, mr_lin_matvec_t   small products
 */
#ifndef MAREY_LINALG_H
#define MAREY_LINALG_H

#include <stddef.h>

#include "marey.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Relative singular-value cutoff of the pseudo-inverse by default: singular values below
 * MR_LIN_RCOND * sigma_max are treated as zero. 1e-10 keeps directions that are merely
 * ill-conditioned (a bent-but-almost-straight arm has sigma_min / sigma_max ~ 1e-3..1e-6) while
 * dropping the ones that are zero up to rounding (~1e-16 relative, amplified by Jacobian
 * accumulation to ~1e-13). */
#define MR_LIN_RCOND 1e-10

/* Jacobi convergence: rows i, j count as orthogonal when |<ri, rj>| <= MR_LIN_JACOBI_EPS |ri||rj|.
 * A few units of double rounding (2.2e-16): tighter never converges, looser leaves visible
 * non-orthogonality in V. */
#define MR_LIN_JACOBI_EPS 1e-15

/* A row whose squared norm is below this fraction of |A|_F^2 (norm below ~1e-15 of |A|_F: a few
 * units of rounding) is treated as zero by the Jacobi sweeps; its singular value comes out at that
 * noise level, far below MR_LIN_RCOND. */
#define MR_LIN_NEGLIGIBLE 1e-30

/* Sweeps before giving up (convergence is quadratic; 6x90 needs ~8). */
#define MR_LIN_JACOBI_MAX_SWEEPS 60

/* doubles of workspace mr_lin_svd needs for an m x n matrix */
size_t mr_lin_svd_work_size(size_t m, size_t n);

/* Thin SVD of A (m x n): k = min(m, n); U is m x k, S has k entries (descending, >= 0), V is n x k,
 * and A = U diag(S) V^t. Columns of U and V that belong to non-zero singular values are
 * orthonormal; those of exactly zero singular values are zero vectors in the orthogonalized factor
 * (the thin factor cannot determine them; no user of this needs them).
 * Status: MR_ERR_ARG (NULL, m or n zero), MR_ERR_NONFINITE (A not finite),
 * MR_ERR_SINGULAR (no convergence after MR_LIN_JACOBI_MAX_SWEEPS: should not happen).
 * work: mr_lin_svd_work_size(m, n) doubles. */
mr_status mr_lin_svd(size_t m, size_t n, const double *A, double *U, double *S, double *V,
                     double *work);

/* The same SVD, warm-started from the U of an earlier mr_lin_svd / mr_lin_svd_warm of a matrix of
 * the same shape (on entry U holds it; on exit the new U). For m <= n (the rows are
 * orthogonalized) that U is the transpose of the product of the plane rotations, an orthogonal
 * matrix whatever the singular values, so B = U^t A is an orthogonal transformation of A (the
 * same kind of rounding a sweep's rotations add): when A is near the earlier matrix (consecutive
 * IK iterations) B's rows are nearly orthogonal and one or two sweeps finish, instead of 5-7.
 * Same result up to rounding (the SVD is unique up to signs and the order of equal singular
 * values) and the same accuracy. m > n: the cold mr_lin_svd (U is not orthogonal there). */
mr_status mr_lin_svd_warm(size_t m, size_t n, const double *A, double *U, double *S, double *V,
                          double *work);

/* Number of singular values > rcond * S[0] (S descending, k entries). */
size_t mr_lin_svd_rank(size_t k, const double *S, double rcond);

/* x (n) = V diag(1/S_i for S_i > rcond * S_0, else 0) U^t b (b has m entries). */
void mr_lin_pinv_apply(size_t m, size_t n, size_t k, const double *U, const double *S,
                       const double *V, double rcond, const double *b, double *x);

/* x (n) = sum_i S_i / (S_i^2 + lambda^2) V_i (U_i . b): the damped least-squares solution
 * argmin |A x - b|^2 + lambda^2 |x|^2. */
void mr_lin_damped_apply(size_t m, size_t n, size_t k, const double *U, const double *S,
                         const double *V, double lambda, const double *b, double *x);

/* Explicit pseudo-inverse Ap (n x m) of A (m x n) with relative cutoff rcond.
 * work: mr_lin_pinv_work_size(m, n) doubles. */
size_t mr_lin_pinv_work_size(size_t m, size_t n);
mr_status mr_lin_pinv(size_t m, size_t n, const double *A, double rcond, double *Ap, double *work);

/* Cholesky A = L L^t of a symmetric positive definite n x n matrix (only its lower triangle is
 * read); L lower-triangular n x n (upper part zeroed). MR_ERR_SINGULAR when a pivot is <= 0. */
mr_status mr_lin_cholesky(size_t n, const double *A, double *L);
/* x = (L L^t)^-1 b; x may alias b. */
void mr_lin_cholesky_solve(size_t n, const double *L, const double *b, double *x);

/* x (n) = A^t (A A^t + lambda^2 I)^-1 b for A m x n, lambda > 0, through Cholesky of the m x m
 * matrix: the fast damped least-squares step when the short side is the rows.
 * work: m*m + m*m + m doubles. MR_ERR_SINGULAR if lambda == 0 and A A^t is singular. */
mr_status mr_lin_dls_solve(size_t m, size_t n, const double *A, double lambda, const double *b,
                           double *x, double *work);

/* C (m x p) = A (m x n) B (n x p) */
void mr_lin_matmul(size_t m, size_t n, size_t p, const double *A, const double *B, double *C);
/* y (m) = A (m x n) x */
void mr_lin_matvec(size_t m, size_t n, const double *A, const double *x, double *y);
/* y (n) = A^t x, A m x n, x (m) */
void mr_lin_matvec_t(size_t m, size_t n, const double *A, const double *x, double *y);

#ifdef __cplusplus
}
#endif

#endif /* MAREY_LINALG_H */
