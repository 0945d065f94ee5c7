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

Rigify's generated human (tests/blender/rigify_rigs.py), at the core level: the add-on's sampling of
Rigify's chains is branch `sample`'s (RIGIFY_NOTES causes 1, 3, 4), so here the core gets Blender's
own start of each limb (the chain bones' evaluated matrices with the IK muted, drivers on its mute
too) and the IK constraint's target, pole and pole angle, and its closed form is compared with
Blender's live IK (pole on, ik_stretch 0 on the chains: Blender's in-reach stretch is its
iteration's, cause 6) where the target is within reach and Blender's tip within 1e-4.
"""
import json
import math
import random

import bpy
import pytest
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


RIGIFY_FRAMES = range(1, 9)
RIGIFY_CONTROLS = ("hand_ik.L", "hand_ik.R", "foot_ik.L", "foot_ik.R")
# Blender's IK counts as having reached where its tip is this close (issue #9's criterion).
BLENDER_REACHED = 1e-4


def _ik_mute_drivers(rig, bone_names, mute):
    for fc in rig.animation_data.drivers:
        if any(fc.data_path.startswith('pose.bones["%s"].constraints[' % n) for n in bone_names) \
                and fc.data_path.endswith(".mute"):
            fc.mute = mute


def _rigid(m):
    """A pose matrix's rotation (columns normalized) with its translation: a rest for the core."""
    r = m.to_3x3()
    for c in range(3):
        r.col[c] = r.col[c].normalized()
    out = r.to_4x4()
    out.translation = m.translation
    return out


def test_rigify_limbs_closed_form_matches_blenders_ik(clean_scene, marey_addon):
    import _marey
    from array import array
    rigify_rigs = pytest.importorskip("rigify_rigs")
    ok, why = rigify_rigs.rigify_available()
    if not ok:
        pytest.skip(why)
    rig = rigify_rigs.generated_rig("human")
    scene = bpy.context.scene
    limbs = []
    for pb, con in rigify_rigs.limb_ik_constraints(rig):
        if con.pole_target is None:
            continue
        settings = rigify_rigs.limb_settings_bone(rig, pb.name)
        settings["pole_vector"] = True
        limbs.append((pb.name, pb.parent.name, con))
        pb.ik_stretch = pb.parent.ik_stretch = 0.0
    assert len(limbs) == 4
    rng = random.Random(20261222)
    for name in RIGIFY_CONTROLS:
        pb = rig.pose.bones[name]
        to_local = pb.bone.matrix_local.to_3x3().inverted()
        for f in RIGIFY_FRAMES:
            pb.location = to_local @ Vector([rng.uniform(-0.03, 0.03) for _ in range(3)])
            pb.keyframe_insert("location", frame=f)
    pbs = rig.pose.bones
    blender = {}
    for f in RIGIFY_FRAMES:
        scene.frame_set(f)
        for lower, upper, con in limbs:
            assert not con.mute, "the pole IK is not live"
            blender[f, lower] = (pbs[lower].head.copy(), pbs[lower].tail.copy(),
                                 pbs[con.subtarget].head.copy(), pbs[con.pole_subtarget].head.copy())
    _ik_mute_drivers(rig, [lw for lw, _, _ in limbs], True)
    for pb, con in rigify_rigs.limb_ik_constraints(rig):
        con.mute = True
    worst_tip, worst_ratio, compared, skipped = 0.0, 0.0, 0, 0
    for f in RIGIFY_FRAMES:
        scene.frame_set(f)
        for lower, upper, con in limbs:
            be, bt, g, p = blender[f, lower]
            m1, m2 = pbs[upper].matrix, pbs[lower].matrix
            rest = [x for m in (_rigid(m1), _rigid(m2)) for row in m for x in row]
            lengths = [rig.data.bones[upper].length * m1.col[1].to_3d().length,
                       rig.data.bones[lower].length * m2.col[1].to_3d().length]
            L = sum(lengths)
            sk = _marey.Skeleton([-1, 0], array('d', rest), lengths, connected=[False, True])
            sk.set_joint(0, "spherical")
            sk.set_joint(1, "spherical", lock=(pbs[lower].lock_ik_x, pbs[lower].lock_ik_y,
                                                pbs[lower].lock_ik_z))
            ik = sk.ik([{"bone": 1, "chain": 2, "pole": True, "pole_angle": con.pole_angle}])
            assert ik.analytic_goals == (0,)
            r = ik.solve(array('d', list(g) + [1.0, 0.0, 0.0, 0.0] + list(p)))
            mats = sk.fk(r.pose)
            # in Python floats (double): mathutils computes in float32
            e = [mats[16 + 4 * k + 3] for k in range(3)]
            tip = [mats[16 + 4 * k + 3] + lengths[1] * mats[16 + 4 * k + 1] for k in range(3)]
            miss = (bt - g).length / L
            reachable = (g - m1.translation).length < L * (1.0 - 1e-3)
            if not (reachable and miss <= BLENDER_REACHED):
                skipped += 1
                continue
            compared += 1
            assert r.iterations == 0 and r.converged
            worst_tip = max(worst_tip, math.dist(tip, g) / L)
            elbow = math.dist(e, be) / L
            allowed = ELBOW_PER_MISS * miss + ELBOW_FLOOR
            worst_ratio = max(worst_ratio, elbow / allowed)
            assert elbow <= allowed, ("frame %d %s: elbow %.3g of the chain from Blender's (its tip "
                                      "misses by %.3g)" % (f, lower, elbow, miss))
    print("Rigify human limbs: %d limb-frames compared (%d out of reach or Blender short), closed-form "
          "tip <= %.2g of the chain, elbow <= %.2f of its allowance" % (compared, skipped, worst_tip,
                                                                     worst_ratio))
    assert compared >= len(limbs) * len(RIGIFY_FRAMES) // 3
    assert worst_tip <= 1e-12
