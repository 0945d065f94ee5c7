/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * common.h -- what every file of the binding (csrc/py/) shares: Python.h under the stable ABI,
 * the module state, the protocol of a family, and the helpers that parse arguments and raise.
 *
 * csrc/py/ is the only place that includes Python.h (tests/core/test_layout.py checks it). The
 * core (the .c files of csrc/ outside py/) sets no Python state; the binding parses, calls it,
 * and turns an mr_status into an exception whose message names the function.
 *
 * Stable ABI: Py_LIMITED_API 0x030B0000 (3.11, the first with Py_buffer in the limited API), so
 * one _marey.abi3.so loads in every Blender whose Python is 3.11 or newer.
 *
 * A family is one file csrc/py/<family>.c, one Python type or group of functions. It defines
 *     PyMethodDef mrpy_<family>_methods[];      module-level functions, NULL-terminated
 *     int mrpy_<family>_exec(PyObject *module); adds its types and constants: 0, or -1 with an
 *                                               exception set
 * and module.c lists the families (MRPY_FAMILIES) and assembles them.
 *
 * Helpers: every one takes the calling function's name (`func`, without "()") so that each
 * message starts with it: "slerp(): q0 must have 4 components, not 3". Each returns 0 (or a
 * result) on success and -1 (or NULL) with an exception set; none keeps a reference or a buffer
 * on the error path. Exception kinds: TypeError when the Python type is wrong (not a sequence,
 * not a number, not a float64 buffer, a read-only out buffer), ValueError when the value is
 * wrong (NaN/inf, wrong length, unknown name, non-contiguous buffer, an mr_status from the core),
 * MemoryError when a size does not fit in memory.
 */
#ifndef MAREY_PY_COMMON_H
#define MAREY_PY_COMMON_H

#ifndef Py_LIMITED_API
#define Py_LIMITED_API 0x030B0000
#endif
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <stddef.h>

#include "marey.h"
#include "rotation.h" /* mr_euler_order, for mrpy_parse_order */

/* Per-module state (PEP 489 multi-phase init: no globals, so re-import and sub-interpreters
 * work). A family that makes a heap type adds its slot to the enum and creates it with
 * mrpy_add_type; module.c visits and clears every slot. */
enum {
    MRPY_TYPE_SKELETON,      /* Skeleton (skeleton.c) */
    MRPY_TYPE_IK,            /* IK (ik.c) */
    MRPY_TYPE_SOLVE_RESULT,  /* SolveResult (ik_result.c) */
    MRPY_TYPE_FRAMES_RESULT, /* FramesResult (ik_result.c) */
    MRPY_N_TYPES
};

typedef struct mrpy_module_state {
    PyObject *array_type;          /* array.array, for new float64 result buffers */
    PyObject *types[MRPY_N_TYPES]; /* the heap types of the families */
} mrpy_module_state;

static inline mrpy_module_state *mrpy_state(PyObject *module)
{
    return (mrpy_module_state *)PyModule_GetState(module);
}

/* The families (each in csrc/py/<family>.c). */
#define MRPY_DECLARE_FAMILY(family)                                                            \
    extern PyMethodDef mrpy_##family##_methods[];                                              \
    int mrpy_##family##_exec(PyObject *module);

