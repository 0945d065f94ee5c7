# SPDX-License-Identifier: GPL-3.0-or-later
"""Stretch as Blender does it (issue #9 item 3), checked by Blender's own evaluation.

test_rigify_bake.py checks the tips only where Blender's own IK ends within 1e-4 of the chain,
which leaves out every frame whose target needs stretch. Here the frames that need it are the
point: Rigify's human (rigify_rigs.py), its four IK controls keyed at the issue's offsets
(x, y in [-A, A], z in [-2A/3, A], A = 0.12, 20 frames), many targets beyond the chains'
unstretched reach (counted and printed). The oracle is Blender's evaluation of the baked curves
with every limb IK constraint and the drivers on their mute/influence muted (mute_all_ik), and
Blender's own IK where the expected result is Blender's (no stretch, plain chain).

Blender's IK stretch (the legacy solver) acts on a chain bone when its constraint has use_stretch
and the bone ik_stretch > 0, and has no upper bound on the factor: with stretch every target at a
distance >= |len1 - len2| from the root is reachable, so "where the chain can reach" is every
limb-frame of these rigs (their upper and lower bones are nearly equally long). Rigify's IK
Stretch switch (IK_Stretch on the limb's settings bone) acts only through a Limit Distance on the
target (influence 1 - IK_Stretch, distance 1.035 x the chain, RIGIFY_NOTES), and marey samples
the target as Blender evaluates it, limit applied.

Blender's IK scales a stretched bone uniformly and divides that factor out of its chain child
(skeleton.h, stretch DOF); marey's core does the same, so a moving child of a stretching bone
needs its scale keyed even when it does not stretch itself (ik_stretch 0): the bake and
solve_ik write it (operators._prepare; before, Blender's evaluation stretched that child with its
parent: 0.184 of the chain on Rigify's forearm, 0.302 on a plain chain).

Where marey and Blender differ by design (printed, not asserted): the split of the stretch
between the bones. The closed form stretches both bones of a limb by one factor; Blender's
iteration adds about the same LENGTH to each (its stretch DOFs are translations of equal
stiffness) and also stretches inside reach (RIGIFY_NOTES cause 6). Tips agree, elbows do not.
"""
import json
import math

import bpy
import pytest
from mathutils import Vector

import rigify_rigs
from fcurve_snapshot import fcurves_of, find_fcurve, snapshot
from rigs import add_empty, add_ik, edit_bones, key_location, new_armature
from test_rigify_bake import FRAMES, TIP_REL, animate, limbs_of, mute_all_ik, rigify  # noqa: F401

# Rigify's default: the limbs stretch (the Limit Distance on the target is off).
STRETCH_PROP = "IK_Stretch"
# Blender's pose matrices are float32: a bone's evaluated length over its rest length carries
# a few ulps (2^-23 = 1.2e-7) of error.
FLOAT32_LENGTH = 1e-6
# A target counts as held by the Limit Distance when it moved by more than this (of the chain)
# from where the control alone puts it: float32 positions agree to ~1e-7 otherwise.
MOVED_REL = 1e-6


def scale_paths(rig):
    """{bone name: set of indices} of the rig's scale F-curves."""
    out = {}
    for fc in fcurves_of(rig) or ():
        if fc.data_path.startswith('pose.bones["') and fc.data_path.endswith('"].scale'):
            out.setdefault(fc.data_path.split('"')[1], set()).add(fc.array_index)
    return out


def state(rig, limbs):
    """Per frame and limb, as Blender evaluates now: tip, target, root head, the chain bones'
    evaluated length ratios (root first) and their basis scale."""
    scene = bpy.context.scene
    out = []
    for f in FRAMES:
        scene.frame_set(f)
        row = []
        pbs = rig.pose.bones
        for lb in limbs:
            chain = [pbs[n] for n in reversed(lb.chain)]
            row.append({
                "tip": pbs[lb.chain[0]].tail.copy(), "target": pbs[lb.target].head.copy(),
                "root": chain[0].head.copy(), "elbow": chain[1].head.copy(),
                "ratio": [(pb.tail - pb.head).length / pb.bone.length for pb in chain],
                "scale": [tuple(pb.scale) for pb in chain]})
        out.append(row)
    return out


