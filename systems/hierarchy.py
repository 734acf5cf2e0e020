"""Hierarchy system: each block's place in its building's tree, from contact (BuildingSketch
Fig. 7).

A block's parent is the block it rests on (its base within `contact` of that block's top and
their footprints overlapping by area) or, for a block its generator attached to another (stairs
beside a facade, a roof onto a mass), that block while they still touch. A block with neither
starts a tree of its own; one whose base is above the ground with nothing under it is flagged
`floating`. Runs on change: for the blocks in `session.dirty_blocks`, what rests on them, and
blocks touching them, then renews tree ids down their subtrees. A parent is never taken from a
block's own subtree, so there are no cycles.
"""
from __future__ import annotations

import esper
import numpy as np

from buildingsketch.components import Hierarchy, Primitive, Transform
from buildingsketch.engine.geometry import snapping as sn
from buildingsketch.engine.placement import Placed, PlacedCache
from buildingsketch.systems import System


class HierarchySystem(System):
    name = "hierarchy"

    def __init__(self, engine):
        super().__init__(engine)
        self._placed = PlacedCache()
        self._geo: dict[int, Placed] = {}  # alive blocks
        self._ids: list[int] = []
        self._boxes = np.zeros((0, 6))  # min x, y, z, max x, y, z of self._ids
        self._stale = True

    def process(self, dt: float) -> None:
        s = self.session
        if not s.dirty_blocks:
            return
        # the render system, which runs last, clears the list
        dirty = list(dict.fromkeys(s.dirty_blocks))
        for e in dirty:
            self._refresh(e)
        if self._stale:
            self._ids = list(self._geo)
            self._boxes = np.array([self._geo[e].box for e in self._ids]).reshape(-1, 6)
            self._stale = False
        tol = float(self.engine.config.snap("contact"))
        todo: dict[int, None] = {}
        for e in dirty:
            todo[e] = None
            for c in esper.component_for_entity(e, Hierarchy).children:
                todo[c] = None
            if e in self._geo and len(self._ids):
                box = self._geo[e].box
                touch = ((box[:3] <= self._boxes[:, 3:] + tol) & (self._boxes[:, :3] <= box[3:] + tol)).all(axis=1)
                for i in np.nonzero(touch)[0]:
                    todo[self._ids[i]] = None
        for e in sorted(todo):
            self._update(e, tol)
        # tree ids: every changed block and everything below it
        seen: set[int] = set()
        for e in sorted(todo):
            self._renew_trees(e, seen)

    def _refresh(self, e: int) -> None:
        p = esper.component_for_entity(e, Primitive)
        if not p.alive:
            if self._geo.pop(e, None) is not None:
                self._stale = True
            return
        shape = self._placed.get(e, p, esper.component_for_entity(e, Transform))
        if self._geo.get(e) is not shape:
            self._geo[e] = shape
            self._stale = True

    def _ancestors(self, e: int) -> set[int]:
        out = set()
        while e is not None and e not in out:
            out.add(e)
            e = esper.component_for_entity(e, Hierarchy).parent
        return out

    def _update(self, e: int, tol: float) -> None:
        h = esper.component_for_entity(e, Hierarchy)
        old = h.parent
        parent, support = None, "none"
        g = self._geo.get(e)
        if g is not None:
            fp, base, box = g.footprint, g.base, g.box
            support = "ground" if abs(base) <= tol else "none"
            cands = []
            if len(self._ids):
                near = ((box[:3] <= self._boxes[:, 3:] + tol) & (self._boxes[:, :3] <= box[3:] + tol)).all(axis=1)
                cands = [self._ids[i] for i in np.nonzero(near)[0] if self._ids[i] != e]
            resting = []
            if cands:
                areas = sn.overlap_areas(fp, [self._geo[c].polygon for c in cands])
                for c, a in zip(cands, areas):
                    ct = self._geo[c].top
                    if abs(base - ct) <= tol and a > sn.MIN_OVERLAP:
                        resting.append((-ct, c))  # the highest top it rests on, then the oldest
            # never a parent from its own subtree: walk up from the candidate
            resting = [c for _, c in sorted(resting) if e not in self._ancestors(c)]
            if resting:
                parent, support = resting[0], "block"
            # what its generator attached it to (a roof's mass, the mass whose facade stairs
            # climb) is its parent while they still touch, even when it stands on something
            # else (stairs on a lower roof belong to the upper block's building)
            if self._still_attached(e, h.attached_to, tol):
                parent, support = h.attached_to, support if resting else "attached"
        h.parent = parent
        h.support = support if g is not None else h.support
        h.floating = g is not None and support == "none"
        if old != parent:
            if old is not None:
                oh = esper.component_for_entity(old, Hierarchy)
                if e in oh.children:
                    oh.children.remove(e)
        # (a hidden block, deleted or undone, has no parent now: it leaves its old parent's
        # children and keeps its own)
        if parent is not None:
            ph = esper.component_for_entity(parent, Hierarchy)
            if e not in ph.children:
                ph.children.append(e)
                ph.children.sort()

    def _still_attached(self, e: int, other: int | None, tol: float) -> bool:
        """Resting on or beside its attachment, within facade_distance rather than contact: a
        generator may stand a block a little off the facade it is attached to (stairs clear a
        lower facade that sticks out a few millimetres), and that must not cut it loose."""
        g, o = self._geo.get(e), self._geo.get(other) if other is not None else None
        if g is None or o is None or e in self._ancestors(other):
            return False
        gap = max(tol, float(self.engine.config.snap("facade_distance")))
        return (float(sn.distances(g.footprint, [o.polygon])[0]) <= gap
                and g.base <= o.top + tol and o.base <= g.top + tol)

    def _renew_trees(self, e: int, seen: set[int]) -> None:
        if e in seen:
            return
        root, chain = e, set()
        while True:
            chain.add(root)
            par = esper.component_for_entity(root, Hierarchy).parent
            if par is None or par in chain:
                break
            root = par
        todo = [e]
        while todo:
            x = todo.pop()
            if x in seen:
                continue
            seen.add(x)
            hx = esper.component_for_entity(x, Hierarchy)
            hx.tree = root
            todo.extend(hx.children)
