# SPDX-License-Identifier: GPL-3.0-or-later
"""An independent numpy model of Blender's pose evaluation, the oracle of the Skeleton tests.

Written from Blender's own evaluation (blenkernel armature.cc: BKE_pchan_to_mat4,
BKE_bone_parent_transform_calc_from_matrices, BKE_bone_parent_transform_apply, and blenlib
math_matrix.cc: orthogonalize_m4_stable, mat4_to_size_fix_shear), not from marey's C code.
Matrices here are math-layout numpy arrays (row r, column c; acting on column vectors), so
Blender's column-major `mat[i]` (its i-th axis) is our column `m[:3, i]`.

A helper module (imported by the Skeleton tests, not collected): test_skeleton_oracle.py checks
the model's own sanity, tests/core/test_skeleton_blender.py checks it against Blender itself
(when `blender` is on PATH); the other tests check the C core against this model. numpy is a
test-only dependency.
"""
import numpy as np

FULL, FIX_SHEAR, ALIGNED, AVERAGE, NONE, NONE_LEGACY = range(6)
INHERIT_NAMES = ("FULL", "FIX_SHEAR", "ALIGNED", "AVERAGE", "NONE", "NONE_LEGACY")

# orthogonalize_stable only corrects the shear between the two secondary axes when the cosine of
# their angle is above this (Blender's 1e-4f: below it the shear is numerically negligible).
SHEAR_COS_EPS = 1e-4


def quat_to_mat3(q):
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)  # Blender normalizes first
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def quat_mul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw])


def rotvec_to_quat(v):
    v = np.asarray(v, dtype=float)
    th = np.linalg.norm(v)
    if th < 1e-300:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.concatenate([[np.cos(th / 2)], np.sin(th / 2) * v / th])


def chan_mat(basis, connected):
    """BKE_pchan_to_mat4: R(quat) * S(scale), translated by loc unless the bone is connected."""
    m = np.eye(4)
    m[:3, :3] = quat_to_mat3(basis[3:7]) @ np.diag(basis[7:10])
    if not connected:
        m[:3, 3] = basis[0:3]
    return m


def _orthogonalize_stable(m, normalize):
    """orthogonalize_m4_stable(m, axis=1 (Y), normalize) on the 3x3 columns of m, in place."""
    v1, v2, v3 = m[:3, 1].copy(), m[:3, 0].copy(), m[:3, 2].copy()
    l1 = v1 @ v1
    if l1 > 0:
        v2 -= v1 * (v2 @ v1) / l1
        v3 -= v1 * (v3 @ v1) / l1
        if normalize:
            v1 = v1 / np.sqrt(l1)
    len2, len3 = np.linalg.norm(v2), np.linalg.norm(v3)
    n2 = v2 / len2 if len2 > 0 else v2.copy()
    n3 = v3 / len3 if len3 > 0 else v3.copy()
    c = n2 @ n3
    if SHEAR_COS_EPS < abs(c) < 1 - np.finfo(np.float32).eps:
        # Turn both secondary axes by half the correction each, so the result stays symmetric.
        angle = np.arccos(c)
        target = angle + (np.pi / 2 - angle) / 2
        n2 = n2 - n3 * c
        n2 = n2 * (np.sin(target) / np.linalg.norm(n2)) + n3 * np.cos(target)
        n3 = np.cross(np.cross(n2, n3), n2)
        n3 /= np.linalg.norm(n3)
        if not normalize:
            f = np.sqrt(np.sin(angle))  # preserves the area spanned by the two axes
            v2, v3 = n2 * len2 * f, n3 * len3 * f
    if normalize:
        v2, v3 = n2, n3
    m[:3, 1], m[:3, 0], m[:3, 2] = v1, v2, v3


def _size(m):
    return np.linalg.norm(m[:3, :3], axis=0)


def _size_fix_shear(m):
    s = _size(m)
    vol = s.prod()
    if vol != 0:
        s = s * np.cbrt(abs(np.linalg.det(m[:3, :3]) / vol))
    return s


