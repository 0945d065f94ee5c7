# SPDX-License-Identifier: GPL-3.0-or-later
"""The one layer over Blender versions (3.4 -> 5.x): animation data, bone selection, preferences.

Nothing else in the add-on, its tests or its benches asks which Blender it runs in: they call
this module. Every difference is detected by feature (RNA properties and functions), not by
version number, so a backport or a later removal is followed without an edit here.

Animation data. Before 4.4 an object's animation is its action's F-curves (``action.fcurves``,
``action.groups``). From 4.4 on actions are *slotted*: an object is animated by the F-curves of
the channelbag of the slot it is assigned (``animation_data.action_slot``), inside the action's
layer/strip; an action assigned without a slot animates nothing, and one action may hold other
data-blocks' slots. 5.0 removed the legacy ``Action.fcurves`` / ``Action.groups`` proxies (which
in 4.4/4.5 only see the first slot). This module hides that behind one object, `Channels`: the
F-curves that animate ONE data-block, with the same calls in every version.

    ch = channels(obj)            # for reading: None when nothing animates obj
    ch = ensure_channels(obj)     # for writing: creates action / slot as needed (never
                                  # another data-block's slot of a shared action)
    fc = ch.find(data_path, index)            # or None
    fc = ch.ensure(data_path, index, group)   # find or create, in action group `group`
    ch.remove(fc); ch.fcurves; ch.group_names(); ch.remove_empty_groups(keep)
    for fc in fcurves(obj): ...
    strip_channels(nla_strip); slot_identifiers(action)

`assignment(obj)` records what a write may change in obj's animation assignment (animation
data, action, slot, the action's slots and layers); its `.restore()` puts that back and removes
what the write created. The write transaction (transaction.py) uses it.

Bone selection: `bone_selected(pose_bone)`, `select_bone(pose_bone, state)` (``Bone.select``
until 4.5, ``PoseBone.select`` from 5.0); `activate_only(obj, view_layer)` makes an object the
active and only selected one (in Object mode). Preferences: `add_script_directory(path)`.
"""
import bpy

__all__ = (
    "Channels", "channels", "ensure_channels", "fcurves", "strip_channels", "slot_identifiers",
    "action_of", "assignment", "same", "bone_selected", "select_bone", "activate_only",
    "add_script_directory",
    "new_group_socket", "modifier_input_values", "set_modifier_input",
)

# Slotted actions (4.4+): AnimData.action_slot exists.
_SLOTTED = "action_slot" in bpy.types.AnimData.bl_rna.properties
# Pose-bone selection (5.0+): PoseBone.select exists (Bone.select was removed).
_POSE_SELECT = "select" in bpy.types.PoseBone.bl_rna.properties


def _has_param(struct_name, func, param):
    struct = getattr(bpy.types, struct_name, None)
    if struct is None or func not in struct.bl_rna.functions:
        return False
    return param in struct.bl_rna.functions[func].parameters


# ActionChannelbagFCurves.new(..., group_name=) exists in 5.0+; before, the group is set after.
_NEW_WITH_GROUP_NAME = _SLOTTED and _has_param("ActionChannelbagFCurves", "new", "group_name")

if _SLOTTED:
    from bpy_extras import anim_utils as _anim_utils


def _channelbag(action, slot):
    """The channelbag of `slot` in `action`, or None (4.4+)."""
    if action is None or slot is None:
        return None
    get = getattr(_anim_utils, "action_get_channelbag_for_slot", None)
    if get is not None:
        return get(action, slot)
    for layer in action.layers:  # pragma: no cover (every slotted Blender has the helper)
        for strip in layer.strips:
            bag = strip.channelbag(slot)
            if bag is not None:
                return bag
    return None


def _ensure_channelbag(action, slot):
    """The channelbag of `slot`, creating the action's layer / keyframe strip / channelbag as
    needed (anim_utils.action_ensure_channelbag_for_slot in 5.0+, done by hand in 4.4/4.5)."""
    ensure = getattr(_anim_utils, "action_ensure_channelbag_for_slot", None)
    if ensure is not None:
        return ensure(action, slot)
    layer = action.layers[0] if len(action.layers) else action.layers.new("Layer")
    strip = layer.strips[0] if len(layer.strips) else layer.strips.new(type="KEYFRAME")
    return strip.channelbag(slot, ensure=True)


