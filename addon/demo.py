# SPDX-License-Identifier: GPL-3.0-or-later
"""marey's headless demo, the README's main job.

    blender -b --factory-startup --python addon/demo.py -- [--out DIR]

Sections (one function each, called from main(); later sections, such as the IK bake, are added
the same way):

1. gimbal: an XYZ Euler track that passes through Y = 90 degrees, keyed the naive way (each frame
   converted on its own, as a plain bake or an importer does), so X and Z flip by 180 degrees
   where Y crosses 90. marey rebakes it flip-free as quaternion curves
   (_marey.euler_track_to_quat: sign-continuous) and as compatible Euler curves
   (_marey.quat_track_to_euler). For each version the demo prints the largest change of a curve
   between keys and the largest rotation between samples 1/10 frame apart, as Blender
   interpolates the curves.
2. slerp: two keyed orientations 150 degrees apart, in-betweened by slerp and by lerp
   (component-wise, then normalized: what linear quaternion F-curves give); prints the min and
   max angular speed of each: slerp's is constant, lerp's is not.
3. ik: two copies of an 8-bone chain whose tip follows a moving empty, 200 frames; one
   baked by marey.bake_ik, the other by Blender's nla.bake(visual_keying=True) of its own IK;
   prints both times and both tip errors as Blender evaluates the baked curves (IK muted).
4. retarget: ../shared/data/bvh/cmu31_jumping_jacks.bvh onto Rigify's human metarig
   (retarget.retarget_clip), with its quality report; skipped (and said) without ../shared.

Everything it makes is saved to DIR/marey_demo.blend (default: out/ in the repository, created).
It needs nothing outside the repository and exits 0 on success, 1 on any error.
"""
import argparse
import math
import os
import sys
import time
import traceback
from array import array

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
if HERE not in sys.path:  # a development tool run as a script: its sibling dev_loader
    sys.path.insert(0, HERE)

import bpy  # noqa: E402

import dev_loader  # noqa: E402

# The add-on from this source tree, as the package `marey`, registered (for bpy.ops.marey), its
# core, and its layer over Blender versions.
marey = dev_loader.load()
from marey import _marey, anim  # noqa: E402

DEG = math.pi / 180.0
SUBSTEPS = 10  # samples per frame when measuring what Blender's curve interpolation produces


def parse_args(argv):
    args = argv[argv.index("--") + 1:] if "--" in argv else []
    p = argparse.ArgumentParser(prog="blender -b --factory-startup --python addon/demo.py --",
                                description="marey's headless demo")
    p.add_argument("--out", default=os.path.join(REPO, "out"),
                   help="output folder for marey_demo.blend (default: out/ in the repository)")
    return p.parse_args(args)


def say(section, text):
    print(f"[{section}] {text}", flush=True)


# ---------------------------------------------------------------------------------------------
# Helpers: bulk F-curve writes and reads
# ---------------------------------------------------------------------------------------------

def key_channels(obj, data_path, frames, values, width, group):
    """Key `width` channels of obj.data_path at `frames` from flat `values` (len(frames) * width)
    in bulk: keyframe_points.add + foreach_set (new points get Blender's default Bezier
    interpolation with auto-clamped handles, recomputed by fcurve.update()). The curves come
    from anim.py, the add-on's one layer over Blender versions (slotted actions from 4.4)."""
    channels = anim.ensure_channels(obj)
    n = len(frames)
    for index in range(width):
        fc = channels.ensure(data_path, index, group)
        fc.keyframe_points.add(n)
        co = array("f", [0.0] * (2 * n))
        co[0::2] = array("f", frames)
        co[1::2] = array("f", values[index::width])
        fc.keyframe_points.foreach_set("co", co)
        fc.update()


def sample_channels(obj, data_path, width, frame_start, frame_end, substeps):
    """Evaluate the channels' F-curves (Blender's own interpolation) every 1/substeps frame."""
    channels = anim.channels(obj)
    curves = [channels.find(data_path, i) for i in range(width)]
    count = (frame_end - frame_start) * substeps + 1
    out = array("d", bytes(8 * width * count))
    for s in range(count):
        frame = frame_start + s / substeps
        for i, fc in enumerate(curves):
            out[width * s + i] = fc.evaluate(frame)
    return out


