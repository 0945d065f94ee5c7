/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * interp.c -- cubic from constraints, tangents, keyed scalar and quaternion tracks.
 * Declarations and conventions: interp.h.
 */
#include "interp.h"

#include <math.h>
#include <string.h>

#include "rotation.h"

/* ---------------------------------------------------------------------------------------------
 * Cubic from four constraints
 * ------------------------------------------------------------------------------------------- */

/* Row of A: the k-th derivative of [1, u, u^2, u^3] at u. */
static void cubic_row(double u, int k, double row[4])
{
    switch (k) {
    case 0: row[0] = 1.0; row[1] = u;   row[2] = u * u; row[3] = u * u * u; break;
    case 1: row[0] = 0.0; row[1] = 1.0; row[2] = 2.0 * u; row[3] = 3.0 * u * u; break;
    case 2: row[0] = 0.0; row[1] = 0.0; row[2] = 2.0; row[3] = 6.0 * u; break;
    default: row[0] = 0.0; row[1] = 0.0; row[2] = 0.0; row[3] = 6.0; break;
    }
}

mr_status mr_cubic_from_constraints(const mr_cubic_constraint c[4], double a[4])
{
    if (c == NULL || a == NULL)
        return MR_ERR_ARG;
    double A[4][5]; /* augmented [A | b] */
    for (int i = 0; i < 4; i++) {
        if (c[i].deriv < 0 || c[i].deriv > 3)
            return MR_ERR_ARG;
        if (!isfinite(c[i].u) || !isfinite(c[i].value))
            return MR_ERR_NONFINITE;
        cubic_row(c[i].u, c[i].deriv, A[i]);
        A[i][4] = c[i].value;
        /* Row equilibration: scale each row to max-norm 1, so the pivot test below is relative
         * and large |u| (rows like [1, u, u^2, u^3]) does not look singular or regular by scale
         * alone. (Scaling a row scales its right-hand side; the solution is unchanged.) */
        double mx = 0.0;
        for (int j = 0; j < 4; j++)
            mx = fmax(mx, fabs(A[i][j]));
        if (!isfinite(mx))
            return MR_ERR_RANGE; /* u^3 overflowed */
        for (int j = 0; j < 5; j++)
            A[i][j] /= mx; /* mx >= 1 or = 6 or ... never 0: every row has a nonzero entry */
    }
    /* Gaussian elimination with partial pivoting. */
    for (int col = 0; col < 4; col++) {
        int piv = col;
        for (int r = col + 1; r < 4; r++)
            if (fabs(A[r][col]) > fabs(A[piv][col]))
                piv = r;
        if (fabs(A[piv][col]) < MR_PIVOT_EPS)
            return MR_ERR_SINGULAR;
        if (piv != col) {
            double tmp[5];
            memcpy(tmp, A[col], sizeof tmp);
            memcpy(A[col], A[piv], sizeof tmp);
            memcpy(A[piv], tmp, sizeof tmp);
        }
        for (int r = col + 1; r < 4; r++) {
            double f = A[r][col] / A[col][col];
            for (int j = col; j < 5; j++)
                A[r][j] -= f * A[col][j];
        }
    }
    double x[4];
    for (int i = 3; i >= 0; i--) {
        double s = A[i][4];
        for (int j = i + 1; j < 4; j++)
            s -= A[i][j] * x[j];
        x[i] = s / A[i][i];
    }
    for (int i = 0; i < 4; i++)
        if (!isfinite(x[i]))
            return MR_ERR_RANGE;
    memcpy(a, x, sizeof x);
    return MR_OK;
}

/* ---------------------------------------------------------------------------------------------
 * Tangents
 * ------------------------------------------------------------------------------------------- */

static const char *const TANGENT_NAMES[MR_TANGENT_COUNT] = {"finite", "catmull_rom", "cardinal"};

mr_status mr_tangent_kind_parse(const char *name, mr_tangent_kind *kind)
{
    if (name == NULL || kind == NULL)
        return MR_ERR_ARG;
    for (int k = 0; k < MR_TANGENT_COUNT; k++) {
        if (strcmp(name, TANGENT_NAMES[k]) == 0) {
            *kind = (mr_tangent_kind)k;
            return MR_OK;
        }
    }
    return MR_ERR_ARG;
}

