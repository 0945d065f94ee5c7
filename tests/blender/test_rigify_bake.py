# SPDX-License-Identifier: GPL-3.0-or-later
"""marey.bake_ik on Rigify's generated rigs (issue #9), checked by Blender's own evaluation.

Rigify's metarigs (human, basic_human, bird, basic_quadruped) are generated headlessly once per
process (rigify_rigs.py: ~4 s each) and appended fresh for every test. The limbs' IK controls are
keyed at the issue's random offsets (x, y in [-A, A], z in [-2A/3, A], A = 0.12, 20 frames),
then baked with the rig's own IK constraints as goals, pole switch off and on. The oracle is
Blender: its own IK on the same frames (drivers live) says where it reaches (tip within
BLENDER_REACH of the chain), and its evaluation of the baked curves with the IK constraints and
the drivers on their mute/influence muted must then put the tips on target within TIP_REL of
the chain, and the elbows/knees in the plane Blender's pole gives them (PLANE_DEG beyond
Blender's own angle). Nothing else of the rig's animation may change, and the baked pose must
survive a frame_set, a save and a reload.

The pole planes: ik.c without the post-solve pole turn (cause 5, branch core) and the two-bone
closed form on the Rigify limbs (ik_analytic.c: their MCH-forearm_ik/MCH-shin_ik are not connected,
their heads at the upper bone's tail, which the closed form now takes as Blender's IK does) put the
elbows and knees in Blender's pole plane (measured 0 deg beyond Blender's on all three rigs).
The tips where Blender reaches depend on nothing else (cause 1 is this branch's evaluated
ancestors; Blender only reaches within 1e-4 where no stretch is needed). The quadruped legs are
solved tree by tree (test_rigify_quadruped_legs_tree_by_tree).
"""
import json
import math
import os
import random
import tempfile

import bpy
import pytest
from mathutils import Vector

import rigify_rigs
from fcurve_snapshot import snapshot
from rigs import marey_modules

FRAMES = list(range(1, 21))
AMPLITUDE = 0.12          # the offsets: x, y in [-A, A], z in [-2A/3, A]
SEED = 20261222
# Issue #9's acceptance: where Blender's own IK ends within BLENDER_REACH of the chain length,
# Blender's evaluation of the baked curves is within TIP_REL of it; the middle joint is in
# Blender's pole plane within PLANE_DEG beyond Blender's own angle to it.
BLENDER_REACH = 1e-4
TIP_REL = 1e-5
PLANE_DEG = 0.05
KINDS = ("human", "basic_human", "bird")
# the quadruped legs: three stacked 2-bone IK chains a leg, solved tree by tree (goals.ik_trees)
TIP_KINDS = KINDS


@pytest.fixture
def rigify(clean_scene, marey_addon):
    ok, why = rigify_rigs.rigify_available()
    if not ok:  # e.g. a Blender where Rigify moved to the extensions platform
        pytest.skip(why)
    try:
        rigify_rigs.enable_rigify()
    except RuntimeError as err:
        pytest.skip(str(err))
    return marey_addon


Limb, limbs_of = rigify_rigs.Limb, rigify_rigs.limbs_of


def ik_drivers(rig, limbs):
    """Every driver writing a limb IK constraint's mute or influence."""
    prefixes = tuple('pose.bones["%s"].constraints[' % lb.ik_bone for lb in limbs)
    return [fc for fc in rig.animation_data.drivers
            if fc.data_path.startswith(prefixes) and fc.data_path.endswith((".mute", ".influence"))]


def mute_all_ik(rig, limbs):
    """The oracle's setting: every limb IK constraint and every driver on their mute/influence
    muted, so Blender evaluates only the curves."""
    for fc in ik_drivers(rig, limbs):
        fc.mute = True
    for lb in limbs:
        for c in lb.cons:
            rig.pose.bones[lb.ik_bone].constraints[c].mute = True


