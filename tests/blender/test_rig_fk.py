# SPDX-License-Identifier: GPL-3.0-or-later
"""rig.py + the core's FK against Blender: marey's Skeleton.fk of the pose read from the pose
bones equals Blender's own pose_bone.matrix (the oracle) to <= 1e-5 of the rig's size.

Rigs: random trees (random heads, rolls, parents, connected and unconnected bones with location,
every inherit-scale mode, hinge and local-location flags) in random poses (every rotation mode,
unnormalized quaternions, non-uniform scales); plus one small chain per flag combination and per
rotation mode, so a failure names the feature.
"""
import itertools
import math

import bpy
import pytest
from mathutils import Vector

from rigs import (INHERIT_SCALE_MODES, ROTATION_MODES, chain_rig, edit_bones, marey_modules,
                  new_armature, random_pose, random_rig, random_rotation_value, set_rotation)

# The property's bound, relative to the rig's size (issue #4). Blender evaluates in float32
# (eps 1.2e-7), so through a dozen products its own error is ~1e-6 of the size at most.
FK_REL_TOL = 1e-5


def _posed_size(obj):
    pts = [p for pb in obj.pose.bones for p in (pb.head, pb.tail)]
    lo = [min(p[k] for p in pts) for k in range(3)]
    hi = [max(p[k] for p in pts) for k in range(3)]
    return math.dist(lo, hi)


def _apply(m16, p):
    return tuple(m16[4 * r] * p[0] + m16[4 * r + 1] * p[1] + m16[4 * r + 2] * p[2] + m16[4 * r + 3]
                 for r in range(3))


def fk_report(marey, obj):
    """(relative error, description of the worst bone): the largest distance between Blender's
    and marey's images of the bone-local points head, tail, head+L*X and head+L*Z, over the rig's
    size (the larger of rest and posed extents)."""
    R = marey_modules(marey).rig
    rig = R.Rig(obj)
    skel = rig.skeleton()
    fk = skel.fk(R.read_pose(rig))
    size = max(rig.size, _posed_size(obj))
    worst, where = 0.0, "none"
    for i, name in enumerate(rig.names):
        pb = obj.pose.bones[name]
        L = rig.lengths[i]
        ours = fk[16 * i:16 * i + 16]
        for local in ((0.0, 0.0, 0.0), (0.0, L, 0.0), (L, 0.0, 0.0), (0.0, 0.0, L)):
            err = math.dist(tuple(pb.matrix @ Vector(local)), _apply(ours, local))
            if err > worst:
                b = pb.bone
                chain = []
                p = b
                while p is not None:
                    chain.append("%s(connect=%s inherit_rot=%s inherit_scale=%s local_loc=%s mode=%s)"
                                 % (p.name, p.use_connect, p.use_inherit_rotation, p.inherit_scale,
                                    p.use_local_location, obj.pose.bones[p.name].rotation_mode))
                    p = p.parent
                worst, where = err, "bone %s, point %s; chain up: %s" % (name, local, " <- ".join(chain))
    return worst / size, where


@pytest.mark.parametrize("case", range(16))
def test_fk_equals_blender_pose_matrix_on_random_rigs_in_random_poses(clean_scene, marey_addon, rng,
                                                                       case):
    obj = random_rig(rng, rng.randint(2, 10))
    random_pose(rng, obj)
    rel, where = fk_report(marey_addon, obj)
    assert rel <= FK_REL_TOL, "FK differs from Blender by %.3g of the rig size at %s" % (rel, where)


FLAG_CASES = list(itertools.product(INHERIT_SCALE_MODES, (False, True), (False, True), (False, True)))


@pytest.mark.parametrize("inherit_scale,connect,inherit_rotation,local_location", FLAG_CASES)
def test_fk_equals_blender_for_each_inherit_scale_mode_and_flag(clean_scene, marey_addon, rng,
                                                                 inherit_scale, connect,
                                                                 inherit_rotation, local_location):
    """A 3-bone chain whose middle bone has the flags under test, below a rotated, non-uniformly
    scaled, translated root, with a child that inherits everything."""
    obj = new_armature("Flags")
    edit_bones(obj, [
        {"name": "root", "head": (0.1, 0.2, 0.0), "tail": (0.3, 0.1, 1.0), "roll": 0.4},
        {"name": "mid", "head": (0.5, -0.2, 1.2), "tail": (0.9, 0.3, 1.9), "roll": -1.1,
         "parent": "root", "connect": connect, "inherit_rotation": inherit_rotation,
         "inherit_scale": inherit_scale, "local_location": local_location},
        {"name": "tip", "head": (0.9, 0.3, 1.9), "tail": (1.0, 1.0, 2.3), "roll": 2.0,
         "parent": "mid", "connect": True},
    ])
    random_pose(rng, obj, scale_range=(0.6, 1.5))
    rel, where = fk_report(marey_addon, obj)
    assert rel <= FK_REL_TOL, "FK differs from Blender by %.3g of the rig size at %s" % (rel, where)


