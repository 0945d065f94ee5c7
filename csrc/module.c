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
    /* "<fmt>:<func>" (memcpy, not snprintf: this runs on every call). */
    char full[96];
    size_t lf = strlen(fmt), ln = strlen(func);
    if (lf + ln + 2 > sizeof full) {
        PyErr_Format(PyExc_SystemError, "%s(): argument format too long", func);
        return 0;
    }
    memcpy(full, fmt, lf);
    full[lf] = ':';
    memcpy(full + lf + 1, func, ln + 1);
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
    /* A tuple (the common case) lends its items: it is immutable and the caller holds it.
     * Anything else gives a new reference, so an item's __float__ that mutates the sequence
     * cannot free the item under us. */
    const int borrowed = PyTuple_Check(obj);
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *item = borrowed ? PyTuple_GetItem(obj, i) : PySequence_GetItem(obj, i);
        if (item == NULL)
            return -1;
        double x = PyFloat_AsDouble(item);
        if (x == -1.0 && PyErr_Occurred()) {
            if (PyErr_ExceptionMatches(PyExc_TypeError)) {
                PyErr_Clear();
                type_error(func, item, "%s[%zd] must be a number", name, i);
            }
            if (!borrowed)
                Py_DECREF(item);
            return -1;
        }
        if (!borrowed)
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
 * every path; on failure nothing is held. A numpy (n, 4) array and a flat array('d') of 4n
 * numbers are equivalent; a multi-dimensional buffer must be laid out by elements (below). */
