# SPDX-License-Identifier: GPL-3.0-or-later
"""The bake's sampling pass (sampling.sample): what it mutes, that muting changes no sampled number,
that every mute flag comes back exactly (also on error), and the fall-back when a goal depends on
the bones the IK moves.

The oracle for "changes no sampled number" is Blender itself: the same frames evaluated with every
constraint live, the targets read from Blender's matrices and the basis from the pose bones.
"""
import importlib
import math
from array import array

import bpy
import pytest
from mathutils import Vector

from fcurve_snapshot import ADDON_PACKAGE
from rigs import (add_empty, add_ik, chain_rig, edit_bones, key_location,
                  marey_modules, random_pose, random_rig, set_rotation)

FRAMES = [1.0, 4.0, 7.0, 10.0]


def _modules(marey):
    m = marey_modules(marey)
    return m.rig, m.goals, m.sampling, m.dependencies


def _rig_with_extras():
    """A 3-bone chain b00-b02 with IK on b02 reaching an animated empty, plus a bone 'side' (a
    child of b00, outside the chain) with a live Copy Rotation constraint, a user-muted Copy
    Location on b01, and 'free' (a root bone) carrying a Damped Track. Returns (obj, target, IK,
    {name: constraint})."""
    obj = chain_rig(3)
    bpy.ops.object.mode_set(mode='EDIT')
    for name, head, tail, parent in (("side", (0.3, 0, 0.5), (0.6, 0, 0.9), "b00"),
                                     ("free", (-1, 0, 0), (-1, 0, 1), None)):
        eb = obj.data.edit_bones.new(name)
        eb.head, eb.tail = head, tail
        if parent:
            eb.parent = obj.data.edit_bones[parent]
    bpy.ops.object.mode_set(mode='OBJECT')
    target = add_empty("Target")
    key_location(target, [(1, (0.6, 0.3, 2.2)), (10, (-0.5, 0.4, 1.9))])
    spin = add_empty("Spin")
    spin.rotation_euler = (0.3, 0.2, 0.1)
    ik = add_ik(obj, "b02", target, 3)
    extra = {}
    extra["copy_rot"] = obj.pose.bones["side"].constraints.new('COPY_ROTATION')
    extra["copy_rot"].target = spin
    extra["user_muted"] = obj.pose.bones["b01"].constraints.new('COPY_LOCATION')
    extra["user_muted"].target = spin
    extra["user_muted"].mute = True
    extra["track"] = obj.pose.bones["free"].constraints.new('DAMPED_TRACK')
    extra["track"].target = target
    for f, angle in ((1, 0.0), (10, 0.8)):  # some animation of the basis, outside the chain too
        pb = obj.pose.bones["side"]
        pb.rotation_quaternion = (math.cos(angle), 0.0, math.sin(angle), 0.0)
        pb.keyframe_insert("rotation_quaternion", frame=f)
    bpy.context.view_layer.objects.active = obj
    bpy.context.scene.frame_set(1)
    return obj, target, ik, extra


def _live_reference(R, S, rig, goals, frames):
    """Targets and basis of every frame as Blender evaluates them with every constraint as the
    user left it (nothing muted by marey)."""
    scene = bpy.context.scene
    targets, poses = array('d'), array('d')
    for f in frames:
        scene.frame_set(int(f))
        S.sample_targets(rig, goals, targets)
        poses.extend(R.read_pose(rig))
    return targets, poses


def _mutes(obj):
    return {(pb.name, c.name): c.mute for pb in obj.pose.bones for c in pb.constraints}


def test_sampling_mutes_every_constraint_of_the_rig_and_restores_each_flag(clean_scene, marey_addon):
    R, G, S, D = _modules(marey_addon)
    obj, target, ik, extra = _rig_with_extras()
    rig = R.Rig(obj)
    goals = G.constraint_goals(rig)
    before = _mutes(obj)
    seen = []

    def progress(k):  # runs inside the sampling pass, after each frame_set
        seen.append(_mutes(obj))

    info = {}
    S.sample(bpy.context.scene, rig, goals, FRAMES, progress=progress, info=info)
    assert info == {"muted": 3, "unmuted_because": None, "left_out": 0,
                    "evaluated_ancestors": 0}
    assert len(seen) == len(FRAMES) and all(all(s.values()) for s in seen), \
        "some constraint of the rig was live while sampling: %r" % seen[0]
    assert _mutes(obj) == before
    assert before[("b01", extra["user_muted"].name)] is True  # and the user's mute is back too


