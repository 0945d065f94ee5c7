# SPDX-License-Identifier: GPL-3.0-or-later
"""Why marey's bakes miss on Rigify's limbs (issue #9 step 1): measured, cause by cause.

    blender -b --factory-startup --python tests/tools/rigify_diagnose.py [-- --quick | --other KIND...]

Build the module first (``/usr/bin/python3 setup.py build_ext --inplace``). The script generates
Rigify's human rig (tests/blender/rigify_rigs.py), keys the four limb IK controls (hand_ik.L/R,
foot_ik.L/R) over 20 frames at seeded random offsets from rest (armature space: x, y in
[-A, A], z in [-2A/3, A]; A = 0.12 as in the issue, and 0.03 where every target is in reach),
runs ``marey.bake_ik`` with the rig's own IK constraints as goals, and measures Blender's
evaluation of the baked curves with the IK muted (constraints and the drivers on their `mute`)
against the targets and against Blender's own IK. Then each suspected cause is isolated by an
experiment that fixes it by hand: the numbers before and after are printed as ``RESULT`` lines
(the text in tests/tools/RIGIFY_NOTES.md quotes them).

All lengths are fractions of the limb's chain length (sum of the two IK bones' rest lengths).
"""
import json
import math
import os
import random
import shutil
import sys
import tempfile
import time

import bpy
import addon_utils

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.join(REPO, "tests", "blender"))
import rigify_rigs  # noqa: E402

SEED = 20261218
FRAMES = list(range(1, 21))
CONTROLS = ("hand_ik.L", "hand_ik.R", "foot_ik.L", "foot_ik.R")


def result(key, value):
    print("RESULT %-44s %s" % (key, value), flush=True)


# --- the add-on, enabled as tests/blender/conftest.py does it ---------------------------------
def enable_marey():
    scripts = tempfile.mkdtemp(prefix="marey_diag_")
    os.mkdir(os.path.join(scripts, "addons"))
    link = os.path.join(scripts, "addons", "marey")
    try:
        os.symlink(os.path.join(REPO, "addon"), link, target_is_directory=True)
    except OSError:
        shutil.copytree(os.path.join(REPO, "addon"), link)
    prefs = bpy.context.preferences
    prefs.use_preferences_save = False
    prefs.filepaths.script_directory = scripts
    bpy.utils.refresh_script_paths()
    if os.path.join(scripts, "addons") not in sys.path:
        sys.path.insert(0, os.path.join(scripts, "addons"))
    errors = []
    mod = addon_utils.enable("marey", default_set=True, handle_error=errors.append)
    if mod is None or errors:
        raise SystemExit("rigify_diagnose: enabling marey failed: %r" % (errors,))
    import marey.goals  # noqa: F401  (the operators import them lazily; the experiments use them)
    import marey.rig  # noqa: F401
    return sys.modules["marey"]


# --- the limbs: IK constraints, chains, switches -----------------------------------------------
Limb, limbs_of = rigify_rigs.Limb, rigify_rigs.limbs_of


def mute_drivers(rig, limbs, mute):
    """Mute (or unmute) the drivers on the limbs' IK constraints' `mute` flags; returns their count."""
    count = 0
    for fc in rig.animation_data.drivers:
        for lb in limbs:
            if fc.data_path.startswith('pose.bones["%s"].constraints[' % lb.ik_bone) and fc.data_path.endswith(".mute"):
                fc.mute = mute
                count += 1
    return count


def set_ik_muted(rig, limbs, muted):
    """muted True: every limb IK constraint and its mute driver off (the "IK muted" evaluation)."""
    mute_drivers(rig, limbs, muted)
    if muted:
        for lb in limbs:
            for c in lb.cons:
                rig.pose.bones[lb.ik_bone].constraints[c].mute = True


def set_switch(rig, limbs, prop, value):
    for lb in limbs:
        if lb.settings is not None:
            rig.pose.bones[lb.settings][prop] = value


# --- animation --------------------------------------------------------------------------------
def animate(rig, amplitude, seed=SEED):
    """Key the four IK controls at seeded random armature-space offsets from rest."""
    rng = random.Random(seed)
    from mathutils import Vector
    for name in CONTROLS:
        pb = rig.pose.bones[name]
        to_local = pb.bone.matrix_local.to_3x3().inverted()
        for f in FRAMES:
            off = Vector((rng.uniform(-amplitude, amplitude), rng.uniform(-amplitude, amplitude),
                          rng.uniform(-2.0 * amplitude / 3.0, amplitude)))
            pb.location = to_local @ off
            pb.keyframe_insert("location", frame=f)


# --- measuring Blender's evaluation ------------------------------------------------------------
def evaluate(rig, limbs):
    """Per frame and limb: (tip, target, elbow, root, pole) in armature space, as Blender evaluates now."""
    return rigify_rigs.evaluate(rig, limbs, FRAMES)


def tip_errors(ev, limbs):
    return [[(t - g).length / lb.length for (t, g, _, _, _), lb in zip(row, limbs)] for row in ev]


def reach_flags(ev, limbs):
    """Per frame and limb: whether the target is within the unstretched chain's reach."""
    out = []
    for row in ev:
        out.append([(g - r).length <= lb.length for (_, g, _, r, _), lb in zip(row, limbs)])
    return out


def elbow_errors(ev, ref, limbs):
    return [[(a[2] - b[2]).length / lb.length for a, b, lb in zip(r1, r2, limbs)] for r1, r2 in zip(ev, ref)]


