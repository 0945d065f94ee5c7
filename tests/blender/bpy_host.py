# SPDX-License-Identifier: GPL-3.0-or-later
"""Blender's command line over the ``bpy`` module, so a bpy venv can stand in for a ``blender``.

The ``bpy`` wheels from PyPI are Blender as a Python module: no ``blender`` executable, and
``bpy.app.binary_path`` is empty. Tests, benches and the add-on's CLI start child Blenders as
``[bpy.app.binary_path, "-b", "--factory-startup", FILE.blend, "--python", SCRIPT, "--", ARGS]``;
in a bpy venv this module is that child:

    <venv>/bin/python tests/blender/bpy_host.py -b --factory-startup [FILE.blend]
        [--python SCRIPT | --python-expr EXPR]... [--python-exit-code N] [-- ARGS]
    <venv>/bin/python tests/blender/bpy_host.py -b --command extension validate DIR
    <venv>/bin/python tests/blender/bpy_host.py --version

and `start()` (called by tests/blender/run.py and this module) points ``bpy.app.binary_path``
(writable in the module build) at a small launcher script that runs this file with the same
interpreter, so every ``bpy.app.binary_path`` caller gets a working Blender command line.

What each option does, as Blender does it (checked against the Debian 3.4 binary):
- ``-b``/``--background``: the module is always in the background; accepted.
- ``--factory-startup``: ``wm.read_factory_settings()``: factory preferences and the factory
  startup scene, before anything else runs (Blender reads it instead of the user's files).
- ``FILE.blend``: opened (``wm.open_mainfile``) when reached, in command-line order.
- ``--python SCRIPT`` runs it as ``__main__`` (``__file__`` set), ``--python-expr`` runs the
  text; ``sys.argv`` is the whole command line, the binary first, as in Blender, so scripts read
  their arguments after ``--``. A ``SystemExit`` ends the process with its code; any other
  exception prints its traceback and the next option goes on, exit status 0 (Blender's
  behaviour), unless an earlier ``--python-exit-code N`` asked to exit at once with N.
- ``--command NAME ARGS...`` (Blender 4.2+): the command registered by Blender's own add-on
  (``extension`` is bl_pkg's ``cli_extension``, the same function ``blender --command extension``
  calls); its return value is the exit status.
- ``--version``: ``Blender X.Y.Z``, the first line Blender prints.
Anything else is refused with a message (exit 1) rather than silently ignored.
"""
import os
import shutil
import sys
import tempfile
import traceback

# The launcher made by the first process of a tree; its children reuse it (and never delete it).
LAUNCHER_ENV = "MAREY_BPY_LAUNCHER"
# `blender --command NAME` -> (module, function) of the add-on that registers NAME in Blender.
COMMANDS = {"extension": ("bl_pkg", "cli_extension")}


_CLEANUP = []


def exit_now(code):
    """End the process with `code` without the interpreter's teardown: the bpy module can crash
    while Python finalizes it after a script opened files with an add-on registered (seen with
    bpy 4.2: a CLI run that printed its result, then SIGSEGV, exit -11), which would replace
    the script's exit status. Blender's binary exits through its own window-manager exit."""
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    finally:
        for fn in _CLEANUP:
            fn()
        os._exit(code)


def _launcher():
    """The path of an executable that runs this file with this interpreter."""
    path = os.environ.get(LAUNCHER_ENV)
    if path and os.access(path, os.X_OK):
        return path
    folder = tempfile.mkdtemp(prefix="marey-bpy-")
    _CLEANUP.append(lambda: shutil.rmtree(folder, True))
    path = os.path.join(folder, "blender")
    with open(path, "w") as fh:
        fh.write('#!/bin/sh\nexec "%s" "%s" "$@"\n' % (sys.executable, os.path.abspath(__file__)))
    os.chmod(path, 0o755)
    os.environ[LAUNCHER_ENV] = path
    return path


def start(factory_startup=True):
    """Import bpy as a module, make ``bpy.app.binary_path`` a working Blender command line, and
    (as ``--factory-startup``) load the factory preferences and startup scene. Returns bpy."""
    import bpy
    if not bpy.app.binary_path:
        bpy.app.binary_path = _launcher()
    if factory_startup:
        bpy.ops.wm.read_factory_settings()
    return bpy


def is_module():
    """True when bpy is the PyPI module (no Blender executable behind it)."""
    import bpy
    return not bpy.app.binary_path or bpy.app.binary_path == os.environ.get(LAUNCHER_ENV)


def _run_python(kind, value, argv):
    """One --python/--python-expr; returns True when it raised (SystemExit propagates)."""
    sys.argv = argv
    try:
        if kind == "--python":  # not runpy: it would put the script's path in sys.argv[0]
            with open(value, "rb") as fh:
                code = compile(fh.read(), value, "exec")
            exec(code, {"__name__": "__main__", "__file__": os.path.abspath(value)})
        else:
            exec(compile(value, "<string>", "exec"), {"__name__": "__main__"})
    except SystemExit:
        raise
    except BaseException:
        traceback.print_exc()
        return True
    return False


def main(args):
    if "--version" in args[:args.index("--") if "--" in args else len(args)]:
        import bpy
        print("Blender %s" % bpy.app.version_string)
        return 0
    cut = args.index("--") if "--" in args else len(args)
    own = args[:cut]
    bpy = start(factory_startup="--factory-startup" in own)
    argv = [bpy.app.binary_path] + list(args)
    exit_code_on_error = 0
    i = 0
    while i < cut:
        a = args[i]
        if a in ("-b", "--background", "--factory-startup", "-noaudio"):
            i += 1
        elif a in ("--python", "--python-expr", "--python-exit-code"):
            if i + 1 >= cut:
                print("bpy_host: %s needs a value" % a, file=sys.stderr)
                return 1
            if a == "--python-exit-code":
                exit_code_on_error = int(args[i + 1])
            elif _run_python(a, args[i + 1], argv) and exit_code_on_error:
                return exit_code_on_error  # Blender exits at once, the later options unread
            i += 2
        elif a == "--command":
            if i + 1 >= cut or args[i + 1] not in COMMANDS:
                print("bpy_host: --command knows %s" % ", ".join(sorted(COMMANDS)), file=sys.stderr)
                return 1
            module, func = COMMANDS[args[i + 1]]
            rest = args[i + 2:]  # a command takes the rest of the line, "--" included
            return int(getattr(__import__(module), func)(rest) or 0)
        elif a.endswith(".blend") and not a.startswith("-"):
            bpy.ops.wm.open_mainfile(filepath=a)
            i += 1
        else:
            print("bpy_host: option %r is not emulated over the bpy module" % a, file=sys.stderr)
            return 1
    return 0


def exit_code(e):
    """The process exit status of a SystemExit, as Python computes it."""
    if e.code is None:
        return 0
    if isinstance(e.code, int):
        return e.code
    print(e.code, file=sys.stderr)
    return 1


if __name__ == "__main__":
    try:
        status = main(sys.argv[1:])
    except SystemExit as e:
        status = exit_code(e)
    exit_now(status)
