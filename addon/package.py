# SPDX-License-Identifier: GPL-3.0-or-later
"""Build marey's installable zip in one step.

    /usr/bin/python3 addon/package.py [--out dist/] [--no-build] [--no-check]

1. builds the C core (`setup.py build_ext --inplace`) unless --no-build, or when the compiled
   module is missing;
2. checks that the compiled module imports in this Python (a broken binary is not packaged) and
   that blender_manifest.toml's platforms include this machine's (the binary's);
3. writes dist/marey-<version>-<platform>.zip holding the folder `marey/`: every addon/*.py,
   _marey.pyi, the compiled _marey*.so / .pyd, and blender_manifest.toml (from addon/, or the
   repository root), no caches. Entries are sorted with fixed timestamps, so the same inputs give
   the same zip bytes.

Blender 3.4+ installs it with Preferences > Add-ons > Install (bpy.ops.preferences.addon_install);
the folder name is the module name, `marey`. Prints the zip's path as its last line.
Runs in plain Python 3 (no bpy).
"""
import argparse
import glob
import os
import platform
import re
import subprocess
import sys
import zipfile

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
PACKAGE = "marey"
# Zip timestamps: the zip format's epoch, for byte-reproducible archives.
ZIP_DATE = (1980, 1, 1, 0, 0, 0)


class PackageError(Exception):
    pass


def platform_tag():
    """This machine as Blender's extension platform names (linux-x64, macos-arm64, ...)."""
    system = {"Linux": "linux", "Darwin": "macos", "Windows": "windows"}.get(platform.system())
    machine = platform.machine().lower()
    arch = {"x86_64": "x64", "amd64": "x64", "aarch64": "arm64", "arm64": "arm64"}.get(machine)
    if system is None or arch is None:
        raise PackageError("package.py: unsupported platform %s/%s" % (platform.system(), machine))
    return "%s-%s" % (system, arch)


def manifest_path():
    for p in (os.path.join(REPO, "blender_manifest.toml"), os.path.join(HERE, "blender_manifest.toml")):
        if os.path.isfile(p):
            return p
    raise PackageError("package.py: no blender_manifest.toml in addon/ or the repository root")


def read_manifest(path):
    with open(path, "rb") as fh:
        data = fh.read()
    try:
        import tomllib  # Python 3.11+
        return tomllib.loads(data.decode("utf-8"))
    except ImportError:  # older Python: the two fields we need, by pattern
        text = data.decode("utf-8")
        out = {}
        m = re.search(r'^version\s*=\s*"([^"]+)"', text, re.M)
        if m:
            out["version"] = m.group(1)
        m = re.search(r'^id\s*=\s*"([^"]+)"', text, re.M)
        if m:
            out["id"] = m.group(1)
        m = re.search(r'^platforms\s*=\s*\[([^\]]*)\]', text, re.M)
        if m:
            out["platforms"] = re.findall(r'"([^"]+)"', m.group(1))
        return out


def compiled_modules():
    return sorted(glob.glob(os.path.join(HERE, "_marey*.so")) + glob.glob(os.path.join(HERE, "_marey*.pyd")))


def sources_newer_than(path):
    """True when a C source or setup.py changed after the compiled module was written."""
    t = os.path.getmtime(path)
    for p in glob.glob(os.path.join(REPO, "csrc", "*")) + [os.path.join(REPO, "setup.py")]:
        if os.path.getmtime(p) > t:
            return True
    return False


def build():
    proc = subprocess.run([sys.executable, "setup.py", "build_ext", "--inplace"], cwd=REPO,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if proc.returncode != 0:
        raise PackageError("package.py: building the C core failed:\n" + proc.stdout[-4000:])


def check_import():
    """The compiled module must import (a fresh interpreter, addon/ on the path)."""
    code = "import sys; sys.path.insert(0, %r); import _marey; print(_marey.__file__)" % HERE
    proc = subprocess.run([sys.executable, "-c", code], stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True)
    if proc.returncode != 0:
        raise PackageError("package.py: the compiled module does not import: "
                           + (proc.stderr.strip().splitlines() or ["?"])[-1])


def package_files():
    """(path on disk, name in the zip) for everything shipped."""
    files = []
    for p in sorted(glob.glob(os.path.join(HERE, "*.py"))):
        files.append(p)
    stub = os.path.join(HERE, "_marey.pyi")
    if os.path.isfile(stub):
        files.append(stub)
    files += compiled_modules()
    out = [(p, PACKAGE + "/" + os.path.basename(p)) for p in files]
    out.append((manifest_path(), PACKAGE + "/blender_manifest.toml"))
    return sorted(set(out), key=lambda x: x[1])


def make_zip(out_dir, do_build=True, do_check=True):
    mods = compiled_modules()
    if do_build or not mods or sources_newer_than(mods[0]):
        if not do_build and mods:
            print("package.py: C sources changed since the module was built: building",
                  file=sys.stderr)
        build()
        mods = compiled_modules()
    if not mods:
        raise PackageError("package.py: no compiled _marey module in %s after the build" % HERE)
    if len(mods) > 1:
        raise PackageError("package.py: several compiled modules (%s): remove the stale ones"
                           % ", ".join(os.path.basename(m) for m in mods))
    if do_check:
        check_import()
    manifest = read_manifest(manifest_path())
    tag = platform_tag()
    if manifest.get("id") != PACKAGE:
        raise PackageError("package.py: blender_manifest.toml id is %r, expected %r" % (manifest.get("id"), PACKAGE))
    plats = manifest.get("platforms")
    if plats and tag not in plats:
        raise PackageError("package.py: blender_manifest.toml platforms %s do not include %s, the "
                           "compiled module's platform" % (plats, tag))
    version = manifest.get("version", "0")
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.abspath(os.path.join(out_dir, "%s-%s-%s.zip" % (PACKAGE, version, tag)))
    tmp = path + ".tmp"
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for src, name in package_files():
            info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            executable = name.endswith((".so", ".pyd"))
            info.external_attr = (0o755 if executable else 0o644) << 16
            with open(src, "rb") as fh:
                zf.writestr(info, fh.read())
    os.replace(tmp, path)  # never a half-written zip under the final name
    return path


def main(argv=None):
    parser = argparse.ArgumentParser(prog="package.py", description="Build marey's installable zip.")
    parser.add_argument("--out", default=os.path.join(REPO, "dist"), help="output folder (default: dist/)")
    parser.add_argument("--no-build", action="store_true",
                        help="do not rebuild the C core (still built when missing or out of date)")
    parser.add_argument("--no-check", action="store_true", help="skip the import check of the module")
    args = parser.parse_args(argv)
    try:
        path = make_zip(args.out, do_build=not args.no_build, do_check=not args.no_check)
    except PackageError as e:
        print(str(e), file=sys.stderr)
        return 1
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
