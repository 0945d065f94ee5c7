/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * module.c -- the CPython binding of marey's core: the module `_marey`.
 *
 * The only file of csrc/ that includes Python.h. It parses arguments, checks buffers, calls the
 * pure-C workers (which set no Python state), turns an mr_status into an exception whose message
 * names the function, and releases the GIL around loops that touch no Python object.
 *
 * Stable ABI: Py_LIMITED_API 0x030B0000 (3.11, the first with Py_buffer in the limited API), so
 * one _marey.abi3.so loads in every Blender whose Python is 3.11 or newer. Multi-phase init
 * (PEP 489) with module state instead of globals, so re-import and sub-interpreters work.
 *
 * Sections (each owned by one part of the work; keep edits inside a section):
 *   1. shared helpers: module state, errors from mr_status, float/sequence/buffer parsing
 *   2. rotation and interpolation bindings
 *   3. skeleton and IK bindings (the Skeleton type)
 *   4. module definition and init
 */
#ifndef Py_LIMITED_API
#define Py_LIMITED_API 0x030B0000
#endif
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "marey.h"

/* ============================================================================================
 * 1. Shared helpers
 *
 * Every helper takes the calling function's name (`func`, without "()") so that each message
 * starts with it: "slerp(): q0 must have 4 components, not 3". Each returns 0 on success and -1
 * with an exception set; none keeps a reference or a buffer on the error path.
 * Exception kinds: TypeError when the Python type is wrong (not a sequence, not a number, not a
 * float64 buffer, a read-only out buffer), ValueError when the value is wrong (NaN/inf, wrong
 * length, unknown name, non-contiguous buffer, an mr_status from the core).
 * ========================================================================================== */

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

typedef struct marey_state {
    PyObject *array_type;   /* array.array, for new float64 result buffers */
    PyObject *skeleton_type; /* the Skeleton heap type (section 3) */
    PyObject *result_type;   /* the SolveResult heap type (section 3) */
} marey_state;

static inline marey_state *get_state(PyObject *module)
{
    return (marey_state *)PyModule_GetState(module);
}

/* ValueError "func(): <mr_status_str(st)>[: detail]"; always returns NULL, so callers can
 * `return raise_status(...)`. MR_ERR_NOMEM becomes MemoryError. */
static PyObject *raise_status(const char *func, mr_status st, const char *detail)
{
    PyObject *exc = (st == MR_ERR_NOMEM) ? PyExc_MemoryError : PyExc_ValueError;
    if (detail != NULL && detail[0] != '\0')
        PyErr_Format(exc, "%s(): %s: %s", func, mr_status_str(st), detail);
    else
        PyErr_Format(exc, "%s(): %s", func, mr_status_str(st));
    return NULL;
}

/* raise_status with the index of the failing element of a batch in the detail:
 * "func(): <status>: at element <i> of <name>". */
static PyObject *raise_status_at(const char *func, mr_status st, const char *name, size_t index)
{
    char detail[128];
    snprintf(detail, sizeof detail, "at element %zu of %s", index, name);
    return raise_status(func, st, detail);
}

/* TypeError "func(): <what>, not <type of obj>"; `what` is a printf format (C types only). The
 * type name comes from PyType_GetName: the limited API has no tp_name and 3.11's PyErr_Format
 * has no type-name conversion. */
static int type_error(const char *func, PyObject *obj, const char *what, ...)
{
    char buf[256];
    va_list ap;
    va_start(ap, what);
    vsnprintf(buf, sizeof buf, what, ap);
    va_end(ap);
    PyObject *tn = PyType_GetName(Py_TYPE(obj));
    if (tn == NULL)
        PyErr_Clear();
    PyErr_Format(PyExc_TypeError, "%s(): %s, not %V", func, buf, tn, "?");
    Py_XDECREF(tn);
    return -1;
}

/* PyArg_ParseTupleAndKeywords with the function name appended to `fmt` (so CPython's own
 * messages name it) and, for the one message CPython words differently ("'x' is an invalid
 * keyword argument for f()"), a TypeError rewritten to start with "func(): " like all others.
 * Returns 1 on success and 0 with an exception set, like PyArg_ParseTupleAndKeywords. */
static int parse_args(const char *func, PyObject *args, PyObject *kwargs, const char *fmt,
                      char **kwlist, ...)
{
    char full[64];
    snprintf(full, sizeof full, "%s:%s", fmt, func);
    va_list ap;
    va_start(ap, kwlist);
    int ok = PyArg_VaParseTupleAndKeywords(args, kwargs, full, kwlist, ap);
    va_end(ap);
    if (ok)
        return 1;
    if (PyErr_ExceptionMatches(PyExc_TypeError)) {
        PyObject *type, *value, *tb;
        PyErr_Fetch(&type, &value, &tb);
        PyObject *msg = value ? PyObject_Str(value) : NULL;
        size_t flen = strlen(func);
        Py_ssize_t mlen = 0;
        const char *m = msg ? PyUnicode_AsUTF8AndSize(msg, &mlen) : NULL;
        if (m != NULL && !((size_t)mlen > flen && memcmp(m, func, flen) == 0 && m[flen] == '(')) {
            PyErr_Format(PyExc_TypeError, "%s(): %U", func, msg);
            Py_XDECREF(type);
            Py_XDECREF(value);
            Py_XDECREF(tb);
        } else {
            PyErr_Clear();
            PyErr_Restore(type, value, tb);
        }
        Py_XDECREF(msg);
    }
    return 0;
}

/* One float argument: TypeError if obj is not a number (anything with __float__ or __index__),
 * ValueError if it is NaN or infinite (no function of the module takes a non-finite scalar). */
static int parse_double(const char *func, const char *name, PyObject *obj, double *out)
{
    double x = PyFloat_AsDouble(obj);
    if (x == -1.0 && PyErr_Occurred()) {
        if (PyErr_ExceptionMatches(PyExc_TypeError)) {
            PyErr_Clear();
            type_error(func, obj, "%s must be a number", name);
        }
        return -1;
    }
    if (!isfinite(x)) {
        PyErr_Format(PyExc_ValueError, "%s(): %s must be finite", func, name);
        return -1;
    }
    *out = x;
    return 0;
}

/* A fixed-length vector: any sequence (tuple, list, mathutils.Vector/Quaternion, array, numpy
 * row) of exactly n finite numbers. A str is rejected even though it is a sequence. */
static int parse_vec(const char *func, const char *name, PyObject *obj, double *out, Py_ssize_t n)
{
    if (!PySequence_Check(obj) || PyUnicode_Check(obj) || PyBytes_Check(obj)) {
        return type_error(func, obj, "%s must be a sequence of %zd numbers", name, n);
    }
    Py_ssize_t len = PySequence_Size(obj);
    if (len < 0)
        return -1;
    if (len != n) {
        PyErr_Format(PyExc_ValueError, "%s(): %s must have %zd components, not %zd", func, name, n,
                     len);
        return -1;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *item = PySequence_GetItem(obj, i);
        if (item == NULL)
            return -1;
        double x = PyFloat_AsDouble(item);
        if (x == -1.0 && PyErr_Occurred()) {
            if (PyErr_ExceptionMatches(PyExc_TypeError)) {
                PyErr_Clear();
                type_error(func, item, "%s[%zd] must be a number", name, i);
            }
            Py_DECREF(item);
            return -1;
        }
        Py_DECREF(item);
        if (!isfinite(x)) {
            PyErr_Format(PyExc_ValueError, "%s(): %s[%zd] must be finite", func, name, i);
            return -1;
        }
        out[i] = x;
    }
    return 0;
}

/* An optional vector: None (or a missing argument, obj == NULL) gives 0 and leaves out alone;
 * a sequence as parse_vec gives 1; -1 on error. */
