"""The recognizer's compiled feature kernels (features.classifier_features, declutter_stroke,
runtime._not_downward) against the numpy code they replaced: tests/data/classifier_features_truth.npz
holds drawings and what the numpy code of commit 43c8e98 computed for them
(scripts/make_feature_truth.py)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from buildingsketch.engine.recognition import features as F
from buildingsketch.engine.recognition.runtime import _not_downward

TRUTH = Path(__file__).parent / "data" / "classifier_features_truth.npz"


def _truth_cases():
    d = np.load(TRUTH)
    so = np.concatenate([[0], np.cumsum(d["sizes"])])
    ko = np.concatenate([[0], np.cumsum(d["keep_sizes"])])
    si = fi = ki = 0
    for j, n in enumerate(d["nstrokes"]):
        strokes = [d["pts"][so[i]:so[i + 1]] for i in range(si, si + n)]
        si += n
        T, nk = int(d["T"][j]), int(d["keep_nstrokes"][j])
        feats = d["feats"][fi:fi + T] if T >= 0 else None
        fi += max(T, 0)
        kept = [d["keep_pts"][ko[i]:ko[i + 1]] for i in range(ki, ki + nk)]
        ki += nk
        yield (strokes, tuple(int(v) for v in d["seq"]), feats, kept, int(d["keep_top"][j]),
               str(d["not_downward_keep"][j]), str(d["not_downward_raw"][j]))


def test_classifier_features_match_the_stored_numpy_truth():
    cases = list(_truth_cases())
    assert len(cases) >= 45
    exact = 0
    for j, (strokes, seq, feats, kept, top, nd_keep, nd_raw) in enumerate(cases):
        st = F.as_strokes(strokes)
        keep: dict = {}
        f = F.classifier_features(st, seq, keep)
        if feats is None:
            assert f is None and keep == {}, j
        else:
            assert f is not None and f.dtype == np.float32 and f.shape == feats.shape, j
            np.testing.assert_allclose(f, feats, rtol=0, atol=1e-5, err_msg=f"drawing {j}")
            exact += np.array_equal(f, feats)
            assert len(keep["strokes"]) == len(kept), j
            for a, b in zip(keep["strokes"], kept):
                assert a.shape == b.shape and np.abs(a - b).max() <= 1e-9, j
            assert np.abs(keep["top"] - kept[top]).max() <= 1e-9, j
            assert (_not_downward(keep["strokes"]) or "") == nd_keep, j
        assert (_not_downward(st) or "") == nd_raw, j
    # bit for bit on the machine that wrote the file (numpy's own last bits vary by CPU)
    assert exact >= len([c for c in cases if c[2] is not None]) - 2


def test_declutter_stroke_and_median_match_numpy():
    rng = np.random.default_rng(3)
    short = rng.normal(size=(10, 3))
    assert F.declutter_stroke(short) is short
    for n in (1, 2, 7, 8, 255, 256, 301):
        d = rng.random(n)
        assert F._median(d) == float(np.median(d))
    # 240 Hz jitter along a 30 cm line: blocks averaged, the ends kept
    p = np.linspace([0, 0.3, 0], [0.3, 0.3, 0], 480) + rng.normal(scale=5e-4, size=(480, 3))
    out = F.declutter_stroke(p)
    assert 16 < len(out) < 480 and out.shape[1] == 3
    assert np.array_equal(out[0], p[0]) and np.array_equal(out[-1], p[-1])
    m = -(-480 // len(out))
    assert np.allclose(out[1], p[m:2 * m].mean(axis=0), rtol=0, atol=1e-15)


def test_sums_follow_numpy_order():
    rng = np.random.default_rng(8)
    for n in (1, 3, 7, 8, 9, 16, 127, 128, 129, 200, 300, 1000, 5000):
        a = rng.normal(size=n) * 10.0 ** rng.integers(-3, 3, size=n)
        assert F._sum(a) == a.sum()
        first = np.unique(np.concatenate([[0], rng.integers(0, n, size=5)]))
        ends = np.concatenate([first[1:], [n]])
        red = np.add.reduceat(a, first)
        assert all(F._segsum(a[None], 0, lo, hi - lo) == r for lo, hi, r in zip(first, ends, red))


def test_degenerate_inputs():
    assert F.classifier_features([]) is None
    assert F.classifier_features([np.array([[0.1, 0.2, 0.3]])]) is None
    assert F.classifier_features([np.zeros((30, 3)) + [0.2, 0.4, 0.1]]) is None  # no extent
    keep: dict = {}
    assert F.classifier_features([np.zeros((30, 3))], None, keep) is None and keep == {}
    line = np.linspace([0, 0.3, 0], [0.2, 0.3, 0], 5)
    assert F.classifier_features([line] * (F.MAX_STROKES + 1)) is None
    point = np.array([[0.1, 0.2, 0.3]])
    for st in ([line[:2]], [point, line[:2]], [np.repeat(line, 3, axis=0)], [line] * F.MAX_STROKES):
        keep = {}
        f = F.classifier_features(F.as_strokes(st), None, keep)
        assert f.shape == (F.seq_len(len(st)), F.CLS_FEATURES) and np.isfinite(f).all()
        assert len(keep["strokes"]) == len(st) and keep["top"].shape[1] == 3
    # a non-contiguous float32 stroke is taken as it is
    p = np.asfortranarray(np.linspace([0, 0.3, 0], [0.2, 0.5, 0.1], 40).astype(np.float32))
    assert np.array_equal(F.classifier_features([p]), F.classifier_features([np.ascontiguousarray(p, np.float64)]))
    sq = np.array([[0, 1, 0], [0.4, 1, 0], [0.4, 1, 0.4], [0, 1, 0.4], [0, 1, 0]], float)
    down = np.array([[0, 1, 0], [0, 0.6, 0]], float)
    assert _not_downward([sq]) is None and _not_downward([sq, down[:1]]) is None
    assert _not_downward([sq, down, down + [0.4, 0, 0]]) is None
    assert "does not go down" in _not_downward([sq, np.array([[0.1, 1.0, 0.1], [0.3, 1.0, 0.1]])])
    assert "does not start at the outline" in _not_downward([sq, down + [2.0, 0, 0]])


@pytest.fixture(scope="module")
def recognizer():
    from buildingsketch.engine.recognition import get_recognizer
    from buildingsketch.engine.recognition.data import builtin_registry

    return get_recognizer(builtin_registry())


def test_warm_recognizer_is_independent_of_call_order(recognizer):
    from buildingsketch.engine.recognition import evaluation as E

    assert recognizer._warm_up_error is None  # the kernels ran at creation
    reg = recognizer.registry
    xs = [s for s, _, _ in E.shifted_set(reg, 2, seed=737373)]
    first = [recognizer.predict(s) for s in xs]
    again = [recognizer.predict(s) for s in reversed(xs)][::-1]
    for a, b in zip(first, again):
        assert a.label == b.label and a.scores == b.scores and a.reason == b.reason
    twice = [recognizer.predict(xs[0]), recognizer.predict(xs[0])]
    assert twice[0].scores == twice[1].scores
