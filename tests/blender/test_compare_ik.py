# SPDX-License-Identifier: GPL-3.0-or-later
"""marey.compare_ik, and marey against Blender's own IK where the answer is unique: a chain with
a pole target, and chains sharing bones, give the same chain plane as Blender's IK within
PLANE_TOL_DEG (Blender evaluates both: its live IK constraints, then marey's baked curves).
"""
import csv
import json
import math

import bpy
import pytest

from quat_oracle import qangle
from rigs import (add_empty, add_ik, angle_deg, arm_scene, edit_bones,
                  key_location, new_armature, plane_normal)
from tolerances import PLANE_TOL_DEG, TIP_REL_TOL

# Blender's own miss of its pole in _arm_scene (_pole_miss_deg: it aligns the pole before it
# iterates, then its iterations move the root), which the pole test adds to PLANE_TOL_DEG: at
# most 5.30 deg over frames 1-12 (measured, Blender 3.4.1). 6 deg bounds that allowance, so a
# Blender whose miss grew (and would hide a marey error behind it) fails instead.
POLE_MISS_MAX_DEG = 6.0
# The controls (the comparisons are not trivially satisfied): Blender's plane or pose must move
# by far more than any tolerance here. 30 deg is what these controls demanded when
# PLANE_TOL_DEG was 3 (10x it); measured 148 and 108 deg.
CONTROL_MIN_DEG = 30.0
# marey's baked torso rotations against the known angles the targets were made from: the solve
# stops within tol 1e-5 of the targets (positions on ~1-unit bones: ~1e-5 rad at most) and the
# keys are float32 (~1.2e-7 rad); measured 1.24e-6 rad.
KNOWN_ANGLE_TOL_RAD = 1e-5


def _planes(obj, frames, chains):
    scene = bpy.context.scene
    out = []
    for f in frames:
        scene.frame_set(f)
        out.append([plane_normal(obj, *c) for c in chains])
    return out


def test_compare_reports_both_solvers_per_frame_and_writes_the_csv(clean_scene, marey_addon, tmp_path):
    obj, target, pole, con = arm_scene()
    path = tmp_path / "compare.csv"
    assert bpy.ops.marey.compare_ik(frame_start=1, frame_end=12, csv_path=str(path)) == {'FINISHED'}
    result = json.loads(bpy.context.scene["marey_compare_last"])
    s, per = result["summary"], result["per_frame"]
    assert s["frames"] == 12 and len(per["frame"]) == 12
    assert not con.mute, "compare must leave the constraint as it found it"
    rows = list(csv.reader(open(path)))
    assert rows[0][:3] == ["frame", "blender_ms", "blender_ms_without_ik"] and len(rows) == 13
    # marey's own tips (its FK) are on target; Blender's reported errors are what Blender shows
    assert s["marey"]["max_tip_error"] <= TIP_REL_TOL * 2.0
    scene = bpy.context.scene
    for k, f in enumerate(range(1, 13)):
        scene.frame_set(f)
        err = (obj.pose.bones["lower"].tail - obj.matrix_world.inverted() @ target.matrix_world.translation).length
        assert abs(err - per["blender_tip_error"][k]) < 1e-6
    assert all(t > 0 for t in per["blender_ms"]) and s["marey"]["ms_per_frame"] > 0
    assert s["max_angle_deg"] == pytest.approx(max(per["angle_deg"]))


def _pole_miss_deg(obj, pole, root, tip):
    """Blender's own pole accuracy at the current frame: the angle between the chain root's X
    axis and the pole direction, both taken perpendicular to the root->tip line (what Blender's
    ConstrainPoleVector aligns before it iterates; its iterations then move the root again)."""
    pbs = obj.pose.bones
    o, t = pbs[root].head, pbs[tip].tail
    d = (t - o).normalized()
    x = pbs[root].matrix.to_3x3().col[0]
    p = obj.matrix_world.inverted() @ pole.matrix_world.translation - o
    x, p = x - d * x.dot(d), p - d * p.dot(d)
    return math.degrees(x.angle(p))


