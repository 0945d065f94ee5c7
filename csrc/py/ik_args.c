/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * ik_args.c -- the IK's arguments: goal dicts -> mr_ik_goal, keyword options -> mr_ik_opts
 * (declared in ik_object.h).
 *
 * Conversion only: a number is converted as given (NaN and infinities included), an int must
 * fit its C type, a name must be known. Whether a value is allowed is the core's to say
 * (mr_ik_create for goals, mr_ik_check_opts for options), so the rules live in one place;
 * when the core refuses, the field at fault is found by offering the core that one field
 * alone on top of values it accepts, and the message names it with the rule as ik.h states it.
 */
#include "common.h"

#include <stdio.h>
#include <string.h>

#include "ik_object.h"

/* --- options --------------------------------------------------------------------------------- */

enum { OPT_METHOD, OPT_DOUBLE, OPT_INT, OPT_BOOL, OPT_SEED, OPT_PREFER };

const char *const mrpy_ik_option_names[MRPY_IK_N_OPTIONS + 1] = {
    "method", "tol", "tol_orient", "max_iter", "max_step", "prefer", "prefer_weight", "damping",
    "gamma_max", "line_search", "restarts", "seed", "time_cap", "analytic", NULL};

/* Per option, in mrpy_ik_option_names order: its kind, its field of mr_ik_opts, and the rule of
 * ik.h that the core applies (for messages only). */
static const struct {
    int kind;
    size_t offset, size;
    const char *rule;
} opt_info[MRPY_IK_N_OPTIONS] = {
#define FIELD(f) offsetof(mr_ik_opts, f), sizeof(((mr_ik_opts *)0)->f)
    {OPT_METHOD, FIELD(method), "one of SOLVERS"},
    {OPT_DOUBLE, FIELD(tol), "finite and > 0"},
    {OPT_DOUBLE, FIELD(tol_orient), "finite"},
    {OPT_INT, FIELD(max_iter), ">= 0"},
    {OPT_DOUBLE, FIELD(max_step), "finite and > 0"},
    {OPT_PREFER, FIELD(prefer), "None, 'none', 'rest', 'previous' or a pose"},
    {OPT_DOUBLE, FIELD(prefer_weight), "finite and >= 0"},
    {OPT_DOUBLE, FIELD(lambda), "finite and > 0"},
    {OPT_DOUBLE, FIELD(gamma_max), "finite and > 0"},
    {OPT_BOOL, FIELD(line_search), "a truth value"},
    {OPT_INT, FIELD(restarts), ">= 0"},
    {OPT_SEED, FIELD(seed), "an int in [0, 2**64)"},
    {OPT_DOUBLE, FIELD(time_cap), "finite and >= 0"},
    {OPT_BOOL, FIELD(analytic), "a truth value"},
#undef FIELD
};

static const char *const prefer_names[] = {"none", "rest", "previous", NULL};
static const int prefer_values[] = {MR_IK_PREFER_NONE, MR_IK_PREFER_REST, MR_IK_PREFER_PREVIOUS};

int mrpy_ik_options_split(const char *func, PyObject *kwds, char **kwlist, mrpy_ik_options *a)
{
    memset(a, 0, sizeof *a);
    if (kwds == NULL)
        return 0;
    /* A keyword that is neither an option nor a parameter: named here, as CPython would only
     * say "takes at most 1 argument (2 given)" once the options are taken out. */
    Py_ssize_t pos = 0;
    PyObject *key, *val;
    while (PyDict_Next(kwds, &pos, &key, &val)) {
        const char *k = PyUnicode_Check(key) ? PyUnicode_AsUTF8AndSize(key, NULL) : NULL;
        int known = 0;
        if (k == NULL)
            PyErr_Clear();
        for (int i = 0; k != NULL && !known && mrpy_ik_option_names[i] != NULL; i++)
            known = strcmp(k, mrpy_ik_option_names[i]) == 0;
        for (int i = 0; k != NULL && !known && kwlist[i] != NULL; i++)
            known = strcmp(k, kwlist[i]) == 0;
        if (!known) {
            PyErr_Format(PyExc_TypeError, "%s(): unexpected keyword argument %A (the options "
                         "are IK_OPTIONS)", func, key);
            return -1;
        }
    }
    a->held = PyDict_New();
    a->rest = PyDict_Copy(kwds);
    if (a->held == NULL || a->rest == NULL)
        goto error;
    for (int i = 0; i < MRPY_IK_N_OPTIONS; i++) {
        PyObject *v = PyDict_GetItemString(a->rest, mrpy_ik_option_names[i]); /* borrowed */
        if (v == NULL)
            continue;
        if (PyDict_SetItemString(a->held, mrpy_ik_option_names[i], v) < 0 ||
            PyDict_DelItemString(a->rest, mrpy_ik_option_names[i]) < 0)
            goto error;
        a->value[i] = PyDict_GetItemString(a->held, mrpy_ik_option_names[i]);
    }
    return 0;
error:
    mrpy_ik_options_clear(a);
    return -1;
}

