# SPDX-License-Identifier: GPL-3.0-or-later
"""addon/cli.py as users run it: real `blender -b --python addon/cli.py -- ...` subprocesses.

What is pinned: exit codes (0 all ok, 1 any file failed, 2 usage), the JSON summary (stdout's last
line and --summary), outputs beside the input or in --out-dir and never over an input unless
--in-place, missing and broken files reported while the others go on, --jobs N child processes,
and that the saved results are what the operator makes (checked by another Blender process that
opens the outputs: the oracle is Blender reading the file).
"""
import hashlib
import json
import math
import os
import subprocess
import time

import bpy
import cli_runner
import pytest
from mathutils import Euler, Quaternion
from quat_oracle import slerp_deviation
from fcurve_snapshot import fcurves_of, find_fcurve
from rigs import one_bone_rig
from tolerances import SLERP_F32_SLACK

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CLI = os.path.join(REPO, "addon", "cli.py")
BLENDER = cli_runner.BLENDER
# A plain Python 3 without bpy, for the CLI's parent-only mode (Debian's, as the project uses).
PYTHON = os.environ.get("MAREY_PYTHON", "/usr/bin/python3")
# A CLI run over a few small files takes ~1-3 s here; 120 s means "hung", not "slow".
TIMEOUT = 120



def run_cli(args, cwd, python=False):
    """Run the CLI in a new process; returns (exit code, summary dict or None, stdout, stderr)."""
    if python:
        if not BLENDER:
            pytest.skip("the plain-Python parent spawns Blender binaries; this is the bpy module")
        cmd = [PYTHON, CLI] + args + ["--blender", BLENDER, "--factory-startup"]
    else:
        cmd = cli_runner.cli_command(args)
    proc = subprocess.run(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          timeout=TIMEOUT)
    lines = [l for l in proc.stdout.splitlines() if l.strip()]
    summary = None
    if lines:
        try:
            summary = json.loads(lines[-1])
        except ValueError:
            summary = None
    return proc.returncode, summary, proc.stdout, proc.stderr


def run_plain(args, cwd):
    """The CLI in plain Python 3 (no bpy, no Blender started): argument handling only."""
    proc = subprocess.run([PYTHON, CLI] + args, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                          text=True, timeout=TIMEOUT)
    return proc.returncode, None, proc.stdout, proc.stderr


def inspect(paths):
    """What Blender reads from saved files: each file's armatures appended into this session
    (bpy.data.libraries.load), their bones' rotation modes and their actions' curves."""
    out = {}
    for path in paths:
        with bpy.data.libraries.load(path, link=False) as (src, dst):
            dst.objects = [name for name in src.objects]
        info = {}
        for o in dst.objects:
            if o is None or o.type != "ARMATURE":
                continue
            info[o.name.split(".")[0]] = {
                "modes": {pb.name: pb.rotation_mode for pb in o.pose.bones},
                "curves": sorted([fc.data_path, fc.array_index, len(fc.keyframe_points)]
                                 for fc in fcurves_of(o)),
            }
            bpy.data.objects.remove(o)
        out[path] = info
    return out


def played_slerp_deviation(path, source_order):
    """quat_oracle.slerp_deviation of the rebaked bone in a saved file: its rotation_quaternion
    curves (Blender evaluates them) against mathutils' slerp between the source rotations at the
    source keys, read from the file's old Euler curves (kept by the rebake, unused) and converted
    by mathutils (Euler.to_quaternion in `source_order`)."""
    with bpy.data.libraries.load(path, link=False) as (src, dst):
        dst.objects = ["Rig"]
    obj = dst.objects[0]
    try:
        euler = [find_fcurve(obj, 'pose.bones["bone"].rotation_euler', i) for i in range(3)]
        quat = [find_fcurve(obj, 'pose.bones["bone"].rotation_quaternion', i) for i in range(4)]
        assert None not in euler and None not in quat, [fc.data_path for fc in fcurves_of(obj)]
        frames = [kp.co[0] for kp in euler[0].keyframe_points]
        keys = [Euler([fc.evaluate(fr) for fc in euler], source_order).to_quaternion() for fr in frames]
        return slerp_deviation(quat, frames, keys)
    finally:
        bpy.data.objects.remove(obj)


