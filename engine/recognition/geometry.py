"""Geometric evidence about a top outline, beside the learned model (numpy + shapely).

The LSTM sees a drawing as a sequence and can be swayed by one rounded corner or a bowed side;
a few explicit fits cannot. For the top stroke (highest mean height, the outline of a mass):

  * plane: flatness and how horizontal its best-fit plane is;
  * closedness: the end-to-start gap (after trimming an overshoot) / path length, and the
    overshoot length;
  * rectangle: area / area of the minimum-area rotated rectangle (shapely), and the outline's
    largest distance from that rectangle's boundary;
  * ellipse: with the ellipse of the enclosed region's second moments, the mean and largest
    deviation of the outline's normalised radius from 1, and the log aspect;
  * k-corner polygons: the Douglas-Peucker tolerance (shapely `simplify`) at which the outline
    becomes a polygon of <= k corners, k = 3, 4, 5, 6, 8 (relative to the outline's size);
  * corners at two arc-length scales (3% and 6% of the perimeter): how many turning peaks above
    35 degrees, the share of all turning in the 4 largest peaks, and the share of the outline
    that is straight;
  * solidity (area / convex hull area).

`outline_features(strokes)` returns GEO_FEATURES floats, or None if there is no usable outline.
`MassArbiter` is the calibrated second opinion for cuboid / cylinder / freeform: a small MLP
(one tanh layer of 24) on these features plus the LSTM's own mass log-ratios, trained by
`train.fit_arbiter` (scipy L-BFGS, deterministic) and stored in recognizer.json.
"""
from __future__ import annotations

import numpy as np
import shapely

from buildingsketch.engine.recognition.features import declutter_stroke

GEO_NAMES = (
    "flatness", "horizontal", "gap", "overshoot", "rect_fill", "rect_dist", "ell_mean", "ell_max",
    "dp3", "dp4", "dp5", "dp6", "dp8", "peaks_s", "top4_s", "straight_s", "peaks_l", "top4_l",
    "straight_l", "solidity", "aspect", "n_strokes",
)
GEO_FEATURES = len(GEO_NAMES)
RING = 128
_DP_TOLS = np.geomspace(0.01, 0.25, 8)  # x the outline's diameter
_DP_POS = np.linspace(0.0, 1.0, len(_DP_TOLS))  # position of a tolerance on that log scale
_DP_K = np.array([3, 4, 5, 6, 8])  # the k of the k-corner fits (features dp3 ... dp8)


_T = np.arange(RING + 1, dtype=np.float64)


def _resample(p: np.ndarray, n: int = RING + 1, seg: np.ndarray | None = None) -> np.ndarray:
    """p (m, 3 or 2) resampled to n points evenly spaced by arc length (n = RING + 1 by
    default; the same numbers as np.linspace / np.interp, in fewer calls). seg: the segment
    lengths, when known."""
    if seg is None:
        D = (p[1:] - p[:-1]).T
        D = D * D
        seg = np.sqrt(D[0] + D[1] + D[2]) if len(D) == 3 else np.sqrt(D[0] + D[1])
    s = np.empty(len(p))
    s[0] = 0.0
    np.cumsum(seg, out=s[1:])
    L = s[-1]
    t = (_T if n == RING + 1 else np.arange(n, dtype=np.float64)) * (L / (n - 1))
    t[-1] = L
    out = np.empty((n, p.shape[1]))
    for k in range(p.shape[1]):
        out[:, k] = np.interp(t, s, p[:, k])
    return out


def top_stroke(strokes: list[np.ndarray]) -> np.ndarray | None:
    cand = [s for s in strokes if len(s) >= 3]
    if not cand:
        return None
    return max(cand, key=lambda s: float(s[:, 1].mean()))


_AR = np.arange(RING)
_NEXT = (_AR + 1) % RING
_SHIFT = {k: ((_AR - k) % RING, (_AR + k) % RING) for k in (4, 8)}
# circular windows of +-k points around every ring point, for the local maxima of the turning
_WINDOW = {k: (_AR[None, :] + np.arange(-k, k + 1)[:, None]) % RING for k in (4, 8)}
_DEG8, _DEG12, _DEG20, _DEG35 = np.radians([8.0, 12.0, 20.0, 35.0])

try:  # np.linalg.eigh's own gufunc: the same numbers without the wrapper's errstate overhead
    from numpy.linalg import _umath_linalg

    def _eigh(a: np.ndarray):
        return _umath_linalg.eigh_lo(a, signature="d->dd")
except ImportError:  # pragma: no cover - a numpy without that module
    _eigh = np.linalg.eigh


