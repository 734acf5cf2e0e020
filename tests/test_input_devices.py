"""Leap and OpenVR adapters against documented fakes of their libraries.

`fake_leap()` mimics the parts of Ultraleap's LeapC Python bindings (module `leap`) the adapter
touches: `Connection` (add_listener, connect, disconnect, set_tracking_mode), `Listener` whose
`on_event` dispatches to `on_tracking_event`, `TrackingMode.HMD/Desktop`, `HandType.Left/Right`,
tracking events with `.timestamp` and `.hands`; a hand has `.type`, `.confidence`,
`.palm.position`, digits `.thumb/.index/.middle` with bones `.metacarpal/.proximal/
.intermediate/.distal` whose joints `.prev_joint/.next_joint` have `.x/.y/.z` in millimetres,
and `.arm.next_joint` (the wrist). `fake_openvr()` mimics pyopenvr: `init/shutdown`,
`OpenVRError` subclasses with an empty str() and an `error_value`, the constants used, and an
IVRSystem with getDeviceToAbsoluteTrackingPose / getTrackedDeviceClass /
getControllerRoleForTrackedDeviceIndex / getControllerState / getInt32TrackedDeviceProperty.
"""
from __future__ import annotations

import enum
import math
import sys
import threading
import types
from types import SimpleNamespace as NS

import numpy as np
import pytest

from buildingsketch.engine.input import leap as leap_mod
from buildingsketch.engine.input.leap import LeapSource, load_leap
from buildingsketch.engine.input.openvr_input import OpenVRSource, error_text
from buildingsketch.engine.input import vr_panel
from buildingsketch.engine.input.vr import VRInput, vr_unavailable_reason


# -- fake leap ---------------------------------------------------------------------------------
def fake_leap():
    m = types.ModuleType("leap")

    class TrackingMode(enum.Enum):
        Desktop = 0
        HMD = 1
        ScreenTop = 2

    class HandType(enum.Enum):
        Left = 0
        Right = 1

    class EventType(enum.Enum):
        Tracking = 1
        Connection = 2

    class Listener:
        _EVENT_CALLS = {EventType.Tracking: "on_tracking_event", EventType.Connection: "on_connection_event"}

        def on_event(self, event):
            getattr(self, self._EVENT_CALLS[event.type])(event)

        def on_error(self, error):
            pass

        def on_tracking_event(self, event):
            pass

        def on_connection_event(self, event):
            pass

    class Connection:
        def __init__(self):
            self.listeners, self.mode, self.open = [], None, False

        def add_listener(self, listener):
            self.listeners.append(listener)

        def connect(self, auto_poll=True, timeout=10):
            self.open = True

        def disconnect(self):
            self.open = False

        def set_tracking_mode(self, mode):
            self.mode = mode

        def emit(self, event):  # the bindings' polling thread does this
            for lst in self.listeners:
                lst.on_event(event)

    m.TrackingMode, m.HandType, m.EventType, m.Listener, m.Connection = TrackingMode, HandType, EventType, Listener, Connection
    return m


def vec(x, y, z):
    return NS(x=float(x), y=float(y), z=float(z))


def bone(prev, nxt):
    return NS(prev_joint=vec(*prev), next_joint=vec(*nxt), width=10.0)


def digit(tip, base=(0, 0, 0)):
    tip, base = np.asarray(tip, float), np.asarray(base, float)
    j = [base + (tip - base) * k / 4 for k in range(5)]
    return NS(metacarpal=bone(j[0], j[1]), proximal=bone(j[1], j[2]), intermediate=bone(j[2], j[3]), distal=bone(j[3], j[4]))


def leap_hand(leap, side, thumb, index, palm=(0, 250, 0), conf=0.9):
    return NS(type=leap.HandType.Left if side == "left" else leap.HandType.Right, confidence=conf,
              palm=NS(position=vec(*palm)), thumb=digit(thumb, palm), index=digit(index, palm),
              middle=digit(np.asarray(index) + [15, 0, 0], palm), arm=NS(next_joint=vec(palm[0], palm[1], palm[2] + 60)))


