# SPDX-License-Identifier: GPL-3.0-or-later
"""The retarget's math, on plain arrays (no bpy): source motion -> target bases, whole tracks.

Inputs. The source: bone names, parents, rest matrices (n*16, armature space, row-major) and its
motion as armature-space pose matrices (frames x n x 16: a BVH clip's world(), or a sampled
armature). The target: the same arrays of its rest (a rig.Rig or its subset) plus a
_marey.Skeleton of it. A retarget_maps.BoneMap pairs them by role.

Rest alignment (no hand posing). Per role r, with source bone s and target bone t:

    d_s = head(next mapped role's source bone) - head(s)     (the source joint's direction)
    d_t = the same on the target's geometry bones            (Rigify: the ORG bones)
    F   = the rotation between the two body frames (up: hips -> first spine joint, side: right
          -> left thigh), the hips' alignment: rests facing other ways align
    C_r = swing(F d_t -> d_s) F                               (the smallest turn after F: the
          bone's roll is kept)

so a T-posed source and an A-posed target align. A role without a next joint (hand, head, toe) uses its bone's Y axis.

Rotation transfer. With S(f) the source bone's armature-space rotation at frame f and S0 its
rest rotation, the world delta D(f) = S(f) S0^-1 turns the source bone from its rest; the target
bone gets the same delta applied to its aligned rest: T(f) = D(f) C_r T0 = S(f) K with the
constant K = S0^-1 C_r T0 (one quat_mul_batch per bone over all frames).

Inverse FK (Blender's rule pose = parent_pose parent_rest^-1 rest basis): per bone, parents first,
basis = (P0^-1 B0)^-1 P(f)^-1 T(f) for a bone that inherits rotation (P the parent's pose
rotation, P0 / B0 the rest rotations), basis = B0^-1 T(f) for one that does not; a bone without a
wanted rotation keeps the identity basis and its pose follows its parent: T(f) = P(f) P0^-1 B0.
Each step is one batch over all frames; the Python loop is over the bones that matter (mapped
bones and their ancestors), never over frames.

Root motion. The hips joint follows the source's, scaled by the ratio of leg lengths (thigh
joint to foot joint, both legs' mean) or a given scale, in place on request (horizontal, i.e.
armature X and Y, displacement removed). The location basis of the written hips bone follows
from its rest (its ancestors stay at rest): loc = B0^-1 (head(f) - head0).

Feet and hands (pin_ik): marey's IK (Skeleton.ik, the target rig's own limits) moves each limb's
two upper bones so that the hand / foot joint follows the source's path mapped the same way as
the root (plus the constant rest offset between the two rigs' joints). Contacts: frames where the
source foot is within height_threshold (a fraction of the leg above its lowest point in the clip)
and slower than speed_threshold (legs per second); during a contact the target is held at its
position on the contact's first frame (foot locking).
"""
import math
from array import array

from . import _marey
from .retarget_maps import NEXT, SIDES

IDENTITY = array('d', (1.0, 0.0, 0.0, 0.0))
# Below this length a direction is degenerate (a zero-length joint offset, e.g. CMU's LHipJoint):
# the bone's own axis is used instead. Relative to the skeleton's size.
DEGENERATE_FRACTION = 1e-6


class RetargetError(ValueError):
    pass


# --------------------------------------------------------------------------------------------
# Small vector helpers (constants only: a few per bone, never per frame)
# --------------------------------------------------------------------------------------------

