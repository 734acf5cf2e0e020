"""The desktop app end to end in a real window under Xvfb: scripted mouse strokes and keys
go through glfw callbacks' path (DesktopInput), the engine and the window renderer."""
from __future__ import annotations

import os
import shutil
import subprocess
import time
import types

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
    disp = ":93"
    proc = subprocess.Popen(["Xvfb", disp, "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    os.environ["DISPLAY"] = disp
    try:
        yield disp
    finally:
        del os.environ["DISPLAY"]
        proc.terminate()
        proc.wait()


def test_desktop_app_draws_with_the_mouse(display, toy_registry, monkeypatch):
    from buildingsketch.engine import apps
    from buildingsketch.engine import world
    from buildingsketch.engine.input.projection import Camera
    from conftest import ToyRecognizer

    # the app builds its own Engine: give it the toy block type and fake recognizer
    orig = world.Engine

    def engine_factory(*a, **k):
        return orig(*a, registry=toy_registry, recognizer=ToyRecognizer(), **k)

    monkeypatch.setattr(world, "Engine", engine_factory)
    cam = Camera.looking_at((0.55, 0.65, 0.9), (0.0, 0.15, 0.0), width=apps.WINDOW[0], height=apps.WINDOW[1])
    # a square on the default drawing plane (y = 0.3), as pixels
    corners = [(-0.05, -0.05), (0.05, -0.05), (0.05, 0.05), (-0.05, 0.05), (-0.05, -0.05)]
    path = []
    for a, b in zip(corners, corners[1:]):
        for f in np.linspace(0, 1, 8, endpoint=False):
            x, z = np.array(a) + (np.array(b) - np.array(a)) * f
            path.append(cam.to_pixel((x, 0.3, z)))
    path.append(cam.to_pixel((-0.05, 0.3, -0.05)))

    def script(n):
        if n == 2:
            return [{"type": "move", "x": path[0][0], "y": path[0][1]}, {"type": "down", "x": path[0][0], "y": path[0][1], "button": "left"}], []
        if 3 <= n < 3 + len(path):
            x, y = path[n - 3]
            return [{"type": "move", "x": x, "y": y}], []
        if n == 3 + len(path):
            return [{"type": "up", "x": path[-1][0], "y": path[-1][1], "button": "left"}], []
        if n == 6 + len(path):
            return [], ["return"]
        return [], []

    args = types.SimpleNamespace(record=None)
    assert apps.run_desktop(args, max_frames=12 + len(path), script=script) == 0
    eng = args.engine
    try:
        blocks = eng.blocks()
        assert [p.block_type for _, p in blocks] == ["toybox"]
        fp = blocks[0][1].footprint
        assert np.allclose(np.ptp(fp, axis=0), [0.1, 0.1], atol=0.01)
        assert blocks[0][1].top_y == pytest.approx(0.3, abs=0.002)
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
