# SPDX-License-Identifier: GPL-3.0-or-later
"""Reference and memory leaks: every rotation/interpolation function, on its success path and
on every error path of error_cases.CASES, is called ITERATIONS times; the number of objects the
GC tracks, the reference counts of the arguments (and of their items), and the memory
tracemalloc sees (every
PyMem/PyObject allocation, so a leaked float or tuple shows up) must stay flat.

A leak of one object per call would show as ITERATIONS objects or >= 16 * TRACED_ITERATIONS
bytes; the slack allowed below is far under that and only absorbs interpreter caches (free lists, method
caches, the first-use growth of internal tables).
"""
import gc
import math
import sys
import tracemalloc
from array import array

import numpy as np
import pytest

import _marey as mr
from api_calls import Q, module_calls
from leakcheck import BYTES_SLACK, OBJECT_SLACK
from error_cases import CASES

ITERATIONS = 10_000
TRACED_ITERATIONS = 2_000  # under tracemalloc, which makes each allocation several times slower

# One valid call of every function (api_calls), its arguments bound as defaults so that
# _watched sees them.
SUCCESS = [lambda f=getattr(mr, name), a=args, k=kwargs: f(*a, **k)
           for name, (args, kwargs) in sorted(module_calls().items())]


def _run(calls, n):
    for _ in range(n):
        for call in calls:
            try:
                call()
            except (TypeError, ValueError):
                pass


def _watched(calls):
    """The argument objects whose reference counts must not change: the float, tuple and array
    constants and globals each call passes, and the items inside them (a leaked reference to an
    item of a tuple allocates nothing, so only its count shows it)."""
    seen, out = set(), []

    def add(obj):
        if isinstance(obj, (float, tuple, array)) and id(obj) not in seen:
            seen.add(id(obj))
            out.append(obj)
            if isinstance(obj, tuple):
                for item in obj:
                    add(item)

    for call in calls:
        for const in call.__code__.co_consts:
            add(const)
        for name in call.__code__.co_names:
            add(call.__globals__.get(name))
        for default in call.__defaults__ or ():         # SUCCESS binds (f, args, kwargs)
            items = default.values() if isinstance(default, dict) else default
            for value in items if isinstance(items, (tuple, type({}.values()))) else ():
                add(value)
    return out


def _measure(calls):
    """(growth of GC-tracked objects over ITERATIONS rounds, growth of traced memory over
    TRACED_ITERATIONS rounds, argument refcounts before, after)."""
    watched = _watched(calls)
    assert len(watched) > 20
    _run(calls, 200)  # warm caches: free lists, interned strings, the first EULER_ORDERS
    gc.collect()
    objects0 = len(gc.get_objects())
    refs0 = [sys.getrefcount(a) for a in watched]
    _run(calls, ITERATIONS)
    gc.collect()
    objects1 = len(gc.get_objects())
    refs1 = [sys.getrefcount(a) for a in watched]
    tracemalloc.start()  # slows every allocation down: fewer rounds, still >> BYTES_SLACK / 16
    try:
        # Warm up again under tracing: some first-use growth (read_bvh's, ~200 kB) only settles
        # after ~2000 traced calls and then stays flat (measured: +96 bytes over the next 2000
        # rounds), so the measured window starts after as many rounds as it spans.
        _run(calls, TRACED_ITERATIONS)
        gc.collect()
        mem0 = tracemalloc.get_traced_memory()[0]
        _run(calls, TRACED_ITERATIONS)
        gc.collect()
        mem1 = tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    changed = [(repr(a)[:60], r0, r1) for a, r0, r1 in zip(watched, refs0, refs1) if r0 != r1]
    return objects1 - objects0, mem1 - mem0, changed


def test_success_paths_do_not_leak():
    for call in SUCCESS:  # every call works before we measure it
        call()
    d_objects, d_bytes, changed = _measure(SUCCESS)
    assert d_objects < OBJECT_SLACK, d_objects
    assert d_bytes < BYTES_SLACK, d_bytes
    assert changed == []


def test_error_paths_do_not_leak():
    calls = [c[2] for c in CASES]
    d_objects, d_bytes, changed = _measure(calls)
    assert d_objects < OBJECT_SLACK, d_objects
    assert d_bytes < BYTES_SLACK, d_bytes
    assert changed == []


def test_buffers_are_released_after_every_call():
    """An exported buffer blocks array.array resizing: if any path forgot PyBuffer_Release,
    appending to the arrays would raise BufferError."""
    q = array("d", Q * 4)
    bad = array("d", Q * 3 + (math.nan, 0.0, 0.0, 0.0))
    out = array("d", [0.0] * 16)
    small = array("d", [0.0] * 4)
    mr.quat_make_continuous(q, out=out)
    with pytest.raises(ValueError):
        mr.quat_to_matrix_batch(bad)
    with pytest.raises(ValueError):
        mr.quat_to_matrix_batch(q, out=small)
    with pytest.raises(ValueError):
        mr.quat_make_continuous(bad, out=out)
    with pytest.raises(TypeError):
        mr.slerp_batch(q, q, [0.5] * 4)
    for a in (q, bad, out, small):
        a.append(0.0)  # raises BufferError if still exported
        a.pop()
    n = np.zeros(4)
    with pytest.raises(ValueError):
        mr.quat_to_matrix_batch(n)  # zero quaternion
    n.resize(8, refcheck=False)  # numpy refuses to resize an exported array too
