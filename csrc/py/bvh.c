/* SPDX-License-Identifier: GPL-3.0-or-later */
/*
 * bvh.c (binding) -- the family `bvh`: _marey.read_bvh(path_or_bytes), over csrc/bvh.h.
 *
 * A str or os.PathLike is a path (opened, mapped read-only when large or read, without the GIL
 * and without Python's io layers; a missing file is the OSError io.open raises, naming it); any
 * other object exporting a contiguous buffer (bytes, bytearray, memoryview, mmap) is the file's
 * content. A bytes object is content, never a path: a path given
 * as bytes is ambiguous with a tiny file, so it must come as os.fsdecode(p) or a PathLike.
 * The parse runs without the GIL. The result is a types.SimpleNamespace (see _marey.pyi): no
 * per-frame Python object, the motion is one array('d').
 * A malformed file: ValueError "read_bvh(): line N: <what was expected, what was found>", with
 * the line also as the exception's `lineno` attribute; out of memory: MemoryError.
 *
 * bvh_basis(channels, offsets, motion, frames, rest, scale=1.0, out=None): a parsed file's
 * motion as the basis of pose bones of given rest rotations (mr_bvh_basis), GIL released.
 */
#include "common.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>
#ifndef _WIN32
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#endif

#include "bvh.h"

#define FUNC "read_bvh"

/* Files from this size on are mapped instead of read (measured on the shared files: mapping the
 * 57 kB one costs 10 % more than reading it; reading the 93 kB and 225 kB ones into a fresh
 * buffer costs 15 % and 45 % more than mapping them: its page faults, above malloc's mmap
 * threshold). */
#define MMAP_MIN_BYTES (64 * 1024)

/* A path's name that no file can have (a lone surrogate, a NUL byte): CPython's
 * UnicodeEncodeError or ValueError does not name this function, so say it as every other error
 * does. Called with that exception set; returns -1. */
static int invalid_name(void)
{
    if (PyErr_ExceptionMatches(PyExc_UnicodeError) || PyErr_ExceptionMatches(PyExc_ValueError)) {
        PyObject *type, *value, *tb;
        PyErr_Fetch(&type, &value, &tb);
        PyErr_NormalizeException(&type, &value, &tb);
        PyErr_Format(PyExc_ValueError, "%s(): path is not a valid file name: %S", FUNC,
                     value ? value : Py_None);
        Py_XDECREF(type);
        Py_XDECREF(value);
        Py_XDECREF(tb);
    }
    return -1;
}

/* The whole content of a file named by a path: `len` bytes at `buf`, held by one of `map`
 * (munmap), `heap` (free) or `obj` + `view` (a Python object's buffer). */
typedef struct file_bytes {
    const char *buf;
    size_t len;
    void *map;
    char *heap;
    PyObject *obj;
    Py_buffer view;
} file_bytes;

static void file_release(file_bytes *fb)
{
#ifndef _WIN32
    if (fb->map != NULL)
        munmap(fb->map, fb->len);
#endif
    free(fb->heap);
    if (fb->obj != NULL) {
        PyBuffer_Release(&fb->view);
        Py_DECREF(fb->obj);
    }
    memset(fb, 0, sizeof *fb);
}

#ifndef _WIN32
/* The kind and size of an open file. On glibc, statx(2) (GLIBC_2.28) rather than fstat(2): since
 * glibc 2.33 fstat is the symbol fstat64@GLIBC_2.33, newer than the module's glibc floor
 * (csrc/platform/glibc_2_28.h, tests/core/test_portable_binary.py). 0 or an errno. */
static int file_kind(int fd, int *is_dir, int *is_reg, long long *size)
{
#if defined(__linux__) && defined(__GLIBC__) && defined(STATX_TYPE)
    struct statx sx;
    if (statx(fd, "", AT_EMPTY_PATH, STATX_TYPE | STATX_SIZE, &sx) != 0)
        return errno;
    *is_dir = S_ISDIR(sx.stx_mode);
    *is_reg = S_ISREG(sx.stx_mode);
    *size = (long long)sx.stx_size;
#else
    struct stat sb;
    if (fstat(fd, &sb) != 0)
        return errno;
    *is_dir = S_ISDIR(sb.st_mode);
    *is_reg = S_ISREG(sb.st_mode);
    *size = (long long)sb.st_size;
#endif
    return 0;
}

