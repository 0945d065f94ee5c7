# SPDX-License-Identifier: GPL-3.0-or-later
"""_marey.Skeleton and _marey.IK: the API shape of addon/_marey.pyi and every error path.

Each bad input must raise TypeError (wrong type) or ValueError (wrong value) with a message that
starts with the method's name, and never crash. The error table at the bottom is the contract:
one row per way of getting it wrong.
"""
import math
from array import array

import numpy as np
import pytest

import _marey
from test_skeleton_oracle import chain, identity_pose

N = 4
SOLVE_TOL = 1e-5  # the C default tol of IK.solve()/solve_frames() (IK.options): converged means within it


def make_chain(n=N, **kw):
    parents, rest, lengths = chain(n)
    return _marey.Skeleton(parents, rest.ravel(), list(lengths), **kw)


@pytest.fixture
def sk():
    s = make_chain(names=["root", "upper", "lower", "hand"])
    for b in range(N):
        s.set_joint(b, "spherical")
    return s


def targets_for(sk, bone=N - 1):
    """A reachable target: the tip of the chain after bending it a little."""
    pose = identity_pose(N)
    pose[:, 3:7] = [math.cos(0.2), math.sin(0.2), 0.0, 0.0]
    t = np.zeros(10)
    t[0:3] = np.asarray(sk.tails(pose.ravel())).reshape(-1, 3)[bone]
    t[3] = 1.0
    return t


# --- constants and shape -----------------------------------------------------------------

def test_module_constants_match_the_stub():
    assert _marey.POSE_STRIDE == 10
    assert _marey.TARGET_STRIDE == 10
    assert _marey.STATS_STRIDE == 5
    assert _marey.IK_OPTIONS == ("method", "tol", "tol_orient", "max_iter", "max_step", "prefer",
                                 "prefer_weight", "damping", "gamma_max", "line_search",
                                 "restarts", "seed", "time_cap")
    assert _marey.SOLVERS == ("pinv", "dls", "sdls", "transpose", "ccd")
    assert _marey.INHERIT_SCALE == ("FULL", "FIX_SHEAR", "ALIGNED", "AVERAGE", "NONE",
                                    "NONE_LEGACY")
    assert _marey.JOINT_KINDS == ("fixed", "spherical", "revolute", "prismatic")


def test_new_skeleton_has_bones_but_no_dofs():
    s = make_chain()
    assert s.n_bones == N and s.n_dofs == 0 and s.dofs() == ()
    assert s.names is None


def test_names_are_kept_as_a_tuple(sk):
    assert sk.names == ("root", "upper", "lower", "hand")


def test_dofs_follow_bones_then_axes_with_locks_removed():
    s = make_chain()
    s.set_joint(1, "spherical", lock=(False, True, False))
    s.set_joint(2, "revolute", axis=(1, 0, 0))
    s.set_joint(3, "prismatic", axis=(0, 0, 1), stretch=0.0)
    assert s.dofs() == ((1, "spherical", 0), (1, "spherical", 2), (2, "revolute", -1),
                        (3, "prismatic", -1))
    assert s.n_dofs == 4


def test_stretch_adds_one_dof_after_the_rotations():
    s = make_chain()
    s.set_joint(1, "spherical", stretch=0.5)
    assert s.dofs() == ((1, "spherical", 0), (1, "spherical", 1), (1, "spherical", 2),
                        (1, "stretch", 3))


def test_set_joint_fixed_removes_the_dofs(sk):
    sk.set_joint(2, "fixed")
    assert [d[0] for d in sk.dofs()] == [0, 0, 0, 1, 1, 1, 3, 3, 3]


def test_rest_pose_is_identity_basis():
    s = make_chain()
    p = s.rest_pose()
    assert isinstance(p, array) and p.typecode == "d"
    assert list(p) == list(identity_pose(N).ravel())


def test_fk_of_rest_pose_is_rest_and_accepts_every_buffer_kind():
    parents, rest, lengths = chain(N)
    s = _marey.Skeleton(parents, rest.ravel(), lengths)
    pose = identity_pose(N)
    for buf in (pose, pose.ravel(), array("d", pose.ravel()), memoryview(pose.ravel())):
        m = np.asarray(s.fk(buf))
        assert m.shape == (N * 16,)
        assert np.array_equal(m.reshape(N, 4, 4), rest)


