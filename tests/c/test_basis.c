/* SPDX-License-Identifier: GPL-3.0-or-later */
/* test_basis.c -- mr_skel_basis_from_matrices (inverse FK, fk.c): the round trip through the
 * reference FK of skeleton_oracle.h on random trees with every flag and inherit-scale mode;
 * Blender's own pose_bone.matrix (skeleton_blender_cases.h) turned into a basis whose FK gives it
 * back; float32 column-major input (Blender's storage); a subset through rows; the validation
 * (nothing written on failure, the culprit named).
 * Final line: "N passed, N failed". */
#include "check.h"
#include "mr_math.h"
#include "skeleton.h"
#include "skeleton_internal.h"
#include "skeleton_blender_cases.h"
#include "skeleton_oracle.h"

/* Double round trip: inverse and forward agree to a few hundred ulps of the coordinates
 * (errors compound down trees up to 12 deep); 1e-9 still catches any wrong case (1e-3+). */
#define ROUND_TRIP_TOL 1e-9
/* Blender's matrices are float32 (6e-8 relative a number); their inverse FK and marey's FK of it
 * give them back within a few float32 ulps of the rig's size: 1e-6 of it. */
#define BLENDER_REL_TOL 1e-6

static void test_round_trip_random_trees_every_flag_and_mode(void)
{
    double worst = 0.0;
    for (int trial = 0; trial < 300; trial++) {
        tree t;
        size_t n = 1 + (size_t)irand(12);
        rand_tree(&t, n, MR_BONE_FLAGS_ALL, 1);
        mr_skel *s = make_skel(&t);
        enum { F = 2 };
        double pose[F * 12 * 10], mats[F * 12 * 16], base[F * 12 * 10], again[12 * 16], res = -1;
        size_t bones[12];
        for (int k = 0; k < F; k++) {
            rand_pose(n, pose + k * n * 10, trial % 3);
            ref_fk(n, t.parents, t.rest, t.flags, t.modes, pose + k * n * 10, mats + k * n * 16);
        }
        rest_pose(F * n, base);
        for (size_t b = 0; b < n; b++) bones[b] = b;
        mr_status st = mr_skel_basis_from_matrices(s, F, NULL, mats, 0, n, n, bones, NULL, base,
                                                   &res, NULL, NULL);
        EXPECT(st == MR_OK, "trial %d: status %d", trial, (int)st);
        for (int k = 0; k < F; k++) {
            ref_fk(n, t.parents, t.rest, t.flags, t.modes, base + k * n * 10, again);
            double d = max_diff(16 * n, again, mats + k * n * 16);
            if (d > worst) worst = d;
            EXPECT(d < ROUND_TRIP_TOL, "trial %d frame %d: FK of the basis off by %.3g", trial, k, d);
        }
        EXPECT(res >= 0.0 && res < ROUND_TRIP_TOL, "trial %d: residual %.3g", trial, res);
        mr_skel_destroy(s);
    }
    printf("  round trip on 300 random trees: worst %.2g\n", worst);
}

static void test_blender_pose_matrices_give_a_basis_whose_fk_is_blenders(void)
{
    size_t n_rigs = sizeof BLENDER_RIG_BONES / sizeof BLENDER_RIG_BONES[0], row = 0;
    double worst = 0.0;
    for (size_t k = 0; k < n_rigs; k++) {
        blender_rig g;
        read_blender_rig(k, &row, &g);
        size_t n = g.n, bones[8];
        double size = 0.0, base[8 * 10], out[8 * 16], res = -1;
        float colmajor[8 * 16];
        for (size_t i = 0; i < n; i++) {
            bones[i] = i;
            for (int c = 0; c < 3; c++) size = fmax(size, fabs(g.ref[16 * i + 4 * c + 3]));
            for (int r = 0; r < 4; r++)
                for (int c = 0; c < 4; c++) colmajor[16 * i + 4 * c + r] = (float)g.ref[16 * i + 4 * r + c];
        }
        mr_skel_def def = {n, g.par, g.rest, g.len, g.fl, g.md};
        mr_skel *s = NULL;
        if (mr_skel_create(&def, &s, NULL)) continue;
        rest_pose(n, base);
        mr_status st = mr_skel_basis_from_matrices(s, 1, colmajor, NULL, 1, n, n, bones, NULL, base,
                                                   &res, NULL, NULL);
        EXPECT(st == MR_OK, "Blender rig %zu: status %d", k, (int)st);
        mr_skel_fk(s, base, out);
        double d = max_diff(16 * n, out, g.ref) / size;
        if (d > worst) worst = d;
        EXPECT(d < BLENDER_REL_TOL, "Blender rig %zu: FK of the basis off by %.3g of the size", k, d);
        mr_skel_destroy(s);
    }
    printf("  Blender 3.4.1 pose_bone.matrix -> basis -> FK: %zu rigs, worst %.2g of the size\n",
           n_rigs, worst);
}

