# SPDX-License-Identifier: GPL-3.0-or-later
"""Sampling the goals over frames: the plan (what may be muted or left out), the one frame_set
loop, and muting while it runs.

Sampling is one pass over the frames: frame_set per frame (drivers, parents and constraints of
the targets all evaluate as Blender evaluates them), then the targets' world matrices are brought
into the armature's space with that frame's matrix_world inverse. While sampling, the rig's
constraints are muted when no sampled value can depend on them (sampling_plan, from
dependencies.py's walk): Blender then does not solve what marey is about to solve. Every flag
changed for the pass (mute, hide_viewport, selection) and the scene's frame are restored
afterwards, whatever happens.
"""
import math
import time
from array import array
from contextlib import contextmanager, nullcontext

import bpy

from . import dependencies as D
from .goals import GoalError, chain_bones, check_finite, ik_constraints, ik_trees, \
    pose_bones_needed
from .rig import PoseReader


@contextmanager
def mute_flags(constraints, mute, drivers=()):
    """Set every constraint's mute flag to `mute` while the block runs (muted: True, unmuted:
    False), and every driver F-curve in `drivers` to the same; restore every flag after,
    whatever happens."""
    saved = [(con, con.mute) for con in constraints]
    saved_drivers = [(fc, fc.mute) for fc in drivers]
    try:
        for fc, _ in saved_drivers:
            fc.mute = mute
        for con, _ in saved:
            con.mute = mute
        yield
    finally:
        for con, was in saved:
            con.mute = was
        for fc, was in saved_drivers:
            fc.mute = was


def muted(constraints):
    """Mute `constraints` while the block runs (mute_flags), and the drivers writing their `mute`
    or `influence` (dependencies.constraint_drivers): a live one would switch the constraint back
    on at the next frame_set (Rigify's pole switch)."""
    constraints = list(constraints)
    drivers = []
    by_owner = {}
    for con in constraints:
        by_owner.setdefault(con.id_data.as_pointer(), (con.id_data, []))[1].append(con)
    for obj, cons in by_owner.values():
        drivers += D.constraint_drivers(obj, cons)
    return mute_flags(constraints, True, drivers)


def unmuted(constraints):
    """The opposite of muted(): let Blender solve them while the block runs (their drivers are
    left as they are: a live switch still decides, as in the rig)."""
    return mute_flags(constraints, False)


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



def constrained_ancestors(rig, goals):
    """Skeleton indices of the chains' non-solved ancestors whose evaluated pose can differ from
    the FK of their basis: those with a live constraint on themselves or on one of their own
    ancestors (Rigify's swing bones: a Damped Track turning the whole limb). Sorted, parents
    first. Their pose is sampled from Blender's evaluation (pose_bone.matrix) and turned into the
    basis the core's FK reproduces (Skeleton.basis_from_matrices); the others keep their
    channels (exact in double, no float32 round trip)."""
    solved = set(chain_bones(goals))
    out = []
    constrained = set()
    for i in pose_bones_needed(rig, goals):  # parents first
        p = rig.parents[i]
        if p in constrained or any(not c.mute for c in rig.pose_bone(i).constraints):
            constrained.add(i)
        if i in constrained and i not in solved:
            out.append(i)
    return out


def _moved_names(rig, bones):
    """Names of `bones` (skeleton indices) and of every bone below them."""
    moved = {rig.names[i] for i in bones}
    for b in rig.obj.data.bones:
        if any(p.name in moved for p in b.parent_recursive):
            moved.add(b.name)
    return moved


def usable_ancestors(rig, goals, ancestors):
    """The `ancestors` (constrained_ancestors) whose evaluated pose can be sampled: not those
    that depend on the bones moved by an IK tree they are an ancestor of (a cycle: that IK is
    about to change them), which keep their basis channels. An ancestor depending on another
    tree's bones (Rigify's quadruped: the thigh's swing bone tracks a target that follows the
    foot, solved by a tree below) is sampled with that IK live (sampling_plan then mutes no IK),
    so Blender's own solution of that tree feeds it, as in Blender."""
    if not ancestors:
        return []
    trees = ik_trees(rig, goals)
    tree_bones = [sorted({b for gi in t for b in goals[gi].bones}) for t in trees]
    walks = [D.Dependencies(rig, (lambda moved: lambda name: name in moved)(_moved_names(rig, bs)))
             for bs in tree_bones]
    above = [set() for _ in trees]  # per tree: its chains' ancestors (skeleton indices)
    for k, bs in enumerate(tree_bones):
        for b in bs:
            p = rig.parents[b]
            while p >= 0 and p not in above[k]:
                above[k].add(p)
                p = rig.parents[p]
    return [i for i in ancestors
            if not any(i in above[k] and walks[k].reads(rig.obj, rig.names[i])
                       for k in range(len(trees)))]


