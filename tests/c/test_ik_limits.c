/* SPDX-License-Identifier: GPL-3.0-or-later */
/* test_ik_limits.c -- joint limits after a solve (re-derived from each bone's output quaternion:
 * swing/twist or angle) and the null-space term (J h = 0 with J from the skeleton's analytic
 * Jacobian; the preferred pose pulls only the redundant DOFs). Helpers: ik_oracle.h. */
#define _POSIX_C_SOURCE 199309L /* clock_gettime: the per-frame times against the call's own */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "check.h"
#include "ik.h"
#include "ik_internal.h" /* mr_ik_null_space_term, the test hook */
#include "rotation.h"
#include "skeleton.h"
#include "ik_oracle.h"

/* ---- limits ------------------------------------------------------------------------------ */

/* Independent re-derivation of Blender's swing/twist parameters of q (w >= 0): twist about Y
 * 2 atan2(y, w); swing q * twist^-1 = (sw, sx, 0, sz). */
static void swing_twist(const double q0[4], double *sx, double *sz, double *tau)
{
    double q[4] = {q0[0], q0[1], q0[2], q0[3]};
    if (q[0] < 0)
        q[0] = -q[0], q[1] = -q[1], q[2] = -q[2], q[3] = -q[3];
    *tau = 2.0 * atan2(q[2], q[0]);
    double c = cos(*tau / 2), sn = sin(*tau / 2);
    /* q * conj(t), t = (c, 0, sn, 0) */
    double w = q[0] * c + q[2] * sn;
    double x = q[1] * c + q[3] * sn;
    double z = q[3] * c - q[1] * sn;
    if (w < 0)
        x = -x, z = -z;
    *sx = x, *sz = z;
}

#define LIMIT_EPS 1e-9 /* rounding of the clamped quaternion's trigonometry */

static int within_limits(const mr_joint_def *j, const double *bp, char *why, size_t nwhy)
{
    const double *q = bp + 3;
    if (j->kind == MR_JOINT_SPHERICAL && j->limit_model == MR_LIMIT_BLENDER) {
        double sx, sz, tau;
        swing_twist(q, &sx, &sz, &tau);
        if (j->use_limit[1] && (tau < j->limit_min[1] - LIMIT_EPS || tau > j->limit_max[1] + LIMIT_EPS)) {
            snprintf(why, nwhy, "twist %g outside [%g, %g]", tau, j->limit_min[1], j->limit_max[1]);
            return 0;
        }
        double xlo = sin(j->limit_min[0] / 2), xhi = sin(j->limit_max[0] / 2);
        double zlo = sin(j->limit_min[2] / 2), zhi = sin(j->limit_max[2] / 2);
        if (j->use_limit[0] && j->use_limit[2]) {
            double xl = sx >= 0 ? xhi : -xlo, zl = sz >= 0 ? zhi : -zlo;
            double r = (sx / xl) * (sx / xl) + (sz / zl) * (sz / zl);
            if (r > 1 + LIMIT_EPS) {
                snprintf(why, nwhy, "swing (%g, %g) outside the ellipse (%g)", sx, sz, r);
                return 0;
            }
        } else if (j->use_limit[0] && (sx < xlo - LIMIT_EPS || sx > xhi + LIMIT_EPS)) {
            snprintf(why, nwhy, "swing x %g outside [%g, %g]", sx, xlo, xhi);
            return 0;
        } else if (j->use_limit[2] && (sz < zlo - LIMIT_EPS || sz > zhi + LIMIT_EPS)) {
            snprintf(why, nwhy, "swing z %g outside [%g, %g]", sz, zlo, zhi);
            return 0;
        }
        return 1;
    }
    if (j->kind == MR_JOINT_SPHERICAL && j->limit_model == MR_LIMIT_BOX) {
        double w = q[0], x = q[1], y = q[2], z = q[3];
        if (w < 0)
            w = -w, x = -x, y = -y, z = -z;
        double sn = sqrt(x * x + y * y + z * z), ang = 2 * atan2(sn, w);
        double v[3] = {0, 0, 0};
        if (sn > 0)
            v[0] = x / sn * ang, v[1] = y / sn * ang, v[2] = z / sn * ang;
        for (int a = 0; a < 3; a++)
            if (j->use_limit[a] && (v[a] < j->limit_min[a] - LIMIT_EPS || v[a] > j->limit_max[a] + LIMIT_EPS)) {
                snprintf(why, nwhy, "box axis %d: %g outside [%g, %g]", a, v[a], j->limit_min[a], j->limit_max[a]);
                return 0;
            }
        return 1;
    }
    if (j->kind == MR_JOINT_REVOLUTE) {
        /* pure rotation about the axis: angle 2 atan2(q.v . axis, w), no other component */
        double w = q[0], p = q[1] * j->axis[0] + q[2] * j->axis[1] + q[3] * j->axis[2];
        if (w < 0)
            w = -w, p = -p;
        double ang = 2 * atan2(p, w);
        if (j->use_limit[0] && (ang < j->limit_min[0] - LIMIT_EPS || ang > j->limit_max[0] + LIMIT_EPS)) {
            snprintf(why, nwhy, "revolute %g outside [%g, %g]", ang, j->limit_min[0], j->limit_max[0]);
            return 0;
        }
        return 1;
    }
    return 1;
}

