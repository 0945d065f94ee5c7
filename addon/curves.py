# SPDX-License-Identifier: GPL-3.0-or-later
"""Arrays to F-curves and back: bulk writes, channel ownership, continuity.

The one place where marey writes animation. Its promise is "nothing lost": a bake or a rebake
writes only the channels and frames it owns and keeps everything else of the user's action as it
was (other bones, location / scale / custom-property curves, keys outside the written range with
their handles, interpolation and easing, F-curve modifiers and settings). Re-writing a range
replaces exactly the keys inside that range.

Writes are bulk (``keyframe_points.add(n)`` + ``foreach_set``), as Blender's own importers do;
the math (sign continuity, Euler compatibility, conversions) comes from ``_marey``. Everything here
edits data through RNA only, so it works inside an operator with the UNDO flag (the operator's undo
push restores the action).

Blender stores keyframe frames and values in float32: whatever is written comes back rounded to
float32 (about 6e-8 relative), which the callers' continuity checks must allow for.

Conventions: frames are floats; values are flat sequences (``array('d')`` or any sequence of
floats), row i = frame i; quaternions (w, x, y, z). Blender's axis-angle channel stores
(angle, x, y, z), index 0 being the angle.
"""
import bisect
import itertools
import math
import operator
from array import array

import bpy

from . import _marey

__all__ = (
    "FRAME_EPS", "EULER_ORDERS", "ROTATION_MODES",
    "bone_path", "rotation_prop", "ensure_action", "channel_fcurves", "replace_keys",
    "read_keys", "key_frames", "rotation_anchor",
    "euler_track_to_quats", "quats_to_euler_track", "write_bone_rotation", "read_bone_rotation", "snapshot",
    "Transaction",
)

# Two keys closer than this (in frames) are "at the same frame". Blender uses the same threshold
# (BEZT_BINARYSEARCH_THRESH, 0.01) when it decides whether an inserted key replaces an existing
# one; it is far above float32's rounding of frame numbers (ulp 0.002 at frame 16384) and far below
# any sensible sub-frame step.
FRAME_EPS = 0.01

# Blender's pose-bone Euler orders (Tait-Bryan only; the proper orders do not exist as modes).
EULER_ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
ROTATION_MODES = ("QUATERNION",) + EULER_ORDERS + ("AXIS_ANGLE",)

# A Tait-Bryan rotation whose middle angle is this close (rad) to +-pi/2 is written as exactly in
# gimbal lock. Blender stores Euler angles in float32, whose half-ulp at pi/2 is 6e-8 rad: a key
# that was "at 90 degrees" comes back up to that far from it, and then its outer angles are fixed
# by rounding noise (a flip of ~1 rad for a 1e-7 rad difference). 5e-7 (8 half-ulps) catches that;
# snapping changes the rotation by at most 5e-7 rad, below float32 storage accuracy of the curves.
GIMBAL_SNAP = 5e-7

# Below this |v| (sine of half the angle) an axis-angle's axis is undefined numerically; the
# conversion then keeps the previous frame's axis (any axis is right for a zero angle). 1e-9 is a
# rotation of 2e-9 rad, far below float32 storage resolution.
AXIS_EPS = 1e-9

# What a written key gets, as a key inserted by Blender's UI / keyframe_insert gets it
# (insert_vert_fcurve: auto-clamped handles, automatic easing, the back / elastic defaults
# 1.70158, 0.8, 4.1, type KEYFRAME). Enum names here; their integer values for foreach_set are
# looked up from RNA on first use (_init_new_key_defaults).
_NEW_KEY_NAMES = {"handle_type": "AUTO_CLAMPED", "easing": "AUTO", "type": "KEYFRAME"}
_NEW_KEY = {"back": 1.70158, "amplitude": 0.8, "period": 4.1}
# What keyframe_points.add(n) gives each new key (ED_keyframes_add: zeroed, then selected,
# BEZIER, auto-clamped handles; easing 0 = AUTO, type 0 = KEYFRAME, back / amplitude / period 0).
# A value equal to these needs no foreach_set after a fresh add. The enum values are looked
# up with _NEW_KEY's (_init_new_key_defaults).
_ADDED_KEY = {"back": 0.0, "amplitude": 0.0, "period": 0.0, "select_control_point": 1,
              "select_left_handle": 1, "select_right_handle": 1}


def _init_new_key_defaults():
    if "type" in _NEW_KEY:
        return
    _NEW_KEY["easing"] = _enum_values("easing")[_NEW_KEY_NAMES["easing"]]
    _NEW_KEY["type"] = _enum_values("type")[_NEW_KEY_NAMES["type"]]
    _ADDED_KEY["easing"] = _enum_values("easing")["AUTO"]
    _ADDED_KEY["type"] = _enum_values("type")["KEYFRAME"]
    _ADDED_KEY["interpolation"] = _enum_values("interpolation")["BEZIER"]


# Keyframe attributes copied by snapshot(): everything a user can set on a key.
_KEY_ATTRS = ("co", "handle_left", "handle_right", "handle_left_type", "handle_right_type",
              "interpolation", "easing", "back", "amplitude", "period", "type")
