"""What the renderer draws besides blocks: stroke ink, the drawing plane, the cursor, the Move
mode handles and text (the VR panel's labels, the live preview's label), as plain unlit coloured
triangles (float32 rows: x, y, z, r, g, b, a).

Pure geometry from engine state and the app's `Guides` (no GL here), so it is testable without a
context and never touches simulation state. Strokes become crossed ribbons (two quads per segment,
at right angles) so that they read as tubes from any view without per-frame normals.
"""
from __future__ import annotations

import weakref
from dataclasses import dataclass, field

import numpy as np

INK_RGBA = (0.10, 0.22, 0.85, 1.0)  # the stroke being drawn and pending strokes: blue ink
ACTIVE_RGBA = (0.05, 0.55, 0.95, 1.0)  # the stroke under the pen, lighter
REJECTED_RGBA = (0.90, 0.12, 0.10, 1.0)  # strokes of a rejected Generate: red
PLANE_RGBA = (0.25, 0.55, 0.95, 0.16)
PLANE_EDGE_RGBA = (0.20, 0.45, 0.90, 0.75)
CURSOR_RGBA = (0.98, 0.55, 0.05, 1.0)
MOVE_HANDLE_RGBA = (0.98, 0.80, 0.10, 1.0)
ROTATE_HANDLE_RGBA = (0.15, 0.80, 0.35, 1.0)
GRABBED_RGBA = (1.0, 1.0, 1.0, 1.0)
SELECTED_RGBA = (0.98, 0.80, 0.10, 1.0)  # the selected block's top outline
PANEL_RGBA = (0.16, 0.18, 0.24, 1.0)  # VR panel backing, dark so the buttons stand out
BUTTON_RGBA = (0.86, 0.88, 0.92, 1.0)
LABEL_RGBA = (0.05, 0.07, 0.12, 1.0)
HOVER_RGBA = (0.98, 0.80, 0.10, 1.0)  # the button under a fingertip about to poke it
CHOSEN_RGBA = (0.55, 0.78, 0.95, 1.0)  # the wall material and window type now chosen
HAND_RGBA = (0.95, 0.62, 0.42, 1.0)  # VR fingertips and palms
PREVIEW_TEXT_RGBA = (0.05, 0.15, 0.55, 1.0)  # the live preview's label ("cuboid 0.87")
PREVIEW_BACKING_RGBA = (1.0, 1.0, 1.0, 0.85)
INK_WIDTH = 0.005  # metres: a 5 mm ribbon at workspace scale (strokes are 5-60 cm)
CURSOR_SIZE = (0.009, 0.006)  # metres, half the marker's height (hovering, pen down): VR, near the hand
CURSOR_PX = (14.0, 9.0)  # pixels tall on screen (hovering, pen down): the desktop app, at any zoom


@dataclass
class Guides:
    """Set by an app each tick (display only): the drawing plane or surface and the cursor."""

    plane_point: tuple | None = None
    plane_normal: tuple | None = None
    plane_kind: str = "horizontal"  # horizontal | vertical | tilted | extruded | geometry
    surface: np.ndarray | None = None  # (T, 3, 3) triangles of an extruded drawing surface
    cursor: tuple | None = None  # the projected mouse / pinch point
    pen_down: bool = False
    plane_half: float = 0.25  # half size of the drawn plane square, metres
    selected: int | None = None  # the selected block (Move mode): outlined on its top
    panel: object | None = None  # VR: an engine.input.vr_panel.PanelFrame (buttons drawn on it)
    hands: list = field(default_factory=list)  # VR: the frame's Hands (tips and palm marked)
    panel_hover: str | None = None  # VR: the button a fingertip is about to poke (highlighted)
    panel_chosen: tuple = ()  # VR: the appearance buttons now in force (e.g. "wall:brick")
    camera: object | None = None  # desktop: the view's projection.Camera; the cursor keeps CURSOR_PX
    extra: dict = field(default_factory=dict)


