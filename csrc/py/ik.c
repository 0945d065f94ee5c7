/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * ik.c -- inverse kinematics on a Skeleton: goal dicts, the workspace cache, Skeleton.solve(),
 * Skeleton.solve_frames() and the SolveResult type.
 *
 * Workspace cache: solve() and solve_frames() take the goals as a sequence of dicts each call.
 * The parsed goals are compared field by field with the goal sets of the last SKEL_IK_CACHE
 * workspaces; a match reuses its mr_ik (no allocation in the core), a miss builds one and
 * evicts the least recently used. set_joint() drops every workspace (ik.h: the joints must not
 * change under a workspace).
 *
 * Threads: solve_frames() releases the GIL around the core. While it runs, `busy` is set and
 * every call that would touch a workspace or the joints on the same Skeleton (solve,
 * solve_frames, set_joint, __init__) raises RuntimeError instead of racing.
 */
#include "common.h"

#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "structmember.h"

#include "ik.h"
#include "skeleton_object.h"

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

/* Filled from mr_ik_method_name() by mrpy_ik_exec, so the names have one source (ik.c). */
static const char *solver_names[MR_IK_METHOD_COUNT + 1];

static void ik_slot_clear(skel_ik_slot *slot)
{
    mr_ik_destroy(slot->ik);
    PyMem_Free(slot->goals);
    PyMem_Free(slot->goal_err);
    memset(slot, 0, sizeof *slot);
}

void mrpy_skel_clear_cache(SkeletonObject *self)
{
    for (int i = 0; i < SKEL_IK_CACHE; i++)
        ik_slot_clear(&self->cache[i]);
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
        return mrpy_type_error(func, d, "%s must be a dict", nm);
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
            if (mrpy_parse_index(func, nm, val, &iv) < 0)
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
            if (mrpy_parse_index(func, nm, val, &iv) < 0)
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
            if (mrpy_parse_double(func, nm, val, &x) < 0)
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
    PyObject *seq = mrpy_get_seq(func, "goals", goals_o, -1, &ng);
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
                         mrpy_bone_label(self, (size_t)goals[bad].bone, lbl, sizeof lbl));
            else if (bad < (size_t)ng)
                snprintf(detail, sizeof detail, "goal %zu", bad);
            else
                detail[0] = '\0';
            mrpy_raise_status(func, st, detail);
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
    if (method_o != NULL &&
        mrpy_parse_choice(func, "method", method_o, solver_names, &o->method) < 0)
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
        if (mrpy_parse_choice(func, "prefer", prefer_o, names, &k) < 0)
            return -1;
        o->prefer = k == 0 ? MR_IK_PREFER_NONE : k == 1 ? MR_IK_PREFER_REST
                                                        : MR_IK_PREFER_PREVIOUS;
        return 0;
    }
    if (mrpy_skel_pose_buffer(func, "prefer", self, prefer_o, prefer_view, 0) < 0)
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
    return mrpy_raise_status(func, st, detail);
}

/* --- solve() ------------------------------------------------------------------------------ */

