# SPDX-License-Identifier: GPL-3.0-or-later
"""Every frame solved, or said (issue #9 item 4, the add-on side): restarts and a time cap per
frame in the operators and scene settings, defaults equal to the core's, and the frames that did
not converge named in the bake's and compare's reports and results.

Oracles: the core's own defaults (IK.options of an IK built here, not by the add-on), geometry
(a target farther from the chain's root than the chain is long cannot be reached by a chain that
does not stretch) and the core's per-frame convergence with restarts off and on.
"""
import json
from array import array

import bpy
import pytest

from fcurve_snapshot import fcurves_of
from rigs import add_empty, add_ik, chain_rig, key_location, marey_modules

FRAMES = 8
FAR_FRAMES = (3, 7)  # the target is out of reach on these frames only
REACH = 3.0          # chain_rig(3): three bones of length 1 (slightly bent: reach < 3)


def _rig():
    """A 3-bone chain whose IK target is keyed on every frame: within reach, except FAR_FRAMES."""
    obj = chain_rig(3)
    target = add_empty("Target")
    keys = [(f, (0.0, 2.0 * REACH, 1.0) if f in FAR_FRAMES else (0.5, 0.4 + 0.05 * f, 1.8))
            for f in range(1, FRAMES + 1)]
    key_location(target, keys)
    add_ik(obj, "b02", target, 3)
    bpy.context.view_layer.objects.active = obj
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, FRAMES
    return obj


def _core_options():
    """The C core's default options, from an IK of a two-bone chain built here."""
    import _marey
    rest = array('d', [1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0, 1.0] * 2)
    rest[7] = 0.0
    rest[4 * 1 + 16 + 3] = 1.0  # bone 1's head one unit up Y (row-major, translation column)
    skel = _marey.Skeleton([-1, 0], rest, [1.0, 1.0])
    skel.set_joint(0, "spherical")
    skel.set_joint(1, "spherical")
    return skel.ik([{"bone": 1, "chain": 2}]).options


def _reports(capfd):
    """The operator reports Blender printed since the last call (in background runs Blender prints
    each report as 'Info: ...' / 'Warning: ...'), as (kind, message) pairs."""
    out, err = capfd.readouterr()
    found = []
    for line in (out + "\n" + err).splitlines():
        for kind in ("Info", "Warning", "Error"):
            if line.startswith(kind + ": "):
                found.append((kind.upper(), line[len(kind) + 2:]))
    return found


def test_the_addon_defaults_for_restarts_and_time_cap_are_the_cores(clean_scene, marey_addon):
    core = _core_options()
    owners = [clean_scene.marey.bl_rna] + [getattr(bpy.ops.marey, name).get_rna_type()
                                           for name in ("solve_ik", "bake_ik", "compare_ik")]
    for owner in owners:
        rna = owner.properties
        assert rna["restarts"].default == core["restarts"], owner
        assert rna["time_cap"].default == pytest.approx(core["time_cap"]), owner


def test_bake_names_the_frames_that_did_not_converge(clean_scene, marey_addon, capfd):
    m = marey_modules(marey_addon)
    _rig()
    _reports(capfd)
    assert bpy.ops.marey.bake_ik(restarts=2, time_cap=0.25) == {'FINISHED'}
    log = _reports(capfd)
    summary = json.loads(bpy.context.scene["marey_bake_last"])
    assert summary["converged_frames"] == FRAMES - len(FAR_FRAMES)
    assert summary["failed_frames"] == list(FAR_FRAMES)
    assert (summary["restarts"], summary["time_cap"]) == (2, pytest.approx(0.25))
    [(kind, message)] = log
    assert kind == 'WARNING'
    assert "converged 6/8" in message and "2 frame(s) not converged: 3, 7" in message


def test_the_bake_keeps_only_the_first_failed_frames(clean_scene, marey_addon):
    m = marey_modules(marey_addon)
    obj = chain_rig(3)
    target = add_empty("Target", (0.0, 2.0 * REACH, 1.0))  # never reachable
    add_ik(obj, "b02", target, 3)
    bpy.context.view_layer.objects.active = obj
    n = m.compare.FAILED_FRAMES_KEPT + 5
    assert bpy.ops.marey.bake_ik(frame_start=10, frame_end=10 + n - 1, max_iterations=5) == {'FINISHED'}
    summary = json.loads(bpy.context.scene["marey_bake_last"])
    assert summary["converged_frames"] == 0
    assert summary["failed_frames"] == list(range(10, 10 + m.compare.FAILED_FRAMES_KEPT))


