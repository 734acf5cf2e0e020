"""Openings in facades (the CSG paper §3.1-3.2; docs/openings.md): pure functions, numpy in and out.

A block's wall surface is the band of quads between its base outline (at y0) and its top outline
(at y1), both counter-clockwise from above with the same vertex count: wall `face` k is the quad
over edge k. Facade-local coordinates (u, v): u runs left to right seen from outside, 0..1 across
edge k (beyond it, onto the next edges of the same curved facade: 1..2 is edge k+1, -1..0 edge
k-1); v runs bottom to top, 0..1 over the wall's height. Openings are stored in these
coordinates, so a block regenerated with another appearance, or moved, keeps them.

- `Wall.locate` puts 3-D points on the wall (nearest quad, exact inverse of the bilinear map);
- `classify` names a drawn loop rectangle, triangle, circle (or ellipse) or custom polygon as
  the paper's Algorithm 1 does (Douglas-Peucker polygon, vertex count, convexity, angles; a
  circle when a fitted ellipse explains the points better than the polygon) and beautifies it;
- `problems` says why an opening cannot be cut (larger than its wall, past its edge, across a
  floor slab, overlapping another opening, too small for its frame);
- `cutters` builds the subtracted solids (primitive shape geometry, "PSG" in the paper): the
  outline extruded along the wall normal to the frame's face, and the outline inset by the frame
  width extruded to the glass (window) or leaf (door) plane, so one subtraction leaves the
  recess, the frame ring and the pane; `cut` subtracts them from a block mesh with manifold3d,
  keeping every face's material.
"""
from __future__ import annotations

from dataclasses import dataclass

import manifold3d as m3
import numpy as np
import shapely
from shapely.geometry import LineString, Polygon

from buildingsketch.engine.geometry import csg
from buildingsketch.engine.geometry.facade import CORNER_DEG, WALLS, facade_runs
from buildingsketch.engine.mesh import MATERIAL_ID, Mesh

SHAPES = ("rect", "triangle", "circle", "custom")
KINDS = ("window", "door")
SOURCES = ("sketch", "image")
WALL, GLASS, FRAME = MATERIAL_ID["wall"], MATERIAL_ID["glass"], MATERIAL_ID["frame"]

# a loop is drawn on a wall when 90% of its points are within ON_WALL of it and none beyond
# ON_WALL_MAX (workspace metres: a few millimetres, the depth of a window recess included)
ON_WALL = 0.005
ON_WALL_MAX = 0.012
MIN_LOOP = 0.006  # m: smaller loops are not openings (a dot, a tremor)
DOOR_BAND = 0.05  # bottom within 5% of the facade height of the wall's bottom: a door (paper §3.1)
CIRCLE_SIDES = 40
MIN_OPENING_M = 0.3  # real metres: narrower or lower openings are refused
FRAME_M = 0.12  # real metres: frame width
DOOR_SILL_M = 0.3  # real metres: how far a door's cutter reaches below the wall (no bottom frame)


class OpeningError(ValueError):
    """Why an opening cannot be made (one line)."""