static void test_rows_subset_keeps_the_other_bones(void)
{
    tree t;
    rand_tree(&t, 6, 0, 0);
    mr_skel *s = make_skel(&t);
    double pose[60], mats[96], big[9 * 16], base[60], kept[30], again[96];
    rand_pose(6, pose, 2);
    ref_fk(6, t.parents, t.rest, t.flags, t.modes, pose, mats);
    for (int i = 0; i < 9 * 16; i++) big[i] = 0.0;
    size_t bones[3] = {0, 1, 2}, rows[3] = {8, 3, 5};
    for (int j = 0; j < 3; j++) memcpy(big + 16 * rows[j], mats + 16 * j, 16 * sizeof(double));
    memcpy(base, pose, sizeof pose);
    rest_pose(3, base);
    memcpy(kept, base + 30, sizeof kept);
    EXPECT(mr_skel_basis_from_matrices(s, 1, NULL, big, 0, 9, 3, bones, rows, base, NULL, NULL,
                                       NULL) == MR_OK, "rows subset");
    EXPECT(memcmp(kept, base + 30, sizeof kept) == 0, "an unlisted bone's basis changed");
    ref_fk(6, t.parents, t.rest, t.flags, t.modes, base, again);
    EXPECT(max_diff(96, again, mats) < ROUND_TRIP_TOL, "subset FK off by %.3g", max_diff(96, again, mats));
    mr_skel_destroy(s);
}

static void test_bad_input_writes_nothing_and_names_the_culprit(void)
{
    tree t;
    rand_tree(&t, 4, 0, 0);
    mr_skel *s = make_skel(&t);
    double pose[80], mats[128], base[80], before[80];
    rand_pose(8, pose, 0);
    ref_fk(4, t.parents, t.rest, t.flags, t.modes, pose, mats);
    ref_fk(4, t.parents, t.rest, t.flags, t.modes, pose + 40, mats + 64);
    size_t bones[4] = {0, 1, 2, 3}, unsorted[2] = {2, 1}, bf = 0, bb = 0;
    rest_pose(8, base);
    for (int b = 0; b < 8; b++) base[10 * b] = 1e-3 * b; /* loc only: still valid */
    memcpy(before, base, sizeof base);
    mats[64 + 16 * 2 + 5] = NAN;
    CHECK_STATUS(mr_skel_basis_from_matrices(s, 2, NULL, mats, 0, 4, 4, bones, NULL, base, NULL,
                                             &bf, &bb), MR_ERR_NONFINITE);
    CHECK(bf == 1 && bb == 2);
    CHECK(memcmp(before, base, sizeof base) == 0);
    mats[64 + 16 * 2 + 5] = 0.0;
    for (int c = 0; c < 3; c++) mats[64 + 16 * 3 + 4 * c] = 0.0; /* a zero X column */
    CHECK_STATUS(mr_skel_basis_from_matrices(s, 2, NULL, mats, 0, 4, 4, bones, NULL, base, NULL,
                                             &bf, &bb), MR_ERR_SINGULAR);
    CHECK(bf == 1 && bb == 3);
    CHECK(memcmp(before, base, sizeof base) == 0);
    CHECK_STATUS(mr_skel_basis_from_matrices(s, 2, NULL, mats, 0, 4, 2, unsorted, NULL, base, NULL,
                                             NULL, NULL), MR_ERR_ARG);
    CHECK_STATUS(mr_skel_basis_from_matrices(s, 2, NULL, NULL, 0, 4, 4, bones, NULL, base, NULL,
                                             NULL, NULL), MR_ERR_ARG);
    CHECK_STATUS(mr_skel_basis_from_matrices(s, 2, (const float *)mats, mats, 0, 4, 4, bones, NULL,
                                             base, NULL, NULL, NULL), MR_ERR_ARG);
    size_t far[1] = {4};
    CHECK_STATUS(mr_skel_basis_from_matrices(s, 2, NULL, mats, 0, 4, 1, far, NULL, base, NULL,
                                             NULL, NULL), MR_ERR_ARG);
    CHECK_STATUS(mr_skel_basis_from_matrices(s, 2, NULL, mats, 0, 3, 4, bones, NULL, base, NULL,
                                             NULL, NULL), MR_ERR_ARG); /* rows default to bones */
    CHECK_STATUS(mr_skel_basis_from_matrices(s, (size_t)-1 / 8, NULL, mats, 0, 4, 4, bones, NULL,
                                             base, NULL, NULL, NULL), MR_ERR_ARG); /* huge */
    base[10 + 3] = 0.0, base[10 + 4] = base[10 + 5] = base[10 + 6] = 0.0; /* zero quaternion */
    CHECK_STATUS(mr_skel_basis_from_matrices(s, 2, NULL, mats, 0, 4, 4, bones, NULL, base, NULL,
                                             &bf, &bb), MR_ERR_ZERO);
    CHECK(bf == 0 && bb == 1);
    CHECK_STATUS(mr_skel_basis_from_matrices(NULL, 2, NULL, mats, 0, 4, 4, bones, NULL, base, NULL,
                                             NULL, NULL), MR_ERR_ARG);
    CHECK_STATUS(mr_skel_basis_from_matrices(s, 0, NULL, mats, 0, 4, 4, bones, NULL, NULL, NULL,
                                             NULL, NULL), MR_OK);
    mr_skel_destroy(s);
}

int main(void)
{
    test_round_trip_random_trees_every_flag_and_mode();
    test_blender_pose_matrices_give_a_basis_whose_fk_is_blenders();
    test_rows_subset_keeps_the_other_bones();
    test_bad_input_writes_nothing_and_names_the_culprit();
    return CHECK_SUMMARY();
}
