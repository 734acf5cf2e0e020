"""Exporters on small scenes: model.glb parses back (pygltflib, trimesh) with one node per block
at its pivot, the hierarchy as node children, shared vertices with smooth/flat normals and box
UVs, metadata once in metres; model.obj/.mtl has `o`/`g`/`v`/`vt`/`vn`/`f v/vt/vn` and PBR values.
The real generators' geometry (domes, cylinders, roofs) is in test_export_roundtrip.py."""
from __future__ import annotations

import io
import json
import os
import shutil
import struct
import subprocess

import numpy as np
import pygltflib
import pytest
import trimesh

from buildingsketch.components import Hierarchy, Transform
from buildingsketch.engine.io import export
from buildingsketch.engine.mesh import MATERIALS, Mesh
from buildingsketch.engine.placement import pivot, placed_mesh
from buildingsketch.engine.io.sketch import run_entries

from conftest import box_mesh, square

_NP = {5126: np.float32, 5125: np.uint32, 5123: np.uint16}
_N = {"SCALAR": 1, "VEC2": 2, "VEC3": 3}


def _scene(make_engine, **cfg):
    """Two boxes side by side and a third stacked on the first (a child of it)."""
    eng = make_engine(generation_worker=False, **cfg)
    run_entries(eng, [
        {"strokes": [square(0.0, 0.0, 0.3, 0.05)], "appearance": {"wall": "concrete"}},
        {"strokes": [square(0.2, 0.1, 0.2, 0.04)], "appearance": {"wall": "glass"}},
        {"strokes": [square(0.01, 0.0, 0.4, 0.02)], "appearance": {"wall": "wood"}},
    ])
    assert len(eng.blocks()) == 3
    return eng


def _read(g: pygltflib.GLTF2, index: int) -> np.ndarray:
    acc = g.accessors[index]
    bv = g.bufferViews[acc.bufferView]
    start = (bv.byteOffset or 0) + (acc.byteOffset or 0)
    n = _N[acc.type]
    a = np.frombuffer(g.binary_blob(), dtype=_NP[acc.componentType], count=acc.count * n, offset=start)
    return a.reshape(-1, n) if n > 1 else a


def _world_translation(g: pygltflib.GLTF2, i: int) -> np.ndarray:
    parent = {c: p for p, n in enumerate(g.nodes) for c in (n.children or [])}
    t = np.zeros(3)
    while i is not None:
        t += np.asarray(g.nodes[i].translation or (0, 0, 0), dtype=np.float64)
        i = parent.get(i)
    return t