@pytest.mark.parametrize("prefer", ["NONE", "PREVIOUS"])
def test_a_pole_target_gives_the_same_chain_plane_as_blenders_ik(clean_scene, marey_addon, prefer):
    """Per frame, marey's chain plane is within PLANE_TOL_DEG of Blender's, plus Blender's own
    miss of its pole at that frame (Blender aligns the pole before iterating only, so its final
    root axis misses the pole by a few degrees; marey does the same: no post-solve turn)."""
    obj, target, pole, con = arm_scene()
    frames = range(1, 13)
    scene = bpy.context.scene
    blender, slack = [], []
    for f in frames:
        scene.frame_set(f)
        blender.append(plane_normal(obj, "upper", "lower", "lower"))
        slack.append(_pole_miss_deg(obj, pole, "upper", "lower"))
    bpy.ops.marey.bake_ik(frame_start=1, frame_end=12, mute_constraints=True, prefer=prefer)
    assert con.mute
    ours = _planes(obj, frames, [("upper", "lower", "lower")])
    excess = [(angle_deg(b, o[0]) - s, f, angle_deg(b, o[0]), s)
              for b, o, s, f in zip(blender, ours, slack, frames)]
    worst = max(excess)
    assert max(slack) <= POLE_MISS_MAX_DEG, slack  # the allowance below is bounded
    assert worst[0] <= PLANE_TOL_DEG, ("frame %d: chain plane differs from Blender's by %.4f deg "
                                       "(Blender's own pole miss %.2f deg)" % worst[1:])


def test_the_plane_check_can_fail_when_the_pole_moves(clean_scene, marey_addon):
    """Control: with the pole swung to the other side, Blender's own plane turns by far more
    than the tolerance, so the comparison above is sensitive to the pole."""
    obj, target, pole, con = arm_scene()
    a = _planes(obj, [6], [("upper", "lower", "lower")])[0][0]
    pole.animation_data_clear()
    pole.location = (-1.5, 1.0, -1.0)
    b = _planes(obj, [6], [("upper", "lower", "lower")])[0][0]
    assert angle_deg(a, b) > CONTROL_MIN_DEG  # measured 148 deg


def _torso():
    """A chest bone that only turns about its own Z (lock_ik_x, lock_ik_y) carrying two 2-bone
    arms whose bones only bend about their own X (lock_ik_y, lock_ik_z): 5 DOFs for two position
    goals (6 equations) whose chains share the chest (chain_count 3: Blender merges them into one
    IK tree). Targets come from the FK of known angles, so the solution exists and is unique."""
    obj = new_armature("Torso")
    edit_bones(obj, [
        {"name": "chest", "head": (0, 0, 0), "tail": (0, 0, 1)},
        {"name": "l_up", "head": (0, 0, 1), "tail": (-1, 0, 1.1), "parent": "chest", "connect": True},
        {"name": "l_lo", "head": (-1, 0, 1.1), "tail": (-2, 0, 1.0), "parent": "l_up", "connect": True},
        {"name": "r_up", "head": (0, 0, 1), "tail": (1, 0, 1.1), "parent": "chest", "connect": True},
        {"name": "r_lo", "head": (1, 0, 1.1), "tail": (2, 0, 1.0), "parent": "r_up", "connect": True},
    ])
    pbs = obj.pose.bones
    pbs["chest"].lock_ik_x = pbs["chest"].lock_ik_y = True
    for name in ("l_up", "l_lo", "r_up", "r_lo"):
        pbs[name].lock_ik_y = pbs[name].lock_ik_z = True
    return obj


def _torso_angles(f):
    """The known configuration at frame f: chest turn about Z, then each arm bone about X."""
    u = (f - 1) / 7.0
    return {"chest": ('Z', 0.5 * u - 0.2), "l_up": ('X', 0.4 + 0.3 * u), "l_lo": ('X', 0.6 - 0.2 * u),
            "r_up": ('X', -0.3 - 0.3 * u), "r_lo": ('X', 0.5 + 0.4 * u)}


