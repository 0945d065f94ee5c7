# SPDX-License-Identifier: GPL-3.0-or-later
"""Bone maps for the retarget: which source bone drives which target bone, by role (no bpy).

A *naming preset* (addon/bonemaps/NAME.json) gives, for one skeleton naming, the bone of each
role:

    {"name": "mixamo", "description": "...", "roles": {"hips": "mixamorig:Hips", ...},
     "geometry": {...}, "aliases": {...}, "ik": {...}}

Roles (ROLES): hips, spine, spine1, chest, neck, head and per side (.L / .R) shoulder, upper_arm,
forearm, hand, thigh, shin, foot, toe. A preset need not name every role. `geometry` (generated
Rigify rigs) names the bones whose rest positions give the body's shape when the written bones
(controls) are not where the joints are (Rigify's ORG bones); `aliases` are alternative names of a
role bone (Rigify 3.x calls the toe control toe.L, later ones toe_fk.L); `ik` the IK controls of a
role (hand / foot) with their pole bone and the rig property that switches the limb to IK.

A *bone map* (BoneMap) is the result for one source and one target skeleton: per role the source
bone and the target bone (and the target's geometry bone). It is built from two presets
(map_from_presets), from a preset matched against names by best_preset, from names and hierarchy
(auto_roles) for skeletons no preset fits, or loaded from a JSON file (load_map: either a naming
preset, which then applies to the source, or a saved map {"pairs": [{"role", "source",
"target"}...]}). save_map writes the pair form. describe() is the text printed by the operator and
the CLI.
"""
import json
import os
import re

from .errors import MareyError

SIDES = (".L", ".R")
CENTER_ROLES = ("hips", "spine", "spine1", "chest", "neck", "head")
LIMB_ROLES = ("shoulder", "upper_arm", "forearm", "hand", "thigh", "shin", "foot", "toe")
ROLES = CENTER_ROLES + tuple(r + s for s in SIDES for r in LIMB_ROLES)

# The next joint of each role along the body, for the rest alignment (retarget_solve): a role's
# direction is from its joint to the first mapped role of this list; None (or none mapped): the
# bone's own Y axis.
NEXT = {"hips": ("spine", "spine1", "chest", "neck"), "spine": ("spine1", "chest", "neck"),
        "spine1": ("chest", "neck"), "chest": ("neck", "head"), "neck": ("head",), "head": ()}
for _s in SIDES:
    NEXT.update({"shoulder" + _s: ("upper_arm" + _s,), "upper_arm" + _s: ("forearm" + _s, "hand" + _s),
                 "forearm" + _s: ("hand" + _s,), "hand" + _s: (),
                 "thigh" + _s: ("shin" + _s, "foot" + _s), "shin" + _s: ("foot" + _s,),
                 "foot" + _s: ("toe" + _s,), "toe" + _s: ()})

PRESET_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "bonemaps")


class MapError(MareyError):
    """A bone map that cannot be used (message ready for a report)."""


def preset_names():
    if not os.path.isdir(PRESET_DIR):
        return ()
    return tuple(sorted(f[:-5] for f in os.listdir(PRESET_DIR) if f.endswith(".json")))


def _check_preset(data, where):
    if not isinstance(data, dict) or not isinstance(data.get("roles"), dict):
        raise MapError("%s: a bone map needs a \"roles\" object (role -> bone name) or \"pairs\""
                       % where)
    bad = sorted(r for r in data["roles"] if r not in ROLES)
    if bad:
        raise MapError("%s: unknown role(s) %s (roles: %s)" % (where, ", ".join(bad), ", ".join(ROLES)))
    for role, name in data["roles"].items():
        if not isinstance(name, str) or not name:
            raise MapError("%s: role %s: the bone name must be a non-empty string" % (where, role))
    return data


_PRESETS = {}  # path -> (mtime, dict): presets are read once per change of their file


