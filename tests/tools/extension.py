# SPDX-License-Identifier: GPL-3.0-or-later
"""marey as a Blender extension, checked and built by Blender's own tools (Blender 4.2+).

    /usr/bin/python3 tests/tools/extension.py stage DIR
    /usr/bin/python3 tests/tools/extension.py validate [--blender CMD | --bpy VERSION]
    /usr/bin/python3 tests/tools/extension.py build [--out dist/] [--blender CMD | --bpy VERSION]

The manifest stays at the repository root (blender_manifest.toml, the one source of the
extension's metadata), but Blender's `--command extension validate|build` want it beside
__init__.py. So `stage` copies what the zip ships, exactly the files addon/package.py lists
(package_files(): the add-on's modules, the stub, the compiled module, the manifest; no
development tool), into DIR as a flat package folder. `validate` stages into a temporary folder
and runs ``blender -b --factory-startup --command extension validate`` on it; `build` validates,
then runs ``--command extension build --source-dir STAGE --output-dir OUT`` and prints the zip's
path as its last line.

Which Blender: ``--blender CMD`` (a command line, e.g. ``blender`` or
``"$HOME/.cache/marey/venvs/5.3.1/bin/python tests/blender/bpy_host.py"``), or ``--bpy VERSION``
(that venv of .ci/setup, through tests/blender/bpy_host.py, which calls the same bl_pkg function
``blender --command extension`` does), else $BLENDER, else ``blender``. A Blender older than 4.2
has no extension command: the tool says so (exit 1). Plain Python 3, no bpy.
"""
import argparse
import importlib.util
import os
import shlex
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
BPY_HOST = os.path.join(REPO, "tests", "blender", "bpy_host.py")
# Blender's first version with extensions (`--command extension`).
EXTENSIONS_SINCE = (4, 2)
TIMEOUT = 300  # starting Blender and zipping ~1 MB: seconds here; this means "hung"


class ExtensionError(Exception):
    pass


def _package():
    """addon/package.py as a module (the zip's file list lives there, one list for both zips)."""
    spec = importlib.util.spec_from_file_location("marey_package", os.path.join(REPO, "addon", "package.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def stage(dest):
    """Copy the shipped files into `dest` (created; must be empty or absent). Returns `dest`."""
    package = _package()
    if not package.compiled_modules():
        raise ExtensionError("extension.py: no compiled module in addon/: build it first "
                             "(/usr/bin/python3 setup.py build_ext --inplace, or bash .ci/setup)")
    if os.path.isdir(dest) and os.listdir(dest):
        raise ExtensionError("extension.py: stage folder %s is not empty" % dest)
    os.makedirs(dest, exist_ok=True)
    for src, name in package.package_files():
        # "marey/__init__.py" -> DEST/__init__.py: the folder itself is the extension's root
        out = os.path.join(dest, name.split("/", 1)[1])
        os.makedirs(os.path.dirname(out), exist_ok=True)  # data folders (bonemaps/)
        shutil.copy2(src, out)
    return dest


def blender_command(blender=None, bpy=None):
    if bpy:
        cache = os.environ.get("MAREY_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "marey")
        python = os.path.join(cache, "venvs", bpy, "bin", "python")
        if not os.access(python, os.X_OK):
            raise ExtensionError("extension.py: no bpy venv %s (bash .ci/setup makes it)" % python)
        return [python, BPY_HOST]
    return shlex.split(blender or os.environ.get("BLENDER") or "blender")


def _run(cmd, *args):
    try:
        return subprocess.run(cmd + list(args), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True, timeout=TIMEOUT, stdin=subprocess.DEVNULL)
    except OSError as e:
        raise ExtensionError("extension.py: cannot start %s: %s" % (cmd[0], e))


def blender_version(cmd):
    out = _run(cmd, "--version").stdout
    for line in out.splitlines():
        if line.startswith("Blender "):
            return tuple(int(x) for x in line.split()[1].split(".")[:3])
    raise ExtensionError("extension.py: %s --version printed no 'Blender X.Y.Z' line:\n%s" % (cmd, out[-1000:]))


def _extension_command(cmd, *args):
    version = blender_version(cmd)
    if version[:2] < EXTENSIONS_SINCE:
        raise ExtensionError("extension.py: Blender %s has no extension command (Blender %d.%d+); "
                             "there the add-on is installed from addon/package.py's zip"
                             % (".".join(map(str, version)), *EXTENSIONS_SINCE))
    proc = _run(cmd, "-b", "--factory-startup", "--command", "extension", *args)
    return proc.returncode, proc.stdout


def validate(folder, cmd):
    """(exit status, Blender's output) of ``--command extension validate folder``."""
    return _extension_command(cmd, "validate", folder)


def build(out_dir, cmd):
    """Stage, validate and build; returns (zip path, validate output, build output)."""
    os.makedirs(out_dir, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="marey-stage-") as tmp:
        folder = stage(os.path.join(tmp, "marey"))
        rc, vout = validate(folder, cmd)
        if rc != 0:
            raise ExtensionError("extension.py: Blender's validation failed:\n" + vout)
        before = set(os.listdir(out_dir))
        rc, bout = _extension_command(cmd, "build", "--source-dir", folder, "--output-dir", os.path.abspath(out_dir))
        made = sorted(set(os.listdir(out_dir)) - before) or \
            sorted(n for n in os.listdir(out_dir) if n.endswith(".zip") and n in bout)
        if rc != 0 or not made:
            raise ExtensionError("extension.py: Blender's build failed (exit %d):\n%s" % (rc, bout))
    return os.path.abspath(os.path.join(out_dir, made[-1])), vout, bout


def main(argv=None):
    ap = argparse.ArgumentParser(prog="extension.py", description=__doc__.splitlines()[0])
    ap.add_argument("action", choices=("stage", "validate", "build"))
    ap.add_argument("dir", nargs="?", help="stage: the folder to fill")
    ap.add_argument("--out", default=os.path.join(REPO, "dist"), help="build: output folder (default dist/)")
    which = ap.add_mutually_exclusive_group()
    which.add_argument("--blender", help="the Blender command line (default $BLENDER or blender)")
    which.add_argument("--bpy", help="a bpy version of .ci/blenders.txt: its venv's module instead")
    args = ap.parse_args(argv)
    try:
        if args.action == "stage":
            if not args.dir:
                ap.error("stage needs DIR")
            print(stage(args.dir))
            return 0
        cmd = blender_command(args.blender, args.bpy)
        if args.action == "validate":
            with tempfile.TemporaryDirectory(prefix="marey-stage-") as tmp:
                rc, out = validate(stage(os.path.join(tmp, "marey")), cmd)
            sys.stdout.write(out)
            return rc
        path, vout, bout = build(args.out, cmd)
        sys.stdout.write(vout + bout)
        print(path)
        return 0
    except ExtensionError as e:
        print(e, file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
