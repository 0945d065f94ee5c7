/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * ik_internal.h -- private to the IK solvers (ik.c: create, driver, solve, solve_frames; ik_step.c:
 * the pinv / dls / sdls / transpose steps; ik_limits.c: joint values and limits; ik_pole.c: poles;
 * ik_ccd.c: CCD) and seen by the C tests through -I: the workspace struct, the named constants
 * (with their justification), the functions the files share and the test hook
 * mr_ik_null_space_term. Not a public header.
 */
#ifndef MAREY_IK_INTERNAL_H
#define MAREY_IK_INTERNAL_H

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "ik.h"
#include "linalg.h"
#include "mr_math.h"
#include "rotation.h"

/* Backtracking halvings before a step counts as failed: 2^-8 of a clamped step is below any
 * useful motion; more only burns time at a local minimum. */
#define MR_IK_LINE_SEARCH_MAX 8
/* DLS relative damping bounds (see the rule above). 1e-9: below this the damping no longer
 * changes a double-precision step; 1e6: a step damped this much is ~1e-12 of the undamped one. */
#define MR_IK_DLS_MU_MIN 1e-9
#define MR_IK_DLS_MU_MAX 1e6
/* Nakamura-Hanafusa singular region: s_min below 1 % of s_0 gets extra damping. */
#define MR_IK_DLS_SING_EPS 1e-2
/* An accepted step that lowers |E|^2 by less than this fraction is "no progress"; after
 * MR_IK_STALL_COUNT such steps in a row the attempt stops (a local minimum, e.g. unreachable). */
#define MR_IK_STALL_REL 1e-9
#define MR_IK_STALL_COUNT 4
/* Vectors shorter than this (armature units, or unit-vector components) have no direction; also
 * the switch to the small-angle series in the exp/log maps (their truncation error there is
 * ~angle^2 / 48 relative: 1e-26). */
#define MR_IK_DIR_EPS 1e-12
/* Ellipse semi-axes (sin of half limit angles) below this are treated as a box limit, as
 * Blender's EllipseClamp does (a zero-width ellipse has no interior). */
#define MR_IK_ELLIPSE_EPS 1e-9
/* Stretch steps per iteration are clamped to +-this factor change (a bone at most doubles or
 * halves per iteration; the skeleton keeps factors above MR_STRETCH_MIN_FACTOR anyway). */
#define MR_IK_MAX_STRETCH_STEP 0.5
/* e-clamping (see clamp_error): a position error longer than this fraction of the goal's chain
 * length is shortened to it. */
#define MR_IK_ERR_CLAMP 0.2
/* Trust-region damping search (compute_step): lambda between these multiples of s_0 (at 1e-12
 * the step is the undamped one to double precision; at 1e6 it is ~1e-12 of the gradient step).
 * Bisection on log lambda stops when hi / lo <= 1 + MR_IK_TR_REL: the step then is within ~0.2 %
 * of the one that exactly fits max_step (|h| ~ 1/lambda^2 at worst), which is all a trust-region
 * radius needs (the radius itself is a heuristic); ~15 halvings of the initial log-width ln 1e18.
 * MR_IK_TR_BISECT caps the count. */
#define MR_IK_TR_LAMBDA_LO 1e-12
#define MR_IK_TR_LAMBDA_HI 1e6
#define MR_IK_TR_REL 1e-3
#define MR_IK_TR_BISECT 40
/* pinv fast path (pinv_cholesky): the Cholesky step h = J^t y is accepted when its residual
 * |J h - e|_inf is at most this fraction of |e|_inf. h lies in J's row space by construction, so
 * it is then exactly the minimum-norm (pseudo-inverse) step for an error perturbed by r = J h - e,
 * 1e-9 relative: as good a Newton step as the SVD's (the next iteration's error is exact anyway).
 * Cholesky is backward stable, so the residual is at most ~eps cond(J J^t) |e| = 2.2e-16
 * cond(J)^2 |e|: it stays below 1e-9 for every cond(J) up to ~2e3. A Jacobian near enough a
 * singularity for the SVD to drop a direction (cond > 1e10, MR_LIN_RCOND) has a numerically
 * singular J J^t (cond > 1e20 >> 1/eps): its factorization fails or its residual is large, and
 * the step takes the SVD path (as do locked columns that leave J J^t singular); should it pass
 * anyway, the step is still the pseudo-inverse step of a 1e-9-perturbed error, and the trust
 * region bounds it. */
