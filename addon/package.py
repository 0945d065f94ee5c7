# SPDX-License-Identifier: GPL-3.0-or-later
"""Build marey's installable zip in one step.

    /usr/bin/python3 addon/package.py [--out dist/] [--no-build] [--no-check] [--manifest PATH]

1. builds the C core (`setup.py build_ext --inplace`, in a private temporary build folder)
   unless --no-build, or when the compiled module is missing or older than a C source;
2. checks that the compiled module imports in this Python (a broken binary is not packaged),
   and the manifest against what ships: id `marey`, Blender 4.2+, `platforms` exactly the
   platform of the compiled module (read from the binary's own header: a platform listed without
   its binary would install there and fail to import), and the same version as bl_info;
3. writes dist/marey-<version>-<platform>.zip holding the folder `marey/`: the add-on only, that is
   every addon/*.py but the development tools (DEV_TOOLS: this script, demo.py, dev_loader.py),
   _marey.pyi, the compiled _marey*.so / .pyd, and blender_manifest.toml (kept at the repository
   root, the design card; Blender 4.2+ reads it from the package root, so it is copied beside
   __init__.py), no caches. Entries are sorted with fixed timestamps, so the same inputs give the
   same zip bytes.

Blender 3.4+ installs it with Preferences > Add-ons > Install (bpy.ops.preferences.addon_install);
the folder name is the module name, `marey`. Prints the zip's path as its last line.
Runs in plain Python 3 (no bpy).
"""
import argparse
import glob
import os
import re
import subprocess
import sys
import zipfile

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
PACKAGE = "marey"
# Zip timestamps: the zip format's epoch, for byte-reproducible archives.
ZIP_DATE = (1980, 1, 1, 0, 0, 0)
# Development tools kept beside the add-on in addon/ but not part of it: the packager itself, the
# headless demo (the README's main job, run from the source tree) and the source-tree loader of
# tests, benches and the demo. cli.py ships: the headless bake / rebake / compare is a function
# of the add-on (run as `blender -b --python <installed folder>/cli.py -- ...`, it uses the
# installed add-on; from the source tree it finds dev_loader.py beside itself).
DEV_TOOLS = ("demo.py", "dev_loader.py", "package.py")


class PackageError(Exception):
    pass


# Blender's first version with extensions (and so with blender_manifest.toml).
MANIFEST_MIN_BLENDER = (4, 2, 0)

# Machine codes of the binary formats -> Blender's platform arch names. ELF e_machine: 62 x86-64,
# 183 AArch64; Mach-O cputype: 0x01000007 x86-64, 0x0100000c arm64; PE machine: 0x8664 x86-64,
# 0xaa64 arm64.
_ELF_ARCH = {62: "x64", 183: "arm64"}
_MACHO_ARCH = {0x01000007: "x64", 0x0100000C: "arm64"}
_PE_ARCH = {0x8664: "x64", 0xAA64: "arm64"}


def manifest_path(override=None):
    """The manifest: `override`, else the repository root's (the design card's place)."""
    candidates = [override] if override else [os.path.join(REPO, "blender_manifest.toml"),
                                              os.path.join(HERE, "blender_manifest.toml")]
    for p in candidates:
        if os.path.isfile(p):
            return p
    raise PackageError("package.py: no manifest at %s" % " or ".join(candidates))


def binary_platform(path):
    """The Blender platform name (linux-x64, macos-arm64, windows-x64, ...) of a compiled module,
    from its file header (ELF, Mach-O or PE), not from the machine that runs this script."""
    with open(path, "rb") as fh:
        head = fh.read(4096)
    if head[:4] == b"\x7fELF":
        order = "little" if head[5] == 1 else "big"
        arch = _ELF_ARCH.get(int.from_bytes(head[18:20], order))
        system = "linux"
    elif head[:4] in (b"\xcf\xfa\xed\xfe", b"\xfe\xed\xfa\xcf"):
        order = "little" if head[0] == 0xCF else "big"
        arch = _MACHO_ARCH.get(int.from_bytes(head[4:8], order))
        system = "macos"
    elif head[:2] == b"MZ" and len(head) >= 64:
        pe = int.from_bytes(head[60:64], "little")
        arch = _PE_ARCH.get(int.from_bytes(head[pe + 4:pe + 6], "little")) if head[pe:pe + 4] == b"PE\0\0" else None
        system = "windows"
    else:
        raise PackageError("package.py: %s is not an ELF, Mach-O or PE binary" % path)
    if arch is None:
        raise PackageError("package.py: %s is built for a %s architecture Blender has no platform "
                           "name for" % (path, system))
    return "%s-%s" % (system, arch)