def set_pole(rig, limbs, on):
    for lb in limbs:
        if lb.settings is not None and "pole_vector" in rig.pose.bones[lb.settings]:
            rig.pose.bones[lb.settings]["pole_vector"] = bool(on)


def animate(rig, seed=SEED, amplitude=AMPLITUDE):
    """Key the IK controls at seeded random armature-space offsets from rest; also key one bone
    nothing solves (the torso) and a custom property, the "rest of the animation"."""
    rng = random.Random(seed)
    for name in rigify_rigs.ik_controls(rig):
        pb = rig.pose.bones[name]
        to_local = pb.bone.matrix_local.to_3x3().inverted()
        for f in FRAMES:
            off = Vector((rng.uniform(-amplitude, amplitude), rng.uniform(-amplitude, amplitude),
                          rng.uniform(-2.0 * amplitude / 3.0, amplitude)))
            pb.location = to_local @ off
            pb.keyframe_insert("location", frame=f)
    torso = rig.pose.bones.get("torso")
    if torso is not None:
        for f in (1, 10, 20):
            torso.location = (0.0, 0.01 * f / 20.0, 0.0)
            torso.keyframe_insert("location", frame=f)
    rig["marey_test_prop"] = 0.0
    for f in (1, 20):
        rig["marey_test_prop"] = float(f)
        rig.keyframe_insert('["marey_test_prop"]', frame=f)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = FRAMES[0], FRAMES[-1]
    scene.frame_set(FRAMES[0])


def evaluate(rig, limbs):
    """Per frame and limb, as Blender evaluates now: (tip, target, elbow, root, pole)."""
    return rigify_rigs.evaluate(rig, limbs, FRAMES)


def pole_angle(tip, elbow, root, pole):
    """Degrees between the elbow and the pole seen along the root->tip line."""
    axis = (tip - root).normalized()
    e = (elbow - root) - axis * (elbow - root).dot(axis)
    p = (pole - root) - axis * (pole - root).dot(axis)
    if e.length == 0.0 or p.length == 0.0:
        return 0.0
    return math.degrees(e.angle(p))


def bake_rigify(kind, pole, marey):
    """A fresh rig of `kind`, animated, Blender's reference, then the bake with defaults.
    Returns (rig, limbs, reference, bake summary, F-curve snapshot before the bake)."""
    rig = rigify_rigs.generated_rig(kind)
    limbs = limbs_of(rig)
    set_pole(rig, limbs, pole)
    animate(rig)
    ref = evaluate(rig, limbs)
    before = snapshot(marey_modules(marey).anim.fcurves(rig))
    bpy.context.view_layer.objects.active = rig
    assert bpy.ops.marey.bake_ik(frame_start=FRAMES[0], frame_end=FRAMES[-1]) == {'FINISHED'}
    summary = json.loads(bpy.context.scene["marey_bake_last"])
    return rig, limbs, ref, summary, before


def reached(ref, limbs):
    """[(frame index, limb index)] where Blender's own IK ends within BLENDER_REACH."""
    return [(k, j) for k, row in enumerate(ref) for j, (t, g, _, _, _) in enumerate(row)
            if (t - g).length <= BLENDER_REACH * limbs[j].length]


