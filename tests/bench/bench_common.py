# SPDX-License-Identifier: GPL-3.0-or-later
"""Scene helpers shared by the Blender benchmarks (bench_bake.py, bench_curves.py): the
repository's add-on registered in this Blender, an empty scene, an armature, an empty."""
import os
import sys

import bpy

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def load_addon():
    """The repository's add-on as the package `marey`, registered (addon/dev_loader.py)."""
    addon_dir = os.path.join(REPO, "addon")
    if addon_dir not in sys.path:
        sys.path.insert(0, addon_dir)
    import dev_loader
    return dev_loader.load()


def fresh():
    """An empty scene (factory settings), as each timed run starts from."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)


def new_armature(name):
    """An armature object without bones, linked to the scene, active and selected."""
    arm = bpy.data.armatures.new(name)
    obj = bpy.data.objects.new(name, arm)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    return obj


def add_empty(name, loc=(0.0, 0.0, 0.0)):
    """An empty object at `loc`, linked to the scene."""
    e = bpy.data.objects.new(name, None)
    bpy.context.scene.collection.objects.link(e)
    e.location = loc
    return e


def run_script(main):
    """Run a benchmark's main() as a Blender script: Blender exits 0 after a --python script
    even when it raised, so a failure is printed and turned into exit status 1 here."""
    try:
        code = main()
    except Exception:
        import traceback
        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.exit(code)
