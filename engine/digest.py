"""The machine-independent world summary behind `Engine.digest()` (interfaces.md).

Everything numeric is quantized to 1 mm (workspace metres) or 1 mrad before hashing, so a result
that differs only in the last float bits on another CPU hashes the same. Entities are named by
their position in creation order, so a reloaded scene with other entity ids hashes the same.
"""
from __future__ import annotations

import re
from typing import Any

import esper
import numpy as np

from buildingsketch.components import Hierarchy, Openings, Primitive, Stroke, Transform

QUANTUM = 1e-3  # 1 mm at workspace scale; also 1 mrad for angles and 0.001 for ratios
_NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def q(x) -> Any:
    """Round a number (or nested lists/dicts/arrays of numbers) to integer multiples of QUANTUM."""
    if isinstance(x, bool) or x is None or isinstance(x, str):
        return x
    if isinstance(x, (int, np.integer)):
        return int(x) if -(1 << 63) <= int(x) < (1 << 63) else str(int(x))  # msgpack ints are 64-bit
    if isinstance(x, (float, np.floating)):
        v = float(x)
        if not np.isfinite(v) or abs(v) >= 1e15:  # beyond any workspace: exact text, not a 64-bit int
            return repr(v)
        return int(round(v / QUANTUM)) or 0  # or 0: -0 and 0 are one value
    if isinstance(x, np.ndarray):
        return q(x.tolist())
    if isinstance(x, dict):
        return [[str(k), q(v)] for k, v in sorted(x.items(), key=lambda kv: str(kv[0]))]
    if isinstance(x, (list, tuple)):
        return [q(v) for v in x]
    return str(type(x).__name__)


def reason_shape(reason: str) -> str:
    """A rejection reason without its numbers ("best: dome 0.41" -> "best: dome #"): the words
    say why, the scores may differ in the last digit between machines."""
    return _NUMBER.sub("#", reason)


def world_summary(engine) -> list:
    """Plain data describing the world (call inside `engine.active()`)."""
    s = engine.session
    index = {e: i for i, e in enumerate(s.blocks)}
    blocks = []
    for e in s.blocks:
        p = esper.component_for_entity(e, Primitive)
        hi = esper.component_for_entity(e, Hierarchy)
        tr = esper.component_for_entity(e, Transform)
        mats = np.bincount(p.mesh.materials, minlength=1).tolist() if p.mesh.triangle_count else []
        blocks.append([
            p.block_type, int(getattr(p, "entry", 0)), bool(p.alive), len(p.stroke_ids),
            index.get(hi.parent), sorted(index.get(c, -1) for c in hi.children), index.get(hi.tree, -1),
            q(p.params), q(p.footprint), q(p.base_y), q(p.top_y), q(list(tr.translation)), q(tr.yaw),
            p.appearance.as_dict()["window"], p.appearance.as_dict()["wall"], q(p.appearance.floor_height),
            p.mesh.triangle_count, mats, q(p.mesh.bbox()),
        ])
        cut = esper.try_component(e, Openings)
        if cut is not None and cut.items:  # only then: worlds without openings hash as before
            blocks[-1].append([[o.face, o.kind, o.shape, o.source, o.entry, q(o.outline), o.replaces] for o in cut.items])
    states: dict[str, int] = {}
    for _e, st in esper.get_component(Stroke):
        if st.state in ("drawing", "done", "consumed"):
            states[st.state] = states.get(st.state, 0) + 1
    rejected = [[r.entry, len(r.stroke_ids), reason_shape(r.reason)] for r in s.rejected]
    return ["buildingsketch-digest-1", blocks, sorted(states.items()), rejected]