def test_glb_nodes_pivots_hierarchy_and_geometry(make_engine, tmp_path):
    eng = _scene(make_engine)
    (e1, p1), (e2, p2), (e3, p3) = eng.blocks()
    assert eng.component(e3, Hierarchy).parent == e1
    # move and turn the second block: export must follow its Transform
    eng.component(e2, Transform).translation = (0.05, 0.01, -0.02)
    eng.component(e2, Transform).yaw = 0.3
    out = tmp_path / "model.glb"
    export.write_glb(eng, out)
    scale = eng.config.model_scale
    g = pygltflib.GLTF2.load(str(out))
    assert g.asset.version == "2.0"
    assert [n.name for n in g.nodes] == [f"block_{e}_toybox" for e in (e1, e2, e3)]
    assert g.scenes[g.scene].nodes == [0, 1] and g.nodes[0].children == [2] and not g.nodes[1].children
    assert g.scenes[0].extras == {"model_scale": scale, "units": "m"}
    names = {m.name for m in g.materials}
    assert {"wall_concrete", "wall_glass", "wall_wood"} <= names
    glass = next(m for m in g.materials if m.name == "wall_glass")
    assert glass.alphaMode == pygltflib.BLEND and glass.pbrMetallicRoughness.baseColorFactor[3] < 1
    for i, (e, p) in enumerate(eng.blocks()):
        tr = eng.component(e, Transform)
        node = g.nodes[i]
        # the node's origin is the placed footprint centroid on the block's base, in metres
        want_origin = (pivot(p) + np.asarray(tr.translation)) * scale
        want_origin[1] = (p.base_y + tr.translation[1]) * scale
        world = _world_translation(g, i)
        assert np.allclose(world, want_origin, atol=1e-4)
        # metadata once: on the node, none on the mesh
        mesh = g.meshes[node.mesh]
        assert mesh.extras in (None, {}) and node.extras["block_id"] == e
        want = placed_mesh(p, tr)
        assert sum(g.accessors[pr.indices].count // 3 for pr in mesh.primitives) == want.triangle_count
        pos = np.concatenate([_read(g, pr.attributes.POSITION) for pr in mesh.primitives]) + world
        # every exported vertex is a vertex of the placed block; together they span its box
        placed = want.vertices.astype(np.float64) * scale
        d = np.linalg.norm(pos[:, None, :] - placed[None, :, :], axis=2).min(axis=1)
        assert d.max() < 1e-4 * scale
        assert np.allclose(pos.min(axis=0), placed.min(axis=0), atol=1e-4) and np.allclose(pos.max(axis=0), placed.max(axis=0), atol=1e-4)
        for pr in mesh.primitives:
            acc = g.accessors[pr.attributes.POSITION]
            local = _read(g, pr.attributes.POSITION)
            assert np.allclose(acc.min, local.min(axis=0)) and np.allclose(acc.max, local.max(axis=0))
            nrm = _read(g, pr.attributes.NORMAL)
            assert len(nrm) == len(local) == len(_read(g, pr.attributes.TEXCOORD_0))
            assert np.allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-6)
            # a box: 4 shared vertices per side (6 sides), not 3 per triangle
            assert len(local) == 24 and g.accessors[pr.indices].count == 36
        ex = node.extras
        assert ex["base_y"] == pytest.approx((p.base_y + tr.translation[1]) * scale, abs=1e-5)
        assert ex["height"] == pytest.approx((p.top_y - p.base_y) * scale, abs=1e-5)
        # params in metres ("size" is a length); the footprint is node-local
        assert ex["params"]["size"] == pytest.approx([x * scale for x in p.params["size"]], abs=1e-5)
        assert np.allclose(np.mean(ex["footprint"], axis=0), 0.0, atol=1e-6)
        assert ex["parent"] == eng.component(e, Hierarchy).parent
        assert ex["transform"]["yaw_deg"] == pytest.approx(np.degrees(tr.yaw))
    # the child's translation is relative to its parent's: the stacked box sits on the first
    assert g.nodes[2].translation[1] == pytest.approx((p3.base_y - p1.base_y) * scale, abs=1e-4)
    # real metres: the first block is 10 cm wide in the workspace -> 10 m at 1:100
    b = g.accessors[g.meshes[0].primitives[0].attributes.POSITION]
    assert (np.array(b.max) - np.array(b.min))[0] == pytest.approx(0.1 * scale, rel=1e-3)

    sc = trimesh.load(io.BytesIO(out.read_bytes()), file_type="glb", process=False)
    assert sum(len(x.faces) for x in sc.geometry.values()) == sum(p.mesh.triangle_count for _, p in eng.blocks())


def test_glb_scale_is_configurable(make_engine, tmp_path):
    eng = _scene(make_engine, model_scale=50.0)
    export.write_glb(eng, tmp_path / "m.glb")
    g = pygltflib.GLTF2.load(str(tmp_path / "m.glb"))
    acc = g.accessors[g.meshes[0].primitives[0].attributes.POSITION]
    assert acc.max[1] + g.nodes[0].translation[1] == pytest.approx(0.3 * 50.0, rel=1e-4)
    assert g.scenes[0].extras["model_scale"] == 50.0
    assert g.nodes[0].extras["top_y"] == pytest.approx(0.3 * 50.0, rel=1e-4)