def max_step_angle(quats):
    """Largest rotation angle between consecutive quaternions of a flat n*4 buffer (any norm)."""
    worst = 0.0
    prev = None
    for i in range(0, len(quats), 4):
        q = _marey.quat_normalize(quats[i:i + 4])
        if prev is not None:
            worst = max(worst, _marey.quat_angle(prev, q))
        prev = q
    return worst


def max_key_change(values, width):
    """Largest change of any one channel between consecutive keys (flat n*width buffer)."""
    return max(abs(values[i] - values[i - width]) for i in range(width, len(values)))


def max_pose_difference(scene, objects, frames):
    """Largest angle between the world rotations of `objects` as Blender evaluates them, over
    the given frames (the first object is the reference)."""
    worst = 0.0
    for f in frames:
        scene.frame_set(f)
        ref = tuple(objects[0].matrix_world.to_quaternion())
        for obj in objects[1:]:
            worst = max(worst, _marey.quat_angle(ref, tuple(obj.matrix_world.to_quaternion())))
    return worst


# ---------------------------------------------------------------------------------------------
# Section 1: an Euler track through gimbal lock, rebaked flip-free
# ---------------------------------------------------------------------------------------------

def wrap_angle(a):
    """An angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def naive_euler_track(frames):
    """The motion: X and Z turn slowly while Y sweeps from 30 to 150 degrees, through 90. Each
    frame is stored on its own the textbook way, Y = asin(...) in [-90, 90] and X, Z in
    [-180, 180), as a per-frame bake or an importer without a previous frame does: past Y = 90
    that is the other triple of the same rotation, (x + 180, 180 - y, z + 180) wrapped, so X and
    Z flip by 180 degrees from one key to the next."""
    angles = array("d")
    n = len(frames)
    for k in range(n):
        u = k / (n - 1)
        x, y, z = 20 * DEG * math.sin(2 * math.pi * u), (30 + 120 * u) * DEG, 40 * DEG * u
        if y > math.pi / 2:
            x, y, z = x + math.pi, math.pi - y, z + math.pi
        angles.extend((wrap_angle(x), y, wrap_angle(z)))
    return angles


def section_gimbal(scene, report):
    frame_start, frame_end = 1, 97
    frames = list(range(frame_start, frame_end + 1))
    euler = naive_euler_track(frames)

    src = bpy.data.objects.new("GimbalEulerNaive", None)
    src.empty_display_type = "ARROWS"
    src.rotation_mode = "XYZ"
    scene.collection.objects.link(src)
    key_channels(src, "rotation_euler", frames, euler, 3, "Object Transforms")

    t0 = time.perf_counter()
    quats = _marey.euler_track_to_quat(euler, "XYZ")            # n*4, sign-continuous
    compat = _marey.quat_track_to_euler(quats, "XYZ")           # n*3, no flips, no 2 pi jumps
    t_rebake = time.perf_counter() - t0

    dst_q = bpy.data.objects.new("GimbalQuatMarey", None)
    dst_q.empty_display_type = "ARROWS"
    dst_q.rotation_mode = "QUATERNION"
    dst_q.location.x = 3.0
    scene.collection.objects.link(dst_q)
    key_channels(dst_q, "rotation_quaternion", frames, quats, 4, "Object Transforms")

    dst_e = bpy.data.objects.new("GimbalEulerMarey", None)
    dst_e.empty_display_type = "ARROWS"
    dst_e.rotation_mode = "XYZ"
    dst_e.location.x = 6.0
    scene.collection.objects.link(dst_e)
    key_channels(dst_e, "rotation_euler", frames, compat, 3, "Object Transforms")

    # What Blender plays back: the curves sampled between the keys, as rotations.
    s_naive = _marey.euler_to_quat_batch(
        sample_channels(src, "rotation_euler", 3, frame_start, frame_end, SUBSTEPS), "XYZ")
    s_quat = sample_channels(dst_q, "rotation_quaternion", 4, frame_start, frame_end, SUBSTEPS)
    s_compat = _marey.euler_to_quat_batch(
        sample_channels(dst_e, "rotation_euler", 3, frame_start, frame_end, SUBSTEPS), "XYZ")

    y = euler[1::3]
    say("gimbal", f"XYZ Euler track, frames {frame_start}-{frame_end}: intended Y sweeps 30 -> 150 deg; "
                  f"naive keys reach Y max {max(y) / DEG:.2f} deg then fold back")
    rows = [
        ("naive Euler keys", max_key_change(euler, 3), max_step_angle(s_naive)),
        ("marey quaternion", max_key_change(quats, 4), max_step_angle(s_quat)),
        ("marey compat Euler", max_key_change(compat, 3), max_step_angle(s_compat)),
    ]
    for name, key_change, step in rows:
        # quaternion components are unitless; Euler curves are angles
        kc = f"{key_change:.4f}" if "quaternion" in name else f"{key_change / DEG:.2f} deg"
        say("gimbal", f"{name:<20} max curve change between keys {kc:>10}   "
                      f"max rotation between 1/{SUBSTEPS}-frame samples {step / DEG:8.3f} deg")
    say("gimbal", f"marey compat Euler keeps Y continuous: {min(compat[1::3]) / DEG:.2f} -> "
                  f"{max(compat[1::3]) / DEG:.2f} deg")
    same = max_pose_difference(scene, (src, dst_q, dst_e), frames)
    say("gimbal", f"Blender's evaluated pose at every key: max angle between the three versions "
                  f"{same / DEG:.2e} deg (same poses, different curves)")
    say("gimbal", f"rebaked {len(frames)} frames in {1e3 * t_rebake:.3f} ms "
                  f"(euler_track_to_quat + quat_track_to_euler)")
    report["gimbal_naive_max_step_deg"] = rows[0][2] / DEG
    report["gimbal_quat_max_step_deg"] = rows[1][2] / DEG
    report["gimbal_compat_max_step_deg"] = rows[2][2] / DEG
    # Self-checks: the pose is kept (float32 curves: ~1e-7 rad, so 1e-5 rad is generous) and the
    # flips are gone (at least 10x smaller worst step).
    if same > 1e-5:
        raise RuntimeError("demo: the rebaked curves do not give the same pose at the keys")
    if not rows[1][2] < rows[0][2] / 10 or not rows[2][2] < rows[0][2] / 10:
        raise RuntimeError("demo: the rebaked tracks still jump (see the lines above)")


# ---------------------------------------------------------------------------------------------
# Section 2: slerp's constant angular speed against lerp's
# ---------------------------------------------------------------------------------------------

def angular_speeds(quats, dt):
    """Angle between consecutive samples divided by the parameter step."""
    speeds = []
    prev = None
    for i in range(0, len(quats), 4):
        q = _marey.quat_normalize(quats[i:i + 4])
        if prev is not None:
            speeds.append(_marey.quat_angle(prev, q) / dt)
        prev = q
    return speeds


def section_slerp(scene, report):
    q0 = _marey.axis_angle_to_quat((0.0, 0.0, 1.0), 0.0)
    q1 = _marey.axis_angle_to_quat((1.0, 1.0, 0.0), 150 * DEG)
    angle = _marey.quat_angle(q0, q1)
    samples = 101
    dt = 1.0 / (samples - 1)
    t = array("d", [i * dt for i in range(samples)])
    a = array("d", q0) * samples
    b = array("d", q1) * samples
    slerped = _marey.slerp_batch(a, b, t)
    lerped = array("d")
    for ti in t:
        lerped.extend(_marey.nlerp(q0, q1, ti))

    v_slerp = angular_speeds(slerped, dt)
    v_lerp = angular_speeds(lerped, dt)
    say("slerp", f"two orientations {angle / DEG:.1f} deg apart, {samples} samples of t in [0, 1]")
    say("slerp", f"slerp angular speed min {min(v_slerp) / DEG:8.3f}  max {max(v_slerp) / DEG:8.3f} deg per unit t "
                 f"(constant: the angle, {angle / DEG:.3f})")
    say("slerp", f"lerp  angular speed min {min(v_lerp) / DEG:8.3f}  max {max(v_lerp) / DEG:8.3f} deg per unit t "
                 f"(normalized lerp: fast in the middle, slow at the ends)")
    report["slerp_speed_spread"] = (max(v_slerp) - min(v_slerp)) / angle
    report["lerp_speed_spread"] = (max(v_lerp) - min(v_lerp)) / angle

    frames = list(range(1, samples + 1))
    for name, quats, x in (("SlerpMarey", slerped, 0.0), ("LerpNormalized", lerped, 3.0)):
        obj = bpy.data.objects.new(name, None)
        obj.empty_display_type = "ARROWS"
        obj.rotation_mode = "QUATERNION"
        obj.location = (x, -4.0, 0.0)
        scene.collection.objects.link(obj)
        key_channels(obj, "rotation_quaternion", frames, quats, 4, "Object Transforms")
    if report["slerp_speed_spread"] > 1e-6:
        raise RuntimeError("demo: slerp's angular speed is not constant")


# ---------------------------------------------------------------------------------------------
# Section 3: IK baked by marey and by Blender's nla.bake(visual_keying=True)
# ---------------------------------------------------------------------------------------------

IK_BONES = 8         # bones of the demo chain, one unit each
IK_FRAMES = 200      # frames baked by both


def _ik_chain(scene, name, x):
    """A connected zig-zag chain along +Z at x, with an IK constraint on its tip reaching an
    empty that moves on a slow Lissajous path inside 75% of the chain's reach."""
    arm = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, arm)
    scene.collection.objects.link(obj)
    obj.location.x = x
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    prev = None
    for i in range(IK_BONES):
        eb = arm.edit_bones.new(f"b{i:02d}")
        eb.head = prev.tail if prev else (0.0, 0.0, 0.0)
        eb.tail = (0.1 if i % 2 else -0.1, 0.0, eb.head[2] + 0.995)
        if prev:
            eb.parent, eb.use_connect = prev, True
        prev = eb
    bpy.ops.object.mode_set(mode="OBJECT")
    target = bpy.data.objects.new(name + "Target", None)
    target.empty_display_type = "SPHERE"
    target.empty_display_size = 0.2
    scene.collection.objects.link(target)
    r = 0.75 * IK_BONES
    for f in list(range(1, IK_FRAMES + 1, 10)) + [IK_FRAMES]:
        target.location = (x + 0.5 * r * math.sin(f * 0.05), 0.4 * r * math.sin(f * 0.08),
                           0.6 * r + 0.2 * r * math.cos(f * 0.06))
        target.keyframe_insert("location", frame=f)
    con = obj.pose.bones[f"b{IK_BONES - 1:02d}"].constraints.new("IK")
    con.target, con.chain_count = target, IK_BONES
    return obj, target