static int parse_opt_vec(const char *func, const char *name, PyObject *obj, double *out,
                         Py_ssize_t n)
{
    if (obj == NULL || obj == Py_None)
        return 0;
    return parse_vec(func, name, obj, out, n) < 0 ? -1 : 1;
}

/* A 3x3 matrix given as 3 rows of 3 numbers (tuples, lists, mathutils.Matrix, a 3x3 numpy array),
 * stored row-major into out[9]. Nine flat numbers are deliberately not accepted: a flat list is
 * ambiguous between row- and column-major, and flat data belongs to the batch functions, whose
 * layout (row-major, 9 per matrix) is stated once. */
static int parse_mat3(const char *func, const char *name, PyObject *obj, double out[9])
{
    if (!PySequence_Check(obj) || PyUnicode_Check(obj) || PyBytes_Check(obj)) {
        return type_error(func, obj, "%s must be 3 rows of 3 numbers", name);
    }
    Py_ssize_t len = PySequence_Size(obj);
    if (len < 0)
        return -1;
    if (len != 3) {
        PyErr_Format(PyExc_ValueError, "%s(): %s must be 3 rows of 3 numbers, not %zd rows", func,
                     name, len);
        return -1;
    }
    for (Py_ssize_t r = 0; r < 3; r++) {
        char row_name[64];
        snprintf(row_name, sizeof row_name, "%s[%zd]", name, r);
        PyObject *row = PySequence_GetItem(obj, r);
        if (row == NULL)
            return -1;
        int rc = parse_vec(func, row_name, row, out + 3 * r, 3);
        Py_DECREF(row);
        if (rc < 0)
            return -1;
    }
    return 0;
}

/* A name out of a NULL-terminated table (Euler orders, tangent kinds, solver names...): *out is
 * its index. TypeError if obj is not a str, ValueError listing the choices if it is unknown.
 * Names are case-sensitive, as in mathutils ('XYZ', not 'xyz'). */
static int parse_choice(const char *func, const char *name, PyObject *obj,
                        const char *const *choices, int *out)
{
    if (!PyUnicode_Check(obj)) {
        return type_error(func, obj, "%s must be a str", name);
    }
    Py_ssize_t len;
    const char *s = PyUnicode_AsUTF8AndSize(obj, &len);
    if (s == NULL)
        return -1;
    for (int i = 0; choices[i] != NULL; i++) {
        if ((size_t)len == strlen(choices[i]) && memcmp(s, choices[i], (size_t)len) == 0) {
            *out = i;
            return 0;
        }
    }
    /* Build "'A', 'B', ..." for the message. */
    char list[512];
    size_t pos = 0;
    list[0] = '\0';
    for (int i = 0; choices[i] != NULL && pos + 8 < sizeof list; i++) {
        int w = snprintf(list + pos, sizeof list - pos, "%s'%s'", i ? ", " : "", choices[i]);
        if (w < 0)
            break;
        pos += (size_t)w;
    }
    PyErr_Format(PyExc_ValueError, "%s(): unknown %s %R; expected one of %s", func, name, obj,
                 list);
    return -1;
}

/* Is the buffer format float64 in native byte order? 'd', '@d', '=d' always; '<d' / '>d' when
 * they match this machine. NULL means unsigned bytes by the buffer protocol, so it passes only
 * with itemsize 8 (an exporter that does not fill format but says its items are 8 bytes). */
static int format_is_f64(const char *fmt, Py_ssize_t itemsize)
{
    if (itemsize != 8)
        return 0;
    if (fmt == NULL)
        return 1;
    const union { uint16_t u; unsigned char c[2]; } probe = {1};
    const char native = probe.c[0] ? '<' : '>';
    if (fmt[0] == '@' || fmt[0] == '=' || fmt[0] == native)
        fmt++;
    return fmt[0] == 'd' && fmt[1] == '\0';
}

/* A C-contiguous float64 buffer whose length is a multiple of `stride` (numbers per element);
 * *count receives the number of elements (length / stride; 0 is allowed). With `writable`, a
 * read-only buffer is refused. On success the caller owns `view` and must PyBuffer_Release it on
 * every path; on failure nothing is held. Shape is not checked beyond the total length, so a
 * numpy (n, 4) array and a flat array('d') of 4n numbers are equivalent. */
static int get_f64_buffer(const char *func, const char *name, PyObject *obj, Py_buffer *view,
                          size_t stride, size_t *count, int writable)
{
    /* Ask for strides and format without demanding contiguity or writability, so that the
     * failures below get our message instead of the exporter's BufferError. */
    if (PyObject_GetBuffer(obj, view, PyBUF_RECORDS_RO) < 0) {
        PyErr_Clear();
        return type_error(func, obj,
                          "%s must be a C-contiguous float64 buffer (array('d'), memoryview, "
                          "numpy float64)", name);
    }
    if (!format_is_f64(view->format, view->itemsize)) {
        PyErr_Format(PyExc_TypeError,
                     "%s(): %s must hold float64 ('d'), not format '%s' with itemsize %zd", func,
                     name, view->format ? view->format : "B", view->itemsize);
        goto error;
    }
    if (!PyBuffer_IsContiguous(view, 'C')) {
        PyErr_Format(PyExc_ValueError, "%s(): %s must be C-contiguous", func, name);
        goto error;
    }
    if (writable && view->readonly) {
        type_error(func, obj, "%s must be a writable buffer", name);
        goto error;
    }
    size_t n = (size_t)(view->len / 8);
    if (stride == 0 || n % stride != 0) {
        PyErr_Format(PyExc_ValueError,
                     "%s(): %s must hold a multiple of %zu numbers, not %zu", func, name, stride,
                     n);
        goto error;
    }
    *count = n / stride;
    return 0;
error:
    PyBuffer_Release(view);
    return -1;
}

/* A new array('d') of n zeros (the default result of batch functions), or NULL with an
 * exception set. Its memory is reached with get_f64_buffer(..., writable=1) like any out=. */
static PyObject *new_f64_array(marey_state *st, Py_ssize_t n)
{
    PyObject *zero = Py_BuildValue("(d)", 0.0);
    if (zero == NULL)
        return NULL;
    PyObject *one = PyObject_CallFunction(st->array_type, "sO", "d", zero);
    Py_DECREF(zero);
    if (one == NULL)
        return NULL;
    /* Sequence repetition allocates once and fills with memcpy: no per-element Python work. */
    PyObject *arr = PySequence_Repeat(one, n);
    Py_DECREF(one);
    return arr;
}

/* The output of a batch function: `out` (None/NULL -> a new array('d') of the right length) as a
 * writable float64 buffer of exactly count*stride numbers. On success *result is a new reference
 * to the object to return (out itself or the new array) and the caller owns `view`; on failure
 * nothing is held. */
static int get_out_buffer(const char *func, marey_state *st, PyObject *out, Py_buffer *view,
                          size_t stride, size_t count, PyObject **result)
{
    PyObject *obj;
    if (out == NULL || out == Py_None) {
        if (count > (size_t)PY_SSIZE_T_MAX / 8 / (stride ? stride : 1)) {
            PyErr_Format(PyExc_MemoryError, "%s(): output too large", func);
            return -1;
        }
        obj = new_f64_array(st, (Py_ssize_t)(count * stride));
        if (obj == NULL)
            return -1;
    } else {
        obj = out;
        Py_INCREF(obj);
    }
    size_t got;
    if (get_f64_buffer(func, "out", obj, view, 1, &got, 1) < 0) {
        Py_DECREF(obj);
        return -1;
    }
    if (got != count * stride) {
        PyErr_Format(PyExc_ValueError, "%s(): out must hold %zu numbers (%zu x %zu), not %zu",
                     func, count * stride, count, stride, got);
        PyBuffer_Release(view);
        Py_DECREF(obj);
        return -1;
    }
    *result = obj;
    return 0;
}

