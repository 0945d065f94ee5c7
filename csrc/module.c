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
 * ========================================================================================== */

typedef struct marey_state {
    PyObject *array_type;   /* array.array, for new float64 result buffers */
    PyObject *skeleton_type; /* the Skeleton heap type (section 3) */
    PyObject *result_type;   /* the SolveResult heap type (section 3) */
} marey_state;

static inline marey_state *get_state(PyObject *module)
{
    return (marey_state *)PyModule_GetState(module);
}

/* ============================================================================================
 * 2. Rotation and interpolation bindings
 * ========================================================================================== */

static PyMethodDef rotation_methods[] = {
    {NULL, NULL, 0, NULL}
};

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
