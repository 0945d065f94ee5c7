# SPDX-License-Identifier: GPL-3.0-or-later
"""What marey's sidebar shows (issue #9 item 7), drawn headlessly into a recording layout (the
real window is tests/blender/test_ui_xvfb.py): the range that will be used, the tolerance
readable, the last bake's and compare's results with the frames that failed.

Oracles: the scene's own frame range and the results the operators stored (their numbers are
pinned by tests/blender/test_reports_restarts.py); every icon asked for is in this Blender's
icon enum (an unknown icon is an error in draw()).
"""
import bpy

from rigs import add_empty, add_ik, chain_rig, key_location


class _Layout:
    """Records what draw() puts in a layout: (kind, data, name or text, icon)."""

    def __init__(self, log):
        self.log = log
        self.enabled = True
        self.alert = False

    def _child(self, *a, **k):
        return _Layout(self.log)

    row = column = box = split = _child

    def prop(self, data, name, **k):
        self.log.append(("prop", data, name, k.get("icon")))
        if "text" in k:
            self.log.append(("prop_text", data, k["text"], None))

    def operator(self, idname, **k):
        self.log.append(("operator", None, idname, k.get("icon")))

    def label(self, **k):
        self.log.append(("label", None, k.get("text", ""), k.get("icon")))

    def separator(self, **k):
        pass


class _Context:
    """The real context, with a region of a given width (the sidebar's)."""

    def __init__(self, width):
        self.region = type("R", (), {"width": width})()

    def __getattr__(self, name):
        return getattr(bpy.context, name)


def _draw(panel, width=230):
    log = []
    panel.draw(type("P", (), {"layout": _Layout(log)})(), _Context(width))
    return log


def _text(log):
    """The labels, joined as the wrapping split them (one space per line break)."""
    return " ".join(t for kind, _, t, _ in log if kind == "label")


def _far_rig():
    obj = chain_rig(3)
    target = add_empty("Target")
    key_location(target, [(f, (0.0, 6.0, 1.0) if f in (3, 7) else (0.5, 0.4 + 0.05 * f, 1.8))
                          for f in range(1, 9)])
    add_ik(obj, "b02", target, 3)
    bpy.context.view_layer.objects.active = obj
    return obj


def test_scene_range_shows_the_scenes_fields_and_the_frames_used(clean_scene, marey_addon):
    scene = clean_scene
    scene.frame_start, scene.frame_end = 3, 12
    scene.marey.frame_start, scene.marey.frame_end, scene.marey.step = 1, 250, 2
    log = _draw(bpy.types.MAREY_PT_ik)
    shown = {(data.as_pointer() if data is not None else None, name) for kind, data, name, _ in log
             if kind == "prop"}
    assert (scene.as_pointer(), "frame_start") in shown and (scene.as_pointer(), "frame_end") in shown
    assert (scene.marey.as_pointer(), "frame_start") not in shown
    assert "Frames 3-12: 5 frame(s)" in _text(log)
    scene.marey.use_scene_range = False
    log = _draw(bpy.types.MAREY_PT_ik)
    shown = {(data.as_pointer(), name) for kind, data, name, _ in log if kind == "prop"}
    assert (scene.marey.as_pointer(), "frame_start") in shown
    assert "Frames 1-250: 125 frame(s)" in _text(log)
    scene.marey.frame_end = 0
    assert "Empty range" in _text(_draw(bpy.types.MAREY_PT_ik))


def test_the_tolerance_is_shown_in_scientific_notation(clean_scene, marey_addon):
    log = _draw(bpy.types.MAREY_PT_ik)
    assert any(kind == "prop" and name == "tolerance_text" for kind, _, name, _ in log)
    assert clean_scene.marey.tolerance_text == "1e-07"


def test_the_results_panel_shows_the_last_bake_and_compare(clean_scene, marey_addon):
    icons = {i.identifier for i in bpy.types.UILayout.bl_rna.functions["label"].parameters["icon"].enum_items}
    panel = bpy.types.MAREY_PT_result
    assert panel.bl_parent_id == "MAREY_PT_ik"
    assert "No bake or compare yet" in _text(_draw(panel))
    _far_rig()
    clean_scene.frame_start, clean_scene.frame_end = 1, 8
    assert bpy.ops.marey.bake_ik(restarts=2) == {'FINISHED'}
    assert bpy.ops.marey.compare_ik() == {'FINISHED'}
    for width in (230, 600):  # the default sidebar, and a wide one
        log = _draw(panel, width)
        text = _text(log)
        assert "Bake of Chain, frames 1-8" in text and "Converged 6/8 frame(s)" in text
        assert "of the chain" in text and "Restarts 2, time cap none" in text
        assert "Not converged: 2 frame(s): 3, 7" in text
        assert "Compare on Chain, frames 1-8" in text and "marey converged 6/8" in text
        assert "marey not converged: 2 frame(s): 3, 7" in text and "marey_compare_*" in text
        used = {icon for *_, icon in log if icon}
        assert used <= icons, used - icons
        if width == 230:
            # wrapped to the sidebar: no label longer than the region holds
            limit = marey_addon.panels.line_chars(_Context(width))
            assert max(len(t) for kind, _, t, _ in log if kind == "label") <= limit


def test_an_unreadable_result_is_said_not_raised(clean_scene, marey_addon):
    clean_scene["marey_bake_last"] = "{not json"
    clean_scene["marey_compare_last"] = "[1, 2]"
    text = _text(_draw(bpy.types.MAREY_PT_result))
    assert "unreadable" in text


def test_the_redo_panel_labels_the_tolerance_readably(clean_scene, marey_addon):
    """The operators' draw() (Adjust Last Operation): every visible property, the tolerance with
    its value in scientific notation beside the six-decimal field."""
    for name in ("solve_ik", "bake_ik", "compare_ik"):
        rna = getattr(bpy.ops.marey, name).get_rna_type()
        cls = getattr(bpy.types, "MAREY_OT_" + name)
        log = []
        fake = type("Op", (), {"layout": _Layout(log), "tolerance": 1e-7,
                               "properties": type("Props", (), {"bl_rna": rna})()})()
        cls.draw(fake, bpy.context)
        shown = {p for kind, _, p, _ in log if kind == "prop"}
        assert {"tolerance", "restarts", "time_cap", "solver", "max_iterations"} <= shown, name
        assert "rna_type" not in shown
        assert ("prop_text", fake, "Tolerance 1e-07", None) in log, name


def test_sampling_details_are_shown_short(clean_scene, marey_addon):
    """Sampling keys the panel does not know (a newer sampling.py's) are listed, floats short."""
    import json
    clean_scene["marey_bake_last"] = json.dumps({
        "armature": "Rig", "frames": 2, "frame_start": 1, "frame_end": 2, "converged_frames": 2,
        "failed_frames": [], "max_position_error": 1e-7, "chain_length": 1.0,
        "sampling": {"muted": 4, "evaluated_ancestors": 24, "ancestor_residual": 1.0617077350616455e-07}})
    text = _text(_draw(bpy.types.MAREY_PT_result))
    assert "4 constraint(s) muted" in text and "evaluated ancestors 24" in text
    assert "ancestor residual 1.1e-07" in text and "1.0617" not in text
