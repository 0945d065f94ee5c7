/* SPDX-License-Identifier: GPL-3.0-or-later */
/* test_skeleton.c -- csrc/skeleton.c: the DOF table, DOF steps and validation (FK is
 * test_fk.c, Jacobians test_jacobian.c; the shared oracle and random rigs skeleton_oracle.h).
 * Final line: "N passed, N failed". */
#include "check.h"
#include "mr_math.h"
#include "skeleton.h"
#include "skeleton_internal.h"
#include "skeleton_oracle.h"

/* ---- DOFs, steps, Jacobians --------------------------------------------------------------------- */

static void test_dof_table_layout(void)
{
    tree t;
    rand_tree(&t, 4, 0, 0);
    for (size_t i = 0; i < 4; i++) t.parents[i] = (int)i - 1;
    mr_skel *s = make_skel(&t);
    EXPECT(mr_skel_dof_count(s) == 0, "new skeleton has DOFs");
    mr_joint_def j = mr_joint_def_default();
    j.lock[1] = 1;
    j.stiffness[2] = 0.25;
    EXPECT(mr_skel_set_joint(s, 0, &j) == MR_OK, "spherical");
    j = mr_joint_def_default();
    j.kind = MR_JOINT_REVOLUTE;
    j.axis[0] = 0;
    j.axis[1] = 0;
    j.axis[2] = 3; /* normalized by set_joint */
    j.stretch = 0.5;
    EXPECT(mr_skel_set_joint(s, 2, &j) == MR_OK, "revolute");
    j = mr_joint_def_default();
    j.kind = MR_JOINT_PRISMATIC;
    EXPECT(mr_skel_set_joint(s, 3, &j) == MR_OK, "prismatic");
    const mr_dof *d = mr_skel_dofs(s);
    EXPECT(mr_skel_dof_count(s) == 5, "dof count %zu", mr_skel_dof_count(s));
    EXPECT(d[0].bone == 0 && d[0].axis == 0 && d[1].bone == 0 && d[1].axis == 2 &&
               d[1].stiffness == 0.25,
           "spherical DOFs skip the locked Y");
    EXPECT(d[2].bone == 2 && d[2].kind == MR_JOINT_REVOLUTE && d[2].axis == -1, "revolute DOF");
    EXPECT(d[3].bone == 2 && d[3].kind == MR_DOF_STRETCH && d[3].axis == 3 &&
               fabs(d[3].stiffness - 0.75) < 1e-15,
           "stretch DOF after the bone's rotation, stiffness 1 - s^2");
    EXPECT(d[4].bone == 3 && d[4].kind == MR_JOINT_PRISMATIC, "prismatic DOF");
    EXPECT(mr_skel_bone_first_dof(s, 2) == 2 && mr_skel_bone_dof_count(s, 2) == 2 &&
               mr_skel_bone_dof_count(s, 1) == 0,
           "per-bone DOF ranges");
    EXPECT(fabs(mr_skel_joint(s, 2)->axis[2] - 1.0) < 1e-15, "axis normalized");
    EXPECT(mr_skel_bone_count(s) == 4 && mr_skel_parent(s, 3) == 2 && mr_skel_length(s, 1) == t.lengths[1] &&
               mr_skel_rest(s, 2)[7] == t.rest[32 + 7] && mr_skel_flags(s, 1) == 0 &&
               mr_skel_inherit_scale(s, 1) == MR_INHERIT_FULL,
           "accessors");
    mr_skel_destroy(s);
}

