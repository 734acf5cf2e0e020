"""Widget system: move and rotate handles, active in Move mode.

Each alive block has a move handle (top centre) and a rotate handle (at its first footprint
corner, on top). In Move mode, pinching within `grab_radius` of a handle grabs it; while held the
block and its subtree (what rests on it) follow the pinch point (move: translation, rotate: yaw
about the grabbed block's footprint centroid), never below the ground. On release the gesture
goes to the snapping system (`session.move_releases`), which settles it and records one
MoveBlocks command, so one undo puts the whole subtree back.
"""
from __future__ import annotations

import math

import esper
import numpy as np

from buildingsketch.components import Primitive, Transform, Widget
from buildingsketch.engine.commands import subtree
from buildingsketch.engine.placement import group_poses, pivot, placed_footprint, placed_levels
from buildingsketch.systems import System


class WidgetSystem(System):
    name = "widgets"
    grab_radius = 0.03

    def __init__(self, engine):
        super().__init__(engine)
        self._known: set[int] = set()
        self._widgets: list[int] = []  # widget entities in creation order
        self._grab: tuple[int, np.ndarray, tuple] | None = None  # widget, pinch start, pose before
        self._at: dict[int, tuple] = {}  # block -> (pose key, move handle, rotate handle, footprint)
        engine.events.subscribe("block_generated", self._on_block)

    def _on_block(self, block: int) -> None:
        if block in self._known:
            return
        self._known.add(block)
        for kind in ("move", "rotate"):
            self._widgets.append(esper.create_entity(Widget(kind=kind, target=block)))

    def handle_position(self, w: Widget) -> np.ndarray:
        """Where the handle is: kept per block until its pose or geometry changes (a pinch
        looks at every handle, which with 1,000 blocks took ~20 ms placing each again)."""
        p = esper.component_for_entity(w.target, Primitive)
        tr = esper.component_for_entity(w.target, Transform)
        key = (tr.translation, tr.yaw, id(p.footprint), p.base_y, p.top_y)
        hit = self._at.get(w.target)
        if hit is None or hit[0] != key:
            fp = placed_footprint(p, tr)
            top = placed_levels(p, tr)[1]
            c = fp.mean(axis=0)
            # the footprint is held with its id so that the id is not reused while kept
            hit = self._at[w.target] = (key, np.array([c[0], top, c[1]]), np.array([fp[0][0], top, fp[0][1]]),
                                        p.footprint)
        return (hit[1] if w.kind == "move" else hit[2]).copy()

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
                    w.grabbed, w.grab_origin = True, tuple(float(x) for x in st.point)
                    before = {e: (esper.component_for_entity(e, Transform).translation,
                                  esper.component_for_entity(e, Transform).yaw) for e in subtree(w.target)}
                    self._grab = (best, st.point.copy(), before)
            return
        we, start, before = self._grab
        w = esper.component_for_entity(we, Widget)
        if st.pinched and st.point is not None:
            p = esper.component_for_entity(w.target, Primitive)
            t0 = before[w.target][0]
            c = pivot(p)[[0, 2]] + np.array([t0[0], t0[2]])
            if w.kind == "move":
                shift, dyaw = st.point - start, 0.0
            else:
                a0 = math.atan2(start[2] - c[1], start[0] - c[0])
                a1 = math.atan2(st.point[2] - c[1], st.point[0] - c[0])
                shift, dyaw = np.zeros(3), float(-(a1 - a0))
            drag_subtree(before, shift, dyaw, c)
            s.redraw.extend(before)
        if not st.pinched:
            w.grabbed, w.grab_origin = False, None
            self._grab = None
            s.move_releases.append((w.target, before))


def drag_subtree(before: dict, shift, dyaw: float, center) -> None:
    """Place every block of a grabbed subtree: its pose before the gesture, turned by `dyaw`
    about `center` and shifted, lifted as a whole so that nothing goes below the ground."""
    poses = group_poses({e: (esper.component_for_entity(e, Primitive), pose) for e, pose in before.items()},
                        shift, dyaw, center)
    for e, (t, y) in poses.items():
        tr = esper.component_for_entity(e, Transform)
        tr.translation, tr.yaw = t, y
        esper.component_for_entity(e, Primitive).dirty = True
