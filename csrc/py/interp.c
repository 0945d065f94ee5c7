/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * interp.c -- the functions of interp.h and the scalar interpolation of rotation.h: lerp, nlerp,
 * slerp, squad, Hermite cubics, cubics from constraints, tangents, and keyed tracks evaluated
 * over float64 buffers (track_eval, quat_track_eval; the GIL released around the core's loop).
 */
#include "common.h"

#include <math.h>
#include <stdio.h>

#include "interp.h"
#include "rotation.h"

static PyObject *py_lerp(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"a", "b", "t", NULL};
    const char *func = "lerp";
    PyObject *oa, *ob, *ot, *result = NULL;
    double *a = NULL, *b = NULL, *out = NULL, t;
    Py_ssize_t na, nb;
    if (!mrpy_parse_args(func, args, kwargs, "OOO", kwlist, &oa, &ob, &ot))
        return NULL;
    if (mrpy_parse_vec_alloc(func, "a", oa, &a, &na) < 0 ||
        mrpy_parse_vec_alloc(func, "b", ob, &b, &nb) < 0 ||
        mrpy_parse_double(func, "t", ot, &t) < 0)
        goto error;
    if (na != nb) {
        PyErr_Format(PyExc_ValueError, "%s(): a and b must have the same length, not %zd and %zd",
                     func, na, nb);
        goto error;
    }
    out = mrpy_alloc_doubles(func, "the result", (size_t)na);
    if (out == NULL)
        goto error;
    mr_status st = mr_lerp(a, b, (size_t)na, t, out);
    if (st != MR_OK) {
        mrpy_raise_status(func, st, NULL);
        goto error;
    }
    result = mrpy_tuple_from_doubles(out, na);
error:
    PyMem_Free(a);
    PyMem_Free(b);
    PyMem_Free(out);
    return result;
}

typedef mr_status (*interp_fn)(const double q0[4], const double q1[4], double t, int shortest,
                               double out[4]);

/* nlerp / slerp / slerp_pow: (q0, q1, t, shortest=True). */
static PyObject *call_interp(const char *func, interp_fn fn, PyObject *args, PyObject *kwargs)
{
    static char *kwlist[] = {"q0", "q1", "t", "shortest", NULL};
    PyObject *o0, *o1, *ot;
    int shortest = 1;
    double q0[4], q1[4], t, out[4];
    if (!mrpy_parse_args(func, args, kwargs, "OOO|p", kwlist, &o0, &o1, &ot, &shortest) ||
        mrpy_parse_vec(func, "q0", o0, q0, 4) < 0 || mrpy_parse_vec(func, "q1", o1, q1, 4) < 0 ||
        mrpy_parse_double(func, "t", ot, &t) < 0)
        return NULL;
    mr_status st = fn(q0, q1, t, shortest, out);
    if (st != MR_OK) {
        const double *qs[2] = {q0, q1};
        const char *names[2] = {"q0", "q1"};
        return mrpy_raise_scalar(func, st, 2, names, qs);
    }
    return mrpy_tuple_from_doubles(out, 4);
}

static PyObject *py_nlerp(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return call_interp("nlerp", mr_nlerp, args, kwargs);
}

static PyObject *py_slerp(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return call_interp("slerp", mr_slerp, args, kwargs);
}

static PyObject *py_slerp_pow(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return call_interp("slerp_pow", mr_slerp_pow, args, kwargs);
}

static PyObject *py_squad(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"q0", "a", "b", "q1", "t", NULL};
    const char *func = "squad";
    PyObject *o[4], *ot;
    double q[4][4], t, out[4];
    if (!mrpy_parse_args(func, args, kwargs, "OOOOO", kwlist, &o[0], &o[1], &o[2], &o[3], &ot))
        return NULL;
    for (int i = 0; i < 4; i++)
        if (mrpy_parse_vec(func, kwlist[i], o[i], q[i], 4) < 0)
            return NULL;
    if (mrpy_parse_double(func, "t", ot, &t) < 0)
        return NULL;
    mr_status st = mr_squad(q[0], q[1], q[2], q[3], t, out);
    if (st != MR_OK) {
        const double *qs[4] = {q[0], q[1], q[2], q[3]};
        const char *names[4] = {"q0", "a", "b", "q1"};
        return mrpy_raise_scalar(func, st, 4, names, qs);
    }
    return mrpy_tuple_from_doubles(out, 4);
}

