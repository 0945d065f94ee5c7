/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * interp.h -- scalar interpolation (cubic from constraints, Hermite, tangents, Bezier handles)
 * and keyed tracks (scalar and quaternion) evaluated at many times.
 *
 * Conventions (marey.h): double; quat (w, x, y, z). Names: mr_<type>_<verb>(inputs..., outputs...),
 * outputs last (cglm's grammar). static inline helpers cannot fail and check nothing; the rest
 * returns an mr_status and writes its outputs only on MR_OK.
 *
 * Parameters: a segment [t_i, t_{i+1}] is traversed by u = (t - t_i)/(t_{i+1} - t_i) in [0, 1].
 * Tangents m are derivatives: "per u" for mr_hermite / mr_hermite_deriv, "per unit time" for
 * keyed tracks and mr_hermite_to_bezier (scaled by dt = t_{i+1} - t_i inside).
 *
 * Table of contents
 *   constants        MR_PIVOT_EPS
 *   cubic            mr_cubic_constraint, mr_cubic_from_constraints, mr_cubic_eval (inline),
 *                    mr_cubic_eval_deriv (inline)
 *   Hermite          mr_hermite_basis, mr_hermite_basis_deriv, mr_hermite, mr_hermite_deriv,
 *                    (inline), mr_hermite_to_bezier
 *   tangents         mr_tangent_kind, mr_tangent_kind_parse, mr_tangent_kind_name, mr_tangents
 *   tracks           mr_track_eval, mr_quat_track_eval
 *
 * Python mapping (addon/_marey.pyi): cubic_from_constraints -> mr_cubic_from_constraints,
 * hermite -> mr_hermite, hermite_derivative -> mr_hermite_deriv, tangents -> mr_tangents,
 * hermite_to_bezier -> mr_hermite_to_bezier, track_eval -> mr_track_eval,
 * quat_track_eval -> mr_quat_track_eval.
 */
#ifndef MAREY_INTERP_H
#define MAREY_INTERP_H

#include <float.h>

#include <stddef.h>

#include "marey.h"

#ifdef __cplusplus
extern "C" {
#endif

/* A 4x4 constraint system is singular when, after scaling every row to max-norm 1, elimination
 * with partial pivoting meets a pivot below MR_PIVOT_EPS: the condition number is then beyond
 * ~1e12 and the coefficients would carry fewer than ~4 correct digits. */
#define MR_PIVOT_EPS 1e-12

/* Keyed scalar tracks accept values (and per-segment tangent terms m dt) up to this magnitude:
 * a Hermite value is h0 p0 + h1 m0 dt + h2 p1 + h3 m1 dt with |h0|, |h2| <= 1 and |h1|, |h3| <=
 * 4/27 on [0, 1], so with every term within DBL_MAX/4 the sum is below DBL_MAX (no overflow);
 * beyond it a track is MR_ERR_RANGE rather than inf or NaN. */
#define MR_TRACK_VALUE_MAX (DBL_MAX / 4.0)

/* ---------------------------------------------------------------------------------------------
 * Cubic from four constraints
 * ------------------------------------------------------------------------------------------- */

/* "the deriv-th derivative of p at u equals value"; deriv in 0..3. */
typedef struct mr_cubic_constraint {
    double u;
    int deriv;
    double value;
} mr_cubic_constraint;

/* p(u) = a0 + a1 u + a2 u^2 + a3 u^3 meeting four constraints. Row i of A is the deriv_i-th
 * derivative of [1, u, u^2, u^3] at u_i, b_i = value_i; A a = b is solved by Gaussian
 * elimination with partial pivoting. (The seed writes the same system transposed, A^t Q = B^t
 * with Q and B row vectors: a^t A^t = b^t.) MR_ERR_ARG for NULL or deriv outside 0..3,
 * MR_ERR_NONFINITE, MR_ERR_SINGULAR (MR_PIVOT_EPS), e.g. two value constraints at one u or four
 * constraints on the third derivative. */
mr_status mr_cubic_from_constraints(const mr_cubic_constraint c[4], double a[4]);

/* p(u) by Horner. */
static inline double mr_cubic_eval(const double a[4], double u)
{
    return a[0] + u * (a[1] + u * (a[2] + u * a[3]));
}

/* d^k p / du^k at u (k > 3 gives 0, k <= 0 gives p). */
static inline double mr_cubic_eval_deriv(const double a[4], int k, double u)
{
    switch (k) {
    case 1: return a[1] + u * (2.0 * a[2] + u * 3.0 * a[3]);
    case 2: return 2.0 * a[2] + 6.0 * a[3] * u;
    case 3: return 6.0 * a[3];
    default: return k > 3 ? 0.0 : mr_cubic_eval(a, u);
    }
}

/* ---------------------------------------------------------------------------------------------
 * Hermite segments
 * ------------------------------------------------------------------------------------------- */

/* h = (h00, h10, h01, h11)(u): p(u) = h00 p0 + h10 m0 + h01 p1 + h11 m1.
 * h00 = 2u^3 - 3u^2 + 1, h10 = u^3 - 2u^2 + u, h01 = -2u^3 + 3u^2, h11 = u^3 - u^2. */
static inline void mr_hermite_basis(double u, double h[4])
{
    double u2 = u * u, u3 = u2 * u;
    h[0] = 2.0 * u3 - 3.0 * u2 + 1.0;
    h[1] = u3 - 2.0 * u2 + u;
    h[2] = -2.0 * u3 + 3.0 * u2;
    h[3] = u3 - u2;
}

/* d/du of the basis: (6u^2 - 6u, 3u^2 - 4u + 1, -6u^2 + 6u, 3u^2 - 2u). */
static inline void mr_hermite_basis_deriv(double u, double h[4])
{
    double u2 = u * u;
    h[0] = 6.0 * u2 - 6.0 * u;
    h[1] = 3.0 * u2 - 4.0 * u + 1.0;
    h[2] = -6.0 * u2 + 6.0 * u;
    h[3] = 3.0 * u2 - 2.0 * u;
}

/* The Hermite cubic with p(0) = p0, p'(0) = m0, p(1) = p1, p'(1) = m1 (tangents per u). */
static inline double mr_hermite(double p0, double m0, double p1, double m1, double u)
{
    double h[4];
    mr_hermite_basis(u, h);
    return h[0] * p0 + h[1] * m0 + h[2] * p1 + h[3] * m1;
}

/* Its derivative d/du. */
static inline double mr_hermite_deriv(double p0, double m0, double p1, double m1, double u)
{
    double h[4];
    mr_hermite_basis_deriv(u, h);
    return h[0] * p0 + h[1] * m0 + h[2] * p1 + h[3] * m1;
}

/* A segment from (t0, p0) to (t1, p1) with tangents m0, m1 per unit time as the four Bezier
 * control points (time, value) of Blender's F-curve: out = {t0, p0, t0 + dt/3, p0 + m0 dt/3,
 * t1 - dt/3, p1 - m1 dt/3, t1, p1}, dt = t1 - t0. (The Bezier's end derivatives
 * 3 (P1 - P0) / dt = m0 and 3 (P3 - P2) / dt = m1 match the Hermite's; both are cubics, so the
 * curves are the same.) dt/3 is computed as t1/3 - t0/3, finite for any finite times.
 * MR_ERR_NONFINITE (an input), MR_ERR_RANGE (t1 <= t0, or a handle beyond DBL_MAX: e.g.
 * times +-1e308 with a tangent above ~2.7); out written only on MR_OK. */
mr_status mr_hermite_to_bezier(double t0, double p0, double m0, double t1, double p1, double m1,
                               double out[8]);

/* ---------------------------------------------------------------------------------------------
 * Tangents for keyed values (per unit time), times strictly increasing
 * ------------------------------------------------------------------------------------------- */

typedef enum mr_tangent_kind {
    /* m_i = mean of the two one-sided slopes ((p_i - p_{i-1})/dt_{i-1} + (p_{i+1} - p_i)/dt_i)/2 */
    MR_TANGENT_FINITE = 0,
    /* m_i = (p_{i+1} - p_{i-1}) / (t_{i+1} - t_{i-1}) */
    MR_TANGENT_CATMULL_ROM,
    /* m_i = (1 - c) (p_{i+1} - p_{i-1}) / (t_{i+1} - t_{i-1}), c the tension (c = 0: Catmull-Rom,
     * c = 1: zero tangents) */
    MR_TANGENT_CARDINAL,
    MR_TANGENT_COUNT
} mr_tangent_kind;

/* "finite", "catmull_rom", "cardinal" -> kind; MR_ERR_ARG for NULL or an unknown name. */
mr_status mr_tangent_kind_parse(const char *name, mr_tangent_kind *kind);

/* The name of a kind; NULL outside the enum. */
const char *mr_tangent_kind_name(mr_tangent_kind kind);

/* Tangents m[0..n) of keys (times[i], values[i]). At the two ends every kind uses the one-sided
 * slope (p_1 - p_0)/(t_1 - t_0) (and (p_{n-1} - p_{n-2})/(...)), times (1 - c) for cardinal;
 * n = 1 gives m = 0. tension is used by MR_TANGENT_CARDINAL only (any finite value).
 * MR_ERR_ARG (NULL, n = 0, bad kind), MR_ERR_NONFINITE, MR_ERR_RANGE (times not strictly
 * increasing). */
mr_status mr_tangents(const double *times, const double *values, size_t n, mr_tangent_kind kind,
                      double tension, double *m);

/* ---------------------------------------------------------------------------------------------
 * Keyed tracks evaluated at many times (no allocation; the times `at` may come in any order,
 * sorted is fastest)
 * ------------------------------------------------------------------------------------------- */

/* The C1 piecewise Hermite curve through n >= 1 keys with tangents of `kind` (mr_tangents),
 * evaluated at n_at times. Outside [times[0], times[n-1]] the value is clamped to the end value
 * (constant extrapolation, as Blender's default F-curve extrapolation). MR_ERR_ARG, MR_ERR_NONFINITE
 * (keys, tension or `at`), MR_ERR_RANGE (times not strictly increasing; or huge finite keys the
 * curve cannot be evaluated on in double: adjacent times or values whose difference overflows
 * (keys at +-1e308), a tangent that overflows, or a value beyond MR_TRACK_VALUE_MAX). Query
 * times `at` may be any finite value (+-1e308 are clamped). bad_index (may be NULL) gets the
 * index into `at` of a non-finite time, or the key index of a bad key. */
mr_status mr_track_eval(const double *times, const double *values, size_t n, mr_tangent_kind kind,
                        double tension, const double *at, size_t n_at, double *out,
                        size_t *bad_index);

/* A C1 quaternion spline through n >= 1 unit keys (n*4, checked) at strictly increasing times,
 * evaluated at n_at times (out n_at*4, unit quaternions), clamped outside the key range.
 * MR_ERR_RANGE also for adjacent key times whose difference overflows (keys at +-1e308), or so
 * close that an angular velocity overflows.
 *
 * The spline: on segment i (dt_i = t_{i+1} - t_i), squad(q_i, s_i^out, s_{i+1}^in, q_{i+1}, u)
 * with the keys first flipped into one hemisphere chain (q_{i+1} . q_i >= 0). The angular
 * velocity at key i (in the key's body frame, quaternion-log units per time) is the non-uniform
 * Catmull-Rom  w_i = (L+ - L-) / (dt_{i-1} + dt_i),  L+ = log(q_i^-1 q_{i+1}),
 * L- = log(q_i^-1 q_{i-1}) (one-sided L+/dt_0 and -L-/dt_{n-2} at the ends). Since squad's
 * derivative at u = 0 is L+ + 2 log(q_i^-1 s), and at u = 1 is -(L- + 2 log(q_i^-1 s)), the
 * control points  s_i^out = q_i exp((w_i dt_i - L+)/2)  and  s_i^in = q_i exp(-(w_i dt_{i-1} + L-)/2)
 * give both segments meeting at key i the same velocity w_i per unit time: C1 in time for
 * non-uniform keys (uniform keys give Shoemake's s_i = q_i exp(-(L+ + L-)/4)).
 * Output signs follow the keys' hemisphere chain from each segment's first key: pass
 * sign-continuous keys (mr_quat_make_continuous_n) for a sign-continuous output. */
mr_status mr_quat_track_eval(const double *times, const double *quats, size_t n, const double *at,
                             size_t n_at, double *out, size_t *bad_index);

#ifdef __cplusplus
}
#endif

#endif /* MAREY_INTERP_H */