def keyed_value(rig, bone, index, frame):
    """The value of the bone's scale F-curve `index` at `frame` as the F-curve evaluates it."""
    return find_fcurve(rig, 'pose.bones["%s"].scale' % bone, index).evaluate(frame)


def bake(rig):
    bpy.context.view_layer.objects.active = rig
    assert bpy.ops.marey.bake_ik(frame_start=FRAMES[0], frame_end=FRAMES[-1]) == {'FINISHED'}
    return json.loads(bpy.context.scene["marey_bake_last"])


def rel_tip(s, lb):
    return (s["tip"] - s["target"]).length / lb.length


def reach(rig, lb):
    """(rest lengths root first, unstretched reach)."""
    lens = [rig.data.bones[n].length for n in reversed(lb.chain)]
    return lens, sum(lens)


@pytest.fixture
def human(rigify):
    rig = rigify_rigs.generated_rig("human")
    limbs = limbs_of(rig)
    return rig, limbs


# The animator's own scale on one stretching chain root (left upper arm): keyed 1.0 at the first
# frame and USER_SCALE after the baked range, so inside the range it varies and Blender's IK
# stretches from it; the key after the range must survive the bake.
USER_SCALE_BONE = "upper_arm_ik.L"
USER_SCALE = 1.2
USER_SCALE_AFTER = 30


def test_rigify_stretch_tips_on_target_beyond_reach(human):
    rig, limbs = human
    animate(rig)
    user = rig.pose.bones[USER_SCALE_BONE]
    for f, v in ((FRAMES[0], 1.0), (USER_SCALE_AFTER, USER_SCALE)):
        user.scale = (v, v, v)
        user.keyframe_insert("scale", frame=f)
    user_scale = [keyed_value(rig, USER_SCALE_BONE, 1, f) for f in FRAMES]
    before = snapshot(fcurves_of(rig))
    scales_before = scale_paths(rig)
    summary = bake(rig)
    after = snapshot(fcurves_of(rig))
    mute_all_ik(rig, limbs)
    ev = state(rig, limbs)
    beyond, worst_in, worst_out, worst_kept, ratios = 0, 0.0, 0.0, 0.0, []
    for k, row in enumerate(ev):
        for lb, s in zip(limbs, row):
            lens, L = reach(rig, lb)
            # the unstretched reach: the rest lengths times the animator's scale of the root
            # (the middle bone inherits it)
            rigid = L * (user_scale[k] if USER_SCALE_BONE in lb.chain else 1.0)
            d = (s["target"] - s["root"]).length
            e = rel_tip(s, lb)
            if d > rigid:
                beyond += 1
                worst_out = max(worst_out, e)
                ratios.append(d / rigid)
            else:
                worst_in = max(worst_in, e)
                # nothing to stretch: the root keeps the animator's scale (1 or USER_SCALE's
                # curve), the middle bone its own
                kept = rigid / L
                worst_kept = max(worst_kept, abs(s["ratio"][0] - kept), abs(s["ratio"][1] - kept))
            assert d >= abs(lens[0] - lens[1])  # reachable with stretch
    print("human: %d of %d limb-frames beyond the unstretched reach (d/reach up to %.3f); baked "
          "tip max %.3g of the chain beyond, %.3g within"
          % (beyond, len(ev) * len(limbs), max(ratios, default=1.0), worst_out, worst_in))
    print("within reach the bones' length ratios are the animator's scale within %.3g" % worst_kept)
    assert beyond >= 10
    assert worst_out <= TIP_REL and worst_in <= TIP_REL
    assert worst_kept <= FLOAT32_LENGTH
    # scale curves exactly on the chain bones that stretch
    stretching = {n for lb in limbs for n in lb.chain
                  if rig.pose.bones[n].ik_stretch > 0.0
                  and any(rig.pose.bones[lb.ik_bone].constraints[c].use_stretch for c in lb.cons)}
    new = {b for b, ix in scale_paths(rig).items() if ix - scales_before.get(b, set())}
    print("scale curves written on %s; stretching bones %s"
          % (sorted(new | set(scales_before)), sorted(stretching)))
    assert new | set(scales_before) == stretching
    # nothing else of the action changed; the animator's scale key after the range kept as it was
    owned = tuple('pose.bones["%s"].%s' % (n, ch) for n in summary["bones"]
                  for ch in ("rotation_", "scale"))
    for key, entry in before.items():
        if not key[0].startswith(owned):
            assert after.get(key) == entry, key
    for c in range(3):
        key = ('pose.bones["%s"].scale' % USER_SCALE_BONE, c)
        assert [kp for kp in after[key]["keys"] if kp["co"][0] > FRAMES[-1]] == \
            [kp for kp in before[key]["keys"] if kp["co"][0] > FRAMES[-1]]
        assert len(after[key]["keys"]) == len(FRAMES) + 1
    # Blender's evaluation of the scale curves is what the bake keyed, and it is the stretch the
    # tips show: each chain bone's evaluated length over its rest length
    worst_key, worst_len, factors = 0.0, 0.0, []
    for k, f in enumerate(FRAMES):
        for lb, s in zip(limbs, ev[k]):
            for b, name in enumerate(reversed(lb.chain)):
                keyed = [keyed_value(rig, name, c, f) for c in range(3)]
                worst_key = max(worst_key, max(abs(a - b2) for a, b2 in zip(keyed, s["scale"][b])))
            # the ratios of the evaluated bones: the root's is its own Y scale, the middle's its
            # parent's times its own (inherit_scale FULL)
            sy = [sc[1] for sc in s["scale"]]
            worst_len = max(worst_len, abs(s["ratio"][0] - sy[0]),
                            abs(s["ratio"][1] - sy[0] * sy[1]))
            factors.append(tuple(s["ratio"]) + tuple(sy))
    print("evaluated scale vs keyed: max %.3g; evaluated length ratio vs scale: max %.3g; "
          "length ratios root %.5f..%.5f, middle %.5f..%.5f; the middle bones' own keyed scale "
          "%.5f..%.5f" % (worst_key, worst_len, min(r[0] for r in factors),
                          max(r[0] for r in factors), min(r[1] for r in factors),
                          max(r[1] for r in factors), min(r[3] for r in factors),
                          max(r[3] for r in factors)))
    assert worst_key == 0.0
    # float32 matrices: Blender's pose matrices and bone lengths are single precision
    assert worst_len <= FLOAT32_LENGTH