def test_flat_normals_point_outward():
    """flat_split is the renderer's vertex buffer: one face normal per corner."""
    m = box_mesh(0, 1, 0, 1, 0, 1)
    pos, nrm = export.flat_split(m)
    centre = pos.reshape(-1, 3, 3).mean(axis=1)
    assert (np.einsum("ij,ij->i", centre - 0.5, nrm[::3]) > 0).all()
    assert np.allclose(np.linalg.norm(nrm, axis=1), 1.0)


def test_box_parts_share_vertices_flat_normals_and_metre_uvs():
    m = box_mesh(0, 1, 0, 2, 0, 3)
    (part,) = export.prepare_parts(m, origin=(0.5, 0.0, 1.5), scale=2.0)
    assert len(part.positions) == 24 and part.indices.shape == (12, 3)
    tri = part.positions[part.indices].astype(np.float64)
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    # flat: every corner's normal is its face's normal, pointing out of the box centre
    assert np.allclose(part.normals[part.indices], fn[:, None, :], atol=1e-6)
    assert (np.einsum("ij,ij->i", tri.mean(axis=1) - [0, 2, 0], fn) > 0).all()
    # positions relative to the origin, in metres
    assert np.allclose(part.positions.min(axis=0), [-1, 0, -3]) and np.allclose(part.positions.max(axis=0), [1, 4, 3])
    # box UVs in metres: each side's UV extent is its size (x 2 m, y 4 m, z 6 m)
    ext = {}
    for f, n in zip(part.indices, fn):
        a = int(np.abs(n).argmax())
        ext.setdefault(a, []).append(part.uvs[f])
    for a, uv in ext.items():
        span = np.ptp(np.concatenate(uv), axis=0)
        other = sorted({0: [6.0, 4.0], 1: [2.0, 6.0], 2: [2.0, 4.0]}[a])
        assert sorted(span.tolist()) == pytest.approx(other)
    # walls: v runs down the wall (glTF image space), u to the right seen from outside
    side = [i for i, n in enumerate(fn) if n[2] > 0.9]
    uv = part.uvs[part.indices[side]].reshape(-1, 2)
    p = part.positions[part.indices[side]].reshape(-1, 3)
    assert np.allclose(uv[:, 0], p[:, 0]) and np.allclose(uv[:, 1], -p[:, 1])


def _cylinder(sections=48) -> Mesh:
    c = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=sections)
    return Mesh(c.vertices[:, [0, 2, 1]], c.faces[:, ::-1], np.zeros(len(c.faces)))  # Y up, outward CCW


def test_curved_surfaces_get_smooth_normals_planes_flat():
    m = _cylinder()
    assert m.is_watertight()
    (part,) = export.prepare_parts(m)
    tri = part.positions[part.indices].astype(np.float64)
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    side = np.abs(fn[:, 1]) < 0.5
    # on the curved side each vertex normal is radial (not its face's normal)
    p = part.positions[part.indices[side]].reshape(-1, 3).astype(np.float64)
    radial = p * [1, 0, 1]
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    n = part.normals[part.indices[side]].reshape(-1, 3)
    assert np.einsum("ij,ij->i", n, radial).min() > 0.9999
    assert np.abs(n - np.repeat(fn[side], 3, axis=0)).max() > 0.05
    # caps are flat
    caps = part.normals[part.indices[~side]].reshape(-1, 3)
    assert np.allclose(np.abs(caps[:, 1]), 1.0)
    # shared within smooth groups: far fewer than 3 per triangle; merged back it is closed
    assert len(part.positions) < 1.5 * len(part.indices)
    tm = trimesh.Trimesh(part.positions, part.indices, process=False)
    tm.merge_vertices()
    assert tm.is_watertight and len(tm.faces) == m.triangle_count
    # a crease angle below the facet angle (7.5 degrees) keeps every face flat
    (flat,) = export.prepare_parts(m, crease_deg=5.0)
    assert np.allclose(flat.normals[flat.indices[side]], fn[side][:, None, :], atol=1e-6)


