# SPDX-License-Identifier: GPL-3.0-or-later
"""marey.retarget: motion of a BVH clip or an animated armature onto any armature (issue #10).

    bpy.ops.marey.retarget(bvh_path="walk.bvh", bone_map="AUTO")       # onto the active armature
    bpy.ops.marey.retarget(source="Imported", target="rig", bone_map="mixamo")
    retarget_clip(target_obj, clip_or_path, bone_map="auto", ...)       # the same from scripts

What it writes: one new action named after the clip (or the source armature's action) assigned to
the target, holding rotation_quaternion curves (one key per source frame, sign-continuous) of the
mapped target bones and location curves of the hips bone; nothing else of the rig changes (its
other actions stay in bpy.data, its unmapped bones get no curves). A failure half way puts
everything back (transaction.py); the operator is undoable.

The math is retarget_solve.py (plain arrays, whole tracks); the maps retarget_maps.py; the BVH is
read by bvh_clip.py (the armature Blender's importer would build). Rigify's generated rig: FK
controls (mode 'FK'), or, mode 'IK', the IK controls hand_ik / foot_ik and their poles placed where
the FK result puts the hands and feet, and the limbs' IK_FK switched to IK.

The result (bone map used, quality report, timings) is printed and left as JSON in
scene["marey_retarget_result"]; the CLI (retarget_cli.py) prints it per clip.
"""
import json
import math
import os
import time
from array import array

import bpy

from . import _marey
from . import retarget_maps as RM
from . import retarget_solve as RS
from .errors import MareyError, ReportingOperator
from .rig import Rig

RESULT_PROP = "marey_retarget_result"


class RetargetError(MareyError):
    pass


# --------------------------------------------------------------------------------------------
# Sources and targets as arrays
# --------------------------------------------------------------------------------------------

def load_clip(path, scale=1.0, axis_forward="-Z", axis_up="Y"):
    """A BVH file as a retarget_solve.Source (bvh_clip.load: the armature Blender's importer
    builds). A file that does not parse raises RetargetError naming it."""
    from . import bvh_clip
    try:
        clip = bvh_clip.load(path, scale=scale, axis_forward=axis_forward, axis_up=axis_up)
    except (ValueError, OSError) as e:
        raise RetargetError("cannot read BVH %s: %s" % (path, e))
    if clip.n_frames < 1:
        raise RetargetError("BVH %s has no frames" % path)
    stem = os.path.splitext(os.path.basename(path))[0] if isinstance(path, str) else "clip"
    return RS.Source.from_clip(clip, stem)


def source_from_armature(scene, obj, frames):
    """An animated armature sampled at `frames` (scene.frame_set per frame, one bulk read of the
    pose bones' basis each: rig.PoseReader), its armature-space motion by marey's FK of those
    bases in double precision (Blender's float32 pose matrices are orthonormal only to ~3e-6).
    The source's own constraints are not evaluated (a BVH or mocap armature has none)."""
    from .rig import PoseReader
    rig = Rig(obj)
    reader = PoseReader(rig)
    current = scene.frame_current
    for f in frames:
        scene.frame_set(int(f))
        reader.sample()
    scene.frame_set(current)
    world = rig.skeleton().fk_batch(reader.poses())
    action = obj.animation_data.action if obj.animation_data else None
    # The new action is named after the clip: here the source's action, plus the target's name
    # (retarget_clip) so that the two are told apart.
    name = action.name if action is not None else obj.name
    fps = scene.render.fps / scene.render.fps_base
    src = RS.Source(rig.names, rig.parents, rig.rest, world, len(frames), fps, name)
    src.from_armature = True
    return src


def _ik_settings(rig, bones):
    out = {}
    for i in bones:
        pb = rig.pose_bone(i)
        lock = (bool(pb.lock_ik_x), bool(pb.lock_ik_y), bool(pb.lock_ik_z))
        limits = tuple((float(getattr(pb, "ik_min_" + a)), float(getattr(pb, "ik_max_" + a)))
                       if getattr(pb, "use_ik_limit_" + a) else None for a in "xyz")
        out[i] = {"lock": lock, "limits": None if all(l is None for l in limits) else limits,
                  "stiffness": (float(pb.ik_stiffness_x), float(pb.ik_stiffness_y), float(pb.ik_stiffness_z))}
    return out


def target_arrays(obj, bone_names):
    """(full Rig, sub Rig of the bones that matter + their ancestors, Target on the sub rig)."""
    rig = Rig(obj)
    keep = set()
    for name in bone_names:
        i = rig.index[name]
        while i >= 0 and i not in keep:
            keep.add(i)
            i = rig.parents[i]
    sub, _ = rig.subset(sorted(keep))
    tgt = RS.Target(sub.names, sub.parents, sub.rest, sub.lengths, sub.inherit_rotation, sub.skeleton())
    tgt.ik_settings = _ik_settings(sub, range(sub.n))
    return rig, sub, tgt