# F-curve settings compared by snapshot().
_FCURVE_ATTRS = ("extrapolation", "mute", "hide", "lock", "auto_smoothing", "color_mode")


def _fname(func):
    return func + "(): "


# --------------------------------------------------------------------------------------------
# Paths and channels
# --------------------------------------------------------------------------------------------

def bone_path(bone_name, prop):
    """RNA path of a pose bone's property: 'pose.bones["name"].rotation_quaternion' (escaped)."""
    if not isinstance(bone_name, str) or not isinstance(prop, str):
        raise TypeError(_fname("bone_path") + "bone_name and prop must be strings")
    if not bone_name:
        raise ValueError(_fname("bone_path") + "bone_name is empty")
    return 'pose.bones["%s"].%s' % (bpy.utils.escape_identifier(bone_name), prop)


def rotation_prop(mode):
    """The pose-bone property and channel count that store a rotation mode."""
    if mode == "QUATERNION":
        return ("rotation_quaternion", 4)
    if mode == "AXIS_ANGLE":
        return ("rotation_axis_angle", 4)
    if mode in EULER_ORDERS:
        return ("rotation_euler", 3)
    raise ValueError(_fname("rotation_prop") + "unknown rotation mode %r (expected one of %s)"
                     % (mode, ", ".join(ROTATION_MODES)))


def ensure_action(obj):
    """The object's action, creating its animation data and an '<name>Action' if needed."""
    if obj is None:
        raise ValueError(_fname("ensure_action") + "no object")
    ad = obj.animation_data
    if ad is None:
        ad = obj.animation_data_create()
    if ad.action is None:
        ad.action = bpy.data.actions.new(obj.name + "Action")
    return ad.action


def channel_fcurves(action, data_path, count, group=None, create=True):
    """F-curves of data_path for indices 0..count-1; None where missing and not create.

    New curves go into the action group `group` (created if absent), as keyframing does; an
    existing curve is returned as it is, wherever its group is.
    """
    if action is None:
        raise ValueError(_fname("channel_fcurves") + "no action")
    if not isinstance(count, int) or count < 1:
        raise ValueError(_fname("channel_fcurves") + "count must be a positive int, got %r" % (count,))
    out = []
    for i in range(count):
        fc = action.fcurves.find(data_path, index=i)
        if fc is None and create:
            if group:
                fc = action.fcurves.new(data_path, index=i, action_group=group)
            else:
                fc = action.fcurves.new(data_path, index=i)
        out.append(fc)
    return out


# --------------------------------------------------------------------------------------------
# Bulk key I/O
# --------------------------------------------------------------------------------------------
#
# "Bulk" means: per F-curve a fixed number of keyframe_points.foreach_get / foreach_set calls and
# array slicing, with the per-key work done in C (Blender's RNA, the array module, map() over C
# callables), never a Python statement per key. The one exception is what RNA offers no raw
# access to: a key's handle types (foreach_get reads zeros for them and foreach_set ignores them,
# checked in Blender 3.4). Those are touched per key only for the keys that need it, and
# _replace_one picks the layout that needs the fewest (see there).

def _enum_value(prop_name, identifier):
    """The integer foreach_set expects for an enum item of Keyframe.<prop_name>."""
    items = bpy.types.Keyframe.bl_rna.properties[prop_name].enum_items
    if identifier not in items:
        raise ValueError("replace_keys(): unknown %s %r (expected one of %s)"
                         % (prop_name, identifier, ", ".join(i.identifier for i in items)))
    return items[identifier].value


def _is_sorted(seq):
    """True when seq is non-decreasing (compared in C)."""
    return all(map(operator.le, seq, seq[1:]))


def _read_co(fcurve):
    """The F-curve's keys as Blender stores them: flat float32 (frame, value) pairs."""
    kp = fcurve.keyframe_points
    co = array("f", bytes(8 * len(kp)))
    if co:
        kp.foreach_get("co", co)
    return co


def read_keys(fcurve):
    """All keys of an F-curve as two arrays: frames and values (float32 values widened)."""
    kp = fcurve.keyframe_points
    n = len(kp)
    co = array("f", bytes(8 * n))
    if n:
        kp.foreach_get("co", co)
    return array("d", co[0::2]), array("d", co[1::2])


def key_frames(fcurves, frame_range=None):
    """Sorted union of the key frames of several F-curves (None entries skipped), merged within
    FRAME_EPS (a frame closer than that to the previous kept one is dropped), optionally only
    those inside frame_range (inclusive, within FRAME_EPS)."""
    frames = array("d")
    for fc in fcurves:
        if fc is not None:
            frames.extend(read_keys(fc)[0])
    frames = sorted(frames)
    if frame_range is not None:
        lo, hi = frame_range
        frames = frames[bisect.bisect_left(frames, lo - FRAME_EPS):bisect.bisect_right(frames, hi + FRAME_EPS)]
    if not frames:
        return []
    out = [frames[0]]
    for f in frames[1:]:  # merging needs the last kept frame: a loop over (few) source keys
        if f - out[-1] >= FRAME_EPS:
            out.append(f)
    return out


