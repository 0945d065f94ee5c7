# SPDX-License-Identifier: GPL-3.0-or-later
"""addon/package.py's zip, installed into a clean headless Blender and used.

The install runs in a separate `blender -b --factory-startup` whose user scripts and config
folders (BLENDER_USER_SCRIPTS, BLENDER_USER_CONFIG) are temporary, so the user's real Blender is
never touched; there Blender's own installer (preferences.addon_install) unpacks the zip and
addon_utils enables `marey`. The add-on must then run from the installed copy, not the source
tree: a rebake and an IK bake, checked by Blender's evaluation in that process.
"""
import json
import math
import os
import subprocess
import zipfile

import bpy
import pytest

from tolerances import TIP_REL_TOL

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PACKAGE_PY = os.path.join(REPO, "addon", "package.py")
PYTHON = os.environ.get("MAREY_PYTHON", "/usr/bin/python3")
# The rebake's midpoint rotation is exactly pi about Z (the two keys are symmetric about it); what
# the installed add-on's curves give back went through float32 keys, Blender's float32
# interpolation and its float32 matrix -> Euler: a few float32 ulps of pi (~2.4e-7 rad each).
F32_ANGLE_TOL = 1e-5
TIMEOUT = 300  # building the C core and starting Blender: ~10-30 s here; this means "hung"

INSTALL_AND_RUN = r'''
import bpy, addon_utils, json, math, os, sys
zip_path, how = sys.argv[sys.argv.index("--") + 1:][:2]
res = {}
errors = []
if how == "legacy":  # Preferences > Add-ons > Install, then enable "marey"
    res["install"] = sorted(bpy.ops.preferences.addon_install(filepath=zip_path, overwrite=True))
    name = "marey"
    mod = addon_utils.enable(name, default_set=True, handle_error=lambda e: errors.append(repr(e)))
else:  # Blender 4.2+: Install from Disk into the user repository, enabled on install
    res["install"] = sorted(bpy.ops.extensions.package_install_files(
        filepath=zip_path, repo="user_default", enable_on_install=True))
    name = "bl_ext.user_default.marey"
    mod = sys.modules.get(name)
    if not addon_utils.check(name)[1]:
        errors.append("not enabled after install")
res["enable_errors"] = errors
res["module_name"] = getattr(mod, "__name__", None)
res["module_file"] = getattr(mod, "__file__", None)
res["scripts_dir"] = bpy.utils.user_resource("SCRIPTS")

# A rebake with the installed operator: a flipping Euler key pair becomes quaternion curves.
bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
sc = bpy.context.scene
arm = bpy.data.armatures.new("Arm"); obj = bpy.data.objects.new("Arm", arm)
sc.collection.objects.link(obj); bpy.context.view_layer.objects.active = obj
bpy.ops.object.mode_set(mode="EDIT")
a = arm.edit_bones.new("upper"); a.head, a.tail = (0, 0, 0), (0, 0.1, 1)
b = arm.edit_bones.new("lower"); b.head, b.tail = (0, 0.1, 1), (0, 0, 2); b.parent = a; b.use_connect = True
bpy.ops.object.mode_set(mode="OBJECT")
pb = obj.pose.bones["upper"]; pb.rotation_mode = "XYZ"
pb.rotation_euler = (0.0, 0.0, 3.0); pb.keyframe_insert("rotation_euler", frame=1)
pb.rotation_euler = (0.0, 0.0, -3.0); pb.keyframe_insert("rotation_euler", frame=11)
try:
    res["rebake"] = sorted(bpy.ops.marey.rebake_rotation(bone_names="upper", target_mode="QUATERNION"))
except Exception as e:
    res["rebake"] = repr(e)
res["rebake_mode"] = pb.rotation_mode
sc.frame_set(6)
res["rebake_mid_angle_z"] = pb.matrix_basis.to_euler("XYZ")[2]

# An IK bake with the installed operator.
obj.animation_data_clear()
pb.rotation_mode = "QUATERNION"; pb.rotation_quaternion = (1, 0, 0, 0)
tgt = bpy.data.objects.new("Target", None); sc.collection.objects.link(tgt)
for f, loc in ((1, (0.5, 0.3, 1.5)), (10, (-0.6, 0.2, 1.2))):
    tgt.location = loc; tgt.keyframe_insert("location", frame=f)
c = obj.pose.bones["lower"].constraints.new("IK"); c.target = tgt; c.chain_count = 2
try:
    res["bake"] = sorted(bpy.ops.marey.bake_ik(frame_start=1, frame_end=10, mute_constraints=True))
except Exception as e:
    res["bake"] = repr(e)
tip_err = 0.0
for f in range(1, 11):
    sc.frame_set(f)
    tip = obj.matrix_world @ obj.pose.bones["lower"].tail
    tip_err = max(tip_err, (tip - tgt.matrix_world.translation).length)
res["bake_tip_error"] = tip_err
res["bake_chain_length"] = sum(bn.length for bn in arm.bones)
print("PACKAGE_RESULT " + json.dumps(res))
'''