static int get_f64_buffer(const char *func, const char *name, PyObject *obj, Py_buffer *view,
                          size_t stride, size_t *count, int writable)
{
    /* Ask for strides and format without demanding contiguity or writability, so that the
     * failures below get our message instead of the exporter's BufferError. */
    if (PyObject_GetBuffer(obj, view, PyBUF_RECORDS_RO) < 0) {
        view->obj = NULL; /* so a later PyBuffer_Release of this view is a no-op */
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
    /* A multi-dimensional buffer must be laid out by elements: its last dimensions hold exactly
     * one element ((..., 4), or (..., 3, 3) for stride 9), or each element is a whole number of
     * rows ((N*n, 10) for a stride of n*10). So a transposed (4, n) array of quaternions is not
     * silently read as wrong ones. 1-D buffers and stride 1 only need the total length. */
    if (view->ndim >= 2 && stride > 1 && view->shape != NULL) {
        Py_ssize_t trailing = 1, row = 1;
        for (int k = view->ndim - 1; k >= 1; k--) {
            row *= view->shape[k];
            if (trailing < (Py_ssize_t)stride)
                trailing = row;
        }
        if (trailing != (Py_ssize_t)stride && (row == 0 || (Py_ssize_t)stride % row != 0)) {
            PyErr_Format(PyExc_ValueError,
                         "%s(): %s has rows of %zd numbers, which do not make up elements of %zu; "
                         "expected shape (..., %zu) or a flat buffer", func, name, row, stride,
                         stride);
            goto error;
        }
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

/* A matrix argument that is not a rotation (MR_ERR_NOT_ROTATION): ValueError naming the argument
 * and the test it failed, with MR_ORTHO_EPS. `detail` (may be NULL) is appended as raise_status
 * does. Other statuses go to raise_status. */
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

/* The failure of a scalar core call with one checked input `in` of shape `kind`, named `name`:
 * raise_matrix for a matrix, raise_scalar (naming it if it is a non-unit quaternion) otherwise. */
static PyObject *raise_input(const char *func, mr_status st, int kind, const char *name,
                             const double *in)
{
    if (kind == K_MAT3)
        return raise_matrix(func, st, name, NULL);
    const double *qs[1] = {in};
    const char *names[1] = {name};
    return raise_scalar(func, st, kind == K_QUAT, names, qs);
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
    if (st != MR_OK)
        return raise_input(func, st, in_kind, arg, in);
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
    if (st != MR_OK)
        return raise_input("quat_rotate", st, K_QUAT, "q", q);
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
    if (st != MR_OK)
        return raise_input("quat_pow", st, K_QUAT, "q", q);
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

/* axis_angle_to_quat / axis_angle_to_matrix: (axis, angle). */
static PyObject *axis_angle_to(const char *func, int out_kind, PyObject *args, PyObject *kwargs)
{
    double axis[3], angle, out[9];
    if (parse_axis_angle(func, args, kwargs, axis, &angle) < 0)
        return NULL;
    mr_status st = (out_kind == K_MAT3) ? mr_axis_angle_to_mat3(axis, angle, out)
                                        : mr_axis_angle_to_quat(axis, angle, out);
    if (st != MR_OK)
        return raise_status(func, st, "axis");
    return build_kind(out_kind, out);
}

static PyObject *py_axis_angle_to_quat(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return axis_angle_to("axis_angle_to_quat", K_QUAT, args, kwargs);
}

static PyObject *py_axis_angle_to_matrix(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return axis_angle_to("axis_angle_to_matrix", K_MAT3, args, kwargs);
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

/* quat_to_axis_angle / matrix_to_axis_angle: (q) or (m). */
static PyObject *to_axis_angle(const char *func, int in_kind, PyObject *args, PyObject *kwargs)
{
    static char *kwlist_m[] = {"m", NULL};
    static char *kwlist_q[] = {"q", NULL};
    char **kwlist = (in_kind == K_MAT3) ? kwlist_m : kwlist_q;
    PyObject *oin;
    double in[9], axis[3], angle;
    if (!parse_args(func, args, kwargs, "O", kwlist, &oin) ||
        parse_kind(func, kwlist[0], oin, in_kind, in) < 0)
        return NULL;
    mr_status st = (in_kind == K_MAT3) ? mr_mat3_to_axis_angle(in, axis, &angle)
                                       : mr_quat_to_axis_angle(in, axis, &angle);
    if (st != MR_OK)
        return raise_input(func, st, in_kind, kwlist[0], in);
    return build_axis_angle(axis, angle);
}

static PyObject *py_quat_to_axis_angle(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return to_axis_angle("quat_to_axis_angle", K_QUAT, args, kwargs);
}

static PyObject *py_matrix_to_axis_angle(PyObject *self, PyObject *args, PyObject *kwargs)
{
    (void)self;
    return to_axis_angle("matrix_to_axis_angle", K_MAT3, args, kwargs);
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
    if (st != MR_OK)
        return raise_input(func, st, in_kind, kwlist[0], in);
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
    if (!parse_args(func, args, kwargs, "OOO", kwlist, &oe, &oo, &oc) ||
        parse_vec(func, "angles", oe, e, 3) < 0 || parse_order(func, oo, &order) < 0 ||
        parse_vec(func, "compat", oc, compat, 3) < 0)
        return NULL;
    mr_status st = mr_euler_compatible(e, order, compat, out);
    if (st != MR_OK)
        return raise_status(func, st, NULL);
    return tuple_from_doubles(out, 3);
}

/* --- interpolation --------------------------------------------------------------------------- */

/* A PyMem buffer of n doubles (the caller frees it with PyMem_Free), or NULL with MemoryError. */
static double *alloc_doubles(size_t n)
{
    double *buf = PyMem_Malloc(n * sizeof(double));
    if (buf == NULL)
        PyErr_NoMemory();
    return buf;
}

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
    double *buf = alloc_doubles((size_t)len);
    if (buf == NULL)
        return -1;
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
    if (!parse_args(func, args, kwargs, "OOO", kwlist, &oa, &ob, &ot))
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
    out = alloc_doubles((size_t)na);
    if (out == NULL)
        goto error;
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
    if (!parse_args(func, args, kwargs, "OOOOO", kwlist, &o[0], &o[1], &o[2], &o[3], &ot))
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
    if (!parse_args(func, args, kwargs, "OOO", kwlist, &o[0], &o[1], &o[2]))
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
    if (!parse_args(func, args, kwargs, "OOOOO", kwlist, &o[0], &o[1], &o[2], &o[3], &o[4]))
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
    if (!parse_args(func, args, kwargs, "OOOOOO", kwlist, &o[0], &o[1], &o[2], &o[3], &o[4], &o[5]))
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
    if (!parse_args(func, args, kwargs, "O", kwlist, &oc))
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
    if (!parse_args(func, args, kwargs, "OO|OO", kwlist, &ot, &ov, &ok, &oten))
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
    m = alloc_doubles((size_t)nt);
    if (m == NULL)
        goto error;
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
    if (!parse_args(func, args, kwargs, "OOO|O", kwlist, &o0, &o1, &ot, &oout))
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

/* This section's module constants (EULER_ORDERS); 0, or -1 with an exception set. Called from
 * section 4's marey_exec, like skeleton_exec. */
static int rotation_exec(PyObject *module)
{
    PyObject *orders = make_euler_orders();
    if (orders == NULL)
        return -1;
    int rc = PyModule_AddObjectRef(module, "EULER_ORDERS", orders);
    Py_DECREF(orders);
    return rc;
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
    {NULL, NULL, 0, NULL}
};

#undef FN
#undef KW

/* ============================================================================================
 * 3. Skeleton and IK bindings
 *
 * Two heap types made with PyType_FromModuleAndSpec (so methods reach the module state through
 * PyType_GetModule): Skeleton, which owns an mr_skel and a small cache of mr_ik workspaces, and
 * SolveResult, a read-only record. Neither holds references that could form a cycle (a tuple of
 * str, an array('d'), a tuple of floats), so neither needs GC support.
 *
 * Workspace cache: solve() and solve_frames() take the goals as a sequence of dicts each call.
 * The parsed goals are compared field by field with the goal sets of the last SKEL_IK_CACHE
 * workspaces; a match reuses its mr_ik (no allocation in the core), a miss builds one and
 * evicts the least recently used. set_joint() drops every workspace (ik.h: the joints must not
 * change under a workspace).
 *
 * Threads: solve_frames() and fk_batch() release the GIL around the core. While solve_frames()
 * runs, `busy` is set and every call that would touch a workspace or the joints on the same
 * Skeleton (solve, solve_frames, set_joint, __init__) raises RuntimeError instead of racing;
 * fk_batch() counts its users in `readers`, and set_joint()/__init__ refuse while it is nonzero.
 * The flags are only read and written with the GIL held.
 * ========================================================================================== */

#include "skeleton.h"
#include "ik.h"
#include "structmember.h"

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

typedef struct SolveResultObject {
    PyObject_HEAD
    PyObject *pose;         /* array('d'), n_bones x 10 */
    PyObject *goal_errors;  /* tuple of (position, orientation) per goal */
    char converged;
    int iterations;
    int attempts;
    double position_error;
    double orientation_error;
} SolveResultObject;

static const char *const inherit_scale_names[] = {"FULL", "FIX_SHEAR", "ALIGNED", "AVERAGE",
                                                  "NONE", "NONE_LEGACY", NULL};
static const char *const joint_kind_names[] = {"fixed", "spherical", "revolute", "prismatic",
                                               NULL};
/* mr_dof.kind -> name; MR_DOF_STRETCH (4) follows the joint kinds. */
static const char *const dof_kind_names[] = {"fixed", "spherical", "revolute", "prismatic",
                                             "stretch", NULL};
static const char *const limit_model_names[] = {"blender", "box", NULL};
/* Filled from mr_ik_method_name() by skeleton_exec, so the names have one source (ik.c). */
static const char *solver_names[MR_IK_METHOD_COUNT + 1];

/* --- small helpers of this section -------------------------------------------------------- */

static marey_state *skel_state(PyObject *self)
{
    PyObject *mod = PyType_GetModule(Py_TYPE(self));
    return mod ? get_state(mod) : NULL;
}

/* "bone 3" or "bone 3 ('forearm.L')" into buf, for messages. */
static const char *bone_label(SkeletonObject *self, size_t b, char *buf, size_t size)
{
    const char *name = NULL;
    if (self->names != NULL && b < (size_t)PyTuple_Size(self->names)) {
        PyObject *s = PyTuple_GetItem(self->names, (Py_ssize_t)b);
        if (s != NULL)
            name = PyUnicode_AsUTF8AndSize(s, NULL);
        if (name == NULL)
            PyErr_Clear();
    }
    if (name != NULL)
        snprintf(buf, size, "bone %zu ('%s')", b, name);
    else
        snprintf(buf, size, "bone %zu", b);
    return buf;
}

/* An int argument (anything with __index__, e.g. numpy ints, not float); -1 on error. */
static int parse_index(const char *func, const char *name, PyObject *obj, long *out)
{
    PyObject *idx = PyNumber_Index(obj);
    if (idx == NULL) {
        PyErr_Clear();
        return type_error(func, obj, "%s must be an int", name);
    }
    long v = PyLong_AsLong(idx);
    Py_DECREF(idx);
    if (v == -1 && PyErr_Occurred()) {
        PyErr_Clear();
        PyErr_Format(PyExc_ValueError, "%s(): %s is out of range", func, name);
        return -1;
    }
    *out = v;
    return 0;
}

/* A sequence of exactly n items (n < 0: any length, written to *len). Returns a new reference
 * to obj, or NULL. A str is not accepted. */
static PyObject *get_seq(const char *func, const char *name, PyObject *obj, Py_ssize_t n,
                         Py_ssize_t *len)
{
    if (!PySequence_Check(obj) || PyUnicode_Check(obj) || PyBytes_Check(obj)) {
        type_error(func, obj, "%s must be a sequence", name);
        return NULL;
    }
    Py_ssize_t got = PySequence_Size(obj);
    if (got < 0)
        return NULL;
    if (n >= 0 && got != n) {
        PyErr_Format(PyExc_ValueError, "%s(): %s must have %zd items (one per bone), not %zd",
                     func, name, n, got);
        return NULL;
    }
    if (len != NULL)
        *len = got;
    Py_INCREF(obj);
    return obj;
}

/* n booleans (truth values) from an optional sequence; None/NULL leaves `out` as filled by the
 * caller (the default). */
static int parse_bools(const char *func, const char *name, PyObject *obj, Py_ssize_t n,
                       unsigned char *out)
{
    if (obj == NULL || obj == Py_None)
        return 0;
    PyObject *seq = get_seq(func, name, obj, n, NULL);
    if (seq == NULL)
        return -1;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *it = PySequence_GetItem(seq, i);
        if (it == NULL)
            goto error;
        int t = PyObject_IsTrue(it);
        Py_DECREF(it);
        if (t < 0)
            goto error;
        out[i] = (unsigned char)t;
    }
    Py_DECREF(seq);
    return 0;
error:
    Py_DECREF(seq);
    return -1;
}

static void ik_slot_clear(skel_ik_slot *slot)
{
    mr_ik_destroy(slot->ik);
    PyMem_Free(slot->goals);
    PyMem_Free(slot->goal_err);
    memset(slot, 0, sizeof *slot);
}

static void skel_clear_cache(SkeletonObject *self)
{
    for (int i = 0; i < SKEL_IK_CACHE; i++)
        ik_slot_clear(&self->cache[i]);
}

/* RuntimeError when a solve_frames() of this Skeleton runs in another thread. */
static int check_not_busy(const char *func, SkeletonObject *self, int also_readers)
{
    if (self->busy || (also_readers && self->readers)) {
        PyErr_Format(PyExc_RuntimeError,
                     "%s(): this Skeleton is in use by a %s() running in another thread; "
                     "use one Skeleton per thread", func, self->busy ? "solve_frames" : "fk_batch");
        return -1;
    }
    if (self->skel == NULL) {
        PyErr_Format(PyExc_RuntimeError, "%s(): the Skeleton was not initialized", func);
        return -1;
    }
    return 0;
}

/* A pose buffer of exactly n_bones x 10 numbers, validated by the core. The caller releases
 * `view` on success. */
static int get_pose_buffer(const char *func, const char *name, SkeletonObject *self,
                           PyObject *obj, Py_buffer *view, int writable)
{
    size_t count;
    if (get_f64_buffer(func, name, obj, view, MR_POSE_STRIDE, &count, writable) < 0)
        return -1;
    if (count != self->n_bones) {
        PyErr_Format(PyExc_ValueError,
                     "%s(): %s must hold n_bones x %d = %zu numbers, not %zu", func, name,
                     MR_POSE_STRIDE, self->n_bones * MR_POSE_STRIDE, count * MR_POSE_STRIDE);
        PyBuffer_Release(view);
        return -1;
    }
    size_t bad = 0;
    mr_status st = mr_skel_check_pose(self->skel, (const double *)view->buf, &bad);
    if (st != MR_OK) {
        char lbl[160], detail[256];
        snprintf(detail, sizeof detail, "%s, %s", name, bone_label(self, bad, lbl, sizeof lbl));
        raise_status(func, st, detail);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

/* --- Skeleton(): construction ----------------------------------------------------------- */

static int Skeleton_init(SkeletonObject *self, PyObject *args, PyObject *kwds)
{
    static const char *func = "Skeleton";
    static char *kwlist[] = {"parents", "rest", "lengths", "connected", "inherit_rotation",
                             "inherit_scale", "local_location", "names", NULL};
    PyObject *parents_o, *rest_o, *lengths_o, *connected_o = NULL, *inherit_rot_o = NULL,
             *inherit_scale_o = NULL, *local_loc_o = NULL, *names_o = NULL;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOO|$OOOOO:Skeleton", kwlist, &parents_o,
                                     &rest_o, &lengths_o, &connected_o, &inherit_rot_o,
                                     &inherit_scale_o, &local_loc_o, &names_o))
        return -1;
    if (self->busy || self->readers) {
        PyErr_SetString(PyExc_RuntimeError,
                        "Skeleton(): cannot re-initialize a Skeleton in use by another thread");
        return -1;
    }

    int ret = -1;
    Py_buffer rest = {0};
    int have_rest = 0;
    PyObject *seq = NULL, *names = NULL;
    int *parents = NULL, *inherit = NULL;
    double *lengths = NULL, *mats = NULL;
    unsigned *flags = NULL;
    unsigned char *conn = NULL, *inh_rot = NULL, *loc_loc = NULL;
    Py_ssize_t n;
    mr_skel *skel = NULL;

    seq = get_seq(func, "parents", parents_o, -1, &n);
    if (seq == NULL)
        goto done;
    if (n == 0) {
        PyErr_SetString(PyExc_ValueError, "Skeleton(): needs at least one bone (parents is empty)");
        goto done;
    }
    parents = PyMem_Calloc((size_t)n, sizeof *parents);
    inherit = PyMem_Calloc((size_t)n, sizeof *inherit);
    lengths = PyMem_Calloc((size_t)n, sizeof *lengths);
    flags = PyMem_Calloc((size_t)n, sizeof *flags);
    conn = PyMem_Calloc((size_t)n * 3, 1);
    mats = PyMem_Calloc((size_t)n * 16, sizeof *mats);
    if (!parents || !inherit || !lengths || !flags || !conn || !mats) {
        PyErr_NoMemory();
        goto done;
    }
    inh_rot = conn + n;
    loc_loc = conn + 2 * n;
    for (Py_ssize_t i = 0; i < n; i++) {
        char nm[48];
        long p;
        snprintf(nm, sizeof nm, "parents[%zd]", i);
        PyObject *it = PySequence_GetItem(seq, i);
        if (it == NULL)
            goto done;
        int rc = parse_index(func, nm, it, &p);
        Py_DECREF(it);
        if (rc < 0)
            goto done;
        if (p < -1 || p >= i) {
            PyErr_Format(PyExc_ValueError,
                         "Skeleton(): parents[%zd] is %ld: a parent must be -1 (a root) or a "
                         "smaller index (parents come before their children)", i, p);
            goto done;
        }
        parents[i] = (int)p;
    }
    Py_CLEAR(seq);

    size_t n_rest;
    if (get_f64_buffer(func, "rest", rest_o, &rest, 16, &n_rest, 0) < 0)
        goto done;
    have_rest = 1;
    if (n_rest != (size_t)n) {
        PyErr_Format(PyExc_ValueError, "Skeleton(): rest must hold n_bones x 16 = %zd numbers, "
                     "not %zu", n * 16, n_rest * 16);
        goto done;
    }

    seq = get_seq(func, "lengths", lengths_o, n, NULL);
    if (seq == NULL)
        goto done;
    for (Py_ssize_t i = 0; i < n; i++) {
        char nm[48];
        snprintf(nm, sizeof nm, "lengths[%zd]", i);
        PyObject *it = PySequence_GetItem(seq, i);
        if (it == NULL)
            goto done;
        int rc = parse_double(func, nm, it, &lengths[i]);
        Py_DECREF(it);
        if (rc < 0)
            goto done;
        if (!(lengths[i] > 0.0)) {
            PyErr_Format(PyExc_ValueError, "Skeleton(): lengths[%zd] must be > 0 (a zero-length "
                         "bone has no direction)", i);
            goto done;
        }
    }
    Py_CLEAR(seq);

    memset(inh_rot, 1, (size_t)n);
    memset(loc_loc, 1, (size_t)n);
    if (parse_bools(func, "connected", connected_o, n, conn) < 0 ||
        parse_bools(func, "inherit_rotation", inherit_rot_o, n, inh_rot) < 0 ||
        parse_bools(func, "local_location", local_loc_o, n, loc_loc) < 0)
        goto done;
    for (Py_ssize_t i = 0; i < n; i++)
        flags[i] = (conn[i] ? MR_BONE_CONNECTED : 0u) | (inh_rot[i] ? 0u : MR_BONE_NO_INHERIT_ROT)
                   | (loc_loc[i] ? 0u : MR_BONE_NO_LOCAL_LOCATION);

    if (inherit_scale_o != NULL && inherit_scale_o != Py_None) {
        seq = get_seq(func, "inherit_scale", inherit_scale_o, n, NULL);
        if (seq == NULL)
            goto done;
        for (Py_ssize_t i = 0; i < n; i++) {
            PyObject *it = PySequence_GetItem(seq, i);
            if (it == NULL)
                goto done;
            int rc = parse_choice(func, "inherit_scale", it, inherit_scale_names, &inherit[i]);
            Py_DECREF(it);
            if (rc < 0)
                goto done;
        }
        Py_CLEAR(seq);
    }

    if (names_o != NULL && names_o != Py_None) {
        seq = get_seq(func, "names", names_o, n, NULL);
        if (seq == NULL)
            goto done;
        names = PySequence_Tuple(seq);
        if (names == NULL)
            goto done;
        for (Py_ssize_t i = 0; i < n; i++) {
            PyObject *s = PyTuple_GetItem(names, i);
            if (s == NULL)
                goto done;
            if (!PyUnicode_Check(s)) {
                char nm[48];
                snprintf(nm, sizeof nm, "names[%zd]", i);
                type_error(func, s, "%s must be a str", nm);
                goto done;
            }
        }
        Py_CLEAR(seq);
    }

    mr_skel_def def = {(size_t)n, parents, (const double *)rest.buf, lengths, flags, inherit};
    size_t bad = (size_t)-1;
    mr_status st = mr_skel_create(&def, &skel, &bad);
    if (st != MR_OK) {
        char detail[192];
        const char *hint = "";
        if (st == MR_ERR_NONFINITE)
            hint = ": rest matrices must be finite";
        else if (st == MR_ERR_ARG || st == MR_ERR_NOT_ROTATION || st == MR_ERR_RANGE)
            hint = ": its rest matrix must be rigid (orthonormal 3x3 without scale or shear, "
                   "last row 0 0 0 1)";
        else if (st == MR_ERR_ZERO)
            hint = ": zero length";
        if (bad != (size_t)-1)
            snprintf(detail, sizeof detail, "bone %zu%s", bad, hint);
        else
            snprintf(detail, sizeof detail, "%s", hint[0] ? hint + 2 : "");
        raise_status(func, st, detail);
        goto done;
    }

    /* Success: replace whatever a previous __init__ built. */
    skel_clear_cache(self);
    mr_skel_destroy(self->skel);
    PyMem_Free(self->mats);
    Py_XDECREF(self->names);
    self->names = names;
    names = NULL;
    self->skel = skel;
    skel = NULL;
    self->n_bones = (size_t)n;
    self->mats = mats;
    mats = NULL;
    ret = 0;
done:
    if (have_rest)
        PyBuffer_Release(&rest);
    Py_XDECREF(seq);
    Py_XDECREF(names);
    mr_skel_destroy(skel);
    PyMem_Free(parents);
    PyMem_Free(inherit);
    PyMem_Free(lengths);
    PyMem_Free(flags);
    PyMem_Free(conn);
    PyMem_Free(mats);
    return ret;
}

static void Skeleton_dealloc(SkeletonObject *self)
{
    PyTypeObject *tp = Py_TYPE((PyObject *)self);
    skel_clear_cache(self);
    mr_skel_destroy(self->skel);
    PyMem_Free(self->mats);
    Py_XDECREF(self->names);
    freefunc tp_free = (freefunc)PyType_GetSlot(tp, Py_tp_free);
    tp_free(self);
    Py_DECREF(tp); /* heap types: instances own a reference to their type */
}

/* --- joints ------------------------------------------------------------------------------ */

/* One (min, max) pair, or None (no limit): 1 with a limit, 0 without, -1 on error. */
static int parse_limit_pair(const char *func, const char *name, PyObject *obj, double *lo,
                            double *hi)
{
    if (obj == Py_None)
        return 0;
    double v[2];
    if (parse_vec(func, name, obj, v, 2) < 0)
        return -1;
    if (v[0] > v[1]) {
        PyErr_Format(PyExc_ValueError, "%s(): %s: min must be <= max (got min > max)", func,
                     name);
        return -1;
    }
    *lo = v[0];
    *hi = v[1];
    return 1;
}

static PyObject *Skeleton_set_joint(SkeletonObject *self, PyObject *args, PyObject *kwds)
{
    static const char *func = "Skeleton.set_joint";
    static char *kwlist[] = {"bone", "kind", "axis", "lock", "limits", "limit_model", "stiffness",
                             "stretch", NULL};
    PyObject *bone_o, *kind_o = NULL, *axis_o = NULL, *lock_o = NULL, *limits_o = Py_None,
             *model_o = NULL, *stiff_o = NULL, *stretch_o = NULL;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "O|O$OOOOOO:set_joint", kwlist, &bone_o, &kind_o,
                                     &axis_o, &lock_o, &limits_o, &model_o, &stiff_o, &stretch_o))
        return NULL;
    if (check_not_busy(func, self, 1) < 0)
        return NULL;
    long bone;
    if (parse_index(func, "bone", bone_o, &bone) < 0)
        return NULL;
    if (bone < 0 || (size_t)bone >= self->n_bones) {
        PyErr_Format(PyExc_ValueError, "%s(): bone %ld out of range (the skeleton has %zu bones)",
                     func, bone, self->n_bones);
        return NULL;
    }
    mr_joint_def j = mr_joint_def_default();
    if (kind_o != NULL && parse_choice(func, "kind", kind_o, joint_kind_names, &j.kind) < 0)
        return NULL;
    if (axis_o != NULL && parse_vec(func, "axis", axis_o, j.axis, 3) < 0)
        return NULL;
    if (lock_o != NULL) {
        unsigned char lk[3] = {j.lock[0], j.lock[1], j.lock[2]}; /* lock=None: the defaults */
        if (parse_bools(func, "lock", lock_o, 3, lk) < 0)
            return NULL;
        memcpy(j.lock, lk, 3);
    }
    if (model_o != NULL &&
        parse_choice(func, "limit_model", model_o, limit_model_names, &j.limit_model) < 0)
        return NULL;
    if (stiff_o != NULL) {
        /* Spherical joints take one stiffness per axis; 1-DOF joints take one number or a
         * sequence whose first item is used. */
        if (j.kind != MR_JOINT_SPHERICAL && PyNumber_Check(stiff_o) && !PySequence_Check(stiff_o)) {
            if (parse_double(func, "stiffness", stiff_o, &j.stiffness[0]) < 0)
                return NULL;
        } else if (parse_vec(func, "stiffness", stiff_o, j.stiffness, 3) < 0) {
            return NULL;
        }
        for (int k = 0; k < 3; k++) {
            if (!(j.stiffness[k] >= 0.0 && j.stiffness[k] < 1.0)) {
                PyErr_Format(PyExc_ValueError, "%s(): stiffness[%d] must be in [0, 1)", func, k);
                return NULL;
            }
        }
    }
    if (stretch_o != NULL) {
        if (parse_double(func, "stretch", stretch_o, &j.stretch) < 0)
            return NULL;
        if (!(j.stretch >= 0.0 && j.stretch <= 1.0)) {
            PyErr_Format(PyExc_ValueError, "%s(): stretch must be in [0, 1]", func);
            return NULL;
        }
    }
    if (limits_o != Py_None) {
        if (j.kind == MR_JOINT_SPHERICAL) {
            PyObject *seq = get_seq(func, "limits", limits_o, -1, NULL);
            if (seq == NULL)
                return NULL;
            if (PySequence_Size(seq) != 3) {
                Py_DECREF(seq);
                PyErr_Format(PyExc_ValueError, "%s(): limits of a spherical joint must be 3 items "
                             "(X, Y, Z), each None or (min, max)", func);
                return NULL;
            }
            for (int k = 0; k < 3; k++) {
                char nm[32];
                snprintf(nm, sizeof nm, "limits[%d]", k);
                PyObject *it = PySequence_GetItem(seq, k);
                if (it == NULL) {
                    Py_DECREF(seq);
                    return NULL;
                }
                int rc = parse_limit_pair(func, nm, it, &j.limit_min[k], &j.limit_max[k]);
                Py_DECREF(it);
                if (rc < 0) {
                    Py_DECREF(seq);
                    return NULL;
                }
                j.use_limit[k] = (unsigned char)rc;
            }
            Py_DECREF(seq);
        } else if (j.kind != MR_JOINT_FIXED) {
            int rc = parse_limit_pair(func, "limits", limits_o, &j.limit_min[0], &j.limit_max[0]);
            if (rc < 0)
                return NULL;
            j.use_limit[0] = (unsigned char)rc;
        }
    }
    /* The workspaces were built on the old DOF table. */
    skel_clear_cache(self);
    mr_status st = mr_skel_set_joint(self->skel, (size_t)bone, &j);
    if (st != MR_OK) {
        char lbl[160];
        const char *hint = "";
        if (st == MR_ERR_ZERO)
            hint = ": axis must not be zero";
        else if (st == MR_ERR_ARG && j.kind == MR_JOINT_PRISMATIC &&
                 (mr_skel_flags(self->skel, (size_t)bone) & MR_BONE_CONNECTED))
            hint = ": a connected bone cannot be prismatic (Blender ignores its location)";
        char detail[256];
        snprintf(detail, sizeof detail, "%s%s", bone_label(self, (size_t)bone, lbl, sizeof lbl),
                 hint);
        return raise_status(func, st, detail);
    }
    Py_RETURN_NONE;
}

static PyObject *Skeleton_dofs(SkeletonObject *self, PyObject *Py_UNUSED(ignored))
{
    if (check_not_busy("Skeleton.dofs", self, 0) < 0)
        return NULL;
    size_t nd = mr_skel_dof_count(self->skel);
    const mr_dof *d = mr_skel_dofs(self->skel);
    PyObject *t = PyTuple_New((Py_ssize_t)nd);
    if (t == NULL)
        return NULL;
    for (size_t i = 0; i < nd; i++) {
        int k = d[i].kind;
        const char *kn = (k >= 0 && k <= MR_DOF_STRETCH) ? dof_kind_names[k] : "?";
        PyObject *e = Py_BuildValue("(isi)", d[i].bone, kn, d[i].axis);
        if (e == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SetItem(t, (Py_ssize_t)i, e);
    }
    return t;
}

static PyObject *Skeleton_rest_pose(SkeletonObject *self, PyObject *Py_UNUSED(ignored))
{
    if (check_not_busy("Skeleton.rest_pose", self, 0) < 0)
        return NULL;
    marey_state *st = skel_state((PyObject *)self);
    if (st == NULL)
        return NULL;
    PyObject *arr = new_f64_array(st, (Py_ssize_t)(self->n_bones * MR_POSE_STRIDE));
    if (arr == NULL)
        return NULL;
    Py_buffer v;
    size_t cnt;
    if (get_f64_buffer("Skeleton.rest_pose", "out", arr, &v, MR_POSE_STRIDE, &cnt, 1) < 0) {
        Py_DECREF(arr);
        return NULL;
    }
    double *p = (double *)v.buf;
    for (size_t b = 0; b < self->n_bones; b++) {
        double *q = p + b * MR_POSE_STRIDE;
        q[3] = 1.0;                     /* identity quaternion (w first) */
        q[7] = q[8] = q[9] = 1.0;       /* unit scale */
    }
    PyBuffer_Release(&v);
    return arr;
}

/* --- FK ------------------------------------------------------------------------------------ */

/* FK of one pose into self->mats; -1 with an exception. */
static int skel_fk_pose(const char *func, SkeletonObject *self, PyObject *pose_o)
{
    Py_buffer pv;
    if (get_pose_buffer(func, "pose", self, pose_o, &pv, 0) < 0)
        return -1;
    mr_skel_fk_unchecked(self->skel, (const double *)pv.buf, self->mats);
    PyBuffer_Release(&pv);
    return 0;
}

static PyObject *Skeleton_fk(SkeletonObject *self, PyObject *args, PyObject *kwds)
{
    static const char *func = "Skeleton.fk";
    static char *kwlist[] = {"pose", "out", NULL};
    PyObject *pose_o, *out_o = NULL;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "O|O:fk", kwlist, &pose_o, &out_o))
        return NULL;
    if (check_not_busy(func, self, 0) < 0)
        return NULL;
    if (skel_fk_pose(func, self, pose_o) < 0)
        return NULL;
    marey_state *st = skel_state((PyObject *)self);
    if (st == NULL)
        return NULL;
    Py_buffer ov;
    PyObject *res;
    if (get_out_buffer(func, st, out_o, &ov, 16, self->n_bones, &res) < 0)
        return NULL;
    memcpy(ov.buf, self->mats, self->n_bones * 16 * sizeof(double));
    PyBuffer_Release(&ov);
    return res;
}

/* heads (tail = 0) or tails (tail = 1): n x 3. */
static PyObject *skel_points(SkeletonObject *self, PyObject *args, PyObject *kwds, int tail,
                             const char *func)
{
    static char *kwlist[] = {"pose", "out", NULL};
    PyObject *pose_o, *out_o = NULL;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "O|O", kwlist, &pose_o, &out_o))
        return NULL;
    if (check_not_busy(func, self, 0) < 0)
        return NULL;
    if (skel_fk_pose(func, self, pose_o) < 0)
        return NULL;
    marey_state *st = skel_state((PyObject *)self);
    if (st == NULL)
        return NULL;
    Py_buffer ov;
    PyObject *res;
    if (get_out_buffer(func, st, out_o, &ov, 3, self->n_bones, &res) < 0)
        return NULL;
    double *o = (double *)ov.buf;
    for (size_t b = 0; b < self->n_bones; b++) {
        const double local[3] = {0.0, tail ? mr_skel_length(self->skel, b) : 0.0, 0.0};
        mr_skel_point(self->mats, b, local, o + 3 * b);
    }
    PyBuffer_Release(&ov);
    return res;
}

