"""Built-in stroke templates follow the stroke language; augmentation and straw behave."""
from __future__ import annotations

import numpy as np
import pytest

from buildingsketch.engine.recognition import augment as aug
from buildingsketch.engine.recognition import straw
from buildingsketch.engine.recognition.data import builtin_names, builtin_registry

BUILTIN_NAMES = builtin_names()


@pytest.mark.parametrize("name", BUILTIN_NAMES)
def test_template_contract(name):
    t = builtin_registry()[name]
    rng = np.random.default_rng(11)
    for _ in range(25):
        strokes = t.template(rng)
        assert isinstance(strokes, list) and strokes
        for s in strokes:
            assert s.dtype == np.float32 and s.ndim == 2 and s.shape[1] == 3 and len(s) >= 2
            assert np.isfinite(s).all()
        allp = np.concatenate(strokes)
        assert allp[:, 1].min() >= -1e-6
        assert np.ptp(allp, axis=0).max() <= 0.9
        c = allp.mean(axis=0)
        assert abs(c[0]) < 0.65 and abs(c[2]) < 0.65
        if t.category == "mass":
            top = strokes[0]
            assert 0.05 - 1e-6 <= top[:, 1].mean() <= 0.6 + 1e-6
            assert np.ptp(top[:, 1]) < 1e-6  # clean outline is horizontal
            assert np.linalg.norm(top[-1] - top[0]) < 1e-3  # closed
            assert len(strokes) <= 5
            for d in strokes[1:]:
                assert d[-1, 1] < d[0, 1]  # downward
        # ~90 Hz with slowing at corners: steps vary, none huge
        step = np.linalg.norm(np.diff(strokes[0], axis=0), axis=1)
        assert step.max() < 0.05


def test_template_deterministic():
    t = builtin_registry()["freeform"]
    a = t.template(np.random.default_rng(3))
    b = t.template(np.random.default_rng(3))
    assert all(np.array_equal(x, y) for x, y in zip(a, b))


def test_freeform_labels_aligned():
    freeform_with_labels = builtin_registry()["freeform"].outline_template
    rng = np.random.default_rng(5)
    for _ in range(20):
        strokes, lab = freeform_with_labels(rng)
        assert lab.dtype == np.int8 and len(lab) == len(strokes[0])
        assert (lab == 0).any() and ((lab == 1) | (lab == 2)).any()


def test_augment_deterministic_and_sane():
    t = builtin_registry()["cuboid"]
    outs = []
    for _ in range(2):
        rng = np.random.default_rng(9)
        outs.append(aug.augment(t.template(rng), rng, t.category, "test"))
    assert len(outs[0]) == len(outs[1])
    assert all(np.array_equal(x, y) for x, y in zip(*outs))
    allp = np.concatenate(outs[0])
    assert 0.04 <= np.ptp(allp, axis=0).max() <= 0.9


def test_straw_clean_freeform():
    freeform_with_labels = builtin_registry()["freeform"].outline_template
    rng = np.random.default_rng(8)
    acc = []
    for _ in range(20):
        strokes, lab = freeform_with_labels(rng)
        acc.append((straw.segment(strokes[0]) == lab).mean())
    assert np.mean(acc) >= 0.8