def _rest_heads(names, rest):
    out = []
    for i in range(len(names)):
        out.extend(RS.head(rest, i))
    return out


def make_map(src, obj, bone_map="auto", target_map="auto", mode="FK"):
    """The BoneMap of src onto armature obj (retarget_maps.build_map)."""
    rig = Rig(obj)
    return RM.build_map(src.names, rig.names, source=bone_map or "auto", target=target_map or "auto",
                        src_parents=src.parents, tgt_parents=rig.parents,
                        src_heads=_rest_heads(src.names, src.rest), tgt_heads=_rest_heads(rig.names, rig.rest),
                        mode=mode)


# --------------------------------------------------------------------------------------------
# The write
# --------------------------------------------------------------------------------------------

def _track(q, n_frames):
    return q if len(q) == 4 * n_frames else array('d', q[:4 * n_frames])


def _write(obj, action_name, frames, rotations, locations, frame_range):
    """Curves of the mapped bones into the action `action_name` (created and assigned if obj's
    action is another), inside one transaction. rotations: bone name -> frames*4; locations:
    bone name -> frames*3."""
    from .bone_rotation import write_bone_rotation
    from .fcurves import bone_path, channel_fcurves, replace_keys
    from .transaction import Transaction
    txn = Transaction(obj)
    for name in rotations:
        txn.bone_rotation(obj.pose.bones[name], 'QUATERNION')
    for name in locations:
        txn.channel(bone_path(name, "location"), 3)
    with txn:
        ad = obj.animation_data
        if ad is not None and ad.action is not None and ad.action.name != action_name:
            ad.action = None  # a new action for this clip; the old one stays in bpy.data
        from . import anim
        ch = anim.ensure_channels(obj)
        if ch.action.name != action_name:
            ch.action.name = action_name
        for name, q in rotations.items():
            write_bone_rotation(obj, name, frames, q, frame_range=frame_range)
        for name, loc in locations.items():
            fcs = channel_fcurves(obj, bone_path(name, "location"), 3, group=name, create=True)
            replace_keys(fcs, frames, loc, 3, frame_range=frame_range)
    return anim.action_of(obj)


def _slice_frames(src, first, last):
    """A Source of frames first..last (0-based, inclusive) of src."""
    if first == 0 and last == src.frames - 1:
        return src
    if not (0 <= first <= last < src.frames):
        raise RetargetError("frame range %d-%d is outside the clip's 1-%d" % (first + 1, last + 1, src.frames))
    block = 16 * src.n
    world = src.world[first * block:(last + 1) * block]
    return RS.Source(src.names, src.parents, src.rest, world, last - first + 1, src.fps, src.name)


def _ik_controls(obj, rig, sub, tgt, res, bone_map, N):
    """Rigify IK mode: hand_ik / foot_ik placed on the FK result's hands and feet, the poles in
    the limb's bend plane, IK_FK set to IK. Returns (rotations, locations, properties set)."""
    poses = RS.poses_buffer(tgt, N, res.bases, res.root)
    fk = tgt.skeleton.fk_batch(poses)
    rotations, locations, props = {}, {}, []
    for role, spec in bone_map.ik.items():
        end = res.roles.get(role)
        if end is None:
            continue
        ctrl = spec["control"]
        e = end[1]
        e_rot = RS.rotation_track(fk, tgt.n, e, N)
        e_pos = RS.position_track(fk, tgt.n, e, N)
        # The control's pose = the FK end bone's pose turned by their rest difference; its parent
        # chain follows the root (Rigify's MCH-*_ik.parent): basis = rest^-1 pose.
        c = rig.index[ctrl]
        c_rest = RS.rest_quat(rig.rest, c)
        e_rest = RS.rest_quat(tgt.rest, e)
        k = RS._qmul(RS._qconj(e_rest), c_rest)
        c_rot = _marey.quat_mul_batch(e_rot, k)
        rotations[ctrl] = _marey.quat_mul_batch(c_rest, c_rot, conjugate_a=True)
        c_head = RS.head(rig.rest, c)
        e_head = RS.head(tgt.rest, e)
        delta = _marey.quat_mul_batch(e_rot, e_rest, conjugate_b=True)
        c_pos = RS._add_tracks(e_pos, _marey.quat_rotate_batch(delta, array('d', RS._sub(c_head, e_head))))
        disp = RS._affine(c_pos, 1.0, tuple(-v for v in c_head))
        locations[ctrl] = _marey.quat_rotate_batch(RS._qconj(c_rest), disp)
        pole = spec.get("pole")
        mid = res.roles.get(role.replace("hand", "forearm").replace("foot", "shin"))
        if pole in rig.index and mid is not None:
            p = rig.index[pole]
            m_pos = RS.position_track(fk, tgt.n, mid[1], N)
            top = tgt.parents[mid[1]]
            t_pos = RS.position_track(fk, tgt.n, top, N)
            # pole = knee + (knee - midpoint of hip and ankle), at least a leg length away
            mids = RS._affine(RS._add_tracks(t_pos, e_pos), 0.5, (0.0, 0.0, 0.0))
            bend = RS._sub_tracks(m_pos, mids)
            pole_pos = RS._add_tracks(m_pos, RS._affine(bend, 2.0, (0.0, 0.0, 0.0)))
            p_head = RS.head(rig.rest, p)
            p_rest = RS.rest_quat(rig.rest, p)
            locations[pole] = _marey.quat_rotate_batch(RS._qconj(p_rest),
                                                       RS._affine(pole_pos, 1.0, tuple(-v for v in p_head)))
        sw = spec.get("switch")
        if sw and sw[0] in obj.pose.bones:
            props.append((sw[0], sw[1], sw[2]))
    return rotations, locations, props


