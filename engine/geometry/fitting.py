"""Footprint fitting from a projected top stroke (BuildingSketch §4.2–4.3).

- `fit_rectangle`: minimum-area rectangle (rotating calipers, via shapely) for the orientation,
  then each side refined to the median of the points that belong to it, so 1–2 mm jitter does
  not inflate small drawings.
- `fit_ellipse`: Fitzgibbon's direct least-squares ellipse fit in the numerically stable form of
  Halíř & Flusser, on centred and scaled points.
- `freeform_outline`: per-point labels 0 corner / 1 line / 2 curve -> runs; runs shorter than 3
  points are dropped, line runs become straight segments (total least squares), curve runs are
  smoothed and resampled with a cubic Hermite spline; neighbouring lines meet at their
  intersection.
- `fallback_segment`: a tiny turning-angle corner finder, used only when no segmenter is
  available (FALLBACK: no learning, fixed thresholds; see docs/generation.md).

All functions take (N, 2) float arrays in (x, z) and return CCW-from-above outlines, or raise
`FitError` with a one-line reason.
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from buildingsketch.engine.geometry import polygon as pg

CORNER, LINE, CURVE = 0, 1, 2


class FitError(ValueError):
    """The points cannot be fitted; the message is a one-line reason for the user."""


def _finite(p: np.ndarray, what: str) -> None:
    if not np.isfinite(p).all():
        raise FitError(f"{what} contains NaN or infinite coordinates")


def trim_loop(points2d) -> np.ndarray:
    """Cut the overshoot of a nearly closed loop: end the loop where it comes closest to its start
    (searching the last half), so points are not traced twice. A gap is left as it is."""
    p = pg.as2d(points2d)
    n = len(p)
    if n < 6:
        return p.copy()
    half = n // 2
    d = np.linalg.norm(p[half:] - p[0], axis=1)
    k = half + int(np.argmin(d))
    return p[: k + 1].copy() if k < n - 1 else p.copy()


def loop_gap(points) -> float:
    """Gap between the ends of a stroke relative to its length (0 = exactly closed)."""
    p = np.asarray(points, dtype=np.float64)
    if len(p) < 2:
        return 1.0
    length = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
    if length <= 0:
        return 1.0
    # an overshooting loop passes near its start again: use the closest approach in its last half
    half = len(p) // 2
    gap = float(np.linalg.norm(p[half:] - p[0], axis=1).min())
    return gap / length


# --------------------------------------------------------------------------------------------
# rectangle


def fit_rectangle(points2d) -> tuple[np.ndarray, dict]:
    """Rectangle (4, 2) CCW from above and its frame {center, axis_u, half_u, half_v}."""
    p = pg.as2d(points2d)
    _finite(p, "top outline")
    if len(p) < 4:
        raise FitError("top outline has fewer than 4 points")
    import shapely

    hull = shapely.multipoints(p).convex_hull
    if hull.geom_type != "Polygon" or hull.area <= 1e-12:
        raise FitError("top outline points are collinear or coincident")
    mrr = shapely.minimum_rotated_rectangle(hull)
    c = np.asarray(mrr.exterior.coords)[:4]
    e = c[1] - c[0]
    if np.linalg.norm(e) < 1e-12:
        e = c[2] - c[1]
    u = e / np.linalg.norm(e)
    # canonical axis: angle in [0, pi/2) so the same rectangle always gets the same frame
    ang = np.arctan2(u[1], u[0]) % (np.pi / 2)
    u = np.array([np.cos(ang), np.sin(ang)])
    v = np.array([-u[1], u[0]])
    ctr = c.mean(axis=0)
    a = (p - ctr) @ u
    b = (p - ctr) @ v
    lo_a, hi_a, lo_b, hi_b = a.min(), a.max(), b.min(), b.max()
    # refine each side: median of the points nearest to it, away from the corners
    sides = np.stack([a - lo_a, hi_a - a, b - lo_b, hi_b - b], axis=1)
    owner = np.argmin(sides, axis=1)
    span_a, span_b = hi_a - lo_a, hi_b - lo_b
    new = [lo_a, hi_a, lo_b, hi_b]
    for k in range(4):
        m = owner == k
        if k < 2:  # sides at constant a: keep points whose b is away from the corners
            m &= (b > lo_b + 0.15 * span_b) & (b < hi_b - 0.15 * span_b)
            vals = a[m]
        else:
            m &= (a > lo_a + 0.15 * span_a) & (a < hi_a - 0.15 * span_a)
            vals = b[m]
        if len(vals) >= 3:
            new[k] = float(np.median(vals))
    lo_a, hi_a, lo_b, hi_b = new
    if hi_a - lo_a <= 1e-9 or hi_b - lo_b <= 1e-9:
        raise FitError("top outline is degenerate (zero width)")
    ca, cb = 0.5 * (lo_a + hi_a), 0.5 * (lo_b + hi_b)
    ctr = ctr + ca * u + cb * v
    ha, hb = 0.5 * (hi_a - lo_a), 0.5 * (hi_b - lo_b)
    rect = np.array([ctr + sa * ha * u + sb * hb * v for sa, sb in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
    rect = pg.ensure_ccw(rect)
    return rect, {"center": ctr, "axis_u": u, "half_u": float(ha), "half_v": float(hb)}


def rect_frame(rect) -> dict:
    """Frame {center, axis_u, half_u, half_v} of a 4-point (near-)rectangle outline."""
    r = pg.as2d(rect)
    ctr = r.mean(axis=0)
    e0 = r[1] - r[0]
    u = e0 / max(np.linalg.norm(e0), 1e-300)
    v = np.array([-u[1], u[0]])
    return {"center": ctr, "axis_u": u, "half_u": float(np.abs((r - ctr) @ u).max()),
            "half_v": float(np.abs((r - ctr) @ v).max())}


def rect_from_frame(center, axis_u, half_u, half_v) -> np.ndarray:
    u = np.asarray(axis_u, dtype=np.float64)
    v = np.array([-u[1], u[0]])
    c = np.asarray(center, dtype=np.float64)
    r = np.array([c + sa * half_u * u + sb * half_v * v for sa, sb in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
    return pg.ensure_ccw(r)


# --------------------------------------------------------------------------------------------
# ellipse


def fit_ellipse(points2d) -> dict:
    """Direct least-squares ellipse (Fitzgibbon 1999; Halir & Flusser 1998). Returns
    {center (2,), a, b (semi-axes, a >= b), angle (of the a axis, radians)}."""
    p = pg.as2d(points2d)
    _finite(p, "top outline")
    if len(p) < 6:
        raise FitError("top outline has fewer than 6 points for an ellipse")
    mu = p.mean(axis=0)
    s = float(np.sqrt(((p - mu) ** 2).sum(1).mean()))
    if s <= 1e-12:
        raise FitError("top outline points are coincident")
    q = (p - mu) / s
    x, y = q[:, 0], q[:, 1]
    D1 = np.stack([x * x, x * y, y * y], axis=1)
    D2 = np.stack([x, y, np.ones_like(x)], axis=1)
    S1, S2, S3 = D1.T @ D1, D1.T @ D2, D2.T @ D2
    try:
        T = -np.linalg.solve(S3, S2.T)
    except np.linalg.LinAlgError:
        raise FitError("top outline points are collinear") from None
    M = S1 + S2 @ T
    C1inv = np.array([[0.0, 0.0, 0.5], [0.0, -1.0, 0.0], [0.5, 0.0, 0.0]])
    M = C1inv @ M
    w, V = np.linalg.eig(M)
    V = np.real(V)
    cond = 4 * V[0] * V[2] - V[1] ** 2
    ok = np.where(cond > 0)[0]
    if len(ok) == 0:
        raise FitError("top outline is not elliptic")
    a1 = V[:, ok[0]]
    A, B, Cc = a1
    Dd, E, F = T @ a1
    # conic A x^2 + B xy + C y^2 + D x + E y + F = 0 -> centre, axes, angle
    den = B * B - 4 * A * Cc
    if den >= 0:
        raise FitError("top outline is not elliptic")
    x0 = (2 * Cc * Dd - B * E) / den
    y0 = (2 * A * E - B * Dd) / den
    F0 = A * x0 * x0 + B * x0 * y0 + Cc * y0 * y0 + Dd * x0 + E * y0 + F
    Mq = np.array([[A, B / 2], [B / 2, Cc]])
    ev, evec = np.linalg.eigh(Mq)
    if F0 == 0 or not np.all(-F0 / ev > 0):
        raise FitError("top outline is not elliptic")
    ax = np.sqrt(-F0 / ev)  # semi-axes along evec columns
    i = int(np.argmax(ax))
    a, b = float(ax[i]) * s, float(ax[1 - i]) * s
    d = evec[:, i]
    ang = float(np.arctan2(d[1], d[0]) % np.pi)
    ctr = np.array([x0, y0]) * s + mu
    if not (np.isfinite(ctr).all() and np.isfinite([a, b]).all()) or b <= 1e-9:
        raise FitError("top outline is degenerate (flat ellipse)")
    return {"center": ctr, "a": a, "b": b, "angle": ang}


def ellipse_polygon(center, a, b, angle, n: int = 48) -> np.ndarray:
    t = np.arange(n) * (2 * np.pi / n)
    ca, sa = np.cos(angle), np.sin(angle)
    x = a * np.cos(t)
    y = b * np.sin(t)
    pts = np.stack([ca * x - sa * y, sa * x + ca * y], axis=1) + np.asarray(center, dtype=np.float64)
    return pg.ensure_ccw(pts)


# --------------------------------------------------------------------------------------------
# freeform


def _runs(labels: np.ndarray) -> list[tuple[int, int, int]]:
    """Cyclic runs (label, start, length) over a closed label sequence, starting at a boundary."""
    n = len(labels)
    change = np.nonzero(labels != np.roll(labels, 1))[0]
    if len(change) == 0:
        return [(int(labels[0]), 0, n)]
    runs = []
    for k, s in enumerate(change):
        e = change[(k + 1) % len(change)]
        length = (e - s) % n or n
        runs.append((int(labels[s]), int(s), int(length)))
    return runs


def _cyc(p: np.ndarray, start: int, length: int) -> np.ndarray:
    idx = (start + np.arange(length)) % len(p)
    return p[idx]


def _fit_line(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c = q.mean(axis=0)
    _, _, vt = np.linalg.svd(q - c, full_matrices=False)
    d = vt[0]
    if np.dot(q[-1] - q[0], d) < 0:
        d = -d
    return c, d


def _hermite_curve(q: np.ndarray, spacing: float, closed: bool = False) -> np.ndarray:
    """Smooth a run of points, resample it by arc length and evaluate a cubic Hermite spline
    (Catmull-Rom tangents) through the resampled points."""
    q = np.asarray(q, dtype=np.float64)
    k = 2  # moving average half-width
    if len(q) > 2 * k + 1:
        if closed:
            ext = np.vstack([q[-k:], q, q[:k]])
            sm = np.stack([np.convolve(ext[:, j], np.ones(2 * k + 1) / (2 * k + 1), "valid") for j in range(2)], 1)
        else:
            sm = q.copy()
            for i in range(k, len(q) - k):
                sm[i] = q[i - k:i + k + 1].mean(axis=0)
        q = sm
    if closed:
        q = np.vstack([q, q[:1]])
    seg = np.linalg.norm(np.diff(q, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = s[-1]
    if total <= 1e-12:
        return q[:1]
    m = int(np.clip(round(total / (2 * spacing)), 3, 40)) + 1
    st = np.linspace(0.0, total, m)
    ctrl = np.stack([np.interp(st, s, q[:, j]) for j in range(2)], axis=1)
    if closed:
        tang = (np.roll(ctrl[:-1], -1, axis=0) - np.roll(ctrl[:-1], 1, axis=0)) / (2 * (st[1] - st[0]))
        tang = np.vstack([tang, tang[:1]])
    else:
        tang = np.gradient(ctrl, st, axis=0)
    spl = CubicHermiteSpline(st, ctrl, tang, axis=0)
    ne = int(np.clip(round(total / spacing), 2, 96)) + 1
    out = spl(np.linspace(0.0, total, ne))
    return out[:-1] if closed else out


def _line_intersection(c0, d0, c1, d1):
    A = np.array([[d0[0], -d1[0]], [d0[1], -d1[1]]])
    if abs(np.linalg.det(A)) < 1e-9:
        return None
    t = np.linalg.solve(A, c1 - c0)
    return c0 + t[0] * d0


def freeform_outline(points2d, labels) -> tuple[np.ndarray, list[dict]]:
    """Outline (K, 2) CCW from above from a closed loop and per-point labels, plus a list of
    segment descriptions [{kind: 'line'|'curve', points: n}] for params."""
    p = pg.as2d(points2d)
    lab = np.asarray(labels).astype(np.int64).reshape(-1)
    _finite(p, "top outline")
    if len(lab) != len(p):
        raise FitError(f"segmenter returned {len(lab)} labels for {len(p)} points")
    if len(p) < 6:
        raise FitError("top outline has too few points")
    lab = np.where(np.isin(lab, (CORNER, LINE, CURVE)), lab, CURVE)
    per = pg.perimeter(p)
    if per <= 1e-9:
        raise FitError("top outline points are coincident")
    # the loop's seam (where the stroke starts and ends) is a corner when the directions on both
    # sides of it disagree: a run must not wrap around a corner the segmenter could not see
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    k0 = int(np.searchsorted(s, 0.03 * per))
    k1 = int(np.searchsorted(s, s[-1] - 0.03 * per))
    if 0 < k0 < len(p) and 0 < k1 < len(p) - 1:
        d0, d1 = p[k0] - p[0], p[-1] - p[k1]
        if np.linalg.norm(d0) > 0 and np.linalg.norm(d1) > 0:
            cosang = float(d0 @ d1 / (np.linalg.norm(d0) * np.linalg.norm(d1)))
            if cosang < np.cos(np.radians(25.0)):
                lab = lab.copy()
                lab[0] = lab[-1] = CORNER
    spacing = per / 64.0
    # drop line/curve runs shorter than 3 points (they become part of the neighbouring corner)
    for _ in range(3):
        runs = _runs(lab)
        short = [(l, s, n) for l, s, n in runs if l != CORNER and n < 3 and len(runs) > 1]
        if not short:
            break
        for l, s, n in short:
            lab[(s + np.arange(n)) % len(p)] = CORNER
    runs = _runs(lab)
    segs = [r for r in runs if r[0] != CORNER]
    if not segs:
        raise FitError("top outline has no straight or curved runs")
    if len(runs) == 1:  # one cyclic run without corners: a smooth closed curve
        poly = _hermite_curve(p, spacing, closed=True)
        desc = [{"kind": "curve", "points": int(len(p))}]
    else:
        pieces = []  # (kind, polyline, line (c, d) or None)
        desc = []
        for l, s, n in segs:
            q = _cyc(p, s, n)
            if l == LINE:
                c, d = _fit_line(q)
                t0, t1 = float((q[0] - c) @ d), float((q[-1] - c) @ d)
                pieces.append(("line", np.array([c + t0 * d, c + t1 * d]), (c, d)))
                desc.append({"kind": "line", "points": int(n)})
            else:
                pieces.append(("curve", _hermite_curve(q, spacing), None))
                desc.append({"kind": "curve", "points": int(n)})
        m = len(pieces)
        polys = [pc[1].copy() for pc in pieces]
        for i in range(m):
            j = (i + 1) % m
            if m == 1:
                break
            if pieces[i][0] == "line" and pieces[j][0] == "line":
                (c0, d0), (c1, d1) = pieces[i][2], pieces[j][2]
                ang = np.degrees(np.arccos(np.clip(abs(np.dot(d0, d1)), 0, 1)))
                x = _line_intersection(c0, d0, c1, d1) if ang > 10 else None
                mid = 0.5 * (polys[i][-1] + polys[j][0])
                if x is None or np.linalg.norm(x - mid) > 0.25 * per:
                    x = mid
                polys[i][-1] = x
                polys[j][0] = x
        poly = np.vstack(polys)
    poly = pg.clean(poly, 1e-4 * per)
    if len(poly) < 3:
        raise FitError("top outline collapses to fewer than 3 corners")
    poly = pg.ensure_ccw(poly)
    if not pg.is_simple(poly):
        poly = _repair_small_loops(poly)
        if poly is None:
            raise FitError("top outline crosses itself")
    return poly, desc


def _repair_small_loops(poly, keep: float = 0.95):
    """Fitting can leave a tiny bow-tie where a curve meets a line at an acute corner. Keep the
    largest piece of the repaired polygon when it holds >= `keep` of the area; a real
    self-intersection (two big lobes) returns None."""
    import shapely
    from shapely.geometry import Polygon

    g = shapely.make_valid(Polygon(pg.as2d(poly)))
    polys = [q for q in getattr(g, "geoms", [g]) if q.geom_type == "Polygon" and q.area > 0]
    if not polys:
        return None
    total = sum(q.area for q in polys)
    big = max(polys, key=lambda q: q.area)
    if big.area < keep * total or len(big.interiors):
        return None
    out = np.asarray(big.exterior.coords)[:-1]
    out = pg.ensure_ccw(pg.clean(out, 1e-9 + 1e-6 * pg.perimeter(out)))
    return out if pg.is_simple(out) else None


def fallback_segment(points) -> np.ndarray:
    """FALLBACK segmenter (used only when neither GenerateContext.segment nor the recognition
    package's straw segmenter is available): corners where the turning angle over +-4% of the
    perimeter exceeds 40 degrees (local maxima), runs between corners labelled line when they
    deviate from their chord by less than 3%, else curve. Labels per input point."""
    p = np.asarray(points, dtype=np.float64)[:, [0, 2]] if np.asarray(points).shape[-1] == 3 else pg.as2d(points)
    n = len(p)
    lab = np.full(n, CURVE, dtype=np.int8)
    if n < 8:
        return lab
    seg = np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])[:-1]
    per = float(seg.sum())
    if per <= 0:
        return lab
    w = 0.04 * per
    ext_s = np.concatenate([s - per, s, s + per])
    ext_p = np.vstack([p, p, p])
    back = np.stack([np.interp(s - w, ext_s, ext_p[:, j]) for j in range(2)], 1)
    fwd = np.stack([np.interp(s + w, ext_s, ext_p[:, j]) for j in range(2)], 1)
    v0, v1 = p - back, fwd - p
    cosang = (v0 * v1).sum(1) / np.maximum(np.linalg.norm(v0, axis=1) * np.linalg.norm(v1, axis=1), 1e-300)
    turn = np.degrees(np.arccos(np.clip(cosang, -1, 1)))
    corners = []
    for i in range(n):
        if turn[i] < 40:
            continue
        near = np.abs(((s - s[i] + per / 2) % per) - per / 2) < w
        if turn[i] >= turn[near].max():
            if not corners or ((s[i] - s[corners[-1]]) % per) > w:
                corners.append(i)
    if not corners:
        return lab
    for c in corners:
        near = np.abs(((s - s[c] + per / 2) % per) - per / 2) < 0.5 * w
        lab[near] = CORNER
    for l, st, ln in _runs(lab.astype(np.int64)):
        if l == CORNER:
            continue
        idx = (st + np.arange(ln)) % n
        q = p[idx]
        chord = q[-1] - q[0]
        lc = np.linalg.norm(chord)
        if lc <= 0:
            continue
        dev = np.abs((q[:, 0] - q[0, 0]) * chord[1] - (q[:, 1] - q[0, 1]) * chord[0]) / lc
        lab[idx] = LINE if dev.max() < 0.03 * lc else CURVE
    return lab
