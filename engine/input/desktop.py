"""Desktop input: mouse and keyboard -> InputFrames, with depth from a projection target.

The Sketch API paper's input abstraction (§5.1.1, §6.1): a mouse-down starts a sketch, moves
extend it, mouse-up ends it; each 2D position gets its depth by casting the pixel's ray onto the
current target (engine/input/projection.py):
  * "plane"    — the drawing plane: horizontal at `height` (keys `[` / `]` lower/raise it by
                 `step`), or vertical through the last point, facing the camera;
  * "extruded" — the last desktop stroke swept vertically by `extrude_height` (curved walls);
  * "geometry" — the nearest block mesh under the cursor (ray/triangle test), falling back to the
                 drawing plane where the ray misses every block.
Every change of target emits `drawing_plane_changed` with a description dict.

The adapter emits a synthetic drawing hand at the projected point: tips `pinch_gap` apart while
the left button is down, `open_gap` apart otherwise (no palm: no hand-size scaling), so mouse
strokes take exactly the same pinch/capture/pipeline path as hand strokes and recordings replay
without a camera. The raw mouse events and keys are kept in the frame too.

Keys (KEYMAP, names as a windowing toolkit reports them, lower case): h horizontal plane,
v vertical plane, e extruded surface, g geometry, [ ] lower/raise the plane; Return/space
generate, BackSpace/Escape cancel, ctrl+z undo, ctrl+y redo, m move mode, d draw mode, a apply
the appearance to the selected block: the block last clicked in Move mode (`selected`), else the
newest one.

`OrbitView` is the desktop camera: right-drag orbits about a target point, middle-drag (or
shift+right-drag) pans, the scroll wheel zooms towards the point under the pointer, `f` frames
the blocks and the ink, `home` goes back to the start view. The camera is view state, not model
state, and it is not recorded: the adapter casts every pixel through the camera of its own tick
and puts the 3D point it hit into the frame (the synthetic hand), so the engine, and a replay,
never see a pixel or a camera. What a replay needs to reach the same digest is in the frame
whatever the view was. The navigation's raw events stay in the frame's `mouse` list with the
others (the engine ignores all of them).
"""
from __future__ import annotations

from typing import Callable, Iterable

import numpy as np

from buildingsketch.engine.input.frames import Hand, InputFrame
from buildingsketch.engine.input.projection import (Camera, ExtrudedSurface, Plane, intersect_plane, look_at,
                                                    pixel_ray, ray_meshes, ray_triangles)

KEYMAP = {
    "h": ("plane", "horizontal"), "v": ("plane", "vertical"), "e": ("plane", "extruded"), "g": ("plane", "geometry"),
    "[": ("plane", "lower"), "]": ("plane", "raise"), "page_down": ("plane", "lower"), "page_up": ("plane", "raise"),
    "return": ("press", "generate"), "enter": ("press", "generate"), "space": ("press", "generate"),
    "backspace": ("press", "cancel"), "escape": ("press", "cancel"),
    "ctrl+z": ("press", "undo"), "ctrl+y": ("press", "redo"), "ctrl+shift+z": ("press", "redo"),
    "m": ("press", "move"), "d": ("press", "draw"), "a": ("press", "apply"),
}


def project_ray(origin, direction, target, fallback: Plane | None = None) -> np.ndarray | None:
    """Where a ray meets the target (Plane, ExtrudedSurface, or list of meshes), else `fallback`."""
    hit = None
    if isinstance(target, Plane):
        hit = intersect_plane(origin, direction, target)
    elif isinstance(target, ExtrudedSurface):
        h = ray_triangles(origin, direction, target.triangles())
        hit = None if h is None else np.asarray(origin) + h[0] * np.asarray(direction)
    elif target is not None:
        h = ray_meshes(origin, direction, target)
        hit = None if h is None else h[0]
    if hit is None and fallback is not None and fallback is not target:
        hit = intersect_plane(origin, direction, fallback)
    return hit


