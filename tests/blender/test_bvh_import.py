# SPDX-License-Identifier: GPL-3.0-or-later
"""marey.import_bvh (addon/bvh_import.py, addon/bvh_clip.py) against Blender's own importer.

The oracle is io_anim_bvh (bpy.ops.import_anim.bvh) and Blender's evaluation of both armatures:
on each shared file (../shared/data/bvh, or $MAREY_BVH_DIR; skipped when absent) the bones'
rest matrices and, at every frame (a stride on long clips), the evaluated pose bones' heads,
tails and rotations in world space must agree within 1e-5 of the skeleton's size. Debian's
Blender 3.4 ships an io_anim_bvh that calls open(path, 'rU'), which Python 3.11 refuses: the
`blender_bvh` fixture replaces that module's `open` (a module global shadows the builtin, so
nothing else changes) by one that drops the 'U' -- what the importer meant; where the importer
works as shipped (4.x, 5.x) the replacement changes nothing.

Also: quaternion curves sign-continuous and Euler curves without jumps, a malformed file as an
ERROR report naming the line (nothing created), undo removing the armature, the menu entry, and
the CLI command import-bvh.
"""
import json
import math
import os
from array import array

import bpy
import pytest
from mathutils import Matrix, Vector

import cli_runner

# Both importers evaluate in float32 (Blender's matrices): positions agree to ~1e-7 of the
# skeleton's size in practice; the bound of issue #10 is 1e-5 of it.
POSE_TOL = 1e-5
# Rotation matrices (unitless), float32 evaluation of both.
ROT_TOL = 1e-5
# At most this many frames compared per clip (an even stride over the whole clip).
MAX_FRAMES = 150

FILES = ("bvhtoolbox_walk01.bvh", "cmu31_jumping_jacks.bvh", "fair1_dab.bvh", "rokoko_jesse_dance.bvh")


@pytest.fixture
def blender_bvh(monkeypatch):
    """io_anim_bvh enabled, its open() accepting the 'rU' mode it passes (see the docstring)."""
    import addon_utils
    addon_utils.enable("io_anim_bvh", default_set=False)
    from io_anim_bvh import import_bvh
    builtin_open = open

    def open_without_u(file, mode="r", *args, **kwargs):
        return builtin_open(file, mode.replace("U", "") or "r", *args, **kwargs)

    monkeypatch.setattr(import_bvh, "open", open_without_u, raising=False)
    return bpy.ops.import_anim.bvh


def _legacy_tails():
    """Whether this Blender's io_anim_bvh averages the children's offsets without the joint's
    own for a joint with several children (until 4.2; fixed by 4.5): read from its source, so
    marey is compared with the importer this Blender has (bvh_clip.load(legacy_tails=))."""
    import inspect
    from io_anim_bvh import import_bvh
    return "rest_head_local + (rest_tail_local" not in inspect.getsource(import_bvh.read_bvh)


def _clip_path(bvh_dir, name):
    path = os.path.join(bvh_dir, name)
    if not os.path.isfile(path):
        pytest.skip("no %s in %s" % (name, bvh_dir))
    return path


def _import_both(path, blender_bvh, **ours):
    """(marey's armature object, Blender's) for one file, both in the empty scene."""
    assert bpy.ops.marey.import_bvh(filepath=path, legacy_tails=_legacy_tails(), **ours) == {"FINISHED"}
    mine = bpy.context.view_layer.objects.active
    assert blender_bvh(filepath=path) == {"FINISHED"}
    theirs = bpy.context.view_layer.objects.active
    assert mine != theirs and mine.type == theirs.type == "ARMATURE"
    return mine, theirs


def _world_pose(obj):
    """Evaluated pose bones in world space: heads, tails (n*3) and rotation matrices (n*9)."""
    pbs = obj.pose.bones
    n = len(pbs)
    mats = array("f", bytes(64 * n))
    pbs.foreach_get("matrix", mats)  # column-major 4x4 per bone, armature space
    w = obj.matrix_world
    lengths = [b.length for b in obj.data.bones]
    heads, tails, rots = [], [], []
    for j in range(n):
        m = mats[16 * j:16 * j + 16]
        col = lambda c: (m[4 * c], m[4 * c + 1], m[4 * c + 2])  # noqa: E731
        h = w @ Vector(col(3))
        y = col(1)
        t = w @ Vector(tuple(col(3)[k] + lengths[j] * y[k] for k in range(3)))
        heads.append(tuple(h))
        tails.append(tuple(t))
        r = w.to_3x3() @ Matrix((col(0), col(1), col(2))).transposed()
        rots.append([r[a][b] for a in range(3) for b in range(3)])
    return heads, tails, rots


