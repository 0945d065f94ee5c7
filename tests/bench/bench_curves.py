# SPDX-License-Identifier: GPL-3.0-or-later
"""Curve-writing benchmark, inside Blender: the add-on's bulk writes (bone_rotation.py, fcurves.py) against baselines in
the same run.

    blender -b --factory-startup --python tests/bench/bench_curves.py -- [--frames 2000] [--repeat 9] [--profile]

Cases (each the best of --repeat runs, in thread CPU time so that waiting on a loaded machine
does not count; the page faults of newly allocated keys do, they are part of the cost):
- bake: write_bone_rotation of 12 bones x N frames into an empty action (48 quaternion curves,
  the write step of marey.bake_ik), then the same range again (a re-bake), then a middle tenth
  of it (a partial re-bake with kept keys on both sides);
- replace: replace_keys of 10000 keys x 3 curves, then 6000 of them in the middle.
Baselines: the floor, the RNA calls any bulk write of the resulting keys needs (clear, add,
foreach_set of co, interpolation and the three elastic settings, update) on the same curves,
printed with its ratio on every line (bake, re-bake and partial re-bake end with the same keys,
so they share the floor; so do the two replace_keys cases); and for the bake, Blender's per-key
keyframe_points.insert(options={'FAST'}) at the full N frames on 2 bones' curves, scaled by 6 to
12 bones (linear: the curves are independent).
--profile adds cProfile's top functions (by own time) of one bake write and one re-bake. (Blender's
RNA methods such as keyframe_points.add and fcurve.update are not Python functions: their time
shows as the own time of the function that calls them, _replace_one.)
"""
import argparse
import math
import os
import sys
import time
from array import array

import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_common import fresh, load_addon, new_armature, run_script  # noqa: E402

BONES = 12
# Blender's per-key insert is timed on this many bones' curves at the full N frames and scaled
# by BONES / INSERT_BONES: the curves are independent, so the cost is linear in their number
# (not in N: each insert grows its curve's array, which is why it is measured at N).
INSERT_BONES = 2


def parse_args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    p = argparse.ArgumentParser(prog="bench_curves.py")
    p.add_argument("--frames", type=int, default=2000, help="frames per bone (default 2000)")
    p.add_argument("--repeat", type=int, default=9, help="runs per case; the best is printed")
    p.add_argument("--profile", action="store_true", help="also print cProfile's view of the bake write")
    return p.parse_args(argv)


def load_curves():
    """The add-on's curve-writing modules: (anim, fcurves, bone_rotation)."""
    load_addon()
    from marey import anim, bone_rotation, fcurves
    return anim, fcurves, bone_rotation


def rig():
    fresh()
    obj = new_armature("R")
    bpy.ops.object.mode_set(mode="EDIT")
    for i in range(BONES):
        eb = obj.data.edit_bones.new("b%02d" % i)
        eb.head, eb.tail = (0.0, 0.0, float(i)), (0.0, 0.0, float(i + 1))
    bpy.ops.object.mode_set(mode="OBJECT")
    return obj


def track(n):
    """n unit quaternions turning steadily about a tilted axis (a smooth baked track)."""
    from mathutils import Quaternion
    out = array("d")
    for k in range(n):
        out.extend(Quaternion((0.3, 1.0, -0.2), 0.01 * k) @ Quaternion((1.0, 0.0, 0.0), 0.4))
    return out


def best(repeat, run, setup=None):
    t_best = math.inf
    for _ in range(repeat):
        state = setup() if setup else None
        t0 = time.thread_time()
        run(state)
        t_best = min(t_best, time.thread_time() - t0)
    return t_best


def floor_writer(fcs, frames, values):
    """A run for best(): the floor, clear + add + foreach_set of co, interpolation (LINEAR) and
    the three elastic settings + update, writing values[i] at `frames` into fcs[i]."""
    n = len(frames)
    cos = []
    for v in values:
        co = array("d", bytes(16 * n))
        co[0::2] = array("d", frames)
        co[1::2] = array("d", v)
        cos.append(co)
    ipo = array("i", [1] * n)
    elastic = array("f", [1.0] * n)

    def run(_):
        for fc, co in zip(fcs, cos):
            kp = fc.keyframe_points
            kp.clear()
            kp.add(n)
            kp.foreach_set("co", co)
            kp.foreach_set("interpolation", ipo)
            for attr in ("back", "amplitude", "period"):
                kp.foreach_set(attr, elastic)
            fc.update()
    return run


