"""The one input frame every device adapter produces, and its plain-data form for recordings.

An InputFrame is what the engine consumes per tick. Its `to_record()` form is plain msgpack data
(lists of floats, strings, None) built in a fixed key order, so identical frames pack to identical
bytes; `from_record()` validates and never trusts the input.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

PRESSES = ("draw", "generate", "move", "cancel", "undo", "redo", "apply")  # apply: the appearance panel
SIDES = ("left", "right")
JOINT_KEYS = ("thumb_tip", "index_tip", "palm")


class FrameError(ValueError):
    """A frame record is malformed (wrong types, bad press name, ...)."""


def _vec3(v, what: str) -> tuple[float, float, float] | None:
    if v is None:
        return None
    if not isinstance(v, (list, tuple)) or len(v) != 3:
        raise FrameError(f"{what} must be a list of 3 numbers")
    out = []
    for x in v:
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise FrameError(f"{what} must be a list of 3 numbers")
        out.append(float(x))
    return (out[0], out[1], out[2])


def _pose(v, what: str) -> tuple[float, ...] | None:
    """A pose is 7 numbers: position x, y, z and quaternion x, y, z, w."""
    if v is None:
        return None
    if not isinstance(v, (list, tuple)) or len(v) != 7:
        raise FrameError(f"{what} must be 7 numbers (position, quaternion xyzw)")
    try:
        return tuple(float(x) for x in v)
    except (TypeError, ValueError):
        raise FrameError(f"{what} must be 7 numbers") from None


@dataclass
class Hand:
    side: str = "right"
    tracked: bool = True
    thumb_tip: tuple[float, float, float] | None = None
    index_tip: tuple[float, float, float] | None = None
    palm: tuple[float, float, float] | None = None
    confidence: float = 1.0
    joints: dict[str, tuple[float, float, float]] = field(default_factory=dict)  # other joints by name

    def usable(self) -> bool:
        """Tracked, with finite thumb and index tips."""
        if not self.tracked or self.thumb_tip is None or self.index_tip is None:
            return False
        return all(math.isfinite(c) for c in (*self.thumb_tip, *self.index_tip))

    def to_record(self) -> dict[str, Any]:
        d: dict[str, Any] = {"side": self.side, "tracked": self.tracked,
                             "thumb_tip": _lst(self.thumb_tip), "index_tip": _lst(self.index_tip),
                             "palm": _lst(self.palm), "confidence": float(self.confidence)}
        if self.joints:
            d["joints"] = {k: list(self.joints[k]) for k in sorted(self.joints)}
        return d

    @classmethod
    def from_record(cls, d: Any) -> "Hand":
        if not isinstance(d, dict):
            raise FrameError("a hand must be an object")
        side = d.get("side", "right")
        if side not in SIDES:
            raise FrameError(f"hand side {side!r} is not 'left' or 'right'")
        conf = d.get("confidence", 1.0)
        if isinstance(conf, bool) or not isinstance(conf, (int, float)):
            raise FrameError("confidence must be a number")
        joints_in = d.get("joints") or {}
        if not isinstance(joints_in, dict):
            raise FrameError("joints must be an object")
        joints = {str(k): _vec3(v, f"joint {k}") for k, v in joints_in.items()}
        return cls(side=side, tracked=bool(d.get("tracked", True)),
                   thumb_tip=_vec3(d.get("thumb_tip"), "thumb_tip"),
                   index_tip=_vec3(d.get("index_tip"), "index_tip"),
                   palm=_vec3(d.get("palm"), "palm"), confidence=float(conf), joints=joints)


def _lst(v):
    return None if v is None else [float(x) for x in v]


@dataclass
class InputFrame:
    """One tick of input. `t` is simulation time in seconds (the only clock the engine uses)."""

    t: float
    hands: list[Hand] = field(default_factory=list)
    press: str | None = None  # a control-panel button pressed on this frame
    head: tuple[float, ...] | None = None  # pose: x, y, z, qx, qy, qz, qw
    controllers: list[dict[str, Any]] = field(default_factory=list)  # {"side", "pose", "trigger", "buttons"}
    mouse: list[dict[str, Any]] = field(default_factory=list)  # {"type": down|move|up, "x", "y", "button"}
    keys: list[str] = field(default_factory=list)
    appearance: dict[str, Any] | None = None  # appearance panel change on this frame
    target: int | None = None  # the block an "apply" press restyles (the app's selection)

    def hand(self, side: str) -> Hand | None:
        for h in self.hands:
            if h.side == side:
                return h
        return None

    def to_record(self) -> dict[str, Any]:
        d: dict[str, Any] = {"t": float(self.t), "hands": [h.to_record() for h in self.hands],
                             "press": self.press}
        if self.head is not None:
            d["head"] = list(self.head)
        if self.controllers:
            d["controllers"] = self.controllers
        if self.mouse:
            d["mouse"] = self.mouse
        if self.keys:
            d["keys"] = list(self.keys)
        if self.appearance:
            d["appearance"] = dict(self.appearance)
        if self.target is not None:
            d["target"] = int(self.target)
        return d

    @classmethod
    def from_record(cls, d: Any) -> "InputFrame":
        if not isinstance(d, dict):
            raise FrameError("a frame must be an object")
        t = d.get("t")
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t):
            raise FrameError("'t' must be a finite number of seconds")
        hands = d.get("hands") or []
        if not isinstance(hands, list) or len(hands) > 4:
            raise FrameError("'hands' must be a list of at most 4 hands")
        press = d.get("press")
        if press is not None and press not in PRESSES:
            raise FrameError(f"press {press!r} is not one of {', '.join(PRESSES)}")
        for key in ("controllers", "mouse", "keys"):
            if not isinstance(d.get(key) or [], list):
                raise FrameError(f"'{key}' must be a list")
        app = d.get("appearance")
        if app is not None and not isinstance(app, dict):
            raise FrameError("'appearance' must be an object")
        target = d.get("target")
        if target is not None and (isinstance(target, bool) or not isinstance(target, int) or target < 0):
            raise FrameError("'target' must be a block id (a non-negative integer)")
        return cls(t=float(t), hands=[Hand.from_record(h) for h in hands], press=press, target=target,
                   head=_pose(d.get("head"), "head"), controllers=list(d.get("controllers") or []),
                   mouse=list(d.get("mouse") or []), keys=[str(k) for k in d.get("keys") or []],
                   appearance=app)