def leap_event(leap, hands, ts=0):
    return NS(type=leap.EventType.Tracking, timestamp=ts, hands=hands)


def test_load_leap_reports_a_plain_exception_with_install_steps(monkeypatch):
    class Raiser:
        def find_spec(self, name, path=None, target=None):
            if name == "leap":
                raise Exception("Error: Unable to find leapc_cffi dir within directory /usr/lib/ultraleap")
            return None

    monkeypatch.delitem(sys.modules, "leap", raising=False)
    monkeypatch.setattr(sys, "meta_path", [Raiser()] + sys.meta_path)
    mod, reason = load_leap()
    assert mod is None
    assert "leapc_cffi" in reason and "leapc-python-bindings" in reason and "\n" not in reason
    # an unrelated module called leap (the PyPI one) is recognised as such
    monkeypatch.setattr(sys, "meta_path", sys.meta_path[1:])
    monkeypatch.setitem(sys.modules, "leap", types.ModuleType("leap"))
    mod, reason = load_leap()
    assert mod is None and "not Ultraleap" in reason


def test_leap_desktop_mode_converts_millimetres_to_metres():
    leap = fake_leap()
    src = LeapSource(leap, mode="desktop", device_pose=[0, 0.8, 0, 0, 0, 0, 1])
    src.start()
    assert src.connection.mode == leap.TrackingMode.Desktop and src.connection.open
    src.connection.emit(leap_event(leap, [leap_hand(leap, "right", (10, 200, -30), (20, 200, -30))]))
    (h,) = src.poll(0.0)
    assert h.side == "right" and h.confidence == pytest.approx(0.9)
    assert h.thumb_tip == pytest.approx((0.01, 1.0, -0.03))
    assert h.index_tip == pytest.approx((0.02, 1.0, -0.03))
    assert h.palm == pytest.approx((0.0, 1.05, 0.0))
    assert set(h.joints) >= {"wrist", "index_mcp"}
    assert h.joints["wrist"] == pytest.approx((0.0, 1.05, 0.06))
    src.stop()
    assert src.connection is None


def test_leap_hmd_mode_places_hands_with_the_head_pose():
    leap = fake_leap()
    src = LeapSource(leap)  # HMD mount
    src.start()
    assert src.connection.mode == leap.TrackingMode.HMD
    # 300 mm out of the device = forward; +x on the device = the user's left; +z = down
    src.connection.emit(leap_event(leap, [leap_hand(leap, "left", (0, 300, 0), (50, 300, 100))]))
    head = (0.0, 1.6, 0.0, 0.0, 0.0, 0.0, 1.0)  # looking along -z
    (h,) = src.poll(0.0, head)
    assert h.side == "left"
    assert h.thumb_tip == pytest.approx((0.0, 1.6, -0.38))
    assert h.index_tip == pytest.approx((-0.05, 1.5, -0.38))
    # head turned 90 degrees to the left (about +y): forward is now -x
    s = math.sqrt(0.5)
    (h,) = src.poll(0.01, (0.0, 1.6, 0.0, 0.0, s, 0.0, s))
    assert h.thumb_tip == pytest.approx((-0.38, 1.6, 0.0), abs=1e-9)
    # without a head pose, head-mounted data cannot be placed
    assert src.poll(0.02, None) == []


def test_leap_listener_thread_feeds_a_queue_drained_per_frame():
    leap = fake_leap()
    src = LeapSource(leap, mode="desktop", max_queue=8, max_age=0.1)
    src.start()

    def pump():
        for i in range(50):
            src.connection.emit(leap_event(leap, [leap_hand(leap, "right", (i, 200, 0), (i + 10, 200, 0))], ts=i))

    th = threading.Thread(target=pump)
    th.start()
    th.join()
    (h,) = src.poll(1.0)
    assert h.thumb_tip[0] == pytest.approx(0.049)  # the newest event wins
    assert src.dropped == 50 - 8
    assert len(src.poll(1.05)) == 1  # nothing new, still fresh: the last hands stay
    assert src.poll(1.2) == []  # stale: hands lost