def pole_plane_angles(ev):
    """Per frame and limb: degrees between the elbow and the pole, both seen along the root->tip
    line (0: the elbow is in the plane of the chain's line and the pole, on the pole's side)."""
    out = []
    for row in ev:
        r_out = []
        for tip, _, elbow, root, pole in row:
            if pole is None:
                r_out.append(float("nan"))
                continue
            axis = (tip - root).normalized()
            e = (elbow - root) - axis * (elbow - root).dot(axis)
            p = (pole - root) - axis * (pole - root).dot(axis)
            r_out.append(math.degrees(e.angle(p)) if e.length > 0 and p.length > 0 else float("nan"))
        out.append(r_out)
    return out


def masked(rows, mask):
    return [[v for v, m in zip(r, mr) if m] or [0.0] for r, mr in zip(rows, mask)]


def worst(rows):
    return max(max(r) for r in rows)


def summary(rows):
    flat = sorted(v for r in rows for v in r)
    return "max %.3g median %.3g min %.3g" % (flat[-1], flat[len(flat) // 2], flat[0])


# --- one experiment: fresh rig, animation, optional hand fixes, bake, measure ------------------
def fresh_rig(amplitude, pole, ik_stretch=1.0, chain_stretch=None):
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    rig = rigify_rigs.generated_rig("human")
    limbs = limbs_of(rig)
    set_switch(rig, limbs, "pole_vector", bool(pole))
    set_switch(rig, limbs, "IK_Stretch", float(ik_stretch))
    if chain_stretch is not None:
        for lb in limbs:
            for n in lb.chain:
                rig.pose.bones[n].ik_stretch = chain_stretch
    animate(rig, amplitude)
    bpy.context.scene.frame_start, bpy.context.scene.frame_end = FRAMES[0], FRAMES[-1]
    bpy.context.scene.frame_set(FRAMES[0])
    return rig, limbs


def blender_reference(rig, limbs):
    """Blender's own IK (drivers live): per-frame tips/elbows."""
    return evaluate(rig, limbs)


def visual_basis_patch(marey, which):
    """Replace marey.sampling.sample with one that, after sampling, overwrites the base pose of the
    chains' ancestors with what Blender evaluated (pose-space matrix -> the LOCAL-space transform
    that reproduces it through Blender's parenting: Object.convert_space). which='ancestors': every
    non-chain bone the solve reads; 'swing': only each chain root's parent."""
    G, S = marey.goals, marey.sampling
    original = S.sample

    def sample(scene, rig, goals, frames, **kw):
        targets, base = original(scene, rig, goals, frames, **kw)
        chain = set(G.chain_bones(goals))
        if which == "swing":
            bones = sorted({rig.parents[g.bones[-1]] for g in goals} - {-1})
        else:
            bones = [i for i in G.pose_bones_needed(rig, goals) if i not in chain]
        n = rig.n
        obj = rig.obj
        for k, f in enumerate(frames):
            scene.frame_set(int(f))
            for i in bones:
                pb = obj.pose.bones[rig.names[i]]
                m = obj.convert_space(pose_bone=pb, matrix=pb.matrix, from_space='POSE', to_space='LOCAL')
                loc, q, s = m.decompose()
                o = (k * n + i) * 10
                base[o:o + 10] = type(base)('d', (loc[0], loc[1], loc[2], q[0], q[1], q[2], q[3], s[0], s[1], s[2]))
        return targets, base

    S.sample = sample
    return lambda: setattr(S, "sample", original)


def bake(rig, **kw):
    bpy.context.view_layer.objects.active = rig
    t0 = time.perf_counter()
    r = bpy.ops.marey.bake_ik(frame_start=FRAMES[0], frame_end=FRAMES[-1], **kw)
    dt = time.perf_counter() - t0
    info = json.loads(bpy.context.scene.get("marey_bake_last", "{}"))
    return r, info, dt


def bake_patched(marey, rig, patch, **kw):
    """bake() with sampling.sample patched by visual_basis_patch(patch) (None: unpatched)."""
    undo = visual_basis_patch(marey, patch) if patch else None
    try:
        return bake(rig, **kw)
    finally:
        if undo:
            undo()


def run(marey, label, amplitude=0.12, pole=False, patch=None, ik_stretch=1.0, chain_stretch=None,
        drivers_live_after=False, **bake_kw):
    rig, limbs = fresh_rig(amplitude, pole, ik_stretch, chain_stretch)
    ref = blender_reference(rig, limbs)
    r, info, dt = bake_patched(marey, rig, patch, **bake_kw)
    if not drivers_live_after:
        set_ik_muted(rig, limbs, True)
    ev = evaluate(rig, limbs)
    errs = tip_errors(ev, limbs)
    blender = tip_errors(ref, limbs)
    good = [[b <= 1e-4 for b in row] for row in blender]
    on_good = [max([e for e, ok in zip(er, gr) if ok] or [0.0]) for er, gr in zip(errs, good)]
    res = {
        "op": sorted(r), "converged": "%s/%s" % (info.get("converged_frames"), info.get("frames")),
        "marey_max_err": info.get("max_position_error", float("nan")) / max(lb.length for lb in limbs),
        "baked_tip": summary(errs), "blender_ik_tip": summary(blender),
        "baked_tip_where_blender_reaches": max(on_good),
        "blender_reaches": sum(map(sum, good)), "in_reach": sum(map(sum, reach_flags(ref, limbs))),
        "elbow_vs_blender": summary(elbow_errors(ev, ref, limbs)),
        "elbow_vs_blender_in_reach": summary(masked(elbow_errors(ev, ref, limbs), reach_flags(ref, limbs))),
        "elbow_vs_blender_out_of_reach": summary(masked(elbow_errors(ev, ref, limbs),
                                                        [[not x for x in r] for r in reach_flags(ref, limbs)])),
        "sampling": info.get("sampling"), "bones": info.get("bones"), "seconds": round(dt, 3),
    }
    if pole:
        res["pole_plane_deg_blender"] = summary(pole_plane_angles(ref))
        res["pole_plane_deg_baked"] = summary(pole_plane_angles(ev))
    for k, v in res.items():
        result("%s: %s" % (label, k), v)
    return rig, limbs, res


# --- the experiments ---------------------------------------------------------------------------
def experiment_sampling(marey):
    """What sampling mutes, and whether the drivers switch it back on while it samples."""
    rig, limbs = fresh_rig(0.12, False)
    R, G = marey.rig, marey.goals
    r = R.Rig(rig)
    goals = G.constraint_goals(r)
    cons, reason = marey.sampling.sampling_plan(r, goals)
    kinds = {}
    for c in cons:
        kinds[c.type] = kinds.get(c.type, 0) + 1
    result("sampling_plan: goals", len(goals))
    result("sampling_plan: muted constraints by type", kinds)
    result("sampling_plan: reason", reason)
    # the dependency the plan found: Armature-constraint parents (Rigify's parent switch) list
    # bones the IK moves as zero-weight targets
    moved = {r.names[i] for i in G.chain_bones(goals)}
    for b in rig.data.bones:
        if any(p.name in moved for p in b.parent_recursive):
            moved.add(b.name)
    for pb in rig.pose.bones:
        for c in pb.constraints:
            if c.type == 'ARMATURE':
                hit = [(t.subtarget, round(t.weight, 3)) for t in c.targets if t.subtarget in moved]
                if hit:
                    result("sampling_plan: Armature %s on %s reads moved bones" % (c.name, pb.name), hit)
            elif getattr(c, "subtarget", "") in moved and pb.name not in moved:
                result("sampling_plan: %s on %s reads moved bone" % (c.type, pb.name),
                       (c.subtarget, round(c.influence, 3)))
    scene = bpy.context.scene
    # the sampled numbers with the rig's IK live vs muted for good (drivers muted too)
    t_live, b_live = marey.sampling.sample(scene, r, goals, [float(f) for f in FRAMES], mute=False)
    set_ik_muted(rig, limbs, True)
    t_mute, b_mute = marey.sampling.sample(scene, r, goals, [float(f) for f in FRAMES], mute=False)
    result("sampling: max |targets(IK live) - targets(IK muted)|", max(abs(a - b) for a, b in zip(t_live, t_mute)))
    result("sampling: max |base(IK live) - base(IK muted)|", max(abs(a - b) for a, b in zip(b_live, b_mute)))
    # which constraints the solved chains' ancestors carry (the core's FK ignores all of them)
    ancestors = set()
    for g in goals:
        for i in G.pose_bones_needed(r, [g]):
            if i not in g.bones:
                ancestors.add(r.names[i])
    cons_on = {}
    for name in sorted(ancestors):
        for c in rig.pose.bones[name].constraints:
            cons_on.setdefault(c.type, []).append(name)
    result("ancestors of the chains", len(ancestors))
    result("constraints on the ancestors", {k: len(v) for k, v in cons_on.items()})
    result("damped-track ancestors", cons_on.get("DAMPED_TRACK"))
    return rig, limbs, r, goals


def experiment_fk_vs_blender(marey, rig, limbs, r, goals):
    """The core's FK of each chain root's parent from the sampled basis vs Blender's evaluation."""
    G = marey.goals
    from array import array
    scene = bpy.context.scene
    set_ik_muted(rig, limbs, True)
    _, base = marey.sampling.sample(scene, r, goals, [float(f) for f in FRAMES])
    skel = r.skeleton()
    n = r.n
    worst_pos, worst_ang = 0.0, 0.0
    per_bone = {}
    for k, f in enumerate(FRAMES):
        pose = base[k * n * 10:(k + 1) * n * 10]
        mats = array('d', bytes(8 * 16 * n))
        skel.fk(pose, mats)
        scene.frame_set(f)
        for g in goals:
            i = r.parents[g.bones[-1]]
            name = r.names[i]
            m = [mats[16 * i + c] for c in range(16)]
            pb = rig.pose.bones[name]
            bm = pb.matrix
            from mathutils import Matrix
            mm = Matrix([m[0:4], m[4:8], m[8:12], m[12:16]])
            ang = math.degrees(mm.to_quaternion().rotation_difference(bm.to_quaternion()).angle)
            dp = (mm.to_translation() - bm.to_translation()).length
            per_bone[name] = max(per_bone.get(name, 0.0), ang)
            worst_ang, worst_pos = max(worst_ang, ang), max(worst_pos, dp)
    result("core FK vs Blender, chain root parents: max angle deg", round(worst_ang, 3))
    result("core FK vs Blender, chain root parents: max position", "%.3g" % worst_pos)
    result("core FK vs Blender, per parent (deg)", {k: round(v, 2) for k, v in per_bone.items()})


def experiment_baked_bones(rig, limbs):
    """After a bake (IK muted), do the ORG/DEF bones follow the baked MCH chain exactly?"""
    scene = bpy.context.scene
    worst = 0.0
    for f in FRAMES:
        scene.frame_set(f)
        for lb in limbs:
            org = "ORG-" + lb.chain[0].replace("MCH-", "").replace("_ik", "")
            if org not in rig.pose.bones:
                continue
            worst = max(worst, (rig.pose.bones[org].tail - rig.pose.bones[lb.chain[0]].tail).length / lb.length)
    result("ORG tail vs baked MCH chain tail (max, of chain)", "%.3g" % worst)


def experiment_drivers(marey):
    """After a bake with mute_constraints: does the IK stay muted once Blender re-evaluates?"""
    rig, limbs = fresh_rig(0.03, False)
    bake(rig, mute_constraints=True)
    names = [(lb.ik_bone, lb.cons[0]) for lb in limbs]
    right_after = [rig.pose.bones[b].constraints[c].mute for b, c in names]
    bpy.context.scene.frame_set(5)
    after_eval = [rig.pose.bones[b].constraints[c].mute for b, c in names]
    result("drivers: IK mute right after bake", right_after)
    result("drivers: IK mute after frame_set", after_eval)
    ev = evaluate(rig, limbs)
    result("drivers: tip vs target with drivers live (Blender's IK shows)", summary(tip_errors(ev, limbs)))


def experiment_stretch_in_reach(rig, limbs):
    """Blender's IK with use_stretch and ik_stretch 0.1 scales the chain bones even for targets in
    reach (its damped least squares spreads every step over the stretch DOFs too): the bones'
    pose-space length over their rest length, on frames whose target is in reach."""
    scene = bpy.context.scene
    ref = evaluate(rig, limbs)
    reach = reach_flags(ref, limbs)
    lo, hi = float("inf"), 0.0
    for k, f in enumerate(FRAMES):
        scene.frame_set(f)
        for lb, ok in zip(limbs, reach[k]):
            if not ok:
                continue
            for n in lb.chain:
                pb = rig.pose.bones[n]
                factor = (pb.tail - pb.head).length / rig.data.bones[n].length
                lo, hi = min(lo, factor), max(hi, factor)
    result("Blender IK stretch factor of chain bones, targets in reach", "min %.5f max %.5f" % (lo, hi))


# --- the closed form (csrc/ik_twobone.c) against Blender's IK on the Rigify limbs ---------------
def twobone_lib():
    """Build csrc/ik_twobone.c (+ rotation.c, status.c) as a shared library for ctypes; None if no
    C compiler."""
    import ctypes
    import subprocess
    out = os.path.join(tempfile.mkdtemp(prefix="marey_tb_"), "libtwobone.so")
    src = [os.path.join(REPO, "csrc", f) for f in ("ik_twobone.c", "rotation.c", "status.c")]
    try:
        subprocess.run(["cc", "-std=c11", "-O2", "-fPIC", "-shared", "-ffp-contract=off",
                        "-I" + os.path.join(REPO, "csrc"), "-o", out] + src + ["-lm"], check=True)
    except (OSError, subprocess.CalledProcessError) as err:
        result("closed form: no library", err)
        return None
    lib = ctypes.CDLL(out)
    D3, D4 = ctypes.c_double * 3, ctypes.c_double * 4

    class Chain(ctypes.Structure):
        _fields_ = [("root", D3), ("q1", D4), ("q2", D4), ("len1", ctypes.c_double),
                    ("len2", ctypes.c_double), ("hinge", ctypes.c_int), ("hinge_axis", D3),
                    ("use_limit", ctypes.c_int), ("limit_min", ctypes.c_double),
                    ("limit_max", ctypes.c_double), ("stretch_max", ctypes.c_double)]

    class Goal(ctypes.Structure):
        _fields_ = [("target", D3), ("use_pole", ctypes.c_int), ("pole", D3),
                    ("pole_angle", ctypes.c_double), ("use_prev", ctypes.c_int), ("prev_normal", D3)]

    class Result(ctypes.Structure):
        _fields_ = [("q1", D4), ("q2", D4), ("elbow", D3), ("tip", D3), ("normal", D3),
                    ("theta", ctypes.c_double), ("stretch", ctypes.c_double), ("flags", ctypes.c_uint)]

    lib.mr_twobone_solve.restype = ctypes.c_int
    lib.mr_twobone_solve.argtypes = [ctypes.POINTER(Chain), ctypes.POINTER(Goal), ctypes.POINTER(Result)]
    return lib, Chain, Goal, Result


def experiment_closed_form(built, amplitude, pole):
    """Per frame and limb: the start pose (IK muted: the chain bones' evaluated pose matrices),
    the closed form from it, and Blender's IK (live) on the same frame; ik_stretch 0 on the chain
    so Blender does not stretch (the closed form's stretch is the uniform one, see the notes)."""
    lib, Chain, Goal, Result = built
    import ctypes
    rig, limbs = fresh_rig(amplitude, pole, chain_stretch=0.0)
    scene = bpy.context.scene
    blender = evaluate(rig, limbs)
    set_ik_muted(rig, limbs, True)
    worst_tip, worst_elbow, worst_tip_reached, count, far = 0.0, 0.0, 0.0, 0, 0
    worst_elbow_far = 0.0
    for k, f in enumerate(FRAMES):
        scene.frame_set(f)
        for j, lb in enumerate(limbs):
            b1, b2 = rig.pose.bones[lb.chain[1]], rig.pose.bones[lb.chain[0]]
            c = Chain()
            c.root[:] = tuple(b1.head)
            c.q1[:] = tuple(b1.matrix.to_quaternion().normalized())
            c.q2[:] = tuple(b2.matrix.to_quaternion().normalized())
            c.len1, c.len2 = rig.data.bones[b1.name].length, rig.data.bones[b2.name].length
            locks = (b2.lock_ik_x, b2.lock_ik_y, b2.lock_ik_z)
            c.hinge = int(locks == (False, True, True))
            c.hinge_axis[:] = (1.0, 0.0, 0.0)
            g = Goal()
            g.target[:] = tuple(rig.pose.bones[lb.target].head)
            con = b2.constraints[lb.cons[1] if pole else lb.cons[0]]
            if pole and con.pole_target is not None:
                g.use_pole = 1
                g.pole[:] = tuple(rig.pose.bones[con.pole_subtarget].head)
                g.pole_angle = con.pole_angle
            r = Result()
            st = lib.mr_twobone_solve(ctypes.byref(c), ctypes.byref(g), ctypes.byref(r))
            if st != 0:
                result("closed form: status", st)
                continue
            tip_b, _, elbow_b, _, _ = blender[k][j]
            from mathutils import Vector
            et = (Vector(tuple(r.tip)) - tip_b).length / lb.length
            ee = (Vector(tuple(r.elbow)) - elbow_b).length / lb.length
            worst_tip = max(worst_tip, et)
            if r.flags & 2:
                far += 1
                worst_elbow_far = max(worst_elbow_far, ee)
            else:
                worst_elbow = max(worst_elbow, ee)
                miss = (Vector(tuple(r.tip)) - Vector(tuple(g.target))).length / lb.length
                worst_tip_reached = max(worst_tip_reached, miss)
            count += 1
    label = "closed form vs Blender IK (ik_stretch 0), A=%g pole %s" % (amplitude, "on" if pole else "off")
    result(label + ": limb-frames", "%d (%d out of reach)" % (count, far))
    result(label + ": tip vs Blender's tip, max", "%.3g" % worst_tip)
    result(label + ": elbow vs Blender's elbow, max (reachable / out of reach)",
           "%.3g / %.3g" % (worst_elbow, worst_elbow_far))
    result(label + ": tip vs target where reachable, max", "%.3g" % worst_tip_reached)


def experiment_closed_form_plain(built, cases=200, seed=SEED, limits=False):
    """The closed form against Blender's IK on plain two-bone armatures (no Rigify), for Blender's
    pole semantics in general: random bone lengths, directions and rolls, a rest bend about bone
    1's X axis (bone 2's roll keeps its X on it), random start poses (bone 1 any rotation; bone 2
    about X for a hinge (lock_ik_y/z), any rotation for a free joint), random reachable targets,
    random poles and pole angles in (-pi, pi). Blender's IK (500 iterations, no stretch) is the
    oracle; the closed form starts from Blender's evaluation with the IK muted."""
    import ctypes
    from mathutils import Euler, Quaternion, Vector
    lib, Chain, Goal, Result = built
    rng = random.Random(seed)
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    arm = bpy.data.armatures.new("plain")
    obj = bpy.data.objects.new("plain", arm)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    worst = {True: [0.0, 0.0, 0, 0.0], False: [0.0, 0.0, 0, 0.0]}  # hinge -> [tip, elbow, count, off plane]
    limited, planar_off = 0, 0.0
    for case in range(cases):
        hinge = case % 2 == 0 or limits
        bpy.ops.object.mode_set(mode='EDIT')
        for eb in list(arm.edit_bones):
            arm.edit_bones.remove(eb)
        l1, l2 = rng.uniform(0.4, 1.2), rng.uniform(0.4, 1.2)
        d1 = Vector((rng.gauss(0, 1), rng.gauss(0, 1), rng.gauss(0, 1))).normalized()
        up = arm.edit_bones.new("upper")
        up.head = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1))
        up.tail = up.head + d1 * l1
        up.roll = rng.uniform(-3.1, 3.1)
        xu = up.x_axis.copy()
        d2 = (Quaternion(xu, rng.uniform(0.2, 1.4)) @ d1).normalized()
        lo = arm.edit_bones.new("lower")
        lo.head = up.tail
        lo.tail = up.tail + d2 * l2
        lo.parent, lo.use_connect = up, True
        # bone 2's axes: X = bone 1's X (the bend axis of both), Y = d2 (EditBone.matrix keeps the
        # length)
        from mathutils import Matrix
        z2 = xu.cross(d2)
        lo.matrix = Matrix(((xu.x, d2.x, z2.x, lo.head.x), (xu.y, d2.y, z2.y, lo.head.y),
                            (xu.z, d2.z, z2.z, lo.head.z), (0, 0, 0, 1)))
        for name in ("target", "pole"):
            eb = arm.edit_bones.new(name)
            eb.head = (0, 0, 0)
            eb.tail = (0, 0.1, 0)  # along +Y, roll 0: the rest is the identity, location = position
        bpy.ops.object.mode_set(mode='POSE')
        pu, pl = obj.pose.bones["upper"], obj.pose.bones["lower"]
        pu.rotation_mode = pl.rotation_mode = 'QUATERNION'
        pu.rotation_quaternion = Euler([rng.uniform(-0.6, 0.6) for _ in range(3)]).to_quaternion()
        start_angle = rng.uniform(-0.3, 0.3)
        if hinge:
            pl.rotation_quaternion = Quaternion((1, 0, 0), start_angle)
            pl.lock_ik_y = pl.lock_ik_z = True
        else:
            pl.rotation_quaternion = Euler([rng.uniform(-0.3, 0.3) for _ in range(3)]).to_quaternion()
        if limits:  # Blender's limits are on the basis angle (from rest); the closed form's on the turn
            pl.use_ik_limit_x = True
            pl.ik_min_x, pl.ik_max_x = rng.uniform(-1.2, 0.0), rng.uniform(0.0, 1.2)
        root = Vector(arm.bones["upper"].head_local)
        u = Vector((rng.gauss(0, 1), rng.gauss(0, 1), rng.gauss(0, 1))).normalized()
        L = l1 + l2
        dist = rng.uniform(abs(l1 - l2) + 0.05 * L, 0.95 * L)
        obj.pose.bones["target"].location = root + u * dist  # rest at the origin, identity
        while True:
            w = Vector((rng.gauss(0, 1), rng.gauss(0, 1), rng.gauss(0, 1))).normalized()
            if abs(w.dot(u)) < 0.8:
                break
        obj.pose.bones["pole"].location = root + w * rng.uniform(0.5, 2.0)
        con = pl.constraints.new('IK')
        con.target, con.subtarget = obj, "target"
        con.pole_target, con.pole_subtarget = obj, "pole"
        con.pole_angle = rng.uniform(-3.1, 3.1)
        con.chain_count = 2
        con.use_stretch = False
        bpy.context.view_layer.update()
        tip_b, elbow_b = pl.tail.copy(), pl.head.copy()
        if os.environ.get("MAREY_DIAG_VERBOSE") and limits:
            rel_rest = arm.bones["upper"].matrix_local.inverted() @ arm.bones["lower"].matrix_local
            basis = rel_rest.inverted() @ pu.matrix.inverted() @ pl.matrix
            q = basis.to_quaternion()
            print("  blender final basis angle about X %.4f (limits %.3f..%.3f, start %.3f)"
                  % (2.0 * math.atan2(q.x, q.w), pl.ik_min_x, pl.ik_max_x, start_angle))
        con.mute = True
        bpy.context.view_layer.update()
        c = Chain()
        c.root[:] = tuple(pu.head)
        c.q1[:] = tuple(pu.matrix.to_quaternion().normalized())
        c.q2[:] = tuple(pl.matrix.to_quaternion().normalized())
        c.len1, c.len2 = l1, l2
        c.hinge, c.hinge_axis[:] = int(hinge), (1.0, 0.0, 0.0)
        if limits:
            c.use_limit = 1
            c.limit_min, c.limit_max = pl.ik_min_x - start_angle, pl.ik_max_x - start_angle
        g = Goal()
        g.target[:] = tuple(obj.pose.bones["target"].head)
        g.use_pole, g.pole[:], g.pole_angle = 1, tuple(obj.pose.bones["pole"].head), con.pole_angle
        r = Result()
        if lib.mr_twobone_solve(ctypes.byref(c), ctypes.byref(g), ctypes.byref(r)) != 0:
            result("closed form (plain): status error in case", case)
            continue
        if os.environ.get("MAREY_DIAG_VERBOSE"):
            n = Vector(tuple(r.normal))
            print("case %d hinge %d: blender tip miss %.2g, elbow diff %.3g, blender elbow off plane %.3g, flags %d,"
                  " closed form final angle %.4f, |bone 1 Y . bone 2 X| %.2g"
                  % (case, hinge, (tip_b - Vector(tuple(g.target))).length / L,
                     (Vector(tuple(r.elbow)) - elbow_b).length / L, abs((elbow_b - root).dot(n)) / L, r.flags,
                     start_angle + r.theta,
                     abs(arm.bones["upper"].matrix_local.col[1].xyz.dot(arm.bones["lower"].matrix_local.col[0].xyz))))
            qa, qb = Quaternion(tuple(c.q1)), Quaternion(tuple(c.q2))
            print("   pose: |Y1.X2| %.2g, d/L %.3f, |l1-l2|/L %.3f" % (
                abs((qa @ Vector((0, 1, 0))).dot(qb @ Vector((1, 0, 0)))),
                (Vector(tuple(g.target)) - Vector(tuple(c.root))).length / L, abs(l1 - l2) / L))
        wk = worst[hinge]
        wk[0] = max(wk[0], (Vector(tuple(r.tip)) - tip_b).length / L)
        wk[1] = max(wk[1], (Vector(tuple(r.elbow)) - elbow_b).length / L)
        wk[2] += 1
        planar_off = max(planar_off, abs(arm.bones["upper"].matrix_local.col[1].xyz.dot(
            arm.bones["lower"].matrix_local.col[0].xyz)))
        limited += bool(r.flags & 16)
        wk[3] = max(wk[3], abs((elbow_b - root).dot(Vector(tuple(r.normal)))) / L)
    bpy.ops.object.mode_set(mode='OBJECT')
    for hinge, (wt, we, n, off) in worst.items():
        if n == 0:
            continue
        result("closed form vs Blender IK, plain 2-bone, %s middle joint%s, any pole angle"
               % ("hinge" if hinge else "free", " with ik limits (%d clamped)" % limited if limits else ""),
               "%d cases: tip max %.3g, elbow max %.3g, Blender's elbow off the closed form's plane "
               "max %.3g (of the chain)" % (n, wt, we, off))
    result("closed form vs Blender IK, plain 2-bone: max |bone 1 Y . bone 2 X| (0: planar limbs)", "%.2g" % planar_off)


