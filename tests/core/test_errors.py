# SPDX-License-Identifier: GPL-3.0-or-later
"""Every bad-input path of the rotation/interpolation API raises TypeError or ValueError whose
message starts with "<function>(): ", never crashes and never returns garbage.

One table, (call, exception, message fragment); the fragment is matched as a regex after the
"<name>(): " prefix. A final test checks that every rotation/interpolation function of the
module has at least one row, so a new function cannot slip in without its error paths.
"""
import math
import re
from array import array

import numpy as np
import pytest

import _marey as mr

NAN, INF = math.nan, math.inf
I = (1.0, 0.0, 0.0, 0.0)
Q2 = (0.0, 1.0, 0.0, 0.0)
V = (1.0, 2.0, 3.0)
M = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
SHEAR = ((1.0, 0.2, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
SCALED = ((2.0, 0.0, 0.0), (0.0, 2.0, 0.0), (0.0, 0.0, 2.0))
MIRROR = ((-1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
NOT_UNIT = (1.0, 1.0, 0.0, 0.0)
ZERO_Q = (0.0, 0.0, 0.0, 0.0)
A4 = array("d", I)
A3 = array("d", V)
T1 = array("d", [0.5])
TIMES = array("d", [0.0, 1.0, 2.0])
VALUES = array("d", [0.0, 1.0, 0.0])

NONFINITE = "must be finite"
UNIT = "not of unit length"
ROTATION = r"is not a rotation matrix \(M\^T M must be I within 1e-05 and det M > 0\)"


def _f64(*v):
    return array("d", v)


# (id, function name, call, exception, fragment)
CASES = [
    # quaternion algebra
    ("quat_mul-short", "quat_mul", lambda: mr.quat_mul(I, (1, 0, 0)), ValueError,
     r"b must have 4 components, not 3"),
    ("quat_mul-nan", "quat_mul", lambda: mr.quat_mul((NAN, 0, 0, 0), I), ValueError,
     r"a\[0\] " + NONFINITE),
    ("quat_mul-type", "quat_mul", lambda: mr.quat_mul(I, 5), TypeError, r"b must be a sequence"),
    ("quat_mul-str", "quat_mul", lambda: mr.quat_mul("abcd", I), TypeError, r"a must be a seq"),
    ("quat_mul-item", "quat_mul", lambda: mr.quat_mul(I, (1, "x", 0, 0)), TypeError,
     r"b\[1\] must be a number, not str"),
    ("quat_mul-arity", "quat_mul", lambda: mr.quat_mul(I), TypeError, r"missing required"),
    ("quat_conjugate-inf", "quat_conjugate", lambda: mr.quat_conjugate((INF, 0, 0, 0)),
     ValueError, NONFINITE),
    ("quat_inverse-zero", "quat_inverse", lambda: mr.quat_inverse(ZERO_Q), ValueError, r"zero"),
    ("quat_norm-long", "quat_norm", lambda: mr.quat_norm((1, 0, 0, 0, 0)), ValueError,
     r"q must have 4 components, not 5"),
    ("quat_dot-nan", "quat_dot", lambda: mr.quat_dot(I, (0, 0, NAN, 0)), ValueError,
     r"b\[2\] " + NONFINITE),
    ("quat_normalize-zero", "quat_normalize", lambda: mr.quat_normalize(ZERO_Q), ValueError,
     r"zero"),
    ("quat_normalize-tiny", "quat_normalize", lambda: mr.quat_normalize((1e-200, 0, 0, 0)),
     ValueError, r"zero"),
    ("quat_rotate-not-unit", "quat_rotate", lambda: mr.quat_rotate(NOT_UNIT, V), ValueError,
     UNIT + r".*q = "),
    ("quat_rotate-zero", "quat_rotate", lambda: mr.quat_rotate(ZERO_Q, V), ValueError, UNIT),
    ("quat_rotate-v", "quat_rotate", lambda: mr.quat_rotate(I, (1, 2)), ValueError,
     r"v must have 3 components, not 2"),
    ("quat_to_matrix-not-unit", "quat_to_matrix", lambda: mr.quat_to_matrix(NOT_UNIT),
     ValueError, UNIT),
    ("quat_to_matrix-zero", "quat_to_matrix", lambda: mr.quat_to_matrix(ZERO_Q), ValueError, UNIT),
    ("matrix_to_quat-shear", "matrix_to_quat", lambda: mr.matrix_to_quat(SHEAR), ValueError,
     ROTATION),
    ("matrix_to_quat-scale", "matrix_to_quat", lambda: mr.matrix_to_quat(SCALED), ValueError,
     ROTATION),
    ("matrix_to_quat-mirror", "matrix_to_quat", lambda: mr.matrix_to_quat(MIRROR), ValueError,
     ROTATION),
    ("matrix_to_quat-rows", "matrix_to_quat", lambda: mr.matrix_to_quat(M[:2]), ValueError,
     r"m must be 3 rows of 3 numbers, not 2 rows"),
    ("matrix_to_quat-row-len", "matrix_to_quat",
     lambda: mr.matrix_to_quat(((1, 0), (0, 1, 0), (0, 0, 1))), ValueError,
     r"m\[0\] must have 3 components, not 2"),
    ("matrix_to_quat-flat", "matrix_to_quat", lambda: mr.matrix_to_quat((1, 0, 0) * 3),
     ValueError, r"3 rows of 3 numbers, not 9 rows"),
    ("matrix_to_quat-nan", "matrix_to_quat",
     lambda: mr.matrix_to_quat(((1, 0, 0), (0, NAN, 0), (0, 0, 1))), ValueError,
     r"m\[1\]\[1\] " + NONFINITE),
    ("matrix_to_quat-type", "matrix_to_quat", lambda: mr.matrix_to_quat(1.0), TypeError,
     r"m must be 3 rows"),
    ("quat_exp-nan", "quat_exp", lambda: mr.quat_exp((0, NAN, 0, 0)), ValueError, NONFINITE),
    ("quat_exp-overflow", "quat_exp", lambda: mr.quat_exp((1000.0, 0, 0, 0)), ValueError,
     r"out of range"),
    ("quat_log-not-unit", "quat_log", lambda: mr.quat_log((2.0, 0, 0, 0)), ValueError, UNIT),
    ("quat_pow-not-unit", "quat_pow", lambda: mr.quat_pow(NOT_UNIT, 0.5), ValueError, UNIT),
    ("quat_pow-t-nan", "quat_pow", lambda: mr.quat_pow(I, NAN), ValueError, r"t " + NONFINITE),
    ("quat_pow-t-type", "quat_pow", lambda: mr.quat_pow(I, "half"), TypeError,
     r"t must be a number, not str"),
    ("quat_angle-not-unit", "quat_angle", lambda: mr.quat_angle(I, NOT_UNIT), ValueError,
     UNIT + r".*b = "),
    # axis-angle and the exponential map
    ("axis_angle_to_quat-zero-axis", "axis_angle_to_quat",
     lambda: mr.axis_angle_to_quat((0, 0, 0), 1.0), ValueError, r"zero"),
    ("axis_angle_to_quat-angle-inf", "axis_angle_to_quat",
     lambda: mr.axis_angle_to_quat(V, INF), ValueError, r"angle " + NONFINITE),
    ("axis_angle_to_matrix-zero-axis", "axis_angle_to_matrix",
     lambda: mr.axis_angle_to_matrix((0, 0, 0), 1.0), ValueError, r"zero"),
    ("axis_angle_to_matrix-short", "axis_angle_to_matrix",
     lambda: mr.axis_angle_to_matrix((1, 0), 1.0), ValueError, r"axis must have 3"),
    ("quat_to_axis_angle-zero", "quat_to_axis_angle", lambda: mr.quat_to_axis_angle(ZERO_Q),
     ValueError, UNIT),
    ("matrix_to_axis_angle-shear", "matrix_to_axis_angle",
     lambda: mr.matrix_to_axis_angle(SHEAR), ValueError, ROTATION),
    ("rotvec_to_matrix-nan", "rotvec_to_matrix", lambda: mr.rotvec_to_matrix((0, NAN, 0)),
     ValueError, NONFINITE),
    ("matrix_to_rotvec-scale", "matrix_to_rotvec", lambda: mr.matrix_to_rotvec(SCALED),
     ValueError, ROTATION),
    ("rotvec_to_quat-short", "rotvec_to_quat", lambda: mr.rotvec_to_quat((0, 1)), ValueError,
     r"v must have 3"),
    ("quat_to_rotvec-not-unit", "quat_to_rotvec", lambda: mr.quat_to_rotvec(NOT_UNIT),
     ValueError, UNIT),
    ("rodrigues-zero-axis", "rodrigues", lambda: mr.rodrigues((0, 0, 0), 1.0, V), ValueError,
     r"zero"),
    ("rodrigues-v-nan", "rodrigues", lambda: mr.rodrigues(V, 1.0, (NAN, 0, 0)), ValueError,
     r"v\[0\] " + NONFINITE),
    # Euler angles
    ("euler_to_matrix-order", "euler_to_matrix", lambda: mr.euler_to_matrix(V, "XYW"),
     ValueError, r"unknown Euler order 'XYW'; expected one of 'XYZ'"),
    ("euler_to_matrix-lowercase", "euler_to_matrix", lambda: mr.euler_to_matrix(V, "xyz"),
     ValueError, r"unknown Euler order 'xyz'"),
    ("euler_to_matrix-order-type", "euler_to_matrix", lambda: mr.euler_to_matrix(V, 1),
     TypeError, r"Euler order must be a str, not int"),
    ("euler_to_matrix-nan", "euler_to_matrix", lambda: mr.euler_to_matrix((0, NAN, 0), "XYZ"),
     ValueError, r"angles\[1\] " + NONFINITE),
    ("euler_to_quat-short", "euler_to_quat", lambda: mr.euler_to_quat((0, 1), "XYZ"),
     ValueError, r"angles must have 3 components, not 2"),
    ("euler_to_quat-empty-order", "euler_to_quat", lambda: mr.euler_to_quat(V, ""), ValueError,
     r"unknown Euler order ''"),
    ("matrix_to_euler-not-rotation", "matrix_to_euler", lambda: mr.matrix_to_euler(SHEAR, "XYZ"),
     ValueError, ROTATION),
    ("matrix_to_euler-compat-nan", "matrix_to_euler",
     lambda: mr.matrix_to_euler(M, "XYZ", compat=(0, NAN, 0)), ValueError,
     r"compat\[1\] " + NONFINITE),
    ("matrix_to_euler-compat-short", "matrix_to_euler",
     lambda: mr.matrix_to_euler(M, "XYZ", compat=(0, 0)), ValueError, r"compat must have 3"),
    ("quat_to_euler-not-unit", "quat_to_euler", lambda: mr.quat_to_euler(NOT_UNIT, "ZYZ"),
     ValueError, UNIT),
    ("quat_to_euler-order", "quat_to_euler", lambda: mr.quat_to_euler(I, "XXY"), ValueError,
     r"unknown Euler order"),
    ("matrix_to_euler_info-mirror", "matrix_to_euler_info",
     lambda: mr.matrix_to_euler_info(MIRROR, "XYZ"), ValueError, ROTATION),
    ("quat_to_euler_info-zero", "quat_to_euler_info", lambda: mr.quat_to_euler_info(ZERO_Q),
     ValueError, UNIT),
    ("euler_compatible-compat-missing", "euler_compatible",
     lambda: mr.euler_compatible(V, "XYZ"), TypeError, r"missing required"),
    ("euler_compatible-inf", "euler_compatible",
     lambda: mr.euler_compatible(V, "XYZ", (INF, 0, 0)), ValueError, r"compat\[0\] " + NONFINITE),
    ("euler_compatible-order", "euler_compatible",
     lambda: mr.euler_compatible(V, "ABC", V), ValueError, r"unknown Euler order"),
    # interpolation
    ("lerp-lengths", "lerp", lambda: mr.lerp((1, 2), (1, 2, 3), 0.5), ValueError,
     r"a and b must have the same length, not 2 and 3"),
    ("lerp-empty", "lerp", lambda: mr.lerp((), (), 0.5), ValueError, r"a must not be empty"),
    ("lerp-t-nan", "lerp", lambda: mr.lerp((1,), (2,), NAN), ValueError, r"t " + NONFINITE),
    ("nlerp-opposite", "nlerp", lambda: mr.nlerp(I, (-1, 0, 0, 0), 0.5, shortest=False),
     ValueError, r"zero"),
    ("nlerp-not-unit", "nlerp", lambda: mr.nlerp(I, NOT_UNIT, 0.5), ValueError, UNIT + ".*q1 = "),
    ("slerp-not-unit", "slerp", lambda: mr.slerp(NOT_UNIT, I, 0.5), ValueError, UNIT + ".*q0 = "),
    ("slerp-zero", "slerp", lambda: mr.slerp(I, ZERO_Q, 0.5), ValueError, UNIT + ".*q1 = "),
    ("slerp-opposite", "slerp", lambda: mr.slerp(I, (-1, 0, 0, 0), 0.5, shortest=False),
     ValueError, r"out of range"),
    ("slerp-t-inf", "slerp", lambda: mr.slerp(I, Q2, INF), ValueError, r"t " + NONFINITE),
    ("slerp-short", "slerp", lambda: mr.slerp(I, (0, 1, 0), 0.5), ValueError,
     r"q1 must have 4 components, not 3"),
    ("slerp_pow-not-unit", "slerp_pow", lambda: mr.slerp_pow(I, NOT_UNIT, 0.5), ValueError, UNIT),
    ("squad-not-unit", "squad", lambda: mr.squad(I, I, NOT_UNIT, I, 0.5), ValueError,
     UNIT + r".*b = "),
    ("squad_control-zero", "squad_control", lambda: mr.squad_control(I, ZERO_Q, I), ValueError,
     UNIT + r".*q = "),
    ("hermite-nan", "hermite", lambda: mr.hermite(0, 1, NAN, 0, 0.5), ValueError,
     r"p1 " + NONFINITE),
    ("hermite-type", "hermite", lambda: mr.hermite(0, 1, 2, None, 0.5), TypeError,
     r"m1 must be a number, not NoneType"),
    ("hermite_derivative-inf", "hermite_derivative",
     lambda: mr.hermite_derivative(0, 1, 2, 3, INF), ValueError, r"u " + NONFINITE),
    ("cubic_from_constraints-singular", "cubic_from_constraints",
     lambda: mr.cubic_from_constraints([(0, 0, 1), (0, 0, 2), (1, 0, 0), (2, 0, 0)]),
     ValueError, r"singular"),
    ("cubic_from_constraints-count", "cubic_from_constraints",
     lambda: mr.cubic_from_constraints([(0, 0, 1), (1, 0, 2), (2, 0, 0)]), ValueError,
     r"constraints must have 4 items, not 3"),
    ("cubic_from_constraints-deriv", "cubic_from_constraints",
     lambda: mr.cubic_from_constraints([(0, 4, 1), (1, 0, 2), (2, 0, 0), (3, 0, 0)]),
     ValueError, r"constraints\[0\]: the derivative order must be 0, 1, 2 or 3"),
    ("cubic_from_constraints-deriv-frac", "cubic_from_constraints",
     lambda: mr.cubic_from_constraints([(0, 0.5, 1), (1, 0, 2), (2, 0, 0), (3, 0, 0)]),
     ValueError, r"derivative order"),
    ("cubic_from_constraints-nan", "cubic_from_constraints",
     lambda: mr.cubic_from_constraints([(0, 0, NAN), (1, 0, 2), (2, 0, 0), (3, 0, 0)]),
     ValueError, r"constraints\[0\]\[2\] " + NONFINITE),
    ("cubic_from_constraints-type", "cubic_from_constraints",
     lambda: mr.cubic_from_constraints(4), TypeError, r"constraints must be a sequence"),
    ("tangents-non-increasing", "tangents",
     lambda: mr.tangents((0, 1, 1, 2), (0, 1, 2, 3)), ValueError,
     r"out of range: times must increase strictly \(times\[2\]\)"),
    ("tangents-decreasing", "tangents", lambda: mr.tangents((0, 2, 1), (0, 1, 2)), ValueError,
     r"times must increase strictly"),
    ("tangents-lengths", "tangents", lambda: mr.tangents((0, 1), (0, 1, 2)), ValueError,
     r"times and values must have the same length"),
    ("tangents-empty", "tangents", lambda: mr.tangents((), ()), ValueError, r"must not be empty"),
    ("tangents-kind", "tangents", lambda: mr.tangents((0, 1), (0, 1), "bezier"), ValueError,
     r"unknown tangent kind 'bezier'; expected one of 'finite', 'catmull_rom', 'cardinal'"),
    ("tangents-tension-nan", "tangents",
     lambda: mr.tangents((0, 1), (0, 1), "cardinal", NAN), ValueError, r"tension " + NONFINITE),
    ("hermite_to_bezier-dt", "hermite_to_bezier",
     lambda: mr.hermite_to_bezier(1.0, 0, 0, 1.0, 1, 0), ValueError, r"t1 must be greater"),
    ("hermite_to_bezier-nan", "hermite_to_bezier",
     lambda: mr.hermite_to_bezier(0.0, NAN, 0, 1.0, 1, 0), ValueError, r"p0 " + NONFINITE),
    # batches
    ("slerp_batch-nan", "slerp_batch", lambda: mr.slerp_batch(_f64(NAN, 0, 0, 0), A4, T1),
     ValueError, r"NaN.*element 0"),
    ("slerp_batch-not-unit", "slerp_batch",
     lambda: mr.slerp_batch(A4, _f64(*NOT_UNIT), T1), ValueError, UNIT + r".*element 0"),
    ("slerp_batch-list", "slerp_batch", lambda: mr.slerp_batch(list(I), A4, T1), TypeError,
     r"q0 must be a C-contiguous float64 buffer"),
    ("slerp_batch-counts", "slerp_batch", lambda: mr.slerp_batch(A4, A4, _f64(0.1, 0.2)),
     ValueError, r"same number of elements"),
    ("euler_to_quat_batch-stride", "euler_to_quat_batch",
     lambda: mr.euler_to_quat_batch(_f64(1, 2)), ValueError, r"multiple of 3 numbers, not 2"),
    ("euler_to_quat_batch-order", "euler_to_quat_batch",
     lambda: mr.euler_to_quat_batch(A3, "QQQ"), ValueError, r"unknown Euler order"),
    ("euler_to_quat_batch-inf", "euler_to_quat_batch",
     lambda: mr.euler_to_quat_batch(_f64(0, 0, 0, 0, INF, 0)), ValueError, r"element 1 of angles"),
    ("euler_to_quat_batch-f32", "euler_to_quat_batch",
     lambda: mr.euler_to_quat_batch(np.zeros(3, dtype=np.float32)), TypeError, r"float64"),
    ("quat_to_euler_batch-zero", "quat_to_euler_batch",
     lambda: mr.quat_to_euler_batch(_f64(*I, *ZERO_Q)), ValueError, r"element 1 of q"),
    ("quat_to_euler_batch-compat", "quat_to_euler_batch",
     lambda: mr.quat_to_euler_batch(A4, "XYZ", compat=(NAN, 0, 0)), ValueError,
     r"compat\[0\] " + NONFINITE),
    ("quat_to_matrix_batch-out-size", "quat_to_matrix_batch",
     lambda: mr.quat_to_matrix_batch(A4, out=array("d", [0.0] * 8)), ValueError,
     r"out must hold 9 numbers"),
    ("quat_to_matrix_batch-out-readonly", "quat_to_matrix_batch",
     lambda: mr.quat_to_matrix_batch(A4, out=memoryview(bytes(72)).cast("d")), TypeError,
     r"out must be a writable buffer"),
    ("quat_to_matrix_batch-out-type", "quat_to_matrix_batch",
     lambda: mr.quat_to_matrix_batch(A4, out=[0.0] * 9), TypeError,
     r"out must be a C-contiguous float64 buffer"),
    ("matrix_to_quat_batch-shear", "matrix_to_quat_batch",
     lambda: mr.matrix_to_quat_batch(_f64(*sum(M, ()), *sum(SHEAR, ()))), ValueError,
     ROTATION + r".*element 1 of m"),
    ("matrix_to_quat_batch-noncontig", "matrix_to_quat_batch",
     lambda: mr.matrix_to_quat_batch(np.zeros((9, 2))[:, 0]), ValueError, r"m must be C-contig"),
    ("track_eval-non-increasing", "track_eval",
     lambda: mr.track_eval(_f64(0, 2, 1), VALUES, T1), ValueError,
     r"times must increase strictly"),
    ("track_eval-empty", "track_eval", lambda: mr.track_eval(_f64(), _f64(), T1), ValueError,
     r"at least one key"),
    ("track_eval-counts", "track_eval", lambda: mr.track_eval(TIMES, _f64(1, 2), T1), ValueError,
     r"same number of keys"),
    ("track_eval-at-nan", "track_eval", lambda: mr.track_eval(TIMES, VALUES, _f64(0.5, NAN)),
     ValueError, r"NaN.*element 1 of at"),
    ("track_eval-key-nan", "track_eval", lambda: mr.track_eval(TIMES, _f64(0, NAN, 1), T1),
     ValueError, r"NaN.*element 1 of the keys"),
    ("track_eval-kind", "track_eval", lambda: mr.track_eval(TIMES, VALUES, T1, "linear"),
     ValueError, r"unknown tangent kind 'linear'"),
    ("track_eval-tension", "track_eval",
     lambda: mr.track_eval(TIMES, VALUES, T1, "cardinal", INF), ValueError,
     r"tension " + NONFINITE),
    ("quat_track_eval-not-unit", "quat_track_eval",
     lambda: mr.quat_track_eval(_f64(0, 1), _f64(*I, *NOT_UNIT), T1), ValueError,
     UNIT + r".*element 1 of quats"),
    ("quat_track_eval-stride", "quat_track_eval",
     lambda: mr.quat_track_eval(_f64(0, 1), _f64(1, 0, 0), T1), ValueError,
     r"quats must hold a multiple of 4"),
    ("quat_track_eval-times", "quat_track_eval",
     lambda: mr.quat_track_eval(_f64(1, 1), _f64(*I, *I), T1), ValueError,
     r"times must increase strictly"),
    ("quat_make_continuous-zero", "quat_make_continuous",
     lambda: mr.quat_make_continuous(_f64(*I, *ZERO_Q)), ValueError, r"zero.*element 1 of q"),
    ("quat_make_continuous-overlap", "quat_make_continuous",
     lambda: (lambda b: mr.quat_make_continuous(b[:4], out=b[2:6]))(np.tile(I, 2) * 1.0),
     ValueError, r"out must not overlap q"),
    ("euler_track_to_quat-nan", "euler_track_to_quat",
     lambda: mr.euler_track_to_quat(_f64(NAN, 0, 0)), ValueError, r"element 0 of angles"),
    ("quat_track_to_euler-not-unit", "quat_track_to_euler",
     lambda: mr.quat_track_to_euler(_f64(*NOT_UNIT)), ValueError, UNIT + r".*element 0 of q"),
    ("quat_track_to_euler-order", "quat_track_to_euler",
     lambda: mr.quat_track_to_euler(A4, "Z"), ValueError, r"unknown Euler order 'Z'"),
]


@pytest.mark.parametrize("name,call,exc,fragment", [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])
def test_bad_input_raises_with_function_name(name, call, exc, fragment):
    with pytest.raises(exc) as info:
        call()
    assert type(info.value) is exc  # not a subclass such as a stray OverflowError
    msg = str(info.value)
    assert msg.startswith(name + "()"), msg
    assert re.search(fragment, msg), (fragment, msg)


# Everything the rotation/interpolation part of the stub declares.
ROTATION_API = {
    "quat_mul", "quat_conjugate", "quat_inverse", "quat_norm", "quat_dot", "quat_normalize",
    "quat_rotate", "quat_to_matrix", "matrix_to_quat", "quat_exp", "quat_log", "quat_pow",
    "quat_angle", "axis_angle_to_quat", "quat_to_axis_angle", "axis_angle_to_matrix",
    "matrix_to_axis_angle", "rotvec_to_matrix", "matrix_to_rotvec", "rotvec_to_quat",
    "quat_to_rotvec", "rodrigues", "euler_to_matrix", "matrix_to_euler", "euler_to_quat",
    "quat_to_euler", "matrix_to_euler_info", "quat_to_euler_info", "euler_compatible", "lerp",
    "nlerp", "slerp", "slerp_pow", "squad", "squad_control", "hermite", "hermite_derivative",
    "cubic_from_constraints", "tangents", "hermite_to_bezier", "slerp_batch",
    "euler_to_quat_batch", "quat_to_euler_batch", "quat_to_matrix_batch", "matrix_to_quat_batch",
    "track_eval", "quat_track_eval", "quat_make_continuous", "euler_track_to_quat",
    "quat_track_to_euler",
}


def test_every_rotation_function_exists_and_has_an_error_case():
    missing = sorted(n for n in ROTATION_API if not callable(getattr(mr, n, None)))
    assert not missing, missing
    covered = {c[1] for c in CASES}
    assert sorted(ROTATION_API - covered) == []


def test_keyword_arguments_use_the_stub_names():
    assert mr.slerp(q0=(1, 0, 0, 0), q1=(0, 1, 0, 0), t=0.0) == (1.0, 0.0, 0.0, 0.0)
    assert mr.quat_to_euler(q=(1, 0, 0, 0), order="ZYZ", compat=None) == (0.0, 0.0, 0.0)
    assert mr.axis_angle_to_quat(axis=(0, 0, 1), angle=0.0) == (1.0, 0.0, 0.0, 0.0)
    with pytest.raises(TypeError, match=r"^slerp\(\): 'x' is an invalid keyword argument"):
        mr.slerp((1, 0, 0, 0), (1, 0, 0, 0), 0.5, x=1)


def test_sequences_of_every_kind_are_accepted():
    """tuples, lists, array('d'), numpy rows and numpy scalars, ints, objects with __float__."""
    class F:
        def __float__(self):
            return 0.0

    expected = mr.quat_to_matrix((1.0, 0.0, 0.0, 0.0))
    for q in [(1, 0, 0, 0), [1.0, 0.0, 0.0, 0.0], array("d", [1, 0, 0, 0]), np.array([1., 0, 0, 0]),
              (np.float32(1), np.int64(0), F(), 0)]:
        assert mr.quat_to_matrix(q) == expected
    assert mr.matrix_to_quat(np.eye(3)) == (1.0, 0.0, 0.0, 0.0)
