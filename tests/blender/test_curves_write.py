# SPDX-License-Identifier: GPL-3.0-or-later
"""addon/fcurves.py and bone_rotation.py inside Blender: bulk writes own exactly their channels
and range ("nothing lost"), in every Blender (curves reached through anim.py only).

Oracles: Blender itself (its stored keys, its own evaluation of the pose after frame_set) and
mathutils; never the add-on's own reading of what it wrote.
"""
import math
from array import array

import bpy
import pytest
from mathutils import Euler, Quaternion
from fcurve_snapshot import snapshot
from quat_oracle import qangle
from rigs import marey_modules

# A rotation stored by Blender passes through float32 (keys) and float32 pose math (Euler ->
# matrix -> quaternion in mathutils): about 6 roundings of ~6e-8 each on unit quantities, and the
# angle of a rotation error d is ~2|d|. 2e-6 rad is ~16 float32 ulps: clear of that, far below any
# real mistake (a wrong sign, order or frame is >1e-3).
F32_ANGLE = 2e-6


def f32_angle(stored):
    """F32_ANGLE plus the float32 rounding of stored angle-valued channels: rounding an angle a
    moves the rotation by at most |a| 2^-24 about one axis; summed over the channels, with 2x
    margin. (Compatible Euler and axis-angle curves are not wrapped, so |a| can exceed 2pi.)"""
    return F32_ANGLE + sum(abs(a) for a in stored) * 2.0 ** -23


@pytest.fixture
def m(marey_addon):
    return marey_modules(marey_addon)


def new_animated_object(name="E"):
    """An empty object, linked to the scene: a data-block to hold curves of any path (the tests of
    replace_keys write paths that mean nothing to Blender)."""
    obj = bpy.data.objects.new(name, None)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def make_rig(names=("A", "B")):
    """An armature with a chain of bones, in pose mode-independent object data."""
    arm = bpy.data.armatures.new("Rig")
    obj = bpy.data.objects.new("Rig", arm)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    parent = None
    for i, n in enumerate(names):
        eb = arm.edit_bones.new(n)
        eb.head = (0.0, 0.0, float(i))
        eb.tail = (0.0, 0.0, float(i + 1))
        eb.roll = 0.3 * i
        eb.parent = parent
        parent = eb
    bpy.ops.object.mode_set(mode="OBJECT")
    return obj


def random_quats(rng, n):
    out = array("d")
    for _ in range(n):
        q = Quaternion([rng.gauss(0, 1) for _ in range(4)]).normalized()
        out.extend(q)
    return out


def smooth_quats(n, speed=0.07, axis=(0.3, 1.0, -0.2)):
    out = array("d")
    for k in range(n):
        out.extend(Quaternion(axis, speed * k) @ Quaternion((1, 0, 0), 0.4))
    return out


def user_animation(obj, anim):
    """Keys a user might have: bezier location with custom handles and easing, scale, a custom
    property, another bone's Euler rotation, and quaternion keys on A with mixed interpolation,
    handle types and a modifier. Returns the action."""
    a, b = obj.pose.bones["A"], obj.pose.bones["B"]
    obj["weight"] = 0.0
    for f in range(0, 101, 10):
        a.location = (0.01 * f, math.sin(f), 0.0)
        a.keyframe_insert("location", frame=f)
        a.scale = (1.0 + 0.001 * f, 1.0, 1.0)
        a.keyframe_insert("scale", frame=f)
        obj["weight"] = f * 0.5
        obj.keyframe_insert('["weight"]', frame=f)
        b.rotation_mode = "ZXY"
        b.rotation_euler = (0.01 * f, -0.02 * f, 0.03 * f)
        b.keyframe_insert("rotation_euler", frame=f)
        a.rotation_quaternion = Quaternion((1.0, 0.2, 0.0), 0.02 * f)
        a.keyframe_insert("rotation_quaternion", frame=f)
    for fc in anim.fcurves(obj):
        for i, kp in enumerate(fc.keyframe_points):
            kp.interpolation = ("BEZIER", "LINEAR", "CONSTANT", "ELASTIC")[i % 4]
            kp.easing = ("AUTO", "EASE_IN", "EASE_OUT", "EASE_IN_OUT")[i % 4]
            if i % 3 == 1:
                kp.handle_left_type = "FREE"
                kp.handle_right_type = "FREE"
                kp.handle_left = (kp.co[0] - 2.0, kp.co[1] + 0.5)
                kp.handle_right = (kp.co[0] + 3.0, kp.co[1] - 0.25)
            elif i % 3 == 2:
                kp.handle_left_type = "VECTOR"
                kp.handle_right_type = "VECTOR"
    rot_w = anim.channels(obj).find('pose.bones["A"].rotation_quaternion', 0)
    mod = rot_w.modifiers.new("NOISE")
    mod.strength = 0.0  # present (must survive) but neutral for the evaluation checks
    for fc in anim.fcurves(obj):
        fc.update()
    return anim.action_of(obj)


