# SPDX-License-Identifier: GPL-3.0-or-later
"""IK.solve() and IK.solve_frames(): reachability, limits, hard cases, batches.

References: reachable targets are FK of a random pose (computed by the numpy oracle, not by the
solver); limits are checked from the solved quaternions with scipy's rotation vectors and a
numpy swing-twist split; a batch is compared with the loop of single solves it must equal.
"""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation

import _marey
import skeleton_oracle as O

# The solver's convergence tolerance: the C default tol of IK.solve()/IK.solve_frames() (IK.options,
# addon/_marey.pyi (position error, scene units), passed explicitly where the tests depend on it.
# A converged solve is within it by definition, so the tests check converged <=> error <= TOL
# with the error measured by the numpy oracle. 1e-5 of a unit-length bone is far below what an
# animator sees and well above the float64 rounding of the FK chain (~1e-15 per bone).
TOL = 1e-5
# Success rates each method must reach on random reachable position goals from the rest pose
# (measured on chains of 2-30 bones and random trees: pinv/dls/sdls/ccd reach ~100 %, the
# transpose method ~80 % in 100 iterations because its steps shrink near the goal; the rates are
# set below those measurements so a regression of a few percent still passes, a broken method
# (0 %) does not).
RATE = {"pinv": 0.9, "dls": 0.9, "sdls": 0.9, "ccd": 0.9, "transpose": 0.6}
MAX_ITER = {"pinv": 100, "dls": 100, "sdls": 100, "ccd": 100, "transpose": 300}
# Limits are enforced by projection: a solved value may sit on the bound up to rounding of the
# quaternion round trip (log/atan2 of values near 1: ~1e-15 relative); 1e-9 rad is a loose
# bound on that and far below any violation that matters (Blender stores floats: 1e-7).
LIMIT_EPS = 1e-9


def target_row(pos, quat=(1.0, 0.0, 0.0, 0.0), pole=(0.0, 0.0, 0.0)):
    return np.concatenate([pos, quat, pole]).astype(float)


def random_rotations_pose(rng, n, max_angle=1.0):
    p = O.identity_pose(n)
    for b in range(n):
        v = rng.normal(size=3)
        p[b, 3:7] = O.rotvec_to_quat(v / np.linalg.norm(v) * max_angle * rng.random())
    return p


def spherical_skeleton(parents, rest, lengths):
    sk = _marey.Skeleton(parents, np.ascontiguousarray(rest).ravel(), list(lengths))
    for b in range(len(parents)):
        sk.set_joint(b, "spherical")
    return sk


def tip(parents, rest, lengths, pose, bone):
    return O.tails(O.fk(parents, rest, pose), lengths)[bone]


def leaves(parents):
    return [b for b in range(len(parents)) if b not in parents]


# --- reachable goals ----------------------------------------------------------------------

@pytest.mark.parametrize("method", _marey.SOLVERS)
@pytest.mark.parametrize("n", [2, 3, 6, 12, 30])
def test_reachable_position_goal_is_reached_on_chains(method, n):
    rng = np.random.default_rng(n * 7 + len(method))
    parents, rest, lengths = O.random_tree(rng, n, chain=True)
    sk = spherical_skeleton(parents, rest, lengths)
    trials, ok = 12, 0
    for _ in range(trials):
        goal_pose = random_rotations_pose(rng, n)
        t = target_row(tip(parents, rest, lengths, goal_pose, n - 1))
        r = sk.ik([{"bone": n - 1}]).solve(t, method=method, max_iter=MAX_ITER[method], tol=TOL)
        # The reported error is the real one: recompute it from the returned pose with the oracle.
        err = np.linalg.norm(tip(parents, rest, lengths, np.asarray(r.pose).reshape(n, 10),
                                 n - 1) - t[:3])
        assert err == pytest.approx(r.position_error, abs=1e-9)
        assert r.converged == (err <= TOL)
        ok += r.converged
    assert ok / trials >= RATE[method], f"{method}: {ok}/{trials}"


# Orientation goals from the rest pose, 200 iterations: pinv/dls/sdls reach ~all; CCD, which
# turns one DOF at a time towards point pairs, reached 6 of 10 when measured.
ORIENT_OK = {"pinv": 8, "dls": 8, "sdls": 8, "ccd": 5}


@pytest.mark.parametrize("method", ["pinv", "dls", "sdls", "ccd"])
def test_position_and_orientation_goal_is_reached(method):
    rng = np.random.default_rng(17)
    n = 7
    parents, rest, lengths = O.random_tree(rng, n, chain=True)
    sk = spherical_skeleton(parents, rest, lengths)
    ok = 0
    for _ in range(10):
        goal_pose = random_rotations_pose(rng, n, 0.8)
        m = O.fk(parents, rest, goal_pose)[n - 1]
        q = Rotation.from_matrix(m[:3, :3]).as_quat()  # scipy: x y z w
        t = target_row(m[:3, 3] + m[:3, 1] * lengths[n - 1], (q[3], q[0], q[1], q[2]))
        r = sk.ik([{"bone": n - 1, "rotation": True}]).solve(t, method=method, max_iter=200)
        got = O.fk(parents, rest, np.asarray(r.pose).reshape(n, 10))[n - 1][:3, :3]
        angle = np.linalg.norm(Rotation.from_matrix(got @ m[:3, :3].T).as_rotvec())
        assert angle == pytest.approx(r.orientation_error, abs=1e-7)
        ok += r.converged and angle <= TOL
    assert ok >= ORIENT_OK[method], ok


