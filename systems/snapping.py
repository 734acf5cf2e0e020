"""Snapping system: blocks come to rest (BuildingSketch §4.3).

Works on two queues in the Session: blocks just generated (`snap_new`) and released moves
(`move_releases`: the dragged block and its subtree's poses before the gesture). For each it
turns and moves a mass flush with a neighbour's facade when one is close and nearly parallel,
drops or lifts the base onto the nearest support level (the ground or an overlapping block's
top) within a fraction of the block's height, and keeps the whole subtree above the ground. A
new block is settled in place (part of its Generate); a released move becomes one MoveBlocks
command, so one undo puts the whole gesture back. `Config.snapping` turns it off or sets the
thresholds (the ground is a floor either way).
"""
from __future__ import annotations

import esper
import numpy as np

from buildingsketch.components import Primitive, Transform
from buildingsketch.engine.commands import MoveBlocks
from buildingsketch.engine.geometry import snapping as sn
from buildingsketch.engine.placement import PlacedCache, group_poses, moved_pose, pivot, placed_footprint, placed_levels
from buildingsketch.systems import System


class SnappingSystem(System):
    name = "snapping"

    def __init__(self, engine):
        super().__init__(engine)
        self._placed = PlacedCache()
        self._rows: dict[int, tuple] = {}  # block -> (its Placed, is a mass, box min x, z, max x, z)

    def process(self, dt: float) -> None:
        s = self.session
        while s.snap_new:
            e = s.snap_new.pop(0)
            if esper.component_for_entity(e, Primitive).alive:
                self._settle([e], None)
        while s.move_releases:
            root, before = s.move_releases.pop(0)
            self._settle(list(before), before)

    def _settle(self, blocks: list[int], before: dict | None) -> None:
        cfg = self.engine.config
        root = blocks[0]
        moving = set(blocks)
        shift, dyaw = np.zeros(3), 0.0
        p = esper.component_for_entity(root, Primitive)
        tr = esper.component_for_entity(root, Transform)
        center = pivot(p)[[0, 2]] + np.array([tr.translation[0], tr.translation[2]])
        if cfg.snap("enabled"):
            fp = placed_footprint(p, tr)
            base, top = placed_levels(p, tr)
            others = self._others(moving)
            reg = self.engine.registry
            cat = reg[p.block_type].category if p.block_type in reg else "other"
            if cat == "mass" and len(others["ids"]):
                reach = float(cfg.snap("facade_distance"))
                near = np.nonzero(others["mass"] & (others["base"] < top) & (base < others["top"])
                                  & (_box_gap(fp, others["boxes"]) <= reach))[0]
                snap = sn.facade_snap(fp, center, [others["fps"][i] for i in near], reach,
                                      float(cfg.snap("facade_angle_deg")))
                if snap is not None:
                    dyaw = snap[0]
                    shift[[0, 2]] = snap[1]
                    pose = moved_pose(p, tr, shift, dyaw, center)
                    fp = placed_footprint(p, Transform(*pose))
            dy, _i = sn.support_offset(base, top, fp, others["top"], others["polys"],
                                       float(cfg.snap("support_fraction")))
            shift[1] = dy
        now = {}
        for e in blocks:
            tr_e = esper.component_for_entity(e, Transform)
            now[e] = (esper.component_for_entity(e, Primitive), (tr_e.translation, tr_e.yaw))
        poses = group_poses(now, shift, dyaw, center)
        if before is None:  # a new block: settled as part of its Generate, no command of its own
            for e, (t, y) in poses.items():
                tr_e = esper.component_for_entity(e, Transform)
                if (tuple(tr_e.translation), tr_e.yaw) != (t, y):
                    tr_e.translation, tr_e.yaw = t, y
                    esper.component_for_entity(e, Primitive).dirty = True
            self.session.dirty_blocks.extend(blocks)
            return
        if any(poses[e] != before[e] for e in blocks):
            self.engine.commands.push(MoveBlocks(dict(before), poses))
        else:  # dragged back to where it was: nothing to undo, but the drag must be redrawn
            self.session.dirty_blocks.extend(blocks)

    def _others(self, moving: set[int]) -> dict:
        """Every other alive block as arrays (placed footprints, levels, boxes, categories,
        shapely polygons), from a cache refreshed only for blocks whose pose changed."""
        reg = self.engine.registry
        ids, fps, base, top, mass, polys, boxes = [], [], [], [], [], [], []
        for e in self.session.blocks:
            if e in moving:
                continue
            p = esper.component_for_entity(e, Primitive)
            if not p.alive:
                continue
            shape = self._placed.get(e, p, esper.component_for_entity(e, Transform))
            row = self._rows.get(e)
            if row is None or row[0] is not shape:  # this block moved or changed since last time
                is_mass = p.block_type in reg and reg[p.block_type].category == "mass"
                row = self._rows[e] = (shape, is_mass, shape.box[[0, 2, 3, 5]])
            ids.append(e)
            fps.append(shape.footprint)
            base.append(shape.base)
            top.append(shape.top)
            mass.append(row[1])
            polys.append(shape.polygon)
            boxes.append(row[2])
        return {"ids": ids, "fps": fps, "base": np.array(base), "top": np.array(top),
                "mass": np.array(mass, dtype=bool), "polys": polys, "boxes": np.array(boxes).reshape(-1, 4)}


def _box_gap(fp: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Distance from a footprint's axis-aligned box to each of `boxes` ((N, 4) min x, z, max x, z)."""
    lo, hi = fp.min(axis=0), fp.max(axis=0)
    gap = np.maximum(0.0, np.maximum(lo[None] - boxes[:, 2:], boxes[:, :2] - hi[None]))
    return np.hypot(gap[:, 0], gap[:, 1])