/* POSIX: open(2), fstat(2), then a read-only private mmap of a large regular file (no copy:
 * the page cache is parsed in place, which saves a fresh buffer's page faults), else read(2)
 * to the end (a small file, a pipe, a device). All of it without the GIL and without Python's
 * io layers (a buffered file object costs more than reading a small file). Errors are the
 * OSError io.open would raise: the errno's subclass, naming the path as given (a directory is
 * IsADirectoryError, as io.open checks). 0, or -1 with an exception set and nothing held. */
static int read_path(PyObject *path, file_bytes *fb)
{
    memset(fb, 0, sizeof *fb);
    PyObject *encoded = NULL;
    if (!PyUnicode_FSConverter(path, &encoded))
        return invalid_name();
    const char *name = PyBytes_AsString(encoded);
    if (name == NULL) {
        Py_DECREF(encoded);
        return -1;
    }
    int err = 0, fd;
    Py_BEGIN_ALLOW_THREADS
    do {
        fd = open(name, O_RDONLY | O_CLOEXEC);
    } while (fd < 0 && errno == EINTR);
    int is_dir = 0, regular = 0;
    long long st_size = 0;
    if (fd < 0) {
        err = errno;
    } else if ((err = file_kind(fd, &is_dir, &regular, &st_size)) != 0) {
        /* err set */
    } else if (is_dir) {
        err = EISDIR;
    } else {
        size_t size = regular && st_size > 0 ? (size_t)st_size : 0;
        if (regular && (long long)size == st_size && (off_t)size == st_size &&
            size >= MMAP_MIN_BYTES) {
            void *m = mmap(NULL, size, PROT_READ, MAP_PRIVATE, fd, 0);
            if (m != MAP_FAILED) {
                fb->map = m;
                fb->buf = m;
                fb->len = size;
            }
        }
        /* read to the end: one read of the file's size (+1, to see the end), more if it grew or
         * has no size (a pipe, a device) */
        size_t cap = regular ? size + 1 : 65536, len = 0;
        char *heap = NULL;
        while (fb->map == NULL && err == 0) {
            if (heap == NULL || len == cap) {
                size_t want = heap == NULL ? cap : (cap <= SIZE_MAX / 2 ? 2 * cap : 0);
                char *grown = want ? realloc(heap, want) : NULL;
                if (grown == NULL) {
                    err = ENOMEM;
                    break;
                }
                heap = grown;
                cap = want;
            }
            ssize_t got = read(fd, heap + len, cap - len);
            if (got < 0) {
                if (errno != EINTR)
                    err = errno;
            } else if (got == 0) {
                fb->buf = heap;
                fb->len = len;
                break;
            } else {
                len += (size_t)got;
            }
        }
        fb->heap = heap;
    }
    if (fd >= 0)
        close(fd);
    Py_END_ALLOW_THREADS
    Py_DECREF(encoded);
    if (err != 0) {
        file_release(fb);
        if (err == ENOMEM) {
            PyErr_NoMemory();
        } else {
            errno = err;
            PyErr_SetFromErrnoWithFilenameObject(PyExc_OSError, path);
        }
        return -1;
    }
    return 0;
}
#else
/* Elsewhere: Python's io.open(path, "rb").read() (a missing file is the usual OSError naming
 * it). 0, or -1 with an exception set and nothing held. */
static int read_path(PyObject *path, file_bytes *fb)
{
    memset(fb, 0, sizeof *fb);
    PyObject *io = PyImport_ImportModule("io");
    if (io == NULL)
        return -1;
    PyObject *f = PyObject_CallMethod(io, "open", "Os", path, "rb");
    Py_DECREF(io);
    if (f == NULL)
        return invalid_name();
    PyObject *data = PyObject_CallMethod(f, "read", NULL);
    PyObject *closed = PyObject_CallMethod(f, "close", NULL);
    Py_DECREF(f);
    if (closed == NULL || data == NULL) {
        Py_XDECREF(closed);
        Py_XDECREF(data);
        return -1;
    }
    Py_DECREF(closed);
    if (PyObject_GetBuffer(data, &fb->view, PyBUF_SIMPLE) < 0) {
        Py_DECREF(data);
        return -1;
    }
    fb->obj = data;
    fb->buf = fb->view.buf;
    fb->len = (size_t)fb->view.len;
    return 0;
}
#endif

