/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * py/track.c -- the binding family "track": csrc/track.h's batch kernels over rotation tracks.
 *
 *   pose_quat_normalize(q)                        n*4 -> n*4, Blender's zero rule
 *   axis_angle_track_to_quat(aa)                  n*4 (angle, x, y, z) -> n*4 quaternions
 *   quat_track_to_axis_angle(q, seed=None)        n*4 -> n*4 continuous (angle, x, y, z)
 *   quat_track_to_euler_snap(q, order, compat=None)  n*4 -> n*3, gimbal lock snapped
 *   slerp_refine(frames, quats, target, tolerance, min_segment, samples, compat=None)
 *       -> (frames, quats, max_error, unmet)
 *
 * Inputs: any flat sequence of floats or float64 buffer; each is first copied into an
 * array('d') owned here, so no callback of the caller's objects can run (or change a size)
 * while the kernel works, and the GIL is released around it. Outputs are new array('d').
 * Errors: TypeError / ValueError whose message starts with the function's name.
 */
#ifndef Py_LIMITED_API
#define Py_LIMITED_API 0x030B0000
#endif
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "../marey.h"
#include "../track.h"

/* TODO: use common.h (branch binding's py/ split): these small helpers stand in until then. */

static PyObject *track_raise(const char *func, mr_status st, const char *name, size_t index,
                             int indexed)
{
    PyObject *exc = (st == MR_ERR_NOMEM) ? PyExc_MemoryError : PyExc_ValueError;
    if (indexed)
        PyErr_Format(exc, "%s(): %s: at row %zu of %s", func, mr_status_str(st), index, name);
    else
        PyErr_Format(exc, "%s(): %s", func, mr_status_str(st));
    return NULL;
}

/* A flat float64 copy of obj: a new array('d') in *holder, its data in *data, its length in *n
 * (a multiple of width, checked). Returns 0, or -1 with TypeError/ValueError set. */
static int track_doubles(const char *func, const char *name, PyObject *obj, size_t width,
                         PyObject **holder, const double **data, size_t *n)
{
    *holder = NULL;
    PyObject *array_mod = PyImport_ImportModule("array");
    if (array_mod == NULL)
        return -1;
    PyObject *array_type = PyObject_GetAttrString(array_mod, "array");
    Py_DECREF(array_mod);
    if (array_type == NULL)
        return -1;
    PyObject *arr = PyObject_CallFunction(array_type, "sO", "d", obj);
    Py_DECREF(array_type);
    if (arr == NULL) {
        if (PyErr_ExceptionMatches(PyExc_TypeError) || PyErr_ExceptionMatches(PyExc_ValueError) ||
            PyErr_ExceptionMatches(PyExc_OverflowError)) {
            PyErr_Clear();
            PyErr_Format(PyExc_TypeError, "%s(): %s must be a flat sequence of floats", func, name);
        }
        return -1;
    }
    Py_buffer view;
    if (PyObject_GetBuffer(arr, &view, PyBUF_SIMPLE) < 0) {
        Py_DECREF(arr);
        return -1;
    }
    size_t count = (size_t)view.len / sizeof(double);
    const double *buf = view.buf;
    /* array('d') keeps its storage while we hold the only reference and no export: the view
     * is released at once (the array object owns the memory). */
    PyBuffer_Release(&view);
    if (count % width != 0) {
        Py_DECREF(arr);
        PyErr_Format(PyExc_ValueError, "%s(): %s has %zu values, not a multiple of %zu", func,
                     name, count, width);
        return -1;
    }
    *holder = arr;
    *data = buf;
    *n = count / width;
    return 0;
}

