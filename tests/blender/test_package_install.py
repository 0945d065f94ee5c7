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
zip_path = sys.argv[sys.argv.index("--") + 1]
res = {}
res["install"] = sorted(bpy.ops.preferences.addon_install(filepath=zip_path, overwrite=True))
errors = []
mod = addon_utils.enable("marey", default_set=True, handle_error=lambda e: errors.append(repr(e)))
res["enable_errors"] = errors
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
    assert all(n.startswith("marey/") and n.count("/") == 1 for n in names), names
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


def test_package_installs_in_a_clean_blender_and_bakes(zip_path, tmp_path):
    path = zip_path
    env = dict(os.environ)
    env["BLENDER_USER_SCRIPTS"] = str(tmp_path / "user_scripts")
    env["BLENDER_USER_CONFIG"] = str(tmp_path / "user_config")
    env["BLENDER_USER_DATAFILES"] = str(tmp_path / "user_datafiles")
    proc = subprocess.run([bpy.app.binary_path, "-b", "--factory-startup", "--python-expr", INSTALL_AND_RUN,
                           "--", path], cwd=str(tmp_path), env=env, stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True, timeout=TIMEOUT)
    res = None
    for line in proc.stdout.splitlines():
        if line.startswith("PACKAGE_RESULT "):
            res = json.loads(line[len("PACKAGE_RESULT "):])
    assert res is not None, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert res["install"] == ["FINISHED"]
    assert res["enable_errors"] == []
    installed = os.path.join(str(tmp_path / "user_scripts"), "addons", "marey", "__init__.py")
    assert res["module_file"] == installed  # the installed copy, not the source tree
    assert os.path.isfile(os.path.join(os.path.dirname(installed), "_marey.abi3.so")) or \
        [p for p in os.listdir(os.path.dirname(installed)) if p.startswith("_marey") and p.endswith((".so", ".pyd"))]
    # rebake: keys z = 3 and z = -3 (the same as 2pi - 3): Blender's Euler interpolation spins
    # through 0; the quaternion curves take the short way through pi.
    assert res["rebake"] == ["FINISHED"] and res["rebake_mode"] == "QUATERNION"
    assert abs(abs(res["rebake_mid_angle_z"]) - math.pi) <= F32_ANGLE_TOL, res["rebake_mid_angle_z"]
    assert res["bake"] == ["FINISHED"], res["bake"]
    assert res["bake_tip_error"] <= TIP_REL_TOL * res["bake_chain_length"], res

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