@pytest.mark.parametrize("mode", ROTATION_MODES)
def test_fk_equals_blender_in_every_rotation_mode(clean_scene, marey_addon, rng, mode):
    obj = new_armature("Modes")
    edit_bones(obj, [
        {"name": "a", "head": (0, 0, 0), "tail": (0, 0.2, 1), "roll": 0.7},
        {"name": "b", "head": (0, 0.2, 1), "tail": (0.5, 0.2, 1.5), "roll": -0.3, "parent": "a",
         "connect": True},
    ])
    for _ in range(5):
        for pb in obj.pose.bones:
            set_rotation(pb, mode, random_rotation_value(rng, mode))
        bpy.context.view_layer.update()
        rel, where = fk_report(marey_addon, obj)
        assert rel <= FK_REL_TOL, "%s: FK differs by %.3g of the rig size at %s" % (mode, rel, where)


@pytest.mark.parametrize("mode", ROTATION_MODES)
def test_read_pose_gives_the_rotation_blender_builds_the_basis_from(clean_scene, marey_addon, rng,
                                                                    mode):
    """rig.read_pose's quaternion, as a matrix, equals the rotation of pose_bone.matrix_basis
    (Blender's BKE_pchan_to_mat4) in every mode, zero quaternion and zero axis included."""
    _marey = marey_addon._marey
    obj = new_armature("Read")
    edit_bones(obj, [{"name": "a", "head": (0, 0, 0), "tail": (0, 1, 0)}])
    pb = obj.pose.bones["a"]
    values = [random_rotation_value(rng, mode) for _ in range(8)]
    if mode == 'QUATERNION':
        values.append([0.0, 0.0, 0.0, 0.0])
    if mode == 'AXIS_ANGLE':
        values.append([1.3, 0.0, 0.0, 0.0])
    for value in values:
        set_rotation(pb, mode, value)
        pb.scale = (1.0, 1.0, 1.0)
        rig = marey_modules(marey_addon).rig.Rig(obj)
        pose = marey_modules(marey_addon).rig.read_pose(rig)
        ours = _marey.quat_to_matrix(pose[3:7])
        theirs = pb.matrix_basis.to_3x3()
        err = max(abs(ours[r][c] - theirs[r][c]) for r in range(3) for c in range(3))
        assert err < 1e-6, "%s %r: read_pose rotation differs from matrix_basis by %g" % (mode, value, err)


@pytest.mark.parametrize("mode", ROTATION_MODES)
def test_write_pose_in_the_bones_mode_sets_the_solved_rotation(clean_scene, marey_addon, rng, mode):
    _marey = marey_addon._marey
    from array import array
    obj = new_armature("Write")
    edit_bones(obj, [{"name": "a", "head": (0, 0, 0), "tail": (0, 1, 0)}])
    pb = obj.pose.bones["a"]
    set_rotation(pb, mode, random_rotation_value(rng, mode))
    rig = marey_modules(marey_addon).rig.Rig(obj)
    for _ in range(6):
        q = _marey.quat_normalize([rng.gauss(0, 1) for _ in range(4)])
        pose = array('d', [0, 0, 0, *q, 1, 1, 1])
        marey_modules(marey_addon).rig.write_pose(rig, pose, [0], keep_mode=True)
        assert pb.rotation_mode == mode
        theirs = pb.matrix_basis.to_3x3()
        ours = _marey.quat_to_matrix(q)
        err = max(abs(ours[r][c] - theirs[r][c]) for r in range(3) for c in range(3))
        assert err < 1e-6


def test_write_pose_switches_to_quaternion_unless_keeping_the_mode(clean_scene, marey_addon):
    from array import array
    obj = new_armature("Switch")
    edit_bones(obj, [{"name": "a", "head": (0, 0, 0), "tail": (0, 1, 0)}])
    pb = obj.pose.bones["a"]
    pb.rotation_mode = 'ZXY'
    rig = marey_modules(marey_addon).rig.Rig(obj)
    q = (math.cos(0.4), math.sin(0.4), 0.0, 0.0)
    marey_modules(marey_addon).rig.write_pose(rig, array('d', [0, 0, 0, *q, 1, 1, 1]), [0], keep_mode=False)
    assert pb.rotation_mode == 'QUATERNION'
    assert max(abs(a - b) for a, b in zip(pb.rotation_quaternion, q)) < 1e-7