/* Do two buffers share memory? Batch functions refuse an `out` that overlaps an input unless
 * they document in-place use. */
static int buffers_overlap(const Py_buffer *a, const Py_buffer *b)
{
    const char *a0 = (const char *)a->buf, *b0 = (const char *)b->buf;
    return a->len > 0 && b->len > 0 && a0 < b0 + b->len && b0 < a0 + a->len;
}

/* A tuple of n floats, or NULL with an exception set. */
static PyObject *tuple_from_doubles(const double *v, Py_ssize_t n)
{
    PyObject *t = PyTuple_New(n);
    if (t == NULL)
        return NULL;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *x = PyFloat_FromDouble(v[i]);
        if (x == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SetItem(t, i, x); /* steals x; cannot fail on a fresh tuple */
    }
    return t;
}

/* A row-major 3x3 matrix as a tuple of 3 row tuples. */
static PyObject *tuple_from_mat3(const double m[9])
{
    return Py_BuildValue("((ddd)(ddd)(ddd))", m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7],
                         m[8]);
}

/* ============================================================================================
 * 2. Rotation and interpolation bindings
 *
 * Thin wrappers over rotation.h and interp.h: parse (section 1), call the core, build a tuple.
 * Scalar functions take any sequences and return tuples; batch functions take float64 buffers
 * and release the GIL around the core's loops (mr_*_n), which touch no Python object. Every
 * name and argument name is the one of addon/_marey.pyi.
 * ========================================================================================== */

#include "rotation.h"
#include "interp.h"

/* The shape of a scalar argument or result. */
enum { K_VEC3 = 3, K_QUAT = 4, K_MAT3 = 9 };

static int parse_kind(const char *func, const char *name, PyObject *obj, int kind, double *out)
{
    if (kind == K_MAT3)
        return parse_mat3(func, name, obj, out);
    return parse_vec(func, name, obj, out, kind);
}

static PyObject *build_kind(int kind, const double *v)
{
    if (kind == K_MAT3)
        return tuple_from_mat3(v);
    return tuple_from_doubles(v, kind);
}

/* A matrix argument that is not a rotation. rotation.h reports it as MR_ERR_NOT_ROTATION, for
 * now an alias of MR_ERR_NOT_UNIT whose text speaks of quaternions; this says what is wrong.
 * `detail` (may be NULL) is appended as raise_status does. Other statuses go to raise_status. */
static PyObject *raise_matrix(const char *func, mr_status st, const char *name,
                              const char *detail)
{
    if (st != MR_ERR_NOT_ROTATION)
        return raise_status(func, st, detail);
    /* PyErr_Format has no %g: format the message in C first. */
    char msg[320];
    snprintf(msg, sizeof msg,
             "%s(): %s is not a rotation matrix (M^T M must be I within %g and det M > 0)%s%s",
             func, name, MR_ORTHO_EPS, detail ? ": " : "", detail ? detail : "");
    PyErr_SetString(PyExc_ValueError, msg);
    return NULL;
}

/* raise_status for a failure of a scalar core call, naming the argument at fault when it can be
 * told: the core reports MR_ERR_NOT_UNIT without saying which input, so the first of the `nq`
 * quaternion arguments that fails mr_quat_check_unit is named, with its value and norm. */
static PyObject *raise_scalar(const char *func, mr_status st, int nq, const char *const *names,
                              const double *const *quats)
{
    if (st == MR_ERR_NOT_UNIT) {
        for (int i = 0; i < nq; i++) {
            if (mr_quat_check_unit(quats[i]) != MR_OK) {
                const double *q = quats[i];
                char detail[160];
                snprintf(detail, sizeof detail, "%s = (%.9g, %.9g, %.9g, %.9g), |%s| = %.9g",
                         names[i], q[0], q[1], q[2], q[3], names[i], mr_quat_norm(q));
                return raise_status(func, st, detail);
            }
        }
    }
    return raise_status(func, st, NULL);
}

/* "XYZ" ... "ZYZ" (obj NULL: the default 'XYZ'). TypeError for a non-str, ValueError listing
 * EULER_ORDERS for an unknown name. */
static int parse_order(const char *func, PyObject *obj, mr_euler_order *order)
{
    if (obj == NULL) {
        *order = MR_EULER_XYZ;
        return 0;
    }
    const char *names[MR_EULER_COUNT + 1];
    for (int i = 0; i < MR_EULER_COUNT; i++)
        names[i] = mr_euler_order_name((mr_euler_order)i);
    names[MR_EULER_COUNT] = NULL;
    int idx;
    if (parse_choice(func, "Euler order", obj, names, &idx) < 0)
        return -1;
    *order = (mr_euler_order)idx;
    return 0;
}

static PyObject *make_euler_orders(void)
{
    PyObject *t = PyTuple_New(MR_EULER_COUNT);
    if (t == NULL)
        return NULL;
    for (int i = 0; i < MR_EULER_COUNT; i++) {
        PyObject *s = PyUnicode_FromString(mr_euler_order_name((mr_euler_order)i));
        if (s == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SetItem(t, i, s);
    }
    return t;
}

/* --- one argument in, one result out --------------------------------------------------------- */

typedef mr_status (*unary_fn)(const double *in, double *out);

static PyObject *call_unary(const char *func, const char *arg, int in_kind, int out_kind,
                            unary_fn fn, PyObject *args, PyObject *kwargs)
{
    char *kwlist[] = {(char *)arg, NULL};
    PyObject *obj;
    if (!parse_args(func, args, kwargs, "O", kwlist, &obj))
        return NULL;
    double in[9], out[9];
    if (parse_kind(func, arg, obj, in_kind, in) < 0)
        return NULL;
    mr_status st = fn(in, out);
    if (st != MR_OK) {
        if (in_kind == K_MAT3)
            return raise_matrix(func, st, arg, NULL);
        const double *qs[1] = {in};
        const char *names[1] = {arg};
        return raise_scalar(func, st, in_kind == K_QUAT, names, qs);
    }
    return build_kind(out_kind, out);
}

#define UNARY(pyname, arg, in_kind, out_kind, fn)                                              \
    static PyObject *py_##pyname(PyObject *self, PyObject *args, PyObject *kwargs)             \
    {                                                                                          \
        (void)self;                                                                            \
        return call_unary(#pyname, arg, in_kind, out_kind, fn, args, kwargs);                  \
    }

/* The inline helpers cannot fail: wrap them as unary_fn. */
static mr_status conjugate_fn(const double *q, double *out)
{
    mr_quat_conjugate(q, out);
    return MR_OK;
}

UNARY(quat_conjugate, "q", K_QUAT, K_QUAT, conjugate_fn)
UNARY(quat_inverse, "q", K_QUAT, K_QUAT, mr_quat_inverse)
UNARY(quat_normalize, "q", K_QUAT, K_QUAT, mr_quat_normalize)
UNARY(quat_to_matrix, "q", K_QUAT, K_MAT3, mr_quat_to_mat3)
UNARY(matrix_to_quat, "m", K_MAT3, K_QUAT, mr_mat3_to_quat)
UNARY(quat_exp, "q", K_QUAT, K_QUAT, mr_quat_exp)
UNARY(quat_log, "q", K_QUAT, K_QUAT, mr_quat_log)
UNARY(rotvec_to_matrix, "v", K_VEC3, K_MAT3, mr_rotvec_to_mat3)
UNARY(matrix_to_rotvec, "m", K_MAT3, K_VEC3, mr_mat3_to_rotvec)
UNARY(rotvec_to_quat, "v", K_VEC3, K_QUAT, mr_rotvec_to_quat)
UNARY(quat_to_rotvec, "q", K_QUAT, K_VEC3, mr_quat_to_rotvec)

static PyObject *py_quat_norm(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"q", NULL};
    PyObject *oq;
    double q[4];
    if (!parse_args("quat_norm", args, kwargs, "O", kwlist, &oq) ||
        parse_vec("quat_norm", "q", oq, q, 4) < 0)
        return NULL;
    return PyFloat_FromDouble(mr_quat_norm(q));
}

/* --- two quaternions in ----------------------------------------------------------------------- */

/* Parses (a, b) as two quaternions named by kwlist. */
static int parse_two_quats(const char *func, char **kwlist, PyObject *args, PyObject *kwargs,
                           double a[4], double b[4])
{
    PyObject *oa, *ob;
    if (!parse_args(func, args, kwargs, "OO", kwlist, &oa, &ob))
        return -1;
    if (parse_vec(func, kwlist[0], oa, a, 4) < 0 || parse_vec(func, kwlist[1], ob, b, 4) < 0)
        return -1;
    return 0;
}

static PyObject *py_quat_mul(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"a", "b", NULL};
    double a[4], b[4], out[4];
    if (parse_two_quats("quat_mul", kwlist, args, kwargs, a, b) < 0)
        return NULL;
    mr_quat_mul(a, b, out);
    return tuple_from_doubles(out, 4);
}

