"""Geometric evidence about a top outline, beside the learned model (numpy + shapely).

The LSTM sees a drawing as a sequence and can be swayed by one rounded corner or a bowed side;
a few explicit fits cannot. For the top outline (`features.outline_index`: the highest of the
flat strokes):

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
  * solidity (area / convex hull area);
  * the size (log of the outline's diameter in metres) and the ellipse deviations again on a
    coarse outline (8 circular [1 2 1] smoothings), where a small drawing's jitter is gone.

`outline_features(strokes)` returns GEO_FEATURES floats, or None if there is no usable outline.
`MassArbiter` is the calibrated second opinion for cuboid / cylinder / freeform: a small MLP
(one tanh layer of 24) on these features plus the LSTM's own mass log-ratios, trained by
`train.fit_arbiter` (scipy L-BFGS, deterministic) and stored in recognizer.json.
"""
from __future__ import annotations

import numpy as np
import shapely

from buildingsketch.engine.recognition.features import _interp, declutter_stroke, outline_index

GEO_NAMES = (
    "flatness", "horizontal", "gap", "overshoot", "rect_fill", "rect_dist", "ell_mean", "ell_max",
    "dp3", "dp4", "dp5", "dp6", "dp8", "peaks_s", "top4_s", "straight_s", "peaks_l", "top4_l",
    "straight_l", "solidity", "aspect", "n_strokes", "log_size", "ell_mean_c", "ell_max_c",
)
GEO_FEATURES = len(GEO_NAMES)
RING = 128
OVER_FOLLOW = 0.05  # an overshoot stays within 5% of the path length of the stroke's start
_DP_TOLS = np.geomspace(0.01, 0.25, 8)  # x the outline's diameter
_DP_POS = np.linspace(0.0, 1.0, len(_DP_TOLS))  # position of a tolerance on that log scale
_DP_K = np.array([3, 4, 5, 6, 8])  # the k of the k-corner fits (features dp3 ... dp8)


_T = np.arange(RING + 1, dtype=np.float64)


def _resample(P: np.ndarray, n: int = RING + 1, seg: np.ndarray | None = None) -> np.ndarray:
    """P (d, m): a polyline as coordinate rows, resampled to n points evenly spaced by arc
    length (d, n) (n = RING + 1 by default; the numbers of np.linspace / np.interp in fewer
    calls). seg: the segment lengths, when known. (This module works on coordinate rows: numpy
    is several times faster on 1-D rows than on the columns of an (m, 2) or (m, 3) array.)"""
    if seg is None:
        D = P[:, 1:] - P[:, :-1]
        D = D * D
        seg = np.sqrt(D.sum(axis=0))
    s = np.empty(P.shape[1])
    s[0] = 0.0
    np.add.accumulate(seg, out=s[1:])
    L = s[-1]
    t = (_T if n == RING + 1 else np.arange(n, dtype=np.float64)) * (L / (n - 1))
    t[-1] = L
    out = np.empty((len(P), n))
    for k in range(len(P)):
        out[k] = _interp(t, s, P[k])
    return out


def top_stroke(strokes: list[np.ndarray]) -> np.ndarray | None:
    cand = [np.asarray(s, dtype=np.float64) for s in strokes if len(s) >= 3]
    if not cand:
        return None
    rows = [np.ascontiguousarray(s.T) for s in cand]
    ext = [r.max(axis=1) - r.min(axis=1) for r in rows]
    return cand[outline_index([float(r[1].mean()) for r in rows], [max(e[0], e[2]) for e in ext],
                              [e[1] for e in ext])]


_AR = np.arange(RING)
_NEXT = (_AR + 1) % RING
# the two arc-length scales of the turning: +-4 and +-8 points (~3% and ~6% of the perimeter);
# neighbours behind / ahead, and each point's circular window of +-k for the local maxima
_SCALES = (4, 8)
_SHIFT = {k: ((_AR - k) % RING, (_AR + k) % RING) for k in _SCALES}
_WINDOW = {k: (_AR[None, :] + np.arange(-k, k + 1)[:, None]) % RING for k in _SCALES}
_DEG8, _DEG12, _DEG20, _DEG35 = np.radians([8.0, 12.0, 20.0, 35.0])


