"""The VR input stack: OpenVR (head, controllers) + Ultraleap (hands) -> one InputFrame per tick.

`vr_unavailable_reason()` says in one line what is missing, or None when both a VR runtime and
the Leap bindings are there; `buildingsketch vr` prints it and exits. `VRInput` composes the
adapters: `frame(t, press=None)` polls OpenVR for the head pose and controllers, then places the
newest Leap hands with that head pose.
"""
from __future__ import annotations

from buildingsketch.engine.input.frames import InputFrame
from buildingsketch.engine.input.leap import LeapSource, load_leap
from buildingsketch.engine.input.openvr_input import INSTALL_HINT as OPENVR_HINT
from buildingsketch.engine.input.openvr_input import (DeviceStartError, OpenVRSource, error_text, load_openvr,
                                                      quiet_stderr)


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

    def __init__(self, openvr_source: OpenVRSource | None = None, leap_source: LeapSource | None = None):
        self.openvr = openvr_source or OpenVRSource()
        self.leap = leap_source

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

    def frame(self, t: float, press: str | None = None, poses=None, appearance=None) -> InputFrame:
        head, controllers = self.openvr.poll(poses)
        hands = self.leap.poll(t, head) if self.leap is not None else []
        return InputFrame(t=t, hands=hands, press=press, head=head, controllers=controllers, appearance=appearance)
