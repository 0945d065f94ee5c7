# SPDX-License-Identifier: GPL-3.0-or-later
"""Rigify rigs for marey's Blender tests and tools (a helper module, not a test file).

    from rigify_rigs import generated_rig, ik_controls, metarig_kinds
    rig = generated_rig("human")          # the generated rig object, in the current scene

Rigify ships metarigs as modules under ``rigify/metarigs`` (``human``, ``Basic/basic_human``,
``Basic/basic_quadruped``, ``Animals/bird|cat|horse|shark|wolf``); its metarig_menu.py registers one
operator per module as ``object.armature_<module>_metarig_add``. ``pose.rigify_generate`` then
builds the rig from the active metarig (about 4 s for the human on the test machine: almost all
of it in "Generate bones").

Generation is done once per process and kind: the first call generates in the current scene,
writes every data-block the generation created (metarig, rig, widgets, rig UI text, ...) to a
temporary .blend with ``bpy.data.libraries.write`` and removes them again; every call then appends
the rig object (with its armature, drivers and custom-shape widgets) from that file into the
current scene. So a test that starts from ``clean_scene`` gets a fresh, unmodified rig in a few
milliseconds, and nothing a test does to it leaks into the next.

Works with Debian's Blender 3.4.1 (Rigify in ``scripts/addons``) and the bpy 4.2+/5.x wheels, where
Rigify is still a core add-on (``scripts/addons_core/rigify``: ``addon_utils.modules()`` lists it;
it did not move to the extensions platform). ``rigify_available()`` says whether it can be enabled.
"""
import os
import tempfile

import bpy

# Metarig kind -> the module name Rigify's menu derives the operator name from.
METARIGS = {
    "human": "human",
    "basic_human": "basic_human",
    "basic_quadruped": "basic_quadruped",
    "bird": "bird",
    "cat": "cat",
    "horse": "horse",
    "wolf": "wolf",
    "shark": "shark",
}

_BLENDS = {}  # kind -> (path of the .blend holding the generated rig, rig object name)
_TMPDIR = None


def metarig_kinds():
    return tuple(METARIGS)


def rigify_available():
    """(True, None) when Rigify can be enabled here, else (False, why)."""
    import addon_utils
    if not any(m.__name__ == "rigify" for m in addon_utils.modules()):
        return False, "Rigify is not among this Blender's add-ons (addon_utils.modules())"
    return True, None


def enable_rigify():
    """Enable Rigify (idempotent); returns its module. RuntimeError naming the cause on failure."""
    import addon_utils
    import sys
    ok, why = rigify_available()
    if not ok:
        raise RuntimeError("enable_rigify: " + why)
    default, loaded = addon_utils.check("rigify")
    if not loaded:
        errors = []
        mod = addon_utils.enable("rigify", default_set=True, handle_error=errors.append)
        if mod is None or errors:
            raise RuntimeError("enable_rigify: enabling Rigify failed: %r"
                               % (errors[0] if errors else "addon_utils.enable returned None"))
    return sys.modules["rigify"]


def _metarig_operator(kind):
    if kind not in METARIGS:
        raise ValueError("generated_rig: unknown metarig kind %r (expected one of %s)"
                         % (kind, ", ".join(METARIGS)))
    name = "armature_%s_metarig_add" % METARIGS[kind]
    op = getattr(bpy.ops.object, name)
    try:
        op.get_rna_type()
    except KeyError:
        raise RuntimeError("generated_rig: Rigify registered no operator object.%s" % name)
    return op


def _all_ids():
    return set(bpy.data.user_map())


def _generate_to_file(kind):
    """Generate `kind` in the current scene, save what the generation created to a .blend, remove
    it again; returns (path, rig name)."""
    global _TMPDIR
    enable_rigify()
    op = _metarig_operator(kind)
    if bpy.context.object is not None and bpy.context.object.mode != 'OBJECT':
        bpy.ops.object.mode_set(mode='OBJECT')
    before = _all_ids()
    op()
    metarig = bpy.context.active_object
    bpy.ops.pose.rigify_generate()
    rig = bpy.context.active_object
    if rig is None or rig == metarig or rig.type != 'ARMATURE':
        raise RuntimeError("generated_rig: pose.rigify_generate() left no generated rig active")
    created = _all_ids() - before
    if _TMPDIR is None:
        _TMPDIR = tempfile.mkdtemp(prefix="marey_rigify_")
    path = os.path.join(_TMPDIR, "rigify_%s.blend" % kind)
    name = rig.name
    bpy.data.libraries.write(path, created, fake_user=True)
    if bpy.context.object is not None and bpy.context.object.mode != 'OBJECT':
        bpy.ops.object.mode_set(mode='OBJECT')
    bpy.data.batch_remove(created)
    return path, name


