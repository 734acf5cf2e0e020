"""report.json (interfaces.md): what a replay or sketch run produced."""
from __future__ import annotations

import json

import esper
import numpy as np

from buildingsketch.components import Hierarchy, Transform
from buildingsketch.engine.atomic import write_atomic
from buildingsketch.engine.placement import placed_footprint, placed_levels, placed_mesh


def _ccw(fp: np.ndarray) -> np.ndarray:
    """Counter-clockwise seen from above (Y up): in (x, z) that is a negative shoelace area."""
    if len(fp) < 3:
        return fp
    x, z = fp[:, 0], fp[:, 1]
    area = 0.5 * float(np.dot(x, np.roll(z, -1)) - np.dot(np.roll(x, -1), z))
    return fp[::-1] if area > 0 else fp


def _r(v: float) -> float:
    return round(float(v), 6)


def build_report(engine) -> dict:
    from buildingsketch import __version__

    blocks = []
    for e, p in engine.blocks():
        with engine.active():
            tr = esper.component_for_entity(e, Transform)
            hi = esper.component_for_entity(e, Hierarchy)
        mesh = placed_mesh(p, tr)
        base, top = placed_levels(p, tr)
        box = mesh.bbox()
        blocks.append({
            "id": int(e), "entry": int(p.entry), "type": p.block_type, "confidence": _r(p.confidence), "strokes": len(p.stroke_ids),
            "parent": hi.parent, "tree": int(hi.tree), "support": hi.support, "floating": bool(hi.floating),
            "footprint": [[_r(x), _r(z)] for x, z in _ccw(placed_footprint(p, tr))],
            "base_y": _r(base), "top_y": _r(top), "height": _r(top - base),
            "bbox": [[_r(c) for c in box[0]], [_r(c) for c in box[1]]],
            "triangles": mesh.triangle_count, "watertight": mesh.is_watertight(),
            "appearance": p.appearance.as_dict(),
            "timings_ms": dict(p.timings_ms),
        })
    s = engine.session
    return {
        "engine": {"version": __version__, "plugins": engine.registry.versions()},
        "digest": engine.digest(),
        "digest_exact": engine.digest_exact(),
        "blocks": blocks,
        "rejected": [{"entry": r.entry, "reason": r.reason, "kind": r.kind} for r in s.rejected],
        "frames": s.frame_index + 1,
        "messages": list(s.messages),
        "plugin_errors": [str(e) for e in engine.registry.errors],
        "system_errors": list(engine.errors),
    }


def write_report(report: dict, path) -> None:
    write_atomic(path, (json.dumps(report, indent=1) + "\n").encode())