def test_material_seams_split_parts():
    m = box_mesh(0, 1, 0, 2, 0, 1)
    m.materials[:4] = MATERIALS.index("roof")
    parts = export.prepare_parts(m)
    assert [p.material for p in parts] == [0, MATERIALS.index("roof")]
    assert [len(p.indices) for p in parts] == [8, 4]
    for p in parts:
        assert set(p.source.tolist()) == set(m.faces[m.materials == p.material].ravel().tolist())


def test_prepare_many_is_prepare_parts_of_each():
    """Blocks prepared together in one batch get the arrays each gets alone (and from the memo)."""
    rng = np.random.default_rng(5)
    meshes = []
    for k in range(6):
        c = trimesh.creation.cylinder(radius=1.0, height=2.0, sections=int(rng.integers(5, 40)))
        meshes.append((Mesh(c.vertices + rng.normal(size=3), c.faces, rng.integers(0, 3, len(c.faces))),
                       tuple(rng.normal(size=3))))
    meshes.insert(2, (Mesh.empty(), (0.0, 0.0, 0.0)))
    meshes.append((box_mesh(0, 1, 0, 2, 0, 1), (0.5, 0.0, 0.5)))
    export.clear_cache()
    together = export.prepare_many(meshes, 3.0)
    for (m, origin), parts in zip(meshes, together):
        export.clear_cache()
        alone = export.prepare_parts(m, origin, 3.0)
        assert [p.material for p in parts] == [p.material for p in alone]
        for a, b in zip(parts, alone):
            for k in ("positions", "normals", "uvs", "indices", "source"):
                assert np.array_equal(getattr(a, k), getattr(b, k)) and getattr(a, k).dtype == getattr(b, k).dtype, k


def test_obj_numbers_print_as_printf():
    """OBJ numbers are formatted with numpy: the same text as '%.6f' / '%d' (negative zero,
    tiny negatives, values needing no leading digits and many)."""
    xs = [0.0, -0.0, -1e-9, 1e-9, 0.25, -0.25, 1.5, -12.000001, 999.999999, 1000.0, 123456.789012, -98765.4321]
    v = np.array([[xs[i % len(xs)], xs[(i + 5) % len(xs)], xs[(i + 7) % len(xs)]] for i in range(1200)])
    f = np.arange(1200).reshape(-1, 3)
    obj, _ = export.meshes_to_obj_text([("a", Mesh(v, f, np.zeros(len(f))), {})])
    lines = obj.splitlines()
    want = ["v %.6f %.6f %.6f" % tuple(r) for r in v.astype(np.float32).astype(np.float64)]
    assert [ln for ln in lines if ln.startswith("v ")] == want
    faces = [ln for ln in lines if ln.startswith("f ")]
    assert len(faces) == 400 and all(len(c.split("/")) == 3 for ln in faces for c in ln.split()[1:])
    assert {int(c.split("/")[0]) for ln in faces for c in ln.split()[1:]} == set(range(1, 1201))
    assert faces[-1].split()[3].split("/")[0] == "1200"


def test_export_is_deterministic(make_engine):
    eng = _scene(make_engine)
    a = export.meshes_to_glb_bytes(export.block_items(eng), 100.0)
    export.clear_cache()
    b = export.meshes_to_glb_bytes(export.block_items(eng), 100.0)
    assert a == b
    assert export.meshes_to_obj_text(export.block_items(eng), 100.0) == export.meshes_to_obj_text(export.block_items(eng), 100.0)


def test_empty_scene_is_valid(make_engine, tmp_path):
    eng = make_engine()
    export.write_glb(eng, tmp_path / "model.glb")
    export.write_obj(eng, tmp_path / "model.obj")
    g = pygltflib.GLTF2.load(str(tmp_path / "model.glb"))
    assert g.asset.version == "2.0" and not g.meshes and len(g.scenes) == 1
    assert g.scenes[0].extras == {"model_scale": eng.config.model_scale, "units": "m"}
    assert (tmp_path / "model.mtl").exists()
    assert "f " not in (tmp_path / "model.obj").read_text()
    data = (tmp_path / "model.glb").read_bytes()
    magic, version, length = struct.unpack("<4sII", data[:12])
    assert magic == b"glTF" and version == 2 and length == len(data)


