/* SPDX-License-Identifier: GPL-3.0-or-later */
/* test_ik_goals.c -- what a goal adds to a solve: poles (the chain plane), stretch, stiffness,
 * influence, point effectors. Judged by FK of the answer (ik_oracle.h). */
#define _POSIX_C_SOURCE 199309L /* clock_gettime: the per-frame times against the call's own */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "check.h"
#include "ik.h"
#include "ik_internal.h"
#include "rotation.h"
#include "skeleton.h"
#include "ik_oracle.h"

/* ---- poles, stretch, stiffness, influence ----------------------------------------------- */

static void test_pole_puts_the_root_x_axis_in_the_pole_plane(void)
{
    mr_skel *s = build_chain(2, NULL);
    double angles[3] = {0.0, 0.7, -1.9};
    for (int ai = 0; ai < 3; ai++) {
        mr_ik_goal goal = mr_ik_goal_default();
        goal.bone = 1;
        goal.use_pole = 1;
        goal.pole_angle = angles[ai];
        mr_ik *ik = NULL;
        mr_ik_create(s, 1, &goal, &ik, NULL);
        mr_ik_opts o = mr_ik_opts_default();
        o.analytic = 0; /* the iterative pole path (ik_pole.c) is what this tests */
        double worst = 0.0;
        int conv = 0;
        for (int t = 0; t < 10; t++) {
            double truth[20], pose[20], tg[10];
            random_pose(2, truth, 1.0);
            targets_from_pose(s, truth, 1, &goal, tg);
            for (int i = 0; i < 3; i++)
                tg[7 + i] = srand1() * 3.0;
            rest_pose(2, pose);
            mr_ik_result r;
            mr_ik_solve(ik, tg, pose, &o, &r, NULL);
            conv += reached(s, pose, 1, &goal, tg, REACH_TOL, NULL);
            double mats[32];
            mr_skel_fk(s, pose, mats); /* the root's axes are normalized: rest is rigid, scale 1 */
            const double *M = mats;
            double oo[3] = {M[3], M[7], M[11]}, x[3], z[3];
            for (int i = 0; i < 3; i++) {
                x[i] = M[4 * i], z[i] = M[4 * i + 2];
            }
            double u[3], dir[3], pv[3], tip[3];
            tail_of(s, pose, 1, tip);
            for (int i = 0; i < 3; i++) {
                u[i] = x[i] * cos(angles[ai]) + z[i] * sin(angles[ai]);
                dir[i] = tip[i] - oo[i];
                pv[i] = tg[7 + i] - oo[i];
            }
            double nd = sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
            for (int i = 0; i < 3; i++)
                dir[i] /= nd;
            double ud = u[0] * dir[0] + u[1] * dir[1] + u[2] * dir[2];
            double pd = pv[0] * dir[0] + pv[1] * dir[1] + pv[2] * dir[2];
            double up[3], pp[3];
            for (int i = 0; i < 3; i++) {
                up[i] = u[i] - ud * dir[i];
                pp[i] = pv[i] - pd * dir[i];
            }
            /* atan2(|a x b|, a.b): acos of a cosine near 1 cannot resolve below ~2e-8 */
            double cr[3] = {up[1] * pp[2] - up[2] * pp[1], up[2] * pp[0] - up[0] * pp[2],
                            up[0] * pp[1] - up[1] * pp[0]};
            double a = atan2(sqrt(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]),
                             up[0] * pp[0] + up[1] * pp[1] + up[2] * pp[2]);
            worst = fmax(worst, a);
        }
        printf("  pole angle %+.1f: worst angle between turned root X and the pole %.2e rad\n",
               angles[ai], worst);
        CHECK_MSG(conv == 10, "pole: %d/10 converged", conv);
        /* the final turn about the root->tip line makes it exact: rounding only */
        CHECK_MSG(worst < 1e-9, "pole angle %g: X axis off the pole plane by %g rad", angles[ai], worst);
        mr_ik_destroy(ik);
    }
    mr_skel_destroy(s);
}

/* The chain plane (root head, second bone's head, tip) normal of a 2-bone chain. */
static void chain_plane(const mr_skel *s, const double *pose, double n[3])
{
    double mats[32], tip[3];
    mr_skel_fk(s, pose, mats);
    tail_of(s, pose, 1, tip);
    double a[3] = {mats[3], mats[7], mats[11]}, b[3] = {mats[16 + 3], mats[16 + 7], mats[16 + 11]};
    double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v[3] = {tip[0] - a[0], tip[1] - a[1], tip[2] - a[2]};
    n[0] = u[1] * v[2] - u[2] * v[1], n[1] = u[2] * v[0] - u[0] * v[2], n[2] = u[0] * v[1] - u[1] * v[0];
    double l = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    for (int i = 0; i < 3; i++)
        n[i] /= l;
}

