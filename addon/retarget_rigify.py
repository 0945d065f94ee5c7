# SPDX-License-Identifier: GPL-3.0-or-later
"""Rigify's IK -> FK and FK -> IK conversion of an existing animation (issue #10 item 3).

    bpy.ops.marey.rigify_convert(direction='IK_TO_FK', frame_start=1, frame_end=250, limbs="arm.L")
    rigify_convert(rig, 'FK_TO_IK', 1, 250)                            # the same from scripts
    blender -b --python addon/cli.py -- rigify-convert --direction FK_TO_IK FILE.blend ...

Exact as Blender evaluates the deform bones: they follow Rigify's ORG bones, which copy the world
transforms of the FK controls or of the IK chain (Copy Transforms blended by the limb's IK_FK).
The wanted world matrices are Blender's evaluated ones (one foreach_get a frame in the frame_set
loop), turned into the controls' basis by Skeleton.basis_from_matrices with the rig's own
inherit-scale modes; the curves are written in bulk in one transaction (retarget.py's machinery).
"""
import json
import os
import sys
import time
from array import array

import bpy

from . import retarget_maps as RM
from .errors import MareyError, ReportingOperator
from .retarget import RESULT_PROP, RetargetError, _pick_rig
from .rig import Rig
from .sampling import frame_loop


# Rigify's limbs: the ORG bones (which the deform bones follow) copy the world transforms of the
# FK control (their first Copy Transforms) or of the IK chain (the second), blended by the
# switch bone's IK_FK. Names as Rigify's limbs generate them.
RIGIFY_LIMBS = {"arm": ("upper_arm", "forearm", "hand"), "leg": ("thigh", "shin", "foot", "toe")}
# A bend plane (or a pole offset) shorter than this fraction of the limb is degenerate.
POLE_DEGENERATE_FRACTION = 1e-9


def _copy_targets(pb):
    return [c.subtarget for c in pb.constraints if c.type == 'COPY_TRANSFORMS' and c.subtarget]


def rigify_limbs(obj, limbs=None):
    """The generated Rigify rig's limbs, as dicts: name ('arm.L'), switch (the bone holding IK_FK),
    org, fk, ik (per segment: ORG bone, its FK and IK sources), control (hand_ik / foot_ik),
    pole (the pole control), pole_mid (the IK bone whose IK constraint carries the pole)."""
    pbs = obj.pose.bones
    out = []
    for kind, segs in RIGIFY_LIMBS.items():
        for side in RM.SIDES:
            name = kind + side
            if limbs is not None and name not in limbs:
                continue
            switch = pbs.get(segs[0] + "_parent" + side)
            orgs = ["ORG-" + s + side for s in segs]
            if switch is None or "IK_FK" not in switch or not all(o in pbs for o in orgs[:3]):
                continue
            orgs = [o for o in orgs if o in pbs]
            src = [_copy_targets(pbs[o]) for o in orgs]
            if any(len(t) < 2 or t[0] not in pbs or t[1] not in pbs for t in src):
                raise RetargetError("'%s': %s does not copy an FK and an IK bone (not a Rigify limb)"
                                    % (obj.name, name))
            mid = pbs[src[1][1]]
            pole = next((c.pole_subtarget for c in mid.constraints if c.type == 'IK' and c.pole_subtarget), None)
            control = segs[2] + "_ik" + side
            if control not in pbs:
                raise RetargetError("'%s': %s has no IK control %s" % (obj.name, name, control))
            out.append({"name": name, "switch": switch.name, "org": orgs, "fk": [t[0] for t in src],
                        "ik": [t[1] for t in src], "control": control, "pole": pole})
    if limbs is not None:
        missing = set(limbs) - set(l["name"] for l in out)
        if missing:
            raise RetargetError("'%s' has no Rigify limb %s" % (obj.name, ", ".join(sorted(missing))))
    if not out:
        raise RetargetError("'%s' is not a generated Rigify rig (no limbs with an IK_FK switch)" % obj.name)
    return out


def _set_props(obj, values):
    """Custom properties (bone, prop, value) set in their own type; returns the old values."""
    old = []
    for bone, prop, value in values:
        pb = obj.pose.bones[bone]
        was = pb.get(prop)
        old.append((bone, prop, was))
        pb[prop] = type(was)(value) if isinstance(was, (bool, int, float)) else value
    # a custom property set from Python tags nothing: the rig's drivers would keep old values
    obj.update_tag()
    return old


