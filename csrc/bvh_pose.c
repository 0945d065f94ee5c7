/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * bvh_pose.c -- BVH motion -> the basis of pose bones (mr_bvh_basis, declared in bvh.h).
 *
 * BVH semantics: joint j's frame is its parent's frame translated by its position (OFFSET, or
 * the position channels where it has them) and rotated by the product of its rotation channels
 * in file order, R = R_c1 R_c2 R_c3 (intrinsic: "Zrotation Xrotation Yrotation" is Rz Rx Ry),
 * angles in degrees. Every joint's frame is aligned with the world at rest.
 *
 * A Blender bone of rest rotation Q_j (armature space, its 3x3 matrix_local) whose pose must put
 * its joint where the BVH does: the world rotation of joint j is W_j = W_p R_j and the bone's
 * pose rotation must be W_j Q_j. Blender's pose rule P_j = P_p Q_p^-1 Q_j B_j with, by
 * induction, P_p = W_p Q_p gives P_j = W_p Q_j B_j, so the basis is B_j = Q_j^-1 R_j Q_j (the
 * rotation conjugated into the bone's frame, as io_anim_bvh computes it with matrices). The
 * basis location moves the head by Q_j loc in the parent's rest-aligned frame, where the BVH
 * moves it by (position - offset) * scale: loc = Q_j^-1 (scale (position - offset)).
 */
#include <math.h>
#include <stddef.h>

#include "bvh.h"
#include "mr_math.h"
#include "rotation.h"

/* degrees -> radians, to double precision */
#define DEG_TO_RAD (MR_PI / 180.0)

static int valid_layout(int joints, const int *channel_start, const unsigned char *channels)
{
    if (channel_start[0] != 0)
        return 0;
    for (int j = 0; j < joints; j++) {
        int a = channel_start[j], b = channel_start[j + 1];
        if (b < a || b - a > MR_BVH_CHANNEL_KINDS)
            return 0;
        for (int c = a; c < b; c++)
            if (channels[c] >= MR_BVH_CHANNEL_KINDS)
                return 0;
    }
    return 1;
}

mr_status mr_bvh_basis(int joint_count, const int *channel_start, const unsigned char *channels,
                       const double *offsets, const double *rest_q, double scale,
                       size_t frame_count, const double *motion, double *out, size_t *bad_index)
{
    if (bad_index)
        *bad_index = 0;
    if (joint_count < 0 || channel_start == NULL || offsets == NULL || rest_q == NULL ||
        (frame_count && joint_count && out == NULL))
        return MR_ERR_ARG;
    if (!valid_layout(joint_count, channel_start, channels))
        return MR_ERR_ARG;
    int width = channel_start[joint_count];
    if (width && frame_count && (motion == NULL || channels == NULL))
        return MR_ERR_ARG;
    if (!isfinite(scale) || !(scale > 0.0))
        return MR_ERR_RANGE;
    if (!mr_finite_n(offsets, 3 * (size_t)joint_count))
        return MR_ERR_NONFINITE;
    for (int j = 0; j < joint_count; j++) {
        mr_status st = mr_quat_check_unit(rest_q + 4 * j);
        if (st != MR_OK) {
            if (bad_index)
                *bad_index = (size_t)j;
            return st;
        }
    }
    for (size_t f = 0; f < frame_count; f++) {
        if (!mr_finite_n(motion + f * (size_t)width, (size_t)width)) {
            if (bad_index)
                *bad_index = f;
            return MR_ERR_NONFINITE;
        }
    }
    /* Validated: from here nothing fails. */
    const size_t stride = 10 * (size_t)joint_count;
    for (size_t f = 0; f < frame_count; f++) {
        const double *row = motion + f * (size_t)width;
        double *frame = out + f * stride;
        for (int j = 0; j < joint_count; j++) {
            const double *off = offsets + 3 * j;
            double pos[3] = {off[0], off[1], off[2]};
            double r[4] = {1.0, 0.0, 0.0, 0.0};
            for (int c = channel_start[j]; c < channel_start[j + 1]; c++) {
                int kind = channels[c];
                if (kind < MR_BVH_XROTATION) {
                    pos[kind] = row[c];
                } else {
                    double half = 0.5 * DEG_TO_RAD * row[c];
                    double e[4] = {cos(half), 0.0, 0.0, 0.0};
                    e[1 + kind - MR_BVH_XROTATION] = sin(half);
                    mr_quat_mul(r, e, r); /* right-multiplied: file order is intrinsic order */
                }
            }
            const double *q = rest_q + 4 * j;
            double qi[4], t[4], b[4];
            mr_quat_conjugate(q, qi);
            mr_quat_mul(qi, r, t);
            mr_quat_mul(t, q, b);
            double *o = frame + 10 * j;
            /* sign-continuous in time: each frame's basis on the previous one's side */
            if (f > 0)
                mr_quat_align(b, o - stride + 3, b);
            double d[3] = {scale * (pos[0] - off[0]), scale * (pos[1] - off[1]),
                           scale * (pos[2] - off[2])};
            mr_quat_rotate_unchecked(qi, d, o);
            o[3] = b[0], o[4] = b[1], o[5] = b[2], o[6] = b[3];
            o[7] = o[8] = o[9] = 1.0;
        }
    }
    return MR_OK;
}
