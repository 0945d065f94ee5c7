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

# Custom property on the armature object listing the constraints marey muted after a bake
# ("bone\tconstraint" strings): the IK ones stay goals of later bakes, unlike constraints the
# user muted; the others are the chains' rotation-only constraints (ROTATION_ONLY).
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
        self.bone_names = [rig.names[i] for i in self.bones]  # kept by remap()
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
    notes += chain_constraint_notes(rig, goals)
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


# Constraints that only set a bone's rotation. On a bone of a solved IK chain, before or after
# the IK in its stack, Blender's IK overrides what they give (measured, Blender 3.4: a Limit
# Rotation on the IK bone changes nothing of its IK's result): the chain's constraints are
# evaluated first and the IK tree's solution replaces the chain's rotations. Once the IK is
# muted they would act on the baked pose instead, so the bake mutes them with it (recorded in
# MUTED_PROP like the IK): Blender then shows what its IK rig showed.
ROTATION_ONLY = ('LIMIT_ROTATION', 'COPY_ROTATION', 'DAMPED_TRACK', 'TRACK_TO', 'LOCKED_TRACK')


def chain_constraints(obj, goals):
    """(rotation-only, other): the live constraints other than IK on the bones of the goals'
    chains (armature object obj), as (bone name, constraint) pairs."""
    rot, other, seen = [], [], set()
    ours = set(obj.get(MUTED_PROP, ()))  # muted by an earlier bake: still ours
    for g in goals:
        for name in g.bone_names:
            pb = obj.pose.bones[name]
            for con in pb.constraints:
                key = (pb.name, con.name)
                if key in seen or con.type == 'IK' or con.influence == 0.0:
                    continue
                if con.mute and constraint_key(pb.name, con) not in ours:
                    continue
                seen.add(key)
                (rot if con.type in ROTATION_ONLY else other).append((pb.name, con))
    return rot, other


def chain_constraint_notes(rig, goals):
    """The reports' sentences on chain_constraints: the rotation-only ones are muted with the
    IK (what Blender shows); for the others marey cannot reproduce Blender's result exactly
    (Blender's IK keeps part of what they give, e.g. a scale or a location, and overrides the
    rotation): a warning."""
    rot, other = chain_constraints(rig.obj, goals)
    notes = []
    label = lambda pairs: ", ".join("'%s' (%s) on '%s'" % (c.name, c.type, b) for b, c in pairs)
    if rot:
        notes.append("Blender's IK overrides the rotation of %s on the solved chains: the bake "
                     "mutes them with the IK (Mute Constraints)" % label(rot))
    if other:
        notes.append("WARNING: %s on the solved chains: Blender's IK overrides part of what they "
                     "do; marey cannot reproduce that exactly, and with the IK muted they act on "
                     "the baked pose (check the result)" % label(other))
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


# --- IK trees: Blender's solve order -----------------------------------------------------------

def ik_trees(rig, goals, depends=None):
    """The goals grouped into Blender's IK trees, in the order Blender solves them: a list of
    lists of goal indices.

    Goals whose chains share a bone are one tree (Blender merges chains with a common root into
    one tree, marey solves shared bones together). A tree whose chains hang below a bone of
    another tree (Rigify's quadruped legs: MCH-foot_ik3's chain under MCH-thigh_ik2, the root
    of another chain) is solved after it, from its result: Blender evaluates the pose parents
    first and solves each tree when it reaches its root, so a later tree sees the earlier ones'
    solution. Ties keep the skeleton's parents-first order of the trees' roots. depends(a, b)
    (goal index lists; optional): whether tree a's sampled inputs (targets, poles, evaluated
    ancestors) read bones tree b moves; such a tree is solved after b too (Rigify's quadruped:
    the thigh chain's target follows the foot the lowest chain moves)."""
    G = len(goals)
    parent = list(range(G))

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    owner = {}
    for gi, g in enumerate(goals):
        for b in g.bones:
            if b in owner:
                parent[find(gi)] = find(owner[b])
            else:
                owner[b] = gi
    groups = {}
    for gi in range(G):
        groups.setdefault(find(gi), []).append(gi)
    trees = list(groups.values())
    bones_of = [set(b for gi in t for b in goals[gi].bones) for t in trees]
    tree_of_bone = {b: k for k, bs in enumerate(bones_of) for b in bs}
    after = [set() for _ in trees]  # tree k is solved after every tree in after[k]
    for k, bs in enumerate(bones_of):
        for b in bs:
            p = rig.parents[b]
            while p >= 0:
                other = tree_of_bone.get(p)
                if other is not None and other != k:
                    after[k].add(other)
                p = rig.parents[p]
    if depends is not None:
        for k in range(len(trees)):
            for j in range(len(trees)):
                if j != k and depends(trees[k], trees[j]):
                    after[k].add(j)
    order, done = [], set()
    roots = [min(bs) for bs in bones_of]
    while len(order) < len(trees):
        ready = [k for k in range(len(trees)) if k not in done and after[k] <= done]
        if not ready:  # a cycle cannot happen in a tree of bones; solve the rest together
            rest = sorted(k for k in range(len(trees)) if k not in done)
            order.append(rest[0])
            trees[rest[0]] = sorted(gi for k in rest for gi in trees[k])
            break
        k = min(ready, key=lambda k: roots[k])
        order.append(k)
        done.add(k)
    return [sorted(trees[k]) for k in order]