static PyObject *py_quat_dot(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"a", "b", NULL};
    double a[4], b[4];
    if (parse_two_quats("quat_dot", kwlist, args, kwargs, a, b) < 0)
        return NULL;
    return PyFloat_FromDouble(mr_quat_dot(a, b));
}

static PyObject *py_quat_angle(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"a", "b", NULL};
    double a[4], b[4], angle;
    if (parse_two_quats("quat_angle", kwlist, args, kwargs, a, b) < 0)
        return NULL;
    mr_status st = mr_quat_angle(a, b, &angle);
    if (st != MR_OK) {
        const double *qs[2] = {a, b};
        const char *names[2] = {"a", "b"};
        return raise_scalar("quat_angle", st, 2, names, qs);
    }
    return PyFloat_FromDouble(angle);
}

static PyObject *py_quat_rotate(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"q", "v", NULL};
    PyObject *oq, *ov;
    double q[4], v[3], out[3];
    if (!parse_args("quat_rotate", args, kwargs, "OO", kwlist, &oq, &ov) ||
        parse_vec("quat_rotate", "q", oq, q, 4) < 0 || parse_vec("quat_rotate", "v", ov, v, 3) < 0)
        return NULL;
    mr_status st = mr_quat_rotate(q, v, out);
    if (st != MR_OK) {
        const double *qs[1] = {q};
        const char *names[1] = {"q"};
        return raise_scalar("quat_rotate", st, 1, names, qs);
    }
    return tuple_from_doubles(out, 3);
}

static PyObject *py_quat_pow(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"q", "t", NULL};
    PyObject *oq, *ot;
    double q[4], t, out[4];
    if (!parse_args("quat_pow", args, kwargs, "OO", kwlist, &oq, &ot) ||
        parse_vec("quat_pow", "q", oq, q, 4) < 0 || parse_double("quat_pow", "t", ot, &t) < 0)
        return NULL;
    mr_status st = mr_quat_pow(q, t, out);
    if (st != MR_OK) {
        const double *qs[1] = {q};
        const char *names[1] = {"q"};
        return raise_scalar("quat_pow", st, 1, names, qs);
    }
    return tuple_from_doubles(out, 4);
}

/* --- axis-angle ------------------------------------------------------------------------------ */

static int parse_axis_angle(const char *func, PyObject *args, PyObject *kwargs, double axis[3],
                            double *angle)
{
    static char *kwlist[] = {"axis", "angle", NULL};
    PyObject *oa, *ot;
    if (!parse_args(func, args, kwargs, "OO", kwlist, &oa, &ot))
        return -1;
    if (parse_vec(func, "axis", oa, axis, 3) < 0 || parse_double(func, "angle", ot, angle) < 0)
        return -1;
    return 0;
}

static PyObject *py_axis_angle_to_quat(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    double axis[3], angle, q[4];
    if (parse_axis_angle("axis_angle_to_quat", args, kwargs, axis, &angle) < 0)
        return NULL;
    mr_status st = mr_axis_angle_to_quat(axis, angle, q);
    if (st != MR_OK)
        return raise_status("axis_angle_to_quat", st, "axis");
    return tuple_from_doubles(q, 4);
}

static PyObject *py_axis_angle_to_matrix(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    double axis[3], angle, m[9];
    if (parse_axis_angle("axis_angle_to_matrix", args, kwargs, axis, &angle) < 0)
        return NULL;
    mr_status st = mr_axis_angle_to_mat3(axis, angle, m);
    if (st != MR_OK)
        return raise_status("axis_angle_to_matrix", st, "axis");
    return tuple_from_mat3(m);
}

static PyObject *py_rodrigues(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"axis", "angle", "v", NULL};
    PyObject *oa, *ot, *ov;
    double axis[3], angle, v[3], out[3];
    if (!parse_args("rodrigues", args, kwargs, "OOO", kwlist, &oa, &ot, &ov) ||
        parse_vec("rodrigues", "axis", oa, axis, 3) < 0 ||
        parse_double("rodrigues", "angle", ot, &angle) < 0 ||
        parse_vec("rodrigues", "v", ov, v, 3) < 0)
        return NULL;
    mr_status st = mr_axis_angle_rotate(axis, angle, v, out);
    if (st != MR_OK)
        return raise_status("rodrigues", st, "axis");
    return tuple_from_doubles(out, 3);
}

/* (axis, angle) results: ((x, y, z), angle). */
static PyObject *build_axis_angle(const double axis[3], double angle)
{
    return Py_BuildValue("((ddd)d)", axis[0], axis[1], axis[2], angle);
}

static PyObject *py_quat_to_axis_angle(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"q", NULL};
    PyObject *oq;
    double q[4], axis[3], angle;
    if (!parse_args("quat_to_axis_angle", args, kwargs, "O", kwlist, &oq) ||
        parse_vec("quat_to_axis_angle", "q", oq, q, 4) < 0)
        return NULL;
    mr_status st = mr_quat_to_axis_angle(q, axis, &angle);
    if (st != MR_OK) {
        const double *qs[1] = {q};
        const char *names[1] = {"q"};
        return raise_scalar("quat_to_axis_angle", st, 1, names, qs);
    }
    return build_axis_angle(axis, angle);
}

static PyObject *py_matrix_to_axis_angle(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"m", NULL};
    PyObject *om;
    double m[9], axis[3], angle;
    if (!parse_args("matrix_to_axis_angle", args, kwargs, "O", kwlist, &om) ||
        parse_mat3("matrix_to_axis_angle", "m", om, m) < 0)
        return NULL;
    mr_status st = mr_mat3_to_axis_angle(m, axis, &angle);
    if (st != MR_OK)
        return raise_matrix("matrix_to_axis_angle", st, "m", NULL);
    return build_axis_angle(axis, angle);
}

/* --- Euler angles ---------------------------------------------------------------------------- */