class DesktopInput:
    """Mouse/keyboard -> InputFrames. Call `frame(t, mouse_events, keys)` once per tick."""

    def __init__(self, camera: Camera, engine=None, height: float = 0.3, step: float = 0.01,
                 extrude_height: float = 0.3, meshes: Callable[[], list] | None = None, side: str = "right",
                 pinch_gap: float = 0.01, open_gap: float = 0.08):
        self.camera = camera
        self.engine = engine
        self.height = float(height)
        self.step = float(step)
        self.extrude_height = float(extrude_height)
        self.side = side
        self.pinch_gap, self.open_gap = pinch_gap, open_gap
        self._meshes = meshes
        self.mode = "plane"  # plane | extruded | geometry
        self.plane = Plane.horizontal(self.height)
        self.surface: ExtrudedSurface | None = None
        self.down = False
        self.cursor: tuple[float, float] | None = None
        self.point: np.ndarray | None = None  # last projected point
        self.stroke: list[np.ndarray] = []  # points of the stroke being drawn
        self.last_stroke: np.ndarray | None = None
        self.messages: list[str] = []
        self._backlog: list[dict] = []  # events after a button-down, for the next frame
        self.selected: int | None = None  # the block last clicked in Move mode (Apply's target)

    # -- targets -------------------------------------------------------------------------------
    def meshes(self) -> list:
        if self._meshes is not None:
            return list(self._meshes())
        if self.engine is None:
            return []
        from buildingsketch.components import Transform
        from buildingsketch.engine.placement import placed_mesh

        return [placed_mesh(p, self.engine.component(e, Transform)) for e, p in self.engine.blocks()]

    def target(self):
        if self.mode == "extruded" and self.surface is not None:
            return self.surface
        if self.mode == "geometry":
            return self.meshes()
        return self.plane

    def describe(self) -> dict:
        if self.mode == "extruded" and self.surface is not None:
            return self.surface.describe()
        if self.mode == "geometry":
            return {"mode": "geometry", "fallback": self.plane.describe()}
        return self.plane.describe()

    def _changed(self) -> None:
        d = self.describe()
        if self.engine is not None:
            self.engine.events.emit("drawing_plane_changed", d)

    def _say(self, msg: str) -> None:
        self.messages.append(msg)
        if self.engine is not None:
            self.engine.session.say(msg)

    def set_plane(self, plane: Plane) -> None:
        self.plane, self.mode = plane, "plane"
        if abs(plane.normal[1]) > 0.999:
            self.height = float(plane.point[1])
        self._changed()

    def set_surface(self, surface: ExtrudedSurface) -> None:
        self.surface, self.mode = surface, "extruded"
        self._changed()

    def use_geometry(self) -> None:
        self.mode = "geometry"
        self._changed()

    def plane_command(self, what: str) -> None:
        if what == "horizontal":
            self.set_plane(Plane.horizontal(self.height))
        elif what in ("raise", "lower"):
            self.height += self.step if what == "raise" else -self.step
            self.set_plane(Plane.horizontal(self.height))
        elif what == "vertical":
            through = self.point if self.point is not None else self.plane.point
            self.set_plane(Plane.vertical(through, -self.camera.forward()))
        elif what == "extruded":
            if self.last_stroke is None or len(self.last_stroke) < 2:
                self._say("extruded surface: draw its profile stroke first")
                return
            self.set_surface(ExtrudedSurface(self.last_stroke, (0.0, self.extrude_height, 0.0), offset=-0.5))
        elif what == "geometry":
            self.use_geometry()

    def pick(self, px: float, py: float) -> int | None:
        """The alive block under a pixel (nearest hit), or None."""
        if self.engine is None:
            return None
        from buildingsketch.components import Transform
        from buildingsketch.engine.placement import placed_mesh

        blocks = self.engine.blocks()
        meshes = [placed_mesh(p, self.engine.component(e, Transform)) for e, p in blocks]
        o, d = pixel_ray(self.camera, px, py)
        hit = ray_meshes(o, d, meshes)
        return None if hit is None else int(blocks[hit[1]][0])

    def project(self, px: float, py: float) -> np.ndarray | None:
        o, d = pixel_ray(self.camera, px, py)
        return project_ray(o, d, self.target(), fallback=self.plane)

    # -- frames --------------------------------------------------------------------------------
    def _hand(self, gap: float) -> list[Hand]:
        if self.point is None:
            return []
        off = np.array([gap / 2.0, 0.0, 0.0])
        return [Hand(side=self.side, thumb_tip=tuple(float(v) for v in self.point - off),
                     index_tip=tuple(float(v) for v in self.point + off), palm=None, confidence=1.0)]

    def guides(self):
        """What the renderer shows of this adapter: the drawing plane or surface and the cursor."""
        from buildingsketch.engine.render.guides import Guides

        d = self.describe()
        surface = self.surface.triangles() if self.mode == "extruded" and self.surface is not None else None
        return Guides(plane_point=tuple(self.plane.point), plane_normal=tuple(self.plane.normal),
                      plane_kind=d.get("kind", d.get("mode", "plane")), surface=surface,
                      cursor=None if self.point is None else tuple(float(v) for v in self.point), pen_down=self.down,
                      selected=self.selected)

    def frame(self, t: float, mouse: Iterable[dict] = (), keys: Iterable[str] = (), appearance=None,
              press: str | None = None, target: int | None = None) -> InputFrame:
        """`press`/`target`: a panel click this tick (it wins over a key press)."""
        mouse, keys = list(mouse), [str(k).lower() for k in keys]
        for k in keys:
            kind, what = KEYMAP.get(k, (None, None))
            if kind == "plane":
                self.plane_command(what)
            elif kind == "press" and press is None:
                press = what  # one panel press per frame; further ones wait for the next key event
        # A frame's hand is sampled where its last event leaves the cursor; a press must be
        # sampled where it happened (a slow frame can hold the press and the drag after it), so
        # the events after a button-down wait for the next frame. Likewise a release after
        # moves: the moves end this frame (the stroke's last points, pinched) and the release
        # starts the next, or the stroke would lose its end.
        mouse = self._backlog + mouse
        self._backlog = []
        for i, ev in enumerate(mouse):
            left = ev.get("button", "left") == "left"
            if ev.get("type") == "down" and left and i + 1 < len(mouse):
                self._backlog, mouse = mouse[i + 1:], mouse[:i + 1]
                break
            if ev.get("type") == "up" and left and i > 0 and self.down:
                self._backlog, mouse = mouse[i:], mouse[:i]
                break
        for ev in mouse:
            self.cursor = (float(ev["x"]), float(ev["y"]))
            if ev.get("button", "left") != "left" and ev.get("type") in ("down", "up"):
                continue
            if ev.get("type") == "down":
                self.down, self.stroke = True, []
                if self.engine is not None and self.engine.session.mode == "move":
                    picked = self.pick(*self.cursor)
                    self.selected = picked if picked is not None else self.selected
            elif ev.get("type") == "up" and self.down:
                self.down = False
                if len(self.stroke) >= 2:
                    self.last_stroke = np.array(self.stroke)
        if self.cursor is not None:
            p = self.project(*self.cursor)
            if p is not None:
                self.point = p
                if self.down:
                    self.stroke.append(p)
        hands = self._hand(self.pinch_gap if self.down else self.open_gap)
        if press == "apply" and target is None:
            target = self.selected  # None: the input system takes the newest block
        return InputFrame(t=t, hands=hands, press=press, mouse=mouse, keys=keys, appearance=appearance,
                          target=target if press == "apply" else None)


