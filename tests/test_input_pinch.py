"""Pinch detection and stroke capture from hand frames: hysteresis, debounce, dropouts, NaN joints,
low confidence, glitches, hand-size scaling, controller trigger, drawing hand, panel presses."""
from __future__ import annotations

import math

import numpy as np
import pytest

from buildingsketch.engine.input.frames import Hand, InputFrame
from buildingsketch.engine.input.synth import SessionScript
from conftest import square

DT = 1.0 / 90.0


class Frames:
    """Hand frames at 90 Hz: `hand(point, gap)`, `none()`, `frame(**kw)`."""

    def __init__(self, side="right", palm=True):
        self.t, self.side, self.palm, self.frames = 0.0, side, palm, []

    def frame(self, hands=(), **kw):
        self.t = round(self.t + DT, 9)
        self.frames.append(InputFrame(t=self.t, hands=list(hands), **kw))
        return self

    def hand(self, p, gap, conf=1.0, side=None, **kw):
        p = np.asarray(p, dtype=np.float64)
        off = np.array([gap / 2, 0, 0])
        h = Hand(side=side or self.side, thumb_tip=tuple(p - off), index_tip=tuple(p + off),
                 palm=tuple(p + [0, 0.05, 0.05]) if self.palm else None, confidence=conf)
        return self.frame([h], **kw)

    def stroke(self, pts, gap=0.01, **kw):
        for p in pts:
            self.hand(p, gap, **kw)
        return self

    def none(self, n=1):
        for _ in range(n):
            self.frame([])
        return self


def line(n=40, y=0.3, length=0.2, z=0.0):
    return np.stack([np.linspace(0, length, n), np.full(n, y), np.full(n, z)], axis=1)


def done_strokes(eng):
    return [st for _, st in eng.strokes(states=("done",))]


def test_one_stroke_is_captured_resampled_with_raw_kept(make_engine):
    f = Frames().hand([0, 0.3, 0], 0.07).stroke(line()).hand(line()[-1], 0.07).hand(line()[-1], 0.07)
    eng = make_engine()
    eng.run(f.frames)
    (st,) = done_strokes(eng)
    assert len(st.raw) == 40
    seg = np.linalg.norm(np.diff(st.points, axis=0), axis=1)
    assert np.allclose(seg[:-1], 0.004, atol=1e-4)  # default 4 mm resampling
    assert len(st.times) == len(st.points) and np.all(np.diff(st.times) >= 0)
    assert st.points[0] == pytest.approx(np.array([0, 0.3, 0]), abs=1e-6)  # the filter starts on the hand
    assert np.linalg.norm(st.points[-1] - line()[-1]) < 0.006  # ends close despite the filter's lag


def test_hysteresis_between_press_and_release(make_engine):
    # 3.5 cm is above the press threshold (no pinch yet) but below release (a pinch holds)
    pts = line(30)
    f = Frames(palm=False).hand(pts[0], 0.035).hand(pts[0], 0.035)
    f.stroke(pts[:10]).stroke(pts[10:20], gap=0.035).stroke(pts[20:]).hand(pts[-1], 0.06)
    eng = make_engine()
    eng.run(f.frames)
    (st,) = done_strokes(eng)
    assert len(st.raw) == 30  # never released at 3.5 cm: one stroke


def test_marginal_opening_for_one_frame_does_not_split(make_engine):
    pts = line(30)
    f = Frames(palm=False).hand(pts[0], 0.07).stroke(pts[:15])
    f.hand(pts[15], 0.042)  # just over 4 cm for a single frame: jitter, not a release
    f.stroke(pts[16:]).hand(pts[-1], 0.07)
    eng = make_engine()
    eng.run(f.frames)
    (st,) = done_strokes(eng)
    assert len(st.raw) == 29  # the marginal frame itself is left out


def test_clear_release_and_repress_after_debounce_gives_two_strokes(make_engine):
    a, b = line(20), line(20, z=0.1)
    f = Frames(palm=False).hand(a[0], 0.07).stroke(a).hand(a[-1], 0.07)
    f.hand(b[0], 0.07).hand(b[0], 0.07).stroke(b).hand(b[-1], 0.07)
    eng = make_engine()
    eng.run(f.frames)
    assert len(done_strokes(eng)) == 2