# -- the wall surface ------------------------------------------------------------------------
class Wall:
    """The side walls of a block in its own (generated, untransformed) coordinates."""

    def __init__(self, base, top, y0: float, y1: float):
        self.base = np.asarray(base, dtype=np.float64).reshape(-1, 2)
        self.top = np.asarray(top, dtype=np.float64).reshape(-1, 2)
        if len(self.base) < 3 or self.base.shape != self.top.shape:
            raise OpeningError("block has no walls (its outlines do not match)")
        self.y0, self.y1 = float(y0), float(y1)
        self.H = self.y1 - self.y0
        if not self.H > 0:
            raise OpeningError("block has no wall height")
        n = self.n = len(self.base)
        b1, t1 = np.roll(self.base, -1, axis=0), np.roll(self.top, -1, axis=0)
        mid0, mid1 = 0.5 * (self.base + self.top), 0.5 * (b1 + t1)
        self.len_mid = np.linalg.norm(mid1 - mid0, axis=1)
        d = b1 - self.base
        d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
        self.t3 = np.column_stack([d[:, 0], np.zeros(n), d[:, 1]])  # along the edge
        up = np.column_stack([self.top[:, 0] - self.base[:, 0], np.full(n, self.H), self.top[:, 1] - self.base[:, 1]])
        up -= (up * self.t3).sum(1, keepdims=True) * self.t3
        self.slant = np.linalg.norm(up, axis=1)  # wall height measured along the wall
        self.up3 = up / self.slant[:, None]
        self.n3 = np.cross(self.t3, self.up3)  # outward (t x up, as the facade grammar)
        # facades: runs of edges turning less than CORNER_DEG; walls of one run join smoothly
        self.run_of = np.zeros(n, dtype=np.int64)
        runs = facade_runs(self.top)
        for r, edges in enumerate(runs):
            self.run_of[edges] = r
        self.runs = runs
        # a round facade: one run all the way round, no corner (facade_runs gives one run too
        # for an outline with a single corner)
        self.round = len(runs) == 1 and not _has_corner(self.top)
        smooth = self.run_of == np.roll(self.run_of, 1)  # vertex j between edges j-1 and j
        if len(runs) == 1:
            smooth[:] = self.round
        prev = np.roll(self.n3, 1, axis=0)
        vn = np.where(smooth[:, None], self.n3 + prev, self.n3)
        self.n_start = vn / np.linalg.norm(vn, axis=1, keepdims=True)
        vn_end = np.where(np.roll(smooth, -1)[:, None], self.n3 + np.roll(self.n3, -1, axis=0), self.n3)
        self.n_end = vn_end / np.linalg.norm(vn_end, axis=1, keepdims=True)

    @classmethod
    def of_block(cls, params: dict, footprint, base_y: float, top_y: float) -> "Wall":
        """A mass's walls: its generator's base and top outlines when it gives them (tilted
        facades), else its footprint straight up."""
        fp = np.asarray(footprint, dtype=np.float64).reshape(-1, 2)
        top = fp
        p = params if isinstance(params, dict) else {}
        try:
            t = np.asarray(p.get("top_outline"), dtype=np.float64).reshape(-1, 2)
            b = np.asarray(p.get("base_outline"), dtype=np.float64).reshape(-1, 2)
            if t.shape == fp.shape and b.shape == fp.shape and np.allclose(b, fp, atol=1e-6) and np.isfinite(t).all():
                top = t
        except (TypeError, ValueError):
            pass
        return cls(fp, top, base_y, top_y)

    # facade-local <-> 3-D -------------------------------------------------------------------
    def _split(self, face: int, u):
        u = np.asarray(u, dtype=np.float64)
        i = np.floor(u)
        i = np.where((u == i) & (i > 0), i - 1, i)  # u = 1 is the end of edge k, not edge k+1's start
        return ((face + i.astype(np.int64)) % self.n), u - i

    def point(self, face: int, u, v) -> np.ndarray:
        e, t = self._split(face, u)
        v = np.asarray(v, dtype=np.float64)
        e1 = (e + 1) % self.n
        B = self.base[e] + t[:, None] * (self.base[e1] - self.base[e])
        T = self.top[e] + t[:, None] * (self.top[e1] - self.top[e])
        xz = B + v[:, None] * (T - B)
        return np.column_stack([xz[:, 0], self.y0 + v * self.H, xz[:, 1]])

    def normal(self, face: int, u) -> np.ndarray:
        """Outward unit normal, blended across the smooth joints of a curved facade."""
        e, t = self._split(face, u)
        nn = (1 - t)[:, None] * self.n_start[e] + t[:, None] * self.n_end[e]
        return nn / np.linalg.norm(nn, axis=1, keepdims=True)

    def _cum(self, face: int) -> np.ndarray:
        """x (metres along the wall at mid-height) of u = -n .. n, relative to vertex `face`.
        Past the ends of its facade, u goes on in the end walls' own lengths (the wall's plane
        extended, not the next facade round the corner)."""
        n = self.n
        lo, hi = self.run_span(face)
        k = np.arange(n)
        ahead = self.len_mid[(face + np.minimum(k, hi - 1).astype(np.int64)) % n]
        behind = self.len_mid[(face - 1 - np.minimum(k, -lo - 1).astype(np.int64)) % n]
        return np.concatenate([-np.cumsum(behind)[::-1], [0.0], np.cumsum(ahead)])

    def to_metric(self, face: int, uv) -> np.ndarray:
        """(u, v) -> (x, y) metres on the wall (x along it at mid-height, y up along it)."""
        uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
        x = np.interp(uv[:, 0], np.arange(-self.n, self.n + 1), self._cum(face))
        return np.column_stack([x, uv[:, 1] * self.slant[face]])

    def from_metric(self, face: int, xy) -> np.ndarray:
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        u = np.interp(xy[:, 0], self._cum(face), np.arange(-self.n, self.n + 1))
        return np.column_stack([u, xy[:, 1] / self.slant[face]])

    def on_planes(self, pts, edges=None) -> dict:
        """Points against the planes of walls `edges` (default all), (K, N) arrays: t (0..1
        along the wall), v (0..1 up it), d (signed distance off it, outward positive) and off
        (how far outside the quad, within its plane, the point lies)."""
        k = np.arange(self.n) if edges is None else np.asarray(edges, dtype=np.int64)
        p = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
        base, top, n3 = self.base[k], self.top[k], self.n3[k]
        b1, t1 = self.base[(k + 1) % self.n], self.top[(k + 1) % self.n]
        o = np.column_stack([base[:, 0], np.full(len(k), self.y0), base[:, 1]])
        d = np.einsum("knc,kc->kn", p[None, :, :] - o[:, None, :], n3)
        proj = p[None] - d[..., None] * n3[:, None, :]
        v = (proj[..., 1] - self.y0) / self.H
        Bv = base[:, None, :] + v[..., None] * (top - base)[:, None, :]
        Cv = b1[:, None, :] + v[..., None] * (t1 - b1)[:, None, :]
        e = Cv - Bv
        L2 = np.maximum((e * e).sum(-1), 1e-300)
        t = ((proj[..., [0, 2]] - Bv) * e).sum(-1) / L2
        off = np.hypot(np.maximum(np.maximum(-t, t - 1), 0) * np.sqrt(L2),
                       np.maximum(np.maximum(-v, v - 1), 0) * self.slant[k][:, None])
        return {"t": t, "v": v, "d": d, "off": off}

    def locate(self, pts) -> dict:
        """Each point's nearest wall quad: edge, and t, v, d, off as `on_planes` (N,)."""
        a = self.on_planes(pts)
        k = np.argmin(a["d"] ** 2 + a["off"] ** 2, axis=0)
        j = np.arange(k.size)
        return {"edge": k, **{key: a[key][k, j] for key in ("t", "v", "d", "off")}}

    def run_span(self, face: int) -> tuple[float, float]:
        """The u range of the facade (run of smoothly joined walls) that wall `face` belongs to."""
        edges = self.runs[int(self.run_of[face])]
        if self.round:
            return -float(self.n), float(self.n)  # no side edges
        pos = edges.index(face)
        return -float(pos), float(len(edges) - pos)