def test_fk_writes_into_out_and_returns_it():
    s = make_chain()
    out = np.zeros(N * 16)
    r = s.fk(s.rest_pose(), out=out)
    assert r is out and out[15] == 1.0


def test_heads_and_tails_of_a_straight_chain():
    s = make_chain()
    h = np.asarray(s.heads(s.rest_pose())).reshape(N, 3)
    t = np.asarray(s.tails(s.rest_pose())).reshape(N, 3)
    assert np.allclose(h[:, 1], np.arange(N)) and np.allclose(t[:, 1], np.arange(1, N + 1))


def test_fk_batch_of_zero_poses_is_empty():
    s = make_chain()
    assert len(s.fk_batch(array("d"))) == 0


def test_jacobian_shape_rows_by_dofs(sk):
    j = sk.jacobian(sk.rest_pose(), [3, 1])
    assert len(j) == 6 * sk.n_dofs
    j6 = sk.jacobian(sk.rest_pose(), [3], orientation=True)
    assert len(j6) == 6 * sk.n_dofs


def test_jacobian_without_dofs_is_empty():
    s = make_chain()
    assert len(s.jacobian(s.rest_pose(), [2])) == 0


def test_ik_keeps_its_skeleton_goals_and_the_c_defaults(sk):
    ik = sk.ik([{"bone": 3}])
    assert type(ik).__name__ == "IK" and ik.skeleton is sk and ik.n_goals == 1
    # The chain of bone 3 up to the root: every DOF of the 4 spherical bones.
    assert ik.active_dofs == tuple(range(sk.n_dofs))
    o = ik.options
    assert set(o) == set(_marey.IK_OPTIONS)
    # mr_ik_opts_default() (csrc/ik.c), as the stub documents them.
    assert (o["method"], o["tol"], o["max_iter"], o["prefer"], o["prefer_weight"],
            o["restarts"], o["seed"], o["time_cap"]) == ("sdls", SOLVE_TOL, 100, "none", 0.1, 0,
                                                         0, 0.0)
    with pytest.raises(TypeError):
        type(ik)()
    assert repr(ik).startswith("<_marey.IK n_goals=1")


def test_options_given_to_ik_are_its_defaults_and_a_call_overrides_them(sk):
    ik = sk.ik([{"bone": 3}], method="dls", max_iter=7, prefer="rest")
    assert (ik.options["method"], ik.options["max_iter"], ik.options["prefer"]) == ("dls", 7,
                                                                                   "rest")
    t = targets_for(sk)
    same = sk.ik([{"bone": 3}]).solve(t, method="dls", max_iter=7, prefer="rest")
    assert np.array_equal(ik.solve(t).pose, same.pose)
    other = ik.solve(t, method="pinv")
    assert np.array_equal(other.pose, sk.ik([{"bone": 3}]).solve(t, method="pinv", max_iter=7,
                                                                  prefer="rest").pose)
    assert ik.options["method"] == "dls"   # a call's options are its own


def test_an_ik_refuses_to_run_after_its_skeleton_changed(sk):
    ik = sk.ik([{"bone": 3}])
    t = targets_for(sk)
    assert ik.solve(t).converged
    sk.set_joint(0, "spherical")            # the same joint again: still a change
    with pytest.raises(RuntimeError, match=r"^IK.solve\(\): the Skeleton .* changed"):
        ik.solve(t)
    assert sk.ik([{"bone": 3}]).solve(t).converged
    ik = sk.ik([{"bone": 3}])
    make = chain(2)
    sk.__init__(make[0], make[1].ravel(), list(make[2]))
    with pytest.raises(RuntimeError, match=r"^IK.solve_frames\(\): the Skeleton"):
        ik.solve_frames(t, sk.rest_pose())
    del sk
    assert ik.skeleton.n_bones == 2   # kept alive by the IK


