# SPDX-License-Identifier: GPL-3.0-or-later
"""Scene settings of marey's IK tools (scene.marey), shown in the sidebar panel.

The operators take the same settings as their own properties; a property not given explicitly
to an operator is taken from here (operators.py, _apply_scene_defaults), so the panel, the redo
panel and a script calling bpy.ops.marey.bake_ik(frame_start=..., ...) all behave the same.
"""
from array import array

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
TOLERANCE_MIN, TOLERANCE_MAX = 1e-12, 0.1

# Restarts and time cap: the core's own defaults (mr_ik_opts_default(), read from IK.options of
# a one-bone IK), so the add-on never disagrees with the solver about what "default" means. The
# fallbacks are the values of a core without these options in IK.options (an older build).
_FALLBACK_RESTARTS, _FALLBACK_TIME_CAP = 0, 0.0


def core_default_options():
    """The C core's default IK options (a dict, IK.options of a one-bone chain)."""
    rest = array('d', (1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0))
    skel = _marey.Skeleton([-1], rest, [1.0])
    skel.set_joint(0, "spherical")
    return dict(skel.ik([{"bone": 0}]).options)


def _core_defaults():
    try:
        opts = core_default_options()
    except Exception:  # a core too old for the calls above: the add-on still loads
        opts = {}
    return (int(opts.get("restarts", _FALLBACK_RESTARTS)),
            float(opts.get("time_cap", _FALLBACK_TIME_CAP)))


DEFAULT_RESTARTS, DEFAULT_TIME_CAP = _core_defaults()
# Largest values offered in the UI (a script may not exceed them either): restarts beyond a few
# hundred only cost time on a goal that is out of reach, and a cap above a minute per frame is a
# mistake for a bake of many frames.
MAX_RESTARTS = 1000
MAX_TIME_CAP = 60.0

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
                         default=DEFAULT_TOLERANCE, min=TOLERANCE_MIN, max=TOLERANCE_MAX,
                         precision=9, step=1)


def restarts_prop():
    return IntProperty(name="Restarts",
                       description="When a frame does not converge from the previous frame's pose: "
                                   "retries from the rest pose and from seeded random poses within the "
                                   "limits, at most this many (0: none); the converged solution closest "
                                   "to the previous frame is kept",
                       default=DEFAULT_RESTARTS, min=0, max=MAX_RESTARTS)


def time_cap_prop():
    return FloatProperty(name="Time Cap",
                         description="Seconds of solving per frame at most, restarts included "
                                     "(0: no cap). With a cap, results may depend on the machine's speed",
                         default=DEFAULT_TIME_CAP, min=0.0, max=MAX_TIME_CAP, precision=3, step=1,
                         unit='TIME_ABSOLUTE')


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


def _tolerance_text_get(self):
    return "%.3g" % self.tolerance


def _tolerance_text_set(self, text):
    """Typed tolerance: any float Python reads ("1e-7", "0.0000001"), clamped to the range of
    `tolerance`; text that is not a number leaves the value as it is (the field then shows it)."""
    try:
        value = float(text)
    except ValueError:
        return
    if value == value:  # not NaN
        self.tolerance = min(max(value, TOLERANCE_MIN), TOLERANCE_MAX)


def frame_range(scene, settings):
    """The (start, end) frames a bake or compare with these settings uses: the scene's range
    when use_scene_range, else the settings' own (the operators and the panel both ask here)."""
    if settings.use_scene_range:
        return scene.frame_start, scene.frame_end
    return settings.frame_start, settings.frame_end


class MareySettings(bpy.types.PropertyGroup):
    use_scene_range: BoolProperty(name="Scene Range",
                                  description="Bake and compare over the scene's frame range",
                                  default=True)
    frame_start: frame_start_prop()
    frame_end: frame_end_prop()
    step: step_prop()
    solver: solver_prop()
    tolerance: tolerance_prop()
    # The tolerance as the sidebar shows it: Blender's float fields show at most 6 decimals, so
    # the default 1e-7 would read 0.000000; this text field reads and writes `tolerance` in
    # scientific notation (the value itself stays in `tolerance`).
    tolerance_text: StringProperty(name="Tolerance",
                                   description="Position tolerance, as a fraction of the longest goal "
                                               "chain's length (e.g. 1e-7)",
                                   get=_tolerance_text_get, set=_tolerance_text_set)
    max_iterations: max_iterations_prop()
    restarts: restarts_prop()
    time_cap: time_cap_prop()
    prefer: prefer_prop()
    mute_constraints: mute_constraints_prop()
    keep_mode: keep_mode_prop()
    insert_keys: BoolProperty(name="Insert Keys",
                              description="Solve IK: also key the solved rotations at the current frame",
                              default=False)
    csv_path: StringProperty(name="CSV", description="Compare IK: write per-frame results to this file",
                             subtype='FILE_PATH', default="")


classes = (MareySettings,)
