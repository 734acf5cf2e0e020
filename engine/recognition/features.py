"""Input validation and feature extraction for the recognizer and the segmenter (numpy, and numba
kernels for the classifier's features).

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
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

CLS_FEATURES = 11
MAX_STROKES = 12
MAX_POINTS = 100_000
SEG_SCALES = (0.006, 0.012, 0.02, 0.03, 0.045, 0.07, 0.1)
SEG_FEATURES = 6 + 3 * len(SEG_SCALES)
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


# ---------------------------------------------------------------- compiled kernels
# classifier_features was ~60 small numpy calls (0.35 ms, a third of recognize()); these kernels
# compute the same numbers in one pass. They repeat numpy's order of operations wherever it
# decides the last bit: np.sum / np.add.reduceat are pairwise sums (_psum), sums along axis 0
# and accumulate are sequential, einsum("ij,ij->i") of 3 columns adds (0 + 2) + 1, np.interp is
# numpy's own algorithm (_interp_into), and the strided dot products are OpenBLAS's strided
# ddot (_sdot). The trigonometry of the yaw step stays in numpy (on an AVX-512 machine numpy's
# arctan2 / cos / sin are not libm's, which numba calls); so the features are bit for bit
# those of the numpy code (tests/test_recognition_kernels.py).

@intrinsic
def _fma(typingctx, a, b, c):
    """fused a * b + c (llvm.fma: one rounding), as OpenBLAS's compiled loop tail does."""
    def codegen(context, builder, sig, args):
        d = ir.DoubleType()
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(d, [d, d, d]), "llvm.fma.f64")
        return builder.call(fn, args)
    return types.float64(types.float64, types.float64, types.float64), codegen


@njit(cache=True, nogil=True, inline="always")
def _pblock(A, k, lo, n):
    """numpy's pairwise sum of A[k, lo:lo + n] for n <= 128 (loops_utils.h.src, -0.0 start).
    (Rows of 2-D arrays are indexed, not sliced: a view per block costs more than its sum.)"""
    if n < 8:
        r = -0.0
        for i in range(n):
            r += A[k, lo + i]
        return r
    r0, r1, r2, r3 = A[k, lo], A[k, lo + 1], A[k, lo + 2], A[k, lo + 3]
    r4, r5, r6, r7 = A[k, lo + 4], A[k, lo + 5], A[k, lo + 6], A[k, lo + 7]
    m = n - n % 8
    i = 8
    while i < m:
        r0 += A[k, lo + i]
        r1 += A[k, lo + i + 1]
        r2 += A[k, lo + i + 2]
        r3 += A[k, lo + i + 3]
        r4 += A[k, lo + i + 4]
        r5 += A[k, lo + i + 5]
        r6 += A[k, lo + i + 6]
        r7 += A[k, lo + i + 7]
        i += 8
    r = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        r += A[k, lo + i]
        i += 1
    return r


@njit(cache=True, nogil=True)
def _psum(A, k, lo, n):
    """numpy's pairwise sum of A[k, lo:lo + n]: blocks of at most 128, halves split at a
    multiple of 8 (its recursion, with an explicit stack: numba's cache does not take
    recursion)."""
    if n <= 128:
        return _pblock(A, k, lo, n)
    slo = np.empty(64, np.int64)
    sn = np.empty(64, np.int64)
    stage = np.zeros(64, np.int64)
    vals = np.empty(64)
    top, nv = 1, 0
    slo[0], sn[0] = lo, n
    while top:
        t = top - 1
        m = sn[t]
        if m <= 128:
            vals[nv] = _pblock(A, k, slo[t], m)
            nv += 1
            top -= 1
            continue
        h = m // 2
        h -= h % 8
        if stage[t] == 0:  # the left half first
            stage[t] = 1
            slo[top], sn[top], stage[top] = slo[t], h, 0
            top += 1
        elif stage[t] == 1:
            stage[t] = 2
            slo[top], sn[top], stage[top] = slo[t] + h, m - h, 0
            top += 1
        else:  # both halves summed
            nv -= 1
            vals[nv - 1] = vals[nv - 1] + vals[nv]
            top -= 1
    return vals[0]


@njit(cache=True, nogil=True)
def _sum(a):
    """a.sum() of a 1-D array (the identity, then the pairwise sum)."""
    return 0.0 + _psum(a.reshape(1, len(a)), 0, 0, len(a))