def experiment_pole_flip(marey):
    """Frames where the baked elbow is on the far side of the pole (> 90 degrees about the
    root->tip line) while Blender's is not: ik.c's post-solve pole turn (not in Blender 3.4)."""
    rig, limbs = fresh_rig(0.12, True)
    ref = evaluate(rig, limbs)
    bake_patched(marey, rig, "ancestors")
    set_ik_muted(rig, limbs, True)
    ev = evaluate(rig, limbs)
    a_ref, a_ev = pole_plane_angles(ref), pole_plane_angles(ev)
    reach = reach_flags(ref, limbs)
    flips = [(FRAMES[k], limbs[j].ik_bone, round(a_ev[k][j], 1), round(a_ref[k][j], 1))
             for k in range(len(FRAMES)) for j in range(len(limbs))
             if reach[k][j] and a_ev[k][j] > 90.0 and a_ref[k][j] < 90.0]
    result("pole flips (in reach; frame, bone, baked deg, Blender deg)", flips)


def experiment_other_rigs(marey, kinds):
    """The same bake on other metarigs (their own IK controls), with and without the hand fix."""
    for kind in kinds:
        for patch in (None, "ancestors"):
            bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
            rig = rigify_rigs.generated_rig(kind)
            limbs = limbs_of(rig)
            controls = [c for c in rigify_rigs.ik_controls(rig)]
            global CONTROLS
            saved, CONTROLS = CONTROLS, tuple(controls)
            try:
                animate(rig, 0.03)
            finally:
                CONTROLS = saved
            bpy.context.scene.frame_set(FRAMES[0])
            ref = evaluate(rig, limbs)
            _, info, _ = bake_patched(marey, rig, patch)
            set_ik_muted(rig, limbs, True)
            ev = evaluate(rig, limbs)
            errs, blender = tip_errors(ev, limbs), tip_errors(ref, limbs)
            good = [[b <= 1e-4 for b in row] for row in blender]
            on_good = max(max([e for e, ok in zip(er, gr) if ok] or [0.0]) for er, gr in zip(errs, good))
            label = "%s A=0.03 pole off%s" % (kind, ", fix: visual ancestors" if patch else "")
            result(label + ": limbs / controls", "%d / %s" % (len(limbs), controls))
            result(label + ": IK chains (bone: chain_count)", {lb.ik_bone: lb.count for lb in limbs})
            result(label + ": converged", "%s/%s" % (info.get("converged_frames"), info.get("frames")))
            result(label + ": baked tip where Blender reaches 1e-4",
                   "%.3g (%d limb-frames)" % (on_good, sum(map(sum, good))))
            result(label + ": baked tip", summary(errs))