class Channels:
    """The F-curves that animate one data-block: its action's curves before 4.4, the channelbag
    of its assigned slot from 4.4 on.

    action: the action; slot: the slot (None before 4.4); fcurves: the curve collection
    (iterable, len(); empty while a slot has no channelbag yet). F-curves are created inside the
    slot's channelbag (made on first need), so the other slots of a shared action are never
    touched.
    """

    __slots__ = ("action", "slot", "_bag")

    def __init__(self, action, slot=None, bag=None):
        self.action = action
        self.slot = slot
        self._bag = action if not _SLOTTED else bag

    @property
    def fcurves(self):
        return self._bag.fcurves if self._bag is not None else ()

    @property
    def groups(self):
        return self._bag.groups if self._bag is not None else ()

    def find(self, data_path, index=0):
        """The F-curve of (data_path, index), or None."""
        if self._bag is None:
            return None
        return self._bag.fcurves.find(data_path, index=index)

    def ensure(self, data_path, index=0, group=None):
        """The F-curve of (data_path, index), created if missing (in action group `group`,
        created if absent, when given); an existing curve is returned as it is."""
        fc = self.find(data_path, index)
        if fc is not None:
            return fc
        if not _SLOTTED:
            if group:
                return self.action.fcurves.new(data_path, index=index, action_group=group)
            return self.action.fcurves.new(data_path, index=index)
        if self._bag is None:
            self._bag = _ensure_channelbag(self.action, self.slot)
        if group and _NEW_WITH_GROUP_NAME:
            return self._bag.fcurves.new(data_path, index=index, group_name=group)
        fc = self._bag.fcurves.new(data_path, index=index)
        if group:
            grp = self._bag.groups.get(group)
            fc.group = grp if grp is not None else self._bag.groups.new(group)
        return fc

    def remove(self, fc):
        self._bag.fcurves.remove(fc)

    def group_names(self):
        return set(g.name for g in self.groups)

    def remove_empty_groups(self, keep=()):
        """Remove the action groups without channels whose names are not in `keep`."""
        for g in [g for g in self.groups if g.name not in keep and not g.channels]:
            self._bag.groups.remove(g)

    def in_copy(self, action_copy):
        """The same channels in a copy of the action (Action.copy() keeps the slot handles)."""
        if not _SLOTTED:
            return Channels(action_copy)
        slot = next((s for s in action_copy.slots if s.handle == self.slot.handle), None)
        return Channels(action_copy, slot, _channelbag(action_copy, slot))


def action_of(obj):
    """The action assigned to obj, or None."""
    ad = obj.animation_data
    return ad.action if ad is not None else None


def channels(obj):
    """The Channels animating obj, for reading: None without an action (or, 4.4+, without an
    assigned slot: then the action animates nothing of obj)."""
    ad = obj.animation_data
    if ad is None or ad.action is None:
        return None
    if not _SLOTTED:
        return Channels(ad.action)
    slot = ad.action_slot
    if slot is None:
        return None
    return Channels(ad.action, slot, _channelbag(ad.action, slot))


def ensure_channels(obj):
    """The Channels animating obj, for writing: creates its animation data and an
    '<name>Action' if it has no action; on 4.4+ assigns a new slot for obj when the action has
    none assigned for it (the slot is created and assigned together with the action: an action
    assigned without a slot animates nothing). A slot of a shared action that belongs to another
    data-block is never taken."""
    if obj is None:
        raise ValueError("ensure_channels(): no object")
    ad = obj.animation_data
    if ad is None:
        ad = obj.animation_data_create()
    if ad.action is None:
        action = bpy.data.actions.new(obj.name + "Action")
        if _SLOTTED:
            slot = action.slots.new(id_type=obj.id_type, name=obj.name)
        ad.action = action
        if _SLOTTED and ad.action_slot != slot:
            ad.action_slot = slot
    if not _SLOTTED:
        return Channels(ad.action)
    if ad.action_slot is None:
        # A fresh slot, never one of the action's others: those animate other data-blocks.
        ad.action_slot = ad.action.slots.new(id_type=obj.id_type, name=obj.name)
    return Channels(ad.action, ad.action_slot, _channelbag(ad.action, ad.action_slot))