def written_only(before, after, bones):
    """Every F-curve key of `before` not on a rotation channel of `bones` is unchanged, and the
    new ones are rotation channels of `bones`."""
    rot = tuple('pose.bones["%s"].rotation_' % n for n in bones)
    for key, entry in before.items():
        if not key[0].startswith(rot):
            assert after.get(key) == entry, key
    new = [key for key in after if key not in before]
    assert all(key[0].startswith(rot) for key in new), [k for k in new if not k[0].startswith(rot)]
    return new


@pytest.mark.parametrize("how", ["use_stretch_off", "ik_stretch_0"])
def test_rigify_no_stretch_no_scale_curves_tips_as_blenders(human, how):
    rig, limbs = human
    for lb in limbs:
        if how == "use_stretch_off":
            for c in lb.cons:
                rig.pose.bones[lb.ik_bone].constraints[c].use_stretch = False
        else:
            for n in lb.chain:
                rig.pose.bones[n].ik_stretch = 0.0
    animate(rig)
    ref = state(rig, limbs)   # Blender's own IK, drivers live
    before = snapshot(fcurves_of(rig))
    summary = bake(rig)
    after = snapshot(fcurves_of(rig))
    new = written_only(before, after, summary["bones"])
    assert not any(k[0].endswith(".scale") for k in after if k not in before)
    assert new
    mute_all_ik(rig, limbs)
    ev = state(rig, limbs)
    beyond = 0
    worst_in = worst_blender_in = worst_short = worst_straight = worst_ratio = worst_bend = 0.0
    worst_excess = 0.0
    for k in range(len(FRAMES)):
        for lb, r, e in zip(limbs, ref[k], ev[k]):
            _, L = reach(rig, lb)
            d = (e["target"] - e["root"]).length
            assert (r["target"] - e["target"]).length <= 1e-6 * L   # the same target
            worst_ratio = max(worst_ratio, max(abs(x - 1.0) for x in e["ratio"] + r["ratio"]))
            if d > L:
                beyond += 1
                # both rigid: the tips fall short by d - L (marey: the straight chain exactly)
                worst_straight = max(worst_straight, abs(rel_tip(e, lb) - (d - L) / L))
                # Blender's iteration stops (its 1e-3 update norm) before the chain is straight:
                # its elbow stays h off the root->tip line, which shortens its reach to
                # sqrt(l1^2 - h^2) + sqrt(l2^2 - h^2); that, and nothing else, may separate the
                # two shortfalls
                lens, _ = reach(rig, lb)
                axis = (r["tip"] - r["root"]).normalized()
                v = r["elbow"] - r["root"]
                h = (v - axis * v.dot(axis)).length
                lost = (L - sum(math.sqrt(max(l * l - h * h, 0.0)) for l in lens)) / L
                diff = rel_tip(r, lb) - rel_tip(e, lb)
                worst_short = max(worst_short, abs(diff))
                worst_bend = max(worst_bend, h / L)
                worst_excess = max(worst_excess, abs(diff - lost))
            else:
                worst_in = max(worst_in, rel_tip(e, lb))
                worst_blender_in = max(worst_blender_in, rel_tip(r, lb))
    print("%s: %d limb-frames beyond reach: marey short by d - L within %.3g, Blender's shortfall "
          "- marey's %.3g of the chain (Blender's elbow off the line up to %.3g of the chain; the "
          "difference minus the reach that bend costs %.3g); within reach marey tip %.3g, "
          "Blender's %.3g; bones' length ratios off 1 by %.3g"
          % (how, beyond, worst_straight, worst_short, worst_bend, worst_excess, worst_in,
             worst_blender_in, worst_ratio))
    assert beyond >= 10
    assert worst_straight <= TIP_REL and worst_in <= TIP_REL
    assert worst_ratio <= FLOAT32_LENGTH
    assert worst_excess <= TIP_REL


