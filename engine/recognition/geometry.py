"""Geometric evidence about a top outline, beside the learned model (numpy + numba kernels).

The LSTM sees a drawing as a sequence and can be swayed by one rounded corner or a bowed side;
a few explicit fits cannot. For the top outline (`features.outline_index`: the highest of the
flat strokes):

  * plane: flatness and how horizontal its best-fit plane is;
  * closedness: the end-to-start gap (after trimming an overshoot) / path length, and the
    overshoot length;
  * rectangle: area / area of the minimum-area rotated rectangle (GEOS's), and the outline's
    largest distance from that rectangle's boundary;
  * ellipse: with the ellipse of the enclosed region's second moments, the mean and largest
    deviation of the outline's normalised radius from 1, and the log aspect;
  * k-corner polygons: the Douglas-Peucker tolerance (GEOS's `simplify`) at which the outline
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

The fits run in numba kernels (`@njit(cache=True)`, compiled once into __pycache__) that give the
numbers of the numpy + shapely code they replaced (tests/test_recognition_outline_kernels.py):
the convex hull, the minimum-area rectangle and Douglas-Peucker are ports of GEOS 3.14's
(ConvexHull, MinimumAreaRectangle with its early-stopping caliper walk on thin shapes,
DouglasPeuckerLineSimplifier), with its double-double orientation test and line intersection.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from buildingsketch.engine.recognition.features import OVER_FOLLOW, _interp_into, declutter_stroke, outline_index
from buildingsketch.engine.recognition.features import _psum as _psum_rows

GEO_NAMES = (
    "flatness", "horizontal", "gap", "overshoot", "rect_fill", "rect_dist", "ell_mean", "ell_max",
    "dp3", "dp4", "dp5", "dp6", "dp8", "peaks_s", "top4_s", "straight_s", "peaks_l", "top4_l",
    "straight_l", "solidity", "aspect", "n_strokes", "log_size", "ell_mean_c", "ell_max_c",
)
GEO_FEATURES = len(GEO_NAMES)
RING = 128
_DP_TOLS = np.geomspace(0.01, 0.25, 8)  # x the outline's diameter
_DP_POS = np.linspace(0.0, 1.0, len(_DP_TOLS))  # position of a tolerance on that log scale
_DP_K = np.array([3, 4, 5, 6, 8])  # the k of the k-corner fits (features dp3 ... dp8)
_DEG8, _DEG12, _DEG20, _DEG35 = np.radians([8.0, 12.0, 20.0, 35.0])
_TAN20 = float(np.tan(_DEG20))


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

# The kernels below reproduce the numbers of the numpy + shapely (GEOS 3.14) code they replace:
# numpy's pairwise sums, np.interp's formula, BLAS through np.dot where numpy used BLAS, and GEOS's
# own formulas for the convex hull, the minimum-area rectangle and Douglas-Peucker (the dp*
# features are discrete: a different rounding at a tolerance would change a count).


@njit(cache=True, nogil=True, inline="always")
def _psum(a, lo, n):
    """numpy's pairwise sum of a[lo:lo + n] for a contiguous 1-D array (features._psum, which
    works on rows of 2-D arrays)."""
    return _psum_rows(a.reshape(1, a.shape[0]), 0, lo, n)


try:  # np.linalg.eigh's own gufunc: the same numbers without the wrapper's errstate overhead
    from numpy.linalg import _umath_linalg

    def _eigh(a: np.ndarray):
        return _umath_linalg.eigh_lo(a, signature="d->dd")
except ImportError:  # pragma: no cover - a numpy without that module
    _eigh = np.linalg.eigh


@njit(cache=True, nogil=True)
def _resample(P, n=RING + 1, seg=None):
    """P (d, m): a polyline as coordinate rows, resampled to n points evenly spaced by arc
    length (d, n), as np.linspace + np.interp would. seg: the segment lengths, when known."""
    d, m = P.shape
    if seg is None:
        sg = np.empty(m - 1)
        for i in range(m - 1):
            q = 0.0
            for k in range(d):
                e = P[k, i + 1] - P[k, i]
                q += e * e
            sg[i] = np.sqrt(q)
    else:
        sg = seg
    s = np.empty(m)
    s[0] = 0.0
    for i in range(m - 1):
        s[i + 1] = s[i] + sg[i]
    L = s[m - 1]
    step = L / (n - 1)
    t = np.empty(n)
    for i in range(n):
        t[i] = float(i) * step
    t[n - 1] = L
    out = np.empty((d, n))
    for k in range(d):
        _interp_into(out[k], t, s, P[k])
    return out


@njit(cache=True, nogil=True)
def _turning(x, y, k):
    """Absolute turning angle (radians) at every point of a closed ring over +-k points."""
    n = len(x)
    out = np.empty(n)
    for i in range(n):
        im, ip = (i - k) % n, (i + k) % n
        ax, ay = x[i] - x[im], y[i] - y[im]
        bx, by = x[ip] - x[i], y[ip] - y[i]
        out[i] = abs(np.arctan2(ax * by - ay * bx, ax * bx + ay * by))
    return out


@njit(cache=True, nogil=True)
def _peak_stats(turn, k):
    """(peaks above 35 degrees / 8, share of the turning in the 4 largest peaks, share of
    straight points) over the local maxima (circular window of +-k) above 12 degrees; a plateau
    counts once."""
    n = len(turn)
    ext = np.empty(n + 2 * k)  # the ring with k points wrapped on either side
    for i in range(n + 2 * k):
        ext[i] = turn[(i - k) % n]
    is_pk = np.zeros(n, np.bool_)
    for i in range(n):
        mx = ext[i]
        for o in range(i + 1, i + 2 * k + 1):
            mx = max(mx, ext[o])
        is_pk[i] = turn[i] >= mx and turn[i] > _DEG12
    pk = np.empty(n)
    npk = 0
    for i in range(n):
        if is_pk[i] and not (i > 0 and is_pk[i - 1]):
            pk[npk] = turn[i]
            npk += 1
    for i in range(1, npk):  # (a few peaks: insertion sort)
        q, j = pk[i], i - 1
        while j >= 0 and pk[j] > q:
            pk[j + 1] = pk[j]
            j -= 1
        pk[j + 1] = q
    tot = _psum(turn, 0, n) / (2 * k)  # a corner's turning is spread over ~2k points
    big = 0
    for i in range(npk):
        big += pk[i] > _DEG35
    top = 0.0
    if npk:
        s = 0.0
        for i in range(max(npk - 4, 0), npk):
            s += pk[i]
        top = s / max(tot, 1e-9)
    flat = 0
    for i in range(n):
        flat += turn[i] < _DEG8
    return big / 8.0, top, flat / float(n)


_SPLIT = 134217729.0  # 2^27 + 1, Dekker's split (GEOS DD)


@njit(cache=True, nogil=True)
def _dd_add(ahi, alo, bhi, blo):
    """GEOS DD::selfAdd: double-double a + b."""
    S = ahi + bhi
    T = alo + blo
    e = S - ahi
    f = T - alo
    s = S - e
    t = T - f
    s = (bhi - e) + (ahi - s)
    t = (blo - f) + (alo - t)
    e = s + T
    H = S + e
    h = e + (S - H)
    e = t + h
    zhi = H + e
    return zhi, e + (H - zhi)


@njit(cache=True, nogil=True, inline="always")
def _prod_err(a, b, p):
    """The rounding error of the product p = a * b, by Dekker's split of a and b (as GEOS's DD
    multiply and divide compute it)."""
    c = _SPLIT * a
    ha = c - (c - a)
    ta = a - ha
    c = _SPLIT * b
    hb = c - (c - b)
    tb = b - hb
    return (((ha * hb - p) + ha * tb) + ta * hb) + ta * tb


@njit(cache=True, nogil=True)
def _dd_mul(ahi, alo, bhi, blo):
    """GEOS DD::selfMultiply: double-double a * b."""
    C = ahi * bhi
    c = _prod_err(ahi, bhi, C) + (ahi * blo + alo * bhi)
    zhi = C + c
    return zhi, c + (C - zhi)


@njit(cache=True, nogil=True)
def _orient(p1x, p1y, p2x, p2y, qx, qy):
    """GEOS Orientation::index (CGAlgorithmsDD::orientationIndex): 1 if q is left of p1 -> p2
    (counter-clockwise), -1 if right, 0 if collinear; a floating-point filter, then double-double
    arithmetic (the near-collinear points of a ring's straight sides decide which hull vertices
    GEOS keeps, and its rectangle search depends on them)."""
    detleft = (p1x - qx) * (p2y - qy)
    detright = (p1y - qy) * (p2x - qx)
    det = detleft - detright
    if detleft > 0.0:
        if detright <= 0.0:
            return (det > 0) - (det < 0)
        detsum = detleft + detright
    elif detleft < 0.0:
        if detright >= 0.0:
            return (det > 0) - (det < 0)
        detsum = -detleft - detright
    else:
        return (det > 0) - (det < 0)
    errbound = 1e-15 * detsum
    if det >= errbound or -det >= errbound:
        return (det > 0) - (det < 0)
    dx1 = _dd_add(p2x, 0.0, -p1x, 0.0)
    dy1 = _dd_add(p2y, 0.0, -p1y, 0.0)
    dx2 = _dd_add(qx, 0.0, -p2x, 0.0)
    dy2 = _dd_add(qy, 0.0, -p2y, 0.0)
    m1 = _dd_mul(dx1[0], dx1[1], dy2[0], dy2[1])
    m2 = _dd_mul(dy1[0], dy1[1], dx2[0], dx2[1])
    dhi, dlo = _dd_add(m1[0], m1[1], -m2[0], -m2[1])
    if dhi > 0.0 or (dhi == 0.0 and dlo > 0.0):
        return 1
    if dhi < 0.0 or (dhi == 0.0 and dlo < 0.0):
        return -1
    return 0


@njit(cache=True, nogil=True)
def _hull(x, y):
    """Convex hull of the points as GEOS's ConvexHull gives it: its closed ring (2, h + 1),
    clockwise from the lowest (then leftmost) point, without repeated or collinear points (GEOS:
    a Graham scan; here a monotone chain with the same orientation test, so the same vertices);
    fewer than 4 columns when the points are collinear."""
    n = len(x)
    # sorted by x, then y (a merge sort of the indices)
    idx, buf = np.arange(n), np.empty(n, np.int64)
    w = 1
    while w < n:
        for lo in range(0, n, 2 * w):
            mid, hi = min(lo + w, n), min(lo + 2 * w, n)
            i, j, k = lo, mid, lo
            while i < mid and j < hi:
                a, b = idx[i], idx[j]
                if x[b] < x[a] or (x[b] == x[a] and y[b] < y[a]):
                    buf[k] = b
                    j += 1
                else:
                    buf[k] = a
                    i += 1
                k += 1
            while i < mid:
                buf[k] = idx[i]
                i += 1
                k += 1
            while j < hi:
                buf[k] = idx[j]
                j += 1
                k += 1
        idx, buf = buf, idx
        w *= 2
    ox, oy = x[idx], y[idx]
    H = np.empty(2 * n + 1, np.int64)
    h = 0
    for i in range(n):  # lower chain, counter-clockwise; a collinear or repeated point goes
        while h >= 2 and _orient(ox[H[h - 2]], oy[H[h - 2]], ox[H[h - 1]], oy[H[h - 1]], ox[i], oy[i]) <= 0:
            h -= 1
        H[h] = i
        h += 1
    lo = h + 1
    for i in range(n - 2, -1, -1):  # upper chain
        while h >= lo and _orient(ox[H[h - 2]], oy[H[h - 2]], ox[H[h - 1]], oy[H[h - 1]], ox[i], oy[i]) <= 0:
            h -= 1
        H[h] = i
        h += 1
    h -= 1  # the last repeats the first
    if h < 3:
        return np.empty((2, 0))
    b = 0
    for q in range(1, h):
        if oy[H[q]] < oy[H[b]] or (oy[H[q]] == oy[H[b]] and ox[H[q]] < ox[H[b]]):
            b = q
    R = np.empty((2, h + 1))
    for q in range(h + 1):  # clockwise from there
        p = H[(b - q) % h]
        R[0, q], R[1, q] = ox[p], oy[p]
    return R


@njit(cache=True, nogil=True)
def _ring_area(R):
    """GEOS's Area::ofRing (unsigned) of a closed ring (2, m)."""
    m = R.shape[1]
    if m < 3:
        return 0.0
    x0 = R[0, 0]
    s = 0.0
    for i in range(1, m - 1):
        s += (R[0, i] - x0) * (R[1, i - 1] - R[1, i + 1])
    return abs(s / 2.0)


