# SPDX-License-Identifier: GPL-3.0-or-later
"""pytest setup of the fuzz layer: `_marey` is the sanitized build of run.sh (MAREY_FUZZ_BUILD),
never addon/'s, and tests/core/api_calls.py gives one valid call of every function.

Run through tests/fuzz/run.sh, which builds the module and sets the sanitizer environment;
collection fails with that command otherwise (an unsanitized run would prove little).
"""
import os
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
BUILD = os.environ.get("MAREY_FUZZ_BUILD")
if not BUILD or not os.path.exists(os.path.join(BUILD, "_marey.abi3.so")):
    raise pytest.UsageError("tests/fuzz needs the sanitized build: bash tests/fuzz/run.sh")
sys.path.insert(0, BUILD)
sys.path.insert(1, os.path.join(os.path.dirname(HERE), "core"))

import _marey  # noqa: E402

if os.path.dirname(os.path.abspath(_marey.__file__)) != os.path.abspath(BUILD):
    raise pytest.UsageError(f"imported {_marey.__file__}, not the sanitized build in {BUILD}")
with open(_marey.__file__, "rb") as f:
    if b"__asan_init" not in f.read():
        raise pytest.UsageError(f"{_marey.__file__} is not built with AddressSanitizer")
