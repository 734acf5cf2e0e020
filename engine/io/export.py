"""Model export: binary glTF 2.0 (`model.glb`) and Wavefront OBJ (`model.obj` + `model.mtl`).

Both formats, in real metres (workspace metres x `config.model_scale`), Y up, from the same
per-block preparation (`prepare_parts`):
- one glTF node per alive block, named `block_<id>_<type>`, its translation at the block's pivot
  (footprint centroid of the placed block, on its base), its mesh relative to that point; the
  nodes form the hierarchy trees (a roof's node is a child of its mass's node, translation
  relative to the parent's); the block's yaw stays baked into the geometry;
- one primitive per material id, vertices shared by index within a primitive except where the
  normal or the UV must differ: smooth normals across edges whose faces meet at less than
  `CREASE_DEG` (curved walls, domes), flat elsewhere (planes, sharp edges), and a box-projected
  UV (TEXCOORD_0, metres, per face along its dominant normal axis);
- metadata once, in node extras, lengths in metres (`block_extras`); the model scale in the
  scene extras;
- OBJ: `o` + `g` per block, world positions shared per block (`v`), `vt` / `vn` as in the glb,
  `f v/vt/vn`; the MTL has the classic and PBR (`Pr`, `Pm`) values of the same materials.

Files are written atomically; a scene without blocks still gives a valid (empty) file.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import struct
import threading
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np

from buildingsketch.engine.io.atomic import write_atomic
from buildingsketch.engine.mesh import Mesh
from buildingsketch.engine.palette import DEFAULT_WALL, look, material_key, wall_kind

GENERATOR = "buildingsketch"
CREASE_DEG = 30.0  # Blender's auto-smooth default: below it an edge is part of a curved surface

# Generator params that are lengths or points in workspace metres (scaled to metres on export).
# Keys already in metres (`*_m`, `window_spacing_stretched`) and all others pass unchanged.
LENGTH_KEYS = frozenset({
    "top_outline", "base_outline", "top_y", "base_y", "height", "floor_height", "overhang",
    "ridge_length", "stroke_width", "stroke_height", "offset", "inset", "riser", "tread", "width",
    "length", "center", "a", "b", "opening_width", "opening_height", "spring_height", "rise",
    "pier", "depth", "size", "radius",
})
# Params that only repeated what the export states elsewhere once (scene extras / the scaled key).
DROPPED_KEYS = frozenset({"model_scale", "floor_height_m"})


def _jsonable(v: Any) -> Any:
    """Params may hold numpy values or tuples: make them plain JSON."""
    t = type(v)
    if t is str or t is int or t is bool or v is None:  # most leaves: answered first
        return v
    if t is float:
        return v if math.isfinite(v) else None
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


def _scaled(v: Any, scale: float) -> Any:
    """Every number in a (nested) length value times `scale`; bools and text unchanged."""
    if isinstance(v, list):
        return [_scaled(x, scale) for x in v]
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return round(float(v) * scale, 6)
    return v


def params_in_metres(params: Any, scale: float) -> Any:
    """`params` (plain JSON) with the LENGTH_KEYS scaled to metres, at any depth."""
    if not isinstance(params, dict):
        return params
    out = {}
    for k, v in params.items():
        if k in DROPPED_KEYS:
            continue
        if isinstance(v, dict):
            out[k] = params_in_metres(v, scale)
        elif k in LENGTH_KEYS:
            out[k] = _scaled(v, scale)
        elif isinstance(v, list):  # e.g. a list of segment or opening records
            out[k] = [params_in_metres(x, scale) if isinstance(x, dict) else x for x in v]
        else:
            out[k] = v
    return out


@dataclass
class ExportBlock:
    """One block to export. `mesh`: placed geometry in workspace metres; `origin`: its pivot
    (x, y, z) in workspace metres (the node's translation); `parent`: the `key` of the block
    it hangs under (None: a root); `extras`: node extras, already in metres."""

    name: str
    mesh: Mesh
    extras: dict = field(default_factory=dict)
    origin: tuple[float, float, float] | None = None
    key: Any = None
    parent: Any = None
    wall: str = DEFAULT_WALL


def _as_block(item) -> ExportBlock:
    """ExportBlock, or a legacy (name, mesh, extras) tuple (origin: its base centre, a root)."""
    if isinstance(item, ExportBlock):
        return item
    name, mesh, extras = item
    extras = dict(extras or {})
    app = extras.get("appearance")
    return ExportBlock(name, mesh, extras, wall=wall_kind(app) if isinstance(app, dict) else DEFAULT_WALL)


def _origin(b: ExportBlock) -> np.ndarray:
    if b.origin is not None:
        return np.asarray(b.origin, dtype=np.float64)
    lo, hi = b.mesh.bbox().astype(np.float64)
    return np.array([(lo[0] + hi[0]) / 2, lo[1], (lo[2] + hi[2]) / 2])


def block_extras(e: int, p, tr, hi, scale: float) -> dict:
    """Node extras of one block, lengths in metres: parent/tree/support (report.json's),
    base_y/top_y/height of the placed block, footprint (x, z) relative to the node origin, the
    Transform applied to the generated geometry (params are as generated), appearance, params."""
    from buildingsketch.engine.placement import pivot, placed_footprint, placed_levels

    base, top = placed_levels(p, tr)
    fp = placed_footprint(p, tr)
    piv = pivot(p)[[0, 2]] + np.asarray(tr.translation, dtype=np.float64)[[0, 2]]
    r = lambda x: round(float(x) * scale, 6)  # noqa: E731
    return {
        "block_id": int(e), "block_type": p.block_type,
        "parent": None if hi is None or hi.parent is None else int(hi.parent),
        "tree": int(hi.tree) if hi is not None else int(e),
        "support": hi.support if hi is not None else "ground",
        "base_y": r(base), "top_y": r(top), "height": r(top - base),
        "footprint": [[r(x), r(z)] for x, z in fp - piv],
        "transform": {"translation": [r(t) for t in tr.translation], "yaw_deg": round(float(np.degrees(tr.yaw)), 6)},
        "appearance": p.appearance.as_dict(),
        "params": params_in_metres(_jsonable(p.params), scale),
    }


def block_items(engine, extras: bool = True) -> list[ExportBlock]:
    """Every alive block (creation order): placed mesh, pivot, hierarchy parent, extras (left
    empty with `extras=False`: OBJ has nowhere to put them)."""
    from buildingsketch.components import Hierarchy, Transform
    from buildingsketch.engine.placement import pivot, placed_mesh

    scale = float(engine.config.model_scale)
    items = []
    for e, p in engine.blocks():
        tr = engine.component(e, Transform)
        hi = engine.try_component(e, Hierarchy)
        origin = pivot(p) + np.asarray(tr.translation, dtype=np.float64)
        origin[1] = float(p.base_y) + float(tr.translation[1])
        items.append(ExportBlock(
            name=f"block_{e}_{p.block_type}", mesh=placed_mesh(p, tr),
            extras=block_extras(e, p, tr, hi, scale) if extras else {},
            origin=tuple(float(x) for x in origin), key=int(e),
            parent=None if hi is None or hi.parent is None else int(hi.parent), wall=wall_kind(p.appearance)))
    return items


def flat_split(mesh: Mesh, face_mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Un-indexed triangles of `mesh` (optionally a subset): positions (3F, 3) and face normals
    repeated per vertex (3F, 3), float32. Degenerate faces get an up normal. (The renderer's
    vertex buffer; the exporters use `prepare_parts`.)"""
    faces = mesh.faces if face_mask is None else mesh.faces[face_mask]
    tri = mesh.vertices.astype(np.float64)[faces]  # (F, 3, 3)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    ok = ln[:, 0] > 1e-30
    n = np.where(ok[:, None], n / np.where(ln > 0, ln, 1.0), np.array([0.0, 1.0, 0.0]))
    pos = tri.reshape(-1, 3).astype(np.float32)
    nrm = np.repeat(n, 3, axis=0).astype(np.float32)
    return pos, nrm


# -- shared vertices, smooth groups and box UVs ------------------------------------------------

@dataclass
class Part:
    """One material part of a block, ready for either format (metres, relative to the origin).
    `source`: the block mesh's vertex index of each part vertex (OBJ `v` indices)."""

    material: int
    positions: np.ndarray  # float32 (N, 3)
    normals: np.ndarray  # float32 (N, 3), unit
    uvs: np.ndarray  # float32 (N, 2), glTF convention (v down), metres
    indices: np.ndarray  # uint32 (F, 3)
    source: np.ndarray  # int64 (N,)


def box_uv(p: np.ndarray, proj: np.ndarray) -> np.ndarray:
    """UVs in metres by box projection: `proj` = 2 * dominant axis + (1 if it points negative).
    Seen from outside, u runs to the right and v down (glTF), so nothing is mirrored."""
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    proj = np.asarray(proj)
    uv = np.empty((len(p), 2), dtype=np.result_type(p.dtype, np.float32))
    uv[:, 0] = np.where(proj < 2, z, x) * _U_SIGN[proj]  # along x: z, else x
    uv[:, 1] = np.where(proj // 2 == 1, z, y) * _V_SIGN[proj]  # along y: z, else y
    return uv


# per `proj` (+x, -x, +y, -y, +z, -z): the sign of u and of v
_U_SIGN = np.array([-1.0, 1.0, 1.0, 1.0, 1.0, -1.0])
_V_SIGN = np.array([-1.0, -1.0, 1.0, -1.0, -1.0, -1.0])


def prepare_parts(mesh: Mesh, origin=(0.0, 0.0, 0.0), scale: float = 1.0,
                  crease_deg: float = CREASE_DEG) -> list[Part]:
    """Split `mesh` into one Part per material id (ascending) with vertices shared by index
    except where a normal or UV has to differ. Faces of one material meeting at an edge at an
    angle below `crease_deg` share the edge's two vertices if they are projected along the same
    box axis; the normal of a vertex is the angle-weighted mean over its smooth group (a planar
    face's group is its plane: a flat normal). Deterministic: same mesh, same arrays. Results
    are memoized by content (the CLI exports the same blocks as glb and then as OBJ)."""
    return prepare_many([(mesh, origin)], scale, crease_deg)[0]


def prepare_many(meshes: list[tuple[Mesh, Any]], scale: float = 1.0,
                 crease_deg: float = CREASE_DEG) -> list[list[Part]]:
    """prepare_parts of each (mesh, origin), the same arrays; those not memoized are prepared
    together, a batch of blocks per numpy pass (one pass per block costs more in numpy's
    per-call overhead than in the arithmetic for blocks of a few thousand faces)."""
    keys = []
    for mesh, origin in meshes:
        h = hashlib.blake2b(digest_size=16)
        mesh.digest_update(h)
        keys.append((h.digest(), tuple(float(x) for x in np.asarray(origin, dtype=np.float64)),
                     float(scale), float(crease_deg)))
    out: list = [None] * len(meshes)
    with _PARTS_LOCK:
        for i, key in enumerate(keys):
            hit = _PARTS_CACHE.get(key)
            if hit is not None:
                _PARTS_CACHE.move_to_end(key)
                out[i] = hit
    todo = [i for i in range(len(meshes)) if out[i] is None]
    batch: list[int] = []
    faces = 0
    for n, i in enumerate(todo):
        batch.append(i)
        faces += len(meshes[i][0].faces)
        if faces >= _BATCH_FACES or n == len(todo) - 1:
            for j, parts in zip(batch, _prepare_batch([(meshes[j][0], keys[j][1]) for j in batch], scale, crease_deg)):
                out[j] = parts
            batch, faces = [], 0
    global _PARTS_CACHED_FACES
    with _PARTS_LOCK:
        for i in todo:
            for p in out[i]:  # shared through the memo: read-only
                for a in (p.positions, p.normals, p.uvs, p.indices, p.source):
                    a.flags.writeable = False
            if keys[i] not in _PARTS_CACHE:
                _PARTS_CACHE[keys[i]] = out[i]
                _PARTS_CACHED_FACES += len(meshes[i][0].faces)
            while _PARTS_CACHED_FACES > _PARTS_CACHE_FACES and len(_PARTS_CACHE) > 1:
                _, old = _PARTS_CACHE.popitem(last=False)
                _PARTS_CACHED_FACES -= sum(len(p.indices) for p in old)
    return out


_PARTS_CACHE: "OrderedDict[tuple, list[Part]]" = OrderedDict()
_PARTS_CACHE_FACES = 1_000_000  # bound on the memo: about 50 bytes per face, 50 MB at most
_PARTS_CACHED_FACES = 0
_PARTS_LOCK = threading.Lock()
# Blocks are prepared in batches of about this many faces: below it numpy's per-call overhead
# dominates, above it the arrays outgrow the CPU caches and every pass gets slower (measured on
# the benchmark's 100-block scene: 10k-face batches take 3/4 of the time of 100k-face ones).
_BATCH_FACES = 10_000


def clear_cache() -> None:
    """Forget the memoized preparations (benchmarks time a cold export)."""
    global _PARTS_CACHED_FACES
    with _PARTS_LOCK:
        _PARTS_CACHE.clear()
        _PARTS_CACHED_FACES = 0


def _edge_pairs(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two edge slots (3 * face + k: the edge from corner k to corner k + 1) of each edge
    that exactly two faces share, the lower slot first."""
    f = np.asarray(f, dtype=np.int64)
    a, b = f.ravel(), f[:, [1, 2, 0]].ravel()
    key = np.minimum(a, b) * (int(f.max()) + 1) + np.maximum(a, b)
    order = np.argsort(key)  # not stable (4x faster): a pair is put in slot order below
    ks = key[order]
    n = len(ks)
    eq = ks[1:] == ks[:-1]  # eq[i]: sorted edge i and i + 1 are the same edge
    two = eq.copy()  # ... and no third: neither i - 1 nor i + 2 is the same edge
    two[1:] &= ~eq[:-1]
    two[:-1] &= ~eq[1:]
    i, j = order[:n - 1][two], order[1:][two]
    return np.minimum(i, j), np.maximum(i, j)


def face_adjacency(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(pairs of faces sharing an edge (E, 2), that edge's two vertex ids (E, 2)), for edges
    that exactly two faces share (as trimesh.graph.face_adjacency; numpy only, so an export
    does not import trimesh)."""
    f = np.asarray(f, dtype=np.int64)
    i, j = _edge_pairs(f)
    e = np.sort(np.stack([f.ravel()[i], f[:, [1, 2, 0]].ravel()[i]], axis=1), axis=1)
    return np.stack([i // 3, j // 3], axis=1), e


def _length(a: np.ndarray) -> np.ndarray:
    """np.linalg.norm(a, axis=-1) of 3-vectors: the same sum in the same order, without the
    generic reduction over 3 items (4x slower)."""
    return np.sqrt(a[..., 0] * a[..., 0] + a[..., 1] * a[..., 1] + a[..., 2] * a[..., 2])


def _prepare_batch(items: list[tuple[Mesh, tuple]], scale: float, crease_deg: float) -> list[list[Part]]:
    """prepare_parts of several (mesh, origin) in one numpy pass: the blocks' vertices, faces
    and corners laid end to end (no edge joins two blocks), smooth groups numbered block by
    block, so each block's arrays come out as if it were prepared alone."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    nv = np.array([len(m.vertices) for m, _ in items], dtype=np.int64)
    nfs = np.array([len(m.faces) for m, _ in items], dtype=np.int64)
    v_at = np.cumsum(nv) - nv
    if not nfs.sum():
        return [[] for _ in items]
    v = np.concatenate([(m.vertices.astype(np.float64) - np.asarray(o, dtype=np.float64)) * scale for m, o in items])
    f = np.concatenate([m.faces.astype(np.int64) + o for (m, _), o in zip(items, v_at)])
    mats = np.concatenate([m.materials for m, _ in items]).astype(np.int64)
    nf = len(f)
    tri = v[f]  # (F, 3, 3)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    ln = _length(n)
    fn = n / np.where(ln > 0, ln, 1.0)[:, None]  # zero for degenerate faces
    axis = np.abs(fn).argmax(axis=1)
    proj = 2 * axis + (fn[np.arange(nf), axis] < 0)
    # corner angles weight the face normals (independent of how a surface is triangulated);
    # the edge into corner k is minus the edge out of corner k - 1
    e1 = np.roll(tri, -1, axis=1) - tri
    l1 = _length(e1)
    cosang = -np.einsum("fki,fki->fk", e1, np.roll(e1, 1, axis=1)) / np.maximum(l1 * np.roll(l1, 1, axis=1), 1e-300)
    ang = np.arccos(np.clip(cosang, -1.0, 1.0))  # (F, 3)
    # a smooth edge (same material, angle below the crease) joins the two faces' corners at
    # each of its ends; the corners' connected components are the smooth groups
    sa, sb = _edge_pairs(f)
    fa, fb = sa // 3, sb // 3
    smooth = ((np.einsum("ij,ij->i", fn[fa], fn[fb]) > np.cos(np.radians(crease_deg)))
              & (mats[fa] == mats[fb]) & (ln[fa] > 0) & (ln[fb] > 0))
    sa, sb = sa[smooth], sb[smooth]
    fv = f.ravel()

    def ends(s):  # the corners of edge slot s at its lower and its higher vertex id
        c0, c1 = s, s - s % 3 + (s + 1) % 3
        low = fv[c0] < fv[c1]
        return np.where(low, c0, c1), np.where(low, c1, c0)

    rows, cols = np.concatenate(ends(sa)), np.concatenate(ends(sb))
    # float64 CSR: what connected_components would convert any other graph to first
    graph = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(3 * nf, 3 * nf))
    ngroups, group = connected_components(graph, directed=False)  # labels in order of lowest corner
    w = (fn[:, None, :] * ang[:, :, None]).reshape(-1, 3)
    gn = np.stack([np.bincount(group, weights=w[:, k], minlength=ngroups) for k in range(3)], axis=1)
    gl = _length(gn)
    gn = np.where(gl[:, None] > 1e-12, gn / np.where(gl > 0, gl, 1.0)[:, None], np.array([0.0, 1.0, 0.0]))
    # a vertex per (smooth group, box axis): a UV seam splits a group but keeps its normal. A
    # group lies within one block and material and all its corners are at one vertex, so any
    # corner stands for it. Vertices are sorted by (block, material, group, axis) so that
    # each part is a contiguous run.
    face_part = np.repeat(np.arange(len(items)), nfs) * 256 + mats  # materials are uint8
    part_of = np.repeat(face_part, 3)
    corner_key = group * 6 + np.repeat(proj, 3)
    used = np.zeros(6 * ngroups, dtype=bool)
    used[corner_key] = True
    keys = np.flatnonzero(used)
    group_part = np.empty(ngroups, dtype=np.int64)
    group_part[group] = part_of
    keys = keys[np.argsort(group_part[keys // 6], kind="stable")]  # keys were ascending
    vertex_of = np.empty(6 * ngroups, dtype=np.int64)
    vertex_of[keys] = np.arange(len(keys))
    inverse = vertex_of[corner_key]
    rep = np.empty(len(keys), dtype=np.int64)
    rep[inverse] = np.arange(3 * nf)
    src_all = fv[rep]
    pos_all = v[src_all]
    normals_all = gn[keys // 6].astype(np.float32)
    uvs_all = box_uv(pos_all, keys % 6).astype(np.float32)
    pos_all = pos_all.astype(np.float32)
    upart = group_part[keys // 6]
    src_all -= v_at[upart // 256]  # the block mesh's own vertex index
    # each part's faces in face order (a stable sort: runs of a material are long), their
    # corners numbered from the part's first vertex
    by_part = np.argsort(face_part, kind="stable")
    pids, counts = np.unique(face_part, return_counts=True)
    lo, hi = np.searchsorted(upart, pids), np.searchsorted(upart, pids, side="right")
    indices = (inverse.reshape(-1, 3)[by_part] - np.repeat(lo, counts)[:, None]).astype(np.uint32)
    f_lo = np.cumsum(counts) - counts
    out: list[list[Part]] = [[] for _ in items]
    for k, pid in enumerate(pids.tolist()):
        a, b = lo[k], hi[k]
        out[pid // 256].append(Part(
            material=pid % 256, positions=pos_all[a:b], normals=normals_all[a:b], uvs=uvs_all[a:b],
            indices=indices[f_lo[k]:f_lo[k] + counts[k]], source=src_all[a:b]))
    return out


# -- glTF ------------------------------------------------------------------------------------

def _tree_order(blocks: list[ExportBlock]) -> list[int | None]:
    """Parent index of each block (None: a root). A parent that is not exported, or a link
    that would close a cycle, makes the block a root."""
    index = {b.key: i for i, b in enumerate(blocks) if b.key is not None}
    parent = [index.get(b.parent) if b.parent is not None else None for b in blocks]
    for i in range(len(blocks)):
        seen, j = {i}, parent[i]
        while j is not None:
            if j in seen:
                parent[i] = None
                break
            seen.add(j)
            j = parent[j]
    return parent


def meshes_to_glb_bytes(items: Iterable, scale: float = 1.0, crease_deg: float = CREASE_DEG) -> bytes:
    """A binary glTF 2.0 file of one node + mesh per item. `items`: ExportBlock, or
    (name, Mesh, extras) tuples (an `appearance` dict in the extras picks the wall colour).
    Positions are multiplied by `scale`. Empty meshes are skipped; no items gives an empty scene.

    The JSON is built as a plain dict: pygltflib's serializer drops None / empty values inside
    extras and costs more than the geometry for a 100-block scene."""
    blocks = [b for b in map(_as_block, items) if b.mesh is not None and len(b.mesh.faces)]
    parent = _tree_order(blocks)
    blob: list = []  # the BIN chunk's pieces, joined once
    size = 0
    buffer_views, accessors, materials, meshes, nodes = [], [], [], [], []
    mat_index: dict[str, int] = {}

    def accessor(arr: np.ndarray, ctype: int, typ: str, target: int, bounds: bool = False) -> int:
        nonlocal size
        pad = -size % 4
        if pad:
            blob.append(b"\0" * pad)
            size += pad
        data = np.ascontiguousarray(arr)
        buffer_views.append({"buffer": 0, "byteOffset": size, "byteLength": data.nbytes, "target": target})
        blob.append(data)
        size += data.nbytes
        acc = {"bufferView": len(buffer_views) - 1, "componentType": ctype, "count": int(arr.shape[0]), "type": typ}
        if bounds:
            acc["min"] = arr.min(axis=0).tolist()
            acc["max"] = arr.max(axis=0).tolist()
        accessors.append(acc)
        return len(accessors) - 1

    def material(mid: int, wall: str) -> int:
        key = material_key(mid, wall)
        if key not in mat_index:
            lk = look(mid, wall)
            m = {"name": key, "pbrMetallicRoughness": {
                "baseColorFactor": [float(c) for c in lk.rgba], "metallicFactor": float(lk.metallic),
                "roughnessFactor": float(lk.roughness)}}
            if lk.translucent:
                m.update(alphaMode="BLEND", doubleSided=True)
            materials.append(m)
            mat_index[key] = len(materials) - 1
        return mat_index[key]

    origins = [_origin(b) for b in blocks]
    block_parts = prepare_many([(b.mesh, o) for b, o in zip(blocks, origins)], scale, crease_deg)
    for i, b in enumerate(blocks):
        prims = []
        for part in block_parts[i]:
            a_pos = accessor(part.positions, 5126, "VEC3", 34962, bounds=True)
            a_nrm = accessor(part.normals, 5126, "VEC3", 34962)
            a_uv = accessor(part.uvs, 5126, "VEC2", 34962)
            a_idx = accessor(part.indices.reshape(-1), 5125, "SCALAR", 34963)
            prims.append({"attributes": {"POSITION": a_pos, "NORMAL": a_nrm, "TEXCOORD_0": a_uv},
                          "indices": a_idx, "material": material(part.material, b.wall), "mode": 4})
        meshes.append({"name": b.name, "primitives": prims})
        t = origins[i] if parent[i] is None else origins[i] - origins[parent[i]]
        node = {"name": b.name, "mesh": i, "translation": [float(x) for x in np.round(t * scale, 6)]}
        ex = _jsonable(dict(b.extras or {}))
        if ex:
            node["extras"] = ex
        nodes.append(node)
    for i, p in enumerate(parent):
        if p is not None:
            nodes[p].setdefault("children", []).append(i)

    scene: dict = {"name": GENERATOR, "extras": {"model_scale": float(scale), "units": "m"}}
    roots = [i for i, p in enumerate(parent) if p is None]
    if roots:
        scene["nodes"] = roots
    doc: dict = {"asset": {"version": "2.0", "generator": GENERATOR}, "scene": 0, "scenes": [scene]}
    for k, lst in (("nodes", nodes), ("meshes", meshes), ("materials", materials),
                   ("accessors", accessors), ("bufferViews", buffer_views)):
        if lst:
            doc[k] = lst
    if -size % 4:
        blob.append(b"\0" * (-size % 4))
        size += -size % 4
    if size:
        doc["buffers"] = [{"byteLength": size}]
    return _glb(doc, blob)


def _glb(doc: dict, blob: list) -> bytes:
    """GLB container: JSON chunk padded with spaces, BIN chunk (if any: `blob`, pieces of a
    length that is a multiple of 4) padded with zeros. Built with one join: the BIN chunk is
    most of the file."""
    js = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    js += b" " * (-len(js) % 4)
    size = sum(memoryview(b).nbytes for b in blob)
    out = [b"", struct.pack("<I4s", len(js), b"JSON"), js]
    if size:
        out += [struct.pack("<I4s", size, b"BIN\0"), *blob]
    out[0] = struct.pack("<4sII", b"glTF", 2, 12 + 8 + len(js) + (8 + size if size else 0))
    return b"".join(out)


def write_glb(engine, path) -> None:
    data = meshes_to_glb_bytes(block_items(engine), scale=float(engine.config.model_scale))
    write_atomic(path, data)


# -- OBJ -------------------------------------------------------------------------------------

def _mtl_text(keys: list[tuple[str, int, str]]) -> str:
    """Classic Phong values (Ka/Kd/Ks/Ns/d/illum) for any reader, and the PBR extension
    (Pr roughness, Pm metallic) that Blender's importer prefers, from the glb's palette."""
    out = [f"# {GENERATOR} materials (PBR: Pr roughness, Pm metallic; d opacity)", ""]
    for key, mid, wall in keys:
        lk = look(mid, wall)
        r, gr, b, a = lk.rgba
        ks = 0.04 + 0.5 * lk.metallic
        out += [f"newmtl {key}", f"Ka {r * 0.2:.4f} {gr * 0.2:.4f} {b * 0.2:.4f}", f"Kd {r:.4f} {gr:.4f} {b:.4f}",
                f"Ks {ks:.4f} {ks:.4f} {ks:.4f}", f"Ns {max(1.0, (1.0 - lk.roughness) * 200):.1f}",
                f"Pr {lk.roughness:.4f}", f"Pm {lk.metallic:.4f}", f"d {a:.4f}"]
        if lk.translucent:
            out.append("Ni 1.4500")  # glass: refraction index for readers that render transmission
        out += ["illum 2", ""]
    return "\n".join(out)


# OBJ text is built with numpy, not Python's %: a 100-block scene has ~3.5M numbers and %
# costs ~100 ns each. Each kind of line is a fixed-width byte matrix, one row a line, whose
# unused places (leading zeros, a '+' sign) are NUL bytes; the text is its bytes without NULs.

def _chunk_table(pad: bool, zero: str) -> np.ndarray:
    """ASCII of 0..999 as (1000, 3) uint8: zero-padded ('007') or NUL-padded, 0 as `zero`."""
    txt = [b"%03d" % i if pad else (b"%3d" % i).replace(b" ", b"\0") for i in range(1000)]
    txt[0] = txt[0] if pad else zero.encode().rjust(3, b"\0")
    return np.frombuffer(b"".join(txt), dtype=np.uint8).reshape(1000, 3)


# rows [0, 1000): a chunk with no digit before it; [1000, 2000): one with digits before it
_CHUNK_FIRST = np.concatenate([_chunk_table(False, ""), _chunk_table(True, "")])
_CHUNK_LAST = np.concatenate([_chunk_table(False, "0"), _chunk_table(True, "")])  # 0 prints "0"
_PAD3 = _chunk_table(True, "")


def _int_field(x: np.ndarray) -> np.ndarray:
    """'%d' of non-negative ints (N,): (N, w) ASCII, NUL-padded on the left; three digits at a
    time by table lookup."""
    x = np.asarray(x, dtype=np.int64)
    chunks = max(1, (len(str(int(x.max()))) + 2) // 3) if len(x) else 1
    out = np.empty((len(x), 3 * chunks), dtype=np.uint8)
    for k in range(chunks):
        unit = 10 ** (3 * (chunks - 1 - k))
        c = x // unit if unit > 1 else x
        if k:  # below the first chunk: zero-padded where a digit comes before it
            c = c % 1000 + (x >= 1000 * unit) * 1000
        out[:, 3 * k:3 * k + 3] = (_CHUNK_LAST if k == chunks - 1 else _CHUNK_FIRST).take(c, axis=0)
    return out


def _fixed_field(x: np.ndarray) -> np.ndarray:
    """'%.6f' of floats (N,): sign (NUL if none), whole part, '.', six decimals. Rounded from
    |x| * 1e6, so a value a hair off a half micro-unit may end one unit away from Python's
    correctly rounded digit (1e-6 m: far below any meaning). Like '%.6f', -0.0 and tiny
    negatives print '-0.000000'."""
    x = np.asarray(x, dtype=np.float64)
    micro = np.rint(np.abs(x) * 1e6).astype(np.int64)
    whole = micro // 1_000_000
    frac = micro - whole * 1_000_000
    high = frac // 1000
    w = _int_field(whole)
    out = np.empty((len(x), w.shape[1] + 8), dtype=np.uint8)
    out[:, 0] = np.where(np.signbit(x), 45, 0)  # '-'
    out[:, 1:-7] = w
    out[:, -7] = 46  # '.'
    out[:, -6:-3] = _PAD3.take(high, axis=0)
    out[:, -3:] = _PAD3.take(frac - high * 1000, axis=0)
    return out


def _lines(n: int, fields: list) -> np.ndarray:
    """`n` lines, each the concatenation of `fields` (bytes literals, or (n, w) uint8 arrays as
    above), as an (n, width) matrix; `_text` of a run of its rows gives their text."""
    widths = [len(f) if isinstance(f, bytes) else f.shape[1] for f in fields]
    mat = np.empty((n, sum(widths)), dtype=np.uint8)
    c = 0
    for f, w in zip(fields, widths):
        mat[:, c:c + w] = np.frombuffer(f, dtype=np.uint8) if isinstance(f, bytes) else f
        c += w
    return mat


def _text(rows: np.ndarray) -> bytes:
    return rows.tobytes().translate(None, b"\0")


def _dense_ids(key: np.ndarray) -> np.ndarray:
    """np.unique(key, return_inverse=True)[1] for int64 keys: 0, 1, ... in key order (half the
    time of np.unique, which makes passes this does not need)."""
    order = np.argsort(key)  # ties in any order: the ids depend on the sorted keys only
    ks = key[order]
    new = np.empty(len(key), dtype=bool)
    new[:1] = True
    np.not_equal(ks[1:], ks[:-1], out=new[1:])
    ids = np.empty(len(key), dtype=np.int64)
    ids[order] = np.cumsum(new) - 1
    return ids


def _unique_rows(a: np.ndarray, block: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distinct rows of a float32 array within each block (`block`: non-decreasing block index
    of each row), numbered in order of first use (so block by block), and the number of each
    row's copy, and the count of distinct rows per block: planar walls repeat one normal at
    every vertex, so `vn` lines shrink to a few per block."""
    a = np.ascontiguousarray(a, dtype=np.float32)
    nb = int(block[-1]) + 1 if len(block) else 0
    if not len(a):
        return a, np.zeros(0, dtype=np.int64), np.zeros(nb, dtype=np.int64)
    # dense ids of equal (block, row) pairs, one 32-bit column at a time: each step's id and
    # column fit one int64 key (np.unique of int64 is far faster than of rows)
    ids = np.asarray(block, dtype=np.int64)
    for col in a.view(np.uint32).T:
        ids = _dense_ids((ids << 32) | col)
    first = np.full(int(ids.max()) + 1, len(a), dtype=np.int64)
    np.minimum.at(first, ids, np.arange(len(a)))  # each distinct row's first use
    by_use = np.argsort(first)  # number them in order of first use (all different: any sort)
    rank = np.empty_like(by_use)
    rank[by_use] = np.arange(len(by_use))
    return a[first[by_use]], rank[ids], np.bincount(block[first], minlength=nb)


def _obj_bytes(items: Iterable, scale: float, mtllib: str, crease_deg: float) -> tuple[bytes, str]:
    """meshes_to_obj_text's OBJ as UTF-8 bytes (write_obj writes them as they are), and the MTL."""
    head = f"# {GENERATOR} model, real-world metres, Y up (model scale {scale:g})\nmtllib {mtllib}\n"
    blocks = [b for b in map(_as_block, items) if b.mesh is not None and len(b.mesh.faces)]
    blocks = list(zip(blocks, prepare_many([(b.mesh, _origin(b)) for b in blocks], scale, crease_deg)))
    keys: dict[str, tuple[str, int, str]] = {}
    for b, parts in blocks:
        for part in parts:
            key = material_key(part.material, b.wall)
            keys.setdefault(key, (key, part.material, b.wall))
    out = [head.encode("utf-8")]
    base = [0, 0, 0]  # v, vt, vn lines so far
    chunk: list = []
    faces = 0
    for n, bp in enumerate(blocks):  # a few blocks at a time, as for their preparation
        chunk.append(bp)
        faces += len(bp[0].mesh.faces)
        if faces >= _BATCH_FACES or n == len(blocks) - 1:
            out += _obj_lines(chunk, scale, base)
            chunk, faces = [], 0
    return b"".join(out), _mtl_text(list(keys.values()))


def _obj_lines(blocks: list, scale: float, base: list[int]) -> list[bytes]:
    """The OBJ text of some (ExportBlock, parts), in pieces: v per block mesh vertex, vt / vn
    per distinct part UV / normal within a block, f per part triangle; indices 1-based over
    the file, after the `base` = [v, vt, vn] lines before these blocks (updated)."""
    parts = [p for _, ps in blocks for p in ps]
    nv = np.array([len(b.mesh.vertices) for b, _ in blocks])
    npv = np.array([sum(len(p.positions) for p in ps) for _, ps in blocks])
    blk = np.repeat(np.arange(len(blocks)), npv)
    uvs = np.concatenate([p.uvs for p in parts]) * np.array([1.0, -1.0], dtype=np.float32)  # OBJ's v runs up
    normals = np.concatenate([p.normals for p in parts])
    pos = np.concatenate([b.mesh.vertices for b, _ in blocks]).astype(np.float64) * scale
    v_txt = _lines(len(pos), [b"v ", _fixed_field(pos[:, 0]), b" ", _fixed_field(pos[:, 1]), b" ",
                              _fixed_field(pos[:, 2]), b"\n"])
    vt, ti, nt = _unique_rows(uvs, blk)
    t_txt = _lines(len(vt), [b"vt ", _fixed_field(vt[:, 0]), b" ", _fixed_field(vt[:, 1]), b"\n"])
    vn, ni, nn = _unique_rows(normals, blk)
    n_txt = _lines(len(vn), [b"vn ", _fixed_field(vn[:, 0]), b" ", _fixed_field(vn[:, 1]), b" ",
                             _fixed_field(vn[:, 2]), b"\n"])
    src = np.concatenate([p.source for p in parts]) + np.repeat(np.cumsum(nv) - nv, npv)
    # a part vertex is one " v/vt/vn" corner: print each once, then gather them into faces
    corner = _lines(len(src), [b" ", _int_field(src + base[0] + 1), b"/", _int_field(ti + base[1] + 1), b"/",
                               _int_field(ni + base[2] + 1)])
    pv_at = np.cumsum([0] + [len(p.positions) for p in parts])
    tri = np.concatenate([p.indices.astype(np.int64) + o for p, o in zip(parts, pv_at)])
    f_txt = _lines(len(tri), [b"f", corner.take(tri.ravel(), axis=0).reshape(len(tri), -1), b"\n"])
    v_row, t_row, n_row = (np.cumsum([0, *c]) for c in (nv, nt, nn))
    out = []
    fi = 0
    for i, (b, ps) in enumerate(blocks):
        out += [f"o {b.name}\ng {b.name}\n".encode("utf-8"), _text(v_txt[v_row[i]:v_row[i + 1]]),
                _text(t_txt[t_row[i]:t_row[i + 1]]), _text(n_txt[n_row[i]:n_row[i + 1]])]
        for part in ps:
            out += [f"usemtl {material_key(part.material, b.wall)}\n".encode("utf-8"),
                    _text(f_txt[fi:fi + len(part.indices)])]
            fi += len(part.indices)
    base[0] += len(pos)
    base[1] += len(vt)
    base[2] += len(vn)
    return out


def meshes_to_obj_text(items: Iterable, scale: float = 1.0, mtllib: str = "model.mtl",
                       crease_deg: float = CREASE_DEG) -> tuple[str, str]:
    """(obj text, mtl text): `o` and `g` per block; world positions (OBJ has no node transforms)
    shared per block as in the block's mesh; the glb's normals and UVs as distinct `vn` / `vt`
    per block; `usemtl` per material part; faces `f v/vt/vn`, 1-based."""
    obj, mtl = _obj_bytes(items, scale, mtllib, crease_deg)
    return obj.decode("utf-8"), mtl


def write_obj(engine, path) -> None:
    """`path` (model.obj) and the .mtl beside it (same stem)."""
    path = os.fspath(path)
    stem = os.path.splitext(os.path.basename(path))[0]
    mtl_name = stem + ".mtl"
    obj, mtl = _obj_bytes(block_items(engine, extras=False), float(engine.config.model_scale), mtl_name, CREASE_DEG)
    write_atomic(os.path.join(os.path.dirname(os.path.abspath(path)), mtl_name), mtl.encode("utf-8"))
    write_atomic(path, obj)