def digest(path):
    with open(path, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


def save_rig(path, mode="XYZ", n_keys=10):
    """A one-bone armature keyed in `mode` (plain to_euler: flips), saved as a copy."""
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    obj = one_bone_rig("Rig", "bone")
    pb = obj.pose.bones["bone"]
    pb.rotation_mode = mode
    for k in range(n_keys):
        pb.rotation_euler = Quaternion((1.0, 0.3, 0.0), 0.5 * k).to_euler(mode)
        pb.keyframe_insert("rotation_euler", frame=5 * k)
        pb.location = (0.1 * k, 0.0, 0.0)
        pb.keyframe_insert("location", frame=5 * k)
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return str(path)


@pytest.fixture
def files(tmp_path, clean_scene):
    a = save_rig(tmp_path / "a.blend")
    b = save_rig(tmp_path / "b.blend", mode="ZXY")
    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)  # no armature at all
    empty = str(tmp_path / "empty.blend")
    bpy.ops.wm.save_as_mainfile(filepath=empty, copy=True)
    broken = tmp_path / "broken.blend"
    broken.write_bytes(b"this is not a blend file\n" * 10)
    return {"a": a, "b": b, "empty": empty, "broken": str(broken), "missing": str(tmp_path / "missing.blend"),
            "dir": str(tmp_path)}


def test_help_lists_commands_and_exits_zero(tmp_path):
    code, _, out, err = run_cli(["--help"], cwd=str(tmp_path))  # through Blender
    assert code == 0, err
    for word in ("bake", "rebake", "compare"):
        assert word in out
    for cmd, flags in (("bake", ("--solver", "--prefer", "--mute", "--step")),
                       ("rebake", ("--resample", "--target", "--tolerance")),
                       ("compare", ("--csv",))):
        code, _, out, _ = run_plain([cmd, "--help"], cwd=str(tmp_path))  # same parser, no Blender
        assert code == 0
        for flag in flags + ("--jobs", "--out-dir", "--in-place", "--summary"):
            assert flag in out, (cmd, flag)


def test_usage_errors_exit_two(tmp_path):
    assert run_plain(["bake", "--no-such-option", "x.blend"], cwd=str(tmp_path))[0] == 2
    assert run_plain(["rebake"], cwd=str(tmp_path))[0] == 2  # no file
    assert run_plain(["rebake", "--in-place", "--out-dir", "d", "x.blend"], cwd=str(tmp_path))[0] == 2
    assert run_plain(["rebake", "--jobs", "0", "x.blend"], cwd=str(tmp_path))[0] == 2
    assert run_plain(["frobnicate", "x.blend"], cwd=str(tmp_path))[0] == 2


