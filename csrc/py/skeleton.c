/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * skeleton.c -- the Skeleton type: construction from arrays, joints, FK, heads/tails, fk_batch,
 * Jacobians. The IK methods (solve, solve_frames) live in ik.c; the object's layout and the
 * helpers both files use are in skeleton_object.h.
 *
 * A heap type made with PyType_FromModuleAndSpec, so methods reach the module state through
 * PyType_GetModule. It holds no reference that could form a cycle (a tuple of str), so it needs
 * no GC support.
 *
 * Threads: fk_batch() releases the GIL around the core and counts its users in `readers`;
 * set_joint() and __init__ refuse while it is nonzero (and while a solve_frames() is `busy`).
 * The flags are only read and written with the GIL held.
 */
#include "common.h"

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

/* RuntimeError when a solve_frames() of this Skeleton runs in another thread. */
int mrpy_skel_check_not_busy(const char *func, SkeletonObject *self, int also_readers)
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

    seq = mrpy_get_seq(func, "parents", parents_o, -1, &n);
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
        int rc = mrpy_parse_index(func, nm, it, &p);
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
        PyObject *it = PySequence_GetItem(seq, i);
        if (it == NULL)
            goto done;
        int rc = mrpy_parse_double(func, nm, it, &lengths[i]);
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
            PyObject *it = PySequence_GetItem(seq, i);
            if (it == NULL)
                goto done;
            int rc = mrpy_parse_choice(func, "inherit_scale", it, inherit_scale_names, &inherit[i]);
            Py_DECREF(it);
            if (rc < 0)
                goto done;
        }
        Py_CLEAR(seq);
    }

    if (names_o != NULL && names_o != Py_None) {
        seq = mrpy_get_seq(func, "names", names_o, n, NULL);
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
                mrpy_type_error(func, s, "%s must be a str", nm);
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
        mrpy_raise_status(func, st, detail);
        goto done;
    }

    /* Success: replace whatever a previous __init__ built. */
    mrpy_skel_clear_cache(self);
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
    mrpy_skel_clear_cache(self);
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
    if (mrpy_skel_check_not_busy(func, self, 1) < 0)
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
        for (int k = 0; k < 3; k++) {
            if (!(j.stiffness[k] >= 0.0 && j.stiffness[k] < 1.0)) {
                PyErr_Format(PyExc_ValueError, "%s(): stiffness[%d] must be in [0, 1)", func, k);
                return NULL;
            }
        }
    }
    if (stretch_o != NULL) {
        if (mrpy_parse_double(func, "stretch", stretch_o, &j.stretch) < 0)
            return NULL;
        if (!(j.stretch >= 0.0 && j.stretch <= 1.0)) {
            PyErr_Format(PyExc_ValueError, "%s(): stretch must be in [0, 1]", func);
            return NULL;
        }
    }
    if (limits_o != Py_None) {
        if (j.kind == MR_JOINT_SPHERICAL) {
            PyObject *seq = mrpy_get_seq(func, "limits", limits_o, -1, NULL);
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
    mrpy_skel_clear_cache(self);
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
        snprintf(detail, sizeof detail, "%s%s",
                 mrpy_bone_label(self, (size_t)bone, lbl, sizeof lbl), hint);
        return mrpy_raise_status(func, st, detail);
    }
    Py_RETURN_NONE;
}

static PyObject *Skeleton_dofs(SkeletonObject *self, PyObject *Py_UNUSED(ignored))
{
    if (mrpy_skel_check_not_busy("Skeleton.dofs", self, 0) < 0)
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
    if (mrpy_skel_check_not_busy("Skeleton.rest_pose", self, 0) < 0)
        return NULL;
    mrpy_module_state *st = mrpy_skel_state((PyObject *)self);
    if (st == NULL)
        return NULL;
    PyObject *arr = mrpy_new_f64_array(st, (Py_ssize_t)(self->n_bones * MR_POSE_STRIDE));
    if (arr == NULL)
        return NULL;
    Py_buffer v;
    size_t cnt;
    if (mrpy_get_f64_buffer("Skeleton.rest_pose", "out", arr, &v, MR_POSE_STRIDE, &cnt, 1) < 0) {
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
    if (mrpy_skel_pose_buffer(func, "pose", self, pose_o, &pv, 0) < 0)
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
    if (mrpy_skel_check_not_busy(func, self, 0) < 0)
        return NULL;
    if (skel_fk_pose(func, self, pose_o) < 0)
        return NULL;
    mrpy_module_state *st = mrpy_skel_state((PyObject *)self);
    if (st == NULL)
        return NULL;
    Py_buffer ov;
    PyObject *res;
    if (mrpy_get_out_buffer(func, st, out_o, &ov, 16, self->n_bones, &res) < 0)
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
    if (mrpy_skel_check_not_busy(func, self, 0) < 0)
        return NULL;
    if (skel_fk_pose(func, self, pose_o) < 0)
        return NULL;
    mrpy_module_state *st = mrpy_skel_state((PyObject *)self);
    if (st == NULL)
        return NULL;
    Py_buffer ov;
    PyObject *res;
    if (mrpy_get_out_buffer(func, st, out_o, &ov, 3, self->n_bones, &res) < 0)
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
    if (mrpy_skel_check_not_busy(func, self, 0) < 0)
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
    self->readers++;
    Py_BEGIN_ALLOW_THREADS
    /* All poses are checked before any is evaluated: on a bad pose, out is left untouched. */
    bad_st = mr_skel_fk_batch(self->skel, count, poses, mats, &bad_pose, &bad_bone);
    Py_END_ALLOW_THREADS
    self->readers--;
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

static PyObject *Skeleton_jacobian(SkeletonObject *self, PyObject *args, PyObject *kwds)
{
    static const char *func = "Skeleton.jacobian";
    static char *kwlist[] = {"pose", "effectors", "tail", "orientation", "out", NULL};
    PyObject *pose_o, *eff_o, *out_o = NULL;
    int tail = 1, orientation = 0;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OO|$ppO:jacobian", kwlist, &pose_o, &eff_o,
                                     &tail, &orientation, &out_o))
        return NULL;
    if (mrpy_skel_check_not_busy(func, self, 0) < 0)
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
        int rc = mrpy_parse_index(func, nm, it, &b);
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
    if (mrpy_skel_pose_buffer(func, "pose", self, pose_o, &pv, 0) < 0)
        goto done;
    const size_t nd = mr_skel_dof_count(self->skel);
    const size_t rows = (size_t)ne * (orientation ? 6 : 3);
    if (mrpy_get_out_buffer(func, st, out_o, &ov, nd ? nd : 1, nd ? rows : 0, &res) < 0) {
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
    {"solve", (PyCFunction)(void (*)(void))mrpy_skeleton_solve, METH_VARARGS | METH_KEYWORDS,
     "solve(goals, targets, pose=None, *, method='sdls', ...) -> SolveResult"},
    {"solve_frames", (PyCFunction)(void (*)(void))mrpy_skeleton_solve_frames,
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

/* The Skeleton type and the skeleton constants. */
int mrpy_skeleton_exec(PyObject *module)
{
    mrpy_module_state *st = mrpy_state(module);
    st->skeleton_type = PyType_FromModuleAndSpec(module, &Skeleton_spec, NULL);
    if (st->skeleton_type == NULL)
        return -1;
    if (PyModule_AddObjectRef(module, "Skeleton", st->skeleton_type) < 0 ||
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