def build_zip(out_dir, *extra):
    proc = subprocess.run([PYTHON, PACKAGE_PY, "--out", str(out_dir)] + list(extra), cwd=REPO,
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=TIMEOUT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    path = proc.stdout.strip().splitlines()[-1]
    assert os.path.isfile(path) and os.path.dirname(path) == os.path.abspath(str(out_dir))
    return path


@pytest.fixture(scope="module")
def zip_path(tmp_path_factory):
    """One zip for the tests of this module. --no-build: package.py still compiles the core when
    it is missing or older than any C source (so the zip never ships a stale binary), but skips
    the rebuild right after .ci/run's build."""
    return build_zip(tmp_path_factory.mktemp("dist"), "--no-build")


def test_package_zip_holds_the_addon_folder_and_nothing_else(zip_path, tmp_path):
    path = zip_path
    with zipfile.ZipFile(path) as zf:
        names = zf.namelist()
        manifest = zf.read("marey/blender_manifest.toml").decode()
    presets = {"marey/bonemaps/" + p for p in os.listdir(os.path.join(REPO, "addon", "bonemaps"))
               if p.endswith(".json")}
    assert presets and presets <= set(names)  # the retarget's bone map presets
    assert all(n.startswith("marey/") and n.count("/") == 1 for n in names if n not in presets), names
    py = {os.path.basename(p) for p in os.listdir(os.path.join(REPO, "addon")) if p.endswith(".py")}
    # the add-on's modules, and no development tool (they stay in addon/, beside it)
    dev_tools = {"demo.py", "dev_loader.py", "package.py"}
    assert dev_tools <= py
    assert {n for n in names if n.endswith(".py")} == {"marey/" + p for p in py - dev_tools}
    assert "marey/_marey.pyi" in names and "marey/blender_manifest.toml" in names
    assert [n for n in names if n.startswith("marey/_marey") and n.endswith((".so", ".pyd"))]
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]
    assert 'id = "marey"' in manifest
    # same inputs, same bytes (sorted entries, fixed timestamps)
    again = build_zip(tmp_path / "again", "--no-build")
    with open(path, "rb") as f1, open(again, "rb") as f2:
        assert f1.read() == f2.read()


def user_env(tmp_path):
    """A child Blender's environment whose user folders (scripts, config, extensions) are
    temporary: the user's real Blender is never touched."""
    env = dict(os.environ)
    for var, folder in (("BLENDER_USER_RESOURCES", "user"), ("BLENDER_USER_SCRIPTS", "user_scripts"),
                        ("BLENDER_USER_CONFIG", "user_config"), ("BLENDER_USER_DATAFILES", "user_datafiles"),
                        ("BLENDER_USER_EXTENSIONS", "user_extensions")):
        env[var] = str(tmp_path / folder)
    return env


