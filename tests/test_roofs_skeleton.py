"""Roofs that follow a freeform outline (plugins/roofs/skeleton.py): straight-skeleton hip and
gable, shed plane, pyramid; watertight, not self-overlapping, merged by CSG; fallback, never a
crash."""
from __future__ import annotations

import numpy as np
import pytest
import shapely
import shapely.ops

from meshchecks import assert_valid_generated, assert_valid_mesh

from buildingsketch.engine.geometry import csg, synth
from buildingsketch.engine.geometry import polygon as pg
from buildingsketch.engine.mesh import MATERIAL_ID
from buildingsketch.engine.plugin_api import BlockInfo, GenerateContext
from buildingsketch.plugins.masses import generators as M
from buildingsketch.plugins.roofs import generators as R
from buildingsketch.plugins.roofs import skeleton as sk

needs_cgal = pytest.mark.skipif(not sk.available(), reason=f"compas_cgal missing: {sk.IMPORT_ERROR}")

PITCH = np.radians(30)
L_SHAPE = pg.ensure_ccw(np.array([[0, 0], [0.2, 0], [0.2, 0.08], [0.08, 0.08], [0.08, 0.18], [0, 0.18]]) - 0.09)
T_SHAPE = pg.ensure_ccw(np.array([[0, 0], [0.24, 0], [0.24, 0.08], [0.16, 0.08], [0.16, 0.2], [0.08, 0.2],
                                  [0.08, 0.08], [0, 0.08]]) - 0.1)


def plan_areas(mesh):
    """Plan-projected area of the faces looking up and of those looking down."""
    v = mesh.vertices.astype(np.float64)
    f = mesh.faces
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    return 0.5 * float(n[n[:, 1] > 0, 1].sum()), -0.5 * float(n[n[:, 1] < 0, 1].sum())


def check_roof(mesh, outline, base_y):
    """Watertight, outward, on the outline: its slopes cover its underside exactly once from
    above (a roof that folded over itself would cover some of it twice), and the underside is
    the outline (less the points on nearly straight runs that `prepare` drops)."""
    assert_valid_mesh(mesh)
    a = pg.area_from_above(outline)
    up, down = plan_areas(mesh)
    assert up == pytest.approx(down, rel=1e-5) and down == pytest.approx(a, rel=2e-3)
    assert mesh.vertices[:, 1].min() == pytest.approx(base_y, abs=1e-6)


def random_outlines(rng, count):
    """Stars (concave), wavy blobs (curved runs of many short edges) and orthogonal unions of
    boxes (L, T, U, plus: the degenerate equal-width arms of real plans)."""
    out = []
    while len(out) < count:
        k = len(out) % 3
        if k == 0:
            m = int(rng.integers(5, 65))
            a = np.sort(rng.uniform(0, 2 * np.pi, m))
            r = rng.uniform(0.4, 1.0, m)
            o = np.stack([r * np.cos(a), r * np.sin(a)], 1) * 0.1
        elif k == 1:
            m = int(rng.integers(24, 97))
            a = np.linspace(0, 2 * np.pi, m, endpoint=False)
            r = 1 + 0.3 * np.sin(int(rng.integers(2, 5)) * a + rng.uniform(0, 6)) + 0.1 * np.sin(5 * a)
            o = np.stack([r * np.cos(a) * rng.uniform(0.6, 1.4), r * np.sin(a)], 1) * 0.1
        else:
            g = None
            for _ in range(int(rng.integers(2, 5))):
                x, z = rng.integers(0, 6, 2)
                w, h = rng.integers(1, 4, 2)
                b = shapely.box(x, z, x + w, z + h)
                g = b if g is None else g.union(b)
            g = shapely.simplify(g, 1e-9)
            if g.geom_type != "Polygon" or len(g.interiors):
                continue
            o = np.asarray(g.exterior.coords)[:-1] * 0.03
        o = pg.ensure_ccw(o)
        if pg.is_simple(o):
            out.append(o)
    return out


