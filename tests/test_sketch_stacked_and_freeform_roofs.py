"""Through `sketch` files and the whole engine (real recognizer and plug-ins): stairs drawn beside
an upper block of a stacked building, and roofs drawn onto freeform masses."""
from __future__ import annotations

import json

import numpy as np
import pytest

from meshchecks import assert_valid_mesh

from buildingsketch.components import Hierarchy
from buildingsketch.engine.geometry import synth
from buildingsketch.engine.geometry import polygon as pg
from buildingsketch.engine.io.sketch import sketch
from buildingsketch.engine.mesh import MATERIAL_ID
from buildingsketch.plugins.roofs import skeleton as sk


def loop(rng, outline, y):
    return synth.noisy_loop(pg.ensure_ccw(np.asarray(outline, dtype=np.float64)), y, rng).tolist()


def rect(x0, z0, x1, z1):
    return [[x0, z0], [x1, z0], [x1, z1], [x0, z1]]


def wave(rng, c, y0, height, yaw=0.0, periods=4, amp=0.01, n=240):
    t = np.linspace(0, 1, n)
    d = np.array([np.cos(yaw), 0.0, np.sin(yaw)])
    p = np.array([c[0], y0, c[1]]) + np.outer(amp * np.sin(2 * np.pi * periods * t), d)
    p[:, 1] += height * t
    return (p + rng.normal(0, 0.0008, p.shape)).tolist()


def run(tmp_path, blocks):
    f = tmp_path / "s.json"
    f.write_text(json.dumps({"blocks": blocks}))
    return sketch(f)


def test_stairs_drawn_beside_the_upper_block_of_a_stack(tmp_path):
    """A 3-floor block, a 3-floor one on its left part (flush with its front, set back from its
    right side). Stairs beside the upper front facade run from the ground; stairs beside the
    set-back side stand on the lower roof. Nothing floats."""
    rng = np.random.default_rng(5)
    ap = {"window": "rect", "wall": "brick", "floor_height": 3.0}
    res = run(tmp_path, [
        {"strokes": [loop(rng, rect(-0.1, -0.07, 0.1, 0.07), 0.09)], "appearance": ap},
        {"strokes": [loop(rng, rect(-0.1, -0.01, 0.0, 0.07), 0.18)], "appearance": ap},
        {"strokes": [wave(rng, (-0.05, 0.085), 0.095, 0.08)]},
        {"strokes": [wave(rng, (0.015, 0.035), 0.095, 0.08, yaw=np.pi / 2)]},
    ])
    eng = res.engine
    try:
        assert res.failures() == [] and eng.session.rejected == []
        (low, lp), (up, upp), (front, fp), (side, sp) = eng.blocks()
        assert [p.block_type for p in (lp, upp, fp, sp)] == ["cuboid", "cuboid", "stairs", "stairs"]
        assert upp.base_y == pytest.approx(lp.top_y)
        assert fp.params["attached_to"] == up and sp.params["attached_to"] == up
        assert fp.base_y == 0.0 and fp.params["starts_on"] is None and fp.params["floors"] == 6
        assert sp.base_y == pytest.approx(upp.base_y) and sp.params["starts_on"] == low and sp.params["floors"] == 3
        for p in (fp, sp):
            assert p.top_y >= upp.top_y - 1e-6
            assert pg.overlap_area(p.footprint, upp.footprint) < 1e-9
        assert pg.overlap_area(fp.footprint, lp.footprint) < 1e-9
        assert not any(eng.component(e, Hierarchy).floating for e, _ in eng.blocks())
        # both stairs belong to the block whose facade they climb (so moving it takes them),
        # the flush ones though they stand a little off it, the set-back ones though they
        # stand on the lower roof; and all of it is one building
        h = {e: eng.component(e, Hierarchy) for e, _ in eng.blocks()}
        assert h[front].parent == up and h[side].parent == up and h[up].parent == low
        assert h[front].support == "attached" and h[side].support == "block"
        assert {x.tree for x in h.values()} == {low}
    finally:
        eng.close()


@pytest.mark.skipif(not sk.available(), reason=f"compas_cgal missing: {sk.IMPORT_ERROR}")
def test_gable_and_hip_drawn_onto_freeform_masses_follow_their_outlines(tmp_path):
    rng = np.random.default_rng(11)
    L = np.array([[0, 0], [0.2, 0], [0.2, 0.08], [0.08, 0.08], [0.08, 0.18], [0, 0.18]]) - [0.3, 0.09]
    t = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    # a kidney, its hollow side 2 cm deep (with 0.04 instead of 0.05 the hollow is 1 cm and the
    # outline a D: one flat side and a bulge, which the recognizer reads either way, cuboid or
    # freeform, at ~0.5: docs/recognition.md, Known gaps)
    kidney = np.stack([0.12 * np.cos(t) + 0.2, 0.07 * np.sin(t) + 0.05 * np.cos(2 * t)], 1)

    def lam(c, y, w, h, hip=False):
        o, d, up = np.array([c[0], y, c[1]]), np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
        pts = [o - w / 2 * d, o - w / 5 * d + h * up, o + w / 5 * d + h * up, o + w / 2 * d] if hip else \
            [o - w / 2 * d, o + h * up, o + w / 2 * d]
        return synth.noisy_polyline(pts, rng).tolist()

    ap = {"window": "rect", "wall": "brick"}
    res = run(tmp_path, [
        {"strokes": [loop(rng, L, 0.1)], "appearance": ap},
        {"strokes": [lam(pg.pole(pg.ensure_ccw(L)), 0.104, 0.16, 0.04)]},
        {"strokes": [loop(rng, kidney, 0.1)], "appearance": ap},
        {"strokes": [lam(pg.pole(pg.ensure_ccw(kidney)), 0.104, 0.2, 0.04, hip=True)]},
    ])
    eng = res.engine
    try:
        assert res.failures() == [] and eng.session.rejected == []
        (m1, p1), (r1, q1), (m2, p2), (r2, q2) = eng.blocks()
        assert [p.block_type for p in (p1, q1, p2, q2)] == ["freeform", "gable", "freeform", "hip"]
        assert q1.params["fitted_to"] == m1 and q2.params["fitted_to"] == m2
        assert q1.params["roof_shape"] == "straight skeleton gable (ridge ends)" and len(q1.params["gable_walls"]) == 2
        assert q2.params["roof_shape"] == "straight skeleton hip"
        for q, p in ((q1, p1), (q2, p2)):
            assert "fallback" not in q.params
            assert_valid_mesh(q.mesh)
            assert pg.iou(q.footprint, np.asarray(p.params["top_outline"])) > 0.999
        assert MATERIAL_ID["wall"] in set(np.unique(q1.mesh.materials))  # the gable walls
    finally:
        eng.close()
