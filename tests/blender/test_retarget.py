# SPDX-License-Identifier: GPL-3.0-or-later
"""marey.retarget (issue #10 item 3): known answers, the shared clips on Rigify rigs, foot locking.

Oracles: Blender's own pose evaluation of the written curves (frame_set, pose bone heads and
tails), compared with Blender's evaluation of the source armature; mathutils for the geometry.

- The known answer: the same humanoid skeleton as source and target, the target scaled, A-posed
  (arms turned down 40 degrees about the forward axis) and with every bone rolled at random. The
  exact retarget puts every target joint at scale x the source's joint at every frame, every bone
  pointing like the source's: checked within 1e-5 of the skeleton's size.
- The shared clips (../shared/data/bvh) onto Rigify's metarig and generated rig: per mapped bone
  the angle between the source's and the target's joint directions as Blender evaluates the
  target (the generated rig through its ORG bones, which its deform bones follow), reported and
  bounded; foot slide during contacts with foot locking on <= 1 % of the leg per frame.
"""
import json
import math
import os

import bpy
import pytest
from mathutils import Quaternion, Vector

import rigs

# Blender stores keys as float32: a joint of a ~2 m chain of 5 bones carries ~1e-7 relative error
# per bone; 1e-5 of the skeleton's size is the bound.
KNOWN_ANSWER_TOL = 1e-5


def _modules(marey):
    return rigs.marey_modules(marey)


BODY = [("hips", None, (0, 0, 1.0), (0, 0.02, 1.12)), ("spine", "hips", (0, 0.02, 1.12), (0, 0.0, 1.3)),
        ("chest", "spine", (0, 0.0, 1.3), (0, 0.01, 1.5)), ("neck", "chest", (0, 0.01, 1.5), (0, 0, 1.6)),
        ("head", "neck", (0, 0, 1.6), (0, -0.02, 1.8))]
for _s, _x in (("L", 1), ("R", -1)):
    BODY += [("shoulder." + _s, "chest", (0.03 * _x, 0, 1.45), (0.15 * _x, 0.01, 1.46)),
             ("upper_arm." + _s, "shoulder." + _s, (0.15 * _x, 0.01, 1.46), (0.42 * _x, 0.02, 1.45)),
             ("forearm." + _s, "upper_arm." + _s, (0.42 * _x, 0.02, 1.45), (0.66 * _x, 0.0, 1.45)),
             ("hand." + _s, "forearm." + _s, (0.66 * _x, 0.0, 1.45), (0.76 * _x, 0.0, 1.44)),
             ("thigh." + _s, "hips", (0.1 * _x, 0, 1.0), (0.11 * _x, -0.01, 0.55)),
             ("shin." + _s, "thigh." + _s, (0.11 * _x, -0.01, 0.55), (0.1 * _x, 0.02, 0.1)),
             ("foot." + _s, "shin." + _s, (0.1 * _x, 0.02, 0.1), (0.1 * _x, -0.13, 0.02)),
             ("toe." + _s, "foot." + _s, (0.1 * _x, -0.13, 0.02), (0.1 * _x, -0.2, 0.02))]
ARM_CHAIN = ("upper_arm", "forearm", "hand")


def body_rig(name, scale=1.0, arm_down=0.0, rolls=None):
    """The test humanoid: T-posed at arm_down 0; arm_down turns each arm chain about the forward
    (Y) axis through its shoulder joint; rolls: bone name -> roll (radians)."""
    obj = rigs.new_armature(name)
    specs = []
    for bname, parent, h, t in BODY:
        h, t = Vector(h) * scale, Vector(t) * scale
        if bname.split(".")[0] in ARM_CHAIN:
            side = 1 if bname.endswith("L") else -1
            pivot = Vector((0.15 * side, 0.01, 1.46)) * scale
            rot = Quaternion((0, 1, 0), arm_down * side)
            h, t = pivot + rot @ (h - pivot), pivot + rot @ (t - pivot)
        specs.append({"name": bname, "head": tuple(h), "tail": tuple(t), "parent": parent,
                      "connect": parent is not None and bname not in ("thigh.L", "thigh.R", "shoulder.L",
                                                                       "shoulder.R"),
                      "roll": (rolls or {}).get(bname, 0.0)})
    rigs.edit_bones(obj, specs)
    return obj


