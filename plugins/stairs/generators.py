"""Generator for the built-in stairs (BuildingSketch §4.3; docs/generation.md).

The wave stroke only names the type and says where: the stairs attach outside the facade of the
nearest building mass closest to the stroke, centred on the point of that facade nearest to the
stroke, and make one turn per floor of that facade (the mass's `floors`). No mass nearby ->
Rejected.
"""
from __future__ import annotations

import numpy as np

from buildingsketch.engine.geometry import csg, facade, strokes as sk
from buildingsketch.engine.geometry import polygon as pg
from buildingsketch.plugins.stairs import geometry as st
from buildingsketch.engine.geometry.blocks import top_outline
from buildingsketch.engine.geometry.rejections import rejecting
from buildingsketch.engine.plugin_api import GenerateContext, Generated, Rejected

MAX_FLOORS = 60


def _pts(a):
    return [[float(p[0]), float(p[1])] for p in np.asarray(a, dtype=np.float64)]


def _nearest_mass(ctx, c, size):
    best = None
    for b in ctx.blocks or ():
        if b.category != "mass":
            continue
        fp = pg.ensure_ccw(np.asarray(b.footprint, dtype=np.float64).reshape(-1, 2))
        if len(fp) < 3 or not np.isfinite(fp).all():
            continue
        q, ei, dist = pg.nearest_on_boundary(fp, c)
        reach = max(0.05, 1.0 * size, 0.5 * np.sqrt(abs(pg.area_from_above(fp))))
        if dist <= reach and (best is None or dist < best[0]):
            best = (dist, b, fp, q, ei)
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
    found = _nearest_mass(ctx, c, max(h, v))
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
    off = 0.0
    for o in outl:
        rel = np.asarray(o, dtype=np.float64) - q
        along = rel @ t2
        m = np.abs(along) <= half_len * 1.5
        if m.any():
            off = max(off, float((rel[m] @ n2).max()))
    origin = q + off * n2
    mesh, info, corners = st.switchback(origin, t2, n2, float(blk.base_y), floors, H / floors, style.r)
    problem = csg.mesh_problem(mesh)
    if problem is not None:
        raise Rejected(f"stairs mesh is invalid: {problem}")
    corners = pg.ensure_ccw(corners)
    top_y = float(mesh.vertices[:, 1].max())
    params = {"kind": "stairs", "attached_to": int(blk.id), "facade_edge": int(ei), "floors": floors,
              "floor_height": float(H / floors), "offset": float(off), **info,
              "base_outline": _pts(corners), "base_y": float(blk.base_y), "top_y": top_y}
    return Generated(params=params, mesh=mesh, footprint=np.asarray(corners, dtype=np.float64),
                     base_y=float(blk.base_y), top_y=top_y, parent=int(blk.id))
