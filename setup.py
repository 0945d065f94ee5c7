# SPDX-License-Identifier: GPL-3.0-or-later
"""Build marey's C core as the stable-ABI CPython extension ``_marey``, placed inside ``addon/``.

    /usr/bin/python3 setup.py build_ext --inplace

One ``_marey.abi3.so`` (Py_LIMITED_API 3.11) loads in every Blender whose Python is 3.11 or newer,
and in plain Python 3 with ``addon/`` on ``sys.path``.
"""
import glob
import os
import platform
import sys

from setuptools import Extension, setup

HERE = os.path.dirname(os.path.abspath(__file__))

# The core (pure C, csrc/*.c) and the binding (csrc/py/*.c, the only files that include Python.h).
# Globbed, so a new file of either needs no edit here; sorted, so builds are reproducible.
SOURCES = [path for pattern in ("csrc/*.c", "csrc/py/*.c")
           for path in sorted(glob.glob(pattern, root_dir=HERE))]

if sys.platform == "win32":
    extra_compile_args = ["/O2"]
else:
    # -ffp-contract=off: fused multiply-adds would make results depend on the compiler's
    # choice of instructions; the tests compare against oracles at tight tolerances.
    extra_compile_args = ["-std=c11", "-O2", "-Wall", "-Wextra", "-ffp-contract=off",
                          "-fvisibility=hidden"]

# Linux x86-64: bind libm's symbols to versions glibc 2.28 has, so the module loads where
# Blender's own builds do (manylinux_2_28); see csrc/platform/glibc_2_28.h.
if sys.platform.startswith("linux") and platform.machine() in ("x86_64", "AMD64"):
    extra_compile_args += ["-include", os.path.join(HERE, "csrc", "platform", "glibc_2_28.h")]

marey = Extension(
    "addon._marey",
    sources=SOURCES,
    include_dirs=["csrc", "csrc/py"],
    define_macros=[("Py_LIMITED_API", "0x030B0000")],
    py_limited_api=True,
    extra_compile_args=extra_compile_args,
    libraries=[] if sys.platform == "win32" else ["m"],
)

setup(
    name="marey",
    version="0.1.0",
    description="Exact, stable and fast kinematic animation for Blender: a C core and an add-on",
    license="GPL-3.0-or-later",
    ext_modules=[marey],
    packages=[],
    zip_safe=False,
)
