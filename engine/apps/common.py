"""What the desktop and VR apps share: a GLFW window (or, for VR, a hidden one for the GL
context), opening the engine (optionally from a saved scene) and ending a session cleanly."""
from __future__ import annotations

from buildingsketch.engine.cli import CLIError

WINDOW = (1280, 800)


def glfw_window(title: str, size=WINDOW, visible: bool = True):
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


def open_engine(args):
    from buildingsketch.engine import world

    path = getattr(args, "open", None)
    if not path:
        return world.Engine()
    from buildingsketch.engine.io.scene import load_scene

    return load_scene(path)


def end_session(eng, args) -> None:
    """Close the recording (footer digest), land what is in flight, save the scene if asked."""
    if eng.recorder is not None:
        eng.stop_recording()
    eng.finish()
    if getattr(args, "save", None):
        from buildingsketch.engine.io.scene import save_scene

        save_scene(eng, args.save)
