# SPDX-License-Identifier: GPL-3.0-or-later
"""What the goals' sampled values depend on: the walk over every reference an object reads.

Sampling reads two things per frame: the pose bones' basis channels (animation and drivers,
before any constraint) and the targets' and poles' matrices. Constraints on the rig change
neither, except through a dependency: a target parented to, constrained by, or driven from a
bone the constraints move, or a driver on the rig reading such a bone. Without one, muting the
rig's constraints for the sampling pass changes no sampled number and saves Blender from
evaluating them (its IK above all) at every frame_set. Likewise an object that neither the rig
nor any target or pole reads can be left out of the evaluation altogether (a character's
deformed meshes, other rigs). The walk below follows every reference an object's state can read
(parent, constraint and modifier object pointers, geometry-nodes inputs and node trees, driver
variables) and is conservative: a reference it cannot judge counts as a dependency.

A reference is (ID, sub): sub a bone name (that bone's pose matrix), "" (the object's matrix) or
None (everything of it: geometry, the whole pose). sampling.py decides with these answers what
to mute and what to leave out.
"""
from contextlib import contextmanager

import bpy

from . import anim

# Constraint pointers whose bone is named by a sibling string property.
_SUBTARGET_OF = {"target": "subtarget", "pole_target": "pole_subtarget",
                 "space_object": "space_subtarget"}


def _object_pointers(struct):
    """(property name, object) of every non-empty Object pointer of a constraint or modifier."""
    found = []
    for prop in struct.bl_rna.properties:
        if prop.type == 'POINTER' and getattr(prop.fixed_type, "identifier", "") == 'Object':
            value = getattr(struct, prop.identifier, None)
            if value is not None:
                found.append((prop.identifier, value))
    return found


def _id_refs(value):
    """References an ID-typed value reads: an object whole, a collection as all its objects."""
    if isinstance(value, bpy.types.Object):
        return [(value, None)]
    if isinstance(value, bpy.types.Collection):
        return [(o, None) for o in value.all_objects]
    return []


def _node_tree_refs(tree, seen):
    """Objects and collections a node tree names in its sockets' values (an Object Info or a
    Collection Info node's own input, a group input's default), nested groups included. Linked or
    not, each counts: conservative, like the rest of the walk."""
    if tree is None or tree.as_pointer() in seen:
        return []
    seen.add(tree.as_pointer())
    refs = []
    for node in tree.nodes:
        for sock in node.inputs:
            if sock.type in ('OBJECT', 'COLLECTION'):
                refs += _id_refs(getattr(sock, "default_value", None))
        if getattr(node, "node_tree", None) is not None:
            refs += _node_tree_refs(node.node_tree, seen)
    return refs


def _modifier_refs(mod):
    """References a modifier reads, whole: its Object pointers and, for a geometry-nodes
    modifier, the objects and collections its inputs hold (anim.modifier_input_values: where
    they live depends on the Blender) and its node tree names."""
    refs = [(o, None) for _, o in _object_pointers(mod)]
    if mod.type == 'NODES':
        for value in anim.modifier_input_values(mod):
            refs += _id_refs(value)
        refs += _node_tree_refs(mod.node_group, set())
    return refs


def _constraint_refs(constraints):
    """References that live (unmuted) constraints read. A non-armature target counts whole
    (vertex groups, surfaces and paths read its geometry)."""
    refs = []
    for con in constraints:
        if con.mute:
            continue
        for name, obj in _object_pointers(con):
            if obj.type == 'ARMATURE':
                refs.append((obj, getattr(con, _SUBTARGET_OF[name], "") if name in _SUBTARGET_OF else ""))
            else:
                refs.append((obj, None))
        for t in getattr(con, "targets", ()):  # the Armature constraint's bone list
            if getattr(t, "target", None) is not None:
                refs.append((t.target, getattr(t, "subtarget", "")))
    return refs


# A SINGLE_PROP driver variable whose path is a custom property or a basis channel of a pose bone
# (Rigify's switches: pose.bones["upper_arm_parent.L"]["IK_FK"]) reads an RNA value that no
# constraint changes: only what writes that value (its own driver; an F-curve reads nothing) can
# make it depend on the pose. Any other path (pose_bone.matrix, head, tail, ...) counts as the
# whole ID.
_BASIS_CHANNELS = ("location", "rotation_quaternion", "rotation_euler", "rotation_axis_angle",
                   "scale")
# How many drivers deep a property read is followed through the drivers writing it (a driver
# chain on switches is a few long); deeper counts as the whole ID (conservative).
_PROP_DEPTH = 8


