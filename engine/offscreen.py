"""Headless rendering with moderngl over EGL (no window, no display server needed).

`Renderer` is the object the render system drives (`engine.renderer`): `update_block(entity,
mesh, alive)` uploads (or drops) one block's GPU buffers — only when the system says the block
changed — and `draw(engine)` draws a frame into an offscreen framebuffer: Lambert + ambient
shading by material colour (walls coloured by each block's appearance, see engine/palette.py), a
ground plane with a 5 cm grid, and a camera that frames every block from a 3/4 view (or from
straight above with `view="top"`). `read_image()` returns the frame as a Pillow image.

`render_pngs(engine, out_dir)` renders `render.png` (3/4 view) and `render_top.png` (plan view),
1280x800, opaque, and returns the file names written.

The GL context is created once per process (`moderngl.create_standalone_context(backend="egl")`).
Where that fails (no libEGL, no Mesa/GPU driver) every entry point raises a RuntimeError saying
what is missing; nothing crashes at import time.
"""
from __future__ import annotations

import io
import os
import threading
import time

import numpy as np

from buildingsketch.engine.input.projection import look_at, orthographic, perspective

from buildingsketch.engine.mesh import MATERIALS, Mesh
from buildingsketch.engine.palette import BACKGROUND_RGB, GRID_RGB, GROUND_RGB, palette, wall_kind

DEFAULT_SIZE = (1280, 800)
GRID_STEP = 0.05  # workspace metres (5 m at 1:100)

_ctx = None
_ctx_error: str | None = None
_ctx_lock = threading.Lock()


def get_context():
    """The process-wide standalone EGL context (created on first use)."""
    global _ctx, _ctx_error
    with _ctx_lock:
        if _ctx is not None:
            return _ctx
        if _ctx_error is not None:
            raise RuntimeError(_ctx_error)
        try:
            import moderngl
        except ImportError as e:
            _ctx_error = f"headless rendering needs the 'moderngl' package ({e})"
            raise RuntimeError(_ctx_error) from None
        try:
            _ctx = moderngl.create_standalone_context(backend="egl")
        except Exception as e:
            _ctx_error = ("headless rendering needs an EGL-capable OpenGL 3.3 driver (libEGL plus Mesa "
                          "llvmpipe or a GPU driver, e.g. apt-get install libegl1 libgl1-mesa-dri): "
                          f"moderngl.create_standalone_context(backend='egl') failed: {type(e).__name__}: {e}")
            raise RuntimeError(_ctx_error) from None
        return _ctx


def egl_available() -> tuple[bool, str]:
    """(True, renderer name) or (False, why not)."""
    try:
        ctx = get_context()
    except RuntimeError as e:
        return False, str(e)
    return True, str(ctx.info.get("GL_RENDERER", "?"))


_BLOCK_VS = """
#version 330
uniform mat4 mvp;
uniform vec4 palette[%d];
in vec3 in_pos;
in vec3 in_normal;
in float in_mat;
out vec3 v_normal;
out vec3 v_color;
void main() {
    gl_Position = mvp * vec4(in_pos, 1.0);
    v_normal = in_normal;
    v_color = palette[int(in_mat + 0.5)].rgb;
}
""" % len(MATERIALS)

_BLOCK_FS = """
#version 330
uniform vec3 light_dir;
uniform float ambient;
in vec3 v_normal;
in vec3 v_color;
out vec4 f_color;
void main() {
    vec3 n = normalize(v_normal);
    if (!gl_FrontFacing) n = -n;
    float d = max(dot(n, light_dir), 0.0);
    f_color = vec4(v_color * (ambient + (1.0 - ambient) * d), 1.0);
}
"""

_GROUND_VS = """
#version 330
uniform mat4 mvp;
in vec3 in_pos;
out vec2 v_xz;
void main() {
    gl_Position = mvp * vec4(in_pos, 1.0);
    v_xz = in_pos.xz;
}
"""

_GROUND_FS = """
#version 330
uniform float step;
uniform vec3 ground;
uniform vec3 grid;
in vec2 v_xz;
out vec4 f_color;
void main() {
    vec2 g = v_xz / step;
    vec2 w = fwidth(g);
    vec2 l = abs(fract(g - 0.5) - 0.5) / max(w, vec2(1e-6));
    float line = 1.0 - min(min(l.x, l.y), 1.0);
    vec2 a = abs(v_xz) / max(fwidth(v_xz), vec2(1e-6));
    float axis = 1.0 - min(min(a.x, a.y) / 1.5, 1.0);
    vec3 c = mix(ground, grid, max(line, axis));
    f_color = vec4(c, 1.0);
}
"""