def test_short_dropout_does_not_split_a_stroke(make_engine):
    pts = line(40)
    f = Frames().hand(pts[0], 0.07).stroke(pts[:20]).none(7).stroke(pts[27:]).hand(pts[-1], 0.07)  # 78 ms lost
    eng = make_engine()
    eng.run(f.frames)
    (st,) = done_strokes(eng)
    assert len(st.raw) == 33


def test_long_dropout_ends_the_stroke_at_its_last_good_point(make_engine):
    pts = line(40)
    f = Frames().hand(pts[0], 0.07).stroke(pts[:20]).none(15)  # 167 ms lost
    f.stroke(pts[35:]).hand(pts[-1], 0.07)
    eng = make_engine()
    ended = []
    eng.events.subscribe("sketch_end", ended.append)
    eng.run(f.frames)
    strokes = done_strokes(eng)
    assert len(strokes) == 2 and len(ended) == 2  # the loss ended the first; the hand came back pinching
    assert np.allclose(strokes[0].raw[-1], pts[19], atol=1e-6)
    assert np.allclose(strokes[1].raw[0], pts[35], atol=1e-6)


def test_nan_and_far_joints_are_dropped_like_a_dropout(make_engine):
    pts = line(40)
    f = Frames().hand(pts[0], 0.07).stroke(pts[:15])
    f.frame([Hand(thumb_tip=(math.nan, 0.3, 0.0), index_tip=tuple(pts[15]))])
    f.frame([Hand(thumb_tip=(1e6, 0.3, 0.0), index_tip=tuple(pts[16]))])
    f.frame([Hand(thumb_tip=tuple(pts[17]), index_tip=(0.0, math.inf, 0.0), palm=(math.nan, 0, 0))])
    f.stroke(pts[18:]).hand(pts[-1], 0.07)
    eng = make_engine()
    eng.run(f.frames)
    (st,) = done_strokes(eng)
    assert np.isfinite(st.points).all() and np.isfinite(st.raw).all()
    assert len(st.raw) == 37
    assert float(np.abs(st.points).max()) < 1.0


def test_teleporting_glitch_is_ignored(make_engine):
    pts = line(40)
    f = Frames().hand(pts[0], 0.07).stroke(pts[:20]).hand(pts[20] + [0.5, 0, 0], 0.01).stroke(pts[21:]).hand(pts[-1], 0.07)
    eng = make_engine()
    eng.run(f.frames)
    (st,) = done_strokes(eng)
    assert float(st.raw[:, 0].max()) <= 0.2 + 1e-6


def test_low_confidence_frames_do_not_toggle(make_engine):
    pts = line(40)
    f = Frames().hand(pts[0], 0.07).hand(pts[0], 0.01, conf=0.2).hand(pts[0], 0.07)  # no press at low conf
    f.stroke(pts[:20]).hand(pts[20], 0.09, conf=0.1).stroke(pts[21:]).hand(pts[-1], 0.07)  # no release either
    eng = make_engine()
    eng.run(f.frames)
    (st,) = done_strokes(eng)
    assert len(st.raw) == 39


def test_thresholds_scale_with_hand_size(make_engine):
    # a wrist->index knuckle of 11.25 cm (a big hand, scale 1.25) makes 3.5 cm a pinch
    pts = line(20)

    def big(p, gap):
        p = np.asarray(p)
        return Hand(thumb_tip=tuple(p - [gap / 2, 0, 0]), index_tip=tuple(p + [gap / 2, 0, 0]),
                    joints={"wrist": tuple(p + [0, 0, 0.1125]), "index_mcp": tuple(p)})

    f = Frames()
    f.frame([big(pts[0], 0.07)])
    for p in pts:
        f.frame([big(p, 0.035)])
    f.frame([big(pts[-1], 0.07)])
    eng = make_engine()
    eng.run(f.frames)
    assert len(done_strokes(eng)) == 1
    assert eng.session.pinch["right"].scale == pytest.approx(1.25)
    eng2 = make_engine()
    eng2.run(Frames(palm=False).hand(pts[0], 0.07).stroke(pts, gap=0.035).hand(pts[-1], 0.07).frames)
    assert done_strokes(eng2) == []  # an unscaled hand at 3.5 cm does not pinch