def test_muting_while_sampling_changes_no_sampled_number(clean_scene, marey_addon):
    """Blender's own evaluation with the constraints live gives the same targets and, for the
    bones a solve reads (chain and ancestors), the same basis, bit for bit."""
    R, G, S, D = _modules(marey_addon)
    obj, target, ik, extra = _rig_with_extras()
    rig = R.Rig(obj)
    goals = G.constraint_goals(rig)
    targets, poses = S.sample(bpy.context.scene, rig, goals, FRAMES)
    ref_targets, ref_poses = _live_reference(R, S, rig, goals, FRAMES)
    assert list(targets) == list(ref_targets)
    n, W = rig.n, R.POSE_STRIDE
    needed = G.pose_bones_needed(rig, goals)
    assert sorted(rig.names[i] for i in needed) == ["b00", "b01", "b02"]
    for k in range(len(FRAMES)):
        for i in needed:
            o = (k * n + i) * W
            assert list(poses[o:o + W]) == list(ref_poses[o:o + W]), (k, rig.names[i])
        for i in set(range(n)) - set(needed):  # not read: the rest basis
            o = (k * n + i) * W
            assert list(poses[o:o + W]) == [0, 0, 0, 1, 0, 0, 0, 1, 1, 1]
    # the control: with IK live, Blender moves the chain, so a live evaluation of the tip differs
    bpy.context.scene.frame_set(10)
    live_tail = obj.pose.bones["b02"].tail.copy()
    with S.muted([ik]):
        bpy.context.scene.frame_set(10)
        muted_tail = obj.pose.bones["b02"].tail.copy()
    assert (live_tail - muted_tail).length > 0.1


def test_mute_flags_come_back_when_sampling_fails(clean_scene, marey_addon):
    R, G, S, D = _modules(marey_addon)
    obj, target, ik, extra = _rig_with_extras()
    rig = R.Rig(obj)
    goals = G.constraint_goals(rig)
    before = _mutes(obj)
    scene = bpy.context.scene
    scene.frame_set(3)

    def boom(k):
        if k == 2:
            raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        S.sample(scene, rig, goals, FRAMES, progress=boom)
    assert _mutes(obj) == before
    assert scene.frame_current == 3


def _plan(marey, obj):
    R, G, S, D = _modules(marey)
    rig = R.Rig(obj)
    goals = G.constraint_goals(rig)
    cons, reason = S.sampling_plan(rig, goals)
    return {(c.id_data.name, c.name) for c in cons}, reason


def test_a_bone_subtarget_outside_the_chain_mutes_the_ik_only(clean_scene, marey_addon):
    """A target bone of the rig itself, outside the chain's descendants: the IK cannot change it,
    the rig's other constraints can (they move that bone), so only the IK is muted."""
    obj, target, ik, extra = _rig_with_extras()
    ik.target, ik.subtarget = obj, "free"
    cons, reason = _plan(marey_addon, obj)
    assert reason is None
    assert cons == {("Chain", ik.name)}


@pytest.mark.parametrize("how", ["subtarget_below_the_chain", "parented_to_a_chain_bone",
                                 "constrained_by_a_chain_bone", "driven_by_a_chain_bone",
                                 "pole_parented_to_a_chain_bone"])
def test_a_goal_that_depends_on_the_moved_bones_keeps_the_ik_live(clean_scene, marey_addon, how):
    obj, target, ik, extra = _rig_with_extras()
    if how == "subtarget_below_the_chain":
        ik.target, ik.subtarget = obj, "side"  # a child of b00, which the IK rotates
    elif how == "parented_to_a_chain_bone":
        target.animation_data_clear()
        target.parent, target.parent_type, target.parent_bone = obj, 'BONE', "b01"
    elif how == "constrained_by_a_chain_bone":
        c = target.constraints.new('COPY_LOCATION')
        c.target, c.subtarget, c.influence = obj, "b00", 0.5
    elif how == "driven_by_a_chain_bone":
        fc = target.driver_add("location", 2)
        var = fc.driver.variables.new()
        var.type = 'TRANSFORMS'
        var.targets[0].id = obj
        var.targets[0].bone_target = "b01"
        var.targets[0].transform_type = 'LOC_Z'
        fc.driver.expression = var.name
    else:
        pole = add_empty("Pole")
        pole.parent, pole.parent_type, pole.parent_bone = obj, 'BONE', "b00"
        ik.pole_target = pole
    cons, reason = _plan(marey_addon, obj)
    assert cons == set()
    assert reason is not None and "depends on the bones the IK moves" in reason, reason


