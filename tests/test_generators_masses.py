"""Mass generators (plugins/masses/generators.py) on hand-made noisy strokes."""
from __future__ import annotations

import json

import msgpack
import numpy as np
import pytest

from meshchecks import assert_valid_generated

from buildingsketch.engine.geometry import synth
from buildingsketch.engine.geometry import polygon as pg
from buildingsketch.engine.plugin_api import BlockInfo, GenerateContext, Rejected
from buildingsketch.plugins.masses import generators as G


def rect(cx, cz, L, W, yaw=0.4):
    u = np.array([np.cos(yaw), np.sin(yaw)])
    v = np.array([-u[1], u[0]])
    c = np.array([cx, cz])
    return pg.ensure_ccw(np.array([c + a * L / 2 * u + b * W / 2 * v for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]))


def check(g):
    assert_valid_generated(g)
    assert g.footprint.shape[1] == 2
    bb = g.mesh.bbox()
    assert bb[0, 1] == pytest.approx(g.base_y, abs=1e-5) and bb[1, 1] == pytest.approx(g.top_y, abs=1e-5)


def ctx(strokes, **kw):
    return GenerateContext(strokes=strokes, appearance=kw.pop("appearance", {}), **kw)


def test_cuboid_from_noisy_top_only():
    rng = np.random.default_rng(10)
    truth = rect(0.05, -0.02, 0.16, 0.09)
    g = G.cuboid(ctx([synth.noisy_loop(truth, 0.3, rng)]))
    check(g)
    assert pg.iou(g.footprint, truth) > 0.93
    assert g.base_y == 0.0 and g.parent is None
    assert g.top_y == pytest.approx(0.3, abs=0.004)
    assert g.params["floors"] == 10 and g.params["door"] and g.params["windows"] > 20


def test_downward_strokes_set_height_any_order():
    rng = np.random.default_rng(11)
    truth = rect(0.0, 0.0, 0.12, 0.08)
    top = synth.noisy_loop(truth, 0.4, rng)
    downs = [synth.downward([truth[k][0], 0.4, truth[k][1]], 0.25, rng) for k in (0, 2)]
    g1 = G.cuboid(ctx(downs + [top]))
    g2 = G.cuboid(ctx([top] + downs))
    check(g1)
    assert (g1.top_y - g1.base_y) == pytest.approx(0.25, rel=0.05)
    assert g1.mesh.vertices.tobytes() == g2.mesh.vertices.tobytes()
    assert g1.params["tilts_deg"] == [0.0] * 4


def test_tilted_facade():
    rng = np.random.default_rng(12)
    truth = rect(0.0, 0.0, 0.12, 0.08, yaw=0.0)
    top = synth.noisy_loop(truth, 0.3, rng, jitter=0.0008)
    e0, e1 = truth[0], truth[1]
    mid = 0.5 * (e0 + e1)
    n = pg.outward_normals(truth)[0]
    d = synth.downward([mid[0], 0.3, mid[1]], 0.2, rng, tilt_out=n, tilt_deg=20, jitter=0.0008)
    g = G.cuboid(ctx([top, d]))
    check(g)
    tilts = g.params["tilts_deg"]
    assert sum(1 for t in tilts if t != 0.0) == 1 and max(tilts) == pytest.approx(20, abs=4)
    assert pg.area_from_above(g.footprint) > pg.area_from_above(g.params["top_outline"])


def test_mass_on_top_of_another():
    rng = np.random.default_rng(13)
    low = G.cuboid(ctx([synth.noisy_loop(rect(0, 0, 0.2, 0.15), 0.15, rng)]))
    blk = BlockInfo(7, "cuboid", "mass", low.footprint, low.base_y, low.top_y, low.params)
    up = G.cylinder(ctx([synth.noisy_loop(synth.ellipse(np.random.default_rng(1)) * 0.2, 0.3, rng)], blocks=[blk]))
    check(up)
    assert up.base_y == pytest.approx(low.top_y) and up.parent == 7
    assert not up.params["door"]  # no door on an upper block
    # elsewhere: reaches the ground
    far = G.cuboid(ctx([synth.noisy_loop(rect(2.0, 2.0, 0.1, 0.1), 0.3, rng)], blocks=[blk]))
    assert far.base_y == 0.0 and far.parent is None


def test_cylinder_fits_ellipse():
    rng = np.random.default_rng(14)
    truth = synth.ellipse(rng)
    g = G.cylinder(ctx([synth.noisy_loop(truth, 0.25, rng)]))
    check(g)
    assert pg.iou(g.footprint, truth) > 0.95
    assert g.params["facades"] == 1


