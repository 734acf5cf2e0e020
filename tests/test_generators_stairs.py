"""Stairs generator (plugins/stairs/generators.py)."""
from __future__ import annotations


import numpy as np
import pytest

from meshchecks import assert_valid_generated

from buildingsketch.engine.geometry import synth
from buildingsketch.engine.geometry import polygon as pg
from buildingsketch.engine.mesh import MATERIAL_ID
from buildingsketch.engine.plugin_api import BlockInfo, GenerateContext, Rejected
from buildingsketch.plugins.masses import generators as M
from buildingsketch.plugins.stairs import generators as S


def wave(c, y0=0.02, height=0.15, periods=4, amp=0.01, yaw=0.0, n=240):
    t = np.linspace(0, 1, n)
    d = np.array([np.cos(yaw), 0.0, np.sin(yaw)])
    pts = np.array([c[0], y0, c[1]]) + np.outer(amp * np.sin(2 * np.pi * periods * t), d)
    pts[:, 1] += height * t
    return pts.astype(np.float32)


def block(kind="cuboid", top_y=0.15, bid=3):
    rng = np.random.default_rng(40)
    L = pg.ensure_ccw(np.array([[-0.06, -0.04], [0.06, -0.04], [0.06, 0.04], [-0.06, 0.04]]))
    if kind == "cylinder":
        t = np.linspace(0, 2 * np.pi, 80, endpoint=False)
        L = pg.ensure_ccw(np.stack([0.05 * np.cos(t), 0.05 * np.sin(t)], 1))
    g = getattr(M, kind)(GenerateContext(strokes=[synth.noisy_loop(L, top_y, rng)], appearance={"window": "none"}))
    return BlockInfo(bid, kind, "mass", g.footprint, g.base_y, g.top_y, g.params)


def check(g, blk):
    assert_valid_generated(g)
    m = g.mesh
    assert set(np.unique(m.materials)) == {MATERIAL_ID["stairs"], MATERIAL_ID["frame"]}
    # outside the mass: the stairs' footprint does not overlap the mass's footprint
    assert pg.overlap_area(g.footprint, blk.footprint) < 1e-9


def test_stairs_beside_cuboid_one_turn_per_floor():
    blk = block()
    g = S.stairs(GenerateContext(strokes=[wave((0.0, 0.06))], appearance={}, blocks=[blk]))
    check(g, blk)
    assert g.parent == 3
    assert g.params["turns"] == blk.params["floors"] == 5
    assert g.base_y == blk.base_y
    assert g.top_y >= blk.top_y - 1e-6
    # attached to the facade at z = +0.04 (the nearest one)
    assert g.footprint[:, 1].min() >= 0.04 - 1e-3


def test_stairs_beside_cylinder_clear_the_curved_wall():
    blk = block("cylinder", top_y=0.09)
    g = S.stairs(GenerateContext(strokes=[wave((0.07, 0.0), height=0.08)], appearance={}, blocks=[blk]))
    check(g, blk)
    assert g.params["turns"] == 3


def test_stairs_without_mass_rejected():
    with pytest.raises(Rejected) as e:
        S.stairs(GenerateContext(strokes=[wave((0.0, 0.0))], appearance={}))
    assert "mass" in str(e.value)
    far = block()
    with pytest.raises(Rejected):
        S.stairs(GenerateContext(strokes=[wave((3.0, 3.0))], appearance={}, blocks=[far]))


def test_stairs_degenerate_rejected():
    blk = block()
    for strokes in ([], [np.full((20, 3), np.nan, dtype=np.float32)]):
        with pytest.raises(Rejected):
            S.stairs(GenerateContext(strokes=strokes, appearance={}, blocks=[blk]))


def test_stairs_deterministic():
    blk = block()
    a = S.stairs(GenerateContext(strokes=[wave((0.0, 0.06))], appearance={}, blocks=[blk]))
    b = S.stairs(GenerateContext(strokes=[wave((0.0, 0.06))], appearance={}, blocks=[blk]))
    assert a.mesh.vertices.tobytes() == b.mesh.vertices.tobytes()
