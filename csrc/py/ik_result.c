/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * ik_result.c -- the read-only results of the IK: SolveResult (IK.solve) and FramesResult
 * (IK.solve_frames), made in C only (calling the types is a TypeError).
 *
 * `converged` means the same in both: every goal of every frame solved is within tolerance.
 * A FramesResult also counts the frames that converged and gives each column of the per-frame
 * stats (converged, iterations, position error, orientation error, seconds) as an array('d').
 * Neither holds a reference that could form a cycle (arrays, tuples of floats), so neither
 * needs GC support.
 */
#include "common.h"

#include <stdio.h>

#include "structmember.h"

#include "ik_object.h"

/* Both types hold only references, each listed in their members as T_OBJECT_EX: one dealloc
 * releases them by that list. */
static void result_dealloc(PyObject *self)
{
    PyTypeObject *tp = Py_TYPE(self);
    for (PyMemberDef *m = PyType_GetSlot(tp, Py_tp_members); m != NULL && m->name; m++) {
        if (m->type == T_OBJECT_EX) {
            PyObject **field = (PyObject **)((char *)self + m->offset);
            Py_CLEAR(*field);
        }
    }
    freefunc tp_free = (freefunc)PyType_GetSlot(tp, Py_tp_free);
    tp_free(self);
    Py_DECREF(tp); /* heap types: instances own a reference to their type */
}

/* --- SolveResult ------------------------------------------------------------------------------ */

typedef struct SolveResultObject {
    PyObject_HEAD
    PyObject *pose;        /* array('d'), n_bones x 10 */
    PyObject *goal_errors; /* tuple of (position, orientation) per goal */
    char converged;
    int iterations;
    int attempts;
    double position_error;
    double orientation_error;
} SolveResultObject;

PyObject *mrpy_solve_result_new(mrpy_module_state *st, PyObject *pose, const mr_ik_result *r,
                                const double *goal_err, size_t n_goals)
{
    PyObject *errs = PyTuple_New((Py_ssize_t)n_goals);
    if (errs == NULL)
        goto error;
    for (size_t g = 0; g < n_goals; g++) {
        PyObject *e = Py_BuildValue("(dd)", goal_err[2 * g], goal_err[2 * g + 1]);
        if (e == NULL)
            goto error;
        PyTuple_SetItem(errs, (Py_ssize_t)g, e);
    }
    SolveResultObject *ro = (SolveResultObject *)mrpy_alloc(st, MRPY_TYPE_SOLVE_RESULT);
    if (ro == NULL)
        goto error;
    ro->pose = pose;
    ro->goal_errors = errs;
    ro->converged = (char)(r->converged != 0);
    ro->iterations = r->iterations;
    ro->attempts = r->attempts;
    ro->position_error = r->pos_err;
    ro->orientation_error = r->orient_err;
    return (PyObject *)ro;
error:
    Py_XDECREF(errs);
    Py_DECREF(pose);
    return NULL;
}

static PyObject *SolveResult_repr(SolveResultObject *self)
{
    char buf[160];
    /* %g of doubles through snprintf: PyUnicode_FromFormat has no float conversion. */
    snprintf(buf, sizeof buf, "SolveResult(converged=%s, iterations=%d, position_error=%.3g, "
             "orientation_error=%.3g)", self->converged ? "True" : "False", self->iterations,
             self->position_error, self->orientation_error);
    return PyUnicode_FromString(buf);
}

static PyMemberDef SolveResult_members[] = {
    {"pose", T_OBJECT_EX, offsetof(SolveResultObject, pose), READONLY,
     "array('d') of n_bones x 10: the solved basis of every bone"},
    {"goal_errors", T_OBJECT_EX, offsetof(SolveResultObject, goal_errors), READONLY,
     "per goal (position error, orientation error)"},
    {"converged", T_BOOL, offsetof(SolveResultObject, converged), READONLY,
     "every goal within tolerance"},
    {"iterations", T_INT, offsetof(SolveResultObject, iterations), READONLY,
     "iterations over all attempts"},
    {"attempts", T_INT, offsetof(SolveResultObject, attempts), READONLY,
     "1 + random restarts used"},
    {"position_error", T_DOUBLE, offsetof(SolveResultObject, position_error), READONLY,
     "max over goals of |effector - target|"},
    {"orientation_error", T_DOUBLE, offsetof(SolveResultObject, orientation_error), READONLY,
     "max over rotation goals of the angle to the target (rad)"},
    {NULL, 0, 0, 0, NULL}
};

static PyType_Slot SolveResult_slots[] = {
    {Py_tp_doc, "The result of IK.solve() (read-only)."},
    {Py_tp_dealloc, result_dealloc},
    {Py_tp_repr, SolveResult_repr},
    {Py_tp_members, SolveResult_members},
    {0, NULL}
};

static PyType_Spec SolveResult_spec = {
    "_marey.SolveResult", sizeof(SolveResultObject), 0,
    Py_TPFLAGS_DEFAULT | Py_TPFLAGS_DISALLOW_INSTANTIATION, SolveResult_slots
};

/* --- FramesResult ----------------------------------------------------------------------------- */

/* The columns of the per-frame stats, in MR_IK_STATS_STRIDE order. The core writes a 5th
 * column (seconds) once it times frames; until then `seconds` holds zeros. */
#define N_COLUMNS 5
static const char *const column_names[N_COLUMNS] = {"frame_converged", "iterations",
                                                    "position_errors", "orientation_errors",
                                                    "seconds"};

