"""Roof generators (plugins/roofs/generators.py): freestanding, fitted onto masses, snapped."""
from __future__ import annotations


import msgpack
import numpy as np
import pytest

from meshchecks import assert_valid_generated

from buildingsketch.engine.geometry import synth
from buildingsketch.engine.geometry import polygon as pg
from buildingsketch.engine.plugin_api import BlockInfo, GenerateContext, Rejected
from buildingsketch.plugins.masses import generators as M
from buildingsketch.plugins.roofs import generators as R

RNG_SEED = 30


def check(g):
    assert_valid_generated(g)


def profile(kind, rng, c=(0.0, 0.0), y=0.2, w=0.1, yaw=0.0, h=0.04):
    """Roof strokes in the vertical plane through c along yaw."""
    d = np.array([np.cos(yaw), 0.0, np.sin(yaw)])
    o = np.array([c[0], y, c[1]])
    up = np.array([0.0, 1.0, 0.0])

    def P(*uv):
        return [o + a * d + b * up for a, b in uv]

    if kind == "gable":
        return [synth.noisy_polyline(P((-w / 2, 0), (0.0, h), (w / 2, 0)), rng)]
    if kind == "hip":
        return [synth.noisy_polyline(P((-w / 2, 0), (-w / 5, h), (w / 5, h), (w / 2, 0)), rng)]
    if kind == "shed":
        return [synth.noisy_line(*P((-w / 2, 0), (w / 2, h)), rng)]
    if kind == "pyramid":
        d2 = np.array([-d[2], 0.0, d[0]])
        s2 = [o + a * d2 + b * up for a, b in ((-w / 2, 0), (0.0, h), (w / 2, 0))]
        return [synth.noisy_polyline(P((-w / 2, 0), (0.0, h), (w / 2, 0)), rng), synth.noisy_polyline(s2, rng)]
    if kind == "cone":
        return [synth.noisy_line(*P((0.0, h), (-w / 2, 0)), rng), synth.noisy_line(*P((0.0, h), (w / 2, 0)), rng)]
    if kind == "dome":
        t = np.linspace(0, np.pi, 60)
        return [synth.noisy_polyline(P(*[(w / 2 * np.cos(a), h * np.sin(a)) for a in t]), rng, spacing=0.001)]
    raise ValueError(kind)


def mass(kind, outline, top_y, rng, bid=1):
    g = getattr(M, kind)(GenerateContext(strokes=[synth.noisy_loop(outline, top_y, rng)], appearance={"window": "none"}))
    return BlockInfo(bid, kind, "mass", g.footprint, g.base_y, g.top_y, g.params)


def rect(L, W):
    return pg.ensure_ccw(np.array([[-L / 2, -W / 2], [L / 2, -W / 2], [L / 2, W / 2], [-L / 2, W / 2]]))


@pytest.mark.parametrize("kind", ["gable", "hip", "shed", "pyramid", "cone", "dome"])
def test_freestanding_roofs(kind):
    rng = np.random.default_rng(RNG_SEED)
    g = getattr(R, kind)(GenerateContext(strokes=profile(kind, rng, yaw=0.7), appearance={}))
    check(g)
    assert g.parent is None and g.params["fitted_to"] is None
    assert g.base_y == pytest.approx(0.2, abs=0.005)
    assert g.top_y - g.base_y == pytest.approx(0.04, rel=0.2)


@pytest.mark.parametrize("kind", ["gable", "hip", "shed", "pyramid"])
def test_box_roofs_fit_onto_cuboid(kind):
    rng = np.random.default_rng(RNG_SEED + 1)
    blk = mass("cuboid", rect(0.12, 0.08), 0.2, rng)
    g = getattr(R, kind)(GenerateContext(strokes=profile(kind, rng, y=0.205, w=0.115), appearance={}, blocks=[blk]))
    check(g)
    assert g.parent == 1 and g.params["fitted_to"] == 1
    assert g.base_y == blk.top_y
    assert pg.iou(g.footprint, blk.footprint) > 0.999
    assert g.mesh.vertices[:, 1].min() == pytest.approx(blk.top_y, abs=1e-5)


@pytest.mark.parametrize("kind", ["cone", "dome"])
def test_round_roofs_fit_onto_cylinder(kind):
    rng = np.random.default_rng(RNG_SEED + 2)
    t = np.linspace(0, 2 * np.pi, 96, endpoint=False)
    blk = mass("cylinder", pg.ensure_ccw(np.stack([0.06 * np.cos(t), 0.04 * np.sin(t)], 1)), 0.25, rng)
    g = getattr(R, kind)(GenerateContext(strokes=profile(kind, rng, y=0.25, w=0.1), appearance={}, blocks=[blk]))
    check(g)
    assert g.parent == 1 and g.base_y == blk.top_y
    assert pg.iou(g.footprint, blk.footprint) > 0.999


def test_incompatible_mass_is_not_fitted():
    rng = np.random.default_rng(RNG_SEED + 3)
    blk = mass("cuboid", rect(0.12, 0.08), 0.2, rng)
    g = R.dome(GenerateContext(strokes=profile("dome", rng, y=0.2, w=0.06), appearance={}, blocks=[blk]))
    check(g)
    assert g.params["fitted_to"] is None