static PyObject *py_squad_control(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"q_prev", "q", "q_next", NULL};
    const char *func = "squad_control";
    PyObject *o[3];
    double q[3][4], out[4];
    if (!mrpy_parse_args(func, args, kwargs, "OOO", kwlist, &o[0], &o[1], &o[2]))
        return NULL;
    for (int i = 0; i < 3; i++)
        if (mrpy_parse_vec(func, kwlist[i], o[i], q[i], 4) < 0)
            return NULL;
    mr_status st = mr_squad_control(q[0], q[1], q[2], out);
    if (st != MR_OK) {
        const double *qs[3] = {q[0], q[1], q[2]};
        const char *names[3] = {"q_prev", "q", "q_next"};
        return mrpy_raise_scalar(func, st, 3, names, qs);
    }
    return mrpy_tuple_from_doubles(out, 4);
}

/* hermite / hermite_derivative: five finite numbers. */
static PyObject *call_hermite(const char *func, int deriv, PyObject *args, PyObject *kwargs)
{
    static char *kwlist[] = {"p0", "m0", "p1", "m1", "u", NULL};
    PyObject *o[5];
    double x[5];
    if (!mrpy_parse_args(func, args, kwargs, "OOOOO", kwlist, &o[0], &o[1], &o[2], &o[3], &o[4]))
        return NULL;
    for (int i = 0; i < 5; i++)
        if (mrpy_parse_double(func, kwlist[i], o[i], &x[i]) < 0)
            return NULL;
    double r = deriv ? mr_hermite_deriv(x[0], x[1], x[2], x[3], x[4])
                     : mr_hermite(x[0], x[1], x[2], x[3], x[4]);
    return PyFloat_FromDouble(r);
}

static PyObject *py_hermite(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return call_hermite("hermite", 0, args, kwargs);
}

static PyObject *py_hermite_derivative(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return call_hermite("hermite_derivative", 1, args, kwargs);
}

static PyObject *py_hermite_to_bezier(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"t0", "p0", "m0", "t1", "p1", "m1", NULL};
    const char *func = "hermite_to_bezier";
    PyObject *o[6];
    double x[6], b[8];
    if (!mrpy_parse_args(func, args, kwargs, "OOOOOO", kwlist, &o[0], &o[1], &o[2], &o[3], &o[4],
                         &o[5]))
        return NULL;
    for (int i = 0; i < 6; i++)
        if (mrpy_parse_double(func, kwlist[i], o[i], &x[i]) < 0)
            return NULL;
    if (!(x[3] > x[0])) {
        PyErr_Format(PyExc_ValueError, "%s(): t1 must be greater than t0", func);
        return NULL;
    }
    mr_status st = mr_hermite_to_bezier(x[0], x[1], x[2], x[3], x[4], x[5], b);
    if (st != MR_OK)
        return mrpy_raise_status(func, st, NULL);
    return Py_BuildValue("((dd)(dd)(dd)(dd))", b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]);
}

static PyObject *py_cubic_from_constraints(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"constraints", NULL};
    const char *func = "cubic_from_constraints";
    PyObject *oc;
    if (!mrpy_parse_args(func, args, kwargs, "O", kwlist, &oc))
        return NULL;
    /* Four (u, derivative order, value) triples: a 4 x 3 "matrix" of numbers. */
    PyObject *items = mrpy_get_seq(func, "constraints", oc, 4, NULL);
    if (items == NULL)
        return NULL;
    mr_cubic_constraint c[4];
    for (Py_ssize_t i = 0; i < 4; i++) {
        char name[48];
        snprintf(name, sizeof name, "constraints[%zd]", i);
        double v[3];
        if (mrpy_parse_vec(func, name, PyTuple_GetItem(items, i), v, 3) < 0) {
            Py_DECREF(items);
            return NULL;
        }
        /* The derivative order must be an integer 0..3 (given as an int or an integral float). */
        if (v[1] != floor(v[1]) || v[1] < 0 || v[1] > 3) {
            PyErr_Format(PyExc_ValueError,
                         "%s(): %s: the derivative order must be 0, 1, 2 or 3", func, name);
            Py_DECREF(items);
            return NULL;
        }
        c[i].u = v[0];
        c[i].deriv = (int)v[1];
        c[i].value = v[2];
    }
    Py_DECREF(items);
    double a[4];
    mr_status st = mr_cubic_from_constraints(c, a);
    if (st != MR_OK)
        return mrpy_raise_status(func, st, st == MR_ERR_SINGULAR
                                               ? "the constraints do not determine a unique cubic"
                                               : NULL);
    return mrpy_tuple_from_doubles(a, 4);
}

/* "finite", "catmull_rom", "cardinal" (obj NULL: catmull_rom). */
static int parse_tangent_kind(const char *func, PyObject *obj, mr_tangent_kind *kind)
{
    if (obj == NULL) {
        *kind = MR_TANGENT_CATMULL_ROM;
        return 0;
    }
    const char *names[MR_TANGENT_COUNT + 1];
    for (int i = 0; i < MR_TANGENT_COUNT; i++)
        names[i] = mr_tangent_kind_name((mr_tangent_kind)i);
    names[MR_TANGENT_COUNT] = NULL;
    int idx;
    if (mrpy_parse_choice(func, "tangent kind", obj, names, &idx) < 0)
        return -1;
    *kind = (mr_tangent_kind)idx;
    return 0;
}

