# SPDX-License-Identifier: GPL-3.0-or-later
"""marey.rebake_rotation: convert a bone's rotation curves to flip-free quaternion or Euler curves.

The source is whatever drives the bone now: the curves of its rotation_mode (Euler of any order,
axis-angle or quaternion). They are evaluated (Blender's own fcurve.evaluate, modifiers included)
and converted with _marey into
- 'QUATERNION': rotation_quaternion curves, sign-continuous (no 360-degree spin through -q), the
  bone switched to quaternion mode (its old curves stay in the action, unused);
- an Euler order: rotation_euler curves, compatible frame by frame (each triple the one closest
  to the previous frame's among all triples of the same rotation: no +-2pi jumps, no gimbal
  flips), the bone set to that order.

Resampling:
- 'KEYS': one key at each frame where a source curve has a key;
- 'FRAMES': one key at every frame of the range (and at every source key);
- 'SLERP': the source keys, plus keys inserted recursively (at segment midpoints) until Blender's
  per-component LINEAR interpolation of the new curves stays within `tolerance` (an angle) of
  spherical linear interpolation between consecutive source keys.
The rotation at every source key is kept (up to float32 storage).

Channel ownership (fcurves.py): only the target curves' keys inside the range are replaced. A mode
change on a partial range is refused when the source has keys outside that range, since the bone
would then show the target curves there and the motion outside the range would change. So is a
target curve with a live F-curve modifier: the new keys already hold the evaluated motion
(modifiers of the source curves included), and the modifier would apply a second time.
"""
import json
import math
from array import array

import bpy

from . import _marey
from . import anim
from .bone_rotation import (EULER_ORDERS, read_bone_rotation, rotation_anchor, rotation_prop,
                            write_bone_rotation)
from .errors import MareyError, ReportingOperator
from .fcurves import FRAME_EPS, bone_path, channel_fcurves, key_frames
from .transaction import Transaction

__all__ = ("RESAMPLE_MODES", "TARGET_MODES", "DEFAULT_TOLERANCE", "MIN_SEGMENT", "SLERP_SAMPLES",
           "RESULT_PROP", "RebakeError", "rebake_bones", "animated_bones", "last_results",
           "MAREY_OT_rebake_rotation", "classes")

TARGET_MODES = ("QUATERNION",) + EULER_ORDERS
RESAMPLE_MODES = ("KEYS", "FRAMES", "SLERP")

# 0.1 degree: below what an animator sees on a limb (a 1 m bone's tip moves 1.7 mm), and about 60x
# the angular resolution of float32 quaternion storage (~3e-5 rad near identity).
DEFAULT_TOLERANCE = math.radians(0.1)

# SLERP refinement stops splitting a segment shorter than this many frames (and says so): keys
# 1/256 frame apart are denser than any playback and 2^-8 is exact in float32 frame storage.
MIN_SEGMENT = 1.0 / 256.0

# Interior samples per segment at which the interpolation error is measured. The error of a
# component-wise linear interpolation against slerp is a smooth function of u that vanishes at
# both ends (a low-order bump for short segments); 16 samples pin its maximum to well under 1% of
# itself for segments that already meet a 0.1-degree tolerance.
SLERP_SAMPLES = 16


# The per-bone results of the operator's last successful run, as JSON in this scene custom
# property (an operator call returns only {'FINISHED'}; scripts and the CLI read it here, like
# operators.py's marey_bake_last). last_results(scene) decodes it.
RESULT_PROP = "marey_rebake_last"


class RebakeError(MareyError):
    """A rebake that cannot run as asked (checked before anything is changed)."""


def _err(msg):
    return RebakeError("rebake_rotation(): " + msg)


# --------------------------------------------------------------------------------------------
# Bones and key frames
# --------------------------------------------------------------------------------------------

def last_results(scene):
    """The per-bone results of the last successful rebake in `scene` ({'armature', 'bones'}),
    or None."""
    raw = scene.get(RESULT_PROP)
    return json.loads(raw) if raw else None


def _source_fcurves(obj, pb):
    prop, count = rotation_prop(pb.rotation_mode)
    return [fc for fc in channel_fcurves(obj, bone_path(pb.name, prop), count, create=False)
            if fc is not None]