def test_leap_hands_drive_a_stroke_through_the_engine(make_engine):
    leap = fake_leap()
    src = LeapSource(leap, mode="desktop", device_pose=[0, 0.1, 0, 0, 0, 0, 1])
    src.start()
    from buildingsketch.engine.input.frames import InputFrame

    eng = make_engine()
    t = 0.0
    xs = [0.0] * 2 + list(np.linspace(0, 150, 30)) + [150.0] * 2
    gaps = [70, 70] + [10] * 30 + [70, 70]
    for x, g in zip(xs, gaps):
        t += 1 / 90
        src.connection.emit(leap_event(leap, [leap_hand(leap, "right", (x - g / 2, 200, 0), (x + g / 2, 200, 0), palm=(x, 250, 60))]))
        eng.step(InputFrame(t=t, hands=src.poll(t)))
    (_, st), = eng.strokes(states=("done",))
    assert st.raw[:, 1] == pytest.approx(np.full(30, 0.3), abs=1e-6)
    assert st.raw[-1][0] == pytest.approx(0.15, abs=1e-6)


# -- fake openvr -------------------------------------------------------------------------------
def fake_openvr(installed=True, present=True, init_error=None, devices=()):
    m = types.ModuleType("openvr")

    class OpenVRError(Exception):
        pass

    class ErrorCode(OpenVRError):
        def __init__(self, error_value, message=""):
            super().__init__(message)
            self.error_value = error_value

    class InitError_Init_PathRegistryNotFound(ErrorCode):
        pass

    class InitError_Init_HmdNotFound(ErrorCode):
        pass

    m.OpenVRError, m.InitError_Init_PathRegistryNotFound, m.InitError_Init_HmdNotFound = (
        OpenVRError, InitError_Init_PathRegistryNotFound, InitError_Init_HmdNotFound)
    m.VRApplication_Other, m.VRApplication_Scene, m.VRApplication_Background = 0, 1, 3
    m.TrackingUniverseStanding = 1
    m.k_unMaxTrackedDeviceCount = 64
    m.TrackedDeviceClass_HMD, m.TrackedDeviceClass_Controller = 1, 2
    m.TrackedControllerRole_Invalid, m.TrackedControllerRole_LeftHand, m.TrackedControllerRole_RightHand = 0, 1, 2
    m.k_EButton_ApplicationMenu, m.k_EButton_Grip, m.k_EButton_A, m.k_EButton_SteamVR_Touchpad, m.k_EButton_SteamVR_Trigger = 1, 2, 7, 32, 33
    m.Prop_Axis0Type_Int32, m.k_eControllerAxis_Trigger, m.k_unControllerStateAxisCount = 3002, 3, 5

    class System:
        def __init__(self):
            self.devs = list(devices)

        def getDeviceToAbsoluteTrackingPose(self, origin, predicted, count):
            assert origin == m.TrackingUniverseStanding
            out = [NS(bPoseIsValid=0, bDeviceIsConnected=0, mDeviceToAbsoluteTracking=NS(m=[[0] * 4] * 3))] * count
            out = list(out)
            for i, d in enumerate(self.devs):
                out[i] = NS(bPoseIsValid=int(d.get("valid", True)), bDeviceIsConnected=1,
                            mDeviceToAbsoluteTracking=NS(m=[list(r) for r in d["matrix"]]))
            return out

        def getTrackedDeviceClass(self, i):
            return self.devs[i]["cls"] if i < len(self.devs) else 0

        def getControllerRoleForTrackedDeviceIndex(self, i):
            return self.devs[i].get("role", 0)

        def getControllerState(self, i):
            d = self.devs[i]
            axes = [NS(x=0.0, y=0.0) for _ in range(5)]
            axes[d.get("trigger_axis", 1)] = NS(x=d.get("trigger", 0.0), y=0.0)
            return True, NS(rAxis=axes, ulButtonPressed=d.get("pressed", 0))

        def getInt32TrackedDeviceProperty(self, i, prop):
            k = prop - m.Prop_Axis0Type_Int32
            return m.k_eControllerAxis_Trigger if k == self.devs[i].get("trigger_axis", 1) else 0

    state = {"init": 0, "shutdown": 0}

    def init(kind):
        if init_error is not None:
            raise init_error(m)
        state["init"] += 1
        return System()

    def shutdown():
        state["shutdown"] += 1

    m.init, m.shutdown, m.state = init, shutdown, state
    m.isRuntimeInstalled = lambda: installed
    m.isHmdPresent = lambda: present
    return m


