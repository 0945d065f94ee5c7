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
the FK result puts the hands and feet, toe_ik turned like the FK toe (through the foot roll at
rest), and the limbs' IK_FK switched to IK. retarget_rigify.py: an existing animation converted
between Rigify's IK and FK controls (marey.rigify_convert).

The result (bone map used, quality report, timings) is printed and left as JSON in
scene["marey_retarget_result"]; the CLI (retarget_cli.py) prints it per clip.
"""
import json
import sys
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

# Candidate (forward, up) pairs of a file's axes for axis_up 'AUTO' (one per up axis).
_AXIS_CANDIDATES = (("-Z", "Y"), ("-Y", "Z"), ("-Z", "X"), ("Z", "-Y"), ("Y", "-Z"), ("Z", "-X"))


def auto_axes(clip):
    """(axis_forward, axis_up) for a clip loaded with the default axes (-Z, Y): the pair that
    makes its legs point down (hips -> feet, averaged over the motion, Blender's -Z) the most.
    From the motion, not the rest: a file's rest may lie on its side (the shared Rokoko clip's
    legs point along +X at rest; its motion stands in Y up)."""
    from . import bvh_clip
    preset, roles = RM.best_preset(clip.names, exclude=("rigify_fk", "rigify_ik"))
    if len(roles) < 8:
        roles = RM.auto_roles(clip.names, clip.parents)
    idx = {nm: k for k, nm in enumerate(clip.names)}
    feet = [idx[roles[r]] for r in ("foot.L", "foot.R") if roles.get(r) in idx]
    hips = idx.get(roles.get("hips"))
    if not feet or hips is None:
        return "-Z", "Y"
    world = clip.world()
    n, N = len(clip.names), clip.n_frames
    v = [0.0, 0.0, 0.0]
    for f in range(0, N, max(1, N // 50)):  # ~50 samples: a direction, not a hot path
        for j in feet:
            for r in range(3):
                v[r] += world[16 * (f * n + j) + 4 * r + 3] - world[16 * (f * n + hips) + 4 * r + 3]
    c0 = bvh_clip.axis_conversion("-Z", "Y")
    u = [sum(c0[r][k] * v[r] for r in range(3)) for k in range(3)]  # back in the file's axes
    best = min(_AXIS_CANDIDATES, key=lambda fu: sum(bvh_clip.axis_conversion(*fu)[2][k] * u[k]
                                                     for k in range(3)))
    return best


def load_clip(path, scale=1.0, axis_forward="-Z", axis_up="Y"):
    """A BVH file as a retarget_solve.Source (bvh_clip.load: the armature Blender's importer
    builds). axis_up 'AUTO': from the file's legs (auto_axes). A file that does not parse raises
    RetargetError naming it."""
    from . import bvh_clip
    auto = str(axis_up).upper() == "AUTO"
    try:
        clip = bvh_clip.load(path, scale=scale, axis_forward="-Z" if auto else axis_forward,
                             axis_up="Y" if auto else axis_up)
        if auto:
            axis_forward, axis_up = auto_axes(clip)
            if (axis_forward, axis_up) != ("-Z", "Y"):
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
    from .sampling import frame_loop
    rig = Rig(obj)
    reader = PoseReader(rig)
    frame_loop(scene, [int(f) for f in frames], lambda k: reader.sample())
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


def target_arrays(obj, bone_names, rig=None):
    """(full Rig, sub Rig of the bones that matter + their ancestors, Target on the sub rig)."""
    rig = rig or Rig(obj)
    keep = set()
    for name in bone_names:
        i = rig.index[name]
        while i >= 0 and i not in keep:
            keep.add(i)
            i = rig.parents[i]
    sub, _ = rig.subset(sorted(keep))
    # The skeleton marey solves and measures on: the rig's rest made exactly orthonormal
    # (retarget_solve.orthonormal_rest: what the closed-form limb IK needs); everything else
    # uses the rig's own rest.
    skel = _marey.Skeleton(sub.parents, RS.orthonormal_rest(sub.rest, sub.n, sub.parents, sub.lengths, sub.connected), sub.lengths,
                           connected=sub.connected, inherit_rotation=sub.inherit_rotation,
                           # every pose the retarget builds has unit scale, where all inherit-scale
                           # modes agree; FULL lets the closed form take Rigify's ALIGNED limbs
                           inherit_scale=['FULL'] * sub.n, local_location=sub.local_location,
                           names=sub.names)
    tgt = RS.Target(sub.names, sub.parents, sub.rest, sub.lengths, sub.inherit_rotation, skel)
    tgt.local_location = list(sub.local_location)
    tgt.ik_settings = _ik_settings(sub, range(sub.n))
    return rig, sub, tgt


def _rest_heads(names, rest):
    out = []
    for i in range(len(names)):
        out.extend(RS.head(rest, i))
    return out


def make_map(src, obj, bone_map="auto", target_map="auto", mode="FK", rig=None):
    """The BoneMap of src onto armature obj (retarget_maps.build_map)."""
    rig = rig or Rig(obj)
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
    poses = RS.poses_buffer(tgt, N, res.all_bases, res.root)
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
        side = role[len(role.rstrip(".LR")):] if role.endswith((".L", ".R")) else ""
        toe_ctrl, toe = "toe_ik" + side, res.roles.get("toe" + side)
        if role.startswith("foot") and toe_ctrl in rig.index and toe is not None:
            # Rigify's ORG toe copies toe_ik, which hangs from foot_ik through the foot roll
            # (MCH-toe_ik_parent copying MCH-heel.02_roll2): rigid with the roll controls at
            # rest, toe_world = c_world c_rest^-1 toe_rest basis. So the toe's basis is
            # toe_rest^-1 c_rest c_world^-1 (the FK toe's world rotation).
            t_rest = RS.rest_quat(rig.rest, rig.index[toe_ctrl])
            rel = _marey.quat_mul_batch(c_rot, RS.rotation_track(fk, tgt.n, toe[1], N), conjugate_a=True)
            rotations[toe_ctrl] = _marey.quat_mul_batch(RS._qmul(RS._qconj(t_rest), c_rest), rel)
        c_head = RS.head(rig.rest, c)
        e_head = RS.head(tgt.rest, e)
        delta = _marey.quat_mul_batch(e_rot, e_rest, conjugate_b=True)
        c_pos = RS._add_tracks(e_pos, _marey.quat_rotate_batch(delta, array('d', RS._sub(c_head, e_head))))
        disp = RS._affine(c_pos, 1.0, tuple(-v for v in c_head))
        frame = RS.location_frame(None, c, rig.rest, rig.parents, rig.local_location)
        locations[ctrl] = _marey.quat_rotate_batch(RS._qconj(frame), disp)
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
            p_rest = RS.location_frame(None, p, rig.rest, rig.parents, rig.local_location)
            locations[pole] = _marey.quat_rotate_batch(RS._qconj(p_rest),
                                                       RS._affine(pole_pos, 1.0, tuple(-v for v in p_head)))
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
        source = load_clip(source, axis_up="AUTO")
    if frame_range is not None:
        source = _slice_frames(source, int(frame_range[0]) - 1, int(frame_range[1]) - 1)
    t1 = time.perf_counter()
    full = Rig(obj)
    if isinstance(bone_map, RM.BoneMap):
        bm = bone_map
    else:
        try:
            bm = make_map(source, obj, bone_map, target_map, mode, rig=full)
        except RM.MapError as e:
            raise RetargetError(str(e))
    log(bm.describe())
    bones = [t for r, s, t in bm.pairs] + list(bm.geometry.values()) + [b for v in bm.also.values() for b in v]
    rig, sub, tgt = target_arrays(obj, bones, rig=full)
    opts = RS.Options(scale=scale, in_place=in_place, pin_feet=pin_feet, pin_hands=pin_hands,
                      lock_feet=lock_feet, height_threshold=height_threshold,
                      speed_threshold=speed_threshold)
    try:
        res = RS.retarget(source, tgt, bm, opts)
    except (RS.RetargetError, ValueError) as e:
        raise RetargetError(str(e))
    t2 = time.perf_counter()
    res.bone_names_joint = {r: tgt.names[g] for r, (s_, t_, g) in res.roles.items()}
    N = source.frames
    frames = array('d', (float(frame_start + k) for k in range(N)))
    rotations = {tgt.names[b]: q for b, q in res.bases.items()}
    locations = {}
    if res.root is not None:
        ht, loc = res.root
        locations[tgt.names[ht]] = loc
    props = list(bm.properties)
    if mode == "IK" and bm.ik:
        r2, l2, _ = _ik_controls(obj, rig, sub, tgt, res, bm, N)
        rotations.update(r2)
        locations.update(l2)
    name = action_name or (source.name + " " + obj.name if getattr(source, "from_armature", False)
                           else source.name)
    action = _write(obj, name, frames, rotations, locations,
                    (frames[0], frames[-1]))
    for bone, prop, value in props:
        # Rigify's IK_FK etc.: the limbs follow what was written. The value in the property's
        # own type (Blender 5 keeps typed ID properties: pole_vector is a bool there, an int in 3.4).
        pb = obj.pose.bones[bone]
        old = pb.get(prop)
        pb[prop] = type(old)(value) if isinstance(old, (bool, int, float)) else value
    if props:
        # A custom property set from Python tags nothing: without this the rig's drivers that
        # read it (Rigify's IK/FK switch) keep their old values through frame changes.
        obj.update_tag()
        log("set %s" % ", ".join("%s[%r] = %g" % p for p in props))
    t3 = time.perf_counter()
    q = res.quality
    summary = {
        "clip": source.name, "target": obj.name, "action": action.name if action else None,
        "frames": N, "frame_start": frame_start, "fps": source.fps, "mode": mode,
        "bone_map": {"source": bm.source_preset, "target": bm.target_preset,
                     "pairs": [[r, s, t] for r, s, t in bm.pairs]},
        "written_bones": sorted(rotations), "scale": res.scale,
        "joints": {r: res.bone_names_joint[r] for r in res.bone_names_joint},
        "next_roles": res.next_roles,
        "properties": [list(p) for p in props],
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
    axis_up: bpy.props.StringProperty(name="BVH Up Axis", default="AUTO",
                                      description="the file's up axis, or AUTO (from its legs)")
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


# --------------------------------------------------------------------------------------------
# The CLI: blender -b --python addon/cli.py -- retarget --target RIG.blend --map NAME CLIP.bvh ...
# --------------------------------------------------------------------------------------------

CLIP_MARK = "MAREY_RETARGET_CLIP "  # a --single child's one result line


def cli_arguments(parser):
    parser.add_argument("files", nargs="+", metavar="CLIP.bvh", help="BVH clips to retarget")
    parser.add_argument("--target", required=True, metavar="RIG.blend", help="the .blend holding the rig")
    parser.add_argument("--rig", default=None, help="the rig object (default: the armature the "
                                                    "bone maps fit best)")
    parser.add_argument("--map", default="auto", help="source naming preset (%s), a .json bone "
                        "map, or auto" % ", ".join(RM.preset_names()))
    parser.add_argument("--target-map", default="auto", help="target naming preset or auto")
    parser.add_argument("--mode", type=str.upper, default="FK", choices=["FK", "IK"],
                        help="Rigify rigs: FK controls or IK controls with poles")
    parser.add_argument("--jobs", type=int, default=1, help="clips in parallel Blender processes")
    parser.add_argument("--out-dir", default=None, help="default: beside each clip")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing output (never an input)")
    parser.add_argument("--scale", type=float, default=None, help="root motion scale (default: leg ratio)")
    parser.add_argument("--bvh-scale", type=float, default=1.0)
    parser.add_argument("--axis-forward", default="-Z", help="with --axis-up (default: auto)")
    parser.add_argument("--axis-up", default="AUTO", help="the file's up axis, or AUTO (from its legs)")
    parser.add_argument("--in-place", action="store_true")
    parser.add_argument("--no-pin-feet", action="store_true")
    parser.add_argument("--no-lock-feet", action="store_true")
    parser.add_argument("--pin-hands", action="store_true")
    parser.add_argument("--summary", default=None, help="also write the JSON summary here")
    parser.add_argument("--timeout", type=float, default=None, help="seconds per clip with --jobs")
    parser.add_argument("--single", action="store_true", help=argparse_suppress())
    parser.add_argument("--serve", action="store_true", help=argparse_suppress())
    # tests: the children do every clip (this process none), from the start
    parser.add_argument("--children-only", action="store_true", help=argparse_suppress())


def argparse_suppress():
    import argparse
    return argparse.SUPPRESS


def _output_path(args, clip):
    stem = os.path.splitext(os.path.basename(clip))[0]
    folder = args.out_dir or os.path.dirname(os.path.abspath(clip))
    return os.path.join(os.path.abspath(folder), stem + ".blend")


def _pick_rig(name):
    arms = [o for o in bpy.data.objects if o.type == 'ARMATURE']
    if name:
        obj = bpy.data.objects.get(name)
        if obj is None or obj.type != 'ARMATURE':
            raise RetargetError("no armature '%s' in the target file (armatures: %s)"
                                % (name, ", ".join(o.name for o in arms) or "none"))
        return obj
    if not arms:
        raise RetargetError("the target file has no armature")
    if len(arms) == 1:
        return arms[0]
    scored = []
    for o in arms:
        names = [b.name for b in o.data.bones]
        _, roles = RM.best_preset(names)
        scored.append((len(roles), len(names), o.name, o))
    scored.sort(key=lambda t: (t[0], t[1]), reverse=True)
    return scored[0][3]


def retarget_file(args, clip, out):
    """One clip: open the target .blend afresh, retarget, save to out. Never raises: the entry."""
    t0 = time.perf_counter()
    entry = {"input": os.path.abspath(clip), "output": None, "status": "failed", "error": None,
             "seconds": 0.0}
    try:
        inputs = {os.path.realpath(args.target)} | {os.path.realpath(f) for f in args.files}
        if os.path.realpath(out) in inputs:
            raise RetargetError("the output %s would overwrite an input" % out)
        if os.path.exists(out) and not args.overwrite:
            raise RetargetError("the output %s exists (give --overwrite)" % out)
        if not os.path.isfile(clip):
            raise RetargetError("no such file: %s" % clip)
        source = load_clip(clip, args.bvh_scale, args.axis_forward, args.axis_up)
        try:
            bpy.ops.wm.open_mainfile(filepath=os.path.abspath(args.target), load_ui=False)
        except RuntimeError as e:
            raise RetargetError("cannot open %s: %s" % (args.target, str(e).strip()))
        obj = _pick_rig(args.rig)
        scene = bpy.context.scene
        fps = source.fps
        scene.render.fps, scene.render.fps_base = max(1, int(round(fps))), max(1, int(round(fps))) / fps
        summary = retarget_clip(obj, source, args.map, args.target_map, scale=args.scale,
                                in_place=args.in_place, pin_feet=not args.no_pin_feet,
                                lock_feet=not args.no_lock_feet, pin_hands=args.pin_hands,
                                mode=args.mode, frame_start=1, scene=scene,
                                log=lambda text: print(text, file=sys.stderr))
        scene.frame_start, scene.frame_end = 1, source.frames
        os.makedirs(os.path.dirname(out), exist_ok=True)
        bpy.ops.wm.save_as_mainfile(filepath=out, check_existing=False, copy=True)
        entry.update(status="ok", output=out, result=summary)
    except MareyError as e:
        entry["error"] = str(e)
    except Exception as e:  # one clip never stops the batch, nor shows a traceback
        entry["error"] = "internal error: %s: %s" % (type(e).__name__, e)
    entry["seconds"] = time.perf_counter() - t0
    return entry


# A child Blender's start-up to its first clip (Blender 3.4.1 -b --factory-startup, the add-on
# registered, the target .blend opened): measured 2.3 s on the 2-core CI machine.
CHILD_STARTUP_SECONDS = 2.3
SERVE_READY = "MAREY_RETARGET_READY"  # a --serve child is up and reads clip paths from stdin


def _child_command(args):
    here = os.path.dirname(os.path.abspath(__file__))
    cli_path = os.path.join(here, "cli.py")
    binary = bpy.app.binary_path or sys.executable
    cmd = [binary, "-b", "--factory-startup", "--python", cli_path, "--", "retarget", "--single", "--serve"]
    for flag in ("target", "rig", "map", "target_map", "mode", "out_dir", "scale", "bvh_scale",
                 "axis_forward", "axis_up"):
        v = getattr(args, flag)
        if v is not None:
            cmd.append("--%s=%s" % (flag.replace("_", "-"), v))  # '=': values like -Z
    for flag in ("overwrite", "in_place", "no_pin_feet", "no_lock_feet", "pin_hands"):
        if getattr(args, flag):
            cmd.append("--" + flag.replace("_", "-"))
    if bpy.app.binary_path == "" or not os.path.isfile(binary) or "python" in os.path.basename(binary):
        cmd = [sys.executable, cli_path, "retarget", "--single", "--serve"] + cmd[cmd.index("--serve") + 1:]
    # every input: the child checks that no output overwrites one; the clips come on stdin
    return cmd + [os.path.abspath(c) for c in args.files]


def _free_cores():
    """Cores no process is using now (the 1-minute load average, rounded): a child Blender on a
    busy machine only takes CPU from this process (measured, 2 cores at load 2.4: 12 clips of
    0.3 s, --jobs 1 4.9 s, --jobs 2 with a child 6.0 s)."""
    cores = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):  # no load average (Windows): assume one core is ours
        return cores - 1
    return max(0, int(cores - load + 0.5))


class _Queue:
    """The clips not started yet (largest file first), shared by this process and its children.

    This process takes from the front. A child, once up, takes from the back only when that ends
    the batch sooner: when the clip's estimated cost is below what this process alone still has
    to do (the rest of its current clip and every queued one). Costs are file sizes times the
    seconds per byte this process measured on its finished clips (or, before it finished one, the
    time its current clip has taken so far: a lower bound). Short clips so never wait for a child
    Blender's start-up."""

    def __init__(self, items, sizes):
        import threading
        self.items = list(items)
        self.sizes = sizes
        self.lock = threading.Lock()
        self.current = None  # (clip, start time) of this process's clip
        self.seconds = 0.0
        self.bytes = 0
        self.procs = {}  # child thread ident -> (Popen, holding a clip)
        self.finished = False
        self.children_only = False

    def _rate(self, now):
        if self.bytes:
            return self.seconds / self.bytes
        if self.current is not None:
            return (now - self.current[1]) / max(1, self.sizes[self.current[0]])
        return None

    def take(self):
        with self.lock:
            k = self.items.pop(0) if self.items else None
            self.current = (k, time.perf_counter()) if k is not None else None
            return k

    def done(self, k, seconds):
        with self.lock:
            self.seconds += seconds
            self.bytes += max(1, self.sizes[k])
            self.current = None

    def take_child(self, me):
        """The next clip for child `me` (marked as holding it), or None: it has nothing to do."""
        with self.lock:
            if not self.items or self.finished:
                return None
            now = time.perf_counter()
            rate = self._rate(now)
            k = self.items[-1]
            if rate is not None and not self.children_only:
                left = sum(self.sizes[j] for j in self.items) * rate
                if self.current is not None:
                    left += max(0.0, self.sizes[self.current[0]] * rate - (now - self.current[1]))
                if self.sizes[k] * rate >= left:
                    return None  # this process gets there first
            self.procs[me][1] = True
            return self.items.pop()


