# SPDX-License-Identifier: GPL-3.0-or-later
"""Test helper: a snapshot of F-curves, to assert "nothing else changed" ("nothing lost"), and
the curves of an object, for tests that have no add-on module at hand.

    before = snapshot(anim.fcurves(obj)); ...; assert snapshot(anim.fcurves(obj)) == before
    fc = find_fcurve(obj, 'pose.bones["b01"].scale', 1); for fc in fcurves_of(obj): ...

The curves come from the add-on's anim.py (the one Blender-version layer), so the same test
sees an object's action curves before Blender 4.4 and its slot's channelbag from 4.4 on.
"""
import importlib

# The package name the tests load the add-on under (conftest.py / addon/dev_loader.py).
ADDON_PACKAGE = "marey"


def _anim():
    """marey.anim, loading the add-on first (addon/dev_loader.py) when no fixture has yet."""
    import dev_loader
    return importlib.import_module(dev_loader.load().__name__ + ".anim")


def fcurves_of(obj):
    """The F-curves animating obj (anim.fcurves)."""
    return _anim().fcurves(obj)


def find_fcurve(obj, data_path, index=0):
    """obj's F-curve of (data_path, index), or None."""
    ch = _anim().channels(obj)
    return ch.find(data_path, index) if ch is not None else None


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