def mat(pos, yaw_deg=0.0):
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    return [[c, 0, s, pos[0]], [0, 1, 0, pos[1]], [-s, 0, c, pos[2]]]


def test_openvr_error_with_empty_str_still_says_something():
    vr = fake_openvr(init_error=lambda m: m.InitError_Init_PathRegistryNotFound(110))
    src = OpenVRSource(vr)
    with pytest.raises(RuntimeError) as e:
        src.start()
    msg = str(e.value)
    assert "InitError_Init_PathRegistryNotFound (error 110)" in msg and "SteamVR" in msg
    assert error_text(vr.InitError_Init_HmdNotFound(108)) == "InitError_Init_HmdNotFound (error 108)"


def test_openvr_poses_controllers_trigger_and_buttons():
    devs = [
        {"cls": 1, "matrix": mat((0.1, 1.6, 0.2), yaw_deg=90)},
        {"cls": 2, "role": 2, "matrix": mat((0.3, 1.1, -0.2)), "trigger": 0.8, "trigger_axis": 2,
         "pressed": (1 << 33) | (1 << 2)},
        {"cls": 2, "role": 1, "matrix": mat((-0.3, 1.1, -0.2)), "valid": False},
        {"cls": 3, "matrix": mat((0, 0, 0))},  # a base station: ignored
    ]
    vr = fake_openvr(devices=devs)
    src = OpenVRSource(vr, workspace=[0, -0.8, 0, 0, 0, 0, 1])  # workspace 0.8 m below tracking origin
    src.start()
    head, ctrls = src.poll()
    s = math.sqrt(0.5)
    assert head == pytest.approx((0.1, 0.8, 0.2, 0.0, s, 0.0, s))
    assert [c["side"] for c in ctrls] == ["left", "right"]
    left, right = ctrls
    assert left["pose"] is None
    assert right["pose"][:3] == pytest.approx((0.3, 0.3, -0.2))
    assert right["trigger"] == pytest.approx(0.8)
    assert set(right["buttons"]) == {"trigger", "grip"}
    src.stop()
    assert vr.state["shutdown"] == 1


def test_vr_unavailable_reason_says_what_is_missing():
    leap = fake_leap()
    assert vr_unavailable_reason(fake_openvr(), leap) is None
    r = vr_unavailable_reason(fake_openvr(installed=False), leap)
    assert r.startswith("VR unavailable") and "SteamVR" in r and "\n" not in r
    assert "headset" in vr_unavailable_reason(fake_openvr(present=False), leap)
    vr = fake_openvr()

    def boom():
        raise vr.InitError_Init_PathRegistryNotFound(110)

    vr.isRuntimeInstalled = boom
    assert "InitError_Init_PathRegistryNotFound" in vr_unavailable_reason(vr, leap)
    assert vr_unavailable_reason(fake_openvr(), None, need_leap=False) is None


def test_vr_unavailable_reason_on_this_machine_is_one_line():
    r = vr_unavailable_reason()
    # no headset or Leap controller exists here; whatever is missing, it is one clear line
    assert r is None or (r.startswith("VR unavailable") and "\n" not in r)