HOME_EYE, HOME_TARGET = (0.55, 0.65, 0.9), (0.0, 0.15, 0.0)
ORBIT_RAD_PER_PX = 0.006  # a 500 px drag turns the view about 170 degrees
ZOOM_PER_STEP = 0.85  # distance factor per scroll notch
PITCH_LIMIT = np.radians(88.0)
DIST_RANGE = (0.03, 30.0)  # metres from the target


class OrbitView:
    """Orbit / pan / zoom of a `Camera` about a target (see the module docstring). It writes
    `camera.view` in place, so the adapter, the renderer and the panels that share the camera
    all see the new view on the same tick."""

    def __init__(self, camera: Camera, eye=HOME_EYE, target=HOME_TARGET, fovy: float = 50.0):
        self.camera = camera
        self.fovy = float(fovy)
        self.home = (np.asarray(eye, dtype=np.float64), np.asarray(target, dtype=np.float64))
        self.drag: str | None = None  # "orbit" | "pan" while a navigation button is held
        self._button: str | None = None
        self._last: tuple[float, float] | None = None
        self.reset()

    # -- state ---------------------------------------------------------------------------------
    def reset(self) -> None:
        eye, target = self.home
        self.target = target.copy()
        d = eye - target
        self.distance = float(np.linalg.norm(d))
        self.yaw = float(np.arctan2(d[0], d[2]))
        self.pitch = float(np.arcsin(d[1] / self.distance))
        self._apply()

    @property
    def eye(self) -> np.ndarray:
        cp = np.cos(self.pitch)
        return self.target + self.distance * np.array([cp * np.sin(self.yaw), np.sin(self.pitch), cp * np.cos(self.yaw)])

    def _apply(self) -> None:
        self.camera.view = look_at(self.eye, self.target)

    def _basis(self) -> tuple[np.ndarray, np.ndarray]:
        inv = np.linalg.inv(self.camera.view)
        return inv[:3, 0], inv[:3, 1]  # camera right, camera up (world)

    # -- moves ---------------------------------------------------------------------------------
    def orbit(self, dx: float, dy: float) -> None:
        """Turn about the target: dragging right turns the scene right, dragging down looks
        from higher up."""
        self.yaw -= dx * ORBIT_RAD_PER_PX
        self.pitch = float(np.clip(self.pitch + dy * ORBIT_RAD_PER_PX, -PITCH_LIMIT, PITCH_LIMIT))
        self._apply()

    def pan(self, dx: float, dy: float) -> None:
        """Slide the view so that what is under the pointer stays under it (at the target's depth)."""
        right, up = self._basis()
        per_px = 2.0 * self.distance * np.tan(np.radians(self.fovy) / 2.0) / self.camera.height
        self.target = self.target + (-dx * right + dy * up) * per_px
        self._apply()

    def zoom(self, steps: float, at=None) -> None:
        """Scroll `steps` notches (positive: closer), scaling the view about the world point `at`
        (the point under the pointer) so it stays where it is on the screen."""
        new = float(np.clip(self.distance * ZOOM_PER_STEP ** float(steps), *DIST_RANGE))
        k = new / self.distance
        if at is not None:
            at = np.asarray(at, dtype=np.float64)
            self.target = at + (self.target - at) * k
        self.distance = new
        self._apply()

    def frame_box(self, lo, hi) -> None:
        """Look at the box (lo, hi) from the current direction, all of it in view."""
        lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
        self.target = (lo + hi) / 2.0
        radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 0.03)
        fov = np.radians(self.fovy)
        fov_min = min(fov, 2.0 * np.arctan(np.tan(fov / 2.0) * self.camera.width / self.camera.height))
        self.distance = float(np.clip(radius / np.sin(fov_min / 2.0) * 1.1, *DIST_RANGE))
        self._apply()

    # -- events ----------------------------------------------------------------------------------
    def handle(self, mouse: Iterable[dict], keys: Iterable[str] = (), over_panel=None, pen_down: bool = False,
               pick=None, bounds=None) -> bool:
        """Apply this tick's navigation: mouse events (`down`/`up` with button right or middle,
        `shift` for pan; `move`; `scroll` with `dy`) and the keys `f` / `home`. A drag never
        starts on a panel (`over_panel(x, y)`) or while the pen is down. `pick(x, y)`: the world
        point under a pixel (zoom towards it); `bounds()`: (lo, hi) to frame, or None. Returns
        whether the view changed."""
        changed = False
        for k in keys:
            k = str(k).lower()
            if k == "home":
                self.reset()
                changed = True
            elif k == "f":
                box = bounds() if bounds is not None else None
                if box is not None:
                    self.frame_box(*box)
                    changed = True
        for ev in mouse:
            kind, button = ev.get("type"), ev.get("button", "left")
            x, y = float(ev.get("x", 0.0)), float(ev.get("y", 0.0))
            if kind == "down" and button in ("right", "middle") and self.drag is None:
                if pen_down or (over_panel is not None and over_panel(x, y)):
                    continue
                self.drag = "pan" if button == "middle" or ev.get("shift") else "orbit"
                self._button, self._last = button, (x, y)
            elif kind == "up" and button == self._button:
                self.drag = self._button = self._last = None
            elif kind == "move" and self.drag is not None:
                dx, dy = x - self._last[0], y - self._last[1]
                self._last = (x, y)
                if dx or dy:
                    (self.orbit if self.drag == "orbit" else self.pan)(dx, dy)
                    changed = True
            elif kind == "scroll" and not (over_panel is not None and over_panel(x, y)):
                steps = float(ev.get("dy", 0.0))
                if steps:
                    self.zoom(steps, at=pick(x, y) if pick is not None else None)
                    changed = True
        return changed
