"""geometry.outline_features' numba kernels against the numpy + shapely code they replaced.

tests/data/outline_features_truth.npz: 160 inputs with the GEO_FEATURES float32 outputs of
outline_features at commit 43c8e98 (numpy + shapely / GEOS 3.14): the tops of real drawings
(evaluation.shifted_set(reg, 7, seed=31337) and negative_set(reg, 10, seed=4711), as
features.classifier_features keeps them, stored as float32-exact doubles), and made-up strokes
through the top=None path and with a given top: open arcs, a figure 8, a line, a stroke folded onto
itself, triangles, squares (also given as their corners only, or with collinear points),
hexagons, 1 cm and 5 m shapes, overshoots, an H and a dumbbell drawn from the waist, slivers, a
dot, dense jittery strokes, jittered and tilted copies. The kernels reproduce GEOS's hull,
minimum-area rectangle and Douglas-Peucker, so shapely is the reference below.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

shapely = pytest.importorskip("shapely")

from buildingsketch.engine.recognition import geometry as G  # noqa: E402

TRUTH = Path(__file__).parent / "data" / "outline_features_truth.npz"
# the kernels port GEOS 3.14's algorithms (before 3.12 its rotated rectangle was another one)
geos_3_12 = pytest.mark.skipif(shapely.geos_version < (3, 12, 0), reason="GEOS before 3.12")


def _truth_cases():
    d = np.load(TRUTH)
    sp, ss, sc = d["stroke_points"], d["stroke_sizes"], d["stroke_counts"]
    tp, ts = d["top_points"], d["top_sizes"]
    so = np.concatenate([[0], np.cumsum(ss)])
    k = to = 0
    for i in range(len(sc)):
        strokes = [sp[so[k + q]:so[k + q + 1]] for q in range(sc[i])]
        k += sc[i]
        top = None
        if ts[i] >= 0:
            top = tp[to:to + ts[i]]
            to += ts[i]
        yield strokes, top, (None if d["is_none"][i] else d["features"][i])


def test_outline_features_equal_the_stored_truth():
    n = worst = 0
    for strokes, top, ref in _truth_cases():
        got = G.outline_features(strokes, top)
        if ref is None:
            assert got is None
            continue
        assert got is not None and got.dtype == np.float32 and got.shape == (G.GEO_FEATURES,)
        worst = max(worst, float(np.abs(got.astype(np.float64) - ref).max()))
        # the discrete fits exactly
        assert np.array_equal(got[8:13], ref[8:13])
        n += 1
    assert n > 150
    assert worst <= 1e-5


def _point_sets(rng, count):
    """Random point sets: round and thin clouds, rings with straight (nearly collinear) sides,
    grid points (exact collinearity and ties), repeated points."""
    for t in range(count):
        kind = t % 5
        if kind == 0:
            P = rng.normal(size=(rng.integers(3, 80), 2)) * [1.0, rng.uniform(0.01, 1.0)]
        elif kind == 1:  # a polygon's sides resampled: near-collinear runs
            k = rng.integers(3, 9)
            a = np.sort(rng.uniform(0, 2 * np.pi, k))
            V = np.stack([np.cos(a), np.sin(a) * rng.uniform(0.05, 1)], 1)
            V = np.vstack([V, V[:1]])
            s = np.concatenate([[0], np.cumsum(np.hypot(*np.diff(V, axis=0).T))])
            tt = np.linspace(0, s[-1], 128)
            P = np.stack([np.interp(tt, s, V[:, 0]), np.interp(tt, s, V[:, 1])], 1)
        elif kind == 2:  # grid points
            P = rng.integers(0, 6, size=(rng.integers(3, 40), 2)).astype(np.float64) * 0.1
        elif kind == 3:  # a thin sliver (GEOS's rectangle search can stop early there)
            x = rng.uniform(-1, 1, 60)
            P = np.stack([x, 1e-3 * rng.normal(size=60) + 0.2 * x], 1)
        else:  # repeated points
            P = rng.normal(size=(20, 2))
            P = P[rng.integers(0, 20, 50)]
        yield P * 10 ** rng.uniform(-2, 1) + rng.uniform(-1, 1, 2)


@geos_3_12
def test_hull_and_minimum_rectangle_equal_shapely():
    rng = np.random.default_rng(11)
    checked = 0
    for P in _point_sets(rng, 1500):
        x, y = np.ascontiguousarray(P[:, 0]), np.ascontiguousarray(P[:, 1])
        H = G._hull(x, y)
        gh = shapely.convex_hull(shapely.multipoints(P))
        if gh.geom_type != "Polygon":  # collinear / fewer than 3 distinct points
            assert H.shape[1] < 4
            continue
        # the same ring as GEOS: clockwise from the lowest point, the same vertices
        assert np.array_equal(H.T, shapely.get_coordinates(gh))
        scale = float(np.abs(P).max()) ** 2
        assert abs(G._ring_area(H) - shapely.area(gh)) <= 1e-9 * scale
        area, corners = G._min_rectangle(H)
        rr = shapely.minimum_rotated_rectangle(gh)
        assert abs(area - shapely.area(rr)) <= 1e-9 * scale
        assert np.allclose(corners, shapely.get_coordinates(rr)[[0, 1, 3]], rtol=0, atol=1e-9 * scale ** 0.5)
        checked += 1
    assert checked > 1000


def _shapely_corner_counts(simp) -> np.ndarray:
    """The replaced code's corner count of simplified closed rings (geometry.py at 43c8e98)."""
    coords, gi = shapely.get_coordinates(simp, return_index=True)
    if not len(coords):
        return np.zeros(len(simp), dtype=np.int64)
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
    return np.bincount(gi[v][turn >= np.radians(20.0)], minlength=len(simp))


