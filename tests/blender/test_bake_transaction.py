# SPDX-License-Identifier: GPL-3.0-or-later
"""A bake or rebake whose write fails half way leaves nothing changed.

A CANCELLED operator pushes no undo step, so the write must put back by itself whatever it had
written when it failed (transaction.Transaction). The failure is injected inside fcurves' per-curve
write (_replace_one), after it has cleared the curve it was writing, in the third bone: two
bones are then fully written and a third half. The rigs carry user curves inside and outside the
range with non-default handle types, interpolation, easing and selection, other channels, an
Euler bone that the write would switch to quaternions, and constraints whose mute flags a bake
changes."""
import math

import bpy
import pytest
from mathutils import Quaternion

from fcurve_snapshot import snapshot
from rigs import marey_modules, add_empty, add_ik, chain_rig, key_location
from test_rebake_operator import make_rig

# Everything of a key compared, beyond fcurve_snapshot's attributes: its selection.
SELECT_ATTRS = ("select_control_point", "select_left_handle", "select_right_handle")


def _everything(obj):
    """Every F-curve animating the object (all key attributes and selection, settings,
    modifiers, group), every bone's rotation mode and values, every constraint's mute flag, the
    object's custom properties, the action (and slot) assignment and the actions that exist. The scene is
    evaluated first, so animated properties hold their animated values (an operator's depsgraph
    update writes those into the bones)."""
    m = marey_modules(_everything.addon)
    scene = bpy.context.scene
    scene.frame_set(scene.frame_current)
    ch = m.anim.channels(obj)
    action = m.anim.action_of(obj)
    snap = snapshot(m.anim.fcurves(obj))
    if ch is not None:
        for fc in ch.fcurves:
            snap[(fc.data_path, fc.array_index)]["select"] = [
                tuple(getattr(k, a) for a in SELECT_ATTRS) for k in fc.keyframe_points]
        snap["groups"] = sorted(ch.group_names())
        snap["slot"] = ch.slot.identifier if ch.slot is not None else None  # None before 4.4
    snap["action"] = None if action is None else action.name
    snap["animation_data"] = obj.animation_data is not None
    snap["actions"] = sorted(a.name for a in bpy.data.actions)
    snap["props"] = {k: (obj[k].to_list() if hasattr(obj[k], "to_list") else obj[k]) for k in obj.keys()}
    for pb in obj.pose.bones:
        snap["bone " + pb.name] = (pb.rotation_mode, tuple(pb.rotation_quaternion),
                                   tuple(pb.rotation_euler), tuple(pb.rotation_axis_angle),
                                   tuple(c.mute for c in pb.constraints))
    return snap


@pytest.fixture(params=["copy", "per_key"])
def record(request, marey_addon, monkeypatch):
    """Both ways a Transaction records the keys' handle types: a copy of the action (small
    actions), or per key (COPY_RATIO 0 forces it)."""
    if request.param == "per_key":
        monkeypatch.setattr(marey_modules(marey_addon).transaction, "COPY_RATIO", 0)
    return request.param


def _fail_in_third_bone(monkeypatch, m, curves_per_bone):
    """Make fcurves._replace_one, on the second curve of the third bone written, clear that curve
    and raise; returns the call log (one entry per _replace_one call; the failing one also
    records how many actions exist then, the transaction's copy included)."""
    real = m.fcurves._replace_one
    calls = []
    fail_at = 2 * curves_per_bone + 1  # 0-based: bone 3's second curve

    def failing(fc, *args, **kwargs):
        calls.append(fc.data_path)
        if len(calls) - 1 == fail_at:
            _fail_in_third_bone.actions = len(bpy.data.actions)
            fc.keyframe_points.clear()  # half way through the curve's rewrite
            raise ZeroDivisionError("deliberate failure in the write")
        return real(fc, *args, **kwargs)

    monkeypatch.setattr(m.fcurves, "_replace_one", failing)
    return calls


