"""Roof solids (BuildingSketch §4.3, Fig. 9). Every builder returns one watertight Mesh.

Rectangle-based roofs take a frame {center, axis_u, half_u, half_v}: `axis_u` is the ridge (gable,
hip) or the rising direction (shed). Convex roofs are convex hulls of their key points (exact and
cheap); materials: sloped faces -> roof, vertical faces (gable ends, shed walls) -> wall, the
underside -> roof. Non-rectangular, non-elliptic bases (freeform masses) use `inset_roof`, a
documented fallback: a hip-like roof whose slopes rise from every edge to a flat top inset from
the outline (mitred offset), or a thin flat slab when the outline cannot be inset.
"""
from __future__ import annotations

import numpy as np

from buildingsketch.engine.geometry import csg
from buildingsketch.engine.geometry import polygon as pg
from buildingsketch.engine.mesh import Mesh


def _axes(frame):
    u = np.asarray(frame["axis_u"], dtype=np.float64)
    u = u / np.linalg.norm(u)
    v = np.array([-u[1], u[0]])
    return np.asarray(frame["center"], dtype=np.float64), u, v, float(frame["half_u"]), float(frame["half_v"])


def _p3(xz, y):
    xz = np.atleast_2d(np.asarray(xz, dtype=np.float64))
    return np.column_stack([xz[:, 0], np.full(len(xz), y), xz[:, 1]])


def _corners(c, u, v, hu, hv):
    return np.array([c + a * hu * u + b * hv * v for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))])


def convex_mesh(points3) -> Mesh:
    parts = csg.Parts()
    h = parts.add(csg.hull(points3), "roof")
    if h.is_empty() or h.volume() <= 0:
        raise csg.CSGError("roof solid is empty")
    return parts.mesh(h)


def gable(frame, base_y: float, height: float, ridge_offset: float = 0.0) -> Mesh:
    """Two slopes meeting at a ridge along axis_u; ridge_offset in [-1, 1] of half_v."""
    c, u, v, hu, hv = _axes(frame)
    base = _corners(c, u, v, hu, hv)
    r = c + float(np.clip(ridge_offset, -0.9, 0.9)) * hv * v
    ridge = np.array([r - hu * u, r + hu * u])
    return convex_mesh(np.vstack([_p3(base, base_y), _p3(ridge, base_y + height)]))


def hip(frame, base_y: float, height: float, ridge_half: float, ridge_offset: float = 0.0) -> Mesh:
    """Four slopes and a ridge of half-length ridge_half along axis_u (offset in [-1, 1] of the
    free run along u)."""
    c, u, v, hu, hv = _axes(frame)
    base = _corners(c, u, v, hu, hv)
    rh = float(np.clip(ridge_half, 0.02 * hu, 0.95 * hu))
    off = float(np.clip(ridge_offset, -1, 1)) * (hu - rh)
    ridge = np.array([c + (off - rh) * u, c + (off + rh) * u])
    return convex_mesh(np.vstack([_p3(base, base_y), _p3(ridge, base_y + height)]))


def pyramid(frame, base_y: float, height: float, apex_xz=None) -> Mesh:
    c, u, v, hu, hv = _axes(frame)
    base = _corners(c, u, v, hu, hv)
    a = c if apex_xz is None else np.asarray(apex_xz, dtype=np.float64)
    # keep the apex well inside the base
    lu = float(np.clip((a - c) @ u, -0.8 * hu, 0.8 * hu))
    lv = float(np.clip((a - c) @ v, -0.8 * hv, 0.8 * hv))
    a = c + lu * u + lv * v
    return convex_mesh(np.vstack([_p3(base, base_y), _p3(a, base_y + height)]))


def shed(frame, base_y: float, height: float) -> Mesh:
    """Mono-pitch: rises along +axis_u from base_y (at -half_u) to base_y + height (at +half_u)."""
    c, u, v, hu, hv = _axes(frame)
    base = _corners(c, u, v, hu, hv)
    high = np.array([c + hu * u - hv * v, c + hu * u + hv * v])
    return convex_mesh(np.vstack([_p3(base, base_y), _p3(high, base_y + height)]))


def cone(outline, base_y: float, height: float, apex_xz=None) -> Mesh:
    o = pg.as2d(outline)
    a = o.mean(0) if apex_xz is None else np.asarray(apex_xz, dtype=np.float64)
    return convex_mesh(np.vstack([_p3(o, base_y), _p3(a, base_y + height)]))


def dome(outline, base_y: float, height: float, center=None, rings: int = 8) -> Mesh:
    """Half ellipsoid over a convex outline: each ring is the outline scaled by cos(phi) about
    the centre at height sin(phi) * height."""
    o = pg.as2d(outline)
    c = o.mean(0) if center is None else np.asarray(center, dtype=np.float64)
    pts = [_p3(o, base_y)]
    for k in range(1, rings):
        phi = 0.5 * np.pi * k / rings
        pts.append(_p3(c + (o - c) * np.cos(phi), base_y + height * np.sin(phi)))
    pts.append(_p3(c, base_y + height))
    return convex_mesh(np.vstack(pts))


def inset_roof(outline, base_y: float, pitch_rad: float, max_height: float | None = None) -> tuple[Mesh, dict]:
    """FALLBACK roof for any simple outline: slopes at `pitch_rad` from every edge up to a flat top
    inset by the largest mitred offset (<= 90% of the inradius) that keeps the outline's shape;
    a 2%-of-size flat slab when no inset works. Returns (mesh, info)."""
    o = pg.ensure_ccw(outline)
    size = float(np.sqrt(abs(pg.area_from_above(o))))
    inr = pg.distance_to_boundary(o, pg.pole(o))
    d = 0.9 * inr
    inset = None
    for _ in range(14):
        if d < 0.01 * size:
            break
        inset = pg.offset_edges(o, -d)
        if inset is not None and abs(pg.area_from_above(inset)) > 1e-4 * size * size:
            break
        inset = None
        d *= 0.7
    parts = csg.Parts()
    if inset is None:
        h = 0.02 * size
        V, F = csg.prism_between(o, o, base_y, base_y + h)
        info = {"roof_fallback": "flat slab (outline cannot be inset)", "inset": 0.0}
    else:
        h = float(np.tan(pitch_rad) * d)
        if max_height is not None:
            h = min(h, float(max_height))
        h = max(h, 1e-3 * size)
        V, F = csg.prism_between(o, inset, base_y, base_y + h)
        info = {"roof_fallback": "hip-like inset roof over a freeform outline", "inset": float(d)}
    mesh = parts.mesh(parts.add(csg.solid(V, F), "roof"))
    info["height"] = float(h)
    return mesh, info