def _turning(ring: np.ndarray, k: int) -> np.ndarray:
    """Absolute turning angle (radians) at every point of a closed ring (RING points) over
    +-k points."""
    im, ip = _SHIFT[k]
    a = ring - ring[im]
    b = ring[ip] - ring
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    dot = (a * b).sum(axis=1)
    return np.abs(np.arctan2(cross, dot))


def _peaks(turn: np.ndarray, k: int) -> np.ndarray:
    """Turning at the local maxima (circular window of +-k points) above 12 degrees."""
    mx = turn[_WINDOW[k]].max(axis=0)
    is_pk = (turn >= mx) & (turn > _DEG12)
    is_pk[1:] &= ~is_pk[:-1]  # a plateau counts once
    return turn[is_pk]


def _corner_counts(simp) -> np.ndarray:
    """Corners of each simplified closed ring: vertices where it turns by 20 degrees or more
    (Douglas-Peucker never drops a point it split at, so a vertex may sit mid-side)."""
    coords, gi = shapely.get_coordinates(simp, return_index=True)
    if not len(coords):
        return np.zeros(len(simp), dtype=np.int64)
    # each ring comes closed (its last point repeats its first): the vertices are all points
    # but the last; the side into a ring's first vertex is the one into its closing point
    A = coords[1:] - coords[:-1]
    brk = gi[1:] != gi[:-1]
    last = np.append(brk, True)
    first = np.flatnonzero(np.insert(brk, 0, True))
    prev = np.arange(-1, len(coords) - 1)
    prev[first] = np.flatnonzero(last) - 1
    v = np.flatnonzero(~last)
    a, b, g = A[prev[v]], A[v], gi[v]
    turn = np.abs(np.arctan2(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0], (a * b).sum(axis=1)))
    return np.bincount(g[turn >= _DEG20], minlength=len(simp))


