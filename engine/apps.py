"""The interactive apps: `buildingsketch desktop` (mouse, a window) and `buildingsketch vr`.

Both are thin loops: a device adapter makes an InputFrame per tick (engine/input/desktop.py,
engine/input/vr.py), the engine steps, the renderer (engine/render/renderer.py, attached to the engine
so the render system drives it) draws, and the picture goes to a window or the headset.
Frame times come from the device clock at input, are stored in the frame, and are all the engine
ever sees, so a recorded session replays exactly.
"""
from __future__ import annotations

import time

from buildingsketch.engine.cli import CLIError

WINDOW = (1280, 800)
DESKTOP_HELP = ("panels: click | drag: draw | Enter: generate | Backspace: cancel | Ctrl+Z/Y: undo/redo | M/D: move/draw mode | "
                "A: apply appearance to the selected block | "
                "H/V/E/G: horizontal/vertical/extruded/geometry plane | [ ]: plane height")


def _glfw_window(title: str, size=WINDOW, visible: bool = True):
    try:
        import glfw
    except ImportError:
        raise CLIError("the desktop app needs glfw: pip install glfw") from None
    if not glfw.init():
        raise CLIError("cannot open a window: no display (set DISPLAY, or run under Xvfb: "
                       "xvfb-run -s '-screen 0 1280x800x24' buildingsketch desktop)")
    glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
    glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
    glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
    glfw.window_hint(glfw.VISIBLE, glfw.TRUE if visible else glfw.FALSE)
    win = glfw.create_window(size[0], size[1], title, None, None)
    if not win:
        glfw.terminate()
        raise CLIError("cannot create an OpenGL 3.3 window on this display")
    glfw.make_context_current(win)
    glfw.swap_interval(1)
    return glfw, win


def _key_name(glfw, key: int, mods: int) -> str | None:
    names = {glfw.KEY_ENTER: "return", glfw.KEY_SPACE: "space", glfw.KEY_BACKSPACE: "backspace",
             glfw.KEY_ESCAPE: "escape", glfw.KEY_LEFT_BRACKET: "[", glfw.KEY_RIGHT_BRACKET: "]",
             glfw.KEY_PAGE_UP: "page_up", glfw.KEY_PAGE_DOWN: "page_down"}
    name = names.get(key)
    if name is None and glfw.KEY_A <= key <= glfw.KEY_Z:
        name = chr(ord("a") + key - glfw.KEY_A)
    if name is None:
        return None
    prefix = ("ctrl+" if mods & glfw.MOD_CONTROL else "") + ("shift+" if mods & glfw.MOD_SHIFT and mods & glfw.MOD_CONTROL else "")
    return prefix + name


def desktop_status(eng, desk) -> tuple[str, str | None]:
    """(status line, live label) for the desktop app: mode, blocks, drawing plane, the live
    prediction while a stroke is drawn, and the newest message (e.g. why a Generate was rejected)."""
    s = eng.session
    d = desk.describe()
    if d.get("mode") == "plane":
        plane = f"{d['kind']} plane" + (f" at {d['point'][1]:.2f} m" if d["kind"] == "horizontal" else "")
    else:
        plane = f"{d.get('mode')} surface"
    parts = [s.mode, f"{len(eng.blocks())} blocks", plane]
    label = None
    pred = s.live_prediction
    if pred is not None and (s.active_stroke is not None or s.pending_strokes):
        label = f"{pred.label or 'unrecognized'} {pred.confidence:.2f}"
        parts.append(f"looks like {label}")
    if s.messages:
        parts.append(s.messages[-1])
    return " | ".join(parts), label


