"""The desktop app, `buildingsketch desktop` (mouse, keyboard, a window); `buildingsketch vr` is
engine/apps/vr.py.

Both are thin loops: a device adapter makes an InputFrame per tick (engine/input/desktop.py,
engine/input/vr.py), the engine steps, the renderer (engine/render/renderer.py, attached to the engine
so the render system drives it) draws, and the picture goes to a window or the headset.
Frame times come from the device clock at input, are stored in the frame, and are all the engine
ever sees, so a recorded session replays exactly.

The desktop loop per tick: the view first (OrbitView: orbit, pan, zoom, frame, reset; view state,
never recorded), then the panels, then the adapter casts this tick's pixels through the camera
the user now sees into the frame; the engine steps (the render system updates the live preview
and draws); `Renderer.present` puts the picture into the window.
"""
from __future__ import annotations

import time

from buildingsketch.engine.apps.common import WINDOW, end_session, glfw_window, open_engine

DESKTOP_HELP = ("panels: click | drag: draw | right-drag: orbit | middle- or shift+right-drag: pan | scroll: zoom | "
                "F: frame the scene | Home: reset the view | Enter: generate | Backspace: cancel | Ctrl+Z/Y: undo/redo | M/D: move/draw mode | "
                "A: apply appearance to the selected block | "
                "H/V/E/G: horizontal/vertical/extruded/geometry plane | [ ]: plane height")


def _key_name(glfw, key: int, mods: int) -> str | None:
    names = {glfw.KEY_ENTER: "return", glfw.KEY_SPACE: "space", glfw.KEY_BACKSPACE: "backspace",
             glfw.KEY_ESCAPE: "escape", glfw.KEY_LEFT_BRACKET: "[", glfw.KEY_RIGHT_BRACKET: "]",
             glfw.KEY_PAGE_UP: "page_up", glfw.KEY_PAGE_DOWN: "page_down", glfw.KEY_HOME: "home"}
    name = names.get(key)
    if name is None and glfw.KEY_A <= key <= glfw.KEY_Z:
        name = chr(ord("a") + key - glfw.KEY_A)
    if name is None:
        return None
    prefix = ("ctrl+" if mods & glfw.MOD_CONTROL else "") + ("shift+" if mods & glfw.MOD_SHIFT and mods & glfw.MOD_CONTROL else "")
    return prefix + name


def desktop_status(eng, desk, preview=None) -> tuple[str, str | None]:
    """(status line, live label) for the desktop app: mode, blocks, drawing plane, the live
    prediction while a stroke is drawn (once the strokes are finished, the preview's own
    recognition of them, when it has one), and the newest message (e.g. why a Generate was
    rejected)."""
    s = eng.session
    d = desk.describe()
    if d.get("mode") == "plane":
        plane = f"{d['kind']} plane" + (f" at {d['point'][1]:.2f} m" if d["kind"] == "horizontal" else "")
    else:
        plane = f"{d.get('mode')} surface"
    parts = [s.mode, f"{len(eng.blocks())} blocks", plane]
    label = None
    pred = s.live_prediction
    final = getattr(preview, "prediction", None)
    if final is not None and s.active_stroke is None:
        label = f"{final[0] or 'unrecognized'} {final[1]:.2f}"
    elif pred is not None and (s.active_stroke is not None or s.pending_strokes):
        label = f"{pred.label or 'unrecognized'} {pred.confidence:.2f}"
    if label is not None:
        parts.append(f"looks like {label}")
    if s.messages:
        parts.append(s.messages[-1])
    return " | ".join(parts), label


def scene_bounds(eng, renderer):
    """(lo, hi) of what `f` frames: the blocks and the ink on show, or None when there is neither."""
    import numpy as np

    from buildingsketch.components import Stroke

    boxes = []
    if renderer.block_ids:
        boxes.append(renderer.bounds())
    s = eng.session
    for e in list(s.pending_strokes) + ([s.active_stroke] if s.active_stroke is not None else []):
        st = eng.try_component(e, Stroke)
        pts = st.points if st is not None and len(st.points) else None
        if st is not None and st.samples:
            pts = np.array([x[1] for x in st.samples], dtype=np.float64).reshape(-1, 3)
        if pts is not None and len(pts):
            boxes.append(np.stack([pts.min(axis=0), pts.max(axis=0)]))
    if not boxes:
        return None
    b = np.stack(boxes)
    return b[:, 0].min(axis=0), b[:, 1].max(axis=0)