static void test_apply_step_spherical_is_right_multiplied_exp(void)
{
    tree t;
    rand_tree(&t, 1, 0, 0);
    mr_skel *s = make_skel(&t);
    mr_joint_def j = mr_joint_def_default();
    mr_skel_set_joint(s, 0, &j);
    double pose[10];
    rand_pose(1, pose, 0);
    double q0[4] = {pose[3], pose[4], pose[5], pose[6]};
    double d[3] = {0.3, -0.2, 0.5};
    mr_skel_apply_step(s, pose, 3, NULL, d);
    /* Expected: q0 * (cos(t/2), sin(t/2) d/t). */
    double th = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    double r[4] = {cos(th / 2), sin(th / 2) * d[0] / th, sin(th / 2) * d[1] / th, sin(th / 2) * d[2] / th};
    double e[4] = {q0[0] * r[0] - q0[1] * r[1] - q0[2] * r[2] - q0[3] * r[3],
                   q0[0] * r[1] + q0[1] * r[0] + q0[2] * r[3] - q0[3] * r[2],
                   q0[0] * r[2] - q0[1] * r[3] + q0[2] * r[0] + q0[3] * r[1],
                   q0[0] * r[3] + q0[1] * r[2] - q0[2] * r[1] + q0[3] * r[0]};
    double n = sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2] + e[3] * e[3]);
    double err = 0;
    for (int i = 0; i < 4; i++) err = fmax(err, fabs(pose[3 + i] - e[i] / n));
    EXPECT(err < 1e-15, "spherical step: %g", err);
    mr_skel_destroy(s);
}

static void test_apply_step_stretch_compensates_children(void)
{
    tree t;
    rand_tree(&t, 3, 0, 0);
    t.parents[1] = 0;
    t.parents[2] = 1;
    t.modes[1] = MR_INHERIT_FULL;
    t.modes[2] = MR_INHERIT_FULL;
    mr_skel *s = make_skel(&t);
    mr_joint_def j = mr_joint_def_default();
    j.stretch = 1.0;
    mr_skel_set_joint(s, 0, &j);
    double pose[30], a[48], b[48];
    rand_pose(3, pose, 1);
    mr_skel_fk(s, pose, a);
    size_t col = 3; /* bone 0: X Y Z then stretch */
    double d = 0.5;
    mr_skel_apply_step(s, pose, 1, &col, &d);
    mr_skel_fk(s, pose, b);
    /* Bone 0's tail moved to 1.5x its distance from the head; bone 1 kept its 3x3. */
    double loc[3] = {0, t.lengths[0], 0}, ta[3], tb[3];
    mr_skel_point(a, 0, loc, ta);
    mr_skel_point(b, 0, loc, tb);
    double err = 0;
    for (int i = 0; i < 3; i++) err = fmax(err, fabs((tb[i] - b[4 * i + 3]) - 1.5 * (ta[i] - a[4 * i + 3])));
    EXPECT(err < 1e-13, "stretch: tail not at 1.5x (%g)", err);
    double R1a[9], R1b[9], R2a[9], R2b[9];
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++) {
            R1a[3 * r + c] = a[16 + 4 * r + c];
            R1b[3 * r + c] = b[16 + 4 * r + c];
            R2a[3 * r + c] = a[32 + 4 * r + c];
            R2b[3 * r + c] = b[32 + 4 * r + c];
        }
    EXPECT(max_diff(9, R1a, R1b) < 1e-13 && max_diff(9, R2a, R2b) < 1e-13,
           "stretch changed the children's 3x3 (%g, %g)", max_diff(9, R1a, R1b), max_diff(9, R2a, R2b));
    mr_skel_destroy(s);
}

/* ---- validation -------------------------------------------------------------------------------- */

