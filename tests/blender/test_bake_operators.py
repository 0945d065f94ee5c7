# SPDX-License-Identifier: GPL-3.0-or-later
"""What every marey IK operator shares: REGISTER and UNDO, poll messages, progress through
window_manager.progress_*, errors as reports (never a traceback) with nothing changed, the
sidebar panel and its defaults, compare_ik's CSV and summary, explicit bone goals."""
import csv
import json

import bpy
import pytest

from rigs import (add_empty, add_ik, chain_rig, edit_bones, key_location, marey_modules,
                  new_armature, scene_state)

IK_OPERATORS = ("solve_ik", "bake_ik", "compare_ik")


def _scene(frames=6):
    obj = chain_rig(3)
    target = add_empty("Target")
    key_location(target, [(1, (0.6, 0.3, 2.2)), (frames, (-0.5, 0.4, 2.0))])
    con = add_ik(obj, "b02", target, 3)
    bpy.context.view_layer.objects.active = obj
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, frames
    return obj, target, con


@pytest.mark.parametrize("name", IK_OPERATORS + ("rebake_rotation",))
def test_every_operator_has_register_and_undo(marey_addon, name):
    cls = getattr(bpy.types, "MAREY_OT_" + name, None)
    assert cls is not None, "MAREY_OT_%s is not registered" % name
    assert {'REGISTER', 'UNDO'} <= set(cls.bl_options)
    assert getattr(bpy.ops.marey, name).idname() == "MAREY_OT_" + name


@pytest.mark.parametrize("op", IK_OPERATORS)
@pytest.mark.parametrize("case,message", [("nothing", "No active object"),
                                          ("mesh", "is a mesh, not an armature"),
                                          ("edit", "is in edit mode")])
def test_poll_says_why_it_fails(clean_scene, marey_addon, op, case, message):
    obj, target, con = _scene()
    if case == "nothing":
        bpy.context.view_layer.objects.active = None
    elif case == "mesh":
        bpy.ops.mesh.primitive_cube_add()
    else:
        bpy.ops.object.mode_set(mode='EDIT')
    operator = getattr(bpy.ops.marey, op)
    assert not operator.poll()
    with pytest.raises(RuntimeError, match=message):
        operator()
    if case == "edit":
        bpy.ops.object.mode_set(mode='OBJECT')


class _Recorder:
    """Stands in for operators._Progress: records begin / update / end."""
    log = []

    def __init__(self, wm, total):
        assert wm is not None
        self.total = total

    def __enter__(self):
        _Recorder.log.append(("begin", self.total))
        return self

    def update(self, value):
        _Recorder.log.append(("update", value))

    def __exit__(self, *exc):
        _Recorder.log.append(("end", exc[0] is not None))
        return False


def _check_progress(log, total):
    assert log[0] == ("begin", total) and log[-1][0] == "end"
    assert [e for e in log if e[0] in ("begin", "end")] == [log[0], log[-1]]
    values = [v for kind, v in log if kind == "update"]
    assert values == sorted(values) and values[0] >= 1 and values[-1] == total


@pytest.mark.parametrize("op,total", [("bake_ik", 6 + 3), ("compare_ik", 2 * 6)])
def test_bake_and_compare_show_progress_from_start_to_end(clean_scene, marey_addon, monkeypatch, op, total):
    ops = marey_modules(marey_addon).operators
    monkeypatch.setattr(ops, "_Progress", _Recorder)
    _Recorder.log = []
    _scene(6)
    assert getattr(bpy.ops.marey, op)(frame_start=1, frame_end=6) == {'FINISHED'}
    _check_progress(_Recorder.log, total)  # bake: 6 frames sampled, then 3 bones written


