/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * ik.c -- the IK type: the workspace (mr_ik) of one Skeleton and one goal set, built once by
 * Skeleton.ik(goals, **options) and solved many times by IK.solve() and IK.solve_frames().
 *
 * Options: an IK starts from the C defaults (mr_ik_opts_default()) with the options given to
 * Skeleton.ik() on top; each call may override any of them for itself. A keyword not given
 * keeps that value: the binding holds no default of its own. Goals and options are converted
 * here and validated by the core (ik_args.c).
 *
 * Lifetime and shape: an IK keeps its Skeleton alive, and remembers the Skeleton's generation
 * (skeleton_object.h). Its methods refuse to run once that has changed (re-initialised, or a
 * joint set), since the workspace was built on the old bones and DOFs; while they run, the
 * Skeleton's `calls` is counted up, so it cannot change under them. `busy` refuses a second
 * solve on the same IK while one runs (another thread during solve_frames, which releases the
 * GIL; or a callback of the arguments).
 */
#include "common.h"

#include <stdio.h>
#include <string.h>

#include "ik_object.h"

typedef struct IKObject {
    PyObject_HEAD
    SkeletonObject *skeleton; /* strong reference */
    unsigned long generation; /* skeleton->generation when built */
    mr_ik *ik;
    size_t n_goals;
    mr_ik_opts opts;          /* the defaults of this IK's solves */
    double *prefer_pose;      /* a copy of a prefer pose given to Skeleton.ik() (PyMem), or NULL */
    double *goal_err;         /* n_goals x 2 scratch (PyMem) */
    int busy;
} IKObject;

static int ik_enter(const char *func, IKObject *self)
{
    if (self->busy) {
        PyErr_Format(PyExc_RuntimeError, "%s(): this IK is already solving (in another thread, "
                     "or in a callback of its arguments); use one IK per thread", func);
        return -1;
    }
    if (self->skeleton->skel == NULL || self->generation != self->skeleton->generation) {
        PyErr_Format(PyExc_RuntimeError, "%s(): the Skeleton was re-initialized or one of its "
                     "joints changed after this IK was built; build a new one with "
                     "Skeleton.ik()", func);
        return -1;
    }
    if (mrpy_skel_enter(func, self->skeleton) < 0)
        return -1;
    self->busy = 1;
    return 0;
}

static void ik_leave(IKObject *self)
{
    self->busy = 0;
    mrpy_skel_leave(self->skeleton);
}

/* A new IK on skel (whose method is running: mrpy_skel_enter done) for goals_o, with the
 * options of `a` on top of the C defaults. */
static IKObject *ik_new(const char *func, SkeletonObject *skel, PyObject *goals_o,
                        const mrpy_ik_options *a)
{
    mrpy_module_state *st = mrpy_skel_state((PyObject *)skel);
    if (st == NULL)
        return NULL;
    IKObject *self = (IKObject *)mrpy_alloc(st, MRPY_TYPE_IK);
    if (self == NULL)
        return NULL;
    self->skeleton = (SkeletonObject *)Py_NewRef((PyObject *)skel);
    self->generation = skel->generation;
    self->opts = mr_ik_opts_default();
    if (mrpy_ik_build(func, skel, goals_o, &self->ik, &self->n_goals) < 0)
        goto error;
    self->goal_err = PyMem_Calloc(2 * self->n_goals, sizeof(double));
    if (self->goal_err == NULL) {
        PyErr_NoMemory();
        goto error;
    }
    mrpy_prefer_hold hold = {.have = 0};
    int rc = mrpy_ik_options_apply(func, skel, self->ik, a, &self->opts, &hold);
    if (rc == 0 && self->opts.prefer == MR_IK_PREFER_POSE) {
        /* Kept as a copy: the caller's buffer may change or go after this call. */
        self->prefer_pose = mrpy_alloc_doubles(func, "prefer", skel->n_bones * MR_POSE_STRIDE);
        if (self->prefer_pose == NULL)
            rc = -1;
        else
            memcpy(self->prefer_pose, self->opts.prefer_pose,
                   skel->n_bones * MR_POSE_STRIDE * sizeof(double));
        self->opts.prefer_pose = self->prefer_pose;
    }
    if (hold.have)
        PyBuffer_Release(&hold.view);
    if (rc < 0)
        goto error;
    return self;
error:
    Py_DECREF(self);
    return NULL;
}

