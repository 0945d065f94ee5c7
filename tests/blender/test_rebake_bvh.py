# SPDX-License-Identifier: GPL-3.0-or-later
"""marey.rebake_rotation on real motion capture: Euler -> quaternion -> Euler keeps every pose.

The BVH files come from ../shared/data/bvh (skipped when absent) and are imported by Blender's own
importer (io_anim_bvh) with native rotation modes. Oracle: Blender's evaluated pose matrices
(pose_bone.matrix, armature space) of the imported animation at every frame.
"""
import builtins
import contextlib
import math
import os
import subprocess
import sys

import bpy
import pytest
from fcurve_snapshot import snapshot
from rigs import marey_modules

# Pose matrices after two rebakes, against the original: each rebake stores rotations in float32
# (about 2e-6 rad per bone, see test_curves_write.F32_ANGLE, more for large unwrapped Euler
# angles), and a bone's world rotation error adds up along the chain (up to ~8 bones deep here):
# 8 x 2e-6 ~ 2e-5 rad. Positions follow with lever arms up to the rig's size, so they are compared
# relative to it: 2e-5 of the rig size. (Measured: ~5e-7 for both.) A wrong order, sign or frame
# gives errors of 1e-2 and more.
ANGLE_TOL = 2e-5
POS_TOL = 2e-5

# The file and the Euler order of its joints (the root may differ: it is rebaked back to its own).
FILES = [("cmu31_jumping_jacks.bvh", "ZYX"), ("bvhtoolbox_walk01.bvh", "ZXY")]


@contextlib.contextmanager
def open_without_universal_newlines():
    """Blender 3.4.1's importer calls open(path, 'rU'); Python 3.11 removed 'U' (universal
    newlines are the default anyway), so drop it for the duration of the import."""
    real = builtins.open

    def patched(file, mode="r", *args, **kwargs):
        if isinstance(mode, str) and "U" in mode:
            mode = mode.replace("U", "") or "r"
        return real(file, mode, *args, **kwargs)

    builtins.open = patched
    try:
        yield
    finally:
        builtins.open = real


def import_bvh(path):
    if not hasattr(bpy.types, "IMPORT_ANIM_OT_bvh"):  # Blender's BVH importer is an add-on
        import addon_utils
        addon_utils.enable("io_anim_bvh", default_set=False)
        # io_anim_bvh ships with Blender: failing to enable it is a broken install, a failure.
        assert hasattr(bpy.types, "IMPORT_ANIM_OT_bvh"), \
            "Blender's bundled BVH importer (io_anim_bvh) could not be enabled"
    with open_without_universal_newlines():
        assert bpy.ops.import_anim.bvh(filepath=path, rotate_mode="NATIVE") == {"FINISHED"}
    obj = bpy.context.view_layer.objects.active
    assert obj is not None and obj.type == "ARMATURE"
    return obj


def pose_matrices(obj, frames):
    out = []
    for f in frames:
        bpy.context.scene.frame_set(f)
        out.append([pb.matrix.copy() for pb in obj.pose.bones])
    return out


def rig_size(obj):
    heads = [b.head_local for b in obj.data.bones] + [b.tail_local for b in obj.data.bones]
    return max((a - b).length for a in heads for b in heads[:1] + heads[-1:]) or 1.0


def compare(ref, got, size):
    worst_angle, worst_pos = 0.0, 0.0
    for mf, gf in zip(ref, got):
        for a, b in zip(mf, gf):
            r = (a.to_3x3().transposed() @ b.to_3x3())  # relative rotation
            # angle = atan2(sin, cos) with sin from the skew part and cos from the trace: acos of
            # the trace alone would lose ~5e-4 rad to float32 rounding near zero.
            tr = r[0][0] + r[1][1] + r[2][2]
            sx, sy, sz = r[2][1] - r[1][2], r[0][2] - r[2][0], r[1][0] - r[0][1]
            ang = math.atan2(0.5 * math.sqrt(sx * sx + sy * sy + sz * sz), 0.5 * (tr - 1.0))
            worst_angle = max(worst_angle, ang)
            worst_pos = max(worst_pos, (a.translation - b.translation).length / size)
    return worst_angle, worst_pos


@pytest.mark.parametrize("name,order", FILES)
def test_bvh_rebake_to_quaternion_and_back_keeps_every_pose(clean_scene, marey_addon, bvh_dir, name, order):
    m = marey_modules(marey_addon)
    path = os.path.join(bvh_dir, name)
    # Only a missing data folder skips (the bvh_dir fixture); a listed file missing from a
    # present folder is a failure.
    assert os.path.isfile(path), "no %s in %s" % (name, bvh_dir)
    obj = import_bvh(path)
    modes = {pb.name: pb.rotation_mode for pb in obj.pose.bones}
    assert order in set(modes.values()) and set(modes.values()) <= set(m.bone_rotation.EULER_ORDERS)
    act = obj.animation_data.action
    lo, hi = (int(round(x)) for x in act.frame_range)
    frames = list(range(lo, hi + 1))
    ref = pose_matrices(obj, frames)
    size = rig_size(obj)
    locs = {k: v for k, v in snapshot(m.anim.fcurves(obj)).items() if not k[0].endswith("rotation_euler")}

    assert bpy.ops.marey.rebake_rotation(bones="ANIMATED", target_mode="QUATERNION", resample="KEYS") == {"FINISHED"}
    assert {pb.rotation_mode for pb in obj.pose.bones} == {"QUATERNION"}
    ang, pos = compare(ref, pose_matrices(obj, frames), size)
    print("\n%s -> quaternion: max rotation error %.2e rad, position %.2e of rig size" % (name, ang, pos))
    assert ang < ANGLE_TOL and pos < POS_TOL

    for mode in sorted(set(modes.values())):  # back to each bone's own order
        names = ",".join(n for n, m in modes.items() if m == mode)
        assert bpy.ops.marey.rebake_rotation(bone_names=names, target_mode=mode, resample="KEYS") == {"FINISHED"}
    assert {pb.name: pb.rotation_mode for pb in obj.pose.bones} == modes
    ang, pos = compare(ref, pose_matrices(obj, frames), size)
    print("%s -> quaternion -> Euler: max rotation error %.2e rad, position %.2e of rig size" % (name, ang, pos))
    assert ang < ANGLE_TOL and pos < POS_TOL
    after = snapshot(m.anim.fcurves(obj))
    for k, v in locs.items():  # location curves, untouched; quaternion curves: the last rebake's source
        if not k[0].endswith("rotation_quaternion"):
            assert after[k] == v, k


def test_without_the_shared_data_the_bvh_tests_skip(tmp_path):
    """A clone without ../shared (CI) must skip these tests, not fail them: run this module's BVH
    test in a fresh Blender with the data folder pointing nowhere."""
    env = dict(os.environ, MAREY_BVH_DIR=str(tmp_path / "no-such-folder"))
    run_py = os.path.join(os.path.dirname(os.path.abspath(__file__)), "run.py")
    # A fresh Blender: the binary with run.py, or (bpy as a Python module, no binary) the same
    # Python running run.py, which then imports bpy itself.
    start = ([bpy.app.binary_path, "-b", "--factory-startup", "--python", run_py] if bpy.app.binary_path
             else [sys.executable, run_py])
    proc = subprocess.run(start + ["--", "-q", "-p", "no:cacheprovider", "-k", "keeps_every_pose",
                                   os.path.abspath(__file__)],
                          env=env, cwd=str(tmp_path), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout[-2000:]
    assert "%d skipped" % len(FILES) in proc.stdout and "passed" not in proc.stdout, proc.stdout[-2000:]