@pytest.fixture
def limited(human):
    """Rigify's IK Stretch switched off on every limb: the Limit Distance holds each target."""
    rig, limbs = human
    settings = {lb.settings for lb in limbs}
    assert None not in settings
    for name in settings:
        assert STRETCH_PROP in rig.pose.bones[name]
    return rig, limbs, settings


def test_rigify_ik_stretch_off_tips_on_the_limited_target(limited):
    rig, limbs, settings = limited
    animate(rig)
    free = state(rig, limbs)  # IK_Stretch = 1: the targets where the controls put them
    for name in settings:
        rig.pose.bones[name][STRETCH_PROP] = 0.0
    summary = bake(rig)
    mute_all_ik(rig, limbs)
    ev = state(rig, limbs)
    moved = beyond = 0
    worst, far = 0.0, 0.0
    for k in range(len(FRAMES)):
        for lb, fr, e in zip(limbs, free[k], ev[k]):
            _, L = reach(rig, lb)
            d = (e["target"] - e["root"]).length
            moved += (fr["target"] - e["target"]).length > MOVED_REL * L
            beyond += d > L
            far = max(far, d / L)
            worst = max(worst, rel_tip(e, lb))
    print("IK_Stretch 0: %d of %d targets held by the Limit Distance, %d still beyond the "
          "unstretched reach (d/L up to %.4f); baked tip on the limited target max %.3g of the "
          "chain"
          % (moved, len(FRAMES) * len(limbs), beyond, far, worst))
    assert moved >= 10
    assert worst <= TIP_REL
    assert summary["converged_frames"] == len(FRAMES)