static PyObject *Skeleton_heads(SkeletonObject *self, PyObject *args, PyObject *kwds)
{
    return skel_points(self, args, kwds, 0, "Skeleton.heads");
}

static PyObject *Skeleton_tails(SkeletonObject *self, PyObject *args, PyObject *kwds)
{
    return skel_points(self, args, kwds, 1, "Skeleton.tails");
}

static PyObject *Skeleton_fk_batch(SkeletonObject *self, PyObject *args, PyObject *kwds)
{
    static const char *func = "Skeleton.fk_batch";
    static char *kwlist[] = {"poses", "out", NULL};
    PyObject *poses_o, *out_o = NULL;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "O|O:fk_batch", kwlist, &poses_o, &out_o))
        return NULL;
    if (check_not_busy(func, self, 0) < 0)
        return NULL;
    marey_state *st = skel_state((PyObject *)self);
    if (st == NULL)
        return NULL;
    const size_t n = self->n_bones;
    Py_buffer pv, ov;
    size_t count;
    if (get_f64_buffer(func, "poses", poses_o, &pv, n * MR_POSE_STRIDE, &count, 0) < 0)
        return NULL;
    PyObject *res;
    if (get_out_buffer(func, st, out_o, &ov, n * 16, count, &res) < 0) {
        PyBuffer_Release(&pv);
        return NULL;
    }
    if (buffers_overlap(&pv, &ov)) {
        PyErr_Format(PyExc_ValueError, "%s(): out must not overlap poses", func);
        goto error;
    }
    const double *poses = (const double *)pv.buf;
    double *mats = (double *)ov.buf;
    mr_status bad_st = MR_OK;
    size_t bad_pose = 0, bad_bone = 0;
    self->readers++;
    Py_BEGIN_ALLOW_THREADS
    /* All poses are checked before any is evaluated: on a bad pose, out is left untouched. */
    bad_st = mr_skel_fk_batch(self->skel, count, poses, mats, &bad_pose, &bad_bone);
    Py_END_ALLOW_THREADS
    self->readers--;
    if (bad_st != MR_OK) {
        char lbl[160], detail[256];
        snprintf(detail, sizeof detail, "poses[%zu], %s", bad_pose,
                 bone_label(self, bad_bone, lbl, sizeof lbl));
        raise_status(func, bad_st, detail);
        goto error;
    }
    PyBuffer_Release(&pv);
    PyBuffer_Release(&ov);
    return res;