def _col_major(m):
    return [m[r][c] for c in range(4) for r in range(4)]


def _pole_matrix(pbs, limb, pole_rest, size):
    """Where the pole goes so that Blender's IK bends the chain in the plane the ORG (FK) limb is
    in now. Blender's pole is equivariant: turning root, goal and pole about the root turns the
    solution alike; at rest (pole at its rest head) Rigify's IK gives the rest limb. So the pole
    is its rest offset from the root turned by the rotation taking the rest frame (root->goal
    axis u0, the root bone's X axis x0 made normal to it) onto the same frame of the posed limb."""
    from mathutils import Matrix
    root, goal = pbs[limb["org"][0]], pbs[limb["org"][2]]
    r0, g0, x0, p0 = pole_rest

    def frame(u, x):
        u = u.normalized()
        x = x - u * x.dot(u)
        if x.length < POLE_DEGENERATE_FRACTION * size:
            raise RetargetError("%s: the limb's X axis is along root->goal: no bend plane" % limb["name"])
        x.normalize()
        return Matrix((x, u, x.cross(u))).transposed()

    m = root.matrix
    rot = frame(goal.head - root.head, m.col[0].xyz) @ frame(g0 - r0, x0).transposed()
    pos = root.head + rot @ (p0 - r0)
    pm = pbs[limb["pole"]].matrix.copy()
    pm.translation = pos
    return pm


