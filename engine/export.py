"""Model export: binary glTF 2.0 (`model.glb`) and Wavefront OBJ (`model.obj` + `model.mtl`).

Every alive block becomes one mesh and one node named `block_<id>_<type>`, placed by its
Transform (the geometry is baked into world positions) and scaled to real metres by
`config.model_scale` (workspace metres x model_scale). A glTF mesh has one primitive per material
id used, flat shaded (vertices split per face so every vertex carries its face normal), each with a
PBR material from `engine/palette.py` ("wall" is coloured by the block's appearance wall kind:
the material is called `wall_<kind>`). Node and mesh extras carry the block type and params.

Files are written atomically; a scene without blocks still gives a valid (empty) file.
"""
from __future__ import annotations

import json
import os
from typing import Any, Iterable

import numpy as np

from buildingsketch.engine.atomic import write_atomic
from buildingsketch.engine.mesh import Mesh
from buildingsketch.engine.palette import DEFAULT_WALL, look, material_key, wall_kind

GENERATOR = "buildingsketch"


def _jsonable(v: Any) -> Any:
    """Params may hold numpy values or tuples: make them plain JSON."""
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, float) and not np.isfinite(v):
        return None
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    return str(v)


def block_items(engine) -> list[tuple[str, Mesh, dict]]:
    """(node name, placed mesh in workspace metres, extras) for every alive block, in creation order."""
    from buildingsketch.components import Transform
    from buildingsketch.engine.placement import placed_mesh

    items = []
    for e, p in engine.blocks():
        tr = engine.component(e, Transform)
        extras = {"block_id": int(e), "block_type": p.block_type, "params": _jsonable(p.params),
                  "appearance": p.appearance.as_dict(), "base_y": float(p.base_y), "top_y": float(p.top_y)}
        items.append((f"block_{e}_{p.block_type}", placed_mesh(p, tr), extras))
    return items


