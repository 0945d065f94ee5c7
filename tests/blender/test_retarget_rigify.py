# SPDX-License-Identifier: GPL-3.0-or-later
"""Rigify's IK -> FK and FK -> IK conversion of an existing animation (issue #10 item 3).

Oracle: Blender's own evaluation of the generated rig's deform bones (frame_set, pose bone heads
and tails) before and after the conversion, with the limbs switched by the rig's own IK_FK
drivers, and Blender's IK constraint solving the IK chains after FK -> IK.

The IK animation is the retarget of a shared clip in IK mode (hand_ik / foot_ik and poles keyed,
IK_Stretch on as Rigify generates it: jumping jacks keep the limbs straight, so Blender's IK
stretches them and the FK side must take that stretch as its controls' scale).
"""
import json
import math
import os

import bpy
import pytest

import rigs

# The bound: exact as Blender evaluates the deform bones, within 1e-5 of the limb (leg)
# length (float32 curves and Blender's float32 pose evaluation carry ~1e-7 relative).
EXACT_TOL = 1e-5
FRAMES = (1, 40)
# The bend plane as placed by the pole: Blender's pole is exact (float32 rounding of the pole's
# position at a leg length's distance, ~1e-7 rad).
PLANE_TOL_RAD = 1e-5
# Deform bones after FK -> IK vs Blender's IK's own miss (see the test).
IK_MISS_FACTOR = 3.0
CHECK = range(2, 40, 3)


def _generated():
    import rigify_rigs
    ok, why = rigify_rigs.rigify_available()
    if not ok:
        pytest.skip(why)
    return rigify_rigs.generated_rig("human")


def _deform_sample(scene, obj):
    deform = [pb.name for pb in obj.pose.bones if pb.name.startswith("DEF-")]
    out = {}
    for f in CHECK:
        scene.frame_set(f)
        out[f] = {n: (obj.pose.bones[n].head.copy(), obj.pose.bones[n].tail.copy()) for n in deform}
    return out


def _worst(a, b):
    return max((a[f][n][k] - b[f][n][k]).length for f in a for n in a[f] for k in (0, 1))


def _remove_curves(m, obj, words):
    for fc in list(m.anim.fcurves(obj)):
        if any('["%s"]' % w in fc.data_path for w in words):
            m.anim.channels(obj).remove(fc)


def _ik_animation(m, scene, obj, bvh_dir):
    src = m.retarget.load_clip(os.path.join(bvh_dir, "cmu31_jumping_jacks.bvh"), axis_up="AUTO")
    m.retarget.retarget_clip(obj, m.retarget._slice_frames(src, FRAMES[0] - 1, FRAMES[1] - 1), mode="IK",
                             log=lambda *a: None)
    leg = json.loads(scene[m.retarget.RESULT_PROP])["quality"]["target_leg"]
    # an IK-only animation: the FK controls' keys (the FK transfer's) removed
    _remove_curves(m, obj, [b + "_fk" + s for b in ("upper_arm", "forearm", "hand", "thigh", "shin", "foot", "toe")
                            for s in (".L", ".R")])
    return leg


def _stretched(scene, obj):
    """The largest IK stretch Blender applies (scale of the ORG limb bones), over CHECK."""
    worst = 0.0
    for f in CHECK:
        scene.frame_set(f)
        for n in ("ORG-upper_arm.L", "ORG-forearm.L", "ORG-thigh.L", "ORG-shin.L"):
            worst = max(worst, abs(obj.pose.bones[n].matrix.to_scale()[1] - 1.0))
    return worst


def test_rigify_ik_to_fk_is_exact(clean_scene, marey_addon, bvh_dir):
    """IK animation -> FK keys: the deform bones, switched to FK, where Blender put them with IK,
    stretch included."""
    scene = clean_scene
    m = rigs.marey_modules(marey_addon)
    obj = _generated()
    leg = _ik_animation(m, scene, obj, bvh_dir)
    stretch = _stretched(scene, obj)
    before = _deform_sample(scene, obj)
    scene.frame_set(20)
    pb = obj.pose.bones
    assert (pb["forearm_fk.L"].tail - pb["ORG-forearm.L"].tail).length > 0.05 * leg  # FK not there yet
    summary = m.retarget_rigify.rigify_convert(obj, "IK_TO_FK", *FRAMES, log=lambda *a: None)
    assert set(summary["limbs"]) == {"arm.L", "arm.R", "leg.L", "leg.R"}
    for limb in ("upper_arm_parent.L", "upper_arm_parent.R", "thigh_parent.L", "thigh_parent.R"):
        assert obj.pose.bones[limb]["IK_FK"] == 1.0
    after = _deform_sample(scene, obj)
    worst = _worst(before, after)
    print("RIGIFY IK->FK: IK stretch up to %.2e; deform bones moved by at most %.2e of the leg"
          % (stretch, worst / leg))
    assert stretch > 1e-3  # the case that needs the FK controls' scale is in the test
    assert worst < EXACT_TOL * leg
    # the rest of the action is kept: the IK controls' curves are still there
    assert any('["hand_ik.L"]' in fc.data_path for fc in m.anim.fcurves(obj))


