# SPDX-License-Identifier: GPL-3.0-or-later
"""Armature -> plain arrays -> _marey.Skeleton, and pose buffers in and out of pose bones.

Everything here reads or writes bpy data; the math (rotation conversions, FK, IK) is _marey's.

Bone order. The skeleton's order is a depth-first walk of the armature's bone tree (parents
before children, as _marey.Skeleton requires). Pose bones are read in bulk with foreach_get in
pose.bones' own order; `Rig.pose_index[i]` is the pose.bones position of skeleton bone i, and
every per-bone copy between the two orders is a strided slice (one C loop over all frames).

Pose buffers are _marey's: n_bones x 10 float64 per frame (location 3, quaternion w x y z 4,
scale 3), the bone's basis exactly as Blender builds it in BKE_pchan_to_mat4, each rotation
converted by bone_rotation.channels_to_quats (one batch per rotation mode, Blender's rules: a
zero quaternion is (0, 1, 0, 0) as normalize_qt gives, a zero axis-angle axis the identity as
axis_angle_to_mat3 gives, Euler values (x, y, z) as rotation_euler stores them).
"""
import math
from array import array

from . import _marey
from .bone_rotation import EULER_ORDERS, ROTATION_MODES, channels_to_quats, quats_to_axis_angle, \
    quats_to_euler_track
from .errors import MareyError

POSE_STRIDE = 10


class RigError(MareyError):
    """A rig that cannot be read (message ready for an operator report)."""


class Rig:
    """An armature object's bone tree as arrays, in skeleton order (parents first).

    names, parents, lengths, connected, inherit_rotation, inherit_scale, local_location, modes:
    per bone lists; rest: n*16 float64 (bone.matrix_local, row-major, exactly as Blender
    stores it); index: name -> skeleton index; pose_index: skeleton index -> pose.bones index;
    size: the diagonal of the bounding box of every rest head and tail (the rig's scale, for
    tolerances).
    """

    def __init__(self, obj):
        if obj is None or obj.type != 'ARMATURE':
            kind = "nothing" if obj is None else "a %s" % obj.type.lower()
            raise RigError("the active object is %s, not an armature" % kind)
        if obj.mode == 'EDIT':
            raise RigError("armature '%s' is in edit mode: leave it first" % obj.name)
        arm = obj.data
        if len(arm.bones) == 0:
            raise RigError("armature '%s' has no bones" % obj.name)
        self.obj = obj
        order = []
        stack = [b for b in reversed(arm.bones) if b.parent is None]
        while stack:
            bone = stack.pop()
            order.append(bone)
            stack.extend(reversed(bone.children))
        self.names = [b.name for b in order]
        self.index = {name: i for i, name in enumerate(self.names)}
        self.n = len(order)
        pose_names = [pb.name for pb in obj.pose.bones]
        pose_pos = {name: p for p, name in enumerate(pose_names)}
        if len(pose_names) != self.n or any(name not in pose_pos for name in self.names):
            raise RigError("armature '%s': pose bones and bones differ (the pose needs a rebuild)"
                           % obj.name)
        self.pose_index = [pose_pos[name] for name in self.names]
        self.parents = [self.index[b.parent.name] if b.parent else -1 for b in order]
        self.lengths = [b.length for b in order]
        self.connected = [bool(b.use_connect) for b in order]
        self.inherit_rotation = [bool(b.use_inherit_rotation) for b in order]
        self.inherit_scale = [b.inherit_scale for b in order]
        self.local_location = [bool(b.use_local_location) for b in order]
        pose_bones = obj.pose.bones
        self.modes = [pose_bones[name].rotation_mode for name in self.names]
        self.rest = array('d')
        lo = [math.inf] * 3
        hi = [-math.inf] * 3
        for b in order:
            m = b.matrix_local
            # Unchanged, float32 values and all: Blender's own pose evaluation multiplies these
            # very matrices, so re-orthonormalizing them here would move marey's FK away from
            # Blender's (measured: 4.5e-7 -> 1.2e-5 of the rig size). The Skeleton accepts a
            # rest rotation within MR_RIGID_EPS of orthonormal.
            for r in range(3):
                self.rest.extend(float(m[r][c]) for c in range(4))
            self.rest.extend((0.0, 0.0, 0.0, 1.0))
            for p in (b.head_local, b.tail_local):
                for k in range(3):
                    lo[k] = min(lo[k], p[k])
                    hi[k] = max(hi[k], p[k])
        self.size = math.sqrt(sum((hi[k] - lo[k]) ** 2 for k in range(3)))
        if not self.size > 0.0:
            self.size = max(self.lengths)
        self.n_pose = self.n  # pose bones in obj.pose.bones (a subset() keeps the full count)

    def subset(self, bones):
        """(a Rig of only `bones`, {old index: new index}). `bones` (skeleton indices) must hold
        every ancestor of each of them (goals.pose_bones_needed does): a bone's pose matrix
        depends only on itself and its ancestors, so the subset's FK of its bones is exactly the
        full rig's, and the core works on those bones only (a solve of four limbs of a 159-bone
        metarig touches 14). Order, names and every per-bone setting are kept; pose reading
        still maps into the whole obj.pose.bones."""
        keep = sorted(set(bones))
        new = {old: k for k, old in enumerate(keep)}
        missing = [self.names[i] for i in keep if self.parents[i] >= 0 and self.parents[i] not in new]
        if missing:
            raise RigError("Rig.subset: the parents of %s are missing" % ", ".join(missing))
        sub = object.__new__(Rig)
        sub.obj, sub.size, sub.n_pose, sub.n = self.obj, self.size, self.n_pose, len(keep)
        sub.names = [self.names[i] for i in keep]
        sub.index = {name: k for k, name in enumerate(sub.names)}
        sub.pose_index = [self.pose_index[i] for i in keep]
        sub.parents = [new[self.parents[i]] if self.parents[i] >= 0 else -1 for i in keep]
        for attr in ("lengths", "connected", "inherit_rotation", "inherit_scale", "local_location",
                     "modes"):
            values = getattr(self, attr)
            setattr(sub, attr, [values[i] for i in keep])
        sub.rest = array('d')
        for i in keep:
            sub.rest.extend(self.rest[16 * i:16 * i + 16])
        return sub, new

    def skeleton(self):
        """A new _marey.Skeleton with every bone fixed (see set_chain_joints)."""
        return _marey.Skeleton(self.parents, self.rest, self.lengths,
                               connected=self.connected,
                               inherit_rotation=self.inherit_rotation,
                               inherit_scale=self.inherit_scale,
                               local_location=self.local_location,
                               names=self.names)

    def chain(self, tip, count):
        """Skeleton indices of `count` bones from `tip` up (0: up to the root), tip first."""
        bones = []
        i = tip
        while i >= 0:
            bones.append(i)
            if count and len(bones) == count:
                break
            i = self.parents[i]
        return bones

    def pose_bone(self, i):
        return self.obj.pose.bones[self.names[i]]


