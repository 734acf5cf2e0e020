"""Pinch detection: thumb-index tip distance with hysteresis, debounce and a 1€-filtered point.

Per hand, every frame:
  * Press below `press_at`, release above `release_at` (Ultraleap's own detector: 3 cm / 4 cm),
    both scaled by the hand's size when the frame allows measuring it (a rigid wrist->index
    knuckle length in `Hand.joints`, else the open-hand palm->index-tip distance), clamped to
    [scale_min, scale_max].
  * Debounce: a crossing that is only marginal (within `margin` of the threshold) must hold for
    `confirm_frames` frames; a clear one acts at once. After a release no new press is taken for
    `debounce` seconds.
  * The pinch point (tip midpoint) is smoothed by a 1€ filter (`filter_*`) that restarts at every
    press; `raw` is the unfiltered midpoint. The filter applies in the modes of `filter_modes`
    (Draw); in Move mode widgets follow the raw point 1:1, so a dragged block ends exactly where
    the hand lets go.
  * Tracking loss (no hand, untracked, NaN joints removed by the input system, confidence below
    `min_confidence`, anatomically impossible tips, or a jump faster than `max_speed`) never
    toggles the pinch. A loss shorter than `max_dropout` seconds keeps the pinch (the stroke is not
    split); a longer one releases it, so the stroke ends at its last good point.
  * A VR controller of the same side works as a pinch too: trigger above `trigger_press` presses,
    below `trigger_release` releases; the point is the controller's position (+ `controller_tip`,
    metres in the controller's frame).
Overrides come from `Config.pinch` (same keys as DEFAULTS). State lives in `session.pinch[side]`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from buildingsketch.engine.input.filters import OneEuroFilter
from buildingsketch.systems import System

DEFAULTS = {
    "press_at": 0.03, "release_at": 0.04,
    "scale_by_hand": True, "hand_ref": 0.095, "wrist_knuckle_ref": 0.09, "scale_min": 0.8, "scale_max": 1.25,
    "margin": 0.2, "confirm_frames": 2, "debounce": 0.05,
    "max_dropout": 0.1, "min_confidence": 0.5, "max_speed": 6.0, "max_tip_gap": 0.2, "max_palm_reach": 0.3,
    "filter": True, "filter_modes": ("draw",), "filter_min_cutoff": 4.0, "filter_beta": 30.0, "filter_d_cutoff": 8.0,
    "trigger_press": 0.5, "trigger_release": 0.4, "controller_tip": (0.0, 0.0, 0.0),
}


@dataclass
class PinchState:
    pinched: bool = False
    point: np.ndarray | None = None  # pinch point (filtered midpoint of the tips)
    raw: np.ndarray | None = None  # unfiltered midpoint
    last_seen: float | None = None  # time of the last good frame
    started: bool = False  # this frame
    released: bool = False  # this frame
    moved: bool = False  # a new point this frame
    source: str | None = None  # "hand" or "controller" while pinched
    distance: float | None = None  # tip distance of the last good hand frame (m)
    scale: float = 1.0  # hand-size factor applied to the thresholds
    hand_size: float | None = None  # decaying max of palm->index-tip distance (m)
    pending: int = 0  # frames a marginal crossing has held
    released_at: float | None = None
    lost: int = 0  # consecutive frames without good data while pinched
    filter: OneEuroFilter = field(default_factory=OneEuroFilter, repr=False)


def _quat_rotate(q, v) -> np.ndarray:
    x, y, z, w = q
    u = np.array([x, y, z])
    v = np.asarray(v, dtype=np.float64)
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def _finite(v) -> bool:
    return v is not None and all(math.isfinite(float(c)) for c in v)


class PinchSystem(System):
    name = "pinch"

    def __init__(self, engine):
        super().__init__(engine)
        overrides = dict(engine.config.pinch or {})
        unknown = sorted(set(overrides) - set(DEFAULTS))
        if unknown:
            engine.session.say(f"pinch: ignored unknown setting(s) {', '.join(unknown)}")
        self.params = {**DEFAULTS, **{k: v for k, v in overrides.items() if k in DEFAULTS}}
        p = self.params
        if not (0 < p["press_at"] < p["release_at"]):
            engine.session.say(f"pinch: press_at {p['press_at']} must be below release_at {p['release_at']}; using 0.03/0.04")
            p["press_at"], p["release_at"] = DEFAULTS["press_at"], DEFAULTS["release_at"]

    def _new_state(self) -> PinchState:
        p = self.params
        return PinchState(filter=OneEuroFilter(p["filter_min_cutoff"], p["filter_beta"], p["filter_d_cutoff"]))

    def process(self, dt: float) -> None:
        s = self.session
        t = s.frame.t
        for side in ("left", "right"):
            st = s.pinch.get(side)
            if st is None:
                st = s.pinch[side] = self._new_state()
            st.started = st.released = st.moved = False
            ctrl = self._controller(side)
            if st.pinched and st.source == "controller":
                self._controller_pinched(st, ctrl, t)
                continue
            if not st.pinched and ctrl is not None and float(ctrl.get("trigger") or 0.0) > self.params["trigger_press"]:
                if self._debounced(st, t):
                    self._press(st, t, self._controller_point(ctrl), "controller")
                    continue
            self._hand(st, s.frame.hand(side), t)

    # -- controllers ---------------------------------------------------------------------------
    def _controller(self, side: str) -> dict | None:
        for c in self.session.frame.controllers:
            if isinstance(c, dict) and c.get("side") == side and c.get("pose") is not None:
                return c
        return None

    def _controller_point(self, ctrl: dict) -> np.ndarray:
        pose = [float(v) for v in ctrl["pose"]]
        return np.asarray(pose[:3]) + _quat_rotate(pose[3:7], self.params["controller_tip"])

    def _controller_pinched(self, st: PinchState, ctrl: dict | None, t: float) -> None:
        if ctrl is None:
            self._lost(st, t)
            return
        if float(ctrl.get("trigger") or 0.0) < self.params["trigger_release"]:
            self._release(st, t)
            return
        self._move(st, t, self._controller_point(ctrl))

    # -- hands ---------------------------------------------------------------------------------
    def _hand(self, st: PinchState, h, t: float) -> None:
        p = self.params
        if h is None or not h.usable() or h.confidence < p["min_confidence"]:
            self._lost(st, t)
            return
        thumb = np.asarray(h.thumb_tip, dtype=np.float64)
        index = np.asarray(h.index_tip, dtype=np.float64)
        d = float(np.linalg.norm(thumb - index))
        point = (thumb + index) / 2.0
        palm = np.asarray(h.palm, dtype=np.float64) if _finite(h.palm) else None
        if d > p["max_tip_gap"] or (palm is not None and max(np.linalg.norm(thumb - palm), np.linalg.norm(index - palm)) > p["max_palm_reach"]):
            self._lost(st, t)  # not a hand: a tracking glitch
            return
        if st.pinched and st.raw is not None and st.last_seen is not None:
            if np.linalg.norm(point - st.raw) > p["max_speed"] * max(t - st.last_seen, 1e-3) + 0.01:
                self._lost(st, t)  # a jump no hand makes
                return
        self._measure(st, h, palm, index, t)
        st.distance, st.last_seen, st.lost = d, t, 0
        press_at, release_at = p["press_at"] * st.scale, p["release_at"] * st.scale
        if not st.pinched:
            st.raw = point
            if d < press_at:
                clear = d < press_at * (1.0 - p["margin"])
                st.pending += 1
                if (clear or st.pending >= p["confirm_frames"]) and self._debounced(st, t):
                    self._press(st, t, point, "hand")
            else:
                st.pending = 0
            return
        if d > release_at:
            clear = d > release_at * (1.0 + p["margin"])
            st.pending += 1
            if clear or st.pending >= p["confirm_frames"]:
                self._release(st, t)
            return  # an opening frame's point is already apart: not part of the stroke
        st.pending = 0
        self._move(st, t, point)

    def _measure(self, st: PinchState, h, palm, index, t: float) -> None:
        p = self.params
        if not p["scale_by_hand"]:
            st.scale = 1.0
            return
        wrist, knuckle = h.joints.get("wrist"), h.joints.get("index_mcp")
        if _finite(wrist) and _finite(knuckle):
            size = float(np.linalg.norm(np.asarray(wrist) - np.asarray(knuckle)))
            st.scale = float(np.clip(size / p["wrist_knuckle_ref"], p["scale_min"], p["scale_max"]))
            return
        if palm is None:
            return
        reach = float(np.linalg.norm(index - palm))
        if st.hand_size is None:
            st.hand_size = reach
        elif not st.pinched:
            decay = math.exp(-max(t - (st.last_seen or t), 0.0) / 30.0)  # forgets over ~30 s
            st.hand_size = max(st.hand_size * decay, reach)
        st.scale = float(np.clip(st.hand_size / p["hand_ref"], p["scale_min"], p["scale_max"]))

    # -- transitions ---------------------------------------------------------------------------
    def _debounced(self, st: PinchState, t: float) -> bool:
        return st.released_at is None or t - st.released_at >= self.params["debounce"]

    def _press(self, st: PinchState, t: float, point: np.ndarray, source: str) -> None:
        st.pinched, st.started, st.source, st.pending, st.lost = True, True, source, 0, 0
        st.filter.reset()
        st.last_seen = t
        self._move(st, t, point)

    def _move(self, st: PinchState, t: float, point: np.ndarray) -> None:
        st.raw = np.asarray(point, dtype=np.float64)
        filtered = st.filter(t, st.raw)  # always fed, so a mode switch mid-pinch does not jump
        use = self.params["filter"] and self.session.mode in self.params["filter_modes"]
        st.point = filtered if use else st.raw.copy()
        st.moved, st.last_seen, st.lost = True, t, 0

    def _release(self, st: PinchState, t: float) -> None:
        st.pinched, st.released, st.source, st.pending = False, True, None, 0
        st.released_at = t

    def _lost(self, st: PinchState, t: float) -> None:
        st.pending = 0
        if not st.pinched:
            return
        st.lost += 1
        if st.last_seen is not None and t - st.last_seen > self.params["max_dropout"]:
            self._release(st, t)
