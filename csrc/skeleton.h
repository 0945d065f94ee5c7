/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * skeleton.h -- bone tree, rest transforms, joint degrees of freedom, FK exact to Blender, Jacobians.
 *
 * Conventions (those of marey.h): double precision; 4x4 matrices double[16] row-major acting on
 * column vectors (m[4*r + c]); quaternions (w, x, y, z); radians; everything in armature space
 * (the armature object's local space, like bone.matrix_local and pose_bone.matrix).
 *
 * Contents
 *   mr_skel_create / mr_skel_destroy          build a tree from arrays (validated), free it
 *   mr_joint_def_default / mr_skel_set_joint  make a bone solvable (rebuilds the DOF table)
 *   mr_skel_bone_count, _dof_count, _parent, _length, _rest, _dofs, _joint, _bone_first_dof,
 *   _bone_dof_count, _flags, _inherit_scale  read-only accessors
 *   mr_skel_check_pose                        validate a pose buffer
 *   mr_skel_fk / _fk_unchecked / _fk_batch    pose matrices (Blender's pose_bone.matrix)
 *   mr_skel_basis_from_matrices               inverse FK: pose matrices -> the basis FK reproduces
 *   mr_skel_point                             a bone-local point in armature space
 *   mr_skel_apply_step                        move a pose along DOFs (the solvers' update)
 *   mr_skel_jacobian                          d(effectors)/d(DOFs), analytic
 *
 * A pose is n_bones x MR_POSE_STRIDE doubles: each bone's basis as Blender stores it on the pose
 * bone: location (3), rotation quaternion (4, w x y z), scale (3). Basis = T(loc) * R(q) * S(scale),
 * with q normalized first (Blender's BKE_pchan_to_mat4 does normalize_qt_qt). Bones in other
 * rotation modes are converted to quaternions by the caller.
 *
 * Pose matrices follow Blender 3.4 (blenkernel/intern/armature.c, where_is_pose_bone):
 *   pose = parent_pose (filtered by the bone's flags / inherit_scale) * offset * basis,
 *   offset = parent.rest^-1 * rest (for a root: rest); see skeleton.c for each case's derivation.
 *
 * DOF semantics (what mr_skel_apply_step does, and what the Jacobian differentiates):
 *   spherical  3 DOFs, minus the locked axes: d = (dx, dy, dz) a rotation vector in the bone's own
 *              frame, applied on the right of the basis quaternion: q <- normalize(q * exp(d/2)).
 *   revolute   1 DOF: q <- normalize(q * axis_angle(axis, d)), axis in the bone's own frame.
 *   prismatic  1 DOF: loc <- loc + axis * d (axis in the bone's rest frame, like Blender's
 *              location channels). Rejected on connected bones (Blender ignores their location).
 *   stretch    1 DOF (joint.stretch > 0, any kind, even fixed): Blender's IK stretch. Blender scales the
 *              stretched bone's basis uniformly and divides that factor out of the chain child's
 *              scale (iksolver_plugin.c, "compensate for scaling received from parent"). So:
 *              scale <- scale * f with f = 1 + d (f clamped to >= MR_STRETCH_MIN_FACTOR), and every
 *              direct child that inherits scale (FULL, FIX_SHEAR, ALIGNED, AVERAGE) gets
 *              scale <- scale / f: the bone grows along its Y (and thickens), its children move with
 *              its tail but keep their size and orientation. Its dof.axis is 3, dof.kind MR_DOF_STRETCH.
 *
 * Jacobian: J * delta = the first-order change of the effectors under mr_skel_apply_step(delta)
 * (tested against central differences of exactly that, for every DOF kind, flag and mode).
 * Rotational DOFs are rigid rotations in armature space about the bone's head o with axis w (unit,
 * armature space) whenever the frame the rotation acts in is a similarity (no non-uniform scale
 * inherited from ancestors; the bone's own scale may be anything): column = w x (p - o), and w on
 * the orientation rows. Bones that do not inherit rotation (hinge) cut the rotation: below them the
 * motion is the translation of their head. When an ancestor's non-uniform scale makes the frame
 * non-similar, the motion is the linear field dp = L [e]x L^-1 (p - o) (L the frame, e the local
 * axis) through fully inheriting descendants, and is propagated exactly (forward-mode derivatives of
 * Blender's parent transform) through the other modes and hinges. Prismatic: the armature-space
 * axis (orientation rows 0). Stretch: d * (p - o) on the bone itself, d * (h_c - o) below its child
 * c (orientation rows 0). Orientation rows are the skew part of dB B^-1, B the effector bone's pose
 * 3x3: its angular velocity whenever B moves rigidly (always, except below a non-similar frame,
 * where no rotation describes the motion). Frames within MR_SIMILARITY_EPS (skeleton.c, 1e-6
 * relative) of a similarity count as one, so float-stored rigs take the fast rigid formula.
 * mr_skel_jacobian has a fast path for the common case (every requested DOF rotational on a
 * unit-scaled bone whose frame is a similarity, no hinge cutting a column), decided per call; it
 * gives mr_skel_jacobian_general's columns bit for bit, or within an ulp or two (1e-15 relative)
 * where mr_skel_create has proven the rest chain rigid (rests given in double, unit scales).
 *
 * Thread safety: a skeleton is read-only for mr_skel_fk*, mr_skel_point, mr_skel_apply_step and
 * mr_skel_jacobian (no scratch memory inside), so threads may share one; mr_skel_set_joint writes.
 */
#ifndef MAREY_SKELETON_H
#define MAREY_SKELETON_H

#include <stddef.h>

#include "marey.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Blender's bone.inherit_scale, in the order of its enum (DNA_armature_types.h). */
enum mr_inherit_scale {
    MR_INHERIT_FULL = 0,
    MR_INHERIT_FIX_SHEAR,
    MR_INHERIT_ALIGNED,
    MR_INHERIT_AVERAGE,
    MR_INHERIT_NONE,
    MR_INHERIT_NONE_LEGACY,
    MR_INHERIT_COUNT
};

/* Bone flags: Blender's use_connect, not use_inherit_rotation (BONE_HINGE), not use_local_location. */
enum {
    MR_BONE_CONNECTED = 1,
    MR_BONE_NO_INHERIT_ROT = 2,
    MR_BONE_NO_LOCAL_LOCATION = 4,
    MR_BONE_FLAGS_ALL = 7
};

enum mr_joint_kind {
    MR_JOINT_FIXED = 0,
    MR_JOINT_SPHERICAL,
    MR_JOINT_REVOLUTE,
    MR_JOINT_PRISMATIC,
    MR_JOINT_KIND_COUNT
};
/* mr_dof.kind of a stretch DOF (not a joint kind: any non-fixed joint may add one). */
#define MR_DOF_STRETCH 4

enum mr_limit_model { MR_LIMIT_BLENDER = 0, MR_LIMIT_BOX, MR_LIMIT_MODEL_COUNT };

#define MR_POSE_STRIDE 10 /* loc(3) quat wxyz(4) scale(3): a bone's basis, as Blender stores it */

/* A rest matrix's 3x3 must be orthonormal (|R^T R - I| entries, |det R - 1|) within this, and its
 * last row (0, 0, 0, 1). Blender builds matrix_local in float as a product down the chain, so the
 * error grows with depth: measured up to 2.5e-5 on random 14-bone Blender 3.4 rigs. 1e-3 leaves room
 * for deep chains and still rejects any real scale or shear (a scale of 1.01 is 2e-2 off). Nothing
 * in the core assumes exact orthonormality (offsets use a true inverse). */
#define MR_RIGID_EPS 1e-3

/* Stretch factors below this are clamped: a bone never collapses to zero scale (Blender's IK
 * keeps its stretch translation above a small positive limit for the same reason). */
#define MR_STRETCH_MIN_FACTOR 1e-3

/* |scale| components below this are rejected by mr_skel_check_pose (a singular basis). */
#define MR_SCALE_MIN 1e-12

typedef struct mr_skel_def { /* arrays of n_bones, all read-only, copied by mr_skel_create */
    size_t n_bones;          /* >= 1 */
    const int *parents;      /* -1 or < own index */
    const double *rest;      /* n*16, armature-space rest matrices (bone.matrix_local), rigid */
    const double *lengths;   /* n, > 0 and finite */
    const unsigned *flags;   /* n, MR_BONE_* bits, NULL = all 0 */
    const int *inherit_scale; /* n, enum mr_inherit_scale, NULL = all FULL */
} mr_skel_def;

typedef struct mr_joint_def {         /* mr_joint_def_default() fills sane defaults (Box2D style) */
    int kind;                         /* enum mr_joint_kind */
    double axis[3];                   /* revolute/prismatic axis in the bone's local frame; normalized
                                         by set_joint (zero length -> MR_ERR_ZERO) */
    unsigned char lock[3];            /* spherical: lock local X/Y/Z (Blender lock_ik_*) */
    unsigned char use_limit[3];       /* spherical: per local axis; revolute/prismatic: use_limit[0] */
    double limit_min[3], limit_max[3];/* radians (or length for prismatic); min <= max */
    int limit_model;                  /* enum mr_limit_model (spherical only) */
    double stiffness[3];              /* [0, 1): Blender ik_stiffness, a weight on the DOF;
                                         revolute/prismatic use stiffness[0] */
    double stretch;                   /* [0, 1]: Blender ik_stretch; > 0 adds a stretch DOF (see the
                                         header comment) with stiffness 1 - stretch^2 (Blender's
                                         iksolver_plugin: IK_SetStiffness(IK_TRANS_Y, 1 - s^2)) */
} mr_joint_def;

typedef struct mr_skel mr_skel; /* opaque; owns copies of everything and its DOF table */

/* DOF table entry. Columns of the Jacobian follow the table's order: bones in index order, within a
 * bone its rotation DOFs (unlocked X, Y, Z for spherical, or the one revolute/prismatic DOF), then
 * its stretch DOF if any. */
typedef struct mr_dof {
    int bone;
    int kind;          /* MR_JOINT_SPHERICAL / _REVOLUTE / _PRISMATIC, or MR_DOF_STRETCH */
    int axis;          /* 0..2 local axis (spherical), 3 = stretch, -1 (revolute, prismatic) */
    double stiffness;  /* [0, 1): the joint's stiffness[axis] (spherical), stiffness[0]
                          (revolute/prismatic), 1 - stretch^2 (stretch, as Blender) */
} mr_dof;

/* Build a skeleton. On failure returns the status, writes nothing to *out, and the index of the
 * first bad bone to *bad_bone (if not NULL; (size_t)-1 when the problem is not one bone's):
 * MR_ERR_ARG (NULL, no bones, unknown flag or inherit mode), MR_ERR_TOPOLOGY (a parent not before
 * its child), MR_ERR_NONFINITE (rest or length), MR_ERR_ZERO / MR_ERR_RANGE (zero / negative
 * length), MR_ERR_NOT_ROTATION (a rest matrix that is not rigid within MR_RIGID_EPS), MR_ERR_NOMEM.
 * Every bone starts as a fixed joint (no DOF). */
mr_status mr_skel_create(const mr_skel_def *def, mr_skel **out, size_t *bad_bone);
void mr_skel_destroy(mr_skel *s); /* NULL is fine */

mr_joint_def mr_joint_def_default(void); /* spherical, axis Z, nothing locked or limited */
/* Validates j (kind, limit_model, finite values, min <= max, stiffness in [0,1), stretch in [0,1],
 * axis non-zero; prismatic on a connected bone -> MR_ERR_ARG) and rebuilds the DOF table. */
mr_status mr_skel_set_joint(mr_skel *s, size_t bone, const mr_joint_def *j);

size_t mr_skel_bone_count(const mr_skel *s);
size_t mr_skel_dof_count(const mr_skel *s);
int mr_skel_parent(const mr_skel *s, size_t bone);
double mr_skel_length(const mr_skel *s, size_t bone);
const double *mr_skel_rest(const mr_skel *s, size_t bone); /* 16 doubles */
unsigned mr_skel_flags(const mr_skel *s, size_t bone);
int mr_skel_inherit_scale(const mr_skel *s, size_t bone);
const mr_dof *mr_skel_dofs(const mr_skel *s); /* mr_skel_dof_count() entries */
const mr_joint_def *mr_skel_joint(const mr_skel *s, size_t bone);
size_t mr_skel_bone_first_dof(const mr_skel *s, size_t bone); /* DOFs of a bone are contiguous */
size_t mr_skel_bone_dof_count(const mr_skel *s, size_t bone);

/* Validate a pose: finite, quaternions unit within MR_UNIT_EPS (after Blender's float storage),
 * every |scale| component >= MR_SCALE_MIN. *bad_bone as in mr_skel_create. */
mr_status mr_skel_check_pose(const mr_skel *s, const double *pose, size_t *bad_bone);

/* FK: pose matrices of every bone in armature space (Blender's pose_bone.matrix), n*16.
 * No allocation. mr_skel_fk checks the pose first; the unchecked variant is the hot path. */
mr_status mr_skel_fk(const mr_skel *s, const double *pose, double *mats);
void mr_skel_fk_unchecked(const mr_skel *s, const double *pose, double *mats);
/* Batch FK: n_poses poses (n_poses * n * 10) -> n_poses * n * 16. Every bone of every pose is
 * checked as mr_skel_check_pose does, all before any FK; on failure nothing is written to mats, and
 * *bad_pose and *bad_bone (if not NULL; (size_t)-1 when no pose is to blame) name the first bad
 * bone (in pose order, then bone order). */
mr_status mr_skel_fk_batch(const mr_skel *s, size_t n_poses, const double *poses, double *mats,
                           size_t *bad_pose, size_t *bad_bone);

/* Inverse FK, in batch: for each of n_frames frames, turn the given pose matrices (Blender's
 * evaluated pose_bone.matrix, constraints and all) of the listed bones into the basis (loc, quat,
 * scale) that mr_skel_fk reproduces, given each bone's parent pose as FK computes it from the
 * (already converted) basis of that frame: the inverse of one FK step (fk.c, "inverse FK").
 *   base      n_frames x n_bones x MR_POSE_STRIDE, in/out: the other bones' basis is read (the
 *             parents' poses come from it), the listed bones' basis is replaced.
 *   mats      n_frames x rows_per_frame 4x4 matrices, float32 (mats_f, Blender's storage) or
 *             float64 (mats_d; exactly one of the two non-NULL); column_major: Blender's memory
 *             order (what pose.bones.foreach_get("matrix") copies), else marey's row-major.
 *   bones     n_list skeleton indices, strictly increasing (so parents are converted first);
 *   rows      n_list rows of mats (< rows_per_frame) holding each listed bone's matrix, or NULL:
 *             row = the bone index (then rows_per_frame must be >= n_bones).
 * A connected bone's location is kept (FK ignores it). Exact (to rounding) whenever the matrix is
 * one FK can make: pose.3x3 = A R S diag(post) with S diagonal, and for a connected bone a head
 * on the parent's tail; otherwise (shear, a constraint moving a connected bone's head) the
 * nearest basis, and *max_residual (if not NULL) says how far: the largest |entry| of the 3x4
 * difference between the FK of the result and the given matrix, over every listed bone and frame.
 * Checks everything first, writes base only on MR_OK: MR_ERR_ARG (NULL, bad index or order, no
 * or two matrix buffers), MR_ERR_NONFINITE / MR_ERR_ZERO / MR_ERR_NOT_UNIT (a bad base pose, as
 * mr_skel_check_pose), MR_ERR_NONFINITE (a NaN/inf in a listed matrix), MR_ERR_SINGULAR (a listed
 * matrix whose 3x3 is singular, or not affine), MR_ERR_NOMEM; *bad_frame / *bad_bone (if not
 * NULL; (size_t)-1 when no frame or bone is to blame) name the first culprit. */
mr_status mr_skel_basis_from_matrices(const mr_skel *s, size_t n_frames, const float *mats_f,
                                      const double *mats_d, int column_major,
                                      size_t rows_per_frame, size_t n_list, const size_t *bones,
                                      const size_t *rows, double *base, double *max_residual,
                                      size_t *bad_frame, size_t *bad_bone);

/* A point given in a bone's local coordinates (e.g. the tail (0, length, 0)) in armature space. */
void mr_skel_point(const double *mats, size_t bone, const double local[3], double out[3]);

/* Apply a DOF step (semantics in the header comment). delta has n_cols entries for the DOF indices
 * cols[] (all DOFs, in order, if cols == NULL). Quaternions renormalized. Unchecked (hot path):
 * the caller passes valid indices and finite deltas. */
void mr_skel_apply_step(const mr_skel *s, double *pose, size_t n_cols, const size_t *cols,
                        const double *delta);

/* Jacobian of effector points with respect to the DOFs cols[] (all DOFs if cols == NULL, then
 * n_cols must be mr_skel_dof_count()): row-major, rows x n_cols. 3 rows per effector (position), plus
 * 3 more (angular velocity, armature space) when orient[e] is set (orient may be NULL). Effector e is
 * the point eff_local[3e..3e+2] (bone-local, e.g. (0, length, 0) for the tail) of bone eff_bone[e].
 * mats from mr_skel_fk of the same pose. Columns of DOFs that are not the effector's bone or its
 * ancestors are 0. Unchecked (hot path). Returns the number of rows. No allocation. */
size_t mr_skel_jacobian(const mr_skel *s, const double *pose, const double *mats, size_t n_eff,
                        const size_t *eff_bone, const double *eff_local,
                        const unsigned char *orient, size_t n_cols, const size_t *cols, double *J);
/* (test hook mr_skel_jacobian_general: skeleton_internal.h) */

#ifdef __cplusplus
}
#endif

#endif /* MAREY_SKELETON_H */