@njit(cache=True, nogil=True)
def _perp_oriented(p0x, p0y, p1x, p1y, qx, qy):
    """GEOS LineSegment::distancePerpendicularOriented."""
    if p0x == p1x and p0y == p1y:
        return np.sqrt((p0x - qx) * (p0x - qx) + (p0y - qy) * (p0y - qy))
    len2 = (p1x - p0x) * (p1x - p0x) + (p1y - p0y) * (p1y - p0y)
    s = ((p0y - qy) * (p1x - p0x) - (p0x - qx) * (p1y - p0y)) / len2
    d = abs(s) * np.sqrt(len2)
    if _orient(p0x, p0y, p1x, p1y, qx, qy) < 0:
        return -d
    return d


@njit(cache=True, nogil=True)
def _furthest(R, b0x, b0y, b1x, b1y, start, orient):
    """GEOS MinimumAreaRectangle::findFurthestVertex: rotate the caliper while the (oriented)
    distance from the base segment does not decrease."""
    nr = R.shape[1]
    d = _perp_oriented(b0x, b0y, b1x, b1y, R[0, start], R[1, start])
    if orient == 0:
        d = abs(d)
    mx, nxt, imax, inext = d, d, start, start
    while (abs(nxt) >= abs(mx)) if orient == 0 else ((nxt >= mx) if orient == 1 else (nxt <= mx)):
        mx, imax = nxt, inext
        inext = imax + 1
        if inext >= nr - 1:
            inext = 0
        if inext == start:
            break
        nxt = _perp_oriented(b0x, b0y, b1x, b1y, R[0, inext], R[1, inext])
        if orient == 0:
            nxt = abs(nxt)
    return imax