@pytest.mark.parametrize("pole", [False, True], ids=["pole_off", "pole_on"])
@pytest.mark.parametrize("kind", TIP_KINDS)
def test_rigify_bake_tips_on_target_where_blender_reaches(rigify, kind, pole):
    rig, limbs, ref, summary, before = bake_rigify(kind, pole, rigify)
    # cause 4: sampling mutes the IK (the dependency walk finds no real dependency)
    assert summary["sampling"]["unmuted_because"] is None
    assert summary["sampling"]["muted"] >= len(limbs)
    # cause 1: the chains' constrained ancestors (swing bones...) sampled from Blender's evaluation
    assert summary["sampling"]["evaluated_ancestors"] > 0
    mute_all_ik(rig, limbs)
    ev = evaluate(rig, limbs)
    where = reached(ref, limbs)
    assert where, "Blender's IK reaches on no limb-frame: nothing to test"
    worst = max((ev[k][j][0] - ev[k][j][1]).length / limbs[j].length for k, j in where)
    print("%s pole %s: baked tip where Blender reaches (%d limb-frames): max %.3g of the chain"
          % (kind, "on" if pole else "off", len(where), worst))
    assert worst <= TIP_REL
    # nothing of the rest of the animation lost: every curve marey does not own is unchanged
    after = snapshot(marey_modules(rigify).anim.fcurves(rig))
    written = tuple('pose.bones["%s"].' % n for n in summary["bones"])
    for key, entry in before.items():
        if not key[0].startswith(written):
            assert after.get(key) == entry, key
    assert ('["marey_test_prop"]', 0) in after


@pytest.mark.parametrize("kind", KINDS)
def test_rigify_bake_pole_planes_as_blenders(rigify, kind):
    rig, limbs, ref, summary, _ = bake_rigify(kind, True, rigify)
    # issue #9 item 6: Rigify's limbs are solved by the closed form (no iteration on any frame)
    assert summary["mean_iterations"] == 0, summary["mean_iterations"]
    mute_all_ik(rig, limbs)
    ev = evaluate(rig, limbs)
    worst = 0.0
    for k, j in reached(ref, limbs):
        if limbs[j].pole is None:
            continue
        tip, _, elbow, root, pole = ref[k][j]
        blender = pole_angle(tip, elbow, root, pole)
        tip, _, elbow, root, pole = ev[k][j]
        worst = max(worst, pole_angle(tip, elbow, root, pole) - blender)
    print("%s: baked elbow plane beyond Blender's: max %.3g deg" % (kind, worst))
    assert worst <= PLANE_DEG


def test_rigify_solve_ik_tree_by_tree_on_target_and_in_the_pole_plane(rigify):
    # marey.solve_ik solves the IK trees one after another as the bake does
    # (goals.solve_trees_once); on Rigify's limbs (four trees, one limb each) it is the closed
    # form: at every frame where Blender's own IK reaches, the tip is on target and the elbow in
    # Blender's pole plane, as Blender then evaluates the written pose with the IK muted.
    rig = rigify_rigs.generated_rig("human")
    limbs = limbs_of(rig)
    set_pole(rig, limbs, True)
    animate(rig)
    ref = evaluate(rig, limbs)
    bpy.context.view_layer.objects.active = rig
    scene = bpy.context.scene
    where = reached(ref, limbs)
    frames = sorted({k for k, _ in where})[:6]
    assert frames
    worst_tip = worst_plane = 0.0
    for k in frames:
        scene.frame_set(FRAMES[k])
        assert bpy.ops.marey.solve_ik() == {'FINISHED'}
        mute_all_ik(rig, limbs)
        bpy.context.view_layer.update()
        pbs = rig.pose.bones
        for j in [j for k2, j in where if k2 == k]:
            lb = limbs[j]
            tip, target = pbs[lb.chain[0]].tail, pbs[lb.target].head
            worst_tip = max(worst_tip, (tip - target).length / lb.length)
            plane = pole_angle(tip, pbs[lb.chain[0]].head, pbs[lb.chain[-1]].head,
                               pbs[lb.pole].head)
            worst_plane = max(worst_plane, plane - pole_angle(*[ref[k][j][i] for i in (0, 2, 3, 4)]))
    print("solve_ik on %d frames: tip max %.3g of the chain, elbow plane beyond Blender's %.3g deg"
          % (len(frames), worst_tip, worst_plane))
    assert worst_tip <= TIP_REL
    assert worst_plane <= PLANE_DEG


