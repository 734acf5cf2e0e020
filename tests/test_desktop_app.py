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
from buildingsketch.engine import apps, world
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

args = types.SimpleNamespace(record=sys.argv[2], save=sys.argv[3], open=None)
rc = apps.run_desktop(args, max_frames=12 + len(path), script=script)
eng = args.engine
out = [{"type": p.block_type, "size": np.ptp(p.footprint, axis=0).tolist(), "top": p.top_y} for _, p in eng.blocks()]
print(json.dumps({"rc": rc, "blocks": out, "frames": eng.session.frame_index + 1}))
eng.close()
"""


def test_desktop_app_draws_with_the_mouse(display, tmp_path):
    """A subprocess: a GLX window and the tests' EGL contexts must not share a process."""
    import json
    import sys

    rec = tmp_path / "desk.bsrec"
    scene = tmp_path / "desk.bsscene"
    r = subprocess.run([sys.executable, "-c", DRIVER, os.path.dirname(__file__), str(rec), str(scene)],
                       capture_output=True, text=True, timeout=120, env={**os.environ, "DISPLAY": display})
    assert r.returncode == 0, r.stderr[-2000:]
    doc = json.loads(r.stdout.strip().splitlines()[-1])
    assert [b["type"] for b in doc["blocks"]] == ["toybox"]
    assert np.allclose(doc["blocks"][0]["size"], [0.1, 0.1], atol=0.01)
    assert doc["blocks"][0]["top"] == pytest.approx(0.3, abs=0.002)
    # the session was recorded as it ran
    from buildingsketch.engine.recording import read_recording

    assert len(read_recording(rec).frames) == doc["frames"]
    # and saved on close: the scene reopens with the block
    from buildingsketch.engine.scene import load_scene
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
