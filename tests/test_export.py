"""Exporters: model.glb parses back (pygltflib, trimesh) with the right triangles, materials,
node names, extras and positions; model.obj/.mtl has `o` / `usemtl` / `f` lines to match."""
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

from buildingsketch.components import Transform
from buildingsketch.engine import export
from buildingsketch.engine.mesh import MATERIALS, Mesh
from buildingsketch.engine.placement import placed_mesh
from buildingsketch.engine.runner import run_entries

from conftest import box_mesh, square


def _scene(make_engine, **cfg):
    eng = make_engine(generation_worker=False, **cfg)
    run_entries(eng, [
        {"strokes": [square(0.0, 0.0, 0.3, 0.05)], "appearance": {"wall": "concrete"}},
        {"strokes": [square(0.2, 0.1, 0.2, 0.04)], "appearance": {"wall": "glass"}},
    ])
    assert len(eng.blocks()) == 2
    return eng


def _positions(gltf: pygltflib.GLTF2, accessor: int) -> np.ndarray:
    acc = gltf.accessors[accessor]
    bv = gltf.bufferViews[acc.bufferView]
    blob = gltf.binary_blob()
    start = (bv.byteOffset or 0) + (acc.byteOffset or 0)
    return np.frombuffer(blob, dtype=np.float32, count=acc.count * 3, offset=start).reshape(-1, 3)


