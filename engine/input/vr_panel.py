"""The VR control panel: geometry and pokes (pure numpy; no rendering, no engine state).

The basic panel floats just above the non-drawing hand's palm (or the non-drawing controller
when no hands are tracked) and faces the head, so it stays readable however the palm turns
(Leap gives the palm position but the Hand record carries no palm orientation). Panel frame:
`right` and `up` span the panel (up is world +y), `normal` points from the panel towards the
head; a point's panel coordinates are (u, v, d) with d > 0 in front.

Buttons are BUTTON_H high, in rows that all span the width of three BUTTON_W buttons (a few
cm, fingertip sized). The basic panel (the paper's Fig. 2c) on top, the appearance panel below it:
    draw     generate  move
    cancel   undo      redo
    brick  concrete  stucco  glass  wood        (wall material: wall:<name>)
    rect   arched    ribbon  none               (window type: window:<name>)
    floor-   floor+    apply                    (floor height -/+ FLOOR_STEP m; apply to the block)
Basic buttons and apply are presses; the others are appearance changes (`poke_action`).
A poke is the drawing hand's index fingertip (or the drawing controller) crossing the plane
from the front (d > 0 on the previous frame, d <= 0 now) inside a button's rectangle. After a
poke the panel is disarmed until the fingertip is back RELEASE in front, so a finger held
through the panel, or jittering around the plane, presses once. Coming from behind presses
nothing; a crossing outside every rectangle presses nothing.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import get_args

import numpy as np

from buildingsketch.engine.io.schemas import WINDOWS
from buildingsketch.engine.palette import WALL_LOOKS

BASIC = (("draw", "generate", "move"), ("cancel", "undo", "redo"))
APPEARANCE = (tuple(f"wall:{w}" for w in WALL_LOOKS), tuple(f"window:{w}" for w in get_args(WINDOWS)),
              ("floor:-", "floor:+", "apply"))
LAYOUT = BASIC + APPEARANCE
BUTTON_W, BUTTON_H, GAP = 0.04, 0.03, 0.006  # metres
SECTION_GAP = 0.012  # between the basic and the appearance rows
FLOOR_STEP, FLOOR_MIN, FLOOR_MAX = 0.5, 2.0, 8.0  # metres, real-world
ABOVE_PALM = 0.15  # panel centre above the palm: its bottom row clear of the fingers that hold it up
RELEASE = 0.015  # back this far in front before the next poke can press
MAX_JUMP = 0.10  # a fingertip moving further in one frame is a tracking jump, not a poke
HOVER = 0.03  # a fingertip this close in front highlights the button it would press


@dataclass
class PanelFrame:
    center: np.ndarray
    right: np.ndarray
    up: np.ndarray
    normal: np.ndarray

    def local(self, p) -> np.ndarray:
        """(u, v, d) of a world point in panel coordinates."""
        r = np.asarray(p, dtype=np.float64) - self.center
        return np.array([r @ self.right, r @ self.up, r @ self.normal])

    def world(self, u: float, v: float, d: float = 0.0) -> np.ndarray:
        return self.center + u * self.right + v * self.up + d * self.normal


def panel_frame(anchor, head_position) -> PanelFrame:
    """The panel above `anchor` (the palm), turned about the vertical to face `head_position`."""
    up = np.array([0.0, 1.0, 0.0])
    center = np.asarray(anchor, dtype=np.float64) + ABOVE_PALM * up
    n = np.zeros(3) if head_position is None else np.asarray(head_position, dtype=np.float64) - center
    n[1] = 0.0
    norm = float(np.linalg.norm(n))
    n = n / norm if norm > 1e-6 else np.array([0.0, 0.0, 1.0])  # no head: face +z
    return PanelFrame(center, np.cross(up, n), up, n)


def button_rects() -> dict[str, tuple[float, float, float, float]]:
    """name -> (u0, v0, u1, v1) in panel coordinates, the rows centred on the panel centre."""
    width = 3 * BUTTON_W + 2 * GAP
    height = len(LAYOUT) * BUTTON_H + (len(LAYOUT) - 1) * GAP + SECTION_GAP
    out = {}
    v1 = height / 2
    for r, row in enumerate(LAYOUT):
        if r == len(BASIC):
            v1 -= SECTION_GAP
        w = (width - (len(row) - 1) * GAP) / len(row)
        for c, name in enumerate(row):
            u0 = -width / 2 + c * (w + GAP)
            out[name] = (u0, v1 - BUTTON_H, u0 + w, v1)
        v1 -= BUTTON_H + GAP
    return out


def label(name: str) -> str:
    """What a button says: wall:brick -> brick, floor:+ -> floor+."""
    kind, _, value = name.partition(":")
    return (kind + value) if kind == "floor" else (value or kind)


def poke_action(name: str, floor_height: float) -> tuple[str | None, dict | None]:
    """A poked button -> (press, appearance change) for the InputFrame; `floor_height` is the
    current one, so floor-/floor+ step from it."""
    kind, _, value = name.partition(":")
    if kind == "wall" or kind == "window":
        return None, {kind: value}
    if kind == "floor":
        step = FLOOR_STEP if value == "+" else -FLOOR_STEP
        return None, {"floor_height": float(min(max(float(floor_height) + step, FLOOR_MIN), FLOOR_MAX))}
    return name, None


def button_at(u: float, v: float) -> str | None:
    for name, (u0, v0, u1, v1) in button_rects().items():
        if u0 <= u <= u1 and v0 <= v <= v1:
            return name
    return None


class PanelPoker:
    """`update(frame_or_None, fingertip_or_None)` per frame -> the poked button, or None."""

    def __init__(self):
        self._prev: np.ndarray | None = None  # last fingertip in panel coordinates
        self._armed = True
        self.hover: str | None = None  # the button under a fingertip about to poke (display only)

    def update(self, frame: PanelFrame | None, fingertip) -> str | None:
        if frame is None or fingertip is None or not np.isfinite(np.asarray(fingertip, dtype=np.float64)).all():
            self._prev = None  # lost: the next sighting starts a new approach
            self.hover = None
            return None
        cur = frame.local(fingertip)
        prev, self._prev = self._prev, cur
        self.hover = button_at(cur[0], cur[1]) if 0.0 < cur[2] <= HOVER else None
        if cur[2] > RELEASE:
            self._armed = True
        if prev is None or not self._armed or not (prev[2] > 0.0 >= cur[2]):
            return None
        if np.linalg.norm(cur - prev) > MAX_JUMP:
            return None
        # where the path crosses the plane, not where it ends up behind it
        k = prev[2] / (prev[2] - cur[2])
        hit = prev + k * (cur - prev)
        name = button_at(hit[0], hit[1])
        if name is not None:
            self._armed = False
        return name
