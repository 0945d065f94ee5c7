# SPDX-License-Identifier: GPL-3.0-or-later
"""marey.rebake_rotation as an operator: what it owns, what it leaves, how it fails, undo.

Oracles: Blender's evaluation of the pose (frame_set, pose_bone.matrix_basis) and its stored
keys; mathutils for conversions.
"""
import importlib
import json
import math

import bpy
import pytest
from mathutils import Quaternion
from fcurve_snapshot import snapshot
from quat_oracle import qangle, slerp_deviation
from rigs import marey_modules, one_bone_rig
from tolerances import SLERP_F32_SLACK

# See test_curves_write.F32_ANGLE (float32 keys and pose math) plus stored angles up to ~5 rad here.
F32_ANGLE = 4e-6


@pytest.fixture
def mods(marey_addon):
    addon = marey_modules(marey_addon)
    return addon, importlib.import_module(marey_addon.__name__ + ".rebake")


def make_rig(scene, modes=("XYZ", "ZXY", "AXIS_ANGLE", "QUATERNION")):
    """A chain of bones, one per rotation mode, each keyed every 5 frames on 0..40, plus location,
    scale and an object custom property."""
    arm = bpy.data.armatures.new("Rig")
    obj = bpy.data.objects.new("Rig", arm)
    scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    bpy.ops.object.mode_set(mode="EDIT")
    parent = None
    for i, m in enumerate(modes):
        eb = arm.edit_bones.new("b%d" % i)
        eb.head = (0.0, 0.0, float(i))
        eb.tail = (0.0, 0.2, float(i + 1))
        eb.parent = parent
        parent = eb
    bpy.ops.object.mode_set(mode="POSE")
    obj["p"] = 0.0
    for i, m in enumerate(modes):
        pb = obj.pose.bones["b%d" % i]
        pb.rotation_mode = m
        for f in range(0, 41, 5):
            q = Quaternion((0.3, 1.0, 0.2 * i), 0.35 * f / 5 + i) @ Quaternion((1, 0, 0), 0.5)
            if m == "QUATERNION":
                pb.rotation_quaternion = q if f % 10 else -q  # sign flips in the source
                pb.keyframe_insert("rotation_quaternion", frame=f)
            elif m == "AXIS_ANGLE":
                axis, ang = q.to_axis_angle()
                pb.rotation_axis_angle = (ang, *axis)
                pb.keyframe_insert("rotation_axis_angle", frame=f)
            else:
                pb.rotation_euler = q.to_euler(m)  # no compat: 2pi jumps in the source
                pb.keyframe_insert("rotation_euler", frame=f)
            pb.location = (0.1 * f, 0.0, -0.05 * f)
            pb.keyframe_insert("location", frame=f)
            pb.scale = (1.0, 1.0 + 0.01 * f, 1.0)
            pb.keyframe_insert("scale", frame=f)
        obj["p"] = 1.0 * i
        obj.keyframe_insert('["p"]', frame=3 * i)
    return obj


def pose_quats(obj, frames):
    out = {}
    for f in frames:
        bpy.context.scene.frame_set(f)
        out[f] = {pb.name: pb.matrix_basis.to_quaternion() for pb in obj.pose.bones}
    return out


KEY_FRAMES = list(range(0, 41, 5))


def select_all(anim, obj):
    for pb in obj.pose.bones:
        anim.select_bone(pb, True)