class TreesResult:
    """The IK.solve_frames result of several trees solved one after another (solve_trees): the
    same attributes, a frame converged when every tree converged on it."""

    def __init__(self, results, out, out_pose):
        self.frames = results[0].frames
        conv = [1.0 if all(r.frame_converged[k] for r in results) else 0.0
                for k in range(self.frames)]
        self.frame_converged = conv
        self.converged_frames = int(sum(conv))
        self.converged = self.converged_frames == self.frames
        self.max_position_error = max(r.max_position_error for r in results)
        self.max_orientation_error = max(r.max_orientation_error for r in results)
        self.mean_iterations = sum(r.mean_iterations for r in results)
        self.iterations = [sum(v) for v in zip(*(r.iterations for r in results))]
        self.position_errors = [max(v) for v in zip(*(r.position_errors for r in results))]
        self.orientation_errors = [max(v) for v in zip(*(r.orientation_errors for r in results))]
        self.seconds = [sum(v) for v in zip(*(r.seconds for r in results))]
        self.stats = results[-1].stats
        self.out, self.out_pose = out, out_pose
        self.trees = len(results)


def solve_trees(make_ik, trees, goals, targets, base, out, n, out_pose=None, resample=None,
                **options):
    """IK.solve_frames tree by tree in Blender's order (ik_trees): each tree starts from the
    full poses the earlier trees solved (their bones are the later trees' ancestors, as Blender
    sees them). make_ik(goal list) -> IK. targets N*G*10, base N*n*10, out N*n*4 (and out_pose
    N*n*10 if given) as IK.solve_frames takes them. One tree: exactly IK.solve_frames.
    resample(tree, poses, solved bones) (optional) -> None, or (the tree's targets N*g*10, base
    N*n*10) sampled again with the earlier trees' solution shown (sampling.TreeResampler)."""
    from array import array
    if len(trees) <= 1:
        return make_ik(goals).solve_frames(targets, base, out, out_pose=out_pose, **options)
    G = len(goals)
    N = len(targets) // (G * TARGET_STRIDE)
    current = base
    results = []
    moved_by = []
    solved = []
    for tree in trees:
        g = len(tree)
        again = resample(tree, current, solved) if resample is not None and solved else None
        if again is not None:
            sub, current = again
        else:
            sub = array('d', bytes(8 * N * g * TARGET_STRIDE))
            for j, gi in enumerate(tree):  # one strided copy per goal and component
                for c in range(TARGET_STRIDE):
                    sub[j * TARGET_STRIDE + c::g * TARGET_STRIDE] = \
                        targets[gi * TARGET_STRIDE + c::G * TARGET_STRIDE]
        stage_out = array('d', bytes(8 * N * n * 4))
        stage_pose = array('d', bytes(8 * N * n * 10))
        results.append(make_ik([goals[gi] for gi in tree]).solve_frames(
            sub, current, stage_out, out_pose=stage_pose, **options))
        moved_by.append((stage_out, sorted({b for gi in tree for b in goals[gi].bones})))
        solved = sorted(set(solved) | set(moved_by[-1][1]))
        current = stage_pose
    # out: every bone as the last tree's poses hold it, each tree's bones from its own solve
    # (sign-continuous in time as solve_frames makes them)
    out[:] = results[-1].out
    for stage_out, bones in moved_by:
        for b in bones:
            for c in range(4):
                out[b * 4 + c::n * 4] = stage_out[b * 4 + c::n * 4]
    if out_pose is not None:
        out_pose[:] = current
    return TreesResult(results, out, out_pose)


class TreesSolveResult:
    """IK.solve's result of several trees solved one after another (solve_trees_once): the
    attributes solve_ik reads; converged when every tree converged."""

    def __init__(self, results, pose):
        self.pose = pose
        self.converged = all(r.converged for r in results)
        self.iterations = sum(r.iterations for r in results)
        self.attempts = max(r.attempts for r in results)
        self.position_error = max(r.position_error for r in results)
        self.orientation_error = max(r.orientation_error for r in results)
        self.trees = len(results)


def solve_trees_once(make_ik, trees, goals, targets, base, resample=None, **options):
    """IK.solve at one frame, tree by tree in Blender's order as solve_trees does over frames:
    each tree starts from the pose the earlier ones solved; resample as in solve_trees (one
    frame). One tree: exactly IK.solve."""
    from array import array
    if len(trees) <= 1:
        return make_ik(goals).solve(targets, base, **options)
    current = array('d', base)
    results, solved = [], []
    for tree in trees:
        again = resample(tree, current, solved) if resample is not None and solved else None
        if again is not None:
            sub, current = again
        else:
            sub = array('d')
            for gi in tree:
                sub.extend(targets[gi * TARGET_STRIDE:(gi + 1) * TARGET_STRIDE])
        r = make_ik([goals[gi] for gi in tree]).solve(sub, current, **options)
        results.append(r)
        current = array('d', r.pose)
        solved = sorted(set(solved) | {b for gi in tree for b in goals[gi].bones})
    return TreesSolveResult(results, current)
