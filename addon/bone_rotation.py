# SPDX-License-Identifier: GPL-3.0-or-later
"""Bone rotations per mode: the rotation-mode table, reads and writes of rotation tracks.

The rotation-mode table (ROTATION_MODES) is the add-on's one: each pose-bone rotation mode with
the property and channel count that store it. rig.py, rebake.py and everything else use it.

Tracks are flat arrays, one row per frame: quaternions (w, x, y, z); Blender's axis-angle channel
(angle, x, y, z), index 0 the angle; Euler values (x, y, z) as pose_bone.rotation_euler stores
them. Every per-frame conversion is one _marey batch call (csrc/track.c): Blender's zero rules
(a zero quaternion key is a half turn about X, a zero axis the identity), continuous
axis-angle, compatible Euler with the gimbal snap.
"""
import bisect
import math
from array import array

from . import _marey
from .fcurves import (FRAME_EPS, _check_finite, _flat_values, _fname, _frames_and_range, _is_sorted,
                      _read_co, _replace_validated, bone_path, channel_fcurves)

__all__ = (
    "EULER_ORDERS", "ROTATION_MODES", "UNIT_EPS", "rotation_prop", "euler_track_to_quats",
    "quats_to_euler_track", "channels_to_quats", "quats_to_axis_angle", "rotation_anchor",
    "write_bone_rotation", "read_bone_rotation",
)

# The rotation-mode table: every pose-bone rotation_mode -> (the property that stores it, its
# channel count). Blender's Euler modes are the six Tait-Bryan orders (no proper orders).
ROTATION_MODES = {
    "QUATERNION": ("rotation_quaternion", 4),
    "XYZ": ("rotation_euler", 3), "XZY": ("rotation_euler", 3), "YXZ": ("rotation_euler", 3),
    "YZX": ("rotation_euler", 3), "ZXY": ("rotation_euler", 3), "ZYX": ("rotation_euler", 3),
    "AXIS_ANGLE": ("rotation_axis_angle", 4),
}
EULER_ORDERS = tuple(m for m, (prop, _n) in ROTATION_MODES.items() if prop == "rotation_euler")

# |q| within this of 1 counts as unit: MR_UNIT_EPS of marey.h, the same "unit" everywhere.
UNIT_EPS = 1e-5


def rotation_prop(mode):
    """The pose-bone property and channel count that store a rotation mode."""
    try:
        return ROTATION_MODES[mode]
    except (KeyError, TypeError):
        raise ValueError(_fname("rotation_prop") + "unknown rotation mode %r (expected one of %s)"
                         % (mode, ", ".join(ROTATION_MODES))) from None


# --------------------------------------------------------------------------------------------
# Track conversions (one _marey call each)
# --------------------------------------------------------------------------------------------

def _f64(values):
    """values as a float64 buffer for the _marey batches (an array('d') as it is)."""
    return values if isinstance(values, array) and values.typecode == "d" else array("d", values)


# Blender stores a pose bone's rotation_euler by axis, (x, y, z), whatever its order, and so does
# _marey (marey.h): Euler values pass between the two unchanged.
def euler_track_to_quats(values, order):
    """Blender Euler values (flat n*3, x y z) in `order` -> n*4 sign-continuous quaternions."""
    return _marey.euler_track_to_quat(_f64(values), order)


def quats_to_euler_track(quats, order, compat=None):
    """n*4 unit quaternions -> Blender Euler values (flat n*3, x y z) in `order`, each triple
    compatible with the previous one (the first with `compat`, Blender x y z, if given).

    Near gimbal lock a rotation whose middle angle is within _marey.TRACK_GIMBAL_SNAP of the lock
    is treated as locked, so its outer angles are split from the previous frame's (no flip)
    instead of being fixed by float32 noise (csrc/track.h)."""
    return _marey.quat_track_to_euler_snap(_f64(quats), order, compat=compat)


def quats_to_axis_angle(quats, seed=None):
    """n*4 unit quaternions -> n*4 Blender axis-angle (angle, x, y, z) without jumps: each row
    the representative ((t, a), (-t, -a), (t + 2 pi k, a)) closest to the previous row's, the
    first to `seed` (an axis-angle row) if given."""
    return _marey.quat_track_to_axis_angle(_f64(quats), seed=seed)


