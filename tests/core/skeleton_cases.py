# SPDX-License-Identifier: GPL-3.0-or-later
"""The Skeleton / IK test cases shared by test_skeleton_api.py and test_ik_leaks.py: a named
4-bone chain, a reachable target, and the error table (one row per way of getting a call wrong:
id, call, exception, message fragment). A helper module, not collected.
"""
import math
from array import array

import numpy as np

import _marey
from skeleton_oracle import chain, identity_pose

N = 4
# The C default tol of IK.solve()/solve_frames() (IK.options): converged means within it.
SOLVE_TOL = 1e-5


def make_chain(n=N, **kw):
    parents, rest, lengths = chain(n)
    return _marey.Skeleton(parents, rest.ravel(), list(lengths), **kw)


def targets_for(sk, bone=N - 1):
    """A reachable target: the tip of the chain after bending it a little."""
    pose = identity_pose(N)
    pose[:, 3:7] = [math.cos(0.2), math.sin(0.2), 0.0, 0.0]
    t = np.zeros(10)
    t[0:3] = np.asarray(sk.tails(pose.ravel())).reshape(-1, 3)[bone]
    t[3] = 1.0
    return t


# --- the error table ---------------------------------------------------------------------

P, R, L = chain(N)
R = R.ravel()
L = list(L)
NAN_POSE = identity_pose(N).ravel()
NAN_POSE[13] = float("nan")
UNNORM_POSE = identity_pose(N).ravel()
UNNORM_POSE[13] = 2.0
ZERO_SCALE = identity_pose(N).ravel()
ZERO_SCALE[17] = 0.0
T1 = np.array([0, 3, 1, 1, 0, 0, 0, 0, 0, 0], dtype=float)
T_NAN = T1.copy()
T_NAN[0] = float("nan")
T_BADQ = T1.copy()
T_BADQ[3] = 3.0
SHEARED = chain(N)[1]
SHEARED[2][0, 1] = 0.5
NONFINITE_REST = chain(N)[1]
NONFINITE_REST[1][0, 3] = float("inf")


def _solve(goals=({"bone": 3},), targets=T1, **kw):
    return lambda s: s.ik(goals).solve(targets, **kw)


def _frames(goals=({"bone": 3},), targets=T1, base=None, **kw):
    return lambda s: s.ik(goals).solve_frames(targets, s.rest_pose() if base is None else base,
                                              **kw)


def _ik(goals=({"bone": 3},), **kw):
    return lambda s: s.ik(goals, **kw)


