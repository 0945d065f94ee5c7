# SPDX-License-Identifier: GPL-3.0-or-later
"""marey's IK operators: marey.solve_ik, marey.bake_ik, marey.compare_ik.

Thin: they read the rig (rig.py) and the goals (goals.py), sample them (sampling.py), call the
core (_marey, through one IK workspace: Skeleton.ik) once, and write through bone_rotation.py /
fcurves.py; compare_ik's measurement is compare.py's. Every failure is reported
(errors.ReportingOperator: a MareyError as itself, anything else as an internal error) and
CANCELLED with nothing changed: all checks and all sampling happen before the first write, and a
failure during the write puts back everything written so far (transaction.Transaction).

A setting not given explicitly to an operator comes from the scene's settings (scene.marey,
props.py), so the panel, the redo panel and scripts agree.
"""
import json
import time
from array import array

import bpy
from bpy.props import BoolProperty, IntProperty, StringProperty

from . import props
from .errors import MareyError, ReportingOperator

# Scene custom properties where the last run's numbers are kept for scripts, tests and the CLI
# (JSON strings: ID properties cannot hold nested dicts of floats portably across versions).
BAKE_RESULT_PROP = "marey_bake_last"
COMPARE_RESULT_PROP = "marey_compare_last"

_PREFER = {"PREVIOUS": "previous", "REST": "rest", "NONE": None}


def _armature_problem(context):
    """None if the context has an armature to work on, else why not (for poll and execute)."""
    obj = context.active_object
    if obj is None:
        return "no active object: select an armature"
    if obj.type != 'ARMATURE':
        return "active object '%s' is a %s, not an armature" % (obj.name, obj.type.lower())
    if obj.mode == 'EDIT':
        return "armature '%s' is in edit mode" % obj.name
    return None


def goal_props():
    """Explicit goal (instead of the rig's IK constraints): a chain reaching an object or bone."""
    return {
        "goal_bone": StringProperty(name="Bone", description="Explicit goal: the chain's tip bone "
                                    "(empty: use the armature's IK constraints)", default=""),
        "goal_chain": IntProperty(name="Chain Length", description="Explicit goal: bones in the "
                                  "chain (0: up to the root)", default=2, min=0, max=255),
        "goal_target": StringProperty(name="Target", description="Explicit goal: target object",
                                      default=""),
        "goal_subtarget": StringProperty(name="Target Bone", description="Explicit goal: a bone of "
                                         "the target armature", default=""),
    }