/* The first index at which times stop increasing strictly, or n (for messages). */
static size_t first_non_increasing(const double *times, size_t n)
{
    for (size_t i = 1; i < n; i++)
        if (!(times[i] > times[i - 1]))
            return i;
    return n;
}

static PyObject *py_tangents(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"times", "values", "kind", "tension", NULL};
    const char *func = "tangents";
    PyObject *ot, *ov, *ok = NULL, *oten = NULL, *result = NULL;
    double *times = NULL, *values = NULL, *m = NULL, tension = 0.0;
    Py_ssize_t nt, nv;
    mr_tangent_kind kind;
    if (!mrpy_parse_args(func, args, kwargs, "OO|OO", kwlist, &ot, &ov, &ok, &oten))
        return NULL;
    if (mrpy_parse_vec_alloc(func, "times", ot, &times, &nt) < 0 ||
        mrpy_parse_vec_alloc(func, "values", ov, &values, &nv) < 0 ||
        parse_tangent_kind(func, ok, &kind) < 0 ||
        (oten != NULL && mrpy_parse_double(func, "tension", oten, &tension) < 0))
        goto error;
    if (nt != nv) {
        PyErr_Format(PyExc_ValueError,
                     "%s(): times and values must have the same length, not %zd and %zd", func, nt,
                     nv);
        goto error;
    }
    m = mrpy_alloc_doubles(func, "the result", (size_t)nt);
    if (m == NULL)
        goto error;
    mr_status st = mr_tangents(times, values, (size_t)nt, kind, tension, m);
    if (st != MR_OK) {
        char detail[96] = "";
        if (st == MR_ERR_RANGE)
            snprintf(detail, sizeof detail, "times must increase strictly (times[%zu])",
                     first_non_increasing(times, (size_t)nt));
        mrpy_raise_status(func, st, detail);
        goto error;
    }
    result = mrpy_tuple_from_doubles(m, nt);
error:
    PyMem_Free(times);
    PyMem_Free(values);
    PyMem_Free(m);
    return result;
}

/* track_eval(times, values, at, kind='catmull_rom', tension=0.0, out=None) and
 * quat_track_eval(times, quats, at, out=None). The core reports one index for a bad key or a bad
 * time in `at`; the binding tells which by checking the keys itself (cheap: n keys). */
static PyObject *call_track(PyObject *self, const char *func, int quat, PyObject *args,
                            PyObject *kwargs)
{
    static char *kw_scalar[] = {"times", "values", "at", "kind", "tension", "out", NULL};
    static char *kw_quat[] = {"times", "quats", "at", "out", NULL};
    PyObject *otimes, *ovalues, *oat, *okind = NULL, *oten = NULL, *oout = NULL, *result = NULL;
    Py_buffer bt = {0}, bv = {0}, ba = {0}, bo = {0};
    size_t nt, nv, na, bad = 0;
    mr_tangent_kind kind = MR_TANGENT_CATMULL_ROM;
    double tension = 0.0;
    const size_t stride = quat ? 4 : 1;
    const char *vname = quat ? "quats" : "values";
    int ok;
    if (quat) {
        ok = mrpy_parse_args(func, args, kwargs, "OOO|O", kw_quat, &otimes, &ovalues, &oat,
                                         &oout);
    } else {
        ok = mrpy_parse_args(func, args, kwargs, "OOO|OOO", kw_scalar, &otimes, &ovalues, &oat,
                                         &okind, &oten, &oout);
    }
    if (!ok || parse_tangent_kind(func, okind, &kind) < 0 ||
        (oten != NULL && mrpy_parse_double(func, "tension", oten, &tension) < 0))
        return NULL;
    if (mrpy_get_f64_buffer(func, "times", otimes, &bt, 1, &nt, 0) < 0 ||
        mrpy_get_f64_buffer(func, vname, ovalues, &bv, stride, &nv, 0) < 0 ||
        mrpy_get_f64_buffer(func, "at", oat, &ba, 1, &na, 0) < 0)
        goto error;
    if (nt == 0) {
        PyErr_Format(PyExc_ValueError, "%s(): a track needs at least one key", func);
        goto error;
    }
    if (nv != nt) {
        PyErr_Format(PyExc_ValueError, "%s(): times and %s must hold the same number of keys "
                     "(n and n*%zu), not %zu and %zu", func, vname, stride, nt, nv);
        goto error;
    }
    if (mrpy_get_out_buffer(func, mrpy_state(self), oout, &bo, stride, na, &result) < 0)
        goto error;
    if (mrpy_check_alias(func, &bo, &bt, "times", 0) < 0 ||
        mrpy_check_alias(func, &bo, &bv, vname, 0) < 0 ||
        mrpy_check_alias(func, &bo, &ba, "at", 0) < 0)
        goto error;
    const double *times = bt.buf, *values = bv.buf, *at = ba.buf;
    double *out = bo.buf;
    mr_status st;
    Py_BEGIN_ALLOW_THREADS
    if (quat)
        st = mr_quat_track_eval(times, values, nt, at, na, out, &bad);
    else
        st = mr_track_eval(times, values, nt, kind, tension, at, na, out, &bad);
    Py_END_ALLOW_THREADS
    if (st != MR_OK) {
        /* Which array is at fault: a non-finite key, a non-increasing time, else `at`. */
        size_t i;
        for (i = 0; i < nt * stride && isfinite(times[i / stride]) && isfinite(values[i]); i++)
            ;
        if (i < nt * stride)
            mrpy_raise_status_at(func, MR_ERR_NONFINITE, "the keys", i / stride);
        else if ((i = first_non_increasing(times, nt)) < nt)
            mrpy_raise_status(func, MR_ERR_RANGE, "times must increase strictly");
        else if (st == MR_ERR_NOT_UNIT)
            mrpy_raise_status_at(func, st, vname, bad);
        else
            mrpy_raise_status_at(func, st, "at", bad);
        goto error;
    }
    goto done;
error:
    Py_CLEAR(result);
done:
    PyBuffer_Release(&bt);
    PyBuffer_Release(&bv);
    PyBuffer_Release(&ba);
    PyBuffer_Release(&bo);
    return result;
}

