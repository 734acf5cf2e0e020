"""A third-party block type becomes recognizable without retraining (template prototypes)."""
from __future__ import annotations

import numpy as np
import pytest

from buildingsketch.engine.plugin_api import BlockType, Registry, Rejected
from buildingsketch.engine.recognition import Recognizer
from buildingsketch.engine.recognition import augment as aug
from buildingsketch.engine.recognition.data import builtin_registry
from buildingsketch.engine.geometry.templates import densify, position, sample, to_world


def _no_generate(ctx):
    raise Rejected("test type")


def zee(rng: np.random.Generator) -> list[np.ndarray]:
    """A 'Z' drawn flat in a horizontal plane: a type the built-ins lack."""
    w = rng.uniform(0.05, 0.5)
    d = w * rng.uniform(0.6, 1.4)
    uv = np.array([[0, 0], [w, 0], [0, d], [w, d]], float) - [w / 2, d / 2]
    dense, vidx = densify(np.stack([uv[:, 0], np.zeros(4), uv[:, 1]], 1))
    x, z = position(rng)
    world = to_world(dense, rng.uniform(0, 2 * np.pi), [x, rng.uniform(0.05, 0.5), z])
    return [sample(world, list(vidx[1:3]), rng, size=max(w, d))]


def _broken(rng):
    raise RuntimeError("boom")


@pytest.fixture(scope="module")
def plugin_registry():
    base = builtin_registry()
    types = list(base) + [BlockType("zee", "other", zee, _no_generate, provider="test-plugin", version="1.0")]
    return Registry(types)


def test_third_party_type_recognized(plugin_registry):
    rec = Recognizer(plugin_registry)
    assert rec.prototype_source["zee"] == "template"
    assert "zee" in rec.predict(zee(np.random.default_rng(0))).scores
    results = {}
    for i, t in enumerate(plugin_registry):
        n = 60 if t.name == "zee" else 30
        rng = np.random.default_rng([5150, i])
        samples = [aug.augment(t.template(rng), rng, t.category, "test") for _ in range(n)]
        preds = rec.predict_many(samples)
        results[t.name] = np.mean([p.label == t.name for p in preds])
    builtin = np.mean([v for k, v in results.items() if k != "zee"])
    assert results["zee"] >= 0.95, results
    assert builtin >= 0.99, results


def test_broken_template_is_isolated():
    base = builtin_registry()
    reg = Registry(list(base) + [BlockType("broken", "other", _broken, _no_generate, provider="bad", version="0")])
    rec = Recognizer(reg)
    assert rec.prototype_source["broken"] == "failed"
    assert any("broken" in e for e in rec.errors)
    rng = np.random.default_rng(3)
    t = base["dome"]
    p = rec.predict(aug.augment(t.template(rng), rng, t.category, "train"))
    assert p.label == "dome"
    assert p.scores["broken"] == 0.0


def test_prototypes_cached_and_deterministic(plugin_registry):
    a = Recognizer(plugin_registry)
    b = Recognizer(plugin_registry)
    assert all(np.array_equal(x.W, y.W) for x, y in zip(a._members, b._members, strict=True))


def test_example_arch_plugin(monkeypatch):
    """The example third-party plug-in in examples/ (if present) is recognizable as installed."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "examples" / "buildingsketch-arch"
    if not (root / "bsarch").is_dir():
        pytest.skip("examples/buildingsketch-arch not present")
    monkeypatch.syspath_prepend(str(root))
    bsarch = pytest.importorskip("bsarch")
    arch = [BlockType(**{**t.__dict__, "provider": "bsarch", "version": getattr(bsarch, "__version__", "")})
            for t in bsarch.block_types()]
    reg = Registry(list(builtin_registry()) + arch)
    rec = Recognizer(reg)
    name = arch[0].name
    assert rec.prototype_source[name] == "template"
    rng = np.random.default_rng(2024)
    t = reg[name]
    preds = rec.predict_many([aug.augment(t.template(rng), rng, t.category, "test") for _ in range(40)])
    assert np.mean([p.label == name for p in preds]) >= 0.95
    dome = reg["dome"]  # the nearest built-in (a ∩ arc without legs) must stay itself
    preds = rec.predict_many([aug.augment(dome.template(rng), rng, dome.category, "test") for _ in range(40)])
    assert np.mean([p.label == "dome" for p in preds]) >= 0.95
