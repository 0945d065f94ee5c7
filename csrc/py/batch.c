/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * batch.c -- the batch rotation functions of rotation.h (mr_*_n): float64 buffers in, a float64
 * buffer out (a new array('d') unless out= is given), the GIL released around the core's loops,
 * which touch no Python object. An out that overlaps an input is refused unless in-place use is
 * documented (quat_make_continuous, slerp_batch's q0/q1).
 */
#include "common.h"

#include <stdio.h>

#include "rotation.h"

static PyObject *py_slerp_batch(PyObject *self, PyObject *args, PyObject *kwargs)
{
    static char *kwlist[] = {"q0", "q1", "t", "out", NULL};
    const char *func = "slerp_batch";
    PyObject *o0, *o1, *ot, *oout = NULL, *result = NULL;
    Py_buffer b0 = {0}, b1 = {0}, bt = {0}, bo = {0};
    size_t n0, n1, nt, bad = 0;
    if (!mrpy_parse_args(func, args, kwargs, "OOO|O", kwlist, &o0, &o1, &ot, &oout))
        return NULL;
    if (mrpy_get_f64_buffer(func, "q0", o0, &b0, 4, &n0, 0) < 0 ||
        mrpy_get_f64_buffer(func, "q1", o1, &b1, 4, &n1, 0) < 0 ||
        mrpy_get_f64_buffer(func, "t", ot, &bt, 1, &nt, 0) < 0)
        goto error;
    if (n1 != n0 || nt != n0) {
        PyErr_Format(PyExc_ValueError,
                     "%s(): q0, q1 and t must hold the same number of elements (n*4, n*4, n), "
                     "not %zu, %zu and %zu", func, n0, n1, nt);
        goto error;
    }
    if (mrpy_get_out_buffer(func, mrpy_state(self), oout, &bo, 4, n0, &result) < 0)
        goto error;
    if (mrpy_check_alias(func, &bo, &b0, "q0", 1) < 0 ||
        mrpy_check_alias(func, &bo, &b1, "q1", 1) < 0 ||
        mrpy_check_alias(func, &bo, &bt, "t", 0) < 0)
        goto error;
    mr_status st;
    Py_BEGIN_ALLOW_THREADS
    st = mr_slerp_n(b0.buf, b1.buf, bt.buf, n0, bo.buf, &bad);
    Py_END_ALLOW_THREADS
    if (st != MR_OK) {
        mrpy_raise_status_at(func, st, "q0, q1, t", bad);
        goto error;
    }
    goto done;
error:
    Py_CLEAR(result);
done:
    PyBuffer_Release(&b0);
    PyBuffer_Release(&b1);
    PyBuffer_Release(&bt);
    PyBuffer_Release(&bo);
    return result;
}

/* The shape of the one-input batch functions: in (stride in_n) -> out (stride out_n). */
typedef enum {
    B_EULER_TO_QUAT, B_QUAT_TO_EULER, B_QUAT_TO_MAT3, B_MAT3_TO_QUAT, B_MAKE_CONTINUOUS,
    B_EULER_TRACK_TO_QUAT, B_QUAT_TRACK_TO_EULER
} batch_op;

static PyObject *call_batch(PyObject *self, const char *func, batch_op op, PyObject *args,
                            PyObject *kwargs)
{
    /* Argument lists as in the stub: (x[, order], out=None[, compat=None]). */
    static char *kw_euler[] = {"angles", "order", "out", NULL};
    static char *kw_to_euler[] = {"q", "order", "out", "compat", NULL};
    static char *kw_q[] = {"q", "out", NULL};
    static char *kw_m[] = {"m", "out", NULL};
    PyObject *oin, *oorder = NULL, *oout = NULL, *ocompat = NULL, *result = NULL;
    Py_buffer bin = {0}, bo = {0};
    size_t in_n, out_n, n, bad = 0;
    mr_euler_order order = MR_EULER_XYZ;
    double compat[3];
    int has_compat = 0, ok;
    const char *in_name;
    switch (op) {
    case B_EULER_TO_QUAT:
    case B_EULER_TRACK_TO_QUAT:
        ok = mrpy_parse_args(func, args, kwargs, "O|OO", kw_euler, &oin, &oorder, &oout);
        in_name = "angles", in_n = 3, out_n = 4;
        break;
    case B_QUAT_TO_EULER:
    case B_QUAT_TRACK_TO_EULER:
        ok = mrpy_parse_args(func, args, kwargs, "O|OOO", kw_to_euler, &oin, &oorder, &oout,
                                         &ocompat);
        in_name = "q", in_n = 4, out_n = 3;
        break;
    case B_MAT3_TO_QUAT:
        ok = mrpy_parse_args(func, args, kwargs, "O|O", kw_m, &oin, &oout);
        in_name = "m", in_n = 9, out_n = 4;
        break;
    default: /* B_QUAT_TO_MAT3, B_MAKE_CONTINUOUS */
        ok = mrpy_parse_args(func, args, kwargs, "O|O", kw_q, &oin, &oout);
        in_name = "q", in_n = 4, out_n = (op == B_QUAT_TO_MAT3) ? 9 : 4;
        break;
    }
    if (!ok)
        return NULL;
    if (oorder != NULL && mrpy_parse_order(func, oorder, &order) < 0)
        return NULL;
    has_compat = mrpy_parse_opt_vec(func, "compat", ocompat, compat, 3);
    if (has_compat < 0)
        return NULL;
    if (mrpy_get_f64_buffer(func, in_name, oin, &bin, in_n, &n, 0) < 0)
        return NULL;
    if (mrpy_get_out_buffer(func, mrpy_state(self), oout, &bo, out_n, n, &result) < 0)
        goto error;
    /* In place is documented for quat_make_continuous only (same sizes, the core allows it). */
    if (mrpy_check_alias(func, &bo, &bin, in_name, op == B_MAKE_CONTINUOUS) < 0)
        goto error;
    const double *in = bin.buf;
    double *out = bo.buf;
    const double *cp = has_compat ? compat : NULL;
    mr_status st = MR_OK;
    Py_BEGIN_ALLOW_THREADS
    switch (op) {
    case B_EULER_TO_QUAT: st = mr_euler_to_quat_n(in, order, n, out, &bad); break;
    case B_QUAT_TO_EULER: st = mr_quat_to_euler_n(in, order, cp, n, out, &bad); break;
    case B_QUAT_TO_MAT3: st = mr_quat_to_mat3_n(in, n, out, &bad); break;
    case B_MAT3_TO_QUAT: st = mr_mat3_to_quat_n(in, n, out, &bad); break;
    case B_MAKE_CONTINUOUS: st = mr_quat_make_continuous_n(in, n, out, &bad); break;
    case B_EULER_TRACK_TO_QUAT: st = mr_euler_track_to_quat_n(in, order, n, out, &bad); break;
    case B_QUAT_TRACK_TO_EULER: st = mr_quat_track_to_euler_n(in, order, cp, n, out, &bad); break;
    }
    Py_END_ALLOW_THREADS
    if (st != MR_OK) {
        if (op == B_MAT3_TO_QUAT) {
            char detail[96];
            snprintf(detail, sizeof detail, "at element %zu of m", bad);
            mrpy_raise_matrix(func, st, "a matrix", detail);
        } else {
            mrpy_raise_status_at(func, st, in_name, bad);
        }
        goto error;
    }
    goto done;
error:
    Py_CLEAR(result);
done:
    PyBuffer_Release(&bin);
    PyBuffer_Release(&bo);
    return result;
}

#define BATCH(pyname, op)                                                                      \
    static PyObject *py_##pyname(PyObject *self, PyObject *args, PyObject *kwargs)             \
    {                                                                                          \
        return call_batch(self, #pyname, op, args, kwargs);                                    \
    }

BATCH(euler_to_quat_batch, B_EULER_TO_QUAT)
BATCH(quat_to_euler_batch, B_QUAT_TO_EULER)
BATCH(quat_to_matrix_batch, B_QUAT_TO_MAT3)
BATCH(matrix_to_quat_batch, B_MAT3_TO_QUAT)
BATCH(quat_make_continuous, B_MAKE_CONTINUOUS)
BATCH(euler_track_to_quat, B_EULER_TRACK_TO_QUAT)
BATCH(quat_track_to_euler, B_QUAT_TRACK_TO_EULER)

PyMethodDef mrpy_batch_methods[] = {
    MRPY_FN(slerp_batch, "slerp_batch($module, q0, q1, t, out=None)\n--\n\n"
               "Return n*4 slerps of buffers q0 (n*4), q1 (n*4), t (n)."),
    MRPY_FN(euler_to_quat_batch,
            "euler_to_quat_batch($module, angles, order='XYZ', out=None)\n--\n\n"
               "Return n*4 quaternions of n*3 Euler angles."),
    MRPY_FN(quat_to_euler_batch, "quat_to_euler_batch($module, q, order='XYZ', out=None, "
                            "compat=None)\n--\n\n"
               "Return n*3 Euler angles of n*4 quaternions, each compatible with the previous."),
    MRPY_FN(quat_to_matrix_batch, "quat_to_matrix_batch($module, q, out=None)\n--\n\n"
               "Return n*9 row-major matrices of n*4 unit quaternions."),
    MRPY_FN(matrix_to_quat_batch, "matrix_to_quat_batch($module, m, out=None)\n--\n\n"
               "Return n*4 quaternions of n*9 row-major rotation matrices."),
    MRPY_FN(quat_make_continuous, "quat_make_continuous($module, q, out=None)\n--\n\n"
               "Return n*4 sign-continuous quaternions; out may be q (in place)."),
    MRPY_FN(euler_track_to_quat,
            "euler_track_to_quat($module, angles, order='XYZ', out=None)\n--\n\n"
               "Return n*4 sign-continuous quaternions of an n*3 Euler track."),
    MRPY_FN(quat_track_to_euler, "quat_track_to_euler($module, q, order='XYZ', out=None, "
                            "compat=None)\n--\n\n"
               "Return an n*3 Euler track without 2 pi jumps of n*4 quaternions."),
    {NULL, NULL, 0, NULL}
};

int mrpy_batch_exec(PyObject *module)
{
    (void)module; /* functions only */
    return 0;
}
