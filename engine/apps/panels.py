"""The desktop app's panels (the paper's Fig. 2c) and status line, drawn with Dear ImGui
(imgui-bundle) through moderngl.

`Panels.frame(mouse, session, ...)` feeds this tick's mouse events to ImGui, lays out the Basic
panel (Draw, Generate, Move, Cancel, Undo, Redo), the Appearance panel (wall material, window
type, floor height, Apply) and the status line (newest message, live prediction, plane), and
returns a `PanelInput`: the press and appearance change to put into this tick's InputFrame (so a
click is recorded and replays like a key) and the mouse events left for drawing (those that
began on a panel belong to it). `draw(renderer)` is the renderer's overlay hook: it renders the
ImGui draw data into the renderer's framebuffer, so the same picture reaches the window and any
headless read-back.

ImGui is driven only by the events given here (no glfw backend): the same code runs in the
window and in headless tests. Nothing here touches simulation state; the panels only read the
session to show it.
"""
from __future__ import annotations

import ctypes
from dataclasses import dataclass, field

import numpy as np

WALLS = ("brick", "concrete", "stucco", "glass", "wood")
WINDOWS = ("rect", "arched", "ribbon", "none")
BASIC = (("Draw", "draw"), ("Generate", "generate"), ("Move", "move"),
         ("Cancel", "cancel"), ("Undo", "undo"), ("Redo", "redo"))
FLOOR_RANGE = (2.0, 6.0)  # metres: the control's span (the input system accepts 0.5-20)
FLOOR_STEP = 0.1  # metres per - / + press
FLOOR_SPEED = 0.02  # metres per pixel dragged: 0.1 m per 5 px, the whole span in 200 px
FLOOR_BUTTON = 20  # pixels: the - and + buttons' width

_VS = """
#version 330
uniform mat4 proj;
in vec2 in_pos;
in vec2 in_uv;
in vec4 in_col;
out vec2 v_uv;
out vec4 v_col;
void main() {
    v_uv = in_uv;
    v_col = in_col;
    gl_Position = proj * vec4(in_pos, 0.0, 1.0);
}
"""

_FS = """
#version 330
uniform sampler2D tex;
in vec2 v_uv;
in vec4 v_col;
out vec4 f_color;
void main() { f_color = v_col * texture(tex, v_uv); }
"""


@dataclass
class PanelInput:
    press: str | None = None
    appearance: dict | None = None
    target: int | None = None  # with press "apply": the selected block
    mouse: list = field(default_factory=list)  # events for drawing (not taken by a panel)


def imgui_available() -> tuple[bool, str]:
    try:
        from imgui_bundle import imgui  # noqa: F401
    except Exception as e:  # ImportError, or a binary that does not load here
        return False, f"the desktop panels need imgui-bundle (pip install imgui-bundle): {e}"
    return True, ""


