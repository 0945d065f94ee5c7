/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * track.c -- batch kernels over rotation tracks (see track.h). Every rotation formula comes from
 * rotation.h; this file holds only the track policies: Blender's zero rules, axis-angle
 * continuity, the gimbal snap and the slerp resampling refinement.
 */
#include "track.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "mr_math.h"

/* The storage slot of a Tait-Bryan order's middle angle: Euler triples are stored by axis
 * (x, y, z) whatever the order (marey.h), so it is the axis of the middle letter. */
static size_t euler_mid_slot(mr_euler_order order)
{
    return (size_t)(mr_euler_order_name(order)[1] - 'X');
}

static mr_status fail_at(mr_status st, size_t i, size_t *bad_index)
{
    if (bad_index != NULL)
        *bad_index = i;
    return st;
}

/* A count of rows whose `width` doubles would not fit in memory is refused before any pointer
 * arithmetic on it. */
static int rows_fit(size_t n, size_t width)
{
    return n <= SIZE_MAX / (width * sizeof(double));
}

/* The common checks of a batch over n rows of `width` numbers: pointers, a size that fits, every
 * number finite (the first bad row in *bad_index). */
static mr_status check_rows(const double *in, size_t n, size_t width, const double *out,
                            size_t *bad_index)
{
    if (n > 0 && (in == NULL || out == NULL))
        return MR_ERR_ARG;
    if (!rows_fit(n, width))
        return MR_ERR_ARG;
    for (size_t i = 0; i < n; i++)
        if (!mr_finite_n(in + width * i, width))
            return fail_at(MR_ERR_NONFINITE, i, bad_index);
    return MR_OK;
}

/* The checks of a batch over n unit quaternions (a seed row of seed_n numbers may be NULL):
 * pointers, size, a finite seed, every quaternion unit (rotation.h's test). */
static mr_status check_unit_rows(const double *q, size_t n, const double *seed, size_t seed_n,
                                 const double *out, size_t *bad_index)
{
    if ((n > 0 && (q == NULL || out == NULL)) || !rows_fit(n, 4))
        return MR_ERR_ARG;
    if (seed != NULL && !mr_finite_n(seed, seed_n))
        return MR_ERR_NONFINITE;
    for (size_t i = 0; i < n; i++) {
        mr_status st = mr_quat_check_unit(q + 4 * i);
        if (st)
            return fail_at(st, i, bad_index);
    }
    return MR_OK;
}

/* ------------------------------------------------------------------------------------------ */

mr_status mr_track_pose_quat_n(const double *q, size_t n, double *out, size_t *bad_index)
{
    mr_status st = check_rows(q, n, 4, out, bad_index);
    if (st)
        return st;
    for (size_t i = 0; i < n; i++) {
        const double *a = q + 4 * i;
        double *o = out + 4 * i;
        /* Blender's normalize_qt: len = sqrtf(dot) computed in float; len == 0 -> (0, 1, 0, 0).
         * The float32 dot product is the zero test, so a row Blender sees as zero (components
         * whose float squares underflow) is zero here too; the rest is mr_math.h's twin of
         * normalize_qt_qt (which gives the same half turn for an exact zero). */
        float fw = (float)a[0], fx = (float)a[1], fy = (float)a[2], fz = (float)a[3];
        float d = fw * fw + fx * fx + fy * fy + fz * fz;
        double in[4] = {a[0], a[1], a[2], a[3]}; /* a copy: out may be q (in place) */
        if (d == 0.0f)
            in[0] = in[1] = in[2] = in[3] = 0.0;
        mr_quat_normalize_unchecked(in, o);
    }
    return MR_OK;
}

mr_status mr_track_axis_angle_to_quat_n(const double *aa, size_t n, double *out,
                                        size_t *bad_index)
{
    mr_status st = check_rows(aa, n, 4, out, bad_index);
    if (st)
        return st;
    for (size_t i = 0; i < n; i++) {
        const double *a = aa + 4 * i;
        double *o = out + 4 * i;
        float fx = (float)a[1], fy = (float)a[2], fz = (float)a[3];
        float d = fx * fx + fy * fy + fz * fz;
        double axis[3] = {a[1], a[2], a[3]};
        double angle = a[0];
        if (!(d > (float)MR_TRACK_BLENDER_AXIS_EPS_SQ) ||
            mr_axis_angle_to_quat(axis, angle, o) != MR_OK)
            mr_quat_identity(o); /* Blender: a zero axis is no rotation */
    }
    return MR_OK;
}

