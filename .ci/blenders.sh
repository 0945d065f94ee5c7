# SPDX-License-Identifier: GPL-3.0-or-later
#
# The Blender matrix, read from .ci/blenders.txt: sourced by .ci/setup, tests/run_all.sh and
# tests/bench/run_matrix.sh (one reading of the pins and of MAREY_BLENDERS for all three).
#
#   marey_blenders            the selected entries, one per line: "NAME BPY PYTHON [MORE]"
#                             (debian's line is "debian - -"); exit 1 with a message on an
#                             unknown token in MAREY_BLENDERS
#   marey_venv BPY            the venv folder of a bpy version
#   marey_debian_version      Debian's Blender version ("3.4.1"), or nothing if not installed
#   marey_find_python X.Y     an interpreter of Python X.Y that can make venvs, or nothing
#
# MAREY_BLENDERS (unset, empty or "all": every line) is a comma-separated list of tokens; a
# token selects a line when it is its name ("debian", "4.5"), its version ("5.0.1"), or a
# leading part of its version ("5", "3.4": Debian's line matches its Blender's version).
# MAREY_CACHE (default ~/.cache/marey) holds venvs/<bpy> and wheels/.

MAREY_ROOT=${MAREY_ROOT:-$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)}
MAREY_PINS=${MAREY_PINS:-$MAREY_ROOT/.ci/blenders.txt}
MAREY_CACHE=${MAREY_CACHE:-$HOME/.cache/marey}
BLENDER=${BLENDER:-blender}

marey_venv() { printf '%s/venvs/%s\n' "$MAREY_CACHE" "$1"; }

marey_debian_version() {
    command -v "$BLENDER" > /dev/null 2>&1 || return 0
    "$BLENDER" --version 2> /dev/null | sed -n 's/^Blender \([0-9][0-9.]*\).*/\1/p' | head -n 1
}

# _marey_matches TOKEN NAME VERSION
_marey_matches() {
    [ "$1" = "$2" ] || [ "$1" = "$3" ] || { [ -n "$3" ] && [ "${3#"$1".}" != "$3" ]; }
}

marey_blenders() {
    local lines tokens token name bpy py more version matched n selected=" " debian_version=""
    lines=$(grep -vE '^[[:space:]]*(#|$)' "$MAREY_PINS" | awk '{print $1, $2, $3, $4}' | sed 's/ *$//')
    if [ -z "${MAREY_BLENDERS:-}" ] || [ "$MAREY_BLENDERS" = all ]; then
        printf '%s\n' "$lines"
        return 0
    fi
    IFS=', ' read -r -a tokens <<< "$MAREY_BLENDERS"
    debian_version=$(marey_debian_version)
    for token in "${tokens[@]}"; do
        [ -n "$token" ] || continue
        matched=0 n=0
        while read -r name bpy py more; do
            n=$((n + 1))
            version=$bpy
            [ "$name" != debian ] || version=$debian_version
            if _marey_matches "$token" "$name" "$version"; then
                matched=1
                selected+="$n "
            fi
        done <<< "$lines"
        if [ "$matched" -eq 0 ]; then
            echo "MAREY_BLENDERS: '$token' matches no Blender of $MAREY_PINS (names:" \
                 "$(printf '%s\n' "$lines" | awk '{print $1}' | tr '\n' ' ')debian=${debian_version:-not installed})" >&2
            return 1
        fi
    done
    # file order, each once
    printf '%s\n' "$lines" | awk -v sel="$selected" 'index(sel, " " NR " ")'
}

marey_find_python() {
    local want=$1 cand
    for cand in "${PYENV_ROOT:-$HOME/.pyenv}"/versions/"$want".*/bin/python"$want" \
                "$(command -v "python$want" 2> /dev/null)" "/usr/bin/python$want"; do
        [ -n "$cand" ] && [ -x "$cand" ] || continue
        # Debian's interpreter can make venvs only with python3-venv (ensurepip) installed.
        if "$cand" -c 'import ensurepip, venv' > /dev/null 2>&1; then
            echo "$cand"
            return 0
        fi
    done
    return 0
}
