"""A small CGA-like facade split grammar for building masses, built directly as one mesh.

    Mass      -> Sections*       along y: a plinth (blocks on the ground), a wall section per
                                 floor (count = round(H / fh)), a cornice at every floor line,
                                 a crowning cornice at the roof line
    Section   -> ring of quads   between two copies of the outline (a band: the outline offset
                                 by mitred edge offsets, joined by horizontal rings of quads)
    Facade    -> Tile*           each facade run (edges between corners > 25 deg) split by the
                                 window spacing (count = floor(L / ws), at least 1 if it fits)
    Tile      -> Window | Door   a stamp in the facade plane: raised frame, reveal, recessed
                                 glass (or door leaf), a sill under a window; the wall strip of
                                 its facade and floor is triangulated around the stamp's border
                                 door: the ground-floor tile facing +z (towards the default
                                 viewer), only for blocks standing on the ground
    window 'rect'   rectangular windows      'arched'  rectangle + half disc
           'ribbon' one continuous glass strip per floor around the whole mass (an inset band)
           'none'   the plain prism (no details, no door)
    wall 'glass'    curtain wall: every facade face is glass, frame-coloured grooves at the floor
                    lines, raised mullions, no punched windows (the window style is ignored)
    wall brick/concrete/stucco/wood change recess depth and sills (table `WALLS`).

No boolean is involved: every border vertex is shared between neighbouring pieces, so the mesh
is closed and 2-manifold by construction (the engine checks every generator's mesh once,
engine/validity.py; nothing here checks it again). Openings on curved runs get their own flat
facet (the outline is cut at the ends of the opening's span). All sizes are real metres divided
by the model scale (workspace metres); docs/generation.md has the sizes and the rules.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from buildingsketch.engine.geometry import csg
from buildingsketch.engine.geometry import polygon as pg
from buildingsketch.engine.mesh import Mesh


# real-world metres
WALLS = {
    "brick": {"depth": 0.25, "sill": 0.10},
    "concrete": {"depth": 0.35, "sill": 0.0},
    "stucco": {"depth": 0.20, "sill": 0.06},
    "wood": {"depth": 0.12, "sill": 0.05},
    "glass": {"depth": 0.10, "sill": 0.0},
}
WINDOWS = ("rect", "arched", "ribbon", "none")
MAX_OPENINGS = 240  # beyond this the tile width grows so generation stays fast
CORNER_DEG = 25.0


def _metres(value, default: float) -> float:
    """An appearance length in real metres; anything unusable (not a number, NaN, <= 0.5 m)
    falls back to `default`."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return default
    return v if np.isfinite(v) and v > 0.5 else default


@dataclass(frozen=True)
class Style:
    floor_height: float  # workspace metres
    window_spacing: float  # workspace metres
    window: str
    wall: str
    scale: float  # real metres per workspace metre

    @classmethod
    def from_appearance(cls, appearance: dict | None, model_scale: float) -> "Style":
        a = dict(appearance or {})
        scale = float(model_scale) if model_scale and np.isfinite(model_scale) and model_scale > 0 else 100.0
        fh = _metres(a.get("floor_height"), 3.0)
        ws = _metres(a.get("window_spacing"), 3.0)
        window = a.get("window", "rect")
        window = window if window in WINDOWS else "rect"
        wall = a.get("wall", "brick")
        wall = wall if wall in WALLS else "brick"
        return cls(fh / scale, ws / scale, window, wall, scale)

    def r(self, metres: float) -> float:
        """Real metres -> workspace metres."""
        return metres / self.scale


def facade_runs(poly) -> list[list[int]]:
    """Edges grouped into facades: consecutive edges whose vertex turns less than CORNER_DEG.
    A loop without corners is one closed run."""
    p = pg.as2d(poly)
    n = len(p)
    e = np.roll(p, -1, axis=0) - p
    e /= np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-300)
    cosang = (np.roll(e, 1, axis=0) * e).sum(1)  # turn at vertex j between edge j-1 and j
    corner = np.degrees(np.arccos(np.clip(cosang, -1, 1))) >= CORNER_DEG
    idx = np.nonzero(corner)[0]
    if len(idx) == 0:
        return [list(range(n))]
    runs = []
    for k, s in enumerate(idx):
        t = idx[(k + 1) % len(idx)]
        length = (t - s) % n or n
        runs.append([int((s + i) % n) for i in range(length)])
    return runs


def _run_vertices(edges, n):
    return np.array([edges[0]] + [(e + 1) % n for e in edges], dtype=np.int64)


def _over_budget(cost: np.ndarray, widths: np.ndarray, budget: int) -> set[int]:
    """Runs left without windows so that the others fit in `budget` openings: the runs with the
    widest tiles keep theirs (ties: the earlier run)."""
    order = np.lexsort((np.arange(len(cost)), -widths))
    used, skip = 0, set()
    for i in order:
        if cost[i] and used + cost[i] <= budget:
            used += int(cost[i])
        else:
            skip.add(int(i))
    return skip


def _tiles(length: float, spacing: float, min_w: float) -> int:
    n = int(np.floor(length / spacing))
    if n == 0 and length >= 1.6 * min_w:
        n = 1
    return n


# ---------------------------------------------------------------------------------------------
# Details (real metres at a 3 m floor; lower floors scale them down so they always fit)

@dataclass(frozen=True)
class Details:
    fw: float  # frame width around an opening
    fp: float  # frame: how far it stands proud of the wall
    sill_h: float
    sill_e: float  # sill: how far it reaches past the frame on each side
    sill_p: float  # sill: how far it stands proud (0: no sills)
    cornice_h: float
    cornice_o: float
    top_h: float  # crowning cornice at the roof line
    top_o: float
    plinth_h: float
    plinth_o: float
    margin: float  # smallest gap between two details

    @classmethod
    def of(cls, style: Style, fh: float) -> "Details":
        k = min(1.0, fh * style.scale / 3.0)

        def r(m):
            return style.r(m * k)

        sill = WALLS[style.wall]["sill"]
        fp = r(0.05)
        return cls(fw=r(0.08), fp=fp, sill_h=r(0.07), sill_e=r(0.06),
                   sill_p=max(r(sill), fp + r(0.03)) if sill > 0 else 0.0,
                   cornice_h=r(0.18), cornice_o=r(0.08), top_h=r(0.30), top_o=r(0.16),
                   plinth_h=r(0.30), plinth_o=r(0.06), margin=r(0.03))


