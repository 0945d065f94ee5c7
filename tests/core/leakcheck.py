# SPDX-License-Identifier: GPL-3.0-or-later
"""What the leak tests (test_leaks.py, test_ik_leaks.py) allow to grow, and how they read RSS.

After a warm-up every call frees what it allocates, so the only growth left is interpreter and
allocator noise: free lists, method caches, tracemalloc's own frames, the first-use growth of
internal tables. Every slack below is far under the smallest leak the loop it guards would show.
"""
import os

# GC-tracked objects. A leak of one object per call shows as >= ITERATIONS (thousands) objects
# in test_leaks.py and >= 400 in test_ik_leaks.py's loops.
OBJECT_SLACK = 50
# GC-tracked objects after creating and dropping 200 Skeletons: a leaked Skeleton (or any
# object it owns) shows as >= 200, so the allowance can be tighter than OBJECT_SLACK.
SKELETON_OBJECT_SLACK = 20
# tracemalloc bytes over test_leaks.py's TRACED_ITERATIONS (2000) rounds of small calls:
# ~4 bytes per round; the smallest leak (a 16-byte block per round) is 32 kB.
BYTES_SLACK = 8_192
# tracemalloc bytes over test_ik_leaks.py's 400 exercise rounds (each several solves and
# batches, so more free-list churn): a leak of one 80-byte block per call, with ~4 calls a
# round, is 128 kB; a leaked mr_ik workspace per call many MB.
PY_GROWTH = 64 * 1024
# Resident memory over the same rounds: a leaked C workspace per call is many MB.
RSS_GROWTH = 2 * 1024 * 1024


def rss():
    """Resident set size of this process in bytes (Linux: /proc/<pid>/statm)."""
    with open(f"/proc/{os.getpid()}/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