void mrpy_ik_options_clear(mrpy_ik_options *a)
{
    Py_CLEAR(a->held);
    Py_CLEAR(a->rest);
    memset(a->value, 0, sizeof a->value);
}

static int parse_method(const char *func, PyObject *obj, int *out)
{
    const char *names[MR_IK_METHOD_COUNT + 1];
    for (int i = 0; i < MR_IK_METHOD_COUNT; i++)
        names[i] = mr_ik_method_name(i);
    names[MR_IK_METHOD_COUNT] = NULL;
    return mrpy_parse_choice(func, "method", obj, names, out);
}

/* seed: not PyLong_AsUnsignedLongLong's OverflowError, nor the "K" format's silent wrap of a
 * negative int modulo 2**64. */
static int parse_seed(const char *func, PyObject *obj, uint64_t *out)
{
    PyObject *idx = PyNumber_Index(obj);
    if (idx == NULL) {
        if (!PyErr_ExceptionMatches(PyExc_TypeError))
            return -1;
        PyErr_Clear();
        return mrpy_type_error(func, obj, "seed must be an int");
    }
    unsigned long long v = PyLong_AsUnsignedLongLong(idx);
    Py_DECREF(idx);
    if (v == (unsigned long long)-1 && PyErr_Occurred()) {
        PyErr_Clear();
        PyErr_Format(PyExc_ValueError, "%s(): seed must be an int in [0, 2**64)", func);
        return -1;
    }
    *out = (uint64_t)v;
    return 0;
}

/* prefer: None, a name, or a pose buffer of n_bones x 10 (its values are the core's to check). */
static int parse_prefer(const char *func, SkeletonObject *skel, PyObject *obj, mr_ik_opts *o,
                        mrpy_prefer_hold *hold)
{
    if (obj == Py_None) {
        o->prefer = MR_IK_PREFER_NONE;
        return 0;
    }
    if (PyUnicode_Check(obj)) {
        int k;
        if (mrpy_parse_choice(func, "prefer", obj, prefer_names, &k) < 0)
            return -1;
        o->prefer = prefer_values[k];
        return 0;
    }
    size_t count;
    if (mrpy_get_f64_buffer(func, "prefer", obj, &hold->view, MR_POSE_STRIDE, &count, 0) < 0)
        return -1;
    hold->have = 1;
    if (count != skel->n_bones) {
        PyErr_Format(PyExc_ValueError, "%s(): prefer must be a pose of n_bones x %d = %zu "
                     "numbers, not %zu", func, MR_POSE_STRIDE, skel->n_bones * MR_POSE_STRIDE,
                     count * MR_POSE_STRIDE);
        return -1;
    }
    o->prefer = MR_IK_PREFER_POSE;
    o->prefer_pose = (const double *)hold->view.buf;
    return 0;
}

static int convert_option(const char *func, int i, PyObject *obj, SkeletonObject *skel,
                          mr_ik_opts *o, mrpy_prefer_hold *hold)
{
    void *field = (char *)o + opt_info[i].offset;
    const char *name = mrpy_ik_option_names[i];
    int t;
    switch (opt_info[i].kind) {
    case OPT_METHOD:
        return parse_method(func, obj, (int *)field);
    case OPT_DOUBLE:
        return mrpy_parse_number(func, name, obj, (double *)field);
    case OPT_INT:
        return mrpy_parse_int(func, name, obj, (int *)field);
    case OPT_BOOL:
        if ((t = PyObject_IsTrue(obj)) < 0)
            return -1;
        *(int *)field = t;
        return 0;
    case OPT_SEED:
        return parse_seed(func, obj, (uint64_t *)field);
    default:
        return parse_prefer(func, skel, obj, o, hold);
    }
}