@njit(cache=True, nogil=True)
def _std_line(a, b, c):
    """GEOS Rectangle::createLineForStandardEquation: two points of the line a x + b y = c."""
    if abs(b) > abs(a):
        return 0.0, c / b, 1.0, c / b - a / b
    return c / a, 0.0, c / a - b / a, 1.0


@njit(cache=True, nogil=True)
def _dd_sub_mul(a, b, c, d):
    """a b - c d in double-double, from doubles / double-double pairs (GEOS DD operators)."""
    m1 = _dd_mul(a[0], a[1], b[0], b[1])
    m2 = _dd_mul(c[0], c[1], d[0], d[1])
    return _dd_add(m1[0], m1[1], -m2[0], -m2[1])


@njit(cache=True, nogil=True)
def _dd_div(a, b):
    """GEOS DD::selfDivide, a / b, rounded to a double (DD::doubleValue)."""
    hi, lo = a
    yhi, ylo = b
    C = hi / yhi
    U = C * yhi
    u = _prod_err(C, yhi, U)
    c = ((((hi - U) - u) + lo) - C * ylo) / yhi
    u = C + c
    return u + ((C - u) + c)


@njit(cache=True, nogil=True)
def _line_cross(p, q):
    """GEOS's intersection of the lines through p and q (x0, y0, x1, y1 each): homogeneous
    coordinates in double-double (CGAlgorithmsDD::intersection); NaN if parallel."""
    p1x, p1y, p2x, p2y = (p[0], 0.0), (p[1], 0.0), (p[2], 0.0), (p[3], 0.0)
    q1x, q1y, q2x, q2y = (q[0], 0.0), (q[1], 0.0), (q[2], 0.0), (q[3], 0.0)
    px = _dd_add(p1y[0], 0.0, -p2y[0], 0.0)
    py = _dd_add(p2x[0], 0.0, -p1x[0], 0.0)
    pw = _dd_sub_mul(p1x, p2y, p2x, p1y)
    qx = _dd_add(q1y[0], 0.0, -q2y[0], 0.0)
    qy = _dd_add(q2x[0], 0.0, -q1x[0], 0.0)
    qw = _dd_sub_mul(q1x, q2y, q2x, q1y)
    x = _dd_sub_mul(py, qw, qy, pw)
    y = _dd_sub_mul(qx, pw, px, qw)
    w = _dd_sub_mul(px, qy, qx, py)
    xi, yi = _dd_div(x, w), _dd_div(y, w)
    if not (np.isfinite(xi) and np.isfinite(yi)):
        return np.nan, np.nan
    return xi, yi