static PyObject *py_track_eval(PyObject *self, PyObject *args, PyObject *kwargs)
{
    return call_track(self, "track_eval", 0, args, kwargs);
}

static PyObject *py_quat_track_eval(PyObject *self, PyObject *args, PyObject *kwargs)
{
    return call_track(self, "quat_track_eval", 1, args, kwargs);
}

PyMethodDef mrpy_interp_methods[] = {
    MRPY_FN(lerp, "lerp($module, a, b, t)\n--\n\n"
               "Return (1 - t) a + t b for sequences of one length."),
    MRPY_FN(nlerp, "nlerp($module, q0, q1, t, shortest=True)\n--\n\n"
               "Return the normalized lerp of unit q0 and q1."),
    MRPY_FN(slerp, "slerp($module, q0, q1, t, shortest=True)\n--\n\n"
               "Return the spherical linear interpolation of unit q0 and q1."),
    MRPY_FN(slerp_pow, "slerp_pow($module, q0, q1, t, shortest=True)\n--\n\n"
               "Return (q1 q0^-1)^t q0, the same curve as slerp."),
    MRPY_FN(squad, "squad($module, q0, a, b, q1, t)\n--\n\n"
               "Return the spherical quadrangle interpolation of q0, a, b, q1 at t."),
    MRPY_FN(squad_control, "squad_control($module, q_prev, q, q_next)\n--\n\n"
               "Return squad's inner control point at q."),
    MRPY_FN(hermite, "hermite($module, p0, m0, p1, m1, u)\n--\n\n"
               "Return the Hermite cubic at u (tangents per unit u)."),
    MRPY_FN(hermite_derivative, "hermite_derivative($module, p0, m0, p1, m1, u)\n--\n\n"
               "Return d/du of hermite()."),
    MRPY_FN(cubic_from_constraints, "cubic_from_constraints($module, constraints)\n--\n\n"
               "Return (a0, a1, a2, a3) of the cubic meeting four (u, k, value)."),
    MRPY_FN(tangents, "tangents($module, times, values, kind='catmull_rom', tension=0.0)\n--\n\n"
               "Return the tangents (per unit time) of keyed values."),
    MRPY_FN(hermite_to_bezier, "hermite_to_bezier($module, t0, p0, m0, t1, p1, m1)\n--\n\n"
               "Return the four (time, value) Bezier points of a Hermite segment."),
    MRPY_FN(track_eval, "track_eval($module, times, values, at, kind='catmull_rom', tension=0.0, "
                   "out=None)\n--\n\n"
               "Return a keyed scalar track evaluated at every time of at."),
    MRPY_FN(quat_track_eval, "quat_track_eval($module, times, quats, at, out=None)\n--\n\n"
               "Return a keyed quaternion track evaluated at every time of at (len(at)*4)."),
    {NULL, NULL, 0, NULL}
};

int mrpy_interp_exec(PyObject *module)
{
    (void)module; /* functions only */
    return 0;
}