/* ------------------------------------------------------------------------------------------ */

static double sq4(const double a[4], const double b[4])
{
    double s = 0.0;
    for (int j = 0; j < 4; j++)
        s += (a[j] - b[j]) * (a[j] - b[j]);
    return s;
}

mr_status mr_track_quat_to_axis_angle_n(const double *q, size_t n, const double seed[4],
                                        double *out, size_t *bad_index)
{
    mr_status st = check_unit_rows(q, n, seed, 4, out, bad_index);
    if (st)
        return st;
    const double *prev = seed;
    for (size_t i = 0; i < n; i++) {
        const double *a = q + 4 * i;
        double *o = out + 4 * i;
        double axis[3], angle;
        (void)mr_quat_to_axis_angle(a, axis, &angle); /* checked above: cannot fail */
        if (prev != NULL && sqrt(1.0 - fmin(1.0, a[0] * a[0])) < MR_TRACK_AXIS_EPS) {
            axis[0] = prev[1]; axis[1] = prev[2]; axis[2] = prev[3];
        }
        /* Candidates (s t + 2 pi k, s n), s = +-1, k the shift closest to the previous angle;
         * the first (s = +1) wins a tie, and stands alone without a previous row. */
        double best[4] = {angle, axis[0], axis[1], axis[2]};
        if (prev != NULL) {
            double bd = INFINITY;
            for (int s = 1; s >= -1; s -= 2) {
                double a0 = s * angle;
                double c[4] = {a0 + MR_TWO_PI * nearbyint((prev[0] - a0) / MR_TWO_PI),
                               s * axis[0], s * axis[1], s * axis[2]};
                double dd = sq4(c, prev);
                if (dd < bd) {
                    bd = dd;
                    memcpy(best, c, sizeof best);
                }
            }
        }
        memcpy(o, best, sizeof best);
        prev = o;
    }
    return MR_OK;
}

/* ------------------------------------------------------------------------------------------ */

/* The gimbal-lock value pi/2 + m pi nearest to b. */
static double snap_to_lock(double b)
{
    return MR_PI / 2.0 + MR_PI * nearbyint((b - MR_PI / 2.0) / MR_PI);
}

/* One frame of the snapped track: q -> e compatible with prev (NULL: plain). */
static mr_status euler_snap_one(const double q[4], mr_euler_order order, const double *prev,
                                double e[3])
{
    mr_status st = mr_quat_to_euler(q, order, prev, e, NULL);
    if (st)
        return st;
    if (mr_euler_order_is_proper(order))
        return MR_OK;
    size_t mid = euler_mid_slot(order);
    if (!(fabs(cos(e[mid])) < MR_TRACK_GIMBAL_SNAP))
        return MR_OK;
    e[mid] = snap_to_lock(e[mid]);
    if (prev == NULL)
        return MR_OK;
    /* Exactly in lock now: the compatible conversion splits the determined sum or difference
     * of the outer angles from the previous triple's. */
    double qq[4], locked[3] = {e[0], e[1], e[2]};
    st = mr_euler_to_quat(locked, order, qq);
    if (st)
        return st;
    return mr_quat_to_euler(qq, order, prev, e, NULL);
}

mr_status mr_track_quat_to_euler_snap_n(const double *q, mr_euler_order order,
                                        const double compat[3], size_t n, double *out,
                                        size_t *bad_index)
{
    if ((int)order < 0 || order >= MR_EULER_COUNT)
        return MR_ERR_ARG;
    mr_status st = check_unit_rows(q, n, compat, 3, out, bad_index);
    if (st)
        return st;
    const double *prev = compat;
    for (size_t i = 0; i < n; i++) {
        st = euler_snap_one(q + 4 * i, order, prev, out + 3 * i);
        if (st)
            return fail_at(st, i, bad_index);
        prev = out + 3 * i;
    }
    return MR_OK;
}

/* ------------------------------------------------------------------------------------------ */
/* Slerp refinement. Samples are (frame, source segment k, parameter u within segment k); a
 * source key j is (key_frames[j], min(j, n-2), 0) -- the last key (.., n-2, 1). */

typedef struct samples {
    double *f, *u, *q, *v; /* frames, parameters, n*4 quaternions, n*width stored values */
    size_t *k;
    size_t n, cap;
} samples;

static void samples_free(samples *s)
{
    free(s->f); free(s->u); free(s->q); free(s->v); free(s->k);
    memset(s, 0, sizeof *s);
}

