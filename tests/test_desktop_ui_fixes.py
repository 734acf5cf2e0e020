"""Issue 11's desktop defects: the cursor keeps its size on screen at any zoom (VR keeps a world
size), Move mode's handles are re-placed only for the blocks that moved, and the floor height
control changes only when dragged or stepped, never by a click meant to grab it."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from buildingsketch.engine.input.projection import Camera, look_at
from buildingsketch.engine.io.sketch import run_entries
from buildingsketch.engine.render import guides as G

from conftest import square

TARGET = np.array([0.05, 0.3, 0.05])


def _camera_at(distance: float, size=(1280, 800)) -> Camera:
    d = np.array([0.55, 0.5, 0.9])
    eye = TARGET + d / np.linalg.norm(d) * distance
    return Camera.looking_at(eye, TARGET, width=size[0], height=size[1])


def _cursor_height_px(cam: Camera, pen_down: bool = False) -> float:
    g = G.Guides(cursor=tuple(TARGET), pen_down=pen_down, camera=cam)
    _, solid = G.guide_rows(g)
    ys = [cam.to_pixel(p)[1] for p in solid[:, :3]]
    return max(ys) - min(ys)


def test_the_desktop_cursor_is_the_same_size_on_screen_from_near_and_far():
    # (a little under CURSOR_PX: the view looks down on the marker's vertical axis)
    heights = [_cursor_height_px(_camera_at(d)) for d in (0.1, 0.3, 1.0, 3.0, 10.0, 30.0)]
    assert np.ptp(heights) < 0.01 * heights[0] and 0.85 * G.CURSOR_PX[0] < heights[0] <= G.CURSOR_PX[0], heights
    down = [_cursor_height_px(_camera_at(d), pen_down=True) for d in (0.3, 10.0)]
    assert np.ptp(down) < 0.01 * down[0] and 0.85 * G.CURSOR_PX[1] < down[0] <= G.CURSOR_PX[1], down
    # an orthographic view too (pixels per metre do not change with distance there)
    cam = _camera_at(2.0)
    from buildingsketch.engine.input.projection import orthographic

    cam.proj = orthographic(0.5, 1280 / 800)
    assert _cursor_height_px(cam) == pytest.approx(heights[0], rel=0.01)


def test_without_a_camera_the_cursor_keeps_its_world_size_as_in_vr():
    _, solid = G.guide_rows(G.Guides(cursor=tuple(TARGET)))
    assert np.ptp(solid[:, 1]) == pytest.approx(2 * G.CURSOR_SIZE[0], rel=1e-5)
    _, solid = G.guide_rows(G.Guides(cursor=tuple(TARGET), pen_down=True))
    assert np.ptp(solid[:, 1]) == pytest.approx(2 * G.CURSOR_SIZE[1], rel=1e-5)
    # a cursor behind the eye falls back to the world size instead of failing
    cam = _camera_at(1.0)
    cam.view = look_at(TARGET + [0.0, 0.0, -1.0], TARGET + [0.0, 0.0, -2.0])
    _, solid = G.guide_rows(G.Guides(cursor=tuple(TARGET), camera=cam))
    assert np.ptp(solid[:, 1]) == pytest.approx(2 * G.CURSOR_SIZE[0], rel=1e-5)


def _plane_fill(cam):
    g = G.Guides(cursor=tuple(TARGET), plane_point=(0.0, 0.3, 0.0), plane_normal=(0.0, 1.0, 0.0), camera=cam)
    fill, _ = G.guide_rows(g)
    return fill[:, :3]


def test_the_drawing_plane_square_stays_readable_zoomed_out_and_keeps_its_size_close_up():
    # close up (and in VR, with no camera) it is plane_half either side of the cursor
    for cam in (_camera_at(0.3), None):
        f = _plane_fill(cam)
        assert np.ptp(f[:, 0]) == pytest.approx(2 * G.Guides.plane_half, rel=1e-5)
    # zoomed out it grows so that it spans at least PLANE_MIN_PX on screen
    for d in (4.0, 10.0, 30.0):
        cam = _camera_at(d)
        f = _plane_fill(cam)
        assert np.ptp(f[:, 0]) > 2 * G.Guides.plane_half
        px = np.array([cam.to_pixel(p) for p in f])
        assert np.ptp(px[:, 0]) >= 0.9 * G.PLANE_MIN_PX, (d, np.ptp(px[:, 0]))


def test_the_cursor_drawn_by_the_renderer_is_as_tall_zoomed_out_as_zoomed_in():
    from buildingsketch.engine.render import renderer as offscreen

    ok, why = offscreen.egl_available()
    if not ok:
        pytest.skip(f"no headless GL: {why}")
    size = (320, 200)
    r = offscreen.Renderer(size, samples=0)
    heights = []
    try:
        for d in (0.25, 1.0, 6.0):
            r.camera, r.default_view = _camera_at(d, size), "camera"
            r.guides = G.Guides(cursor=tuple(TARGET), camera=r.camera)
            r.draw(None)
            a = np.asarray(r.read_image().convert("RGB")).astype(int)
            mask = np.abs(a - np.round(np.array(G.CURSOR_RGBA[:3]) * 255)).max(axis=2) < 40
            ys = np.nonzero(mask)[0]
            heights.append(int(ys.max() - ys.min() + 1) if len(ys) else 0)
    finally:
        r.release()
    assert min(heights) >= G.CURSOR_PX[0] - 4 and max(heights) - min(heights) <= 2, heights


# -- Move mode handles -----------------------------------------------------------------------------

def _move_mode_engine(make_engine, n: int = 6):
    eng = make_engine(generation_worker=False)
    run_entries(eng, [{"strokes": [square(0.15 * i - 0.4, 0.0, 0.15, 0.04)]} for i in range(n)])
    eng.session.mode = "move"
    return eng


def _fresh(eng, held=()):
    """The rows a first call builds (nothing kept): what every later call must equal. The
    engine's kept rows are put back after."""
    kept = G._handles_kept.pop(eng, None)
    try:
        return np.array(G.handle_rows(eng, held))
    finally:
        if kept is not None:
            G._handles_kept[eng] = kept


