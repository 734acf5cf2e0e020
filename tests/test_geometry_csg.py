"""CSG helpers, the facade split grammar, roof and stairs builders (engine/geometry)."""
from __future__ import annotations

import numpy as np
import pytest

from meshchecks import assert_valid_mesh

from buildingsketch.engine.geometry import csg, facade, fitting as ft
from buildingsketch.plugins.stairs import geometry as stairs
from buildingsketch.plugins.roofs import geometry as roofs
from buildingsketch.engine.geometry import polygon as pg
from buildingsketch.engine.mesh import MATERIALS


assert_valid = assert_valid_mesh


def counts(mesh):
    return {MATERIALS[i]: int(c) for i, c in enumerate(np.bincount(mesh.materials, minlength=len(MATERIALS))) if c}


RECT = ft.rect_from_frame((0.0, 0.0), (1.0, 0.0), 0.05, 0.035)


def style(**kw):
    return facade.Style.from_appearance(kw, 100.0)


def test_prism_materials_and_volume():
    V, F = csg.prism_between(RECT, RECT, 0.0, 0.2)
    assert csg.signed_volume(V, F) == pytest.approx(0.1 * 0.07 * 0.2)
    p = csg.Parts()
    m = p.mesh(p.add(csg.solid(V, F), "body"))
    assert_valid(m)
    assert counts(m) == {"wall": 8, "roof": 2, "ground": 2}


@pytest.mark.parametrize("window", ["rect", "arched", "ribbon", "none"])
def test_facade_windows_cut_valid(window):
    mesh, info = facade.build_mass(RECT, RECT, 0.0, 0.12, style(window=window))
    assert_valid(mesh)
    c = counts(mesh)
    assert info["floors"] == 4
    if window == "none":
        assert set(c) == {"wall", "roof", "ground"} and not info["door"]
    else:
        assert c.get("glass", 0) > 0 and c.get("frame", 0) > 0 and info["door"]
        assert info["windows"] > 0
        assert "openings_fallback" not in info


def test_curtain_wall_is_glass():
    mesh, info = facade.build_mass(RECT, RECT, 0.0, 0.12, style(wall="glass"))
    assert_valid(mesh)
    c = counts(mesh)
    assert c["glass"] > 0 and c.get("wall", 0) == 0


def test_floor_height_changes_floors():
    _, a = facade.build_mass(RECT, RECT, 0.0, 0.12, style(floor_height=3.0))
    _, b = facade.build_mass(RECT, RECT, 0.0, 0.12, style(floor_height=4.0))
    assert a["floors"] == 4 and b["floors"] == 3


def test_tilted_and_curved_masses():
    base = pg.offset_edges(RECT, [0.02, 0.0, 0.01, 0.0])
    mesh, info = facade.build_mass(RECT, base, 0.0, 0.1, style())
    assert_valid(mesh)
    assert info["windows"] > 0
    el = ft.ellipse_polygon((0.0, 0.0), 0.06, 0.04, 0.3, 48)
    mesh, info = facade.build_mass(el, el, 0.0, 0.09, style(), runs=[list(range(48))])
    assert_valid(mesh)
    assert info["windows"] > 0


def test_build_is_deterministic():
    a, _ = facade.build_mass(RECT, RECT, 0.0, 0.1, style())
    b, _ = facade.build_mass(RECT, RECT, 0.0, 0.1, style())
    assert a.vertices.tobytes() == b.vertices.tobytes()
    assert a.faces.tobytes() == b.faces.tobytes()
    assert a.materials.tobytes() == b.materials.tobytes()


def test_convex_roofs():
    fr = ft.rect_frame(RECT)
    for m in (roofs.gable(fr, 0.1, 0.03, 0.2), roofs.hip(fr, 0.1, 0.03, 0.02), roofs.pyramid(fr, 0.1, 0.03),
              roofs.shed(fr, 0.1, 0.03)):
        assert_valid(m)
        assert counts(m).get("roof", 0) > 0
        assert m.vertices[:, 1].max() == pytest.approx(0.13, abs=1e-6)
    assert counts(roofs.gable(fr, 0.1, 0.03))["wall"] == 2  # gable-end triangles
    el = ft.ellipse_polygon((0.0, 0.0), 0.05, 0.03, 0.0, 48)
    assert_valid(roofs.cone(el, 0.1, 0.05))
    assert_valid(roofs.dome(el, 0.1, 0.04))


def test_inset_roof_fallback_on_l_shape():
    L = pg.ensure_ccw(np.array([[0, 0], [0.3, 0], [0.3, 0.1], [0.1, 0.1], [0.1, 0.25], [0, 0.25]], dtype=float))
    m, info = roofs.inset_roof(L, 0.2, np.radians(35))
    assert_valid(m)
    assert info["inset"] > 0 and m.vertices[:, 1].max() > 0.2


def test_switchback_stairs():
    m, info, fp = stairs.switchback((0.0, 0.05), (1.0, 0.0), (0.0, 1.0), 0.0, 3, 0.03, lambda x: x / 100)
    assert_valid(m)
    assert info["turns"] == 3
    c = counts(m)
    assert c["stairs"] > 0 and c["frame"] > 0
    assert pg.area_from_above(pg.ensure_ccw(fp)) > 0
    assert m.vertices[:, 2].min() >= 0.05 - 1e-6  # outside the facade line z = 0.05