def fcurves(obj):
    """The F-curves animating obj (a list; empty when nothing does)."""
    ch = channels(obj)
    return list(ch.fcurves) if ch is not None else []


def strip_channels(strip):
    """The Channels an NLA action strip plays (its action's curves before 4.4, the channelbag of
    the strip's slot from 4.4), or None."""
    action = strip.action
    if action is None:
        return None
    if not _SLOTTED:
        return Channels(action)
    slot = strip.action_slot
    return Channels(action, slot, _channelbag(action, slot)) if slot is not None else None


def slot_identifiers(action):
    """The identifiers of an action's slots, sorted (empty before 4.4: no slots)."""
    if action is None or not _SLOTTED:
        return ()
    return tuple(sorted(s.identifier for s in action.slots))


# --------------------------------------------------------------------------------------------
# The assignment record (for the write transaction)
# --------------------------------------------------------------------------------------------

def same(a, b):
    """Two bpy structs (or None) are the same (bpy wrappers compare by pointer with ==)."""
    return a is None and b is None or a is not None and b is not None and a == b


class _Assignment:
    """What a write may change in obj's animation assignment; restore() puts it back."""

    def __init__(self, obj):
        self.obj = obj
        ad = obj.animation_data
        self.had_animation_data = ad is not None
        self.action = ad.action if ad is not None else None
        self.slot_handle = None
        self.slot_handles = None
        self.layers = 0
        self.bag_existed = False
        if _SLOTTED and self.action is not None:
            slot = ad.action_slot
            self.slot_handle = slot.handle if slot is not None else None
            self.slot_handles = set(s.handle for s in self.action.slots)
            self.layers = len(self.action.layers)
            self.bag_existed = _channelbag(self.action, slot) is not None
        ch = channels(obj)
        self.groups = ch.group_names() if ch is not None else set()

    def restore(self, attempt):
        """Put the assignment back: an action the write created is unassigned and removed (when
        nothing else uses it), a slot it created in a kept action is removed (its channelbag with
        it), a channelbag or layer it created for an existing slot too, and new empty groups
        go. attempt(func, *args) runs each step (so one failure does not stop the others)."""
        obj = self.obj
        ad = obj.animation_data
        action = ad.action if ad is not None else None
        if action is not None and same(action, self.action):
            ch = channels(obj)
            if ch is not None:
                attempt(ch.remove_empty_groups, self.groups)
            if _SLOTTED:
                attempt(self._restore_slot, ad, action)
        if ad is not None and not same(action, self.action):
            def unassign():
                ad.action = self.action
                if _SLOTTED and self.action is not None and self.slot_handle is not None:
                    ad.action_slot = self._slot(self.action, self.slot_handle)
                if action is not None and action.users == 0:
                    bpy.data.actions.remove(action)
            attempt(unassign)
        if ad is not None and not self.had_animation_data:
            attempt(obj.animation_data_clear)

    @staticmethod
    def _slot(action, handle):
        return next((s for s in action.slots if s.handle == handle), None)

    def _restore_slot(self, ad, action):
        slot = ad.action_slot
        if slot is not None and slot.handle not in self.slot_handles:
            # Created by the write: unassign it and remove it (with its channelbag).
            ad.action_slot = self._slot(action, self.slot_handle) if self.slot_handle is not None else None
            action.slots.remove(slot)
        elif slot is not None and not self.bag_existed:
            bag = _channelbag(action, slot)
            if bag is not None:
                for layer in action.layers:
                    for strip in layer.strips:
                        if strip.channelbag(slot) is not None:
                            strip.channelbags.remove(bag)
                            break
        elif self.slot_handle is not None and (slot is None or slot.handle != self.slot_handle):
            ad.action_slot = self._slot(action, self.slot_handle)
        # Layers the write added to an action that had none (the channelbag's strip holder).
        while len(action.layers) > self.layers and not _layer_has_channels(action.layers[-1]):
            action.layers.remove(action.layers[-1])