/* A new array('d') holding count doubles from p. */
static PyObject *track_array(const double *p, size_t count)
{
    if (count > (size_t)PY_SSIZE_T_MAX / sizeof(double))
        return PyErr_NoMemory();
    PyObject *bytes = PyBytes_FromStringAndSize((const char *)p, (Py_ssize_t)(count * sizeof(double)));
    if (bytes == NULL)
        return NULL;
    PyObject *array_mod = PyImport_ImportModule("array");
    PyObject *out = NULL;
    if (array_mod != NULL) {
        out = PyObject_CallMethod(array_mod, "array", "sO", "d", bytes);
        Py_DECREF(array_mod);
    }
    Py_DECREF(bytes);
    return out;
}

/* Output storage for rows*width doubles (overflow-checked). */
static double *track_alloc(size_t rows, size_t width)
{
    if (rows > SIZE_MAX / (width * sizeof(double)) ||
        rows * width * sizeof(double) > (size_t)PY_SSIZE_T_MAX) {
        PyErr_NoMemory();
        return NULL;
    }
    double *p = PyMem_Malloc(rows * width * sizeof(double) + 1); /* +1: never malloc(0) */
    if (p == NULL)
        PyErr_NoMemory();
    return p;
}

/* An optional vector of exactly `width` finite floats (None: absent -> 0; given -> 1). */
static int track_opt_vec(const char *func, const char *name, PyObject *obj, double *out,
                         size_t width)
{
    if (obj == NULL || obj == Py_None)
        return 0;
    PyObject *holder;
    const double *d;
    size_t n;
    if (track_doubles(func, name, obj, width, &holder, &d, &n) < 0)
        return -1;
    if (n != 1) {
        Py_DECREF(holder);
        PyErr_Format(PyExc_ValueError, "%s(): %s must have %zu components", func, name, width);
        return -1;
    }
    memcpy(out, d, width * sizeof(double));
    Py_DECREF(holder);
    return 1;
}

static int track_order(const char *func, PyObject *obj, mr_euler_order *order)
{
    if (!PyUnicode_Check(obj)) {
        PyErr_Format(PyExc_TypeError, "%s(): order must be a string such as 'XYZ'", func);
        return -1;
    }
    Py_ssize_t len;
    const char *s = PyUnicode_AsUTF8AndSize(obj, &len);
    if (s == NULL || (size_t)len != strlen(s) || mr_euler_order_parse(s, order) != MR_OK) {
        PyErr_Clear();
        PyErr_Format(PyExc_ValueError, "%s(): unknown Euler order %R", func, obj);
        return -1;
    }
    return 0;
}

/* One input track -> one output track of the same row count. */
typedef enum { T_POSE_QUAT, T_AXIS_ANGLE_TO_QUAT, T_QUAT_TO_AXIS_ANGLE, T_QUAT_TO_EULER } track_op;

