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

#include "ik_internal.h"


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
    o.analytic = 1;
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
    mr_ik_analytic_destroy(ik);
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
    if (!st)
        st = mr_ik_analytic_create(ik, in_chain); /* the closed-form goals (ik_analytic.c) */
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

double mr_ik_eval_error(const mr_ik *ik, const double *pose, double *mats, double *E, double *gerr)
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

int mr_ik_converged(const mr_ik *ik, const double *gerr, double tol, double tol_o)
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


/* The time cap also ends a running attempt; the clock is read every MR_IK_CLOCK_EVERY
 * iterations (a clock read costs about one FK of a short chain). */
#define MR_IK_CLOCK_EVERY 16
int mr_ik_out_of_time(const mr_ik *ik, int it)
{
    return ik->deadline > 0.0 && it > 0 && it % MR_IK_CLOCK_EVERY == 0 && now_seconds() > ik->deadline;
}

/* A stalled attempt (see MR_IK_KICK): remember the pose if it is the best stalled one, perturb
 * pose_w, re-evaluate. Returns 1 when it kicked (iterate on), 0 when the kicks are used up. */
int mr_ik_kick(mr_ik *ik, const mr_ik_opts *o, int *kicks, double *kick_e2, double *e2)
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
    mr_ik_clamp_active(ik, ik->pose_w);
    *e2 = mr_ik_eval_error(ik, ik->pose_w, ik->mats, ik->E, ik->gerr);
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
                               : mr_ik_eval_error(ik, pose, ik->mats, ik->E, ik->gerr);
    double mu = o->lambda;
    ik->svd_warm = 0;
    int it = 0, stall = 0, raw = 0; /* raw: aim at the true error (after a failed modified step) */
    int kicks = 0;
    double kick_e2 = INFINITY;
    for (; it < o->max_iter; it++) {
        if (mr_ik_converged(ik, ik->gerr, o->tol, tol_o) || mr_ik_out_of_time(ik, it))
            break;
        weighted_jacobian(ik, pose, ik->mats, ik->J);
        double *C = NULL;
        if (pref && o->method != MR_IK_TRANSPOSE) {
            mr_ik_secondary_vector(ik, pose, pref, o->prefer_weight, ik->C);
            C = ik->C;
        }
        memset(ik->locked, 0, nA);
        int fail = 0;
        for (size_t round = 0; round <= nA; round++) {
            memcpy(ik->Jl, ik->J, sizeof(double) * m * nA);
            if (raw)
                memcpy(ik->E_adj, ik->E, sizeof(double) * m);
            else
                mr_ik_clamp_error(ik, ik->mats, o->method, ik->E, ik->E_adj);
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
            if (mr_ik_compute_step(ik, o->method, ik->Jl, ik->E_adj, mu, o->gamma_max, o->max_step, C, ik->h)) {
                fail = 1;
                break;
            }
            for (size_t c = 0; c < nA; c++)
                ik->hs[c] = ik->locked[c] ? ik->dlock[c] : ik->col_w[c] * ik->h[c];
            double f = mr_ik_step_scale(ik, ik->hs, o->max_step);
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
                unsigned mask = mr_ik_clamp_bone(mr_skel_joint(ik->s, b), ik->pose_t + b * MR_POSE_STRIDE);
                if (mask) {
                    for (size_t cc = c; cc < c1; cc++) {
                        int kind = ik->col_kind[cc];
                        unsigned bit = kind == MR_JOINT_SPHERICAL ? (1u << ik->col_axis[cc])
                                       : kind == MR_DOF_STRETCH  ? 0u
                                                                 : 1u;
                        if ((mask & bit) && !ik->locked[cc]) {
                            ik->locked[cc] = 1;
                            ik->dlock[cc] = mr_ik_dof_diff(ik, cc, pose, ik->pose_t);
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
        double e2t = mr_ik_eval_error(ik, ik->pose_t, ik->mats_t, ik->E_t, ik->gerr_t);
        double f = 1.0;
        for (int ls = 0; o->line_search && !(e2t < e2) && ls < MR_IK_LINE_SEARCH_MAX; ls++) {
            f *= 0.5;
            for (size_t c = 0; c < nA; c++)
                ik->tmp[c] = ik->hs[c] * f;
            memcpy(ik->pose_t, pose, sizeof(double) * n10);
            mr_skel_apply_step(ik->s, ik->pose_t, nA, ik->cols, ik->tmp);
            mr_ik_clamp_active(ik, ik->pose_t);
            e2t = mr_ik_eval_error(ik, ik->pose_t, ik->mats_t, ik->E_t, ik->gerr_t);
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
                if (mr_ik_kick(ik, o, &kicks, &kick_e2, &e2)) {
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
            if (mr_ik_kick(ik, o, &kicks, &kick_e2, &e2)) {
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
                    lo = mr_clamp(j->limit_min[a], -MR_PI, MR_PI), hi = mr_clamp(j->limit_max[a], -MR_PI, MR_PI);
                v[a] = j->lock[a] ? 0.0 : rng_uniform(&ik->rng, lo, hi);
            }
            mr_rotvec_to_quat_unchecked(v, bp + 3);
        } else if (j->kind == MR_JOINT_REVOLUTE) {
            double lo = -MR_PI, hi = MR_PI;
            if (j->use_limit[0])
                lo = j->limit_min[0], hi = j->limit_max[0];
            mr_ik_axis_q(j->axis, rng_uniform(&ik->rng, lo, hi), bp + 3);
        } else if (j->kind == MR_JOINT_PRISMATIC && j->use_limit[0]) {
            double v = mr_vec3_dot(bp, j->axis), nv = rng_uniform(&ik->rng, j->limit_min[0], j->limit_max[0]);
            for (int a = 0; a < 3; a++)
                bp[a] += j->axis[a] * (nv - v);
        }
        mr_ik_clamp_bone(j, bp);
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
    if (mr_ik_solve_analytic(ik, pose, o, res))
        return; /* the two-bone goals in closed form, the others by the inner workspace */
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
        mr_ik_apply_poles(ik, ik->pose_pref_pole, 1);
        pref = ik->pose_pref_pole;
    }
    mr_skel_fk_unchecked(ik->s, pose, ik->mats);
    mr_ik_compute_reach(ik, ik->mats);
    int total_it = 0, attempts = 0, best_conv = 0;
    double best_e2 = INFINITY;
    for (int r = 0; r <= o->restarts; r++) {
        memcpy(ik->pose_w, ik->pose_start, sizeof(double) * n10);
        if (r > 0)
            randomize_active(ik, ik->pose_w);
        mr_ik_apply_poles(ik, ik->pose_w, 1);
        unsigned clamped = mr_ik_clamp_active(ik, ik->pose_w);
        /* ik->mats still holds the FK of the starting pose (compute_reach's) when this attempt
         * starts from it unchanged: the attempt's first error needs no second FK */
        ik->mats_valid = r == 0 && !ik->any_pole && !clamped;
        attempt_out ao;
        if (o->method == MR_IK_CCD)
            mr_ik_attempt_ccd(ik, o, tol_o, &ao);
        else
            attempt_jacobian(ik, o, pref, tol_o, &ao);
        attempts++;
        total_it += ao.iterations;
        int conv = mr_ik_converged(ik, ik->gerr, o->tol, tol_o);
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
        mr_ik_apply_poles(ik, ik->pose_best, 0);
        mr_ik_clamp_active(ik, ik->pose_best);
        mr_ik_eval_error(ik, ik->pose_best, ik->mats, ik->E, ik->gerr_best);
        best_conv = mr_ik_converged(ik, ik->gerr_best, o->tol, tol_o);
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
        ik->an_base = bk, ik->an_frame = k; /* closed form: starts from the base, Blender's way */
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
    ik->an_base = NULL;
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
    mr_ik_eval_error(ik, pose, ik->mats, ik->E, ik->gerr);
    weighted_jacobian(ik, pose, ik->mats, ik->J);
    mr_ik_secondary_vector(ik, pose, pref, weight, ik->C);
    /* the primary part with E = 0 is 0, so the pinv step of a zero error is the term alone */
    memset(ik->E_adj, 0, sizeof(double) * ik->m);
    ik->svd_warm = 0;
    if (mr_ik_compute_step(ik, MR_IK_PINV, ik->J, ik->E_adj, 0.0, 1.0, INFINITY, ik->C, ik->h))
        return MR_ERR_SINGULAR;
    for (size_t c = 0; c < ik->nA; c++)
        h_null[c] = ik->col_w[c] * ik->h[c];
    return MR_OK;
}