def load_preset(name):
    """The naming preset `name` (a file in addon/bonemaps) as a dict."""
    path = os.path.join(PRESET_DIR, name + ".json")
    if not os.path.isfile(path):
        raise MapError("no bone map preset %r (presets: %s)" % (name, ", ".join(preset_names())))
    mtime = os.path.getmtime(path)
    hit = _PRESETS.get(path)
    if hit is None or hit[0] != mtime:
        hit = _PRESETS[path] = (mtime, _read_json(path))
    return hit[1]


def _read_json(path):
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except OSError as e:
        raise MapError("cannot read bone map %s: %s" % (path, e.strerror or e))
    except ValueError as e:
        raise MapError("bone map %s is not valid JSON: %s" % (path, e))
    if isinstance(data, dict) and "pairs" in data:
        return data
    return _check_preset(data, path)


def _resolve(preset, names):
    """role -> bone name of `preset` present in `names` (aliases tried too)."""
    names = set(names)
    aliases = preset.get("aliases", {})
    out = {}
    for role, bone in preset["roles"].items():
        if bone in names:
            out[role] = bone
        elif aliases.get(bone) in names:
            out[role] = aliases[bone]
    return out


def best_preset(names, exclude=()):
    """(the preset naming most of `names`' roles, role -> bone), or (None, {})."""
    best, best_roles = None, {}
    for name in preset_names():
        if name in exclude:
            continue
        preset = load_preset(name)
        roles = _resolve(preset, names)
        geo = preset.get("geometry")
        if geo and not all(g in set(names) for g in geo.values() if g):
            continue  # a generated-rig preset needs its ORG bones
        if len(roles) > len(best_roles):
            best, best_roles = preset, roles
    return best, best_roles


# --------------------------------------------------------------------------------------------
# Automatic roles from names and hierarchy
# --------------------------------------------------------------------------------------------

# Name keywords per limb role, tried in order (the first role whose pattern matches wins); the
# side comes from a separate left/right test. Patterns see the name lower-cased with the side
# marker and the usual prefixes ("mixamorig:", "bip01 ", "def-") removed.
_LIMB_WORDS = (
    ("toe", r"toe"),
    ("foot", r"foot|ankle"),
    ("shin", r"shin|calf|knee|lowerleg|(?<!up)leg$|^leg"),
    ("thigh", r"thigh|upleg|upperleg|hip(?!s)"),
    ("hand", r"hand$|^hand|wrist|palm"),
    ("forearm", r"forearm|elbow|lowerarm"),
    ("upper_arm", r"upperarm|(?<!fore)arm$|^arm|shoulder(?!.*collar)"),
    ("shoulder", r"collar|clavicle"),
)
_CENTER_WORDS = (("head", r"head"), ("neck", r"neck"), ("chest", r"chest|thorax|upperback"),
                 ("spine", r"spine|back|abdomen|torso"), ("hips", r"hips|pelvis|root"))
_PREFIX = re.compile(r"^(mixamorig\d*:|bip\d*[ _]?|def-|org-|[a-z0-9]+:)")
_LEFT = re.compile(r"(^l(?=[A-Z_.\- ]|eft)|left|[._\- ]l$|^l[._\- ]|\.l$|_l_)", re.I)
_RIGHT = re.compile(r"(^r(?=[A-Z_.\- ]|ight)|right|[._\- ]r$|^r[._\- ]|\.r$|_r_)", re.I)
_FINGERS = re.compile(r"finger|thumb|index|middle|ring|pinky|pinkie|digit|end$|_end|nub", re.I)


def _side(name):
    l, r = bool(_LEFT.search(name)), bool(_RIGHT.search(name))
    if l == r:
        return None
    return ".L" if l else ".R"


def _stem(name):
    s = _PREFIX.sub("", name.lower())
    s = re.sub(r"(left|right)", "", s)
    s = re.sub(r"(^[lr](?=[a-z_.\- ])|[._\- ][lr]$|\.[lr]$)", "", s)
    return re.sub(r"[^a-z0-9]", "", s)


