# SPDX-License-Identifier: GPL-3.0-or-later
"""The write transaction: a bake or rebake write that fails half way leaves nothing changed.

An operator that returns CANCELLED pushes no undo step, so a bake or rebake whose write fails
after some bones were written would leave the user no way back. Before writing, the operator
records here exactly what the write may change; on any exception restore() puts it back: the
recorded curves' keys exactly, curves and groups the write created removed, bones' rotation
modes and values, constraint mutes, ID properties, and the animation assignment (anim.py: the
action, and from Blender 4.4 the slot assignment, the slots, channelbags and actions the write
created are removed).
"""
import operator

import bpy

from . import anim
from .bone_rotation import rotation_prop
from .fcurves import _BULK_ATTRS, _NEW_KEY_NAMES, _get, bone_path

__all__ = ("COPY_RATIO", "Transaction")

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
    constraints() (mute flags), drivers() (driver F-curves' mute flags) and id_property() (a
    custom property of an ID). The object's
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
        self._assignment = anim.assignment(obj)
        self._action = anim.action_of(obj)
        self._channels = anim.channels(obj)
        self._curves = {}     # (data_path, index) -> recorded keys, or None: did not exist
        self._bones = {}      # bone name -> (rotation_mode, quaternion, euler, axis-angle)
        self._mutes = {}      # id(constraint) -> (constraint, mute)
        self._props = {}      # (ID, key) -> value, or _MISSING
        self._copy = None     # a copy of the action holding the keys' handle types, or None
        self._entered = False

    def channel(self, data_path, count):
        if self._entered:
            raise RuntimeError("Transaction.channel(): record everything before entering the block")
        ch = self._channels
        for i in range(count):
            if (data_path, i) in self._curves:
                continue
            fc = ch.find(data_path, i) if ch is not None else None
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

    def drivers(self, fcurves):
        """The mute flags of driver F-curves (restored like constraints' mute flags)."""
        self.constraints(fcurves)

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
        ch = anim.channels(obj)
        same = ch is not None and anim.same(ch.action, self._action)
        for (path, index), rec in self._curves.items():
            fc = ch.find(path, index) if ch is not None else None
            if rec is None:
                if fc is not None and same:
                    attempt(ch.remove, fc)
            elif fc is not None:
                if "co" not in rec and rec["n"]:  # kept in the copy: read them now
                    rec.update(_record_keys(self._channels.in_copy(self._copy).find(path, index)))
                attempt(_restore_keys, fc, rec)
            else:
                errors.append(RuntimeError("F-curve %s[%d] disappeared during the write" % (path, index)))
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
        # Last: the groups, slot, channelbag and action the write created (anim.py).
        self._assignment.restore(attempt)
        if errors:
            raise errors[0]

    def __enter__(self):
        """Complete the record (the keys' handle types, see COPY_RATIO) as the write begins."""
        recorded = [rec for rec in self._curves.values() if rec is not None and rec["n"]]
        owned = sum(rec["n"] for rec in recorded)
        if owned:
            total = sum(len(fc.keyframe_points) for fc in self._channels.fcurves)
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
