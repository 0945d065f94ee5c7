/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * compare.h -- two solutions of the same IK goals compared frame by frame (marey.compare_ik):
 * how far each solution's goal tips are from their targets, and the largest angle between the
 * two solutions' bone rotations. One call for all frames, goals and bones (no per-frame or
 * per-bone loop in the add-on).
 *
 * Conventions: marey.h. The two solutions are given as bone matrices (4x4, armature space: the
 * pose_bone.matrix of Blender, the FK of marey), one set of `bones_a` (`bones_b`) matrices per
 * frame, each set in its own layout (row-major like marey's FK, or column-major like the raw
 * memory of Blender's matrices that foreach_get copies). A bone's tip (tail) is its matrix
 * applied to (0, length, 0): the head plus length times the matrix's Y column (scale
 * included), as Blender computes pose_bone.tail.
 *
 * Table of contents:
 *   mr_compare_layout    row- or column-major 4x4 matrices
 *   mr_compare_dims      the sizes of one comparison
 *   mr_compare_frames    per frame: tip errors of a and of b, angle between a and b
 */
#ifndef MAREY_COMPARE_H
#define MAREY_COMPARE_H

#include <stddef.h>

#include "marey.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum mr_compare_layout {
    MR_COMPARE_ROW_MAJOR = 0,    /* m[4*r + c] is row r, column c (marey's convention) */
    MR_COMPARE_COLUMN_MAJOR = 1  /* m[4*c + r]: Blender's float[4][4] memory, as foreach_get copies it */
} mr_compare_layout;

typedef struct mr_compare_dims {
    size_t frames;        /* N */
    size_t bones_a;       /* matrices per frame in pose_a */
    size_t bones_b;       /* matrices per frame in pose_b */
    size_t goals;         /* G: tips compared with targets */
    size_t rotations;     /* R: bone pairs whose rotations are compared */
    size_t target_stride; /* numbers per goal per frame in targets (>= 3; the position first) */
    mr_compare_layout layout_a, layout_b;
} mr_compare_dims;

/*
 * For every frame k:
 *   tip_error_a[k] = max over goals g of |tip of pose_a[k][tip_a[g]] - target(k, g)|,
 *   tip_error_b[k] likewise for pose_b and tip_b,
 *   angle[k]       = max over r < R of the geodesic angle (rad, [0, pi]) between the rotations
 *                    of pose_a[k][rot_a[r]] and pose_b[k][rot_b[r]] (0 when R is 0),
 * where target(k, g) is targets[(k*G + g)*target_stride + 0..2] and a tip is the bone's matrix
 * applied to (0, tip_length[g], 0). A rotation is the matrix's 3x3 part with each column
 * normalized (scale removed); it must then be a rotation within MR_ORTHO_EPS (a sheared
 * matrix is not one).
 *
 * pose_a: N*bones_a*16, pose_b: N*bones_b*16, targets: N*G*target_stride, tip_a/tip_b/tip_length:
 * G, rot_a/rot_b: R (NULL allowed where the count is 0); outputs N each (may be NULL when
 * unwanted; NULL outputs are not written).
 *
 * Errors (nothing written): MR_ERR_ARG for NULL inputs, target_stride < 3, an index out of range,
 * a negative or non-finite tip_length or a size whose product overflows size_t; MR_ERR_NONFINITE
 * for a NaN/inf in a used matrix or target; MR_ERR_ZERO for a matrix column of zero length;
 * MR_ERR_NOT_ROTATION for a compared 3x3 part that is not a rotation once its columns are
 * normalized. *bad_frame (may be NULL) receives the frame of the first failing number, or N
 * when the failure is not a frame's (sizes, indices).
 */
mr_status mr_compare_frames(const mr_compare_dims *dims, const double *pose_a,
                            const double *pose_b, const double *targets, const size_t *tip_a,
                            const size_t *tip_b, const double *tip_length, const size_t *rot_a,
                            const size_t *rot_b, double *tip_error_a, double *tip_error_b,
                            double *angle, size_t *bad_frame);

#ifdef __cplusplus
}
#endif

#endif /* MAREY_COMPARE_H */