def test_rigify_bake_stays_muted_after_frame_set_save_and_reload(rigify):
    rig, limbs, ref, summary, _ = bake_rigify("human", True, rigify)
    goals = summary["goals"]
    name = rig.name
    scene = bpy.context.scene
    # cause 3: the drivers on the solved IK's mute were muted with it, so a frame_set keeps it off
    scene.frame_set(7)
    solved = [(pb.name, c.name) for pb in rig.pose.bones for c in pb.constraints
              if c.type == 'IK' and not c.mute]
    assert solved == []
    muted_drivers = [fc for fc in ik_drivers(rig, limbs) if fc.mute]
    assert len(muted_drivers) >= goals
    assert len(rig.get("marey_muted_drivers", ())) == len(muted_drivers)
    assert any("switch no longer acts" in n for n in summary["notes"])
    shown = evaluate(rig, limbs)
    mute_all_ik(rig, limbs)  # the oracle's setting: nothing changes, the bake already showed
    oracle = evaluate(rig, limbs)
    for r1, r2 in zip(shown, oracle):
        for a, b in zip(r1, r2):
            assert (a[0] - b[0]).length == 0.0
    path = os.path.join(tempfile.mkdtemp(prefix="marey_rigify_"), "baked.blend")
    # the oracle's extra mutes undone again: what is saved is what the bake left
    for fc in ik_drivers(rig, limbs):
        fc.mute = fc.data_path + "\t%d" % fc.array_index in set(rig.get("marey_muted_drivers", ()))
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    rig = bpy.data.objects[name]
    again = evaluate(rig, limbs)
    for r1, r2 in zip(shown, again):
        for a, b in zip(r1, r2):
            assert (a[0] - b[0]).length <= 1e-7 * max(lb.length for lb in limbs)


def test_rigify_failed_bake_restores_the_drivers_it_muted(rigify, monkeypatch):
    # The write fails after the drivers on the IK's mute were muted (in the constraints' record):
    # the transaction puts back every driver's and constraint's mute flag and both records.
    m = marey_modules(rigify)
    rig = rigify_rigs.generated_rig("human")
    limbs = limbs_of(rig)
    animate(rig)
    flags = {(fc.data_path, fc.array_index): fc.mute for fc in ik_drivers(rig, limbs)}
    cons = {(lb.ik_bone, c): rig.pose.bones[lb.ik_bone].constraints[c].mute
            for lb in limbs for c in lb.cons}
    muted_before = []
    original = m.goals.constraint_key

    def failing(bone_name, con):
        muted = sum(fc.mute for fc in ik_drivers(rig, limbs))
        if muted == sum(flags.values()):  # reading the goals (_prepare): not yet
            return original(bone_name, con)
        muted_before.append(muted)
        raise RuntimeError("deliberate failure while muting")

    monkeypatch.setattr(m.goals, "constraint_key", failing)
    with pytest.raises(RuntimeError, match="deliberate failure"):
        bpy.ops.marey.bake_ik(frame_start=FRAMES[0], frame_end=FRAMES[-1])
    assert muted_before and muted_before[0] > sum(flags.values())  # it had muted drivers
    assert {(fc.data_path, fc.array_index): fc.mute for fc in ik_drivers(rig, limbs)} == flags
    assert {(lb.ik_bone, c): rig.pose.bones[lb.ik_bone].constraints[c].mute
            for lb in limbs for c in lb.cons} == cons
    assert "marey_muted_drivers" not in rig and "marey_muted_ik" not in rig


