"""Headless renderer (moderngl over EGL): pictures are non-blank, blocks differ from the
background, rows are top-first, the render system re-uploads only changed blocks.
Skipped with the reason when no EGL context can be created on this machine."""
from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from buildingsketch.engine.render import renderer as offscreen
from buildingsketch.engine.input.synth import SessionScript
from buildingsketch.engine.palette import BACKGROUND_RGB
from buildingsketch.engine.io.sketch import run_entries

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


# -- what the user sees: ink, plane, cursor, handles, panels; batching ---------------------------
def _ink_mask(img, rgba, tol=40):
    a = np.asarray(img.convert("RGB")).astype(int)
    return (np.abs(a - np.round(np.array(rgba[:3]) * 255)).max(axis=2) < tol)


def _camera():
    from buildingsketch.engine.input.projection import Camera

    return Camera.looking_at((0.55, 0.65, 0.9), (0.0, 0.15, 0.0), width=SMALL[0], height=SMALL[1])


def _pending_line(eng, z=0.0, y=0.1):
    script = SessionScript()
    script.draw([(x, y, z) for x in np.linspace(-0.12, 0.12, 30)]).idle(3)
    eng.run(script.frames)
    return script


def test_pending_stroke_is_inked_along_its_projection(make_engine):
    from buildingsketch.engine.render.guides import INK_RGBA

    eng = make_engine(generation_worker=False)
    r = offscreen.Renderer(SMALL, samples=0)
    r.camera, r.default_view = _camera(), "camera"
    eng.renderer = r
    try:
        _pending_line(eng)
        assert len(eng.session.pending_strokes) == 1
        ink = _ink_mask(r.read_image(), INK_RGBA)
        (e, st), = eng.strokes(states=("done",))
        hits = 0
        for p in st.points[2:-2:3]:  # the stroke's own points, projected: ink within 2 px
            x, y = r.camera.to_pixel(p)
            x, y = int(round(x)), int(round(y))
            hits += bool(ink[max(y - 2, 0):y + 3, max(x - 2, 0):x + 3].any())
        assert hits >= 0.9 * len(st.points[2:-2:3])
        # and nowhere far from it: the top third of the picture (sky) has no ink
        assert not ink[: SMALL[1] // 4].any()
    finally:
        eng.renderer = None
        r.release()


def test_rejected_stroke_is_drawn_in_the_rejected_colour():
    """A Generate the built-in plug-ins reject (a flat line: no shed slope) keeps its stroke,
    marked rejected: drawn red, no longer in ink blue."""
    from buildingsketch.engine import world
    from buildingsketch.engine.config import Config
    from buildingsketch.engine.render.guides import INK_RGBA, REJECTED_RGBA

    eng = world.Engine(Config(generation_worker=False))
    r = offscreen.Renderer(SMALL, samples=0)
    r.camera, r.default_view = _camera(), "camera"
    eng.renderer = r
    try:
        script = _pending_line(eng)
        assert _ink_mask(r.read_image(), REJECTED_RGBA).sum() == 0
        assert _ink_mask(r.read_image(), INK_RGBA).sum() > 15
        more = SessionScript()
        more.t = script.t
        more.press("generate").idle(15)
        eng.run(more.frames)
        assert eng.session.rejected and not eng.blocks()
        (e, st), = eng.strokes(states=("done",))
        assert st.rejected
        img = r.read_image()
        assert _ink_mask(img, REJECTED_RGBA).sum() > 15
        assert _ink_mask(img, INK_RGBA).sum() < 5
    finally:
        eng.renderer = None
        r.release()
        eng.close()


def test_plane_cursor_and_move_handles_are_drawn(make_engine):
    from buildingsketch.engine.render.guides import CURSOR_RGBA, MOVE_HANDLE_RGBA, PLANE_EDGE_RGBA, Guides

    eng = make_engine(generation_worker=False)
    run_entries(eng, [{"strokes": [square(0.0, 0.0, 0.15, 0.05)]}])
    r = offscreen.Renderer(SMALL, samples=0)
    r.camera, r.default_view = _camera(), "camera"
    try:
        r.draw(eng)
        plain = r.read_image()
        r.guides = Guides(plane_point=(0.0, 0.3, 0.0), plane_normal=(0.0, 1.0, 0.0), cursor=(0.1, 0.3, 0.1))
        r.draw(eng)
        img = r.read_image()
        assert _ink_mask(img, PLANE_EDGE_RGBA, 30).sum() > 50 and _ink_mask(plain, PLANE_EDGE_RGBA, 30).sum() == 0
        x, y = r.camera.to_pixel((0.1, 0.3, 0.1))
        assert _ink_mask(img, CURSOR_RGBA)[int(y) - 2:int(y) + 3, int(x) - 2:int(x) + 3].any()
        assert _ink_mask(img, MOVE_HANDLE_RGBA, 30).sum() == 0  # handles only in Move mode
        eng.session.mode = "move"
        r.guides = None  # the translucent plane would tint the handles
        r.draw(eng)
        moving = _ink_mask(r.read_image(), MOVE_HANDLE_RGBA, 30).sum()
        assert moving > 3
        # the selected block gets an outline on its top, in the handle colour
        r.guides = Guides(selected=eng.blocks()[0][0])
        r.draw(eng)
        assert _ink_mask(r.read_image(), MOVE_HANDLE_RGBA, 30).sum() > moving + 20
    finally:
        r.release()


def test_draw_calls_for_1000_blocks_are_at_most_the_materials():
    from buildingsketch.engine.mesh import MATERIALS

    r = offscreen.Renderer((64, 64), samples=0)
    try:
        walls = ["brick", "glass", "wood", "concrete", "stucco"]
        for i in range(1000):
            x, z = (i % 32) * 0.03, (i // 32) * 0.03
            r.update_block(i, box_mesh(x, x + 0.02, 0.0, 0.05, z, z + 0.02), True, wall=walls[i % 5])
        r.draw(None)
        assert 1 <= r.block_draw_calls <= len(MATERIALS)
        uploads = r.uploads
        for _ in range(3):  # idle frames upload nothing
            r.draw(None)
        assert r.uploads == uploads == 1000 and r.block_draw_calls <= len(MATERIALS)
        # dropping and re-adding reuses the freed range: the buffer does not grow
        cap = r._pool.capacity
        for i in range(0, 1000, 2):
            r.update_block(i, None, False)
        for i in range(0, 1000, 2):
            x = (i % 32) * 0.03
            r.update_block(i, box_mesh(x, x + 0.02, 0.0, 0.05, 0.0, 0.02), True)
        assert r._pool.capacity == cap and len(r.block_ids) == 1000
    finally:
        r.release()


def test_block_pool_keeps_each_block_in_its_range():
    """Blocks added, dropped and replaced in any order still draw exactly the live ones."""
    r = offscreen.Renderer(SMALL, samples=0)
    try:
        r.update_block(1, box_mesh(-0.2, -0.1, 0.0, 0.1, -0.05, 0.05), True)
        r.update_block(2, box_mesh(0.1, 0.2, 0.0, 0.1, -0.05, 0.05), True)
        r.draw(None)
        both = np.asarray(r.read_image()).astype(int)
        r.update_block(1, None, False)
        r.draw(None)
        one = np.asarray(r.read_image()).astype(int)
        assert np.abs(both - one).max() > 20  # block 1's pixels are gone
        r.update_block(1, box_mesh(-0.2, -0.1, 0.0, 0.1, -0.05, 0.05), True)
        r.draw(None)
        assert np.abs(np.asarray(r.read_image()).astype(int) - both).max() <= 2
    finally:
        r.release()


def test_panels_render_and_a_click_makes_a_press(make_engine):
    pytest.importorskip("imgui_bundle")
    from buildingsketch.engine.apps.panels import Panels

    eng = make_engine(generation_worker=False)
    r = offscreen.Renderer((640, 400), samples=0)
    p = Panels(r.size)
    r.overlay = p.draw
    try:
        r.draw(eng)
        bare = np.asarray(r.read_image()).astype(int)
        for _ in range(2):  # ImGui measures auto-sized windows on their first frame, shows them on the next
            p.frame([], eng.session, engine=eng)
        r.draw(eng)
        img = np.asarray(r.read_image()).astype(int)
        # the Basic panel sits at the top left; the status line along the bottom
        assert np.abs(img[15:80, 15:260] - bare[15:80, 15:260]).max() > 60
        assert np.abs(img[-20:, :200] - bare[-20:, :200]).max() > 20
        x0, y0, x1, y1 = p._rects[0]
        # Generate is the second button of the first row
        gx, gy = x0 + (x1 - x0) * 0.5, y0 + 36
        presses = []
        evs = [[{"type": "move", "x": gx, "y": gy}], [{"type": "down", "x": gx, "y": gy, "button": "left"}],
               [{"type": "up", "x": gx, "y": gy, "button": "left"}], [], []]
        for ev in evs:
            out = p.frame(ev, eng.session, engine=eng)
            assert not [e for e in out.mouse if e["type"] in ("down", "up")]  # the panel's, not a stroke
            presses.append(out.press)
        assert [x for x in presses if x] == ["generate"]
        # a press that starts in the scene stays the scene's
        out = p.frame([{"type": "down", "x": 400, "y": 200, "button": "left"}], eng.session, engine=eng)
        assert out.mouse and out.mouse[0]["type"] == "down" and out.press is None
    finally:
        r.overlay = None
        p.release()
        r.release()


def test_idle_frames_copy_the_kept_scene_layer_and_look_the_same():
    """The camera and the blocks unchanged two frames running: later frames copy the kept
    scene layer (no block drawn) and are pixel-identical; a block change or a camera move draws
    everything again; ink drawn over the copy is still depth-tested against the blocks."""
    from buildingsketch.engine.input.projection import Camera

    for samples in (0, 4):
        r = offscreen.Renderer(SMALL, samples=samples)
        r.camera = Camera.looking_at((0.55, 0.65, 0.9), (0.0, 0.15, 0.0), width=SMALL[0], height=SMALL[1])
        r.default_view = "camera"
        try:
            for i in range(6):
                x = -0.15 + 0.06 * i
                r.update_block(i, box_mesh(x, x + 0.04, 0.0, 0.05 + 0.02 * i, -0.02, 0.02), True)
            pics, cached, calls = [], [], []
            for _ in range(4):
                r.draw(None)
                pics.append(np.asarray(r.read_image()).astype(int))
                cached.append(r.scene_cached)
                calls.append(r.block_draw_calls)
            assert cached == [False, False, True, True] and calls == [1, 1, 0, 0]
            assert all(np.array_equal(p, pics[0]) for p in pics)
            r.update_block(0, None, False)  # a block change: drawn again
            r.draw(None)
            assert not r.scene_cached and r.block_draw_calls == 1
            assert np.abs(np.asarray(r.read_image()).astype(int) - pics[0]).max() > 20
            r.draw(None)
            r.draw(None)
            assert r.scene_cached
            r.camera.view = r.camera.view.copy()  # an equal view (a new array): still kept
            r.draw(None)
            assert r.scene_cached
            from buildingsketch.engine.input.projection import look_at

            r.camera.view = look_at((0.6, 0.6, 0.9), (0.0, 0.15, 0.0))  # the camera moved
            r.draw(None)
            assert not r.scene_cached and r.block_draw_calls == 1
        finally:
            r.release()


def test_present_puts_the_frame_into_another_framebuffer():
    """The desktop app's way to the window: one shader pass averaging the samples, the same
    picture as the resolved read-back (within rounding)."""
    for samples in (0, 4):
        r = offscreen.Renderer(SMALL, samples=samples)
        try:
            r.resolve_each_frame = False
            r.update_block(1, box_mesh(-0.05, 0.05, 0.0, 0.1, -0.05, 0.05), True)
            r.draw(None)
            target = r.ctx.framebuffer(color_attachments=[r.ctx.texture(SMALL, 4)])
            r.present(target)
            shown = np.frombuffer(target.read(components=4, alignment=1), dtype=np.uint8).reshape(SMALL[1], SMALL[0], 4)
            shown = shown[::-1, :, :3].astype(int)
            ref = np.asarray(r.read_image().convert("RGB")).astype(int)  # resolved on demand
            assert np.abs(shown - ref).max() <= 2 and ref.std() > 5
            target.color_attachments[0].release()
            target.release()
        finally:
            r.release()


def test_move_handles_are_rebuilt_only_when_blocks_or_the_grab_change(make_engine, monkeypatch):
    """Move mode at rest draws the handles from their own buffer (and then from the kept scene
    layer); they are built again only when a block changes or a handle is grabbed."""
    import esper

    from buildingsketch.components import Widget
    from buildingsketch.engine.render import guides
    from buildingsketch.engine.render.guides import GRABBED_RGBA, MOVE_HANDLE_RGBA

    eng = make_engine(generation_worker=False)
    run_entries(eng, [{"strokes": [square(-0.1, 0.0, 0.15, 0.04)]}, {"strokes": [square(0.1, 0.0, 0.2, 0.04)]}])
    calls = []
    real = guides.handle_rows
    monkeypatch.setattr(guides, "handle_rows", lambda *a, **k: calls.append(1) or real(*a, **k))
    r = offscreen.Renderer(SMALL, samples=0)
    r.camera, r.default_view = _camera(), "camera"
    try:
        eng.session.mode = "move"
        for _ in range(4):
            r.draw(eng)
        assert len(calls) == 1 and r.scene_cached
        assert _ink_mask(r.read_image(), MOVE_HANDLE_RGBA, 30).sum() > 6
        # a grabbed handle: built again, drawn white
        with eng.active():
            w = next(w for _, w in esper.get_component(Widget) if w.kind == "move")
        w.grabbed = True
        r.draw(eng)
        assert len(calls) == 2 and _ink_mask(r.read_image(), GRABBED_RGBA, 10).sum() > 3
        w.grabbed = False  # back as before the grab: the layer kept then is the picture again
        r.draw(eng)
        assert len(calls) == 2 and r.scene_cached and _ink_mask(r.read_image(), GRABBED_RGBA, 10).sum() == 0
        (e, p), _ = eng.blocks()
        from buildingsketch.components import Transform
        from buildingsketch.engine.placement import placed_mesh

        r.update_block(e, placed_mesh(p, eng.component(e, Transform)), True)  # a block changed
        r.draw(eng)
        assert len(calls) == 3
    finally:
        r.release()
