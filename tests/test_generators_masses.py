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


def _crenellated(teeth, r_out, r_in):
    pts = []
    for i in range(teeth):
        r = r_out if i % 2 == 0 else r_in
        for a in (2 * np.pi * i / teeth, 2 * np.pi * (i + 0.5) / teeth):
            pts.append((r * np.cos(a), r * np.sin(a)))
    return np.array(pts)[::-1]


def test_a_crenellated_outline_keeps_the_window_budget():
    """128 short facades each wanted a window per floor (959 windows, 250 ms): the budget is
    the block's, so the widest facades keep theirs and the mesh stays valid."""
    from buildingsketch.engine.geometry import facade
    from meshchecks import assert_valid_mesh

    top = _crenellated(64, 0.2, 0.18)  # 2 m deep teeth: every radial facade holds a window
    st = facade.Style.from_appearance({"floor_height": 3.0, "window": "rect", "wall": "brick"}, 100.0)
    mesh, info = facade.build_mass(top, top, 0.0, 0.3, st)
    assert 0 < info["windows"] <= facade.MAX_OPENINGS
    assert info["windowless_facades"] > 0
    assert sum(o["count"] for o in info["grammar_openings"] if o["kind"] == "window") == info["windows"]
    assert_valid_mesh(mesh)
    # 1 m teeth beside 90-degree corners leave no room for a framed window: none, still valid
    mesh, info = facade.build_mass(_crenellated(64, 0.1, 0.09), _crenellated(64, 0.1, 0.09), 0.0, 0.3, st)
    assert info["windows"] == 0 and info["door"] is False
    assert_valid_mesh(mesh)


# ---- facade details, openings list, construction (engine/geometry/facade.py) -------------

def _axis_rect(L=0.1, W=0.07):
    """An axis-aligned rectangle: its +z facade is the plane z = W / 2."""
    return pg.ensure_ccw(np.array([[-L / 2, -W / 2], [L / 2, -W / 2], [L / 2, W / 2], [-L / 2, W / 2]]))


def _tri_geom(mesh):
    v = mesh.vertices.astype(np.float64)
    t = v[mesh.faces]
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return t.mean(axis=1), n


def test_facade_details_frames_sills_cornices_plinth():
    """What a user sees on a default brick block: a raised frame and a sill per window, a
    cornice at every floor line and at the roof line, a plinth at the ground."""
    from buildingsketch.engine.geometry import facade
    from buildingsketch.engine.mesh import MATERIAL_ID

    R = _axis_rect()
    st = facade.Style.from_appearance({"floor_height": 3.0}, 100.0)
    mesh, info = facade.build_mass(R, R, 0.0, 0.12, st)
    det = facade.Details.of(st, info["floor_height"])
    frame = mesh.materials == MATERIAL_ID["frame"]
    cen, n = _tri_geom(mesh)
    zw = 0.035
    # per window on the +z facade: one frame front (z = wall + fp) and one sill front (+ sill_p)
    front = frame & (n[:, 2] > 0.999)
    on_face = [o["count"] for o in info["grammar_openings"] if o["face"] == 2 and o["kind"] == "window"]
    assert on_face and on_face[0] > 0
    zs = np.round(cen[front, 2] - zw, 7)
    frame_fronts = np.isclose(zs, det.fp, atol=1e-7)
    sill_fronts = np.isclose(zs, det.sill_p, atol=1e-7)
    assert frame_fronts.any() and sill_fronts.any()
    # count the sills by their distinct centres along x and y
    sills = {(round(float(x), 5), round(float(y), 3)) for x, y in zip(cen[front][sill_fronts, 0], cen[front][sill_fronts, 1])}
    assert len({round(float(y), 3) for _, y in sills}) == info["floors"]
    # glass sits back from the wall by the recess depth
    glass = mesh.materials == MATERIAL_ID["glass"]
    assert (cen[glass & (n[:, 2] > 0.999), 2] < zw - 1e-4).all()
    # cornices: frame bands standing out of the wall around every floor line
    out_z = frame & (np.abs(cen[:, 2] - (zw + det.cornice_o)) < 1e-7) & (n[:, 2] > 0.999)
    for f in range(1, info["floors"]):
        y = f * info["floor_height"]
        assert (np.abs(cen[out_z, 1] - y) < det.cornice_h).any(), f
    # the crowning cornice and the plinth reach past the footprint
    bb = mesh.bbox()
    assert bb[1, 2] == pytest.approx(zw + det.top_o, abs=1e-6)
    ground = mesh.materials == MATERIAL_ID["ground"]
    gz = mesh.vertices[mesh.faces[ground]].reshape(-1, 3)[:, 2]
    assert gz.max() == pytest.approx(zw + det.plinth_o, abs=1e-6)
    assert info["door"]