static void test_limits_never_violated_after_a_solve(void)
{
    mr_skel *s = build_chain(5, NULL);
    mr_joint_def j0 = mr_joint_def_default(); /* Blender model: X/Z ellipse, Y twist */
    j0.use_limit[0] = j0.use_limit[1] = j0.use_limit[2] = 1;
    j0.limit_min[0] = -0.5, j0.limit_max[0] = 0.8;
    j0.limit_min[1] = -0.2, j0.limit_max[1] = 0.3;
    j0.limit_min[2] = -0.3, j0.limit_max[2] = 0.6;
    mr_joint_def j1 = mr_joint_def_default(); /* box model */
    j1.limit_model = MR_LIMIT_BOX;
    j1.use_limit[0] = j1.use_limit[2] = 1;
    j1.limit_min[0] = -0.4, j1.limit_max[0] = 0.4;
    j1.limit_min[2] = 0.0, j1.limit_max[2] = 1.0;
    mr_joint_def j2 = mr_joint_def_default(); /* revolute hinge, an elbow */
    j2.kind = MR_JOINT_REVOLUTE;
    j2.axis[0] = 1, j2.axis[1] = 0, j2.axis[2] = 0;
    j2.use_limit[0] = 1;
    j2.limit_min[0] = 0.0, j2.limit_max[0] = 2.0;
    mr_joint_def j3 = mr_joint_def_default(); /* Blender model, X only, Y locked */
    j3.use_limit[0] = 1;
    j3.limit_min[0] = -1.0, j3.limit_max[0] = 0.2;
    j3.lock[1] = 1;
    mr_joint_def j4 = mr_joint_def_default(); /* Blender model, Z only and twist */
    j4.use_limit[2] = j4.use_limit[1] = 1;
    j4.limit_min[2] = -0.7, j4.limit_max[2] = 0.7;
    j4.limit_min[1] = -0.1, j4.limit_max[1] = 0.1;
    const mr_joint_def *js[5] = {&j0, &j1, &j2, &j3, &j4};
    for (int b = 0; b < 5; b++) {
        mr_status st = mr_skel_set_joint(s, (size_t)b, js[b]);
        CHECK_MSG(st == MR_OK, "set_joint %d: %s", b, mr_status_str(st));
    }
    mr_ik_goal goal;
    mr_ik *ik = ik_for_tip(s, 4, &goal);
    int violations = 0, improved = 0, trials = 0;
    for (int mi = 0; mi < MR_IK_METHOD_COUNT; mi++) {
        mr_ik_opts o = mr_ik_opts_default();
        o.method = mi;
        o.max_iter = 60;
        o.restarts = mi == 0 ? 2 : 0;
        for (int t = 0; t < 20; t++) {
            double pose[50], tg[10] = {0}, start_tip[3];
            rest_pose(5, pose);
            tail_of(s, pose, 4, start_tip);
            /* anywhere within 1.2x the reach: some reachable within limits, some not */
            for (int i = 0; i < 3; i++)
                tg[i] = srand1() * 3.0;
            tg[3] = 1.0;
            mr_ik_solve(ik, tg, pose, &o, NULL, NULL);
            for (int b = 0; b < 5; b++) {
                char why[160];
                if (!within_limits(js[b], pose + 10 * b, why, sizeof why)) {
                    if (violations++ < 5)
                        printf("  %s bone %d: %s\n", mr_ik_method_name(mi), b, why);
                }
            }
            double tip[3];
            tail_of(s, pose, 4, tip);
            improved += dist3(tip, tg) <= dist3(start_tip, tg) + 1e-12;
            trials++;
        }
    }
    CHECK_MSG(violations == 0, "%d limit violations", violations);
    CHECK_MSG(improved == trials, "the limited solve never ends farther than it started (%d/%d)",
              improved, trials);
    /* a limited chain can still reach targets made from poses inside its limits */
    mr_ik_opts o = mr_ik_opts_default();
    o.method = MR_IK_SDLS;
    o.restarts = 4;
    o.max_iter = 200;
    int ok = 0;
    for (int t = 0; t < 20; t++) {
        double truth[50], pose[50], tg[10];
        random_pose(5, truth, 0.8);
        for (int b = 0; b < 5; b++) {
            double *bp = truth + 10 * b;
            /* project the random pose into the limits by solving towards itself is circular: use
             * simple in-range poses instead: small rotations about the free axes */
            if (js[b]->kind == MR_JOINT_REVOLUTE) {
                double v[3] = {urand() * 2.0, 0, 0};
                mr_rotvec_to_quat_unchecked(v, bp + 3);
            } else {
                double v[3] = {srand1() * 0.25, (js[b]->lock[1] ? 0.0 : srand1() * 0.09), srand1() * 0.25};
                mr_rotvec_to_quat_unchecked(v, bp + 3);
            }
        }
        targets_from_pose(s, truth, 1, &goal, tg);
        rest_pose(5, pose);
        mr_ik_solve(ik, tg, pose, &o, NULL, NULL);
        ok += reached(s, pose, 1, &goal, tg, REACH_TOL, NULL);
    }
    printf("  sdls      limited chain: %d/20 in-limit targets reached\n", ok);
    CHECK_MSG(ok >= 16, "limited chain: %d / 20 in-limit targets reached (need 16: 80 %%, limits "
                     "create local minima)", ok);
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
}

