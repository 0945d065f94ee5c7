# SPDX-License-Identifier: GPL-3.0-or-later
"""Measures of a retargeted rig as Blender evaluates it (a helper of test_retarget.py and
tests/bench/bench_retarget.py, not a test file).

bone_direction_errors(scene, obj, source, pairs, frames): per role, the angle between the
source's joint direction (its joint to the next mapped joint, from the source's own pose
matrices: the BVH clip's FK) and the target's, read from Blender's evaluation of the target
(scene.frame_set, pose bone heads in one foreach_get a frame) on the joint bones (Rigify's ORG
bones, which the deform bones follow). A role without a next joint (hand, head, toe) compares
bone Y axes (its tail minus head). Returns {role: (mean_deg, max_deg)}.

foot_slide(...): per foot, the distance its joint moves between consecutive contact frames.
"""
import math
from array import array

NEXT = {"hips": ("spine", "spine1", "chest", "neck"), "spine": ("spine1", "chest", "neck"),
        "spine1": ("chest", "neck"), "chest": ("neck", "head"), "neck": ("head",), "head": ()}
for _s in (".L", ".R"):
    NEXT.update({"shoulder" + _s: ("upper_arm" + _s,), "upper_arm" + _s: ("forearm" + _s, "hand" + _s),
                 "forearm" + _s: ("hand" + _s,), "hand" + _s: (),
                 "thigh" + _s: ("shin" + _s, "foot" + _s), "shin" + _s: ("foot" + _s,),
                 "foot" + _s: ("toe" + _s,), "toe" + _s: ()})


def _angle(a, b):
    cx = a[1] * b[2] - a[2] * b[1]
    cy = a[2] * b[0] - a[0] * b[2]
    cz = a[0] * b[1] - a[1] * b[0]
    return math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), a[0] * b[0] + a[1] * b[1] + a[2] * b[2])


def evaluated_heads_tails(scene, obj, frames):
    """{frame: (heads, tails)} as flat float32 arrays in pose.bones order (Blender's evaluation)."""
    n = len(obj.pose.bones)
    out = {}
    for f in frames:
        scene.frame_set(f)
        h, t = array('f', bytes(12 * n)), array('f', bytes(12 * n))
        obj.pose.bones.foreach_get("head", h)
        obj.pose.bones.foreach_get("tail", t)
        out[f] = (h, t)
    return out


def bone_direction_errors(scene, obj, source, roles, frames, first_frame=1, next_roles=None):
    """roles: {role: (source bone name, target joint bone name)}; source: a Source (its world
    matrices); frames: the clip frames (0-based) to check, keyed at first_frame + k; next_roles:
    role -> the role whose joint gives its direction (None: the bone's Y axis), default NEXT's
    first mapped role (a retarget summary's "next_roles" skips joints at the same place)."""
    index = {pb.name: i for i, pb in enumerate(obj.pose.bones)}
    n_s = source.n
    ev = evaluated_heads_tails(scene, obj, [first_frame + k for k in frames])
    result = {}
    for role, (s_name, t_name) in roles.items():
        nxt = (next_roles.get(role) if next_roles is not None
               else next((r for r in NEXT.get(role, ()) if r in roles), None))
        s, t = source.index[s_name], index[t_name]
        angles = []
        for k in frames:
            h, tl = ev[first_frame + k]
            w = source.world
            o = 16 * (k * n_s + s)
            if nxt is not None:
                s2 = source.index[roles[nxt][0]]
                o2 = 16 * (k * n_s + s2)
                sd = (w[o2 + 3] - w[o + 3], w[o2 + 7] - w[o + 7], w[o2 + 11] - w[o + 11])
                t2 = index[roles[nxt][1]]
                td = (h[3 * t2] - h[3 * t], h[3 * t2 + 1] - h[3 * t + 1], h[3 * t2 + 2] - h[3 * t + 2])
            else:
                sd = (w[o + 1], w[o + 5], w[o + 9])
                td = (tl[3 * t] - h[3 * t], tl[3 * t + 1] - h[3 * t + 1], tl[3 * t + 2] - h[3 * t + 2])
            angles.append(_angle(sd, td))
        result[role] = (math.degrees(sum(angles) / len(angles)), math.degrees(max(angles)))
    return result


def foot_slide(scene, obj, bone, contact, first_frame=1):
    """Per frame step of the bone's head between consecutive contact frames (Blender's
    evaluation): (mean, max, count)."""
    pb = obj.pose.bones[bone]
    steps = []
    prev = None
    for k, c in enumerate(contact):
        if not c:
            prev = None
            continue
        scene.frame_set(first_frame + k)
        p = pb.head.copy()
        if prev is not None:
            steps.append((p - prev).length)
        prev = p
    if not steps:
        return 0.0, 0.0, 0
    return sum(steps) / len(steps), max(steps), len(steps)
