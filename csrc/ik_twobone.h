/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * ik_twobone.h -- the closed-form IK of a two-bone chain (a limb: upper arm + forearm, thigh +
 * shin), with Blender's pole semantics, the previous frame's plane or the rest bend, a hinge
 * limit and stretch. The derivation is in ik_twobone.c, beside the code.
 *
 * Everything is in one frame, the "chain space" (for a bake: the armature space of the frame
 * being solved, after the chain root's parent is evaluated). Each bone points along its local +Y
 * axis, as Blender's bones do; orientations are unit quaternions (w, x, y, z) mapping bone-local
 * vectors to chain space. The start pose is the one Blender's IK starts from at this frame (the
 * bones' animated basis, not a previous solution: Blender's IK keeps no state between frames).
 *
 * The three cases of the seed (issue #9 item 6), each reported in mr_twobone_result.flags:
 *   two solutions   the middle joint bends either way (theta = phi +- delta below); the one closer
 *                   to the start (the rest bend, turned into the pole's plane when there is a pole)
 *                   is taken; a hinge limit excluding it clamps it at the bound (MR_TWOBONE_LIMIT),
 *                   as Blender's IK does, rather than switching to the other bend.
 *   a range         the plane is undefined (pole on the root-target line, a target on the root, a
 *                   straight free chain): the previous frame's plane is kept when given, else the
 *                   start's (MR_TWOBONE_RANGE).
 *   no solution     out of reach: the chain as straight as the joint allows, pointing at the target
 *                   (MR_TWOBONE_FAR), or stretched uniformly to reach it when stretch_max allows
 *                   (MR_TWOBONE_STRETCH); too close (inside |l1 - l2|): folded as far as it goes
 *                   (MR_TWOBONE_NEAR).
 */
#ifndef MAREY_IK_TWOBONE_H
#define MAREY_IK_TWOBONE_H

#include "marey.h"

#ifdef __cplusplus
extern "C" {
#endif

/* mr_twobone_result.flags */
#define MR_TWOBONE_RANGE 1u   /* plane undefined by the pole/start: previous (or start) plane kept */
#define MR_TWOBONE_FAR 2u     /* target beyond reach: straight towards it, tip short of it */
#define MR_TWOBONE_NEAR 4u    /* target inside the inner radius: folded towards it */
#define MR_TWOBONE_STRETCH 8u /* reached by stretching both bones by `stretch` */
#define MR_TWOBONE_LIMIT 16u  /* the hinge limit clamped the middle joint: the tip is off target */
#define MR_TWOBONE_POLE 32u   /* the pole defined the plane (Blender's pre-solve pole rotation) */

typedef struct mr_twobone {
    double root[3];       /* the chain root: bone 1's head */
    double q1[4], q2[4];  /* start orientations of bone 1 and bone 2 (unit, chain space) */
    double len1, len2;    /* bone lengths, > 0; bone 2's head is bone 1's tail (connected) */
    int hinge;            /* 1: the middle joint turns only about hinge_axis (Blender: lock_ik_y and
                             lock_ik_z -> the X axis): then the result is Blender's IK's; 0: free,
                             it turns about the normal of the chain's plane (the smallest turn;
                             Blender's iteration ends elsewhere for a free joint, see the .c) */
    double hinge_axis[3]; /* unit, bone 2's local frame (hinge only) */
    int use_limit;        /* limit on the middle joint's turn theta, the change from the start */
    double limit_min, limit_max; /* radians, min <= max (absolute limits: subtract the start angle) */
    double stretch_max;   /* 0: rigid; >= 1: both bones may scale by up to this factor to reach */
} mr_twobone;

typedef struct mr_twobone_goal {
    double target[3];     /* where bone 2's tail goes */
    int use_pole;         /* Blender's pole: see ik_twobone.c */
    double pole[3];
    double pole_angle;    /* radians (Blender's pole_angle) */
    int use_prev;         /* keep the previous frame's plane (prev_normal) where the plane is free:
                             always without a pole, and in the range case with one */
    double prev_normal[3];/* any length > 0: the previous result's `normal` */
} mr_twobone_goal;

typedef struct mr_twobone_result {
    double q1[4], q2[4];  /* solved orientations (unit, chain space) */
    double elbow[3];      /* bone 2's head */
    double tip[3];        /* bone 2's tail (the target when reached) */
    double normal[3];     /* unit normal of the chain's plane: the middle joint's axis (pass it as
                             prev_normal next frame) */
    double theta;         /* the middle joint's turn about its axis, radians */
    double stretch;       /* the factor both bones are scaled by along their length; 1 when rigid */
    unsigned flags;       /* MR_TWOBONE_* */
} mr_twobone_result;

/* Solve; out is written only on MR_OK. Status:
 *   MR_ERR_ARG       NULL pointer, limit_min > limit_max, stretch_max in (0, 1) or negative;
 *   MR_ERR_NONFINITE a NaN or infinity in any input used;
 *   MR_ERR_ZERO      a bone length <= 0, a zero hinge axis or prev_normal;
 *   MR_ERR_NOT_UNIT  q1, q2 or the hinge axis not unit within MR_UNIT_EPS. */
mr_status mr_twobone_solve(const mr_twobone *chain, const mr_twobone_goal *goal,
                           mr_twobone_result *out);

#ifdef __cplusplus
}
#endif

#endif /* MAREY_IK_TWOBONE_H */
