# SPDX-License-Identifier: GPL-3.0-or-later
"""Import BVH motion capture as an armature and an action: operator marey.import_bvh (File >
Import > Motion Capture (.bvh) [marey]) and the CLI command import-bvh.

The armature and the motion come from bvh_clip (no bpy; the same armature as Blender's own
importer io_anim_bvh, and the same pose at every frame). Here they are only written into
Blender, in bulk: the edit bones' heads, tails and rolls with foreach_set, and one group of
F-curves per bone through fcurves.fill_keys (keyframe_points.add + foreach_set, no Python
statement per key). Rotations are sign-continuous quaternion curves (rotate_mode
'QUATERNION', the default) or Euler curves without jumps (an order, or 'NATIVE': each joint's
order from its channels), made by the core's quat_track_to_euler; location curves for the
joints with position channels. Keys are LINEAR, as io_anim_bvh writes them.

Frames: file frame k is keyed at frame_start + k, or, with use_fps_scale, at frame_start +
k * scene_fps * frame_time (the file's frame time mapped onto the scene's rate, as io_anim_bvh's
option of that name). update_scene_fps sets the scene's rate to the file's; update_scene_range
extends the scene's end to the last key (never shortens it).

Nothing lost: a file is parsed (and every option checked) before anything is created, and an
import that fails half way removes what it made; the operator is undoable (REGISTER, UNDO).
"""
import json
import math
import os
import sys
import time
from array import array

import bpy
from bpy.props import BoolProperty, CollectionProperty, EnumProperty, FloatProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from . import anim, bvh_clip
from .errors import MareyError, ReportingOperator
from .fcurves import bone_path, fill_keys

__all__ = ("import_clip", "import_file", "load_clip", "remove_import", "set_scene_fps",
           "MAREY_OT_import_bvh", "classes", "register_menu", "unregister_menu", "cli_arguments",
           "cli_run")

MENU_TEXT = "Motion Capture (.bvh) [marey]"

_ROTATE_ITEMS = (
    ("QUATERNION", "Quaternion", "Sign-continuous quaternion curves (no flips)"),
    ("NATIVE", "Euler (Native)", "Euler curves in each joint's channel order"),
    ("XYZ", "Euler (XYZ)", ""), ("XZY", "Euler (XZY)", ""), ("YXZ", "Euler (YXZ)", ""),
    ("YZX", "Euler (YZX)", ""), ("ZXY", "Euler (ZXY)", ""), ("ZYX", "Euler (ZYX)", ""),
)
_AXIS_ITEMS = tuple((a, a, "") for a in bvh_clip.AXES)


def _frames(clip, scene, frame_start, use_fps_scale):
    """The key frame of every file frame: frame_start + k, or scaled to the scene's rate."""
    step = scene.render.fps / scene.render.fps_base * clip.frame_time if use_fps_scale else 1.0
    return [frame_start + k * step for k in range(clip.n_frames)]


def set_scene_fps(scene, clip):
    """The scene's frame rate set to the file's (io_anim_bvh's _update_scene_fps): fps the
    rounded rate, fps_base making fps / fps_base exact."""
    new_fps = 1.0 / clip.frame_time
    scene.render.fps = max(1, int(round(new_fps)))
    scene.render.fps_base = scene.render.fps / new_fps


def _new_armature(context, name, clip):
    """A new armature object `name` built from the clip's rest armature, linked to the active
    collection, active and the only one selected. Returns the object; its bones' names (Blender
    may shorten a long name) are those of obj.data.bones, in the clip's order."""
    data = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, data)
    context.collection.objects.link(obj)
    anim.activate_only(obj, context.view_layer)
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        ebs = data.edit_bones
        new = ebs.new
        made = [new(n) for n in clip.names]  # one RNA call per bone: no bulk way to add bones
        ebs.foreach_set("head", clip.heads)
        ebs.foreach_set("tail", clip.tails)
        ebs.foreach_set("roll", clip.rolls)
        for eb, p in zip(made, clip.parents):
            if p >= 0:
                eb.parent = made[p]
        for eb, c in zip(made, clip.connected):
            if c:
                eb.use_connect = True
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    return obj


