# SPDX-License-Identifier: GPL-3.0-or-later
"""Type stub and reference of ``_marey``, marey's C core as a CPython module.

Conventions (the same as csrc/marey.h): double precision; quaternions (w, x, y, z); radians;
3x3 matrices given and returned as 3 rows, 4x4 as 4 rows (mathutils' layout: row-major, acting
on column vectors); Euler orders mean what they mean in mathutils ('XYZ' is Rz*Ry*Rx), and Euler
angles are stored as Blender stores them: by axis (x, y, z) for the six Tait-Bryan orders, exactly
as mathutils.Euler(angles, order) and pose_bone.rotation_euler, (first, middle, last) for the six
proper orders ('ZYZ' ...), which have no axis order.

Scalar functions take any sequence of floats (tuple, list, array, numpy row, mathutils.Vector /
Quaternion / Matrix; items may be anything with ``__float__``) and return tuples. A 3x3 matrix is
3 rows of 3 numbers; 9 flat numbers are refused (ambiguous between row- and column-major; flat
data belongs to the batch functions, whose layout is row-major, 9 numbers per matrix).
Every number must be finite. Arguments may be given by keyword, with the names below.

Batch functions take C-contiguous float64 buffers (``array('d')``, ``memoryview``, numpy float64
arrays) whose length must be a multiple of the per-element size; a multi-dimensional buffer must
be laid out by elements ((n, 4), (n, 3, 3), or whole rows per element), so a transposed (4, n)
array is refused rather than misread. They write into an optional ``out`` buffer (writable,
float64, exactly the result's length; returned as is) or a new ``array('d')``, and release the
GIL around their loops. The whole input is validated before anything is written: on error
``out`` is untouched. ``out`` may not overlap an input, except where in-place use is
documented. Zero elements give an empty result.

Bad input raises ``TypeError`` (wrong types: not a sequence, not a number, not a float64 buffer,
a read-only ``out``) or ``ValueError`` (wrong values: NaN/inf, wrong lengths, zero quaternion or
axis, a quaternion that must be unit and is not (|q| - 1 > 1e-5), a matrix that is not a
rotation (orthonormal within 1e-5, det > 0), unknown order or kind, singular constraints,
non-increasing times, non-contiguous buffers); every message starts with the function's name,
e.g. ``"slerp(): q0 must have 4 components, not 3"``; batch errors name the bad element:
``"slerp_batch(): input contains NaN or infinity: at element 17 of q0, q1, t"``. Never a crash.

Contract: this stub is the agreement between the C core, the add-on and the tests. Change a
signature here first, then in the code.
"""
from typing import Any, Optional, Sequence, Tuple, Union
from array import array

Vec3 = Tuple[float, float, float]
Quat = Tuple[float, float, float, float]          # (w, x, y, z)
Mat3 = Tuple[Vec3, Vec3, Vec3]                     # 3 rows
Mat4 = Tuple[Tuple[float, float, float, float], ...]  # 4 rows
Buffer = Any                                        # C-contiguous float64 buffer
Matrix3 = Sequence[Sequence[float]]                 # 3 rows of 3 numbers

# ('XYZ', 'XZY', 'YXZ', 'YZX', 'ZXY', 'ZYX', 'XYX', 'XZX', 'YXY', 'YZY', 'ZXZ', 'ZYZ'): the six
# Tait-Bryan orders in Blender's rotation_mode order, then the six proper orders. Order names are
# case-sensitive, as in mathutils.
EULER_ORDERS: Tuple[str, ...]

__version__: str

# --- quaternions -------------------------------------------------------------------------
# The product a b = [sa sb - va.vb, sa vb + sb va + va x vb]: as rotations, b first, then a.
# Any quaternions (unit not required).
def quat_mul(a: Sequence[float], b: Sequence[float]) -> Quat: ...
def quat_conjugate(q: Sequence[float]) -> Quat: ...      # (w, -x, -y, -z)
def quat_inverse(q: Sequence[float]) -> Quat: ...        # q* / |q|^2; ValueError for a zero q
def quat_norm(q: Sequence[float]) -> float: ...
def quat_dot(a: Sequence[float], b: Sequence[float]) -> float: ...
def quat_normalize(q: Sequence[float]) -> Quat: ...      # q / |q|; ValueError for |q| < 1e-100
def quat_rotate(q: Sequence[float], v: Sequence[float]) -> Vec3: ...  # q v q^-1, q unit
def quat_to_matrix(q: Sequence[float]) -> Mat3: ...      # q unit
# The unit quaternion of a rotation matrix, w >= 0 (for w == 0 the first nonzero of x, y, z is
# positive); exact near 180 degrees (Shepperd's method).
def matrix_to_quat(m: Matrix3) -> Quat: ...
# The general exponential of q = (w, v): e^w (cos|v|, sin|v| v/|v|); any finite q (ValueError if
# e^w overflows).
def quat_exp(q: Sequence[float]) -> Quat: ...
# log of a unit q = (cos phi, sin phi n): (0, phi n), phi = atan2(|v|, w) in [0, pi], the HALF
# rotation angle (q and -q have different logs). exp(log q) == q.
def quat_log(q: Sequence[float]) -> Quat: ...
def quat_pow(q: Sequence[float], t: float) -> Quat: ...  # exp(t log q), q unit, any finite t
# The rotation angle between unit a and b, in [0, pi] (q and -q are the same rotation: 0).
def quat_angle(a: Sequence[float], b: Sequence[float]) -> float: ...

