"""Record the bundled demo session (assets/sessions/demo.bsrec) by driving the real desktop app.

The app runs in a real window (under Xvfb when there is no display: `Xvfb :97` is started and
stopped here) with its real panels, renderer and mouse projection. A driver feeds the app's event
lists -- the same ones its glfw callbacks fill (`run_desktop(script=...)`) -- with what a person
would do: pick a wall material and a window type in the Appearance panel's combos, drag the floor
height field, set the drawing plane with the keys (`]`/`[` move it by 1 cm, `v` stands a
vertical plane facing the camera where the pointer is), drag each outline and roof profile with
the left button, and press Generate (the panel button for some blocks, Return for others). The
app records its own frames (time stamps at 90 Hz, as the script path gives them) and closes the
recording with its footer digest.

The strokes are the plug-ins' own templates (engine.bench.harness.template_strokes) placed into
a small street, turned into mouse paths through the app's camera; roof profiles are redrawn in
the camera-facing plane the `v` key gives, as a user drawing on the desktop would.

    python scripts/record_demo_desktop.py [--out assets/sessions/demo.bsrec]

Re-run it when recognition or generation changes what the session builds; `buildingsketch demo`
then replays it and checks its digest.
"""
from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from types import SimpleNamespace

import numpy as np

GAP = 0.004  # roofs are drawn a few millimetres above the mass they sit on
STREET = [  # (kind, seed, appearance, where); a roof follows its mass
    ("cuboid", 11, {"wall": "concrete", "window": "rect", "floor_height": 3.0},
     dict(at=(-0.02, 0.0), size=0.13, top=0.36)),
    ("hip", 12, None, dict(at=(-0.02, 0.0), size=0.09, bottom=0.36 + GAP)),
    ("cuboid", 21, {"wall": "brick", "window": "rect", "floor_height": 3.0},
     dict(at=(0.2, 0.04), size=0.11, top=0.07)),
    ("gable", 22, None, dict(at=(0.2, 0.04), size=0.07, bottom=0.07 + GAP)),
    ("cylinder", 31, {"wall": "stucco", "window": "arched", "floor_height": 3.5},
     dict(at=(-0.25, 0.1), size=0.09, top=0.2)),
    ("dome", 32, None, dict(at=(-0.25, 0.1), size=0.09, bottom=0.2 + GAP)),
    ("freeform", 41, {"wall": "glass", "window": "ribbon", "floor_height": 4.0},
     dict(at=(0.05, -0.25), size=0.17, top=0.12)),
]
MASSES = ("cuboid", "cylinder", "freeform")


def _profile_in_plane(stroke: np.ndarray, centre, right) -> np.ndarray:
    """A roof profile drawn in some vertical plane, redrawn in the vertical plane through `centre`
    spanned by `right` (horizontal) and +y: same along-plane offsets, same heights."""
    s = np.asarray(stroke, dtype=np.float64)
    xz = s[:, [0, 2]] - s[:, [0, 2]].mean(axis=0)
    axis = np.linalg.svd(xz, full_matrices=False)[2][0]
    u = xz @ axis
    if u[-1] < u[0]:  # keep drawing left to right
        u = -u
    out = np.repeat(np.asarray(centre, dtype=np.float64)[None, :], len(s), axis=0)
    out += u[:, None] * np.asarray(right, dtype=np.float64)[None, :]
    out[:, 1] = s[:, 1]
    return out


