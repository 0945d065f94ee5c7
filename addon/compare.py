# SPDX-License-Identifier: GPL-3.0-or-later
"""compare_ik's measurement: Blender's IK against marey's on the same goals, frame by frame.

The numbers come from Blender (its own IK constraints evaluated by frame_set) and from _marey
(one solve_frames call, FK of its solution); this module only arranges them: the per-frame table
(CSV_COLUMNS), its summary, the CSV file and the one-line report.
"""
import csv
import math
import operator
import os
import time
from array import array
from itertools import compress, islice, repeat

from . import _marey
from . import dependencies as D
from . import goals as G
from . import sampling as S
from .errors import MareyError
from .rig import POSE_STRIDE


def check_csv_path(path):
    """MareyError unless a CSV can be written at `path` (checked before a long run)."""
    folder = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        raise MareyError("CSV path '%s' is a folder: give a file name" % path)
    if not os.path.isdir(folder):
        raise MareyError("CSV folder '%s' does not exist" % folder)
    if not os.access(folder, os.W_OK):
        raise MareyError("CSV folder '%s' is not writable" % folder)


# Where marey's tips come from in compare_ik, stated in every result.
MAREY_TIPS_FROM = ("marey's FK (Skeleton.fk_batch) of marey's solution; FK exactness against "
                   "Blender's pose_bone.matrix is tested in tests/blender/test_rig_fk.py")

# marey_ms: that frame's own solve time inside the one solve_frames call (the per-frame stats'
# seconds column); marey_batch_ms: that call's wall time / N, the same in every row.
# How many frames that did not converge a result keeps (scene property, CLI summary: bake and
# compare alike) and the one-line report names: enough to find them, short enough to read.
FAILED_FRAMES_KEPT = 20
FAILED_FRAMES_REPORTED = 5

CSV_COLUMNS = ("frame", "blender_ms", "blender_ms_without_ik", "marey_ms", "marey_batch_ms",
               "blender_tip_error", "marey_tip_error", "angle_deg")

def _scaled(values, factor):
    """values * factor, element-wise, in C (map over operator.mul)."""
    return list(map(operator.mul, values, repeat(factor, len(values))))


def _mean(values):
    return math.fsum(values) / len(values)


def compare_run(scene, rig, goal_list, skel, moving, frames, solver_kwargs, prefer, chain_length,
                progress=None):
    """Blender's IK frame by frame against marey's solve of the same goals.

    1. marey: sample the goals with the IK constraints muted when nothing sampled depends on them
       (sampling.sampling_plan; the frame_set times of this pass are then Blender's cost without
       IK), one IK.solve_frames call over all frames (its FramesResult.seconds time each
       frame's solve, as Blender's frames are timed), FK of its solution (Skeleton.fk_batch).
    2. Blender: the goals' constraints live, frame_set per frame (timed), every pose bone's matrix
       read in one foreach_get per frame.
    3. One _marey.compare_frames call: per frame, both tip errors and the largest angle between
       the two solutions' chain-bone rotations.
    progress(value) is called after each frame of both passes (1 .. 2N).
    Returns {"summary": {...}, "per_frame": {column: [values]}}."""
    N, n, NG = len(frames), rig.n, len(goal_list)
    step = progress if progress is not None else (lambda value: None)
    muted_times = []
    sampling = {}
    with D.cached():  # the dependency walks read the rig's drivers once (dependencies.cached)
        targets, base = S.sample(scene, rig, goal_list, frames, times=muted_times, mute='ik',
                                 info=sampling, progress=lambda k: step(k + 1))
        out = array('d', bytes(8 * N * n * 4))
        out_pose = array('d', bytes(8 * N * n * POSE_STRIDE))
        t0 = time.perf_counter()
        # Blender's IK trees one after another, as the bake solves them (goals.solve_trees)
        trees, resample = S.tree_plan(scene, rig, goal_list, frames)
        solved = G.solve_trees(
            lambda goals: skel.ik([g.as_dict() for g in goals], **solver_kwargs), trees,
            goal_list, targets, base, out, n, out_pose=out_pose, resample=resample, prefer=prefer)
        marey_s = time.perf_counter() - t0
    fk = skel.fk_batch(out_pose)
    frame_s = solved.seconds  # each frame's solve inside the call, timed by the core

    # Blender: foreach_get copies each bone's matrix as Blender stores it, column-major
    # (float[4][4] indexed [column][row]); compare_frames is told so (layout_b).
    obj = rig.obj
    pose_bones = obj.pose.bones
    frame_matrices = array('d', bytes(8 * 16 * len(pose_bones)))
    blender_matrices = array('d')
    blender_times = []

    def read_blender(k):
        pose_bones.foreach_get("matrix", frame_matrices)
        blender_matrices.extend(frame_matrices)

    with S.unmuted([g.constraint for g in goal_list]):
        S.frame_loop(scene, frames, read_blender, times=blender_times,
                     progress=lambda k: step(N + k + 1))

    in_blender = {pb.name: k for k, pb in enumerate(pose_bones)}
    tips = [g.tip for g in goal_list]
    err_m, err_b, angles = _marey.compare_frames(
        N, fk, blender_matrices, targets, tips, [in_blender[rig.names[i]] for i in tips],
        [rig.lengths[i] for i in tips], moving, [in_blender[rig.names[i]] for i in moving],
        layout_a="row", layout_b="column", target_stride=G.TARGET_STRIDE)

    per = {
        "frame": list(frames),
        "blender_ms": _scaled(blender_times, 1e3),
        "blender_ms_without_ik": _scaled(muted_times, 1e3),
        "marey_ms": _scaled(frame_s, 1e3),
        "marey_batch_ms": [marey_s / N * 1e3] * N,
        "blender_tip_error": list(err_b),
        "marey_tip_error": list(err_m),
        "angle_deg": _scaled(angles, 180.0 / math.pi),
    }
    blender_ms = _mean(per["blender_ms"])
    without_ms = _mean(per["blender_ms_without_ik"])
    summary = {
        "armature": rig.obj.name, "frames": N, "frame_start": frames[0], "frame_end": frames[-1],
        "goals": NG, "bones": len(moving), "chain_length": chain_length,
        "solver": solver_kwargs.get("method"), "marey_tips_from": MAREY_TIPS_FROM,
        # None, or why the IK stayed live while sampling (then "without IK" includes it)
        "ik_live_while_sampling_because": sampling.get("unmuted_because"),
        "blender": {
            "ms_per_frame": blender_ms, "ms_per_frame_without_ik": without_ms,
            "ik_ms_per_frame": blender_ms - without_ms,
            "max_tip_error": max(err_b), "mean_tip_error": _mean(err_b),
        },
        "marey": {
            # each frame's solve inside the batch (FramesResult.seconds)
            "ms_per_frame": _mean(per["marey_ms"]), "max_ms_per_frame": max(per["marey_ms"]),
            # the one solve_frames call over all frames, whose solutions are compared
            "batch_seconds": marey_s, "batch_ms_per_frame": marey_s / N * 1e3,
            "max_tip_error": max(err_m), "mean_tip_error": _mean(err_m),
            "converged_frames": solved.converged_frames,
            # the first FAILED_FRAMES_KEPT frames marey did not converge on
            "failed_frames": failed_frames(frames, solved.frame_converged),
        },
        "restarts": solver_kwargs.get("restarts"), "time_cap": solver_kwargs.get("time_cap"),
        "max_angle_deg": max(per["angle_deg"]), "mean_angle_deg": _mean(per["angle_deg"]),
    }
    return {"summary": summary, "per_frame": per}