/* One entry of a family's method table: py_<name> takes (self, args, kwargs). */
#define MRPY_FN(name, doc)                                                                     \
    {#name, (PyCFunction)(void (*)(void))py_##name, METH_VARARGS | METH_KEYWORDS, doc}

/* Creates the heap type of `spec` (PyType_FromModuleAndSpec, so its methods reach the module
 * state through PyType_GetModule), keeps it in the state's types[slot] and adds it to the
 * module under the name after the last '.' of spec->name. 0, or -1 with an exception set. */
int mrpy_add_type(PyObject *module, int slot, PyType_Spec *spec);

/* A new instance of a heap type whose instances are made in C only (tp_alloc), or NULL. */
PyObject *mrpy_alloc(mrpy_module_state *st, int slot);

/* --- errors ---------------------------------------------------------------------------------- */

/* ValueError "func(): <mr_status_str(st)>[: detail]"; always returns NULL, so callers can
 * `return mrpy_raise_status(...)`. MR_ERR_NOMEM becomes MemoryError. */
PyObject *mrpy_raise_status(const char *func, mr_status st, const char *detail);

/* mrpy_raise_status with the index of the failing element of a batch in the detail:
 * "func(): <status>: at element <i> of <name>". */
PyObject *mrpy_raise_status_at(const char *func, mr_status st, const char *name, size_t index);

/* TypeError "func(): <what>, not <type of obj>"; `what` is a printf format (C types only). The
 * type name comes from PyType_GetName: the limited API has no tp_name and 3.11's PyErr_Format
 * has no type-name conversion. */
int mrpy_type_error(const char *func, PyObject *obj, const char *what, ...);

/* A matrix argument that is not a rotation (MR_ERR_NOT_ROTATION): ValueError naming the argument
 * and the test it failed, with MR_ORTHO_EPS. `detail` (may be NULL) is appended as
 * mrpy_raise_status does. Other statuses go to mrpy_raise_status. */
PyObject *mrpy_raise_matrix(const char *func, mr_status st, const char *name,
                            const char *detail);

/* mrpy_raise_status for a failure of a scalar core call, naming the argument at fault when it
 * can be told: the core reports MR_ERR_NOT_UNIT without saying which input, so the first of
 * the `nq` quaternion arguments that fails mr_quat_check_unit is named, with its value and
 * norm. */
PyObject *mrpy_raise_scalar(const char *func, mr_status st, int nq, const char *const *names,
                            const double *const *quats);


/* --- arguments ------------------------------------------------------------------------------- */

/* PyArg_ParseTupleAndKeywords with the function name appended to `fmt` (so CPython's own
 * messages name it), its TypeErrors reworded to start with "func(): " like all others.
 * Returns 1 on success and 0 with an exception set, like PyArg_ParseTupleAndKeywords. */
int mrpy_parse_args(const char *func, PyObject *args, PyObject *kwargs, const char *fmt,
                    char **kwlist, ...);

/* One float argument: TypeError if obj is not a number (anything with __float__ or __index__),
 * ValueError if it is NaN or infinite (no function of the module takes a non-finite scalar) or
 * an int too large for a double. Exceptions raised by obj's own __float__ pass through. */
int mrpy_parse_double(const char *func, const char *name, PyObject *obj, double *out);

/* A number converted as mrpy_parse_double, but NaN and infinities pass: for values the core
 * validates itself (the IK's goals and options), so the rule lives in one place. */
int mrpy_parse_number(const char *func, const char *name, PyObject *obj, double *out);

/* An int argument (anything with __index__, e.g. numpy ints, not float): TypeError for a
 * non-int, ValueError when it does not fit a C long. */
int mrpy_parse_index(const char *func, const char *name, PyObject *obj, long *out);

/* The same for a C int (max_iter, restarts, ...): ValueError, never OverflowError. */
int mrpy_parse_int(const char *func, const char *name, PyObject *obj, int *out);

/* A fixed-length vector: any sequence (tuple, list, mathutils.Vector/Quaternion, array, numpy
 * row) of exactly n finite numbers. A str is rejected even though it is a sequence. */
int mrpy_parse_vec(const char *func, const char *name, PyObject *obj, double *out, Py_ssize_t n);

/* An optional vector: None (or a missing argument, obj == NULL) gives 0 and leaves out alone;
 * a sequence as mrpy_parse_vec gives 1; -1 on error. */
int mrpy_parse_opt_vec(const char *func, const char *name, PyObject *obj, double *out,
                       Py_ssize_t n);

/* A 3x3 matrix given as 3 rows of 3 numbers (tuples, lists, mathutils.Matrix, a 3x3 numpy array),
 * stored row-major into out[9]. Nine flat numbers are deliberately not accepted: a flat list is
 * ambiguous between row- and column-major, and flat data belongs to the batch functions, whose
 * layout (row-major, 9 per matrix) is stated once. */
int mrpy_parse_mat3(const char *func, const char *name, PyObject *obj, double out[9]);

/* A name out of a NULL-terminated table (Euler orders, tangent kinds, solver names...): *out is
 * its index. TypeError if obj is not a str, ValueError listing the choices if it is unknown.
 * Names are case-sensitive, as in mathutils ('XYZ', not 'xyz'). */
int mrpy_parse_choice(const char *func, const char *name, PyObject *obj,
                      const char *const *choices, int *out);

/* "XYZ" ... "ZYZ" (obj NULL: the default 'XYZ'). TypeError for a non-str, ValueError listing
 * EULER_ORDERS for an unknown name. */
int mrpy_parse_order(const char *func, PyObject *obj, mr_euler_order *order);

/* A tuple of exactly n items (n < 0: any length, written to *len) read from a sequence: a new
 * reference, or NULL. A str is not accepted. The items are a snapshot: a callback run while the
 * caller converts them (an item's __float__ or __index__) may mutate the sequence, not the
 * tuple. */
PyObject *mrpy_get_seq(const char *func, const char *name, PyObject *obj, Py_ssize_t n,
                       Py_ssize_t *len);

/* The snapshot alone: a tuple of obj[0] ... obj[n - 1] (ValueError if obj changed length since
 * it was measured; MemoryError naming the function if n is huge). A tuple is its own. */
PyObject *mrpy_snapshot(const char *func, const char *name, PyObject *obj, Py_ssize_t n);

/* A PyMem buffer of n doubles (freed with PyMem_Free), or NULL with MemoryError naming the
 * function when n * 8 bytes overflow or do not fit in memory. */
double *mrpy_alloc_doubles(const char *func, const char *name, size_t n);

/* A sequence of any length n >= 1 of finite numbers into a new mrpy_alloc_doubles buffer (*out,
 * NULL on failure). The buffer is allocated before any item is read, so a sequence claiming
 * 2**61 items fails at once. */
int mrpy_parse_vec_alloc(const char *func, const char *name, PyObject *obj, double **out,
                         Py_ssize_t *n);

/* n booleans (truth values) from an optional sequence; None/NULL leaves `out` as filled by the
 * caller (the default). */
int mrpy_parse_bools(const char *func, const char *name, PyObject *obj, Py_ssize_t n,
                     unsigned char *out);

/* --- buffers --------------------------------------------------------------------------------- */

/* A C-contiguous float64 buffer whose length is a multiple of `stride` (numbers per element);
 * *count receives the number of elements (length / stride; 0 is allowed). With `writable`, a
 * read-only buffer is refused. On success the caller owns `view` and must PyBuffer_Release it on
 * every path; on failure nothing is held. A numpy (n, 4) array and a flat array('d') of 4n
 * numbers are equivalent; a multi-dimensional buffer must be laid out by elements (below). */
int mrpy_get_f64_buffer(const char *func, const char *name, PyObject *obj, Py_buffer *view,
                        size_t stride, size_t *count, int writable);

/* A new array('d') of n zeros (the default result of batch functions), or NULL with an
 * exception set. Its memory is reached with mrpy_get_f64_buffer(..., writable=1) like any out=. */
PyObject *mrpy_new_f64_array(mrpy_module_state *st, Py_ssize_t n);

/* The output of a batch function: `out` (None/NULL -> a new array('d') of the right length) as a
 * writable float64 buffer of exactly count*stride numbers. On success *result is a new reference
 * to the object to return (out itself or the new array) and the caller owns `view`; on failure
 * nothing is held. */
int mrpy_get_out_buffer(const char *func, mrpy_module_state *st, PyObject *out, Py_buffer *view,
                        size_t stride, size_t count, PyObject **result);

/* Do two buffers share memory? Batch functions refuse an `out` that overlaps an input unless
 * they document in-place use. */
int mrpy_buffers_overlap(const Py_buffer *a, const Py_buffer *b);

/* out may share memory with an input only when it is the very same array of the same size and
 * the core documents in-place use (`exact_ok`); any other overlap would read half-written data. */
int mrpy_check_alias(const char *func, const Py_buffer *out, const Py_buffer *in,
                     const char *in_name, int exact_ok);

/* --- results --------------------------------------------------------------------------------- */

/* A tuple of n floats, or NULL with an exception set. */
PyObject *mrpy_tuple_from_doubles(const double *v, Py_ssize_t n);

/* A row-major 3x3 matrix as a tuple of 3 row tuples. */
PyObject *mrpy_tuple_from_mat3(const double m[9]);

/* A tuple of str from a NULL-terminated table. */
PyObject *mrpy_tuple_from_names(const char *const *names);

#endif /* MAREY_PY_COMMON_H */
