/* SPDX-License-Identifier: GPL-3.0-or-later */
/* test_ik_pole.c -- pole targets with Blender 3.4's semantics: IK_QJacobianSolver::Solve calls
 * ConstrainPoleVector once, before it iterates, and never after (RIGIFY_NOTES.md, cause 5: a
 * post-solve turn about the root->tip line flipped Rigify's elbows by 180 degrees on 8 frames, and
 * the other bend on 45 of 300 random two-bone limbs). Oracles: Blender's pre-solve rotation written
 * here from its source's description (look-at frames), and the geometry it implies (a hinge limb
 * stays in the pole's plane, on the side the rest bend has relative to the root's up axis). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "check.h"
#include "ik.h"
#include "rotation.h"
#include "skeleton.h"
#include "ik_oracle.h"

/* Look-at rows of Blender's ConstrainPoleVector: x = normalize(dir x up), y = x x dir, z = -dir. */
static void lookat(const double dir[3], const double up[3], double m[3][3])
{
    double x[3] = {dir[1] * up[2] - dir[2] * up[1], dir[2] * up[0] - dir[0] * up[2], dir[0] * up[1] - dir[1] * up[0]};
    double n = sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
    for (int k = 0; k < 3; k++)
        x[k] /= n;
    double y[3] = {x[1] * dir[2] - x[2] * dir[1], x[2] * dir[0] - x[0] * dir[2], x[0] * dir[1] - x[1] * dir[0]};
    for (int k = 0; k < 3; k++)
        m[0][k] = x[k], m[1][k] = y[k], m[2][k] = -dir[k];
}

static void unit(const double a[3], const double b[3], double u[3]) /* (b - a) / |b - a| */
{
    double d[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, n = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    for (int k = 0; k < 3; k++)
        u[k] = d[k] / n;
}

/* Blender's pre-solve pole rotation applied to the root bone (bone 0, no parent) of pose: the
 * rotation R = polemat^t mat about the root's head taking the look-at frame of (root->tip, up) to
 * that of (root->target, root->pole), up = x_root cos(angle) + z_root sin(angle). In the basis:
 * W = rest * basis is the root's armature rotation, R W = rest * basis', basis' = basis W^-1 R W. */
static void blender_pre_rotation(const mr_skel *s, size_t tip_bone, double *pose, const double tg[10], double angle)
{
    double mats[MAXB * 16], tip[3];
    mr_skel_fk(s, pose, mats);
    tail_of(s, pose, tip_bone, tip);
    const double *M = mats;
    double o[3] = {M[3], M[7], M[11]}, dir[3], gdir[3], pup[3], up[3], A[3][3], B[3][3], R[9], W[9];
    for (int k = 0; k < 3; k++)
        up[k] = M[4 * k] * cos(angle) + M[4 * k + 2] * sin(angle);
    unit(o, tip, dir);
    unit(o, tg, gdir);
    unit(o, tg + 7, pup);
    lookat(dir, up, A);
    lookat(gdir, pup, B);
    for (int i = 0; i < 3; i++)
        for (int k = 0; k < 3; k++) {
            R[3 * i + k] = B[0][i] * A[0][k] + B[1][i] * A[1][k] + B[2][i] * A[2][k];
            W[3 * i + k] = M[4 * i + k];
        }
    double qR[4], qW[4], qWc[4], t1[4], t2[4], t3[4];
    mr_mat3_to_quat(R, qR);
    mr_mat3_to_quat(W, qW);
    mr_quat_conjugate(qW, qWc);
    mr_quat_mul(qWc, qR, t1);
    mr_quat_mul(t1, qW, t2);
    mr_quat_mul(pose + 3, t2, t3);
    mr_quat_normalize(t3, pose + 3);
}

/* angle between the root's up axis and the pole about the root->tip line (0 when up points at the
 * pole), and the angle between root->tip and root->target */
static void pole_misses(const mr_skel *s, const double *pose, size_t tip_bone, const double tg[10], double angle,
                        double *up_miss, double *dir_miss)
{
    double mats[MAXB * 16], tip[3];
    mr_skel_fk(s, pose, mats);
    tail_of(s, pose, tip_bone, tip);
    double o[3] = {mats[3], mats[7], mats[11]}, dir[3], gdir[3], u[3], pv[3];
    unit(o, tip, dir);
    unit(o, tg, gdir);
    for (int k = 0; k < 3; k++) {
        u[k] = mats[4 * k] * cos(angle) + mats[4 * k + 2] * sin(angle);
        pv[k] = tg[7 + k] - o[k];
    }
    double ud = u[0] * dir[0] + u[1] * dir[1] + u[2] * dir[2], pd = pv[0] * dir[0] + pv[1] * dir[1] + pv[2] * dir[2];
    double a[3], b[3];
    for (int k = 0; k < 3; k++)
        a[k] = u[k] - ud * dir[k], b[k] = pv[k] - pd * dir[k];
    /* atan2(|a x b|, a.b): acos of a cosine near 1 cannot resolve below ~2e-8 */
    double c[3] = {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
    *up_miss = atan2(sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]), a[0] * b[0] + a[1] * b[1] + a[2] * b[2]);
    double d[3] = {dir[1] * gdir[2] - dir[2] * gdir[1], dir[2] * gdir[0] - dir[0] * gdir[2], dir[0] * gdir[1] - dir[1] * gdir[0]};
    *dir_miss = atan2(sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]), dir[0] * gdir[0] + dir[1] * gdir[1] + dir[2] * gdir[2]);
}