def test_freeform_with_and_without_segmenter():
    rng = np.random.default_rng(15)
    truth = synth.l_shape(rng)
    s = synth.noisy_loop(truth, 0.2, rng)
    g = G.freeform(ctx([s]))
    check(g)
    assert pg.iou(g.footprint, truth) > 0.9
    assert g.params["segmenter"] in ("straw", "fallback")
    calls = []

    def seg(points):
        calls.append(len(points))
        from buildingsketch.engine.geometry.fitting import fallback_segment
        return fallback_segment(points)

    g2 = G.freeform(ctx([s], segment=seg))
    check(g2)
    assert calls and g2.params["segmenter"] == "context"

    def broken(points):
        raise RuntimeError("model missing")

    g3 = G.freeform(ctx([s], segment=broken))  # a broken segmenter falls back
    check(g3)
    g4 = G.freeform(ctx([s], segment=lambda p: np.zeros(len(p), dtype=np.int8)))  # all corners: unusable
    check(g4)
    assert g4.params["segmenter"] != "context"


def test_appearance_changes_mesh():
    rng = np.random.default_rng(16)
    s = synth.noisy_loop(rect(0, 0, 0.12, 0.1), 0.12, rng)
    meshes = {}
    for app in ({"window": "rect"}, {"window": "none"}, {"window": "ribbon"}, {"window": "arched"},
                {"wall": "glass"}, {"wall": "concrete"}, {"floor_height": 4.0}):
        g = G.cuboid(ctx([s], appearance=app))
        check(g)
        meshes[json.dumps(app)] = g
    assert meshes['{"window": "none"}'].mesh.triangle_count == 12
    glass = meshes['{"wall": "glass"}'].mesh
    assert (glass.materials == 1).sum() > (glass.materials == 0).sum()
    assert meshes['{"floor_height": 4.0}'].params["floors"] == 3
    digests = {k: g.mesh.vertices.tobytes() + g.mesh.faces.tobytes() for k, g in meshes.items()}
    assert len(set(digests.values())) == len(digests)


def test_model_scale():
    rng = np.random.default_rng(17)
    s = synth.noisy_loop(rect(0, 0, 0.12, 0.1), 0.12, rng)
    g = G.cuboid(ctx([s], model_scale=50.0))
    check(g)
    assert g.params["floors"] == 2  # 0.12 m * 50 = 6 m real -> 2 floors of 3 m


@pytest.mark.parametrize("kind", ["cuboid", "cylinder", "freeform"])
def test_degenerate_inputs_are_rejected(kind):
    fn = getattr(G, kind)
    t = np.linspace(0, 1, 40)
    cases = [
        [],
        [np.zeros((30, 3), dtype=np.float32)],  # coincident
        [np.column_stack([t, np.full(40, 0.2), 0.5 * t]).astype(np.float32)],  # collinear, open
        [np.full((30, 3), np.nan, dtype=np.float32)],
        [synth.noisy_loop(rect(0, 0, 0.1, 0.1), 0.0, np.random.default_rng(0), jitter=0.0)],  # height 0
    ]
    for strokes in cases:
        with pytest.raises(Rejected) as e:
            fn(ctx(strokes))
        assert str(e.value) and "\n" not in str(e.value)


def test_self_intersecting_freeform_rejected():
    t = np.linspace(0, 2 * np.pi, 200)
    eight = np.column_stack([0.1 * np.sin(t), np.full(200, 0.2), 0.1 * np.sin(t) * np.cos(t)]).astype(np.float32)
    with pytest.raises(Rejected):
        G.freeform(ctx([eight]))


def test_deterministic():
    rng = np.random.default_rng(18)
    s = synth.noisy_loop(synth.l_shape(rng), 0.2, rng)
    a, b = G.freeform(ctx([s])), G.freeform(ctx([s]))
    assert a.mesh.vertices.tobytes() == b.mesh.vertices.tobytes()
    assert a.mesh.materials.tobytes() == b.mesh.materials.tobytes()
    assert msgpack.packb(a.params) == msgpack.packb(b.params)


def test_a_crenellated_outline_keeps_the_window_budget():
    """128 short facades each wanted a window per floor (959 windows, 250 ms): the budget is
    the block's, so the widest facades keep theirs and the mesh stays valid."""
    from buildingsketch.engine.geometry import facade
    from meshchecks import assert_valid_mesh

    k, pts = 64, []
    for i in range(k):
        r = 0.1 if i % 2 == 0 else 0.09
        for a in (2 * np.pi * i / k, 2 * np.pi * (i + 0.5) / k):
            pts.append((r * np.cos(a), r * np.sin(a)))
    top = np.array(pts)[::-1]
    st = facade.Style.from_appearance({"floor_height": 3.0, "window": "rect", "wall": "brick"}, 100.0)
    mesh, info = facade.build_mass(top, top, 0.0, 0.3, st)
    assert 0 < info["windows"] <= facade.MAX_OPENINGS
    assert info["windowless_facades"] > 0
    assert_valid_mesh(mesh)
