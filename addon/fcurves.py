# SPDX-License-Identifier: GPL-3.0-or-later
"""F-curve I/O in bulk: read keys, replace keys in a frame range, channel ownership.

The one place where marey writes keys. Its promise is "nothing lost": a bake or a rebake writes
only the channels and frames it owns and keeps everything else of the user's animation as it
was (other bones, location / scale / custom-property curves, keys outside the written range with
their handles, interpolation and easing, F-curve modifiers and settings). Re-writing a range
replaces exactly the keys inside that range.

Writes are bulk (``keyframe_points.add(n)`` + ``foreach_set``), as Blender's own importers do.
Curves are found and created through anim.py (the object's action, or from Blender 4.4 its slot's
channelbag): nothing here depends on the Blender version. Everything edits data through RNA
only, so it works inside an operator with the UNDO flag.

Blender stores keyframe frames and values in float32: whatever is written comes back rounded to
float32 (about 6e-8 relative), which the callers' continuity checks must allow for.

Conventions: frames are floats; values are flat sequences (``array('d')`` or any sequence of
floats), row i = frame i.
"""
import bisect
import functools
import itertools
import math
import operator
import types
from array import array

import bpy

from . import _marey, anim

__all__ = ("FRAME_EPS", "bone_path", "channel_fcurves", "replace_keys", "fill_keys", "read_keys",
           "key_frames")

# Two keys closer than this (in frames) are "at the same frame". Blender uses the same threshold
# (BEZT_BINARYSEARCH_THRESH, 0.01) when it decides whether an inserted key replaces an existing
# one; it is far above float32's rounding of frame numbers (ulp 0.002 at frame 16384) and far below
# any sensible sub-frame step.
FRAME_EPS = 0.01


# What a written key gets, as a key inserted by Blender's UI / keyframe_insert gets it
# (insert_vert_fcurve: auto-clamped handles, automatic easing, the back / elastic defaults
# 1.70158, 0.8, 4.1, type KEYFRAME). Enum names here; their integer values for foreach_set come
# from RNA (_key_defaults).
_NEW_KEY_NAMES = {"handle_type": "AUTO_CLAMPED", "easing": "AUTO", "type": "KEYFRAME"}
_NEW_KEY_FLOATS = {"back": 1.70158, "amplitude": 0.8, "period": 4.1}
# What keyframe_points.add(n) gives each new key (ED_keyframes_add: zeroed, then selected,
# BEZIER, auto-clamped handles; easing 0 = AUTO, type 0 = KEYFRAME, back / amplitude / period 0).
# A value equal to these needs no foreach_set after a fresh add.
_ADDED_KEY_PLAIN = {"back": 0.0, "amplitude": 0.0, "period": 0.0, "select_control_point": 1,
                    "select_left_handle": 1, "select_right_handle": 1}


@functools.lru_cache(maxsize=None)
def _key_defaults():
    """(new key, added key): per attribute the value a written key gets and the one
    keyframe_points.add gives, enums as the integers foreach_set takes. Read-only mappings
    computed once from RNA (Blender's enum values do not change while it runs)."""
    new = dict(_NEW_KEY_FLOATS, easing=_enum_values("easing")[_NEW_KEY_NAMES["easing"]],
               type=_enum_values("type")[_NEW_KEY_NAMES["type"]])
    added = dict(_ADDED_KEY_PLAIN, easing=_enum_values("easing")["AUTO"],
                 type=_enum_values("type")["KEYFRAME"],
                 interpolation=_enum_values("interpolation")["BEZIER"])
    return types.MappingProxyType(new), types.MappingProxyType(added)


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


