# SPDX-License-Identifier: GPL-3.0-or-later
"""The one runner of marey's Blender test layer: pytest inside Blender.

    blender -b --factory-startup --python tests/blender/run.py -- [pytest args]
    <bpy venv>/bin/python tests/blender/run.py [pytest args]

Inside a Blender binary everything after ``--`` goes to ``pytest.main``. In a Python whose
``bpy`` is the PyPI module (the venvs of .ci/setup), every argument goes there, and the runner
first does what ``-b --factory-startup`` does for the binary (tests/blender/bpy_host.py: the
factory preferences and startup scene, and a ``bpy.app.binary_path`` that starts a child
"Blender" over the same module, so tests that launch Blender work unchanged). The runner puts the repository root and
``addon/`` on ``sys.path`` (so ``import _marey`` and ``import tests...`` work; the add-on
itself is enabled as the package ``marey`` by tests/blender/conftest.py's fixture) and exits
Blender with pytest's exit code.

Why ``sys.exit`` and not only ``--python-exit-code``: Blender turns an uncaught exception in a
``--python`` script into exit code 0 unless ``--python-exit-code N`` is given, but a
``SystemExit`` raised by the script does end the process with its code (checked with Blender
3.4: ``sys.exit(3)`` gives status 3). So every path below ends in ``sys.exit(code)``, an
internal error included (code 3, pytest's INTERNAL_ERROR), and the command line needs no extra
flag. pytest's exit code 5 (no tests collected) is passed through unchanged: tests/run_all.sh
treats it as a failure.
"""
import os
import sys
import traceback

# pytest's ExitCode.INTERNAL_ERROR, used when the runner itself cannot start pytest.
EXIT_INTERNAL_ERROR = 3

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
ADDON = os.path.join(REPO, "addon")


def pytest_args(argv, module):
    """The arguments after the first ``--`` (Blender's own options come before it); all of them
    (but a leading ``--``) when bpy is a module started by this script."""
    if module:
        return argv[2:] if argv[1:2] == ["--"] else argv[1:]
    if "--" in argv:
        return argv[argv.index("--") + 1:]
    return []


def host():
    """Import bpy; in a plain Python (bpy as a module), start it as ``-b --factory-startup``
    would. Returns True when this script started the module itself."""
    try:
        import bpy
    except ImportError:
        print("tests/blender/run.py: no bpy in this Python (%s): run it in Blender "
              "(blender -b --factory-startup --python tests/blender/run.py -- ARGS) or with a bpy "
              "venv's python (bash .ci/setup makes them)" % sys.executable, file=sys.stderr)
        raise SystemExit(EXIT_INTERNAL_ERROR)
    if bpy.app.binary_path:  # a Blender binary, or bpy_host.py already did the start
        return False
    sys.path.insert(0, HERE)
    import bpy_host
    bpy_host.start(factory_startup=True)
    return True


def main(module):
    for path in (ADDON, REPO):
        if path not in sys.path:
            sys.path.insert(0, path)
    args = pytest_args(sys.argv, module)
    if not args:
        args = [HERE]
    try:
        import pytest
    except ImportError:
        print("tests/blender/run.py: pytest is not importable from Blender's Python "
              f"({sys.version.split()[0]}); install python3-pytest", file=sys.stderr)
        return EXIT_INTERNAL_ERROR
    try:
        return int(pytest.main(args))
    except BaseException:  # a crash inside pytest must still give a non-zero exit status
        traceback.print_exc()
        return EXIT_INTERNAL_ERROR


if __name__ == "__main__":
    started_here = host()
    code = main(started_here)
    if started_here:  # bpy as a module: exit without its teardown (see bpy_host.exit_now)
        import bpy_host
        bpy_host.exit_now(code)
    sys.stdout.flush()
    sys.stderr.flush()
    sys.exit(code)
