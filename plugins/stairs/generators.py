"""Generator for the built-in stairs (BuildingSketch §4.3; docs/generation.md).

The wave stroke only names the type and says where: the stairs attach outside the facade it was
drawn beside (the nearest footprint edge in plan; of stacked masses sharing that facade line, the
one the stroke's height range overlaps most), centred on the point of that facade nearest to the
stroke. They climb from the floor that facade starts on (the highest mass top or the ground
under the stairs' own footprint, at or below the mass's base) to the mass's top, one turn per
floor (the mass's `floors`, plus its floor height's worth for each storey below it they pass).
No mass nearby -> Rejected.
"""
from __future__ import annotations

import numpy as np
import shapely

from buildingsketch.engine.geometry import csg, facade, strokes as sk
from buildingsketch.engine.geometry import polygon as pg
from buildingsketch.plugins.stairs import geometry as st
from buildingsketch.engine.geometry.blocks import top_outline
from buildingsketch.engine.geometry.rejections import rejecting
from buildingsketch.engine.plugin_api import GenerateContext, Generated, Rejected

MAX_FLOORS = 60


def _pts(a):
    return [[float(p[0]), float(p[1])] for p in np.asarray(a, dtype=np.float64)]


def _y_overlap(lo, hi, b) -> float:
    """How much of [lo, hi] (the stroke's height range) lies within the block's height range."""
    span = max(hi - lo, 1e-9)
    return max(0.0, min(hi, float(b.top_y)) - max(lo, float(b.base_y))) / span


def _nearest_mass(ctx, c, size, y_lo, y_hi):
    """The facade the stroke was drawn beside: the masses whose footprint edge is within reach
    in plan; of those about as near as the nearest (stacked masses share a facade line), the one
    the stroke's height range overlaps most, then the nearest."""
    found = []
    for b in ctx.blocks or ():
        if b.category != "mass":
            continue
        fp = pg.ensure_ccw(np.asarray(b.footprint, dtype=np.float64).reshape(-1, 2))
        if len(fp) < 3 or not np.isfinite(fp).all():
            continue
        q, ei, dist = pg.nearest_on_boundary(fp, c)
        reach = max(0.05, 1.0 * size, 0.5 * np.sqrt(abs(pg.area_from_above(fp))))
        if dist <= reach:
            found.append((dist, b, fp, q, ei))
    if not found:
        return None
    near = min(f[0] for f in found)
    tol = max(0.005, 0.25 * size)
    close = [f for f in found if f[0] <= near + tol]
    return min(close, key=lambda f: (-round(_y_overlap(y_lo, y_hi, f[1]), 2), f[0], int(f[1].id)))


def _start_level(ctx, blk, corners):
    """The floor the stairs start on: the highest mass top at or below the attached mass's base
    that carries most of the stairs' footprint, else the ground. Beside an upper mass set back on
    a lower one that is the lower one's roof (the upper mass's base); beside an upper mass flush
    with the one below, the stairs run down past it to whatever is beneath."""
    area = abs(pg.area_from_above(corners))
    tol = max(1e-3, 0.02 * float(blk.top_y - blk.base_y))
    best = (0.0, None)
    for b in ctx.blocks or ():
        if b.category != "mass" or int(b.id) == int(blk.id) or float(b.top_y) > float(blk.base_y) + tol:
            continue
        fp = np.asarray(b.footprint, dtype=np.float64).reshape(-1, 2)
        if len(fp) < 3 or not np.isfinite(fp).all() or float(b.top_y) <= best[0]:
            continue
        if pg.overlap_area(corners, pg.ensure_ccw(fp)) > 0.5 * area:
            best = (float(b.top_y), int(b.id))
    return best


def stairs(ctx: GenerateContext) -> Generated:
    return rejecting(_generate, ctx)


