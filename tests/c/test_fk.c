/* SPDX-License-Identifier: GPL-3.0-or-later */
/* test_fk.c -- Blender-exact FK of csrc/fk.c against the reference FK of skeleton_oracle.h, against
 * Blender's own pose_bone.matrix (skeleton_blender_cases.h), and against properties that need no
 * implementation at all (rest pose gives the rest matrices, connected bones ignore location,
 * hinge children keep their orientation, NONE drops the parent's scale, AVERAGE gives the cube
 * root of the volume, FIX_SHEAR leaves no shear and keeps the volume).
 * Final line: "N passed, N failed". */
#include "check.h"
#include "mr_math.h"
#include "skeleton.h"
#include "skeleton_internal.h"
#include "skeleton_blender_cases.h"
#include "skeleton_oracle.h"


/* Tolerance: both sides compute the same products in double; the reference uses a general inverse
 * and a different evaluation order, so they agree to a few hundred ulps of the coordinates (~1e-14
 * for trees this size); 1e-10 leaves margin and still catches any wrong case (errors of 1e-3+). */
#define FK_TOL 1e-10

static void test_fk_matches_reference_every_flag_and_mode(void)
{
    static double pose[40 * 10], a[40 * 16], b[40 * 16];
    double worst = 0;
    int fails = 0;
    for (int trial = 0; trial < 400; trial++) {
        tree t;
        rand_tree(&t, 2 + (size_t)irand(30), MR_BONE_FLAGS_ALL, 1);
        mr_skel *s = make_skel(&t);
        if (!s) return;
        rand_pose(t.n, pose, trial % 3);
        mr_status st = mr_skel_fk(s, pose, a);
        ref_fk(t.n, t.parents, t.rest, t.flags, t.modes, pose, b);
        double d = max_diff(16 * t.n, a, b);
        if (st != MR_OK || d > FK_TOL) fails++;
        if (d > worst) worst = d;
        mr_skel_destroy(s);
    }
    EXPECT(fails == 0, "fk vs reference: %d of 400 trees differ, worst %.3g", fails, worst);
}

/* Each mode alone on a deep chain, with non-uniform scales: a wrong mode shows clearly. */
static void test_fk_matches_reference_per_mode_chain(void)
{
    static double pose[40 * 10], a[40 * 16], b[40 * 16];
    for (int mode = 0; mode < MR_INHERIT_COUNT; mode++)
        for (unsigned fl = 0; fl < 8; fl++) {
            tree t;
            rand_tree(&t, 12, 0, 0);
            for (size_t i = 0; i < t.n; i++) {
                t.parents[i] = (int)i - 1;
                t.modes[i] = mode;
                t.flags[i] = i ? fl : 0;
            }
            mr_skel *s = make_skel(&t);
            if (!s) return;
            rand_pose(t.n, pose, 2);
            EXPECT(mr_skel_fk(s, pose, a) == MR_OK, "fk status");
            ref_fk(t.n, t.parents, t.rest, t.flags, t.modes, pose, b);
            double d = max_diff(16 * t.n, a, b);
            EXPECT(d <= FK_TOL, "mode %d flags %u: fk vs reference %.3g", mode, fl, d);
            mr_skel_destroy(s);
        }
}

/* Blender itself as the oracle (skeleton_blender_cases.h): 40 random rigs evaluated by Blender 3.4.1,
 * every flag, inherit-scale and rotation mode. Blender works in float32, so agreement is ~1e-7 of the
 * rig's size; issue #4 requires 1e-5. */
#define BLENDER_FK_REL_TOL 1e-5


