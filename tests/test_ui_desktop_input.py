"""Desktop input details the window app depends on (no window needed)."""
from __future__ import annotations

import numpy as np
import pytest

from buildingsketch.engine.input.desktop import DesktopInput
from buildingsketch.engine.input.projection import Camera


def _cam():
    return Camera.looking_at((0.55, 0.65, 0.9), (0.0, 0.15, 0.0), width=1280, height=800)


def test_a_press_is_sampled_where_it_happened():
    """A slow frame holding a press and the drag after it: the pinch starts at the press (so a
    handle under the pointer is grabbed), and the drag goes into the next frame."""
    cam = _cam()
    d = DesktopInput(cam)
    a, b = cam.to_pixel((0.0, 0.3, 0.0)), cam.to_pixel((0.1, 0.3, 0.1))
    f1 = d.frame(0.0, [{"type": "move", "x": a[0], "y": a[1]}, {"type": "down", "x": a[0], "y": a[1], "button": "left"},
                       {"type": "move", "x": b[0], "y": b[1]}])
    h = f1.hands[0]
    mid = (np.array(h.index_tip) + np.array(h.thumb_tip)) / 2
    assert np.allclose(mid, (0.0, 0.3, 0.0), atol=1e-6)
    assert np.linalg.norm(np.array(h.index_tip) - np.array(h.thumb_tip)) < 0.02  # pinched
    assert [e["type"] for e in f1.mouse] == ["move", "down"]
    f2 = d.frame(0.01, [])
    mid2 = (np.array(f2.hands[0].index_tip) + np.array(f2.hands[0].thumb_tip)) / 2
    assert np.allclose(mid2, (0.1, 0.3, 0.1), atol=1e-6)
    assert [e["type"] for e in f2.mouse] == ["move"]


def test_panel_press_wins_and_only_apply_carries_a_target():
    d = DesktopInput(_cam())
    f = d.frame(0.0, [], keys=["return"], press="undo", target=5)
    assert f.press == "undo" and f.target is None
    f = d.frame(0.01, [], press="apply", target=5)
    assert f.press == "apply" and f.target == 5
    assert d.frame(0.02, [], keys=["return"]).press == "generate"


def test_a_click_in_move_mode_selects_the_block_apply_restyles(make_engine):
    """Move mode: a press on a block selects it; Apply (the A key here) targets it, not the
    newest block, and the input system restyles that one."""
    from buildingsketch.engine.input.synth import SessionScript
    from buildingsketch.engine.io.sketch import run_entries

    from conftest import square

    eng = make_engine(generation_worker=False)
    run_entries(eng, [{"strokes": [square(-0.1, 0.0, 0.2, 0.04)]}, {"strokes": [square(0.1, 0.0, 0.2, 0.04)]}])
    (first, _), (newest, _) = eng.blocks()
    cam = _cam()
    d = DesktopInput(cam, engine=eng)
    eng.session.mode = "move"
    x, y = cam.to_pixel((-0.1, 0.1, 0.04))  # the first block's front wall
    f = d.frame(10.0, [{"type": "down", "x": x, "y": y, "button": "left"}, {"type": "up", "x": x, "y": y, "button": "left"}])
    assert d.selected == first
    f = d.frame(10.1, [], keys=["a"], appearance={"wall": "wood"})
    assert f.press == "apply" and f.target == first
    sc = SessionScript()
    sc.t = 10.2
    eng.run([f] + sc.idle(3).frames)
    walls = {e: p.appearance.wall for e, p in eng.blocks()}
    assert walls[first] == "wood" and walls[newest] != "wood"


# -- the desktop camera: orbit, pan, zoom, frame, reset (view state, never in the frames) ----------
def _view():
    from buildingsketch.engine.input.desktop import HOME_EYE, HOME_TARGET, OrbitView

    cam = Camera.looking_at(HOME_EYE, HOME_TARGET, width=1280, height=800)
    return cam, OrbitView(cam, HOME_EYE, HOME_TARGET)


def test_the_orbit_view_starts_at_the_app_camera_and_orbits_about_its_target():
    cam, view = _view()
    assert np.allclose(cam.view, _cam().view, atol=1e-12)
    target = view.target.copy()
    d0 = np.linalg.norm(cam.eye - target)
    assert view.handle([{"type": "down", "x": 600, "y": 400, "button": "right"},
                        {"type": "move", "x": 800, "y": 350}, {"type": "up", "x": 800, "y": 350, "button": "right"}])
    assert np.linalg.norm(cam.eye - target) == pytest.approx(d0)
    assert not np.allclose(cam.eye, _cam().eye, atol=1e-3)
    assert cam.to_pixel(target) == pytest.approx((640, 400), abs=1e-6)  # the target stays centred
    # a plain move after the release turns nothing
    eye = cam.eye.copy()
    assert not view.handle([{"type": "move", "x": 100, "y": 100}])
    assert np.allclose(cam.eye, eye)
    # far down the pitch stops short of the pole (the view never flips)
    view.orbit(0, 10_000)
    assert cam.eye[1] > target[1] and np.isfinite(cam.view).all()
    view.handle([], keys=["home"])
    assert np.allclose(cam.view, _cam().view, atol=1e-12)


