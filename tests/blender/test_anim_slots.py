# SPDX-License-Identifier: GPL-3.0-or-later
"""Writes on every Blender's animation data model (anim.py): nothing lost, everything animates.

From Blender 4.4 an object is animated by the slot it is assigned in its action: an action
assigned without a slot animates nothing, one action may hold other data-blocks' slots, and NLA
strips play their own action and slot. The same assertions run in every Blender of the matrix
(before 4.4 there is one set of curves per action): a write into a rig with no action, with an
action shared with another object, and with NLA tracks animates the written bones as Blender
evaluates them and leaves everything else as Blender evaluates it; a failed write puts back the
assignment (action, slot) and removes what it created.

Oracles: Blender's own evaluation (frame_set, then pose_bone.matrix_basis and object locations),
and the curves as they were before (fcurve_snapshot).
"""
from array import array

import bpy
import pytest
from mathutils import Quaternion

from fcurve_snapshot import snapshot
from quat_oracle import qangle
from rigs import add_empty, key_location, marey_modules, one_bone_rig

# A written rotation comes back through float32 keys and float32 pose math (see
# test_curves_write.F32_ANGLE).
F32_ANGLE = 2e-6
FRAMES = array("d", range(1, 11))


@pytest.fixture
def m(marey_addon):
    return marey_modules(marey_addon)


def track(n=len(FRAMES)):
    out = array("d")
    for k in range(n):
        out.extend(Quaternion((0.3, 1.0, -0.2), 0.15 * k) @ Quaternion((1.0, 0.0, 0.0), 0.4))
    return out


def assert_animated_as_written(obj, bone, frames, quats):
    pb = obj.pose.bones[bone]
    for k, f in enumerate(frames):
        bpy.context.scene.frame_set(int(f))
        assert qangle(pb.matrix_basis.to_quaternion(), quats[4 * k:4 * k + 4]) < F32_ANGLE, f


def locations(obj, frames):
    out = []
    for f in frames:
        bpy.context.scene.frame_set(int(f))
        out.append(tuple(obj.location))
    return out


def other_object():
    """An empty with location keys (its own action, and from 4.4 its own slot)."""
    other = add_empty("Other")
    key_location(other, [(1, (0.0, 0.0, 0.0)), (10, (1.0, 2.0, 3.0))])
    return other


def test_a_write_into_a_rig_without_an_action_animates_it(clean_scene, m):
    obj = one_bone_rig()
    assert obj.animation_data is None
    quats = track()
    m.bone_rotation.write_bone_rotation(obj, "Bone", FRAMES, quats)
    assert m.anim.channels(obj) is not None  # an action (and slot) assigned with the curves
    assert_animated_as_written(obj, "Bone", FRAMES, quats)


def test_a_write_into_an_action_shared_with_another_object_leaves_the_other_as_it_was(clean_scene, m):
    other = other_object()
    want = locations(other, FRAMES)
    before = snapshot(m.anim.fcurves(other))
    slots = m.anim.slot_identifiers(m.anim.action_of(other))
    obj = one_bone_rig()
    obj.animation_data_create()
    obj.animation_data.action = m.anim.action_of(other)  # shared, as a user links it
    quats = track()
    m.bone_rotation.write_bone_rotation(obj, "Bone", FRAMES, quats)
    assert m.anim.action_of(obj) == m.anim.action_of(other)  # still shared
    after = snapshot(m.anim.fcurves(other))
    assert {k: after.get(k) for k in before} == before  # the other's curves, untouched
    assert locations(other, FRAMES) == want  # and Blender evaluates the other as before
    assert_animated_as_written(obj, "Bone", FRAMES, quats)
    # from 4.4: the rig got a slot of its own, the other's slot is still there
    assert set(slots) <= set(m.anim.slot_identifiers(m.anim.action_of(obj)))


