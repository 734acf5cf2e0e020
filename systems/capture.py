"""Stroke capture: pinch samples become Stroke entities, through the stroke pipeline.

While the drawing hand pinches in Draw mode, each frame appends the (filtered) pinch point to the
open stroke (`sketch_begin`, then `sketching` per frame). On release the stroke is finished: its
samples go through the configured `Pipeline` (engine/input/pipeline.py; `Config.pipeline`) into
`Stroke.points`, the unfiltered samples stay in `Stroke.raw`. Too-short strokes are dropped with
feedback (`stroke_dropped`); a scribble over strokes or blocks deletes them (one undoable command)
and is not kept; the rest become `done` strokes through an AddStroke command (`sketch_end`, and
`sketch_closed` for loops). Strokes handed in whole (`session.injected`) take the same path.

Panel presses: a pinch that starts on a frame with a panel press (or within `press_guard`
seconds after one) is the press itself, not drawing. A press arriving while a stroke is still
shorter than `min_stroke_length` means the pinch was on the panel: that stroke is discarded
quietly. Longer strokes carry on (the other hand pressed); Generate and Move end them.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import esper
import numpy as np

from buildingsketch.components import Primitive, Stroke, Transform
from buildingsketch.engine.commands import AddStroke, Command, DeleteBlock, DeleteStrokes
from buildingsketch.engine.input.pipeline import DEFAULTS as PIPELINE_DEFAULTS
from buildingsketch.engine.input.pipeline import Pipeline, path_length, scribble_info
from buildingsketch.engine.placement import placed_footprint, placed_levels
from buildingsketch.systems import System

CAPTURE_DEFAULTS = {"scribble": True, "scribble_params": {}, "scribble_margin": 0.01, "press_guard": 0.015}


def is_closed(points: np.ndarray, gap_ratio: float = 0.15) -> bool:
    """A loop whose end-to-start gap is small against its length."""
    if len(points) < 4:
        return False
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    length = float(seg.sum())
    return length > 0 and float(np.linalg.norm(points[-1] - points[0])) <= gap_ratio * length


def _near_polygon(xz: np.ndarray, poly: np.ndarray, margin: float) -> np.ndarray:
    """Which (N, 2) points lie inside a polygon or within `margin` of its outline."""
    poly = np.asarray(poly, dtype=np.float64).reshape(-1, 2)
    if len(poly) < 3:
        return np.zeros(len(xz), dtype=bool)
    x, z = xz[:, 0:1], xz[:, 1:2]
    a, b = poly, np.roll(poly, -1, axis=0)
    cross = ((a[:, 1] <= z) & (b[:, 1] > z)) | ((b[:, 1] <= z) & (a[:, 1] > z))
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = a[:, 0] + (z - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    inside = (np.sum(cross & (x < xi), axis=1) % 2) == 1
    ab = b - a
    L2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18)
    ap = xz[:, None, :] - a[None, :, :]
    u = np.clip(np.einsum("nij,ij->ni", ap, ab) / L2, 0.0, 1.0)
    d = np.linalg.norm(ap - u[..., None] * ab[None], axis=2).min(axis=1)
    return inside | (d <= margin)


@dataclass
class ScribbleDelete(Command):
    """One scribble: the strokes and blocks it covers, deleted (and restored) together."""

    strokes: list[int]
    blocks: list[int]
    name: str = "scribble delete"
    _parts: list[Command] = field(default_factory=list)

    def do(self, engine):
        if not self._parts:
            self._parts = ([DeleteStrokes(list(self.strokes))] if self.strokes else []) + [DeleteBlock(b) for b in self.blocks]
        for c in self._parts:
            c.do(engine)

    def undo(self, engine):
        for c in reversed(self._parts):
            c.undo(engine)


class CaptureSystem(System):
    name = "capture"

    def __init__(self, engine):
        super().__init__(engine)
        cfg = dict(engine.config.pipeline or {})
        self.options = {**CAPTURE_DEFAULTS, **{k: v for k, v in cfg.items() if k in CAPTURE_DEFAULTS}}
        unknown = sorted(set(cfg) - set(CAPTURE_DEFAULTS) - set(PIPELINE_DEFAULTS))
        if unknown:
            engine.session.say(f"pipeline: ignored unknown setting(s) {', '.join(unknown)}")
        try:
            self.pipeline = Pipeline(**{k: v for k, v in cfg.items() if k in PIPELINE_DEFAULTS})
        except ValueError as e:
            engine.session.say(f"pipeline: {e}; using the defaults")
            self.pipeline = Pipeline()
        self._suppressed = False  # the current pinch is a panel press
        self._last_press: float | None = None

    def process(self, dt: float) -> None:
        s = self.session
        hand = self.engine.config.drawing_hand
        while s.injected:
            pts, times = s.injected.pop(0)
            s.stroke_counter += 1
            stroke = Stroke(np.zeros((0, 3)), np.zeros(0), hand=hand, order=s.stroke_counter)
            stroke.samples = [(float(t), p, p) for t, p in zip(times, pts)]
            self.finish(esper.create_entity(stroke), stroke)
        t = s.frame.t
        if s.press is not None:
            self._last_press = t
        st = s.pinch.get(hand)
        if st is None:
            return
        if s.active_stroke is not None:
            stroke = esper.component_for_entity(s.active_stroke, Stroke)
            if st.moved and st.pinched:
                stroke.samples.append((t, st.point.copy(), st.raw.copy()))
                self.engine.events.emit("sketching", s.active_stroke)
            if s.press == "cancel" or (s.press is not None and s.press != "generate" and self._short(stroke)):
                # Cancel while drawing drops the open stroke; a short one was the panel press
                self._discard(s.active_stroke, stroke)
                self._suppressed = st.pinched
                return
            if not st.pinched or s.mode != "draw" or s.press == "generate":
                self.finish(s.active_stroke, stroke)
            return
        if self._suppressed:
            self._suppressed = st.pinched and not st.started
            if self._suppressed:
                return
        if st.started and s.mode == "draw":
            if self._last_press is not None and t - self._last_press <= self.options["press_guard"]:
                self._suppressed = True  # pinching a panel button is not drawing
                return
            s.stroke_counter += 1
            stroke = Stroke(np.zeros((0, 3)), np.zeros(0), hand=hand, order=s.stroke_counter)
            stroke.samples.append((t, st.point.copy(), st.raw.copy()))
            s.active_stroke = esper.create_entity(stroke)
            self.engine.events.emit("sketch_begin", s.active_stroke)

    def finish_open(self) -> None:
        """End the open stroke, if any (the session ends while the hand still pinches)."""
        s = self.session
        if s.active_stroke is not None:
            self.finish(s.active_stroke, esper.component_for_entity(s.active_stroke, Stroke))

    def _short(self, stroke: Stroke) -> bool:
        pts = np.array([x[1] for x in stroke.samples], dtype=np.float64).reshape(-1, 3)
        return path_length(pts) < self.engine.config.min_stroke_length

    def _discard(self, entity: int, stroke: Stroke) -> None:
        self.session.active_stroke = None
        stroke.samples = []
        stroke.state = "deleted"

    def finish(self, entity: int, stroke: Stroke) -> None:
        s = self.session
        s.active_stroke = None
        n = len(stroke.samples)
        times = np.array([x[0] for x in stroke.samples], dtype=np.float64)
        pts = np.array([x[1] for x in stroke.samples], dtype=np.float64).reshape(-1, 3)
        raw = np.array([x[2] for x in stroke.samples], dtype=np.float32).reshape(-1, 3)
        stroke.samples = []
        if n:
            ppts, ptimes = self.pipeline(pts, times)
        else:
            ppts, ptimes = pts, times
        stroke.points = np.asarray(ppts, dtype=np.float32).reshape(-1, 3)
        stroke.times = np.asarray(ptimes, dtype=np.float64)
        stroke.raw = raw
        length = path_length(stroke.points)
        cfg = self.engine.config
        if n < cfg.min_stroke_points or length < cfg.min_stroke_length:
            stroke.state = "deleted"
            reason = f"stroke too short ({n} points, {length * 100:.1f} cm): dropped"
            s.say(reason)
            self.engine.events.emit("stroke_dropped", reason)
            return
        if self.options["scribble"] and self._scribble(entity, stroke):
            return
        stroke.closed = is_closed(stroke.points)
        self.engine.commands.push(AddStroke(entity))
        self.engine.events.emit("sketch_end", entity)
        if stroke.closed:
            self.engine.events.emit("sketch_closed", entity)

    # -- scribble ------------------------------------------------------------------------------
    def _scribble(self, entity: int, stroke: Stroke) -> bool:
        """Delete what a scribble covers; False (keep the stroke) if it is none or covers nothing."""
        params = self.options["scribble_params"] or {}
        info = scribble_info(stroke.points, params)
        if info is None or not info.is_scribble(params):
            return False
        strokes, blocks = self.covered(stroke.points)
        if not strokes and not blocks:
            return False
        stroke.state = "deleted"
        self.engine.commands.push(ScribbleDelete(strokes, blocks))
        reason = f"scribble: deleted {len(strokes)} stroke(s) and {len(blocks)} block(s)"
        self.session.say(reason)
        self.engine.events.emit("stroke_dropped", reason)
        return True

    def covered(self, scribble: np.ndarray) -> tuple[list[int], list[int]]:
        """Pending strokes passing within `scribble_margin` of the scribble's ink, and alive blocks
        holding at least half of the scribble's points (within the margin)."""
        s = self.session
        m = float(self.options["scribble_margin"])
        sc = np.asarray(scribble, dtype=np.float64).reshape(-1, 3)
        lo, hi = sc.min(axis=0) - m, sc.max(axis=0) + m
        strokes = []
        for e in s.pending_strokes:
            pts = esper.component_for_entity(e, Stroke).points.astype(np.float64)
            box = pts[np.all((pts >= lo) & (pts <= hi), axis=1)]
            if not len(box):
                continue
            d = np.linalg.norm(box[:, None, :] - sc[None, :, :], axis=2).min(axis=1)
            if int(np.sum(d <= m)) >= min(3, len(pts)):
                strokes.append(e)
        blocks = []
        for e in s.blocks:
            p = esper.component_for_entity(e, Primitive)
            if not p.alive:
                continue
            tr = esper.component_for_entity(e, Transform)
            base, top = placed_levels(p, tr)
            inside = _near_polygon(sc[:, [0, 2]], placed_footprint(p, tr), m)
            inside &= (sc[:, 1] >= base - m) & (sc[:, 1] <= top + m)
            if inside.mean() >= 0.5:
                blocks.append(e)
        return strokes, blocks
