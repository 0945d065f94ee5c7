/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * skeleton_object.h -- private to the binding: the layout of a Skeleton object and what
 * skeleton.c (the type) and ik.c (its IK methods) share.
 */
#ifndef MAREY_PY_SKELETON_OBJECT_H
#define MAREY_PY_SKELETON_OBJECT_H

#include "common.h"

#include "ik.h"
#include "skeleton.h"

/* Workspaces kept per Skeleton: an add-on alternates between a few goal sets (solve, bake,
 * compare); four covers that without holding much memory. */
#define SKEL_IK_CACHE 4
/* Goal sets up to this size are parsed into a stack array (no allocation per call). */
#define SKEL_GOALS_STACK 16

typedef struct skel_ik_slot {
    mr_ik *ik;              /* NULL: empty slot */
    mr_ik_goal *goals;      /* the goal set ik was built from (PyMem) */
    size_t n_goals;
    double *goal_err;       /* n_goals x 2 scratch for per-goal errors (PyMem) */
    unsigned long last_use; /* LRU stamp */
} skel_ik_slot;

typedef struct SkeletonObject {
    PyObject_HEAD
    mr_skel *skel;
    size_t n_bones;
    PyObject *names;        /* tuple of str, or NULL */
    double *mats;           /* n_bones x 16 scratch for fk/heads/tails/jacobian (PyMem) */
    skel_ik_slot cache[SKEL_IK_CACHE];
    unsigned long use_clock;
    int busy;               /* solve_frames() is running with the GIL released */
    int readers;            /* fk_batch() calls running with the GIL released */
} SkeletonObject;

mrpy_module_state *mrpy_skel_state(PyObject *self);

/* "bone 3" or "bone 3 ('forearm.L')" into buf, for messages. */
const char *mrpy_bone_label(SkeletonObject *self, size_t b, char *buf, size_t size);

/* RuntimeError when a solve_frames() of this Skeleton runs in another thread (or, with
 * also_readers, an fk_batch()), or when it was never initialized. */
int mrpy_skel_check_not_busy(const char *func, SkeletonObject *self, int also_readers);

/* A pose buffer of exactly n_bones x 10 numbers, validated by the core. The caller releases
 * `view` on success. */
int mrpy_skel_pose_buffer(const char *func, const char *name, SkeletonObject *self,
                          PyObject *obj, Py_buffer *view, int writable);

/* ik.c: drop every cached workspace (they were built on the old joints). */
void mrpy_skel_clear_cache(SkeletonObject *self);

/* ik.c: Skeleton.solve() and Skeleton.solve_frames(). */
PyObject *mrpy_skeleton_solve(SkeletonObject *self, PyObject *args, PyObject *kwds);
PyObject *mrpy_skeleton_solve_frames(SkeletonObject *self, PyObject *args, PyObject *kwds);

#endif /* MAREY_PY_SKELETON_OBJECT_H */
