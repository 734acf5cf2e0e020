"""Plain 2-D polygon helpers over numpy (x, z) arrays.

Orientation convention (matches `BlockInfo.footprint`): "counter-clockwise seen from above" is the
right-hand rule about +Y, i.e. walking the outline turns the x axis towards -z. In (x, z)
coordinates that is a *negative* shoelace sum; `area_from_above` returns it with the sign flipped
so that a CCW-from-above outline has positive area. All functions are deterministic and pure.
"""
from __future__ import annotations

import numpy as np

try:  # shapely is a declared dependency; keep the import local to this module
    import shapely
    from shapely.geometry import Polygon as _ShPolygon
except ImportError:  # pragma: no cover - shapely is required by pyproject
    shapely = None
    _ShPolygon = None


def as2d(points) -> np.ndarray:
    return np.asarray(points, dtype=np.float64).reshape(-1, 2)


def area_from_above(poly) -> float:
    """Signed area; positive when the outline is counter-clockwise seen from above (+Y)."""
    p = as2d(poly)
    if len(p) < 3:
        return 0.0
    x, z = p[:, 0], p[:, 1]
    return float(-0.5 * (np.dot(x, np.roll(z, -1)) - np.dot(np.roll(x, -1), z)))


def ensure_ccw(poly) -> np.ndarray:
    """The outline, counter-clockwise seen from above."""
    p = as2d(poly)
    return p[::-1].copy() if area_from_above(p) < 0 else p.copy()


def outward_normals(poly) -> np.ndarray:
    """Unit outward normals (x, z) of each edge i -> i+1 of a CCW-from-above outline."""
    p = as2d(poly)
    e = np.roll(p, -1, axis=0) - p
    n = np.stack([-e[:, 1], e[:, 0]], axis=1)  # right-hand rule about +Y: outward is (-ez, ex)
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.maximum(ln, 1e-300)


def perimeter(poly, closed: bool = True) -> float:
    p = as2d(poly)
    if len(p) < 2:
        return 0.0
    q = np.vstack([p, p[:1]]) if closed else p
    return float(np.linalg.norm(np.diff(q, axis=0), axis=1).sum())


def clean(poly, tol: float) -> np.ndarray:
    """Drop repeated points (closer than tol) and points on straight lines (deviation < tol)."""
    p = as2d(poly)
    if len(p) and np.linalg.norm(p[0] - p[-1]) < tol:
        p = p[:-1]
    changed = True
    while changed and len(p) >= 3:
        changed = False
        keep = np.ones(len(p), dtype=bool)
        for i in range(len(p)):
            a, b, c = p[i - 1], p[i], p[(i + 1) % len(p)]
            ab = b - a
            ac = c - a
            lac = np.linalg.norm(ac)
            if np.linalg.norm(ab) < tol or np.linalg.norm(c - b) < tol:
                keep[i] = False
            elif lac > 0 and abs(ab[0] * ac[1] - ab[1] * ac[0]) / lac < tol and np.dot(ab, ac) > 0 and np.dot(c - b, ac) > 0:
                keep[i] = False
            if not keep[i]:
                changed = True
                break  # remove one point at a time: neighbours change
        p = p[keep]
    return p


def is_simple(poly) -> bool:
    """No self-intersection, at least 3 distinct vertices, non-zero area."""
    p = as2d(poly)
    if len(p) < 3 or not np.isfinite(p).all() or abs(area_from_above(p)) <= 0:
        return False
    if _ShPolygon is None:  # pragma: no cover
        return True
    sp = _ShPolygon(p)
    return bool(sp.is_valid) and sp.exterior.is_simple


def iou(a, b) -> float:
    """Intersection over union of two simple polygons (0 when either is invalid)."""
    pa, pb = _ShPolygon(as2d(a)), _ShPolygon(as2d(b))
    if not (pa.is_valid and pb.is_valid):
        pa, pb = pa.buffer(0), pb.buffer(0)
    u = pa.union(pb).area
    return float(pa.intersection(pb).area / u) if u > 0 else 0.0


