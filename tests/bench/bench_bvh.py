# SPDX-License-Identifier: GPL-3.0-or-later
"""BVH benchmark, inside Blender, on each shared file, in the same run:
- parsing: _marey.read_bvh against Blender's own parser (io_anim_bvh's import_bvh.read_bvh, the
  parse step of File > Import > Motion Capture); the goal is >= 20x;
- the whole import: marey.import_bvh (armature + action, its default quaternion curves) against
  import_anim.bvh (io_anim_bvh's operator with its defaults, NATIVE Euler curves, and with
  rotate_mode='QUATERNION', the same curves as ours), each from an empty scene; the goal is >= 3x
  against the default.

    blender -b --factory-startup --python tests/bench/bench_bvh.py -- [--repeat 5] [--dir DIR]

The files are ../shared/data/bvh beside the repository, --dir or $MAREY_BVH_DIR (skipped, saying so,
when absent). Each time is the best of --repeat runs in thread CPU time (time.thread_time: waiting
on a loaded machine does not count; read_bvh parses in the calling thread, with the GIL released),
and both include reading the file from disk: both parsers get the same path. The two parsers run
the same number of times, max(--repeat, 20), each in its own block of runs (so each is measured
warm, as in a batch of files; interleaving them instead runs read_bvh's 0.1 ms right after
1 to 50 ms of Python that evicted its caches, which measures that eviction). One line per file and case: both times and the ratio.
Each import run starts from an empty factory scene (not timed); both importers write LINEAR keys
at the same frames, and the two armatures' poses agree (tests/blender/test_bvh_import.py).

Debian's Blender 3.4 runs io_anim_bvh on Python 3.11, where its open(file_path, 'rU') raises
ValueError (mode 'U' was removed): during the timed call the module's global `open` is replaced by
one that maps 'rU' to 'r' (module globals shadow builtins, so nothing else in Blender is touched),
which is exactly what the importer meant. Where the importer works as shipped this changes nothing.

The two parsers must agree, else the benchmark fails (exit status 1): same joint names in the same
order, same parents, offsets equal once ours are rounded to float32 (mathutils.Vector stores
float32), and every frame's motion value equal exactly (Blender's anim_data holds Python floats:
positions as read, rotations through math.radians, which is applied to ours for the comparison).
"""
import argparse
import json
import math
import os
import sys
import time
from array import array

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(REPO, "addon"))
from bench_common import run_script  # noqa: E402

import _marey  # noqa: E402

GOAL_RATIO = 20.0
IMPORT_GOAL_RATIO = 3.0
PARSE_RUNS = 20  # at least this many runs of each parser (read_bvh's 0.1 ms calls need them)
POS = {"Xposition": 0, "Yposition": 1, "Zposition": 2}
ROT = {"Xrotation": 3, "Yrotation": 4, "Zrotation": 5}


def parse_args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    p = argparse.ArgumentParser(prog="bench_bvh.py")
    p.add_argument("--repeat", type=int, default=5, help="runs per parser and file; the best is printed")
    p.add_argument("--dir", default=None, help="folder of .bvh files (default ../shared/data/bvh)")
    p.add_argument("--no-import", action="store_true", help="parsing only (skip the whole-import case)")
    return p.parse_args(argv)


def best_s(fn, repeat):
    best, result = math.inf, None
    for _ in range(repeat):
        t = time.thread_time()
        result = fn()
        best = min(best, time.thread_time() - t)
    return best, result


def blender_parser():
    """io_anim_bvh's read_bvh, with 'rU' mapped to 'r' for its open() (see the module docstring)."""
    from io_anim_bvh import import_bvh

    def open_without_u(file, mode="r", *args, **kwargs):
        return open(file, mode.replace("U", "") or "r", *args, **kwargs)

    def read(path):
        import_bvh.open = open_without_u
        try:
            return import_bvh.read_bvh(bpy.context, path)
        finally:
            del import_bvh.open
    return read, import_bvh.sorted_nodes


def best_import_s(fn, repeat):
    """The best thread CPU time of fn() over `repeat` runs, each from an empty scene."""
    from bench_common import fresh
    best = math.inf
    for _ in range(repeat):
        fresh()
        t = time.thread_time()
        result = fn()
        best = min(best, time.thread_time() - t)
        if result != {"FINISHED"}:
            raise RuntimeError("import returned %r" % (result,))
    return best


def blender_import():
    """bpy.ops.import_anim.bvh(filepath, **options) with io_anim_bvh's open() mapped as for the
    parser (see the module docstring), through quiet()."""
    from io_anim_bvh import import_bvh

    def open_without_u(file, mode="r", *args, **kwargs):
        return open(file, mode.replace("U", "") or "r", *args, **kwargs)

    def run(path, **options):
        import_bvh.open = open_without_u
        try:
            return quiet(bpy.ops.import_anim.bvh, filepath=path, **options)
        finally:
            del import_bvh.open
    return run


def quiet(op, **options):
    """op(**options) with Python's stdout discarded (io_anim_bvh prints its progress; both
    importers are called through this, so both pay the same)."""
    import contextlib
    import io
    with contextlib.redirect_stdout(io.StringIO()):
        return op(**options)


