# SPDX-License-Identifier: GPL-3.0-or-later
"""marey: exact, stable and fast kinematic animation for Blender (IK solve, bake, compare, rebake).

This file only registers. The work lives in rig.py / goals.py (bpy -> arrays), dependencies.py /
sampling.py (what to evaluate per frame), _marey (the C core), fcurves.py / bone_rotation.py /
transaction.py (arrays -> F-curves; anim.py the one Blender-version layer), compare.py, and the
thin operators (operators.py, rebake.py). Imports are relative so the add-on works under any
folder name (as an extension it is installed as bl_ext.<repo>.marey).
"""

bl_info = {
    "name": "marey",
    "author": "marey contributors",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "View3D > Sidebar > Marey",
    "description": "IK solve and bake to quaternion F-curves, rotation rebake, comparison with Blender's IK",
    "category": "Animation",
}

# Every submodule of the add-on, dependencies first: re-enabling the add-on (or Reload Scripts)
# reloads each one that is loaded, in this order, so no module keeps a stale reference to an
# edited one. Complete by test (tests/blender/test_addon_register.py). _marey is not reloaded:
# an extension module cannot be reloaded in place.
_SUBMODULES = ("errors", "bvh_clip", "anim", "fcurves", "bone_rotation", "transaction", "rig", "goals",
               "dependencies", "sampling", "compare", "props", "operators", "panels", "rebake",
               "bvh_import", "retarget_maps", "retarget_solve", "retarget", "retarget_rigify", "cli")

if "bpy" in locals():  # a second import of this package: reload what changed on disk
    import importlib
    import sys
    for _name in _SUBMODULES:
        _module = sys.modules.get(__name__ + "." + _name)
        if _module is not None:
            importlib.reload(_module)

import bpy  # noqa: E402

# Imported first and unconditionally: enabling the add-on proves that the compiled core loads in
# this Blender. Where it cannot (Python older than 3.11: official Blender 3.x-4.0 builds; a
# platform the binary was not built for), enabling fails HERE with what is wrong and what works,
# never with a traceback later.
try:
    from . import _marey  # noqa: F401,E402
except ImportError as _error:
    import sys as _sys
    raise ImportError(
        "marey cannot load its compiled core (_marey) in Blender %s (Python %d.%d, %s): %s. It needs "
        "Python 3.11+ (Blender 4.2+, or Debian's blender 3.4+) and a binary built for this platform "
        "(the zip's platforms; other platforms: build from source, see the README)"
        % (bpy.app.version_string, _sys.version_info[0], _sys.version_info[1], _sys.platform, _error)) from None
from . import bvh_import, operators, panels, props, rebake, retarget, retarget_rigify  # noqa: E402

_register_classes, _unregister_classes = bpy.utils.register_classes_factory(
    props.classes + operators.classes + rebake.classes + bvh_import.classes + retarget.classes
    + retarget_rigify.classes + panels.classes)


def register():
    _register_classes()
    bpy.types.Scene.marey = bpy.props.PointerProperty(type=props.MareySettings)
    bvh_import.register_menu()


def unregister():
    bvh_import.unregister_menu()
    del bpy.types.Scene.marey
    _unregister_classes()