def experiment_mute_reverts(rig, limbs):
    """The mechanism behind goals.muted() with Rigify: a constraint muted by Python is unmuted by
    its driver at the next frame_set; muting the driver F-curve too makes it stick. Also what it
    costs: seconds per frame_set with the IK live vs muted for good."""
    scene = bpy.context.scene
    con = rig.pose.bones[limbs[0].ik_bone].constraints[limbs[0].cons[0]]
    mute_drivers(rig, limbs, False)
    con.mute = True
    scene.frame_set(4)
    result("constraint.mute = True, after frame_set (driver live)", con.mute)
    mute_drivers(rig, limbs, True)
    con.mute = True
    scene.frame_set(5)
    result("constraint.mute = True, after frame_set (driver muted)", con.mute)
    timings = {}
    for label, muted in (("IK live", False), ("IK muted", True)):
        mute_drivers(rig, limbs, muted)
        for lb in limbs:
            for c in lb.cons:
                rig.pose.bones[lb.ik_bone].constraints[c].mute = muted if muted else c != lb.cons[0]
        t0 = time.perf_counter()
        for f in FRAMES * 3:
            scene.frame_set(f)
        timings[label] = (time.perf_counter() - t0) / (3 * len(FRAMES))
    result("frame_set ms, IK live vs muted", {k: round(v * 1e3, 3) for k, v in timings.items()})