static void test_fk_matches_blender_pose_bone_matrix(void)
{
    size_t n_rigs = sizeof BLENDER_RIG_BONES / sizeof BLENDER_RIG_BONES[0], row = 0;
    double worst = 0;
    int bad = 0;
    for (size_t k = 0; k < n_rigs; k++) {
        blender_rig g;
        double out[8 * 16], size = 0, d = 0;
        read_blender_rig(k, &row, &g);
        size_t n = g.n;
        for (size_t i = 0; i < n; i++)
            for (int c = 0; c < 3; c++) size = fmax(size, fabs(g.ref[16 * i + 4 * c + 3]));
        mr_skel_def def = {n, g.par, g.rest, g.len, g.fl, g.md};
        mr_skel *s = NULL;
        size_t bb = 0;
        mr_status st = mr_skel_create(&def, &s, &bb);
        EXPECT(st == MR_OK, "Blender rig %zu rejected: status %d at bone %zu", k, (int)st, bb);
        if (st) continue;
        st = mr_skel_fk(s, g.pose, out);
        EXPECT(st == MR_OK, "Blender rig %zu pose rejected: status %d", k, (int)st);
        d = max_diff(16 * n, out, g.ref) / size;
        if (d > BLENDER_FK_REL_TOL) bad++;
        if (d > worst) worst = d;
        mr_skel_destroy(s);
    }
    EXPECT(bad == 0 && row == sizeof BLENDER_RIG_ROWS / sizeof BLENDER_RIG_ROWS[0],
           "fk vs Blender: %d of %zu rigs off by more than %g of their size (worst %.3g)", bad, n_rigs,
           BLENDER_FK_REL_TOL, worst);
    printf("  fk vs Blender 3.4.1 pose_bone.matrix: %zu rigs, worst %.2g of the rig's size\n", n_rigs, worst);
}

static void test_fk_rest_pose_gives_rest_matrices(void)
{
    static double pose[40 * 10], a[40 * 16];
    double worst = 0;
    for (int trial = 0; trial < 100; trial++) {
        tree t;
        rand_tree(&t, 1 + (size_t)irand(30), MR_BONE_FLAGS_ALL, 1);
        mr_skel *s = make_skel(&t);
        if (!s) return;
        rest_pose(t.n, pose);
        mr_skel_fk(s, pose, a);
        double d = max_diff(16 * t.n, a, t.rest);
        if (d > worst) worst = d;
        mr_skel_destroy(s);
    }
    EXPECT(worst < 1e-12, "rest pose -> rest matrices, worst %.3g", worst);
}

/* A two-bone chain, parent at the origin along +Y (length 1), child along +X from the tail. */
static void two_bones(tree *t, unsigned child_flags, int child_mode, int child_rot)
{
    memset(t, 0, sizeof *t);
    t->n = 2;
    t->parents[0] = -1;
    t->parents[1] = 0;
    t->lengths[0] = t->lengths[1] = 1.0;
    t->flags[1] = child_flags;
    t->modes[1] = child_mode;
    double id[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    memcpy(t->rest, id, sizeof id);
    double c[16] = {1, 0, 0, 0, 0, 1, 0, 1, 0, 0, 1, 0, 0, 0, 0, 1};
    if (child_rot) { /* child rotated 45 degrees about Z, head at the parent's tail */
        double h = sqrt(0.5);
        double r[16] = {h, -h, 0, 0, h, h, 0, 1, 0, 0, 1, 0, 0, 0, 0, 1};
        memcpy(c, r, sizeof r);
    }
    memcpy(t->rest + 16, c, sizeof c);
}

/* The head of bone 1 (a[16..31]) sits on the tail of bone 0 (its point (0, 1, 0)): both sides are
 * one product of size-1 entries, so they agree to a few ulps; HEAD_ON_TAIL_TOL leaves room for the
 * sum of three such differences. */
#define HEAD_ON_TAIL_TOL 1e-14

static void expect_head_on_parent_tail(const double *a, const char *what)
{
    double tail[3], loc[3] = {0, 1, 0};
    mr_skel_point(a, 0, loc, tail);
    EXPECT(fabs(tail[0] - a[16 + 3]) + fabs(tail[1] - a[16 + 7]) + fabs(tail[2] - a[16 + 11]) <
           HEAD_ON_TAIL_TOL, "%s", what);
}

static void test_fk_connected_bone_ignores_location(void)
{
    tree t;
    two_bones(&t, MR_BONE_CONNECTED, MR_INHERIT_FULL, 0);
    mr_skel *s = make_skel(&t);
    double pose[20], a[32], b[32];
    rand_pose(2, pose, 1);
    mr_skel_fk(s, pose, a);
    pose[10] += 0.7;
    pose[11] -= 0.3;
    pose[12] += 1.1;
    mr_skel_fk(s, pose, b);
    EXPECT(max_diff(32, a, b) == 0.0, "connected bone moved by its location");
    /* And its head sits on the parent's tail. */
    expect_head_on_parent_tail(a, "connected head not on the parent's tail");
    mr_skel_destroy(s);
}

static void test_fk_hinge_child_keeps_orientation(void)
{
    tree t;
    two_bones(&t, MR_BONE_NO_INHERIT_ROT, MR_INHERIT_FULL, 1);
    mr_skel *s = make_skel(&t);
    double pose[20], a[32];
    rest_pose(2, pose);
    rand_quat(pose + 3); /* rotate the parent only */
    mr_skel_fk(s, pose, a);
    double R0[9], R1[9];
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++) {
            R0[3 * r + c] = t.rest[16 + 4 * r + c];
            R1[3 * r + c] = a[16 + 4 * r + c];
        }
    EXPECT(max_diff(9, R0, R1) < 1e-14, "hinge child turned with its parent");
    expect_head_on_parent_tail(a, "hinge child's head left the parent's tail");
    mr_skel_destroy(s);
}

