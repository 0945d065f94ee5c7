# SPDX-License-Identifier: GPL-3.0-or-later
"""pytest setup for tests/core: `_marey` in plain Python.

Puts addon/ on sys.path so `import _marey` finds the built addon/_marey.abi3.so. If the module is
not built, collection fails with the build command: nothing is skipped silently.

Hypothesis: one profile, "marey", with a moderate example count and no deadline (the machine is
shared and timing-based failures would be noise); MAREY_HYPOTHESIS_EXAMPLES overrides the count.
No example database: the .hypothesis directory is shared by every run in the tree (other
engineers', other builds), and replaying its entries made Hypothesis 6.67 fail its
data_too_large health check at small example counts. A failure prints its seed and the
falsifying example, which is what reproduces it.
"""
import os
import sys

import pytest
from hypothesis import HealthCheck, settings

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
# tests/fuzz/run.sh also runs the hostile-input tests against its ASan + UBSan build: then that
# build, not addon/'s module, is the one to import.
ADDON = os.environ.get("MAREY_FUZZ_BUILD") or os.path.join(ROOT, "addon")
if ADDON not in sys.path:
    sys.path.insert(0, ADDON)

try:
    import _marey  # noqa: E402
except ImportError as exc:  # pragma: no cover - a build problem, not a test result
    raise pytest.UsageError(
        f"cannot import _marey from {ADDON} ({exc}); build it first: "
        f"cd {ROOT} && /usr/bin/python3 setup.py build_ext --inplace") from exc

settings.register_profile(
    "marey",
    max_examples=int(os.environ.get("MAREY_HYPOTHESIS_EXAMPLES", "60")),
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("marey")


@pytest.fixture(scope="session")
def marey():
    """The `_marey` module (imported from addon/)."""
    return _marey


@pytest.fixture(scope="session")
def repo_root():
    return ROOT


def ticks_inside(call, tries=10):
    """Counts of another thread's Python ticks that land in the middle 60 % of `call()`'s
    duration, one count per try (stops at the first non-zero count).

    The ticking thread timestamps each tick while it holds the GIL. A tick in the middle 60 % of
    the call is impossible unless the call released the GIL: while C code holds it no other
    thread runs Python at all, and a thread switch between bytecodes just before or after the
    call only gives ticks near its ends (the waiting thread may run for a whole switch interval
    after the call returns, which is why a plain "did the counter move" check cannot fail).
    Once the call releases the GIL the waiting thread takes it at once and ticks throughout.
    Several tries because on a loaded machine the ticking thread may get no core at first.
    Use: `assert max(ticks_inside(call)) > 0`."""
    import threading
    import time

    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(time.perf_counter())

    th = threading.Thread(target=count)
    th.start()
    inside = []
    try:
        for _ in range(tries):
            start = time.perf_counter()
            call()
            end = time.perf_counter()
            lo, hi = start + 0.2 * (end - start), end - 0.2 * (end - start)
            inside.append(sum(lo < t < hi for t in list(ticks)))
            if inside[-1]:
                break
    finally:
        stop.set()
        th.join()
    return inside


@pytest.fixture(scope="session")
def gil_ticks():
    """conftest.ticks_inside as a fixture, for tests that check a call releases the GIL."""
    return ticks_inside