def test_pure_bytes_function_multi_material():
    m = box_mesh(0, 1, 0, 2, 0, 1)
    m.materials[:4] = MATERIALS.index("roof")
    m.materials[4:6] = MATERIALS.index("glass")
    data = export.meshes_to_glb_bytes([("a", m, {"block_type": "x", "params": {"v": np.float64(2.0)}}),
                                       ("empty", Mesh.empty(), {})], scale=2.0)
    g = pygltflib.GLTF2.load_from_bytes(data)
    assert [n.name for n in g.nodes] == ["a"]
    assert len(g.meshes[0].primitives) == 3
    assert {x.name for x in g.materials} == {"wall_brick", "roof", "glass"}
    assert g.nodes[0].extras["params"] == {"v": 2.0}
    # a tuple item's origin is its base centre
    assert g.nodes[0].translation == pytest.approx([1.0, 0.0, 1.0])
    # extras survive verbatim (None / empty values too)
    g2 = pygltflib.GLTF2.load_from_bytes(export.meshes_to_glb_bytes(
        [("a", m, {"params": {"none": None, "empty": [], "nan": float("nan"), "t": (1, 2)}})]))
    assert g2.nodes[0].extras["params"] == {"none": None, "empty": [], "nan": None, "t": [1, 2]}
    assert len(data) % 4 == 0


def test_params_in_metres():
    p = {"base_outline": [[0.1, 0.2]], "height": 0.3, "floors": 4, "door": True, "floor_height_m": 3.0,
         "model_scale": 100.0, "rect": {"center": [0.01, 0.02], "length": 0.5, "axis": [0.6, 0.8]},
         "window_spacing_stretched": 2.5, "pitch_deg": 30.0, "segments": [{"kind": "line", "points": 3}],
         "openings": [{"width": 0.01, "kind": "door"}], "tilts_deg": [1.0, 2.0]}
    got = export.params_in_metres(p, 100.0)
    assert got == {"base_outline": [[10.0, 20.0]], "height": 30.0, "floors": 4, "door": True,
                   "rect": {"center": [1.0, 2.0], "length": 50.0, "axis": [0.6, 0.8]},
                   "window_spacing_stretched": 2.5, "pitch_deg": 30.0, "segments": [{"kind": "line", "points": 3}],
                   "openings": [{"width": 1.0, "kind": "door"}], "tilts_deg": [1.0, 2.0]}


def _obj_faces(text: list[str]) -> np.ndarray:
    return np.array([[int(x) for c in ln.split()[1:] for x in c.split("/")] for ln in text if ln.startswith("f ")])