const char *mr_tangent_kind_name(mr_tangent_kind kind)
{
    return ((int)kind >= 0 && kind < MR_TANGENT_COUNT) ? TANGENT_NAMES[kind] : NULL;
}

/* Keys: finite, times strictly increasing. bad_index gets the first bad key. */
static mr_status check_keys(const double *times, const double *values, size_t n, size_t stride,
                            size_t *bad_index)
{
    for (size_t i = 0; i < n; i++) {
        int fin = isfinite(times[i]);
        for (size_t k = 0; k < stride && fin; k++)
            fin = isfinite(values[i * stride + k]);
        if (!fin) {
            if (bad_index)
                *bad_index = i;
            return MR_ERR_NONFINITE;
        }
        if (i > 0 && !(times[i] > times[i - 1])) {
            if (bad_index)
                *bad_index = i;
            return MR_ERR_RANGE;
        }
        /* huge finite keys: the segment length must be finite (times +-1e308 overflow it) and
         * not so small that a bounded difference over it does (8 bounds the quaternion track's
         * log differences, |L+ - L-| <= 2 pi) */
        if (i > 0 && !(isfinite(times[i] - times[i - 1]) && isfinite(8.0 / (times[i] - times[i - 1])))) {
            if (bad_index)
                *bad_index = i;
            return MR_ERR_RANGE;
        }
    }
    return MR_OK;
}

/* The tangent (per unit time) of key i of validated keys. */
static double tangent_at(const double *t, const double *p, size_t n, size_t i, mr_tangent_kind kind,
                         double tension)
{
    if (n < 2)
        return 0.0;
    double scale = kind == MR_TANGENT_CARDINAL ? 1.0 - tension : 1.0;
    if (i == 0)
        return scale * (p[1] - p[0]) / (t[1] - t[0]);
    if (i == n - 1)
        return scale * (p[n - 1] - p[n - 2]) / (t[n - 1] - t[n - 2]);
    if (kind == MR_TANGENT_FINITE)
        return 0.5 * ((p[i] - p[i - 1]) / (t[i] - t[i - 1]) + (p[i + 1] - p[i]) / (t[i + 1] - t[i]));
    return scale * (p[i + 1] - p[i - 1]) / (t[i + 1] - t[i - 1]);
}

mr_status mr_tangents(const double *times, const double *values, size_t n, mr_tangent_kind kind,
                      double tension, double *m)
{
    if (times == NULL || values == NULL || m == NULL || n == 0 || (int)kind < 0 ||
        kind >= MR_TANGENT_COUNT)
        return MR_ERR_ARG;
    if (!isfinite(tension))
        return MR_ERR_NONFINITE;
    mr_status st = check_keys(times, values, n, 1, NULL);
    if (st)
        return st;
    for (size_t i = 0; i < n; i++)
        m[i] = tangent_at(times, values, n, i, kind, tension);
    return MR_OK;
}

/* ---------------------------------------------------------------------------------------------
 * Tracks
 * ------------------------------------------------------------------------------------------- */

/* The segment i with t[i] <= x < t[i+1], for t[0] < x < t[n-1]; starts from a hint (the last
 * segment) so sorted queries walk in O(1) amortized, unsorted ones bisect. */
static size_t find_segment(const double *t, size_t n, double x, size_t hint)
{
    if (hint < n - 1 && t[hint] <= x) {
        if (x < t[hint + 1])
            return hint;
        if (hint + 2 < n && x < t[hint + 2])
            return hint + 1;
    }
    size_t lo = 0, hi = n - 1; /* t[lo] <= x < t[hi] */
    while (hi - lo > 1) {
        size_t mid = lo + (hi - lo) / 2;
        if (t[mid] <= x)
            lo = mid;
        else
            hi = mid;
    }
    return lo;
}

static mr_status check_at(const double *at, size_t n_at, size_t *bad_index)
{
    for (size_t j = 0; j < n_at; j++) {
        if (!isfinite(at[j])) {
            if (bad_index)
                *bad_index = j;
            return MR_ERR_NONFINITE;
        }
    }
    return MR_OK;
}

/* The evaluation bounds of validated scalar keys (MR_TRACK_VALUE_MAX): every value, and every
 * tangent times the length of each segment it serves, within it; bad_index gets the key. */
