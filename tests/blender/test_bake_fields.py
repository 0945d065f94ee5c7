# SPDX-License-Identifier: GPL-3.0-or-later
"""Every IK constraint and bone IK field issue #4 lists is honoured (or reported), checked through
Blender's own evaluation of what marey wrote (the constraints muted), and against Blender's live
IK where the answer is unique: use_tail, chain_count, use_rotation, orient_weight, weight,
influence, pole_angle, use_stretch with ik_stretch, ik limits, ik_stiffness, lock_ik, iterations.
"""
import json
import math

import bpy
import pytest
from mathutils import Quaternion, Vector

from fcurve_snapshot import fcurves_of, find_fcurve
from rigs import (add_empty, add_ik, angle_deg, arm_scene, chain_rig,
                  edit_bones, key_location, new_armature, plane_normal, scene_state)
from tolerances import PLANE_TOL_DEG, TIP_REL_TOL

# Orientation goals: the solver's tolerance is 1e-7 of the chain (in radians for orientations);
# what Blender shows went through float32 F-curves (~1e-7 per component) and float32 matrices,
# so allow 1e-5 rad.
ORIENT_TOL_RAD = 1e-5
# Blender's live IK stops at its own tolerance: its tips miss by ~1e-3 of the chain.
BLENDER_IK_REL_TOL = 1e-2
# A trade-off between goals is visible: the favoured quantity is better by at least this much
# (rad for orientations, scene units for positions; the chains are 2-3 units long). Measured
# gaps: orient_weight 1.32 rad and 0.53 units, weight 1.63 and 1.97 units: this is far below
# those and far above the solver's tol (1e-5) and float32 storage (~1e-7), which is all a
# weight that did nothing could produce.
TRADE_MARGIN = 0.1
# A partial (influence < 1) IK tip is neither on the target nor at rest: measured at least 0.31
# units from the target and 0.19 from rest on this 2-unit chain; 0.05 (2.5 % of the chain) is
# far above the 0.02 to which it must agree with Blender, so a tip snapped to either end fails.
PARTIAL_MIN_DIST = 0.05
# An IK limit is reached, not approached: the solve ends on the bound up to the float32 storage
# of the quaternion key (a component error of ~6e-8 is ~1.2e-7 rad; measured 8e-9).
LIMIT_F32_TOL = 1e-6


def _tail_error(obj, bone, target):
    inv = obj.matrix_world.inverted()
    return (obj.pose.bones[bone].tail - inv @ target.matrix_world.translation).length


def _rotation_paths(obj):
    return {fc.data_path.split('"')[1] for fc in fcurves_of(obj) if fc.data_path.endswith("rotation_quaternion")}


def _solve(**kwargs):
    assert bpy.ops.marey.solve_ik(mute_constraints=True, **kwargs) == {'FINISHED'}
    bpy.context.view_layer.update()


def test_use_tail_off_reaches_with_the_parents_tail_and_counts_the_chain_from_the_parent(clean_scene,
                                                                                         marey_addon):
    obj = chain_rig(4)
    target = add_empty("Target")
    key_location(target, [(1, (0.6, 0.4, 2.4)), (5, (-0.5, 0.3, 2.2))])
    con = add_ik(obj, "b03", target, 2, use_tail=False)
    bpy.context.view_layer.objects.active = obj
    scene = bpy.context.scene
    blender_heads = []
    for f in range(1, 6):  # Blender's own IK: the head of b03 (the tail of b02) reaches
        scene.frame_set(f)
        blender_heads.append(_tail_error(obj, "b02", target))
    assert max(blender_heads) <= BLENDER_IK_REL_TOL * 2.0
    assert bpy.ops.marey.bake_ik(frame_start=1, frame_end=5) == {'FINISHED'}
    assert _rotation_paths(obj) == {"b01", "b02"}  # chain_count 2 counted from b02
    worst = 0.0
    for f in range(1, 6):
        scene.frame_set(f)
        worst = max(worst, _tail_error(obj, "b02", target))
    assert worst <= TIP_REL_TOL * 2.0