def _check_finite(func, name, values):
    if not all(map(math.isfinite, values)):  # C-level loop
        raise ValueError(_fname(func) + "%s contains NaN or infinity" % name)


def _frames_and_range(func, frames, frame_range):
    frames = array("d", frames)
    _check_finite(func, "frames", frames)
    if len(frames) > 1 and min(map(operator.sub, frames[1:], frames[:-1])) < FRAME_EPS:
        k = next(i for i in range(len(frames) - 1) if not frames[i + 1] - frames[i] >= FRAME_EPS)
        raise ValueError(_fname(func) + "frames must be strictly increasing (by at least "
                         "FRAME_EPS = %g), got %r then %r" % (FRAME_EPS, frames[k], frames[k + 1]))
    if frame_range is None:
        if not frames:
            raise ValueError(_fname(func) + "no frames and no frame_range")
        lo, hi = frames[0], frames[-1]
    else:
        try:
            lo, hi = (float(x) for x in frame_range)
        except (TypeError, ValueError):
            raise TypeError(_fname(func) + "frame_range must be two numbers, got %r" % (frame_range,))
        if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
            raise ValueError(_fname(func) + "frame_range must be finite with start <= end, got %r"
                             % (frame_range,))
        if frames and (frames[0] < lo - FRAME_EPS or frames[-1] > hi + FRAME_EPS):
            raise ValueError(_fname(func) + "frames [%g, %g] fall outside frame_range [%g, %g]"
                             % (frames[0], frames[-1], lo, hi))
    return frames, lo, hi


def _enum_values(prop_name):
    items = bpy.types.Keyframe.bl_rna.properties[prop_name].enum_items
    return {i.identifier: i.value for i in items}


def _get(kp, attr, n, width, typecode):
    out = array(typecode, bytes(array(typecode).itemsize * n * width))
    if n:
        kp.foreach_get(attr, out)
    return out


def _take(arr, width, idx):
    """Rows idx (a list of row numbers) of a flat array with `width` values per row."""
    out = array(arr.typecode, bytes(arr.itemsize * width * len(idx)))
    if len(idx) == 1:
        out[:] = arr[width * idx[0]:width * idx[0] + width]
    elif idx:
        for c in range(width):
            out[c::width] = array(arr.typecode, operator.itemgetter(*idx)(arr[c::width]))
    return out


# What _replace_one writes per key besides co and the handles: (attribute, typecode, width).
# interpolation / easing / type are enums, which foreach_get/set pass as their integer values.
_BULK_ATTRS = (("interpolation", "i", 1), ("easing", "i", 1), ("type", "i", 1),
               ("back", "f", 1), ("amplitude", "f", 1), ("period", "f", 1),
               ("select_control_point", "b", 1), ("select_left_handle", "b", 1),
               ("select_right_handle", "b", 1))


def _new_key_values(attr, ipo_value):
    if attr == "interpolation":
        return ipo_value
    if attr.startswith("select_"):
        return 1  # new keys selected, as keyframe_insert leaves them
    return _NEW_KEY[attr]