def inside(key, lo, hi, eps):
    return lo - eps <= key["co"][0] <= hi + eps


def test_write_replaces_only_its_channels_and_range(clean_scene, m):
    obj = make_rig()
    user_animation(obj, m.anim)
    before = snapshot(m.anim.fcurves(obj))
    frames = array("d", range(20, 61))
    quats = smooth_quats(len(frames))
    info = m.bone_rotation.write_bone_rotation(obj, "A", frames, quats)
    assert info["keys"] == 41 and not info["switched_mode"]
    after = snapshot(m.anim.fcurves(obj))
    assert set(after) == set(before)
    path = 'pose.bones["A"].rotation_quaternion'
    for key, entry in before.items():
        if key[0] != path:
            assert after[key] == entry, key
            continue
        old_out = [k for k in entry["keys"] if not inside(k, 20, 60, m.fcurves.FRAME_EPS)]
        new_out = [k for k in after[key]["keys"] if not inside(k, 20, 60, m.fcurves.FRAME_EPS)]
        assert new_out == old_out, key  # co, handles, types, interpolation, easing: all kept
        assert after[key]["modifiers"] == entry["modifiers"]
        new_in = [k for k in after[key]["keys"] if inside(k, 20, 60, m.fcurves.FRAME_EPS)]
        assert [k["co"][0] for k in new_in] == list(frames)
        want = array("f", quats[key[1]::4])  # float32, as Blender stores it
        assert [k["co"][1] for k in new_in] == list(want)
        assert {k["interpolation"] for k in new_in} == {"LINEAR"}
        # the user's keys inside the range were replaced wholly: nothing of theirs carries over
        assert {(k["handle_left_type"], k["handle_right_type"], k["easing"], k["type"]) for k in new_in} \
            == {("AUTO_CLAMPED", "AUTO_CLAMPED", "AUTO", "KEYFRAME")}
        assert after[key]["group"] == entry["group"]  # an existing curve stays where the user put it


def test_rebaking_a_range_replaces_exactly_the_keys_of_that_range(clean_scene, m):
    obj = make_rig()
    user_animation(obj, m.anim)
    m.bone_rotation.write_bone_rotation(obj, "A", array("d", range(20, 61)), smooth_quats(41))
    second = array("d", range(30, 51, 5))
    m.bone_rotation.write_bone_rotation(obj, "A", second, smooth_quats(5, speed=0.3))
    fc = m.anim.channels(obj).find('pose.bones["A"].rotation_quaternion', 1)
    frames = [k.co[0] for k in fc.keyframe_points]
    expect = ([0.0, 10.0] + list(range(20, 30)) + list(second) + list(range(51, 61))
              + [70.0, 80.0, 90.0, 100.0])
    assert frames == [float(f) for f in expect]