class Panels:
    """Dear ImGui panels for one window of `size` (pixels; mouse coordinates in the same units)."""

    def __init__(self, size: tuple[int, int]):
        from imgui_bundle import imgui

        self.imgui = imgui
        self.size = (int(size[0]), int(size[1]))
        self._ctx = imgui.create_context()
        imgui.set_current_context(self._ctx)
        io = imgui.get_io()
        io.set_ini_filename("")  # no imgui.ini next to the user's files
        io.display_size = self.size
        io.backend_flags |= imgui.BackendFlags_.renderer_has_textures
        io.config_flags |= imgui.ConfigFlags_.no_mouse_cursor_change
        imgui.style_colors_light()
        self._rects: list[tuple[float, float, float, float]] = []  # panel windows (x0, y0, x1, y1)
        self._owns = False  # a button press that began on a panel: its events are the panel's
        self._scene_down = False  # a press that began in the scene (a stroke): the scene's until up
        self._gl = None  # (program, vbo, ibo, vao) once a GL context is given
        self._textures: dict[int, object] = {}
        self.selected: int | None = None  # the block Apply restyles (the app sets it: last clicked in Move mode)
        self.clicks: list[str] = []  # every press the panels made (tests)
        self.items: dict[str, tuple[float, float, float, float]] = {}  # laid-out items by name
        self.frames = 0

    # -- input ---------------------------------------------------------------------------------
    def over_panel(self, x: float, y: float) -> bool:
        return any(x0 <= x <= x1 and y0 <= y <= y1 for x0, y0, x1, y1 in self._rects)

    def _route(self, mouse) -> list:
        """Events for the scene: all but those of a press that began on a panel (or an open
        combo list), and moves over a panel while no stroke is drawn
        (so the cursor and plane stay where the pen left them)."""
        io = self.imgui.get_io()
        scene = []
        for ev in mouse:
            x, y = float(ev["x"]), float(ev["y"])
            io.add_mouse_pos_event(x, y)
            kind = ev.get("type")
            over = self.over_panel(x, y)
            if kind in ("down", "up") and ev.get("button", "left") == "left":
                if kind == "down" and over and not self._scene_down:
                    self._owns = True
                if self._owns:
                    io.add_mouse_button_event(0, kind == "down")
                    if kind == "up":
                        self._owns = False
                    continue
                self._scene_down = kind == "down"
            elif self._owns or (over and not self._scene_down):
                continue
            scene.append(ev)
        return scene

    # -- one tick -------------------------------------------------------------------------------
    def frame(self, mouse, session=None, dt: float = 1 / 60, status: str = "", label: tuple | None = None,
              engine=None) -> PanelInput:
        """Feed `mouse`, lay out the panels for `session`, return what goes into the frame.
        `label`: (text, pixel x, pixel y) drawn beside the pen (the live prediction)."""
        imgui = self.imgui
        imgui.set_current_context(self._ctx)
        io = imgui.get_io()
        io.delta_time = max(float(dt), 1e-4)
        out = PanelInput()
        out.mouse = self._route(mouse)
        imgui.new_frame()
        rects = []
        mode = getattr(session, "mode", "draw")
        imgui.set_next_window_pos((10, 10), imgui.Cond_.always)
        imgui.begin("Basic", None, imgui.WindowFlags_.no_collapse | imgui.WindowFlags_.always_auto_resize
                    | imgui.WindowFlags_.no_move)
        for i, (text, press) in enumerate(BASIC):
            if i % 3:
                imgui.same_line()
            active = press == mode
            if active:
                imgui.push_style_color(imgui.Col_.button, (0.45, 0.65, 0.95, 1.0))
            if imgui.button(f"{text}##basic", (78, 0)) and out.press is None:
                out.press = press
            self._item(text)
            if active:
                imgui.pop_style_color()
        rects.append(self._window_rect())
        imgui.end()

        app = getattr(session, "appearance", None)
        wall = getattr(app, "wall", "brick")
        window = getattr(app, "window", "rect")
        floor = float(getattr(app, "floor_height", 3.0))
        imgui.set_next_window_pos((10, 100), imgui.Cond_.always)
        imgui.begin("Appearance", None, imgui.WindowFlags_.no_collapse | imgui.WindowFlags_.always_auto_resize
                    | imgui.WindowFlags_.no_move)
        change: dict = {}
        imgui.push_item_width(140)
        for key, name, choices, cur in (("wall", "wall material", WALLS, wall), ("window", "window type", WINDOWS, window)):
            opened = imgui.begin_combo(name, cur)
            self._item(key)
            if opened:
                rects.append(self._window_rect())  # the open list is a popup window outside the panel
                for c in choices:
                    if imgui.selectable(c, c == cur)[0] and c != cur:
                        change[key] = c
                    self._item(f"{key}:{c}")
                imgui.end_combo()
        imgui.pop_item_width()
        fv = self._floor_height(floor)
        if fv is not None:
            change["floor_height"] = fv
        target = self._apply_target(engine)
        what = "no block yet" if target is None else f"block {target[0]} ({target[1]})"
        if imgui.button("Apply##appearance", (120, 0)) and out.press is None and target is not None:
            out.press, out.target = "apply", target[0]
        self._item("Apply")
        imgui.same_line()
        imgui.text_disabled(f"to {what}")
        rects.append(self._window_rect())
        imgui.end()
        if change:
            out.appearance = change

        # status line along the bottom: newest message, live prediction, plane
        w, h = self.size
        imgui.set_next_window_pos((0, h - 30), imgui.Cond_.always)
        imgui.set_next_window_size((w, 30), imgui.Cond_.always)
        imgui.begin("status", None, imgui.WindowFlags_.no_decoration | imgui.WindowFlags_.no_move
                    | imgui.WindowFlags_.no_saved_settings)
        imgui.text(status)
        rects.append(self._window_rect())
        imgui.end()
        if label is not None:
            text, lx, ly = label
            dl = imgui.get_foreground_draw_list()
            tw = imgui.calc_text_size(text)
            dl.add_rect_filled((lx + 14, ly - 22), (lx + 22 + tw.x, ly - 18 + tw.y),
                               imgui.get_color_u32((1.0, 1.0, 1.0, 0.85)), 4.0)
            dl.add_text((lx + 18, ly - 20), imgui.get_color_u32((0.05, 0.15, 0.55, 1.0)), text)
        imgui.render()
        self._rects = rects
        if out.press:
            self.clicks.append(out.press)
        self.frames += 1
        return out

    def _floor_height(self, floor: float) -> float | None:
        """The floor height control: a drag field between - and + buttons (0.1 m a press).
        A slider would jump to the clicked point, so a click meant to grab it changed the
        value; a drag field changes only as the pointer moves. Text entry is off (the panels
        get no keyboard). Returns the new value, or None."""
        imgui = self.imgui
        lo, hi = FLOOR_RANGE
        out = None
        if imgui.button("-##floor", (FLOOR_BUTTON, 0)):
            out = floor - FLOOR_STEP
        self._item("floor_height:-")
        imgui.same_line(0, 2)
        imgui.push_item_width(140 - 2 * (FLOOR_BUTTON + 2))
        ch, fv = imgui.drag_float("##floor height", floor, FLOOR_SPEED, lo, hi, "%.1f",
                                  imgui.SliderFlags_.always_clamp | imgui.SliderFlags_.no_input)
        self._item("floor_height")
        imgui.pop_item_width()
        if ch:
            out = fv
        imgui.same_line(0, 2)
        if imgui.button("+##floor", (FLOOR_BUTTON, 0)):
            out = floor + FLOOR_STEP
        self._item("floor_height:+")
        imgui.same_line()
        imgui.text("floor height (m)")
        if out is None:
            return None
        out = round(min(max(float(out), lo), hi), 1)
        return out if abs(out - floor) > 1e-6 else None

    def _item(self, name: str) -> None:
        """Where the last laid-out item is (window pixels): `items[name]` = (x0, y0, x1, y1).
        Drivers of the app (tests, the demo recording) click items by name through it."""
        a, b = self.imgui.get_item_rect_min(), self.imgui.get_item_rect_max()
        self.items[name] = (a.x, a.y, b.x, b.y)

    def click_at(self, name: str) -> tuple[float, float]:
        x0, y0, x1, y1 = self.items[name]
        return (x0 + x1) / 2.0, (y0 + y1) / 2.0

    def _window_rect(self):
        p, s = self.imgui.get_window_pos(), self.imgui.get_window_size()
        return (p.x, p.y, p.x + s.x, p.y + s.y)

    def _apply_target(self, engine):
        """(block, type) Apply restyles: the selected block while alive, else the newest alive
        one (looked up from the newest back, not by listing every block each frame)."""
        if engine is None:
            return None
        from buildingsketch.components import Primitive

        try:
            blocks = engine.session.blocks
            order = [self.selected] if self.selected is not None and self.selected in blocks else []
            order += reversed(blocks)
            for e in order:
                p = engine.try_component(e, Primitive)
                if p is not None and p.alive:
                    return e, p.block_type
        except Exception:  # a closed engine
            return None
        return None

    # -- drawing (the renderer's overlay hook) -------------------------------------------------
    def draw(self, renderer) -> None:
        imgui = self.imgui
        imgui.set_current_context(self._ctx)
        dd = imgui.get_draw_data()
        if dd is None:
            return
        ctx = renderer.ctx
        if self._gl is None:
            prog = ctx.program(vertex_shader=_VS, fragment_shader=_FS)
            vbo = ctx.buffer(reserve=1 << 16, dynamic=True)
            ibo = ctx.buffer(reserve=1 << 16, dynamic=True)
            vao = ctx.vertex_array(prog, [(vbo, "2f 2f 4f1", "in_pos", "in_uv", "in_col")], index_buffer=ibo,
                                   index_element_size=4)
            self._gl = (prog, vbo, ibo, vao)
        prog, vbo, ibo, vao = self._gl
        self._update_textures(ctx)
        fw, fh = renderer.size
        w, h = self.size
        sx, sy = fw / w, fh / h
        proj = np.array([[2.0 / w, 0, 0, -1.0], [0, -2.0 / h, 0, 1.0], [0, 0, -1.0, 0], [0, 0, 0, 1.0]],
                        dtype=np.float32)
        prog["proj"].write(proj.T.tobytes())
        prog["tex"].value = 0
        ctx.enable(ctx.BLEND)
        ctx.blend_func = ctx.SRC_ALPHA, ctx.ONE_MINUS_SRC_ALPHA
        ctx.disable(ctx.DEPTH_TEST)
        try:
            for cl in dd.cmd_lists:
                vbytes = ctypes.string_at(cl.vtx_buffer.data_address(), cl.vtx_buffer.size() * imgui.VERTEX_SIZE)
                ibytes = ctypes.string_at(cl.idx_buffer.data_address(), cl.idx_buffer.size() * imgui.INDEX_SIZE)
                if len(vbytes) > vbo.size:
                    vbo.orphan(len(vbytes) * 2)
                if len(ibytes) > ibo.size:
                    ibo.orphan(len(ibytes) * 2)
                vbo.write(vbytes)
                ibo.write(ibytes)
                for cmd in cl.cmd_buffer:
                    tex = self._textures.get(cmd.tex_ref.get_tex_id())
                    if tex is None or not cmd.elem_count:
                        continue
                    tex.use(location=0)
                    x0, y0, x1, y1 = cmd.clip_rect
                    ctx.scissor = (int(x0 * sx), int(fh - y1 * sy), int((x1 - x0) * sx), int((y1 - y0) * sy))
                    renderer._render(vao, ctx.TRIANGLES, int(cmd.elem_count), first=int(cmd.idx_offset))
        finally:
            ctx.scissor = None
            ctx.disable(ctx.BLEND)
            ctx.enable(ctx.DEPTH_TEST)

    def _update_textures(self, ctx) -> None:
        imgui = self.imgui
        for tex in imgui.get_platform_io().textures:
            st = tex.status
            if st == imgui.ImTextureStatus.ok:
                continue
            if st in (imgui.ImTextureStatus.want_create, imgui.ImTextureStatus.want_updates):
                pixels = np.ascontiguousarray(tex.get_pixels_array(), dtype=np.uint8).tobytes()
                gl = self._textures.get(tex.tex_id) if tex.tex_id else None
                if gl is None or gl.size != (tex.width, tex.height):
                    if gl is not None:
                        del self._textures[tex.tex_id]
                        gl.release()
                    gl = ctx.texture((tex.width, tex.height), 4, pixels)
                    gl.filter = (ctx.LINEAR, ctx.LINEAR)
                    gl.repeat_x = gl.repeat_y = False
                    tex.set_tex_id(gl.glo)
                    self._textures[gl.glo] = gl
                else:  # whole-texture upload: simpler than per-rectangle, and rare (new glyphs)
                    gl.write(pixels)
                tex.set_status(imgui.ImTextureStatus.ok)
            elif st == imgui.ImTextureStatus.want_destroy:
                gl = self._textures.pop(tex.tex_id, None)
                if gl is not None:
                    gl.release()
                tex.set_tex_id(0)
                tex.set_status(imgui.ImTextureStatus.destroyed)

    def release(self) -> None:
        if self._gl is not None:
            for obj in self._gl[::-1]:
                obj.release()
            self._gl = None
        for gl in self._textures.values():
            gl.release()
        self._textures.clear()
        self.imgui.destroy_context(self._ctx)