@needs_cgal
@pytest.mark.parametrize("outline", [L_SHAPE, T_SHAPE], ids=["L", "T"])
def test_hip_follows_the_outline(outline):
    mesh, info = sk.hip(outline, 0.2, PITCH)
    check_roof(mesh, outline, 0.2)
    assert info["roof_shape"] == "straight skeleton hip"
    # every arm is 8 cm wide: its ridge stands at tan(pitch) * 4 cm, the whole roof no higher
    assert info["height"] == pytest.approx(np.tan(PITCH) * 0.04, rel=1e-4)
    assert MATERIAL_ID["wall"] not in set(np.unique(mesh.materials))


@needs_cgal
@pytest.mark.parametrize("outline,ends", [(L_SHAPE, 2), (T_SHAPE, 3)], ids=["L", "T"])
def test_gable_turns_every_ridge_end_into_a_gable_wall(outline, ends):
    mesh, info = sk.gable(outline, 0.2, PITCH, ridge_dir=(1.0, 0.0))
    check_roof(mesh, outline, 0.2)
    assert info["roof_shape"] == "straight skeleton gable (ridge ends)"
    assert len(info["gable_ends"]) == ends
    # the arm ends (8 cm edges, at the tips of the arms) are vertical wall triangles as high as the ridge
    n = len(outline)
    for e in info["gable_ends"]:
        assert np.linalg.norm(outline[(e + 1) % n] - outline[e]) == pytest.approx(0.08, abs=1e-9)
    v = mesh.vertices.astype(np.float64)
    f = mesh.faces
    nrm = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    walls = mesh.materials == MATERIAL_ID["wall"]
    assert walls.any() and (np.abs(nrm[walls, 1]) < 1e-6 * np.linalg.norm(nrm[walls], axis=1)).all()
    wall_area = 0.5 * float(np.linalg.norm(nrm[walls], axis=1).sum())
    assert wall_area == pytest.approx(ends * 0.5 * 0.08 * np.tan(PITCH) * 0.04, rel=1e-3)
    assert info["height"] == pytest.approx(np.tan(PITCH) * 0.04, rel=1e-4)


@needs_cgal
def test_gable_over_a_square_takes_its_ends_from_the_stroke():
    """A square's hip roof has no ridge: the gable ends are the edges facing along the ridge
    the Λ stroke implies (perpendicular to its plane)."""
    sq = pg.ensure_ccw(np.array([[0, 0], [0.1, 0], [0.1, 0.1], [0, 0.1]]))
    mesh, info = sk.gable(sq, 0.0, PITCH, ridge_dir=(0.0, 1.0))
    check_roof(mesh, sq, 0.0)
    assert "ends of the ridge axis" in info["roof_shape"]
    walls = [np.asarray(w) for w in info["gable_walls"]]
    assert len(walls) == 2 and all(abs(w[0, 1] - w[1, 1]) < 1e-12 for w in walls)  # the z = const edges
    # a round outline has no straight end: it keeps its hips
    t = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    disc = pg.ensure_ccw(np.stack([0.1 * np.cos(t), 0.06 * np.sin(t)], 1))
    mesh, info = sk.gable(disc, 0.0, PITCH, ridge_dir=(1.0, 0.0))
    check_roof(mesh, disc, 0.0)
    assert info["gable_ends"] == [] and "hip" in info["roof_shape"]


@needs_cgal
def test_many_random_outlines_give_watertight_single_cover_roofs():
    rng = np.random.default_rng(5)
    for o in random_outlines(rng, 45):
        pitch = np.radians(rng.uniform(15, 60))
        poly = shapely.Polygon(o)
        inradius = poly.exterior.distance(shapely.ops.polylabel(poly, tolerance=1e-7))
        mesh, info = sk.hip(o, 0.1, pitch)
        check_roof(mesh, o, 0.1)
        # the wavefront at time t stays at least t from the outline: no higher than the inradius
        assert 0 < info["height"] <= np.tan(pitch) * inradius * (1 + 1e-4)
        mesh, info = sk.gable(o, 0.1, pitch, ridge_dir=(1.0, 0.0))
        check_roof(mesh, o, 0.1)
        assert 0 < info["height"] <= np.tan(pitch) * float(np.ptp(o, axis=0).max())