@pytest.mark.parametrize("target", ["QUATERNION", "XYZ", "YZX"])
@pytest.mark.parametrize("resample", ["KEYS", "FRAMES"])
def test_every_source_mode_converts_and_keeps_key_rotations(clean_scene, mods, target, resample):
    addon, rebake = mods
    obj = make_rig(clean_scene)
    select_all(addon.anim, obj)
    want = pose_quats(obj, KEY_FRAMES)
    before = snapshot(addon.anim.fcurves(obj))
    assert bpy.ops.marey.rebake_rotation(target_mode=target, resample=resample) == {"FINISHED"}
    assert {pb.rotation_mode for pb in obj.pose.bones} == {target}
    got = pose_quats(obj, KEY_FRAMES)
    for f in KEY_FRAMES:
        for name, q in want[f].items():
            assert qangle(got[f][name], q) < F32_ANGLE, (f, name)
    after = snapshot(addon.anim.fcurves(obj))
    prop = "rotation_quaternion" if target == "QUATERNION" else "rotation_euler"
    for key, entry in before.items():
        if key[0].endswith("." + prop) and any(key[0] == addon.fcurves.bone_path(pb.name, prop) for pb in obj.pose.bones
                                              if pb.rotation_mode == target):
            continue  # a target curve: rewritten (the Euler bones' own curves when target is their order)
        assert after[key] == entry, key
    for pb in obj.pose.bones:
        n = len(addon.anim.channels(obj).find(addon.fcurves.bone_path(pb.name, prop), 0).keyframe_points)
        assert n == (len(KEY_FRAMES) if resample == "KEYS" else 41), pb.name
    results = json.loads(bpy.context.scene[rebake.RESULT_PROP])["bones"]
    assert results and all(r["source_keys"] == len(KEY_FRAMES) for r in results)


def test_quaternion_target_is_sign_continuous(clean_scene, mods):
    addon, _ = mods
    obj = make_rig(clean_scene)
    select_all(addon.anim, obj)
    assert bpy.ops.marey.rebake_rotation(target_mode="QUATERNION", resample="FRAMES") == {"FINISHED"}
    for pb in obj.pose.bones:
        fcs = [addon.anim.channels(obj).find(addon.fcurves.bone_path(pb.name, "rotation_quaternion"), i) for i in range(4)]
        keys = [[fc.keyframe_points[k].co[1] for fc in fcs] for k in range(len(fcs[0].keyframe_points))]
        for a, b in zip(keys, keys[1:]):
            assert sum(x * y for x, y in zip(a, b)) > 0.0, pb.name


def test_selected_bones_only_by_default(clean_scene, mods):
    addon, _ = mods
    obj = make_rig(clean_scene)
    for pb in obj.pose.bones:
        addon.anim.select_bone(pb, pb.name == "b1")
    before = snapshot(addon.anim.fcurves(obj))
    assert bpy.ops.marey.rebake_rotation(target_mode="QUATERNION") == {"FINISHED"}
    assert [pb.rotation_mode for pb in obj.pose.bones] == ["XYZ", "QUATERNION", "AXIS_ANGLE", "QUATERNION"]
    after = snapshot(addon.anim.fcurves(obj))
    new = set(after) - set(before)
    assert new == {(addon.fcurves.bone_path("b1", "rotation_quaternion"), i) for i in range(4)}
    for key, entry in before.items():
        assert after[key] == entry


def test_all_animated_and_bone_names(clean_scene, mods):
    addon, _ = mods
    obj = make_rig(clean_scene)
    for pb in obj.pose.bones:
        addon.anim.select_bone(pb, False)
    assert bpy.ops.marey.rebake_rotation(bones="ANIMATED", target_mode="ZYX") == {"FINISHED"}
    assert {pb.rotation_mode for pb in obj.pose.bones} == {"ZYX"}
    assert bpy.ops.marey.rebake_rotation(bone_names="b0, b2", target_mode="QUATERNION") == {"FINISHED"}
    assert [pb.rotation_mode for pb in obj.pose.bones] == ["QUATERNION", "ZYX", "QUATERNION", "ZYX"]