# --- axis-angle and the exponential map -------------------------------------------------
# An axis need not be unit (it is normalized); a zero axis is a ValueError. Angles in radians.
def axis_angle_to_quat(axis: Sequence[float], angle: float) -> Quat: ...  # (cos a/2, sin a/2 n)
# Unit q -> (unit axis, angle in [0, pi]); q and -q give the same answer. The identity gives
# ((0, 1, 0), 0), as Blender's quat_to_axis_angle.
def quat_to_axis_angle(q: Sequence[float]) -> Tuple[Vec3, float]: ...
# cos I + sin [n]x + (1-cos) n n^T
def axis_angle_to_matrix(axis: Sequence[float], angle: float) -> Mat3: ...
# Rotation matrix -> (unit axis, angle in [0, pi]); identity -> ((0, 1, 0), 0); at pi the axis
# has its first nonzero component positive.
def matrix_to_axis_angle(m: Matrix3) -> Tuple[Vec3, float]: ...
def rotvec_to_matrix(v: Sequence[float]) -> Mat3: ...    # exp([v]x), v = theta*n; v = 0 -> I
def matrix_to_rotvec(m: Matrix3) -> Vec3: ...            # log: theta*n, |v| in [0, pi]
def rotvec_to_quat(v: Sequence[float]) -> Quat: ...      # (cos |v|/2, sin |v|/2 v/|v|)
def quat_to_rotvec(q: Sequence[float]) -> Vec3: ...      # q unit -> theta*n, |v| in [0, pi]
# Rodrigues: cos(a) v + sin(a) n x v + (1 - cos(a)) (n.v) n, n = axis/|axis|.
def rodrigues(axis: Sequence[float], angle: float, v: Sequence[float]) -> Vec3: ...

# --- Euler angles (12 orders) -----------------------------------------------------------
# The rotation about the first letter is applied first. Angles are stored as Blender stores them
# (every function here, compat and the batches too): Tait-Bryan orders by axis, (x, y, z),
# whatever the order, so pb.rotation_euler passes unchanged: 'ZXY' (x, y, z) = Ry(y) Rx(x) Rz(z),
# as mathutils.Euler((x, y, z), 'ZXY'); proper orders as (first, middle, last): 'ZYZ' (a, b, c) =
# Rz(c) Ry(b) Rz(a). Below, (a, b, c) are the first, middle and last letters' angles ('ZXY': a is
# the stored z, b the stored x, c the stored y). scipy's *extrinsic* (lowercase) convention takes
# them in that letter order: Rotation.from_euler('zxy', (a, b, c)).
def euler_to_matrix(angles: Sequence[float], order: str = "XYZ") -> Mat3: ...
# The rotation has two branches, (a, b, c) and (a+pi, pi-b, c+pi) (Tait-Bryan) or
# (a+pi, -b, c+pi) (proper), every angle up to multiples of 2 pi. Without compat, as mathutils'
# to_euler(order): both branches with every angle in [-pi, pi], the one with the smaller
# |a| + |b| + |c| (so b may leave [-pi/2, pi/2]); in gimbal lock c = 0 and a carries the whole
# sum/difference, as Blender. With compat (a previous triple): among all triples giving the
# rotation, the one closest to compat in the sum of absolute differences, as mathutils'
# to_euler(order, compat) (in lock the determined combination is split evenly from compat).
# m must be a rotation (ValueError otherwise).
def matrix_to_euler(m: Matrix3, order: str = "XYZ",
                    compat: Optional[Sequence[float]] = None) -> Vec3: ...
# same sign as mathutils
def euler_to_quat(angles: Sequence[float], order: str = "XYZ") -> Quat: ...
# q unit; as matrix_to_euler
def quat_to_euler(q: Sequence[float], order: str = "XYZ",
                  compat: Optional[Sequence[float]] = None) -> Vec3: ...
# Same as matrix_to_euler, plus whether the matrix is in gimbal lock for that order (the middle
# angle within 1e-9 of +-pi/2 for Tait-Bryan, of 0 or pi for proper orders, measured as
# |cos b| resp. |sin b|): there the first and last angles are not unique and only their sum (or
# difference) is determined.
def matrix_to_euler_info(m: Matrix3, order: str = "XYZ",
                         compat: Optional[Sequence[float]] = None) -> Tuple[Vec3, bool]: ...
