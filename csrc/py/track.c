/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * py/track.c -- the binding family "track": csrc/track.h's batch kernels over rotation tracks.
 *
 *   pose_quat_normalize(q)                        n*4 -> n*4, Blender's zero rule
 *   axis_angle_track_to_quat(aa)                  n*4 (angle, x, y, z) -> n*4 quaternions
 *   quat_track_to_axis_angle(q, seed=None)        n*4 -> n*4 continuous (angle, x, y, z)
 *   quat_track_to_euler_snap(q, order, compat=None)  n*4 -> n*3, gimbal lock snapped
 *   slerp_refine(frames, quats, target, tolerance, min_segment, samples, compat=None)
 *       -> (frames, quats, max_error, unmet)
 *   merge_frames(frames, eps)                     sorted, frames within eps of a kept one dropped
 *
 * Inputs: C-contiguous float64 buffers (array('d'), memoryview, numpy), flat; vectors (seed,
 * compat) any sequence of floats, parsed into C values before any buffer is taken. The GIL is
 * released around the kernels. Outputs are new array('d').
 * Errors: TypeError / ValueError whose message starts with the function's name.
 */
#include "common.h"

#include <stdint.h>
#include <string.h>

#include "track.h"

/* "func(): <status>: at row i of <name>" when a row is at fault, else the bare status. */
static PyObject *track_raise(const char *func, mr_status st, const char *name, size_t index,
                             int indexed)
{
    if (!indexed)
        return mrpy_raise_status(func, st, NULL);
    char detail[96];
    PyOS_snprintf(detail, sizeof detail, "at row %zu of %s", index, name);
    return mrpy_raise_status(func, st, detail);
}

/* One input track -> one output track of the same row count. */
typedef enum { T_POSE_QUAT, T_AXIS_ANGLE_TO_QUAT, T_QUAT_TO_AXIS_ANGLE, T_QUAT_TO_EULER } track_op;

static PyObject *track_map(PyObject *module, const char *func, track_op op, PyObject *args,
                           PyObject *kwargs)
{
    static char *kw_q[] = {"q", NULL};
    static char *kw_aa[] = {"aa", NULL};
    static char *kw_seed[] = {"q", "seed", NULL};
    static char *kw_euler[] = {"q", "order", "compat", NULL};
    PyObject *oin, *oextra = NULL, *oorder = NULL;
    int ok;
    switch (op) {
    case T_POSE_QUAT: ok = mrpy_parse_args(func, args, kwargs, "O", kw_q, &oin); break;
    case T_AXIS_ANGLE_TO_QUAT: ok = mrpy_parse_args(func, args, kwargs, "O", kw_aa, &oin); break;
    case T_QUAT_TO_AXIS_ANGLE:
        ok = mrpy_parse_args(func, args, kwargs, "O|O", kw_seed, &oin, &oextra);
        break;
    default:
        ok = mrpy_parse_args(func, args, kwargs, "OO|O", kw_euler, &oin, &oorder, &oextra);
        break;
    }
    if (!ok)
        return NULL;
    /* Every argument parsed into C values before any buffer is taken: a callback of a caller's
     * object (__float__ of a seed component) cannot change a buffer's size after it is read. */
    mr_euler_order order = MR_EULER_XYZ;
    if (op == T_QUAT_TO_EULER && mrpy_parse_order(func, oorder, &order) < 0)
        return NULL;
    double extra[4];
    Py_ssize_t extra_w = op == T_QUAT_TO_EULER ? 3 : 4;
    int has_extra = mrpy_parse_opt_vec(func, op == T_QUAT_TO_EULER ? "compat" : "seed", oextra,
                                       extra, extra_w);
    if (has_extra < 0)
        return NULL;
    const char *in_name = op == T_AXIS_ANGLE_TO_QUAT ? "aa" : "q";
    size_t out_w = op == T_QUAT_TO_EULER ? 3 : 4;
    Py_buffer bin = {0}, bo = {0};
    size_t n, bad = 0;
    PyObject *result = NULL;
    if (mrpy_get_f64_buffer(func, in_name, oin, &bin, 4, &n, 0) < 0)
        return NULL;
    if (mrpy_get_out_buffer(func, mrpy_state(module), NULL, &bo, out_w, n, &result) < 0) {
        PyBuffer_Release(&bin);
        return NULL;
    }
    const double *in = bin.buf;
    double *out = bo.buf;
    const double *ex = has_extra ? extra : NULL;
    mr_status st = MR_OK;
    Py_BEGIN_ALLOW_THREADS
    switch (op) {
    case T_POSE_QUAT: st = mr_track_pose_quat_n(in, n, out, &bad); break;
    case T_AXIS_ANGLE_TO_QUAT: st = mr_track_axis_angle_to_quat_n(in, n, out, &bad); break;
    case T_QUAT_TO_AXIS_ANGLE: st = mr_track_quat_to_axis_angle_n(in, n, ex, out, &bad); break;
    case T_QUAT_TO_EULER: st = mr_track_quat_to_euler_snap_n(in, order, ex, n, out, &bad); break;
    }
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&bin);
    PyBuffer_Release(&bo);
    if (st) {
        Py_DECREF(result);
        return track_raise(func, st, in_name, bad, n > 0);
    }
    return result;
}