def test_solve_returns_a_read_only_solve_result(sk):
    r = sk.ik([{"bone": 3}]).solve(targets_for(sk))
    assert type(r).__name__ == "SolveResult"
    assert isinstance(r.pose, array) and len(r.pose) == N * 10
    assert isinstance(r.converged, bool) and isinstance(r.iterations, int)
    assert r.attempts >= 1
    assert len(r.goal_errors) == 1 and len(r.goal_errors[0]) == 2
    assert r.position_error == pytest.approx(r.goal_errors[0][0])
    with pytest.raises(AttributeError):
        r.converged = False
    with pytest.raises(TypeError):
        type(r)()
    assert "SolveResult(converged=" in repr(r)


def test_solve_leaves_the_input_pose_alone(sk):
    pose = np.asarray(sk.rest_pose())
    before = pose.copy()
    sk.ik([{"bone": 3}]).solve(targets_for(sk), pose)
    assert np.array_equal(pose, before)


def test_solve_frames_returns_a_frames_result_and_fills_out_and_stats(sk):
    t = np.tile(targets_for(sk), (5, 1))
    out = np.zeros(5 * N * 4)
    S = _marey.STATS_STRIDE
    stats = np.zeros(5 * S)
    out_pose = np.zeros(5 * N * 10)
    s = sk.ik([{"bone": 3}]).solve_frames(t, sk.rest_pose(), out, out_pose=out_pose,
                                          stats=stats)
    assert type(s).__name__ == "FramesResult" and "converged_frames=5" in repr(s)
    assert s.frames == 5 and s.out is out and s.out_pose is out_pose and s.stats is stats
    with pytest.raises(AttributeError):
        s.converged = False
    # The target is reachable (targets_for bends the chain to it), so every frame converges:
    # flag 1, position error within the solve's tol, and the solved tip really is on the target
    # (measured independently through tails(), not from the solver's own report).
    assert s.converged is True and s.converged_frames == 5
    assert np.allclose(out.reshape(5, N, 4), out_pose.reshape(5, N, 10)[:, :, 3:7])
    st = stats.reshape(5, S)
    assert np.all(st[:, 0] == 1.0), st
    assert np.all(st[:, 2] <= SOLVE_TOL) and s.max_position_error <= SOLVE_TOL, st
    assert np.array_equal(np.asarray(s.position_errors), st[:, 2])
    # The 5th column: each frame's solve time, measured by the core (a monotonic clock).
    assert np.array_equal(np.asarray(s.seconds), st[:, 4]) and all(x > 0.0 for x in s.seconds)
    for f in range(5):
        tip = np.asarray(sk.tails(out_pose.reshape(5, N * 10)[f])).reshape(-1, 3)[3]
        assert np.linalg.norm(tip - t[f, :3]) <= SOLVE_TOL


def test_solve_frames_makes_out_and_stats_when_none(sk):
    s = sk.ik([{"bone": 3}]).solve_frames(targets_for(sk), sk.rest_pose())
    assert isinstance(s.out, array) and len(s.out) == N * 4 and s.out_pose is None
    assert isinstance(s.stats, array) and len(s.stats) == _marey.STATS_STRIDE


def test_a_frame_that_does_not_converge_makes_the_batch_not_converged(sk):
    far = targets_for(sk)
    far[:3] = (50.0, 0.0, 0.0)                  # out of reach of a chain of length 4
    s = sk.ik([{"bone": 3}]).solve_frames(np.concatenate([targets_for(sk), far]),
                                          sk.rest_pose())
    assert s.converged is False and s.converged_frames == 1
    assert list(s.frame_converged) == [1.0, 0.0]
    assert s.converged == sk.ik([{"bone": 3}]).solve(far).converged