/* ValueError (MemoryError for MR_ERR_NOMEM) "read_bvh(): line N: message", with .lineno = N. */
static PyObject *raise_parse_error(const mr_bvh_error *e)
{
    PyObject *type = e->status == MR_ERR_NOMEM ? PyExc_MemoryError : PyExc_ValueError;
    PyObject *exc = PyObject_CallFunction(type, "N",
                                          PyUnicode_FromFormat("%s(): line %ld: %s", FUNC,
                                                               e->line, e->message));
    if (exc == NULL)
        return NULL;
    PyObject *line = PyLong_FromLong(e->line);
    if (line == NULL || PyObject_SetAttrString(exc, "lineno", line) < 0) {
        Py_XDECREF(line);
        Py_DECREF(exc);
        return NULL;
    }
    Py_DECREF(line);
    PyErr_SetObject(type, exc);
    Py_DECREF(exc);
    return NULL;
}

/* A new array('d') holding v[0..n): array('d').frombytes(memoryview of v), one copy. */
static PyObject *f64_array(mrpy_module_state *st, const double *v, size_t n)
{
    PyObject *arr = PyObject_CallFunction(st->array_type, "s", "d");
    if (arr == NULL || n == 0)
        return arr;
    /* n * 8 fits: the core allocated that many bytes */
    PyObject *mv = PyMemoryView_FromMemory((char *)v, (Py_ssize_t)(n * sizeof *v), PyBUF_READ);
    PyObject *r = mv ? PyObject_CallMethod(arr, "frombytes", "O", mv) : NULL;
    Py_XDECREF(mv);
    if (r == NULL) {
        Py_DECREF(arr);
        return NULL;
    }
    Py_DECREF(r);
    return arr;
}

/* The items of the result namespace, set into `kw`; 0 or -1. */
static int fill_result(PyObject *module, const mr_bvh *b, PyObject *motion, PyObject *kw)
{
    mrpy_module_state *st = mrpy_state(module);
    const Py_ssize_t n = b->joint_count;
    PyObject *kinds[MR_BVH_CHANNEL_KINDS] = {NULL};
    PyObject *names = PyTuple_New(n), *parents = PyTuple_New(n), *channels = PyTuple_New(n);
    PyObject *ends = PyTuple_New(b->end_site_count);
    PyObject *offsets = f64_array(st, b->offsets, 3 * (size_t)n);
    int rc = -1;
    if (!names || !parents || !channels || !ends || !offsets || !motion)
        goto done;
    for (int k = 0; k < MR_BVH_CHANNEL_KINDS; k++)
        if ((kinds[k] = PyUnicode_FromString(mr_bvh_channel_name(k))) == NULL)
            goto done;
    for (Py_ssize_t j = 0; j < n; j++) {
        const char *name = b->names[j];
        /* names are valid UTF-8 (the reader checks): "strict" cannot fail on them */
        PyObject *s = PyUnicode_DecodeUTF8(name, (Py_ssize_t)strlen(name), "strict");
        if (s == NULL || PyTuple_SetItem(names, j, s) < 0)
            goto done;
        PyObject *p = PyLong_FromLong(b->parents[j]);
        if (p == NULL || PyTuple_SetItem(parents, j, p) < 0)
            goto done;
        int c0 = b->channel_start[j], c1 = b->channel_start[j + 1];
        PyObject *cj = PyTuple_New(c1 - c0);
        if (cj == NULL || PyTuple_SetItem(channels, j, cj) < 0)
            goto done;
        for (int c = c0; c < c1; c++) {
            Py_INCREF(kinds[b->channels[c]]);
            if (PyTuple_SetItem(cj, c - c0, kinds[b->channels[c]]) < 0)
                goto done;
        }
    }
    for (Py_ssize_t e = 0; e < b->end_site_count; e++) {
        const double *o = b->end_site_offsets + 3 * e;
        PyObject *item = Py_BuildValue("(i(ddd))", b->end_site_parents[e], o[0], o[1], o[2]);
        if (item == NULL || PyTuple_SetItem(ends, e, item) < 0)
            goto done;
    }
    PyObject *frames = PyLong_FromSize_t(b->frame_count);
    PyObject *dt = PyFloat_FromDouble(b->frame_time);
    PyObject *nc = PyLong_FromLong(b->channel_count);
    if (frames && dt && nc && PyDict_SetItemString(kw, "names", names) == 0 &&
        PyDict_SetItemString(kw, "parents", parents) == 0 &&
        PyDict_SetItemString(kw, "offsets", offsets) == 0 &&
        PyDict_SetItemString(kw, "channels", channels) == 0 &&
        PyDict_SetItemString(kw, "channel_count", nc) == 0 &&
        PyDict_SetItemString(kw, "end_sites", ends) == 0 &&
        PyDict_SetItemString(kw, "frame_time", dt) == 0 &&
        PyDict_SetItemString(kw, "frames", frames) == 0 &&
        PyDict_SetItemString(kw, "motion", motion) == 0)
        rc = 0;
    Py_XDECREF(frames);
    Py_XDECREF(dt);
    Py_XDECREF(nc);
done:
    for (int k = 0; k < MR_BVH_CHANNEL_KINDS; k++)
        Py_XDECREF(kinds[k]);
    Py_XDECREF(names);
    Py_XDECREF(parents);
    Py_XDECREF(channels);
    Py_XDECREF(ends);
    Py_XDECREF(offsets);
    return rc;
}

