"""Prediction.reason: one line for the user, compatible with the old three-field API."""
from __future__ import annotations

import numpy as np
import pytest

from buildingsketch.engine.recognition import Prediction, get_recognizer
from buildingsketch.engine.recognition.data import builtin_registry


@pytest.fixture(scope="module")
def rec():
    return get_recognizer(builtin_registry())


def _loop(frac, n=200, y=0.3):
    t = np.linspace(0, 2 * np.pi * frac, n)
    return np.stack([0.1 * np.cos(t), np.full(n, y), 0.07 * np.sin(t)], 1)


def test_old_api_still_works():
    p = Prediction("cuboid", 0.9, {"cuboid": 0.9})
    assert p.reason == ""
    assert (p.label, p.confidence, p.scores) == ("cuboid", 0.9, {"cuboid": 0.9})


def test_accepted_names_runner_up(rec):
    p = rec.predict([_loop(1.0)])
    assert p.label == "cylinder"
    assert p.reason.startswith("cylinder ") and "next:" in p.reason


def test_open_outline_is_rejected_with_a_hint(rec):
    p = rec.predict([_loop(0.55)])
    assert p.label is None
    assert "close the loop" in p.reason
    assert p.reason.startswith("unrecognized (closest ")
    assert "\n" not in p.reason


def test_scribble_hint(rec):
    t = np.linspace(0, 1, 400)
    pts = np.stack([0.05 * np.sin(2 * np.pi * 9 * t), 0.3 + 0.01 * t, 0.02 * t], 1)
    p = rec.predict([pts])
    assert p.label is None
    assert "scribble" in p.reason


def test_nothing_and_too_many(rec):
    assert "nothing" in rec.predict([np.full((10, 3), 0.2)]).reason
    many = [np.stack([np.linspace(0, 0.1, 5) + i, np.full(5, 0.2), np.zeros(5)], 1) for i in range(13)]
    p = rec.predict(many)
    assert p.label is None and "13 strokes" in p.reason


def test_outline_with_a_stroke_that_does_not_go_down_is_not_a_mass(rec):
    sq = np.array([[0, 0.3, 0], [0.2, 0.3, 0], [0.2, 0.3, 0.15], [0, 0.3, 0.15], [0, 0.3, 0]], float)
    ok = rec.predict([sq, np.array([[0.2, 0.3, 0.0], [0.2, 0.0, 0.0]])])
    assert ok.label == "cuboid"  # a downward stroke from a corner
    side = np.stack([np.linspace(0.3, 0.5, 40), np.full(40, 0.25), np.linspace(0.0, 0.05, 40)], 1)
    p = rec.predict([sq, side])
    assert p.label is None and "Generate" in p.reason


def test_figure_eight_is_not_a_mass(rec):
    t = np.linspace(0, 2 * np.pi, 300)
    f8 = np.stack([0.1 * np.sin(t), np.full(300, 0.3), 0.05 * np.sin(2 * t)], 1)
    p = rec.predict([f8])
    assert p.label is None and "crosses itself" in p.reason