def test_obj_and_mtl(make_engine, tmp_path):
    eng = _scene(make_engine)
    path = tmp_path / "model.obj"
    export.write_obj(eng, path)
    text = path.read_text().splitlines()
    assert "mtllib model.mtl" in text
    names = [f"block_{e}_{p.block_type}" for e, p in eng.blocks()]
    assert [ln[2:] for ln in text if ln.startswith("o ")] == names
    assert [ln[2:] for ln in text if ln.startswith("g ")] == names
    usemtl = {ln.split()[1] for ln in text if ln.startswith("usemtl ")}
    assert usemtl == {"wall_concrete", "wall_glass", "wall_wood"}
    f = _obj_faces(text).reshape(-1, 3, 3)  # (F, corner, v/vt/vn)
    assert len(f) == sum(p.mesh.triangle_count for _, p in eng.blocks())
    verts = np.array([[float(x) for x in ln.split()[1:]] for ln in text if ln.startswith("v ")])
    vt = np.array([[float(x) for x in ln.split()[1:]] for ln in text if ln.startswith("vt ")])
    vn = np.array([[float(x) for x in ln.split()[1:]] for ln in text if ln.startswith("vn ")])
    # positions shared per block, as in the block's own mesh (world metres: OBJ has no nodes)
    allv = np.concatenate([p.mesh.vertices for _, p in eng.blocks()]).astype(np.float64) * eng.config.model_scale
    assert np.abs(verts - allv).max() < 1e-5 * eng.config.model_scale
    assert f[..., 0].min() == 1 and f[..., 0].max() == len(verts)
    assert f[..., 1].min() == 1 and f[..., 1].max() == len(vt)
    assert f[..., 2].min() == 1 and f[..., 2].max() == len(vn)
    assert np.allclose(np.linalg.norm(vn, axis=1), 1.0, atol=1e-5)
    # flat boxes: a corner's vn is its face's normal; vt is the glb's UV with v flipped
    tri = verts[f[..., 0] - 1]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    assert np.allclose(vn[f[..., 2] - 1], fn[:, None, :], atol=1e-5)
    part = export.prepare_parts(*[(b.mesh, b.origin) for b in export.block_items(eng)][0], scale=eng.config.model_scale)[0]
    n0 = eng.blocks()[0][1].mesh.triangle_count
    assert np.allclose(vt[f[:n0, :, 1] - 1], part.uvs[part.indices] * [1, -1], atol=1e-5)
    mtl = (tmp_path / "model.mtl").read_text()
    blocks = {b.split("\n")[0]: b for b in mtl.split("newmtl ")[1:]}
    assert set(blocks) == usemtl
    assert "Pr 0.1000" in blocks["wall_glass"] and "Pm 0.3000" in blocks["wall_glass"] and "d 0.7000" in blocks["wall_glass"]
    for b in blocks.values():
        assert all(f"\n{k} " in b for k in ("Kd", "Ks", "Ns", "Pr", "Pm", "d"))
    loaded = trimesh.load(str(path), process=False, force="scene", split_objects=True, group_material=False)
    assert sorted(loaded.geometry) == sorted(names)
    for name, (e, p) in zip(names, eng.blocks()):
        geom = loaded.geometry[name]
        assert len(geom.faces) == p.mesh.triangle_count
        assert geom.visual.uv is not None and len(geom.visual.uv) == len(geom.vertices)
        assert "vertex_normals" in geom._cache.cache  # read from the file, not recomputed


def test_cli_write_outputs_exports(make_engine, tmp_path):
    from buildingsketch.engine.cli import write_outputs

    eng = _scene(make_engine)
    missing = write_outputs(eng, str(tmp_path), render=False)
    assert not [m for m in missing if "model" in m], missing
    assert {"model.glb", "model.obj", "model.mtl", "report.json"} <= set(os.listdir(tmp_path))
    assert not [f for f in os.listdir(tmp_path) if f.endswith(".tmp")]


def validator():
    """node with the Khronos gltf-validator resolvable, or None."""
    node = shutil.which("node")
    if not node:
        return None
    r = subprocess.run([node, "-e", "require.resolve('gltf-validator')"], capture_output=True)
    return node if r.returncode == 0 else None


def validate(paths) -> list[dict]:
    """The validator's issue counts per file: {numErrors, numWarnings, numInfos, numHints, messages}."""
    js = ("const v=require('gltf-validator'),fs=require('fs');(async()=>{const out=[];"
          "for(const f of process.argv.slice(1)){const r=await v.validateBytes(new Uint8Array(fs.readFileSync(f)));"
          "out.push(r.issues)}console.log(JSON.stringify(out))})()")
    r = subprocess.run([validator(), "-e", js, *map(str, paths)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


NO_VALIDATOR = ("Khronos gltf-validator not installed for node (npm install gltf-validator@2.0.0-dev.3.10; "
                "set NODE_PATH)")


@pytest.mark.skipif(validator() is None, reason=NO_VALIDATOR)
def test_khronos_validator(make_engine, tmp_path):
    eng = _scene(make_engine)
    export.write_glb(eng, tmp_path / "model.glb")
    empty = make_engine()
    export.write_glb(empty, tmp_path / "empty.glb")
    issues = validate([tmp_path / "model.glb", tmp_path / "empty.glb"])
    assert [(i["numErrors"], i["numWarnings"]) for i in issues] == [(0, 0), (0, 0)], issues