def rigify_convert(obj, direction, frame_start, frame_end, limbs=None, pole=True, scene=None, log=print):
    """Rigify's IK -> FK or FK -> IK conversion of an existing animation over [frame_start,
    frame_end], exact as Blender evaluates the deform bones (they follow the ORG bones, which copy
    the FK controls or the IK chain in world space).

    IK_TO_FK: sampled with the limbs on IK (IK_FK 0); each FK control keyed (rotation, and scale
    and location where unlocked: Blender's IK stretch scales the bones, which the FK chain takes
    as its controls' scale) so that its evaluated matrix is the ORG bone's; then IK_FK = 1.
    FK_TO_IK: sampled on FK (IK_FK 1); hand_ik / foot_ik keyed where the IK goal (the bone the ORG
    hand / foot copies, below the control) must be to sit on the FK hand / foot, the IK chain's
    root and the toe's IK control on their ORG bones, the pole in the FK limb's bend plane
    (_pole_matrix); then IK_FK = 0, pole_vector = 1. pole=False: no pole (pole_vector = 0), the
    chain's swivel is then the IK chain root's rotation, set to the FK one (Blender's IK starts
    from it; not exact: its iteration drifts, see the report).

    The bases come from Blender's evaluated matrices (one foreach_get a frame in the frame_set
    loop) through Skeleton.basis_from_matrices with the rig's own inherit-scale modes; bulk F-curve
    writes in a transaction (undoable, nothing written on failure: the switch values are put back).
    Keys of the written channels in the range are replaced; the rest of the action is kept."""
    from .bone_rotation import write_bone_rotation
    from .fcurves import bone_path, channel_fcurves, replace_keys
    from .rig import POSE_STRIDE, read_pose
    from .transaction import Transaction
    scene = scene or bpy.context.scene
    if obj is None or obj.type != 'ARMATURE':
        raise RetargetError("the target must be an armature")
    if direction not in ("IK_TO_FK", "FK_TO_IK"):
        raise RetargetError("direction must be IK_TO_FK or FK_TO_IK, not %r" % (direction,))
    frame_start, frame_end = int(frame_start), int(frame_end)
    if frame_end < frame_start:
        raise RetargetError("frame range %d-%d is empty" % (frame_start, frame_end))
    t0 = time.perf_counter()
    rig = Rig(obj)
    found = rigify_limbs(obj, limbs)
    pbs = obj.pose.bones
    to_fk = direction == "IK_TO_FK"
    # Phases: each a dict bone name -> what its evaluated matrix must become: an ORG bone's name
    # (its evaluated matrix) or ("control" | "pole", limb) (computed in the sampling loop). The
    # FK -> IK pole, chain root and toe hang from parents that follow hand_ik / foot_ik (the pole's
    # switchable parent, the limb's swing bone tracking the IK goal): they are sampled again once
    # the controls are written, the second phase.
    if to_fk:
        phases = [{fk: org for l in found for org, fk in zip(l["org"], l["fk"])}]
    else:
        first, second = {}, {}
        for l in found:
            first[l["control"]] = ("control", l)
            second[l["ik"][0]] = l["org"][0]  # the IK chain's root: its start (and the swivel, pole off)
            if len(l["org"]) > 3 and not l["ik"][3].startswith("MCH-"):
                second[l["ik"][3]] = l["org"][3]  # toe_ik
            if l["pole"] and pole:
                second[l["pole"]] = ("pole", l)
        phases = [first, second]
    written = {k: v for ph in phases for k, v in ph.items()}
    poles = set(l["pole"] for l in found if l["pole"] and pole)
    chain_roots = set(l["ik"][0] for l in found)
    plan = {}
    txn = Transaction(obj)
    for name in written:
        pb, bone = pbs[name], obj.data.bones[name]
        chans = []
        if name not in poles:
            chans.append("rotation")
            txn.bone_rotation(pb, pb.rotation_mode)
        if not bone.use_connect and not all(pb.lock_location):
            chans.append("location")
        # (FK -> IK leaves the IK chain root's scale: Blender's IK stretch would compound on it)
        if name not in poles and not all(pb.lock_scale) and (to_fk or name not in chain_roots):
            chans.append("scale")
        for c in ("location", "scale"):
            if c in chans:
                txn.channel(bone_path(name, c), 3)
        plan[name] = chans
    pole_rest = {}
    bones = obj.data.bones
    for l in found:
        if l["pole"] and pole and not to_fk:
            r, g = bones[l["org"][0]], bones[l["org"][2]]
            pole_rest[l["name"]] = (r.head_local.copy(), g.head_local.copy(),
                                    r.matrix_local.col[0].xyz.copy(), bones[l["pole"]].head_local.copy())
    frames = list(range(frame_start, frame_end + 1))
    keyf = array('d', (float(f) for f in frames))
    N, n, m = len(frames), rig.n, rig.n_pose
    skel = rig.skeleton()
    start_pose = read_pose(rig)
    current = scene.frame_current
    residual = 0.0

    def phase(todo):
        computed = [(name, spec) for name, spec in todo.items() if not isinstance(spec, str)]
        k = len(computed)
        row_of = {name: m + j for j, (name, _) in enumerate(computed)}
        # per frame: the pose bones' matrices (Blender's column-major order), then the computed ones
        per = array('f', bytes(4 * 16 * m))
        mats = array('f')

        def read(_k):
            pbs.foreach_get("matrix", per)
            mats.extend(per)
            for name, (what, l) in computed:
                if what == "control":
                    # the IK goal D (what the ORG hand / foot copies) hangs below the control C
                    # (through the foot roll): C_new = D_new D^-1 C
                    mat = pbs[l["org"][2]].matrix @ pbs[l["ik"][2]].matrix.inverted() @ pbs[name].matrix
                else:
                    mat = _pole_matrix(pbs, l, pole_rest[l["name"]], rig.size)
                mats.extend(_col_major(mat))

        frame_loop(scene, frames, read)
        targets = {rig.index[b]: (rig.pose_index[rig.index[spec]] if isinstance(spec, str) else row_of[b])
                   for b, spec in todo.items()}
        # Listed: the written bones (their wanted matrices) and every ancestor of them not below a
        # written bone (their evaluated matrices: Rigify's constrained parents). Bones between
        # written ones (MCH-hand_fk: inherit-scale NONE under the forearm) keep their basis and FK
        # carries them, as Blender does.
        below, need, listed = set(), set(), {}
        for i in range(n):
            p = rig.parents[i]
            if p >= 0 and (p in below or p in targets):
                below.add(i)
        for i in targets:
            j = rig.parents[i]
            while j >= 0 and j not in need:
                need.add(j)
                j = rig.parents[j]
        for i in sorted(need | set(targets)):
            if i in targets:
                listed[i] = targets[i]
            elif i not in below:
                listed[i] = rig.pose_index[i]
        base = array('d', start_pose) * N
        order = sorted(listed)
        try:
            res = skel.basis_from_matrices(mats, order, base, rows=[listed[i] for i in order],
                                           layout="column")
        except ValueError as err:
            raise RetargetError("'%s': Blender's evaluated pose cannot be converted (%s)" % (obj.name, err)) from None
        S = POSE_STRIDE * n
        for name in todo:
            o = POSE_STRIDE * rig.index[name]
            chans = plan[name]
            if "rotation" in chans:
                write_bone_rotation(obj, name, keyf, _column(base, S, o + 3, 4, N),
                                    frame_range=(keyf[0], keyf[-1]), mode=pbs[name].rotation_mode)
            for c, off in (("location", 0), ("scale", 7)):
                if c in chans:
                    fcs = channel_fcurves(obj, bone_path(name, c), 3, group=name, create=True)
                    replace_keys(fcs, keyf, _column(base, S, o + off, 3, N), 3,
                                 frame_range=(keyf[0], keyf[-1]))
        return res

    # sampled on the side converted from: pure IK (IK_FK 0) or pure FK (IK_FK 1)
    old = _set_props(obj, [(l["switch"], "IK_FK", 0.0 if to_fk else 1.0) for l in found])
    try:
        with txn:
            for todo in phases:
                residual = max(residual, phase(todo))
    except BaseException:
        _set_props(obj, [(b, p, v) for b, p, v in old if v is not None])
        scene.frame_set(current)
        raise
    after = [(l["switch"], "IK_FK", 1.0 if to_fk else 0.0) for l in found]
    if not to_fk:
        after += [(l["switch"], "pole_vector", 1 if pole else 0) for l in found
                  if l["pole"] and "pole_vector" in pbs[l["switch"]]]
    _set_props(obj, after)
    scene.frame_set(current)
    t1 = time.perf_counter()
    summary = {"direction": direction, "target": obj.name, "frames": [frame_start, frame_end],
               "limbs": [l["name"] for l in found], "written_bones": sorted(written),
               "properties": [list(p) for p in after], "basis_residual": residual,
               "samplings": len(phases), "seconds": {"total": t1 - t0}}
    log("marey %s on %s, frames %d-%d: %s; wrote %s; set %s" % (
        direction, obj.name, frame_start, frame_end, ", ".join(summary["limbs"]),
        ", ".join(sorted(written)), ", ".join("%s[%r] = %g" % p for p in after)))
    scene[RESULT_PROP] = json.dumps(summary)
    return summary