def test_two_hands_sharing_a_spine_are_reached_together():
    # spine 0-1-2, left arm 3-4 and right arm 5-6 both children of bone 2.
    parents = [-1, 0, 1, 2, 3, 2, 5]
    rng = np.random.default_rng(23)
    _, rest, lengths = O.random_tree(rng, 7)
    sk = spherical_skeleton(parents, rest, lengths)
    for method in ("pinv", "dls", "sdls"):
        ok = 0
        for _ in range(8):
            goal_pose = random_rotations_pose(rng, 7, 0.7)
            t = np.concatenate([target_row(tip(parents, rest, lengths, goal_pose, 4)),
                                target_row(tip(parents, rest, lengths, goal_pose, 6))])
            r = sk.ik([{"bone": 4}, {"bone": 6}]).solve(t, method=method, max_iter=200)
            tails = O.tails(O.fk(parents, rest, np.asarray(r.pose).reshape(7, 10)), lengths)
            errs = [np.linalg.norm(tails[4] - t[0:3]), np.linalg.norm(tails[6] - t[10:13])]
            assert [e for e, _ in r.goal_errors] == pytest.approx(errs, abs=1e-9)
            ok += r.converged and max(errs) <= TOL
        assert ok >= 7, (method, ok)


def test_chain_count_limits_which_bones_move():
    n = 6
    parents, rest, lengths = O.chain(n)
    sk = spherical_skeleton(parents, rest, lengths)
    goal_pose = O.identity_pose(n)
    for b in (3, 4, 5):
        goal_pose[b, 3:7] = O.rotvec_to_quat([0.4, 0.0, 0.3])
    t = target_row(tip(parents, rest, lengths, goal_pose, n - 1))
    r = sk.ik([{"bone": n - 1, "chain": 3}]).solve(t, max_iter=200)
    pose = np.asarray(r.pose).reshape(n, 10)
    assert np.array_equal(pose[:3], O.identity_pose(n)[:3])   # bones above the chain stay
    assert r.converged


def test_influence_zero_keeps_the_starting_pose():
    n = 4
    parents, rest, lengths = O.chain(n)
    sk = spherical_skeleton(parents, rest, lengths)
    start = random_rotations_pose(np.random.default_rng(2), n)
    r = sk.ik([{"bone": n - 1, "influence": 0.0}]).solve(target_row([5.0, 5.0, 5.0]), start.ravel())
    np.testing.assert_allclose(np.asarray(r.pose), start.ravel(), atol=1e-12)
    assert r.position_error <= 1e-12


# --- limits -------------------------------------------------------------------------------

def twist_about(q, axis):
    """2 atan2(q_v . a, w) with w >= 0: the twist angle of q about the unit axis a."""
    q = np.asarray(q) * (1 if q[0] >= 0 else -1)
    return 2 * math.atan2(float(np.dot(q[1:], axis)), float(q[0]))


@pytest.mark.parametrize("method", _marey.SOLVERS)
def test_revolute_limits_are_never_violated(method):
    rng = np.random.default_rng(31 + len(method))
    n = 6
    parents, rest, lengths = O.chain(n)
    sk = _marey.Skeleton(parents, rest.ravel(), lengths)
    lims = []
    for b in range(n):
        lo = -rng.uniform(0.05, 0.6)
        hi = rng.uniform(0.05, 0.6)
        lims.append((lo, hi))
        sk.set_joint(b, "revolute", axis=(1.0, 0.0, 0.0) if b % 2 else (0.0, 0.0, 1.0),
                     limits=(lo, hi))
    for _ in range(10):
        t = target_row(rng.uniform(-3, 3, size=3) + [0, 3, 0])   # mostly outside the limits
        r = sk.ik([{"bone": n - 1}]).solve(t, method=method, max_iter=MAX_ITER[method])
        pose = np.asarray(r.pose).reshape(n, 10)
        for b in range(n):
            axis = (1.0, 0.0, 0.0) if b % 2 else (0.0, 0.0, 1.0)
            a = twist_about(pose[b, 3:7], axis)
            assert lims[b][0] - LIMIT_EPS <= a <= lims[b][1] + LIMIT_EPS, (b, a, lims[b])
            # a revolute joint turns about its axis only
            assert abs(twist_about(pose[b, 3:7], axis)) == pytest.approx(
                2 * math.acos(min(1.0, abs(pose[b, 3]))), abs=1e-9)


@pytest.mark.parametrize("method", _marey.SOLVERS)
def test_spherical_box_limits_are_never_violated(method):
    rng = np.random.default_rng(41 + len(method))
    n = 5
    parents, rest, lengths = O.chain(n)
    sk = _marey.Skeleton(parents, rest.ravel(), lengths)
    lims = []
    for b in range(n):
        lim = [(-rng.uniform(0.1, 0.8), rng.uniform(0.1, 0.8)) for _ in range(3)]
        lims.append(lim)
        sk.set_joint(b, "spherical", limits=lim, limit_model="box")
    for _ in range(8):
        t = target_row(rng.uniform(-3, 3, size=3) + [0, 2, 0])
        r = sk.ik([{"bone": n - 1}]).solve(t, method=method, max_iter=MAX_ITER[method])
        pose = np.asarray(r.pose).reshape(n, 10)
        for b in range(n):
            w, x, y, z = pose[b, 3:7]
            v = Rotation.from_quat([x, y, z, w]).as_rotvec()   # the box is on log(q) (ik.c)
            for k in range(3):
                assert lims[b][k][0] - LIMIT_EPS <= v[k] <= lims[b][k][1] + LIMIT_EPS, (b, k, v)


