"""The outline model (outline_model.py): its ring input, its invariances, and how the runtime
loads it beside the mass arbiter."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from buildingsketch.engine.recognition import Recognizer, human
from buildingsketch.engine.recognition import features as F
from buildingsketch.engine.recognition import geometry as G
from buildingsketch.engine.recognition.data import builtin_registry
from buildingsketch.engine.recognition.outline_model import OUTLINE_CHANNELS, OUTLINE_FILE, ring_channels
from buildingsketch.engine.recognition.runtime import MASS_TYPES, model_dir


@pytest.fixture(scope="module")
def reg():
    return builtin_registry()


@pytest.fixture(scope="module")
def rec(reg):
    return Recognizer(reg)


def _ring_of(strokes):
    st = F.as_strokes(strokes)
    keep: dict = {}
    F.classifier_features(st, None, keep)
    ring = np.empty((3, G.RING))
    assert G.outline_features(st, keep.get("top"), ring) is not None
    return ring


def _loop(pts2, y=0.4, n=240):
    """A horizontal closed polyline through pts2 (K, 2), densely sampled."""
    v = np.vstack([pts2, pts2[:1]])
    t = np.linspace(0, len(pts2), n)
    x = np.interp(t, np.arange(len(v)), v[:, 0])
    z = np.interp(t, np.arange(len(v)), v[:, 1])
    return np.stack([x, np.full_like(x, y), z], 1)


def test_ring_channels_ignore_rotation_scale_and_mirroring():
    th = np.linspace(0, 2 * np.pi, 128, endpoint=False)
    x, y = np.cos(th) * (1 + 0.2 * np.cos(3 * th)), np.sin(th) * 0.6
    ring = np.stack([x, y, (th > 5.5).astype(float)])
    c0 = ring_channels(ring)
    assert c0.shape == (OUTLINE_CHANNELS, 128) and c0.dtype == np.float32
    a = 0.7
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    moved = np.vstack([3.0 * (R @ ring[:2]) + 5.0, ring[2:]])
    assert np.allclose(ring_channels(moved), c0, atol=1e-5)
    # the mirror image, traversed the other way round: clockwise, so mirrored back; the same loop
    mirrored = np.vstack([ring[0], -ring[1], ring[2]])
    assert np.allclose(ring_channels(mirrored), c0, atol=1e-5)
    # a closed loop turns once: the smallest-scale turning sums to 2 pi (channel / pi)
    assert abs(float(c0[0].sum()) - 2.0) < 1e-4


def _channels_numpy(ring):
    """The channels written with numpy rolls: what the kernel must equal."""
    x, y = ring[0], ring[1]
    if float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)) < 0:
        y = -y
    out = np.empty((OUTLINE_CHANNELS, ring.shape[1]), np.float32)
    for j, k in enumerate((1, 2, 4, 8)):
        ax, ay = x - np.roll(x, k), y - np.roll(y, k)
        bx, by = np.roll(x, -k) - x, np.roll(y, -k) - y
        out[j] = np.arctan2(ax * by - ay * bx, ax * bx + ay * by) / np.pi
    r = np.hypot(x - x.mean(), y - y.mean())
    out[-2] = r / max(float(r.mean()), 1e-12) - 1.0
    out[-1] = ring[2]
    return out


def test_ring_channels_kernel_equals_the_numpy_formula(reg):
    rng = np.random.default_rng(5)
    for name in MASS_TYPES:
        for _ in range(4):
            ring = _ring_of(human.draw(name, rng, "shifted")[0])
            assert np.allclose(ring_channels(ring), _channels_numpy(ring), atol=1e-6)


def test_ring_channels_of_a_degenerate_ring_are_finite():
    for ring in (np.zeros((3, G.RING)), np.ones((3, G.RING))):
        ch = ring_channels(ring)
        assert ch.shape == (OUTLINE_CHANNELS, G.RING) and np.isfinite(ch).all()


def test_bridge_flag_marks_the_closing_gap():
    sq = np.array([[0, 0], [0.2, 0], [0.2, 0.2], [0, 0.2]], float)
    closed = _ring_of([_loop(sq)])
    assert closed[2].sum() <= 2  # closed: at most the last sample's rounding
    full = _loop(sq, n=400)
    gapped = _ring_of([full[:int(0.85 * len(full))]])  # 15% of the perimeter left open
    frac = gapped[2].mean()
    assert 0.08 < frac < 0.22
    assert gapped[2, -1] == 1.0 and gapped[2, 0] == 0.0  # the bridge runs from the end back to the start


def test_shipped_arbiter_reads_the_outline_model(rec):
    assert rec.arbiter is not None and rec.arbiter.uses_outline
    assert rec.outline is not None
    assert OUTLINE_FILE in rec.model_hashes()  # so recordings name it


def test_outline_model_does_not_care_where_the_loop_starts(rec):
    rng = np.random.default_rng(5)
    for name in MASS_TYPES:
        s, _ = human.draw(name, rng, "shifted")
        ch = ring_channels(_ring_of(s))
        a = rec.outline.log_probs(ch)
        assert a.shape == (3,) and abs(np.exp(a).sum() - 1) < 1e-6
        for k in (17, 64):
            assert np.allclose(rec.outline.log_probs(np.roll(ch, k, axis=1)), a, atol=1e-4)


def test_outline_model_reads_clean_mass_outlines(rec):
    sq = np.array([[0, 0], [0.3, 0], [0.3, 0.2], [0, 0.2]], float)
    th = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    oval = np.stack([0.15 * np.cos(th), 0.1 * np.sin(th)], 1)
    ell = np.array([[0, 0], [0.3, 0], [0.3, 0.1], [0.12, 0.1], [0.12, 0.3], [0, 0.3]], float)
    for pts, want in ((sq, "cuboid"), (oval, "cylinder"), (ell, "freeform")):
        lp = rec.outline.log_probs(ring_channels(_ring_of([_loop(pts, n=400)])))
        assert MASS_TYPES[int(np.argmax(lp))] == want


def test_missing_outline_model_is_a_clear_error(tmp_path, reg):
    d = tmp_path / "models"
    shutil.copytree(model_dir(), d)
    (d / OUTLINE_FILE).unlink()
    with pytest.raises(FileNotFoundError, match="outline model"):
        Recognizer(reg, models=d)


def test_an_arbiter_without_outline_inputs_needs_no_outline_model(tmp_path, reg):
    d = tmp_path / "models"
    shutil.copytree(model_dir(), d)
    (d / OUTLINE_FILE).unlink()
    meta = json.loads((d / "recognizer.json").read_text())
    arb = meta["arbiter"]
    arb["inputs"] = [n for n in arb["inputs"] if not n.startswith("outline_log_")]
    k = len(arb["inputs"])
    arb["mean"], arb["std"], arb["W1"] = arb["mean"][:k], arb["std"][:k], arb["W1"][:k]
    (d / "recognizer.json").write_text(json.dumps(meta))
    r = Recognizer(reg, models=d)
    assert r.outline is None and r.arbiter is not None and not r.arbiter.uses_outline
    sq = np.array([[0, 0], [0.3, 0], [0.3, 0.2], [0, 0.2]], float)
    assert r.predict([_loop(sq, n=300)]).label is not None