def _column(base, stride, offset, width, N):
    """Channels offset..offset+width of one bone from every frame of a pose buffer (N x stride)."""
    out = array('d', bytes(8 * width * N))
    for c in range(width):
        out[c::width] = base[offset + c::stride][:N]
    return out


def rigify_ik_to_fk(obj, frame_start, frame_end, scene=None, log=print, limbs=None):
    """rigify_convert(obj, 'IK_TO_FK', ...)."""
    return rigify_convert(obj, "IK_TO_FK", frame_start, frame_end, limbs=limbs, scene=scene, log=log)


def rigify_fk_to_ik(obj, frame_start, frame_end, scene=None, log=print, limbs=None):
    """rigify_convert(obj, 'FK_TO_IK', ...)."""
    return rigify_convert(obj, "FK_TO_IK", frame_start, frame_end, limbs=limbs, scene=scene, log=log)


class MAREY_OT_rigify_convert(ReportingOperator, bpy.types.Operator):
    """Rigify: convert the active generated rig's animation between IK and FK controls over a frame
    range, exact as Blender evaluates the deform bones, and switch the limbs"""
    bl_idname = "marey.rigify_convert"
    bl_label = "Convert Rigify IK/FK Animation"
    bl_options = {'REGISTER', 'UNDO'}

    direction: bpy.props.EnumProperty(name="Direction", items=[
        ("IK_TO_FK", "IK to FK", "key the FK controls from the IK animation, switch to FK"),
        ("FK_TO_IK", "FK to IK", "key hand_ik / foot_ik and poles from the FK animation, switch to IK")],
        default="IK_TO_FK")
    target: bpy.props.StringProperty(name="Rig", default="", description="default: the active object")
    frame_start: bpy.props.IntProperty(name="Start", default=0, description="0: the scene's start")
    frame_end: bpy.props.IntProperty(name="End", default=0, description="0: the scene's end")
    limbs: bpy.props.StringProperty(name="Limbs", default="",
                                    description="comma-separated, e.g. arm.L,leg.R (empty: all)")
    use_pole: bpy.props.BoolProperty(name="Poles", default=True,
                                     description="FK to IK: poles in the FK bend plane (else the IK chain's rotation)")

    def run(self, context):
        scene = context.scene
        obj = bpy.data.objects.get(self.target) if self.target else context.active_object
        if obj is None or obj.type != 'ARMATURE':
            raise RetargetError("no rig (make a generated Rigify rig active or give target=)")
        lo = self.frame_start or scene.frame_start
        hi = self.frame_end or scene.frame_end
        limbs = [l.strip() for l in self.limbs.split(",") if l.strip()] or None
        summary = rigify_convert(obj, self.direction, lo, hi, limbs=limbs, pole=self.use_pole, scene=scene)
        self.report({'INFO'}, "%s: %s over frames %d-%d (%s) in %.3f s" % (
            obj.name, self.direction, lo, hi, ", ".join(summary["limbs"]), summary["seconds"]["total"]))
        return {'FINISHED'}


