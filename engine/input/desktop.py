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
"""
from __future__ import annotations

from typing import Callable, Iterable

import numpy as np

from buildingsketch.engine.input.frames import Hand, InputFrame
from buildingsketch.engine.input.projection import (Camera, ExtrudedSurface, Plane, intersect_plane,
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
        # the events after a button-down wait for the next frame.
        mouse = self._backlog + mouse
        self._backlog = []
        for i, ev in enumerate(mouse):
            if ev.get("type") == "down" and ev.get("button", "left") == "left" and i + 1 < len(mouse):
                self._backlog, mouse = mouse[i + 1:], mouse[:i + 1]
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
