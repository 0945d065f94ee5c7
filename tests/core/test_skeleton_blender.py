# SPDX-License-Identifier: GPL-3.0-or-later
"""The FK oracle and the C core against Blender's own pose evaluation.

One `blender -b --factory-startup` run (about a second) builds random armatures with every flag
and inherit-scale mode, poses them (location, quaternion, non-uniform scale), and dumps
bone.matrix_local, pose_bone.matrix and pose_bone.tail. Both the numpy model
(skeleton_oracle.py) and _marey.Skeleton.fk() must reproduce them to Blender's float32
precision. Skipped only when no `blender` executable is found (say so in the run's summary).
"""
import json
import os
import shutil
import subprocess

import numpy as np
import pytest

import _marey
import skeleton_oracle as O

BLENDER = shutil.which("blender")

# Blender evaluates in float32 (eps 1.2e-7) through up to ~10 matrix products of magnitude ~5:
# a few 1e-6 absolute is its rounding; 2e-5 leaves a margin and still catches any wrong formula
# (a wrong mode or flag moves matrices by O(0.1)).
BLENDER_ATOL = 2e-5

DUMP = r'''
import bpy, json, sys, random, math
seed, n_arm, n, out = [int(a) if a.isdigit() else a for a in sys.argv[sys.argv.index("--") + 1:]]
rng = random.Random(seed)
modes = ['FULL', 'FIX_SHEAR', 'ALIGNED', 'AVERAGE', 'NONE', 'NONE_LEGACY']
result = []
for a in range(n_arm):
    arm = bpy.data.armatures.new("A%d" % a)
    ob = bpy.data.objects.new("A%d" % a, arm)
    bpy.context.scene.collection.objects.link(ob)
    bpy.context.view_layer.objects.active = ob
    bpy.ops.object.mode_set(mode='EDIT')
    ebs = []
    for b in range(n):
        eb = arm.edit_bones.new("b%d" % b)
        p = -1 if b == 0 else rng.randint(-1, b - 1)
        head = [rng.uniform(-1, 1) for _ in range(3)]
        if p >= 0 and rng.random() < 0.6:
            head = list(ebs[p].tail)
        d = [rng.gauss(0, 1) for _ in range(3)]
        L = rng.uniform(0.3, 2.0) / math.sqrt(sum(x * x for x in d))
        eb.head = head
        eb.tail = [head[i] + d[i] * L for i in range(3)]
        eb.roll = rng.uniform(-3, 3)
        if p >= 0:
            eb.parent = ebs[p]
            eb.use_connect = rng.random() < 0.4
        eb.use_inherit_rotation = rng.random() < 0.7
        eb.use_local_location = rng.random() < 0.7
        eb.inherit_scale = modes[(a * n + b) % 6] if rng.random() < 0.5 else rng.choice(modes)
        ebs.append(eb)
    parents = [(-1 if eb.parent is None else ebs.index(eb.parent)) for eb in ebs]
    bpy.ops.object.mode_set(mode='POSE')
    for b in range(n):
        pb = ob.pose.bones["b%d" % b]
        pb.rotation_mode = 'QUATERNION'
        q = [rng.gauss(0, 1) for _ in range(4)]
        nq = math.sqrt(sum(x * x for x in q))
        pb.rotation_quaternion = [x / nq for x in q]
        pb.location = [rng.uniform(-0.5, 0.5) for _ in range(3)]
        pb.scale = [rng.uniform(0.5, 1.8) for _ in range(3)]
    bpy.context.view_layer.update()
    bones = []
    for b in range(n):
        pb = ob.pose.bones["b%d" % b]
        bone = pb.bone
        bones.append({
            "rest": [list(r) for r in bone.matrix_local], "length": bone.length,
            "connected": bone.use_connect, "inherit_rotation": bone.use_inherit_rotation,
            "local_location": bone.use_local_location, "inherit_scale": bone.inherit_scale,
            "basis": list(pb.location) + list(pb.rotation_quaternion) + list(pb.scale),
            "matrix": [list(r) for r in pb.matrix], "tail": list(pb.tail)})
    result.append({"parents": parents, "bones": bones})
    bpy.ops.object.mode_set(mode='OBJECT')
json.dump(result, open(out, "w"))
'''


@pytest.fixture(scope="module")
def blender_armatures(tmp_path_factory):
    if BLENDER is None:
        pytest.skip("no blender executable on PATH: FK not compared with Blender itself")
    d = tmp_path_factory.mktemp("blender_fk")
    script, out = d / "dump.py", d / "armatures.json"
    script.write_text(DUMP)
    subprocess.run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1", "--python",
                    str(script), "--", "1234", "6", "14", str(out)],
                   check=True, capture_output=True, timeout=120, env=dict(os.environ))
    return json.loads(out.read_text())


def arrays(arm):
    B = arm["bones"]
    rest = np.array([b["rest"] for b in B])
    pose = np.array([b["basis"] for b in B])
    flags = ([b["connected"] for b in B], [b["inherit_rotation"] for b in B],
             [b["inherit_scale"] for b in B], [b["local_location"] for b in B])
    return rest, pose, flags, np.array([b["matrix"] for b in B]), np.array([b["tail"] for b in B])


def test_dump_covers_every_inherit_scale_mode_and_flag(blender_armatures):
    seen = set()
    for arm in blender_armatures:
        for b in arm["bones"]:
            seen.add(b["inherit_scale"])
            seen.add(("hinge", not b["inherit_rotation"]))
            seen.add(("connected", b["connected"]))
            seen.add(("local_location", b["local_location"]))
    assert set(O.INHERIT_NAMES) <= seen
    assert {("hinge", True), ("connected", True), ("local_location", False)} <= seen


def test_oracle_reproduces_blender_pose_matrices(blender_armatures):
    for arm in blender_armatures:
        rest, pose, flags, want, tails = arrays(arm)
        got = O.fk(arm["parents"], rest, pose, *flags)
        np.testing.assert_allclose(got, want, rtol=0, atol=BLENDER_ATOL)
        lengths = [b["length"] for b in arm["bones"]]
        np.testing.assert_allclose(O.tails(got, lengths), tails, rtol=0, atol=BLENDER_ATOL)


def test_skeleton_fk_reproduces_blender_pose_matrices_and_tails(blender_armatures):
    for arm in blender_armatures:
        rest, pose, flags, want, tails = arrays(arm)
        lengths = [b["length"] for b in arm["bones"]]
        sk = _marey.Skeleton(arm["parents"], rest.ravel(), lengths, connected=flags[0],
                             inherit_rotation=flags[1], inherit_scale=flags[2],
                             local_location=flags[3])
        n = len(lengths)
        got = np.asarray(sk.fk(pose.ravel())).reshape(n, 4, 4)
        np.testing.assert_allclose(got, want, rtol=0, atol=BLENDER_ATOL)
        np.testing.assert_allclose(np.asarray(sk.tails(pose.ravel())).reshape(n, 3), tails,
                                   rtol=0, atol=BLENDER_ATOL)
