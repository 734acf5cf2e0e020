"""The stroke processing pipeline (the Sketch API paper §5.1): raw samples -> Stroke.points.

Stages, in order, each on or off and parameterised (set a stage to None/False to turn it off):
  1. dedupe     — drop consecutive duplicate samples (always on; harmless)
  2. resample   — even arc-length spacing in metres (default 0.004: 4 mm, like BuildingSketch's 5 mm)
  3. simplify   — "douglas_peucker" with `simplify_tolerance` metres (default off)
  4. smooth     — "catmull_rom" (centripetal) with `smooth_samples` points per segment (default off)
  5. project    — "plane" (onto `plane`: {"point", "normal"}) or "fit_plane" (least squares) (default off)

The defaults keep a stroke faithful: recognition and generation read `Stroke.points`, and the
corners they look for must survive. The unfiltered samples stay in `Stroke.raw`.

Times follow the points: every output point gets the time interpolated at its arc length.

`scribble_info()` recognises the scribble gesture (stroke-language.md): a dense back-and-forth
stroke, 4+ reversals along its main axis within a small area, whose strokes retrace each other.
All functions are pure numpy and deterministic.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from buildingsketch.engine.input.projection import Plane, fit_plane, project_onto_plane

STAGES = ("resample", "simplify", "smooth", "project")
DEFAULTS: dict[str, Any] = {
    "resample": 0.004,
    "simplify": None,
    "simplify_tolerance": 0.002,
    "smooth": None,
    "smooth_samples": 4,
    "project": None,
    "plane": None,
}
SIMPLIFY_MODES = ("douglas_peucker",)
SMOOTH_MODES = ("catmull_rom",)
PROJECT_MODES = ("plane", "fit_plane")


def _as(points, times=None) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    t = np.arange(len(p), dtype=np.float64) if times is None else np.asarray(times, dtype=np.float64).reshape(-1)
    if len(t) != len(p):
        raise ValueError(f"{len(p)} points but {len(t)} times")
    return p, t


def arc_length(points) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) == 0:
        return np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])


def path_length(points) -> float:
    s = arc_length(points)
    return float(s[-1]) if len(s) else 0.0


def dedupe(points, times=None, eps: float = 1e-7) -> tuple[np.ndarray, np.ndarray]:
    """Drop samples closer than `eps` to the previous kept one (a held-still hand, a mouse that
    reports the same pixel); the last sample is always kept."""
    p, t = _as(points, times)
    if len(p) < 2:
        return p.copy(), t.copy()
    keep = [0]
    for i in range(1, len(p)):
        if np.linalg.norm(p[i] - p[keep[-1]]) > eps:
            keep.append(i)
    if keep[-1] != len(p) - 1:  # the end is where the user let go: keep it, not its near twin
        if len(keep) > 1:
            keep[-1] = len(p) - 1
        else:
            keep.append(len(p) - 1)
    idx = np.array(keep)
    return p[idx], t[idx]


def resample(points, times=None, spacing: float = 0.004) -> tuple[np.ndarray, np.ndarray]:
    """Points every `spacing` metres of arc length, first and last kept exactly."""
    p, t = _as(points, times)
    if spacing is None or spacing <= 0 or len(p) < 2:
        return p.copy(), t.copy()
    s = arc_length(p)
    total = s[-1]
    if total <= spacing:
        return p[[0, -1]].copy(), t[[0, -1]].copy()
    n = int(np.floor(total / spacing))
    targets = np.arange(n + 1) * spacing
    if total - targets[-1] > 1e-9:
        targets = np.append(targets, total)
    # strictly increasing arc lengths for interp (dedupe removed zero-length steps)
    out = np.stack([np.interp(targets, s, p[:, k]) for k in range(3)], axis=1)
    tout = np.interp(targets, s, t)
    out[-1], tout[-1] = p[-1], t[-1]  # exactly where and when the stroke ended
    return out, tout


def douglas_peucker_indices(points, tolerance: float) -> np.ndarray:
    """Indices of the points Douglas–Peucker keeps (3D, iterative)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = len(p)
    if n <= 2:
        return np.arange(n)
    keep = np.zeros(n, dtype=bool)
    keep[0] = keep[-1] = True
    stack = [(0, n - 1)]
    while stack:
        a, b = stack.pop()
        if b <= a + 1:
            continue
        seg = p[b] - p[a]
        L = np.linalg.norm(seg)
        mid = p[a + 1:b] - p[a]
        if L < 1e-12:
            d = np.linalg.norm(mid, axis=1)
        else:
            d = np.linalg.norm(np.cross(mid, seg / L), axis=1)
        i = int(np.argmax(d))
        if d[i] > tolerance:
            k = a + 1 + i
            keep[k] = True
            stack.append((a, k))
            stack.append((k, b))
    return np.flatnonzero(keep)