def _serve(args, plans):
    """A --serve child: ready line, then one clip path a line on stdin -> one CLIP_MARK line."""
    by_input = {os.path.abspath(f): (f, o) for f, o in plans}
    print(SERVE_READY, flush=True)
    ok = True
    for line in sys.stdin:
        path = line.strip()
        if not path:
            break
        plan = by_input.get(os.path.abspath(path))
        if plan is None:
            entry = {"input": path, "output": None, "status": "failed", "seconds": 0.0,
                     "error": "not one of the batch's inputs"}
        else:
            entry = retarget_file(args, *plan)
        print(CLIP_MARK + json.dumps(entry), flush=True)
        ok = ok and entry["status"] == "ok"
    return ok


def _child(args, queue, plans, done, cmd):
    """One child Blender fed clips from `queue` until it is empty; each result into done[k]."""
    import subprocess
    import threading
    t0 = time.perf_counter()
    tail = []

    def drain(stream):
        for line in stream:
            if line.strip():
                tail.append(line.rstrip())
                del tail[:-3]

    def failed(k, why):
        done[k] = {"input": os.path.abspath(plans[k][0]), "output": None, "status": "failed",
                   "error": why, "seconds": time.perf_counter() - t0}

    try:
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, bufsize=1)
    except OSError as e:  # this process does the clips
        print("marey retarget: cannot start a child Blender: %s" % e, file=sys.stderr)
        return
    threading.Thread(target=drain, args=(proc.stderr,), daemon=True).start()
    me = threading.get_ident()
    with queue.lock:
        if queue.finished:  # the batch is over before this child started
            proc.kill()
        queue.procs[me] = [proc, False]
    for line in proc.stdout:  # its start-up: the clips meanwhile go to the others
        if line.startswith(SERVE_READY):
            break
    try:
        while proc.poll() is None:
            k = queue.take_child(me)
            if k is None:
                break
            timer = threading.Timer(args.timeout, proc.kill) if args.timeout else None
            if timer:
                timer.start()
            t1 = time.perf_counter()
            entry = None
            try:
                proc.stdin.write(os.path.abspath(plans[k][0]) + "\n")
                proc.stdin.flush()
                for line in proc.stdout:
                    if line.startswith(CLIP_MARK):
                        try:
                            entry = json.loads(line[len(CLIP_MARK):])
                        except ValueError:
                            pass
                        break
            except OSError:
                pass
            finally:
                if timer:
                    timer.cancel()
            if entry is None:
                code = proc.poll()
                failed(k, "Blender exited (%s) without a result for this clip: %s"
                       % ("timeout after %g s" % args.timeout if args.timeout and time.perf_counter() - t1 >= args.timeout
                          else "status %s" % code, " | ".join(tail)))
                break
            entry["process_seconds"] = time.perf_counter() - t0
            done[k] = entry
            queue.procs[me][1] = False
            _progress(entry)
    finally:
        try:
            proc.stdin.close()
        except OSError:
            pass
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()