def channel_fcurves(obj, data_path, count, group=None, create=True):
    """obj's F-curves of data_path for indices 0..count-1; None where missing and not create.

    create: the curves are made where missing (with obj's action and, from 4.4, its slot: see
    anim.ensure_channels), in the action group `group` (created if absent), as keyframing does;
    an existing curve is returned as it is, wherever its group is.
    """
    if obj is None:
        raise ValueError(_fname("channel_fcurves") + "no object")
    if not isinstance(count, int) or count < 1:
        raise ValueError(_fname("channel_fcurves") + "count must be a positive int, got %r" % (count,))
    if create:
        ch = anim.ensure_channels(obj)
        return [ch.ensure(data_path, i, group) for i in range(count)]
    ch = anim.channels(obj)
    if ch is None:
        return [None] * count
    return [ch.find(data_path, i) for i in range(count)]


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
    if frame_range is not None:
        frames = _marey.merge_frames(frames, 0.0)  # sorted, for the range's bisection
        lo, hi = frame_range
        frames = frames[bisect.bisect_left(frames, lo - FRAME_EPS):bisect.bisect_right(frames, hi + FRAME_EPS)]
    return list(_marey.merge_frames(frames, FRAME_EPS))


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


def _flat_values(func, name, values, n, count):
    """values as an array('d') of n rows of count finite floats (else TypeError / ValueError
    whose message starts with func's name)."""
    try:
        values = array("d", values)
    except TypeError:
        raise TypeError(_fname(func) + "%s must be a flat sequence of floats" % name) from None
    if len(values) != n * count:
        raise ValueError(_fname(func) + "%s has %d entries, expected %d frames x %d = %d"
                         % (name, len(values), n, count, n * count))
    _check_finite(func, name, values)
    return values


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
    return _key_defaults()[0][attr]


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
            if not kept and value == _key_defaults()[1][attr]:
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
    values = _flat_values(func, "values", values, len(frames), count)
    _replace_validated(fcurves, frames, values, count, lo, hi, interpolation)


def _replace_validated(fcurves, frames, values, count, lo, hi, interpolation, cos=None):
    """replace_keys after its checks (frames increasing inside [lo, hi], values n*count).
    cos: per curve its current keys (_read_co) if already read, else None."""
    ipo_value = _enum_value("interpolation", interpolation)
    # _replace_one slices these into array('d') rows: any other buffer is copied once here.
    if not (isinstance(frames, array) and frames.typecode == "d"):
        frames = array("d", frames)
    if not (isinstance(values, array) and values.typecode == "d"):
        values = array("d", values)
    for i, fc in enumerate(fcurves):
        _replace_one(fc, frames, values[i::count], lo, hi, ipo_value,
                     cos[i] if cos is not None else None)


def fill_keys(fcurve, co, interpolation="LINEAR"):
    """The keys of a new, empty F-curve in bulk: co is flat (frame, value) pairs (array('d') or
    any float sequence), frames strictly increasing (not checked again: the importer's frames
    are). What replace_keys does for a curve without keys, minus its bookkeeping (what an import
    of thousands of curves pays per curve): keyframe_points.add, one foreach_set of co and one of
    the interpolation, fc.update() for the auto-clamped handles. ValueError for a curve that has
    keys, an odd length, NaN or infinity."""
    func = "fill_keys"
    kp = fcurve.keyframe_points
    if len(kp):
        raise ValueError(_fname(func) + "the F-curve %s[%d] already has keys"
                         % (fcurve.data_path, fcurve.array_index))
    if len(co) % 2:
        raise ValueError(_fname(func) + "co must hold (frame, value) pairs, got %d numbers" % len(co))
    # The sum is NaN or infinite when any value is (one C pass, ~20 times cheaper than testing
    # each); only then, or when finite values overflow the sum, is each value tested.
    if not math.isfinite(sum(co)):
        _check_finite(func, "co", co)
    n = len(co) // 2
    if not n:
        return
    kp.add(n)
    kp.foreach_set("co", co)
    value = _interpolation_value(interpolation)
    if value != _key_defaults()[1]["interpolation"]:
        kp.foreach_set("interpolation", array("i", [value]) * n)
    fcurve.update()


@functools.lru_cache(maxsize=None)
def _interpolation_value(name):
    """_enum_value("interpolation", name), looked up once per name (RNA's enum items do not
    change while Blender runs)."""
    return _enum_value("interpolation", name)
