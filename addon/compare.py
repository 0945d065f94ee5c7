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

from . import _marey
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

# marey_ms: that frame's own solve (a one-frame solve_frames call, warm-started as the batch
# does); marey_batch_ms: the one batch call's time / N, the same in every row.
CSV_COLUMNS = ("frame", "blender_ms", "blender_ms_without_ik", "marey_ms", "marey_batch_ms",
               "blender_tip_error", "marey_tip_error", "angle_deg")


def _rotation_of(m16, k):
    """The rotation (unit quaternion) of the k-th row-major 4x4 in a buffer, scale removed."""
    o = 16 * k
    cols = []
    for c in range(3):
        v = (m16[o + c], m16[o + 4 + c], m16[o + 8 + c])
        norm = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        cols.append(tuple(x / norm for x in v))
    rows = [[cols[c][r] for c in range(3)] for r in range(3)]
    return _marey.matrix_to_quat(rows)


def compare_run(scene, rig, goal_list, skel, moving, frames, solver_kwargs, prefer, chain_length,
                progress=None):
    """Blender's IK frame by frame against marey's solve of the same goals.

    1. marey: sample the goals with the IK constraints muted when nothing sampled depends on them
       (sampling.sampling_plan; the frame_set times of this pass are then Blender's cost without
       IK), one solve_frames call over all frames (the batch: its results are the ones compared,
       its total time is reported), then every frame again in its own timed one-frame call
       (_per_frame_solves: marey's time per frame, measured as Blender's is), whose solutions
       are checked to equal the batch's; the tips from marey's FK of the batch's solution.
    2. Blender: the goals' constraints live, frame_set per frame (timed), tips and chain-bone
       rotations read from the pose bones.
    Returns {"summary": {...}, "per_frame": {column: [values]}}."""
    N, n, NG = len(frames), rig.n, len(goal_list)
    step = progress if progress is not None else (lambda value: None)
    muted_times = []
    sampling = {}
    targets, base = S.sample(scene, rig, goal_list, frames, times=muted_times, mute='ik',
                             info=sampling, progress=lambda k: step(k + 1))
    out = array('d', bytes(8 * N * n * 4))
    out_pose = array('d', bytes(8 * N * n * POSE_STRIDE))
    stats = array('d', bytes(8 * N * 4))
    t0 = time.perf_counter()
    goal_dicts = [g.as_dict() for g in goal_list]
    skel.solve_frames(goal_dicts, targets, base, out, out_pose=out_pose,
                      stats=stats, prefer=prefer, **solver_kwargs)
    marey_s = time.perf_counter() - t0
    fk = skel.fk_batch(out_pose)
    t0 = time.perf_counter()
    frame_s, frame_out = _per_frame_solves(skel, rig, goal_list, goal_dicts, targets, base, N,
                                           prefer, solver_kwargs)
    per_frame_wall_s = time.perf_counter() - t0
    # The per-frame calls repeat the batch's arithmetic exactly (same start, preference and
    # sign continuity), so their rotations equal the batch's bit for bit; a difference would
    # mean the per-frame times are of different solves, and is reported.
    per_frame_max_diff = max(map(abs, map(operator.sub, frame_out, out)), default=0.0)

    blender_times, blender_tips, blender_rots = [], [], []
    obj = rig.obj

    def read_blender(k):
        blender_tips.append([tuple(obj.pose.bones[rig.names[g.tip]].tail) for g in goal_list])
        blender_rots.append([tuple(obj.pose.bones[rig.names[i]].matrix.to_quaternion())
                             for i in moving])

    with S.unmuted([g.constraint for g in goal_list]):
        S.frame_loop(scene, frames, read_blender, times=blender_times,
                     progress=lambda k: step(N + k + 1))

    per = {c: [] for c in CSV_COLUMNS}
    for k, f in enumerate(frames):
        err_b = err_m = 0.0
        for j, g in enumerate(goal_list):
            o = (k * NG + j) * G.TARGET_STRIDE
            target = targets[o:o + 3]
            b = g.tip
            m = (k * n + b) * 16
            L = rig.lengths[b]
            tip_m = (fk[m + 3] + L * fk[m + 1], fk[m + 7] + L * fk[m + 5], fk[m + 11] + L * fk[m + 9])
            err_m = max(err_m, math.dist(tip_m, target))
            err_b = max(err_b, math.dist(blender_tips[k][j], target))
        angle = 0.0
        for j, i in enumerate(moving):
            angle = max(angle, _marey.quat_angle(blender_rots[k][j], _rotation_of(fk, k * n + i)))
        per["frame"].append(f)
        per["blender_ms"].append(blender_times[k] * 1e3)
        per["blender_ms_without_ik"].append(muted_times[k] * 1e3)
        per["marey_ms"].append(frame_s[k] * 1e3)
        per["marey_batch_ms"].append(marey_s / N * 1e3)
        per["blender_tip_error"].append(err_b)
        per["marey_tip_error"].append(err_m)
        per["angle_deg"].append(math.degrees(angle))

    def mean(xs):
        return sum(xs) / len(xs)

    blender_ms = mean(per["blender_ms"])
    without_ms = mean(per["blender_ms_without_ik"])
    marey_ms = mean(per["marey_ms"])
    summary = {
        "armature": rig.obj.name, "frames": N, "frame_start": frames[0], "frame_end": frames[-1],
        "goals": NG, "bones": len(moving), "chain_length": chain_length,
        "solver": solver_kwargs.get("method"), "marey_tips_from": MAREY_TIPS_FROM,
        # None, or why the IK stayed live while sampling (then "without IK" includes it)
        "ik_live_while_sampling_because": sampling.get("unmuted_because"),
        "blender": {
            "ms_per_frame": blender_ms, "ms_per_frame_without_ik": without_ms,
            "ik_ms_per_frame": blender_ms - without_ms,
            "max_tip_error": max(per["blender_tip_error"]),
            "mean_tip_error": mean(per["blender_tip_error"]),
        },
        "marey": {
            # mean of the per-frame calls' times (each frame solved and timed on its own)
            "ms_per_frame": marey_ms, "max_ms_per_frame": max(per["marey_ms"]),
            # the one solve_frames call over all frames, whose solutions are compared
            "batch_seconds": marey_s, "batch_ms_per_frame": marey_s / N * 1e3,
            # wall time around the per-frame calls (their sum is at most this)
            "per_frame_pass_seconds": per_frame_wall_s,
            "per_frame_equals_batch": per_frame_max_diff == 0.0,
            "per_frame_max_difference": per_frame_max_diff,
            "max_tip_error": max(per["marey_tip_error"]),
            "mean_tip_error": mean(per["marey_tip_error"]),
            "converged_frames": sum(1 for k in range(N) if stats[4 * k] != 0.0),
        },
        "max_angle_deg": max(per["angle_deg"]), "mean_angle_deg": mean(per["angle_deg"]),
    }
    return {"summary": summary, "per_frame": per}