def test_rigify_sampling_mutes_ik_and_drivers_and_restores_them(rigify):
    m = marey_modules(rigify)
    rig = rigify_rigs.generated_rig("human")
    limbs = limbs_of(rig)
    animate(rig)
    r = m.rig.Rig(rig)
    goals = m.goals.constraint_goals(r)
    cons, reason = m.sampling.sampling_plan(r, goals,
                                            m.sampling.constrained_ancestors(r, goals))
    assert reason is None and len(cons) == len(goals) and all(c.type == 'IK' for c in cons)
    drivers = ik_drivers(rig, limbs)
    before = [(fc.data_path, fc.mute) for fc in drivers]
    seen = []

    def during(scene, *args):
        seen.append(all(c.mute for c in cons))

    bpy.app.handlers.frame_change_post.append(during)
    try:
        with m.sampling.muted(cons):
            bpy.context.scene.frame_set(3)
            mine = set(c.path_from_id() for c in cons)
            assert all(fc.mute for fc in drivers if fc.data_path.rsplit(".", 1)[0] in mine)
    finally:
        bpy.app.handlers.frame_change_post.remove(during)
    assert seen and all(seen)   # a live driver would have unmuted them at the frame_set
    assert [(fc.data_path, fc.mute) for fc in drivers] == before
    assert not any(c.mute for c in cons)


@pytest.mark.parametrize("how", ["pole_parented_to_chain", "target_driven_by_chain"])
def test_rigify_real_dependency_keeps_the_ik_live(rigify, how):
    m = marey_modules(rigify)
    rig = rigify_rigs.generated_rig("human")
    limbs = limbs_of(rig)
    arm = next(lb for lb in limbs if "forearm" in lb.ik_bone and lb.ik_bone.endswith(".L"))
    con = rig.pose.bones[arm.ik_bone].constraints[arm.cons[0]]
    if how == "pole_parented_to_chain":
        empty = bpy.data.objects.new("pole_on_chain", None)
        bpy.context.scene.collection.objects.link(empty)
        empty.parent, empty.parent_type, empty.parent_bone = rig, 'BONE', arm.chain[0]
        con.pole_target = empty
    else:
        fc = rig.pose.bones[con.subtarget].driver_add("location", 0)
        var = fc.driver.variables.new()
        var.type = 'TRANSFORMS'
        var.targets[0].id = rig
        var.targets[0].bone_target = arm.chain[-1]
        var.targets[0].transform_type = 'ROT_X'
        fc.driver.expression = var.name
    r = m.rig.Rig(rig)
    goals = m.goals.constraint_goals(r)
    cons, reason = m.sampling.sampling_plan(r, goals, m.sampling.constrained_ancestors(r, goals))
    assert cons == [] and "depends on the bones the IK moves" in reason


@pytest.mark.parametrize("where", ["after", "before", "scale"])
def test_constraints_on_the_chain_as_blender_does_or_a_warning(clean_scene, marey_addon, where):
    # A Limit Rotation on the IK bone, after or before the IK in its stack: Blender's IK
    # overrides it (its IK result is the same with it muted: checked below), so the bake mutes it
    # with the IK and Blender's evaluation of the bake is its own IK rig's. A Copy Scale (Blender's
    # IK keeps part of it): the bake warns that marey cannot reproduce it exactly.
    from rigs import add_empty, add_ik, chain_rig, key_location
    obj = chain_rig(3)
    target = add_empty("target", (0.6, 0.2, 2.2))
    key_location(target, [(1, (0.6, 0.2, 2.2)), (10, (-0.5, 0.4, 2.0))])
    # a pole and a hinge middle joint: one solution, so marey's IK is Blender's
    pole = add_empty("pole", (2.0, 0.0, 1.6))
    con = add_ik(obj, "b02", target, 2, pole_target=pole)
    obj.pose.bones["b02"].lock_ik_y = obj.pose.bones["b02"].lock_ik_z = True
    if where == "scale":
        other = obj.pose.bones["b01"].constraints.new('COPY_SCALE')
        other.target, other.subtarget = obj, "b00"
    else:
        other = obj.pose.bones["b02"].constraints.new('LIMIT_ROTATION')
        other.use_limit_x, other.min_x, other.max_x = True, -0.2, 0.2
        other.owner_space = 'LOCAL'
        if where == "before":
            obj.pose.bones["b02"].constraints.move(1, 0)
    scene = bpy.context.scene
    frames = range(1, 11)
    length = sum(obj.data.bones[n].length for n in ("b01", "b02"))

    def tips():
        out = []
        for f in frames:
            scene.frame_set(f)
            out.append(obj.pose.bones["b02"].tail.copy())
        return out

    goals = []
    for f in frames:
        scene.frame_set(f)
        goals.append(obj.matrix_world.inverted() @ target.matrix_world.translation)
    ref = tips()
    if where != "scale":
        other.mute = True   # the claim: Blender's IK result does not depend on it
        assert max((a - b).length for a, b in zip(tips(), ref)) <= 1e-6 * length
        other.mute = False
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.marey.bake_ik(frame_start=1, frame_end=10) == {'FINISHED'}
    notes = json.loads(scene["marey_bake_last"])["notes"]
    if where == "scale":
        assert any(n.startswith("WARNING") and "COPY_SCALE" in n for n in notes)
        assert not other.mute
        return
    assert any("overrides the rotation" in n and "LIMIT_ROTATION" in n for n in notes)
    assert con.mute and other.mute
    where = [k for k, (r, g) in enumerate(zip(ref, goals)) if (r - g).length <= BLENDER_REACH * length]
    assert where
    baked = tips()
    assert max((baked[k] - goals[k]).length / length for k in where) <= TIP_REL