@dataclass
class Stamp:
    """One opening's surround in local coordinates (x along the facade, y up it, z out of it,
    origin at the opening's centre): an open surface whose only border is `hole`, a loop on the
    wall plane z = 0 (CCW in x, y) that the wall around it is triangulated against."""
    X: np.ndarray  # (V, 3)
    F: np.ndarray  # (T, 3), outward
    M: np.ndarray  # (T,) material ids
    hole: np.ndarray  # vertex indices of the wall-plane loop
    hx: float  # half width on the wall plane
    ylo: float
    yhi: float
    zlo: float
    zhi: float
    hole_area: float = 0.0


def _quads(a, b, c, d):
    a, b, c, d = (np.atleast_1d(np.asarray(x, dtype=np.int64)) for x in (a, b, c, d))
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def _fan(loop):
    loop = np.asarray(loop, dtype=np.int64)
    return np.stack([np.full(len(loop) - 2, loop[0]), loop[1:-1], loop[2:]], 1)


def _stamp(kind: str, w: float, h: float, det: Details, depth: float, back) -> Stamp:
    """A window ('rect', 'arched') or door ('door'): a raised frame (outer sides, front), the
    reveal down to the recess back (glass, or the door leaf), and for windows with a sill a
    sill under the frame (the frame's bottom member sits on it)."""
    fw, fp = det.fw, det.fp
    if kind == "bar":  # a mullion: a raised bar, no opening
        o = np.array([(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)])
        X = np.vstack([np.column_stack([o, np.zeros(4)]), np.column_stack([o, np.full(4, fp)])])
        i = np.arange(4)
        j = (i + 1) % 4
        F = np.vstack([_quads(i, j, j + 4, i + 4), _quads(4, 5, 6, 7)])  # sides out, front +z
        return Stamp(X, F, np.full(len(F), csg.FRAME, dtype=np.uint8), i.copy(), w / 2, -h / 2, h / 2, 0.0, fp, w * h)
    if kind == "arched":
        r = w / 2
        yc = max(h / 2 - r, -h / 2 + 0.25 * h)
        ang = np.linspace(0.0, np.pi, 13)
        inner = np.array([(-r, -h / 2), (r, -h / 2)] + [(r * np.cos(a), yc + r * np.sin(a)) for a in ang])
        outer = np.array([(-r - fw, -h / 2 - fw), (r + fw, -h / 2 - fw)]
                         + [((r + fw) * np.cos(a), yc + (r + fw) * np.sin(a)) for a in ang])
    else:
        inner = np.array([(-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2)])
        outer = inner + np.array([(-fw, -fw), (fw, -fw), (fw, fw), (-fw, fw)])
    m = len(inner)
    sill = det.sill_p > fp and kind != "door"

    def lay(p2, z):
        return np.column_stack([p2, np.full(len(p2), z)])

    X = [lay(outer, 0.0), lay(outer, fp), lay(inner, fp), lay(inner, -depth)]
    O0, Of, If, Ib = (np.arange(m) + i * m for i in range(4))
    i = np.arange(m)
    j = (i + 1) % m
    tris, want, mats = [], [], []

    def add(t, direction, mat):
        tris.append(t)
        want.append(np.broadcast_to(np.asarray(direction, dtype=np.float64), (len(t), 3)))
        mats.append(np.full(len(t), mat, dtype=np.uint8))

    e = outer[j] - outer[i]
    side_out = np.column_stack([e[:, 1], -e[:, 0], np.zeros(m)])  # right of a CCW loop: outward
    keep = i != 0 if sill else np.ones(m, dtype=bool)
    add(_quads(O0[i][keep], O0[j][keep], Of[j][keep], Of[i][keep]), np.vstack([side_out[keep]] * 2), csg.FRAME)
    add(_quads(Of[i], Of[j], If[j], If[i]), (0, 0, 1), csg.FRAME)
    add(_quads(If[i], If[j], Ib[j], Ib[i]), -np.vstack([side_out] * 2), csg.FRAME)
    add(_fan(Ib), (0, 0, 1), back)
    hx = float(outer[:, 0].max())
    ylo = float(outer[:, 1].min())
    if sill:
        x0, x1, yb = outer[0, 0], outer[1, 0], outer[0, 1]
        xs0, xs1, ys0, ps = x0 - det.sill_e, x1 + det.sill_e, yb - det.sill_h, det.sill_p
        n0 = 4 * m
        X.append(np.array([(xs0, ys0, 0), (xs1, ys0, 0), (xs1, yb, 0), (xs0, yb, 0),
                           (xs0, ys0, ps), (xs1, ys0, ps), (xs1, yb, ps), (xs0, yb, ps),
                           (x0, yb, ps), (x1, yb, ps)], dtype=np.float64))
        s0, s1, s2, s3, t0, t1, t2, t3, m0, m1 = range(n0, n0 + 10)
        add(_quads(s0, s1, t1, t0), (0, -1, 0), csg.FRAME)
        add(_quads(s1, s2, t2, t1), (1, 0, 0), csg.FRAME)
        add(_quads(s3, s0, t0, t3), (-1, 0, 0), csg.FRAME)
        add(_fan([t0, t1, t2, m1, m0, t3]), (0, 0, 1), csg.FRAME)
        add(_fan([s3, O0[0], Of[0], m0, t3]), (0, 1, 0), csg.FRAME)
        add(_quads(Of[0], Of[1], m1, m0), (0, 1, 0), csg.FRAME)
        add(_fan([s2, t2, m1, Of[1], O0[1]]), (0, 1, 0), csg.FRAME)
        hole = np.array([s0, s1, s2, *O0[1:], O0[0], s3], dtype=np.int64)
        hx, ylo = float(xs1), float(ys0)
    else:
        hole = O0.copy()
    X = np.vstack(X)
    F = np.vstack(tris)
    W = np.vstack(want)
    nrm = np.cross(X[F[:, 1]] - X[F[:, 0]], X[F[:, 2]] - X[F[:, 0]])
    flip = (nrm * W).sum(1) < 0
    F[flip] = F[flip][:, ::-1]
    h2 = X[hole, :2]
    area = 0.5 * float(np.dot(h2[:, 0], np.roll(h2[:, 1], -1)) - np.dot(np.roll(h2[:, 0], -1), h2[:, 1]))
    return Stamp(X, F, np.concatenate(mats), hole, hx, ylo, float(outer[:, 1].max()), -depth,
                 max(fp, det.sill_p if sill else 0.0), area)