/* euler_to_matrix / euler_to_quat: (angles, order='XYZ'). */
static PyObject *euler_to(const char *func, int out_kind, PyObject *args, PyObject *kwargs)
{
    static char *kwlist[] = {"angles", "order", NULL};
    PyObject *oe, *oo = NULL;
    double e[3], out[9];
    mr_euler_order order;
    if (!parse_args(func, args, kwargs, "O|O", kwlist, &oe, &oo) ||
        parse_vec(func, "angles", oe, e, 3) < 0 || parse_order(func, oo, &order) < 0)
        return NULL;
    mr_status st = (out_kind == K_MAT3) ? mr_euler_to_mat3(e, order, out)
                                        : mr_euler_to_quat(e, order, out);
    if (st != MR_OK)
        return raise_status(func, st, NULL);
    return build_kind(out_kind, out);
}

static PyObject *py_euler_to_matrix(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return euler_to("euler_to_matrix", K_MAT3, args, kwargs);
}

static PyObject *py_euler_to_quat(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return euler_to("euler_to_quat", K_QUAT, args, kwargs);
}

/* matrix_to_euler / quat_to_euler / matrix_to_euler_info: (m or q, order='XYZ', compat=None);
 * `info` adds the gimbal-lock flag: ((a, b, c), locked). */
static PyObject *euler_from(const char *func, int in_kind, int info, PyObject *args,
                            PyObject *kwargs)
{
    static char *kwlist_m[] = {"m", "order", "compat", NULL};
    static char *kwlist_q[] = {"q", "order", "compat", NULL};
    char **kwlist = (in_kind == K_MAT3) ? kwlist_m : kwlist_q;
    PyObject *oin, *oo = NULL, *oc = NULL;
    double in[9], compat[3], e[3];
    mr_euler_order order;
    int gimbal = 0;
    if (!parse_args(func, args, kwargs, "O|OO", kwlist, &oin, &oo, &oc) ||
        parse_kind(func, kwlist[0], oin, in_kind, in) < 0 || parse_order(func, oo, &order) < 0)
        return NULL;
    int has_compat = parse_opt_vec(func, "compat", oc, compat, 3);
    if (has_compat < 0)
        return NULL;
    const double *cp = has_compat ? compat : NULL;
    mr_status st = (in_kind == K_MAT3) ? mr_mat3_to_euler(in, order, cp, e, &gimbal)
                                       : mr_quat_to_euler(in, order, cp, e, &gimbal);
    if (st != MR_OK) {
        if (in_kind == K_MAT3)
            return raise_matrix(func, st, "m", NULL);
        const double *qs[1] = {in};
        const char *names[1] = {kwlist[0]};
        return raise_scalar(func, st, in_kind == K_QUAT, names, qs);
    }
    if (info)
        return Py_BuildValue("((ddd)O)", e[0], e[1], e[2], gimbal ? Py_True : Py_False);
    return tuple_from_doubles(e, 3);
}

static PyObject *py_matrix_to_euler(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return euler_from("matrix_to_euler", K_MAT3, 0, args, kwargs);
}

static PyObject *py_quat_to_euler(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return euler_from("quat_to_euler", K_QUAT, 0, args, kwargs);
}

static PyObject *py_matrix_to_euler_info(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return euler_from("matrix_to_euler_info", K_MAT3, 1, args, kwargs);
}

static PyObject *py_quat_to_euler_info(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return euler_from("quat_to_euler_info", K_QUAT, 1, args, kwargs);
}

static PyObject *py_euler_compatible(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"angles", "order", "compat", NULL};
    const char *func = "euler_compatible";
    PyObject *oe, *oo, *oc;
    double e[3], compat[3], out[3];
    mr_euler_order order;
    if (!parse_args("euler_compatible", args, kwargs, "OOO", kwlist, &oe, &oo,
                                     &oc) ||
        parse_vec(func, "angles", oe, e, 3) < 0 || parse_order(func, oo, &order) < 0 ||
        parse_vec(func, "compat", oc, compat, 3) < 0)
        return NULL;
    mr_status st = mr_euler_compatible(e, order, compat, out);
    if (st != MR_OK)
        return raise_status(func, st, NULL);
    return tuple_from_doubles(out, 3);
}

/* --- interpolation --------------------------------------------------------------------------- */

/* A sequence of any length n >= 1 of finite numbers into a PyMem buffer (*out, freed by the
 * caller with PyMem_Free; NULL on failure). Used where the length is the caller's choice. */
static int parse_vec_alloc(const char *func, const char *name, PyObject *obj, double **out,
                           Py_ssize_t *n)
{
    *out = NULL;
    if (!PySequence_Check(obj) || PyUnicode_Check(obj) || PyBytes_Check(obj))
        return type_error(func, obj, "%s must be a sequence of numbers", name);
    Py_ssize_t len = PySequence_Size(obj);
    if (len < 0)
        return -1;
    if (len == 0) {
        PyErr_Format(PyExc_ValueError, "%s(): %s must not be empty", func, name);
        return -1;
    }
    double *buf = PyMem_Malloc((size_t)len * sizeof(double));
    if (buf == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    if (parse_vec(func, name, obj, buf, len) < 0) {
        PyMem_Free(buf);
        return -1;
    }
    *out = buf;
    *n = len;
    return 0;
}

static PyObject *py_lerp(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"a", "b", "t", NULL};
    const char *func = "lerp";
    PyObject *oa, *ob, *ot, *result = NULL;
    double *a = NULL, *b = NULL, *out = NULL, t;
    Py_ssize_t na, nb;
    if (!parse_args("lerp", args, kwargs, "OOO", kwlist, &oa, &ob, &ot))
        return NULL;
    if (parse_vec_alloc(func, "a", oa, &a, &na) < 0 ||
        parse_vec_alloc(func, "b", ob, &b, &nb) < 0 ||
        parse_double(func, "t", ot, &t) < 0)
        goto error;
    if (na != nb) {
        PyErr_Format(PyExc_ValueError, "%s(): a and b must have the same length, not %zd and %zd",
                     func, na, nb);
        goto error;
    }
    out = PyMem_Malloc((size_t)na * sizeof(double));
    if (out == NULL) {
        PyErr_NoMemory();
        goto error;
    }
    mr_status st = mr_lerp(a, b, (size_t)na, t, out);
    if (st != MR_OK) {
        raise_status(func, st, NULL);
        goto error;
    }
    result = tuple_from_doubles(out, na);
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
    if (!parse_args(func, args, kwargs, "OOO|p", kwlist, &o0, &o1, &ot, &shortest) ||
        parse_vec(func, "q0", o0, q0, 4) < 0 || parse_vec(func, "q1", o1, q1, 4) < 0 ||
        parse_double(func, "t", ot, &t) < 0)
        return NULL;
    mr_status st = fn(q0, q1, t, shortest, out);
    if (st != MR_OK) {
        const double *qs[2] = {q0, q1};
        const char *names[2] = {"q0", "q1"};
        return raise_scalar(func, st, 2, names, qs);
    }
    return tuple_from_doubles(out, 4);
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
    if (!parse_args("squad", args, kwargs, "OOOOO", kwlist, &o[0], &o[1], &o[2],
                                     &o[3], &ot))
        return NULL;
    for (int i = 0; i < 4; i++)
        if (parse_vec(func, kwlist[i], o[i], q[i], 4) < 0)
            return NULL;
    if (parse_double(func, "t", ot, &t) < 0)
        return NULL;
    mr_status st = mr_squad(q[0], q[1], q[2], q[3], t, out);
    if (st != MR_OK) {
        const double *qs[4] = {q[0], q[1], q[2], q[3]};
        const char *names[4] = {"q0", "a", "b", "q1"};
        return raise_scalar(func, st, 4, names, qs);
    }
    return tuple_from_doubles(out, 4);
}

