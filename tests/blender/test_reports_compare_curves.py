# SPDX-License-Identifier: GPL-3.0-or-later
"""compare_ik's per-frame results as F-curves of the scene's custom properties (issue #9 item 7),
and the frame range the settings use.

Oracle: Blender's own evaluation of the written curves (scene.frame_set, then the animated custom
property's value) against the per-frame table compare_ik stored; the user's own scene animation
is read back unchanged.
"""
import json

import bpy
import pytest

from fcurve_snapshot import fcurves_of
from rigs import add_empty, add_ik, chain_rig, key_location, marey_modules

FRAMES = (2, 9)
# Blender stores key values as float32: a value read back through the curve is within this
# relative distance of the float64 written (2**-24 rounding, with headroom for the
# subtraction in the check).
F32_REL = 2.0 ** -22


def _rig():
    obj = chain_rig(3)
    target = add_empty("Target")
    key_location(target, [(FRAMES[0], (0.6, 0.3, 2.2)), (FRAMES[1], (-0.5, 0.4, 2.0))])
    add_ik(obj, "b02", target, 3)
    bpy.context.view_layer.objects.active = obj
    return obj


def _scene_curves(scene):
    return {fc.data_path: fc for fc in fcurves_of(scene)}


def test_compare_writes_its_per_frame_results_as_scene_curves_blender_evaluates(clean_scene, marey_addon):
    m = marey_modules(marey_addon)
    scene = clean_scene
    _rig()
    # The user's own animation of the scene: kept.
    scene["user_value"] = 1.0
    scene.keyframe_insert('["user_value"]', frame=1)
    scene["user_value"] = 5.0
    scene.keyframe_insert('["user_value"]', frame=20)
    assert bpy.ops.marey.compare_ik(frame_start=FRAMES[0], frame_end=FRAMES[1]) == {'FINISHED'}
    result = json.loads(scene["marey_compare_last"])
    per = result["per_frame"]
    assert result["summary"]["curves"] == [p for p, _ in m.compare.CURVE_PROPS]
    curves = _scene_curves(scene)
    for prop, column in m.compare.CURVE_PROPS:
        fc = curves['["%s"]' % prop]
        assert [k.co[0] for k in fc.keyframe_points] == list(range(FRAMES[0], FRAMES[1] + 1))
    for k, frame in enumerate(per["frame"]):
        scene.frame_set(int(frame))
        for prop, column in m.compare.CURVE_PROPS:
            want = per[column][k]
            assert scene[prop] == pytest.approx(want, rel=F32_REL, abs=1e-30), (prop, frame)
    fc = curves['["user_value"]']
    assert [tuple(k.co) for k in fc.keyframe_points] == [(1.0, 1.0), (20.0, 5.0)]


def test_a_second_compare_replaces_its_keys_inside_its_range_only(clean_scene, marey_addon):
    scene = clean_scene
    _rig()
    assert bpy.ops.marey.compare_ik(frame_start=FRAMES[0], frame_end=FRAMES[1]) == {'FINISHED'}
    assert bpy.ops.marey.compare_ik(frame_start=4, frame_end=6) == {'FINISHED'}
    fc = _scene_curves(scene)['["marey_compare_angle_deg"]']
    assert [k.co[0] for k in fc.keyframe_points] == list(range(FRAMES[0], FRAMES[1] + 1))
    per = json.loads(scene["marey_compare_last"])["per_frame"]
    for k, frame in enumerate(per["frame"]):
        scene.frame_set(int(frame))
        assert scene["marey_compare_angle_deg"] == pytest.approx(per["angle_deg"][k], rel=F32_REL, abs=1e-30)


def test_compare_without_curves_writes_none(clean_scene, marey_addon):
    _rig()
    assert bpy.ops.marey.compare_ik(frame_start=FRAMES[0], frame_end=FRAMES[1],
                                    write_curves=False) == {'FINISHED'}
    assert not any(p.startswith('["marey_compare') for p in _scene_curves(clean_scene))


def test_scene_range_bakes_the_scenes_range_and_the_panel_says_so(clean_scene, marey_addon):
    m = marey_modules(marey_addon)
    scene = clean_scene
    _rig()
    scene.frame_start, scene.frame_end = 3, 12
    settings = scene.marey
    settings.frame_start, settings.frame_end = 1, 250  # the settings' own range: not used
    assert settings.use_scene_range
    assert m.props.frame_range(scene, settings) == (3, 12)
    assert bpy.ops.marey.bake_ik() == {'FINISHED'}
    summary = json.loads(scene["marey_bake_last"])
    assert (summary["frame_start"], summary["frame_end"], summary["frames"]) == (3, 12, 10)
    settings.use_scene_range = False
    assert m.props.frame_range(scene, settings) == (1, 250)


def test_the_tolerance_text_reads_and_writes_the_tolerance(clean_scene, marey_addon):
    s = clean_scene.marey
    assert s.tolerance_text == "1e-07"
    s.tolerance_text = "2.5e-6"
    assert s.tolerance == pytest.approx(2.5e-6)
    s.tolerance_text = "not a number"  # ignored: the value stays
    assert s.tolerance == pytest.approx(2.5e-6) and s.tolerance_text == "2.5e-06"
    s.tolerance_text = "5"  # clamped to the property's range
    assert s.tolerance == pytest.approx(s.bl_rna.properties["tolerance"].hard_max)