def generated_rig(kind="human", scene=None):
    """A freshly appended copy of Rigify's generated `kind` rig, linked into `scene` (default: the
    context's), selected and active. Generates on the first call per process and kind."""
    scene = scene or bpy.context.scene
    if kind not in _BLENDS:
        _BLENDS[kind] = _generate_to_file(kind)
    path, name = _BLENDS[kind]
    with bpy.data.libraries.load(path, link=False) as (src, dst):
        dst.objects = [name]
    obj = dst.objects[0]
    if obj is None:
        raise RuntimeError("generated_rig: %s holds no object %r" % (path, name))
    scene.collection.objects.link(obj)
    view_layer = bpy.context.view_layer
    for o in view_layer.objects:
        o.select_set(False)
    obj.select_set(True)
    view_layer.objects.active = obj
    return obj


def limb_ik_constraints(rig):
    """Every (pose bone, IK constraint) of a generated rig's limbs, muted ones included (Rigify
    keeps one IK without and one with pole per limb and drives their `mute` from the limb's
    ``pole_vector`` property)."""
    return [(pb, c) for pb in rig.pose.bones for c in pb.constraints if c.type == 'IK']


def ik_controls(rig):
    """The IK controls an animator keys: the pose bones whose name ends in ``_ik.L/.R`` and that
    some limb's IK target follows (``hand_ik.L``, ``foot_ik.R``, ...), sorted by name."""
    targets = {c.subtarget for _, c in limb_ik_constraints(rig) if c.target == rig}
    controls = set()
    for name in targets:
        pb = rig.pose.bones.get(name)
        # Rigify's IK target is an MCH bone parented to (or copying) the control
        while pb is not None and pb.name.startswith("MCH-"):
            follow = [c.subtarget for c in pb.constraints
                      if c.type == 'COPY_LOCATION' and c.target == rig and c.subtarget]
            pb = rig.pose.bones.get(follow[0]) if follow else pb.parent
        # a leg's target follows the innermost of a chain of controls (foot_spin_ik, foot_heel_ik
        # under foot_ik): the animator keys the outermost
        while (pb is not None and pb.parent is not None and "_ik" in pb.parent.name
               and not pb.parent.name.startswith(("MCH-", "ORG-", "DEF-"))):
            pb = pb.parent
        if pb is not None:
            controls.add(pb.name)
    return sorted(controls)


def limb_settings_bone(rig, ik_bone_name):
    """The pose bone holding a limb's switches (IK_FK, IK_Stretch, pole_vector, ...): the owner of
    the custom property the IK constraint's mute driver reads."""
    ad = rig.animation_data
    if ad is None:
        return None
    prefix = 'pose.bones["%s"].constraints[' % ik_bone_name
    for fc in ad.drivers:
        if fc.data_path.startswith(prefix) and fc.data_path.endswith("].mute"):
            for var in fc.driver.variables:
                path = var.targets[0].data_path
                if path.startswith('pose.bones["'):
                    return rig.pose.bones.get(path.split('"')[1])
    return None


class Limb:
    """One Rigify limb: the bone carrying its IK constraints, its chain (tip first, `count`
    bones), the chain root's parent, the target bone, the pole bone, the bone holding its
    switches (None: no switch drives this IK)."""

    def __init__(self, rig, pb):
        self.ik_bone = pb.name
        cons = [c for c in pb.constraints if c.type == 'IK']
        self.cons = [c.name for c in cons]
        self.count = cons[0].chain_count
        chain, b = [], pb
        while b is not None and len(chain) < self.count:
            chain.append(b.name)
            b = b.parent
        self.chain = chain
        self.root_parent = b.name if b is not None else None
        self.target = cons[0].subtarget
        self.length = sum(rig.data.bones[n].length for n in chain)
        poles = [c.pole_subtarget for c in cons if c.pole_target is not None]
        self.pole = poles[0] if poles else None
        settings = limb_settings_bone(rig, pb.name)
        self.settings = settings.name if settings is not None else None


def limbs_of(rig):
    """The rig's limbs, one per bone carrying limb IK constraints, by bone name."""
    names = sorted({pb.name for pb, _ in limb_ik_constraints(rig)})
    return [Limb(rig, rig.pose.bones[n]) for n in names]


def evaluate(rig, limbs, frames):
    """Per frame and limb, as Blender evaluates now (armature space): (tip, target, elbow, root,
    pole or None)."""
    scene = bpy.context.scene
    out = []
    for f in frames:
        scene.frame_set(f)
        pbs = rig.pose.bones
        out.append([(pbs[lb.chain[0]].tail.copy(), pbs[lb.target].head.copy(),
                     pbs[lb.chain[0]].head.copy(), pbs[lb.chain[-1]].head.copy(),
                     pbs[lb.pole].head.copy() if lb.pole else None) for lb in limbs])
    return out
