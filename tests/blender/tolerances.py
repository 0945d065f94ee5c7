# SPDX-License-Identifier: GPL-3.0-or-later
"""Tolerances shared by the Blender-layer tests, each with its reason (imported by the test
modules: pytest puts this folder on sys.path)."""

# float32 machine epsilon (~1.19e-7): Blender stores and computes poses, keys and mathutils
# values in float32, so comparisons against Blender scale with it.
FLT_EPS = 2.0 ** -23

# Issue #4's bound for a baked/solved IK pose: the tip's distance to its target, relative to the
# chain's length. marey solves in float64 to tol 1e-5 (addon/_marey.pyi), and the float32 storage
# of the keys moves a unit chain's tip by ~1e-7, far under it.
TIP_REL_TOL = 1e-5

# An independent check of a SLERP rebake (quat_oracle.slerp_deviation) differs from the rebake's
# own measurement by float32 arithmetic and sampling only: Blender's fcurve.evaluate and
# mathutils' Quaternion.slerp both compute in float32 (~1e-7 rad each for unit quaternions), the
# rebake measured in float64 on the float32-stored keys, and at its 16 samples per segment where
# the check uses 63 (the bump between samples: under 1 % of the error, rebake.SLERP_SAMPLES).
# Measured: 2.1667e-5 rad against the rebake's own 2.1334e-5 (3.3e-7 apart) in
# test_rebake_operator.py. 1e-6 rad (6e-5 degree) covers that with room and is 50x below the
# 0.003-degree tolerance it is added to there.
SLERP_F32_SLACK = 1e-6

# "Within a few degrees" (issue #4). Where the answer is unique, marey and Blender's IK differ
# only by where Blender's iterations stop (its own tolerance: its tips miss by ~1e-3 of the
# chain). Measured (Blender 3.4.1): the chain plane beyond Blender's own pole miss 0.0037 deg
# (the pole test, both prefer modes) and 0.0048 deg (test_bake_fields' pole angles); the torso's
# bone rotations 0.0084 deg. 0.05 deg leaves ~6x room over the worst of those.
PLANE_TOL_DEG = 0.05
