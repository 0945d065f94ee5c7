/* SPDX-License-Identifier: GPL-3.0-or-later */
/* test_ik_restarts.c -- restarts with the default options (issue #9 item 4): a 7-joint arm with
 * limits (the KUKA iiwa's layout, tests/bench/iiwa.h: alternating twist +-170 and bend +-120
 * degrees, revolute) baked over 2000 frames of unrelated random reachable 6-D goals converges on
 * >= 99.9 % of the frames (the issue: 77 % without restarts), limits kept; among converged
 * restarts the one closest to the start pose is kept; no restart runs where none can help.
 * Judged by FK of the answers (ik_oracle.h), not by the solver's flags. */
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
#include "../bench/iiwa.h"

#define FRAMES 2000

/* joint angle of an iiwa bone's basis (a rotation about local z), in (-pi, pi] */
static double iiwa_angle(const double *bp) { return remainder(2.0 * atan2(bp[6], bp[3]), 2.0 * MR_PI); }

/* the flange (a point on bone 6) at the target within REACH_TOL, position and orientation: FK of
 * the answer, not the solver's flag */
static int flange_reached(const mr_skel *s, const double *pose, const double *tg)
{
    double mats[IIWA_N * 16], p[3], q[4];
    mr_skel_fk(s, pose, mats);
    mr_skel_point(mats, IIWA_FLANGE_BONE, IIWA_FLANGE_LOCAL, p);
    mr_mat4_to_quat_unchecked(mats + 16 * IIWA_FLANGE_BONE, q);
    return dist3(p, tg) <= REACH_TOL && quat_angle(q, tg + 3) <= REACH_TOL;
}

/* joint-space distance between two iiwa poses (radians, the 7 angles) */
static double iiwa_distance(const double *a, const double *b)
{
    double d2 = 0.0;
    for (int i = 0; i < IIWA_N; i++) {
        double d = remainder(iiwa_angle(a + 10 * i) - iiwa_angle(b + 10 * i), 2.0 * MR_PI);
        d2 += d * d;
    }
    return sqrt(d2);
}

static mr_ik *iiwa_ik(const mr_skel *s, mr_ik_goal *goal)
{
    *goal = mr_ik_goal_default();
    goal->bone = IIWA_FLANGE_BONE;
    goal->use_point = 1;
    memcpy(goal->point, IIWA_FLANGE_LOCAL, sizeof goal->point);
    goal->use_rotation = 1;
    mr_ik *ik = NULL;
    return mr_ik_create(s, 1, goal, &ik, NULL) == MR_OK ? ik : NULL;
}

/* targets of FK of random poses within the limits; truth (optional) keeps the poses */
static void iiwa_targets(const mr_skel *s, int n, uint64_t seed, double *tg, double *truth)
{
    for (int k = 0; k < n; k++) {
        double t[IIWA_N], pose[IIWA_N * 10], mats[IIWA_N * 16];
        iiwa_random_angles(&seed, t);
        iiwa_pose_from_angles(t, pose);
        if (truth)
            memcpy(truth + k * IIWA_N * 10, pose, sizeof pose);
        mr_skel_fk(s, pose, mats);
        double *g = tg + 10 * k;
        memset(g, 0, 10 * sizeof(double));
        mr_skel_point(mats, IIWA_FLANGE_BONE, IIWA_FLANGE_LOCAL, g);
        mr_mat4_to_quat_unchecked(mats + 16 * IIWA_FLANGE_BONE, g + 3);
    }
}