def _generate(ctx: GenerateContext) -> Generated:
    strokes = sk.as_strokes(ctx.strokes)
    if not strokes:
        raise Rejected("no strokes to build stairs from")
    pts = np.vstack(strokes)
    c = pts[:, [0, 2]].mean(0)
    h, v = sk.extents(pts)
    found = _nearest_mass(ctx, c, max(h, v), float(pts[:, 1].min()), float(pts[:, 1].max()))
    if found is None:
        raise Rejected("stairs need a building mass nearby (none found beside the stroke)")
    _, blk, fp, q, ei = found
    H = float(blk.top_y - blk.base_y)
    style = facade.Style.from_appearance(ctx.appearance, ctx.model_scale)
    floors = blk.params.get("floors") if isinstance(blk.params, dict) else None
    try:
        floors = int(floors)
    except (TypeError, ValueError):
        floors = max(1, int(round(H / style.floor_height)))
    floors = int(np.clip(floors, 1, MAX_FLOORS))
    if H <= 0:
        raise Rejected("the mass beside the stairs has no height")
    a, b = fp[ei], fp[(ei + 1) % len(fp)]
    t2 = (b - a) / np.linalg.norm(b - a)
    n2 = pg.outward_normals(fp)[ei]
    # keep clear of the whole mass (curved or outward-tilted facades): push the stairs out past
    # every outline point (base and top) that lies within their span along the facade
    half_len = 0.5 * (2 * max(2, round(H / floors / 2 / style.r(0.17))) * style.r(0.28) / 2 + 2 * style.r(1.2))
    outl = [fp]
    tp = blk.params.get("top_outline") if isinstance(blk.params, dict) else None
    if tp is not None:
        try:
            outl.append(top_outline(blk))
        except Exception:
            pass
    def clear_of(outlines):
        """How far out the stairs must stand to clear these outlines within their span along
        the facade (the outlines clipped to that strip, so an edge crossing it counts too)."""
        far = 1e3 * (half_len + float(np.ptp(fp, axis=0).max()))
        strip = shapely.Polygon([q + a_ * 1.5 * half_len * t2 + b_ * far * n2 for a_, b_ in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
        off = 0.0
        for o in outlines:
            try:
                cut = shapely.Polygon(np.asarray(o, dtype=np.float64)).buffer(0).intersection(strip)
            except shapely.errors.GEOSException:
                continue
            if cut.is_empty:
                continue
            pts = shapely.get_coordinates(cut)
            if len(pts):
                off = max(off, float(((pts - q) @ n2).max()))
        return off

    off = clear_of(outl)
    # where the stairs will stand (their flights and landings, 2.35 real m deep), to find the
    # floor they start on; a stacked mass's stairs climb from there at its own floor height
    depth = style.r(2.35)

    def plan(off):
        o = q + off * n2
        return pg.ensure_ccw(np.array([o + s_ * half_len * t2 + d_ * n2 for s_, d_ in ((-1, 0), (1, 0), (1, depth), (-1, depth))]))

    y0, starts_on = _start_level(ctx, blk, plan(off))
    if y0 < float(blk.base_y) - 1e-9:
        floors = int(np.clip(round((float(blk.top_y) - y0) / (H / floors)), floors + 1, MAX_FLOORS))
        # running down past the storeys below: keep clear of those masses' facades too
        below = [np.asarray(b.footprint, dtype=np.float64).reshape(-1, 2) for b in ctx.blocks or ()
                 if b.category == "mass" and int(b.id) != int(blk.id)
                 and float(b.top_y) > y0 + 1e-6 and float(b.base_y) < float(blk.base_y) - 1e-6]
        below = [o for o in below if len(o) >= 3 and np.isfinite(o).all()]
        if below:
            off = max(off, clear_of(below))
    origin = q + off * n2
    rise = float(blk.top_y) - y0
    mesh, info, corners = st.switchback(origin, t2, n2, y0, floors, rise / floors, style.r)
    problem = csg.mesh_problem(mesh)
    if problem is not None:
        raise Rejected(f"stairs mesh is invalid: {problem}")
    corners = pg.ensure_ccw(corners)
    top_y = float(mesh.vertices[:, 1].max())
    params = {"kind": "stairs", "attached_to": int(blk.id), "starts_on": starts_on, "facade_edge": int(ei),
              "floors": floors, "floor_height": float(rise / floors), "offset": float(off), **info,
              "base_outline": _pts(corners), "base_y": float(y0), "top_y": top_y}
    return Generated(params=params, mesh=mesh, footprint=np.asarray(corners, dtype=np.float64),
                     base_y=float(y0), top_y=top_y, parent=int(blk.id))