@pytest.mark.parametrize("count,bones", [(1, {"b03"}), (3, {"b01", "b02", "b03"}),
                                         (0, {"b00", "b01", "b02", "b03"})])
def test_chain_count_picks_the_solved_bones(clean_scene, marey_addon, count, bones):
    obj = chain_rig(4)
    target = add_empty("Target", (0.5, 0.2, 3.6))
    add_ik(obj, "b03", target, count)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.marey.bake_ik(frame_start=1, frame_end=2) == {'FINISHED'}
    assert _rotation_paths(obj) == bones


def _rotating_target_scene():
    """A 3-bone chain under a rotated, uniformly scaled object; the target moves and turns."""
    obj = chain_rig(3)
    obj.location, obj.rotation_euler, obj.scale = (0.2, -0.1, 0.3), (0.3, 0.1, -0.2), (1.3, 1.3, 1.3)
    target = add_empty("Target")
    for f, loc, rot in ((1, (0.5, 0.3, 2.6), (0.3, 0.2, 0.1)), (6, (-0.4, 0.6, 2.3), (-0.4, 0.5, 1.0))):
        target.location, target.rotation_euler = loc, rot
        target.keyframe_insert("location", frame=f)
        target.keyframe_insert("rotation_euler", frame=f)
    bpy.context.view_layer.objects.active = obj
    return obj, target


def test_use_rotation_matches_the_targets_orientation_in_blenders_evaluation(clean_scene, marey_addon):
    obj, target = _rotating_target_scene()
    add_ik(obj, "b02", target, 3, use_rotation=True)
    assert bpy.ops.marey.bake_ik(frame_start=1, frame_end=6) == {'FINISHED'}
    scene = bpy.context.scene
    for f in range(1, 7):
        scene.frame_set(f)
        ours = (obj.matrix_world @ obj.pose.bones["b02"].matrix).to_quaternion()
        theirs = target.matrix_world.to_quaternion()
        assert ours.rotation_difference(theirs).angle <= ORIENT_TOL_RAD, f
        assert _tail_error(obj, "b02", target) <= TIP_REL_TOL * 3.0


def test_without_use_rotation_the_orientation_is_free(clean_scene, marey_addon):
    """The control: the same goal without use_rotation does not end in the target's orientation."""
    obj, target = _rotating_target_scene()
    add_ik(obj, "b02", target, 3, use_rotation=False)
    bpy.ops.marey.bake_ik(frame_start=1, frame_end=6)
    bpy.context.scene.frame_set(6)
    ours = (obj.matrix_world @ obj.pose.bones["b02"].matrix).to_quaternion()
    assert ours.rotation_difference(target.matrix_world.to_quaternion()).angle > 0.1


def _overconstrained(orient_weight):
    """2 bones bending about their X only (2 DOFs) for a position + orientation goal (6
    equations): position and orientation cannot both be met, orient_weight trades them."""
    obj = chain_rig(2, bend=0.0)
    for pb in obj.pose.bones:
        pb.lock_ik_y = pb.lock_ik_z = True
    target = add_empty("Target", (0.0, -0.8, 1.5))
    target.rotation_euler = (0.4, 0.8, 0.0)
    add_ik(obj, "b01", target, 2, use_rotation=True, orient_weight=orient_weight)
    bpy.context.view_layer.objects.active = obj
    _solve(prefer='NONE')
    pb = obj.pose.bones["b01"]
    orient = (obj.matrix_world @ pb.matrix).to_quaternion().rotation_difference(
        target.matrix_world.to_quaternion()).angle
    return _tail_error(obj, "b01", target), orient