def test_the_fall_back_samples_with_every_constraint_as_the_user_left_it(clean_scene, marey_addon):
    """The sampled target then is what Blender shows. (Not compared number by number with a
    second pass: a target below the IK chain is a dependency cycle, and Blender's value there
    depends on the frames evaluated before.)"""
    R, G, S, D = _modules(marey_addon)
    obj, target, ik, extra = _rig_with_extras()
    ik.target, ik.subtarget = obj, "side"
    rig = R.Rig(obj)
    goals = G.constraint_goals(rig)
    before = _mutes(obj)
    seen = []
    info = {}
    S.sample(bpy.context.scene, rig, goals, FRAMES, info=info,
             progress=lambda k: seen.append(_mutes(obj)))
    assert info["muted"] == 0 and "IK constraint 'IK' on bone 'b02'" in info["unmuted_because"]
    assert seen == [before] * len(FRAMES)


def test_an_unrelated_object_or_a_target_parented_elsewhere_allows_muting_everything(clean_scene,
                                                                                    marey_addon):
    obj, target, ik, extra = _rig_with_extras()
    holder = add_empty("Holder", (0.1, 0.0, 0.2))
    target.parent = holder
    c = target.constraints.new('COPY_ROTATION')
    c.target = holder
    cons, reason = _plan(marey_addon, obj)
    assert reason is None and len(cons) == 3


def test_bake_reports_what_sampling_muted(clean_scene, marey_addon):
    import json
    obj, target, ik, extra = _rig_with_extras()
    before = _mutes(obj)
    assert bpy.ops.marey.bake_ik(frame_start=1, frame_end=10, mute_constraints=False) == {'FINISHED'}
    summary = json.loads(bpy.context.scene["marey_bake_last"])
    assert summary["sampling"] == {"muted": 3, "unmuted_because": None, "left_out": 0,
                    "evaluated_ancestors": 0}
    assert _mutes(obj) == before


@pytest.mark.parametrize("case", range(4))
def test_reading_only_the_needed_bones_gives_their_full_read_values(clean_scene, marey_addon, rng,
                                                                     case):
    """PoseReader restricted to some bones (float64 reads, and float32 reads when fewer than a
    quarter are needed) equals the full read for those bones, in every rotation mode."""
    R, G, S, D = _modules(marey_addon)
    obj = random_rig(rng, 14)
    random_pose(rng, obj)
    rig = R.Rig(obj)
    full = R.read_pose(rig)
    for count in (2, 9):
        bones = rng.sample(range(rig.n), count)
        reader = R.PoseReader(rig, bones)
        assert reader._frame["location"].typecode == ('f' if count < 0.25 * rig.n else 'd')
        reader.sample()
        reader.sample()
        poses = reader.poses()
        S, n = R.POSE_STRIDE, rig.n
        for k in range(2):
            for i in range(n):
                o = (k * n + i) * S
                if i in bones:
                    assert list(poses[o:o + S]) == list(full[i * S:i * S + S]), (rig.modes[i], i)
                else:
                    assert list(poses[o:o + S]) == [0, 0, 0, 1, 0, 0, 0, 1, 1, 1]


def test_a_zero_quaternion_reads_as_blenders_normalize_does(clean_scene, marey_addon):
    R, G, S, D = _modules(marey_addon)
    obj = chain_rig(2)
    set_rotation(obj.pose.bones["b01"], 'QUATERNION', (0.0, 0.0, 0.0, 0.0))
    set_rotation(obj.pose.bones["b00"], 'QUATERNION', (2.0, 0.0, 0.0, 0.0))
    pose = R.read_pose(R.Rig(obj))
    S = R.POSE_STRIDE
    assert list(pose[3:7]) == [1.0, 0.0, 0.0, 0.0]
    assert list(pose[S + 3:S + 7]) == [0.0, 1.0, 0.0, 0.0]  # normalize_qt's zero rule


# --- objects nothing sampled reads are left out of the evaluation ----------------------------

def _crowd(rig_obj):
    """Objects the rig's sampling does not need: a mesh the rig deforms (child, Armature
    modifier), a second rig with its own live IK and target. Returns them by name."""
    bpy.ops.mesh.primitive_cube_add(size=0.5, location=(0.0, 0.0, 1.0))
    skin = bpy.context.active_object
    skin.name = "Skin"
    skin.parent = rig_obj
    mod = skin.modifiers.new("Armature", 'ARMATURE')
    mod.object = rig_obj
    other = chain_rig(4, name="Other", location=(3.0, 0.0, 0.0))
    other_target = add_empty("OtherTarget")
    key_location(other_target, [(1, (3.5, 0.5, 2.5)), (10, (2.5, -0.5, 3.0))])
    add_ik(other, "b03", other_target, 4)
    bpy.context.view_layer.objects.active = rig_obj
    return {"Skin": skin, "Other": other, "OtherTarget": other_target}


