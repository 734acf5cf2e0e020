"""Round trip of the bundled demo (masses, a cylinder with its dome, gable and hip roofs) through
tools nobody here wrote: trimesh reads model.glb back with each block's triangles, bounds in
metres at the right place, the report's parent links, smooth/flat normals and watertight meshes
once merged by position; model.obj reads back with normals and UVs; the Khronos validator finds
no errors or warnings; and, where Blender's Python module is available, Blender's own importers
agree (skipped with the reason otherwise: bpy is not a test dependency)."""
from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from test_export import NO_VALIDATOR, validate, validator


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    from buildingsketch.engine.cli import demo_session_path, write_outputs
    from buildingsketch.engine.io.sketch import replay

    out = tmp_path_factory.mktemp("demo")
    res = replay(demo_session_path())
    try:
        assert write_outputs(res.engine, str(out), render=False) == []
        scale = float(res.engine.config.model_scale)
    finally:
        res.engine.close()
    report = json.loads((out / "report.json").read_text())
    assert len(report["blocks"]) == 7
    return out, report, scale


def _name(b: dict) -> str:
    return f"block_{b['id']}_{b['type']}"


def _blocks_from_glb(path) -> tuple[dict, dict]:
    """{block node: [its primitives as trimesh meshes in world coordinates]} and {block node:
    its parent block node or None}, from trimesh's scene graph (it adds a child node per
    primitive of a multi-primitive mesh); the block node names are the glTF nodes' names."""
    import pygltflib

    blocks = {n.name for n in pygltflib.GLTF2.load(str(path)).nodes}
    sc = trimesh.load(str(path), process=False)
    parents = sc.graph.transforms.parents
    root = sc.graph.base_frame

    def block_above(n):
        while n != root and n not in blocks:
            n = parents[n]
        return None if n == root else n

    geoms: dict[str, list] = {}
    for n in sc.graph.nodes_geometry:
        T, g = sc.graph[n]
        m = sc.geometry[g].copy()
        m.apply_transform(T)
        geoms.setdefault(block_above(n), []).append(m)
    return geoms, {n: block_above(parents[n]) for n in blocks}


def test_glb_round_trip_triangles_bounds_parents_watertight(demo):
    out, report, scale = demo
    geoms, up = _blocks_from_glb(out / "model.glb")
    by_name = {_name(b): b for b in report["blocks"]}
    assert set(geoms) == set(by_name)
    for name, b in by_name.items():
        m = trimesh.util.concatenate(geoms[name])
        assert len(m.faces) == b["triangles"], name
        # bounds in metres, where the block is in the world (node translations applied)
        assert np.abs(m.bounds - np.array(b["bbox"]) * scale).max() < 1e-3, name
        # parent links as report.json has them
        want = None if b["parent"] is None else _name(next(x for x in report["blocks"] if x["id"] == b["parent"]))
        assert up[name] == want, name
        # vertices are shared, but split at creases, UV seams and material parts: merged by
        # position the block is closed again, with every triangle kept and facing out
        assert len(m.vertices) < 3 * len(m.faces)
        m.merge_vertices(merge_tex=True, merge_norm=True)
        assert m.is_watertight and m.is_winding_consistent and len(m.faces) == b["triangles"], name
        assert m.volume > 0, name
    assert {up[_name(b)] for b in report["blocks"] if b["type"] in ("hip", "gable", "dome")} >= {
        _name(b) for b in report["blocks"] if b["type"] in ("cylinder",)}


def _corner_deviation(m: trimesh.Trimesh) -> np.ndarray:
    """Angle (degrees) between each corner's vertex normal and its face's normal."""
    vn = m.vertex_normals[m.faces]  # as stored in the file (process=False keeps them)
    fn = m.face_normals[:, None, :]
    return np.degrees(np.arccos(np.clip(np.einsum("fki,fki->fk", vn, np.broadcast_to(fn, vn.shape)), -1, 1)))