def test_deprecated_skeleton_solve_and_solve_frames_are_the_ik_ones(sk):
    t = targets_for(sk)
    r = sk.solve([{"bone": 3}], t, method="dls")
    assert np.array_equal(r.pose, sk.ik([{"bone": 3}]).solve(t, method="dls").pose)
    # solve_frames keeps its old default (prefer='previous'), its dict and a stats of N x 4.
    frames = np.tile(t, (3, 1))
    out, new_out = np.zeros(3 * N * 4), np.zeros(3 * N * 4)
    stats4 = np.zeros(3 * 4)
    d = sk.solve_frames([{"bone": 3}], frames, sk.rest_pose(), out, stats=stats4)
    new = sk.ik([{"bone": 3}], prefer="previous").solve_frames(frames, sk.rest_pose(), new_out)
    assert d == {"frames": 3, "converged": 3, "max_position_error": new.max_position_error,
                 "max_orientation_error": new.max_orientation_error,
                 "mean_iterations": new.mean_iterations, "out": out}
    assert np.array_equal(out, new_out)
    assert np.array_equal(stats4.reshape(3, 4),
                          np.asarray(new.stats).reshape(3, _marey.STATS_STRIDE)[:, :4])


def test_goal_keys_are_all_accepted(sk):
    g = {"bone": 3, "tail": True, "chain": 2, "weight": 1.0, "rotation": False,
         "orient_weight": 1.0, "pole": False, "pole_angle": 0.0, "stretch": True,
         "influence": 1.0}
    r = sk.ik([g]).solve(targets_for(sk))
    assert math.isfinite(r.position_error)
    # point: a bone-local effector (a tool flange), overriding tail.
    at_tail = sk.ik([{"bone": 3, "point": (0.0, 1.0, 0.0)}]).solve(targets_for(sk))
    assert np.array_equal(at_tail.pose, sk.ik([{"bone": 3}]).solve(targets_for(sk)).pose)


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
    ("solve pose NaN", lambda s: s.solve([{"bone": 3}], T1, NAN_POSE), ValueError, "bone 1"),
    ("solve pose wrong size", lambda s: s.solve([{"bone": 3}], T1, np.zeros(10)), ValueError, "pose"),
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
    ("solve chain without a free DOF", lambda s: _marey.Skeleton(P, R, L).solve([{"bone": 3}], T1), ValueError, "no free DOF"),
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


@pytest.mark.parametrize("what,call,exc,fragment", ERRORS, ids=[e[0] for e in ERRORS])
def test_bad_input_raises_a_named_error(sk, what, call, exc, fragment):
    with pytest.raises(exc) as info:
        call(sk)
    msg = str(info.value)
    assert fragment in msg, msg
    # Messages start with the function's name (argument-parsing errors come from CPython and
    # name the function their own way: "'conected' is an invalid keyword argument for ...").
    if "keyword" not in what:
        assert msg.startswith(("Skeleton(", "Skeleton.", "IK.")), msg


def test_error_messages_use_bone_names(sk):
    with pytest.raises(ValueError, match=r"bone 1 \('upper'\)"):
        sk.fk(NAN_POSE)


def test_set_joint_error_leaves_the_previous_joint(sk):
    before = sk.dofs()
    with pytest.raises(ValueError):
        sk.set_joint(1, "revolute", axis=(0, 0, 0))
    assert sk.dofs() == before


def test_skeleton_works_after_every_error(sk):
    for _, call, exc, _ in ERRORS:
        with pytest.raises(exc):
            call(sk)
    r = sk.ik([{"bone": 3}]).solve(targets_for(sk))
    assert r.converged


def test_goal_dict_mutated_while_parsed_does_not_crash(sk):
    # A value whose __index__ clears the goal dict: the binding parses a private copy, so the
    # keys it reads stay alive and the solve uses the values it saw.
    class Clearing:
        def __init__(self, d):
            self.d = d

        def __index__(self):
            self.d.clear()
            return 3

    g = {}
    g["bone"] = Clearing(g)
    g["tail"] = True
    g["weight"] = 1.0
    r = sk.ik([g]).solve(targets_for(sk))
    assert r.converged and g == {}


def test_repr_names_bones_and_dofs(sk):
    assert repr(sk) == "<_marey.Skeleton n_bones=4 n_dofs=12>"


def test_lock_none_means_nothing_locked():
    s = make_chain()
    for _ in range(20):   # an uninitialized lock would lock random axes now and then
        s.set_joint(1, "spherical", lock=None)
        assert s.dofs() == ((1, "spherical", 0), (1, "spherical", 1), (1, "spherical", 2))