def _has_corner(poly) -> bool:
    p = np.asarray(poly, dtype=np.float64)
    e = np.roll(p, -1, axis=0) - p
    e /= np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-300)
    c = (np.roll(e, 1, axis=0) * e).sum(1)
    return bool((np.degrees(np.arccos(np.clip(c, -1, 1))) >= CORNER_DEG).any())


def loop_on_wall(wall: Wall, pts) -> dict | None:
    """Where a closed loop (3-D points in the block's coordinates) lies on the wall, or None when
    it is not drawn on it: {face, xy (N, 2) wall metres relative to that face, spread (m off
    the wall, 90th percentile)}."""
    p = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
    if len(p) < 4:
        return None
    loc = wall.locate(p)
    e0 = int(np.bincount(loc["edge"], minlength=wall.n).argmax())
    if len(wall.runs[int(wall.run_of[e0])]) == 1 and wall.n > 1:
        # a flat facade: every point against its plane, also where the loop reaches past the
        # wall (larger than it: refused with that reason, not taken for something else)
        a = wall.on_planes(p, [e0])
        loc = {"edge": np.full(len(p), e0), **{k: a[k][0] for k in ("t", "v", "d", "off")}}
    ad = np.abs(loc["d"])
    spread = float(np.percentile(ad, 90))
    if spread > ON_WALL or ad.max() > ON_WALL_MAX:
        return None
    # facade-local u relative to the wall the points mostly lie on, unwrapped around the outline
    rel = (loc["edge"] - e0 + wall.n // 2) % wall.n - wall.n // 2 + loc["t"]
    uv = np.column_stack([rel, loc["v"]])
    lo, hi = wall.run_span(e0)
    cu, cv = np.median(uv, axis=0)
    if not (lo <= cu <= hi and 0.0 <= cv <= 1.0):  # mostly beside the wall, in its plane only
        return None
    xy = wall.to_metric(e0, uv)
    if np.ptp(xy, axis=0).max() < MIN_LOOP:
        return None
    shape = _largest(Polygon(xy))
    cx = float(shape.centroid.x) if shape is not None else float(xy[:, 0].mean())
    face_shift = int(np.floor(wall.from_metric(e0, [[cx, 0.0]])[0, 0]))
    face = (e0 + face_shift) % wall.n
    xy[:, 0] -= wall.to_metric(e0, [[face_shift, 0.0]])[0, 0]
    return {"face": int(face), "xy": xy, "spread": spread}


# -- classification and beautification (paper §3.1, Algorithm 1) ------------------------------
def ccw(xy: np.ndarray) -> np.ndarray:
    """Counter-clockwise in the wall's (x right, y up) plane, seen from outside."""
    x, y = xy[:, 0], xy[:, 1]
    a = 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))
    return xy[::-1].copy() if a < 0 else xy.copy()


def _largest(poly) -> Polygon | None:
    if not poly.is_valid:
        poly = shapely.make_valid(poly)
    if poly.geom_type == "Polygon":
        return poly if poly.area > 0 else None
    parts = [g for g in getattr(poly, "geoms", []) if g.geom_type == "Polygon" and g.area > 0]
    return max(parts, key=lambda g: g.area) if parts else None


def _ring(poly: Polygon) -> np.ndarray:
    return ccw(np.asarray(poly.exterior.coords, dtype=np.float64)[:-1])