def install_and_run(path, how, tmp_path):
    """Install the zip `how` ("legacy" or "extension") in a clean child Blender and use it
    there; returns the script's result dict."""
    proc = subprocess.run([bpy.app.binary_path, "-b", "--factory-startup", "--python-expr", INSTALL_AND_RUN,
                           "--", path, how], cwd=str(tmp_path), env=user_env(tmp_path), stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True, timeout=TIMEOUT)
    res = None
    for line in proc.stdout.splitlines():
        if line.startswith("PACKAGE_RESULT "):
            res = json.loads(line[len("PACKAGE_RESULT "):])
    assert res is not None, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert res["install"] == ["FINISHED"]
    assert res["enable_errors"] == []
    # rebake: keys z = 3 and z = -3 (the same as 2pi - 3): Blender's Euler interpolation spins
    # through 0; the quaternion curves take the short way through pi.
    assert res["rebake"] == ["FINISHED"] and res["rebake_mode"] == "QUATERNION", res["rebake"]
    assert abs(abs(res["rebake_mid_angle_z"]) - math.pi) <= F32_ANGLE_TOL, res["rebake_mid_angle_z"]
    assert res["bake"] == ["FINISHED"], res["bake"]
    assert res["bake_tip_error"] <= TIP_REL_TOL * res["bake_chain_length"], res
    return res