def _replace_one(fc, frames, column, lo, hi, ipo_value, co=None):
    """Delete fc's keys inside [lo, hi] (within FRAME_EPS), insert (frames, column), and
    restore every kept key exactly (see replace_keys).

    Two layouts, both ending sorted [kept before the range][new keys][kept after the range]:
    - rebuild: clear the curve and add all keys in that order, kept ones copied from bulk reads
      of every attribute. Added keys come with auto-clamped handle types (Blender's
      ED_keyframes_add), so only kept keys of another handle type are set per key (after one
      read per kept key).
    - in place (sorted curve only): the range's old keys become the new ones; their handle types
      are reset per key and any surplus is removed per key. Used only when that touches fewer
      keys than a rebuild and when nothing must move: fc.update() sorts with a bubble sort, and a
      key added at the end that belongs before k later keys costs k passes over the curve.
    A first bake or a whole-range rebake therefore touches no key in Python at all.
    co: the curve's current keys (_read_co), if the caller has read them already.
    """
    kp = fc.keyframe_points
    if co is None:
        co = _read_co(fc)
    n_old, n_new = len(co) // 2, len(frames)
    lo_e, hi_e = lo - FRAME_EPS, hi + FRAME_EPS
    order = None
    if n_old:
        old_frames = co[0::2]
        if _is_sorted(old_frames):
            sorted_frames = old_frames
        else:
            order = sorted(range(n_old), key=old_frames.__getitem__)  # stable: ties keep order
            sorted_frames = array("f", operator.itemgetter(*order)(old_frames)) if n_old > 1 else old_frames
        a = bisect.bisect_left(sorted_frames, lo_e)    # first key at or after lo - FRAME_EPS
        b = bisect.bisect_right(sorted_frames, hi_e)   # first key after hi + FRAME_EPS
    else:
        a = b = 0
    m = b - a                      # old keys inside the range
    kept = n_old - m
    n_after = n_old - b
    total = kept + n_new
    in_place = order is None and m < kept and (n_new <= m or n_after == 0)

    if kept:
        hl = _get(kp, "handle_left", n_old, 2, "f")
        hr = _get(kp, "handle_right", n_old, 2, "f")
        if order is None:
            before_hl, after_hl = hl[:2 * a], hl[2 * b:]
            before_hr, after_hr = hr[:2 * a], hr[2 * b:]
        else:
            kidx = order[:a] + order[b:]
            khl, khr = _take(hl, 2, kidx), _take(hr, 2, kidx)
            before_hl, after_hl = khl[:2 * a], khl[2 * a:]
            before_hr, after_hr = khr[:2 * a], khr[2 * a:]

    if in_place:
        reuse = min(m, n_new)
        # Reused slots: the new keys' handle types (an old key of the range may have had others).
        auto = _NEW_KEY_NAMES["handle_type"]
        slots = list(map(kp.__getitem__, range(a, a + reuse)))
        for attr in ("handle_left_type", "handle_right_type"):
            list(map(setattr, slots, itertools.repeat(attr, reuse), itertools.repeat(auto, reuse)))
        del slots
        for i in range(b - 1, a + reuse - 1, -1):  # the surplus, back to front: indices stay valid
            kp.remove(kp[i], fast=True)            # fast: no handle recalculation per removal
        if n_new > reuse:                          # n_after == 0 here: added at the end, in order
            kp.add(n_new - reuse)
        # The layout now: old rows [0, a), the n_new slots, old rows [b, n_old). In float32,
        # converting only the new block (here n_new < kept).
        block = array("f", bytes(8 * n_new))
        block[0::2] = array("f", frames.tolist())
        block[1::2] = array("f", column.tolist())
        kp.foreach_set("co", co[:2 * a] + block + co[2 * b:])
        span = slice(a, a + n_new)
        for attr, tc, _w in _BULK_ATTRS:
            arr = _get(kp, attr, total, 1, tc)
            new = array(tc, [_new_key_values(attr, ipo_value)]) * n_new
            if arr[span] != new:  # a re-bake's slots usually hold these values already
                arr[span] = new
                kp.foreach_set(attr, arr)
    else:
        if kept:
            # Everything of the kept keys, read before the curve is cleared.
            kidx = list(range(a)) + list(range(b, n_old)) if order is None else order[:a] + order[b:]
            old = {attr: _get(kp, attr, n_old, w, tc) for attr, tc, w in _BULK_ATTRS}
            # Handle types, one RNA read per kept key (no raw access); map() keeps it in C.
            kkeys = list(map(kp.__getitem__, kidx))
            ltypes = list(map(operator.attrgetter("handle_left_type"), kkeys))
            rtypes = list(map(operator.attrgetter("handle_right_type"), kkeys))
            del kkeys  # they point into the array that clear() frees
            kco = co if order is None else _take(co, 2, order)
        if n_old:
            kp.clear()
        if total:
            kp.add(total)
        # In double: RNA rounds to float32 as it stores (as array('f') would), and building the
        # new block from the caller's doubles needs no conversion pass in Python.
        arr = array("d", bytes(16 * total))
        if kept:
            arr[:2 * a] = array("d", kco[:2 * a].tolist())
            arr[2 * (a + n_new):] = array("d", kco[2 * b:].tolist())
        arr[2 * a:2 * (a + n_new):2] = frames
        arr[2 * a + 1:2 * (a + n_new):2] = column
        kp.foreach_set("co", arr)
        if kept:
            kp.foreach_set("handle_left", before_hl + array("f", bytes(8 * n_new)) + after_hl)
            kp.foreach_set("handle_right", before_hr + array("f", bytes(8 * n_new)) + after_hr)
        for attr, tc, w in _BULK_ATTRS:
            value = _new_key_values(attr, ipo_value)
            if not kept and value == _ADDED_KEY[attr]:
                continue  # keyframe_points.add already gave every key this value
            new = array(tc, [value]) * n_new
            if kept:
                src = old[attr] if order is None else _take(old[attr], 1, order)
                new = src[:a] + new + src[b:]
            kp.foreach_set(attr, new)
        if kept:
            # Kept keys sit at rows 0..a-1 and a+n_new..total-1 of the new layout.
            # Added keys are auto-clamped; set the kept keys of other types (usually few).
            auto = _NEW_KEY_NAMES["handle_type"]
            for i in itertools.compress(range(kept), map(operator.or_, map(operator.ne, ltypes, itertools.repeat(auto)),
                                                         map(operator.ne, rtypes, itertools.repeat(auto)))):
                k = kp[i if i < a else i + n_new]
                k.handle_left_type, k.handle_right_type = ltypes[i], rtypes[i]
    # Recalculates auto handles (the new keys' and their neighbours'); the keys are already in
    # order, so its sort moves nothing.
    fc.update()
    # Kept keys get their handles back exactly: a key outside the range keeps its shape even when
    # Blender's auto-handle recalculation moved it because a neighbour changed.
    if kept:
        nhl = _get(kp, "handle_left", total, 2, "f")
        nhr = _get(kp, "handle_right", total, 2, "f")
        nhl[:2 * a], nhl[2 * (a + n_new):] = before_hl, after_hl
        nhr[:2 * a], nhr[2 * (a + n_new):] = before_hr, after_hr
        kp.foreach_set("handle_left", nhl)
        kp.foreach_set("handle_right", nhr)