static void IK_dealloc(IKObject *self)
{
    PyTypeObject *tp = Py_TYPE((PyObject *)self);
    mr_ik_destroy(self->ik); /* touches only its own memory, not the (maybe gone) mr_skel */
    PyMem_Free(self->prefer_pose);
    PyMem_Free(self->goal_err);
    Py_XDECREF((PyObject *)self->skeleton);
    freefunc tp_free = (freefunc)PyType_GetSlot(tp, Py_tp_free);
    tp_free(self);
    Py_DECREF(tp);
}

/* --- solve ------------------------------------------------------------------------------------ */

/* A targets buffer of frames x n_goals x 10 numbers; *frames receives the count. */
static int get_targets(const char *func, IKObject *self, PyObject *obj, Py_buffer *view,
                       size_t *frames)
{
    if (mrpy_get_f64_buffer(func, "targets", obj, view, self->n_goals * MR_IK_TARGET_STRIDE,
                            frames, 0) < 0)
        return -1;
    if (*frames == 0) {
        PyErr_Format(PyExc_ValueError, "%s(): targets holds no frame (it must hold frames x %zu "
                     "goals x %d numbers)", func, self->n_goals, MR_IK_TARGET_STRIDE);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

static PyObject *ik_solve(const char *func, IKObject *self, PyObject *targets_o,
                          PyObject *pose_o, const mrpy_ik_options *a)
{
    SkeletonObject *skel = self->skeleton;
    mrpy_module_state *st = mrpy_skel_state((PyObject *)skel);
    if (st == NULL)
        return NULL;
    mr_ik_opts opts = self->opts;
    mrpy_prefer_hold hold = {.have = 0};
    Py_buffer tv = {0}, pv = {0}, rv = {0};
    PyObject *pose_arr = NULL, *result = NULL;
    const size_t n10 = skel->n_bones * MR_POSE_STRIDE;
    size_t frames, count;
    if (mrpy_ik_options_apply(func, skel, self->ik, a, &opts, &hold) < 0 ||
        get_targets(func, self, targets_o, &tv, &frames) < 0)
        goto done;
    if (frames != 1) {
        PyErr_Format(PyExc_ValueError, "%s(): targets must hold %zu goals x %d = %zu numbers, not "
                     "%zu", func, self->n_goals, MR_IK_TARGET_STRIDE,
                     self->n_goals * MR_IK_TARGET_STRIDE,
                     frames * self->n_goals * MR_IK_TARGET_STRIDE);
        goto done;
    }
    /* The result pose starts as a copy of the starting pose (default: the rest pose) and is
     * solved in place. */
    if (pose_o == NULL || pose_o == Py_None) {
        if ((pose_arr = mrpy_skel_rest_pose(func, skel)) == NULL ||
            mrpy_get_f64_buffer(func, "pose", pose_arr, &rv, MR_POSE_STRIDE, &count, 1) < 0)
            goto done;
    } else {
        if (mrpy_get_out_buffer(func, st, NULL, &rv, MR_POSE_STRIDE, skel->n_bones,
                                &pose_arr) < 0 ||
            mrpy_get_f64_buffer(func, "pose", pose_o, &pv, MR_POSE_STRIDE, &count, 0) < 0)
            goto done;
        if (count != skel->n_bones) {
            PyErr_Format(PyExc_ValueError, "%s(): pose must hold n_bones x %d = %zu numbers, not "
                         "%zu", func, MR_POSE_STRIDE, n10, count * MR_POSE_STRIDE);
            goto done;
        }
        memcpy(rv.buf, pv.buf, n10 * sizeof(double));
    }
    mr_ik_result r;
    mr_status s = mr_ik_solve(self->ik, (const double *)tv.buf, (double *)rv.buf, &opts, &r,
                              self->goal_err);
    if (s != MR_OK) {
        /* The options were checked above: the targets or the starting pose. */
        size_t bad = 0;
        char detail[256], lbl[160];
        if (mr_ik_check_targets(self->ik, (const double *)tv.buf, &bad) != MR_OK) {
            mrpy_ik_raise_targets(func, s, "targets: ", bad);
        } else if (mr_skel_check_pose(skel->skel, (const double *)rv.buf, &bad) != MR_OK) {
            snprintf(detail, sizeof detail, "pose, %s",
                     mrpy_bone_label(skel, bad, lbl, sizeof lbl));
            mrpy_raise_status(func, s, detail);
        } else {
            mrpy_raise_status(func, s, NULL);
        }
        goto done;
    }
    PyBuffer_Release(&rv);
    result = mrpy_solve_result_new(st, pose_arr, &r, self->goal_err, self->n_goals);
    pose_arr = NULL; /* stolen */
done:
    if (hold.have)
        PyBuffer_Release(&hold.view);
    PyBuffer_Release(&tv);
    PyBuffer_Release(&pv);
    PyBuffer_Release(&rv);
    Py_XDECREF(pose_arr);
    return result;
}

/* An optional output of frames x stride numbers: None (or NULL) gives 0 with view->obj NULL;
 * with `make`, None is a new array('d') in *res instead. */
static int get_frames_out(const char *func, mrpy_module_state *st, const char *name,
                          PyObject *obj, size_t stride, size_t frames, int make, Py_buffer *view,
                          PyObject **res)
{
    view->obj = NULL;
    *res = NULL;
    if ((obj == NULL || obj == Py_None) && !make)
        return 0;
    if (obj == NULL || obj == Py_None)
        return mrpy_get_out_buffer(func, st, NULL, view, stride, frames, res);
    size_t count;
    if (mrpy_get_f64_buffer(func, name, obj, view, stride, &count, 1) < 0)
        return -1;
    if (count != frames) {
        PyErr_Format(PyExc_ValueError, "%s(): %s must hold frames x %zu = %zu numbers, not %zu",
                     func, name, stride, frames * stride, count * stride);
        PyBuffer_Release(view);
        return -1;
    }
    *res = Py_NewRef(obj);
    return 0;
}

/* No output may alias an input or another output: the core reads and writes them in one
 * pass. views[k] with obj NULL are absent. */
static int check_no_overlap(const char *func, Py_buffer *const *views, const char *const *names,
                            int n_in, int n_all)
{
    for (int a = n_in; a < n_all; a++) {
        for (int b = 0; b < n_all; b++) {
            if (b == a || (b >= n_in && b < a) || views[a]->obj == NULL ||
                views[b]->obj == NULL)
                continue;
            if (mrpy_buffers_overlap(views[a], views[b])) {
                PyErr_Format(PyExc_ValueError, "%s(): %s must not overlap %s", func, names[a],
                             names[b]);
                return -1;
            }
        }
    }
    return 0;
}

static PyObject *ik_solve_frames(const char *func, IKObject *self, PyObject *targets_o,
                                 PyObject *base_o, PyObject *out_o, PyObject *out_pose_o,
                                 PyObject *stats_o, const mrpy_ik_options *a)
{
    SkeletonObject *skel = self->skeleton;
    mrpy_module_state *st = mrpy_skel_state((PyObject *)skel);
    if (st == NULL)
        return NULL;
    const size_t n = skel->n_bones, ng = self->n_goals;
    mr_ik_opts opts = self->opts;
    mrpy_prefer_hold hold = {.have = 0};
    Py_buffer tv = {0}, bv = {0}, ov = {0}, opv = {0}, sv = {0};
    PyObject *out_res = NULL, *out_pose_res = NULL, *stats_res = NULL, *result = NULL;
    size_t nf, nb;
    if (mrpy_ik_options_apply(func, skel, self->ik, a, &opts, &hold) < 0 ||
        get_targets(func, self, targets_o, &tv, &nf) < 0 ||
        mrpy_get_f64_buffer(func, "base", base_o, &bv, n * MR_POSE_STRIDE, &nb, 0) < 0)
        goto done;
    if (nb != 1 && nb != nf) {
        PyErr_Format(PyExc_ValueError, "%s(): base must hold one pose (%zu numbers) or one per "
                     "frame (%zu x %zu), not %zu poses", func, n * MR_POSE_STRIDE, nf,
                     n * MR_POSE_STRIDE, nb);
        goto done;
    }
    if (get_frames_out(func, st, "out", out_o, n * 4, nf, 1, &ov, &out_res) < 0 ||
        get_frames_out(func, st, "out_pose", out_pose_o, n * MR_POSE_STRIDE, nf, 0, &opv,
                       &out_pose_res) < 0 ||
        get_frames_out(func, st, "stats", stats_o, MR_IK_STATS_STRIDE, nf, 1, &sv,
                       &stats_res) < 0)
        goto done;
    Py_buffer *const views[6] = {&tv, &bv, &hold.view, &ov, &opv, &sv};
    static const char *const names[6] = {"targets", "base", "prefer", "out", "out_pose",
                                         "stats"};
    if (!hold.have)
        hold.view.obj = NULL;
    if (check_no_overlap(func, views, names, 3, 6) < 0)
        goto done;
    mr_ik_summary sum;
    size_t bad_frame = 0;
    mr_status s;
    Py_BEGIN_ALLOW_THREADS
    s = mr_ik_solve_frames(self->ik, nf, (const double *)tv.buf, nb, (const double *)bv.buf,
                           (double *)ov.buf, opv.obj ? (double *)opv.buf : NULL,
                           (double *)sv.buf, &opts, &sum, &bad_frame);
    Py_END_ALLOW_THREADS
    if (s != MR_OK) {
        /* Name what failed: a frame's targets (which goal) or its base pose (which bone). */
        size_t bad = 0;
        char where[64], lbl[160], detail[256];
        snprintf(where, sizeof where, "targets frame %zu, ", bad_frame);
        const double *ft = (const double *)tv.buf + bad_frame * ng * MR_IK_TARGET_STRIDE;
        const double *fb = (const double *)bv.buf + bad_frame * n * MR_POSE_STRIDE;
        if (bad_frame < nf && mr_ik_check_targets(self->ik, ft, &bad) != MR_OK) {
            mrpy_ik_raise_targets(func, s, where, bad);
        } else if (bad_frame < nb && mr_skel_check_pose(skel->skel, fb, &bad) != MR_OK) {
            snprintf(detail, sizeof detail, "base pose %zu, %s", bad_frame,
                     mrpy_bone_label(skel, bad, lbl, sizeof lbl));
            mrpy_raise_status(func, s, detail);
        } else {
            mrpy_raise_status(func, s, NULL);
        }
        goto done;
    }
    result = mrpy_frames_result_new(st, &sum, out_res, out_pose_res, stats_res,
                                    (const double *)sv.buf, nf);
done:
    if (hold.have)
        PyBuffer_Release(&hold.view);
    PyBuffer_Release(&tv);
    PyBuffer_Release(&bv);
    PyBuffer_Release(&ov);
    PyBuffer_Release(&opv);
    PyBuffer_Release(&sv);
    Py_XDECREF(out_res);
    Py_XDECREF(out_pose_res);
    Py_XDECREF(stats_res);
    return result;
}

/* --- the IK type's methods and attributes ---------------------------------------------------- */

static PyObject *IK_solve(IKObject *self, PyObject *args, PyObject *kwds)
{
    static const char *func = "IK.solve";
    static char *kwlist[] = {"targets", "pose", NULL};
    PyObject *targets_o, *pose_o = NULL, *result = NULL;
    mrpy_ik_options a;
    if (mrpy_ik_options_split(func, kwds, kwlist, &a) < 0)
        return NULL;
    if (mrpy_parse_args(func, args, a.rest, "O|O", kwlist, &targets_o, &pose_o) &&
        ik_enter(func, self) == 0) {
        result = ik_solve(func, self, targets_o, pose_o, &a);
        ik_leave(self);
    }
    mrpy_ik_options_clear(&a);
    return result;
}

static PyObject *IK_solve_frames(IKObject *self, PyObject *args, PyObject *kwds)
{
    static const char *func = "IK.solve_frames";
    static char *kwlist[] = {"targets", "base", "out", "out_pose", "stats", NULL};
    PyObject *targets_o, *base_o, *out_o = NULL, *out_pose_o = NULL, *stats_o = NULL;
    PyObject *result = NULL;
    mrpy_ik_options a;
    if (mrpy_ik_options_split(func, kwds, kwlist, &a) < 0)
        return NULL;
    if (mrpy_parse_args(func, args, a.rest, "OO|O$OO", kwlist, &targets_o, &base_o, &out_o,
                        &out_pose_o, &stats_o) &&
        ik_enter(func, self) == 0) {
        result = ik_solve_frames(func, self, targets_o, base_o, out_o, out_pose_o, stats_o, &a);
        ik_leave(self);
    }
    mrpy_ik_options_clear(&a);
    return result;
}

static PyObject *IK_get_skeleton(IKObject *self, void *Py_UNUSED(c))
{
    return Py_NewRef((PyObject *)self->skeleton);
}

static PyObject *IK_get_n_goals(IKObject *self, void *Py_UNUSED(c))
{
    return PyLong_FromSize_t(self->n_goals);
}

static PyObject *IK_get_active_dofs(IKObject *self, void *Py_UNUSED(c))
{
    size_t n = mr_ik_active_dof_count(self->ik);
    const size_t *d = mr_ik_active_dofs(self->ik);
    PyObject *t = PyTuple_New((Py_ssize_t)n);
    for (size_t i = 0; t != NULL && i < n; i++) {
        PyObject *v = PyLong_FromSize_t(d[i]);
        if (v == NULL)
            Py_CLEAR(t);
        else
            PyTuple_SetItem(t, (Py_ssize_t)i, v);
    }
    return t;
}

/* The goals the closed form solves (ik_analytic.c): none when the option `analytic` is off. */
static PyObject *IK_get_analytic_goals(IKObject *self, void *Py_UNUSED(c))
{
    size_t n = self->opts.analytic ? mr_ik_analytic_goals(self->ik, NULL) : 0;
    PyObject *t = PyTuple_New((Py_ssize_t)n);
    if (t == NULL || n == 0)
        return t;
    size_t *idx = PyMem_Malloc(n * sizeof *idx);
    if (idx == NULL) {
        Py_DECREF(t);
        return PyErr_NoMemory();
    }
    mr_ik_analytic_goals(self->ik, idx);
    for (size_t i = 0; t != NULL && i < n; i++) {
        PyObject *v = PyLong_FromSize_t(idx[i]);
        if (v == NULL)
            Py_CLEAR(t);
        else
            PyTuple_SetItem(t, (Py_ssize_t)i, v);
    }
    PyMem_Free(idx);
    return t;
}

static PyObject *IK_get_options(IKObject *self, void *Py_UNUSED(c))
{
    return mrpy_ik_options_dict(&self->opts);
}

static PyObject *IK_repr(IKObject *self)
{
    char buf[96];
    snprintf(buf, sizeof buf, "<_marey.IK n_goals=%zu active_dofs=%zu>", self->n_goals,
             mr_ik_active_dof_count(self->ik));
    return PyUnicode_FromString(buf);
}

static PyGetSetDef IK_getset[] = {
    {"skeleton", (getter)IK_get_skeleton, NULL, "the Skeleton this IK was built on", NULL},
    {"n_goals", (getter)IK_get_n_goals, NULL, "number of goals", NULL},
    {"active_dofs", (getter)IK_get_active_dofs, NULL,
     "the skeleton DOFs (indices into Skeleton.dofs()) that the goals' chains move", NULL},
    {"analytic_goals", (getter)IK_get_analytic_goals, NULL,
     "indices of the goals solved in closed form (two-bone chains; the option analytic)", NULL},
    {"options", (getter)IK_get_options, NULL,
     "this IK's options: the C defaults and those given to Skeleton.ik()", NULL},
    {NULL, NULL, NULL, NULL, NULL}
};

static PyMethodDef IK_methods[] = {
    {"solve", (PyCFunction)(void (*)(void))IK_solve, METH_VARARGS | METH_KEYWORDS,
     "solve(targets, pose=None, **options) -> SolveResult"},
    {"solve_frames", (PyCFunction)(void (*)(void))IK_solve_frames, METH_VARARGS | METH_KEYWORDS,
     "solve_frames(targets, base, out=None, *, out_pose=None, stats=None, **options) -> "
     "FramesResult (GIL released)"},
    {NULL, NULL, 0, NULL}
};

static PyType_Slot IK_slots[] = {
    {Py_tp_doc, "The IK workspace of one Skeleton and one goal set (made by Skeleton.ik())."},
    {Py_tp_dealloc, IK_dealloc},
    {Py_tp_repr, IK_repr},
    {Py_tp_methods, IK_methods},
    {Py_tp_getset, IK_getset},
    {0, NULL}
};

static PyType_Spec IK_spec = {
    "_marey.IK", sizeof(IKObject), 0, Py_TPFLAGS_DEFAULT | Py_TPFLAGS_DISALLOW_INSTANTIATION,
    IK_slots
};

/* --- Skeleton.ik() ----------------------------------------------------------------------------- */

PyObject *mrpy_skeleton_ik(SkeletonObject *self, PyObject *args, PyObject *kwds)
{
    static const char *func = "Skeleton.ik";
    static char *kwlist[] = {"goals", NULL};
    PyObject *goals_o, *result = NULL;
    mrpy_ik_options a;
    if (mrpy_ik_options_split(func, kwds, kwlist, &a) < 0)
        return NULL;
    if (mrpy_parse_args(func, args, a.rest, "O", kwlist, &goals_o) &&
        mrpy_skel_enter(func, self) == 0) {
        result = (PyObject *)ik_new(func, self, goals_o, &a);
        mrpy_skel_leave(self);
    }
    mrpy_ik_options_clear(&a);
    return result;
}

/* --- the family ------------------------------------------------------------------------------- */

int mrpy_ik_exec(PyObject *module)
{
    const char *solvers[MR_IK_METHOD_COUNT + 1];
    for (int i = 0; i < MR_IK_METHOD_COUNT; i++) {
        solvers[i] = mr_ik_method_name(i);
        if (solvers[i] == NULL) {
            PyErr_SetString(PyExc_SystemError, "_marey: mr_ik_method_name() has a gap");
            return -1;
        }
    }
    solvers[MR_IK_METHOD_COUNT] = NULL;
    if (mrpy_add_type(module, MRPY_TYPE_IK, &IK_spec) < 0 ||
        PyModule_AddIntConstant(module, "TARGET_STRIDE", MR_IK_TARGET_STRIDE) < 0 ||
        PyModule_AddIntConstant(module, "STATS_STRIDE", MR_IK_STATS_STRIDE) < 0)
        return -1;
    const char *const *tables[2] = {solvers, mrpy_ik_option_names};
    const char *const names[2] = {"SOLVERS", "IK_OPTIONS"};
    for (int i = 0; i < 2; i++) {
        PyObject *t = mrpy_tuple_from_names(tables[i]);
        if (t == NULL)
            return -1;
        int rc = PyModule_AddObjectRef(module, names[i], t);
        Py_DECREF(t);
        if (rc < 0)
            return -1;
    }
    return 0;
}

PyMethodDef mrpy_ik_methods[] = {
    {NULL, NULL, 0, NULL} /* a type and Skeleton methods only */
};