typedef struct FramesResultObject {
    PyObject_HEAD
    PyObject *out, *out_pose, *stats;
    PyObject *columns[N_COLUMNS]; /* array('d') of n_frames each */
    Py_ssize_t frames, converged_frames;
    char converged;
    double max_position_error, max_orientation_error, mean_iterations;
} FramesResultObject;

PyObject *mrpy_frames_result_new(mrpy_module_state *st, const mr_ik_summary *sum, PyObject *out,
                                 PyObject *out_pose, PyObject *stats, const double *stats_data,
                                 size_t n_frames)
{
    FramesResultObject *fr = (FramesResultObject *)mrpy_alloc(st, MRPY_TYPE_FRAMES_RESULT);
    if (fr == NULL)
        return NULL;
    fr->out = Py_NewRef(out);
    fr->out_pose = Py_NewRef(out_pose ? out_pose : Py_None);
    fr->stats = Py_NewRef(stats);
    fr->frames = (Py_ssize_t)sum->frames;
    fr->converged_frames = (Py_ssize_t)sum->converged;
    fr->converged = (char)(sum->converged == sum->frames);
    fr->max_position_error = sum->max_pos_err;
    fr->max_orientation_error = sum->max_orient_err;
    fr->mean_iterations = sum->mean_iterations;
    for (int c = 0; c < N_COLUMNS; c++) {
        Py_buffer v;
        if (mrpy_get_out_buffer("FramesResult", st, NULL, &v, 1, n_frames, &fr->columns[c]) < 0)
            goto error;
        double *col = (double *)v.buf;
        if (c < MR_IK_STATS_STRIDE) {
            for (size_t k = 0; k < n_frames; k++)
                col[k] = stats_data[k * MR_IK_STATS_STRIDE + (size_t)c];
        }
        PyBuffer_Release(&v);
    }
    return (PyObject *)fr;
error:
    Py_DECREF(fr);
    return NULL;
}

static PyObject *FramesResult_repr(FramesResultObject *self)
{
    char buf[200];
    snprintf(buf, sizeof buf, "FramesResult(frames=%zd, converged_frames=%zd, "
             "max_position_error=%.3g, max_orientation_error=%.3g)", self->frames,
             self->converged_frames, self->max_position_error, self->max_orientation_error);
    return PyUnicode_FromString(buf);
}

#define COLUMN(c, doc) {(char *)column_names[c], T_OBJECT_EX, \
                        offsetof(FramesResultObject, columns) + (c) * sizeof(PyObject *), \
                        READONLY, doc}

static PyMemberDef FramesResult_members[] = {
    {"frames", T_PYSSIZET, offsetof(FramesResultObject, frames), READONLY, "frames solved"},
    {"converged", T_BOOL, offsetof(FramesResultObject, converged), READONLY,
     "every frame converged"},
    {"converged_frames", T_PYSSIZET, offsetof(FramesResultObject, converged_frames), READONLY,
     "how many frames converged"},
    {"max_position_error", T_DOUBLE, offsetof(FramesResultObject, max_position_error), READONLY,
     "max over frames and goals of |effector - target|"},
    {"max_orientation_error", T_DOUBLE, offsetof(FramesResultObject, max_orientation_error),
     READONLY, "max over frames and rotation goals of the angle to the target (rad)"},
    {"mean_iterations", T_DOUBLE, offsetof(FramesResultObject, mean_iterations), READONLY,
     "iterations per frame, on average"},
    {"out", T_OBJECT_EX, offsetof(FramesResultObject, out), READONLY,
     "frames x n_bones x 4 local rotation quaternions (the out buffer)"},
    {"out_pose", T_OBJECT_EX, offsetof(FramesResultObject, out_pose), READONLY,
     "frames x n_bones x 10 poses (the out_pose buffer), or None"},
    {"stats", T_OBJECT_EX, offsetof(FramesResultObject, stats), READONLY,
     "frames x STATS_STRIDE per-frame stats (the stats buffer)"},
    COLUMN(0, "per frame: 1.0 where it converged, else 0.0"),
    COLUMN(1, "per frame: iterations"),
    COLUMN(2, "per frame: max over goals of the position error"),
    COLUMN(3, "per frame: max over rotation goals of the orientation error (rad)"),
    COLUMN(4, "per frame: the solve time in seconds"),
    {NULL, 0, 0, 0, NULL}
};

#undef COLUMN

static PyType_Slot FramesResult_slots[] = {
    {Py_tp_doc, "The result of IK.solve_frames() (read-only)."},
    {Py_tp_dealloc, result_dealloc},
    {Py_tp_repr, FramesResult_repr},
    {Py_tp_members, FramesResult_members},
    {0, NULL}
};

static PyType_Spec FramesResult_spec = {
    "_marey.FramesResult", sizeof(FramesResultObject), 0,
    Py_TPFLAGS_DEFAULT | Py_TPFLAGS_DISALLOW_INSTANTIATION, FramesResult_slots
};

int mrpy_ik_result_exec(PyObject *module)
{
    if (mrpy_add_type(module, MRPY_TYPE_SOLVE_RESULT, &SolveResult_spec) < 0 ||
        mrpy_add_type(module, MRPY_TYPE_FRAMES_RESULT, &FramesResult_spec) < 0)
        return -1;
    return 0;
}

PyMethodDef mrpy_ik_result_methods[] = {
    {NULL, NULL, 0, NULL} /* types only */
};