/* The options the core refused: name the first that it refuses alone on top of `base`. */
static int raise_options(const char *func, SkeletonObject *skel, const mr_ik *ik,
                         const mrpy_ik_options *a, const mr_ik_opts *base, const mr_ik_opts *o,
                         mr_status st)
{
    for (int i = 0; i < MRPY_IK_N_OPTIONS; i++) {
        if (a->value[i] == NULL)
            continue;
        mr_ik_opts one = *base;
        memcpy((char *)&one + opt_info[i].offset, (const char *)o + opt_info[i].offset,
               opt_info[i].size);
        if (i == MRPY_IK_OPT_PREFER)
            one.prefer_pose = o->prefer_pose;
        mr_status s = mr_ik_check_opts(ik, &one);
        if (s == MR_OK)
            continue;
        char detail[256], lbl[160];
        const void *field = (const char *)o + opt_info[i].offset;
        size_t bad = 0;
        if (i == MRPY_IK_OPT_PREFER && o->prefer == MR_IK_PREFER_POSE &&
            mr_skel_check_pose(skel->skel, o->prefer_pose, &bad) != MR_OK)
            snprintf(detail, sizeof detail, "prefer pose, %s",
                     mrpy_bone_label(skel, bad, lbl, sizeof lbl));
        else if (opt_info[i].kind == OPT_DOUBLE)
            snprintf(detail, sizeof detail, "%s = %.17g: it must be %s", mrpy_ik_option_names[i],
                     *(const double *)field, opt_info[i].rule);
        else if (opt_info[i].kind == OPT_INT)
            snprintf(detail, sizeof detail, "%s = %d: it must be %s", mrpy_ik_option_names[i],
                     *(const int *)field, opt_info[i].rule);
        else
            snprintf(detail, sizeof detail, "%s: it must be %s", mrpy_ik_option_names[i],
                     opt_info[i].rule);
        mrpy_raise_status(func, s, detail);
        return -1;
    }
    mrpy_raise_status(func, st, "the options");
    return -1;
}

int mrpy_ik_options_apply(const char *func, SkeletonObject *skel, const mr_ik *ik,
                          const mrpy_ik_options *a, mr_ik_opts *o, mrpy_prefer_hold *hold)
{
    const mr_ik_opts base = *o;
    for (int i = 0; i < MRPY_IK_N_OPTIONS; i++) {
        if (a->value[i] != NULL && convert_option(func, i, a->value[i], skel, o, hold) < 0)
            return -1;
    }
    mr_status st = mr_ik_check_opts(ik, o);
    if (st != MR_OK)
        return raise_options(func, skel, ik, a, &base, o, st);
    return 0;
}

PyObject *mrpy_ik_options_dict(const mr_ik_opts *o)
{
    const char *prefer = o->prefer == MR_IK_PREFER_POSE ? "pose"
                         : o->prefer == MR_IK_PREFER_REST ? "rest"
                         : o->prefer == MR_IK_PREFER_PREVIOUS ? "previous" : "none";
    const char *method = mr_ik_method_name(o->method);
    return Py_BuildValue("{s:s,s:d,s:d,s:i,s:d,s:s,s:d,s:d,s:d,s:O,s:i,s:K,s:d,s:O}",
                         "method", method ? method : "?", "tol", o->tol, "tol_orient",
                         o->tol_orient, "max_iter", o->max_iter, "max_step", o->max_step,
                         "prefer", prefer, "prefer_weight", o->prefer_weight, "damping",
                         o->lambda, "gamma_max", o->gamma_max, "line_search",
                         o->line_search ? Py_True : Py_False, "restarts", o->restarts, "seed",
                         (unsigned long long)o->seed, "time_cap", o->time_cap, "analytic",
                         o->analytic ? Py_True : Py_False);
}

/* --- goals ----------------------------------------------------------------------------------- */

enum { GOAL_INT, GOAL_BOOL, GOAL_NUMBER, GOAL_POINT };

/* The keys a goal dict may hold, their field of mr_ik_goal, and the rule of ik.h that the core
 * applies (for messages). Any other key is a ValueError naming it: a typo such as 'bnoe' must
 * not be silently ignored. */
