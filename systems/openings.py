"""Openings drawn onto facades, the engine side (docs/openings.md; geometry in
engine/geometry/openings.py).

On Generate the recognition system asks `facade_loops` which of the pending strokes are closed
loops drawn on a mass's wall (within a few millimetres of it): those become one
`OpeningRequest` instead of being recognized as a block, and the generation system cuts them
(`cut_loops`) as one undoable CutOpenings command. `cut_shapes` is the same cut for shapes given
in facade coordinates (facade images, engine.actions.cut_openings). `recut` cuts a block's
openings again into a regenerated mesh (Apply appearance). Call everything inside
`engine.active()`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import esper
import numpy as np
from shapely.geometry import Polygon

from buildingsketch.components import Opening, Openings, Primitive, Rejection, Stroke, Transform
from buildingsketch.engine.commands import CutOpenings
from buildingsketch.engine.geometry import openings as og
from buildingsketch.engine.placement import PlacedCache, pivot, rotate_xz
from buildingsketch.engine.session import GenerateRequest


MAX_SHAPES = 1000  # per cut_openings call: each is a boolean's worth of work


@dataclass
class OpeningRequest(GenerateRequest):
    """A Generate whose strokes are loops on walls: (stroke id, block, face, loop (N, 2) in wall
    metres relative to that face) each."""

    loops: tuple = ()


def openings_of(e: int) -> Openings:
    o = esper.try_component(e, Openings)
    if o is None:  # a block made before openings existed (or by hand in a test)
        o = Openings()
        esper.add_component(e, o)
    return o


def has_walls(engine, p: Primitive) -> bool:
    reg = engine.registry
    return p.block_type in reg and reg[p.block_type].category == "mass"


def wall_of(p: Primitive) -> og.Wall:
    return og.Wall.of_block(p.params, p.footprint, p.base_y, p.top_y)


def _to_local(p: Primitive, tr: Transform, pts: np.ndarray) -> np.ndarray:
    """World points -> the block's generated coordinates (the inverse of placement.placed_mesh)."""
    pv = pivot(p)
    w = np.asarray(pts, dtype=np.float64) - np.asarray(tr.translation, dtype=np.float64) - pv
    xz = rotate_xz(w[:, [0, 2]], -tr.yaw) if tr.yaw else w[:, [0, 2]]
    return np.column_stack([xz[:, 0], w[:, 1], xz[:, 1]]) + pv


def wall_under(engine, pts, placed: PlacedCache | None = None) -> tuple[int, dict] | None:
    """The mass whose wall the points (N, 3, world) lie on, with og.loop_on_wall's answer, or
    None. Points near two walls go to the one they lie closest to."""
    pts = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
    if len(pts) < 4:
        return None
    placed = placed if placed is not None else PlacedCache()
    lo, hi = pts.min(axis=0) - og.ON_WALL_MAX, pts.max(axis=0) + og.ON_WALL_MAX
    best = None
    for e in engine.session.blocks:
        p = esper.component_for_entity(e, Primitive)
        if not p.alive or not has_walls(engine, p):
            continue
        tr = esper.component_for_entity(e, Transform)
        box = placed.get(e, p, tr).box
        if (lo > box[3:]).any() or (hi < box[:3]).any():
            continue
        try:
            hit = og.loop_on_wall(wall_of(p), _to_local(p, tr, pts))
        except og.OpeningError:
            continue
        if hit is not None and (best is None or hit["spread"] < best[1]["spread"]):
            best = (e, hit)
    return best


def facade_loops(engine, stroke_ids, placed: PlacedCache | None = None) -> tuple[list[tuple], list[int]]:
    """Split strokes into loops drawn on a mass's wall, (stroke, block, face, loop xy) each, and
    the rest."""
    found, rest = [], []
    for sid in stroke_ids:
        st = esper.component_for_entity(sid, Stroke)
        hit = wall_under(engine, st.points, placed) if st.closed else None  # only loops are openings
        if hit is None:
            rest.append(sid)
        else:
            found.append((sid, hit[0], hit[1]["face"], hit[1]["xy"]))
    return found, rest


def _floors(p: Primitive) -> int:
    f = p.params.get("floors") if isinstance(p.params, dict) else None
    return int(f) if isinstance(f, (int, float)) and not isinstance(f, bool) and f >= 1 else 1