def test_rebake_many_files_reports_missing_and_broken_and_goes_on(files):
    before = {k: digest(files[k]) for k in ("a", "b", "broken")}
    t0 = time.monotonic()
    code, summary, _, err = run_cli(["rebake", "--target", "QUATERNION", files["a"], files["missing"],
                                     files["broken"], files["empty"], files["b"]], cwd=files["dir"])
    wall = time.monotonic() - t0
    assert code == 1, err
    assert summary is not None and summary["command"] == "rebake" and summary["ok"] is False
    st = {os.path.basename(f["input"]): f for f in summary["files"]}
    assert [os.path.basename(f["input"]) for f in summary["files"]] == \
        ["a.blend", "missing.blend", "broken.blend", "empty.blend", "b.blend"]
    assert st["a.blend"]["status"] == "ok" and st["b.blend"]["status"] == "ok"
    assert st["missing.blend"]["status"] == "failed" and "no such file" in st["missing.blend"]["error"]
    assert st["broken.blend"]["status"] == "failed" and st["broken.blend"]["error"]
    # a file that opens but has nothing to rebake: a failure, and nothing saved for it
    assert st["empty.blend"]["status"] == "failed" and "no animated armature" in st["empty.blend"]["error"]
    assert st["empty.blend"]["output"] is None
    assert not os.path.exists(os.path.join(files["dir"], "empty.marey.blend"))
    assert summary["failed"] == 3
    for name in ("a", "b"):
        out = os.path.join(files["dir"], name + ".marey.blend")
        assert st[name + ".blend"]["output"] == out and os.path.isfile(out)
        # the file's own work took time, and no more than the whole run as this test saw it
        assert 0.0 < st[name + ".blend"]["seconds"] <= wall, (st[name + ".blend"]["seconds"], wall)
    assert {k: digest(files[k]) for k in ("a", "b", "broken")} == before  # inputs untouched
    seen = inspect([os.path.join(files["dir"], n + ".marey.blend") for n in ("a", "b")])
    for path, info in seen.items():
        assert info["Rig"]["modes"] == {"bone": "QUATERNION"}
        keyed = {(c[0], c[1]): c[2] for c in info["Rig"]["curves"]}
        for i in range(4):
            assert keyed[('pose.bones["bone"].rotation_quaternion', i)] == 10
        for i in range(3):  # kept: the old Euler curves and the location curves
            assert keyed[('pose.bones["bone"].rotation_euler', i)] == 10
            assert keyed[('pose.bones["bone"].location', i)] == 10


def test_all_ok_exits_zero_and_writes_the_summary_file(files, tmp_path):
    out_dir = tmp_path / "out"
    summary_path = tmp_path / "summary.json"
    code, summary, _, err = run_cli(["rebake", "--target", "ZYX", "--resample", "FRAMES", "--out-dir",
                                     str(out_dir), "--summary", str(summary_path), files["a"]],
                                    cwd=files["dir"])
    assert code == 0, err
    with open(summary_path) as fh:
        assert json.load(fh) == summary
    assert summary["ok"] and summary["failed"] == 0
    assert summary["addon"] == os.path.realpath(os.path.dirname(CLI))  # the source tree's add-on
    out = str(out_dir / "a.marey.blend")
    assert summary["files"][0]["output"] == out
    assert not os.path.exists(os.path.join(files["dir"], "a.marey.blend"))
    info = inspect([out])[out]["Rig"]
    assert info["modes"] == {"bone": "ZYX"}
    keyed = {(c[0], c[1]): c[2] for c in info["curves"]}
    assert keyed[('pose.bones["bone"].rotation_euler', 0)] == 46  # every frame of 0..45
    bones = summary["files"][0]["armatures"][0]["bones"]
    assert bones[0]["source_mode"] == "XYZ" and bones[0]["target_mode"] == "ZYX"


def test_never_overwrites_an_input_unless_in_place(files):
    # An input that is another input's output name: refused for that file, the other goes on.
    other = os.path.join(files["dir"], "a.marey.blend")
    save_rig(other)
    before = digest(other)
    code, summary, _, err = run_cli(["rebake", files["a"], other], cwd=files["dir"])
    assert code == 1, err
    st = [f["status"] for f in summary["files"]]
    assert st == ["failed", "ok"] and "overwrite an input" in summary["files"][0]["error"]
    assert digest(other) == before
    # --in-place does overwrite (Blender keeps its .blend1 backup)
    a_before = digest(files["a"])
    code, summary, _, err = run_cli(["rebake", "--in-place", files["a"]], cwd=files["dir"])
    assert code == 0, err
    assert summary["files"][0]["output"] == files["a"] and digest(files["a"]) != a_before
    assert inspect([files["a"]])[files["a"]]["Rig"]["modes"] == {"bone": "QUATERNION"}