def run_desktop(args, max_frames: int | None = None, script=None, on_frame=None) -> int:
    """The desktop app. `script(frame_no) -> (mouse_events, keys)` replaces the real mouse
    (tests drive the whole app with it); `max_frames` ends the loop; `on_frame(n, eng, renderer)`
    runs after each frame is drawn (tests and screenshots read the picture there)."""
    import signal

    import moderngl

    from buildingsketch.engine.input.desktop import HOME_EYE, HOME_TARGET, DesktopInput, OrbitView
    from buildingsketch.engine.input.projection import Camera
    from buildingsketch.engine.render.preview import BlockPreview
    from buildingsketch.engine.render.renderer import Renderer, is_software
    from buildingsketch.engine.apps.panels import Panels, imgui_available

    eng = open_engine(args)  # a bad --open scene fails here, with one line, before any window
    try:
        glfw, win = glfw_window("buildingsketch")
    except BaseException:
        eng.close()
        raise
    mouse: list[dict] = []
    keys: list[str] = []
    stop: list[str] = []

    last_pos: list[tuple[float, float]] = []
    buttons = {glfw.MOUSE_BUTTON_LEFT: "left", glfw.MOUSE_BUTTON_RIGHT: "right", glfw.MOUSE_BUTTON_MIDDLE: "middle"}

    def _pos():
        # where the pointer was at this event (the last motion event before it), not where it
        # is now: at a slow frame rate glfw.get_cursor_pos has already moved on
        return last_pos[-1] if last_pos else glfw.get_cursor_pos(win)

    def on_button(_w, button, action, mods):
        name = buttons.get(button)
        if name is not None and action in (glfw.PRESS, glfw.RELEASE):
            x, y = _pos()
            ev = {"type": "down" if action == glfw.PRESS else "up", "x": x, "y": y, "button": name}
            if name != "left" and mods & glfw.MOD_SHIFT:
                ev["shift"] = True  # shift+right-drag pans
            mouse.append(ev)

    def on_scroll(_w, _dx, dy):
        x, y = _pos()
        mouse.append({"type": "scroll", "x": x, "y": y, "dy": float(dy)})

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
    glfw.set_scroll_callback(win, on_scroll)
    glfw.set_key_callback(win, on_key)
    ctx = moderngl.create_context()
    fb_w, fb_h = glfw.get_framebuffer_size(win)
    camera = Camera.looking_at(HOME_EYE, HOME_TARGET, width=WINDOW[0], height=WINDOW[1])
    view = OrbitView(camera, HOME_EYE, HOME_TARGET)
    args.view = view  # drivers (tests) project their strokes through the live camera
    renderer = Renderer((fb_w, fb_h), samples=4, ctx=ctx)
    renderer.camera, renderer.default_view = camera, "camera"
    renderer.resolve_each_frame = False  # present() puts each frame into the window
    # on a software renderer AO's extra pass over the blocks would halve the frame rate while
    # orbiting or dragging: it comes in when the view holds still (a GPU draws it every frame)
    renderer.ao_while_moving = not is_software(ctx)
    renderer.preview = BlockPreview()  # the faded block the ink looks like (display only)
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
    status, label = desktop_status(eng, desk, renderer.preview)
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
            # the view first: this tick's pixels are cast through the camera the user now sees
            view.handle(mouse, keys, over_panel=panels.over_panel if panels is not None else None,
                        pen_down=desk.down, pick=desk.project, bounds=lambda: scene_bounds(eng, renderer))
            scene_mouse = list(mouse)
            if panels is not None:
                at = None  # the live label beside the pen, until the preview shows it on its block
                if label is not None and desk.point is not None and renderer.preview.shown is None:
                    at = (label, *camera.to_pixel(desk.point))
                panels.selected = desk.selected
                ui = panels.frame(mouse, eng.session, dt=dt, status=status, label=at, engine=eng)
                press, appearance, target, scene_mouse = ui.press, ui.appearance, ui.target, ui.mouse
            frame = desk.frame(t, scene_mouse, keys, appearance=appearance, press=press, target=target)
            mouse.clear()
            keys.clear()
            guides = desk.guides()
            guides.camera = camera  # the cursor keeps its size on screen whatever the zoom
            renderer.guides = guides
            eng.step(frame)  # the render system draws the scene, then the panels (overlay hook)
            renderer.present(ctx.screen)
            status, label = desktop_status(eng, desk, renderer.preview)
            glfw.set_window_title(win, "buildingsketch | " + status)
            if on_frame is not None:
                on_frame(n, eng, renderer)
            glfw.swap_buffers(win)
            n += 1
            if max_frames is not None and n >= max_frames:
                break
    finally:
        signal.signal(signal.SIGTERM, old_term)
        end_session(eng, args)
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
