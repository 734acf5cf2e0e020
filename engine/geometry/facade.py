"""A small CGA-like facade split grammar for building masses, evaluated with manifold3d CSG.

    Mass      -> Body  (prism between the base and top outlines, vertical or tilted facades)
    Body      -> Floor*          split along y by the floor height (count = round(H / fh))
    Facade    -> Tile*           each facade run (edges between corners > 25 deg) split by the
                                 window spacing (count = floor(L / ws), at least 1 if it fits)
    Tile      -> Window | Door   window: a recess cut by CSG (batch subtract), glass at its back,
                                 frame-coloured reveals, a sill below (unioned);
                                 door: the ground-floor tile facing +z (towards the default viewer),
                                 only for blocks standing on the ground
    window 'rect'   rectangular recesses     'arched'  rectangle + half disc (convex hull)
           'ribbon' one continuous strip per floor around the whole mass (band minus inset core)
           'none'   no openings at all (no door either)
    wall 'glass'    curtain wall: every facade face is glass, frame-coloured grooves at the floor
                    lines, no punched windows (the window style is ignored)
    wall brick/concrete/stucco/wood change recess depth and sills (table `WALLS`).

All sizes are real metres divided by the model scale (workspace metres). The result is one
watertight manifold Mesh; if the openings cannot be cut validly the plain body is returned and
`info['openings_fallback']` says why.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from buildingsketch.engine.geometry import csg
from buildingsketch.engine.geometry import polygon as pg
from buildingsketch.engine.mesh import Mesh

M = csg.M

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


def tile_frames(base, top, y0, y1, runs, floors, fh, y_frac, spacing, min_w, skip=None):
    """Vectorised tile layout. Each run gets n = floor(L / spacing) tiles (L at mid-height), at
    the same relative positions on every floor (window columns stay aligned on tilted facades),
    at heights y0 + (f + y_frac) * fh. Returns a dict of arrays: origin, t, u, n (N, 3),
    width (N,), floor (N,), run (N,)."""
    H = y1 - y0
    out = {k: [] for k in ("origin", "t", "u", "n", "width", "floor", "run")}
    nv = len(base)
    ys = y0 + (np.arange(floors) + y_frac) * fh
    lam = ((ys - y0) / H)[:, None, None]  # (F, 1, 1)
    for ri, edges in enumerate(runs):
        if skip and ri in skip:
            continue
        vid = _run_vertices(edges, nv)
        b, tp = base[vid], top[vid]
        mid = 0.5 * (b + tp)
        seg = np.linalg.norm(np.diff(mid, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        L = float(s[-1])
        # the shortest level decides how many tiles fit
        lens = [np.linalg.norm(np.diff(q, axis=0), axis=1).sum() for q in (b, tp)]
        n = _tiles(min([L] + lens), spacing, min_w)
        if n == 0:
            continue
        sig = (np.arange(n) + 0.5) / n
        hw = 0.25 * min(1.0 / n, spacing / max(L, 1e-300))

        if len(edges) == 1:  # one straight facade: plain interpolation, no search
            def edge_at(q):
                q = np.clip(q, 0.0, 1.0)[:, None]
                return b[0] + q * (b[1] - b[0]), tp[0] + q * (tp[1] - tp[0])
        else:
            edge_at = None

        def edge_at_search(q):
            q = np.clip(q, 0.0, 1.0) * L
            e = np.clip(np.searchsorted(s, q, side="right") - 1, 0, len(mid) - 2)
            a = (q - s[e]) / np.maximum(s[e + 1] - s[e], 1e-300)
            bb = b[e] + a[:, None] * (b[e + 1] - b[e])
            tt = tp[e] + a[:, None] * (tp[e + 1] - tp[e])
            return bb, tt

        if edge_at is None:
            edge_at = edge_at_search
        bb, tt = edge_at(sig)
        b0, t0 = edge_at(sig - hw)
        b1, t1 = edge_at(sig + hw)
        p = bb[None] + lam * (tt - bb)[None]  # (F, n, 2)
        d = (b1 - b0)[None] + lam * ((t1 - t0) - (b1 - b0))[None]
        d = d / np.maximum(np.linalg.norm(d, axis=2, keepdims=True), 1e-300)
        t3 = np.stack([d[..., 0], np.zeros(d.shape[:2]), d[..., 1]], axis=2)
        up = np.stack([np.broadcast_to(tt[:, 0] - bb[:, 0], d.shape[:2]), np.full(d.shape[:2], H),
                       np.broadcast_to(tt[:, 1] - bb[:, 1], d.shape[:2])], axis=2)
        up = up - (up * t3).sum(2, keepdims=True) * t3
        up /= np.linalg.norm(up, axis=2, keepdims=True)
        nn = np.cross(t3, up)
        nn /= np.linalg.norm(nn, axis=2, keepdims=True)
        Ls = np.linalg.norm(np.diff(b[None] + lam * (tp - b)[None], axis=1), axis=2).sum(1)  # (F,)
        out["origin"].append(np.stack([p[..., 0], np.broadcast_to(ys[:, None], p.shape[:2]), p[..., 1]], 2).reshape(-1, 3))
        out["t"].append(t3.reshape(-1, 3))
        out["u"].append(up.reshape(-1, 3))
        out["n"].append(nn.reshape(-1, 3))
        out["width"].append(np.repeat(Ls / n, n))
        out["floor"].append(np.repeat(np.arange(floors), n))
        out["run"].append(np.full(floors * n, ri))
    for k, v in out.items():
        if v:
            out[k] = np.concatenate(v)
        else:
            out[k] = np.zeros((0, 3)) if k in ("origin", "t", "u", "n") else np.zeros(0)
    return out


def tile_counts(base, top, runs, spacing, min_w) -> tuple[np.ndarray, np.ndarray]:
    """Per run: how many tiles tile_frames gives it (per floor) and their width, without laying
    them out (cheap: decides the budget before the per-run work)."""
    nv = len(base)
    counts, widths = [], []
    for edges in runs:
        vid = _run_vertices(edges, nv)
        b, tp = base[vid], top[vid]
        lens = [float(np.linalg.norm(np.diff(q, axis=0), axis=1).sum()) for q in (b, tp, 0.5 * (b + tp))]
        n = _tiles(min(lens), spacing, min_w)
        counts.append(n)
        widths.append(lens[2] / n if n else 0.0)
    return np.array(counts, dtype=np.int64), np.array(widths)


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


def _window_cutter(style: Style, kind: str, w: float, h: float, depth: float, out: float) -> np.ndarray | None:
    """Local points of a convex cutter (hull) for arched windows; None for a box."""
    if kind != "arched":
        return None
    r = w / 2
    yc = max(h / 2 - r, -h / 2 + 0.25 * h)
    ang = np.linspace(0.0, np.pi, 13)
    prof = [(-r, -h / 2), (r, -h / 2)] + [(r * np.cos(a), yc + r * np.sin(a)) for a in ang]
    prof = np.array(prof)
    pts = [np.column_stack([prof, np.full(len(prof), z)]) for z in (-depth, out)]
    return np.vstack(pts)


def _band_cutters(parts: csg.Parts, base, top, y0, y1, bands, depth, inner_mat, band_mat):
    """Cutter removing a skin of thickness `depth` inside horizontal bands [(ya, yb), ...]."""
    ib = pg.offset_edges(base, -depth)
    it = pg.offset_edges(top, -depth)
    if ib is None or it is None:
        return None
    H = y1 - y0
    # extend the core beyond the mass vertically (along its own facade slopes)
    lam_lo, lam_hi = -0.1, 1.1
    b_ext = ib + lam_lo * (it - ib)
    t_ext = ib + lam_hi * (it - ib)
    V, F = csg.prism_between(b_ext, t_ext, y0 + lam_lo * H, y0 + lam_hi * H)
    try:
        core = parts.add(csg.solid(V, F), "const", inner_mat)
    except csg.CSGError:
        return None
    allp = np.vstack([base, top])
    lo = allp.min(axis=0) - 0.1 * H - depth - 1e-3
    hi = allp.max(axis=0) + 0.1 * H + depth + 1e-3
    slabs = [parts.add(csg.box((lo[0], ya, lo[1]), (hi[0], yb, hi[1])), "const", band_mat) for ya, yb in bands]
    if not slabs:
        return None
    return csg.compose(slabs) - core


def build_mass(top, base, y0: float, y1: float, style: Style, door: bool = True, runs=None) -> tuple[Mesh, dict]:
    """Mesh of a mass between `base` (at y0) and `top` (at y1), both CCW with the same vertex
    count, detailed by the facade grammar. `runs` (edge index lists) overrides the facade
    grouping. Returns (mesh, info) where info is plain data."""
    top = pg.as2d(top)
    base = pg.as2d(base)
    H = float(y1 - y0)
    parts = csg.Parts()
    curtain = style.wall == "glass"
    V, F = csg.prism_between(base, top, y0, y1)
    side = csg.GLASS if curtain else csg.WALL
    body = None  # built below: the plain prism, or the prism with sill courses
    floors = max(1, int(round(H / style.floor_height)))
    fh = H / floors
    info = {"floors": floors, "floor_height": float(fh), "windows": 0, "door": False,
            "window": style.window, "wall": style.wall}
    if style.window == "none" and not curtain:
        return parts.mesh(parts.add(csg.solid(V, F), "body", side)), info
    wall = WALLS[style.wall]
    depth = min(style.r(wall["depth"]), 0.08 * fh * floors, 0.2 * np.sqrt(abs(pg.area_from_above(top))))
    out = max(style.r(0.5), 2 * depth)
    runs_idx = runs if runs is not None else facade_runs(top)
    spacing = style.window_spacing
    cutters: list = []
    adds: list = []
    win_h = (0.6 if style.window == "arched" else 0.5) * fh
    y_frac = 0.35 + 0.5 * win_h / fh  # window centre height within its floor
    min_w = style.r(0.6)
    counts, widths = tile_counts(base, top, runs_idx, spacing, min_w)
    skip = None
    if counts.sum() * floors > MAX_OPENINGS:
        spacing *= counts.sum() * floors / MAX_OPENINGS
        info["window_spacing_stretched"] = float(spacing * style.scale)
        counts, widths = tile_counts(base, top, runs_idx, spacing, min_w)
        if counts.sum() * floors > MAX_OPENINGS:
            # many short facades (a crenellated outline) each keep a window per floor whatever
            # the spacing: the budget is the block's, so the facades with the widest tiles keep
            # theirs and the rest stay plain
            skip = _over_budget(counts * floors, widths, MAX_OPENINGS)
            info["windowless_facades"] = len(skip)
    tiles = tile_frames(base, top, y0, y1, runs_idx, floors, fh, y_frac, spacing, min_w, skip)
    door_tile = None
    if door:
        ground = np.nonzero((tiles["floor"] == 0) & (tiles["width"] >= style.r(1.5)))[0]
        if len(ground):
            k = int(ground[np.argmax(tiles["n"][ground, 2])])  # the tile facing +z most
            door_tile = k
            dw = min(style.r(1.2), 0.7 * float(tiles["width"][k]))
            dh = min(style.r(2.4), 0.8 * fh)
            u = tiles["u"][k]
            o = tiles["origin"][k] - u * ((tiles["origin"][k][1] - y0) / u[1])  # down the facade to y0
            mat = csg.frame_matrix(o, tiles["t"][k], u, tiles["n"][k])
            cutters.append(parts.add(csg.box((-dw / 2, -style.r(0.3), -depth), (dw / 2, dh, out), mat), "const", csg.FRAME))
            info["door"] = True

    sill_out = style.r(wall["sill"])
    sill_levels = []
    if curtain:
        g = style.r(0.06)
        bands = [(y0 + i * fh - g, y0 + i * fh + g) for i in range(1, floors)]
        if bands:
            c = _band_cutters(parts, base, top, y0, y1, bands, style.r(0.1), csg.FRAME, csg.FRAME)
            if c is not None:
                cutters.append(c)
    elif style.window == "ribbon":
        bands = [(y0 + (f + 0.3) * fh, y0 + (f + 0.8) * fh) for f in range(floors)]
        c = _band_cutters(parts, base, top, y0, y1, bands, depth, csg.GLASS, csg.FRAME)
        if c is not None:
            cutters.append(c)
            info["windows"] = floors
            sill_levels = [y0 + (f + 0.3) * fh for f in range(floors)]
        else:
            info["ribbon_fallback"] = "outline too small to inset; no ribbon windows"
    else:
        w_all = np.minimum(0.45 * spacing, 0.6 * tiles["width"])
        mats = np.stack([tiles["t"], tiles["u"], tiles["n"], tiles["origin"]], axis=2)  # (N, 3, 4)
        cache: dict = {}
        cuts, kept = [], []
        for ti in range(len(w_all)):
            if ti == door_tile:
                continue
            w = float(w_all[ti])
            key = round(w, 9)
            loc = cache.get(key)
            if loc is None:
                if style.window == "arched":
                    loc = csg.hull(_window_cutter(style, "arched", w, win_h, depth, out))
                else:
                    loc = csg.box((-w / 2, -win_h / 2, -depth), (w / 2, win_h / 2, out))
                cache[key] = loc
            cuts.append(loc.transform(mats[ti]))
            kept.append(ti)
            info["windows"] += 1
        if cuts:
            # windows never overlap each other: compose them (no boolean) under one id; each
            # output triangle finds its window (nearest centre) to tell glass from reveal
            cutters.append(parts.add(csg.compose(cuts), "cutgroup",
                                     (tiles["origin"][kept], tiles["n"][kept], tiles["t"][kept])))
        sill_levels = sorted({float(y0 + (f + 0.35) * fh) for f in np.unique(tiles["floor"]).astype(int)})
    if sill_out > 0 and sill_levels:
        sh = style.r(0.08)
        gap = min(style.r(0.02), 0.05 * win_h)
        rings = []
        vertical = bool(np.allclose(base, top, atol=1e-12))
        bands = [(ys - gap - sh, ys - gap) for ys in sill_levels]
        q = pg.offset_edges(top, sill_out) if vertical else None
        if q is not None and all(y0 < a < b < y1 for a, b in bands):
            # vertical facades: the sill courses are part of the body mesh itself (no union)
            BV, BF = banded_prism(top, q, y0, y1, bands)
            body = parts.add(csg.solid(BV, BF), "body", (side, bands))
            sill_levels = []
        outl = _ring_outlines(base, top, sill_out, min(style.r(0.05), 0.5 * depth), sh, H) if sill_levels else None
        proto = None
        for ys in sill_levels if outl is not None else ():
            if vertical:  # same outline on every floor: extrude once, translate copies
                if proto is None:
                    proto = _sill_ring(outl, y0, y1, 0.0, sh)
                ring = proto.translate((0.0, ys - gap - sh, 0.0)) if proto is not None else None
            else:
                ring = _sill_ring(outl, y0, y1, ys - gap - sh, ys - gap)
            if ring is not None:
                rings.append(ring)
        if rings:  # disjoint rings: compose them, one union (much cheaper than a batch union)
            adds.append(parts.add(csg.compose(rings), "const", csg.FRAME))
    if body is None:
        body = parts.add(csg.solid(V, F), "body", side)
    if not cutters and not adds:
        return parts.mesh(body), info
    try:
        res = body
        if adds:
            res = M.batch_boolean([res] + adds, csg.m3.OpType.Add)
        if cutters:
            res = M.batch_boolean([res] + cutters, csg.m3.OpType.Subtract)
        mesh = parts.mesh(res)
        problem = csg.mesh_problem(mesh, watertight=False)
        if problem is not None:
            raise csg.CSGError(problem)
    except csg.CSGError as e:
        plain = csg.Parts()
        mesh = plain.mesh(plain.add(csg.solid(V, F), "body", side))
        info.update(windows=0, door=False, openings_fallback=str(e))
    return mesh, info


def banded_prism(outline, outer, y0: float, y1: float, bands):
    """A vertical prism over `outline` whose cross-section is `outer` (same vertex count, CCW)
    inside each band (ya, yb): a body with continuous sill courses, built as one mesh."""
    O = pg.as2d(outline)
    Q = pg.as2d(outer)
    k = len(O)

    def ring(P, y):
        return np.column_stack([P[:, 0], np.full(k, y), P[:, 1]])

    verts, faces = [], []
    count = 0

    def block(P, y):
        nonlocal count
        verts.append(ring(P, y))
        count += k
        return count - k

    i = np.arange(k)
    j = (i + 1) % k

    def wall(lo, hi):
        faces.append(np.stack([lo + i, lo + j, hi + j], 1))
        faces.append(np.stack([lo + i, hi + j, hi + i], 1))

    def cap(P, start, up):
        t = np.asarray(csg.m3.triangulate([np.column_stack([P[:, 0], -P[:, 1]])]), dtype=np.int64).reshape(-1, 3)
        faces.append(t + start if up else (t + start)[:, ::-1])

    # annulus between outer (start qs) and inner (start os) at one level
    ann = np.asarray(csg.m3.triangulate([np.column_stack([Q[:, 0], -Q[:, 1]]),
                                         np.column_stack([O[::-1, 0], -O[::-1, 1]])]), dtype=np.int64).reshape(-1, 3)

    def annulus(qs, os_, up):
        idx = np.concatenate([qs + np.arange(k), os_ + (k - 1 - np.arange(k))])
        t = idx[ann]
        faces.append(t if up else t[:, ::-1])

    b0 = block(O, y0)
    cap(O, b0, False)
    prev = b0
    for a, b in bands:
        oa, qa, qb, ob = block(O, a), block(Q, a), block(Q, b), block(O, b)
        wall(prev, oa)
        annulus(qa, oa, False)
        wall(qa, qb)
        annulus(qb, ob, True)
        prev = ob
    t1 = block(O, y1)
    wall(prev, t1)
    cap(O, t1, True)
    return np.vstack(verts), np.vstack(faces)


def _ring_outlines(base, top, out, embed, height, H):
    """Outer/inner ring outlines at the base and top levels (offsets are linear in the level
    because every facade keeps its edge directions). None when an offset folds."""
    tilt = float(np.abs(top - base).max()) / H * height
    ob, ot = pg.offset_edges(base, out), pg.offset_edges(top, out)
    ib, it = pg.offset_edges(base, -(embed + tilt)), pg.offset_edges(top, -(embed + tilt))
    if ob is None or ot is None or ib is None or it is None:
        return None
    return ob, ot, ib, it


def _sill_ring(rings, y0, y1, ya, yb):
    """A continuous sill course [ya, yb] from precomputed ring outlines."""
    ob, ot, ib, it = rings
    lam = ((ya + yb) / 2 - y0) / (y1 - y0)
    o = ob + lam * (ot - ob)
    i = ib + lam * (it - ib)
    cs = csg.m3.CrossSection([np.column_stack([o[:, 0], -o[:, 1]]), np.column_stack([i[:, 0], -i[:, 1]])[::-1]])
    if cs.is_empty():
        return None
    return cs.extrude(yb - ya).rotate((-90.0, 0.0, 0.0)).translate((0.0, ya, 0.0))
