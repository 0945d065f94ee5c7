/* SPDX-License-Identifier: GPL-3.0-or-later */
/* test_ik_stretch.c -- Rigify's stiff stretch (ik_stretch 0.1 on every chain bone: a stretch DOF
 * of stiffness 1 - 0.1^2 = 0.99, as Blender) must reach targets beyond the rigid reach within the
 * default iterations (RIGIFY_NOTES.md, cause 2: 100 iterations reached 12 of 20 Rigify frames,
 * 2000 all of them), and must stay stiff where the rotations can do the job (Blender's meaning of
 * stiffness: a stiff DOF moves last). Judged by FK of the answer (ik_oracle.h). */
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

#define IK_STRETCH 0.1 /* Rigify's ik_stretch on its limb chains */

/* Out-of-reach targets, 5-40 % beyond the rigid reach (the sum of the bone lengths: the chain
 * root's head is fixed), every direction: pinv, dls and sdls with the default options and no
 * restarts (the convergence of one attempt is what is measured) must reach every one within
 * tol. (CCD gets the same stretch before each sweep but, first-order, ends 1.5e-3 .. 4e-3 of the
 * chain short of these targets after its default 100 sweeps: not asserted.) The stretch the answer uses must be at least what the distance needs. */
static void test_stiff_stretch_reaches_beyond_the_rigid_reach(void)
{
    static const int methods[3] = {MR_IK_PINV, MR_IK_DLS, MR_IK_SDLS};
    for (size_t n = 2; n <= 3; n++) {
        for (int hinge = 0; hinge < 2; hinge++) {
            for (int mi = 0; mi < 3; mi++) {
                int trials = 100, conv = 0, worst_it = 0, short_stretch = 0;
                double worst_err = 0.0, it_sum = 0.0;
                for (int t = 0; t < trials; t++) {
                    double len[3] = {0.6 + 0.8 * urand(), 0.6 + 0.8 * urand(), 0.6 + 0.8 * urand()};
                    mr_skel *s = limb_skel(n, len, 0.2 + 0.6 * urand(), hinge, IK_STRETCH);
                    CHECK_MSG(s != NULL, "limb skeleton");
                    if (!s)
                        return;
                    mr_ik_goal goal = mr_ik_goal_default();
                    goal.bone = (int)n - 1;
                    mr_ik *ik = NULL;
                    CHECK_STATUS(mr_ik_create(s, 1, &goal, &ik, NULL), MR_OK);
                    double L = 0.0, d[3], tg[10] = {0}, pose[30];
                    for (size_t i = 0; i < n; i++)
                        L += len[i];
                    random_dir(d);
                    double far = L * (1.05 + 0.35 * urand());
                    for (int k = 0; k < 3; k++)
                        tg[k] = far * d[k];
                    tg[3] = 1.0;
                    rest_pose(n, pose);
                    mr_ik_opts o = mr_ik_opts_default();
                    o.analytic = 0; /* the iterative step (not the closed form) */
                    o.method = methods[mi];
                    o.restarts = 0;
                    mr_ik_result r;
                    CHECK_STATUS(mr_ik_solve(ik, tg, pose, &o, &r, NULL), MR_OK);
                    int ok = reached(s, pose, 1, &goal, tg, REACH_TOL, NULL);
                    conv += ok;
                    worst_err = fmax(worst_err, r.pos_err / L);
                    worst_it = r.iterations > worst_it ? r.iterations : worst_it;
                    it_sum += r.iterations;
                    /* a chain whose every bone is scaled by at most f reaches at most f L; bone
                     * i's own factor is the product of the basis scales down to it (the skeleton
                     * divides a parent's stretch out of its child's basis) */
                    double fmax_s = 0.0, f = 1.0;
                    for (size_t i = 0; i < n; i++) {
                        f *= pose[10 * i + 8];
                        fmax_s = fmax(fmax_s, f);
                    }
                    short_stretch += ok && fmax_s * L < far * (1.0 - 1e-9);
                    mr_ik_destroy(ik);
                    mr_skel_destroy(s);
                }
                printf("  stretch 0.1, %zu bones, %s, %-4s: %d/%d reached 5-40 %% beyond the reach, "
                       "iterations mean %.1f max %d, worst error %.2e of the chain\n",
                       n, hinge ? "hinges" : "spherical", mr_ik_method_name(methods[mi]), conv, trials,
                       it_sum / trials, worst_it, worst_err);
                CHECK_MSG(conv == trials, "stiff stretch %zu bones %s: %d/%d reached", n,
                          mr_ik_method_name(methods[mi]), conv, trials);
                CHECK_MSG(short_stretch == 0, "%d answers reach with less stretch than the distance needs",
                          short_stretch);
            }
        }
    }
}

/* Inside the reach the stiff stretch DOFs are nearly left alone: the rotations do the job and the
 * least-norm step in the weighted coordinates moves a DOF of weight 0.01 ~1e-4 as much as a free
 * one. The same targets solved with the stretch left out (use_stretch = 0) are the reference: the
 * bones' scales stay within 1 % of 1, while a stiffness lost in the step bound (a stretch step
 * as free as a rotation) would spread the error over the scales too. */
static void test_stiff_stretch_stays_stiff_in_reach(void)
{
    int trials = 100, conv = 0;
    double worst = 0.0;
    for (int t = 0; t < trials; t++) {
        double len[3] = {0.6 + 0.8 * urand(), 0.6 + 0.8 * urand(), 0.6 + 0.8 * urand()};
        mr_skel *s = limb_skel(2, len, 0.2 + 0.6 * urand(), t % 2, IK_STRETCH);
        if (!s)
            return;
        mr_ik_goal goal = mr_ik_goal_default();
        goal.bone = 1;
        mr_ik *ik = NULL;
        mr_ik_create(s, 1, &goal, &ik, NULL);
        double L = len[0] + len[1], lo = fabs(len[0] - len[1]), d[3], tg[10] = {0}, pose[20];
        random_dir(d);
        double dist = lo + (L - lo) * (0.2 + 0.6 * urand());
        for (int k = 0; k < 3; k++)
            tg[k] = dist * d[k];
        tg[3] = 1.0;
        rest_pose(2, pose);
        mr_ik_opts o = mr_ik_opts_default();
        o.analytic = 0; /* the iterative step is what this tests */
        mr_ik_result r;
        mr_ik_solve(ik, tg, pose, &o, &r, NULL);
        conv += reached(s, pose, 1, &goal, tg, REACH_TOL, NULL);
        double f = 1.0; /* bone i's own factor: the product of the basis scales down to it */
        for (int i = 0; i < 2; i++) {
            f *= pose[10 * i + 8];
            worst = fmax(worst, fabs(f - 1.0));
        }
        mr_ik_destroy(ik);
        mr_skel_destroy(s);
    }
    printf("  stretch 0.1 in reach: %d/%d reached, largest scale change %.2e\n", conv, trials, worst);
    CHECK_MSG(conv == trials, "in reach: %d/%d", conv, trials);
    CHECK_MSG(worst < 1e-2, "in reach the stiff stretch moved by %g", worst);
}

int main(void)
{
    (void)fx_chain; /* ik_oracle.h brings the fixtures; this program builds its own limbs */
    printf("test_ik_stretch\n");
    test_stiff_stretch_reaches_beyond_the_rigid_reach();
    test_stiff_stretch_stays_stiff_in_reach();
    return CHECK_SUMMARY();
}
