/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * ik_step.c -- the step of one Jacobian iteration and its per-column limits: pinv (Cholesky fast
 * path and SVD), dls, sdls and transpose with the trust-region clamp, the secondary (null-space)
 * task, the error clamp and the reach (see ik.c for the rules).
 */
#include "ik_internal.h"

/* ---- per-column step limits ---- */

/* Each column's per-iteration bound for max_step: max_step rad for rotations, max_step x reach
 * for prismatic DOFs, MR_IK_MAX_STRETCH_STEP for stretch; cached in col_lim for the max_step it
 * was made for (steps test it several times per iteration). */
static const double *column_limits(mr_ik *ik, double max_step)
{
    if (ik->col_lim_for != max_step) {
        for (size_t c = 0; c < ik->nA; c++) {
            double lim = max_step;
            if (ik->col_kind[c] == MR_JOINT_PRISMATIC)
                lim = max_step * (ik->reach > 0.0 ? ik->reach : 1.0);
            else if (ik->col_kind[c] == MR_DOF_STRETCH)
                lim = MR_IK_MAX_STRETCH_STEP;
            ik->col_lim[c] = lim;
        }
        ik->col_lim_for = max_step;
    }
    return ik->col_lim;
}

/* The bounds are on the real motion of a DOF, hs_c = w_c h_c (w_c = 1 - stiffness), while the
 * steps below are solved for h in the weighted coordinates (J W h = e, see ik.c). They test h
 * against lim_c / w_c, the same bound in h's coordinates. Bounding h itself instead would cap a
 * stiff DOF's real motion at w_c lim_c: Rigify's stretch (stiffness 1 - 0.1^2 = 0.99) then moves
 * ~0.5 % per iteration and an out-of-reach target needs thousands of iterations
 * (RIGIFY_NOTES.md, cause 2). Stiffness keeps its meaning (the least-norm step in the weighted
 * coordinates moves a stiff DOF only where the others cannot do the job). A DOF of weight 0 has
 * a zero column and never moves: no bound. */
static double weighted_limit(const mr_ik *ik, const double *lim, size_t c)
{
    return ik->col_w[c] > 0.0 ? lim[c] / ik->col_w[c] : INFINITY;
}

/* max over columns of |w_c h_c| / (its per-iteration bound): the weighted step h fits when <= 1 */
static double step_ratio(mr_ik *ik, const double *h, double max_step)
{
    const double *lim = column_limits(ik, max_step);
    double f = 0.0;
    for (size_t c = 0; c < ik->nA; c++)
        f = fmax(f, fabs(h[c]) / weighted_limit(ik, lim, c));
    return f;
}

/* Uniform scale factor <= 1 that keeps the real step hs within the per-iteration bounds. */
double mr_ik_step_scale(mr_ik *ik, const double *hs, double max_step)
{
    const double *lim = column_limits(ik, max_step);
    double f = 1.0;
    for (size_t c = 0; c < ik->nA; c++) {
        double a = fabs(hs[c]);
        if (a * f > lim[c])
            f = lim[c] / a;
    }
    return f;
}

/* step_ratio <= 1, for the trust-region tests of the weighted step h */
static int weighted_step_fits(mr_ik *ik, const double *h, double max_step)
{
    return step_ratio(ik, h, max_step) <= 1.0;
}

/* ---------------------------------------------------------------------------------------------
 * steps
 * ------------------------------------------------------------------------------------------- */

/* h (n) = sum_i S_i / (S_i^2 + lambda^2) alpha_i V_i: mr_lin_damped_apply with the projections
 * alpha_i = u_i . e already made (the trust-region search tries many lambdas on one SVD). */
static void damped_from_alpha(size_t n, size_t k, const double *S, const double *V,
                              const double *alpha, double lambda, double *h)
{
    double f[64]; /* k <= m = 3 or 6 rows per goal; larger k takes the slow path below */
    double l2 = lambda * lambda;
    if (k <= sizeof f / sizeof f[0]) {
        for (size_t i = 0; i < k; i++) {
            double den = S[i] * S[i] + l2;
            f[i] = den > 0.0 ? S[i] / den * alpha[i] : 0.0;
        }
        for (size_t c = 0; c < n; c++) {
            const double *v = V + k * c;
            double x = 0.0;
            for (size_t i = 0; i < k; i++)
                x += v[i] * f[i];
            h[c] = x;
        }
        return;
    }
    for (size_t c = 0; c < n; c++)
        h[c] = 0.0;
    for (size_t i = 0; i < k; i++) {
        double den = S[i] * S[i] + l2;
        if (!(den > 0.0))
            continue;
        double fi = S[i] / den * alpha[i];
        for (size_t c = 0; c < n; c++)
            h[c] += V[k * c + i] * fi;
    }
}

