/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * common.c -- the binding's shared helpers (declared and documented in common.h): errors from an
 * mr_status, float / int / sequence / name parsing, float64 buffers and their overlap checks,
 * tuples of results.
 */
#include "common.h"

#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

/* ValueError "func(): <mr_status_str(st)>[: detail]"; always returns NULL, so callers can
 * `return mrpy_raise_status(...)`. MR_ERR_NOMEM becomes MemoryError. */
int mrpy_add_type(PyObject *module, int slot, PyType_Spec *spec)
{
    mrpy_module_state *st = mrpy_state(module);
    PyObject *type = PyType_FromModuleAndSpec(module, spec, NULL);
    if (type == NULL)
        return -1;
    PyObject *old = st->types[slot];
    st->types[slot] = type;
    Py_XDECREF(old);
    const char *dot = strrchr(spec->name, '.');
    return PyModule_AddObjectRef(module, dot ? dot + 1 : spec->name, type);
}

PyObject *mrpy_alloc(mrpy_module_state *st, int slot)
{
    PyTypeObject *tp = (PyTypeObject *)st->types[slot];
    allocfunc alloc = (allocfunc)PyType_GetSlot(tp, Py_tp_alloc);
    return alloc(tp, 0);
}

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
    if (!PyErr_ExceptionMatches(PyExc_TypeError))
        return 0;
    /* CPython words its messages "f() takes at most 2 arguments (3 given)" or "'x' is an
     * invalid keyword argument for f()": both become "f(): ..." like every other message. */
    PyObject *type, *value, *tb, *rest = NULL;
    PyErr_Fetch(&type, &value, &tb);
    PyErr_NormalizeException(&type, &value, &tb);
    PyObject *msg = value ? PyObject_Str(value) : NULL;
    PyObject *prefix = PyUnicode_FromFormat("%s() ", func);
    if (msg != NULL && prefix != NULL) {
        Py_ssize_t starts = PyUnicode_Tailmatch(msg, prefix, 0, PY_SSIZE_T_MAX, -1);
        if (starts == 1)
            rest = PyUnicode_Substring(msg, PyUnicode_GetLength(prefix), PY_SSIZE_T_MAX);
        else if (starts == 0)
            rest = Py_NewRef(msg);
    }
    if (rest != NULL) {
        PyErr_Format(PyExc_TypeError, "%s(): %U", func, rest);
        Py_XDECREF(type);
        Py_XDECREF(value);
        Py_XDECREF(tb);
    } else {
        PyErr_Clear();
        PyErr_Restore(type, value, tb);
    }
    Py_XDECREF(rest);
    Py_XDECREF(prefix);
    Py_XDECREF(msg);
    return 0;
}

/* PyFloat_AsDouble with the module's errors: TypeError "func(): <name> must be a number" for a
 * non-number, ValueError for an int too large for a double (CPython's OverflowError carries no
 * function name). Other exceptions (raised by the object's own __float__) pass through. */
static int as_double(const char *func, const char *name, PyObject *obj, double *out)
{
    double x = PyFloat_AsDouble(obj);
    if (x == -1.0 && PyErr_Occurred()) {
        if (PyErr_ExceptionMatches(PyExc_TypeError)) {
            PyErr_Clear();
            mrpy_type_error(func, obj, "%s must be a number", name);
        } else if (PyErr_ExceptionMatches(PyExc_OverflowError)) {
            PyErr_Clear();
            PyErr_Format(PyExc_ValueError, "%s(): %s is too large for a float", func, name);
        }
        return -1;
    }
    *out = x;
    return 0;
}

int mrpy_parse_double(const char *func, const char *name, PyObject *obj, double *out)
{
    double x = 0.0;
    if (as_double(func, name, obj, &x) < 0)
        return -1;
    if (!isfinite(x)) {
        PyErr_Format(PyExc_ValueError, "%s(): %s must be finite", func, name);
        return -1;
    }
    *out = x;
    return 0;
}

int mrpy_parse_number(const char *func, const char *name, PyObject *obj, double *out)
{
    return as_double(func, name, obj, out);
}

/* len(obj) of a sequence, or -1: a __len__ that returns no valid size (too large, negative, not
 * an int) is the caller's ValueError / TypeError naming the function, not CPython's bare
 * OverflowError. An exception the object's own __len__ raises passes through. */
