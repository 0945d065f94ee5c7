# SPDX-License-Identifier: GPL-3.0-or-later
"""Benchmark: marey's IK on character chains against Blender's own IK constraint, same run.

    blender -b --factory-startup --python tests/bench/bench_ik.py [-- --frames 500 --chains 3,6,12,30]

Issue #3, benchmark 2: chains of 3, 6, 12 and 30 bones (spherical joints, unit-length bones,
straight along +Y at rest, so an n-bone chain is n units long), a position goal moving along a
smooth closed path inside the reach for F frames.

  ours:     IK.solve_frames() over the F frames (every frame warm-started from the
            previous frame's solution, tol = 1e-6 x chain length, GIL released), called on
            chunks of 25 frames: median over chunks of chunk time / 25 (bench_ours says why),
            so the figure is the whole per-frame cost of the call, binding included;
            errors are the solver's own (double precision), max and last over all frames.
            The headline is pinv without a secondary task (prefer=None), the case
            tests/bench/bench_ik_core.c times in C; the same line also gives sdls (Blender's
            own method) and pinv with prefer='previous' (the add-on's bake: the null-space pull
            to the previous frame costs a rotation log per bone per iteration). The workspace
            is built once (Skeleton.ik) and reused by every chunk. Measured with callgrind, a
            frame through the module costs the same instructions as mr_ik_solve_frames() in C:
            the binding's per-call work (option and buffer checks, GIL release) is a few us
            per call, ~0.1 us per frame here.
  Blender:  the same chain as an armature with an IK constraint (chain_count = n, legacy solver,
            default settings) targeting an empty keyed along the same path. Per frame:
            scene.frame_set(f), then pose_bone.tail is read. Its time is the median over frames
            of the frame_set() time with the IK constraint MINUS the median frame_set() time of
            the same scene with the constraint muted (depsgraph, animation and pose evaluation
            without IK: the baseline is printed too), so it estimates the IK solve itself; its
            error is |tail - target| against the empty's evaluated location (float32 data).

Also: FK and Jacobian ns per evaluation on the KUKA iiwa 14 chain (7 revolute joints, the model
of tests/bench/iiwa.h) from Python: fk_batch over many poses (per-pose time inside one call) and
jacobian() per call (which includes the Python call overhead, ~1 us).

One line per case: case, ours, Blender's, ratio, errors. Issue #3's reference: Blender's IK
measured at ~100 us per frame and 2.7e-3 error on a 12-unit chain; goal <= 10 us per frame on 12
joints with error <= 1e-6 x chain length. Runs in about 10-30 s.
"""
import math
import os
import statistics
import sys
import time
from array import array

HERE = os.path.dirname(os.path.abspath(__file__))
ADDON = os.path.join(os.path.dirname(os.path.dirname(HERE)), "addon")
if ADDON not in sys.path:
    sys.path.insert(0, ADDON)

import _marey  # noqa: E402

REPEATS = 5          # passes over the path per chain
CHUNK = 25           # frames per solve_frames call (see bench_ours)
ERR_GOAL = 1e-6      # x chain length (issue #3)


def args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    frames, chains = 500, [3, 6, 12, 30]
    for i, a in enumerate(argv):
        if a == "--frames":
            frames = int(argv[i + 1])
        elif a == "--chains":
            chains = [int(x) for x in argv[i + 1].split(",")]
    return frames, chains


def path(n, frames):
    """A closed smooth path inside the reach of an n-unit chain rooted at the origin: a tilted
    ellipse around the point 0.6 n up the chain's rest direction, two turns over the frames."""
    pts = []
    for f in range(frames):
        s = 2 * math.pi * 2 * f / frames
        pts.append((0.35 * n * math.cos(s), 0.6 * n + 0.1 * n * math.sin(2 * s),
                    0.3 * n * math.sin(s)))
    return pts


# --- ours --------------------------------------------------------------------------------

def chain_rest(n):
    rest = array("d")
    for b in range(n):
        rest.extend([1, 0, 0, 0, 0, 1, 0, b, 0, 0, 1, 0, 0, 0, 0, 1])
    return rest


