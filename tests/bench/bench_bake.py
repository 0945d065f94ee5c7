# SPDX-License-Identifier: GPL-3.0-or-later
"""Bake benchmark, inside Blender: Blender's own IK baked by nla.bake(visual_keying=True) against
marey.bake_ik, on the same rig and the same goals, each on a fresh copy of the scene.

    blender -b --factory-startup --python tests/bench/bench_bake.py -- [--full] [--frames 250 500]
        [--only chain12 metarig4limb rigify arm7] [--rigify-frames 1000] [--arm-frames 300]
        [--arm-restarts 10]

Cases (--only picks some):
- chain12: a 12-bone chain (12 units long) whose tip follows a moving target at 250, 500, 1000
  and 2000 frames;
- metarig4limb: Rigify's human metarig with IK added on its four limbs (two 2-bone arms, two
  2-bone legs, each with a moving target and a pole) at 1000 frames;
- rigify: Rigify's GENERATED human rig (tests/blender/rigify_rigs.py), its four limb IK controls
  keyed, 1000 frames: marey.bake_ik with the rig's own IK constraints as goals against
  nla.bake(visual_keying=True) of the same bones (those marey wrote), one run each side; tip
  errors as Blender evaluates the baked curves with the IK constraints and the drivers on their
  mute/influence muted, relative to each limb's chain;
- arm7: a limited 7-joint arm (the KUKA iiwa's layout: twist +-170 deg, bend +-120 deg
  alternating) with seeded random reachable 6-D goals (position + rotation), unrelated from frame
  to frame, baked with restarts off and on: solved % and the solve's time per frame.
Each chain12 / metarig4limb line prints both times (whole operator, sampling included), their
ratio, and both final tip errors: the largest distance over all frames and goals between the tip
and its target, as Blender evaluates the baked curves with the IK constraints muted, absolute
and relative to the chain length.

Both sides are timed the same way: the best of --repeat runs (each on a fresh scene) below
1000 frames, a single run each from 1000 frames (nla.bake takes 10 s to minutes there); every
line says which. nla.bake of the 12-bone chain at 2000 frames takes longer than a minute on this
machine (issue #4 measured 65 s), so by default that line times marey only and says it has no
same-run baseline; --full runs it (use --full for figures to quote).
"""
import argparse
import json
import math
import os
import sys
import time

import bpy
from mathutils import Vector

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_common import add_empty, fresh, load_addon, new_armature, run_script  # noqa: E402

# Frame counts whose nla.bake is run only with --full: Debian's 3.4 takes more than ~60 s there
# (its nla.bake grows faster than linearly: 3.6 s at 500 frames, 21 s at 1000); 4.2+ take ~1.5 s
# at 1000 (tests/bench/run_matrix.sh), but one rule for every version keeps the lines comparable.
SLOW_BLENDER_FRAMES = 2000
# From this many frames each side is timed once (nla.bake takes 10 s to minutes there, and
# repeating it --repeat times would make the run too long); below, both sides are the best of
# --repeat runs. Each line names the statistic it prints.
SINGLE_RUN_FRAMES = 1000


# The cases, in the order they run (--only picks some).
CASES = ("chain12", "metarig4limb", "rigify", "arm7")
# The 7-joint arm's "restarts on" bake when the core's default has none (a restart costs one
# attempt only on a frame the warm start did not solve); otherwise "on" is the default settings.
ARM_RESTARTS = 10
# Seed of the 7-joint arm's random goals and of the Rigify controls' offsets (reproducible lines).
SEED = 20261222


class RigifyUnavailable(Exception):
    """Rigify's metarig cannot be made in this Blender: the four-limb case is not run."""


def parse_args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    p = argparse.ArgumentParser(prog="bench_bake.py")
    p.add_argument("--full", action="store_true",
                   help="also run nla.bake where it takes more than a minute (2000 frames)")
    p.add_argument("--frames", type=int, nargs="*", default=[250, 500, 1000, 2000],
                   help="frame counts of the 12-bone chain case")
    p.add_argument("--limb-frames", type=int, default=1000, help="frames of the four-limb case (0: skip)")
    p.add_argument("--rigify-frames", type=int, default=1000,
                   help="frames of the generated Rigify human case (0: skip)")
    p.add_argument("--arm-frames", type=int, default=300,
                   help="frames of the limited 7-joint arm with random goals (0: skip)")
    p.add_argument("--arm-restarts", type=int, default=None,
                   help="restarts of the 7-joint arm's 'restarts on' bake (default: the add-on's "
                        "default settings, which are the core's, or %d if those have none)" % ARM_RESTARTS)
    p.add_argument("--only", nargs="*", choices=CASES, default=list(CASES),
                   help="run only these cases")
    p.add_argument("--repeat", type=int, default=3,
                   help="bakes per case and side (marey and Blender), each on a fresh scene; the "
                        "fastest is printed (the machine is shared: the best run is the least "
                        "disturbed one). Cases of %d frames or more run once per side."
                        % SINGLE_RUN_FRAMES)
    return p.parse_args(argv)