def _circular_smoother(n: int, passes: int) -> np.ndarray:
    """(n, n) matrix of `passes` circular [1 2 1] / 4 smoothings (one matmul instead of many)."""
    S = np.eye(n)
    K = 0.5 * np.eye(n) + 0.25 * (np.roll(np.eye(n), 1, axis=1) + np.roll(np.eye(n), -1, axis=1))
    for _ in range(passes):
        S = K @ S
    return S


# coarse outline: 8 passes (a Gaussian of ~2 points, ~1.6% of the perimeter), which irons out a
# hand's jitter and tremor on a small drawing but keeps a polygon's corners (features ell_*_c);
# transposed, for ring rows (2, RING) @ _COARSE_T
_COARSE_T = np.ascontiguousarray(_circular_smoother(RING, 8).T)

try:  # np.linalg.eigh's own gufunc: the same numbers without the wrapper's errstate overhead
    from numpy.linalg import _umath_linalg

    def _eigh(a: np.ndarray):
        return _umath_linalg.eigh_lo(a, signature="d->dd")
except ImportError:  # pragma: no cover - a numpy without that module
    _eigh = np.linalg.eigh


def _turning(x: np.ndarray, y: np.ndarray, k: int) -> np.ndarray:
    """Absolute turning angle (radians) at every point of a closed ring (RING points) over
    +-k points."""
    im, ip = _SHIFT[k]
    ax, ay = x - x[im], y - y[im]
    bx, by = x[ip] - x, y[ip] - y
    return np.abs(np.arctan2(ax * by - ay * bx, ax * bx + ay * by))


def _peaks(turn: np.ndarray, k: int) -> np.ndarray:
    """Turning at the local maxima (circular window of +-k points) above 12 degrees."""
    is_pk = (turn >= turn[_WINDOW[k]].max(axis=0)) & (turn > _DEG12)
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
    C = np.ascontiguousarray(coords.T)
    dx, dy = C[0, 1:] - C[0, :-1], C[1, 1:] - C[1, :-1]
    last = np.empty(len(gi), bool)
    last[-1] = True
    np.not_equal(gi[1:], gi[:-1], out=last[:-1])
    first = np.empty(len(gi), bool)
    first[0] = True
    first[1:] = last[:-1]
    first = np.flatnonzero(first)
    prev = np.arange(-1, len(gi) - 1)
    prev[first] = np.flatnonzero(last) - 1
    v = np.flatnonzero(~last)
    pv = prev[v]
    ax, ay, bx, by = dx[pv], dy[pv], dx[v], dy[v]
    turn = np.abs(np.arctan2(ax * by - ay * bx, ax * bx + ay * by))
    return np.bincount(gi[v][turn >= _DEG20], minlength=len(simp))