def test_explicit_range_deletes_keys_without_new_frame(clean_scene, m):
    obj = make_rig()
    user_animation(obj, m.anim)
    m.bone_rotation.write_bone_rotation(obj, "A", array("d", [35.0]), smooth_quats(1), frame_range=(25, 65))
    fc = m.anim.channels(obj).find('pose.bones["A"].rotation_quaternion', 0)
    assert [k.co[0] for k in fc.keyframe_points] == [0.0, 10.0, 20.0, 35.0, 70.0, 80.0, 90.0, 100.0]


def test_quaternion_curves_are_sign_continuous_with_the_key_before_the_range(clean_scene, m):
    obj = make_rig()
    user_animation(obj, m.anim)
    pb = obj.pose.bones["A"]
    # The bone's last key before frame 20 is at frame 10; give the new block the opposite sign
    # of the nearby rotation and flip every other element inside it.
    bpy.context.scene.frame_set(10)
    q10 = Quaternion(pb.rotation_quaternion)
    quats = array("d")
    for k in range(11):
        q = Quaternion((0.0, 0.0, 1.0), 0.05 * k) @ q10
        quats.extend(-q if k % 2 == 0 else q)
    m.bone_rotation.write_bone_rotation(obj, "A", array("d", range(20, 31)), quats)
    fcs = [m.anim.channels(obj).find('pose.bones["A"].rotation_quaternion', i) for i in range(4)]
    keys = [[fc.keyframe_points[j].co[1] for fc in fcs] for j in range(len(fcs[0].keyframe_points))]
    frames = [k.co[0] for k in fcs[0].keyframe_points]
    start = frames.index(10.0)
    for j in range(start, len(keys) - 1):
        if frames[j + 1] > 30.0:
            break
        dot = sum(x * y for x, y in zip(keys[j], keys[j + 1]))
        assert dot > 0.0, (frames[j], frames[j + 1], dot)
    # and each written key is still the asked rotation (sign aside)
    for j, f in enumerate(frames):
        if 20.0 <= f <= 30.0:
            k = int(f) - 20
            assert qangle(keys[j], quats[4 * k:4 * k + 4]) < F32_ANGLE


def test_switching_to_quaternion_keeps_the_old_euler_curves(clean_scene, m):
    obj = make_rig()
    user_animation(obj, m.anim)
    before = snapshot(m.anim.fcurves(obj))
    info = m.bone_rotation.write_bone_rotation(obj, "B", array("d", range(0, 11)), smooth_quats(11))
    assert info["switched_mode"] and obj.pose.bones["B"].rotation_mode == "QUATERNION"
    after = snapshot(m.anim.fcurves(obj))
    for key, entry in before.items():
        assert after[key] == entry, key  # the ZXY curves included
    for i in range(4):
        assert after[('pose.bones["B"].rotation_quaternion', i)]["group"] == "B"  # new curves: grouped
    # Blender's own evaluation now follows the new curves.
    pb = obj.pose.bones["B"]
    q = smooth_quats(11)
    for f in range(0, 11):
        bpy.context.scene.frame_set(f)
        assert qangle(pb.matrix_basis.to_quaternion(), q[4 * f:4 * f + 4]) < F32_ANGLE