def _pose_value_path(path):
    """True for 'pose.bones["X"]["prop"]' and 'pose.bones["X"].<basis channel>' (an index or a
    component allowed): values set by the user, animation or drivers, never by constraints."""
    if not path.startswith('pose.bones["'):
        return False
    end = path.find('"]', len('pose.bones["'))
    if end < 0:
        return False
    rest = path[end + 2:]
    if rest.startswith('["'):
        return True
    if rest.startswith("."):
        name = rest[1:].split("[", 1)[0]
        return name in _BASIS_CHANNELS and "." not in rest[1:]
    return False


class _Driver:
    """One live driver F-curve as the walk reads it: its data_path and its variables' targets,
    (is a SINGLE_PROP, ID, data_path or bone_target), read from RNA once."""

    __slots__ = ("data_path", "targets", "memo")

    def __init__(self, fc):
        self.data_path = fc.data_path
        self.targets = []
        for var in fc.driver.variables:
            single = var.type == 'SINGLE_PROP'
            for t in var.targets:
                if t.id is not None:
                    sub = (getattr(t, "data_path", "") if single else getattr(t, "bone_target", ""))
                    self.targets.append((single, t.id, sub or ""))
        self.memo = {}  # depth -> refs (_variable_refs)


class _Drivers:
    """An ID's live (unmuted) drivers, indexed by the data_path they write."""

    def __init__(self, idb):
        anim = getattr(idb, "animation_data", None)
        self.live = [] if anim is None else [_Driver(fc) for fc in anim.drivers if not fc.mute]
        self.by_path = {}
        for d in self.live:
            self.by_path.setdefault(d.data_path, []).append(d)

    def writing(self, path):
        """The drivers writing the value at `path`: its own F-curve, or the one of the array
        it indexes ('...location[1]' is written by data_path '...location', any index:
        conservative)."""
        out = list(self.by_path.get(path, ()))
        if path.endswith("]"):
            i = path.rfind("[")
            if i > 0 and path[i + 1:-1].isdigit():
                out += self.by_path.get(path[:i], ())
        return out


# The walk's per-bake cache (cached()): reading the drivers and constraints from RNA is the cost
# (Rigify's human: ~6 s a bake with ~35000 driver scans when every walk re-read them). Inside the
# block each ID's drivers are read once and each (object, sub)'s references computed once; the
# block assumes nothing of the rig's drivers, constraints or parenting changes meanwhile (the
# sampling's own muting happens between walks and is put back before the next one).
_cache = None


@contextmanager
def cached():
    """Cache the walk's reads of drivers and references while the block runs (one bake)."""
    global _cache
    outer = _cache
    if outer is None:
        _cache = {"drivers": {}, "objects": {}}
    try:
        yield
    finally:
        _cache = outer


def _drivers(idb):
    if _cache is None:
        return _Drivers(idb)
    key = idb.as_pointer()
    found = _cache["drivers"].get(key)
    if found is None:
        found = _cache["drivers"][key] = _Drivers(idb)
    return found


def _variable_refs(drivers, depth=0):
    """References the variables of `drivers` (_Driver records) read."""
    refs = []
    for d in drivers:
        memo = d.memo.get(depth)
        if memo is None:
            memo = []
            for single, idb, path in d.targets:
                if single:
                    if _pose_value_path(path) and depth < _PROP_DEPTH:
                        memo += _variable_refs(_drivers(idb).writing(path), depth + 1)
                    else:
                        memo.append((idb, None))
                else:
                    memo.append((idb, path))
            if _cache is not None:
                d.memo[depth] = memo
        refs += memo
    return refs


def driver_refs(ids):
    """References that the drivers of `ids` read (a property path counts as the whole ID, except
    a pose bone's custom property or basis channel: _pose_value_path)."""
    refs = []
    for idb in ids:
        refs += _variable_refs(_drivers(idb).live)
    return refs


def bone_paths(names):
    """The data_path prefixes that write into the pose bones `names` (their channels, custom
    properties and constraints)."""
    return tuple('pose.bones["%s"]' % n for n in names)


def drivers_writing(obj, names):
    """The live drivers of armature object `obj` that can change what the pose bones `names` are:
    those writing into one of them, and every driver not writing into a pose bone (object-level
    values: counted, conservative)."""
    prefixes = bone_paths(names)
    return [d for d in _drivers(obj).live
            if not d.data_path.startswith("pose.bones[") or d.data_path.startswith(prefixes)]


def _object_refs(obj, sub):
    """References the state `sub` of an object reads (see the comment above); computed once per
    (object, sub) inside cached()."""
    if _cache is None:
        return _object_refs_uncached(obj, sub)
    key = (obj.as_pointer(), sub)
    found = _cache["objects"].get(key)
    if found is None:
        found = _cache["objects"][key] = _object_refs_uncached(obj, sub)
    return found


