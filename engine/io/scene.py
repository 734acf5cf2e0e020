"""Scene files (`.bsscene`): the whole world (strokes, blocks, hierarchy, appearance) in msgpack.

Written atomically (temp file, fsync, rename). Arrays are packed as [dtype, shape, bytes] and
decoded with an allow-list of dtypes; nothing but plain msgpack types is ever constructed.
A loaded world has the entity ids it was saved with (`_entities_at`); an id out of reach gets a
new one, and references to it are remapped.
Loading checks the document against engine/io/schemas.py's SceneDoc (types, ranges, sizes), every
array's shape, dtype and values, and every reference, before building anything.
"""
from __future__ import annotations

import math
import os
from typing import Any

import esper
import msgpack
import msgspec
import numpy as np

from buildingsketch.engine.io import schemas
from buildingsketch.components import Appearance, Hierarchy, Opening, Openings, Primitive, Rejection, Stroke, Transform
from buildingsketch.engine.io.atomic import checked_size, write_atomic
from buildingsketch.engine.mesh import MATERIALS, Mesh

FORMAT = "buildingsketch-scene"
VERSION = (1, 0)
MAX_SCENE = 512 << 20
_DTYPES = {"<f4", "<f8", "<i4", "|u1", "<i8"}


class SceneError(ValueError):
    pass


def _arr(a: np.ndarray) -> list:
    a = np.ascontiguousarray(a)
    return [a.dtype.str, list(a.shape), a.tobytes()]


def _unarr(v: Any, what: str, ndim: int = 0, width: int | None = None, kind: str = "") -> np.ndarray:
    """A packed array, checked: allowed dtype, size matching its shape, and where given the
    number of dimensions, the last one's width, the kind ("f" float, "i" integer) and, for
    floats, finite values."""
    if not (isinstance(v, (list, tuple)) and len(v) == 3 and v[0] in _DTYPES and isinstance(v[2], bytes)
            and isinstance(v[1], (list, tuple)) and all(isinstance(x, int) and x >= 0 for x in v[1])):
        raise SceneError(f"{what}: not an array")
    dt = np.dtype(v[0])
    shape = tuple(v[1])
    if math.prod(shape) * dt.itemsize != len(v[2]):  # Python ints: no overflow on hostile shapes
        raise SceneError(f"{what}: array size does not match its shape")
    if ndim and (len(shape) != ndim or width is not None and shape[-1] != width):
        want = f"(N, {width})" if ndim == 2 else "(N,)"
        raise SceneError(f"{what}: array of shape {list(shape)}, expected {want}")
    if kind and dt.kind not in (("f",) if kind == "f" else ("i", "u")):
        raise SceneError(f"{what}: array of {dt.name}, expected {'floats' if kind == 'f' else 'integers'}")
    a = np.frombuffer(v[2], dtype=dt).reshape(shape).copy()
    if dt.kind == "f" and not np.isfinite(a).all():
        raise SceneError(f"{what}: NaN or infinite values")
    return a


def _mesh(d: dict, what: str) -> Mesh:
    v = _unarr(d["vertices"], f"{what} vertices", 2, 3, "f")
    f = _unarr(d["faces"], f"{what} faces", 2, 3, "i")
    m = _unarr(d["materials"], f"{what} materials", 1, None, "i")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise SceneError(f"{what}: face indices outside its {len(v)} vertices")
    if len(m) != len(f):
        raise SceneError(f"{what}: {len(m)} material ids for {len(f)} faces")
    if m.size and (m.min() < 0 or m.max() >= len(MATERIALS)):
        raise SceneError(f"{what}: material id outside 0-{len(MATERIALS) - 1}")
    return Mesh(v, f, m)


def _check_references(doc: dict) -> None:
    """Ids unique, parents and trees are blocks, and no block is its own ancestor (the
    hierarchy walks parents; a cycle would never end)."""
    stroke_ids = [d["id"] for d in doc.get("strokes", [])]
    block_ids = [d["id"] for d in doc.get("blocks", [])]
    if len(set(stroke_ids) | set(block_ids)) != len(stroke_ids) + len(block_ids):
        raise SceneError("two strokes or blocks share an id")
    parent = {d["id"]: d["parent"] for d in doc.get("blocks", [])}
    for d in doc.get("blocks", []):
        if d["parent"] is not None and d["parent"] not in parent:
            raise SceneError(f"block {d['id']}: parent {d['parent']} is not a block")
        if d["tree"] not in parent and d["tree"] != 0:
            raise SceneError(f"block {d['id']}: tree {d['tree']} is not a block")
    for b in parent:
        seen, p = {b}, parent[b]
        while p is not None:
            if p in seen:
                raise SceneError(f"block {b}: its parents form a cycle")
            seen.add(p)
            p = parent[p]