static PyObject *py_squad_control(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"q_prev", "q", "q_next", NULL};
    const char *func = "squad_control";
    PyObject *o[3];
    double q[3][4], out[4];
    if (!parse_args("squad_control", args, kwargs, "OOO", kwlist, &o[0], &o[1],
                                     &o[2]))
        return NULL;
    for (int i = 0; i < 3; i++)
        if (parse_vec(func, kwlist[i], o[i], q[i], 4) < 0)
            return NULL;
    mr_status st = mr_squad_control(q[0], q[1], q[2], out);
    if (st != MR_OK) {
        const double *qs[3] = {q[0], q[1], q[2]};
        const char *names[3] = {"q_prev", "q", "q_next"};
        return raise_scalar(func, st, 3, names, qs);
    }
    return tuple_from_doubles(out, 4);
}

/* hermite / hermite_derivative: five finite numbers. */
static PyObject *call_hermite(const char *func, int deriv, PyObject *args, PyObject *kwargs)
{
    static char *kwlist[] = {"p0", "m0", "p1", "m1", "u", NULL};
    PyObject *o[5];
    double x[5];
    if (!parse_args(func, args, kwargs, "OOOOO", kwlist, &o[0], &o[1], &o[2], &o[3],
                                     &o[4]))
        return NULL;
    for (int i = 0; i < 5; i++)
        if (parse_double(func, kwlist[i], o[i], &x[i]) < 0)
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
    if (!parse_args("hermite_to_bezier", args, kwargs, "OOOOOO", kwlist, &o[0],
                                     &o[1], &o[2], &o[3], &o[4], &o[5]))
        return NULL;
    for (int i = 0; i < 6; i++)
        if (parse_double(func, kwlist[i], o[i], &x[i]) < 0)
            return NULL;
    if (!(x[3] > x[0])) {
        PyErr_Format(PyExc_ValueError, "%s(): t1 must be greater than t0", func);
        return NULL;
    }
    mr_hermite_to_bezier(x[0], x[1], x[2], x[3], x[4], x[5], b);
    return Py_BuildValue("((dd)(dd)(dd)(dd))", b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]);
}

static PyObject *py_cubic_from_constraints(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    static char *kwlist[] = {"constraints", NULL};
    const char *func = "cubic_from_constraints";
    PyObject *oc;
    if (!parse_args("cubic_from_constraints", args, kwargs, "O", kwlist, &oc))
        return NULL;
    if (!PySequence_Check(oc) || PyUnicode_Check(oc)) {
        type_error(func, oc, "constraints must be a sequence of 4 (u, derivative, value)");
        return NULL;
    }
    Py_ssize_t n = PySequence_Size(oc);
    if (n < 0)
        return NULL;
    if (n != 4) {
        PyErr_Format(PyExc_ValueError, "%s(): constraints must have 4 items, not %zd", func, n);
        return NULL;
    }
    mr_cubic_constraint c[4];
    for (Py_ssize_t i = 0; i < 4; i++) {
        PyObject *item = PySequence_GetItem(oc, i);
        if (item == NULL)
            return NULL;
        char name[48];
        snprintf(name, sizeof name, "constraints[%zd]", i);
        double v[3];
        int rc = parse_vec(func, name, item, v, 3);
        Py_DECREF(item);
        if (rc < 0)
            return NULL;
        /* The derivative order must be an integer 0..3 (given as an int or an integral float). */
        if (v[1] != floor(v[1]) || v[1] < 0 || v[1] > 3) {
            PyErr_Format(PyExc_ValueError,
                         "%s(): %s: the derivative order must be 0, 1, 2 or 3", func, name);
            return NULL;
        }
        c[i].u = v[0];
        c[i].deriv = (int)v[1];
        c[i].value = v[2];
    }
    double a[4];
    mr_status st = mr_cubic_from_constraints(c, a);
    if (st != MR_OK)
        return raise_status(func, st, st == MR_ERR_SINGULAR ? "the constraints do not determine "
                                                              "a unique cubic" : NULL);
    return tuple_from_doubles(a, 4);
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
    if (parse_choice(func, "tangent kind", obj, names, &idx) < 0)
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
    if (!parse_args("tangents", args, kwargs, "OO|OO", kwlist, &ot, &ov, &ok,
                                     &oten))
        return NULL;
    if (parse_vec_alloc(func, "times", ot, &times, &nt) < 0 ||
        parse_vec_alloc(func, "values", ov, &values, &nv) < 0 ||
        parse_tangent_kind(func, ok, &kind) < 0 ||
        (oten != NULL && parse_double(func, "tension", oten, &tension) < 0))
        goto error;
    if (nt != nv) {
        PyErr_Format(PyExc_ValueError,
                     "%s(): times and values must have the same length, not %zd and %zd", func, nt,
                     nv);
        goto error;
    }
    m = PyMem_Malloc((size_t)nt * sizeof(double));
    if (m == NULL) {
        PyErr_NoMemory();
        goto error;
    }
    mr_status st = mr_tangents(times, values, (size_t)nt, kind, tension, m);
    if (st != MR_OK) {
        char detail[96] = "";
        if (st == MR_ERR_RANGE)
            snprintf(detail, sizeof detail, "times must increase strictly (times[%zu])",
                     first_non_increasing(times, (size_t)nt));
        raise_status(func, st, detail);
        goto error;
    }
    result = tuple_from_doubles(m, nt);
error:
    PyMem_Free(times);
    PyMem_Free(values);
    PyMem_Free(m);
    return result;
}

/* --- batches --------------------------------------------------------------------------------- */

/* out may share memory with an input only when it is the very same array of the same size and
 * the core documents in-place use (`exact_ok`); any other overlap would read half-written data. */
static int check_alias(const char *func, const Py_buffer *out, const Py_buffer *in,
                       const char *in_name, int exact_ok)
{
    if (!buffers_overlap(out, in))
        return 0;
    if (exact_ok && out->buf == in->buf && out->len == in->len)
        return 0;
    PyErr_Format(PyExc_ValueError, "%s(): out must not overlap %s%s", func, in_name,
                 exact_ok ? " (except as the same whole buffer, in place)" : "");
    return -1;
}

/* A batch error: the core's status for element `bad` (reported as "at element i of name"). */
static PyObject *raise_batch(const char *func, mr_status st, const char *name, size_t bad)
{
    return raise_status_at(func, st, name, bad);
}