def test_orient_weight_trades_position_against_orientation(clean_scene, marey_addon):
    pos_low, orient_low = _overconstrained(0.05)
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    pos_high, orient_high = _overconstrained(1.0)
    assert orient_high < orient_low - TRADE_MARGIN, (orient_high, orient_low)
    assert pos_high > pos_low + TRADE_MARGIN, (pos_high, pos_low)


def _two_arms(weights):
    """A root with two 2-bone arms (chain_count 3, sharing the root) and targets too far apart
    for both: the weights decide who gets closer."""
    obj = new_armature("Y")
    edit_bones(obj, [
        {"name": "root", "head": (0, 0, 0), "tail": (0, 0, 1)},
        {"name": "l0", "head": (0, 0, 1), "tail": (-0.7, 0, 1.3), "parent": "root", "connect": True},
        {"name": "l1", "head": (-0.7, 0, 1.3), "tail": (-1.4, 0, 1.4), "parent": "l0", "connect": True},
        {"name": "r0", "head": (0, 0, 1), "tail": (0.7, 0, 1.3), "parent": "root", "connect": True},
        {"name": "r1", "head": (0.7, 0, 1.3), "tail": (1.4, 0, 1.4), "parent": "r0", "connect": True},
    ])
    left, right = add_empty("L", (-3.0, 0.5, 1.0)), add_empty("R", (3.0, -0.5, 1.5))
    add_ik(obj, "l1", left, 3, weight=weights[0])
    add_ik(obj, "r1", right, 3, weight=weights[1])
    bpy.context.view_layer.objects.active = obj
    _solve()
    return _tail_error(obj, "l1", left), _tail_error(obj, "r1", right)


@pytest.mark.parametrize("weights", [(1.0, 0.1), (0.1, 1.0)])
def test_weight_lets_the_heavier_goal_get_closer(clean_scene, marey_addon, weights):
    left, right = _two_arms(weights)
    if weights[0] > weights[1]:
        assert left < right - TRADE_MARGIN, (left, right)
    else:
        assert right < left - TRADE_MARGIN, (left, right)


@pytest.mark.parametrize("influence", [0.25, 0.6])
def test_influence_gives_blenders_partial_ik(clean_scene, marey_addon, influence):
    """Blender's live IK at this influence against marey's bake of it, frame by frame: the tip
    positions agree to Blender's IK tolerance."""
    obj = chain_rig(2, bend=0.3)
    target = add_empty("Target")
    key_location(target, [(1, (0.8, 0.4, 1.2)), (4, (-0.6, 0.5, 1.4))])
    con = add_ik(obj, "b01", target, 2, influence=influence)
    bpy.context.view_layer.objects.active = obj
    scene = bpy.context.scene
    blender = []
    for f in range(1, 5):
        scene.frame_set(f)
        blender.append(obj.pose.bones["b01"].tail.copy())
    rest_tail = obj.data.bones["b01"].tail_local
    assert bpy.ops.marey.bake_ik(frame_start=1, frame_end=4) == {'FINISHED'}
    for f, theirs in zip(range(1, 5), blender):
        scene.frame_set(f)
        ours = obj.pose.bones["b01"].tail
        assert (ours - theirs).length <= BLENDER_IK_REL_TOL * 2.0, (f, ours, theirs)
        assert _tail_error(obj, "b01", target) > PARTIAL_MIN_DIST  # partial: not on the target
        assert (ours - rest_tail).length > PARTIAL_MIN_DIST        # and not at rest either


def _pole_miss_deg_at(obj, pole, root, tip, pole_angle):
    """How far the chain root's "up" misses the pole at the current frame, in degrees: up = X cos
    a + Z sin a of the root bone's own axes (a = pole_angle; the up vector of Blender's
    IK_QJacobianSolver::ConstrainPoleVector), against the pole direction, both taken
    perpendicular to the root->tip line. Blender aligns that before it iterates, and its
    iterations then move the root: its own miss is a few degrees."""
    pbs = obj.pose.bones
    o, t = pbs[root].head, pbs[tip].tail
    d = (t - o).normalized()
    m = pbs[root].matrix.to_3x3()
    up = m.col[0] * math.cos(pole_angle) + m.col[2] * math.sin(pole_angle)
    p = obj.matrix_world.inverted() @ pole.matrix_world.translation - o
    up, p = up - d * up.dot(d), p - d * p.dot(d)
    return math.degrees(up.angle(p))