def _count_placing(monkeypatch) -> list:
    placed = []
    real = G._Handles._at
    monkeypatch.setattr(G._Handles, "_at", staticmethod(lambda p, tr: placed.append(1) or real(p, tr)))
    return placed


def test_handles_are_replaced_only_for_the_blocks_that_moved(make_engine, monkeypatch):
    from buildingsketch.components import Transform

    eng = _move_mode_engine(make_engine)
    try:
        first = np.array(G.handle_rows(eng, ()))
        assert len(first) == 6 * (len(G._MOVE_SHAPE) + len(G._ROTATE_SHAPE))
        placed = _count_placing(monkeypatch)
        assert np.array_equal(G.handle_rows(eng, ()), first) and not placed  # nothing moved: nothing re-placed
        (e, _), (e2, _) = eng.blocks()[2], eng.blocks()[4]
        tr = eng.component(e, Transform)
        for k in range(1, 4):  # drag frames: one block moves (and turns)
            tr.translation, tr.yaw = (0.01 * k, 0.0, -0.02 * k), 0.1 * k
            del placed[:]
            rows = np.array(G.handle_rows(eng, ((e, "move"),)))
            assert len(placed) == 1
            assert np.array_equal(rows, _fresh(eng, ((e, "move"),)))
        # let go, grab another block's rotate handle: recoloured, not re-placed
        del placed[:]
        rows = np.array(G.handle_rows(eng, ((e2, "rotate"),)))
        assert not placed and np.array_equal(rows, _fresh(eng, ((e2, "rotate"),)))
        white = np.all(np.isclose(rows[:, 3:], G.GRABBED_RGBA), axis=1)
        assert white.sum() == len(G._ROTATE_SHAPE)
        # a block removed: all rebuilt, the removed block's handles gone
        eng.blocks()[0][1].alive = False
        rows = np.array(G.handle_rows(eng, ()))
        assert len(rows) == 5 * (len(G._MOVE_SHAPE) + len(G._ROTATE_SHAPE))
        assert np.array_equal(rows, _fresh(eng))
        # the rows handed out are the kept ones: read only
        with pytest.raises(ValueError):
            G.handle_rows(eng, ())[0, 0] = 1.0
        eng.session.mode = "draw"
        assert len(G.handle_rows(eng, ())) == 0
    finally:
        eng.close()


def test_a_drag_frame_does_not_rebuild_every_blocks_handles(make_engine, monkeypatch):
    """Through the engine: Move mode, a pinch on a block's move handle drags it; each drag frame
    re-places that block's handles only, and the rows equal a fresh build at the end."""
    from buildingsketch.engine.input.synth import SessionScript

    eng = _move_mode_engine(make_engine, 12)
    try:
        e, p = eng.blocks()[5]
        c = p.footprint.mean(axis=0)
        start = np.array([c[0], p.top_y, c[1]])
        sc = SessionScript.continuing(eng, hand_at=start)
        sc.idle(3)
        sc.draw(start + np.outer(np.arange(10), [0.003, 0.0, 0.001]))
        G.handle_rows(eng, ())
        placed = _count_placing(monkeypatch)
        moved = 0
        for f in sc.frames[:-1]:  # (the last frame lets go: snapping may settle other blocks)
            eng.step(f)
            del placed[:]
            G.handle_rows(eng)
            assert len(placed) <= 1
            moved += len(placed)
        assert moved >= 8  # it was dragged, one block re-placed a frame
        assert G.grabbed_handles(eng) == ((e, "move"),)
        assert np.array_equal(np.array(G.handle_rows(eng)), _fresh(eng, ((e, "move"),)))
    finally:
        eng.close()