def test_partial_range_of_the_same_curves_keeps_keys_outside(clean_scene, mods):
    addon, _ = mods
    obj = make_rig(clean_scene, modes=("XYZ",))
    before = snapshot(addon.anim.fcurves(obj))
    want = pose_quats(obj, KEY_FRAMES)
    assert bpy.ops.marey.rebake_rotation(bone_names="b0", target_mode="XYZ", use_key_range=False,
                                         frame_start=10, frame_end=30, resample="FRAMES") == {"FINISHED"}
    after = snapshot(addon.anim.fcurves(obj))
    path = addon.fcurves.bone_path("b0", "rotation_euler")
    for key, entry in before.items():
        if key[0] == path:
            out_old = [k for k in entry["keys"] if not 10 <= k["co"][0] <= 30]
            out_new = [k for k in after[key]["keys"] if not 10 <= k["co"][0] <= 30]
            assert out_new == out_old
            assert [k["co"][0] for k in after[key]["keys"] if 10 <= k["co"][0] <= 30] == \
                [float(f) for f in range(10, 31)]
        else:
            assert after[key] == entry
    got = pose_quats(obj, KEY_FRAMES)
    for f in KEY_FRAMES:
        assert qangle(got[f]["b0"], want[f]["b0"]) < F32_ANGLE, f


def cancelled(call):
    """Run an operator expected to report an error: from Python, Blender raises the ERROR report
    as RuntimeError; returns its message."""
    with pytest.raises(RuntimeError) as exc:
        call()
    return str(exc.value)


def test_errors_cancel_and_change_nothing(clean_scene, mods):
    addon, _ = mods
    obj = make_rig(clean_scene)
    before = snapshot(addon.anim.fcurves(obj))
    modes = [pb.rotation_mode for pb in obj.pose.bones]
    msgs = [
        cancelled(lambda: bpy.ops.marey.rebake_rotation(bone_names="b0, nope")),
        # a mode change on part of the key range would change the motion outside it
        cancelled(lambda: bpy.ops.marey.rebake_rotation(bone_names="b1, b0", target_mode="QUATERNION",
                                                        use_key_range=False, frame_start=10, frame_end=20)),
        cancelled(lambda: bpy.ops.marey.rebake_rotation(bone_names="b0", use_key_range=False,
                                                        frame_start=50, frame_end=60)),
        cancelled(lambda: bpy.ops.marey.rebake_rotation(armature="nothing")),
    ]
    for pb in obj.pose.bones:
        addon.anim.select_bone(pb, False)
    msgs.append(cancelled(lambda: bpy.ops.marey.rebake_rotation()))  # nothing selected
    for m in msgs:
        assert "rebake_rotation" in m, m
    assert "nope" in msgs[0] and "outside" in msgs[1]
    assert snapshot(addon.anim.fcurves(obj)) == before
    assert [pb.rotation_mode for pb in obj.pose.bones] == modes


def test_poll_explains_itself(clean_scene, mods):
    assert not bpy.ops.marey.rebake_rotation.poll()  # empty scene
    mesh = bpy.data.objects.new("M", bpy.data.meshes.new("M"))
    clean_scene.collection.objects.link(mesh)
    bpy.context.view_layer.objects.active = mesh
    assert not bpy.ops.marey.rebake_rotation.poll()
    arm = bpy.data.objects.new("A", bpy.data.armatures.new("A"))
    clean_scene.collection.objects.link(arm)
    bpy.context.view_layer.objects.active = arm
    assert not bpy.ops.marey.rebake_rotation.poll()  # no action
    with pytest.raises(RuntimeError, match="poll"):
        bpy.ops.marey.rebake_rotation()


def test_undo_restores_the_action(clean_scene, mods):
    addon, _ = mods
    obj = make_rig(clean_scene)
    select_all(addon.anim, obj)
    bpy.ops.object.mode_set(mode="OBJECT")
    before = snapshot(addon.anim.fcurves(obj))
    modes = [pb.rotation_mode for pb in obj.pose.bones]
    bpy.ops.ed.undo_push(message="before rebake")
    # undo=True: called from Python, an operator pushes its undo step only when asked (as the UI
    # does), and then only if it has the UNDO flag: this is what pins the flag.
    assert bpy.ops.marey.rebake_rotation("EXEC_DEFAULT", True, bones="ANIMATED", target_mode="QUATERNION",
                                         resample="FRAMES") == {"FINISHED"}
    assert snapshot(addon.anim.fcurves(bpy.data.objects["Rig"])) != before
    bpy.ops.ed.undo()
    obj = bpy.data.objects["Rig"]  # undo reloads the data: old Python references are stale
    assert snapshot(addon.anim.fcurves(obj)) == before
    assert [pb.rotation_mode for pb in obj.pose.bones] == modes