def test_package_installs_in_a_clean_blender_and_bakes(zip_path, tmp_path):
    """package.py's zip as a legacy add-on (Preferences > Add-ons > Install): how Blender 3.4-4.1
    install it, and still accepted by 4.2+."""
    path = zip_path
    res = install_and_run(path, "legacy", tmp_path)
    installed = os.path.join(str(tmp_path / "user_scripts"), "addons", "marey", "__init__.py")
    assert res["module_name"] == "marey"
    assert res["module_file"] == installed  # the installed copy, not the source tree
    assert [p for p in os.listdir(os.path.dirname(installed)) if p.startswith("_marey") and p.endswith((".so", ".pyd"))]
    env = user_env(tmp_path)

    # The installed cli.py runs too, and uses the installed add-on (not the source tree).
    blend = str(tmp_path / "rig.blend")
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    arm = bpy.data.objects.new("Rig", bpy.data.armatures.new("Rig"))
    bpy.context.scene.collection.objects.link(arm)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    arm.data.edit_bones.new("b").tail = (0.0, 0.0, 1.0)
    bpy.ops.object.mode_set(mode="OBJECT")
    pb = arm.pose.bones["b"]
    pb.rotation_mode = "XYZ"
    for f, z in ((1, 3.0), (11, -3.0)):
        pb.rotation_euler = (0.0, 0.0, z)
        pb.keyframe_insert("rotation_euler", frame=f)
    bpy.ops.wm.save_as_mainfile(filepath=blend, copy=True)
    cli = os.path.join(os.path.dirname(installed), "cli.py")
    proc = subprocess.run([bpy.app.binary_path, "-b", "--factory-startup", "--python", cli, "--", "rebake", blend],
                          cwd=str(tmp_path), env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          timeout=TIMEOUT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads([l for l in proc.stdout.splitlines() if l.strip()][-1])
    assert summary["ok"] and summary["addon"] == os.path.dirname(installed)
    assert os.path.isfile(str(tmp_path / "rig.marey.blend"))


ENABLE_ONLY = r'''
import bpy, addon_utils, json, sys
zip_path = sys.argv[sys.argv.index("--") + 1]
bpy.ops.preferences.addon_install(filepath=zip_path, overwrite=True)
errors = []
mod = addon_utils.enable("marey", default_set=True, handle_error=lambda e: errors.append(str(e)))
print("ENABLE_RESULT " + json.dumps({"module": mod is not None, "errors": errors}))
'''


def test_a_binary_that_cannot_load_is_refused_clearly_at_enable(zip_path, tmp_path):
    """Where the compiled core cannot load (another platform's or Python's binary; here: the
    same zip with the module's ELF header saying AArch64, as an arm64 build would), enabling
    fails at once with marey's message saying what it needs, and nothing is registered."""
    bad = str(tmp_path / "marey-broken.zip")
    with zipfile.ZipFile(zip_path) as src, zipfile.ZipFile(bad, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename.endswith(".so"):  # e_machine (offset 18) = 183, AArch64
                data = data[:18] + (183).to_bytes(2, "little") + data[20:]
            dst.writestr(info, data)
    proc = subprocess.run([bpy.app.binary_path, "-b", "--factory-startup", "--python-expr", ENABLE_ONLY,
                           "--", bad], cwd=str(tmp_path), env=user_env(tmp_path), stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True, timeout=TIMEOUT)
    line = [l for l in proc.stdout.splitlines() if l.startswith("ENABLE_RESULT ")]
    assert line, proc.stdout[-2000:] + proc.stderr[-2000:]
    res = json.loads(line[0][len("ENABLE_RESULT "):])
    assert not res["module"] and len(res["errors"]) == 1, res
    assert res["errors"][0].startswith("marey cannot load its compiled core (_marey) in Blender "
                                       + bpy.app.version_string), res
    assert "Python 3.11+" in res["errors"][0]


# --------------------------------------------------------------------------------------------
# The extension (Blender 4.2+), checked and built by Blender's own tools (tests/tools/extension.py)
# --------------------------------------------------------------------------------------------

EXTENSION_TOOL = os.path.join(REPO, "tests", "tools", "extension.py")
# Blender's extension platform (the manifest's `platforms`) and first version with extensions.
EXTENSIONS_SINCE = (4, 2, 0)
needs_extensions = pytest.mark.skipif(bpy.app.version < EXTENSIONS_SINCE,
                                      reason="Blender %s has no extensions (4.2+)" % bpy.app.version_string)


def extension_tool(*args):
    """tests/tools/extension.py run against THIS Blender (the binary, or bpy_host's launcher)."""
    return subprocess.run([PYTHON, EXTENSION_TOOL] + list(args) + ["--blender", bpy.app.binary_path],
                          cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=TIMEOUT)


@pytest.fixture(scope="module")
def extension_zip(tmp_path_factory):
    out = tmp_path_factory.mktemp("extension")
    proc = extension_tool("build", "--out", str(out))
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    path = proc.stdout.strip().splitlines()[-1]
    assert os.path.isfile(path) and os.path.dirname(path) == str(out), proc.stdout
    return path


def manifest_range():
    import tomllib
    with open(os.path.join(REPO, "blender_manifest.toml"), "rb") as fh:
        m = tomllib.load(fh)
    version = lambda text: tuple(int(x) for x in text.split("."))  # noqa: E731
    return version(m["blender_version_min"]), version(m["blender_version_max"])


@needs_extensions
def test_extension_validates_and_builds_with_blenders_own_tool(extension_zip, zip_path):
    with zipfile.ZipFile(extension_zip) as zf:
        names = set(zf.namelist())
        manifest = zf.read("blender_manifest.toml")
    with zipfile.ZipFile(zip_path) as zf:
        legacy = {n.split("/", 1)[1] for n in zf.namelist()}
    # the same files as package.py's zip (Blender's build puts them at the archive's root)
    assert names == legacy, names ^ legacy
    with open(os.path.join(REPO, "blender_manifest.toml"), "rb") as fh:
        assert manifest == fh.read()  # the root's manifest, the one source


@needs_extensions
def test_extension_validation_can_fail(tmp_path):
    """Blender's validator is really consulted: a staged folder whose manifest lacks a required
    field is refused."""
    folder = str(tmp_path / "marey")
    proc = subprocess.run([PYTHON, EXTENSION_TOOL, "stage", folder], cwd=REPO, stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True, timeout=TIMEOUT)
    assert proc.returncode == 0, proc.stderr
    path = os.path.join(folder, "blender_manifest.toml")
    with open(path) as fh:
        text = fh.read()
    assert 'tagline = "' in text
    with open(path, "w") as fh:
        fh.write("\n".join(l for l in text.splitlines() if not l.startswith("tagline")) + "\n")
    proc = subprocess.run([bpy.app.binary_path, "-b", "--factory-startup", "--command", "extension", "validate",
                           folder], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=TIMEOUT)
    assert proc.returncode != 0 and "tagline" in proc.stdout, proc.stdout[-2000:]


@needs_extensions
def test_extension_installs_as_bl_ext_and_bakes(extension_zip, tmp_path):
    res = install_and_run(extension_zip, "extension", tmp_path)
    assert res["module_name"] == "bl_ext.user_default.marey"
    folder = os.path.join(str(tmp_path / "user_extensions"), "user_default", "marey")
    assert res["module_file"] == os.path.join(folder, "__init__.py")  # the installed copy
    assert [p for p in os.listdir(folder) if p.startswith("_marey") and p.endswith(".so")]


@pytest.mark.skipif(bpy.app.version >= EXTENSIONS_SINCE, reason="this Blender has extensions")
def test_before_4_2_the_extension_tool_says_there_is_no_extension_command():
    proc = extension_tool("validate")
    assert proc.returncode == 1 and "has no extension command" in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr


def test_manifest_range_holds_this_blender_and_every_pinned_one():
    """The manifest says which Blenders work: every bpy of the matrix is inside
    [blender_version_min, blender_version_max) (max is exclusive in Blender's manifest), and so
    is this one when it has extensions."""
    low, high = manifest_range()
    assert low == EXTENSIONS_SINCE
    if bpy.app.version >= EXTENSIONS_SINCE:
        assert low <= bpy.app.version < high, (bpy.app.version, low, high)
    with open(os.path.join(REPO, ".ci", "blenders.txt")) as fh:
        pins = [l.split()[1] for l in fh if l.strip() and not l.startswith("#") and l.split()[1] != "-"]
    assert pins
    for pin in pins:
        assert low <= tuple(int(x) for x in pin.split(".")) < high, pin


def elf_platform(data):
    """Blender's platform name of an ELF binary from its header bytes (the System V ABI: EI_CLASS
    at 4, EI_DATA at 5, e_machine at 18; 62 = x86-64, 183 = AArch64): an oracle independent of
    package.py's own reading."""
    assert data[:4] == b"\x7fELF", "not an ELF binary"
    machine = int.from_bytes(data[18:20], "little" if data[5] == 1 else "big")
    return "linux-" + {62: "x64", 183: "arm64"}[machine]


def test_manifest_and_bl_info_match_what_ships(zip_path):
    import ast
    import tomllib
    with zipfile.ZipFile(zip_path) as zf:
        manifest = tomllib.loads(zf.read("marey/blender_manifest.toml").decode())
        binary = [n for n in zf.namelist() if n.startswith("marey/_marey") and n.endswith(".so")]
        assert len(binary) == 1, binary
        plat = elf_platform(zf.read(binary[0])[:64])
        init = ast.parse(zf.read("marey/__init__.py"))
    assert manifest["id"] == "marey" and manifest["type"] == "add-on"
    assert tuple(int(x) for x in manifest["blender_version_min"].split(".")) >= (4, 2, 0)
    assert manifest["platforms"] == [plat]  # exactly the shipped binary's platform
    with open(os.path.join(REPO, "blender_manifest.toml"), "rb") as fh:
        assert tomllib.loads(fh.read().decode()) == manifest  # the root's card, copied as it is
    bl_info = next(ast.literal_eval(n.value) for n in init.body if isinstance(n, ast.Assign)
                   and any(getattr(t, "id", None) == "bl_info" for t in n.targets))
    assert tuple(bl_info["blender"]) <= (3, 4, 0)  # enabled by 3.4 (the install test runs it there)
    assert tuple(bl_info["version"]) == tuple(int(x) for x in manifest["version"].split("."))


@pytest.mark.parametrize("change,message", [
    (('id = "marey"', 'id = "marey_x"'), "id is 'marey_x'"),
    (('platforms = ["linux-x64"]', 'platforms = ["linux-x64", "windows-x64"]'), "ships one compiled module"),
    (('platforms = ["linux-x64"]', 'platforms = ["macos-arm64"]'), "ships one compiled module"),
    (('blender_version_min = "4.2.0"', 'blender_version_min = "4.1.0"'), "blender_version_min"),
    (('version = "0.1.0"', 'version = "0.2.0"'), "differs from bl_info"),
])
def test_package_refuses_a_manifest_that_does_not_match(tmp_path, change, message):
    with open(os.path.join(REPO, "blender_manifest.toml")) as fh:
        text = fh.read()
    assert change[0] in text
    bad = tmp_path / "blender_manifest.toml"
    bad.write_text(text.replace(change[0], change[1]))
    out = tmp_path / "dist"
    proc = subprocess.run([PYTHON, PACKAGE_PY, "--out", str(out), "--no-build", "--manifest", str(bad)],
                          cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=TIMEOUT)
    assert proc.returncode == 1 and message in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr
    assert not out.exists() or not list(out.iterdir())  # no zip, not even a partial one
