# SPDX-License-Identifier: GPL-3.0-or-later
"""marey.bake_ik inside Blender, with Blender as the oracle.

After a bake with the IK constraints muted, Blender's own evaluation of the baked curves
(frame_set, pose_bone.tail) puts every tip on its reachable target to <= 1e-5 of the chain's
length; the baked quaternion curves are sign-continuous; every other curve, and every key outside
the baked range, is exactly as before (fcurve_snapshot); re-baking a range replaces exactly that
range; Euler bones switch to quaternion with their old curves kept, or keep their mode if asked.
"""
import json
import math

import bpy
import pytest
from mathutils import Vector

from fcurve_snapshot import find_fcurve, snapshot
from rigs import marey_modules, add_empty, add_ik, chain_rig, edit_bones, key_location, new_armature
from tolerances import TIP_REL_TOL

# Quaternion keys are stored in float32: two consecutive unit keys of a sign-continuous track
# have a dot product >= 0; float32 rounding could only make a dot of exactly 0 slightly negative.
DOT_FLOOR = -1e-6


def _chain_scene(n=3, frames=20, world=True):
    """A bent chain of n unit bones with an IK constraint on its tip reaching an empty that moves
    through reachable points (within 0.8 of the chain's reach) over `frames` frames."""
    obj = chain_rig(n, length=1.0, name="Chain")
    if world:
        obj.location = (0.3, -0.2, 0.1)
        obj.rotation_euler = (0.2, -0.1, 0.3)
        obj.scale = (1.25, 1.25, 1.25)
    target = add_empty("Target")
    reach = 0.8 * n
    keys = []
    for k, f in enumerate((1, frames // 3, 2 * frames // 3, frames)):
        a = 0.7 * k
        local = Vector((reach * 0.6 * math.cos(a), reach * 0.3 * math.sin(a), reach * 0.7))
        keys.append((f, obj.matrix_world @ local))
    bpy.context.view_layer.update()
    key_location(target, keys)
    con = add_ik(obj, "b%02d" % (n - 1), target, n)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, frames
    scene.frame_set(1)
    bpy.context.view_layer.objects.active = obj
    return obj, target, con


def tip_errors(obj, pairs, frames):
    """max over frames of |Blender's tail of bone - target point| in armature space, per
    (bone name, target object, subtarget) pair, evaluated by Blender (frame_set)."""
    scene = bpy.context.scene
    worst = 0.0
    for f in frames:
        scene.frame_set(f)
        inv = obj.matrix_world.inverted()
        for bone, target, sub in pairs:
            if sub:
                point = target.matrix_world @ target.pose.bones[sub].head
            else:
                point = target.matrix_world.translation
            worst = max(worst, (obj.pose.bones[bone].tail - inv @ point).length)
    return worst


def quat_keys(obj, bone):
    """The 4 quaternion F-curves of a bone as per-key (frame, (w, x, y, z)) lists."""
    path = 'pose.bones["%s"].rotation_quaternion' % bone
    fcs = [find_fcurve(obj, path, i) for i in range(4)]
    assert all(fc is not None for fc in fcs), "missing quaternion curves of %s" % bone
    n = len(fcs[0].keyframe_points)
    assert all(len(fc.keyframe_points) == n for fc in fcs)
    return fcs, [(fcs[0].keyframe_points[k].co[0],
                  tuple(fc.keyframe_points[k].co[1] for fc in fcs)) for k in range(n)]


def test_bake_puts_every_tip_on_its_target_in_blenders_own_evaluation(clean_scene, marey_addon):
    obj, target, con = _chain_scene(3, 20)
    assert bpy.ops.marey.bake_ik(frame_start=1, frame_end=20, mute_constraints=True) == {'FINISHED'}
    assert con.mute, "the IK constraint should be muted after the bake so the baked pose shows"
    err = tip_errors(obj, [("b02", target, "")], range(1, 21))
    assert err <= TIP_REL_TOL * 3.0, "Blender's evaluation of the bake misses by %.3g" % err
    summary = json.loads(bpy.context.scene["marey_bake_last"])
    assert summary["frames"] == 20 and summary["converged_frames"] == 20


def test_without_the_bake_blenders_muted_rig_misses_the_target(clean_scene, marey_addon):
    """The control for the test above: the check can fail (the rest pose does not reach)."""
    obj, target, con = _chain_scene(3, 20)
    con.mute = True
    assert tip_errors(obj, [("b02", target, "")], range(1, 21)) > 0.1


def test_baked_quaternion_curves_are_sign_continuous_and_grouped_by_bone(clean_scene, marey_addon):
    obj, target, con = _chain_scene(4, 40)
    # A fast spinning target makes the solution turn far: sign flips would appear without care.
    key_location(target, [(f, obj.matrix_world @ Vector((2.5 * math.cos(f * 0.5),
                                                          2.5 * math.sin(f * 0.5), 1.0)))
                          for f in range(1, 41, 3)])
    bpy.ops.marey.bake_ik(frame_start=1, frame_end=40)
    for bone in ("b00", "b01", "b02", "b03"):
        fcs, keys = quat_keys(obj, bone)
        assert [k[0] for k in keys] == [float(f) for f in range(1, 41)]
        assert all(fc.group is not None and fc.group.name == bone for fc in fcs)
        assert obj.pose.bones[bone].rotation_mode == 'QUATERNION'
        for (_, a), (_, b) in zip(keys, keys[1:]):
            assert sum(x * y for x, y in zip(a, b)) >= DOT_FLOOR


def test_bake_leaves_other_curves_and_keys_outside_the_range_identical(clean_scene, marey_addon):
    obj, target, con = _chain_scene(3, 30)
    anim = marey_modules(marey_addon).anim
    pb0, pb1 = obj.pose.bones["b00"], obj.pose.bones["b01"]
    for f in (1, 12, 30):  # a location channel of a chain bone, across the whole range
        pb0.location = (0.01 * f, 0.0, 0.0)
        pb0.keyframe_insert("location", frame=f, group="b00")
    for f, angle in ((2, 0.1), (25, 0.3), (30, -0.2)):  # rotation keys inside and outside the range
        pb1.rotation_quaternion = (math.cos(angle), math.sin(angle), 0.0, 0.0)
        pb1.keyframe_insert("rotation_quaternion", frame=f, group="b01")
    obj["custom"] = 1.0
    obj.keyframe_insert('["custom"]', frame=7)
    before = snapshot(anim.fcurves(obj))
    bpy.ops.marey.bake_ik(frame_start=5, frame_end=20)
    after = snapshot(anim.fcurves(obj))
    rotation_paths = {'pose.bones["%s"].rotation_quaternion' % b for b in ("b00", "b01", "b02")}
    for key, entry in before.items():
        assert key in after, "curve %s disappeared" % (key,)
        if key[0] not in rotation_paths:
            assert after[key] == entry, "curve %s changed" % (key,)
        else:
            outside_before = [k for k in entry["keys"] if not 5 - 0.01 <= k["co"][0] <= 20 + 0.01]
            outside_after = [k for k in after[key]["keys"] if not 5 - 0.01 <= k["co"][0] <= 20 + 0.01]
            assert outside_after == outside_before, "keys outside the range of %s changed" % (key,)
    # and the range itself now holds exactly the baked frames
    fcs, keys = quat_keys(obj, "b01")
    assert [k[0] for k in keys if 5 <= k[0] <= 20] == [float(f) for f in range(5, 21)]
    assert {k[0] for k in keys} >= {2.0, 25.0, 30.0}


def test_rebaking_a_range_replaces_exactly_the_keys_of_that_range(clean_scene, marey_addon):
    obj, target, con = _chain_scene(3, 20)
    bpy.ops.marey.bake_ik(frame_start=1, frame_end=20, mute_constraints=False)
    _, first = quat_keys(obj, "b01")
    # move the target within 8..12 only, then re-bake 8..12
    find_fcurve(target, "location", 0).keyframe_points[1].co[1] += 0.3
    find_fcurve(target, "location", 0).update()
    bpy.ops.marey.bake_ik(frame_start=8, frame_end=12, mute_constraints=False)
    _, second = quat_keys(obj, "b01")
    assert [k[0] for k in second] == [k[0] for k in first]
    outside = [(a, b) for a, b in zip(first, second) if not 8 <= a[0] <= 12]
    assert outside and all(a == b for a, b in outside)
    assert any(a != b for a, b in zip(first, second) if 8 <= a[0] <= 12)


def test_bake_steps_through_the_range_with_step(clean_scene, marey_addon):
    obj, target, con = _chain_scene(3, 21)
    bpy.ops.marey.bake_ik(frame_start=1, frame_end=21, step=5)
    _, keys = quat_keys(obj, "b02")
    assert [k[0] for k in keys] == [1.0, 6.0, 11.0, 16.0, 21.0]
    assert tip_errors(obj, [("b02", target, "")], [1, 6, 11, 16, 21]) <= TIP_REL_TOL * 3.0


def test_bake_switches_euler_bones_to_quaternion_and_keeps_their_old_curves(clean_scene, marey_addon):
    obj, target, con = _chain_scene(3, 10)
    for pb in obj.pose.bones:
        pb.rotation_mode = 'ZXY'
        pb.rotation_euler = (0.1, 0.2, 0.0)
        pb.keyframe_insert("rotation_euler", frame=1, group=pb.name)
    before = snapshot(marey_modules(marey_addon).anim.fcurves(obj))
    # keep_mode is on by default (Rigify's Euler IK controls keep their mode): off asks to switch
    bpy.ops.marey.bake_ik(frame_start=1, frame_end=10, keep_mode=False)
    after = snapshot(marey_modules(marey_addon).anim.fcurves(obj))
    for key, entry in before.items():
        assert after[key] == entry
    assert all(pb.rotation_mode == 'QUATERNION' for pb in obj.pose.bones)
    assert tip_errors(obj, [("b02", target, "")], range(1, 11)) <= TIP_REL_TOL * 3.0


@pytest.mark.parametrize("mode", ["XYZ", "YZX", "AXIS_ANGLE"])
def test_bake_with_keep_mode_writes_each_bone_in_its_own_rotation_mode(clean_scene, marey_addon, mode):
    obj, target, con = _chain_scene(3, 10)
    for pb in obj.pose.bones:
        pb.rotation_mode = mode
    bpy.ops.marey.bake_ik(frame_start=1, frame_end=10, keep_mode=True)
    prop = "rotation_axis_angle" if mode == "AXIS_ANGLE" else "rotation_euler"
    for pb in obj.pose.bones:
        assert pb.rotation_mode == mode
        assert find_fcurve(obj, 'pose.bones["%s"].%s' % (pb.name, prop), 0) is not None
        assert find_fcurve(obj, 'pose.bones["%s"].rotation_quaternion' % pb.name, 0) is None
    assert tip_errors(obj, [("b02", target, "")], range(1, 11)) <= TIP_REL_TOL * 3.0


def test_two_chains_sharing_bones_are_solved_together(clean_scene, marey_addon):
    """A Y: a 2-bone trunk and two 2-bone branches, each branch's IK chain reaching down through
    the trunk to the root (chain_count 4): both tips reach their targets."""
    obj = new_armature("Y")
    edit_bones(obj, [
        {"name": "t0", "head": (0, 0, 0), "tail": (0, 0, 1)},
        {"name": "t1", "head": (0, 0, 1), "tail": (0, 0.05, 2), "parent": "t0", "connect": True},
        {"name": "l0", "head": (0, 0.05, 2), "tail": (-0.8, 0, 2.5), "parent": "t1", "connect": True},
        {"name": "l1", "head": (-0.8, 0, 2.5), "tail": (-1.5, 0.1, 3), "parent": "l0", "connect": True},
        {"name": "r0", "head": (0, 0.05, 2), "tail": (0.8, 0, 2.5), "parent": "t1", "connect": True},
        {"name": "r1", "head": (0.8, 0, 2.5), "tail": (1.5, 0.1, 3), "parent": "r0", "connect": True},
    ])
    left = add_empty("L")
    right = add_empty("R")
    key_location(left, [(1, (-1.6, 0.5, 2.4)), (10, (-1.2, -0.6, 3.0))])
    key_location(right, [(1, (1.2, 0.6, 3.0)), (10, (1.7, -0.3, 2.2))])
    add_ik(obj, "l1", left, 4)
    add_ik(obj, "r1", right, 4)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.marey.bake_ik(frame_start=1, frame_end=10)
    err = tip_errors(obj, [("l1", left, ""), ("r1", right, "")], range(1, 11))
    assert err <= TIP_REL_TOL * 4.0


def test_bake_reaches_a_bone_subtarget_of_another_armature(clean_scene, marey_addon):
    obj, target, con = _chain_scene(3, 10)
    ctrl = new_armature("Ctrl", location=(0.2, 0.1, 0.0))
    edit_bones(ctrl, [{"name": "handle", "head": (0, 0, 0), "tail": (0, 0.3, 0)}])
    pb = ctrl.pose.bones["handle"]
    for f, loc in ((1, (0.5, 0.3, 2.0)), (10, (-0.4, 0.8, 1.7))):
        pb.location = loc
        pb.keyframe_insert("location", frame=f)
    con.target, con.subtarget = ctrl, "handle"
    bpy.context.view_layer.objects.active = obj
    bpy.ops.marey.bake_ik(frame_start=1, frame_end=10)
    assert tip_errors(obj, [("b02", ctrl, "handle")], range(1, 11)) <= TIP_REL_TOL * 3.0


def test_bake_with_an_explicit_goal_needs_no_constraint(clean_scene, marey_addon):
    obj, target, con = _chain_scene(3, 10)
    obj.pose.bones["b02"].constraints.remove(con)
    bpy.ops.marey.bake_ik(frame_start=1, frame_end=10, goal_bone="b02", goal_chain=3,
                          goal_target="Target")
    assert tip_errors(obj, [("b02", target, "")], range(1, 11)) <= TIP_REL_TOL * 3.0


def test_bake_has_the_undo_flag_and_undo_restores_the_action(clean_scene, marey_addon):
    """Undo in -b: an operator called from Python pushes no undo step there (checked: after
    bpy.ops.marey.bake_ik alone, ed.undo's poll fails), so the steps the UI would push around an
    UNDO operator are pushed by hand (ed.undo_push before and after); ed.undo then goes back to
    the state before the bake: no action, constraint unmuted."""
    assert {'REGISTER', 'UNDO'} <= set(bpy.types.MAREY_OT_bake_ik.bl_options)
    obj, target, con = _chain_scene(3, 10)
    bpy.ops.ed.undo_push(message="before bake")
    assert bpy.ops.marey.bake_ik(frame_start=1, frame_end=10, mute_constraints=True) == {'FINISHED'}
    bpy.ops.ed.undo_push(message="Bake IK")
    obj = bpy.data.objects["Chain"]
    assert obj.animation_data is not None and obj.animation_data.action is not None
    assert obj.pose.bones["b02"].constraints[0].mute
    bpy.ops.ed.undo()
    obj = bpy.data.objects["Chain"]  # undo reloads the data: old references are stale
    assert obj.animation_data is None or obj.animation_data.action is None
    assert not obj.pose.bones["b02"].constraints[0].mute


def test_marey_and_blenders_own_nla_bake_of_the_same_ik_reach_the_same_targets(clean_scene, marey_addon):
    """The oracle is Blender's own bake (nla.bake with visual keying, the keywords the demo and
    bench_bake use, in every Blender of the matrix): on a reachable target both baked chains put
    the tip on the target, marey within TIP_REL_TOL of the chain, Blender within its IK's own
    tolerance (its iterations stop at ~1e-3 of the chain: BLENDER_IK_REL_TOL)."""
    BLENDER_IK_REL_TOL = 1e-2
    ours, our_target, _ = _chain_scene(3, 10, world=False)
    theirs = chain_rig(3, name="Theirs", location=(3.0, 0.0, 0.0))
    their_target = add_empty("TheirTarget")
    their_target.parent = our_target  # the same path, shifted with the rig
    their_target.location = (3.0, 0.0, 0.0)
    add_ik(theirs, "b02", their_target, 3)
    bpy.context.view_layer.objects.active = ours
    assert bpy.ops.marey.bake_ik(frame_start=1, frame_end=10, mute_constraints=True) == {'FINISHED'}
    for o in bpy.context.scene.objects:
        o.select_set(o == theirs)
    bpy.context.view_layer.objects.active = theirs
    bpy.ops.object.mode_set(mode='POSE')
    bpy.ops.pose.select_all(action='SELECT')
    assert bpy.ops.nla.bake(frame_start=1, frame_end=10, only_selected=True, visual_keying=True,
                            clear_constraints=False, bake_types={'POSE'}) == {'FINISHED'}
    bpy.ops.object.mode_set(mode='OBJECT')
    for pb in theirs.pose.bones:
        for c in pb.constraints:
            c.mute = True
    length = sum(b.length for b in ours.data.bones)
    assert tip_errors(ours, [("b02", our_target, "")], range(1, 11)) <= TIP_REL_TOL * length
    assert tip_errors(theirs, [("b02", their_target, "")], range(1, 11)) <= BLENDER_IK_REL_TOL * length