# Blender 3.4 turns the chain to the pole before it iterates only (IK_QJacobianSolver::Solve), so
# its root's up misses the pole by 3-10 deg here; marey does the same (no post-solve turn, issue
# #9 cause 5) and must miss it by Blender's own miss: measured within 0.005 deg (float32 keys);
# the bound is far below the misses themselves.
POLE_EXACT_DEG = 0.05


@pytest.mark.parametrize("pole_angle", [math.pi / 2, -math.pi / 4])
def test_pole_angle_gives_the_same_chain_plane_as_blenders_ik(clean_scene, marey_addon, pole_angle):
    """As test_compare_ik's pole test, with a pole angle: per frame, marey's chain plane is within
    PLANE_TOL_DEG of Blender's. Blender turns the chain to its pole only before iterating (its
    root then misses the pole by a few degrees, `slack`); marey's two-bone closed form does the
    same, so the planes agree without that slack (measured 0.000 deg), and marey's root misses the
    pole by Blender's own miss (measured within 0.005 deg)."""
    obj, target, pole, con = arm_scene()
    con.pole_angle = pole_angle
    frames = range(1, 13)
    scene = bpy.context.scene
    blender, slack = [], []
    for f in frames:
        scene.frame_set(f)
        blender.append(plane_normal(obj, "upper", "lower", "lower"))
        slack.append(_pole_miss_deg_at(obj, pole, "upper", "lower", pole_angle))
    # the convention is Blender's: with the angle's sign or axis wrong its miss would be tens of
    # degrees (45 to 180 for these angles); measured 7.28 and 10.00 deg
    assert max(slack) < 15.0
    bpy.ops.marey.bake_ik(frame_start=1, frame_end=12, mute_constraints=True)
    excess = []
    for f, b, s in zip(frames, blender, slack):
        scene.frame_set(f)
        assert abs(_pole_miss_deg_at(obj, pole, "upper", "lower", pole_angle) - s) <= POLE_EXACT_DEG, f
        a = angle_deg(b, plane_normal(obj, "upper", "lower", "lower"))
        excess.append((a, f, a, s))
    worst = max(excess)
    assert worst[0] <= PLANE_TOL_DEG, ("frame %d: chain plane differs from Blender's by %.4f deg "
                                       "(Blender's own pole miss %.2f deg)" % worst[1:])


def test_a_different_pole_angle_turns_the_plane(clean_scene, marey_addon):
    """The control: two pole angles 90 degrees apart give chain planes far apart."""
    planes = []
    for angle in (0.0, math.pi / 2):
        bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
        obj, target, pole, con = arm_scene()
        con.pole_angle = angle
        bpy.ops.marey.bake_ik(frame_start=6, frame_end=6)
        bpy.context.scene.frame_set(6)
        planes.append(plane_normal(obj, "upper", "lower", "lower"))
    assert angle_deg(*planes) > 30.0


def _stretch_scene(use_stretch):
    obj = chain_rig(2, bend=0.1)
    for pb in obj.pose.bones:
        pb.ik_stretch = 0.5
    target = add_empty("Target", (0.2, 0.1, 2.6))  # the chain is 2 long: out of reach unstretched
    add_ik(obj, "b01", target, 2, use_stretch=use_stretch)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.marey.bake_ik(frame_start=1, frame_end=2) == {'FINISHED'}
    bpy.context.scene.frame_set(1)
    return obj, target


