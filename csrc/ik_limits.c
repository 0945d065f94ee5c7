/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * ik_limits.c -- joint values and limits of the IK solvers: twist angles, clamping a bone into its
 * limits, DOF differences, the start poses of restarts (see ik.c for the method).
 */
#include "ik_internal.h"

/* ---------------------------------------------------------------------------------------------
 * joint values and limits
 * ------------------------------------------------------------------------------------------- */

/* twist angle about unit axis a of q (w >= 0 representative): 2 atan2(q.a, w), in (-pi, pi] */
double mr_ik_twist_angle(const double q[4], const double a[3])
{
    double w = q[0], p = q[1] * a[0] + q[2] * a[1] + q[3] * a[2];
    if (w < 0.0)
        w = -w, p = -p;
    return 2.0 * atan2(p, w);
}

void mr_ik_axis_q(const double a[3], double ang, double q[4])
{
    double s = sin(0.5 * ang);
    q[0] = cos(0.5 * ang), q[1] = a[0] * s, q[2] = a[1] * s, q[3] = a[2] * s;
}

/* Project a bone's basis (10 doubles) into its joint's limits. Returns the bit mask of the local
 * DOF axes that were clamped (spherical: bit i = local axis i; revolute/prismatic: bit 0). */
unsigned mr_ik_clamp_bone(const mr_joint_def *j, double *bp)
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
                    double c = mr_clamp(v[i], j->limit_min[i], j->limit_max[i]);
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
        double tau = mr_ik_twist_angle(q, Y), tq[4], tc[4], sw[4];
        mr_ik_axis_q(Y, tau, tq);
        mr_quat_conjugate(tq, tc);
        mr_quat_mul(q, tc, sw);
        if (sw[0] < 0.0)
            sw[0] = -sw[0], sw[1] = -sw[1], sw[2] = -sw[2], sw[3] = -sw[3];
        double sx = sw[1], sz = sw[3];
        if (j->use_limit[1]) {
            double c = mr_clamp(tau, mr_clamp(j->limit_min[1], -MR_PI, MR_PI),
                              mr_clamp(j->limit_max[1], -MR_PI, MR_PI));
            if (c != tau) {
                tau = c;
                mask |= 2u;
            }
        }
        double xlo = sin(0.5 * mr_clamp(j->limit_min[0], -MR_PI, MR_PI));
        double xhi = sin(0.5 * mr_clamp(j->limit_max[0], -MR_PI, MR_PI));
        double zlo = sin(0.5 * mr_clamp(j->limit_min[2], -MR_PI, MR_PI));
        double zhi = sin(0.5 * mr_clamp(j->limit_max[2], -MR_PI, MR_PI));
        int swing_clamped = 0;
        if (j->use_limit[0] && j->use_limit[2]) {
            double xl = sx >= 0.0 ? xhi : -xlo, zl = sz >= 0.0 ? zhi : -zlo;
            if (xl <= MR_IK_ELLIPSE_EPS || zl <= MR_IK_ELLIPSE_EPS) {
                double cx = mr_clamp(sx, xlo, xhi), cz = mr_clamp(sz, zlo, zhi);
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
            double cx = mr_clamp(sx, xlo, xhi);
            swing_clamped = cx != sx;
            sx = cx;
        } else if (j->use_limit[2]) {
            double cz = mr_clamp(sz, zlo, zhi);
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
            mr_ik_axis_q(Y, tau, tq);
            mr_quat_mul(s, tq, q);
            mr_quat_normalize_unchecked(q, q);
        }
        return mask;
    }
    if (j->kind == MR_JOINT_REVOLUTE) {
        if (!j->use_limit[0])
            return 0;
        mr_quat_normalize_unchecked(q, q);
        double tau = mr_ik_twist_angle(q, j->axis);
        double c = mr_clamp(tau, j->limit_min[0], j->limit_max[0]);
        if (c == tau)
            return 0;
        double tq[4], tc[4], sw[4];
        mr_ik_axis_q(j->axis, tau, tq);
        mr_quat_conjugate(tq, tc);
        mr_quat_mul(q, tc, sw);
        mr_ik_axis_q(j->axis, c, tq);
        mr_quat_mul(sw, tq, q);
        mr_quat_normalize_unchecked(q, q);
        return 1;
    }
    if (j->kind == MR_JOINT_PRISMATIC) {
        if (!j->use_limit[0])
            return 0;
        double v = mr_vec3_dot(bp, j->axis);
        double c = mr_clamp(v, j->limit_min[0], j->limit_max[0]);
        if (c == v)
            return 0;
        for (int i = 0; i < 3; i++)
            bp[i] += j->axis[i] * (c - v);
        return 1;
    }
    return 0;
}

