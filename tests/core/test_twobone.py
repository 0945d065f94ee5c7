# SPDX-License-Identifier: GPL-3.0-or-later
"""The two-bone closed form through the binding: the option `analytic`, IK.analytic_goals, what
the closed form returns (checked with the numpy FK oracle, not with the solver), and bad input.

The C side (tests/c/test_ik_analytic.c) compares the closed form with the iterative solver to
1e-9 of the chain; here the oracle is skeleton_oracle's FK (numpy) and plane geometry.
"""
import math

import numpy as np
import pytest

import _marey
import skeleton_oracle as O

# The closed form's tip is on a reachable target to rounding (a few rotations and one FK in
# double): 1e-12 of a unit-sized chain leaves ~1e4 ulps of margin.
EXACT = 1e-12
# The iterative solver's default tolerance (IK.options["tol"], test_ik_solve.TOL).
TOL = 1e-5


def limb(l1=0.3, l2=0.27, bend=0.6, hinge=True, stretch=0.0):
    """Rigify's arm layout: bone 0 along +Y from the origin, bone 1 connected at its tail, bent
    about X by `bend`; bone 0 free, bone 1 a hinge about X (lock_ik_y + lock_ik_z), or free."""
    rest = np.zeros((2, 4, 4))
    rest[0] = np.eye(4)
    rest[1] = np.eye(4)
    c, s = math.cos(bend), math.sin(bend)
    rest[1, :3, :3] = [[1, 0, 0], [0, c, -s], [0, s, c]]
    rest[1, 1, 3] = l1
    sk = _marey.Skeleton([-1, 0], np.ascontiguousarray(rest).ravel(), [l1, l2],
                         connected=[False, True])
    sk.set_joint(0, "spherical", stretch=stretch)
    sk.set_joint(1, "spherical", lock=(False, hinge, hinge), stretch=stretch)
    return sk, rest, [l1, l2]


def target(pos, pole=(0.0, 0.0, 0.0)):
    return np.concatenate([pos, [1.0, 0.0, 0.0, 0.0], pole]).astype(float)


def points(rest, lengths, pose):
    m = O.fk([-1, 0], rest, np.asarray(pose).reshape(2, 10), connected=[False, True])
    return m[0][:3, 3], m[1][:3, 3], O.tails(m, lengths)[1]


def reachable(rng, l1, l2):
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    d = abs(l1 - l2) + 0.05 * (l1 + l2) + rng.random() * 0.9 * (l1 + l2 - abs(l1 - l2))
    return d * u


def test_option_default_on_and_in_options():
    sk, _, _ = limb()
    ik = sk.ik([{"bone": 1, "chain": 2}])
    assert ik.options["analytic"] is True
    assert ik.analytic_goals == (0,)
    off = sk.ik([{"bone": 1, "chain": 2}], analytic=False)
    assert off.options["analytic"] is False
    assert off.analytic_goals == ()
    assert "analytic" in _marey.IK_OPTIONS


def test_analytic_goals_of_a_mixed_set():
    # bones: 0 root (fixed), arm 1-2, chain 3-4-5: the arm in closed form, the 3-bone chain not,
    # a rotation goal not, a goal whose chain shares the arm's bones not
    rest = np.tile(np.eye(4), (6, 1, 1))
    heads = [(0, 0, 0), (0, 1, 0), (0, 2, 0), (0, 1, 0), (0, 2, 0), (0, 3, 0)]
    for b, h in enumerate(heads):
        rest[b, :3, 3] = h
    sk = _marey.Skeleton([-1, 0, 1, 0, 3, 4], np.ascontiguousarray(rest).ravel(), [1.0] * 6,
                         connected=[False, True, True, True, True, True])
    for b in range(1, 6):
        sk.set_joint(b, "spherical")
    assert sk.ik([{"bone": 2, "chain": 2}, {"bone": 5, "chain": 3}]).analytic_goals == (0,)
    assert sk.ik([{"bone": 5, "chain": 3}, {"bone": 2, "chain": 2}]).analytic_goals == (1,)
    assert sk.ik([{"bone": 2, "chain": 2, "rotation": True}]).analytic_goals == ()
    assert sk.ik([{"bone": 2, "chain": 2}, {"bone": 2, "chain": 1}]).analytic_goals == ()
    assert sk.ik([{"bone": 5, "chain": 2}, {"bone": 2, "chain": 2}]).analytic_goals == (0, 1)