def test_vr_input_composes_head_controllers_and_hands(make_engine):
    leap = fake_leap()
    devs = [{"cls": 1, "matrix": mat((0.0, 0.6, 0.4))},
            {"cls": 2, "role": 2, "matrix": mat((0.0, 0.3, 0.0)), "trigger": 0.0}]
    vr = fake_openvr(devices=devs)
    vin = VRInput(OpenVRSource(vr), LeapSource(leap))
    vin.start()
    vin.leap.connection.emit(leap_event(leap, [leap_hand(leap, "right", (0, 300, 0), (10, 300, 0))]))
    f = vin.frame(0.1, press="draw")
    assert f.head[:3] == pytest.approx((0.0, 0.6, 0.4))
    assert f.controllers[0]["side"] == "right"
    assert f.hands[0].thumb_tip == pytest.approx((0.0, 0.6, 0.02))  # 0.38 m in front of the head
    assert f.press == "draw"
    # the trigger draws: press it and move the controller
    eng = make_engine()
    t = 0.1
    for i in range(25):
        devs[1]["trigger"] = 0.0 if i in (0, 24) else 0.9
        devs[1]["matrix"] = mat((0.01 * i, 0.3, 0.0))
        t += 1 / 90
        fr = vin.frame(t)
        fr.hands = []
        eng.step(fr)
    (_, st), = eng.strokes(states=("done",))
    assert st.raw[0][0] == pytest.approx(0.01) and st.raw[-1][0] == pytest.approx(0.23)
    vin.stop()


def test_leap_module_name_does_not_shadow_the_bindings():
    # engine/input/leap.py must import the top-level `leap`, never itself
    assert leap_mod.__name__ == "buildingsketch.engine.input.leap"
    assert "leap" not in sys.modules or sys.modules["leap"] is not leap_mod


# -- `buildingsketch vr` start-up errors: one line, exit 2 -------------------------------------
def _vr_cli(monkeypatch, capsys, openvr_module, leap_module, *extra):
    from buildingsketch.engine.cli import main
    from buildingsketch.engine.input import vr as vr_mod

    monkeypatch.setattr(vr_mod, "load_openvr", lambda: (openvr_module, None if openvr_module else "no pyopenvr"))
    if leap_module is not None:
        monkeypatch.setattr(vr_mod, "load_leap", lambda: (leap_module, None))
    rc = main(["vr", *extra])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.count("\n") == 1 and err.startswith("buildingsketch: error: ") and "Traceback" not in err
    return err


def test_vr_openvr_init_error_with_empty_str_is_one_line(monkeypatch, capsys):
    vr = fake_openvr(init_error=lambda m: m.InitError_Init_HmdNotFound(108))
    err = _vr_cli(monkeypatch, capsys, vr, fake_leap())
    assert "OpenVR could not start: InitError_Init_HmdNotFound (error 108)" in err and "SteamVR" in err


def test_vr_openvr_runtime_check_raising_is_one_line(monkeypatch, capsys):
    vr = fake_openvr()

    def boom():
        raise vr.InitError_Init_PathRegistryNotFound(110, "line one\nline two")

    vr.isHmdPresent = boom
    err = _vr_cli(monkeypatch, capsys, vr, fake_leap())
    assert "InitError_Init_PathRegistryNotFound (error 110): line one line two" in err


def test_vr_leap_connect_failure_is_one_line_and_stops_openvr(monkeypatch, capsys):
    vr, leap = fake_openvr(), fake_leap()

    def connect(self, auto_poll=True, timeout=10):
        raise Exception()  # what the bindings raise without a running tracking service

    monkeypatch.setattr(leap.Connection, "connect", connect)
    err = _vr_cli(monkeypatch, capsys, vr, leap)
    assert "Ultraleap hand tracking could not start (Exception)" in err and "Tracking Service" in err
    assert vr.state == {"init": 1, "shutdown": 1}  # OpenVR is not left running


def test_vr_leap_import_raising_a_plain_exception_is_one_line(monkeypatch, capsys):
    class Raiser:
        def find_spec(self, name, path=None, target=None):
            if name == "leap":
                raise Exception("Error: Unable to find leapc_cffi dir")
            return None

    monkeypatch.delitem(sys.modules, "leap", raising=False)
    monkeypatch.setattr(sys, "meta_path", [Raiser()] + sys.meta_path)
    err = _vr_cli(monkeypatch, capsys, fake_openvr(), None)
    assert "Ultraleap bindings not importable (Exception: Error: Unable to find leapc_cffi dir)" in err


