# SPDX-License-Identifier: GPL-3.0-or-later
"""marey.rebake_rotation on a flipping Euler track through gimbal lock.

The true motion: key rotations R_j every KEY_STEP frames, spherical interpolation between them
(mathutils' slerp, the oracle). The user's curves store each R_j as an adversarial, equivalent
Euler triple (2pi shifts, the (x+pi, pi-y, z+pi) twin, an arbitrary split at the gimbal lock), so
Blender's interpolation of the original curves spins between keys. After the rebake, the motion
Blender evaluates must move like the true one. Blender (frame_set, fcurve.evaluate) and mathutils
are the oracles.
"""
import importlib
import math

import bpy
import pytest
from mathutils import Euler, Quaternion
from quat_oracle import qangle
from rigs import marey_modules, one_bone_rig

KEY_STEP = 4
N_KEYS = 21
ORDER = "XYZ"
TOL = math.radians(0.1)  # the SLERP tolerance asked of the operator

# Float32 storage of keys and float32 pose math: see test_curves_write.F32_ANGLE (2e-6 rad) plus the
# rounding of stored angles up to ~10 rad here (3 * 10 * 2^-24 = 1.8e-6): 5e-6 covers both.
F32_ANGLE = 5e-6

# nlerp (LINEAR quaternion curves, 'KEYS') runs the same arc as slerp but not at constant speed:
# for a segment of rotation angle Omega (quaternion arc a = Omega/2) its speed relative to slerp's
# is (sin a / a) / |lerp(u)|^2 with |lerp(u)|^2 = 1 - 2u(1-u)(1 - cos a), i.e. between about
# 1 - Omega^2/24 (ends) and 1 + Omega^2/48 (middle). SLOW's key steps are < 0.35 rad: < 0.6%.
# 3% is the bound for "moves like the true motion", while a flip moves ~pi in a frame.
NLERP_SPEED = 0.03


# Per-key rates of the smooth Euler path: SLOW for the KEYS tests (key steps < 0.35 rad), FAST
# for the SLERP tests (key steps up to ~1.2 rad, where nlerp strays up to ~0.4 degree from slerp
# and linear Euler further, so keys must be added to meet TOL).
SLOW = (0.06, 0.08, 0.05)
FAST = (0.7, 0.4, 0.6)
RATES = list(SLOW)  # set by the fixture


def true_euler(j):
    """A smooth Euler path whose middle angle crosses +90 degrees (XYZ's gimbal lock) at j = 10."""
    ra, rb, rc = RATES
    return (0.3 + ra * j, math.pi / 2 + rb * (j - 10), -0.2 + rc * j)


def key_rotation(j):
    return Euler(true_euler(j), ORDER).to_quaternion()


def adversarial_triple(j):
    """An Euler triple equal (as a rotation) to key j's, chosen to make interpolation spin."""
    a, b, c = true_euler(j)
    if j == 10:  # at the lock only a - c matters for XYZ (Rz(c) Ry(90) Rx(a)): split it differently
        cands = [(a + 1.3, b, c + 1.3), (a + 1.3, b, c - 1.3)]
        return min(cands, key=lambda e: qangle(Euler(e, ORDER).to_quaternion(), key_rotation(j)))
    if j % 3 == 1:
        return (a + math.pi, math.pi - b, c + math.pi)
    if j % 3 == 2:
        return (a - 2.0 * math.pi, b, c + 2.0 * math.pi)
    return (a, b, c)


