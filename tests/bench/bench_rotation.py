# SPDX-License-Identifier: GPL-3.0-or-later
"""Rotation benchmark: _marey's batch functions against mathutils called from a Python loop.

    blender -b --factory-startup --python tests/bench/bench_rotation.py [-- --n N --n-mathutils M --repeat R]

Inside Blender so both sides run in the same process on the same machine in the same run. Cases:
batch slerp, Euler (XYZ) -> quaternion, quaternion -> 3x3 matrix. Ours: one call on array('d')
buffers of ~1e6 elements with a preallocated output (what the add-on does with whole F-curve
buffers); mathutils: the same work on ~1e5 prebuilt objects in a Python loop (what a script
without marey does). Each figure is the best of several repeats, in ns per element. One line per
case: case, ours, mathutils, ratio. Goal (issue #2): ratio >= 10.

A second figure for ours, on a batch of 1e4 elements called 100 times, shows the loop when its
buffers fit in cache (at 1e6 elements quaternion -> matrix moves ~100 bytes per element through
memory): equal figures mean the loop is bound by arithmetic, not bandwidth. The ratio is
computed from the 1e6 figure.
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
SMALL = 10_000       # elements of the in-cache batch
SMALL_CALLS = 100    # calls per timing of the in-cache batch


def parse_args(argv):
    args = argv[argv.index("--") + 1:] if "--" in argv else []
    p = argparse.ArgumentParser(prog="bench_rotation.py")
    p.add_argument("--n", type=int, default=1_000_000, help="elements per _marey batch call")
    p.add_argument("--n-mathutils", type=int, default=100_000, help="elements in the mathutils loop")
    p.add_argument("--repeat", type=int, default=5, help="repeats; the best is reported")
    p.add_argument("--seed", type=int, default=1)
    return p.parse_args(args)


def best_ns(fn, repeat):
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter_ns()
        fn()
        best = min(best, time.perf_counter_ns() - t0)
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
    distinct = min(DISTINCT, max(opts.n, opts.n_mathutils))
    qa, qb = random_quats(rng, distinct), random_quats(rng, distinct)
    ts = [rng.random() for _ in range(distinct)]
    eul = [tuple(rng.uniform(-math.pi, math.pi) for _ in range(3)) for _ in range(distinct)]

    n, m = opts.n, min(opts.n_mathutils, distinct)
    buf_qa = tiled([c for q in qa for c in q], 4, n)
    buf_qb = tiled([c for q in qb for c in q], 4, n)
    buf_t = tiled(ts, 1, n)
    buf_e = tiled([c for e in eul for c in e], 3, n)
    out4 = array("d", bytes(8 * 4 * n))
    out9 = array("d", bytes(8 * 9 * n))

    mu_qa = [Quaternion(q) for q in qa[:m]]
    mu_qb = [Quaternion(q) for q in qb[:m]]
    mu_t = ts[:m]
    mu_e = [Euler(e, "XYZ") for e in eul[:m]]

    def mu_slerp():
        for a, b, t in zip(mu_qa, mu_qb, mu_t):
            a.slerp(b, t)

    def mu_euler():
        for e in mu_e:
            e.to_quaternion()

    def mu_matrix():
        for q in mu_qa:
            q.to_matrix()

    k = min(SMALL, n)
    s_qa, s_qb, s_t, s_e = buf_qa[:4 * k], buf_qb[:4 * k], buf_t[:k], buf_e[:3 * k]
    s_out4, s_out9 = out4[:4 * k], out9[:9 * k]

    def calls(fn):
        def run():
            for _ in range(SMALL_CALLS):
                fn()
        return run

    cases = [
        ("slerp", lambda: _marey.slerp_batch(buf_qa, buf_qb, buf_t, out4),
         calls(lambda: _marey.slerp_batch(s_qa, s_qb, s_t, s_out4)), mu_slerp),
        ("euler_to_quat", lambda: _marey.euler_to_quat_batch(buf_e, "XYZ", out4),
         calls(lambda: _marey.euler_to_quat_batch(s_e, "XYZ", s_out4)), mu_euler),
        ("quat_to_matrix", lambda: _marey.quat_to_matrix_batch(buf_qa, out9),
         calls(lambda: _marey.quat_to_matrix_batch(s_qa, s_out9)), mu_matrix),
    ]
    print(f"bench_rotation: _marey batch of {n} elements (and {k} in cache) vs mathutils loop "
          f"of {m}, best of {opts.repeat}, Blender's Python {sys.version.split()[0]}")
    print(f"{'case':<16} {'marey ns/el':>12} {'(in cache)':>11} {'mathutils ns/el':>16} {'ratio':>8}")
    worst = math.inf
    for name, ours, ours_small, theirs in cases:
        ours()  # warm-up: page in the output buffer, resolve the call once
        ns_ours = best_ns(ours, opts.repeat) / n
        ns_small = best_ns(ours_small, opts.repeat) / (k * SMALL_CALLS)
        ns_theirs = best_ns(theirs, max(1, opts.repeat // 2 + 1)) / m
        ratio = ns_theirs / ns_ours
        worst = min(worst, ratio)
        print(f"{name:<16} {ns_ours:12.2f} {ns_small:11.2f} {ns_theirs:16.1f} {ratio:7.1f}x")
    verdict = "met" if worst >= GOAL_RATIO else "NOT met"
    print(f"goal >= {GOAL_RATIO:.0f}x per element: {verdict} (worst ratio {worst:.1f}x)")
    return 0


if __name__ == "__main__":
    sys.stdout.flush()
    sys.exit(main())