def replace_keys(fcurves, frames, values, count, frame_range=None, interpolation="LINEAR"):
    """Replace the keys of a channel group inside a frame range, in bulk.

    For each F-curve i (i < count): delete its keys whose frame lies inside frame_range
    (inclusive, within FRAME_EPS; default [min(frames), max(frames)]), then insert one key per
    frame with value values[k*count + i] and the given interpolation. Keys outside the range are
    kept exactly as they were: frame, value, handle types and positions, interpolation, easing,
    elastic/back settings and key type. (Blender's auto-handle recalculation after the insert is
    undone for them; the new keys get Blender's auto-clamped handles.)

    frames must be strictly increasing and inside frame_range; values flat, len = n*count, finite.
    Frames and values are stored by Blender as float32. An empty `frames` with a frame_range just
    deletes the range.
    """
    func = "replace_keys"
    if not isinstance(count, int) or count < 1:
        raise ValueError(_fname(func) + "count must be a positive int, got %r" % (count,))
    fcurves = list(fcurves)
    if len(fcurves) != count or any(fc is None for fc in fcurves):
        raise ValueError(_fname(func) + "need %d F-curves (none missing), got %d"
                         % (count, len(fcurves)))
    frames, lo, hi = _frames_and_range(func, frames, frame_range)
    try:
        values = array("d", values)
    except TypeError:
        raise TypeError(_fname(func) + "values must be a flat sequence of floats")
    n = len(frames)
    if len(values) != n * count:
        raise ValueError(_fname(func) + "values has %d entries, expected %d frames x %d = %d"
                         % (len(values), n, count, n * count))
    _check_finite(func, "values", values)
    _replace_validated(fcurves, frames, values, count, lo, hi, interpolation)


def _replace_validated(fcurves, frames, values, count, lo, hi, interpolation, cos=None):
    """replace_keys after its checks (frames increasing inside [lo, hi], values n*count).
    cos: per curve its current keys (_read_co) if already read, else None."""
    ipo_value = _enum_value("interpolation", interpolation)
    _init_new_key_defaults()
    # _replace_one slices these into array('d') rows: any other buffer is copied once here.
    if not (isinstance(frames, array) and frames.typecode == "d"):
        frames = array("d", frames)
    if not (isinstance(values, array) and values.typecode == "d"):
        values = array("d", values)
    for i, fc in enumerate(fcurves):
        _replace_one(fc, frames, values[i::count], lo, hi, ipo_value,
                     cos[i] if cos is not None else None)


# --------------------------------------------------------------------------------------------
# Rotation conversions (all math through _marey)
# --------------------------------------------------------------------------------------------

# Blender stores a pose bone's rotation_euler by axis, (x, y, z), whatever its order, and so does
# _marey (marey.h): Euler values pass between the two unchanged.
def euler_track_to_quats(values, order):
    """Blender Euler values (flat n*3, x y z) in `order` -> n*4 sign-continuous quaternions."""
    return _marey.euler_track_to_quat(values, order)


def _snap_to_lock(b):
    """The gimbal-lock value of a Tait-Bryan middle angle b (pi/2 + m pi) nearest to b."""
    return math.pi / 2 + math.pi * round((b - math.pi / 2) / math.pi)


def quats_to_euler_track(quats, order, compat=None):
    """n*4 quaternions -> Blender Euler values (flat n*3, x y z) in `order`, each triple
    compatible with the previous one (the first with `compat`, Blender x y z, if given).

    Near gimbal lock: a rotation whose middle angle is within GIMBAL_SNAP of the lock is treated
    as locked, so its outer angles are split from the previous frame's (no flip) instead of being
    fixed by float32 noise (see GIMBAL_SNAP)."""
    q = array("d", quats)
    n = len(q) // 4
    c = tuple(compat) if compat is not None else None
    mid = "XYZ".index(order[1])  # the middle letter's angle, stored by axis
    out = array("d")
    start = 0
    while start < n:
        seg = _marey.quat_track_to_euler(q[4 * start:], order, compat=c)
        # The first frame at the lock (|cos middle| < GIMBAL_SNAP), searched in C.
        k = next(itertools.compress(itertools.count(), map(GIMBAL_SNAP.__gt__, map(abs, map(math.cos, seg[mid::3])))),
                 None)
        if k is None:
            out.extend(seg)
            break
        out.extend(seg[:3 * k])
        e = list(seg[3 * k:3 * k + 3])
        e[mid] = _snap_to_lock(e[mid])
        prev = tuple(out[-3:]) if len(out) else c
        if prev is not None:
            # Exactly in lock now: marey's compatible conversion splits the determined sum or
            # difference of the outer angles from the previous triple.
            e = list(_marey.quat_to_euler(_marey.euler_to_quat(e, order), order, compat=prev))
        out.extend(e)
        c = tuple(e)
        start += k + 1
    return out


