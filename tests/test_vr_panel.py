"""The VR control panel's pokes and the controller-button mapping (pure, no devices)."""
from __future__ import annotations

import numpy as np
import pytest

from buildingsketch.engine.input.vr_buttons import ButtonMapper
from buildingsketch.engine.input.vr_panel import (ABOVE_PALM, RELEASE, PanelPoker, button_at, button_rects, label,
                                                  panel_frame, poke_action)

PALM = (0.2, 1.0, -0.3)
HEAD = (0.2, 1.6, 0.3)  # straight in front of the panel (+z), so panel u = x, v = y, d = z


def centre(name):
    u0, v0, u1, v1 = button_rects()[name]
    return (u0 + u1) / 2, (v0 + v1) / 2


def path(u, v, ds, frame=None):
    f = frame or panel_frame(PALM, HEAD)
    return [f.world(u, v, d) for d in ds]


def run(points, frame=None):
    f = frame or panel_frame(PALM, HEAD)
    poker = PanelPoker()
    return [p for p in (poker.update(f, x) for x in points) if p is not None]


def test_panel_faces_the_head_above_the_palm():
    f = panel_frame(PALM, HEAD)
    assert f.center == pytest.approx(np.add(PALM, (0, ABOVE_PALM, 0)))
    assert f.normal == pytest.approx((0, 0, 1)) and f.right == pytest.approx((1, 0, 0))
    # head to the panel's right: the panel turns to face it, staying upright
    g = panel_frame(PALM, (1.2, 1.6, -0.3))
    assert g.normal == pytest.approx((1, 0, 0)) and g.up == pytest.approx((0, 1, 0))
    assert g.local(g.world(0.01, 0.02, 0.03)) == pytest.approx((0.01, 0.02, 0.03))


def test_buttons_are_a_few_cm_and_do_not_overlap():
    rects = button_rects()
    assert set(rects) == {"draw", "generate", "move", "cancel", "undo", "redo", "apply", "floor:-", "floor:+",
                          "wall:brick", "wall:concrete", "wall:stucco", "wall:glass", "wall:wood",
                          "window:rect", "window:arched", "window:ribbon", "window:none"}
    for name, (u0, v0, u1, v1) in rects.items():
        assert 0.02 <= u1 - u0 <= 0.06 and 0.02 <= v1 - v0 <= 0.06
        assert button_at(*centre(name)) == name
    names = list(rects)
    for i, a in enumerate(names):  # at least a few millimetres between any two buttons
        for b in names[i + 1:]:
            (a0, b0, a1, b1), (c0, d0, c1, d1) = rects[a], rects[b]
            assert max(c0 - a1, a0 - c1, d0 - b1, b0 - d1) >= 0.005, (a, b)
    assert button_at(0.5, 0.0) is None
    # the panel's bottom row stays clear of the palm holding it
    assert min(r[1] for r in rects.values()) + ABOVE_PALM >= 0.04


def test_poke_actions_and_labels():
    assert poke_action("generate", 3.0) == ("generate", None) and poke_action("apply", 3.0) == ("apply", None)
    assert poke_action("wall:glass", 3.0) == (None, {"wall": "glass"})
    assert poke_action("window:none", 3.0) == (None, {"window": "none"})
    assert poke_action("floor:+", 3.0) == (None, {"floor_height": 3.5})
    assert poke_action("floor:-", 2.2) == (None, {"floor_height": 2.0})  # clamped at FLOOR_MIN
    assert poke_action("floor:+", 7.9) == (None, {"floor_height": 8.0})
    assert [label(n) for n in ("undo", "wall:concrete", "floor:-", "floor:+", "apply")] == [
        "undo", "concrete", "floor-", "floor+", "apply"]


def test_a_poke_through_a_button_presses_it_once():
    u, v = centre("generate")
    assert run(path(u, v, np.linspace(0.05, -0.03, 12))) == ["generate"]
    u, v = centre("redo")
    assert run(path(u, v, np.linspace(0.05, -0.03, 12))) == ["redo"]