def overlap_area(a, b) -> float:
    pa, pb = _ShPolygon(as2d(a)), _ShPolygon(as2d(b))
    if not (pa.is_valid and pb.is_valid):
        pa, pb = pa.buffer(0), pb.buffer(0)
    return float(pa.intersection(pb).area)


def contains_point(poly, pt, margin: float = 0.0) -> bool:
    sp = _ShPolygon(as2d(poly))
    if margin:
        sp = sp.buffer(margin)
    return bool(sp.covers(shapely.Point(float(pt[0]), float(pt[1]))))


def distance_to_boundary(poly, pt) -> float:
    sp = _ShPolygon(as2d(poly))
    return float(sp.exterior.distance(shapely.Point(float(pt[0]), float(pt[1]))))


def nearest_on_boundary(poly, pt) -> tuple[np.ndarray, int, float]:
    """(closest point, edge index, distance) from pt to the closed outline."""
    p = as2d(poly)
    q = np.roll(p, -1, axis=0)
    e = q - p
    ll = np.maximum((e * e).sum(1), 1e-300)
    t = np.clip(((np.asarray(pt, dtype=np.float64) - p) * e).sum(1) / ll, 0.0, 1.0)
    c = p + t[:, None] * e
    d = np.linalg.norm(c - np.asarray(pt, dtype=np.float64), axis=1)
    i = int(np.argmin(d))
    return c[i], i, float(d[i])


def offset_edges(poly, dist) -> np.ndarray | None:
    """Move every edge i of a CCW outline outward by dist[i] (negative: inward), keeping the vertex
    count: vertex j is where the moved edges j-1 and j meet (mitre). Nearly collinear neighbours
    use the mean offset along the vertex normal instead. Returns None when the result folds
    (an edge reverses) or is not simple."""
    p = as2d(poly)
    n = len(p)
    d = np.broadcast_to(np.asarray(dist, dtype=np.float64), (n,)).copy()
    n1 = outward_normals(p)  # edge j (from vertex j)
    n0 = np.roll(n1, 1, axis=0)  # edge j-1 (into vertex j)
    d1 = d
    d0 = np.roll(d, 1)
    c0 = (n0 * p).sum(1) + d0
    c1 = (n1 * p).sum(1) + d1
    det = n0[:, 0] * n1[:, 1] - n0[:, 1] * n1[:, 0]
    straight = (n0 * n1).sum(1) > np.cos(np.radians(15.0))
    safe = np.where(straight, 1.0, det)
    x = (c0 * n1[:, 1] - c1 * n0[:, 1]) / safe
    z = (n0[:, 0] * c1 - n1[:, 0] * c0) / safe
    bis = n0 + n1
    bis /= np.maximum(np.linalg.norm(bis, axis=1, keepdims=True), 1e-300)
    proj = np.maximum((bis * n0).sum(1), 0.5)
    alt = p + bis * (0.5 * (d0 + d1) / proj)[:, None]
    out = np.where(straight[:, None], alt, np.column_stack([x, z]))
    if not np.isfinite(out).all():
        return None
    e0 = np.roll(p, -1, axis=0) - p
    e1 = np.roll(out, -1, axis=0) - out
    if ((e0 * e1).sum(1) <= 0).any():
        return None
    if not is_simple(out) or area_from_above(out) <= 0:
        return None
    return out


def pole(poly) -> np.ndarray:
    """A well-inside point (pole of inaccessibility, shapely's polylabel)."""
    sp = _ShPolygon(as2d(poly))
    tol = max(np.sqrt(abs(sp.area)) * 1e-3, 1e-9)
    from shapely.ops import polylabel

    c = polylabel(sp, tolerance=tol)
    return np.array([c.x, c.y])


def star_visible_from(poly, c) -> bool:
    """True when every edge of a CCW outline is seen from c with positive orientation (c is in
    the polygon's kernel, so triangles from c to each edge tile it without overlap)."""
    p = as2d(poly) - np.asarray(c, dtype=np.float64)
    q = np.roll(p, -1, axis=0)
    cross = -(p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0])  # from-above orientation
    return bool((cross > 1e-12 * max(1.0, float(np.abs(p).max()) ** 2)).all())