def test_vr_without_pyopenvr_is_one_line(monkeypatch, capsys):
    err = _vr_cli(monkeypatch, capsys, None, fake_leap())
    assert "VR unavailable" in err


def test_vr_with_a_bad_scene_fails_before_any_device_starts(monkeypatch, capsys, tmp_path):
    bad = tmp_path / "bad.bsscene"
    bad.write_bytes(b"\x93\x01\x02")
    vr = fake_openvr()
    err = _vr_cli(monkeypatch, capsys, vr, fake_leap(), "--open", str(bad))
    assert str(bad) in err and vr.state["init"] == 0


def test_start_vr_starts_both_devices_with_working_libraries():
    from buildingsketch.engine.input.vr import start_vr

    vr, leap = fake_openvr(), fake_leap()
    vin = start_vr(vr, leap)
    try:
        assert vr.state["init"] == 1 and vin.leap.connection.open
        assert vin.leap.connection.mode == leap.TrackingMode.HMD
    finally:
        vin.stop()
    assert vr.state["shutdown"] == 1 and vin.leap.connection is None


# -- presses in VR: controller buttons and the hand-held panel, through VRInput ----------------
def test_vr_controller_buttons_press_once_per_push():
    devs = [{"cls": 1, "matrix": mat((0.0, 1.6, 0.5))},
            {"cls": 2, "role": 1, "matrix": mat((-0.3, 1.1, 0.0))},  # left: the non-drawing one
            {"cls": 2, "role": 2, "matrix": mat((0.3, 1.1, 0.0))}]
    vr = fake_openvr(devices=devs)
    vin = VRInput(OpenVRSource(vr))
    vin.start()
    presses = []
    # menu (bit 1) held for 3 frames, released, A (bit 7) for 2; then menu + A together
    for bits in [0, 1 << 1, 1 << 1, 1 << 1, 0, 1 << 7, 1 << 7, 0, (1 << 1) | (1 << 7), 0, 0]:
        devs[1]["pressed"] = bits
        presses.append(vin.frame(len(presses) * 0.01 + 0.01).press)
    # one press per push; two at once come out on consecutive frames
    assert presses == [None, "generate", None, None, None, "undo", None, None, "generate", "undo", None]
    devs[2]["pressed"] = 1 << 1  # menu on the drawing controller
    assert vin.frame(1.0).press == "cancel"
    devs[1]["pressed"] = 1 << 2  # grip: toggles the mode it is given
    assert vin.frame(1.1, mode="move").press == "draw"
    vin.stop()


def test_vr_panel_poke_by_the_open_hand_only():
    """A poke with the right index tip through the panel over the left palm presses; the same
    path while pinching (drawing) does not."""
    from buildingsketch.engine.input.frames import Hand

    devs = [{"cls": 1, "matrix": mat((0.0, 1.6, 0.6))}]
    vin = VRInput(OpenVRSource(fake_openvr(devices=devs)))
    vin.start()
    left = Hand(side="left", thumb_tip=(-0.2, 1.05, -0.05), index_tip=(-0.25, 1.09, -0.05), palm=(-0.25, 1.0, 0.0))
    vin.leap = NS(poll=lambda t, head: hands, start=lambda: None, stop=lambda: None)
    u0, v0, u1, v1 = vr_panel.button_rects()["undo"]
    hands = [left]
    vin.frame(0.01)  # places the panel; the left hand holds it still from here on
    panel = vin.panel
    got, t = {}, 0.01
    for gap in (0.07, 0.01):
        presses = []
        for d in list(np.linspace(0.05, -0.02, 8)) + list(np.linspace(-0.02, 0.05, 6)):
            tip = panel.world((u0 + u1) / 2, (v0 + v1) / 2, d)
            hands = [left, Hand(side="right", index_tip=tuple(tip), thumb_tip=tuple(tip - [gap, 0, 0]))]
            t += 0.01
            presses.append(vin.frame(t).press)
        got[gap] = [p for p in presses if p]
    assert got == {0.07: ["undo"], 0.01: []}
    vin.stop()