def retarget_clip(obj, source, bone_map="auto", target_map="auto", scale=None, in_place=False,
                  pin_feet=True, lock_feet=True, pin_hands=False, mode="FK", frame_start=1,
                  frame_range=None, height_threshold=0.05, speed_threshold=0.5, scene=None,
                  action_name=None, log=print):
    """Retarget `source` (a retarget_solve.Source, or a BVH path) onto armature obj.

    frame_start: the scene frame of the clip's first frame; frame_range: (first, last) clip
    frames, 1-based (None: all). Returns the result dict (also in scene[RESULT_PROP])."""
    t0 = time.perf_counter()
    if obj is None or obj.type != 'ARMATURE':
        raise RetargetError("the target must be an armature")
    if isinstance(source, str):
        source = load_clip(source)
    if frame_range is not None:
        source = _slice_frames(source, int(frame_range[0]) - 1, int(frame_range[1]) - 1)
    t1 = time.perf_counter()
    try:
        bm = make_map(source, obj, bone_map, target_map, mode)
    except RM.MapError as e:
        raise RetargetError(str(e))
    log(bm.describe())
    bones = [t for r, s, t in bm.pairs] + list(bm.geometry.values())
    rig, sub, tgt = target_arrays(obj, bones)
    opts = RS.Options(scale=scale, in_place=in_place, pin_feet=pin_feet, pin_hands=pin_hands,
                      lock_feet=lock_feet, height_threshold=height_threshold,
                      speed_threshold=speed_threshold)
    try:
        res = RS.retarget(source, tgt, bm, opts)
    except (RS.RetargetError, ValueError) as e:
        raise RetargetError(str(e))
    t2 = time.perf_counter()
    N = source.frames
    frames = array('d', (float(frame_start + k) for k in range(N)))
    rotations = {tgt.names[b]: q for b, q in res.bases.items()}
    ht, loc = res.root
    locations = {tgt.names[ht]: loc}
    props = []
    if mode == "IK" and bm.ik:
        r2, l2, props = _ik_controls(obj, rig, sub, tgt, res, bm, N)
        rotations.update(r2)
        locations.update(l2)
    name = action_name or (source.name + " " + obj.name if getattr(source, "from_armature", False)
                           else source.name)
    action = _write(obj, name, frames, rotations, locations,
                    (frames[0], frames[-1]))
    for bone, prop, value in props:
        obj.pose.bones[bone][prop] = value
    t3 = time.perf_counter()
    q = res.quality
    summary = {
        "clip": source.name, "target": obj.name, "action": action.name if action else None,
        "frames": N, "frame_start": frame_start, "fps": source.fps, "mode": mode,
        "bone_map": {"source": bm.source_preset, "target": bm.target_preset,
                     "pairs": [[r, s, t] for r, s, t in bm.pairs]},
        "written_bones": sorted(rotations), "scale": res.scale,
        "quality": q,
        "seconds": {"read": t1 - t0, "solve": t2 - t1, "write": t3 - t2, "total": t3 - t0},
    }
    log(RS.format_quality(q, res.report.get("target_leg")))
    scene = scene or bpy.context.scene
    scene[RESULT_PROP] = json.dumps(summary)
    return summary


# --------------------------------------------------------------------------------------------
# The operator
# --------------------------------------------------------------------------------------------

def _armature_items(self, context):
    items = [("", "(BVH file)", "read the source from the BVH path")]
    items += [(o.name, o.name, "") for o in bpy.data.objects if o.type == 'ARMATURE']
    return items


