"""Synthetic *noisy* strokes for generation tests and benchmarks (not the recognizer's templates):
a known intended shape drawn the way stroke-language.md says hands draw it: ~90 Hz samples that
slow down at corners, 1-2 mm jitter, slow drift, small hooks at the ends, loops that stop short
or overshoot by up to ~10% of the perimeter, and drawing planes tilted by a few degrees.
Deterministic for a given numpy Generator."""
from __future__ import annotations

import numpy as np

from buildingsketch.engine.geometry import polygon as pg


def _resample_closed(poly2, n, corner_slow=True):
    """n points along a closed polygon, denser near corners (slow hand at corners)."""
    p = pg.as2d(poly2)
    q = np.vstack([p, p[:1]])
    seg = np.linalg.norm(np.diff(q, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    per = s[-1]
    u = np.linspace(0.0, 1.0, 4 * n)
    if corner_slow and len(p) <= 12:
        # speed dips near vertices
        dist = np.min(np.abs(((u * per)[:, None] - s[None, :-1] + per / 2) % per - per / 2), axis=1)
        speed = 0.35 + 0.65 * np.clip(dist / (0.08 * per), 0, 1)
    else:
        speed = np.ones_like(u)
    t = np.cumsum(1.0 / speed)
    t = (t - t[0]) / (t[-1] - t[0])
    sel = np.interp(np.linspace(0, 1, n), t, u) * per
    return np.stack([np.interp(sel, s, q[:, j]) for j in range(2)], axis=1), per


def noisy_loop(outline2, y: float, rng: np.random.Generator, jitter: float = 0.0015, closure: float | None = None,
               tilt_deg: float = 3.0, n: int | None = None) -> np.ndarray:
    """A hand-drawn closed top outline (float32 (N, 3)) of the intended outline at height y.
    closure: fraction of the perimeter added (overshoot > 0) or missing (gap < 0); random in
    [-0.1, 0.1] when None."""
    p = pg.as2d(outline2)
    per = pg.perimeter(p)
    if n is None:
        n = int(np.clip(per / 0.003, 60, 400))
    c = rng.uniform(-0.1, 0.1) if closure is None else closure
    k = int(rng.integers(0, len(p)))
    p = np.roll(p, -k, axis=0)
    if rng.random() < 0.5:
        p = p[::-1]
    pts, per = _resample_closed(p, n)
    # extend / cut the loop by the closure fraction
    m = int(round(abs(c) * n))
    if c > 0:
        pts = np.vstack([pts, pts[1:m + 1]])
    elif m > 0:
        pts = pts[: len(pts) - m]
    N = len(pts)
    drift = np.cumsum(rng.normal(0, jitter * 0.15, (N, 3)), axis=0)
    noise = rng.normal(0, jitter, (N, 3)) + drift - drift.mean(0)
    a = np.radians(tilt_deg) * rng.uniform(-1, 1)
    b = rng.uniform(0, 2 * np.pi)
    ctr = pts.mean(0)
    ys = y + np.tan(a) * ((pts - ctr) @ np.array([np.cos(b), np.sin(b)]))
    out = np.column_stack([pts[:, 0], ys, pts[:, 1]]) + noise
    out = _hooks(out, rng, jitter)
    return out.astype(np.float32)


def _hooks(p, rng, jitter):
    """Small hooks at both ends (2-3 points bent off by a few mm)."""
    p = p.copy()
    for end in (0, -1):
        d = rng.normal(0, 1, 3)
        d /= np.linalg.norm(d)
        k = int(rng.integers(2, 4))
        for i in range(k):
            idx = i if end == 0 else len(p) - 1 - i
            p[idx] += d * 2 * jitter * (k - i) / k
    return p


def noisy_line(a, b, rng: np.random.Generator, jitter: float = 0.0015, n: int | None = None) -> np.ndarray:
    """A hand-drawn straight stroke from a to b (float32 (N, 3))."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    L = float(np.linalg.norm(b - a))
    if n is None:
        n = int(np.clip(L / 0.003, 20, 200))
    t = np.linspace(0, 1, n)
    t = 0.5 - 0.5 * np.cos(np.pi * t)  # slow at both ends
    pts = a + t[:, None] * (b - a)
    drift = np.cumsum(rng.normal(0, jitter * 0.15, (n, 3)), axis=0)
    pts = pts + rng.normal(0, jitter, (n, 3)) + drift - np.linspace(0, 1, n)[:, None] * drift[-1]
    return _hooks(pts, rng, jitter).astype(np.float32)


def noisy_polyline(vertices, rng: np.random.Generator, jitter: float = 0.0015, spacing: float = 0.003) -> np.ndarray:
    """A hand-drawn open polyline through 3-D vertices (e.g. a roof profile)."""
    v = np.asarray(vertices, dtype=np.float64)
    parts = []
    for i in range(len(v) - 1):
        L = float(np.linalg.norm(v[i + 1] - v[i]))
        n = int(np.clip(L / spacing, 8, 200))
        t = np.linspace(0, 1, n, endpoint=(i == len(v) - 2))
        t = 0.5 - 0.5 * np.cos(np.pi * t)
        parts.append(v[i] + t[:, None] * (v[i + 1] - v[i]))
    pts = np.vstack(parts)
    pts = pts + rng.normal(0, jitter, pts.shape)
    return _hooks(pts, rng, jitter).astype(np.float32)


def downward(top_point, height: float, rng: np.random.Generator, tilt_out=None, tilt_deg: float = 0.0,
             jitter: float = 0.0015) -> np.ndarray:
    """A downward stroke from near a top-outline point, `height` down, leaning outward (x, z unit
    `tilt_out`) by tilt_deg."""
    a = np.asarray(top_point, dtype=np.float64) + rng.normal(0, 0.002, 3) * np.array([1, 0, 1])
    o = np.zeros(2) if tilt_out is None else np.asarray(tilt_out, dtype=np.float64)
    dx = o * height * np.tan(np.radians(tilt_deg))
    b = a + np.array([dx[0], -height, dx[1]])
    s = noisy_line(a, b, rng, jitter)
    return s if rng.random() < 0.5 else s[::-1].copy()


def rectangle(rng: np.random.Generator):
    """A random intended rectangle (CCW outline, size 5-60 cm, aspect 1-4, any yaw, near the
    origin)."""
    L = rng.uniform(0.05, 0.6)
    W = max(L / rng.uniform(1.0, 4.0), 0.03)
    yaw = rng.uniform(0, np.pi)
    u = np.array([np.cos(yaw), np.sin(yaw)])
    v = np.array([-u[1], u[0]])
    c = rng.uniform(-0.3, 0.3, 2)
    r = np.array([c + a * L / 2 * u + b * W / 2 * v for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
    return pg.ensure_ccw(r)


def ellipse(rng: np.random.Generator, n: int = 128):
    a = rng.uniform(0.025, 0.3)
    b = a / rng.uniform(1.0, 2.5)
    ang = rng.uniform(0, np.pi)
    c = rng.uniform(-0.3, 0.3, 2)
    t = np.arange(n) * 2 * np.pi / n
    x, y = a * np.cos(t), b * np.sin(t)
    ca, sa = np.cos(ang), np.sin(ang)
    return pg.ensure_ccw(np.stack([ca * x - sa * y, sa * x + ca * y], 1) + c)


def l_shape(rng: np.random.Generator):
    """A random L-shaped outline (6 corners), 8-50 cm."""
    L = rng.uniform(0.08, 0.5)
    W = L * rng.uniform(0.5, 1.0)
    a = rng.uniform(0.35, 0.65)
    b = rng.uniform(0.35, 0.65)
    p = np.array([[0, 0], [L, 0], [L, b * W], [a * L, b * W], [a * L, W], [0, W]]) - np.array([L / 2, W / 2])
    yaw = rng.uniform(0, 2 * np.pi)
    R = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    return pg.ensure_ccw(p @ R.T + rng.uniform(-0.3, 0.3, 2))