static PyObject *track_map(const char *func, track_op op, PyObject *args, PyObject *kwargs)
{
    static char *kw_q[] = {"q", NULL};
    static char *kw_aa[] = {"aa", NULL};
    static char *kw_seed[] = {"q", "seed", NULL};
    static char *kw_euler[] = {"q", "order", "compat", NULL};
    PyObject *oin, *oextra = NULL, *oorder = NULL;
    int ok;
    char fmt[32];
    switch (op) {
    case T_POSE_QUAT:
        snprintf(fmt, sizeof fmt, "O:%s", func);
        ok = PyArg_ParseTupleAndKeywords(args, kwargs, fmt, kw_q, &oin);
        break;
    case T_AXIS_ANGLE_TO_QUAT:
        snprintf(fmt, sizeof fmt, "O:%s", func);
        ok = PyArg_ParseTupleAndKeywords(args, kwargs, fmt, kw_aa, &oin);
        break;
    case T_QUAT_TO_AXIS_ANGLE:
        snprintf(fmt, sizeof fmt, "O|O:%s", func);
        ok = PyArg_ParseTupleAndKeywords(args, kwargs, fmt, kw_seed, &oin, &oextra);
        break;
    default:
        snprintf(fmt, sizeof fmt, "OO|O:%s", func);
        ok = PyArg_ParseTupleAndKeywords(args, kwargs, fmt, kw_euler, &oin, &oorder, &oextra);
        break;
    }
    if (!ok)
        return NULL;
    mr_euler_order order = MR_EULER_XYZ;
    if (oorder != NULL && track_order(func, oorder, &order) < 0)
        return NULL;
    double extra[4];
    size_t extra_w = op == T_QUAT_TO_EULER ? 3 : 4;
    int has_extra = track_opt_vec(func, op == T_QUAT_TO_EULER ? "compat" : "seed", oextra, extra,
                                  extra_w);
    if (has_extra < 0)
        return NULL;
    PyObject *holder;
    const double *in;
    size_t n;
    const char *in_name = op == T_AXIS_ANGLE_TO_QUAT ? "aa" : "q";
    if (track_doubles(func, in_name, oin, 4, &holder, &in, &n) < 0)
        return NULL;
    size_t out_w = op == T_QUAT_TO_EULER ? 3 : 4;
    double *out = track_alloc(n, out_w);
    if (out == NULL) {
        Py_DECREF(holder);
        return NULL;
    }
    size_t bad = 0;
    mr_status st = MR_OK;
    const double *ex = has_extra ? extra : NULL;
    Py_BEGIN_ALLOW_THREADS
    switch (op) {
    case T_POSE_QUAT: st = mr_track_pose_quat_n(in, n, out, &bad); break;
    case T_AXIS_ANGLE_TO_QUAT: st = mr_track_axis_angle_to_quat_n(in, n, out, &bad); break;
    case T_QUAT_TO_AXIS_ANGLE: st = mr_track_quat_to_axis_angle_n(in, n, ex, out, &bad); break;
    case T_QUAT_TO_EULER: st = mr_track_quat_to_euler_snap_n(in, order, ex, n, out, &bad); break;
    }
    Py_END_ALLOW_THREADS
    Py_DECREF(holder);
    PyObject *result = st ? track_raise(func, st, in_name, bad, n > 0) : track_array(out, n * out_w);
    PyMem_Free(out);
    return result;
}

static PyObject *py_pose_quat_normalize(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return track_map("pose_quat_normalize", T_POSE_QUAT, args, kwargs);
}

static PyObject *py_axis_angle_track_to_quat(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return track_map("axis_angle_track_to_quat", T_AXIS_ANGLE_TO_QUAT, args, kwargs);
}

static PyObject *py_quat_track_to_axis_angle(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return track_map("quat_track_to_axis_angle", T_QUAT_TO_AXIS_ANGLE, args, kwargs);
}

static PyObject *py_quat_track_to_euler_snap(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return track_map("quat_track_to_euler_snap", T_QUAT_TO_EULER, args, kwargs);
}