@njit(cache=True, nogil=True)
def _min_rectangle(R):
    """GEOS's minimum-area rectangle of a convex ring R (clockwise, closed; MinimumAreaRectangle,
    rotating calipers over the edges, the first of equal areas), with its quirks (on a thin
    shape its caliper walk can stop early, giving a smaller, even degenerate, rectangle): (its
    area, and corners p0, p1, p3 as rows of (3, 2): p1 - p0 and p3 - p0 are its sides)."""
    nr = R.shape[1]
    best = np.inf
    bi = bd = bl = br = -1
    diam = left = 1
    right = -1
    for i in range(nr - 1):
        b0x, b0y, b1x, b1y = R[0, i], R[1, i], R[0, i + 1], R[1, i + 1]
        diam = _furthest(R, b0x, b0y, b1x, b1y, diam, 0)
        dx, dy = R[0, diam], R[1, diam]
        # LineSegment::project of the diameter point onto the base line
        if (dx == b0x and dy == b0y) or (dx == b1x and dy == b1y):
            px, py = dx, dy
        else:
            ex, ey = b1x - b0x, b1y - b0y
            r = ((dx - b0x) * ex + (dy - b0y) * ey) / (ex * ex + ey * ey)
            px, py = b0x + r * (b1x - b0x), b0y + r * (b1y - b0y)
        left = _furthest(R, px, py, dx, dy, left, 1)
        if i == 0:
            right = diam
        right = _furthest(R, px, py, dx, dy, right, -1)
        w = abs(_perp_oriented(px, py, dx, dy, R[0, left], R[1, left])) + abs(
            _perp_oriented(px, py, dx, dy, R[0, right], R[1, right]))
        area = np.sqrt((px - dx) * (px - dx) + (py - dy) * (py - dy)) * w
        if area < best:
            best, bi, bd, bl, br = area, i, diam, left, right
    # Rectangle::createFromSidePts: the side lines through the base edge, the opposite point
    # and the left / right points, corners at their intersections (or at an input point), all
    # with GEOS's arithmetic (a degenerate rectangle's sides are its rounding)
    brx, bry, blx, bly = R[0, bi], R[1, bi], R[0, bi + 1], R[1, bi + 1]
    ox, oy, lx, ly, rx, ry = R[0, bd], R[1, bd], R[0, bl], R[1, bl], R[0, br], R[1, br]
    dx, dy = blx - brx, bly - bry
    base = _std_line(-dy, dx, dx * bry - dy * brx)
    opp = _std_line(-dy, dx, dx * oy - dy * ox)
    left = _std_line(-dx, -dy, -dy * ly - dx * lx)
    right = _std_line(-dx, -dy, -dy * ry - dx * rx)
    P = np.empty((3, 2))
    if rx == brx and ry == bry:
        P[0, 0], P[0, 1] = brx, bry
    else:
        P[0, 0], P[0, 1] = _line_cross(base, right)
    if lx == blx and ly == bly:
        P[1, 0], P[1, 1] = blx, bly
    else:
        P[1, 0], P[1, 1] = _line_cross(base, left)
    if rx == ox and ry == oy:
        P[2, 0], P[2, 1] = ox, oy
    else:
        P[2, 0], P[2, 1] = _line_cross(opp, right)
    return best, P