def _ik_tip_error(scene, obj, target):
    """Largest |tip - target| over the frames as Blender evaluates the baked curves (IK muted)."""
    tip = obj.pose.bones[f"b{IK_BONES - 1:02d}"]
    for pb in obj.pose.bones:
        for c in pb.constraints:
            c.mute = True
    worst = 0.0
    for f in range(1, IK_FRAMES + 1):
        scene.frame_set(f)
        goal = obj.matrix_world.inverted() @ target.matrix_world.translation
        worst = max(worst, (tip.tail - goal).length)
    return worst


def section_ik(scene, report):
    old = scene.frame_start, scene.frame_end
    scene.frame_start, scene.frame_end = 1, IK_FRAMES
    ours, our_target = _ik_chain(scene, "IKChainMarey", -4.0)
    theirs, their_target = _ik_chain(scene, "IKChainBlender", 4.0)
    length = sum(b.length for b in ours.data.bones)

    bpy.context.view_layer.objects.active = ours
    t0 = time.perf_counter()
    bpy.ops.marey.bake_ik(frame_start=1, frame_end=IK_FRAMES, mute_constraints=True)
    t_marey = time.perf_counter() - t0

    for obj in scene.objects:
        obj.select_set(obj == theirs)
    bpy.context.view_layer.objects.active = theirs
    bpy.ops.object.mode_set(mode="POSE")
    bpy.ops.pose.select_all(action="SELECT")
    t0 = time.perf_counter()
    bpy.ops.nla.bake(frame_start=1, frame_end=IK_FRAMES, only_selected=True, visual_keying=True,
                     clear_constraints=False, bake_types={"POSE"})
    t_blender = time.perf_counter() - t0
    bpy.ops.object.mode_set(mode="OBJECT")

    e_marey = _ik_tip_error(scene, ours, our_target)
    e_blender = _ik_tip_error(scene, theirs, their_target)
    say("ik", f"{IK_BONES}-bone chain ({length:.2f} units), tip following a moving target, "
              f"{IK_FRAMES} frames baked to curves")
    say("ik", f"marey.bake_ik              {t_marey:8.3f} s   tip error max {e_marey:.2e} "
              f"({e_marey / length:.1e} of the chain)")
    say("ik", f"nla.bake(visual_keying)    {t_blender:8.3f} s   tip error max {e_blender:.2e} "
              f"({e_blender / length:.1e} of the chain)")
    say("ik", f"marey is {t_blender / t_marey:.1f}x faster; errors as Blender evaluates the baked "
              f"curves with the IK constraints muted")
    report["ik_marey_s"], report["ik_blender_s"] = t_marey, t_blender
    report["ik_marey_rel_error"], report["ik_blender_rel_error"] = e_marey / length, e_blender / length
    scene.frame_start, scene.frame_end = old
    # Self-check: issue #4's bound for a bake (1e-5 of the chain, Blender evaluating).
    if e_marey > 1e-5 * length:
        raise RuntimeError("demo: marey's baked chain misses its target (see the lines above)")