error:
    PyBuffer_Release(&pv);
    PyBuffer_Release(&ov);
    Py_DECREF(res);
    return NULL;
}

static PyObject *Skeleton_jacobian(SkeletonObject *self, PyObject *args, PyObject *kwds)
{
    static const char *func = "Skeleton.jacobian";
    static char *kwlist[] = {"pose", "effectors", "tail", "orientation", "out", NULL};
    PyObject *pose_o, *eff_o, *out_o = NULL;
    int tail = 1, orientation = 0;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OO|$ppO:jacobian", kwlist, &pose_o, &eff_o,
                                     &tail, &orientation, &out_o))
        return NULL;
    if (check_not_busy(func, self, 0) < 0)
        return NULL;
    marey_state *st = skel_state((PyObject *)self);
    if (st == NULL)
        return NULL;
    Py_ssize_t ne;
    PyObject *seq = get_seq(func, "effectors", eff_o, -1, &ne);
    if (seq == NULL)
        return NULL;
    PyObject *res = NULL;
    size_t *eb = PyMem_Calloc((size_t)ne + 1, sizeof *eb);
    double *el = PyMem_Calloc(3 * (size_t)ne + 1, sizeof *el);
    unsigned char *orient = PyMem_Calloc((size_t)ne + 1, 1);
    if (eb == NULL || el == NULL || orient == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    for (Py_ssize_t e = 0; e < ne; e++) {
        char nm[48];
        long b;
        snprintf(nm, sizeof nm, "effectors[%zd]", e);
        PyObject *it = PySequence_GetItem(seq, e);
        if (it == NULL)
            goto done;
        int rc = parse_index(func, nm, it, &b);
        Py_DECREF(it);
        if (rc < 0)
            goto done;
        if (b < 0 || (size_t)b >= self->n_bones) {
            PyErr_Format(PyExc_ValueError, "%s(): %s = %ld out of range (the skeleton has %zu "
                         "bones)", func, nm, b, self->n_bones);
            goto done;
        }
        eb[e] = (size_t)b;
        el[3 * e + 1] = tail ? mr_skel_length(self->skel, (size_t)b) : 0.0;
        orient[e] = (unsigned char)(orientation != 0);
    }
    if (skel_fk_pose(func, self, pose_o) < 0)
        goto done;
    /* FK wrote self->mats; the Jacobian also reads the pose itself, so get it once more (already
     * validated above, cannot fail but for a concurrently resized exporter). */
    Py_buffer pv, ov;
    if (get_pose_buffer(func, "pose", self, pose_o, &pv, 0) < 0)
        goto done;
    const size_t nd = mr_skel_dof_count(self->skel);
    const size_t rows = (size_t)ne * (orientation ? 6 : 3);
    if (get_out_buffer(func, st, out_o, &ov, nd ? nd : 1, nd ? rows : 0, &res) < 0) {
        PyBuffer_Release(&pv);
        goto done;
    }
    if (nd > 0 && ne > 0)
        mr_skel_jacobian(self->skel, (const double *)pv.buf, self->mats, (size_t)ne, eb, el,
                         orient, nd, NULL, (double *)ov.buf);
    PyBuffer_Release(&pv);
    PyBuffer_Release(&ov);
done:
    Py_DECREF(seq);
    PyMem_Free(eb);
    PyMem_Free(el);
    PyMem_Free(orient);
    return res;
}

