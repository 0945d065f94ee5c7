/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * module.c -- the module `_marey`: its definition, multi-phase init (PEP 489) and module state,
 * and the list of families it is assembled from. Nothing else: each family (one Python type or
 * group of functions) is csrc/py/<family>.c, following the protocol stated in common.h.
 */
#include "common.h"

/* The families, in the order they are added (a family's exec may use what an earlier one
 * added). A new family is one line here and its file; setup.py compiles every .c file of
 * csrc/py/. */
#define MRPY_FAMILIES(X)                                                                       \
    X(rotation)                                                                                \
    X(interp)                                                                                  \
    X(batch)                                                                                   \
    X(skeleton)                                                                                \
    X(ik)                                                                                      \
    X(ik_result)                                                                               \
    X(track)                                                                                   \
    X(compare)

MRPY_FAMILIES(MRPY_DECLARE_FAMILY)

static int marey_exec(PyObject *module)
{
    mrpy_module_state *st = mrpy_state(module);
    PyObject *array_mod = PyImport_ImportModule("array");
    if (array_mod == NULL)
        return -1;
    st->array_type = PyObject_GetAttrString(array_mod, "array");
    Py_DECREF(array_mod);
    if (st->array_type == NULL)
        return -1;
    if (PyModule_AddStringConstant(module, "__version__", "0.1.0") < 0)
        return -1;
#define MRPY_ADD_FAMILY(family)                                                                \
    if (PyModule_AddFunctions(module, mrpy_##family##_methods) < 0 ||                          \
        mrpy_##family##_exec(module) < 0)                                                      \
        return -1;
    MRPY_FAMILIES(MRPY_ADD_FAMILY)
#undef MRPY_ADD_FAMILY
    return 0;
}

static int marey_traverse(PyObject *module, visitproc visit, void *arg)
{
    mrpy_module_state *st = mrpy_state(module);
    Py_VISIT(st->array_type);
    for (int i = 0; i < MRPY_N_TYPES; i++)
        Py_VISIT(st->types[i]);
    return 0;
}

static int marey_clear(PyObject *module)
{
    mrpy_module_state *st = mrpy_state(module);
    Py_CLEAR(st->array_type);
    for (int i = 0; i < MRPY_N_TYPES; i++)
        Py_CLEAR(st->types[i]);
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
    sizeof(mrpy_module_state),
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