def import_clip(context, clip, name, *, frame_start=1, use_fps_scale=False, progress=None):
    """Make an armature object `name` animated by the clip (an action named `name`). Returns
    the object. progress(x), if given, is called with the fraction done (0..1) after each
    bone's curves are written. On any error everything this call created is removed before the
    exception goes on."""
    scene = context.scene
    frames = _frames(clip, scene, frame_start, use_fps_scale)
    obj = action = None
    try:
        obj = _new_armature(context, name, clip)
        pbs = obj.pose.bones
        names = [b.name for b in obj.data.bones]
        modes = clip.rotation_modes
        if clip.rotate_mode != "QUATERNION":
            for pb, mode in zip(pbs, modes):
                pb.rotation_mode = mode
        if frames:
            ch = anim.ensure_channels(obj)
            action = ch.action
            action.name = name
            # One co buffer reused by every curve: the frames once, each curve's values copied
            # into the odd slots by one strided slice (of the basis, or of the Euler track).
            n, stride = len(frames), 10 * clip.n_bones
            co = array("d", bytes(16 * n))
            co[0::2] = array("d", frames)
            for j, bone in enumerate(names):
                group = clip.names[j]
                if clip.has_location[j]:
                    for i in range(3):
                        co[1::2] = clip.basis[10 * j + i::stride]
                        fill_keys(ch.ensure(bone_path(bone, "location"), i, group), co)
                if clip.has_rotation[j]:
                    if modes[j] == "QUATERNION":
                        prop, src, first, step = "rotation_quaternion", clip.basis, 10 * j + 3, stride
                    else:
                        prop, src, first, step = "rotation_euler", clip.rotations(j), 0, 3
                    for i in range(4 if step == stride else 3):
                        co[1::2] = src[first + i::step]
                        fill_keys(ch.ensure(bone_path(bone, prop), i, group), co)
                if progress is not None:
                    progress((j + 1) / len(names))
        return obj
    except BaseException:
        remove_import(obj, action)
        raise


def remove_import(obj, action=None):
    """Remove an imported armature object, its armature and its action (what import_clip made;
    None parts are skipped)."""
    if action is None and obj is not None:
        action = anim.action_of(obj)
    if action is not None:
        bpy.data.actions.remove(action)
    if obj is not None:
        data = obj.data
        bpy.data.objects.remove(obj)
        if data is not None and data.users == 0:
            bpy.data.armatures.remove(data)


def load_clip(filepath, *, scale=1.0, rotate_mode="QUATERNION", axis_forward="-Z", axis_up="Y",
              legacy_tails=False):
    """bvh_clip.load with its errors as MareyError (the messages of read_bvh and of the options
    unchanged; a file that cannot be read: its path and the system's reason)."""
    try:
        return bvh_clip.load(filepath, scale=scale, rotate_mode=rotate_mode,
                             axis_forward=axis_forward, axis_up=axis_up, legacy_tails=legacy_tails)
    except OSError as e:
        raise MareyError("cannot read %s: %s" % (filepath, e.strerror or e)) from None
    except ValueError as e:
        raise MareyError(str(e)) from None


def import_file(context, filepath, *, scale=1.0, rotate_mode="QUATERNION", axis_forward="-Z",
                axis_up="Y", frame_start=1, use_fps_scale=False, update_scene_fps=False,
                update_scene_range=False, legacy_tails=False, progress=None, clip=None):
    """Import one BVH file (the operator's work, callable from scripts and the CLI). The object
    and its action are named after the file. Returns (object, clip, summary dict). MareyError
    for a bad file or option; nothing is created then. clip: the file already loaded (load_clip
    with the same options), to import it without reading it again."""
    if clip is None:
        clip = load_clip(filepath, scale=scale, rotate_mode=rotate_mode, axis_forward=axis_forward,
                         axis_up=axis_up, legacy_tails=legacy_tails)
    if clip.n_bones == 0:  # pragma: no cover (read_bvh requires a ROOT)
        raise MareyError("%s has no joints" % filepath)
    scene = context.scene
    render = scene.render
    before = (render.fps, render.fps_base)
    if update_scene_fps:
        set_scene_fps(scene, clip)
        use_fps_scale = False  # one file frame per scene frame now
    name = os.path.splitext(os.path.basename(os.fspath(filepath)))[0] or "BVH"
    try:
        obj = import_clip(context, clip, name, frame_start=frame_start, use_fps_scale=use_fps_scale,
                          progress=progress)
    except BaseException:
        render.fps, render.fps_base = before  # nothing of a failed import stays
        raise
    frames = _frames(clip, scene, frame_start, use_fps_scale)
    if update_scene_range and frames and scene.frame_end < math.ceil(frames[-1]):
        scene.frame_end = int(math.ceil(frames[-1]))
    summary = {"object": obj.name, "action": anim.action_of(obj).name if frames else None,
               "bones": clip.n_bones, "frames": clip.n_frames, "fps": clip.fps,
               "frame_range": [frames[0], frames[-1]] if frames else None,
               "rotate_mode": rotate_mode}
    return obj, clip, summary