def set_chain_joints(skel, rig, bones, stretch_bones=()):
    """Make `bones` (skeleton indices) solvable with their Blender IK settings.

    Each is a spherical joint with lock_ik_x/y/z, use_ik_limit_* with ik_min_*/ik_max_* (Blender's
    limit model), ik_stiffness_*, and ik_stretch when the bone is in `stretch_bones` (a chain whose
    constraint has use_stretch). A bone with all three axes locked and no stretch stays fixed.
    """
    stretch_bones = set(stretch_bones)
    for i in sorted(set(bones)):
        pb = rig.pose_bone(i)
        lock = (bool(pb.lock_ik_x), bool(pb.lock_ik_y), bool(pb.lock_ik_z))
        stretch = float(pb.ik_stretch) if i in stretch_bones else 0.0
        if all(lock) and stretch == 0.0:
            continue
        limits = (
            (float(pb.ik_min_x), float(pb.ik_max_x)) if pb.use_ik_limit_x else None,
            (float(pb.ik_min_y), float(pb.ik_max_y)) if pb.use_ik_limit_y else None,
            (float(pb.ik_min_z), float(pb.ik_max_z)) if pb.use_ik_limit_z else None,
        )
        if all(lim is None for lim in limits):
            limits = None
        stiffness = (float(pb.ik_stiffness_x), float(pb.ik_stiffness_y), float(pb.ik_stiffness_z))
        skel.set_joint(i, "spherical", lock=lock, limits=limits, limit_model="blender",
                       stiffness=stiffness, stretch=stretch)


class PoseReader:
    """Reads the pose bones' basis once per call to sample(), in bulk, and assembles all samples
    into one N*n*10 pose buffer (poses()).

    bones: the skeleton indices whose basis matters (None: all). The others are given the rest
    basis (location 0, identity, scale 1) in poses(): a solve only needs the chains and their
    ancestors (goals.pose_bones_needed), and marey writes nothing else. Only the rotation
    properties of the rotation modes those bones use are read.

    Buffer type: foreach_get into float64 arrays converts in C (about 24 ns a number, measured
    here), into float32 ones it copies (about 6 ns) but the later float32 -> float64 conversion
    goes through Python floats (about 70 ns). So float64 when most bones are needed, float32 (and
    converting only the needed bones' columns) when fewer than FLOAT32_BELOW of them are."""

    FLOAT32_BELOW = 0.25

    def __init__(self, rig, bones=None):
        self.rig = rig
        self.bones = list(range(rig.n)) if bones is None else sorted(set(bones))
        modes = {rig.modes[i] for i in self.bones}
        keys = [("location", 3), ("scale", 3)]
        if "QUATERNION" in modes:
            keys.append(("rotation_quaternion", 4))
        if modes & set(EULER_ORDERS):
            keys.append(("rotation_euler", 3))
        if "AXIS_ANGLE" in modes:
            keys.append(("rotation_axis_angle", 4))
        code = 'f' if len(self.bones) < self.FLOAT32_BELOW * rig.n_pose else 'd'
        self._frame = {key: array(code, bytes(array(code).itemsize * size * rig.n_pose))
                       for key, size in keys}
        self._all = {key: array(code) for key in self._frame}
        self.count = 0

    def sample(self):
        bones = self.rig.obj.pose.bones
        for key, buf in self._frame.items():
            bones.foreach_get(key, buf)
            self._all[key].extend(buf)
        self.count += 1

    def poses(self):
        """All samples as one float64 buffer, count * n * 10, in skeleton order."""
        empty = array('d')
        return assemble_poses(self.rig, self.count,
                              *(self._all.get(key, empty) for key in
                                ("location", "rotation_quaternion", "rotation_euler",
                                 "rotation_axis_angle", "scale")), bones=self.bones)


