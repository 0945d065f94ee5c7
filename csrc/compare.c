/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * compare.c -- per-frame comparison of two IK solutions (compare.h).
 *
 * Two passes: the first checks everything the second reads (sizes, indices, finiteness, that
 * every compared 3x3 part is a rotation once its scale is removed), so the second cannot fail
 * and the outputs are written only on MR_OK, as every core function does.
 */
#include "compare.h"

#include <math.h>
#include <stdint.h>

#include "mr_math.h"
#include "rotation.h"

/* a*b into *out unless it overflows size_t (then 0). */
static int mul_ok(size_t a, size_t b, size_t *out)
{
    if (a != 0 && b > SIZE_MAX / a)
        return 0;
    *out = a * b;
    return 1;
}

/* Element (r, c) of a 4x4 matrix in the given layout. */
static double at(const double *m, mr_compare_layout layout, int r, int c)
{
    return layout == MR_COMPARE_ROW_MAJOR ? m[4 * r + c] : m[4 * c + r];
}

static int finite16(const double *m)
{
    for (int i = 0; i < 16; i++)
        if (!isfinite(m[i]))
            return 0;
    return 1;
}

/* The tip of a bone: the matrix applied to (0, length, 0, 1) = translation + length * Y column. */
static void tip_of(const double *m, mr_compare_layout layout, double length, double tip[3])
{
    for (int r = 0; r < 3; r++)
        tip[r] = at(m, layout, r, 3) + length * at(m, layout, r, 1);
}

/* The rotation of a bone matrix: its 3x3 part with each column normalized (a bone's scale
 * multiplies its columns: R S with S diagonal for an unsheared matrix; mr_mat4_rotation), as a
 * unit quaternion. MR_ERR_ZERO for a zero column, MR_ERR_NOT_ROTATION when the normalized part is
 * not a rotation (shear, reflection) or a column's length overflows. */
static mr_status rotation_of(const double *m, mr_compare_layout layout, double q[4])
{
    double rm[16], r3[9];
    for (int r = 0; r < 4; r++)
        for (int c = 0; c < 4; c++)
            rm[4 * r + c] = at(m, layout, r, c);
    mr_mat4_to_mat3(rm, r3);
    for (int c = 0; c < 3; c++) {
        double len = mr_mat3_col_len(r3, c);
        if (!(len > 0.0))
            return MR_ERR_ZERO;
        if (!isfinite(len))
            return MR_ERR_NOT_ROTATION; /* finite entries whose squares overflow */
    }
    mr_mat4_rotation(rm, r3);
    return mr_mat3_to_quat(r3, q);
}

