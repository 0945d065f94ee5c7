# SPDX-License-Identifier: GPL-3.0-or-later
"""_marey's Tait-Bryan Euler conversions against Blender's mathutils (issue #2, section 5, layer 3).

mathutils is the oracle for what the six orders mean; it has no proper orders ('ZYZ' ...), which
tests/core checks against scipy.

Storage. _marey stores Euler angles as Blender does (csrc/marey.h): by axis, (x, y, z), whatever
the order, the order only saying which is applied first. So every triple here goes to both sides
unchanged: Euler(angles, order) and _marey take the same values, and tuple(euler) is compared with
_marey's result directly; a real pose bone's rotation_euler passes unchanged too (last test).

Precision. mathutils stores single precision. Every input is first rounded to float32 and the
same rounded value goes to both sides, so input rounding is not part of any difference; what is
left is mathutils' own float arithmetic, bounded per quantity below in units of FLT_EPS (2^-23).
Near gimbal lock the first and third angles are ill-conditioned (a matrix perturbation of d moves
them by ~d / |cos(middle)|), so there angles are not compared: both sides must reproduce the
matrix instead.
"""
import math
from array import array

import bpy
import pytest
from mathutils import Euler, Matrix, Quaternion

import _marey
from tolerances import FLT_EPS

# Euler -> matrix: mathutils (eulO_to_mat3) takes sines/cosines in double and rounds each entry
# (|entry| <= 1) to float once: <= FLT_EPS / 2. Factor 4 leaves room for libm differences.
TOL_EULER_TO_MATRIX = 4 * FLT_EPS
# Euler -> quaternion: mathutils uses float sinf/cosf of the half angles (<= 1 ulp each) and a
# product of three plus a sum of two terms per component: ~6 roundings of eps/2 on values <= 1.
TOL_EULER_TO_QUAT = 8 * FLT_EPS
# Matrix -> Euler away from lock: float atan2f/hypotf on float entries, a few ulps on the middle
# angle, a few ulps / |cos(middle)| on the others (see module doc). Factor 16 over the ~4 ulps.
TOL_ANGLE = 16 * FLT_EPS
# Reproducing a float32 input matrix from angles: the input's own non-orthogonality (entries
# rounded to float, <= eps/2 each, amplified by at most ~3 through the angle extraction) plus
# the rounding of the rebuilt entries. Used where angles are not comparable (gimbal lock).
TOL_MATRIX_ROUNDTRIP = 16 * FLT_EPS
# |cos(middle)| below this counts as "near gimbal lock" for these tests: angle errors of up to
# TOL_ANGLE / 1e-2 ~ 2e-4 rad are still checked above it; below it only matrices are compared.
NEAR_LOCK = 1e-2

TAIT_BRYAN = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
N = 2000  # random inputs per order and per test ("thousands" over the six orders)
TWO_PI = 2.0 * math.pi


def f32(values):
    """Round to float32 and back: the exact values mathutils will store."""
    return tuple(array("f", values))


def middle(e, order):
    """The angle about the order's middle letter (stored by axis, like every angle here)."""
    return e["XYZ".index(order[1])]


def wrap(d):
    """An angle difference wrapped to [-pi, pi)."""
    return (d + math.pi) % TWO_PI - math.pi


def max_matrix_diff(a, b):
    return max(abs(a[r][c] - b[r][c]) for r in range(3) for c in range(3))


def rows(m):
    """A mathutils Matrix (or any 3x3) as a tuple of 3 row tuples of Python floats."""
    return tuple(tuple(m[r][c] for c in range(3)) for r in range(3))


def quat_diff_up_to_sign(a, b):
    """max |a - b| or max |a + b|, whichever is smaller: q and -q are the same rotation."""
    return min(max(abs(x - y) for x, y in zip(a, b)), max(abs(x + y) for x, y in zip(a, b)))