def plain_two_bone(ik_stretch):
    """Two bones of unequal length (1.0 and 0.62), bent in the rest, ik_stretch on both, an IK
    with use_stretch on an empty keyed beyond reach (and two reachable frames)."""
    obj = new_armature("Plain")
    edit_bones(obj, [
        {"name": "upper", "head": (0.0, 0.0, 0.0), "tail": (0.0, 0.15, 0.9887)},
        {"name": "lower", "head": (0.0, 0.15, 0.9887), "tail": (0.0, 0.0, 1.5868),
         "parent": "upper", "connect": True}])
    for pb in obj.pose.bones:
        pb.ik_stretch = ik_stretch
    obj.pose.bones["lower"].lock_ik_y = obj.pose.bones["lower"].lock_ik_z = True
    target = add_empty("target")
    L = sum(b.length for b in obj.data.bones)
    dirs = [(0.3, 0.2, 1.0), (0.0, 1.0, 0.4), (-0.5, 0.3, 0.8), (0.2, -0.2, 1.0), (0.7, 0.7, 0.2),
            (0.0, 0.4, 1.0)]
    dist = [1.5, 1.25, 1.1, 1.02, 0.8, 0.6]
    key_location(target, [(f, Vector(d).normalized() * (r * L))
                          for f, d, r in zip(range(1, 7), dirs, dist)])
    pole = add_empty("pole", (0.0, 2.0, 0.8))
    add_ik(obj, "lower", target, 2, use_stretch=True, pole_target=pole, pole_angle=0.0)
    bpy.context.scene.frame_start, bpy.context.scene.frame_end = 1, 6
    return obj, target, L


def plain_state(obj, target):
    scene = bpy.context.scene
    out = []
    for f in range(1, 7):
        scene.frame_set(f)
        pbs = obj.pose.bones
        out.append({"tip": pbs["lower"].tail.copy(), "elbow": pbs["lower"].head.copy(),
                    "target": obj.matrix_world.inverted() @ target.matrix_world.translation,
                    "ratio": [(pb.tail - pb.head).length / pb.bone.length for pb in pbs],
                    "axes": [tuple((pb.matrix.to_3x3() @ pb.bone.matrix_local.to_3x3().inverted()
                                    ).to_scale()) for pb in pbs]})
    return out


@pytest.mark.parametrize("ik_stretch", [0.1, 1.0])
def test_plain_two_bone_stretch_against_blenders_ik(clean_scene, marey_addon, ik_stretch):
    obj, target, L = plain_two_bone(ik_stretch)
    ref = plain_state(obj, target)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.marey.bake_ik(frame_start=1, frame_end=6) == {'FINISHED'}
    obj.pose.bones["lower"].constraints[0].mute = True
    ev = plain_state(obj, target)
    lens = [b.length for b in obj.data.bones]
    worst_tip = worst_uniform = worst_kept = worst_split = worst_elbow = equal = 0.0
    for f, (r, e) in enumerate(zip(ref, ev), 1):
        d = r["target"].length   # the root is at the armature's origin
        worst_tip = max(worst_tip, (e["tip"] - e["target"]).length / L)
        # both scale each bone uniformly (x = y = z of its armature-space pose matrix)
        for a in r["axes"] + e["axes"]:
            worst_uniform = max(worst_uniform, max(a) - min(a))
        if d > L:
            # beyond reach both stretch each bone; marey by one factor d / L (the closed form's
            # uniform stretch), Blender by what its iteration spreads over the two stretch DOFs
            assert min(r["ratio"]) > 1.0 and min(e["ratio"]) > 1.0
            worst_split = max(worst_split, max(abs(x - y) for x, y in zip(r["ratio"], e["ratio"])))
            worst_elbow = max(worst_elbow, (r["elbow"] - e["elbow"]).length / L)
            # Blender's extension of each bone in length units (its stretch DOF is a translation
            # along the bone, the same stiffness on both): equal when it has converged
            ext = [l * (x - 1.0) for l, x in zip(lens, r["ratio"])]
            equal = max(equal, abs(ext[0] - ext[1]) / L)
            worst_kept = max(worst_kept, max(abs(x - d / L) for x in e["ratio"]))
        else:
            # within reach marey does not stretch (Blender does, cause 6: printed)
            worst_kept = max(worst_kept, max(abs(x - 1.0) for x in e["ratio"]))
    for f, (r, e) in enumerate(zip(ref, ev), 1):
        print("ik_stretch %.1f frame %d d/L %.3f: blender tip %.3g ratios %.5f %.5f axes %s | "
              "marey tip %.3g ratios %.5f %.5f axes %s | elbow %.3g"
              % (ik_stretch, f, (r["target"]).length / L, (r["tip"] - r["target"]).length / L,
                 r["ratio"][0], r["ratio"][1], [tuple(round(x, 5) for x in a) for a in r["axes"]],
                 (e["tip"] - e["target"]).length / L, e["ratio"][0], e["ratio"][1],
                 [tuple(round(x, 5) for x in a) for a in e["axes"]],
                 (r["elbow"] - e["elbow"]).length / L))
        print("    Blender's extension per bone (length units): %.4f %.4f"
              % tuple(l * (x - 1.0) for l, x in zip(lens, r["ratio"])))
    print("ik_stretch %.1f: marey tip max %.3g of the chain; beyond reach the bones' stretch "
          "differs from Blender's by up to %.4f, elbows %.4f of the chain apart; Blender's two "
          "extensions differ by up to %.3g of the chain"
          % (ik_stretch, worst_tip, worst_split, worst_elbow, equal))
    assert worst_tip <= TIP_REL
    assert worst_uniform <= FLOAT32_LENGTH
    assert worst_kept <= FLOAT32_LENGTH


