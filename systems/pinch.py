"""Pinch detection: thumb-index tip distance with hysteresis, tolerant of short dropouts.

Press below `press_at`, release above `release_at` (Ultraleap's own detector: 3 cm / 4 cm).
A tracking loss shorter than `max_dropout` seconds keeps the pinch (the stroke is not split);
a longer one releases it at the last good point. Low-confidence frames never toggle the pinch.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from buildingsketch.systems import System

DEFAULTS = {"press_at": 0.03, "release_at": 0.04, "max_dropout": 0.1, "min_confidence": 0.5}


@dataclass
class PinchState:
    pinched: bool = False
    point: np.ndarray | None = None  # pinch point (midpoint of the tips)
    raw: np.ndarray | None = None
    last_seen: float | None = None  # time of the last good frame
    started: bool = False  # this frame
    released: bool = False  # this frame
    moved: bool = False  # a new point this frame


class PinchSystem(System):
    name = "pinch"

    def __init__(self, engine):
        super().__init__(engine)
        self.params = {**DEFAULTS, **engine.config.pinch}

    def process(self, dt: float) -> None:
        s = self.session
        t = s.frame.t
        for side in ("left", "right"):
            st = s.pinch.get(side)
            if st is None:
                st = s.pinch[side] = PinchState()
            st.started = st.released = st.moved = False
            h = s.frame.hand(side)
            if h is None or not h.usable():
                if st.pinched and st.last_seen is not None and t - st.last_seen > self.params["max_dropout"]:
                    st.pinched, st.released = False, True
                continue
            thumb = np.asarray(h.thumb_tip)
            index = np.asarray(h.index_tip)
            d = float(np.linalg.norm(thumb - index))
            point = (thumb + index) / 2.0
            st.last_seen = t
            if h.confidence >= self.params["min_confidence"]:
                if not st.pinched and d < self.params["press_at"]:
                    st.pinched, st.started = True, True
                elif st.pinched and d > self.params["release_at"]:
                    st.pinched, st.released = False, True
                    continue  # the release frame's point is already apart: not part of the stroke
            if st.pinched:
                st.point, st.raw, st.moved = point, point, True