def test_shed_and_pyramid_follow_the_outline():
    mesh, info = sk.shed(L_SHAPE, 0.2, np.radians(20), (1.0, 0.0))
    assert_valid_mesh(mesh)
    check_roof_top = mesh.vertices[:, 1].max() - 0.2
    assert check_roof_top == pytest.approx(info["height"], rel=1e-5)
    assert info["height"] == pytest.approx(info["eave_wall"] + np.tan(np.radians(20)) * 0.2, rel=1e-5)
    up, down = plan_areas(mesh)
    assert up == pytest.approx(pg.area_from_above(L_SHAPE), rel=1e-4)
    # the plane rises along +x: the highest point lies on the +x end
    top = mesh.vertices[np.argmax(mesh.vertices[:, 1])]
    assert top[0] == pytest.approx(0.11, abs=1e-6)
    hexa = pg.ensure_ccw(np.array([[0.1, 0], [0.05, 0.087], [-0.05, 0.087], [-0.1, 0], [-0.05, -0.087], [0.05, -0.087]]))
    mesh, info = sk.pyramid(hexa, 0.1, PITCH)
    assert_valid_mesh(mesh)
    assert info["roof_shape"] == "pyramid to the pole" and len(mesh.faces) == 6 + 4
    assert info["height"] == pytest.approx(np.tan(PITCH) * 0.087, rel=1e-2)


@needs_cgal
def test_pyramid_over_an_outline_not_star_shaped_is_a_hip():
    u = pg.ensure_ccw(np.array([[0, 0], [0.3, 0], [0.3, 0.2], [0.22, 0.2], [0.22, 0.06], [0.08, 0.06],
                                [0.08, 0.2], [0, 0.2]]))
    mesh, info = sk.pyramid(u, 0.0, PITCH)
    check_roof(mesh, u, 0.0)
    assert info["roof_shape"].startswith("straight skeleton hip")


@needs_cgal
def test_crossing_skeleton_roofs_merge_by_union():
    """An L's gable and a hip over an outline crossing it: one watertight union, slopes stay roof
    and gable walls stay wall."""
    g, _ = sk.gable(L_SHAPE, 0.2, PITCH)
    bar = pg.ensure_ccw(np.array([[-0.05, -0.12], [0.03, -0.12], [0.03, 0.12], [-0.05, 0.12]]))
    h, _ = sk.hip(bar, 0.2, np.radians(40))
    u = csg.union_keeping_materials([g, h])
    assert_valid_mesh(u)
    assert u.triangle_count != g.triangle_count + h.triangle_count
    assert {MATERIAL_ID["roof"], MATERIAL_ID["wall"]} <= set(np.unique(u.materials))


@needs_cgal
def test_skeleton_roof_is_deterministic_and_copes_with_regular_curves():
    t = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    circle = pg.ensure_ccw(np.stack([0.1 * np.cos(t), 0.1 * np.sin(t)], 1))  # co-circular: all events at once
    a, _ = sk.hip(circle, 0.0, PITCH)
    b, _ = sk.hip(circle, 0.0, PITCH)
    check_roof(a, circle, 0.0)
    assert a.vertices.tobytes() == b.vertices.tobytes() and a.faces.tobytes() == b.faces.tobytes()