static Py_ssize_t seq_len(const char *func, const char *name, PyObject *obj)
{
    Py_ssize_t len = PySequence_Size(obj);
    if (len >= 0)
        return len;
    if (PyErr_ExceptionMatches(PyExc_OverflowError) || PyErr_ExceptionMatches(PyExc_ValueError)) {
        PyErr_Clear();
        PyErr_Format(PyExc_ValueError, "%s(): %s has no valid length (its __len__ is not a size "
                     "in [0, 2**63))", func, name);
    } else if (PyErr_ExceptionMatches(PyExc_TypeError)) {
        PyErr_Clear();
        PyErr_Format(PyExc_TypeError, "%s(): %s has no valid length (its __len__ does not "
                     "return an int)", func, name);
    }
    return -1;
}

/* The item i of a tuple snapshot as a finite double, named "<name>[i]". */
static int parse_item(const char *func, const char *name, PyObject *tuple, Py_ssize_t i,
                      double *out)
{
    char item_name[80];
    snprintf(item_name, sizeof item_name, "%s[%zd]", name, i);
    return mrpy_parse_double(func, item_name, PyTuple_GetItem(tuple, i), out);
}

int mrpy_parse_vec(const char *func, const char *name, PyObject *obj, double *out, Py_ssize_t n)
{
    if (!PySequence_Check(obj) || PyUnicode_Check(obj) || PyBytes_Check(obj)) {
        return mrpy_type_error(func, obj, "%s must be a sequence of %zd numbers", name, n);
    }
    Py_ssize_t len = seq_len(func, name, obj);
    if (len < 0)
        return -1;
    if (len != n) {
        PyErr_Format(PyExc_ValueError, "%s(): %s must have %zd components, not %zd", func, name, n,
                     len);
        return -1;
    }
    PyObject *items = mrpy_snapshot(func, name, obj, n);
    if (items == NULL)
        return -1;
    int rc = 0;
    for (Py_ssize_t i = 0; i < n && rc == 0; i++)
        rc = parse_item(func, name, items, i, &out[i]);
    Py_DECREF(items);
    return rc;
}

int mrpy_parse_opt_vec(const char *func, const char *name, PyObject *obj, double *out,
                       Py_ssize_t n)
{
    if (obj == NULL || obj == Py_None)
        return 0;
    return mrpy_parse_vec(func, name, obj, out, n) < 0 ? -1 : 1;
}

double *mrpy_alloc_doubles(const char *func, const char *name, size_t n)
{
    if (n > (size_t)PY_SSIZE_T_MAX / sizeof(double)) {
        PyErr_Format(PyExc_MemoryError, "%s(): %s is too long (%zu numbers)", func, name, n);
        return NULL;
    }
    double *buf = PyMem_Malloc(n ? n * sizeof(double) : 1);
    if (buf == NULL)
        PyErr_Format(PyExc_MemoryError, "%s(): no memory for %s (%zu numbers)", func, name, n);
    return buf;
}

int mrpy_parse_vec_alloc(const char *func, const char *name, PyObject *obj, double **out,
                         Py_ssize_t *n)
{
    *out = NULL;
    if (!PySequence_Check(obj) || PyUnicode_Check(obj) || PyBytes_Check(obj))
        return mrpy_type_error(func, obj, "%s must be a sequence of numbers", name);
    Py_ssize_t len = seq_len(func, name, obj);
    if (len < 0)
        return -1;
    if (len == 0) {
        PyErr_Format(PyExc_ValueError, "%s(): %s must not be empty", func, name);
        return -1;
    }
    /* Allocate before reading: a sequence claiming 2**61 items fails here, at once. */
    double *buf = mrpy_alloc_doubles(func, name, (size_t)len);
    if (buf == NULL)
        return -1;
    if (mrpy_parse_vec(func, name, obj, buf, len) < 0) {
        PyMem_Free(buf);
        return -1;
    }
    *out = buf;
    *n = len;
    return 0;
}

int mrpy_parse_mat3(const char *func, const char *name, PyObject *obj, double out[9])
{
    if (!PySequence_Check(obj) || PyUnicode_Check(obj) || PyBytes_Check(obj)) {
        return mrpy_type_error(func, obj, "%s must be 3 rows of 3 numbers", name);
    }
    Py_ssize_t len = seq_len(func, name, obj);
    if (len < 0)
        return -1;
    if (len != 3) {
        PyErr_Format(PyExc_ValueError, "%s(): %s must be 3 rows of 3 numbers, not %zd rows", func,
                     name, len);
        return -1;
    }
    PyObject *rows = mrpy_snapshot(func, name, obj, 3);
    if (rows == NULL)
        return -1;
    int rc = 0;
    for (Py_ssize_t r = 0; r < 3 && rc == 0; r++) {
        char row_name[64];
        snprintf(row_name, sizeof row_name, "%s[%zd]", name, r);
        rc = mrpy_parse_vec(func, row_name, PyTuple_GetItem(rows, r), out + 3 * r, 3);
    }
    Py_DECREF(rows);
    return rc;
}

