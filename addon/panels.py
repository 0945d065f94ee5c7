# SPDX-License-Identifier: GPL-3.0-or-later
"""View3D > Sidebar > Marey: the IK operators with the scene's settings (props.py), and what the
last bake and compare found (operators.py's scene properties).

Everything shown is what the operators will use or did use: the frame range comes from
props.frame_range (the operators' own rule), the tolerance is shown in scientific notation
(props.MareySettings.tolerance_text), and the results are read from the JSON the operators wrote.
Drawing never raises: a result that cannot be read is shown as such.
"""
import json
import textwrap

import bpy

from . import props
from .operators import BAKE_RESULT_PROP, COMPARE_RESULT_PROP

# Wrapping labels to the sidebar's width: the average width of a character of Blender's UI font
# at UI scale 1 (pixels; measured on the 3.4 screenshots: ~30 characters in the default
# 230-pixel sidebar), and the fewest characters a line is given however narrow the region.
CHAR_PIXELS = 7.0
MIN_LINE_CHARS = 16
ICON_CHARS = 3

# prop -> (the JSON text last parsed, its value): draw() runs at every redraw, and a compare's
# JSON holds its whole per-frame table; parse each new text once.
_parsed = {}


def last_result(scene, prop):
    """The operators' JSON result in scene[prop] as a dict, None when absent; {"unreadable": why}
    when it is not a JSON object (e.g. written by hand)."""
    text = scene.get(prop)
    if text is None:
        return None
    cached = _parsed.get(prop)
    if cached is not None and cached[0] == text:
        return cached[1]
    try:
        value = json.loads(text)
        if not isinstance(value, dict):
            raise ValueError("not a JSON object")
    except (TypeError, ValueError) as e:
        value = {"unreadable": str(e)}
    _parsed[prop] = (text, value)
    return value


def frame_count(start, end, step):
    """How many frames start..end (inclusive) every `step` is: goals.frame_list's rule."""
    return len(range(start, end + 1, max(1, step)))


class MAREY_PT_ik(bpy.types.Panel):
    bl_idname = "MAREY_PT_ik"
    bl_label = "IK"
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "Marey"

    def draw(self, context):
        layout = self.layout
        scene = context.scene
        settings = scene.marey
        obj = context.active_object
        if obj is None or obj.type != 'ARMATURE':
            layout.label(text="Select an armature", icon='INFO')

        col = layout.column(align=True)
        col.prop(settings, "use_scene_range")
        sub = col.column(align=True)
        if settings.use_scene_range:
            # Greyed, and the scene's own fields: the numbers shown are the ones that will be used.
            sub.enabled = False
            sub.prop(scene, "frame_start", text="Start")
            sub.prop(scene, "frame_end", text="End")
        else:
            sub.prop(settings, "frame_start")
            sub.prop(settings, "frame_end")
        col.prop(settings, "step")
        start, end = props.frame_range(scene, settings)
        n = frame_count(start, end, settings.step)
        if n:
            col.label(text="Frames %d-%d: %d frame(s)" % (start, end, n), icon='TIME')
        else:
            row = col.row()
            row.alert = True
            row.label(text="Empty range: end %d before start %d" % (end, start), icon='ERROR')

        col = layout.column()
        col.prop(settings, "solver")
        # label and field side by side as the number fields show theirs (a text field's own label
        # would take half the row and cut "Tolerance" short)
        row = col.row(align=True)
        row.label(text="Tolerance")
        row.prop(settings, "tolerance_text", text="")
        col.prop(settings, "max_iterations")
        col.prop(settings, "restarts")
        col.prop(settings, "time_cap")
        col.prop(settings, "prefer")
        col.prop(settings, "mute_constraints")
        col.prop(settings, "keep_mode")

        row = layout.row(align=True)
        row.operator("marey.solve_ik", icon='CON_KINEMATIC')
        row.prop(settings, "insert_keys", text="", icon='KEY_HLT')
        layout.operator("marey.bake_ik", icon='ACTION')

        box = layout.box()
        box.prop(settings, "csv_path")
        box.operator("marey.compare_ik", icon='SORTTIME')


def line_chars(context):
    """How many characters of a label fit the current region (for textwrap)."""
    region = getattr(context, "region", None)
    width = region.width if region is not None else 0
    scale = context.preferences.view.ui_scale if context.preferences is not None else 1.0
    # icons, margins and the box's border take about four characters
    return max(MIN_LINE_CHARS, int(width / (CHAR_PIXELS * max(scale, 0.1))) - 4)


def wrapped(layout, text, chars, icon='NONE'):
    """`text` as labels of at most `chars` characters (the icon on the first), so that nothing is
    cut off with '...' in a narrow sidebar."""
    # an icon takes the room of about ICON_CHARS characters on every line (a blank one after the first)
    lines = textwrap.wrap(text, chars - (ICON_CHARS if icon != 'NONE' else 0)) or [""]
    col = layout.column(align=True)
    col.label(text=lines[0], icon=icon)
    for line in lines[1:]:
        col.label(text=line, icon='BLANK1' if icon != 'NONE' else 'NONE')
    return col


def _frames_lines(layout, label, frames, n_failed, chars):
    """'Not converged: 3 frame(s): 3, 7, ...' wrapped (the kept frames, then '+ k more')."""
    if not n_failed:
        return
    col = layout.column(align=True)
    col.alert = True
    text = "%s: %d frame(s): %s" % (label, n_failed, ", ".join("%g" % f for f in frames))
    if n_failed > len(frames):
        text += " + %d more" % (n_failed - len(frames))
    wrapped(col, text, chars, icon='ERROR')


def _number(d, *keys):
    """d[keys[0]][keys[1]]... as a float, or None when missing or not a number."""
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return float(d) if isinstance(d, (int, float)) and not isinstance(d, bool) else None