def _layer_has_channels(layer):
    return any(len(bag.fcurves) for strip in layer.strips for bag in getattr(strip, "channelbags", ()))


def assignment(obj):
    """A record of obj's animation assignment; call .restore(attempt) to put it back."""
    return _Assignment(obj)


# --------------------------------------------------------------------------------------------
# Bone selection and preferences
# --------------------------------------------------------------------------------------------

def bone_selected(pose_bone):
    """Whether the pose bone is selected (PoseBone.select from 5.0, Bone.select before)."""
    return bool(pose_bone.select if _POSE_SELECT else pose_bone.bone.select)


def select_bone(pose_bone, state=True):
    """Select (or deselect) a pose bone."""
    if _POSE_SELECT:
        pose_bone.select = bool(state)
    else:
        pose_bone.bone.select = bool(state)


def activate_only(obj, view_layer):
    """Leave the active object's edit/pose mode (for Object mode), deselect every object of
    `view_layer`, and make `obj` its active and only selected object."""
    if view_layer.objects.active is not None and view_layer.objects.active.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    for o in view_layer.objects:
        o.select_set(False)
    view_layer.objects.active = obj
    obj.select_set(True)


def add_script_directory(path, name="marey"):
    """Add `path` to Blender's script directories (filepaths.script_directories from 3.6,
    the single filepaths.script_directory before). Returns a function that undoes it."""
    fp = bpy.context.preferences.filepaths
    dirs = getattr(fp, "script_directories", None)
    if dirs is not None:
        entry = dirs.new()
        entry.name, entry.directory = name, path
        return lambda: dirs.remove(entry)
    old = fp.script_directory
    fp.script_directory = path

    def undo():
        fp.script_directory = old
    return undo


# --------------------------------------------------------------------------------------------
# Node-group interface (geometry nodes)
# --------------------------------------------------------------------------------------------

def new_group_socket(tree, name, socket_type, in_out="INPUT"):
    """A new input (or output, in_out='OUTPUT') socket of a node group's interface, e.g.
    socket_type 'NodeSocketObject' (tree.interface.new_socket from 4.0, tree.inputs / tree.outputs
    before). Its `.identifier` names the matching input of a geometry-nodes modifier
    (modifier[identifier])."""
    interface = getattr(tree, "interface", None)
    if interface is not None:
        return interface.new_socket(name, in_out=in_out, socket_type=socket_type)
    sockets = tree.inputs if in_out == "INPUT" else tree.outputs
    return sockets.new(socket_type, name)


def _modifier_inputs(mod):
    """A geometry-nodes modifier's input values as RNA (mod.properties.inputs, whose items hold
    `.value`: Blender 5.1+), or None where they are ID properties of the modifier (before)."""
    props = getattr(mod, "properties", None)
    return getattr(props, "inputs", None) if props is not None else None


def modifier_input_values(mod):
    """The values a geometry-nodes modifier gives its node group's inputs (objects,
    collections, numbers...), in no particular order: mod.properties.inputs.<identifier>.value
    from 5.1, the modifier's ID properties (mod[identifier], with their _use_attribute /
    _attribute_name companions) before."""
    inputs = _modifier_inputs(mod)
    if inputs is None:
        return [mod[key] for key in mod.keys()]
    items = [getattr(inputs, p.identifier) for p in inputs.bl_rna.properties
             if p.identifier not in ("rna_type", "name")]
    return [item.value for item in items if hasattr(item, "value")]  # a Geometry input has none


def set_modifier_input(mod, identifier, value):
    """Set the value of a geometry-nodes modifier's input `identifier` (the interface socket's
    .identifier; see modifier_input_values for where it lives)."""
    inputs = _modifier_inputs(mod)
    if inputs is None:
        mod[identifier] = value
    else:
        getattr(inputs, identifier).value = value