int mrpy_parse_choice(const char *func, const char *name, PyObject *obj,
                      const char *const *choices, int *out)
{
    if (!PyUnicode_Check(obj)) {
        return mrpy_type_error(func, obj, "%s must be a str", name);
    }
    Py_ssize_t len;
    const char *s = PyUnicode_AsUTF8AndSize(obj, &len);
    if (s == NULL) {
        /* A lone surrogate has no UTF-8 form: it is no known name (below) rather than a
         * UnicodeEncodeError without the function's name. */
        if (!PyErr_ExceptionMatches(PyExc_UnicodeEncodeError))
            return -1;
        PyErr_Clear();
        len = -1;
    }
    for (int i = 0; s != NULL && choices[i] != NULL; i++) {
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
    /* %A: the ASCII repr, which exists for any str (a lone surrogate included). */
    PyErr_Format(PyExc_ValueError, "%s(): unknown %s %A; expected one of %s", func, name, obj,
                 list);
    return -1;
}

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

int mrpy_parse_index(const char *func, const char *name, PyObject *obj, long *out)
{
    PyObject *idx = PyNumber_Index(obj);
    if (idx == NULL) {
        if (!PyErr_ExceptionMatches(PyExc_TypeError))
            return -1; /* raised by the object's own __index__ */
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

int mrpy_parse_int(const char *func, const char *name, PyObject *obj, int *out)
{
    long v;
    if (mrpy_parse_index(func, name, obj, &v) < 0)
        return -1;
    if (v < INT_MIN || v > INT_MAX) {
        PyErr_Format(PyExc_ValueError, "%s(): %s is out of range (%ld does not fit a C int)", func,
                     name, v);
        return -1;
    }
    *out = (int)v;
    return 0;
}

PyObject *mrpy_snapshot(const char *func, const char *name, PyObject *obj, Py_ssize_t n)
{
    if (PyTuple_Check(obj) && PyTuple_Size(obj) == n)
        return Py_NewRef(obj); /* immutable: its own snapshot */
    /* Item by item up to n, not tuple(obj): iteration of a sequence whose __getitem__ never
     * raises IndexError would not end. */
    PyObject *t = PyTuple_New(n);
    if (t == NULL) {
        PyErr_Clear();
        PyErr_Format(PyExc_MemoryError, "%s(): %s is too long (%zd items)", func, name, n);
        return NULL;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *item = PySequence_GetItem(obj, i);
        if (item == NULL) {
            if (PyErr_ExceptionMatches(PyExc_IndexError)) {
                PyErr_Clear();
                PyErr_Format(PyExc_ValueError, "%s(): %s changed length while being read (%zd "
                             "items, then no item %zd)", func, name, n, i);
            }
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SetItem(t, i, item); /* steals item */
    }
    return t;
}

PyObject *mrpy_get_seq(const char *func, const char *name, PyObject *obj, Py_ssize_t n,
                       Py_ssize_t *len)
{
    if (!PySequence_Check(obj) || PyUnicode_Check(obj) || PyBytes_Check(obj)) {
        mrpy_type_error(func, obj, "%s must be a sequence", name);
        return NULL;
    }
    Py_ssize_t got = seq_len(func, name, obj);
    if (got < 0)
        return NULL;
    if (n >= 0 && got != n) {
        PyErr_Format(PyExc_ValueError, "%s(): %s must have %zd items, not %zd", func, name, n,
                     got);
        return NULL;
    }
    PyObject *t = mrpy_snapshot(func, name, obj, got);
    if (t != NULL && len != NULL)
        *len = got;
    return t;
}

int mrpy_parse_bools(const char *func, const char *name, PyObject *obj, Py_ssize_t n,
                     unsigned char *out)
{
    if (obj == NULL || obj == Py_None)
        return 0;
    PyObject *seq = mrpy_get_seq(func, name, obj, n, NULL);
    if (seq == NULL)
        return -1;
    for (Py_ssize_t i = 0; i < n; i++) {
        int t = PyObject_IsTrue(PyTuple_GetItem(seq, i));
        if (t < 0) {
            Py_DECREF(seq);
            return -1;
        }
        out[i] = (unsigned char)t;
    }
    Py_DECREF(seq);
    return 0;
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
    if (count > (size_t)PY_SSIZE_T_MAX / 8 / (stride ? stride : 1)) {
        PyErr_Format(PyExc_MemoryError, "%s(): the output would be too large (%zu x %zu numbers)",
                     func, count, stride);
        return -1;
    }
    if (out == NULL || out == Py_None) {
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