def _normalized_quats(q):
    """n*4 -> n*4 unit quaternions, as Blender normalizes a bone's quaternion before use; a zero
    quaternion reads as the identity, as in Blender's normalize_qt."""
    out = array("d", q)
    for k in range(0, len(out), 4):
        try:
            out[k:k + 4] = array("d", _marey.quat_normalize(out[k:k + 4]))
        except ValueError:
            out[k:k + 4] = array("d", (1.0, 0.0, 0.0, 0.0))
    return out


def _axis_angle_to_quats(aa):
    """n*4 Blender axis-angle (angle, x, y, z) -> n*4 quaternions; a zero axis is the identity,
    as in Blender's axis_angle_to_quat."""
    out = array("d", bytes(8 * len(aa)))
    for k in range(0, len(aa), 4):
        try:
            out[k:k + 4] = array("d", _marey.axis_angle_to_quat(aa[k + 1:k + 4], aa[k]))
        except ValueError:
            out[k:k + 4] = array("d", (1.0, 0.0, 0.0, 0.0))
    return out


def _quats_to_axis_angle(q, seed=None):
    """n*4 sign-continuous unit quaternions -> n*4 Blender axis-angle (angle, x, y, z), continuous.

    (theta, n), (-theta, -n) and (theta +- 2pi, n) are the same rotation; each frame takes the
    representative closest (4-D distance) to the previous frame's, so the curves have no jumps.
    """
    out = array("d", bytes(8 * len(q)))
    prev = tuple(seed) if seed is not None else None
    for k in range(0, len(q), 4):
        axis, angle = _marey.quat_to_axis_angle(q[k:k + 4])
        if prev is not None and math.sqrt(1.0 - min(1.0, q[k] * q[k])) < AXIS_EPS:
            axis = prev[1:4]  # zero rotation: any axis; keep the previous one
        cands = []
        for sgn in (1.0, -1.0):
            a0 = sgn * angle
            ax = tuple(sgn * c for c in axis)
            base = a0
            if prev is not None:
                base = a0 + 2.0 * math.pi * round((prev[0] - a0) / (2.0 * math.pi))
            cands.append((base,) + ax)
        if prev is None:
            best = cands[0]
        else:
            best = min(cands, key=lambda c: sum((c[j] - prev[j]) ** 2 for j in range(4)))
        out[k:k + 4] = array("d", best)
        prev = best
    return out


def _to_quats(values, mode):
    """Flat channel values of `mode` -> n*4 sign-continuous unit quaternions."""
    if mode == "QUATERNION":
        q = _normalized_quats(values)
    elif mode == "AXIS_ANGLE":
        q = _axis_angle_to_quats(values)
    else:
        return euler_track_to_quats(values, mode)
    return _marey.quat_make_continuous(q)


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
    """The bone's existing F-curves of `mode`'s channels (None where missing; all None without
    an action)."""
    prop, count = rotation_prop(mode)
    action = obj.animation_data.action if obj.animation_data else None
    if action is None:
        return [None] * count
    return channel_fcurves(action, bone_path(pb.name, prop), count, create=False)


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


# |q| within this of 1 counts as unit: MR_UNIT_EPS of marey.h, the same "unit" everywhere.
UNIT_EPS = 1e-5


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
    try:
        q = array("d", quats)
    except TypeError:
        raise TypeError(_fname(func) + "quats must be a flat sequence of floats")
    n = len(frames)
    if len(q) != 4 * n:
        raise ValueError(_fname(func) + "quats has %d entries, expected 4 x %d frames" % (len(q), n))
    _check_finite(func, "quats", q)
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
        seeded = (_normalized_quats(anchor) if anchor is not None else array("d")) + q
        values = _marey.quat_make_continuous(seeded)[len(seeded) - 4 * n:]
    elif mode == "AXIS_ANGLE":
        qc = _marey.quat_make_continuous(q)
        if anchor is not None:
            # Continue the quaternion sign of the anchor too, so the angle does not jump by 2pi.
            aq = _axis_angle_to_quats(anchor)
            if _marey.quat_dot(aq, qc[0:4]) < 0.0:
                qc = array("d", (-x for x in qc))
        values = _quats_to_axis_angle(qc, seed=anchor)
    else:
        compat = tuple(anchor) if anchor is not None else tuple(pb.rotation_euler)
        values = quats_to_euler_track(q, mode, compat=compat)

    action = ensure_action(obj)
    path = bone_path(bone_name, prop)
    if any(fc is None for fc in fcs):
        fcs = channel_fcurves(action, path, count, group=bone_name, create=True)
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
    return _to_quats(values, mode)


# --------------------------------------------------------------------------------------------
# Snapshots (tests: "nothing else changed")
# --------------------------------------------------------------------------------------------

def _plain(v):
    if isinstance(v, (str, int, float, bool)) or v is None:
        return v
    try:
        return tuple(v)
    except TypeError:
        return v