def test_an_unexpected_failure_is_a_report_with_nothing_changed_and_progress_ended(clean_scene, marey_addon,
                                                                                  monkeypatch):
    m = marey_modules(marey_addon)
    monkeypatch.setattr(m.operators, "_Progress", _Recorder)
    _Recorder.log = []
    obj, target, con = _scene(6)
    real_sample = m.sampling.sample

    def failing_sample(*args, **kwargs):
        progress = kwargs["progress"]

        def boom(k):
            progress(k)
            if k == 3:
                raise ZeroDivisionError("deliberate")
        kwargs["progress"] = boom
        return real_sample(*args, **kwargs)

    monkeypatch.setattr(m.sampling, "sample", failing_sample)
    before = scene_state(obj)
    with pytest.raises(RuntimeError, match=r"marey.bake_ik: internal error: ZeroDivisionError: deliberate"):
        bpy.ops.marey.bake_ik(frame_start=1, frame_end=6)
    assert scene_state(obj) == before
    assert _Recorder.log[-1] == ("end", True)


class _Layout:
    """Records what a panel's draw() puts in its layout."""

    def __init__(self, log):
        self.log = log
        self.enabled = True

    def _child(self, *a, **k):
        return _Layout(self.log)

    row = column = box = split = _child

    def prop(self, data, name, **k):
        self.log.append(("prop", name))
        self._icon(k)

    def operator(self, idname, **k):
        self.log.append(("operator", idname))
        self._icon(k)

    def label(self, **k):
        self.log.append(("label", k.get("text")))
        self._icon(k)

    def _icon(self, k):
        if "icon" in k:
            self.log.append(("icon", k["icon"]))

    def separator(self, **k):
        pass


def test_the_sidebar_panel_shows_the_operators_and_the_settings(clean_scene, marey_addon):
    panel = bpy.types.MAREY_PT_ik
    assert (panel.bl_space_type, panel.bl_region_type, panel.bl_category) == ('VIEW_3D', 'UI', "Marey")
    _scene()
    log = []
    fake = type("P", (), {"layout": _Layout(log)})()
    panel.draw(fake, bpy.context)
    ops = {name for kind, name in log if kind == "operator"}
    assert {"marey.solve_ik", "marey.bake_ik", "marey.compare_ik"} <= ops
    props = {name for kind, name in log if kind == "prop"}
    assert {"frame_start", "frame_end", "step", "solver", "tolerance_text", "max_iterations",
            "restarts", "time_cap", "prefer", "mute_constraints", "keep_mode", "csv_path"} <= props


def test_every_icon_the_panels_use_exists_in_this_blender(clean_scene, marey_addon):
    """Icon names change between Blender versions (an unknown one is an error in draw()): each
    icon marey's panels ask for is in this Blender's icon enum."""
    icons = {i.identifier for i in bpy.types.UILayout.bl_rna.functions["operator"].parameters["icon"].enum_items}
    _scene()
    log = []
    fake = type("P", (), {"layout": _Layout(log)})()
    for panel in (bpy.types.MAREY_PT_ik, bpy.types.MAREY_PT_rebake):
        panel.draw(fake, bpy.context)
    used = {name for kind, name in log if kind == "icon"}
    assert len(used) >= 5 and used <= icons, used - icons


def test_the_settings_have_sensible_defaults(clean_scene, marey_addon):
    s = bpy.context.scene.marey
    assert s.use_scene_range and s.step == 1
    assert s.solver == "sdls" and s.prefer == "PREVIOUS"
    # the position tolerance, relative to the chain: a decade below the 1e-6 accuracy goal
    assert s.tolerance == pytest.approx(1e-7)
    # keep_mode on: Rigify's Euler IK controls (upper_arm_ik.L is ZXY) keep their mode
    assert s.mute_constraints and s.keep_mode and not s.insert_keys


def test_the_scene_settings_drive_the_operators(clean_scene, marey_addon):
    obj, target, con = _scene(8)
    scene = bpy.context.scene
    scene.marey.use_scene_range = False
    scene.marey.frame_start, scene.marey.frame_end, scene.marey.step = 2, 6, 2
    assert bpy.ops.marey.bake_ik() == {'FINISHED'}
    summary = json.loads(scene["marey_bake_last"])
    assert (summary["frame_start"], summary["frame_end"], summary["frames"]) == (2, 6, 3)


