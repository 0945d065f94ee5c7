# SPDX-License-Identifier: GPL-3.0-or-later
"""marey's sidebar in a real Blender window (issue #9 item 7): headless runs never call a panel's
draw(), so this test starts Debian's Blender binary with a window on a virtual X display (Xvfb,
`xvfb-run`), and this same file, run there as a script, drives it:

1. loads the add-on (addon/dev_loader.py), appends Rigify's generated human rig
   (tests/blender/rigify_rigs.py; a generated plain chain when Rigify is missing) and keys its four
   limb IK controls over the scene's frames, selects it;
2. opens the 3D view's sidebar and switches it to marey's tab (simulated clicks down the sidebar's
   tab strip, --enable-event-simulate, until marey's panel is drawn: the active tab cannot be set
   from Python in 3.4); the splash screen is turned off first (it would take the clicks);
3. forces draws (wm.redraw_timer), runs the panel's buttons' operators (bake, compare, solve) in
   the 3D view's context, forces draws again with their results shown;
4. saves a screenshot of the window and of the sidebar into MAREY_ARTIFACTS (default out/ui in
   the repository: kept after the run), and quits.

Every marey panel's draw() is wrapped so an exception in it is recorded (and re-raised, so Blender
prints it as it would for a user); the test fails on any 'Traceback' or 'Error' Blender printed,
on a draw that never happened, and unless each screenshot is a non-empty PNG of the window's
size. It skips, saying why, without xvfb-run or without a Blender binary (the bpy module has no
window).
"""
import json
import os
import shutil
import struct
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
ADDON = os.path.join(REPO, "addon")

# The driver's one line of results on stdout, after this mark.
RESULT_MARK = "MAREY_UI_RESULT "
# The virtual screen: big enough for the 3D view and a sidebar wide enough to read the panel.
SCREEN = (1600, 1400)
# Scene frames keyed and baked: short, the test is about the UI, not the solver.
FRAMES = (1, 12)
# Walking the sidebar's tab strip: pixels from the region's right edge to the middle of the
# strip (tabs are ~20 px wide at UI scale 1), and pixels between two clicks (a tab is ~50 px high).
TAB_STRIP_INSET = 10
TAB_STEP = 15
# Timer steps (STEP_SECONDS each) of redrawing after the operators, before the screenshot.
SETTLE_STEPS = 4
STEP_SECONDS = 0.2
# A run takes ~15 s here (Rigify's generation ~4 s, Blender's start, the bake); this means hung.
TIMEOUT = 240
PANELS = ("MAREY_PT_ik", "MAREY_PT_result", "MAREY_PT_rebake")

# Lines a windowed Blender may print in a container that say "Error" but are not errors of
# marey's: the audio probes of a machine without a sound card. Each is a prefix-like substring,
# stated here so the filter cannot hide more (none of them appeared on the test machine).
BENIGN = (
    "ALSA lib",                       # no sound card in the container
    "AL lib:",                        # OpenAL's device probe
)


def artifacts_dir():
    return os.environ.get("MAREY_ARTIFACTS") or os.path.join(REPO, "out", "ui")


def png_size(path):
    """(width, height) of a PNG file, from its IHDR chunk; ValueError if it is not a PNG."""
    with open(path, "rb") as fh:
        head = fh.read(24)
    if len(head) < 24 or head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        raise ValueError("%s is not a PNG file" % path)
    return struct.unpack(">II", head[16:24])


# ---------------------------------------------------------------------------------------------
# The test (run by tests/blender/run.py inside any Blender: it starts its own windowed one)
# ---------------------------------------------------------------------------------------------

def _blender_binary():
    """Debian's Blender binary: $MAREY_BLENDER, else `blender` on PATH. Not this process's
    bpy.app.binary_path: under the bpy module that is a stand-in over the module
    (tests/blender/bpy_host.py), which has no window."""
    return os.environ.get("MAREY_BLENDER") or shutil.which("blender")