/* Spherical two-bone chains (random rest), three pole angles, 10 targets each:
 *  (a) with max_iter 0 the answer is the start turned by the pole alone: the chain points at the
 *      target and the root's turned X axis at the pole (rounding only);
 *  (b) the full solve with the pole is the solve without a pole from Blender's pre-rotated start
 *      (the oracle above): nothing else turns the chain, before or after. A post-solve turn
 *      (the former ik.c) makes (b) miss by the 0.05-0.12 rad the iteration moves the axis. */
static void test_pole_turns_the_chain_before_the_solve_only(void)
{
    mr_skel *s = build_chain(2, NULL);
    double angles[3] = {0.0, 0.7, -1.9};
    for (int ai = 0; ai < 3; ai++) {
        mr_ik_goal goal = mr_ik_goal_default(), free_goal;
        goal.bone = 1;
        goal.use_pole = 1;
        goal.pole_angle = angles[ai];
        free_goal = goal;
        free_goal.use_pole = 0;
        mr_ik *ik = NULL, *ik_free = NULL;
        CHECK_STATUS(mr_ik_create(s, 1, &goal, &ik, NULL), MR_OK);
        CHECK_STATUS(mr_ik_create(s, 1, &free_goal, &ik_free, NULL), MR_OK);
        mr_ik_opts o = mr_ik_opts_default();
        o.analytic = 0; /* the iterative solvers' pole (ik_pole.c) is what this tests */
        o.restarts = 0; /* one attempt: the pole's turn of that attempt is what is looked at */
        double worst_pre = 0.0, worst_same = 0.0, moved = 0.0;
        int conv = 0;
        for (int t = 0; t < 10; t++) {
            double truth[20], pose[20], oracle[20], tg[10];
            random_pose(2, truth, 1.0);
            targets_from_pose(s, truth, 1, &goal, tg);
            for (int i = 0; i < 3; i++)
                tg[7 + i] = srand1() * 3.0;
            mr_ik_opts o0 = o;
            o0.max_iter = 0;
            rest_pose(2, pose);
            mr_ik_solve(ik, tg, pose, &o0, NULL, NULL);
            double up_miss, dir_miss;
            pole_misses(s, pose, 1, tg, angles[ai], &up_miss, &dir_miss);
            worst_pre = fmax(worst_pre, fmax(up_miss, dir_miss));
            rest_pose(2, pose);
            rest_pose(2, oracle);
            blender_pre_rotation(s, 1, oracle, tg, angles[ai]);
            mr_ik_result r;
            mr_ik_solve(ik, tg, pose, &o, &r, NULL);
            mr_ik_solve(ik_free, tg, oracle, &o, NULL, NULL);
            conv += reached(s, pose, 1, &goal, tg, REACH_TOL, NULL);
            for (int i = 0; i < 20; i++)
                worst_same = fmax(worst_same, fabs(pose[i] - oracle[i]));
            pole_misses(s, pose, 1, tg, angles[ai], &up_miss, &dir_miss);
            moved = fmax(moved, up_miss);
        }
        printf("  pole angle %+.1f: pre-turn misses %.2e rad; solve vs Blender's pre-rotation + solve %.2e; "
               "the iteration then moves the up axis off the pole by up to %.3f rad\n",
               angles[ai], worst_pre, worst_same, moved);
        CHECK_MSG(conv == 10, "pole: %d/10 converged", conv);
        CHECK_MSG(worst_pre < 1e-9, "pole angle %g: the pre-turn misses by %g rad", angles[ai], worst_pre);
        CHECK_MSG(worst_same < 1e-9, "pole angle %g: %g from Blender's pre-rotation + solve", angles[ai], worst_same);
        mr_ik_destroy(ik);
        mr_ik_destroy(ik_free);
    }
    mr_skel_destroy(s);
}

/* Rigify's limb: a spherical root and a hinge about X (lock_ik_y + lock_ik_z) bent at rest in the
 * root's YZ plane, pole_angle +-90 degrees (up = +-Z, in that plane). Blender's pre-rotation turns
 * the plane of root->tip and up into the plane of root->target and root->pole, up towards the
 * pole, so the elbow starts in the pole's plane on the side sigma = sign(elbow offset . up) of the
 * rest pose, and a hinge keeps it in that plane: the answer must have the elbow in the plane of
 * root, target and pole, on side sigma of the pole. 300 random limbs, reachable targets, poles at
 * least 30 degrees off the root->target line; every solver of the default kind (pinv, dls, sdls).
 * The post-solve turn took the other bend on 45 of 300 (tests/c/test_ik_twobone.c, pinv). */