/* types.SimpleNamespace(**kw), or NULL. */
static PyObject *namespace_of(PyObject *kw)
{
    PyObject *types = PyImport_ImportModule("types");
    if (types == NULL)
        return NULL;
    PyObject *ns_type = PyObject_GetAttrString(types, "SimpleNamespace");
    Py_DECREF(types);
    if (ns_type == NULL)
        return NULL;
    PyObject *empty = PyTuple_New(0);
    PyObject *ns = empty ? PyObject_Call(ns_type, empty, kw) : NULL;
    Py_XDECREF(empty);
    Py_DECREF(ns_type);
    return ns;
}

static PyObject *py_read_bvh(PyObject *module, PyObject *args, PyObject *kwargs)
{
    static char *kwlist[] = {"path_or_bytes", NULL};
    PyObject *src;
    if (!mrpy_parse_args(FUNC, args, kwargs, "O", kwlist, &src))
        return NULL;
    int is_path = PyUnicode_Check(src);
    if (!is_path && !PyObject_CheckBuffer(src)) {
        PyObject *fspath = PyObject_GetAttrString(src, "__fspath__");
        if (fspath == NULL)
            PyErr_Clear();
        is_path = fspath != NULL;
        Py_XDECREF(fspath);
        if (!is_path) {
            mrpy_type_error(FUNC, src, "path_or_bytes must be a path (str or os.PathLike) or "
                                       "the file's content (a bytes-like object)");
            return NULL;
        }
    }
    /* the bytes parsed: the file's (fb) for a path, else src's buffer (held in fb.view) */
    file_bytes fb;
    if (is_path) {
        if (read_path(src, &fb) < 0)
            return NULL;
    } else {
        memset(&fb, 0, sizeof fb);
        if (PyObject_GetBuffer(src, &fb.view, PyBUF_SIMPLE) < 0) {
            if (!PyErr_ExceptionMatches(PyExc_BufferError))
                return NULL;
            PyErr_Clear();
            mrpy_type_error(FUNC, src, "path_or_bytes must be a contiguous bytes-like object");
            return NULL;
        }
        Py_INCREF(src);
        fb.obj = src;
        fb.buf = fb.view.buf;
        fb.len = (size_t)fb.view.len;
    }
    /* Two steps, so that the frames are written straight into the array returned (one buffer
     * of frames x channels, not a copy of another): the header, the array, the frames. */
    mr_bvh b;
    mr_bvh_error e;
    mr_status st;
    const char *text = fb.buf;
    size_t len = fb.len;
    Py_BEGIN_ALLOW_THREADS
    st = mr_bvh_parse_header(text, len, &b, &e);
    Py_END_ALLOW_THREADS
    PyObject *motion = NULL, *kw = NULL, *result = NULL;
    if (st != MR_OK) {
        raise_parse_error(&e);
        goto done;
    }
    size_t total = b.frame_count * (size_t)b.channel_count; /* fits: checked by the reader */
    motion = mrpy_new_f64_array(mrpy_state(module), (Py_ssize_t)total);
    if (motion == NULL)
        goto done;
    Py_buffer out;
    size_t got;
    if (mrpy_get_f64_buffer(FUNC, "motion", motion, &out, 1, &got, 1) < 0)
        goto done;
    Py_BEGIN_ALLOW_THREADS
    st = mr_bvh_parse_motion(text, len, &b, total ? (double *)out.buf : NULL, &e);
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&out);
    if (st != MR_OK) {
        raise_parse_error(&e);
        goto done;
    }
    kw = PyDict_New();
    if (kw != NULL && fill_result(module, &b, motion, kw) == 0)
        result = namespace_of(kw);