@pytest.mark.parametrize("order", ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"])
def test_euler_mode_is_compatible_and_evaluates_to_the_quaternions(clean_scene, m, order):
    obj = make_rig()
    # About X through 180 degrees and on: plain to_euler would jump by 2pi; and a pass through
    # the order's gimbal lock (middle axis at 90 degrees).
    mid = order[1]
    axis = {"X": (1, 0, 0), "Y": (0, 1, 0), "Z": (0, 0, 1)}[mid]
    quats = array("d")
    n = 120
    for k in range(n):
        quats.extend(Quaternion(axis, 0.03 * k) @ Quaternion((0.2, 0.5, 0.7), 0.04 * k))
    frames = array("d", range(n))
    m.bone_rotation.write_bone_rotation(obj, "A", frames, quats, mode=order)
    pb = obj.pose.bones["A"]
    assert pb.rotation_mode == order
    fcs = [m.anim.channels(obj).find('pose.bones["A"].rotation_euler', i)
           for i in range(3)]
    vals = [[fc.keyframe_points[j].co[1] for fc in fcs] for j in range(n)]
    true_step = max(qangle(quats[4 * k:4 * k + 4], quats[4 * k + 4:4 * k + 8]) for k in range(n - 1))
    for j in range(n - 1):
        # No 2pi jumps, no gimbal flips: angles change by little more than the rotation does
        # (near gimbal lock the outer angles may move faster, never by ~pi).
        assert max(abs(a - b) for a, b in zip(vals[j], vals[j + 1])) < 1.0, j
    for f in range(n):
        bpy.context.scene.frame_set(f)
        got = pb.matrix_basis.to_quaternion()
        assert qangle(got, quats[4 * f:4 * f + 4]) < f32_angle(vals[f]), f
        # mathutils as a second oracle of the stored triple's meaning
        assert qangle(Euler(vals[f], order).to_quaternion(), quats[4 * f:4 * f + 4]) < f32_angle(vals[f])
    assert true_step < 0.1


def test_axis_angle_mode_is_continuous(clean_scene, m):
    obj = make_rig()
    quats = smooth_quats(100, speed=0.1)  # passes through 180 degrees
    m.bone_rotation.write_bone_rotation(obj, "A", array("d", range(100)), quats, mode="AXIS_ANGLE")
    pb = obj.pose.bones["A"]
    fcs = [m.anim.channels(obj).find('pose.bones["A"].rotation_axis_angle', i)
           for i in range(4)]
    vals = [[fc.keyframe_points[j].co[1] for fc in fcs] for j in range(100)]
    # The rotation turns 0.1 rad per frame; a flip of the representation ((theta, n) to
    # (2pi - theta, -n) or (-theta, -n)) would move some channel by ~2.
    for j in range(99):
        assert max(abs(a - b) for a, b in zip(vals[j], vals[j + 1])) < 1.0, j
    assert max(v[0] for v in vals) > math.pi  # the angle went through 180 degrees unwrapped
    for f in range(0, 100, 7):
        bpy.context.scene.frame_set(f)
        assert qangle(pb.matrix_basis.to_quaternion(), quats[4 * f:4 * f + 4]) < f32_angle(vals[f][:1])


@pytest.mark.parametrize("mode", ["QUATERNION", "XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX", "AXIS_ANGLE"])
def test_read_bone_rotation_matches_blender_evaluation(clean_scene, m, rng, mode):
    obj = make_rig()
    pb = obj.pose.bones["A"]
    pb.rotation_mode = mode
    for f in range(0, 50, 7):
        if mode == "QUATERNION":
            pb.rotation_quaternion = [rng.uniform(-1, 1) for _ in range(4)]  # not unit: Blender normalizes
            pb.keyframe_insert("rotation_quaternion", frame=f)
        elif mode == "AXIS_ANGLE":
            pb.rotation_axis_angle = [rng.uniform(-4, 4)] + [rng.uniform(-1, 1) for _ in range(3)]
            pb.keyframe_insert("rotation_axis_angle", frame=f)
        else:
            pb.rotation_euler = [rng.uniform(-4, 4) for _ in range(3)]
            pb.keyframe_insert("rotation_euler", frame=f)
    # Times in 1/8 frames: exact in float32, so Blender's frame_set (frame + subframe) and
    # fcurve.evaluate see the very same time (else float32 time rounding moves fast curves).
    frames = [rng.randrange(-5 * 8, 55 * 8) / 8.0 for _ in range(60)]
    got = m.bone_rotation.read_bone_rotation(obj, "A", frames)
    assert len(got) == 4 * len(frames)
    for k, f in enumerate(frames):
        bpy.context.scene.frame_set(int(math.floor(f)), subframe=f - math.floor(f))
        want = pb.matrix_basis.to_quaternion()
        assert qangle(got[4 * k:4 * k + 4], want) < f32_angle((4.0, 4.0, 4.0)), (mode, f)  # |keys| <= 4
    for k in range(len(frames) - 1):  # sign-continuous in the order asked
        assert sum(got[4 * k + i] * got[4 * k + 4 + i] for i in range(4)) >= 0.0


def test_missing_channels_read_as_the_current_value(clean_scene, m):
    obj = make_rig()
    pb = obj.pose.bones["A"]
    pb.rotation_mode = "XYZ"
    pb.rotation_euler = (0.1, 0.2, 0.3)
    pb.keyframe_insert("rotation_euler", index=1, frame=1)
    pb.rotation_euler = (0.4, 0.9, 0.6)  # X and Z have no curve: these values are read
    got = m.bone_rotation.read_bone_rotation(obj, "A", [1.0])
    assert qangle(got, Euler((0.4, 0.2, 0.6), "XYZ").to_quaternion()) < F32_ANGLE


def test_replace_keys_restores_neighbour_handles_and_keeps_modifiers(clean_scene, m):
    obj = new_animated_object()
    fc = m.fcurves.channel_fcurves(obj, "foo", 1)[0]
    for f, v in ((0, 0.0), (10, 1.0), (20, -1.0), (30, 2.0)):
        fc.keyframe_points.insert(f, v)  # auto-clamped handles
    fc.modifiers.new("CYCLES")
    fc.update()
    before = snapshot(m.anim.fcurves(obj))
    m.fcurves.replace_keys([fc], [14.0, 15.0, 16.0], [5.0, 6.0, 7.0], 1)
    after = snapshot(m.anim.fcurves(obj))[("foo", 0)]
    keep = [k for k in before[("foo", 0)]["keys"] if k["co"][0] in (0.0, 10.0, 20.0, 30.0)]
    assert [k for k in after["keys"] if k["co"][0] in (0.0, 10.0, 20.0, 30.0)] == keep
    assert [k["co"][0] for k in after["keys"]] == [0.0, 10.0, 14.0, 15.0, 16.0, 20.0, 30.0]
    assert after["modifiers"] == before[("foo", 0)]["modifiers"]


def test_channel_fcurves_creates_grouped_curves_only_when_asked(clean_scene, m):
    obj = new_animated_object()
    assert m.fcurves.channel_fcurves(obj, "location", 3, create=False) == [None, None, None]
    assert obj.animation_data is None  # reading creates nothing
    fcs = m.fcurves.channel_fcurves(obj, 'pose.bones["x"].location', 3, group="x")
    assert [fc.array_index for fc in fcs] == [0, 1, 2]
    assert all(fc.group.name == "x" for fc in fcs)
    again = m.fcurves.channel_fcurves(obj, 'pose.bones["x"].location', 3, group="x")
    assert [a == b for a, b in zip(fcs, again)] == [True, True, True] and len(m.anim.fcurves(obj)) == 3


def test_bone_path_escapes_the_name(m):
    path = m.fcurves.bone_path('a "quoted" \\ bone', "rotation_quaternion")
    assert path == 'pose.bones["a \\"quoted\\" \\\\ bone"].rotation_quaternion'

def test_bone_path_resolves_in_blender(clean_scene, m):
    path = m.fcurves.bone_path('a "quoted" \\ bone', "rotation_quaternion")
    obj = make_rig(('a "quoted" \\ bone',))
    assert obj.path_resolve(path)[0] == obj.pose.bones[0].rotation_quaternion[0]


def test_rotation_prop_and_ensure_channels(clean_scene, m):
    assert m.bone_rotation.rotation_prop("QUATERNION") == ("rotation_quaternion", 4)
    assert m.bone_rotation.rotation_prop("ZXY") == ("rotation_euler", 3)
    assert m.bone_rotation.rotation_prop("AXIS_ANGLE") == ("rotation_axis_angle", 4)
    obj = make_rig()
    ch = m.anim.ensure_channels(obj)
    assert ch.action.name == "RigAction" and m.anim.action_of(obj) == ch.action
    assert m.anim.ensure_channels(obj).action == ch.action


def test_bad_input_raises_with_the_function_name(clean_scene, m):
    obj = make_rig()
    fr = array("d", range(3))
    q = smooth_quats(3)
    cases = [
        (lambda: m.bone_rotation.write_bone_rotation(obj, "nope", fr, q), "write_bone_rotation(): "),
        (lambda: m.bone_rotation.write_bone_rotation(obj, "A", fr, q[:-1]), "write_bone_rotation(): "),
        (lambda: m.bone_rotation.write_bone_rotation(obj, "A", fr, array("d", [float("nan")] * 12)), "write_bone_rotation(): "),
        (lambda: m.bone_rotation.write_bone_rotation(obj, "A", fr, array("d", [0.0] * 12)), "write_bone_rotation(): "),
        (lambda: m.bone_rotation.write_bone_rotation(obj, "A", [0.0, 0.0, 1.0], q), "write_bone_rotation(): "),
        (lambda: m.bone_rotation.write_bone_rotation(obj, "A", [2.0, 1.0, 0.0], q), "write_bone_rotation(): "),
        (lambda: m.bone_rotation.write_bone_rotation(obj, "A", fr, q, frame_range=(1, 2)), "write_bone_rotation(): "),
        (lambda: m.bone_rotation.write_bone_rotation(obj, "A", fr, q, frame_range=(2, 1)), "write_bone_rotation(): "),
        (lambda: m.bone_rotation.write_bone_rotation(obj, "A", fr, q, mode="QUAT"), "write_bone_rotation(): "),
        (lambda: m.bone_rotation.write_bone_rotation(None, "A", fr, q), "write_bone_rotation(): "),
        (lambda: m.bone_rotation.read_bone_rotation(obj, "A", [float("inf")]), "read_bone_rotation(): "),
        (lambda: m.bone_rotation.rotation_prop("ZYZ"), "rotation_prop(): "),
        (lambda: m.fcurves.replace_keys([], [1.0], [1.0], 1), "replace_keys(): "),
        (lambda: m.fcurves.channel_fcurves(None, "x", 1), "channel_fcurves(): "),
        (lambda: m.fcurves.bone_path("", "x"), "bone_path(): "),
    ]
    for call, prefix in cases:
        with pytest.raises((ValueError, TypeError)) as exc:
            call()
        assert str(exc.value).startswith(prefix), str(exc.value)
    # and none of them left anything behind
    assert len(m.anim.fcurves(obj)) == 0


def test_replace_keys_bad_interpolation_and_shapes(clean_scene, m):
    obj = new_animated_object()
    fcs = m.fcurves.channel_fcurves(obj, "location", 3)
    with pytest.raises(ValueError, match=r"^replace_keys\(\): unknown interpolation"):
        m.fcurves.replace_keys(fcs, [1.0], [1.0, 2.0, 3.0], 3, interpolation="SMOOTH")
    with pytest.raises(ValueError, match=r"^replace_keys\(\): values has 2 entries"):
        m.fcurves.replace_keys(fcs, [1.0], [1.0, 2.0], 3)
    with pytest.raises(ValueError, match=r"^replace_keys\(\): need 3 F-curves"):
        m.fcurves.replace_keys(fcs[:2], [1.0], [1.0, 2.0, 3.0], 3)
    assert all(len(fc.keyframe_points) == 0 for fc in fcs)


def test_bulk_write_and_replace_of_10000_keys(clean_scene, m):
    """Functional only: the speed of these writes is measured by tests/bench/bench_curves.py."""
    obj = new_animated_object()
    fcs = m.fcurves.channel_fcurves(obj, "location", 3)
    n = 10000
    frames = array("d", range(n))
    vals = array("d", (math.sin(0.001 * i) for i in range(3 * n)))
    m.fcurves.replace_keys(fcs, frames, vals, 3)
    first = snapshot(m.anim.fcurves(obj))
    new = array("d", (math.cos(0.002 * i) + 2.0 for i in range(3 * 6000)))  # differs everywhere
    m.fcurves.replace_keys(fcs, frames[2000:8000], new, 3)  # 6000 of 10000 replaced
    after = snapshot(m.anim.fcurves(obj))
    for i, fc in enumerate(fcs):
        got = array("f", bytes(8 * n))
        fc.keyframe_points.foreach_get("co", got)
        assert list(got[0::2]) == list(array("f", frames))
        want = array("f", vals[i::3])
        want[2000:8000] = array("f", new[i::3])
        assert list(got[1::2]) == list(want)
        keys, old = after[("location", i)]["keys"], first[("location", i)]["keys"]
        assert keys[:2000] == old[:2000] and keys[8000:] == old[8000:]  # handles included


def blender_inserted_key(anim, value=0.5):
    """A key as Blender's own keyframe_points.insert makes it (the factory preferences' handle
    type and easing, its back / elastic defaults), as a snapshot dict."""
    obj = new_animated_object("Oracle")
    fc = anim.ensure_channels(obj).ensure("oracle", 0)
    fc.keyframe_points.insert(3.0, value)
    key = {a: curves_snapshot_key(k, a) for k in fc.keyframe_points for a in KEY_ATTRS}
    act = anim.action_of(obj)
    bpy.data.objects.remove(obj)
    bpy.data.actions.remove(act)
    return key


KEY_ATTRS = ("handle_left_type", "handle_right_type", "easing", "back", "amplitude", "period", "type",
             "select_control_point", "select_left_handle", "select_right_handle")


def curves_snapshot_key(k, a):
    v = getattr(k, a)
    return tuple(v) if not isinstance(v, (str, int, float, bool)) else v


@pytest.mark.parametrize("existing", ["empty", "kept keys", "same range"])
def test_new_keys_are_what_blender_inserts(clean_scene, m, existing):
    oracle = blender_inserted_key(m.anim)
    obj = new_animated_object()
    fc = m.fcurves.channel_fcurves(obj, "x", 1)[0]
    if existing == "kept keys":
        m.fcurves.replace_keys([fc], [0.0, 50.0, 100.0], [1.0, 2.0, 3.0], 1)
        for k in fc.keyframe_points:  # user edits on the keys that will be replaced / kept
            k.handle_left_type = k.handle_right_type = "VECTOR"
            k.easing, k.back, k.type = "EASE_IN", 3.0, "BREAKDOWN"
            k.select_control_point = False
    elif existing == "same range":
        m.fcurves.replace_keys([fc], [10.0, 11.0, 12.0], [1.0, 2.0, 3.0], 1)
        for k in fc.keyframe_points:
            k.handle_left_type = k.handle_right_type = "FREE"
            k.period, k.type = 9.0, "JITTER"
    m.fcurves.replace_keys([fc], [10.0, 11.0, 12.0], [4.0, 5.0, 6.0], 1)
    new = [k for k in fc.keyframe_points if 10.0 <= k.co[0] <= 12.0]
    assert [tuple(k.co) for k in new] == [(10.0, 4.0), (11.0, 5.0), (12.0, 6.0)]
    for k in new:
        assert {a: curves_snapshot_key(k, a) for a in KEY_ATTRS} == oracle
        assert k.interpolation == "LINEAR"


def random_curve(rng, fc, n, unsorted=False):
    """n keys at distinct random whole frames in [0, 4n), random values and every user-settable
    attribute random; sorted by Blender (update()) unless `unsorted` (then written through RNA
    in shuffled order, as a script without update() leaves a curve)."""
    frames = sorted(rng.sample(range(4 * n), n))
    if unsorted:
        rng.shuffle(frames)
    kp = fc.keyframe_points
    kp.add(n)
    types = ("FREE", "ALIGNED", "VECTOR", "AUTO", "AUTO_CLAMPED")
    for k, f in zip(kp, frames):
        k.co = (f, rng.uniform(-2, 2))
        k.handle_left = (f - rng.uniform(0.1, 2), rng.uniform(-3, 3))
        k.handle_right = (f + rng.uniform(0.1, 2), rng.uniform(-3, 3))
        k.handle_left_type, k.handle_right_type = rng.choice(types), rng.choice(types)
        k.interpolation = rng.choice(("BEZIER", "LINEAR", "CONSTANT", "BACK", "ELASTIC"))
        k.easing = rng.choice(("AUTO", "EASE_IN", "EASE_OUT", "EASE_IN_OUT"))
        k.back, k.amplitude, k.period = rng.uniform(0, 3), rng.uniform(0, 3), rng.uniform(0, 9)
        k.type = rng.choice(("KEYFRAME", "BREAKDOWN", "JITTER", "EXTREME"))
        k.select_control_point = rng.random() < 0.5
        k.select_left_handle = rng.random() < 0.5
        k.select_right_handle = rng.random() < 0.5
    if not unsorted:
        fc.update()
    return frames


# (curve keys, where the range lies, new keys): the shapes that make _replace_one choose each
# of its layouts (rebuild, in place with surplus removed, in place appended at the end) and the
# unsorted-curve path.
LAYOUTS = {
    "small range in a long curve, fewer new keys": (200, (0.45, 0.55), 0.5),
    "small range in a long curve, more new keys": (200, (0.45, 0.55), 3.0),
    "range past the end": (200, (0.9, 1.3), 2.0),
    "range before the start": (200, (-0.3, 0.05), 2.0),
    "range over everything": (60, (-0.1, 1.1), 1.0),
    "large range, few kept": (60, (0.05, 0.95), 0.7),
    "no new keys": (60, (0.3, 0.6), 0.0),
    "unsorted curve": (80, (0.3, 0.6), 1.5),
}


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
def test_replace_keys_keeps_every_key_outside_the_range_whatever_the_layout(clean_scene, m, rng, layout):
    n, (u0, u1), density = LAYOUTS[layout]
    obj = new_animated_object()
    fc = m.fcurves.channel_fcurves(obj, "x", 1)[0]
    fc.modifiers.new("NOISE").strength = 0.0
    old_frames = random_curve(rng, fc, n, unsorted=layout == "unsorted curve")
    before = snapshot(m.anim.fcurves(obj))[("x", 0)]
    span = 4 * n
    lo, hi = round(u0 * span), round(u1 * span)
    count = int(density * (hi - lo) / 4)
    frames = sorted(rng.sample([f + 0.5 for f in range(lo, hi)], count)) if count else []
    values = [rng.uniform(-5, 5) for _ in frames]
    m.fcurves.replace_keys([fc], frames, values, 1, frame_range=(lo, hi))
    after = snapshot(m.anim.fcurves(obj))[("x", 0)]
    eps = m.fcurves.FRAME_EPS

    def outside(keys):
        return sorted((k for k in keys if not lo - eps <= k["co"][0] <= hi + eps), key=lambda k: k["co"][0])
    assert outside(after["keys"]) == outside(before["keys"])  # every attribute, handles included
    assert after["modifiers"] == before["modifiers"]
    got = [k for k in after["keys"] if lo - eps <= k["co"][0] <= hi + eps]
    assert [k["co"] for k in got] == [tuple(array("f", (f, v))) for f, v in zip(frames, values)]
    assert {(k["interpolation"], k["handle_left_type"], k["handle_right_type"]) for k in got} <= \
        {("LINEAR", "AUTO_CLAMPED", "AUTO_CLAMPED")}
    all_frames = [k["co"][0] for k in after["keys"]]
    assert all_frames == sorted(all_frames)  # Blender's evaluation needs a sorted curve
    n_out = sum(1 for f in old_frames if not lo - eps <= f <= hi + eps)
    assert len(all_frames) == n_out + len(frames)
    # Blender's evaluation at the new keys gives their values (LINEAR keys, neutral modifier).
    for f, v in zip(frames, values):
        assert fc.evaluate(f) == pytest.approx(v, abs=1e-6 * max(1.0, abs(v)))
