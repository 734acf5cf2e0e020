"""The classifier ensemble: recognizer.onnx plus the members named in recognizer.json."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from buildingsketch.engine.plugin_api import BlockType, Registry
from buildingsketch.engine.recognition import Recognizer, augment as aug
from buildingsketch.engine.recognition import features as F
from buildingsketch.engine.recognition.data import builtin_registry
from buildingsketch.engine.recognition.runtime import model_dir


@pytest.fixture(scope="module")
def reg():
    return builtin_registry()


@pytest.fixture(scope="module")
def rec(reg):
    return Recognizer(reg)


def _samples(reg, n=3):
    out = []
    for i, t in enumerate(reg):
        rng = np.random.default_rng([77, i])
        out += [aug.augment(t.template(rng), rng, t.category, "test") for _ in range(n)]
    return out


def test_shipped_models_are_an_ensemble(rec):
    meta = json.loads((model_dir() / "recognizer.json").read_text())
    members = meta.get("members", [])
    assert len(rec._members) == 1 + len(members) >= 2
    assert {m["onnx"] for m in members} <= set(rec.model_hashes())  # hashed, so recordings name them


def test_scores_are_the_members_mean(rec, reg):
    feats = [F.classifier_features(F.as_strokes(s), rec.seq) for s in _samples(reg)]
    each = [rec.probabilities(rec.embed(feats, k), k) for k in range(len(rec._members))]
    P = rec.scores(feats)
    assert np.allclose(P, np.mean(each, axis=0), atol=1e-6)
    assert np.allclose(P.sum(axis=1), 1.0, atol=1e-5)
    # the members are different networks, not copies
    assert max(float(np.abs(e - each[0]).max()) for e in each[1:]) > 1e-3


def test_stacked_softmax_is_the_members_own_probabilities_summed_bit_for_bit(rec, reg):
    """_mean_probabilities' one-array softmax gives exactly the numbers of each member's own
    softmax (probabilities()) summed in member order, for one drawing (predict) and for a batch
    (scores): the benchmarks and recordings of earlier rounds depend on the last bit."""
    ms = rec._members
    feats = [F.classifier_features(F.as_strokes(s), rec.seq) for s in _samples(reg, 3)]
    for f in feats[:12]:
        x = f[None]
        embs = [m.sess.run(None, {m.inp: x})[0] for m in ms]
        ref = rec.probabilities(embs[0], 0)
        for k in range(1, len(ms)):
            ref += rec.probabilities(embs[k], k)
        ref = ref * (1.0 / len(ms))
        got = rec._mean_probabilities(lambda k: embs[k])
        assert got.dtype == ref.dtype and np.array_equal(got, ref)
    embs = [rec.embed(feats, k) for k in range(len(ms))]
    ref = sum((rec.probabilities(embs[k], k) for k in range(1, len(ms))), rec.probabilities(embs[0], 0)) * (1.0 / len(ms))
    assert np.array_equal(rec.scores(feats), ref)


def test_predict_and_predict_many_agree(rec, reg):
    S = _samples(reg, 2)
    many = rec.predict_many(S)
    for s, pm in zip(S, many):
        p = rec.predict(s)
        assert p.label == pm.label
        for k in p.scores:
            assert abs(p.scores[k] - pm.scores[k]) < 1e-5


def _zee(rng):
    """A third party's type: a Z in a vertical plane (not in any trained head)."""
    w, h = rng.uniform(0.2, 0.4), rng.uniform(0.2, 0.4)
    v = np.array([[0, h], [w, h], [0, 0], [w, 0]])
    t = np.linspace(0, 1, 30)[:, None]
    pts = np.concatenate([a + t * (b - a) for a, b in zip(v[:-1], v[1:])])
    return [np.stack([pts[:, 0], 1.0 + pts[:, 1], np.zeros(len(pts))], 1).astype(np.float32)]


def _no_generate(ctx):  # pragma: no cover - not generated here
    raise NotImplementedError


def test_plugin_type_gets_a_prototype_in_every_member(reg):
    ext = Registry(list(reg) + [BlockType("zigzag", "other", _zee, _no_generate, provider="test-ensemble", version="1.0")])
    r = Recognizer(ext)
    assert r.prototype_source["zigzag"] == "template"
    j = r.names.index("zigzag")
    for m in r._members:
        assert m.valid[j] and abs(float(np.linalg.norm(m.W[j])) - 1.0) < 1e-4
    # each member's prototype is its own network's mean embedding: they differ
    assert not np.allclose(r._members[0].W[j], r._members[1].W[j], atol=1e-3)


def _copy_models(tmp_path):
    d = tmp_path / "models"
    shutil.copytree(model_dir(), d)
    return d, json.loads((d / "recognizer.json").read_text())


def test_missing_member_is_a_clear_error(tmp_path, reg):
    d, meta = _copy_models(tmp_path)
    meta["members"] = meta["members"] + [{**meta["members"][0], "onnx": "recognizer_9.onnx"}]
    (d / "recognizer.json").write_text(json.dumps(meta))
    with pytest.raises(FileNotFoundError, match="recognizer_9.onnx"):
        Recognizer(reg, models=d)


def test_member_outside_the_models_folder_is_refused(tmp_path, reg):
    d, meta = _copy_models(tmp_path)
    shutil.copy(d / "recognizer.onnx", tmp_path / "elsewhere.onnx")
    meta["members"] = [{**meta["members"][0], "onnx": "../elsewhere.onnx"}]
    (d / "recognizer.json").write_text(json.dumps(meta))
    with pytest.raises(FileNotFoundError, match="elsewhere"):
        Recognizer(reg, models=d)


def test_single_network_models_still_load(tmp_path, reg):
    d, meta = _copy_models(tmp_path)
    meta.pop("members", None)
    (d / "recognizer.json").write_text(json.dumps(meta))
    r = Recognizer(reg, models=d)
    assert len(r._members) == 1
    s = _samples(reg, 1)[0]
    p = r.predict(s)
    assert abs(sum(p.scores.values()) - (1.0 - float(r.probabilities(r.embed([F.classifier_features(
        F.as_strokes(s), r.seq)]))[0, -1]))) < 1e-4  # scores: the registered types, background left out


def test_train_member_needs_classifier_part(tmp_path):
    from buildingsketch.engine.recognition import train

    parser = __import__("argparse").ArgumentParser()
    train.add_arguments(parser)
    args = parser.parse_args(["--part", "arbiter", "--member", "1", "--out", str(tmp_path)])
    assert train.run(args) == 2  # refused before anything is trained or written (no torch needed)
    assert not any(tmp_path.iterdir())


def test_segmenter_members_are_averaged(tmp_path, reg):
    d, _ = _copy_models(tmp_path)
    one = Recognizer(reg, models=d)
    shutil.copy(d / "segmenter.onnx", d / "segmenter_1.onnx")
    two = Recognizer(reg, models=d)
    assert len(one._segs) == 1 and len(two._segs) == 2
    t = np.linspace(0, 2 * np.pi, 200)
    p = np.stack([0.2 * np.cos(t), np.full(200, 1.0), 0.1 * np.sin(t)], 1)
    # two copies of one network: their mean is that network's probabilities
    assert np.allclose(one._seg_probs(p), two._seg_probs(p), atol=1e-6)
    assert np.array_equal(one.segment(p), two.segment(p))
    assert "segmenter_1.onnx" in two.model_hashes()
