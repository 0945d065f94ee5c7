#!/usr/bin/env bash
# SPDX-License-Identifier: GPL-3.0-or-later
#
# Builds _marey with AddressSanitizer and UndefinedBehaviorSanitizer into a directory of its own
# (never addon/), for the fuzz layer:
#
#   bash tests/fuzz/build.sh OUTDIR [SOURCE_ROOT]
#
# Compiles every .c file of SOURCE_ROOT/csrc and SOURCE_ROOT/csrc/py (default: this checkout),
# one at a time (the machine is shared), with the flags of setup.py plus the sanitizers, and
# links OUTDIR/_marey.abi3.so. -fno-sanitize-recover=all: undefined behaviour aborts the process
# like an ASan report does, so no report can scroll by unnoticed. MAREY_FUZZ_WERROR=0 drops
# -Werror (to build an older tree whose warnings are not the point).
set -euo pipefail

out=${1:?usage: build.sh OUTDIR [SOURCE_ROOT]}
root=${2:-$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)}
PYTHON=${PYTHON:-/usr/bin/python3}
CC=${CC:-gcc}
include=$("$PYTHON" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')

flags=(-std=c11 -O1 -g -fno-omit-frame-pointer -fPIC -Wall -Wextra -ffp-contract=off
       -fsanitize=address,undefined -fno-sanitize-recover=all
       -DPy_LIMITED_API=0x030B0000 -I"$root/csrc" -I"$root/csrc/py" -I"$include")
[ "${MAREY_FUZZ_WERROR:-1}" = 0 ] || flags+=(-Werror)

mkdir -p "$out/obj"
objects=()
for src in "$root"/csrc/*.c "$root"/csrc/py/*.c; do
    [ -e "$src" ] || continue
    rel=${src#"$root"/csrc/}
    obj="$out/obj/${rel//\//_}.o"
    "$CC" "${flags[@]}" -c "$src" -o "$obj"
    objects+=("$obj")
done
"$CC" -shared -fsanitize=address,undefined -o "$out/_marey.abi3.so" "${objects[@]}" -lm
echo "build.sh: $out/_marey.abi3.so (${#objects[@]} files, ASan + UBSan)"