def snapshot(action):
    """Every F-curve of the action: {(data_path, index): {'group', settings..., 'modifiers',
    'keys': [per key a dict of _KEY_ATTRS]}}. Values as Blender stores them (float32 widened),
    so two snapshots compare exactly with ==."""
    out = {}
    if action is None:
        return out
    for fc in action.fcurves:
        entry = {"group": fc.group.name if fc.group else None}
        for a in _FCURVE_ATTRS:
            entry[a] = _plain(getattr(fc, a))
        entry["modifiers"] = [
            (m.type, m.mute, m.active, m.influence, m.use_influence, m.use_restricted_range,
             m.frame_start, m.frame_end)
            for m in fc.modifiers]
        entry["keys"] = [{a: _plain(getattr(k, a)) for a in _KEY_ATTRS} for k in fc.keyframe_points]
        out[(fc.data_path, fc.array_index)] = entry
    return out


# --------------------------------------------------------------------------------------------
# Transactions: a write that fails half way leaves nothing changed
# --------------------------------------------------------------------------------------------
#
# An operator that returns CANCELLED pushes no undo step, so a bake or rebake whose write fails
# after some bones were written would leave the user no way back. Before writing, the operator
# records here exactly what the write may change; on any exception it calls restore().
#
# Keys are recorded in bulk (one foreach_get per attribute per curve, as the write itself reads
# them), except their handle types, which RNA gives no raw access to (see "Bulk key I/O"). For
# those, when the action holds few keys besides the recorded curves' (at most COPY_RATIO times
# theirs), the transaction keeps a copy of the whole action (Action.copy(): Blender duplicates
# the key arrays in C, ~0.01 us a key measured in Blender 3.4) and reads the types from it only
# if it has to restore; otherwise (a large action of which few curves are written: the copy
# would cost more than it saves, in time and memory) it reads them per key now, with map() over
# C callables (~0.66 us a key). A first bake (no curves yet) records nothing per key at all.

# Copy the action for the handle types while its keys number at most this many times the
# recorded curves' keys: per-key reads cost ~66 times a copied key (figures above), so 4 keeps the
# copy several times cheaper where it is used and bounds its memory to 4 times what is written.
COPY_RATIO = 4

# Per-key attributes foreach_get / foreach_set can move, as (attribute, typecode, width). The
# handles come last on restore: setting handle types recalculates them.
_TXN_ATTRS = (("co", "f", 2),) + _BULK_ATTRS + (("handle_left", "f", 2), ("handle_right", "f", 2))


