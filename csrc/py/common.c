/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * common.c -- the binding's shared helpers (declared and documented in common.h): errors from an
 * mr_status, float / int / sequence / name parsing, float64 buffers and their overlap checks,
 * tuples of results.
 */
#include "common.h"

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

/* ValueError "func(): <mr_status_str(st)>[: detail]"; always returns NULL, so callers can
 * `return mrpy_raise_status(...)`. MR_ERR_NOMEM becomes MemoryError. */
PyObject *mrpy_raise_status(const char *func, mr_status st, const char *detail)
{
    PyObject *exc = (st == MR_ERR_NOMEM) ? PyExc_MemoryError : PyExc_ValueError;
    if (detail != NULL && detail[0] != '\0')
        PyErr_Format(exc, "%s(): %s: %s", func, mr_status_str(st), detail);
    else
        PyErr_Format(exc, "%s(): %s", func, mr_status_str(st));
    return NULL;
}

/* mrpy_raise_status with the index of the failing element of a batch in the detail:
 * "func(): <status>: at element <i> of <name>". */
PyObject *mrpy_raise_status_at(const char *func, mr_status st, const char *name, size_t index)
{
    char detail[128];
    snprintf(detail, sizeof detail, "at element %zu of %s", index, name);
    return mrpy_raise_status(func, st, detail);
}

/* TypeError "func(): <what>, not <type of obj>"; `what` is a printf format (C types only). The
 * type name comes from PyType_GetName: the limited API has no tp_name and 3.11's PyErr_Format
 * has no type-name conversion. */