def sampling_plan(rig, goals, evaluated=()):
    """Which constraints of the rig the sampling pass may mute, and why not more.

    Returns (constraints to mute, reason or None): every live constraint of the rig's pose bones
    when nothing sampled reads the rig's pose; else its live IK constraints when nothing sampled
    reads a bone they move (chain bones and their descendants); else nothing (the reason says
    which goal depends on the solve), and Blender's own evaluation gives the targets.
    `evaluated`: the skeleton indices whose evaluated pose matrix is sampled
    (constrained_ancestors): their constraints must stay live, and they must not depend on the
    bones the IK moves. Only the drivers writing into a sampled bone (the chains and their
    ancestors) count: a finger's driver reading the hand changes nothing sampled."""
    obj = rig.obj
    moved = _moved_names(rig, chain_bones(goals))  # and their descendants, moved with them
    needed = [rig.names[i] for i in pose_bones_needed(rig, goals)]
    sampled_drivers = (D._variable_refs(D.drivers_writing(obj, needed))
                       + D.driver_refs((obj.data,)))
    refs = D.goal_refs(goals) + sampled_drivers + [(obj, rig.names[i]) for i in evaluated]
    live = [c for pb in obj.pose.bones for c in pb.constraints if not c.mute]
    ik = [c for _, c in ik_constraints(obj, include_muted_by_marey=False)]
    ik += [g.constraint for g in goals if g.constraint is not None and g.constraint not in ik]
    any_bone = D.Dependencies(rig, lambda name: True)
    if not any(any_bone.reads(t, s) for t, s in refs):
        return live + [c for c in ik if c not in live], None
    solved = D.Dependencies(rig, lambda name: name in moved)
    for g in goals:
        for what, t, s in (("target", g.target, g.subtarget),
                           ("pole target", g.pole_target, g.pole_subtarget)):
            if t is not None and solved.reads(t, s):
                return [], ("%s: its %s depends on the bones the IK moves" % (g.label, what))
    for i in evaluated:
        if solved.reads(obj, rig.names[i]):
            return [], ("bone '%s' (an ancestor of a chain) depends on the bones the IK moves"
                        % rig.names[i])
    if any(solved.reads(t, s) for t, s in sampled_drivers):
        return [], ("a driver writing into a bone the solve reads on armature '%s' reads the "
                    "bones the IK moves" % obj.name)
    return ik, None


class MatrixReader:
    """Blender's evaluated pose matrices of every pose bone, one foreach_get per frame (float32,
    Blender's column-major storage), and their conversion into the base poses of the bones
    given (Skeleton.basis_from_matrices)."""

    def __init__(self, rig):
        self.rig = rig
        self._frame = array('f', bytes(4 * 16 * rig.n_pose))
        self._all = array('f')

    def sample(self):
        self.rig.obj.pose.bones.foreach_get("matrix", self._frame)
        self._all.extend(self._frame)

    def into(self, skel, bones, base):
        """Replace the basis of `bones` (skeleton indices, sorted) in base (N*n*10) by the one
        the core's FK maps to Blender's evaluated matrix; returns the largest residual."""
        if not bones:
            return 0.0
        try:
            return skel.basis_from_matrices(self._all, bones, base,
                                            rows=[self.rig.pose_index[i] for i in bones],
                                            layout="column")
        except ValueError as err:  # a NaN or singular evaluated matrix: said, not a traceback
            raise GoalError("armature '%s': Blender's evaluated pose of a chain's ancestor "
                            "cannot be used (%s)" % (self.rig.obj.name, err)) from None