def flat_split(mesh: Mesh, face_mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Un-indexed triangles of `mesh` (optionally a subset): positions (3F, 3) and face normals
    repeated per vertex (3F, 3), float32. Degenerate faces get an up normal."""
    faces = mesh.faces if face_mask is None else mesh.faces[face_mask]
    tri = mesh.vertices.astype(np.float64)[faces]  # (F, 3, 3)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    ok = ln[:, 0] > 1e-30
    n = np.where(ok[:, None], n / np.where(ln > 0, ln, 1.0), np.array([0.0, 1.0, 0.0]))
    pos = tri.reshape(-1, 3).astype(np.float32)
    nrm = np.repeat(n, 3, axis=0).astype(np.float32)
    return pos, nrm


# -- glTF ------------------------------------------------------------------------------------

def meshes_to_glb_bytes(items: Iterable[tuple[str, Mesh, dict]], scale: float = 1.0) -> bytes:
    """A binary glTF 2.0 file of one node + mesh per item. `items`: (name, Mesh, extras); the
    extras go on the node and the mesh (an `appearance` dict in them picks the wall colour).
    Positions are multiplied by `scale`. Empty meshes are skipped; no items gives an empty scene."""
    import pygltflib as g

    items = list(items)
    gltf = g.GLTF2(asset=g.Asset(version="2.0", generator=GENERATOR))
    blob = bytearray()
    materials: dict[str, int] = {}

    def view(data: bytes, target: int) -> int:
        while len(blob) % 4:
            blob.append(0)
        gltf.bufferViews.append(g.BufferView(buffer=0, byteOffset=len(blob), byteLength=len(data), target=target))
        blob.extend(data)
        return len(gltf.bufferViews) - 1

    def material(mid: int, wall: str) -> int:
        key = material_key(mid, wall)
        if key not in materials:
            lk = look(mid, wall)
            gltf.materials.append(g.Material(
                name=key,
                pbrMetallicRoughness=g.PbrMetallicRoughness(
                    baseColorFactor=[float(c) for c in lk.rgba], metallicFactor=float(lk.metallic),
                    roughnessFactor=float(lk.roughness)),
                alphaMode=g.BLEND if lk.translucent else g.OPAQUE,
                doubleSided=bool(lk.translucent)))
            materials[key] = len(gltf.materials) - 1
        return materials[key]

    nodes, all_extras = [], []
    for name, mesh, extras in items:
        if mesh is None or not len(mesh.faces):
            continue
        extras = _jsonable(dict(extras or {}))
        wall = wall_kind(extras.get("appearance")) if isinstance(extras.get("appearance"), dict) else DEFAULT_WALL
        prims = []
        for mid in np.unique(mesh.materials):
            pos, nrm = flat_split(mesh, mesh.materials == mid)
            pos = (pos.astype(np.float64) * scale).astype(np.float32)
            idx = np.arange(len(pos), dtype=np.uint32)
            a_pos = len(gltf.accessors)
            gltf.accessors.append(g.Accessor(
                bufferView=view(pos.tobytes(), g.ARRAY_BUFFER), componentType=g.FLOAT, count=len(pos),
                type=g.VEC3, min=[float(x) for x in pos.min(axis=0)], max=[float(x) for x in pos.max(axis=0)]))
            gltf.accessors.append(g.Accessor(
                bufferView=view(nrm.tobytes(), g.ARRAY_BUFFER), componentType=g.FLOAT, count=len(nrm), type=g.VEC3))
            gltf.accessors.append(g.Accessor(
                bufferView=view(idx.tobytes(), g.ELEMENT_ARRAY_BUFFER), componentType=g.UNSIGNED_INT,
                count=len(idx), type=g.SCALAR, min=[0], max=[int(len(idx) - 1)]))
            prims.append(g.Primitive(attributes=g.Attributes(POSITION=a_pos, NORMAL=a_pos + 1), indices=a_pos + 2,
                                     material=material(int(mid), wall), mode=g.TRIANGLES))
        gltf.meshes.append(g.Mesh(name=name, primitives=prims, extras=extras))
        gltf.nodes.append(g.Node(name=name, mesh=len(gltf.meshes) - 1, extras=extras))
        nodes.append(len(gltf.nodes) - 1)
        all_extras.append(extras)

    gltf.scenes.append(g.Scene(name="buildingsketch", nodes=nodes or None))
    gltf.scene = 0
    if blob:
        while len(blob) % 4:
            blob.append(0)
        gltf.buffers.append(g.Buffer(byteLength=len(blob)))
        gltf.set_binary_blob(bytes(blob))
    return _glb(gltf, bytes(blob), all_extras)


def _glb(gltf, blob: bytes, extras: list[dict]) -> bytes:
    """Serialize to GLB ourselves: JSON chunk padded with spaces, BIN chunk (if any) with zeros.
    pygltflib's JSON drops None / empty values even inside extras, so the extras (node i and
    mesh i belong to item i) are put back verbatim; there is never a 0-byte buffer."""
    import struct

    d = json.loads(gltf.to_json())
    for key in ("nodes", "meshes"):
        for obj, ex in zip(d.get(key, []), extras):
            if ex:
                obj["extras"] = ex
            else:
                obj.pop("extras", None)
    js = json.dumps(d, separators=(",", ":")).encode("utf-8")
    js += b" " * (-len(js) % 4)
    chunks = struct.pack("<I4s", len(js), b"JSON") + js
    if blob:
        blob = blob + b"\0" * (-len(blob) % 4)
        chunks += struct.pack("<I4s", len(blob), b"BIN\0") + blob
    return struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks


def write_glb(engine, path) -> None:
    data = meshes_to_glb_bytes(block_items(engine), scale=float(engine.config.model_scale))
    write_atomic(path, data)


# -- OBJ -------------------------------------------------------------------------------------

def _mtl_text(keys: list[tuple[str, int, str]]) -> str:
    out = [f"# {GENERATOR} materials", ""]
    for key, mid, wall in keys:
        lk = look(mid, wall)
        r, gr, b, a = lk.rgba
        out += [f"newmtl {key}", f"Ka {r * 0.2:.4f} {gr * 0.2:.4f} {b * 0.2:.4f}", f"Kd {r:.4f} {gr:.4f} {b:.4f}",
                f"Ks {0.04 + 0.5 * lk.metallic:.4f} {0.04 + 0.5 * lk.metallic:.4f} {0.04 + 0.5 * lk.metallic:.4f}",
                f"Ns {max(1.0, (1.0 - lk.roughness) * 200):.1f}", f"d {a:.3f}", "illum 2", ""]
    return "\n".join(out)


def meshes_to_obj_text(items: Iterable[tuple[str, Mesh, dict]], scale: float = 1.0,
                       mtllib: str = "model.mtl") -> tuple[str, str]:
    """(obj text, mtl text): `o` per item, `usemtl` per material run, 1-based shared vertices."""
    lines = [f"# {GENERATOR} model, real-world metres, Y up", f"mtllib {mtllib}"]
    keys: dict[str, tuple[str, int, str]] = {}
    base = 1
    for name, mesh, extras in items:
        if mesh is None or not len(mesh.faces):
            continue
        app = (extras or {}).get("appearance")
        wall = wall_kind(app) if isinstance(app, dict) else DEFAULT_WALL
        lines.append(f"o {name}")
        v = mesh.vertices.astype(np.float64) * scale
        lines.append(("v %.6f %.6f %.6f\n" * len(v) % tuple(v.ravel().tolist()))[:-1])
        for mid in np.unique(mesh.materials):
            key = material_key(int(mid), wall)
            keys.setdefault(key, (key, int(mid), wall))
            lines.append(f"usemtl {key}")
            f = mesh.faces[mesh.materials == mid] + base
            lines.append(("f %d %d %d\n" * len(f) % tuple(f.ravel().tolist()))[:-1])
        base += len(mesh.vertices)
    return "\n".join(lines) + "\n", _mtl_text(list(keys.values()))


def write_obj(engine, path) -> None:
    """`path` (model.obj) and the .mtl beside it (same stem)."""
    path = os.fspath(path)
    stem = os.path.splitext(os.path.basename(path))[0]
    mtl_name = stem + ".mtl"
    obj, mtl = meshes_to_obj_text(block_items(engine), scale=float(engine.config.model_scale), mtllib=mtl_name)
    write_atomic(os.path.join(os.path.dirname(os.path.abspath(path)), mtl_name), mtl.encode("utf-8"))
    write_atomic(path, obj.encode("utf-8"))
