"""Input validation and feature extraction for the recognizer and the segmenter (numpy only).

Classifier input (BuildingSketch §4.1): the strokes are concatenated into one sequence of points
(x, y, z, s) with s the stroke index, normalised to zero mean and the unit sphere, keeping the up
axis. To make it cheap and independent of the tracker's sampling, each stroke is first resampled
by arc length after a 5-point moving average (the whole drawing gets `seq_len(n_strokes, seq)` =
min(max, base + per_stroke x strokes) points, the layout stored with the model in
recognizer.json; at least 4 per stroke, shared by length x curviness). Two
canonicalisations remove nuisance variation before the network sees it:
  * strokes are ordered by mean height, top first (BuildingSketch §4.3: "the top stroke can be
    located according to their Y-positions"), so drawing order does not matter;
  * the drawing is turned about Y so that its main horizontal axis is +x (PCA), sign fixed by
    the third moment; yaw then barely matters.
Per step features (CLS_FEATURES = 11): x, y, z, unit tangent (3), pen-down flag (first point of
a stroke), pen-up flag (last point), stroke index / 4, and the turning (cosine between the chords
to the neighbours 1 and 3 steps away within the stroke).

Segmenter input: per-point features of one stroke in its own order (SEG_FEATURES), from arc-length
neighbourhoods at several scales (turning angle and chord/path ratio), so a PointNet (per-point
MLP + global max feature) can tell corners, lines and curves apart.
"""
from __future__ import annotations

import numpy as np

try:  # np.interp's compiled core: the same numbers without the Python wrapper (called ~10 times per recognize())
    from numpy._core.multiarray import interp as _interp
except ImportError:  # pragma: no cover - another numpy layout
    _interp = np.interp

CLS_FEATURES = 11
MAX_STROKES = 12
MAX_POINTS = 100_000
SEG_SCALES = (0.006, 0.012, 0.02, 0.03, 0.045, 0.07, 0.1)
SEG_FEATURES = 5 + 3 * len(SEG_SCALES)
SEG_MAX_POINTS = 500


SEQ_DEFAULT = (60, 12, 120)  # sequence length = min(max, base + per_stroke * strokes)


def seq_len(n_strokes: int, seq=None) -> int:
    base, per, top = seq if seq is not None else SEQ_DEFAULT
    return int(min(top, base + per * n_strokes))


def as_strokes(strokes) -> list[np.ndarray]:
    """Validate and clean strokes: a list of (N, 3) array-likes. Non-finite points are dropped,
    consecutive duplicate points are kept (they do not matter after resampling). Raises
    ValueError for the wrong structure; returns possibly-empty arrays for degenerate input."""
    if isinstance(strokes, np.ndarray) and strokes.ndim == 2:
        strokes = [strokes]
    if strokes is None or isinstance(strokes, (str, bytes)):
        raise ValueError("strokes must be a list of (N, 3) arrays")
    try:
        items = list(strokes)
    except TypeError:
        raise ValueError("strokes must be a list of (N, 3) arrays") from None
    out = []
    total = 0
    for i, s in enumerate(items):
        try:
            a = np.asarray(s, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"stroke {i} is not numeric") from None
        if a.size == 0:
            continue
        if a.ndim != 2 or a.shape[1] != 3:
            raise ValueError(f"stroke {i} must have shape (N, 3), got {a.shape}")
        fin = np.isfinite(a)
        if not fin.all():
            a = a[fin.all(axis=1)]
        total += len(a)
        if total > MAX_POINTS:
            raise ValueError(f"too many points (more than {MAX_POINTS})")
        if len(a):
            out.append(a)
    return out


def _resample(p: np.ndarray, n: int) -> np.ndarray:
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return np.repeat(p[:1], n, axis=0)
    t = np.linspace(0.0, s[-1], n)
    return np.stack([_interp(t, s, p[:, k]) for k in range(3)], 1)


_TURN_K = (1, 3)