def _per_frame_solves(skel, rig, goal_list, goal_dicts, targets, base, N, prefer, solver_kwargs):
    """Each frame solved in its own one-frame solve_frames call, timed alone.

    Frame k's call starts where the batch's frame k starts (mr_ik_solve_frames): its base pose
    with the chain bones from frame k-1's solution, children of stretched chain bones keeping the
    batch's compensation ratio, and (prefer 'previous') frame k-1's whole solution as the
    preferred pose; its quaternions are made sign-continuous with frame k-1's as the batch makes
    them. Returns (seconds per frame, N*n*4 rotations as the batch's `out` lays them out).
    A goal with influence < 1 blends its target from the call's base pose, which here holds the
    previous solution on the chain: those frames may then differ from the batch (reported by the
    caller's comparison)."""
    S = POSE_STRIDE
    n, NG = rig.n, len(goal_list)
    n10, G10 = n * S, NG * G.TARGET_STRIDE
    chain = set(G.chain_bones(goal_list))
    dofs = skel.dofs()
    active = sorted({d[0] for d in dofs if d[0] in chain})
    stretched = {d[0] for d in dofs if d[1] == "stretch" and d[0] in chain}
    stretch_children = [b for b in range(n) if rig.parents[b] in stretched and b not in active]
    per_base = len(base) == N * n10
    out_all = array('d', bytes(8 * N * n * 4))
    out = array('d', bytes(8 * n * 4))
    pose = array('d', bytes(8 * n10))
    seconds = []
    prev = None
    for k in range(N):
        bk = base[k * n10:(k + 1) * n10] if per_base else base
        start = array('d', bk)
        pref = prefer
        if k > 0:
            bprev = base[(k - 1) * n10:k * n10] if per_base else base
            for b in active:
                start[b * S:(b + 1) * S] = prev[b * S:(b + 1) * S]
            for b in stretch_children:
                for a in range(7, 10):
                    den = bprev[b * S + a]
                    if den != 0.0:
                        start[b * S + a] *= prev[b * S + a] / den
            if prefer == "previous":
                pref = prev
        tk = time.perf_counter()
        skel.solve_frames(goal_dicts, targets[k * G10:(k + 1) * G10], start, out, out_pose=pose,
                          prefer=pref, **solver_kwargs)
        seconds.append(time.perf_counter() - tk)
        if k > 0:  # the batch's sign continuity, applied to the pose it carries on too
            for b in range(n):
                o = (k - 1) * n * 4 + b * 4
                if sum(map(operator.mul, out[4 * b:4 * b + 4], out_all[o:o + 4])) < 0.0:
                    out[4 * b:4 * b + 4] = array('d', (-x for x in out[4 * b:4 * b + 4]))
                    pose[b * S + 3:b * S + 7] = out[4 * b:4 * b + 4]
        out_all[k * n * 4:(k + 1) * n * 4] = out
        prev = array('d', pose)
    return seconds, out_all


def write_csv(path, result):
    """The per-frame table as CSV (CSV_COLUMNS; repr: floats round-trip exactly)."""
    per = result["per_frame"]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for k in range(len(per["frame"])):
            w.writerow([repr(per[c][k]) for c in CSV_COLUMNS])


def summary_line(s):
    """compare_run's summary as the operator's one-line report."""
    b, m = s["blender"], s["marey"]
    return ("Compared %d frame(s): Blender %.3f ms/frame (IK %.3f), tip error max %.3g; marey "
            "%.4f ms/frame solved one by one (batch of all frames %.4f ms/frame), tip error max "
            "%.3g; solutions differ by at most %.3g deg"
            % (s["frames"], b["ms_per_frame"], b["ik_ms_per_frame"], b["max_tip_error"],
               m["ms_per_frame"], m["batch_ms_per_frame"], m["max_tip_error"], s["max_angle_deg"]))