static void test_create_rejects_bad_input_with_bone_index(void)
{
    tree t;
    rand_tree(&t, 4, 0, 0);
    for (size_t i = 0; i < 4; i++) t.parents[i] = (int)i - 1;
    mr_skel *s = NULL;
    size_t bad = 0;
    mr_skel_def d = {t.n, t.parents, t.rest, t.lengths, t.flags, t.modes};
    EXPECT(mr_skel_create(NULL, &s, &bad) == MR_ERR_ARG, "NULL def");
    EXPECT(mr_skel_create(&d, NULL, &bad) == MR_ERR_ARG, "NULL out");
    mr_skel_def z = d;
    z.n_bones = 0;
    EXPECT(mr_skel_create(&z, &s, &bad) == MR_ERR_ARG, "zero bones");
    z = d;
    z.parents = NULL;
    EXPECT(mr_skel_create(&z, &s, &bad) == MR_ERR_ARG, "NULL parents");

#define EXPECT_BAD(field_stmt, undo_stmt, status, index, what)                                 \
    do {                                                                                     \
        field_stmt;                                                                          \
        s = NULL;                                                                            \
        bad = 99;                                                                            \
        mr_status st_ = mr_skel_create(&d, &s, &bad);                                        \
        EXPECT(st_ == (status) && bad == (size_t)(index) && s == NULL,                       \
               "%s: status %d bad %zu", what, (int)st_, bad);                                \
        undo_stmt;                                                                           \
    } while (0)

    EXPECT_BAD(t.parents[2] = 2, t.parents[2] = 1, MR_ERR_TOPOLOGY, 2, "self parent");
    EXPECT_BAD(t.parents[2] = 3, t.parents[2] = 1, MR_ERR_TOPOLOGY, 2, "parent after child");
    EXPECT_BAD(t.parents[3] = -2, t.parents[3] = 2, MR_ERR_TOPOLOGY, 3, "parent -2");
    EXPECT_BAD(t.lengths[1] = 0.0, t.lengths[1] = 1.0, MR_ERR_ZERO, 1, "zero length");
    EXPECT_BAD(t.lengths[1] = -1.0, t.lengths[1] = 1.0, MR_ERR_RANGE, 1, "negative length");
    EXPECT_BAD(t.lengths[3] = NAN, t.lengths[3] = 1.0, MR_ERR_NONFINITE, 3, "NaN length");
    double keep[16], keep5 = t.rest[16 * 2 + 5];
    EXPECT_BAD(t.rest[16 * 2 + 5] = INFINITY, t.rest[16 * 2 + 5] = keep5, MR_ERR_NONFINITE, 2, "inf rest");
    memcpy(keep, t.rest + 16, sizeof keep);
    EXPECT_BAD(for (int c = 0; c < 3; c++) t.rest[16 + c] *= 1.01, memcpy(t.rest + 16, keep, sizeof keep),
               MR_ERR_NOT_ROTATION, 1, "scaled rest");
    EXPECT_BAD(t.rest[16 + 1] += 1e-2, memcpy(t.rest + 16, keep, sizeof keep), MR_ERR_NOT_ROTATION, 1,
               "sheared rest");
    EXPECT_BAD(for (int c = 0; c < 3; c++) t.rest[16 + c] = -t.rest[16 + c],
               memcpy(t.rest + 16, keep, sizeof keep), MR_ERR_NOT_ROTATION, 1, "mirrored rest (det -1)");
    EXPECT_BAD(t.rest[16 + 12] = 0.5, memcpy(t.rest + 16, keep, sizeof keep), MR_ERR_NOT_ROTATION, 1,
               "projective last row");
    EXPECT_BAD(t.flags[2] = 8, t.flags[2] = 0, MR_ERR_ARG, 2, "unknown flag");
    EXPECT_BAD(t.modes[3] = MR_INHERIT_COUNT, t.modes[3] = 0, MR_ERR_ARG, 3, "bad inherit mode");
    EXPECT_BAD(t.modes[0] = -1, t.modes[0] = 0, MR_ERR_ARG, 0, "negative inherit mode");
    /* Float-stored rest matrices (orthonormal only to ~1e-7) are accepted. */
    for (int c = 0; c < 3; c++) t.rest[16 + c] = (double)(float)t.rest[16 + c];
    EXPECT(mr_skel_create(&d, &s, &bad) == MR_OK, "float-rounded rest rejected");
    mr_skel_destroy(s);
    mr_skel_destroy(NULL);
#undef EXPECT_BAD
}