def assemble_poses(rig, count, loc, quat, euler, axis_angle, scale, bones=None):
    """Per-frame pose.bones-ordered channel buffers (rig.n_pose bones a frame) -> count*n*10
    skeleton-ordered poses, every rotation converted to a unit quaternion by the bone's rotation
    mode.

    bones: skeleton indices to fill (None: all); the others get the rest basis, and their
    channels need not be in the buffers (an empty buffer stands for an unread property). The
    buffers may be float32 arrays: only the filled bones' columns are converted."""
    n, m = rig.n, rig.n_pose  # bones of the output, pose bones a frame in the buffers
    stride = n * POSE_STRIDE
    rest = array('d', (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0)) * n
    out = rest * count  # every bone at its rest basis; the filled ones are overwritten below
    if count == 0:
        return out

    def col(buf, start, step):
        c = buf[start::step]
        return c if c.typecode == 'd' else array('d', c)

    bones = range(n) if bones is None else bones
    for i in bones:
        base = i * POSE_STRIDE
        p = rig.pose_index[i]
        for c in range(3):
            out[base + c::stride] = col(loc, p * 3 + c, m * 3)
            out[base + 7 + c::stride] = col(scale, p * 3 + c, m * 3)
    by_mode = {}
    for i in bones:
        by_mode.setdefault(rig.modes[i], []).append(i)
    for mode, group in by_mode.items():
        if mode not in ROTATION_MODES:
            raise RigError("bone '%s' has an unknown rotation mode %r" % (rig.names[group[0]], mode))
        prop, width = ROTATION_MODES[mode]
        buf = {"rotation_quaternion": quat, "rotation_euler": euler,
               "rotation_axis_angle": axis_angle}[prop]
        # The group's channels as one flat track (frame-major, bone j, channel c), converted in
        # one batch, then scattered into the pose rows: slices per bone and channel only.
        k = len(group)
        flat = array('d', bytes(8 * count * k * width))
        for j, i in enumerate(group):
            p = rig.pose_index[i]
            for c in range(width):
                flat[j * width + c::k * width] = col(buf, p * width + c, m * width)
        quats = channels_to_quats(flat, mode, continuous=False)
        for j, i in enumerate(group):
            for c in range(4):
                out[i * POSE_STRIDE + 3 + c::stride] = quats[j * 4 + c::k * 4]
    return out


def read_pose(rig):
    """The current basis of every bone: one n*10 pose buffer."""
    reader = PoseReader(rig)
    reader.sample()
    return reader.poses()


def quat_in_mode(q, mode, pb=None):
    """A unit quaternion as the value of the `mode` rotation property of a pose bone.

    Euler: compatible with the bone's current Euler (no 2*pi jumps); quaternion: the sign closest
    to the bone's current value; axis-angle: (angle, x, y, z). Returns (data path name, values).
    """
    if mode == "QUATERNION":
        if pb is not None and _marey.quat_dot(q, tuple(pb.rotation_quaternion)) < 0.0:
            q = tuple(-v for v in q)
        return "rotation_quaternion", tuple(q)
    if mode in EULER_ORDERS:
        compat = tuple(pb.rotation_euler) if pb is not None else None
        return "rotation_euler", tuple(quats_to_euler_track(array('d', q), mode, compat=compat))
    if mode == "AXIS_ANGLE":
        return "rotation_axis_angle", tuple(quats_to_axis_angle(array('d', q)))
    raise RigError("unknown rotation mode %r" % (mode,))


def write_pose(rig, pose, bones, keep_mode=True, key_frame=None, write_scale=()):
    """Set the rotations of `bones` (skeleton indices) from a pose buffer (n*10).

    keep_mode: write each bone's rotation in its own mode; else switch it to QUATERNION first.
    key_frame: a frame to key the written channels at (None: no keys). write_scale: bones whose
    scale is also written (stretched bones). Returns the list of (bone name, data path) written.
    """
    written = []
    for i in bones:
        pb = rig.pose_bone(i)
        o = i * POSE_STRIDE
        q = tuple(pose[o + 3:o + 7])
        mode = pb.rotation_mode if keep_mode else "QUATERNION"
        if pb.rotation_mode != mode:
            pb.rotation_mode = mode
        prop, value = quat_in_mode(q, mode, pb)
        setattr(pb, prop, value)
        written.append((pb.name, prop))
        if i in write_scale:
            pb.scale = tuple(pose[o + 7:o + 10])
            written.append((pb.name, "scale"))
    if key_frame is not None:
        for name, prop in written:
            rig.obj.pose.bones[name].keyframe_insert(prop, frame=key_frame, group=name)
    return written