def bench_ours(n, pts, method="pinv", prefer=None):
    """solve_frames over the path in chunks of CHUNK frames, each chunk warm-started from the
    previous chunk's last solved pose (so the whole run is the same computation as one batch:
    frame k always starts from frame k-1's solution). Time per frame = chunk time / CHUNK; the
    median over chunks and REPEATS passes is robust to the preemptions of a shared machine (a
    single batch time is not); one call's Python overhead (~3 us) adds ~0.1 us per frame."""
    sk = _marey.Skeleton(list(range(-1, n - 1)), chain_rest(n), [1.0] * n,
                         connected=[b > 0 for b in range(n)])
    for b in range(n):
        sk.set_joint(b, "spherical")
    frames = len(pts)
    chunk = min(CHUNK, frames)
    goals = [{"bone": n - 1}]
    targets = []
    for c0 in range(0, frames - chunk + 1, chunk):
        t = array("d")
        for p in pts[c0:c0 + chunk]:
            t.extend([p[0], p[1], p[2], 1, 0, 0, 0, 0, 0, 0])
        targets.append(t)
    out = array("d", bytes(8 * chunk * n * 4))
    out_pose = array("d", bytes(8 * chunk * n * 10))
    stats = array("d", bytes(8 * chunk * _marey.STATS_STRIDE))
    ik = sk.ik(goals, method=method, tol=ERR_GOAL * n, max_iter=100, prefer=prefer)
    times, errs, conv, iters = [], [], 0, []
    for rep in range(REPEATS):
        base = sk.rest_pose()
        for t in targets:
            t0 = time.perf_counter()
            s = ik.solve_frames(t, base, out, out_pose=out_pose, stats=stats)
            times.append((time.perf_counter() - t0) / chunk)
            base = out_pose[(chunk - 1) * n * 10:]
            if rep == 0:
                errs.extend(s.position_errors)
                conv += s.converged_frames
                iters.append(s.mean_iterations)
    return {"us": statistics.median(times) * 1e6, "best_us": min(times) * 1e6,
            "max_err": max(errs), "final_err": errs[-1], "converged": conv,
            "frames": len(errs), "iters": statistics.fmean(iters)}


# --- Blender -----------------------------------------------------------------------------

def bench_blender(n, pts):
    import bpy
    scene = bpy.context.scene
    for ob in list(bpy.data.objects):
        bpy.data.objects.remove(ob)
    arm = bpy.data.armatures.new(f"chain{n}")
    ob = bpy.data.objects.new(f"chain{n}", arm)
    scene.collection.objects.link(ob)
    bpy.context.view_layer.objects.active = ob
    bpy.ops.object.mode_set(mode="EDIT")
    prev = None
    for b in range(n):
        eb = arm.edit_bones.new(f"b{b}")
        eb.head, eb.tail, eb.roll = (0, b, 0), (0, b + 1, 0), 0.0
        if prev is not None:
            eb.parent, eb.use_connect = prev, True
        prev = eb
    bpy.ops.object.mode_set(mode="OBJECT")

    empty = bpy.data.objects.new("target", None)
    scene.collection.objects.link(empty)
    empty.animation_data_create()
    act = bpy.data.actions.new("path")
    empty.animation_data.action = act
    frames = len(pts)
    for axis in range(3):
        fc = act.fcurves.new("location", index=axis)
        fc.keyframe_points.add(frames)
        co = []
        for f, p in enumerate(pts):
            co.extend((f + 1, p[axis]))
        fc.keyframe_points.foreach_set("co", co)
        fc.keyframe_points.foreach_set("interpolation", [0] * frames)  # CONSTANT: exact keys
        fc.update()
    scene.frame_start, scene.frame_end = 1, frames

    tip = ob.pose.bones[f"b{n - 1}"]
    ik = tip.constraints.new("IK")
    ik.target = empty
    ik.chain_count = n

    def run(mute):
        ik.mute = mute
        scene.frame_set(frames)                 # leave frame 1 so the first set is a change
        times, errs = [], []
        for f in range(1, frames + 1):
            t0 = time.perf_counter()
            scene.frame_set(f)
            times.append(time.perf_counter() - t0)
            if not mute:
                tail = tip.tail                 # armature space == world (object at origin)
                tgt = empty.matrix_world.translation
                errs.append(math.sqrt(sum((tail[i] - tgt[i]) ** 2 for i in range(3))))
        return times, errs

    base_times, _ = run(True)
    ik_times, errs = run(False)
    base = statistics.median(base_times) * 1e6
    with_ik = statistics.median(ik_times) * 1e6
    return {"us": with_ik - base, "with_ik_us": with_ik, "base_us": base, "max_err": max(errs),
            "final_err": errs[-1], "mean_err": statistics.fmean(errs)}


# --- iiwa FK / Jacobian ------------------------------------------------------------------

IIWA_XYZ = [(0, 0, 0.1575), (0, 0, 0.2025), (0, 0.2045, 0), (0, 0, 0.2155), (0, 0.1845, 0),
            (0, 0, 0.2155), (0, 0.081, 0)]