static PyObject *py_pose_quat_normalize(PyObject *self, PyObject *args, PyObject *kwargs)
{
    return track_map(self, "pose_quat_normalize", T_POSE_QUAT, args, kwargs);
}

static PyObject *py_axis_angle_track_to_quat(PyObject *self, PyObject *args, PyObject *kwargs)
{
    return track_map(self, "axis_angle_track_to_quat", T_AXIS_ANGLE_TO_QUAT, args, kwargs);
}

static PyObject *py_quat_track_to_axis_angle(PyObject *self, PyObject *args, PyObject *kwargs)
{
    return track_map(self, "quat_track_to_axis_angle", T_QUAT_TO_AXIS_ANGLE, args, kwargs);
}

static PyObject *py_quat_track_to_euler_snap(PyObject *self, PyObject *args, PyObject *kwargs)
{
    return track_map(self, "quat_track_to_euler_snap", T_QUAT_TO_EULER, args, kwargs);
}

static PyObject *py_slerp_refine(PyObject *self, PyObject *args, PyObject *kwargs)
{
    const char *func = "slerp_refine";
    static char *kw[] = {"frames", "quats", "target", "tolerance", "min_segment", "samples",
                         "compat", NULL};
    PyObject *ofr, *oq, *otarget, *otol, *omin, *osamples, *ocompat = NULL;
    if (!mrpy_parse_args(func, args, kwargs, "OOOOOO|O", kw, &ofr, &oq, &otarget, &otol, &omin,
                         &osamples, &ocompat))
        return NULL;
    double tol, min_seg, compat[3];
    long samples;
    if (mrpy_parse_double(func, "tolerance", otol, &tol) < 0 ||
        mrpy_parse_double(func, "min_segment", omin, &min_seg) < 0 ||
        mrpy_parse_index(func, "samples", osamples, &samples) < 0)
        return NULL;
    if (!(tol > 0.0) || !(min_seg > 0.0) || samples < 1 || samples > 1 << 20) {
        PyErr_Format(PyExc_ValueError, "%s(): tolerance and min_segment must be positive, "
                     "samples in [1, 2**20]", func);
        return NULL;
    }
    int target = MR_TRACK_TARGET_QUAT;
    if (!PyUnicode_Check(otarget))
        return mrpy_type_error(func, otarget, "target must be 'QUATERNION' or an Euler order"),
               NULL;
    if (PyUnicode_CompareWithASCIIString(otarget, "QUATERNION") != 0) {
        mr_euler_order order;
        if (mrpy_parse_order(func, otarget, &order) < 0)
            return NULL;
        target = (int)order;
    }
    int has_compat = mrpy_parse_opt_vec(func, "compat", ocompat, compat, 3);
    if (has_compat < 0)
        return NULL;
    Py_buffer bf = {0}, bq = {0};
    size_t nf, nq, bad = 0;
    if (mrpy_get_f64_buffer(func, "frames", ofr, &bf, 1, &nf, 0) < 0)
        return NULL;
    if (mrpy_get_f64_buffer(func, "quats", oq, &bq, 4, &nq, 0) < 0) {
        PyBuffer_Release(&bf);
        return NULL;
    }
    if (nf != nq || nf == 0) {
        PyBuffer_Release(&bf);
        PyBuffer_Release(&bq);
        PyErr_Format(PyExc_ValueError, "%s(): need one quaternion per frame and at least one "
                     "frame (got %zu frames, %zu quaternions)", func, nf, nq);
        return NULL;
    }
    mr_track_refine res;
    mr_status st;
    const double *fr = bf.buf, *q = bq.buf;
    Py_BEGIN_ALLOW_THREADS
    st = mr_track_slerp_refine(fr, q, nf, target, has_compat ? compat : NULL, tol, min_seg,
                               (int)samples, &res, &bad);
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&bf);
    PyBuffer_Release(&bq);
    if (st)
        return track_raise(func, st, "the keys", bad, st != MR_ERR_ARG && st != MR_ERR_NOMEM);
    PyObject *out = NULL, *f = NULL, *qq = NULL;
    mrpy_module_state *ms = mrpy_state(self);
    Py_buffer vf = {0}, vq = {0};
    size_t cf, cq;
    if ((f = mrpy_new_f64_array(ms, (Py_ssize_t)res.n)) == NULL ||
        (qq = mrpy_new_f64_array(ms, (Py_ssize_t)(4 * res.n))) == NULL)
        goto done;
    if (mrpy_get_f64_buffer(func, "frames", f, &vf, 1, &cf, 1) < 0)
        goto done;
    memcpy(vf.buf, res.frames, res.n * sizeof(double));
    PyBuffer_Release(&vf);
    if (mrpy_get_f64_buffer(func, "quats", qq, &vq, 4, &cq, 1) < 0)
        goto done;
    memcpy(vq.buf, res.quats, 4 * res.n * sizeof(double));
    PyBuffer_Release(&vq);
    out = Py_BuildValue("(OOdn)", f, qq, res.max_error, (Py_ssize_t)res.unmet);