/* --- goals and the workspace cache -------------------------------------------------------- */

static int goal_equal(const mr_ik_goal *a, const mr_ik_goal *b)
{
    return a->bone == b->bone && a->use_tail == b->use_tail && a->chain_count == b->chain_count &&
           a->weight == b->weight && a->use_rotation == b->use_rotation &&
           a->orient_weight == b->orient_weight && a->use_pole == b->use_pole &&
           a->pole_angle == b->pole_angle && a->use_stretch == b->use_stretch &&
           a->influence == b->influence;
}

/* The keys a goal dict may hold; anything else is a ValueError naming it (a typo such as 'bnoe'
 * must not be silently ignored). */
static const char *const goal_keys[] = {"bone", "tail", "chain", "weight", "rotation",
                                        "orient_weight", "pole", "pole_angle", "stretch",
                                        "influence", NULL};

static int parse_goal(const char *func, SkeletonObject *self, Py_ssize_t gi, PyObject *d,
                      mr_ik_goal *g)
{
    if (!PyDict_Check(d)) {
        char nm[32];
        snprintf(nm, sizeof nm, "goal %zd", gi);
        return type_error(func, d, "%s must be a dict", nm);
    }
    *g = mr_ik_goal_default();
    int have_bone = 0;
    Py_ssize_t pos = 0;
    PyObject *key, *val;
    /* Iterate over a private copy: a value's __index__/__float__ could mutate the caller's dict
     * (and free its borrowed keys and values) while PyDict_Next walks it. */
    d = PyDict_Copy(d);
    if (d == NULL)
        return -1;
    int ret = -1;
    while (PyDict_Next(d, &pos, &key, &val)) {
        if (!PyUnicode_Check(key)) {
            PyErr_Format(PyExc_TypeError, "%s(): goal %zd: keys must be str, not %R", func, gi,
                         key);
            goto done;
        }
        const char *k = PyUnicode_AsUTF8AndSize(key, NULL);
        if (k == NULL)
            goto done;
        int which = -1;
        for (int i = 0; goal_keys[i] != NULL; i++) {
            if (strcmp(k, goal_keys[i]) == 0) {
                which = i;
                break;
            }
        }
        char nm[64];
        snprintf(nm, sizeof nm, "goal %zd: %s", gi, k);
        long iv;
        int t;
        switch (which) {
        case 0: /* bone */
            if (parse_index(func, nm, val, &iv) < 0)
                goto done;
            if (iv < 0 || (size_t)iv >= self->n_bones) {
                PyErr_Format(PyExc_ValueError, "%s(): goal %zd: bone %ld out of range (the "
                             "skeleton has %zu bones)", func, gi, iv, self->n_bones);
                goto done;
            }
            g->bone = (int)iv;
            have_bone = 1;
            break;
        case 2: /* chain */
            if (parse_index(func, nm, val, &iv) < 0)
                goto done;
            if (iv < 0 || iv > INT_MAX) {
                PyErr_Format(PyExc_ValueError, "%s(): goal %zd: chain must be >= 0 (0: up to the "
                             "root), not %ld", func, gi, iv);
                goto done;
            }
            g->chain_count = (int)iv;
            break;
        case 1: case 4: case 6: case 8: /* tail, rotation, pole, stretch */
            t = PyObject_IsTrue(val);
            if (t < 0)
                goto done;
            if (which == 1)
                g->use_tail = t;
            else if (which == 4)
                g->use_rotation = t;
            else if (which == 6)
                g->use_pole = t;
            else
                g->use_stretch = t;
            break;
        case 3: case 5: case 7: case 9: { /* weight, orient_weight, pole_angle, influence */
            double x;
            if (parse_double(func, nm, val, &x) < 0)
                goto done;
            if (which == 3 || which == 5) {
                if (!(x > 0.0)) {
                    PyErr_Format(PyExc_ValueError, "%s(): goal %zd: %s must be > 0", func, gi, k);
                    goto done;
                }
                if (which == 3)
                    g->weight = x;
                else
                    g->orient_weight = x;
            } else if (which == 7) {
                g->pole_angle = x;
            } else {
                if (!(x >= 0.0 && x <= 1.0)) {
                    PyErr_Format(PyExc_ValueError, "%s(): goal %zd: influence must be in [0, 1]",
                                 func, gi);
                    goto done;
                }
                g->influence = x;
            }
            break;
        }
        default:
            PyErr_Format(PyExc_ValueError, "%s(): goal %zd: unknown key %R (known: bone, tail, "
                         "chain, weight, rotation, orient_weight, pole, pole_angle, stretch, "
                         "influence)", func, gi, key);
            goto done;
        }
    }
    if (!have_bone) {
        PyErr_Format(PyExc_ValueError, "%s(): goal %zd: missing required key 'bone'", func, gi);
        goto done;
    }
    ret = 0;
done:
    Py_DECREF(d);
    return ret;
}

/* Parse the goals and find (or build) their workspace. On success *slot_out is the cache slot;
 * *goals_out / *n_out may point to the stack array `stack` or a PyMem array the caller frees
 * with free_goals(). */
