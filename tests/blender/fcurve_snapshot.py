# SPDX-License-Identifier: GPL-3.0-or-later
"""Test helper: a snapshot of F-curves, to assert "nothing else changed" ("nothing lost").

    before = snapshot(anim.fcurves(obj)); ...; assert snapshot(anim.fcurves(obj)) == before

The curves come from the add-on's anim.py (the one Blender-version layer), so the same test
sees an object's action curves before Blender 4.4 and its slot's channelbag from 4.4 on.
"""

# Keyframe attributes copied: everything a user can set on a key.
KEY_ATTRS = ("co", "handle_left", "handle_right", "handle_left_type", "handle_right_type",
             "interpolation", "easing", "back", "amplitude", "period", "type")
# F-curve settings compared.
FCURVE_ATTRS = ("extrapolation", "mute", "hide", "lock", "auto_smoothing", "color_mode")


def _plain(v):
    if isinstance(v, (str, int, float, bool)) or v is None:
        return v
    try:
        return tuple(v)
    except TypeError:
        return v


def snapshot(fcurves):
    """Every F-curve of `fcurves`: {(data_path, index): {'group', settings..., 'modifiers',
    'keys': [per key a dict of KEY_ATTRS]}}. Values as Blender stores them (float32 widened),
    so two snapshots compare exactly with ==."""
    out = {}
    for fc in fcurves or ():
        entry = {"group": fc.group.name if fc.group else None}
        for a in FCURVE_ATTRS:
            entry[a] = _plain(getattr(fc, a))
        entry["modifiers"] = [
            (m.type, m.mute, m.active, m.influence, m.use_influence, m.use_restricted_range,
             m.frame_start, m.frame_end)
            for m in fc.modifiers]
        entry["keys"] = [{a: _plain(getattr(k, a)) for a in KEY_ATTRS} for k in fc.keyframe_points]
        out[(fc.data_path, fc.array_index)] = entry
    return out