def outline_features(strokes: list[np.ndarray], top: np.ndarray | None = None) -> np.ndarray | None:
    """GEO_FEATURES floats describing the top stroke as an outline (see the module docstring);
    None when there is no stroke of 3+ points with length. `top`: that stroke already
    decluttered and resampled (features.classifier_features(..., keep) gives it), to save time."""
    if top is None or len(top) < 3:
        top = top_stroke(strokes)
        if top is None:
            return None
        top = declutter_stroke(top)  # dense jittery samples: averaged
    P = np.ascontiguousarray(np.asarray(top, dtype=np.float64).T)  # coordinate rows (3, n)
    D = P[:, 1:] - P[:, :-1]
    D *= D
    seg = np.sqrt(D[0] + D[1] + D[2])
    L = float(seg.sum())
    if L <= 1e-6:
        return None
    Q = _resample(P, RING + 1, seg)
    # against jitter: a light [1 2 1] smoothing along the stroke (twice)
    for _ in range(2):
        Q[:, 1:-1] = 0.25 * Q[:, :-2] + 0.5 * Q[:, 1:-1] + 0.25 * Q[:, 2:]
    c = Q - Q.sum(axis=1)[:, None] * (1.0 / (RING + 1))
    w3, V3 = _eigh(c @ c.T)  # principal axes (cheaper than an SVD of the points)
    sv = np.sqrt(np.maximum(w3[::-1], 0.0))
    vt = V3[:, ::-1].T
    f = np.zeros(GEO_FEATURES)
    f[0] = sv[2] / max(sv[0], 1e-12)
    f[1] = abs(vt[2, 1])
    f[21] = min(len(strokes), 6) / 6
    u, v = vt[:2] @ c  # the outline in its own plane
    # closedness: an overshoot is cut where the last 45% comes back nearest to the start
    d0 = np.sqrt((u - u[0]) ** 2 + (v - v[0]) ** 2)
    lo = int(0.55 * RING)
    j = lo + int(np.argmin(d0[lo:]))
    # (only where it does come back: an open arc has no overshoot to cut)
    over = (RING - j) / RING if d0[j] < min(d0[-1] - 1e-12, 0.15 * L) else 0.0
    if over > 0:
        # and only where the part after it runs back over the start of the stroke: an H or a
        # dumbbell drawn from its waist comes back near its start half-way, with no overshoot
        m = RING + 1 - j
        hu, hv = u[:m + 8], v[:m + 8]
        gap2 = (u[j:, None] - hu[None]) ** 2 + (v[j:, None] - hv[None]) ** 2
        if float(gap2.min(axis=1).max()) > (OVER_FOLLOW * L) ** 2:
            over = 0.0
    end = j if over > 0 else RING
    f[2] = min(float(d0[end]) / L, 1.0)
    f[3] = over
    loop = np.empty((2, end + 2))  # the outline, closed
    loop[0, :-1], loop[1, :-1] = u[:end + 1], v[:end + 1]
    loop[:, -1] = loop[:, 0]
    ring = _resample(loop, RING + 1)[:, :-1]
    x, y = ring
    diam = float(np.sqrt(sv[0] ** 2 + sv[1] ** 2) / np.sqrt(RING + 1)) * 2.5 + 1e-12
    # the drawing's size in metres: jitter, tremor and hooks weigh more on a small drawing
    f[22] = float(np.log(max(diam, 1e-3)))
    x1, y1 = x[_NEXT], y[_NEXT]
    cr = x * y1 - x1 * y
    A = float(cr.sum()) / 2
    if abs(A) < 1e-3 * diam * diam:  # a line or a stroke folded onto itself: no outline
        f[4:20] = 0.0
        f[8:13] = 1.0
        return f.astype(np.float32)
    # centroid and second moments of the enclosed region (shoelace, per edge u -> u1:
    # sum cr (u + u1) / 6A and sum cr (u u' + u1 u1' + (u + u1)(u + u1)') / 24A), and the
    # ellipse with the same moments
    sx, sy = x + x1, y + y1
    cx, cy = float(cr @ sx) / (6 * A), float(cr @ sy) / (6 * A)
    sxx = float(cr @ (x * x + x1 * x1 + sx * sx)) / (24 * A) - cx * cx
    syy = float(cr @ (y * y + y1 * y1 + sy * sy)) / (24 * A) - cy * cy
    sxy = float(cr @ (x * y + x1 * y1 + sx * sy)) / (24 * A) - cx * cy
    w, V = _eigh(np.array([[sxx, sxy], [sxy, syy]]))
    ax = 2 * np.sqrt(np.maximum(w, 1e-18))
    # the normalised radius of the outline and of its coarse version (columns 0 / 1)
    cen = np.array([[cx], [cy]])
    M = V.T / ax[:, None]
    lx, ly = M @ np.concatenate([ring, ring @ _COARSE_T], axis=1) - M @ cen
    dev = np.abs(np.sqrt(lx * lx + ly * ly) - 1).reshape(2, RING)
    f[[6, 23]] = dev.sum(axis=1) * (1.0 / RING)
    f[[7, 24]] = dev.max(axis=1)
    f[20] = float(np.log(ax[1] / max(ax[0], 1e-12)))
    area = abs(A)
    # k-corner fits (below) start the ring at its sharpest turn: Douglas-Peucker keeps the first
    # point, which must not add a corner in the middle of a side
    turn4 = _turning(x, y, 4)
    rot = (_AR + int(turn4.argmax())) % RING
    x, y, turn4 = x[rot], y[rot], turn4[rot]
    closed = np.empty((RING + 1, 2))
    closed[:-1, 0], closed[:-1, 1] = x, y
    closed[-1] = closed[0]
    line = shapely.linestrings(closed)
    hull = shapely.convex_hull(line)  # (the hull of the ring's points)
    ha = shapely.area(hull)
    f[19] = area / max(ha, 1e-18)
    rr = shapely.minimum_rotated_rectangle(hull)
    # (the rectangle holds the hull; GEOS can return a degenerate one for a thin triangle)
    f[4] = min(area / max(shapely.area(rr), ha, 1e-18), 1.0)
    rb = shapely.get_coordinates(rr)[:4]
    if len(rb) == 4:  # largest distance to the rectangle's boundary, in the rectangle's frame
        E = rb[[1, 3]] - rb[0]  # the rectangle's sides (rows)
        ln = np.sqrt((E * E).sum(axis=1))
        l0, l1 = (E / np.maximum(ln, 1e-12)[:, None]) @ (ring[:, ::2] - rb[0][:, None])
        dx = np.minimum(np.abs(l0), np.abs(l0 - ln[0]))
        dy = np.minimum(np.abs(l1), np.abs(l1 - ln[1]))
        f[5] = float(np.minimum(dx, dy).max()) / diam
    else:
        f[5] = 1.0
    simp = shapely.simplify(np.full(len(_DP_TOLS), line, dtype=object), _DP_TOLS * diam, preserve_topology=False)
    counts = _corner_counts(simp)
    ok = counts[None, :] <= _DP_K[:, None]  # (k, tolerance)
    f[8:13] = np.where(ok.any(axis=1), _DP_POS[ok.argmax(axis=1)], 1.0)
    # corners from the turning at two arc-length scales (about 3% and 6% of the perimeter)
    for col, k in ((13, 4), (16, 8)):
        turn = turn4 if k == 4 else _turning(x, y, k)
        pk = _peaks(turn, k)
        pk.sort()
        tot = float(turn.sum()) / (2 * k)  # a corner's turning is spread over ~2k points
        f[col] = float((pk > _DEG35).sum()) / 8
        f[col + 1] = float(pk[-4:].sum() / max(tot, 1e-9)) if len(pk) else 0.0
        f[col + 2] = float(np.count_nonzero(turn < _DEG8)) / RING
    return f.astype(np.float32)