def test_rigify_stretch_on_one_bone_of_a_limb(human):
    # ik_stretch 0 on the left forearm only: the limb's upper bone alone stretches (no closed
    # form: it stretches both bones or neither; the iterative solver's stretch DOF). Blender's IK
    # keeps the forearm's size (it divides the parent's stretch out of a chain child), so the
    # bake must key that compensation on the forearm: its own scale 1 / the upper bone's.
    # (Without it the forearm inherited the stretch in Blender's evaluation: 0.184 of the chain.)
    rig, limbs = human
    arm = next(lb for lb in limbs if lb.ik_bone == "MCH-forearm_ik.L")
    rig.pose.bones[arm.chain[0]].ik_stretch = 0.0
    animate(rig)
    ref = state(rig, limbs)   # Blender's own IK
    scales_before = scale_paths(rig)
    summary = bake(rig)
    mute_all_ik(rig, limbs)
    ev = state(rig, limbs)
    new = {b for b, ix in scale_paths(rig).items() if ix - scales_before.get(b, set())}
    j = limbs.index(arm)
    rigid = reach(rig, arm)[1]
    worst = max(rel_tip(row[j], arm) for row in ev)
    beyond = [k for k, row in enumerate(ev) if (row[j]["target"] - row[j]["root"]).length > rigid]
    size = max(abs(row[j]["ratio"][1] - 1.0) for row in ev)
    blender_size = max(abs(row[j]["ratio"][1] - 1.0) for row in ref)
    upper = max(ev[k][j]["ratio"][0] for k in beyond) if beyond else 1.0
    print("one stretching bone: %d frames beyond reach (upper bone stretched up to %.4f), tip max "
          "%.3g of the chain, converged %d/%d, mean iterations %.1f; forearm length ratio off 1 "
          "by %.3g (Blender's IK: %.3g)"
          % (len(beyond), upper, worst, summary["converged_frames"], len(FRAMES),
             summary["mean_iterations"], size, blender_size))
    assert arm.chain[0] in new and arm.chain[1] in new
    assert len(beyond) >= 3
    assert worst <= TIP_REL
    assert size <= FLOAT32_LENGTH
    # the forearm's keyed scale is the compensation, nothing where the upper bone does not stretch
    for k, f in enumerate(FRAMES):
        own = keyed_value(rig, arm.chain[0], 1, f)
        assert abs(own * ev[k][j]["scale"][0][1] - 1.0) <= FLOAT32_LENGTH


