"""What the renderer draws besides blocks: stroke ink, the drawing plane, the cursor, the Move
mode handles and text (the VR panel's labels, the live preview's label), as plain unlit coloured
triangles (float32 rows: x, y, z, r, g, b, a).

Pure geometry from engine state and the app's `Guides` (no GL here), so it is testable without a
context and never touches simulation state. Strokes become crossed ribbons (two quads per segment,
at right angles) so that they read as tubes from any view without per-frame normals.
"""
from __future__ import annotations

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


def ring(centre, radius: float, width: float = 0.003, n: int = 24) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * np.pi, n + 1)
    c = np.asarray(centre, dtype=np.float64)
    pts = c + np.stack([np.cos(a) * radius, np.zeros_like(a), np.sin(a) * radius], axis=1)
    return ribbon(pts, width)


def plane_quad(point, normal, half: float) -> tuple[np.ndarray, np.ndarray]:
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
    edge = ribbon(np.array(c + [c[0]]), width=0.002)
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


_MOVE_SHAPE = marker((0.0, 0.0, 0.0), 0.012)  # the move handle, about its centre
_ROTATE_SHAPE = np.concatenate([ring((0.0, 0.0, 0.0), 0.015), marker((0.0, 0.0, 0.0), 0.006)])


def handle_rows(engine, grabbed: tuple | None = None) -> np.ndarray:
    """Move mode: a move handle (top centre) and a rotate ring (first footprint corner) per alive
    block, where the widget system grabs them; a grabbed handle is drawn white. One shape per
    kind, moved to every block at once (numpy), so 1,000 blocks cost a few milliseconds."""
    empty = np.zeros((0, 7), dtype=np.float32)
    if engine is None:
        return empty
    from buildingsketch.components import Transform
    from buildingsketch.engine.placement import placed_footprint, placed_levels

    try:
        if engine.session.mode != "move":
            return empty
        held = set(grabbed_handles(engine) if grabbed is None else grabbed)
        ids, mv, rc = [], [], []
        for e, p in engine.blocks():
            tr = engine.component(e, Transform)
            fp = placed_footprint(p, tr)
            top = placed_levels(p, tr)[1]
            c = fp.mean(axis=0)
            ids.append(e)
            mv.append((c[0], top, c[1]))
            rc.append((fp[0][0], top, fp[0][1]))
    except Exception:  # a closed engine: no handles
        return empty
    if not ids:
        return empty

    def placed(shape, at, kind, rgba):
        pts = (np.asarray(at, dtype=np.float32)[:, None, :] + shape[None]).reshape(-1, 3)
        col = np.array([GRABBED_RGBA if (e, kind) in held else rgba for e in ids], dtype=np.float32)
        return np.concatenate([pts, np.repeat(col, len(shape), axis=0)], axis=1)

    return np.concatenate([placed(_MOVE_SHAPE, mv, "move", MOVE_HANDLE_RGBA),
                           placed(_ROTATE_SHAPE, rc, "rotate", ROTATE_HANDLE_RGBA)], axis=0)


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
        f, e = plane_quad(centre, g.plane_normal, g.plane_half)
        fill.append(_rows(f, PLANE_RGBA))
        solid.append(_rows(e, PLANE_EDGE_RGBA))
    if g.cursor is not None:
        solid.append(_rows(marker(g.cursor, 0.006 if g.pen_down else 0.009), CURSOR_RGBA))
    if g.panel is not None:
        solid.append(panel_rows(g.panel, g.panel_hover, g.panel_chosen))
    if g.hands:
        solid.append(hand_rows(g.hands))
    cat = lambda xs: np.concatenate(xs, axis=0) if xs else empty  # noqa: E731
    return cat(fill), cat(solid)