/* ---- null space ------------------------------------------------------------------------- */

/* Trials 20..23 are a straight chain at rest: a singular Jacobian (no motion along the chain),
 * where the pinv step leaves its Cholesky fast path for the SVD (ik.c, pinv_cholesky) -- both
 * paths must give a null-space term with J h = 0. */
static void test_null_space_term_leaves_the_primary_task_alone(void)
{
    for (int trial = 0; trial < 24; trial++) {
        size_t nb = 3 + (size_t)(trial % 4) * 3; /* 3, 6, 9, 12 joints: 9..36 DOFs, 3 or 6 rows */
        int straight = trial >= 20;
        mr_skel *s = straight ? fx_chain(nb, 0.0) : build_chain(nb, NULL);
        if (trial % 5 == 0) { /* stiffness changes the column weights: still in the null space */
            mr_joint_def j = mr_joint_def_default();
            j.stiffness[0] = 0.5, j.stiffness[2] = 0.9;
            mr_skel_set_joint(s, 0, &j);
        }
        mr_ik_goal goal = mr_ik_goal_default();
        goal.bone = (int)nb - 1;
        goal.use_rotation = trial % 2;
        mr_ik *ik = NULL;
        mr_ik_create(s, 1, &goal, &ik, NULL);
        size_t nA = mr_ik_active_dof_count(ik);
        double pose[MAXB * 10], pref[MAXB * 10], tg[10], h[MAXB * 3], J[6 * MAXB * 3],
            mats[MAXB * 16];
        if (straight)
            rest_pose(nb, pose);
        else
            random_pose(nb, pose, 1.0);
        random_pose(nb, pref, 1.0);
        rest_pose(1, tg); /* a unit quaternion at 3..6 */
        tg[0] = 1.0, tg[1] = 2.0, tg[2] = 0.5;
        mr_status st = mr_ik_null_space_term(ik, tg, pose, pref, 1.0, h);
        CHECK_MSG(st == MR_OK, "null space term status %s", mr_status_str(st));
        mr_skel_fk(s, pose, mats);
        size_t eb = nb - 1;
        double loc[3] = {0, mr_skel_length(s, eb), 0};
        unsigned char orient = (unsigned char)goal.use_rotation;
        size_t rows = mr_skel_jacobian(s, pose, mats, 1, &eb, loc, &orient, nA, mr_ik_active_dofs(ik), J);
        double jh = 0.0, nh = 0.0, nj = 0.0;
        for (size_t c = 0; c < nA; c++)
            nh += h[c] * h[c];
        for (size_t r = 0; r < rows; r++) {
            double v = 0.0;
            for (size_t c = 0; c < nA; c++) {
                v += J[nA * r + c] * h[c];
                nj += J[nA * r + c] * J[nA * r + c];
            }
            jh = fmax(jh, fabs(v));
        }
        nh = sqrt(nh), nj = sqrt(nj);
        CHECK_MSG(nh > 1e-3, "null-space term is not trivially zero (|h| = %g)", nh);
        /* rounding: SVD of a ~|J| matrix gives a projector accurate to ~1e-15 |J|; 1e-12 margin */
        CHECK_MSG(jh <= 1e-12 * nj * nh, "|J h_null| = %g vs |J||h| = %g", jh, nj * nh);
        mr_ik_destroy(ik);
        mr_skel_destroy(s);
    }
}

