# SPDX-License-Identifier: GPL-3.0-or-later
"""marey's headless command line: bake, rebake and compare over .blend files.

    blender -b --python addon/cli.py -- <command> [options] FILE.blend [FILE.blend ...]
    blender -b --python addon/cli.py -- --help
    /usr/bin/python3 addon/cli.py <command> --jobs 4 [options] FILE.blend ...   (spawns Blender)

Commands (each runs the add-on's operator of the same job, with the options mirrored):
  bake     marey.bake_ik on every armature with IK constraints (or --armature NAME)
  rebake   marey.rebake_rotation on every animated armature (or --armature NAME)
  compare  marey.compare_ik on every armature with IK constraints; --csv PATH ({stem} = the
           input's name) for the per-frame table. Compare saves no .blend.
More commands come from add-on modules through the table COMMANDS (Command: a module with
cli_arguments(parser) and cli_run(args)); `--help` lists them all.

Files: the result of bake / rebake is saved beside the input as NAME.marey.blend, or in
--out-dir; an input is never overwritten unless --in-place. A missing or broken file is reported
and the others go on. Exit code: 0 when every file succeeded, 1 when any failed, 2 for a usage or
set-up error. A JSON summary of the run (per file: status, output, seconds, error, details) goes
to --summary PATH and is always stdout's last line.

--jobs N runs N Blender processes in parallel, each `blender -b FILE --python cli.py -- <command>
--single ...`, and collects their JSON. Without bpy (plain python3) the CLI always works that
way; the Blender binary is --blender, $MAREY_BLENDER, or `blender` on PATH.

The add-on is the folder this file is in, used as it is when Blender already has marey's operators
registered (an installed, enabled add-on), else loaded as the package `marey`: from the source
tree by addon/dev_loader.py (a development tool, not shipped), installed by Blender's add-on
manager.
"""
import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import time
import traceback
from concurrent.futures import ThreadPoolExecutor

try:
    import bpy
except ImportError:  # plain Python: the parent of Blender processes only
    bpy = None

HERE = os.path.dirname(os.path.abspath(__file__))
ADDON_MODULE = "marey"
OUTPUT_SUFFIX = ".marey.blend"
# Marks the one stdout line of a --single child that carries its JSON result.
RESULT_MARK = "MAREY_CLI_RESULT "

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2

# Frames not converged that a progress line names (the summary keeps the results' own list).
FRAMES_SHOWN = 5

# Scene custom properties where the operators leave their last results as JSON.
RESULT_PROPS = {"bake": "marey_bake_last", "compare": "marey_compare_last", "rebake": "marey_rebake_last"}


class CliError(Exception):
    """A failure of one file (reported in the summary; the run goes on)."""


# --------------------------------------------------------------------------------------------
# Subcommands: the dispatch table
# --------------------------------------------------------------------------------------------

class Command:
    """One subcommand. module None: a batch command of this file over .blend files (OPTIONS[name],
    process_file). Otherwise the name of the add-on module that owns the command; it provides

        cli_arguments(parser)   add its options to an argparse.ArgumentParser
        cli_run(args) -> int    run it (inside Blender, the add-on loaded); the exit code

    and is imported only when its command is run (cli.py itself needs no bpy to list commands).
    In plain Python such a command is re-run as a whole in one Blender (`blender -b --python
    cli.py -- <the same arguments>`); its parser always has --blender and --factory-startup for that.
    emit_summary() prints a JSON summary the way the batch commands do."""

    def __init__(self, help, module=None):
        self.help, self.module = help, module


# Add a command with one line here (and its module's two functions).
COMMANDS = {
    "bake": Command("bake IK to rotation curves (marey.bake_ik)"),
    "rebake": Command("rebake rotation curves flip-free (marey.rebake_rotation)"),
    "compare": Command("compare Blender's IK with marey's (marey.compare_ik)"),
    "import-bvh": Command("import BVH clips, one .blend each (marey.import_bvh)", module="bvh_import"),
    "retarget": Command("retarget BVH clips onto a rig, one .blend each (marey.retarget)", module="retarget"),
    "rigify-convert": Command("convert Rigify IK <-> FK animation (marey.rigify_convert)", module="retarget_rigify"),
}


