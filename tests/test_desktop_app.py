"""The desktop app end to end in a real window under Xvfb: scripted mouse strokes and keys
go through glfw callbacks' path (DesktopInput), the engine and the window renderer."""
from __future__ import annotations

import os
import shutil
import subprocess
import time

import numpy as np
import pytest

pytest.importorskip("glfw")


@pytest.fixture(scope="module")
def display():
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    if not shutil.which("Xvfb"):
        pytest.skip("no DISPLAY and no Xvfb (apt-get install xvfb)")
    disp = f":{90 + os.getpid() % 500}"
    proc = subprocess.Popen(["Xvfb", disp, "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    try:
        yield disp
    finally:
        proc.terminate()
        proc.wait()


DRIVER = r"""
import json, sys, types
import numpy as np
sys.path.insert(0, sys.argv[1])
from conftest import ToyRecognizer, toy_generate, toy_template
from buildingsketch.engine import world
from buildingsketch.engine.apps import desktop as apps
from buildingsketch.engine.input.projection import Camera
from buildingsketch.engine.plugin_api import BlockType, Registry

reg = Registry([BlockType("toybox", "mass", toy_template, toy_generate, provider="tests", version="1")])
orig = world.Engine
world.Engine = lambda *a, **k: orig(*a, registry=reg, recognizer=ToyRecognizer(), **k)
cam = Camera.looking_at((0.55, 0.65, 0.9), (0.0, 0.15, 0.0), width=apps.WINDOW[0], height=apps.WINDOW[1])
corners = [(-0.05, -0.05), (0.05, -0.05), (0.05, 0.05), (-0.05, 0.05), (-0.05, -0.05)]
path = []
for a, b in zip(corners, corners[1:]):
    for f in np.linspace(0, 1, 8, endpoint=False):
        x, z = np.array(a) + (np.array(b) - np.array(a)) * f
        path.append(cam.to_pixel((x, 0.3, z)))
path.append(cam.to_pixel((-0.05, 0.3, -0.05)))

def script(n):
    if n == 2:
        x, y = path[0]
        return [{"type": "move", "x": x, "y": y}, {"type": "down", "x": x, "y": y, "button": "left"}], []
    if 3 <= n < 3 + len(path):
        x, y = path[n - 3]
        return [{"type": "move", "x": x, "y": y}], []
    if n == 3 + len(path):
        return [{"type": "up", "x": path[-1][0], "y": path[-1][1], "button": "left"}], []
    if n == 6 + len(path):
        return [], ["return"]
    return [], []

PANEL = len(sys.argv) > 4 and sys.argv[4] == "panel"
GEN = (143, 46)  # the Basic panel's Generate button (window pixels)

def script_panel(n):
    if n == 6 + len(path):  # Generate clicked on the panel instead of the Return key
        return [{"type": "move", "x": GEN[0], "y": GEN[1]}, {"type": "down", "x": GEN[0], "y": GEN[1], "button": "left"}], []
    if n == 7 + len(path):
        return [{"type": "up", "x": GEN[0], "y": GEN[1], "button": "left"}], []
    return script(n) if n < 6 + len(path) else ([], [])

APPLY = len(sys.argv) > 4 and sys.argv[4] == "apply"
A0 = 20 + len(path)  # the block exists by then

def click(name):
    x, y = args.panels.click_at(name)
    return [{"type": "move", "x": x, "y": y}, {"type": "down", "x": x, "y": y, "button": "left"}]

def up(name):
    x, y = args.panels.click_at(name)
    return [{"type": "up", "x": x, "y": y, "button": "left"}]

def script_apply(n):  # Return makes the block; then wall material -> glass, Apply, on the panel
    steps = {A0: click("wall"), A0 + 1: up("wall"), A0 + 4: click("wall:glass") if n == A0 + 4 else [],
             A0 + 5: up("wall:glass") if n == A0 + 5 else [], A0 + 8: click("Apply") if n == A0 + 8 else [],
             A0 + 9: up("Apply") if n == A0 + 9 else []} if n >= A0 else {}
    if n in steps:
        return steps[n], []
    return script(n) if n < A0 else ([], [])

ORBIT = len(sys.argv) > 4 and sys.argv[4] == "orbit"
O0 = 12  # orbit: right-drag on frames 2-9, a scroll notch on 10; the stroke starts here
live = []  # orbit: the stroke's pixels through the app's own (orbited) camera

def script_orbit(n):
    if n == 2:
        return [{"type": "move", "x": 640, "y": 400}, {"type": "down", "x": 640, "y": 400, "button": "right"}], []
    if 3 <= n <= 8:
        return [{"type": "move", "x": 640 - 40 * (n - 2), "y": 400 - 12 * (n - 2)}], []
    if n == 9:
        return [{"type": "up", "x": 400, "y": 328, "button": "right"}], []
    if n == 10:
        return [{"type": "scroll", "x": 640, "y": 400, "dy": 1.0}], []
    if n < O0:
        return [], []
    if not live:
        cam = args.view.camera
        live.extend(cam.to_pixel(p) for p in world_path)
    k = n - O0
    if k == 0:
        x, y = live[0]
        return [{"type": "move", "x": x, "y": y}, {"type": "down", "x": x, "y": y, "button": "left"}], []
    if 1 <= k <= len(live):
        x, y = live[k - 1]
        return [{"type": "move", "x": x, "y": y}], []
    if k == len(live) + 1:
        return [{"type": "up", "x": live[-1][0], "y": live[-1][1], "button": "left"}], []
    if k == len(live) + 4:
        return [], ["return"]
    return [], []

ZOOM = len(sys.argv) > 4 and sys.argv[4] == "zoom"
ZP = cam.to_pixel((0.02, 0.3, 0.02))  # the pointer rests here; 8 scroll notches zoom out about it

def script_zoom(n):
    ev = [{"type": "move", "x": ZP[0] + 0.01 * (n % 2), "y": ZP[1]}]
    if n == 6:
        ev.insert(0, {"type": "scroll", "x": ZP[0], "y": ZP[1], "dy": -8.0})
    return ev, []

world_path = []
for a, b in zip(corners, corners[1:]):
    for f in np.linspace(0, 1, 8, endpoint=False):
        x, z = np.array(a) + (np.array(b) - np.array(a)) * f
        world_path.append((x + 0.1, 0.3, z - 0.05))
world_path.append((-0.05 + 0.1, 0.3, -0.05 - 0.05))

shots = {}
eyes = {}
previews = []  # (frame, blocks in the world, the preview's text) while a preview is on show
def on_frame(n, eng, renderer):
    pv = renderer.preview.shown
    if pv is not None:
        previews.append((n, len(eng.blocks()), pv.text))
        if len(previews) == 2:  # (on the first, the pen's label from before it is still drawn)
            shots["preview"] = np.asarray(renderer.read_image())
    if ZOOM and n in (4, 9):  # the cursor at the start view, then zoomed out
        shots["near" if n == 4 else "far"] = np.asarray(renderer.read_image())
        eyes["near" if n == 4 else "far"] = renderer.camera.eye.tolist()
    if ORBIT:
        if n in (1, 11):  # before and after the orbit
            shots["before" if n == 1 else "after"] = np.asarray(renderer.read_image())
            eyes["before" if n == 1 else "after"] = renderer.camera.eye.tolist()
    elif n == 3 + len(path) - 2:  # mid-stroke: the picture the user sees
        shots["mid"] = np.asarray(renderer.read_image())

args = types.SimpleNamespace(record=sys.argv[2], save=sys.argv[3], open=None)
rc = apps.run_desktop(args, max_frames=(A0 + 16) if APPLY else (O0 + len(world_path) + 14) if ORBIT else 12 if ZOOM else 16 + len(path),
                      script=script_panel if PANEL else script_apply if APPLY else script_orbit if ORBIT
                      else script_zoom if ZOOM else script,
                      on_frame=on_frame)
from PIL import Image
for name, img in shots.items():
    Image.fromarray(img).save(sys.argv[2] + f".{name}.png")
eng = args.engine
out = [{"type": p.block_type, "size": np.ptp(p.footprint, axis=0).tolist(), "top": p.top_y, "id": int(e),
        "wall": p.appearance.wall, "lo": p.footprint.min(axis=0).tolist(), "hi": p.footprint.max(axis=0).tolist()}
       for e, p in eng.blocks()]
print(json.dumps({"rc": rc, "blocks": out, "frames": eng.session.frame_index + 1, "eyes": eyes,
                  "digest": eng.digest(), "previews": previews}))
eng.close()
"""


def _drive(display, rec, scene, *mode) -> dict:
    """Run DRIVER in a subprocess (a GLX window and the tests' EGL contexts must not share a
    process): the app records to `rec` and saves to `scene`; returns its last-line JSON report."""
    import json
    import sys

    r = subprocess.run([sys.executable, "-c", DRIVER, os.path.dirname(__file__), str(rec), str(scene), *mode],
                       capture_output=True, text=True, timeout=120, env={**os.environ, "DISPLAY": display})
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_desktop_app_draws_with_the_mouse(display, tmp_path):
    """A subprocess: a GLX window and the tests' EGL contexts must not share a process."""
    rec = tmp_path / "desk.bsrec"
    scene = tmp_path / "desk.bsscene"
    doc = _drive(display, rec, scene)
    assert [b["type"] for b in doc["blocks"]] == ["toybox"]
    assert np.allclose(doc["blocks"][0]["size"], [0.1, 0.1], atol=0.01)
    assert doc["blocks"][0]["top"] == pytest.approx(0.3, abs=0.002)
    # the session was recorded as it ran
    from buildingsketch.engine.io.recording import read_recording

    assert len(read_recording(rec).frames) == doc["frames"]
    # between the stroke and Return, the faded preview and its label were on show, and no block
    # was in the world then
    assert doc["previews"] and all(blocks == 0 and text == "toybox 0.97" for _, blocks, text in doc["previews"])
    from PIL import Image
    from buildingsketch.engine.render.guides import PREVIEW_TEXT_RGBA

    shot = np.asarray(Image.open(f"{rec}.preview.png").convert("RGB")).astype(int)
    text = np.abs(shot - np.round(np.array(PREVIEW_TEXT_RGBA[:3]) * 255)).max(axis=2) < 40
    assert text[:760].sum() > 40, "no preview label in the scene"
    # and saved on close: the scene reopens with the block
    from buildingsketch.engine.io.scene import load_scene
    from conftest import toy_generate, toy_template
    from buildingsketch.engine.plugin_api import BlockType, Registry

    reg = Registry([BlockType("toybox", "mass", toy_template, toy_generate, provider="tests", version="1")])
    eng = load_scene(scene, registry=reg)
    try:
        assert [p.block_type for _, p in eng.blocks()] == ["toybox"]
    finally:
        eng.close()


def test_desktop_without_display_says_so(monkeypatch):
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "DISPLAY" and k != "WAYLAND_DISPLAY"}
    r = subprocess.run([sys.executable, "-m", "buildingsketch", "desktop"], capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 2
    assert "no display" in r.stderr and "Traceback" not in r.stderr


def test_vr_without_runtime_is_one_line():
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "buildingsketch", "vr"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    lines = [l for l in r.stderr.splitlines() if l.startswith("buildingsketch: error:")]
    assert len(lines) == 1 and "VR unavailable" in lines[0] and "Traceback" not in r.stderr


def test_panel_click_is_a_recorded_press(display, tmp_path):
    """Generate clicked on the Basic panel: the press is in the recorded frames (no key), the
    block is made, and mid-stroke the window shows ink and the panel."""
    pytest.importorskip("imgui_bundle")
    from PIL import Image

    from buildingsketch.engine.io.recording import read_recording
    from buildingsketch.engine.render.guides import ACTIVE_RGBA

    rec = tmp_path / "panel.bsrec"
    doc = _drive(display, rec, tmp_path / "p.bsscene", "panel")
    assert [b["type"] for b in doc["blocks"]] == ["toybox"]
    frames = read_recording(rec).frames
    assert [f.press for f in frames if f.press] == ["generate"]
    assert not [k for f in frames for k in f.keys]  # no key was pressed: the click made it
    # the panel's own mouse events are not a stroke: one stroke (the rectangle) only
    mid = np.asarray(Image.open(str(rec) + ".mid.png").convert("RGB")).astype(int)
    ink = np.abs(mid - np.round(np.array(ACTIVE_RGBA[:3]) * 255)).max(axis=2) < 40
    assert ink.sum() > 200, "no ink mid-stroke"
    panel = mid[12:85, 12:270]
    assert (np.abs(panel - mid[300, 1200]).max(axis=2) > 40).mean() > 0.05, "no panel"


def test_apply_on_the_appearance_panel_restyles_and_is_recorded(display, tmp_path):
    """Wall material -> glass in the combo, then Apply, all clicks: the frames carry the
    appearance change and an 'apply' press with the block as target; the block is restyled."""
    pytest.importorskip("imgui_bundle")
    from buildingsketch.engine.io.recording import read_recording

    rec = tmp_path / "apply.bsrec"
    doc = _drive(display, rec, tmp_path / "a.bsscene", "apply")
    (block,) = doc["blocks"]
    assert block["wall"] == "glass"
    frames = read_recording(rec).frames
    assert [f.appearance for f in frames if f.appearance] == [{"wall": "glass"}]
    applied = [f for f in frames if f.press == "apply"]
    assert len(applied) == 1 and applied[0].target == block["id"]


def test_orbit_and_zoom_change_the_view_and_a_stroke_after_them_lands_on_the_plane(display, tmp_path):
    """Right-drag orbits and a scroll notch zooms in the real app loop; the stroke drawn after
    them (pixels through the app's own orbited camera) makes the block where it was aimed, on the
    plane; and the recording, which holds no camera, replays to the same digest."""
    from PIL import Image

    from buildingsketch.engine.io.recording import read_recording
    from buildingsketch.engine.io.sketch import replay
    from buildingsketch.engine.plugin_api import BlockType, Registry
    from conftest import ToyRecognizer, toy_generate, toy_template

    rec = tmp_path / "orbit.bsrec"
    doc = _drive(display, rec, tmp_path / "o.bsscene", "orbit")
    before, after = (np.asarray(Image.open(f"{rec}.{k}.png").convert("RGB")).astype(int) for k in ("before", "after"))
    assert (np.abs(before - after).max(axis=2) > 30).mean() > 0.05, "the orbit did not change the picture"
    eb, ea = np.array(doc["eyes"]["before"]), np.array(doc["eyes"]["after"])
    assert np.linalg.norm(ea - eb) > 0.2
    t = np.array([0.0, 0.15, 0.0])
    assert np.linalg.norm(ea - t) < np.linalg.norm(eb - t) - 0.05  # zoomed in (the scroll notch)
    (block,) = doc["blocks"]
    assert block["type"] == "toybox" and block["top"] == pytest.approx(0.3, abs=0.002)
    assert np.allclose(block["lo"], [0.05, -0.10], atol=0.006) and np.allclose(block["hi"], [0.15, 0.0], atol=0.006)
    frames = read_recording(rec).frames
    assert any(m.get("button") == "right" for f in frames for m in f.mouse)  # the raw events are kept
    reg = Registry([BlockType("toybox", "mass", toy_template, toy_generate, provider="tests", version="1")])
    res = replay(rec, registry=reg, recognizer=ToyRecognizer())
    try:
        assert res.recorded_digest == doc["digest"] == res.engine.digest()
    finally:
        res.engine.close()


def test_sigterm_saves_and_closes_the_recording(display, tmp_path):
    import signal
    import sys

    from buildingsketch.engine.io.recording import read_recording

    rec, scene = tmp_path / "t.bsrec", tmp_path / "t.bsscene"
    p = subprocess.Popen([sys.executable, "-m", "buildingsketch", "desktop", "--record", str(rec), "--save", str(scene)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env={**os.environ, "DISPLAY": display})
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not (rec.exists() and rec.stat().st_size > 0):
            time.sleep(0.2)
        time.sleep(1.0)  # some frames
        p.send_signal(signal.SIGTERM)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 0, err[-2000:]
    assert "SIGTERM" in out
    r = read_recording(rec)
    assert r.footer is not None and r.footer["frames"] == len(r.frames) > 0 and not r.warnings
    assert scene.exists()


def test_bad_scene_fails_before_any_window(tmp_path):
    """--open is read first: with no display at all, the error is about the scene (one line)."""
    import sys

    bad = tmp_path / "bad.bsscene"
    bad.write_bytes(b"not a scene")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = subprocess.run([sys.executable, "-m", "buildingsketch", "desktop", "--open", str(bad)],
                       capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 2
    lines = [l for l in r.stderr.splitlines() if l.strip()]
    assert len(lines) == 1 and "no display" not in lines[0] and "Traceback" not in r.stderr, r.stderr


def test_the_cursor_is_as_big_on_screen_zoomed_out_as_at_the_start_view(display, tmp_path):
    """The pointer rests on the drawing plane; 8 scroll notches zoom out about it (the view is
    ~3.7x as far away). The cursor marker is the same height in the window both times (a fixed
    world size shrank it from ~13 px to ~4)."""
    from PIL import Image

    from buildingsketch.engine.render.guides import CURSOR_PX, CURSOR_RGBA

    rec = tmp_path / "zoom.bsrec"
    doc = _drive(display, rec, tmp_path / "z.bsscene", "zoom")
    t = np.array([0.02, 0.3, 0.02])
    near, far = (np.linalg.norm(np.array(doc["eyes"][k]) - t) for k in ("near", "far"))
    assert far > 3.0 * near
    heights = []
    for k in ("near", "far"):
        shot = np.asarray(Image.open(f"{rec}.{k}.png").convert("RGB")).astype(int)
        ys = np.nonzero(np.abs(shot - np.round(np.array(CURSOR_RGBA[:3]) * 255)).max(axis=2) < 40)[0]
        heights.append(int(ys.max() - ys.min() + 1) if len(ys) else 0)
    assert min(heights) >= CURSOR_PX[0] - 5 and abs(heights[0] - heights[1]) <= 2, heights