def cli_run(args):
    """Every clip onto the rig, one .blend each; stdout's last line the JSON summary (per clip:
    status, output, error, the retarget result with its quality report). Exit 0 when every clip
    succeeded, 1 when any failed, 2 for a usage error."""
    from . import cli
    if args.jobs < 1:
        print("cli.py: retarget: --jobs must be >= 1", file=sys.stderr)
        return cli.EXIT_USAGE
    if not os.path.isfile(args.target):
        print("cli.py: retarget: no target file %s" % args.target, file=sys.stderr)
        return cli.EXIT_USAGE
    t0 = time.perf_counter()
    plans = [(f, _output_path(args, f)) for f in args.files]
    if args.single:  # a child: its clips (from stdin with --serve), one result line each
        if args.serve:
            return cli.EXIT_OK if _serve(args, plans) else cli.EXIT_FAILED
        ok = True
        for plan in plans:
            entry = retarget_file(args, *plan)
            print(CLIP_MARK + json.dumps(entry), flush=True)
            ok = ok and entry["status"] == "ok"
        return cli.EXIT_OK if ok else cli.EXIT_FAILED
    outs = [o for _, o in plans]
    dup = {o for o in outs if outs.count(o) > 1}
    entries = [None] * len(plans)
    todo = []
    for k, (f, o) in enumerate(plans):
        if o in dup:
            entries[k] = {"input": os.path.abspath(f), "output": None, "status": "failed",
                          "error": "two clips would write %s" % o, "seconds": 0.0}
        else:
            todo.append(k)
    # --jobs N: this process is one of the N workers, N-1 child Blenders the others; all take the
    # next clip from one queue, longest (largest file) first. A child's start-up (~2.3 s) is not
    # lost: until it is up, this process goes on with the clips, so a batch of short clips is
    # never slower than --jobs 1 (measured in bench_retarget.py's batch lines).
    sizes = {k: os.path.getsize(plans[k][0]) if os.path.isfile(plans[k][0]) else 0 for k in todo}
    todo.sort(key=lambda k: -sizes[k])
    queue = _Queue(todo, sizes)
    threads = []
    import threading
    started = threading.Lock()
    cmd = _child_command(args) if args.jobs > 1 else None  # (bpy read here, not in the timer's thread)

    def start_children():
        # Once, and only when there is more work left than a child's start-up: a child Blender
        # starting takes a core for ~CHILD_STARTUP_SECONDS, which on a small machine slows this
        # process's clips (measured: 4 short clips, 0.6 s of work, 2.0 s -> 2.8 s wall with one
        # child started at once).
        if not started.acquire(blocking=False):
            return
        count = args.jobs if args.children_only else min(args.jobs - 1, len(todo) - 1, _free_cores())
        for _ in range(count):
            t = threading.Thread(target=_child, args=(args, queue, plans, entries, cmd), daemon=True)
            t.start()
            threads.append(t)

    def worth_children():
        with queue.lock:
            rate = queue._rate(time.perf_counter())
            left = sum(sizes[j] for j in queue.items)
        return rate is not None and rate * left > CHILD_STARTUP_SECONDS

    watch = None
    if args.jobs > 1 and args.children_only:
        queue.children_only = True
        start_children()
        for t in threads:
            t.join()
    elif args.jobs > 1 and len(todo) > 1:
        # the first clip still running after a start-up's time: the clips are long
        watch = threading.Timer(CHILD_STARTUP_SECONDS, start_children)
        watch.daemon = True
        watch.start()
    while True:
        k = queue.take()
        if k is None:
            break
        t1 = time.perf_counter()
        entries[k] = retarget_file(args, *plans[k])
        queue.done(k, time.perf_counter() - t1)
        _progress(entries[k])
        if watch is not None and worth_children():
            start_children()
    if watch is not None:
        watch.cancel()
        started.acquire(blocking=False)  # no child starts after this
    with queue.lock:  # children still starting or idle are not waited for: stopped
        queue.finished = True
        for proc, busy in queue.procs.values():
            if not busy:
                proc.kill()
    for t in threads:
        t.join()
    for k in todo:  # a child that died holding no clip leaves none behind; this is a guard
        if entries[k] is None:
            entries[k] = retarget_file(args, *plans[k])
            _progress(entries[k])
    ok = all(e["status"] == "ok" for e in entries)
    cli.emit_summary({"command": "retarget", "ok": ok, "failed": sum(e["status"] != "ok" for e in entries),
                      "jobs": args.jobs, "seconds": time.perf_counter() - t0, "target": os.path.abspath(args.target),
                      "files": entries}, args.summary)
    return cli.EXIT_OK if ok else cli.EXIT_FAILED


def _progress(e):
    q = (e.get("result") or {}).get("quality", {})
    de = q.get("direction_error_deg")
    print("marey retarget %s: %s (%.2f s)%s%s" % (
        e["status"], e["input"], e.get("process_seconds", e["seconds"]),
        ": " + e["error"] if e.get("error") else "",
        "; direction error mean %.2f, max %.2f deg" % (de["mean"], de["max"]) if de else ""),
        file=sys.stderr)