def test_a_write_leaves_nla_tracks_as_they_were(clean_scene, m):
    obj = one_bone_rig()
    pb = obj.pose.bones["Bone"]
    pb.location = (0.0, 0.0, 0.0)
    pb.keyframe_insert("location", frame=1)
    pb.location = (0.0, 1.0, 0.0)
    pb.keyframe_insert("location", frame=10)
    # push the action into an NLA strip: the strip's action animates the bone's location
    ad = obj.animation_data
    strip_action = m.anim.action_of(obj)
    nla = ad.nla_tracks.new()
    strip = nla.strips.new("Walk", 1, strip_action)
    ad.action = None
    strip_before = snapshot(m.anim.strip_channels(strip).fcurves)
    assert strip_before
    want = []
    for f in FRAMES:
        bpy.context.scene.frame_set(int(f))
        want.append(tuple(pb.location))
    quats = track()
    m.bone_rotation.write_bone_rotation(obj, "Bone", FRAMES, quats)
    assert len(ad.nla_tracks) == 1 and len(ad.nla_tracks[0].strips) == 1
    strip = ad.nla_tracks[0].strips[0]
    assert strip.action == strip_action and m.anim.action_of(obj) != strip_action
    assert snapshot(m.anim.strip_channels(strip).fcurves) == strip_before
    got = []
    for f in FRAMES:
        bpy.context.scene.frame_set(int(f))
        got.append(tuple(pb.location))
    assert got == want  # the NLA still drives the location
    assert_animated_as_written(obj, "Bone", FRAMES, quats)  # and the active action the rotation


def _assignment_state(m, obj):
    ch = m.anim.channels(obj)
    action = m.anim.action_of(obj)
    return {"animation_data": obj.animation_data is not None,
            "action": action.name if action is not None else None,
            "channels": ch is not None,
            "slot": ch.slot.identifier if ch is not None and ch.slot is not None else None,
            "slots": m.anim.slot_identifiers(action),
            "actions": sorted(a.name for a in bpy.data.actions),
            "curves": snapshot(m.anim.fcurves(obj))}


def _failing_write(m, monkeypatch, obj):
    """A write that fails in its second curve, inside a transaction."""
    real = m.fcurves._replace_one
    calls = []

    def failing(fc, *args, **kwargs):
        calls.append(fc)
        if len(calls) == 2:
            raise ZeroDivisionError("deliberate failure in the write")
        return real(fc, *args, **kwargs)

    monkeypatch.setattr(m.fcurves, "_replace_one", failing)
    txn = m.transaction.Transaction(obj)
    txn.bone_rotation(obj.pose.bones["Bone"], "QUATERNION")
    with pytest.raises(ZeroDivisionError):
        with txn:
            m.bone_rotation.write_bone_rotation(obj, "Bone", FRAMES, track())
    assert len(calls) == 2


@pytest.mark.parametrize("case", ["no action", "shared action", "own action"])
def test_a_failed_write_restores_the_assignment_and_removes_what_it_created(clean_scene, m,
                                                                            monkeypatch, case):
    other = other_object()
    obj = one_bone_rig()
    if case == "shared action":
        obj.animation_data_create()
        obj.animation_data.action = m.anim.action_of(other)
    elif case == "own action":
        pb = obj.pose.bones["Bone"]
        pb.keyframe_insert("location", frame=1)
    before = _assignment_state(m, obj)
    other_before = _assignment_state(m, other)
    _failing_write(m, monkeypatch, obj)
    assert _assignment_state(m, obj) == before
    assert _assignment_state(m, other) == other_before


def test_the_same_write_without_the_failure_changes_the_assignment(clean_scene, m):
    """The control of the test above: the write does create what the restore removes."""
    other = other_object()
    obj = one_bone_rig()
    obj.animation_data_create()
    obj.animation_data.action = m.anim.action_of(other)
    before = _assignment_state(m, obj)
    m.bone_rotation.write_bone_rotation(obj, "Bone", FRAMES, track())
    after = _assignment_state(m, obj)
    assert after["curves"] != before["curves"] and after["channels"]


def test_bone_selection_is_read_as_it_was_set(clean_scene, m):
    obj = one_bone_rig(mode="POSE")
    pb = obj.pose.bones["Bone"]
    m.anim.select_bone(pb, True)
    assert m.anim.bone_selected(pb)
    m.anim.select_bone(pb, False)
    assert not m.anim.bone_selected(pb)
    # the operator that reads the selection sees it: a rebake of the selected bones
    pb.rotation_mode = "XYZ"
    pb.keyframe_insert("rotation_euler", frame=1)
    pb.rotation_euler = (0.3, 0.2, 0.1)
    pb.keyframe_insert("rotation_euler", frame=5)
    with pytest.raises(RuntimeError, match="no bones"):  # nothing selected: an error report
        bpy.ops.marey.rebake_rotation(target_mode="QUATERNION")
    assert pb.rotation_mode == "XYZ"
    m.anim.select_bone(pb, True)
    assert bpy.ops.marey.rebake_rotation(target_mode="QUATERNION") == {"FINISHED"}
    assert pb.rotation_mode == "QUATERNION"