def test_rigify_fk_to_ik_is_exact(clean_scene, marey_addon, bvh_dir):
    """FK animation -> IK keys (hand_ik / foot_ik, IK chain roots, toes, poles in the bend plane):
    the deform bones with Blender's IK solving the chains where they were on FK."""
    scene = clean_scene
    m = rigs.marey_modules(marey_addon)
    obj = _generated()
    leg = _ik_animation(m, scene, obj, bvh_dir)
    m.retarget_rigify.rigify_convert(obj, "IK_TO_FK", *FRAMES, log=lambda *a: None)
    fk = _deform_sample(scene, obj)  # the FK animation, as Blender evaluates it
    fk_goals = {}
    for f in CHECK:
        scene.frame_set(f)
        fk_goals[f] = {n: (pb.head.copy(), pb.tail.copy(), pb.matrix.col[0].xyz.normalized())
                       for n, pb in obj.pose.bones.items() if n.startswith("ORG-")}
    # an FK-only animation: every IK control's keys removed, the IK controls moved off
    ik_controls = [b + s for b in ("hand_ik", "foot_ik", "upper_arm_ik", "thigh_ik", "toe_ik",
                                   "upper_arm_ik_target", "thigh_ik_target") for s in (".L", ".R")]
    _remove_curves(m, obj, ik_controls)
    for name in ik_controls:
        obj.pose.bones[name].location = (0.1, 0.0, 0.0)
    summary = m.retarget_rigify.rigify_convert(obj, "FK_TO_IK", *FRAMES, log=lambda *a: None)
    for limb in ("upper_arm_parent.L", "upper_arm_parent.R", "thigh_parent.L", "thigh_parent.R"):
        assert obj.pose.bones[limb]["IK_FK"] == 0.0
        assert obj.pose.bones[limb]["pole_vector"] == 1
    assert {"hand_ik.L", "foot_ik.R", "thigh_ik_target.L"} <= set(summary["written_bones"])
    ik = _deform_sample(scene, obj)
    worst = _worst(fk, ik)
    # What the conversion places, exactly: the IK goals (the bones the ORG hands / feet copy) on
    # the FK hands / feet, the IK chains' bend planes (the ORG root bone's X axis, the hinge) the
    # FK ones. What Blender's IK then does with them: its solver stops short of its goal (the IK
    # chain's tip vs the goal, measured in the same evaluation, also on the original IK
    # animation), so the deform bones can only be as close as that miss lets them.
    goal_off = plane_turn = miss = 0.0
    pb = obj.pose.bones
    for f in CHECK:
        scene.frame_set(f)
        for s in (".L", ".R"):
            for chain, goal, org, root in (("MCH-forearm_ik", "MCH-upper_arm_ik_target", "ORG-hand", "ORG-upper_arm"),
                                           ("MCH-shin_ik", "MCH-thigh_ik_target", "ORG-foot", "ORG-thigh")):
                goal_off = max(goal_off, (pb[goal + s].head - fk_goals[f][org + s][0]).length,
                               (pb[goal + s].tail - fk_goals[f][org + s][1]).length)
                plane_turn = max(plane_turn, pb[root + s].matrix.col[0].xyz.angle(fk_goals[f][root + s][2], 0.0))
                miss = max(miss, (pb[chain + s].tail - pb[goal + s].head).length)
    print("RIGIFY FK->IK: IK goals off the FK hands/feet by at most %.2e of the leg, bend planes turned "
          "by %.2e rad; deform bones moved by at most %.2e of the leg, Blender's IK missing its goals by "
          "up to %.2e of the leg" % (goal_off / leg, plane_turn, worst / leg, miss / leg))
    assert goal_off < EXACT_TOL * leg
    assert plane_turn < PLANE_TOL_RAD
    # A two-bone chain whose tip stops short of its goal by d turns each bone by at most ~d / its
    # length and changes its stretch by ~d: points along the limb move by at most a few d.
    assert worst < EXACT_TOL * leg + IK_MISS_FACTOR * miss