class _MareyIK(ReportingOperator):
    bl_options = {'REGISTER', 'UNDO'}

    # Settings copied from scene.marey when not given explicitly (see _apply_scene_defaults).
    _scene_settings = ()

    @classmethod
    def poll(cls, context):
        problem = _armature_problem(context)
        if problem is not None:
            cls.poll_message_set(problem[0].upper() + problem[1:])
            return False
        return True

    def draw(self, context):
        """The redo panel (Adjust Last Operation, F9): every property as Blender draws it, but the
        tolerance, whose default 1e-7 is below the six decimals a float field shows, is labelled
        with its value in scientific notation."""
        layout = self.layout
        layout.use_property_split = True
        for prop in self.properties.bl_rna.properties:
            name = prop.identifier
            if name == "rna_type" or prop.is_hidden:
                continue
            if name == "tolerance":
                layout.prop(self, name, text="Tolerance %.3g" % self.tolerance)
            else:
                layout.prop(self, name)

    def run(self, context):
        problem = _armature_problem(context)
        if problem is not None:
            raise MareyError(problem)
        self._apply_scene_defaults(context)
        return self._run(context)

    def _apply_scene_defaults(self, context):
        settings = getattr(context.scene, "marey", None)
        if settings is None:
            return
        # Read before any is set: setting a property makes is_property_set() true.
        given = {name for name in self._scene_settings if self.properties.is_property_set(name)}
        for name in self._scene_settings:
            if name not in given:
                setattr(self, name, getattr(settings, name))
        if "frame_start" in self._scene_settings:
            start, end = props.frame_range(context.scene, settings)  # what the panel shows
            if "frame_start" not in given:
                self.frame_start = start
            if "frame_end" not in given:
                self.frame_end = end

    # --- the shared front half: rig, goals, skeleton ---------------------------------------
    def _prepare(self, context):
        from . import goals as G
        from . import rig as R
        obj = context.active_object
        rig = R.Rig(obj)
        if self.goal_bone:
            target = bpy.data.objects.get(self.goal_target) if self.goal_target else None
            if self.goal_target and target is None:
                raise G.GoalError("goal on bone '%s': no object named '%s'"
                                  % (self.goal_bone, self.goal_target))
            goal_list = [G.explicit_goal(rig, self.goal_bone, self.goal_chain, target,
                                         self.goal_subtarget)]
        else:
            goal_list = G.constraint_goals(rig)
        G.check_goals(rig, goal_list)
        needed = G.pose_bones_needed(rig, goal_list)
        if len(needed) < rig.n:
            # Only the chains and their ancestors: everything after (sampling, the core, FK,
            # writing) works on those bones alone, with the same names.
            rig, new_index = rig.subset(needed)
            for g in goal_list:
                g.remap(new_index)
        skel = rig.skeleton()
        stretch = G.stretch_bones(goal_list)
        R.set_chain_joints(skel, rig, G.chain_bones(goal_list), stretch)
        moving = sorted({d[0] for d in skel.dofs()})
        stretch_set = set(stretch)
        stretching = {i for i in moving if i in stretch_set and rig.pose_bone(i).ik_stretch > 0.0}
        # Scale is written on the stretching bones and on the moving bones right below one: the
        # core (skeleton.h, stretch DOF) divides the parent's stretch out of a child's scale, as
        # Blender's IK compensates a chain child for its parent's stretch; a child that does not
        # stretch itself (ik_stretch 0) still needs that compensation keyed, or Blender's
        # evaluation of the baked curves stretches it with its parent.
        stretched = [i for i in moving if i in stretching or rig.parents[i] in stretching]
        chain_length = max(g.length for g in goal_list)
        return rig, goal_list, skel, moving, stretched, chain_length

    def _solver_kwargs(self, chain_length):
        return {"method": self.solver, "tol": self.tolerance * chain_length,
                "max_iter": self.max_iterations, "restarts": self.restarts,
                "time_cap": self.time_cap}

    def _ik(self, skel, goal_list, chain_length):
        """The core's IK workspace for these goals and this operator's solver settings (built
        once: Skeleton.ik)."""
        return skel.ik([g.as_dict() for g in goal_list], **self._solver_kwargs(chain_length))


class MAREY_OT_solve_ik(_MareyIK, bpy.types.Operator):
    """Solve the active armature's IK goals at the current frame and set the chain bones' rotations"""
    bl_idname = "marey.solve_ik"
    bl_label = "Solve IK"

    # keep_mode is not taken from the scene: solving one frame keeps each bone's own mode unless
    # the caller asks (the panel's Keep Rotation Mode is the bake's).
    _scene_settings = ("solver", "tolerance", "max_iterations", "restarts", "time_cap", "prefer",
                       "insert_keys", "mute_constraints")

    solver: props.solver_prop()
    tolerance: props.tolerance_prop()
    max_iterations: props.max_iterations_prop()
    restarts: props.restarts_prop()
    time_cap: props.time_cap_prop()
    prefer: props.prefer_prop()
    keep_mode: BoolProperty(name="Keep Rotation Mode", default=True,
                            description="Write each bone's rotation in its own mode")
    insert_keys: BoolProperty(name="Insert Keys", default=False,
                              description="Key the solved rotations at the current frame")
    mute_constraints: props.mute_constraints_prop()
    __annotations__.update(goal_props())

    def _run(self, context):
        from . import goals as G
        from . import rig as R
        from . import sampling as S
        from . import dependencies as D
        rig, goal_list, skel, moving, stretched, length = self._prepare(context)
        scene = context.scene
        with D.cached():
            targets, base = S.sample_current(rig, goal_list)
            prefer = _PREFER[self.prefer]
            if prefer == "previous":
                prefer = base  # one frame: "previous" is the pose the user had
            t0 = time.perf_counter()
            # Blender's IK trees one after another, as the bake solves them; not sampled again
            # with marey's solution shown (TreeResampler's frame_set would put the animation
            # back over the user's unkeyed pose): a tree reading an earlier one's bones sees
            # Blender's own solution of it, as evaluated now
            trees, _ = S.tree_plan(scene, rig, goal_list, [scene.frame_current])
            result = G.solve_trees_once(lambda goals: self._ik(skel, goals, length), trees,
                                        goal_list, targets, base, prefer=prefer)
            dt = time.perf_counter() - t0
        frame = context.scene.frame_current if self.insert_keys else None
        R.write_pose(rig, result.pose, moving, keep_mode=self.keep_mode, key_frame=frame,
                     write_scale=stretched)
        if self.mute_constraints:
            _mute_goal_constraints(rig.obj, goal_list)
        context.view_layer.update()
        attempts = getattr(result, "attempts", 1)
        self.report({'INFO'} if result.converged else {'WARNING'},
                    "Solved %d bone(s) in %.3f ms: %s, error %.3g (%.2g of the chain)%s%s"
                    % (len(moving), dt * 1e3, "converged" if result.converged else "NOT converged",
                       result.position_error, result.position_error / length,
                       ", %d restart(s)" % (attempts - 1) if attempts > 1 else "",
                       _notes_text(G.goal_notes(rig, goal_list, self.max_iterations))))
        return {'FINISHED'}