def key_path(obj, frames, fn, every=10):
    """Key obj.location on fn(frame) every `every` frames (Bezier in between, Blender's default)."""
    for f in list(range(1, frames + 1, every)) + [frames]:
        obj.location = fn(f)
        obj.keyframe_insert("location", frame=f)


def chain_scene(frames, n=12):
    """A 12-bone connected chain along +Z (unit bones, slightly zig-zagged), its tip following a
    target on a slow Lissajous path inside 75% of its reach. Returns (goals, chain length)."""
    obj = new_armature("Chain")
    bpy.ops.object.mode_set(mode='EDIT')
    prev = None
    for i in range(n):
        eb = obj.data.edit_bones.new("b%02d" % i)
        x = 0.1 if i % 2 else -0.1
        eb.head = (prev.tail if prev else (0.0, 0.0, 0.0))
        eb.tail = (x, 0.0, eb.head[2] + 0.995)
        if prev:
            eb.parent = prev
            eb.use_connect = True
        prev = eb
    bpy.ops.object.mode_set(mode='OBJECT')
    length = sum(b.length for b in obj.data.bones)
    target = add_empty("Target")
    r = 0.75 * length
    key_path(target, frames, lambda f: (0.5 * r * math.sin(f * 0.013), 0.4 * r * math.sin(f * 0.021),
                                        0.6 * r + 0.2 * r * math.cos(f * 0.017)))
    con = obj.pose.bones["b%02d" % (n - 1)].constraints.new('IK')
    con.target = target
    con.chain_count = n
    return obj, [("b%02d" % (n - 1), target)], length


def ensure_rigify():
    """Enable Rigify once. Checked through its registered operator class, not addon_utils.check:
    fresh() does not unregister add-ons, and enabling an already registered one fails ("already
    registered as a subclass"). default_set=True puts it in the preferences, which its register()
    reads (with default_set=False it stops half-registered with a KeyError)."""
    if hasattr(bpy.types, "OBJECT_OT_armature_human_metarig_add"):
        return
    import addon_utils
    addon_utils.enable("rigify", default_set=True)
    if not hasattr(bpy.types, "OBJECT_OT_armature_human_metarig_add"):
        raise RigifyUnavailable("Rigify's metarig is not available in this Blender")


def limbs_scene(frames):
    """Rigify's human metarig with an IK constraint on each forearm and shin (chain 2), each
    target moving on a path inside 70-90% of its limb's reach around the limb's root, and a pole
    behind the elbow / in front of the knee. Returns (obj, goals, longest chain length)."""
    ensure_rigify()
    bpy.ops.object.armature_human_metarig_add()
    obj = bpy.context.active_object
    goals = []
    for side, sign in (("L", 1.0), ("R", -1.0)):
        for tip, root, kind in (("forearm", "upper_arm", "arm"), ("shin", "thigh", "leg")):
            pb = obj.pose.bones["%s.%s" % (tip, side)]
            rb = obj.pose.bones["%s.%s" % (root, side)]
            shoulder = obj.matrix_world @ rb.head
            reach = pb.bone.length + rb.bone.length
            rest_dir = ((obj.matrix_world @ pb.tail) - shoulder).normalized()
            target = add_empty("T_%s.%s" % (kind, side))
            phase = 0.7 if kind == "arm" else 2.1

            def path(f, o=shoulder, d=rest_dir, r=reach, p=phase, s=sign):
                swing = Vector((s * 0.3 * math.sin(f * 0.02 + p), 0.35 * math.sin(f * 0.031 + p),
                                0.25 * math.cos(f * 0.025 + p)))
                return tuple(o + (d + swing).normalized() * (r * (0.8 + 0.1 * math.sin(f * 0.043 + p))))
            key_path(target, frames, path)
            # poles behind the elbows and in front of the knees (the metarig faces -Y)
            elbow = obj.matrix_world @ rb.tail
            pole = add_empty("P_%s.%s" % (kind, side),
                             tuple(elbow + Vector((0.0, 0.5 if kind == "arm" else -0.5, 0.0))))
            con = pb.constraints.new('IK')
            con.target = target
            con.pole_target = pole
            con.pole_angle = -math.pi / 2
            con.chain_count = 2
            goals.append((pb.name, target))
    length = max(obj.data.bones[n].length + obj.data.bones[n].parent.length for n, _ in goals)
    return obj, goals, length


