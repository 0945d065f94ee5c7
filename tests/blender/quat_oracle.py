# SPDX-License-Identifier: GPL-3.0-or-later
"""Test-side rotation helpers for the Blender layer, written without _marey so that they can
judge it (imported by the test modules: pytest puts this folder on sys.path)."""
import math


def qangle(a, b):
    """Angle (rad) between rotations a and b (w, x, y, z), in double precision and robust near
    zero: 2 atan2(|vec(a* b)|, |a . b|)."""
    aw, ax, ay, az = (float(c) for c in a)
    bw, bx, by, bz = (float(c) for c in b)
    w = aw * bw + ax * bx + ay * by + az * bz
    vx = aw * bx - bw * ax - (ay * bz - az * by)
    vy = aw * by - bw * ay - (az * bx - ax * bz)
    vz = aw * bz - bw * az - (ax * by - ay * bx)
    return 2.0 * math.atan2(math.sqrt(vx * vx + vy * vy + vz * vz), abs(w))
