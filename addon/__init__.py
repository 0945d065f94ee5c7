# SPDX-License-Identifier: GPL-3.0-or-later
"""marey: exact, stable and fast kinematic animation for Blender (IK solve, bake, compare, rebake).

This file only registers. The work lives in rig.py / goals.py (bpy -> arrays), _marey (the C
core), fcurves.py / bone_rotation.py / transaction.py (arrays -> F-curves, anim.py the Blender
version layer) and operators.py (thin operators). Imports are relative so
the add-on works under any folder name (as an extension it is installed as bl_ext.<repo>.marey).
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

# Imported first and unconditionally: enabling the add-on proves that the compiled core loads in
# this Blender (a missing or incompatible binary fails here, with Python's own message).
from . import _marey  # noqa: F401,E402

if "props" in locals():
    # Re-registration after "Reload Scripts": pick up edited submodules.
    import importlib
    for _name in ("props", "operators", "panels", "rebake"):
        if _name in locals():
            importlib.reload(locals()[_name])

from . import props, operators, panels, rebake  # noqa: E402


def register():
    props.register()
    operators.register()
    panels.register()
    rebake.register()


def unregister():
    rebake.unregister()
    panels.unregister()
    operators.unregister()
    props.unregister()