def animated_bones(obj):
    """Names of the bones whose current rotation mode has at least one keyed F-curve."""
    return [pb.name for pb in obj.pose.bones
            if any(len(fc.keyframe_points) for fc in _source_fcurves(obj, pb))]


def _frame_grid(keys, lo, hi):
    """Every whole frame in [lo, hi] plus the source keys, merged within FRAME_EPS."""
    fr = array("d", range(math.ceil(lo - FRAME_EPS), math.floor(hi + FRAME_EPS) + 1))
    fr.extend(keys)
    return list(_marey.merge_frames(fr, FRAME_EPS))


# --------------------------------------------------------------------------------------------
# SLERP refinement
# --------------------------------------------------------------------------------------------

def _slerp_refine(key_frames, key_quats, target_mode, tolerance, compat):
    """Frames and quaternions: the source keys plus midpoints inserted until every segment of the
    stored (float32) target values interpolates within tolerance of slerp between source keys,
    measured at SLERP_SAMPLES interior points (one _marey.slerp_refine call, csrc/track.c).

    Returns (frames, quats, max_error, unmet) where unmet counts segments left above tolerance
    because they reached MIN_SEGMENT.
    """
    frames, quats, max_err, unmet = _marey.slerp_refine(
        array("d", key_frames), array("d", key_quats), target_mode, tolerance, MIN_SEGMENT,
        SLERP_SAMPLES, compat=compat)
    return list(frames), quats, max_err, unmet


# --------------------------------------------------------------------------------------------
# The logic (no operator state; the operator and the CLI call this)
# --------------------------------------------------------------------------------------------