def test_chains_sharing_bones_give_the_same_solution_as_blenders_ik(clean_scene, marey_addon):
    from mathutils import Quaternion
    obj = _torso()
    pbs = obj.pose.bones
    scene = bpy.context.scene
    lt, rt = add_empty("LT"), add_empty("RT")
    frames = range(1, 9)
    for f in frames:  # targets where the known angles put the two hands
        for name, (axis, angle) in _torso_angles(f).items():
            pbs[name].rotation_quaternion = Quaternion({'X': (1, 0, 0), 'Z': (0, 0, 1)}[axis], angle)
        bpy.context.view_layer.update()
        for empty, tip in ((lt, "l_lo"), (rt, "r_lo")):
            empty.location = obj.matrix_world @ pbs[tip].tail
            empty.keyframe_insert("location", frame=f)
    for pb in pbs:
        pb.rotation_quaternion = (1, 0, 0, 0)
    add_ik(obj, "l_lo", lt, 3)
    add_ik(obj, "r_lo", rt, 3)
    bpy.context.view_layer.objects.active = obj
    names = ["chest", "l_up", "l_lo", "r_up", "r_lo"]

    def rotations():
        out = []
        for f in frames:
            scene.frame_set(f)
            out.append([pbs[n].matrix.to_quaternion() for n in names])
        return out

    blender = rotations()
    bpy.ops.marey.bake_ik(frame_start=1, frame_end=8, mute_constraints=True)
    ours = rotations()
    known = []
    for f in frames:
        scene.frame_set(f)
        for name, (axis, angle) in _torso_angles(f).items():
            known.append(qangle(pbs[name].rotation_quaternion, Quaternion({'X': (1, 0, 0), 'Z': (0, 0, 1)}[axis], angle)))
    # The targets came from known angles and the solution is unique: marey's baked rotations
    # (what Blender plays from its curves) are those angles.
    assert max(known) <= KNOWN_ANGLE_TOL_RAD, max(known)
    worst = max(math.degrees(qangle(b, o)) for bs, os_ in zip(blender, ours) for b, o in zip(bs, os_))
    assert worst <= PLANE_TOL_DEG, "solutions differ from Blender's by %.4f deg" % worst
    # the comparison is not trivial: Blender's own solution is far from the rest pose
    moved = max(math.degrees(q.angle) for qs in blender for q in qs)
    assert moved > CONTROL_MIN_DEG  # measured 108 deg


def _stretch_scene():
    """A 3-bone chain with IK stretch on its middle bone and a target moving out of reach (the
    chain stretches); a bone 'side' hanging off the stretched bone, outside every chain, carries
    a second one-bone chain 'hand' (so 'side' is solved with the rig, and the solver keeps its
    scale compensation ratio from frame to frame)."""
    obj = new_armature("Stretch")
    edit_bones(obj, [
        {"name": "a", "head": (0, 0, 0), "tail": (0, 0, 1.0)},
        {"name": "b", "head": (0, 0, 1.0), "tail": (0.1, 0, 2.0), "parent": "a", "connect": True},
        {"name": "c", "head": (0.1, 0, 2.0), "tail": (0, 0, 3.0), "parent": "b", "connect": True},
        {"name": "side", "head": (0.1, 0, 2.0), "tail": (0.6, 0, 2.0), "parent": "b"},
        {"name": "hand", "head": (0.6, 0, 2.0), "tail": (0.9, 0, 2.0), "parent": "side", "connect": True},
    ])
    target = add_empty("Target")
    key_location(target, [(1, (0.8, 0.2, 2.0)), (5, (1.5, 1.0, 3.2)), (9, (0.2, -0.5, 2.4))])
    con = add_ik(obj, "c", target, 3, use_stretch=True)
    hand_target = add_empty("HandTarget")
    key_location(hand_target, [(1, (0.9, 0.5, 2.2)), (9, (1.2, -0.4, 2.9))])
    add_ik(obj, "hand", hand_target, 1)
    obj.pose.bones["b"].ik_stretch = 0.3
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 9
    bpy.context.view_layer.objects.active = obj
    return obj, con


