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
ADDON = os.path.join(ROOT, "addon")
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
