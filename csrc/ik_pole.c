/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * ik_pole.c -- pole targets: the look-at frame and turning a chain about its root->tip line (see ik.c).
 */
#include "ik_internal.h"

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

/* Before an attempt (Blender's IK_QJacobianSolver::Solve calls ConstrainPoleVector once, before
 * it iterates, and never after): turn each pole goal's chain root so the chain points at the goal
 * and the root's up axis lies in the plane of the goal and the pole, towards the pole. The solve
 * then starts in the pole's plane and keeps the side of the pole its iteration finds from there;
 * no turn follows the solve (a turn about the root->tip line after a large root rotation would put
 * the up axis, not the bend, on the pole's side and flip the elbow: RIGIFY_NOTES.md, cause 5). */
void mr_ik_apply_poles(mr_ik *ik, double *pose)
{
    if (!ik->any_pole)
        return;
    for (size_t g = 0; g < ik->G; g++) {
        if (!ik->pole_ok[g])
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