def main():
    args = parse_args()
    anim, fcurves, bone_rotation = load_curves()
    N = args.frames
    frames = array("d", range(1, N + 1))
    quats = track(N)
    names = ["b%02d" % i for i in range(BONES)]

    def write(obj, fr=frames, q=quats, rng=None):
        for name in names:
            bone_rotation.write_bone_rotation(obj, name, fr, q, frame_range=rng)

    def baked():
        obj = rig()
        write(obj)
        return obj

    t_first = best(args.repeat, write, rig)
    t_again = best(args.repeat, write, baked)
    lo, hi = 1 + (9 * N) // 20, 1 + (11 * N) // 20
    part_frames = array("d", range(lo, hi + 1))
    part_quats = quats[4 * (lo - 1):4 * hi]
    t_part = best(args.repeat, lambda obj: write(obj, part_frames, part_quats), baked)

    # The floor on the very curves of a bake: the RNA calls any bulk write of the resulting
    # keys needs. A re-bake and a partial re-bake end with the same N keys per curve (a partial
    # one also keeps the keys outside its range, which a bulk write must write back), so this
    # floor is their baseline too.
    obj = baked()
    fcs = anim.fcurves(obj)
    t_floor = best(args.repeat, floor_writer(fcs, frames, [quats[i::4] for i in range(4)] * BONES))

    # Blender's per-key insert at N frames, on INSERT_BONES bones, scaled to BONES.
    def per_key(obj):
        for name in names[:INSERT_BONES]:
            for i, fc in enumerate(fcurves.channel_fcurves(obj, fcurves.bone_path(name, "rotation_quaternion"), 4)):
                ins = fc.keyframe_points.insert
                for k in range(N):
                    ins(frames[k], quats[4 * k + i], options={"FAST"})
            for fc in anim.fcurves(obj):
                fc.update()
    insert_runs = max(1, args.repeat // 3)  # each run takes seconds: fewer, and the line says so
    t_insert = best(insert_runs, per_key, rig) * BONES / INSERT_BONES

    keys = BONES * 4 * N
    print("bench_curves: Blender %s, %d bones x %d frames = %d quaternion keys (best of %d, thread CPU time)"
          % (bpy.app.version_string, BONES, N, keys, args.repeat))
    print("bake write   %7.4f s (%.2f us/key) | floor %7.4f s | ratio to floor %.2f | per-key insert "
          "%.3f s (best of %d; %d frames on %d bones, x%d), ratio %.1fx"
          % (t_first, 1e6 * t_first / keys, t_floor, t_first / t_floor, t_insert, insert_runs, N,
             INSERT_BONES, BONES // INSERT_BONES, t_insert / t_first))
    print("re-bake      %7.4f s (%.2f us/key) | same range again | floor %7.4f s | ratio to floor %.2f"
          % (t_again, 1e6 * t_again / keys, t_floor, t_again / t_floor))
    print("partial      %7.4f s | frames %d-%d of 1-%d again, kept keys on both sides | floor (all %d "
          "keys rewritten) %7.4f s | ratio to floor %.2f"
          % (t_part, lo, hi, N, keys, t_floor, t_part / t_floor))

    # replace_keys: 10000 keys x 3, then 6000 of them.
    bulk = bpy.data.objects.new("Bulk", None)
    loc = fcurves.channel_fcurves(bulk, "location", 3)
    n = 10000
    fr = array("d", range(n))
    vals = array("d", (math.sin(0.001 * i) for i in range(3 * n)))

    def fill(_=None):
        for fc in loc:
            fc.keyframe_points.clear()
    t_write = best(args.repeat, lambda _: fcurves.replace_keys(loc, fr, vals, 3), fill)
    t_replace = best(args.repeat, lambda _: fcurves.replace_keys(loc, fr[2000:8000], vals[6000:24000], 3),
                     lambda: fcurves.replace_keys(loc, fr, vals, 3))
    # Both end with the same 10000 keys per curve: one floor for both.
    t_loc_floor = best(args.repeat, floor_writer(loc, fr, [vals[i::3] for i in range(3)]))
    print("replace_keys 10000 x 3: write %.4f s, replace 6000 x 3 in the middle %.4f s | floor "
          "(10000 x 3 keys) %.4f s | ratios to floor %.2f, %.2f"
          % (t_write, t_replace, t_loc_floor, t_write / t_loc_floor, t_replace / t_loc_floor))

    if args.profile:
        import cProfile
        import io
        import pstats
        obj = rig()
        prof = cProfile.Profile()
        prof.enable()
        write(obj)
        write(obj)
        prof.disable()
        text = io.StringIO()
        pstats.Stats(prof, stream=text).sort_stats("tottime").print_stats(12)
        print("cProfile of one bake write + one re-bake (12 bones x %d frames):" % N)
        print(text.getvalue())
    return 0


if __name__ == "__main__":
    run_script(main)
