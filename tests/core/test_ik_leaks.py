# SPDX-License-Identifier: GPL-3.0-or-later
"""Skeleton and IK: no leaks (objects, Python memory, C memory, buffer exports) over many solve /
solve_frames calls including every error path; the GIL is released by solve_frames, and a
concurrent call that would race (the same IK, or a joint change of its Skeleton) raises
RuntimeError while other IKs of the same Skeleton run in parallel."""
import gc
import sys
import threading
import time
import tracemalloc
from array import array

import numpy as np
import pytest

import _marey
import skeleton_cases as cases
import skeleton_oracle as O
from leakcheck import OBJECT_SLACK, PY_GROWTH, RSS_GROWTH, SKELETON_OBJECT_SLACK, rss

def chain_skeleton(n=6):
    parents, rest, lengths = O.chain(n)
    sk = _marey.Skeleton(parents, rest.ravel(), lengths)
    for b in range(n):
        sk.set_joint(b, "spherical")
    return sk


def exercise(sk, rounds):
    n = sk.n_bones
    t = np.array([1.0, 3.0, 1.0, 1, 0, 0, 0, 0, 0, 0])
    frames = np.tile(t, 20)
    out = np.zeros(20 * n * 4)
    for k in range(rounds):
        # A new workspace every round (built and destroyed), and one reused.
        g = [{"bone": n - 1, "chain": 1 + k % 6}]
        ik = sk.ik(g, method=_marey.SOLVERS[k % 5])
        r = ik.solve(t)
        assert r.pose is not None
        ik.solve_frames(frames, sk.rest_pose(), out)
        sk.fk_batch(np.tile(sk.rest_pose(), 3))
        sk.jacobian(sk.rest_pose(), [n - 1], orientation=True)


def run_errors(sk, rounds):
    for _ in range(rounds):
        for _, call, exc, _ in cases.ERRORS:
            try:
                call(sk)
            except exc:
                pass


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc for RSS")
def test_many_solves_and_batches_leak_nothing():
    sk = chain_skeleton()
    exercise(sk, 50)                                   # warm-up: caches, free lists
    gc.collect()
    objects, mem0 = len(gc.get_objects()), rss()
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    exercise(sk, 400)
    gc.collect()
    after = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    assert after - before < PY_GROWTH, after - before
    assert len(gc.get_objects()) - objects < OBJECT_SLACK
    assert rss() - mem0 < RSS_GROWTH


def test_error_paths_leak_nothing_and_release_every_buffer():
    sk = cases.make_chain(names=["a", "b", "c", "d"])
    for b in range(cases.N):
        sk.set_joint(b, "spherical")
    run_errors(sk, 3)
    gc.collect()
    objects = len(gc.get_objects())
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    run_errors(sk, 20)
    gc.collect()
    after = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    assert after - before < PY_GROWTH, after - before
    assert len(gc.get_objects()) - objects < OBJECT_SLACK


def test_buffers_are_released_after_errors():
    # An array('d') cannot be resized while a buffer export is held: a missing
    # PyBuffer_Release on an error path makes append() raise BufferError.
    sk = chain_skeleton(4)
    pose = array("d", sk.rest_pose())
    pose[13] = float("nan")
    targets = array("d", [0, 3, 1, 1, 0, 0, 0, 0, 0, 0])
    out = array("d", [0.0] * 3)
    for call in (lambda: sk.fk(pose), lambda: sk.ik([{"bone": 3}]).solve(targets, pose),
                 lambda: sk.ik([{"bone": 3}]).solve_frames(targets, pose),
                 lambda: sk.ik([{"bone": 3}]).solve_frames(targets, sk.rest_pose(), out),
                 lambda: sk.fk_batch(pose), lambda: sk.jacobian(pose, [3])):
        with pytest.raises(ValueError):
            call()
    for a in (pose, targets, out):
        a.append(0.0)
        a.pop()
    good = array("d", sk.rest_pose())
    sk.ik([{"bone": 3}]).solve_frames(targets, good, array("d", [0.0] * 16))
    good.append(0.0)


def test_inputs_keep_their_reference_counts():
    sk = chain_skeleton(4)
    pose = np.asarray(sk.rest_pose())
    targets = np.array([0, 3, 1, 1, 0, 0, 0, 0, 0, 0], dtype=float)
    goals = [{"bone": 3}]
    counts = [sys.getrefcount(x) for x in (pose, targets, goals, goals[0])]
    for _ in range(100):
        sk.ik(goals).solve(targets, pose)
        sk.ik(goals).solve_frames(targets, pose)
    assert [sys.getrefcount(x) for x in (pose, targets, goals, goals[0])] == counts