def test_only_the_drawing_hand_draws(make_engine):
    pts = line(30)
    left = Frames(side="left").hand(pts[0], 0.07).stroke(pts).hand(pts[-1], 0.07).frames
    eng = make_engine()
    eng.run(left)
    assert done_strokes(eng) == []
    assert eng.session.pinch["left"].released  # detected, just not drawn with
    eng2 = make_engine(drawing_hand="left")
    eng2.run(Frames(side="left").hand(pts[0], 0.07).stroke(pts).hand(pts[-1], 0.07).frames)
    (st,) = done_strokes(eng2)
    assert st.hand == "left"


def test_pinch_overrides_from_config(make_engine):
    pts = line(30)
    frames = Frames(palm=False).hand(pts[0], 0.07).stroke(pts, gap=0.045).hand(pts[-1], 0.09).frames
    eng = make_engine(pinch={"press_at": 0.05, "release_at": 0.06})
    eng.run(frames)
    assert len(done_strokes(eng)) == 1
    eng2 = make_engine(pinch={"bogus": 1})
    assert any("bogus" in m for m in eng2.session.messages)


def test_controller_trigger_is_a_pinch(make_engine):
    pts = line(30)
    f = Frames()

    def ctrl(p, trig):
        return [{"side": "right", "pose": [*map(float, p), 0.0, 0.0, 0.0, 1.0], "trigger": trig, "buttons": []}]

    f.frame(controllers=ctrl(pts[0], 0.0))
    for i, p in enumerate(pts):
        f.frame(controllers=ctrl(p, 0.9 if i != 12 else 0.45))  # 0.45: between release and press: held
    f.frame(controllers=ctrl(pts[-1], 0.1))
    f.frame(controllers=[{"side": "left", "pose": [0, 0, 0, 0, 0, 0, 1], "trigger": 1.0}])  # other side
    eng = make_engine()
    eng.run(f.frames)
    (st,) = done_strokes(eng)
    assert len(st.raw) == 30
    assert np.allclose(st.raw[5], pts[5], atol=1e-6)


def test_controller_with_bad_pose_is_ignored(make_engine):
    f = Frames()
    for p in line(20):
        f.frame(controllers=[{"side": "right", "pose": [math.nan] * 7, "trigger": 1.0},
                             {"side": "right", "pose": [0, 0, 0, 0, 0, 0, 0], "trigger": math.inf}, "junk"])
    eng = make_engine()
    eng.run(f.frames)
    assert done_strokes(eng) == []


def test_panel_press_on_pinch_start_is_not_drawing(make_engine):
    pts = line(30)
    f = Frames().hand(pts[0], 0.07).hand(pts[0], 0.01, press="undo").stroke(pts[1:]).hand(pts[-1], 0.07)
    eng = make_engine()
    eng.run(f.frames)
    assert done_strokes(eng) == []
    assert not any("too short" in m for m in eng.session.messages)


def test_panel_press_landing_just_after_a_short_pinch_discards_it_quietly(make_engine):
    p = np.array([0.3, 1.0, 0.0])
    f = Frames().hand(p, 0.07).hand(p, 0.01).hand(p, 0.01).hand(p, 0.01, press="redo").hand(p, 0.01).hand(p, 0.07)
    eng = make_engine()
    eng.run(f.frames)
    assert done_strokes(eng) == []
    assert not any("too short" in m for m in eng.session.messages)


def test_panel_press_mid_stroke_keeps_the_stroke_whole(make_engine):
    sc = SessionScript().generate([square()])
    pts = line(40, y=0.6)
    f = Frames()
    f.t = sc.t
    f.hand(pts[0], 0.07).stroke(pts[:20]).hand(pts[20], 0.01, press="undo").stroke(pts[21:]).hand(pts[-1], 0.07)
    eng = make_engine()
    eng.run(sc.frames + f.frames)
    assert eng.blocks() == []  # the undo applied: the block is gone
    strokes = [st for _, st in eng.strokes(states=("done",)) if st.raw[0][1] > 0.5]
    assert len(strokes) == 1 and len(strokes[0].raw) == 40