static mr_status samples_reserve(samples *s, size_t cap)
{
    if (cap <= s->cap)
        return MR_OK;
    if (!rows_fit(cap, 4))
        return MR_ERR_NOMEM;
    double *f = realloc(s->f, cap * sizeof *f);
    if (f) s->f = f;
    double *u = realloc(s->u, cap * sizeof *u);
    if (u) s->u = u;
    double *q = realloc(s->q, cap * 4 * sizeof *q);
    if (q) s->q = q;
    double *v = realloc(s->v, cap * 4 * sizeof *v);
    if (v) s->v = v;
    size_t *k = realloc(s->k, cap * sizeof *k);
    if (k) s->k = k;
    if (!f || !u || !q || !v || !k)
        return MR_ERR_NOMEM;
    s->cap = cap;
    return MR_OK;
}

/* The rotation of sample i: a source key exactly, else slerp between its segment's keys. */
static mr_status sample_quat(const double *kq, size_t k, double u, double out[4])
{
    if (u == 0.0) {
        memcpy(out, kq + 4 * k, 4 * sizeof *out);
        return MR_OK;
    }
    if (u == 1.0) {
        memcpy(out, kq + 4 * (k + 1), 4 * sizeof *out);
        return MR_OK;
    }
    return mr_slerp(kq + 4 * k, kq + 4 * (k + 1), u, 1, out);
}

/* The stored target values of every sample (float32-rounded, as Blender keeps them), from the
 * sign-continuous quaternions. */
static mr_status stored_values(samples *s, int target, const double compat[3])
{
    mr_status st = mr_quat_make_continuous_n(s->q, s->n, s->q, NULL);
    if (st)
        return st;
    size_t width = target == MR_TRACK_TARGET_QUAT ? 4 : 3;
    if (target == MR_TRACK_TARGET_QUAT)
        memcpy(s->v, s->q, s->n * 4 * sizeof *s->v);
    else if ((st = mr_track_quat_to_euler_snap_n(s->q, (mr_euler_order)target, compat, s->n,
                                                 s->v, NULL)))
        return st;
    for (size_t i = 0; i < s->n * width; i++)
        s->v[i] = (double)(float)s->v[i];
    return MR_OK;
}

/* Max angle over `samples` interior points between Blender's LINEAR interpolation of the stored
 * values va -> vb (normalized, or Euler -> quaternion) and slerp between the source keys of
 * segment k at the matching parameter in [ua, ub]. */
static double segment_error(int target, const double *va, const double *vb, const double *kq,
                            size_t k, double ua, double ub, int samples_n)
{
    size_t width = target == MR_TRACK_TARGET_QUAT ? 4 : 3;
    double worst = 0.0;
    for (int s = 1; s <= samples_n; s++) {
        double w = (double)s / (samples_n + 1);
        double comp[4], q[4], ref[4], angle;
        for (size_t j = 0; j < width; j++)
            comp[j] = va[j] + (vb[j] - va[j]) * w;
        mr_status st = target == MR_TRACK_TARGET_QUAT
                           ? mr_quat_normalize(comp, q)
                           : mr_euler_to_quat(comp, (mr_euler_order)target, q);
        if (st)
            return MR_PI; /* a zero interpolated quaternion: the largest error there is */
        if (sample_quat(kq, k, ua + (ub - ua) * w, ref) || mr_quat_angle(q, ref, &angle))
            return MR_PI;
        if (angle > worst)
            worst = angle;
    }
    return worst;
}

