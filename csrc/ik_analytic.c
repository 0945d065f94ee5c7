/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * ik_analytic.c -- two-bone goals solved in closed form (mr_twobone_solve, ik_twobone.c) inside the
 * IK workspace: which goals qualify (mr_ik_analytic_create), and their solve (mr_ik_solve_analytic,
 * called first thing by ik.c's solve_core; the other goals go to an inner workspace built for them
 * alone).
 *
 * Which goals (issue #9 item 6; Blender's IK on Rigify's limbs):
 *   - a tail goal (use_tail, no use_point) without an orientation target: the closed form places
 *     a point, it has no freedom left for an orientation;
 *   - its chain is exactly two bones, the effector bone b2 and its parent b1, b2's head at b1's
 *     tail (connected, or its rest head there: head_at_tail), inheriting b1's rotation and
 *     (fully) its scale: the closed form's chain;
 *   - b1 a free spherical joint without limits (any stiffness: the answer does not depend on the
 *     DOF weights, see below), b2 a hinge (a revolute joint, or a spherical one with only its X
 *     axis free: what rig.py's set_chain_joints makes of Blender's lock_ik_y + lock_ik_z; limits on
 *     that axis allowed) or free (spherical, nothing locked or limited);
 *   - stretch on both bones or on neither (the closed form stretches both by one factor; Blender's
 *     split between bones of different ik_stretch is its iteration's, RIGIFY_NOTES cause 6);
 *   - the chain shares no bone with another goal's chain (Blender solves such goals as one tree)
 *     and no iteratively solved goal's chain holds an ancestor of it (its start would still move
 *     after it is solved). An analytic chain under another analytic chain is fine: they are solved
 *     parents first, each from the FK of the pose the earlier ones left (Blender's tree order).
 *   Why the DOF weights and the iterative solver's method do not matter: for a hinge whose axis is
 *   normal to the chain's plane, the iteration from the pole's pre-rotated start never leaves the
 *   plane (ik_twobone.c, derivation step 1), and in the plane a reachable target has the two
 *   law-of-cosines solutions only, of which the iteration reaches the one on the start's side.
 *
 * The solve, per analytic goal, per frame:
 *   start  the frame's base pose for the chain bones (solve_frames; Blender's IK has no state
 *          between frames, the warm start is the iterative solver's), and the scale of their
 *          children from it too (the stretch compensation is then applied afresh);
 *   chain  chain space = armature space: root = b1's head, q1/q2 = the bones' armature-space
 *          orientations, lengths from the FK (b1: head to b2's head; b2: rest length x its pose
 *          matrix's Y-column length, the current scale); orientations are the frame (Y along the
 *          bone, the pose matrix's X orthogonalized, Z = X x Y), so that the model's elbow and
 *          tip are the FK's exactly;
 *   pole   the goal's pole and pole_angle (when ik.c honours it: pole_ok); the previous frame's
 *          plane normal for the range case (pole on the root-target line);
 *   hinge  axis = the revolute axis (or X); the closed form limits theta, the change from the start,
 *          so limit_min/max = the joint's limits minus the start's basis angle about the axis (the
 *          limits are on the basis angle from rest, as Blender's and ik_limits.c's);
 *   write  each bone's basis quaternion turns on the right (its own frame) by conj(q) Q, q its
 *          armature orientation before, Q after: M = L basis with L the parent's matrix times
 *          the rest offset, a similarity, so L R(basis dq) = R(q dq) scale = R(Q) scale. Bone 2's
 *          orientation before its own write is q2 turned by bone 1's change. Stretch: the stretch
 *          DOFs of both bones step by stretch - 1 (mr_skel_apply_step: b1 and b2 scale by the
 *          factor, b1's children and b2's children are compensated, as the iterative solver's
 *          stretch DOFs write it; b2's own scale nets to 1 x, its length grows through b1's);
 *   passes Float-stored rigs have rest matrices orthonormal only within ~1e-7, so L is a
 *          similarity only within that and one write lands within ~1e-7 x (the turn) of the
 *          closed form. Solving again from the written pose, without the pole but keeping the
 *          first pass's plane (a closed form of an already nearly solved chain: the turns are
 *          ~1e-7, their write error ~1e-14) converges quadratically:
 *          up to MR_IK_AN_PASSES passes until the FK's elbow and tip are within MR_IK_AN_EXACT
 *          of the closed form's. Beyond MR_IK_AN_ACCEPT after the last pass (an ancestor with
 *          non-uniform scale: L is not a similarity at all) the frame is solved iteratively
 *          instead, every goal, from the pose as it came (return 0 to solve_core).
 * Errors and convergence are those of the final pose for every goal, as for the iterative path.
 */
#include "ik_internal.h"
#include "ik_twobone.h"

/* The closed form needs a finite stretch cap (ik_twobone.h); Blender's IK stretch has none worth
 * the name. 1e6 x the chain is beyond any target a rig is animated to: unbounded in practice. */
#define MR_IK_AN_STRETCH_MAX 1e6
/* Passes of the closed form (see "passes" above): the first lands within ~1e-7 of the chain on a
 * float-stored rig, the second within ~1e-14; the third is a margin. */
#define MR_IK_AN_PASSES 3
/* A pass whose FK elbow and tip are within this fraction of the chain of the closed form's is
 * final: 1e-13 is ~500 ulps of a chain-sized coordinate, the rounding of one FK and one write. */
#define MR_IK_AN_EXACT 1e-13
/* After the last pass, a miss beyond this fraction of the chain means the write cannot express the
 * closed form (a non-similar parent frame): the iterative solver takes the frame. 1e-9 is far
 * below any useful tolerance and far above what the passes leave on a similar frame (~1e-14). */
#define MR_IK_AN_ACCEPT 1e-9
/* An unconnected b2's rest head this close to b1's rest tail (fraction of the chain) counts as at
 * the tail: float32 rest matrices put it ~1e-7 off; 1e-6 is ten times that, and a real offset
 * (a bone placed apart on purpose) is orders of magnitude larger. */
#define MR_IK_AN_HEAD_EPS 1e-6

static int bone_has_stretch(const mr_skel *s, size_t b)
{
    size_t f0 = mr_skel_bone_first_dof(s, b), fc = mr_skel_bone_dof_count(s, b);
    const mr_dof *d = mr_skel_dofs(s);
    for (size_t i = f0; i < f0 + fc; i++)
        if (d[i].kind == MR_DOF_STRETCH)
            return 1 + (int)i; /* the DOF index + 1 */
    return 0;
}

/* b2's head at b1's tail: connected, or not connected but with its rest head there (Blender's IK
 * does not look at use_connect: an unconnected chain bone keeps its head's offset from its parent's
 * tail fixed, and that offset is zero on Rigify's limbs, whose MCH-forearm_ik/MCH-shin_ik are not
 * connected). The rest matrices are float-stored on real rigs: within MR_IK_AN_HEAD_EPS of the
 * chain. A location animated on the unconnected bone moves its head off the tail in a frame: the
 * model then takes root -> b2's head as bone 1 (solve_pass), and a frame it cannot express goes
 * to the iteration (MR_IK_AN_ACCEPT). */
static int head_at_tail(const mr_skel *s, size_t b1, size_t b2)
{
    if (mr_skel_flags(s, b2) & MR_BONE_CONNECTED)
        return 1;
    const double *R1 = mr_skel_rest(s, b1), *R2 = mr_skel_rest(s, b2);
    double l1 = mr_skel_length(s, b1), l2 = mr_skel_length(s, b2);
    double d[3] = {R2[3] - (R1[3] + R1[1] * l1), R2[7] - (R1[7] + R1[5] * l1),
                   R2[11] - (R1[11] + R1[9] * l1)};
    return mr_vec3_norm(d) <= MR_IK_AN_HEAD_EPS * (l1 + l2);
}

/* The middle joint: 1 hinge (axis written), 0 free, -1 neither. */
static int middle_joint(const mr_joint_def *j, double axis[3])
{
    if (j->kind == MR_JOINT_REVOLUTE) {
        memcpy(axis, j->axis, sizeof j->axis); /* unit: mr_skel_set_joint normalized it */
        return 1;
    }
    if (j->kind != MR_JOINT_SPHERICAL)
        return -1;
    if (!j->lock[0] && j->lock[1] && j->lock[2]) {
        axis[0] = 1.0, axis[1] = axis[2] = 0.0;
        return 1;
    }
    if (!j->lock[0] && !j->lock[1] && !j->lock[2] && !j->use_limit[0] && !j->use_limit[1] &&
        !j->use_limit[2])
        return 0;
    return -1;
}

/* The goal's own conditions (not those involving other goals). */
static int goal_local_ok(const mr_ik *ik, size_t g, const unsigned char *in_chain)
{
    const mr_skel *s = ik->s;
    const mr_ik_goal *q = &ik->goals[g];
    if (!q->use_tail || q->use_point || ik->orient[g])
        return 0;
    int b2 = q->bone, b1 = mr_skel_parent(s, (size_t)b2);
    if (b1 < 0)
        return 0;
    size_t count = 0;
    for (size_t b = 0; b < ik->n; b++)
        count += in_chain[g * ik->n + b];
    if (count != 2 || !in_chain[g * ik->n + (size_t)b1] || !in_chain[g * ik->n + (size_t)b2])
        return 0;
    unsigned fl = mr_skel_flags(s, (size_t)b2);
    if (!head_at_tail(s, (size_t)b1, (size_t)b2) || (fl & MR_BONE_NO_INHERIT_ROT) ||
        mr_skel_inherit_scale(s, (size_t)b2) != MR_INHERIT_FULL)
        return 0;
    const mr_joint_def *j1 = mr_skel_joint(s, (size_t)b1);
    if (j1->kind != MR_JOINT_SPHERICAL || j1->lock[0] || j1->lock[1] || j1->lock[2] ||
        j1->use_limit[0] || j1->use_limit[1] || j1->use_limit[2])
        return 0;
    double axis[3];
    if (middle_joint(mr_skel_joint(s, (size_t)b2), axis) < 0)
        return 0;
    int st1 = q->use_stretch && bone_has_stretch(s, (size_t)b1);
    int st2 = q->use_stretch && bone_has_stretch(s, (size_t)b2);
    return st1 == st2;
}

mr_status mr_ik_analytic_create(mr_ik *ik, const unsigned char *in_chain)
{
    size_t G = ik->G, n = ik->n;
    int fail = 0;
    ik->an_goal = calloc(G, 1);
    ik->an_order = calloc(G, sizeof(size_t));
    ik->an_normal = calloc(3 * G, sizeof(double));
    ik->an_prev = calloc(G, 1);
    if (!ik->an_goal || !ik->an_order || !ik->an_normal || !ik->an_prev)
        return MR_ERR_NOMEM;
    for (size_t g = 0; g < G; g++) {
        int ok = goal_local_ok(ik, g, in_chain);
        for (size_t h = 0; h < G && ok; h++)
            if (h != g)
                for (size_t b = 0; b < n; b++)
                    if (in_chain[g * n + b] && in_chain[h * n + b]) {
                        ok = 0;
                        break;
                    }
        ik->an_goal[g] = (unsigned char)ok;
    }
    /* no iterative chain above an analytic one: dropping a goal can disqualify the ones below it */
    for (int changed = 1; changed;) {
        changed = 0;
        for (size_t g = 0; g < G; g++) {
            if (!ik->an_goal[g])
                continue;
            for (int a = mr_skel_parent(ik->s, (size_t)ik->chain_root[g]); a >= 0 && ik->an_goal[g];
                 a = mr_skel_parent(ik->s, (size_t)a))
                for (size_t h = 0; h < G; h++)
                    if (!ik->an_goal[h] && in_chain[h * n + (size_t)a]) {
                        ik->an_goal[g] = 0;
                        changed = 1;
                        break;
                    }
        }
    }
    /* parents' chains first: a chain root's ancestors have smaller indices (mr_skel_create) */
    for (size_t r = 0; r < n; r++)
        for (size_t g = 0; g < G; g++)
            if (ik->an_goal[g] && (size_t)ik->chain_root[g] == r)
                ik->an_order[ik->n_an++] = g;
    if (ik->n_an == 0 || ik->n_an == G)
        return MR_OK;
    size_t ni = G - ik->n_an;
    mr_ik_goal *inner = calloc(ni, sizeof *inner);
    ik->an_inner_goal = calloc(ni, sizeof(size_t));
    ik->an_tgt = calloc(ni * MR_IK_TARGET_STRIDE, sizeof(double));
    if (!inner || !ik->an_inner_goal || !ik->an_tgt)
        fail = 1;
    mr_status st = MR_ERR_NOMEM;
    if (!fail) {
        size_t i = 0;
        for (size_t g = 0; g < G; g++)
            if (!ik->an_goal[g]) {
                inner[i] = ik->goals[g];
                inner[i].influence = 1.0; /* the outer workspace blends the targets */
                ik->an_inner_goal[i++] = g;
            }
        st = mr_ik_create(ik->s, ni, inner, &ik->an_inner, NULL);
    }
    free(inner);
    return st;
}

void mr_ik_analytic_destroy(mr_ik *ik)
{
    mr_ik_destroy(ik->an_inner);
    free(ik->an_goal);
    free(ik->an_order);
    free(ik->an_normal);
    free(ik->an_prev);
    free(ik->an_inner_goal);
    free(ik->an_tgt);
}

size_t mr_ik_analytic_goals(const mr_ik *ik, size_t *out)
{
    if (!ik)
        return 0;
    size_t k = 0;
    for (size_t g = 0; g < ik->G; g++)
        if (ik->an_goal[g]) {
            if (out)
                out[k] = g;
            k++;
        }
    return k;
}

/* A bone's armature-space orientation: the frame with Y along `y` (the bone's direction, any
 * length), X the pose matrix M's X column orthogonalized against it, Z = X x Y. Returns |y|, 0 for
 * a degenerate matrix. */
static double bone_frame(const double *M, const double y_in[3], double q[4])
{
    double x[3] = {M[0], M[4], M[8]}, y[3], z[3], t[3], R[9];
    double ly = mr_vec3_normalize_min(y_in, 0.0, y);
    if (!(ly > 0.0))
        return 0.0;
    mr_vec3_scale(y, mr_vec3_dot(x, y), t);
    mr_vec3_sub(x, t, x);
    if (!(mr_vec3_normalize_min(x, 0.0, x) > 0.0))
        return 0.0;
    mr_vec3_cross(x, y, z);
    for (int r = 0; r < 3; r++)
        R[3 * r] = x[r], R[3 * r + 1] = y[r], R[3 * r + 2] = z[r];
    mr_mat3_to_quat_unchecked(R, q);
    return ly;
}

/* One closed-form pass of goal g from `pose` (written in place); prev: the plane normal to keep
 * where the pole leaves it free (pass 0: the previous frame's, or NULL), or to keep (later
 * passes: pass 0's). Returns the miss of the FK's
 * elbow and tip from the closed form's as a fraction of the chain, or a negative number when the
 * closed form refused its input (r receives the result). */
static double solve_pass(mr_ik *ik, size_t g, double *pose, int pass, const double prev[3],
                         mr_twobone_result *r)
{
    const mr_skel *s = ik->s;
    double *mats = ik->mats_t; /* the FK of pose (the caller's, or the previous pass's) */
    size_t b2 = (size_t)ik->goals[g].bone, b1 = (size_t)mr_skel_parent(s, b2);
    const double *M1 = mats + 16 * b1, *M2 = mats + 16 * b2;
    mr_twobone c;
    memset(&c, 0, sizeof c);
    c.root[0] = M1[3], c.root[1] = M1[7], c.root[2] = M1[11];
    /* bone 1 from its head to bone 2's head (FK puts that head at bone 1's tail only within the
     * rest matrices' precision), bone 2 along its Y column to its tail: the model's elbow and tip
     * are then the FK's exactly */
    double a[3], y2[3] = {M2[1], M2[5], M2[9]}, e0[3] = {M2[3], M2[7], M2[11]};
    mr_vec3_sub(e0, c.root, a);
    c.len1 = bone_frame(M1, a, c.q1);
    c.len2 = mr_skel_length(s, b2) * bone_frame(M2, y2, c.q2);
    if (!(c.len1 > 0.0) || !(c.len2 > 0.0))
        return -1.0;
    const mr_joint_def *j2 = mr_skel_joint(s, b2);
    double *bp1 = pose + b1 * MR_POSE_STRIDE, *bp2 = pose + b2 * MR_POSE_STRIDE;
    c.hinge = middle_joint(j2, c.hinge_axis) == 1;
    if (c.hinge && j2->use_limit[0]) {
        double lo = j2->limit_min[0], hi = j2->limit_max[0], q[4];
        if (j2->kind == MR_JOINT_SPHERICAL) /* Blender's limit model: limits within (-pi, pi] */
            lo = mr_clamp(lo, -MR_PI, MR_PI), hi = mr_clamp(hi, -MR_PI, MR_PI);
        mr_quat_normalize_unchecked(bp2 + 3, q);
        double th0 = mr_ik_twist_angle(q, c.hinge_axis);
        c.use_limit = 1, c.limit_min = lo - th0, c.limit_max = hi - th0;
    }
    int st1 = bone_has_stretch(s, b1), st2 = bone_has_stretch(s, b2);
    int stretch = ik->goals[g].use_stretch && st1 && st2;
    c.stretch_max = stretch ? MR_IK_AN_STRETCH_MAX : 0.0;
    mr_twobone_goal q;
    memset(&q, 0, sizeof q);
    const double *t = ik->tgt + g * MR_IK_TARGET_STRIDE;
    memcpy(q.target, t, sizeof q.target);
    /* pass 0: the pole (the previous frame's plane for its range case); later passes correct the
     * write and keep pass 0's plane (the pole's pre-rotation is no projection: from the solved
     * pose it would turn the chain again) */
    q.use_pole = pass == 0 && ik->pole_ok[g];
    memcpy(q.pole, t + 7, sizeof q.pole);
    q.pole_angle = ik->goals[g].pole_angle;
    q.use_prev = prev != NULL && (pass > 0 || q.use_pole);
    if (prev)
        memcpy(q.prev_normal, prev, sizeof q.prev_normal);
    if (mr_twobone_solve(&c, &q, r) != MR_OK)
        return -1.0;
    /* write: the bases turn on the right by conj(q) T q, T the armature-space turn, q the bone's
     * own frame (see the file comment). Bone 1's model frame has Y along root -> b2's head, which
     * is the bone's own Y only within the rest's precision (or not at all when an unconnected b2
     * has a location): with the model's frame the write would be off by ~ (that angle) x (the
     * turn), so the bone's frame (Y = M1's Y column) conjugates the turn. */
    double cq[4], dq[4], nq[4], turn[4], q2now[4], qb1[4], y1[3] = {M1[1], M1[5], M1[9]};
    if (!(bone_frame(M1, y1, qb1) > 0.0))
        return -1.0;
    mr_quat_conjugate(c.q1, cq);
    mr_quat_mul(r->q1, cq, turn); /* bone 1's turn in armature space carries bone 2 */
    mr_quat_conjugate(qb1, cq);
    mr_quat_mul(cq, turn, nq);
    mr_quat_mul(nq, qb1, dq);
    mr_quat_mul(bp1 + 3, dq, nq);
    mr_quat_normalize_unchecked(nq, bp1 + 3);
    mr_quat_mul(turn, c.q2, q2now);
    mr_quat_conjugate(q2now, cq);
    mr_quat_mul(cq, r->q2, dq);
    mr_quat_mul(bp2 + 3, dq, nq);
    mr_quat_normalize_unchecked(nq, bp2 + 3);
    if (stretch && r->stretch != 1.0) {
        size_t cols[2] = {(size_t)(st1 - 1), (size_t)(st2 - 1)};
        double d[2] = {r->stretch - 1.0, r->stretch - 1.0};
        mr_skel_apply_step(s, pose, 2, cols, d);
    }
    mr_ik_clamp_bone(j2, bp2); /* within the limits already: only rounding can be clamped here */
    mr_skel_fk_unchecked(s, pose, mats);
    double e[3] = {M2[3], M2[7], M2[11]}, tip[3], loc[3] = {0.0, mr_skel_length(s, b2), 0.0};
    mr_skel_point(mats, b2, loc, tip);
    double de[3], dt[3];
    mr_vec3_sub(e, r->elbow, de);
    mr_vec3_sub(tip, r->tip, dt);
    double L = (c.len1 + c.len2) * r->stretch;
    return fmax(mr_vec3_norm(de), mr_vec3_norm(dt)) / L;
}

int mr_ik_solve_analytic(mr_ik *ik, double *pose, const mr_ik_opts *o, mr_ik_result *res)
{
    if (!o->analytic || ik->n_an == 0)
        return 0;
    const mr_skel *s = ik->s;
    size_t n10 = ik->n * MR_POSE_STRIDE;
    int first = !ik->an_base || ik->an_frame == 0;
    if (first)
        memset(ik->an_prev, 0, ik->G);
    memcpy(ik->pose_t, pose, sizeof(double) * n10); /* as it came: the fallback's start */
    if (ik->an_base) {
        /* the chains from the frame's base pose, their children's scale too (every chain first:
         * a chain's stretch compensates the scale of the chain root below it) */
        for (size_t i = 0; i < ik->n_an; i++) {
            size_t b2 = (size_t)ik->goals[ik->an_order[i]].bone, b1 = (size_t)mr_skel_parent(s, b2);
            const size_t S = MR_POSE_STRIDE;
            memcpy(pose + b1 * S, ik->an_base + b1 * S, sizeof(double) * S);
            memcpy(pose + b2 * S, ik->an_base + b2 * S, sizeof(double) * S);
            for (size_t c = 0; c < ik->n; c++) {
                int p = mr_skel_parent(s, c);
                if (c != b2 && (p == (int)b1 || p == (int)b2))
                    memcpy(pose + c * S + 7, ik->an_base + c * S + 7, sizeof(double) * 3);
            }
        }
    }
    /* ik->mats_t: the FK of pose from here on (each pass ends with the FK of what it wrote; a
     * refused pass writes nothing) */
    mr_skel_fk_unchecked(s, pose, ik->mats_t);
    for (size_t i = 0; i < ik->n_an; i++) {
        size_t g = ik->an_order[i];
        mr_twobone_result r;
        double miss = -1.0;
        double plane[3];
        for (int pass = 0; pass < MR_IK_AN_PASSES; pass++) {
            const double *prev = pass > 0 ? plane : (!first && ik->an_prev[g]) ? ik->an_normal + 3 * g : NULL;
            miss = solve_pass(ik, g, pose, pass, prev, &r);
            if (miss < 0.0 || miss <= MR_IK_AN_EXACT)
                break;
            memcpy(plane, r.normal, sizeof plane);
        }
        if (!(miss >= 0.0 && miss <= MR_IK_AN_ACCEPT)) {
            memcpy(pose, ik->pose_t, sizeof(double) * n10);
            memset(ik->an_prev, 0, ik->G);
            return 0;
        }
        memcpy(ik->an_normal + 3 * g, r.normal, sizeof r.normal);
        ik->an_prev[g] = 1;
    }
    mr_ik_result ir = {1, 0, 1, 0.0, 0.0};
    if (ik->an_inner) {
        size_t ni = ik->G - ik->n_an;
        for (size_t i = 0; i < ni; i++)
            memcpy(ik->an_tgt + i * MR_IK_TARGET_STRIDE, ik->tgt + ik->an_inner_goal[i] * MR_IK_TARGET_STRIDE,
                   sizeof(double) * MR_IK_TARGET_STRIDE);
        /* targets, pose and options are valid (the outer solve checked them) */
        (void)mr_ik_solve(ik->an_inner, ik->an_tgt, pose, o, &ir, NULL);
    }
    mr_ik_eval_error(ik, pose, ik->mats, ik->E, ik->gerr);
    if (res) {
        double tol_o = o->tol_orient > 0.0 ? o->tol_orient : o->tol;
        res->converged = mr_ik_converged(ik, ik->gerr, o->tol, tol_o);
        res->iterations = ir.iterations;
        res->attempts = ir.attempts;
        res->pos_err = res->orient_err = 0.0;
        for (size_t g = 0; g < ik->G; g++) {
            res->pos_err = fmax(res->pos_err, ik->gerr[2 * g]);
            res->orient_err = fmax(res->orient_err, ik->gerr[2 * g + 1]);
        }
    }
    return 1;
}