def _rows(tris: np.ndarray, rgba) -> np.ndarray:
    tris = np.asarray(tris, dtype=np.float32).reshape(-1, 3)
    col = np.broadcast_to(np.asarray(rgba, dtype=np.float32), (len(tris), 4))
    return np.concatenate([tris, col], axis=1)


def ribbon(points, width: float = INK_WIDTH) -> np.ndarray:
    """Triangles (T*3, 3) of two crossed ribbons along a polyline."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) < 2:
        return np.zeros((0, 3), dtype=np.float32)
    d = p[1:] - p[:-1]
    keep = np.linalg.norm(d, axis=1) > 1e-7
    a, b, d = p[:-1][keep], p[1:][keep], d[keep]
    if not len(d):
        return np.zeros((0, 3), dtype=np.float32)
    d /= np.linalg.norm(d, axis=1)[:, None]
    up = np.where(np.abs(d[:, 1:2]) > 0.9, np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    n1 = np.cross(d, up)
    n1 /= np.linalg.norm(n1, axis=1)[:, None]
    n2 = np.cross(d, n1)
    h = width / 2.0
    out = []
    for n in (n1 * h, n2 * h):
        a0, a1, b0, b1 = a - n, a + n, b - n, b + n
        out.append(np.stack([a0, a1, b1, a0, b1, b0], axis=1))
    return np.concatenate(out, axis=0).reshape(-1, 3).astype(np.float32)


def marker(centre, size: float) -> np.ndarray:
    """An octahedron (8 triangles) at `centre`: cursor and move handles."""
    c = np.asarray(centre, dtype=np.float64)
    s = float(size)
    ax = [np.array(v) * s for v in ((1, 0, 0), (0, 1, 0), (0, 0, 1))]
    tris = []
    for sx in (-1, 1):
        for sy in (-1, 1):
            for sz in (-1, 1):
                tris.append([c + sx * ax[0], c + sy * ax[1], c + sz * ax[2]])
    return np.asarray(tris, dtype=np.float32).reshape(-1, 3)


def metres_per_pixel(camera, at) -> float | None:
    """How many metres one screen pixel spans at the world point `at` seen through `camera`
    (perspective or orthographic), or None where `at` is behind the eye."""
    clip = np.asarray(camera.proj, dtype=np.float64) @ np.asarray(camera.view, dtype=np.float64) @ np.append(
        np.asarray(at, dtype=np.float64), 1.0)
    if clip[3] <= 1e-6:
        return None
    return float(clip[3] / (0.5 * float(camera.height) * float(camera.proj[1, 1])))


def cursor_size(g: "Guides") -> float:
    """The cursor marker's half size in metres: CURSOR_PX on screen where the app gives its
    camera (a fixed world size would be a speck zoomed out and a blob zoomed in), else the
    fixed CURSOR_SIZE (VR: the marker sits at the hand, arm's length away)."""
    k = 1 if g.pen_down else 0
    if g.camera is not None and g.cursor is not None:
        m = metres_per_pixel(g.camera, g.cursor)
        if m is not None:
            return CURSOR_PX[k] * m / 2.0
    return CURSOR_SIZE[k]


def ring(centre, radius: float, width: float = 0.003, n: int = 24) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * np.pi, n + 1)
    c = np.asarray(centre, dtype=np.float64)
    pts = c + np.stack([np.cos(a) * radius, np.zeros_like(a), np.sin(a) * radius], axis=1)
    return ribbon(pts, width)


PLANE_MIN_PX = 360.0  # the drawn plane square is at least this wide on screen (desktop)
PLANE_EDGE_PX = 1.5  # and its edge at least this thick