def block_vertex_data(mesh: Mesh) -> np.ndarray:
    """Interleaved float32 (3F, 7): position, flat face normal, material id."""
    from buildingsketch.engine.export import flat_split

    pos, nrm = flat_split(mesh)
    mat = np.repeat(mesh.materials.astype(np.float32), 3)[:, None]
    return np.ascontiguousarray(np.concatenate([pos, nrm, mat], axis=1), dtype=np.float32)


class Renderer:
    """Offscreen renderer of an engine's blocks (see the module docstring)."""

    def __init__(self, size: tuple[int, int] = DEFAULT_SIZE, samples: int = 4, ctx=None):
        self.ctx = ctx if ctx is not None else get_context()
        self.size = (int(size[0]), int(size[1]))
        ctx = self.ctx
        self._block_prog = ctx.program(vertex_shader=_BLOCK_VS, fragment_shader=_BLOCK_FS)
        self._ground_prog = ctx.program(vertex_shader=_GROUND_VS, fragment_shader=_GROUND_FS)
        self._ground_vbo = ctx.buffer(reserve=6 * 3 * 4, dynamic=True)
        self._ground_vao = ctx.vertex_array(self._ground_prog, [(self._ground_vbo, "3f", "in_pos")])
        samples = int(min(samples, getattr(ctx, "max_samples", 0) or 0))
        self.samples = samples if samples >= 2 else 0
        # a texture, not a renderbuffer, so the VR app can hand it to the compositor
        self._resolve = ctx.framebuffer(color_attachments=[ctx.texture(self.size, 4)],
                                        depth_attachment=ctx.depth_renderbuffer(self.size))
        if self.samples:
            self._fbo = ctx.framebuffer(color_attachments=[ctx.renderbuffer(self.size, samples=self.samples)],
                                        depth_attachment=ctx.depth_renderbuffer(self.size, samples=self.samples))
        else:
            self._fbo = self._resolve
        self._blocks: dict[int, tuple] = {}  # entity -> (vbo, vao, vertex count, bbox (2, 3))
        self.uploads = 0  # how many update_block calls uploaded geometry (tests check re-use)
        self.frames = 0
        self.last_draw_ms = 0.0
        self.camera = None  # a projection.Camera for view "camera" (the desktop and VR apps)
        self.default_view = "three_quarter"

    # -- the render system's interface ----------------------------------------------------
    def update_block(self, entity: int, mesh: Mesh | None, alive: bool) -> None:
        self._drop(entity)
        if not alive or mesh is None or not len(mesh.faces):
            return
        data = block_vertex_data(mesh)
        vbo = self.ctx.buffer(data.tobytes())
        vao = self.ctx.vertex_array(self._block_prog, [(vbo, "3f 3f 1f", "in_pos", "in_normal", "in_mat")])
        self._blocks[int(entity)] = (vbo, vao, len(data), mesh.bbox().astype(np.float64))
        self.uploads += 1

    def draw(self, engine=None, view: str | None = None) -> None:
        t0 = time.perf_counter()
        view = view or self.default_view
        ctx = self.ctx
        mvp, light, ground_half, centre = self._camera(view)
        self._fbo.use()
        ctx.enable(ctx.DEPTH_TEST)
        ctx.disable(ctx.CULL_FACE)
        ctx.clear(*BACKGROUND_RGB, alpha=1.0, depth=1.0)
        mvp_bytes = mvp.T.astype(np.float32).tobytes()  # GL wants column-major

        cx, cz = centre[0], centre[2]
        h, y = ground_half, -1e-4
        quad = np.array([[cx - h, y, cz - h], [cx + h, y, cz - h], [cx + h, y, cz + h],
                         [cx - h, y, cz - h], [cx + h, y, cz + h], [cx - h, y, cz + h]], dtype=np.float32)
        self._ground_vbo.write(quad.tobytes())
        gp = self._ground_prog
        gp["mvp"].write(mvp_bytes)
        gp["step"].value = GRID_STEP
        gp["ground"].value = GROUND_RGB
        gp["grid"].value = GRID_RGB
        self._ground_vao.render(ctx.TRIANGLES)

        bp = self._block_prog
        bp["mvp"].write(mvp_bytes)
        bp["light_dir"].value = tuple(float(x) for x in light)
        bp["ambient"].value = 0.4
        walls = self._wall_kinds(engine)
        current = None
        for e, (_vbo, vao, n, _bb) in self._blocks.items():
            kind = walls.get(e, "brick")
            if kind != current:
                bp["palette"].write(np.asarray(palette(kind), dtype=np.float32).tobytes())
                current = kind
            vao.render(ctx.TRIANGLES, vertices=n)
        if self._fbo is not self._resolve:
            ctx.copy_framebuffer(self._resolve, self._fbo)
        self.frames += 1
        self.last_draw_ms = (time.perf_counter() - t0) * 1000.0

    # -- pictures ----------------------------------------------------------------------------
    def read_image(self):
        """The last frame as an opaque RGBA Pillow image, top row first."""
        from PIL import Image

        w, h = self.size
        raw = self._resolve.read(components=4, alignment=1)
        img = np.frombuffer(raw, dtype=np.uint8).reshape(h, w, 4)[::-1].copy()  # GL rows are bottom-up
        img[..., 3] = 255
        return Image.fromarray(img, "RGBA")

    def render_png(self, engine, view: str = "three_quarter") -> bytes:
        self.draw(engine, view=view)
        buf = io.BytesIO()
        self.read_image().save(buf, format="PNG")
        return buf.getvalue()

    def release(self) -> None:
        for e in list(self._blocks):
            self._drop(e)
        for obj in (self._ground_vao, self._ground_vbo, self._block_prog, self._ground_prog):
            obj.release()
        fbos = {id(self._fbo): self._fbo, id(self._resolve): self._resolve}
        for fbo in fbos.values():
            for att in list(fbo.color_attachments) + [fbo.depth_attachment]:
                if att is not None:
                    att.release()
            fbo.release()

    @property
    def block_ids(self) -> list[int]:
        return list(self._blocks)

    # -- internals ---------------------------------------------------------------------------
    def _drop(self, entity: int) -> None:
        old = self._blocks.pop(int(entity), None)
        if old is not None:
            old[1].release()
            old[0].release()

    @staticmethod
    def _wall_kinds(engine) -> dict[int, str]:
        if engine is None:
            return {}
        try:
            return {int(e): wall_kind(p.appearance) for e, p in engine.blocks()}
        except Exception:  # a closed engine: draw with default colours
            return {}

    def bounds(self) -> np.ndarray:
        if not self._blocks:
            return np.array([[-0.15, 0.0, -0.15], [0.15, 0.1, 0.15]])
        bbs = np.stack([b[3] for b in self._blocks.values()])
        lo, hi = bbs[:, 0].min(axis=0), bbs[:, 1].max(axis=0)
        lo[1] = min(lo[1], 0.0)
        return np.stack([lo, hi])

    def _camera(self, view: str):
        if self.camera is not None and view == "camera":
            lo, hi = self.bounds()
            centre = (lo + hi) / 2.0
            eye = self.camera.eye
            light = np.array([0.4, 0.75, 0.55])
            return self.camera.proj @ self.camera.view, light / np.linalg.norm(light), max(2.0, float(np.abs(eye).max()) * 3), centre
        lo, hi = self.bounds()
        centre = (lo + hi) / 2.0
        radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 0.03)
        w, h = self.size
        aspect = w / h
        ground_half = max(4.0 * radius, 0.5)
        if view == "top":
            eye = centre + np.array([0.0, radius * 4.0 + 1.0, 0.0])
            viewm = look_at(eye, centre, (0.0, 0.0, -1.0))  # plan view: +x right, -z up
            half_h = radius * 1.1 * max(1.0, 1.0 / aspect)
            proj = orthographic(half_h, aspect, 0.01, radius * 8.0 + 2.0)
            light = np.array([0.3, 1.0, 0.2])
        elif view == "three_quarter":
            az, el = np.radians(35.0), np.radians(28.0)
            d = np.array([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)])
            fovy = np.radians(35.0)
            fov_min = min(fovy, 2 * np.arctan(np.tan(fovy / 2) * aspect))
            dist = radius / np.sin(fov_min / 2.0) * 1.05
            eye = centre + d * dist
            viewm = look_at(eye, centre, (0.0, 1.0, 0.0))
            near = max(dist - 2.0 * radius, dist * 0.02)
            proj = perspective(np.degrees(fovy), aspect, near, dist + ground_half * 2.0)
            light = np.array([0.4, 0.75, 0.55])  # from above, over the camera's right shoulder
        else:
            raise ValueError(f"unknown view {view!r} (three_quarter or top)")
        return proj @ viewm, light / np.linalg.norm(light), ground_half, centre


def render_pngs(engine, out_dir, size: tuple[int, int] = DEFAULT_SIZE, top: bool = True) -> list[str]:
    """Render the engine's alive blocks to `render.png` (and `render_top.png`) in `out_dir`;
    returns the file names written. Raises RuntimeError when no EGL context can be made."""
    from buildingsketch.components import Transform
    from buildingsketch.engine.atomic import write_atomic
    from buildingsketch.engine.placement import placed_mesh

    r = Renderer(size)
    try:
        for e, p in engine.blocks():
            r.update_block(e, placed_mesh(p, engine.component(e, Transform)), True)
        names = [("render.png", "three_quarter")] + ([("render_top.png", "top")] if top else [])
        written = []
        for name, view in names:
            write_atomic(os.path.join(os.fspath(out_dir), name), r.render_png(engine, view))
            written.append(name)
        return written
    finally:
        r.release()