static PyObject *py_slerp_batch(PyObject *self, PyObject *args, PyObject *kwargs)
{
    static char *kwlist[] = {"q0", "q1", "t", "out", NULL};
    const char *func = "slerp_batch";
    PyObject *o0, *o1, *ot, *oout = NULL, *result = NULL;
    Py_buffer b0 = {0}, b1 = {0}, bt = {0}, bo = {0};
    size_t n0, n1, nt, bad = 0;
    if (!parse_args("slerp_batch", args, kwargs, "OOO|O", kwlist, &o0, &o1, &ot,
                                     &oout))
        return NULL;
    if (get_f64_buffer(func, "q0", o0, &b0, 4, &n0, 0) < 0 ||
        get_f64_buffer(func, "q1", o1, &b1, 4, &n1, 0) < 0 ||
        get_f64_buffer(func, "t", ot, &bt, 1, &nt, 0) < 0)
        goto error;
    if (n1 != n0 || nt != n0) {
        PyErr_Format(PyExc_ValueError,
                     "%s(): q0, q1 and t must hold the same number of elements (n*4, n*4, n), "
                     "not %zu, %zu and %zu", func, n0, n1, nt);
        goto error;
    }
    if (get_out_buffer(func, get_state(self), oout, &bo, 4, n0, &result) < 0)
        goto error;
    if (check_alias(func, &bo, &b0, "q0", 1) < 0 || check_alias(func, &bo, &b1, "q1", 1) < 0 ||
        check_alias(func, &bo, &bt, "t", 0) < 0)
        goto error;
    mr_status st;
    Py_BEGIN_ALLOW_THREADS
    st = mr_slerp_n(b0.buf, b1.buf, bt.buf, n0, bo.buf, &bad);
    Py_END_ALLOW_THREADS
    if (st != MR_OK) {
        raise_batch(func, st, "q0, q1, t", bad);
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
        ok = parse_args(func, args, kwargs, "O|OO", kw_euler, &oin, &oorder, &oout);
        in_name = "angles", in_n = 3, out_n = 4;
        break;
    case B_QUAT_TO_EULER:
    case B_QUAT_TRACK_TO_EULER:
        ok = parse_args(func, args, kwargs, "O|OOO", kw_to_euler, &oin, &oorder, &oout,
                                         &ocompat);
        in_name = "q", in_n = 4, out_n = 3;
        break;
    case B_MAT3_TO_QUAT:
        ok = parse_args(func, args, kwargs, "O|O", kw_m, &oin, &oout);
        in_name = "m", in_n = 9, out_n = 4;
        break;
    default: /* B_QUAT_TO_MAT3, B_MAKE_CONTINUOUS */
        ok = parse_args(func, args, kwargs, "O|O", kw_q, &oin, &oout);
        in_name = "q", in_n = 4, out_n = (op == B_QUAT_TO_MAT3) ? 9 : 4;
        break;
    }
    if (!ok)
        return NULL;
    if (oorder != NULL && parse_order(func, oorder, &order) < 0)
        return NULL;
    has_compat = parse_opt_vec(func, "compat", ocompat, compat, 3);
    if (has_compat < 0)
        return NULL;
    if (get_f64_buffer(func, in_name, oin, &bin, in_n, &n, 0) < 0)
        return NULL;
    if (get_out_buffer(func, get_state(self), oout, &bo, out_n, n, &result) < 0)
        goto error;
    /* In place is documented for quat_make_continuous only (same sizes, the core allows it). */
    if (check_alias(func, &bo, &bin, in_name, op == B_MAKE_CONTINUOUS) < 0)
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
            raise_matrix(func, st, "a matrix", detail);
        } else {
            raise_batch(func, st, in_name, bad);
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
        ok = parse_args(func, args, kwargs, "OOO|O", kw_quat, &otimes, &ovalues, &oat,
                                         &oout);
    } else {
        ok = parse_args(func, args, kwargs, "OOO|OOO", kw_scalar, &otimes, &ovalues, &oat,
                                         &okind, &oten, &oout);
    }
    if (!ok || parse_tangent_kind(func, okind, &kind) < 0 ||
        (oten != NULL && parse_double(func, "tension", oten, &tension) < 0))
        return NULL;
    if (get_f64_buffer(func, "times", otimes, &bt, 1, &nt, 0) < 0 ||
        get_f64_buffer(func, vname, ovalues, &bv, stride, &nv, 0) < 0 ||
        get_f64_buffer(func, "at", oat, &ba, 1, &na, 0) < 0)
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
    if (get_out_buffer(func, get_state(self), oout, &bo, stride, na, &result) < 0)
        goto error;
    if (check_alias(func, &bo, &bt, "times", 0) < 0 ||
        check_alias(func, &bo, &bv, vname, 0) < 0 || check_alias(func, &bo, &ba, "at", 0) < 0)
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
            raise_status_at(func, MR_ERR_NONFINITE, "the keys", i / stride);
        else if ((i = first_non_increasing(times, nt)) < nt)
            raise_status(func, MR_ERR_RANGE, "times must increase strictly");
        else if (st == MR_ERR_NOT_UNIT)
            raise_status_at(func, st, vname, bad);
        else
            raise_status_at(func, st, "at", bad);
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

/* Module attribute fallback (PEP 562) for EULER_ORDERS: section 4's exec does not call into this
 * section, so the constant is made on first access and cached on the module (later accesses are
 * plain attribute lookups). */
static PyObject *py_module_getattr(PyObject *self, PyObject *name)
{
    if (PyUnicode_Check(name) && PyUnicode_CompareWithASCIIString(name, "EULER_ORDERS") == 0) {
        PyObject *orders = make_euler_orders();
        if (orders == NULL)
            return NULL;
        if (PyObject_SetAttr(self, name, orders) < 0) {
            Py_DECREF(orders);
            return NULL;
        }
        return orders;
    }
    PyErr_Format(PyExc_AttributeError, "module '_marey' has no attribute %R", name);
    return NULL;
}

#define KW (METH_VARARGS | METH_KEYWORDS)
#define FN(name, doc) {#name, (PyCFunction)(void (*)(void))py_##name, KW, doc}

