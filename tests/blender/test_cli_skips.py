# SPDX-License-Identifier: GPL-3.0-or-later
"""addon/cli.py on files like the demo's own output (issue #9 item 4): an armature with no IK goal
is skipped and said, not a failure of the file; --restarts and --time-cap reach the operator;
the summary and the progress lines name the frames that did not converge.

The demo's file (addon/demo.py, section ik): one chain baked by marey.bake_ik (its IK muted by
marey, so still a goal), one baked by nla.bake whose constraints the user muted afterwards (no
goal left). Oracle for the saved result: Blender opening it (the baked chain's curves are there).
"""
import json

import bpy
import cli_runner

from fcurve_snapshot import find_fcurve
from rigs import add_empty, add_ik, chain_rig, key_location

TIMEOUT = 120  # a run here takes a few seconds; this means "hung"
FRAMES = 8
FAR_FRAMES = (3, 7)


def _chain(name, x):
    obj = chain_rig(3, name=name, location=(x, 0.0, 0.0))
    target = add_empty(name + "Target")
    key_location(target, [(f, (x + 0.5, 0.4 + 0.05 * f, 1.8)) for f in range(1, FRAMES + 1)])
    con = add_ik(obj, "b02", target, 3)
    return obj, target, con


def save_demo_like(path):
    """The demo's kind of output file: 'Marey' baked by marey (IK muted by marey), 'Blender' with
    its IK constraint muted by the user."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, FRAMES
    ours, _, _ = _chain("Marey", -3.0)
    theirs, _, con = _chain("Blender", 3.0)
    bpy.context.view_layer.objects.active = ours
    assert bpy.ops.marey.bake_ik(mute_constraints=True) == {'FINISHED'}
    con.mute = True  # the user's mute, as the demo's after nla.bake
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return str(path)


def save_far(path):
    """One chain whose target is out of reach on FAR_FRAMES."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, FRAMES
    obj = chain_rig(3, name="Far")
    target = add_empty("FarTarget")
    key_location(target, [(f, (0.0, 6.0, 1.0) if f in FAR_FRAMES else (0.5, 0.4 + 0.05 * f, 1.8))
                          for f in range(1, FRAMES + 1)])
    add_ik(obj, "b02", target, 3)
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return str(path)


def run_cli(args, cwd):
    proc = cli_runner.run(args, cwd, TIMEOUT)
    lines = [l for l in proc.stdout.splitlines() if l.strip()]
    return proc.returncode, json.loads(lines[-1]), proc.stderr


def test_an_armature_without_ik_goal_is_skipped_and_the_file_saved(tmp_path, clean_scene, marey_addon):
    src = save_demo_like(tmp_path / "demo.blend")
    code, summary, err = run_cli(["bake", "--restarts", "2", "--time-cap", "0.5", src], cwd=str(tmp_path))
    assert code == 0, (summary, err)
    [f] = summary["files"]
    assert f["status"] == "ok" and f["output"] == str(tmp_path / "demo.marey.blend")
    assert [a["armature"] for a in f["armatures"]] == ["Marey"]
    assert f["armatures"][0]["restarts"] == 2 and f["armatures"][0]["time_cap"] == 0.5
    [skip] = f["skipped"]
    assert skip["armature"] == "Blender" and "muted" in skip["reason"]
    assert summary["skipped_armatures"] == 1 and summary["not_converged_frames"] == 0
    assert "Blender: skipped" in err and "Marey: converged 8/8" in err
    bpy.ops.wm.open_mainfile(filepath=f["output"], load_ui=False)
    fc = find_fcurve(bpy.data.objects["Marey"], 'pose.bones["b00"].rotation_quaternion', 0)
    assert fc is not None and len(fc.keyframe_points) == FRAMES


def test_a_file_whose_armatures_all_lack_goals_fails_and_says_why(tmp_path, clean_scene, marey_addon):
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    _, _, con = _chain("Only", 0.0)
    con.mute = True
    path = str(tmp_path / "muted.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
    code, summary, err = run_cli(["bake", path], cwd=str(tmp_path))
    assert code == 1, (summary, err)
    error = summary["files"][0]["error"]
    assert "no armature with IK constraints" in error and "skipped Only" in error and "muted" in error


def test_the_summary_names_the_frames_that_did_not_converge(tmp_path, clean_scene, marey_addon):
    far = save_far(tmp_path / "far.blend")
    for command in ("bake", "compare"):
        code, summary, err = run_cli([command, far], cwd=str(tmp_path))
        assert code == 0, (command, summary, err)  # not converging is said, not a failure
        [f] = summary["files"]
        details = f["armatures"][0]
        s = details.get("summary", details)
        failed = s.get("marey", s)["failed_frames"]
        assert failed == list(FAR_FRAMES), command
        assert summary["not_converged_frames"] == len(FAR_FRAMES), command
        assert "Far: converged 6/8 frame(s); not converged: 3, 7" in err, (command, err)