unsigned mr_ik_clamp_active(const mr_ik *ik, double *pose)
{
    unsigned any = 0;
    for (size_t i = 0; i < ik->n_act_bone; i++) {
        size_t b = ik->act_bone[i];
        any |= mr_ik_clamp_bone(mr_skel_joint(ik->s, b), pose + b * MR_POSE_STRIDE);
    }
    return any;
}

/* The coordinate of active column c that moves pose a to pose b (what apply_step(delta) would
 * need): spherical: component of rotvec(qa^-1 qb); revolute: twist of qa^-1 qb about the axis;
 * prismatic: (loc_b - loc_a) . axis; stretch: scale_b.y / scale_a.y - 1. */
double mr_ik_dof_diff(const mr_ik *ik, size_t c, const double *a, const double *b)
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
        return mr_ik_twist_angle(qd, j->axis);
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

/* ---------------------------------------------------------------------------------------------
 * restart poses (solve_core)
 * ------------------------------------------------------------------------------------------- */

/* random pose of the active bones within their limits (restarts) */
void mr_ik_random_active(mr_ik *ik, double *pose)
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
                v[a] = j->lock[a] ? 0.0 : mr_ik_rng_uniform(&ik->rng, lo, hi);
            }
            mr_rotvec_to_quat_unchecked(v, bp + 3);
        } else if (j->kind == MR_JOINT_REVOLUTE) {
            double lo = -MR_PI, hi = MR_PI;
            if (j->use_limit[0])
                lo = j->limit_min[0], hi = j->limit_max[0];
            mr_ik_axis_q(j->axis, mr_ik_rng_uniform(&ik->rng, lo, hi), bp + 3);
        } else if (j->kind == MR_JOINT_PRISMATIC && j->use_limit[0]) {
            double v = mr_vec3_dot(bp, j->axis), nv = mr_ik_rng_uniform(&ik->rng, j->limit_min[0], j->limit_max[0]);
            for (int a = 0; a < 3; a++)
                bp[a] += j->axis[a] * (nv - v);
        }
        mr_ik_clamp_bone(j, bp);
    }
}

/* The rest orientation of the active bones (the first restart): identity rotations; locations
 * and scales (stretch) stay as in the start pose. Returns 0 when the pose already had it (the
 * restart would repeat the first attempt). */
int mr_ik_rest_active(mr_ik *ik, double *pose)
{
    int changed = 0;
    for (size_t i = 0; i < ik->n_act_bone; i++) {
        double *q = pose + ik->act_bone[i] * MR_POSE_STRIDE + 3;
        changed |= q[0] != 1.0 || q[1] != 0.0 || q[2] != 0.0 || q[3] != 0.0;
        q[0] = 1.0, q[1] = q[2] = q[3] = 0.0;
    }
    return changed;
}

/* Squared joint-space distance between two poses over the active DOFs (radians for rotations;
 * prismatic DOFs in units of the chains' reach, stretch as the relative scale change): which of
 * several solutions is closest to the start pose (restarts). */
double mr_ik_pose_distance2(const mr_ik *ik, const double *a, const double *b)
{
    double d2 = 0.0, len = ik->reach > 0.0 ? ik->reach : 1.0;
    for (size_t c = 0; c < ik->nA; c++) {
        double d = mr_ik_dof_diff(ik, c, a, b);
        if (ik->col_kind[c] == MR_JOINT_PRISMATIC)
            d /= len;
        d2 += d * d;
    }
    return d2;
}