def quat_to_euler_info(q: Sequence[float], order: str = "XYZ",
                       compat: Optional[Sequence[float]] = None) -> Tuple[Vec3, bool]: ...
# The triple closest to compat (both branches, 2 pi shifts) describing the same rotation as
# angles. (mathutils' Euler.make_compatible only shifts by 2 pi; this also switches branch.)
def euler_compatible(angles: Sequence[float], order: str, compat: Sequence[float]) -> Vec3: ...

# --- interpolation ---------------------------------------------------------------------
# Quaternion inputs must be unit. shortest=True (the default) flips q1 to -q1 when q0.q1 < 0,
# so the path goes the short way round. t may lie outside [0, 1] (extrapolation).
# (1 - t) a + t b for two sequences of one length >= 1.
def lerp(a: Sequence[float], b: Sequence[float], t: float) -> Tuple[float, ...]: ...
# Normalized lerp; ValueError if the chord passes through 0 (q1 = -q0, t = 1/2, shortest=False).
def nlerp(q0: Sequence[float], q1: Sequence[float], t: float, shortest: bool = True) -> Quat: ...
# (sin((1-t)W) q0 + sin(tW) q1) / sin W, W the angle between q0 and q1; normalized lerp below
# W = 1e-6 (MR_SLERP_EPS). Constant angular speed: |dq/dt| = W, the rotation turns at 2W.
# shortest=False with q1 = -q0 has no unique great circle: ValueError.
def slerp(q0: Sequence[float], q1: Sequence[float], t: float, shortest: bool = True) -> Quat: ...
# The same curve as slerp, computed as (q1 q0^-1)^t q0 (the seed's first form).
def slerp_pow(q0: Sequence[float], q1: Sequence[float], t: float,
              shortest: bool = True) -> Quat: ...
# Shoemake's squad: slerp(slerp(q0, q1, t), slerp(a, b, t), 2t(1-t)) after a sign chain (q1 and a
# flipped to q0's hemisphere, b to q1's), so any input may be negated (the same rotation results)
# and exactly opposite keys (q1 = -q0) are fine. ValueError only if the two inner slerps are
# exactly opposite (controls about a half turn from their keys).
def squad(q0: Sequence[float], a: Sequence[float], b: Sequence[float], q1: Sequence[float],
          t: float) -> Quat: ...
# Squad's inner control point at q: q exp(-(log(q^-1 q_next) + log(q^-1 q_prev))/4), q_prev and
# q_next first flipped to q's hemisphere.
def squad_control(q_prev: Sequence[float], q: Sequence[float], q_next: Sequence[float]) -> Quat: ...
# The Hermite cubic with p(0) = p0, p'(0) = m0, p(1) = p1, p'(1) = m1: tangents per unit u.
def hermite(p0: float, m0: float, p1: float, m1: float, u: float) -> float: ...
def hermite_derivative(p0: float, m0: float, p1: float, m1: float, u: float) -> float: ...  # d/du
# Four constraints (u_i, derivative order 0..3, value) -> (a0, a1, a2, a3) of p(u) = sum a_n u^n
# (the seed's A^t Q = B^t, solved by Gaussian elimination with partial pivoting). A singular set
# (e.g. two value constraints at the same u, or four on the third derivative) raises ValueError.
def cubic_from_constraints(
        constraints: Sequence[Tuple[float, int, float]]) -> Tuple[float, float, float, float]: ...
# Tangents per unit time for keys (times strictly increasing, len >= 1):
# 'finite' the mean of the two one-sided slopes, 'catmull_rom' (p_{i+1} - p_{i-1})/(t_{i+1} -
# t_{i-1}), 'cardinal' (1 - tension) times Catmull-Rom; at both ends the one-sided slope (times
# (1 - tension) for cardinal); one key gives 0.
def tangents(times: Sequence[float], values: Sequence[float], kind: str = "catmull_rom",
             tension: float = 0.0) -> Tuple[float, ...]: ...
# A Hermite segment (tangents m0, m1 per unit time, t1 > t0) as Bezier control points
# (Blender's F-curve handles p0 + m0*dt/3, p1 - m1*dt/3):
# returns ((t0, p0), (t0+dt/3, p0+m0*dt/3), (t1-dt/3, p1-m1*dt/3), (t1, p1)).
def hermite_to_bezier(t0: float, p0: float, m0: float, t1: float, p1: float,
                      m1: float) -> Tuple[Tuple[float, float], ...]: ...