def auto_roles(names, parents, heads=None):
    """role -> bone name from names and hierarchy, for skeletons no preset fits.

    Names give the candidates (keywords above, side markers); the hierarchy decides between
    several: per limb role the candidate closest to the root wins for thigh / upper_arm /
    shoulder, and each later role of a chain must descend from the earlier one. The root of the
    tree with the most descendants is the hips when nothing is named so. heads (optional n*3 rest
    positions) break a missing side marker by the sign of X (+X is the character's left, as
    Blender's armatures)."""
    n = len(names)
    depth = [0] * n
    for i in range(n):
        depth[i] = depth[parents[i]] + 1 if parents[i] >= 0 else 0

    def ancestors(i):
        while i >= 0:
            yield i
            i = parents[i]

    cands = {}
    for i, name in enumerate(names):
        if _FINGERS.search(name):
            continue
        stem = _stem(name)
        side = _side(name)
        if side is None and heads is not None and abs(heads[3 * i]) > 1e-9:
            side = ".L" if heads[3 * i] > 0 else ".R"
        matched = False
        for role, pat in _LIMB_WORDS:
            if re.search(pat, stem) and side is not None:
                cands.setdefault(role + side, []).append(i)
                matched = True
                break
        if matched:
            continue
        for role, pat in _CENTER_WORDS:
            if re.search(pat, stem):
                cands.setdefault(role, []).append(i)
                break
    roles = {}
    # Centre: hips the shallowest candidate (or the root), spine chain the shallowest spine ones.
    if cands.get("hips"):
        roles["hips"] = min(cands["hips"], key=lambda i: depth[i])
    else:
        roots = [i for i in range(n) if parents[i] < 0]
        roles["hips"] = max(roots, key=lambda r: sum(1 for j in range(n) if r in ancestors(j)))
    spines = sorted(cands.get("spine", []), key=lambda i: depth[i])
    if spines:
        roles["spine"] = spines[0]
        if len(spines) >= 3:
            roles["spine1"] = spines[1]
        if "chest" not in cands and len(spines) >= 2:
            roles["chest"] = spines[-1]
    for role in ("chest", "neck", "head"):
        if cands.get(role):
            roles[role] = min(cands[role], key=lambda i: depth[i])
    # Limbs from their ends up: the hand (foot) is named, its parent is the forearm (shin), the
    # next the upper arm (thigh); names of those inner bones disagree between conventions
    # (Mixamo's "Shoulder" is the clavicle, CMU's the upper arm), the hierarchy does not.
    children = [[] for _ in range(n)]
    for i in range(n):
        if parents[i] >= 0:
            children[parents[i]].append(i)
    center = set(roles.values())
    for side in SIDES:
        for end, up in (("hand", ("forearm", "upper_arm", "shoulder")), ("foot", ("shin", "thigh"))):
            c = cands.get(end + side, [])
            if not c:
                continue
            i = min(c, key=lambda k: depth[k])
            roles[end + side] = i
            for r in up:
                i = parents[i]
                if i < 0 or i in center:
                    break
                if r == "shoulder" and not re.search(r"collar|clavicle|shoulder", _stem(names[i])):
                    break
                roles[r + side] = i
            if end == "foot":
                toes = [k for k in children[roles[end + side]] if not _FINGERS.search(names[k])]
                if toes:
                    roles["toe" + side] = toes[0]
    return {role: names[i] for role, i in roles.items()}


# --------------------------------------------------------------------------------------------
# The map of one source onto one target
# --------------------------------------------------------------------------------------------

