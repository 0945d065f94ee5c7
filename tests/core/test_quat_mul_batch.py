# SPDX-License-Identifier: GPL-3.0-or-later
"""quat_mul_batch / quat_rotate_batch (the retarget's inverse-FK batches) against scipy's
Rotation, broadcasting of a single element, conjugation flags, and their errors."""
from array import array

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import _marey

# Products of unit quaternions in double precision: a few ulps per component.
PRODUCT_TOL = 1e-12


def _wxyz(rot):
    xyzw = rot.as_quat()
    return np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)


def _rot(wxyz):
    q = np.asarray(wxyz).reshape(-1, 4)
    return Rotation.from_quat(np.concatenate([q[:, 1:], q[:, :1]], axis=1))


def _same_rotation(q, ref):
    q = np.asarray(q).reshape(-1, 4)
    ref = np.asarray(ref).reshape(-1, 4)
    # q and -q are the same rotation; the product's sign is the algebra's, so compare both.
    err = np.minimum(np.abs(q - ref).max(axis=1), np.abs(q + ref).max(axis=1))
    return err.max()


def test_products_match_scipy_composition():
    ra, rb = Rotation.random(50, random_state=1), Rotation.random(50, random_state=2)
    a, b = array('d', _wxyz(ra).ravel()), array('d', _wxyz(rb).ravel())
    out = _marey.quat_mul_batch(a, b)
    # a b: b first, then a, which is scipy's ra * rb.
    assert _same_rotation(out, _wxyz(ra * rb)) < PRODUCT_TOL
    conj = _marey.quat_mul_batch(a, b, conjugate_a=True)
    assert _same_rotation(conj, _wxyz(ra.inv() * rb)) < PRODUCT_TOL
    conj_b = _marey.quat_mul_batch(a, b, conjugate_b=True)
    assert _same_rotation(conj_b, _wxyz(ra * rb.inv())) < PRODUCT_TOL


def test_one_quaternion_is_broadcast_on_either_side():
    ra, rc = Rotation.random(7, random_state=3), Rotation.random(1, random_state=4)
    a, c = array('d', _wxyz(ra).ravel()), array('d', _wxyz(rc).ravel())
    assert _same_rotation(_marey.quat_mul_batch(a, c), _wxyz(ra * rc)) < PRODUCT_TOL
    assert _same_rotation(_marey.quat_mul_batch(c, a), _wxyz(rc * ra)) < PRODUCT_TOL


def test_rotate_matches_scipy_apply():
    r = Rotation.random(20, random_state=5)
    v = np.random.default_rng(6).normal(size=(20, 3))
    out = _marey.quat_rotate_batch(array('d', _wxyz(r).ravel()), array('d', v.ravel()))
    assert np.abs(np.asarray(out).reshape(-1, 3) - r.apply(v)).max() < PRODUCT_TOL
    one = _marey.quat_rotate_batch(array('d', _wxyz(r[:1]).ravel()), array('d', v.ravel()))
    assert np.abs(np.asarray(one).reshape(-1, 3) - r[:1].apply(v)).max() < PRODUCT_TOL


def test_errors_name_the_element_and_leave_out_untouched():
    a = array('d', [1, 0, 0, 0] * 3)
    b = array('d', [1, 0, 0, 0, 1, 0, 0, 0, 1, float('nan'), 0, 0])
    out = array('d', [7.0] * 12)
    with pytest.raises(ValueError, match=r"quat_mul_batch\(\).*element 2"):
        _marey.quat_mul_batch(a, b, out=out)
    assert list(out) == [7.0] * 12
    with pytest.raises(ValueError, match="same number"):
        _marey.quat_mul_batch(a, array('d', [1, 0, 0, 0] * 2))
    with pytest.raises(ValueError, match="overlap|share|alias|same"):
        _marey.quat_mul_batch(a, b, out=a)
    with pytest.raises(ValueError, match=r"quat_rotate_batch\(\).*element 1"):
        _marey.quat_rotate_batch(array('d', [1, 0, 0, 0, 2, 0, 0, 0]), array('d', [0, 1, 0]))
    with pytest.raises(TypeError):
        _marey.quat_mul_batch([1, 0, 0, 0], a)