static void test_fk_no_local_location_moves_along_parent_axes(void)
{
    tree t;
    two_bones(&t, MR_BONE_NO_LOCAL_LOCATION, MR_INHERIT_FULL, 1);
    mr_skel *s = make_skel(&t);
    double pose[20], a[32], b[32];
    rest_pose(2, pose);
    mr_skel_fk(s, pose, a);
    pose[10] = 0.5; /* +X of the parent (= armature X), although the child is turned 45 degrees */
    mr_skel_fk(s, pose, b);
    EXPECT(fabs(b[16 + 3] - a[16 + 3] - 0.5) < 1e-15 && fabs(b[16 + 7] - a[16 + 7]) < 1e-15,
           "local location off: moved (%g, %g) instead of (0.5, 0)", b[16 + 3] - a[16 + 3],
           b[16 + 7] - a[16 + 7]);
    /* With local location on, the same loc follows the child's own rest X = (h, h, 0). */
    mr_skel_destroy(s);
    two_bones(&t, 0, MR_INHERIT_FULL, 1);
    s = make_skel(&t);
    mr_skel_fk(s, pose, b);
    double h = sqrt(0.5) * 0.5;
    EXPECT(fabs(b[16 + 3] - h) < 1e-15 && fabs(b[16 + 7] - 1.0 - h) < 1e-15,
           "local location on: head (%g, %g)", b[16 + 3], b[16 + 7]);
    mr_skel_destroy(s);
}