def test_slerp_tolerance_is_reported_and_validated(clean_scene, mods):
    addon, _ = mods
    _, rebake = mods
    obj = make_rig(clean_scene, modes=("QUATERNION",))
    with pytest.raises(rebake.RebakeError, match=r"^rebake_rotation\(\): resample 'SLERP' writes LINEAR"):
        rebake.rebake_bones(obj, ["b0"], "QUATERNION", "SLERP", interpolation="BEZIER")
    with pytest.raises(rebake.RebakeError, match=r"^rebake_rotation\(\): tolerance"):
        rebake.rebake_bones(obj, ["b0"], "QUATERNION", "SLERP", tolerance=float("nan"))
    with pytest.raises(rebake.RebakeError, match=r"^rebake_rotation\(\): unknown target"):
        rebake.rebake_bones(obj, ["b0"], "ZYZ")
    # Key steps of 0.35 rad: nlerp strays ~0.01 degree from slerp, so 0.003 degree needs new keys.
    tol = math.radians(0.003)
    source = pose_quats(obj, KEY_FRAMES)  # the source rotation at each key, before the rebake
    res = rebake.rebake_bones(obj, ["b0"], "QUATERNION", "SLERP", tolerance=tol)
    assert res[0]["max_error"] <= tol and res[0]["unmet"] == 0
    assert res[0]["keys"] > len(KEY_FRAMES)
    # Not only the rebake's own report: what Blender plays, against mathutils' slerp of the
    # source keys, measured densely between the rebake's own samples.
    quat_curves = [addon.anim.channels(obj).find('pose.bones["b0"].rotation_quaternion', i) for i in range(4)]
    dev = slerp_deviation(quat_curves, KEY_FRAMES, [source[f]["b0"] for f in KEY_FRAMES])
    assert dev <= tol + SLERP_F32_SLACK, (math.degrees(dev), res[0])


def test_modifiers_on_target_curves_are_refused_source_modifiers_baked_in(clean_scene, mods):
    addon, _ = mods
    obj = make_rig(clean_scene, modes=("XYZ",))
    fc = addon.anim.channels(obj).find(addon.fcurves.bone_path("b0", "rotation_euler"), 2)
    mod = fc.modifiers.new("GENERATOR")  # z' = 0.2 + z: visible, deterministic
    mod.coefficients = (0.2, 1.0)
    before = snapshot(addon.anim.fcurves(obj))
    msg = cancelled(lambda: bpy.ops.marey.rebake_rotation(bone_names="b0", target_mode="XYZ"))
    assert "modifiers" in msg and "GENERATOR" in msg
    assert snapshot(addon.anim.fcurves(obj)) == before
    # Into other curves (quaternion) the modifier's effect is baked in: Blender shows the same.
    want = pose_quats(obj, KEY_FRAMES)
    assert bpy.ops.marey.rebake_rotation(bone_names="b0", target_mode="QUATERNION") == {"FINISHED"}
    got = pose_quats(obj, KEY_FRAMES)
    for f in KEY_FRAMES:
        assert qangle(got[f]["b0"], want[f]["b0"]) < F32_ANGLE, f


ALL_MODES = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX", "AXIS_ANGLE", "QUATERNION")


@pytest.mark.parametrize("target", ["QUATERNION", "XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"])
def test_every_euler_order_as_source_and_as_target(clean_scene, mods, target):
    obj = make_rig(clean_scene, modes=ALL_MODES)  # one bone per source mode
    frames = list(range(0, 41))
    source = pose_quats(obj, frames)
    # FRAMES: a key at every frame holding what Blender showed there (the source's own
    # interpolation included, spins and all).
    assert bpy.ops.marey.rebake_rotation(bones="ANIMATED", target_mode=target, resample="FRAMES") == {"FINISHED"}
    assert [pb.rotation_mode for pb in obj.pose.bones] == [target] * len(ALL_MODES)
    got = pose_quats(obj, frames)
    for f in frames:
        for name, q in source[f].items():
            assert qangle(got[f][name], q) < F32_ANGLE, (target, f, name)