def test_a_held_or_jittering_finger_does_not_repeat():
    u, v = centre("undo")
    ds = list(np.linspace(0.05, -0.01, 8)) + [-0.01] * 30 + [0.004, -0.004, 0.006, -0.002]  # inside RELEASE
    assert run(path(u, v, ds)) == ["undo"]
    # back out past RELEASE and in again: a second press
    ds2 = ds + [RELEASE + 0.01, -0.01]
    assert run(path(u, v, ds2)) == ["undo", "undo"]


def test_grazing_outside_or_coming_from_behind_presses_nothing():
    assert run(path(0.2, 0.0, np.linspace(0.05, -0.03, 12))) == []  # beside the panel
    u, v = centre("move")
    assert run(path(u, v, np.linspace(-0.05, 0.05, 12))) == []  # from behind, out to the front
    assert run(path(u, v, np.linspace(0.05, 0.001, 12))) == []  # stops short of the plane
    # sliding across the face in front of it, never through
    f = panel_frame(PALM, HEAD)
    assert run([f.world(x, 0.0, 0.005) for x in np.linspace(-0.1, 0.1, 20)], f) == []


def test_the_crossing_point_picks_the_button():
    # a slanted poke that starts over generate and crosses the plane 3/4 of the way to move's centre
    gu, v = centre("generate")
    mu, _ = centre("move")
    f = panel_frame(PALM, HEAD)
    pts = [f.world(gu + (mu - gu) * k, v, 0.03 - 0.04 * k) for k in np.linspace(0, 1, 9)]
    assert run(pts, f) == ["move"]


def test_hover_names_the_button_a_fingertip_is_about_to_poke():
    u, v = centre("redo")
    f = panel_frame(PALM, HEAD)
    poker = PanelPoker()
    seen = []
    for d in (0.10, 0.02, 0.005, -0.01):
        poker.update(f, f.world(u, v, d))
        seen.append(poker.hover)
    assert seen == [None, "redo", "redo", None]  # too far, close, closer, through
    poker.update(f, f.world(0.3, 0.0, 0.01))
    assert poker.hover is None  # close to the plane but beside the buttons


def test_lost_tracking_starts_a_new_approach():
    u, v = centre("draw")
    f = panel_frame(PALM, HEAD)
    poker = PanelPoker()
    assert poker.update(f, f.world(u, v, 0.02)) is None
    assert poker.update(None, None) is None  # hands lost for a frame
    assert poker.update(f, f.world(u, v, -0.01)) is None  # no front sample since: no poke
    assert poker.update(f, (float("nan"),) * 3) is None


def ctrl(side, *buttons):
    return {"side": side, "pose": None, "trigger": 0.0, "buttons": list(buttons)}


def test_buttons_press_on_the_rising_edge_only():
    m = ButtonMapper("right")
    frames = [[ctrl("left")], [ctrl("left", "menu")], [ctrl("left", "menu")], [ctrl("left")], [ctrl("left", "menu")]]
    assert [m.update(f) for f in frames] == [[], ["generate"], [], [], ["generate"]]


def test_button_mapping_by_controller():
    m = ButtonMapper("right")
    got = []
    for b in ("a", "touchpad", "menu"):
        got += m.update([ctrl("left", b)])
        got += m.update([ctrl("left")])
    assert got == ["undo", "redo", "generate"]
    assert m.update([ctrl("right", "menu")]) == ["cancel"]  # B/menu on the drawing controller
    assert m.update([ctrl("right", "menu", "grip", "trigger")]) == []  # drawing grip/trigger: no press
    # left-handed: the roles swap
    m2 = ButtonMapper("left")
    assert m2.update([ctrl("right", "a"), ctrl("left", "menu")]) == ["undo", "cancel"]