/* the smallest per-iteration bound of an active column, in the weighted coordinates of h */
static double min_step_limit(mr_ik *ik, double max_step)
{
    const double *lim = column_limits(ik, max_step);
    double m = INFINITY;
    for (size_t c = 0; c < ik->nA; c++)
        m = fmin(m, weighted_limit(ik, lim, c));
    return m;
}

/* h = J^t (G + lambda^2 I)^-1 e through a Cholesky factor of G + lambda^2 I into Ld (G's lower
 * triangle is read); returns step_ratio of h, or -1 if the factorization failed. */
static double damped_cholesky(mr_ik *ik, const double *Jl, const double *G, double *Ld, double l2,
                              const double *e, double max_step, double *y, double *h)
{
    size_t m = ik->m, nA = ik->nA;
    double *Gd = ik->chol + 3 * m * m + 2 * m;
    for (size_t i = 0; i < m; i++)
        for (size_t j = 0; j <= i; j++)
            Gd[m * i + j] = G[m * i + j] + (i == j ? l2 : 0.0);
    if (mr_lin_cholesky(m, Gd, Ld) != MR_OK)
        return -1.0;
    mr_lin_cholesky_solve(m, Ld, e, y);
    mr_lin_matvec_t(m, nA, Jl, y, h);
    return step_ratio(ik, h, max_step);
}

/* The pinv step without an SVD, when J (m x nA, m <= nA) has full row rank and is far from
 * singular: h = J^t (J J^t)^-1 e (the minimum-norm solution of J h = e, i.e. J+ e), plus the
 * null-space term (J+ J - I) C = J^t (J J^t)^-1 (J C) - C. A 6 x 7 Jacobian costs ~400 flops this
 * way against ~20k instructions for its Jacobi SVD. When the step does not fit max_step, the
 * trust-region step of the SVD path is found the same way on the Cholesky factors of
 * G + lambda^2 I (the same damped least-squares step, h(lambda) = J^t (J J^t + lambda^2 I)^-1 e):
 * the smallest lambda at which it fits, to MR_IK_TR_REL (see compute_step). Returns 0 with h set,
 * or -1 when the caller must take the SVD path: J J^t not positive definite or the residual check
 * (MR_IK_CHOL_RESID) failed. */