def _convex(xy: np.ndarray) -> bool:
    e = np.roll(xy, -1, axis=0) - xy
    cr = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
    return bool((cr > 0).all() or (cr < 0).all())


def _angles(xy: np.ndarray) -> np.ndarray:
    a = np.roll(xy, 1, axis=0) - xy
    b = np.roll(xy, -1, axis=0) - xy
    c = (a * b).sum(1) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
    return np.degrees(np.arccos(np.clip(c, -1, 1)))


def _rms_to(boundary, pts: np.ndarray) -> float:
    return float(np.sqrt(np.mean(shapely.distance(shapely.points(pts), boundary) ** 2)))


def circle_outline(center, a: float, b: float, angle: float = 0.0, n: int = CIRCLE_SIDES) -> np.ndarray:
    t = np.arange(n) * (2 * np.pi / n)
    ca, sa = np.cos(angle), np.sin(angle)
    x, y = a * np.cos(t), b * np.sin(t)
    return np.column_stack([ca * x - sa * y, sa * x + ca * y]) + np.asarray(center, dtype=np.float64)


def classify(xy) -> tuple[str, np.ndarray]:
    """A drawn loop (N, 2) in wall metres -> (shape, beautified outline CCW): the paper's tests
    in its order (3 convex vertices: triangle; 4 convex, right angles: rectangle; round:
    circle; else a custom polygon of the approximated vertices)."""
    from buildingsketch.engine.geometry import fitting

    p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if len(p) < 4 or not np.isfinite(p).all():
        raise OpeningError("outline has too few points")
    poly = _largest(Polygon(p))
    if poly is None or poly.area <= 0:
        raise OpeningError("outline encloses no area")
    per = float(LineString(np.vstack([p, p[:1]])).length)
    verts = _approx(poly, 0.035 * per)
    # round: an ellipse through the points fits them better than the polygon does
    try:
        e = fitting.fit_ellipse(p)
        ell = circle_outline(e["center"], e["a"], e["b"], e["angle"], 64)
        round_err = _rms_to(Polygon(ell).exterior, p)
    except fitting.FitError:
        e, round_err = None, np.inf
    fine = _approx(poly, 0.015 * per)  # the custom polygon, if it comes to that
    poly_err = _rms_to(Polygon(fine).exterior, p) if len(fine) >= 3 else np.inf
    if e is not None and round_err < poly_err and len(verts) >= 4 and e["b"] > 0.4 * e["a"]:
        if e["b"] >= 0.85 * e["a"]:  # a circle meant: round it exactly (same area)
            r = float(np.sqrt(e["a"] * e["b"]))
            return "circle", ccw(circle_outline(e["center"], r, r))
        ang = e["angle"]
        level = round(ang / (np.pi / 2)) * (np.pi / 2)
        if abs(ang - level) < np.radians(12.0):  # an oval meant level or upright: square it
            ang = level
        return "circle", ccw(circle_outline(e["center"], e["a"], e["b"], ang))
    def fits(outline) -> bool:  # explains the points about as well as the custom polygon would
        return _rms_to(Polygon(outline).exterior, p) <= 1.5 * poly_err + 1e-4 * per

    if len(verts) == 3 or len(fine) == 3:
        tri = _refit_corners(fine if len(fine) == 3 else verts, p)
        if len(fine) == 3 or fits(tri):  # even the fine polygon has three corners, or nearly
            return "triangle", _beautify_triangle(tri)
    rect = None
    if len(verts) == 4 and _convex(verts) and np.abs(_angles(verts) - 90).max() < 20:
        rect, fr = fitting.fit_rectangle(p)
    if rect is not None and fits(rect):  # not an arch-topped window whose coarse polygon has 4 corners
        ang = float(np.degrees(np.arctan2(fr["axis_u"][1], fr["axis_u"][0]))) % 90.0
        if min(ang, 90 - ang) < 12.0:  # meant straight: square to the wall
            hw, hh = (fr["half_u"], fr["half_v"]) if ang < 45 else (fr["half_v"], fr["half_u"])
            c = fr["center"]
            rect = np.array([[c[0] - hw, c[1] - hh], [c[0] + hw, c[1] - hh], [c[0] + hw, c[1] + hh], [c[0] - hw, c[1] + hh]])
        return "rect", ccw(np.asarray(rect, dtype=np.float64))
    return "custom", fine


