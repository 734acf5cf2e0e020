"""The example third-party plug-in (examples/buildingsketch-arch) installs with pip and joins the
engine through the `buildingsketch.blocks` entry-point group like any other package.

It is pip-installed for real (wheel build, dist-info, entry points) with `--target` into a
temporary site directory, which this test puts on sys.path / PYTHONPATH: the shared venv is left
as it was, so other tests keep seeing only the built-in block types, and reruns are idempotent.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

from buildingsketch.engine.config import Config
from buildingsketch.engine.plugin_api import Registry, Rejected, discover
from buildingsketch.engine.io.sketch import run_entries

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "examples" / "buildingsketch-arch"


@pytest.fixture(scope="module")
def arch_site(tmp_path_factory):
    target = tmp_path_factory.mktemp("arch_site")
    build = tmp_path_factory.mktemp("arch_build")
    env = {**os.environ, "PIP_NO_INPUT": "1", "PIP_DISABLE_PIP_VERSION_CHECK": "1"}
    # build from a copy so the source tree gets no build/ or egg-info
    import shutil

    src = build / "src"
    shutil.copytree(PKG, src, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation", "--no-index",
                        "--target", str(target), "-q", str(src)], capture_output=True, text=True, env=env,
                       timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return target


@pytest.fixture
def on_path(arch_site, monkeypatch):
    monkeypatch.syspath_prepend(str(arch_site))
    yield arch_site
    for name in [m for m in sys.modules if m == "bsarch" or m.startswith("bsarch.")]:
        del sys.modules[name]


def test_installed_distribution_has_the_entry_point(on_path):
    dist = metadata.distribution("buildingsketch-arch")
    assert dist.version == "0.1.0"
    eps = [ep for ep in dist.entry_points if ep.group == "buildingsketch.blocks"]
    assert [(ep.name, ep.value) for ep in eps] == [("arch", "bsarch:block_types")]


def test_discover_lists_arch(on_path):
    reg = discover()
    assert "arch" in reg
    t = reg["arch"]
    assert (t.provider, t.version, t.category) == ("buildingsketch-arch", "0.1.0", "other")
    assert not [e for e in reg.errors if e.plugin == "arch"]


def test_cli_plugins_json_lists_arch(arch_site):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(arch_site)] + [p for p in [os.environ.get("PYTHONPATH")] if p])}
    r = subprocess.run([sys.executable, "-m", "buildingsketch", "plugins", "--json"], capture_output=True,
                       text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    rows = {p["name"]: p for p in json.loads(r.stdout)["plugins"]}
    assert rows["arch"]["provider"] == "buildingsketch-arch" and rows["arch"]["version"] == "0.1.0"


@dataclass
class _Pred:
    label: str | None
    confidence: float
    scores: dict


class ArchRecognizer:
    """A fake recognizer that calls everything `arch` (recognizing plug-in types is the real
    recognizer's job, tested elsewhere)."""

    segment = None

    def predict(self, strokes):
        return _Pred("arch", 0.95, {"arch": 0.95})

    def model_hashes(self):
        return {"fake": "arch"}


def _arch_engine(on_path):
    from buildingsketch.engine.world import Engine

    reg = discover()
    return Engine(Config(generation_worker=False), registry=Registry([reg["arch"]]), recognizer=ArchRecognizer())


def test_template_follows_the_stroke_language(on_path):
    import bsarch

    for seed in range(40):
        strokes = bsarch.template_arch(np.random.default_rng(seed))
        assert len(strokes) == 1
        s = strokes[0]
        assert s.dtype == np.float32 and s.ndim == 2 and s.shape[1] == 3 and len(s) >= 10
        size = float(np.ptp(s, axis=0).max())
        assert 0.05 * 0.95 <= size <= 0.6 * 1.001
        assert abs(float(s[:, 1].min())) < 1e-4  # legs reach the ground
        assert np.abs(s[:, [0, 2]]).max() <= 0.3 + size
        step = np.linalg.norm(np.diff(s, axis=0), axis=1)
        assert step.max() < 0.05 and step.std() > 0  # ~90 Hz, unevenly spaced
        assert np.isclose(s[0], s[-1], atol=1e-3).all() == False  # noqa: E712 - open stroke


def test_generator_builds_watertight_arches_through_the_engine(on_path):
    import bsarch

    eng = _arch_engine(on_path)
    try:
        entries = [{"strokes": bsarch.template_arch(np.random.default_rng(seed))} for seed in range(6)]
        run_entries(eng, entries)
        assert not eng.session.rejected, [r.reason for r in eng.session.rejected]
        blocks = eng.blocks()
        assert len(blocks) == 6
        for (_e, p), entry in zip(blocks, entries):
            assert p.block_type == "arch"
            assert p.mesh.triangle_count > 0 and p.mesh.is_watertight()
            assert set(np.unique(p.mesh.materials)) == {0}  # "wall"
            assert p.base_y == 0.0 and p.top_y > float(entry["strokes"][0][:, 1].max())
            legs = p.params["spring_height"]
            assert legs >= 0.8 * p.params["opening_width"]  # long straight legs, unlike a dome
            fp = p.footprint
            x, z = fp[:, 0], fp[:, 1]
            assert -0.5 * (np.dot(x, np.roll(z, -1)) - np.dot(np.roll(x, -1), z)) > 0  # CCW from above
    finally:
        eng.close()


def _known_arch(a=0.05, rise=0.04, spring=0.2, yaw=0.7) -> np.ndarray:
    left = np.stack([np.full(30, -a), np.linspace(0.0, spring, 30)], 1)
    th = np.linspace(np.pi, 0.0, 50)
    uv = np.concatenate([left, np.stack([a * np.cos(th), spring + rise * np.sin(th)], 1), left[::-1] * [-1, 1]])
    return np.stack([0.1 + np.cos(yaw) * uv[:, 0], uv[:, 1], -0.05 - np.sin(yaw) * uv[:, 0]], 1).astype(np.float32)


def test_generator_fits_a_known_arch(on_path):
    from bsarch import generate_arch
    from buildingsketch.engine.plugin_api import GenerateContext

    a, rise, spring = 0.05, 0.04, 0.2
    g = generate_arch(GenerateContext(strokes=[_known_arch(a, rise, spring)], appearance={}))
    assert g.params["opening_width"] == pytest.approx(2 * a, abs=1e-3)
    assert g.params["spring_height"] == pytest.approx(spring, abs=0.01)
    assert g.params["rise"] == pytest.approx(rise, abs=0.01)
    assert g.mesh.is_watertight()
    # the opening is really there: a vertical ray through the middle hits only the lintel
    import trimesh

    tm = trimesh.Trimesh(g.mesh.vertices, g.mesh.faces, process=False)
    assert tm.is_volume
    P = g.params
    box = P["width"] * P["height"] * P["depth"]
    opening = (P["opening_width"] * P["spring_height"] + np.pi / 4 * P["opening_width"] * P["rise"]) * P["depth"]
    assert tm.volume == pytest.approx(box - opening, rel=0.02)


@pytest.mark.parametrize("stroke, reason", [
    (np.zeros((3, 3)), "too few points"),
    (np.stack([np.linspace(0, 0.1, 30), np.full(30, 0.3), np.zeros(30)], 1), "flat"),
    (np.stack([0.1 * np.cos(np.linspace(0, np.pi, 60)), 0.3 + 0.1 * np.sin(np.linspace(0, np.pi, 60)),
               np.zeros(60)], 1), "dome"),
    (_known_arch() * [1, -1, 1] + [0, 0.3, 0], "dips"),  # an upright U
])
def test_degenerate_strokes_are_rejected(on_path, stroke, reason):
    from bsarch import generate_arch
    from buildingsketch.engine.plugin_api import GenerateContext

    with pytest.raises(Rejected, match=reason):
        generate_arch(GenerateContext(strokes=[stroke.astype(np.float32)], appearance={}))


def test_rejection_reaches_the_report(on_path):
    eng = _arch_engine(on_path)
    try:
        run_entries(eng, [{"strokes": [np.stack([np.linspace(0, 0.1, 30), np.full(30, 0.3), np.zeros(30)], 1)]}])
        assert not eng.blocks()
        assert [r.reason.split(":")[0] for r in eng.session.rejected] == ["arch"]
    finally:
        eng.close()
