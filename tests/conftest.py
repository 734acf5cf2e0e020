"""Shared fixtures. `toy_registry` holds a documented fake block type and `ToyRecognizer` a
documented fake recognizer, so engine-core tests do not depend on trained models."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from buildingsketch.engine.config import Config
from buildingsketch.engine.mesh import Mesh
from buildingsketch.engine.plugin_api import BlockType, Generated, Registry, Rejected


@dataclass
class Prediction:
    label: str | None
    confidence: float
    scores: dict


def square(cx=0.0, cz=0.0, y=0.3, half=0.05, n=40):
    t = np.linspace(0, 4, n, endpoint=False)
    pts = []
    for u in t:
        side, f = int(u), u - int(u)
        corners = [(-1, -1), (1, -1), (1, 1), (-1, 1), (-1, -1)]
        a, b = np.array(corners[side]), np.array(corners[side + 1])
        x, z = a + (b - a) * f
        pts.append((cx + half * x, y, cz + half * z))
    pts.append(pts[0])
    return np.array(pts, dtype=np.float32)


def box_mesh(x0, x1, y0, y1, z0, z1) -> Mesh:
    v = np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)], dtype=np.float32)
    f = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
         (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    return Mesh(v, np.array(f), np.zeros(12))


def toy_template(rng):
    return [square(rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), rng.uniform(0.1, 0.5), rng.uniform(0.03, 0.2))]


def toy_generate(ctx):
    pts = np.concatenate(ctx.strokes)
    if len(pts) < 3:
        raise Rejected("too few points")
    (x0, _, z0), (x1, _, z1) = pts.min(axis=0), pts.max(axis=0)
    top = float(pts[:, 1].max())
    if x1 - x0 < 1e-3 or z1 - z0 < 1e-3:
        raise Rejected("flat outline")
    base, parent = 0.0, None
    for b in ctx.blocks:
        bx0, bz0 = b.footprint.min(axis=0)
        bx1, bz1 = b.footprint.max(axis=0)
        if x0 < bx1 and bx0 < x1 and z0 < bz1 and bz0 < z1 and b.top_y < top and b.top_y > base:
            base, parent = b.top_y, b.id
    fp = np.array([[x0, z0], [x0, z1], [x1, z1], [x1, z0]])
    return Generated({"size": [float(x1 - x0), float(z1 - z0)]}, box_mesh(x0, x1, base, top, z0, z1), fp, base, top, parent)


def boom_generate(ctx):
    raise RuntimeError("boom")


class ToyRecognizer:
    """A documented fake of Recognizer: closed loops are 'toybox', open strokes 'toyboom',
    a single point or nothing is unrecognized."""

    def predict(self, strokes):
        pts = [np.asarray(s, dtype=np.float32) for s in strokes if len(s)]
        if not pts or sum(len(p) for p in pts) < 5:
            return Prediction(None, 0.0, {"toybox": 0.0, "toyboom": 0.0})
        closed = np.linalg.norm(pts[0][0] - pts[0][-1]) < 0.02
        label = "toybox" if closed else "toyboom"
        return Prediction(label, 0.97, {"toybox": 0.97 if closed else 0.03, "toyboom": 0.03 if closed else 0.97})

    segment = None

    def model_hashes(self):
        return {"toy": "0"}


def run_sketch_cli(tmp_path, doc: dict) -> dict:
    """`buildingsketch sketch` on `doc` in a fresh process, as a user runs it: must exit 0;
    returns the report.json it wrote."""
    import json
    import subprocess
    import sys

    p = tmp_path / "s.json"
    p.write_text(json.dumps(doc))
    r = subprocess.run([sys.executable, "-m", "buildingsketch", "sketch", str(p), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return json.loads((tmp_path / "o" / "report.json").read_text())


@pytest.fixture
def toy_registry():
    return Registry([BlockType("toybox", "mass", toy_template, toy_generate, provider="tests", version="1"),
                     BlockType("toyboom", "other", toy_template, boom_generate, provider="tests", version="1")])


@pytest.fixture
def make_engine(toy_registry):
    engines = []

    def make(**cfg):
        from buildingsketch.engine.world import Engine

        e = Engine(Config(**{"strict": True, **cfg}), registry=toy_registry, recognizer=ToyRecognizer())
        engines.append(e)
        return e

    yield make
    for e in engines:
        e.close()