static int skel_get_workspace(const char *func, SkeletonObject *self, PyObject *goals_o,
                              skel_ik_slot **slot_out)
{
    Py_ssize_t ng;
    PyObject *seq = get_seq(func, "goals", goals_o, -1, &ng);
    if (seq == NULL)
        return -1;
    if (ng == 0) {
        Py_DECREF(seq);
        PyErr_Format(PyExc_ValueError, "%s(): goals is empty: give at least one goal", func);
        return -1;
    }
    mr_ik_goal stack[SKEL_GOALS_STACK];
    mr_ik_goal *goals = stack;
    int ret = -1;
    if (ng > SKEL_GOALS_STACK) {
        goals = PyMem_Calloc((size_t)ng, sizeof *goals);
        if (goals == NULL) {
            PyErr_NoMemory();
            goto done;
        }
    }
    for (Py_ssize_t i = 0; i < ng; i++) {
        PyObject *d = PySequence_GetItem(seq, i);
        if (d == NULL)
            goto done;
        int rc = parse_goal(func, self, i, d, &goals[i]);
        Py_DECREF(d);
        if (rc < 0)
            goto done;
    }
    /* Look up the cache. */
    skel_ik_slot *hit = NULL, *victim = &self->cache[0];
    for (int s = 0; s < SKEL_IK_CACHE; s++) {
        skel_ik_slot *sl = &self->cache[s];
        if (sl->ik != NULL && sl->n_goals == (size_t)ng) {
            int same = 1;
            for (Py_ssize_t i = 0; i < ng && same; i++)
                same = goal_equal(&sl->goals[i], &goals[i]);
            if (same) {
                hit = sl;
                break;
            }
        }
        if (sl->ik == NULL || (victim->ik != NULL && sl->last_use < victim->last_use))
            victim = sl;
    }
    if (hit == NULL) {
        mr_ik *ik = NULL;
        size_t bad = 0;
        mr_status st = mr_ik_create(self->skel, (size_t)ng, goals, &ik, &bad);
        if (st != MR_OK) {
            char detail[256], lbl[160];
            if (st == MR_ERR_ZERO && bad < (size_t)ng)
                snprintf(detail, sizeof detail, "goal %zu (%s): its chain has no free DOF (every "
                         "bone in it fixed or fully locked, or a head goal on a root bone); "
                         "call set_joint() on the chain's bones", bad,
                         bone_label(self, (size_t)goals[bad].bone, lbl, sizeof lbl));
            else if (bad < (size_t)ng)
                snprintf(detail, sizeof detail, "goal %zu", bad);
            else
                detail[0] = '\0';
            raise_status(func, st, detail);
            goto done;
        }
        mr_ik_goal *copy = PyMem_Calloc((size_t)ng, sizeof *copy);
        double *gerr = PyMem_Calloc(2 * (size_t)ng, sizeof *gerr);
        if (copy == NULL || gerr == NULL) {
            mr_ik_destroy(ik);
            PyMem_Free(copy);
            PyMem_Free(gerr);
            PyErr_NoMemory();
            goto done;
        }
        memcpy(copy, goals, (size_t)ng * sizeof *copy);
        ik_slot_clear(victim);
        victim->ik = ik;
        victim->goals = copy;
        victim->n_goals = (size_t)ng;
        victim->goal_err = gerr;
        hit = victim;
    }
    hit->last_use = ++self->use_clock;
    *slot_out = hit;
    ret = 0;
done:
    if (goals != stack)
        PyMem_Free(goals);
    Py_DECREF(seq);
    return ret;
}

/* Options shared by solve() and solve_frames(). prefer_view is filled (and must be released by
 * the caller when *have_prefer) when prefer is a pose buffer. */
static int parse_opts(const char *func, SkeletonObject *self, PyObject *method_o, double tol,
                      double tol_orient, int max_iter, PyObject *prefer_o, double prefer_weight,
                      int restarts, double time_cap, mr_ik_opts *o, Py_buffer *prefer_view,
                      int *have_prefer)
{
    *o = mr_ik_opts_default();
    *have_prefer = 0;
    if (method_o != NULL && parse_choice(func, "method", method_o, solver_names, &o->method) < 0)
        return -1;
    if (!(isfinite(tol) && tol > 0.0)) {
        PyErr_Format(PyExc_ValueError, "%s(): tol must be finite and > 0", func);
        return -1;
    }
    if (!isfinite(tol_orient)) {
        PyErr_Format(PyExc_ValueError, "%s(): tol_orient must be finite", func);
        return -1;
    }
    if (max_iter < 1) {
        PyErr_Format(PyExc_ValueError, "%s(): max_iter must be >= 1, not %d", func, max_iter);
        return -1;
    }
    if (!(isfinite(prefer_weight) && prefer_weight >= 0.0)) {
        PyErr_Format(PyExc_ValueError, "%s(): prefer_weight must be finite and >= 0", func);
        return -1;
    }
    if (restarts < 0) {
        PyErr_Format(PyExc_ValueError, "%s(): restarts must be >= 0, not %d", func, restarts);
        return -1;
    }
    if (!(isfinite(time_cap) && time_cap >= 0.0)) {
        PyErr_Format(PyExc_ValueError, "%s(): time_cap must be finite and >= 0", func);
        return -1;
    }
    o->tol = tol;
    o->tol_orient = tol_orient;
    o->max_iter = max_iter;
    o->prefer_weight = prefer_weight;
    o->restarts = restarts;
    o->time_cap = time_cap;
    o->prefer = MR_IK_PREFER_NONE;
    if (prefer_o == NULL || prefer_o == Py_None)
        return 0;
    if (PyUnicode_Check(prefer_o)) {
        static const char *const names[] = {"none", "rest", "previous", NULL};
        int k;
        if (parse_choice(func, "prefer", prefer_o, names, &k) < 0)
            return -1;
        o->prefer = k == 0 ? MR_IK_PREFER_NONE : k == 1 ? MR_IK_PREFER_REST
                                                        : MR_IK_PREFER_PREVIOUS;
        return 0;
    }
    if (get_pose_buffer(func, "prefer", self, prefer_o, prefer_view, 0) < 0)
        return -1;
    *have_prefer = 1;
    o->prefer = MR_IK_PREFER_POSE;
    o->prefer_pose = (const double *)prefer_view->buf;
    return 0;
}

/* Targets of one frame failed the core's check: name the goal. */
static PyObject *raise_targets(const char *func, mr_status st, const char *where, size_t goal)
{
    char detail[320];
    snprintf(detail, sizeof detail, "%sgoal %zu (position, orientation quaternion and pole must "
             "be finite; the orientation unit when 'rotation' is set)", where, goal);
    return raise_status(func, st, detail);
}

/* --- solve() ------------------------------------------------------------------------------ */

static PyObject *Skeleton_solve(SkeletonObject *self, PyObject *args, PyObject *kwds)
{
    static const char *func = "Skeleton.solve";
    static char *kwlist[] = {"goals", "targets", "pose", "method", "tol", "max_iter", "prefer",
                             "prefer_weight", "restarts", "seed", "tol_orient", "time_cap",
                             NULL};
    PyObject *goals_o, *targets_o, *pose_o = Py_None, *method_o = NULL, *prefer_o = NULL;
    double tol = 1e-5, prefer_weight = 0.1, tol_orient = 0.0, time_cap = 0.0;
    int max_iter = 100, restarts = 0;
    unsigned long long seed = 0;
    PyObject *seed_o = NULL;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OO|O$OdiOdiOdd:solve", kwlist, &goals_o,
                                     &targets_o, &pose_o, &method_o, &tol, &max_iter, &prefer_o,
                                     &prefer_weight, &restarts, &seed_o, &tol_orient, &time_cap))
        return NULL;
    if (seed_o) {
        /* not the "K" format: it wraps a negative seed silently modulo 2^64 */
        if (!PyLong_Check(seed_o)) {
            PyErr_Format(PyExc_TypeError, "%s(): seed must be an int", func);
            return NULL;
        }
        seed = PyLong_AsUnsignedLongLong(seed_o);
        if (seed == (unsigned long long)-1 && PyErr_Occurred()) {
            PyErr_Clear();
            PyErr_Format(PyExc_ValueError, "%s(): seed must be an int in [0, 2**64)", func);
            return NULL;
        }
    }
    if (check_not_busy(func, self, 0) < 0)
        return NULL;
    marey_state *st = skel_state((PyObject *)self);
    if (st == NULL)
        return NULL;
    mr_ik_opts opts;
    Py_buffer prefer_view, tv, pv, rv;
    int have_prefer = 0, have_t = 0, have_r = 0;
    PyObject *result = NULL, *pose_arr = NULL;
    skel_ik_slot *slot;
    if (parse_opts(func, self, method_o, tol, tol_orient, max_iter, prefer_o, prefer_weight,
                   restarts, time_cap, &opts, &prefer_view, &have_prefer) < 0)
        return NULL;
    opts.seed = (uint64_t)seed;
    if (skel_get_workspace(func, self, goals_o, &slot) < 0)
        goto done;
    const size_t ng = slot->n_goals;
    size_t tcount;
    if (get_f64_buffer(func, "targets", targets_o, &tv, MR_IK_TARGET_STRIDE, &tcount, 0) < 0)
        goto done;
    have_t = 1;
    if (tcount != ng) {
        PyErr_Format(PyExc_ValueError, "%s(): targets must hold %zu goals x %d = %zu numbers, not "
                     "%zu", func, ng, MR_IK_TARGET_STRIDE, ng * MR_IK_TARGET_STRIDE,
                     tcount * MR_IK_TARGET_STRIDE);
        goto done;
    }
    size_t bad = 0;
    mr_status s = mr_ik_check_targets(slot->ik, (const double *)tv.buf, &bad);
    if (s != MR_OK) {
        raise_targets(func, s, "targets: ", bad);
        goto done;
    }
    /* The result pose starts as a copy of the starting pose and is solved in place. */
    pose_arr = new_f64_array(st, (Py_ssize_t)(self->n_bones * MR_POSE_STRIDE));
    if (pose_arr == NULL)
        goto done;
    size_t cnt;
    if (get_f64_buffer(func, "pose", pose_arr, &rv, MR_POSE_STRIDE, &cnt, 1) < 0)
        goto done;
    have_r = 1;
    if (pose_o == Py_None) {
        double *p = (double *)rv.buf;
        for (size_t b = 0; b < self->n_bones; b++) {
            p[b * MR_POSE_STRIDE + 3] = 1.0;
            p[b * MR_POSE_STRIDE + 7] = p[b * MR_POSE_STRIDE + 8] = p[b * MR_POSE_STRIDE + 9] = 1.0;
        }
    } else {
        if (get_pose_buffer(func, "pose", self, pose_o, &pv, 0) < 0)
            goto done;
        memcpy(rv.buf, pv.buf, self->n_bones * MR_POSE_STRIDE * sizeof(double));
        PyBuffer_Release(&pv);
    }
    mr_ik_result r;
    s = mr_ik_solve(slot->ik, (const double *)tv.buf, (double *)rv.buf, &opts, &r,
                    slot->goal_err);
    if (s != MR_OK) {
        raise_status(func, s, NULL);
        goto done;
    }
    PyBuffer_Release(&rv);
    have_r = 0;

    PyObject *errs = PyTuple_New((Py_ssize_t)ng);
    if (errs == NULL)
        goto done;
    for (size_t g = 0; g < ng; g++) {
        PyObject *e = Py_BuildValue("(dd)", slot->goal_err[2 * g], slot->goal_err[2 * g + 1]);
        if (e == NULL) {
            Py_DECREF(errs);
            goto done;
        }
        PyTuple_SetItem(errs, (Py_ssize_t)g, e);
    }
    PyTypeObject *rt = (PyTypeObject *)st->result_type;
    allocfunc alloc = (allocfunc)PyType_GetSlot(rt, Py_tp_alloc);
    SolveResultObject *ro = (SolveResultObject *)alloc(rt, 0);
    if (ro == NULL) {
        Py_DECREF(errs);
        goto done;
    }
    ro->pose = pose_arr;
    pose_arr = NULL;
    ro->goal_errors = errs;
    ro->converged = (char)(r.converged != 0);
    ro->iterations = r.iterations;
    ro->attempts = r.attempts;
    ro->position_error = r.pos_err;
    ro->orientation_error = r.orient_err;
    result = (PyObject *)ro;
