# SPDX-License-Identifier: GPL-3.0-or-later
"""marey: exact, stable and fast kinematic animation for Blender (IK solve, bake, compare, rebake).

This file only registers. The work lives in rig.py / goals.py (bpy -> arrays), _marey (the C
core), curves.py (arrays -> F-curves) and operators.py (thin operators). Imports are relative so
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
        if _name in locals() and locals()[_name] is not None:
            importlib.reload(locals()[_name])

from . import props, operators, panels  # noqa: E402

try:
    from . import rebake  # CURVES' marey.rebake_rotation operator, registered here when present
except ImportError as _err:  # only "the module does not exist"; any other failure propagates
    if getattr(_err, "name", None) != __name__ + ".rebake":
        raise
    rebake = None


def _rebake_module():
    if rebake is not None and hasattr(rebake, "register") and hasattr(rebake, "unregister"):
        return rebake
    return None


def register():
    props.register()
    operators.register()
    panels.register()
    rb = _rebake_module()
    if rb is not None:
        rb.register()


def unregister():
    rb = _rebake_module()
    if rb is not None:
        rb.unregister()
    panels.unregister()
    operators.unregister()
    props.unregister()