@pytest.mark.parametrize("pole", [False, True], ids=["pole_off", "pole_on"])
def test_rigify_quadruped_legs_tree_by_tree(rigify, pole):
    # basic_quadruped: per leg three 2-bone IK chains (thigh_ik2+shin_ik2 under the thigh control,
    # shin_ik3+foot_ik3 under thigh_ik2, thigh_ik+shin_ik whose target follows the foot that the
    # lowest chain moves). Blender solves them one after another; the bake does too (goals.ik_trees,
    # sampling.TreeResampler: the thigh chain's target read again with marey's own solution of the
    # chains it follows). The chains whose bones carry a constraint marey cannot reproduce (Rigify's
    # Copy Scale on MCH-shin_ik3, which cancels the stretch inherited from MCH-thigh_ik2) are
    # named by the report's WARNING; every other chain must be on target where Blender reaches.
    rig, limbs, ref, summary, before = bake_rigify("basic_quadruped", pole, rigify)
    # a real dependency (a target under a bone another chain moves): the IK stays live
    assert "depends on the bones the IK moves" in summary["sampling"]["unmuted_because"]
    warning = " ".join(n for n in summary["notes"] if n.startswith("WARNING"))
    mute_all_ik(rig, limbs)
    ev = evaluate(rig, limbs)
    checked = 0
    for j, lb in enumerate(limbs):
        where = [k for k, j2 in reached(ref, limbs) if j2 == j]
        if not where:
            continue
        worst = max((ev[k][j][0] - ev[k][j][1]).length / lb.length for k in where)
        warned = any("'%s'" % b in warning for b in lb.chain)
        print("%s: %d limb-frames, baked tip max %.3g of the chain%s"
              % (lb.ik_bone, len(where), worst, " (warned)" if warned else ""))
        if not warned:
            assert worst <= TIP_REL, lb.ik_bone
            checked += 1
    assert checked >= 6   # the thigh chains and the thigh_ik2 chains of all four legs


def _driver(obj, path, index, var_type, target_bone="", prop_path=""):
    fc = obj.driver_add(path, index) if index is not None else obj.driver_add(path)
    var = fc.driver.variables.new()
    var.type = var_type
    var.targets[0].id = obj
    if var_type == 'SINGLE_PROP':
        var.targets[0].data_path = prop_path
    else:
        var.targets[0].bone_target = target_bone
        var.targets[0].transform_type = 'ROT_X'
    fc.driver.expression = "0.0 * " + var.name
    return fc