def run_desktop(args, max_frames: int | None = None, script=None, on_frame=None) -> int:
    """The desktop app. `script(frame_no) -> (mouse_events, keys)` replaces the real mouse
    (tests drive the whole app with it); `max_frames` ends the loop; `on_frame(n, eng, renderer)`
    runs after each frame is drawn (tests and screenshots read the picture there)."""
    import signal

    import moderngl

    from buildingsketch.engine.input.desktop import DesktopInput
    from buildingsketch.engine.input.projection import Camera
    from buildingsketch.engine.render.renderer import Renderer
    from buildingsketch.engine.ui_panels import Panels, imgui_available

    eng = _open_engine(args)  # a bad --open scene fails here, with one line, before any window
    try:
        glfw, win = _glfw_window("buildingsketch")
    except BaseException:
        eng.close()
        raise
    mouse: list[dict] = []
    keys: list[str] = []
    stop: list[str] = []

    last_pos: list[tuple[float, float]] = []

    def on_button(_w, button, action, _mods):
        if button == glfw.MOUSE_BUTTON_LEFT:
            # where the pointer was at this event (the last motion event before it), not where it
            # is now: at a slow frame rate glfw.get_cursor_pos has already moved on
            x, y = last_pos[-1] if last_pos else glfw.get_cursor_pos(win)
            mouse.append({"type": "down" if action == glfw.PRESS else "up", "x": x, "y": y, "button": "left"})

    def on_move(_w, x, y):
        last_pos[:] = [(x, y)]
        mouse.append({"type": "move", "x": x, "y": y})

    def on_key(_w, key, _sc, action, mods):
        if action == glfw.PRESS:
            name = _key_name(glfw, key, mods)
            if name:
                keys.append(name)

    def on_term(_sig, _frame):  # SIGTERM: leave the loop; the finally below saves as on Ctrl+C
        stop.append("SIGTERM")

    old_term = signal.signal(signal.SIGTERM, on_term)
    glfw.set_mouse_button_callback(win, on_button)
    glfw.set_cursor_pos_callback(win, on_move)
    glfw.set_key_callback(win, on_key)
    ctx = moderngl.create_context()
    fb_w, fb_h = glfw.get_framebuffer_size(win)
    camera = Camera.looking_at((0.55, 0.65, 0.9), (0.0, 0.15, 0.0), width=WINDOW[0], height=WINDOW[1])
    renderer = Renderer((fb_w, fb_h), samples=4, ctx=ctx)
    renderer.camera, renderer.default_view = camera, "camera"
    eng.renderer = renderer
    desk = DesktopInput(camera, engine=eng)
    ok, why = imgui_available()
    panels = Panels(WINDOW) if ok else None
    args.panels = panels  # drivers (tests, the demo recording) click panel items by name
    if panels is None:
        print(f"no panels ({why}); the keyboard shortcuts work")
    else:
        renderer.overlay = panels.draw
    if getattr(args, "record", None):
        eng.start_recording(args.record)
    t0 = time.monotonic()
    last_t = -1.0
    n = 0
    status, label = desktop_status(eng, desk)
    print(DESKTOP_HELP)
    try:
        while not glfw.window_should_close(win) and not stop:
            glfw.poll_events()
            if script is not None:
                m, k = script(n)
                mouse.extend(m)
                keys.extend(k)
            # device clock: the frame's own time stamp; strictly increasing for the engine
            t = max(time.monotonic() - t0, last_t + 1e-4) if script is None else n / 90.0
            dt, last_t = t - max(last_t, 0.0), t
            press = appearance = target = None
            scene_mouse = list(mouse)
            if panels is not None:
                at = None
                if label is not None and desk.point is not None:
                    at = (label, *camera.to_pixel(desk.point))
                panels.selected = desk.selected
                ui = panels.frame(mouse, eng.session, dt=dt, status=status, label=at, engine=eng)
                press, appearance, target, scene_mouse = ui.press, ui.appearance, ui.target, ui.mouse
            frame = desk.frame(t, scene_mouse, keys, appearance=appearance, press=press, target=target)
            mouse.clear()
            keys.clear()
            renderer.guides = desk.guides()
            eng.step(frame)  # the render system draws the scene, then the panels (overlay hook)
            ctx.copy_framebuffer(ctx.screen, renderer._resolve)
            status, label = desktop_status(eng, desk)
            glfw.set_window_title(win, "buildingsketch | " + status)
            if on_frame is not None:
                on_frame(n, eng, renderer)
            glfw.swap_buffers(win)
            n += 1
            if max_frames is not None and n >= max_frames:
                break
    finally:
        signal.signal(signal.SIGTERM, old_term)
        _end_session(eng, args)
        result = eng
        if panels is not None:
            panels.release()
        renderer.release()
        glfw.destroy_window(win)
        glfw.terminate()
    if stop:
        print(f"{stop[0]}: session saved and closed")
    args.engine = result  # for tests: the engine after the session (closed by the caller)
    return 0