done:
    file_release(&fb);
    Py_XDECREF(motion);
    Py_XDECREF(kw);
    mr_bvh_free(&b);
    return result;
}

/* channels (per joint a sequence of 'Xposition' ... 'Zrotation', as read_bvh gives them) ->
 * channel_start (joints + 1) and kinds, PyMem buffers the caller frees. 0, or -1 with an
 * exception set (and nothing to free). */
static int parse_channels(const char *func, PyObject *obj, int *joints, int **start,
                          unsigned char **kinds)
{
    Py_ssize_t n = 0;
    PyObject *seq = mrpy_get_seq(func, "channels", obj, -1, &n);
    if (seq == NULL)
        return -1;
    *start = NULL;
    *kinds = NULL;
    if (n > MR_BVH_MAX_JOINTS) {
        PyErr_Format(PyExc_ValueError, "%s(): more than %d joints", func, MR_BVH_MAX_JOINTS);
        goto error;
    }
    *start = PyMem_Malloc(sizeof(int) * (size_t)(n + 1));
    *kinds = PyMem_Malloc((size_t)(MR_BVH_CHANNEL_KINDS * n + 1));
    if (*start == NULL || *kinds == NULL) {
        PyErr_NoMemory();
        goto error;
    }
    int at = 0;
    for (Py_ssize_t j = 0; j < n; j++) {
        (*start)[j] = at;
        Py_ssize_t m = 0;
        PyObject *names = mrpy_get_seq(func, "channels", PyTuple_GetItem(seq, j), -1, &m);
        if (names == NULL)
            goto error;
        if (m > MR_BVH_CHANNEL_KINDS) {
            PyErr_Format(PyExc_ValueError, "%s(): channels[%zd] has %zd channels, at most %d",
                         func, j, m, MR_BVH_CHANNEL_KINDS);
            Py_DECREF(names);
            goto error;
        }
        for (Py_ssize_t c = 0; c < m; c++) {
            PyObject *item = PyTuple_GetItem(names, c);
            const char *name = PyUnicode_Check(item) ? PyUnicode_AsUTF8AndSize(item, NULL) : NULL;
            int kind = -1;
            for (int k = 0; name && k < MR_BVH_CHANNEL_KINDS; k++)
                if (strcmp(name, mr_bvh_channel_name(k)) == 0)
                    kind = k;
            if (kind < 0) {
                PyErr_Clear();
                PyErr_Format(PyExc_ValueError, "%s(): channels[%zd][%zd] must be one of "
                             "'Xposition' ... 'Zrotation', not %R", func, j, c, item);
                Py_DECREF(names);
                goto error;
            }
            (*kinds)[at++] = (unsigned char)kind;
        }
        Py_DECREF(names);
    }
    (*start)[n] = at;
    *joints = (int)n;
    Py_DECREF(seq);
    return 0;
error:
    PyMem_Free(*start);
    PyMem_Free(*kinds);
    *start = NULL;
    *kinds = NULL;
    Py_DECREF(seq);
    return -1;
}