def _approx(poly: Polygon, eps: float) -> np.ndarray:
    """Douglas-Peucker on a closed outline (cv2.approxPolyDP's role): started from the point
    farthest from the centre, which is a corner, and without vertices left on straight sides."""
    ring = _ring(poly)
    c = ring.mean(axis=0)
    ring = np.roll(ring, -int(np.argmax(((ring - c) ** 2).sum(1))), axis=0)
    simple = _largest(Polygon(ring).simplify(eps, preserve_topology=True)) or poly
    v = _ring(simple)
    while len(v) > 3:  # a corner drawn round leaves two vertices close together: keep the sharper
        a = _angles(v)
        ln = np.linalg.norm(np.roll(v, -1, axis=0) - v, axis=1)
        i = int(np.argmin(ln))
        if ln[i] < eps:
            v = np.delete(v, i if a[i] > a[(i + 1) % len(v)] else (i + 1) % len(v), axis=0)
            continue
        i = int(np.argmax(a))
        if a[i] < 155.0:
            break
        v = np.delete(v, i, axis=0)
    return v


def _refit_corners(verts: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """A straight-sided polygon's corners where lines fitted to the points of its sides meet
    (the approximation keeps drawn points, which a rounded corner puts off the corner); the
    polygon as it was when a side has too few points or two sides are parallel."""
    a, b = verts, np.roll(verts, -1, axis=0)
    ab = b - a
    L2 = np.maximum((ab * ab).sum(1), 1e-300)
    t = np.clip(((pts[:, None, :] - a[None]) * ab[None]).sum(2) / L2, 0.0, 1.0)
    d = np.linalg.norm(pts[:, None, :] - (a[None] + t[..., None] * ab[None]), axis=2)
    owner = np.argmin(d, axis=1)
    lines = []
    for i in range(len(verts)):
        q = pts[(owner == i) & (t[:, i] > 0.15) & (t[:, i] < 0.85)]  # away from the corners
        if len(q) < 3:
            return verts
        c = q.mean(axis=0)
        lines.append((c, np.linalg.svd(q - c)[2][0]))
    out = []
    for i in range(len(verts)):
        (c0, d0), (c1, d1) = lines[i - 1], lines[i]
        m = np.column_stack([d0, -d1])
        if abs(np.linalg.det(m)) < 1e-6:
            return verts
        s = np.linalg.solve(m, c1 - c0)
        out.append(c0 + s[0] * d0)
    out = np.array(out)
    return ccw(out) if Polygon(out).is_valid else verts


def _beautify_triangle(v: np.ndarray) -> np.ndarray:
    """Snap a nearly level side level, and an apex nearly over its middle to the middle."""
    v = v.copy()
    for i in range(3):
        a, b = v[i], v[(i + 1) % 3]
        slope = np.degrees(np.arctan2(b[1] - a[1], b[0] - a[0])) % 180.0
        if min(slope, 180.0 - slope) < 10.0:
            y = 0.5 * (a[1] + b[1])
            v[i, 1] = v[(i + 1) % 3, 1] = y
            c = v[(i + 2) % 3]
            m = 0.5 * (a[0] + b[0])
            if abs(c[0] - m) < 0.1 * abs(b[0] - a[0]):
                v[(i + 2) % 3, 0] = m
            break
    return ccw(v)


def door_snap(xy: np.ndarray, wall_height: float) -> np.ndarray:
    """A door stands on the ground: outline points within the door band go down to y = 0."""
    out = np.asarray(xy, dtype=np.float64).copy()
    out[out[:, 1] <= DOOR_BAND * wall_height, 1] = 0.0
    return out


def is_door(xy: np.ndarray, wall_height: float) -> bool:
    return float(np.min(xy[:, 1])) <= DOOR_BAND * wall_height


# -- sizes -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Dims:
    """Workspace metres: recess depth (to the pane), frame width and depth, how far the cutter
    reaches out of the wall, and how far a door's reaches below it."""

    depth: float
    frame: float
    frame_depth: float
    out: float
    sill: float
    min_size: float
    scale: float = 100.0  # real metres per workspace metre, for the reasons' sizes

    @classmethod
    def of(cls, wall_kind: str, scale: float, wall: Wall) -> "Dims":
        scale = float(scale) if scale and np.isfinite(scale) and scale > 0 else 100.0
        real = WALLS.get(wall_kind, WALLS["brick"])["depth"]
        depth = min(real / scale, 0.08 * wall.H, 0.25 * float(np.min(wall.len_mid[wall.len_mid > 0], initial=np.inf)))
        return cls(depth=depth, frame=FRAME_M / scale, frame_depth=0.45 * depth, out=max(0.5 / scale, 2 * depth),
                   sill=DOOR_SILL_M / scale, min_size=MIN_OPENING_M / scale, scale=scale)


# -- what stops an opening -------------------------------------------------------------------
def problems(wall: Wall, face: int, xy: np.ndarray, kind: str, dims: Dims, floors: int,
             others: list[np.ndarray] = ()) -> str | None:
    """Why this outline (wall metres relative to `face`) cannot be cut, or None. `others`:
    existing openings' outlines in the same coordinates."""
    xy = np.asarray(xy, dtype=np.float64)
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    w, h = hi - lo
    S = float(wall.slant[face])
    u_lo, u_hi = wall.run_span(face)
    cum = wall._cum(face)
    x_lo = float(np.interp(u_lo, np.arange(-wall.n, wall.n + 1), cum))
    x_hi = float(np.interp(u_hi, np.arange(-wall.n, wall.n + 1), cum))
    m = dims.frame
    room_w = x_hi - x_lo - 2 * m
    room_h = S - m - (0.0 if kind == "door" else m)
    k = dims.scale  # reasons in real metres, as the user thinks of the building

    def m2(a, b):
        return f"{a * k:.1f} x {b * k:.1f} m"

    if w > room_w or h > room_h:
        return f"larger than its wall: {m2(w, h)} on a {m2(x_hi - x_lo, S)} facade (with room for its frame)"
    if lo[0] < x_lo + m or hi[0] > x_hi - m or hi[1] > S - m or (kind != "door" and lo[1] < m):
        return "reaches past the edge of its wall (move it inside, leaving room for the frame)"
    if min(w, h) < dims.min_size:
        return f"too small: {m2(w, h)} (at least {dims.min_size * k:.1f} m each way)"
    if floors > 1:
        fh = S / floors
        for i in range(1, floors):
            yl = i * fh
            if lo[1] < yl - 1e-9 and hi[1] > yl + 1e-9:
                return f"crosses the floor slab between floors {i} and {i + 1} ({yl * k:.1f} m up the wall)"
    me = Polygon(xy)
    for j, o in enumerate(others):
        if me.distance(Polygon(o)) < m:
            return f"overlaps opening {j + 1} on this facade"
    inner = Polygon(xy).buffer(-dims.frame, join_style="mitre")
    if inner.is_empty or inner.area < 0.05 * me.area:
        return "too small for its frame"
    return None


# -- the cutters and the cut -----------------------------------------------------------------
def _prism(outline: np.ndarray, z0: float, z1: float, back_mat: int, side_mat: int, refine: float | None):
    """Local (x, y, z) prism over a CCW outline from z0 to z1 (z out of the wall), with the
    material of each face: the back cap `back_mat`, the sides `side_mat` (the front cap is
    outside the wall)."""
    cs = m3.CrossSection([np.ascontiguousarray(outline, dtype=np.float64)])
    man = cs.extrude(z1 - z0).translate((0.0, 0.0, z0))
    if refine:
        man = man.refine_to_length(refine)
    mm = man.to_mesh()
    V = np.array(mm.vert_properties, dtype=np.float64)[:, :3]
    F = np.array(mm.tri_verts, dtype=np.int64)
    nz = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])[:, 2]
    cz = V[F].mean(axis=1)[:, 2]
    mats = np.where((np.abs(cz - z0) < 1e-9) & (nz < 0), back_mat, side_mat)
    # the cap at z0 faces -z (into the wall); seen from the recess it is the back, which the
    # subtraction turns around: faces of the hole that look out of the wall
    return V, F, mats


