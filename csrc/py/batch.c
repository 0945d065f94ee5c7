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
#include "mr_math.h"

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

/* quat_mul_batch(a, b, out=None, conjugate_a=False, conjugate_b=False): out_i = a_i b_i (a
 * applied after b as rotations), with a_i (b_i) conjugated first when asked. a and b are n*4 each,
 * or one of them a single quaternion (4 numbers) used for every element (a constant rest or
 * alignment rotation against a per-frame track: the retarget's inverse FK). Any finite
 * quaternions (unit not required). out may not overlap an input. */
static PyObject *py_quat_mul_batch(PyObject *self, PyObject *args, PyObject *kwargs)
{
    static char *kwlist[] = {"a", "b", "out", "conjugate_a", "conjugate_b", NULL};
    const char *func = "quat_mul_batch";
    PyObject *oa, *ob, *oout = NULL, *result = NULL;
    int conj_a = 0, conj_b = 0;
    Py_buffer ba = {0}, bb = {0}, bo = {0};
    size_t na, nb, n, bad = 0;
    int nonfinite = 0;
    if (!mrpy_parse_args(func, args, kwargs, "OO|Opp", kwlist, &oa, &ob, &oout, &conj_a, &conj_b))
        return NULL;
    if (mrpy_get_f64_buffer(func, "a", oa, &ba, 4, &na, 0) < 0 ||
        mrpy_get_f64_buffer(func, "b", ob, &bb, 4, &nb, 0) < 0)
        goto error;
    if (na != nb && na != 1 && nb != 1) {
        PyErr_Format(PyExc_ValueError,
                     "%s(): a and b must hold the same number of quaternions (or one of them "
                     "exactly one), not %zu and %zu", func, na, nb);
        goto error;
    }
    n = (na == 1) ? nb : na;
    if (mrpy_get_out_buffer(func, mrpy_state(self), oout, &bo, 4, n, &result) < 0)
        goto error;
    if (mrpy_check_alias(func, &bo, &ba, "a", 0) < 0 || mrpy_check_alias(func, &bo, &bb, "b", 0) < 0)
        goto error;
    {
        const double *a = ba.buf, *b = bb.buf;
        double *out = bo.buf;
        const size_t sa = (na == 1) ? 0 : 4, sb = (nb == 1) ? 0 : 4;
        Py_BEGIN_ALLOW_THREADS
        /* Validate everything first: on error out stays untouched. */
        for (size_t i = 0; i < n && !nonfinite; i++)
            for (int c = 0; c < 4; c++)
                if (!isfinite(a[i * sa + c]) || !isfinite(b[i * sb + c])) {
                    nonfinite = 1;
                    bad = i;
                    break;
                }
        if (!nonfinite)
            for (size_t i = 0; i < n; i++) {
                double qa[4], qb[4];
                for (int c = 0; c < 4; c++) {
                    qa[c] = a[i * sa + c];
                    qb[c] = b[i * sb + c];
                }
                if (conj_a)
                    qa[1] = -qa[1], qa[2] = -qa[2], qa[3] = -qa[3];
                if (conj_b)
                    qb[1] = -qb[1], qb[2] = -qb[2], qb[3] = -qb[3];
                mr_quat_mul(qa, qb, out + 4 * i);
            }
        Py_END_ALLOW_THREADS
    }
    if (nonfinite) {
        mrpy_raise_status_at(func, MR_ERR_NONFINITE, "a, b", bad);
        goto error;
    }
    goto done;
error:
    Py_CLEAR(result);
done:
    PyBuffer_Release(&ba);
    PyBuffer_Release(&bb);
    PyBuffer_Release(&bo);
    return result;
}

/* quat_rotate_batch(q, v, out=None): out_i = q_i v_i q_i^-1. q n*4 unit (within MR_UNIT_EPS) and v
 * n*3, or either one element used for all. out may not overlap an input. */
static PyObject *py_quat_rotate_batch(PyObject *self, PyObject *args, PyObject *kwargs)
{
    static char *kwlist[] = {"q", "v", "out", NULL};
    const char *func = "quat_rotate_batch";
    PyObject *oq, *ov, *oout = NULL, *result = NULL;
    Py_buffer bq = {0}, bv = {0}, bo = {0};
    size_t nq, nv, n, bad = 0;
    mr_status st = MR_OK;
    if (!mrpy_parse_args(func, args, kwargs, "OO|O", kwlist, &oq, &ov, &oout))
        return NULL;
    if (mrpy_get_f64_buffer(func, "q", oq, &bq, 4, &nq, 0) < 0 ||
        mrpy_get_f64_buffer(func, "v", ov, &bv, 3, &nv, 0) < 0)
        goto error;
    if (nq != nv && nq != 1 && nv != 1) {
        PyErr_Format(PyExc_ValueError,
                     "%s(): q and v must hold the same number of elements (or one of them "
                     "exactly one), not %zu and %zu", func, nq, nv);
        goto error;
    }
    n = (nq == 1) ? nv : nq;
    if (mrpy_get_out_buffer(func, mrpy_state(self), oout, &bo, 3, n, &result) < 0)
        goto error;
    if (mrpy_check_alias(func, &bo, &bq, "q", 0) < 0 || mrpy_check_alias(func, &bo, &bv, "v", 0) < 0)
        goto error;
    {
        const double *q = bq.buf, *v = bv.buf;
        double *out = bo.buf;
        const size_t sq = (nq == 1) ? 0 : 4, sv = (nv == 1) ? 0 : 3;
        Py_BEGIN_ALLOW_THREADS
        for (size_t i = 0; i < n && st == MR_OK; i++) {
            const double *qi = q + i * sq, *vi = v + i * sv;
            int c;
            for (c = 0; c < 4; c++)
                if (!isfinite(qi[c]) || (c < 3 && !isfinite(vi[c])))
                    break;
            if (c < 4) {
                st = MR_ERR_NONFINITE, bad = i;
                break;
            }
            double nn = qi[0] * qi[0] + qi[1] * qi[1] + qi[2] * qi[2] + qi[3] * qi[3];
            if (fabs(sqrt(nn) - 1.0) > MR_UNIT_EPS)
                st = MR_ERR_NOT_UNIT, bad = i;
        }
        if (st == MR_OK)
            for (size_t i = 0; i < n; i++)
                mr_quat_rotate_unchecked(q + i * sq, v + i * sv, out + 3 * i);
        Py_END_ALLOW_THREADS
    }
    if (st != MR_OK) {
        mrpy_raise_status_at(func, st, "q, v", bad);
        goto error;
    }
    goto done;
error:
    Py_CLEAR(result);
done:
    PyBuffer_Release(&bq);
    PyBuffer_Release(&bv);
    PyBuffer_Release(&bo);
    return result;
}

PyMethodDef mrpy_batch_methods[] = {
    MRPY_FN(quat_mul_batch, "quat_mul_batch($module, a, b, out=None, conjugate_a=False, "
                            "conjugate_b=False)\n--\n\n"
               "Return n*4 products a_i b_i (either may be one quaternion, broadcast)."),
    MRPY_FN(quat_rotate_batch, "quat_rotate_batch($module, q, v, out=None)\n--\n\n"
               "Return n*3 vectors q_i v_i q_i^-1 (either may be one element, broadcast)."),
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