# --- batches (buffers of float64) --------------------------------------------------------
# Errors name the element: "...: at element i of <argument>".
# n*4, n*4, n -> n*4, shortest; out may be q0 or q1 (in place)
def slerp_batch(q0: Buffer, q1: Buffer, t: Buffer, out: Optional[Buffer] = None) -> Buffer: ...
# n*3 -> n*4 (not sign-continuous)
def euler_to_quat_batch(angles: Buffer, order: str = "XYZ",
                        out: Optional[Buffer] = None) -> Buffer: ...
# n*4 -> n*3; element 0 compatible with compat (plain if None), element i with element i-1
def quat_to_euler_batch(q: Buffer, order: str = "XYZ", out: Optional[Buffer] = None,
                        compat: Optional[Sequence[float]] = None) -> Buffer: ...
# n*4 unit -> n*9 row-major
def quat_to_matrix_batch(q: Buffer, out: Optional[Buffer] = None) -> Buffer: ...
# n*9 rotations -> n*4 (w >= 0)
def matrix_to_quat_batch(m: Buffer, out: Optional[Buffer] = None) -> Buffer: ...
# A keyed scalar track (times strictly increasing, n >= 1) as the C1 piecewise Hermite curve with
# tangents(times, values, kind, tension), evaluated at every time of `at` (any order) -> len(at)
# numbers; constant (clamped) outside [times[0], times[-1]], as Blender's default extrapolation.
def track_eval(times: Buffer, values: Buffer, at: Buffer, kind: str = "catmull_rom",
               tension: float = 0.0, out: Optional[Buffer] = None) -> Buffer: ...
# A quaternion track (unit keys n*4 at strictly increasing times n) through a C1-in-time spline
# (squad with non-uniform Catmull-Rom angular velocities at the keys), evaluated at `at` ->
# len(at)*4 unit quaternions; clamped outside the keys. Pass sign-continuous keys
# (quat_make_continuous) for a sign-continuous output.
def quat_track_eval(times: Buffer, quats: Buffer, at: Buffer,
                    out: Optional[Buffer] = None) -> Buffer: ...
# n*4 finite nonzero quaternions made sign-continuous: out_0 = q_0, out_i = -q_i whenever
# q_i . out_{i-1} < 0. out may be q itself (in place).
def quat_make_continuous(q: Buffer, out: Optional[Buffer] = None) -> Buffer: ...
# n*4 products a_i b_i (b first, then a, as quat_mul), a_i / b_i conjugated first when asked;
# a or b may be one quaternion (4 numbers), used for every element (a constant against a track).
# Any finite quaternions. The retarget's inverse FK (addon/retarget_solve.py).
def quat_mul_batch(a: Buffer, b: Buffer, out: Optional[Buffer] = None, conjugate_a: bool = False,
                   conjugate_b: bool = False) -> Buffer: ...
# n*3 vectors q_i v_i q_i^-1, q unit; either q or v may be one element, used for every element.
def quat_rotate_batch(q: Buffer, v: Buffer, out: Optional[Buffer] = None) -> Buffer: ...
# Euler track (n*3) -> n*4 sign-continuous quaternions (euler_to_quat_batch, then
# quat_make_continuous).
def euler_track_to_quat(angles: Buffer, order: str = "XYZ",
                        out: Optional[Buffer] = None) -> Buffer: ...
# Quaternion track (n*4) -> Euler track (n*3) without 2 pi jumps or branch flips: frame 0
# compatible with compat (plain if None), frame i with frame i-1 (same as quat_to_euler_batch).
def quat_track_to_euler(q: Buffer, order: str = "XYZ", out: Optional[Buffer] = None,
                        compat: Optional[Sequence[float]] = None) -> Buffer: ...

# --- Tracks as Blender stores and evaluates them (csrc/track.h; the add-on's bone_rotation.py) ---
# Inputs are flat float64 buffers (n rows); results new array('d'). Errors name the row.
# n*4 quaternion channel values (any length) -> unit quaternions as Blender's pose evaluation
# reads them: a row that is zero in float32 is (0, 1, 0, 0), a half turn about X (normalize_qt).
def pose_quat_normalize(q: Buffer) -> Buffer: ...
# n*4 Blender axis-angle rows (angle, x, y, z) -> unit quaternions; an axis of float squared
# length <= 1e-35 is the identity (axis_angle_to_mat3).
def axis_angle_track_to_quat(aa: Buffer) -> Buffer: ...
# n*4 unit quaternions -> n*4 axis-angle rows without jumps: each row the representative
# ((t, a), (-t, -a), (t + 2 pi k, a)) closest to the previous row, the first to seed if given.
def quat_track_to_axis_angle(q: Buffer, seed: Optional[Sequence[float]] = None) -> Buffer: ...
# n*4 unit quaternions -> n*3 compatible Euler triples (by axis, as quat_track_to_euler); a
# Tait-Bryan frame within TRACK_GIMBAL_SNAP rad of gimbal lock is set exactly into it, its outer
# angles split from the previous frame's.
def quat_track_to_euler_snap(q: Buffer, order: str,
                             compat: Optional[Sequence[float]] = None) -> Buffer: ...
