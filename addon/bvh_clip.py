# SPDX-License-Identifier: GPL-3.0-or-later
"""A BVH file as plain arrays for Blender: the armature Blender's own importer builds, and the
per-frame basis of its pose bones that reproduces the motion. No bpy: usable from plain Python
(tests, the retargeter, the CLI) and from the operator (bvh_import.py).

    clip = load("walk.bvh", scale=0.01)
    clip.names, clip.parents, clip.heads, clip.tails, clip.rolls, clip.rest, clip.lengths
    clip.basis          # array('d'), n_frames x n_bones x 10: location, quaternion w x y z, scale
    clip.skeleton()     # a _marey.Skeleton of the rest armature
    clip.world()        # array('d'), n_frames x n_bones x 16: armature-space pose matrices

The armature is the one io_anim_bvh (Blender's File > Import > Motion Capture, import_bvh.py)
builds, quirks included, so that a clip imported by marey and one imported by Blender pose
alike: a bone per joint (ROOT/JOINT) with its head at the joint; its tail at the End Site, at
its only child's head, or at the mean of its children's heads (io_anim_bvh of Blender 4.5+;
legacy_tails=True: as it was until 4.2); roll 0 in the file's axes; then
the whole armature turned by the axis conversion (forward -Z, up Y by default: the file's Y up
becomes Blender's Z up). Zero-length bones get Blender's fixes (see _tails and _armature).

Per frame, joint j's rotation is the product of its rotation channels in file order (the BVH
convention: "Zrotation Xrotation Yrotation" is Rz Rx Ry, degrees) and the bone's basis is that
rotation seen from the bone's rest frame, computed with its location in one C batch
(_marey.bvh_basis, csrc/bvh_pose.c, where the derivation is), sign-continuous in time.

Conventions as the core's: quaternions (w, x, y, z); matrices row-major, acting on column
vectors; Euler angles by axis (x, y, z) as mathutils stores them.
"""
import math
import os
from array import array

try:
    from . import _marey
except ImportError:  # plain Python with addon/ on sys.path (tests, tools)
    import _marey

__all__ = ("Clip", "load", "axis_conversion", "AXES", "ROTATE_MODES")

AXES = ("X", "Y", "Z", "-X", "-Y", "-Z")
# 'QUATERNION', 'NATIVE' (each joint's Euler order from its channels) or one Euler order for all,
# as io_anim_bvh's rotate_mode.
ROTATE_MODES = ("QUATERNION", "NATIVE", "XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")

# io_anim_bvh's zero-length tests, kept as it has them: a tail within ZERO_TAIL * scale of its
# head (in the parser, read_bvh) is moved up by scale * ZERO_TAIL_FIX; a bone shorter than
# ZERO_BONE (absolute, in bvh_node_dict2armature) gets a tail from its parent or the mean length.
ZERO_TAIL = 0.001
ZERO_TAIL_FIX = 0.1
ZERO_BONE = 0.001

# Blender's vec_roll_to_mat3_normalized (armature.c) thresholds: above SAFE the general formula
# is exact enough; between, 1 + y is recomputed from x and z; below CRITICAL (x, z distance) the
# bone points straight down -Y and the matrix is the half turn about Z.
_ROLL_SAFE = 6.1e-3
_ROLL_CRITICAL_SQ = 2.5e-4 * 2.5e-4

_VEC = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0),
        "-X": (-1.0, 0.0, 0.0), "-Y": (0.0, -1.0, 0.0), "-Z": (0.0, 0.0, -1.0)}


def _fail(msg):
    return ValueError("bvh_clip.load(): " + msg)


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def _mat_vec(m, v):
    (a, b, c), (d, e, f), (g, h, i) = m
    return (a * v[0] + b * v[1] + c * v[2], d * v[0] + e * v[1] + f * v[2],
            g * v[0] + h * v[1] + i * v[2])


def _mat_mul(a, b):
    """a b for 3x3 matrices given as rows."""
    bt = tuple(zip(*b))
    return tuple(tuple(r[0] * c[0] + r[1] * c[1] + r[2] * c[2] for c in bt) for r in a)


def axis_conversion(forward="-Z", up="Y"):
    """The rotation (3 rows) taking a file whose forward and up axes are `forward` and `up` to
    Blender's (forward Y, up Z), as bpy_extras.io_utils.axis_conversion(from_forward, from_up):
    its rows are right = forward x up, forward, up (M forward = Y, M up = Z, M right = X)."""
    if forward not in _VEC or up not in _VEC:
        raise _fail("axis_forward and axis_up must be among %s, got %r and %r" % (AXES, forward, up))
    f, u = _VEC[forward], _VEC[up]
    if forward[-1] == up[-1]:
        raise _fail("axis_forward and axis_up must be different axes, got %r and %r" % (forward, up))
    return (_cross(f, u), f, u)