class BoneMap:
    """pairs: [(role, source bone, target bone)] in ROLES order; geometry: role -> the target bone
    whose rest gives that joint's position and direction (the written bone itself unless the
    target preset says otherwise); ik: role -> IK control description (rigify_ik);
    source_preset / target_preset: the names of what was used ('auto', a preset, a file)."""

    def __init__(self, pairs, geometry=None, ik=None, source_preset="?", target_preset="?",
                 properties=(), unwritten=(), also=None):
        seen_t = {}
        for role, s, t in pairs:
            if role not in ROLES:
                raise MapError("bone map: unknown role %r" % (role,))
            if t in seen_t:
                raise MapError("bone map: target bone %r is mapped twice (%s and %s)"
                               % (t, seen_t[t], role))
            seen_t[t] = role
        order = {r: k for k, r in enumerate(ROLES)}
        self.pairs = sorted(pairs, key=lambda p: order[p[0]])
        self.geometry = dict(geometry or {})
        self.ik = dict(ik or {})
        self.source_preset, self.target_preset = source_preset, target_preset
        # (pose bone, custom property, value) the target needs for the written controls to drive
        # it (Rigify's IK_FK switch per limb)
        self.properties = [tuple(p) for p in properties]
        # roles whose target bone gives the shape (alignment, quality) but gets no curves
        self.unwritten = set(unwritten)
        # role -> more target bones written with that role's rotation (Rigify: the pelvis FK
        # control spine_fk besides the torso)
        self.also = {r: list(b) for r, b in (also or {}).items()}

    @property
    def roles(self):
        return [p[0] for p in self.pairs]

    def source_of(self, role):
        return next((s for r, s, t in self.pairs if r == role), None)

    def target_of(self, role):
        return next((t for r, s, t in self.pairs if r == role), None)

    def to_json(self):
        return {"pairs": [{"role": r, "source": s, "target": t} for r, s, t in self.pairs],
                "geometry": self.geometry, "ik": self.ik, "properties": [list(p) for p in self.properties],
                "unwritten": sorted(self.unwritten), "also": self.also,
                "source_preset": self.source_preset, "target_preset": self.target_preset}

    def describe(self):
        lines = ["bone map (source %s -> target %s), %d bones:"
                 % (self.source_preset, self.target_preset, len(self.pairs))]
        for r, s, t in self.pairs:
            if self.also.get(r):
                t = t + " + " + " + ".join(self.also[r])
            geo = self.geometry.get(r)
            lines.append("  %-12s %-24s -> %s%s%s" % (r, s, t, " (joint of %s)" % geo if geo and geo != t else "",
                                                   " (alignment only, not written)" if r in self.unwritten else ""))
        return "\n".join(lines)


def save_map(bone_map, path):
    data = {"SPDX-License-Identifier": "GPL-3.0-or-later", **bone_map.to_json()}
    with open(path, "w", encoding="utf-8") as f:
        json.dump(data, f, indent=1)
        f.write("\n")


def _side_roles(source, target, src_names, tgt_names, src_parents=None, tgt_parents=None,
                src_heads=None, tgt_heads=None):
    """(source role -> bone, its name, target role -> bone, its preset dict or None, its name)."""
    if isinstance(source, dict):
        s_roles, s_name = _resolve(source, src_names), source.get("name", "file")
    elif source in (None, "", "auto"):
        preset, s_roles = best_preset(src_names, exclude=("rigify_fk", "rigify_ik"))
        s_name = preset["name"] if preset else "auto"
        if src_parents is not None:
            # A preset that names fewer roles than names and hierarchy find is a partial match
            # (e.g. a skeleton using Rigify's limb names but not its spine.00N).
            auto = auto_roles(src_names, src_parents, src_heads)
            if len(auto) > len(s_roles):
                s_roles, s_name = auto, "auto"
    else:
        s_roles, s_name = _resolve(load_preset(source), src_names), source
    if isinstance(target, dict):
        t_preset, t_name = target, target.get("name", "file")
    elif target in (None, "", "auto"):
        t_preset, _ = best_preset(tgt_names)
        t_name = t_preset["name"] if t_preset else "auto"
    else:
        t_preset, t_name = load_preset(target), target
    if t_preset is not None:
        t_roles = _resolve(t_preset, tgt_names)
        if tgt_parents is not None and t_preset is not target and not t_preset.get("geometry"):
            auto = auto_roles(tgt_names, tgt_parents, tgt_heads)
            if len(auto) > len(t_roles):
                t_preset, t_roles, t_name = None, auto, "auto"
    else:
        t_roles = auto_roles(tgt_names, tgt_parents, tgt_heads) if tgt_parents is not None else {}
    return s_roles, s_name, t_roles, t_preset, t_name


