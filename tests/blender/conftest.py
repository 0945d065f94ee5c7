# SPDX-License-Identifier: GPL-3.0-or-later
"""Fixtures of marey's Blender test layer (run by tests/blender/run.py inside ``blender -b``).

- ``clean_scene``: an empty factory scene for one test.
- ``marey_addon``: the add-on in ``addon/`` enabled as the module ``marey`` (whatever the
  folder is called on disk: it is linked as ``<tmp>/scripts/addons/marey`` and the temp
  ``scripts`` folder becomes the preferences' script directory, as a user install would be).
- ``bvh_dir``: ``../shared/data/bvh`` beside the repository (or ``$MAREY_BVH_DIR``); the test
  is skipped when it is absent (CI clones may not have it).
- ``rng``: a ``random.Random`` seeded per test from ``SEED`` and the test's name, so every
  random test is reproducible and independent of the order tests run in.
"""
import hashlib
import os
import random
import shutil
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
ADDON_DIR = os.path.join(REPO, "addon")
ADDON_MODULE = "marey"
SEED = 20261212

for _path in (ADDON_DIR, REPO):
    if _path not in sys.path:
        sys.path.insert(0, _path)

try:
    import bpy  # noqa: F401  (only present inside Blender)
except ImportError:
    # Run outside Blender (e.g. a plain `pytest tests`): nothing here can work, collect nothing.
    # The layer is run through tests/blender/run.py, which starts Blender.
    collect_ignore_glob = ["*"]
    bpy = None


@pytest.fixture
def rng(request):
    """A per-test seeded RNG: the seed mixes SEED with the test id, so reordering or selecting
    tests never changes any test's inputs."""
    digest = hashlib.sha256(f"{SEED}:{request.node.nodeid}".encode()).digest()
    return random.Random(int.from_bytes(digest[:8], "little"))


@pytest.fixture
def clean_scene():
    """An empty factory scene.

    ``read_homefile(use_empty=True, use_factory_startup=True)`` and not
    ``read_factory_settings``: the latter also resets the preferences, which disables every
    add-on that is not a factory default (ours included), while the former only replaces the
    data (checked with Blender 3.4)."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    return bpy.context.scene


@pytest.fixture(scope="session")
def _marey_scripts_dir(tmp_path_factory):
    """A scripts folder whose ``addons/marey`` is the repository's ``addon/`` folder."""
    scripts = tmp_path_factory.mktemp("scripts")
    addons = scripts / "addons"
    addons.mkdir()
    link = addons / ADDON_MODULE
    try:
        os.symlink(ADDON_DIR, link, target_is_directory=True)
    except OSError:  # a file system without symlinks: copy (the built module included)
        shutil.copytree(ADDON_DIR, link)
    return scripts


@pytest.fixture
def marey_addon(_marey_scripts_dir):
    """The add-on enabled as ``marey``; returns its module.

    Checked (and re-enabled if needed) for every test that asks, because a test that reloads
    the factory preferences disables it. Preferences are never saved (``-b`` plus
    ``use_preferences_save = False``), so nothing leaks into the user's Blender."""
    import addon_utils

    prefs = bpy.context.preferences
    prefs.use_preferences_save = False
    if prefs.filepaths.script_directory != str(_marey_scripts_dir):
        prefs.filepaths.script_directory = str(_marey_scripts_dir)
        bpy.utils.refresh_script_paths()
    addons = str(_marey_scripts_dir / "addons")
    if addons not in sys.path:  # refresh_script_paths adds it; keep the fixture independent of that
        sys.path.insert(0, addons)
    default, loaded = addon_utils.check(ADDON_MODULE)
    if not loaded:
        errors = []
        module = addon_utils.enable(ADDON_MODULE, default_set=True, handle_error=errors.append)
        if module is None or errors:
            pytest.fail(f"marey_addon: enabling the add-on '{ADDON_MODULE}' from {ADDON_DIR} failed: "
                        f"{errors[0] if errors else 'addon_utils.enable returned None'!r}")
    return sys.modules[ADDON_MODULE]


@pytest.fixture
def bvh_dir():
    """The shared BVH motion files, or a skip when they are not there."""
    path = os.environ.get("MAREY_BVH_DIR") or os.path.join(os.path.dirname(REPO), "shared", "data", "bvh")
    if not os.path.isdir(path):
        pytest.skip(f"no BVH data at {path} (set MAREY_BVH_DIR or put ../shared/data/bvh beside the repo)")
    return path