def animate(obj, rng, frames, root_path=True):
    """Random smooth motion: per bone a rotation about a random axis oscillating in time, knees
    and elbows bending about their X axis only (the target's IK hinge), a moving root."""
    for pb in obj.pose.bones:
        pb.rotation_mode = 'QUATERNION'
    axes = {pb.name: Vector((rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1))).normalized()
            for pb in obj.pose.bones}
    phase = {pb.name: rng.uniform(0, 6.28) for pb in obj.pose.bones}
    for f in range(1, frames + 1):
        for pb in obj.pose.bones:
            hinge = pb.name.split(".")[0] in ("shin", "forearm")
            axis = Vector((1, 0, 0)) if hinge else axes[pb.name]
            amp = 0.9 if hinge else 0.5
            ang = amp * (0.5 + 0.5 * math.sin(0.21 * f + phase[pb.name])) if hinge else \
                amp * math.sin(0.17 * f + phase[pb.name])
            pb.rotation_quaternion = Quaternion(axis, ang)
            pb.keyframe_insert("rotation_quaternion", frame=f)
        if root_path:
            obj.pose.bones["hips"].location = (0.2 * math.sin(0.1 * f), 0.03 * f, 0.05 * math.cos(0.3 * f))
            obj.pose.bones["hips"].keyframe_insert("location", frame=f)


def _joints(obj):
    return {pb.name: (pb.head.copy(), pb.tail.copy()) for pb in obj.pose.bones}


def test_known_answer_other_rest_pose_rolls_and_scale(clean_scene, marey_addon, rng):
    scene = clean_scene
    frames = 30
    src = body_rig("Source")
    animate(src, rng, frames)
    rolls = {name: rng.uniform(-math.pi, math.pi) for name, *_ in BODY}
    scale = 0.63
    tgt = body_rig("Target", scale=scale, arm_down=math.radians(-40), rolls=rolls)
    bpy.ops.object.mode_set(mode='OBJECT')
    scene.frame_start, scene.frame_end = 1, frames
    bpy.context.view_layer.objects.active = tgt
    result = bpy.ops.marey.retarget(source="Source", target="Target", bone_map="auto",
                                    pin_feet=False)
    assert result == {'FINISHED'}
    summary = json.loads(scene["marey_retarget_result"])
    assert summary["scale"] == pytest.approx(scale, rel=1e-6)
    assert len(summary["bone_map"]["pairs"]) == len(BODY)
    assert tgt.animation_data.action.name.startswith(src.animation_data.action.name)
    assert tgt.animation_data.action != src.animation_data.action
    size = 1.8
    worst = 0.0
    for f in range(1, frames + 1):
        scene.frame_set(f)
        a, b = _joints(src), _joints(tgt)
        for name in a:
            for k in range(2):
                worst = max(worst, (b[name][k] - scale * a[name][k]).length)
    assert worst < KNOWN_ANSWER_TOL * size, worst
    # and the animation really moves (the check above is not vacuous)
    scene.frame_set(1)
    h1 = tgt.pose.bones["hand.L"].head.copy()
    scene.frame_set(15)
    assert (tgt.pose.bones["hand.L"].head - h1).length > 0.05


# pin_hands: the IK's tolerance (retarget_solve.Options.ik_tolerance, 1e-4 of the leg) plus the
# float32 curves' rounding (KNOWN_ANSWER_TOL).
PIN_TOL = 1e-4 + KNOWN_ANSWER_TOL