static void test_set_joint_rejects_bad_input(void)
{
    tree t;
    rand_tree(&t, 2, 0, 0);
    t.parents[1] = 0;
    t.flags[1] = MR_BONE_CONNECTED;
    mr_skel *s = make_skel(&t);
    mr_joint_def j;
#define EXPECT_JOINT(bone, stmt, status, what)                                                 \
    do {                                                                                       \
        j = mr_joint_def_default();                                                            \
        stmt;                                                                                  \
        mr_status st_ = mr_skel_set_joint(s, bone, &j);                                        \
        EXPECT(st_ == (status), "%s: status %d", what, (int)st_);                              \
    } while (0)
    EXPECT_JOINT(0, (void)0, MR_OK, "default");
    EXPECT_JOINT(2, (void)0, MR_ERR_ARG, "bone out of range");
    EXPECT_JOINT(0, j.kind = 7, MR_ERR_ARG, "bad kind");
    EXPECT_JOINT(0, j.kind = -1, MR_ERR_ARG, "negative kind");
    EXPECT_JOINT(0, j.limit_model = 5, MR_ERR_ARG, "bad limit model");
    EXPECT_JOINT(0, (j.use_limit[1] = 1, j.limit_min[1] = 1, j.limit_max[1] = 0), MR_ERR_RANGE, "min > max");
    EXPECT_JOINT(0, (j.use_limit[1] = 0, j.limit_min[1] = 1, j.limit_max[1] = 0), MR_OK, "min > max unused");
    EXPECT_JOINT(0, j.limit_max[0] = NAN, MR_ERR_NONFINITE, "NaN limit");
    EXPECT_JOINT(0, j.stiffness[2] = 1.0, MR_ERR_RANGE, "stiffness 1");
    EXPECT_JOINT(0, j.stiffness[0] = -0.1, MR_ERR_RANGE, "negative stiffness");
    EXPECT_JOINT(0, j.stretch = 1.5, MR_ERR_RANGE, "stretch > 1");
    EXPECT_JOINT(0, j.stretch = INFINITY, MR_ERR_NONFINITE, "inf stretch");
    EXPECT_JOINT(0, (j.kind = MR_JOINT_REVOLUTE, j.axis[2] = 0), MR_ERR_ZERO, "zero axis");
    EXPECT_JOINT(0, (j.kind = MR_JOINT_PRISMATIC, j.axis[0] = NAN), MR_ERR_NONFINITE, "NaN axis");
    EXPECT_JOINT(1, j.kind = MR_JOINT_PRISMATIC, MR_ERR_ARG, "prismatic on a connected bone");
    EXPECT(mr_skel_set_joint(NULL, 0, &j) == MR_ERR_ARG && mr_skel_set_joint(s, 0, NULL) == MR_ERR_ARG,
           "NULL skeleton or joint");
#undef EXPECT_JOINT
    mr_skel_destroy(s);
}

static void test_check_pose_rejects_bad_input(void)
{
    tree t;
    rand_tree(&t, 3, 0, 0);
    mr_skel *s = make_skel(&t);
    double pose[30], mats[48];
    size_t bad = 0;
    rest_pose(3, pose);
    EXPECT(mr_skel_check_pose(s, pose, &bad) == MR_OK, "rest pose");
    pose[10 + 1] = NAN;
    EXPECT(mr_skel_check_pose(s, pose, &bad) == MR_ERR_NONFINITE && bad == 1, "NaN loc");
    EXPECT(mr_skel_fk(s, pose, mats) == MR_ERR_NONFINITE, "fk with NaN");
    rest_pose(3, pose);
    pose[20 + 3] = 0;
    EXPECT(mr_skel_check_pose(s, pose, &bad) == MR_ERR_ZERO && bad == 2, "zero quaternion");
    pose[20 + 3] = 1.001;
    EXPECT(mr_skel_check_pose(s, pose, &bad) == MR_ERR_NOT_UNIT && bad == 2, "non-unit quaternion");
    rest_pose(3, pose);
    pose[8] = 0;
    EXPECT(mr_skel_check_pose(s, pose, &bad) == MR_ERR_ZERO && bad == 0, "zero scale");
    EXPECT(mr_skel_check_pose(s, NULL, &bad) == MR_ERR_ARG && mr_skel_fk(s, NULL, mats) == MR_ERR_ARG,
           "NULL pose");
    mr_skel_destroy(s);
}

/* mr_skel_check_pose and the fused check of mr_skel_fk_batch take a fast test first and the exact
 * rules only when it fails: at the edges of those rules they must still decide exactly as the rules
 * say (|q| within MR_UNIT_EPS of 1, every value finite, |scale| >= MR_SCALE_MIN). */
