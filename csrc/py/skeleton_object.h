/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * skeleton_object.h -- private to the binding: the layout of a Skeleton object and what
 * skeleton.c (the type) and ik.c (the IK type built on it) share.
 *
 * A Skeleton never changes shape while one of its methods runs. Every method, and every method
 * of an IK built on it, counts itself in `calls` for its whole duration (argument parsing
 * included, GIL released or not); __init__ and set_joint() refuse to run while `calls` is not
 * zero, whether the caller is another thread or a callback of the running method (an
 * argument's __float__ or __index__). `generation` changes whenever they succeed, so an IK
 * can tell that the skeleton it was built on has changed since. Both fields are only read and
 * written with the GIL held.
 */
#ifndef MAREY_PY_SKELETON_OBJECT_H
#define MAREY_PY_SKELETON_OBJECT_H

#include "common.h"

#include "skeleton.h"

typedef struct SkeletonObject {
    PyObject_HEAD
    mr_skel *skel;            /* NULL until __init__ succeeds */
    size_t n_bones;
    PyObject *names;          /* tuple of str, or NULL */
    double *mats;             /* n_bones x 16 scratch for fk/heads/tails/jacobian (PyMem) */
    unsigned long generation; /* bumped by every successful __init__ and set_joint() */
    int calls;                /* methods of this Skeleton or of an IK on it now running */
} SkeletonObject;

mrpy_module_state *mrpy_skel_state(PyObject *self);

/* "bone 3" or "bone 3 ('forearm.L')" into buf, for messages. */
const char *mrpy_bone_label(SkeletonObject *self, size_t b, char *buf, size_t size);

/* Start a method of (or on) this Skeleton: RuntimeError if it was never initialized, else
 * `calls` is counted up; every successful enter is paired with one mrpy_skel_leave. */
int mrpy_skel_enter(const char *func, SkeletonObject *self);
void mrpy_skel_leave(SkeletonObject *self);

/* A pose buffer of exactly n_bones x 10 numbers, validated by the core. The caller releases
 * `view` on success. */
int mrpy_skel_pose_buffer(const char *func, const char *name, SkeletonObject *self,
                          PyObject *obj, Py_buffer *view, int writable);

/* A new array('d') holding the rest pose of the skeleton (n_bones x 10). */
PyObject *mrpy_skel_rest_pose(const char *func, SkeletonObject *self);

/* ik.c: Skeleton.ik(). */
PyObject *mrpy_skeleton_ik(SkeletonObject *self, PyObject *args, PyObject *kwds);

#endif /* MAREY_PY_SKELETON_OBJECT_H */