@pytest.mark.parametrize("hinge", [True, False])
def test_closed_form_reaches_with_zero_iterations(hinge):
    sk, rest, lengths = limb(hinge=hinge)
    rng = np.random.default_rng(7)
    ik = sk.ik([{"bone": 1, "chain": 2}])
    for _ in range(50):
        g = reachable(rng, *lengths)
        r = ik.solve(target(g))
        assert r.converged and r.iterations == 0
        o, e, t = points(rest, lengths, r.pose)
        assert np.linalg.norm(t - g) <= EXACT * sum(lengths)
        assert abs(np.linalg.norm(e - o) - lengths[0]) <= EXACT   # rigid bones
        assert r.position_error <= EXACT * sum(lengths)
        it = ik.solve(target(g), analytic=False)                  # the per-call override
        assert it.converged and it.iterations > 0


def test_rigify_pole_puts_the_elbow_in_the_pole_plane():
    """pole_angle -90 degrees on Rigify's layout (bend about X): Blender's pole pre-rotation puts
    the bend plane through the root, the target and the pole."""
    sk, rest, lengths = limb()
    rng = np.random.default_rng(11)
    ik = sk.ik([{"bone": 1, "chain": 2, "pole": True, "pole_angle": -math.pi / 2}])
    worst = 0.0
    for _ in range(50):
        g = reachable(rng, *lengths)
        p = rng.normal(size=3)
        r = ik.solve(target(g, p))
        assert r.converged and r.iterations == 0
        o, e, t = points(rest, lengths, r.pose)
        n = np.cross(g - o, p - o)
        n /= np.linalg.norm(n)
        worst = max(worst, abs(np.dot(e - o, n)) / sum(lengths))
    assert worst <= EXACT


def test_out_of_reach_straight_and_stretched():
    for stretch in (0.0, 0.5):
        sk, rest, lengths = limb(stretch=stretch)
        L = sum(lengths)
        g = np.array([0.2, 0.9, -0.3])
        g *= 1.5 * L / np.linalg.norm(g)
        r = sk.ik([{"bone": 1, "chain": 2}]).solve(target(g))
        o, e, t = points(rest, lengths, r.pose)
        if stretch:
            assert r.converged and np.linalg.norm(t - g) <= EXACT * L
            s = np.linalg.norm(e - o) / lengths[0]
            assert s == pytest.approx(1.5, abs=1e-12)
            assert np.linalg.norm(t - e) / lengths[1] == pytest.approx(s, abs=1e-12)
            assert r.pose[7] == pytest.approx(s, abs=1e-12)          # scale of bone 0
        else:
            assert not r.converged
            u = g / np.linalg.norm(g)
            assert np.linalg.norm(t - o - L * u) <= EXACT * L         # straight at the target


def test_solve_frames_starts_each_frame_from_its_base():
    sk, rest, lengths = limb()
    rng = np.random.default_rng(3)
    ik = sk.ik([{"bone": 1, "chain": 2, "pole": True, "pole_angle": -math.pi / 2}])
    N = 6
    targets = np.concatenate([target(reachable(rng, *lengths), rng.normal(size=3)) for _ in range(N)])
    base = np.tile(O.identity_pose(2).ravel(), N)
    for k in range(N):   # each frame's own start: the hinge animated differently
        base[k * 20 + 13:k * 20 + 17] = O.axis_angle_quat([1, 0, 0], rng.uniform(-0.5, 0.5))
    out_pose = np.zeros(N * 20)
    res = ik.solve_frames(targets, base, out_pose=out_pose)
    assert res.converged and res.mean_iterations == 0.0
    for k in range(N):
        single = ik.solve(targets[10 * k:10 * k + 10], base[20 * k:20 * k + 20])
        a = points(rest, lengths, out_pose[20 * k:20 * k + 20])
        b = points(rest, lengths, single.pose)
        assert max(np.linalg.norm(x - y) for x, y in zip(a, b)) <= EXACT


class BadBool:
    def __bool__(self):
        raise RuntimeError("no truth value")


def test_bad_input():
    sk, _, _ = limb()
    with pytest.raises(RuntimeError, match="no truth value"):
        sk.ik([{"bone": 1, "chain": 2}], analytic=BadBool())
    with pytest.raises(TypeError, match="analitic"):
        sk.ik([{"bone": 1, "chain": 2}], analitic=True)
    ik = sk.ik([{"bone": 1, "chain": 2}])
    with pytest.raises(RuntimeError, match="no truth value"):
        ik.solve(target([0.1, 0.3, 0.1]), analytic=BadBool())
    bad = target([math.nan, 0.3, 0.1])
    with pytest.raises(ValueError):
        ik.solve(bad)
    with pytest.raises(ValueError):
        ik.solve_frames(bad, O.identity_pose(2).ravel())
    pose = O.identity_pose(2).ravel()
    pose[3] = 2.0   # not a unit quaternion
    with pytest.raises(ValueError):
        ik.solve(target([0.1, 0.3, 0.1]), pose)