@njit(cache=True, nogil=True)
def _seg_dist(px, py, ax, ay, bx, by):
    """GEOS Distance::pointToSegment."""
    if ax == bx and ay == by:
        return np.sqrt((px - ax) * (px - ax) + (py - ay) * (py - ay))
    len2 = (bx - ax) * (bx - ax) + (by - ay) * (by - ay)
    r = ((px - ax) * (bx - ax) + (py - ay) * (by - ay)) / len2
    if r <= 0.0:
        return np.sqrt((px - ax) * (px - ax) + (py - ay) * (py - ay))
    if r >= 1.0:
        return np.sqrt((px - bx) * (px - bx) + (py - by) * (py - by))
    s = ((ay - py) * (bx - ax) - (ax - px) * (by - ay)) / len2
    return abs(s) * np.sqrt(len2)


@njit(cache=True, nogil=True)
def _dp_levels(x, y, stack):
    """GEOS DouglasPeuckerLineSimplifier on the line (x, y) for every tolerance at once (a
    closed ring comes with its first point repeated last; both ends are kept): a section (i, j)
    splits at the first of its farthest points from the chord (distance to the point for a chord
    of length 0) when that distance is above the tolerance, and the split point does not depend
    on the tolerance; so point k stays at tolerance tol iff level[k] > tol, level[k] being the
    least of those distances over the sections that led to it. (An explicit stack: numba's
    cache does not keep recursive functions.)"""
    n = len(x)
    level = np.full(n, -1.0)
    level[0] = level[n - 1] = np.inf
    stack[0, 0], stack[0, 1] = 0, n - 1
    lim = np.empty(n)  # the least distance above each stacked section
    lim[0] = np.inf
    top = 1
    while top:
        top -= 1
        i, j, above = stack[top, 0], stack[top, 1], lim[top]
        if i + 1 >= j:
            continue
        dmax, imax = -1.0, i
        for k in range(i + 1, j):
            d = _seg_dist(x[k], y[k], x[i], y[i], x[j], y[j])
            if d > dmax:
                dmax, imax = d, k
        lv = min(above, dmax)
        level[imax] = lv
        stack[top, 0], stack[top, 1], lim[top] = i, imax, lv
        stack[top + 1, 0], stack[top + 1, 1], lim[top + 1] = imax, j, lv
        top += 2
    return level


@njit(cache=True, nogil=True)
def _dp_keep(x, y, tol, keep, stack):
    """keep[i]: whether point i of the line (x, y) stays in GEOS's Douglas-Peucker
    simplification at tolerance tol (see _dp_levels)."""
    level = _dp_levels(x, y, stack)
    for i in range(len(x)):
        keep[i] = level[i] > tol


@njit(cache=True, nogil=True)
def _corners(x, y, idx, m):
    """Corners of a simplified closed ring (the m kept points idx[:m], the last repeating the
    first): vertices where it turns by 20 degrees or more (Douglas-Peucker never drops a point it
    split at, so a vertex may sit mid-side); the side into the first vertex is the one into the
    closing point."""
    cnt = 0
    for v in range(m - 1):
        a0, a1 = (idx[m - 2], idx[m - 1]) if v == 0 else (idx[v - 1], idx[v])
        b0, b1 = idx[v], idx[v + 1]
        ax, ay = x[a1] - x[a0], y[a1] - y[a0]
        bx, by = x[b1] - x[b0], y[b1] - y[b0]
        cr, dt = ax * by - ay * bx, ax * bx + ay * by
        # (plainly below or above 20 degrees without the arctangent; near it, the arctangent)
        if dt > 0.0 and abs(cr) < 0.99 * _TAN20 * dt:
            continue
        if dt < 0.0 or (dt > 0.0 and abs(cr) > 1.01 * _TAN20 * dt) or abs(np.arctan2(cr, dt)) >= _DEG20:
            cnt += 1
    return cnt