def test_plain_python_parent_runs_blender_children(files, tmp_path):
    out_dir = tmp_path / "jobs"
    code, summary, _, err = run_cli(["rebake", "--target", "QUATERNION", "--out-dir", str(out_dir),
                                     files["a"], files["missing"]], cwd=files["dir"], python=True)
    assert code == 1, err  # the missing file
    assert summary["blender"] is None  # the parent had no bpy: the work was done by a child
    st = [(os.path.basename(f["input"]), f["status"]) for f in summary["files"]]
    assert st == [("a.blend", "ok"), ("missing.blend", "failed")]
    a = summary["files"][0]
    assert "process_seconds" in a and os.path.dirname(a["output"]) == str(out_dir)
    assert a["addon"] == os.path.realpath(os.path.dirname(CLI))
    assert a["armatures"][0]["bones"][0]["target_mode"] == "QUATERNION"
    assert inspect([a["output"]])[a["output"]]["Rig"]["modes"] == {"bone": "QUATERNION"}


def test_jobs_inside_blender_run_children_and_collect_failures(files, tmp_path):
    par_dir = tmp_path / "par"
    code, summary, _, err = run_cli(["rebake", "--resample", "SLERP", "--tolerance", "0.01", "--jobs", "2",
                                     "--factory-startup", "--out-dir", str(par_dir), files["a"],
                                     files["broken"], files["b"], files["missing"]], cwd=files["dir"])
    assert code == 1, err
    assert summary["jobs"] == 2 and summary["blender"] == bpy.app.version_string
    st = [(os.path.basename(f["input"]), f["status"]) for f in summary["files"]]
    assert st == [("a.blend", "ok"), ("broken.blend", "failed"), ("b.blend", "ok"), ("missing.blend", "failed")]
    assert summary["files"][1]["error"] and "no such file" in summary["files"][3]["error"]
    for f in (summary["files"][0], summary["files"][2]):
        assert "process_seconds" in f  # it came from a child process
        bone = f["armatures"][0]["bones"][0]
        assert bone["max_error"] <= math.radians(0.01) and bone["keys"] > 10 and bone["unmet"] == 0
        assert os.path.isfile(f["output"]) and os.path.dirname(f["output"]) == str(par_dir)
        # Not only the child's own report: what Blender plays from the saved file, against
        # mathutils' slerp of the source keys (the old Euler curves, kept in the file).
        order = {"a.blend": "XYZ", "b.blend": "ZXY"}[os.path.basename(f["input"])]
        dev = played_slerp_deviation(f["output"], order)
        assert dev <= math.radians(0.01) + SLERP_F32_SLACK, (math.degrees(dev), bone)


def test_an_unwritable_output_is_a_message_not_a_traceback(files, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder\n")
    # --out-dir under a regular file: each file's save fails, reported in one line
    code, summary, out, err = run_cli(["rebake", "--out-dir", str(blocker / "sub"), files["a"], files["b"]],
                                      cwd=files["dir"])
    assert code == 1, err
    assert [f["status"] for f in summary["files"]] == ["failed", "failed"]
    for f in summary["files"]:
        assert "cannot create the output folder" in f["error"], f["error"]
        assert "traceback" not in f and f["output"] is None
    assert "Traceback" not in out + err
    # --out-dir that is itself a file: a usage error before any work
    code, _, out, err = run_cli(["rebake", "--out-dir", str(blocker), files["a"]], cwd=files["dir"])
    assert code == 2 and "not a folder" in err and "Traceback" not in out + err
    # a missing and a broken file: messages too
    code, summary, out, err = run_cli(["rebake", files["missing"], files["broken"]], cwd=files["dir"])
    assert code == 1 and all(f["error"] and "\n" not in f["error"] for f in summary["files"])
    assert "Traceback" not in out + err


def test_a_child_over_its_timeout_is_reported_and_the_run_fails(files, tmp_path):
    out_dir = tmp_path / "slow"
    # 0.2 s is far below a Blender start-up here (~1 s): every child is stopped.
    code, summary, out, err = run_cli(["rebake", "--timeout", "0.2", "--out-dir", str(out_dir), files["a"], files["b"]],
                                      cwd=files["dir"], python=True)
    assert code == 1, err
    assert [f["status"] for f in summary["files"]] == ["failed", "failed"]
    assert all("timed out after 0.2 s" in f["error"] for f in summary["files"])
    assert not out_dir.exists() or not list(out_dir.iterdir())
    assert "Traceback" not in out + err