def test_glb_normals_smooth_on_domes_and_cylinders_flat_on_planes(demo):
    out, report, _ = demo
    sc = trimesh.load(str(out / "model.glb"), process=False)
    dome = next(_name(b) for b in report["blocks"] if b["type"] == "dome")
    g = sc.geometry[dome]
    dev = _corner_deviation(g)
    assert np.median(dev) > 0.5 and dev.max() < 30.0  # smooth, never across a crease
    assert len(g.vertices) < len(g.faces)  # shared: a dome's rings, not 3 per triangle
    cyl = next(_name(b) for b in report["blocks"] if b["type"] == "cylinder")
    wall = sc.geometry[next(k for k in sc.geometry if k.startswith(cyl) and sc.geometry[k].visual.material.name.startswith("wall_"))]
    assert np.percentile(_corner_deviation(wall), 90) > 0.5
    cub = next(_name(b) for b in report["blocks"] if b["type"] == "cuboid")
    flat = [sc.geometry[k] for k in sc.geometry if k.startswith(cub) and sc.geometry[k].visual.material.name.startswith("wall_")]
    assert flat and max(_corner_deviation(x).max() for x in flat) < 0.1  # planar walls: flat (float32 noise)
    for x in sc.geometry.values():  # every primitive has UVs
        assert x.visual.uv is not None and len(x.visual.uv) == len(x.vertices)


def test_obj_round_trip_normals_uvs(demo):
    out, report, scale = demo
    sc = trimesh.load(str(out / "model.obj"), process=False, force="scene", split_objects=True, group_material=False)
    assert sorted(sc.geometry) == sorted(_name(b) for b in report["blocks"])
    for b in report["blocks"]:
        m = sc.geometry[_name(b)]
        assert len(m.faces) == b["triangles"]
        assert "vertex_normals" in m._cache.cache and m.visual.uv is not None and len(m.visual.uv) == len(m.vertices)
        assert np.abs(m.bounds - np.array(b["bbox"]) * scale).max() < 1e-3
        m = m.copy()
        m.merge_vertices(merge_tex=True, merge_norm=True)
        assert m.is_watertight and len(m.faces) == b["triangles"]
    mtl = (out / "model.mtl").read_text()
    assert "newmtl glass" in mtl and "Pr 0.0500" in mtl.split("newmtl glass")[1].split("newmtl")[0]


@pytest.mark.skipif(validator() is None, reason=NO_VALIDATOR)
def test_khronos_validator_on_the_demo(demo):
    out, _, _ = demo
    (issues,) = validate([out / "model.glb"])
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:10]


# -- Blender ---------------------------------------------------------------------------------

BLENDER_CHECK = r'''
import json, sys
import bpy  # first: it makes bmesh importable
import bmesh

glb, obj = sys.argv[sys.argv.index("--") + 1:][:2]


def edges(ob):
    bm = bmesh.new()
    bm.from_mesh(ob.data)
    r = {"boundary": sum(1 for e in bm.edges if len(e.link_faces) == 1),
         "over_two": sum(1 for e in bm.edges if len(e.link_faces) > 2)}
    bmesh.ops.remove_doubles(bm, verts=bm.verts, dist=1e-5)  # Merge by Distance
    r["nonmanifold_merged"] = sum(1 for e in bm.edges if not e.is_manifold)
    r["faces_merged"] = len(bm.faces)
    bm.free()
    return r


out = {"version": bpy.app.version_string}
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=glb)
out["glb"] = {ob.name: {"parent": ob.parent.name if ob.parent else None, "faces": len(ob.data.polygons),
                        "location": list(ob.location), "uv_layers": len(ob.data.uv_layers), **edges(ob)}
              for ob in bpy.data.objects if ob.type == "MESH"}
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.wm.obj_import(filepath=obj)
out["obj"] = {ob.name: {"faces": len(ob.data.polygons), "uv_layers": len(ob.data.uv_layers), **edges(ob)}
              for ob in bpy.data.objects if ob.type == "MESH"}
out["obj_roughness"] = {m.name: m.node_tree.nodes["Principled BSDF"].inputs["Roughness"].default_value
                        for m in bpy.data.materials if m.use_nodes and "Principled BSDF" in m.node_tree.nodes}
print("RESULT " + json.dumps(out))
'''


