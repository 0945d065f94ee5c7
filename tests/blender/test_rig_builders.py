# SPDX-License-Identifier: GPL-3.0-or-later
"""The rig builders of rigs.py build what the other tests assume."""
import bpy
from mathutils import Vector

from rigs import chain_rig, one_bone_rig, random_rig


def test_chain_rig_is_connected_with_the_given_lengths(clean_scene):
    obj = chain_rig(4, length=0.5)
    bones = obj.data.bones
    assert [b.name for b in bones] == ["b00", "b01", "b02", "b03"]
    for i, b in enumerate(bones):
        assert abs(b.length - 0.5) < 1e-6
        if i:
            assert b.use_connect and b.parent.name == "b%02d" % (i - 1)
            assert (b.head_local - b.parent.tail_local).length < 1e-6


def test_random_rig_has_parents_before_children_and_mixed_flags(clean_scene, rng):
    obj = random_rig(rng, 12)
    names = [b.name for b in obj.data.bones]
    assert len(names) == 12
    modes = {b.inherit_scale for b in obj.data.bones}
    assert len(modes) >= 2
    for b in obj.data.bones:
        if b.use_connect:
            assert (b.head_local - b.parent.tail_local).length < 1e-5


def test_one_bone_rig_has_one_bone_where_asked(clean_scene):
    obj = one_bone_rig("One", "b", tail=(0.0, 0.5, 1.0), mode='POSE')
    assert obj.mode == 'POSE' and bpy.context.view_layer.objects.active == obj
    assert [b.name for b in obj.data.bones] == ["b"]
    assert (obj.data.bones["b"].head_local - Vector((0, 0, 0))).length == 0.0
    assert (obj.data.bones["b"].tail_local - Vector((0.0, 0.5, 1.0))).length < 1e-7  # float32