PyObject *mrpy_skeleton_solve(SkeletonObject *self, PyObject *args, PyObject *kwds)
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
    if (mrpy_skel_check_not_busy(func, self, 0) < 0)
        return NULL;
    mrpy_module_state *st = mrpy_skel_state((PyObject *)self);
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
    if (mrpy_get_f64_buffer(func, "targets", targets_o, &tv, MR_IK_TARGET_STRIDE, &tcount, 0) < 0)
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
    pose_arr = mrpy_new_f64_array(st, (Py_ssize_t)(self->n_bones * MR_POSE_STRIDE));
    if (pose_arr == NULL)
        goto done;
    size_t cnt;
    if (mrpy_get_f64_buffer(func, "pose", pose_arr, &rv, MR_POSE_STRIDE, &cnt, 1) < 0)
        goto done;
    have_r = 1;
    if (pose_o == Py_None) {
        double *p = (double *)rv.buf;
        for (size_t b = 0; b < self->n_bones; b++) {
            p[b * MR_POSE_STRIDE + 3] = 1.0;
            p[b * MR_POSE_STRIDE + 7] = p[b * MR_POSE_STRIDE + 8] = p[b * MR_POSE_STRIDE + 9] = 1.0;
        }
    } else {
        if (mrpy_skel_pose_buffer(func, "pose", self, pose_o, &pv, 0) < 0)
            goto done;
        memcpy(rv.buf, pv.buf, self->n_bones * MR_POSE_STRIDE * sizeof(double));
        PyBuffer_Release(&pv);
    }
    mr_ik_result r;
    s = mr_ik_solve(slot->ik, (const double *)tv.buf, (double *)rv.buf, &opts, &r,
                    slot->goal_err);
    if (s != MR_OK) {
        mrpy_raise_status(func, s, NULL);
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

PyObject *mrpy_skeleton_solve_frames(SkeletonObject *self, PyObject *args, PyObject *kwds)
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
    if (mrpy_skel_check_not_busy(func, self, 0) < 0)
        return NULL;
    mrpy_module_state *st = mrpy_skel_state((PyObject *)self);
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
    if (mrpy_get_f64_buffer(func, "targets", targets_o, &tv, ng * MR_IK_TARGET_STRIDE, &nf, 0) < 0)
        goto done;
    have_t = 1;
    if (nf == 0) {
        PyErr_Format(PyExc_ValueError, "%s(): targets holds no frame (it must hold frames x %zu "
                     "goals x %d numbers)", func, ng, MR_IK_TARGET_STRIDE);
        goto done;
    }
    if (mrpy_get_f64_buffer(func, "base", base_o, &bv, n * MR_POSE_STRIDE, &nb, 0) < 0)
        goto done;
    have_b = 1;
    if (nb != 1 && nb != nf) {
        PyErr_Format(PyExc_ValueError, "%s(): base must hold one pose (%zu numbers) or one per "
                     "frame (%zu x %zu), not %zu poses", func, n * MR_POSE_STRIDE, nf,
                     n * MR_POSE_STRIDE, nb);
        goto done;
    }
    if (mrpy_get_out_buffer(func, st, out_o, &ov, n * 4, nf, &out_res) < 0)
        goto done;
    have_o = 1;
    size_t cnt;
    if (out_pose_o != Py_None) {
        if (mrpy_get_f64_buffer(func, "out_pose", out_pose_o, &opv, n * MR_POSE_STRIDE, &cnt,
                                1) < 0)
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
        if (mrpy_get_f64_buffer(func, "stats", stats_o, &sv, MR_IK_STATS_STRIDE, &cnt, 1) < 0)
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
                if (ins[b] != NULL && mrpy_buffers_overlap(outs[a], ins[b])) {
                    PyErr_Format(PyExc_ValueError, "%s(): %s must not overlap %s", func,
                                 out_names[a], in_names[b]);
                    goto done;
                }
                if (b > a && outs[b] != NULL && mrpy_buffers_overlap(outs[a], outs[b])) {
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
            mr_ik_check_targets(slot->ik,
                                (const double *)tv.buf + bad_frame * ng * MR_IK_TARGET_STRIDE,
                                &bad) != MR_OK) {
            raise_targets(func, s, where, bad);
        } else if (bad_frame < nb &&
                   mr_skel_check_pose(self->skel, (const double *)bv.buf +
                                                      bad_frame * n * MR_POSE_STRIDE, &bad)
                       != MR_OK) {
            snprintf(detail, sizeof detail, "base pose %zu, %s", bad_frame,
                     mrpy_bone_label(self, bad, lbl, sizeof lbl));
            mrpy_raise_status(func, s, detail);
        } else {
            mrpy_raise_status(func, s, NULL);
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

/* The SolveResult type and the IK constants. */
int mrpy_ik_exec(PyObject *module)
{
    mrpy_module_state *st = mrpy_state(module);
    for (int i = 0; i < MR_IK_METHOD_COUNT; i++) {
        solver_names[i] = mr_ik_method_name(i);
        if (solver_names[i] == NULL) {
            PyErr_SetString(PyExc_SystemError, "_marey: mr_ik_method_name() has a gap");
            return -1;
        }
    }
    solver_names[MR_IK_METHOD_COUNT] = NULL;
    st->result_type = PyType_FromModuleAndSpec(module, &SolveResult_spec, NULL);
    if (st->result_type == NULL)
        return -1;
    if (PyModule_AddObjectRef(module, "SolveResult", st->result_type) < 0 ||
        PyModule_AddIntConstant(module, "TARGET_STRIDE", MR_IK_TARGET_STRIDE) < 0 ||
        PyModule_AddIntConstant(module, "STATS_STRIDE", MR_IK_STATS_STRIDE) < 0)
        return -1;
    PyObject *t = mrpy_tuple_from_names(solver_names);
    if (t == NULL)
        return -1;
    int rc = PyModule_AddObjectRef(module, "SOLVERS", t);
    Py_DECREF(t);
    return rc;
}

PyMethodDef mrpy_ik_methods[] = {
    {NULL, NULL, 0, NULL} /* Skeleton methods only */
};