def import_case(folder, files, repeat):
    """The whole import, marey.import_bvh against import_anim.bvh: one line per file. Returns
    the worst ratio against io_anim_bvh's defaults."""
    from bench_common import load_addon
    load_addon()
    theirs_import = blender_import()
    print(f"{'whole import':<26} {'bones':>5} {'frames':>6} {'marey ms':>9} {'io_anim_bvh ms':>15} "
          f"{'ratio':>7} {'io_anim_bvh QUAT ms':>20} {'ratio':>7}")
    worst = math.inf
    for name in files:
        path = os.path.join(folder, name)
        ours = best_import_s(lambda: quiet(bpy.ops.marey.import_bvh, filepath=path), repeat)
        arm = bpy.context.view_layer.objects.active
        bones, frames = len(arm.data.bones), json.loads(bpy.context.scene["marey_import_bvh_last"])[0]["frames"]
        theirs = best_import_s(lambda: theirs_import(path), repeat)
        theirs_q = best_import_s(lambda: theirs_import(path, rotate_mode="QUATERNION"), repeat)
        ratio, ratio_q = theirs / ours, theirs_q / ours
        worst = min(worst, ratio)
        print(f"{name:<26} {bones:5d} {frames:6d} {ours * 1e3:9.2f} {theirs * 1e3:15.2f} {ratio:6.1f}x "
              f"{theirs_q * 1e3:20.2f} {ratio_q:6.1f}x")
    print(f"whole import goal >= {IMPORT_GOAL_RATIO:.0f}x on every file (against io_anim_bvh's defaults): "
          f"{'met' if worst >= IMPORT_GOAL_RATIO else 'NOT met'} (worst {worst:.1f}x)")
    return worst


def disagreements(ours, nodes_sorted):
    """What differs between read_bvh's result and Blender's nodes (an empty list if nothing)."""
    bad = []
    names = [n.name for n in nodes_sorted]
    if tuple(names) != ours.names:
        return [f"names differ: {names[:5]}... vs {list(ours.names[:5])}..."]
    index = {n: k for k, n in enumerate(names)}
    parents = tuple(index[n.parent.name] if n.parent else -1 for n in nodes_sorted)
    if parents != ours.parents:
        bad.append("parents differ")
    offsets32 = array("f", ours.offsets)
    for j, node in enumerate(nodes_sorted):
        if tuple(node.rest_head_local) != tuple(offsets32[3 * j:3 * j + 3]):
            bad.append(f"offset of {node.name}: {tuple(node.rest_head_local)} vs {tuple(ours.offsets[3 * j:3 * j + 3])}")
    frames = len(nodes_sorted[0].anim_data) - 1  # anim_data starts with a rest entry of zeros
    if frames != ours.frames:
        return bad + [f"{frames} frames vs {ours.frames}"]
    nc, motion, col = ours.channel_count, ours.motion, 0
    for j, node in enumerate(nodes_sorted):
        for name in ours.channels[j]:
            slot = POS.get(name, ROT.get(name))
            conv = math.radians if name in ROT else float
            theirs = [frame[slot] for frame in node.anim_data[1:]]
            mine = [conv(motion[f * nc + col]) for f in range(frames)]
            if theirs != mine:
                f = next(k for k in range(frames) if theirs[k] != mine[k])
                bad.append(f"{node.name} {name} frame {f + 1}: {theirs[f]!r} vs {mine[f]!r}")
            col += 1
    return bad


def main():
    opts = parse_args()
    folder = opts.dir or os.environ.get("MAREY_BVH_DIR") or os.path.join(os.path.dirname(REPO), "shared", "data", "bvh")
    files = sorted(f for f in os.listdir(folder) if f.endswith(".bvh")) if os.path.isdir(folder) else []
    if not files:
        print(f"bench_bvh: SKIPPED, no .bvh files in {folder} (set MAREY_BVH_DIR or --dir)")
        return 0
    read_blender, sorted_nodes = blender_parser()
    print(f"bench_bvh: Blender {bpy.app.version_string}, Python {sys.version.split()[0]}; parsing: "
          f"best of {max(opts.repeat, PARSE_RUNS)} runs each, import: best of {opts.repeat}, "
          f"in thread CPU time; io_anim_bvh's open(..., 'rU') mapped to 'r'")
    print(f"{'file':<26} {'bytes':>9} {'frames':>6} {'io_anim_bvh ms':>15} {'read_bvh ms':>12} {'ratio':>7}  agree")
    failures, worst = 0, math.inf
    for name in files:
        path = os.path.join(folder, name)
        runs = max(opts.repeat, PARSE_RUNS)
        t_theirs, (nodes, _frame_time, _count) = best_s(lambda: read_blender(path), runs)
        t_ours, ours = best_s(lambda: _marey.read_bvh(path), runs)
        bad = disagreements(ours, sorted_nodes(nodes))
        ratio = t_theirs / t_ours if t_ours > 0 else math.inf
        worst = min(worst, ratio)
        print(f"{name:<26} {os.path.getsize(path):9d} {ours.frames:6d} {t_theirs * 1e3:15.2f} "
              f"{t_ours * 1e3:12.3f} {ratio:6.1f}x  {'yes' if not bad else 'NO'}")
        for line in bad[:5]:
            print(f"    disagreement: {line}")
        failures += bool(bad)
    print(f"goal >= {GOAL_RATIO:.0f}x on every file: {'met' if worst >= GOAL_RATIO else 'NOT met'} "
          f"(worst {worst:.1f}x); parsers agree on {len(files) - failures} of {len(files)} files")
    if not opts.no_import:
        import_case(folder, files, opts.repeat)
    return 1 if failures else 0


if __name__ == "__main__":
    run_script(main)