def bone_matrix(nor, roll=0.0):
    """Blender's vec_roll_to_mat3_normalized: the rotation (3 rows) of a bone pointing along the
    unit vector nor with roll `roll`. Column Y is nor; with roll 0 it is the smallest rotation
    taking +Y to nor (about the axis Y x nor), and near -Y Blender's special cases."""
    x, y, z = nor
    theta = 1.0 + y
    theta_alt = x * x + z * z
    if theta > _ROLL_SAFE or theta_alt > _ROLL_CRITICAL_SQ:
        if theta <= _ROLL_SAFE:
            # 1 + y loses its digits near -Y, so Blender recomputes it from a = x^2 + z^2 by the
            # series a/2 + a^2/8 (good to float precision; its a^3/16 term would leave the matrix
            # off orthonormal by ~a^2/4, up to 4e-5 here, in double). The exact form instead:
            # for a unit nor with y < 0, 1 + y = (1 - y^2) / (1 - y) = a / (1 - y).
            theta = theta_alt / (1.0 - y)
        b = ((1.0 - x * x / theta, x, -x * z / theta),
             (-x, y, -z),
             (-x * z / theta, z, 1.0 - z * z / theta))
    else:
        b = ((-1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 1.0))
    if roll == 0.0:
        return b
    return _mat_mul(_marey.axis_angle_to_matrix(nor, roll), b)


def _roll_of(m, nor):
    """The roll of a bone of rotation m (3 rows) pointing along nor (its Y column): the angle r
    about nor from the zero-roll matrix B to m (Blender's mat3_vec_to_roll). Turning about Y by
    r takes X to cos r X - sin r Z, so m's X column is cos r Bx - sin r Bz."""
    b = bone_matrix(nor)
    mx = (m[0][0], m[1][0], m[2][0])
    return math.atan2(-(mx[0] * b[0][2] + mx[1] * b[1][2] + mx[2] * b[2][2]),
                      mx[0] * b[0][0] + mx[1] * b[1][0] + mx[2] * b[2][0])


def _euler_order(channels):
    """The mathutils order ('XYZ' ...) of a joint's rotation channels: BVH applies them in file
    order as intrinsic rotations (Z X Y is Rz Rx Ry), mathutils' 'YXZ' is that matrix, so the
    file's letters reversed. A joint with fewer than three rotation channels gets the missing
    axes (zero angles) first in the reversed order, which does not change its rotation."""
    letters = [c[0] for c in channels if c.endswith("rotation")]
    missing = [a for a in "XYZ" if a not in letters]
    return "".join(missing + letters[::-1])


class Clip:
    """A loaded BVH clip (see the module docstring). Attributes:

    names        bone names, as Blender's importer names them (a multi-word joint name joined by
                 '_'); joint_names: the names in the file
    parents      n ints, -1 for a root; parents[j] < j
    channels     per joint its channel names in file order; has_location / has_rotation: n bools
    euler_orders per joint the mathutils order of its rotation channels (their meaning)
    rotation_modes per bone the rotation mode load()'s rotate_mode gives it ('NATIVE': the
                 channels' letters in file order, as io_anim_bvh sets them)
    heads, tails n*3 array('d'), armature space (after the axis conversion); rolls: n floats
    rest         n*16 array('d'): each bone's rest matrix in armature space (bone.matrix_local)
    lengths      n floats; connected: n bools (Blender's use_connect, as its importer sets it)
    frame_time   seconds per frame (the file's); fps = 1 / frame_time
    n_frames     frames in the file; basis: n_frames * n * 10 array('d') (see the module docstring)
    scale, axis  the load options; axis the 3x3 conversion (rows)
    """

    def __init__(self):
        self._skeleton = None
        self._world = None

    @property
    def n_bones(self):
        return len(self.names)

    def skeleton(self):
        """A _marey.Skeleton of the rest armature (made once, then cached)."""
        if self._skeleton is None:
            self._skeleton = _marey.Skeleton(self.parents, self.rest, self.lengths,
                                             connected=self.connected, names=self.names)
        return self._skeleton

    def world(self):
        """Armature-space pose matrices of every bone at every frame (n_frames * n * 16, rows
        first), by Skeleton.fk_batch of basis: what Blender's pose_bone.matrix holds at each
        frame of the imported action. Cached: do not modify the result."""
        if self._world is None:
            self._world = self.skeleton().fk_batch(self.basis)
        return self._world

    def _column_block(self, bone, first, width):
        n = len(self.names)
        if not 0 <= bone < n:
            raise IndexError("Clip: bone %r out of range (%d bones)" % (bone, n))
        out = array("d", bytes(8 * width * self.n_frames))
        if self.n_frames:
            stride = 10 * n
            for c in range(width):
                out[c::width] = self.basis[10 * bone + first + c::stride]
        return out

    def locations(self, bone):
        """The bone's basis location at every frame: n_frames * 3 array('d')."""
        return self._column_block(bone, 0, 3)

    def quaternions(self, bone):
        """The bone's basis quaternion at every frame, sign-continuous: n_frames * 4."""
        return self._column_block(bone, 3, 4)

    def rotations(self, bone):
        """The bone's rotation channel values in its rotation mode (rotation_modes[bone]): the
        quaternions, or Euler triples by axis without jumps (the first frame compatible with
        (0, 0, 0), as Blender's importer starts; then each with the previous one)."""
        q = self.quaternions(bone)
        mode = self.rotation_modes[bone]
        if mode == "QUATERNION":
            return q
        return _marey.quat_track_to_euler(q, mode, compat=(0.0, 0.0, 0.0))


