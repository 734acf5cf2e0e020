"""Ultraleap hand tracking -> `Hand`s for InputFrames (LeapC Python bindings, module `leap`).

The bindings (github.com/ultraleap/leapc-python-bindings) are not on PyPI (the PyPI package
named `leap` is something else) and `import leap` without the Ultraleap SDK raises a plain
Exception, so the import happens lazily in `load_leap()` under `except Exception`.

Threading: the bindings call listener callbacks on their own polling thread. The listener only
copies each tracking event into plain tuples and puts it on a bounded queue; `LeapSource.poll()`
drains that queue once per engine frame on the engine's thread and keeps the newest event.

Coordinates: LeapC reports millimetres in the device frame (x right, y up out of the device,
z towards the user for a device lying on a desk). In HMD mode the controller is mounted on the
headset, so device -> head by the fixed `mount` (rotation + offset, metres), then head -> tracking
space by the head pose of the frame, then tracking -> workspace by `workspace` (a 4x4 or a pose;
identity by default). For a device on a desk, pass `mode="desktop"` and `device_pose`.
Per hand: fingertips are `hand.index.distal.next_joint` / `hand.thumb.distal.next_joint`, the
palm `hand.palm.position`, `hand.confidence` in [0, 1]; `joints` carries `wrist`
(`hand.arm.next_joint`) and `index_mcp` (`hand.index.metacarpal.next_joint`), which the pinch
detector uses to scale its thresholds for hand size.

Not run against a real controller here (none exists on this machine); the translation code is
tested against a fake `leap` module with the same attribute names (tests/test_input_devices.py).
"""
from __future__ import annotations

import logging
import queue
import threading
from typing import Any

import numpy as np

from buildingsketch.engine.input.frames import Hand
from buildingsketch.engine.input.openvr_input import DeviceStartError
from buildingsketch.engine.input.poses import as_matrix, pose_to_matrix, transform_point

log = logging.getLogger("buildingsketch.input.leap")

INSTALL_HINT = ("install Ultraleap Hand Tracking (Gemini, ultraleap.com/downloads) and its Python bindings: "
                "git clone https://github.com/ultraleap/leapc-python-bindings && "
                "pip install -e leapc-python-bindings/leapc-python-api (the PyPI package 'leap' is unrelated)")

# Device frame -> head frame for a controller mounted face-forward on a headset (Ultraleap's
# XR convention: device +y looks forward out of the face, +x points to the user's left, +z down),
# head frame as OpenVR's: x right, y up, -z forward. Offset: ~8 cm in front of the eyes.
HMD_MOUNT = np.array([
    [-1.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, -1.0, 0.0],
    [0.0, -1.0, 0.0, -0.08],
    [0.0, 0.0, 0.0, 1.0],
])
MM = 0.001
JOINTS = {  # name in Hand.joints -> (digit, bone, joint)
    "index_mcp": ("index", "metacarpal", "next_joint"),
    "index_pip": ("index", "proximal", "next_joint"),
    "thumb_ip": ("thumb", "intermediate", "next_joint"),
    "middle_tip": ("middle", "distal", "next_joint"),
}


def load_leap() -> tuple[Any, str | None]:
    """(module, None), or (None, a one-line reason with how to install)."""
    try:
        import leap  # noqa: PLC0415 - lazy on purpose
    except Exception as e:  # without the SDK this is a plain Exception, not ImportError
        return None, f"Ultraleap bindings not importable ({type(e).__name__}: {e}); {INSTALL_HINT}"
    if not (hasattr(leap, "Connection") and hasattr(leap, "Listener")):
        return None, f"the installed 'leap' module is not Ultraleap's LeapC bindings; {INSTALL_HINT}"
    return leap, None


def _vec(v) -> tuple[float, float, float]:
    return (float(v.x), float(v.y), float(v.z))


def _side(leap, hand) -> str:
    ht = getattr(leap, "HandType", None)
    if ht is not None and hand.type == getattr(ht, "Left", object()):
        return "left"
    return "left" if str(hand.type).endswith("Left") else "right"


def snapshot(leap, event) -> tuple[int, list[dict]]:
    """A tracking event -> (timestamp µs, plain hand data in device millimetres). Runs on the
    bindings' thread: only reads, copies into tuples."""
    hands = []
    for h in event.hands:
        d = {"side": _side(leap, h), "confidence": float(h.confidence),
             "thumb_tip": _vec(h.thumb.distal.next_joint), "index_tip": _vec(h.index.distal.next_joint),
             "palm": _vec(h.palm.position), "joints": {}}
        try:
            d["joints"]["wrist"] = _vec(h.arm.next_joint)
        except Exception:  # an older binding without the arm
            pass
        for name, (digit, bone, joint) in JOINTS.items():
            try:
                d["joints"][name] = _vec(getattr(getattr(getattr(h, digit), bone), joint))
            except Exception:
                pass
        hands.append(d)
    return int(getattr(event, "timestamp", 0) or 0), hands