# ---------------------------------------------------------------------------------------------
# mesh assembly


class _Buf:
    def __init__(self):
        self.V: list = []
        self.F: list = []
        self.M: list = []
        self.n = 0

    def verts(self, v) -> int:
        v = np.asarray(v, dtype=np.float64).reshape(-1, 3)
        self.V.append(v)
        self.n += len(v)
        return self.n - len(v)

    def faces(self, f, mat):
        f = np.asarray(f, dtype=np.int64).reshape(-1, 3)
        if len(f):
            self.F.append(f)
            self.M.append(np.broadcast_to(np.asarray(mat, dtype=np.uint8), (len(f),)))

    def mesh(self) -> Mesh:
        return Mesh(np.vstack(self.V), np.vstack(self.F), np.concatenate(self.M))


def _cap(P) -> np.ndarray:
    """Triangles of a CCW-from-above outline, facing up (triangulated in (x, -z))."""
    return np.asarray(csg.m3.triangulate([np.column_stack([P[:, 0], -P[:, 1]])]), dtype=np.int64).reshape(-1, 3)


def plain_mesh(top, base, y0: float, y1: float, side: int) -> Mesh:
    """The plain prism as one indexed mesh (no boolean): roof cap, ground cap, side faces."""
    t, b = pg.as2d(top), pg.as2d(base)
    k = len(t)
    V = np.vstack([np.column_stack([b[:, 0], np.full(k, y0), b[:, 1]]),
                   np.column_stack([t[:, 0], np.full(k, y1), t[:, 1]])])
    ct, cb = _cap(t) + k, _cap(b)[:, ::-1]
    i = np.arange(k)
    j = (i + 1) % k
    F = np.vstack([ct, cb, _quads(i, j, j + k, i + k)])
    mats = np.concatenate([np.full(len(ct), csg.ROOF), np.full(len(cb), csg.GROUND), np.full(2 * k, side)])
    return Mesh(V, F, mats)


def _angles(poly) -> np.ndarray:
    """Interior angle (radians) at every vertex of a CCW-from-above outline."""
    p = pg.as2d(poly)
    a = p - np.roll(p, 1, axis=0)
    b = np.roll(p, -1, axis=0) - p
    cross = -(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])  # > 0: a left turn seen from above (convex)
    return np.pi - np.arctan2(cross, (a * b).sum(1))


def _clearance(angles, inward: float, outward: float) -> np.ndarray:
    """How far an opening must stay from each corner so that its recess (`inward` deep) stays
    inside the solid at a convex corner and its frame and sill (`outward`) clear the other
    facade at a concave one (the corner's mitre line)."""
    half = np.clip(angles / 2, 1e-3, np.pi - 1e-3)
    cin = np.where(angles < np.pi, inward / np.tan(half), 0.0)
    cout = np.where(angles > np.pi, outward / np.tan(np.pi - half), 0.0)
    return np.maximum(np.maximum(cin, cout), 0.0)


def _face_frames(B, T, y0, y1):
    """Per edge m of the (base, top) outlines: unit t (along the edge), u (up the facade
    plane), n (out of it), as (k, 3) arrays."""
    k = len(T)
    e = np.roll(T, -1, axis=0) - T
    t = np.column_stack([e[:, 0], np.zeros(k), e[:, 1]])
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-300)
    mid_t = 0.5 * (T + np.roll(T, -1, axis=0))
    mid_b = 0.5 * (B + np.roll(B, -1, axis=0))
    up = np.column_stack([mid_t[:, 0] - mid_b[:, 0], np.full(k, y1 - y0), mid_t[:, 1] - mid_b[:, 1]])
    up -= (up * t).sum(1, keepdims=True) * t
    up /= np.maximum(np.linalg.norm(up, axis=1, keepdims=True), 1e-300)
    n = np.cross(t, up)
    return t, up, n


def _locate(s_cum, s):
    """(segment index, fraction) of arc length s on a polyline with cumulative lengths s_cum."""
    e = int(np.clip(np.searchsorted(s_cum, s, side="right") - 1, 0, len(s_cum) - 2))
    seg = s_cum[e + 1] - s_cum[e]
    return e, float((s - s_cum[e]) / seg) if seg > 0 else 0.0


def _flatten(top, base, cuts, tilted):
    """The outline with every span in `cuts` [(vertex ids of the run, cumulative top lengths,
    s_a, s_b, column)] replaced by one straight edge (its chord), so that each opening on a
    curved facade lies on a plane. Returns (top, base, face of each column, source edge of
    every new edge) or None when the tilted base cannot follow."""
    nv = len(top)
    removed = set()
    on_edge: dict[int, list] = {}
    at_vertex: dict[int, list] = {}
    for vid, s_cum, sa, sb, col in cuts:
        ends = []
        for tag, s in (("a", sa), ("b", sb)):
            e, a = _locate(s_cum, s)
            seg = s_cum[e + 1] - s_cum[e]
            snap = 1e-3 * seg
            if a * seg <= snap:
                ends.append(("v", e))
                at_vertex.setdefault(int(vid[e]), []).append((tag, col))
            elif (1 - a) * seg <= snap:
                ends.append(("v", e + 1))
                at_vertex.setdefault(int(vid[e + 1]), []).append((tag, col))
            else:
                ends.append(("e", e))
                on_edge.setdefault(int(vid[e]), []).append((a, tag, col, int(vid[e]), int(vid[e + 1])))
        # run vertices strictly inside the span go
        first = ends[0][1] + 1
        last = ends[1][1] if ends[1][0] == "e" else ends[1][1] - 1
        for q in range(first, last + 1):
            removed.add(int(vid[q]))
    pts, src, face = [], [], {}
    for i in range(nv):
        if i not in removed:
            for tag, col in at_vertex.get(i, ()):
                if tag == "a":
                    face[col] = len(pts)
            pts.append(top[i])
            src.append(i)
        for a, tag, col, i0, i1 in sorted(on_edge.get(i, ()), key=lambda c: c[0]):
            if tag == "a":
                face[col] = len(pts)
            pts.append(top[i0] + a * (top[i1] - top[i0]))
            src.append(i)
    T = np.array(pts)
    src = np.array(src, dtype=np.int64)
    if not tilted:
        return T, T, face, src
    d = (pg.outward_normals(top) * (base - top)).sum(1)  # each edge's outward offset at the base
    B = pg.offset_edges(T, d[src])
    if B is None:
        return None
    return T, B, face, src