def test_rig_lists_parents_before_children_and_maps_every_pose_bone(clean_scene, marey_addon, rng):
    obj = random_rig(rng, 15)
    rig = marey_modules(marey_addon).rig.Rig(obj)
    assert sorted(rig.names) == sorted(b.name for b in obj.data.bones)
    for i, p in enumerate(rig.parents):
        assert p < i
        b = obj.data.bones[rig.names[i]]
        assert (b.parent.name if b.parent else None) == (rig.names[p] if p >= 0 else None)
    pose_names = [pb.name for pb in obj.pose.bones]
    assert [pose_names[p] for p in rig.pose_index] == rig.names


def test_rig_of_a_mesh_is_a_clear_error(clean_scene, marey_addon):
    bpy.ops.mesh.primitive_cube_add()
    with pytest.raises(ValueError, match="not an armature"):
        marey_modules(marey_addon).rig.Rig(bpy.context.active_object)


def _with_ancestors(rig, bones):
    out = set()
    for i in bones:
        while i >= 0:
            out.add(i)
            i = rig.parents[i]
    return sorted(out)


@pytest.mark.parametrize("case", range(6))
def test_a_subset_rig_reads_and_moves_its_bones_exactly_as_the_full_rig(clean_scene, marey_addon, rng, case):
    """Rig.subset (the bones a solve needs: some bones and their ancestors) reads the same basis
    and gives the same FK for its bones, bit for bit, as the whole rig: which is Blender's."""
    R = marey_modules(marey_addon).rig
    obj = random_rig(rng, rng.randint(6, 14))
    random_pose(rng, obj)
    rig = R.Rig(obj)
    keep = _with_ancestors(rig, rng.sample(range(rig.n), 2))
    sub, new = rig.subset(keep)
    assert sub.n == len(keep) < rig.n or sub.n == rig.n
    assert [sub.names[new[i]] for i in keep] == [rig.names[i] for i in keep]
    full_pose, sub_pose = R.read_pose(rig), R.read_pose(sub)
    full_fk, sub_fk = rig.skeleton().fk(full_pose), sub.skeleton().fk(sub_pose)
    S = R.POSE_STRIDE
    for i in keep:
        k = new[i]
        assert list(sub_pose[k * S:k * S + S]) == list(full_pose[i * S:i * S + S]), rig.names[i]
        assert list(sub_fk[16 * k:16 * k + 16]) == list(full_fk[16 * i:16 * i + 16]), rig.names[i]
        m = obj.pose.bones[rig.names[i]].matrix
        err = max(abs(m[r][c] - sub_fk[16 * k + 4 * r + c]) for r in range(3) for c in range(4))
        assert err <= FK_REL_TOL * max(rig.size, _posed_size(obj))


def test_a_subset_without_a_parent_is_refused(clean_scene, marey_addon):
    R = marey_modules(marey_addon).rig
    obj = new_armature("Two")
    edit_bones(obj, [{"name": "a", "head": (0, 0, 0), "tail": (0, 0, 1)},
                     {"name": "b", "head": (0, 0, 1), "tail": (0, 0, 2), "parent": "a"}])
    rig = R.Rig(obj)
    with pytest.raises(R.RigError, match="the parents of b are missing"):
        rig.subset([rig.index["b"]])


@pytest.mark.parametrize("keep,typecode", [(2, 'f'), (6, 'd')])
def test_a_subset_reads_its_bones_from_the_whole_pose_in_either_buffer_type(clean_scene, marey_addon,
                                                                            rng, keep, typecode):
    """A subset of fewer than a quarter of the pose bones reads float32 buffers (and converts only
    its columns), a larger one float64: the same values either way."""
    R = marey_modules(marey_addon).rig
    obj = chain_rig(12)
    random_pose(rng, obj)
    rig = R.Rig(obj)
    sub, new = rig.subset(range(keep))
    reader = R.PoseReader(sub)
    assert reader._frame["location"].typecode == typecode
    reader.sample()
    full = R.read_pose(rig)
    S = R.POSE_STRIDE
    assert list(reader.poses()) == list(full[:keep * S])