static void test_preferred_pose_pulls_the_redundant_dofs(void)
{
    /* a 6-joint chain reaching a point has 15 redundant DOFs: with prefer = the pose that made the
     * target, the solution ends closer to that pose than without, in most trials */
    mr_skel *s = build_chain(6, NULL);
    mr_ik_goal goal;
    mr_ik *ik = ik_for_tip(s, 5, &goal);
    int closer = 0, conv = 0, trials = 20;
    for (int t = 0; t < trials; t++) {
        double truth[60], start[60], a[60], b[60], tg[10];
        random_pose(6, truth, 0.5);
        targets_from_pose(s, truth, 1, &goal, tg);
        random_pose(6, start, 0.5);
        memcpy(a, start, sizeof a);
        memcpy(b, start, sizeof b);
        mr_ik_opts o = mr_ik_opts_default();
        o.method = MR_IK_PINV;
        mr_ik_result ra, rb;
        mr_ik_solve(ik, tg, a, &o, &ra, NULL);
        o.prefer = MR_IK_PREFER_POSE;
        o.prefer_pose = truth;
        o.prefer_weight = 0.5;
        mr_ik_solve(ik, tg, b, &o, &rb, NULL);
        conv += rb.converged && reached(s, b, 1, &goal, tg, REACH_TOL, NULL);
        double da = 0, db = 0;
        for (int bone = 0; bone < 6; bone++) {
            da += quat_angle(a + 10 * bone + 3, truth + 10 * bone + 3);
            db += quat_angle(b + 10 * bone + 3, truth + 10 * bone + 3);
        }
        closer += db <= da;
    }
    CHECK_MSG(conv == trials, "secondary task: %d/%d converged (it must not hurt the primary task)",
              conv, trials);
    CHECK_MSG(closer >= trials * 8 / 10, "secondary task: closer to the preferred pose in %d/%d",
              closer, trials);
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
}

int main(void)
{
    test_limits_never_violated_after_a_solve();
    test_null_space_term_leaves_the_primary_task_alone();
    test_preferred_pose_pulls_the_redundant_dofs();
    return CHECK_SUMMARY();
}