static PyMethodDef rotation_methods[] = {
    /* quaternions */
    FN(quat_mul, "quat_mul($module, a, b)\n--\n\n"
               "Return the product a b: as rotations, b first, then a."),
    FN(quat_conjugate, "quat_conjugate($module, q)\n--\n\n"
               "Return (w, -x, -y, -z)."),
    FN(quat_inverse, "quat_inverse($module, q)\n--\n\n"
               "Return q* / |q|^2; ValueError for a zero q."),
    FN(quat_norm, "quat_norm($module, q)\n--\n\n"
               "Return |q|."),
    FN(quat_dot, "quat_dot($module, a, b)\n--\n\n"
               "Return the 4D dot product of a and b."),
    FN(quat_normalize, "quat_normalize($module, q)\n--\n\n"
               "Return q / |q|; ValueError for a zero q."),
    FN(quat_rotate, "quat_rotate($module, q, v)\n--\n\n"
               "Return q v q^-1 for a unit q."),
    FN(quat_to_matrix, "quat_to_matrix($module, q)\n--\n\n"
               "Return the rotation matrix (3 rows) of a unit q."),
    FN(matrix_to_quat, "matrix_to_quat($module, m)\n--\n\n"
               "Return the unit quaternion (w >= 0) of a rotation matrix (3 rows)."),
    FN(quat_exp, "quat_exp($module, q)\n--\n\n"
               "Return e^w (cos|v|, sin|v| v/|v|) for q = (w, v)."),
    FN(quat_log, "quat_log($module, q)\n--\n\n"
               "Return (0, phi n) for a unit q = (cos phi, sin phi n), phi in [0, pi]."),
    FN(quat_pow, "quat_pow($module, q, t)\n--\n\n"
               "Return q^t = exp(t log q) for a unit q."),
    FN(quat_angle, "quat_angle($module, a, b)\n--\n\n"
               "Return the rotation angle between unit a and b, in [0, pi]."),
    /* axis-angle and the exponential map */
    FN(axis_angle_to_quat, "axis_angle_to_quat($module, axis, angle)\n--\n\n"
               "Return the unit quaternion of a rotation by angle about axis."),
    FN(quat_to_axis_angle, "quat_to_axis_angle($module, q)\n--\n\n"
               "Return ((x, y, z), angle) of a unit q, angle in [0, pi]."),
    FN(axis_angle_to_matrix, "axis_angle_to_matrix($module, axis, angle)\n--\n\n"
               "Return the rotation matrix of angle about axis (Rodrigues)."),
    FN(matrix_to_axis_angle, "matrix_to_axis_angle($module, m)\n--\n\n"
               "Return ((x, y, z), angle) of a rotation matrix, angle in [0, pi]."),
    FN(rotvec_to_matrix, "rotvec_to_matrix($module, v)\n--\n\n"
               "Return exp([v]x), v = theta n."),
    FN(matrix_to_rotvec, "matrix_to_rotvec($module, m)\n--\n\n"
               "Return the rotation vector theta n of a rotation matrix, theta in [0, pi]."),
    FN(rotvec_to_quat, "rotvec_to_quat($module, v)\n--\n\n"
               "Return the unit quaternion of the rotation vector v."),
    FN(quat_to_rotvec, "quat_to_rotvec($module, q)\n--\n\n"
               "Return the rotation vector theta n of a unit q, theta in [0, pi]."),
    FN(rodrigues, "rodrigues($module, axis, angle, v)\n--\n\n"
               "Return v rotated by angle about axis."),
    /* Euler angles */
    FN(euler_to_matrix, "euler_to_matrix($module, angles, order='XYZ')\n--\n\n"
               "Return the rotation matrix of Euler angles ('XYZ' = Rz Ry Rx)."),
    FN(matrix_to_euler, "matrix_to_euler($module, m, order='XYZ', compat=None)\n--\n\n"
               "Return Euler angles of a rotation matrix, closest to compat if given."),
    FN(euler_to_quat, "euler_to_quat($module, angles, order='XYZ')\n--\n\n"
               "Return the unit quaternion of Euler angles."),
    FN(quat_to_euler, "quat_to_euler($module, q, order='XYZ', compat=None)\n--\n\n"
               "Return Euler angles of a unit q, closest to compat if given."),
    FN(matrix_to_euler_info, "matrix_to_euler_info($module, m, order='XYZ', compat=None)\n--\n\n"
               "Return ((a, b, c), gimbal_locked) of a rotation matrix."),
    FN(quat_to_euler_info, "quat_to_euler_info($module, q, order='XYZ', compat=None)\n--\n\n"
               "Return ((a, b, c), gimbal_locked) of a unit q."),
    FN(euler_compatible, "euler_compatible($module, angles, order, compat)\n--\n\n"
               "Return the triple closest to compat that gives the same rotation."),
    /* interpolation */
    FN(lerp, "lerp($module, a, b, t)\n--\n\n"
               "Return (1 - t) a + t b for sequences of one length."),
    FN(nlerp, "nlerp($module, q0, q1, t, shortest=True)\n--\n\n"
               "Return the normalized lerp of unit q0 and q1."),
    FN(slerp, "slerp($module, q0, q1, t, shortest=True)\n--\n\n"
               "Return the spherical linear interpolation of unit q0 and q1."),
    FN(slerp_pow, "slerp_pow($module, q0, q1, t, shortest=True)\n--\n\n"
               "Return (q1 q0^-1)^t q0, the same curve as slerp."),
    FN(squad, "squad($module, q0, a, b, q1, t)\n--\n\n"
               "Return the spherical quadrangle interpolation of q0, a, b, q1 at t."),
    FN(squad_control, "squad_control($module, q_prev, q, q_next)\n--\n\n"
               "Return squad's inner control point at q."),
    FN(hermite, "hermite($module, p0, m0, p1, m1, u)\n--\n\n"
               "Return the Hermite cubic at u (tangents per unit u)."),
    FN(hermite_derivative, "hermite_derivative($module, p0, m0, p1, m1, u)\n--\n\n"
               "Return d/du of hermite()."),
    FN(cubic_from_constraints, "cubic_from_constraints($module, constraints)\n--\n\n"
               "Return (a0, a1, a2, a3) of the cubic meeting four (u, k, value)."),
    FN(tangents, "tangents($module, times, values, kind='catmull_rom', tension=0.0)\n--\n\n"
               "Return the tangents (per unit time) of keyed values."),
    FN(hermite_to_bezier, "hermite_to_bezier($module, t0, p0, m0, t1, p1, m1)\n--\n\n"
               "Return the four (time, value) Bezier points of a Hermite segment."),
    /* batches */
    FN(slerp_batch, "slerp_batch($module, q0, q1, t, out=None)\n--\n\n"
               "Return n*4 slerps of buffers q0 (n*4), q1 (n*4), t (n)."),
    FN(euler_to_quat_batch, "euler_to_quat_batch($module, angles, order='XYZ', out=None)\n--\n\n"
               "Return n*4 quaternions of n*3 Euler angles."),
    FN(quat_to_euler_batch, "quat_to_euler_batch($module, q, order='XYZ', out=None, "
                            "compat=None)\n--\n\n"
               "Return n*3 Euler angles of n*4 quaternions, each compatible with the previous."),
    FN(quat_to_matrix_batch, "quat_to_matrix_batch($module, q, out=None)\n--\n\n"
               "Return n*9 row-major matrices of n*4 unit quaternions."),
    FN(matrix_to_quat_batch, "matrix_to_quat_batch($module, m, out=None)\n--\n\n"
               "Return n*4 quaternions of n*9 row-major rotation matrices."),
    FN(track_eval, "track_eval($module, times, values, at, kind='catmull_rom', tension=0.0, "
                   "out=None)\n--\n\n"
               "Return a keyed scalar track evaluated at every time of at."),
    FN(quat_track_eval, "quat_track_eval($module, times, quats, at, out=None)\n--\n\n"
               "Return a keyed quaternion track evaluated at every time of at (len(at)*4)."),
    FN(quat_make_continuous, "quat_make_continuous($module, q, out=None)\n--\n\n"
               "Return n*4 sign-continuous quaternions; out may be q (in place)."),
    FN(euler_track_to_quat, "euler_track_to_quat($module, angles, order='XYZ', out=None)\n--\n\n"
               "Return n*4 sign-continuous quaternions of an n*3 Euler track."),
    FN(quat_track_to_euler, "quat_track_to_euler($module, q, order='XYZ', out=None, "
                            "compat=None)\n--\n\n"
               "Return an n*3 Euler track without 2 pi jumps of n*4 quaternions."),
    {"__getattr__", (PyCFunction)py_module_getattr, METH_O, NULL},
    {NULL, NULL, 0, NULL}
};

#undef FN
#undef KW

/* ============================================================================================
 * 3. Skeleton and IK bindings
 * ========================================================================================== */

/* Adds the Skeleton type and the skeleton constants to the module; -1 with an exception set on
 * failure. */
static int skeleton_exec(PyObject *module)
{
    (void)module;
    return 0;
}

/* ============================================================================================
 * 4. Module definition and init
 * ========================================================================================== */

static int marey_exec(PyObject *module)
{
    marey_state *st = get_state(module);
    PyObject *array_mod = PyImport_ImportModule("array");
    if (array_mod == NULL)
        return -1;
    st->array_type = PyObject_GetAttrString(array_mod, "array");
    Py_DECREF(array_mod);
    if (st->array_type == NULL)
        return -1;
    if (PyModule_AddFunctions(module, rotation_methods) < 0)
        return -1;
    if (PyModule_AddStringConstant(module, "__version__", "0.1.0") < 0)
        return -1;
    if (skeleton_exec(module) < 0)
        return -1;
    return 0;
}

static int marey_traverse(PyObject *module, visitproc visit, void *arg)
{
    marey_state *st = get_state(module);
    Py_VISIT(st->array_type);
    Py_VISIT(st->skeleton_type);
    Py_VISIT(st->result_type);
    return 0;
}

static int marey_clear(PyObject *module)
{
    marey_state *st = get_state(module);
    Py_CLEAR(st->array_type);
    Py_CLEAR(st->skeleton_type);
    Py_CLEAR(st->result_type);
    return 0;
}

static void marey_free(void *module)
{
    marey_clear((PyObject *)module);
}

static PyModuleDef_Slot marey_slots[] = {
    {Py_mod_exec, (void *)marey_exec},
    {0, NULL}
};

static struct PyModuleDef marey_module = {
    PyModuleDef_HEAD_INIT,
    "_marey",
    "marey's C core: rotations, interpolation, forward and inverse kinematics.",
    sizeof(marey_state),
    NULL,
    marey_slots,
    marey_traverse,
    marey_clear,
    marey_free,
};

PyMODINIT_FUNC PyInit__marey(void)
{
    return PyModuleDef_Init(&marey_module);
}