def test_skeletons_are_freed():
    gc.collect()
    before = len(gc.get_objects())
    for _ in range(200):
        sk = chain_skeleton(5)
        sk.ik([{"bone": 4}]).solve(np.array([0, 3, 1, 1, 0, 0, 0, 0, 0, 0.0]))
    del sk
    gc.collect()
    assert len(gc.get_objects()) - before < SKELETON_OBJECT_SLACK


# --- threads ----------------------------------------------------------------------------------

def reachable_target(sk, bone):
    """A target for `bone`'s tail that a bent pose of the chain reaches: every joint turned
    0.2 rad about x (the same construction as skeleton_cases.targets_for)."""
    pose = np.asarray(sk.rest_pose(), dtype=float).reshape(-1, 10)
    pose[:, 3:7] = [np.cos(0.1), np.sin(0.1), 0.0, 0.0]
    t = np.zeros(10)
    t[0:3] = np.asarray(sk.tails(pose.ravel())).reshape(-1, 3)[bone]
    t[3] = 1.0
    return t


def long_batch(n=30, frames=3000):
    sk = chain_skeleton(n)
    t = np.zeros((frames, 10))
    s = np.linspace(0, 2 * np.pi, frames)
    t[:, 0], t[:, 1], t[:, 2] = 3 * np.cos(s), n * 0.6, 3 * np.sin(s)
    t[:, 3] = 1.0
    return sk, t.ravel()


def test_solve_frames_releases_the_gil(gil_ticks):
    # A tick of another thread in the middle 60 % of the batch is only possible if solve_frames
    # released the GIL (conftest.ticks_inside says why).
    sk, targets = long_batch()
    inside = gil_ticks(lambda: sk.ik([{"bone": sk.n_bones - 1}]).solve_frames(targets,
                                               sk.rest_pose(), max_iter=20))
    assert max(inside) > 0, inside


def test_concurrent_calls_that_would_race_raise_runtime_error():
    sk, targets = long_batch()
    ik = sk.ik([{"bone": sk.n_bones - 1}], max_iter=20)
    errors, results, others = [], [], []

    def worker():
        results.append(ik.solve_frames(targets, sk.rest_pose()))

    th = threading.Thread(target=worker)
    th.start()
    deadline = time.time() + 20
    t1 = np.array([0, 3, 1, 1, 0, 0, 0, 0, 0, 0], dtype=float)
    while th.is_alive() and time.time() < deadline and len(errors) < 3:
        for call in (lambda: ik.solve(t1),                                # the same workspace
                     lambda: ik.solve_frames(t1, sk.rest_pose()),
                     lambda: sk.set_joint(0, "spherical")):               # its joints
            try:
                call()
            except RuntimeError as e:
                errors.append(str(e))
        # Another IK of the same Skeleton has its own workspace: it runs meanwhile.
        others.append(sk.ik([{"bone": 3}]).solve(t1).iterations)
        time.sleep(0.001)
    th.join()
    assert results and results[0].frames == len(targets) // 10
    assert errors, "no concurrent call was refused (the batch may have finished too fast)"
    assert all(e.startswith(("Skeleton.set_joint(): cannot change a joint", "IK.solve"))
               and "another thread" in e for e in errors), errors
    assert others
    # After the batch the Skeleton works again: it solves a reachable target to tolerance.
    reach = reachable_target(sk, 3)
    r = sk.ik([{"bone": 3}]).solve(reach)
    assert r.converged and r.position_error <= cases.SOLVE_TOL, r
    tip = np.asarray(sk.tails(r.pose)).reshape(-1, 3)[3]
    assert np.linalg.norm(tip - reach[:3]) <= cases.SOLVE_TOL


def test_iks_solve_in_parallel_threads_with_identical_results():
    sk1, targets = long_batch(12, 400)
    sk2, _ = long_batch(12, 400)
    outs = [np.zeros(400 * 12 * 4), np.zeros(400 * 12 * 4)]
    # Two IKs of one Skeleton, and one of another: each has its own workspace.
    iks = [sk1.ik([{"bone": 11}]), sk1.ik([{"bone": 11}]), sk2.ik([{"bone": 11}])]
    outs.append(np.zeros(400 * 12 * 4))
    ths = [threading.Thread(target=lambda ik=ik, o=o: ik.solve_frames(targets, sk1.rest_pose(), o))
           for ik, o in zip(iks, outs)]
    for th in ths:
        th.start()
    for th in ths:
        th.join()
    assert np.array_equal(outs[0], outs[1]) and np.array_equal(outs[0], outs[2])
    assert np.any(outs[0] != 0)
