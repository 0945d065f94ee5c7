# SPDX-License-Identifier: GPL-3.0-or-later
"""Fixtures of marey's Blender test layer (run by tests/blender/run.py inside ``blender -b``).

- ``clean_scene``: an empty factory scene for one test.
- ``marey_addon``: the add-on in ``addon/`` loaded as the package ``marey`` and registered
  (addon/dev_loader.py; whatever the folder is called on disk).
- ``bvh_dir``: ``../shared/data/bvh`` beside the repository (or ``$MAREY_BVH_DIR``); the test
  is skipped when it is absent (CI clones may not have it).
- ``rng``: a ``random.Random`` seeded per test from ``SEED`` and the test's name, so every
  random test is reproducible and independent of the order tests run in.
"""
import hashlib
import os
import random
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


@pytest.fixture
def marey_addon():
    """The add-on loaded as ``marey`` and registered (addon/dev_loader.py, the one loader of
    tests, benches and the demo); returns its package. Checked for every test that asks (a test
    may unregister it)."""
    import dev_loader
    return dev_loader.load()


@pytest.fixture
def bvh_dir():
    """The shared BVH motion files, or a skip when they are not there."""
    path = os.environ.get("MAREY_BVH_DIR") or os.path.join(os.path.dirname(REPO), "shared", "data", "bvh")
    if not os.path.isdir(path):
        pytest.skip(f"no BVH data at {path} (set MAREY_BVH_DIR or put ../shared/data/bvh beside the repo)")
    return path