def _visibility():
    vl = bpy.context.view_layer
    return {o.name: (o.hide_viewport, o.select_get(view_layer=vl)) for o in vl.objects}


def test_objects_nothing_reads_are_left_out_while_sampling_and_restored(clean_scene, marey_addon):
    R, G, S, D = _modules(marey_addon)
    obj, target, ik, extra = _rig_with_extras()
    crowd = _crowd(obj)
    crowd["Other"].select_set(True)
    crowd["Skin"].select_set(False)
    crowd["OtherTarget"].select_set(True)
    user_hidden = add_empty("UserHidden")
    user_hidden.hide_viewport = True
    before = _visibility()
    rig = R.Rig(obj)
    goals = G.constraint_goals(rig)
    seen = []
    info = {}
    S.sample(bpy.context.scene, rig, goals, FRAMES, info=info,
             progress=lambda k: seen.append({n: o.hide_viewport for n, o in crowd.items()}))
    assert info["left_out"] == 3
    assert seen == [{"Skin": True, "Other": True, "OtherTarget": True}] * len(FRAMES)
    assert _visibility() == before
    # the rig and what it reads were evaluated: the numbers are Blender's full evaluation's
    targets, poses = S.sample(bpy.context.scene, rig, goals, FRAMES)
    ref_targets, _ = _live_reference(R, S, rig, goals, FRAMES)
    assert list(targets) == list(ref_targets)


def test_left_out_objects_come_back_when_sampling_fails(clean_scene, marey_addon):
    R, G, S, D = _modules(marey_addon)
    obj, target, ik, extra = _rig_with_extras()
    crowd = _crowd(obj)
    crowd["Skin"].select_set(True)
    before = _visibility()
    rig = R.Rig(obj)

    def boom(k):
        raise RuntimeError("stop")

    with pytest.raises(RuntimeError, match="stop"):
        S.sample(bpy.context.scene, rig, G.constraint_goals(rig), FRAMES, progress=boom)
    assert _visibility() == before


def test_everything_a_target_reads_is_evaluated(clean_scene, marey_addon):
    """The target hangs off a chain of references (parent P, P copies Q's location, Q is driven
    by R's location): all are kept, and the sampled target equals Blender's full evaluation."""
    R, G, S, D = _modules(marey_addon)
    obj, target, ik, extra = _rig_with_extras()
    crowd = _crowd(obj)
    P, Q, Rr = add_empty("P"), add_empty("Q"), add_empty("R")
    target.animation_data_clear()
    target.location = (0.3, 0.2, 1.8)
    target.parent = P
    c = P.constraints.new('COPY_LOCATION')
    c.target, c.influence = Q, 0.5
    key_location(P, [(1, (0.0, 0.0, 0.0)), (10, (0.2, 0.1, 0.3))])
    key_location(Rr, [(1, (0.0, 0.0, 0.0)), (10, (0.0, 0.0, 0.5))])
    fc = Q.driver_add("location", 0)
    var = fc.driver.variables.new()
    var.type = 'TRANSFORMS'
    var.targets[0].id = Rr
    var.targets[0].transform_type = 'LOC_Z'
    fc.driver.expression = var.name
    rig = R.Rig(obj)
    goals = G.constraint_goals(rig)
    needed = D.objects_needed(rig, goals)
    vl = bpy.context.view_layer
    vl.update()  # new objects join view_layer.objects at the next update
    kept = {o.name for o in vl.objects if o.as_pointer() in needed}
    assert kept == {"Chain", "Target", "P", "Q", "R", "Spin"}  # Spin: a rig constraint's target
    info = {}
    targets, _ = S.sample(bpy.context.scene, rig, goals, FRAMES, info=info)
    assert info["left_out"] == len(crowd)
    ref_targets, _ = _live_reference(R, S, rig, goals, FRAMES)
    assert list(targets) == list(ref_targets)
    assert len(set(targets[0::10])) == len(FRAMES)  # the control: the target does move