@pytest.mark.parametrize("case,mutes", [
    ("prop_switch", True),          # a driver reading a pose bone's custom property (Rigify's)
    ("finger_reads_chain", True),   # a driver on a bone nothing samples reading the chain
    ("sampled_reads_chain", False),  # a driver on a sampled ancestor reading the chain
    ("prop_driven_by_chain", False),  # the switch property itself driven from the chain
])
def test_dependency_walk_judges_drivers_as_rigify_needs(clean_scene, marey_addon, case, mutes):
    # Cause 4's three over-approximations on a plain rig: b00-b02 chain (IK on b02, 2 bones,
    # target bone 'ctrl'), 'finger' under b02 (moved, not sampled), b00 a sampled ancestor.
    from rigs import add_ik, chain_rig, edit_bones
    m = marey_modules(marey_addon)
    obj = chain_rig(3)
    edit_bones(obj, [{"name": "ctrl", "head": (0.8, 0.0, 2.0), "tail": (0.8, 0.0, 2.3)},
                     {"name": "finger", "head": (0.3, 0.0, 3.0), "tail": (0.3, 0.0, 3.3),
                      "parent": "b02"}])
    add_ik(obj, "b02", obj, 2, subtarget="ctrl")
    obj.pose.bones["b00"]["switch"] = 1.0
    switch = 'pose.bones["b00"]["switch"]'
    if case == "prop_switch":
        _driver(obj, 'pose.bones["ctrl"].location', 0, 'SINGLE_PROP', prop_path=switch)
    elif case == "finger_reads_chain":
        _driver(obj, 'pose.bones["finger"].rotation_euler', 0, 'TRANSFORMS', "b02")
    elif case == "sampled_reads_chain":
        _driver(obj, 'pose.bones["b00"].location', 0, 'TRANSFORMS', "b02")
    else:
        _driver(obj, switch, None, 'TRANSFORMS', "b02")
        _driver(obj, 'pose.bones["ctrl"].location', 0, 'SINGLE_PROP', prop_path=switch)
    r = m.rig.Rig(obj)
    goals = m.goals.constraint_goals(r)
    cons, reason = m.sampling.sampling_plan(r, goals, m.sampling.constrained_ancestors(r, goals))
    if mutes:
        assert reason is None and any(c.type == 'IK' for c in cons)
    else:
        assert cons == [] and "the bones the IK moves" in reason


def test_rigify_bake_undo_restores_the_drivers_and_constraints(rigify):
    # Blender's undo (the operator's UNDO step) puts back the drivers' and constraints' mute
    # flags marey changed, and both records.
    rig = rigify_rigs.generated_rig("human")
    limbs = limbs_of(rig)
    animate(rig)
    name = rig.name
    flags = {(fc.data_path, fc.array_index): fc.mute for fc in ik_drivers(rig, limbs)}
    cons = {(lb.ik_bone, c): rig.pose.bones[lb.ik_bone].constraints[c].mute
            for lb in limbs for c in lb.cons}
    bpy.ops.ed.undo_push(message="before the bake")
    assert bpy.ops.marey.bake_ik('EXEC_DEFAULT', True, frame_start=FRAMES[0],
                                 frame_end=FRAMES[-1]) == {'FINISHED'}
    rig = bpy.data.objects[name]
    assert {(fc.data_path, fc.array_index): fc.mute for fc in ik_drivers(rig, limbs)} != flags
    bpy.ops.ed.undo()
    rig = bpy.data.objects[name]
    assert {(fc.data_path, fc.array_index): fc.mute for fc in ik_drivers(rig, limbs)} == flags
    assert {(lb.ik_bone, c): rig.pose.bones[lb.ik_bone].constraints[c].mute
            for lb in limbs for c in lb.cons} == cons
    assert "marey_muted_drivers" not in rig and "marey_muted_ik" not in rig