def parent_transform(flags_connected, inherit_rot, local_loc, mode, offs, parent_rest, parent_pose):
    """BKE_bone_parent_transform_calc_from_matrices -> (rotscale, loc_mat, post_scale)."""
    post = np.ones(3)
    if parent_pose is None:
        rotscale = offs.copy()
        if not local_loc:
            loc = np.eye(4)
            loc[:3, 3] = offs[:3, 3]
        else:
            loc = rotscale
        return rotscale, loc, post
    full = inherit_rot and mode == FULL
    if full:
        rotscale = parent_pose @ offs
    else:
        if inherit_rot:
            t = parent_pose.copy()
            if mode in (NONE, AVERAGE):
                _orthogonalize_stable(t, True)
            elif mode == ALIGNED:
                _orthogonalize_stable(t, False)
                post = _size(t)
                t[:3, :3] = t[:3, :3] / np.where(post != 0, post, 1.0)
            elif mode == NONE_LEGACY:
                s = _size(t)
                t[:3, :3] = t[:3, :3] / np.where(s != 0, s, 1.0)
        else:
            t = parent_rest.copy()
            if mode == FULL:
                t[:3, :3] = t[:3, :3] * _size(parent_pose)
            elif mode == FIX_SHEAR:
                t[:3, :3] = t[:3, :3] * _size_fix_shear(parent_pose)
            elif mode == ALIGNED:
                post = _size_fix_shear(parent_pose)
        if mode == AVERAGE:
            t[:3, :3] *= np.cbrt(abs(np.linalg.det(parent_pose[:3, :3])))
        rotscale = t @ offs
        if mode == FIX_SHEAR:
            _orthogonalize_stable(rotscale, False)
    if not local_loc:
        loc = np.eye(4)
        loc[:3, :3] = parent_pose[:3, :3]
        loc[:3, 3] = (parent_pose @ offs[:, 3])[:3]
    elif not full:
        loc = parent_pose @ offs
    else:
        loc = rotscale
    return rotscale, loc, post


def fk(parents, rest, pose, connected=None, inherit_rotation=None, inherit_scale=None,
       local_location=None):
    """Pose matrices (n, 4, 4) of every bone, Blender's pose_bone.matrix.

    rest: (n, 4, 4) armature-space rest matrices; pose: (n, 10) loc, quat wxyz, scale.
    """
    n = len(parents)
    rest = np.asarray(rest, dtype=float).reshape(n, 4, 4)
    pose = np.asarray(pose, dtype=float).reshape(n, 10)
    connected = [False] * n if connected is None else connected
    inherit_rotation = [True] * n if inherit_rotation is None else inherit_rotation
    inherit_scale = [FULL] * n if inherit_scale is None else inherit_scale
    local_location = [True] * n if local_location is None else local_location
    out = np.zeros((n, 4, 4))
    for b in range(n):
        p = parents[b]
        if p < 0:
            offs, prest, ppose = rest[b], None, None
        else:
            offs = np.linalg.inv(rest[p]) @ rest[b]
            prest, ppose = rest[p], out[p]
        mode = inherit_scale[b]
        if isinstance(mode, str):
            mode = INHERIT_NAMES.index(mode)
        rs, lm, post = parent_transform(connected[b], inherit_rotation[b], local_location[b], mode,
                                        offs, prest, ppose)
        c = chan_mat(pose[b], connected[b])
        m = rs @ c
        m[:3, 3] = (lm @ np.append(c[:3, 3], 1.0))[:3]
        m[:3, :3] = m[:3, :3] * post
        out[b] = m
    return out


def tails(mats, lengths):
    """pose_tail = pose_head + length * (pose_mat's Y axis), as BKE_pose_where_is_bone_tail."""
    mats = np.asarray(mats)
    return mats[:, :3, 3] + mats[:, :3, 1] * np.asarray(lengths)[:, None]


# --- random skeletons ----------------------------------------------------------------------

def random_rotation(rng):
    q = rng.normal(size=4)
    return quat_to_mat3(q / np.linalg.norm(q))