static void test_iiwa_random_goals_converge_with_the_defaults(void)
{
    mr_skel *s = NULL;
    CHECK_STATUS(iiwa_create(&s), MR_OK);
    mr_ik_goal goal;
    mr_ik *ik = s ? iiwa_ik(s, &goal) : NULL;
    CHECK_MSG(ik != NULL, "iiwa workspace");
    if (!ik)
        return;
    double *tg = malloc(sizeof(double) * FRAMES * 10), *outp = malloc(sizeof(double) * FRAMES * IIWA_N * 10);
    double *outq = malloc(sizeof(double) * FRAMES * IIWA_N * 4), base[IIWA_N * 10], zero[IIWA_N] = {0};
    iiwa_targets(s, FRAMES, 20261222, tg, NULL);
    iiwa_pose_from_angles(zero, base);
    for (int variant = 0; variant < 2; variant++) {
        mr_ik_opts o = mr_ik_opts_default(); /* the defaults, untouched (variant 1: no restarts) */
        if (variant)
            o.restarts = 0;
        mr_ik_summary sum;
        CHECK_STATUS(mr_ik_solve_frames(ik, FRAMES, tg, 1, base, outq, outp, NULL, &o, &sum, NULL), MR_OK);
        int solved = 0, in_limits = 1;
        for (int k = 0; k < FRAMES; k++) {
            const double *p = outp + (size_t)k * IIWA_N * 10;
            solved += flange_reached(s, p, tg + 10 * k);
            for (int i = 0; i < IIWA_N; i++)
                in_limits &= fabs(iiwa_angle(p + 10 * i)) <= IIWA_LIMIT_DEG[i] * MR_PI / 180.0 + 1e-12;
        }
        printf("  iiwa, %d unrelated random 6-D goals, %s (restarts %d): %d reached (%.2f %%), solver says %zu, "
               "%.1f iterations/frame\n", FRAMES, variant ? "no restarts" : "defaults", o.restarts, solved,
               100.0 * solved / FRAMES, sum.converged, sum.mean_iterations);
        CHECK_MSG(in_limits, "iiwa: a joint left its limits (%s)", variant ? "no restarts" : "defaults");
        if (!variant)
            CHECK_MSG(solved * 1000 >= FRAMES * 999, "iiwa defaults: %d/%d frames reached (< 99.9 %%)", solved,
                      FRAMES);
    }
    free(tg), free(outp), free(outq);
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
}

/* Single solves from a warm start far from the answer (the previous random goal's pose): with
 * restarts = k the solve runs a prefix of the same seeded attempt sequence (rest orientation,
 * then random poses), so once the rest-pose restart converges, the kept pose's distance to the
 * start can only fall from k = 1 to 2 to 3, and the defaults stop after three converged-or-not
 * attempts from the first converged restart: they must equal k = 3 exactly. The choice must
 * matter somewhere (a strictly closer pose than the first converged restart). */
static void test_restarts_keep_the_closest_converged_pose(void)
{
    mr_skel *s = NULL;
    CHECK_STATUS(iiwa_create(&s), MR_OK);
    mr_ik_goal goal;
    mr_ik *ik = s ? iiwa_ik(s, &goal) : NULL;
    if (!ik)
        return;
    enum { N = 400 };
    double *tg = malloc(sizeof(double) * N * 10), *truth = malloc(sizeof(double) * N * IIWA_N * 10);
    iiwa_targets(s, N, 99, tg, truth);
    int compared = 0, monotone = 1, same_as_3 = 1, closer = 0;
    for (int k = 1; k < N; k++) {
        const double *start = truth + (size_t)(k - 1) * IIWA_N * 10;
        double pose[4][IIWA_N * 10], d[4];
        int conv[4], first_rest = 0;
        for (int v = 0; v < 4; v++) {
            mr_ik_opts o = mr_ik_opts_default();
            if (v < 3)
                o.restarts = v + 1;
            memcpy(pose[v], start, sizeof pose[v]);
            mr_ik_result r;
            mr_ik_solve(ik, tg + 10 * k, pose[v], &o, &r, NULL);
            conv[v] = flange_reached(s, pose[v], tg + 10 * k);
            d[v] = iiwa_distance(pose[v], start);
            if (v == 0)
                first_rest = r.attempts == 2 && r.converged; /* warm start failed, rest converged */
        }
        if (!first_rest || !conv[1] || !conv[2] || !conv[3])
            continue;
        compared++;
        monotone &= d[1] <= d[0] && d[2] <= d[1];
        for (int i = 0; i < IIWA_N * 10; i++)
            same_as_3 &= pose[3][i] == pose[2][i];
        closer += d[2] < d[0];
    }
    printf("  restarts: %d solves whose warm start failed and whose rest-pose restart converged; a later "
           "restart was closer to the start in %d\n", compared, closer);
    CHECK_MSG(compared >= 20, "only %d solves to compare", compared);
    CHECK_MSG(monotone, "the kept pose got farther from the start with more restarts");
    CHECK_MSG(same_as_3, "the defaults did not stop after three attempts from the first converged restart");
    CHECK_MSG(closer > 0, "the choice among converged restarts never mattered");
    free(tg), free(truth);
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
}