def test_generate_mid_stroke_ends_it_and_uses_it(make_engine):
    sq = square()
    f = Frames().hand(sq[0], 0.07).stroke(sq).hand(sq[-1], 0.01, press="generate").hand(sq[-1], 0.07).none(3)
    eng = make_engine()
    eng.run(f.frames)
    (e, p), = eng.blocks()
    assert p.block_type == "toybox"


def test_move_mode_pinch_near_no_widget_draws_nothing(make_engine):
    pts = line(30)
    f = Frames().frame(press="move").hand(pts[0], 0.07).stroke(pts).hand(pts[-1], 0.07)
    eng = make_engine()
    eng.run(f.frames)
    assert eng.strokes() == []


def test_events_fire_in_order(make_engine):
    sq = square()
    f = Frames().hand(sq[0], 0.07).stroke(sq).hand(sq[-1], 0.07)
    eng = make_engine()
    seen = []
    for name in ("sketch_begin", "sketching", "sketch_end", "sketch_closed"):
        eng.events.subscribe(name, lambda e, n=name: seen.append(n))
    eng.run(f.frames)
    assert seen[0] == "sketch_begin" and seen[-2:] == ["sketch_end", "sketch_closed"]
    assert seen.count("sketching") == len(sq) - 1


def test_replaying_the_same_frames_twice_gives_the_same_digest(make_engine):
    from buildingsketch.engine.bench.input import noisy_session, random_stroke

    rng = np.random.default_rng(5)
    frames, _ = noisy_session([random_stroke(rng) for _ in range(4)], rng)
    a, b = make_engine(), make_engine()
    a.run(frames)
    b.run(frames)
    assert a.digest() == b.digest()
    assert len(done_strokes(a)) == 4


def test_cancel_deletes_the_last_stroke(make_engine):
    a, b = line(20), line(20, z=0.1)
    f = Frames().hand(a[0], 0.07).stroke(a).hand(a[-1], 0.07).hand(b[0], 0.07).stroke(b).hand(b[-1], 0.07)
    f.hand(b[-1], 0.07, press="cancel")
    eng = make_engine()
    eng.run(f.frames)
    (st,) = done_strokes(eng)
    assert st.raw[0][2] == pytest.approx(0.0)


def test_frame_sanitizing_is_idempotent_and_thorough():
    from buildingsketch.systems.input import sanitize_frame

    f = InputFrame(t=1.0, hands=[
        Hand(side="right", thumb_tip=(0, 0.3, 0), index_tip=(0.01, 0.3, 0), confidence=0.4,
             joints={"wrist": (0, 0.2, 0.1), "bad": (math.nan, 0, 0)}),
        Hand(side="right", thumb_tip=(0, 0.3, 0), index_tip=(0.01, 0.3, 0), confidence=math.nan),
        Hand(side="left", thumb_tip=(0, 0.3, 0), index_tip=(0, 0.3, 0), palm=(0, 99.0, 0), confidence=7.0),
    ], head=(0, 1.6, 0, 0, 0, 0, 2.0), controllers=[
        {"side": "right", "pose": [0, 1, 0, 0, 0, 0, 1], "trigger": "x"},
        {"side": "up", "pose": None}, 5,
        {"side": "left", "pose": [0, 1, math.inf, 0, 0, 0, 1], "trigger": 2.0},
    ], mouse=[{"type": "move", "x": 1, "y": 2}, {"type": "move", "x": math.nan, "y": 0}, "junk"])
    sanitize_frame(f)
    rec = f.to_record()
    sanitize_frame(f)
    assert f.to_record() == rec
    right, left = f.hand("right"), f.hand("left")
    assert len(f.hands) == 2 and right.confidence == pytest.approx(0.4) and set(right.joints) == {"wrist"}
    assert left.palm is None and left.confidence == 1.0
    assert f.head == pytest.approx((0, 1.6, 0, 0, 0, 0, 1.0))
    assert [(c["side"], c["pose"] is None, c["trigger"]) for c in f.controllers] == [("right", False, 0.0), ("left", True, 1.0)]
    assert f.mouse == [{"type": "move", "x": 1, "y": 2}]
