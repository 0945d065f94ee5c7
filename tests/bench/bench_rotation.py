# SPDX-License-Identifier: GPL-3.0-or-later
"""Rotation benchmark: _marey's batch functions against mathutils called from a Python loop.

    blender -b --factory-startup --python tests/bench/bench_rotation.py [-- --n N --repeat R]

Inside Blender so both sides run in the same process on the same machine in the same run. Cases:
batch slerp, Euler (XYZ) -> quaternion, quaternion -> 3x3 matrix.

The same work on both sides: the same N elements (default 1e5, a long animation's worth of
frames) from the same random inputs. mathutils: a Python loop over prebuilt Quaternion/Euler
objects calling a.slerp(b, t), e.to_quaternion(), q.to_matrix(), each call creating its result
object, as a user's loop does (the results are dropped, which only helps mathutils: the freed
object is reused). _marey: one batch call on array('d') buffers of the same N elements with a
preallocated output (what the add-on does with whole F-curve buffers), validation included.
Each figure is the best of several repeats, in ns of the thread's CPU time per element (so
other processes on a shared machine do not inflate either side); the ratio (goal of issue #2:
>= 10) is mathutils / _marey at the same N. Each timed run of _marey repeats its call until it
lasts about as long as one mathutils loop (~5-30 ms), so both sides are timed over runs of the
same length (the timer's granularity, and the cache and memory traffic of other processes, weigh
the same on both).

Two more figures for _marey show where its time goes, and are not used for the ratio: the same
batch on 1e6 elements ("1e6"), whose buffers stream from main memory (quaternion -> matrix moves
~100 bytes per element, so it is bandwidth-bound there), and 1e4 elements called 100 times
("1e4 x100"), whose buffers stay in cache.
"""
import argparse
import math
import os
import random
import sys
import time
from array import array

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(HERE)), "addon"))

import _marey  # noqa: E402
from mathutils import Euler, Quaternion  # noqa: E402

GOAL_RATIO = 10.0
# Distinct random inputs; larger buffers repeat them (the values, not the memory), which keeps
# set-up time in Python short without making the C loop's working set any smaller.
DISTINCT = 100_000
BIG = 1_000_000      # elements of the streaming batch
SMALL = 10_000       # elements of the in-cache batch
SMALL_CALLS = 100    # calls per timing of the in-cache batch


def parse_args(argv):
    args = argv[argv.index("--") + 1:] if "--" in argv else []
    p = argparse.ArgumentParser(prog="bench_rotation.py")
    p.add_argument("--n", type=int, default=100_000,
                   help="elements on each side (mathutils loop and _marey batch)")
    p.add_argument("--repeat", type=int, default=5, help="repeats; the best is reported")
    p.add_argument("--seed", type=int, default=1)
    return p.parse_args(args)