@pytest.mark.parametrize("scene_kind", ["pole", "stretch"])
@pytest.mark.parametrize("prefer", ["PREVIOUS", "REST", "NONE"])
def test_marey_is_timed_frame_by_frame_inside_the_batch(clean_scene, marey_addon, scene_kind, prefer):
    """marey_ms is each frame's own solve time inside the one solve_frames call (the stats'
    seconds column, not the batch time / N): positive, finite, not all equal, summing to no more
    than the batch call's wall time, itself inside the operator's wall time."""
    import time
    if scene_kind == "pole":
        arm_scene()
        end = 12
    else:
        _stretch_scene()
        end = 9
    t0 = time.perf_counter()
    assert bpy.ops.marey.compare_ik(frame_start=1, frame_end=end, prefer=prefer) == {'FINISHED'}
    wall = time.perf_counter() - t0
    result = json.loads(bpy.context.scene["marey_compare_last"])
    m, per = result["summary"]["marey"], result["per_frame"]
    times = per["marey_ms"]
    assert len(times) == end
    assert all(math.isfinite(t) and t > 0.0 for t in times)
    assert sum(times) / 1e3 <= m["batch_seconds"] <= wall
    assert len(set(times)) > 1, "per-frame times all equal: not measured frame by frame"
    assert per["marey_batch_ms"] == [m["batch_ms_per_frame"]] * end
    assert m["ms_per_frame"] == pytest.approx(sum(times) / end)


# The angle column against mathutils: marey's solution as Blender evaluates its baked curves
# (float32 keys: ~1e-7 relative) against Blender's own IK, both from float32 pose matrices
# (~1e-7 rad each); measured at most 8.2e-5 deg (Blender 3.4.1). 1e-3 deg leaves 12x room; the
# control below needs degrees.
ANGLE_ORACLE_TOL_DEG = 1e-3


def test_the_angle_column_is_the_angle_between_blender_and_marey_as_mathutils_measures_it(
        clean_scene, marey_addon):
    obj = new_armature("Chain")
    edit_bones(obj, [
        {"name": "b0", "head": (0, 0, 0), "tail": (0.1, 0, 1.0)},
        {"name": "b1", "head": (0.1, 0, 1.0), "tail": (-0.1, 0, 2.0), "parent": "b0", "connect": True},
        {"name": "b2", "head": (-0.1, 0, 2.0), "tail": (0.0, 0.1, 3.0), "parent": "b1", "connect": True},
    ])
    target = add_empty("Target")
    key_location(target, [(1, (1.0, 0.5, 2.0)), (8, (-1.2, 0.8, 1.6))])
    con = add_ik(obj, "b2", target, 3)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.marey.compare_ik(frame_start=1, frame_end=8) == {'FINISHED'}
    per = json.loads(bpy.context.scene["marey_compare_last"])["per_frame"]
    scene = bpy.context.scene
    names = ("b0", "b1", "b2")
    theirs = []  # Blender's IK solves from the pose it finds: read before marey's bake
    for f in range(1, 9):
        scene.frame_set(f)
        theirs.append([obj.pose.bones[b].matrix.to_quaternion() for b in names])
    assert bpy.ops.marey.bake_ik(frame_start=1, frame_end=8, mute_constraints=True) == {'FINISHED'}
    assert con.mute
    for k, f in enumerate(range(1, 9)):
        scene.frame_set(f)
        ours = [obj.pose.bones[b].matrix.to_quaternion() for b in names]
        want = max(math.degrees(q.rotation_difference(p).angle) for q, p in zip(ours, theirs[k]))
        assert abs(per["angle_deg"][k] - want) <= ANGLE_ORACLE_TOL_DEG, (f, per["angle_deg"][k], want)
    assert max(per["angle_deg"]) > 1.0  # the two IKs really differ here (redundant chain, no pole)
