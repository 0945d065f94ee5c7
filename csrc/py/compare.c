/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * py/compare.c -- the family `compare`: compare_frames, the binding of mr_compare_frames
 * (compare.h), marey.compare_ik's per-frame tip errors and angles in one call.
 *
 * Everything that can run Python code (sequence items' __index__ / __float__) is parsed into C
 * arrays first; the buffers are taken after, so their sizes cannot change under the call, and
 * the core runs with the GIL released.
 */
#include "common.h"

#include "compare.h"

static const char *const LAYOUTS[] = {"row", "column", NULL};

/* One item of a sequence into out[i]; 0, or -1 with an exception set. */
typedef int (*item_parser)(const char *func, const char *name, PyObject *item, Py_ssize_t i,
                           void *out);

static int index_item(const char *func, const char *name, PyObject *item, Py_ssize_t i, void *out)
{
    long v;
    if (mrpy_parse_index(func, name, item, &v) < 0)
        return -1;
    if (v < 0) {
        PyErr_Format(PyExc_ValueError, "%s(): %s[%zd] is negative (%ld)", func, name, i, v);
        return -1;
    }
    ((size_t *)out)[i] = (size_t)v;
    return 0;
}

static int double_item(const char *func, const char *name, PyObject *item, Py_ssize_t i, void *out)
{
    return mrpy_parse_double(func, name, item, &((double *)out)[i]);
}

/* n items (any number when n < 0; the count goes to *len when len is not NULL) of `elem` bytes
 * each from a sequence into a new PyMem array *out (NULL when empty), each by `parse`. 0, or -1
 * with an exception set and nothing held. */
static int parse_items(const char *func, const char *name, PyObject *obj, Py_ssize_t n,
                       size_t elem, item_parser parse, void **out, Py_ssize_t *len)
{
    Py_ssize_t got;
    PyObject *seq = mrpy_get_seq(func, name, obj, -1, &got);
    *out = NULL;
    if (seq == NULL)
        return -1;
    if (n >= 0 && got != n) {
        PyErr_Format(PyExc_ValueError, "%s(): %s must have %zd items (one per goal), not %zd",
                     func, name, n, got);
        goto error;
    }
    if (got > 0 && (*out = PyMem_Calloc((size_t)got, elem)) == NULL) {
        PyErr_NoMemory();
        goto error;
    }
    for (Py_ssize_t i = 0; i < got; i++) {
        PyObject *item = PySequence_GetItem(seq, i);
        int rc = item == NULL ? -1 : parse(func, name, item, i, *out);
        Py_XDECREF(item);
        if (rc < 0)
            goto error;
    }
    if (len != NULL)
        *len = got;
    Py_DECREF(seq);
    return 0;
error:
    PyMem_Free(*out);
    *out = NULL;
    Py_DECREF(seq);
    return -1;
}

static int parse_indices(const char *func, const char *name, PyObject *obj, Py_ssize_t n,
                         size_t **out, Py_ssize_t *len)
{
    void *items; /* not (void **)out: a size_t * is not written through a void * lvalue */
    int rc = parse_items(func, name, obj, n, sizeof **out, index_item, &items, len);
    *out = items;
    return rc;
}

static int parse_doubles(const char *func, const char *name, PyObject *obj, Py_ssize_t n,
                         double **out)
{
    void *items;
    int rc = parse_items(func, name, obj, n, sizeof **out, double_item, &items, NULL);
    *out = items;
    return rc;
}

/* The number of bone matrices per frame in a pose buffer of `count` matrices. */
static int bones_per_frame(const char *func, const char *name, size_t count, size_t frames,
                           size_t *bones)
{
    if (frames == 0 ? count != 0 : count % frames != 0) {
        PyErr_Format(PyExc_ValueError, "%s(): %s holds %zu matrices, not a multiple of frames "
                     "(%zu)", func, name, count, frames);
        return -1;
    }
    *bones = frames == 0 ? 0 : count / frames;
    return 0;
}

static PyObject *py_compare_frames(PyObject *self, PyObject *args, PyObject *kwargs)
{
    static char *kwlist[] = {"frames", "pose_a", "pose_b", "targets", "tips_a", "tips_b",
                             "tip_lengths", "rotations_a", "rotations_b", "layout_a",
                             "layout_b", "target_stride", NULL};
    const char *func = "compare_frames";
    PyObject *oframes, *opa, *opb, *otg, *ota, *otb, *olen, *ora = NULL, *orb = NULL;
    PyObject *ola = NULL, *olb = NULL, *ostride = NULL, *result = NULL;
    PyObject *outs[3] = {NULL, NULL, NULL};
    Py_buffer pa = {0}, pb = {0}, tg = {0}, ov[3] = {{0}, {0}, {0}};
    size_t *tip_a = NULL, *tip_b = NULL, *rot_a = NULL, *rot_b = NULL, bad = 0, count;
    double *lengths = NULL;
    Py_ssize_t n_goals = 0, n_rot = 0;
    long frames_l, stride_l = 10;
    int layout_a = 0, layout_b = 0;
    mr_compare_dims d = {0};

    if (!mrpy_parse_args(func, args, kwargs, "OOOOOOO|OO$OOO", kwlist, &oframes, &opa, &opb, &otg,
                         &ota, &otb, &olen, &ora, &orb, &ola, &olb, &ostride))
        return NULL;
    /* Python-level values first (callbacks may run), buffers after. */
    if (mrpy_parse_index(func, "frames", oframes, &frames_l) < 0 ||
        (ostride != NULL && mrpy_parse_index(func, "target_stride", ostride, &stride_l) < 0) ||
        (ola != NULL && mrpy_parse_choice(func, "layout_a", ola, LAYOUTS, &layout_a) < 0) ||
        (olb != NULL && mrpy_parse_choice(func, "layout_b", olb, LAYOUTS, &layout_b) < 0))
        goto error;
    if (frames_l < 0 || stride_l < 3) {
        PyErr_Format(PyExc_ValueError, "%s(): %s", func, frames_l < 0
                     ? "frames must be >= 0" : "target_stride must be >= 3 (the position first)");
        goto error;
    }
    if (parse_indices(func, "tips_a", ota, -1, &tip_a, &n_goals) < 0 ||
        parse_indices(func, "tips_b", otb, n_goals, &tip_b, NULL) < 0 ||
        parse_doubles(func, "tip_lengths", olen, n_goals, &lengths) < 0)
        goto error;
    if (ora != NULL && parse_indices(func, "rotations_a", ora, -1, &rot_a, &n_rot) < 0)
        goto error;
    if ((orb != NULL || n_rot > 0) &&
        parse_indices(func, "rotations_b", orb != NULL ? orb : Py_None, n_rot, &rot_b, NULL) < 0)
        goto error;
    d.frames = (size_t)frames_l;
    d.goals = (size_t)n_goals;
    d.rotations = (size_t)n_rot;
    d.target_stride = (size_t)stride_l;
    d.layout_a = layout_a ? MR_COMPARE_COLUMN_MAJOR : MR_COMPARE_ROW_MAJOR;
    d.layout_b = layout_b ? MR_COMPARE_COLUMN_MAJOR : MR_COMPARE_ROW_MAJOR;

    if (mrpy_get_f64_buffer(func, "pose_a", opa, &pa, 16, &count, 0) < 0 ||
        bones_per_frame(func, "pose_a", count, d.frames, &d.bones_a) < 0 ||
        mrpy_get_f64_buffer(func, "pose_b", opb, &pb, 16, &count, 0) < 0 ||
        bones_per_frame(func, "pose_b", count, d.frames, &d.bones_b) < 0 ||
        mrpy_get_f64_buffer(func, "targets", otg, &tg, d.target_stride, &count, 0) < 0)
        goto error;
    if (count != d.frames * d.goals) { /* d.goals <= count here, so the product cannot overflow */
        PyErr_Format(PyExc_ValueError, "%s(): targets must hold frames * goals = %zu * %zu "
                     "elements of target_stride %zu numbers, not %zu", func, d.frames, d.goals,
                     d.target_stride, count);
        goto error;
    }
    for (int i = 0; i < 3; i++)
        if (mrpy_get_out_buffer(func, mrpy_state(self), NULL, &ov[i], 1, d.frames, &outs[i]) < 0)
            goto error;

    mr_status st;
    Py_BEGIN_ALLOW_THREADS
    st = mr_compare_frames(&d, pa.buf, pb.buf, tg.buf, tip_a, tip_b, lengths, rot_a, rot_b,
                           ov[0].buf, ov[1].buf, ov[2].buf, &bad);
    Py_END_ALLOW_THREADS
    if (st != MR_OK) {
        if (bad < d.frames)
            mrpy_raise_status_at(func, st, "the frames", bad);
        else
            mrpy_raise_status(func, st, "a tip or rotation index beyond its pose's bones, or a "
                              "negative or non-finite tip length");
        goto error;
    }
    result = PyTuple_Pack(3, outs[0], outs[1], outs[2]);
    goto done;
error:
    result = NULL;
done:
    for (int i = 0; i < 3; i++) {
        PyBuffer_Release(&ov[i]);
        Py_XDECREF(outs[i]);
    }
    PyBuffer_Release(&pa);
    PyBuffer_Release(&pb);
    PyBuffer_Release(&tg);
    PyMem_Free(tip_a);
    PyMem_Free(tip_b);
    PyMem_Free(rot_a);
    PyMem_Free(rot_b);
    PyMem_Free(lengths);
    return result;
}

PyMethodDef mrpy_compare_methods[] = {
    MRPY_FN(compare_frames,
            "compare_frames($module, frames, pose_a, pose_b, targets, tips_a, tips_b, "
            "tip_lengths, rotations_a=(), rotations_b=(), *, layout_a='row', layout_b='row', "
            "target_stride=10)\n--\n\n"
            "Per frame: the largest tip error of solution a and of b against the targets, and "
            "the largest angle between a's and b's bone rotations; three array('d') of frames."),
    {NULL, NULL, 0, NULL}
};

int mrpy_compare_exec(PyObject *module)
{
    (void)module; /* functions only */
    return 0;
}