def _size(obj):
    """The skeleton's size: the largest extent of its rest heads and tails (world space)."""
    pts = [obj.matrix_world @ b.head_local for b in obj.data.bones] + \
          [obj.matrix_world @ b.tail_local for b in obj.data.bones]
    return max(max(p[k] for p in pts) - min(p[k] for p in pts) for k in range(3))


def _max_diff(a, b):
    return max(abs(x - y) for u, v in zip(a, b) for x, y in zip(u, v))


def _frames_of(obj):
    from marey import anim
    ks = set()
    for fc in anim.fcurves(obj):
        co = array("f", bytes(8 * len(fc.keyframe_points)))
        fc.keyframe_points.foreach_get("co", co)
        ks.update(round(x, 3) for x in co[0::2])
    return sorted(ks)


@pytest.mark.parametrize("rotate_mode", ["QUATERNION", "NATIVE"])
@pytest.mark.parametrize("name", FILES)
def test_same_rest_and_pose_as_blenders_importer(clean_scene, marey_addon, blender_bvh, bvh_dir, name,
                                                 rotate_mode):
    path = _clip_path(bvh_dir, name)
    mine, theirs = _import_both(path, blender_bvh, rotate_mode=rotate_mode)
    assert [b.name for b in mine.data.bones] == [b.name for b in theirs.data.bones]
    assert [b.parent.name if b.parent else None for b in mine.data.bones] == \
           [b.parent.name if b.parent else None for b in theirs.data.bones]
    assert [b.use_connect for b in mine.data.bones] == [b.use_connect for b in theirs.data.bones]
    size = _size(theirs)
    for a, b in zip(mine.data.bones, theirs.data.bones):
        ma, mb = mine.matrix_world @ a.matrix_local, theirs.matrix_world @ b.matrix_local
        assert (ma.translation - mb.translation).length <= POSE_TOL * size, a.name
        assert max(abs(ma[r][c] - mb[r][c]) for r in range(3) for c in range(3)) <= ROT_TOL, a.name
        assert abs(a.length - b.length) <= POSE_TOL * size, a.name
    frames = _frames_of(theirs)
    assert _frames_of(mine) == frames and frames
    stride = max(1, len(frames) // MAX_FRAMES)
    worst = 0.0
    for f in frames[::stride] + frames[-1:]:
        bpy.context.scene.frame_set(int(f))
        ha, ta, ra = _world_pose(mine)
        hb, tb, rb = _world_pose(theirs)
        err = max(_max_diff(ha, hb), _max_diff(ta, tb))
        worst = max(worst, err)
        assert err <= POSE_TOL * size, "frame %d: heads/tails differ by %g (size %g)" % (f, err, size)
        assert _max_diff(ra, rb) <= ROT_TOL, "frame %d: rotations differ" % f
    print("%s %s: worst %.3g of size %.4g" % (name, rotate_mode, worst / size, size))


def _rotation_tracks(obj, prop, count):
    """Per bone: its rotation curves' key values as rows (frames x count)."""
    from marey import anim
    tracks = {}
    for fc in anim.fcurves(obj):
        if not fc.data_path.endswith(prop):
            continue
        bone = fc.data_path.split('"')[1]
        co = array("f", bytes(8 * len(fc.keyframe_points)))
        fc.keyframe_points.foreach_get("co", co)
        tracks.setdefault(bone, [None] * count)[fc.array_index] = co[1::2]
    return {b: list(zip(*cols)) for b, cols in tracks.items()}


@pytest.mark.parametrize("name", FILES)
def test_quaternion_curves_are_sign_continuous(clean_scene, marey_addon, bvh_dir, name):
    path = _clip_path(bvh_dir, name)
    assert bpy.ops.marey.import_bvh(filepath=path) == {"FINISHED"}
    obj = bpy.context.view_layer.objects.active
    tracks = _rotation_tracks(obj, "rotation_quaternion", 4)
    assert len(tracks) == sum(1 for pb in obj.pose.bones if pb.rotation_mode == "QUATERNION" and
                              pb.name in tracks) > 0
    for bone, rows in tracks.items():
        for k in range(1, len(rows)):
            d = sum(a * b for a, b in zip(rows[k - 1], rows[k]))
            assert d > 0, "%s: keys %d and %d are on opposite hemispheres (dot %g)" % (bone, k - 1, k, d)
        # and every key is a unit quaternion (float32 storage)
        assert all(abs(math.sqrt(sum(x * x for x in r)) - 1) < 1e-6 for r in rows)


@pytest.mark.parametrize("name", FILES)
def test_euler_curves_have_no_jumps(clean_scene, marey_addon, blender_bvh, bvh_dir, name):
    """NATIVE: each bone in its channels' Euler order, no step between keys larger than what
    the motion turns (a 2 pi wrap or a branch flip would be a step near 2 pi or pi): our
    largest step is at most Blender's importer's on the same bone (which passes the previous
    Euler as compat too)."""
    path = _clip_path(bvh_dir, name)
    mine, theirs = _import_both(path, blender_bvh, rotate_mode="NATIVE")
    assert [pb.rotation_mode for pb in mine.pose.bones] == [pb.rotation_mode for pb in theirs.pose.bones]
    ours, blenders = _rotation_tracks(mine, "rotation_euler", 3), _rotation_tracks(theirs, "rotation_euler", 3)
    assert ours.keys() == blenders.keys()
    for bone, rows in ours.items():
        step = max((max(abs(a - b) for a, b in zip(rows[k - 1], rows[k])) for k in range(1, len(rows))), default=0)
        ref = blenders[bone]
        ref_step = max((max(abs(a - b) for a, b in zip(ref[k - 1], ref[k])) for k in range(1, len(ref))), default=0)
        assert step <= ref_step + 1e-4, (bone, step, ref_step)
        assert step < 2.0, (bone, step)  # no flip in any shared clip


BAD_FILES = {
    "truncated": ("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n"
                  "End Site\n{\nOFFSET 0 1 0\n}\n}\nMOTION\nFrames: 3\nFrame Time: 0.04\n1 2 3\n4 5 6\n"),
    "channel count": ("HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n"
                      "End Site\n{\nOFFSET 0 1 0\n}\n}\nMOTION\nFrames: 1\nFrame Time: 0.04\n1 2\n"),
    "nesting": "HIERARCHY\nROOT a\n{\nOFFSET 0 0 0\n",
    "not bvh": "hello\n",
}


@pytest.mark.parametrize("kind", sorted(BAD_FILES))
def test_a_malformed_file_is_an_error_report_and_creates_nothing(clean_scene, marey_addon, tmp_path, kind):
    path = tmp_path / "bad.bvh"
    path.write_text(BAD_FILES[kind])
    before = (len(bpy.data.objects), len(bpy.data.armatures), len(bpy.data.actions))
    with pytest.raises(RuntimeError) as info:
        bpy.ops.marey.import_bvh(filepath=str(path))
    msg = str(info.value)
    assert "marey.import_bvh: read_bvh(): line " in msg and "Traceback" not in msg and \
        "internal error" not in msg, msg
    assert (len(bpy.data.objects), len(bpy.data.armatures), len(bpy.data.actions)) == before


def test_a_missing_file_and_a_bad_option_are_error_reports(clean_scene, marey_addon, tmp_path):
    with pytest.raises(RuntimeError, match="marey.import_bvh: cannot read .*nothing.bvh") as info:
        bpy.ops.marey.import_bvh(filepath=str(tmp_path / "nothing.bvh"))
    assert "Traceback" not in str(info.value)
    path = tmp_path / "ok.bvh"
    path.write_text(BAD_FILES["truncated"].replace("Frames: 3", "Frames: 2"))
    with pytest.raises(RuntimeError, match="axis_forward and axis_up must be different axes"):
        bpy.ops.marey.import_bvh(filepath=str(path), axis_forward="Y", axis_up="-Y")
    assert len(bpy.data.objects) == 0


def test_undo_removes_the_armature_and_its_action(clean_scene, marey_addon, tmp_path):
    path = tmp_path / "one.bvh"
    path.write_text(BAD_FILES["truncated"].replace("Frames: 3", "Frames: 2"))
    bpy.ops.ed.undo_push(message="before import")
    # undo=True: as the UI calls it, pushing the operator's undo step (needs the UNDO flag)
    assert bpy.ops.marey.import_bvh("EXEC_DEFAULT", True, filepath=str(path)) == {"FINISHED"}
    assert "one" in bpy.data.objects and "one" in bpy.data.actions
    bpy.ops.ed.undo()
    assert "one" not in bpy.data.objects
    assert len(bpy.data.armatures) == 0 and "one" not in bpy.data.actions


def test_options_scale_frame_start_and_scene_fps(clean_scene, marey_addon, bvh_dir):
    path = _clip_path(bvh_dir, "cmu31_jumping_jacks.bvh")
    from marey import bvh_clip
    clip = bvh_clip.load(path)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 24, 1.0
    scene.frame_end = 20
    assert bpy.ops.marey.import_bvh(filepath=path, scale=0.5, frame_start=10, update_scene_fps=True,
                                    update_scene_range=True) == {"FINISHED"}
    obj = bpy.context.view_layer.objects.active
    assert abs(scene.render.fps / scene.render.fps_base - clip.fps) < 1e-6
    frames = _frames_of(obj)
    assert frames[0] == 10 and frames[-1] == 10 + clip.n_frames - 1 and len(frames) == clip.n_frames
    assert scene.frame_end == 10 + clip.n_frames - 1  # extended to the last key
    # scale: the rest armature is the unscaled one scaled (lengths and heads)
    for b, length in zip(obj.data.bones, clip.lengths):
        assert abs(b.length - 0.5 * length) <= 1e-5 * max(clip.lengths)
    # use_fps_scale: the file's rate mapped onto the scene's
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = 24, 1.0
    assert bpy.ops.marey.import_bvh(filepath=path, use_fps_scale=True) == {"FINISHED"}
    frames = _frames_of(bpy.context.view_layer.objects.active)
    step = 24 * clip.frame_time
    assert abs(frames[-1] - (1 + (clip.n_frames - 1) * step)) < 1e-3


def test_menu_entry_is_in_file_import_and_goes_with_unregister(marey_addon):
    from marey import bvh_import

    def entries():
        return [f for f in bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize() if f is bvh_import._menu]

    assert len(entries()) == 1
    marey_addon.unregister()
    try:
        assert entries() == []
    finally:
        marey_addon.register()
    assert len(entries()) == 1


def test_cli_import_bvh_one_blend_per_clip_and_a_bad_clip_does_not_stop_the_batch(bvh_dir, tmp_path):
    good = [_clip_path(bvh_dir, n) for n in ("bvhtoolbox_walk01.bvh", "cmu31_jumping_jacks.bvh")]
    bad = tmp_path / "broken.bvh"
    bad.write_text(BAD_FILES["channel count"])
    out = tmp_path / "out"
    proc = cli_runner.run(["import-bvh", good[0], str(bad), good[1], "--out-dir", str(out),
                           "--rotate-mode", "native"], cwd=str(tmp_path), timeout=300)
    assert proc.returncode == 1, proc.stderr[-2000:]
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["command"] == "import-bvh" and summary["ok"] is False
    status = [e["status"] for e in summary["files"]]
    assert status == ["ok", "failed", "ok"]
    assert "read_bvh(): line 14" in summary["files"][1]["error"]
    for entry, src in zip((summary["files"][0], summary["files"][2]), good):
        stem = os.path.splitext(os.path.basename(src))[0]
        assert entry["output"] == str(out / (stem + ".blend")) and os.path.isfile(entry["output"])
        assert entry["object"] == stem and entry["action"] == stem and entry["frames"] > 0
    assert not (out / "broken.blend").exists()
    # never overwrites: the same run again fails for the existing outputs
    again = cli_runner.run(["import-bvh", good[0], "--out-dir", str(out)], cwd=str(tmp_path), timeout=300)
    assert again.returncode == 1 and "exists" in json.loads(again.stdout.strip().splitlines()[-1])["files"][0]["error"]


def test_cli_output_opens_with_the_clip_animated(bvh_dir, tmp_path, clean_scene):
    src = _clip_path(bvh_dir, "bvhtoolbox_walk01.bvh")
    proc = cli_runner.run(["import-bvh", src, "--out-dir", str(tmp_path)], cwd=str(tmp_path), timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "bvhtoolbox_walk01.blend"), load_ui=False)
    arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    assert [o.name for o in bpy.data.objects] == ["bvhtoolbox_walk01"] and len(arms) == 1
    assert arms[0].animation_data.action.name == "bvhtoolbox_walk01"