static void test_pole_hinge_elbow_on_the_pole_side(void)
{
    static const int methods[3] = {MR_IK_PINV, MR_IK_DLS, MR_IK_SDLS};
    for (int mi = 0; mi < 3; mi++) {
        int trials = 300, conv = 0, wrong_side = 0;
        double worst_plane = 0.0;
        for (int t = 0; t < trials; t++) {
            double len[2] = {0.5 + urand(), 0.5 + urand()}, bend = 0.2 + urand(), L = len[0] + len[1];
            mr_skel *s = limb_skel(2, len, bend, 1, 0.0);
            if (!s) {
                CHECK_MSG(0, "limb");
                return;
            }
            mr_ik_goal goal = mr_ik_goal_default();
            goal.bone = 1;
            goal.use_pole = 1;
            goal.pole_angle = t % 2 ? 1.5707963267948966 : -1.5707963267948966;
            mr_ik *ik = NULL;
            CHECK_STATUS(mr_ik_create(s, 1, &goal, &ik, NULL), MR_OK);
            double tg[10] = {0}, d[3], P[3], u[3];
            double lo = fabs(len[0] - len[1]), dist = lo + (L - lo) * (0.05 + 0.9 * urand());
            random_dir(d);
            for (int k = 0; k < 3; k++)
                tg[k] = dist * d[k];
            tg[3] = 1.0;
            do { /* a pole at least 30 degrees off the root->target line */
                random_dir(P);
            } while (fabs(P[0] * d[0] + P[1] * d[1] + P[2] * d[2]) > cos(MR_PI / 6));
            for (int k = 0; k < 3; k++)
                tg[7 + k] = 2.0 * L * P[k];
            /* sigma: the rest elbow (0, l1, 0) against the rest line root->tip, along up = +-Z */
            double tip0[3] = {0.0, len[0] + len[1] * cos(bend), len[1] * sin(bend)}, n0 = mr_vec3_norm(tip0);
            for (int k = 0; k < 3; k++)
                u[k] = tip0[k] / n0;
            double e0[3] = {0.0, len[0], 0.0}, eu = mr_vec3_dot(e0, u);
            double off_z = e0[2] - eu * u[2];
            int sigma = (off_z * sin(goal.pole_angle)) > 0.0 ? 1 : -1;
            double pose[20];
            rest_pose(2, pose);
            mr_ik_opts o = mr_ik_opts_default();
            o.analytic = 0; /* the iterative solvers' pole (ik_pole.c) is what this tests */
            o.method = methods[mi];
            o.restarts = 0;
            mr_ik_result r;
            mr_ik_solve(ik, tg, pose, &o, &r, NULL);
            conv += r.converged;
            double mats[32];
            mr_skel_fk(s, pose, mats);
            double e[3] = {mats[16 + 3], mats[16 + 7], mats[16 + 11]}, nrm[3], ee, pp, eo[3], po[3];
            /* plane of root (origin), target, pole */
            mr_vec3_cross(tg, tg + 7, nrm);
            double nn = mr_vec3_norm(nrm);
            for (int k = 0; k < 3; k++)
                nrm[k] /= nn;
            worst_plane = fmax(worst_plane, fabs(mr_vec3_dot(e, nrm)) / L);
            ee = mr_vec3_dot(e, d), pp = mr_vec3_dot(tg + 7, d);
            for (int k = 0; k < 3; k++)
                eo[k] = e[k] - ee * d[k], po[k] = tg[7 + k] - pp * d[k];
            int side = mr_vec3_dot(eo, po) > 0.0 ? 1 : -1;
            wrong_side += r.converged && side != sigma;
            mr_ik_destroy(ik);
            mr_skel_destroy(s);
        }
        printf("  hinge limb + pole, %-4s: %d/%d converged, elbow off the pole plane by %.2e of the chain, "
               "on the other side in %d\n", mr_ik_method_name(methods[mi]), conv, trials, worst_plane, wrong_side);
        CHECK_MSG(conv == trials, "hinge + pole %s: %d/%d converged", mr_ik_method_name(methods[mi]), conv, trials);
        CHECK_MSG(wrong_side == 0, "hinge + pole %s: the other bend in %d of %d", mr_ik_method_name(methods[mi]),
                  wrong_side, trials);
        CHECK_MSG(worst_plane < 1e-6, "hinge + pole %s: elbow %.3g of the chain off the pole plane",
                  mr_ik_method_name(methods[mi]), worst_plane);
    }
}

int main(void)
{
    (void)fx_chain; /* ik_oracle.h brings the fixtures; this program builds its own chains */
    printf("test_ik_pole\n");
    test_pole_turns_the_chain_before_the_solve_only();
    test_pole_hinge_elbow_on_the_pole_side();
    return CHECK_SUMMARY();
}
