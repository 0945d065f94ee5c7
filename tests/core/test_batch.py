# SPDX-License-Identifier: GPL-3.0-or-later
"""Batch functions of `_marey`: each equals a loop of the scalar function; they accept every
C-contiguous float64 buffer (array('d'), memoryview, numpy) and an optional out=, and refuse
wrong dtypes, shapes, non-contiguous inputs, read-only or wrongly sized out buffers, and overlaps.
"""
import math
from array import array

import numpy as np
import pytest

import _marey as mr

ORDERS = tuple(mr.EULER_ORDERS)
N = 257  # an odd count: no accidental multiple of any stride


@pytest.fixture(scope="module")
def quats():
    rng = np.random.default_rng(5)
    q = rng.normal(size=(N, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


@pytest.fixture(scope="module")
def angles():
    return np.random.default_rng(6).uniform(-math.pi, math.pi, size=(N, 3))


def flat(x):
    return np.asarray(x, dtype=float).ravel()


# --- batch == loop of scalar calls ---------------------------------------------------------------

def test_slerp_batch_equals_scalar_slerp(quats):
    q1 = np.roll(quats, 1, axis=0)
    t = np.linspace(-0.2, 1.2, N)
    got = np.asarray(mr.slerp_batch(quats, q1, t)).reshape(-1, 4)
    for i in range(N):
        assert np.allclose(got[i], mr.slerp(quats[i], q1[i], t[i]), atol=1e-15, rtol=0)


@pytest.mark.parametrize("order", ORDERS)
def test_euler_to_quat_batch_equals_scalar(order, angles):
    got = np.asarray(mr.euler_to_quat_batch(angles, order)).reshape(-1, 4)
    for i in range(N):
        assert np.allclose(got[i], mr.euler_to_quat(angles[i], order), atol=1e-15, rtol=0)


@pytest.mark.parametrize("order", ORDERS)
def test_quat_to_euler_batch_chains_compat_like_scalar_calls(order, quats):
    compat = (0.1, 0.2, 0.3)
    got = np.asarray(mr.quat_to_euler_batch(quats, order, compat=compat)).reshape(-1, 3)
    prev = compat
    for i in range(N):
        prev = mr.quat_to_euler(quats[i], order, compat=prev)
        assert np.allclose(got[i], prev, atol=1e-15, rtol=0)
    # Without compat the first element is the plain conversion.
    got = np.asarray(mr.quat_to_euler_batch(quats, order)).reshape(-1, 3)
    assert np.allclose(got[0], mr.quat_to_euler(quats[0], order), atol=1e-15, rtol=0)


def test_quat_to_matrix_batch_equals_scalar(quats):
    got = np.asarray(mr.quat_to_matrix_batch(quats)).reshape(-1, 3, 3)
    for i in range(N):
        assert np.allclose(got[i], mr.quat_to_matrix(quats[i]), atol=1e-15, rtol=0)


def test_matrix_to_quat_batch_equals_scalar(quats):
    mats = np.array([mr.quat_to_matrix(q) for q in quats])
    got = np.asarray(mr.matrix_to_quat_batch(mats)).reshape(-1, 4)
    for i in range(N):
        assert np.allclose(got[i], mr.matrix_to_quat(mats[i]), atol=1e-15, rtol=0)


def test_euler_track_to_quat_is_continuous_euler_to_quat_batch(angles):
    plain = np.asarray(mr.euler_to_quat_batch(angles, "YZX")).reshape(-1, 4)
    track = np.asarray(mr.euler_track_to_quat(angles, "YZX")).reshape(-1, 4)
    expected = np.asarray(mr.quat_make_continuous(plain.ravel())).reshape(-1, 4)
    assert np.allclose(track, expected, atol=1e-15, rtol=0)


# --- buffer kinds and out= ------------------------------------------------------------------------

def _kinds(x):
    """The same float64 data as array('d'), memoryview, numpy flat and numpy 2-D."""
    a = array("d", flat(x))
    return {
        "array": a,
        "memoryview": memoryview(array("d", flat(x))),
        "bytearray-cast": memoryview(bytearray(flat(x).tobytes())).cast("d"),
        "numpy-flat": flat(x).copy(),
        "numpy-2d": np.ascontiguousarray(x, dtype=float),
        "numpy-little-endian": flat(x).astype("<f8"),
    }


@pytest.mark.parametrize("kind", ["array", "memoryview", "bytearray-cast", "numpy-flat",
                                  "numpy-2d", "numpy-little-endian"])
def test_batch_accepts_every_float64_buffer(kind, quats):
    reference = np.asarray(mr.quat_to_matrix_batch(flat(quats)))
    got = mr.quat_to_matrix_batch(_kinds(quats)[kind])
    assert isinstance(got, array) and got.typecode == "d"
    assert len(got) == N * 9
    assert np.array_equal(np.asarray(got), reference)


@pytest.mark.parametrize("kind", ["array", "memoryview", "bytearray-cast", "numpy-flat",
                                  "numpy-2d"])
def test_batch_writes_into_out_and_returns_it(kind, quats):
    out = _kinds(np.zeros((N, 9)))[kind]
    got = mr.quat_to_matrix_batch(quats, out=out)
    assert got is out
    assert np.array_equal(np.asarray(out).ravel(), np.asarray(mr.quat_to_matrix_batch(quats)))


def test_empty_batches_give_empty_results():
    assert len(mr.slerp_batch(array("d"), array("d"), array("d"))) == 0
    assert len(mr.euler_to_quat_batch(array("d"), "ZYZ")) == 0
    assert len(mr.quat_make_continuous(np.zeros(0))) == 0


def test_quat_make_continuous_works_in_place(quats):
    q = (quats * np.where(np.arange(N) % 3 == 0, -1.0, 1.0)[:, None]).ravel().copy()
    expected = np.asarray(mr.quat_make_continuous(q))
    got = mr.quat_make_continuous(q, out=q)
    assert got is q
    assert np.array_equal(q, expected)


def test_slerp_batch_in_place_equals_out_of_place(quats):
    q0 = flat(quats).copy()
    q1 = flat(np.roll(quats, 3, axis=0))
    t = np.full(N, 0.25)
    expected = np.asarray(mr.slerp_batch(q0, q1, t))
    mr.slerp_batch(q0, q1, t, out=q0)
    assert np.array_equal(q0, expected)


def _gil_cases():
    """Every batch function on ~2e6 elements (a few ms to ~100 ms per call), one case each."""
    n = 2_000_000
    q = np.tile([0.5, 0.5, 0.5, 0.5], n)
    e = np.tile([0.1, 0.2, 0.3], n)
    m = np.tile(np.eye(3).ravel(), n)
    t = np.full(n, 0.3)
    keys = 200
    times = np.arange(keys, dtype=float)
    kq = np.tile([1.0, 0.0, 0.0, 0.0], keys)
    at = np.linspace(0.0, keys - 1.0, n)
    # preallocated outputs: allocating a new result (with the GIL, as it must) would take longer
    # than the fastest loops and hide their GIL-free part
    o1, o3, o4, o9 = np.empty(n), np.empty(3 * n), np.empty(4 * n), np.empty(9 * n)
    return {
        "slerp_batch": lambda: mr.slerp_batch(q, q, t, out=o4),
        "euler_to_quat_batch": lambda: mr.euler_to_quat_batch(e, "XYZ", out=o4),
        "quat_to_euler_batch": lambda: mr.quat_to_euler_batch(q, "XYZ", out=o3),
        "quat_to_matrix_batch": lambda: mr.quat_to_matrix_batch(q, out=o9),
        "matrix_to_quat_batch": lambda: mr.matrix_to_quat_batch(m, out=o4),
        "quat_make_continuous": lambda: mr.quat_make_continuous(q, out=o4),
        "euler_track_to_quat": lambda: mr.euler_track_to_quat(e, "ZYX", out=o4),
        "quat_track_to_euler": lambda: mr.quat_track_to_euler(q, "ZYX", out=o3),
        "track_eval": lambda: mr.track_eval(times, times * 0.5, at, out=o1),
        "quat_track_eval": lambda: mr.quat_track_eval(times, kq, at, out=o4),
    }


@pytest.fixture(scope="module")
def gil_cases():
    return _gil_cases()


@pytest.mark.parametrize("name", ["slerp_batch", "euler_to_quat_batch", "quat_to_euler_batch",
                                  "quat_to_matrix_batch", "matrix_to_quat_batch",
                                  "quat_make_continuous", "euler_track_to_quat",
                                  "quat_track_to_euler", "track_eval", "quat_track_eval"])
def test_batch_releases_the_gil(name, gil_cases, gil_ticks):
    """Another thread runs Python *during* a long batch call: a tick in the middle 60% of the
    call is only possible if the call released the GIL (conftest.ticks_inside says why)."""
    call = gil_cases[name]
    call()  # warm-up (page in the output)
    inside = gil_ticks(call)
    assert max(inside) > 0, inside


# --- rejected buffers ---------------------------------------------------------------------------

def test_float32_is_refused_with_the_argument_name(quats):
    with pytest.raises(TypeError, match=r"^quat_to_matrix_batch\(\): q must hold float64"):
        mr.quat_to_matrix_batch(flat(quats).astype(np.float32))
    with pytest.raises(TypeError, match=r"^quat_to_matrix_batch\(\): q must hold float64"):
        mr.quat_to_matrix_batch(array("f", [1, 0, 0, 0]))


def test_big_endian_float64_is_refused():
    with pytest.raises(TypeError, match=r"^euler_to_quat_batch\(\): angles must hold float64"):
        mr.euler_to_quat_batch(np.zeros(3, dtype=">f8"))


def test_non_buffers_are_refused():
    with pytest.raises(TypeError, match=r"^slerp_batch\(\): q0 must be a C-contiguous float64"):
        mr.slerp_batch([1.0, 0.0, 0.0, 0.0], array("d", [1, 0, 0, 0]), array("d", [0.5]))


def test_non_contiguous_is_refused(quats):
    strided = np.zeros((N, 8))[:, ::2]
    with pytest.raises(ValueError, match=r"^quat_to_matrix_batch\(\): q must be C-contiguous"):
        mr.quat_to_matrix_batch(strided)
    fortran = np.asfortranarray(quats)
    with pytest.raises(ValueError, match=r"C-contiguous"):
        mr.quat_to_matrix_batch(fortran)


def test_length_must_be_a_multiple_of_the_stride():
    with pytest.raises(ValueError, match=r"^quat_to_matrix_batch\(\): q must hold a multiple "
                                         r"of 4 numbers, not 7"):
        mr.quat_to_matrix_batch(array("d", [1.0] * 7))


def test_counts_must_agree():
    with pytest.raises(ValueError, match=r"^slerp_batch\(\): q0, q1 and t must hold the same"):
        mr.slerp_batch(array("d", [1, 0, 0, 0] * 2), array("d", [1, 0, 0, 0] * 2),
                       array("d", [0.5]))


def test_read_only_out_is_refused(quats):
    ro = memoryview(bytes(N * 9 * 8)).cast("d")
    with pytest.raises(TypeError, match=r"^quat_to_matrix_batch\(\): out must be a writable"):
        mr.quat_to_matrix_batch(quats, out=ro)
    frozen = np.zeros(N * 9)
    frozen.flags.writeable = False
    with pytest.raises(TypeError, match=r"out must be a writable"):
        mr.quat_to_matrix_batch(quats, out=frozen)


def test_wrongly_sized_out_is_refused(quats):
    with pytest.raises(ValueError, match=r"^quat_to_matrix_batch\(\): out must hold 2313"):
        mr.quat_to_matrix_batch(quats, out=np.zeros(N * 9 - 9))


def test_overlapping_out_is_refused(quats):
    buf = np.zeros(N * 4 + 4)
    buf[:N * 4] = flat(quats)
    with pytest.raises(ValueError, match=r"^quat_make_continuous\(\): out must not overlap q"):
        mr.quat_make_continuous(buf[:N * 4], out=buf[4:])
    q = flat(quats).copy()
    with pytest.raises(ValueError, match=r"^quat_to_euler_batch\(\): out must not overlap q"):
        mr.quat_to_euler_batch(q, out=q[:N * 3])


def test_bad_element_is_reported_with_its_index(quats):
    q = flat(quats).copy()
    q[4 * 17 + 2] = math.nan
    with pytest.raises(ValueError, match=r"^quat_to_matrix_batch\(\): .*NaN.*element 17 of q"):
        mr.quat_to_matrix_batch(q)
    q = flat(quats).copy()
    q[4 * 40:4 * 41] *= 2.0  # not unit
    with pytest.raises(ValueError, match=r"^quat_to_euler_batch\(\): .*unit.*element 40 of q"):
        mr.quat_to_euler_batch(q, "XYZ")
    t = np.full(N, 0.5)
    t[200] = math.inf
    with pytest.raises(ValueError, match=r"^slerp_batch\(\): .*element 200"):
        mr.slerp_batch(quats, quats, t)


def test_failed_batch_leaves_out_untouched(quats):
    """The core validates everything before writing: out keeps its content on failure."""
    q = flat(quats).copy()
    q[-1] = math.nan
    out = np.full(N * 9, 7.0)
    with pytest.raises(ValueError):
        mr.quat_to_matrix_batch(q, out=out)
    assert np.all(out == 7.0)


def test_multidimensional_buffers_must_be_laid_out_by_elements(quats):
    """(n, 4), (n, 2, 2) and (n, 3, 3) shapes are read element by element; a transposed (4, n)
    array would be read as wrong quaternions, so it is refused instead."""
    ref = np.asarray(mr.quat_to_matrix_batch(flat(quats)))
    assert np.array_equal(np.asarray(mr.quat_to_matrix_batch(quats.reshape(N, 2, 2))), ref)
    mats = ref.reshape(N, 3, 3)
    assert np.array_equal(np.asarray(mr.matrix_to_quat_batch(mats)),
                          np.asarray(mr.matrix_to_quat_batch(ref)))
    with pytest.raises(ValueError, match=r"^quat_to_matrix_batch\(\): q has rows of 257 numbers"
                                         r".*expected shape \(\.\.\., 4\)"):
        mr.quat_to_matrix_batch(np.ascontiguousarray(quats.T))
    with pytest.raises(ValueError, match=r"^matrix_to_quat_batch\(\): m has rows of 257"):
        mr.matrix_to_quat_batch(np.ascontiguousarray(ref.reshape(N, 9).T))
    # Whole rows per element are fine: (3n, 3) holds each matrix as 3 consecutive rows.
    assert np.array_equal(np.asarray(mr.matrix_to_quat_batch(ref.reshape(3 * N, 3))),
                          np.asarray(mr.matrix_to_quat_batch(ref)))
