# SPDX-License-Identifier: GPL-3.0-or-later
"""addon/cli.py's bake and compare commands on a real IK rig, in a `blender -b` subprocess.

Oracle for the bake: Blender itself, opening the saved result with the IK constraint muted and
evaluating where the chain's tip is, against the target's evaluated position.
"""
import csv
import hashlib
import json

import bpy
import cli_runner

from fcurve_snapshot import find_fcurve
from rigs import edit_bones, new_armature

TIMEOUT = 120  # a run here takes a few seconds; this means "hung"
FRAMES = (1, 12)
# The tip must reach the (reachable) target: 1e-4 of the chain length pins "the bake happened and
# Blender shows it" (an unbaked or wrongly written pose misses by 10% or more); the bake's own
# accuracy goal (1e-6) is pinned by the test_bake_* suite.
TIP_TOL = 1e-4


def run_cli(args, cwd):
    proc = cli_runner.run(args, cwd, TIMEOUT)
    lines = [l for l in proc.stdout.splitlines() if l.strip()]
    return proc.returncode, json.loads(lines[-1]), proc.stderr


def save_ik_rig(path):
    """Two connected bones with an IK constraint (chain 2) on an animated empty, within reach."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    sc = bpy.context.scene
    sc.frame_start, sc.frame_end = FRAMES
    obj = new_armature("Arm")
    edit_bones(obj, [{"name": "upper", "head": (0.0, 0.0, 0.0), "tail": (0.0, 0.1, 1.0)},
                     {"name": "lower", "head": (0.0, 0.1, 1.0), "tail": (0.0, 0.0, 2.0),
                      "parent": "upper", "connect": True}])
    tgt = bpy.data.objects.new("Target", None)
    sc.collection.objects.link(tgt)
    for f, loc in ((FRAMES[0], (0.5, 0.3, 1.5)), (FRAMES[1], (-0.6, 0.2, 1.2))):
        tgt.location = loc
        tgt.keyframe_insert("location", frame=f)
    c = obj.pose.bones["lower"].constraints.new("IK")
    c.target, c.chain_count = tgt, 2
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return str(path)


def digest(path):
    with open(path, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


def test_cli_bake_writes_a_result_blender_evaluates_on_target(tmp_path, clean_scene):
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    empty = str(tmp_path / "empty.blend")  # no rig: reported, the other file goes on
    bpy.ops.wm.save_as_mainfile(filepath=empty, copy=True)
    src = save_ik_rig(tmp_path / "ik.blend")
    before = digest(src)
    code, summary, err = run_cli(["bake", "--frame-start", str(FRAMES[0]), "--frame-end", str(FRAMES[1]),
                                  "--solver", "sdls", "--prefer", "previous", "--mute", empty, src],
                                 cwd=str(tmp_path))
    assert code == 1, (summary, err)  # the empty file failed
    assert "no armature with IK constraints" in summary["files"][0]["error"]
    f = summary["files"][1]
    assert f["status"] == "ok" and f["output"] == str(tmp_path / "ik.marey.blend")
    assert f["armatures"][0]["armature"] == "Arm" and f["armatures"][0]["frames"] == FRAMES[1] - FRAMES[0] + 1
    assert digest(src) == before
    bpy.ops.wm.open_mainfile(filepath=f["output"], load_ui=False)
    obj, tgt = bpy.data.objects["Arm"], bpy.data.objects["Target"]
    assert obj.pose.bones["lower"].constraints[0].mute  # --mute
    for bone in ("upper", "lower"):
        for i in range(4):
            fc = find_fcurve(obj, 'pose.bones["%s"].rotation_quaternion' % bone, i)
            assert fc is not None and len(fc.keyframe_points) == FRAMES[1] - FRAMES[0] + 1
    chain = 0.0
    for b in obj.data.bones:
        chain += b.length
    for frame in range(FRAMES[0], FRAMES[1] + 1):
        bpy.context.scene.frame_set(frame)
        tip = obj.matrix_world @ obj.pose.bones["lower"].tail
        assert (tip - tgt.matrix_world.translation).length <= TIP_TOL * chain, frame


def test_cli_compare_writes_csv_per_file_and_saves_nothing(tmp_path, clean_scene):
    a = save_ik_rig(tmp_path / "a.blend")
    b = save_ik_rig(tmp_path / "b.blend")
    code, summary, err = run_cli(["compare", "--frame-start", str(FRAMES[0]), "--frame-end", str(FRAMES[1]),
                                  "--csv", str(tmp_path / "{stem}.compare.csv"), a, b], cwd=str(tmp_path))
    assert code == 0, (summary, err)
    for f, stem in zip(summary["files"], ("a", "b")):
        assert f["status"] == "ok" and f["output"] is None
        with open(tmp_path / ("%s.compare.csv" % stem), newline="") as fh:
            rows = list(csv.DictReader(fh))
        assert len(rows) == FRAMES[1] - FRAMES[0] + 1
        assert {"frame", "marey_tip_error", "blender_tip_error", "angle_deg"} <= set(rows[0])
        assert f["armatures"][0]["summary"]
    assert sorted(p.name for p in tmp_path.iterdir() if p.suffix == ".blend") == ["a.blend", "b.blend"]


def test_cli_compare_needs_stem_for_several_files(tmp_path, clean_scene):
    a = save_ik_rig(tmp_path / "a.blend")
    b = save_ik_rig(tmp_path / "b.blend")
    code, summary, _ = run_cli(["compare", "--csv", str(tmp_path / "same.csv"), a, b], cwd=str(tmp_path))
    assert code == 1
    assert all("{stem}" in f["error"] for f in summary["files"])