# Keys (frames strictly increasing, unit quaternions) plus midpoints until LINEAR curves of target
# ('QUATERNION' or an Euler order), rounded to float32, follow slerp between the keys within
# tolerance rad at `samples` interior points per segment; segments of 2 * min_segment frames or
# less are not split. Returns (frames, quats, max_error, unmet segments).
def slerp_refine(frames: Buffer, quats: Buffer, target: str, tolerance: float,
                 min_segment: float, samples: int,
                 compat: Optional[Sequence[float]] = None) -> Tuple[Buffer, Buffer, float, int]: ...
# n frames -> sorted, each kept when at least eps (>= 0) after the last kept one.
def merge_frames(frames: Buffer, eps: float) -> Buffer: ...
TRACK_GIMBAL_SNAP: float  # 5e-7 rad

# =========================================================================================
# Skeletons, FK and IK (issue #3). Blender's conventions throughout.
# =========================================================================================
# A *pose* is the basis of every bone, as Blender stores it on pose bones, packed as
# n_bones x 10 float64: location (3), rotation quaternion (4, w x y z), scale (3).
# Bones in other rotation modes are converted to quaternions by the caller (add-on) first.
# All positions, matrices and targets are in *armature space* (the object's local space), like
# pose_bone.matrix and bone.matrix_local; the add-on converts world-space targets.

POSE_STRIDE: int      # 10
TARGET_STRIDE: int    # 10: position (3), orientation quaternion (4), pole position (3)
STATS_STRIDE: int     # 5: per frame of IK.solve_frames: converged (0/1), iterations, position
                      # error, orientation error (rad), the frame's solve time (seconds, monotonic)

SOLVERS: Tuple[str, ...]   # ('pinv', 'dls', 'sdls', 'transpose', 'ccd')
INHERIT_SCALE: Tuple[str, ...]  # ('FULL', 'FIX_SHEAR', 'ALIGNED', 'AVERAGE', 'NONE', 'NONE_LEGACY')
JOINT_KINDS: Tuple[str, ...]    # ('fixed', 'spherical', 'revolute', 'prismatic')   [added by SKB]
LIMIT_MODELS: Tuple[str, ...]   # ('blender', 'box')                                [added by SKB]