int mrpy_type_error(const char *func, PyObject *obj, const char *what, ...)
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
int mrpy_parse_args(const char *func, PyObject *args, PyObject *kwargs, const char *fmt,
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
int mrpy_parse_double(const char *func, const char *name, PyObject *obj, double *out)
{
    double x = PyFloat_AsDouble(obj);
    if (x == -1.0 && PyErr_Occurred()) {
        if (PyErr_ExceptionMatches(PyExc_TypeError)) {
            PyErr_Clear();
            mrpy_type_error(func, obj, "%s must be a number", name);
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
int mrpy_parse_vec(const char *func, const char *name, PyObject *obj, double *out, Py_ssize_t n)
{
    if (!PySequence_Check(obj) || PyUnicode_Check(obj) || PyBytes_Check(obj)) {
        return mrpy_type_error(func, obj, "%s must be a sequence of %zd numbers", name, n);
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
                mrpy_type_error(func, item, "%s[%zd] must be a number", name, i);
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
 * a sequence as mrpy_parse_vec gives 1; -1 on error. */
int mrpy_parse_opt_vec(const char *func, const char *name, PyObject *obj, double *out,
                       Py_ssize_t n)
{
    if (obj == NULL || obj == Py_None)
        return 0;
    return mrpy_parse_vec(func, name, obj, out, n) < 0 ? -1 : 1;
}

/* A 3x3 matrix given as 3 rows of 3 numbers (tuples, lists, mathutils.Matrix, a 3x3 numpy array),
 * stored row-major into out[9]. Nine flat numbers are deliberately not accepted: a flat list is
 * ambiguous between row- and column-major, and flat data belongs to the batch functions, whose
 * layout (row-major, 9 per matrix) is stated once. */
int mrpy_parse_mat3(const char *func, const char *name, PyObject *obj, double out[9])
{
    if (!PySequence_Check(obj) || PyUnicode_Check(obj) || PyBytes_Check(obj)) {
        return mrpy_type_error(func, obj, "%s must be 3 rows of 3 numbers", name);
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
        int rc = mrpy_parse_vec(func, row_name, row, out + 3 * r, 3);
        Py_DECREF(row);
        if (rc < 0)
            return -1;
    }
    return 0;
}

/* A name out of a NULL-terminated table (Euler orders, tangent kinds, solver names...): *out is
 * its index. TypeError if obj is not a str, ValueError listing the choices if it is unknown.
 * Names are case-sensitive, as in mathutils ('XYZ', not 'xyz'). */
int mrpy_parse_choice(const char *func, const char *name, PyObject *obj,
                      const char *const *choices, int *out)
{
    if (!PyUnicode_Check(obj)) {
        return mrpy_type_error(func, obj, "%s must be a str", name);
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

/* "XYZ" ... "ZYZ" (obj NULL: the default 'XYZ'). TypeError for a non-str, ValueError listing
 * EULER_ORDERS for an unknown name. */
int mrpy_parse_order(const char *func, PyObject *obj, mr_euler_order *order)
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
    if (mrpy_parse_choice(func, "Euler order", obj, names, &idx) < 0)
        return -1;
    *order = (mr_euler_order)idx;
    return 0;
}

/* An int argument (anything with __index__, e.g. numpy ints, not float); -1 on error. */
int mrpy_parse_index(const char *func, const char *name, PyObject *obj, long *out)
{
    PyObject *idx = PyNumber_Index(obj);
    if (idx == NULL) {
        PyErr_Clear();
        return mrpy_type_error(func, obj, "%s must be an int", name);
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
PyObject *mrpy_get_seq(const char *func, const char *name, PyObject *obj, Py_ssize_t n,
                       Py_ssize_t *len)
{
    if (!PySequence_Check(obj) || PyUnicode_Check(obj) || PyBytes_Check(obj)) {
        mrpy_type_error(func, obj, "%s must be a sequence", name);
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
int mrpy_parse_bools(const char *func, const char *name, PyObject *obj, Py_ssize_t n,
                     unsigned char *out)
{
    if (obj == NULL || obj == Py_None)
        return 0;
    PyObject *seq = mrpy_get_seq(func, name, obj, n, NULL);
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
int mrpy_get_f64_buffer(const char *func, const char *name, PyObject *obj, Py_buffer *view,
                        size_t stride, size_t *count, int writable)
{
    /* Ask for strides and format without demanding contiguity or writability, so that the
     * failures below get our message instead of the exporter's BufferError. */
    if (PyObject_GetBuffer(obj, view, PyBUF_RECORDS_RO) < 0) {
        view->obj = NULL; /* so a later PyBuffer_Release of this view is a no-op */
        PyErr_Clear();
        return mrpy_type_error(func, obj,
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
        mrpy_type_error(func, obj, "%s must be a writable buffer", name);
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
 * exception set. Its memory is reached with mrpy_get_f64_buffer(..., writable=1) like any out=. */
PyObject *mrpy_new_f64_array(mrpy_module_state *st, Py_ssize_t n)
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
int mrpy_get_out_buffer(const char *func, mrpy_module_state *st, PyObject *out, Py_buffer *view,
                        size_t stride, size_t count, PyObject **result)
{
    PyObject *obj;
    if (out == NULL || out == Py_None) {
        if (count > (size_t)PY_SSIZE_T_MAX / 8 / (stride ? stride : 1)) {
            PyErr_Format(PyExc_MemoryError, "%s(): output too large", func);
            return -1;
        }
        obj = mrpy_new_f64_array(st, (Py_ssize_t)(count * stride));
        if (obj == NULL)
            return -1;
    } else {
        obj = out;
        Py_INCREF(obj);
    }
    size_t got;
    if (mrpy_get_f64_buffer(func, "out", obj, view, 1, &got, 1) < 0) {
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
int mrpy_buffers_overlap(const Py_buffer *a, const Py_buffer *b)
{
    const char *a0 = (const char *)a->buf, *b0 = (const char *)b->buf;
    return a->len > 0 && b->len > 0 && a0 < b0 + b->len && b0 < a0 + a->len;
}

/* out may share memory with an input only when it is the very same array of the same size and
 * the core documents in-place use (`exact_ok`); any other overlap would read half-written data. */
int mrpy_check_alias(const char *func, const Py_buffer *out, const Py_buffer *in,
                     const char *in_name, int exact_ok)
{
    if (!mrpy_buffers_overlap(out, in))
        return 0;
    if (exact_ok && out->buf == in->buf && out->len == in->len)
        return 0;
    PyErr_Format(PyExc_ValueError, "%s(): out must not overlap %s%s", func, in_name,
                 exact_ok ? " (except as the same whole buffer, in place)" : "");
    return -1;
}

/* A tuple of n floats, or NULL with an exception set. */
PyObject *mrpy_tuple_from_doubles(const double *v, Py_ssize_t n)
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
PyObject *mrpy_tuple_from_mat3(const double m[9])
{
    return Py_BuildValue("((ddd)(ddd)(ddd))", m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7],
                         m[8]);
}

/* A tuple of str from a NULL-terminated table. */
PyObject *mrpy_tuple_from_names(const char *const *names)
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

/* A matrix argument that is not a rotation (MR_ERR_NOT_ROTATION): ValueError naming the argument
 * and the test it failed, with MR_ORTHO_EPS. `detail` (may be NULL) is appended as
 * mrpy_raise_status does. Other statuses go to mrpy_raise_status. */
PyObject *mrpy_raise_matrix(const char *func, mr_status st, const char *name,
                            const char *detail)
{
    if (st != MR_ERR_NOT_ROTATION)
        return mrpy_raise_status(func, st, detail);
    /* PyErr_Format has no %g: format the message in C first. */
    char msg[320];
    snprintf(msg, sizeof msg,
             "%s(): %s is not a rotation matrix (M^T M must be I within %g and det M > 0)%s%s",
             func, name, MR_ORTHO_EPS, detail ? ": " : "", detail ? detail : "");
    PyErr_SetString(PyExc_ValueError, msg);
    return NULL;
}

/* mrpy_raise_status for a failure of a scalar core call, naming the argument at fault when it
 * can be told: the core reports MR_ERR_NOT_UNIT without saying which input, so the first of
 * the `nq` quaternion arguments that fails mr_quat_check_unit is named, with its value and
 * norm. */
PyObject *mrpy_raise_scalar(const char *func, mr_status st, int nq, const char *const *names,
                            const double *const *quats)
{
    if (st == MR_ERR_NOT_UNIT) {
        for (int i = 0; i < nq; i++) {
            if (mr_quat_check_unit(quats[i]) != MR_OK) {
                const double *q = quats[i];
                char detail[160];
                snprintf(detail, sizeof detail, "%s = (%.9g, %.9g, %.9g, %.9g), |%s| = %.9g",
                         names[i], q[0], q[1], q[2], q[3], names[i], mr_quat_norm(q));
                return mrpy_raise_status(func, st, detail);
            }
        }
    }
    return mrpy_raise_status(func, st, NULL);
}
