"""Engine core: world isolation, system order, determinism, modes, undo/redo, events."""
from __future__ import annotations

import esper
import numpy as np
import pytest

from buildingsketch.engine.events import EventBus
from buildingsketch.engine.input.synth import SessionScript
from buildingsketch.engine.world import SYSTEM_ORDER
from buildingsketch.components import Stroke
from conftest import square


def two_block_script():
    sc = SessionScript()
    sc.generate([square()])
    sc.generate([square(y=0.5, half=0.03)])
    return sc


def test_systems_run_in_declared_order(make_engine):
    eng = make_engine()
    assert [s.name for s in eng.systems] == list(SYSTEM_ORDER)
    ran = []
    for s in eng.systems:
        s.process = (lambda orig, name: lambda dt: (ran.append(name), orig(dt)))(s.process, s.name)
    eng.run(SessionScript().idle(2).frames)
    assert ran == list(SYSTEM_ORDER) * 2 + ["snapping", "hierarchy", "render"]  # two frames, then finish()


def test_engines_do_not_share_entities(make_engine):
    a, b = make_engine(), make_engine()
    a.run(two_block_script().frames)
    assert len(a.blocks()) == 2
    assert b.blocks() == []
    with b.active():
        from buildingsketch.components import Primitive

        assert esper.get_component(Primitive) == []
    # the default world is untouched too
    assert esper.current_world == "default"


def test_same_frames_same_digest(make_engine):
    frames = two_block_script().frames
    a, b = make_engine(), make_engine(generation_worker=False)
    a.run(frames)
    b.run(frames)
    assert a.digest() == b.digest()
    assert len(a.blocks()) == 2


def test_stacked_block_rests_on_the_one_below(make_engine):
    eng = make_engine()
    eng.run(two_block_script().frames)
    (e1, p1), (e2, p2) = eng.blocks()
    assert p2.base_y == pytest.approx(p1.top_y)
    from buildingsketch.components import Hierarchy

    assert eng.component(e2, Hierarchy).parent == e1
    assert eng.component(e1, Hierarchy).children == [e2]
    assert eng.component(e2, Hierarchy).tree == eng.component(e1, Hierarchy).tree


def test_time_must_increase(make_engine):
    from buildingsketch.engine.input.frames import InputFrame

    eng = make_engine()
    eng.step(InputFrame(t=1.0))
    with pytest.raises(ValueError):
        eng.step(InputFrame(t=1.0))


def test_cancel_deletes_last_stroke_and_undo_redo(make_engine):
    sc = SessionScript()
    sc.draw(square()).idle(2).draw(square(cx=0.3)).idle(2).press("cancel").idle(2)
    eng = make_engine()
    eng.run(sc.frames)
    assert len(eng.session.pending_strokes) == 1
    sc2 = SessionScript()
    sc2.t = sc.t
    sc2.press("undo").idle(1)
    for f in sc2.frames:
        eng.step(f)
    assert len(eng.session.pending_strokes) == 2
    sc3 = SessionScript()
    sc3.t = sc2.t
    sc3.press("redo").press("generate").idle(3)
    for f in sc3.frames:
        eng.step(f)
    eng.finish()
    assert len(eng.blocks()) == 1


def test_undo_generate_hides_block_and_restores_strokes(make_engine):
    sc = SessionScript().generate([square()]).press("undo").idle(2)
    eng = make_engine()
    eng.run(sc.frames)
    assert eng.blocks() == []
    assert len(eng.session.pending_strokes) == 1
    assert len(eng.blocks(alive_only=False)) == 1