class Transaction:
    """What a write to armature `obj` may change, recorded before it, put back by restore().

    Record with channel() (an F-curve channel group that may be replaced or created), bone()
    (a pose bone's rotation_mode and rotation values: setting rotation_mode converts them),
    constraints() (mute flags) and id_property() (a custom property of an ID). The object's
    animation data and action assignment are recorded at construction: restore() removes an
    action or animation data the write created. Then run the write inside `with transaction:`
    (entering completes the record; an exception in the block restores everything and is
    raised on; leaving drops the record):

        txn = Transaction(obj); txn.bone_rotation(pb, mode)
        with txn:
            write_bone_rotation(obj, pb.name, frames, quats, mode=mode)
    """

    def __init__(self, obj):
        self.obj = obj
        ad = obj.animation_data
        self._had_animation_data = ad is not None
        self._action = ad.action if ad is not None else None
        self._groups = set(g.name for g in self._action.groups) if self._action is not None else set()
        self._curves = {}     # (data_path, index) -> recorded keys, or None: did not exist
        self._bones = {}      # bone name -> (rotation_mode, quaternion, euler, axis-angle)
        self._mutes = {}      # id(constraint) -> (constraint, mute)
        self._props = {}      # (ID, key) -> value, or _MISSING
        self._copy = None     # a copy of the action holding the keys' handle types, or None
        self._entered = False

    def channel(self, data_path, count):
        if self._entered:
            raise RuntimeError("Transaction.channel(): record everything before entering the block")
        action = self._action
        for i in range(count):
            if (data_path, i) in self._curves:
                continue
            fc = action.fcurves.find(data_path, index=i) if action is not None else None
            self._curves[(data_path, i)] = None if fc is None else {"fcurve": fc,
                                                                    "n": len(fc.keyframe_points)}

    def bone_rotation(self, pb, mode):
        """The channels of `mode` of pose bone pb and its rotation state."""
        self.channel(bone_path(pb.name, rotation_prop(mode)[0]), rotation_prop(mode)[1])
        self.bone(pb)

    def bone(self, pb):
        if pb.name not in self._bones:
            self._bones[pb.name] = (pb.rotation_mode, tuple(pb.rotation_quaternion),
                                    tuple(pb.rotation_euler), tuple(pb.rotation_axis_angle))

    def constraints(self, constraints):
        for con in constraints:
            self._mutes.setdefault(id(con), (con, con.mute))

    def id_property(self, idb, key):
        if (idb, key) not in self._props:
            self._props[(idb, key)] = _plain_prop(idb.get(key, _MISSING))

    def restore(self):
        """Put back everything recorded, exactly (inside the with block: the record is complete
        from its start). Raises the first error met (after trying the rest), so a failed restore
        is never silent."""
        if not self._entered:
            raise RuntimeError("Transaction.restore(): use the transaction as a with block")
        errors = []

        def attempt(func, *args):
            try:
                func(*args)
            except Exception as err:  # keep restoring the rest, report the first failure
                errors.append(err)

        obj = self.obj
        ad = obj.animation_data
        action = ad.action if ad is not None else None
        for (path, index), rec in self._curves.items():
            fc = action.fcurves.find(path, index=index) if action is not None else None
            if rec is None:
                if fc is not None and _same(action, self._action):
                    attempt(action.fcurves.remove, fc)
            elif fc is not None:
                if "co" not in rec and rec["n"]:  # kept in the copy: read them now
                    rec.update(_record_keys(self._copy.fcurves.find(path, index=index)))
                attempt(_restore_keys, fc, rec)
            else:
                errors.append(RuntimeError("F-curve %s[%d] disappeared during the write" % (path, index)))
        if action is not None and _same(action, self._action):
            for g in list(action.groups):
                if g.name not in self._groups and not g.channels:
                    attempt(action.groups.remove, g)
        for name, (mode, q, e, aa) in self._bones.items():
            pb = obj.pose.bones.get(name)
            if pb is not None:
                def put(pb=pb, mode=mode, q=q, e=e, aa=aa):
                    pb.rotation_mode = mode  # converts the values: they are set after it
                    pb.rotation_quaternion, pb.rotation_euler, pb.rotation_axis_angle = q, e, aa
                attempt(put)
        for con, mute in self._mutes.values():
            if con.mute != mute:
                attempt(setattr, con, "mute", mute)
        for (idb, key), value in self._props.items():
            if value is _MISSING:
                if key in idb:
                    attempt(idb.pop, key)
            else:
                attempt(idb.__setitem__, key, value)
        if ad is not None and not _same(action, self._action):
            # The write assigned an action (ensure_action): take it back, and drop it if the
            # write created it (no other user).
            def unassign():
                ad.action = self._action
                if action is not None and action.users == 0:
                    bpy.data.actions.remove(action)
            attempt(unassign)
        if ad is not None and not self._had_animation_data:
            attempt(obj.animation_data_clear)
        if errors:
            raise errors[0]

    def __enter__(self):
        """Complete the record (the keys' handle types, see COPY_RATIO) as the write begins."""
        recorded = [rec for rec in self._curves.values() if rec is not None and rec["n"]]
        owned = sum(rec["n"] for rec in recorded)
        if owned:
            total = sum(len(fc.keyframe_points) for fc in self._action.fcurves)
            if total <= COPY_RATIO * owned:
                self._copy = self._action.copy()  # the keys are read from it if restore() runs
            else:
                for rec in recorded:
                    rec.update(_record_keys(rec["fcurve"]))
        self._entered = True
        return self

    def __exit__(self, exc_type, exc, tb):
        try:
            if exc_type is not None:
                try:
                    self.restore()
                except Exception as err:
                    # both said: what failed, and that the state could not be fully put back
                    raise RuntimeError("%s: %s; restoring what it had changed failed too: %s: %s"
                                       % (exc_type.__name__, exc, type(err).__name__, err)) from exc
        finally:
            if self._copy is not None:
                bpy.data.actions.remove(self._copy)
                self._copy = None
        return False


_MISSING = object()


def _same(a, b):
    """Two IDs (or None) are the same datablock (bpy wrappers compare by pointer with ==)."""
    return a is None and b is None or a is not None and b is not None and a == b


def _plain_prop(v):
    """An ID property's value as plain Python (IDPropertyArray / Group are views into the ID)."""
    if hasattr(v, "to_list"):
        return v.to_list()
    if hasattr(v, "to_dict"):
        return v.to_dict()
    return v


def _record_keys(fc):
    kp = fc.keyframe_points
    n = len(kp)
    rec = {"n": n}
    for attr, tc, w in _TXN_ATTRS:
        rec[attr] = _get(kp, attr, n, w, tc)
    rec["handle_types"] = list(map(_HANDLE_TYPES, kp))
    return rec


# (left, right) per key; one attrgetter pass straight over the collection is the fastest per-key
# read measured in Blender 3.4 (0.66 us a key, against 0.95 through a list of the keys).
_HANDLE_TYPES = operator.attrgetter("handle_left_type", "handle_right_type")


def _restore_keys(fc, rec):
    """fc's keys exactly as _record_keys found them (same order, even an unsorted one)."""
    kp = fc.keyframe_points
    n = rec["n"]
    if n and len(rec["co"]) != 2 * n:  # the copy must hold what the curve held
        raise RuntimeError("the record of %s[%d] has %d keys, expected %d"
                           % (fc.data_path, fc.array_index, len(rec["co"]) // 2, n))
    if len(kp):
        kp.clear()
    if not n:
        return
    kp.add(n)
    kp.foreach_set("co", rec["co"])
    # Added keys are auto-clamped (ED_keyframes_add): set the others, one RNA write per key.
    auto = _NEW_KEY_NAMES["handle_type"]
    for i, (lt, rt) in enumerate(rec["handle_types"]):  # the failure path only: a loop is fine
        if lt != auto or rt != auto:
            k = kp[i]
            k.handle_left_type, k.handle_right_type = lt, rt
    for attr, _tc, _w in _TXN_ATTRS[1:]:
        kp.foreach_set(attr, rec[attr])
