/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * skeleton_internal.h -- private to the skeleton core (skeleton.c: creation, joints, DOF steps;
 * fk.c: Blender's pose rules and FK; jacobian.c: the Jacobians) and seen by the C tests through
 * -I: the skeleton struct, the constants the three files share, and the test hook
 * mr_skel_jacobian_general. Not a public header.
 */
#ifndef MAREY_SKELETON_INTERNAL_H
#define MAREY_SKELETON_INTERNAL_H

#include <float.h>
#include <math.h>

#include "mr_math.h"
#include "skeleton.h"

/* Blender's orthogonalize_stable() corrects the angle between the two secondary axes only when
 * |cos| is above 1e-4 and below 1 - FLT_EPSILON (degenerate); the same thresholds here. */
#define MR_ORTHO_MIN_COS 1e-4
#define MR_ORTHO_MAX_COS (1.0 - (double)FLT_EPSILON)
/* A DOF's frame G counts as a similarity (the rigid formula w x (p - o)) when its columns' squared
 * lengths agree and their dot products vanish within this, relative to the squared length; the
 * rigid formula then errs by the same relative amount, far below what the solvers notice. Frames
 * further off (a real non-uniform scale, or Blender's float-built rests of deep chains, measured up
 * to 2.5e-5 off orthonormal) take the linear field M (p - o), exact but a little slower. */
#define MR_SIMILARITY_EPS 1e-6

/* The Jacobian's fast path skips the similarity test of a DOF bone's frame G (and uses a Taylor
 * step for 1 / |G e|) when mr_skel_create has proven ||G^T G - I||_2 <= MR_JAC_PROVEN_DEV for
 * every pose in which the bone and its ancestors have unit scale (see frame_bound in
 * mr_skel_create). 1e-9 is a thousand times inside the similarity test's MR_SIMILARITY_EPS (which
 * then surely passes: |n_i - n_j| <= 2e-9, |d_ij| <= 1e-9, det G > 0) and makes the Taylor step's
 * error (3/8) t^2 (t = |G e|^2 - 1, |t| <= 1e-9 + rounding) below 1e-18, far under one ulp.
 * Rests given in double (robot descriptions, generated rigs) have frames off by rounding only
 * (~1e-15); Blender's float-stored rests (~1e-7 each) are not proven and take the test. */
#define MR_JAC_PROVEN_DEV 1e-9
/* What one level of the chain may add to a frame's singular values by rounding alone: the FK
 * products (two 3-term dot products an entry, entries <= ~1: < 1e-15 each, < 3e-15 in norm),
 * the quaternion's matrix (orthonormal up to a few ulps for any non-zero q: mr_quat_to_mat3_unchecked divides
 * by |q|^2) and the computation of the offset's own bound; 1e-13 allows thirty times that. */
#define MR_FRAME_ROUND 1e-13

/* mr_skel.dof_fast values. */
#define MR_FAST_GENERIC_AXIS 3
#define MR_FAST_PROVEN 4


struct mr_skel {
    size_t n;
    int *parent;
    int *depth;             /* root = 0 */
    size_t *pre;            /* depth-first preorder position: a is b or an ancestor of b iff */
    size_t *sub_end;        /*   pre[a] <= pre[b] < sub_end[a] (the Jacobian's O(1) test) */
    int *hinge_up;          /* the nearest of b and its ancestors with MR_BONE_NO_INHERIT_ROT, or -1 */
    double *rest;           /* n*16 */
    double *offs;           /* n*12: 3x4 of parent.rest^-1 * rest (root: rest) */
    double *length;
    unsigned *flags;
    int *inherit;
    unsigned char *fast;    /* fk_bone_fast(): FULL, inherits rotation, local location, or a root
                               with local location: rotscale = loc_mat = P*O */
    unsigned char *jac_proven; /* the bone's frame is within MR_JAC_PROVEN_DEV of a rotation whenever
                                  it and its ancestors have unit scale (mr_skel_create) */
    double *frame_bound;    /* the bound behind jac_proven: max |singular value - 1| of the frame */
    size_t *child_start;    /* n+1, CSR of direct children */
    size_t *child;          /* n */
    mr_joint_def *joint;
    size_t *first_dof;
    size_t *n_dof_bone;
    mr_dof *dofs;           /* capacity 4n */
    signed char *dof_fast;  /* capacity 4n: per DOF, what the Jacobian's fast path needs to know
                               (one load): -1 when it never applies (prismatic, stretch, a bone
                               ALIGNED under a parent), else MR_FAST_PROVEN if the bone's
                               jac_proven, or'ed with c (0..2) when the local rotation axis is
                               exactly the basis vector e_c (G e is then G's column c), else
                               MR_FAST_GENERIC_AXIS */
    size_t n_dofs;
};


static inline void mr_sk_set_bad(size_t *bad, size_t i)
{
    if (bad) *bad = i;
}

/* The parent transform of bone b (see the top of this file): pose.3x3 = A R S diag(post),
 * pose.t = h + L loc. mats holds the pose matrices of b's ancestors. */
void mr_sk_bone_frame(const mr_skel *s, size_t b, const double *mats, double A[9], double post[3],
                       double L[9], double h[3]);

/* Test hook: the same Jacobian without mr_skel_jacobian's fast path for the common rigid case
 * (jacobian.c, jacobian_rigid()): for tests, which check that both give the same columns, and
 * benchmarks. */
size_t mr_skel_jacobian_general(const mr_skel *s, const double *pose, const double *mats,
                                size_t n_eff, const size_t *eff_bone, const double *eff_local,
                                const unsigned char *orient, size_t n_cols, const size_t *cols,
                                double *J);

#endif /* MAREY_SKELETON_INTERNAL_H */
