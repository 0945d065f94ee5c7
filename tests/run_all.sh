#!/usr/bin/env bash
# SPDX-License-Identifier: GPL-3.0-or-later
#
# marey's whole test suite, the README's test command: the three layers in order.
#
#   bash tests/run_all.sh
#
#   1. C      make -C tests/c check          (the core alone, under ASan and UBSan)
#   2. core   /usr/bin/python3 -m pytest -q tests/core   (_marey in plain Python)
#   3. blender  blender -b --factory-startup --python tests/blender/run.py -- -q tests/blender
#
# Every layer runs even when an earlier one fails; each prints its own closing line, then one
# line per layer and a last line "N passed, N failed" summed over the layers (CI reads it). The
# C layer counts checks (each test program prints "N passed, N failed" of its CHECKs), the
# pytest layers count tests.
# Exit status 1 if any layer failed: a non-zero exit, a failed test, or no closing line at all.
# pytest's "no tests collected" (exit 5) counts as a failure: an empty layer proves nothing.
#
# Environment: PYTHON (default /usr/bin/python3: Debian's interpreter, with pytest), BLENDER
# (default blender), MAREY_LAYER_TIMEOUT (seconds per layer, default 1800, so a hung Blender
# cannot eat the CI budget).
set -uo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.." || exit 2
PYTHON=${PYTHON:-/usr/bin/python3}
BLENDER=${BLENDER:-blender}
LAYER_TIMEOUT=${MAREY_LAYER_TIMEOUT:-1800}

logdir=$(mktemp -d "${TMPDIR:-/tmp}/marey-tests.XXXXXX")
trap 'rm -rf "$logdir"' EXIT

total_passed=0
total_failed=0
summary=()
any_failed=0

# count WORD FILE MODE -> the number before WORD ("12 passed") in a layer's log.
#   last: pytest; the closing line is the last one with a count ("3 failed, 10 passed in 1.2s");
#         "1 error"/"2 errors" count as failed.
#   sum:  C; every test program prints exactly "N passed, N failed" (tests/c/check.h) after the
#         Makefile's "== bin/test_x" line; the lines are added up, and a program that printed no
#         such line (it crashed, e.g. a sanitizer abort) counts as one failure.
count() {
    local word=$1 file=$2 mode=$3 pattern
    case $word in
        failed) pattern='[0-9]+ (failed|errors?)' ;;
        *) pattern="[0-9]+ $word" ;;
    esac
    if [ "$mode" = last ]; then
        local line
        line=$(grep -E '[0-9]+ (passed|failed|errors?|skipped)|no tests ran' "$file" | tail -n 1)
        printf '%s\n' "$line" | grep -oE "$pattern" | awk '{s += $1} END {print s + 0}'
    else
        local n
        n=$(grep -E '^[0-9]+ passed, [0-9]+ failed$' "$file" | grep -oE "$pattern" | awk '{s += $1} END {print s + 0}')
        if [ "$word" = failed ]; then
            local programs summaries
            programs=$(grep -cE '^== ' "$file")
            summaries=$(grep -cE '^[0-9]+ passed, [0-9]+ failed$' "$file")
            [ "$programs" -le "$summaries" ] || n=$((n + programs - summaries))
        fi
        echo "$n"
    fi
}

# run_layer NAME MODE COMMAND... : runs one layer, streaming its output, and records its counts.
run_layer() {
    local name=$1 mode=$2
    shift 2
    local log="$logdir/$name.log" rc passed failed skipped note="" t0=$SECONDS
    echo "=== layer $name: $*"
    timeout --kill-after=30 "$LAYER_TIMEOUT" "$@" < /dev/null 2>&1 | tee "$log"
    rc=${PIPESTATUS[0]}
    passed=$(count passed "$log" "$mode")
    failed=$(count failed "$log" "$mode")
    skipped=$(count skipped "$log" "$mode")
    if [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ]; then
        note=" (timed out after ${LAYER_TIMEOUT}s)"
    elif [ "$rc" -eq 5 ] && [ "$mode" = last ]; then
        note=" (no tests collected)"
    fi
    if [ "$rc" -ne 0 ] && [ "$failed" -eq 0 ]; then
        # the runner failed without a failed test to show for it (build error, crash,
        # nothing collected): the layer counts as one failure so the total says so
        failed=1
        [ -n "$note" ] || note=" (exit status $rc without a failed test)"
    fi
    if [ "$rc" -eq 0 ] && [ "$failed" -ne 0 ]; then
        note=" (exit status 0 but failures reported)"
    fi
    if [ "$passed" -eq 0 ] && [ "$failed" -eq 0 ]; then
        failed=1
        note="${note:- (no closing line with a count)}"
    fi
    [ "$failed" -eq 0 ] || any_failed=1
    total_passed=$((total_passed + passed))
    total_failed=$((total_failed + failed))
    summary+=("$(printf '%-8s %d passed, %d failed, %d skipped, exit %d, %d s%s' \
        "$name" "$passed" "$failed" "$skipped" "$rc" "$((SECONDS - t0))" "$note")")
}

start=$SECONDS
run_layer c sum make -C tests/c check
run_layer core last "$PYTHON" -m pytest -q tests/core
run_layer blender last "$BLENDER" -b --factory-startup --python tests/blender/run.py -- -q tests/blender
run_layer fuzz last bash tests/fuzz/run.sh

echo "=== summary ($((SECONDS - start)) s)"
printf '%s\n' "${summary[@]}"
echo "$total_passed passed, $total_failed failed"
exit "$any_failed"
