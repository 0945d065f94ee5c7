# SPDX-License-Identifier: GPL-3.0-or-later
"""Every bad-input path of the rotation/interpolation API raises TypeError or ValueError whose
message starts with "<function>(): ", never crashes and never returns garbage.

One table (error_cases.CASES: call, exception, message fragment); the fragment is matched as a
regex after the "<name>(): " prefix. A final test checks that every rotation/interpolation function of the
module has at least one row, so a new function cannot slip in without its error paths.
"""
import math
import re
from array import array

import numpy as np
import pytest

import _marey as mr
from error_cases import CASES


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