static void test_fk_inherit_scale_modes_by_their_definition(void)
{
    double pose[20], a[32];
    tree t;
    /* Parent scaled (1, 2, 4) (volume 8), child turned 45 degrees about Z. */
    for (int mode = 0; mode < MR_INHERIT_COUNT; mode++) {
        two_bones(&t, 0, mode, 1);
        mr_skel *s = make_skel(&t);
        rest_pose(2, pose);
        pose[7] = 1;
        pose[8] = 2;
        pose[9] = 4;
        mr_skel_fk(s, pose, a);
        const double *c = a + 16;
        double r3[9], c0[3], c1[3], c2[3];
        mr_mat4_to_mat3(c, r3);
        mr_mat3_col_get(r3, 0, c0), mr_mat3_col_get(r3, 1, c1), mr_mat3_col_get(r3, 2, c2);
        double n0 = mr_vec3_norm(c0), n1 = mr_vec3_norm(c1), n2 = mr_vec3_norm(c2);
        double shear = fabs(mr_vec3_dot(c0, c1)) + fabs(mr_vec3_dot(c0, c2)) + fabs(mr_vec3_dot(c1, c2));
        double det = mr_mat3_det(r3);
        switch (mode) {
        case MR_INHERIT_FULL: /* the child sees the parent's non-uniform scale: sheared */
            EXPECT(shear > 0.1 && fabs(det - 8) < 1e-12, "FULL: shear %g det %g", shear, det);
            break;
        case MR_INHERIT_FIX_SHEAR: /* no shear, same volume */
            EXPECT(shear < 1e-12 && fabs(det - 8) < 1e-12, "FIX_SHEAR: shear %g det %g", shear, det);
            break;
        case MR_INHERIT_ALIGNED: /* parent's per-axis scale on the child's own axes */
            EXPECT(shear < 1e-12 && fabs(n0 - 1) < 1e-12 && fabs(n1 - 2) < 1e-12 &&
                       fabs(n2 - 4) < 1e-12,
                   "ALIGNED: sizes %g %g %g shear %g", n0, n1, n2, shear);
            break;
        case MR_INHERIT_AVERAGE: /* uniform cube root of the volume: 2 */
            EXPECT(shear < 1e-12 && fabs(n0 - 2) < 1e-12 && fabs(n1 - 2) < 1e-12 &&
                       fabs(n2 - 2) < 1e-12,
                   "AVERAGE: sizes %g %g %g", n0, n1, n2);
            break;
        case MR_INHERIT_NONE:
            EXPECT(shear < 1e-12 && fabs(n0 - 1) < 1e-12 && fabs(n1 - 1) < 1e-12 &&
                       fabs(n2 - 1) < 1e-12,
                   "NONE: sizes %g %g %g", n0, n1, n2);
            break;
        case MR_INHERIT_NONE_LEGACY: /* parent's axes normalized: unit, and here unsheared */
            EXPECT(fabs(det - 1) < 1e-12, "NONE_LEGACY: det %g", det);
            break;
        }
        /* Whatever the mode, the head follows the scaled parent's tail: (0, 2, 0). */
        EXPECT(fabs(c[3]) < 1e-15 && fabs(c[7] - 2) < 1e-15 && fabs(c[11]) < 1e-15,
               "mode %d: head (%g %g %g)", mode, c[3], c[7], c[11]);
        mr_skel_destroy(s);
    }
}

/* Blender's orthogonalize_stable only straightens the two secondary axes when their shear is
 * |cos| > 1e-4: a parent scaled (1 + eps, 1, 1) and a child turned 45 degrees about Y shears the
 * child's X and Z by cos = ((1 + eps)^2 - 1) / ((1 + eps)^2 + 1) ~ eps. FIX_SHEAR must keep a 5e-5 shear
 * and remove a 1e-3 one. */
static void test_fk_fix_shear_keeps_blenders_small_shear_threshold(void)
{
    double h = sqrt(0.5);
    for (int big = 0; big < 2; big++) {
        tree t;
        two_bones(&t, 0, MR_INHERIT_FIX_SHEAR, 0);
        double r[16] = {h, 0, h, 0, 0, 1, 0, 1, -h, 0, h, 0, 0, 0, 0, 1};
        memcpy(t.rest + 16, r, sizeof r);
        mr_skel *s = make_skel(&t);
        double pose[20], a[32];
        rest_pose(2, pose);
        double eps = big ? 1e-3 : 5e-5;
        pose[7] = 1 + eps;
        mr_skel_fk(s, pose, a);
        double m3[9], x[3], z[3];
        mr_mat4_to_mat3(a + 16, m3);
        mr_mat3_col_get(m3, 0, x), mr_mat3_col_get(m3, 2, z);
        double c = mr_vec3_dot(x, z) / (mr_vec3_norm(x) * mr_vec3_norm(z));
        if (big)
            EXPECT(fabs(c) < 1e-12, "FIX_SHEAR left a shear cos %g above the threshold", c);
        else
            EXPECT(fabs(fabs(c) - ((1 + eps) * (1 + eps) - 1) / ((1 + eps) * (1 + eps) + 1)) < 1e-12,
                   "FIX_SHEAR removed a shear (cos %g) below Blender's threshold", c);
        mr_skel_destroy(s);
    }
}