def _tails(bvh, heads_local, heads_world, children, scale, legacy):
    """io_anim_bvh's read_bvh: each joint's tail, (world, 'local') as that parser keeps them.
    Its 'local' tail is the joint's offset plus the End Site's or its only child's offset (kept
    so: the zero-length test and the connection test below read it), and for several children
    the joint's offset plus the mean of the children's; `legacy`: the mean alone, without the
    joint's own offset, as io_anim_bvh computed it until Blender 4.2 (fixed by 4.5), which
    changes which bones count as zero-length and so their tails."""
    n = len(heads_world)
    tails_world = [None] * n
    tails_local = [None] * n
    for j, off in bvh.end_sites:  # the last End Site of a joint wins, as there
        off = (scale * off[0], scale * off[1], scale * off[2])
        tails_world[j] = _add(heads_world[j], off)
        tails_local[j] = _add(heads_local[j], off)
    for j in range(n):
        if tails_world[j] is None:
            kids = children[j]
            if not kids:
                tails_world[j], tails_local[j] = heads_world[j], heads_local[j]
            elif len(kids) == 1:
                tails_world[j] = heads_world[kids[0]]
                tails_local[j] = _add(heads_local[j], heads_local[kids[0]])
            else:
                k = 1.0 / len(kids)
                sw = sl = (0.0, 0.0, 0.0)
                for c in kids:
                    sw, sl = _add(sw, heads_world[c]), _add(sl, heads_local[c])
                tails_world[j] = (sw[0] * k, sw[1] * k, sw[2] * k)
                tails_local[j] = (sl[0] * k, sl[1] * k, sl[2] * k)
                if not legacy:
                    tails_local[j] = _add(heads_local[j], tails_local[j])
        if _norm(_sub(tails_local[j], heads_local[j])) <= ZERO_TAIL * scale:
            tails_local[j] = _add(tails_local[j], (0.0, scale * ZERO_TAIL_FIX, 0.0))
            tails_world[j] = _add(tails_world[j], (0.0, scale * ZERO_TAIL_FIX, 0.0))
    return tails_world, tails_local


def _armature(bvh, heads_local, heads_world, tails_world, tails_local, has_loc):
    """io_anim_bvh's bvh_node_dict2armature, edit-bone part: the bones' tails after its
    zero-length fix, and its use_connect flags."""
    n = len(heads_world)
    lengths = [_norm(_sub(heads_local[j], tails_local[j])) for j in range(n)]
    nonzero = [x for x in lengths if x]
    average = sum(nonzero) / len(nonzero) if nonzero else ZERO_TAIL_FIX
    tails = list(tails_world)
    zero_area = [False] * n
    for j in range(n):
        if _norm(_sub(heads_world[j], tails[j])) < ZERO_BONE:
            p = bvh.parents[j]
            ofs = _sub(heads_local[p], tails_local[p]) if p >= 0 else (0.0, 0.0, 0.0)
            if p >= 0 and _norm(ofs):
                tails[j] = _sub(tails[j], ofs)
            else:
                tails[j] = _add(tails[j], (0.0, average, 0.0))
            zero_area[j] = True
    connected = [False] * n
    for j in range(n):
        p = bvh.parents[j]
        if p >= 0 and not has_loc[j] and not zero_area[p] and tails_local[p] == heads_local[j]:
            connected[j] = True
    return tails, connected


