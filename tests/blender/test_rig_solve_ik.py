# SPDX-License-Identifier: GPL-3.0-or-later
"""marey.solve_ik at the current frame: the chain bones' rotations are set so that Blender's own
evaluation (IK constraints muted) puts the tip on the target; optional keys at that frame only;
each bone keeps its rotation mode unless asked otherwise."""
import bpy
import pytest

from rigs import add_empty, add_ik, chain_rig, marey_modules
from tolerances import TIP_REL_TOL



def _scene(mode='QUATERNION'):
    obj = chain_rig(3, name="Solve", location=(0.5, 0.0, -0.2))
    obj.rotation_euler = (0.3, 0.0, -0.4)
    for pb in obj.pose.bones:
        pb.rotation_mode = mode
    target = add_empty("Target", (1.2, 0.8, 1.6))
    con = add_ik(obj, "b02", target, 3)
    bpy.context.scene.frame_set(4)
    bpy.context.view_layer.objects.active = obj
    return obj, target, con


def _tip_error(obj, target):
    bpy.context.view_layer.update()
    goal = obj.matrix_world.inverted() @ target.matrix_world.translation
    return (obj.pose.bones["b02"].tail - goal).length


@pytest.mark.parametrize("mode", ['QUATERNION', 'XZY', 'AXIS_ANGLE'])
def test_solve_ik_sets_rotations_that_put_the_tip_on_the_target(clean_scene, marey_addon, mode):
    obj, target, con = _scene(mode)
    assert bpy.ops.marey.solve_ik(mute_constraints=True) == {'FINISHED'}
    assert con.mute
    assert all(pb.rotation_mode == mode for pb in obj.pose.bones)
    assert _tip_error(obj, target) <= TIP_REL_TOL * 3.0
    con.mute = True
    assert obj.animation_data is None, "no keys unless asked"


def test_solve_ik_keys_the_current_frame_only_when_asked(clean_scene, marey_addon):
    obj, target, con = _scene()
    bpy.ops.marey.solve_ik(insert_keys=True)
    fcs = [fc for fc in marey_modules(marey_addon).anim.fcurves(obj)
           if fc.data_path.endswith("rotation_quaternion")]
    assert len(fcs) == 12  # 3 bones x (w, x, y, z)
    assert all([k.co[0] for k in fc.keyframe_points] == [4.0] for fc in fcs)


def test_solve_ik_can_switch_bones_to_quaternion(clean_scene, marey_addon):
    obj, target, con = _scene('YXZ')
    bpy.ops.marey.solve_ik(keep_mode=False)
    assert all(pb.rotation_mode == 'QUATERNION' for pb in obj.pose.bones)
    con.mute = True
    assert _tip_error(obj, target) <= TIP_REL_TOL * 3.0