/* Regression (tests/blender/test_compare_ik.py, prefer PREVIOUS): a 2-bone arm with a moving pole,
 * baked with the secondary task pulling to the previous frame (or to rest), must bend in the
 * plane the pole gives, i.e. the plane it bends in without a secondary task. Before the fix the
 * pull undid the pre-solve pole turn in the null space (the root's twist about its own Y moves no
 * effector but carries the X axis the pole is about), and the final pole turn then swung the
 * chain into a plane ~30 degrees off (Blender's own IK agrees with the NONE plane within a few
 * degrees). The arm is Blender's: the rest matrices of upper (0,0,0)->(0,1,0.05), roll 0.3, and
 * lower ->(0,2,0), roll -0.2, connected, as Blender computes them (float32). */
static void test_pole_and_secondary_task_agree_on_the_chain_plane(void)
{
    static const double rest[32] = {
        0.95533651113510132, 0, 0.29552018642425537, 0,
        0.01475757360458374, 0.99875229597091675, -0.047707229852676392, 0,
        -0.2951514720916748, 0.049937617033720016, 0.95414465665817261, 0,
        0, 0, 0, 1,
        0.98006659746170044, -1.862645149230957e-09, -0.19866937398910522, 0,
        0.0099210701882839203, 0.99875229597091675, 0.048942167311906815, 0.99999994039535522,
        0.19842150807380676, -0.049937613308429718, 0.9788438081741333, 0.049999997019767761,
        0, 0, 0, 1};
    static const int parents[2] = {-1, 0};
    static const double len[2] = {1.0012491941452026, 1.0012491941452026};
    static const unsigned flags[2] = {0, MR_BONE_CONNECTED};
    mr_skel_def def = {2, parents, rest, len, flags, NULL};
    mr_skel *s = NULL;
    CHECK_MSG(mr_skel_create(&def, &s, NULL) == MR_OK, "arm skeleton");
    if (!s)
        return;
    mr_joint_def j = mr_joint_def_default();
    j.kind = MR_JOINT_SPHERICAL;
    mr_skel_set_joint(s, 0, &j);
    mr_skel_set_joint(s, 1, &j);
    mr_ik_goal goal = mr_ik_goal_default();
    goal.bone = 1;
    goal.use_pole = 1;
    mr_ik *ik = NULL;
    CHECK_MSG(mr_ik_create(s, 1, &goal, &ik, NULL) == MR_OK, "arm workspace");
    /* target and pole keyed at frames 1, 6, 12 (the Blender test's keys), linear in between */
    static const double keys[3][7] = {{1, 0.3, 1.4, 0.2, 0.0, 1.0, 2.0},
                                      {6, -0.4, 1.2, 0.6, 1.5, 1.0, 1.0},
                                      {12, 0.5, 1.6, -0.3, -1.0, 0.8, 1.5}};
    enum { N = 12 };
    double tg[N * 10], base[20], outp[3][N * 20], outq[N * 8];
    for (int k = 0; k < N; k++) {
        double f = k + 1;
        int seg = f <= 6 ? 0 : 1;
        double u = (f - keys[seg][0]) / (keys[seg + 1][0] - keys[seg][0]);
        double *t = tg + 10 * k;
        memset(t, 0, 10 * sizeof(double));
        t[3] = 1.0;
        for (int i = 0; i < 3; i++) {
            t[i] = keys[seg][1 + i] + u * (keys[seg + 1][1 + i] - keys[seg][1 + i]);
            t[7 + i] = keys[seg][4 + i] + u * (keys[seg + 1][4 + i] - keys[seg][4 + i]);
        }
    }
    rest_pose(2, base);
    const int prefs[3] = {MR_IK_PREFER_NONE, MR_IK_PREFER_PREVIOUS, MR_IK_PREFER_REST};
    for (int pi = 0; pi < 3; pi++) {
        mr_ik_opts o = mr_ik_opts_default();
        o.prefer = prefs[pi];
        mr_ik_summary sum;
        CHECK_MSG(mr_ik_solve_frames(ik, N, tg, 1, base, outq, outp[pi], NULL, &o, &sum, NULL) == MR_OK,
                  "arm bake");
        CHECK_MSG(sum.converged == N, "prefer %d: %zu/%d frames converged", prefs[pi], sum.converged, N);
    }
    /* the oracle of REST: every frame solved alone from the rest pose, no secondary task (what
     * Blender's IK does: it starts each frame from the rest pose) */
    double alone[N * 20];
    for (int k = 0; k < N; k++) {
        mr_ik_opts o = mr_ik_opts_default();
        rest_pose(2, alone + 20 * k);
        mr_ik_solve(ik, tg + 10 * k, alone + 20 * k, &o, NULL, NULL);
    }
    for (int pi = 1; pi < 3; pi++) {
        double worst = 0.0;
        for (int k = 0; k < N; k++) {
            double a[3], b[3];
            chain_plane(s, pi == 1 ? outp[0] + 20 * k : alone + 20 * k, a);
            chain_plane(s, outp[pi] + 20 * k, b);
            double c = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
            worst = fmax(worst, acos(c > 1.0 ? 1.0 : c) * 180.0 / MR_PI);
        }
        printf("  pole + prefer %s: worst chain-plane angle to %s %.3f deg\n",
               pi == 1 ? "previous" : "rest", pi == 1 ? "prefer none" : "solving alone from rest", worst);
        /* The pole fixes the root's X axis; the spherical elbow's bend direction about it is
         * still free, so a warm-started bake and a solve from rest may tilt the plane by a
         * little (REST pulls the warm start towards rest but not all the way: ~1 degree here).
         * The bug was 40 (previous) and 140 (rest) degrees; 0.5 and 2 degrees bound what the
         * pull may legitimately change, below the 3 degrees the Blender comparison allows. */
        double allow = pi == 1 ? 0.5 : 2.0;
        CHECK_MSG(worst < allow, "pole + prefer %d: chain plane %.2f deg off the pole's", prefs[pi], worst);
    }
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
}