static void test_fk_normalizes_non_unit_quaternion(void)
{
    tree t;
    rand_tree(&t, 6, MR_BONE_FLAGS_ALL, 1);
    mr_skel *s = make_skel(&t);
    double pose[60], a[96], b[96];
    rand_pose(6, pose, 2);
    mr_skel_fk(s, pose, a);
    for (size_t k = 0; k < 6; k++)
        for (int i = 0; i < 4; i++) pose[10 * k + 3 + i] *= 1.000009; /* within MR_UNIT_EPS */
    EXPECT(mr_skel_fk(s, pose, b) == MR_OK, "fk rejected a quaternion within MR_UNIT_EPS");
    EXPECT(max_diff(96, a, b) < 1e-13, "non-unit quaternion not normalized: %g", max_diff(96, a, b));
    mr_skel_destroy(s);
}

/* Blender's normalize_qt turns a zero quaternion into (0, 1, 0, 0): Blender 3.4.1 shows a root bone
 * with rotation_quaternion (0, 0, 0, 0) as diag(1, -1, -1). The checked FK rejects it; the
 * unchecked one must still agree with Blender. */
static void test_fk_unchecked_zero_quaternion_is_blenders_half_turn(void)
{
    tree t;
    rand_tree(&t, 1, 0, 0);
    double id[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    memcpy(t.rest, id, sizeof id);
    mr_skel *s = make_skel(&t);
    double pose[10] = {0, 0, 0, 0, 0, 0, 0, 1, 1, 1}, m[16];
    EXPECT(mr_skel_fk(s, pose, m) == MR_ERR_ZERO, "checked fk accepted a zero quaternion");
    mr_skel_fk_unchecked(s, pose, m);
    double want[16] = {1, 0, 0, 0, 0, -1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1};
    EXPECT(max_diff(16, m, want) == 0.0, "zero quaternion: not Blender's half turn about X");
    mr_skel_destroy(s);
}

static void test_fk_batch_equals_loop(void)
{
    tree t;
    rand_tree(&t, 9, MR_BONE_FLAGS_ALL, 1);
    mr_skel *s = make_skel(&t);
    double poses[5 * 90], a[5 * 144], b[144];
    for (int k = 0; k < 5; k++) rand_pose(9, poses + 90 * k, k % 3);
    size_t bad_pose = 0, bad_bone = 0;
    EXPECT(mr_skel_fk_batch(s, 5, poses, a, &bad_pose, &bad_bone) == MR_OK, "batch status");
    EXPECT(bad_pose == (size_t)-1 && bad_bone == (size_t)-1, "batch OK but blames pose %zu bone %zu",
           bad_pose, bad_bone);
    double worst = 0;
    for (int k = 0; k < 5; k++) {
        mr_skel_fk(s, poses + 90 * k, b);
        double d = max_diff(144, a + 144 * k, b);
        if (d > worst) worst = d;
    }
    EXPECT(worst == 0.0, "batch differs from the loop by %g", worst);
    /* Each error of mr_skel_check_pose, in a later pose and bone, is found by the batch's check,
     * with the same status and the bad pose and bone named; nothing at all is written (marey.h's
     * rule), not even the poses before it: every entry keeps its sentinel. */
    static const struct { int field; double value; mr_status st; } bad[] = {
        {4, NAN, MR_ERR_NONFINITE},       {0, INFINITY, MR_ERR_NONFINITE},
        {9, -INFINITY, MR_ERR_NONFINITE}, {3, 0.0, MR_ERR_NOT_UNIT}, /* |q| = 0 -> see below */
        {8, 1e-13, MR_ERR_ZERO},          {7, -1e-13, MR_ERR_ZERO},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        double p2[5 * 90];
        memcpy(p2, poses, sizeof p2);
        size_t k = 3, bone = 1 + i % 8;
        double *v = p2 + 90 * k + 10 * bone;
        mr_status want = bad[i].st;
        if (bad[i].field == 3) {
            /* q = (0, 0.6, 0, 0.8 * (1 + 3e-5)): |q| off 1 by 2.4e-5 > MR_UNIT_EPS. */
            v[3] = 0.0;
            v[4] = 0.6;
            v[5] = 0.0;
            v[6] = 0.8 * (1 + 3e-5);
        } else {
            v[bad[i].field] = bad[i].value;
        }
        size_t cb = 0;
        EXPECT(mr_skel_check_pose(s, p2 + 90 * k, &cb) == want && cb == bone,
               "case %zu: check_pose status/bone mismatch", i);
        /* A sentinel no FK can produce (the last row is always (0, 0, 0, 1), and no rig here
         * reaches 12345). */
        for (size_t j = 0; j < sizeof a / sizeof a[0]; j++) a[j] = -12345.0;
        mr_status st = mr_skel_fk_batch(s, 5, p2, a, &bad_pose, &bad_bone);
        EXPECT(st == want && bad_pose == k && bad_bone == bone,
               "case %zu: batch gave status %d pose %zu bone %zu, want %d pose %zu bone %zu", i, (int)st,
               bad_pose, bad_bone, (int)want, k, bone);
        size_t written = 0;
        for (size_t j = 0; j < sizeof a / sizeof a[0]; j++) written += a[j] != -12345.0;
        EXPECT(written == 0, "case %zu: %zu output entries written on failure", i, written);
    }
    /* A zero quaternion is MR_ERR_ZERO, as in mr_skel_check_pose. */
    poses[90 * 2 + 10 * 5 + 3] = poses[90 * 2 + 10 * 5 + 4] = 0.0;
    poses[90 * 2 + 10 * 5 + 5] = poses[90 * 2 + 10 * 5 + 6] = 0.0;
    /* With two bad poses, the first in pose order is named (pose 2 bone 5 before pose 4 bone 0). */
    poses[90 * 4 + 7] = NAN;
    for (size_t j = 0; j < sizeof a / sizeof a[0]; j++) a[j] = -12345.0;
    EXPECT(mr_skel_fk_batch(s, 5, poses, a, &bad_pose, &bad_bone) == MR_ERR_ZERO && bad_pose == 2 &&
               bad_bone == 5,
           "batch with a zero quaternion: pose %zu bone %zu", bad_pose, bad_bone);
    size_t written = 0;
    for (size_t j = 0; j < sizeof a / sizeof a[0]; j++) written += a[j] != -12345.0;
    EXPECT(written == 0, "zero quaternion: %zu output entries written on failure", written);
    EXPECT(mr_skel_fk_batch(s, 5, poses, a, NULL, NULL) == MR_ERR_ZERO, "NULL bad_pose/bad_bone");
    EXPECT(mr_skel_fk_batch(s, 0, NULL, NULL, NULL, NULL) == MR_OK, "empty batch");
    mr_skel_destroy(s);
}

int main(void)
{
    test_fk_matches_reference_every_flag_and_mode();
    test_fk_matches_reference_per_mode_chain();
    test_fk_matches_blender_pose_bone_matrix();
    test_fk_rest_pose_gives_rest_matrices();
    test_fk_connected_bone_ignores_location();
    test_fk_hinge_child_keeps_orientation();
    test_fk_no_local_location_moves_along_parent_axes();
    test_fk_inherit_scale_modes_by_their_definition();
    test_fk_fix_shear_keeps_blenders_small_shear_threshold();
    test_fk_normalizes_non_unit_quaternion();
    test_fk_unchecked_zero_quaternion_is_blenders_half_turn();
    test_fk_batch_equals_loop();
    return CHECK_SUMMARY();
}
