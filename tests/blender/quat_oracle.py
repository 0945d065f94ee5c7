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


def slerp_deviation(quat_curves, key_frames, key_quats, per_segment=64):
    """Max angle (rad) between what Blender plays and slerp between the source keys.

    quat_curves: the four rotation_quaternion F-curves (w, x, y, z) of the rebaked bone, evaluated
    by Blender itself (fcurve.evaluate) at `per_segment` - 1 interior subframes of every segment
    between consecutive key_frames, normalized as Blender normalizes a bone's quaternion.
    key_quats: the source rotation at each key frame (mathutils Quaternions, read from the source
    independently of the rebake). The reference is mathutils' own Quaternion.slerp (shortest
    path), so neither side of the comparison is marey's code. per_segment=64 is 4x the rebake's
    own SLERP_SAMPLES and does not land on its sample parameters, so an error bump between the
    rebake's samples shows here."""
    from mathutils import Quaternion  # Blender only: the rest of this module is plain Python

    worst = 0.0
    for k in range(len(key_frames) - 1):
        fa, fb = key_frames[k], key_frames[k + 1]
        qa, qb = key_quats[k], key_quats[k + 1]
        for s in range(1, per_segment):
            u = s / per_segment
            played = Quaternion([fc.evaluate(fa + (fb - fa) * u) for fc in quat_curves]).normalized()
            worst = max(worst, qangle(played, qa.slerp(qb, u)))
    return worst