IIWA_RPY = [(0, 0, 0), (math.pi / 2, 0, math.pi), (math.pi / 2, 0, math.pi),
            (math.pi / 2, 0, 0), (-math.pi / 2, math.pi, 0), (math.pi / 2, 0, 0),
            (-math.pi / 2, math.pi, 0)]
IIWA_LEN = [0.2025, 0.2045, 0.2155, 0.1845, 0.2155, 0.081, 0.045]
IIWA_LIMIT_DEG = [170, 120, 170, 120, 170, 120, 175]


def mat_mul(a, b):
    return [sum(a[4 * i + k] * b[4 * k + j] for k in range(4)) for i in range(4) for j in range(4)]


def iiwa_skeleton():
    acc = [1.0 if i % 5 == 0 else 0.0 for i in range(16)]
    rest = array("d")
    for (x, y, z), (r, p, w) in zip(IIWA_XYZ, IIWA_RPY):
        cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), \
            math.cos(w), math.sin(w)
        m = [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr, x,
             sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr, y,
             -sp, cp * sr, cp * cr, z, 0, 0, 0, 1]
        acc = mat_mul(acc, m)
        rest.extend(acc)
    sk = _marey.Skeleton(list(range(-1, 6)), rest, IIWA_LEN)
    for b in range(7):
        lim = math.radians(IIWA_LIMIT_DEG[b])
        sk.set_joint(b, "revolute", axis=(0, 0, 1), limits=(-lim, lim))
    return sk


def bench_iiwa(n_poses=2000, runs=40):
    """2000 poses per fk_batch call (1.8 MB of output: stays in cache, as in bench_fk.c);
    median and best over `runs` calls."""
    import random
    rng = random.Random(3)
    sk = iiwa_skeleton()
    poses = array("d")
    for _ in range(n_poses):
        for b in range(7):
            t = rng.uniform(-1, 1) * math.radians(IIWA_LIMIT_DEG[b])
            poses.extend([0, 0, 0, math.cos(t / 2), 0, 0, math.sin(t / 2), 1, 1, 1])
    out = array("d", bytes(8 * n_poses * 7 * 16))
    fk = []
    for _ in range(runs):
        t0 = time.perf_counter()
        sk.fk_batch(poses, out)
        fk.append((time.perf_counter() - t0) / n_poses)
    one = poses[:70]
    jout = array("d", bytes(8 * 6 * 7))
    jac = []
    reps = 2000
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        for _ in range(reps):
            sk.jacobian(one, [6], orientation=True, out=jout)
        jac.append((time.perf_counter() - t0) / reps)
    return statistics.median(fk) * 1e9, min(fk) * 1e9, statistics.median(jac) * 1e9


def bench_iiwa_mathutils(n_poses=2000, runs=40):
    """The baseline of bench_iiwa, inside Blender: the same 7-link FK (and the 6x7 Jacobian from
    it) written with mathutils Matrix products in a Python loop, what an add-on without a C core
    would run. Per pose: the joint rotation Matrix.Rotation(theta, 4, 'Z') and two products per
    link (the constant parent-to-child rest offset, then the rotation). Same poses as
    bench_iiwa (seed 3); median and best over `runs` passes over n_poses poses. Also returns
    the largest tip distance from _marey's fk_batch over the poses (float32 mathutils against
    float64), so the two time the same thing. Returns None outside Blender."""
    try:
        from mathutils import Matrix, Vector
    except ImportError:
        return None
    import random
    rng = random.Random(3)
    thetas = [[rng.uniform(-1, 1) * math.radians(IIWA_LIMIT_DEG[b]) for b in range(7)]
              for _ in range(n_poses)]
    sk = iiwa_skeleton()
    rest = []
    acc = [1.0 if i % 5 == 0 else 0.0 for i in range(16)]
    for (x, y, z), (r, p, w) in zip(IIWA_XYZ, IIWA_RPY):
        cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), \
            math.cos(w), math.sin(w)
        acc = mat_mul(acc, [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr, x,
                            sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr, y,
                            -sp, cp * sr, cp * cr, z, 0, 0, 0, 1])
        rest.append(Matrix([acc[0:4], acc[4:8], acc[8:12], acc[12:16]]))
    offsets = [rest[0]] + [rest[b - 1].inverted() @ rest[b] for b in range(1, 7)]
    rot = Matrix.Rotation

    def fk(th):
        m = Matrix.Identity(4)
        out = []
        for off, t in zip(offsets, th):
            m = m @ off @ rot(t, 4, 'Z')
            out.append(m)
        return out

    tip_local = Vector((0.0, IIWA_LEN[6], 0.0))  # a bone's tail: +Y by its length

    def jacobian(th):
        ms = fk(th)
        tip = ms[6] @ tip_local
        cols = []
        for m in ms:
            z, o = m.col[2].xyz, m.translation
            cols.append((z.cross(tip - o), z))
        return cols

    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        for th in thetas:
            fk(th)
        times.append((time.perf_counter() - t0) / n_poses)
    jac = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        for th in thetas[:400]:
            jacobian(th)
        jac.append((time.perf_counter() - t0) / 400)
    # The same numbers: tips of both FKs.
    worst = 0.0
    for th in thetas[:50]:
        pose = array("d")
        for t in th:
            pose.extend([0, 0, 0, math.cos(t / 2), 0, 0, math.sin(t / 2), 1, 1, 1])
        ours = sk.tails(pose)
        worst = max(worst, (fk(th)[6] @ tip_local - Vector(ours[18:21])).length)
    return statistics.median(times) * 1e9, min(times) * 1e9, statistics.median(jac) * 1e9, worst