# ---------------------------------------------------------------------------------------------
# the grammar


def _sections(style: Style, det: Details | None, y0, y1, floors, fh, ground, ribbon_depth, no_ribbon_floor0):
    """The body split along y into sections (ya, yb, offset, material, floor): walls (offset 0,
    floor >= 0: they hold that floor's openings) and bands offset from the outline (a plinth,
    a cornice per floor line, the crowning cornice, ribbon grooves and their sill ledges,
    curtain-wall grooves)."""
    side = csg.GLASS if style.wall == "glass" else csg.WALL
    if det is None:
        return [(y0, y1, 0.0, side, 0)]
    out = []
    y = y0
    if ground:
        out.append((y0, y0 + det.plinth_h, det.plinth_o, csg.FRAME, -1))
        y = y0 + det.plinth_h
    curtain = style.wall == "glass"
    for f in range(floors):
        top = y0 + (f + 1) * fh
        if f < floors - 1:
            hi = top - (style.r(0.06) if curtain else det.cornice_h / 2)
        else:
            hi = y1 - (det.top_h / 2 if curtain else det.top_h)
        if ribbon_depth and not (f == 0 and no_ribbon_floor0):
            r0, r1 = y0 + (f + 0.3) * fh, y0 + (f + 0.8) * fh
            lh = det.sill_h if det.sill_p > 0 else 0.0
            out.append((y, r0 - lh, 0.0, side, -1))
            if lh:
                out.append((r0 - lh, r0, det.sill_p, csg.FRAME, -1))
            out.append((r0, r1, -ribbon_depth, csg.GLASS, -2))
            out.append((r1, hi, 0.0, side, -1))
        else:
            out.append((y, hi, 0.0, side, f))
        if f < floors - 1:
            if curtain:
                g = style.r(0.06)
                out.append((hi, top + g, -style.r(0.1), csg.FRAME, -1))
                y = top + g
            else:
                out.append((hi, top + det.cornice_h / 2, det.cornice_o, csg.FRAME, -1))
                y = top + det.cornice_h / 2
        else:
            out.append((hi, y1, det.top_o / 2 if curtain else det.top_o, csg.FRAME, -1))
    return out


def _offsets(P, dists) -> dict:
    """Uniform mitred offsets of a CCW outline for several distances (one normal computation):
    {d: outline or None when it folds or crosses itself}. Only the largest offset on each side
    is tested for self-crossing (shapely); a smaller one on the same side is taken as simple
    when that one is (crossings grow with the distance), else tested itself."""
    n1 = pg.outward_normals(P)
    n0 = np.roll(n1, 1, axis=0)
    bis = n0 + n1
    bis /= np.maximum(np.linalg.norm(bis, axis=1, keepdims=True), 1e-300)
    mit = bis / np.maximum((bis * n0).sum(1), 1e-9)[:, None]
    e0 = np.roll(P, -1, axis=0) - P
    de = np.roll(mit, -1, axis=0) - mit
    ds = sorted(set(float(d) for d in dists))
    out = {0.0: P} if 0.0 in ds else {}
    for side in ([d for d in ds if d < 0], [d for d in ds if d > 0][::-1]):
        simple = None
        for d in side:  # farthest first
            Q = P + d * mit
            ok = bool(np.isfinite(Q).all() and ((e0 * (e0 + d * de)).sum(1) > 0).all())
            if ok and not simple:
                simple = pg.is_simple(Q) and pg.area_from_above(Q) > 0
                ok = simple
            out[d] = Q if ok else None
    return out


