# SPDX-License-Identifier: GPL-3.0-or-later
"""IK goals: read from the rig's own IK constraints (or given explicitly), sampled over frames.

A goal follows Blender's legacy IK (iksolver_plugin): the chain starts at the constraint's bone,
or at its parent when use_tail is off (then the parent's tail is the effector, as in Blender),
and goes chain_count bones up (0: to the root). Constraints whose chains share bones are passed
to the core together in one goal list, so they are solved together, as Blender merges them into
one IK tree.

Sampling is one pass over the frames: frame_set per frame (drivers, parents and constraints of
the targets all evaluate as Blender evaluates them), then the targets' world matrices are brought
into the armature's space with that frame's matrix_world inverse. While sampling, the rig's
constraints are muted when no sampled value can depend on them (sampling_plan): Blender then
does not solve what marey is about to solve.
"""
import math
import time
from array import array
from contextlib import contextmanager

import bpy

from .rig import POSE_STRIDE, PoseReader, RigError

TARGET_STRIDE = 10  # position 3, orientation quaternion 4, pole position 3

# Custom property on the armature object listing the IK constraints marey muted after a bake
# ("bone\tconstraint" strings): they stay goals of later bakes, unlike constraints the user muted.
MUTED_PROP = "marey_muted_ik"


class GoalError(ValueError):
    """A goal that cannot be solved (message ready for an operator report)."""


class Goal:
    """One IK goal: where its target comes from, its chain, and its options for _marey."""

    def __init__(self, rig, owner, tip, tail, chain, target, subtarget, *, constraint=None,
                 pole_target=None, pole_subtarget="", pole_angle=0.0, weight=1.0, rotation=False,
                 orient_weight=1.0, stretch=True, influence=1.0, iterations=0):
        self.owner = owner            # the bone carrying the constraint (or named by the user)
        self.tip = tip                # skeleton index of the effector bone
        self.tail = tail
        self.chain_count = chain
        self.constraint = constraint
        self.target = target
        self.subtarget = subtarget
        self.pole_target = pole_target
        self.pole_subtarget = pole_subtarget
        self.pole_angle = pole_angle
        self.weight = weight
        self.rotation = rotation
        self.orient_weight = orient_weight
        self.stretch = stretch
        self.influence = influence
        self.iterations = iterations
        self.bones = rig.chain(tip, chain)
        self.length = sum(rig.lengths[i] for i in self.bones)
        self.label = ("IK constraint '%s' on bone '%s'" % (constraint.name, owner)
                      if constraint is not None else "goal on bone '%s'" % owner)

    def remap(self, new_index):
        """Re-index onto Rig.subset's bones ({old skeleton index: new})."""
        self.tip = new_index[self.tip]
        self.bones = [new_index[i] for i in self.bones]

    def as_dict(self):
        """The goal as _marey.Skeleton.solve/solve_frames take it."""
        return {
            "bone": self.tip, "tail": self.tail, "chain": self.chain_count,
            "weight": self.weight, "rotation": self.rotation, "orient_weight": self.orient_weight,
            "pole": self.pole_target is not None, "pole_angle": self.pole_angle,
            "stretch": self.stretch, "influence": self.influence,
        }


def _check_target(label, what, obj, sub):
    if obj is None:
        raise GoalError("%s has no %s" % (label, what))
    if sub:
        if obj.type != 'ARMATURE':
            raise GoalError("%s: %s '%s' is a %s; only bone subtargets are supported"
                            % (label, what, obj.name, obj.type.lower()))
        if sub not in obj.pose.bones:
            raise GoalError("%s: %s bone '%s' is not in '%s'" % (label, what, sub, obj.name))


def _tip_of(rig, owner_index, use_tail, label):
    if use_tail:
        return owner_index
    parent = rig.parents[owner_index]
    if parent < 0:
        raise GoalError("%s has a zero-length chain: use_tail is off on a root bone" % label)
    return parent


def constraint_key(bone_name, con):
    return "%s\t%s" % (bone_name, con.name)


