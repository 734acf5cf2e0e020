"""The VR app, `buildingsketch vr`: OpenVR head and controllers plus Leap hands in, stereo frames
to the compositor. A thin loop like the desktop app's (engine/apps/desktop.py): the device
adapter makes an InputFrame per tick, the engine steps, the renderer draws each eye.
"""
from __future__ import annotations

import time

from buildingsketch.engine.apps.common import end_session, glfw_window, open_engine
from buildingsketch.engine.cli import CLIError


def run_vr(args, openvr_module=None, leap_module=None) -> int:
    """The VR app: OpenVR head/controllers + Leap hands in, stereo frames to the compositor.
    Written against pyopenvr's API; not run on hardware (none was available). Anything missing
    or failing at start-up (either library, the runtime, the service) is one line, exit 2."""
    from buildingsketch.engine.input.openvr_input import DeviceStartError
    from buildingsketch.engine.input.vr import start_vr

    eng = open_engine(args)  # a bad --open scene fails first, before any device starts
    try:
        vr_in = start_vr(openvr_module, leap_module)  # OpenVR init (scene app) and the Leap connection
    except DeviceStartError as e:
        eng.close()
        raise CLIError(str(e)) from None
    return _vr_loop(args, eng, vr_in, vr_in.openvr.vr)  # pragma: no cover - needs a headset


def vr_selection(eng) -> int | None:
    """The block Apply restyles in VR: the one last grabbed with the Move widgets (the first of
    the newest move gesture's subtree) while it is alive, else None (the newest block)."""
    from buildingsketch.engine.commands import MoveBlocks

    alive = {e for e, _ in eng.blocks()}
    for cmd in reversed(eng.commands.done):
        if isinstance(cmd, MoveBlocks) and cmd.before:
            grabbed = next(iter(cmd.before))
            return grabbed if grabbed in alive else None
    return None


def vr_step(eng, vr_in, t: float, poses=None) -> None:
    """One VR tick of input: devices -> InputFrame (presses from controller buttons and panel
    pokes included, so they are recorded) -> engine. The grip toggles the engine's own mode.
    Split out of the loop so tests drive it with fake OpenVR and Leap modules. With a renderer,
    the eyes show the panel where it was poked this frame and the hands (display only)."""
    from buildingsketch.engine.render.guides import Guides

    frame = vr_in.frame(t, poses=poses, mode=eng.session.mode, current_appearance=eng.session.appearance.as_dict())
    if frame.press == "apply":  # only then: the selection walks the command history
        frame.target = vr_selection(eng)
    if eng.renderer is not None:
        a = eng.session.appearance
        eng.renderer.guides = Guides(panel=vr_in.panel, hands=list(frame.hands), panel_hover=vr_in.panel_hover,
                                     panel_chosen=(f"wall:{a.wall}", f"window:{a.window}"))
    eng.step(frame)


def _vr_loop(args, eng, vr_in, openvr) -> int:  # pragma: no cover - needs a headset
    import moderngl
    import numpy as np

    from buildingsketch.engine.input.openvr_input import error_text, hmd34_to_matrix
    from buildingsketch.engine.input.projection import Camera
    from buildingsketch.engine.render.renderer import Renderer

    try:
        glfw, win = glfw_window("buildingsketch VR", visible=False)  # only for a GL context
    except BaseException:
        vr_in.stop()
        eng.close()
        raise
    try:
        ctx = moderngl.create_context()
        system = openvr.VRSystem()
        w, h = system.getRecommendedRenderTargetSize()
        renderer = Renderer((w, h), samples=4, ctx=ctx)
        renderer.default_view = "camera"
        # one texture per eye: the renderer draws each eye in turn and the result is copied out
        eye_fbos = {eye: ctx.framebuffer(color_attachments=[ctx.texture((w, h), 4)])
                    for eye in (openvr.Eye_Left, openvr.Eye_Right)}
        compositor = openvr.VRCompositor()
    except Exception as e:  # OpenVRError subclasses (empty str()), moderngl errors
        vr_in.stop()
        eng.close()
        glfw.terminate()
        raise CLIError(f"VR could not start: {error_text(e)}") from None
    from buildingsketch.engine.render.preview import BlockPreview

    renderer.preview = BlockPreview()  # the faded block the ink looks like, as on the desktop
    eng.renderer = renderer
    vr_in.drawing_hand = eng.config.drawing_hand  # the other hand holds the panel
    if getattr(args, "record", None):
        eng.start_recording(args.record)
    t0 = time.monotonic()
    last_t = -1.0
    try:
        while not glfw.window_should_close(win):
            poses = compositor.waitGetPoses()[0]  # blocks until the compositor wants a frame
            t = max(time.monotonic() - t0, last_t + 1e-4)
            last_t = t
            head_m = hmd34_to_matrix(poses[openvr.k_unTrackedDeviceIndex_Hmd].mDeviceToAbsoluteTracking)
            eye = openvr.Eye_Left
            renderer.camera = _eye_camera(system, openvr, eye, head_m, w, h, np, Camera)
            vr_step(eng, vr_in, t, poses)  # the render system draws the left eye
            for eye, fbo in eye_fbos.items():
                if eye != openvr.Eye_Left:
                    renderer.camera = _eye_camera(system, openvr, eye, head_m, w, h, np, Camera)
                    renderer.draw(eng)
                ctx.copy_framebuffer(fbo, renderer._resolve)
                tex = openvr.Texture_t()
                tex.handle = fbo.color_attachments[0].glo
                tex.eType = openvr.TextureType_OpenGL
                tex.eColorSpace = openvr.ColorSpace_Gamma
                compositor.submit(eye, tex)
            glfw.poll_events()
    except openvr.OpenVRError as e:  # the headset or SteamVR went away: the session is saved below
        raise CLIError(f"VR session ended: {error_text(e)}") from None
    finally:
        vr_in.stop()
        end_session(eng, args)
        eng.close()
        renderer.release()  # and the preview's worker
        glfw.terminate()
    return 0


def _eye_camera(system, openvr, eye, head_m, w, h, np, Camera):  # pragma: no cover - needs a headset
    from buildingsketch.engine.input.openvr_input import hmd34_to_matrix

    eye_m = hmd34_to_matrix(system.getEyeToHeadTransform(eye))
    view = np.linalg.inv(head_m @ eye_m)
    proj = np.array([[system.getProjectionMatrix(eye, 0.01, 50.0).m[i][j] for j in range(4)] for i in range(4)])
    return Camera(view, proj, w, h)