def test_pin_hands_puts_the_hands_on_the_sources_scaled_hand_path(clean_scene, marey_addon, rng):
    """Target arms longer than the (scaled) source's: the rotation transfer alone puts the hands
    elsewhere; with pin_hands, marey's IK puts each hand joint on the source's hand path mapped
    into the target (its rest hand plus the scaled displacement), as Blender evaluates it."""
    scene = clean_scene
    frames = 30
    src = body_rig("Source")
    animate(src, rng, frames, root_path=False)
    scale = 0.8
    results = {}
    for pin in (False, True):
        tgt = body_rig("Target%d" % pin, scale=scale)
        bpy.context.view_layer.objects.active = tgt
        bpy.ops.object.mode_set(mode='EDIT')
        eb = tgt.data.edit_bones
        for s, x in (("L", 1), ("R", -1)):
            d = Vector((0.06 * x * scale, 0, 0))  # forearms 25 % longer
            eb["forearm." + s].tail += d
            eb["hand." + s].head += d
            eb["hand." + s].tail += d
        bpy.ops.object.mode_set(mode='OBJECT')
        scene.frame_start, scene.frame_end = 1, frames
        assert bpy.ops.marey.retarget(source="Source", target=tgt.name, bone_map="auto",
                                      pin_feet=False, pin_hands=pin) == {'FINISHED'}
        summary = json.loads(scene["marey_retarget_result"])
        k = summary["scale"]
        leg = summary["quality"]["target_leg"]
        worst, checked = 0.0, 0
        failed = set(summary["quality"]["ik_failed_frames"])
        for f in range(1, frames + 1):
            if f - 1 in failed:
                continue
            scene.frame_set(f)
            for s in ("L", "R"):
                want = tgt.data.bones["hand." + s].head_local + k * (
                    src.pose.bones["hand." + s].head - src.data.bones["hand." + s].head_local)
                worst = max(worst, (tgt.pose.bones["hand." + s].head - want).length)
                checked += 1
        results[pin] = (worst / leg, checked, len(failed))
    print("PIN HANDS: hand off the scaled source path: without %.2e, with %.2e of the leg "
          "(%d hand-frames checked, IK not converged on %d frames)"
          % (results[False][0], results[True][0], results[True][1], results[True][2]))
    assert results[False][0] > 0.02  # the longer forearms put the hands elsewhere
    assert results[True][1] >= 0.9 * 2 * frames  # (almost) every frame reachable and checked
    assert results[True][0] < PIN_TOL


def test_only_mapped_channels_are_written_and_failure_restores(clean_scene, marey_addon, rng):
    scene = clean_scene
    src = body_rig("Source")
    animate(src, rng, 10)
    tgt = body_rig("Target", scale=0.8)
    bpy.ops.object.mode_set(mode='OBJECT')
    # an extra unmapped bone with its own action keys
    old = bpy.data.actions.new("Old")
    tgt.animation_data_create()
    tgt.animation_data.action = old
    scene.frame_start, scene.frame_end = 1, 10
    assert bpy.ops.marey.retarget(source="Source", target="Target") == {'FINISHED'}
    m = _modules(marey_addon)
    paths = {fc.data_path for fc in m.anim.fcurves(tgt)}
    assert all('rotation_quaternion' in p or p == 'pose.bones["hips"].location' for p in paths), paths
    assert bpy.data.actions.get("Old") is not None  # the user's action is kept
    assert tgt.animation_data.action != old


def test_bad_inputs_are_reports(clean_scene, marey_addon, tmp_path):
    tgt = body_rig("Target")
    bpy.ops.object.mode_set(mode='OBJECT')
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition\n")
    with pytest.raises(RuntimeError, match="cannot read BVH"):
        bpy.ops.marey.retarget(bvh_path=str(bad), target="Target")
    with pytest.raises(RuntimeError, match="BVH file|source armature"):
        bpy.ops.marey.retarget(target="Target")
    assert tgt.animation_data is None


