# SPDX-License-Identifier: GPL-3.0-or-later
"""Scene builders and probes shared by marey's Blender tests (rig, bake, compare, CLI).

A helper module, not a test file (tests/blender/test_rig_builders.py tests the builders): the
test files import it as `rigs` (pytest puts this folder on sys.path: it has no __init__.py).
The builders make armatures through Blender's own edit-bone API, so every matrix the tests use
as an oracle is Blender's.
"""
import importlib
import math

import bpy
from mathutils import Matrix, Vector

INHERIT_SCALE_MODES = ('FULL', 'FIX_SHEAR', 'ALIGNED', 'AVERAGE', 'NONE', 'NONE_LEGACY')
ROTATION_MODES = ('QUATERNION', 'XYZ', 'XZY', 'YXZ', 'YZX', 'ZXY', 'ZYX', 'AXIS_ANGLE')


def marey_modules(marey):
    """The enabled add-on package with its submodules imported (most are imported lazily by the
    add-on itself), so tests can reach marey.rig, marey.sampling etc."""
    for name in marey._SUBMODULES:  # every module of the add-on (its reload list)
        importlib.import_module(marey.__name__ + "." + name)
    return marey


def new_armature(name="Rig", location=(0.0, 0.0, 0.0)):
    """An empty armature object linked to the scene, active and selected, in object mode."""
    arm = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, arm)
    bpy.context.scene.collection.objects.link(obj)
    obj.location = location
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    return obj


def edit_bones(obj, specs):
    """Add bones in edit mode. specs: dicts with name, head, tail, and optional roll, parent
    (name), connect, inherit_rotation, inherit_scale, local_location."""
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode='EDIT')
    ebs = obj.data.edit_bones
    for s in specs:
        eb = ebs.new(s["name"])
        eb.head = s["head"]
        eb.tail = s["tail"]
        eb.roll = s.get("roll", 0.0)
        if s.get("parent"):
            eb.parent = ebs[s["parent"]]
            eb.use_connect = s.get("connect", False)
        eb.use_inherit_rotation = s.get("inherit_rotation", True)
        eb.inherit_scale = s.get("inherit_scale", 'FULL')
        eb.use_local_location = s.get("local_location", True)
    bpy.ops.object.mode_set(mode='OBJECT')
    return obj


def one_bone_rig(name="Rig", bone="Bone", tail=(0.0, 0.0, 1.0), mode='OBJECT'):
    """An armature object `name` with one bone `bone` from the origin to `tail`, linked to the
    scene, active and selected, left in `mode` ('OBJECT' or 'POSE')."""
    obj = new_armature(name)
    edit_bones(obj, [{"name": bone, "head": (0.0, 0.0, 0.0), "tail": tail}])
    if mode != 'OBJECT':
        bpy.ops.object.mode_set(mode=mode)
    return obj


def chain_rig(n=3, length=1.0, name="Chain", direction=(0.0, 0.0, 1.0), bend=0.15,
              location=(0.0, 0.0, 0.0)):
    """A connected chain of n bones of `length` each, slightly bent (alternating in X) so that
    Blender's IK has a preferred bending direction."""
    obj = new_armature(name, location)
    d = Vector(direction).normalized()
    side = Vector((1.0, 0.0, 0.0)) if abs(d.x) < 0.9 else Vector((0.0, 1.0, 0.0))
    specs, head = [], Vector((0.0, 0.0, 0.0))
    for i in range(n):
        step = (d + side * (bend if i % 2 == 0 else -bend)).normalized() * length
        tail = head + step
        specs.append({"name": "b%02d" % i, "head": head.copy(), "tail": tail.copy(),
                      "parent": "b%02d" % (i - 1) if i else None, "connect": i > 0})
        head = tail
    return edit_bones(obj, specs)


def random_rig(rng, n, name="Random", p_connect=0.4):
    """A random tree of n bones: random heads, directions, lengths, rolls, parents, every
    inherit-scale mode and flag."""
    obj = new_armature(name)
    specs = []
    for i in range(n):
        parent = None
        if i and rng.random() < 0.85:
            parent = specs[rng.randrange(len(specs))] if rng.random() < 0.4 else specs[-1]
        connect = parent is not None and rng.random() < p_connect
        head = Vector(parent["tail"]) if connect else Vector([rng.uniform(-1, 1) for _ in range(3)])
        direction = Vector([rng.gauss(0, 1) for _ in range(3)]).normalized()
        tail = head + direction * rng.uniform(0.2, 1.0)
        specs.append({
            "name": "bone.%02d" % i, "head": head, "tail": tail, "roll": rng.uniform(-math.pi, math.pi),
            "parent": parent["name"] if parent else None, "connect": connect,
            "inherit_rotation": rng.random() < 0.75,
            "inherit_scale": rng.choice(INHERIT_SCALE_MODES),
            "local_location": rng.random() < 0.6,
        })
    return edit_bones(obj, specs)


