"""Widget system: move and rotate handles, active in Move mode.

Each alive block has a move handle (top centre) and a rotate handle (at its first footprint
corner, on top). In Move mode, pinching within `grab_radius` of a handle grabs it; while held the
block follows the pinch point (move: translation, rotate: yaw about the footprint centroid); on
release one MoveBlock command records the change, so undo puts the block back.
"""
from __future__ import annotations

import math

import esper
import numpy as np

from buildingsketch.components import Primitive, Transform, Widget
from buildingsketch.engine.commands import MoveBlock
from buildingsketch.engine.placement import pivot, placed_footprint, placed_levels
from buildingsketch.systems import System


class WidgetSystem(System):
    name = "widgets"
    grab_radius = 0.03

    def __init__(self, engine):
        super().__init__(engine)
        self._known: set[int] = set()
        self._widgets: list[int] = []  # widget entities in creation order
        self._grab: tuple[int, np.ndarray, tuple] | None = None  # widget, pinch start, pose before
        engine.events.subscribe("block_generated", self._on_block)

    def _on_block(self, block: int) -> None:
        if block in self._known:
            return
        self._known.add(block)
        for kind in ("move", "rotate"):
            self._widgets.append(esper.create_entity(Widget(kind=kind, target=block)))

    def handle_position(self, w: Widget) -> np.ndarray:
        p = esper.component_for_entity(w.target, Primitive)
        tr = esper.component_for_entity(w.target, Transform)
        fp = placed_footprint(p, tr)
        top = placed_levels(p, tr)[1]
        if w.kind == "move":
            c = fp.mean(axis=0)
            return np.array([c[0], top, c[1]])
        return np.array([fp[0][0], top, fp[0][1]])

    def process(self, dt: float) -> None:
        s = self.session
        if s.mode != "move":
            return
        st = s.pinch.get(self.engine.config.drawing_hand)
        if st is None:
            return
        if self._grab is None:
            if st.started and st.point is not None:
                best, best_d = None, self.grab_radius
                for we in self._widgets:
                    w = esper.component_for_entity(we, Widget)
                    if not esper.component_for_entity(w.target, Primitive).alive:
                        continue
                    d = float(np.linalg.norm(self.handle_position(w) - st.point))
                    if d < best_d:
                        best, best_d = we, d
                if best is not None:
                    w = esper.component_for_entity(best, Widget)
                    tr = esper.component_for_entity(w.target, Transform)
                    w.grabbed, w.grab_origin = True, tuple(float(x) for x in st.point)
                    self._grab = (best, st.point.copy(), (tr.translation, tr.yaw))
            return
        we, start, before = self._grab
        w = esper.component_for_entity(we, Widget)
        tr = esper.component_for_entity(w.target, Transform)
        if st.pinched and st.point is not None:
            if w.kind == "move":
                d = st.point - start
                tr.translation = tuple(float(before[0][i] + d[i]) for i in range(3))
            else:
                p = esper.component_for_entity(w.target, Primitive)
                c = pivot(p)[[0, 2]] + np.array([before[0][0], before[0][2]])
                a0 = math.atan2(start[2] - c[1], start[0] - c[0])
                a1 = math.atan2(st.point[2] - c[1], st.point[0] - c[0])
                tr.yaw = float(before[1] - (a1 - a0))
            esper.component_for_entity(w.target, Primitive).dirty = True
            s.redraw.append(w.target)
        if not st.pinched:
            w.grabbed, w.grab_origin = False, None
            self._grab = None
            after = (tr.translation, tr.yaw)
            if after != before:
                self.engine.commands.push(MoveBlock(w.target, before, after))
