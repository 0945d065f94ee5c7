#!/usr/bin/env bash
# SPDX-License-Identifier: GPL-3.0-or-later
#
# The Blender benchmarks once per Blender of the matrix (.ci/blenders.txt): bench_bake.py
# (marey.bake_ik vs nla.bake of Blender's IK) and bench_curves.py (bulk F-curve writes vs
# keyframe_points.insert), each measuring marey and Blender's own baseline in the same process,
# because Blender's speed changes between releases.
#
#   bash tests/bench/run_matrix.sh [--blenders LIST] [-- ARGS for both benches]
#
# Every line a bench prints is prefixed with the Blender it ran in ("bpy-5.0.1 | ..."), so the
# lines of different versions can be compared side by side; a bench that fails prints
# "<blender> | <bench> FAILED (exit N)" and the script exits 1 at the end. --blenders LIST (or
# MAREY_BLENDERS) as in tests/run_all.sh. Needs .ci/setup's venvs and the built module.
set -uo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/../.." || exit 2
extra=()
while [ $# -gt 0 ]; do
    case $1 in
        --blenders) MAREY_BLENDERS=${2:?--blenders needs a list}; shift 2 ;;
        --blenders=*) MAREY_BLENDERS=${1#--blenders=}; shift ;;
        --) shift; extra=("$@"); break ;;
        *) echo "tests/bench/run_matrix.sh: unknown argument '$1'" >&2; exit 2 ;;
    esac
done
export MAREY_BLENDERS
# shellcheck source=.ci/blenders.sh
source .ci/blenders.sh
blenders=$(marey_blenders) || exit 2

status=0
while read -r name bpy _; do
    [ -n "$name" ] || continue
    if [ "$name" = debian ]; then
        label=blender-$(marey_debian_version)
        cmd=("$BLENDER" -b --factory-startup)
    else
        label=bpy-$bpy
        venv=$(marey_venv "$bpy")
        if [ ! -x "$venv/bin/python" ]; then
            echo "$label | not run: no venv at $venv (bash .ci/setup makes it)"
            status=1
            continue
        fi
        cmd=("$venv/bin/python" tests/blender/bpy_host.py -b --factory-startup)
    fi
    for bench in bench_bake bench_curves; do
        t0=$SECONDS
        "${cmd[@]}" --python "tests/bench/$bench.py" -- "${extra[@]}" < /dev/null 2>&1 |
            grep -vE '^(Read blend|Blender quit|Info: |[0-9]{2}:[0-9]{2}\.[0-9]{3} )' | sed "s/^/$label | /"
        rc=${PIPESTATUS[0]}
        if [ "$rc" -ne 0 ]; then
            echo "$label | $bench FAILED (exit $rc)"
            status=1
        fi
        echo "$label | $bench: $((SECONDS - t0)) s"
    done
done <<< "$blenders"
exit "$status"