def _user_curves(obj, bones, frames_in, frames_out):
    """Quaternion keys and location keys (another channel) on `bones`, inside and outside the
    range, with varied key settings."""
    for j, name in enumerate(bones):
        pb = obj.pose.bones[name]
        for f in frames_in + frames_out:
            pb.rotation_quaternion = Quaternion((0.2, 1.0, 0.3 * j), 0.1 * f + 0.2 * j)
            pb.keyframe_insert("rotation_quaternion", frame=f)
            pb.location = (0.01 * f, 0.02 * j, 0.0)
            pb.keyframe_insert("location", frame=f)
    for n, fc in enumerate(marey_modules(_everything.addon).anim.fcurves(obj)):
        for i, k in enumerate(fc.keyframe_points):
            r = (n + i) % 4
            k.handle_left_type = ("VECTOR", "FREE", "ALIGNED", "AUTO")[r]
            k.handle_right_type = ("FREE", "VECTOR", "AUTO", "ALIGNED")[r]
            k.interpolation = ("BEZIER", "CONSTANT", "BACK", "ELASTIC")[r]
            k.easing = ("EASE_IN", "AUTO", "EASE_OUT", "EASE_IN_OUT")[r]
            k.select_control_point = bool(i % 2)
            k.select_left_handle = bool(i % 3)
            k.handle_left = (k.co[0] - 0.3 - 0.01 * i, k.co[1] + 0.1 * r)


def _vary_keys(obj):
    """Every key of the object's action gets non-default handle types, interpolation and
    selection (what a restore must bring back besides frames and values)."""
    for n, fc in enumerate(marey_modules(_everything.addon).anim.fcurves(obj)):
        for i, k in enumerate(fc.keyframe_points):
            k.handle_left_type = ("FREE", "AUTO", "ALIGNED", "AUTO_CLAMPED")[(n + i) % 4]
            k.handle_right_type = ("VECTOR", "FREE", "ALIGNED", "AUTO_CLAMPED")[(n + i) % 4]
            k.interpolation = ("BEZIER", "CONSTANT", "SINE")[(n + i) % 3]
            k.select_control_point = bool((n + i) % 2)


def _rig(curves=True):
    obj = chain_rig(4)
    target = add_empty("Target")
    key_location(target, [(1, (0.8, 0.3, 3.0)), (10, (-0.6, 0.4, 2.7))])
    con = add_ik(obj, "b03", target, 4)
    bpy.context.view_layer.objects.active = obj
    # another constraint, live, whose mute flag must survive; an Euler bone written (and
    # switched to quaternions) before the failure
    obj.pose.bones["b02"].constraints.new("COPY_SCALE").mute = False
    obj.pose.bones["b01"].rotation_mode = "ZXY"
    obj.pose.bones["b01"].rotation_euler = (0.1, 0.2, 0.3)
    if curves:
        # b00 has no curves at all: its curves and their group are created by the write
        _user_curves(obj, ["b01", "b02", "b03"], [3, 5, 8], [-4, 0, 14, 20])
        obj["marey_muted_ik"] = ["unrelated"]
    return obj, con


@pytest.mark.parametrize("with_curves", [True, False])
def test_a_bake_that_fails_in_its_third_bone_puts_everything_back(clean_scene, marey_addon, monkeypatch,
                                                                   with_curves, record):
    m = marey_modules(marey_addon)
    _everything.addon = marey_addon
    obj, con = _rig(with_curves)
    before = _everything(obj)
    assert before["bone b01"][0] == "ZXY"
    assert with_curves == ("b00" not in before.get("groups", ["b00"]))
    calls = _fail_in_third_bone(monkeypatch, m, 4)
    with pytest.raises(RuntimeError, match="deliberate failure in the write"):
        bpy.ops.marey.bake_ik(frame_start=2, frame_end=10, keep_mode=False, mute_constraints=True)
    # the failure came where intended: two bones written, the third half way
    assert len(calls) == 10 and len(set(calls)) == 3
    # the action the write created (no curves before), or the transaction's copy
    extra = 0 if with_curves and record == "per_key" else 1
    assert _fail_in_third_bone.actions == len(before["actions"]) + extra
    after = _everything(obj)
    assert after == before
    assert not con.mute