def swing_twist_y(q):
    """q = swing * twist with twist about local Y (Blender's split): (swing x, swing z, twist)."""
    q = np.asarray(q) * (1 if q[0] >= 0 else -1)
    w, x, y, z = q
    tw = np.array([w, 0.0, y, 0.0]) / math.hypot(w, y)
    sw = O.quat_mul(q, tw * [1, -1, -1, -1])
    sw = sw * (1 if sw[0] >= 0 else -1)
    return sw[1], sw[3], 2 * math.atan2(y, w)


@pytest.mark.parametrize("method", ["pinv", "dls", "sdls", "ccd"])
def test_blender_limit_model_keeps_swing_in_ellipse_and_twist_in_range(method):
    rng = np.random.default_rng(51 + len(method))
    n = 5
    parents, rest, lengths = O.chain(n)
    sk = _marey.Skeleton(parents, rest.ravel(), lengths)
    lims = []
    for b in range(n):
        x = (-rng.uniform(0.2, 1.0), rng.uniform(0.2, 1.0))
        y = (-rng.uniform(0.1, 0.5), rng.uniform(0.1, 0.5))
        z = (-rng.uniform(0.2, 1.0), rng.uniform(0.2, 1.0))
        lims.append((x, y, z))
        sk.set_joint(b, "spherical", limits=(x, y, z), limit_model="blender")
    for _ in range(8):
        t = target_row(rng.uniform(-3, 3, size=3) + [0, 2, 0])
        r = sk.ik([{"bone": n - 1}]).solve(t, method=method, max_iter=MAX_ITER[method])
        pose = np.asarray(r.pose).reshape(n, 10)
        for b in range(n):
            sx, sz, tw = swing_twist_y(pose[b, 3:7])
            (xlo, xhi), (ylo, yhi), (zlo, zhi) = lims[b]
            assert ylo - LIMIT_EPS <= tw <= yhi + LIMIT_EPS
            # Ellipse in (sin(x/2), sin(z/2)) with the semi-axis of the side the swing is on.
            ax = math.sin((xhi if sx >= 0 else -xlo) / 2)
            az = math.sin((zhi if sz >= 0 else -zlo) / 2)
            assert (sx / ax) ** 2 + (sz / az) ** 2 <= 1 + 1e-9, (b, sx, sz, ax, az)


