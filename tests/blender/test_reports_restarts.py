# SPDX-License-Identifier: GPL-3.0-or-later
"""Every frame solved, or said (issue #9 item 4, the add-on side): restarts and a time cap per
frame in the operators and scene settings, defaults equal to the core's, and the frames that did
not converge named in the bake's and compare's reports and results.

Oracles: the core's own defaults (IK.options of an IK built here, not by the add-on), geometry
(a target farther from the chain's root than the chain is long cannot be reached by a chain that
does not stretch) and the core's per-attempt count (SolveResult.attempts, through solve_ik).
"""
import json
from array import array

import bpy
import pytest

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


def test_restarts_reach_the_core(clean_scene, marey_addon, capfd):
    """An unreachable goal never converges, so the core spends every restart it is given: its
    attempt count (SolveResult.attempts) shows in solve_ik's report."""
    m = marey_modules(marey_addon)
    obj = chain_rig(3)
    target = add_empty("Target", (0.0, 2.0 * REACH, 1.0))
    add_ik(obj, "b02", target, 3)
    bpy.context.view_layer.objects.active = obj
    _reports(capfd)
    assert bpy.ops.marey.solve_ik(restarts=3, max_iterations=5) == {'FINISHED'}
    assert bpy.ops.marey.solve_ik(restarts=0, max_iterations=5) == {'FINISHED'}
    log = _reports(capfd)
    (kind3, msg3), (kind0, msg0) = log
    assert kind3 == kind0 == 'WARNING'
    assert "NOT converged" in msg3 and "3 restart(s)" in msg3
    assert "restart" not in msg0


def test_the_scene_settings_give_restarts_and_time_cap_to_the_bake(clean_scene, marey_addon):
    _rig()
    settings = bpy.context.scene.marey
    settings.restarts, settings.time_cap = 7, 0.5
    assert bpy.ops.marey.bake_ik() == {'FINISHED'}
    summary = json.loads(bpy.context.scene["marey_bake_last"])
    assert (summary["restarts"], summary["time_cap"]) == (7, pytest.approx(0.5))
