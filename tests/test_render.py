"""Headless renderer (moderngl over EGL): pictures are non-blank, blocks differ from the
background, rows are top-first, the render system re-uploads only changed blocks.
Skipped with the reason when no EGL context can be created on this machine."""
from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from buildingsketch.engine import offscreen
from buildingsketch.engine.input.synth import SessionScript
from buildingsketch.engine.palette import BACKGROUND_RGB
from buildingsketch.engine.runner import run_entries

from conftest import box_mesh, square

_ok, _why = offscreen.egl_available()
pytestmark = pytest.mark.skipif(not _ok, reason=f"no headless GL: {_why}")

SMALL = (320, 200)


def _bg() -> np.ndarray:
    return np.round(np.array(BACKGROUND_RGB) * 255).astype(int)


def test_render_pngs_of_a_scene(make_engine, tmp_path):
    eng = make_engine(generation_worker=False)
    run_entries(eng, [{"strokes": [square(0.0, 0.0, 0.3, 0.06)], "appearance": {"wall": "brick"}},
                      {"strokes": [square(0.2, 0.0, 0.15, 0.05)], "appearance": {"wall": "glass"}}])
    assert len(eng.blocks()) == 2
    names = offscreen.render_pngs(eng, tmp_path)
    assert names == ["render.png", "render_top.png"]
    for n in names:
        img = Image.open(tmp_path / n)
        assert img.size == (1280, 800)
        a = np.asarray(img.convert("RGBA")).astype(int)
        assert (a[..., 3] == 255).all()
        rgb = a[..., :3]
        assert rgb.std() > 5, f"{n} looks blank"
        # block pixels: neither background nor ground-grey -> brick red must be present
        reddish = (rgb[..., 0] > rgb[..., 2] + 40)
        assert reddish.mean() > 0.005, f"{n}: no brick-coloured pixels"
        bluish = (rgb[..., 2] > rgb[..., 0] + 25)
        assert bluish.mean() > 0.002, f"{n}: no glass-wall pixels"
    # 3/4 view: sky (background) at the top, ground/blocks at the bottom (rows flipped correctly)
    a = np.asarray(Image.open(tmp_path / "render.png").convert("RGB")).astype(int)
    assert np.abs(a[2, a.shape[1] // 2] - _bg()).max() <= 2
    assert np.abs(a[-3, a.shape[1] // 2] - _bg()).max() > 10


def test_empty_scene_still_renders(make_engine, tmp_path):
    eng = make_engine()
    assert offscreen.render_pngs(eng, tmp_path, size=SMALL, top=False) == ["render.png"]
    a = np.asarray(Image.open(tmp_path / "render.png").convert("RGB"))
    assert a.shape == (SMALL[1], SMALL[0], 3) and a.std() > 1  # ground grid against the sky


def test_block_pixels_differ_from_background():
    r = offscreen.Renderer(SMALL, samples=0)
    try:
        r.draw(None)
        before = np.asarray(r.read_image()).astype(int)
        r.update_block(7, box_mesh(-0.05, 0.05, 0.0, 0.2, -0.05, 0.05), True)
        r.draw(None)
        after = np.asarray(r.read_image()).astype(int)
        changed = np.abs(after - before).max(axis=2) > 20
        assert changed.mean() > 0.02
        # centre of the frame is the block (framed by the camera)
        h, w = changed.shape
        assert changed[h // 3: 2 * h // 3, w // 3: 2 * w // 3].mean() > 0.5
        r.update_block(7, None, False)
        assert r.block_ids == []
    finally:
        r.release()


def test_render_system_uploads_on_change_only(make_engine):
    eng = make_engine(generation_worker=False)
    r = offscreen.Renderer(SMALL, samples=0)
    eng.renderer = r
    try:
        script = SessionScript()
        script.generate([square(0.0, 0.0, 0.3, 0.05)])
        script.generate([square(0.2, 0.1, 0.2, 0.04)])
        script.idle(10)
        eng.run(script.frames)
        assert len(eng.blocks()) == 2
        assert r.uploads == 2 and sorted(r.block_ids) == sorted(e for e, _ in eng.blocks())
        assert r.frames >= len(script.frames)  # one draw per frame (plus any the engine adds)
        img = np.asarray(r.read_image())
        assert img.std() > 5
        undo = SessionScript()
        undo.t = script.t
        undo.press("undo").idle(2)
        eng.run(undo.frames)
        assert len(eng.blocks()) == 1 and r.block_ids == [eng.blocks()[0][0]]
        assert r.uploads == 2
    finally:
        eng.renderer = None
        r.release()


def test_context_is_created_once():
    assert offscreen.get_context() is offscreen.get_context()


def test_missing_egl_is_a_clear_runtime_error(monkeypatch):
    monkeypatch.setattr(offscreen, "_ctx", None)
    monkeypatch.setattr(offscreen, "_ctx_error", None)
    import moderngl

    def fail(**kw):
        raise Exception("eglGetDisplay failed")

    monkeypatch.setattr(moderngl, "create_standalone_context", fail)
    with pytest.raises(RuntimeError, match="EGL"):
        offscreen.render_pngs(None, "/nonexistent")
    with pytest.raises(RuntimeError, match="EGL"):  # cached: no retry storm
        offscreen.Renderer(SMALL)


def test_cli_outputs_include_renders(make_engine, tmp_path):
    import json

    from buildingsketch.engine.cli import write_outputs

    eng = make_engine(generation_worker=False)
    run_entries(eng, [{"strokes": [square(0.0, 0.0, 0.3, 0.06)]}])
    missing = write_outputs(eng, str(tmp_path), render=True)
    assert not [m for m in missing if "render" in m], missing
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["renders"] == ["render.png", "render_top.png"]
    assert (tmp_path / "render.png").stat().st_size > 1000