def main():
    frames, chains = args()
    try:
        import bpy  # noqa: F401
        in_blender = True
    except ImportError:
        in_blender = False
    print(f"bench_ik: {frames} frames per chain, ours = IK.solve_frames (pinv, warm start, no "
          f"secondary task; sdls and pinv+prefer='previous' in the errors column), "
          f"Blender = IK constraint (frame_set with IK minus without)"
          + ("" if in_blender else "  [not in Blender: Blender columns skipped]"))
    print(f"{'case':<22} {'ours us/frame':>14} {'Blender us/frame':>17} {'ratio':>7}   errors")
    for n in chains:
        pts = path(n, frames)
        o = bench_ours(n, pts)
        o_sdls = bench_ours(n, pts, method="sdls")
        o_prev = bench_ours(n, pts, prefer="previous")
        others = (f"; sdls {o_sdls['us']:.2f} us/frame (max {o_sdls['max_err']:.1e}), "
                  f"pinv+previous {o_prev['us']:.2f} us/frame (max {o_prev['max_err']:.1e})")
        goal_ok = o["max_err"] <= ERR_GOAL * n
        if in_blender:
            b = bench_blender(n, pts)
            ratio = b["us"] / o["us"] if o["us"] > 0 else float("inf")
            print(f"chain {n:2d} bones ({n:2d} u)   {o['us']:14.2f} {b['us']:17.1f} {ratio:7.1f}x"
                  f"   ours max {o['max_err']:.1e} final {o['final_err']:.1e} "
                  f"({o['converged']}/{o['frames']} conv, {o['iters']:.1f} it/frame, best chunk "
                  f"{o['best_us']:.2f} us/frame{others}); Blender max {b['max_err']:.1e} final {b['final_err']:.1e} "
                  f"mean {b['mean_err']:.1e} (frame_set {b['with_ik_us']:.0f} us with IK, "
                  f"{b['base_us']:.0f} us without)")
        else:
            print(f"chain {n:2d} bones ({n:2d} u)   {o['us']:14.2f} {'-':>17} {'-':>7}"
                  f"   ours max {o['max_err']:.1e} final {o['final_err']:.1e} "
                  f"({o['converged']}/{o['frames']} conv, {o['iters']:.1f} it/frame{others})")
        if n == 12:
            print(f"  goal (12 bones): <= 10 us/frame and error <= {ERR_GOAL * n:.1e}: "
                  f"{'met' if o['us'] <= 10 and goal_ok else 'NOT met'} "
                  f"(ours {o['us']:.2f} us, {o['max_err']:.1e})")
    fk_ns, fk_best, jac_ns = bench_iiwa()
    mu = bench_iiwa_mathutils()
    if mu is None:
        fk_base = jac_base = " | mathutils not available (not in Blender): no baseline"
    else:
        mu_fk, mu_best, mu_jac, mu_err = mu
        fk_base = (f" | mathutils Python loop {mu_fk:.0f} ns/pose (best {mu_best:.0f}), ratio "
                   f"{mu_fk / fk_ns:.1f}x (medians); tips agree to {mu_err:.1e} (float32)")
        jac_base = (f" | mathutils Python loop (FK + 7 cross products) {mu_jac:.0f} ns/call, "
                    f"ratio {mu_jac / jac_ns:.1f}x (medians)")
    print(f"{'iiwa FK (fk_batch)':<22} {fk_ns:11.0f} ns/pose   (median; best {fk_best:.0f}; each "
          f"pose validated, then FK; goal <= 150 ns; C bench: tests/bench/bench_fk.c){fk_base}")
    print(f"{'iiwa Jacobian 6x7':<22} {jac_ns:11.0f} ns/call   (median; jacobian() per call, "
          f"includes FK and the Python call; goal <= 300 ns for the C call alone){jac_base}")


if __name__ == "__main__":
    main()