def write_csv(path, result):
    """The per-frame table as CSV (CSV_COLUMNS; repr: floats round-trip exactly)."""
    per = result["per_frame"]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for k in range(len(per["frame"])):
            w.writerow([repr(per[c][k]) for c in CSV_COLUMNS])


def failed_frames(frames, frame_converged, limit=FAILED_FRAMES_KEPT):
    """The first `limit` frame numbers whose solve did not converge (FramesResult.frame_converged:
    1.0 or 0.0 per frame), picked in C (compress over not_), no per-frame Python."""
    return list(islice(compress(frames, map(operator.not_, frame_converged)), limit))


def failed_text(n_failed, failed):
    """'; 3 frame(s) not converged: 4, 9, 17' (the first FAILED_FRAMES_REPORTED, then '...'),
    or '' when every frame converged."""
    if not n_failed:
        return ""
    shown = ", ".join("%g" % f for f in failed[:FAILED_FRAMES_REPORTED])
    return "; %d frame(s) not converged: %s%s" % (n_failed, shown,
                                                 ", ..." if n_failed > FAILED_FRAMES_REPORTED else "")


def summary_line(s):
    """compare_run's summary as the operator's one-line report."""
    b, m = s["blender"], s["marey"]
    return ("Compared %d frame(s): Blender %.3f ms/frame (IK %.3f), tip error max %.3g; marey "
            "%.4f ms/frame solving (batch of all frames %.4f ms/frame, call included), tip error max "
            "%.3g, converged %d/%d; solutions differ by at most %.3g deg%s"
            % (s["frames"], b["ms_per_frame"], b["ik_ms_per_frame"], b["max_tip_error"],
               m["ms_per_frame"], m["batch_ms_per_frame"], m["max_tip_error"],
               m["converged_frames"], s["frames"], s["max_angle_deg"],
               failed_text(s["frames"] - m["converged_frames"], m.get("failed_frames", []))))


# compare_ik's per-frame results as animated custom properties of the scene (one F-curve each,
# keyed at the compared frames), to be looked at in the Graph Editor: (property, per-frame
# column). Tip errors are in armature units, the angle in degrees, times in milliseconds.
CURVE_PROPS = (
    ("marey_compare_blender_tip_error", "blender_tip_error"),
    ("marey_compare_marey_tip_error", "marey_tip_error"),
    ("marey_compare_angle_deg", "angle_deg"),
    ("marey_compare_blender_ms", "blender_ms"),
    ("marey_compare_marey_ms", "marey_ms"),
)
CURVE_GROUP = "marey compare"


def write_curves(scene, result):
    """CURVE_PROPS as F-curves on the scene (anim.py: its action, a slot from Blender 4.4), keyed
    in bulk (fcurves.replace_keys: keyframe_points.add + foreach_set) over the compared frames;
    keys of these curves outside the compared range are kept, the rest of the scene's animation
    is untouched. Everything written is put back if a write fails (transaction.Transaction)."""
    from . import anim
    from .fcurves import replace_keys
    from .transaction import Transaction
    per = result["per_frame"]
    frames = per["frame"]
    frame_range = (float(frames[0]), float(frames[-1]))
    txn = Transaction(scene)
    for prop, _column in CURVE_PROPS:
        txn.channel('["%s"]' % prop, 1)
        txn.id_property(scene, prop)
    with txn:
        for prop, column in CURVE_PROPS:
            if prop not in scene:
                scene[prop] = 0.0  # the property the curve animates must exist (a float)
            channels = anim.ensure_channels(scene)
            fc = channels.ensure('["%s"]' % prop, 0, CURVE_GROUP)
            replace_keys([fc], frames, array('d', per[column]), 1, frame_range=frame_range)