def douglas_peucker(points, times=None, tolerance: float = 0.002) -> tuple[np.ndarray, np.ndarray]:
    p, t = _as(points, times)
    idx = douglas_peucker_indices(p, tolerance)
    return p[idx], t[idx]


def catmull_rom(points, times=None, samples: int = 4, alpha: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Centripetal Catmull–Rom spline through every point, `samples` points per segment (the
    control points themselves included, so nothing the user drew is moved)."""
    p, t = _as(points, times)
    n = len(p)
    if n < 3 or samples <= 1:
        return p.copy(), t.copy()
    ext = np.vstack([2 * p[0] - p[1], p, 2 * p[-1] - p[-2]])
    out, tout = [], []
    u = np.arange(samples) / samples
    for i in range(n - 1):
        p0, p1, p2, p3 = ext[i], ext[i + 1], ext[i + 2], ext[i + 3]
        t0 = 0.0
        t1 = t0 + max(np.linalg.norm(p1 - p0) ** alpha, 1e-9)
        t2 = t1 + max(np.linalg.norm(p2 - p1) ** alpha, 1e-9)
        t3 = t2 + max(np.linalg.norm(p3 - p2) ** alpha, 1e-9)
        tt = (t1 + u * (t2 - t1))[:, None]
        a1 = (t1 - tt) / (t1 - t0) * p0 + (tt - t0) / (t1 - t0) * p1
        a2 = (t2 - tt) / (t2 - t1) * p1 + (tt - t1) / (t2 - t1) * p2
        a3 = (t3 - tt) / (t3 - t2) * p2 + (tt - t2) / (t3 - t2) * p3
        b1 = (t2 - tt) / (t2 - t0) * a1 + (tt - t0) / (t2 - t0) * a2
        b2 = (t3 - tt) / (t3 - t1) * a2 + (tt - t1) / (t3 - t1) * a3
        c = (t2 - tt) / (t2 - t1) * b1 + (tt - t1) / (t2 - t1) * b2
        out.append(c)
        tout.append(t[i] + u * (t[i + 1] - t[i]))
    out.append(p[-1:])
    tout.append(t[-1:])
    return np.vstack(out), np.concatenate(tout)


def _plane(spec) -> Plane | None:
    if spec is None or isinstance(spec, Plane):
        return spec
    if isinstance(spec, dict):
        return Plane(spec.get("point", (0.0, 0.0, 0.0)), spec.get("normal", (0.0, 1.0, 0.0)))
    raise ValueError(f"plane must be a Plane or {{'point': [...], 'normal': [...]}}, not {spec!r}")


def project(points, times=None, mode: str = "plane", plane=None) -> tuple[np.ndarray, np.ndarray]:
    p, t = _as(points, times)
    if mode == "fit_plane":
        pl = fit_plane(p)
    elif mode == "plane":
        pl = _plane(plane)
        if pl is None:
            raise ValueError("project='plane' needs a plane")
    else:
        raise ValueError(f"unknown projection mode {mode!r}; modes: {', '.join(PROJECT_MODES)}")
    return project_onto_plane(p, pl), t


class Pipeline:
    """A configurable stroke pipeline: `Pipeline(**settings)`, `configure(...)`, `process(...)`."""

    def __init__(self, **settings):
        self.settings: dict[str, Any] = dict(DEFAULTS)
        self.configure(**settings)

    def configure(self, **settings) -> "Pipeline":
        unknown = set(settings) - set(DEFAULTS)
        if unknown:
            raise ValueError(f"unknown pipeline setting(s) {', '.join(sorted(unknown))}; known: {', '.join(DEFAULTS)}")
        new = {**self.settings, **settings}
        for key in STAGES:
            if new[key] is False:
                new[key] = None
        if new["resample"] is not None:
            new["resample"] = float(new["resample"])
            if not (new["resample"] > 0):
                raise ValueError("resample spacing must be > 0 metres (or None to turn it off)")
        if new["simplify"] not in (None, *SIMPLIFY_MODES):
            raise ValueError(f"unknown simplify mode {new['simplify']!r}; modes: {', '.join(SIMPLIFY_MODES)}")
        if new["smooth"] not in (None, *SMOOTH_MODES):
            raise ValueError(f"unknown smooth mode {new['smooth']!r}; modes: {', '.join(SMOOTH_MODES)}")
        if new["project"] not in (None, *PROJECT_MODES):
            raise ValueError(f"unknown projection mode {new['project']!r}; modes: {', '.join(PROJECT_MODES)}")
        if new["project"] == "plane" and new["plane"] is None:
            raise ValueError("project='plane' needs plane={'point': [...], 'normal': [...]}")
        _plane(new["plane"])  # validates
        self.settings = new
        return self

    @property
    def enabled(self) -> tuple[str, ...]:
        return tuple(k for k in STAGES if self.settings[k] is not None)

    def process(self, points, times=None) -> tuple[np.ndarray, np.ndarray]:
        cfg = self.settings
        p, t = dedupe(points, times)
        if cfg["resample"] is not None:
            p, t = resample(p, t, cfg["resample"])
        if cfg["simplify"] == "douglas_peucker":
            p, t = douglas_peucker(p, t, float(cfg["simplify_tolerance"]))
        if cfg["smooth"] == "catmull_rom":
            p, t = catmull_rom(p, t, int(cfg["smooth_samples"]))
        if cfg["project"] is not None:
            p, t = project(p, t, cfg["project"], cfg["plane"])
        return p, t

    __call__ = process


# -- the scribble gesture ----------------------------------------------------------------------
SCRIBBLE_DEFAULTS = {"min_reversals": 4, "max_size": 0.25, "min_density": 3.0, "max_spread": 0.7,
                     "reversal_fraction": 0.25}


@dataclass
class ScribbleInfo:
    reversals: int
    size: float  # bounding-box diagonal, metres
    density: float  # path length / main-axis extent
    spread: float  # second-axis extent / main-axis extent
    box: tuple[np.ndarray, np.ndarray]  # axis-aligned bounds (min, max)

    def is_scribble(self, params: dict | None = None) -> bool:
        q = {**SCRIBBLE_DEFAULTS, **(params or {})}
        return (self.reversals >= q["min_reversals"] and self.size <= q["max_size"]
                and self.density >= q["min_density"] and self.spread <= q["max_spread"])


def count_reversals(x, min_travel: float) -> int:
    """Direction reversals of a 1D signal, each counted once it has gone back `min_travel`."""
    x = np.asarray(x, dtype=np.float64)
    if len(x) < 3:
        return 0
    reversals, direction = 0, 0
    lo = hi = x[0]
    for v in x[1:]:
        if direction >= 0:
            if v > hi:
                hi = v
            if hi - v >= min_travel:
                if direction > 0:
                    reversals += 1
                direction, lo = -1, v
                continue
        if direction <= 0:
            if v < lo:
                lo = v
            if v - lo >= min_travel:
                if direction < 0:
                    reversals += 1
                direction, hi = 1, v
    return reversals


def scribble_info(points, params: dict | None = None) -> ScribbleInfo | None:
    q = {**SCRIBBLE_DEFAULTS, **(params or {})}
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) < 8:
        return None
    c = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - c, full_matrices=False)
    u = (p - c) @ vt[0]
    w = (p - c) @ vt[1]
    extent = float(u.max() - u.min())
    if extent < 1e-6:
        return None
    rev = count_reversals(u, q["reversal_fraction"] * extent)
    return ScribbleInfo(reversals=rev, size=float(np.linalg.norm(p.max(axis=0) - p.min(axis=0))),
                        density=path_length(p) / extent, spread=float(w.max() - w.min()) / extent,
                        box=(p.min(axis=0), p.max(axis=0)))


def is_scribble(points, params: dict | None = None) -> bool:
    info = scribble_info(points, params)
    return info is not None and info.is_scribble(params)
