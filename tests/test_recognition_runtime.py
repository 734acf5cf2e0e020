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


def test_short_corner_runs_are_dropped():
    from buildingsketch.engine.recognition.runtime import drop_short_corners

    lab = np.array([1] * 40 + [0] * 2 + [1] * 40 + [0] * 6 + [2] * 40 + [0] * 1, np.int8)
    out = drop_short_corners(lab)
    # the 2- and 1-point corner flickers go to their neighbour's kind, the 6-point corner stays
    assert (out[40:42] == 1).all() and (out[82:88] == 0).all() and out[-1] == 2
    assert (drop_short_corners(np.zeros(2, np.int8)) == 1).all()  # nothing but noise


def test_outline_is_the_widest_high_stroke_not_a_short_high_downward_stroke():
    """A large outline tilted 12 degrees, with a short downward stroke from its high side: that
    stroke's mean height is above the outline's, but the outline features and the downward
    check must read the loop as the outline."""
    from buildingsketch.engine.recognition import features as F
    from buildingsketch.engine.recognition import geometry as G
    from buildingsketch.engine.recognition.runtime import _not_downward

    th = np.linspace(0, 2 * np.pi, 300)
    x, z = 0.25 * np.cos(th), 0.18 * np.sin(th)
    loop = np.stack([x, 0.3 + np.tan(np.radians(12)) * x, z], 1)
    hi = loop[int(np.argmax(loop[:, 1]))]
    down = np.stack([np.full(20, hi[0]), np.linspace(hi[1], hi[1] - 0.02, 20), np.full(20, hi[2])], 1)
    st = [loop, down]
    assert down[:, 1].mean() > loop[:, 1].mean()
    keep = {}
    F.classifier_features(st, None, keep)
    assert np.ptp(keep["top"][:, 0]) > 0.4  # the loop, not the 2 cm stroke
    assert G.top_stroke(st) is loop
    geo = G.outline_features(st, keep["top"])
    assert geo[G.GEO_NAMES.index("gap")] < 0.05
    assert _not_downward(st) is None
    # flat strokes only: a long tilted downward stroke wider than a small outline is not it
    assert F.outline_index([0.5, 0.3], [0.01, 0.4], [0.05, 0.02]) == 1
    assert F.outline_index([0.3, 0.2], [0.05, 0.1], [0.01, 0.4]) == 0
    assert F.outline_index([0.5, 0.3], [0.01, 0.02], [0.3, 0.4]) == 0  # none flat: the highest


def test_fast_helpers_match_numpy():
    from buildingsketch.engine.recognition import features as F
    from buildingsketch.engine.recognition import geometry as G

    rng = np.random.default_rng(4)
    for n in (1, 2, 7, 8, 301):
        d = rng.random(n)
        assert F._median(d) == float(np.median(d))
    p = np.cumsum(rng.normal(size=(57, 3)), axis=0)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0, s[-1], G.RING + 1)
    ref = np.stack([np.interp(t, s, p[:, k]) for k in range(3)], 1)
    assert np.array_equal(G._resample(np.ascontiguousarray(p.T)), ref.T)
    m = rng.normal(size=(3, 3))
    w, v = G._eigh(m @ m.T)
    w2, v2 = np.linalg.eigh(m @ m.T)
    assert np.array_equal(w, w2) and np.array_equal(v, v2)


def _polyline(corners, n=400, y=0.3):
    """Points along a closed-or-open polygon in the horizontal plane, evenly by arc length."""
    c = np.asarray(corners, dtype=np.float64)
    seg = np.linalg.norm(np.diff(c, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0, s[-1], n)
    return np.stack([np.interp(t, s, c[:, 0]), np.full(n, y), np.interp(t, s, c[:, 1])], 1)


def test_overshoot_is_cut_only_where_the_stroke_runs_back_over_its_start():
    from buildingsketch.engine.recognition import geometry as G

    over, gap = G.GEO_NAMES.index("overshoot"), G.GEO_NAMES.index("gap")
    # a square that runs on past its start along the first side for a fifth of a side
    sq = [(0, 0), (0.2, 0), (0.2, 0.2), (0, 0.2), (0, 0), (0.04, 0.0)]
    f = G.outline_features([_polyline(sq)])
    assert f[over] > 0.02 and f[gap] < 0.03
    # an H with a long, narrow waist (1 cm), drawn from the waist's lower edge and stopped a few
    # cm short: 60% of the way round it runs along the waist's upper edge, nearer to its start
    # than its end is; that is no overshoot and nothing may be cut off
    h = [(0.15, 0.095), (0.04, 0.095), (0.04, 0.0), (0.0, 0.0), (0.0, 0.2), (0.04, 0.2), (0.04, 0.105),
         (0.16, 0.105), (0.16, 0.2), (0.2, 0.2), (0.2, 0.0), (0.16, 0.0), (0.16, 0.06)]
    f = G.outline_features([_polyline(h)])
    assert f[over] == 0.0 and 0.02 < f[gap] < 0.05


def test_declutter_averages_consecutive_blocks_within_each_stroke():
    from buildingsketch.engine.recognition import features as F

    rng = np.random.default_rng(7)
    sizes = np.array([301, 17, 640])
    # dense samples (1 mm apart) of a 30 cm drawing: blocks of several samples are averaged
    X = np.cumsum(rng.normal(scale=0.001, size=(3, int(sizes.sum()))), axis=1)
    X[0] += np.linspace(0, 0.3, X.shape[1])
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    ends = starts + sizes - 1
    sid = np.repeat(np.arange(3), sizes)
    ext = float(np.ptp(X, axis=1).max())
    out, nb, nst, nen, nsid = F._declutter(X, ext, sizes, starts, ends, sid)
    assert out.shape[1] < X.shape[1] and len(nb) == 3 and (nsid == np.repeat(np.arange(3), nb)).all()
    m = -(-sizes // nb)  # the block size used (ceil)
    assert len(set(m.tolist())) == 1 and m[0] >= 2
    m = int(m[0])
    for k in range(3):  # each stroke's blocks: means of m samples, its own ends kept exactly
        seg = X[:, starts[k]:ends[k] + 1]
        ref = np.stack([seg[:, i:i + m].mean(axis=1) for i in range(0, sizes[k], m)], 1)
        ref[:, 0], ref[:, -1] = seg[:, 0], seg[:, -1]
        assert np.allclose(out[:, nst[k]:nen[k] + 1], ref, atol=1e-15)