@njit(cache=True, nogil=True, inline="always")
def _segsum(A, k, lo, n):
    """One segment of np.add.reduceat along row k: its first element plus the pairwise sum of
    the rest."""
    return A[k, lo] + _psum(A, k, lo + 1, n - 1)


@njit(cache=True, nogil=True)
def _sdot(x, y):
    """x @ y for strided vectors (columns of a (T, 3) array): OpenBLAS's strided ddot, 4
    products per step into two sums, the tail fused."""
    n = len(x)
    t1 = 0.0
    t2 = 0.0
    n1 = n - n % 4
    i = 0
    while i < n1:
        m1 = y[i] * x[i]
        m2 = y[i + 1] * x[i + 1]
        m3 = y[i + 2] * x[i + 2]
        m4 = y[i + 3] * x[i + 3]
        t1 += m1 + m3
        t2 += m2 + m4
        i += 4
    while i < n:
        t1 = _fma(y[i], x[i], t1)
        i += 1
    return t1 + t2


@njit(cache=True, nogil=True, inline="always")
def _search(key, arr, guess):
    """numpy's binary_search_with_guess (compiled_base.c): j with arr[j] <= key < arr[j + 1],
    -1 left of arr, len(arr) right of it."""
    n = len(arr)
    imin = 0
    imax = n
    if key > arr[n - 1]:
        return n
    if key < arr[0]:
        return -1
    if n <= 4:
        i = 1
        while i < n and key >= arr[i]:
            i += 1
        return i - 1
    if guess > n - 3:
        guess = n - 3
    if guess < 1:
        guess = 1
    if key < arr[guess]:
        if key < arr[guess - 1]:
            imax = guess - 1
            if guess > 8 and key >= arr[guess - 8]:
                imin = guess - 8
        else:
            return guess - 1
    else:
        if key < arr[guess + 1]:
            return guess
        if key < arr[guess + 2]:
            return guess + 1
        imin = guess + 2
        if guess < n - 8 - 1 and key < arr[guess + 8]:
            imax = guess + 8
    while imin < imax:
        imid = imin + ((imax - imin) >> 1)
        if key >= arr[imid]:
            imin = imid + 1
        else:
            imax = imid
    return imin - 1


@njit(cache=True, nogil=True)
def _interp_into(out, x, xp, fp):
    """out[:] = np.interp(x, xp, fp), numpy's algorithm and formula (finite input)."""
    n = len(xp)
    if n == 1:
        for i in range(len(x)):
            out[i] = fp[0]
        return
    j = 0
    for i in range(len(x)):
        v = x[i]
        j = _search(v, xp, j)
        if j == -1:
            out[i] = fp[0]
        elif j == n:
            out[i] = fp[n - 1]
        elif j == n - 1 or xp[j] == v:
            out[i] = fp[j]
        else:
            slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
            r = slope * (v - xp[j]) + fp[j]
            if np.isnan(r):
                r = slope * (v - xp[j + 1]) + fp[j + 1]
                if np.isnan(r) and fp[j] == fp[j + 1]:
                    r = fp[j]
            out[i] = r


@njit(cache=True, nogil=True)
def _median(d):
    """np.median of a finite 1-D array, bit for bit: the middle one or two order statistics, by
    quickselect on a copy (numba's np.partition takes seconds to compile)."""
    a = d.copy()
    n = len(a)
    h = n // 2
    lo, hi = 0, n - 1
    while lo < hi:  # afterwards a[:h] <= a[h] <= a[h + 1:]
        p = a[(lo + hi) // 2]
        i, j = lo, hi
        while i <= j:
            while a[i] < p:
                i += 1
            while a[j] > p:
                j -= 1
            if i <= j:
                a[i], a[j] = a[j], a[i]
                i += 1
                j -= 1
        if h <= j:
            hi = j
        elif h >= i:
            lo = i
        else:
            break
    if n % 2:
        return a[h]
    return (a[:h].max() + a[h]) / 2


@njit(cache=True, nogil=True, inline="always")
def _norm3(dx, dy, dz):
    return np.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True, nogil=True)
def _layout(sizes):
    """starts, ends and the stroke of every sample for strokes of `sizes` samples."""
    n = len(sizes)
    starts = np.zeros(n, np.int64)
    for s in range(1, n):
        starts[s] = starts[s - 1] + sizes[s - 1]
    sid = np.empty(starts[n - 1] + sizes[n - 1], np.int64)
    for s in range(n):
        sid[starts[s]:starts[s] + sizes[s]] = s
    return starts, starts + sizes - 1, sid