def channels_to_quats(values, mode, continuous=True):
    """Flat channel values of `mode` -> n*4 unit quaternions, as Blender's pose evaluation reads
    them (a zero quaternion is (0, 1, 0, 0), a zero axis the identity); sign-continuous unless
    continuous is False."""
    values = _f64(values)
    if mode == "QUATERNION":
        q = _marey.pose_quat_normalize(values)
    elif mode == "AXIS_ANGLE":
        q = _marey.axis_angle_track_to_quat(values)
    elif continuous:
        return euler_track_to_quats(values, mode)
    else:
        return _marey.euler_to_quat_batch(values, mode)
    return _marey.quat_make_continuous(q) if continuous else q


# --------------------------------------------------------------------------------------------
# Bone rotations
# --------------------------------------------------------------------------------------------

def _pose_bone(obj, bone_name, func):
    if obj is None or obj.type != "ARMATURE":
        raise ValueError(_fname(func) + "%r is not an armature object" % (getattr(obj, "name", obj),))
    pb = obj.pose.bones.get(bone_name)
    if pb is None:
        raise ValueError(_fname(func) + "armature %r has no bone %r" % (obj.name, bone_name))
    return pb


def _current_value(pb, mode):
    prop, _count = rotation_prop(mode)
    return tuple(getattr(pb, prop))


def _mode_fcurves(obj, pb, mode):
    """The bone's existing F-curves of `mode`'s channels (None where missing; all None when
    nothing animates the object)."""
    prop, count = rotation_prop(mode)
    return channel_fcurves(obj, bone_path(pb.name, prop), count, create=False)


def _channel_values(obj, pb, mode, frames, fcs=None):
    """Evaluate the bone's `mode` rotation curves at frames (flat n*count); missing curves read as
    the pose bone's current value. fcurve.evaluate() includes the curve's modifiers, like Blender.
    fcs: the curves if the caller has looked them up already."""
    _prop, count = rotation_prop(mode)
    if fcs is None:
        fcs = _mode_fcurves(obj, pb, mode)
    current = _current_value(pb, mode)
    n = len(frames)
    out = array("d", bytes(8 * n * count))
    for i, fc in enumerate(fcs):
        if fc is None:
            out[i::count] = array("d", [current[i]]) * n
        else:
            out[i::count] = array("d", map(fc.evaluate, frames))  # evaluated in C, key by key
    return out


def _anchor(obj, pb, mode, lo, frames, fcs=None, cos=None):  # noqa: D401 (see rotation_anchor)
    """The bone's `mode` rotation value to stay continuous with when writing from frame `lo` on:
    its curves evaluated at their last key before lo (- FRAME_EPS); else (no key before) at the
    first written frame if curves exist; else None. fcs: the mode's curves, if looked up; cos:
    their keys (_read_co, None for a missing curve), if read."""
    if fcs is None:
        fcs = _mode_fcurves(obj, pb, mode)
    if all(fc is None for fc in fcs):
        return None
    last = None
    for j, fc in enumerate(fcs):
        if fc is None:
            continue
        fr = (cos[j] if cos is not None else _read_co(fc))[0::2]
        if not _is_sorted(fr):  # written through RNA without update(): find it all the same
            fr = sorted(fr)
        i = bisect.bisect_left(fr, lo - FRAME_EPS)
        if i and (last is None or fr[i - 1] > last):
            last = fr[i - 1]
    at = last if last is not None else (frames[0] if len(frames) else lo)
    return _channel_values(obj, pb, mode, [at], fcs)


def rotation_anchor(obj, bone_name, mode, frame_start, frames=()):
    """The value (flat, `mode`'s channels) that write_bone_rotation keeps continuity with when it
    writes from frame_start on, or None (see _anchor)."""
    pb = _pose_bone(obj, bone_name, "rotation_anchor")
    rotation_prop(mode)
    return _anchor(obj, pb, mode, float(frame_start), array("d", frames))


def _check_unit(func, q):
    """Every quaternion of the flat n*4 array q has |q| within UNIT_EPS of 1 (math.hypot per
    quaternion, called from C by map)."""
    norms = array("d", map(math.hypot, q[0::4], q[1::4], q[2::4], q[3::4]))
    if norms and (min(norms) < 1.0 - UNIT_EPS or max(norms) > 1.0 + UNIT_EPS):
        k = next(i for i, v in enumerate(norms) if not abs(v - 1.0) <= UNIT_EPS)
        raise ValueError(_fname(func) + "quaternion %d is not unit (|q| = %g)" % (k, norms[k]))


