"""Generation system: recognized strokes -> a block, by the block type's plug-in.

Generators run on a worker thread so a slow one does not stall the frame loop; the result is
applied exactly `generation_latency_frames` frames after the request (waiting for it then if
needed), in request order, so a replay applies every block on the same frame and the digest is
the same. A generator that raises is reported by name and isolated: no block, strokes kept.
"""
from __future__ import annotations

import logging
import os
import time
import traceback
from concurrent.futures import Future, ThreadPoolExecutor

import esper
import numpy as np
import shapely

from buildingsketch.components import Hierarchy, Openings, Primitive, Rejection, Stroke, Transform
from buildingsketch.engine.commands import GenerateBlock, RestyleBlock
from buildingsketch.engine.geometry import csg
from buildingsketch.engine.geometry import polygon as pg
from buildingsketch.engine.geometry.openings import OpeningError
from buildingsketch.engine.placement import placed_footprint, placed_levels, placed_mesh
from buildingsketch.engine.plugin_api import BlockInfo, GenerateContext, PluginError, Rejected
from buildingsketch.engine.session import GenerateRequest
from buildingsketch.engine.validity import checked_generated
from buildingsketch.systems import System, openings

log = logging.getLogger("buildingsketch")


def run_generator(block_type, ctx: GenerateContext) -> tuple[str, object, float]:
    """Call a plug-in's generator and check what it returns (validity.checked_generated).
    Never raises: "rejected" is the user's to fix, "error" is the plug-in's bug."""
    t0 = time.perf_counter()
    try:
        out = checked_generated(block_type.name, block_type.generate(ctx))
        result = ("ok", out)
    except Rejected as e:
        result = ("rejected", str(e) or "rejected by generator")
    except PluginError as e:
        result = ("error", e)
    except Exception as e:  # a bug in the plug-in (built-in or not): isolate it, keep the traceback
        log.error("plug-in %r: generator raised", block_type.name, exc_info=True)
        where = traceback.extract_tb(e.__traceback__)[-1]
        result = ("error", PluginError(block_type.name, f"generator raised {type(e).__name__}: {e} "
                                       f"({os.path.basename(where.filename)}:{where.lineno})"))
    return result[0], result[1], (time.perf_counter() - t0) * 1000.0