class Skeleton:
    """A bone tree built once from arrays and solved many times. Allocates nothing per solve.

    parents:   n ints, -1 for roots; every parent index is smaller than its child's.
    rest:      n*16 float64: each bone's rest matrix in armature space, row-major 4x4
               (Blender's bone.matrix_local). Must be rigid (orthonormal 3x3, no scale).
    lengths:   n floats > 0: bone lengths; the tail is head + length * the bone's local Y.
               A zero-length bone is a ValueError (Blender cannot have one either).
    connected, inherit_rotation, local_location: n bools (Blender's use_connect,
               use_inherit_rotation, use_local_location); defaults False, True, True.
    inherit_scale: n names from INHERIT_SCALE (Blender's inherit_scale); default 'FULL'.
    names:     optional n strings, used in error messages.

    Every bone starts as a 'fixed' joint; set_joint() makes it solvable.

    Errors: parents not before children, zero/negative/NaN lengths, a non-rigid or non-finite
    rest matrix, wrong counts, unknown inherit_scale names -> ValueError "Skeleton(): ...";
    wrong types -> TypeError. Messages name the bone (and its name when `names` is given).

    IK: ik(goals, **options) builds the workspace of one goal set once and returns it as an IK
    object (below), solved many times with IK.solve() / IK.solve_frames().

    A Skeleton never changes shape while one of its methods runs, nor while an IK built on it
    runs: __init__ (re-initialisation) and set_joint() raise RuntimeError when called meanwhile
    (from another thread, or from a callback such as an argument's __float__ or __index__).
    fk_batch() and IK.solve_frames() release the GIL; other threads may use the same Skeleton's
    reading methods meanwhile.
    """
    n_bones: int
    n_dofs: int
    names: Optional[Tuple[str, ...]]   # as given to the constructor, or None       [added by SKB]

    def __init__(self, parents: Sequence[int], rest: Buffer, lengths: Sequence[float], *,
                 connected: Optional[Sequence[bool]] = None,
                 inherit_rotation: Optional[Sequence[bool]] = None,
                 inherit_scale: Optional[Sequence[str]] = None,
                 local_location: Optional[Sequence[bool]] = None,
                 names: Optional[Sequence[str]] = None) -> None: ...

    # kind: 'spherical' (3 rotational DOFs: small local rotations about the bone's own X, Y, Z,
    #        applied to its basis quaternion; any axis lockable, Blender's lock_ik_x/y/z),
    #       'revolute' (1 DOF: rotation about `axis`, in the bone's local frame),
    #       'prismatic' (1 DOF: translation along `axis`, bone-local; written to location),
    #       'fixed' (no DOF).
    # limits: for spherical, ((xmin, xmax) or None, (ymin, ymax) or None, (zmin, zmax) or None),
    #         radians, Blender's model (limit_model='blender': X and Z limit the swing, as an
    #         ellipse when both are set; Y limits the twist) or per-DOF boxes on the bone's
    #         rotation angles relative to rest (limit_model='box'). For revolute/prismatic a single
    #         (min, max). min > max is a ValueError.
    #         [SKB] 'box' bounds the components of the basis rotation vector log(q) (ik.c).
    # stiffness: per DOF in [0, 1) (Blender's ik_stiffness_x/y/z), a weight: 0 moves freely.
    #            [SKB] revolute/prismatic take one number or a sequence whose first item is used.
    # stretch: in [0, 1] (Blender's ik_stretch): adds a prismatic DOF scaling the bone along Y
    #          (written to scale, Blender-style), 0 = none.
    def set_joint(self, bone: int, kind: str = "spherical", *, axis: Sequence[float] = (0.0, 0.0, 1.0),
                  lock: Sequence[bool] = (False, False, False),
                  limits: Any = None, limit_model: str = "blender",
                  stiffness: Sequence[float] = (0.0, 0.0, 0.0), stretch: float = 0.0) -> None: ...

    # DOF layout: one tuple per DOF (bone, kind, local axis index or -1), in Jacobian column order.
    # kind is 'spherical' (axis 0..2), 'revolute' / 'prismatic' (axis -1) or 'stretch' (axis 3).
    def dofs(self) -> Tuple[Tuple[int, str, int], ...]: ...

    # A pose with every bone at rest (location 0, quaternion identity, scale 1).
    def rest_pose(self) -> array: ...

    # FK: each bone's pose matrix in armature space (Blender's pose_bone.matrix), n*16,
    # for one pose (n*10). heads/tails: n*3 each.
    def fk(self, pose: Buffer, out: Optional[Buffer] = None) -> Buffer: ...
    def tails(self, pose: Buffer, out: Optional[Buffer] = None) -> Buffer: ...
    def heads(self, pose: Buffer, out: Optional[Buffer] = None) -> Buffer: ...
    # Batch FK: poses N*n*10 -> N*n*16, GIL released. Every pose is checked before any is
    # computed: on a bad pose ValueError names it (poses[k], the bone) and `out` is untouched.
    def fk_batch(self, poses: Buffer, out: Optional[Buffer] = None) -> Buffer: ...

    # Analytic Jacobian of the effectors (bone indices; the tail if tail else the head) with
    # respect to every DOF, rows 3 per effector (positions) or 6 (position then orientation,
    # angular velocity in armature space) if orientation; returned row-major, rows x n_dofs.
    # DOFs are local rotations applied on the right of the current basis: basis' = basis * exp(d)
    # (see dofs()); prismatic DOFs move along their axis.
    def jacobian(self, pose: Buffer, effectors: Sequence[int], *, tail: bool = True,
                 orientation: bool = False, out: Optional[Buffer] = None) -> Buffer: ...

    # The IK workspace of one goal set, built once (see IK). goals: a sequence of dicts:
    #   bone (int, required), tail (bool, True: the tail reaches the target, else the head),
    #   chain (int, 0 = up to the root, else that many bones from `bone` up, as Blender's
    #   chain_count), weight (float > 0, default 1), rotation (bool, False: also match the
    #   orientation), orient_weight (float >= 0, default 1; 0: the orientation has no say),
    #   pole (bool, False), pole_angle (float rad, 0), stretch (bool, True: honour the bones'
    #   stretch), influence (float in [0, 1], default 1), point ((x, y, z): the effector is this
    #   bone-local point of `bone`, overriding tail).
    # Only DOFs of bones in some goal's chain move. Chains that share bones are solved together.
    # options: the IK's default options (any of IK_OPTIONS below); an option given to
    # solve()/solve_frames() overrides it for that call.
    # Errors: a missing 'bone', an unknown key (ValueError naming it: "Skeleton.ik(): goal 1:
    # unknown key 'bnoe'"), a value the core refuses (ValueError naming the goal and key), a chain
    # with no free DOF (ValueError), a goal that is not a dict (TypeError).
    def ik(self, goals: Sequence[dict], **options: Any) -> "IK": ...