class Driver:
    """The person at the desk: a queue of steps, one event batch per frame."""

    def __init__(self, args):
        self.args = args
        self.steps: list = []
        self.eng = None
        self.height = 0.3  # the desktop input's horizontal plane (its default)
        self.done = False

    # -- building the plan ----------------------------------------------------------------------
    def plan(self):
        from buildingsketch.engine.bench.harness import template_strokes

        self.wait(20)
        generate_by_click = True
        for kind, seed, appearance, where in STREET:
            if appearance is not None:
                self.steps.append(("appearance", appearance))
            strokes = template_strokes(kind, seed, outline_only=kind in MASSES, **where)
            if kind in MASSES:
                self.steps.append(("plane_height", float(where["top"])))
                self.steps.append(("key", "h"))
                self.steps.append(("stroke_h", strokes[0], float(where["top"])))
            else:
                centre = (where["at"][0], where["bottom"] - GAP, where["at"][1])
                self.steps.append(("vertical_at", centre, strokes[0]))
            self.wait(6)
            # Generate: alternately the panel's button and the Return key
            self.steps.append(("click", "Generate") if generate_by_click else ("key", "return"))
            generate_by_click = not generate_by_click
            self.wait(24)
        self.wait(30)
        self.steps.append(("end",))

    def wait(self, n):
        self.steps.extend([("wait",)] * n)

    # -- per frame ------------------------------------------------------------------------------
    def __call__(self, n):
        while self.steps:
            step = self.steps[0]
            kind = step[0]
            if kind == "wait":
                self.steps.pop(0)
                return [], []
            if kind == "end":
                self.done = True
                return [], []
            self.steps.pop(0)
            out = getattr(self, "_" + kind)(*step[1:])
            if out is not None:
                return out
        return [], []

    def _camera(self):
        return self.args.view.camera

    def _key(self, name):
        return [], [name]

    def _click(self, item):
        x, y = self.args.panels.click_at(item)
        self.steps[0:0] = [("raw", [{"type": "down", "x": x, "y": y, "button": "left"}]),
                           ("raw", [{"type": "up", "x": x, "y": y, "button": "left"}]), ("wait",)]
        return [{"type": "move", "x": x, "y": y}], []

    def _raw(self, events):
        return events, []

    def _appearance(self, want):
        s = self.eng.session.appearance if self.eng is not None else None
        plan = []
        for key in ("wall", "window"):
            if s is None or getattr(s, key) != want[key]:
                plan += [("click", key), ("wait",), ("wait",), ("click", f"{key}:{want[key]}"), ("wait",), ("wait",)]
        plan.append(("floor", float(want["floor_height"]), 0))
        self.steps[0:0] = plan
        return None

    def _floor(self, value, tries, x=None):
        """Press on the floor-height field and drag it a pixel at a time (it changes with the
        pointer's movement, not where it is pressed), watching the session, until it reads
        `value`; then let go."""
        x0, y0, x1, y1 = self.args.panels.items["floor_height"]
        y = (y0 + y1) / 2
        cur = float(self.eng.session.appearance.floor_height)
        if x is None:
            if abs(cur - value) < 1e-6:
                return None
            x = (x0 + x1) / 2
            self.steps[0:0] = [("raw", [{"type": "down", "x": x, "y": y, "button": "left"}])] + [("wait",)] * 4 + [
                ("floor", value, tries + 1, x)]
            return [{"type": "move", "x": x, "y": y}], []
        if abs(cur - value) < 1e-6 or tries > 200:
            self.steps[0:0] = [("wait",)] * 3
            return [{"type": "up", "x": x, "y": y, "button": "left"}], []
        x += 1.0 if cur < value else -1.0
        self.steps[0:0] = [("wait",)] * 4 + [("floor", value, tries + 1, x)]  # the change lands, then look
        return [{"type": "move", "x": x, "y": y}], []

    def _plane_height(self, top):
        k = int(round((top - self.height) / 0.01))
        self.height += 0.01 * k
        keys = ["]" if k > 0 else "["] * abs(k)
        self.steps[0:0] = [("key", name) for name in keys]
        return None

    def _stroke_h(self, stroke, y):
        pts = np.asarray(stroke, dtype=np.float64).copy()
        pts[:, 1] = y  # onto the horizontal drawing plane at the mass top
        self._drag([self._camera().to_pixel(p) for p in pts])
        return None

    def _vertical_at(self, centre, stroke):
        """Hover at the mass top's centre on the horizontal plane there, press `v` (a vertical
        plane through that point, facing the camera), then draw the profile in it."""
        cam = self._camera()
        f = np.asarray(cam.forward(), dtype=np.float64)
        f[1] = 0.0
        f /= np.linalg.norm(f)
        right = np.cross(f, [0.0, 1.0, 0.0])
        right /= np.linalg.norm(right)
        prof = _profile_in_plane(stroke, centre, right)
        self.steps[0:0] = [("plane_height", float(centre[1])), ("key", "h"), ("hover", centre), ("wait",),
                           ("key", "v"), ("wait",), ("drag_world", prof)]
        return None

    def _hover(self, p):
        x, y = self._camera().to_pixel(p)
        return [{"type": "move", "x": x, "y": y}], []

    def _drag_world(self, pts):
        self._drag([self._camera().to_pixel(p) for p in pts])
        return None

    def _drag(self, pix):
        x, y = pix[0]
        steps = [("raw", [{"type": "move", "x": x, "y": y}]),
                 ("raw", [{"type": "down", "x": x, "y": y, "button": "left"}])]
        steps += [("raw", [{"type": "move", "x": float(px), "y": float(py)}]) for px, py in pix[1:]]
        x, y = pix[-1]
        steps += [("raw", [{"type": "up", "x": x, "y": y, "button": "left"}]), ("wait",), ("wait",)]
        self.steps[0:0] = steps


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="assets/sessions/demo.bsrec")
    ap.add_argument("--screenshot", default=None, help="also save the window at the end (PNG)")
    ap.add_argument("--shots-at", default="", help="frames (comma-separated) at which to save the window "
                    "as shot_FRAME.png beside --screenshot (mid-session pictures for the docs)")
    a = ap.parse_args(argv)
    xvfb = None
    if not os.environ.get("DISPLAY"):
        if not shutil.which("Xvfb"):
            print("no DISPLAY and no Xvfb (apt-get install xvfb)", file=sys.stderr)
            return 2
        xvfb = subprocess.Popen(["Xvfb", ":97", "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.environ["DISPLAY"] = ":97"
        time.sleep(1.0)
    try:
        from buildingsketch.engine.apps import desktop
        from buildingsketch.engine.io.atomic import write_atomic

        with tempfile.TemporaryDirectory() as tmp:
            rec = os.path.join(tmp, "demo.bsrec")
            args = SimpleNamespace(open=None, record=rec, save=None)
            drv = Driver(args)
            drv.plan()
            state = {"frames": 0, "closed": False, "shot": None}

            shots_at = {int(v) for v in a.shots_at.split(",") if v.strip()}

            def on_frame(n, eng, renderer):
                drv.eng = eng
                if n in shots_at and a.screenshot:
                    path = os.path.join(os.path.dirname(os.path.abspath(a.screenshot)), f"shot_{n}.png")
                    renderer.read_image().convert("RGB").save(path)
                if drv.done and a.screenshot and state["shot"] is None:
                    state["shot"] = renderer.read_image()

            def drive(n):
                # when the plan is done the app is closed as a person would: SIGTERM, which it
                # handles by leaving its loop and closing the recording (footer digest) like Ctrl+C
                state["frames"] = n
                ev = drv(n)
                if drv.done and not state["closed"]:
                    state["closed"] = True
                    os.kill(os.getpid(), signal.SIGTERM)
                return ev

            desktop.run_desktop(args, script=drive, on_frame=on_frame)
            eng = args.engine
            types = [p.block_type for _, p in eng.blocks()]
            rejected = [r.reason for r in eng.session.rejected]
            eng.close()
            print(f"recorded {state['frames']} frames, {len(types)} blocks: {', '.join(types)}")
            if rejected:
                print("rejected:", rejected)
            if state["shot"] is not None:
                state["shot"].convert("RGB").save(a.screenshot)
            if len(types) != len(STREET) or rejected:
                print(f"not written: the street has {len(STREET)} blocks", file=sys.stderr)
                return 1
            with open(rec, "rb") as f:
                write_atomic(a.out, f.read())
        print(f"wrote {a.out}")
        return 0
    finally:
        if xvfb is not None:
            xvfb.terminate()
            xvfb.wait()


if __name__ == "__main__":
    raise SystemExit(main())
