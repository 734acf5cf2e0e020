"""Input system: makes the frame safe to use and applies control-panel presses.

Joints that are NaN, infinite or absurdly far away are dropped here (the hand is marked untracked
for this frame), so no later system ever sees them. Presses switch modes (the mode state
machine), cancel the last stroke, undo/redo; Generate is left in `session.press` for the
recognition system, which runs after stroke capture has closed any open stroke.
"""
from __future__ import annotations

import math

from buildingsketch.components import Appearance
from buildingsketch.engine.commands import DeleteStrokes, SetAppearance
from buildingsketch.systems import System

MAX_COORD = 10.0  # metres from the workspace origin; beyond is a tracking glitch


def _finite_near(v) -> bool:
    return v is not None and all(math.isfinite(c) and abs(c) <= MAX_COORD for c in v)


class InputSystem(System):
    name = "input"

    def process(self, dt: float) -> None:
        s = self.session
        frame = s.frame
        for h in frame.hands:
            if not (_finite_near(h.thumb_tip) and _finite_near(h.index_tip)):
                h.tracked = False
            if h.palm is not None and not _finite_near(h.palm):
                h.palm = None
            if not math.isfinite(h.confidence):
                h.confidence = 0.0
        s.press = frame.press
        if frame.appearance:
            self._appearance(frame.appearance)
        if frame.press is None:
            return
        if frame.press in ("draw", "move"):
            self.set_mode(frame.press)
        elif frame.press == "cancel":
            self.cancel()
        elif frame.press == "undo":
            self.engine.commands.undo()
        elif frame.press == "redo":
            self.engine.commands.redo()

    def set_mode(self, mode: str) -> None:
        s = self.session
        if s.mode != mode:
            old, s.mode = s.mode, mode
            self.engine.events.emit("mode_changed", old, mode)

    def cancel(self) -> None:
        """Cancel = delete the last stroke drawn since the last Generate."""
        s = self.session
        if not s.pending_strokes:
            s.say("cancel: no stroke to delete")
            return
        self.engine.commands.push(DeleteStrokes([s.pending_strokes[-1]]))

    def _appearance(self, change: dict) -> None:
        s = self.session
        merged = {**s.appearance.as_dict(), **{k: v for k, v in change.items() if k in ("floor_height", "window", "wall")}}
        try:
            new = Appearance(floor_height=float(merged["floor_height"]), window=str(merged["window"]), wall=str(merged["wall"]))
        except (TypeError, ValueError):
            s.say(f"ignored bad appearance change {change!r}")
            return
        if not (0.5 <= new.floor_height <= 20.0):
            s.say(f"ignored floor height {new.floor_height}: must be 0.5-20 m")
            return
        if new != s.appearance:
            self.engine.commands.push(SetAppearance(s.appearance, new))
