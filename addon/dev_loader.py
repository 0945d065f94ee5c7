# SPDX-License-Identifier: GPL-3.0-or-later
"""The one way to load the add-on from the source tree: as the package `marey`, registered.

    import dev_loader            # with addon/ on sys.path (tests, benches, demo)
    marey = dev_loader.load()    # the package `marey` from this folder, its classes registered

Tests (tests/blender/conftest.py), benches (tests/bench/bench_common.py), the demo and the CLI
run from the source tree all call load(). It imports this folder under the name `marey`
(whatever the folder is called on disk: the add-on uses relative imports only) straight from its
files, with no link, no copy and no preference changed, and registers it as Blender's add-on
manager would (register()). Calling it again is cheap and re-registers only what was
unregistered. A development tool, like demo.py and package.py: package.py leaves it out of the
zip (an installed add-on is loaded by Blender).
"""
import atexit
import importlib.util
import os
import sys

ADDON_DIR = os.path.dirname(os.path.abspath(__file__))
PACKAGE = "marey"
# One operator whose registration says the add-on is registered (and by which package).
_PROBE = "MAREY_OT_bake_ik"


class LoaderError(RuntimeError):
    """Another `marey` is already loaded or registered in this Blender (message says which)."""


def _folder(module):
    return os.path.dirname(os.path.realpath(module.__file__))


class _Finder:
    """Finds the package PACKAGE in ADDON_DIR (on sys.meta_path): `import marey` and
    importlib.reload(marey) then work as for any package on sys.path, without a link named
    `marey` anywhere and without putting the repository on sys.path."""

    addon_dir = ADDON_DIR

    def find_spec(self, name, path=None, target=None):
        if name != PACKAGE:
            return None
        return importlib.util.spec_from_file_location(
            PACKAGE, os.path.join(ADDON_DIR, "__init__.py"), submodule_search_locations=[ADDON_DIR])


def _import():
    """The package `marey` from ADDON_DIR (imported now, or the one already loaded from here)."""
    module = sys.modules.get(PACKAGE)
    if module is not None and _folder(module) != os.path.realpath(ADDON_DIR):
        raise LoaderError("dev_loader: a package '%s' from %s is already loaded, not the one in %s"
                          % (PACKAGE, _folder(module), ADDON_DIR))
    # by attribute, not class: this file may be loaded twice under two names (cli.py's copy)
    if not any(getattr(f, "addon_dir", None) == ADDON_DIR for f in sys.meta_path):
        sys.meta_path.insert(0, _Finder())
    return importlib.import_module(PACKAGE)


def registered_package():
    """The name of the package whose marey operators are registered in Blender, or None."""
    import bpy
    cls = getattr(bpy.types, _PROBE, None)
    return cls.__module__.rpartition(".")[0] if cls is not None else None


def load(register=True):
    """Import the add-on from this folder as `marey` and (register=True) register it unless it
    is already; returns the package. LoaderError when another marey is loaded or registered."""
    module = _import()
    owner = registered_package()
    if owner is not None and owner != PACKAGE:
        raise LoaderError("dev_loader: marey's operators are already registered by '%s'; "
                          "disable that add-on first" % owner)
    if register and owner is None:
        module.register()
        import bpy
        if not bpy.app.binary_path:
            # PyPI's bpy module (no Blender binary): unregister before the interpreter ends, or
            # bpy 4.2 crashes in its own teardown with an add-on still registered (exit status
            # -11 after a run that succeeded). Re-registering the same function is a no-op.
            atexit.unregister(_unregister_at_exit)
            atexit.register(_unregister_at_exit)
    return module


def _unregister_at_exit():
    module = sys.modules.get(PACKAGE)
    if module is not None and registered_package() == PACKAGE:
        module.unregister()