@njit(cache=True, nogil=True)
def _centred_outline(P):
    """The top stroke P (3, n) resampled to RING + 1 points by arc length, smoothed and centred:
    (its path length, the points (3, RING + 1)); length 0 when it has none."""
    R1 = RING + 1
    n = P.shape[1]
    seg = np.empty(n - 1)
    for i in range(n - 1):
        d0, d1, d2 = P[0, i + 1] - P[0, i], P[1, i + 1] - P[1, i], P[2, i + 1] - P[2, i]
        seg[i] = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    L = _psum(seg, 0, n - 1)
    c = np.empty((3, R1))
    if L <= 1e-6:
        return 0.0, c
    Q = _resample(P, R1, seg)
    # against jitter: a light [1 2 1] smoothing along the stroke (twice)
    tmp = np.empty(R1)
    for _ in range(2):
        for k in range(3):
            for i in range(1, R1 - 1):
                tmp[i] = 0.25 * Q[k, i - 1] + 0.5 * Q[k, i] + 0.25 * Q[k, i + 1]
            Q[k, 1:R1 - 1] = tmp[1:R1 - 1]
    for k in range(3):
        mk = _psum(Q[k], 0, R1) * (1.0 / R1)
        for i in range(R1):
            c[k, i] = Q[k, i] - mk
    return L, c