class GenerationSystem(System):
    name = "generation"

    def __init__(self, engine):
        super().__init__(engine)
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="generate") if engine.config.generation_worker else None
        self._infos: dict[int, tuple[tuple, BlockInfo]] = {}  # block -> (pose, info) cache

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def process(self, dt: float) -> None:
        s = self.session
        while s.generate_requests:
            self._submit(s.generate_requests.pop(0))
        while s.restyle_requests:
            self._restyle(*s.restyle_requests.pop(0))
        due = s.frame_index - self.engine.config.generation_latency_frames
        while s.in_flight and s.in_flight[0][2] <= due:
            self._apply(*s.in_flight.pop(0)[:2])

    def drain(self) -> None:
        s = self.session
        while s.generate_requests:
            self._submit(s.generate_requests.pop(0))
        while s.in_flight:
            self._apply(*s.in_flight.pop(0)[:2])

    def block_infos(self) -> list[BlockInfo]:
        out = []
        for e in self.session.blocks:
            p = esper.component_for_entity(e, Primitive)
            if not p.alive:
                continue
            tr = esper.component_for_entity(e, Transform)
            pose = (tr.translation, tr.yaw)
            cached = self._infos.get(e)
            if cached is None or cached[0] != pose:
                base, top = placed_levels(p, tr)
                cat = self.engine.registry[p.block_type].category if p.block_type in self.engine.registry else "other"
                cached = self._infos[e] = (pose, BlockInfo(e, p.block_type, cat, placed_footprint(p, tr), base, top, p.params))
            out.append(cached[1])
        return out

    def _reject(self, req: GenerateRequest, reason: str, kind: str = "rejected") -> None:
        for e in req.stroke_ids:  # kept for the user to fix, shown marked as rejected
            if esper.entity_exists(e):
                esper.component_for_entity(e, Stroke).rejected = True
        self.engine.reject(Rejection(req.entry, reason, req.stroke_ids, kind), f"Generate #{req.entry}: {reason}")

    def _plugin_error(self, err: PluginError) -> None:
        self.engine.events.emit("plugin_error", err)
        self.session.plugin_errors.append(str(err))

    def _context(self, stroke_ids, appearance, entry: int, without: int | None = None) -> GenerateContext:
        """What a generator gets for these strokes; `without`: a block not to count as already
        there (the one being regenerated)."""
        strokes = [esper.component_for_entity(e, Stroke) for e in stroke_ids]
        return GenerateContext(
            strokes=[st.points.copy() for st in strokes],
            raw_strokes=[st.raw.copy() for st in strokes],
            appearance=appearance.as_dict(),
            blocks=tuple(b for b in self.block_infos() if b.id != without),
            model_scale=self.engine.config.model_scale,
            rng=np.random.default_rng([self.engine.config.seed, entry]),
            segment=getattr(self.engine._recognizer, "segment", None),
        )

    def _submit(self, req: GenerateRequest) -> None:
        s = self.session
        if isinstance(req, openings.OpeningRequest):  # loops on walls: cut now (no generator)
            openings.cut_loops(self.engine, req)
            return
        if req.label is None:
            if "error" in req.scores:
                self._reject(req, str(req.scores["error"]), "unrecognized")
            else:
                if req.hint:  # the recognizer's own words: the closest types and what was missing
                    self._reject(req, f"unrecognized strokes: {req.hint}", "unrecognized")
                else:
                    best = sorted(req.scores.items(), key=lambda kv: (-kv[1], kv[0]))[:2]
                    near = ", ".join(f"{k} {v:.2f}" for k, v in best) or "none"
                    self._reject(req, f"unrecognized strokes (closest: {near})", "unrecognized")
            return
        if req.label not in self.engine.registry:
            self._reject(req, f"no plug-in provides block type {req.label!r}")
            return
        ctx = self._context(req.stroke_ids, req.appearance, req.entry)
        bt = self.engine.registry[req.label]
        if self._pool is not None:
            fut = self._pool.submit(run_generator, bt, ctx)
        else:
            fut = Future()
            fut.set_result(run_generator(bt, ctx))
        s.in_flight.append((req, fut, s.frame_index))

    def _merge_roofs(self, prim: Primitive, parent: int) -> tuple[int, ...]:
        """A roof drawn onto a mass that already carries a roof it crosses (two gables: a cross
        gable; a gable meeting a hip: valleys) becomes one watertight roof by CSG union: `prim`
        takes the union and the roofs it absorbed are hidden by the same Generate (undo brings
        them back). Returns the absorbed blocks."""
        reg = self.engine.registry
        if prim.block_type not in reg or reg[prim.block_type].category != "roof":
            return ()
        box = prim.mesh.bbox()
        partners, meshes, fps = [], [prim.mesh], [np.asarray(prim.footprint, dtype=np.float64)]
        for e in self.session.blocks:
            p = esper.component_for_entity(e, Primitive)
            h = esper.component_for_entity(e, Hierarchy)
            if not p.alive or p.block_type not in reg or reg[p.block_type].category != "roof" or h.parent != parent:
                continue
            tr = esper.component_for_entity(e, Transform)
            m = placed_mesh(p, tr)
            b = m.bbox()
            if (b[0] < box[1]).all() and (box[0] < b[1]).all():
                partners.append(e)
                meshes.append(m)
                fps.append(placed_footprint(p, tr))
        if not partners:
            return ()
        try:
            merged = csg.union_keeping_materials(meshes)
        except csg.CSGError as err:
            self.session.say(f"roofs not merged: {err}")
            return ()
        outline = shapely.union_all([shapely.Polygon(f) for f in fps])
        if merged.triangle_count == sum(m.triangle_count for m in meshes) or outline.geom_type != "Polygon":
            return ()  # they only touch: nothing to merge
        prim.mesh = merged
        prim.footprint = pg.ensure_ccw(np.asarray(outline.exterior.coords)[:-1])
        prim.base_y = float(min(merged.vertices[:, 1].min(), prim.base_y))
        prim.top_y = float(merged.vertices[:, 1].max())
        prim.params = {**prim.params, "merged_from": [int(esper.component_for_entity(e, Primitive).entry) for e in partners]}
        return tuple(partners)

    def _restyle(self, block: int, appearance, entry: int) -> None:
        """Regenerate a block from its own strokes with another appearance, now (the user is
        waiting on Apply), as one undoable command; a failure keeps the block as it was."""
        p = esper.component_for_entity(block, Primitive)
        if not p.alive or p.block_type not in self.engine.registry:
            self._reject_restyle(entry, f"block {block} cannot be restyled (deleted or its plug-in is missing)")
            return
        ctx = self._context(p.stroke_ids, appearance, p.entry, without=block)
        status, out, ms = run_generator(self.engine.registry[p.block_type], ctx)
        if status != "ok":
            if status == "error":
                self._plugin_error(out)
            self._reject_restyle(entry, f"{p.block_type}: {out}", "plugin_error" if status == "error" else "rejected")
            return
        keys = ("params", "mesh", "footprint", "base_y", "top_y", "appearance")
        before = {k: getattr(p, k) for k in keys}
        after = {"params": out.params, "mesh": out.mesh, "footprint": np.asarray(out.footprint, dtype=np.float64),
                 "base_y": float(out.base_y), "top_y": float(out.top_y), "appearance": appearance}
        try:  # openings are kept in facade coordinates: cut them again into the new walls
            before["openings"] = openings.openings_of(block).items
            after["mesh"], after["openings"] = openings.recut(
                self.engine, p, before["openings"], out.mesh, out.params, after["footprint"], after["base_y"],
                after["top_y"], appearance)
        except OpeningError as err:
            self._reject_restyle(entry, f"{p.block_type}: its openings cannot be cut again ({err})")
            return
        self.engine.commands.push(RestyleBlock(block, before, after))
        self.session.say(f"applied {appearance.wall} / {appearance.window} / {appearance.floor_height:g} m to block {block}")

    def _reject_restyle(self, entry: int, reason: str, kind: str = "rejected") -> None:
        self.engine.reject(Rejection(entry, reason, (), kind), reason)

    def _apply(self, req: GenerateRequest, fut: Future) -> None:
        status, out, ms = fut.result()
        if status == "rejected":
            self._reject(req, f"{req.label}: {out}")
            return
        if status == "error":
            self._plugin_error(out)
            self._reject(req, str(out), "plugin_error")
            return
        g = out
        prim = Primitive(
            block_type=req.label, params=g.params, mesh=g.mesh,
            footprint=np.asarray(g.footprint, dtype=np.float64).reshape(-1, 2),
            base_y=float(g.base_y), top_y=float(g.top_y), confidence=req.confidence,
            stroke_ids=req.stroke_ids, appearance=req.appearance, entry=req.entry,
            timings_ms={"recognition": round(req.recognition_ms, 3), "generation": round(ms, 3)})
        parent = g.parent if g.parent in self.session.blocks else None
        absorbed = self._merge_roofs(prim, parent) if parent is not None else ()
        for sid in req.stroke_ids:
            esper.component_for_entity(sid, Stroke).rejected = False
        for sid in req.set_aside:  # old rejected strokes this block did without
            if sid in self.session.pending_strokes:
                self.session.pending_strokes.remove(sid)
        e = esper.create_entity(prim, Transform(), Hierarchy(parent=parent, attached_to=parent), Openings())
        self.session.blocks.append(e)
        self.session.snap_new.append(e)  # the snapping system settles it onto what is below
        self.engine.commands.push(GenerateBlock(e, req.stroke_ids, absorbed=absorbed))
        self.engine.events.emit("block_generated", e)
