"""report.json (interfaces.md): what a replay or sketch run produced."""
from __future__ import annotations

import json

import esper
import numpy as np
import shapely

from buildingsketch.components import Hierarchy, Openings, Transform
from buildingsketch.engine.io.atomic import write_atomic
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


def massing(p, footprint: np.ndarray, base: float, top: float, scale: float) -> dict:
    """Floors, height and gross floor area of a mass in real-world units (model scale): every
    floor counted with the area of the block's base outline."""
    floors = p.params.get("floors") if isinstance(p.params, dict) else None
    floors = int(floors) if isinstance(floors, (int, float)) and not isinstance(floors, bool) else 1
    area_m2 = abs(shapely.Polygon(footprint).area) * scale * scale if len(footprint) >= 3 else 0.0
    return {"floors": floors, "height_m": round((top - base) * scale, 3),
            "footprint_area_m2": round(area_m2, 2), "gross_floor_area_m2": round(area_m2 * floors, 2)}


def massing_totals(blocks: list[dict]) -> dict:
    """Per tree (building) and for the scene: blocks, masses, the most floors stacked on one
    another (floors), gross floor area and height in real-world units."""
    by_id = {b["id"]: b for b in blocks}
    trees: dict[int, dict] = {}
    for b in blocks:
        t = trees.setdefault(b["tree"], {"tree": b["tree"], "blocks": 0, "masses": 0, "floors": 0,
                                         "gross_floor_area_m2": 0.0, "height_m": 0.0})
        t["blocks"] += 1
        if "floors" in b:
            t["masses"] += 1
            t["gross_floor_area_m2"] = round(t["gross_floor_area_m2"] + b["gross_floor_area_m2"], 2)
            stacked, x, seen = 0, b, set()
            while x is not None and x["id"] not in seen:  # floors of this mass and the masses under it
                seen.add(x["id"])
                stacked += x.get("floors", 0)
                x = by_id.get(x["parent"])
            t["floors"] = max(t["floors"], stacked)
    for t in trees.values():
        members = [b for b in blocks if b["tree"] == t["tree"]]
        lo = min(b["base_y"] for b in members)
        hi = max(b["top_y"] for b in members)
        scale = next((b["height_m"] / b["height"] for b in members if "height_m" in b and b["height"] > 0), None)
        t["height_m"] = round((hi - lo) * scale, 3) if scale else None
    return {"blocks": len(blocks), "trees": len(trees),
            "gross_floor_area_m2": round(sum(t["gross_floor_area_m2"] for t in trees.values()), 2),
            "per_tree": [trees[k] for k in sorted(trees)]}


def openings_list(p, items) -> list[dict]:
    """A block's openings (interfaces.md), one entry each: the facade grammar's windows and doors
    (its generator counts them per facade, kind and shape in params["grammar_openings"]), less
    those a sketched or image opening took the place of, then the sketched and image ones."""
    gone: dict[tuple, int] = {}
    for o in items:
        for face, kind in o.replaces:
            gone[(int(face), kind)] = gone.get((int(face), kind), 0) + 1
    out = []
    grammar = p.params.get("grammar_openings") if isinstance(p.params, dict) else None
    for g in grammar if isinstance(grammar, list) else ():
        if not isinstance(g, dict):
            continue
        n = g.get("count", 1)
        n = int(n) if isinstance(n, int) and not isinstance(n, bool) else 1
        key = (g.get("face"), g.get("kind"))
        take = min(n, gone.get(key, 0))
        gone[key] = gone.get(key, 0) - take
        out += [{"kind": g.get("kind"), "shape": g.get("shape"), "face": g.get("face"), "source": "grammar"}
                for _ in range(n - take)]
    for o in items:
        out.append({"kind": o.kind, "shape": o.shape, "face": int(o.face), "source": o.source})
    return out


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
        category = engine.registry[p.block_type].category if p.block_type in engine.registry else "other"
        if category == "mass":
            blocks[-1].update(massing(p, placed_footprint(p, tr), base, top, engine.config.model_scale))
        cut = engine.try_component(e, Openings)
        if category == "mass" or (cut is not None and cut.items):
            blocks[-1]["openings"] = openings_list(p, cut.items if cut is not None else [])
    s = engine.session
    totals = massing_totals(blocks)
    return {
        "engine": {"version": __version__, "plugins": engine.registry.versions()},
        "digest": engine.digest(),
        "digest_exact": engine.digest_exact(),
        "blocks": blocks,
        "totals": totals,
        "rejected": [{"entry": r.entry, "reason": r.reason, "kind": r.kind} for r in s.rejected],
        "frames": s.frame_index + 1,
        "messages": list(s.messages),
        "plugin_errors": [str(e) for e in engine.registry.errors],
        "system_errors": list(engine.errors),
    }


def write_report(report: dict, path) -> None:
    write_atomic(path, (json.dumps(report, indent=1) + "\n").encode())