def cutters(wall: Wall, face: int, xy: np.ndarray, kind: str, dims: Dims) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The solids to subtract for one opening (outline in wall metres relative to `face`), as
    (vertices, faces, material per face) in the block's coordinates."""
    o = np.asarray(xy, dtype=np.float64)
    if kind == "door":  # no frame along the threshold: outline and inset reach below the wall
        o = o.copy()
        o[o[:, 1] <= 1e-9, 1] = -dims.sill
    outer = ccw(o)
    inner_poly = _largest(Polygon(outer).buffer(-dims.frame, join_style="mitre"))
    if inner_poly is None:
        raise OpeningError("too small for its frame")
    inner = _ring(inner_poly)
    uv = wall.from_metric(face, outer)
    spans_walls = np.floor(uv[:, 0].min()) != np.floor(uv[:, 0].max() - 1e-9)  # a curved facade
    refine = float(wall.len_mid[face]) * 0.5 if spans_walls else None
    pane = GLASS if kind == "window" else FRAME
    zf = -(dims.depth - dims.frame_depth)
    # reveals frame-coloured as the facade grammar's windows; the ring in the recess is the frame
    parts = [(outer, zf, FRAME, FRAME), (inner, -dims.depth, pane, FRAME)]
    if kind == "door":  # a glazed panel in the upper part of the leaf, set a little behind it
        h = float(o[:, 1].max())
        glazed = _largest(inner_poly.buffer(-dims.frame, join_style="mitre").intersection(
            shapely.box(-1e9, 0.55 * h, 1e9, 1e9)))
        if glazed is not None and glazed.area > 0.05 * inner_poly.area:
            parts.append((_ring(glazed), -(dims.depth + 0.5 * dims.frame_depth), GLASS, FRAME))
    out = []
    for outline, z0, back, side in parts:
        V, F, mats = _prism(outline, z0, dims.out, back, side, refine)
        uvv = wall.from_metric(face, V[:, :2])
        P = wall.point(face, uvv[:, 0], uvv[:, 1]) + V[:, 2:3] * wall.normal(face, uvv[:, 0])
        out.append((P, F, mats))
    return out