def tip_error(obj, goals, frames):
    """Largest |tail - target| over frames 1..frames and goals, in armature space, as Blender
    evaluates the armature with its IK constraints muted (so only the baked curves move it)."""
    cons = [c for pb in obj.pose.bones for c in pb.constraints if c.type == 'IK']
    for c in cons:
        c.mute = True
    scene = bpy.context.scene
    worst = 0.0
    for f in range(1, frames + 1):
        scene.frame_set(f)
        inv = obj.matrix_world.inverted()
        for bone, target in goals:
            worst = max(worst, (obj.pose.bones[bone].tail - inv @ target.matrix_world.translation).length)
    return worst


def run_blender(build, frames, repeat=1):
    """The fastest of `repeat` nla.bake runs, each on a fresh scene (as run_marey)."""
    best = None
    for _ in range(max(1, repeat)):
        result = _run_blender_once(build, frames)
        if best is None or result[0] < best[0]:
            best = result
    return best


def _run_blender_once(build, frames):
    fresh()
    obj, goals, length = build(frames)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, frames
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode='POSE')
    # bake exactly the bones marey bakes: those of the IK chains
    chain_bones = set()
    for bone, _ in goals:
        pb = obj.pose.bones[bone]
        con = next(c for c in pb.constraints if c.type == 'IK')
        b, k = pb.bone, 0
        while b is not None and (con.chain_count == 0 or k < con.chain_count):
            chain_bones.add(b.name)
            b, k = b.parent, k + 1
    from marey import anim  # the add-on's Blender-version layer (selection moved in 5.0)
    for pb in obj.pose.bones:
        anim.select_bone(pb, pb.name in chain_bones)
    t0 = time.perf_counter()
    bpy.ops.nla.bake(frame_start=1, frame_end=frames, only_selected=True, visual_keying=True,
                     clear_constraints=False, bake_types={'POSE'})
    dt = time.perf_counter() - t0
    bpy.ops.object.mode_set(mode='OBJECT')
    return dt, tip_error(obj, goals, frames), length


def run_marey(build, frames, repeat=1):
    """The fastest of `repeat` bakes, each on a fresh scene (every run bakes the same numbers;
    the fastest run's result is returned)."""
    best = None
    for _ in range(max(1, repeat)):
        result = _run_marey_once(build, frames)
        if best is None or result[0] < best[0]:
            best = result
    return best


def _run_marey_once(build, frames):
    fresh()
    obj, goals, length = build(frames)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, frames
    bpy.context.view_layer.objects.active = obj
    t0 = time.perf_counter()
    result = bpy.ops.marey.bake_ik(frame_start=1, frame_end=frames, mute_constraints=True)
    dt = time.perf_counter() - t0
    if result != {'FINISHED'}:
        raise RuntimeError("marey.bake_ik returned %s" % result)
    summary = json.loads(scene["marey_bake_last"])
    return dt, tip_error(obj, goals, frames), length, summary


def runs_for(frames, repeat):
    return 1 if frames >= SINGLE_RUN_FRAMES else max(1, repeat)


def stat(runs):
    return "best of %d" % runs if runs > 1 else "one run"


def line(case, frames, marey, blender, length, runs, skipped_note=""):
    m_dt, m_err, _, summary = marey
    s = summary["seconds"]
    parts = ["%-12s %5d frames (%s each side):" % (case, frames, stat(runs)),
             "marey %.3f s (%.1f us/frame; sample %.3f, solve %.4f, write %.3f)"
             % (m_dt, m_dt / frames * 1e6, s["sample"], s["solve"], s["write"])]
    if blender is None:
        parts.append("| blender: %s" % skipped_note)
        parts.append("| tip error marey %.2e (%.1e of chain)" % (m_err, m_err / length))
    else:
        b_dt, b_err, _ = blender
        parts.append("| blender %.3f s | ratio %.1fx" % (b_dt, b_dt / m_dt))
        parts.append("| tip error blender %.2e (%.1e of chain), marey %.2e (%.1e of chain)"
                     % (b_err, b_err / length, m_err, m_err / length))
    print(" ".join(parts), flush=True)


