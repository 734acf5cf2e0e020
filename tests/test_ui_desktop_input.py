"""Desktop input details the window app depends on (no window needed)."""
from __future__ import annotations

import numpy as np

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