class MassArbiter:
    """Second opinion among the mass types: a small MLP (tanh hidden layer) over
    x = [(geo - mean) / std, log(p_lstm(mass_i) / p_lstm(masses))], softmax over `classes` after
    adding `log_prior` (a fixed bonus for the simpler types, not fitted: train.ARBITER_PRIOR)."""

    def __init__(self, meta: dict):
        self.classes = tuple(meta["classes"])
        self.mean = np.asarray(meta["mean"], np.float64)
        self.std = np.asarray(meta["std"], np.float64)
        self.W1 = np.asarray(meta["W1"], np.float64)
        self.b1 = np.asarray(meta["b1"], np.float64)
        self.W2 = np.asarray(meta["W2"], np.float64)
        self.b2 = np.asarray(meta["b2"], np.float64)
        # "when in doubt, the simpler type" (the stroke language): a log-odds bonus per class
        self.log_prior = np.asarray(meta.get("log_prior", [0.0] * len(self.classes)), np.float64)

    @staticmethod
    def inputs(geo: np.ndarray, p_mass: np.ndarray) -> np.ndarray:
        pm = np.maximum(np.asarray(p_mass, np.float64), 1e-6)
        return np.concatenate([np.asarray(geo, np.float64), np.log(pm / pm.sum())])

    def probs(self, x: np.ndarray) -> np.ndarray:
        h = np.tanh(((x - self.mean) / self.std) @ self.W1 + self.b1)
        z = h @ self.W2 + self.b2 + self.log_prior
        e = np.exp(z - z.max())
        return e / e.sum()