UNIFORM = 200  # points of the arc-length resampling that precedes smoothing
DECLUTTER = (0.0025, 0.012)  # block size: at least 2.5 mm or 1.2% of the drawing's extent


@njit(cache=True, nogil=True)
def _declutter(X, ext, sizes, starts, ends, sid):
    """Average blocks of m consecutive samples, m = the spacing wanted (DECLUTTER) / the median
    sample spacing. Dense tracker samples (240 Hz, a pause at a corner) are mostly jitter, and
    jitter would inflate the arc length that the resampling below follows; a sparse polyline
    (m = 1) is left as it is. Averaging in time is what a hand's samples need; the spacing in
    space makes it the same for every sampling rate. X: the points as coordinate rows (3, N);
    ext: the drawing's largest extent. Returns (X, sizes, starts, ends, sid) of the blocks."""
    N = X.shape[1]
    if N < 16:
        return X, sizes, starts, ends, sid
    # the hand's own progress per sample: over 8 samples, so that jitter (which does not grow
    # with the span) does not pass for motion
    # (at most ~256 of them: the median of a spread subsample is as good, and N can be 10^4)
    st = max(1, (N - 8) // 256)
    M = (N - 8 + st - 1) // st
    d = np.empty(M)
    for j in range(M):
        i = j * st
        d[j] = _norm3(X[0, i + 8] - X[0, i], X[1, i + 8] - X[1, i], X[2, i + 8] - X[2, i]) * 0.125
    want = max(DECLUTTER[0], DECLUTTER[1] * ext)
    m = int(want / max(_median(d), 1e-9))
    if m < 2:
        return X, sizes, starts, ends, sid
    m = min(m, 16)
    n = len(sizes)
    nb = (sizes + m - 1) // m  # blocks per stroke
    boff = np.zeros(n, np.int64)
    for s in range(1, n):
        boff[s] = boff[s - 1] + nb[s - 1]
    B = boff[n - 1] + nb[n - 1]
    out = np.empty((3, B))
    bsid = np.empty(B, np.int64)
    for s in range(n):
        for b in range(nb[s]):
            j = boff[s] + b
            f0 = starts[s] + b * m
            c = min(m, starts[s] + sizes[s] - f0)
            bsid[j] = s
            for k in range(3):
                out[k, j] = (X[k, f0] + _pblock(X, k, f0 + 1, c - 1)) / c  # np.add.reduceat (m <= 16)
        # keep each stroke's first and last sample: where a stroke starts and ends matters
        for k in range(3):
            out[k, boff[s]] = X[k, starts[s]]
            out[k, boff[s] + nb[s] - 1] = X[k, ends[s]]
    return out, nb, boff, boff + nb - 1, bsid


@njit(cache=True, nogil=True)
def _uniform(X, sizes, starts, ends, sid):
    """Resample every stroke by arc length, UNIFORM points shared by path length (at least 2
    per stroke; a stroke of one point stays one point). X: coordinate rows (3, N)."""
    n = len(sizes)
    N = X.shape[1]
    cs = _arc(X, starts, sid)
    lengths = _lengths(cs, starts, ends)
    tot = _sum(lengths)
    if tot <= 0:
        return X, sizes, starts, ends, sid
    cnt = np.ones(n, np.int64)
    for s in range(n):
        if sizes[s] > 1:
            cnt[s] = int(max(2.0, np.rint(lengths[s] * (UNIFORM / tot))))
    gap = 1.0 + tot
    xp = np.empty(N)
    for i in range(N):
        s = sid[i]
        xp[i] = cs[i] + (s * gap - cs[starts[s]]) + i * 1e-12  # strictly increasing across strokes
    nst, nen, nsid = _layout(cnt)
    tq = np.empty(len(nsid))
    for s in range(n):
        den = max(cnt[s] - 1, 1)
        for loc in range(cnt[s]):
            frac = loc / den
            tq[nst[s] + loc] = (s * gap + lengths[s] * frac + starts[s] * 1e-12
                                + ((sizes[s] - 1) * 1e-12 if frac >= 1 else 0.0))
    out = np.empty((3, len(tq)))
    for k in range(3):
        _interp_into(out[k], tq, xp, X[k])
    return out, cnt, nst, nen, nsid


@njit(cache=True, nogil=True, inline="always")
def _lengths(cs, starts, ends):
    L = np.empty(len(starts))
    for s in range(len(starts)):
        L[s] = cs[ends[s]] - cs[starts[s]]
    return L


@njit(cache=True, nogil=True)
def _arc(X, starts, sid):
    """Cumulated arc length over all samples (3, N), no length across pen lifts."""
    N = X.shape[1]
    cs = np.empty(N)
    cs[0] = 0.0
    for i in range(1, N):
        if i == starts[sid[i]]:
            seg = 0.0
        else:
            seg = _norm3(X[0, i] - X[0, i - 1], X[1, i] - X[1, i - 1], X[2, i] - X[2, i - 1])
        cs[i] = cs[i - 1] + seg
    return cs


@njit(cache=True, nogil=True)
def _outline_k(mean_height, width, height):
    """outline_index, compiled."""
    k = -1
    for i in range(len(mean_height)):
        if width[i] >= height[i] and (k < 0 or mean_height[i] > mean_height[k]):
            k = i
    if k >= 0:
        return k
    k = 0
    for i in range(1, len(mean_height)):
        if mean_height[i] > mean_height[k]:
            k = i
    return k


@njit(cache=True, nogil=True, inline="always")
def _extent(X, a, b):
    """max - min of the rows of X (3, N) over columns a:b (finite)."""
    l0 = h0 = X[0, a]
    l1 = h1 = X[1, a]
    l2 = h2 = X[2, a]
    for i in range(a + 1, b):
        l0, h0 = min(l0, X[0, i]), max(h0, X[0, i])
        l1, h1 = min(l1, X[1, i]), max(h1, X[1, i])
        l2, h2 = min(l2, X[2, i]), max(h2, X[2, i])
    return h0 - l0, h1 - l1, h2 - l2


@njit(cache=True, nogil=True)
def _mean_heights(X, starts, sizes):
    n = len(sizes)
    mh = np.empty(n)
    for s in range(n):
        mh[s] = _segsum(X, 1, starts[s], sizes[s]) / sizes[s]
    return mh


@njit(cache=True, nogil=True)
def _cls_points(P, sizes, T):
    """The first part of classifier_features on the cleaned points P (N, 3) of strokes of
    `sizes` points: (ok, p (T, 3) centred samples in the order of the strokes, the ordered
    points per stroke, px @ pz, px @ px, pz @ pz, the decluttered resampled points (3, U),
    their strokes' starts and ends, the outline's index among them)."""
    n = len(sizes)
    N = P.shape[0]
    X = np.empty((3, N))  # coordinate rows: the steps over all N samples run along rows
    lo = P[0].copy()
    hi = P[0].copy()
    for i in range(N):  # (one pass: numba's max() and min() are 6 more, slower ones)
        for k in range(3):
            v = P[i, k]
            X[k, i] = v
            if v < lo[k]:
                lo[k] = v
            elif v > hi[k]:
                hi[k] = v
    ext = max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2])
    if ext < 1e-4:
        e = np.zeros(0, np.int64)
        return False, np.zeros((0, 3)), e, 0.0, 0.0, 0.0, np.zeros((3, 0)), e, e, 0
    starts, ends, sid = _layout(sizes)
    # invariance to sampling: first resample every stroke by arc length at one spacing for the
    # whole drawing (UNIFORM points in all), so a square given as its 5 corners, drawn with a
    # mouse at 60 Hz or tracked at 240 Hz looks the same to everything below
    X, sizes, starts, ends, sid = _declutter(X, ext, sizes, starts, ends, sid)
    X, sizes, starts, ends, sid = _uniform(X, sizes, starts, ends, sid)
    N = X.shape[1]
    top = 0
    if n > 1:  # a mass's outline (kept for geometry.py): features.outline_index
        w = np.empty(n)
        h = np.empty(n)
        for s in range(n):
            e0, e1, e2 = _extent(X, starts[s], ends[s] + 1)
            w[s] = max(e0, e2)
            h[s] = e1
        top = _outline_k(_mean_heights(X, starts, sizes), w, h)
    # light smoothing against jitter: 5-point moving average within each stroke (about 2% of
    # the drawing's path length, whatever the input's sampling)
    C = np.empty((3, N + 1))
    Xs = np.empty((3, N))
    for k in range(3):
        C[k, 0] = 0.0
        C[k, 1] = X[k, 0]
        for i in range(1, N):
            C[k, i + 1] = C[k, i] + X[k, i]
    for i in range(N):
        s = sid[i]
        lo = max(i - 2, starts[s])
        hi = min(i + 2, ends[s])
        for k in range(3):
            Xs[k, i] = (C[k, hi + 1] - C[k, lo]) / (hi - lo + 1)
    cs = _arc(Xs, starts, sid)
    lengths = _lengths(cs, starts, ends)
    # order by mean height, top first (stable for ties)
    order = np.arange(n)
    if n > 1:  # (a stable insertion sort of at most 12: numba's argsort compiles for seconds)
        key = -_mean_heights(Xs, starts, sizes)
        for i in range(1, n):
            j = i
            while j > 0 and key[order[j - 1]] > key[order[j]]:
                order[j - 1], order[j] = order[j], order[j - 1]
                j -= 1
    base = 4
    # points per stroke by length x curviness (path / chord, at most 4): a long straight
    # downward stroke needs few points, a small closed outline many
    wgt = np.empty(n)
    for s in range(n):
        a, b = starts[s], ends[s]
        chord = _norm3(Xs[0, b] - Xs[0, a], Xs[1, b] - Xs[1, a], Xs[2, b] - Xs[2, a])
        wgt[s] = lengths[s] * min(max(lengths[s] / max(chord, 1e-9), 1.0), 4.0)
    ws = _sum(wgt)
    counts = np.empty(n, np.int64)
    share = np.empty(n)
    big = 0
    for s in range(n):
        share[s] = wgt[s] / ws if ws > 0 else 1.0 / n
        counts[s] = base + np.int64(np.floor(share[s] * (T - base * n)))
        if share[s] > share[big]:  # the largest share (the first of equal ones)
            big = s
    left = T
    for s in range(n):
        left -= counts[s]
    counts[big] += left
    # one global, strictly increasing arc-length axis: stroke k lives in [off_k, off_k + L_k]
    gap = 1.0 + _sum(lengths)
    xp = np.empty(N)
    for i in range(N):
        s = sid[i]
        xp[i] = cs[i] + (s * gap - cs[starts[s]]) + i * 1e-12  # tiny ramp: repeated points stay increasing
    oc = np.empty(n, np.int64)
    for j in range(n):
        oc[j] = counts[order[j]]
    tq = np.empty(T)
    t = 0
    for j in range(n):
        s = order[j]
        den = max(oc[j] - 1, 1)
        for loc in range(oc[j]):
            tq[t] = s * gap + lengths[s] * (loc / den) + starts[s] * 1e-12
            t += 1
    p = np.empty((T, 3))
    col = np.empty(T)
    for k in range(3):
        _interp_into(col, tq, xp, Xs[k])
        acc = col[0]  # p.sum(axis=0): sequential down the column
        for i in range(1, T):
            acc += col[i]
        mk = acc * (1.0 / T)
        for i in range(T):
            p[i, k] = col[i] - mk
    px, pz = p[:, 0], p[:, 2]
    return True, p, oc, _sdot(px, pz), _sdot(px, px), _sdot(pz, pz), X, starts, ends, top