static PyObject *py_bvh_basis(PyObject *module, PyObject *args, PyObject *kwargs)
{
    static char *kwlist[] = {"channels", "offsets", "motion", "frames", "rest", "scale", "out",
                             NULL};
    const char *func = "bvh_basis";
    PyObject *och, *ooff, *omot, *oframes, *orest, *oscale = NULL, *oout = NULL, *result = NULL;
    Py_buffer boff = {0}, bmot = {0}, brest = {0}, bo = {0};
    int joints = 0, *start = NULL;
    unsigned char *kinds = NULL;
    long frames = 0;
    double scale = 1.0;
    size_t n_off, n_mot, n_rest, bad = 0;
    if (!mrpy_parse_args(func, args, kwargs, "OOOOO|OO", kwlist, &och, &ooff, &omot, &oframes,
                         &orest, &oscale, &oout))
        return NULL;
    if (mrpy_parse_index(func, "frames", oframes, &frames) < 0 ||
        (oscale != NULL && mrpy_parse_double(func, "scale", oscale, &scale) < 0))
        return NULL;
    if (frames < 0) {
        PyErr_Format(PyExc_ValueError, "%s(): frames must be >= 0, not %ld", func, frames);
        return NULL;
    }
    if (parse_channels(func, och, &joints, &start, &kinds) < 0)
        return NULL;
    size_t width = (size_t)start[joints];
    if (mrpy_get_f64_buffer(func, "offsets", ooff, &boff, 3, &n_off, 0) < 0 ||
        mrpy_get_f64_buffer(func, "motion", omot, &bmot, 1, &n_mot, 0) < 0 ||
        mrpy_get_f64_buffer(func, "rest", orest, &brest, 4, &n_rest, 0) < 0)
        goto error;
    if (n_off != (size_t)joints || n_rest != (size_t)joints) {
        PyErr_Format(PyExc_ValueError, "%s(): offsets and rest must hold one element per joint "
                     "(%d*3, %d*4 numbers), not %zu and %zu", func, joints, joints, n_off, n_rest);
        goto error;
    }
    if (n_mot != (size_t)frames * width) {
        PyErr_Format(PyExc_ValueError, "%s(): motion must hold frames x channels = %ld x %zu "
                     "numbers, not %zu", func, frames, width, n_mot);
        goto error;
    }
    if ((size_t)frames > PY_SSIZE_T_MAX / 80 / ((size_t)joints + 1)) {
        PyErr_Format(PyExc_MemoryError, "%s(): %ld frames x %d joints is too large", func,
                     frames, joints);
        goto error;
    }
    if (mrpy_get_out_buffer(func, mrpy_state(module), oout, &bo, 10 * (size_t)joints,
                            (size_t)frames, &result) < 0)
        goto error;
    if (mrpy_check_alias(func, &bo, &boff, "offsets", 0) < 0 ||
        mrpy_check_alias(func, &bo, &bmot, "motion", 0) < 0 ||
        mrpy_check_alias(func, &bo, &brest, "rest", 0) < 0)
        goto error;
    mr_status st;
    Py_BEGIN_ALLOW_THREADS
    st = mr_bvh_basis(joints, start, kinds, boff.buf, brest.buf, scale, (size_t)frames,
                      bmot.buf, bo.buf, &bad);
    Py_END_ALLOW_THREADS
    if (st == MR_ERR_RANGE) {
        PyErr_Format(PyExc_ValueError, "%s(): scale must be > 0", func);
        goto error;
    }
    if (st == MR_ERR_NONFINITE && !mr_finite_n(boff.buf, 3 * (size_t)joints)) {
        mrpy_raise_status(func, st, "in offsets");
        goto error;
    }
    if (st == MR_ERR_NOT_UNIT || (st == MR_ERR_NONFINITE &&
                                  !mr_finite_n((const double *)brest.buf + 4 * bad, 4))) {
        mrpy_raise_status_at(func, st, "rest", bad);
        goto error;
    }
    if (st != MR_OK) {
        mrpy_raise_status_at(func, st, "motion (frame)", bad);
        goto error;
    }
    goto done;
error:
    Py_CLEAR(result);
done:
    PyBuffer_Release(&boff);
    PyBuffer_Release(&bmot);
    PyBuffer_Release(&brest);
    PyBuffer_Release(&bo);
    PyMem_Free(start);
    PyMem_Free(kinds);
    return result;
}

PyMethodDef mrpy_bvh_methods[] = {
    MRPY_FN(bvh_basis,
            "bvh_basis(channels, offsets, motion, frames, rest, scale=1.0, out=None) -> array\n\n"
            "A parsed BVH motion (read_bvh's channels, offsets, motion, frames) as the basis of\n"
            "pose bones (frames x joints x 10: location, quaternion w x y z, scale) whose\n"
            "armature-space rest rotations are `rest` (joints x 4 unit quaternions) and whose\n"
            "heads sit at the joints; sign-continuous in time (see _marey.pyi)."),
    MRPY_FN(read_bvh,
            "read_bvh(path_or_bytes) -> namespace\n\n"
            "Parse a BVH motion-capture file (a path, or the file's bytes) into its skeleton and\n"
            "one float64 motion buffer: names, parents, offsets, channels, channel_count,\n"
            "end_sites, frame_time, frames, motion (see _marey.pyi). ValueError naming the line\n"
            "for a malformed file."),
    {NULL, NULL, 0, NULL}
};

int mrpy_bvh_exec(PyObject *module)
{
    (void)module;
    return 0;
}