def test_curtain_wall_mullions():
    """A glass curtain wall: frame-coloured mullions stand proud on every floor, the facade is
    glass and frame only, and the mullions are not openings."""
    from buildingsketch.engine.geometry import facade
    from buildingsketch.engine.mesh import MATERIAL_ID

    R = _axis_rect()
    st = facade.Style.from_appearance({"wall": "glass", "floor_height": 3.0}, 100.0)
    mesh, info = facade.build_mass(R, R, 0.0, 0.12, st)
    det = facade.Details.of(st, info["floor_height"])
    cen, n = _tri_geom(mesh)
    bars = (mesh.materials == MATERIAL_ID["frame"]) & (n[:, 2] > 0.999) & np.isclose(cen[:, 2], 0.035 + det.fp, atol=1e-7)
    floors_with_bars = {int(y // info["floor_height"]) for y in cen[bars, 1]}
    assert floors_with_bars == set(range(info["floors"]))
    assert (mesh.materials == MATERIAL_ID["wall"]).sum() == 0
    assert info["windows"] == 0 and [o["kind"] for o in info["grammar_openings"]] == ["door"]


def test_grammar_openings_params():
    """params['grammar_openings']: counts per footprint edge, kind and interface shape name."""
    rng = np.random.default_rng(40)
    s = synth.noisy_loop(rect(0, 0, 0.12, 0.08), 0.15, rng)
    for app, shape in (({"window": "rect"}, "rect"), ({"window": "arched"}, "custom"), ({"window": "ribbon"}, "rect")):
        g = G.cuboid(ctx([s], appearance=app))
        check(g)
        ops = g.params["grammar_openings"]
        assert ops == sorted(ops, key=lambda o: (o["face"], o["kind"]))
        assert {o["kind"] for o in ops} == {"window", "door"}
        for o in ops:
            assert set(o) == {"face", "kind", "shape", "count"} and 0 <= o["face"] < len(g.footprint)
            assert o["shape"] == (shape if o["kind"] == "window" else "rect") and o["count"] > 0
        doors = [o for o in ops if o["kind"] == "door"]
        assert len(doors) == 1 and doors[0]["count"] == 1
        # the door is on the facade facing +z the most
        fp = np.asarray(g.footprint)
        assert doors[0]["face"] == int(np.argmax(pg.outward_normals(fp)[:, 1]))
        if app["window"] != "ribbon":
            assert sum(o["count"] for o in ops if o["kind"] == "window") == g.params["windows"]
            assert len(ops) <= 2 * len(fp)
        else:  # one strip per floor on every facade, the ground floor has windows and the door
            assert all(o["count"] >= g.params["floors"] - 1 for o in ops if o["kind"] == "window")
    for app in ({"window": "none"}, {"wall": "glass"}):
        g = G.cuboid(ctx([s], appearance=app))
        assert [o["kind"] for o in g.params["grammar_openings"]] in ([], ["door"])


def test_build_mass_does_not_validate_its_own_mesh(monkeypatch):
    """The engine checks every generator's mesh once (engine/validity.py); the facade builds
    it closed by construction and runs no check of its own."""
    from buildingsketch.engine.geometry import csg, facade

    def boom(*a, **k):
        raise AssertionError("mesh_problem called inside build_mass")

    monkeypatch.setattr(csg, "mesh_problem", boom)
    R = _axis_rect()
    mesh, info = facade.build_mass(R, R, 0.0, 0.12, facade.Style.from_appearance({}, 100.0))
    assert info["windows"] > 0 and mesh.is_watertight()


def _fuzz_outline(rng, kind):
    from buildingsketch.engine.geometry import fitting as ft

    if kind == "star":
        n = int(rng.integers(5, 11))
        ang = np.sort(rng.uniform(0, 2 * np.pi, n))
        P = pg.ensure_ccw(np.column_stack([np.cos(ang), np.sin(ang)]) * rng.uniform(0.03, 0.09, n)[:, None])
        return (P, None) if pg.is_simple(P) else (None, None)
    if kind == "L":
        return pg.ensure_ccw(synth.l_shape(rng)), None
    if kind == "ellipse":
        return ft.ellipse_polygon((0.0, 0.0), rng.uniform(0.02, 0.08), rng.uniform(0.015, 0.05), rng.uniform(0, 3), 48), [list(range(48))]
    t = int(rng.integers(8, 24))
    R = rng.uniform(0.06, 0.15)
    return pg.ensure_ccw(_crenellated(t, R, R - rng.uniform(0.006, 0.025))), None


@pytest.mark.parametrize("seed", range(4))
def test_facade_meshes_are_closed_and_never_cross_themselves(seed):
    """Random outlines (stars, L-shapes, ellipses, crenellations), tilted facades, every
    window and wall kind, odd floor heights and model scales: every mesh is a closed,
    outward 2-manifold (manifold3d accepts it; no degenerate triangle) whose surface never
    passes through itself."""
    from meshchecks import assert_valid_mesh
    from meshintersect import crossing_pairs

    from buildingsketch.engine import validity
    from buildingsketch.engine.geometry import facade

    rng = np.random.default_rng(900 + seed)
    done = 0
    while done < 6:
        top, runs = _fuzz_outline(rng, ("star", "L", "ellipse", "cren")[done % 4])
        if top is None:
            continue
        base = top
        if rng.random() < 0.5:
            offs = np.zeros(len(top))
            for ed in runs if runs is not None else facade.facade_runs(top):
                if rng.random() < 0.5:
                    offs[ed] = rng.uniform(-0.015, 0.02)
            b = pg.offset_edges(top, offs)
            base = top if b is None else b
        app = {"window": str(rng.choice(["rect", "arched", "ribbon"])),
               "wall": str(rng.choice(["brick", "concrete", "stucco", "wood", "glass"])),
               "floor_height": float(rng.choice([3.0, 2.6, 4.0, 1.2, 6.0]))}
        st = facade.Style.from_appearance(app, float(rng.choice([100.0, 50.0, 200.0])))
        H = float(rng.uniform(0.02, 0.08))
        mesh, info = facade.build_mass(top, base, 0.0, H, st, door=bool(rng.random() < 0.7), runs=runs)
        assert_valid_mesh(mesh)
        assert validity.mesh_problem(mesh) is None
        assert crossing_pairs(mesh, limit=1) == [], (app, info)
        done += 1