def test_compare_reports_the_frames_marey_did_not_converge(clean_scene, marey_addon, capfd):
    m = marey_modules(marey_addon)
    _rig()
    _reports(capfd)
    assert bpy.ops.marey.compare_ik(restarts=1) == {'FINISHED'}
    log = _reports(capfd)
    result = json.loads(bpy.context.scene["marey_compare_last"])
    s = result["summary"]
    assert s["marey"]["converged_frames"] == FRAMES - len(FAR_FRAMES)
    assert s["marey"]["failed_frames"] == list(FAR_FRAMES)
    assert s["restarts"] == 1
    [(kind, message)] = log
    assert "converged 6/8" in message and "2 frame(s) not converged: 3, 7" in message


# A limited 7-joint arm (the KUKA iiwa's layout: twist +-170 deg about the bone, bend +-120 deg
# about X, alternating) and its joint limits, for goals a warm start often misses.
ARM_LENGTHS = (0.36, 0.2045, 0.2155, 0.1845, 0.2155, 0.081, 0.126)
ARM_LIMITS_DEG = (170, 120, 170, 120, 170, 120, 175)
ARM_FRAMES = 40
ARM_RESTARTS = 50


def _limited_arm(rng):
    """The arm with an IK constraint (position and rotation) on a target keyed (constant) on every
    frame at the tip's pose for random joint angles within the limits: every goal reachable, no
    two frames related (bench_bake.py's arm7 case, smaller)."""
    import math
    from mathutils import Matrix
    from rigs import edit_bones, new_armature
    specs, z = [], 0.0
    for i, length in enumerate(ARM_LENGTHS):
        specs.append({"name": "j%d" % i, "head": (0.0, 0.0, z), "tail": (0.0, 0.0, z + length),
                      "parent": "j%d" % (i - 1) if i else None, "connect": i > 0})
        z += length
    obj = edit_bones(new_armature("Arm7"), specs)
    for i, pb in enumerate(obj.pose.bones):
        lim = math.radians(ARM_LIMITS_DEG[i])
        pb.rotation_mode = 'XYZ'
        if i % 2 == 0:
            pb.lock_ik_x = pb.lock_ik_z = True
            pb.use_ik_limit_y, pb.ik_min_y, pb.ik_max_y = True, -lim, lim
        else:
            pb.lock_ik_y = pb.lock_ik_z = True
            pb.use_ik_limit_x, pb.ik_min_x, pb.ik_max_x = True, -lim, lim
    target = add_empty("ArmTarget")
    target.rotation_mode = 'QUATERNION'
    tip = obj.pose.bones[-1]
    for f in range(1, ARM_FRAMES + 1):
        for i, pb in enumerate(obj.pose.bones):
            a = rng.uniform(-1.0, 1.0) * math.radians(ARM_LIMITS_DEG[i])
            pb.rotation_euler = (0.0, a, 0.0) if i % 2 == 0 else (a, 0.0, 0.0)
        bpy.context.view_layer.update()
        rot = (obj.matrix_world @ tip.matrix).to_quaternion().to_matrix().to_4x4()
        target.matrix_world = Matrix.Translation(obj.matrix_world @ tip.tail) @ rot
        target.keyframe_insert("location", frame=f)
        target.keyframe_insert("rotation_quaternion", frame=f)
    for fc in fcurves_of(target):
        for k in fc.keyframe_points:
            k.interpolation = 'CONSTANT'
    for pb in obj.pose.bones:
        pb.rotation_euler = (0.0, 0.0, 0.0)
    add_ik(obj, tip.name, target, len(ARM_LENGTHS), use_rotation=True)
    bpy.context.view_layer.objects.active = obj
    return obj


def test_restarts_reach_the_core(clean_scene, marey_addon, rng):
    """Random unrelated goals of a limited arm: the warm start misses some frames; with restarts
    the core solves more of them (its own per-frame convergence, FramesResult)."""
    _limited_arm(rng)
    converged = {}
    for r in (0, ARM_RESTARTS):
        assert bpy.ops.marey.bake_ik(frame_start=1, frame_end=ARM_FRAMES, restarts=r,
                                     mute_constraints=False) == {'FINISHED'}
        summary = json.loads(bpy.context.scene["marey_bake_last"])
        assert summary["restarts"] == r
        converged[r] = summary["converged_frames"]
    assert converged[0] < ARM_FRAMES  # the case needs restarts at all
    assert converged[ARM_RESTARTS] > converged[0], converged


def test_the_scene_settings_give_restarts_and_time_cap_to_the_bake(clean_scene, marey_addon):
    _rig()
    settings = bpy.context.scene.marey
    settings.restarts, settings.time_cap = 7, 0.5
    assert bpy.ops.marey.bake_ik() == {'FINISHED'}
    summary = json.loads(bpy.context.scene["marey_bake_last"])
    assert (summary["restarts"], summary["time_cap"]) == (7, pytest.approx(0.5))