def test_use_stretch_with_ik_stretch_reaches_beyond_the_chain_by_scaling(clean_scene, marey_addon):
    obj, target = _stretch_scene(True)
    assert _tail_error(obj, "b01", target) <= TIP_REL_TOL * 2.6
    assert find_fcurve(obj, 'pose.bones["b01"].scale', 1) is not None
    assert max(obj.pose.bones[b].scale[1] for b in ("b00", "b01")) > 1.05


def test_without_use_stretch_the_chain_keeps_its_length(clean_scene, marey_addon):
    obj, target = _stretch_scene(False)
    assert _tail_error(obj, "b01", target) > 0.5
    assert find_fcurve(obj, 'pose.bones["b01"].scale', 1) is None


def _hinge_bend(limit):
    """A 2-bone chain whose lower bone bends about X only, within `limit` (or freely): the target
    needs about 0.86 rad of bend."""
    obj = chain_rig(2, bend=0.0)
    pb = obj.pose.bones["b01"]
    pb.lock_ik_y = pb.lock_ik_z = True
    obj.pose.bones["b00"].lock_ik_x = obj.pose.bones["b00"].lock_ik_y = True
    obj.pose.bones["b00"].lock_ik_z = False
    if limit is not None:
        pb.use_ik_limit_x = True
        pb.ik_min_x, pb.ik_max_x = -limit, limit
    target = add_empty("Target", (0.0, -0.75, 1.65))
    add_ik(obj, "b01", target, 2)
    bpy.context.view_layer.objects.active = obj
    _solve()
    q = obj.pose.bones["b01"].rotation_quaternion
    return 2.0 * math.atan2(Vector(q[1:]).length, q[0]), abs(q[2]) + abs(q[3])


def test_ik_limits_bound_the_bend(clean_scene, marey_addon):
    bend, off_axis = _hinge_bend(0.5)
    assert off_axis < 1e-6  # locked Y and Z stay unrotated
    # The target needs ~0.86 rad: the solver goes to the 0.5 bound and stays on it.
    assert abs(bend - 0.5) <= LIMIT_F32_TOL, bend


def test_without_limits_the_hinge_bends_further(clean_scene, marey_addon):
    bend, _ = _hinge_bend(None)
    assert bend > 0.7


def _root_turn(stiffness):
    obj = chain_rig(3)
    obj.pose.bones["b00"].ik_stiffness_x = obj.pose.bones["b00"].ik_stiffness_y = stiffness
    obj.pose.bones["b00"].ik_stiffness_z = stiffness
    target = add_empty("Target", (1.2, 0.4, 2.0))
    add_ik(obj, "b02", target, 3)
    bpy.context.view_layer.objects.active = obj
    _solve(prefer='NONE')
    assert _tail_error(obj, "b02", target) <= TIP_REL_TOL * 3.0
    return Quaternion(obj.pose.bones["b00"].rotation_quaternion).angle


def test_ik_stiffness_makes_a_bone_turn_less(clean_scene, marey_addon):
    free = _root_turn(0.0)
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    stiff = _root_turn(0.95)
    assert stiff < 0.5 * free, (stiff, free)


def test_lock_ik_on_every_axis_keeps_a_bone_still(clean_scene, marey_addon):
    obj = chain_rig(3)
    pb = obj.pose.bones["b01"]
    pb.lock_ik_x = pb.lock_ik_y = pb.lock_ik_z = True
    target = add_empty("Target", (0.9, 0.3, 2.3))
    add_ik(obj, "b02", target, 3)
    bpy.context.view_layer.objects.active = obj
    _solve()
    assert tuple(pb.rotation_quaternion) == (1.0, 0.0, 0.0, 0.0)
    assert _tail_error(obj, "b02", target) <= TIP_REL_TOL * 3.0