def _notes_text(notes):
    """goals.goal_notes for the end of a report."""
    return "".join("; note: %s" % note for note in notes)


def _mute_goal_constraints(obj, goal_list):
    """Mute the goals' IK constraints so the written pose shows, and the drivers writing their
    `mute` or `influence` (Rigify's pole switch), which would switch them back on at the next
    evaluation; remember which constraints and drivers marey muted (goals.MUTED_PROP,
    goals.MUTED_DRIVERS_PROP) so later bakes still use them as goals and the reports say the
    switch no longer acts (goals.goal_notes)."""
    from . import dependencies as D
    from . import goals as G
    keys = set(obj.get(G.MUTED_PROP, ()))
    driver_keys = set(obj.get(G.MUTED_DRIVERS_PROP, ()))
    cons = [g.constraint for g in goal_list if g.constraint is not None]
    for fc in D.constraint_drivers(obj, cons):
        if not fc.mute:
            fc.mute = True
            driver_keys.add(G.driver_key(fc))
    for g in goal_list:
        if g.constraint is not None and not g.constraint.mute:
            g.constraint.mute = True
            keys.add(G.constraint_key(g.owner, g.constraint))
    # rotation-only constraints on the chains: Blender's IK overrides them (goals.ROTATION_ONLY)
    for bone, con in G.chain_constraints(obj, goal_list)[0]:
        con.mute = True
        keys.add(G.constraint_key(bone, con))
    obj[G.MUTED_PROP] = sorted(keys)
    if driver_keys:
        obj[G.MUTED_DRIVERS_PROP] = sorted(driver_keys)


class _Progress:
    """window_manager.progress_begin / update / end around a block, ended whatever happens (wm
    None: no progress shown). Looked up by name at each run, so tests can watch it."""

    def __init__(self, wm, total):
        self.wm, self.total = wm, total

    def __enter__(self):
        if self.wm is not None:
            self.wm.progress_begin(0, self.total)
        return self

    def update(self, value):
        if self.wm is not None:
            self.wm.progress_update(value)

    def __exit__(self, *exc):
        if self.wm is not None:
            self.wm.progress_end()
        return False


class _RangeOp(_MareyIK):
    def _frames(self):
        from . import goals as G
        return G.frame_list(self.frame_start, self.frame_end, self.step)


def _bone_quats(out, n, i, count):
    """Bone i's quaternions over `count` frames from an N*n*4 buffer: one strided copy each."""
    q = array('d', bytes(8 * 4 * count))
    for c in range(4):
        q[c::4] = out[i * 4 + c::n * 4]
    return q


