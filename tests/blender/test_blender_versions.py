# SPDX-License-Identifier: GPL-3.0-or-later
"""The Blender differences the test infrastructure handles, pinned in every Blender of the matrix.

The same assertions run against Debian's binary and against each bpy module (through
tests/blender/bpy_host.py, the launcher ``bpy.app.binary_path`` points at there), so passing in
both says the emulation behaves as Blender's command line does on what the tests rely on:
``--version``, ``--factory-startup``, a .blend argument, ``--python``/``--python-expr`` with
arguments after ``--``, exit codes (``sys.exit``, an uncaught exception with and without
``--python-exit-code``), and ``--command extension`` from 4.2.
"""
import json
import os
import subprocess

import bpy
import pytest

TIMEOUT = 120  # a child Blender starts in 1-5 s here; this means "hung"
# The factory startup file's objects (the default cube scene), in every version of the matrix.
FACTORY_OBJECTS = ["Camera", "Cube", "Light"]
EXTENSIONS_SINCE = (4, 2, 0)


def child(*args, **kw):
    return subprocess.run([bpy.app.binary_path] + list(args), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                          text=True, timeout=TIMEOUT, stdin=subprocess.DEVNULL, **kw)


def result(proc, mark="RESULT "):
    lines = [l[len(mark):] for l in proc.stdout.splitlines() if l.startswith(mark)]
    assert lines, proc.stdout[-2000:] + proc.stderr[-2000:]
    return json.loads(lines[-1])


def test_binary_path_is_a_blender_command_line_of_this_version():
    assert bpy.app.binary_path and os.access(bpy.app.binary_path, os.X_OK)
    proc = child("--version")
    assert proc.returncode == 0
    # the first "Blender X.Y.Z" line (5.x's module may log a color-management line before it)
    line = next(l for l in proc.stdout.splitlines() if l.startswith("Blender "))
    assert line.split()[:2] == ["Blender", bpy.app.version_string.split()[0]]


def test_factory_startup_and_arguments_after_the_double_dash():
    expr = ("import bpy, json, sys; print('RESULT ' + json.dumps({'objects': sorted(o.name for o in bpy.data.objects),"
            " 'args': sys.argv[sys.argv.index('--') + 1:], 'version': list(bpy.app.version),"
            " 'addons': sorted(a.module for a in bpy.context.preferences.addons)}))")
    res = result(child("-b", "--factory-startup", "--python-expr", expr, "--", "a", "--b", "c d"))
    assert res["objects"] == FACTORY_OBJECTS
    assert res["args"] == ["a", "--b", "c d"]
    assert tuple(res["version"]) == tuple(bpy.app.version)
    # factory preferences: only add-ons Blender enables by default, never a marey left over
    assert not [a for a in res["addons"] if "marey" in a], res["addons"]


def test_a_blend_argument_is_opened_before_the_script(tmp_path):
    path = str(tmp_path / "one.blend")
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    bpy.data.objects.new("OnlyInTheFile", None)
    bpy.context.scene.collection.objects.link(bpy.data.objects["OnlyInTheFile"])
    bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
    expr = "import bpy, json; print('RESULT ' + json.dumps(sorted(o.name for o in bpy.data.objects)))"
    assert result(child("-b", "--factory-startup", path, "--python-expr", expr)) == ["OnlyInTheFile"]


@pytest.mark.parametrize("expr,extra,code", [
    ("import sys; sys.exit(7)", [], 7),                          # SystemExit: its code, at once
    ("raise RuntimeError('boom')", [], 0),                       # Blender goes on, exits 0 ...
    ("raise RuntimeError('boom')", ["--python-exit-code", "4"], 4),  # ... unless told otherwise
    ("pass", ["--python-exit-code", "4"], 0),
])
def test_exit_status_of_a_script(expr, extra, code):
    # --python-exit-code must come before the script it applies to, as in Blender
    proc = child("-b", "--factory-startup", *extra, "--python-expr", expr)
    assert proc.returncode == code, proc.stderr[-2000:]
    if "boom" in expr:
        assert "RuntimeError: boom" in proc.stdout + proc.stderr  # Blender prints it on stdout


def test_a_script_file_runs_as_main_with_its_file(tmp_path):
    script = tmp_path / "s.py"
    script.write_text("import json, sys\nprint('RESULT ' + json.dumps([__name__, __file__, sys.argv[-1]]))\n")
    name, file, last = result(child("-b", "--factory-startup", "--python", str(script), "--", "x"))
    assert name == "__main__" and os.path.samefile(file, str(script)) and last == "x"


@pytest.mark.skipif(bpy.app.version < EXTENSIONS_SINCE, reason="--command is Blender 4.2+")
def test_command_extension_exists_from_4_2(tmp_path):
    proc = child("-b", "--factory-startup", "--command", "extension", "validate", str(tmp_path))
    # an empty folder has no manifest: refused, naming the manifest file
    assert proc.returncode != 0
    assert "blender_manifest.toml" in proc.stdout + proc.stderr