def true_rotation(t):
    """The true motion at frame t: slerp between the surrounding key rotations."""
    j = min(int(t // KEY_STEP), N_KEYS - 2)
    u = (t - j * KEY_STEP) / KEY_STEP
    return key_rotation(j).slerp(key_rotation(j + 1), u)


@pytest.fixture
def rebake(marey_addon):
    return importlib.import_module(marey_addon.__name__ + ".rebake")


@pytest.fixture
def anim(marey_addon):
    return marey_modules(marey_addon).anim


@pytest.fixture
def flipping_rig(clean_scene, anim):
    RATES[:] = SLOW
    return _flipping_rig(clean_scene, anim)


@pytest.fixture
def fast_flipping_rig(clean_scene, anim):
    RATES[:] = FAST
    yield _flipping_rig(clean_scene, anim)
    RATES[:] = SLOW


def _flipping_rig(clean_scene, anim):
    assert bpy.context.scene == clean_scene
    obj = one_bone_rig("Rig", "Bone", mode="POSE")
    pb = obj.pose.bones["Bone"]
    pb.rotation_mode = ORDER
    anim.select_bone(pb, True)
    for j in range(N_KEYS):
        assert qangle(Euler(adversarial_triple(j), ORDER).to_quaternion(), key_rotation(j)) < 1e-5
        pb.rotation_euler = adversarial_triple(j)
        pb.keyframe_insert("rotation_euler", frame=j * KEY_STEP)
    for fc in anim.fcurves(obj):
        for kp in fc.keyframe_points:
            kp.interpolation = "LINEAR"
    return obj


def evaluated(obj, t):
    bpy.context.scene.frame_set(int(math.floor(t)), subframe=t - math.floor(t))
    return obj.pose.bones["Bone"].matrix_basis.to_quaternion()


def max_jump(rot, times):
    qs = [rot(t) for t in times]
    return max(qangle(a, b) for a, b in zip(qs, qs[1:]))


FRAMES = [float(f) for f in range(0, KEY_STEP * (N_KEYS - 1) + 1)]


def test_the_original_track_flips(flipping_rig):
    # Sanity of the fixture: without a rebake, Blender's interpolation spins between keys.
    true = max_jump(true_rotation, FRAMES)
    orig = max_jump(lambda t: evaluated(flipping_rig, t), FRAMES)
    assert true < 0.1 and orig > 0.5, (true, orig)


def test_quaternion_keys_rebake_moves_like_the_true_motion(flipping_rig, rebake, anim):
    assert bpy.ops.marey.rebake_rotation(bones="SELECTED", target_mode="QUATERNION", resample="KEYS") == {"FINISHED"}
    pb = flipping_rig.pose.bones["Bone"]
    assert pb.rotation_mode == "QUATERNION"
    true = max_jump(true_rotation, FRAMES)
    got = max_jump(lambda t: evaluated(flipping_rig, t), FRAMES)
    assert abs(got - true) <= NLERP_SPEED * true, (got, true)
    for j in range(N_KEYS):  # the rotation at every original key is unchanged
        assert qangle(evaluated(flipping_rig, j * KEY_STEP), key_rotation(j)) < F32_ANGLE, j
    fcs = [anim.channels(flipping_rig).find('pose.bones["Bone"].rotation_quaternion', i)
           for i in range(4)]
    keys = [[fc.keyframe_points[k].co[1] for fc in fcs] for k in range(N_KEYS)]
    for k in range(N_KEYS - 1):  # sign-continuous
        assert sum(x * y for x, y in zip(keys[k], keys[k + 1])) > 0.0


@pytest.mark.parametrize("target", ["QUATERNION", ORDER, "ZXY"])
def test_slerp_rebake_follows_slerp_within_tolerance(fast_flipping_rig, rebake, target, anim):
    flipping_rig = fast_flipping_rig
    assert bpy.ops.marey.rebake_rotation(bones="SELECTED", target_mode=target, resample="SLERP",
                                         tolerance=TOL) == {"FINISHED"}
    pb = flipping_rig.pose.bones["Bone"]
    assert pb.rotation_mode == target
    prop, count = ("rotation_quaternion", 4) if target == "QUATERNION" else ("rotation_euler", 3)
    fcs = [anim.channels(flipping_rig).find('pose.bones["Bone"].%s' % prop, i)
           for i in range(count)]
    n_keys = len(fcs[0].keyframe_points)
    assert n_keys > N_KEYS  # keys were added
    # Blender's own fcurve.evaluate at many times, against mathutils' slerp between the keys.
    worst = 0.0
    steps = 40 * KEY_STEP * (N_KEYS - 1)
    for s in range(steps + 1):
        t = s * KEY_STEP * (N_KEYS - 1) / steps
        vals = [fc.evaluate(t) for fc in fcs]
        if target == "QUATERNION":
            q = Quaternion(vals).normalized()
        else:
            q = Euler(vals, target).to_quaternion()
        worst = max(worst, qangle(q, true_rotation(t)))
    assert worst <= TOL + F32_ANGLE, math.degrees(worst)
    # and between consecutive frames it moves like the true motion: within twice the tolerance
    true = max_jump(true_rotation, FRAMES)
    got = max_jump(lambda t: evaluated(flipping_rig, t), FRAMES)
    assert abs(got - true) <= 2 * TOL + F32_ANGLE, (got, true)
    # (Near the lock the compatible Euler angles of the slerp path may swing fast in opposite
    # directions: that is the motion, and the jump check above is what pins "no flip" there.)


def test_euler_keys_rebake_has_no_flips(flipping_rig, rebake, anim):
    assert bpy.ops.marey.rebake_rotation(bones="SELECTED", target_mode=ORDER, resample="KEYS") == {"FINISHED"}
    fcs = [anim.channels(flipping_rig).find('pose.bones["Bone"].rotation_euler', i)
           for i in range(3)]
    vals = [[fc.keyframe_points[k].co[1] for fc in fcs] for k in range(N_KEYS)]
    for j in range(N_KEYS):
        assert qangle(evaluated(flipping_rig, j * KEY_STEP), key_rotation(j)) < F32_ANGLE, j
    # The compatible triples follow the smooth path (up to one common 2pi shift per channel and the
    # unavoidable re-split at the lock key itself): each channel changes by < 0.5 rad per key,
    # where the original changed by pi or 2pi.
    for k in range(N_KEYS - 1):
        assert max(abs(a - b) for a, b in zip(vals[k], vals[k + 1])) < 0.5, (k, vals[k], vals[k + 1])
    true = max_jump(true_rotation, FRAMES)
    got = max_jump(lambda t: evaluated(flipping_rig, t), FRAMES)
    assert got < 2.0 * true, (got, true)  # Euler-space interpolation is not slerp, but no spin