def _rows_norm2(a: np.ndarray) -> np.ndarray:
    return a[:, 0] * a[:, 0] + a[:, 1] * a[:, 1] + a[:, 2] * a[:, 2]


_CACHE_IDX: dict[tuple, tuple] = {}


def _index_arrays(oc: tuple) -> tuple:
    """Index arrays that depend only on the points per stroke (cached: a single stroke always
    has the same layout)."""
    r = _CACHE_IDX.get(oc)
    if r is not None:
        return r
    oca = np.asarray(oc, dtype=np.int64)
    T = int(oca.sum())
    bnd = np.zeros(len(oc) + 1, dtype=np.int64)
    np.add.accumulate(oca, out=bnd[1:])
    ar = np.arange(T)
    lo_b = bnd[:-1].repeat(oca)
    hi_b = (bnd[1:] - 1).repeat(oca)
    local = (ar - lo_b).astype(np.float64)
    frac = local / np.maximum(oca - 1, 1).repeat(oca)
    # neighbours 1 and 3 steps back / ahead within the stroke, both scales stacked (2T,)
    im = np.concatenate([np.maximum(ar - k, lo_b) for k in (1, 3)])
    ip = np.concatenate([np.minimum(ar + k, hi_b) for k in (1, 3)])
    const = np.zeros((T, 3))
    const[bnd[:-1], 0] = 1.0
    const[bnd[1:] - 1, 1] = 1.0
    const[:, 2] = np.repeat(np.arange(len(oc)) / 4.0, oca)
    r = (bnd, frac, (im, ip), const)
    if len(_CACHE_IDX) > 4096:
        _CACHE_IDX.clear()
    _CACHE_IDX[oc] = r
    return r


UNIFORM = 200  # points of the arc-length resampling that precedes smoothing
DECLUTTER = (0.0025, 0.012)  # block size: at least 2.5 mm or 1.2% of the drawing's extent


def _median(d: np.ndarray) -> float:
    """np.median of a finite 1-D array, bit for bit, without its per-call overhead (partitions
    `d` in place)."""
    n = len(d)
    h = n // 2
    if n % 2:
        d.partition(h)
        return float(d[h])
    d.partition((h - 1, h))
    return float((d[h - 1] + d[h]) / 2)


def _norms(D: np.ndarray) -> np.ndarray:
    """Lengths of the columns of a (3, M) array (squared in place)."""
    D *= D
    return np.sqrt(D[0] + D[1] + D[2])