@njit(cache=True, nogil=True)
def _cls_finish(p, oc, c, si):
    """The rest of classifier_features: yaw turned by (c, si) = (cos, sin), the sign fixed by
    the third moment, unit sphere, tangents, turning, pen flags: (T, CLS_FEATURES) float32."""
    T = p.shape[0]
    u = p[:, 0] * c + p[:, 2] * si
    if np.dot(u * u, u) < 0:
        c, si = -c, -si
        u = -u
    f = np.empty((T, CLS_FEATURES))
    r2 = 0.0
    for i in range(T):
        f[i, 0] = u[i]
        f[i, 1] = p[i, 1]
        f[i, 2] = p[i, 2] * c - p[i, 0] * si
        r2 = max(r2, f[i, 0] * f[i, 0] + f[i, 1] * f[i, 1] + f[i, 2] * f[i, 2])
    sc = 1.0 / max(np.sqrt(r2), 1e-9)
    for i in range(T):
        for k in range(3):
            f[i, k] *= sc
    # turning at two scales: cosine between the chords to the neighbours 1 and 3 steps away
    # (within the stroke), 1 on a straight run, lower at a corner; unit tangents within each
    # stroke (central differences, one-sided at the ends)
    lo = 0
    for j in range(len(oc)):
        hi = lo + oc[j] - 1
        for i in range(lo, hi + 1):
            for sc_i in range(2):
                kk = 1 if sc_i == 0 else 3
                im = max(i - kk, lo)
                ip = min(i + kk, hi)
                a0, a1, a2 = f[i, 0] - f[im, 0], f[i, 1] - f[im, 1], f[i, 2] - f[im, 2]
                b0, b1, b2 = f[ip, 0] - f[i, 0], f[ip, 1] - f[i, 1], f[ip, 2] - f[i, 2]
                nab = np.sqrt(((a0 * a0 + a2 * a2) + a1 * a1) * ((b0 * b0 + b2 * b2) + b1 * b1))
                ab = (a0 * b0 + a2 * b2) + a1 * b1
                f[i, 9 + sc_i] = ab / max(nab, 1e-30) if nab > 1e-18 else 1.0
                if sc_i == 0:
                    d0, d1, d2 = a0 + b0, a1 + b1, a2 + b2
                    nd = np.sqrt((d0 * d0 + d2 * d2) + d1 * d1)
                    if nd > 1e-9:
                        m = max(nd, 1e-12)
                        f[i, 3], f[i, 4], f[i, 5] = d0 / m, d1 / m, d2 / m
                    else:
                        f[i, 3], f[i, 4], f[i, 5] = 0.0, 0.0, 0.0
            f[i, 6] = 1.0 if i == lo else 0.0  # pen down
            f[i, 7] = 1.0 if i == hi else 0.0  # pen up
            f[i, 8] = j / 4.0
        lo = hi + 1
    return f.astype(np.float32)


