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
from .goals import chain_bones, check_finite, ik_constraints, pose_bones_needed
from .rig import PoseReader


@contextmanager
def mute_flags(constraints, mute):
    """Set every constraint's mute flag to `mute` while the block runs (muted: True, unmuted:
    False); restore every flag after, whatever happens."""
    saved = [(con, con.mute) for con in constraints]
    try:
        for con, _ in saved:
            con.mute = mute
        yield
    finally:
        for con, was in saved:
            con.mute = was


def muted(constraints):
    """Mute `constraints` while the block runs (mute_flags)."""
    return mute_flags(constraints, True)


def unmuted(constraints):
    """The opposite of muted(): let Blender solve them while the block runs."""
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
    refs = D.goal_refs(goals) + D.driver_refs((obj, obj.data))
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
    if any(solved.reads(t, s) for t, s in D.driver_refs((obj, obj.data))):
        return [], "a driver on armature '%s' reads the bones the IK moves" % obj.name
    return ik, None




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
    cons, reason = sampling_plan(rig, goals) if mute else ([], None)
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
    def each(k):
        reader.sample()
        sample_targets(rig, goals, targets)

    view_layer = bpy.context.view_layer
    with left_out(view_layer, keep) if keep is not None else nullcontext(0) as n_out, muted(cons):
        if info is not None:
            info["left_out"] = n_out
        frame_loop(scene, frames, each, times=times, progress=progress)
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


