# SPDX-License-Identifier: GPL-3.0-or-later
"""Test helper: the command line that runs marey's CLI (addon/cli.py) in this test's Blender.

In a Blender binary (`blender -b`), the CLI is a --python script after `-b --factory-startup`;
with PyPI's bpy module (a plain Python, bpy.app.binary_path empty) it is run by this Python,
`python cli.py ...`, which imports bpy itself. BLENDER is the binary, or "" with the module.
"""
import os
import subprocess
import sys

import bpy

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CLI = os.path.join(REPO, "addon", "cli.py")
BLENDER = bpy.app.binary_path


def cli_command(args, cli=CLI):
    """The command running `cli` with `args` (the CLI's own arguments) in this Blender."""
    if BLENDER:
        return [BLENDER, "-b", "--factory-startup", "--python", cli, "--"] + list(args)
    return [sys.executable, cli] + list(args)


def run(args, cwd, timeout, cli=CLI):
    """Run it; returns the CompletedProcess (text stdout and stderr)."""
    return subprocess.run(cli_command(args, cli), cwd=cwd, stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True, timeout=timeout)