@pytest.mark.parametrize("target", ["QUATERNION", "XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"])
def test_keys_rebake_of_every_source_mode_has_no_flips_between_keys(clean_scene, mods, target):
    obj = make_rig(clean_scene, modes=ALL_MODES)
    want = pose_quats(obj, KEY_FRAMES)
    # The sources' Euler keys come from plain to_euler (2pi jumps): Blender spins between them.
    frames = list(range(0, 41))
    path = pose_quats(obj, frames)
    assert max(qangle(path[f][n], path[f + 1][n]) for f in frames[:-1] for n in want[0]) > 0.5
    assert bpy.ops.marey.rebake_rotation(bones="ANIMATED", target_mode=target, resample="KEYS") == {"FINISHED"}
    got = pose_quats(obj, KEY_FRAMES)
    for f in KEY_FRAMES:
        for name, q in want[f].items():
            assert qangle(got[f][name], q) < F32_ANGLE, (target, f, name)
    # Between keys the rebaked bones move steadily: key rotations are 0.35 rad apart (5 frames),
    # so a frame step above 0.2 rad (nearly 3x the mean 0.07) is a spin or flip (those are ~pi).
    path = pose_quats(obj, frames)
    for name in want[0]:
        worst = max(qangle(path[f][name], path[f + 1][name]) for f in frames[:-1])
        assert worst < 0.2, (target, name, worst)


def test_a_nan_in_a_source_curve_cancels_before_anything_is_written(clean_scene, mods):
    addon, _ = mods
    obj = make_rig(clean_scene, modes=("XYZ", "ZXY"))
    fc = addon.anim.channels(obj).find(addon.fcurves.bone_path("b1", "rotation_euler"), 1)
    fc.keyframe_points[3].co = (fc.keyframe_points[3].co[0], float("nan"))
    before = {k: v for k, v in snapshot(addon.anim.fcurves(obj)).items() if k != (fc.data_path, 1)}
    # b0 comes first and is fine: the old code wrote it before finding b1's NaN.
    msg = cancelled(lambda: bpy.ops.marey.rebake_rotation(bone_names="b0, b1", target_mode="QUATERNION"))
    assert "NaN" in msg and "b1" in msg and "Traceback" not in msg, msg
    after = {k: v for k, v in snapshot(addon.anim.fcurves(obj)).items() if k != (fc.data_path, 1)}
    assert after == before
    assert [pb.rotation_mode for pb in obj.pose.bones] == ["XYZ", "ZXY"]


@pytest.mark.parametrize("target", ["QUATERNION", "XYZ", "ZXY"])
def test_a_zero_quaternion_key_rebakes_to_the_pose_blender_shows(clean_scene, mods, target):
    """Blender reads a (0, 0, 0, 0) quaternion key as (0, 1, 0, 0), a half turn about X
    (normalize_qt), not as the identity; the rebake must write that pose."""
    addon, rebake = mods
    obj = one_bone_rig("Rig", "b0", mode="POSE")
    pb = obj.pose.bones["b0"]
    pb.rotation_mode = "QUATERNION"
    for f, q in ((0, (1.0, 0.0, 0.0, 0.0)), (10, (0.0, 0.0, 0.0, 0.0)), (20, (0.8, 0.0, 0.6, 0.0))):
        pb.rotation_quaternion = q
        pb.keyframe_insert("rotation_quaternion", frame=f)
    frames = [0, 10, 20]
    shown = pose_quats(obj, frames)
    # Blender's own evaluation, the oracle: the zero key is the half turn about X.
    assert qangle(shown[10]["b0"], (0.0, 1.0, 0.0, 0.0)) < 1e-6
    rebake.rebake_bones(obj, ["b0"], target, "KEYS")
    after = pose_quats(obj, frames)
    for f in frames:
        assert qangle(after[f]["b0"], shown[f]["b0"]) < 1e-5, f