def _tree_walks(rig, goals):
    """depends(a, b) for goals.ik_trees: whether tree a's sampled inputs (its targets and poles,
    its chains' evaluated ancestors) read a bone tree b moves (b's chain bones and what hangs
    below them), by the dependency walk."""
    evaluated = set(usable_ancestors(rig, goals, constrained_ancestors(rig, goals)))
    walks = {}

    def walk(tree):
        key = tuple(tree)
        if key not in walks:
            moved = _moved_names(rig, {b for gi in tree for b in goals[gi].bones})
            walks[key] = D.Dependencies(rig, lambda name: name in moved)
        return walks[key]

    def ancestors(tree):
        out = set()
        for gi in tree:
            p = rig.parents[goals[gi].bones[-1]]
            while p >= 0:
                out.add(p)
                p = rig.parents[p]
        return sorted(out & evaluated)

    def depends(a, b):
        w = walk(b)
        for gi in a:
            g = goals[gi]
            for t, s in ((g.target, g.subtarget), (g.pole_target, g.pole_subtarget)):
                if t is not None and w.reads(t, s):
                    return True
        return any(w.reads(rig.obj, rig.names[i]) for i in ancestors(a))

    return depends, ancestors


class TreeResampler:
    """Sampling again, for an IK tree whose inputs follow bones an earlier tree solves, with
    marey's own solution of those bones shown (goals.solve_trees' resample): per frame,
    frame_set, the solved bones' basis set from marey's poses (IK constraints and their drivers
    muted, so Blender shows them), view_layer.update(), then the tree's targets and its chains'
    evaluated ancestors are read. Everything set is put back afterwards. Without it such a tree
    would see Blender's own solution of the earlier trees, which differs from marey's wherever
    the solution is not unique (Blender's IK stretches in reach: RIGIFY_NOTES cause 6)."""

    def __init__(self, scene, rig, goals, frames, depends, ancestors):
        self.scene, self.rig, self.goals, self.frames = scene, rig, goals, frames
        self.depends, self.ancestors = depends, ancestors
        self.passes = 0

    def __call__(self, tree, poses, solved):
        from .rig import write_pose
        rig, goals = self.rig, self.goals
        solved_goals = [gi for gi in range(len(goals))
                        if set(goals[gi].bones) <= set(solved) and gi not in tree]
        if not any(self.depends(tree, [gi]) for gi in solved_goals):
            return None
        sub_goals = [goals[gi] for gi in tree]
        n = rig.n
        targets = array('d')
        matrices = MatrixReader(rig)
        evaluated = self.ancestors(tree)
        obj = rig.obj
        cons = [c for _, c in ik_constraints(obj)]
        cons += [g.constraint for g in goals
                 if g.constraint is not None and g.constraint not in cons]
        saved = []
        for i in solved:
            pb = rig.pose_bone(i)
            saved.append((pb, pb.rotation_mode, tuple(pb.rotation_quaternion),
                          tuple(pb.rotation_euler), tuple(pb.rotation_axis_angle), tuple(pb.scale)))
        view_layer = bpy.context.view_layer

        def each(k):
            write_pose(rig, poses[k * n * 10:(k + 1) * n * 10], solved, keep_mode=True,
                       write_scale=solved)
            view_layer.update()
            matrices.sample()
            sample_targets(rig, sub_goals, targets)

        try:
            with muted(cons):
                frame_loop(self.scene, self.frames, each)
        finally:
            for pb, mode, q, e, aa, sc in saved:
                pb.rotation_mode = mode
                pb.rotation_quaternion, pb.rotation_euler, pb.rotation_axis_angle = q, e, aa
                pb.scale = sc
        check_finite(sub_goals, self.frames, targets)
        base = array('d', poses)
        matrices.into(rig.skeleton(), evaluated, base)
        self.passes += 1
        return targets, base


def tree_plan(scene, rig, goals, frames):
    """(trees in solve order, resample or None) for goals.solve_trees: Blender's IK trees
    ordered by hierarchy and by what their inputs read; a TreeResampler when some tree's inputs
    read another tree's bones."""
    if len(goals) < 2:
        return [list(range(len(goals)))], None
    depends, ancestors = _tree_walks(rig, goals)
    trees = ik_trees(rig, goals, depends)
    if len(trees) < 2:
        return trees, None
    if not any(depends(a, b) for a in trees for b in trees if a is not b):
        return trees, None
    return trees, TreeResampler(scene, rig, goals, frames, depends, ancestors)