static int pinv_cholesky(mr_ik *ik, const double *Jl, const double *e, double max_step,
                         const double *C, double *h)
{
    size_t m = ik->m, nA = ik->nA;
    double *G = ik->chol, *L = G + m * m, *Ld = L + m * m, *y = Ld + m * m, *r = y + m;
    double tr = 0.0;
    for (size_t i = 0; i < m; i++) {
        const double *ji = Jl + nA * i;
        for (size_t j = 0; j <= i; j++) {
            const double *jj = Jl + nA * j;
            double acc = 0.0;
            for (size_t c = 0; c < nA; c++)
                acc += ji[c] * jj[c];
            G[m * i + j] = acc;
        }
        tr += G[m * i + i];
    }
    if (mr_lin_cholesky(m, G, L) != MR_OK)
        return -1;
    mr_lin_cholesky_solve(m, L, e, y);
    mr_lin_matvec_t(m, nA, Jl, y, h);
    mr_lin_matvec(m, nA, Jl, h, r);
    double emax = 0.0, rmax = 0.0, e2 = 0.0;
    for (size_t i = 0; i < m; i++) {
        emax = fmax(emax, fabs(e[i]));
        rmax = fmax(rmax, fabs(r[i] - e[i]));
        e2 += e[i] * e[i];
    }
    if (rmax > MR_IK_CHOL_RESID * emax)
        return -1;
    double ratio = step_ratio(ik, h, max_step);
    if (ratio > 1.0 && tr > 0.0) {
        /* The smallest lambda whose step fits: step_ratio(h(lambda)) = 1, found on
         * u = log lambda by the secant method, safeguarded by a bracket, on g(u) = log ratio
         * (g falls from log ratio_0 > 0 to below 0, with slope in [-2, 0]; |h| ~ lambda^-2 once
         * lambda exceeds the singular values that carry the step, so g is close to linear in u
         * there and the secant converges in a few trials, each a 6 x 6 Cholesky; bisection
         * would need ~12).
         * Bracket: lo = 1e-12 s_0 (s_0 <= sqrt(tr G) <= sqrt(m) s_0), where the step is the
         * undamped one that does not fit; hi, where it surely fits: every s / (s^2 + lambda^2)
         * <= 1 / (2 lambda), so |h(lambda)|_inf <= |h|_2 <= |e|_2 / (2 lambda), within the
         * smallest per-DOF bound once lambda >= |e|_2 / (2 min_limit). Stop when the step fits
         * and is within MR_IK_TR_REL of the bound (the SVD path's bisection stops at lambda
         * within MR_IK_TR_REL, i.e. a step within ~2 MR_IK_TR_REL of it: the same). */
        double ulo = log(sqrt(tr) * MR_IK_TR_LAMBDA_LO);
        double uhi = log(fmax(sqrt(e2) / (2.0 * min_step_limit(ik, max_step)), exp(ulo)));
        double f = damped_cholesky(ik, Jl, G, Ld, exp(2.0 * uhi), e, max_step, y, h);
        if (f < 0.0)
            return -1;
        double ghi = log(fmax(f, 1e-300));
        double *trial = ik->hs; /* nA, free until the caller fills it from h */
        /* the secant's last two points; the first trial is where the lambda^-2 asymptote
         * through hi reaches ratio 1 (the true ratio lies below that asymptote, so the trial
         * fits and tightens hi) */
        double ua = uhi, ga = ghi, u = uhi + 0.5 * ghi;
        for (int it = 0; it < MR_IK_TR_BISECT && ghi < log(1.0 - MR_IK_TR_REL) &&
                         uhi - ulo > MR_IK_TR_REL;
             it++) {
            if (!(u > ulo && u < uhi))
                u = 0.5 * (ulo + uhi); /* the secant left the bracket: bisect */
            f = damped_cholesky(ik, Jl, G, Ld, exp(2.0 * u), e, max_step, y, trial);
            if (f < 0.0)
                return -1;
            double g = log(fmax(f, 1e-300));
            if (g <= 0.0) { /* fits: the new hi, keep its step */
                uhi = u, ghi = g;
                memcpy(h, trial, sizeof(double) * nA);
            } else {
                ulo = u;
            }
            double un = g != ga ? u - g * (u - ua) / (g - ga) : 0.5 * (ulo + uhi);
            ua = u, ga = g, u = un;
        }
    }
    if (C) {
        /* t = J^t G^-1 (J C), the row-space part of C; checked like the primary step (with
         * e = 0, as in mr_ik_null_space_term, that check was vacuous): J t must give back J C */
        double *jc = r, *t = ik->hs; /* hs: free until the caller fills it from h */
        mr_lin_matvec(m, nA, Jl, C, jc);
        mr_lin_cholesky_solve(m, L, jc, y);
        mr_lin_matvec_t(m, nA, Jl, y, t);
        double cmax = 0.0, dmax = 0.0;
        for (size_t i = 0; i < m; i++) {
            const double *ji = Jl + nA * i;
            double v = 0.0;
            for (size_t c = 0; c < nA; c++)
                v += ji[c] * t[c];
            cmax = fmax(cmax, fabs(jc[i]));
            dmax = fmax(dmax, fabs(v - jc[i]));
        }
        if (dmax > MR_IK_CHOL_RESID * cmax)
            return -1;
        for (size_t c = 0; c < nA; c++)
            h[c] += t[c] - C[c];
    }
    return 0;
}

/* h (nA) from the weighted, lock-reduced Jacobian Jl and error e, by method; adds the null-space
 * term for C (may be NULL). Returns 0, or -1 if the SVD failed. */