class MAREY_OT_import_bvh(ReportingOperator, bpy.types.Operator, ImportHelper):
    """Import BVH motion capture as an armature with a flip-free action (marey)"""
    bl_idname = "marey.import_bvh"
    bl_label = "Import BVH (marey)"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".bvh"
    filter_glob: StringProperty(default="*.bvh", options={"HIDDEN"})
    files: CollectionProperty(type=bpy.types.OperatorFileListElement, options={"HIDDEN", "SKIP_SAVE"})
    directory: StringProperty(subtype="DIR_PATH", options={"HIDDEN", "SKIP_SAVE"})

    scale: FloatProperty(name="Scale", description="Multiplies the file's offsets and positions",
                         default=1.0, min=1e-6, max=1e6, soft_min=0.001, soft_max=1000.0)
    rotate_mode: EnumProperty(name="Rotation", items=_ROTATE_ITEMS, default="QUATERNION",
                              description="Rotation mode of the bones and their curves")
    frame_start: IntProperty(name="Start Frame", description="The file's first frame is keyed here",
                             default=1)
    use_fps_scale: BoolProperty(name="Scale FPS", default=False,
                                description="Map the file's frame time onto the scene's frame rate "
                                            "(keys between frames when they differ)")
    update_scene_fps: BoolProperty(name="Update Scene FPS", default=False,
                                   description="Set the scene's frame rate to the file's")
    update_scene_range: BoolProperty(name="Update Scene Duration", default=False,
                                     description="Extend the scene's end frame to the last key")
    axis_forward: EnumProperty(name="Forward", items=_AXIS_ITEMS, default="-Z")
    axis_up: EnumProperty(name="Up", items=_AXIS_ITEMS, default="Y")
    legacy_tails: BoolProperty(name="Legacy Tails", default=False,
                               description="Tails of joints with several children as Blender's "
                                           "importer made them until 4.2 (only tails differ)")

    def _paths(self):
        if self.files and any(f.name for f in self.files):
            folder = self.directory or os.path.dirname(self.filepath)
            return [os.path.join(folder, f.name) for f in self.files if f.name]
        return [self.filepath]

    def run(self, context):
        paths = self._paths()
        if not paths or not paths[0]:
            raise MareyError("no file given")
        options = dict(scale=self.scale, rotate_mode=self.rotate_mode, axis_forward=self.axis_forward,
                       axis_up=self.axis_up, legacy_tails=self.legacy_tails)
        # Every file read (and checked) before anything is created: a bad one changes nothing.
        clips = [load_clip(path, **options) for path in paths]
        wm = context.window_manager
        done, made = [], []
        render, scene = context.scene.render, context.scene
        before = (render.fps, render.fps_base, scene.frame_end)
        wm.progress_begin(0, len(paths))
        try:
            for i, (path, clip) in enumerate(zip(paths, clips)):
                obj, clip, summary = import_file(
                    context, path, frame_start=self.frame_start, use_fps_scale=self.use_fps_scale,
                    update_scene_fps=self.update_scene_fps,
                    update_scene_range=self.update_scene_range, clip=clip,
                    progress=lambda x, i=i: wm.progress_update(i + x), **options)
                made.append(obj)
                done.append(summary)
        except BaseException:
            for obj in made:  # a CANCELLED operator pushes no undo step: undo it here
                remove_import(obj)
            render.fps, render.fps_base, scene.frame_end = before
            raise
        finally:
            wm.progress_end()
        context.scene["marey_import_bvh_last"] = json.dumps(done)
        last = done[-1]
        self.report({"INFO"}, "marey.import_bvh: %s: %d bones, %d frames at %.6g fps%s"
                    % (last["object"], last["bones"], last["frames"], last["fps"],
                       " (and %d more files)" % (len(done) - 1) if len(done) > 1 else ""))
        return {"FINISHED"}


def _menu(self, context):
    self.layout.operator(MAREY_OT_import_bvh.bl_idname, text=MENU_TEXT)