static void test_stretch_reaches_beyond_the_rest_length(void)
{
    mr_skel *s = fx_chain(2, 0.0);
    mr_joint_def j = mr_joint_def_default();
    j.stretch = 1.0;
    mr_skel_set_joint(s, 0, &j);
    mr_skel_set_joint(s, 1, &j);
    mr_ik_goal goal = mr_ik_goal_default();
    goal.bone = 1;
    mr_ik *ik = NULL;
    mr_status st = mr_ik_create(s, 1, &goal, &ik, NULL);
    CHECK_MSG(st == MR_OK && mr_ik_active_dof_count(ik) == 8, "stretch DOFs active (%zu)",
              mr_ik_active_dof_count(ik));
    double pose[20], tg[10] = {1.2, 2.2, 0.3, 1, 0, 0, 0, 0, 0, 0}; /* |.| = 2.52 > 2 */
    rest_pose(2, pose);
    mr_ik_opts o = mr_ik_opts_default();
    o.method = MR_IK_DLS;
    mr_ik_result r;
    mr_ik_solve(ik, tg, pose, &o, &r, NULL);
    CHECK_MSG(reached(s, pose, 1, &goal, tg, REACH_TOL, NULL), "stretch: reached (err %g)", r.pos_err);
    mr_ik_destroy(ik);
    goal.use_stretch = 0;
    mr_ik_create(s, 1, &goal, &ik, NULL);
    CHECK_MSG(mr_ik_active_dof_count(ik) == 6, "use_stretch = 0 leaves the stretch DOFs out");
    rest_pose(2, pose);
    o.method = MR_IK_PINV; /* DLS creeps to the workspace boundary (damped singular direction) */
    mr_ik_solve(ik, tg, pose, &o, &r, NULL);
    CHECK_MSG(!r.converged && fabs(r.pos_err - (sqrt(1.44 + 4.84 + 0.09) - 2.0)) < 1e-6,
              "no stretch: closest reachable (err %g)", r.pos_err);
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
}

static void test_stiff_dof_moves_less(void)
{
    int less = 0, trials = 20;
    for (int t = 0; t < trials; t++) {
        mr_skel *s = build_chain(3, NULL);
        mr_skel *s2 = NULL;
        (void)s2;
        mr_ik_goal goal = mr_ik_goal_default();
        goal.bone = 2;
        double truth[30], pose[30], tg[10];
        random_pose(3, truth, 0.6);
        targets_from_pose(s, truth, 1, &goal, tg);
        mr_ik *ik = NULL;
        mr_ik_opts o = mr_ik_opts_default();
        o.method = MR_IK_PINV;
        mr_ik_create(s, 1, &goal, &ik, NULL);
        rest_pose(3, pose);
        mr_ik_solve(ik, tg, pose, &o, NULL, NULL);
        double id[4] = {1, 0, 0, 0};
        double free_turn = quat_angle(pose + 3, id);
        mr_ik_destroy(ik);
        mr_joint_def j = mr_joint_def_default();
        j.stiffness[0] = j.stiffness[1] = j.stiffness[2] = 0.9;
        mr_skel_set_joint(s, 0, &j);
        mr_ik_create(s, 1, &goal, &ik, NULL);
        rest_pose(3, pose);
        mr_ik_result r;
        mr_ik_solve(ik, tg, pose, &o, &r, NULL);
        double stiff_turn = quat_angle(pose + 3, id);
        less += stiff_turn < free_turn && r.converged;
        mr_ik_destroy(ik);
        mr_skel_destroy(s);
    }
    CHECK_MSG(less >= trials * 8 / 10, "a stiff root turns less (and still converges) in %d/%d", less,
              trials);
}