def outline_index(mean_height, width, height) -> int:
    """Which stroke is a mass's top outline: the highest (by mean height) of the flat strokes
    (horizontal extent >= vertical extent; all strokes where none is flat). Not simply the
    highest: a short downward stroke from the high side of a tilted outline sits higher on
    average than the outline itself; and not the widest: a long tilted downward stroke can be
    wider than a small outline."""
    return int(_outline_k(np.asarray(mean_height, np.float64), np.asarray(width, np.float64),
                          np.asarray(height, np.float64)))


def classifier_features(strokes: list[np.ndarray], seq=None, keep: dict | None = None) -> np.ndarray | None:
    """(T, CLS_FEATURES) float32 for cleaned strokes, or None when there is nothing to
    recognise (no points, no extent, too many strokes). With `keep`, also keep["top"]: a mass's
    outline (outline_index), and keep["strokes"]: every stroke, decluttered and resampled (200
    points in all), both (n, 3) views, for geometry.py and the checks on the strokes besides
    the outline (a tenth of the raw samples' cost)."""
    strokes = [s for s in strokes if len(s) >= 1]
    n = len(strokes)
    if not n or n > MAX_STROKES:
        return None
    sizes = np.array([len(s) for s in strokes], dtype=np.int64)
    allp = np.concatenate(strokes) if n > 1 else strokes[0]
    allp = np.ascontiguousarray(allp, dtype=np.float64)
    ok, p, oc, sxz, sxx, szz, X, starts, ends, k = _cls_points(allp, sizes, seq_len(n, seq))
    if not ok:
        return None
    # yaw canonicalisation (principal horizontal axis -> +x), keeping Y up: numpy's trigonometry
    th = 0.5 * np.arctan2(2.0 * sxz, sxx - szz)
    f = _cls_finish(p, oc, np.cos(th), np.sin(th))
    if keep is not None:
        keep["top"] = X[:, starts[k]:ends[k] + 1].T
        keep["strokes"] = [X[:, a:b + 1].T for a, b in zip(starts.tolist(), ends.tolist())]
    return f