# --- Rigify's generated human: the rig's own IK on its four limbs -----------------------------

def rigify_scene(frames):
    """Rigify's generated human (tests/blender/rigify_rigs.py) with its four limb IK controls
    (hand_ik.L/R, foot_ik.L/R) keyed every 10 frames at seeded random offsets of up to 0.03 (x, y)
    and -0.02..+0.03 (z) from rest (the reach RIGIFY_NOTES.md calls 'well within'). Returns
    (obj, [(control names)])."""
    import random
    blender_tests = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "blender")
    if blender_tests not in sys.path:
        sys.path.insert(0, blender_tests)
    import rigify_rigs
    ok, why = rigify_rigs.rigify_available()
    if not ok:
        raise RigifyUnavailable(why)
    rig = rigify_rigs.generated_rig("human")
    rng = random.Random(SEED)
    controls = rigify_rigs.ik_controls(rig)
    keys = list(range(1, frames + 1, 10)) + [frames]
    for name in controls:
        pb = rig.pose.bones[name]
        for f in keys:
            pb.location = (rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03), rng.uniform(-0.02, 0.03))
            pb.keyframe_insert("location", frame=f)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, frames
    return rig, controls


def _live_ik(rig):
    """(tip bone, target bone, chain length) of each IK constraint Blender evaluates now (not
    muted, influence > 0: the drivers of Rigify's pole switch decide), the goals marey bakes."""
    out = []
    for pb in rig.pose.bones:
        for c in pb.constraints:
            if c.type == 'IK' and not c.mute and c.influence > 0.0 and c.target == rig:
                bones, b = [], pb.bone
                while b is not None and len(bones) < (c.chain_count or 10 ** 6):
                    bones.append(b)
                    b = b.parent
                out.append((pb.name, c.subtarget, sum(x.length for x in bones)))
    return out


def rigify_live_tip_error(rig, goals, frames):
    """The same measure with the rig as it is (Blender's own IK live): what the baked curves should
    reproduce, and the check that the measure's tips and targets are the IK's."""
    scene = bpy.context.scene
    worst = 0.0
    for f in range(1, frames + 1):
        scene.frame_set(f)
        for tip, target, length in goals:
            worst = max(worst, (rig.pose.bones[tip].tail - rig.pose.bones[target].head).length / length)
    return worst


def rigify_tip_errors(rig, goals, frames):
    """Largest |tip - target| / chain over the frames and limbs, as Blender evaluates the baked
    curves with every IK constraint muted AND the drivers on IK constraints' mute/influence
    muted (Rigify's pole switch drives them: a driver would switch a muted IK back on)."""
    ik_paths = {'pose.bones["%s"].constraints["%s"].%s' % (pb.name, c.name, attr)
                for pb in rig.pose.bones for c in pb.constraints if c.type == 'IK'
                for attr in ("mute", "influence")}
    ad = rig.animation_data
    if ad is not None:
        for fc in ad.drivers:  # only the IK's: Rigify drives other constraints' influence too
            if fc.data_path in ik_paths:
                fc.mute = True
    for pb in rig.pose.bones:
        for c in pb.constraints:
            if c.type == 'IK':
                c.mute = True
    scene = bpy.context.scene
    worst = 0.0
    for f in range(1, frames + 1):
        scene.frame_set(f)
        for tip, target, length in goals:
            err = (rig.pose.bones[tip].tail - rig.pose.bones[target].head).length
            worst = max(worst, err / length)
    return worst


