# SPDX-License-Identifier: GPL-3.0-or-later
"""The add-on's registration, its reload list, its one error class and its one `execute`.

- register/unregister add and remove every class (one register_classes_factory) and scene.marey;
- importing the package again (re-enabling, Reload Scripts) reloads every submodule that is
  loaded, and the reload list names every module of the package (none forgotten);
- an unexpected exception inside any operator is a report ("internal error: ..."), the operator
  is CANCELLED and nothing propagates (no traceback dialog), while the traceback goes to the
  console; a MareyError is reported as itself.
"""
import glob
import importlib
import os
import sys

import bpy
import pytest

from rigs import add_empty, add_ik, chain_rig, marey_modules, scene_state

ADDON_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
                         "addon")
# Development tools beside the add-on (not part of it: package.py leaves them out of the zip).
DEV_TOOLS = {"demo.py", "package.py", "dev_loader.py"}
OPERATORS = ("solve_ik", "bake_ik", "compare_ik", "rebake_rotation", "import_bvh", "retarget", "rigify_convert")


def _marey_types():
    return sorted(name for name in dir(bpy.types) if name.startswith("MAREY_"))


def test_unregister_removes_every_class_and_register_puts_them_back(marey_addon):
    registered = _marey_types()
    assert registered == sorted(["MAREY_OT_" + op for op in OPERATORS] + ["MAREY_PT_ik", "MAREY_PT_result", "MAREY_PT_rebake"])
    settings = marey_addon.props.MareySettings
    assert settings.is_registered
    marey_addon.unregister()
    try:
        assert _marey_types() == []
        assert not settings.is_registered
        assert "marey" not in bpy.types.Scene.bl_rna.properties
    finally:
        marey_addon.register()
    assert _marey_types() == registered
    assert settings.is_registered
    assert isinstance(bpy.context.scene.marey, settings)


def test_the_reload_list_names_every_module_of_the_package(marey_addon):
    modules = {os.path.basename(p)[:-3] for p in glob.glob(os.path.join(ADDON_DIR, "*.py"))
               if os.path.basename(p) not in DEV_TOOLS} - {"__init__"}
    assert modules == set(marey_addon._SUBMODULES)


def _own_definitions(module):
    """The functions and classes a module defines itself (a reload makes new ones)."""
    return {k: v for k, v in vars(module).items()
            if callable(v) and getattr(v, "__module__", None) == module.__name__}


def test_importing_the_package_again_reloads_every_loaded_submodule(marey_addon):
    m = marey_modules(marey_addon)
    loaded = [n for n in m._SUBMODULES if m.__name__ + "." + n in sys.modules]
    assert {"goals", "sampling", "operators", "compare"} <= set(loaded)
    before = {n: _own_definitions(sys.modules[m.__name__ + "." + n]) for n in loaded}
    assert all(before.values())
    m.unregister()
    try:
        importlib.reload(m)
    finally:
        m.register()
    stale = [n for n in loaded
             if any(v is before[n].get(k) for k, v in _own_definitions(sys.modules[m.__name__ + "." + n]).items())]
    assert stale == []
    # the registered operators are the reloaded module's classes
    assert bpy.types.MAREY_OT_bake_ik is sys.modules[m.__name__ + ".operators"].MAREY_OT_bake_ik


class _FakeOperator:
    bl_idname = "MAREY_OT_fake"

    def __init__(self, error):
        self.error, self.reports = error, []

    def report(self, kind, message):
        self.reports.append((kind, message))

    def run(self, context):
        raise self.error


def test_the_execute_wrapper_reports_user_errors_as_they_are(marey_addon, capsys):
    errors = importlib.import_module(marey_addon.__name__ + ".errors")
    op = _FakeOperator(errors.MareyError("bone 'x' is not in armature 'Rig'"))
    result = errors.ReportingOperator.execute(op, None)
    assert result == {'CANCELLED'}
    assert op.reports == [({'ERROR'}, "marey.fake: bone 'x' is not in armature 'Rig'")]
    assert "Traceback" not in capsys.readouterr().err


def test_the_execute_wrapper_reports_anything_else_as_an_internal_error(marey_addon, capsys):
    errors = importlib.import_module(marey_addon.__name__ + ".errors")
    op = _FakeOperator(KeyError("deliberate"))
    result = errors.ReportingOperator.execute(op, None)
    assert result == {'CANCELLED'}
    [(kind, message)] = op.reports
    assert kind == {'ERROR'} and message.startswith("marey.fake: internal error: KeyError: 'deliberate'")
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "KeyError: 'deliberate'" in err


@pytest.mark.parametrize("op", OPERATORS)
def test_every_operator_uses_the_one_execute(marey_addon, op):
    errors = importlib.import_module(marey_addon.__name__ + ".errors")
    cls = getattr(bpy.types, "MAREY_OT_" + op)
    assert issubclass(cls, errors.ReportingOperator)
    assert cls.execute is errors.ReportingOperator.execute


def _ik_scene():
    obj = chain_rig(3)
    target = add_empty("Target", (0.5, 0.3, 2.0))
    add_ik(obj, "b02", target, 3)
    obj.pose.bones["b00"].keyframe_insert("rotation_quaternion", frame=1)
    obj.pose.bones["b00"].keyframe_insert("rotation_quaternion", frame=5)
    bpy.context.view_layer.objects.active = obj
    return obj


@pytest.mark.parametrize("op,module,function", [
    ("solve_ik", "sampling", "sample_current"),
    ("bake_ik", "sampling", "sample"),
    ("compare_ik", "compare", "compare_run"),
    ("rebake_rotation", "rebake", "rebake_bones"),
])
def test_an_unexpected_exception_in_an_operator_is_an_internal_error_report(
        clean_scene, marey_addon, monkeypatch, capfd, op, module, function):
    m = marey_modules(marey_addon)
    mod = importlib.import_module(m.__name__ + "." + module)

    def boom(*args, **kwargs):
        raise ZeroDivisionError("deliberate")

    monkeypatch.setattr(mod, function, boom)
    obj = _ik_scene()
    before = scene_state(obj)
    kwargs = {"bones": "ANIMATED"} if op == "rebake_rotation" else {}
    with pytest.raises(RuntimeError) as exc:  # bpy.ops raises its ERROR report's text
        getattr(bpy.ops.marey, op)('EXEC_DEFAULT', **kwargs)
    text = str(exc.value)
    assert "marey.%s: internal error: ZeroDivisionError: deliberate" % op in text
    assert "Traceback" not in text  # a report, not an exception that left execute
    assert "Traceback (most recent call last)" in capfd.readouterr().err  # in the console
    assert scene_state(obj) == before
