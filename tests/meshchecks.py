"""Checks every generated mesh must pass, shared by the geometry and generator tests."""
from __future__ import annotations

import json

import msgpack
import numpy as np
import trimesh

from buildingsketch.engine.geometry import csg
from buildingsketch.engine.geometry import polygon as pg
from buildingsketch.engine.mesh import MATERIALS


def assert_valid_mesh(mesh):
    """Manifold (manifold3d and our own edge check), watertight, consistently wound outwards,
    a known material id on every face."""
    assert csg.mesh_problem(mesh) is None
    assert mesh.is_watertight()
    tm = trimesh.Trimesh(mesh.vertices.astype(np.float64), mesh.faces, process=False)
    assert tm.is_watertight and tm.is_winding_consistent and tm.volume > 0
    assert len(mesh.materials) == len(mesh.faces) and int(mesh.materials.max()) < len(MATERIALS)


def assert_valid_generated(g):
    """A generator's result: a valid mesh, plain-data params, a real footprint, top above base."""
    assert_valid_mesh(g.mesh)
    json.dumps(g.params)
    msgpack.packb(g.params)
    assert pg.area_from_above(g.footprint) > 0
    assert g.top_y > g.base_y
