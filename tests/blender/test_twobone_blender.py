# SPDX-License-Identifier: GPL-3.0-or-later
"""Two-bone limbs baked by marey.bake_ik (the core's closed form, option analytic: its default)
against Blender's own IK constraint on the same frames, Blender evaluating both.

Plain two-bone armatures as Rigify builds its limbs: the lower bone connected, a hinge
(lock_ik_y + lock_ik_z), an IK constraint of chain_count 2 with a pole target at a random pole
angle, the target and the pole animated through random points, the armature object at a random
placement. Per frame, Blender evaluates (frame_set) first its own IK, then marey's baked curves
with the IK muted:
  - the baked tip is on the target within TIP_REL_TOL of the chain (marey's closed form is exact,
    the keys are float32);
  - the baked elbow (the lower bone's head) is where Blender's IK puts it, within what Blender's
    own convergence leaves: ELBOW_PER_MISS times Blender's tip miss at that frame, plus the
    float32 storage (see below);
  - the bake reports every frame converged in 0 iterations: the closed form solved it.
The control: with the constraint muted and no bake, the elbow and tip are far from Blender's.
"""
import json
import math
import random

import bpy
from mathutils import Euler, Vector

from rigs import add_empty, add_ik, edit_bones, key_location, new_armature
from tolerances import FLT_EPS, TIP_REL_TOL

FRAMES = 8
# Blender's IK stops iterating when its update is small (its 1e-3 stopping norm, 500 iterations):
# its tip then misses the target by up to ~1e-4 of the chain, and its elbow sits off the exact
# solution by a comparable amount (RIGIFY_NOTES.md, "The two-bone closed form against Blender's
# IK": tip 1.1e-4, elbow 1.4e-4 of the chain on 100 random hinge limbs). How far the elbow moves
# per unit of tip miss is the inverse of the limb's reach derivative: d(reach)/d(elbow angle) =
# l1 l2 sin(beta) / d, small only for a nearly straight or folded limb, which the targets here
# (between |l1 - l2| + 0.1 and 0.9 of the reach) avoid. So the allowance is ELBOW_PER_MISS times
# Blender's own miss at that frame (measured worst here: 0.33 of it, i.e. 3.3 x the miss), plus
# the float32 of Blender's matrices and keys (ELBOW_FLOOR). A wrong plane or the other bend is
# 1e-2..1 of the chain: far outside.
ELBOW_PER_MISS = 10.0
ELBOW_FLOOR = 100 * FLT_EPS


def _limb(rng, index):
    """A planar limb (Rigify's layout: the bend about the upper bone's X axis) at a random object
    placement, its IK with a hinge, a pole and animated target and pole."""
    l1, l2 = rng.uniform(0.5, 1.5), rng.uniform(0.5, 1.5)
    bend = rng.uniform(0.2, 1.0)
    obj = new_armature("Limb%d" % index)
    edit_bones(obj, [
        {"name": "upper", "head": (0, 0, 0), "tail": (0, l1, 0)},
        {"name": "lower", "head": (0, l1, 0),
         "tail": (0, l1 + l2 * math.cos(bend), l2 * math.sin(bend)), "parent": "upper", "connect": True},
    ])
    obj.location = [rng.uniform(-1, 1) for _ in range(3)]
    obj.rotation_euler = Euler([rng.uniform(-math.pi, math.pi) for _ in range(3)])
    s = rng.uniform(0.7, 1.4)
    obj.scale = (s, s, s)
    lower = obj.pose.bones["lower"]
    lower.lock_ik_y = lower.lock_ik_z = True
    bpy.context.view_layer.update()
    L = l1 + l2
    target, pole = add_empty("Target%d" % index), add_empty("Pole%d" % index)
    tkeys, pkeys = [], []
    for f in range(1, FRAMES + 1):
        while True:
            d = Vector([rng.gauss(0, 1) for _ in range(3)])
            if d.length > 1e-3:
                break
        d.normalize()
        dist = abs(l1 - l2) + 0.1 * L + rng.random() * (0.9 * L - abs(l1 - l2) - 0.1 * L)
        tkeys.append((f, obj.matrix_world @ (d * dist)))
        p = Vector([rng.gauss(0, 1) for _ in range(3)]).normalized() * 2.0 * L
        pkeys.append((f, obj.matrix_world @ p))
    key_location(target, tkeys)
    key_location(pole, pkeys)
    con = add_ik(obj, "lower", target, 2, pole_target=pole,
                 pole_angle=rng.uniform(-math.pi, math.pi))
    return obj, target, con, L


def _evaluate(obj, target):
    """Per frame (Blender's evaluation): (elbow, tip, target) in armature space."""
    scene = bpy.context.scene
    out = []
    for f in range(1, FRAMES + 1):
        scene.frame_set(f)
        inv = obj.matrix_world.inverted()
        pbs = obj.pose.bones
        out.append((pbs["lower"].head.copy(), pbs["lower"].tail.copy(),
                    inv @ target.matrix_world.translation))
    return out


def test_baked_hinge_limbs_match_blenders_ik(clean_scene, marey_addon):
    rng = random.Random(20261222)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, FRAMES
    worst_tip, worst_elbow_ratio, worst_blender_miss, worst_control = 0.0, 0.0, 0.0, math.inf
    for i in range(12):
        obj, target, con, L = _limb(rng, i)
        blender = _evaluate(obj, target)
        con.mute = True
        muted = _evaluate(obj, target)
        con.mute = False
        for o in bpy.context.selected_objects:
            o.select_set(False)
        bpy.context.view_layer.objects.active = obj
        obj.select_set(True)
        assert bpy.ops.marey.bake_ik(frame_start=1, frame_end=FRAMES, mute_constraints=True) == {'FINISHED'}
        summary = json.loads(scene["marey_bake_last"])
        assert summary["converged_frames"] == FRAMES
        assert summary["mean_iterations"] == 0.0, "the closed form did not solve these frames"
        assert con.mute
        baked = _evaluate(obj, target)
        for (be, bt, g), (me, mt, _), (ue, ut, _) in zip(blender, baked, muted):
            miss = (bt - g).length / L
            tip = (mt - g).length / L
            elbow = (me - be).length / L
            worst_blender_miss = max(worst_blender_miss, miss)
            worst_tip = max(worst_tip, tip)
            assert tip <= TIP_REL_TOL, "baked tip %.3g of the chain from the target" % tip
            allowed = ELBOW_PER_MISS * miss + ELBOW_FLOOR
            worst_elbow_ratio = max(worst_elbow_ratio, elbow / allowed)
            assert elbow <= allowed, ("elbow %.3g of the chain from Blender's (Blender's tip misses "
                                      "by %.3g)" % (elbow, miss))
            worst_control = min(worst_control, max((ue - be).length, (ut - bt).length) / L)
    print("two-bone limbs: baked tip <= %.2g of the chain; elbow <= %.2f of its allowance; Blender's "
          "own tip miss <= %.2g; unbaked control >= %.2g" % (worst_tip, worst_elbow_ratio,
                                                             worst_blender_miss, worst_control))
    assert worst_control > 1e-2, "the control cannot fail: the muted rest pose is already there"