def seg_subsample(n: int) -> np.ndarray:
    """Indices of at most SEG_MAX_POINTS points spread evenly over a stroke of n points."""
    if n <= SEG_MAX_POINTS:
        return np.arange(n)
    return np.round(np.linspace(0, n - 1, SEG_MAX_POINTS)).astype(np.int64)


SEG_CLOSED_GAP = 0.25  # end-to-start gap / path length up to which an outline is a closed loop
OVER_FOLLOW = 0.05  # an overshoot stays within 5% of the path length of the stroke's start (also geometry.py's)


def seg_loop_end(p: np.ndarray, s: np.ndarray) -> int:
    """Index of the last point of a closed loop's cycle (an overshoot past the start cut off), or
    -1 for an open stroke. p (n, 3), s its arc length. The overshoot rule is geometry.py's: where
    the last 45% comes back nearest the start, and the part after it runs back over the start."""
    n = len(p)
    L = float(s[-1])
    if n < 8 or L <= 0:
        return -1
    d0 = np.sqrt(((p - p[0]) ** 2).sum(axis=1))
    lo = int(0.55 * n)
    j = lo + int(np.argmin(d0[lo:]))
    end = n - 1
    if d0[j] < min(d0[-1] - 1e-12, 0.15 * L):
        # the tail after j must run back over the beginning (an H drawn from its waist comes back
        # near its start half way, with no overshoot)
        head = p[: min(n, int(np.searchsorted(s, s[-1] - s[j])) + 9)]
        gap2 = ((p[j:, None, :] - head[None]) ** 2).sum(axis=2)
        if float(gap2.min(axis=1).max()) <= (OVER_FOLLOW * L) ** 2:
            end = j
    if d0[end] > SEG_CLOSED_GAP * float(s[end]):
        return -1
    return end