# --------------------------------------------------------------------------------------------
# Arguments
# --------------------------------------------------------------------------------------------

# Per command: (flag, operator property, argparse kwargs). Options left out (None) are not passed,
# so the operator's own defaults (and the file's scene.marey settings) apply.
_BAKE_LIKE = [
    ("--frame-start", "frame_start", {"type": int}),
    ("--frame-end", "frame_end", {"type": int}),
    ("--step", "step", {"type": int}),
    ("--solver", "solver", {"type": str}),
    ("--tolerance", "tolerance", {"type": float, "help": "position tolerance, a fraction of the chain length"}),
    ("--max-iterations", "max_iterations", {"type": int}),
    ("--restarts", "restarts", {"type": int, "help": "random restarts per frame that does not converge "
                                                    "(default: the core's)"}),
    ("--time-cap", "time_cap", {"type": float, "help": "seconds of solving per frame at most, 0: "
                                                      "no cap (default: the core's)"}),
    ("--prefer", "prefer", {"type": str.upper, "choices": ["PREVIOUS", "REST", "NONE"]}),
]
OPTIONS = {
    "bake": _BAKE_LIKE + [
        ("--mute", "mute_constraints", {"action": "store_const", "const": True,
                                        "help": "mute the IK constraints after baking"}),
        ("--no-mute", "mute_constraints", {"action": "store_const", "const": False,
                                           "help": "leave the IK constraints live"}),
        ("--keep-mode", "keep_mode", {"action": "store_const", "const": True,
                                      "help": "write each bone's rotation in its own mode"}),
    ],
    "compare": _BAKE_LIKE + [
        ("--csv", "csv_path", {"type": str, "help": "per-frame CSV; {stem} is replaced by the input's name"}),
    ],
    "rebake": [
        ("--bones", "bones", {"type": str.upper, "choices": ["ANIMATED", "SELECTED"],
                              "help": "which bones (default ANIMATED)"}),
        ("--bone-names", "bone_names", {"type": str, "help": "comma-separated bone names"}),
        ("--target", "target_mode", {"type": str.upper, "choices": ["QUATERNION", "XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]}),
        ("--resample", "resample", {"type": str.upper, "choices": ["KEYS", "FRAMES", "SLERP"]}),
        ("--tolerance", "tolerance", {"type": float, "help": "SLERP tolerance in degrees (default 0.1)"}),
        ("--frame-start", "frame_start", {"type": int, "help": "with --frame-end: rebake this range only"}),
        ("--frame-end", "frame_end", {"type": int}),
        ("--interpolation", "interpolation", {"type": str.upper, "choices": ["LINEAR", "BEZIER", "CONSTANT"]}),
    ],
}
COMMON = [
    ("--armature", {"type": str, "help": "only this armature object"}),
    ("--out-dir", {"type": str, "help": "write results here (default: beside each input)"}),
    ("--in-place", {"action": "store_true", "help": "overwrite the inputs"}),
    ("--jobs", {"type": int, "default": 1, "help": "Blender processes in parallel (default 1)"}),
    ("--summary", {"type": str, "help": "also write the JSON summary to this file"}),
    ("--blender", {"type": str, "help": "Blender binary for --jobs (default: this Blender, "
                                        "$MAREY_BLENDER, or blender on PATH)"}),
    ("--timeout", {"type": float, "help": "seconds per file with --jobs (default: none)"}),
    ("--factory-startup", {"action": "store_true", "help": "start child Blenders with --factory-startup"}),
    ("--debug", {"action": "store_true", "help": "add the Python traceback of an internal error to "
                                                 "its file's summary entry"}),
]


def build_parser():
    parser = argparse.ArgumentParser(
        prog="blender -b --python cli.py --",
        description="marey's headless bake / rebake / compare over .blend files.",
        epilog="Exit code 0: all files succeeded; 1: some failed; 2: usage error.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for cmd, command in COMMANDS.items():
        if command.module is not None:  # listed only; main() hands it to its module
            sub.add_parser(cmd, help=command.help, add_help=False)
            continue
        p = sub.add_parser(cmd, help=command.help, description=command.help)
        for flag, dest, kw in OPTIONS[cmd]:
            if "action" not in kw and "choices" not in kw:
                kw = dict(kw, metavar=dest.upper())
            p.add_argument(flag, dest="op_" + dest, default=None, **kw)
        for flag, kw in COMMON:
            p.add_argument(flag, **kw)
        p.add_argument("--single", action="store_true", help=argparse.SUPPRESS)
        p.add_argument("--output", type=str, help=argparse.SUPPRESS)  # a child's decided output path
        p.add_argument("files", nargs="+", metavar="FILE.blend")
    return parser


def _bpy_module():
    """True when bpy is PyPI's Blender-as-a-module in a plain Python (no Blender binary: this
    script is run as `python cli.py ...` and its children the same way)."""
    return bpy is not None and not bpy.app.binary_path


def script_args(argv):
    """The arguments meant for us: after Blender's `--` (or all, in plain Python, with or without
    the bpy module)."""
    if "--" in argv:
        return argv[argv.index("--") + 1:]
    return argv[1:] if bpy is None or _bpy_module() else []


def operator_kwargs(args):
    """The options given on the command line, as the operator's keyword arguments."""
    kw = {}
    for _flag, dest, _ in OPTIONS[args.command]:
        v = getattr(args, "op_" + dest, None)
        if v is not None:
            kw[dest] = v
    return kw


def child_options(args):
    """The command-line options to pass on to a --single child (operator options + --armature)."""
    out = []
    seen = set()
    for flag, dest, kw in OPTIONS[args.command]:
        v = getattr(args, "op_" + dest, None)
        if v is None or dest in seen:
            continue
        seen.add(dest)
        if kw.get("action") == "store_const":
            if dest == "mute_constraints":
                out.append("--mute" if v else "--no-mute")
            else:
                out.append(flag)
        else:
            out += [flag, str(v)]
    if args.armature:
        out += ["--armature", args.armature]
    if args.debug:
        out.append("--debug")
    return out


def output_path(args, path):
    if args.command == "compare":
        return None
    if args.in_place:
        return os.path.abspath(path)
    stem = os.path.basename(path)
    stem = stem[:-len(".blend")] if stem.endswith(".blend") else stem
    folder = args.out_dir if args.out_dir else os.path.dirname(os.path.abspath(path))
    return os.path.abspath(os.path.join(folder, stem + OUTPUT_SUFFIX))


def plan_outputs(args):
    """Per input: (input, output or None, error or None). Outputs never overwrite an input
    (unless --in-place) and never collide with each other."""
    inputs = {os.path.realpath(f) for f in args.files}
    taken = set()
    plans = []
    for f in args.files:
        out = output_path(args, f)
        err = None
        if out is not None and not args.in_place:
            real = os.path.realpath(out)
            if real in inputs:
                err = "output %s would overwrite an input (use --in-place to allow)" % out
            elif real in taken:
                err = "output %s is also another input's output (same name; use separate runs)" % out
            taken.add(real)
        plans.append((f, out, err))
    return plans


# --------------------------------------------------------------------------------------------
# Inside Blender: the add-on and one file
# --------------------------------------------------------------------------------------------

def _operators_registered():
    try:
        bpy.ops.marey.rebake_rotation.get_rna_type()
        bpy.ops.marey.bake_ik.get_rna_type()
        return True
    except (KeyError, AttributeError):
        return False


def _addon_folder():
    """The folder of the add-on whose operators are registered (for the summary)."""
    cls = getattr(bpy.types, "MAREY_OT_rebake_rotation", None)
    mod = sys.modules.get(getattr(cls, "__module__", ""), None)
    return os.path.dirname(os.path.realpath(mod.__file__)) if mod is not None else None


def _addon_module(name):
    """A module of the add-on whose operators are registered (this file runs as a script, not
    as a module of that package: `marey`, or bl_ext.<repo>.marey as an extension)."""
    import importlib
    package = bpy.types.MAREY_OT_rebake_rotation.__module__.rpartition(".")[0]
    return importlib.import_module(package + "." + name)


def _source_tree_loader():
    """addon/dev_loader.py beside this file when run from marey's source tree (imported by its
    path: sys.path is left alone), or None in an installed add-on (the loader does not ship)."""
    import importlib.util
    path = os.path.join(HERE, "dev_loader.py")
    if not os.path.isfile(path):
        return None
    spec = importlib.util.spec_from_file_location("marey_dev_loader", path)
    loader = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(loader)
    return loader


def ensure_addon():
    """marey's operators, registered: as they are when Blender already has them (an installed,
    enabled add-on), else this folder's add-on: from the source tree through its dev_loader, or,
    installed as a legacy add-on but not enabled, through Blender's add-on manager. Returns the
    add-on's folder; raises CliError with the reason otherwise."""
    if _operators_registered():
        return _addon_folder()
    loader = _source_tree_loader()
    errors = []
    if loader is not None:
        try:
            loader.load()
        except Exception as e:  # an import error of the add-on, or another marey registered
            errors.append("%s: %s" % (type(e).__name__, e))
    elif os.path.basename(HERE) == ADDON_MODULE and os.path.dirname(HERE) in sys.path:
        import addon_utils
        addon_utils.enable(ADDON_MODULE, default_set=False, handle_error=errors.append)
    else:
        errors.append("not in the source tree and not an add-on Blender can import: enable marey "
                      "in Preferences > Add-ons first")
    if errors or not _operators_registered():
        raise CliError("cannot enable the marey add-on from %s: %s"
                       % (HERE, errors[0] if errors else "its operators are not registered"))
    return _addon_folder()


def _armatures(args, need_ik):
    """The armatures to run on, and the ones skipped [(name, why)]. With need_ik, an armature
    without an IK goal (no IK constraint, or only ones the user muted or set to influence 0:
    goals.ik_constraints' rule) is skipped, not a failure; the file fails only when no armature
    has a goal. --armature NAME is run whatever it has (the operator then says what is wrong)."""
    scene = bpy.context.scene
    objs = [o for o in bpy.context.view_layer.objects if o.type == "ARMATURE"]
    if args.armature:
        objs = [o for o in objs if o.name == args.armature]
        if not objs:
            raise CliError("no armature named %r in the view layer" % args.armature)
        return objs, []
    skipped = []
    if need_ik:
        goals = _addon_module("goals")
        with_goals = []
        for o in objs:
            n_ik = sum(1 for pb in o.pose.bones for c in pb.constraints if c.type == "IK")
            if goals.ik_constraints(o):
                with_goals.append(o)
            elif n_ik:
                skipped.append((o.name, "no IK goal: its %d IK constraint(s) are muted or at "
                                        "influence 0" % n_ik))
            else:
                skipped.append((o.name, "no IK constraint"))
        objs = with_goals
        if not objs:
            raise CliError("no armature with IK constraints (scene %r)%s"
                           % (scene.name, "".join("; skipped %s: %s" % s for s in skipped)))
    else:
        anim = _addon_module("anim")  # the one layer over Blender versions (slotted actions)
        objs = [o for o in objs if anim.fcurves(o)]
        if not objs:
            raise CliError("no animated armature (scene %r)" % scene.name)
    return objs, skipped


def _run_operator(cmd, obj, kw, args, path):
    scene = bpy.context.scene
    kw = dict(kw)
    if cmd == "rebake":
        kw.setdefault("bones", "ANIMATED")
        kw["armature"] = obj.name
        if "tolerance" in kw:
            kw["tolerance"] = math.radians(kw["tolerance"])
        if "frame_start" in kw or "frame_end" in kw:
            if "frame_start" not in kw or "frame_end" not in kw:
                raise CliError("rebake: give both --frame-start and --frame-end (or neither)")
            kw["use_key_range"] = False
        op = bpy.ops.marey.rebake_rotation
    elif cmd == "bake":
        op = bpy.ops.marey.bake_ik
    else:
        if "csv_path" in kw:
            stem = os.path.basename(path)
            stem = stem[:-len(".blend")] if stem.endswith(".blend") else stem
            csv = kw["csv_path"].replace("{stem}", stem)
            if len(args.files) > 1 and "{stem}" not in kw["csv_path"] and not args.single:
                raise CliError("compare --csv with several files needs {stem} in the path")
            kw["csv_path"] = os.path.abspath(csv)
        op = bpy.ops.marey.compare_ik
    _addon_module("anim").activate_only(obj, bpy.context.view_layer)
    prop = RESULT_PROPS[cmd]
    if prop in scene:
        del scene[prop]
    try:
        result = op("EXEC_DEFAULT", **kw)
    except (RuntimeError, TypeError) as e:  # an ERROR report, or a bad option value
        raise CliError("%s on %r: %s" % (op.idname_py(), obj.name, _message(e)))
    if result != {"FINISHED"}:
        raise CliError("%s on %r: %s" % (op.idname_py(), obj.name, ", ".join(sorted(result))))
    details = json.loads(scene[prop]) if prop in scene else {}
    details.pop("per_frame", None)  # compare's table goes to --csv, not into the summary
    details.setdefault("armature", obj.name)
    return details


def _message(exc):
    """An exception as one line for the summary. Blender turns an exception inside an operator
    into a RuntimeError whose text is the whole Python traceback: keep only its last line (the
    exception itself)."""
    text = str(exc).strip()
    if "Traceback (most recent call last)" in text:
        lines = [l.strip() for l in text.splitlines() if l.strip()]
        text = "internal error in the operator: " + (lines[-1] if lines else "?")
    return " ".join(text.split())


def _save(out):
    """Save the open file as `out` (a copy: the session keeps its own path)."""
    folder = os.path.dirname(out)
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as e:
        raise CliError("cannot create the output folder %s: %s" % (folder, e.strerror or e))
    if not os.path.isdir(folder):
        raise CliError("cannot write into %s: not a folder" % folder)
    try:
        bpy.ops.wm.save_as_mainfile(filepath=out, check_existing=False, copy=True)
    except RuntimeError as e:
        raise CliError("cannot save %s: %s" % (out, _message(e)))
    if not os.path.isfile(out):
        raise CliError("cannot save %s: Blender wrote nothing" % out)


def process_file(args, path, out, loaded=False):
    """Run the command on one file in this Blender; returns its summary entry (never raises)."""
    t0 = time.perf_counter()
    entry = {"input": os.path.abspath(path), "output": out, "status": "failed", "error": None,
             "seconds": 0.0, "armatures": []}
    try:
        if not os.path.isfile(path):
            raise CliError("no such file: %s" % path)
        if loaded:
            if os.path.realpath(bpy.data.filepath or "") != os.path.realpath(path):
                raise CliError("Blender could not open %s" % path)
        else:
            try:
                bpy.ops.wm.open_mainfile(filepath=os.path.abspath(path), load_ui=False)
            except RuntimeError as e:
                raise CliError("cannot open %s: %s" % (path, _message(e)))
        kw = operator_kwargs(args)
        failures = []
        objs, skipped = _armatures(args, need_ik=args.command != "rebake")
        entry["skipped"] = [{"armature": name, "reason": why} for name, why in skipped]
        for obj in objs:
            try:
                entry["armatures"].append(_run_operator(args.command, obj, kw, args, path))
            except CliError as e:
                failures.append(str(e))
        if failures:
            raise CliError("; ".join(failures))
        if out is not None:
            _save(out)
        entry["status"] = "ok"
    except CliError as e:
        entry["error"] = str(e)
    except Exception as e:  # never let one file stop the run, nor show a traceback
        entry["error"] = "internal error: %s: %s" % (type(e).__name__, _message(e))
        if getattr(args, "debug", False):
            entry["traceback"] = traceback.format_exc()
    if entry["status"] != "ok":
        entry["output"] = None  # nothing was written
    entry["seconds"] = time.perf_counter() - t0
    return entry


# --------------------------------------------------------------------------------------------
# Parent: several files, several processes
# --------------------------------------------------------------------------------------------

def blender_binary(args):
    """What runs a child: --blender, this Blender, this Python when it has the bpy module, or
    $MAREY_BLENDER / `blender` on PATH."""
    if args.blender:
        return args.blender
    if bpy is not None:
        return bpy.app.binary_path or sys.executable
    return os.environ.get("MAREY_BLENDER") or shutil.which("blender")


def child_command(args, path, out, binary):
    """The command line of a --single child for one file: `blender -b FILE --python cli.py --
    ...`, or `python cli.py ...` when binary is this Python with the bpy module (the child then
    opens the file itself)."""
    opts = [args.command, "--single"] + child_options(args)
    if out is not None:
        opts += ["--output", out]
    opts.append(os.path.abspath(path))
    if _bpy_module() and binary == sys.executable:
        return [binary, os.path.abspath(__file__)] + opts
    cmd = [binary, "-b"]
    if args.factory_startup:
        cmd.append("--factory-startup")
    return cmd + [os.path.abspath(path), "--python", os.path.abspath(__file__), "--"] + opts


def run_child(args, path, out, binary):
    """One file in its own Blender process; its JSON result, or a failure entry."""
    t0 = time.perf_counter()
    entry = {"input": os.path.abspath(path), "output": None, "status": "failed", "error": None,
             "seconds": 0.0, "armatures": []}
    if not os.path.isfile(path):
        entry["error"] = "no such file: %s" % path
        return entry
    cmd = child_command(args, path, out, binary)
    try:
        proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              timeout=args.timeout)
    except subprocess.TimeoutExpired:
        entry["error"] = "timed out after %g s" % args.timeout
        entry["seconds"] = time.perf_counter() - t0
        return entry
    except OSError as e:
        entry["error"] = "cannot start Blender (%s): %s" % (binary, e)
        return entry
    result = None
    for line in proc.stdout.splitlines():
        if line.startswith(RESULT_MARK):
            try:
                result = json.loads(line[len(RESULT_MARK):])
            except ValueError:
                pass
    if result is None:
        lines = [l for l in (proc.stderr + "\n" + proc.stdout).splitlines() if l.strip()]
        errors = [l for l in lines if "rror" in l] or lines or ["no output"]
        tail = errors[-3:]
        entry["error"] = "Blender exited with status %d without a result: %s" % (proc.returncode, " | ".join(tail))
        entry["seconds"] = time.perf_counter() - t0
        return entry
    result["process_seconds"] = time.perf_counter() - t0
    return result


def run(args):
    """All files: in this Blender (jobs 1 inside Blender), else in child processes."""
    plans = plan_outputs(args)
    results = [None] * len(plans)
    todo = []
    for i, (f, out, err) in enumerate(plans):
        if err:
            results[i] = {"input": os.path.abspath(f), "output": None, "status": "failed",
                          "error": err, "seconds": 0.0, "armatures": []}
        else:
            todo.append((i, f, out))
    if bpy is not None and args.jobs <= 1:
        args.addon_folder = ensure_addon()
        for i, f, out in todo:
            results[i] = process_file(args, f, out)
            _progress(results[i])
    else:
        binary = blender_binary(args)
        if not binary:
            raise CliError("no Blender binary: give --blender or set MAREY_BLENDER")
        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            futures = {pool.submit(run_child, args, f, out, binary): i for i, f, out in todo}
            for fut, i in futures.items():
                results[i] = fut.result()
                _progress(results[i])
    return results


def _not_converged(details):
    """The frames an armature's bake or compare did not converge on: (how many, the first few)."""
    details = details.get("summary", details)  # compare: {"summary": {..., "marey": {...}}}
    inner = details.get("marey", details)
    frames, converged = details.get("frames"), inner.get("converged_frames")
    if not isinstance(frames, int) or not isinstance(converged, int):
        return 0, []
    return frames - converged, list(inner.get("failed_frames") or [])


def armature_lines(entry):
    """One line per armature of a file's entry: frames converged, the first that did not, or why
    it was skipped."""
    lines = []
    for d in entry.get("armatures", []):
        s = d.get("summary", d)
        if "converged_frames" not in s.get("marey", s):
            continue  # rebake: nothing solved
        n_failed, failed = _not_converged(d)
        text = "  %s: converged %d/%d frame(s)" % (s.get("armature", d.get("armature", "?")),
                                                  s["frames"] - n_failed, s["frames"])
        if n_failed:
            text += "; not converged: %s%s" % (", ".join("%g" % f for f in failed[:FRAMES_SHOWN]),
                                               ", ..." if n_failed > FRAMES_SHOWN else "")
        lines.append(text)
    for s in entry.get("skipped", []):
        lines.append("  %s: skipped (%s)" % (s["armature"], s["reason"]))
    return lines


def _progress(entry):
    print("marey %s: %s (%.2f s)%s" % (entry["status"], entry["input"],
                                       entry.get("process_seconds", entry["seconds"]),
                                       ": " + entry["error"] if entry.get("error") else ""),
          file=sys.stderr)
    for line in armature_lines(entry):
        print(line, file=sys.stderr)


def emit_summary(summary, path=None):
    """A run's JSON summary: stdout's last line, and the file `path` when given."""
    text = json.dumps(summary)
    if path:
        with open(path, "w") as fh:
            fh.write(text + "\n")
    print(text)


def _command_word(words):
    """The subcommand named in the arguments (the first one not an option), or None."""
    for w in words:
        if not w.startswith("-"):
            return w
    return None


def _launch_arguments(parser):
    """The options of a module command that matter only when plain Python starts Blender."""
    parser.add_argument("--blender", type=str, help="Blender binary when run from plain Python "
                                                    "(default: $MAREY_BLENDER, or blender on PATH)")
    parser.add_argument("--factory-startup", action="store_true",
                        help="start that Blender with --factory-startup")


def run_module_command(name, words):
    """A command whose module is an add-on module (Command.module): its own parser and run
    function, inside Blender; from plain Python, the same arguments in one Blender process."""
    command = COMMANDS[name]
    rest = words[words.index(name) + 1:]
    if bpy is None:
        pre = argparse.ArgumentParser(add_help=False)
        _launch_arguments(pre)
        launch, _ = pre.parse_known_args(rest)
        binary = launch.blender or os.environ.get("MAREY_BLENDER") or shutil.which("blender")
        if not binary:
            print("cli.py: %s runs inside Blender: give --blender or set MAREY_BLENDER" % name,
                  file=sys.stderr)
            return EXIT_USAGE
        cmd = [binary, "-b"] + (["--factory-startup"] if launch.factory_startup else [])
        try:
            return subprocess.call(cmd + ["--python", os.path.abspath(__file__), "--"] + words)
        except OSError as e:
            print("cli.py: cannot start Blender (%s): %s" % (binary, e), file=sys.stderr)
            return EXIT_USAGE
    try:
        ensure_addon()
        module = _addon_module(command.module)
    except Exception as e:  # CliError, or the module's import error: a message, no traceback
        print("cli.py: %s: %s" % (name, e if isinstance(e, CliError) else
                                  "cannot load %s: %s: %s" % (command.module, type(e).__name__, _message(e))),
              file=sys.stderr)
        return EXIT_USAGE
    parser = argparse.ArgumentParser(prog="blender -b --python cli.py -- " + name,
                                     description=command.help)
    _launch_arguments(parser)
    module.cli_arguments(parser)
    try:
        args = parser.parse_args(rest)
    except SystemExit as e:
        return EXIT_OK if e.code == 0 else EXIT_USAGE
    args.command = name
    try:
        return int(module.cli_run(args))
    except Exception as e:  # a bug in the command: a message and a usage-level exit
        print("cli.py: %s: internal error: %s: %s" % (name, type(e).__name__, _message(e)),
              file=sys.stderr)
        return EXIT_USAGE


def main(argv=None):
    argv = sys.argv if argv is None else argv
    words = script_args(argv)
    name = _command_word(words)
    if name in COMMANDS and COMMANDS[name].module is not None:
        return run_module_command(name, words)
    parser = build_parser()
    try:
        args = parser.parse_args(words)
    except SystemExit as e:  # --help (0) or a usage error (2): argparse has printed why
        return EXIT_OK if e.code == 0 else EXIT_USAGE
    if args.jobs < 1:
        print("cli.py: --jobs must be >= 1", file=sys.stderr)
        return EXIT_USAGE
    if args.in_place and args.out_dir:
        print("cli.py: --in-place and --out-dir exclude each other", file=sys.stderr)
        return EXIT_USAGE
    if args.out_dir and os.path.exists(args.out_dir) and not os.path.isdir(args.out_dir):
        print("cli.py: --out-dir %s exists and is not a folder" % args.out_dir, file=sys.stderr)
        return EXIT_USAGE
    if args.single:  # a child: one file, already loaded by `blender -b FILE`
        if bpy is None:
            print("cli.py: --single runs inside Blender only", file=sys.stderr)
            return EXIT_USAGE
        try:
            folder = ensure_addon()
            # loaded by `blender -b FILE`; a bpy-module child (or a file Blender could not open)
            # opens it here
            loaded = bool(bpy.data.filepath) and \
                os.path.realpath(bpy.data.filepath) == os.path.realpath(args.files[0])
            entry = process_file(args, args.files[0], args.output, loaded=loaded)
            entry["addon"] = folder
        except Exception as e:  # CliError, or a bug: either way one line in the parent's summary
            msg = str(e) if isinstance(e, CliError) else "internal error: %s: %s" % (type(e).__name__, _message(e))
            entry = {"input": os.path.abspath(args.files[0]), "output": None, "status": "failed",
                     "error": msg, "seconds": 0.0, "armatures": []}
        print(RESULT_MARK + json.dumps(entry))
        return EXIT_OK if entry["status"] == "ok" else EXIT_FAILED
    t0 = time.perf_counter()
    try:
        results = run(args)
    except CliError as e:
        print("cli.py: %s" % e, file=sys.stderr)
        results = None
    except Exception as e:  # a bug outside any one file: a message and a summary, no traceback
        print("cli.py: internal error: %s: %s" % (type(e).__name__, _message(e)), file=sys.stderr)
        if args.debug:
            traceback.print_exc()
        results = None
    per_armature = [_not_converged(d) for r in results or [] for d in r.get("armatures", [])]
    summary = {
        "command": args.command,
        "ok": bool(results) and all(r["status"] == "ok" for r in results),
        "failed": sum(1 for r in results if r["status"] != "ok") if results else len(args.files),
        # frames not converged over every armature of every file, and the armatures skipped
        "not_converged_frames": sum(n for n, _ in per_armature),
        "skipped_armatures": sum(len(r.get("skipped", [])) for r in results or []),
        "files": results or [],
        "jobs": args.jobs,
        "seconds": time.perf_counter() - t0,
        "blender": bpy.app.version_string if bpy is not None else None,
        "addon": getattr(args, "addon_folder", None),  # in-process runs; children say it per file
    }
    if results is None:
        summary["error"] = "set-up failed (see stderr)"
    emit_summary(summary, args.summary)
    if results is None:
        return EXIT_USAGE
    return EXIT_OK if summary["ok"] else EXIT_FAILED


if __name__ == "__main__":
    try:
        code = main()
    except Exception as exc:  # the last net: a message and a usage-level exit, never a traceback
        print("cli.py: internal error: %s: %s" % (type(exc).__name__, _message(exc)), file=sys.stderr)
        code = EXIT_USAGE
    sys.stdout.flush()
    sys.stderr.flush()
    # Blender ignores a --python script's exceptions (exit status 0) unless --python-exit-code is
    # given, but ends with the status of a SystemExit: so every path exits explicitly.
    sys.exit(code)