done:
    if (have_prefer)
        PyBuffer_Release(&prefer_view);
    if (have_t)
        PyBuffer_Release(&tv);
    if (have_r)
        PyBuffer_Release(&rv);
    Py_XDECREF(pose_arr);
    return result;
}

/* --- solve_frames() ----------------------------------------------------------------------- */

static PyObject *Skeleton_solve_frames(SkeletonObject *self, PyObject *args, PyObject *kwds)
{
    static const char *func = "Skeleton.solve_frames";
    static char *kwlist[] = {"goals", "targets", "base", "out", "out_pose", "stats", "method",
                             "tol", "max_iter", "prefer", "prefer_weight", "tol_orient", NULL};
    PyObject *goals_o, *targets_o, *base_o, *out_o = Py_None, *out_pose_o = Py_None,
             *stats_o = Py_None, *method_o = NULL, *prefer_o = NULL;
    double tol = 1e-5, prefer_weight = 0.1, tol_orient = 0.0;
    int max_iter = 100;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOO|O$OOOdiOdd:solve_frames", kwlist, &goals_o,
                                     &targets_o, &base_o, &out_o, &out_pose_o, &stats_o,
                                     &method_o, &tol, &max_iter, &prefer_o, &prefer_weight,
                                     &tol_orient))
        return NULL;
    if (check_not_busy(func, self, 0) < 0)
        return NULL;
    marey_state *st = skel_state((PyObject *)self);
    if (st == NULL)
        return NULL;
    if (prefer_o == NULL) {
        prefer_o = PyUnicode_FromString("previous");
        if (prefer_o == NULL)
            return NULL;
    } else {
        Py_INCREF(prefer_o);
    }
    const size_t n = self->n_bones;
    mr_ik_opts opts;
    Py_buffer prefer_view, tv, bv, ov, opv, sv;
    int have_prefer = 0, have_t = 0, have_b = 0, have_o = 0, have_op = 0, have_s = 0;
    PyObject *result = NULL, *out_res = NULL;
    skel_ik_slot *slot;
    if (parse_opts(func, self, method_o, tol, tol_orient, max_iter, prefer_o, prefer_weight, 0,
                   0.0, &opts, &prefer_view, &have_prefer) < 0)
        goto done;
    if (skel_get_workspace(func, self, goals_o, &slot) < 0)
        goto done;
    const size_t ng = slot->n_goals;
    size_t nf, nb;
    if (get_f64_buffer(func, "targets", targets_o, &tv, ng * MR_IK_TARGET_STRIDE, &nf, 0) < 0)
        goto done;
    have_t = 1;
    if (nf == 0) {
        PyErr_Format(PyExc_ValueError, "%s(): targets holds no frame (it must hold frames x %zu "
                     "goals x %d numbers)", func, ng, MR_IK_TARGET_STRIDE);
        goto done;
    }
    if (get_f64_buffer(func, "base", base_o, &bv, n * MR_POSE_STRIDE, &nb, 0) < 0)
        goto done;
    have_b = 1;
    if (nb != 1 && nb != nf) {
        PyErr_Format(PyExc_ValueError, "%s(): base must hold one pose (%zu numbers) or one per "
                     "frame (%zu x %zu), not %zu poses", func, n * MR_POSE_STRIDE, nf,
                     n * MR_POSE_STRIDE, nb);
        goto done;
    }
    if (get_out_buffer(func, st, out_o, &ov, n * 4, nf, &out_res) < 0)
        goto done;
    have_o = 1;
    size_t cnt;
    if (out_pose_o != Py_None) {
        if (get_f64_buffer(func, "out_pose", out_pose_o, &opv, n * MR_POSE_STRIDE, &cnt, 1) < 0)
            goto done;
        have_op = 1;
        if (cnt != nf) {
            PyErr_Format(PyExc_ValueError, "%s(): out_pose must hold frames x n_bones x %d = %zu "
                         "numbers, not %zu", func, MR_POSE_STRIDE, nf * n * MR_POSE_STRIDE,
                         cnt * n * MR_POSE_STRIDE);
            goto done;
        }
    }
    if (stats_o != Py_None) {
        if (get_f64_buffer(func, "stats", stats_o, &sv, MR_IK_STATS_STRIDE, &cnt, 1) < 0)
            goto done;
        have_s = 1;
        if (cnt != nf) {
            PyErr_Format(PyExc_ValueError, "%s(): stats must hold frames x %d = %zu numbers, not "
                         "%zu", func, MR_IK_STATS_STRIDE, nf * MR_IK_STATS_STRIDE,
                         cnt * MR_IK_STATS_STRIDE);
            goto done;
        }
    }
    /* No output may alias an input or another output: the core reads and writes them in one
     * pass. */
    {
        const Py_buffer *ins[3] = {&tv, &bv, have_prefer ? &prefer_view : NULL};
        const Py_buffer *outs[3] = {&ov, have_op ? &opv : NULL, have_s ? &sv : NULL};
        static const char *const out_names[3] = {"out", "out_pose", "stats"};
        static const char *const in_names[3] = {"targets", "base", "prefer"};
        for (int a = 0; a < 3; a++) {
            if (outs[a] == NULL)
                continue;
            for (int b = 0; b < 3; b++) {
                if (ins[b] != NULL && buffers_overlap(outs[a], ins[b])) {
                    PyErr_Format(PyExc_ValueError, "%s(): %s must not overlap %s", func,
                                 out_names[a], in_names[b]);
                    goto done;
                }
                if (b > a && outs[b] != NULL && buffers_overlap(outs[a], outs[b])) {
                    PyErr_Format(PyExc_ValueError, "%s(): %s must not overlap %s", func,
                                 out_names[a], out_names[b]);
                    goto done;
                }
            }
        }
    }
    mr_ik_summary sum;
    size_t bad_frame = 0;
    mr_status s;
    self->busy = 1;
    Py_BEGIN_ALLOW_THREADS
    s = mr_ik_solve_frames(slot->ik, nf, (const double *)tv.buf, nb, (const double *)bv.buf,
                           (double *)ov.buf, have_op ? (double *)opv.buf : NULL,
                           have_s ? (double *)sv.buf : NULL, &opts, &sum, &bad_frame);
    Py_END_ALLOW_THREADS
    self->busy = 0;
    if (s != MR_OK) {
        /* Name what failed: a frame's targets (which goal) or its base pose (which bone). */
        size_t bad = 0;
        char where[64], lbl[160], detail[256];
        snprintf(where, sizeof where, "targets frame %zu, ", bad_frame);
        if (bad_frame < nf &&
            mr_ik_check_targets(slot->ik, (const double *)tv.buf +
                                              bad_frame * ng * MR_IK_TARGET_STRIDE, &bad) != MR_OK) {
            raise_targets(func, s, where, bad);
        } else if (bad_frame < nb &&
                   mr_skel_check_pose(self->skel, (const double *)bv.buf +
                                                      bad_frame * n * MR_POSE_STRIDE, &bad)
                       != MR_OK) {
            snprintf(detail, sizeof detail, "base pose %zu, %s", bad_frame,
                     bone_label(self, bad, lbl, sizeof lbl));
            raise_status(func, s, detail);
        } else {
            raise_status(func, s, NULL);
        }
        goto done;
    }
    result = Py_BuildValue("{s:n,s:n,s:d,s:d,s:d,s:O}", "frames", (Py_ssize_t)sum.frames,
                           "converged", (Py_ssize_t)sum.converged, "max_position_error",
                           sum.max_pos_err, "max_orientation_error", sum.max_orient_err,
                           "mean_iterations", sum.mean_iterations, "out", out_res);