def _mm(p):
    return tuple(float(c) * 1000.0 for c in p)


class _VRRig:
    """A VR session through apps.vr.vr_step with fake OpenVR and Leap: a Leap on a desk at the
    origin (device millimetres are workspace millimetres), the head in front, both controllers,
    the left palm holding the panel; `tick` sends one frame of both hands."""

    def __init__(self, make_engine, tmp_path):
        from buildingsketch.engine.apps.vr import vr_step

        self.vr_step = vr_step
        self.leap = fake_leap()
        self.devs = [{"cls": 1, "matrix": mat((0.0, 1.6, 0.6))},
                     {"cls": 2, "role": 1, "matrix": mat((-0.3, 1.0, 0.0))},
                     {"cls": 2, "role": 2, "matrix": mat((0.3, 1.0, 0.0))}]
        self.vin = VRInput(OpenVRSource(fake_openvr(devices=self.devs)),
                           LeapSource(self.leap, mode="desktop", device_pose=[0, 0, 0, 0, 0, 0, 1]))
        self.vin.start()
        self.eng = make_engine()
        self.rec = tmp_path / "vr.bsrec"
        self.eng.start_recording(self.rec)
        self.left_palm = (-0.25, 1.0, 0.0)
        self.t = 0.0

    def tick(self, index_tip, gap=0.07, buttons=0):
        """Both hands this frame: the right one at `index_tip`, thumb `gap` to its left."""
        leap, left_palm = self.leap, self.left_palm
        tip = np.asarray(index_tip, dtype=float)
        thumb = tip - [gap, 0, 0]
        right = leap_hand(leap, "right", _mm(thumb), _mm(tip), palm=_mm(tip + [-gap / 2, 0.05, 0.06]))
        left = leap_hand(leap, "left", _mm(np.add(left_palm, (0.03, 0.05, -0.05))),
                         _mm(np.add(left_palm, (0.0, 0.09, -0.05))), palm=_mm(left_palm))
        self.vin.leap.connection.emit(leap_event(leap, [right, left]))
        self.devs[1]["pressed"] = buttons
        self.t += 1 / 90
        self.vr_step(self.eng, self.vin, self.t)

    def draw_square(self, cx=0.0):
        from conftest import square

        pts = square(cx=cx) + [0.005, 0, 0]  # the pinch point sits between the tips
        for _ in range(3):
            self.tick(pts[0], gap=0.07)
        for p in pts:
            self.tick(p, gap=0.01)
        for _ in range(3):
            self.tick(pts[-1], gap=0.07)

    def poke(self, name):
        """In from 5 cm in front of the button, 2 cm through, back out."""
        u0, v0, u1, v1 = vr_panel.button_rects()[name]
        for d in list(np.linspace(0.05, -0.02, 8)) + list(np.linspace(-0.02, 0.05, 6)):
            self.tick(self.vin.panel.world((u0 + u1) / 2, (v0 + v1) / 2, d))

    def idle(self, n=12):  # a block lands generation_latency_frames after its press
        for _ in range(n):
            self.tick((0.3, 0.6, 0.2))

    def finish(self):
        from buildingsketch.engine.io.recording import read_recording

        self.eng.stop_recording()
        self.vin.stop()
        return read_recording(self.rec).frames