def test_plugin_that_raises_is_isolated(make_engine):
    line = np.linspace([0, 0.3, 0], [0.1, 0.4, 0], 20)
    sc = SessionScript().generate([square()]).generate([line])
    sc.press("cancel")  # the user removes the stroke that failed, then draws again
    sc.generate([square(cx=0.3)])
    eng = make_engine()
    errors = []
    eng.events.subscribe("plugin_error", errors.append)
    eng.run(sc.frames)
    assert [p.block_type for _, p in eng.blocks()] == ["toybox", "toybox"]
    assert len(eng.session.rejected) == 1
    assert "toyboom" in eng.session.rejected[0].reason and "boom" in eng.session.rejected[0].reason
    assert errors and errors[0].plugin == "toyboom"
    assert len(eng.session.rejected[0].stroke_ids) == 1


def test_unrecognized_keeps_strokes(make_engine):
    sc = SessionScript()
    sc.draw(np.array([[0, 0.3, 0]] * 6) + np.linspace(0, 0.02, 6)[:, None] * [1, 0, 0]).idle(1).press("generate").idle(2)
    eng = make_engine()
    eng.recognizer.predict = lambda strokes: type("P", (), {"label": None, "confidence": 0.2, "scores": {"toybox": 0.2}})()
    eng.run(sc.frames)
    assert eng.blocks() == []
    assert eng.session.rejected[0].reason == "unrecognized strokes (closest: toybox 0.20)"
    assert eng.session.rejected[0].kind == "unrecognized"
    assert len(eng.session.pending_strokes) == 1
    (e, st), = eng.strokes()
    assert st.rejected


def test_a_rejected_generate_does_not_spoil_the_next_ones(make_engine):
    """A bad entry in the middle of a session: it is rejected and kept (marked); the next
    Generate, unrecognized as a whole, is recognized from its new strokes alone and the old
    rejected strokes are set aside, so every later entry is built as drawn (no cascade)."""
    from conftest import Prediction

    def predict(strokes):  # a fake that, like the real one, refuses mixtures
        if len(strokes) == 1 and np.linalg.norm(strokes[0][0] - strokes[0][-1]) < 0.02:
            return Prediction("toybox", 0.97, {"toybox": 0.97, "toyboom": 0.0})
        return Prediction(None, 0.1, {"toybox": 0.1, "toyboom": 0.0})

    junk = np.array([[0.5, 0.3, 0.0], [0.52, 0.31, 0.01], [0.55, 0.29, 0.03], [0.58, 0.3, 0.02],
                     [0.6, 0.32, 0.0], [0.63, 0.3, 0.05]])
    sc = SessionScript()
    sc.draw(square(cx=0.0)).press("generate").idle(12)
    sc.draw(junk).press("generate").idle(12)  # the deliberate bad entry
    for i in range(3):
        sc.draw(square(cx=0.3 + 0.3 * i)).press("generate").idle(12)
    eng = make_engine()
    eng.recognizer.predict = predict
    eng.run(sc.frames)
    assert len(eng.blocks()) == 4
    assert [r.entry for r in eng.session.rejected] == [2]
    junk_id = eng.session.rejected[0].stroke_ids[0]
    assert eng.component(junk_id, Stroke).rejected and eng.component(junk_id, Stroke).state == "done"
    assert eng.session.pending_strokes == []
    assert any("Generate #2" in m for m in eng.session.messages)


def test_mode_machine_and_events(make_engine):
    eng = make_engine()
    seen = []
    eng.events.subscribe("mode_changed", lambda old, new: seen.append((old, new)))
    sc = SessionScript().press("move").draw(square()).press("draw").idle(1)
    eng.run(sc.frames)
    assert seen == [("draw", "move"), ("move", "draw")]
    assert eng.session.pending_strokes == []  # pinching in Move mode does not draw


