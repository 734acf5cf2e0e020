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


# ------------------------------------------------------------------------------------------
# stacked buildings: the facade the stairs were drawn beside, from the floor it starts on


def box_mass(bid, x0, z0, x1, z1, base_y, top_y, floors):
    fp = pg.ensure_ccw(np.array([[x0, z0], [x1, z0], [x1, z1], [x0, z1]], dtype=np.float64))
    return BlockInfo(bid, "cuboid", "mass", fp, base_y, top_y, {"floors": floors, "top_outline": fp.tolist()})


def stack():
    """A 5-floor block (12 x 8 cm, to 15 cm) and a 4-floor one on its left half, flush with its
    front (z = +0.04) and left facades, set back from its right one by 6 cm (x = 0)."""
    low = box_mass(1, -0.06, -0.04, 0.06, 0.04, 0.0, 0.15, 5)
    up = box_mass(2, -0.06, -0.04, 0.0, 0.04, 0.15, 0.27, 4)
    return low, up


def test_stairs_beside_a_flush_upper_facade_run_down_to_the_ground():
    low, up = stack()
    g = S.stairs(GenerateContext(strokes=[wave((-0.03, 0.055), y0=0.16, height=0.1)], appearance={}, blocks=[low, up]))
    assert_valid_generated(g)
    assert g.parent == 2 and g.params["attached_to"] == 2 and g.params["starts_on"] is None
    assert g.base_y == 0.0 and g.top_y >= up.top_y - 1e-6
    assert g.params["floors"] == 9 and g.params["turns"] == 9
    # outside both facades it passes
    for blk in (low, up):
        assert pg.overlap_area(g.footprint, blk.footprint) < 1e-9
    # (the first flight's 20 cm slab sits in what carries it)
    assert g.mesh.vertices[:, 1].min() == pytest.approx(0.0, abs=0.0021)


def test_stairs_beside_a_set_back_upper_facade_start_on_the_roof_below():
    low, up = stack()
    g = S.stairs(GenerateContext(strokes=[wave((0.015, 0.0), y0=0.16, height=0.1, yaw=np.pi / 2)], appearance={},
                                 blocks=[low, up]))
    assert_valid_generated(g)
    assert g.params["attached_to"] == 2 and g.params["starts_on"] == 1
    assert g.base_y == up.base_y == low.top_y
    assert g.params["floors"] == 4
    assert pg.overlap_area(g.footprint, up.footprint) < 1e-9
    # they stand on the lower block's roof, within its outline
    assert pg.overlap_area(g.footprint, low.footprint) == pytest.approx(pg.area_from_above(g.footprint), rel=1e-6)
    assert g.mesh.vertices[:, 1].min() == pytest.approx(low.top_y, abs=0.0021)


def test_stairs_drawn_low_beside_a_stack_serve_the_lower_block():
    low, up = stack()
    g = S.stairs(GenerateContext(strokes=[wave((-0.03, 0.055), y0=0.01, height=0.12)], appearance={}, blocks=[up, low]))
    assert_valid_generated(g)
    assert g.params["attached_to"] == 1 and g.base_y == 0.0 and g.params["floors"] == 5
    assert g.top_y == pytest.approx(low.top_y, abs=0.02)


def test_stairs_clear_a_lower_block_that_reaches_further_out():
    """An upper block set back 1 cm from the lower one's front: stairs drawn beside it, mostly
    off the lower roof, run to the ground and stand clear of the lower block's facade too."""
    low = box_mass(1, -0.06, -0.04, 0.06, 0.04, 0.0, 0.15, 5)
    up = box_mass(2, -0.06, -0.04, 0.0, 0.03, 0.15, 0.27, 4)
    g = S.stairs(GenerateContext(strokes=[wave((-0.03, 0.045), y0=0.16, height=0.1)], appearance={}, blocks=[low, up]))
    assert_valid_generated(g)
    assert g.params["attached_to"] == 2 and g.base_y == 0.0
    assert pg.overlap_area(g.footprint, low.footprint) < 1e-9 and g.footprint[:, 1].min() >= 0.04 - 1e-9