static const struct {
    const char *name;
    int kind;
    size_t offset, size;
    const char *rule;
} goal_keys[] = {
#define FIELD(f) offsetof(mr_ik_goal, f), sizeof(((mr_ik_goal *)0)->f)
    {"bone", GOAL_INT, FIELD(bone), "the index of a bone of the skeleton"},
    {"tail", GOAL_BOOL, FIELD(use_tail), "a truth value"},
    {"chain", GOAL_INT, FIELD(chain_count), ">= 0 (0: up to the root)"},
    {"weight", GOAL_NUMBER, FIELD(weight), "finite and > 0"},
    {"rotation", GOAL_BOOL, FIELD(use_rotation), "a truth value"},
    {"orient_weight", GOAL_NUMBER, FIELD(orient_weight), "finite and >= 0"},
    {"pole", GOAL_BOOL, FIELD(use_pole), "a truth value"},
    {"pole_angle", GOAL_NUMBER, FIELD(pole_angle), "finite"},
    {"stretch", GOAL_BOOL, FIELD(use_stretch), "a truth value"},
    {"influence", GOAL_NUMBER, FIELD(influence), "in [0, 1]"},
    {"point", GOAL_POINT, FIELD(point), "3 finite numbers"},
#undef FIELD
};
#define N_GOAL_KEYS ((int)(sizeof goal_keys / sizeof goal_keys[0]))

/* Which key of goal_keys a str key is; -1 if none (a lone surrogate is none either). */
static int goal_key_index(PyObject *key)
{
    const char *k = PyUnicode_AsUTF8AndSize(key, NULL);
    if (k == NULL) {
        PyErr_Clear();
        return -1;
    }
    for (int i = 0; i < N_GOAL_KEYS; i++)
        if (strcmp(k, goal_keys[i].name) == 0)
            return i;
    return -1;
}

/* One goal dict -> *g (from mr_ik_goal_default()); *given: a bit per key present. */
static int parse_goal(const char *func, Py_ssize_t gi, PyObject *d, mr_ik_goal *g,
                      unsigned *given)
{
    if (!PyDict_Check(d)) {
        char nm[32];
        snprintf(nm, sizeof nm, "goal %zd", gi);
        return mrpy_type_error(func, d, "%s must be a dict", nm);
    }
    *g = mr_ik_goal_default();
    *given = 0;
    /* Iterate over a private copy: a value's __index__/__float__ could mutate the caller's dict
     * (and free its borrowed keys and values) while PyDict_Next walks it. */
    d = PyDict_Copy(d);
    if (d == NULL)
        return -1;
    int ret = -1;
    Py_ssize_t pos = 0;
    PyObject *key, *val;
    while (PyDict_Next(d, &pos, &key, &val)) {
        if (!PyUnicode_Check(key)) {
            PyErr_Format(PyExc_TypeError, "%s(): goal %zd: keys must be str, not %A", func, gi,
                         key);
            goto done;
        }
        int i = goal_key_index(key);
        if (i < 0) {
            PyErr_Format(PyExc_ValueError, "%s(): goal %zd: unknown key %A (known: bone, tail, "
                         "chain, weight, rotation, orient_weight, pole, pole_angle, stretch, "
                         "influence, point)", func, gi, key);
            goto done;
        }
        char nm[64];
        snprintf(nm, sizeof nm, "goal %zd: %s", gi, goal_keys[i].name);
        void *field = (char *)g + goal_keys[i].offset;
        int t, rc = 0;
        switch (goal_keys[i].kind) {
        case GOAL_INT:
            rc = mrpy_parse_int(func, nm, val, (int *)field);
            break;
        case GOAL_BOOL:
            if ((t = PyObject_IsTrue(val)) < 0)
                rc = -1;
            else
                *(int *)field = t;
            break;
        case GOAL_NUMBER:
            rc = mrpy_parse_number(func, nm, val, (double *)field);
            break;
        default: /* point: a bone-local effector, overriding tail */
            rc = mrpy_parse_vec(func, nm, val, g->point, 3);
            g->use_point = 1;
            break;
        }
        if (rc < 0)
            goto done;
        *given |= 1u << i;
    }
    if (!(*given & 1u)) {
        PyErr_Format(PyExc_ValueError, "%s(): goal %zd: missing required key 'bone'", func, gi);
        goto done;
    }
    ret = 0;
done:
    Py_DECREF(d);
    return ret;
}