def _bpy_python() -> str | None:
    """A Python that can import bpy: $BUILDINGSKETCH_BPY_PYTHON (e.g. a separate venv with
    `pip install bpy`), or this one if it has bpy."""
    env = os.environ.get("BUILDINGSKETCH_BPY_PYTHON")
    if env:
        return env
    return sys.executable if importlib.util.find_spec("bpy") is not None else None


@pytest.mark.skipif(_bpy_python() is None, reason="bpy (Blender as a Python module) is not importable here and "
                                                  "BUILDINGSKETCH_BPY_PYTHON is not set; it is not a test dependency")
def test_blender_imports_blocks_hierarchy_and_closed_meshes(demo, tmp_path):
    out, report, scale = demo
    script = tmp_path / "check.py"
    script.write_text(BLENDER_CHECK)
    r = subprocess.run([_bpy_python(), str(script), "--", str(out / "model.glb"), str(out / "model.obj")],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    line = next((ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")), None)
    assert line, r.stdout[-2000:] + r.stderr[-2000:]
    res = json.loads(line[len("RESULT "):])
    by_id = {b["id"]: b for b in report["blocks"]}
    assert set(res["glb"]) == set(res["obj"]) == {_name(b) for b in report["blocks"]}
    for b in report["blocks"]:
        g, o = res["glb"][_name(b)], res["obj"][_name(b)]
        assert g["parent"] == (None if b["parent"] is None else _name(by_id[b["parent"]]))
        assert g["faces"] == o["faces"] == b["triangles"] and g["uv_layers"] == o["uv_layers"] == 1
        # the object's origin is the block's pivot on its base (Blender is Z up)
        if b["parent"] is None:
            fp = np.array(b["footprint"]) * scale
            assert g["location"] == pytest.approx([fp[:, 0].mean(), -fp[:, 1].mean(), b["base_y"] * scale], abs=1e-2)
        # as imported: open only at crease/UV/material seams (never an edge of 3+ faces);
        # Merge by Distance closes it with every face kept
        assert g["over_two"] == 0 and g["nonmanifold_merged"] == 0 and g["faces_merged"] == b["triangles"]
        # the OBJ shares positions per block: closed as imported
        assert o["boundary"] == o["over_two"] == 0
    assert res["obj_roughness"]["glass"] == pytest.approx(0.05, abs=1e-3)  # Pr, not guessed from Ns


# -- `buildingsketch export` -----------------------------------------------------------------

def test_cli_export_of_a_scene_and_of_a_recording(demo, tmp_path, capsys):
    """The replayed recording exports the very bytes the demo wrote; the saved scene the same
    geometry, nodes and tree (a loaded scene numbers its blocks anew, so names and ids differ)."""
    import pygltflib

    from buildingsketch.engine import cli

    out, _, _ = demo
    assert cli.main(["export", str(out / "scene.bsscene"), "--format", "glb", "--out", str(tmp_path / "a")]) == 0
    assert sorted(os.listdir(tmp_path / "a")) == ["model.glb"]
    a, b = pygltflib.GLTF2.load(str(tmp_path / "a" / "model.glb")), pygltflib.GLTF2.load(str(out / "model.glb"))
    assert a.binary_blob() == b.binary_blob()
    assert [(n.translation, n.children, n.name.split("_")[-1]) for n in a.nodes] == \
        [(n.translation, n.children, n.name.split("_")[-1]) for n in b.nodes]
    assert "7 block(s) exported" in capsys.readouterr().out
    assert cli.main(["export", cli.demo_session_path(), "--format", "obj", "--out", str(tmp_path / "b")]) == 0
    assert sorted(os.listdir(tmp_path / "b")) == ["model.mtl", "model.obj"]
    for f in ("model.obj", "model.mtl"):
        assert (tmp_path / "b" / f).read_bytes() == (out / f).read_bytes()


def test_cli_export_bad_input_is_one_line(tmp_path, capsys):
    from buildingsketch.engine import cli

    for args in (["export", str(tmp_path / "none.bsscene"), "--out", str(tmp_path / "o")],
                 ["export", str(tmp_path / "model.stl"), "--out", str(tmp_path / "o")]):
        assert cli.main(args) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("buildingsketch: error: "), err
    bad = tmp_path / "x.bsscene"
    bad.write_bytes(b"\x00not msgpack")
    assert cli.main(["export", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()
