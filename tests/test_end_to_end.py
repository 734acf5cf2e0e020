"""The whole engine with the real plug-ins and the shipped models: the demo replays to the
digest stored in its recording, `sketch` builds what the strokes mean, outputs are all written."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from buildingsketch.engine.bench.harness import template_strokes
from buildingsketch.engine.cli import demo_session_path
from buildingsketch.engine.io.recording import read_recording
from buildingsketch.engine.io.sketch import replay


def test_the_shipped_demo_replays_to_the_digest_stored_in_it():
    """Compared with the stored truth (recorded on another machine), not with another replay."""
    path = demo_session_path()
    rec = read_recording(path)
    assert rec.warnings == []
    assert rec.footer["blocks"] == 7 and len(rec.footer["digest"]) == 64
    res = replay(path)
    try:
        assert [w for w in res.warnings if "model" in w] == [], "demo session is stale: run scripts/record_demo_desktop.py"
        assert len(res.engine.blocks()) == rec.footer["blocks"]
        assert res.engine.session.rejected == [] and res.engine.session.plugin_errors == []
        assert res.failures(expect_digest=True) == []
        if res.same_libraries:  # with the pinned versions (constraints.txt), on any machine
            assert res.engine.digest() == rec.digest
        else:  # e.g. the oldest supported manifold3d triangulates differently: said, not hidden
            assert any("geometry and digest may differ" in w for w in res.warnings)
    finally:
        res.engine.close()


def test_demo_fails_loudly_when_a_generator_is_broken(tmp_path, monkeypatch, capsys):
    """A generator bug (as manifold3d 4 removing Manifold.compose was) makes the demo exit 1 with
    one line, and report.json files it as a plugin_error, not as the user's rejection."""
    from buildingsketch.engine import cli
    from buildingsketch.engine.geometry import csg

    def gone(*a, **k):  # the facade grammar no longer calls compose; every mass triangulates
        raise AttributeError("module 'manifold3d' has no attribute 'triangulate'")

    monkeypatch.setattr(csg.m3, "triangulate", gone)
    rc = cli.main(["demo", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1
    assert len(err) == 1 and "generator error" in err[0] and "AttributeError" in err[0], err
    rep = json.loads((tmp_path / "report.json").read_text())
    kinds = {r["kind"] for r in rep["rejected"]}
    assert "plugin_error" in kinds
    assert len(rep["blocks"]) < 7


def test_a_fresh_recording_replays_to_its_stored_digests(tmp_path):
    """Recorded and replayed on the same machine: both footer digests are reproduced, the
    machine-independent one and the bit-exact one."""
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "scripts"))
    try:
        import make_demo_session
    finally:
        sys.path.pop(0)
    from buildingsketch.engine.config import Config
    from buildingsketch.engine.world import Engine

    sc = make_demo_session.script(np.random.default_rng(5))
    path = tmp_path / "fresh.bsrec"
    eng = Engine(Config(seed=3))
    eng.start_recording(path)
    for f in sc.frames:
        eng.step(f)
    eng.stop_recording()
    live, exact = eng.digest(), eng.digest_exact()
    eng.close()
    res = replay(path)
    try:
        assert res.recorded_digest == live
        assert res.engine.digest() == live
        assert read_recording(path).footer["digest_exact"] == exact == res.engine.digest_exact()
        assert res.warnings == []
    finally:
        res.engine.close()


def test_demo_command_writes_every_output(tmp_path):
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "buildingsketch", "demo", "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    for name in ("model.glb", "model.obj", "model.mtl", "report.json", "render.png"):
        assert (out / name).stat().st_size > 0, name
    rep = json.loads((out / "report.json").read_text())
    assert rep["missing_outputs"] == []
    types = [b["type"] for b in rep["blocks"]]
    assert {"cuboid", "gable", "cylinder"} <= set(types)
    # massing figures in real-world units: the 12-floor tower, per tree and in total
    tower = rep["blocks"][0]
    assert tower["type"] == "cuboid" and tower["floors"] == 12
    assert tower["height_m"] == pytest.approx(tower["height"] * 100, rel=1e-3)
    assert tower["gross_floor_area_m2"] == pytest.approx(12 * tower["footprint_area_m2"], rel=1e-3)
    assert rep["totals"]["trees"] == 4 and rep["totals"]["blocks"] == 7
    assert rep["totals"]["gross_floor_area_m2"] == pytest.approx(
        sum(b.get("gross_floor_area_m2", 0) for b in rep["blocks"]), abs=0.05)
    assert "gross floor area" in r.stdout
    for b in rep["blocks"]:
        assert b["watertight"], b
        assert b["triangles"] > 0


def test_sketch_command_builds_a_stacked_building(tmp_path):
    tower = template_strokes("cuboid", 3, at=(0.0, 0.0), size=0.15)
    top = max(float(s[:, 1].max()) for s in tower)
    roof = template_strokes("hip", 4, at=(0.0, 0.0), size=0.15)
    lift = top - min(float(s[:, 1].min()) for s in roof) + 0.003
    roof = [s + np.array([0, lift, 0], dtype=np.float32) for s in roof]
    doc = {"blocks": [{"strokes": [s.tolist() for s in tower], "appearance": {"wall": "concrete"}},
                      {"strokes": [s.tolist() for s in roof]}]}
    from conftest import run_sketch_cli

    rep = run_sketch_cli(tmp_path, doc)
    assert [b["type"] for b in rep["blocks"]] == ["cuboid", "hip"], rep
    mass, roofb = rep["blocks"]
    assert roofb["parent"] == mass["id"] and roofb["tree"] == mass["tree"]
    assert roofb["base_y"] == pytest.approx(mass["top_y"], abs=1e-6)


def test_a_session_with_a_bad_entry_in_the_middle_builds_everything_else():
    """Hand-tracked session with the real models: cuboid, a random scrawl (rejected), then three
    more blocks. The scrawl is kept, marked rejected, and does not spoil the entries after it."""
    from buildingsketch.components import Stroke
    from buildingsketch.engine.config import Config
    from buildingsketch.engine.input.synth import SessionScript
    from buildingsketch.engine.world import Engine

    rng = np.random.default_rng(4)
    scrawl = (np.cumsum(rng.normal(0, 0.004, (120, 3)), axis=0) + [0.4, 0.3, 0.4]).astype(np.float32)
    sc = SessionScript()
    sc.idle(5)
    sc.generate(template_strokes("cuboid", 1, at=(0.0, 0.0), size=0.12, top=0.2, outline_only=True))
    sc.generate([scrawl])
    sc.generate(template_strokes("cylinder", 2, at=(0.3, 0.0), size=0.1, top=0.15, outline_only=True))
    sc.generate(template_strokes("freeform", 3, at=(-0.3, 0.0), size=0.15, top=0.1, outline_only=True))
    sc.generate(template_strokes("cuboid", 4, at=(0.0, 0.3), size=0.1, top=0.12, outline_only=True))
    sc.idle(20)
    with Engine(Config(seed=1)) as eng:
        eng.run(sc.frames)
        assert [p.block_type for _, p in eng.blocks()] == ["cuboid", "cylinder", "freeform", "cuboid"]
        assert [(r.entry, r.kind) for r in eng.session.rejected] == [(2, "unrecognized")]
        assert "closest" in eng.session.rejected[0].reason
        (sid,) = eng.session.rejected[0].stroke_ids
        assert eng.component(sid, Stroke).rejected
