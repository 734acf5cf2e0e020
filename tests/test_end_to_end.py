"""The whole engine with the real plug-ins and the shipped models: the demo replays to the
digest stored in its recording, `sketch` builds what the strokes mean, outputs are all written."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from buildingsketch.engine.bench import template_strokes
from buildingsketch.engine.cli import demo_session_path
from buildingsketch.engine.recording import read_recording
from buildingsketch.engine.runner import replay


def test_demo_replays_to_the_same_digest_twice():
    path = demo_session_path()
    rec = read_recording(path)
    assert rec.warnings == []
    digests = []
    for _ in range(2):
        res = replay(path)
        try:
            assert [w for w in res.warnings if "model" in w] == [], "demo session is stale: run scripts/make_demo_session.py"
            digests.append(res.engine.digest())
            assert len(res.engine.blocks()) >= 4
        finally:
            res.engine.close()
    assert digests[0] == digests[1]


def test_a_fresh_recording_replays_to_its_stored_digest(tmp_path):
    """Recorded and replayed on the same machine: the footer digest is reproduced exactly.
    (The bundled demo was recorded elsewhere; floating point may differ across CPUs.)"""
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
    live = eng.digest()
    eng.close()
    res = replay(path)
    try:
        assert res.recorded_digest == live
        assert res.engine.digest() == live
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
    p = tmp_path / "s.json"
    p.write_text(json.dumps(doc))
    r = subprocess.run([sys.executable, "-m", "buildingsketch", "sketch", str(p), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    rep = json.loads((tmp_path / "o" / "report.json").read_text())
    assert [b["type"] for b in rep["blocks"]] == ["cuboid", "hip"], rep
    mass, roofb = rep["blocks"]
    assert roofb["parent"] == mass["id"] and roofb["tree"] == mass["tree"]
    assert roofb["base_y"] == pytest.approx(mass["top_y"], abs=1e-6)