def experiment_fk_of_written(marey, amplitude=0.12):
    """Does Blender evaluate what marey wrote as marey's FK says? After a bake (ancestors fixed by
    hand), the chain bones' written basis (rotation and, where stretched, scale) is sampled back
    and run through the core's FK; its tips against Blender's evaluated tips, split by frames
    whose written scale differs from 1."""
    R, G = marey.rig, marey.goals
    rig, limbs = fresh_rig(amplitude, False)
    bake_patched(marey, rig, "ancestors")
    set_ik_muted(rig, limbs, True)
    # muted, the IK constraints are still goals: marey recorded them (goals.MUTED_PROP)
    r = R.Rig(rig)
    goals = G.constraint_goals(r)
    frames = [float(f) for f in FRAMES]
    undo = visual_basis_patch(marey, "ancestors")
    try:
        _, base = marey.sampling.sample(bpy.context.scene, r, goals, frames, mute=False)
    finally:
        undo()
    skel = r.skeleton()
    n = r.n
    scene = bpy.context.scene
    worst = {"scaled": 0.0, "unscaled": 0.0}
    scaled_count = 0
    for k, f in enumerate(FRAMES):
        pose = base[k * n * 10:(k + 1) * n * 10]
        tails = skel.tails(pose)
        scene.frame_set(f)
        for lb in limbs:
            i = r.index[lb.chain[0]]
            mt = [tails[3 * i + c] for c in range(3)]
            bt = rig.pose.bones[lb.chain[0]].tail
            err = math.dist(mt, tuple(bt)) / lb.length
            scaled = any(abs(pose[10 * r.index[b] + 7 + c] - 1.0) > 1e-6 for b in lb.chain for c in range(3))
            scaled_count += scaled
            key = "scaled" if scaled else "unscaled"
            worst[key] = max(worst[key], err)
    result("FK of written curves vs Blender, A=%g: limb-frames with scale != 1" % amplitude, scaled_count)
    result("FK of written curves vs Blender, A=%g: max tip diff (scaled / unscaled)" % amplitude,
           "%.3g / %.3g" % (worst["scaled"], worst["unscaled"]))
    curves = [fc.data_path for fc in rig.animation_data.action.fcurves if fc.data_path.endswith(".scale")]
    result("scale curves written", sorted({c.split('"')[1] for c in curves}))