/* The goal `g` the core refused (MR_ERR_ARG): name the first given key that it refuses alone. */
static void raise_goal(const char *func, SkeletonObject *skel, size_t gi, const mr_ik_goal *g,
                       unsigned given)
{
    for (int i = 0; i < N_GOAL_KEYS; i++) {
        if (!(given & (1u << i)))
            continue;
        mr_ik_goal one = mr_ik_goal_default();
        memcpy((char *)&one + goal_keys[i].offset, (const char *)g + goal_keys[i].offset,
               goal_keys[i].size);
        one.use_point = goal_keys[i].kind == GOAL_POINT;
        mr_ik *probe = NULL;
        mr_status s = mr_ik_create(skel->skel, 1, &one, &probe, NULL);
        mr_ik_destroy(probe);
        if (s != MR_ERR_ARG)
            continue;
        char detail[256];
        const void *field = (const char *)g + goal_keys[i].offset;
        if (goal_keys[i].kind == GOAL_NUMBER)
            snprintf(detail, sizeof detail, "goal %zu: %s = %.17g: it must be %s", gi,
                     goal_keys[i].name, *(const double *)field, goal_keys[i].rule);
        else if (goal_keys[i].kind == GOAL_INT)
            snprintf(detail, sizeof detail, "goal %zu: %s = %d: it must be %s (the skeleton "
                     "has %zu bones)", gi, goal_keys[i].name, *(const int *)field,
                     goal_keys[i].rule, skel->n_bones);
        else
            snprintf(detail, sizeof detail, "goal %zu: %s: it must be %s", gi, goal_keys[i].name,
                     goal_keys[i].rule);
        mrpy_raise_status(func, MR_ERR_ARG, detail);
        return;
    }
    char detail[64];
    snprintf(detail, sizeof detail, "goal %zu", gi);
    mrpy_raise_status(func, MR_ERR_ARG, detail);
}

int mrpy_ik_build(const char *func, SkeletonObject *skel, PyObject *goals_o, mr_ik **out,
                  size_t *n_goals)
{
    Py_ssize_t ng;
    PyObject *seq = mrpy_get_seq(func, "goals", goals_o, -1, &ng);
    if (seq == NULL)
        return -1;
    int ret = -1;
    mr_ik_goal *goals = PyMem_Calloc((size_t)ng + 1, sizeof *goals);
    unsigned *given = PyMem_Calloc((size_t)ng + 1, sizeof *given);
    if (goals == NULL || given == NULL) {
        PyErr_Format(PyExc_MemoryError, "%s(): no memory for %zd goals", func, ng);
        goto done;
    }
    for (Py_ssize_t i = 0; i < ng; i++) {
        if (parse_goal(func, i, PyTuple_GetItem(seq, i), &goals[i], &given[i]) < 0)
            goto done;
    }
    size_t bad = (size_t)-1;
    mr_status st = mr_ik_create(skel->skel, (size_t)ng, goals, out, &bad);
    if (st == MR_OK) {
        *n_goals = (size_t)ng;
        ret = 0;
    } else if (st == MR_ERR_ARG && bad < (size_t)ng) {
        raise_goal(func, skel, bad, &goals[bad], given[bad]);
    } else if (st == MR_ERR_ZERO && bad < (size_t)ng) {
        char detail[256], lbl[160];
        snprintf(detail, sizeof detail, "goal %zu (%s): its chain has no free DOF (every bone in "
                 "it fixed or fully locked, or a head goal on a root bone); call set_joint() on "
                 "the chain's bones", bad,
                 mrpy_bone_label(skel, (size_t)goals[bad].bone, lbl, sizeof lbl));
        mrpy_raise_status(func, st, detail);
    } else {
        mrpy_raise_status(func, st, ng == 0 ? "goals is empty: give at least one goal" : NULL);
    }
done:
    PyMem_Free(goals);
    PyMem_Free(given);
    Py_DECREF(seq);
    return ret;
}

PyObject *mrpy_ik_raise_targets(const char *func, mr_status st, const char *where, size_t goal)
{
    char detail[320];
    snprintf(detail, sizeof detail, "%sgoal %zu (position, orientation quaternion and pole must "
             "be finite; the orientation unit when 'rotation' is set)", where, goal);
    return mrpy_raise_status(func, st, detail);
}