def test_a_clip_without_frames_is_an_armature_without_action(clean_scene, marey_addon, tmp_path):
    path = tmp_path / "still.bvh"
    path.write_text(BAD_FILES["truncated"].replace("Frames: 3", "Frames: 0").rsplit("Frame Time: 0.04\n", 1)[0]
                    + "Frame Time: 0.04\n")
    assert bpy.ops.marey.import_bvh(filepath=str(path)) == {"FINISHED"}
    obj = bpy.data.objects["still"]
    assert [b.name for b in obj.data.bones] == ["a"]
    assert obj.animation_data is None or obj.animation_data.action is None
    assert len(bpy.data.actions) == 0


def test_several_files_in_one_call(clean_scene, marey_addon, tmp_path):
    text = BAD_FILES["truncated"].replace("Frames: 3", "Frames: 2")
    for stem in ("one", "two"):
        (tmp_path / (stem + ".bvh")).write_text(text)
    assert bpy.ops.marey.import_bvh(directory=str(tmp_path), files=[{"name": "one.bvh"}, {"name": "two.bvh"}],
                                    filepath=str(tmp_path / "one.bvh")) == {"FINISHED"}
    assert {o.name for o in bpy.data.objects} == {"one", "two"}
    done = json.loads(bpy.context.scene["marey_import_bvh_last"])
    assert [d["object"] for d in done] == ["one", "two"] and all(d["frames"] == 2 for d in done)
    # a bad file among them: an error, and nothing of that call stays (no undo step is pushed
    # for a CANCELLED operator)
    (tmp_path / "bad.bvh").write_text(BAD_FILES["nesting"])
    counts = (len(bpy.data.objects), len(bpy.data.armatures), len(bpy.data.actions))
    with pytest.raises(RuntimeError, match="read_bvh"):
        bpy.ops.marey.import_bvh(directory=str(tmp_path), files=[{"name": "one.bvh"}, {"name": "bad.bvh"}])
    assert {o.name for o in bpy.data.objects} == {"one", "two"}
    assert (len(bpy.data.objects), len(bpy.data.armatures), len(bpy.data.actions)) == counts