def test_vr_whole_session_draw_generate_move_undo_through_the_vr_loop(make_engine, tmp_path):
    """Through apps.vr.vr_step (the VR loop's input tick) with fake OpenVR and Leap: pinch a square
    with the right hand, poke Generate on the panel over the left palm, grip (left controller)
    for Move, A for Undo; the presses are in the recording and undo hides the block."""
    rig = _VRRig(make_engine, tmp_path)
    eng, tick = rig.eng, rig.tick
    # 1. pinch a square (index and thumb 1 cm apart around each point), open in between
    rig.draw_square()
    assert len(eng.strokes(states=("done",))) == 1 and eng.blocks() == []
    # 2. poke Generate on the panel
    rig.poke("generate")
    rig.idle()
    ((block, prim),) = eng.blocks()
    assert prim.block_type == "toybox" and prim.top_y == pytest.approx(0.3, abs=1e-3)
    # 3. grip on the left controller: Move mode; 4. A: undo
    for bits in (1 << 2, 1 << 2, 0, 1 << 7, 0, 0, 0):
        tick((0.3, 0.6, 0.2), buttons=bits)
    assert eng.session.mode == "move"
    assert eng.blocks() == [] and not eng.blocks(alive_only=False)[0][1].alive
    frames = rig.finish()
    assert [f.press for f in frames if f.press] == ["generate", "move", "undo"]
    assert all(f.head is not None and len(f.hands) == 2 and len(f.controllers) == 2 for f in frames)
    # a replay takes the presses from the frames: same result, without any device
    again = make_engine()
    again.run(frames)
    assert again.digest() == eng.digest() and again.session.mode == "move" and again.blocks() == []


def test_vr_appearance_panel_pokes_restyle_the_block_undoably(make_engine, tmp_path):
    """The appearance rows of the VR panel, poked as a user would: wall material, two floor-height
    steps, Apply. The changes and the apply press are in the recorded frames; the block is
    restyled as one undoable command (A undoes it); a replay gives the same digest."""
    rig = _VRRig(make_engine, tmp_path)
    eng = rig.eng
    rig.draw_square()
    rig.poke("generate")
    rig.idle()
    ((block, prim),) = eng.blocks()
    assert prim.appearance.wall == "brick" and prim.appearance.floor_height == pytest.approx(3.0)
    for name in ("wall:wood", "floor:+", "floor:+", "window:arched"):
        rig.poke(name)
    assert eng.session.appearance.as_dict() == {"floor_height": 4.0, "window": "arched", "wall": "wood"}
    assert prim.appearance.wall == "brick"  # nothing restyled before Apply
    rig.poke("apply")
    rig.idle()
    ((same, prim),) = eng.blocks()
    assert same == block and prim.appearance.as_dict() == {"floor_height": 4.0, "window": "arched", "wall": "wood"}
    restyled = eng.digest()
    for bits in (1 << 7, 0, 0):  # A on the left controller: undo the restyle, not the block
        rig.tick((0.3, 0.6, 0.2), buttons=bits)
    ((same, prim),) = eng.blocks()
    assert same == block and prim.appearance.wall == "brick"
    frames = rig.finish()
    assert [f.press for f in frames if f.press] == ["generate", "apply", "undo"]
    assert [f.appearance for f in frames if f.appearance] == [
        {"wall": "wood"}, {"floor_height": 3.5}, {"floor_height": 4.0}, {"window": "arched"}]
    again = make_engine()
    again.run(frames)
    assert again.digest() == eng.digest() != restyled


def test_vr_apply_targets_the_block_last_grabbed(make_engine, tmp_path):
    """Two blocks; the first is moved (as the Move widgets do); Apply then restyles that one, not
    the newest, and the apply frame names it as its target."""
    from buildingsketch.engine.actions import move_block
    from buildingsketch.engine.apps.vr import vr_selection

    rig = _VRRig(make_engine, tmp_path)
    eng = rig.eng
    for cx in (-0.15, 0.15):
        rig.draw_square(cx)
        rig.poke("generate")
        rig.idle()
    (first, _), (second, _) = eng.blocks()
    assert vr_selection(eng) is None  # nothing grabbed yet: Apply takes the newest
    move_block(eng, first, by=(0.0, 0.0, 0.05))
    rig.idle(3)
    assert vr_selection(eng) == first
    rig.poke("wall:glass")
    rig.poke("apply")
    rig.idle()
    looks = {e: p.appearance.wall for e, p in eng.blocks()}
    assert looks == {first: "glass", second: "brick"}
    frames = rig.finish()
    assert [f.target for f in frames if f.press == "apply"] == [first]