def frame_loop(scene, frames, each, times=None, progress=None):
    """The one frame_set loop: for every frame (fractional frames as subframes), frame_set, then
    each(k); `times` (a list) receives each frame_set's seconds, progress(k) is called after each
    frame. The scene's frame and subframe are restored afterwards, whatever happens."""
    old_frame, old_sub = scene.frame_current, scene.frame_subframe
    try:
        for k, f in enumerate(frames):
            fi = int(math.floor(f))
            t0 = time.perf_counter()
            scene.frame_set(fi, subframe=f - fi)
            if times is not None:
                times.append(time.perf_counter() - t0)
            each(k)
            if progress is not None:
                progress(k)
    finally:
        scene.frame_set(old_frame, subframe=old_sub)


def sample(scene, rig, goals, frames, progress=None, mute=True, times=None, info=None):
    """One pass over `frames`: returns (targets N*G*10, base poses N*n*10), float64.

    mute=True: the constraints sampling_plan allows are muted while sampling (Blender then
    evaluates neither marey's goals nor anything that cannot change a sampled value), and every
    mute flag is restored exactly afterwards, whatever happens; mute='ik': only the rig's IK
    constraints, when allowed (compare_ik times Blender without IK but with everything else);
    mute=False: nothing. With mute=True, objects nothing sampled reads are also left out of the
    evaluation (left_out) and restored. The scene's frame is restored too. progress(k) is called
    after each frame when given; `times`, a list, receives the seconds each frame_set took;
    `info`, a dict, receives 'muted' (how many constraints were muted), 'unmuted_because' (None or why the IK
    stayed live) and 'left_out' (how many objects were not evaluated)."""
    targets = array('d')
    reader = PoseReader(rig, pose_bones_needed(rig, goals))
    evaluated = constrained_ancestors(rig, goals)
    cons, reason = sampling_plan(rig, goals, evaluated) if mute else ([], None)
    evaluated = usable_ancestors(rig, goals, evaluated)
    matrices = MatrixReader(rig) if evaluated else None
    # compare_ik's mute='ik' times Blender's whole scene without IK: nothing is left out there
    keep = D.objects_needed(rig, goals) if mute is True else None
    if mute == 'ik' and cons:
        # as_pointer(): bpy makes a new Python wrapper at every access, id() would differ
        ik = {c.as_pointer() for _, c in ik_constraints(rig.obj, include_muted_by_marey=False)}
        ik |= {g.constraint.as_pointer() for g in goals if g.constraint is not None}
        cons = [c for c in cons if c.as_pointer() in ik]
    if info is not None:
        info["muted"] = len(cons)
        info["unmuted_because"] = reason
        info["evaluated_ancestors"] = len(evaluated)
    def each(k):
        reader.sample()
        if matrices is not None:
            matrices.sample()
        sample_targets(rig, goals, targets)

    view_layer = bpy.context.view_layer
    with left_out(view_layer, keep) if keep is not None else nullcontext(0) as n_out, muted(cons):
        if info is not None:
            info["left_out"] = n_out
        frame_loop(scene, frames, each, times=times, progress=progress)
    check_finite(goals, frames, targets)
    base = reader.poses()
    if matrices is not None:
        residual = matrices.into(rig.skeleton(), evaluated, base)
        if info is not None:
            info["ancestor_residual"] = residual
    return targets, base


def sample_current(rig, goals):
    """Targets and base pose at the current frame, without changing it (solve_ik); the chains'
    constrained ancestors as Blender evaluates them (as sample())."""
    targets = array('d')
    sample_targets(rig, goals, targets)
    check_finite(goals, [rig.obj.users_scene[0].frame_current if rig.obj.users_scene else 0],
                 targets)
    reader = PoseReader(rig)
    reader.sample()
    base = reader.poses()
    evaluated = usable_ancestors(rig, goals, constrained_ancestors(rig, goals))
    if evaluated:
        matrices = MatrixReader(rig)
        matrices.sample()
        matrices.into(rig.skeleton(), evaluated, base)
    return targets, base