def test_fill_keys_writes_a_new_curve_as_keyframe_insert_would(clean_scene, marey_addon):
    """fcurves.fill_keys (the importer's writer): the keys at the given frames and values
    (float32), LINEAR, auto-clamped handles recalculated (fc.update); refuses a curve with keys,
    NaN, an odd length."""
    from marey import anim, fcurves
    obj = bpy.data.objects.new("e", None)
    clean_scene.collection.objects.link(obj)
    ch = anim.ensure_channels(obj)
    fc = ch.ensure("location", 0, "g")
    co = array("d", [1.0, 0.5, 2.0, 1.5, 4.0, -1.0])
    fcurves.fill_keys(fc, co)
    kp = fc.keyframe_points
    assert [tuple(k.co) for k in kp] == [(1.0, 0.5), (2.0, 1.5), (4.0, -1.0)]
    assert {k.interpolation for k in kp} == {"LINEAR"}
    assert {k.handle_left_type for k in kp} == {"AUTO_CLAMPED"}
    # handles were recalculated: the middle key's handles lie between its neighbours in time
    assert 1.0 < kp[1].handle_left[0] < 2.0 < kp[1].handle_right[0] < 4.0
    assert abs(fc.evaluate(3.0) - 0.25) < 1e-6  # linear between (2, 1.5) and (4, -1)
    with pytest.raises(ValueError, match=r"^fill_keys\(\): the F-curve location\[0\] already has keys"):
        fcurves.fill_keys(fc, co)
    other = ch.ensure("location", 1, "g")
    with pytest.raises(ValueError, match="NaN or infinity"):
        fcurves.fill_keys(other, array("d", [1.0, math.nan]))
    with pytest.raises(ValueError, match="pairs"):
        fcurves.fill_keys(other, array("d", [1.0]))
    assert len(other.keyframe_points) == 0


def test_cli_usage_errors_exit_two(tmp_path):
    assert cli_runner.run(["import-bvh"], cwd=str(tmp_path), timeout=120).returncode == 2  # no clip
    bad_scale = cli_runner.run(["import-bvh", "--scale", "0", "x.bvh"], cwd=str(tmp_path), timeout=120)
    assert bad_scale.returncode == 2 and "--scale must be > 0" in bad_scale.stderr
    bad_mode = cli_runner.run(["import-bvh", "--rotate-mode", "XYZW", "x.bvh"], cwd=str(tmp_path), timeout=120)
    assert bad_mode.returncode == 2