def test_the_sidebar_draws_and_its_buttons_run_in_a_real_window():
    import pytest
    if "bpy_host" in sys.modules:
        pytest.skip("the bpy module has no window: this test starts Debian's Blender binary itself "
                    "and runs in the Debian Blender layer only")
    xvfb = shutil.which("xvfb-run")
    if xvfb is None:
        pytest.skip("xvfb-run is not installed (Debian's xvfb; .ci/setup installs it)")
    if shutil.which("xauth") is None:
        pytest.skip("xauth is not installed (xvfb-run needs it; .ci/setup installs it)")
    binary = _blender_binary()
    if not binary:
        pytest.skip("no Blender binary (set MAREY_BLENDER): a window needs the real Blender")
    out = artifacts_dir()
    os.makedirs(out, exist_ok=True)
    for name in ("window.png", "sidebar.png"):
        if os.path.exists(os.path.join(out, name)):
            os.remove(os.path.join(out, name))
    cmd = [xvfb, "-a", "-s", "-screen 0 %dx%dx24" % SCREEN, binary, "--factory-startup",
           "--enable-event-simulate", "--window-geometry", "0", "0", str(SCREEN[0]), str(SCREEN[1]),
           "--python", os.path.abspath(__file__), "--", "--driver", out]
    proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          timeout=TIMEOUT)
    text = proc.stdout + "\n" + proc.stderr
    with open(os.path.join(out, "blender_output.txt"), "w") as fh:
        fh.write(text)
    results = [json.loads(l[len(RESULT_MARK):]) for l in proc.stdout.splitlines()
               if l.startswith(RESULT_MARK)]
    assert results, "the driver printed no result (exit %d):\n%s" % (proc.returncode, text[-3000:])
    r = results[-1]
    problems = [l for l in text.splitlines()
                if ("Traceback" in l or "Error" in l) and not any(b in l for b in BENIGN)]
    assert not problems, "Blender printed errors:\n%s" % "\n".join(problems[:40])
    assert not r["draw_errors"], r["draw_errors"]
    assert r["tab_found"], "marey's tab was never drawn (the whole tab strip clicked)"
    for panel in ("MAREY_PT_ik", "MAREY_PT_result"):
        assert r["draws"].get(panel, 0) >= 2, r["draws"]  # before and after the operators
    assert r["operators"] == {"bake_ik": ["FINISHED"], "compare_ik": ["FINISHED"],
                              "solve_ik": ["FINISHED"]}, r["operators"]
    assert r["results_shown"] == {"bake": True, "compare": True}, r
    for name, size in (("window.png", tuple(r["window_size"])), ("sidebar.png", None)):
        path = os.path.join(out, name)
        assert os.path.isfile(path) and os.path.getsize(path) > 0, path
        w, h = png_size(path)
        assert w > 0 and h > 0
        if size is not None:
            assert (w, h) == size, (name, (w, h), size)
    assert proc.returncode == 0, text[-3000:]


# ---------------------------------------------------------------------------------------------
# The driver (this file run as `blender --python test_ui_xvfb.py -- --driver OUT`)
# ---------------------------------------------------------------------------------------------