def test_the_widget_system_keeps_handle_positions_until_the_block_moves(make_engine, monkeypatch):
    import esper

    import buildingsketch.systems.widgets as widgets
    from buildingsketch.components import Transform, Widget

    eng = _move_mode_engine(make_engine, 3)
    try:
        ws = next(s for s in eng.systems if s.name == "widgets")
        calls = []
        real = widgets.placed_footprint
        monkeypatch.setattr(widgets, "placed_footprint", lambda p, tr: calls.append(1) or real(p, tr))
        with eng.active():
            w = next(esper.component_for_entity(we, Widget) for we in ws._widgets
                     if esper.component_for_entity(we, Widget).kind == "move")
            tr = esper.component_for_entity(w.target, Transform)
            a = ws.handle_position(w)
            b = ws.handle_position(w)
            assert np.array_equal(a, b) and len(calls) == 1  # kept
            b[0] += 1.0  # a copy: the kept position is not changed through it
            tr.translation = (0.05, 0.01, -0.02)
            c = ws.handle_position(w)
            assert len(calls) == 2 and np.allclose(c - a, [0.05, 0.01, -0.02])
    finally:
        eng.close()


# -- the floor height control ---------------------------------------------------------------------

@pytest.fixture
def panels():
    pytest.importorskip("imgui_bundle")
    from buildingsketch.engine.apps.panels import Panels

    p = Panels((1280, 800))
    app = SimpleNamespace(wall="brick", window="rect", floor_height=3.0)
    state = SimpleNamespace(panels=p, app=app, session=SimpleNamespace(mode="draw", appearance=app), changes=[])

    def step(events=()):
        out = p.frame(list(events), state.session)
        if out.appearance:
            state.changes.append(out.appearance)
            app.floor_height = out.appearance.get("floor_height", app.floor_height)
        return out

    state.step = step
    for _ in range(3):  # auto-sized windows are measured on the first frame, shown on the next
        step()
    yield state
    p.release()


def _click(st, x, y, hold=2):
    st.step([{"type": "move", "x": x, "y": y}])
    st.step([{"type": "down", "x": x, "y": y, "button": "left"}])
    for _ in range(hold):
        st.step()
    st.step([{"type": "up", "x": x, "y": y, "button": "left"}])
    st.step()


def test_a_click_on_the_floor_height_control_does_not_change_it(panels):
    x0, y0, x1, y1 = panels.panels.items["floor_height"]
    y = (y0 + y1) / 2
    for x in (x0 + 2, (x0 + x1) / 2, x1 - 2):  # a slider would jump to 2.0, 4.0 and 6.0 here
        _click(panels, x, y)
    assert panels.changes == [] and panels.app.floor_height == 3.0


def test_dragging_the_floor_height_changes_it_by_the_distance_dragged(panels):
    from buildingsketch.engine.apps.panels import FLOOR_RANGE, FLOOR_SPEED

    x0, y0, x1, y1 = panels.panels.items["floor_height"]
    x, y = x0 + 5, (y0 + y1) / 2  # near its left end: where it is pressed does not matter
    panels.step([{"type": "move", "x": x, "y": y}])
    panels.step([{"type": "down", "x": x, "y": y, "button": "left"}])
    for k in range(1, 26):  # 25 px right
        panels.step([{"type": "move", "x": x + k, "y": y}])
    assert panels.app.floor_height == pytest.approx(3.0 + 25 * FLOOR_SPEED, abs=1e-6)
    for k in range(1, 400):  # far past the end: clamped
        panels.step([{"type": "move", "x": x + 25 + k, "y": y}])
    panels.step([{"type": "up", "x": x + 424, "y": y, "button": "left"}])
    assert panels.app.floor_height == FLOOR_RANGE[1]
    # every change went out as an appearance change (a frame's, so it is recorded), rounded
    assert panels.changes and all(set(c) == {"floor_height"} for c in panels.changes)
    assert all(c["floor_height"] == round(c["floor_height"], 1) for c in panels.changes)


def test_the_floor_height_buttons_step_it_and_stop_at_the_range(panels):
    from buildingsketch.engine.apps.panels import FLOOR_RANGE, FLOOR_STEP

    plus, minus = (panels.panels.click_at(f"floor_height:{s}") for s in "+-")
    for _ in range(3):
        _click(panels, *plus)
    assert panels.app.floor_height == pytest.approx(3.0 + 3 * FLOOR_STEP)
    _click(panels, *minus)
    assert panels.app.floor_height == pytest.approx(3.0 + 2 * FLOOR_STEP)
    panels.app.floor_height = FLOOR_RANGE[0]
    n = len(panels.changes)
    _click(panels, *minus)
    assert panels.app.floor_height == FLOOR_RANGE[0] and len(panels.changes) == n  # no change at the end
    assert panels.changes == [{"floor_height": 3.1}, {"floor_height": 3.2}, {"floor_height": 3.3}, {"floor_height": 3.2}]