def _object_refs_uncached(obj, sub):
    refs = []
    if obj.parent is not None:
        kind = obj.parent_type
        if kind == 'BONE':
            refs.append((obj.parent, obj.parent_bone))
        elif kind == 'OBJECT' or (kind in ('ARMATURE', 'LATTICE') and sub is not None):
            refs.append((obj.parent, ""))  # the parent's matrix (deform parents: the geometry only)
        else:
            refs.append((obj.parent, None))  # vertices, a curve's path: the parent's geometry
    refs += _constraint_refs(obj.constraints)
    ids = [] if obj.type == 'ARMATURE' and sub is not None else [obj]
    if obj.data is not None:
        ids.append(obj.data)
        if getattr(obj.data, "shape_keys", None) is not None:
            ids.append(obj.data.shape_keys)
    refs += driver_refs(ids)
    if obj.type == 'ARMATURE' and sub is not None:
        # A bone (or the object's matrix, sub "") reads only the drivers writing into it and its
        # parents, and the object-level ones (drivers_writing); a finger's driver reading the
        # hand changes nothing of the arm.
        chain = []
        bone = obj.pose.bones.get(sub) if sub else None
        while bone is not None:
            chain.append(bone.name)
            bone = bone.parent
        refs += _variable_refs(drivers_writing(obj, chain))
    if sub is None:
        refs += [r for mod in obj.modifiers for r in _modifier_refs(mod)]
        if obj.type == 'ARMATURE' and obj.pose is not None:
            for pb in obj.pose.bones:
                refs += _constraint_refs(pb.constraints)
    elif sub and obj.type == 'ARMATURE':
        bone = obj.pose.bones.get(sub)
        while bone is not None:
            refs += _constraint_refs(bone.constraints)
            bone = bone.parent
    return refs


class Dependencies:
    """Does a reference read a bone of the rig for which `bone_moves(name)` is true?

    bone_moves decides which bones count: those the solve moves (chains and their descendants)
    to decide whether the IK may be muted, or all of them to decide whether the rig's pose is
    read at all."""

    def __init__(self, rig, bone_moves):
        self.rig = rig
        self.bone_moves = bone_moves
        self.seen = {}

    def reads(self, idb, sub=""):
        key = (idb.as_pointer(), sub)
        if key in self.seen:
            return self.seen[key]
        self.seen[key] = False  # a cycle adds nothing new; Blender breaks it too
        result = self._reads(idb, sub)
        self.seen[key] = result
        return result

    def _reads(self, idb, sub):
        rig_obj = self.rig.obj
        if idb == rig_obj.data:
            return True  # a driver reading the armature data: not worth judging
        if not isinstance(idb, bpy.types.Object):
            return False  # meshes' data, scenes, materials...: no bone matrix behind them
        if idb == rig_obj:
            if sub is None:
                return True  # the whole pose (an Armature modifier, a property path)
            if sub:
                bone = rig_obj.pose.bones.get(sub)
                if bone is None:
                    return True
                while bone is not None:
                    if self.bone_moves(bone.name):
                        return True
                    bone = bone.parent
        return any(self.reads(t, s) for t, s in _object_refs(idb, sub))


def goal_refs(goals):
    refs = []
    for g in goals:
        refs.append((g.target, g.subtarget))
        if g.pole_target is not None:
            refs.append((g.pole_target, g.pole_subtarget))
    return refs


def objects_needed(rig, goals):
    """as_pointer() of every object whose evaluation a sampling pass may read: the rig, the
    targets and poles, and everything they reference, transitively (whole objects: geometry,
    every bone)."""
    needed = set()
    todo = [rig.obj] + [t for t, _ in goal_refs(goals)]
    while todo:
        obj = todo.pop()
        if not isinstance(obj, bpy.types.Object) or obj.as_pointer() in needed:
            continue
        needed.add(obj.as_pointer())
        todo += [t for t, _ in _object_refs(obj, None)]
    return needed




def constraint_drivers(obj, constraints):
    """The drivers of `obj` writing the `mute` or `influence` of any of `constraints` (Rigify's
    pole switch: mute = pole_vector on one IK, 1 - pole_vector on the other), live or muted.
    A muted constraint with such a driver live is switched back on at the next evaluation."""
    anim = getattr(obj, "animation_data", None)
    if anim is None or not constraints:
        return []
    paths = set()
    for con in constraints:
        try:
            base = con.path_from_id()
        except (AttributeError, ValueError, TypeError):
            continue
        paths.add(base + ".mute")
        paths.add(base + ".influence")
    return [fc for fc in anim.drivers if fc.data_path in paths]