def test_a_target_on_a_mesh_the_rig_deforms_depends_on_the_solve(clean_scene, marey_addon):
    R, G, S, D = _modules(marey_addon)
    obj, target, ik, extra = _rig_with_extras()
    crowd = _crowd(obj)
    target.animation_data_clear()
    target.parent = crowd["Skin"]
    target.parent_type = 'VERTEX'
    target.parent_vertices[0] = 3
    rig = R.Rig(obj)
    goals = G.constraint_goals(rig)
    cons, reason = S.sampling_plan(rig, goals)
    assert cons == [] and "depends on the bones the IK moves" in reason
    needed = D.objects_needed(rig, goals)
    assert crowd["Skin"].as_pointer() in needed and crowd["Other"].as_pointer() not in needed


def _geometry_nodes_plate(via, follower):
    """A plane with a geometry-nodes modifier moving its vertices by an object's location (Object
    Info -> Set Position offset). via: where the object is named: 'input' (the modifier's input,
    set through anim.set_modifier_input), 'node' (the Object Info node's own socket),
    'collection' (a collection input holding it), 'none' (the input left empty)."""
    bpy.ops.mesh.primitive_plane_add(size=0.4, location=(2.0, 0.0, 0.0))
    plate = bpy.context.active_object
    plate.name = "Plate"
    ng = bpy.data.node_groups.new("Follow", 'GeometryNodeTree')
    anim = importlib.import_module(ADDON_PACKAGE + ".anim")
    new_socket = anim.new_group_socket  # the node-group interface differs from Blender 4.0 on
    new_socket(ng, "Geometry", 'NodeSocketGeometry')
    obj_in = new_socket(ng, "Follow", 'NodeSocketObject')
    coll_in = new_socket(ng, "Crowd", 'NodeSocketCollection')
    new_socket(ng, "Geometry", 'NodeSocketGeometry', in_out='OUTPUT')
    gi, go = ng.nodes.new('NodeGroupInput'), ng.nodes.new('NodeGroupOutput')
    info, setp = ng.nodes.new('GeometryNodeObjectInfo'), ng.nodes.new('GeometryNodeSetPosition')
    ng.links.new(gi.outputs["Geometry"], setp.inputs["Geometry"])
    ng.links.new(info.outputs["Location"], setp.inputs["Offset"])
    ng.links.new(setp.outputs["Geometry"], go.inputs["Geometry"])
    if via != 'node':
        ng.links.new(gi.outputs["Follow"], info.inputs["Object"])
    mod = plate.modifiers.new("GN", 'NODES')
    mod.node_group = ng
    if via == 'input':
        anim.set_modifier_input(mod, obj_in.identifier, follower)
    elif via == 'node':
        info.inputs["Object"].default_value = follower
    elif via == 'collection':
        coll = bpy.data.collections.new("Followers")
        coll.objects.link(follower)
        anim.set_modifier_input(mod, coll_in.identifier, coll)
    return plate


@pytest.mark.parametrize("via", ["input", "node", "collection", "none"])
def test_a_target_on_a_geometry_nodes_mesh_reading_a_chain_bone_depends_on_the_solve(clean_scene, marey_addon,
                                                                                     via):
    """The target sits on a vertex of a plane whose geometry-nodes modifier reads an empty
    parented to a chain bone: what the IK does moves the target (Blender's evaluation shows it),
    so the IK stays live while sampling, whether the empty is the modifier's input (an ID
    property before Blender 5.1, mod.properties.inputs after), a node's own value or in an input collection. With the input empty, nothing
    depends on the solve and the rig's constraints are muted."""
    R, G, S, D = _modules(marey_addon)
    obj, target, ik, extra = _rig_with_extras()
    follower = add_empty("Follower")
    follower.parent, follower.parent_type, follower.parent_bone = obj, 'BONE', "b01"
    plate = _geometry_nodes_plate(via, follower)
    target.animation_data_clear()
    target.parent, target.parent_type = plate, 'VERTEX'
    target.parent_vertices[0] = 0
    bpy.context.view_layer.objects.active = obj
    rig = R.Rig(obj)
    goals = G.constraint_goals(rig)
    cons, reason = S.sampling_plan(rig, goals)
    needed = D.objects_needed(rig, goals)
    if via == 'none':
        assert reason is None and ik in cons
        assert follower.as_pointer() not in needed
        return
    assert cons == [] and reason is not None and "depends on the bones the IK moves" in reason, reason
    assert plate.as_pointer() in needed and follower.as_pointer() in needed
    if via == 'input':
        # Blender's oracle: the dependency is real, muting the IK moves the target
        scene = bpy.context.scene
        scene.frame_set(4)
        live = target.matrix_world.translation.copy()
        ik.mute = True
        scene.frame_set(4)
        muted = target.matrix_world.translation.copy()
        ik.mute = False
        assert (live - muted).length > 1e-3