class MAREY_OT_bake_ik(_RangeOp, bpy.types.Operator):
    """Sample every IK goal over the frame range, solve all frames in one call to marey's core and
    write rotation F-curves for every solved bone"""
    bl_idname = "marey.bake_ik"
    bl_label = "Bake IK"

    _scene_settings = ("frame_start", "frame_end", "step", "solver", "tolerance", "max_iterations",
                       "restarts", "time_cap", "prefer", "mute_constraints", "keep_mode")

    frame_start: props.frame_start_prop()
    frame_end: props.frame_end_prop()
    step: props.step_prop()
    solver: props.solver_prop()
    tolerance: props.tolerance_prop()
    max_iterations: props.max_iterations_prop()
    restarts: props.restarts_prop()
    time_cap: props.time_cap_prop()
    prefer: props.prefer_prop()
    mute_constraints: props.mute_constraints_prop()
    keep_mode: props.keep_mode_prop()
    __annotations__.update(goal_props())

    def _run(self, context):
        from . import bone_rotation
        from . import dependencies as D
        from . import goals as G
        from . import sampling as S
        from .rig import POSE_STRIDE
        scene = context.scene
        rig, goal_list, skel, moving, stretched, length = self._prepare(context)
        frames = self._frames()
        N, n = len(frames), rig.n
        with _Progress(context.window_manager, N + len(moving)) as progress:
            t0 = time.perf_counter()
            sampling = {}
            # the dependency walks (sampling plan, evaluated ancestors, IK trees) read the rig's
            # drivers and constraints once for the whole bake
            with D.cached():
                targets, base = S.sample(scene, rig, goal_list, frames, info=sampling,
                                         progress=lambda k: progress.update(k + 1))
                t1 = time.perf_counter()
                out = array('d', bytes(8 * N * n * 4))
                out_pose = array('d', bytes(8 * N * n * POSE_STRIDE)) if stretched else None
                # Blender's IK trees one after another (quadruped legs: chains under chains, a
                # chain's target following another's foot: sampled again with marey's solution)
                trees, resample = S.tree_plan(scene, rig, goal_list, frames)
                result = G.solve_trees(lambda goals: self._ik(skel, goals, length), trees,
                                       goal_list, targets, base, out, n, out_pose=out_pose,
                                       resample=resample, prefer=_PREFER[self.prefer])
            t2 = time.perf_counter()
            frame_range = (float(self.frame_start), float(self.frame_end))
            modes = {}
            for i in moving:
                pb = rig.pose_bone(i)
                modes[i] = pb.rotation_mode if self.keep_mode and pb.rotation_mode != 'QUATERNION' else None
            # Everything the writes below may change, recorded first: a failure half way (in any
            # bone's write) puts it all back, since a CANCELLED operator leaves no undo step.
            txn = _write_transaction(rig, goal_list, moving, modes, stretched)
            with txn:
                for k, i in enumerate(moving):
                    pb = rig.pose_bone(i)
                    bone_rotation.write_bone_rotation(rig.obj, pb.name, frames, _bone_quats(out, n, i, N),
                                               frame_range=frame_range, mode=modes[i])
                    if i in stretched:
                        _write_scale(rig.obj, pb.name, frames, out_pose, n, i, frame_range)
                    progress.update(N + k + 1)
                if self.mute_constraints:
                    _mute_goal_constraints(rig.obj, goal_list)
            t3 = time.perf_counter()
        scene.frame_set(scene.frame_current)
        from .compare import failed_frames, failed_text
        converged = result.converged_frames
        failed = failed_frames(frames, result.frame_converged)
        summary = {
            "armature": rig.obj.name, "frames": N, "frame_start": self.frame_start,
            "frame_end": self.frame_end, "step": self.step, "bones": [rig.names[i] for i in moving],
            "goals": len(goal_list), "solver": self.solver, "chain_length": length,
            "converged_frames": converged,
            # the first compare.FAILED_FRAMES_KEPT frames that did not converge
            "failed_frames": failed,
            "restarts": self.restarts, "time_cap": self.time_cap,
            "max_position_error": result.max_position_error,
            "max_orientation_error": result.max_orientation_error,
            "mean_iterations": result.mean_iterations,
            "seconds": {"sample": t1 - t0, "solve": t2 - t1, "write": t3 - t2, "total": t3 - t0},
            # how many of the rig's constraints sampling muted, or why its IK stayed live
            "sampling": sampling,
            "notes": G.goal_notes(rig, goal_list, self.max_iterations),
        }
        scene[BAKE_RESULT_PROP] = json.dumps(summary)
        self.report({'INFO'} if converged == N else {'WARNING'},
                    "Baked %d frame(s) of %d bone(s) in %.3f s (sample %.3f, solve %.3f, write %.3f); "
                    "converged %d/%d, max error %.3g (%.2g of the chain)%s%s"
                    % (N, len(moving), t3 - t0, t1 - t0, t2 - t1, t3 - t2, converged, N,
                       summary["max_position_error"], summary["max_position_error"] / length,
                       failed_text(N - converged, failed), _notes_text(summary["notes"])))
        return {'FINISHED'}