static PyObject *py_slerp_refine(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    const char *func = "slerp_refine";
    static char *kw[] = {"frames", "quats", "target", "tolerance", "min_segment", "samples",
                         "compat", NULL};
    PyObject *ofr, *oq, *otarget, *ocompat = NULL;
    double tol, min_seg;
    int samples;
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "OOOddi|O:slerp_refine", kw, &ofr, &oq,
                                     &otarget, &tol, &min_seg, &samples, &ocompat))
        return NULL;
    if (!(tol > 0.0 && tol < 1e300) || !(min_seg > 0.0 && min_seg < 1e300) || samples < 1) {
        PyErr_Format(PyExc_ValueError, "%s(): tolerance and min_segment must be positive and "
                     "finite, samples at least 1", func);
        return NULL;
    }
    int target = MR_TRACK_TARGET_QUAT;
    if (!PyUnicode_Check(otarget)) {
        PyErr_Format(PyExc_TypeError, "%s(): target must be 'QUATERNION' or an Euler order", func);
        return NULL;
    }
    if (PyUnicode_CompareWithASCIIString(otarget, "QUATERNION") != 0) {
        mr_euler_order order;
        if (track_order(func, otarget, &order) < 0)
            return NULL;
        target = (int)order;
    }
    double compat[3];
    int has_compat = track_opt_vec(func, "compat", ocompat, compat, 3);
    if (has_compat < 0)
        return NULL;
    PyObject *hf, *hq;
    const double *fr, *q;
    size_t nf, nq;
    if (track_doubles(func, "frames", ofr, 1, &hf, &fr, &nf) < 0)
        return NULL;
    if (track_doubles(func, "quats", oq, 4, &hq, &q, &nq) < 0) {
        Py_DECREF(hf);
        return NULL;
    }
    if (nf != nq || nf == 0) {
        Py_DECREF(hf);
        Py_DECREF(hq);
        PyErr_Format(PyExc_ValueError, "%s(): need one quaternion per frame and at least one "
                     "frame (got %zu frames, %zu quaternions)", func, nf, nq);
        return NULL;
    }
    mr_track_refine res;
    size_t bad = 0;
    mr_status st;
    Py_BEGIN_ALLOW_THREADS
    st = mr_track_slerp_refine(fr, q, nf, target, has_compat ? compat : NULL, tol, min_seg,
                               samples, &res, &bad);
    Py_END_ALLOW_THREADS
    Py_DECREF(hf);
    Py_DECREF(hq);
    if (st)
        return track_raise(func, st, "the keys", bad, st != MR_ERR_ARG);
    PyObject *f = track_array(res.frames, res.n);
    PyObject *qq = f ? track_array(res.quats, 4 * res.n) : NULL;
    PyObject *out = qq ? Py_BuildValue("(OOdn)", f, qq, res.max_error, (Py_ssize_t)res.unmet) : NULL;
    Py_XDECREF(f);
    Py_XDECREF(qq);
    mr_track_refine_free(&res);
    return out;
}

#define KW (METH_VARARGS | METH_KEYWORDS)
#define TRACK_FN(name, doc) {#name, (PyCFunction)(void (*)(void))py_##name, KW, doc}

PyMethodDef mrpy_track_methods[] = {
    TRACK_FN(pose_quat_normalize, "pose_quat_normalize($module, q)\n--\n\n"
             "Flat n*4 quaternion channel values -> n*4 unit quaternions as Blender's pose "
             "evaluation reads them: a zero row (in float32) is (0, 1, 0, 0), a half turn about X."),
    TRACK_FN(axis_angle_track_to_quat, "axis_angle_track_to_quat($module, aa)\n--\n\n"
             "Flat n*4 Blender axis-angle rows (angle, x, y, z) -> n*4 unit quaternions; a zero "
             "axis is the identity, as Blender evaluates it."),
    TRACK_FN(quat_track_to_axis_angle, "quat_track_to_axis_angle($module, q, seed=None)\n--\n\n"
             "Flat n*4 unit quaternions -> n*4 Blender axis-angle rows (angle, x, y, z) without "
             "jumps, the first row closest to seed (a row) if given."),
    TRACK_FN(quat_track_to_euler_snap, "quat_track_to_euler_snap($module, q, order, compat=None)"
             "\n--\n\nFlat n*4 unit quaternions -> n*3 compatible Euler angles; a frame within "
             "5e-7 rad of gimbal lock is set exactly into it, its outer angles split from the "
             "previous frame's."),
    TRACK_FN(slerp_refine, "slerp_refine($module, frames, quats, target, tolerance, min_segment, "
             "samples, compat=None)\n--\n\nThe keys plus midpoints until LINEAR curves of target "
             "('QUATERNION' or an Euler order), stored in float32, follow slerp between the keys "
             "within tolerance (rad). Returns (frames, quats, max_error, unmet)."),
    {NULL, NULL, 0, NULL}
};

int mrpy_track_exec(PyObject *module)
{
    PyObject *snap = PyFloat_FromDouble(MR_TRACK_GIMBAL_SNAP);
    if (snap == NULL)
        return -1;
    if (PyModule_AddObject(module, "TRACK_GIMBAL_SNAP", snap) < 0) {
        Py_DECREF(snap);
        return -1;
    }
    return 0;
}
