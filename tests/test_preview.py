"""The live preview (engine/render/preview.py): while ink waits for Generate, a faded block of
the recognized type and its label are drawn; it never enters the world, the digest or the
recording. Headless (EGL); skipped with the reason where no GL context can be made."""
from __future__ import annotations

import time

import esper
import numpy as np
import pytest

from buildingsketch.engine.input.synth import SessionScript
from buildingsketch.engine.render import renderer as offscreen
from buildingsketch.engine.render.guides import PREVIEW_TEXT_RGBA, text_rows
from buildingsketch.engine.render.preview import BlockPreview

from conftest import square

_ok, _why = offscreen.egl_available()
needs_gl = pytest.mark.skipif(not _ok, reason=f"no headless GL: {_why}")

SIZE = (320, 200)


def _camera():
    from buildingsketch.engine.input.projection import Camera

    return Camera.looking_at((0.3, 0.5, 0.5), (0.0, 0.12, 0.0), width=SIZE[0], height=SIZE[1])


def _mask(img, rgba, tol=40):
    a = np.asarray(img.convert("RGB")).astype(int)
    return np.abs(a - np.round(np.array(rgba[:3]) * 255)).max(axis=2) < tol


def _session():
    """A closed square drawn (pending, no Generate), then Generate."""
    sc = SessionScript()
    sc.draw(square(0.0, 0.0, 0.2, 0.05, n=40)).idle(6)
    drawn = len(sc.frames)
    sc.press("generate").idle(12)
    return sc.frames, drawn


def _entities(eng) -> int:
    with eng.active():
        return len(esper._entities)


@needs_gl
def test_the_preview_is_drawn_faded_with_its_label_and_never_enters_the_world(make_engine):
    frames, drawn = _session()
    eng = make_engine(generation_worker=False)
    r = offscreen.Renderer(SIZE, samples=0)
    r.camera, r.default_view = _camera(), "camera"
    r.preview = BlockPreview(worker=False)
    eng.renderer = r
    try:
        for f in frames[:drawn]:
            eng.step(f)
        shown = r.preview.shown
        assert shown is not None and shown.label == "toybox" and shown.text == f"toybox {shown.confidence:.2f}"
        assert r.preview.prediction == ("toybox", pytest.approx(0.97))  # the finished stroke's own recognition
        assert eng.blocks() == [] and _entities(eng) == 2  # the session and the stroke: nothing else
        with_preview = np.asarray(r.read_image().convert("RGB")).astype(int)
        # the same frame without the preview: the block's pixels are lighter than an opaque one's
        # and not the background's either (translucent, faded)
        r.preview, keep = None, r.preview
        r.draw(eng)
        plain = np.asarray(r.read_image().convert("RGB")).astype(int)
        r.preview = keep
        lo, hi = shown.mesh.bbox()
        cx, cy = (int(round(v)) for v in r.camera.to_pixel(((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, hi[2])))
        assert np.abs(with_preview[cy, cx] - plain[cy, cx]).max() > 15  # drawn
        changed = np.abs(with_preview - plain).max(axis=2) > 15
        assert changed.mean() > 0.01
        # the label: text-coloured pixels around the anchor, above the block
        ax, ay = r.camera.to_pixel(shown.anchor())
        text = _mask(_img(with_preview), PREVIEW_TEXT_RGBA)
        ys, xs = np.nonzero(text)
        assert len(xs) > 30
        assert abs(np.median(xs) - ax) < 25 and np.median(ys) < ay + 2
        # Generate: the real block lands; the preview is gone
        for f in frames[drawn:]:
            eng.step(f)
        assert len(eng.blocks()) == 1 and r.preview.shown is None and r.preview.prediction is None
    finally:
        eng.renderer = None
        r.release()
    # and the world is what a headless run of the same frames makes
    bare = make_engine(generation_worker=False)
    bare.run(frames)
    eng.finish()
    assert eng.digest() == bare.digest() and eng.digest_exact() == bare.digest_exact()
    assert eng.session.messages == bare.session.messages


def _img(a):
    from PIL import Image

    return Image.fromarray(a.astype(np.uint8))


@needs_gl
def test_the_preview_follows_the_live_prediction_and_never_waits_for_its_worker(make_engine):
    """Mid-stroke the label is the session's live prediction (an open stroke is 'toyboom', which
    no plug-in provides: no preview). A generator that takes as long as it likes never holds up a
    frame: frames go on while its job runs, and the block shows on the first frame after it ends."""
    import threading

    from buildingsketch.engine.plugin_api import BlockType, Registry

    from conftest import ToyRecognizer, toy_generate, toy_template

    gate, started = threading.Event(), threading.Event()

    def slow_generate(ctx):
        started.set()
        gate.wait(30)
        return toy_generate(ctx)

    from buildingsketch.engine.config import Config
    from buildingsketch.engine.world import Engine

    reg = Registry([BlockType("toybox", "mass", toy_template, slow_generate, provider="tests", version="1")])
    eng = Engine(Config(strict=True), registry=reg, recognizer=ToyRecognizer())
    r = offscreen.Renderer((64, 64), samples=0)
    r.preview = BlockPreview(interval=0.0)
    eng.renderer = r
    try:
        sc = SessionScript()
        pts = square(0.0, 0.0, 0.2, 0.05, n=60)
        sc.frame([sc._hand(pts[0], sc.open_gap)])
        for p in pts[:30]:  # half the square: open
            sc.frame([sc._hand(p, sc.pinch_gap)])
        for f in sc.frames:
            eng.step(f)
        assert eng.session.live_prediction.label == "toyboom" and r.preview.shown is None and r.preview.jobs == 0
        # finish the loop and let go: the finished stroke is recognized and its job starts
        more = SessionScript()
        more.t = sc.t
        for p in pts[30:]:
            more.frame([more._hand(p, more.pinch_gap)])
        more.idle(3)
        for f in more.frames:
            eng.step(f)
        assert started.wait(30) and r.preview.jobs >= 1
        idle = SessionScript()
        idle.t = more.t
        idle.idle(20)
        for f in idle.frames[:10]:  # the generator is still running: the frames go on without it
            eng.step(f)
        # (had a frame waited for the worker, it would still be waiting: the gate is shut)
        assert r.preview.shown is None and r.preview._job is not None and not r.preview._job[1].done()
        gate.set()
        for f in idle.frames[10:]:
            if r.preview.shown is not None:
                break
            time.sleep(0.05)  # let the worker finish; the next frame takes its result
            eng.step(f)
        assert r.preview.shown is not None and r.preview.shown.label == "toybox" and eng.blocks() == []
    finally:
        gate.set()
        eng.renderer = None
        r.release()
        eng.close()


def test_label_text_faces_the_viewer_and_sits_above_its_anchor():
    right, up = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    rows = text_rows("cuboid 0.87", (0.0, 0.3, 0.0), right, up, px=0.001)
    assert rows.shape[1] == 7 and len(rows) > 6
    assert np.allclose(rows[:, 2], 0.0)  # in the plane of right and up through the anchor
    assert rows[:, 1].min() >= 0.3 - 1e-6  # above the anchor
    assert abs((rows[:, 0].min() + rows[:, 0].max()) / 2) < 1e-6  # centred on it
    letters = rows[6:]
    assert np.allclose(letters[:, 3:6], PREVIEW_TEXT_RGBA[:3])
    assert text_rows("", (0, 0, 0), right, up, 0.001).shape == (0, 7)