def _range_text(r):
    """'1-12' from a result's frame_start and frame_end (ints or floats)."""
    start, end = _number(r, "frame_start"), _number(r, "frame_end")
    return "?" if start is None or end is None else "%g-%g" % (start, end)


def _sampling_text(sampling):
    """What sampling did (sampling.sample's info): muted constraints, left-out objects, or why
    the IK stayed live."""
    if not isinstance(sampling, dict) or not sampling:
        return None
    if sampling.get("unmuted_because"):
        return "Sampled with the IK live: %s" % sampling["unmuted_because"]
    parts = []
    if "muted" in sampling:
        parts.append("%s constraint(s) muted" % sampling["muted"])
    if sampling.get("left_out"):
        parts.append("%s object(s) left out" % sampling["left_out"])
    others = [k for k in sampling if k not in ("muted", "left_out", "unmuted_because")]
    parts += ["%s %s" % (k.replace("_", " "), "%.2g" % v if isinstance(v, float) else v)
              for k, v in ((k, sampling[k]) for k in others)
              if isinstance(v, (int, float, str)) and not isinstance(v, bool)]
    return "Sampled with " + ", ".join(parts) if parts else None


def draw_bake_result(layout, r, chars):
    box = layout.box()
    if "unreadable" in r:
        wrapped(box, "Last bake: unreadable result (%s)" % r["unreadable"], chars, icon='ERROR')
        return
    frames = int(_number(r, "frames") or 0)
    converged = int(_number(r, "converged_frames") or 0)
    wrapped(box, "Bake of %s, frames %s" % (r.get("armature", "?"), _range_text(r)), chars,
            icon='ACTION')
    col = box.column(align=True)
    wrapped(col, "Converged %d/%d frame(s)" % (converged, frames), chars,
            icon='CHECKMARK' if converged == frames else 'ERROR')
    err, length = _number(r, "max_position_error"), _number(r, "chain_length")
    if err is not None and length:
        wrapped(col, "Worst error %.2g of the chain" % (err / length), chars)
    total = _number(r, "seconds", "total")
    if total is not None:
        wrapped(col, "Time %.3f s (sample %.3f, solve %.3f, write %.3f)"
                % (total, _number(r, "seconds", "sample") or 0.0,
                   _number(r, "seconds", "solve") or 0.0, _number(r, "seconds", "write") or 0.0), chars)
    text = _sampling_text(r.get("sampling"))
    if text:
        wrapped(col, text, chars)
    if "restarts" in r:
        cap = _number(r, "time_cap")
        wrapped(col, "Restarts %s, time cap %s" % (r["restarts"], "%g s" % cap if cap else "none"), chars)
    _frames_lines(box, "Not converged", r.get("failed_frames") or [], frames - converged, chars)
    for note in r.get("notes") or ():
        wrapped(box, "Note: %s" % note, chars, icon='INFO')


def draw_compare_result(layout, r, chars):
    box = layout.box()
    s = r.get("summary", r)
    if "unreadable" in r or not isinstance(s, dict):
        box.label(text="Last compare: unreadable result", icon='ERROR')
        return
    frames = int(_number(s, "frames") or 0)
    converged = int(_number(s, "marey", "converged_frames") or 0)
    length = _number(s, "chain_length") or 0.0
    wrapped(box, "Compare on %s, frames %s" % (s.get("armature", "?"), _range_text(s)), chars,
            icon='SORTTIME')
    col = box.column(align=True)
    errors = [_number(s, key, "max_tip_error") for key in ("blender", "marey")]
    if None not in errors and length:
        wrapped(col, "Worst tip error, of the chain: Blender %.2g, marey %.2g"
                % (errors[0] / length, errors[1] / length), chars)
    times = [_number(s, key, "ms_per_frame") for key in ("blender", "marey")]
    if None not in times:
        wrapped(col, "Per frame: Blender %.3f ms, marey %.3f ms" % tuple(times), chars)
    angle = _number(s, "max_angle_deg")
    if angle is not None:
        wrapped(col, "Solutions differ by %.3g deg at most" % angle, chars)
    wrapped(col, "marey converged %d/%d" % (converged, frames), chars,
            icon='CHECKMARK' if converged == frames else 'ERROR')
    _frames_lines(box, "marey not converged", (s.get("marey") or {}).get("failed_frames") or [],
                  frames - converged, chars)
    if s.get("curves"):
        wrapped(box, "Per frame in the Graph Editor: the scene's marey_compare_* properties", chars,
                icon='GRAPH')
    if s.get("csv"):
        wrapped(box, "CSV: %s" % s["csv"], chars, icon='FILE')


class MAREY_PT_result(bpy.types.Panel):
    """What the last bake and the last compare of this scene found."""
    bl_idname = "MAREY_PT_result"
    bl_label = "Last Results"
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "Marey"
    bl_parent_id = "MAREY_PT_ik"

    def draw(self, context):
        layout = self.layout
        bake = last_result(context.scene, BAKE_RESULT_PROP)
        compare = last_result(context.scene, COMPARE_RESULT_PROP)
        chars = line_chars(context)
        if bake is None and compare is None:
            layout.label(text="No bake or compare yet")
        if bake is not None:
            draw_bake_result(layout, bake, chars)
        if compare is not None:
            draw_compare_result(layout, compare, chars)


class MAREY_PT_rebake(bpy.types.Panel):
    """The rotation rebake operator (rebake.py)."""
    bl_idname = "MAREY_PT_rebake"
    bl_label = "Rotations"
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "Marey"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        self.layout.operator("marey.rebake_rotation", icon='FILE_REFRESH')


classes = (MAREY_PT_ik, MAREY_PT_result, MAREY_PT_rebake)