def test_grip_toggles_between_draw_and_move():
    m = ButtonMapper("right")
    assert m.update([ctrl("left", "grip")], mode="draw") == ["move"]
    assert m.update([ctrl("left")], mode="move") == []
    assert m.update([ctrl("left", "grip")], mode="move") == ["draw"]
    # several at once: all of them, in the table's order
    assert m.update([ctrl("left", "a", "menu")]) == ["generate", "undo"]


def _offscreen():
    from buildingsketch.engine.render import renderer as offscreen

    ok, why = offscreen.egl_available()
    if not ok:
        pytest.skip(f"no headless GL: {why}")
    return offscreen


def _mask(img, rgba, tol=12):
    a = np.asarray(img.convert("RGB")).astype(int)
    return np.abs(a - np.round(np.array(rgba[:3]) * 255)).max(axis=2) < tol


def test_eye_render_shows_the_panel_its_labels_and_the_hands():
    from buildingsketch.engine.input.frames import Hand
    from buildingsketch.engine.input.projection import Camera
    from buildingsketch.engine.render.guides import (BUTTON_RGBA, CHOSEN_RGBA, HAND_RGBA, HOVER_RGBA, LABEL_RGBA, PANEL_RGBA,
                                                     Guides)

    offscreen = _offscreen()
    f = panel_frame(PALM, HEAD)
    size = (640, 400)
    r = offscreen.Renderer(size, samples=0)
    r.camera = Camera.looking_at(HEAD, f.center, width=size[0], height=size[1], fovy=20.0)
    r.default_view = "camera"
    try:
        r.draw(None)
        plain = r.read_image()
        tip = tuple(f.world(0.09, 0.0, 0.03))  # beside the panel, in front of it
        r.guides = Guides(panel=f, hands=[Hand(side="right", thumb_tip=tip, index_tip=tip, palm=None)])
        r.draw(None)
        img = r.read_image()

        def px(u, v):
            x, y = r.camera.to_pixel(f.world(u, v, 0.0))
            return int(round(y)), int(round(x))

        rects = button_rects()
        for name, (u0, v0, u1, v1) in rects.items():
            y, x = px((u0 + u1) / 2, v0 + 0.004)  # below the label
            assert _mask(img, BUTTON_RGBA)[y, x], name
            assert not _mask(plain, BUTTON_RGBA)[y, x]
            ya, xa = px(u0 + 0.003, v1 - 0.003)
            yb, xb = px(u1 - 0.003, v0 + 0.003)
            assert _mask(img, LABEL_RGBA)[ya:yb, xa:xb].sum() > 10, name  # the label's letters
        u0 = min(rc[0] for rc in rects.values())
        y, x = px(u0 - 0.003, 0.0)  # the backing's margin left of the grid
        assert _mask(img, PANEL_RGBA)[y, x] and not _mask(plain, PANEL_RGBA)[y, x]
        # the hovered button turns the highlight colour, the others stay as they were
        r.guides = Guides(panel=f, panel_hover="move")
        r.draw(None)
        hov = r.read_image()
        for name, (u0b, v0b, u1b, v1b) in rects.items():
            y, x = px((u0b + u1b) / 2, v0b + 0.004)
            assert _mask(hov, HOVER_RGBA)[y, x] == (name == "move"), name
        # the appearance now chosen is marked, so the user sees what Apply will give
        r.guides = Guides(panel=f, panel_chosen=("wall:stucco", "window:arched"))
        r.draw(None)
        cho = r.read_image()
        for name, (u0b, v0b, u1b, v1b) in rects.items():
            y, x = px((u0b + u1b) / 2, v0b + 0.004)
            assert _mask(cho, CHOSEN_RGBA)[y, x] == (name in ("wall:stucco", "window:arched")), name
        x, y = r.camera.to_pixel(tip)
        assert _mask(img, HAND_RGBA)[int(y) - 2:int(y) + 3, int(x) - 2:int(x) + 3].any()
        assert not _mask(plain, HAND_RGBA).any()
    finally:
        r.release()