def ik_constraints(obj, include_muted_by_marey=True):
    """Every (pose bone, IK constraint) pair that is a goal: not muted by the user, influence > 0.

    Constraints marey muted after a bake (MUTED_PROP) count as live."""
    ours = set(obj.get(MUTED_PROP, ())) if include_muted_by_marey else set()
    found = []
    for pb in obj.pose.bones:
        for con in pb.constraints:
            if con.type != 'IK':
                continue
            if con.mute and constraint_key(pb.name, con) not in ours:
                continue
            if con.influence == 0.0:
                continue  # Blender skips these too (con->enforce == 0)
            found.append((pb, con))
    return found


def constraint_goals(rig):
    """Goals from the armature's own IK constraints; GoalError for one that cannot be solved."""
    goals = []
    for pb, con in ik_constraints(rig.obj):
        label = "IK constraint '%s' on bone '%s'" % (con.name, pb.name)
        _check_target(label, "target", con.target, con.subtarget)
        if con.pole_target is not None:
            _check_target(label, "pole target", con.pole_target, con.pole_subtarget)
        tip = _tip_of(rig, rig.index[pb.name], con.use_tail, label)
        if not con.use_location:
            # The core's goals always have a position task (weight > 0).
            raise GoalError("%s: use_location is off (rotation-only IK) and marey needs a "
                            "position goal" % label)
        goals.append(Goal(
            rig, pb.name, tip, True, int(con.chain_count), con.target, con.subtarget,
            constraint=con, pole_target=con.pole_target, pole_subtarget=con.pole_subtarget,
            pole_angle=float(con.pole_angle),
            weight=float(con.weight),
            rotation=bool(con.use_rotation), orient_weight=float(con.orient_weight),
            stretch=bool(con.use_stretch), influence=float(con.influence),
            iterations=int(con.iterations)))
    return goals


def explicit_goal(rig, bone, chain, target, subtarget="", use_tail=True):
    """A goal given by the user: `chain` bones from `bone` up reach `target` (an object, or a bone
    of an armature object when subtarget is given)."""
    if bone not in rig.index:
        raise GoalError("bone '%s' is not in armature '%s'" % (bone, rig.obj.name))
    if chain < 0:
        raise GoalError("goal on bone '%s': chain length must be >= 0 (0: to the root), not %d"
                        % (bone, chain))
    label = "goal on bone '%s'" % bone
    _check_target(label, "target", target, subtarget)
    if target == rig.obj and subtarget in rig.index:
        if subtarget == bone or rig.index[subtarget] in rig.chain(rig.index[bone], chain):
            raise GoalError("%s: the target bone '%s' is part of the chain" % (label, subtarget))
    tip = _tip_of(rig, rig.index[bone], use_tail, label)
    return Goal(rig, bone, tip, True, int(chain), target, subtarget)


# Blender's default IK iterations (bConstraint IK "iterations"); a constraint left at it says
# nothing about what the user wants from marey's solver.
BLENDER_DEFAULT_ITERATIONS = 500


def goal_notes(rig, goals, max_iterations):
    """What of the goals' Blender settings marey does not follow, one sentence each (for the
    operators' reports and summaries; empty when everything is honoured).

    Honoured (passed to the core): target, subtarget, pole target and subtarget, pole_angle,
    chain_count, use_tail, use_stretch, weight, use_rotation, orient_weight, influence, and the
    bones' lock_ik_*, ik limits, ik_stiffness_* and ik_stretch. Not followed: the constraint's
    `iterations` (Blender's solver's iteration cap; marey stops at its tolerance or at the
    operator's Max Iterations) and the iTaSC solver's own settings (marey solves every constraint
    as the Standard solver defines it)."""
    notes = []
    solver = getattr(rig.obj.pose, "ik_solver", "LEGACY")
    if solver != 'LEGACY' and any(g.constraint is not None for g in goals):
        notes.append("armature '%s' uses Blender's %s IK solver: marey solves its constraints as "
                     "Blender's Standard solver defines them" % (rig.obj.name, solver))
    custom = sorted({g.iterations for g in goals
                     if g.constraint is not None and g.iterations != BLENDER_DEFAULT_ITERATIONS})
    if custom:
        notes.append("the constraints' iterations (%s) are not used: marey iterates to its "
                     "tolerance, at most Max Iterations (%d) per frame"
                     % (", ".join(str(i) for i in custom), max_iterations))
    return notes