@njit(cache=True, nogil=True)
def _outline_kernel(c, w3, V3, L, n_strokes, coarse_t, dp_tols, dp_pos, dp_k, ring_out):
    """outline_features from the centred outline c (3, RING + 1) of path length L and its
    principal axes (w3, V3: eigh of c c'): GEO_FEATURES float64. Fills ring_out (3, RING): the
    closed in-plane ring the fits use (rows x, y) and 1 where a point lies on the straight
    bridge that closes the gap (row 2; the outline model's input, outline_model.py)."""
    R1 = RING + 1
    f = np.zeros(GEO_FEATURES)
    sv0, sv1, sv2 = np.sqrt(max(w3[2], 0.0)), np.sqrt(max(w3[1], 0.0)), np.sqrt(max(w3[0], 0.0))
    f[0] = sv2 / max(sv0, 1e-12)
    f[1] = abs(V3[1, 0])
    f[21] = min(n_strokes, 6) / 6
    vt = np.empty((2, 3))
    for k in range(3):
        vt[0, k], vt[1, k] = V3[k, 2], V3[k, 1]
    uv = np.dot(vt, c)  # the outline in its own plane (BLAS, as numpy's matmul)
    u, v = uv[0], uv[1]
    # closedness: an overshoot is cut where the last 45% comes back nearest to the start
    d0 = np.empty(R1)
    for i in range(R1):
        d0[i] = np.sqrt((u[i] - u[0]) ** 2 + (v[i] - v[0]) ** 2)
    lo = int(0.55 * RING)
    j = lo
    for i in range(lo + 1, R1):
        if d0[i] < d0[j]:
            j = i
    # (only where it does come back: an open arc has no overshoot to cut)
    over = (RING - j) / RING if d0[j] < min(d0[RING] - 1e-12, 0.15 * L) else 0.0
    if over > 0:
        # and only where the part after it runs back over the start of the stroke: an H or a
        # dumbbell drawn from its waist comes back near its start half-way, with no overshoot
        m = R1 - j
        worst = 0.0
        for a in range(j, R1):
            best = np.inf
            for b in range(m + 8):
                g = (u[a] - u[b]) ** 2 + (v[a] - v[b]) ** 2
                best = min(best, g)
            worst = max(worst, best)
        if worst > (OVER_FOLLOW * L) ** 2:
            over = 0.0
    end = j if over > 0 else RING
    f[2] = min(d0[end] / L, 1.0)
    f[3] = over
    loop = np.empty((2, end + 2))  # the outline, closed
    for i in range(end + 1):
        loop[0, i], loop[1, i] = u[i], v[i]
    loop[0, end + 1], loop[1, end + 1] = u[0], v[0]
    rr = _resample(loop, R1)
    ring = np.empty((2, RING))
    for i in range(RING):
        ring[0, i], ring[1, i] = rr[0, i], rr[1, i]
    drawn = 0.0  # path length of the drawn part of the loop; the rest is the closing bridge
    for i in range(end):
        drawn += np.sqrt((u[i + 1] - u[i]) ** 2 + (v[i + 1] - v[i]) ** 2)
    total = drawn + d0[end]
    for i in range(RING):
        ring_out[0, i], ring_out[1, i] = ring[0, i], ring[1, i]
        ring_out[2, i] = 1.0 if i * total > drawn * RING + 1e-12 * total else 0.0
    x, y = ring[0], ring[1]
    diam = np.sqrt(sv0 ** 2 + sv1 ** 2) / np.sqrt(R1) * 2.5 + 1e-12
    # the drawing's size in metres: jitter, tremor and hooks weigh more on a small drawing
    f[22] = np.log(max(diam, 1e-3))
    # per edge i -> i + 1 (loops rather than array expressions: a kernel quicker to compile)
    cr, sx, sy = np.empty(RING), np.empty(RING), np.empty(RING)
    qxx, qyy, qxy = np.empty(RING), np.empty(RING), np.empty(RING)
    for i in range(RING):
        x0, y0 = x[i], y[i]
        x1, y1 = (x[i + 1], y[i + 1]) if i + 1 < RING else (x[0], y[0])
        cr[i] = x0 * y1 - x1 * y0
        sx[i], sy[i] = x0 + x1, y0 + y1
        qxx[i] = x0 * x0 + x1 * x1 + sx[i] * sx[i]
        qyy[i] = y0 * y0 + y1 * y1 + sy[i] * sy[i]
        qxy[i] = x0 * y0 + x1 * y1 + sx[i] * sy[i]
    A = _psum(cr, 0, RING) / 2
    if abs(A) < 1e-3 * diam * diam:  # a line or a stroke folded onto itself: no outline
        f[8:13] = 1.0
        return f
    # centroid and second moments of the enclosed region (shoelace, per edge u -> u1:
    # sum cr (u + u1) / 6A and sum cr (u u' + u1 u1' + (u + u1)(u + u1)') / 24A), and the
    # ellipse with the same moments
    cx, cy = np.dot(cr, sx) / (6 * A), np.dot(cr, sy) / (6 * A)
    sxx = np.dot(cr, qxx) / (24 * A) - cx * cx
    syy = np.dot(cr, qyy) / (24 * A) - cy * cy
    sxy = np.dot(cr, qxy) / (24 * A) - cx * cy
    S2 = np.empty((2, 2))
    S2[0, 0], S2[0, 1], S2[1, 0], S2[1, 1] = sxx, sxy, sxy, syy
    w, V = np.linalg.eigh(S2)
    ax0, ax1 = 2 * np.sqrt(max(w[0], 1e-18)), 2 * np.sqrt(max(w[1], 1e-18))
    # the normalised radius of the outline and of its coarse version
    M = np.empty((2, 2))
    M[0, 0], M[0, 1], M[1, 0], M[1, 1] = V[0, 0] / ax0, V[1, 0] / ax0, V[0, 1] / ax1, V[1, 1] / ax1
    both = np.empty((2, 2 * RING))
    coarse = np.dot(ring, coarse_t)
    for i in range(RING):
        both[0, i], both[1, i] = x[i], y[i]
        both[0, RING + i], both[1, RING + i] = coarse[0, i], coarse[1, i]
    Lxy = np.dot(np.asfortranarray(M), both)
    m0 = M[0, 0] * cx + M[0, 1] * cy
    m1 = M[1, 0] * cx + M[1, 1] * cy
    dev = np.empty(2 * RING)
    for i in range(2 * RING):
        lx, ly = Lxy[0, i] - m0, Lxy[1, i] - m1
        dev[i] = abs(np.sqrt(lx * lx + ly * ly) - 1)
    f[6] = _psum(dev, 0, RING) * (1.0 / RING)
    f[23] = _psum(dev, RING, RING) * (1.0 / RING)
    f[7], f[24] = dev[0], dev[RING]
    for i in range(RING):
        f[7], f[24] = max(f[7], dev[i]), max(f[24], dev[RING + i])
    f[20] = np.log(ax1 / max(ax0, 1e-12))
    area = abs(A)
    # k-corner fits (below) start the ring at its sharpest turn: Douglas-Peucker keeps the first
    # point, which must not add a corner in the middle of a side
    turn4 = _turning(x, y, 4)
    r0 = int(np.argmax(turn4))
    cx_, cy_ = np.empty(R1), np.empty(R1)  # the ring from there, closed
    for i in range(RING):
        cx_[i], cy_[i] = x[(i + r0) % RING], y[(i + r0) % RING]
    cx_[RING], cy_[RING] = cx_[0], cy_[0]
    xr, yr = cx_[:RING], cy_[:RING]
    H = _hull(xr, yr)
    ha = _ring_area(H)
    f[19] = area / max(ha, 1e-18)
    if H.shape[1] >= 4:
        ra, rb = _min_rectangle(H)
        # (the rectangle holds the hull; GEOS can return a degenerate one for a thin triangle)
        f[4] = min(area / max(ra, ha, 1e-18), 1.0)
        # largest distance to the rectangle's boundary, in the rectangle's frame (its sides
        # p1 - p0 and p3 - p0), from the ring's even points
        E = np.empty((2, 2))
        E[0, 0], E[0, 1], E[1, 0], E[1, 1] = rb[1, 0] - rb[0, 0], rb[1, 1] - rb[0, 1], rb[2, 0] - rb[0, 0], rb[2, 1] - rb[0, 1]
        ln0 = np.sqrt(E[0, 0] * E[0, 0] + E[0, 1] * E[0, 1])
        ln1 = np.sqrt(E[1, 0] * E[1, 0] + E[1, 1] * E[1, 1])
        E[0] /= max(ln0, 1e-12)
        E[1] /= max(ln1, 1e-12)
        D = np.empty((2, RING // 2))
        for i in range(RING // 2):
            D[0, i], D[1, i] = x[2 * i] - rb[0, 0], y[2 * i] - rb[0, 1]
        l01 = np.dot(E, D)  # (BLAS, as numpy's matmul)
        worst = -np.inf
        for i in range(RING // 2):
            l0, l1 = l01[0, i], l01[1, i]
            dd = min(min(abs(l0), abs(l0 - ln0)), min(abs(l1), abs(l1 - ln1)))
            worst = max(worst, dd)
        f[5] = worst / diam
    else:
        f[4] = min(area / max(ha, 1e-18), 1.0)
        f[5] = 1.0
    level = _dp_levels(cx_, cy_, np.empty((R1, 2), np.int64))
    idx = np.empty(R1, np.int64)
    counts = np.empty(len(dp_tols), np.int64)
    for t in range(len(dp_tols)):
        tol = dp_tols[t] * diam
        m = 0
        for i in range(R1):
            if level[i] > tol:
                idx[m] = i
                m += 1
        counts[t] = _corners(cx_, cy_, idx, m)
    for q in range(len(dp_k)):
        f[8 + q] = 1.0
        for t in range(len(dp_tols)):
            if counts[t] <= dp_k[q]:
                f[8 + q] = dp_pos[t]
                break
    # corners from the turning at two arc-length scales (about 3% and 6% of the perimeter)
    t4 = np.empty(RING)
    for i in range(RING):
        t4[i] = turn4[(i + r0) % RING]
    f[13], f[14], f[15] = _peak_stats(t4, 4)
    f[16], f[17], f[18] = _peak_stats(_turning(xr, yr, 8), 8)
    return f


def top_stroke(strokes: list[np.ndarray]) -> np.ndarray | None:
    cand = [np.asarray(s, dtype=np.float64) for s in strokes if len(s) >= 3]
    if not cand:
        return None
    rows = [np.ascontiguousarray(s.T) for s in cand]
    ext = [r.max(axis=1) - r.min(axis=1) for r in rows]
    return cand[outline_index([float(r[1].mean()) for r in rows], [max(e[0], e[2]) for e in ext],
                              [e[1] for e in ext])]


def outline_features(strokes: list[np.ndarray], top: np.ndarray | None = None,
                     ring: np.ndarray | None = None) -> np.ndarray | None:
    """GEO_FEATURES floats describing the top stroke as an outline (see the module docstring);
    None when there is no stroke of 3+ points with length. `top`: that stroke already
    decluttered and resampled (features.classifier_features(..., keep) gives it), to save time.
    `ring`: a float64 (3, RING) array to receive the closed ring the fits use (_outline_kernel)."""
    if top is None or len(top) < 3:
        top = top_stroke(strokes)
        if top is None:
            return None
        top = declutter_stroke(top)  # dense jittery samples: averaged
    P = np.ascontiguousarray(np.asarray(top, dtype=np.float64).T)  # coordinate rows (3, n)
    L, c = _centred_outline(P)
    if L <= 1e-6:
        return None
    # principal axes (cheaper than an SVD of the points), with numpy's BLAS and LAPACK: the
    # axes decide the ring's last bits, and GEOS-exact steps below (hull, Douglas-Peucker) can
    # turn a last bit into a different discrete outcome
    w3, V3 = _eigh(c @ c.T)
    if ring is None:
        ring = np.empty((3, RING))
    f = _outline_kernel(c, w3, V3, L, len(strokes), _COARSE_T, _DP_TOLS, _DP_POS, _DP_K, ring)
    return f.astype(np.float32)


class MassArbiter:
    """Second opinion among the mass types: a small MLP (tanh hidden layer) over
    x = [(geo - mean) / std, log(p_lstm(mass_i) / p_lstm(masses)), log p_outline(mass_i) (where
    fitted with the outline model)], softmax over `classes` after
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
        # fitted with the outline model's opinion (outline_model.py) as inputs too
        self.uses_outline = any(str(n).startswith("outline_log_") for n in meta.get("inputs", ()))

    @staticmethod
    def inputs(geo: np.ndarray, p_mass: np.ndarray, outline_log: np.ndarray | None = None) -> np.ndarray:
        pm = np.maximum(np.asarray(p_mass, np.float64), 1e-6)
        parts = [np.asarray(geo, np.float64), np.log(pm / pm.sum())]
        if outline_log is not None:
            parts.append(np.asarray(outline_log, np.float64))
        return np.concatenate(parts)

    def probs(self, x: np.ndarray) -> np.ndarray:
        h = np.tanh(((x - self.mean) / self.std) @ self.W1 + self.b1)
        z = h @ self.W2 + self.b2 + self.log_prior
        e = np.exp(z - z.max())
        return e / e.sum()