def rebake_bones(obj, bone_names, target_mode="QUATERNION", resample="KEYS", frame_range=None,
                 tolerance=DEFAULT_TOLERANCE, interpolation="LINEAR", progress=None):
    """Rebake the rotation of each named bone of armature `obj`; see the module docstring.

    frame_range None: each bone's whole key range. Everything is validated before any curve is
    written (a RebakeError leaves the action as it was). Returns one dict per rebaked bone:
    {'bone', 'source_mode', 'target_mode', 'keys', 'source_keys', 'max_error' (SLERP: rad),
    'unmet' (SLERP segments left above tolerance), 'switched_mode'}; bones without keys in the
    range are skipped and listed with 'skipped': reason. progress(k) is called after the k-th
    rebaked bone (window_manager.progress_update in the operator).
    """
    if obj is None or obj.type != "ARMATURE":
        raise _err("%r is not an armature object" % (getattr(obj, "name", obj),))
    if target_mode not in TARGET_MODES:
        raise _err("unknown target mode %r (expected one of %s)" % (target_mode, ", ".join(TARGET_MODES)))
    if resample not in RESAMPLE_MODES:
        raise _err("unknown resample %r (expected one of %s)" % (resample, ", ".join(RESAMPLE_MODES)))
    if resample == "SLERP":
        if not (isinstance(tolerance, (int, float)) and math.isfinite(tolerance) and tolerance > 0.0):
            raise _err("tolerance must be a positive angle in radians, got %r" % (tolerance,))
        if interpolation != "LINEAR":
            raise _err("resample 'SLERP' writes LINEAR keys (its tolerance is measured for them)")
    if frame_range is not None:
        lo, hi = (float(x) for x in frame_range)
        if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
            raise _err("frame range must be finite with start <= end, got %r" % (tuple(frame_range),))
    names = list(bone_names)
    if not names:
        raise _err("no bones to rebake")

    # Plan every bone first (reads only), then write.
    plans, results = [], []
    for name in names:
        pb = obj.pose.bones.get(name)
        if pb is None:
            raise _err("armature %r has no bone %r" % (obj.name, name))
        src = _source_fcurves(obj, pb)
        all_keys = key_frames(src)
        if not all_keys:
            results.append({"bone": name, "skipped": "no %s keys" % pb.rotation_mode})
            continue
        blo, bhi = (all_keys[0], all_keys[-1]) if frame_range is None else (lo, hi)
        keys = [f for f in all_keys if blo - FRAME_EPS <= f <= bhi + FRAME_EPS]
        if not keys and resample != "FRAMES":
            results.append({"bone": name, "skipped": "no keys in [%g, %g]" % (blo, bhi)})
            continue
        src_prop = rotation_prop(pb.rotation_mode)[0]
        dst_prop = rotation_prop(target_mode)[0]
        changes_meaning = src_prop != dst_prop or (pb.rotation_mode != target_mode)
        outside = [f for f in all_keys if f < blo - FRAME_EPS or f > bhi + FRAME_EPS]
        if changes_meaning and outside:
            raise _err("bone %r has %s keys outside [%g, %g] (e.g. frame %g): converting part of its "
                       "track to %s would change its motion outside the range; rebake its whole "
                       "key range" % (name, pb.rotation_mode, blo, bhi, outside[0], target_mode))
        # The new keys hold what Blender evaluated, modifiers included: a live modifier on a
        # target curve would then apply a second time on top of them.
        dst_count = rotation_prop(target_mode)[1]
        for fc in channel_fcurves(obj, bone_path(name, dst_prop), dst_count, create=False):
            live = [m.type for m in (fc.modifiers if fc is not None else ()) if not m.mute]
            if live:
                raise _err("bone %r: its %s curve [%d] has modifiers (%s) that would apply twice to the "
                           "rebaked keys; mute or apply them first"
                           % (name, dst_prop, fc.array_index, ", ".join(live)))
        plans.append((name, pb, keys, blo, bhi))

    # Then compute every bone's new track (reads only: a bad value found here, such as a NaN in
    # a source curve, still leaves the action as it was) ...
    tracks = []
    for name, pb, keys, blo, bhi in plans:
        source_mode = pb.rotation_mode
        frames = keys if resample != "FRAMES" else _frame_grid(keys, blo, bhi)
        try:
            quats = read_bone_rotation(obj, name, frames, mode=source_mode)
        except ValueError as e:  # e.g. a NaN key: named by bone, channel and frame
            raise _err(str(e).split(": ", 1)[-1] + "; fix or delete it first")
        max_err, unmet = 0.0, 0
        if resample == "SLERP":
            compat = None
            if target_mode != "QUATERNION":
                anchor = rotation_anchor(obj, name, target_mode, blo, frames)
                compat = tuple(anchor) if anchor is not None else tuple(pb.rotation_euler)
            frames, quats, max_err, unmet = _slerp_refine(frames, quats, target_mode, tolerance, compat)
        tracks.append((name, source_mode, keys, blo, bhi, frames, quats, max_err, unmet))

    # ... and only then write, as one transaction: a failure in any bone's write puts back every
    # curve and rotation mode written so far (a CANCELLED operator leaves no undo step).
    txn = Transaction(obj)
    for name, *_rest in tracks:
        txn.bone_rotation(obj.pose.bones[name], target_mode)
    with txn:
        for k, (name, source_mode, keys, blo, bhi, frames, quats, max_err, unmet) in enumerate(tracks):
            if progress is not None:
                progress(k)
            info = write_bone_rotation(obj, name, frames, quats, frame_range=(blo, bhi),
                                              mode=target_mode, interpolation=interpolation)
            results.append({"bone": name, "source_mode": source_mode, "target_mode": target_mode,
                            "keys": info["keys"], "source_keys": len(keys), "max_error": max_err,
                            "unmet": unmet, "switched_mode": info["switched_mode"]})
    return results


# --------------------------------------------------------------------------------------------
# The operator
# --------------------------------------------------------------------------------------------

def _target_items():
    return [("QUATERNION", "Quaternion", "Sign-continuous quaternion curves (W, X, Y, Z)")] + [
        (o, o + " Euler", "Compatible Euler curves in order %s (no flips)" % o) for o in EULER_ORDERS]


def _armature(context, name):
    if name:
        return bpy.data.objects.get(name)
    return context.active_object


