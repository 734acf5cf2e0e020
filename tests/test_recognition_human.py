"""The human drawing model, the geometric evidence, the mass arbiter and the evaluation helpers."""
from __future__ import annotations

import numpy as np
import pytest

from buildingsketch.engine.recognition import evaluation as E
from buildingsketch.engine.recognition import geometry as G
from buildingsketch.engine.recognition import human as H


@pytest.mark.parametrize("level", ["train", "shifted"])
@pytest.mark.parametrize("name", H.TYPES)
def test_draw_is_deterministic_and_sane(name, level):
    a, ia = H.draw(name, np.random.default_rng([3, 1]), level)
    b, ib = H.draw(name, np.random.default_rng([3, 1]), level)
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b)) and ia == ib
    for s in a:
        assert s.dtype == np.float32 and s.ndim == 2 and s.shape[1] == 3 and len(s) >= 2
        assert np.isfinite(s).all() and s[:, 1].min() >= 0
    if name in ("pyramid", "cone"):
        assert len(a) == 2
    if name in ("gable", "hip", "shed", "dome", "stairs"):
        assert len(a) == 1
    ext = np.ptp(np.concatenate(a), axis=0).max()
    assert 0.02 < ext < 1.0


def test_quads_stay_within_their_skew_and_waves_within_their_angles():
    for level in ("train", "shifted"):
        m = H.MOTOR[level]
        rng = np.random.default_rng(11)
        for _ in range(40):
            _, info = H.draw("cuboid", rng, level)
            assert info["skew"] <= m.skew_deg + 1e-6
            _, info = H.draw("stairs", rng, level)
            assert m.wave_angle[0] <= info["wave_angle"] <= m.wave_angle[1]


def test_shifted_differs_from_train():
    a, _ = H.draw("cuboid", np.random.default_rng(5), "train")
    b, _ = H.draw("cuboid", np.random.default_rng(5), "shifted")
    assert len(a[0]) != len(b[0]) or not np.allclose(a[0], b[0])
    assert H.MOTOR["train"] != H.MOTOR["shifted"]


def _ring(v, y=0.3, k=30):
    v = np.vstack([v, v[:1]])
    p = np.concatenate([v[:1]] + [a + (b - a) * (np.arange(1, k + 1) / k)[:, None] for a, b in zip(v[:-1], v[1:])])
    return np.stack([p[:, 0], np.full(len(p), y), p[:, 1]], 1)


def _geo(v):
    return dict(zip(G.GEO_NAMES, G.outline_features([_ring(np.asarray(v, float))])))


def test_outline_fits_tell_shapes_apart():
    sq = _geo([[0, 0], [0.2, 0], [0.2, 0.12], [0, 0.12]])
    hexa = _geo(np.stack([np.cos(np.arange(6) * np.pi / 3), np.sin(np.arange(6) * np.pi / 3)], 1) * 0.1)
    tee = _geo(np.array([[0, 0], [3, 0], [3, 1], [2, 1], [2, 3], [1, 3], [1, 1], [0, 1]], float) * 0.05)
    th = np.linspace(0, 2 * np.pi, 90, endpoint=False)
    circ = _geo(np.stack([0.1 * np.cos(th), 0.1 * np.sin(th)], 1))
    assert sq["rect_fill"] > 0.97 and hexa["rect_fill"] < 0.8 and tee["rect_fill"] < 0.7
    assert circ["ell_mean"] < 0.02 < sq["ell_mean"]
    assert sq["dp4"] < hexa["dp4"] and sq["dp4"] < tee["dp4"]  # a square is a 4-gon early
    assert hexa["dp6"] < hexa["dp4"]
    assert tee["solidity"] < 0.8 < sq["solidity"]
    assert sq["gap"] < 0.01 and sq["horizontal"] > 0.99


def test_open_outline_has_a_gap():
    t = np.linspace(0, np.pi, 100)
    arc = np.stack([0.1 * np.cos(t), np.full(100, 0.3), 0.1 * np.sin(t)], 1)
    assert G.outline_features([arc])[G.GEO_NAMES.index("gap")] > 0.5


def test_arbiter_fit_learns_a_separable_problem():
    from buildingsketch.engine.recognition.train import fit_arbiter

    rng = np.random.default_rng(0)
    y = rng.integers(0, 3, 300)
    X = rng.normal(size=(300, G.GEO_FEATURES + 3))
    X[:, 4] += 6 * y  # one informative column
    arb = fit_arbiter(X, y)
    m = G.MassArbiter(arb)
    pred = [int(np.argmax(m.probs(x))) for x in X]
    assert np.mean(np.asarray(pred) == y) > 0.95
    assert fit_arbiter(X, y)["W1"] == arb["W1"]  # deterministic


def test_phenomena_table_counts_only_matching_rows():
    rows = [([], "cuboid", {"rounding": 0.1}), ([], "cuboid", {"rounding": 0.0}),
            ([], "stairs", {"wave_angle": 10.0})]
    tab = dict((n, (k, a)) for n, k, a in E.phenomena(rows, ["cuboid", None, None]))
    assert tab["rounded corners (fillet >= 8% of a side)"] == (1, 1.0)
    assert tab["stairs wave axis 0-30 deg (horizontal)"] == (1, 0.0)
    assert E.per_class(rows, ["cuboid", None, "stairs"]) == {"cuboid": 0.5, "stairs": 1.0}


def test_dollar_p_matches_its_own_templates():
    from buildingsketch.engine.recognition.data import builtin_registry

    dp = E.DollarP3D(builtin_registry(), per_class=2)
    for k in (0, 5, 11):
        d = dp.distances(dp.T[k])
        assert d[k] == pytest.approx(0.0, abs=1e-9)
        assert dp.names[int(np.argmin(d))] == dp.names[k]