def register_menu():
    bpy.types.TOPBAR_MT_file_import.append(_menu)


def unregister_menu():
    bpy.types.TOPBAR_MT_file_import.remove(_menu)


classes = (MAREY_OT_import_bvh,)


# --------------------------------------------------------------------------------------------
# CLI: blender -b --python addon/cli.py -- import-bvh CLIP.bvh ... [--out-dir DIR]
# --------------------------------------------------------------------------------------------

def cli_arguments(parser):
    parser.add_argument("files", nargs="+", metavar="CLIP.bvh", help="BVH files to import")
    parser.add_argument("--out-dir", type=str, default=None,
                        help="write CLIP.blend here (default: beside each clip)")
    parser.add_argument("--scale", type=float, default=1.0)
    parser.add_argument("--rotate-mode", type=str.upper, default="QUATERNION",
                        choices=[i[0] for i in _ROTATE_ITEMS])
    parser.add_argument("--frame-start", type=int, default=1)
    parser.add_argument("--fps-scale", action="store_true", help="use_fps_scale")
    parser.add_argument("--update-scene-fps", action="store_true")
    parser.add_argument("--update-scene-range", action="store_true")
    parser.add_argument("--axis-forward", type=str.upper, default="-Z", choices=bvh_clip.AXES)
    parser.add_argument("--axis-up", type=str.upper, default="Y", choices=bvh_clip.AXES)
    parser.add_argument("--legacy-tails", action="store_true",
                        help="tails of joints with several children as Blender's importer made them until 4.2")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing output .blend")
    parser.add_argument("--summary", type=str, default=None, help="also write the JSON summary here")


def _empty_scene():
    """A fresh, empty session for the next clip: every object, armature, action and orphan the
    last one left is gone, and the scene's settings are Blender's defaults."""
    # read_homefile, not read_factory_settings: that also resets the preferences, which would
    # unregister the add-on (tests/blender/conftest.py, clean_scene)
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)


def _import_one(args, path):
    entry = {"input": os.path.abspath(path), "output": None, "status": "failed", "error": None,
             "seconds": 0.0}
    t0 = time.perf_counter()
    try:
        stem = os.path.splitext(os.path.basename(path))[0]
        folder = os.path.abspath(args.out_dir) if args.out_dir else os.path.dirname(os.path.abspath(path))
        out = os.path.join(folder, stem + ".blend")
        if os.path.realpath(out) == os.path.realpath(path):
            raise MareyError("the output %s would overwrite the input" % out)
        if os.path.exists(out) and not args.overwrite:
            raise MareyError("%s exists (give --overwrite to replace it)" % out)
        _, _, summary = import_file(
            bpy.context, path, scale=args.scale, rotate_mode=args.rotate_mode,
            axis_forward=args.axis_forward, axis_up=args.axis_up, frame_start=args.frame_start,
            use_fps_scale=args.fps_scale, update_scene_fps=args.update_scene_fps,
            update_scene_range=args.update_scene_range, legacy_tails=args.legacy_tails)
        os.makedirs(folder, exist_ok=True)
        bpy.ops.wm.save_as_mainfile(filepath=out, check_existing=False, copy=True)
        if not os.path.isfile(out):
            raise MareyError("cannot save %s: Blender wrote nothing" % out)
        entry.update(summary, output=out, status="ok")
    except MareyError as e:
        entry["error"] = str(e)
    except Exception as e:  # noqa: BLE001 -- one clip's failure never stops the batch
        entry["error"] = "internal error: %s: %s" % (type(e).__name__, " ".join(str(e).split()))
    entry["seconds"] = time.perf_counter() - t0
    return entry


def cli_run(args):
    """Import every clip into its own .blend; one JSON summary as stdout's last line. Exit 0
    when every clip was imported, 1 when any failed."""
    from . import cli  # the add-on's copy (emit_summary)
    if args.scale <= 0 or not math.isfinite(args.scale):
        print("cli.py: import-bvh: --scale must be > 0", file=sys.stderr)
        return cli.EXIT_USAGE
    entries = []
    for path in args.files:
        _empty_scene()
        entries.append(_import_one(args, path))
    ok = all(e["status"] == "ok" for e in entries)
    cli.emit_summary({"command": "import-bvh", "ok": ok, "files": entries}, args.summary)
    return cli.EXIT_OK if ok else cli.EXIT_FAILED
