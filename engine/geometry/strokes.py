"""Reading the stroke language's geometry (stroke-language.md): which stroke is a mass's top
outline, which are downward strokes, and what they say about height and facade tilt; profile
planes of roof strokes. Pure functions over float (N, 3) arrays, Y up."""
from __future__ import annotations

import numpy as np

from buildingsketch.engine.geometry import polygon as pg
from buildingsketch.engine.geometry.fitting import FitError, loop_gap

MAX_TILT_DEG = 60.0
MIN_TILT_DEG = 5.0  # tilts below this are read as a wobbly vertical stroke


def as_strokes(strokes) -> list[np.ndarray]:
    """float64 (N, 3) copies; strokes with fewer than 2 points are dropped. NaN -> FitError."""
    out = []
    for k, s in enumerate(strokes or []):
        a = np.asarray(s, dtype=np.float64)
        if a.ndim != 2 or a.shape[-1] != 3:
            try:
                a = a.reshape(-1, 3)
            except ValueError:
                raise FitError(f"stroke {k} is not a list of 3-D points") from None
        if not np.isfinite(a).all():
            raise FitError(f"stroke {k} contains NaN or infinite coordinates")
        if len(a) >= 2:
            out.append(a)
    return out


def extents(p: np.ndarray) -> tuple[float, float]:
    """(horizontal extent (bbox diagonal in x, z), vertical extent)."""
    h = float(np.linalg.norm(p[:, [0, 2]].max(0) - p[:, [0, 2]].min(0)))
    v = float(p[:, 1].max() - p[:, 1].min())
    return h, v


def is_top_loop(p: np.ndarray) -> bool:
    h, v = extents(p)
    return len(p) >= 8 and h > 0 and v <= 0.5 * h and loop_gap(p) <= 0.3


def split_mass_strokes(strokes: list[np.ndarray]):
    """(top stroke, downward strokes [(points, upper end, lower end)], number ignored).
    The top outline is the highest closed, roughly horizontal stroke (drawing order irrelevant)."""
    loops = [i for i, s in enumerate(strokes) if is_top_loop(s)]
    if not loops:
        raise FitError("no closed top outline among the strokes")
    ti = max(loops, key=lambda i: (float(np.median(strokes[i][:, 1])), -i))
    top = strokes[ti]
    top_y = float(np.median(top[:, 1]))
    size = float(np.sqrt(max(abs(pg.area_from_above(top[:, [0, 2]])), 1e-12)))
    near = max(0.015, 0.25 * size)
    downs, ignored = [], 0
    for i, s in enumerate(strokes):
        if i == ti:
            continue
        h, v = extents(s)
        a, b = (s[0], s[-1]) if s[0, 1] >= s[-1, 1] else (s[-1], s[0])
        _, _, dist = pg.nearest_on_boundary(top[:, [0, 2]], a[[0, 2]])
        if (v >= 0.005 and v >= 0.5 * h and dist <= near and a[1] >= top_y - max(0.3 * v, 0.01)
                and b[1] < top_y):
            downs.append((s, a, b))
        else:
            ignored += 1
    return top, top_y, downs, ignored


def facade_offsets(poly, runs, top_y: float, height: float, downs) -> tuple[np.ndarray, list[float]]:
    """Per-edge outward offset of the facade at the base (tilt), from downward strokes. Each
    stroke tilts the facade run nearest its upper end: the plane through that run's top edge and
    the stroke (least-squares slope of outward offset over depth). Returns (offset per edge,
    tilt angle in degrees per run)."""
    p = pg.as2d(poly)
    n = len(p)
    nrm = pg.outward_normals(p)
    edge_run = np.zeros(n, dtype=np.int64)
    for ri, edges in enumerate(runs):
        edge_run[edges] = ri
    slopes = [[] for _ in runs]
    for s, a, _ in downs:
        _, ei, _ = pg.nearest_on_boundary(p, a[[0, 2]])
        ri = int(edge_run[ei])
        depth = top_y - s[:, 1]
        m = depth > 0.05 * max(depth.max(), 1e-9)
        if m.sum() < 2:
            continue
        # outward offset of each stroke point from the top edge's line (for a curved run: the
        # nearest edge of the run)
        off = (s[m][:, [0, 2]] - p[ei]) @ nrm[ei]
        dd = depth[m]
        # slope of outward offset over depth; the intercept absorbs the start's small distance
        # from the edge
        A = np.column_stack([dd, np.ones_like(dd)])
        k = float(np.linalg.lstsq(A, off, rcond=None)[0][0])
        slopes[ri].append(k)
    tilt_deg = []
    off_edge = np.zeros(n)
    lim = np.tan(np.radians(MAX_TILT_DEG))
    for ri, edges in enumerate(runs):
        if not slopes[ri]:
            tilt_deg.append(0.0)
            continue
        k = float(np.clip(np.mean(slopes[ri]), -lim, lim))
        ang = float(np.degrees(np.arctan(k)))
        if abs(ang) < MIN_TILT_DEG:
            k, ang = 0.0, 0.0
        tilt_deg.append(ang)
        off_edge[edges] = k * height
    return off_edge, tilt_deg


def profile_frame(p: np.ndarray):
    """Horizontal direction d (unit, x-z) of a stroke drawn in a vertical plane, from its first
    to its last point (falls back to the principal axis when the ends coincide)."""
    xz = p[:, [0, 2]]
    d = xz[-1] - xz[0]
    if np.linalg.norm(d) < 1e-9:
        c = xz - xz.mean(0)
        _, _, vt = np.linalg.svd(c, full_matrices=False)
        d = vt[0]
    nd = np.linalg.norm(d)
    if nd < 1e-12:
        raise FitError("roof stroke has no horizontal extent")
    return d / nd