def bench_rigify(frames):
    """marey.bake_ik against nla.bake(visual_keying=True) of the same bones (those marey's bake
    wrote), each on a fresh copy of the same animated rig, one run each (nla.bake takes tens of
    seconds at 1000 frames)."""
    try:
        fresh()
        rig, controls = rigify_scene(frames)
    except RigifyUnavailable as err:
        print("rigify_human: not run: %s" % err, flush=True)
        return
    goals = _live_ik(rig)
    bpy.context.view_layer.objects.active = rig
    t0 = time.perf_counter()
    result = bpy.ops.marey.bake_ik(frame_start=1, frame_end=frames, mute_constraints=True)
    m_dt = time.perf_counter() - t0
    if result != {'FINISHED'}:
        raise RuntimeError("marey.bake_ik returned %s" % result)
    summary = json.loads(bpy.context.scene["marey_bake_last"])
    m_err = rigify_tip_errors(rig, goals, frames)

    fresh()
    rig, _ = rigify_scene(frames)
    live_err = rigify_live_tip_error(rig, goals, frames)
    bpy.context.view_layer.objects.active = rig
    bpy.ops.object.mode_set(mode='POSE')
    from marey import anim
    baked = set(summary["bones"])
    for pb in rig.pose.bones:
        anim.select_bone(pb, pb.name in baked)
    t0 = time.perf_counter()
    bpy.ops.nla.bake(frame_start=1, frame_end=frames, only_selected=True, visual_keying=True,
                     clear_constraints=False, bake_types={'POSE'})
    b_dt = time.perf_counter() - t0
    bpy.ops.object.mode_set(mode='OBJECT')
    b_err = rigify_tip_errors(rig, goals, frames)
    s = summary["seconds"]
    print("rigify_human %5d frames (one run each side, %d limbs, %d bones: %s): marey %.3f s "
          "(sample %.3f, solve %.4f, write %.3f; converged %d/%d) | blender %.3f s | ratio %.1fx "
          "| tip error (of chain, baked curves, IK and its drivers muted) blender %.1e, marey %.1e "
          "(Blender's live IK: %.1e)"
          % (frames, len(goals), len(baked), ", ".join(controls), m_dt, s["sample"], s["solve"],
             s["write"], summary["converged_frames"], frames, b_dt, b_dt / m_dt, b_err, m_err,
             live_err),
          flush=True)


# --- a limited 7-joint arm (the KUKA iiwa's layout) with random unrelated 6-D goals --------------

# Bone lengths (the iiwa 14's link offsets, m) and joints: even bones twist about their own axis
# (Y) within +-170 deg (the last +-175), odd bones bend about X within +-120 deg.
ARM_LENGTHS = (0.36, 0.2045, 0.2155, 0.1845, 0.2155, 0.081, 0.126)
ARM_LIMITS_DEG = (170, 120, 170, 120, 170, 120, 175)


def arm7_scene(frames, rng):
    """The arm along +Z, its tip (tail of the last bone) reaching for a target with position and
    rotation (IK use_rotation), keyed once per frame (constant) at the tip's pose for seeded random
    joint angles within the limits: every goal is reachable, no two frames related."""
    from mathutils import Matrix
    obj = new_armature("Arm7")
    bpy.ops.object.mode_set(mode='EDIT')
    prev, z = None, 0.0
    for i, length in enumerate(ARM_LENGTHS):
        eb = obj.data.edit_bones.new("j%d" % (i + 1))
        eb.head, eb.tail = (0.0, 0.0, z), (0.0, 0.0, z + length)
        z += length
        if prev is not None:
            eb.parent, eb.use_connect = prev, True
        prev = eb
    bpy.ops.object.mode_set(mode='OBJECT')
    for i, pb in enumerate(obj.pose.bones):
        lim = math.radians(ARM_LIMITS_DEG[i])
        pb.rotation_mode = 'XYZ'
        if i % 2 == 0:  # twist about Y
            pb.lock_ik_x = pb.lock_ik_z = True
            pb.use_ik_limit_y, pb.ik_min_y, pb.ik_max_y = True, -lim, lim
        else:           # bend about X
            pb.lock_ik_y = pb.lock_ik_z = True
            pb.use_ik_limit_x, pb.ik_min_x, pb.ik_max_x = True, -lim, lim
    target = add_empty("Arm7Target")
    target.rotation_mode = 'QUATERNION'
    tip = obj.pose.bones[-1]
    layer = bpy.context.view_layer
    for f in range(1, frames + 1):
        for i, pb in enumerate(obj.pose.bones):
            a = rng.uniform(-1.0, 1.0) * math.radians(ARM_LIMITS_DEG[i])
            pb.rotation_euler = (0.0, a, 0.0) if i % 2 == 0 else (a, 0.0, 0.0)
        layer.update()
        m = obj.matrix_world @ tip.matrix
        rot = m.to_quaternion().to_matrix().to_4x4()
        target.matrix_world = Matrix.Translation(obj.matrix_world @ tip.tail) @ rot
        target.keyframe_insert("location", frame=f)
        target.keyframe_insert("rotation_quaternion", frame=f)
    for fc in anim.fcurves(target):
        for k in fc.keyframe_points:
            k.interpolation = 'CONSTANT'
    for pb in obj.pose.bones:
        pb.rotation_euler = (0.0, 0.0, 0.0)
    con = tip.constraints.new('IK')
    con.target, con.chain_count, con.use_rotation = target, len(ARM_LENGTHS), True
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, frames
    bpy.context.view_layer.objects.active = obj
    return obj