int mr_ik_compute_step(mr_ik *ik, int method, const double *Jl, const double *e, double mu,
                        double gamma_max, double max_step, const double *C, double *h)
{
    size_t m = ik->m, nA = ik->nA, k = m < nA ? m : nA;
    if (method == MR_IK_TRANSPOSE) {
        double *g = ik->tmp; /* m */
        mr_lin_matvec_t(m, nA, Jl, e, h);
        mr_lin_matvec(m, nA, Jl, h, g);
        double num = 0.0, den = 0.0;
        for (size_t i = 0; i < m; i++)
            num += e[i] * g[i], den += g[i] * g[i];
        double alpha = den > 0.0 ? num / den : 0.0;
        for (size_t c = 0; c < nA; c++)
            h[c] *= alpha;
        return 0;
    }
    if (method == MR_IK_PINV && m <= nA && pinv_cholesky(ik, Jl, e, max_step, C, h) == 0)
        return 0;
    mr_status sst = ik->svd_warm ? mr_lin_svd_warm(m, nA, Jl, ik->U, ik->S, ik->V, ik->svd_work)
                                 : mr_lin_svd(m, nA, Jl, ik->U, ik->S, ik->V, ik->svd_work);
    ik->svd_warm = sst == MR_OK;
    if (sst != MR_OK)
        return -1;
    const double *U = ik->U, *S = ik->S, *V = ik->V;
    if (method == MR_IK_PINV || method == MR_IK_DLS) {
        double lambda = 0.0;
        if (method == MR_IK_PINV) {
            mr_lin_pinv_apply(m, nA, k, U, S, V, MR_LIN_RCOND, e, h);
        } else {
            double s0 = S[0], smin = S[k - 1];
            double l2 = (mu * s0) * (mu * s0);
            double eps = MR_IK_DLS_SING_EPS * s0;
            lambda = sqrt(l2);
            mr_lin_damped_apply(m, nA, k, U, S, V, lambda, e, h);
            /* the singular-region term only where it has something to bound (see the rule) */
            if (smin < eps && !weighted_step_fits(ik, h, max_step)) {
                l2 += eps * eps - smin * smin;
                lambda = sqrt(l2);
                mr_lin_damped_apply(m, nA, k, U, S, V, lambda, e, h);
            }
        }
        /* Trust region: a step longer than max_step is replaced by the damped step whose damping
         * makes it just fit (bisection on log lambda), not by the uniformly shrunk one: near a
         * singular pose the latter spends the whole step on the near-singular direction. */
        if (S[0] > 0.0 && !weighted_step_fits(ik, h, max_step)) {
            /* the projections u_i . e once; each trial damping then costs k x nA */
            double *alpha = ik->tmp;
            for (size_t i = 0; i < k; i++) {
                double a = 0.0;
                for (size_t j = 0; j < m; j++)
                    a += U[k * j + i] * e[j];
                alpha[i] = a;
            }
            double lo = lambda > 0.0 ? lambda : S[0] * MR_IK_TR_LAMBDA_LO, hi = S[0] * MR_IK_TR_LAMBDA_HI;
            for (int it = 0; it < MR_IK_TR_BISECT && hi > lo * (1.0 + MR_IK_TR_REL); it++) {
                double mid = sqrt(lo * hi);
                damped_from_alpha(nA, k, S, V, alpha, mid, h);
                if (!weighted_step_fits(ik, h, max_step))
                    lo = mid;
                else
                    hi = mid;
            }
            damped_from_alpha(nA, k, S, V, alpha, hi, h);
        }
    } else { /* SDLS */
        size_t nb = m / 3;
        for (size_t c = 0; c < nA; c++)
            h[c] = 0.0;
        size_t r = mr_lin_svd_rank(k, S, MR_LIN_RCOND);
        /* rho_j does not depend on the singular triple: once per step */
        double *rho = ik->tmp; /* nA (tmp holds max(nA, m)) */
        for (size_t c = 0; c < nA; c++) {
            double rc = 0.0;
            for (size_t b = 0; b < nb; b++) {
                double j0 = Jl[nA * (3 * b) + c], j1 = Jl[nA * (3 * b + 1) + c],
                       j2 = Jl[nA * (3 * b + 2) + c];
                rc += sqrt(j0 * j0 + j1 * j1 + j2 * j2);
            }
            rho[c] = rc;
        }
        for (size_t i = 0; i < r; i++) {
            double alpha = 0.0, N = 0.0, M = 0.0;
            for (size_t j = 0; j < m; j++)
                alpha += U[k * j + i] * e[j];
            for (size_t b = 0; b < nb; b++) {
                double a0 = U[k * (3 * b) + i], a1 = U[k * (3 * b + 1) + i], a2 = U[k * (3 * b + 2) + i];
                N += sqrt(a0 * a0 + a1 * a1 + a2 * a2);
            }
            for (size_t c = 0; c < nA; c++)
                M += fabs(V[k * c + i]) * rho[c];
            M /= S[i];
            double gamma = gamma_max * (M > N ? N / M : 1.0);
            /* gamma bounds the real joint change w_c h_c (see weighted_limit) */
            double f = alpha / S[i], mx = 0.0;
            for (size_t c = 0; c < nA; c++)
                mx = fmax(mx, fabs(f * V[k * c + i]) * ik->col_w[c]);
            if (mx > gamma)
                f *= gamma / mx;
            for (size_t c = 0; c < nA; c++)
                h[c] += f * V[k * c + i];
        }
        double mx = 0.0;
        for (size_t c = 0; c < nA; c++)
            mx = fmax(mx, fabs(h[c]) * ik->col_w[c]);
        if (mx > gamma_max)
            for (size_t c = 0; c < nA; c++)
                h[c] *= gamma_max / mx;
    }
    if (C) {
        /* h += (J+ J - I) C, J+ J = V_r V_r^t over the kept singular values */
        size_t r = mr_lin_svd_rank(k, S, MR_LIN_RCOND);
        for (size_t c = 0; c < nA; c++)
            h[c] -= C[c];
        for (size_t i = 0; i < r; i++) {
            double d = 0.0;
            for (size_t c = 0; c < nA; c++)
                d += V[k * c + i] * C[c];
            for (size_t c = 0; c < nA; c++)
                h[c] += V[k * c + i] * d;
        }
    }
    return 0;
}

