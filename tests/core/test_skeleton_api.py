# SPDX-License-Identifier: GPL-3.0-or-later
"""_marey.Skeleton and _marey.IK: the API shape of addon/_marey.pyi and every error path.

Each bad input must raise TypeError (wrong type) or ValueError (wrong value) with a message that
starts with the method's name, and never crash. The error table (skeleton_cases.ERRORS) is the
contract: one row per way of getting it wrong.
"""
import math
from array import array

import numpy as np
import pytest

import _marey
from skeleton_cases import ERRORS, N, NAN_POSE, SOLVE_TOL, make_chain, targets_for
from skeleton_oracle import chain, identity_pose


@pytest.fixture
def sk():
    s = make_chain(names=["root", "upper", "lower", "hand"])
    for b in range(N):
        s.set_joint(b, "spherical")
    return s


# --- constants and shape -----------------------------------------------------------------

def test_module_constants_match_the_stub():
    assert _marey.POSE_STRIDE == 10
    assert _marey.TARGET_STRIDE == 10
    assert _marey.STATS_STRIDE == 5
    assert _marey.IK_OPTIONS == ("method", "tol", "tol_orient", "max_iter", "max_step", "prefer",
                                 "prefer_weight", "damping", "gamma_max", "line_search",
                                 "restarts", "seed", "time_cap", "analytic")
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


def test_goal_keys_are_all_accepted(sk):
    g = {"bone": 3, "tail": True, "chain": 2, "weight": 1.0, "rotation": False,
         "orient_weight": 1.0, "pole": False, "pole_angle": 0.0, "stretch": True,
         "influence": 1.0}
    r = sk.ik([g]).solve(targets_for(sk))
    assert math.isfinite(r.position_error)
    # point: a bone-local effector (a tool flange), overriding tail.
    at_tail = sk.ik([{"bone": 3, "point": (0.0, 1.0, 0.0)}]).solve(targets_for(sk))
    assert np.array_equal(at_tail.pose, sk.ik([{"bone": 3}]).solve(targets_for(sk)).pose)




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
