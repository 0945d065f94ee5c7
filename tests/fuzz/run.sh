#!/usr/bin/env bash
# SPDX-License-Identifier: GPL-3.0-or-later
#
# The fuzz layer of tests/run_all.sh: builds the sanitized module (build.sh) into a temporary
# directory and runs the Hypothesis harness (test_fuzz.py) and the hostile-input tests of tests/core
# (test_hostile.py) on it under ASan and UBSan.
#
#   bash tests/fuzz/run.sh [pytest arguments]
#
# The interpreter is not built with ASan, so its runtime is preloaded (LD_PRELOAD); Python's own
# allocator is switched to malloc (PYTHONMALLOC) so ASan sees every PyMem buffer too. A
# sanitizer report aborts the process: pytest prints no closing line and the exit status is
# non-zero, which run_all.sh counts as a failure. pytest captures only sys.stdout/stderr
# (--capture=sys), so a report written to file descriptor 2 reaches the log. Leak detection is
# off: the interpreter never frees its own state at exit (tests/core's leak tests measure ours).
set -uo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.." || exit 2
PYTHON=${PYTHON:-/usr/bin/python3}
build=$(mktemp -d "${TMPDIR:-/tmp}/marey-fuzz.XXXXXX")
trap 'rm -rf "$build"' EXIT
bash tests/fuzz/build.sh "$build" "${MAREY_FUZZ_SOURCE:-$PWD}" || exit 2
asan=$(${CC:-gcc} -print-file-name=libasan.so)
MAREY_FUZZ_BUILD=$build \
LD_PRELOAD=$asan \
PYTHONMALLOC=malloc \
ASAN_OPTIONS=detect_leaks=0:abort_on_error=1:halt_on_error=1:allocator_may_return_null=1 \
UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    "$PYTHON" -m pytest -q -p no:cacheprovider --capture=sys tests/fuzz tests/core/test_hostile.py "$@"