def test_compare_writes_every_column_of_every_frame_and_a_summary(clean_scene, marey_addon, tmp_path):
    m = marey_modules(marey_addon)
    _scene(5)
    path = tmp_path / "c.csv"
    assert bpy.ops.marey.compare_ik(frame_start=1, frame_end=5, csv_path=str(path)) == {'FINISHED'}
    result = json.loads(bpy.context.scene["marey_compare_last"])
    per, s = result["per_frame"], result["summary"]
    rows = list(csv.reader(open(path)))
    assert tuple(rows[0]) == m.compare.CSV_COLUMNS
    assert {"blender_tip_error", "marey_tip_error", "angle_deg", "blender_ms", "marey_ms",
            "marey_batch_ms"} <= set(rows[0])
    for k, row in enumerate(rows[1:]):
        assert [float(v) for v in row] == [per[c][k] for c in m.compare.CSV_COLUMNS]
    assert len(rows) == 6
    for side in ("blender", "marey"):
        assert s[side]["ms_per_frame"] > 0.0
        assert s[side]["max_tip_error"] == pytest.approx(max(per[side + "_tip_error"]))
    assert s["mean_angle_deg"] == pytest.approx(sum(per["angle_deg"]) / 5)
    assert s["csv"] == str(path)


def test_an_explicit_goal_can_be_a_bone(clean_scene, marey_addon):
    obj, target, con = _scene(4)
    obj.pose.bones["b02"].constraints.remove(con)
    ctrl = new_armature("Ctrl", location=(0.1, 0.2, 0.0))
    edit_bones(ctrl, [{"name": "hand", "head": (0.5, 0.2, 2.1), "tail": (0.5, 0.5, 2.1)}])
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.marey.solve_ik(goal_bone="b02", goal_chain=3, goal_target="Ctrl",
                                  goal_subtarget="hand") == {'FINISHED'}
    bpy.context.view_layer.update()
    head = ctrl.matrix_world @ ctrl.pose.bones["hand"].head
    tail = obj.matrix_world @ obj.pose.bones["b02"].tail
    assert (head - tail).length <= 1e-5 * 3.0


def test_an_explicit_goal_with_an_unknown_target_bone_is_refused(clean_scene, marey_addon):
    obj, target, con = _scene(4)
    ctrl = new_armature("Ctrl")
    edit_bones(ctrl, [{"name": "hand", "head": (0, 0, 0), "tail": (0, 0.3, 0)}])
    bpy.context.view_layer.objects.active = obj
    before = scene_state(obj)
    with pytest.raises(RuntimeError, match="bone 'nope' is not in 'Ctrl'"):
        bpy.ops.marey.bake_ik(frame_start=1, frame_end=4, goal_bone="b02", goal_chain=3,
                              goal_target="Ctrl", goal_subtarget="nope")
    assert scene_state(obj) == before


def test_compare_times_blender_without_ik_first_then_with_it(clean_scene, marey_addon, monkeypatch):
    """compare_ik's first pass (marey's sampling, whose frame_set times are Blender's cost
    without IK) has the IK muted, and only the IK: the second pass has it live."""
    ops = marey_modules(marey_addon).operators
    obj, target, con = _scene(4)
    other = obj.pose.bones["b00"].constraints.new('COPY_SCALE')
    other.target = target
    states = []

    class Watch(_Recorder):
        def update(self, value):
            states.append((value, con.mute, other.mute))

    monkeypatch.setattr(ops, "_Progress", Watch)
    assert bpy.ops.marey.compare_ik(frame_start=1, frame_end=4) == {'FINISHED'}
    assert states == [(k, True, False) for k in range(1, 5)] + [(k, False, False) for k in range(5, 9)]
    assert not con.mute and not other.mute


@pytest.mark.parametrize("where,message", [("missing/c.csv", "CSV folder '.*missing' does not exist"),
                                           ("", "is a folder")])
def test_compare_refuses_a_csv_path_it_cannot_write_before_running(clean_scene, marey_addon, tmp_path,
                                                                   monkeypatch, where, message):
    m = marey_modules(marey_addon)
    obj, target, con = _scene(4)
    ran = []
    monkeypatch.setattr(m.compare, "compare_run", lambda *a, **k: ran.append(1))
    before = scene_state(obj)
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.marey.compare_ik(frame_start=1, frame_end=4, csv_path=str(tmp_path / where))
    assert ran == [] and scene_state(obj) == before
    assert "marey_compare_last" not in bpy.context.scene