# ---------------------------------------------------------------------------------------------

# The shared BVH clips beside the repository (../shared/data/bvh, or $MAREY_BVH_DIR); the retarget
# section skips, saying so, when they are absent.
RETARGET_CLIP = "cmu31_jumping_jacks.bvh"


def section_retarget(scene, report):
    """A shared mocap clip retargeted onto Rigify's human metarig (marey.retarget's work:
    bone map, rest alignment, rotation transfer, feet locked by IK), with the quality report."""
    folder = os.environ.get("MAREY_BVH_DIR") or os.path.join(os.path.dirname(REPO), "shared", "data", "bvh")
    path = os.path.join(folder, RETARGET_CLIP)
    if not os.path.isfile(path):
        say("retarget", "skipped: no %s (put ../shared/data/bvh beside the repository or set "
            "MAREY_BVH_DIR)" % path)
        return
    import addon_utils
    if not any(m.__name__ == "rigify" for m in addon_utils.modules()):
        say("retarget", "skipped: this Blender has no Rigify")
        return
    addon_utils.enable("rigify", default_set=True)
    bpy.ops.object.armature_human_metarig_add()
    rig = bpy.context.active_object
    rig.location.x = 3.0
    from marey import retarget
    lines = []
    t0 = time.perf_counter()
    summary = retarget.retarget_clip(rig, path, log=lines.append, frame_start=1)
    dt = time.perf_counter() - t0
    q = summary["quality"]
    slide = max((v["max"] for v in q["foot_slide"].values()), default=0.0)
    say("retarget", "%s (%d frames, map %s -> %s, %d bones) onto Rigify's metarig in %.3f s; joint "
        "direction error mean %.2f deg, worst %.2f deg; foot slide in contacts max %.2g of the leg a "
        "frame; IK not converged on %d frames; action '%s'"
        % (RETARGET_CLIP, summary["frames"], summary["bone_map"]["source"],
           summary["bone_map"]["target"], len(summary["written_bones"]), dt,
           q["direction_error_deg"]["mean"], q["direction_error_deg"]["max"],
           slide / q["target_leg"], len(q["ik_failed_frames"]), summary["action"]))
    scene.frame_end = max(scene.frame_end, summary["frames"])
    report["retarget"] = summary


SECTIONS = [
    ("gimbal", section_gimbal),
    ("slerp", section_slerp),
    ("ik", section_ik),
    ("retarget", section_retarget),
]


def main(argv=None):
    opts = parse_args(sys.argv if argv is None else argv)
    t0 = time.perf_counter()
    print(f"marey demo: _marey {_marey.__version__} from {_marey.__file__}; Blender {bpy.app.version_string}")
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 101
    report = {}
    for name, section in SECTIONS:
        section(scene, report)
    os.makedirs(opts.out, exist_ok=True)
    path = os.path.join(os.path.abspath(opts.out), "marey_demo.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path, check_existing=False)
    print(f"marey demo: saved {path}; done in {time.perf_counter() - t0:.2f} s")
    return 0


if __name__ == "__main__":
    try:
        code = main()
    except Exception:  # a demo failure must show as a non-zero exit status, not Blender's 0
        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.exit(code)