def write_bone_rotation(obj, bone_name, frames, quats, frame_range=None, mode=None,
                        interpolation="LINEAR"):
    """Write a bone's rotation track (the bake's one entry point).

    quats: flat n*4 (w, x, y, z) at frames. mode None or 'QUATERNION': rotation_quaternion curves
    (group = bone name), sign-continuous with each other and with the bone's last quaternion key
    before the range (no flip across the range start); the bone's rotation_mode becomes
    'QUATERNION' if it was not (its old curves stay in the action, untouched). mode an Euler order
    or 'AXIS_ANGLE': converted with _marey (compatible Euler frame by frame, seeded from the key
    before the range, or continuous axis-angle) and written to that mode's curves; the bone's
    rotation_mode is set to `mode` if it differs.

    Keys of those curves inside frame_range (default [frames[0], frames[-1]]) are replaced; all
    else is kept (see replace_keys). Returns {'data_path', 'keys', 'switched_mode', 'mode'}.
    """
    func = "write_bone_rotation"
    pb = _pose_bone(obj, bone_name, func)
    mode = "QUATERNION" if mode is None else mode
    if mode not in ROTATION_MODES:
        raise ValueError(_fname(func) + "unknown rotation mode %r (expected one of %s)"
                         % (mode, ", ".join(ROTATION_MODES)))
    frames, lo, hi = _frames_and_range(func, frames, frame_range)
    q = _flat_values(func, "quats", quats, len(frames), 4)
    n = len(frames)
    _check_unit(func, q)

    prop, count = rotation_prop(mode)
    # Curves looked up and their keys read once: the anchor and the write use the same.
    fcs = _mode_fcurves(obj, pb, mode)
    cos = [_read_co(fc) if fc is not None else array("f") for fc in fcs]
    anchor = _anchor(obj, pb, mode, lo, frames, fcs, cos) if n else None
    if n == 0:
        values = q
    elif mode == "QUATERNION":
        # Prepend the anchor so the whole block takes the sign closest to it, then drop it.
        seeded = (channels_to_quats(anchor, mode, continuous=False) if anchor is not None
                  else array("d")) + q
        values = _marey.quat_make_continuous(seeded)[len(seeded) - 4 * n:]
    elif mode == "AXIS_ANGLE":
        # Continuous from the anchor: no 2 pi jump and no axis flip across the range start.
        values = quats_to_axis_angle(q, seed=anchor)
    else:
        compat = tuple(anchor) if anchor is not None else tuple(pb.rotation_euler)
        values = quats_to_euler_track(q, mode, compat=compat)

    path = bone_path(bone_name, prop)
    if any(fc is None for fc in fcs):
        fcs = channel_fcurves(obj, path, count, group=bone_name, create=True)
    _replace_validated(fcs, frames, values, count, lo, hi, interpolation, cos)
    switched = pb.rotation_mode != mode
    if switched:
        pb.rotation_mode = mode
    return {"data_path": path, "keys": n, "switched_mode": switched, "mode": mode}


def read_bone_rotation(obj, bone_name, frames, mode=None):
    """The bone's rotation curves of `mode` (default: its rotation_mode) evaluated at frames, as
    flat n*4 sign-continuous unit quaternions (w, x, y, z); a missing channel reads as the pose
    bone's current value of that channel."""
    func = "read_bone_rotation"
    pb = _pose_bone(obj, bone_name, func)
    mode = pb.rotation_mode if mode is None else mode
    if mode not in ROTATION_MODES:
        raise ValueError(_fname(func) + "unknown rotation mode %r" % (mode,))
    frames = array("d", frames)
    _check_finite(func, "frames", frames)
    if not frames:
        return array("d")
    values = _channel_values(obj, pb, mode, frames)
    if not all(map(math.isfinite, values)):
        prop, count = rotation_prop(mode)
        k = next(i for i, v in enumerate(values) if not math.isfinite(v))
        raise ValueError(_fname(func) + "bone %r: %s[%d] evaluates to %r at frame %g (a NaN or "
                         "infinite key or modifier)" % (bone_name, prop, k % count, values[k],
                                                        frames[k // count]))
    return channels_to_quats(values, mode)