static mr_status check_track_range(const double *t, const double *p, size_t n, mr_tangent_kind kind,
                                   double tension, size_t *bad_index)
{
    for (size_t i = 0; i < n; i++) {
        double m = tangent_at(t, p, n, i, kind, tension);
        double before = i > 0 ? fabs(m * (t[i] - t[i - 1])) : 0.0;
        double after = i + 1 < n ? fabs(m * (t[i + 1] - t[i])) : 0.0;
        if (!(fabs(p[i]) <= MR_TRACK_VALUE_MAX && before <= MR_TRACK_VALUE_MAX &&
              after <= MR_TRACK_VALUE_MAX)) {
            if (bad_index)
                *bad_index = i;
            return MR_ERR_RANGE;
        }
    }
    return MR_OK;
}

mr_status mr_hermite_to_bezier(double t0, double p0, double m0, double t1, double p1, double m1,
                               double out[8])
{
    if (out == NULL)
        return MR_ERR_ARG;
    if (!isfinite(t0) || !isfinite(p0) || !isfinite(m0) || !isfinite(t1) || !isfinite(p1) ||
        !isfinite(m1))
        return MR_ERR_NONFINITE;
    if (!(t1 > t0))
        return MR_ERR_RANGE;
    double d = t1 / 3.0 - t0 / 3.0; /* dt/3 without overflowing t1 - t0 */
    double b[8] = {t0, p0, t0 + d, p0 + m0 * d, t1 - d, p1 - m1 * d, t1, p1};
    for (int i = 0; i < 8; i++)
        if (!isfinite(b[i]))
            return MR_ERR_RANGE;
    memcpy(out, b, sizeof b);
    return MR_OK;
}

mr_status mr_track_eval(const double *times, const double *values, size_t n, mr_tangent_kind kind,
                        double tension, const double *at, size_t n_at, double *out,
                        size_t *bad_index)
{
    if (times == NULL || values == NULL || n == 0 || (int)kind < 0 || kind >= MR_TANGENT_COUNT ||
        (n_at > 0 && (at == NULL || out == NULL)))
        return MR_ERR_ARG;
    if (!isfinite(tension))
        return MR_ERR_NONFINITE;
    mr_status st = check_keys(times, values, n, 1, bad_index);
    if (st)
        return st;
    if ((st = check_track_range(times, values, n, kind, tension, bad_index)))
        return st;
    if ((st = check_at(at, n_at, bad_index)))
        return st;
    size_t seg = 0;
    for (size_t j = 0; j < n_at; j++) {
        double x = at[j];
        if (x <= times[0]) {
            out[j] = values[0]; /* clamped: constant extrapolation */
            continue;
        }
        if (x >= times[n - 1]) {
            out[j] = values[n - 1];
            continue;
        }
        seg = find_segment(times, n, x, seg);
        double dt = times[seg + 1] - times[seg];
        double u = (x - times[seg]) / dt;
        double m0 = tangent_at(times, values, n, seg, kind, tension);
        double m1 = tangent_at(times, values, n, seg + 1, kind, tension);
        /* per-time tangents become per-u tangents: dp/du = dp/dt * dt */
        out[j] = mr_hermite(values[seg], m0 * dt, values[seg + 1], m1 * dt, u);
    }
    if (bad_index)
        *bad_index = n_at;
    return MR_OK;
}

/* q_a^-1 q_b for unit quaternions, renormalized (so log's unit check passes at any length of
 * track), and its log (vector part). */
static void rel_log(const double qa[4], const double qb[4], double l[3])
{
    double c[4], d[4], lg[4];
    mr_quat_conjugate(qa, c);
    mr_quat_mul(c, qb, d);
    double n = mr_quat_norm(d);
    for (int i = 0; i < 4; i++)
        d[i] /= n;
    (void)mr_quat_log(d, lg); /* unit by construction */
    l[0] = lg[1]; l[1] = lg[2]; l[2] = lg[3];
}

/* out = q exp([0, v]). */
static void mul_exp(const double q[4], const double v[3], double out[4])
{
    double p[4] = {0.0, v[0], v[1], v[2]}, e[4];
    (void)mr_quat_exp(p, e); /* finite input, |e| = 1: cannot fail */
    mr_quat_mul(q, e, out);
}

