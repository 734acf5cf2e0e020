"""Synthetic hand-frame sessions: strokes -> the InputFrames a hand drawing them would give.

Used by the bundled demo session, the benchmarks and the tests. The hand pinches (thumb and
index tips `pinch_gap` apart around the stroke point), moves along the stroke one point per
frame, opens (`open_gap`), and moves to the next stroke; `press` frames go in between.
"""
from __future__ import annotations

from typing import Iterable

import numpy as np

from buildingsketch.engine.input.frames import Hand, InputFrame


class SessionScript:
    """Builds a frame list: `draw(points)`, `press(name)`, `idle(n)`, then `.frames`."""

    def __init__(self, hz: float = 90.0, side: str = "right", pinch_gap: float = 0.01, open_gap: float = 0.07,
                 settle: int = 12):
        self.dt = 1.0 / hz
        self.settle = settle
        self.t = 0.0
        self.side = side
        self.pinch_gap = pinch_gap
        self.open_gap = open_gap
        self.frames: list[InputFrame] = []
        self._last = np.array([0.0, 0.3, 0.0])

    @classmethod
    def continuing(cls, engine, hand_at=None, **kw) -> "SessionScript":
        """A script whose frames follow the engine's last one in time, the open hand resting at
        `hand_at` (default: where a new script's hand rests)."""
        sc = cls(**kw)
        frame = engine.session.frame
        sc.t = frame.t if frame is not None else 0.0
        if hand_at is not None:
            sc._last = np.asarray(hand_at, dtype=np.float64)
        return sc

    def _hand(self, p, gap: float) -> Hand:
        p = np.asarray(p, dtype=np.float64)
        off = np.array([gap / 2.0, 0.0, 0.0])
        return Hand(side=self.side, thumb_tip=tuple(p - off), index_tip=tuple(p + off), palm=tuple(p + [0, 0.05, 0.05]))

    def frame(self, hands=(), press=None, appearance=None) -> InputFrame:
        self.t = round(self.t + self.dt, 9)
        f = InputFrame(t=self.t, hands=list(hands), press=press, appearance=appearance)
        self.frames.append(f)
        return f

    def idle(self, n: int = 1) -> "SessionScript":
        for _ in range(n):
            self.frame([self._hand(self._last, self.open_gap)])
        return self

    def draw(self, points: Iterable) -> "SessionScript":
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        self.frame([self._hand(pts[0], self.open_gap)])
        for p in pts:
            self.frame([self._hand(p, self.pinch_gap)])
        self._last = pts[-1]
        self.frame([self._hand(pts[-1], self.open_gap)])
        return self

    def press(self, name: str, appearance=None) -> "SessionScript":
        self.frame([self._hand(self._last, self.open_gap)], press=name, appearance=appearance)
        return self

    def generate(self, strokes, appearance=None) -> "SessionScript":
        if appearance:
            self.frame([self._hand(self._last, self.open_gap)], appearance=appearance)
        for s in strokes:
            self.draw(s)
            self.idle(3)
        self.press("generate")
        self.idle(self.settle)  # the block lands generation_latency_frames after the press
        return self