def bench_arm7(frames, restarts):
    """The same random goals baked with restarts off and on: frames converged and solve time per
    frame (the bake's own solve timing, FramesResult: sampling and writing are the same work)."""
    import random
    global anim
    from marey import anim, props
    if restarts is None:
        on = ("default", props.DEFAULT_RESTARTS) if props.DEFAULT_RESTARTS > 0 else ("on", ARM_RESTARTS)
    else:
        on = ("on", restarts)
    cases = []
    for label, r in (("off", 0), on):
        fresh()
        arm7_scene(frames, random.Random(SEED))
        t0 = time.perf_counter()
        result = bpy.ops.marey.bake_ik(frame_start=1, frame_end=frames, restarts=r, mute_constraints=True)
        dt = time.perf_counter() - t0
        if result != {'FINISHED'}:
            raise RuntimeError("marey.bake_ik returned %s" % result)
        s = json.loads(bpy.context.scene["marey_bake_last"])
        cases.append((label, r, s, dt))
    parts = []
    for label, r, s, dt in cases:
        parts.append("restarts %s (%d, time cap %g s): solved %.1f%% (%d/%d), solve %.1f us/frame "
                     "(bake %.3f s), max error %.1e of chain"
                     % (label, r, s["time_cap"], 100.0 * s["converged_frames"] / frames,
                        s["converged_frames"], frames,
                        s["seconds"]["solve"] / frames * 1e6, dt,
                        s["max_position_error"] / s["chain_length"]))
    print("arm7_limited %4d frames (random 6-D goals, limits +-170/+-120 deg): %s"
          % (frames, " | ".join(parts)), flush=True)


def main():
    args = parse_args()
    load_addon()
    print("bench_bake: Blender %s, nla.bake(visual_keying=True) of Blender's IK vs marey.bake_ik "
          "(both sides: best of %d runs below %d frames, one run from %d frames)"
          % (bpy.app.version_string, args.repeat, SINGLE_RUN_FRAMES, SINGLE_RUN_FRAMES), flush=True)
    for frames in args.frames if "chain12" in args.only else ():
        runs = runs_for(frames, args.repeat)
        marey = run_marey(chain_scene, frames, runs)
        if frames >= SLOW_BLENDER_FRAMES and not args.full:
            line("chain12", frames, marey, None, marey[2], runs,
                 "not run, NO same-run baseline for this line (skipped from %d frames: over 60 s "
                 "in Blender 3.4; run with --full for it)" % frames)
            continue
        blender = run_blender(chain_scene, frames, runs)
        line("chain12", frames, marey, blender, marey[2], runs)
    if args.limb_frames and "metarig4limb" in args.only:
        runs = runs_for(args.limb_frames, args.repeat)
        try:
            ensure_rigify()
        except RigifyUnavailable as err:  # only this: a failure of either bake propagates
            print("metarig4limb: not run: %s" % err, flush=True)
        else:
            marey = run_marey(limbs_scene, args.limb_frames, runs)
            blender = run_blender(limbs_scene, args.limb_frames, runs)
            line("metarig4limb", args.limb_frames, marey, blender, marey[2], runs)
    if args.rigify_frames and "rigify" in args.only:
        bench_rigify(args.rigify_frames)
    if args.arm_frames and "arm7" in args.only:
        bench_arm7(args.arm_frames, args.arm_restarts)
    if not args.full and "chain12" in args.only and any(f >= SLOW_BLENDER_FRAMES for f in args.frames):
        print("note: lines of %d+ frames have no Blender baseline in this run; the figures to "
              "quote come from --full" % SLOW_BLENDER_FRAMES, flush=True)
    return 0


if __name__ == "__main__":
    run_script(main)