def build_mass(top, base, y0: float, y1: float, style: Style, door: bool = True, runs=None) -> tuple[Mesh, dict]:
    """Mesh of a mass between `base` (at y0) and `top` (at y1), both CCW with the same vertex
    count, detailed by the facade grammar. `runs` (edge index lists) overrides the facade
    grouping. `door`: the block stands on the ground (a door and a plinth). Returns (mesh,
    info) where info is plain data. The mesh is built directly as one indexed surface (no
    boolean): every section, band, opening surround and wall strip shares its border vertices
    with its neighbours, so it is closed and 2-manifold by construction."""
    top = pg.as2d(top)
    base = pg.as2d(base)
    H = float(y1 - y0)
    curtain = style.wall == "glass"
    side = csg.GLASS if curtain else csg.WALL
    floors = max(1, int(round(H / style.floor_height)))
    fh = H / floors
    info = {"floors": floors, "floor_height": float(fh), "windows": 0, "door": False,
            "window": style.window, "wall": style.wall, "grammar_openings": []}
    if style.window == "none" and not curtain:
        return plain_mesh(top, base, y0, y1, side), info
    det = Details.of(style, fh)
    if det.margin < 2e-6:  # details far below a millimetre of workspace: float32 would fold them
        return plain_mesh(top, base, y0, y1, side), info
    kscale = min(1.0, fh * style.scale / 3.0)
    nv = len(top)
    tilted = not np.array_equal(base, top)
    wall = WALLS[style.wall]
    depth = min(style.r(wall["depth"]), 0.08 * H, 0.2 * np.sqrt(abs(pg.area_from_above(top))))
    outward = max(det.fp, det.sill_p)
    # the recesses of facing facades must not meet, nor their frames across a gap
    probe = [-1.05 * depth, -0.525 * depth, -0.2625 * depth, 1.05 * outward]
    chk = [_offsets(top, probe)] + ([_offsets(base, probe)] if tilted else [])
    depth = next((-d / 1.05 for d in probe[:3] if all(c[d] is not None for c in chk)), 0.0)
    frames_fit = all(c[probe[3]] is not None for c in chk)
    runs_idx = runs if runs is not None else facade_runs(top)
    ribbon = style.window == "ribbon" and not curtain and depth > 0
    if style.window == "ribbon" and not curtain and not ribbon:
        info["ribbon_fallback"] = "outline too small to inset; no ribbon windows"
    punched = style.window in ("rect", "arched") and not curtain and depth > 0 and frames_fit
    want_door = bool(door) and depth > 0 and frames_fit
    if not frames_fit and style.window in ("rect", "arched"):
        info["openings_fallback"] = "facades too close to each other for window frames"
    kind = "arched" if style.window == "arched" else "rect"
    win_h = (0.55 if kind == "arched" else 0.5) * fh
    win_lo = (0.3 if kind == "arched" else 0.35) * fh
    spacing = style.window_spacing
    min_w = style.r(0.6)
    nrm_top = pg.outward_normals(top)

    # --- tiles: which columns get an opening, and how wide ---------------------------------
    cols = []  # per column: run vertices, sigma along the run, window width w, door width dw
    w_min = style.r(0.45) * kscale
    mullions = curtain and frames_fit
    if punched or want_door or mullions:
        dh_in = depth
        if tilted:
            d_edge = (nrm_top * (base - top)).sum(1)
            dh_in = depth / max(float((H / np.sqrt(H ** 2 + d_edge ** 2)).min()), 0.3)
        clear = _clearance(_angles(top), dh_in, outward) + det.margin
        seg_t = np.linalg.norm(np.roll(top, -1, axis=0) - top, axis=1)
        seg_b = np.linalg.norm(np.roll(base, -1, axis=0) - base, axis=1)

        flat_extra = det.margin + 0.3 * depth
        slant0 = slant1 = np.zeros(nv)
        if tilted:
            # a tilted neighbour slants this facade's side: across an opening's height (at most
            # half a floor either way) the side comes that much closer
            te, ue, _ = _face_frames(base, top, y0, y1)
            D = np.column_stack([top[:, 0] - base[:, 0], np.full(nv, H), top[:, 1] - base[:, 1]])
            D1 = np.roll(D, -1, axis=0)
            hv = 0.5 * fh / np.maximum(ue[:, 1], 0.3)
            slant0 = np.abs((D * te).sum(1)) / np.maximum(np.abs((D * ue).sum(1)), 1e-12) * hv
            slant1 = np.abs((D1 * te).sum(1)) / np.maximum(np.abs((D1 * ue).sum(1)), 1e-12) * hv

        R = len(runs_idx)
        r_len = np.array([len(e) for e in runs_idx])
        r_edges = np.concatenate([np.asarray(e, dtype=np.int64) for e in runs_idx])
        r_at = np.concatenate([[0], np.cumsum(r_len)[:-1]])
        seg_m = np.linalg.norm(np.roll(0.5 * (base + top), -1, axis=0) - 0.5 * (base + top), axis=1)
        lt, lb, lm = (np.add.reduceat(q[r_edges], r_at) for q in (seg_t, seg_b, seg_m))
        L_run = np.minimum(lt, lb)
        first_e = r_edges[r_at]
        last_e = r_edges[r_at + r_len - 1]
        c0 = clear[first_e] + slant0[first_e]  # a run starts at its first edge's vertex
        c1 = clear[(last_e + 1) % nv] + slant1[last_e]
        # on a curved run each opening gets its own flat facet, a little wider than it
        extra = np.where(r_len > 1, flat_extra, 0.0)

        def layout(spacing):
            """Every tile's column (its run, sigma, window width, room) and per run how many
            windows fit (a tile too narrow for a framed window next to a corner gets none)."""
            short = np.minimum(L_run, lm)
            n = np.floor(short / spacing).astype(np.int64)
            n[(n == 0) & (short >= 1.6 * min_w)] = 1
            widths = np.where(n > 0, lm / np.maximum(n, 1), 0.0)
            r = np.repeat(np.arange(R), n)
            i = np.arange(len(r)) - np.repeat(np.cumsum(n) - n, n)
            sig = (i + 0.5) / n[r]
            tw = L_run[r] / n[r]
            room = np.minimum(np.minimum(0.5 * tw - det.margin, sig * L_run[r] - c0[r]),
                              (1 - sig) * L_run[r] - c1[r]) - extra[r]
            w = np.minimum(np.minimum(0.45 * spacing, 0.6 * tw), 2 * (room - det.fw - det.sill_e))
            cost = np.bincount(r, weights=(w >= w_min), minlength=R).astype(np.int64) * (floors if punched else 1)
            return (r, sig, tw, room, w), cost, widths

        tiles, cost, widths = layout(spacing)
        if cost.sum() > MAX_OPENINGS:
            spacing *= cost.sum() / MAX_OPENINGS
            info["window_spacing_stretched"] = float(spacing * style.scale)
            tiles, cost, widths = layout(spacing)
        skip = set()
        if cost.sum() > MAX_OPENINGS:
            # many short facades (a crenellated outline) each keep a window per floor whatever
            # the spacing: the budget is the block's, so the facades with the widest tiles keep
            # theirs and the rest stay plain
            skip = _over_budget(cost, widths, MAX_OPENINGS)
            info["windowless_facades"] = len(skip)
        r_of, sig, tw, room, w = tiles
        if skip:
            w = np.where(np.isin(r_of, list(skip)), 0.0, w)
        edge = first_e[r_of].copy()
        vids: dict = {}
        for q in range(len(r_of)):
            ri = int(r_of[q])
            if ri not in vids:
                edges = runs_idx[ri]
                vids[ri] = (_run_vertices(edges, nv), np.concatenate([[0.0], np.cumsum(seg_t[edges])]))
            vid, s_cum = vids[ri]
            if len(vid) > 2:
                e_loc = int(np.clip(np.searchsorted(s_cum, sig[q] * lt[ri], side="right") - 1, 0, len(vid) - 2))
                edge[q] = runs_idx[ri][e_loc]
            cols.append({"vid": vid, "s_cum": s_cum, "sig": float(sig[q]), "w": float(w[q]), "room": float(room[q]),
                         "tw": float(tw[q]), "dw": 0.0, "edge": int(edge[q])})
    # the door: on a wide enough ground-floor tile, the one facing +z the most
    if want_door and cols:
        best, best_nz = None, -np.inf
        for c in cols:
            dw = min(style.r(1.2), 0.7 * c["tw"], 2 * (c["room"] - det.fw))
            if c["tw"] < style.r(1.5) or dw < style.r(0.7) * kscale:
                continue
            nz = float(nrm_top[c["edge"], 1])
            if nz > best_nz + 1e-9:
                best, best_nz = c, nz
        if best is not None:
            best["dw"] = min(style.r(1.2), 0.7 * best["tw"], 2 * (best["room"] - det.fw))
    # a ribbon block's ground floor has the door and punched windows instead of its ribbon
    no_rib0 = ribbon and any(c["dw"] > 0 for c in cols)
    cols = [c for c in cols if ((punched or no_rib0) and c["w"] >= w_min) or c["dw"] > 0]
    if mullions:
        # a curtain wall's mullions: raised bars every half window spacing, on every floor
        bw = style.r(0.12) * kscale
        nb = np.floor(L_run / (0.5 * style.window_spacing)).astype(np.int64)
        if int((np.maximum(nb - 1, 0)).sum()) * floors > 2 * MAX_OPENINGS:
            nb = np.floor(nb / (int((np.maximum(nb - 1, 0)).sum()) * floors / (2 * MAX_OPENINGS))).astype(np.int64)
        doors = [c for c in cols if c["dw"] > 0]
        for ri in np.nonzero(nb >= 2)[0]:
            ri = int(ri)
            sig = np.arange(1, nb[ri]) / nb[ri]
            room = np.minimum(sig * L_run[ri] - c0[ri], (1 - sig) * L_run[ri] - c1[ri]) - extra[ri]
            if ri not in vids:
                edges = runs_idx[ri]
                vids[ri] = (_run_vertices(edges, nv), np.concatenate([[0.0], np.cumsum(seg_t[edges])]))
            vid, s_cum = vids[ri]
            for q in np.nonzero(room >= bw / 2 + det.margin)[0]:
                e_loc = int(np.clip(np.searchsorted(s_cum, sig[q] * lt[ri], side="right") - 1, 0, len(vid) - 2))
                # not through the door (on the ground floor)
                skip0 = any(d["vid"] is vid and abs(d["sig"] - sig[q]) * L_run[ri] < d["dw"] / 2 + det.fw + bw / 2 + 2 * det.margin
                            for d in doors)
                cols.append({"vid": vid, "s_cum": s_cum, "sig": float(sig[q]), "w": float(bw), "room": float(room[q]),
                             "tw": float(L_run[ri] / nb[ri]), "dw": 0.0, "edge": int(runs_idx[ri][e_loc]),
                             "bar": True, "skip0": skip0})

    # --- flatten curved facades under their openings ----------------------------------------
    T, B = top, base
    cuts = []
    runs_cols: dict = {}
    for ci, c in enumerate(cols):
        if len(c["vid"]) == 2:
            c["face"], c["fsig"] = int(c["vid"][0]), c["sig"]
        else:
            runs_cols.setdefault(id(c["vid"]), []).append(ci)
    for cis in runs_cols.values():
        cis = sorted(cis, key=lambda ci: cols[ci]["sig"])
        vid, s_cum = cols[cis[0]]["vid"], cols[cis[0]]["s_cum"]
        P = top[vid]
        L = float(s_cum[-1])
        sc = np.array([cols[ci]["sig"] * L for ci in cis])
        need = np.array([cols[ci]["w"] / 2 if cols[ci].get("bar") else
                         max(cols[ci]["w"] / 2 + det.fw + det.sill_e if (punched or no_rib0) else 0.0,
                             cols[ci]["dw"] / 2 + det.fw) for ci in cis]) + flat_extra
        half = need.copy()
        for _ in range(6):  # a chord is shorter than its arc: widen each span until it fits
            a = np.column_stack([np.interp(sc - half, s_cum, P[:, 0]), np.interp(sc - half, s_cum, P[:, 1])])
            b = np.column_stack([np.interp(sc + half, s_cum, P[:, 0]), np.interp(sc + half, s_cum, P[:, 1])])
            chord = 0.5 * np.linalg.norm(b - a, axis=1)
            short = chord < need
            if not short.any():
                break
            half[short] *= 1.0001 * need[short] / np.maximum(chord[short], 1e-300)
        ok = (chord >= need) & (sc - half >= 0.0) & (sc + half <= L)
        last_end = -np.inf
        for q, ci in enumerate(cis):
            if not ok[q] or sc[q] - half[q] < last_end:  # no room, or it meets its neighbour's facet
                cols[ci]["drop"] = True
                continue
            last_end = sc[q] + half[q]
            cuts.append((vid, s_cum, sc[q] - half[q], sc[q] + half[q], ci))
            cols[ci]["fsig"] = 0.5
    if cuts:
        res = _flatten(top, base, cuts, tilted)
        if res is None:  # a tilted curved facade whose base cannot follow: no openings there
            cols = [c for c in cols if len(c["vid"]) == 2]
        else:
            T, B, face, src = res
            first = np.ones(len(src), dtype=bool)
            first[1:] = src[1:] != src[:-1]
            new_of_old = dict(zip(src[first].tolist(), np.nonzero(first)[0].tolist()))
            for ci, c in enumerate(cols):
                if c.get("drop"):
                    continue
                c["face"] = face[ci] if ci in face else new_of_old[c["face"]]
    cols = [c for c in cols if not c.get("drop") and c.get("face") is not None]
    k = len(T)

    # --- sections and their rings ------------------------------------------------------------
    secs = _sections(style, det, y0, y1, floors, fh, bool(door), depth if ribbon else 0.0, no_rib0)
    offs = sorted({s[2] for s in secs})
    ot = _offsets(T, offs)
    ob = _offsets(B, offs) if tilted else ot
    outl = {o: (ob[o], ot[o]) for o in offs}
    if any(ob[o] is None or ot[o] is None for o in offs):
        # a band that cannot be offset (a sliver of an outline): that band is plain wall
        secs = [(ya, yb, 0.0, side, f) if outl[o][0] is None or outl[o][1] is None else (ya, yb, o, mat, f)
                for ya, yb, o, mat, f in secs]
        outl[0.0] = (B, T)
    buf = _Buf()
    ns = len(secs)
    ya_s = np.array([s[0] for s in secs])
    yb_s = np.array([s[1] for s in secs])
    off_s = [s[2] for s in secs]
    shared = np.array([i > 0 and off_s[i - 1] == off_s[i] for i in range(ns)])
    # ring levels: each section's bottom (unless it continues the one below) and top
    lv_y, lv_o, lo_idx, hi_idx = [], [], np.zeros(ns, dtype=np.int64), np.zeros(ns, dtype=np.int64)
    for i in range(ns):
        if not shared[i]:
            lo_idx[i] = len(lv_y)
            lv_y.append(ya_s[i])
            lv_o.append(off_s[i])
        else:
            lo_idx[i] = hi_idx[i - 1]
        hi_idx[i] = len(lv_y)
        lv_y.append(yb_s[i])
        lv_o.append(off_s[i])
    lv_y = np.array(lv_y)
    lam = (lv_y - y0) / H
    pts = np.empty((len(lv_y), k, 3))
    for o in set(lv_o):
        sel = np.array([x == o for x in lv_o])
        b, t = outl[o]
        p = b[None] + lam[sel, None, None] * (t - b)[None]
        pts[sel, :, 0] = p[..., 0]
        pts[sel, :, 2] = p[..., 1]
    pts[:, :, 1] = lv_y[:, None]
    r0 = buf.verts(pts.reshape(-1, 3))
    lo_r = r0 + lo_idx * k  # first vertex of each section's bottom / top ring
    hi_r = r0 + hi_idx * k
    ii = np.arange(k)
    jj = (ii + 1) % k
    # steps between two offsets: a horizontal ring of quads; (lower i, lower j, upper j, upper i)
    # faces down under a step out and up under a step in (e x (e + d n) = -d |e| y)
    st_i = np.nonzero(~shared[1:])[0] + 1
    if len(st_i):
        a = hi_r[st_i - 1][:, None]
        b = lo_r[st_i][:, None]
        buf.faces(_quads((a + ii).ravel(), (a + jj).ravel(), (b + jj).ravel(), (b + ii).ravel()), csg.FRAME)
    buf.faces(_cap(outl[secs[0][2]][0])[:, ::-1] + lo_r[0], csg.GROUND)
    buf.faces(_cap(outl[secs[-1][2]][1]) + hi_r[-1], csg.ROOF)

    # --- openings ------------------------------------------------------------------------------
    t_f, u_f, n_f = _face_frames(B, T, y0, y1)
    floor_sec = np.full(floors, -1, dtype=np.int64)
    for si, s in enumerate(secs):
        if s[4] >= 0:
            floor_sec[s[4]] = si
    stamps: dict = {}
    groups: dict = {}  # stamp key -> lists of face, section, yc, fsig, edge
    win_floors = np.nonzero(floor_sec >= 0)[0] if (punched or no_rib0) else np.zeros(0, dtype=np.int64)
    uy_min = float(u_f[:, 1].min())
    for c in cols:
        m = c["face"]
        if c.get("bar"):
            for f in np.nonzero(floor_sec >= 0)[0]:
                if f == 0 and c["skip0"]:
                    continue
                si = int(floor_sec[f])
                ya, yb = secs[si][0], secs[si][1]
                h = (yb - ya - 4 * det.margin - det.fp) / max(uy_min, 0.3)
                if h <= 0:
                    continue
                key = ("bar", round(c["w"], 12), round(h, 12))
                if key not in stamps:
                    stamps[key] = _stamp("bar", c["w"], h, det, 0.0, csg.FRAME)
                g = groups.setdefault(key, ([], [], [], [], []))
                for lst, v in zip(g, (m, si, 0.5 * (ya + yb), c["fsig"], c["edge"])):
                    lst.append(np.array([v]))
            continue
        fl = win_floors
        if c["dw"] > 0 and floor_sec[0] >= 0:
            si = int(floor_sec[0])
            ya, yb = secs[si][0], secs[si][1]
            dh_max = (yb - ya) / max(u_f[m, 1], 1e-6) - 2 * det.fw - 4 * det.margin - (depth + det.fp) * abs(n_f[m, 1])
            dh = min(style.r(2.3), 0.8 * fh, dh_max)
            if dh >= style.r(1.2) * kscale:
                key = ("door", round(c["dw"], 12), round(dh, 12))
                if key not in stamps:
                    stamps[key] = _stamp("door", c["dw"], dh, det, depth, csg.FRAME)
                st = stamps[key]
                yc = ya + 2 * det.margin + (dh / 2 + det.fw) * u_f[m, 1] + max(0.0, -n_f[m, 1]) * st.zhi + max(0.0, n_f[m, 1]) * depth
                g = groups.setdefault(key, ([], [], [], [], []))
                for lst, v in zip(g, (m, si, yc, c["fsig"], c["edge"])):
                    lst.append(np.array([v]))
                fl = fl[fl != 0]
        if len(fl) and c["w"] >= w_min:
            key = (kind, round(c["w"], 12))
            if key not in stamps:
                stamps[key] = _stamp(kind, c["w"], win_h, det, depth, csg.GLASS)
            g = groups.setdefault(key, ([], [], [], [], []))
            for lst, v in zip(g, (np.full(len(fl), m), floor_sec[fl], y0 + fl * fh + win_lo + win_h / 2,
                                  np.full(len(fl), c["fsig"]), np.full(len(fl), c["edge"]))):
                lst.append(v)
    inst_face, inst_sec, inst_v0, inst_key = [], [], [], []
    counted: dict = {}
    for key, g in groups.items():
        st = stamps[key]
        m, si, yc, fs, ed = (np.concatenate(x) for x in g)
        uy, ny = u_f[m, 1], n_f[m, 1]
        ylo = yc + np.minimum(st.ylo * uy + st.zlo * ny, st.ylo * uy + st.zhi * ny)
        yhi = yc + np.maximum(st.yhi * uy + st.zlo * ny, st.yhi * uy + st.zhi * ny)
        ok = (ylo >= ya_s[si] + det.margin) & (yhi <= yb_s[si] - det.margin)
        if not ok.all():
            m, si, yc, fs, ed = m[ok], si[ok], yc[ok], fs[ok], ed[ok]
        if not len(m):
            continue
        lam = ((yc - y0) / H)[:, None]
        m1 = (m + 1) % k
        pa = B[m] + lam * (T[m] - B[m])
        pb = B[m1] + lam * (T[m1] - B[m1])
        cxz = pa + fs[:, None] * (pb - pa)
        C = np.column_stack([cxz[:, 0], yc, cxz[:, 1]])
        X = st.X
        Xw = (C[:, None, :] + X[None, :, 0:1] * t_f[m][:, None, :] + X[None, :, 1:2] * u_f[m][:, None, :]
              + X[None, :, 2:3] * n_f[m][:, None, :])
        # the last word: the opening's border lies inside its wall strip, clear of its sides
        # (the layout's margins are estimates on slanted, flattened or odd facades)
        Q = np.stack([pts[lo_idx[si], m], pts[lo_idx[si], m1], pts[hi_idx[si], m1], pts[hi_idx[si], m]], 1)
        E = np.roll(Q, -1, axis=1) - Q
        rel = Xw[:, None, st.hole, :] - Q[:, :, None, :]
        side_d = (np.cross(E[:, :, None, :], rel) * n_f[m][:, None, None, :]).sum(-1)
        inside = (side_d > det.margin * np.linalg.norm(E, axis=2)[:, :, None]).all(axis=(1, 2))
        if not inside.all():
            m, si, ed, Xw = m[inside], si[inside], ed[inside], Xw[inside]
            if not len(m):
                continue
        v0 = buf.verts(Xw.reshape(-1, 3))
        starts = v0 + np.arange(len(m)) * len(X)
        buf.faces((st.F[None] + starts[:, None, None]).reshape(-1, 3), np.tile(st.M, len(m)))
        inst_face.append(m)
        inst_sec.append(si)
        inst_v0.append(starts)
        inst_key += [key] * len(m)
        if key[0] == "bar":
            continue
        what = "door" if key[0] == "door" else "window"
        for e, n in zip(*np.unique(ed, return_counts=True)):
            counted[(int(e), what)] = counted.get((int(e), what), 0) + int(n)
        if what == "door":
            info["door"] = True
        else:
            info["windows"] += int(len(m))

    # --- walls: plain quads, or a strip triangulated around its openings ---------------------
    mat_s = np.array([s[3] for s in secs], dtype=np.uint8)
    keep = np.ones((ns, k), dtype=bool)
    if inst_face:
        inst_face = np.concatenate(inst_face)
        inst_sec = np.concatenate(inst_sec)
        inst_v0 = np.concatenate(inst_v0)
        keep[inst_sec, inst_face] = False
    si_k, m_k = np.nonzero(keep)
    a, b = lo_r[si_k], hi_r[si_k]
    buf.faces(_quads(a + m_k, a + jj[m_k], b + jj[m_k], b + m_k), np.tile(mat_s[si_k], 2))
    if len(inst_key):
        _holed_walls(buf, stamps, inst_key, inst_face, inst_sec, inst_v0, lo_r, hi_r, k, t_f, u_f, mat_s)
    info["grammar_openings"] = _openings_list(counted, kind, nv, floors if ribbon else 0, no_rib0)
    if ribbon:  # one continuous strip per floor (on the ground floor a door replaces it)
        info["windows"] += floors - (1 if no_rib0 else 0)
    return buf.mesh(), info