def experiment_mute_persists(marey):
    """Item 2 by hand: after a bake (ancestors fixed), mute the IK constraints AND the driver
    F-curves on their `mute`; then re-evaluate, save, reload: the baked pose must stay."""
    rig, limbs = fresh_rig(0.03, False)
    bake_patched(marey, rig, "ancestors")
    result("persist: IK live after the bake's own frame_set (drivers live)",
           [not rig.pose.bones[lb.ik_bone].constraints[lb.cons[0]].mute for lb in limbs])
    set_ik_muted(rig, limbs, True)
    before = tip_errors(evaluate(rig, limbs), limbs)
    path = os.path.join(tempfile.mkdtemp(prefix="marey_diag_"), "baked.blend")
    name = rig.name
    bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
    bpy.ops.wm.open_mainfile(filepath=path)
    rig = bpy.data.objects[name]
    limbs = limbs_of(rig)
    after = tip_errors(evaluate(rig, limbs), limbs)
    result("persist: IK muted after reload", [rig.pose.bones[lb.ik_bone].constraints[lb.cons[0]].mute for lb in limbs])
    result("persist: baked tip before save / after reload", "%s / %s" % (summary(before), summary(after)))


def main():
    quick = "--quick" in sys.argv
    marey = enable_marey()
    if "--other" in sys.argv:  # only the other metarigs: --other KIND [KIND ...]
        experiment_other_rigs(marey, sys.argv[sys.argv.index("--other") + 1:])
        return
    result("blender", bpy.app.version_string)
    t0 = time.perf_counter()
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    rigify_rigs.generated_rig("human")
    result("rigify generation seconds", round(time.perf_counter() - t0, 2))

    # 0. the numbers
    run(marey, "A=0.12 pole off")
    run(marey, "A=0.12 pole on", pole=True)
    rig, limbs, _ = run(marey, "A=0.03 pole on", amplitude=0.03, pole=True)
    experiment_baked_bones(rig, limbs)
    run(marey, "A=0.03 pole off", amplitude=0.03)

    # 1. sampling: what is muted, is it re-enabled by drivers, does it change sampled numbers
    rig, limbs, r, goals = experiment_sampling(marey)
    # 2. ancestors evaluated by the core's FK vs by Blender (the damped-track swing bones)
    experiment_fk_vs_blender(marey, rig, limbs, r, goals)
    # cause 4's hand-fix experiment (goals._driver_refs/_object_refs patched) was cut: those
    # fixes are dependencies.py's now (test_dependency_walk_judges_drivers_as_rigify_needs)
    run(marey, "A=0.03 pole off, fix: visual swing basis", amplitude=0.03, patch="swing")
    run(marey, "A=0.03 pole off, fix: visual ancestors", amplitude=0.03, patch="ancestors")
    run(marey, "A=0.03 pole on, fix: visual ancestors", amplitude=0.03, pole=True, patch="ancestors")
    # 3. Euler controls: keep the ZXY mode vs switch to quaternion
    run(marey, "A=0.03 pole off, fix: ancestors, keep_mode", amplitude=0.03, patch="ancestors", keep_mode=True)
    if not quick:
        # 4. stretch: out of reach targets, Rigify's IK_Stretch off, chain ik_stretch off
        run(marey, "A=0.12 pole off, fix: visual ancestors", patch="ancestors")
        run(marey, "A=0.12 pole off, fix: ancestors, IK_Stretch=0", patch="ancestors", ik_stretch=0.0)
        run(marey, "A=0.12 pole off, fix: ancestors, ik_stretch=0", patch="ancestors", chain_stretch=0.0)
        run(marey, "A=0.12 pole on, fix: visual ancestors", pole=True, patch="ancestors")
    # 5. drivers re-enabling the muted IK after the bake
    experiment_drivers(marey)
    rig, limbs = fresh_rig(0.03, False)
    experiment_mute_reverts(rig, limbs)
    # 6. stretch inside reach, pole flips, the closed form against Blender's IK
    rig, limbs = fresh_rig(0.03, True)
    experiment_stretch_in_reach(rig, limbs)
    experiment_pole_flip(marey)
    built = twobone_lib()
    if built:
        for amp, pole in ((0.03, True), (0.12, True), (0.03, False)):
            experiment_closed_form(built, amp, pole)
        experiment_closed_form_plain(built)
        experiment_closed_form_plain(built, cases=100, limits=True)
    # 7. what Blender evaluates of the written curves; stretch needs iterations
    experiment_fk_of_written(marey)
    run(marey, "A=0.12 pole off, fix: ancestors, max_iterations 2000", patch="ancestors", max_iterations=2000)
    run(marey, "A=0.12 pole off, fix: ancestors, solver pinv", patch="ancestors", solver="pinv")
    run(marey, "A=0.12 pole off, fix: ancestors, solver dls", patch="ancestors", solver="dls")
    # 8. muted for good: drivers muted too, across save and reload
    experiment_mute_persists(marey)
    enable_marey()  # open_mainfile keeps the preferences, but be sure for what follows
    if not quick:
        experiment_other_rigs(marey, ("basic_human", "bird", "basic_quadruped"))


if __name__ == "__main__":
    try:
        main()
    except SystemExit:
        raise
    except Exception:
        import traceback
        traceback.print_exc()
        sys.exit(1)
