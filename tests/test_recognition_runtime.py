"""Recognition at run time (onnxruntime + numpy only; no torch needed)."""
from __future__ import annotations

import hashlib

import numpy as np
import pytest

from buildingsketch.engine.recognition import Prediction, Recognizer, get_recognizer, recognize
from buildingsketch.engine.recognition import augment as aug
from buildingsketch.engine.recognition.data import builtin_names, builtin_registry, segmentation_sample
from buildingsketch.engine.recognition.runtime import model_dir


@pytest.fixture(scope="module")
def reg():
    return builtin_registry()


@pytest.fixture(scope="module")
def rec(reg):
    return get_recognizer(reg)


def _sample(t, seed, level="test"):
    rng = np.random.default_rng(seed)
    return aug.augment(t.template(rng), rng, t.category, level)


def test_models_small_and_hashed(rec):
    d = model_dir()
    total = sum(p.stat().st_size for p in d.glob("*.onnx"))
    assert total < 2_000_000
    hashes = rec.model_hashes()
    assert {"recognizer.onnx", "segmenter.onnx", "recognizer.json"} <= set(hashes)
    sums = dict(line.split()[::-1] for line in (d / "SHA256SUMS").read_text().splitlines() if line)
    for name, h in hashes.items():
        assert h == hashlib.sha256((d / name).read_bytes()).hexdigest()
        assert sums[name] == h


def test_prediction_shape(rec, reg):
    p = rec.predict(_sample(reg["cuboid"], 1))
    assert isinstance(p, Prediction)
    assert set(p.scores) == set(reg.names)
    assert 0.0 <= p.confidence <= 1.0
    assert p.label is None or p.label in reg.names


def test_deterministic_across_sessions(reg):
    a = Recognizer(reg)
    b = Recognizer(reg)
    for i, t in enumerate(reg):
        s = _sample(t, 100 + i)
        pa, pb = a.predict(s), b.predict(s)
        assert pa.label == pb.label
        assert pa.scores == pb.scores  # bitwise equal floats
        pts = s[0]
        assert np.array_equal(a.segment(pts), b.segment(pts))


def test_heldout_small_sample(rec, reg):
    ok = n = 0
    for i, t in enumerate(reg):
        for k in range(12):
            p = rec.predict(_sample(t, [7070, i, k]))
            ok += p.label == t.name
            n += 1
    assert ok / n >= 0.95


def test_recognize_default_registry_builtins():
    t = builtin_registry()["gable"]
    p = recognize(_sample(t, 5, "train"))
    assert set(builtin_names()) <= set(p.scores)
    assert p.label == "gable"


@pytest.mark.parametrize("strokes", [
    [],
    [np.zeros((0, 3))],
    [np.array([[0.1, 0.2, 0.3]])],
    [np.full((50, 3), 0.25)],
    [np.full((50, 3), np.nan)],
    [np.array([[0.0, 0.1, 0.0], [np.nan, 0.2, 0.1], [0.1, 0.1, 0.0]])],
    [np.random.default_rng(0).normal(size=(100_000, 3)) * 0.1],
    [np.array([[0.0, 0.1, 0.0], [np.inf, 0.2, 0.1]])],
])
def test_degenerate_input_never_crashes(rec, strokes):
    try:
        p = rec.predict(strokes)
    except ValueError:
        return
    assert 0.0 <= p.confidence <= 1.0
    assert set(p.scores) == set(rec.names)
    if len(strokes) and len(strokes[0]) and not np.isfinite(strokes[0]).any():
        assert p.label is None


def test_empty_and_identical_are_unrecognized(rec):
    assert rec.predict([]).label is None
    assert rec.predict([np.full((40, 3), 0.2)]).label is None
    assert rec.predict([np.array([[0.1, 0.2, 0.3]])]).label is None


@pytest.mark.parametrize("bad", ["abc", 5, None, [np.zeros((10, 2))], [[["a", "b", "c"]]],
                                 [np.zeros((200_001, 3))]])
def test_wrong_structure_is_value_error(rec, bad):
    with pytest.raises(ValueError):
        rec.predict(bad)


def test_negatives_mostly_rejected(rec, reg):
    types = list(reg)

    def sample_fn(i, rng):
        return types[i].template(rng), types[i].category

    rng = np.random.default_rng(4242)
    rej = [rec.predict(aug.augment(aug.negative(rng, sample_fn, len(types)), rng, "other", "test")).label is None
           for _ in range(60)]
    assert np.mean(rej) >= 0.5


def test_segment(rec):
    rng = np.random.default_rng(31337)
    acc = []
    for _ in range(15):
        p, lab = segmentation_sample(rng, "test")
        out = rec.segment(p)
        assert out.dtype == np.int8 and out.shape == lab.shape
        assert set(np.unique(out)) <= {0, 1, 2}
        acc.append((out == lab).mean())
    assert np.mean(acc) >= 0.9


@pytest.mark.parametrize("pts", [np.zeros((0, 3)), np.zeros((1, 3)), np.full((20, 3), 0.3),
                                 np.array([[0, 0, 0], [np.nan, 1, 1], [1, 0, 0], [2, 0, 0]], float),
                                 np.random.default_rng(1).normal(size=(5000, 3))])
def test_segment_degenerate(rec, pts):
    out = rec.segment(pts)
    assert out.shape == (len(pts),) and out.dtype == np.int8


def test_segment_wrong_shape(rec):
    with pytest.raises(ValueError):
        rec.segment(np.zeros((10, 2)))