static double dist3(const double a[3], const double b[3])
{
    const double d[3] = {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
    return mr_vec3_norm(d);
}

/* Sizes and indices (no frame's fault). */
static mr_status check_shape(const mr_compare_dims *d, const double *pose_a, const double *pose_b,
                             const double *targets, const size_t *tip_a, const size_t *tip_b,
                             const double *tip_length, const size_t *rot_a, const size_t *rot_b)
{
    size_t na, nb, nt;
    if (d == NULL || d->target_stride < 3)
        return MR_ERR_ARG;
    if ((d->layout_a != MR_COMPARE_ROW_MAJOR && d->layout_a != MR_COMPARE_COLUMN_MAJOR) ||
        (d->layout_b != MR_COMPARE_ROW_MAJOR && d->layout_b != MR_COMPARE_COLUMN_MAJOR))
        return MR_ERR_ARG;
    if (!mul_ok(d->frames, d->bones_a, &na) || !mul_ok(na, 16, &na) ||
        !mul_ok(d->frames, d->bones_b, &nb) || !mul_ok(nb, 16, &nb) ||
        !mul_ok(d->frames, d->goals, &nt) || !mul_ok(nt, d->target_stride, &nt))
        return MR_ERR_ARG;
    if (d->frames == 0)
        return MR_OK;
    if ((d->goals > 0 || d->rotations > 0) && (pose_a == NULL || pose_b == NULL))
        return MR_ERR_ARG;
    if (d->goals > 0 && (targets == NULL || tip_a == NULL || tip_b == NULL || tip_length == NULL))
        return MR_ERR_ARG;
    if (d->rotations > 0 && (rot_a == NULL || rot_b == NULL))
        return MR_ERR_ARG;
    for (size_t g = 0; g < d->goals; g++)
        if (tip_a[g] >= d->bones_a || tip_b[g] >= d->bones_b || !isfinite(tip_length[g]) ||
            tip_length[g] < 0.0)
            return MR_ERR_ARG;
    for (size_t r = 0; r < d->rotations; r++)
        if (rot_a[r] >= d->bones_a || rot_b[r] >= d->bones_b)
            return MR_ERR_ARG;
    return MR_OK;
}

/* Everything frame k uses: finite matrices and targets, rotations where compared. */
static mr_status check_frame(const mr_compare_dims *d, size_t k, const double *pose_a,
                             const double *pose_b, const double *targets, const size_t *tip_a,
                             const size_t *tip_b, const size_t *rot_a, const size_t *rot_b)
{
    const double *fa = pose_a + k * d->bones_a * 16, *fb = pose_b + k * d->bones_b * 16;
    for (size_t g = 0; g < d->goals; g++) {
        const double *t = targets + (k * d->goals + g) * d->target_stride;
        if (!finite16(fa + 16 * tip_a[g]) || !finite16(fb + 16 * tip_b[g]) ||
            !isfinite(t[0]) || !isfinite(t[1]) || !isfinite(t[2]))
            return MR_ERR_NONFINITE;
    }
    for (size_t r = 0; r < d->rotations; r++) {
        double q[4];
        const double *ma = fa + 16 * rot_a[r], *mb = fb + 16 * rot_b[r];
        if (!finite16(ma) || !finite16(mb))
            return MR_ERR_NONFINITE;
        mr_status st = rotation_of(ma, d->layout_a, q);
        if (st == MR_OK)
            st = rotation_of(mb, d->layout_b, q);
        if (st != MR_OK)
            return st;
    }
    return MR_OK;
}

mr_status mr_compare_frames(const mr_compare_dims *d, const double *pose_a,
                            const double *pose_b, const double *targets, const size_t *tip_a,
                            const size_t *tip_b, const double *tip_length, const size_t *rot_a,
                            const size_t *rot_b, double *tip_error_a, double *tip_error_b,
                            double *angle, size_t *bad_frame)
{
    mr_status st = check_shape(d, pose_a, pose_b, targets, tip_a, tip_b, tip_length, rot_a, rot_b);
    if (st != MR_OK) {
        if (bad_frame != NULL)
            *bad_frame = d != NULL ? d->frames : 0;
        return st;
    }
    for (size_t k = 0; k < d->frames; k++) {
        st = check_frame(d, k, pose_a, pose_b, targets, tip_a, tip_b, rot_a, rot_b);
        if (st != MR_OK) {
            if (bad_frame != NULL)
                *bad_frame = k;
            return st;
        }
    }
    for (size_t k = 0; k < d->frames; k++) {
        const double *fa = pose_a + k * d->bones_a * 16, *fb = pose_b + k * d->bones_b * 16;
        double err_a = 0.0, err_b = 0.0, worst = 0.0;
        for (size_t g = 0; g < d->goals; g++) {
            const double *t = targets + (k * d->goals + g) * d->target_stride;
            double tip[3];
            tip_of(fa + 16 * tip_a[g], d->layout_a, tip_length[g], tip);
            err_a = fmax(err_a, dist3(tip, t));
            tip_of(fb + 16 * tip_b[g], d->layout_b, tip_length[g], tip);
            err_b = fmax(err_b, dist3(tip, t));
        }
        for (size_t r = 0; r < d->rotations; r++) {
            double qa[4], qb[4], a = 0.0;
            /* checked above: these cannot fail now */
            (void)rotation_of(fa + 16 * rot_a[r], d->layout_a, qa);
            (void)rotation_of(fb + 16 * rot_b[r], d->layout_b, qb);
            (void)mr_quat_angle(qa, qb, &a);
            worst = fmax(worst, a);
        }
        if (tip_error_a != NULL)
            tip_error_a[k] = err_a;
        if (tip_error_b != NULL)
            tip_error_b[k] = err_b;
        if (angle != NULL)
            angle[k] = worst;
    }
    return MR_OK;
}