class MAREY_OT_retarget(ReportingOperator, bpy.types.Operator):
    """Retarget a BVH clip or an animated armature onto the active armature: rotations transferred
    in world space with rest-pose alignment, root motion scaled by leg length, feet pinned by IK
    with foot locking; one quaternion action named after the clip"""
    bl_idname = "marey.retarget"
    bl_label = "Retarget Motion"
    bl_options = {'REGISTER', 'UNDO'}

    bvh_path: bpy.props.StringProperty(name="BVH File", subtype='FILE_PATH', default="")
    source: bpy.props.StringProperty(name="Source Armature", default="",
                                     description="an animated armature (instead of a BVH file)")
    target: bpy.props.StringProperty(name="Target Armature", default="",
                                     description="default: the active object")
    bone_map: bpy.props.StringProperty(name="Bone Map", default="auto",
                                       description="source naming preset, a .json map file, or auto")
    target_map: bpy.props.StringProperty(name="Target Map", default="auto",
                                         description="target naming preset or auto")
    mode: bpy.props.EnumProperty(name="Rigify Controls", items=[("FK", "FK", "FK controls"),
                                                                ("IK", "IK", "IK controls with poles")],
                                 default="FK")
    frame_start: bpy.props.IntProperty(name="Start", default=0, description="first source frame (0: all)")
    frame_end: bpy.props.IntProperty(name="End", default=0, description="last source frame (0: all)")
    scale: bpy.props.FloatProperty(name="Scale", default=0.0, min=0.0,
                                   description="root motion scale (0: the ratio of leg lengths)")
    in_place: bpy.props.BoolProperty(name="In Place", default=False)
    pin_feet: bpy.props.BoolProperty(name="Pin Feet", default=True)
    lock_feet: bpy.props.BoolProperty(name="Lock Feet in Contacts", default=True)
    pin_hands: bpy.props.BoolProperty(name="Pin Hands", default=False)
    bvh_scale: bpy.props.FloatProperty(name="BVH Scale", default=1.0, min=1e-9)
    axis_up: bpy.props.StringProperty(name="BVH Up Axis", default="Y")
    axis_forward: bpy.props.StringProperty(name="BVH Forward Axis", default="-Z")

    def run(self, context):
        scene = context.scene
        obj = bpy.data.objects.get(self.target) if self.target else context.active_object
        if obj is None or obj.type != 'ARMATURE':
            raise RetargetError("no target armature (make one active or give target=)")
        if obj.mode == 'EDIT':
            raise RetargetError("the target '%s' is in edit mode: leave it first" % obj.name)
        frame_range = None
        if self.source:
            src_obj = bpy.data.objects.get(self.source)
            if src_obj is None or src_obj.type != 'ARMATURE':
                raise RetargetError("no source armature '%s'" % self.source)
            if src_obj == obj:
                raise RetargetError("source and target are the same armature")
            lo = self.frame_start or scene.frame_start
            hi = self.frame_end or scene.frame_end
            if hi < lo:
                raise RetargetError("frame range %d-%d is empty" % (lo, hi))
            source = source_from_armature(scene, src_obj, range(lo, hi + 1))
            start = lo
        elif self.bvh_path:
            path = bpy.path.abspath(self.bvh_path)
            source = load_clip(path, self.bvh_scale, self.axis_forward, self.axis_up)
            if self.frame_start or self.frame_end:
                frame_range = (self.frame_start or 1, self.frame_end or source.frames)
            start = scene.frame_start
        else:
            raise RetargetError("give a BVH file (bvh_path) or a source armature (source)")
        summary = retarget_clip(obj, source, self.bone_map, self.target_map,
                                scale=self.scale or None, in_place=self.in_place,
                                pin_feet=self.pin_feet, lock_feet=self.lock_feet,
                                pin_hands=self.pin_hands, mode=self.mode, frame_start=start,
                                frame_range=frame_range, scene=scene)
        q = summary["quality"]
        de = q.get("direction_error_deg", {"mean": 0.0, "max": 0.0})
        self.report({'INFO'} if not q.get("ik_failed_frames") else {'WARNING'},
                    "Retargeted %d frame(s) of %s onto %s (%d bones, map %s -> %s) in %.3f s; direction "
                    "error mean %.2f, max %.2f deg; IK not converged on %d frame(s)"
                    % (summary["frames"], summary["clip"], obj.name, len(summary["written_bones"]),
                       summary["bone_map"]["source"], summary["bone_map"]["target"],
                       summary["seconds"]["total"], de["mean"], de["max"], len(q.get("ik_failed_frames", []))))
        return {'FINISHED'}


classes = (MAREY_OT_retarget,)