mr_status mr_track_slerp_refine(const double *key_frames, const double *key_quats, size_t n_keys,
                                int target, const double compat[3], double tolerance,
                                double min_segment, int samples_n, mr_track_refine *res,
                                size_t *bad_index)
{
    if (res == NULL || key_frames == NULL || key_quats == NULL || n_keys == 0)
        return MR_ERR_ARG;
    memset(res, 0, sizeof *res);
    if (target != MR_TRACK_TARGET_QUAT && (target < 0 || target >= MR_EULER_COUNT))
        return MR_ERR_ARG;
    if (!(tolerance > 0.0) || !isfinite(tolerance) || !(min_segment > 0.0) ||
        !isfinite(min_segment) || samples_n < 1 || !rows_fit(n_keys, 4))
        return MR_ERR_RANGE;
    if (compat != NULL && !mr_finite_n(compat, 3))
        return MR_ERR_NONFINITE;
    for (size_t j = 0; j < n_keys; j++) {
        if (!isfinite(key_frames[j]))
            return fail_at(MR_ERR_NONFINITE, j, bad_index);
        if (j && !(key_frames[j] > key_frames[j - 1]))
            return fail_at(MR_ERR_RANGE, j, bad_index);
        mr_status st = mr_quat_check_unit(key_quats + 4 * j);
        if (st)
            return fail_at(st, j, bad_index);
    }
    samples s = {0};
    samples nx = {0};
    mr_status st = samples_reserve(&s, n_keys < 2 ? 2 : 2 * n_keys);
    if (st)
        goto done;
    for (size_t j = 0; j < n_keys; j++) {
        s.f[j] = key_frames[j];
        s.k[j] = n_keys < 2 ? 0 : (j < n_keys - 1 ? j : n_keys - 2);
        s.u[j] = (n_keys < 2 || j < n_keys - 1) ? 0.0 : 1.0;
        memcpy(s.q + 4 * j, key_quats + 4 * j, 4 * sizeof(double));
    }
    s.n = n_keys;
    if (n_keys < 2)
        goto finish;
    for (;;) {
        for (size_t i = 0; i < s.n; i++)
            if ((st = sample_quat(key_quats, s.k[i], s.u[i], s.q + 4 * i)))
                goto done;
        if ((st = stored_values(&s, target, compat)))
            goto done;
        size_t width = target == MR_TRACK_TARGET_QUAT ? 4 : 3;
        size_t bad = 0, unmet = 0;
        double max_err = 0.0;
        if ((st = samples_reserve(&nx, 2 * s.n)))
            goto done;
        nx.n = 0;
        for (size_t i = 0; i < s.n; i++) {
            nx.f[nx.n] = s.f[i]; nx.k[nx.n] = s.k[i]; nx.u[nx.n] = s.u[i]; nx.n++;
            if (i + 1 == s.n)
                break;
            size_t k = s.k[i];
            double ua = s.u[i], ub = s.u[i + 1];
            if (s.k[i + 1] != k && ub == 0.0)
                ub = 1.0; /* the next sample opens segment k+1: it ends segment k at u = 1 */
            double err = segment_error(target, s.v + width * i, s.v + width * (i + 1), key_quats,
                                       k, ua, ub, samples_n);
            if (err > tolerance && s.f[i + 1] - s.f[i] > 2.0 * min_segment) {
                nx.f[nx.n] = 0.5 * (s.f[i] + s.f[i + 1]);
                nx.k[nx.n] = k;
                nx.u[nx.n] = 0.5 * (ua + ub);
                nx.n++;
                bad++;
                continue;
            }
            if (err > tolerance)
                unmet++;
            if (err > max_err)
                max_err = err;
        }
        if (bad == 0) {
            res->max_error = max_err;
            res->unmet = unmet;
            break;
        }
        samples t = s; s = nx; nx = t; /* the refined list; quaternions recomputed above */
        if ((st = samples_reserve(&s, s.n)))
            goto done;
    }
finish:
    res->frames = malloc(s.n * sizeof(double));
    res->quats = malloc(s.n * 4 * sizeof(double));
    if (res->frames == NULL || res->quats == NULL) {
        st = MR_ERR_NOMEM;
        goto done;
    }
    memcpy(res->frames, s.f, s.n * sizeof(double));
    memcpy(res->quats, s.q, s.n * 4 * sizeof(double));
    res->n = s.n;
    st = MR_OK;
done:
    samples_free(&s);
    samples_free(&nx);
    if (st)
        mr_track_refine_free(res);
    return st;
}

void mr_track_refine_free(mr_track_refine *res)
{
    if (res == NULL)
        return;
    free(res->frames);
    free(res->quats);
    memset(res, 0, sizeof *res);
}

/* ------------------------------------------------------------------------------------------ */

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

mr_status mr_track_merge_frames(const double *frames, size_t n, double eps, double *out,
                                size_t *n_out, size_t *bad_index)
{
    if (n_out == NULL || (n > 0 && (frames == NULL || out == NULL)))
        return MR_ERR_ARG;
    if (!(eps >= 0.0) || !isfinite(eps))
        return MR_ERR_RANGE;
    for (size_t i = 0; i < n; i++)
        if (!isfinite(frames[i]))
            return fail_at(MR_ERR_NONFINITE, i, bad_index);
    if (out != frames && n > 0)
        memmove(out, frames, n * sizeof *out);
    if (n > 1)
        qsort(out, n, sizeof *out, cmp_double);
    size_t kept = 0;
    for (size_t i = 0; i < n; i++)
        if (kept == 0 || out[i] - out[kept - 1] >= eps)
            out[kept++] = out[i];
    *n_out = kept;
    return MR_OK;
}
