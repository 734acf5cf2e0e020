"""Controller buttons -> control-panel presses (pure; the VR input puts them into InputFrames,
so they are recorded and replayed like any other press).

Mapping (documented in docs/input.md, VR section). The drawing controller is the one on
`Config.drawing_hand`; its trigger draws. The other one carries the basic panel:

| controller | button (OpenVR name) | press |
|---|---|---|
| other | menu (Index: B; Vive: menu) | generate |
| other | grip | move in Draw mode, draw in Move mode (a toggle) |
| other | a (Index: A) | undo |
| other | touchpad click (Index: trackpad / thumbstick press) | redo |
| drawing | menu (Index: B; Vive: menu) | cancel (the last stroke) |

A press comes once, on the frame its button goes down (rising edge), never while it is held.
`update` returns the presses of one frame in the order of the table; `VRInput` queues them,
since an InputFrame carries one press.
"""
from __future__ import annotations

# (which controller, button, press); "toggle" is resolved against the current mode
MAPPING = (("other", "menu", "generate"), ("other", "grip", "toggle"), ("other", "a", "undo"),
           ("other", "touchpad", "redo"), ("drawing", "menu", "cancel"))


class ButtonMapper:
    """`update(controllers, mode)` per frame -> the presses whose buttons went down this frame."""

    def __init__(self, drawing_hand: str = "right"):
        self.drawing_hand = drawing_hand
        self._held: set[tuple[str, str]] = set()  # (side, button) down on the previous frame

    def update(self, controllers, mode: str = "draw") -> list[str]:
        down = set()
        for c in controllers or []:
            if isinstance(c, dict) and c.get("side") in ("left", "right"):
                down.update((c["side"], b) for b in c.get("buttons") or [])
        out = []
        other = "left" if self.drawing_hand == "right" else "right"
        for which, button, press in MAPPING:
            key = (self.drawing_hand if which == "drawing" else other, button)
            if key in down and key not in self._held:
                if press == "toggle":
                    press = "draw" if mode == "move" else "move"
                out.append(press)
        self._held = down
        return out