def test_iterations_set_by_the_user_are_reported_as_not_used(clean_scene, marey_addon):
    obj = chain_rig(2)
    target = add_empty("Target", (0.5, 0.3, 1.6))
    con = add_ik(obj, "b01", target, 2)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.marey.bake_ik(frame_start=1, frame_end=2, mute_constraints=False)
    assert json.loads(bpy.context.scene["marey_bake_last"])["notes"] == []  # Blender's default 500
    con.iterations = 40
    bpy.ops.marey.bake_ik(frame_start=1, frame_end=2, max_iterations=77)
    notes = json.loads(bpy.context.scene["marey_bake_last"])["notes"]
    assert len(notes) == 1 and "iterations (40)" in notes[0] and "(77)" in notes[0]


def test_the_itasc_solver_is_reported(clean_scene, marey_addon):
    obj = chain_rig(2)
    target = add_empty("Target", (0.5, 0.3, 1.6))
    add_ik(obj, "b01", target, 2)
    obj.pose.ik_solver = 'ITASC'
    bpy.context.view_layer.objects.active = obj
    bpy.ops.marey.bake_ik(frame_start=1, frame_end=2)
    notes = json.loads(bpy.context.scene["marey_bake_last"])["notes"]
    assert any("ITASC IK solver" in n for n in notes), notes


def test_a_rotation_only_constraint_is_refused(clean_scene, marey_addon):
    obj = chain_rig(2)
    target = add_empty("Target", (0.5, 0.3, 1.6))
    add_ik(obj, "b01", target, 2, use_location=False, use_rotation=True)
    bpy.context.view_layer.objects.active = obj
    before = scene_state(obj)
    with pytest.raises(RuntimeError, match="use_location is off"):
        bpy.ops.marey.bake_ik(frame_start=1, frame_end=2)
    assert scene_state(obj) == before


def test_bake_works_in_pose_mode(clean_scene, marey_addon):
    """Where animators use it: the rig in pose mode, the operator from the sidebar."""
    obj = chain_rig(3)
    target = add_empty("Target")
    key_location(target, [(1, (0.6, 0.3, 2.2)), (5, (-0.5, 0.4, 2.0))])
    add_ik(obj, "b02", target, 3)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode='POSE')
    assert bpy.ops.marey.bake_ik(frame_start=1, frame_end=5) == {'FINISHED'}
    assert obj.mode == 'POSE'
    scene = bpy.context.scene
    for f in range(1, 6):
        scene.frame_set(f)
        assert _tail_error(obj, "b02", target) <= TIP_REL_TOL * 3.0
    bpy.ops.object.mode_set(mode='OBJECT')


def test_a_moving_rig_object_is_followed_frame_by_frame(clean_scene, marey_addon):
    """The targets are brought into the armature's space with each frame's own world matrix: an
    animated, turning and scaling rig object still puts its tip on the target."""
    obj = chain_rig(3)
    for f, loc, rot, scale in ((1, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0),
                               (8, (0.6, -0.4, 0.3), (0.4, -0.3, 0.9), 1.4)):
        obj.location, obj.rotation_euler, obj.scale = loc, rot, (scale,) * 3
        for path in ("location", "rotation_euler", "scale"):
            obj.keyframe_insert(path, frame=f)
    target = add_empty("Target")
    key_location(target, [(1, (0.5, 0.3, 2.2)), (8, (0.2, 0.8, 2.6))])
    add_ik(obj, "b02", target, 3)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.marey.bake_ik(frame_start=1, frame_end=8) == {'FINISHED'}
    scene = bpy.context.scene
    worst = 0.0
    for f in range(1, 9):
        scene.frame_set(f)
        world_tail = obj.matrix_world @ obj.pose.bones["b02"].tail
        worst = max(worst, (world_tail - target.matrix_world.translation).length / obj.scale[0])
    assert worst <= TIP_REL_TOL * 3.0
    # the control: the armature really moves, so a fixed world matrix would miss
    scene.frame_set(1)
    first = obj.matrix_world.copy()
    scene.frame_set(8)
    assert (obj.matrix_world.translation - first.translation).length > 0.5