def flip_partner(e, order):
    """The other Tait-Bryan triple of the same rotation: the first and last letters' angles
    plus pi, the middle one b -> pi - b (stored by axis)."""
    m = "XYZ".index(order[1])
    return tuple(math.pi - x if i == m else x + math.pi for i, x in enumerate(e))


def same_angles(a, b, tol):
    return all(abs(wrap(x - y)) <= tol for x, y in zip(a, b))


def random_angles(rng, spread=math.pi):
    return f32([rng.uniform(-spread, spread) for _ in range(3)])


def l1_dist(a, b):
    return sum(abs(x - y) for x, y in zip(a, b))


@pytest.mark.parametrize("order", TAIT_BRYAN)
def test_euler_to_matrix_matches_mathutils(order, rng):
    worst = 0.0
    for _ in range(N):
        angles = random_angles(rng, spread=2 * TWO_PI)  # beyond +-pi: periodicity included
        ours = _marey.euler_to_matrix(angles, order)
        theirs = rows(Euler(angles, order).to_matrix())
        worst = max(worst, max_matrix_diff(ours, theirs))
    assert worst <= TOL_EULER_TO_MATRIX, f"{order}: max entry difference {worst:.3g}"


@pytest.mark.parametrize("order", TAIT_BRYAN)
def test_euler_to_quat_matches_mathutils_up_to_sign(order, rng):
    worst = 0.0
    for _ in range(N):
        angles = random_angles(rng, spread=2 * TWO_PI)
        ours = _marey.euler_to_quat(angles, order)
        theirs = tuple(Euler(angles, order).to_quaternion())
        worst = max(worst, quat_diff_up_to_sign(ours, theirs))
    assert worst <= TOL_EULER_TO_QUAT, f"{order}: max component difference {worst:.3g}"


def branch_l1(e):
    """|a| + |b| + |c| of a triple with every angle wrapped to [-pi, pi): the measure mathutils
    uses to choose between a rotation's two branches."""
    return sum(abs(wrap(x)) for x in e)


def same_plain_euler(ours, theirs, tol, order):
    """Plain conversion (no compat): both sides pick, of the two branches, the one with the
    smaller branch_l1. Where the two branches' sums are within the angle tolerance of each
    other the float32 oracle cannot decide, and either branch is right."""
    if same_angles(ours, theirs, tol):
        return True
    other = flip_partner(ours, order)
    return same_angles(other, theirs, tol) and abs(branch_l1(other) - branch_l1(ours)) <= 6 * tol


@pytest.mark.parametrize("order", TAIT_BRYAN)
def test_matrix_to_euler_matches_mathutils_away_from_gimbal_lock(order, rng):
    """Away from lock a rotation has exactly two Tait-Bryan triples (mod 2 pi): e and its flip
    partner. Like mathutils, ours returns the one with the smaller |a| + |b| + |c|
    (rotation.h); it must equal mathutils' to the stated accuracy, and reproduce the matrix."""
    checked = 0
    for _ in range(N):
        gen = random_angles(rng)
        cy = abs(math.cos(middle(gen, order)))
        m = rows(Euler(gen, order).to_matrix())  # float32 entries, the same input for both
        ours = _marey.matrix_to_euler(m, order)
        assert max_matrix_diff(_marey.euler_to_matrix(ours, order), m) <= TOL_MATRIX_ROUNDTRIP
        assert branch_l1(ours) <= branch_l1(flip_partner(ours, order)) + 1e-12
        if cy < NEAR_LOCK:
            continue
        theirs = tuple(Matrix(m).to_euler(order))
        assert same_plain_euler(ours, theirs, TOL_ANGLE / cy, order), \
            f"{order}: matrix of {gen}: ours {ours}, mathutils {theirs}"
        checked += 1
    assert checked > N // 2  # the lock band is narrow: most cases compare angles


