"""The VR input stack: OpenVR (head, controllers) + Ultraleap (hands) -> one InputFrame per tick.

`vr_unavailable_reason()` says in one line what is missing, or None when both a VR runtime and
the Leap bindings are there; `buildingsketch vr` prints it and exits. `VRInput` composes the
adapters: `frame(t, press=None, mode=...)` polls OpenVR for the head pose and controllers, places
the newest Leap hands with that head pose, and turns controller buttons (engine/input/vr_buttons.py)
and pokes at the hand-held panel (engine/input/vr_panel.py) into the frame's `press`, so every
press is in the recording and a replay never re-derives them.
"""
from __future__ import annotations

import math
from collections import deque

from buildingsketch.engine.input.frames import InputFrame
from buildingsketch.engine.input.leap import LeapSource, load_leap
from buildingsketch.engine.input.openvr_input import INSTALL_HINT as OPENVR_HINT
from buildingsketch.engine.input.openvr_input import (DeviceStartError, OpenVRSource, error_text, load_openvr,
                                                      quiet_stderr)
from buildingsketch.engine.input.vr_buttons import ButtonMapper
from buildingsketch.engine.input.vr_panel import PanelPoker, panel_frame, poke_action

# a pointer this close to a pinch (the pinch detector's release gap), or with the trigger this far
# in (its trigger release), is drawing and does not poke the panel
DRAWING_GAP, DRAWING_TRIGGER = 0.04, 0.4


def vr_unavailable_reason(openvr_module=None, leap_module=None, need_leap: bool = True) -> str | None:
    """None when VR can start; else one line naming what is missing and how to get it.
    Nothing is started: the runtime is only asked whether it is installed and a headset present."""
    missing = []
    vr = openvr_module
    if vr is None:
        vr, reason = load_openvr()
        if vr is None:
            missing.append(reason)
    if vr is not None:
        try:
            with quiet_stderr():
                installed = bool(vr.isRuntimeInstalled())
                present = bool(vr.isHmdPresent()) if installed else False
        except Exception as e:  # OpenVRError subclasses may have an empty str()
            installed, present = False, False
            missing.append(f"OpenVR runtime check failed ({error_text(e)}); {OPENVR_HINT}")
        else:
            if not installed:
                missing.append(f"no OpenVR runtime (SteamVR) installed; {OPENVR_HINT}")
            elif not present:
                missing.append("no VR headset detected by SteamVR; connect it and start SteamVR")
    if need_leap:
        leap = leap_module
        if leap is None:
            leap, reason = load_leap()
            if leap is None:
                missing.append(reason)
    if not missing:
        return None
    return "VR unavailable: " + " | ".join(missing)


def start_vr(openvr_module=None, leap_module=None) -> "VRInput":
    """A started VRInput for `buildingsketch vr`, or DeviceStartError: what is missing (as
    vr_unavailable_reason says it) or what failed when starting it, in one line."""
    vr, leap = openvr_module, leap_module
    if vr is None:
        vr, _ = load_openvr()
    if leap is None:
        leap, _ = load_leap()
    # with a module missing, vr_unavailable_reason loads it again and says why it is not there
    reason = vr_unavailable_reason(vr, leap)
    if reason or vr is None or leap is None:
        raise DeviceStartError(reason or "VR unavailable")
    vin = VRInput(OpenVRSource(vr), LeapSource(leap))
    vin.start()
    return vin


class VRInput:
    """OpenVR + Leap adapters producing InputFrames. `start()`, `frame(t)` per tick, `stop()`."""

    def __init__(self, openvr_source: OpenVRSource | None = None, leap_source: LeapSource | None = None,
                 drawing_hand: str = "right"):
        self.openvr = openvr_source or OpenVRSource()
        self.leap = leap_source
        self.drawing_hand = drawing_hand  # the app sets Config.drawing_hand
        self.buttons = ButtonMapper(drawing_hand)
        self.poker = PanelPoker()
        self.panel = None  # this frame's PanelFrame (None: nothing to hold it), for drawing it
        self.panel_hover = None  # the button a fingertip is about to poke, for drawing it
        self.mode = "draw"  # last mode pressed here; the app passes the engine's own to frame()
        # (press, appearance change) waiting: a frame carries one of each
        self._queue: deque[tuple[str | None, dict | None]] = deque()
        self.floor_height = 3.0  # the session's, as the app last passed it (floor-/floor+ step from it)

    def start(self) -> None:
        """Both devices running, or DeviceStartError (one line) with neither left running."""
        self.openvr.start()
        if self.leap is not None:
            try:
                self.leap.start()
            except BaseException:
                self.openvr.stop()
                raise

    def stop(self) -> None:
        if self.leap is not None:
            self.leap.stop()
        self.openvr.stop()

    def frame(self, t: float, press: str | None = None, poses=None, appearance=None,
              mode: str | None = None, current_appearance: dict | None = None) -> InputFrame:
        """`press`: one from elsewhere (goes first); `mode`: the engine's current mode, which
        the grip toggle flips (without it, the last mode pressed here); `current_appearance`: the
        session's, for the floor-height steps. Poked appearance buttons become the frame's
        `appearance` change; an apply press's `target` is the app's to set (vr_step)."""
        head, controllers = self.openvr.poll(poses)
        hands = self.leap.poll(t, head) if self.leap is not None else []
        mode = mode or self.mode
        if current_appearance and "floor_height" in current_appearance:
            self.floor_height = float(current_appearance["floor_height"])
        if press is not None:
            self._queue.append((press, None))
        self.buttons.drawing_hand = self.drawing_hand
        self._queue.extend((p, None) for p in self.buttons.update(controllers, mode))
        poked = self._poke(head, hands, controllers)
        if poked is not None:
            self._queue.append(poke_action(poked, self.floor_height))
        out, change = self._queue.popleft() if self._queue else (None, None)
        if out in ("draw", "move"):
            self.mode = out
        if change and "floor_height" in change:
            self.floor_height = change["floor_height"]  # a second step before the engine saw the first
        if change:
            appearance = {**(appearance or {}), **change}
        return InputFrame(t=t, hands=hands, press=out, head=head, controllers=controllers, appearance=appearance)

    def _poke(self, head, hands, controllers) -> str | None:
        """The panel by the other hand's palm (else the other controller), poked by the drawing
        hand's index tip (else the drawing controller)."""
        other = "left" if self.drawing_hand == "right" else "right"

        def hand(side):
            return next((h for h in hands if h.side == side and h.tracked), None)

        def ctrl(side):
            return next((c["pose"][:3] for c in controllers if c.get("side") == side and c.get("pose")), None)

        holder = hand(other)
        anchor = holder.palm if holder is not None and holder.palm is not None else ctrl(other)
        pointer = hand(self.drawing_hand)
        if pointer is not None and pointer.index_tip is not None:
            tip = pointer.index_tip
            if pointer.thumb_tip is not None and math.dist(pointer.thumb_tip, pointer.index_tip) < DRAWING_GAP:
                tip = None  # pinching: a stroke drawn through the panel presses nothing
        else:
            tip = ctrl(self.drawing_hand)
            if any(c.get("side") == self.drawing_hand and c.get("trigger", 0.0) >= DRAWING_TRIGGER
                   for c in controllers):
                tip = None  # trigger held: drawing with the controller
        self.panel = None if anchor is None else panel_frame(anchor, None if head is None else head[:3])
        poked = self.poker.update(self.panel, tip)
        self.panel_hover = self.poker.hover
        return poked