def _rings(rng, count):
    """Closed rings of RING points: noisy circles and ellipses, polygons with their sides
    resampled (near-collinear points; exact ties when symmetric), stars, slivers, a ring folded
    onto itself."""
    t = np.linspace(0, 2 * np.pi, G.RING, endpoint=False)
    for i in range(count):
        kind = i % 5
        if kind == 0:
            r = 1 + rng.uniform(0, 0.1) * np.sin(rng.integers(2, 9) * t + rng.uniform(0, 6))
            P = np.stack([r * np.cos(t), rng.uniform(0.1, 1) * r * np.sin(t)], 1)
            P += rng.normal(0, rng.uniform(0, 0.02), P.shape)
        elif kind in (1, 2):
            k = rng.integers(3, 9)
            a = np.linspace(0, 2 * np.pi, k + 1) if kind == 1 else np.append(np.sort(rng.uniform(0, 2 * np.pi, k)), 0)
            a = a + rng.uniform(0, 1) * (kind == 2)
            V = np.stack([np.cos(a), np.sin(a)], 1)
            V[-1] = V[0]
            s = np.concatenate([[0], np.cumsum(np.hypot(*np.diff(V, axis=0).T))])
            tt = np.linspace(0, s[-1], G.RING + 1)[:-1]
            P = np.stack([np.interp(tt, s, V[:, 0]), np.interp(tt, s, V[:, 1])], 1)
            if kind == 2:
                P += rng.normal(0, 0.003, P.shape)
        elif kind == 3:
            r = np.where(np.arange(G.RING) % 16 < 8, 1.0, 0.45)
            P = np.stack([r * np.cos(t), r * np.sin(t)], 1)
        else:
            x = np.cos(t)
            P = np.stack([x, rng.choice([0.0, 1e-4, 0.05]) * np.sin(t)], 1)
        yield np.ascontiguousarray(P * 10 ** rng.uniform(-2, 0.7))


@geos_3_12
def test_douglas_peucker_and_corner_counts_equal_shapely():
    rng = np.random.default_rng(12)
    keep = np.empty(G.RING + 1, np.bool_)
    stack = np.empty((G.RING + 1, 2), np.int64)
    n = 0
    for P in _rings(rng, 400):
        closed = np.vstack([P, P[:1]])
        line = shapely.linestrings(closed)
        diam = float(np.ptp(P, axis=0).max())
        tols = G._DP_TOLS * diam
        simp = shapely.simplify(np.full(len(tols), line, dtype=object), tols, preserve_topology=False)
        ref = _shapely_corner_counts(simp)
        x, y = np.ascontiguousarray(closed[:, 0]), np.ascontiguousarray(closed[:, 1])
        for j, tol in enumerate(tols):
            G._dp_keep(x, y, tol, keep, stack)
            # the same kept points as GEOS, and the same corners
            assert np.array_equal(closed[keep], shapely.get_coordinates(simp[j]))
            kept = np.flatnonzero(keep)
            assert G._corners(x, y, kept, len(kept)) == ref[j]
            n += 1
    assert n == 400 * len(G._DP_TOLS)


def test_pairwise_sum_and_interp_equal_numpy():
    rng = np.random.default_rng(13)
    for m in list(range(1, 300)) + [1000, 4097]:
        a = rng.normal(size=m) * 10 ** rng.uniform(-3, 3, m)
        assert G._psum(a, 0, m) == a.sum()
    p = np.cumsum(rng.normal(size=(40, 3)), axis=0)
    p[5] = p[4]  # a zero-length step
    P = np.ascontiguousarray(p.T)
    seg = np.sqrt((np.diff(P, axis=1) ** 2).sum(axis=0))
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.arange(G.RING + 1) * (s[-1] / G.RING)
    t[-1] = s[-1]
    assert np.array_equal(G._resample(P), np.stack([np.interp(t, s, P[k]) for k in range(3)]))