# Blender's own IK with limits, recorded (Blender 3.4.1, legacy solver, 2 connected bones
# (0,0,0)->(0,0,1)->(0,0,2), the lower one with use_ik_limit_x/y/z, ik_min/max_x -0.3/0.6,
# _y -0.2/0.3, _z -0.5/0.4, an IK constraint with chain_count 1 on it, 12 random targets outside
# its reach, float32 data rounded to 7 digits): the lower bone's local rotation as Blender's IK
# left it (pose_bone.matrix relative to its rest placement). Eleven were clamped onto the limits;
# for the twelfth (BLENDER_FREE_Q) the target's direction was within them, so Blender left it
# inside.
BLENDER_LIMITED_REST = [
    1.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0,
    1.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
BLENDER_LIMITS = ((-0.3, 0.6), (-0.2, 0.3), (-0.5, 0.4))
BLENDER_LIMITED_Q = [
    (0.9643205, 0.236356, 0.0, 0.1192556), (0.9801741, -0.0165699, 0.0, 0.1974443),
    (0.9800711, -0.0033414, 0.0, 0.1986197), (0.9565887, 0.2880346, 0.0, 0.0444324),
    (0.9885172, -0.1472334, 0.0, 0.034001), (0.9824469, -0.0780195, 0.0, 0.1694437),
    (0.9846449, -0.1082651, 0.0, 0.1369417),
    (0.9716592, 0.1730331, 0.0, 0.1610528), (0.9632763, 0.1908051, 0.0, -0.1889242),
    (0.9638897, 0.1801499, 0.0, -0.1961189), (0.9723594, 0.1657004, 0.0, 0.164501)]
BLENDER_FREE_Q = [(0.985267, 0.1370645, 0.0, -0.1022854)]


@pytest.mark.parametrize("push,qs", [(1.0, BLENDER_LIMITED_Q + BLENDER_FREE_Q),
                                     (1.02, BLENDER_LIMITED_Q)], ids=["as-is", "pushed-out"])
def test_blender_limit_model_has_blenders_boundary(push, qs):
    """Blender's clamped results lie exactly on marey's limit boundary: started from one (push 1)
    marey keeps it (it is within the limits: no clamp, no iteration); started 2 % further out
    along the swing (push 1.02), marey's projection brings it back onto Blender's point (the
    ellipse is the same, and the projection radial in (sin(x/2), sin(z/2)) as Blender's). A
    larger or smaller ellipse, or limits on the angles instead of sin(angle / 2), fails one of
    the two."""
    sk = _marey.Skeleton([-1, 0], np.array(BLENDER_LIMITED_REST), [1.0, 1.0],
                         connected=[False, True])
    sk.set_joint(1, "spherical", limits=BLENDER_LIMITS, limit_model="blender")
    worst = 0.0
    for q in qs:
        q = np.array(q) / np.linalg.norm(q)
        start = O.identity_pose(2)
        sx, sz = q[1] * push, q[3] * push
        start[1, 3:7] = (math.sqrt(1.0 - sx * sx - sz * sz), sx, 0.0, sz)
        ref = O.identity_pose(2)
        ref[1, 3:7] = q
        tip = np.asarray(sk.tails(ref.ravel())).reshape(2, 3)[1]
        r = sk.ik([{"bone": 1, "chain": 1}]).solve(target_row(tip), start.ravel(), method="pinv")
        got = np.asarray(r.pose).reshape(2, 10)[1, 3:7]
        assert r.converged and r.iterations == 0, (q, r.iterations, r.position_error)
        worst = max(worst, 2.0 * math.acos(min(1.0, abs(float(np.dot(got, q))))))
    # Blender's float32 data, rounded to 7 digits: its point is on the boundary to ~1e-7
    assert worst <= 1e-6, worst


def test_locked_axes_do_not_move():
    n = 4
    parents, rest, lengths = O.chain(n)
    sk = _marey.Skeleton(parents, rest.ravel(), lengths)
    for b in range(n):
        sk.set_joint(b, "spherical", lock=(False, True, False))   # no twist about Y
    r = sk.ik([{"bone": n - 1}]).solve(target_row([1.5, 2.0, 1.0]), max_iter=200)
    pose = np.asarray(r.pose).reshape(n, 10)
    for b in range(n):
        w, x, y, z = pose[b, 3:7]
        # Y locked: every step is a rotation vector with no Y part; composed small rotations
        # can still twist a little (the steps do not commute), so check the rotation vector's
        # Y part stays much smaller than its swing.
        v = Rotation.from_quat([x, y, z, w]).as_rotvec()
        assert abs(v[1]) <= 0.25 * np.linalg.norm(v) + 1e-12


# --- hard cases ---------------------------------------------------------------------------

def solve_unreachable(method):
    n = 5
    parents, rest, lengths = O.chain(n)
    sk = spherical_skeleton(parents, rest, lengths)
    start = random_rotations_pose(np.random.default_rng(4), n, 0.5)
    target = np.array([30.0, 40.0, 0.0])           # 50 units away, reach 5
    return sk.ik([{"bone": n - 1}]).solve(target_row(target), start.ravel(), method=method,
                    max_iter=MAX_ITER[method])


@pytest.mark.parametrize("method", _marey.SOLVERS)
def test_unreachable_target_stays_finite_and_is_not_converged(method):
    r = solve_unreachable(method)
    assert np.all(np.isfinite(np.asarray(r.pose))) and not r.converged
    # No pose gets closer than |target| - reach (the chain pointing straight at it).
    assert r.position_error >= 50 - 5 - 1e-9


@pytest.mark.parametrize("method", _marey.SOLVERS)
def test_unreachable_target_gives_closest_reachable_pose(method):
    # The closest reachable point is at distance |target| - reach = 45; 0.05 is 1e-3 relative.
    r = solve_unreachable(method)
    assert r.position_error <= 45 + 0.05, r.position_error


@pytest.mark.parametrize("method", _marey.SOLVERS)
def test_straight_singular_chain_gives_no_nan_and_no_jump(method):
    # A straight arm with the target on its own line: every Jacobian column is perpendicular to
    # the line, so the first-order step towards the target is zero. No NaN, and no jump: the
    # error never ends above where it started (4 - y for a target at (0, y, 0)).
    n = 4
    parents, rest, lengths = O.chain(n)
    sk = spherical_skeleton(parents, rest, lengths)
    for y in (2.5, 4.0 + 1e-9, 10.0):
        r = sk.ik([{"bone": n - 1}]).solve(target_row([0.0, y, 0.0]), method=method,
                     max_iter=MAX_ITER[method])
        assert np.all(np.isfinite(np.asarray(r.pose)))
        assert r.position_error <= abs(4.0 - y) + 1e-9


@pytest.mark.parametrize("method", _marey.SOLVERS)
def test_random_restarts_escape_the_straight_singular_chain(method):
    n = 4
    parents, rest, lengths = O.chain(n)
    sk = spherical_skeleton(parents, rest, lengths)
    r = sk.ik([{"bone": n - 1}]).solve(target_row([0.0, 2.5, 0.0]), method=method,
                 max_iter=MAX_ITER[method], restarts=4, seed=1)
    assert r.converged and r.attempts >= 1


def test_stretch_reaches_beyond_the_rest_length():
    n = 3
    parents, rest, lengths = O.chain(n)
    sk = _marey.Skeleton(parents, rest.ravel(), lengths)
    for b in range(n):
        sk.set_joint(b, "spherical", stretch=1.0)
    target = target_row([0.0, 4.5, 0.0])                   # reach 3 without stretch
    r = sk.ik([{"bone": n - 1, "stretch": True}]).solve(target, max_iter=200)
    assert r.converged, r
    no = sk.ik([{"bone": n - 1, "stretch": False}]).solve(target, max_iter=200)
    assert not no.converged and no.position_error >= 1.5 - 1e-9


@pytest.mark.parametrize("method", ["pinv", "dls", "sdls"])
@pytest.mark.parametrize("n", [2, 3])
def test_rigify_stiff_stretch_reaches_out_of_reach_targets_in_the_default_iterations(method, n):
    """Issue #9 cause 2: Rigify's ik_stretch 0.1 on every chain bone (a stretch DOF of stiffness
    1 - 0.1^2 = 0.99) reached 12 of 20 out-of-reach Rigify frames in 100 iterations. Targets 5-40 %
    beyond the rigid reach in random directions, from a bent start, the default options (100
    iterations, no restarts, the iterative path): every one reached, judged by the numpy FK."""
    rng = np.random.default_rng(9 + n)
    parents, rest, lengths = O.chain(n)
    sk = _marey.Skeleton(parents, rest.ravel(), lengths)
    for b in range(n):
        sk.set_joint(b, "spherical", stretch=0.1)
    ik = sk.ik([{"bone": n - 1, "stretch": True}])
    for _ in range(20):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        target = target_row(d * n * rng.uniform(1.05, 1.4))
        start = O.identity_pose(n)
        for b in range(1, n):  # a bend: the straight rest chain is the singular pose
            start[b, 3:7] = O.rotvec_to_quat(np.array([rng.uniform(0.2, 0.8), 0.0, 0.0]))
        r = ik.solve(target, start.ravel(), method=method, restarts=0, analytic=False)
        pose = np.asarray(r.pose).reshape(n, 10)
        err = np.linalg.norm(tip(parents, rest, lengths, pose, n - 1) - target[:3])
        assert r.converged and err <= TOL * (1 + 1e-4), (r, err)


def test_restarts_are_deterministic_for_a_seed():
    n = 6
    parents, rest, lengths = O.chain(n)
    sk = spherical_skeleton(parents, rest, lengths)
    t = target_row([1.0, 1.0, 1.0])
    a = sk.ik([{"bone": n - 1}]).solve(t, method="transpose", max_iter=5, restarts=3, seed=9)
    b = sk.ik([{"bone": n - 1}]).solve(t, method="transpose", max_iter=5, restarts=3, seed=9)
    assert list(a.pose) == list(b.pose) and a.attempts == b.attempts


# --- batches ------------------------------------------------------------------------------

def moving_targets(parents, rest, lengths, bone, frames, rng):
    """A smooth path of reachable targets: FK of a pose interpolated over time."""
    n = len(parents)
    a, b = random_rotations_pose(rng, n, 0.8), random_rotations_pose(rng, n, 0.8)
    out = []
    for k in range(frames):
        s = k / max(1, frames - 1)
        p = O.identity_pose(n)
        for j in range(n):
            q = (1 - s) * a[j, 3:7] + s * b[j, 3:7]
            p[j, 3:7] = q / np.linalg.norm(q)
        out.append(target_row(tip(parents, rest, lengths, p, bone)))
    return np.concatenate(out)


@pytest.mark.parametrize("method", _marey.SOLVERS)
@pytest.mark.parametrize("prefer", ["previous", "none", "rest"])
def test_batch_equals_loop_of_single_solves_bit_for_bit(method, prefer):
    rng = np.random.default_rng(61 + len(method))
    n, frames = 6, 12
    parents, rest, lengths = O.random_tree(rng, n, chain=True)
    sk = spherical_skeleton(parents, rest, lengths)
    targets = moving_targets(parents, rest, lengths, n - 1, frames, rng)
    base = random_rotations_pose(rng, n, 0.3).ravel()
    goals = [{"bone": n - 1}]
    out = np.zeros(frames * n * 4)
    out_pose = np.zeros(frames * n * 10)
    S = _marey.STATS_STRIDE
    stats = np.zeros(frames * S)
    ik = sk.ik(goals, method=method, prefer=prefer, max_iter=50)
    summary = ik.solve_frames(targets, base, out, out_pose=out_pose, stats=stats)
    pose = base.copy()
    conv = 0
    for k in range(frames):
        r = ik.solve(targets[10 * k:10 * k + 10], pose)
        pose = np.asarray(r.pose)
        got = out_pose[k * n * 10:(k + 1) * n * 10].reshape(n, 10)
        # The batch makes quaternions sign-continuous in time (q and -q are the same rotation):
        # compare up to that sign, every number bit for bit.
        want = pose.reshape(n, 10).copy()
        flip = np.sum(got[:, 3:7] * want[:, 3:7], axis=1) < 0
        want[flip, 3:7] *= -1
        assert np.array_equal(got, want), f"frame {k}"
        s = stats[S * k:S * k + S]
        assert (bool(s[0]), int(s[1])) == (r.converged, r.iterations)
        assert s[2] == r.position_error and s[3] == r.orientation_error
        assert S == 5 and s[4] > 0.0  # the frame's solve time in seconds
        conv += r.converged
    assert summary.frames == frames and summary.converged_frames == conv
    assert summary.converged == (conv == frames)
    assert summary.stats is stats and summary.out is out and summary.out_pose is out_pose
    assert summary.max_position_error == pytest.approx(stats.reshape(-1, S)[:, 2].max())
    # The per-frame columns are the columns of stats.
    cols = stats.reshape(-1, S)
    for c, name in enumerate(["frame_converged", "iterations", "position_errors",
                              "orientation_errors"]):
        assert np.array_equal(np.asarray(getattr(summary, name)), cols[:, c]), name
    # out holds the quaternions of out_pose up to sign, sign-continuous in time.
    q = out.reshape(frames, n, 4)
    qp = out_pose.reshape(frames, n, 10)[:, :, 3:7]
    assert np.allclose(np.abs(np.sum(q * qp, axis=2)), 1.0, atol=1e-12)
    assert np.all(np.sum(q[1:] * q[:-1], axis=2) >= 0)


def test_batch_with_a_base_pose_per_frame_keeps_bones_outside_the_chain():
    rng = np.random.default_rng(71)
    parents = [-1, 0, 1, 2, 1]          # bone 4 is not in bone 3's chain
    _, rest, lengths = O.random_tree(rng, 5)
    sk = spherical_skeleton(parents, rest, lengths)
    frames = 6
    targets = moving_targets(parents, rest, lengths, 3, frames, rng)
    bases = np.stack([random_rotations_pose(rng, 5, 0.5) for _ in range(frames)])
    out_pose = np.zeros(frames * 5 * 10)
    sk.ik([{"bone": 3}]).solve_frames(targets, bases.ravel(), out_pose=out_pose, prefer="previous")
    got = out_pose.reshape(frames, 5, 10)
    assert np.array_equal(got[:, 4], bases[:, 4])


def test_warm_start_converges_in_fewer_iterations_than_cold():
    rng = np.random.default_rng(81)
    n, frames = 12, 40
    parents, rest, lengths = O.chain(n)
    sk = spherical_skeleton(parents, rest, lengths)
    targets = moving_targets(parents, rest, lengths, n - 1, frames, rng)
    ik = sk.ik([{"bone": n - 1}])
    warm = ik.solve_frames(targets, sk.rest_pose(), prefer="previous")
    cold = [ik.solve(targets[10 * k:10 * k + 10]).iterations for k in range(frames)]
    assert warm.converged and warm.converged_frames == frames
    assert warm.mean_iterations < np.mean(cold)


def test_previous_preference_gives_no_flips_between_frames():
    # Temporal coherence: consecutive frames of a smooth target path stay close in joint space.
    rng = np.random.default_rng(91)
    n, frames = 8, 60
    parents, rest, lengths = O.chain(n)
    sk = spherical_skeleton(parents, rest, lengths)
    targets = moving_targets(parents, rest, lengths, n - 1, frames, rng)
    out = np.zeros(frames * n * 4)
    s = sk.ik([{"bone": n - 1}]).solve_frames(targets, sk.rest_pose(), out, prefer="previous")
    assert s.converged_frames == frames
    q = out.reshape(frames, n, 4)
    step = np.arccos(np.clip(np.sum(q[1:] * q[:-1], axis=2), -1, 1)) * 2
    target_step = np.linalg.norm(np.diff(targets.reshape(frames, 10)[:, :3], axis=0), axis=1)
    # No bone turns by more than a few times the angle the target's motion needs per frame.
    assert step.max() <= 10 * target_step.max() / 1.0 + 1e-6, (step.max(), target_step.max())


# --- hypothesis: random trees -------------------------------------------------------------

def random_joint_tree(rng, n):
    """Random tree with random joint kinds; returns the skeleton, its arrays, the kinds and the
    revolute axes."""
    parents, rest, lengths = O.random_tree(rng, n)
    sk = _marey.Skeleton(parents, rest.ravel(), list(lengths))
    kinds, axes = [], {}
    for b in range(n):
        kind = ("spherical", "spherical", "revolute", "fixed")[int(rng.integers(0, 4))]
        if kind == "revolute":
            axis = rng.normal(size=3)
            axes[b] = axis / np.linalg.norm(axis)
            sk.set_joint(b, "revolute", axis=tuple(axes[b]))
        elif kind == "spherical":
            sk.set_joint(b, "spherical")
        kinds.append(kind)
    return sk, parents, rest, lengths, kinds, axes


def movable_leaf(parents, kinds):
    for b in sorted(leaves(parents), reverse=True):
        x = b
        while x >= 0:
            if kinds[x] != "fixed":
                return b
            x = parents[x]
    return None


@settings(max_examples=25)
@given(st.integers(2, 14), st.integers(0, 2**32 - 1), st.sampled_from(_marey.SOLVERS))
def test_random_trees_reach_fk_targets_or_report_honestly(n, seed, method):
    rng = np.random.default_rng(seed)
    sk, parents, rest, lengths, kinds, axes = random_joint_tree(rng, n)
    bone = movable_leaf(parents, kinds)
    if bone is None:
        return
    # A goal pose the joints can produce: steps along their own DOFs from the rest pose.
    goal_pose = O.identity_pose(n)
    for dof in sk.dofs():
        goal_pose = O.perturb(goal_pose, dof, rng.normal() * 0.4, joint_axis=axes.get(dof[0]))
    t = target_row(tip(parents, rest, lengths, goal_pose, bone))
    r = sk.ik([{"bone": bone}]).solve(t, method=method, max_iter=MAX_ITER[method])
    pose = np.asarray(r.pose).reshape(n, 10)
    assert np.all(np.isfinite(pose))
    err = np.linalg.norm(tip(parents, rest, lengths, pose, bone) - t[:3])
    assert err == pytest.approx(r.position_error, abs=1e-9)
    assert r.converged == (err <= TOL)
    for b in range(n):
        if kinds[b] == "fixed":           # bones without DOFs never move
            assert np.array_equal(pose[b], O.identity_pose(n)[b])
        elif kinds[b] == "revolute":      # a revolute joint only turns about its axis
            q = pose[b, 3:7] * np.sign(pose[b, 3] or 1.0)
            assert np.linalg.norm(np.cross(q[1:], axes[b])) <= 1e-9


def test_reach_rate_on_random_trees_meets_each_method_rate():
    rng = np.random.default_rng(2024)
    cases = []
    for _ in range(20):
        n = int(rng.integers(3, 12))
        parents, rest, lengths = O.random_tree(rng, n)
        sk = spherical_skeleton(parents, rest, lengths)
        bone = max(leaves(parents))
        t = target_row(tip(parents, rest, lengths, random_rotations_pose(rng, n), bone))
        cases.append((sk, bone, t))
    for method in _marey.SOLVERS:
        ok = sum(sk.ik([{"bone": bone}]).solve(t, method=method,
                          max_iter=MAX_ITER[method]).converged for sk, bone, t in cases)
        assert ok / len(cases) >= RATE[method], (method, ok)


# --- influence, preference, poles -----------------------------------------------------------

def test_half_influence_reaches_the_midpoint_between_start_and_target():
    n = 5
    parents, rest, lengths = O.chain(n)
    sk = spherical_skeleton(parents, rest, lengths)
    start = random_rotations_pose(np.random.default_rng(5), n, 0.4)
    p0 = tip(parents, rest, lengths, start, n - 1)
    target = np.array([1.0, 3.0, 1.5])
    r = sk.ik([{"bone": n - 1, "influence": 0.5}]).solve(target_row(target), start.ravel())
    got = tip(parents, rest, lengths, np.asarray(r.pose).reshape(n, 10), n - 1)
    assert r.converged
    np.testing.assert_allclose(got, 0.5 * (p0 + target), atol=TOL)


def joint_distance(pose, ref):
    """Sum over bones of the rotation angle between the two poses' basis quaternions."""
    d = np.abs(np.sum(pose[:, 3:7] * ref[:, 3:7], axis=1))
    return float(np.sum(2 * np.arccos(np.clip(d, -1, 1))))


@pytest.mark.parametrize("method", ["pinv", "dls", "sdls"])
def test_preferring_a_pose_pulls_towards_it_without_losing_the_goal(method):
    # A redundant chain (8 spherical joints for a 3-D goal): the null space is large, so pulling
    # towards a preferred pose must end nearer to it than no preference does, same goal reached.
    rng = np.random.default_rng(101)
    n = 8
    parents, rest, lengths = O.chain(n)
    sk = spherical_skeleton(parents, rest, lengths)
    closer = 0
    for _ in range(6):
        prefer = random_rotations_pose(rng, n, 0.6)
        start = random_rotations_pose(rng, n, 0.6)
        t = target_row(tip(parents, rest, lengths, random_rotations_pose(rng, n, 0.6), n - 1))
        free = sk.ik([{"bone": n - 1}]).solve(t, start.ravel(), method=method, max_iter=300)
        pulled = sk.ik([{"bone": n - 1}]).solve(t, start.ravel(), method=method, max_iter=300,
                          prefer=prefer.ravel(), prefer_weight=0.5)
        assert free.converged and pulled.converged
        closer += (joint_distance(np.asarray(pulled.pose).reshape(n, 10), prefer)
                   < joint_distance(np.asarray(free.pose).reshape(n, 10), prefer))
    assert closer >= 5, closer


def check_pole(start):
    # A two-bone leg: root at the origin along +Y, target inside the reach, poles around it.
    parents, rest, lengths = O.chain(2)
    sk = spherical_skeleton(parents, rest, lengths)
    for pole in ([0.0, 1.0, 3.0], [3.0, 1.0, 0.0], [-2.0, 0.5, -2.0]):
        g = np.array([0.3, 1.5, 0.2])
        t = target_row(g, pole=pole)
        r = sk.ik([{"bone": 1, "pole": True}]).solve(t, start.ravel(), max_iter=200)
        assert r.converged, (pole, r)
        m = O.fk(parents, rest, np.asarray(r.pose).reshape(2, 10))
        x = m[0][:3, 0]
        d = g / np.linalg.norm(g)
        p = np.asarray(pole) - d * np.dot(pole, d)       # the pole's direction across the line
        p /= np.linalg.norm(p)
        x_perp = x - d * np.dot(x, d)
        x_perp /= np.linalg.norm(x_perp)
        # Within 0.05 rad: the solve after the pole turn may move the root a little about the
        # root->target line (that rotation is in the null space of a position goal).
        assert np.dot(x_perp, p) >= math.cos(0.05), (pole, np.dot(x_perp, p))


def test_pole_turns_the_chain_root_x_axis_towards_the_pole():
    bent = O.identity_pose(2)
    bent[1, 3:7] = O.rotvec_to_quat([0.3, 0.0, 0.0])     # a knee bent about X
    check_pole(bent)


def test_pole_on_a_straight_chain_still_reaches_the_target():
    # The pole turn points a straight chain at the target, a singular pose (no first-order step
    # along the line): the solve must still bend it and reach.
    check_pole(O.identity_pose(2))


@settings(max_examples=25)
@given(st.integers(2, 12), st.integers(0, 2**32 - 1), st.sampled_from(_marey.SOLVERS),
       st.floats(0.5, 20.0))
def test_random_limited_trees_respect_limits_and_stay_finite_for_any_target(n, seed, method,
                                                                          dist):
    # Random trees, random limited joints, a target in a random direction at `dist` from the
    # root (often unreachable): the pose stays finite, inside every limit, and the reported
    # error is the real one.
    rng = np.random.default_rng(seed)
    parents, rest, lengths = O.random_tree(rng, n)
    sk = _marey.Skeleton(parents, rest.ravel(), list(lengths))
    joints = {}
    for b in range(n):
        if rng.random() < 0.5:
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            lim = (-rng.uniform(0.0, 1.5), rng.uniform(0.0, 1.5))
            sk.set_joint(b, "revolute", axis=tuple(axis), limits=lim)
            joints[b] = ("revolute", axis, lim)
        else:
            lim = [(-rng.uniform(0.0, 1.0), rng.uniform(0.0, 1.0)) for _ in range(3)]
            sk.set_joint(b, "spherical", limits=lim, limit_model="box")
            joints[b] = ("box", None, lim)
    bone = max(leaves(parents))
    d = rng.normal(size=3)
    t = target_row(rest[0][:3, 3] + d / np.linalg.norm(d) * dist)
    r = sk.ik([{"bone": bone}]).solve(t, method=method, max_iter=MAX_ITER[method])
    pose = np.asarray(r.pose).reshape(n, 10)
    assert np.all(np.isfinite(pose))
    err = np.linalg.norm(tip(parents, rest, lengths, pose, bone) - t[:3])
    assert err == pytest.approx(r.position_error, abs=1e-9)
    for b, (kind, axis, lim) in joints.items():
        w, x, y, z = pose[b, 3:7]
        if kind == "revolute":
            a = twist_about(pose[b, 3:7], axis)
            assert lim[0] - LIMIT_EPS <= a <= lim[1] + LIMIT_EPS, (b, a, lim)
        else:
            v = Rotation.from_quat([x, y, z, w]).as_rotvec()
            for k in range(3):
                assert lim[k][0] - LIMIT_EPS <= v[k] <= lim[k][1] + LIMIT_EPS, (b, k, v, lim)


# --- the binding's workspace cache --------------------------------------------------------------

def test_cached_workspaces_give_the_results_of_fresh_skeletons():
    # Cycling through more goal sets than the cache holds (4) evicts and rebuilds workspaces;
    # every solve must equal the same solve on a brand-new Skeleton, bit for bit.
    rng = np.random.default_rng(111)
    n = 7
    parents, rest, lengths = O.random_tree(rng, n, chain=True)
    sk = spherical_skeleton(parents, rest, lengths)
    goal_sets = [[{"bone": n - 1, "chain": c}] for c in range(0, 6)]
    t = target_row(tip(parents, rest, lengths, random_rotations_pose(rng, n), n - 1))
    for rnd in range(2):
        for goals in goal_sets:
            got = sk.ik(goals).solve(t)
            fresh = spherical_skeleton(parents, rest, lengths).ik(goals).solve(t)
            assert list(got.pose) == list(fresh.pose), (rnd, goals)
            assert got.iterations == fresh.iterations


def test_set_joint_invalidates_cached_workspaces():
    n = 4
    parents, rest, lengths = O.chain(n)
    sk = spherical_skeleton(parents, rest, lengths)
    goals = [{"bone": n - 1}]
    t = target_row([1.0, 2.5, 0.5])
    first = np.asarray(sk.ik(goals).solve(t).pose).reshape(n, 10)
    assert not np.array_equal(first[1], O.identity_pose(n)[1])
    sk.set_joint(1, "fixed")
    second = np.asarray(sk.ik(goals).solve(t).pose).reshape(n, 10)
    assert np.array_equal(second[1], O.identity_pose(n)[1])     # a fixed bone never moves
    sk.set_joint(0, "fixed")
    sk.set_joint(2, "fixed")
    sk.set_joint(3, "fixed")
    with pytest.raises(ValueError, match="goal 0"):
        sk.ik(goals).solve(t)                                        # no free DOF left


@pytest.mark.parametrize("method", _marey.SOLVERS)
def test_batch_of_two_goals_with_orientation_equals_loop_of_single_solves(method):
    # Two hands on one spine, the first with an orientation target: the stacked 9-row problem
    # through solve_frames must give exactly the loop of solve() calls (up to quaternion sign).
    parents = [-1, 0, 1, 2, 3, 2, 5]
    rng = np.random.default_rng(121 + len(method))
    _, rest, lengths = O.random_tree(rng, 7)
    sk = spherical_skeleton(parents, rest, lengths)
    frames = 8
    rows = []
    for k in range(frames):
        gp = random_rotations_pose(rng, 7, 0.5)
        m = O.fk(parents, rest, gp)
        q = Rotation.from_matrix(m[4][:3, :3]).as_quat()
        rows.append(target_row(m[4][:3, 3] + m[4][:3, 1] * lengths[4], (q[3], q[0], q[1], q[2])))
        rows.append(target_row(m[6][:3, 3] + m[6][:3, 1] * lengths[6]))
    targets = np.concatenate(rows)
    goals = [{"bone": 4, "rotation": True, "orient_weight": 0.5}, {"bone": 6, "weight": 2.0}]
    out_pose = np.zeros(frames * 7 * 10)
    sk.ik(goals).solve_frames(targets, sk.rest_pose(), out_pose=out_pose, method=method,
                              max_iter=40, prefer="previous")
    pose = np.asarray(sk.rest_pose())
    for k in range(frames):
        r = sk.ik(goals).solve(targets[20 * k:20 * k + 20], pose, method=method, prefer="previous",
                     max_iter=40)
        pose = np.asarray(r.pose)
        got = out_pose[k * 70:(k + 1) * 70].reshape(7, 10)
        want = pose.reshape(7, 10).copy()
        want[np.sum(got[:, 3:7] * want[:, 3:7], axis=1) < 0, 3:7] *= -1
        assert np.array_equal(got, want), f"frame {k}"


@pytest.mark.parametrize("prefer", ["none", "previous"])
def test_pole_is_honoured_on_every_frame_of_a_batch(prefer):
    # The secondary task (pull to the previous frame) acts in the null space of the position
    # goal, which for a two-bone leg is the turn about the root->target line: exactly what the
    # pole fixes. The pole must win on every frame. This is the iterative path's interplay
    # (analytic=False): a two-bone goal otherwise takes the closed form, which has no secondary
    # task and puts the chain in Blender's pole plane (tests/c/test_ik_analytic.c), where the
    # root's X axis misses the pole by Blender's own amount.
    parents, rest, lengths = O.chain(2)
    sk = spherical_skeleton(parents, rest, lengths)
    frames = 16
    rows = []
    for k in range(frames):
        s = 2 * math.pi * k / frames
        rows.append(target_row([0.6 * math.cos(s), 1.4, 0.6 * math.sin(s)],
                               pole=[2.0 * math.sin(s), 1.0, 3.0]))
    targets = np.concatenate(rows)
    out_pose = np.zeros(frames * 20)
    res = sk.ik([{"bone": 1, "pole": True}], analytic=False).solve_frames(targets, sk.rest_pose(),
                                                          out_pose=out_pose, prefer=prefer)
    assert res.converged and sum(res.frame_converged) == frames
    for k in range(frames):
        m = O.fk(parents, rest, out_pose[20 * k:20 * k + 20].reshape(2, 10))
        g, pole = targets[10 * k:10 * k + 3], targets[10 * k + 7:10 * k + 10]
        d = g / np.linalg.norm(g)
        x, p = m[0][:3, 0], pole - d * np.dot(pole, d)
        x = x - d * np.dot(x, d)
        cos = np.dot(x, p) / np.linalg.norm(x) / np.linalg.norm(p)
        assert cos >= math.cos(0.05), (k, math.degrees(math.acos(min(1.0, cos))))