done:
    Py_XDECREF(f);
    Py_XDECREF(qq);
    mr_track_refine_free(&res);
    return out;
}


static PyObject *py_merge_frames(PyObject *self, PyObject *args, PyObject *kwargs)
{
    const char *func = "merge_frames";
    static char *kw[] = {"frames", "eps", NULL};
    PyObject *ofr, *oeps;
    if (!mrpy_parse_args(func, args, kwargs, "OO", kw, &ofr, &oeps))
        return NULL;
    double eps;
    if (mrpy_parse_double(func, "eps", oeps, &eps) < 0)
        return NULL;
    if (eps < 0.0) {
        PyErr_Format(PyExc_ValueError, "%s(): eps must be >= 0", func);
        return NULL;
    }
    Py_buffer bf = {0}, bo = {0};
    size_t n, kept = 0, bad = 0;
    PyObject *result = NULL;
    if (mrpy_get_f64_buffer(func, "frames", ofr, &bf, 1, &n, 0) < 0)
        return NULL;
    if (mrpy_get_out_buffer(func, mrpy_state(self), NULL, &bo, 1, n, &result) < 0) {
        PyBuffer_Release(&bf);
        return NULL;
    }
    const double *in = bf.buf;
    double *out = bo.buf;
    mr_status st;
    Py_BEGIN_ALLOW_THREADS
    st = mr_track_merge_frames(in, n, eps, out, &kept, &bad);
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&bf);
    PyBuffer_Release(&bo);
    if (st) {
        Py_DECREF(result);
        return track_raise(func, st, "frames", bad, st == MR_ERR_NONFINITE);
    }
    /* The kept frames are the first `kept`: drop the tail (a slice deletion, done in C). */
    if (kept < n && PySequence_DelSlice(result, (Py_ssize_t)kept, (Py_ssize_t)n) < 0) {
        Py_DECREF(result);
        return NULL;
    }
    return result;
}

PyMethodDef mrpy_track_methods[] = {
    MRPY_FN(pose_quat_normalize, "pose_quat_normalize($module, q)\n--\n\n"
             "Flat n*4 quaternion channel values -> n*4 unit quaternions as Blender's pose "
             "evaluation reads them: a zero row (in float32) is (0, 1, 0, 0), a half turn about X."),
    MRPY_FN(axis_angle_track_to_quat, "axis_angle_track_to_quat($module, aa)\n--\n\n"
             "Flat n*4 Blender axis-angle rows (angle, x, y, z) -> n*4 unit quaternions; a zero "
             "axis is the identity, as Blender evaluates it."),
    MRPY_FN(quat_track_to_axis_angle, "quat_track_to_axis_angle($module, q, seed=None)\n--\n\n"
             "Flat n*4 unit quaternions -> n*4 Blender axis-angle rows (angle, x, y, z) without "
             "jumps, the first row closest to seed (a row) if given."),
    MRPY_FN(quat_track_to_euler_snap, "quat_track_to_euler_snap($module, q, order, compat=None)"
             "\n--\n\nFlat n*4 unit quaternions -> n*3 compatible Euler angles; a frame within "
             "5e-7 rad of gimbal lock is set exactly into it, its outer angles split from the "
             "previous frame's."),
    MRPY_FN(slerp_refine, "slerp_refine($module, frames, quats, target, tolerance, min_segment, "
             "samples, compat=None)\n--\n\nThe keys plus midpoints until LINEAR curves of target "
             "('QUATERNION' or an Euler order), stored in float32, follow slerp between the keys "
             "within tolerance (rad). Returns (frames, quats, max_error, unmet)."),
    MRPY_FN(merge_frames, "merge_frames($module, frames, eps)\n--\n\n"
            "The frames sorted, each kept when it lies at least eps after the last kept one."),
    {NULL, NULL, 0, NULL}
};

int mrpy_track_exec(PyObject *module)
{
    PyObject *snap = PyFloat_FromDouble(MR_TRACK_GIMBAL_SNAP);
    if (snap == NULL)
        return -1;
    if (PyModule_AddObject(module, "TRACK_GIMBAL_SNAP", snap) < 0) {
        Py_DECREF(snap);
        return -1;
    }
    return 0;
}