def test_prepare_drops_repeats_and_straight_points_and_refuses_crossings():
    sq = [[0, 0], [0.05, 0], [0.1, 0], [0.1, 0], [0.1, 0.1], [0, 0.1]]
    o = sk.prepare(sq)
    assert len(o) == 4
    with pytest.raises(sk.SkeletonError):
        sk.prepare([[0, 0], [0.1, 0.1], [0.1, 0], [0, 0.1]])  # a bow tie
    with pytest.raises(sk.SkeletonError):
        sk.prepare([[0, 0], [np.nan, 0], [0.1, 0.1]])


def freeform_mass(outline, top_y=0.2, seed=3, bid=1):
    rng = np.random.default_rng(seed)
    g = M.freeform(GenerateContext(strokes=[synth.noisy_loop(outline, top_y, rng)], appearance={"window": "none"}))
    return BlockInfo(bid, "freeform", "mass", g.footprint, g.base_y, g.top_y, g.params)


def lam(c, y, w, h, yaw=0.0, seed=4):
    rng = np.random.default_rng(seed)
    d = np.array([np.cos(yaw), 0.0, np.sin(yaw)])
    o = np.array([c[0], y, c[1]])
    return [synth.noisy_polyline([o - w / 2 * d, o + np.array([0, h, 0]), o + w / 2 * d], rng)]


@needs_cgal
def test_gable_generator_over_a_drawn_l_shaped_mass():
    """Through the generator, from noisy strokes: the gable fits the freeform mass's top, has a
    gable wall at each arm end and no fallback."""
    blk = freeform_mass(L_SHAPE)
    c = pg.pole(pg.ensure_ccw(np.asarray(blk.params["top_outline"])))
    g = R.gable(GenerateContext(strokes=lam(c, 0.204, 0.16, 0.05), appearance={}, blocks=[blk]))
    assert_valid_generated(g)
    assert g.params["fitted_to"] == 1 and "fallback" not in g.params
    assert g.params["roof_shape"] == "straight skeleton gable (ridge ends)" and len(g.params["gable_walls"]) == 2
    assert pg.iou(g.footprint, np.asarray(blk.params["top_outline"])) > 0.999
    check_roof(g.mesh, pg.ensure_ccw(np.asarray(blk.params["top_outline"])), blk.top_y)


def test_generator_falls_back_to_the_inset_roof_with_a_reason(monkeypatch):
    blk = freeform_mass(L_SHAPE)
    c = pg.pole(pg.ensure_ccw(np.asarray(blk.params["top_outline"])))
    monkeypatch.setattr(sk, "_ss", None)  # as without the library
    monkeypatch.setattr(sk, "IMPORT_ERROR", "ModuleNotFoundError: No module named 'compas_cgal'")
    for kind in ("hip", "gable"):
        g = getattr(R, kind)(GenerateContext(strokes=lam(c, 0.204, 0.16, 0.05), appearance={}, blocks=[blk]))
        assert_valid_generated(g)
        assert g.params["roof_shape"] == "inset" and "library unavailable" in g.params["fallback"]

    def broken(*a, **k):
        raise sk.SkeletonError("straight skeleton failed (RuntimeError: boom)")

    monkeypatch.setattr(sk, "skeleton", broken)
    g = R.hip(GenerateContext(strokes=lam(c, 0.204, 0.16, 0.05), appearance={}, blocks=[blk]))
    assert_valid_generated(g)
    assert "boom" in g.params["fallback"]


def test_an_unexpected_error_in_the_outline_roof_falls_back_too(monkeypatch):
    blk = freeform_mass(L_SHAPE)
    c = pg.pole(pg.ensure_ccw(np.asarray(blk.params["top_outline"])))

    def bug(*a, **k):
        raise ValueError("operands could not be broadcast")

    monkeypatch.setattr(sk, "gable", bug)
    g = R.gable(GenerateContext(strokes=lam(c, 0.204, 0.16, 0.05), appearance={}, blocks=[blk]))
    assert_valid_generated(g)
    assert g.params["roof_shape"] == "inset" and "ValueError: operands" in g.params["fallback"]
