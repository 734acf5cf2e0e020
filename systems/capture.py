"""Stroke capture: pinch samples become Stroke entities.

While the drawing hand pinches in Draw mode, each frame appends the pinch point to the open
stroke (`sketching`). On release the stroke is finished: too short strokes are dropped with
feedback, the rest become `done` strokes through an AddStroke command (so undo removes them).
"""
from __future__ import annotations

import esper
import numpy as np

from buildingsketch.components import Stroke
from buildingsketch.engine.commands import AddStroke
from buildingsketch.systems import System


def is_closed(points: np.ndarray, gap_ratio: float = 0.15) -> bool:
    """A loop whose end-to-start gap is small against its length."""
    if len(points) < 4:
        return False
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    length = float(seg.sum())
    return length > 0 and float(np.linalg.norm(points[-1] - points[0])) <= gap_ratio * length


class CaptureSystem(System):
    name = "capture"

    def process(self, dt: float) -> None:
        s = self.session
        hand = self.engine.config.drawing_hand
        while s.injected:
            pts, times = s.injected.pop(0)
            s.stroke_counter += 1
            stroke = Stroke(np.zeros((0, 3)), np.zeros(0), hand=hand, order=s.stroke_counter)
            stroke.samples = [(float(t), p, p) for t, p in zip(times, pts)]
            self.finish(esper.create_entity(stroke), stroke)
        st = s.pinch.get(hand)
        if st is None:
            return
        if s.active_stroke is not None:
            stroke = esper.component_for_entity(s.active_stroke, Stroke)
            if st.moved and st.pinched:
                stroke.samples.append((s.frame.t, st.point.copy(), st.raw.copy()))
                self.engine.events.emit("sketching", s.active_stroke)
            if not st.pinched or s.mode != "draw" or s.press == "generate":
                self.finish(s.active_stroke, stroke)
            return
        if st.started and s.mode == "draw":
            s.stroke_counter += 1
            stroke = Stroke(np.zeros((0, 3)), np.zeros(0), hand=hand, order=s.stroke_counter)
            stroke.samples.append((s.frame.t, st.point.copy(), st.raw.copy()))
            s.active_stroke = esper.create_entity(stroke)
            self.engine.events.emit("sketch_begin", s.active_stroke)

    def finish(self, entity: int, stroke: Stroke) -> None:
        s = self.session
        s.active_stroke = None
        times = np.array([x[0] for x in stroke.samples], dtype=np.float64)
        pts = np.array([x[1] for x in stroke.samples], dtype=np.float32).reshape(-1, 3)
        raw = np.array([x[2] for x in stroke.samples], dtype=np.float32).reshape(-1, 3)
        stroke.samples = []
        stroke.points, stroke.times, stroke.raw = pts, times, raw
        length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) if len(pts) > 1 else 0.0
        cfg = self.engine.config
        if len(pts) < cfg.min_stroke_points or length < cfg.min_stroke_length:
            stroke.state = "deleted"
            reason = f"stroke too short ({len(pts)} points, {length * 100:.1f} cm): dropped"
            s.say(reason)
            self.engine.events.emit("stroke_dropped", reason)
            return
        stroke.closed = is_closed(pts)
        self.engine.commands.push(AddStroke(entity))
        self.engine.events.emit("sketch_end", entity)
        if stroke.closed:
            self.engine.events.emit("sketch_closed", entity)