/* A rigid chain (no stretch, no limits) with its target beyond the sum of its bone lengths: no
 * start pose can reach it, so no restart runs (attempts == 1 with the defaults) and the answer is
 * the straight chain pointing at the target. The same chain with its middle joint limited so
 * that a target inside the reach cannot be reached: restarts run (none can tell it apart). */
static void test_no_restarts_where_none_can_help(void)
{
    double len[2] = {1.0, 0.8};
    mr_skel *s = limb_skel(2, len, 0.4, 1, 0.0);
    mr_ik_goal goal = mr_ik_goal_default();
    goal.bone = 1;
    mr_ik *ik = NULL;
    CHECK_STATUS(mr_ik_create(s, 1, &goal, &ik, NULL), MR_OK);
    double tg[10] = {0.5, 2.0, 0.7, 1, 0, 0, 0, 0, 0, 0}, pose[20];
    double dist = sqrt(0.25 + 4.0 + 0.49);
    rest_pose(2, pose);
    mr_ik_opts o = mr_ik_opts_default();
    o.analytic = 0; /* the restarts of the iterative path (a two-bone chain would take the closed form) */
    mr_ik_result r;
    CHECK_STATUS(mr_ik_solve(ik, tg, pose, &o, &r, NULL), MR_OK);
    printf("  out of rigid reach: %d attempt(s), error %.6f (closest possible %.6f)\n", r.attempts, r.pos_err,
           dist - 1.8);
    CHECK_MSG(r.attempts == 1 && !r.converged, "out of reach: %d attempts", r.attempts);
    CHECK_NEAR(r.pos_err, dist - 1.8, 1e-6);
    mr_ik_destroy(ik);
    /* the hinge limited to [-0.1, 0.1] rad around its rest bend: the chain cannot fold, so a
     * target at half the reach is out of its workspace although inside the reach sphere */
    mr_joint_def j = mr_joint_def_default();
    j.kind = MR_JOINT_REVOLUTE;
    j.axis[0] = 1.0, j.axis[1] = j.axis[2] = 0.0;
    j.use_limit[0] = 1, j.limit_min[0] = -0.1, j.limit_max[0] = 0.1;
    CHECK_STATUS(mr_skel_set_joint(s, 1, &j), MR_OK);
    CHECK_STATUS(mr_ik_create(s, 1, &goal, &ik, NULL), MR_OK);
    double tg2[10] = {0.0, 0.9, 0.0, 1, 0, 0, 0, 0, 0, 0};
    rest_pose(2, pose);
    CHECK_STATUS(mr_ik_solve(ik, tg2, pose, &o, &r, NULL), MR_OK);
    printf("  inside the reach, outside the limits' workspace: %d attempts\n", r.attempts);
    CHECK_MSG(!r.converged && r.attempts == 1 + o.restarts, "limited: %d attempts, converged %d", r.attempts,
              r.converged);
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
}

int main(void)
{
    (void)fx_chain; /* ik_oracle.h brings the fixtures; this program builds its own chains */
    (void)iiwa_check_zero_height;
    printf("test_ik_restarts\n");
    test_no_restarts_where_none_can_help();
    test_restarts_keep_the_closest_converged_pose();
    test_iiwa_random_goals_converge_with_the_defaults();
    return CHECK_SUMMARY();
}
