/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * marey.h -- the public C API of marey's core, and the conventions every part of it follows.
 *
 * Conventions (stated once, here):
 *   - double precision everywhere; single precision only where Blender stores floats (the add-on).
 *   - quaternions stored (w, x, y, z), as in Blender; "unit" means |q| = 1 within MR_UNIT_EPS, and
 *     functions that need a unit quaternion say so and check it.
 *   - angles in radians.
 *   - 3x3 matrices are double[9], 4x4 matrices double[16], both row-major and acting on column
 *     vectors (v' = M v), as mathutils: m[3*r + c] is row r, column c.
 *   - Euler order names mean what they mean in mathutils: 'XYZ' rotates about X first, then Y, then
 *     Z, so its matrix is Rz*Ry*Rx. Euler angles are stored as Blender stores them: for the six
 *     Tait-Bryan orders BY AXIS, (x, y, z), whatever the order, exactly as mathutils.Euler(angles,
 *     order) and pose_bone.rotation_euler ('ZXY' with (x, y, z) is Ry(y)*Rx(x)*Rz(z)); for the six
 *     proper orders (an axis twice, so no axis order) as (first, middle, last): 'ZYZ' with
 *     (a, b, c) is Rz(c)*Ry(b)*Rz(a). Every function that takes or returns Euler angles (and a
 *     compat triple) uses this storage.
 *   - a bone's pose matrix follows Blender: pose = parent.pose * parent.rest^-1 * rest * basis, with
 *     Blender's rules for connected bones, inherited rotation/scale and local location (skeleton.h).
 *
 * Naming grammar: mr_<type>_<verb>[_<detail>](inputs..., outputs...), inputs first, output last,
 * like cglm. <type> is the thing acted on: quat, mat3, mat4, vec3, euler, axis_angle, slerp, hermite,
 * cubic, track, skel, ik, lin. A conversion is mr_<from>_to_<to> (mr_quat_to_mat3).
 * Fixed-size helpers that cannot fail are static inline in the headers and return void or the
 * value; everything that can fail returns an mr_status, and writes its outputs only on MR_OK.
 *
 * Every entry point validates its input (NULL, NaN/inf, counts, unit-ness, order names) and
 * returns a status; the core never prints, never aborts and never touches Python.
 *
 * This header holds only the conventions and the status codes; each part has its own header, which
 * includes this one. Table of contents (public headers, then the sources behind them):
 *   mr_math.h   the one math base: static inline vec3 / mat3 / quaternion helpers, MR_PI and the
 *               named small-value epsilons (everything below uses it; nothing keeps a copy)
 *   rotation.h  quaternions, 3x3 matrices, Euler (12 orders), axis-angle, exp/log, slerp/squad
 *               (rotation.c; batches in rotation_batch.c; simd.h its private vector kernels)
 *   interp.h    cubic from constraints, Hermite / Catmull-Rom / Bezier, keyed tracks (interp.c)
 *   linalg.h    small dense linear algebra: SVD, solves, no allocation in hot paths (linalg.c)
 *   skeleton.h  bone tree, rest transforms, joint DOFs (skeleton.c), FK by Blender's rules
 *               (fk.c), Jacobians (jacobian.c)
 *   ik.h        solvers (ik.c: create, driver, solve, solve_frames; ik_step.c: pinv / dls / sdls /
 *               transpose; ik_limits.c; ik_pole.c; ik_ccd.c), several goals, batches of frames
 * Private: rotation_internal.h, skeleton_internal.h, ik_internal.h hold the structs, the functions
 * shared inside a part and the test hooks (mr_skel_jacobian_general, mr_ik_null_space_term); the C
 * tests see them through -I, nothing else includes them.
 */
#ifndef MAREY_H
#define MAREY_H

#ifdef __cplusplus
extern "C" {
#endif

/* Status of every fallible core function. MR_OK is 0 so `if (st) return st;` propagates. */
typedef enum mr_status {
    MR_OK = 0,
    MR_ERR_ARG,       /* invalid argument: NULL pointer, unknown name, bad count or shape */
    MR_ERR_NONFINITE, /* NaN or infinity in an input */
    MR_ERR_ZERO,      /* a zero-length vector, quaternion or bone where a direction is needed */
    MR_ERR_NOT_UNIT,  /* a quaternion or axis that must be unit is not (see MR_UNIT_EPS) */
    MR_ERR_NOT_ROTATION, /* a 3x3 matrix that must be a rotation is not: not orthonormal
                          * (scale, shear) or det <= 0 (a reflection); see MR_ORTHO_EPS */
    MR_ERR_SINGULAR,  /* a singular linear system (e.g. a degenerate constraint set) */
    MR_ERR_RANGE,     /* a value outside its domain (min > max, t outside a track, ...) */
    MR_ERR_TOPOLOGY,  /* a bone tree whose parents do not come before their children */
    MR_ERR_NOMEM,     /* an allocation failed */
    MR_STATUS_COUNT
} mr_status;

/* A short English sentence for a status, never NULL (for error messages). */
const char *mr_status_str(mr_status st);

/* |q| (or |axis|) must be within this of 1 where a unit value is required. It is loose enough for
 * values that went through single-precision storage in Blender (float eps ~1.2e-7, a few ulps of
 * accumulated error) and tight enough to catch a quaternion that was never normalized. */
#define MR_UNIT_EPS 1e-5

#ifdef __cplusplus
}
#endif

#endif /* MAREY_H */