PLUG_DEPTH_M = 0.6  # real metres: recesses at most this deep behind the wall are filled by a plug


def plugs(mesh: Mesh, wall: Wall, face: int, xy: np.ndarray, dims: Dims) -> tuple[list, list, list]:
    """What replaces the facade grammar's windows and doors that a new opening touches: solids to
    add (filling their recesses flush with the wall) and to subtract (shaving their raised frames
    and sills off), so the sketched opening replaces them instead of merging with them. They are
    found as pieces of frame- and glass-coloured faces (triangles sharing corners) on the
    opening's facade; pieces reaching out of the opening's neighbourhood (sill courses,
    cornices, the plinth: they run along the facade) stay. The third list says what was
    replaced: [face, "window" | "door"] per piece (a door's piece has no glass)."""
    sel = np.nonzero(np.isin(mesh.materials, (GLASS, FRAME)))[0]
    if not len(sel):
        return [], [], []
    mine = Polygon(xy).buffer(0.5 * dims.frame)
    deep = PLUG_DEPTH_M / dims.scale
    reach = 2.0 / dims.scale  # windows are a few metres across: look that far around the new one
    x0, y0, x1, y1 = mine.bounds
    gx = np.linspace(x0 - reach, x1 + reach, 9)
    gy = np.array([max(y0 - reach, -0.1 * wall.slant[face]), min(y1 + reach, 1.1 * wall.slant[face])])
    guv = wall.from_metric(face, np.array([[x, y] for x in gx for y in gy]))
    gp = wall.point(face, guv[:, 0], guv[:, 1])
    gn = wall.normal(face, guv[:, 0])
    around = np.vstack([gp - deep * gn, gp + deep * gn])
    lo3, hi3 = around.min(axis=0), around.max(axis=0)
    Vm = mesh.vertices.astype(np.float64)
    inside = ((Vm >= lo3) & (Vm <= hi3)).all(axis=1)
    tin = inside[mesh.faces[sel]]  # (T, 3)
    cand = tin.any(axis=1)
    if not cand.any():
        return [], [], []
    F = mesh.faces[sel[cand]].astype(np.int64)
    whole = tin[cand].all(axis=1)
    loc = wall.locate(Vm[F.reshape(-1)])
    n = wall.n
    rel = (loc["edge"] - face + n // 2) % n - n // 2 + loc["t"]
    xyv = wall.to_metric(face, np.column_stack([rel, loc["v"]])).reshape(-1, 3, 2)
    same = (wall.run_of[loc["edge"]] == wall.run_of[face]).reshape(-1, 3).all(axis=1)
    near = np.abs(loc["d"]).reshape(-1, 3).max(axis=1) < deep
    # pieces: frame/glass triangles sharing corners (a window's frame, sill and pane)
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    used, inv = np.unique(F.reshape(-1), return_inverse=True)
    rows = np.repeat(np.arange(len(F)), 3)
    inc = coo_matrix((np.ones(len(rows)), (rows, inv)), shape=(len(F), len(used))).tocsr()
    n_comp, comp = connected_components(inc @ inc.T, directed=False)
    ok = np.ones(n_comp, dtype=bool)
    np.logical_and.at(ok, comp, whole & same & near)  # a piece leaving the neighbourhood stays
    lo = np.full((n_comp, 2), np.inf)
    hi = np.full((n_comp, 2), -np.inf)
    np.minimum.at(lo, np.repeat(comp, 3), xyv.reshape(-1, 2))
    np.maximum.at(hi, np.repeat(comp, 3), xyv.reshape(-1, 2))
    glazed = np.zeros(n_comp, dtype=bool)
    np.logical_or.at(glazed, comp, mesh.materials[sel[cand]] == GLASS)
    adds, shaves, replaced = [], [], []
    g = 0.3 * dims.frame
    for c in np.nonzero(ok)[0]:
        if hi[c, 1] - lo[c, 1] > 0.8 * wall.slant[face] or not mine.intersects(shapely.box(*lo[c], *hi[c])):
            continue
        for z0, z1, into in ((-deep, 0.0, adds), (0.0, dims.out, shaves)):
            V2, F2 = wall_box(wall, face, lo[c] - g, hi[c] + g, z0, z1)
            into.append((V2, F2, np.full(len(F2), WALL)))
        u_mid = wall.from_metric(face, [0.5 * (lo[c] + hi[c])])[0, 0]
        replaced.append([int((face + np.floor(u_mid)) % n), "window" if glazed[c] else "door"])
    return adds, shaves, replaced


def wall_box(wall: Wall, face: int, lo, hi, z0: float, z1: float) -> tuple[np.ndarray, np.ndarray]:
    """A box on the wall: wall metres lo..hi (relative to `face`), z0..z1 along the wall's normal,
    split at the wall's joints so that at z = 0 it lies exactly on the wall, curved or not."""
    cum = wall._cum(face)
    xs = np.unique(np.concatenate([[lo[0], hi[0]], cum[(cum > lo[0]) & (cum < hi[0])]]))
    m = len(xs)
    # local grid (x_i, y_j, z_k), index (i * 2 + j) * 2 + k
    loc = np.array([[x, y, z] for x in xs for y in (lo[1], hi[1]) for z in (z0, z1)], dtype=np.float64)

    def idx(i, j, k):
        return (i * 2 + j) * 2 + k

    quads = []
    for i in range(m - 1):
        quads += [(idx(i, 0, 1), idx(i + 1, 0, 1), idx(i + 1, 1, 1), idx(i, 1, 1)),  # front (+z)
                  (idx(i, 0, 0), idx(i, 1, 0), idx(i + 1, 1, 0), idx(i + 1, 0, 0)),  # back
                  (idx(i, 0, 0), idx(i + 1, 0, 0), idx(i + 1, 0, 1), idx(i, 0, 1)),  # bottom (-y)
                  (idx(i, 1, 0), idx(i, 1, 1), idx(i + 1, 1, 1), idx(i + 1, 1, 0))]  # top
    quads += [(idx(0, 0, 0), idx(0, 0, 1), idx(0, 1, 1), idx(0, 1, 0)),  # left end (-x)
              (idx(m - 1, 0, 0), idx(m - 1, 1, 0), idx(m - 1, 1, 1), idx(m - 1, 0, 1))]
    q = np.array(quads, dtype=np.int64)
    F = np.vstack([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
    # outward in local coordinates (the map onto the wall keeps orientation)
    c = loc.mean(axis=0)
    nrm = np.cross(loc[F[:, 1]] - loc[F[:, 0]], loc[F[:, 2]] - loc[F[:, 0]])
    flip = (nrm * (loc[F].mean(axis=1) - c)).sum(1) < 0
    F[flip] = F[flip][:, ::-1]
    uv = wall.from_metric(face, loc[:, :2])
    P = wall.point(face, uv[:, 0], uv[:, 1]) + loc[:, 2:3] * wall.normal(face, uv[:, 0])
    return P, F


def cut(mesh: Mesh, cuts: list[tuple[np.ndarray, np.ndarray, np.ndarray]], adds=()) -> Mesh:
    """`mesh` with `adds` united and the cutters subtracted, every output face keeping its
    material (manifold3d keeps each input triangle's face id through the booleans). Raises
    OpeningError when it fails."""
    if not cuts and not adds:
        return mesh
    mats = [np.asarray(mesh.materials, dtype=np.int64)]
    start = 0

    def solid(V, F):
        nonlocal start
        m = csg.M(m3.Mesh(vert_properties=np.ascontiguousarray(V, dtype=np.float32),
                          tri_verts=np.ascontiguousarray(F, dtype=np.uint32),
                          face_id=np.arange(start, start + len(F), dtype=np.uint32)))
        start += len(F)
        if m.status() != m3.Error.NoError:
            raise OpeningError(f"invalid solid for the cut: {m.status().name}")
        return m

    try:
        body = solid(mesh.vertices, mesh.faces)
        plus = []
        for V, F, m in adds:
            plus.append(solid(V, F))
            mats.append(np.asarray(m, dtype=np.int64))
        minus = []
        for V, F, m in cuts:
            minus.append(solid(V, F))
            mats.append(np.asarray(m, dtype=np.int64))
        if plus:
            body = csg.M.batch_boolean([body] + plus, m3.OpType.Add)
        res = csg.M.batch_boolean([body] + minus, m3.OpType.Subtract) if minus else body
        mm = res.to_mesh()
    except csg.MANIFOLD_ERRORS as e:
        raise OpeningError(f"the cut failed: {e or type(e).__name__}") from None
    V = np.array(mm.vert_properties, dtype=np.float32)[:, :3].copy()
    F = np.array(mm.tri_verts, dtype=np.int64).copy()
    if not len(F):
        raise OpeningError("the cut left nothing")
    table = np.concatenate(mats)
    fid = np.asarray(mm.face_id, dtype=np.int64)
    mat = table[np.clip(fid, 0, len(table) - 1)].astype(np.uint8)
    v64 = V.astype(np.float64)
    area = 0.5 * np.linalg.norm(np.cross(v64[F[:, 1]] - v64[F[:, 0]], v64[F[:, 2]] - v64[F[:, 0]]), axis=1)
    if (area <= csg.MIN_AREA).any():
        V, F, mat = csg.weld_slivers(V, F, mat)
    out = Mesh(V, F.astype(np.int32), mat)
    problem = csg.mesh_problem(out, watertight=False)
    if problem is not None:
        raise OpeningError(f"the cut is invalid: {problem}")
    return out
