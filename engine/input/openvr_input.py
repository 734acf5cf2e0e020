"""OpenVR (pyopenvr, module `openvr`) -> head pose and controllers for InputFrames.

`OpenVRSource.poll()` reads every tracked device's pose in the standing universe (floor at
y = 0), takes the HMD as `InputFrame.head` and each hand controller as a `controllers` entry
`{"side", "pose", "trigger", "buttons"}`; the pinch detector treats a trigger above 0.5 on the
drawing side as a pinch. Poses are 7 numbers (x, y, z, qx, qy, qz, qw) in workspace metres after
the optional `workspace` transform.

Errors: with no runtime, `openvr.init` raises a subclass of `openvr.OpenVRError` whose `str()`
is empty (the C library prints a path-registry message to stderr instead); `error_text()` names
the class and its `error_value` so the user gets one useful line.

Not run against a headset here (no SteamVR runtime can be installed on this machine); the
translation code is tested against a fake `openvr` module with the same attribute names.
"""
from __future__ import annotations

import contextlib
import os
import sys
from typing import Any

import numpy as np

from buildingsketch.engine.input.poses import as_matrix, matrix_to_pose

INSTALL_HINT = "install Steam and SteamVR (the OpenVR runtime), connect the headset and start SteamVR"
BUTTONS = (("menu", "k_EButton_ApplicationMenu"), ("grip", "k_EButton_Grip"), ("a", "k_EButton_A"),
           ("touchpad", "k_EButton_SteamVR_Touchpad"), ("trigger", "k_EButton_SteamVR_Trigger"))


class DeviceStartError(RuntimeError):
    """A VR device or its runtime cannot start: one user-facing line (`buildingsketch vr`
    prints it and exits with status 2)."""


def load_openvr() -> tuple[Any, str | None]:
    try:
        import openvr  # noqa: PLC0415
    except Exception as e:
        return None, f"pyopenvr not importable ({type(e).__name__}: {e}); pip install openvr"
    return openvr, None


def error_text(e: BaseException) -> str:
    """One line for an OpenVR error, whose str() is often empty."""
    msg = " ".join(str(e).split())  # one line, whatever the library put in it
    name = type(e).__name__
    val = getattr(e, "error_value", None)
    code = f" (error {int(val)})" if isinstance(val, (int, np.integer)) or (val is not None and str(val).isdigit()) else ""
    return f"{name}{code}: {msg}" if msg else f"{name}{code}"


@contextlib.contextmanager
def quiet_stderr():
    """Silence the C library's own stderr chatter (the path-registry message)."""
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):
        yield
        return
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            sys.stderr.flush()
            os.dup2(null.fileno(), fd)
            yield
    finally:
        sys.stderr.flush()
        os.dup2(saved, fd)
        os.close(saved)


def hmd34_to_matrix(m) -> np.ndarray:
    """An HmdMatrix34_t (`.m[row][col]`) -> 4x4."""
    out = np.eye(4)
    for i in range(3):
        for j in range(4):
            out[i, j] = float(m.m[i][j])
    return out


class OpenVRSource:
    """`start()` (raises DeviceStartError with one line if there is no runtime), `poll()` per frame."""

    def __init__(self, openvr_module=None, workspace=None, app_type: str = "scene"):
        self.vr = openvr_module
        self.workspace = as_matrix(workspace)
        self.app_type = app_type
        self.system = None
        self._trigger_axis: dict[int, int] = {}

    def start(self) -> None:
        if self.vr is None:
            self.vr, reason = load_openvr()
            if self.vr is None:
                raise DeviceStartError(reason)
        vr = self.vr
        kind = {"scene": "VRApplication_Scene", "other": "VRApplication_Other",
                "background": "VRApplication_Background"}[self.app_type]
        try:
            with quiet_stderr():
                self.system = vr.init(getattr(vr, kind))
        except Exception as e:  # OpenVRError subclasses, or a broken binding: one line either way
            raise DeviceStartError(f"OpenVR could not start: {error_text(e)}; {INSTALL_HINT}") from None

    def stop(self) -> None:
        if self.system is not None:
            try:
                self.vr.shutdown()
            finally:
                self.system = None

    def _pose(self, p) -> tuple[float, ...] | None:
        if not p.bPoseIsValid:
            return None
        m = self.workspace @ hmd34_to_matrix(p.mDeviceToAbsoluteTracking)
        if not np.isfinite(m).all():
            return None
        return matrix_to_pose(m)

    def _trigger(self, index: int, state) -> float:
        vr = self.vr
        if index not in self._trigger_axis:
            axis = 1  # Vive, Index, Touch: axis 1 is the trigger
            prop0 = getattr(vr, "Prop_Axis0Type_Int32", None)
            want = getattr(vr, "k_eControllerAxis_Trigger", None)
            if prop0 is not None and want is not None:
                for k in range(int(getattr(vr, "k_unControllerStateAxisCount", 5))):
                    try:
                        if self.system.getInt32TrackedDeviceProperty(index, prop0 + k) == want:
                            axis = k
                            break
                    except Exception:  # property missing on this device
                        break
            self._trigger_axis[index] = axis
        v = float(state.rAxis[self._trigger_axis[index]].x)
        return min(max(v, 0.0), 1.0) if np.isfinite(v) else 0.0

    def poll(self, poses=None) -> tuple[tuple[float, ...] | None, list[dict]]:
        """(head pose or None, controllers). `poses` may be the array the compositor's
        waitGetPoses filled this frame; without it the poses are read now."""
        vr, sys_ = self.vr, self.system
        if sys_ is None:
            return None, []
        if poses is None:
            poses = sys_.getDeviceToAbsoluteTrackingPose(vr.TrackingUniverseStanding, 0, vr.k_unMaxTrackedDeviceCount)
        head, controllers = None, []
        roles = {vr.TrackedControllerRole_LeftHand: "left", vr.TrackedControllerRole_RightHand: "right"}
        for i in range(min(len(poses), int(vr.k_unMaxTrackedDeviceCount))):
            p = poses[i]
            if not p.bDeviceIsConnected:
                continue
            cls = sys_.getTrackedDeviceClass(i)
            if cls == vr.TrackedDeviceClass_HMD:
                if head is None:
                    head = self._pose(p)
                continue
            if cls != vr.TrackedDeviceClass_Controller:
                continue
            side = roles.get(sys_.getControllerRoleForTrackedDeviceIndex(i))
            if side is None or any(c["side"] == side for c in controllers):
                continue
            ok, state = sys_.getControllerState(i)
            trigger, buttons = 0.0, []
            if ok:
                trigger = self._trigger(i, state)
                pressed = int(state.ulButtonPressed)
                buttons = [name for name, const in BUTTONS
                           if hasattr(vr, const) and pressed & (1 << int(getattr(vr, const)))]
            controllers.append({"side": side, "pose": self._pose(p), "trigger": trigger, "buttons": buttons})
        controllers.sort(key=lambda c: c["side"])
        return head, controllers
