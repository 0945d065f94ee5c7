/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * track.h -- batch kernels over rotation tracks as Blender stores and evaluates them.
 *
 * The add-on's F-curve side (bone_rotation.py, rig.py, rebake.py) moves whole tracks; the work
 * per key or per frame happens here, in one call per track:
 *   mr_track_pose_quat_n          quaternion channels -> unit quaternions, Blender's zero rule
 *   mr_track_axis_angle_to_quat_n Blender axis-angle (angle, x, y, z) -> unit quaternions
 *   mr_track_quat_to_axis_angle_n unit quaternions -> continuous Blender axis-angle
 *   mr_track_quat_to_euler_snap_n unit quaternions -> compatible Euler, gimbal lock snapped
 *   mr_track_slerp_refine         keys + midpoints until LINEAR curves follow slerp
 *   mr_track_merge_frames         frames sorted, those closer than eps to a kept one dropped
 *
 * Storage: quaternions (w, x, y, z); axis-angle rows (angle, x, y, z) as Blender's
 * rotation_axis_angle (index 0 the angle); Euler triples as rotation.h takes them. Every function
 * validates its input (NULL, counts, NaN/inf) and writes its output only on MR_OK; *bad_index
 * (may be NULL) names the first bad row on failure.
 */
#ifndef MAREY_TRACK_H
#define MAREY_TRACK_H

#include "rotation.h"

#ifdef __cplusplus
extern "C" {
#endif

/* A Tait-Bryan track whose middle angle is within this (rad) of +-pi/2 is written as exactly in
 * gimbal lock. Blender stores Euler angles in float32, whose half-ulp at pi/2 is 6e-8 rad: a key
 * that was "at 90 degrees" comes back up to that far from it, and then its outer angles are fixed
 * by rounding noise (a flip of ~1 rad for a 1e-7 rad difference). 5e-7 (8 half-ulps) catches that;
 * snapping moves the rotation by at most 5e-7 rad, below float32 storage accuracy. */
#define MR_TRACK_GIMBAL_SNAP 5e-7

/* Below this |sin(angle/2)| an axis-angle's axis is numerically undefined; the conversion keeps
 * the previous row's axis (any axis is right for a zero angle). 1e-9 is a rotation of 2e-9 rad,
 * far below float32 storage resolution. */
#define MR_TRACK_AXIS_EPS 1e-9

/* Blender's normalize_v3_v3 treats an axis whose float squared length is at or below this as
 * zero (BLI_math_vector_inline.c); axis_angle_to_mat3 then gives the identity. */
#define MR_TRACK_BLENDER_AXIS_EPS_SQ 1e-35

/* Quaternion channel values (n rows, w x y z, any length) -> unit quaternions as Blender's pose
 * evaluation uses them (BKE_pchan_rot_to_mat3 -> normalize_qt_qt): a row whose squared length,
 * computed in float32 as Blender does, is 0 becomes (0, 1, 0, 0) -- a half turn about X, NOT the
 * identity; every other row is divided by its length. MR_ERR_NONFINITE for NaN/inf. In place
 * allowed. */
mr_status mr_track_pose_quat_n(const double *q, size_t n, double *out, size_t *bad_index);

/* Blender axis-angle rows (angle, x, y, z) -> unit quaternions as Blender evaluates them
 * (axis_angle_to_mat3): the axis normalized; an axis of float squared length <= 1e-35 is no
 * rotation (the identity). In place allowed. */
mr_status mr_track_axis_angle_to_quat_n(const double *aa, size_t n, double *out,
                                        size_t *bad_index);

/* Unit quaternions -> Blender axis-angle rows (angle, x, y, z) without jumps: (t, a), (-t, -a)
 * and (t + 2 pi k, a) are one rotation, and each row takes the representative closest (4-D
 * distance) to the previous row (the first to `seed`, a row, if not NULL; else angle in
 * [0, pi]); a row of (numerically) zero angle keeps the previous axis (MR_TRACK_AXIS_EPS).
 * The quaternions' signs do not matter. Not in place. */
mr_status mr_track_quat_to_axis_angle_n(const double *q, size_t n, const double seed[4],
                                        double *out, size_t *bad_index);

/* Unit quaternions -> Euler triples in `order`, each compatible with the previous (the first
 * with compat, if not NULL; rotation.h's mr_quat_to_euler): as mr_quat_track_to_euler_n, except
 * that a Tait-Bryan frame whose middle angle is within MR_TRACK_GIMBAL_SNAP of the lock is set
 * exactly into the lock, its outer angles split from the previous frame's (no flip driven by
 * float32 noise). Not in place. */
mr_status mr_track_quat_to_euler_snap_n(const double *q, mr_euler_order order,
                                        const double compat[3], size_t n, double *out,
                                        size_t *bad_index);

/* The target of mr_track_slerp_refine: quaternion curves, or Euler curves of an order. */
#define MR_TRACK_TARGET_QUAT (-1)

/* The result of mr_track_slerp_refine; free with mr_track_refine_free. */
typedef struct mr_track_refine {
    double *frames;   /* n frames, increasing */
    double *quats;    /* n * 4, sign-continuous */
    size_t n;
    double max_error; /* rad, the largest segment error kept */
    size_t unmet;     /* segments above tolerance left at the minimum spacing */
} mr_track_refine;

/* Keys (n_keys >= 1 frames, strictly increasing, with unit quaternions) plus midpoints inserted
 * until, for every segment between consecutive samples, Blender's per-channel LINEAR
 * interpolation of the stored target values (converted to `target` -- MR_TRACK_TARGET_QUAT or an
 * mr_euler_order, Euler seeded by compat if not NULL -- then rounded to float32 as Blender stores
 * them) stays within `tolerance` rad of slerp between the source keys, measured at `samples`
 * interior points. A segment not longer than 2 * min_segment frames is not split (counted in
 * unmet when above tolerance). The source keys keep their exact rotation. On MR_OK *res owns
 * new arrays (caller frees with mr_track_refine_free); else *res is left empty. */
mr_status mr_track_slerp_refine(const double *key_frames, const double *key_quats, size_t n_keys,
                                int target, const double compat[3], double tolerance,
                                double min_segment, int samples, mr_track_refine *res,
                                size_t *bad_index);

void mr_track_refine_free(mr_track_refine *res);

/* n frames (any order) -> the sorted frames, each kept when it lies at least eps (>= 0) after
 * the last kept one (the first is always kept; eps 0 keeps every frame, sorted): *n_out frames
 * written to out (capacity n). MR_ERR_NONFINITE for NaN/inf, MR_ERR_RANGE for a bad eps. In
 * place allowed. */
mr_status mr_track_merge_frames(const double *frames, size_t n, double eps, double *out,
                                size_t *n_out, size_t *bad_index);

#ifdef __cplusplus
}
#endif

#endif /* MAREY_TRACK_H */
