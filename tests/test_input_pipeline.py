"""The stroke pipeline's stages, the 1€ filter, and the scribble gesture (detect, delete, undo)."""
from __future__ import annotations

import numpy as np
import pytest

from buildingsketch.engine.input import pipeline as pl
from buildingsketch.engine.input.filters import OneEuroFilter, filter_path
from buildingsketch.engine.input.projection import Plane
from buildingsketch.engine.input.synth import SessionScript
from conftest import square


def corner(n=60):
    a = np.stack([np.linspace(0, 0.1, n // 2), np.full(n // 2, 0.3), np.zeros(n // 2)], axis=1)
    b = np.stack([np.full(n // 2, 0.1), np.full(n // 2, 0.3), np.linspace(0, 0.1, n // 2)], axis=1)
    return np.vstack([a, b[1:]])


def test_resample_spacing_and_times():
    p = corner()
    t = np.linspace(0, 1, len(p))
    q, tq = pl.resample(p, t, 0.005)
    seg = np.linalg.norm(np.diff(q, axis=0), axis=1)
    assert np.allclose(seg[:-1], 0.005, atol=2e-4)
    assert np.allclose(q[0], p[0]) and np.allclose(q[-1], p[-1])
    assert tq[0] == 0 and tq[-1] == 1 and np.all(np.diff(tq) > 0)


def test_dedupe_keeps_the_end():
    p = np.array([[0, 0, 0], [0, 0, 0], [0.01, 0, 0], [0.01, 0, 0], [0.02, 0, 0], [0.02, 0, 0]], dtype=float)
    q, t = pl.dedupe(p, np.arange(6.0))
    assert len(q) == 3 and t[-1] == 5


def test_default_pipeline_keeps_corners_sharp():
    p = corner()
    q, _ = pl.Pipeline()(p, np.arange(len(p), dtype=float))
    assert pl.Pipeline().enabled == ("resample",)
    # the corner at (0.1, 0.3, 0) survives within 2 mm
    assert float(np.min(np.linalg.norm(q - [0.1, 0.3, 0.0], axis=1))) < 0.002


def test_douglas_peucker_reduces_a_noisy_corner_to_three_points():
    rng = np.random.default_rng(0)
    p = corner() + rng.normal(0, 0.0003, (59, 3))
    idx = pl.douglas_peucker_indices(p, 0.003)
    assert len(idx) == 3 and idx[0] == 0 and idx[-1] == len(p) - 1
    q, t = pl.Pipeline(resample=None, simplify="douglas_peucker", simplify_tolerance=0.003)(p)
    assert len(q) == 3


def test_catmull_rom_passes_through_its_control_points():
    p = np.array([[0, 0, 0], [0.1, 0.05, 0], [0.2, 0, 0], [0.3, 0.05, 0]], dtype=float)
    q, t = pl.catmull_rom(p, np.arange(4.0), samples=5)
    assert len(q) == 3 * 5 + 1
    for c in p:
        assert float(np.min(np.linalg.norm(q - c, axis=1))) < 1e-9
    assert np.all(np.diff(t) >= 0)


def test_projection_stages():
    rng = np.random.default_rng(1)
    p = corner() + [0, 0, 0] + np.c_[np.zeros(59), rng.normal(0, 0.002, 59), np.zeros(59)]
    q, _ = pl.Pipeline(resample=None, project="plane", plane={"point": [0, 0.3, 0], "normal": [0, 1, 0]})(p)
    assert np.allclose(q[:, 1], 0.3)
    q2, _ = pl.Pipeline(resample=None, project="fit_plane")(p)
    assert np.std(q2[:, 1]) < np.std(p[:, 1]) * 0.2
    q3, _ = pl.project(p, None, "plane", Plane.horizontal(0.5))
    assert np.allclose(q3[:, 1], 0.5)


def test_stages_toggle_and_bad_settings_are_refused():
    p = pl.Pipeline(resample=False, smooth="catmull_rom")
    assert p.enabled == ("smooth",)
    p.configure(smooth=None, simplify="douglas_peucker")
    assert p.enabled == ("simplify",)
    for bad in ({"resample": -1}, {"simplify": "nope"}, {"smooth": "bezier"}, {"project": "plane"},
                {"project": "sphere"}, {"wat": 1}):
        with pytest.raises(ValueError):
            pl.Pipeline(**bad)


def test_engine_uses_config_pipeline(make_engine):
    sc = SessionScript()
    sc.draw(square())
    eng = make_engine(pipeline={"resample": 0.01})
    eng.run(sc.frames)
    (_, st), = eng.strokes(states=("done",))
    seg = np.linalg.norm(np.diff(st.points, axis=0), axis=1)
    assert np.median(seg) == pytest.approx(0.01, abs=1e-4) and seg.max() <= 0.01 + 1e-5  # chords cut corners
    eng2 = make_engine(pipeline={"smooth": "bezier", "bogus": 2})
    assert any("bogus" in m for m in eng2.session.messages)
    assert any("bezier" in m for m in eng2.session.messages)


def test_injected_strokes_go_through_the_pipeline(make_engine):
    eng = make_engine()
    pts = square(n=400)  # dense: ~1 mm apart
    eng.session.injected.append((pts, np.arange(len(pts)) / 90.0))
    from buildingsketch.engine.input.frames import InputFrame

    eng.step(InputFrame(t=10.0))
    (_, st), = eng.strokes(states=("done",))
    assert len(st.raw) == 401 and len(st.points) == pytest.approx(0.4 / 0.004 + 1, abs=2)
    assert st.closed


# -- 1€ filter ---------------------------------------------------------------------------------
def test_one_euro_reduces_jitter_at_rest_and_follows_motion():
    rng = np.random.default_rng(2)
    t = np.arange(180) / 90.0
    still = np.full((180, 3), 0.3) + rng.normal(0, 0.0015, (180, 3))
    f = filter_path(t, still)
    assert np.std(f[60:], axis=0).max() < 0.5 * np.std(still[60:], axis=0).max()
    moving = np.stack([0.3 * t, np.zeros_like(t), np.zeros_like(t)], axis=1)
    g = filter_path(t, moving)
    lag = (moving[90:, 0] - g[90:, 0]).mean() / 0.3
    assert 0 < lag < 0.015  # under 15 ms at 0.3 m/s


def test_one_euro_handles_uneven_and_repeated_times():
    f = OneEuroFilter()
    a = f(0.0, [0, 0, 0])
    b = f(0.0, [1, 1, 1])  # same time stamp: ignored
    assert np.allclose(a, b)
    c = f(0.5, [0.1, 0, 0])  # a long gap: nearly follows
    assert c[0] > 0.09


# -- scribble ----------------------------------------------------------------------------------
def scribble(center=(0.0, 0.3, 0.0), width=0.06, passes=8, n=20, drift=0.002):
    pts = []
    for k in range(passes):
        xs = np.linspace(-width / 2, width / 2, n)
        if k % 2:
            xs = xs[::-1]
        for i, x in enumerate(xs):
            pts.append([x, 0.0, (k * n + i) * drift / n])
    return np.asarray(pts) + np.asarray(center)


def zigzag(periods=3, width=0.15, height=0.05, n=200):
    u = np.linspace(0, 1, n)
    tri = 2 * np.abs((u * periods * 2) % 2 - 1) - 1
    return np.stack([u * width, 0.3 + height * tri, np.zeros(n)], axis=1)


def test_scribble_detector():
    assert pl.is_scribble(scribble())
    assert not pl.is_scribble(square())
    assert not pl.is_scribble(zigzag())  # stairs: a wave progresses, it does not retrace
    assert not pl.is_scribble(scribble(passes=3))  # 2 reversals
    assert not pl.is_scribble(scribble(width=0.5))  # too big to be a scribble
    assert pl.count_reversals([0, 1, 0, 1, 0, 1], 0.5) == 4


def test_scribble_over_a_stroke_deletes_it_and_is_not_kept(make_engine):
    sc = SessionScript()
    sc.draw(square(cx=0.0, cz=0.0)).idle(3).draw(square(cx=0.3, cz=0.0)).idle(3)
    sc.draw(scribble(center=(0.05, 0.3, 0.0))).idle(3)  # over the first square's right edge
    eng = make_engine()
    dropped = []
    eng.events.subscribe("stroke_dropped", dropped.append)
    eng.run(sc.frames)
    done = eng.strokes(states=("done",))
    assert len(done) == 1 and done[0][1].points[:, 0].min() > 0.2  # only the far square is left
    assert len(eng.session.pending_strokes) == 1
    assert dropped and "scribble" in dropped[-1]
    # one undo brings the deleted stroke back
    from buildingsketch.engine.input.frames import InputFrame

    eng.step(InputFrame(t=sc.t + 0.1, press="undo"))
    assert len(eng.strokes(states=("done",))) == 2


def test_scribble_over_a_block_deletes_it(make_engine):
    sc = SessionScript().generate([square(half=0.06)])
    sc.draw(scribble(center=(0.0, 0.3, 0.0), width=0.05)).idle(3)  # on the block's top
    eng = make_engine()
    deleted = []
    eng.events.subscribe("block_deleted", deleted.append)
    eng.run(sc.frames)
    assert eng.blocks() == [] and len(deleted) == 1
    assert eng.strokes(states=("done",)) == []
    from buildingsketch.engine.input.frames import InputFrame

    eng.step(InputFrame(t=sc.t + 0.1, press="undo"))
    assert len(eng.blocks()) == 1


def test_scribble_over_nothing_is_kept_as_a_stroke(make_engine):
    sc = SessionScript().draw(scribble(center=(0.5, 0.3, 0.5))).idle(3)
    eng = make_engine()
    eng.run(sc.frames)
    assert len(eng.strokes(states=("done",))) == 1


def test_scribble_can_be_turned_off(make_engine):
    sc = SessionScript().draw(square()).idle(3).draw(scribble(center=(0.05, 0.3, 0.0))).idle(3)
    eng = make_engine(pipeline={"scribble": False})
    eng.run(sc.frames)
    assert len(eng.strokes(states=("done",))) == 2


def test_a_sketch_action_naming_no_block_is_a_rejection_event_like_a_rejected_generate(make_engine):
    from buildingsketch.engine.io.sketch import run_entries

    eng = make_engine()
    seen = []
    eng.events.subscribe("block_rejected", seen.append)
    run_entries(eng, [{"action": "move", "block": 3, "by": [0.1, 0.0, 0.0]}, {"action": "delete", "block": 1}])
    assert [(r.entry, r.kind) for r in seen] == [(1, "action"), (2, "action")]
    assert seen == eng.session.rejected and "entry 3 made no block" in seen[0].reason