def random_rotation_value(rng, mode):
    if mode == 'QUATERNION':
        # deliberately not normalized: Blender normalizes when it builds the matrix
        return [rng.gauss(0, 1) for _ in range(4)]
    if mode == 'AXIS_ANGLE':
        return [rng.uniform(-math.pi, math.pi)] + [rng.gauss(0, 1) for _ in range(3)]
    return [rng.uniform(-math.pi, math.pi) for _ in range(3)]


def set_rotation(pb, mode, value):
    pb.rotation_mode = mode
    if mode == 'QUATERNION':
        pb.rotation_quaternion = value
    elif mode == 'AXIS_ANGLE':
        pb.rotation_axis_angle = value
    else:
        pb.rotation_euler = value


def random_pose(rng, obj, scale_range=(0.7, 1.3), modes=ROTATION_MODES):
    """Every pose bone: a random rotation mode and value, a random location and a random
    non-uniform scale."""
    for pb in obj.pose.bones:
        mode = rng.choice(modes)
        set_rotation(pb, mode, random_rotation_value(rng, mode))
        pb.location = [rng.uniform(-0.5, 0.5) for _ in range(3)]
        pb.scale = [rng.uniform(*scale_range) for _ in range(3)]
    bpy.context.view_layer.update()


def add_empty(name, location=(0.0, 0.0, 0.0)):
    empty = bpy.data.objects.new(name, None)
    bpy.context.scene.collection.objects.link(empty)
    empty.location = location
    return empty


def add_ik(obj, bone, target, chain_count, subtarget="", **options):
    """An IK constraint on `bone` reaching `target` (with `options` set on the constraint)."""
    con = obj.pose.bones[bone].constraints.new('IK')
    con.target = target
    if subtarget:
        con.subtarget = subtarget
    con.chain_count = chain_count
    for key, value in options.items():
        setattr(con, key, value)
    return con


def key_location(obj, frames_and_locations):
    """Key an object's location at the given frames (Bezier, Blender's default)."""
    for frame, loc in frames_and_locations:
        obj.location = loc
        obj.keyframe_insert("location", frame=frame)


def armature_space(rig_obj, world_point):
    return rig_obj.matrix_world.inverted() @ Vector(world_point)


def scene_state(obj):
    """Everything an IK operator could change on a rig, as plain values."""
    scene = bpy.context.scene
    anim = obj.animation_data
    state = {
        "frame": scene.frame_current,
        "action": None if anim is None or anim.action is None else anim.action.name,
        "actions": sorted(a.name for a in bpy.data.actions),
        "props": sorted(obj.keys()) if obj.type == 'ARMATURE' else [],
    }
    if obj.type == 'ARMATURE':
        for pb in obj.pose.bones:
            state[pb.name] = (pb.rotation_mode, tuple(pb.rotation_quaternion), tuple(pb.rotation_euler),
                              tuple(pb.location), tuple(pb.scale),
                              tuple(c.mute for c in pb.constraints))
    return state


def plane_normal(obj, root, mid, tip):
    pbs = obj.pose.bones
    a, b, c = pbs[root].head, pbs[mid].head, pbs[tip].tail
    n = (b - a).cross(c - a)
    return n.normalized()


def angle_deg(u, v):
    return math.degrees(math.acos(max(-1.0, min(1.0, u.dot(v)))))


def arm_scene():
    """A 2-bone arm along +Y from the origin, bent slightly, IK to a moving target with a pole
    target above it that moves too (the pole picks the plane)."""
    obj = new_armature("Arm")
    edit_bones(obj, [
        {"name": "upper", "head": (0, 0, 0), "tail": (0, 1.0, 0.05), "roll": 0.3},
        {"name": "lower", "head": (0, 1.0, 0.05), "tail": (0, 2.0, 0.0), "roll": -0.2,
         "parent": "upper", "connect": True},
    ])
    target = add_empty("Target")
    pole = add_empty("Pole")
    key_location(target, [(1, (0.3, 1.4, 0.2)), (6, (-0.4, 1.2, 0.6)), (12, (0.5, 1.6, -0.3))])
    key_location(pole, [(1, (0.0, 1.0, 2.0)), (6, (1.5, 1.0, 1.0)), (12, (-1.0, 0.8, 1.5))])
    con = add_ik(obj, "lower", target, 2, pole_target=pole, pole_angle=0.0)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 12
    bpy.context.view_layer.objects.active = obj
    return obj, target, pole, con
