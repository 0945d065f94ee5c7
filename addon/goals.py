# SPDX-License-Identifier: GPL-3.0-or-later
"""IK goals: read from the rig's own IK constraints (or given explicitly), sampled over frames.

A goal follows Blender's legacy IK (iksolver_plugin): the chain starts at the constraint's bone,
or at its parent when use_tail is off (then the parent's tail is the effector, as in Blender),
and goes chain_count bones up (0: to the root). Constraints whose chains share bones are passed
to the core together in one goal list, so they are solved together, as Blender merges them into
one IK tree.

Sampling is one pass over the frames: frame_set per frame (drivers, parents and constraints of
the targets all evaluate as Blender evaluates them), then the targets' world matrices are brought
into the armature's space with that frame's matrix_world inverse. The IK constraints are muted
while sampling so Blender does not solve what marey is about to solve.
"""
import math
import time
from array import array
from contextlib import contextmanager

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


def sample(scene, rig, goals, frames, progress=None, mute=True, times=None):
    """One pass over `frames`: returns (targets N*G*10, base poses N*n*10), float64.

    The rig's IK constraints are muted while sampling (mute=True) and restored after; the scene's
    frame is restored too. progress(k) is called after each frame when given; `times`, a list,
    receives the seconds each frame_set took."""
    targets = array('d')
    reader = PoseReader(rig)
    cons = [g.constraint for g in goals if g.constraint is not None] if mute else []
    # Also mute the rig's other live IK constraints (not goals here): they must not move bones.
    if mute:
        cons += [c for _, c in ik_constraints(rig.obj, include_muted_by_marey=False) if c not in cons]
    old_frame, old_sub = scene.frame_current, scene.frame_subframe
    try:
        with muted(cons):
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
           "sample", "sample_current", "frame_list", "ik_constraints", "MUTED_PROP"]
