"""Footprint fitting and polygon helpers (engine/geometry/fitting.py, polygon.py)."""
from __future__ import annotations

import numpy as np
import pytest

from buildingsketch.engine.geometry import fitting as ft
from buildingsketch.engine.geometry import polygon as pg
from buildingsketch.engine.geometry import synth


def test_orientation_convention_is_right_hand_about_y():
    # x -> -z is counter-clockwise seen from above (rotation axis +Y)
    sq = np.array([[1.0, 0.0], [0.0, -1.0], [-1.0, 0.0], [0.0, 1.0]])
    assert pg.area_from_above(sq) > 0
    assert pg.area_from_above(sq[::-1]) < 0
    n = pg.outward_normals(sq)
    mids = 0.5 * (sq + np.roll(sq, -1, axis=0))
    assert ((n * mids).sum(1) > 0).all()


def test_rectangle_fit_on_noisy_loop():
    rng = np.random.default_rng(1)
    for _ in range(10):
        truth = synth.rectangle(rng)
        s = synth.noisy_loop(truth, 0.2, rng)
        rect, fr = ft.fit_rectangle(ft.trim_loop(s[:, [0, 2]]))
        assert rect.shape == (4, 2) and pg.area_from_above(rect) > 0
        assert pg.iou(rect, truth) > 0.9


def test_rectangle_fit_rejects_collinear_and_coincident():
    line = np.column_stack([np.linspace(0, 1, 20), np.zeros(20)])
    with pytest.raises(ft.FitError):
        ft.fit_rectangle(line)
    with pytest.raises(ft.FitError):
        ft.fit_rectangle(np.zeros((10, 2)))


def test_ellipse_fit_recovers_parameters():
    rng = np.random.default_rng(2)
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    a, b, ang, c = 0.2, 0.1, 0.6, np.array([0.05, -0.1])
    x, y = a * np.cos(t), b * np.sin(t)
    pts = np.stack([np.cos(ang) * x - np.sin(ang) * y, np.sin(ang) * x + np.cos(ang) * y], 1) + c
    e = ft.fit_ellipse(pts + rng.normal(0, 0.0015, pts.shape))
    assert np.linalg.norm(e["center"] - c) < 0.003
    assert abs(e["a"] - a) / a < 0.03 and abs(e["b"] - b) / b < 0.03
    assert abs(((e["angle"] - ang + np.pi / 2) % np.pi) - np.pi / 2) < 0.05
    poly = ft.ellipse_polygon(e["center"], e["a"], e["b"], e["angle"], 48)
    assert len(poly) == 48 and pg.area_from_above(poly) > 0


def test_ellipse_fit_rejects_degenerate():
    with pytest.raises(ft.FitError):
        ft.fit_ellipse(np.column_stack([np.linspace(0, 1, 30), np.linspace(0, 2, 30)]))
    with pytest.raises(ft.FitError):
        ft.fit_ellipse(np.full((30, 2), np.nan))


def _labels_for(poly_loop, corners, n_per_edge):
    """Exact labels for a densified polygon: corners (0) at vertices, lines (1) between."""
    pts, lab = [], []
    m = len(poly_loop)
    for i in range(m):
        a, b = poly_loop[i], poly_loop[(i + 1) % m]
        for k in range(n_per_edge):
            t = k / n_per_edge
            pts.append(a + t * (b - a))
            lab.append(0 if k < 2 or k > n_per_edge - 3 else 1)
    return np.array(pts), np.array(lab)


def test_freeform_outline_from_labels_lines_meet_at_corners():
    L = np.array([[0, 0], [0.3, 0], [0.3, 0.1], [0.1, 0.1], [0.1, 0.25], [0, 0.25]], dtype=float)
    L = pg.ensure_ccw(L)
    pts, lab = _labels_for(L, None, 30)
    rng = np.random.default_rng(3)
    poly, desc = ft.freeform_outline(pts + rng.normal(0, 0.001, pts.shape), lab)
    assert len(poly) == 6
    assert all(d["kind"] == "line" for d in desc)
    assert pg.iou(poly, L) > 0.95
    assert pg.area_from_above(poly) > 0


def test_freeform_outline_curves_and_short_runs():
    t = np.linspace(0, 2 * np.pi, 150, endpoint=False)
    circ = np.stack([0.1 * np.cos(t), 0.1 * np.sin(t)], 1)
    lab = np.full(150, ft.CURVE)
    lab[[10, 11, 60]] = ft.LINE  # runs shorter than 3 points are dropped
    poly, desc = ft.freeform_outline(circ, lab)
    truth = circ
    assert pg.iou(poly, truth) > 0.97
    assert pg.is_simple(poly)


def test_freeform_outline_rejects_self_intersection():
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    eight = np.stack([0.1 * np.sin(t), 0.1 * np.sin(t) * np.cos(t)], 1)  # figure eight
    with pytest.raises(ft.FitError):
        ft.freeform_outline(eight, np.full(200, ft.CURVE))


def test_fallback_segmenter_finds_corners():
    sq = pg.ensure_ccw(np.array([[0, 0], [0.2, 0], [0.2, 0.2], [0, 0.2]], dtype=float))
    pts, _ = _labels_for(sq, None, 40)
    lab = ft.fallback_segment(np.column_stack([pts[:, 0], np.zeros(len(pts)), pts[:, 1]]))
    runs = ft._runs(lab.astype(np.int64))
    assert sum(1 for l, _, _ in runs if l == ft.CORNER) == 4
    assert all(l in (ft.CORNER, ft.LINE) for l, _, _ in runs)
    t = np.linspace(0, 2 * np.pi, 120, endpoint=False)
    circ = np.stack([0.1 * np.cos(t), np.zeros(120), 0.1 * np.sin(t)], 1)
    assert (ft.fallback_segment(circ) == ft.CURVE).all()


def test_trim_loop_cuts_overshoot():
    t = np.linspace(0, 2.4 * np.pi, 240)
    loop = np.stack([np.cos(t), np.sin(t)], 1)
    trimmed = ft.trim_loop(loop)
    assert len(trimmed) < 220
    assert np.linalg.norm(trimmed[-1] - trimmed[0]) < 0.05
    assert ft.loop_gap(loop) < 0.01


def test_offset_edges():
    sq = pg.ensure_ccw(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float))
    out = pg.offset_edges(sq, 0.1)
    assert abs(pg.area_from_above(out) - 1.44) < 1e-9
    inn = pg.offset_edges(sq, [-0.1, 0, 0, 0])
    assert abs(pg.area_from_above(inn) - 0.9) < 1e-9
    assert pg.offset_edges(sq, -0.6) is None  # folds