def _open_engine(args):
    from buildingsketch.engine import world

    path = getattr(args, "open", None)
    if not path:
        return world.Engine()
    from buildingsketch.engine.io.scene import load_scene

    return load_scene(path)


def _end_session(eng, args) -> None:
    """Close the recording (footer digest), land what is in flight, save the scene if asked."""
    if eng.recorder is not None:
        eng.stop_recording()
    eng.finish()
    if getattr(args, "save", None):
        from buildingsketch.engine.io.scene import save_scene

        save_scene(eng, args.save)


def run_vr(args, openvr_module=None, leap_module=None) -> int:
    """The VR app: OpenVR head/controllers + Leap hands in, stereo frames to the compositor.
    Written against pyopenvr's API; not run on hardware (none was available). Anything missing
    or failing at start-up (either library, the runtime, the service) is one line, exit 2."""
    from buildingsketch.engine.input.openvr_input import DeviceStartError
    from buildingsketch.engine.input.vr import start_vr

    eng = _open_engine(args)  # a bad --open scene fails first, before any device starts
    try:
        vr_in = start_vr(openvr_module, leap_module)  # OpenVR init (scene app) and the Leap connection
    except DeviceStartError as e:
        eng.close()
        raise CLIError(str(e)) from None
    return _vr_loop(args, eng, vr_in, vr_in.openvr.vr)  # pragma: no cover - needs a headset


def vr_step(eng, vr_in, t: float, poses=None) -> None:
    """One VR tick of input: devices -> InputFrame (presses from controller buttons and panel
    pokes included, so they are recorded) -> engine. The grip toggles the engine's own mode.
    Split out of the loop so tests drive it with fake OpenVR and Leap modules. With a renderer,
    the eyes show the panel where it was poked this frame and the hands (display only)."""
    from buildingsketch.engine.render.guides import Guides

    frame = vr_in.frame(t, poses=poses, mode=eng.session.mode)
    if eng.renderer is not None:
        eng.renderer.guides = Guides(panel=vr_in.panel, hands=list(frame.hands), panel_hover=vr_in.panel_hover)
    eng.step(frame)


def _vr_loop(args, eng, vr_in, openvr) -> int:  # pragma: no cover - needs a headset
    import moderngl
    import numpy as np

    from buildingsketch.engine.input.openvr_input import error_text, hmd34_to_matrix
    from buildingsketch.engine.input.projection import Camera
    from buildingsketch.engine.render.renderer import Renderer

    try:
        glfw, win = _glfw_window("buildingsketch VR", visible=False)  # only for a GL context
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
        _end_session(eng, args)
        eng.close()
        glfw.terminate()
    return 0


def _eye_camera(system, openvr, eye, head_m, w, h, np, Camera):  # pragma: no cover - needs a headset
    from buildingsketch.engine.input.openvr_input import hmd34_to_matrix

    eye_m = hmd34_to_matrix(system.getEyeToHeadTransform(eye))
    view = np.linalg.inv(head_m @ eye_m)
    proj = np.array([[system.getProjectionMatrix(eye, 0.01, 50.0).m[i][j] for j in range(4)] for i in range(4)])
    return Camera(view, proj, w, h)