def best_ns(fn, repeat):
    """The least CPU time of the calling thread over `repeat` runs of fn, in ns. CPU time, not
    wall time: on a shared machine time spent preempted by other processes is not the work's
    (both sides run on this one thread: mathutils in the loop, _marey's C loop with the GIL
    released but on the same thread)."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.thread_time_ns()
        fn()
        best = min(best, time.thread_time_ns() - t0)
    return best


def random_quats(rng, n):
    out = []
    for _ in range(n):
        u1, u2, u3 = rng.random(), rng.random(), rng.random()
        a, b = math.sqrt(1.0 - u1), math.sqrt(u1)
        out.append((a * math.sin(2 * math.pi * u2), a * math.cos(2 * math.pi * u2),
                    b * math.sin(2 * math.pi * u3), b * math.cos(2 * math.pi * u3)))
    return out


def tiled(flat, per, n):
    """array('d') of n elements of `per` doubles, cycling through `flat`."""
    base = array("d", flat)
    reps = -(-n // (len(base) // per))
    return (base * reps)[:n * per]


def main():
    opts = parse_args(sys.argv)
    rng = random.Random(opts.seed)
    n = opts.n
    distinct = min(DISTINCT, n)
    qa, qb = random_quats(rng, distinct), random_quats(rng, distinct)
    ts = [rng.random() for _ in range(distinct)]
    eul = [tuple(rng.uniform(-math.pi, math.pi) for _ in range(3)) for _ in range(distinct)]
    flat_qa, flat_qb = [c for q in qa for c in q], [c for q in qb for c in q]
    flat_e = [c for e in eul for c in e]

    def buffers(count):
        """Inputs and preallocated outputs of `count` elements (cycling through the inputs)."""
        return (tiled(flat_qa, 4, count), tiled(flat_qb, 4, count), tiled(ts, 1, count),
                tiled(flat_e, 3, count), array("d", bytes(8 * 4 * count)),
                array("d", bytes(8 * 9 * count)))

    # mathutils: n objects from the same inputs (cycled like the buffers when n > DISTINCT)
    mu_qa = [Quaternion(qa[i % distinct]) for i in range(n)]
    mu_qb = [Quaternion(qb[i % distinct]) for i in range(n)]
    mu_t = [ts[i % distinct] for i in range(n)]
    mu_e = [Euler(eul[i % distinct], "XYZ") for i in range(n)]

    def mu_slerp():
        for a, b, t in zip(mu_qa, mu_qb, mu_t):
            a.slerp(b, t)

    def mu_euler():
        for e in mu_e:
            e.to_quaternion()

    def mu_matrix():
        for q in mu_qa:
            q.to_matrix()

    def ours(count):
        """The three _marey batch calls on `count` elements."""
        b_qa, b_qb, b_t, b_e, o4, o9 = buffers(count)
        return [lambda: _marey.slerp_batch(b_qa, b_qb, b_t, o4),
                lambda: _marey.euler_to_quat_batch(b_e, "XYZ", o4),
                lambda: _marey.quat_to_matrix_batch(b_qa, o9)]

    def rep(fn, calls):
        def run():
            for _ in range(calls):
                fn()
        return run

    same, big, small = ours(n), ours(BIG), ours(SMALL)
    names = ["slerp", "euler_to_quat", "quat_to_matrix"]
    theirs = [mu_slerp, mu_euler, mu_matrix]
    print(f"bench_rotation: {n} elements on each side, best of {opts.repeat}, "
          f"Blender's Python {sys.version.split()[0]}")
    print(f"{'case':<16} {'mathutils ns/el':>16} {'marey ns/el':>12} {'ratio':>7}   "
          f"marey at {'1e6':>6} {'1e4 x100':>9}")
    worst = math.inf
    for k, name in enumerate(names):
        for fn in (same[k], big[k], small[k]):
            fn()  # warm-up: page in the buffers, resolve the call once
        t_theirs = best_ns(theirs[k], opts.repeat)
        ns_theirs = t_theirs / n
        # as many calls per timed run as make it last as long as one mathutils loop
        calls = max(1, round(t_theirs / best_ns(same[k], opts.repeat)))
        ns_ours = best_ns(rep(same[k], calls), opts.repeat) / (n * calls)
        ns_big = best_ns(big[k], opts.repeat) / BIG
        ns_small = best_ns(rep(small[k], SMALL_CALLS), opts.repeat) / (SMALL * SMALL_CALLS)
        ratio = ns_theirs / ns_ours
        worst = min(worst, ratio)
        print(f"{name:<16} {ns_theirs:16.1f} {ns_ours:12.2f} {ratio:6.1f}x   "
              f"{'':8} {ns_big:6.2f} {ns_small:9.2f}")
    verdict = "met" if worst >= GOAL_RATIO else "NOT met"
    print(f"goal >= {GOAL_RATIO:.0f}x per element at the same n: {verdict} "
          f"(worst ratio {worst:.1f}x)")
    return 0


if __name__ == "__main__":
    sys.stdout.flush()
    sys.exit(main())