ERRORS = [
    # constructor
    ("ctor parents not a sequence", lambda s: _marey.Skeleton(3, R, L), TypeError, "Skeleton()"),
    ("ctor parents empty", lambda s: _marey.Skeleton([], array("d"), []), ValueError, "at least one"),
    ("ctor parent after child", lambda s: _marey.Skeleton([-1, 2, 1, 2], R, L), ValueError, "parents[1]"),
    ("ctor parent self", lambda s: _marey.Skeleton([-1, 1, 1, 2], R, L), ValueError, "parents[1]"),
    ("ctor parent below -1", lambda s: _marey.Skeleton([-2, 0, 1, 2], R, L), ValueError, "parents[0]"),
    ("ctor parent float", lambda s: _marey.Skeleton([-1, 0.5, 1, 2], R, L), TypeError, "parents[1]"),
    ("ctor rest wrong size", lambda s: _marey.Skeleton(P, R[:-16], L), ValueError, "rest"),
    ("ctor rest not float64", lambda s: _marey.Skeleton(P, array("f", R), L), TypeError, "rest"),
    ("ctor rest a list", lambda s: _marey.Skeleton(P, list(R), L), TypeError, "rest"),
    ("ctor rest sheared", lambda s: _marey.Skeleton(P, SHEARED.ravel(), L), ValueError, "bone 2"),
    ("ctor rest non-finite", lambda s: _marey.Skeleton(P, NONFINITE_REST.ravel(), L), ValueError, "bone 1"),
    ("ctor zero-length bone", lambda s: _marey.Skeleton(P, R, [1, 0, 1, 1]), ValueError, "lengths[1]"),
    ("ctor negative length", lambda s: _marey.Skeleton(P, R, [1, 1, -1, 1]), ValueError, "lengths[2]"),
    ("ctor NaN length", lambda s: _marey.Skeleton(P, R, [1, 1, 1, float("nan")]), ValueError, "lengths[3]"),
    ("ctor lengths count", lambda s: _marey.Skeleton(P, R, [1, 1]), ValueError, "lengths"),
    ("ctor length a str", lambda s: _marey.Skeleton(P, R, [1, "a", 1, 1]), TypeError, "lengths[1]"),
    ("ctor unknown inherit_scale", lambda s: _marey.Skeleton(P, R, L, inherit_scale=["FULL", "FUL", "NONE", "NONE"]), ValueError, "FUL"),
    ("ctor inherit_scale not str", lambda s: _marey.Skeleton(P, R, L, inherit_scale=[0, 0, 0, 0]), TypeError, "inherit_scale"),
    ("ctor connected count", lambda s: _marey.Skeleton(P, R, L, connected=[True]), ValueError, "connected"),
    ("ctor names count", lambda s: _marey.Skeleton(P, R, L, names=["a"]), ValueError, "names"),
    ("ctor names not str", lambda s: _marey.Skeleton(P, R, L, names=["a", 1, "c", "d"]), TypeError, "names[1]"),
    ("ctor unknown keyword", lambda s: _marey.Skeleton(P, R, L, conected=[0] * 4), TypeError, "conected"),
    # set_joint
    ("joint bone out of range", lambda s: s.set_joint(4), ValueError, "Skeleton.set_joint(): bone 4"),
    ("joint bone negative", lambda s: s.set_joint(-1), ValueError, "Skeleton.set_joint(): bone -1"),
    ("joint bone a str", lambda s: s.set_joint("hand"), TypeError, "Skeleton.set_joint()"),
    ("joint unknown kind", lambda s: s.set_joint(1, "ball"), ValueError, "'ball'"),
    ("joint zero axis", lambda s: s.set_joint(1, "revolute", axis=(0, 0, 0)), ValueError, "axis"),
    ("joint NaN axis", lambda s: s.set_joint(1, "revolute", axis=(0, float("nan"), 1)), ValueError, "axis"),
    ("joint axis length 2", lambda s: s.set_joint(1, "revolute", axis=(0, 1)), ValueError, "axis"),
    ("joint min > max spherical", lambda s: s.set_joint(1, limits=((0, 1), (1, -1), None)), ValueError, "limits[1]"),
    ("joint min > max revolute", lambda s: s.set_joint(1, "revolute", limits=(1, 0)), ValueError, "limits"),
    ("joint NaN limit", lambda s: s.set_joint(1, "revolute", limits=(float("nan"), 0)), ValueError, "limits"),
    ("joint limits 2 axes", lambda s: s.set_joint(1, limits=((0, 1), (0, 1))), ValueError, "limits"),
    ("joint unknown limit model", lambda s: s.set_joint(1, limit_model="ellipse"), ValueError, "'ellipse'"),
    ("joint stiffness 1", lambda s: s.set_joint(1, stiffness=(0, 1.0, 0)), ValueError, "stiffness"),
    ("joint stiffness negative", lambda s: s.set_joint(1, stiffness=(-0.1, 0, 0)), ValueError, "stiffness"),
    ("joint stretch 2", lambda s: s.set_joint(1, stretch=2.0), ValueError, "stretch"),
    ("joint prismatic on connected", lambda s: _marey.Skeleton(P, R, L, connected=[False, True, True, True]).set_joint(1, "prismatic"), ValueError, "connected"),
    # fk and friends
    ("fk pose wrong size", lambda s: s.fk(np.zeros(30)), ValueError, "Skeleton.fk(): pose"),
    ("fk pose not a buffer", lambda s: s.fk([0.0] * 40), TypeError, "Skeleton.fk(): pose"),
    ("fk pose NaN", lambda s: s.fk(NAN_POSE), ValueError, "bone 1"),
    ("fk pose quaternion not unit", lambda s: s.fk(UNNORM_POSE), ValueError, "bone 1"),
    ("fk pose zero scale", lambda s: s.fk(ZERO_SCALE), ValueError, "bone 1"),
    ("fk out wrong size", lambda s: s.fk(s.rest_pose(), out=np.zeros(3)), ValueError, "out"),
    ("fk out read-only", lambda s: s.fk(s.rest_pose(), out=bytes(8 * 16 * N)), TypeError, "out"),
    ("tails pose NaN", lambda s: s.tails(NAN_POSE), ValueError, "Skeleton.tails()"),
    ("heads pose wrong size", lambda s: s.heads(np.zeros(10)), ValueError, "Skeleton.heads()"),
    ("fk_batch ragged", lambda s: s.fk_batch(np.zeros(45)), ValueError, "Skeleton.fk_batch(): poses"),
    ("fk_batch NaN in second pose", lambda s: s.fk_batch(np.concatenate([identity_pose(N).ravel(), NAN_POSE])), ValueError, "poses[1]"),
    ("fk_batch out overlaps", lambda s: (lambda b: s.fk_batch(b[:40], out=b))(np.zeros(64)), ValueError, "overlap"),
    ("jacobian effector out of range", lambda s: s.jacobian(s.rest_pose(), [4]), ValueError, "effectors[0]"),
    ("jacobian effector a float", lambda s: s.jacobian(s.rest_pose(), [1.5]), TypeError, "effectors[0]"),
    ("jacobian effectors not a sequence", lambda s: s.jacobian(s.rest_pose(), 3), TypeError, "effectors"),
    ("jacobian pose NaN", lambda s: s.jacobian(NAN_POSE, [3]), ValueError, "Skeleton.jacobian()"),
    # solve: goals
    ("solve goals empty", _solve(goals=[]), ValueError, "goals"),
    ("solve goals not a sequence", _solve(goals=5), TypeError, "goals"),
    ("solve goal not a dict", _solve(goals=[3]), TypeError, "goal 0"),
    ("solve goal missing bone", _solve(goals=[{"tail": True}]), ValueError, "goal 0: missing required key 'bone'"),
    ("solve goal unknown key", _solve(goals=[{"bone": 3}, {"bnoe": 3}], targets=np.tile(T1, 2)), ValueError, "Skeleton.ik(): goal 1: unknown key 'bnoe'"),
    ("solve goal bone out of range", _solve(goals=[{"bone": 9}]), ValueError, "goal 0: bone = 9: it must be the index of a bone"),
    ("solve goal bone negative", _solve(goals=[{"bone": -1}]), ValueError, "goal 0: bone = -1"),
    ("solve goal bone 2**40", _solve(goals=[{"bone": 2**40}]), ValueError, "goal 0: bone is out of range"),
    ("solve goal point NaN", _solve(goals=[{"bone": 3, "point": (0, float("nan"), 0)}]), ValueError, "goal 0: point"),
    ("solve goal point short", _solve(goals=[{"bone": 3, "point": (0, 1)}]), ValueError, "goal 0: point"),
    ("solve goal bone a str", _solve(goals=[{"bone": "hand"}]), TypeError, "goal 0"),
    ("solve goal weight 0", _solve(goals=[{"bone": 3, "weight": 0.0}]), ValueError, "weight"),
    ("solve goal weight NaN", _solve(goals=[{"bone": 3, "weight": float("nan")}]), ValueError, "weight"),
    ("solve goal influence 2", _solve(goals=[{"bone": 3, "influence": 2.0}]), ValueError, "influence"),
    ("solve goal chain negative", _solve(goals=[{"bone": 3, "chain": -1}]), ValueError, "chain"),
    ("solve goal key not str", _solve(goals=[{"bone": 3, 1: 2}]), TypeError, "goal 0"),
    ("solve head goal on root", _solve(goals=[{"bone": 0, "tail": False}]), ValueError, "goal 0"),
    # solve: targets, pose, options
    ("solve targets wrong size", _solve(targets=np.zeros(7)), ValueError, "targets"),
    ("solve targets two goals for one", _solve(targets=np.zeros(20)), ValueError, "targets"),
    ("solve targets NaN", _solve(targets=T_NAN), ValueError, "goal 0"),
    ("solve targets bad orientation", _solve(goals=[{"bone": 3, "rotation": True}], targets=T_BADQ), ValueError, "goal 0"),
    ("solve targets list", _solve(targets=list(T1)), TypeError, "targets"),
    ("solve pose NaN", lambda s: s.ik([{"bone": 3}]).solve(T1, NAN_POSE), ValueError, "bone 1"),
    ("solve pose wrong size", lambda s: s.ik([{"bone": 3}]).solve(T1, np.zeros(10)), ValueError, "pose"),
    ("solve unknown method", _solve(method="newton"), ValueError, "'newton'"),
    ("solve method not str", _solve(method=1), TypeError, "method"),
    ("solve tol 0", _solve(tol=0.0), ValueError, "tol"),
    ("solve tol NaN", _solve(tol=float("nan")), ValueError, "tol"),
    ("solve max_iter negative", _solve(max_iter=-1), ValueError, "max_iter = -1"),
    ("solve max_iter 2**40", _solve(max_iter=2**40), ValueError, "max_iter is out of range"),
    ("solve max_iter a float", _solve(max_iter=2.0), TypeError, "max_iter"),
    ("solve damping 0", _solve(damping=0.0), ValueError, "damping = 0"),
    ("solve max_step inf", _solve(max_step=float("inf")), ValueError, "max_step = inf"),
    ("solve gamma_max negative", _solve(gamma_max=-1.0), ValueError, "gamma_max"),
    ("ik tol 0", _ik(tol=0.0), ValueError, "Skeleton.ik(): invalid argument: tol = 0"),
    ("ik unknown option", _ik(tool=1.0), TypeError, "tool"),
    ("ik prefer pose NaN", _ik(prefer=np.full(10 * N, np.nan)), ValueError, "prefer"),
    ("solve prefer unknown", _solve(prefer="restpose"), ValueError, "'restpose'"),
    ("solve prefer pose wrong size", _solve(prefer=np.zeros(10)), ValueError, "prefer"),
    ("solve prefer_weight negative", _solve(prefer_weight=-1.0), ValueError, "prefer_weight"),
    ("solve restarts negative", _solve(restarts=-1), ValueError, "restarts"),
    ("solve unknown keyword", _solve(mehtod="dls"), TypeError, "mehtod"),
    ("solve tol_orient NaN", _solve(tol_orient=float("nan")), ValueError, "tol_orient"),
    ("solve time_cap negative", _solve(time_cap=-1.0), ValueError, "time_cap"),
    ("solve time_cap NaN", _solve(time_cap=float("nan")), ValueError, "time_cap"),
    ("solve prefer_weight NaN", _solve(prefer_weight=float("nan")), ValueError, "prefer_weight"),
    ("solve prefer pose NaN", _solve(prefer=np.full(10 * N, np.nan)), ValueError, "prefer"),
    ("solve seed negative", _solve(seed=-1), ValueError, "seed"),
    ("solve seed 2**64", _solve(seed=2**64), ValueError, "seed"),
    ("solve seed a float", _solve(seed=1.5), TypeError, "seed"),
    ("solve goal orient_weight negative", _solve(goals=[{"bone": 3, "orient_weight": -1.0}]), ValueError, "orient_weight"),
    ("solve goal pole_angle NaN", _solve(goals=[{"bone": 3, "pole_angle": float("nan")}]), ValueError, "pole_angle"),
    ("solve chain without a free DOF", lambda s: _marey.Skeleton(P, R, L).ik([{"bone": 3}]), ValueError, "no free DOF"),
    # solve_frames
    ("frames targets ragged", _frames(targets=np.zeros(15)), ValueError, "targets"),
    ("frames targets empty", _frames(targets=np.zeros(0)), ValueError, "targets"),
    ("frames NaN in frame 2", _frames(targets=np.concatenate([T1, T1, T_NAN])), ValueError, "frame 2"),
    ("frames base wrong count", _frames(targets=np.tile(T1, 3), base=np.tile(identity_pose(N).ravel(), 2)), ValueError, "base"),
    ("frames base NaN", _frames(base=NAN_POSE), ValueError, "bone 1"),
    ("frames out wrong size", _frames(out=np.zeros(3)), ValueError, "out"),
    ("frames out read-only", _frames(out=bytes(8 * 4 * N)), TypeError, "out"),
    ("frames out_pose wrong size", _frames(out_pose=np.zeros(3)), ValueError, "out_pose"),
    ("frames stats wrong size", _frames(stats=np.zeros(3)), ValueError, "stats"),
    ("frames out overlaps out_pose", lambda s: (lambda b: s.ik([{"bone": 3}]).solve_frames(T1, s.rest_pose(), b[:16], out_pose=b[:40]))(np.zeros(40)), ValueError, "overlap"),
    ("frames out overlaps targets", lambda s: (lambda b: s.ik([{"bone": 3}]).solve_frames(b[:10], s.rest_pose(), b[:16]))(np.concatenate([T1, np.zeros(6)])), ValueError, "overlap"),
    ("frames stats overlaps base", lambda s: (lambda b: s.ik([{"bone": 3}]).solve_frames(T1, b, stats=b[:_marey.STATS_STRIDE]))(np.asarray(s.rest_pose())), ValueError, "stats must not overlap base"),
    ("frames unknown method", _frames(method="lm"), ValueError, "'lm'"),
    ("frames max_iter negative", _frames(max_iter=-1), ValueError, "max_iter"),
    ("frames tol_orient NaN", _frames(tol_orient=float("nan")), ValueError, "tol_orient"),
    ("frames prefer pose wrong size", _frames(prefer=np.zeros(10)), ValueError, "prefer"),
    ("frames prefer pose NaN", _frames(prefer=np.full(10 * N, np.nan)), ValueError, "prefer"),
    ("frames prefer_weight negative", _frames(prefer_weight=-1.0), ValueError, "prefer_weight"),
    ("frames goal unknown key", _frames(goals=[{"bone": 3, "tial": False}]), ValueError, "Skeleton.ik(): goal 0: unknown key 'tial'"),
]