/* secondary-task vector C = w (Theta - Theta_pref), in the weighted coordinates. A spherical
 * bone's three columns share one rotation vector log(q_pref^-1 q) (dof_diff's), made once. */
void mr_ik_secondary_vector(const mr_ik *ik, const double *pose, const double *pref, double w,
                             double *C)
{
    int vbone = -1;
    double v[3] = {0.0, 0.0, 0.0};
    for (size_t c = 0; c < ik->nA; c++) {
        if (ik->col_kind[c] != MR_JOINT_SPHERICAL) {
            C[c] = w * mr_ik_dof_diff(ik, c, pref, pose);
            continue;
        }
        int bone = ik->col_bone[c];
        if (bone != vbone) {
            const double *pa = pref + (size_t)bone * MR_POSE_STRIDE + 3;
            const double *pb = pose + (size_t)bone * MR_POSE_STRIDE + 3;
            double qc[4], qd[4];
            mr_quat_conjugate(pa, qc);
            mr_quat_mul(qc, pb, qd);
            mr_quat_to_rotvec_unchecked(qd, v);
            vbone = bone;
        }
        C[c] = w * v[ik->col_axis[c]];
    }
}

/* The error the step aims at (the objective stays the true error):
 * - a target farther from its chain root's head o than the chain can reach (reach_g, the sum of
 *   the rigid head-to-head offsets along the chain and the last one to the effector, measured in
 *   the starting pose; infinite when the chain can stretch or slide) is replaced by the point at
 *   distance reach_g from o towards it (only when o cannot move: no active DOF above the chain
 *   root). The closest reachable pose then becomes an exact
 *   solution of the aimed-at problem (the arm pointing at the target), which Newton-type steps
 *   converge to, instead of over-asking along the near-singular "extend" direction.
 * - sdls only: each goal's position block is clamped to MR_IK_ERR_CLAMP x its chain length
 *   (Buss & Kim's e-clamping, part of their algorithm). */
