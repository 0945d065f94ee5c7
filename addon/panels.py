# SPDX-License-Identifier: GPL-3.0-or-later
"""View3D > Sidebar > Marey: the IK operators with the scene's settings (props.py), and what the
last bake and compare found (operators.py's scene properties).

Everything shown is what the operators will use or did use: the frame range comes from
props.frame_range (the operators' own rule), the tolerance is shown in scientific notation
(props.MareySettings.tolerance_text), and the results are read from the JSON the operators wrote.
Drawing never raises: a result that cannot be read is shown as such.
"""
import json

import bpy

from . import props
from .operators import BAKE_RESULT_PROP, COMPARE_RESULT_PROP

# Frames listed per line of "Not converged" (a sidebar line holds about this many numbers).
FRAMES_PER_LINE = 8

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
        col.prop(settings, "tolerance_text")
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


def _frames_lines(layout, label, frames, n_failed):
    """'Not converged: 3, 7, ...' over as many lines as needed (the kept frames, then '+ k more')."""
    if not n_failed:
        return
    col = layout.column(align=True)
    col.alert = True
    col.label(text="%s: %d frame(s)" % (label, n_failed), icon='ERROR')
    for i in range(0, len(frames), FRAMES_PER_LINE):
        col.label(text="  " + ", ".join("%g" % f for f in frames[i:i + FRAMES_PER_LINE]))
    if n_failed > len(frames):
        col.label(text="  + %d more" % (n_failed - len(frames)))


def _number(d, *keys):
    """d[keys[0]][keys[1]]... as a float, or None when missing or not a number."""
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return float(d) if isinstance(d, (int, float)) and not isinstance(d, bool) else None


def _sampling_text(sampling):
    """What sampling did (sampling.sample's info): muted constraints, left-out objects, or why
    the IK stayed live."""
    if not isinstance(sampling, dict) or not sampling:
        return None
    if sampling.get("unmuted_because"):
        return "IK live while sampling: %s" % sampling["unmuted_because"]
    parts = []
    if "muted" in sampling:
        parts.append("%s constraint(s) muted" % sampling["muted"])
    if sampling.get("left_out"):
        parts.append("%s object(s) left out" % sampling["left_out"])
    others = [k for k in sampling if k not in ("muted", "left_out", "unmuted_because")]
    parts += ["%s %s" % (k.replace("_", " "), sampling[k]) for k in others
              if isinstance(sampling[k], (int, float, str))]
    return "Sampling: " + ", ".join(parts) if parts else None


def draw_bake_result(layout, r):
    box = layout.box()
    if "unreadable" in r:
        box.label(text="Last bake: unreadable result (%s)" % r["unreadable"], icon='ERROR')
        return
    frames = int(_number(r, "frames") or 0)
    converged = int(_number(r, "converged_frames") or 0)
    box.label(text="Bake: %s, frames %s-%s" % (r.get("armature", "?"), r.get("frame_start", "?"),
                                                r.get("frame_end", "?")), icon='ACTION')
    col = box.column(align=True)
    col.label(text="Converged %d/%d frame(s)" % (converged, frames),
              icon='CHECKMARK' if converged == frames else 'ERROR')
    err, length = _number(r, "max_position_error"), _number(r, "chain_length")
    if err is not None and length:
        col.label(text="Worst error %.2g of the chain (%.2g)" % (err / length, err))
    total = _number(r, "seconds", "total")
    if total is not None:
        col.label(text="Time %.3f s: sample %.3f, solve %.3f, write %.3f"
                  % (total, _number(r, "seconds", "sample") or 0.0,
                     _number(r, "seconds", "solve") or 0.0, _number(r, "seconds", "write") or 0.0))
    text = _sampling_text(r.get("sampling"))
    if text:
        col.label(text=text)
    if "restarts" in r:
        cap = _number(r, "time_cap")
        col.label(text="Restarts %s, time cap %s" % (r["restarts"], "%g s" % cap if cap else "none"))
    _frames_lines(box, "Not converged", r.get("failed_frames") or [], frames - converged)
    for note in r.get("notes") or ():
        box.label(text="Note: %s" % note, icon='INFO')


def draw_compare_result(layout, r):
    box = layout.box()
    s = r.get("summary", r)
    if "unreadable" in r or not isinstance(s, dict):
        box.label(text="Last compare: unreadable result", icon='ERROR')
        return
    frames = int(_number(s, "frames") or 0)
    converged = int(_number(s, "marey", "converged_frames") or 0)
    length = _number(s, "chain_length") or 0.0
    box.label(text="Compare: %s, frames %s-%s" % (s.get("armature", "?"), s.get("frame_start", "?"),
                                                   s.get("frame_end", "?")), icon='SORTTIME')
    col = box.column(align=True)
    for who, key in (("Blender", "blender"), ("marey", "marey")):
        err = _number(s, key, "max_tip_error")
        ms = _number(s, key, "ms_per_frame")
        if err is not None and length:
            col.label(text="%s: tip error max %.2g of the chain, %.3f ms/frame"
                      % (who, err / length, ms or 0.0))
    col.label(text="marey converged %d/%d frame(s)" % (converged, frames),
              icon='CHECKMARK' if converged == frames else 'ERROR')
    angle = _number(s, "max_angle_deg")
    if angle is not None:
        col.label(text="Solutions differ by at most %.3g deg" % angle)
    _frames_lines(box, "marey did not converge", (s.get("marey") or {}).get("failed_frames") or [],
                  frames - converged)
    if s.get("curves"):
        box.label(text="Per frame: scene's marey_compare_* curves", icon='GRAPH')
    if s.get("csv"):
        box.label(text="CSV: %s" % s["csv"], icon='FILE')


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
        if bake is None and compare is None:
            layout.label(text="No bake or compare yet")
        if bake is not None:
            draw_bake_result(layout, bake)
        if compare is not None:
            draw_compare_result(layout, compare)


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