# The keyword options of Skeleton.ik(), IK.solve() and IK.solve_frames(), and what the C core
# (mr_ik_opts, csrc/ik.h) accepts. An option not given keeps the IK's value, which is the C
# default (mr_ik_opts_default(): see IK.options) unless given to Skeleton.ik(). The binding only
# converts types; the core validates, and a value it refuses is a ValueError naming the option.
#   method: str        one of SOLVERS (default 'sdls')
#   tol: float         convergence: max over goals of |effector - target|, armature units, > 0
#   tol_orient: float  convergence of orientation goals, rad; <= 0: the same as tol
#   max_iter: int      iterations per attempt, >= 0
#   max_step: float    largest step of a rotational DOF per iteration, rad, > 0
#   prefer: None, 'none', 'rest', 'previous' or a pose buffer (n*10): what the secondary task
#                      pulls towards in the null space (h = J+ E + (J+ J - I) C, C = prefer_weight
#                      (Theta - Theta_pref)). 'previous' is the starting pose in solve() and the
#                      previous frame's solution in solve_frames() (temporal coherence).
#   prefer_weight: float  >= 0
#   damping: float     dls: the starting damping (mr_ik_opts.lambda), > 0
#   gamma_max: float   sdls: largest joint change per singular direction, rad, > 0
#   line_search: bool  pinv/dls/sdls: halve a step that increases the error
#   restarts: int      random restarts within the limits while not converged, >= 0
#   seed: int          in [0, 2**64): the restarts' PRNG seed (deterministic)
#   time_cap: float    seconds per solve, >= 0 (0: none); results then depend on timing
#   analytic: bool     two-bone goals (IK.analytic_goals) in closed form, Blender's pole
#                      semantics, from each frame's base pose (default True), else iterative
IK_OPTIONS: Tuple[str, ...]   # the names above, in this order


class IK:
    """The IK workspace (mr_ik) of one Skeleton and one goal set: made by Skeleton.ik(goals,
    **options), built once, solved many times without allocating in the core.

    It keeps its Skeleton alive. If that Skeleton is re-initialised or a joint changes after the
    IK was built, the IK's methods raise RuntimeError (build a new one with Skeleton.ik()). One
    IK runs one solve at a time: a second solve()/solve_frames() on the same IK while one runs
    (another thread, a callback) raises RuntimeError; use one IK per thread.
    """
    skeleton: Skeleton
    n_goals: int
    active_dofs: Tuple[int, ...]   # the skeleton DOFs (indices into Skeleton.dofs()) that move
    analytic_goals: Tuple[int, ...]  # goals solved in closed form (() when analytic is off)
    options: dict                  # this IK's options (C defaults + those given to ik());
                                   # prefer is None, 'none', 'rest', 'previous' or 'pose'

    # One frame. targets: n_goals*10 float64: per goal position (3), orientation quaternion
    # (4, unit when the goal has rotation), pole position (3), armature space; unused parts are
    # ignored but must be finite. pose: the starting pose (n*10), default the rest pose.
    # Unreachable targets give the closest reachable pose, converged False.
    def solve(self, targets: Buffer, pose: Optional[Buffer] = None,
              **options: Any) -> "SolveResult": ...

    # N frames in one call, GIL released, nothing allocated per frame. targets N*n_goals*10.
    # base: n*10 or N*n*10: the pose of every bone at each frame (bones outside the chains keep
    # it; chain bones use it as the first frame's starting guess). Frame k starts from frame
    # k-1's solution (warm start). out: N*n*4 local rotation quaternions (basis, sign-continuous
    # in time); out_pose: optional N*n*10 full poses (locations and scales included, for
    # prismatic and stretch DOFs); stats: optional N*STATS_STRIDE buffer for the per-frame stats
    # (a new array otherwise). No output may overlap an input or another output (ValueError).
    def solve_frames(self, targets: Buffer, base: Buffer, out: Optional[Buffer] = None, *,
                     out_pose: Optional[Buffer] = None, stats: Optional[Buffer] = None,
                     **options: Any) -> "FramesResult": ...


# Results are read-only and made only by IK (calling the classes is a TypeError). `converged`
# means the same in both: True when every goal of every frame solved is within tol / tol_orient.
class SolveResult:
    pose: array              # n_bones * 10, the solved basis of every bone
    converged: bool          # every goal within tolerance
    iterations: int          # over all attempts
    attempts: int            # 1 + random restarts used
    position_error: float    # max over goals of |tip - target| (armature units)
    orientation_error: float # max over goals with rotation of the angle to the target (rad)
    goal_errors: Tuple[Tuple[float, float], ...]  # per goal (position, orientation)


class FramesResult:
    frames: int
    converged: bool          # every frame converged
    converged_frames: int    # how many frames converged
    max_position_error: float
    max_orientation_error: float
    mean_iterations: float
    out: Buffer              # the out buffer (a new array('d') when out was None)
    out_pose: Optional[Buffer]
    stats: Buffer            # N*STATS_STRIDE, the stats buffer (a new array('d') when not given)
    # Per frame (array('d') of N each, the columns of stats):
    frame_converged: array   # 1.0 where the frame converged, else 0.0
    iterations: array
    position_errors: array
    orientation_errors: array
    seconds: array           # the frame's solve time (monotonic clock)