def scene_bytes(engine) -> bytes:
    s = engine.session
    strokes = []
    for e, st in engine.strokes(states=("done", "consumed")):
        strokes.append({"id": e, "order": st.order, "state": st.state, "hand": st.hand, "closed": st.closed,
                        "points": _arr(st.points), "raw": _arr(st.raw), "times": _arr(st.times),
                        "rejected": bool(st.rejected)})
    blocks = []
    with engine.active():
        for e in s.blocks:
            p = esper.component_for_entity(e, Primitive)
            tr = esper.component_for_entity(e, Transform)
            hi = esper.component_for_entity(e, Hierarchy)
            blocks.append({
                "id": e, "type": p.block_type, "alive": p.alive, "params": p.params,
                "vertices": _arr(p.mesh.vertices), "faces": _arr(p.mesh.faces), "materials": _arr(p.mesh.materials),
                "footprint": _arr(np.asarray(p.footprint, dtype=np.float64)), "base_y": float(p.base_y),
                "top_y": float(p.top_y), "confidence": float(p.confidence), "strokes": list(p.stroke_ids),
                "appearance": p.appearance.as_dict(), "timings_ms": dict(p.timings_ms),
                "translation": list(tr.translation), "yaw": float(tr.yaw), "parent": hi.parent, "tree": hi.tree,
                "entry": int(p.entry), "attached_to": hi.attached_to})
            cut = esper.try_component(e, Openings)
            if cut is not None and cut.items:  # written only when there are some: older readers ignore the key
                blocks[-1]["openings"] = [o.as_dict() for o in cut.items]
    doc = {"format": FORMAT, "version": list(VERSION), "config": engine.config.to_dict(),
           "appearance": s.appearance.as_dict(), "pending": list(s.pending_strokes),
           "entry_counter": s.entry_counter, "strokes": strokes, "blocks": blocks,
           "rejected": [{"entry": r.entry, "reason": r.reason, "strokes": list(r.stroke_ids), "kind": r.kind}
                        for r in s.rejected]}
    return msgpack.packb(doc, use_bin_type=True)


def save_scene(engine, path) -> None:
    write_atomic(path, scene_bytes(engine))


def load_scene(path, registry=None, recognizer=None):
    """A new Engine holding the saved world."""
    from buildingsketch.engine.config import Config

    path = os.fspath(path)
    checked_size(path, MAX_SCENE, "scene files", SceneError)
    try:
        with open(path, "rb") as f:
            doc = msgpack.unpackb(f.read(), raw=False, strict_map_key=True, max_ext_len=0)
    except OSError as e:
        raise SceneError(f"{path}: cannot read ({e.strerror})") from None
    except (msgpack.ExtraData, msgpack.FormatError, msgpack.StackError, ValueError, TypeError) as e:
        detail = " ".join(str(e).split())[:80]
        raise SceneError(f"{path}: not a scene file ({type(e).__name__}{': ' + detail if detail else ''})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise SceneError(f"{path}: not a buildingsketch scene")
    version = doc.get("version")
    if (not isinstance(version, list) or len(version) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in version)):
        raise SceneError(f"{path}: scene has no valid format version (got {_short(version)})")
    if version[0] > VERSION[0]:
        raise SceneError(f"{path}: scene format {version[0]}.{version[1]} is newer than this engine reads "
                         f"({VERSION[0]}.x); upgrade buildingsketch")
    try:
        msgspec.convert(doc, schemas.SceneDoc, strict=True)
    except msgspec.ValidationError as e:
        raise SceneError(f"{path}: {schemas.problem(e)}") from None
    try:
        config = Config.from_dict(schemas.validate_config(doc.get("config")))
    except msgspec.ValidationError as e:
        raise SceneError(f"{path}: {schemas.problem(e, 'config')}") from None
    try:
        _check_references(doc)
        return _build(doc, config, registry, recognizer)
    except SceneError as e:
        raise SceneError(f"{path}: {e}") from None
    except (KeyError, TypeError, ValueError, IndexError) as e:  # a check missing above: still one line
        raise SceneError(f"{path}: malformed scene ({type(e).__name__}: {e})") from None


def _short(v: Any) -> str:
    r = repr(v)
    return r if len(r) <= 40 else r[:37] + "..."


def _build(doc: dict, config, registry, recognizer):
    from buildingsketch.engine.world import Engine

    eng = Engine(config, registry=registry, recognizer=recognizer)
    try:
        _fill(eng, doc)
    except BaseException:
        eng.close()  # its worker thread must not outlive a file that failed half way
        raise
    return eng


