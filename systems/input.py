"""Input system: makes the frame safe to use and applies control-panel presses.

Joints that are NaN, infinite or absurdly far away are dropped here (the hand is marked untracked
for this frame), so no later system ever sees them; confidences and triggers are clamped to
[0, 1], poses (head, controllers) must be 7 finite numbers with a non-zero quaternion (normalised
here), and a second hand claiming the same side is dropped. Presses switch modes (the mode state
machine), cancel the last stroke, undo/redo; Generate is left in `session.press` for the
recognition system, which runs after stroke capture has closed any open stroke.
"""
from __future__ import annotations

import math

import esper

from buildingsketch.components import Appearance, Primitive
from buildingsketch.engine.commands import DeleteStrokes, SetAppearance
from buildingsketch.engine.input.frames import SIDES
from buildingsketch.systems import System

MAX_COORD = 10.0  # metres from the workspace origin; beyond is a tracking glitch


def _finite_near(v) -> bool:
    try:
        return v is not None and len(v) == 3 and all(math.isfinite(c) and abs(c) <= MAX_COORD for c in v)
    except TypeError:
        return False


def _clean_pose(v):
    """7 finite numbers, position near, quaternion normalised; anything else: None."""
    try:
        if v is None or len(v) != 7:
            return None
        q = [float(c) for c in v]
    except (TypeError, ValueError):
        return None
    if not all(math.isfinite(c) for c in q) or not all(abs(c) <= MAX_COORD for c in q[:3]):
        return None
    n = math.sqrt(sum(c * c for c in q[3:]))
    if n < 1e-6:
        return None
    if abs(n - 1.0) > 1e-9:  # leave normalised ones bit-identical (idempotent)
        q[3:] = [c / n for c in q[3:]]
    return tuple(q)


def _unit(x, default: float = 0.0) -> float:
    try:
        x = float(x)
    except (TypeError, ValueError):
        return default
    return min(max(x, 0.0), 1.0) if math.isfinite(x) else default


def sanitize_frame(frame) -> None:
    """Make a frame safe in place (idempotent: a frame list replayed twice stays the same)."""
    best: dict[str, object] = {}
    for h in frame.hands:
        if not (_finite_near(h.thumb_tip) and _finite_near(h.index_tip)):
            h.tracked = False
        if h.palm is not None and not _finite_near(h.palm):
            h.palm = None
        h.confidence = _unit(h.confidence)
        if h.joints and not all(_finite_near(v) for v in h.joints.values()):
            h.joints = {k: v for k, v in h.joints.items() if _finite_near(v)}
        if h.side not in SIDES:
            h.tracked = False
            continue
        # two hands claiming one side (a tracker's mix-up): keep the more confident tracked one
        cur = best.get(h.side)
        if cur is None or (h.tracked, h.confidence) > (cur.tracked, cur.confidence):
            best[h.side] = h
    if len(frame.hands) > len(best):
        frame.hands = [h for h in frame.hands if best.get(h.side) is h]
    frame.head = _clean_pose(frame.head)
    ctrls = []
    for c in frame.controllers:
        if not isinstance(c, dict) or c.get("side") not in SIDES:
            continue
        c = dict(c)
        c["pose"] = _clean_pose(c.get("pose"))
        c["trigger"] = _unit(c.get("trigger"))
        ctrls.append(c)
    frame.controllers = ctrls
    if frame.mouse:
        frame.mouse = [m for m in frame.mouse if isinstance(m, dict)
                       and all(isinstance(m.get(k), (int, float)) and math.isfinite(m.get(k)) for k in ("x", "y"))]


class InputSystem(System):
    name = "input"

    def process(self, dt: float) -> None:
        s = self.session
        frame = s.frame
        sanitize_frame(frame)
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
        elif frame.press == "apply":
            self.apply(frame.target)

    def set_mode(self, mode: str) -> None:
        s = self.session
        if s.mode != mode:
            old, s.mode = s.mode, mode
            self.engine.events.emit("mode_changed", old, mode)

    def cancel(self) -> None:
        """Cancel = delete the last stroke drawn since the last Generate. While a stroke is
        open, that stroke is the last one: the capture system drops it."""
        s = self.session
        if s.active_stroke is not None:
            return
        if not s.pending_strokes:
            s.say("cancel: no stroke to delete")
            return
        self.engine.commands.push(DeleteStrokes([s.pending_strokes[-1]]))

    def apply(self, target: int | None) -> None:
        """Apply (appearance panel): restyle the frame's target block, or the newest alive one,
        with the session's appearance; the generation system makes it one undoable command."""
        s = self.session
        alive = [b for b in s.blocks if esper.component_for_entity(b, Primitive).alive]
        if target is None:
            target = alive[-1] if alive else None
        if target is None or target not in alive:
            s.say("apply: no block to restyle" if target is None else f"apply: block {target} is gone")
            return
        s.restyle_requests.append((target, Appearance(**s.appearance.as_dict()), s.entry_counter))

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