def _holed_walls(buf, stamps, inst_key, inst_face, inst_sec, inst_v0, lo_r, hi_r, k, t_f, u_f, mat_s):
    """The wall strips (one facade, one section) that hold openings, each triangulated against
    its openings' borders. Strips with the same openings (every floor of a facade, facades
    alike) share one triangulation when it still fits them: every triangle counter-clockwise
    and all of them exactly the strip's area, i.e. a valid triangulation of that strip. All the
    strips of one kind are placed, checked and written at once."""
    V = np.vstack(buf.V)
    kid = {key: i for i, key in enumerate(dict.fromkeys(inst_key))}
    keys = list(kid)
    inst_k = np.array([kid[key] for key in inst_key], dtype=np.int64)
    order = np.lexsort((inst_v0, inst_face, inst_sec))
    gkey = inst_sec[order] * k + inst_face[order]
    starts = np.concatenate([[0], np.nonzero(np.diff(gkey))[0] + 1])
    sizes = np.diff(np.concatenate([starts, [len(order)]]))
    # a strip's signature: the stamps of its openings in order along it
    sig_of: dict = {}
    for g, (a, n) in enumerate(zip(starts, sizes)):
        sig_of.setdefault(tuple(inst_k[order[a:a + n]].tolist()), []).append(g)
    for sig, gs in sig_of.items():
        gs = np.array(gs)
        first = order[starts[gs]]  # (G,) first instance of each strip
        si, m = inst_sec[first], inst_face[first]
        m1 = (m + 1) % k
        lo, hi = lo_r[si], hi_r[si]
        cols = [np.stack([lo + m, lo + m1, hi + m1, hi + m], 1)]
        for q, key_i in enumerate(sig):
            inst = order[starts[gs] + q]
            cols.append(inst_v0[inst][:, None] + stamps[keys[key_i]].hole[::-1][None, :])
        ids = np.concatenate(cols, axis=1)  # (G, n)
        rel = V[ids] - V[ids[:, :1]]
        loc = np.stack([np.einsum("gnc,gc->gn", rel, t_f[m]), np.einsum("gnc,gc->gn", rel, u_f[m])], axis=2)
        x, y = loc[:, :4, 0], loc[:, :4, 1]
        quad = 0.5 * ((x * y[:, [1, 2, 3, 0]]).sum(1) - (x[:, [1, 2, 3, 0]] * y).sum(1))
        want = quad - sum(stamps[keys[key_i]].hole_area for key_i in sig)
        lens = [c.shape[1] for c in cols]
        tri = np.asarray(csg.m3.triangulate(np.split(loc[0], np.cumsum(lens)[:-1])), dtype=np.int64).reshape(-1, 3)
        p0, p1, p2 = loc[:, tri[:, 0]], loc[:, tri[:, 1]], loc[:, tri[:, 2]]
        ar = (p1[..., 0] - p0[..., 0]) * (p2[..., 1] - p0[..., 1]) - (p1[..., 1] - p0[..., 1]) * (p2[..., 0] - p0[..., 0])
        fits = (ar > 0).all(axis=1) & (np.abs(0.5 * ar.sum(axis=1) - want) <= 1e-9 * np.abs(quad))
        fits[0] = True  # its own triangulation
        g_ok = np.nonzero(fits)[0]
        buf.faces(ids[g_ok][:, tri].reshape(-1, 3), np.repeat(mat_s[si[g_ok]], len(tri)))
        for g in np.nonzero(~fits)[0]:
            t = np.asarray(csg.m3.triangulate(np.split(loc[g], np.cumsum(lens)[:-1])), dtype=np.int64).reshape(-1, 3)
            buf.faces(ids[g][t], mat_s[si[g]])


def _openings_list(counted: dict, kind: str, nv: int, ribbon_floors: int, no_rib0: bool) -> list[dict]:
    """params['grammar_openings']: counts per footprint edge, kind and shape (docs/generation.md)."""
    shape = "custom" if kind == "arched" else "rect"
    rows = {}
    for (edge, what), n in counted.items():
        sh = "rect" if what == "door" else shape
        rows[(edge, what, sh)] = rows.get((edge, what, sh), 0) + n
    rib = ribbon_floors - (1 if no_rib0 else 0)
    if rib > 0:
        for e in range(nv):
            rows[(e, "window", "rect")] = rows.get((e, "window", "rect"), 0) + rib
    return [{"face": int(e), "kind": w, "shape": s, "count": int(n)} for (e, w, s), n in sorted(rows.items())]