# --- comparing two IK solutions (compare_ik) ---------------------------------------------
# Per frame, in one call: the largest tip error of solution a and of solution b against the
# targets, and the largest angle (rad) between a's and b's rotations of the same bones.
# pose_a, pose_b: frames * bones_a (bones_b) 4x4 bone matrices in armature space, 16 float64
# each, row-major (layout 'row', marey's fk_batch) or column-major ('column': Blender's memory
# order, what pose.bones.foreach_get("matrix", buf) copies). targets: frames * G *
# target_stride float64, the position first (a solve's targets: stride 10). tips_a / tips_b
# (G ints): the bone of each goal in each pose; tip_lengths (G): its length (the tip is the
# matrix applied to (0, length, 0)). rotations_a / rotations_b (R ints): bone pairs whose
# rotations (3x3 part, columns normalized) are compared. Returns (tip_error_a, tip_error_b,
# angle), three array('d') of `frames`. ValueError for an index beyond its pose's bones, a
# negative length, a NaN/inf in a used matrix or target, a zero or sheared matrix (naming the
# frame), buffer sizes that do not fit the counts.
def compare_frames(frames: int, pose_a: Buffer, pose_b: Buffer, targets: Buffer,
                   tips_a: Sequence[int], tips_b: Sequence[int], tip_lengths: Sequence[float],
                   rotations_a: Sequence[int] = (), rotations_b: Sequence[int] = (), *,
                   layout_a: str = "row", layout_b: str = "row",
                   target_stride: int = 10) -> Tuple[array, array, array]: ...


# --- BVH motion-capture files (csrc/bvh.h, csrc/py/bvh.c) -------------------------------------
# read_bvh(path_or_bytes): a str or os.PathLike is a path; a bytes-like object (bytes, bytearray,
# memoryview) is the file's content (a bytes path must be given as os.fsdecode(p) or a PathLike).
# Parsed in C without the GIL. Read: any whitespace, LF / CR LF / CR line ends, case-insensitive
# keywords, exponents, 0..6 distinct channels in any order at any joint, several roots,
# "Frames: 0"; names are the rest of the ROOT/JOINT line (may hold spaces), unique, UTF-8.
# Errors: ValueError "read_bvh(): line N: expected ..., found ..." (N also as `.lineno`) for any
# malformed file (nesting, unknown or repeated channel, a frame line with the wrong number of
# values, truncated or extra motion, NaN/inf in any spelling, frame time <= 0, sizes beyond
# memory); MemoryError when out of memory; OSError from opening a path; TypeError for other
# argument types. Never a partial result.
import os  # noqa: E402 (for the path type below; kept in this section)


class BVH:  # a types.SimpleNamespace with these attributes
    names: Tuple[str, ...]               # joints (ROOT/JOINT) in file order
    parents: Tuple[int, ...]             # -1 for a root; parents[j] < j
    offsets: array                       # array('d') joints*3: OFFSET in the parent's frame
    channels: Tuple[Tuple[str, ...], ...]  # per joint, 'Xposition'..'Zrotation' in file order
    channel_count: int                   # sum of the joints' channel counts (one frame's values)
    end_sites: Tuple[Tuple[int, Vec3], ...]  # (joint index, OFFSET) per End Site, in file order;
                                         # End Sites are not joints
    frame_time: float                    # seconds, > 0
    frames: int
    motion: array                        # array('d') frames*channel_count, values as in the file
                                         # (positions in file units, rotations in degrees);
                                         # frame f, column c at f*channel_count + c; joint j's
                                         # columns follow the joints' channel counts in order

def read_bvh(path_or_bytes: Union[str, "os.PathLike[str]", "os.PathLike[bytes]", bytes,
                                  bytearray, memoryview]) -> BVH: ...

# A parsed motion as the basis of pose bones (addon/bvh_clip.py builds the armature): channels,
# offsets, motion, frames as read_bvh gives them; rest: joints*4 unit quaternions, each bone's
# armature-space rest rotation (heads at the joints). Returns frames*joints*10 (location,
# quaternion w x y z, scale 1): per joint R = the product of its rotation channels in file order
# (degrees; BVH's intrinsic order, 'Zrotation Xrotation Yrotation' = Rz Rx Ry), basis rotation
# rest^-1 R rest, sign-continuous over the frames (each on the previous frame's side); location
# rest^-1 (scale * (position - offset)), 0 without position channels (csrc/bvh_pose.c derives
# it). GIL released. ValueError for a count that does not fit (offsets/rest per joint, motion
# frames x channels), an unknown channel name, scale <= 0, a non-unit rest quaternion (naming the
# joint), NaN/inf (naming the frame of motion).
def bvh_basis(channels: Sequence[Sequence[str]], offsets: Buffer, motion: Buffer, frames: int,
              rest: Buffer, scale: float = 1.0, out: Optional[Buffer] = None) -> Buffer: ...
