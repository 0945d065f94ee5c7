# SPDX-License-Identifier: GPL-3.0-or-later
"""The binding's place in the tree (issue #7 item 2): csrc/py/ is the only place that includes
Python.h, and every family file there is assembled by csrc/py/module.c.

The tree is read from disk (not `git ls-files`), so an uncommitted file is caught too; build
outputs and caches are skipped.
"""
import os
import re

import pytest

SKIP_DIRS = {".git", "build", "__pycache__", ".hypothesis", ".pytest_cache", "bin"}
C_SUFFIXES = (".c", ".h", ".cc", ".cpp")
# Any header of CPython's C API pulls in Python.h: structmember.h, pyconfig.h, ...
PYTHON_INCLUDE = re.compile(r'^\s*#\s*include\s*[<"](Python|structmember|pyconfig)\.h[>"]', re.M)


def c_files(root):
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = [d for d in dirnames if d not in SKIP_DIRS]
        for name in filenames:
            if name.endswith(C_SUFFIXES):
                yield os.path.join(dirpath, name)


def test_only_csrc_py_includes_python_h(repo_root):
    binding = os.path.join(repo_root, "csrc", "py") + os.sep
    offenders, inside = [], []
    for path in c_files(repo_root):
        with open(path, encoding="utf-8", errors="replace") as f:
            if not PYTHON_INCLUDE.search(f.read()):
                continue
        (inside if path.startswith(binding) else offenders).append(os.path.relpath(path, repo_root))
    assert offenders == [], f"Python.h included outside csrc/py/: {offenders}"
    # The check must see the binding itself, or it proves nothing (e.g. a moved folder).
    assert "csrc/py/common.h" in inside


def test_python_include_pattern_catches_the_forms_used():
    assert PYTHON_INCLUDE.search('#include <Python.h>\n')
    assert PYTHON_INCLUDE.search('  #  include "structmember.h"\n')
    assert not PYTHON_INCLUDE.search('/* Python.h is included by common.h */\n')


def families(repo_root):
    """{family: path} of every csrc/py/*.c defining mrpy_<family>_exec."""
    found = {}
    py = os.path.join(repo_root, "csrc", "py")
    for name in sorted(os.listdir(py)):
        if name.endswith(".c"):
            with open(os.path.join(py, name), encoding="utf-8") as f:
                for fam in re.findall(r"^int mrpy_(\w+)_exec\(PyObject \*\w+\)$", f.read(), re.M):
                    found[fam] = name
    return found


def test_every_family_is_assembled_by_module_c(repo_root):
    fams = families(repo_root)
    assert "rotation" in fams and "skeleton" in fams
    with open(os.path.join(repo_root, "csrc", "py", "module.c"), encoding="utf-8") as f:
        listed = re.findall(r"^\s*X\((\w+)\)", f.read(), re.M)
    assert sorted(listed) == sorted(fams), (
        "csrc/py/module.c's MRPY_FAMILIES must list exactly the files defining mrpy_<family>_exec")


@pytest.mark.parametrize("suffix", [".c", ".h"])
def test_source_files_stay_small(repo_root, suffix):
    """Issue #7 item 2: no binding file over about 1000 lines."""
    py = os.path.join(repo_root, "csrc", "py")
    sizes = {}
    for name in os.listdir(py):
        if name.endswith(suffix):
            with open(os.path.join(py, name), encoding="utf-8") as f:
                sizes[name] = sum(1 for _ in f)
    assert sizes and max(sizes.values()) <= 1000, sizes