def _metric(wall: og.Wall, face: int, o: Opening) -> np.ndarray:
    """An opening's outline in wall metres relative to `face`."""
    n = wall.n
    shift = (int(o.face) - face + n // 2) % n - n // 2
    uv = np.asarray(o.outline, dtype=np.float64) + np.array([shift, 0.0])
    return wall.to_metric(face, uv)


def _dims(engine, p: Primitive, wall: og.Wall, appearance=None) -> og.Dims:
    a = appearance if appearance is not None else p.appearance
    return og.Dims.of(a.wall, engine.config.model_scale, wall)


def plan_cut(engine, e: int, wanted: list[dict], source: str, entry: int) -> tuple[dict | None, list[tuple[int, str]], list[Opening]]:
    """Cut the wanted openings into block `e`: each {"face", "xy" (wall metres relative to
    face), "shape" (None: classify and beautify the drawn loop), "kind" (None: a door when it
    touches the bottom of the wall)}. Returns (the CutOpenings change for this block or
    None, refusals (index, reason), the openings made)."""
    p = esper.component_for_entity(e, Primitive)
    ops = openings_of(e)
    wall = wall_of(p)
    dims = _dims(engine, p, wall)
    floors = _floors(p)
    made, cuts, adds, refused = [], [], [], []
    for i, w in enumerate(wanted):
        face = int(w["face"])
        try:
            xy = np.asarray(w["xy"], dtype=np.float64)
            shape = w.get("shape")
            if shape is None:
                shape, xy = og.classify(xy)
            S = float(wall.slant[face])
            # the bottom floor of any mass is its ground floor: on a block standing on another
            # one too (a door onto the roof below) rather than a window refused for its frame
            kind = w.get("kind") or ("door" if og.is_door(xy, S) else "window")
            if kind == "door" and og.is_door(xy, S):
                xy = og.door_snap(xy, S)
            run = wall.run_of[face]
            others = [_metric(wall, face, o) for o in ops.items + made if wall.run_of[int(o.face) % wall.n] == run]
            why = og.problems(wall, face, xy, kind, dims, floors, others)
            if why is None:
                mine = og.cutters(wall, face, xy, kind, dims)
                plug, shave, replaced = og.plugs(p.mesh, wall, face, xy, dims)
                adds += plug
                cuts += shave + mine
        except og.OpeningError as err:
            why = str(err)
        if why is not None:
            refused.append((i, why))
            continue
        uv = wall.from_metric(face, xy)
        made.append(Opening(face, kind, shape, [[float(u), float(v)] for u, v in uv], source, int(entry), replaced))
    if not made:
        return None, refused, []
    try:
        mesh = og.cut(p.mesh, cuts, adds)
    except og.OpeningError as err:
        return None, refused + [(i, str(err)) for i in range(len(wanted)) if i not in {r[0] for r in refused}], []
    before = list(ops.items)
    return {"before": (p.mesh, before), "after": (mesh, before + made)}, refused, made


def recut(engine, p: Primitive, items: list[Opening], mesh, params, footprint, base_y, top_y, appearance):
    """A regenerated block's mesh with its openings cut again (they are stored in facade
    coordinates, so they land where they were), and the openings with what of the regenerated
    facade grammar each now replaces. Raises og.OpeningError."""
    if not items:
        return mesh, items
    wall = og.Wall.of_block(params, footprint, base_y, top_y)
    dims = _dims(engine, p, wall, appearance)
    cuts, adds, now = [], [], []
    for o in items:
        f = int(o.face) % wall.n
        xy = _metric(wall, f, o)
        plug, shave, replaced = og.plugs(mesh, wall, f, xy, dims)
        adds += plug
        cuts += shave + og.cutters(wall, f, xy, o.kind, dims)
        now.append(replace(o, replaces=replaced))
    return og.cut(mesh, cuts, adds), now


def cut_loops(engine, req: OpeningRequest) -> None:
    """The generation system's half of an OpeningRequest: one command for all its loops;
    refused loops stay, marked, each with its reason in `rejected`."""
    s = engine.session
    by_block: dict[int, list[tuple]] = {}
    for sid, e, face, xy in req.loops:
        by_block.setdefault(e, []).append((sid, face, xy))
    changes, consumed, cut = {}, [], 0
    for e, loops in by_block.items():
        p = esper.component_for_entity(e, Primitive)
        if not p.alive:
            refused = [(i, f"block {e} was deleted") for i in range(len(loops))]
            ch, made = None, []
        else:
            ch, refused, made = plan_cut(engine, e, [{"face": f, "xy": xy} for _sid, f, xy in loops], "sketch", req.entry)
        bad = {i for i, _ in refused}
        for i, why in refused:
            sid = loops[i][0]
            esper.component_for_entity(sid, Stroke).rejected = True
            engine.reject(Rejection(req.entry, f"opening refused: {why}", (sid,), "rejected"),
                          f"Generate #{req.entry}: opening refused: {why}")
        if ch is not None:
            changes[e] = ch
            consumed += [sid for i, (sid, _f, _xy) in enumerate(loops) if i not in bad]
            for sid in consumed:  # a loop refused before and cut now is not marked any more
                esper.component_for_entity(sid, Stroke).rejected = False
            cut += len(made)
    if changes:
        engine.commands.push(CutOpenings(changes, tuple(consumed)))
        s.say(f"cut {cut} opening{'s' if cut != 1 else ''} into block{'s' if len(changes) > 1 else ''} "
              f"{', '.join(str(e) for e in changes)}")


def cut_shapes(engine, block: int, face, shapes, source: str = "image") -> list[str]:
    """engine.actions.cut_openings: shapes in facade coordinates cut as one command."""
    p = esper.try_component(block, Primitive) if esper.entity_exists(block) else None
    if p is None or not p.alive:
        return [f"block {block} does not exist"]
    if not has_walls(engine, p):
        return [f"block {block} ({p.block_type}) has no facades to cut"]
    try:
        wall = wall_of(p)
    except og.OpeningError as err:
        return [f"block {block}: {err}"]
    if isinstance(face, bool) or not isinstance(face, (int, np.integer)) or not 0 <= int(face) < wall.n:
        return [f"block {block} has no facade {face!r} (faces are 0-{wall.n - 1})"]
    if source not in og.SOURCES:
        return [f"unknown source {source!r} (one of {', '.join(og.SOURCES)})"]
    face = int(face)
    shapes = shapes if isinstance(shapes, (list, tuple)) else [shapes]
    if len(shapes) > MAX_SHAPES:
        return [f"{len(shapes)} shapes in one cut (at most {MAX_SHAPES})"]
    wanted, index, reasons = [], [], []
    for i, sh in enumerate(shapes):
        why, w = _shape_problem(wall, face, sh)
        if why:
            reasons.append((i, f"shape {i + 1}: {why}"))
        else:
            wanted.append(w)
            index.append(i)
    if wanted:
        ch, refused, made = plan_cut(engine, block, wanted, source, 0)
        for j, why in refused:
            reasons.append((index[j], f"shape {index[j] + 1} ({wanted[j]['shape']} {wanted[j]['kind']}): {why}"))
        if ch is not None:
            engine.commands.push(CutOpenings({block: ch}))
            engine.session.say(f"cut {len(made)} opening{'s' if len(made) != 1 else ''} ({source}) into block {block}")
    return [r for _i, r in sorted(reasons, key=lambda r: r[0])]


def _shape_problem(wall: og.Wall, face: int, sh) -> tuple[str | None, dict | None]:
    if not isinstance(sh, dict):
        return "not a {shape, kind, outline} object", None
    shape, kind, outline = sh.get("shape"), sh.get("kind"), sh.get("outline")
    if shape not in og.SHAPES:
        return f"shape {shape!r} is not one of {', '.join(og.SHAPES)}", None
    if kind not in og.KINDS:
        return f"kind {kind!r} is not one of {', '.join(og.KINDS)}", None
    try:
        uv = np.asarray(outline, dtype=np.float64).reshape(-1, 2)
    except (TypeError, ValueError):
        return "outline is not a list of [u, v] pairs", None
    if len(uv) < 3 or not np.isfinite(uv).all() or np.abs(uv).max() > 1e3:
        return "outline needs 3 or more finite [u, v] points", None
    if len(uv) > 4096:
        return f"outline has {len(uv)} points (at most 4096)", None
    xy = wall.to_metric(face, uv)
    poly = Polygon(xy)
    if not poly.is_valid or poly.area <= 0:
        return "outline crosses itself or encloses no area", None
    if shape == "circle" and len(xy) < 12:  # a few points meant round: make it round
        c = np.asarray(poly.centroid.coords[0])
        r = math.sqrt(poly.area / math.pi)
        xy = og.circle_outline(c, r, r)
    return None, {"face": face, "xy": og.ccw(xy), "shape": shape, "kind": kind}