def test_rigify_convert_operator_and_bad_input(clean_scene, marey_addon, bvh_dir):
    """The operator converts the range and limbs it is given; a rig without Rigify limbs and an
    empty range are reports, not tracebacks."""
    scene = clean_scene
    m = rigs.marey_modules(marey_addon)
    obj = _generated()
    _ik_animation(m, scene, obj, bvh_dir)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.marey.rigify_convert(direction='IK_TO_FK', frame_start=5, frame_end=14,
                                        limbs="arm.L") == {'FINISHED'}
    fcs = [fc for fc in m.anim.fcurves(obj) if '["forearm_fk.L"]' in fc.data_path]
    assert fcs and all(len(fc.keyframe_points) == 10 for fc in fcs)
    assert not any('["forearm_fk.R"]' in fc.data_path for fc in m.anim.fcurves(obj))
    assert obj.pose.bones["upper_arm_parent.L"]["IK_FK"] == 1.0
    assert obj.pose.bones["upper_arm_parent.R"]["IK_FK"] == 0.0
    # back to IK without a pole: the pole control gets no keys, pole_vector off
    _remove_curves(m, obj, ["upper_arm_ik_target.L"])
    assert bpy.ops.marey.rigify_convert(direction='FK_TO_IK', frame_start=5, frame_end=14,
                                        limbs="arm.L", use_pole=False) == {'FINISHED'}
    assert obj.pose.bones["upper_arm_parent.L"]["IK_FK"] == 0.0
    assert obj.pose.bones["upper_arm_parent.L"]["pole_vector"] == 0
    assert not any('["upper_arm_ik_target.L"]' in fc.data_path for fc in m.anim.fcurves(obj))
    assert any('["hand_ik.L"]' in fc.data_path for fc in m.anim.fcurves(obj))
    with pytest.raises(RuntimeError, match="empty"):
        bpy.ops.marey.rigify_convert(direction='FK_TO_IK', frame_start=9, frame_end=3)
    with pytest.raises(RuntimeError, match="no Rigify limb"):
        bpy.ops.marey.rigify_convert(direction='FK_TO_IK', frame_start=1, frame_end=3, limbs="tail.L")
    bpy.ops.object.armature_add()
    with pytest.raises(RuntimeError, match="not a generated Rigify rig"):
        bpy.ops.marey.rigify_convert(direction='IK_TO_FK', frame_start=1, frame_end=3)


def test_rigify_convert_cli(clean_scene, marey_addon, bvh_dir, tmp_path):
    """cli.py rigify-convert: the file's rig converted and saved beside it as NAME.marey.blend (the
    input untouched), its deform bones as before; a file without a Rigify rig fails alone."""
    import cli_runner
    scene = clean_scene
    m = rigs.marey_modules(marey_addon)
    obj = _generated()
    leg = _ik_animation(m, scene, obj, bvh_dir)
    scene.frame_start, scene.frame_end = FRAMES
    before = _deform_sample(scene, obj)
    path = str(tmp_path / "anim.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
    data = open(path, "rb").read()
    bpy.ops.wm.read_homefile(use_empty=True)
    empty = str(tmp_path / "empty.blend")
    bpy.ops.wm.save_as_mainfile(filepath=empty, copy=True)
    proc = cli_runner.run(["rigify-convert", "--direction", "ik_to_fk", path, empty], cwd=str(tmp_path), timeout=600)
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert proc.returncode == 1 and summary["failed"] == 1, proc.stderr[-2000:]
    by = {os.path.basename(e["input"]): e for e in summary["files"]}
    assert "no generated Rigify rig" in by["empty.blend"]["error"]
    assert by["anim.blend"]["status"] == "ok" and by["anim.blend"]["output"].endswith("anim.marey.blend")
    assert open(path, "rb").read() == data
    bpy.ops.wm.open_mainfile(filepath=by["anim.blend"]["output"])
    scene = bpy.context.scene
    obj = next(o for o in bpy.data.objects if o.type == "ARMATURE" and "thigh_parent.L" in o.pose.bones)
    assert obj.pose.bones["thigh_parent.L"]["IK_FK"] == 1.0
    assert _worst(before, _deform_sample(scene, obj)) < EXACT_TOL * leg