def test_glb_round_trip(make_engine, tmp_path):
    eng = _scene(make_engine)
    (e1, p1), (e2, p2) = eng.blocks()
    # move the second block: export must follow its Transform
    eng.component(e2, Transform).translation = (0.05, 0.0, -0.02)
    eng.component(e2, Transform).yaw = 0.3
    out = tmp_path / "model.glb"
    export.write_glb(eng, out)
    scale = eng.config.model_scale
    g = pygltflib.GLTF2.load(str(out))
    assert g.asset.version == "2.0"
    assert [n.name for n in g.nodes] == [f"block_{e1}_toybox", f"block_{e2}_toybox"]
    assert g.nodes[0].extras["block_type"] == "toybox" and "size" in g.nodes[0].extras["params"]
    names = {m.name for m in g.materials}
    assert {"wall_concrete", "wall_glass"} <= names
    assert all(n.split("_")[0] in MATERIALS for n in names)
    glass = next(m for m in g.materials if m.name == "wall_glass")
    assert glass.alphaMode == pygltflib.BLEND and glass.pbrMetallicRoughness.baseColorFactor[3] < 1
    for (e, p), node in zip(eng.blocks(), g.nodes):
        want = placed_mesh(p, eng.component(e, Transform))
        mesh = g.meshes[node.mesh]
        tris = sum(g.accessors[pr.indices].count // 3 for pr in mesh.primitives)
        assert tris == want.triangle_count
        got = np.concatenate([_positions(g, pr.attributes.POSITION) for pr in mesh.primitives])
        expect = np.concatenate([want.vertices[want.faces[want.materials == m]].reshape(-1, 3)
                                 for m in np.unique(want.materials)]).astype(np.float64) * scale
        assert np.abs(got - expect).max() <= 1e-5 * scale
        for pr in mesh.primitives:
            acc = g.accessors[pr.attributes.POSITION]
            pos = _positions(g, pr.attributes.POSITION)
            assert np.allclose(acc.min, pos.min(axis=0)) and np.allclose(acc.max, pos.max(axis=0))
            assert g.accessors[pr.attributes.NORMAL].count == acc.count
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
    assert acc.max[1] == pytest.approx(0.3 * 50.0, rel=1e-4)


def test_flat_normals_point_outward():
    m = box_mesh(0, 1, 0, 1, 0, 1)
    pos, nrm = export.flat_split(m)
    centre = pos.reshape(-1, 3, 3).mean(axis=1)
    assert (np.einsum("ij,ij->i", centre - 0.5, nrm[::3]) > 0).all()
    assert np.allclose(np.linalg.norm(nrm, axis=1), 1.0)


def test_empty_scene_is_valid(make_engine, tmp_path):
    eng = make_engine()
    export.write_glb(eng, tmp_path / "model.glb")
    export.write_obj(eng, tmp_path / "model.obj")
    g = pygltflib.GLTF2.load(str(tmp_path / "model.glb"))
    assert g.asset.version == "2.0" and not g.meshes and len(g.scenes) == 1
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
    # extras survive verbatim (pygltflib alone would drop None / empty values)
    g2 = pygltflib.GLTF2.load_from_bytes(export.meshes_to_glb_bytes(
        [("a", m, {"params": {"none": None, "empty": [], "nan": float("nan"), "t": (1, 2)}})]))
    assert g2.nodes[0].extras["params"] == {"none": None, "empty": [], "nan": None, "t": [1, 2]}
    assert len(data) % 4 == 0


def test_obj_and_mtl(make_engine, tmp_path):
    eng = _scene(make_engine)
    path = tmp_path / "model.obj"
    export.write_obj(eng, path)
    text = path.read_text().splitlines()
    assert "mtllib model.mtl" in text
    objs = [ln[2:] for ln in text if ln.startswith("o ")]
    assert objs == [f"block_{e}_{p.block_type}" for e, p in eng.blocks()]
    usemtl = {ln.split()[1] for ln in text if ln.startswith("usemtl ")}
    assert usemtl == {"wall_concrete", "wall_glass"}
    faces = [ln for ln in text if ln.startswith("f ")]
    assert len(faces) == sum(p.mesh.triangle_count for _, p in eng.blocks())
    verts = np.array([[float(x) for x in ln.split()[1:]] for ln in text if ln.startswith("v ")])
    allv = np.concatenate([p.mesh.vertices for _, p in eng.blocks()]).astype(np.float64) * eng.config.model_scale
    assert np.abs(verts - allv).max() < 1e-5 * eng.config.model_scale
    idx = np.array([[int(x) for x in ln.split()[1:]] for ln in faces])
    assert idx.min() == 1 and idx.max() == len(verts)
    mtl = (tmp_path / "model.mtl").read_text()
    assert "newmtl wall_concrete" in mtl and "newmtl wall_glass" in mtl and "Kd " in mtl
    loaded = trimesh.load(str(path), process=False, force="scene")
    assert sum(len(x.faces) for x in loaded.geometry.values()) == len(faces)


def test_cli_write_outputs_exports(make_engine, tmp_path):
    from buildingsketch.engine.cli import write_outputs

    eng = _scene(make_engine)
    missing = write_outputs(eng, str(tmp_path), render=False)
    assert not [m for m in missing if "model" in m], missing
    assert {"model.glb", "model.obj", "model.mtl", "report.json"} <= set(os.listdir(tmp_path))
    assert not [f for f in os.listdir(tmp_path) if f.endswith(".tmp")]


def _validator():
    node = shutil.which("node")
    if not node:
        return None
    r = subprocess.run([node, "-e", "require.resolve('gltf-validator')"], capture_output=True)
    return node if r.returncode == 0 else None


@pytest.mark.skipif(_validator() is None, reason="Khronos gltf-validator not installed for node "
                                                 "(npm install gltf-validator; set NODE_PATH)")
def test_khronos_validator(make_engine, tmp_path):
    eng = _scene(make_engine)
    export.write_glb(eng, tmp_path / "model.glb")
    empty = make_engine()
    export.write_glb(empty, tmp_path / "empty.glb")
    js = ("const v=require('gltf-validator'),fs=require('fs');(async()=>{const out=[];"
          "for(const f of process.argv.slice(1)){const r=await v.validateBytes(new Uint8Array(fs.readFileSync(f)));"
          "out.push(r.issues.numErrors)}console.log(JSON.stringify(out))})()")
    r = subprocess.run([_validator(), "-e", js, str(tmp_path / "model.glb"), str(tmp_path / "empty.glb")],
                       capture_output=True, text=True, timeout=60)
    assert json.loads(r.stdout) == [0, 0], r.stdout + r.stderr
