"""A non-learned corner finder in the style of ShortStraw / IStraw (Wolin et al. 2008, Xiong &
LaViola 2009), extended to 3-D and to line-versus-curve labelling.

1. Resample the stroke at equal arc-length spacing (about 1/150 of its length).
2. Straw at each resampled point: the chord |p[i+w] - p[i-w]|. Corners are local minima of the
   straw below 0.92 x median (plus IStraw's turning-angle test for sharp corners).
3. Merge corners that are too close; drop those whose two neighbouring runs are collinear.
4. Every run between corners (smoothed, corner zones trimmed) is a line if its RMS distance from
   its chord is below 4.5% of the chord's length, otherwise a curve.
5. Points within min(2.5% of the stroke length, 0.3 x the shorter neighbouring run) of a corner
   are corner points (the same convention the freeform template's ground truth uses).
"""
from __future__ import annotations

import numpy as np

CORNER, LINE, CURVE = 0, 1, 2


LINE_RMS = 0.045


def _smooth(q: np.ndarray, sigma: float) -> np.ndarray:
    r = int(3 * sigma)
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= k.sum()
    pad = np.concatenate([np.repeat(q[:1], r, 0), q, np.repeat(q[-1:], r, 0)])
    return np.stack([np.convolve(pad[:, j], k, mode="valid") for j in range(3)], 1)


def _resample(p: np.ndarray, n: int):
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, s[-1], n)
    q = np.stack([np.interp(t, s, p[:, k]) for k in range(3)], 1)
    return q, t, s


def segment(points, n_resample: int = 150, w: int = 3) -> np.ndarray:
    """Per-point labels int8 (N,): 0 corner, 1 line, 2 curve."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {p.shape}")
    n = len(p)
    if n == 0:
        return np.zeros(0, dtype=np.int8)
    ok = np.isfinite(p).all(axis=1)
    if not ok.all():
        out = np.full(n, LINE, dtype=np.int8)
        if ok.sum() >= 2:
            out[ok] = segment(p[ok], n_resample, w)
        return out
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    L = seg.sum()
    if n < 3 or L < 1e-6:
        return np.full(n, LINE, dtype=np.int8)
    q, t, s = _resample(p, n_resample)
    m = len(q)
    q = _smooth(q, 1.5)
    idx = np.arange(m)
    lo = np.clip(idx - w, 0, m - 1)
    hi = np.clip(idx + w, 0, m - 1)
    straw = np.linalg.norm(q[hi] - q[lo], axis=1)
    full = 2 * w * (L / (m - 1))
    straw[:w] = full
    straw[-w:] = full
    thr = 0.92 * np.median(straw)
    # turning angle at a wider scale (IStraw)
    W = 2 * w
    a = q[np.clip(idx - W, 0, m - 1)] - q
    b = q[np.clip(idx + W, 0, m - 1)] - q
    cosang = np.sum(a * b, 1) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-12)
    corners = []
    i = w
    while i < m - w:
        if straw[i] < thr or (cosang[i] > -0.55 and straw[i] < 0.97 * full):
            j = i
            best = i
            while j < m - w and (straw[j] < thr or (cosang[j] > -0.55 and straw[j] < 0.97 * full)):
                if straw[j] < straw[best]:
                    best = j
                j += 1
            corners.append(best)
            i = j
        else:
            i += 1
    # closed loop: a corner at the seam shows up at both ends; check the seam explicitly
    closed = np.linalg.norm(q[-1] - q[0]) < 0.08 * L
    if closed:
        k = 4
        qa = q[min(k * 2, m - 1)] - q[0]
        qb = q[max(m - 1 - k * 2, 0)] - q[-1]
        c = np.dot(qa, qb) / max(np.linalg.norm(qa) * np.linalg.norm(qb), 1e-12)
        if c > -0.6:
            corners = [0] + corners + [m - 1]
    # merge close corners, drop collinear ones
    corners = sorted(set(corners))
    merged = []
    for c in corners:
        if merged and c - merged[-1] < 2 * w:
            if straw[c] < straw[merged[-1]]:
                merged[-1] = c
        else:
            merged.append(c)
    ends = [0] + merged + [m - 1]
    keep = []
    for k in range(1, len(ends) - 1):
        a, c, b = q[ends[k - 1]], q[ends[k]], q[ends[k + 1]]
        v1, v2 = c - a, b - c
        cs = np.dot(v1, v2) / max(np.linalg.norm(v1) * np.linalg.norm(v2), 1e-12)
        if cs < 0.97 or ends[k] in (0, m - 1):
            keep.append(ends[k])
    corners = sorted(set(keep))
    # labels on the resampled stroke
    bounds = sorted(set([0] + corners + [m - 1]))
    labr = np.full(m, LINE, dtype=np.int8)
    for a, b in zip(bounds[:-1], bounds[1:]):
        if b - a < 2:
            continue
        run = q[a:b + 1]
        chord = np.linalg.norm(run[-1] - run[0])
        if chord < 1e-9:
            labr[a:b + 1] = CURVE
            continue
        # trim the corner zones, then RMS distance from the chord (robust to jitter)
        k = max(1, (b - a) // 6)
        core = run[k:len(run) - k] if len(run) > 2 * k + 2 else run
        u = (core[-1] - core[0]) / max(np.linalg.norm(core[-1] - core[0]), 1e-12)
        off = core - core[0]
        dev = np.sqrt(np.mean(np.sum((off - np.outer(off @ u, u)) ** 2, axis=1)))
        is_line = dev < LINE_RMS * max(np.linalg.norm(core[-1] - core[0]), 1e-12)
        labr[a:b + 1] = LINE if is_line else CURVE
    # back to the original points
    labels = labr[np.clip(np.round(s / max(L, 1e-12) * (m - 1)).astype(int), 0, m - 1)]
    # corner neighbourhoods in arc length
    cs = t[corners]
    seg_runs = np.diff(np.asarray(sorted(set([0.0] + list(cs) + [L]))))
    for k, c in enumerate(cs):
        before = c - (cs[k - 1] if k > 0 else (cs[-1] - L if closed else 0.0))
        after = (cs[k + 1] if k + 1 < len(cs) else (cs[0] + L if closed else L)) - c
        short = min(before, after) if before > 0 and after > 0 else max(before, after)
        r = min(0.025 * L, 0.3 * short) if short > 0 else 0.025 * L
        d = np.abs(s - c)
        if closed:
            d = np.minimum(d, L - d)
        labels[d <= r] = CORNER
    del seg_runs
    return labels.astype(np.int8)
