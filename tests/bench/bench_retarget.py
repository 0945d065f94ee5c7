# SPDX-License-Identifier: GPL-3.0-or-later
"""Retarget benchmark, inside Blender: marey's retarget against the usual add-on approach, in the
same run, on Rigify's generated human rig; then a batch of the four shared clips through the CLI
with --jobs 2 against --jobs 1.

    blender -b --factory-startup --python tests/bench/bench_retarget.py -- [--frames 1000]

Case 1: the first --frames frames of ../shared/data/bvh/rokoko_jesse_dance.bvh (1007 frames at
100 fps) onto a fresh copy of the generated rig.
  marey: retarget.retarget_clip (bone map, rest alignment, rotation transfer, inverse FK, foot
         IK with locking, quaternion curves written), timed whole.
  usual: the clip imported as an armature (marey.import_bvh's import_file: the same armature
         Blender's importer builds), scaled by the leg ratio so world positions match; on each
         mapped FK control a Copy Rotation (world to world) from its source bone, a Copy
         Location on the torso from the source hips, the same Rigify switches (IK_FK, neck and
         head follow) as marey sets; then nla.bake(visual_keying=True, clear_constraints=True,
         only_selected) of the mapped controls over the frames. Timed from the constraints to
         the end of the bake (the import is not counted).
  Both: direction error per mapped joint as Blender evaluates the rig (tests/blender/
  retarget_probe.py, every 20th frame): mean over joints and frames, and the worst frame.
Case 2: `cli.py retarget` of the four shared clips onto a .blend of the generated rig, one
process with --jobs 1, 2 and 3 (this process and N-1 child Blenders taking clips from one
queue), wall time of each. --batch-only: case 2 alone.
Case 3 (--convert-only): the clip in IK mode converted IK -> FK and FK -> IK (rigify_convert).

Lines: RESULT retarget ... / RESULT batch ...
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
sys.path[:0] = [os.path.join(REPO, "tests", "blender"), os.path.join(REPO, "addon"), HERE]
from bench_common import load_addon, run_script  # noqa: E402

PROBE_STEP = 20


def parse_args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    p = argparse.ArgumentParser(prog="bench_retarget.py")
    p.add_argument("--frames", type=int, default=1000)
    p.add_argument("--clip", default="rokoko_jesse_dance")
    p.add_argument("--skip-batch", action="store_true")
    p.add_argument("--batch-only", action="store_true", help="only case 2")
    p.add_argument("--convert-only", action="store_true", help="only case 3")
    return p.parse_args(argv)


def bvh_dir():
    path = os.environ.get("MAREY_BVH_DIR") or os.path.join(os.path.dirname(REPO), "shared", "data", "bvh")
    return path if os.path.isdir(path) else None


def fresh_rig():
    import rigify_rigs
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    return rigify_rigs.generated_rig("human")


def errors(scene, obj, src, summary, frames):
    import retarget_probe as P
    roles = {r: (s, summary["joints"][r]) for r, s, t in summary["bone_map"]["pairs"]}
    errs = P.bone_direction_errors(scene, obj, src, roles, range(0, frames, PROBE_STEP),
                                   next_roles=summary["next_roles"])
    return sum(v[0] for v in errs.values()) / len(errs), max(v[1] for v in errs.values())


def run_marey(marey, path, frames):
    obj = fresh_rig()
    src = marey.retarget.load_clip(path, axis_up="AUTO")
    src = marey.retarget._slice_frames(src, 0, frames - 1)
    t0 = time.perf_counter()
    summary = marey.retarget.retarget_clip(obj, src, log=lambda *a: None)
    t1 = time.perf_counter()
    mean, worst = errors(bpy.context.scene, obj, src, summary, frames)
    return t1 - t0, mean, worst, summary, src


def run_usual(marey, path, frames, summary, src):
    obj = fresh_rig()
    scene = bpy.context.scene
    forward, up = marey.retarget.auto_axes(marey.bvh_clip.load(path))
    source, clip, _ = marey.bvh_import.import_file(bpy.context, path, axis_forward=forward, axis_up=up)
    source.scale = (summary["scale"],) * 3
    pairs = summary["bone_map"]["pairs"]
    written = set(summary["written_bones"])
    t0 = time.perf_counter()
    for bone, prop, value in summary["properties"]:
        obj.pose.bones[bone][prop] = value
    hips_target = None
    for role, s, t in pairs:
        if t not in written:
            continue
        pb = obj.pose.bones[t]
        con = pb.constraints.new('COPY_ROTATION')
        con.target, con.subtarget = source, s
        con.target_space = con.owner_space = 'WORLD'
        if role == "hips":
            hips_target = (pb, s)
    if hips_target is not None:
        con = hips_target[0].constraints.new('COPY_LOCATION')
        con.target, con.subtarget = source, hips_target[1]
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode='POSE')
    for pb in obj.pose.bones:
        marey.anim.select_bone(pb, pb.name in written)
    bpy.ops.nla.bake(frame_start=1, frame_end=frames, only_selected=True, visual_keying=True,
                     clear_constraints=True, bake_types={'POSE'})
    bpy.ops.object.mode_set(mode='OBJECT')
    t1 = time.perf_counter()
    mean, worst = errors(scene, obj, src, summary, frames)
    return t1 - t0, mean, worst


def run_batch(folder, jobs, target, out):
    clips = sorted(os.path.join(folder, f) for f in os.listdir(folder) if f.endswith(".bvh"))
    cli = os.path.join(REPO, "addon", "cli.py")
    binary = bpy.app.binary_path
    head = [binary, "-b", "--factory-startup", "--python", cli, "--"] if binary else [sys.executable, cli]
    cmd = head + ["retarget", "--target", target, "--jobs", str(jobs), "--out-dir", out, "--overwrite"] + clips
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t1 = time.perf_counter()
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    return t1 - t0, summary


def main():
    args = parse_args()
    marey = load_addon()
    import importlib
    for name in ("retarget", "bvh_clip", "bvh_import", "anim"):
        setattr(marey, name, importlib.import_module(marey.__name__ + "." + name))
    folder = bvh_dir()
    if folder is None:
        print("RESULT retarget skipped: no ../shared/data/bvh")
        return
    path = os.path.join(folder, args.clip + ".bvh")
    if args.batch_only:
        return run_batches(folder)
    if args.convert_only:
        return run_convert(marey, path, args.frames)
    t_m, e_m, w_m, summary, src = run_marey(marey, path, args.frames)
    t_u, e_u, w_u = run_usual(marey, path, args.frames, summary, src)
    print("RESULT retarget %d frames of %s onto Rigify's generated human (Blender %s): marey %.3f s, "
          "constraints + nla.bake %.2f s (%.0fx); direction error mean / worst frame: marey %.3f / "
          "%.2f deg, constraints %.2f / %.2f deg"
          % (args.frames, args.clip, bpy.app.version_string, t_m, t_u, t_u / t_m, e_m, w_m, e_u, w_u))
    print("RESULT retarget marey seconds %s" % json.dumps({k: round(v, 4) for k, v in summary["seconds"].items()}))
    if not args.skip_batch:
        run_batches(folder)


def run_convert(marey, path, frames):
    """Case 3: the clip retargeted in IK mode, then converted IK -> FK and back FK -> IK over all
    its frames (retarget_rigify.rigify_convert), each timed whole."""
    import importlib
    conv = importlib.import_module(marey.__name__ + ".retarget_rigify")
    obj = fresh_rig()
    src = marey.retarget._slice_frames(marey.retarget.load_clip(path, axis_up="AUTO"), 0, frames - 1)
    marey.retarget.retarget_clip(obj, src, mode="IK", log=lambda *a: None)
    out = []
    for direction in ("IK_TO_FK", "FK_TO_IK"):
        t0 = time.perf_counter()
        conv.rigify_convert(obj, direction, 1, src.frames, log=lambda *a: None)
        out.append(time.perf_counter() - t0)
    print("RESULT convert %d frames on Rigify's generated human (Blender %s): IK->FK %.2f s (%.2f ms/frame), "
          "FK->IK %.2f s (%.2f ms/frame, two sampling passes)"
          % (src.frames, bpy.app.version_string, out[0], 1e3 * out[0] / src.frames, out[1], 1e3 * out[1] / src.frames))


def run_batches(folder):
    tmp = tempfile.mkdtemp(prefix="marey_bench_retarget_")
    fresh_rig()
    target = os.path.join(tmp, "rigify.blend")
    bpy.ops.wm.save_as_mainfile(filepath=target, copy=True)
    times = {}
    for jobs in (1, 2, 3):
        t, s = run_batch(folder, jobs, target, os.path.join(tmp, "out%d" % jobs))
        times[jobs] = t
        print("RESULT batch 4 clips --jobs %d: %.2f s wall, %d failed" % (jobs, t, s["failed"]))
    print("RESULT batch --jobs 2 vs --jobs 1: %.2fx; --jobs 3 vs --jobs 1: %.2fx (%d cores)"
          % (times[1] / times[2], times[1] / times[3], os.cpu_count() or 0))


if __name__ == "__main__":
    run_script(main)