def check_goals(rig, goals):
    if not goals:
        raise GoalError("armature '%s' has no IK constraint with a target, and no goal was given"
                        % rig.obj.name)
    for g in goals:
        if not g.length > 0.0:
            raise GoalError("%s has a zero-length chain" % g.label)


def chain_bones(goals):
    """Skeleton indices of every bone some goal moves, sorted (parents first)."""
    return sorted({i for g in goals for i in g.bones})


def stretch_bones(goals):
    return sorted({i for g in goals if g.stretch for i in g.bones})


@contextmanager
def muted(constraints):
    """Mute `constraints` while the block runs; restore every mute flag after, whatever happens."""
    saved = [(con, con.mute) for con in constraints]
    try:
        for con, _ in saved:
            con.mute = True
        yield
    finally:
        for con, was in saved:
            con.mute = was


@contextmanager
def _nothing():
    yield 0


@contextmanager
def unmuted(constraints):
    """The opposite of muted(): let Blender solve them while the block runs."""
    saved = [(con, con.mute) for con in constraints]
    try:
        for con, _ in saved:
            con.mute = False
        yield
    finally:
        for con, was in saved:
            con.mute = was


def _world_matrix(obj, sub):
    if sub:
        return obj.matrix_world @ obj.pose.bones[sub].matrix
    return obj.matrix_world


def _armature_matrix(rig_obj, world_inv, obj, sub):
    """A target's matrix in the armature's space. A bone of the armature itself is read directly
    (pose_bone.matrix is armature space already: no float32 round trip through world space)."""
    if obj == rig_obj and sub:
        return obj.pose.bones[sub].matrix
    return world_inv @ _world_matrix(obj, sub)


def sample_targets(rig, goals, out):
    """Append the goals' targets at the current frame to `out` (G*10 float64)."""
    obj = rig.obj
    world_inv = obj.matrix_world.inverted_safe()
    for g in goals:
        m = _armature_matrix(obj, world_inv, g.target, g.subtarget)
        p = m.to_translation()
        q = m.to_quaternion()
        if g.pole_target is not None:
            pole = _armature_matrix(obj, world_inv, g.pole_target, g.pole_subtarget).to_translation()
        else:
            pole = (0.0, 0.0, 0.0)
        out.extend((p[0], p[1], p[2], q[0], q[1], q[2], q[3], pole[0], pole[1], pole[2]))


