# SPDX-License-Identifier: GPL-3.0-or-later
"""Scene settings of marey's IK tools (scene.marey), shown in the sidebar panel.

The operators take the same settings as their own properties; a property not given explicitly
to an operator is taken from here (operators.py, _apply_scene_defaults), so the panel, the redo
panel and a script calling bpy.ops.marey.bake_ik(frame_start=..., ...) all behave the same.
"""
import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

from . import _marey

# The stub's list, used only while the core has no SOLVERS yet (an older build).
_FALLBACK_SOLVERS = ("pinv", "dls", "sdls", "transpose", "ccd")

_SOLVER_DESCRIPTIONS = {
    "pinv": "Newton steps with the SVD pseudo-inverse",
    "dls": "Damped least squares with adaptive damping",
    "sdls": "Selectively damped least squares (Buss & Kim), the method of Blender's own IK",
    "transpose": "Jacobian transpose with a sound step length",
    "ccd": "Cyclic coordinate descent",
}

# Module-level so Blender keeps the strings alive (enum items must outlive the call); tuples:
# constants, never changed after import.
SOLVER_ITEMS = tuple(
    (name, name.upper(), _SOLVER_DESCRIPTIONS.get(name, name))
    for name in getattr(_marey, "SOLVERS", _FALLBACK_SOLVERS)
)
DEFAULT_SOLVER = "sdls" if any(item[0] == "sdls" for item in SOLVER_ITEMS) else SOLVER_ITEMS[0][0]

PREFER_ITEMS = (
    ("PREVIOUS", "Previous", "Pull towards the previous frame's solution (no flips from frame to frame)"),
    ("REST", "Rest", "Pull towards the rest pose"),
    ("NONE", "None", "No secondary task"),
)

# Default position tolerance, as a fraction of the longest goal chain: one decade below the
# bake's accuracy goal (1e-6 of the chain length) so that the float32 F-curve storage, not the
# solver, limits what Blender finally evaluates.
DEFAULT_TOLERANCE = 1e-7

# Keyword arguments shared by the scene settings and the operators' properties (one source of
# the names, ranges and defaults).
def frame_start_prop():
    return IntProperty(name="Start", description="First frame to bake or compare", default=1)


def frame_end_prop():
    return IntProperty(name="End", description="Last frame to bake or compare (inclusive)", default=250)


def step_prop():
    return IntProperty(name="Step", description="Bake every n-th frame", default=1, min=1, max=1000)


def solver_prop():
    return EnumProperty(name="Solver", description="marey's IK method", items=SOLVER_ITEMS,
                        default=DEFAULT_SOLVER)


def tolerance_prop():
    return FloatProperty(name="Tolerance",
                         description="Position tolerance, as a fraction of the longest goal chain's length",
                         default=DEFAULT_TOLERANCE, min=1e-12, max=0.1, precision=9, step=1)


def max_iterations_prop():
    return IntProperty(name="Max Iterations", description="Iterations per frame at most",
                       default=100, min=1, max=10000)


def prefer_prop():
    return EnumProperty(name="Prefer", description="Secondary task in the null space of the goals",
                        items=PREFER_ITEMS, default="PREVIOUS")


def mute_constraints_prop():
    return BoolProperty(name="Mute IK Constraints",
                        description="After baking, mute the IK constraints so that the baked pose shows",
                        default=True)


def keep_mode_prop():
    return BoolProperty(name="Keep Rotation Mode",
                        description="Write each bone's rotation in its own mode (Euler, axis-angle) "
                                    "instead of switching it to quaternion",
                        default=True)


class MareySettings(bpy.types.PropertyGroup):
    use_scene_range: BoolProperty(name="Scene Range",
                                  description="Bake and compare over the scene's frame range",
                                  default=True)
    frame_start: frame_start_prop()
    frame_end: frame_end_prop()
    step: step_prop()
    solver: solver_prop()
    tolerance: tolerance_prop()
    max_iterations: max_iterations_prop()
    prefer: prefer_prop()
    mute_constraints: mute_constraints_prop()
    keep_mode: keep_mode_prop()
    insert_keys: BoolProperty(name="Insert Keys",
                              description="Solve IK: also key the solved rotations at the current frame",
                              default=False)
    csv_path: StringProperty(name="CSV", description="Compare IK: write per-frame results to this file",
                             subtype='FILE_PATH', default="")


classes = (MareySettings,)
