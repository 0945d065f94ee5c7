# SPDX-License-Identifier: GPL-3.0-or-later
"""Bad input to marey's IK operators: a clear report and CANCELLED, nothing changed, no crash.

Called from Python, an operator that reports an ERROR makes bpy.ops raise RuntimeError carrying
the report's text (and a failed poll raises RuntimeError carrying the poll message), so each case
checks the message names the problem, then that the scene is exactly as before: no action, the
same pose, the same constraint mute flags, the same frame.
"""
import math

import bpy
import pytest

from fcurve_snapshot import find_fcurve
from rigs import add_empty, add_ik, chain_rig, key_location, scene_state

OPERATORS = ("bake_ik", "solve_ik", "compare_ik")


def _call(op, **kwargs):
    getattr(bpy.ops.marey, op)(frame_start=1, frame_end=5, **kwargs) if op != "solve_ik" \
        else bpy.ops.marey.solve_ik(**kwargs)


def _expect_error(obj, op, match, **kwargs):
    before = scene_state(obj)
    with pytest.raises(RuntimeError, match=match):
        _call(op, **kwargs)
    assert scene_state(obj) == before, "a cancelled %s changed the scene" % op


def _rig_with_target(n=2):
    obj = chain_rig(n)
    target = add_empty("Target", (0.5, 0.3, 1.5))
    con = add_ik(obj, "b%02d" % (n - 1), target, n)
    bpy.context.view_layer.objects.active = obj
    return obj, target, con


@pytest.mark.parametrize("op", OPERATORS)
def test_a_mesh_as_active_object_is_refused_with_a_clear_message(clean_scene, marey_addon, op):
    obj, target, con = _rig_with_target()
    bpy.ops.mesh.primitive_cube_add()
    cube = bpy.context.active_object
    assert cube.type == 'MESH'
    _expect_error(cube, op, "not an armature")
    assert getattr(bpy.ops.marey, op).poll() is False
    assert cube.animation_data is None


@pytest.mark.parametrize("op", OPERATORS)
def test_a_rig_without_ik_is_refused(clean_scene, marey_addon, op):
    obj = chain_rig(3)
    _expect_error(obj, op, "no IK constraint")


@pytest.mark.parametrize("op", OPERATORS)
def test_a_constraint_without_a_target_is_refused(clean_scene, marey_addon, op):
    obj, target, con = _rig_with_target()
    con.target = None
    _expect_error(obj, op, "has no target")


@pytest.mark.parametrize("op", OPERATORS)
def test_a_nan_target_is_refused(clean_scene, marey_addon, op):
    obj, target, con = _rig_with_target()
    key_location(target, [(1, (0.5, 0.3, 1.5)), (5, (0.4, 0.3, 1.4))])
    find_fcurve(target, "location", 1).keyframe_points[0].co[1] = math.nan
    target.location = (math.nan, 0.0, 0.0)  # solve_ik reads the current frame
    bpy.context.view_layer.update()
    _expect_error(obj, op, "not finite")


@pytest.mark.parametrize("op", OPERATORS)
def test_a_zero_length_chain_is_refused(clean_scene, marey_addon, op):
    """use_tail off on the root bone: the chain would start above the root, so it is empty."""
    obj, target, con = _rig_with_target()
    con2 = add_ik(obj, "b00", target, 1, use_tail=False)
    assert con2.use_tail is False
    _expect_error(obj, op, "zero-length chain")


def test_an_explicit_goal_on_an_unknown_bone_is_refused(clean_scene, marey_addon):
    obj, target, con = _rig_with_target()
    _expect_error(obj, "bake_ik", "not in armature", goal_bone="nope", goal_target="Target")


def test_an_explicit_goal_with_an_unknown_target_object_is_refused(clean_scene, marey_addon):
    obj, target, con = _rig_with_target()
    _expect_error(obj, "bake_ik", "no object named", goal_bone="b01", goal_target="Nothing")


def test_an_empty_frame_range_is_refused(clean_scene, marey_addon):
    obj, target, con = _rig_with_target()
    before = scene_state(obj)
    with pytest.raises(RuntimeError, match="frame range is empty"):
        bpy.ops.marey.bake_ik(frame_start=10, frame_end=2)
    assert scene_state(obj) == before


def test_the_rig_in_edit_mode_is_refused(clean_scene, marey_addon):
    obj, target, con = _rig_with_target()
    bpy.ops.object.mode_set(mode='EDIT')
    try:
        with pytest.raises(RuntimeError, match="edit mode"):
            bpy.ops.marey.bake_ik(frame_start=1, frame_end=5)
    finally:
        bpy.ops.object.mode_set(mode='OBJECT')
