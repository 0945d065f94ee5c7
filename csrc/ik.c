/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * ik.c -- the IK solvers (see ik.h for the API).
 *
 * One iteration of the Jacobian methods (pinv, dls, sdls, transpose):
 *   1. FK of the current pose, error E: per goal weight * (target - effector) (3 rows) and, with
 *      use_rotation, orient_weight * rotvec(q_target * q_tip^-1) (3 rows, armature space; the
 *      Jacobian's orientation rows are angular velocities in the same space, so E ~ J h).
 *   2. Jacobian J of the active DOFs, rows weighted like E, column j scaled by w_j = 1 - stiffness
 *      (Blender's ik_stiffness): we solve for h' in J W h' = E and move by h = W h', so a stiff
 *      DOF both counts less in the least-norm solution and moves less (Blender's SetDoFWeight).
 *   3. Step h' by the method, plus the secondary task (pinv/dls/sdls):
 *      h' += (J+ J - I) C, C = prefer_weight * (Theta - Theta_pref). J (J+ J - I) = J - J = 0,
 *      so it moves in the null space only (first order).
 *   4. Joint limits (the seed's rule, as Blender's IK_QJacobianSolver::UpdateAngles): apply,
 *      project every active bone into its limits; a DOF that had to be clamped is locked at the
 *      clamped value delta_c: its column is removed from J, E <- E - J_c delta_c, and J+ and h are
 *      recomputed; repeat until nothing new is clamped (at most n_active rounds).
 *   5. Clamp |h| per iteration (uniform scale: MR_IK_MAX_STEP rad for rotations), then backtrack
 *      (halve) while the weighted error |E|^2 grows (opts.line_search).
 *   The step aims at a slightly modified error (clamp_error): a target beyond its chain's reach
 *   is pulled onto the reach sphere around the chain root (so the closest reachable pose is an
 *   exact solution and Newton converges to it); sdls also clamps |e| (Buss & Kim). pinv and dls
 *   use a trust region: when their step exceeds max_step, the damped step that just fits is taken
 *   instead of a uniformly shrunk one (Levenberg-Marquardt; near a singular pose the shrunk
 *   Newton step would spend itself on the near-singular direction and stall). A step that fits
 *   is the plain J+ E (pinv) or the adaptively damped one (dls).
 *   Cost: pinv takes its step without an SVD whenever it can (pinv_cholesky): Cholesky of the
 *   m x m J J^t (m = 3 or 6 rows per goal, the short side), accepted only after an a-posteriori
 *   residual check that keeps near-singular Jacobians on the SVD path; its trust-region search is
 *   a safeguarded secant on log lambda over Cholesky factors of J J^t + lambda^2 I (~4 trials).
 *   The SVD (dls, sdls, and pinv's fallback) is warm-started from the previous iteration's U
 *   within an attempt (mr_lin_svd_warm), reset at each attempt so a solve never depends on
 *   earlier ones. Nothing is allocated after mr_ik_create.
 *   Stop when every goal is within tol (position) and tol_orient (orientation), at max_iter, or
 *   when the error stops decreasing (a local minimum: unreachable targets end here) -- after at
 *   most MR_IK_KICKS small random kicks (MR_IK_KICK) that get an exactly singular pose moving
 *   again (a straight chain with its target on its line: J^t E = 0, every step is zero).
 *
 * DLS damping rule (Levenberg-Marquardt with a Nakamura-Hanafusa singularity term):
 *   lambda^2 = (mu * s_0)^2 + max(0, (eps s_0)^2 - s_min^2), eps = MR_IK_DLS_SING_EPS,
 *   with s_0 the largest singular value (damping is relative: scale-free) and s_min the smallest.
 *   The singularity term is added only when the step damped by mu alone exceeds max_step: it
 *   exists to bound the joint motion near a singular pose, and a step that already fits has
 *   nothing to bound -- kept there, it would hold the damping at ~eps s_0 as the error vanishes
 *   and turn the final convergence at a near-singular target linear with a rate near 1 (on the
 *   iiwa benchmark 0.8 % of the poses then ended 1e-5..7e-5 short after every restart).
 *   mu starts at opts.lambda; mu /= 2 after a step that decreased the error (down to
 *   MR_IK_DLS_MU_MIN), mu *= 10 and the step is retried when even the backtracked step increased it
 *   (up to MR_IK_DLS_MU_MAX, then the solve stops as stalled).
 *
 * SDLS (Buss & Kim 2005, "Selectively damped least squares for inverse kinematics"): for every
 * singular triple (s_i, u_i, v_i) with s_i > 0: alpha_i = u_i . E; N_i = sum over 3-row blocks of
 * |u_i block|; M_i = sum_j |v_ji| rho_j / s_i with rho_j = sum over blocks of |J block, column j|;
 * gamma_i = gamma_max min(1, N_i / M_i); phi_i = (alpha_i / s_i) v_i clamped (max-abs) to gamma_i;
 * h = sum phi_i clamped (max-abs) to gamma_max. Each 3-row block (a goal's position or its
 * orientation) counts as one end effector.
 *
 * Transpose: h = alpha J^t E with alpha = <E, J J^t E> / |J J^t E|^2, the minimiser of
 * |E - alpha J J^t E|^2 (the exact line search of the linearisation).
 *
 * CCD: sweeps over the active DOFs from tip to root (descending bone index). A rotational DOF is a
 * hinge about its armature-space axis w through its bone's head o; for the point pairs (p_k, t_k)
 * of the goals it moves (the effector and target; with use_rotation also the three points
 * p + L x_tip,k and t + L x_target,k, L the chain's length, weighted by orient_weight) it turns by
 * the exact 1-D optimum theta = atan2(sum c b.(w x a), sum c (a.b - (w.a)(w.b))), a = p - o,
 * b = t - o, c the squared weight: it maximises sum c b.R(theta)a, clamped to max_step (the optimum
 * can be a half turn: no jumps). No secondary task for ccd and transpose. Prismatic and stretch DOFs take
 * the linear least-squares step along their Jacobian column. After each DOF the bone is projected
 * into its limits; locked axes are not DOFs; stiffness scales the turn by (1 - stiffness).
 *
 * Poles (Blender's IK_QJacobianSolver::ConstrainPoleVector, reproduced from its description):
 * before each attempt, with o the chain root's head, p the effector, g the target, P the pole:
 * dir = (p - o)/|p - o|, up = x_root cos(pole_angle) + z_root sin(pole_angle) (the root bone's own
 * X and Z axes in armature space); the look-at frame of (dir, up) is turned into the look-at frame
 * of ((g - o)/|g - o|, (P - o)/|P - o|) by a rotation about o applied to the root bone's basis.
 * So the chain points at the goal and the root's X axis (turned by pole_angle about the root->tip
 * line) lies in the plane of the goal and the pole, towards the pole. After the solve a second turn,
 * about the root->tip line only (the tip does not move), makes that condition exact (Blender's
 * comment on ConstrainPoleVector says it is meant to be called after solving too); it is skipped
 * for goals with use_rotation, whose orientation it would undo. Blender disables poles in a
 * tree with two or more position tasks; we honour a pole when its goal's chain shares no bone
 * with another goal's chain.
 *
 * Influence: the target is blended from where the effector is in the pose the solve starts from
 * (solve) or in the frame's base pose (solve_frames): position lerped, orientation slerped.
 */
/* clock_gettime and CLOCK_MONOTONIC are POSIX, not C11: ask for them before any header. */
#if !defined(_WIN32) && !defined(_POSIX_C_SOURCE)
#define _POSIX_C_SOURCE 199309L
#endif
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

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
    double *col_lim;        /* per-iteration step bounds (column_limits), made for col_lim_for */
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
};

static uint64_t splitmix64(uint64_t *state)
{
    uint64_t z = (*state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

static double rng_uniform(uint64_t *state, double lo, double hi)
{
    double u = (double)(splitmix64(state) >> 11) * (1.0 / 9007199254740992.0);
    return lo + (hi - lo) * u;
}

/* Seconds on a monotonic clock (time caps and the per-frame times of solve_frames): a wall clock
 * may jump (NTP, the user) in the middle of a solve. C11 has only TIME_UTC, so it is the fallback
 * where POSIX's CLOCK_MONOTONIC is missing. */
static double now_seconds(void)
{
    struct timespec ts;
#if defined(CLOCK_MONOTONIC)
    if (clock_gettime(CLOCK_MONOTONIC, &ts) == 0)
        return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
#endif
    timespec_get(&ts, TIME_UTC);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double clampd(double x, double lo, double hi)
{
    return x < lo ? lo : (x > hi ? hi : x);
}

/* ---------------------------------------------------------------------------------------------
 * defaults, names
 * ------------------------------------------------------------------------------------------- */

mr_ik_goal mr_ik_goal_default(void)
{
    mr_ik_goal g;
    memset(&g, 0, sizeof g);
    g.bone = 0;
    g.use_tail = 1;
    g.chain_count = 0;
    g.weight = 1.0;
    g.use_rotation = 0;
    g.orient_weight = 1.0;
    g.use_pole = 0;
    g.pole_angle = 0.0;
    g.use_stretch = 1;
    g.influence = 1.0;
    return g;
}

mr_ik_opts mr_ik_opts_default(void)
{
    mr_ik_opts o;
    memset(&o, 0, sizeof o);
    o.method = MR_IK_SDLS;
    o.tol = 1e-5; /* TRAC-IK's tolerance; 1e-5 of a metre-sized rig is far below a pixel */
    o.tol_orient = 0.0;
    o.max_iter = 100;
    o.max_step = MR_IK_MAX_STEP;
    o.prefer = MR_IK_PREFER_NONE;
    o.prefer_pose = NULL;
    o.prefer_weight = 0.1;
    o.lambda = MR_IK_DLS_LAMBDA0;
    o.gamma_max = MR_PI / 4.0;
    o.line_search = 1;
    o.restarts = 0;
    o.seed = 0;
    o.time_cap = 0.0;
    return o;
}

static const char *const method_names[MR_IK_METHOD_COUNT] = {"pinv", "dls", "sdls", "transpose",
                                                             "ccd"};

const char *mr_ik_method_name(int method)
{
    return (method >= 0 && method < MR_IK_METHOD_COUNT) ? method_names[method] : NULL;
}

int mr_ik_method_from_name(const char *name)
{
    if (!name)
        return -1;
    for (int i = 0; i < MR_IK_METHOD_COUNT; i++)
        if (strcmp(name, method_names[i]) == 0)
            return i;
    return -1;
}

/* ---------------------------------------------------------------------------------------------
 * create / destroy
 * ------------------------------------------------------------------------------------------- */

void mr_ik_destroy(mr_ik *ik)
{
    if (!ik)
        return;
    void *ptrs[] = {ik->goals, ik->eff_bone, ik->eff_local, ik->orient, ik->chain_root,
                    ik->pole_ok, ik->goal_len, ik->goal_reach, ik->goal_slides, ik->moves, ik->cols, ik->col_bone, ik->col_kind,
                    ik->col_axis, ik->col_w, ik->col_lim, ik->row_w, ik->act_bone, ik->bone_active,
                    ik->stretch_child, ik->mats, ik->mats_t, ik->pose_w, ik->pose_t,
                    ik->pose_best, ik->pose_start, ik->pose_prev, ik->pose_pref, ik->pose_frame, ik->pose_pref_pole, ik->tgt, ik->E,
                    ik->E_t, ik->E_adj, ik->J, ik->Jl, ik->U, ik->S, ik->V, ik->svd_work, ik->h,
                    ik->hs, ik->C, ik->dlock, ik->tmp, ik->chol, ik->locked, ik->gerr, ik->gerr_t, ik->pose_kick, ik->gerr_kick, ik->gerr_best};
    for (size_t i = 0; i < sizeof ptrs / sizeof ptrs[0]; i++)
        free(ptrs[i]);
    free(ik);
}

static void *xcalloc(size_t n, size_t size, int *fail)
{
    void *p = calloc(n ? n : 1, size);
    if (!p)
        *fail = 1;
    return p;
}

mr_status mr_ik_create(const mr_skel *s, size_t n_goals, const mr_ik_goal *goals, mr_ik **out,
                       size_t *bad_goal)
{
    if (bad_goal)
        *bad_goal = (size_t)-1;
    if (!s || !goals || !out || n_goals == 0)
        return MR_ERR_ARG;
    size_t n = mr_skel_bone_count(s), nd = mr_skel_dof_count(s);
    const mr_dof *dofs = mr_skel_dofs(s);
    /* validate goals */
    for (size_t g = 0; g < n_goals; g++) {
        const mr_ik_goal *q = &goals[g];
        int bad = q->bone < 0 || (size_t)q->bone >= n || q->chain_count < 0 ||
                  !isfinite(q->weight) || !(q->weight > 0.0) || !isfinite(q->orient_weight) ||
                  q->orient_weight < 0.0 || !isfinite(q->pole_angle) ||
                  !(q->influence >= 0.0 && q->influence <= 1.0) ||
                  (q->use_point && !(isfinite(q->point[0]) && isfinite(q->point[1]) && isfinite(q->point[2])));
        if (bad) {
            if (bad_goal)
                *bad_goal = g;
            return MR_ERR_ARG;
        }
    }
    int fail = 0;
    mr_ik *ik = xcalloc(1, sizeof *ik, &fail);
    if (fail)
        return MR_ERR_NOMEM;
    ik->s = s;
    ik->n = n;
    ik->G = n_goals;
    ik->goals = xcalloc(n_goals, sizeof *ik->goals, &fail);
    ik->eff_bone = xcalloc(n_goals, sizeof(size_t), &fail);
    ik->eff_local = xcalloc(n_goals * 3, sizeof(double), &fail);
    ik->orient = xcalloc(n_goals, 1, &fail);
    ik->chain_root = xcalloc(n_goals, sizeof(int), &fail);
    ik->pole_ok = xcalloc(n_goals, 1, &fail);
    ik->goal_len = xcalloc(n_goals, sizeof(double), &fail);
    ik->goal_reach = xcalloc(n_goals, sizeof(double), &fail);
    ik->goal_slides = xcalloc(n_goals, 1, &fail);
    ik->moves = xcalloc(n_goals * n, 1, &fail);
    ik->bone_active = xcalloc(n, 1, &fail);
    ik->stretch_child = xcalloc(n, 1, &fail);
    unsigned char *in_chain = xcalloc(n_goals * n, 1, &fail);
    unsigned char *want_dof = xcalloc(nd, 1, &fail);
    if (fail) {
        free(in_chain);
        free(want_dof);
        mr_ik_destroy(ik);
        return MR_ERR_NOMEM;
    }
    memcpy(ik->goals, goals, n_goals * sizeof *goals);
    mr_status st = MR_OK;
    size_t m = 0;
    for (size_t g = 0; g < n_goals && !st; g++) {
        const mr_ik_goal *q = &goals[g];
        int b = q->bone;
        ik->eff_bone[g] = (size_t)b;
        ik->eff_local[3 * g + 0] = 0.0;
        ik->eff_local[3 * g + 1] = q->use_tail ? mr_skel_length(s, (size_t)b) : 0.0;
        ik->eff_local[3 * g + 2] = 0.0;
        if (q->use_point)
            memcpy(ik->eff_local + 3 * g, q->point, sizeof q->point);
        int tail_like = q->use_tail || q->use_point;
        /* an orientation goal of weight 0 has no rows (and no say in convergence) */
        ik->orient[g] = (q->use_rotation && q->orient_weight > 0.0) ? 1 : 0;
        m += ik->orient[g] ? 6 : 3;
        /* the effector point moves with its bone (tail) or with its parent (head) */
        int first = tail_like ? b : mr_skel_parent(s, (size_t)b);
        for (int a = first; a >= 0; a = mr_skel_parent(s, (size_t)a))
            ik->moves[g * n + (size_t)a] = 1;
        /* chain: chain_count bones from `first` up; 0 or too long = up to the root (clamped,
         * like Blender) */
        int count = 0, root = -1;
        double len = 0.0;
        size_t free_dofs = 0;
        for (int a = first; a >= 0; a = mr_skel_parent(s, (size_t)a)) {
            if (q->chain_count > 0 && count >= q->chain_count)
                break;
            in_chain[g * n + (size_t)a] = 1;
            root = a;
            count++;
            len += mr_skel_length(s, (size_t)a);
            size_t f0 = mr_skel_bone_first_dof(s, (size_t)a), fc = mr_skel_bone_dof_count(s, (size_t)a);
            for (size_t d = f0; d < f0 + fc; d++) {
                if (dofs[d].kind == MR_DOF_STRETCH && !q->use_stretch)
                    continue;
                want_dof[d] = 1;
                free_dofs++;
                if (dofs[d].kind == MR_DOF_STRETCH || dofs[d].kind == MR_JOINT_PRISMATIC)
                    ik->goal_slides[g] = 1;
            }
        }
        ik->chain_root[g] = root;
        ik->goal_len[g] = len;
        if (count == 0 || free_dofs == 0) {
            if (bad_goal)
                *bad_goal = g;
            st = MR_ERR_ZERO;
        }
    }
    if (!st) {
        /* poles: honoured when the chain shares no bone with another goal's chain */
        for (size_t g = 0; g < n_goals; g++) {
            if (!goals[g].use_pole)
                continue;
            int alone = 1;
            for (size_t h2 = 0; h2 < n_goals && alone; h2++)
                if (h2 != g)
                    for (size_t b = 0; b < n; b++)
                        if (in_chain[g * n + b] && in_chain[h2 * n + b]) {
                            alone = 0;
                            break;
                        }
            ik->pole_ok[g] = (unsigned char)alone;
            ik->any_pole |= alone;
        }
        for (size_t g = 0; g < n_goals; g++)
            if (goals[g].influence < 1.0)
                ik->any_influence = 1;
        size_t nA = 0;
        for (size_t d = 0; d < nd; d++)
            nA += want_dof[d];
        ik->nA = nA;
        ik->m = m;
        ik->cols = xcalloc(nA, sizeof(size_t), &fail);
        ik->col_bone = xcalloc(nA, sizeof(int), &fail);
        ik->col_kind = xcalloc(nA, sizeof(int), &fail);
        ik->col_axis = xcalloc(nA, sizeof(int), &fail);
        ik->col_w = xcalloc(nA, sizeof(double), &fail);
        ik->col_lim = xcalloc(nA, sizeof(double), &fail);
        ik->col_lim_for = NAN; /* never equal: the first use fills col_lim */
        ik->row_w = xcalloc(m, sizeof(double), &fail);
        ik->act_bone = xcalloc(n, sizeof(size_t), &fail);
        size_t k = m < nA ? m : nA;
        ik->mats = xcalloc(n * 16, sizeof(double), &fail);
        ik->mats_t = xcalloc(n * 16, sizeof(double), &fail);
        ik->pose_w = xcalloc(n * MR_POSE_STRIDE, sizeof(double), &fail);
        ik->pose_t = xcalloc(n * MR_POSE_STRIDE, sizeof(double), &fail);
        ik->pose_best = xcalloc(n * MR_POSE_STRIDE, sizeof(double), &fail);
        ik->pose_start = xcalloc(n * MR_POSE_STRIDE, sizeof(double), &fail);
        ik->pose_prev = xcalloc(n * MR_POSE_STRIDE, sizeof(double), &fail);
        ik->pose_pref = xcalloc(n * MR_POSE_STRIDE, sizeof(double), &fail);
        ik->pose_frame = xcalloc(n * MR_POSE_STRIDE, sizeof(double), &fail);
        ik->pose_pref_pole = xcalloc(n * MR_POSE_STRIDE, sizeof(double), &fail);
        ik->tgt = xcalloc(n_goals * MR_IK_TARGET_STRIDE, sizeof(double), &fail);
        ik->E = xcalloc(m, sizeof(double), &fail);
        ik->E_t = xcalloc(m, sizeof(double), &fail);
        ik->E_adj = xcalloc(m, sizeof(double), &fail);
        ik->J = xcalloc(m * nA, sizeof(double), &fail);
        ik->Jl = xcalloc(m * nA, sizeof(double), &fail);
        ik->U = xcalloc(m * k, sizeof(double), &fail);
        ik->S = xcalloc(k, sizeof(double), &fail);
        ik->V = xcalloc(nA * k, sizeof(double), &fail);
        ik->svd_work = xcalloc(mr_lin_svd_work_size(m, nA), sizeof(double), &fail);
        ik->h = xcalloc(nA, sizeof(double), &fail);
        ik->hs = xcalloc(nA, sizeof(double), &fail);
        ik->C = xcalloc(nA, sizeof(double), &fail);
        ik->dlock = xcalloc(nA, sizeof(double), &fail);
        ik->tmp = xcalloc(nA > m ? nA : m, sizeof(double), &fail);
        ik->chol = xcalloc(4 * m * m + 2 * m, sizeof(double), &fail);
        ik->locked = xcalloc(nA, 1, &fail);
        ik->gerr = xcalloc(n_goals * 2, sizeof(double), &fail);
        ik->gerr_t = xcalloc(n_goals * 2, sizeof(double), &fail);
        ik->pose_kick = xcalloc(n * MR_POSE_STRIDE, sizeof(double), &fail);
        ik->gerr_kick = xcalloc(n_goals * 2, sizeof(double), &fail);
        ik->gerr_best = xcalloc(n_goals * 2, sizeof(double), &fail);
        if (fail) {
            st = MR_ERR_NOMEM;
        } else {
            size_t c = 0;
            for (size_t d = 0; d < nd; d++) {
                if (!want_dof[d])
                    continue;
                ik->cols[c] = d;
                ik->col_bone[c] = dofs[d].bone;
                ik->col_kind[c] = dofs[d].kind;
                ik->col_axis[c] = dofs[d].axis;
                ik->col_w[c] = 1.0 - dofs[d].stiffness;
                if (!ik->bone_active[dofs[d].bone]) {
                    ik->bone_active[dofs[d].bone] = 1;
                    ik->act_bone[ik->n_act_bone++] = (size_t)dofs[d].bone;
                    ik->reach += mr_skel_length(s, (size_t)dofs[d].bone);
                }
                c++;
            }
            for (size_t d = 0; d < nd; d++) {
                if (!want_dof[d] || dofs[d].kind != MR_DOF_STRETCH)
                    continue;
                for (size_t b = 0; b < n; b++)
                    if (mr_skel_parent(s, b) == dofs[d].bone && !ik->bone_active[b])
                        ik->stretch_child[b] = 1;
            }
            /* a chain whose root's head can move (an active DOF above it, e.g. a leg under a
             * solved spine) has no fixed reach sphere: no target projection (clamp_error) */
            for (size_t g = 0; g < n_goals; g++)
                for (int a = mr_skel_parent(s, (size_t)ik->chain_root[g]); a >= 0;
                     a = mr_skel_parent(s, (size_t)a))
                    if (ik->bone_active[a])
                        ik->goal_slides[g] = 1;
            size_t r = 0;
            for (size_t g = 0; g < n_goals; g++) {
                for (int i = 0; i < 3; i++)
                    ik->row_w[r++] = goals[g].weight;
                if (ik->orient[g])
                    for (int i = 0; i < 3; i++)
                        ik->row_w[r++] = goals[g].orient_weight;
            }
        }
    }
    free(in_chain);
    free(want_dof);
    if (st) {
        mr_ik_destroy(ik);
        return st;
    }
    *out = ik;
    return MR_OK;
}

size_t mr_ik_goal_count(const mr_ik *ik) { return ik ? ik->G : 0; }
size_t mr_ik_active_dof_count(const mr_ik *ik) { return ik ? ik->nA : 0; }
const size_t *mr_ik_active_dofs(const mr_ik *ik) { return ik ? ik->cols : NULL; }
int mr_ik_chain_root(const mr_ik *ik, size_t g) { return (ik && g < ik->G) ? ik->chain_root[g] : -1; }

mr_status mr_ik_check_targets(const mr_ik *ik, const double *targets, size_t *bad_goal)
{
    if (bad_goal)
        *bad_goal = (size_t)-1;
    if (!ik || !targets)
        return MR_ERR_ARG;
    for (size_t g = 0; g < ik->G; g++) {
        const double *t = targets + g * MR_IK_TARGET_STRIDE;
        for (int i = 0; i < MR_IK_TARGET_STRIDE; i++)
            if (!isfinite(t[i])) {
                if (bad_goal)
                    *bad_goal = g;
                return MR_ERR_NONFINITE;
            }
        if (ik->orient[g]) {
            double nq = sqrt(t[3] * t[3] + t[4] * t[4] + t[5] * t[5] + t[6] * t[6]);
            if (fabs(nq - 1.0) > MR_UNIT_EPS) {
                if (bad_goal)
                    *bad_goal = g;
                return MR_ERR_NOT_UNIT;
            }
        }
    }
    return MR_OK;
}

/* ---------------------------------------------------------------------------------------------
 * error, Jacobian
 * ------------------------------------------------------------------------------------------- */

/* FK of pose into mats, error vector E (weighted), per-goal errors; returns |E|^2. */
static double error_from_mats(const mr_ik *ik, const double *mats, double *E, double *gerr);

static double eval_error(const mr_ik *ik, const double *pose, double *mats, double *E, double *gerr)
{
    mr_skel_fk_unchecked(ik->s, pose, mats);
    return error_from_mats(ik, mats, E, gerr);
}

/* eval_error with mats already the FK of the pose */
static double error_from_mats(const mr_ik *ik, const double *mats, double *E, double *gerr)
{
    size_t r = 0;
    double e2 = 0.0;
    for (size_t g = 0; g < ik->G; g++) {
        const double *t = ik->tgt + g * MR_IK_TARGET_STRIDE;
        double p[3];
        mr_skel_point(mats, ik->eff_bone[g], ik->eff_local + 3 * g, p);
        double d[3] = {t[0] - p[0], t[1] - p[1], t[2] - p[2]};
        double w = ik->goals[g].weight;
        gerr[2 * g] = sqrt(mr_vec3_dot(d, d));
        for (int i = 0; i < 3; i++) {
            E[r] = w * d[i];
            e2 += E[r] * E[r];
            r++;
        }
        gerr[2 * g + 1] = 0.0;
        if (ik->orient[g]) {
            double qt[4], qc[4], qe[4], v[3];
            mr_mat4_to_quat_unchecked(mats + 16 * ik->eff_bone[g], qt);
            mr_quat_conjugate(qt, qc);
            mr_quat_mul(t + 3, qc, qe);
            mr_quat_to_rotvec_unchecked(qe, v);
            double ow = ik->goals[g].orient_weight;
            gerr[2 * g + 1] = sqrt(mr_vec3_dot(v, v));
            for (int i = 0; i < 3; i++) {
                E[r] = ow * v[i];
                e2 += E[r] * E[r];
                r++;
            }
        }
    }
    return e2;
}

static void max_errors(const mr_ik *ik, const double *gerr, double *pe, double *oe)
{
    double a = 0.0, b = 0.0;
    for (size_t g = 0; g < ik->G; g++) {
        if (gerr[2 * g] > a)
            a = gerr[2 * g];
        if (gerr[2 * g + 1] > b)
            b = gerr[2 * g + 1];
    }
    *pe = a, *oe = b;
}

static int converged(const mr_ik *ik, const double *gerr, double tol, double tol_o)
{
    for (size_t g = 0; g < ik->G; g++)
        if (!(gerr[2 * g] <= tol) || !(gerr[2 * g + 1] <= tol_o))
            return 0;
    return 1;
}

/* weighted Jacobian J (rows by row_w, columns by col_w) at pose/mats */
static void weighted_jacobian(const mr_ik *ik, const double *pose, const double *mats, double *J)
{
    mr_skel_jacobian(ik->s, pose, mats, ik->G, ik->eff_bone, ik->eff_local, ik->orient, ik->nA,
                     ik->cols, J);
    for (size_t r = 0; r < ik->m; r++)
        for (size_t c = 0; c < ik->nA; c++)
            J[ik->nA * r + c] *= ik->row_w[r] * ik->col_w[c];
}

/* ---------------------------------------------------------------------------------------------
 * joint values and limits
 * ------------------------------------------------------------------------------------------- */

/* twist angle about unit axis a of q (w >= 0 representative): 2 atan2(q.a, w), in (-pi, pi] */
static double twist_angle(const double q[4], const double a[3])
{
    double w = q[0], p = q[1] * a[0] + q[2] * a[1] + q[3] * a[2];
    if (w < 0.0)
        w = -w, p = -p;
    return 2.0 * atan2(p, w);
}

static void axis_q(const double a[3], double ang, double q[4])
{
    double s = sin(0.5 * ang);
    q[0] = cos(0.5 * ang), q[1] = a[0] * s, q[2] = a[1] * s, q[3] = a[2] * s;
}

/* Project a bone's basis (10 doubles) into its joint's limits. Returns the bit mask of the local
 * DOF axes that were clamped (spherical: bit i = local axis i; revolute/prismatic: bit 0). */
static unsigned clamp_bone(const mr_joint_def *j, double *bp)
{
    unsigned mask = 0;
    double *q = bp + 3;
    if (j->kind == MR_JOINT_SPHERICAL) {
        if (!(j->use_limit[0] || j->use_limit[1] || j->use_limit[2]))
            return 0;
        mr_quat_normalize_unchecked(q, q);
        if (j->limit_model == MR_LIMIT_BOX) {
            /* per-axis box on the components of the basis rotation vector log(q) */
            double v[3];
            mr_quat_to_rotvec_unchecked(q, v);
            for (int i = 0; i < 3; i++)
                if (j->use_limit[i]) {
                    double c = clampd(v[i], j->limit_min[i], j->limit_max[i]);
                    if (c != v[i]) {
                        v[i] = c;
                        mask |= 1u << i;
                    }
                }
            if (mask)
                mr_rotvec_to_quat_unchecked(v, q);
            return mask;
        }
        /* Blender's model: q = swing * twist, twist about local Y; swing (sx, 0, sz) = sin(half
         * angle) * axis, limited by sin(limit/2) per axis, an ellipse when X and Z both are. */
        const double Y[3] = {0.0, 1.0, 0.0};
        double tau = twist_angle(q, Y), tq[4], tc[4], sw[4];
        axis_q(Y, tau, tq);
        mr_quat_conjugate(tq, tc);
        mr_quat_mul(q, tc, sw);
        if (sw[0] < 0.0)
            sw[0] = -sw[0], sw[1] = -sw[1], sw[2] = -sw[2], sw[3] = -sw[3];
        double sx = sw[1], sz = sw[3];
        if (j->use_limit[1]) {
            double c = clampd(tau, clampd(j->limit_min[1], -MR_PI, MR_PI),
                              clampd(j->limit_max[1], -MR_PI, MR_PI));
            if (c != tau) {
                tau = c;
                mask |= 2u;
            }
        }
        double xlo = sin(0.5 * clampd(j->limit_min[0], -MR_PI, MR_PI));
        double xhi = sin(0.5 * clampd(j->limit_max[0], -MR_PI, MR_PI));
        double zlo = sin(0.5 * clampd(j->limit_min[2], -MR_PI, MR_PI));
        double zhi = sin(0.5 * clampd(j->limit_max[2], -MR_PI, MR_PI));
        int swing_clamped = 0;
        if (j->use_limit[0] && j->use_limit[2]) {
            double xl = sx >= 0.0 ? xhi : -xlo, zl = sz >= 0.0 ? zhi : -zlo;
            if (xl <= MR_IK_ELLIPSE_EPS || zl <= MR_IK_ELLIPSE_EPS) {
                double cx = clampd(sx, xlo, xhi), cz = clampd(sz, zlo, zhi);
                swing_clamped = cx != sx || cz != sz;
                sx = cx, sz = cz;
            } else {
                double r2 = (sx / xl) * (sx / xl) + (sz / zl) * (sz / zl);
                if (r2 > 1.0) {
                    double f = 1.0 / sqrt(r2); /* radial projection onto the ellipse */
                    sx *= f, sz *= f;
                    swing_clamped = 1;
                }
            }
        } else if (j->use_limit[0]) {
            double cx = clampd(sx, xlo, xhi);
            swing_clamped = cx != sx;
            sx = cx;
        } else if (j->use_limit[2]) {
            double cz = clampd(sz, zlo, zhi);
            swing_clamped = cz != sz;
            sz = cz;
        }
        if (swing_clamped)
            mask |= 5u;
        if (mask) {
            double s2 = sx * sx + sz * sz;
            double s[4] = {sqrt(s2 < 1.0 ? 1.0 - s2 : 0.0), sx, 0.0, sz};
            if (!swing_clamped)
                memcpy(s, sw, sizeof s); /* keep the exact swing (its tiny y part included) */
            axis_q(Y, tau, tq);
            mr_quat_mul(s, tq, q);
            mr_quat_normalize_unchecked(q, q);
        }
        return mask;
    }
    if (j->kind == MR_JOINT_REVOLUTE) {
        if (!j->use_limit[0])
            return 0;
        mr_quat_normalize_unchecked(q, q);
        double tau = twist_angle(q, j->axis);
        double c = clampd(tau, j->limit_min[0], j->limit_max[0]);
        if (c == tau)
            return 0;
        double tq[4], tc[4], sw[4];
        axis_q(j->axis, tau, tq);
        mr_quat_conjugate(tq, tc);
        mr_quat_mul(q, tc, sw);
        axis_q(j->axis, c, tq);
        mr_quat_mul(sw, tq, q);
        mr_quat_normalize_unchecked(q, q);
        return 1;
    }
    if (j->kind == MR_JOINT_PRISMATIC) {
        if (!j->use_limit[0])
            return 0;
        double v = mr_vec3_dot(bp, j->axis);
        double c = clampd(v, j->limit_min[0], j->limit_max[0]);
        if (c == v)
            return 0;
        for (int i = 0; i < 3; i++)
            bp[i] += j->axis[i] * (c - v);
        return 1;
    }
    return 0;
}

static unsigned clamp_active(const mr_ik *ik, double *pose)
{
    unsigned any = 0;
    for (size_t i = 0; i < ik->n_act_bone; i++) {
        size_t b = ik->act_bone[i];
        any |= clamp_bone(mr_skel_joint(ik->s, b), pose + b * MR_POSE_STRIDE);
    }
    return any;
}

/* The coordinate of active column c that moves pose a to pose b (what apply_step(delta) would
 * need): spherical: component of rotvec(qa^-1 qb); revolute: twist of qa^-1 qb about the axis;
 * prismatic: (loc_b - loc_a) . axis; stretch: scale_b.y / scale_a.y - 1. */
static double dof_diff(const mr_ik *ik, size_t c, const double *a, const double *b)
{
    int bone = ik->col_bone[c];
    const double *pa = a + (size_t)bone * MR_POSE_STRIDE, *pb = b + (size_t)bone * MR_POSE_STRIDE;
    const mr_joint_def *j = mr_skel_joint(ik->s, (size_t)bone);
    switch (ik->col_kind[c]) {
    case MR_JOINT_SPHERICAL: {
        double qc[4], qd[4], v[3];
        mr_quat_conjugate(pa + 3, qc);
        mr_quat_mul(qc, pb + 3, qd);
        mr_quat_to_rotvec_unchecked(qd, v);
        return v[ik->col_axis[c]];
    }
    case MR_JOINT_REVOLUTE: {
        double qc[4], qd[4];
        mr_quat_conjugate(pa + 3, qc);
        mr_quat_mul(qc, pb + 3, qd);
        return twist_angle(qd, j->axis);
    }
    case MR_JOINT_PRISMATIC: {
        double d[3] = {pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]};
        return mr_vec3_dot(d, j->axis);
    }
    case MR_DOF_STRETCH:
        return pa[8] != 0.0 ? pb[8] / pa[8] - 1.0 : 0.0;
    default:
        return 0.0;
    }
}

/* Each column's per-iteration bound for max_step: max_step rad for rotations, max_step x reach
 * for prismatic DOFs, MR_IK_MAX_STRETCH_STEP for stretch; cached in col_lim for the max_step it
 * was made for (steps test it several times per iteration). */
static const double *column_limits(mr_ik *ik, double max_step)
{
    if (ik->col_lim_for != max_step) {
        for (size_t c = 0; c < ik->nA; c++) {
            double lim = max_step;
            if (ik->col_kind[c] == MR_JOINT_PRISMATIC)
                lim = max_step * (ik->reach > 0.0 ? ik->reach : 1.0);
            else if (ik->col_kind[c] == MR_DOF_STRETCH)
                lim = MR_IK_MAX_STRETCH_STEP;
            ik->col_lim[c] = lim;
        }
        ik->col_lim_for = max_step;
    }
    return ik->col_lim;
}

/* max over columns of |hs_c| / (its per-iteration bound): the step fits when <= 1 */
static double step_ratio(mr_ik *ik, const double *hs, double max_step)
{
    const double *lim = column_limits(ik, max_step);
    double f = 0.0;
    for (size_t c = 0; c < ik->nA; c++)
        f = fmax(f, fabs(hs[c]) / lim[c]);
    return f;
}

/* Uniform scale factor <= 1 that keeps the real step hs within the per-iteration bounds. */
static double step_scale(mr_ik *ik, const double *hs, double max_step)
{
    const double *lim = column_limits(ik, max_step);
    double f = 1.0;
    for (size_t c = 0; c < ik->nA; c++) {
        double a = fabs(hs[c]);
        if (a * f > lim[c])
            f = lim[c] / a;
    }
    return f;
}

/* ---------------------------------------------------------------------------------------------
 * poles
 * ------------------------------------------------------------------------------------------- */

static void lookat_rows(const double dir[3], const double up[3], double m[9])
{
    double x[3];
    mr_vec3_cross(dir, up, x);
    mr_vec3_normalize_min(x, MR_IK_DIR_EPS * MR_IK_DIR_EPS, x);
    double y[3];
    mr_vec3_cross(x, dir, y);
    m[0] = x[0], m[1] = x[1], m[2] = x[2];
    m[3] = y[0], m[4] = y[1], m[5] = y[2];
    m[6] = -dir[0], m[7] = -dir[1], m[8] = -dir[2];
}

/* pre == 1: before solving (turn the chain towards the goal and the pole, as Blender); pre == 0:
 * after solving, turn only about the root->tip line (the tip stays where it is) so the pole
 * condition holds exactly; skipped for goals with use_rotation (it would undo the orientation). */
static void apply_poles(mr_ik *ik, double *pose, int pre)
{
    if (!ik->any_pole)
        return;
    for (size_t g = 0; g < ik->G; g++) {
        if (!ik->pole_ok[g] || (!pre && ik->orient[g]))
            continue;
        mr_skel_fk_unchecked(ik->s, pose, ik->mats);
        size_t r = (size_t)ik->chain_root[g];
        const double *M = ik->mats + 16 * r;
        const double *t = ik->tgt + g * MR_IK_TARGET_STRIDE;
        double o[3] = {M[3], M[7], M[11]}, p[3], rot[9];
        mr_skel_point(ik->mats, ik->eff_bone[g], ik->eff_local + 3 * g, p);
        mr_mat4_rotation(M, rot);
        double a = ik->goals[g].pole_angle, ca = cos(a), sa = sin(a);
        double dir[3] = {p[0] - o[0], p[1] - o[1], p[2] - o[2]};
        double up[3] = {rot[0] * ca + rot[2] * sa, rot[3] * ca + rot[5] * sa, rot[6] * ca + rot[8] * sa};
        double pdir[3] = {t[0] - o[0], t[1] - o[1], t[2] - o[2]};
        if (!pre)
            memcpy(pdir, dir, sizeof pdir);
        double pup[3] = {t[7] - o[0], t[8] - o[1], t[9] - o[2]};
        const double tiny = MR_IK_DIR_EPS * MR_IK_DIR_EPS;
        if (mr_vec3_normalize_min(dir, tiny, dir) == 0.0 || mr_vec3_normalize_min(pdir, tiny, pdir) == 0.0 ||
            mr_vec3_normalize_min(pup, tiny, pup) == 0.0)
            continue; /* no direction: the constraint is undefined, leave the pose */
        double cu[3], cp[3];
        mr_vec3_cross(dir, up, cu);
        mr_vec3_cross(pdir, pup, cp);
        /* |dir x up|^2 < 1e-12: up within 1e-6 rad of the line */
        if (mr_vec3_dot(cu, cu) < MR_IK_DIR_EPS || mr_vec3_dot(cp, cp) < MR_IK_DIR_EPS)
            continue; /* up (or the pole) along the root->tip line: no plane to turn into */
        double A[9], B[9], R[9];
        lookat_rows(dir, up, A);
        lookat_rows(pdir, pup, B);
        /* R = B^t A maps A's rows onto B's: R dir = pdir and R (A's up) = B's up */
        for (int i = 0; i < 3; i++)
            for (int k = 0; k < 3; k++)
                R[3 * i + k] = B[i] * A[k] + B[3 + i] * A[3 + k] + B[6 + i] * A[6 + k];
        double qR[4], qM[4], qMc[4], tmp[4], tmp2[4];
        mr_mat3_to_quat_unchecked(R, qR);
        mr_mat3_to_quat_unchecked(rot, qM);
        mr_quat_conjugate(qM, qMc);
        /* pose rotation qM = qA qb -> qR qM: qb' = qb qM^-1 qR qM */
        double *qb = pose + r * MR_POSE_STRIDE + 3;
        mr_quat_mul(qMc, qR, tmp);
        mr_quat_mul(tmp, qM, tmp2);
        mr_quat_mul(qb, tmp2, tmp);
        mr_quat_normalize_unchecked(tmp, tmp);
        memcpy(qb, tmp, sizeof tmp);
    }
}

/* ---------------------------------------------------------------------------------------------
 * steps
 * ------------------------------------------------------------------------------------------- */

/* h (n) = sum_i S_i / (S_i^2 + lambda^2) alpha_i V_i: mr_lin_damped_apply with the projections
 * alpha_i = u_i . e already made (the trust-region search tries many lambdas on one SVD). */
static void damped_from_alpha(size_t n, size_t k, const double *S, const double *V,
                              const double *alpha, double lambda, double *h)
{
    double f[64]; /* k <= m = 3 or 6 rows per goal; larger k takes the slow path below */
    double l2 = lambda * lambda;
    if (k <= sizeof f / sizeof f[0]) {
        for (size_t i = 0; i < k; i++) {
            double den = S[i] * S[i] + l2;
            f[i] = den > 0.0 ? S[i] / den * alpha[i] : 0.0;
        }
        for (size_t c = 0; c < n; c++) {
            const double *v = V + k * c;
            double x = 0.0;
            for (size_t i = 0; i < k; i++)
                x += v[i] * f[i];
            h[c] = x;
        }
        return;
    }
    for (size_t c = 0; c < n; c++)
        h[c] = 0.0;
    for (size_t i = 0; i < k; i++) {
        double den = S[i] * S[i] + l2;
        if (!(den > 0.0))
            continue;
        double fi = S[i] / den * alpha[i];
        for (size_t c = 0; c < n; c++)
            h[c] += V[k * c + i] * fi;
    }
}

/* the smallest per-iteration bound step_scale applies to an active column */
static double min_step_limit(mr_ik *ik, double max_step)
{
    const double *lim = column_limits(ik, max_step);
    double m = INFINITY;
    for (size_t c = 0; c < ik->nA; c++)
        m = fmin(m, lim[c]);
    return m;
}

/* h = J^t (G + lambda^2 I)^-1 e through a Cholesky factor of G + lambda^2 I into Ld (G's lower
 * triangle is read); returns step_ratio of h, or -1 if the factorization failed. */
static double damped_cholesky(mr_ik *ik, const double *Jl, const double *G, double *Ld, double l2,
                              const double *e, double max_step, double *y, double *h)
{
    size_t m = ik->m, nA = ik->nA;
    double *Gd = ik->chol + 3 * m * m + 2 * m;
    for (size_t i = 0; i < m; i++)
        for (size_t j = 0; j <= i; j++)
            Gd[m * i + j] = G[m * i + j] + (i == j ? l2 : 0.0);
    if (mr_lin_cholesky(m, Gd, Ld) != MR_OK)
        return -1.0;
    mr_lin_cholesky_solve(m, Ld, e, y);
    mr_lin_matvec_t(m, nA, Jl, y, h);
    return step_ratio(ik, h, max_step);
}

/* The pinv step without an SVD, when J (m x nA, m <= nA) has full row rank and is far from
 * singular: h = J^t (J J^t)^-1 e (the minimum-norm solution of J h = e, i.e. J+ e), plus the
 * null-space term (J+ J - I) C = J^t (J J^t)^-1 (J C) - C. A 6 x 7 Jacobian costs ~400 flops this
 * way against ~20k instructions for its Jacobi SVD. When the step does not fit max_step, the
 * trust-region step of the SVD path is found the same way on the Cholesky factors of
 * G + lambda^2 I (the same damped least-squares step, h(lambda) = J^t (J J^t + lambda^2 I)^-1 e):
 * the smallest lambda at which it fits, to MR_IK_TR_REL (see compute_step). Returns 0 with h set,
 * or -1 when the caller must take the SVD path: J J^t not positive definite or the residual check
 * (MR_IK_CHOL_RESID) failed. */
static int pinv_cholesky(mr_ik *ik, const double *Jl, const double *e, double max_step,
                         const double *C, double *h)
{
    size_t m = ik->m, nA = ik->nA;
    double *G = ik->chol, *L = G + m * m, *Ld = L + m * m, *y = Ld + m * m, *r = y + m;
    double tr = 0.0;
    for (size_t i = 0; i < m; i++) {
        const double *ji = Jl + nA * i;
        for (size_t j = 0; j <= i; j++) {
            const double *jj = Jl + nA * j;
            double acc = 0.0;
            for (size_t c = 0; c < nA; c++)
                acc += ji[c] * jj[c];
            G[m * i + j] = acc;
        }
        tr += G[m * i + i];
    }
    if (mr_lin_cholesky(m, G, L) != MR_OK)
        return -1;
    mr_lin_cholesky_solve(m, L, e, y);
    mr_lin_matvec_t(m, nA, Jl, y, h);
    mr_lin_matvec(m, nA, Jl, h, r);
    double emax = 0.0, rmax = 0.0, e2 = 0.0;
    for (size_t i = 0; i < m; i++) {
        emax = fmax(emax, fabs(e[i]));
        rmax = fmax(rmax, fabs(r[i] - e[i]));
        e2 += e[i] * e[i];
    }
    if (rmax > MR_IK_CHOL_RESID * emax)
        return -1;
    double ratio = step_ratio(ik, h, max_step);
    if (ratio > 1.0 && tr > 0.0) {
        /* The smallest lambda whose step fits: step_ratio(h(lambda)) = 1, found on
         * u = log lambda by the secant method, safeguarded by a bracket, on g(u) = log ratio
         * (g falls from log ratio_0 > 0 to below 0, with slope in [-2, 0]; |h| ~ lambda^-2 once
         * lambda exceeds the singular values that carry the step, so g is close to linear in u
         * there and the secant converges in a few trials, each a 6 x 6 Cholesky; bisection
         * would need ~12).
         * Bracket: lo = 1e-12 s_0 (s_0 <= sqrt(tr G) <= sqrt(m) s_0), where the step is the
         * undamped one that does not fit; hi, where it surely fits: every s / (s^2 + lambda^2)
         * <= 1 / (2 lambda), so |h(lambda)|_inf <= |h|_2 <= |e|_2 / (2 lambda), within the
         * smallest per-DOF bound once lambda >= |e|_2 / (2 min_limit). Stop when the step fits
         * and is within MR_IK_TR_REL of the bound (the SVD path's bisection stops at lambda
         * within MR_IK_TR_REL, i.e. a step within ~2 MR_IK_TR_REL of it: the same). */
        double ulo = log(sqrt(tr) * MR_IK_TR_LAMBDA_LO);
        double uhi = log(fmax(sqrt(e2) / (2.0 * min_step_limit(ik, max_step)), exp(ulo)));
        double f = damped_cholesky(ik, Jl, G, Ld, exp(2.0 * uhi), e, max_step, y, h);
        if (f < 0.0)
            return -1;
        double ghi = log(fmax(f, 1e-300));
        double *trial = ik->hs; /* nA, free until the caller fills it from h */
        /* the secant's last two points; the first trial is where the lambda^-2 asymptote
         * through hi reaches ratio 1 (the true ratio lies below that asymptote, so the trial
         * fits and tightens hi) */
        double ua = uhi, ga = ghi, u = uhi + 0.5 * ghi;
        for (int it = 0; it < MR_IK_TR_BISECT && ghi < log(1.0 - MR_IK_TR_REL) &&
                         uhi - ulo > MR_IK_TR_REL;
             it++) {
            if (!(u > ulo && u < uhi))
                u = 0.5 * (ulo + uhi); /* the secant left the bracket: bisect */
            f = damped_cholesky(ik, Jl, G, Ld, exp(2.0 * u), e, max_step, y, trial);
            if (f < 0.0)
                return -1;
            double g = log(fmax(f, 1e-300));
            if (g <= 0.0) { /* fits: the new hi, keep its step */
                uhi = u, ghi = g;
                memcpy(h, trial, sizeof(double) * nA);
            } else {
                ulo = u;
            }
            double un = g != ga ? u - g * (u - ua) / (g - ga) : 0.5 * (ulo + uhi);
            ua = u, ga = g, u = un;
        }
    }
    if (C) {
        /* t = J^t G^-1 (J C), the row-space part of C; checked like the primary step (with
         * e = 0, as in mr_ik_null_space_term, that check was vacuous): J t must give back J C */
        double *jc = r, *t = ik->hs; /* hs: free until the caller fills it from h */
        mr_lin_matvec(m, nA, Jl, C, jc);
        mr_lin_cholesky_solve(m, L, jc, y);
        mr_lin_matvec_t(m, nA, Jl, y, t);
        double cmax = 0.0, dmax = 0.0;
        for (size_t i = 0; i < m; i++) {
            const double *ji = Jl + nA * i;
            double v = 0.0;
            for (size_t c = 0; c < nA; c++)
                v += ji[c] * t[c];
            cmax = fmax(cmax, fabs(jc[i]));
            dmax = fmax(dmax, fabs(v - jc[i]));
        }
        if (dmax > MR_IK_CHOL_RESID * cmax)
            return -1;
        for (size_t c = 0; c < nA; c++)
            h[c] += t[c] - C[c];
    }
    return 0;
}

/* h (nA) from the weighted, lock-reduced Jacobian Jl and error e, by method; adds the null-space
 * term for C (may be NULL). Returns 0, or -1 if the SVD failed. */
static int compute_step(mr_ik *ik, int method, const double *Jl, const double *e, double mu,
                        double gamma_max, double max_step, const double *C, double *h)
{
    size_t m = ik->m, nA = ik->nA, k = m < nA ? m : nA;
    if (method == MR_IK_TRANSPOSE) {
        double *g = ik->tmp; /* m */
        mr_lin_matvec_t(m, nA, Jl, e, h);
        mr_lin_matvec(m, nA, Jl, h, g);
        double num = 0.0, den = 0.0;
        for (size_t i = 0; i < m; i++)
            num += e[i] * g[i], den += g[i] * g[i];
        double alpha = den > 0.0 ? num / den : 0.0;
        for (size_t c = 0; c < nA; c++)
            h[c] *= alpha;
        return 0;
    }
    if (method == MR_IK_PINV && m <= nA && pinv_cholesky(ik, Jl, e, max_step, C, h) == 0)
        return 0;
    mr_status sst = ik->svd_warm ? mr_lin_svd_warm(m, nA, Jl, ik->U, ik->S, ik->V, ik->svd_work)
                                 : mr_lin_svd(m, nA, Jl, ik->U, ik->S, ik->V, ik->svd_work);
    ik->svd_warm = sst == MR_OK;
    if (sst != MR_OK)
        return -1;
    const double *U = ik->U, *S = ik->S, *V = ik->V;
    if (method == MR_IK_PINV || method == MR_IK_DLS) {
        double lambda = 0.0;
        if (method == MR_IK_PINV) {
            mr_lin_pinv_apply(m, nA, k, U, S, V, MR_LIN_RCOND, e, h);
        } else {
            double s0 = S[0], smin = S[k - 1];
            double l2 = (mu * s0) * (mu * s0);
            double eps = MR_IK_DLS_SING_EPS * s0;
            lambda = sqrt(l2);
            mr_lin_damped_apply(m, nA, k, U, S, V, lambda, e, h);
            /* the singular-region term only where it has something to bound (see the rule) */
            if (smin < eps && step_scale(ik, h, max_step) < 1.0) {
                l2 += eps * eps - smin * smin;
                lambda = sqrt(l2);
                mr_lin_damped_apply(m, nA, k, U, S, V, lambda, e, h);
            }
        }
        /* Trust region: a step longer than max_step is replaced by the damped step whose damping
         * makes it just fit (bisection on log lambda), not by the uniformly shrunk one: near a
         * singular pose the latter spends the whole step on the near-singular direction. */
        if (S[0] > 0.0 && step_scale(ik, h, max_step) < 1.0) {
            /* the projections u_i . e once; each trial damping then costs k x nA */
            double *alpha = ik->tmp;
            for (size_t i = 0; i < k; i++) {
                double a = 0.0;
                for (size_t j = 0; j < m; j++)
                    a += U[k * j + i] * e[j];
                alpha[i] = a;
            }
            double lo = lambda > 0.0 ? lambda : S[0] * MR_IK_TR_LAMBDA_LO, hi = S[0] * MR_IK_TR_LAMBDA_HI;
            for (int it = 0; it < MR_IK_TR_BISECT && hi > lo * (1.0 + MR_IK_TR_REL); it++) {
                double mid = sqrt(lo * hi);
                damped_from_alpha(nA, k, S, V, alpha, mid, h);
                if (step_scale(ik, h, max_step) < 1.0)
                    lo = mid;
                else
                    hi = mid;
            }
            damped_from_alpha(nA, k, S, V, alpha, hi, h);
        }
    } else { /* SDLS */
        size_t nb = m / 3;
        for (size_t c = 0; c < nA; c++)
            h[c] = 0.0;
        size_t r = mr_lin_svd_rank(k, S, MR_LIN_RCOND);
        /* rho_j does not depend on the singular triple: once per step */
        double *rho = ik->tmp; /* nA (tmp holds max(nA, m)) */
        for (size_t c = 0; c < nA; c++) {
            double rc = 0.0;
            for (size_t b = 0; b < nb; b++) {
                double j0 = Jl[nA * (3 * b) + c], j1 = Jl[nA * (3 * b + 1) + c],
                       j2 = Jl[nA * (3 * b + 2) + c];
                rc += sqrt(j0 * j0 + j1 * j1 + j2 * j2);
            }
            rho[c] = rc;
        }
        for (size_t i = 0; i < r; i++) {
            double alpha = 0.0, N = 0.0, M = 0.0;
            for (size_t j = 0; j < m; j++)
                alpha += U[k * j + i] * e[j];
            for (size_t b = 0; b < nb; b++) {
                double a0 = U[k * (3 * b) + i], a1 = U[k * (3 * b + 1) + i], a2 = U[k * (3 * b + 2) + i];
                N += sqrt(a0 * a0 + a1 * a1 + a2 * a2);
            }
            for (size_t c = 0; c < nA; c++)
                M += fabs(V[k * c + i]) * rho[c];
            M /= S[i];
            double gamma = gamma_max * (M > N ? N / M : 1.0);
            double f = alpha / S[i], mx = 0.0;
            for (size_t c = 0; c < nA; c++)
                if (fabs(f * V[k * c + i]) > mx)
                    mx = fabs(f * V[k * c + i]);
            if (mx > gamma)
                f *= gamma / mx;
            for (size_t c = 0; c < nA; c++)
                h[c] += f * V[k * c + i];
        }
        double mx = 0.0;
        for (size_t c = 0; c < nA; c++)
            if (fabs(h[c]) > mx)
                mx = fabs(h[c]);
        if (mx > gamma_max)
            for (size_t c = 0; c < nA; c++)
                h[c] *= gamma_max / mx;
    }
    if (C) {
        /* h += (J+ J - I) C, J+ J = V_r V_r^t over the kept singular values */
        size_t r = mr_lin_svd_rank(k, S, MR_LIN_RCOND);
        for (size_t c = 0; c < nA; c++)
            h[c] -= C[c];
        for (size_t i = 0; i < r; i++) {
            double d = 0.0;
            for (size_t c = 0; c < nA; c++)
                d += V[k * c + i] * C[c];
            for (size_t c = 0; c < nA; c++)
                h[c] += V[k * c + i] * d;
        }
    }
    return 0;
}

/* secondary-task vector C = w (Theta - Theta_pref), in the weighted coordinates. A spherical
 * bone's three columns share one rotation vector log(q_pref^-1 q) (dof_diff's), made once. */
static void secondary_vector(const mr_ik *ik, const double *pose, const double *pref, double w,
                             double *C)
{
    int vbone = -1;
    double v[3] = {0.0, 0.0, 0.0};
    for (size_t c = 0; c < ik->nA; c++) {
        if (ik->col_kind[c] != MR_JOINT_SPHERICAL) {
            C[c] = w * dof_diff(ik, c, pref, pose);
            continue;
        }
        int bone = ik->col_bone[c];
        if (bone != vbone) {
            const double *pa = pref + (size_t)bone * MR_POSE_STRIDE + 3;
            const double *pb = pose + (size_t)bone * MR_POSE_STRIDE + 3;
            double qc[4], qd[4];
            mr_quat_conjugate(pa, qc);
            mr_quat_mul(qc, pb, qd);
            mr_quat_to_rotvec_unchecked(qd, v);
            vbone = bone;
        }
        C[c] = w * v[ik->col_axis[c]];
    }
}

/* The error the step aims at (the objective stays the true error):
 * - a target farther from its chain root's head o than the chain can reach (reach_g, the sum of
 *   the rigid head-to-head offsets along the chain and the last one to the effector, measured in
 *   the starting pose; infinite when the chain can stretch or slide) is replaced by the point at
 *   distance reach_g from o towards it (only when o cannot move: no active DOF above the chain
 *   root). The closest reachable pose then becomes an exact
 *   solution of the aimed-at problem (the arm pointing at the target), which Newton-type steps
 *   converge to, instead of over-asking along the near-singular "extend" direction.
 * - sdls only: each goal's position block is clamped to MR_IK_ERR_CLAMP x its chain length
 *   (Buss & Kim's e-clamping, part of their algorithm). */
static void clamp_error(const mr_ik *ik, const double *mats, int method, const double *E, double *Ec)
{
    size_t r = 0;
    for (size_t g = 0; g < ik->G; g++) {
        double w = ik->goals[g].weight;
        double e[3] = {E[r], E[r + 1], E[r + 2]};
        double R = ik->goal_reach[g];
        if (isfinite(R)) {
            const double *M = mats + 16 * (size_t)ik->chain_root[g];
            const double *t = ik->tgt + g * MR_IK_TARGET_STRIDE;
            double d[3] = {t[0] - M[3], t[1] - M[7], t[2] - M[11]};
            double nd = sqrt(mr_vec3_dot(d, d));
            if (nd > R) {
                double p[3];
                mr_skel_point(mats, ik->eff_bone[g], ik->eff_local + 3 * g, p);
                for (int i = 0; i < 3; i++)
                    e[i] = w * (M[4 * i + 3] + d[i] * (R / nd) - p[i]);
            }
        }
        if (method == MR_IK_SDLS) {
            double n2 = mr_vec3_dot(e, e), dmax = MR_IK_ERR_CLAMP * ik->goal_len[g] * w;
            if (n2 > dmax * dmax)
                for (int i = 0; i < 3; i++)
                    e[i] *= dmax / sqrt(n2);
        }
        for (int i = 0; i < 3; i++, r++)
            Ec[r] = e[i];
        if (ik->orient[g])
            for (int i = 0; i < 3; i++, r++)
                Ec[r] = E[r];
    }
}

/* reach_g of every goal (see clamp_error) from mats of the starting pose */
static void compute_reach(mr_ik *ik, const double *mats)
{
    for (size_t g = 0; g < ik->G; g++) {
        if (ik->goal_slides[g]) {
            ik->goal_reach[g] = INFINITY;
            continue;
        }
        double p[3], R = 0.0;
        mr_skel_point(mats, ik->eff_bone[g], ik->eff_local + 3 * g, p);
        int a = (ik->goals[g].use_tail || ik->goals[g].use_point) ? (int)ik->eff_bone[g]
                                                                  : mr_skel_parent(ik->s, ik->eff_bone[g]);
        const double *M = mats + 16 * (size_t)a;
        double d[3] = {p[0] - M[3], p[1] - M[7], p[2] - M[11]};
        R += sqrt(mr_vec3_dot(d, d));
        while (a != ik->chain_root[g]) {
            int pa = mr_skel_parent(ik->s, (size_t)a);
            const double *P = mats + 16 * (size_t)pa;
            M = mats + 16 * (size_t)a;
            double e[3] = {M[3] - P[3], M[7] - P[7], M[11] - P[11]};
            R += sqrt(mr_vec3_dot(e, e));
            a = pa;
        }
        ik->goal_reach[g] = R;
    }
}

typedef struct attempt_out {
    int iterations;
    double e2;
} attempt_out;

/* The time cap also ends a running attempt; the clock is read every MR_IK_CLOCK_EVERY
 * iterations (a clock read costs about one FK of a short chain). */
#define MR_IK_CLOCK_EVERY 16
static int out_of_time(const mr_ik *ik, int it)
{
    return ik->deadline > 0.0 && it > 0 && it % MR_IK_CLOCK_EVERY == 0 && now_seconds() > ik->deadline;
}

/* A stalled attempt (see MR_IK_KICK): remember the pose if it is the best stalled one, perturb
 * pose_w, re-evaluate. Returns 1 when it kicked (iterate on), 0 when the kicks are used up. */
static int kick(mr_ik *ik, const mr_ik_opts *o, int *kicks, double *kick_e2, double *e2)
{
    if (*kicks >= MR_IK_KICKS)
        return 0;
    size_t n10 = ik->n * MR_POSE_STRIDE;
    if (*e2 < *kick_e2) {
        *kick_e2 = *e2;
        memcpy(ik->pose_kick, ik->pose_w, sizeof(double) * n10);
        memcpy(ik->gerr_kick, ik->gerr, sizeof(double) * 2 * ik->G);
    }
    (*kicks)++;
    for (size_t c = 0; c < ik->nA; c++) {
        double scale = ik->col_kind[c] == MR_JOINT_PRISMATIC ? (ik->reach > 0.0 ? ik->reach : 1.0) : 1.0;
        ik->hs[c] = rng_uniform(&ik->rng, -MR_IK_KICK, MR_IK_KICK) * scale;
    }
    mr_skel_apply_step(ik->s, ik->pose_w, ik->nA, ik->cols, ik->hs);
    clamp_active(ik, ik->pose_w);
    *e2 = eval_error(ik, ik->pose_w, ik->mats, ik->E, ik->gerr);
    (void)o;
    return 1;
}

/* One Jacobian-method attempt from ik->pose_w; result left in pose_w, errors in gerr. */
static void attempt_jacobian(mr_ik *ik, const mr_ik_opts *o, const double *pref, double tol_o,
                             attempt_out *ao)
{
    size_t n10 = ik->n * MR_POSE_STRIDE, m = ik->m, nA = ik->nA;
    double *pose = ik->pose_w;
    double e2 = ik->mats_valid ? error_from_mats(ik, ik->mats, ik->E, ik->gerr)
                               : eval_error(ik, pose, ik->mats, ik->E, ik->gerr);
    double mu = o->lambda;
    ik->svd_warm = 0;
    int it = 0, stall = 0, raw = 0; /* raw: aim at the true error (after a failed modified step) */
    int kicks = 0;
    double kick_e2 = INFINITY;
    for (; it < o->max_iter; it++) {
        if (converged(ik, ik->gerr, o->tol, tol_o) || out_of_time(ik, it))
            break;
        weighted_jacobian(ik, pose, ik->mats, ik->J);
        double *C = NULL;
        if (pref && o->method != MR_IK_TRANSPOSE) {
            secondary_vector(ik, pose, pref, o->prefer_weight, ik->C);
            C = ik->C;
        }
        memset(ik->locked, 0, nA);
        int fail = 0;
        for (size_t round = 0; round <= nA; round++) {
            memcpy(ik->Jl, ik->J, sizeof(double) * m * nA);
            if (raw)
                memcpy(ik->E_adj, ik->E, sizeof(double) * m);
            else
                clamp_error(ik, ik->mats, o->method, ik->E, ik->E_adj);
            for (size_t c = 0; c < nA; c++) {
                if (!ik->locked[c])
                    continue;
                /* locked at delta (real units): E -= J_c delta / w_c, column removed */
                double d = ik->col_w[c] > 0.0 ? ik->dlock[c] / ik->col_w[c] : 0.0;
                for (size_t r = 0; r < m; r++) {
                    ik->E_adj[r] -= ik->J[nA * r + c] * d;
                    ik->Jl[nA * r + c] = 0.0;
                }
                if (C)
                    C[c] = 0.0;
            }
            if (compute_step(ik, o->method, ik->Jl, ik->E_adj, mu, o->gamma_max, o->max_step, C, ik->h)) {
                fail = 1;
                break;
            }
            for (size_t c = 0; c < nA; c++)
                ik->hs[c] = ik->locked[c] ? ik->dlock[c] : ik->col_w[c] * ik->h[c];
            double f = step_scale(ik, ik->hs, o->max_step);
            for (size_t c = 0; c < nA; c++)
                ik->hs[c] *= f;
            memcpy(ik->pose_t, pose, sizeof(double) * n10);
            mr_skel_apply_step(ik->s, ik->pose_t, nA, ik->cols, ik->hs);
            /* limits: lock every newly clamped DOF at its clamped value */
            int newly = 0;
            for (size_t c = 0; c < nA;) {
                size_t b = (size_t)ik->col_bone[c];
                size_t c1 = c;
                while (c1 < nA && (size_t)ik->col_bone[c1] == b)
                    c1++;
                unsigned mask = clamp_bone(mr_skel_joint(ik->s, b), ik->pose_t + b * MR_POSE_STRIDE);
                if (mask) {
                    for (size_t cc = c; cc < c1; cc++) {
                        int kind = ik->col_kind[cc];
                        unsigned bit = kind == MR_JOINT_SPHERICAL ? (1u << ik->col_axis[cc])
                                       : kind == MR_DOF_STRETCH  ? 0u
                                                                 : 1u;
                        if ((mask & bit) && !ik->locked[cc]) {
                            ik->locked[cc] = 1;
                            ik->dlock[cc] = dof_diff(ik, cc, pose, ik->pose_t);
                            newly = 1;
                        }
                    }
                }
                c = c1;
            }
            if (!newly)
                break;
        }
        if (fail)
            break;
        double e2t = eval_error(ik, ik->pose_t, ik->mats_t, ik->E_t, ik->gerr_t);
        double f = 1.0;
        for (int ls = 0; o->line_search && !(e2t < e2) && ls < MR_IK_LINE_SEARCH_MAX; ls++) {
            f *= 0.5;
            for (size_t c = 0; c < nA; c++)
                ik->tmp[c] = ik->hs[c] * f;
            memcpy(ik->pose_t, pose, sizeof(double) * n10);
            mr_skel_apply_step(ik->s, ik->pose_t, nA, ik->cols, ik->tmp);
            clamp_active(ik, ik->pose_t);
            e2t = eval_error(ik, ik->pose_t, ik->mats_t, ik->E_t, ik->gerr_t);
        }
        if (e2t < e2 || !o->line_search) {
            stall = (e2 - e2t) <= MR_IK_STALL_REL * e2 ? stall + 1 : 0;
            /* accept: swap the trial buffers in */
            double *sw;
            sw = ik->pose_w, ik->pose_w = ik->pose_t, ik->pose_t = sw;
            sw = ik->mats, ik->mats = ik->mats_t, ik->mats_t = sw;
            sw = ik->E, ik->E = ik->E_t, ik->E_t = sw;
            sw = ik->gerr, ik->gerr = ik->gerr_t, ik->gerr_t = sw;
            pose = ik->pose_w;
            e2 = e2t;
            if (o->method == MR_IK_DLS && mu * 0.5 >= MR_IK_DLS_MU_MIN)
                mu *= 0.5;
            raw = 0;
            if (stall >= MR_IK_STALL_COUNT) {
                if (kick(ik, o, &kicks, &kick_e2, &e2)) {
                    stall = 0, mu = o->lambda;
                    continue;
                }
                it++;
                break;
            }
        } else if (!raw) {
            /* the modified error (clamp_error) is not the objective: its step can fail where the
             * true error's would not; retry this iteration aiming at the true error */
            raw = 1;
            it--;
        } else if (o->method == MR_IK_DLS && mu * 10.0 <= MR_IK_DLS_MU_MAX) {
            mu *= 10.0; /* retry this iteration's step more damped */
        } else {
            if (kick(ik, o, &kicks, &kick_e2, &e2)) {
                stall = 0, mu = o->lambda, raw = 0;
                continue;
            }
            it++;
            break; /* no descent along the step: a local minimum */
        }
    }
    if (kicks > 0 && kick_e2 < e2) { /* the kicks found nothing better: keep the stalled pose */
        memcpy(ik->pose_w, ik->pose_kick, sizeof(double) * n10);
        memcpy(ik->gerr, ik->gerr_kick, sizeof(double) * 2 * ik->G);
        e2 = kick_e2;
    }
    ao->iterations = it;
    ao->e2 = e2;
}

/* CCD: pairs accumulation for a hinge about w through o */
static void ccd_pair(const double o[3], const double w[3], const double p[3], const double t[3],
                     double c, double *Sn, double *Cs)
{
    double a[3] = {p[0] - o[0], p[1] - o[1], p[2] - o[2]};
    double b[3] = {t[0] - o[0], t[1] - o[1], t[2] - o[2]};
    double wa[3];
    mr_vec3_cross(w, a, wa);
    *Sn += c * mr_vec3_dot(b, wa);
    *Cs += c * (mr_vec3_dot(a, b) - mr_vec3_dot(w, a) * mr_vec3_dot(w, b));
}

static void attempt_ccd(mr_ik *ik, const mr_ik_opts *o, double tol_o, attempt_out *ao)
{
    double *pose = ik->pose_w;
    double e2 = eval_error(ik, pose, ik->mats, ik->E, ik->gerr);
    int it = 0, stall = 0, kicks = 0;
    double kick_e2 = INFINITY;
    double *col = ik->tmp; /* one Jacobian column (m) */
    for (; it < o->max_iter; it++) {
        if (converged(ik, ik->gerr, o->tol, tol_o) || out_of_time(ik, it))
            break;
        for (size_t ci = ik->nA; ci-- > 0;) {
            size_t b = (size_t)ik->col_bone[ci];
            int kind = ik->col_kind[ci];
            mr_skel_fk_unchecked(ik->s, pose, ik->mats);
            double d = 0.0;
            if (kind == MR_JOINT_SPHERICAL || kind == MR_JOINT_REVOLUTE) {
                const double *M = ik->mats + 16 * b;
                double rot[9], w[3], o3[3] = {M[3], M[7], M[11]};
                mr_mat4_rotation(M, rot);
                if (kind == MR_JOINT_SPHERICAL) {
                    int a = ik->col_axis[ci];
                    w[0] = rot[a], w[1] = rot[3 + a], w[2] = rot[6 + a];
                } else {
                    const double *ax = mr_skel_joint(ik->s, b)->axis;
                    for (int i = 0; i < 3; i++)
                        w[i] = rot[3 * i] * ax[0] + rot[3 * i + 1] * ax[1] + rot[3 * i + 2] * ax[2];
                }
                mr_vec3_normalize_min(w, MR_IK_DIR_EPS * MR_IK_DIR_EPS, w);
                double Sn = 0.0, Cs = 0.0;
                for (size_t g = 0; g < ik->G; g++) {
                    if (!ik->moves[g * ik->n + b])
                        continue;
                    const double *t = ik->tgt + g * MR_IK_TARGET_STRIDE;
                    double p[3], wg = ik->goals[g].weight;
                    mr_skel_point(ik->mats, ik->eff_bone[g], ik->eff_local + 3 * g, p);
                    ccd_pair(o3, w, p, t, wg * wg, &Sn, &Cs);
                    if (ik->orient[g]) {
                        double re[9], rt[9], L = ik->goal_len[g], ow = ik->goals[g].orient_weight;
                        mr_mat4_rotation(ik->mats + 16 * ik->eff_bone[g], re);
                        double qt[4] = {t[3], t[4], t[5], t[6]};
                        mr_quat_normalize_unchecked(qt, qt);
                        /* target frame columns from its quaternion */
                        double ww = qt[0], x = qt[1], y = qt[2], z = qt[3];
                        rt[0] = 1 - 2 * (y * y + z * z), rt[1] = 2 * (x * y - ww * z), rt[2] = 2 * (x * z + ww * y);
                        rt[3] = 2 * (x * y + ww * z), rt[4] = 1 - 2 * (x * x + z * z), rt[5] = 2 * (y * z - ww * x);
                        rt[6] = 2 * (x * z - ww * y), rt[7] = 2 * (y * z + ww * x), rt[8] = 1 - 2 * (x * x + y * y);
                        for (int k = 0; k < 3; k++) {
                            double pk[3] = {p[0] + L * re[k], p[1] + L * re[3 + k], p[2] + L * re[6 + k]};
                            double tk[3] = {t[0] + L * rt[k], t[1] + L * rt[3 + k], t[2] + L * rt[6 + k]};
                            ccd_pair(o3, w, pk, tk, ow * ow, &Sn, &Cs);
                        }
                    }
                }
                if (Sn == 0.0 && Cs == 0.0)
                    continue;
                /* the exact optimum can be a half turn: clamp like every other method's step */
                d = clampd(atan2(Sn, Cs), -o->max_step, o->max_step) * ik->col_w[ci];
            } else {
                /* prismatic / stretch: linear least squares along the column */
                mr_skel_jacobian(ik->s, pose, ik->mats, ik->G, ik->eff_bone, ik->eff_local,
                                 ik->orient, 1, &ik->cols[ci], col);
                eval_error(ik, pose, ik->mats, ik->E, ik->gerr);
                double num = 0.0, den = 0.0;
                for (size_t r = 0; r < ik->m; r++) {
                    double jr = col[r] * ik->row_w[r];
                    num += jr * ik->E[r];
                    den += jr * jr;
                }
                if (!(den > 0.0))
                    continue;
                d = num / den * ik->col_w[ci];
                double lim = kind == MR_DOF_STRETCH ? MR_IK_MAX_STRETCH_STEP
                                                    : o->max_step * (ik->reach > 0 ? ik->reach : 1.0);
                d = clampd(d, -lim, lim);
            }
            mr_skel_apply_step(ik->s, pose, 1, &ik->cols[ci], &d);
            clamp_bone(mr_skel_joint(ik->s, b), pose + b * MR_POSE_STRIDE);
        }
        double e2n = eval_error(ik, pose, ik->mats, ik->E, ik->gerr);
        stall = (e2 - e2n) <= MR_IK_STALL_REL * e2 ? stall + 1 : 0;
        e2 = e2n;
        if (stall >= MR_IK_STALL_COUNT && !converged(ik, ik->gerr, o->tol, tol_o)) {
            /* a straight chain with the target on its line gives every hinge a zero turn */
            if (kick(ik, o, &kicks, &kick_e2, &e2)) {
                stall = 0;
                pose = ik->pose_w;
                continue;
            }
            it++;
            break;
        }
    }
    if (kicks > 0 && kick_e2 < e2) {
        memcpy(ik->pose_w, ik->pose_kick, sizeof(double) * ik->n * MR_POSE_STRIDE);
        memcpy(ik->gerr, ik->gerr_kick, sizeof(double) * 2 * ik->G);
        e2 = kick_e2;
    }
    ao->iterations = it;
    ao->e2 = e2;
}

/* random pose of the active bones within their limits (restarts) */
static void randomize_active(mr_ik *ik, double *pose)
{
    for (size_t i = 0; i < ik->n_act_bone; i++) {
        size_t b = ik->act_bone[i];
        const mr_joint_def *j = mr_skel_joint(ik->s, b);
        double *bp = pose + b * MR_POSE_STRIDE;
        if (j->kind == MR_JOINT_SPHERICAL) {
            double v[3];
            for (int a = 0; a < 3; a++) {
                double lo = -MR_PI, hi = MR_PI;
                if (j->use_limit[a])
                    lo = clampd(j->limit_min[a], -MR_PI, MR_PI), hi = clampd(j->limit_max[a], -MR_PI, MR_PI);
                v[a] = j->lock[a] ? 0.0 : rng_uniform(&ik->rng, lo, hi);
            }
            mr_rotvec_to_quat_unchecked(v, bp + 3);
        } else if (j->kind == MR_JOINT_REVOLUTE) {
            double lo = -MR_PI, hi = MR_PI;
            if (j->use_limit[0])
                lo = j->limit_min[0], hi = j->limit_max[0];
            axis_q(j->axis, rng_uniform(&ik->rng, lo, hi), bp + 3);
        } else if (j->kind == MR_JOINT_PRISMATIC && j->use_limit[0]) {
            double v = mr_vec3_dot(bp, j->axis), nv = rng_uniform(&ik->rng, j->limit_min[0], j->limit_max[0]);
            for (int a = 0; a < 3; a++)
                bp[a] += j->axis[a] * (nv - v);
        }
        clamp_bone(j, bp);
    }
}

static mr_status check_opts(const mr_ik *ik, const mr_ik_opts *o)
{
    if (o->method < 0 || o->method >= MR_IK_METHOD_COUNT || !isfinite(o->tol) || !(o->tol > 0.0) ||
        !isfinite(o->tol_orient) || o->max_iter < 0 || !isfinite(o->max_step) ||
        !(o->max_step > 0.0) || o->prefer < MR_IK_PREFER_NONE || o->prefer > MR_IK_PREFER_PREVIOUS ||
        !isfinite(o->prefer_weight) || o->prefer_weight < 0.0 || !isfinite(o->lambda) ||
        !(o->lambda > 0.0) || !isfinite(o->gamma_max) || !(o->gamma_max > 0.0) || o->restarts < 0 ||
        !isfinite(o->time_cap) || o->time_cap < 0.0)
        return MR_ERR_ARG;
    if (o->prefer == MR_IK_PREFER_POSE) {
        if (!o->prefer_pose)
            return MR_ERR_ARG;
        mr_status st = mr_skel_check_pose(ik->s, o->prefer_pose, NULL);
        if (st)
            return st;
    }
    return MR_OK;
}

/* effective targets (influence) from the effector placements in `from` (FK into mats_t) */
static void blend_targets(mr_ik *ik, const double *targets, const double *from)
{
    memcpy(ik->tgt, targets, sizeof(double) * ik->G * MR_IK_TARGET_STRIDE);
    if (!ik->any_influence)
        return;
    mr_skel_fk_unchecked(ik->s, from, ik->mats_t);
    for (size_t g = 0; g < ik->G; g++) {
        double f = ik->goals[g].influence;
        if (f >= 1.0)
            continue;
        double *t = ik->tgt + g * MR_IK_TARGET_STRIDE, p[3], q[4];
        mr_skel_point(ik->mats_t, ik->eff_bone[g], ik->eff_local + 3 * g, p);
        for (int i = 0; i < 3; i++)
            t[i] = p[i] + f * (t[i] - p[i]);
        if (ik->orient[g]) {
            double qt[4] = {t[3], t[4], t[5], t[6]};
            mr_quat_normalize_unchecked(qt, qt);
            mr_mat4_to_quat_unchecked(ik->mats_t + 16 * ik->eff_bone[g], q);
            (void)mr_slerp(q, qt, f, 1, t + 3); /* unit inputs: cannot fail */
        }
    }
}

/* Solve from pose (in/out) with ik->tgt already set; pref the secondary-task pose or NULL. */
static void solve_core(mr_ik *ik, double *pose, const mr_ik_opts *o, const double *pref,
                       mr_ik_result *res)
{
    size_t n10 = ik->n * MR_POSE_STRIDE;
    double tol_o = o->tol_orient > 0.0 ? o->tol_orient : o->tol;
    double t0 = o->time_cap > 0.0 ? now_seconds() : 0.0;
    ik->deadline = o->time_cap > 0.0 ? t0 + o->time_cap : 0.0;
    ik->rng = o->seed;
    memcpy(ik->pose_start, pose, sizeof(double) * n10);
    if (pref && ik->any_pole) {
        /* The pole fixes the chain's swivel about the root->goal line, and the pre-solve pole
         * turn (apply_poles) sets it by turning the chain root. The preferred pose knows nothing
         * of this frame's pole: pulled towards it, the null-space term would undo that turn in
         * the directions the goal leaves free -- the root's twist about its own Y above all,
         * which moves no effector but carries the root's X axis -- and the final pole turn about
         * the root->tip line would then put the chain in another plane (the plane is the pole's
         * answer only for the twist the pre-turn left). So the preferred pose gets the same
         * pre-solve pole turn: the pull keeps what the pole decides and acts on the rest (the
         * bends, the other bones, temporal coherence of a PREVIOUS pose). */
        memcpy(ik->pose_pref_pole, pref, sizeof(double) * n10);
        apply_poles(ik, ik->pose_pref_pole, 1);
        pref = ik->pose_pref_pole;
    }
    mr_skel_fk_unchecked(ik->s, pose, ik->mats);
    compute_reach(ik, ik->mats);
    int total_it = 0, attempts = 0, best_conv = 0;
    double best_e2 = INFINITY;
    for (int r = 0; r <= o->restarts; r++) {
        memcpy(ik->pose_w, ik->pose_start, sizeof(double) * n10);
        if (r > 0)
            randomize_active(ik, ik->pose_w);
        apply_poles(ik, ik->pose_w, 1);
        unsigned clamped = clamp_active(ik, ik->pose_w);
        /* ik->mats still holds the FK of the starting pose (compute_reach's) when this attempt
         * starts from it unchanged: the attempt's first error needs no second FK */
        ik->mats_valid = r == 0 && !ik->any_pole && !clamped;
        attempt_out ao;
        if (o->method == MR_IK_CCD)
            attempt_ccd(ik, o, tol_o, &ao);
        else
            attempt_jacobian(ik, o, pref, tol_o, &ao);
        attempts++;
        total_it += ao.iterations;
        int conv = converged(ik, ik->gerr, o->tol, tol_o);
        if ((conv && !best_conv) || (conv == best_conv && ao.e2 < best_e2) || r == 0) {
            best_conv = conv;
            best_e2 = ao.e2;
            memcpy(ik->pose_best, ik->pose_w, sizeof(double) * n10);
            memcpy(ik->gerr_best, ik->gerr, sizeof(double) * 2 * ik->G);
        }
        if (best_conv)
            break;
        if (o->time_cap > 0.0 && now_seconds() - t0 > o->time_cap)
            break;
    }
    if (ik->any_pole) {
        apply_poles(ik, ik->pose_best, 0);
        clamp_active(ik, ik->pose_best);
        eval_error(ik, ik->pose_best, ik->mats, ik->E, ik->gerr_best);
        best_conv = converged(ik, ik->gerr_best, o->tol, tol_o);
    }
    memcpy(pose, ik->pose_best, sizeof(double) * n10);
    memcpy(ik->gerr, ik->gerr_best, sizeof(double) * 2 * ik->G);
    if (res) {
        res->converged = best_conv;
        res->iterations = total_it;
        res->attempts = attempts;
        max_errors(ik, ik->gerr, &res->pos_err, &res->orient_err);
    }
}

static const double *pref_pose(mr_ik *ik, const mr_ik_opts *o, const double *previous)
{
    switch (o->prefer) {
    case MR_IK_PREFER_REST: {
        double *p = ik->pose_pref;
        for (size_t b = 0; b < ik->n; b++) {
            double *bp = p + b * MR_POSE_STRIDE;
            memset(bp, 0, sizeof(double) * MR_POSE_STRIDE);
            bp[3] = 1.0;
            bp[7] = bp[8] = bp[9] = 1.0;
        }
        return p;
    }
    case MR_IK_PREFER_POSE:
        return o->prefer_pose;
    case MR_IK_PREFER_PREVIOUS:
        return previous;
    default:
        return NULL;
    }
}

mr_status mr_ik_check_opts(const mr_ik *ik, const mr_ik_opts *opts)
{
    if (!ik || !opts)
        return MR_ERR_ARG;
    return check_opts(ik, opts);
}

mr_status mr_ik_solve(mr_ik *ik, const double *targets, double *pose, const mr_ik_opts *opts,
                      mr_ik_result *res, double *goal_err)
{
    if (!ik || !targets || !pose || !opts)
        return MR_ERR_ARG;
    mr_status st = check_opts(ik, opts);
    if (st)
        return st;
    if ((st = mr_ik_check_targets(ik, targets, NULL)))
        return st;
    if ((st = mr_skel_check_pose(ik->s, pose, NULL)))
        return st;
    size_t n10 = ik->n * MR_POSE_STRIDE;
    blend_targets(ik, targets, pose);
    /* PREVIOUS in a single solve: the starting pose (copied: pose is overwritten) */
    memcpy(ik->pose_prev, pose, sizeof(double) * n10);
    const double *pref = pref_pose(ik, opts, ik->pose_prev);
    solve_core(ik, pose, opts, pref, res);
    if (goal_err)
        memcpy(goal_err, ik->gerr, sizeof(double) * 2 * ik->G);
    return MR_OK;
}

mr_status mr_ik_solve_frames(mr_ik *ik, size_t n_frames, const double *targets, size_t n_base,
                             const double *base, double *out_quats, double *out_pose,
                             double *stats, const mr_ik_opts *opts, mr_ik_summary *summary,
                             size_t *bad_frame)
{
    if (bad_frame)
        *bad_frame = (size_t)-1;
    if (!ik || !targets || !base || !out_quats || !opts || n_frames == 0)
        return MR_ERR_ARG;
    if (n_base != 1 && n_base != n_frames)
        return MR_ERR_ARG;
    mr_status st = check_opts(ik, opts);
    if (st)
        return st;
    size_t n = ik->n, n10 = n * MR_POSE_STRIDE, G10 = ik->G * MR_IK_TARGET_STRIDE;
    for (size_t k = 0; k < n_frames; k++) {
        if ((st = mr_ik_check_targets(ik, targets + k * G10, NULL))) {
            if (bad_frame)
                *bad_frame = k;
            return st;
        }
    }
    for (size_t k = 0; k < n_base; k++) {
        if ((st = mr_skel_check_pose(ik->s, base + k * n10, NULL))) {
            if (bad_frame)
                *bad_frame = k;
            return st;
        }
    }
    mr_ik_summary sum;
    memset(&sum, 0, sizeof sum);
    double iter_total = 0.0;
    /* pose_frame is the frame being solved (solve_core copies it into its own buffers);
     * pose_prev the previous frame's solution (warm start and PREVIOUS preference). */
    double *fp = ik->pose_frame;
    for (size_t k = 0; k < n_frames; k++) {
        double t_frame = stats ? now_seconds() : 0.0; /* the clock only when asked (~20 ns) */
        const double *bk = base + (n_base == 1 ? 0 : k * n10);
        memcpy(fp, bk, sizeof(double) * n10);
        if (k > 0) {
            const double *bprev = base + (n_base == 1 ? 0 : (k - 1) * n10);
            /* warm start: the chains from the previous solution */
            for (size_t i = 0; i < ik->n_act_bone; i++) {
                size_t b = ik->act_bone[i];
                memcpy(fp + b * MR_POSE_STRIDE, ik->pose_prev + b * MR_POSE_STRIDE,
                       sizeof(double) * MR_POSE_STRIDE);
            }
            /* children compensating a stretched parent keep that compensation ratio */
            for (size_t b = 0; b < n; b++)
                if (ik->stretch_child[b])
                    for (int a = 7; a < 10; a++) {
                        double den = bprev[b * MR_POSE_STRIDE + a];
                        if (den != 0.0)
                            fp[b * MR_POSE_STRIDE + a] *= ik->pose_prev[b * MR_POSE_STRIDE + a] / den;
                    }
        }
        blend_targets(ik, targets + k * G10, bk);
        const double *pref = NULL;
        if (opts->prefer == MR_IK_PREFER_PREVIOUS)
            pref = k > 0 ? ik->pose_prev : bk;
        else
            pref = pref_pose(ik, opts, NULL);
        mr_ik_result r;
        solve_core(ik, fp, opts, pref, &r);
        /* sign continuity per bone, then remember the solution */
        for (size_t b = 0; b < n; b++) {
            double *q = fp + b * MR_POSE_STRIDE + 3;
            if (k > 0) {
                const double *qp = out_quats + ((k - 1) * n + b) * 4;
                if (q[0] * qp[0] + q[1] * qp[1] + q[2] * qp[2] + q[3] * qp[3] < 0.0)
                    q[0] = -q[0], q[1] = -q[1], q[2] = -q[2], q[3] = -q[3];
            }
            memcpy(out_quats + (k * n + b) * 4, q, sizeof(double) * 4);
        }
        memcpy(ik->pose_prev, fp, sizeof(double) * n10);
        if (out_pose)
            memcpy(out_pose + k * n10, fp, sizeof(double) * n10);
        if (stats) {
            double *sk = stats + k * MR_IK_STATS_STRIDE;
            sk[0] = r.converged, sk[1] = r.iterations, sk[2] = r.pos_err, sk[3] = r.orient_err;
            sk[4] = now_seconds() - t_frame;
        }
        sum.converged += (size_t)r.converged;
        if (r.pos_err > sum.max_pos_err)
            sum.max_pos_err = r.pos_err;
        if (r.orient_err > sum.max_orient_err)
            sum.max_orient_err = r.orient_err;
        iter_total += r.iterations;
    }
    sum.frames = n_frames;
    sum.mean_iterations = iter_total / (double)n_frames;
    if (summary)
        *summary = sum;
    return MR_OK;
}

mr_status mr_ik_null_space_term(mr_ik *ik, const double *targets, const double *pose,
                                const double *pref, double weight, double *h_null)
{
    if (!ik || !targets || !pose || !pref || !h_null || !isfinite(weight))
        return MR_ERR_ARG;
    mr_status st = mr_ik_check_targets(ik, targets, NULL);
    if (st || (st = mr_skel_check_pose(ik->s, pose, NULL)) || (st = mr_skel_check_pose(ik->s, pref, NULL)))
        return st;
    memcpy(ik->tgt, targets, sizeof(double) * ik->G * MR_IK_TARGET_STRIDE);
    eval_error(ik, pose, ik->mats, ik->E, ik->gerr);
    weighted_jacobian(ik, pose, ik->mats, ik->J);
    secondary_vector(ik, pose, pref, weight, ik->C);
    /* the primary part with E = 0 is 0, so the pinv step of a zero error is the term alone */
    memset(ik->E_adj, 0, sizeof(double) * ik->m);
    ik->svd_warm = 0;
    if (compute_step(ik, MR_IK_PINV, ik->J, ik->E_adj, 0.0, 1.0, INFINITY, ik->C, ik->h))
        return MR_ERR_SINGULAR;
    for (size_t c = 0; c < ik->nA; c++)
        h_null[c] = ik->col_w[c] * ik->h[c];
    return MR_OK;
}