def _add3(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _norm(a):
    return math.sqrt(_dot(a, a))


def _unit(a):
    n = _norm(a)
    return (a[0] / n, a[1] / n, a[2] / n)


def head(rest, i):
    return (rest[16 * i + 3], rest[16 * i + 7], rest[16 * i + 11])


def rot3(rest, i):
    o = 16 * i
    return tuple(tuple(rest[o + 4 * r + c] for c in range(3)) for r in range(3))


def y_axis(rest, i):
    o = 16 * i
    return (rest[o + 1], rest[o + 5], rest[o + 9])


def rest_quat(rest, i):
    # Blender's rest matrices are float32: re-orthonormalize through the quaternion of the
    # nearest rotation (Shepperd on the slightly non-orthonormal matrix, then normalized).
    return array('d', _marey.quat_normalize(_marey.matrix_to_quat(_orthonormal(rot3(rest, i)))))


def _orthonormal(m):
    x = _unit((m[0][0], m[1][0], m[2][0]))
    y = (m[0][1], m[1][1], m[2][1])
    y = _unit(_sub(y, tuple(_dot(x, y) * c for c in x)))
    z = _cross(x, y)
    return ((x[0], y[0], z[0]), (x[1], y[1], z[1]), (x[2], y[2], z[2]))


def orthonormal_rest(rest, n, parents=None, lengths=None, connected=None):
    """Rest matrices (n*16) with each rotation made exactly orthonormal (Gram-Schmidt, as
    rest_quat). Blender stores rest matrices in float32, orthonormal only within ~1e-7; marey's
    closed-form two-bone IK needs its chain's rest offsets to be similarities within 1e-9, else
    it falls back to the iterative solver (ik_analytic.c, MR_IK_AN_ACCEPT), which warm-starts
    from the previous frame and drifts in the limb's swivel. Measured: the shared rokoko clip on
    the Rigify metarig, legs 45 deg off with float32 rests, 0.0 with these."""
    out = array('d', rest)
    for i in range(n):
        m = _orthonormal(rot3(rest, i))
        for r in range(3):
            for c in range(3):
                out[16 * i + 4 * r + c] = m[r][c]
        if connected is not None and connected[i] and parents[i] >= 0:
            # a connected bone's head exactly at its parent's tail (float32 heads miss by ~1e-7,
            # beyond the closed form's 1e-9)
            p = parents[i]
            y = y_axis(out, p)
            for r in range(3):
                out[16 * i + 4 * r + 3] = out[16 * p + 4 * r + 3] + lengths[p] * y[r]
    return out


def swing(frm, to):
    """The smallest rotation taking direction frm onto direction to (unit quaternion)."""
    a, b = _unit(frm), _unit(to)
    c = _dot(a, b)
    axis = _cross(a, b)
    s = _norm(axis)
    if s < 1e-12:
        if c > 0:
            return array('d', IDENTITY)
        # Opposite: a half turn about any axis perpendicular to a.
        perp = _cross(a, (1.0, 0.0, 0.0) if abs(a[0]) < 0.9 else (0.0, 1.0, 0.0))
        return array('d', _marey.axis_angle_to_quat(perp, math.pi))
    return array('d', _marey.axis_angle_to_quat(axis, math.atan2(s, c)))


def frame_quat(up, side):
    """The rotation whose columns are (side, up x side, up) orthonormalized: a body frame."""
    z = _unit(up)
    x = _sub(side, tuple(_dot(side, z) * c for c in z))
    x = _unit(x)
    y = _cross(z, x)
    return array('d', _marey.matrix_to_quat(((x[0], y[0], z[0]), (x[1], y[1], z[1]), (x[2], y[2], z[2]))))


def _qmul(a, b):
    return array('d', _marey.quat_mul(a, b))


def _qconj(q):
    return array('d', (q[0], -q[1], -q[2], -q[3]))


# --------------------------------------------------------------------------------------------
# Tracks
# --------------------------------------------------------------------------------------------

def rotation_track(world, n, i, frames):
    """Bone i's rotation quaternions (frames*4) from frames x n x 16 pose matrices."""
    m9 = array('d', bytes(8 * 9 * frames))
    stride = 16 * n
    for r in range(3):
        for c in range(3):
            m9[3 * r + c::9] = world[16 * i + 4 * r + c::stride]
    try:
        return _marey.matrix_to_quat_batch(m9)
    except ValueError:
        # scaled or sheared beyond matrix_to_quat_batch's 1e-5 (FK through float32 rests)
        return _marey.matrix_to_quat_batch(_normalize_columns(m9, frames))


def _normalize_columns(m9, frames):
    """The nearest-enough rotations of pose matrices: Gram-Schmidt on the columns (X, then Y
    against X, Z = X x Y). A bone's pose matrix may carry scale, and FK through Blender's float32
    rest matrices leaves ~2e-5 of shear after a few bones (measured), more than
    matrix_to_quat_batch accepts (1e-5): only the rotation is transferred. Element-wise with
    map() over C callables, no Python statement per frame."""
    mul, add, sub = float.__mul__, float.__add__, float.__sub__
    x = [m9[0::9], m9[3::9], m9[6::9]]
    y = [m9[1::9], m9[4::9], m9[7::9]]

    def normalize(v):
        norms = array('d', map(math.hypot, *v))
        if min(norms, default=1.0) <= 0.0:
            raise RetargetError("a bone's pose matrix has a zero column")
        return [array('d', map(float.__truediv__, c, norms)) for c in v]

    x = normalize(x)
    d = array('d', map(add, map(add, map(mul, x[0], y[0]), map(mul, x[1], y[1])), map(mul, x[2], y[2])))
    y = normalize([array('d', map(sub, y[k], map(mul, d, x[k]))) for k in range(3)])
    z = [array('d', map(sub, map(mul, x[(k + 1) % 3], y[(k + 2) % 3]), map(mul, x[(k + 2) % 3], y[(k + 1) % 3])))
         for k in range(3)]
    for r in range(3):
        m9[3 * r::9], m9[3 * r + 1::9], m9[3 * r + 2::9] = x[r], y[r], z[r]
    return m9


def position_track(world, n, i, frames):
    """Bone i's head positions (frames*3)."""
    out = array('d', bytes(8 * 3 * frames))
    for r in range(3):
        out[r::3] = world[16 * i + 4 * r + 3::16 * n]
    return out


def _affine(track, scale, offset):
    """x -> scale * x + offset for a frames*3 track (map over C callables per component)."""
    out = array('d', track)
    for c in range(3):
        s, o = float(scale), float(offset[c])
        out[c::3] = array('d', map(o.__add__, map(s.__mul__, track[c::3])))
    return out


def _add_tracks(a, b):
    return array('d', map(float.__add__, a, b))


# --------------------------------------------------------------------------------------------
# The retarget
# --------------------------------------------------------------------------------------------

class Source:
    """A source motion: names, parents, rest (n*16), world (frames x n x 16), fps, name."""

    def __init__(self, names, parents, rest, world, frames, fps=24.0, name="clip"):
        self.names, self.parents = list(names), list(parents)
        self.rest, self.world = array('d', rest), world
        self.n, self.frames, self.fps, self.name = len(self.names), int(frames), float(fps), name
        if len(self.rest) != 16 * self.n or len(world) != 16 * self.n * self.frames:
            raise RetargetError("source: %d bones need rest %d and world %d numbers, got %d and %d"
                                % (self.n, 16 * self.n, 16 * self.n * self.frames, len(self.rest),
                                   len(world)))
        self.index = {nm: k for k, nm in enumerate(self.names)}

    @classmethod
    def from_clip(cls, clip, name="clip"):
        return cls(clip.names, clip.parents, clip.rest, clip.world(), clip.n_frames,
                   1.0 / clip.frame_time, name)


class Target:
    """A target skeleton: names, parents, rest (n*16), lengths, inherit_rotation, skeleton
    (a _marey.Skeleton of exactly these bones, for FK and IK), joints: optional callback
    joints(skel, bones) that sets the IK joints of `bones` with the rig's own settings."""

    def __init__(self, names, parents, rest, lengths, inherit_rotation, skeleton, joints=None):
        self.names, self.parents = list(names), list(parents)
        self.rest, self.lengths = array('d', rest), list(lengths)
        self.inherit_rotation = list(inherit_rotation)
        self.skeleton, self.joints = skeleton, joints
        self.n = len(self.names)
        self.index = {nm: k for k, nm in enumerate(self.names)}


class Options:
    def __init__(self, scale=None, in_place=False, pin_feet=True, pin_hands=False,
                 height_threshold=0.05, speed_threshold=0.5, lock_feet=True, ik_tolerance=1e-4):
        self.scale, self.in_place = scale, bool(in_place)
        self.pin_feet, self.pin_hands, self.lock_feet = bool(pin_feet), bool(pin_hands), bool(lock_feet)
        # Contact: the source foot joint within height_threshold legs of its lowest point in the
        # clip and slower than speed_threshold legs per second.
        self.height_threshold, self.speed_threshold = float(height_threshold), float(speed_threshold)
        self.ik_tolerance = float(ik_tolerance)  # a fraction of the leg


class Result:
    """bases: target bone index -> frames*4 basis quaternions (written bones); root: (bone index,
    frames*3 location basis) or None; world: bone -> frames*4 pose rotations; report: dict."""


def _role_bones(src, tgt, bone_map):
    roles = {}
    for role, s, t in bone_map.pairs:
        if s not in src.index or t not in tgt.index:
            raise RetargetError("bone map: %s -> %s: bone missing" % (s, t))
        g = bone_map.geometry.get(role, t)
        roles[role] = (src.index[s], tgt.index[t], tgt.index.get(g, tgt.index[t]))
    return roles


def next_roles(src, tgt, roles):
    """role -> the next mapped role whose joint is away from this one's on both sides at rest
    (CMU's Chest2 -> lowerneck has a zero offset: its direction is taken to the head), or None:
    the bone's own Y axis gives the direction."""
    ssize, tsize = _size(src.rest, src.n), _size(tgt.rest, tgt.n)
    out = {}
    for role, (s, t, g) in roles.items():
        out[role] = None
        for r in NEXT.get(role, ()):
            if r not in roles:
                continue
            ds = _sub(head(src.rest, roles[r][0]), head(src.rest, s))
            dt = _sub(head(tgt.rest, roles[r][2]), head(tgt.rest, g))
            if _norm(ds) > DEGENERATE_FRACTION * ssize and _norm(dt) > DEGENERATE_FRACTION * tsize:
                out[role] = r
                break
    return out


def _directions(rest, roles, which, nxt):
    """role -> rest direction (to the next role's joint, or the bone's Y axis) on one side."""
    out = {}
    for role, bones in roles.items():
        i = bones[which]
        if nxt.get(role) is not None:
            d = _sub(head(rest, roles[nxt[role]][which]), head(rest, i))
        else:
            d = y_axis(rest, i)
        out[role] = _unit(d)
    return out


def _body_frame(rest, roles, which):
    up_role = next((r for r in NEXT["hips"] if r in roles), None)
    if up_role is None:
        return None
    up = _sub(head(rest, roles[up_role][which]), head(rest, roles["hips"][which]))
    for l, r in (("thigh.L", "thigh.R"), ("upper_arm.L", "upper_arm.R"), ("shoulder.L", "shoulder.R")):
        if l in roles and r in roles:
            side = _sub(head(rest, roles[l][which]), head(rest, roles[r][which]))
            if _norm(_cross(up, side)) > 1e-9 * (_norm(up) * _norm(side) + 1e-300):
                return frame_quat(up, side)
    return None


def _size(rest, n):
    hs = [head(rest, i) for i in range(n)]
    lo = [min(h[k] for h in hs) for k in range(3)]
    hi = [max(h[k] for h in hs) for k in range(3)]
    return max(_norm(_sub(hi, lo)), 1e-9)


def leg_length(rest, roles, which):
    legs = []
    for s in SIDES:
        chain = [roles.get(r + s) for r in ("thigh", "shin", "foot")]
        if all(c is not None for c in chain):
            a, b, c = (head(rest, x[which]) for x in chain)
            legs.append(_norm(_sub(b, a)) + _norm(_sub(c, b)))
    return sum(legs) / len(legs) if legs else None


def alignments(src, tgt, roles):
    """role -> C_r (unit quaternion): the rest alignment (module docstring)."""
    nxt = next_roles(src, tgt, roles)
    ds = _directions(src.rest, roles, 0, nxt)
    dt = _directions(tgt.rest, roles, 2, nxt)
    # The body first: the rotation F between the two body frames (the rests may face different
    # ways), then per bone the swing from its F-turned direction onto the source's: C_r =
    # swing(F d_t, d_s) F. Swings alone would leave the facing to the hips and turn every other
    # bone by up to a half turn about its own direction.
    fs, ft = _body_frame(src.rest, roles, 0), _body_frame(tgt.rest, roles, 2)
    body = _qmul(fs, _qconj(ft)) if fs is not None and ft is not None else array('d', IDENTITY)
    out = {}
    for role in roles:
        turned = _marey.quat_rotate(body, dt[role])
        out[role] = _qmul(swing(turned, ds[role]), body)
    out["hips"] = body
    return out, ds, dt


def inverse_fk(tgt, bones, wanted, fixed=None, frames=1):
    """Bases (frames*4 each) of `bones` (target indices, any order; every ancestor of a bone
    that has a wanted rotation must be listed or be at rest) reproducing the wanted pose
    rotations (bone -> frames*4) where given, fixed bases (bone -> frames*4) where given, the
    identity elsewhere. Returns (bases, pose rotations) as dicts bone -> frames*4."""
    fixed = fixed or {}
    order = sorted(set(bones))
    listed = set(order)
    rq = {i: rest_quat(tgt.rest, i) for i in order}
    bases, world = {}, {}
    for i in order:
        p = tgt.parents[i]
        if p >= 0 and p in listed and tgt.inherit_rotation[i]:
            # pose = P P0^-1 B0 basis
            rel = _qmul(_qconj(rq[p]), rq[i])
            parent = world[p]
            if i in wanted:
                tmp = _marey.quat_mul_batch(parent, wanted[i], conjugate_a=True)
                bases[i] = _marey.quat_mul_batch(rel, tmp, conjugate_a=True)
                world[i] = wanted[i]
            else:
                q = fixed.get(i)
                pr = _marey.quat_mul_batch(parent, rel)
                world[i] = _marey.quat_mul_batch(pr, q) if q is not None else pr
                if q is not None:
                    bases[i] = q
        else:
            # A root, a bone whose parent stays at rest (rest relation kept: pose = B0 basis in
            # armature space when the parent is at rest), or one not inheriting rotation.
            if i in wanted:
                bases[i] = _marey.quat_mul_batch(rq[i], wanted[i], conjugate_a=True)
                world[i] = wanted[i]
            else:
                q = fixed.get(i)
                world[i] = (_marey.quat_mul_batch(rq[i], q) if q is not None
                            else array('d', rq[i]) * frames)
                if q is not None:
                    bases[i] = q
    return bases, world


def location_frame(tgt, i, rest=None, parents=None, local=None):
    """The rotation a bone's location channels are expressed in (its ancestors at rest): its own
    rest rotation with use_local_location (Blender's default), else its parent's (or none)."""
    rest = tgt.rest if rest is None else rest
    parents = tgt.parents if parents is None else parents
    local = getattr(tgt, "local_location", None) if local is None else local
    if local is None or local[i]:
        return rest_quat(rest, i)
    return rest_quat(rest, parents[i]) if parents[i] >= 0 else array('d', IDENTITY)


def ancestors_closure(tgt, bones):
    out = set()
    for b in bones:
        while b >= 0 and b not in out:
            out.add(b)
            b = tgt.parents[b]
    return out


def ancestors_closure_of(tgt, bone, top):
    """{bone} when `top` is an ancestor of bone through bones that are not mapped pass-throughs
    (any depth: Rigify's foot_fk.L <- MCH-foot_fk.L <- shin_fk.L), else the empty set."""
    b = tgt.parents[bone]
    while b >= 0:
        if b == top:
            return {bone}
        b = tgt.parents[b]
    return set()


def poses_buffer(tgt, frames, bases, root=None):
    """frames x n x 10 poses: every bone at rest except the given bases (and root location)."""
    n = tgt.n
    rest_row = array('d', (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0))
    out = rest_row * (n * frames)
    stride = 10 * n
    for i, q in bases.items():
        for c in range(4):
            out[10 * i + 3 + c::stride] = q[c::4]
    if root is not None:
        i, loc = root
        for c in range(3):
            out[10 * i + c::stride] = loc[c::3]
    return out


def contacts(track, fps, leg, height_threshold, speed_threshold):
    """Per frame 1/0: the joint (frames*3 track, target units) is within height_threshold legs
    of its lowest height and moves slower than speed_threshold legs per second (central
    differences; one-sided at the ends)."""
    z = track[2::3]
    frames = len(z)
    if frames == 0:
        return []
    floor = min(z)
    out = []
    for f in range(frames):  # per-frame arithmetic on three numbers: cheap and not a bpy call
        a, b = max(f - 1, 0), min(f + 1, frames - 1)
        dt = (b - a) / fps if b > a else 1.0 / fps
        v = _norm(_sub(track[3 * b:3 * b + 3], track[3 * a:3 * a + 3])) / dt if b > a else 0.0
        out.append(1 if (z[f] - floor) <= height_threshold * leg and v <= speed_threshold * leg else 0)
    return out


# After a contact the pinned joint returns to its own path over this many frames (linearly), so
# the release is no jump.
RELEASE_FRAMES = 4
# Knees and elbows without the rig's own IK settings are free joints solved in closed form (see
# _limb_joints); False: the hinge model, solved iteratively.
ANALYTIC_FREE_KNEE = True


# A held foot is let go when the hip moves it beyond this fraction short of the leg's full reach
# (the knee would have to straighten completely, or more): the contact ends there.
REACH_MARGIN = 0.02
# The end joint counts as the middle bone's tail (a closed-form tail goal) within this fraction of
# the leg: float32 heads and tails of a real rig miss by ~1e-7 of it; the pinned joint is then
# off by at most this.
TAIL_JOINT_FRACTION = 1e-4


def _end_out_of_reach(track, hip, contact, reach, near=0.0):
    """Clear contact frames (in place) from where the position held since the contact's first
    frame is out of `reach` of the hip; the next frame may start a new contact there. Returns how
    frames were let go that way (a list)."""
    hold = None
    ended = []
    for f in range(len(contact)):
        if not contact[f]:
            hold = None
            continue
        if hold is None:
            hold = track[3 * f:3 * f + 3]
        d = _norm(_sub(hold, hip[3 * f:3 * f + 3]))
        if d > reach or d < near:
            contact[f] = 0
            hold = None
            ended.append(f)
    return ended


def lock_track(track, contact, release=0, hard=()):
    """The track held at its value on the first frame of each contact run, easing back to the
    track over `release` frames after it (not after a frame in `hard`: a hold let go because it
    went out of reach has nothing reachable to ease from)."""
    out = array('d', track)
    hold = None
    since = None
    for f, c in enumerate(contact):
        if c:
            if hold is None or since:  # a new contact (also during an earlier one's release)
                hold = track[3 * f:3 * f + 3]
            out[3 * f:3 * f + 3] = hold
            since = 0
        else:
            if f in hard:
                hold, since = None, None
            elif hold is not None and since is not None and since < release:
                since += 1
                w = since / float(release + 1)
                out[3 * f:3 * f + 3] = array('d', (hold[k] + w * (track[3 * f + k] - hold[k]) for k in range(3)))
                if since >= release:
                    hold, since = None, None
            else:
                hold, since = None, None
    return out


def retarget(src, tgt, bone_map, options=None):
    """The retarget of src onto tgt with bone_map (module docstring). Returns a Result."""
    opts = options or Options()
    N = src.frames
    roles = _role_bones(src, tgt, bone_map)
    if "hips" not in roles:
        raise RetargetError("bone map has no hips")
    C, ds, dt = alignments(src, tgt, roles)
    src_leg, tgt_leg = leg_length(src.rest, roles, 0), leg_length(tgt.rest, roles, 2)
    if opts.scale is not None:
        scale = float(opts.scale)
    elif src_leg and tgt_leg:
        scale = tgt_leg / src_leg
    else:
        scale = _size(tgt.rest, tgt.n) / _size(src.rest, src.n)
    leg = tgt_leg or _size(tgt.rest, tgt.n) * 0.5

    # Wanted pose rotations of every written and geometry bone: T(f) = S(f) K.
    wanted = {}
    src_rot = {}
    for role, (s, t, g) in roles.items():
        if s not in src_rot:
            src_rot[s] = rotation_track(src.world, src.n, s, N)
        sq = _qconj(rest_quat(src.rest, s))
        extra = [tgt.index[b] for b in getattr(bone_map, "also", {}).get(role, ()) if b in tgt.index]
        for b in {t, g, *extra}:
            k = _qmul(_qmul(sq, C[role]), rest_quat(tgt.rest, b))
            wanted[b] = _marey.quat_mul_batch(src_rot[s], k)
    unwritten = getattr(bone_map, "unwritten", set())
    written = [t for role, (s, t, g) in roles.items() if role not in unwritten]
    written += [tgt.index[b] for role, bs in getattr(bone_map, "also", {}).items() if role in roles
                for b in bs if b in tgt.index]
    needed = ancestors_closure(tgt, set(wanted))
    bases, world = inverse_fk(tgt, needed, wanted, frames=N)

    # Root motion.
    hs, ht, hg = roles["hips"]
    src_hips = position_track(src.world, src.n, hs, N)
    h_s0, h_g0, h_t0 = head(src.rest, hs), head(tgt.rest, hg), head(tgt.rest, ht)
    mapped_root = _affine(src_hips, scale, tuple(h_g0[k] - scale * h_s0[k] for k in range(3)))
    if opts.in_place:
        for c in range(2):
            mapped_root[c::3] = array('d', [h_g0[c]]) * N
    # The source point x maps to M(x) = scale x + offset (+ the in-place shift per frame).
    shift = array('d', map(float.__sub__, mapped_root, _affine(src_hips, scale, tuple(
        h_g0[k] - scale * h_s0[k] for k in range(3)))))
    target_head = mapped_root
    if ht != hg:
        # The written hips bone (Rigify's torso) is away from the joint: carried rigidly.
        delta = _marey.quat_mul_batch(world[ht], rest_quat(tgt.rest, ht), conjugate_b=True)
        off = array('d', _sub(h_t0, h_g0))
        target_head = _add_tracks(mapped_root, _marey.quat_rotate_batch(delta, off))
    disp = _affine(target_head, 1.0, tuple(-v for v in h_t0))
    frame_q = _qconj(location_frame(tgt, ht))
    root_loc = _marey.quat_rotate_batch(frame_q, disp)
    if ht != hg and tgt.skeleton is not None:
        # The hips joint hangs from more than the written hips bone (Rigify's pelvis from
        # spine_fk.001, which the spine bends): move the root by what FK says it misses.
        fk_r = tgt.skeleton.fk_batch(poses_buffer(tgt, N, bases, (ht, root_loc)))
        miss = _sub_tracks(position_track(fk_r, tgt.n, hg, N), mapped_root)
        root_loc = _marey.quat_rotate_batch(frame_q, _sub_tracks(disp, miss))
    anc = [a for a in ancestors_closure(tgt, [tgt.parents[ht]]) if a in wanted] if tgt.parents[ht] >= 0 else []
    if anc:
        raise RetargetError("the hips bone %s has a mapped ancestor (%s): root motion needs its "
                            "ancestors at rest" % (tgt.names[ht], tgt.names[anc[0]]))

    def mapped(track, joint_src, joint_tgt):
        m = _add_tracks(_affine(track, scale, tuple(-scale * v for v in head(src.rest, joint_src))), shift)
        return _affine(m, 1.0, head(tgt.rest, joint_tgt))

    # Feet and hands pinned by IK.
    report = {"scale": scale, "source_leg": src_leg, "target_leg": tgt_leg, "frames": N,
              "ik_failed_frames": [], "contacts": {}}
    limbs = []
    if opts.pin_feet:
        limbs += [("foot" + s, "shin" + s, "thigh" + s) for s in SIDES]
    if opts.pin_hands:
        limbs += [("hand" + s, "forearm" + s, "upper_arm" + s) for s in SIDES]
    limbs = [l for l in limbs if all(r in roles for r in l)]
    pins = {}
    if limbs and tgt.skeleton is not None:
        # the transferred pose: where the limbs' paths come from, and the IK's base pose
        base = poses_buffer(tgt, N, bases, (ht, root_loc))
        fk0 = tgt.skeleton.fk_batch(base)
        goals, targets_tracks, chain_bones = [], [], []
        for end, mid, top in limbs:
            e_s, e_t = roles[end][0], roles[end][1]
            m_t, t_t = roles[mid][1], roles[top][1]
            if tgt.parents[m_t] != t_t or e_t not in ancestors_closure_of(tgt, e_t, m_t):
                continue  # not a two-bone chain above the end (e.g. a twist bone between)
            # Contacts are found on the source's path scaled into the target's units; the pinned
            # path is where the rotation transfer puts the joint (the source's path seen through
            # the target's proportions: reachable by construction), held during contacts.
            src_path = mapped(position_track(src.world, src.n, e_s, N), e_s, e_t)
            path = position_track(fk0, tgt.n, e_t, N)
            if end.startswith("foot"):
                c = contacts(src_path, src.fps, leg, opts.height_threshold, opts.speed_threshold)
                report["contacts"][end] = sum(c)
                pins[end] = c
                if opts.lock_feet:
                    hip = position_track(fk0, tgt.n, t_t, N)
                    l1 = _norm(_sub(head(tgt.rest, m_t), head(tgt.rest, t_t)))
                    l2 = _norm(_sub(head(tgt.rest, e_t), head(tgt.rest, m_t)))
                    broken = _end_out_of_reach(path, hip, c, (l1 + l2) * (1.0 - REACH_MARGIN),
                                               abs(l1 - l2) + (l1 + l2) * REACH_MARGIN)
                    report.setdefault("contacts_ended_out_of_reach", {})[end] = len(broken)
                    path = lock_track(path, c, RELEASE_FRAMES, set(broken))
            else:
                path = src_path
            local = _marey.quat_rotate_batch(_qconj(rest_quat(tgt.rest, m_t)),
                                             array('d', _sub(head(tgt.rest, e_t), head(tgt.rest, m_t))))
            # The knee / elbow keeps the plane of the rotation transfer: a pole (Blender's
            # semantics: the chain root's X axis turns towards it) at the top bone's head plus
            # its X axis in the transferred pose, per frame (below, from one FK of all frames).
            if _norm(_sub(head(tgt.rest, e_t), _add3(head(tgt.rest, m_t), tuple(
                    tgt.lengths[m_t] * v for v in y_axis(tgt.rest, m_t))))) <= TAIL_JOINT_FRACTION * leg:
                # the end joint is the middle bone's tail: a tail goal, which marey's closed form
                # solves from each frame's transferred pose (no state between frames)
                goals.append({"bone": m_t, "chain": 2})
            else:
                goals.append({"bone": m_t, "chain": 2, "point": tuple(local)})
            targets_tracks.append((path, t_t))
            chain_bones += [m_t, t_t]
            report.setdefault("pinned", []).append(end)
        if goals:
            skel = tgt.skeleton
            for k in range(0, len(chain_bones), 2):
                _limb_joints(tgt, skel, fk0, N, chain_bones[k], chain_bones[k + 1],
                             roles_end=goals[k // 2])
            G = len(goals)
            targets = array('d', bytes(8 * N * G * 10))
            for k, (tr, _top) in enumerate(targets_tracks):
                for c in range(3):
                    targets[10 * k + c::10 * G] = tr[c::3]
                targets[10 * k + 3::10 * G] = array('d', [1.0]) * N
            ik = skel.ik(goals, tol=opts.ik_tolerance * leg, prefer="previous")
            out = array('d', bytes(8 * N * tgt.n * 4))
            res = ik.solve_frames(targets, base, out)
            report["ik_failed_frames"] = [f for f, ok in enumerate(res.frame_converged) if not ok]
            report["ik_max_error"] = res.max_position_error
            fixed = {}
            for b in chain_bones:
                q = array('d', bytes(8 * 4 * N))
                for c in range(4):
                    q[c::4] = out[4 * b + c::4 * tgt.n]
                fixed[b] = q
            wanted2 = {b: w for b, w in wanted.items() if b not in fixed}
            bases, world = inverse_fk(tgt, needed, wanted2, fixed, frames=N)
            # The geometry bones of the solved limbs (Rigify's ORG bones, which copy the
            # controls) follow the solved controls: W_g = W_t T0^-1 G0.
            moved = False
            for end, mid, top in limbs:
                for r in (mid, top):
                    s_, t_, g_ = roles[r]
                    if g_ != t_ and t_ in fixed:
                        k = _qmul(_qconj(rest_quat(tgt.rest, t_)), rest_quat(tgt.rest, g_))
                        wanted2[g_] = _marey.quat_mul_batch(world[t_], k)
                        moved = True
            if moved:
                bases, world = inverse_fk(tgt, needed, wanted2, fixed, frames=N)

    result = Result()
    result.scale, result.roles, result.alignment = scale, roles, C
    result.bases = {t: bases.get(t, array('d', IDENTITY) * N) for t in written}
    # every bone with a wanted rotation: the written ones and the geometry bones (Rigify's ORG
    # bones, which the rig's constraints make follow the controls): the quality's FK uses them
    result.all_bases = {b: q for b, q in bases.items()}
    # the hips mapped but not written (a conversion of the limbs only): no root motion
    result.root = (ht, root_loc) if "hips" not in unwritten else None
    result.root_path = mapped_root  # where the hips joint should be, frames*3
    result.world = world
    result.pins = pins
    result.report = report
    result.src_dirs, result.tgt_dirs = ds, dt
    result.bone_map = bone_map
    result.quality = quality(src, tgt, result)
    return result


def _limb_joints(tgt, skel, fk, N, mid, top, roles_end=None):
    """IK joints of a limb's two bones. The rig's own IK settings (lock_ik_*, limits, stiffness:
    tgt.ik_settings) where it has any; else the human model: the upper bone swings without
    twisting (lock Y) and the middle one is a hinge about the axis the transferred motion bends it
    about (the mean over frames, in its own frame), so the pinned limb has no free swivel and
    keeps the knee / elbow plane of the rotation transfer."""
    settings = getattr(tgt, "ik_settings", None) or {}
    own = settings.get(mid)
    if own is not None and any(own.get("lock", ())):
        for b in (top, mid):
            st = settings.get(b) or {}
            skel.set_joint(b, "spherical", lock=st.get("lock", (False, False, False)),
                           limits=st.get("limits"), stiffness=st.get("stiffness", (0.0, 0.0, 0.0)))
        return
    # bend axis n(f) = (mid head - top head) x (mid tail - mid head), in mid's frame, summed.
    a = _pure(_sub_tracks(position_track(fk, tgt.n, mid, N), position_track(fk, tgt.n, top, N)))
    tail = _tail_track(fk, tgt.n, mid, N, tgt.lengths[mid])
    b = _pure(_sub_tracks(tail, position_track(fk, tgt.n, mid, N)))
    ab = _marey.quat_mul_batch(a, b)  # (-a.b, a x b)
    q = rotation_track(fk, tgt.n, mid, N)
    n = array('d', bytes(8 * 3 * N))
    for c in range(3):
        n[c::3] = ab[1 + c::4]
    local = _marey.quat_rotate_batch(_conj_track(q), n)
    axis = (math.fsum(local[0::3]), math.fsum(local[1::3]), math.fsum(local[2::3]))
    settings_top = settings.get(top) or {}
    if _norm(axis) <= 1e-12:
        axis = (1.0, 0.0, 0.0)  # a straight limb all clip long: Blender's (and Rigify's) X hinge
    # Limits: from straight (minus the rest bend: the rest may be slightly bent) to folded, the
    # way the transfer bends it, so an out-of-reach target straightens the limb instead of
    # bending it backwards.
    top_dir = y_axis(tgt.rest, top)
    mid_dir = y_axis(tgt.rest, mid)
    rest_bend = _angle(top_dir, mid_dir)
    if ANALYTIC_FREE_KNEE:
        # marey's closed form (a tail goal on a free two-bone chain) bends the limb in the plane
        # of the frame's transferred pose: the knee / elbow plane of the source, no swivel drift
        skel.set_joint(mid, "spherical")
    else:
        skel.set_joint(mid, "revolute", axis=_unit(axis), limits=(-rest_bend, math.pi * 0.95))
    skel.set_joint(top, "spherical")


def _pure(v):
    """frames*3 vectors as pure quaternions (0, v)."""
    n = len(v) // 3
    out = array('d', bytes(8 * 4 * n))
    for c in range(3):
        out[1 + c::4] = v[c::3]
    return out


def _sub_tracks(a, b):
    return array('d', map(float.__sub__, a, b))


def _conj_track(q):
    out = array('d', q)
    for c in range(1, 4):
        out[c::4] = array('d', map(float.__neg__, q[c::4]))
    return out


def _tail_track(fk, n, i, N, length):
    out = array('d', bytes(8 * 3 * N))
    for r in range(3):
        out[r::3] = array('d', map(float.__add__, fk[16 * i + 4 * r + 3::16 * n],
                                   map(float(length).__mul__, fk[16 * i + 4 * r + 1::16 * n])))
    return out


def _track_angles(a, b):
    """Per element the angle between vector tracks a and b (frames*3 each), in C loops: the
    product of the pure quaternions (0, a)(0, b) = (-a.b, a x b), then atan2(|a x b|, a.b)."""
    ab = _marey.quat_mul_batch(_pure(a), _pure(b))
    cross = map(math.hypot, ab[1::4], ab[2::4], ab[3::4])
    return array('d', map(math.atan2, cross, map(float.__neg__, ab[0::4])))


def _rotation_angles(p, q):
    """Per element the rotation angle between unit quaternion tracks p and q: 2 acos |w| of
    p* q (clamped to 1 against rounding)."""
    w = _marey.quat_mul_batch(p, q, conjugate_a=True)[0::4]
    ones = array('d', [1.0]) * len(w)
    return array('d', map(float(2.0).__mul__, map(math.acos, map(min, map(abs, w), ones))))


def _angle(a, b):
    na, nb = _norm(a), _norm(b)
    if na == 0.0 or nb == 0.0:
        return 0.0
    return math.atan2(_norm(_cross(a, b)), _dot(a, b))


def quality(src, tgt, result):
    """The quality report from the target's FK of the result (marey's FK: Blender's rules)."""
    N = src.frames
    roles = result.roles
    poses = poses_buffer(tgt, N, result.all_bases, result.root)
    tw = tgt.skeleton.fk_batch(poses) if tgt.skeleton is not None else None
    per_bone = {}
    following = next_roles(src, tgt, roles)
    result.next_roles = following
    if tw is not None:
        for role, (s, t, g) in roles.items():
            nxt = following[role]
            angles = []
            # measured on the geometry bones (the joints; Rigify's ORG bones)
            sp = position_track(src.world, src.n, s, N)
            tp = position_track(tw, tgt.n, g, N)
            if nxt is not None and role != "hips":
                sn = position_track(src.world, src.n, roles[nxt][0], N)
                tn = position_track(tw, tgt.n, roles[nxt][2], N)
                angles = _track_angles(_sub_tracks(sn, sp), _sub_tracks(tn, tp))
            else:
                # The rotation itself: angle between source delta and target delta.
                sq = rotation_track(src.world, src.n, s, N)
                tq = rotation_track(tw, tgt.n, g, N)
                ks = _qconj(rest_quat(src.rest, s))
                kt = _qconj(rest_quat(tgt.rest, g))
                d_s = _marey.quat_mul_batch(_marey.quat_mul_batch(sq, ks), result.alignment[role])
                d_t = _marey.quat_mul_batch(tq, kt)
                angles = _rotation_angles(d_s, d_t)
            if angles:
                per_bone[tgt.names[t]] = {"role": role, "joint": tgt.names[g], "mean_deg": math.degrees(math.fsum(angles) / N),
                                          "max_deg": math.degrees(max(angles))}
    slide = {}
    for end, c in result.pins.items():
        if tw is None:
            break
        t = roles[end][1]
        p = position_track(tw, tgt.n, t, N)
        steps = [_norm(_sub(p[3 * f:3 * f + 3], p[3 * f - 3:3 * f])) for f in range(1, N) if c[f] and c[f - 1]]
        slide[end] = {"contact_frames": sum(c), "mean": sum(steps) / len(steps) if steps else 0.0,
                      "max": max(steps) if steps else 0.0,
                      "contacts": [f for f in range(N) if c[f]]}  # clip frames, 0-based
    root_err = 0.0
    if tw is not None:
        # the hips joint (the geometry bone) as the target's FK places it, against the source's
        # scaled root path
        hg = roles["hips"][2]
        got = position_track(tw, tgt.n, hg, N)
        d = _sub_tracks(got, result.root_path)
        root_err = max(map(math.hypot, d[0::3], d[1::3], d[2::3]), default=0.0)
    rep = dict(result.report)
    rep["bones"] = per_bone
    rep["foot_slide"] = slide
    rep["root_path_error"] = root_err
    if per_bone:
        rep["direction_error_deg"] = {"mean": sum(v["mean_deg"] for v in per_bone.values()) / len(per_bone),
                                      "max": max(v["max_deg"] for v in per_bone.values())}
    return rep


def format_quality(q, leg=None):
    lines = ["quality: %d frames, scale %.4g" % (q["frames"], q["scale"])]
    for name, v in sorted(q.get("bones", {}).items(), key=lambda kv: kv[1]["role"]):
        lines.append("  %-12s %-20s direction error mean %7.3f deg, max %7.3f deg"
                     % (v["role"], name, v["mean_deg"], v["max_deg"]))
    for end, s in q.get("foot_slide", {}).items():
        lines.append("  foot slide %s: %d contact frames, mean %.3g, max %.3g per frame%s"
                     % (end, s["contact_frames"], s["mean"], s["max"],
                        " (%.3g %% of the leg)" % (100 * s["max"] / leg) if leg else ""))
    lines.append("  root path error %.3g; IK not converged on %d frame(s)%s"
                 % (q.get("root_path_error", 0.0), len(q.get("ik_failed_frames", [])),
                    ": %s" % q["ik_failed_frames"][:20] if q.get("ik_failed_frames") else ""))
    return "\n".join(lines)