def test_pan_keeps_what_is_under_the_pointer_and_zoom_keeps_the_point_it_zooms_to():
    cam, view = _view()
    target = view.target.copy()
    # shift+right-drag (or middle-drag) pans: a point at the target's depth follows the pointer
    view.handle([{"type": "down", "x": 640, "y": 400, "button": "right", "shift": True},
                 {"type": "move", "x": 700, "y": 430}, {"type": "up", "x": 700, "y": 430, "button": "right"}])
    assert view.drag is None
    assert cam.to_pixel(target) == pytest.approx((700, 430), abs=1e-6)
    view.handle([{"type": "down", "x": 700, "y": 430, "button": "middle"},
                 {"type": "move", "x": 640, "y": 400}, {"type": "up", "x": 640, "y": 400, "button": "middle"}])
    assert cam.to_pixel(target) == pytest.approx((640, 400), abs=1e-6)
    # scroll: closer, about the point under the pointer (projected by `pick`)
    d = DesktopInput(cam)
    px = (900.0, 600.0)
    p = d.project(*px)
    dist = view.distance
    view.handle([{"type": "scroll", "x": px[0], "y": px[1], "dy": 2.0}], pick=d.project)
    assert view.distance < dist
    assert cam.to_pixel(p) == pytest.approx(px, abs=1e-6)
    view.handle([{"type": "scroll", "x": px[0], "y": px[1], "dy": -2.0}], pick=d.project)
    assert view.distance == pytest.approx(dist)


def test_frame_shows_the_whole_box_and_navigation_never_starts_on_a_panel_or_mid_stroke():
    cam, view = _view()
    lo, hi = np.array([1.0, 0.0, -2.0]), np.array([1.6, 0.5, -1.2])
    assert view.handle([], keys=["f"], bounds=lambda: (lo, hi))
    for c in np.array(np.meshgrid(*zip(lo, hi))).T.reshape(-1, 3):
        x, y = cam.to_pixel(c)
        assert 0 <= x <= 1280 and 0 <= y <= 800
    assert not view.handle([], keys=["f"], bounds=lambda: None)  # nothing to frame: no change
    view.handle([], keys=["home"])
    drag = [{"type": "down", "x": 100, "y": 100, "button": "right"}, {"type": "move", "x": 300, "y": 200}]
    assert not view.handle(drag, over_panel=lambda x, y: True)
    view.handle([{"type": "up", "x": 300, "y": 200, "button": "right"}])
    assert not view.handle(drag, pen_down=True)
    assert not view.handle([{"type": "scroll", "x": 50, "y": 50, "dy": 1.0}], over_panel=lambda x, y: True)
    assert np.allclose(cam.view, _cam().view, atol=1e-12)


def test_a_stroke_drawn_after_an_orbit_lands_on_the_plane(make_engine):
    """The adapter casts through the orbited camera: the stroke is where the user aimed, on the
    plane, and the frames carry 3D points only, so a replay needs no camera."""
    cam, view = _view()
    view.orbit(-250, 120)
    view.zoom(1.5)
    view.pan(40, -20)
    eng = make_engine()
    d = DesktopInput(cam, engine=eng, height=0.3)
    loop = [np.array([x, 0.3, z]) for x, z in ((-0.05, -0.05), (0.05, -0.05), (0.05, 0.05), (-0.05, 0.05), (-0.05, -0.05))]
    pts = np.concatenate([np.linspace(a, b, 8, endpoint=False) for a, b in zip(loop, loop[1:])] + [loop[-1][None]])
    px = [cam.to_pixel(p) for p in pts]
    t = 0.0
    frames = [d.frame(t, [{"type": "move", "x": px[0][0], "y": px[0][1]}, {"type": "down", "x": px[0][0], "y": px[0][1], "button": "left"}])]
    for x, y in px[1:]:
        t += 1 / 90
        frames.append(d.frame(t, [{"type": "move", "x": x, "y": y}]))
    t += 1 / 90
    frames.append(d.frame(t, [{"type": "up", "x": px[-1][0], "y": px[-1][1], "button": "left"}]))
    for f in frames:
        eng.step(f)
    (_, st), = eng.strokes(states=("done",))
    assert np.allclose(st.raw[:, 1], 0.3, atol=1e-6)
    assert np.allclose(st.raw.min(axis=0)[[0, 2]], [-0.05, -0.05], atol=1e-4)
    assert np.allclose(st.raw.max(axis=0)[[0, 2]], [0.05, 0.05], atol=1e-4)


def test_a_release_after_moves_in_one_frame_keeps_the_strokes_end():
    """A slow frame holding the last drag moves and the release: the moves end that frame
    pinched (the stroke reaches the release point) and the release opens the next one."""
    cam = _cam()
    d = DesktopInput(cam)
    a, b, c = (cam.to_pixel(p) for p in ((0.0, 0.3, 0.0), (0.05, 0.3, 0.0), (0.1, 0.3, 0.05)))
    d.frame(0.0, [{"type": "move", "x": a[0], "y": a[1]}, {"type": "down", "x": a[0], "y": a[1], "button": "left"}])
    f = d.frame(0.01, [{"type": "move", "x": b[0], "y": b[1]}, {"type": "move", "x": c[0], "y": c[1]},
                       {"type": "up", "x": c[0], "y": c[1], "button": "left"}])
    h = f.hands[0]
    assert np.linalg.norm(np.array(h.index_tip) - np.array(h.thumb_tip)) < 0.02  # still pinched
    assert np.allclose((np.array(h.index_tip) + np.array(h.thumb_tip)) / 2, (0.1, 0.3, 0.05), atol=1e-6)
    assert np.allclose(d.stroke[-1], (0.1, 0.3, 0.05), atol=1e-6)
    f2 = d.frame(0.02, [])
    assert [e["type"] for e in f2.mouse] == ["up"] and not d.down
    h = f2.hands[0]
    assert np.linalg.norm(np.array(h.index_tip) - np.array(h.thumb_tip)) > 0.05  # open