def test_bone_map_presets_and_json_round_trip(marey_addon, tmp_path):
    m = _modules(marey_addon)
    RM = m.retarget_maps
    names = set(RM.preset_names())
    for need in ("cmu", "cmu31", "mixamo", "rokoko", "fair", "bvhtoolbox", "rigify_metarig",
                 "rigify_fk", "rigify_ik"):
        assert need in names
    mix = [v for v in RM.load_preset("mixamo")["roles"].values()]
    meta = [v for v in RM.load_preset("rigify_metarig")["roles"].values()]
    bm = RM.build_map(mix, meta, source="auto", target="auto")
    assert bm.source_preset == "mixamo" and bm.target_preset == "rigify_metarig"
    assert bm.target_of("upper_arm.L") == "upper_arm.L" and bm.source_of("upper_arm.L") == "mixamorig:LeftArm"
    path = str(tmp_path / "map.json")
    RM.save_map(bm, path)
    again = RM.build_map(mix, meta, source=path)
    assert again.pairs == bm.pairs
    with pytest.raises(ValueError, match="unknown role"):
        bad = tmp_path / "bad.json"
        bad.write_text(json.dumps({"roles": {"elbow": "x"}}))
        RM.build_map(mix, meta, source=str(bad))


# --------------------------------------------------------------------------------------------
# The shared clips onto Rigify's metarig and generated rig
# --------------------------------------------------------------------------------------------

CLIPS = ("bvhtoolbox_walk01", "cmu31_jumping_jacks", "fair1_dab", "rokoko_jesse_dance")
# Bounds of the Blender-evaluated joint direction errors (degrees). Measured (this branch,
# Blender 3.4.1): overall means 0.00-0.80, the worst role mean 12.2 (CMU's neck: the source's
# lowerneck -> Neck -> Head has a joint the targets lack), the worst single frame 16.5 (legs
# pinned by IK with foot locking, which moves them off the transferred pose by design).
MEAN_BOUND_DEG = 1.5
ROLE_MEAN_BOUND_DEG = 15.0
MAX_BOUND_DEG = 25.0
# The bound on foot slide during contacts, with foot locking on: 1 % of the leg a frame.
SLIDE_BOUND = 0.01
# Frames of each clip checked in Blender's evaluation (evenly spaced; all contacts for slide).
CHECK_FRAMES = 40


def _rigify_target(kind):
    import rigify_rigs
    ok, why = rigify_rigs.rigify_available()
    if not ok:
        pytest.skip(why)
    if kind == "generated":
        return rigify_rigs.generated_rig("human")
    rigify_rigs.enable_rigify()
    bpy.ops.object.armature_human_metarig_add()
    obj = bpy.context.active_object
    bpy.ops.object.mode_set(mode='OBJECT')
    return obj


