"""Invariance to sampling: one shape, sampled any way, gets one label (the recognizer resamples
internally); clean stairs waves at any angle in their vertical plane are stairs."""
from __future__ import annotations

import numpy as np
import pytest

from buildingsketch.engine.bench.recognition import sampling_variants
from buildingsketch.engine.recognition import get_recognizer
from buildingsketch.engine.recognition import features as F
from buildingsketch.engine.recognition.data import builtin_registry


@pytest.fixture(scope="module")
def rec():
    return get_recognizer(builtin_registry())


def _edges(v, k, y=0.3):
    v = np.vstack([v, v[:1]])
    pts = [v[:1]] + [a + (b - a) * (np.arange(1, k + 1) / k)[:, None] for a, b in zip(v[:-1], v[1:])]
    p = np.concatenate(pts)
    return np.stack([p[:, 0], np.full(len(p), y), p[:, 1]], 1)


def test_features_do_not_depend_on_points_per_edge():
    sq = np.array([[0, 0], [0.2, 0], [0.2, 0.2], [0, 0.2]], float)
    ref = F.classifier_features([_edges(sq, 1)], (52, 10, 102))
    for k in (5, 10, 20, 40, 80):
        f = F.classifier_features([_edges(sq, k)], (52, 10, 102))
        assert np.abs(f - ref).max() < 0.05, k


@pytest.mark.parametrize("k", range(16))
def test_one_label_for_every_sampling(rec, k):
    """A square / hexagon / T / ellipse as its corners only, 5-80 points per edge, and sampled
    in time at 30-240 Hz: every variant gets the same, right label."""
    truth, variants = sampling_variants()[k]
    labels = [p.label for p in rec.predict_many(variants)]
    assert labels == [truth] * len(labels), labels


def test_square_from_corner_points_and_mouse(rec):
    sq = np.array([[0, 0], [0.15, 0], [0.15, 0.1], [0, 0.1]], float)
    corners = _edges(sq, 1)
    assert rec.predict([corners]).label == "cuboid"
    # a mouse: pixel-quantised, many repeated points at the corners
    rep = np.repeat(_edges(sq, 30), np.random.default_rng(0).integers(1, 4, 121), axis=0)
    assert rec.predict([np.round(rep / 0.0007) * 0.0007]).label == "cuboid"


@pytest.mark.parametrize("angle", [0, 20, 45, 70, 90])
@pytest.mark.parametrize("zigzag", [False, True])
def test_stairs_wave_at_any_angle(rec, angle, zigzag):
    L, periods = 0.3, 3
    if zigzag:
        k = 2 * periods
        u = np.arange(k + 1) / k * L
        v = np.where(np.arange(k + 1) % 2 == 0, -0.03, 0.03)
        p = _edges(np.stack([u, v], 1), 20)[: k * 20 + 1]
        uv = np.stack([p[:, 0], p[:, 2]], 1)
    else:
        t = np.linspace(0, 1, 300)
        uv = np.stack([t * L, 0.03 * np.sin(2 * np.pi * periods * t)], 1)
    a = np.radians(angle)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    uv = uv @ R.T
    uv[:, 1] -= uv[:, 1].min() - 0.05
    yaw = 0.7
    pts = np.stack([uv[:, 0] * np.cos(yaw), uv[:, 1], uv[:, 0] * np.sin(yaw)], 1)
    assert rec.predict([pts]).label == "stairs"