@pytest.mark.parametrize("n,inherit", [(1, 'FULL'), (3, 'FULL'), (2, 'NONE'), (2, 'ALIGNED')])
def test_plain_chain_stretch_iterative_and_inherit_modes(clean_scene, marey_addon, n, inherit):
    # Chains the closed form does not take (one bone, three bones, a middle bone not inheriting
    # scale fully), ik_stretch 0.5 on every bone, targets beyond reach: Blender's IK stretches
    # them onto the target; Blender's evaluation of marey's bake must be on it too.
    from rigs import chain_rig
    obj = chain_rig(n, bend=0.15)
    for pb in obj.pose.bones:
        pb.ik_stretch = 0.5
    if n == 2:
        bpy.ops.object.mode_set(mode='EDIT')
        obj.data.edit_bones["b01"].inherit_scale = inherit
        bpy.ops.object.mode_set(mode='OBJECT')
    L = sum(b.length for b in obj.data.bones)
    target = add_empty("target")
    dirs = [(0.3, 0.2, 1.0), (0.0, 1.0, 0.4), (-0.5, 0.3, 0.8), (0.2, -0.2, 1.0)]
    key_location(target, [(f, Vector(d).normalized() * (r * L))
                          for f, d, r in zip(range(1, 5), dirs, (1.4, 1.2, 1.05, 0.7))])
    add_ik(obj, "b%02d" % (n - 1), target, n, use_stretch=True)
    scene = bpy.context.scene

    def tips():
        out = []
        for f in range(1, 5):
            scene.frame_set(f)
            goal = obj.matrix_world.inverted() @ target.matrix_world.translation
            out.append((obj.pose.bones[-1].tail - goal).length / L)
        return out

    ref = tips()
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.marey.bake_ik(frame_start=1, frame_end=4) == {'FINISHED'}
    summary = json.loads(scene["marey_bake_last"])
    obj.pose.bones[-1].constraints[0].mute = True
    ev = tips()
    print("plain %d-bone chain (middle inherit %s): Blender's IK tip %s, marey's baked %s; "
          "converged %d/4" % (n, inherit, " ".join("%.2g" % x for x in ref),
                              " ".join("%.2g" % x for x in ev), summary["converged_frames"]))
    assert max(ev) <= TIP_REL


@pytest.mark.parametrize("op", ["bake_ik", "solve_ik"])
def test_plain_chain_child_without_stretch_keeps_its_size(clean_scene, marey_addon, op):
    # ik_stretch on the upper bone only: Blender's IK stretches it and divides that out of the
    # lower bone's scale; marey's bake and solve_ik must write that compensation too.
    from rigs import chain_rig
    obj = chain_rig(2, bend=0.15)
    obj.pose.bones["b00"].ik_stretch = 0.5
    L = sum(b.length for b in obj.data.bones)
    target = add_empty("target", Vector((0.3, 0.2, 1.0)).normalized() * (1.3 * L))
    add_ik(obj, "b01", target, 2, use_stretch=True)
    scene = bpy.context.scene
    scene.frame_set(1)
    lower = obj.pose.bones["b01"]
    blender = ((lower.tail - lower.head).length / lower.bone.length,
               (lower.tail - target.location).length / L)
    bpy.context.view_layer.objects.active = obj
    if op == "bake_ik":
        assert bpy.ops.marey.bake_ik(frame_start=1, frame_end=1) == {'FINISHED'}
    else:
        assert bpy.ops.marey.solve_ik() == {'FINISHED'}
    lower.constraints[0].mute = True
    scene.frame_set(1)
    ratio = (lower.tail - lower.head).length / lower.bone.length
    tip = (lower.tail - target.location).length / L
    upper = obj.pose.bones["b00"]
    print("%s, stretch on the upper bone only: upper stretched %.4f, lower length ratio %.7f "
          "(Blender's IK %.7f), tip %.3g of the chain (Blender's IK %.3g)"
          % (op, (upper.tail - upper.head).length / upper.bone.length, ratio, blender[0], tip,
             blender[1]))
    assert abs(ratio - 1.0) <= FLOAT32_LENGTH
    assert tip <= TIP_REL