void mr_ik_clamp_error(const mr_ik *ik, const double *mats, int method, const double *E, double *Ec)
{
    size_t r = 0;
    for (size_t g = 0; g < ik->G; g++) {
        double w = ik->goals[g].weight;
        double e[3] = {E[r], E[r + 1], E[r + 2]};
        double R = ik->goal_reach[g];
        if (isfinite(R)) {
            const double *M = mats + 16 * (size_t)ik->chain_root[g];
            const double *t = ik->tgt + g * MR_IK_TARGET_STRIDE;
            double d[3] = {t[0] - M[3], t[1] - M[7], t[2] - M[11]};
            double nd = sqrt(mr_vec3_dot(d, d));
            if (nd > R) {
                double p[3];
                mr_skel_point(mats, ik->eff_bone[g], ik->eff_local + 3 * g, p);
                for (int i = 0; i < 3; i++)
                    e[i] = w * (M[4 * i + 3] + d[i] * (R / nd) - p[i]);
            }
        }
        if (method == MR_IK_SDLS) {
            double n2 = mr_vec3_dot(e, e), dmax = MR_IK_ERR_CLAMP * ik->goal_len[g] * w;
            if (n2 > dmax * dmax)
                for (int i = 0; i < 3; i++)
                    e[i] *= dmax / sqrt(n2);
        }
        for (int i = 0; i < 3; i++, r++)
            Ec[r] = e[i];
        if (ik->orient[g])
            for (int i = 0; i < 3; i++, r++)
                Ec[r] = E[r];
    }
}

/* reach_g of every goal (see clamp_error) from mats of the starting pose */
void mr_ik_compute_reach(mr_ik *ik, const double *mats)
{
    for (size_t g = 0; g < ik->G; g++) {
        if (ik->goal_slides[g]) {
            ik->goal_reach[g] = INFINITY;
            continue;
        }
        double p[3], R = 0.0;
        mr_skel_point(mats, ik->eff_bone[g], ik->eff_local + 3 * g, p);
        int a = (ik->goals[g].use_tail || ik->goals[g].use_point) ? (int)ik->eff_bone[g]
                                                                  : mr_skel_parent(ik->s, ik->eff_bone[g]);
        const double *M = mats + 16 * (size_t)a;
        double d[3] = {p[0] - M[3], p[1] - M[7], p[2] - M[11]};
        R += sqrt(mr_vec3_dot(d, d));
        while (a != ik->chain_root[g]) {
            int pa = mr_skel_parent(ik->s, (size_t)a);
            const double *P = mats + 16 * (size_t)pa;
            M = mats + 16 * (size_t)a;
            double e[3] = {M[3] - P[3], M[7] - P[7], M[11] - P[11]};
            R += sqrt(mr_vec3_dot(e, e));
            a = pa;
        }
        ik->goal_reach[g] = R;
    }
}

/* ---- stretch to the reach (RIGIFY_NOTES.md, cause 2) ---- */

/* A stiff stretch DOF (Rigify: stiffness 0.99) is the only way to a target beyond the chain's
 * reach, and the step cannot take it there quickly: as the chain straightens, its rotations'
 * extension column shrinks towards the stretch column's 1 % size, the least-norm step asks those
 * near-singular rotations for large turns, the trust region damps the step to fit them, and the
 * damping (lambda well above the stretch column's singular value) all but cancels the stretch
 * part: the chain crept ~0.05 % of its length per iteration. What the stretch must at least do is
 * known in closed form: the stretched chain reaches no farther than R, the sum of its segments
 * (chain root's head -> each next chain bone's head -> the effector, at the current scales), and a
 * bone scaled by f = 1 + delta lengthens its segment l by exactly delta l (its children keep
 * their size: the skeleton divides f out of them). So while the target is beyond R the stretch
 * DOFs are moved, before the iteration's step, by the least-norm split of the missing length
 * D = d - R that the weighted step itself would make along a straight chain: delta_i =
 * w_i^2 l_i D / sum_j w_j^2 l_j^2 (sum_i delta_i l_i = D, stiffer bones stretch less), each
 * clamped to MR_IK_MAX_STRETCH_STEP. Afterwards R = d: no pose with less stretch (in that split)
 * reaches the target, and the rotations then only have to point the chain at it, which the step
 * does in a few iterations. In reach (d <= R) nothing is changed: the stiffness alone decides.
 * Only for goals whose chain root's head cannot move (no active DOF above it), whose chain has no
 * prismatic DOF and whose stretch bones move no other goal's effector (there the split would be
 * this goal's alone to decide). Returns 1 when it changed pose (the caller re-evaluates). */