def build_map(src_names, tgt_names, source=None, target=None, src_parents=None,
              tgt_parents=None, src_heads=None, tgt_heads=None, mode="FK"):
    """The BoneMap of a source skeleton onto a target one.

    source: a preset name, 'auto'/None (the best-matching preset, else auto_roles), a naming dict,
    or a saved map (a dict with "pairs", used as it is after checking the names exist). target:
    the same for the target side. mode 'IK' keeps the target preset's IK controls."""
    if isinstance(source, str) and source.endswith(".json"):
        source = _read_json(source)
    if isinstance(source, dict) and "pairs" in source:
        pairs = []
        for k, p in enumerate(source["pairs"]):
            try:
                pairs.append((p["role"], p["source"], p["target"]))
            except (KeyError, TypeError):
                raise MapError("bone map: pair %d needs role, source and target" % k)
        missing = [s for r, s, t in pairs if s not in set(src_names)]
        missing += [t for r, s, t in pairs if t not in set(tgt_names)]
        if missing:
            raise MapError("bone map: bones not in the skeletons: %s" % ", ".join(missing[:8]))
        geo = {r: g for r, g in source.get("geometry", {}).items() if g in set(tgt_names)}
        return BoneMap(pairs, geo, source.get("ik") if mode == "IK" else None,
                       source.get("source_preset", "file"), source.get("target_preset", "file"),
                       [p for p in source.get("properties", ()) if p[0] in set(tgt_names)],
                       source.get("unwritten", ()),
                       {r: [b for b in v if b in set(tgt_names)] for r, v in source.get("also", {}).items()})
    s_roles, s_name, t_roles, t_preset, t_name = _side_roles(
        source, target, src_names, tgt_names, src_parents, tgt_parents, src_heads, tgt_heads)
    pairs = [(r, s_roles[r], t_roles[r]) for r in ROLES if r in s_roles and r in t_roles]
    geometry, ik, props = {}, {}, []
    if t_preset is not None and mode == "IK" and t_preset.get("name") == "rigify_fk":
        t_preset, t_name = load_preset("rigify_ik"), "rigify_ik"
    if t_preset is not None:
        names = set(tgt_names)
        props = [p for p in t_preset.get("properties", ()) if p[0] in names]
        geometry = {r: g for r, g in t_preset.get("geometry", {}).items() if g in names}
        # A role the source has that the target's controls lack, but whose geometry bone exists
        # (Rigify's spine.001 / spine.002 under the torso), is not written: it follows.
        if mode == "IK":
            ik = {r: v for r, v in t_preset.get("ik", {}).items()
                  if v.get("control") in names and r in dict((p[0], 1) for p in pairs)}
    if "hips" not in dict((p[0], 1) for p in pairs):
        raise MapError("bone map (source %s -> target %s): no hips/root bone on both sides (source "
                       "roles: %s; target roles: %s): give a bone map (--map FILE.json)"
                       % (s_name, t_name, ", ".join(sorted(s_roles)) or "none",
                          ", ".join(sorted(t_roles)) or "none"))
    also = {}
    paired = dict((p[0], 1) for p in pairs)
    if t_preset is not None:
        also = {r: [b for b in v if b in set(tgt_names)] for r, v in t_preset.get("also", {}).items()
                if r in paired}
    # A middle spine bone the target has and the source lacks turns with the one below it (in
    # Rigify's FK spine spine_fk.002 hangs from the torso, not from spine_fk.001: left alone it
    # would not bend with the spine).
    for mid, below in (("spine1", "spine"),):
        if mid not in paired and below in paired and mid in t_roles:
            also.setdefault(below, []).append(t_roles[mid])
    return BoneMap(pairs, geometry, ik, s_name, t_name, props,
                   t_preset.get("unwritten", ()) if t_preset is not None else (), also)