@pytest.mark.parametrize("order", TAIT_BRYAN)
def test_quat_to_euler_matches_mathutils_away_from_gimbal_lock(order, rng):
    for _ in range(N):
        gen = random_angles(rng)
        cy = abs(math.cos(middle(gen, order)))
        if cy < NEAR_LOCK:
            continue
        q = f32(Euler(gen, order).to_quaternion())
        ours = _marey.quat_to_euler(q, order)
        theirs = tuple(Quaternion(q).to_euler(order))
        assert same_plain_euler(ours, theirs, TOL_ANGLE / cy, order), \
            f"{order}: quaternion {q}: ours {ours}, mathutils {theirs}"


# Offsets of the middle angle from +-pi/2 that probe the lock: exact (as exact as float32 allows),
# inside and around MR_GIMBAL_EPS, and well outside it.
LOCK_OFFSETS = (0.0, 1e-9, -1e-9, 1e-7, -1e-7, 1e-5, -1e-5, 1e-3, -1e-3)


@pytest.mark.parametrize("order", TAIT_BRYAN)
def test_gimbal_lock_angles_reproduce_the_matrix_like_mathutils(order, rng):
    """At and near the lock the split between first and last angle is arbitrary: compare what
    the angles mean (the matrix), for ours and for mathutils alike."""
    for _ in range(N // len(LOCK_OFFSETS)):
        for offset in LOCK_OFFSETS:
            sign = rng.choice((-1.0, 1.0))
            gen = f32(at("XYZ".index(order[1]), sign * (math.pi / 2 + offset),  # the middle axis
                         (rng.uniform(-math.pi, math.pi), rng.uniform(-math.pi, math.pi))))
            m = rows(Euler(gen, order).to_matrix())
            ours = _marey.matrix_to_euler(m, order)
            theirs = tuple(Matrix(m).to_euler(order))
            d_ours = max_matrix_diff(_marey.euler_to_matrix(ours, order), m)
            d_theirs = max_matrix_diff(rows(Euler(theirs, order).to_matrix()), m)
            assert d_ours <= TOL_MATRIX_ROUNDTRIP, f"{order} {gen}: ours {ours} off by {d_ours:.3g}"
            # mathutils itself is the reference for how well float32 can do here; ours (double)
            # must not be worse than it by more than the stated rounding.
            assert d_ours <= d_theirs + TOL_MATRIX_ROUNDTRIP


@pytest.mark.parametrize("order", TAIT_BRYAN)
def test_gimbal_lock_is_reported_for_exact_lock(order, rng):
    """matrix_to_euler_info flags the lock; a matrix built in double at exactly +-pi/2 is in it,
    one 1e-3 away is not (mathutils has no such flag: the matrix comes from our own
    euler_to_matrix, checked against mathutils above)."""
    for _ in range(200):
        a, c = rng.uniform(-math.pi, math.pi), rng.uniform(-math.pi, math.pi)
        sign = rng.choice((-1.0, 1.0))
        m = "XYZ".index(order[1])  # the middle letter's axis
        locked = _marey.euler_to_matrix(at(m, sign * math.pi / 2, (a, c)), order)
        free = _marey.euler_to_matrix(at(m, sign * (math.pi / 2 - 1e-3), (a, c)), order)
        assert _marey.matrix_to_euler_info(locked, order)[1] is True
        assert _marey.matrix_to_euler_info(free, order)[1] is False


def at(index, value, others):
    """A triple with `value` at `index` and the two `others`, in order, in the other slots."""
    rest = list(others)
    rest.insert(index, value)
    return tuple(rest)


def compat_cases(rng, gen, order):
    """Previous triples for the rotation of `gen`: near each of its two solution families
    (the triple itself and its flip partner), shifted by whole turns up to +-4 pi per axis."""
    for base in (gen, flip_partner(gen, order)):
        shift = [rng.choice((-2, -1, 0, 1, 2)) * TWO_PI for _ in range(3)]
        noise = [rng.uniform(-0.4, 0.4) for _ in range(3)]
        yield f32([b + s + n for b, s, n in zip(base, shift, noise)])


@pytest.mark.parametrize("order", TAIT_BRYAN)
def test_compatible_euler_matches_mathutils_near_previous(order, rng):
    """With the previous triple within 0.4 rad per axis of one representative (+ whole turns),
    the closest representative is unambiguous: the same family, the same turns. mathutils'
    heuristic (compatible_eul: unwrap differences > 5.1 rad, then pick the closer of two
    families by the sum of |differences|) finds it too, so ours must equal it."""
    for _ in range(N // 2):
        gen = random_angles(rng)
        cy = abs(math.cos(middle(gen, order)))
        if cy < NEAR_LOCK:
            continue
        m = rows(Euler(gen, order).to_matrix())
        q = f32(Euler(gen, order).to_quaternion())
        for compat in compat_cases(rng, gen, order):
            tol = TOL_ANGLE * (1 + max(abs(x) for x in compat)) / cy
            ours = _marey.matrix_to_euler(m, order, compat)
            theirs = tuple(Matrix(m).to_euler(order, Euler(compat, order)))
            assert all(abs(x - y) <= tol for x, y in zip(ours, theirs)), \
                f"{order} matrix, compat {compat}: ours {ours}, mathutils {theirs}"
            ours_q = _marey.quat_to_euler(q, order, compat)
            theirs_q = tuple(Quaternion(q).to_euler(order, Euler(compat, order)))
            assert all(abs(x - y) <= tol for x, y in zip(ours_q, theirs_q)), \
                f"{order} quaternion, compat {compat}: ours {ours_q}, mathutils {theirs_q}"
            # euler_compatible: the same answer from the angles themselves. (mathutils'
            # Euler.make_compatible only shifts by whole turns, so the oracle is to_euler.)
            ours_e = _marey.euler_compatible(gen, order, compat)
            assert all(abs(x - y) <= tol for x, y in zip(ours_e, theirs)), \
                f"{order} euler_compatible({gen}, compat {compat}): ours {ours_e}, mathutils {theirs}"


@pytest.mark.parametrize("order", TAIT_BRYAN)
def test_compatible_euler_is_never_farther_than_mathutils(order, rng):
    """For arbitrary previous triples (anywhere in +-4 pi) mathutils' answer is a heuristic, not
    always the closest. Ours is the closest representative by the sum of |differences| (the
    measure mathutils itself uses to choose between the two families; rotation.c's l1_dist),
    so it can never be farther than mathutils' answer by that measure, and it must be the same
    rotation. Near lock only the rotation is checked (a continuum of triples there)."""
    for _ in range(N):
        gen = random_angles(rng)
        m = rows(Euler(gen, order).to_matrix())
        compat = random_angles(rng, spread=2 * TWO_PI)
        ours = _marey.matrix_to_euler(m, order, compat)
        assert max_matrix_diff(_marey.euler_to_matrix(ours, order), m) <= TOL_MATRIX_ROUNDTRIP
        cy = abs(math.cos(middle(gen, order)))
        if cy < NEAR_LOCK:
            continue
        theirs = tuple(Matrix(m).to_euler(order, Euler(compat, order)))
        # mathutils' float angles are each off by up to tol, so its distance by up to 3 tol.
        tol = TOL_ANGLE * (1 + max(abs(x) for x in compat)) / cy
        assert l1_dist(ours, compat) <= l1_dist(theirs, compat) + 3 * tol, \
            f"{order}: compat {compat}: ours {ours} farther than mathutils {theirs}"
        q = f32(Euler(gen, order).to_quaternion())
        ours_q = _marey.quat_to_euler(q, order, compat)
        theirs_q = tuple(Quaternion(q).to_euler(order, Euler(compat, order)))
        assert l1_dist(ours_q, compat) <= l1_dist(theirs_q, compat) + 3 * tol, \
            f"{order}: quaternion, compat {compat}: ours {ours_q} farther than mathutils {theirs_q}"


@pytest.mark.parametrize("order", TAIT_BRYAN)
def test_quat_to_euler_batch_steps_like_mathutils_compatible(order, rng):
    """A smooth quaternion track (Euler random walk, steps < 0.05 rad per axis): the batch makes
    each element compatible with its predecessor. mathutils given the same predecessor
    (to_euler(order, ours[i-1])) must give the same element wherever the step is away from
    lock; everywhere the track reproduces the quaternions and never jumps by whole turns."""
    n = 1000
    angles = [random_angles(rng)]
    for _ in range(n - 1):
        angles.append(tuple(a + rng.uniform(-0.05, 0.05) for a in angles[-1]))
    quats = [f32(Euler(f32(a), order).to_quaternion()) for a in angles]
    flat = array("d", [c for q in quats for c in q])
    ours = _marey.quat_to_euler_batch(flat, order)
    assert len(ours) == 3 * n
    compared = 0
    for i in range(1, n):
        prev, mine = tuple(ours[3 * i - 3:3 * i]), tuple(ours[3 * i:3 * i + 3])
        assert max(abs(x - y) for x, y in zip(prev, mine)) < 1.0 or \
            min(abs(math.cos(middle(a, order))) for a in angles[i - 1:i + 1]) < NEAR_LOCK, \
            f"{order}: frame {i} jumps from {prev} to {mine}"
        cy = min(abs(math.cos(middle(a, order))) for a in angles[i - 1:i + 1])
        if cy < NEAR_LOCK:
            continue
        theirs = tuple(Quaternion(quats[i]).to_euler(order, Euler(prev, order)))
        tol = TOL_ANGLE * (1 + max(abs(x) for x in prev)) / cy
        assert all(abs(x - y) <= tol for x, y in zip(mine, theirs)), \
            f"{order}: frame {i} after {prev}: ours {mine}, mathutils {theirs}"
        compared += 1
    assert compared > n // 2
    for i, q in enumerate(quats):
        back = _marey.euler_to_quat(ours[3 * i:3 * i + 3], order)
        assert quat_diff_up_to_sign(back, q) <= TOL_MATRIX_ROUNDTRIP


@pytest.fixture
def pose_bone(clean_scene):
    """A real pose bone: one bone in a new armature object, in pose mode's data."""
    arm = bpy.data.armatures.new("euler_test")
    obj = bpy.data.objects.new("euler_test", arm)
    clean_scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    eb = arm.edit_bones.new("bone")
    eb.head, eb.tail = (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)
    bpy.ops.object.mode_set(mode="OBJECT")
    return obj.pose.bones["bone"]


@pytest.mark.parametrize("order", TAIT_BRYAN)
def test_euler_to_quat_takes_rotation_euler_as_blender_stores_it(order, pose_bone, rng):
    """The issue's trap: _marey.euler_to_quat(pb.rotation_euler, pb.rotation_mode) must be the
    pose bone's own rotation (pb.rotation_euler.to_quaternion()), with nothing permuted; and
    quat_to_euler's answer, written back to the bone, must be the same rotation again."""
    pose_bone.rotation_mode = order
    for _ in range(200):
        pose_bone.rotation_euler = random_angles(rng, spread=TWO_PI)
        ours = _marey.euler_to_quat(pose_bone.rotation_euler, pose_bone.rotation_mode)
        theirs = tuple(pose_bone.rotation_euler.to_quaternion())
        assert quat_diff_up_to_sign(ours, theirs) <= TOL_EULER_TO_QUAT, \
            f"{order} {tuple(pose_bone.rotation_euler)}: ours {ours}, Blender {theirs}"
        # and the bone's basis as Blender's pose code builds it (BKE_pchan_to_mat4)
        basis = rows(pose_bone.matrix_basis.to_3x3())
        mine = _marey.euler_to_matrix(pose_bone.rotation_euler, pose_bone.rotation_mode)
        assert max_matrix_diff(mine, basis) <= TOL_EULER_TO_MATRIX
        pose_bone.rotation_euler = _marey.quat_to_euler(theirs, order,
                                                        compat=pose_bone.rotation_euler)
        back = tuple(pose_bone.rotation_euler.to_quaternion())
        assert quat_diff_up_to_sign(back, theirs) <= TOL_MATRIX_ROUNDTRIP