def outline_features(strokes: list[np.ndarray], top: np.ndarray | None = None) -> np.ndarray | None:
    """GEO_FEATURES floats describing the top stroke as an outline (see the module docstring);
    None when there is no stroke of 3+ points with length. `top`: that stroke already
    decluttered and resampled (features.classifier_features(..., keep) gives it), to save time."""
    if top is None or len(top) < 3:
        top = top_stroke(strokes)
        if top is None:
            return None
        p = declutter_stroke(np.asarray(top, dtype=np.float64))  # dense jittery samples: averaged
    else:
        p = np.asarray(top, dtype=np.float64)
    D = (p[1:] - p[:-1]).T
    D = D * D
    seg = np.sqrt(D[0] + D[1] + D[2])
    L = float(seg.sum())
    if L <= 1e-6:
        return None
    q = _resample(p, RING + 1, seg)
    # against jitter: a light [1 2 1] smoothing along the stroke (twice)
    for _ in range(2):
        q[1:-1] = 0.25 * q[:-2] + 0.5 * q[1:-1] + 0.25 * q[2:]
    c = q - q.sum(axis=0) * (1.0 / len(q))
    w3, V3 = _eigh(c.T @ c)  # principal axes (cheaper than an SVD of the points)
    sv = np.sqrt(np.maximum(w3[::-1], 0.0))
    vt = V3[:, ::-1].T
    f = np.zeros(GEO_FEATURES)
    f[0] = sv[2] / max(sv[0], 1e-12)
    f[1] = abs(vt[2, 1])
    f[21] = min(len(strokes), 6) / 6
    uv = c @ vt[:2].T
    # closedness: an overshoot is cut where the last 45% comes back nearest to the start
    d0 = np.sqrt(((uv - uv[0]) ** 2).sum(axis=1))
    lo = int(0.55 * RING)
    j = lo + int(np.argmin(d0[lo:]))
    # (only where it does come back: an open arc has no overshoot to cut)
    over = (RING - j) / RING if d0[j] < min(d0[-1] - 1e-12, 0.15 * L) else 0.0
    ring = uv[:j + 1] if over > 0 else uv
    f[2] = min(float(np.sqrt(((ring[-1] - ring[0]) ** 2).sum()) / L), 1.0)
    f[3] = over
    ring = _resample(np.vstack([ring, ring[:1]]), RING + 1)[:-1]
    diam = float(np.sqrt(sv[0] ** 2 + sv[1] ** 2) / np.sqrt(len(q))) * 2.5 + 1e-12
    x, y = ring[:, 0], ring[:, 1]
    x1, y1 = x[_NEXT], y[_NEXT]
    cr = x * y1 - x1 * y
    A = cr.sum() / 2
    if abs(A) < 1e-3 * diam * diam:  # a line or a stroke folded onto itself: no outline
        f[4:20] = 0.0
        f[8:13] = 1.0
        return f.astype(np.float32)
    # second moments of the enclosed region (shoelace), the ellipse with the same moments
    cx = ((x + x1) * cr).sum() / (6 * A)
    cy = ((y + y1) * cr).sum() / (6 * A)
    sxx = ((x * x + x * x1 + x1 * x1) * cr).sum() / (12 * A) - cx * cx
    syy = ((y * y + y * y1 + y1 * y1) * cr).sum() / (12 * A) - cy * cy
    sxy = ((x * y1 + 2 * x * y + 2 * x1 * y1 + x1 * y) * cr).sum() / (24 * A) - cx * cy
    w, V = _eigh(np.array([[sxx, sxy], [sxy, syy]]))
    ax = 2 * np.sqrt(np.maximum(w, 1e-18))
    loc = (ring - np.array([cx, cy])) @ V / ax[None]
    r = np.sqrt((loc * loc).sum(axis=1))
    f[6] = float(np.abs(r - 1).mean())
    f[7] = float(np.abs(r - 1).max())
    f[20] = float(np.log(ax[1] / max(ax[0], 1e-12)))
    area = abs(A)
    hull = shapely.convex_hull(shapely.linestrings(ring))  # (the hull of the ring's points)
    rr = shapely.minimum_rotated_rectangle(hull)
    f[4] = area / max(shapely.area(rr), 1e-18)
    f[19] = area / max(shapely.area(hull), 1e-18)
    rb = shapely.get_coordinates(rr)[:4]
    if len(rb) == 4:  # largest distance to the rectangle's boundary, in the rectangle's frame
        e1, e2 = rb[1] - rb[0], rb[3] - rb[0]
        l1, l2 = float(np.sqrt(e1 @ e1)), float(np.sqrt(e2 @ e2))
        loc2 = (ring[::2] - rb[0]) @ np.stack([e1 / max(l1, 1e-12), e2 / max(l2, 1e-12)], 1)
        dx = np.minimum(np.abs(loc2[:, 0]), np.abs(loc2[:, 0] - l1))
        dy = np.minimum(np.abs(loc2[:, 1]), np.abs(loc2[:, 1] - l2))
        f[5] = float(np.minimum(dx, dy).max()) / diam
    else:
        f[5] = 1.0
    # k-corner fits: the smallest Douglas-Peucker tolerance that leaves <= k corners (the ring
    # starts at its sharpest turn: Douglas-Peucker keeps the first point, which must not add a
    # corner in the middle of a side)
    turn_s = _turning(ring, 4)
    rot = (_AR + int(np.argmax(turn_s))) % RING
    ring, turn_s = ring[rot], turn_s[rot]
    line = shapely.linestrings(np.vstack([ring, ring[:1]]))
    simp = shapely.simplify(np.full(len(_DP_TOLS), line, dtype=object), _DP_TOLS * diam, preserve_topology=False)
    counts = _corner_counts(simp)
    ok = counts[None, :] <= _DP_K[:, None]  # (k, tolerance)
    f[8:13] = np.where(ok.any(axis=1), _DP_POS[ok.argmax(axis=1)], 1.0)
    # corners from the turning at two arc-length scales (about 3% and 6% of the perimeter)
    for col, k in ((13, 4), (16, 8)):
        turn = turn_s if k == 4 else _turning(ring, k)
        pk = np.sort(_peaks(turn, k))
        tot = float(turn.sum()) / (2 * k)  # a corner's turning is spread over ~2k points
        f[col] = float((pk > _DEG35).sum()) / 8
        f[col + 1] = float(pk[-4:].sum() / max(tot, 1e-9)) if len(pk) else 0.0
        f[col + 2] = float((turn < _DEG8).mean())
    return f.astype(np.float32)


class MassArbiter:
    """Second opinion among the mass types: a small MLP (tanh hidden layer) over
    x = [(geo - mean) / std, log(p_lstm(mass_i) / p_lstm(masses))], softmax over `classes`."""

    def __init__(self, meta: dict):
        self.classes = tuple(meta["classes"])
        self.mean = np.asarray(meta["mean"], np.float64)
        self.std = np.asarray(meta["std"], np.float64)
        self.W1 = np.asarray(meta["W1"], np.float64)
        self.b1 = np.asarray(meta["b1"], np.float64)
        self.W2 = np.asarray(meta["W2"], np.float64)
        self.b2 = np.asarray(meta["b2"], np.float64)

    @staticmethod
    def inputs(geo: np.ndarray, p_mass: np.ndarray) -> np.ndarray:
        pm = np.maximum(np.asarray(p_mass, np.float64), 1e-6)
        return np.concatenate([np.asarray(geo, np.float64), np.log(pm / pm.sum())])

    def probs(self, x: np.ndarray) -> np.ndarray:
        h = np.tanh(((x - self.mean) / self.std) @ self.W1 + self.b1)
        z = h @ self.W2 + self.b2
        e = np.exp(z - z.max())
        return e / e.sum()
