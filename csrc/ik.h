/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * ik.h -- inverse kinematics on an mr_skel: five methods, joint limits, null space, several goals,
 * poles, stretch, batches of frames, random restarts.
 *
 * Conventions: those of marey.h and skeleton.h. Poses are n_bones x MR_POSE_STRIDE (10) doubles
 * (loc 3, quat wxyz 4, scale 3: the basis of every bone). Targets are G x MR_IK_TARGET_STRIDE (10)
 * doubles per frame, armature space: position (3), orientation quaternion wxyz (4, unit, used when
 * the goal has use_rotation), pole position (3, used when the goal has use_pole). Unused parts are
 * ignored but must be finite.
 *
 * Shape (Box2D style): fill an mr_ik_goal from mr_ik_goal_default(), options from
 * mr_ik_opts_default(); mr_ik_create() builds a workspace for one skeleton and one goal set (active
 * DOFs = union of the goals' chains, effectors, every buffer it will need); mr_ik_solve() and
 * mr_ik_solve_frames() then allocate nothing. A workspace is not thread-safe (it holds scratch
 * memory); one per thread. The skeleton must outlive the workspace and must not change its joints
 * (mr_skel_set_joint) while a workspace built on it exists: rebuild the workspace after that.
 *
 * Table of contents:
 *   mr_ik_goal_default, mr_ik_opts_default        parameter bundles with sane defaults
 *   mr_ik_create, mr_ik_destroy                   the workspace
 *   mr_ik_goal_count, mr_ik_active_dof_count, mr_ik_active_dofs, mr_ik_chain_root
 *   mr_ik_check_opts, mr_ik_check_targets         validation of options, of one frame of targets
 *   mr_ik_solve                                   one frame, pose in/out
 *   mr_ik_solve_frames                            N frames, warm-started, sign-continuous output
 *   mr_ik_null_space_term                         test hook: the secondary-task term alone
 *   mr_ik_method_name, mr_ik_method_from_name     'pinv' 'dls' 'sdls' 'transpose' 'ccd'
 */
#ifndef MAREY_IK_H
#define MAREY_IK_H

#include <stddef.h>
#include <stdint.h>

#include "marey.h"
#include "skeleton.h"

#ifdef __cplusplus
extern "C" {
#endif

#define MR_IK_TARGET_STRIDE 10 /* position 3, orientation quaternion 4, pole position 3 */
#define MR_IK_STATS_STRIDE 5   /* converged (0/1), iterations, position error, orientation error,
                                  seconds (see mr_ik_solve_frames) */

enum mr_ik_method { MR_IK_PINV, MR_IK_DLS, MR_IK_SDLS, MR_IK_TRANSPOSE, MR_IK_CCD, MR_IK_METHOD_COUNT };

/* What the secondary (null-space) task pulls towards: h = J+ E + (J+ J - I) C, C = w (Theta -
 * Theta_pref). For a spherical joint Theta - Theta_pref is the local rotation vector
 * log(q_pref^-1 q) (a 3-vector on the bone's own axes, the same axes as its DOFs); revolute: the
 * angle difference; prismatic: the location difference along the axis; stretch: scale.y difference. */
enum mr_ik_prefer {
    MR_IK_PREFER_NONE,     /* no secondary task */
    MR_IK_PREFER_REST,     /* the rest pose (identity basis) */
    MR_IK_PREFER_POSE,     /* opts.prefer_pose (n_bones x 10) */
    MR_IK_PREFER_PREVIOUS  /* the starting pose of this solve (in solve_frames: the previous frame's
                              solution, i.e. temporal coherence) */
};

typedef struct mr_ik_goal {
    int bone;             /* effector bone index */
    int use_tail;         /* 1: the bone's tail reaches the target (Blender's use_tail), 0: its head */
    int chain_count;      /* 0 = up to the root, else this many bones from `bone` up (Blender's
                             chain_count). A count longer than the bone's depth is clamped to the
                             root, as Blender does. With use_tail == 0 the effector bone itself is
                             not part of its chain (Blender: the head does not move with the bone),
                             so the chain starts at its parent. */
    double weight;        /* position weight, > 0 (Blender's weight) */
    int use_rotation;     /* also match the orientation target */
    double orient_weight; /* weight of the orientation rows (Blender's orient_weight) */
    int use_pole;         /* pole target (Blender's meaning; see ik.c): the chain root's X axis,
                             turned by pole_angle about the root->tip line, points at the pole
                             (exactly, after the solve, for goals without use_rotation). Honoured
                             when the goal's chain shares no bone with another goal's chain
                             (Blender disables poles in trees with several position goals). */
    double pole_angle;    /* radians */
    int use_stretch;      /* let the chain's stretch DOFs (joint stretch > 0) move */
    double influence;     /* [0, 1]: the target is lerped (and the orientation slerped) from the
                             effector's starting placement by this factor before solving */
    int use_point;        /* 1: the effector is the bone-local point `point` of `bone` (a tool
                             flange, a URDF link frame), moving with the bone like its tail;
                             overrides use_tail. Default 0. */
    double point[3];
} mr_ik_goal;

typedef struct mr_ik_opts {
    int method;             /* enum mr_ik_method; default MR_IK_SDLS */
    double tol;             /* convergence: max over goals of |p - target| (armature units) */
    double tol_orient;      /* convergence of orientation goals (radians); <= 0: same as tol */
    int max_iter;           /* iterations per attempt (default 100) */
    double max_step;        /* largest |step| of the rotational DOFs per iteration, radians
                               (default MR_IK_MAX_STEP) */
    int prefer;             /* enum mr_ik_prefer; default MR_IK_PREFER_NONE */
    const double *prefer_pose; /* n_bones x 10, for MR_IK_PREFER_POSE (read during the call only) */
    double prefer_weight;   /* weight of the secondary task, default 0.1 */
    double lambda;          /* dls: starting damping (armature units), default MR_IK_DLS_LAMBDA0 */
    double gamma_max;       /* sdls: largest joint change per singular direction, default pi/4 */
    int line_search;        /* pinv/dls/sdls: halve a step that increases the error (default 1) */
    int restarts;           /* random restarts within the limits while not converged (default 0) */
    uint64_t seed;          /* restart PRNG seed (splitmix64); deterministic */
    double time_cap;        /* seconds per solve; 0 = none. After it no restart begins and the
                               running attempt stops (clock read every 16 iterations), keeping the
                               best pose so far. Makes results timing-dependent: leave 0 where
                               reproducibility matters (batches). */
    int analytic;           /* 1 (default): goals eligible for the closed form (two-bone chains,
                               see mr_ik_analytic_goals) are solved by it (ik_twobone.h), the
                               others iteratively; 0: every goal iteratively */
} mr_ik_opts;

typedef struct mr_ik_result {
    int converged;          /* 1 when every goal is within tol / tol_orient */
    int iterations;         /* total over attempts */
    int attempts;           /* 1 + restarts used */
    double pos_err;         /* max over goals of |tip - target| (the influence-blended target) */
    double orient_err;      /* max over goals with use_rotation of the angle to the target (rad) */
} mr_ik_result;

typedef struct mr_ik_summary {
    size_t frames;
    size_t converged;       /* number of frames that converged */
    double max_pos_err;
    double max_orient_err;
    double mean_iterations;
} mr_ik_summary;

typedef struct mr_ik mr_ik;  /* opaque workspace */

/* Defaults (see each field). */
mr_ik_goal mr_ik_goal_default(void);
mr_ik_opts mr_ik_opts_default(void);

/* Build a workspace for skeleton s and goals[n_goals] (copied). Status:
 *   MR_ERR_ARG       NULL pointers, n_goals == 0, goal bone out of range (bad_goal set), chain_count
 *                    < 0, a weight <= 0 or non-finite, influence outside [0, 1];
 *   MR_ERR_ZERO      a goal whose chain has no bone (a head goal on a root bone) or no free DOF
 *                    (every chain bone fixed or fully locked): bad_goal set;
 *   MR_ERR_NOMEM.
 * bad_goal (may be NULL) receives the index of the offending goal. */
mr_status mr_ik_create(const mr_skel *s, size_t n_goals, const mr_ik_goal *goals, mr_ik **out,
                       size_t *bad_goal);
void mr_ik_destroy(mr_ik *ik);

size_t mr_ik_goal_count(const mr_ik *ik);
size_t mr_ik_active_dof_count(const mr_ik *ik);
const size_t *mr_ik_active_dofs(const mr_ik *ik);   /* skeleton DOF indices, ascending */
/* The topmost bone of goal g's chain (Blender's chain root: the bone the pole turns). */
int mr_ik_chain_root(const mr_ik *ik, size_t g);

/* The goals solved in closed form when opts.analytic is set (ik_analytic.c has the rule: a tail
 * goal without use_rotation on a chain of exactly two connected bones, a free unlimited root, a
 * hinge or free unlimited middle joint, stretch on both bones or neither, sharing no bone with
 * another goal's chain and below no iteratively solved chain). Writes their indices, ascending,
 * to out (may be NULL; room for mr_ik_goal_count()) and returns how many. */
size_t mr_ik_analytic_goals(const mr_ik *ik, size_t *out);

/* Options as mr_ik_solve and mr_ik_solve_frames check them (MR_ERR_ARG for a value out of its
 * range, or the status of a bad opts->prefer_pose), so a caller can validate once, or find which
 * option is at fault by checking them one at a time. */
mr_status mr_ik_check_opts(const mr_ik *ik, const mr_ik_opts *opts);

/* One frame of targets (G x 10): finite (MR_ERR_NONFINITE), orientation quaternions of goals with
 * use_rotation unit within MR_UNIT_EPS (MR_ERR_NOT_UNIT). bad_goal (may be NULL) names the goal. */
mr_status mr_ik_check_targets(const mr_ik *ik, const double *targets, size_t *bad_goal);

/* Solve one frame: pose (n_bones x 10) is the starting guess on entry and the solution on exit
 * (the best of 1 + opts.restarts attempts; the first starts from pose, the others from seeded
 * random poses within the limits; each attempt applies the poles first, projects the start into
 * the limits, then iterates; see ik.c for the methods). Limits are never violated on exit.
 * (only the active DOFs' bones change; a pole also turns its chain root). goal_err (G x 2, may be
 * NULL) receives each goal's (position error, orientation error). res may be NULL.
 * Status: MR_ERR_ARG (NULL, bad opts), MR_ERR_NONFINITE / MR_ERR_NOT_UNIT (targets, pose),
 * MR_OK otherwise -- not converging is not an error: see res->converged. */
mr_status mr_ik_solve(mr_ik *ik, const double *targets, double *pose, const mr_ik_opts *opts,
                      mr_ik_result *res, double *goal_err);

/* Solve n_frames frames: targets n_frames x G x 10; base: n_base x n_bones x 10 with n_base 1 (one
 * pose for every frame) or n_frames (the pose of every bone at each frame: bones outside the chains
 * keep it; the chains start from it at frame 0 and from the previous frame's solution after).
 * out_quats (n_frames x n_bones x 4): every bone's basis quaternion, sign-continuous in time per
 * bone (q_k . q_{k-1} >= 0). out_pose (optional, n_frames x n_bones x 10), stats (optional,
 * n_frames x MR_IK_STATS_STRIDE (5): converged, iterations, position error, orientation error,
 * and the frame's time in seconds on a monotonic clock: everything done for that frame (warm
 * start, poles, restarts, iterations, its outputs), the up-front validation of all frames not
 * included, so the column sums to a little less than the call), summary (optional).
 * With opts->prefer == MR_IK_PREFER_PREVIOUS the secondary task pulls to the previous frame's
 * solution. Pure C, no allocation; all targets and bases are validated before any frame is solved
 * (bad_frame, may be NULL, names the first bad frame). */
mr_status mr_ik_solve_frames(mr_ik *ik, size_t n_frames, const double *targets, size_t n_base,
                             const double *base, double *out_quats, double *out_pose,
                             double *stats, const mr_ik_opts *opts, mr_ik_summary *summary,
                             size_t *bad_frame);

/* (test hook mr_ik_null_space_term: ik_internal.h) */


const char *mr_ik_method_name(int method);           /* NULL when out of range */
int mr_ik_method_from_name(const char *name);        /* -1 when unknown */

/* Defaults and named constants. */
#define MR_IK_MAX_STEP 0.5        /* rad per DOF per iteration: a linearisation stays useful over
                                     about half a radian; larger Newton steps overshoot. */
#define MR_IK_DLS_LAMBDA0 0.01    /* starting damping, relative to the chain's reach (ik.c) */

#ifdef __cplusplus
}
#endif

#endif /* MAREY_IK_H */