def _declutter(X, ext, sizes, starts, ends, sid):
    """Average blocks of m consecutive samples, m = the spacing wanted (DECLUTTER) / the median
    sample spacing. Dense tracker samples (240 Hz, a pause at a corner) are mostly jitter, and
    jitter would inflate the arc length that the resampling below follows; a sparse polyline
    (m = 1) is left as it is. Averaging in time is what a hand's samples need; the spacing in
    space makes it the same for every sampling rate. X: the points as coordinate rows (3, N)
    (numpy reduces a row ~20x faster than a column of an (N, 3) array); ext: the drawing's
    largest extent."""
    N = X.shape[1]
    if N < 16:
        return X, sizes, starts, ends, sid
    # the hand's own progress per sample: over 8 samples, so that jitter (which does not grow
    # with the span) does not pass for motion
    # (at most ~256 of them: the median of a spread subsample is as good, and N can be 10^4)
    st = max(1, (N - 8) // 256)
    d = _norms(X[:, 8::st] - X[:, :N - 8:st]) * 0.125
    want = max(DECLUTTER[0], DECLUTTER[1] * ext)
    m = int(want / max(_median(d), 1e-9))
    if m < 2:
        return X, sizes, starts, ends, sid
    m = min(m, 16)
    nb = (sizes + m - 1) // m  # blocks per stroke
    boff = np.zeros(len(sizes), dtype=np.int64)
    np.add.accumulate(nb[:-1], out=boff[1:])
    # each block's first sample; the blocks are consecutive runs, so one reduceat sums them all
    bsid = np.arange(len(sizes)).repeat(nb)
    first = starts[bsid] + (np.arange(len(bsid)) - boff[bsid]) * m
    cnt = np.empty(len(first))
    cnt[:-1] = first[1:] - first[:-1]
    cnt[-1] = N - first[-1]
    out = np.add.reduceat(X, first, axis=1) / cnt
    # keep each stroke's first and last sample: where a stroke starts and ends matters
    out[:, boff] = X[:, starts]
    out[:, boff + nb - 1] = X[:, ends]
    return out, nb, boff, boff + nb - 1, bsid


def _uniform(X, sizes, starts, ends, sid):
    """Resample every stroke by arc length, UNIFORM points shared by path length (at least 2
    per stroke; a stroke of one point stays one point). X: coordinate rows (3, N)."""
    n = len(sizes)
    seg = _norms(X[:, 1:] - X[:, :-1])
    if n > 1:
        seg[starts[1:] - 1] = 0.0
    cs = np.empty(X.shape[1])
    cs[0] = 0.0
    np.add.accumulate(seg, out=cs[1:])
    lengths = cs[ends] - cs[starts]
    tot = float(lengths.sum())
    if tot <= 0:
        return X, sizes, starts, ends, sid
    cnt = np.where(sizes > 1, np.maximum(2, np.round(lengths * (UNIFORM / tot))), 1).astype(np.int64)
    gap = 1.0 + tot
    off = np.arange(n) * gap
    ii = np.arange(X.shape[1])
    xp = cs + (off - cs[starts])[sid] + ii * 1e-12  # strictly increasing across strokes
    nsid = np.arange(n).repeat(cnt)
    nst = np.zeros(n, dtype=np.int64)
    np.add.accumulate(cnt[:-1], out=nst[1:])
    local = np.arange(int(cnt.sum())) - nst[nsid]
    frac = local / np.maximum(cnt - 1, 1)[nsid]
    tq = off[nsid] + lengths[nsid] * frac + starts[nsid] * 1e-12 + np.where(frac >= 1, (sizes - 1)[nsid] * 1e-12, 0.0)
    out = np.empty((3, len(tq)))
    for k in range(3):
        out[k] = _interp(tq, xp, X[k])
    return out, cnt, nst, nst + cnt - 1, nsid


def outline_index(mean_height, width, height) -> int:
    """Which stroke is a mass's top outline: the highest (by mean height) of the flat strokes
    (horizontal extent >= vertical extent; all strokes where none is flat). Not simply the
    highest: a short downward stroke from the high side of a tilted outline sits higher on
    average than the outline itself; and not the widest: a long tilted downward stroke can be
    wider than a small outline."""
    mean_height = np.asarray(mean_height, np.float64)
    flat = np.asarray(width, np.float64) >= np.asarray(height, np.float64)
    if not flat.any():
        return int(np.argmax(mean_height))
    return int(np.argmax(np.where(flat, mean_height, -np.inf)))


def classifier_features(strokes: list[np.ndarray], seq=None, keep: dict | None = None) -> np.ndarray | None:
    """(T, CLS_FEATURES) float32 for cleaned strokes, or None when there is nothing to
    recognise (no points, no extent, too many strokes). (Written for few numpy calls: this is
    most of recognize()'s time.)"""
    strokes = [s for s in strokes if len(s) >= 1]
    n = len(strokes)
    if not n or n > MAX_STROKES:
        return None
    sizes = np.fromiter((len(s) for s in strokes), dtype=np.int64, count=n)
    allp = np.concatenate(strokes) if n > 1 else strokes[0]
    X = allp.T.copy()  # coordinate rows (3, N): the steps over all N samples run along rows
    ext = float((X.max(axis=1) - X.min(axis=1)).max())
    if ext < 1e-4:
        return None
    starts = np.zeros(n, dtype=np.int64)
    np.add.accumulate(sizes[:-1], out=starts[1:])
    ends = starts + sizes - 1
    sid = np.arange(n).repeat(sizes)
    # invariance to sampling: first resample every stroke by arc length at one spacing for the
    # whole drawing (UNIFORM points in all), so a square given as its 5 corners, drawn with a
    # mouse at 60 Hz or tracked at 240 Hz looks the same to everything below
    X, sizes, starts, ends, sid = _declutter(X, ext, sizes, starts, ends, sid)
    X, sizes, starts, ends, sid = _uniform(X, sizes, starts, ends, sid)
    N = X.shape[1]
    if keep is not None:  # a mass's outline, decluttered and resampled, for geometry.py
        if n > 1:
            box = [np.maximum.reduceat(X[i], starts) - np.minimum.reduceat(X[i], starts) for i in range(3)]
            k = outline_index(np.add.reduceat(X[1], starts) / sizes, np.maximum(box[0], box[2]), box[1])
        else:
            k = 0
        keep["top"] = X[:, starts[k]:ends[k] + 1].T
        # every stroke, decluttered and resampled (200 points in all): enough for the checks on
        # the strokes besides the outline, at a tenth of the raw samples' cost
        keep["strokes"] = [X[:, a:b + 1].T for a, b in zip(starts.tolist(), ends.tolist())]
    # light smoothing against jitter: 5-point moving average within each stroke (about 2% of
    # the drawing's path length, whatever the input's sampling)
    ii = np.arange(N)
    lo = np.maximum(ii - 2, starts[sid])
    hi = np.minimum(ii + 2, ends[sid])
    C = np.empty((3, N + 1))
    C[:, 0] = 0.0
    np.add.accumulate(X, axis=1, out=C[:, 1:])
    X = (C[:, hi + 1] - C[:, lo]) / (hi - lo + 1)
    seg = _norms(X[:, 1:] - X[:, :-1])
    seg[starts[1:] - 1] = 0.0  # no length across pen lifts
    cs = np.empty(N)
    cs[0] = 0.0
    np.add.accumulate(seg, out=cs[1:])
    lengths = cs[ends] - cs[starts]
    # order by mean height, top first (stable for ties)
    order = (-(np.add.reduceat(X[1], starts) / sizes)).argsort(kind="stable") if n > 1 else np.zeros(1, np.int64)
    T = seq_len(n, seq)
    base = 4
    # points per stroke by length x curviness (path / chord, at most 4): a long straight
    # downward stroke needs few points, a small closed outline many
    chord = _norms(X[:, ends] - X[:, starts])
    wgt = lengths * np.minimum(np.maximum(lengths / np.maximum(chord, 1e-9), 1.0), 4.0)
    ws = float(wgt.sum())
    share = wgt / ws if ws > 0 else np.full(n, 1.0 / n)
    counts = base + np.floor(share * (T - base * n)).astype(np.int64)
    counts[share.argmax()] += T - int(counts.sum())
    # one global, strictly increasing arc-length axis: stroke k lives in [off_k, off_k + L_k]
    gap = 1.0 + float(lengths.sum())
    off = np.arange(n) * gap
    xp = cs + (off - cs[starts])[sid] + ii * 1e-12  # tiny ramp: repeated points stay increasing
    oc = counts[order]
    bnd, frac, nb, const = _index_arrays(tuple(oc.tolist()))
    rep = order.repeat(oc)
    tq = off[rep] + lengths[rep] * frac + starts[rep] * 1e-12
    p = np.empty((T, 3))
    for k in range(3):
        p[:, k] = _interp(tq, xp, X[k])
    p -= p.sum(axis=0) * (1.0 / T)
    # yaw canonicalisation (principal horizontal axis -> +x), keeping Y up
    px, pz = p[:, 0], p[:, 2]
    th = 0.5 * np.arctan2(2.0 * float(px @ pz), float(px @ px) - float(pz @ pz))
    c, si = np.cos(th), np.sin(th)
    u = px * c + pz * si
    if float((u * u) @ u) < 0:
        c, si = -c, -si
        u = -u
    feats = np.empty((T, CLS_FEATURES))
    feats[:, 0] = u
    feats[:, 1] = p[:, 1]
    feats[:, 2] = pz * c - px * si
    q = feats[:, :3]
    q *= 1.0 / max(float(np.sqrt(_rows_norm2(q).max())), 1e-9)
    # turning at two scales: cosine between the chords to the neighbours 1 and 3 steps away
    # (within the stroke), 1 on a straight run, lower at a corner; both scales at once
    im, ip = nb
    q2 = np.concatenate([q, q])
    a = q2 - q[im]
    b = q[ip] - q2
    nab = np.sqrt(np.einsum("ij,ij->i", a, a) * np.einsum("ij,ij->i", b, b))
    turn = np.where(nab > 1e-18, np.einsum("ij,ij->i", a, b) / np.maximum(nab, 1e-30), 1.0)
    feats[:, 9] = turn[:T]
    feats[:, 10] = turn[T:]
    # unit tangents within each stroke (central differences, one-sided at the ends)
    dd = a[:T] + b[:T]
    nd = np.sqrt(np.einsum("ij,ij->i", dd, dd))[:, None]
    feats[:, 3:6] = np.where(nd > 1e-9, dd / np.maximum(nd, 1e-12), 0.0)
    feats[:, 6:9] = const
    return feats.astype(np.float32)


def seg_subsample(n: int) -> np.ndarray:
    """Indices of at most SEG_MAX_POINTS points spread evenly over a stroke of n points."""
    if n <= SEG_MAX_POINTS:
        return np.arange(n)
    return np.round(np.linspace(0, n - 1, SEG_MAX_POINTS)).astype(np.int64)


def segment_features(points: np.ndarray) -> np.ndarray:
    """(N, SEG_FEATURES) float32 per-point features for one stroke (N >= 2, finite)."""
    p = np.asarray(points, dtype=np.float64)
    n = len(p)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    L = max(s[-1], 1e-9)
    c = p - p.mean(axis=0)
    r = max(np.sqrt((c ** 2).sum(axis=1)).max(), 1e-9)
    c = c / r
    frac = s / L
    feats = [c, frac[:, None], np.minimum(frac, 1 - frac)[:, None]]

    k = len(SEG_SCALES)
    d = np.asarray(SEG_SCALES)[:, None] * L  # (k, 1)
    tt = np.concatenate([(s[None] - d).ravel(), (s[None] + d).ravel()])
    tt = np.clip(tt, 0.0, L)
    q = np.stack([np.interp(tt, s, p[:, j]) for j in range(3)], -1).reshape(2, k, n, 3)
    pa, pb = q[0], q[1]
    a = pa - p[None]
    b = pb - p[None]
    na = np.linalg.norm(a, axis=2)
    nb = np.linalg.norm(b, axis=2)
    cosang = np.where((na > 1e-9) & (nb > 1e-9), np.sum(a * b, axis=2) / np.maximum(na * nb, 1e-12), -1.0)
    chord = np.linalg.norm(pb - pa, axis=2)
    span = np.minimum(s[None] + d, L) - np.maximum(s[None] - d, 0.0)
    ratio = np.where(span > 1e-9, chord / np.maximum(span, 1e-12), 1.0)
    # how far the point is from the chord of its neighbourhood, relative to the scale
    dev = np.minimum(np.linalg.norm(p[None] - 0.5 * (pa + pb), axis=2) / d, 2.0)
    feats.append(np.stack([cosang, ratio, dev], -1).transpose(1, 0, 2).reshape(n, 3 * k))
    return np.concatenate(feats, axis=1).astype(np.float32)


def declutter_stroke(p: np.ndarray) -> np.ndarray:
    """`_declutter` for one stroke (N, 3)."""
    n = len(p)
    if n < 16:
        return p
    z = np.zeros(1, dtype=np.int64)
    X = np.asarray(p, dtype=np.float64).T.copy()
    ext = float((X.max(axis=1) - X.min(axis=1)).max())
    return _declutter(X, ext, np.array([n]), z, np.array([n - 1]), np.zeros(n, dtype=np.int64))[0].T