class MAREY_OT_rebake_rotation(ReportingOperator, bpy.types.Operator):
    """Convert bones' rotation curves into flip-free quaternion or Euler curves"""
    bl_idname = "marey.rebake_rotation"
    bl_label = "Rebake Rotation"
    bl_options = {"REGISTER", "UNDO"}

    armature: bpy.props.StringProperty(
        name="Armature", description="Armature object to rebake (empty: the active object)", default="")
    bones: bpy.props.EnumProperty(
        name="Bones", default="SELECTED",
        items=[("SELECTED", "Selected", "The selected pose bones"),
               ("ANIMATED", "All Animated", "Every bone with keyed rotation curves")])
    bone_names: bpy.props.StringProperty(
        name="Bone Names", default="",
        description="Comma-separated bone names; when set, overrides Bones")
    use_key_range: bpy.props.BoolProperty(
        name="Whole Key Range", default=True,
        description="Rebake each bone's whole key range (else Frame Start .. Frame End)")
    frame_start: bpy.props.IntProperty(name="Frame Start", default=1)
    frame_end: bpy.props.IntProperty(name="Frame End", default=250)
    target_mode: bpy.props.EnumProperty(name="Target", items=_target_items(), default="QUATERNION")
    resample: bpy.props.EnumProperty(
        name="Resample", default="KEYS",
        items=[("KEYS", "Keys", "A key at each existing key's frame"),
               ("FRAMES", "Every Frame", "A key at every frame of the range"),
               ("SLERP", "Slerp", "Keys added until interpolation follows slerp between the "
                                  "original keys within the tolerance")])
    tolerance: bpy.props.FloatProperty(
        name="Tolerance", subtype="ANGLE", default=DEFAULT_TOLERANCE, min=1e-6, max=math.pi / 2,
        description="Slerp mode: largest angle between the new curves and slerp")
    interpolation: bpy.props.EnumProperty(
        name="Interpolation", default="LINEAR",
        items=[("LINEAR", "Linear", ""), ("BEZIER", "Bezier", ""), ("CONSTANT", "Constant", "")],
        description="Interpolation of the new keys (Slerp mode: Linear only)")

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        if obj is None or obj.type != "ARMATURE":
            cls.poll_message_set("Needs an active armature object")
            return False
        if anim.channels(obj) is None:
            cls.poll_message_set("The armature has no action to rebake")
            return False
        return True

    def _bone_names(self, obj):
        if self.bone_names.strip():
            return [n.strip() for n in self.bone_names.split(",") if n.strip()]
        if self.bones == "ANIMATED":
            return animated_bones(obj)
        return [pb.name for pb in obj.pose.bones if anim.bone_selected(pb)]

    def run(self, context):
        obj = _armature(context, self.armature)
        if obj is None or obj.type != "ARMATURE":
            raise RebakeError("%s is not an armature"
                              % (repr(self.armature) if self.armature else "the active object"))
        names = self._bone_names(obj)
        if not names:
            raise RebakeError("no bones (select pose bones, or choose All Animated)")
        rng = None if self.use_key_range else (self.frame_start, self.frame_end)
        wm = context.window_manager
        wm.progress_begin(0, len(names))
        try:
            results = rebake_bones(obj, names, self.target_mode, self.resample, rng,
                                   self.tolerance, self.interpolation, progress=wm.progress_update)
        finally:
            wm.progress_end()
        done = [r for r in results if "skipped" not in r]
        if not done:
            raise RebakeError("nothing rebaked (%s)"
                              % "; ".join("%s: %s" % (r["bone"], r["skipped"]) for r in results))
        unmet = sum(r["unmet"] for r in done)
        msg = "Rebaked %d bone(s) to %s, %d keys" % (len(done), self.target_mode, sum(r["keys"] for r in done))
        if self.resample == "SLERP":
            msg += ", max deviation from slerp %.4f deg" % math.degrees(max(r["max_error"] for r in done))
        if len(done) < len(results):
            msg += "; skipped %d" % (len(results) - len(done))
        self.report({"WARNING"} if unmet else {"INFO"},
                    msg + ("; %d segment(s) above tolerance at the minimum key spacing" % unmet if unmet else ""))
        context.scene[RESULT_PROP] = json.dumps({"armature": obj.name, "bones": results})
        return {"FINISHED"}


classes = (MAREY_OT_rebake_rotation,)