#define MR_IK_CHOL_RESID 1e-9
/* Kicks: when a Jacobian-method attempt stalls short of the tolerance, every active DOF is moved
 * by a seeded random amount up to MR_IK_KICK (radians; x reach for prismatic) and the attempt goes
 * on, at most MR_IK_KICKS times; the best stalled pose is kept if the kick does not beat it. An
 * exactly singular pose (a straight chain with the target on its line, where J^t E = 0 and every
 * first-order step is zero) is thereby left without a jump: 1e-2 rad is invisible in a pose and
 * large against rounding. */
#define MR_IK_KICK 1e-2
#define MR_IK_KICKS 2
/* Restarts (solve_core): once a restart converges, this many attempts in all (that one included)
 * are compared and the converged pose closest to the start pose is kept. Each further attempt
 * costs as much as the first; 3 give a real choice at a bounded price (the iiwa from unrelated
 * warm starts, tests/c/test_ik_restarts.c: a later restart was closer than the first converged
 * one in 34 of 59 solves). */
#define MR_IK_RESTART_CHOICES 3

struct mr_ik {
    const mr_skel *s;
    size_t n, G, nA, m;
    mr_ik_goal *goals;
    size_t *eff_bone;
    double *eff_local;      /* G*3 */
    unsigned char *orient;  /* G */
    int *chain_root;        /* G */
    unsigned char *pole_ok; /* G */
    double *goal_len;       /* G: sum of the chain's bone lengths */
    double *goal_reach;     /* G: reach of the chain in the current solve (clamp_error) */
    unsigned char *goal_slides; /* G: the chain has an active prismatic or stretch DOF, or its
                                   root's head moves with an active DOF above it */
    unsigned char *moves;   /* G*n: bone b's DOFs move goal g's effector (b is an ancestor-or-self
                               of the effector's bone, or of its parent for head goals) */
    size_t *cols;           /* nA skeleton DOF indices, ascending */
    int *col_bone, *col_kind, *col_axis;
    double *col_w;          /* 1 - stiffness */
    double *col_lim;        /* 2 nA: per-iteration step bounds lim_c (column_limits), then
                               w_c / lim_c (the bounds of the weighted step), made for col_lim_for */
    double col_lim_for;
    double *row_w;          /* m */
    size_t *act_bone;       /* bones with active DOFs */
    size_t n_act_bone;
    unsigned char *bone_active;   /* n */
    unsigned char *stretch_child; /* n: inactive child of a bone with an active stretch DOF */
    double reach;           /* sum of the active bones' lengths */
    int any_influence;      /* some goal has influence < 1 */
    int any_pole;
    /* workspace */
    double *mats, *mats_t;
    double *pose_w, *pose_t, *pose_best, *pose_start, *pose_prev, *pose_pref, *pose_frame;
    double *pose_pref_pole; /* the secondary task's pose with the poles applied (solve_core) */
    double *tgt;            /* G*10 */
    double *E, *E_t, *E_adj;
    double *J, *Jl;
    double *U, *S, *V, *svd_work;
    double *h, *hs, *C, *dlock, *tmp;
    double *chol;           /* pinv fast path: G, L, Ld (m x m), y, r (m), Gd (m x m) */
    unsigned char *locked;
    double *gerr, *gerr_t;
    double *pose_kick, *gerr_kick; /* the best stalled pose of an attempt, before a kick */
    double *gerr_best;             /* errors of pose_best (gerr/gerr_t are attempt scratch) */
    int mats_valid;         /* mats is the FK of pose_w as an attempt starts (solve_core) */
    int svd_warm;           /* U holds an SVD of this attempt's Jacobian: warm-start the next
                               (reset per attempt, so results do not depend on earlier solves) */
    uint64_t rng;
    double deadline;        /* now_seconds() limit of this solve (time_cap), 0 = none */
    /* closed form (ik_analytic.c) */
    unsigned char *an_goal; /* G: goal solved by mr_twobone_solve when opts.analytic */
    size_t n_an;
    size_t *an_order;       /* n_an analytic goals, parents' chains first (by chain root) */
    double *an_normal;      /* G*3: the plane normal of the previous frame's result */
    unsigned char *an_prev; /* G: an_normal holds one */
    mr_ik *an_inner;        /* workspace of the other goals (NULL when every goal is analytic) */
    size_t *an_inner_goal;  /* its goal i is goal an_inner_goal[i] here */
    double *an_tgt;         /* its targets */
    const double *an_base;  /* solve_frames: the frame's base pose; NULL: the solve's start pose */
    size_t an_frame;        /* solve_frames: the frame being solved */
};