@pytest.mark.parametrize("kind", ["metarig", "generated"])
@pytest.mark.parametrize("clip", CLIPS)
def test_shared_clip_onto_rigify(clean_scene, marey_addon, bvh_dir, kind, clip):
    import retarget_probe as P
    m = _modules(marey_addon)
    scene = clean_scene
    obj = _rigify_target(kind)
    src = m.retarget.load_clip(os.path.join(bvh_dir, clip + ".bvh"), axis_up="AUTO")
    summary = m.retarget.retarget_clip(obj, src, log=lambda *a: None)
    expect = "rigify_metarig" if kind == "metarig" else "rigify_fk"
    assert summary["bone_map"]["target"] == expect
    roles = {r: (s, summary["joints"][r]) for r, s, t in summary["bone_map"]["pairs"]}
    assert len(roles) >= 18
    step = max(1, src.frames // CHECK_FRAMES)
    errs = P.bone_direction_errors(scene, obj, src, roles, range(0, src.frames, step),
                                   next_roles=summary["next_roles"])
    overall = sum(v[0] for v in errs.values()) / len(errs)
    worst_role = max(errs.items(), key=lambda kv: kv[1][0])
    worst_frame = max(errs.items(), key=lambda kv: kv[1][1])
    leg = summary["quality"]["target_leg"]
    slides = {}
    for end, rep in summary["quality"]["foot_slide"].items():
        bone = summary["joints"][end]
        slides[end] = P.foot_slide(scene, obj, bone, [1 if f in set(rep["contacts"]) else 0
                                                      for f in range(src.frames)])
    print("RETARGET %s -> %s: direction error mean %.3f deg (worst role %s mean %.2f, worst frame "
          "%s %.2f); foot slide in contacts %s (leg %.3f); IK not converged on %d frames"
          % (clip, kind, overall, worst_role[0], worst_role[1][0], worst_frame[0], worst_frame[1][1],
             {e: "max %.2e (%d steps)" % (v[1], v[2]) for e, v in slides.items()}, leg,
             len(summary["quality"]["ik_failed_frames"])))
    assert overall <= MEAN_BOUND_DEG
    assert worst_role[1][0] <= ROLE_MEAN_BOUND_DEG
    assert worst_frame[1][1] <= MAX_BOUND_DEG
    for end, (mean, mx, count) in slides.items():
        assert mx <= SLIDE_BOUND * leg, (end, mx, leg)
    assert sum(v[2] for v in slides.values()) > 0  # contacts were found and checked
    assert summary["quality"]["root_path_error"] < 1e-6 * leg
    # the motion is really there: the hands travel
    h = summary["joints"]["hand.L"]
    scene.frame_set(1)
    a = obj.pose.bones[h].head.copy()
    scene.frame_set(src.frames // 2)
    assert (obj.pose.bones[h].head - a).length > 0.02 * leg


def test_cli_batch_reports_a_corrupted_clip_and_goes_on(clean_scene, marey_addon, bvh_dir, tmp_path):
    import shutil
    import cli_runner
    obj = _rigify_target("metarig")
    target = str(tmp_path / "rig.blend")
    bpy.ops.wm.save_as_mainfile(filepath=target, copy=True)
    clips = []
    for name in ("cmu31_jumping_jacks", "bvhtoolbox_walk01"):
        dst = tmp_path / (name + ".bvh")
        shutil.copy(os.path.join(bvh_dir, name + ".bvh"), dst)
        clips.append(str(dst))
    text = open(clips[0]).read()
    bad = tmp_path / "broken.bvh"
    bad.write_text(text[:len(text) // 2])  # truncated motion
    out = tmp_path / "out"
    before = open(target, "rb").read()
    # --jobs 2: this process and a child share the clips (short ones: this process alone, the
    # child not started); --children-only: every clip through child Blenders fed on stdin
    for jobs in (["1"], ["2"], ["2", "--children-only"]):
        proc = cli_runner.run(["retarget", "--target", target, "--map", "auto", "--jobs"] + jobs +
                              ["--out-dir", str(out), "--overwrite", clips[0], str(bad), clips[1]],
                              cwd=str(tmp_path), timeout=600)
        summary = json.loads(proc.stdout.strip().splitlines()[-1])
        assert proc.returncode == 1, proc.stderr[-2000:]
        assert summary["command"] == "retarget" and summary["failed"] == 1, [(e["input"], e["error"]) for e in summary["files"]]
        by = {os.path.basename(e["input"]): e for e in summary["files"]}
        if "--children-only" in jobs:  # the results came from child Blenders
            assert all("process_seconds" in e for e in summary["files"]), summary["files"]
        assert by["broken.bvh"]["status"] == "failed"
        assert "cannot read BVH" in by["broken.bvh"]["error"] and "line" in by["broken.bvh"]["error"]
        for c in clips:
            e = by[os.path.basename(c)]
            assert e["status"] == "ok", e
            assert os.path.isfile(e["output"])
            assert e["result"]["quality"]["direction_error_deg"]["mean"] < MEAN_BOUND_DEG
    assert open(target, "rb").read() == before  # the input is never written
    # the output holds the rig animated by an action named after the clip
    bpy.ops.wm.open_mainfile(filepath=str(out / "cmu31_jumping_jacks.blend"))
    rig = [o for o in bpy.data.objects if o.type == 'ARMATURE'][0]
    assert rig.animation_data.action.name == "cmu31_jumping_jacks"


# Rigify's IK controls (mode 'IK'): measured (Blender 3.4.1) overall joint direction means
# 0.59-1.78 deg, limbs up to 3.2 deg (the IK chain cannot take the FK transfer's forearm / shin
# twist; CMU's neck 12.2 as in FK mode); the toes (toe_ik written through the foot roll) 0.00
# deg, were 15-17.5 before it.
IK_MEAN_BOUND_DEG = 4.0
IK_LIMB_MEAN_BOUND_DEG = 8.0
# a toe_ik written wrong (or not at all: Rigify's toe then follows the foot) is ~15 deg off
IK_TOE_MEAN_BOUND_DEG = 0.5


@pytest.mark.parametrize("clip", CLIPS)
def test_shared_clip_onto_rigify_ik_controls(clean_scene, marey_addon, bvh_dir, clip):
    import retarget_probe as P
    m = _modules(marey_addon)
    scene = clean_scene
    obj = _rigify_target("generated")
    src = m.retarget.load_clip(os.path.join(bvh_dir, clip + ".bvh"), axis_up="AUTO")
    summary = m.retarget.retarget_clip(obj, src, mode="IK", log=lambda *a: None)
    assert summary["bone_map"]["target"] == "rigify_ik"
    assert {"hand_ik.L", "hand_ik.R", "foot_ik.L", "foot_ik.R"} <= set(summary["written_bones"])
    assert obj.pose.bones["upper_arm_parent.L"]["IK_FK"] == 0.0
    roles = {r: (s, summary["joints"][r]) for r, s, t in summary["bone_map"]["pairs"]}
    step = max(1, src.frames // CHECK_FRAMES)
    errs = P.bone_direction_errors(scene, obj, src, roles, range(0, src.frames, step),
                                   next_roles=summary["next_roles"])
    overall = sum(v[0] for v in errs.values()) / len(errs)
    limbs = {r: v for r, v in errs.items() if r.split(".")[0] in ("upper_arm", "forearm", "thigh", "shin")}
    print("RETARGET IK %s: direction error mean %.3f deg; limbs %s; toes %s"
          % (clip, overall, {r: round(v[0], 2) for r, v in limbs.items()},
             {r: round(v[0], 2) for r, v in errs.items() if r.startswith("toe")}))
    assert overall <= IK_MEAN_BOUND_DEG
    assert max(v[0] for v in limbs.values()) <= IK_LIMB_MEAN_BOUND_DEG
    assert all(v[0] <= IK_TOE_MEAN_BOUND_DEG for r, v in errs.items() if r.startswith("toe"))
    # the hands are where the FK transfer puts them (Blender's IK reaches the written hand_ik)
    scene.frame_set(src.frames // 2)
    pb = obj.pose.bones
    assert (pb["ORG-hand.L"].head - pb["hand_fk.L"].head).length < 1e-3 * summary["quality"]["target_leg"]


def test_auto_map_from_names_and_hierarchy(marey_addon):
    """A naming no preset knows (Unreal's mannequin): roles from keywords, sides and the limbs'
    hierarchy read up from hand and foot."""
    RM = _modules(marey_addon).retarget_maps
    names = ["root", "pelvis", "spine_01", "spine_02", "spine_03", "neck_01", "head",
             "clavicle_l", "upperarm_l", "lowerarm_l", "hand_l", "index_01_l",
             "clavicle_r", "upperarm_r", "lowerarm_r", "hand_r",
             "thigh_l", "calf_l", "foot_l", "ball_l", "thigh_r", "calf_r", "foot_r", "ball_r"]
    up = {"root": None, "pelvis": "root", "spine_01": "pelvis", "spine_02": "spine_01",
          "spine_03": "spine_02", "neck_01": "spine_03", "head": "neck_01",
          "clavicle_l": "spine_03", "upperarm_l": "clavicle_l", "lowerarm_l": "upperarm_l",
          "hand_l": "lowerarm_l", "index_01_l": "hand_l", "clavicle_r": "spine_03",
          "upperarm_r": "clavicle_r", "lowerarm_r": "upperarm_r", "hand_r": "lowerarm_r",
          "thigh_l": "pelvis", "calf_l": "thigh_l", "foot_l": "calf_l", "ball_l": "foot_l",
          "thigh_r": "pelvis", "calf_r": "thigh_r", "foot_r": "calf_r", "ball_r": "foot_r"}
    parents = [names.index(up[n]) if up[n] else -1 for n in names]
    roles = RM.auto_roles(names, parents)
    assert roles["hips"] == "pelvis" and roles["head"] == "head" and roles["neck"] == "neck_01"
    assert roles["spine"] == "spine_01" and roles["chest"] == "spine_03"
    for s, x in ((".L", "_l"), (".R", "_r")):
        assert roles["hand" + s] == "hand" + x and roles["forearm" + s] == "lowerarm" + x
        assert roles["upper_arm" + s] == "upperarm" + x and roles["shoulder" + s] == "clavicle" + x
        assert roles["foot" + s] == "foot" + x and roles["shin" + s] == "calf" + x
        assert roles["thigh" + s] == "thigh" + x and roles["toe" + s] == "ball" + x


def test_operator_from_a_bvh_file_equals_from_its_imported_armature(clean_scene, marey_addon, bvh_dir):
    """marey.retarget from the BVH file and from the armature marey.import_bvh makes of it (the
    armature Blender's importer builds) give the same motion, as Blender evaluates both targets."""
    scene = clean_scene
    path = os.path.join(bvh_dir, "cmu31_jumping_jacks.bvh")
    a = _rigify_target("metarig")
    a.name = "A"
    bpy.ops.object.armature_human_metarig_add()
    b = bpy.context.active_object
    bpy.ops.object.mode_set(mode='OBJECT')
    b.name = "B"
    m = _modules(marey_addon)
    # the scene at the clip's rate: contacts are found by speed (per second)
    src, clip, _ = m.bvh_import.import_file(bpy.context, path, update_scene_fps=True)
    scene.frame_start, scene.frame_end = 1, clip.n_frames
    bpy.context.view_layer.objects.active = a
    assert bpy.ops.marey.retarget(bvh_path=path, target="A", axis_up="Y") == {'FINISHED'}
    assert a.animation_data.action.name.startswith("cmu31_jumping_jacks")  # the import has the name
    assert bpy.ops.marey.retarget(source=src.name, target="B") == {'FINISHED'}
    leg = json.loads(scene["marey_retarget_result"])["quality"]["target_leg"]
    worst = 0.0
    for f in range(1, clip.n_frames + 1, 7):
        scene.frame_set(f)
        for pa in a.pose.bones:
            worst = max(worst, (pa.tail - b.pose.bones[pa.name].tail).length)
    # float32 curves on both paths (the imported armature's and the retargeted rig's)
    assert worst < 1e-4 * leg, worst
    # a frame range: only those frames are keyed
    bpy.ops.object.armature_human_metarig_add()
    c = bpy.context.active_object
    bpy.ops.object.mode_set(mode='OBJECT')
    assert bpy.ops.marey.retarget(bvh_path=path, target=c.name, frame_start=11, frame_end=30) == {'FINISHED'}
    fc = next(fc for fc in m.anim.fcurves(c) if fc.data_path.endswith('["upper_arm.L"].rotation_quaternion'))
    assert len(fc.keyframe_points) == 20