def _write_transaction(rig, goal_list, moving, modes, stretched):
    """A transaction.Transaction holding what bake_ik's write may change: each moving bone's channels
    of the mode it is written in, its rotation mode and values, a stretched bone's scale curves,
    every constraint's mute flag, the mute flags of the drivers on the goals' mute/influence, and
    the muted-constraints and muted-drivers records (goals.MUTED_PROP, MUTED_DRIVERS_PROP)."""
    from . import dependencies as D
    from . import goals as G
    from .fcurves import bone_path
    from .transaction import Transaction
    obj = rig.obj
    txn = Transaction(obj)
    for i in moving:
        pb = rig.pose_bone(i)
        txn.bone_rotation(pb, modes[i] or 'QUATERNION')
        if i in stretched:
            txn.channel(bone_path(pb.name, "scale"), 3)
    txn.constraints(list(obj.constraints) + [c for pb in obj.pose.bones for c in pb.constraints]
                    + [g.constraint for g in goal_list if g.constraint is not None])
    # the drivers on the goals' mute/influence that _mute_goal_constraints mutes
    txn.drivers(D.constraint_drivers(obj, [g.constraint for g in goal_list
                                           if g.constraint is not None]))
    txn.id_property(obj, G.MUTED_PROP)
    txn.id_property(obj, G.MUTED_DRIVERS_PROP)
    return txn


def _write_scale(obj, name, frames, out_pose, n, i, frame_range):
    """Scale keys of a stretched bone (Blender's IK stretch writes scale) from the full poses."""
    from .fcurves import bone_path, channel_fcurves, replace_keys
    from .rig import POSE_STRIDE
    N = len(frames)
    values = array('d', bytes(8 * 3 * N))
    for c in range(3):
        values[c::3] = out_pose[i * POSE_STRIDE + 7 + c::n * POSE_STRIDE]
    fcurves = channel_fcurves(obj, bone_path(name, "scale"), 3, group=name)
    replace_keys(fcurves, frames, values, 3, frame_range=frame_range)


class MAREY_OT_compare_ik(_RangeOp, bpy.types.Operator):
    """Compare Blender's own IK constraints with marey's solver on the same goals, frame by frame:
    tip errors, the angle between the two solutions, and the time of each"""
    bl_idname = "marey.compare_ik"
    bl_label = "Compare IK"

    _scene_settings = ("frame_start", "frame_end", "step", "solver", "tolerance", "max_iterations",
                       "restarts", "time_cap", "prefer", "csv_path")

    frame_start: props.frame_start_prop()
    frame_end: props.frame_end_prop()
    step: props.step_prop()
    solver: props.solver_prop()
    tolerance: props.tolerance_prop()
    max_iterations: props.max_iterations_prop()
    restarts: props.restarts_prop()
    time_cap: props.time_cap_prop()
    prefer: props.prefer_prop()
    csv_path: StringProperty(name="CSV", description="Write per-frame results to this file "
                             "(empty: none)", subtype='FILE_PATH', default="")
    write_curves: BoolProperty(name="Write Curves", default=True,
                               description="Key the per-frame results (tip errors, angle, times) as "
                                           "F-curves of the scene's custom properties marey_compare_*, "
                                           "for the Graph Editor")
    __annotations__.update(goal_props())

    def _run(self, context):
        from . import compare
        from . import goals as G
        rig, goal_list, skel, moving, stretched, length = self._prepare(context)
        if not all(g.constraint is not None for g in goal_list):
            raise MareyError("comparing needs the rig's own IK constraints (Blender solves those); "
                             "leave the explicit goal empty")
        path = bpy.path.abspath(self.csv_path) if self.csv_path else ""
        if path:
            compare.check_csv_path(path)  # before the (possibly long) run, not failing at its end
        frames = self._frames()
        with _Progress(context.window_manager, 2 * len(frames)) as progress:
            result = compare.compare_run(context.scene, rig, goal_list, skel, moving, frames,
                                         self._solver_kwargs(length), _PREFER[self.prefer], length,
                                         progress=progress.update)
        if path:
            compare.write_csv(path, result)
            result["summary"]["csv"] = path
        result["summary"]["notes"] = G.goal_notes(rig, goal_list, self.max_iterations)
        if self.write_curves:
            compare.write_curves(context.scene, result)
            result["summary"]["curves"] = [prop for prop, _ in compare.CURVE_PROPS]
        context.scene[COMPARE_RESULT_PROP] = json.dumps(result)
        self.report({'INFO'}, compare.summary_line(result["summary"])
                    + _notes_text(result["summary"]["notes"]))
        return {'FINISHED'}


classes = (MAREY_OT_solve_ik, MAREY_OT_bake_ik, MAREY_OT_compare_ik)