def load(path_or_bytes, *, scale=1.0, rotate_mode="QUATERNION", axis_forward="-Z", axis_up="Y",
         legacy_tails=False):
    """Read a BVH file (a path or its bytes) into a Clip (see the module docstring).

    scale: multiplies offsets and positions (io_anim_bvh's global_scale); rotate_mode: one of
    ROTATE_MODES, the rotation mode of every bone (rotation_modes, rotations()); axis_forward /
    axis_up: the file's axes (Blender's importer's defaults, -Z and Y); legacy_tails: the tails
    of joints with several children as io_anim_bvh built them until Blender 4.2 (see _tails;
    the default is the importer of Blender 4.5 and later). Only tails differ: the pose of every
    joint (the heads) is the same.
    Errors: ValueError with read_bvh's message for a malformed file ("read_bvh(): line N: ..."),
    ValueError naming the option for a bad option, OSError for a file that cannot be read.
    """
    if not isinstance(scale, (int, float)) or not math.isfinite(scale) or scale <= 0:
        raise _fail("scale must be a finite number > 0, got %r" % (scale,))
    if rotate_mode not in ROTATE_MODES:
        raise _fail("rotate_mode must be one of %s, got %r" % (", ".join(ROTATE_MODES), rotate_mode))
    axis = axis_conversion(axis_forward, axis_up)
    scale = float(scale)
    if isinstance(path_or_bytes, os.PathLike) and isinstance(os.fspath(path_or_bytes), bytes):
        path_or_bytes = os.fsdecode(path_or_bytes)
    bvh = _marey.read_bvh(path_or_bytes)

    n = len(bvh.names)
    parents = bvh.parents
    off = bvh.offsets
    heads_local = [(scale * off[3 * j], scale * off[3 * j + 1], scale * off[3 * j + 2]) for j in range(n)]
    heads_world = []
    children = [[] for _ in range(n)]
    for j in range(n):
        p = parents[j]
        heads_world.append(heads_local[j] if p < 0 else _add(heads_world[p], heads_local[j]))
        if p >= 0:
            children[p].append(j)
    has_loc = [any(c.endswith("position") for c in chans) for chans in bvh.channels]
    has_rot = [any(c.endswith("rotation") for c in chans) for chans in bvh.channels]
    tails_world, tails_local = _tails(bvh, heads_local, heads_world, children, scale, legacy_tails)
    tails_world, connected = _armature(bvh, heads_local, heads_world, tails_world, tails_local, has_loc)

    # Rest matrices: roll 0 in the file's axes (the edit bones as created), then the armature
    # turned by the axis conversion (the importer's transform_apply): rest = A * B(tail - head).
    clip = Clip()
    rest_q = array("d", bytes(32 * n))
    rest = array("d", bytes(128 * n))
    heads, tails, rolls, lengths = array("d"), array("d"), [], []
    for j in range(n):
        d = _sub(tails_world[j], heads_world[j])
        length = _norm(d)
        nor = (d[0] / length, d[1] / length, d[2] / length)
        b = bone_matrix(nor)
        rest_q[4 * j:4 * j + 4] = array("d", _marey.matrix_to_quat(b))
        m = _mat_mul(axis, b)
        h, t = _mat_vec(axis, heads_world[j]), _mat_vec(axis, tails_world[j])
        nor_a = _mat_vec(axis, nor)
        heads.extend(h)
        tails.extend(t)
        rolls.append(_roll_of(m, nor_a))
        lengths.append(length)
        rest[16 * j:16 * j + 16] = array("d", (m[0][0], m[0][1], m[0][2], h[0],
                                               m[1][0], m[1][1], m[1][2], h[1],
                                               m[2][0], m[2][1], m[2][2], h[2],
                                               0.0, 0.0, 0.0, 1.0))
    clip.basis = _marey.bvh_basis(bvh.channels, bvh.offsets, bvh.motion, bvh.frames, rest_q,
                                  scale=scale)
    clip.joint_names = bvh.names
    clip.names = tuple("_".join(name.split()) for name in bvh.names)
    clip.parents = tuple(parents)
    clip.channels = bvh.channels
    clip.has_location = tuple(has_loc)
    clip.has_rotation = tuple(has_rot)
    clip.euler_orders = tuple(_euler_order(c) for c in bvh.channels)
    if rotate_mode == "NATIVE":
        # As io_anim_bvh's NATIVE: the rotation mode named by the channels' letters in file
        # order (not euler_orders, the channels' own meaning): the same pose either way, since
        # the curves hold the basis (rest-relative), not the file's angles.
        clip.rotation_modes = tuple(o[::-1] for o in clip.euler_orders)
    else:
        clip.rotation_modes = (rotate_mode,) * n
    clip.rotate_mode = rotate_mode
    clip.heads, clip.tails, clip.rolls = heads, tails, tuple(rolls)
    clip.rest, clip.lengths, clip.connected = rest, tuple(lengths), tuple(connected)
    clip.frame_time = bvh.frame_time
    clip.fps = 1.0 / bvh.frame_time
    clip.n_frames = bvh.frames
    clip.scale = scale
    clip.axis = axis
    return clip
