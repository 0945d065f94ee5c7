/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * skeleton.c -- the Skeleton type: construction from arrays, joints, FK, heads/tails, fk_batch,
 * Jacobians. Skeleton.ik() and the IK type live in ik.c; the object's layout and the
 * helpers both files use are in skeleton_object.h.
 *
 * A heap type made with PyType_FromModuleAndSpec, so methods reach the module state through
 * PyType_GetModule. It holds no reference that could form a cycle (a tuple of str), so it needs
 * no GC support.
 *
 * Shape: a Skeleton never changes shape while one of its methods runs (skeleton_object.h):
 * every method is wrapped by GUARDED (mrpy_skel_enter / mrpy_skel_leave), and __init__ and
 * set_joint() refuse to run while a method is running. Each method acquires every buffer it
 * writes before the one it reads and validates, so no Python code (a buffer exporter's) runs
 * between the validation of an input and its use.
 */
#include "common.h"

#include <limits.h>
#include <stdio.h>
#include <string.h>

#include "skeleton.h"
#include "skeleton_object.h"

static const char *const inherit_scale_names[] = {"FULL", "FIX_SHEAR", "ALIGNED", "AVERAGE",
                                                  "NONE", "NONE_LEGACY", NULL};
static const char *const joint_kind_names[] = {"fixed", "spherical", "revolute", "prismatic",
                                               NULL};
/* mr_dof.kind -> name; MR_DOF_STRETCH (4) follows the joint kinds. */
static const char *const dof_kind_names[] = {"fixed", "spherical", "revolute", "prismatic",
                                             "stretch", NULL};
static const char *const limit_model_names[] = {"blender", "box", NULL};


mrpy_module_state *mrpy_skel_state(PyObject *self)
{
    PyObject *mod = PyType_GetModule(Py_TYPE(self));
    return mod ? mrpy_state(mod) : NULL;
}

/* "bone 3" or "bone 3 ('forearm.L')" into buf, for messages. */
const char *mrpy_bone_label(SkeletonObject *self, size_t b, char *buf, size_t size)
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

int mrpy_skel_enter(const char *func, SkeletonObject *self)
{
    if (self->skel == NULL) {
        PyErr_Format(PyExc_RuntimeError, "%s(): the Skeleton was not initialized", func);
        return -1;
    }
    self->calls++;
    return 0;
}

void mrpy_skel_leave(SkeletonObject *self)
{
    self->calls--;
}

/* RuntimeError unless no method of this Skeleton (nor of an IK on it) is running: what may
 * change its shape or joints (__init__, set_joint) calls this first. */
static int check_unused(const char *func, SkeletonObject *self, const char *what)
{
    if (self->calls == 0)
        return 0;
    PyErr_Format(PyExc_RuntimeError, "%s(): cannot %s while a method of this Skeleton or of an IK "
                 "built on it is running (in another thread, or in a callback of its arguments)",
                 func, what);
    return -1;
}

/* A method wrapped in mrpy_skel_enter / mrpy_skel_leave: Skeleton_<name> around <name>_impl. */
#define GUARDED(name, func)                                                                    \
    static PyObject *Skeleton_##name(SkeletonObject *self, PyObject *args, PyObject *kwds)     \
    {                                                                                          \
        if (mrpy_skel_enter(func, self) < 0)                                                   \
            return NULL;                                                                       \
        PyObject *result = name##_impl(self, args, kwds);                                      \
        mrpy_skel_leave(self);                                                                 \
        return result;                                                                         \
    }

/* A pose buffer of exactly n_bones x 10 numbers, validated by the core. The caller releases
 * `view` on success. */
int mrpy_skel_pose_buffer(const char *func, const char *name, SkeletonObject *self,
                          PyObject *obj, Py_buffer *view, int writable)
{
    size_t count;
    if (mrpy_get_f64_buffer(func, name, obj, view, MR_POSE_STRIDE, &count, writable) < 0)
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
        snprintf(detail, sizeof detail, "%s, %s", name,
                 mrpy_bone_label(self, bad, lbl, sizeof lbl));
        mrpy_raise_status(func, st, detail);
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
    if (!mrpy_parse_args(func, args, kwds, "OOO|$OOOOO", kwlist, &parents_o, &rest_o,
                         &lengths_o, &connected_o, &inherit_rot_o, &inherit_scale_o, &local_loc_o,
                         &names_o))
        return -1;
    if (check_unused(func, self, "re-initialize it") < 0)
        return -1;
    /* Counted as running (without mrpy_skel_enter: the first __init__ has no skeleton yet), so
     * a callback of the arguments below cannot re-initialize it meanwhile. */
    self->calls++;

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

    seq = mrpy_get_seq(func, "parents", parents_o, -1, &n);
    if (seq == NULL)
        goto done;
    if (n == 0) {
        PyErr_SetString(PyExc_ValueError, "Skeleton(): needs at least one bone (parents is empty)");
        goto done;
    }
    /* Bone indices are C ints, and n x 16 doubles must fit in memory: a sequence claiming 2**61
     * items fails here, before anything is read or allocated. */
    if (n > INT_MAX || (size_t)n > (size_t)PY_SSIZE_T_MAX / (16 * sizeof(double))) {
        PyErr_Format(PyExc_MemoryError, "Skeleton(): too many bones (%zd)", n);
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
        if (mrpy_parse_index(func, nm, PyTuple_GetItem(seq, i), &p) < 0)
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
    if (mrpy_get_f64_buffer(func, "rest", rest_o, &rest, 16, &n_rest, 0) < 0)
        goto done;
    have_rest = 1;
    if (n_rest != (size_t)n) {
        PyErr_Format(PyExc_ValueError, "Skeleton(): rest must hold n_bones x 16 = %zd numbers, "
                     "not %zu", n * 16, n_rest * 16);
        goto done;
    }

    seq = mrpy_get_seq(func, "lengths", lengths_o, n, NULL);
    if (seq == NULL)
        goto done;
    for (Py_ssize_t i = 0; i < n; i++) {
        char nm[48];
        snprintf(nm, sizeof nm, "lengths[%zd]", i);
        if (mrpy_parse_double(func, nm, PyTuple_GetItem(seq, i), &lengths[i]) < 0)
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
    if (mrpy_parse_bools(func, "connected", connected_o, n, conn) < 0 ||
        mrpy_parse_bools(func, "inherit_rotation", inherit_rot_o, n, inh_rot) < 0 ||
        mrpy_parse_bools(func, "local_location", local_loc_o, n, loc_loc) < 0)
        goto done;
    for (Py_ssize_t i = 0; i < n; i++)
        flags[i] = (conn[i] ? MR_BONE_CONNECTED : 0u) | (inh_rot[i] ? 0u : MR_BONE_NO_INHERIT_ROT)
                   | (loc_loc[i] ? 0u : MR_BONE_NO_LOCAL_LOCATION);

    if (inherit_scale_o != NULL && inherit_scale_o != Py_None) {
        seq = mrpy_get_seq(func, "inherit_scale", inherit_scale_o, n, NULL);
        if (seq == NULL)
            goto done;
        for (Py_ssize_t i = 0; i < n; i++) {
            if (mrpy_parse_choice(func, "inherit_scale", PyTuple_GetItem(seq, i),
                                  inherit_scale_names, &inherit[i]) < 0)
                goto done;
        }
        Py_CLEAR(seq);
    }

    if (names_o != NULL && names_o != Py_None) {
        seq = mrpy_get_seq(func, "names", names_o, n, NULL);
        if (seq == NULL)
            goto done;
        names = seq; /* a tuple snapshot already */
        seq = NULL;
        for (Py_ssize_t i = 0; i < n; i++) {
            PyObject *s = PyTuple_GetItem(names, i);
            if (s == NULL)
                goto done;
            if (!PyUnicode_Check(s)) {
                char nm[48];
                snprintf(nm, sizeof nm, "names[%zd]", i);
                mrpy_type_error(func, s, "%s must be a str", nm);
                goto done;
            }
        }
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
        mrpy_raise_status(func, st, detail);
        goto done;
    }

    /* Success: replace whatever a previous __init__ built. An IK built on the old skeleton
     * holds no pointer into it that it would use again: it checks the generation first. */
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
    self->generation++;
    ret = 0;
done:
    self->calls--;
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
    if (mrpy_parse_vec(func, name, obj, v, 2) < 0)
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

static PyObject *set_joint_impl(SkeletonObject *self, PyObject *args, PyObject *kwds)
{
    static const char *func = "Skeleton.set_joint";
    static char *kwlist[] = {"bone", "kind", "axis", "lock", "limits", "limit_model", "stiffness",
                             "stretch", NULL};
    PyObject *bone_o, *kind_o = NULL, *axis_o = NULL, *lock_o = NULL, *limits_o = Py_None,
             *model_o = NULL, *stiff_o = NULL, *stretch_o = NULL;
    if (!mrpy_parse_args(func, args, kwds, "O|O$OOOOOO", kwlist, &bone_o, &kind_o, &axis_o,
                         &lock_o, &limits_o, &model_o, &stiff_o, &stretch_o))
        return NULL;
    long bone;
    if (mrpy_parse_index(func, "bone", bone_o, &bone) < 0)
        return NULL;
    if (bone < 0 || (size_t)bone >= self->n_bones) {
        PyErr_Format(PyExc_ValueError, "%s(): bone %ld out of range (the skeleton has %zu bones)",
                     func, bone, self->n_bones);
        return NULL;
    }
    mr_joint_def j = mr_joint_def_default();
    if (kind_o != NULL && mrpy_parse_choice(func, "kind", kind_o, joint_kind_names, &j.kind) < 0)
        return NULL;
    if (axis_o != NULL && mrpy_parse_vec(func, "axis", axis_o, j.axis, 3) < 0)
        return NULL;
    if (lock_o != NULL) {
        unsigned char lk[3] = {j.lock[0], j.lock[1], j.lock[2]}; /* lock=None: the defaults */
        if (mrpy_parse_bools(func, "lock", lock_o, 3, lk) < 0)
            return NULL;
        memcpy(j.lock, lk, 3);
    }
    if (model_o != NULL &&
        mrpy_parse_choice(func, "limit_model", model_o, limit_model_names, &j.limit_model) < 0)
        return NULL;
    if (stiff_o != NULL) {
        /* Spherical joints take one stiffness per axis; 1-DOF joints take one number or a
         * sequence whose first item is used. */
        if (j.kind != MR_JOINT_SPHERICAL && PyNumber_Check(stiff_o) && !PySequence_Check(stiff_o)) {
            if (mrpy_parse_double(func, "stiffness", stiff_o, &j.stiffness[0]) < 0)
                return NULL;
        } else if (mrpy_parse_vec(func, "stiffness", stiff_o, j.stiffness, 3) < 0) {
            return NULL;
        }
    }
    if (stretch_o != NULL && mrpy_parse_double(func, "stretch", stretch_o, &j.stretch) < 0)
        return NULL;
    if (limits_o != Py_None && j.kind == MR_JOINT_SPHERICAL) {
        PyObject *seq = mrpy_get_seq(func, "limits", limits_o, -1, NULL);
        if (seq == NULL)
            return NULL;
        if (PyTuple_Size(seq) != 3) {
            Py_DECREF(seq);
            PyErr_Format(PyExc_ValueError, "%s(): limits of a spherical joint must be 3 items "
                         "(X, Y, Z), each None or (min, max)", func);
            return NULL;
        }
        for (int k = 0; k < 3; k++) {
            char nm[32];
            snprintf(nm, sizeof nm, "limits[%d]", k);
            int rc = parse_limit_pair(func, nm, PyTuple_GetItem(seq, k), &j.limit_min[k],
                                      &j.limit_max[k]);
            if (rc < 0) {
                Py_DECREF(seq);
                return NULL;
            }
            j.use_limit[k] = (unsigned char)rc;
        }
        Py_DECREF(seq);
    } else if (limits_o != Py_None && j.kind != MR_JOINT_FIXED) {
        int rc = parse_limit_pair(func, "limits", limits_o, &j.limit_min[0], &j.limit_max[0]);
        if (rc < 0)
            return NULL;
        j.use_limit[0] = (unsigned char)rc;
    }
    /* The core validates the joint (ranges of stiffness, stretch, limits; the axis). */
    mr_status st = mr_skel_set_joint(self->skel, (size_t)bone, &j);
    if (st != MR_OK) {
        char lbl[160];
        const char *hint = "";
        if (st == MR_ERR_ZERO)
            hint = ": axis must not be zero";
        else if (st == MR_ERR_RANGE)
            hint = ": stiffness must be in [0, 1), stretch in [0, 1], each limit min <= max";
        else if (st == MR_ERR_ARG && j.kind == MR_JOINT_PRISMATIC &&
                 (mr_skel_flags(self->skel, (size_t)bone) & MR_BONE_CONNECTED))
            hint = ": a connected bone cannot be prismatic (Blender ignores its location)";
        char detail[256];
        snprintf(detail, sizeof detail, "%s%s",
                 mrpy_bone_label(self, (size_t)bone, lbl, sizeof lbl), hint);
        return mrpy_raise_status(func, st, detail);
    }
    self->generation++; /* the IKs built on the old DOF table are stale */
    Py_RETURN_NONE;
}

/* set_joint changes the DOF table: refused while any method runs, then guarded itself (so a
 * callback of its own arguments cannot re-initialize the Skeleton under it). */
static PyObject *Skeleton_set_joint(SkeletonObject *self, PyObject *args, PyObject *kwds)
{
    static const char *func = "Skeleton.set_joint";
    if (check_unused(func, self, "change a joint") < 0 || mrpy_skel_enter(func, self) < 0)
        return NULL;
    PyObject *result = set_joint_impl(self, args, kwds);
    mrpy_skel_leave(self);
    return result;
}

static PyObject *dofs_impl(SkeletonObject *self, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {NULL};
    if (!mrpy_parse_args("Skeleton.dofs", args, kwds, "", kwlist))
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
GUARDED(dofs, "Skeleton.dofs")

/* A pose of n bones at rest (location 0, identity quaternion, unit scale) into p. */
static void fill_rest_pose(double *p, size_t n)
{
    memset(p, 0, n * MR_POSE_STRIDE * sizeof *p);
    for (size_t b = 0; b < n; b++) {
        double *q = p + b * MR_POSE_STRIDE;
        q[3] = 1.0;               /* identity quaternion (w first) */
        q[7] = q[8] = q[9] = 1.0; /* unit scale */
    }
}

PyObject *mrpy_skel_rest_pose(const char *func, SkeletonObject *self)
{
    mrpy_module_state *st = mrpy_skel_state((PyObject *)self);
    if (st == NULL)
        return NULL;
    Py_buffer v;
    PyObject *arr;
    if (mrpy_get_out_buffer(func, st, NULL, &v, MR_POSE_STRIDE, self->n_bones, &arr) < 0)
        return NULL;
    fill_rest_pose((double *)v.buf, self->n_bones);
    PyBuffer_Release(&v);
    return arr;
}

static PyObject *rest_pose_impl(SkeletonObject *self, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {NULL};
    if (!mrpy_parse_args("Skeleton.rest_pose", args, kwds, "", kwlist))
        return NULL;
    return mrpy_skel_rest_pose("Skeleton.rest_pose", self);
}
GUARDED(rest_pose, "Skeleton.rest_pose")

/* --- FK ------------------------------------------------------------------------------------ */

/* fk (what = 0: n x 16 matrices), heads (1: n x 3) or tails (2: n x 3) of one pose. The out
 * buffer is acquired before the pose (see the top of this file); FK goes through self->mats,
 * so an out that shares memory with the pose is harmless. */
static PyObject *fk_points(const char *func, SkeletonObject *self, PyObject *args,
                           PyObject *kwds, int what)
{
    static char *kwlist[] = {"pose", "out", NULL};
    PyObject *pose_o, *out_o = NULL;
    if (!mrpy_parse_args(func, args, kwds, "O|O", kwlist, &pose_o, &out_o))
        return NULL;
    mrpy_module_state *st = mrpy_skel_state((PyObject *)self);
    if (st == NULL)
        return NULL;
    const size_t n = self->n_bones;
    Py_buffer ov, pv;
    PyObject *res;
    if (mrpy_get_out_buffer(func, st, out_o, &ov, what ? 3 : 16, n, &res) < 0)
        return NULL;
    if (mrpy_skel_pose_buffer(func, "pose", self, pose_o, &pv, 0) < 0) {
        PyBuffer_Release(&ov);
        Py_DECREF(res);
        return NULL;
    }
    mr_skel_fk_unchecked(self->skel, (const double *)pv.buf, self->mats);
    PyBuffer_Release(&pv);
    double *o = (double *)ov.buf;
    if (what == 0) {
        memcpy(o, self->mats, n * 16 * sizeof(double));
    } else {
        for (size_t b = 0; b < n; b++) {
            const double local[3] = {0.0, what == 2 ? mr_skel_length(self->skel, b) : 0.0, 0.0};
            mr_skel_point(self->mats, b, local, o + 3 * b);
        }
    }
    PyBuffer_Release(&ov);
    return res;
}

static PyObject *fk_impl(SkeletonObject *self, PyObject *args, PyObject *kwds)
{
    return fk_points("Skeleton.fk", self, args, kwds, 0);
}
GUARDED(fk, "Skeleton.fk")

static PyObject *heads_impl(SkeletonObject *self, PyObject *args, PyObject *kwds)
{
    return fk_points("Skeleton.heads", self, args, kwds, 1);
}
GUARDED(heads, "Skeleton.heads")

static PyObject *tails_impl(SkeletonObject *self, PyObject *args, PyObject *kwds)
{
    return fk_points("Skeleton.tails", self, args, kwds, 2);
}
GUARDED(tails, "Skeleton.tails")

static PyObject *fk_batch_impl(SkeletonObject *self, PyObject *args, PyObject *kwds)
{
    static const char *func = "Skeleton.fk_batch";
    static char *kwlist[] = {"poses", "out", NULL};
    PyObject *poses_o, *out_o = NULL;
    if (!mrpy_parse_args(func, args, kwds, "O|O", kwlist, &poses_o, &out_o))
        return NULL;
    mrpy_module_state *st = mrpy_skel_state((PyObject *)self);
    if (st == NULL)
        return NULL;
    const size_t n = self->n_bones;
    Py_buffer pv, ov;
    size_t count;
    if (mrpy_get_f64_buffer(func, "poses", poses_o, &pv, n * MR_POSE_STRIDE, &count, 0) < 0)
        return NULL;
    PyObject *res;
    if (mrpy_get_out_buffer(func, st, out_o, &ov, n * 16, count, &res) < 0) {
        PyBuffer_Release(&pv);
        return NULL;
    }
    if (mrpy_buffers_overlap(&pv, &ov)) {
        PyErr_Format(PyExc_ValueError, "%s(): out must not overlap poses", func);
        goto error;
    }
    const double *poses = (const double *)pv.buf;
    double *mats = (double *)ov.buf;
    mr_status bad_st = MR_OK;
    size_t bad_pose = 0, bad_bone = 0;
    Py_BEGIN_ALLOW_THREADS
    /* All poses are checked before any is evaluated: on a bad pose, out is left untouched. */
    bad_st = mr_skel_fk_batch(self->skel, count, poses, mats, &bad_pose, &bad_bone);
    Py_END_ALLOW_THREADS
    if (bad_st != MR_OK) {
        char lbl[160], detail[256];
        snprintf(detail, sizeof detail, "poses[%zu], %s", bad_pose,
                 mrpy_bone_label(self, bad_bone, lbl, sizeof lbl));
        mrpy_raise_status(func, bad_st, detail);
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
GUARDED(fk_batch, "Skeleton.fk_batch")

static PyObject *jacobian_impl(SkeletonObject *self, PyObject *args, PyObject *kwds)
{
    static const char *func = "Skeleton.jacobian";
    static char *kwlist[] = {"pose", "effectors", "tail", "orientation", "out", NULL};
    PyObject *pose_o, *eff_o, *out_o = NULL;
    int tail = 1, orientation = 0;
    if (!mrpy_parse_args(func, args, kwds, "OO|$ppO", kwlist, &pose_o, &eff_o, &tail,
                         &orientation, &out_o))
        return NULL;
    mrpy_module_state *st = mrpy_skel_state((PyObject *)self);
    if (st == NULL)
        return NULL;
    Py_ssize_t ne;
    PyObject *seq = mrpy_get_seq(func, "effectors", eff_o, -1, &ne);
    if (seq == NULL)
        return NULL;
    PyObject *res = NULL;
    size_t *eb = PyMem_Calloc((size_t)ne + 1, sizeof *eb);
    double *el = PyMem_Calloc((size_t)ne + 1, 3 * sizeof *el);
    unsigned char *orient = PyMem_Calloc((size_t)ne + 1, 1);
    if (eb == NULL || el == NULL || orient == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    for (Py_ssize_t e = 0; e < ne; e++) {
        char nm[48];
        long b;
        snprintf(nm, sizeof nm, "effectors[%zd]", e);
        if (mrpy_parse_index(func, nm, PyTuple_GetItem(seq, e), &b) < 0)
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
    const size_t nd = mr_skel_dof_count(self->skel);
    const size_t rows = (size_t)ne * (orientation ? 6 : 3);
    Py_buffer pv, ov;
    if (mrpy_get_out_buffer(func, st, out_o, &ov, nd ? nd : 1, nd ? rows : 0, &res) < 0)
        goto done;
    if (mrpy_skel_pose_buffer(func, "pose", self, pose_o, &pv, 0) < 0) {
        PyBuffer_Release(&ov);
        Py_CLEAR(res);
        goto done;
    }
    /* The Jacobian reads the pose while it writes out. */
    if (mrpy_buffers_overlap(&pv, &ov)) {
        PyErr_Format(PyExc_ValueError, "%s(): out must not overlap pose", func);
        Py_CLEAR(res);
    } else if (nd > 0 && ne > 0) {
        mr_skel_fk_unchecked(self->skel, (const double *)pv.buf, self->mats);
        mr_skel_jacobian(self->skel, (const double *)pv.buf, self->mats, (size_t)ne, eb, el,
                         orient, nd, NULL, (double *)ov.buf);
    }
    PyBuffer_Release(&pv);
    PyBuffer_Release(&ov);
done:
    Py_DECREF(seq);
    PyMem_Free(eb);
    PyMem_Free(el);
    PyMem_Free(orient);
    return res;
}
GUARDED(jacobian, "Skeleton.jacobian")

/* --- inverse FK (basis_from_matrices) -------------------------------------------------------- */

static const char *const MATRIX_LAYOUTS[] = {"row", "column", NULL};

/* A C-contiguous float32 or float64 buffer of matrices (Blender's pose matrices are float32):
 * *is_f32 says which, *count the number of values. 0, or -1 with an exception set and nothing
 * held. */
static int get_matrix_buffer(const char *func, const char *name, PyObject *obj, Py_buffer *view,
                             int *is_f32, size_t *count)
{
    if (PyObject_GetBuffer(obj, view, PyBUF_RECORDS_RO) < 0) {
        view->obj = NULL;
        PyErr_Clear();
        return mrpy_type_error(func, obj, "%s must be a C-contiguous float32 or float64 buffer "
                               "(array('f'), array('d'), memoryview, numpy)", name);
    }
    const char *fmt = view->format ? view->format : "B";
    const union { unsigned short u; unsigned char c[2]; } probe = {1};
    const char native = probe.c[0] ? '<' : '>';
    if (fmt[0] == '@' || fmt[0] == '=' || fmt[0] == native)
        fmt++;
    if (fmt[0] == 'f' && fmt[1] == '\0' && view->itemsize == 4) {
        *is_f32 = 1;
    } else if (fmt[0] == 'd' && fmt[1] == '\0' && view->itemsize == 8) {
        *is_f32 = 0;
    } else {
        PyErr_Format(PyExc_TypeError, "%s(): %s must hold float32 ('f') or float64 ('d'), not "
                     "format '%s' with itemsize %zd", func, name, fmt, view->itemsize);
        PyBuffer_Release(view);
        return -1;
    }
    if (!PyBuffer_IsContiguous(view, 'C')) {
        PyErr_Format(PyExc_ValueError, "%s(): %s must be C-contiguous", func, name);
        PyBuffer_Release(view);
        return -1;
    }
    *count = (size_t)view->len / (size_t)view->itemsize;
    return 0;
}

/* A sequence of n skeleton bone indices (or matrix rows) < limit into a new PyMem array. */
static int parse_indices(const char *func, const char *name, PyObject *obj, size_t limit,
                         const char *limit_what, size_t **out, Py_ssize_t *len)
{
    Py_ssize_t got;
    PyObject *seq = mrpy_get_seq(func, name, obj, -1, &got);
    *out = NULL;
    if (seq == NULL)
        return -1;
    if ((*out = PyMem_Calloc((size_t)got + 1, sizeof **out)) == NULL) {
        Py_DECREF(seq);
        PyErr_NoMemory();
        return -1;
    }
    for (Py_ssize_t i = 0; i < got; i++) {
        char nm[48];
        long b;
        snprintf(nm, sizeof nm, "%s[%zd]", name, i);
        if (mrpy_parse_index(func, nm, PyTuple_GetItem(seq, i), &b) < 0)
            goto error;
        if (b < 0 || (size_t)b >= limit) {
            PyErr_Format(PyExc_ValueError, "%s(): %s = %ld out of range (%s %zu)", func, nm, b,
                         limit_what, limit);
            goto error;
        }
        (*out)[i] = (size_t)b;
    }
    Py_DECREF(seq);
    *len = got;
    return 0;
error:
    Py_DECREF(seq);
    PyMem_Free(*out);
    *out = NULL;
    return -1;
}

static PyObject *basis_from_matrices_impl(SkeletonObject *self, PyObject *args, PyObject *kwds)
{
    static const char *func = "Skeleton.basis_from_matrices";
    static char *kwlist[] = {"matrices", "bones", "base", "rows", "layout", NULL};
    PyObject *mats_o, *bones_o, *base_o, *rows_o = Py_None, *layout_o = NULL;
    if (!mrpy_parse_args(func, args, kwds, "OOO|$OO", kwlist, &mats_o, &bones_o, &base_o,
                         &rows_o, &layout_o))
        return NULL;
    int column = 0;
    if (layout_o != NULL &&
        mrpy_parse_choice(func, "layout", layout_o, MATRIX_LAYOUTS, &column) < 0)
        return NULL;
    const size_t n = self->n_bones;
    size_t *bones = NULL, *rows = NULL;
    Py_ssize_t nb = 0, nr = 0;
    PyObject *res = NULL;
    if (parse_indices(func, "bones", bones_o, n, "the skeleton has bones:", &bones, &nb) < 0)
        return NULL;
    for (Py_ssize_t j = 1; j < nb; j++)
        if (bones[j] <= bones[j - 1]) {
            PyErr_Format(PyExc_ValueError, "%s(): bones must be strictly increasing (parents "
                         "first), but bones[%zd] = %zu follows %zu", func, j, bones[j],
                         bones[j - 1]);
            PyMem_Free(bones);
            return NULL;
        }
    Py_buffer bv, mv;
    size_t n_frames = 0, n_values = 0;
    int is_f32 = 0;
    /* base is written: acquired (and its size checked) before the matrices are read. */
    if (mrpy_get_f64_buffer(func, "base", base_o, &bv, n * MR_POSE_STRIDE, &n_frames, 1) < 0) {
        PyMem_Free(bones);
        return NULL;
    }
    if (get_matrix_buffer(func, "matrices", mats_o, &mv, &is_f32, &n_values) < 0) {
        PyBuffer_Release(&bv);
        PyMem_Free(bones);
        return NULL;
    }
    size_t rows_per_frame = n;
    if (mrpy_buffers_overlap(&bv, &mv)) {
        PyErr_Format(PyExc_ValueError, "%s(): base must not overlap matrices", func);
        goto done;
    }
    if (n_frames == 0 ? n_values != 0 : n_values % (16 * n_frames) != 0) {
        PyErr_Format(PyExc_ValueError, "%s(): matrices must hold frames x rows x 16 numbers for "
                     "the %zu frames of base, not %zu", func, n_frames, n_values);
        goto done;
    }
    if (n_frames)
        rows_per_frame = n_values / (16 * n_frames);
    if (rows_o != Py_None) {
        if (parse_indices(func, "rows", rows_o, rows_per_frame ? rows_per_frame : 1,
                          "matrices has rows a frame:", &rows, &nr) < 0)
            goto done;
        if (nr != nb) {
            PyErr_Format(PyExc_ValueError, "%s(): rows must have one item per bone (%zd), not "
                         "%zd", func, nb, nr);
            goto done;
        }
    } else if (n_frames && rows_per_frame != n) {
        PyErr_Format(PyExc_ValueError, "%s(): without rows, matrices must hold frames x n_bones "
                     "x 16 = %zu numbers, not %zu", func, n_frames * n * 16, n_values);
        goto done;
    }
    double residual = 0.0;
    size_t bad_frame = 0, bad_bone = 0;
    mr_status st;
    Py_BEGIN_ALLOW_THREADS
    st = mr_skel_basis_from_matrices(self->skel, n_frames, is_f32 ? (const float *)mv.buf : NULL,
                                     is_f32 ? NULL : (const double *)mv.buf, column,
                                     rows_per_frame, (size_t)nb, bones, rows, (double *)bv.buf,
                                     &residual, &bad_frame, &bad_bone);
    Py_END_ALLOW_THREADS
    if (st != MR_OK) {
        char lbl[160], detail[256];
        if (bad_bone != (size_t)-1 && bad_bone < n)
            snprintf(detail, sizeof detail, "frame %zu, %s", bad_frame,
                     mrpy_bone_label(self, bad_bone, lbl, sizeof lbl));
        else
            snprintf(detail, sizeof detail, "frame %zu", bad_frame);
        mrpy_raise_status(func, st, detail);
        goto done;
    }
    res = PyFloat_FromDouble(residual);
done:
    PyBuffer_Release(&mv);
    PyBuffer_Release(&bv);
    PyMem_Free(bones);
    PyMem_Free(rows);
    return res;
}
GUARDED(basis_from_matrices, "Skeleton.basis_from_matrices")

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

#define METHOD(name, doc)                                                                      \
    {#name, (PyCFunction)(void (*)(void))Skeleton_##name, METH_VARARGS | METH_KEYWORDS, doc}

static PyMethodDef Skeleton_methods[] = {
    METHOD(set_joint, "set_joint(bone, kind='spherical', *, axis, lock, limits, limit_model, "
                      "stiffness, stretch)"),
    METHOD(dofs, "dofs() -> ((bone, kind, axis), ...) in Jacobian column order"),
    METHOD(rest_pose, "rest_pose() -> array('d') of n_bones x 10 (identity basis)"),
    METHOD(fk, "fk(pose, out=None) -> n_bones x 16 pose matrices"),
    METHOD(heads, "heads(pose, out=None) -> n_bones x 3"),
    METHOD(tails, "tails(pose, out=None) -> n_bones x 3"),
    METHOD(fk_batch, "fk_batch(poses, out=None) -> N x n_bones x 16 (GIL released)"),
    METHOD(basis_from_matrices, "basis_from_matrices(matrices, bones, base, *, rows=None, "
                                "layout='row') -> max residual: inverse FK into base (in place)"),
    METHOD(jacobian, "jacobian(pose, effectors, *, tail=True, orientation=False, out=None) -> "
                     "rows x n_dofs"),
    {"ik", (PyCFunction)(void (*)(void))mrpy_skeleton_ik, METH_VARARGS | METH_KEYWORDS,
     "ik(goals, **options) -> IK: the workspace of one goal set, built once"},
    {NULL, NULL, 0, NULL}
};

#undef METHOD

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

/* The Skeleton type and the skeleton constants. */
int mrpy_skeleton_exec(PyObject *module)
{
    if (mrpy_add_type(module, MRPY_TYPE_SKELETON, &Skeleton_spec) < 0 ||
        PyModule_AddIntConstant(module, "POSE_STRIDE", MR_POSE_STRIDE) < 0)
        return -1;
    const char *const *tables[3] = {inherit_scale_names, joint_kind_names, limit_model_names};
    const char *const tnames[3] = {"INHERIT_SCALE", "JOINT_KINDS", "LIMIT_MODELS"};
    for (int i = 0; i < 3; i++) {
        PyObject *t = mrpy_tuple_from_names(tables[i]);
        if (t == NULL)
            return -1;
        if (PyModule_AddObject(module, tnames[i], t) < 0) {
            Py_DECREF(t);
            return -1;
        }
    }
    return 0;
}

PyMethodDef mrpy_skeleton_methods[] = {
    {NULL, NULL, 0, NULL} /* the type only */
};