int mr_ik_stretch_to_reach(mr_ik *ik, double *pose, const double *mats, double slack)
{
    int changed = 0;
    const mr_skel *s = ik->s;
    for (size_t g = 0; g < ik->G; g++) {
        if (!ik->goal_slides[g])
            continue;
        int root = ik->chain_root[g];
        int ok = 1;
        for (int a = mr_skel_parent(s, (size_t)root); a >= 0 && ok; a = mr_skel_parent(s, (size_t)a))
            ok = !ik->bone_active[a];
        if (!ok)
            continue;
        const double *t = ik->tgt + g * MR_IK_TARGET_STRIDE;
        const double *Mr = mats + 16 * (size_t)root;
        double dv[3] = {t[0] - Mr[3], t[1] - Mr[7], t[2] - Mr[11]};
        double d = sqrt(mr_vec3_dot(dv, dv));
        /* R, and the weighted sums of the split, walking the chain from the effector up */
        double p[3], R = 0.0, den = 0.0;
        mr_skel_point(mats, ik->eff_bone[g], ik->eff_local + 3 * g, p);
        int first = (ik->goals[g].use_tail || ik->goals[g].use_point) ? (int)ik->eff_bone[g]
                                                                      : mr_skel_parent(s, ik->eff_bone[g]);
        int any = 0;
        for (int a = first; a >= 0 && ok; a = mr_skel_parent(s, (size_t)a)) {
            const double *M = mats + 16 * (size_t)a;
            double e[3] = {p[0] - M[3], p[1] - M[7], p[2] - M[11]};
            double l = sqrt(mr_vec3_dot(e, e));
            R += l;
            for (size_t c = 0; c < ik->nA; c++) {
                if (ik->col_bone[c] != a)
                    continue;
                if (ik->col_kind[c] == MR_JOINT_PRISMATIC)
                    ok = 0;
                if (ik->col_kind[c] != MR_DOF_STRETCH)
                    continue;
                for (size_t h = 0; h < ik->G && ok; h++)
                    if (h != g && ik->moves[h * ik->n + (size_t)a])
                        ok = 0;
                den += ik->col_w[c] * ik->col_w[c] * l * l;
                any = 1;
            }
            p[0] = M[3], p[1] = M[7], p[2] = M[11];
            if (a == root)
                break;
        }
        double D = d - R;
        if (!ok || !any || !(den > 0.0) || !(D > slack))
            continue;
        /* second walk: apply the split (mats still describe the pose before any change) */
        mr_skel_point(mats, ik->eff_bone[g], ik->eff_local + 3 * g, p);
        for (int a = first; a >= 0; a = mr_skel_parent(s, (size_t)a)) {
            const double *M = mats + 16 * (size_t)a;
            double e[3] = {p[0] - M[3], p[1] - M[7], p[2] - M[11]};
            double l = sqrt(mr_vec3_dot(e, e));
            for (size_t c = 0; c < ik->nA; c++) {
                if (ik->col_bone[c] != a || ik->col_kind[c] != MR_DOF_STRETCH)
                    continue;
                double delta = ik->col_w[c] * ik->col_w[c] * l * D / den;
                delta = fmin(delta, MR_IK_MAX_STRETCH_STEP);
                if (delta > 0.0) {
                    mr_skel_apply_step(s, pose, 1, ik->cols + c, &delta);
                    changed = 1;
                }
            }
            p[0] = M[3], p[1] = M[7], p[2] = M[11];
            if (a == root)
                break;
        }
    }
    return changed;
}

/* 1 when every goal that misses its tolerance (gerr) is a position goal out of its chain's rigid
 * reach (goal_reach, an upper bound on the root-to-effector distance; infinite for chains that
 * stretch or slide): no start pose can do better, so restarts would only burn time. The chain
 * root's head does not move in a solve (an active DOF above it makes the reach infinite), so
 * ik->mats, the FK of any pose of this solve, gives it. */
int mr_ik_only_out_of_reach(const mr_ik *ik, const double *gerr, double tol, double tol_o)
{
    for (size_t g = 0; g < ik->G; g++) {
        if (gerr[2 * g] <= tol && gerr[2 * g + 1] <= tol_o)
            continue;
        if (!isfinite(ik->goal_reach[g]) || gerr[2 * g + 1] > tol_o)
            return 0;
        const double *M = ik->mats + 16 * (size_t)ik->chain_root[g], *t = ik->tgt + g * MR_IK_TARGET_STRIDE;
        double d[3] = {t[0] - M[3], t[1] - M[7], t[2] - M[11]};
        if (!(sqrt(mr_vec3_dot(d, d)) > ik->goal_reach[g] + tol))
            return 0;
    }
    return 1;
}