static void test_influence_blends_the_target_from_the_start(void)
{
    mr_skel *s = build_chain(3, NULL);
    mr_ik_goal goal = mr_ik_goal_default();
    goal.bone = 2;
    goal.influence = 0.0;
    mr_ik *ik = NULL;
    mr_ik_create(s, 1, &goal, &ik, NULL);
    double pose[30], start[30], tg[10] = {2, 1, 0, 1, 0, 0, 0, 0, 0, 0};
    random_pose(3, pose, 0.5);
    memcpy(start, pose, sizeof pose);
    mr_ik_opts o = mr_ik_opts_default();
    mr_ik_result r;
    mr_ik_solve(ik, tg, pose, &o, &r, NULL);
    CHECK_MSG(memcmp(pose, start, sizeof pose) == 0 && r.converged && r.iterations == 0,
              "influence 0: nothing moves");
    mr_ik_destroy(ik);
    goal.influence = 0.5;
    mr_ik_create(s, 1, &goal, &ik, NULL);
    double p0[3], p1[3];
    tail_of(s, start, 2, p0);
    double truth[30];
    random_pose(3, truth, 0.5);
    targets_from_pose(s, truth, 1, &goal, tg);
    mr_ik_solve(ik, tg, pose, &o, &r, NULL);
    tail_of(s, pose, 2, p1);
    double mid[3] = {0.5 * (p0[0] + tg[0]), 0.5 * (p0[1] + tg[1]), 0.5 * (p0[2] + tg[2])};
    CHECK_MSG(dist3(p1, mid) < REACH_TOL, "influence 0.5: tip at the midpoint (off by %g)", dist3(p1, mid));
    mr_ik_destroy(ik);
    mr_skel_destroy(s);
}

static void test_point_effector_equals_the_tail_effector(void)
{
    mr_skel *s = build_chain(4, NULL);
    mr_ik_goal a = mr_ik_goal_default(), b;
    a.bone = 3;
    b = a;
    b.use_tail = 0;
    b.use_point = 1;
    b.point[0] = 0.0, b.point[1] = mr_skel_length(s, 3), b.point[2] = 0.0;
    mr_ik *ia = NULL, *ib = NULL;
    mr_ik_create(s, 1, &a, &ia, NULL);
    mr_ik_create(s, 1, &b, &ib, NULL);
    CHECK_MSG(mr_ik_active_dof_count(ia) == mr_ik_active_dof_count(ib), "point goal: same chain");
    double truth[40], pa[40], pb[40], tg[10];
    random_pose(4, truth, 0.7);
    targets_from_pose(s, truth, 1, &a, tg);
    rest_pose(4, pa);
    rest_pose(4, pb);
    mr_ik_opts o = mr_ik_opts_default();
    mr_ik_solve(ia, tg, pa, &o, NULL, NULL);
    mr_ik_solve(ib, tg, pb, &o, NULL, NULL);
    CHECK_MSG(memcmp(pa, pb, sizeof pa) == 0, "point (0, length, 0) solves exactly as the tail");
    mr_ik_destroy(ia);
    mr_ik_destroy(ib);
    /* orientation weight 0: no orientation rows, converges on position alone */
    a.use_rotation = 1;
    a.orient_weight = 0.0;
    mr_ik_create(s, 1, &a, &ia, NULL);
    tg[3] = 0.0, tg[4] = 1.0, tg[5] = 0.0, tg[6] = 0.0; /* some other orientation */
    rest_pose(4, pa);
    mr_ik_result r;
    mr_ik_solve(ia, tg, pa, &o, &r, NULL);
    CHECK_MSG(r.converged && r.orient_err == 0.0, "orient_weight 0: position only (conv %d)", r.converged);
    mr_ik_destroy(ia);
    mr_skel_destroy(s);
}

int main(void)
{
    test_pole_puts_the_root_x_axis_in_the_pole_plane();
    test_pole_and_secondary_task_agree_on_the_chain_plane();
    test_stretch_reaches_beyond_the_rest_length();
    test_stiff_dof_moves_less();
    test_influence_blends_the_target_from_the_start();
    test_point_effector_equals_the_tail_effector();
    return CHECK_SUMMARY();
}