def plane_size(g: "Guides", centre) -> tuple[float, float]:
    """(half size, edge width) in metres of the drawn plane square: `plane_half`, grown when the
    view is zoomed out so that the square stays PLANE_MIN_PX wide on screen where the app gives
    its camera (a 50 cm square seen from 8 m is a few pixels); fixed in VR."""
    half, edge = float(g.plane_half), 0.002
    if g.camera is not None:
        m = metres_per_pixel(g.camera, centre)
        if m is not None:
            half = max(half, 0.5 * PLANE_MIN_PX * m)
            edge = max(edge, PLANE_EDGE_PX * m)
    return half, edge


def plane_quad(point, normal, half: float, edge_width: float = 0.002) -> tuple[np.ndarray, np.ndarray]:
    """(fill triangles, edge triangles) of a square of the plane centred on `point`."""
    p = np.asarray(point, dtype=np.float64)
    n = np.asarray(normal, dtype=np.float64)
    n = n / max(np.linalg.norm(n), 1e-9)
    ref = np.array([0.0, 1.0, 0.0]) if abs(n[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(n, ref)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    c = [p + (su * u + sv * v) * half for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    fill = np.array([c[0], c[1], c[2], c[0], c[2], c[3]], dtype=np.float32)
    edge = ribbon(np.array(c + [c[0]]), width=edge_width)
    return fill, edge


class StrokeInk:
    """Ink triangles per stroke, cached: a finished stroke's ribbon is built once (rebuilt only
    when its point count or rejected mark changes), the one being drawn every frame it grows."""

    def __init__(self):
        self._cache: dict[int, tuple[tuple, np.ndarray]] = {}

    @staticmethod
    def _shown(engine) -> list:
        """The strokes on show: pending, the one being drawn, and those of rejected Generates
        (set aside ones too). Looked up from the session's lists, not by scanning every stroke
        ever drawn, so an idle frame with 1,000 blocks costs what one with 10 does."""
        from buildingsketch.components import Stroke

        s = engine.session
        ids = list(s.pending_strokes)
        if s.active_stroke is not None:
            ids.append(s.active_stroke)
        for r in s.rejected:
            ids.extend(r.stroke_ids)
        out = []
        for e in dict.fromkeys(ids):
            st = engine.try_component(e, Stroke)
            if st is not None and st.state in ("drawing", "done"):
                out.append((e, st))
        return out

    def rows(self, engine) -> np.ndarray:
        if engine is None:
            return np.zeros((0, 7), dtype=np.float32)
        try:
            strokes = self._shown(engine)
        except Exception:  # a closed engine: no ink
            return np.zeros((0, 7), dtype=np.float32)
        out, seen = [], set()
        for e, st in strokes:
            seen.add(e)
            if st.state == "drawing":
                pts = np.array([x[1] for x in st.samples], dtype=np.float64).reshape(-1, 3) if st.samples else st.points
                key = ("drawing", len(pts))
                rgba = ACTIVE_RGBA
            else:
                pts = st.points
                key = ("done", len(pts), bool(st.rejected))
                rgba = REJECTED_RGBA if st.rejected else INK_RGBA
            hit = self._cache.get(e)
            if hit is None or hit[0] != key:
                hit = (key, _rows(ribbon(pts), rgba))
                self._cache[e] = hit
            out.append(hit[1])
        for e in [e for e in self._cache if e not in seen]:
            del self._cache[e]
        return np.concatenate(out, axis=0) if out else np.zeros((0, 7), dtype=np.float32)


def selection_rows(engine, block: int | None) -> np.ndarray:
    """An outline of the selected block's footprint at its top (what Apply will restyle)."""
    empty = np.zeros((0, 7), dtype=np.float32)
    if engine is None or block is None:
        return empty
    from buildingsketch.components import Primitive, Transform
    from buildingsketch.engine.placement import placed_footprint, placed_levels

    try:
        p = engine.try_component(block, Primitive)
        if p is None or not p.alive:
            return empty
        tr = engine.component(block, Transform)
        fp = placed_footprint(p, tr)
        top = placed_levels(p, tr)[1] + 0.002
    except Exception:  # a closed engine
        return empty
    loop = np.array([[x, top, z] for x, z in list(fp) + [fp[0]]])
    return _rows(ribbon(loop, width=0.004), SELECTED_RGBA)


def grabbed_handles(engine) -> tuple:
    """(block, kind) of the handles grabbed now, sorted (empty outside Move mode)."""
    if engine is None:
        return ()
    from buildingsketch.components import Widget

    try:
        if engine.session.mode != "move":
            return ()
        with engine.active():
            import esper

            return tuple(sorted((w.target, w.kind) for _, w in esper.get_component(Widget) if w.grabbed))
    except Exception:  # a closed engine
        return ()


def flat_ring(centre, radius: float, width: float = 0.004, n: int = 16) -> np.ndarray:
    """Triangles (n*6, 3) of a horizontal band around `centre` (a handle's ring: seen from
    above, as the desktop and VR views see a block's top, at a third of `ring`'s vertices)."""
    a = np.linspace(0.0, 2.0 * np.pi, n + 1)
    c = np.asarray(centre, dtype=np.float64)
    out = []
    for r in (radius - width / 2.0, radius + width / 2.0):
        out.append(c + np.stack([np.cos(a) * r, np.zeros_like(a), np.sin(a) * r], axis=1))
    i0, o0, i1, o1 = out[0][:-1], out[1][:-1], out[0][1:], out[1][1:]
    return np.stack([i0, o0, o1, i0, o1, i1], axis=1).reshape(-1, 3).astype(np.float32)


# The handles, about their centres. Vertices are what they cost: 1,000 blocks' handles are drawn
# whenever the scene layer is (a drag, an orbit), so the ring is a flat band lifted 2 mm off the
# block's top (no z-fighting with it) instead of crossed ribbons (168 vertices a block, was 336).
_MOVE_SHAPE = marker((0.0, 0.0, 0.0), 0.012)
_ROTATE_SHAPE = np.concatenate([flat_ring((0.0, 0.002, 0.0), 0.015, 0.005, 20), marker((0.0, 0.0, 0.0), 0.006)])


class _Handles:
    """One engine's Move mode handle rows, kept between calls: a block's two handles are
    re-placed only when its pose or geometry changes, and recoloured only when it is grabbed or
    let go. A drag moves one block (or a small subtree) a frame; rebuilding every block's
    handles for it cost ~30 ms a frame with 1,000 blocks."""

    def __init__(self):
        self.ids: list = []
        self.keys: list = []
        self.footprints: list = []  # held so that the ids in `keys` are not reused
        self.held: set = set()
        self.rows = np.zeros((0, 7), dtype=np.float32)

    @staticmethod
    def _at(p, tr) -> tuple[tuple, tuple]:
        from buildingsketch.engine.placement import placed_footprint, placed_levels

        fp = placed_footprint(p, tr)
        top = placed_levels(p, tr)[1]
        c = fp.mean(axis=0)
        return (c[0], top, c[1]), (fp[0][0], top, fp[0][1])

    def _colour(self, k: int, e: int, held: set) -> None:
        n, nm, nr = len(self.ids), len(_MOVE_SHAPE), len(_ROTATE_SHAPE)
        self.rows[k * nm:(k + 1) * nm, 3:] = GRABBED_RGBA if (e, "move") in held else MOVE_HANDLE_RGBA
        r0 = n * nm + k * nr
        self.rows[r0:r0 + nr, 3:] = GRABBED_RGBA if (e, "rotate") in held else ROTATE_HANDLE_RGBA

    def update(self, blocks: list, held: set) -> np.ndarray:
        """`blocks`: (entity, Primitive, Transform) of the alive blocks, in creation order."""
        ids = [e for e, _, _ in blocks]
        keys = [(tr.translation, tr.yaw, id(p.footprint), p.base_y, p.top_y) for _, p, tr in blocks]
        n, nm, nr = len(ids), len(_MOVE_SHAPE), len(_ROTATE_SHAPE)
        if ids != self.ids:  # blocks made or removed: all again
            at = [self._at(p, tr) for _, p, tr in blocks]
            mv = np.asarray([a[0] for a in at], dtype=np.float32).reshape(-1, 3)
            rc = np.asarray([a[1] for a in at], dtype=np.float32).reshape(-1, 3)
            self.rows = np.empty((n * (nm + nr), 7), dtype=np.float32)
            self.rows[:n * nm, :3] = (mv[:, None, :] + _MOVE_SHAPE[None]).reshape(-1, 3)
            self.rows[n * nm:, :3] = (rc[:, None, :] + _ROTATE_SHAPE[None]).reshape(-1, 3)
            self.ids, self.keys, self.footprints = ids, keys, [p.footprint for _, p, _ in blocks]
            self.held = set()
            for k, e in enumerate(ids):
                self._colour(k, e, held)
        else:
            for k, (key, (e, p, tr)) in enumerate(zip(keys, blocks)):
                if key != self.keys[k]:
                    mv, rc = self._at(p, tr)
                    self.rows[k * nm:(k + 1) * nm, :3] = _MOVE_SHAPE + np.asarray(mv, dtype=np.float32)
                    r0 = n * nm + k * nr
                    self.rows[r0:r0 + nr, :3] = _ROTATE_SHAPE + np.asarray(rc, dtype=np.float32)
            self.keys, self.footprints = keys, [p.footprint for _, p, _ in blocks]
            index = {e: k for k, e in enumerate(ids)} if held != self.held else {}
            for e in {b for b, _ in held ^ self.held}:
                if e in index:
                    self._colour(index[e], e, held)
        self.held = set(held)
        out = self.rows.view()
        out.flags.writeable = False  # the kept rows: patched in place by the next call
        return out


_handles_kept: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # engine -> _Handles


def handle_rows(engine, grabbed: tuple | None = None) -> np.ndarray:
    """Move mode: a move handle (top centre) and a rotate ring (first footprint corner) per alive
    block, where the widget system grabs them; a grabbed handle is drawn white. One shape per
    kind, moved to every block; kept per engine between calls, so a drag frame re-places only
    the blocks that moved (read only: the next call patches the same rows)."""
    empty = np.zeros((0, 7), dtype=np.float32)
    if engine is None:
        return empty
    from buildingsketch.components import Primitive, Transform

    try:
        if engine.session.mode != "move":
            return empty
        held = set(grabbed_handles(engine) if grabbed is None else grabbed)
        with engine.active():
            import esper

            blocks = []
            for e in engine.session.blocks:
                p = esper.component_for_entity(e, Primitive)
                if p.alive:
                    blocks.append((e, p, esper.component_for_entity(e, Transform)))
    except Exception:  # a closed engine: no handles
        return empty
    if not blocks:
        return empty
    kept = _handles_kept.get(engine)
    if kept is None:
        kept = _handles_kept[engine] = _Handles()
    return kept.update(blocks, held)


# A 3x5 pixel font for the panel labels and the preview's label (rows top to bottom): no text
# renderer exists, and a label must still read at arm's length. Lower case is drawn as upper.
_FONT = {"A": ("010", "101", "111", "101", "101"), "B": ("110", "101", "110", "101", "110"),
         "C": ("011", "100", "100", "100", "011"), "D": ("110", "101", "101", "101", "110"),
         "E": ("111", "100", "110", "100", "111"), "F": ("111", "100", "110", "100", "100"),
         "G": ("011", "100", "101", "101", "011"), "H": ("101", "101", "111", "101", "101"),
         "I": ("111", "010", "010", "010", "111"), "J": ("001", "001", "001", "101", "010"),
         "K": ("101", "101", "110", "101", "101"), "L": ("100", "100", "100", "100", "111"),
         "M": ("101", "111", "111", "101", "101"), "N": ("101", "111", "111", "111", "101"),
         "O": ("010", "101", "101", "101", "010"), "P": ("110", "101", "110", "100", "100"),
         "Q": ("010", "101", "101", "110", "011"), "R": ("110", "101", "110", "101", "101"),
         "S": ("011", "100", "010", "001", "110"), "T": ("111", "010", "010", "010", "010"),
         "U": ("101", "101", "101", "101", "111"), "V": ("101", "101", "101", "101", "010"),
         "W": ("101", "101", "111", "111", "101"), "X": ("101", "101", "010", "101", "101"),
         "Y": ("101", "101", "010", "010", "010"), "Z": ("111", "001", "010", "100", "111"),
         "0": ("111", "101", "101", "101", "111"), "1": ("010", "110", "010", "010", "111"),
         "2": ("110", "001", "010", "100", "111"), "3": ("110", "001", "010", "001", "110"),
         "4": ("101", "101", "111", "001", "001"), "5": ("111", "100", "110", "001", "110"),
         "6": ("011", "100", "110", "101", "010"), "7": ("111", "001", "010", "010", "010"),
         "8": ("010", "101", "010", "101", "010"), "9": ("010", "101", "011", "001", "110"),
         ".": ("000", "000", "000", "000", "010"), "-": ("000", "000", "111", "000", "000"),
         ":": ("000", "010", "000", "010", "000"), "_": ("000", "000", "000", "000", "111"),
         "+": ("000", "010", "111", "010", "000"), "%": ("101", "001", "010", "100", "101")}


def _quad(panel, u0, v0, u1, v1, d) -> np.ndarray:
    c = [panel.world(u, v, d) for u, v in ((u0, v0), (u1, v0), (u1, v1), (u0, v1))]
    return np.array([c[0], c[1], c[2], c[0], c[2], c[3]], dtype=np.float32)


def _label(panel, text: str, u: float, v: float, width: float, d: float, px_max: float = 0.0016) -> np.ndarray:
    """Pixel-font quads for `text` centred on (u, v), fitted into `width`, font pixels at most
    `px_max` (metres) wide."""
    text = text.upper()
    px = min(width / max(4 * len(text) - 1, 1), px_max)
    u0, v1 = u - px * (4 * len(text) - 1) / 2, v + px * 2.5
    quads = []
    for k, ch in enumerate(text):
        for r, row in enumerate(_FONT.get(ch, ("000",) * 5)):
            for c, bit in enumerate(row):
                if bit == "1":
                    x = u0 + (4 * k + c) * px
                    y = v1 - (r + 1) * px
                    quads.append(_quad(panel, x, y, x + px, y + px, d))
    return np.concatenate(quads) if quads else np.zeros((0, 3), dtype=np.float32)


def panel_rows(panel, hover: str | None = None, chosen=()) -> np.ndarray:
    """The VR panel: a dark backing, a light quad per button, its label on top (each a
    millimetre in front of the last, so depth testing keeps them in order)."""
    if panel is None:
        return np.zeros((0, 7), dtype=np.float32)
    from buildingsketch.engine.input.vr_panel import button_rects, label

    rects = button_rects()
    lo = np.min([r[:2] for r in rects.values()], axis=0) - 0.006
    hi = np.max([r[2:] for r in rects.values()], axis=0) + 0.006
    out = [_rows(_quad(panel, lo[0], lo[1], hi[0], hi[1], -0.002), PANEL_RGBA)]
    for name, (u0, v0, u1, v1) in rects.items():
        rgba = HOVER_RGBA if name == hover else (CHOSEN_RGBA if name in chosen else BUTTON_RGBA)
        out.append(_rows(_quad(panel, u0, v0, u1, v1, 0.0), rgba))
        out.append(_rows(_label(panel, label(name), (u0 + u1) / 2, (v0 + v1) / 2, (u1 - u0) * 0.85, 0.001), LABEL_RGBA))
    return np.concatenate(out, axis=0)


class Billboard:
    """A frame facing the viewer at `center` (what `_label` writes on): right and up are the
    camera's, normal points at it. Same interface as the VR panel's PanelFrame."""

    def __init__(self, center, right, up):
        self.center = np.asarray(center, dtype=np.float64)
        self.right = np.asarray(right, dtype=np.float64)
        self.up = np.asarray(up, dtype=np.float64)
        self.normal = np.cross(self.right, self.up)

    def world(self, u: float, v: float, d: float = 0.0) -> np.ndarray:
        return self.center + u * self.right + v * self.up + d * self.normal


def text_rows(text: str, anchor, right, up, px: float, rgba=PREVIEW_TEXT_RGBA,
              backing=PREVIEW_BACKING_RGBA) -> np.ndarray:
    """`text` in the pixel font on a backing card facing the viewer, its bottom edge centred
    just above `anchor`; `px` is one font pixel in metres (the renderer picks it so the text
    is a constant size on screen). Drawn without depth test: the card first, the letters over it."""
    if not text:
        return np.zeros((0, 7), dtype=np.float32)
    b = Billboard(anchor, right, up)
    w = px * (4 * len(text) - 1)
    pad = px * 1.5
    v = pad + 2.5 * px  # the text's centre line, above the anchor
    out = [_rows(_quad(b, -w / 2 - pad, 0.0, w / 2 + pad, v + 2.5 * px + pad, 0.0), backing),
           _rows(_label(b, text, 0.0, v, w, 0.0, px_max=px), rgba)]
    return np.concatenate(out, axis=0)


def hand_rows(hands) -> np.ndarray:
    """VR hands: markers at the index and thumb tips and a larger one at the palm."""
    out = []
    for h in hands or []:
        if not getattr(h, "tracked", False):
            continue
        for p, size in ((h.index_tip, 0.006), (h.thumb_tip, 0.006), (h.palm, 0.012)):
            if p is not None and np.isfinite(np.asarray(p, dtype=np.float64)).all():
                out.append(_rows(marker(p, size), HAND_RGBA))
    return np.concatenate(out, axis=0) if out else np.zeros((0, 7), dtype=np.float32)


def guide_rows(g: Guides | None) -> tuple[np.ndarray, np.ndarray]:
    """(translucent rows: plane or surface fill, opaque rows: plane edge and cursor)."""
    empty = np.zeros((0, 7), dtype=np.float32)
    if g is None:
        return empty, empty
    fill, solid = [], []
    if g.surface is not None and len(g.surface):
        fill.append(_rows(np.asarray(g.surface).reshape(-1, 3), PLANE_RGBA))
    elif g.plane_point is not None and g.plane_normal is not None:
        centre = np.asarray(g.plane_point, dtype=np.float64).copy()
        if g.cursor is not None:  # the plane follows the cursor so the part in use is shown
            cur = np.asarray(g.cursor, dtype=np.float64)
            n = np.asarray(g.plane_normal, dtype=np.float64)
            centre = cur - n * float(np.dot(cur - centre, n) / max(np.dot(n, n), 1e-12))
        f, e = plane_quad(centre, g.plane_normal, *plane_size(g, centre))
        fill.append(_rows(f, PLANE_RGBA))
        solid.append(_rows(e, PLANE_EDGE_RGBA))
    if g.cursor is not None:
        solid.append(_rows(marker(g.cursor, cursor_size(g)), CURSOR_RGBA))
    if g.panel is not None:
        solid.append(panel_rows(g.panel, g.panel_hover, g.panel_chosen))
    if g.hands:
        solid.append(hand_rows(g.hands))
    cat = lambda xs: np.concatenate(xs, axis=0) if xs else empty  # noqa: E731
    return cat(fill), cat(solid)