typedef struct attempt_out {
    int iterations;
    double e2;
} attempt_out;

/* Shared between the IK files (definitions beside their concept). */
void mr_ik_apply_poles(mr_ik *ik, double *pose);
void mr_ik_attempt_ccd(mr_ik *ik, const mr_ik_opts *o, double tol_o, attempt_out *ao);
void mr_ik_axis_q(const double a[3], double ang, double q[4]);
double mr_ik_twist_angle(const double q[4], const double a[3]);
unsigned mr_ik_clamp_active(const mr_ik *ik, double *pose);
unsigned mr_ik_clamp_bone(const mr_joint_def *j, double *bp);
void mr_ik_clamp_error(const mr_ik *ik, const double *mats, int method, const double *E, double *Ec);
void mr_ik_compute_reach(mr_ik *ik, const double *mats);
int mr_ik_compute_step(mr_ik *ik, int method, const double *Jl, const double *e, double mu,
                        double gamma_max, double max_step, const double *C, double *h);
int mr_ik_converged(const mr_ik *ik, const double *gerr, double tol, double tol_o);
double mr_ik_dof_diff(const mr_ik *ik, size_t c, const double *a, const double *b);
double mr_ik_eval_error(const mr_ik *ik, const double *pose, double *mats, double *E, double *gerr);
int mr_ik_kick(mr_ik *ik, const mr_ik_opts *o, int *kicks, double *kick_e2, double *e2);
int mr_ik_out_of_time(const mr_ik *ik, int it);
void mr_ik_secondary_vector(const mr_ik *ik, const double *pose, const double *pref, double w,
                             double *C);
double mr_ik_step_scale(mr_ik *ik, const double *hs, double max_step);
int mr_ik_stretch_to_reach(mr_ik *ik, double *pose, const double *mats, double slack);
/* restarts (solve_core): the seeded PRNG, the start poses, the choice among converged attempts,
 * and when no restart can help */
double mr_ik_rng_uniform(uint64_t *state, double lo, double hi);
void mr_ik_random_active(mr_ik *ik, double *pose);
int mr_ik_rest_active(mr_ik *ik, double *pose);
double mr_ik_pose_distance2(const mr_ik *ik, const double *a, const double *b);
int mr_ik_unreachable(const mr_ik *ik, double tol);

/* The closed form (ik_analytic.c). create: classify the goals, build the inner workspace (after
 * everything else of mr_ik_create; in_chain is its G x n chain membership). solve: with
 * opts.analytic and analytic goals, solve them from the frame's base pose, the other goals with
 * the inner workspace, fill ik->gerr and res, return 1; else (or when the closed form cannot be
 * written into this pose exactly: the pose is left as it came) return 0 and solve_core goes on. */
mr_status mr_ik_analytic_create(mr_ik *ik, const unsigned char *in_chain);
void mr_ik_analytic_destroy(mr_ik *ik);
int mr_ik_solve_analytic(mr_ik *ik, double *pose, const mr_ik_opts *o, mr_ik_result *res);

/* Test hook: the secondary-task term alone, h_null = W (J+ J - I) C with C = weight * (Theta -
 * Theta_pref) at `pose` for `targets`, exactly as a pinv/dls/sdls iteration adds it (no limits, no
 * step clamp). h_null has mr_ik_active_dof_count() entries in real DOF units (for
 * mr_skel_apply_step on mr_ik_active_dofs()). J h_null = 0 up to rounding is the property. */
mr_status mr_ik_null_space_term(mr_ik *ik, const double *targets, const double *pose,
                                const double *pref, double weight, double *h_null);

#endif /* MAREY_IK_INTERNAL_H */