static void test_check_pose_fast_test_agrees_with_exact_rules(void)
{
    tree t;
    rand_tree(&t, 3, 0, 0);
    t.flags[2] = MR_BONE_CONNECTED; /* its location is ignored by FK but must still be finite */
    for (int r = 0; r < 3; r++) t.rest[16 * 2 + 4 * r + 3] = t.rest[16 * 1 + 4 * r + 3] + t.rest[16 * 1 + 4 * r + 1] * t.lengths[1];
    mr_skel *s = make_skel(&t);
    if (!s) return;
    static const struct { double qn; mr_status st; } qcases[] = {
        {1.0 + MR_UNIT_EPS * (1 - 1e-6), MR_OK}, {1.0 - MR_UNIT_EPS * (1 - 1e-6), MR_OK},
        {1.0 + MR_UNIT_EPS * (1 + 1e-6), MR_ERR_NOT_UNIT}, {1.0 - MR_UNIT_EPS * (1 + 1e-6), MR_ERR_NOT_UNIT},
        {1.0 + 1e-3, MR_ERR_NOT_UNIT}, {0.5, MR_ERR_NOT_UNIT},
    };
    double pose[30], mats[48];
    for (size_t i = 0; i < sizeof qcases / sizeof qcases[0]; i++) {
        rand_pose(3, pose, 0);
        double *q = pose + 10 * 1 + 3, n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
        for (int k = 0; k < 4; k++) q[k] *= qcases[i].qn / n;
        size_t bad = 0, bp = 0, bb = 0;
        mr_status a = mr_skel_check_pose(s, pose, &bad);
        mr_status b = mr_skel_fk_batch(s, 1, pose, mats, &bp, &bb);
        EXPECT(a == qcases[i].st && b == qcases[i].st, "|q| = 1 %+.9g: check %d, batch %d, want %d",
               qcases[i].qn - 1.0, (int)a, (int)b, (int)qcases[i].st);
        if (qcases[i].st != MR_OK) EXPECT(bad == 1 && bp == 0 && bb == 1, "bad bone %zu / %zu", bad, bb);
    }
    /* Non-finite location of a connected bone: ignored by FK, still rejected. */
    rand_pose(3, pose, 0);
    pose[10 * 2 + 1] = INFINITY;
    EXPECT(mr_skel_fk_batch(s, 1, pose, mats, NULL, NULL) == MR_ERR_NONFINITE, "inf location accepted");
    /* Huge finite values overflow the fast test's sums: the exact rules then accept them. */
    rand_pose(3, pose, 0);
    pose[0] = pose[1] = 1e308;
    pose[7] = 1e308;
    EXPECT(mr_skel_check_pose(s, pose, NULL) == MR_OK && mr_skel_fk_batch(s, 1, pose, mats, NULL, NULL) == MR_OK,
           "huge finite values rejected");
    /* Scale exactly at MR_SCALE_MIN passes, just below fails. */
    rand_pose(3, pose, 0);
    pose[10 * 2 + 8] = -MR_SCALE_MIN;
    EXPECT(mr_skel_fk_batch(s, 1, pose, mats, NULL, NULL) == MR_OK, "|scale| = MR_SCALE_MIN rejected");
    pose[10 * 2 + 8] = -MR_SCALE_MIN * (1 - 1e-9);
    EXPECT(mr_skel_fk_batch(s, 1, pose, mats, NULL, NULL) == MR_ERR_ZERO, "|scale| < MR_SCALE_MIN accepted");
    mr_skel_destroy(s);
}

int main(void)
{
    test_dof_table_layout();
    test_apply_step_spherical_is_right_multiplied_exp();
    test_apply_step_stretch_compensates_children();
    test_check_pose_fast_test_agrees_with_exact_rules();
    test_create_rejects_bad_input_with_bone_index();
    test_set_joint_rejects_bad_input();
    test_check_pose_rejects_bad_input();
    return CHECK_SUMMARY();
}
