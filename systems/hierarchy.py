"""Hierarchy system: keeps each block's place in its building's tree (BuildingSketch Fig. 7).

Runs only for blocks changed this frame (`session.dirty_blocks`). A block's parent is the block
its generator attached it to; a block without one joins the tree of a block whose bounding box it
touches (within `touch` metres), else it starts a tree of its own. Hidden (undone/deleted)
blocks leave their parent's children. Snapping of neighbouring faces comes with assembly.
"""
from __future__ import annotations

import esper
import numpy as np

from buildingsketch.components import Hierarchy, Primitive, Transform
from buildingsketch.engine.placement import placed_footprint, placed_levels
from buildingsketch.systems import System


class HierarchySystem(System):
    name = "hierarchy"
    touch = 0.002  # 2 mm in the workspace (20 cm at 1:100)

    def __init__(self, engine):
        super().__init__(engine)
        self._boxes: dict[int, np.ndarray] = {}  # alive block -> placed (2, 3) bounding box

    def process(self, dt: float) -> None:
        s = self.session
        if not s.dirty_blocks:
            return
        # the render system, which runs last, clears the list
        for e in dict.fromkeys(s.dirty_blocks):
            self._update(e)

    def _bbox(self, e: int) -> np.ndarray:
        p = esper.component_for_entity(e, Primitive)
        tr = esper.component_for_entity(e, Transform)
        fp = placed_footprint(p, tr)
        lo, hi = placed_levels(p, tr)
        return np.array([[fp[:, 0].min(), lo, fp[:, 1].min()], [fp[:, 0].max(), hi, fp[:, 1].max()]])

    def _update(self, e: int) -> None:
        p = esper.component_for_entity(e, Primitive)
        h = esper.component_for_entity(e, Hierarchy)
        if h.parent is not None:
            ph = esper.component_for_entity(h.parent, Hierarchy)
            if e in ph.children:
                ph.children.remove(e)
        self._boxes.pop(e, None)
        if not p.alive:
            return
        if h.parent is not None and not esper.component_for_entity(h.parent, Primitive).alive:
            h.parent = None
        box = self._bbox(e)
        if h.parent is None and self._boxes:
            ids = np.fromiter(self._boxes, dtype=np.int64)
            boxes = np.stack(list(self._boxes.values()))
            touching = ((box[0] <= boxes[:, 1] + self.touch) & (boxes[:, 0] <= box[1] + self.touch)).all(axis=1)
            if touching.any():
                h.parent = int(ids[touching][0])  # the earliest such block: dict order is creation order
        self._boxes[e] = box
        if h.parent is not None:
            ph = esper.component_for_entity(h.parent, Hierarchy)
            ph.children.append(e)
            ph.children.sort()
            h.tree = ph.tree
        else:
            h.tree = e
