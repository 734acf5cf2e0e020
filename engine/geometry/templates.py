"""Helpers for writing stroke templates (public: the built-in plug-ins use them, and so can yours).

A template builds a *dense* ideal path (about 1 mm spacing) with the indices of its corners, then
`sample` turns it into what a tracker would record: points at 90 Hz from a hand that moves fast
along straight runs and slows down near corners and at both ends of the stroke. Templates are
*clean*: no jitter, no drift, no hooks (augmentation adds those).

Per-point ground-truth labels for segmentation (0 corner, 1 line, 2 curve) follow the dense path
through the same sampling, so `sample(..., labels=...)` returns them aligned with the points.
"""
from __future__ import annotations

import numpy as np

HZ = 90.0
CORNER, LINE, CURVE = 0, 1, 2


def yaw_matrix(yaw: float) -> np.ndarray:
    """Rotation about +Y by `yaw` radians (3x3)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def densify(vertices: np.ndarray, step: float = 0.001) -> tuple[np.ndarray, np.ndarray]:
    """Polyline through `vertices` (K, D) resampled at about `step` metres; returns (points,
    index of each input vertex in the output)."""
    vertices = np.asarray(vertices, dtype=np.float64)
    out = [vertices[:1]]
    idx = [0]
    for a, b in zip(vertices[:-1], vertices[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        t = np.arange(1, n + 1)[:, None] / n
        out.append(a + (b - a) * t)
        idx.append(idx[-1] + n)
    return np.concatenate(out), np.asarray(idx)


def arc_points(center: np.ndarray, radius_u: float, radius_v: float, a0: float, a1: float,
               step: float = 0.001) -> np.ndarray:
    """Points on an ellipse arc in a 2-D (u, v) plane from angle a0 to a1 (radians)."""
    length = abs(a1 - a0) * max(radius_u, radius_v)
    n = max(8, int(np.ceil(length / step)))
    a = np.linspace(a0, a1, n + 1)
    return np.stack([center[0] + radius_u * np.cos(a), center[1] + radius_v * np.sin(a)], 1)


def sample(dense: np.ndarray, corners=(), rng: np.random.Generator | None = None, *,
           size: float | None = None, labels: np.ndarray | None = None, closed: bool = False,
           speed: float | None = None):
    """Sample a dense path (M, 3) the way a 90 Hz tracker sees a hand drawing it.

    `corners`: indices into `dense` where the hand slows down (sharp turns). The stroke's two
    ends also slow down, unless `closed` (a loop's start and end are then one corner only if
    listed). Returns float32 (N, 3), or (points, int8 labels) when `labels` (M,) is given."""
    rng = rng if rng is not None else np.random.default_rng()
    dense = np.asarray(dense, dtype=np.float64)
    seg = np.linalg.norm(np.diff(dense, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = float(s[-1])
    if size is None:
        size = float(np.ptp(dense, axis=0).max())
    if speed is None:
        speed = rng.uniform(0.8, 1.6) * size + 0.05  # m/s cruising speed, larger drawings faster
    d0 = max(0.006, 0.05 * size) * rng.uniform(0.7, 1.3)  # distance over which the hand brakes
    slow = rng.uniform(0.15, 0.35)  # fraction of cruising speed at a corner
    stops = [s[int(i)] for i in corners]
    if not closed:
        stops += [0.0, total]
    if stops:
        dist = np.min(np.abs(s[:, None] - np.asarray(stops)[None, :]), axis=1)
        v = speed * (slow + (1.0 - slow) * (1.0 - np.exp(-dist / d0)))
    else:
        v = np.full_like(s, speed)
    # time at each dense point: integrate ds / v (trapezoid)
    dt = seg * 0.5 * (1.0 / v[:-1] + 1.0 / v[1:])
    t = np.concatenate([[0.0], np.cumsum(dt)])
    n = max(2, int(np.floor(t[-1] * HZ)) + 1)
    ts = np.minimum(np.arange(n) / HZ, t[-1])
    if ts[-1] < t[-1]:
        ts = np.append(ts, t[-1])
    pts = np.stack([np.interp(ts, t, dense[:, k]) for k in range(3)], 1).astype(np.float32)
    if labels is None:
        return pts
    j = np.clip(np.searchsorted(t, ts), 0, len(t) - 1)
    jm = np.clip(j - 1, 0, len(t) - 1)
    nearest = np.where(np.abs(t[jm] - ts) <= np.abs(t[j] - ts), jm, j)
    return pts, np.asarray(labels, dtype=np.int8)[nearest]


def corner_labels(s: np.ndarray, corner_s, base: np.ndarray, radius, perimeter: float | None = None):
    """Label points within arc length `radius` of a corner as CORNER, others keep `base`.
    `radius` is a scalar or one value per corner. With `perimeter`, distances wrap (a loop)."""
    lab = np.asarray(base, dtype=np.int8).copy()
    radius = np.broadcast_to(np.asarray(radius, dtype=np.float64), (len(corner_s),))
    for cs, r in zip(corner_s, radius):
        d = np.abs(s - cs)
        if perimeter is not None:
            d = np.minimum(d, perimeter - d)
        lab[d <= r] = CORNER
    return lab


def arclength(p: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])


def to_world(uv_y: np.ndarray, yaw: float, origin) -> np.ndarray:
    """(M, 3) points in a local frame (u, y, w) -> world: rotate about Y by yaw, then translate."""
    return uv_y @ yaw_matrix(yaw).T + np.asarray(origin, dtype=np.float64)


def position(rng: np.random.Generator) -> tuple[float, float]:
    """Random x, z within +-0.3 m."""
    x, z = rng.uniform(-0.3, 0.3, 2)
    return float(x), float(z)


def downward_strokes(rng: np.random.Generator, outline: np.ndarray, top_y: float, n: int,
                     corner_idx=None) -> list[np.ndarray]:
    """n (0-4) downward strokes starting at points of a closed horizontal `outline` (M, 3): to the
    ground or partway down, vertical or tilted up to about 15 degrees in or out."""
    out = []
    if n <= 0:
        return out
    centre = outline.mean(axis=0)
    m = len(outline)
    if corner_idx is not None and len(corner_idx) and rng.random() < 0.6:
        starts = rng.choice(np.asarray(corner_idx), size=min(n, len(corner_idx)), replace=False)
        if len(starts) < n:
            starts = np.concatenate([starts, rng.integers(0, m, n - len(starts))])
    else:
        starts = (rng.integers(0, m) + np.arange(n) * m // n) % m
    for i in starts:
        p0 = outline[int(i)].copy()
        frac = 1.0 if rng.random() < 0.5 else rng.uniform(0.35, 0.95)
        h = top_y * frac
        radial = p0 - centre
        radial[1] = 0.0
        nr = np.linalg.norm(radial)
        radial = radial / nr if nr > 1e-9 else np.array([1.0, 0.0, 0.0])
        tilt = np.tan(np.radians(rng.uniform(-15, 15))) if rng.random() < 0.5 else 0.0
        p1 = p0 + np.array([0.0, -h, 0.0]) + radial * tilt * h
        p1[1] = max(p1[1], 0.0)
        dense, _ = densify(np.stack([p0, p1]))
        out.append(sample(dense, (), rng, size=max(h, 0.03)))
    return out
