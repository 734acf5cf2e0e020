"""Scene files (`.bsscene`): the whole world (strokes, blocks, hierarchy, appearance) in msgpack.

Written atomically (temp file, fsync, rename). Arrays are packed as [dtype, shape, bytes] and
decoded with an allow-list of dtypes; nothing but plain msgpack types is ever constructed.
Entity ids are renumbered on load (esper assigns them); references are remapped.
"""
from __future__ import annotations

import os
from typing import Any

import esper
import msgpack
import numpy as np

from buildingsketch.components import Appearance, Hierarchy, Primitive, Rejection, Stroke, Transform
from buildingsketch.engine.atomic import checked_size, write_atomic
from buildingsketch.engine.mesh import Mesh

FORMAT = "buildingsketch-scene"
VERSION = (1, 0)
MAX_SCENE = 512 << 20
_DTYPES = {"<f4", "<f8", "<i4", "|u1", "<i8"}


class SceneError(ValueError):
    pass


def _arr(a: np.ndarray) -> list:
    a = np.ascontiguousarray(a)
    return [a.dtype.str, list(a.shape), a.tobytes()]


def _unarr(v: Any, what: str) -> np.ndarray:
    if not (isinstance(v, list) and len(v) == 3 and v[0] in _DTYPES and isinstance(v[2], bytes)):
        raise SceneError(f"{what}: not an array")
    dt = np.dtype(v[0])
    shape = tuple(int(x) for x in v[1])
    if int(np.prod(shape)) * dt.itemsize != len(v[2]):
        raise SceneError(f"{what}: array size does not match its shape")
    return np.frombuffer(v[2], dtype=dt).reshape(shape).copy()


def scene_bytes(engine) -> bytes:
    s = engine.session
    strokes = []
    for e, st in engine.strokes(states=("done", "consumed")):
        strokes.append({"id": e, "order": st.order, "state": st.state, "hand": st.hand, "closed": st.closed,
                        "points": _arr(st.points), "raw": _arr(st.raw), "times": _arr(st.times)})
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
                "translation": list(tr.translation), "yaw": float(tr.yaw), "parent": hi.parent, "tree": hi.tree})
    doc = {"format": FORMAT, "version": list(VERSION), "config": engine.config.to_dict(),
           "appearance": s.appearance.as_dict(), "pending": list(s.pending_strokes),
           "entry_counter": s.entry_counter, "strokes": strokes, "blocks": blocks,
           "rejected": [{"entry": r.entry, "reason": r.reason, "strokes": list(r.stroke_ids)} for r in s.rejected]}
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
        raise SceneError(f"{path}: not a scene file ({type(e).__name__})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise SceneError(f"{path}: not a buildingsketch scene")
    if not isinstance(doc.get("version"), list) or doc["version"][0] > VERSION[0]:
        raise SceneError(f"{path}: scene format {doc.get('version')} is newer than this engine reads")
    try:
        return _build(doc, Config.from_dict(doc.get("config")), registry, recognizer)
    except SceneError as e:
        raise SceneError(f"{path}: {e}") from None
    except (KeyError, TypeError, ValueError, IndexError) as e:
        raise SceneError(f"{path}: malformed scene ({type(e).__name__}: {e})") from None


def _build(doc: dict, config, registry, recognizer):
    from buildingsketch.engine.world import Engine

    eng = Engine(config, registry=registry, recognizer=recognizer)
    s = eng.session
    ids: dict[int, int] = {}
    with eng.active():
        for d in sorted(doc["strokes"], key=lambda d: d["order"]):
            st = Stroke(_unarr(d["points"], "stroke"), _unarr(d["times"], "stroke"), hand=str(d["hand"]),
                        state=str(d["state"]), raw=_unarr(d["raw"], "stroke"), closed=bool(d["closed"]),
                        order=int(d["order"]))
            ids[int(d["id"])] = esper.create_entity(st)
            s.stroke_counter = max(s.stroke_counter, st.order)
        for d in doc["blocks"]:
            mesh = Mesh(_unarr(d["vertices"], "mesh"), _unarr(d["faces"], "mesh"), _unarr(d["materials"], "mesh"))
            p = Primitive(block_type=str(d["type"]), params=d["params"], mesh=mesh,
                          footprint=_unarr(d["footprint"], "footprint"), base_y=float(d["base_y"]),
                          top_y=float(d["top_y"]), confidence=float(d["confidence"]),
                          stroke_ids=tuple(ids[i] for i in d["strokes"] if i in ids),
                          appearance=Appearance(**d["appearance"]), timings_ms=dict(d["timings_ms"]),
                          alive=bool(d["alive"]))
            tr = Transform(tuple(float(x) for x in d["translation"]), float(d["yaw"]))
            e = esper.create_entity(p, tr, Hierarchy())
            ids[int(d["id"])] = e
            s.blocks.append(e)
        for d in doc["blocks"]:
            hi = esper.component_for_entity(ids[int(d["id"])], Hierarchy)
            hi.parent = ids.get(d["parent"]) if d["parent"] is not None else None
            hi.tree = ids.get(int(d["tree"]), 0)
        for e in s.blocks:
            hi = esper.component_for_entity(e, Hierarchy)
            if hi.parent is not None:
                esper.component_for_entity(hi.parent, Hierarchy).children.append(e)
        for e in s.blocks:
            if esper.component_for_entity(e, Primitive).alive:
                eng.events.emit("block_generated", e)  # widgets attach to loaded blocks
        s.pending_strokes = [ids[i] for i in doc["pending"] if i in ids]
        s.appearance = Appearance(**doc["appearance"])
        s.entry_counter = int(doc["entry_counter"])
        s.rejected = [Rejection(int(r["entry"]), str(r["reason"]), tuple(ids[i] for i in r["strokes"] if i in ids))
                      for r in doc["rejected"]]
        s.redraw.extend(s.blocks)
    return eng