def random_tree(rng, n, chain=False):
    """Random parents (each before its child), rigid rest matrices, lengths in [0.3, 2].

    A child's head sits on or near its parent's tail, as in real rigs, so connected bones make
    sense; the rest rotation is random (Blender allows any bone direction and roll)."""
    parents = [-1] + [(b - 1 if chain else int(rng.integers(-1, b))) for b in range(1, n)]
    lengths = rng.uniform(0.3, 2.0, size=n)
    rest = np.zeros((n, 4, 4))
    for b in range(n):
        m = np.eye(4)
        m[:3, :3] = random_rotation(rng)
        p = parents[b]
        if p < 0:
            m[:3, 3] = rng.uniform(-1, 1, size=3)
        else:
            tail = rest[p][:3, 3] + rest[p][:3, 1] * lengths[p]
            m[:3, 3] = tail + (0 if rng.random() < 0.5 else rng.uniform(-0.5, 0.5, size=3))
        rest[b] = m
    return parents, rest, lengths


def random_pose(rng, n, scale=True, loc=True):
    pose = np.zeros((n, 10))
    q = rng.normal(size=(n, 4))
    pose[:, 3:7] = q / np.linalg.norm(q, axis=1, keepdims=True)
    pose[:, 0:3] = rng.uniform(-0.5, 0.5, size=(n, 3)) if loc else 0.0
    if scale:
        pose[:, 7:10] = rng.uniform(0.5, 1.8, size=(n, 3)) * rng.choice([-1.0, 1.0], size=(n, 3),
                                                                       p=[0.1, 0.9])
    else:
        pose[:, 7:10] = 1.0
    return pose


def chain(n, length=1.0, axis="Y"):
    """A straight chain of n bones of `length` along armature +Y (Blender's default bone
    direction), each connected at its parent's tail: (parents, rest (n, 4, 4), lengths)."""
    parents = list(range(-1, n - 1))
    rest = np.tile(np.eye(4), (n, 1, 1))
    for b in range(n):
        rest[b, 1, 3] = b * length
    return parents, rest, np.full(n, float(length))


def identity_pose(n):
    p = np.zeros((n, 10))
    p[:, 3] = 1.0
    p[:, 7:10] = 1.0
    return p


# --- perturbations along DOFs, as skeleton.h defines them (the Jacobian tests' reference) ------

STRETCH_INHERITING = (FULL, FIX_SHEAR, ALIGNED, AVERAGE)


def axis_angle_quat(axis, angle):
    axis = np.asarray(axis, dtype=float)
    return rotvec_to_quat(axis / np.linalg.norm(axis) * angle)


def perturb(pose, dof, h, parents=None, inherit_scale=None, joint_axis=None):
    """The pose moved by h along one DOF (bone, kind, axis) from Skeleton.dofs()."""
    p = np.array(pose, dtype=float).reshape(-1, 10)
    bone, kind, axis = dof
    if kind == "spherical":
        e = np.zeros(3)
        e[axis] = h
        q = quat_mul(p[bone, 3:7], rotvec_to_quat(e))
        p[bone, 3:7] = q / np.linalg.norm(q)
    elif kind == "revolute":
        q = quat_mul(p[bone, 3:7], axis_angle_quat(joint_axis, h))
        p[bone, 3:7] = q / np.linalg.norm(q)
    elif kind == "prismatic":
        a = np.asarray(joint_axis, dtype=float)
        p[bone, 0:3] += a / np.linalg.norm(a) * h
    elif kind == "stretch":
        f = 1.0 + h
        p[bone, 7:10] *= f
        for c, par in enumerate(parents):
            mode = FULL if inherit_scale is None else inherit_scale[c]
            if par == bone and mode in STRETCH_INHERITING:
                p[c, 7:10] /= f
    else:
        raise ValueError(kind)
    return p


def rotation_log(r):
    """vee(log(R)) for a rotation matrix R, |result| < pi (test-size rotations only)."""
    c = np.clip((np.trace(r) - 1) / 2, -1, 1)
    th = np.arccos(c)
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if th < 1e-12:
        return w / 2
    return w * th / (2 * np.sin(th))
