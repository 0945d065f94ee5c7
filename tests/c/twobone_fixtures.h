/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * twobone_fixtures.h -- the two-bone limb shared by the closed-form test (tests/c/test_ik_twobone.c)
 * and its benchmark (tests/bench/bench_twobone.c), so both solve the same chain both ways.
 *
 *   tb_limb(l1, l2, bend0)       the limb as an mr_twobone (closed form)
 *   tb_limb_skel(l1, l2, bend0)  the same limb as an mr_skel (iterative solver)
 *   blender_pole_rotation(...)   Blender's pre-solve pole rotation, an oracle (also used by
 *                                tests/c/test_ik_analytic.c)
 *
 * The Rigify layout: bone 1 at the origin along +Y (orientation the identity), bone 2 connected at
 * its tail and turned about X by bend0, the middle joint a hinge about X (Rigify's MCH-forearm_ik:
 * lock_ik_y and lock_ik_z), bone 1 free. Static inline functions.
 */
#ifndef MAREY_TESTS_TWOBONE_FIXTURES_H
#define MAREY_TESTS_TWOBONE_FIXTURES_H

#include <math.h>
#include <string.h>

#include "ik_twobone.h"
#include "mr_math.h"
#include "rotation.h"
#include "skeleton.h"

static inline mr_twobone tb_limb(double l1, double l2, double bend0)
{
    mr_twobone c;
    memset(&c, 0, sizeof c);
    c.q1[0] = 1.0;
    c.q2[0] = cos(0.5 * bend0), c.q2[1] = sin(0.5 * bend0); /* about X by bend0 */
    c.len1 = l1, c.len2 = l2, c.hinge = 1, c.hinge_axis[0] = 1.0;
    return c;
}

/* NULL if mr_skel_create fails. */
static inline mr_skel *tb_limb_skel(double l1, double l2, double bend0)
{
    double rest[32] = {0};
    rest[0] = rest[5] = rest[10] = rest[15] = 1.0;
    double *M = rest + 16; /* bone 2: rotation about X by bend0, head at (0, l1, 0) */
    M[0] = M[15] = 1.0;
    M[5] = cos(bend0), M[6] = -sin(bend0), M[9] = sin(bend0), M[10] = cos(bend0);
    M[7] = l1;
    int parents[2] = {-1, 0};
    double len[2] = {l1, l2};
    unsigned flags[2] = {0, MR_BONE_CONNECTED};
    mr_skel_def def = {2, parents, rest, len, flags, NULL};
    mr_skel *s = NULL;
    if (mr_skel_create(&def, &s, NULL) != MR_OK)
        return NULL;
    mr_joint_def j = mr_joint_def_default();
    mr_skel_set_joint(s, 0, &j);
    j.lock[1] = j.lock[2] = 1;
    mr_skel_set_joint(s, 1, &j);
    return s;
}

/* Blender's pre-solve pole rotation (IK_QJacobianSolver::ConstrainPoleVector), an oracle written
 * from its description, independent of ik_twobone.c and ik_pole.c: the rotation taking the
 * look-at frame of (root->tip, up) onto that of (root->target, root->pole). */
static inline void blender_pole_rotation(const double o[3], const double tip[3], const double up[3],
                                  const double g[3], const double P[3], double q[4])
{
    double f[2][3][3];
    const double *dirs[2][2] = {{tip, up}, {g, P}};
    for (int w = 0; w < 2; w++) {
        double d[3], v[3], x[3], y[3];
        for (int k = 0; k < 3; k++) {
            d[k] = dirs[w][0][k] - o[k];
            v[k] = w ? dirs[w][1][k] - o[k] : dirs[w][1][k];
        }
        mr_vec3_normalize_min(d, 0.0, d);
        mr_vec3_cross(d, v, x);
        mr_vec3_normalize_min(x, 0.0, x);
        mr_vec3_cross(x, d, y);
        for (int k = 0; k < 3; k++)
            f[w][0][k] = x[k], f[w][1][k] = y[k], f[w][2][k] = -d[k];
    }
    double R[9];
    for (int i = 0; i < 3; i++)
        for (int k = 0; k < 3; k++)
            R[3 * i + k] = f[1][0][i] * f[0][0][k] + f[1][1][i] * f[0][1][k] + f[1][2][i] * f[0][2][k];
    mr_mat3_to_quat(R, q);
}

#endif /* MAREY_TESTS_TWOBONE_FIXTURES_H */
