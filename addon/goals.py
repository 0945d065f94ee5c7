# SPDX-License-Identifier: GPL-3.0-or-later
"""IK goals: read from the rig's own IK constraints (or given explicitly), and their checks.

A goal follows Blender's legacy IK (iksolver_plugin): the chain starts at the constraint's bone,
or at its parent when use_tail is off (then the parent's tail is the effector, as in Blender),
and goes chain_count bones up (0: to the root). Constraints whose chains share bones are passed
to the core together in one goal list, so they are solved together, as Blender merges them into
one IK tree.

What the goals read from the scene is dependencies.py's; sampling them over frames is
sampling.py's.
"""
import math

from .errors import MareyError

TARGET_STRIDE = 10  # position 3, orientation quaternion 4, pole position 3

# Custom property on the armature object listing the IK constraints marey muted after a bake
# ("bone\tconstraint" strings): they stay goals of later bakes, unlike constraints the user muted.
MUTED_PROP = "marey_muted_ik"
# ... and the drivers writing those constraints' mute/influence that marey muted with them
# ("data_path\tarray_index" strings): a live one switches the constraint back on at the next
# evaluation (Rigify's pole switch), so the baked pose would not show.
MUTED_DRIVERS_PROP = "marey_muted_drivers"


class GoalError(MareyError):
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
        """The goal as _marey.Skeleton.ik takes it."""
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


def driver_key(fc):
    return "%s\t%d" % (fc.data_path, fc.array_index)


def muted_drivers_note(obj, goals):
    """The sentence for the reports when drivers on the goals' mute/influence are muted by marey
    (None when none is)."""
    ours = set(obj.get(MUTED_DRIVERS_PROP, ()))
    anim = getattr(obj, "animation_data", None)
    if not ours or anim is None:
        return None
    cons = [g.constraint for g in goals if g.constraint is not None]
    paths = set()
    for con in cons:
        base = con.path_from_id()
        paths.update((base + ".mute", base + ".influence"))
    mine = [fc for fc in anim.drivers
            if fc.mute and fc.data_path in paths and driver_key(fc) in ours]
    if not mine:
        return None
    return ("%d driver(s) switching the IK constraints on and off (mute/influence, e.g. a pole "
            "switch) are muted with them so the baked pose stays: the switch no longer acts "
            "while they are muted" % len(mine))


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
    driven = muted_drivers_note(rig.obj, goals)
    if driven:
        notes.append(driven)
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


def frame_list(frame_start, frame_end, step):
    """The frames a bake visits: start, start+step, ... up to end inclusive (nla.bake's rule)."""
    if frame_end < frame_start:
        raise GoalError("frame range is empty: end %d is before start %d" % (frame_end, frame_start))
    if step < 1:
        raise GoalError("step must be >= 1, not %d" % step)
    return [float(f) for f in range(frame_start, frame_end + 1, step)]