def device_to_world(mode: str, head, mount, device_pose, workspace) -> np.ndarray:
    """4x4 taking device metres to workspace metres for this frame."""
    ws = as_matrix(workspace)
    if mode == "hmd":
        return ws @ pose_to_matrix(head) @ as_matrix(mount)
    return ws @ as_matrix(device_pose)


def to_hands(hands_mm: list[dict], m: np.ndarray) -> list[Hand]:
    out = []
    for d in hands_mm:
        def tr(p):
            return tuple(float(c) for c in transform_point(m, np.asarray(p, dtype=np.float64) * MM))

        out.append(Hand(side=d["side"], tracked=True, thumb_tip=tr(d["thumb_tip"]), index_tip=tr(d["index_tip"]),
                        palm=tr(d["palm"]), confidence=float(d["confidence"]),
                        joints={k: tr(v) for k, v in sorted(d["joints"].items())}))
    return out


class LeapSource:
    """Ultraleap hands for the engine. `start()`, then `poll(head_pose)` once per frame."""

    def __init__(self, leap_module=None, mode: str = "hmd", mount=None, device_pose=None, workspace=None,
                 max_age: float = 0.1, max_queue: int = 64):
        if mode not in ("hmd", "desktop"):
            raise ValueError("mode must be 'hmd' or 'desktop'")
        self.leap = leap_module
        self.mode = mode
        self.mount = HMD_MOUNT if mount is None else as_matrix(mount)
        self.device_pose = device_pose
        self.workspace = workspace
        self.max_age = max_age
        self.queue: queue.Queue = queue.Queue(maxsize=max_queue)
        self.connection = None
        self.dropped = 0  # events dropped because the engine fell behind (queue full)
        self.errors: list[str] = []
        self._latest: tuple[int, list[dict]] | None = None
        self._latest_local: float | None = None
        self._lock = threading.Lock()

    # -- bindings' thread ----------------------------------------------------------------------
    def make_listener(self):
        leap, src = self.leap, self

        class _Listener(leap.Listener):
            def on_tracking_event(self, event):
                src.push(snapshot(leap, event))

            def on_error(self, error):
                with src._lock:
                    src.errors.append(f"{type(error).__name__}: {error}")
                    del src.errors[:-20]

        return _Listener()

    def push(self, snap) -> None:
        try:
            self.queue.put_nowait(snap)
        except queue.Full:
            try:
                self.queue.get_nowait()  # drop the oldest: the newest matters
            except queue.Empty:
                pass
            self.dropped += 1
            try:
                self.queue.put_nowait(snap)
            except queue.Full:
                pass

    # -- engine's thread -----------------------------------------------------------------------
    def start(self) -> None:
        if self.leap is None:
            self.leap, reason = load_leap()
            if self.leap is None:
                raise DeviceStartError(reason)
        leap = self.leap
        try:
            connection = leap.Connection()
            connection.add_listener(self.make_listener())
            connection.connect()
        except Exception as e:  # the bindings raise plain Exceptions (no service, no device)
            msg = " ".join(str(e).split())
            raise DeviceStartError(f"Ultraleap hand tracking could not start ({type(e).__name__}"
                                   f"{': ' + msg if msg else ''}); is the Ultraleap Tracking Service running? "
                                   f"{INSTALL_HINT}") from None
        self.connection = connection
        mode = getattr(getattr(leap, "TrackingMode", None), "HMD" if self.mode == "hmd" else "Desktop", None)
        if mode is not None:
            try:
                self.connection.set_tracking_mode(mode)
            except Exception as e:  # older services: the mode is set in the control panel
                log.warning("could not set the Leap tracking mode: %s: %s", type(e).__name__, e)

    def stop(self) -> None:
        if self.connection is not None:
            try:
                self.connection.disconnect()
            finally:
                self.connection = None

    def drain(self, now: float) -> tuple[int, list[dict]] | None:
        """Newest event since the last call (older ones are stale); the previous one if none
        arrived and it is younger than `max_age` seconds; else None (hands lost)."""
        got = None
        while True:
            try:
                got = self.queue.get_nowait()
            except queue.Empty:
                break
        if got is not None:
            self._latest, self._latest_local = got, now
        elif self._latest_local is None or now - self._latest_local > self.max_age:
            self._latest = None
        return self._latest

    def poll(self, now: float, head=None) -> list[Hand]:
        snap = self.drain(now)
        if snap is None:
            return []
        if self.mode == "hmd" and head is None:
            return []  # no head pose: cannot place head-mounted data this frame
        return to_hands(snap[1], device_to_world(self.mode, head, self.mount, self.device_pose, self.workspace))