def test_the_same_bake_without_the_failure_changes_what_the_failure_restored(clean_scene, marey_addon):
    """The control: the rig state compared above is one the bake does change (so the equality is
    not vacuous): curves inside the range, the Euler bone's mode, the IK's mute flag."""
    _everything.addon = marey_addon
    obj, con = _rig(True)
    before = _everything(obj)
    assert bpy.ops.marey.bake_ik(frame_start=2, frame_end=10, keep_mode=False,
                                 mute_constraints=True) == {'FINISHED'}
    after = _everything(obj)
    assert after["bone b01"][0] == "QUATERNION" and con.mute
    path = 'pose.bones["b01"].rotation_quaternion'
    assert after[(path, 0)]["keys"] != before[(path, 0)]["keys"]
    assert ('pose.bones["b00"].rotation_quaternion', 0) not in before
    assert ('pose.bones["b00"].rotation_quaternion', 0) in after and "b00" in after["groups"]


def test_a_rebake_that_fails_in_its_third_bone_puts_everything_back(clean_scene, marey_addon, monkeypatch,
                                                                     record):
    m = marey_modules(marey_addon)
    _everything.addon = marey_addon
    obj = make_rig(bpy.context.scene, modes=("XYZ", "ZXY", "AXIS_ANGLE", "YZX"))
    obj.pose.bones["b1"].constraints.new("COPY_SCALE").mute = True
    # Existing quaternion curves on b0 (unused in XYZ mode) that the rebake rewrites
    pb = obj.pose.bones["b0"]
    for f in (0, 20, 40, 60):
        pb.rotation_quaternion = Quaternion((1.0, 0.0, 0.0), 0.1 * f)
        pb.keyframe_insert("rotation_quaternion", frame=f)
    pb.rotation_mode = "XYZ"
    _vary_keys(obj)
    before = _everything(obj)
    calls = _fail_in_third_bone(monkeypatch, m, 4)
    with pytest.raises(RuntimeError, match="deliberate failure in the write"):
        bpy.ops.marey.rebake_rotation(bones="ANIMATED", target_mode="QUATERNION")
    assert len(calls) == 10 and len(set(calls)) == 3
    assert _everything(obj) == before


def test_a_rebake_to_euler_that_fails_puts_the_euler_curves_back(clean_scene, marey_addon, monkeypatch, record):
    m = marey_modules(marey_addon)
    _everything.addon = marey_addon
    obj = make_rig(bpy.context.scene, modes=("XYZ", "QUATERNION", "AXIS_ANGLE", "ZXY"))
    _vary_keys(obj)
    before = _everything(obj)
    calls = _fail_in_third_bone(monkeypatch, m, 3)
    with pytest.raises(RuntimeError, match="deliberate failure in the write"):
        bpy.ops.marey.rebake_rotation(bones="ANIMATED", target_mode="XYZ")
    assert len(calls) == 8
    assert _everything(obj) == before
    assert not math.isnan(before["bone b0"][2][0])


def test_a_bake_that_fails_after_muting_the_ik_puts_back_curves_mute_flags_and_the_record(
        clean_scene, marey_addon, monkeypatch, record):
    """The last step of the write fails: every bone written, the IK muted and recorded in the
    object's marey_muted_ik; all of it comes back."""
    m = marey_modules(marey_addon)
    _everything.addon = marey_addon
    obj, con = _rig(True)
    before = _everything(obj)
    real = m.operators._mute_goal_constraints
    muted = []

    def failing(obj_, goal_list):
        real(obj_, goal_list)
        muted.append((con.mute, list(obj_["marey_muted_ik"])))
        raise ZeroDivisionError("deliberate failure after muting")

    monkeypatch.setattr(m.operators, "_mute_goal_constraints", failing)
    with pytest.raises(RuntimeError, match="deliberate failure after muting"):
        bpy.ops.marey.bake_ik(frame_start=2, frame_end=10, keep_mode=False, mute_constraints=True)
    assert muted and muted[0][0] and muted[0][1] != ["unrelated"]  # it did mute and record
    assert _everything(obj) == before