done:
    Py_DECREF(prefer_o);
    if (have_prefer)
        PyBuffer_Release(&prefer_view);
    if (have_t)
        PyBuffer_Release(&tv);
    if (have_b)
        PyBuffer_Release(&bv);
    if (have_o)
        PyBuffer_Release(&ov);
    if (have_op)
        PyBuffer_Release(&opv);
    if (have_s)
        PyBuffer_Release(&sv);
    Py_XDECREF(out_res);
    return result;
}

/* --- attributes and type specs ------------------------------------------------------------ */

static PyObject *Skeleton_get_n_bones(SkeletonObject *self, void *Py_UNUSED(c))
{
    return PyLong_FromSize_t(self->skel ? self->n_bones : 0);
}

static PyObject *Skeleton_get_n_dofs(SkeletonObject *self, void *Py_UNUSED(c))
{
    return PyLong_FromSize_t(self->skel ? mr_skel_dof_count(self->skel) : 0);
}

static PyObject *Skeleton_get_names(SkeletonObject *self, void *Py_UNUSED(c))
{
    if (self->names == NULL)
        Py_RETURN_NONE;
    Py_INCREF(self->names);
    return self->names;
}

static PyObject *Skeleton_repr(SkeletonObject *self)
{
    char buf[96];
    snprintf(buf, sizeof buf, "<_marey.Skeleton n_bones=%zu n_dofs=%zu>",
             self->skel ? self->n_bones : 0, self->skel ? mr_skel_dof_count(self->skel) : 0);
    return PyUnicode_FromString(buf);
}

static PyGetSetDef Skeleton_getset[] = {
    {"n_bones", (getter)Skeleton_get_n_bones, NULL, "number of bones", NULL},
    {"n_dofs", (getter)Skeleton_get_n_dofs, NULL, "number of degrees of freedom (see dofs())",
     NULL},
    {"names", (getter)Skeleton_get_names, NULL, "bone names given to the constructor, or None",
     NULL},
    {NULL, NULL, NULL, NULL, NULL}
};

static PyMethodDef Skeleton_methods[] = {
    {"set_joint", (PyCFunction)(void (*)(void))Skeleton_set_joint, METH_VARARGS | METH_KEYWORDS,
     "set_joint(bone, kind='spherical', *, axis, lock, limits, limit_model, stiffness, stretch)"},
    {"dofs", (PyCFunction)Skeleton_dofs, METH_NOARGS,
     "dofs() -> ((bone, kind, axis), ...) in Jacobian column order"},
    {"rest_pose", (PyCFunction)Skeleton_rest_pose, METH_NOARGS,
     "rest_pose() -> array('d') of n_bones x 10 (identity basis)"},
    {"fk", (PyCFunction)(void (*)(void))Skeleton_fk, METH_VARARGS | METH_KEYWORDS,
     "fk(pose, out=None) -> n_bones x 16 pose matrices"},
    {"heads", (PyCFunction)(void (*)(void))Skeleton_heads, METH_VARARGS | METH_KEYWORDS,
     "heads(pose, out=None) -> n_bones x 3"},
    {"tails", (PyCFunction)(void (*)(void))Skeleton_tails, METH_VARARGS | METH_KEYWORDS,
     "tails(pose, out=None) -> n_bones x 3"},
    {"fk_batch", (PyCFunction)(void (*)(void))Skeleton_fk_batch, METH_VARARGS | METH_KEYWORDS,
     "fk_batch(poses, out=None) -> N x n_bones x 16 (GIL released)"},
    {"jacobian", (PyCFunction)(void (*)(void))Skeleton_jacobian, METH_VARARGS | METH_KEYWORDS,
     "jacobian(pose, effectors, *, tail=True, orientation=False, out=None) -> rows x n_dofs"},
    {"solve", (PyCFunction)(void (*)(void))Skeleton_solve, METH_VARARGS | METH_KEYWORDS,
     "solve(goals, targets, pose=None, *, method='sdls', ...) -> SolveResult"},
    {"solve_frames", (PyCFunction)(void (*)(void))Skeleton_solve_frames,
     METH_VARARGS | METH_KEYWORDS,
     "solve_frames(goals, targets, base, out=None, *, ...) -> dict (GIL released)"},
    {NULL, NULL, 0, NULL}
};

static PyType_Slot Skeleton_slots[] = {
    {Py_tp_doc, "Skeleton(parents, rest, lengths, *, connected=None, inherit_rotation=None, "
                "inherit_scale=None, local_location=None, names=None)\n\n"
                "A bone tree built once from arrays and solved many times (see _marey.pyi)."},
    {Py_tp_new, PyType_GenericNew},
    {Py_tp_init, Skeleton_init},
    {Py_tp_dealloc, Skeleton_dealloc},
    {Py_tp_repr, Skeleton_repr},
    {Py_tp_methods, Skeleton_methods},
    {Py_tp_getset, Skeleton_getset},
    {0, NULL}
};

static PyType_Spec Skeleton_spec = {
    "_marey.Skeleton", sizeof(SkeletonObject), 0, Py_TPFLAGS_DEFAULT, Skeleton_slots
};

static void SolveResult_dealloc(SolveResultObject *self)
{
    PyTypeObject *tp = Py_TYPE((PyObject *)self);
    Py_XDECREF(self->pose);
    Py_XDECREF(self->goal_errors);
    freefunc tp_free = (freefunc)PyType_GetSlot(tp, Py_tp_free);
    tp_free(self);
    Py_DECREF(tp);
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
    {Py_tp_doc, "The result of Skeleton.solve() (read-only)."},
    {Py_tp_dealloc, SolveResult_dealloc},
    {Py_tp_repr, SolveResult_repr},
    {Py_tp_members, SolveResult_members},
    {0, NULL}
};

static PyType_Spec SolveResult_spec = {
    "_marey.SolveResult", sizeof(SolveResultObject), 0,
    Py_TPFLAGS_DEFAULT | Py_TPFLAGS_DISALLOW_INSTANTIATION, SolveResult_slots
};

/* A tuple of str from a NULL-terminated table. */
static PyObject *tuple_from_names(const char *const *names)
{
    Py_ssize_t n = 0;
    while (names[n] != NULL)
        n++;
    PyObject *t = PyTuple_New(n);
    if (t == NULL)
        return NULL;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *s = PyUnicode_FromString(names[i]);
        if (s == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SetItem(t, i, s);
    }
    return t;
}

/* Adds the Skeleton type and the skeleton constants to the module; -1 with an exception set on
 * failure. */
static int skeleton_exec(PyObject *module)
{
    marey_state *st = get_state(module);
    for (int i = 0; i < MR_IK_METHOD_COUNT; i++) {
        solver_names[i] = mr_ik_method_name(i);
        if (solver_names[i] == NULL) {
            PyErr_SetString(PyExc_SystemError, "_marey: mr_ik_method_name() has a gap");
            return -1;
        }
    }
    solver_names[MR_IK_METHOD_COUNT] = NULL;

    st->skeleton_type = PyType_FromModuleAndSpec(module, &Skeleton_spec, NULL);
    if (st->skeleton_type == NULL)
        return -1;
    st->result_type = PyType_FromModuleAndSpec(module, &SolveResult_spec, NULL);
    if (st->result_type == NULL)
        return -1;
    if (PyModule_AddObjectRef(module, "Skeleton", st->skeleton_type) < 0 ||
        PyModule_AddObjectRef(module, "SolveResult", st->result_type) < 0)
        return -1;
    if (PyModule_AddIntConstant(module, "POSE_STRIDE", MR_POSE_STRIDE) < 0 ||
        PyModule_AddIntConstant(module, "TARGET_STRIDE", MR_IK_TARGET_STRIDE) < 0 ||
        PyModule_AddIntConstant(module, "STATS_STRIDE", MR_IK_STATS_STRIDE) < 0)
        return -1;
    const char *const *tables[4] = {solver_names, inherit_scale_names, joint_kind_names,
                                    limit_model_names};
    const char *const tnames[4] = {"SOLVERS", "INHERIT_SCALE", "JOINT_KINDS", "LIMIT_MODELS"};
    for (int i = 0; i < 4; i++) {
        PyObject *t = tuple_from_names(tables[i]);
        if (t == NULL)
            return -1;
        if (PyModule_AddObject(module, tnames[i], t) < 0) {
            Py_DECREF(t);
            return -1;
        }
    }
    return 0;
}

/* ============================================================================================
 * 4. Module definition and init
 * ========================================================================================== */

/* The "track" family (csrc/py/track.c) until the py/ split assembles the families. */
extern PyMethodDef mrpy_track_methods[];
int mrpy_track_exec(PyObject *module);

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
    if (rotation_exec(module) < 0)
        return -1;
    if (PyModule_AddStringConstant(module, "__version__", "0.1.0") < 0)
        return -1;
    if (skeleton_exec(module) < 0)
        return -1;
    if (PyModule_AddFunctions(module, mrpy_track_methods) < 0 || mrpy_track_exec(module) < 0)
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