def segment_features(points: np.ndarray) -> np.ndarray:
    """(N, SEG_FEATURES) float32 per-point features for one stroke (N >= 2, finite).

    A closed loop (seg_loop_end) is read as a cycle: the neighbourhoods of the points near the
    seam reach across it (over the straight bridge of the closure gap), so a corner where the
    loop was started has context on both sides; an overshoot's points keep the open reading.
    The last column says which reading a point got."""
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
    lo, hi = s[None] - d, s[None] + d
    tt = np.clip(np.concatenate([lo.ravel(), hi.ravel()]), 0.0, L)
    q = np.stack([np.interp(tt, s, p[:, j]) for j in range(3)], -1).reshape(2, k, n, 3)
    span = np.minimum(hi, L) - np.maximum(lo, 0.0)
    cyc = np.zeros(n, dtype=bool)
    e = seg_loop_end(p, s)
    if e > 0:
        # the cycle: p[0..e], then the bridge back to p[0]; arc length Lc
        Lc = float(s[e]) + float(np.linalg.norm(p[e] - p[0]))
        sc = np.concatenate([s[:e + 1], [Lc]])
        pc = np.concatenate([p[:e + 1], p[:1]])
        cyc[:e + 1] = True
        m = e + 1
        tc = np.concatenate([(lo[:, :m] % Lc).ravel(), (hi[:, :m] % Lc).ravel()])
        qc = np.stack([np.interp(tc, sc, pc[:, j]) for j in range(3)], -1).reshape(2, k, m, 3)
        q[:, :, :m] = qc
        span[:, :m] = 2 * d
    pa, pb = q[0], q[1]
    a = pa - p[None]
    b = pb - p[None]
    na = np.linalg.norm(a, axis=2)
    nb = np.linalg.norm(b, axis=2)
    cosang = np.where((na > 1e-9) & (nb > 1e-9), np.sum(a * b, axis=2) / np.maximum(na * nb, 1e-12), -1.0)
    chord = np.linalg.norm(pb - pa, axis=2)
    ratio = np.where(span > 1e-9, chord / np.maximum(span, 1e-12), 1.0)
    # how far the point is from the chord of its neighbourhood, relative to the scale
    dev = np.minimum(np.linalg.norm(p[None] - 0.5 * (pa + pb), axis=2) / d, 2.0)
    feats.append(np.stack([cosang, ratio, dev], -1).transpose(1, 0, 2).reshape(n, 3 * k))
    feats.append(cyc[:, None].astype(np.float64))
    return np.concatenate(feats, axis=1).astype(np.float32)


def declutter_stroke(p: np.ndarray) -> np.ndarray:
    """`_declutter` for one stroke (N, 3)."""
    n = len(p)
    if n < 16:
        return p
    X = np.ascontiguousarray(np.asarray(p, dtype=np.float64).T)
    ext = float((X.max(axis=1) - X.min(axis=1)).max())
    one = np.array([n], np.int64)
    return _declutter(X, ext, one, np.zeros(1, np.int64), one - 1, np.zeros(n, np.int64))[0].T