def bl_info_of(path):
    """addon/__init__.py's bl_info, read without importing it (it imports bpy)."""
    import ast
    with open(path, "rb") as fh:
        tree = ast.parse(fh.read(), filename=path)
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "bl_info" for t in node.targets):
            return ast.literal_eval(node.value)
    raise PackageError("package.py: %s has no bl_info" % path)


def _version_tuple(text):
    try:
        return tuple(int(x) for x in str(text).split("."))
    except ValueError:
        raise PackageError("package.py: %r is not a version like 4.2.0" % (text,))


def check_manifest(manifest, tag, info):
    """The manifest against what ships (see the module docstring); raises PackageError."""
    name = "blender_manifest.toml"
    if manifest.get("id") != PACKAGE:
        raise PackageError("package.py: %s id is %r, expected %r" % (name, manifest.get("id"), PACKAGE))
    if manifest.get("type") != "add-on":
        raise PackageError("package.py: %s type is %r, expected 'add-on'" % (name, manifest.get("type")))
    if _version_tuple(manifest.get("blender_version_min", "0")) < MANIFEST_MIN_BLENDER:
        raise PackageError("package.py: %s blender_version_min is %r; manifests exist from Blender %s"
                           % (name, manifest.get("blender_version_min"), ".".join(map(str, MANIFEST_MIN_BLENDER))))
    plats = manifest.get("platforms")
    if plats != [tag]:
        raise PackageError("package.py: %s platforms are %s, but the package ships one compiled module, "
                           "built for %s: list exactly [\"%s\"]" % (name, plats, tag, tag))
    if _version_tuple(manifest.get("version", "0")) != tuple(info.get("version", ())):
        raise PackageError("package.py: %s version %r differs from bl_info's %r"
                           % (name, manifest.get("version"), info.get("version")))
    if tuple(info.get("blender", (99,))) > (3, 4, 0):
        raise PackageError("package.py: bl_info blender %r: marey supports Blender 3.4+" % (info.get("blender"),))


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
    import shutil
    import tempfile
    # A private build folder: never the shared build/ temp another build may be using.
    tmp = tempfile.mkdtemp(prefix="marey-package-build-")
    try:
        proc = subprocess.run([sys.executable, "setup.py", "build_ext", "--inplace", "-t", tmp], cwd=REPO,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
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


def package_files(manifest=None):
    """(path on disk, name in the zip) for everything shipped."""
    files = [p for p in sorted(glob.glob(os.path.join(HERE, "*.py")))
             if os.path.basename(p) not in DEV_TOOLS]
    stub = os.path.join(HERE, "_marey.pyi")
    if os.path.isfile(stub):
        files.append(stub)
    files += compiled_modules()
    out = [(p, PACKAGE + "/" + os.path.basename(p)) for p in files]
    # the retarget's bone map presets (retarget_maps.PRESET_DIR)
    out += [(p, PACKAGE + "/bonemaps/" + os.path.basename(p))
            for p in sorted(glob.glob(os.path.join(HERE, "bonemaps", "*.json")))]
    out.append((manifest_path(manifest), PACKAGE + "/blender_manifest.toml"))
    return sorted(set(out), key=lambda x: x[1])


def make_zip(out_dir, do_build=True, do_check=True, manifest=None):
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
    manifest_file = manifest_path(manifest)
    manifest = read_manifest(manifest_file)
    tag = binary_platform(mods[0])
    check_manifest(manifest, tag, bl_info_of(os.path.join(HERE, "__init__.py")))
    version = manifest.get("version", "0")
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.abspath(os.path.join(out_dir, "%s-%s-%s.zip" % (PACKAGE, version, tag)))
    tmp = path + ".tmp"
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for src, name in package_files(manifest_file):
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
    parser.add_argument("--manifest", help="manifest to ship (default: the repository's blender_manifest.toml)")
    args = parser.parse_args(argv)
    try:
        path = make_zip(args.out, do_build=not args.no_build, do_check=not args.no_check,
                        manifest=args.manifest)
    except (PackageError, OSError) as e:
        print(str(e) if isinstance(e, PackageError) else "package.py: %s" % e, file=sys.stderr)
        return 1
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