def check_finite(goals, frames, targets):
    """GoalError naming the first goal and frame whose target is NaN or infinite."""
    if math.isfinite(sum(targets)):
        return  # the common case in one C loop: the sum is finite unless a term is not (or it overflows)
    G = len(goals)
    for k, v in enumerate(targets):
        if not math.isfinite(v):
            f, g = divmod(k // TARGET_STRIDE, G)
            raise GoalError("%s: its target is not finite at frame %g" % (goals[g].label, frames[f]))


def pose_bones_needed(rig, goals):
    """Skeleton indices whose basis a solve of `goals` reads: every chain bone and all their
    ancestors (a bone's pose matrix depends on nothing else). Sorted, parents first."""
    needed = set()
    for g in goals:
        for i in g.bones:
            while i >= 0 and i not in needed:
                needed.add(i)
                i = rig.parents[i]
    return sorted(needed)


# --- what the sampled values depend on -----------------------------------------------------
#
# Sampling reads two things per frame: the pose bones' basis channels (animation and drivers,
# before any constraint) and the targets' and poles' matrices. Constraints on the rig change
# neither, except through a dependency: a target parented to, constrained by, or driven from a
# bone the constraints move, or a driver on the rig reading such a bone. Without one, muting the
# rig's constraints for the sampling pass changes no sampled number and saves Blender from
# evaluating them (its IK above all) at every frame_set. Likewise an object that neither the rig
# nor any target or pole reads can be left out of the evaluation altogether (a character's
# deformed meshes, other rigs). The walk below follows every reference an object's state can
# read (parent, constraint and modifier object pointers, geometry-nodes inputs and node trees,
# driver variables) and is conservative:
# a reference it cannot judge counts as a dependency.
#
# A reference is (ID, sub): sub a bone name (that bone's pose matrix), "" (the object's matrix)
# or None (everything of it: geometry, the whole pose).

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
    modifier, the objects and collections its inputs hold (ID properties of the modifier,
    modifier["Input_2"], which RNA pointers do not show) and its node tree names."""
    refs = [(o, None) for _, o in _object_pointers(mod)]
    if mod.type == 'NODES':
        for key in mod.keys():
            refs += _id_refs(mod[key])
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


def _driver_refs(ids):
    """References that the drivers of `ids` read (a property path counts as the whole ID)."""
    refs = []
    for idb in ids:
        anim = getattr(idb, "animation_data", None)
        if anim is None:
            continue
        for fc in anim.drivers:
            if fc.mute:
                continue
            for var in fc.driver.variables:
                for t in var.targets:
                    if t.id is None:
                        continue
                    if var.type == 'SINGLE_PROP':
                        refs.append((t.id, None))
                    else:
                        refs.append((t.id, getattr(t, "bone_target", "") or ""))
    return refs


def _object_refs(obj, sub):
    """References the state `sub` of an object reads (see the comment above)."""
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
    ids = [obj]
    if obj.data is not None:
        ids.append(obj.data)
        if getattr(obj.data, "shape_keys", None) is not None:
            ids.append(obj.data.shape_keys)
    refs += _driver_refs(ids)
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


class _Dependencies:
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


def objects_needed(rig, goals):
    """as_pointer() of every object whose evaluation a sampling pass may read: the rig, the
    targets and poles, and everything they reference, transitively (whole objects: geometry,
    every bone)."""
    needed = set()
    todo = [rig.obj] + [t for t, _ in _goal_refs(goals)]
    while todo:
        obj = todo.pop()
        if not isinstance(obj, bpy.types.Object) or obj.as_pointer() in needed:
            continue
        needed.add(obj.as_pointer())
        todo += [t for t, _ in _object_refs(obj, None)]
    return needed


@contextmanager
def left_out(view_layer, keep):
    """Disable in viewports (hide_viewport) every object of view_layer that is not in `keep`
    (as_pointer() values) while the block runs, so frame_set does not evaluate it; restore every
    flag and the selection (disabling deselects) after, whatever happens. Objects in another
    mode than OBJECT (edit, pose, sculpt) and linked ones are left alone."""
    saved = []
    try:
        for obj in view_layer.objects:
            if (obj.as_pointer() in keep or obj.hide_viewport or obj.mode != 'OBJECT'
                    or obj.library is not None):  # linked objects cannot be changed
                continue
            selected = obj.select_get(view_layer=view_layer)
            try:
                obj.hide_viewport = True
            except (AttributeError, TypeError, RuntimeError):
                continue  # not editable here (a library override...): it is simply evaluated
            saved.append((obj, selected))
        yield len(saved)
    finally:
        for obj, _ in saved:
            obj.hide_viewport = False
        for obj, selected in saved:
            if selected:
                obj.select_set(True, view_layer=view_layer)


def _goal_refs(goals):
    refs = []
    for g in goals:
        refs.append((g.target, g.subtarget))
        if g.pole_target is not None:
            refs.append((g.pole_target, g.pole_subtarget))
    return refs


def sampling_plan(rig, goals):
    """Which constraints of the rig the sampling pass may mute, and why not more.

    Returns (constraints to mute, reason or None): every live constraint of the rig's pose bones
    when nothing sampled reads the rig's pose; else its live IK constraints when nothing sampled
    reads a bone they move (chain bones and their descendants); else nothing (the reason says
    which goal depends on the solve), and Blender's own evaluation gives the targets."""
    obj = rig.obj
    moved = set()
    for i in chain_bones(goals):
        moved.add(rig.names[i])
    for b in obj.data.bones:  # descendants of moved bones move with them
        if any(p.name in moved for p in b.parent_recursive):
            moved.add(b.name)
    refs = _goal_refs(goals) + _driver_refs((obj, obj.data))
    live = [c for pb in obj.pose.bones for c in pb.constraints if not c.mute]
    ik = [c for _, c in ik_constraints(obj, include_muted_by_marey=False)]
    ik += [g.constraint for g in goals if g.constraint is not None and g.constraint not in ik]
    any_bone = _Dependencies(rig, lambda name: True)
    if not any(any_bone.reads(t, s) for t, s in refs):
        return live + [c for c in ik if c not in live], None
    solved = _Dependencies(rig, lambda name: name in moved)
    for g in goals:
        for what, t, s in (("target", g.target, g.subtarget),
                           ("pole target", g.pole_target, g.pole_subtarget)):
            if t is not None and solved.reads(t, s):
                return [], ("%s: its %s depends on the bones the IK moves" % (g.label, what))
    if any(solved.reads(t, s) for t, s in _driver_refs((obj, obj.data))):
        return [], "a driver on armature '%s' reads the bones the IK moves" % obj.name
    return ik, None


def sample(scene, rig, goals, frames, progress=None, mute=True, times=None, info=None):
    """One pass over `frames`: returns (targets N*G*10, base poses N*n*10), float64.

    mute=True: the constraints sampling_plan allows are muted while sampling (Blender then
    evaluates neither marey's goals nor anything that cannot change a sampled value), and every
    mute flag is restored exactly afterwards, whatever happens; mute='ik': only the rig's IK
    constraints, when allowed (compare_ik times Blender without IK but with everything else);
    mute=False: nothing. With mute=True, objects nothing sampled reads are also left out of the
    evaluation (left_out) and restored. The scene's frame is restored too. progress(k) is called
    after each frame when given; `times`, a list, receives the seconds each frame_set took;
    `info`, a dict,
    receives 'muted' (how many constraints were muted), 'unmuted_because' (None or why the IK
    stayed live) and 'left_out' (how many objects were not evaluated)."""
    targets = array('d')
    reader = PoseReader(rig, pose_bones_needed(rig, goals))
    cons, reason = sampling_plan(rig, goals) if mute else ([], None)
    # compare_ik's mute='ik' times Blender's whole scene without IK: nothing is left out there
    keep = objects_needed(rig, goals) if mute is True else None
    if mute == 'ik' and cons:
        # as_pointer(): bpy makes a new Python wrapper at every access, id() would differ
        ik = {c.as_pointer() for _, c in ik_constraints(rig.obj, include_muted_by_marey=False)}
        ik |= {g.constraint.as_pointer() for g in goals if g.constraint is not None}
        cons = [c for c in cons if c.as_pointer() in ik]
    if info is not None:
        info["muted"] = len(cons)
        info["unmuted_because"] = reason
    old_frame, old_sub = scene.frame_current, scene.frame_subframe
    view_layer = bpy.context.view_layer
    try:
        with left_out(view_layer, keep) if keep is not None else _nothing() as n_out, muted(cons):
            if info is not None:
                info["left_out"] = n_out
            for k, f in enumerate(frames):
                fi = int(math.floor(f))
                t0 = time.perf_counter()
                scene.frame_set(fi, subframe=f - fi)
                if times is not None:
                    times.append(time.perf_counter() - t0)
                reader.sample()
                sample_targets(rig, goals, targets)
                if progress is not None:
                    progress(k)
    finally:
        scene.frame_set(old_frame, subframe=old_sub)
    check_finite(goals, frames, targets)
    return targets, reader.poses()


def sample_current(rig, goals):
    """Targets and base pose at the current frame, without changing it (solve_ik)."""
    targets = array('d')
    sample_targets(rig, goals, targets)
    check_finite(goals, [rig.obj.users_scene[0].frame_current if rig.obj.users_scene else 0],
                 targets)
    reader = PoseReader(rig)
    reader.sample()
    return targets, reader.poses()


def frame_list(frame_start, frame_end, step):
    """The frames a bake visits: start, start+step, ... up to end inclusive (nla.bake's rule)."""
    if frame_end < frame_start:
        raise GoalError("frame range is empty: end %d is before start %d" % (frame_end, frame_start))
    if step < 1:
        raise GoalError("step must be >= 1, not %d" % step)
    return [float(f) for f in range(frame_start, frame_end + 1, step)]


__all__ = ["Goal", "GoalError", "RigError", "POSE_STRIDE", "TARGET_STRIDE", "constraint_goals",
           "explicit_goal", "check_goals", "chain_bones", "stretch_bones", "muted", "unmuted",
           "sample", "sample_current", "frame_list", "ik_constraints", "MUTED_PROP",
           "pose_bones_needed", "sampling_plan", "goal_notes", "objects_needed", "left_out"]