classes = (MAREY_OT_rigify_convert,)


# --------------------------------------------------------------------------------------------
# The CLI: cli.py rigify-convert
# --------------------------------------------------------------------------------------------

def cli_arguments(parser):
    parser.add_argument("files", nargs="+", metavar="FILE.blend", help="files with a generated Rigify rig")
    parser.add_argument("--direction", type=str.upper, required=True, choices=["IK_TO_FK", "FK_TO_IK"])
    parser.add_argument("--rig", default=None, help="the rig object (default: the armature with Rigify limbs)")
    parser.add_argument("--frame-start", type=int, default=None, help="default: the scene's")
    parser.add_argument("--frame-end", type=int, default=None, help="default: the scene's")
    parser.add_argument("--limbs", default="", help="comma-separated, e.g. arm.L,leg.R (default: all)")
    parser.add_argument("--out-dir", default=None, help="default: beside each file, as NAME.marey.blend")
    parser.add_argument("--summary", default=None, help="also write the JSON summary here")


def cli_run(args):
    """rigify-convert: each file's rig converted, saved as NAME.marey.blend (never over an input)."""
    from . import cli
    entries = []
    inputs = {os.path.realpath(f) for f in args.files}
    for path in args.files:
        stem = os.path.splitext(os.path.basename(path))[0]
        out = os.path.join(os.path.abspath(args.out_dir or os.path.dirname(os.path.abspath(path))),
                           stem + ".marey.blend")
        entry = {"input": os.path.abspath(path), "output": None, "status": "failed", "error": None}
        try:
            if os.path.realpath(out) in inputs:
                raise RetargetError("the output %s would overwrite an input" % out)
            if not os.path.isfile(path):
                raise RetargetError("no such file: %s" % path)
            try:
                bpy.ops.wm.open_mainfile(filepath=os.path.abspath(path), load_ui=False)
            except RuntimeError as e:
                raise RetargetError("cannot open %s: %s" % (path, str(e).strip()))
            if args.rig:
                obj = _pick_rig(args.rig)
            else:
                rigs = [o for o in bpy.data.objects if o.type == 'ARMATURE'
                        and any("IK_FK" in pb for pb in o.pose.bones)]
                if not rigs:
                    raise RetargetError("%s has no generated Rigify rig" % path)
                obj = rigs[0]
            scene = bpy.context.scene
            limbs = [l.strip() for l in args.limbs.split(",") if l.strip()] or None
            entry["result"] = rigify_convert(
                obj, args.direction, args.frame_start if args.frame_start is not None else scene.frame_start,
                args.frame_end if args.frame_end is not None else scene.frame_end, limbs=limbs, scene=scene,
                log=lambda text: print(text, file=sys.stderr))
            os.makedirs(os.path.dirname(out), exist_ok=True)
            bpy.ops.wm.save_as_mainfile(filepath=out, check_existing=False, copy=True)
            entry.update(status="ok", output=out)
        except MareyError as e:
            entry["error"] = str(e)
        entries.append(entry)
        print("marey rigify-convert %s: %s%s" % (entry["status"], path, ": " + entry["error"] if entry["error"] else ""),
              file=sys.stderr)
    ok = all(e["status"] == "ok" for e in entries)
    cli.emit_summary({"command": "rigify-convert", "ok": ok, "failed": sum(not e["status"] == "ok" for e in entries),
                      "files": entries}, args.summary)
    return cli.EXIT_OK if ok else cli.EXIT_FAILED
