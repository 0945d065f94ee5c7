# SPDX-License-Identifier: GPL-3.0-or-later
"""Regenerate tests/c/skeleton_blender_cases.h: Blender's own pose evaluation as the FK oracle.

    blender -b --factory-startup --python tests/tools/gen_skeleton_blender_cases.py -- [--check] [OUT]

Builds 40 random armatures (random.seed(2026), the recipe of the header's comment), evaluates them
in Blender and writes the header to OUT (default: tests/c/skeleton_blender_cases.h). With --check
it writes nothing and reports whether the file it would write equals the committed one (exit
status 1 if not).

Status: the committed header was made by an earlier, uncommitted script whose exact sequence of
random draws is not recorded. This one follows the header's recipe; its first rig's edit bones
match the committed rows (the draws: bone count, head, direction uniform in the cube, length, roll,
parent / connect, inherit rotation, inherit scale, local location; tails in mathutils' float32
arithmetic), the first pose bone too (mode, three Euler angles, location, scale), and from the
second bone's pose on the draws diverge, so --check reports a difference. Either file is a valid
oracle (Blender's own evaluation of random rigs); regenerating replaces the committed cases.
"""
import math
import os
import random
import sys

import bpy
from mathutils import Quaternion, Vector

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_OUT = os.path.join(os.path.dirname(HERE), "c", "skeleton_blender_cases.h")
N_RIGS = 40
SEED = 2026
INHERIT_SCALE = ("FULL", "FIX_SHEAR", "ALIGNED", "AVERAGE", "NONE", "NONE_LEGACY")
ROT_MODES = ("QUATERNION", "XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX", "AXIS_ANGLE")


def unit_vector():
    """A random direction: uniform in the cube, normalized."""
    d = [random.uniform(-1, 1) for _ in range(3)]
    n = math.sqrt(sum(x * x for x in d))
    return [x / n for x in d]


def build_rig():
    """One random armature (edit bones, then a random pose); returns its object."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    arm = bpy.data.armatures.new("rig")
    obj = bpy.data.objects.new("rig", arm)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    n = random.randint(2, 8)
    bones = []
    for i in range(n):
        eb = arm.edit_bones.new("b%d" % i)
        head = [random.uniform(-2, 2) for _ in range(3)]
        d = unit_vector()
        length = random.uniform(0.2, 2)
        eb.head = head
        eb.tail = eb.head + Vector(d) * length  # mathutils (float32) arithmetic
        eb.roll = random.uniform(-math.pi, math.pi)
        if i > 0 and random.random() < 0.9:
            eb.parent = bones[random.randrange(i)]
            eb.use_connect = random.random() < 0.3
        eb.use_inherit_rotation = random.random() < 0.7
        eb.inherit_scale = random.choice(INHERIT_SCALE)
        eb.use_local_location = random.random() < 0.7
        bones.append(eb)
    bpy.ops.object.mode_set(mode="POSE")
    for pb in obj.pose.bones:
        pb.rotation_mode = random.choice(ROT_MODES)
        if pb.rotation_mode == "QUATERNION":
            pb.rotation_quaternion = Quaternion([random.uniform(-1, 1) for _ in range(4)]).normalized()
        elif pb.rotation_mode == "AXIS_ANGLE":
            pb.rotation_axis_angle = [random.uniform(-math.pi, math.pi)] + unit_vector()
        else:
            pb.rotation_euler = [random.uniform(-math.pi, math.pi) for _ in range(3)]
        pb.location = [random.uniform(-1, 1) for _ in range(3)]
        if random.random() < 0.3:
            pb.scale = [random.uniform(0.4, 1.8)] * 3
        else:
            pb.scale = [random.uniform(0.4, 1.8) for _ in range(3)]
        if random.random() < 0.1:
            s = list(pb.scale)
            s[random.randrange(3)] *= -1
            pb.scale = s
    bpy.context.view_layer.update()
    return obj


def basis_quat(pb):
    """The bone's rotation as a quaternion, as the header stores it."""
    if pb.rotation_mode == "QUATERNION":
        return pb.rotation_quaternion
    if pb.rotation_mode == "AXIS_ANGLE":
        a = pb.rotation_axis_angle
        return Quaternion((a[1], a[2], a[3]), a[0])
    return pb.rotation_euler.to_quaternion()


def rows_of(obj):
    pbs = list(obj.pose.bones)
    index = {pb.name: i for i, pb in enumerate(pbs)}
    for pb in pbs:
        b = pb.bone
        flags = (1 if b.use_connect else 0) | (0 if b.use_inherit_rotation else 2) | \
            (0 if b.use_local_location else 4)
        row = [index[b.parent.name] if b.parent else -1, flags,
               INHERIT_SCALE.index(b.inherit_scale), b.length]
        row += [b.matrix_local[r][c] for r in range(4) for c in range(4)]
        row += list(pb.location) + list(basis_quat(pb)) + list(pb.scale)
        row += [pb.matrix[r][c] for r in range(4) for c in range(4)]
        yield row


def header_text(counts, rows, preamble):
    out = [preamble]
    out.append("static const int BLENDER_RIG_BONES[%d] = {%s};" % (len(counts), ", ".join(map(str, counts))))
    out.append("static const double BLENDER_RIG_ROWS[%d][46] = {" % len(rows))
    for r in rows:
        out.append("    {%s}," % ", ".join("%.9g" % v for v in r))
    out.append("};")
    out.append("")
    out.append("#endif /* MAREY_TESTS_SKELETON_BLENDER_CASES_H */")
    return "\n".join(out) + "\n"


def main(argv):
    check = "--check" in argv
    paths = [a for a in argv if not a.startswith("--")]
    out_path = paths[0] if paths else DEFAULT_OUT
    with open(DEFAULT_OUT) as f:
        committed = f.read()
    # The comment block and include guard are kept from the committed header (they document
    # the recipe above and the Blender version it was made with).
    preamble = committed[:committed.index("static const int BLENDER_RIG_BONES")].rstrip("\n")
    random.seed(SEED)
    counts, rows = [], []
    for _ in range(N_RIGS):
        obj = build_rig()
        r = list(rows_of(obj))
        counts.append(len(r))
        rows += r
    text = header_text(counts, rows, preamble)
    if check:
        same = text == committed
        if not same:
            a, b = committed.splitlines(), text.splitlines()
            diff = [i for i in range(min(len(a), len(b))) if a[i] != b[i]]
            print("gen_skeleton_blender_cases: %d of %d lines differ (first: line %s)"
                  % (len(diff) + abs(len(a) - len(b)), len(a), diff[0] + 1 if diff else "-"))
        else:
            print("gen_skeleton_blender_cases: reproduces %s exactly (%s)" % (DEFAULT_OUT, bpy.app.version_string))
        return 0 if same else 1
    with open(out_path, "w") as f:
        f.write(text)
    print("gen_skeleton_blender_cases: wrote %s (%d rigs, %d bones)" % (out_path, len(counts), len(rows)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []))
