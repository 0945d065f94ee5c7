# SPDX-License-Identifier: GPL-3.0-or-later
"""marey.compare_ik, and marey against Blender's own IK where the answer is unique: a chain with
a pole target, and chains sharing bones, give the same chain plane as Blender's IK within a few
degrees (Blender evaluates both: its live IK constraints, then marey's baked curves).
"""
import csv
import json
import math

import bpy
import pytest
from mathutils import Vector

from test_rig_builders import add_empty, add_ik, chain_rig, edit_bones, key_location, new_armature

# "Within a few degrees" (issue #4): Blender's IK stops at its own tolerance (its tips miss by
# ~1e-3 of the chain), which tilts a 2-bone chain's plane by well under a degree.
PLANE_TOL_DEG = 3.0
TIP_REL_TOL = 1e-5


def _plane_normal(obj, root, mid, tip):
    pbs = obj.pose.bones
    a, b, c = pbs[root].head, pbs[mid].head, pbs[tip].tail
    n = (b - a).cross(c - a)
    return n.normalized()


def _planes(obj, frames, chains):
    scene = bpy.context.scene
    out = []
    for f in frames:
        scene.frame_set(f)
        out.append([_plane_normal(obj, *c) for c in chains])
    return out


def _angle_deg(u, v):
    return math.degrees(math.acos(max(-1.0, min(1.0, u.dot(v)))))


def _arm_scene():
    """A 2-bone arm along +Y from the origin, bent slightly, IK to a moving target with a pole
    target above it that moves too (the pole picks the plane)."""
    obj = new_armature("Arm")
    edit_bones(obj, [
        {"name": "upper", "head": (0, 0, 0), "tail": (0, 1.0, 0.05), "roll": 0.3},
        {"name": "lower", "head": (0, 1.0, 0.05), "tail": (0, 2.0, 0.0), "roll": -0.2,
         "parent": "upper", "connect": True},
    ])
    target = add_empty("Target")
    pole = add_empty("Pole")
    key_location(target, [(1, (0.3, 1.4, 0.2)), (6, (-0.4, 1.2, 0.6)), (12, (0.5, 1.6, -0.3))])
    key_location(pole, [(1, (0.0, 1.0, 2.0)), (6, (1.5, 1.0, 1.0)), (12, (-1.0, 0.8, 1.5))])
    con = add_ik(obj, "lower", target, 2, pole_target=pole, pole_angle=0.0)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 12
    bpy.context.view_layer.objects.active = obj
    return obj, target, pole, con


def test_compare_reports_both_solvers_per_frame_and_writes_the_csv(clean_scene, marey_addon, tmp_path):
    obj, target, pole, con = _arm_scene()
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


def test_a_pole_target_gives_the_same_chain_plane_as_blenders_ik(clean_scene, marey_addon):
    obj, target, pole, con = _arm_scene()
    frames = range(1, 13)
    blender = _planes(obj, frames, [("upper", "lower", "lower")])
    bpy.ops.marey.bake_ik(frame_start=1, frame_end=12, mute_constraints=True)
    assert con.mute
    ours = _planes(obj, frames, [("upper", "lower", "lower")])
    worst = max(_angle_deg(b[0], o[0]) for b, o in zip(blender, ours))
    assert worst <= PLANE_TOL_DEG, "chain plane differs from Blender's by %.2f deg" % worst


def test_the_plane_check_can_fail_when_the_pole_moves(clean_scene, marey_addon):
    """Control: with the pole swung to the other side, Blender's own plane turns by far more
    than the tolerance, so the comparison above is sensitive to the pole."""
    obj, target, pole, con = _arm_scene()
    a = _planes(obj, [6], [("upper", "lower", "lower")])[0][0]
    pole.animation_data_clear()
    pole.location = (-1.5, 1.0, -1.0)
    b = _planes(obj, [6], [("upper", "lower", "lower")])[0][0]
    assert _angle_deg(a, b) > 10 * PLANE_TOL_DEG


def test_chains_sharing_bones_give_the_same_planes_as_blenders_ik(clean_scene, marey_addon):
    """Two 2-bone arms on one chest bone, each arm's IK chain running through the chest
    (chain_count 3, so Blender merges them into one IK tree), each with its own pole. The chest
    is locked for IK (lock_ik_x/y/z), which makes each arm's answer unique."""
    obj = new_armature("Torso")
    edit_bones(obj, [
        {"name": "chest", "head": (0, 0, 0), "tail": (0, 0, 1)},
        {"name": "l_up", "head": (0, 0, 1), "tail": (-1, 0.05, 1), "parent": "chest", "connect": True},
        {"name": "l_lo", "head": (-1, 0.05, 1), "tail": (-2, 0, 1), "parent": "l_up", "connect": True},
        {"name": "r_up", "head": (0, 0, 1), "tail": (1, 0.05, 1), "parent": "chest", "connect": True},
        {"name": "r_lo", "head": (1, 0.05, 1), "tail": (2, 0, 1), "parent": "r_up", "connect": True},
    ])
    chest = obj.pose.bones["chest"]
    chest.lock_ik_x = chest.lock_ik_y = chest.lock_ik_z = True
    lt, rt = add_empty("LT"), add_empty("RT")
    lp, rp = add_empty("LP", (-1, 1.5, 1.5)), add_empty("RP", (1, -1.5, 1.5))
    key_location(lt, [(1, (-1.5, 0.3, 1.2)), (8, (-1.2, -0.4, 0.6))])
    key_location(rt, [(1, (1.4, -0.2, 1.4)), (8, (1.3, 0.5, 0.8))])
    add_ik(obj, "l_lo", lt, 3, pole_target=lp)
    add_ik(obj, "r_lo", rt, 3, pole_target=rp)
    bpy.context.view_layer.objects.active = obj
    frames = range(1, 9)
    chains = [("l_up", "l_lo", "l_lo"), ("r_up", "r_lo", "r_lo")]
    blender = _planes(obj, frames, chains)
    bpy.ops.marey.bake_ik(frame_start=1, frame_end=8, mute_constraints=True)
    ours = _planes(obj, frames, chains)
    worst = max(_angle_deg(b, o) for bs, os_ in zip(blender, ours) for b, o in zip(bs, os_))
    assert worst <= PLANE_TOL_DEG, "arm planes differ from Blender's by %.2f deg" % worst
