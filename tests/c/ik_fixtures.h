/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * ik_fixtures.h -- builders and oracles shared by the IK test (tests/c/test_ik.c) and the IK
 * benchmark (tests/bench/bench_ik_core.c), so both build the same chains and judge a solve the
 * same way.
 *
 *   fx_chain(n, bend)      n unit bones along +Y, alternately bent by +-bend about X
 *
 * Quaternions of pose matrices come from mr_math.h's mr_mat4_to_quat_unchecked, the one math base
 * (itself checked against independent oracles in test_rotation.c).
 * Static functions: include this header in one translation unit per program.
 */
#ifndef MAREY_TESTS_IK_FIXTURES_H
#define MAREY_TESTS_IK_FIXTURES_H

#include <math.h>
#include <stdlib.h>

#include "mr_math.h"
#include "skeleton.h"

/* A chain of n unit bones, bone 0 at the origin, each head at its parent's tail, default
 * (spherical) joints. bend 0: every rest rotation the identity -- a straight chain along +Y, the
 * classic singular pose (no motion along the chain). bend != 0: bone i > 0 turned about X by
 * +bend (even i) or -bend (odd i), a zig-zag whose rest pose is not singular. The bend == 0 case
 * writes no rotation terms at all, so its rest matrices are the exact identity (no -0.0 from
 * -sin(0)). Returns NULL if an allocation or mr_skel_create fails. */
static mr_skel *fx_chain(size_t n, double bend)
{
    double *rest = calloc(16 * n, sizeof(double)), *len = calloc(n, sizeof(double));
    int *parents = calloc(n, sizeof(int));
    unsigned *flags = calloc(n, sizeof(unsigned));
    mr_skel *s = NULL;
    if (rest && len && parents && flags) {
        double head[3] = {0, 0, 0};
        for (size_t i = 0; i < n; i++) {
            double *M = rest + 16 * i;
            M[0] = M[5] = M[10] = M[15] = 1.0;
            if (bend != 0.0) {
                double a = (i % 2 ? -bend : bend) * (i > 0);
                double c = cos(a), sn = sin(a);
                /* rotation about X by a: columns x, y = (0, c, s), z = (0, -s, c) */
                M[5] = c, M[6] = -sn, M[9] = sn, M[10] = c;
            }
            M[3] = head[0], M[7] = head[1], M[11] = head[2];
            head[1] += M[5], head[2] += M[9]; /* the tail: one unit along the bone's y column */
            len[i] = 1.0;
            parents[i] = (int)i - 1;
            flags[i] = i ? MR_BONE_CONNECTED : 0;
        }
        mr_skel_def def = {n, parents, rest, len, flags, NULL};
        mr_skel_create(&def, &s, NULL);
        mr_joint_def j = mr_joint_def_default();
        for (size_t i = 0; s && i < n; i++)
            mr_skel_set_joint(s, i, &j);
    }
    free(rest), free(len), free(parents), free(flags);
    return s;
}

#endif /* MAREY_TESTS_IK_FIXTURES_H */