def test_move_widget_and_undo(make_engine):
    eng = make_engine()
    sc = SessionScript().generate([square()]).press("move")
    # grab the move handle at the top centre and drag 10 cm along x
    drag = np.linspace([0, 0.3, 0], [0.1, 0.3, 0], 12)
    sc.draw(drag).idle(2)
    eng.run(sc.frames)
    (e, p), = eng.blocks()
    from buildingsketch.components import Transform
    from buildingsketch.engine.placement import placed_footprint

    tr = eng.component(e, Transform)
    assert tr.translation[0] == pytest.approx(0.1, abs=1e-6)
    assert placed_footprint(p, tr)[:, 0].min() == pytest.approx(0.05, abs=1e-6)
    moved = []
    eng.events.subscribe("block_moved", moved.append)
    sc2 = SessionScript()
    sc2.t = sc.t
    sc2.press("undo")
    for f in sc2.frames:
        eng.step(f)
    assert eng.component(e, Transform).translation == (0.0, 0.0, 0.0)
    assert moved == [e]


def test_event_bus_keeps_lambdas_in_order_and_isolates_errors():
    bus = EventBus()
    out = []
    bus.subscribe("block_generated", lambda e: out.append(("a", e)))
    bus.subscribe("block_generated", lambda e: 1 / 0)
    bus.subscribe("block_generated", lambda e: out.append(("c", e)))
    bus.emit("block_generated", 7)
    assert out == [("a", 7), ("c", 7)]
    assert bus.errors and "ZeroDivisionError" in bus.errors[0]
    with pytest.raises(ValueError):
        bus.subscribe("no_such_event", print)


def test_idle_scene_does_no_per_block_work(make_engine):
    """Systems work on change: with many blocks and no input, no system touches a block."""
    eng = make_engine(generation_worker=False)
    entries = [{"strokes": [square(cx=0.2 * (i % 10), cz=0.2 * (i // 10), half=0.05)], "appearance": None} for i in range(30)]
    from buildingsketch.engine.io.sketch import run_entries

    run_entries(eng, entries)
    assert len(eng.blocks()) == 30
    calls = []
    import buildingsketch.systems.hierarchy as h

    orig = h.HierarchySystem._update
    h.HierarchySystem._update = lambda self, e: calls.append(e) or orig(self, e)
    try:
        sc = SessionScript()
        sc.t = eng.session.frame.t
        sc.idle(20)
        for f in sc.frames:
            eng.step(f)
    finally:
        h.HierarchySystem._update = orig
    assert calls == []


def test_cancel_while_drawing_drops_the_open_stroke(make_engine):
    sc = SessionScript()
    sc.draw(square()).idle(2)
    pts = square(cx=0.3)
    sc.frame([sc._hand(pts[0], sc.open_gap)])
    for p in pts[:25]:
        sc.frame([sc._hand(p, sc.pinch_gap)])
    sc.frame([sc._hand(pts[25], sc.pinch_gap)], press="cancel")
    for p in pts[26:]:
        sc.frame([sc._hand(p, sc.pinch_gap)])
    sc.idle(3)
    eng = make_engine()
    eng.run(sc.frames)
    assert len(eng.session.pending_strokes) == 1  # the first stroke stays, the open one went


def test_session_ending_mid_pinch_keeps_the_stroke(make_engine):
    sc = SessionScript()
    pts = square()
    sc.frame([sc._hand(pts[0], sc.open_gap)])
    for p in pts:
        sc.frame([sc._hand(p, sc.pinch_gap)])
    eng = make_engine()
    eng.run(sc.frames)
    assert eng.session.active_stroke is None
    assert len(eng.session.pending_strokes) == 1


def test_a_failing_system_is_reported_and_the_frame_loop_goes_on(make_engine):
    eng = make_engine(strict=False)
    widgets = eng.systems[[s.name for s in eng.systems].index("widgets")]

    def broken(dt):
        raise RuntimeError("widget bug")

    widgets.process = broken
    eng.run(SessionScript().generate([square()]).frames)
    assert len(eng.blocks()) == 1  # the systems after it (render) and the next frames still ran
    assert eng.errors and "system widgets failed: RuntimeError: widget bug" in eng.errors[0]
    strict = make_engine()
    strict.systems[[s.name for s in strict.systems].index("widgets")].process = broken
    with pytest.raises(RuntimeError):
        strict.run(SessionScript().idle(2).frames)