@pytest.mark.parametrize("kind", ["gable", "hip", "shed", "pyramid"])
def test_roof_over_freeform_follows_the_outline(kind):
    """Every box roof fits a freeform mass's outline (tests/test_roofs_skeleton.py has the
    shapes); without the straight-skeleton library, hip and gable use the inset roof and say so."""
    from buildingsketch.plugins.roofs import skeleton as sk

    rng = np.random.default_rng(RNG_SEED + 4)
    L = pg.ensure_ccw(np.array([[0, 0], [0.2, 0], [0.2, 0.08], [0.08, 0.08], [0.08, 0.18], [0, 0.18]]) - 0.09)
    blk = mass("freeform", L, 0.2, rng)
    g = getattr(R, kind)(GenerateContext(strokes=profile(kind, rng, y=0.2, w=0.18), appearance={}, blocks=[blk]))
    check(g)
    assert g.parent == 1 and g.params["fitted_to"] == 1
    assert pg.iou(g.footprint, blk.footprint) > 0.999
    if g.params["roof_shape"] == "inset":  # only hip and gable need the library (and a pyramid
        # over an outline not star-shaped from its pole, which is a hip)
        assert not sk.available() and kind != "shed" and "unavailable" in g.params["fallback"]
    else:
        assert "fallback" not in g.params
        assert kind in g.params["roof_shape"] or (kind == "pyramid" and "hip" in g.params["roof_shape"])


def test_bottom_points_attracted_to_nearby_edge():
    rng = np.random.default_rng(RNG_SEED + 5)
    blk = mass("cylinder", pg.ensure_ccw(np.stack([0.05 * np.cos(np.linspace(0, 6.2, 60)),
                                                   0.05 * np.sin(np.linspace(0, 6.2, 60))], 1)), 0.2, rng)
    # a gable (incompatible with a cylinder) drawn with one foot 4 mm off the cylinder's rim
    g = R.gable(GenerateContext(strokes=profile("gable", rng, c=(0.054 + 0.04, 0.0), y=0.203, w=0.08),
                                appearance={}, blocks=[blk]))
    check(g)
    assert g.params["snapped_to"] == 1 and g.parent == 1
    assert g.base_y == blk.top_y


@pytest.mark.parametrize("kind", ["gable", "hip", "shed", "pyramid", "cone", "dome"])
def test_degenerate_roof_strokes_rejected(kind):
    fn = getattr(R, kind)
    flat = [np.column_stack([np.linspace(0, 0.1, 30), np.full(30, 0.2), np.zeros(30)]).astype(np.float32)]
    for strokes in ([], [np.full((20, 3), np.nan, dtype=np.float32)], [np.zeros((20, 3), dtype=np.float32)], flat):
        with pytest.raises(Rejected) as e:
            fn(GenerateContext(strokes=strokes, appearance={}))
        assert str(e.value) and "\n" not in str(e.value)


def test_roof_below_ground_rejected():
    rng = np.random.default_rng(RNG_SEED + 6)
    with pytest.raises(Rejected):
        R.gable(GenerateContext(strokes=profile("gable", rng, y=-0.05), appearance={}))


def test_roof_deterministic():
    rng = np.random.default_rng(RNG_SEED + 7)
    s = profile("hip", rng)
    a = R.hip(GenerateContext(strokes=s, appearance={}))
    b = R.hip(GenerateContext(strokes=s, appearance={}))
    assert a.mesh.vertices.tobytes() == b.mesh.vertices.tobytes()
    assert msgpack.packb(a.params) == msgpack.packb(b.params)


def test_overhang_when_profile_reaches_past_walls():
    rng = np.random.default_rng(RNG_SEED + 8)
    blk = mass("cuboid", rect(0.12, 0.08), 0.2, rng)
    g = R.hip(GenerateContext(strokes=profile("hip", rng, y=0.2, w=0.14), appearance={}, blocks=[blk]))
    check(g)
    assert g.params["fitted_to"] == 1 and g.params["overhang"] > 0.005
    assert pg.area_from_above(g.footprint) > pg.area_from_above(blk.footprint)


def test_fits_the_top_of_a_moved_tilted_mass():
    rng = np.random.default_rng(RNG_SEED + 9)
    R0 = rect(0.12, 0.08)
    n = pg.outward_normals(R0)[0]
    mid = 0.5 * (R0[0] + R0[1])
    top = synth.noisy_loop(R0, 0.2, rng, jitter=0.0008)
    down = synth.downward([mid[0], 0.2, mid[1]], 0.2, rng, tilt_out=n, tilt_deg=20, jitter=0.0008)
    g = M.cuboid(GenerateContext(strokes=[top, down], appearance={"window": "none"}))
    assert any(t != 0 for t in g.params["tilts_deg"])
    # the engine moved it by (0.3, 0.05, -0.1) and turned it by 0.5 rad about its footprint centre
    yaw, shift = 0.5, np.array([0.3, -0.1])
    piv = g.footprint.mean(0)
    c, s = np.cos(yaw), np.sin(yaw)

    def place(p):
        v = np.asarray(p) - piv
        return np.stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1]], 1) + piv + shift

    blk = BlockInfo(4, "cuboid", "mass", place(g.footprint), g.base_y + 0.05, g.top_y + 0.05, g.params)
    want = place(np.asarray(g.params["top_outline"]))
    ctr = want.mean(0)
    st = profile("gable", rng, c=(ctr[0], ctr[1]), y=blk.top_y, w=0.1, yaw=-yaw)
    r = R.gable(GenerateContext(strokes=st, appearance={}, blocks=[blk]))
    check(r)
    assert r.params["fitted_to"] == 4 and r.base_y == blk.top_y
    assert pg.iou(r.footprint, want) > 0.999