MAX_ID_GAP = 200_000  # ids skipped to give a loaded entity its saved id; beyond, a new id


def _entities_at(saved: list[int]) -> dict[int, int]:
    """An entity for each saved id, created in ascending id order and, while the world's counter
    is not past it, with that very id (the ids between are created and deleted at once): so a
    loaded world has the ids it was saved with, and what names blocks by id (report.json, export
    node names, a stairs block's `attached_to` in its params) stays right. Only a world already
    past an id (or a gap over MAX_ID_GAP) gets a new one, mapped."""
    out: dict[int, int] = {}
    for want in sorted(set(saved)):
        e = esper.create_entity()
        while e < want and want - e <= MAX_ID_GAP:
            esper.delete_entity(e, immediate=True)
            e = esper.create_entity()
        out[want] = e
    return out


def _fill(eng, doc: dict) -> None:
    s = eng.session
    with eng.active():
        at = _entities_at([int(d["id"]) for d in doc.get("strokes", [])] + [int(d["id"]) for d in doc.get("blocks", [])])
        ids: dict[int, int] = {}  # saved stroke id -> entity
        bids: dict[int, int] = {}  # saved block id -> entity (kept apart: a block is never a stroke)
        for d in sorted(doc.get("strokes", []), key=lambda d: d["order"]):
            what = f"stroke {d['id']}"
            points = _unarr(d["points"], f"{what} points", 2, 3, "f")
            times = _unarr(d["times"], f"{what} times", 1, None, "f")
            if len(times) != len(points):
                raise SceneError(f"{what}: {len(points)} points but {len(times)} times")
            st = Stroke(points, times, hand=str(d["hand"]), state=str(d["state"]),
                        raw=_unarr(d["raw"], f"{what} raw points", 2, 3, "f"), closed=bool(d["closed"]),
                        order=int(d["order"]), rejected=bool(d.get("rejected", False)))
            ids[int(d["id"])] = e = at[int(d["id"])]
            esper.add_component(e, st)
            s.stroke_counter = max(s.stroke_counter, st.order)
        for d in doc.get("blocks", []):
            mesh = _mesh(d, f"block {d['id']} mesh")
            p = Primitive(block_type=str(d["type"]), params=d["params"], mesh=mesh,
                          footprint=_unarr(d["footprint"], f"block {d['id']} footprint", 2, 2, "f"),
                          base_y=float(d["base_y"]),
                          top_y=float(d["top_y"]), confidence=float(d["confidence"]),
                          stroke_ids=tuple(ids[i] for i in d["strokes"] if i in ids),
                          appearance=Appearance(**d["appearance"]), timings_ms=dict(d["timings_ms"]),
                          alive=bool(d["alive"]), entry=int(d.get("entry", 0)))
            tr = Transform(tuple(float(x) for x in d["translation"]), float(d["yaw"]))
            cut = Openings([Opening(int(o["face"]), str(o["kind"]), str(o["shape"]),
                                    [[float(u), float(v)] for u, v in o["outline"]], str(o.get("source", "sketch")),
                                    int(o.get("entry", 0)), [[int(f), str(k)] for f, k in o.get("replaces", [])])
                               for o in d.get("openings", [])])
            bids[int(d["id"])] = e = at[int(d["id"])]
            for c in (p, tr, Hierarchy(), cut):
                esper.add_component(e, c)
            s.blocks.append(e)
        for d in doc.get("blocks", []):
            hi = esper.component_for_entity(bids[int(d["id"])], Hierarchy)
            hi.parent = bids.get(d["parent"]) if d["parent"] is not None else None
            hi.tree = bids.get(int(d["tree"]), 0)
            hi.attached_to = bids.get(d.get("attached_to")) if d.get("attached_to") is not None else None
        for e in s.blocks:
            hi = esper.component_for_entity(e, Hierarchy)
            if hi.parent is not None:
                esper.component_for_entity(hi.parent, Hierarchy).children.append(e)
        for e in s.blocks:
            if esper.component_for_entity(e, Primitive).alive:
                eng.events.emit("block_generated", e)  # widgets attach to loaded blocks
        s.pending_strokes = [ids[i] for i in doc.get("pending", []) if i in ids]
        s.appearance = Appearance(**doc.get("appearance", {}))
        s.entry_counter = int(doc.get("entry_counter", 0))
        s.rejected = [Rejection(int(r["entry"]), str(r["reason"]), tuple(ids[i] for i in r["strokes"] if i in ids),
                                str(r.get("kind", "rejected"))) for r in doc.get("rejected", [])]
        # the hierarchy system renews support and floating flags from contact on the next frame
        s.dirty_blocks.extend(s.blocks)