/* The squad controls of segment seg: keys k[0..3] = q_{seg-1}, q_seg, q_{seg+1}, q_{seg+2}
 * (hemisphere-aligned; the missing ends unused), s_out of key seg and s_in of key seg + 1. */
static void segment_controls(const double *t, const double *q, size_t n, size_t seg,
                             double k1[4], double k2[4], double s_out[4], double s_in[4])
{
    double k0[4], k3[4];
    memcpy(k1, q + 4 * seg, 4 * sizeof(double));
    mr_quat_align(q + 4 * (seg + 1), k1, k2);
    double dt = t[seg + 1] - t[seg];
    double lp[3], lm[3], w[3], v[3];
    /* key seg: L+ = log(k1^-1 k2), L- = log(k1^-1 k0) */
    rel_log(k1, k2, lp);
    if (seg > 0) {
        mr_quat_align(q + 4 * (seg - 1), k1, k0);
        rel_log(k1, k0, lm);
        double dprev = t[seg] - t[seg - 1];
        for (int i = 0; i < 3; i++)
            w[i] = (lp[i] - lm[i]) / (dprev + dt);
    } else {
        for (int i = 0; i < 3; i++)
            w[i] = lp[i] / dt;
    }
    /* s_out = q exp((w dt - L+)/2) */
    for (int i = 0; i < 3; i++)
        v[i] = 0.5 * (w[i] * dt - lp[i]);
    mul_exp(k1, v, s_out);
    /* key seg + 1: L- = log(k2^-1 k1), L+ = log(k2^-1 k3) */
    rel_log(k2, k1, lm);
    if (seg + 2 < n) {
        mr_quat_align(q + 4 * (seg + 2), k2, k3);
        rel_log(k2, k3, lp);
        double dnext = t[seg + 2] - t[seg + 1];
        for (int i = 0; i < 3; i++)
            w[i] = (lp[i] - lm[i]) / (dt + dnext);
    } else {
        for (int i = 0; i < 3; i++)
            w[i] = -lm[i] / dt;
    }
    /* s_in = q exp(-(w dt + L-)/2) */
    for (int i = 0; i < 3; i++)
        v[i] = -0.5 * (w[i] * dt + lm[i]);
    mul_exp(k2, v, s_in);
}

mr_status mr_quat_track_eval(const double *times, const double *quats, size_t n, const double *at,
                             size_t n_at, double *out, size_t *bad_index)
{
    if (times == NULL || quats == NULL || n == 0 || (n_at > 0 && (at == NULL || out == NULL)))
        return MR_ERR_ARG;
    mr_status st = check_keys(times, quats, n, 4, bad_index);
    if (st)
        return st;
    for (size_t i = 0; i < n; i++) {
        if ((st = mr_quat_check_unit(quats + 4 * i))) {
            if (bad_index)
                *bad_index = i;
            return st;
        }
    }
    if ((st = check_at(at, n_at, bad_index)))
        return st;
    size_t seg = 0, cached = (size_t)-1;
    double k1[4], k2[4], s_out[4], s_in[4];
    for (size_t j = 0; j < n_at; j++) {
        double x = at[j];
        const double *clamp = NULL;
        if (x <= times[0])
            clamp = quats;
        else if (x >= times[n - 1])
            clamp = quats + 4 * (n - 1);
        if (clamp) {
            memcpy(out + 4 * j, clamp, 4 * sizeof(double));
            continue;
        }
        seg = find_segment(times, n, x, seg);
        if (seg != cached) {
            segment_controls(times, quats, n, seg, k1, k2, s_out, s_in);
            cached = seg;
        }
        double u = (x - times[seg]) / (times[seg + 1] - times[seg]);
        double r[4];
        if (mr_squad(k1, s_out, s_in, k2, u, r) != MR_OK) {
            /* Only if a control lands opposite its partner (a turn of ~2 pi within one segment,
             * far beyond what keys sampled for animation contain): fall back to slerp. */
            (void)mr_slerp(k1, k2, u, 1, r);
        }
        memcpy(out + 4 * j, r, sizeof r);
    }
    if (bad_index)
        *bad_index = n_at;
    return MR_OK;
}
