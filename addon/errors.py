# SPDX-License-Identifier: GPL-3.0-or-later
"""marey's one error class and the one `execute` of all its operators.

A MareyError is the user's problem (a rig, a goal, a setting, a file): its message is ready for an
operator report and says what to change. Everything else an operator raises is marey's problem
(a bug, or Blender refusing something marey should have checked first): it is reported as an
internal error, its traceback printed to the console (where a bug report can copy it), and the
operator is CANCELLED. Never a traceback dialog: Blender shows one for any exception that leaves
`execute`.
"""
import traceback


class MareyError(ValueError):
    """A problem of the user's input, with a message ready for an operator report.

    A ValueError so that callers of the add-on's functions (scripts, the CLI, tests) that expect
    the usual Python exception for bad input still catch it."""


def operator_name(op):
    """'marey.bake_ik', as users call it (a registered instance's bl_idname reads
    'MAREY_OT_bake_ik')."""
    prefix, sep, name = op.bl_idname.partition("_OT_")
    return prefix.lower() + "." + name if sep else op.bl_idname


class ReportingOperator:
    """Mixin for every marey operator: `execute` runs `self.run(context)` and turns exceptions
    into reports (see the module docstring). Subclasses implement run() and return its set."""

    def execute(self, context):
        name = operator_name(self)
        try:
            return self.run(context)
        except MareyError as err:
            self.report({'ERROR'}, "%s: %s" % (name, err))
        except Exception as err:  # noqa: BLE001 -- the one place that may catch everything
            traceback.print_exc()
            self.report({'ERROR'}, "%s: internal error: %s: %s (traceback in the console)"
                        % (name, type(err).__name__, err))
        return {'CANCELLED'}