class _Driver:
    def __init__(self, out):
        import bpy
        self.bpy = bpy
        self.out = out
        self.draws = {}
        self.draw_errors = []
        self.steps = 0
        self.tab_clicks = 0
        self.settle = 0
        self.result = {"draw_errors": self.draw_errors, "draws": self.draws, "tab_found": False,
                       "operators": {}, "results_shown": {}, "rig": None}

    # -- set-up --------------------------------------------------------------------------------
    def setup(self):
        bpy = self.bpy
        for path in (ADDON, HERE):
            if path not in sys.path:
                sys.path.insert(0, path)
        import dev_loader
        dev_loader.load()
        for name in PANELS:
            self._wrap_draw(getattr(bpy.types, name))
        scene = bpy.context.scene
        scene.frame_start, scene.frame_end = FRAMES
        for obj in list(scene.objects):  # the factory cube, camera and light
            bpy.data.objects.remove(obj)
        rig, controls = self._rig()
        self.result["rig"] = rig.name
        self.result["controls"] = controls
        scene.frame_set(FRAMES[0])

    def _rig(self):
        """Rigify's generated human with its limb IK controls keyed, or a plain chain with an IK
        target when Rigify is not available."""
        bpy = self.bpy
        import random
        rng = random.Random(20261222)
        try:
            import rigify_rigs
            ok, why = rigify_rigs.rigify_available()
            if not ok:
                raise RuntimeError(why)
            rig = rigify_rigs.generated_rig("human")
            controls = rigify_rigs.ik_controls(rig)
            for name in controls:
                pb = rig.pose.bones[name]
                for f in range(FRAMES[0], FRAMES[1] + 1, 3):
                    pb.location = (rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05),
                                   rng.uniform(-0.03, 0.05))
                    pb.keyframe_insert("location", frame=f)
            return rig, controls
        except RuntimeError as e:
            print("marey ui driver: no Rigify rig (%s): a plain chain instead" % e)
        from rigs import add_empty, add_ik, chain_rig, key_location
        rig = chain_rig(3)
        target = add_empty("Target")
        key_location(target, [(FRAMES[0], (0.6, 0.3, 2.2)), (FRAMES[1], (-0.5, 0.4, 2.0))])
        add_ik(rig, "b02", target, 3)
        bpy.context.view_layer.objects.active = rig
        rig.select_set(True)
        return rig, ["Target"]

    def _wrap_draw(self, cls):
        original = cls.draw
        draws, errors = self.draws, self.draw_errors

        def draw(panel, context):
            draws[cls.__name__] = draws.get(cls.__name__, 0) + 1
            try:
                return original(panel, context)
            except Exception as e:
                errors.append("%s.draw: %s: %s" % (cls.__name__, type(e).__name__, e))
                raise
        cls.draw = draw

    # -- the window ----------------------------------------------------------------------------
    def view3d(self):
        bpy = self.bpy
        window = bpy.context.window_manager.windows[0]
        areas = [a for a in window.screen.areas if a.type == 'VIEW_3D']
        area = max(areas, key=lambda a: a.width * a.height)
        region = next(r for r in area.regions if r.type == 'UI')
        return window, area, region

    def redraw(self):
        window, area, _ = self.view3d()
        with self.bpy.context.temp_override(window=window, area=area):
            self.bpy.ops.wm.redraw_timer(type='DRAW_WIN_SWAP', iterations=2)

    def open_sidebar(self):
        """The 3D view maximized (Ctrl+Space: the sidebar gets the window's height, the results
        fit) with its sidebar shown."""
        window, area, _ = self.view3d()
        with self.bpy.context.temp_override(window=window, area=area):
            self.bpy.ops.screen.screen_full_area()
        window, area, _ = self.view3d()
        area.spaces.active.show_region_ui = True
        self.redraw()

    def next_tab(self):
        """Click the next point down the sidebar's tab strip (its right edge; the tabs' size
        depends on the UI scale and the font, so the strip is walked, TAB_STEP pixels a click,
        from its top until marey's panel draws)."""
        window, area, region = self.view3d()
        x = region.x + region.width - TAB_STRIP_INSET
        y = region.y + region.height - TAB_STEP * self.tab_clicks
        self.tab_clicks += 1
        if y < region.y:
            return False
        window.event_simulate(type='MOUSEMOVE', value='NOTHING', x=x, y=y)
        window.event_simulate(type='LEFTMOUSE', value='PRESS', x=x, y=y)
        window.event_simulate(type='LEFTMOUSE', value='RELEASE', x=x, y=y)
        return True

    # -- steps, one per timer call (Blender handles the simulated events in between) ---------
    def step(self):
        bpy = self.bpy
        try:
            if self.steps == 0:
                self.setup()
                self.open_sidebar()
            elif not self.result["tab_found"]:
                self.redraw()
                if self.draws.get("MAREY_PT_ik", 0) > 0:
                    self.result["tab_found"] = True
                elif not self.next_tab():
                    return self.finish()
            elif not self.result["operators"]:
                self.run_operators()
                self.settle = SETTLE_STEPS
            elif self.settle > 0:
                # Blender animates panels to their new places when they grow: let it finish
                self.redraw()
                self.settle -= 1
            else:
                self.redraw()
                self.screenshots()
                return self.finish()
            self.steps += 1
            return STEP_SECONDS
        except Exception:
            import traceback
            self.result["driver_error"] = traceback.format_exc()
            traceback.print_exc()
            return self.finish()

    def run_operators(self):
        bpy = self.bpy
        window, area, region = self.view3d()
        rig = bpy.data.objects[self.result["rig"]]
        bpy.context.view_layer.objects.active = rig
        with bpy.context.temp_override(window=window, area=area, region=region):
            for name in ("bake_ik", "compare_ik", "solve_ik"):
                op = getattr(bpy.ops.marey, name)
                self.result["operators"][name] = sorted(op('INVOKE_DEFAULT'))
        scene = bpy.context.scene
        self.result["results_shown"] = {"bake": "marey_bake_last" in scene,
                                        "compare": "marey_compare_last" in scene}
        bake = json.loads(scene["marey_bake_last"])
        self.result["bake"] = {k: bake.get(k) for k in ("frames", "converged_frames", "failed_frames",
                                                        "max_position_error", "chain_length")}

    def screenshots(self):
        bpy = self.bpy
        window, area, region = self.view3d()
        self.result["window_size"] = [window.width, window.height]
        with bpy.context.temp_override(window=window, area=area):
            bpy.ops.screen.screenshot(filepath=os.path.join(self.out, "window.png"))
        with bpy.context.temp_override(window=window, area=area, region=region):
            bpy.ops.screen.screenshot_area(filepath=os.path.join(self.out, "sidebar_area.png"))
        # The sidebar alone, cropped from the window's screenshot (region coordinates are the
        # window's, from the bottom left; image rows too).
        img = bpy.data.images.load(os.path.join(self.out, "window.png"))
        w, h = img.size
        px = list(img.pixels)
        x0, y0, rw, rh = region.x, region.y, region.width, region.height
        crop = bpy.data.images.new("sidebar", rw, rh)
        rows = []
        for row in range(y0, y0 + rh):
            start = (row * w + x0) * 4
            rows.extend(px[start:start + rw * 4])
        crop.pixels = rows
        crop.filepath_raw = os.path.join(self.out, "sidebar.png")
        crop.file_format = 'PNG'
        crop.save()

    def finish(self):
        print(RESULT_MARK + json.dumps(self.result), flush=True)
        self.bpy.ops.wm.quit_blender()
        return None


def _driver_main(argv):
    import bpy
    out = argv[argv.index("--driver") + 1]
    # Before Blender opens the splash (after the --python scripts): it would take the clicks.
    bpy.context.preferences.view.show_splash = False
    driver = _Driver(out)
    bpy.app.timers.register(driver.step, first_interval=0.5)


if __name__ == "__main__" and "--driver" in sys.argv:
    _driver_main(sys.argv)
