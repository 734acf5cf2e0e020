"""Render system: hands changed meshes to the engine's renderer, then draws a frame.

Works on change: only blocks listed in `session.dirty_blocks` (structural changes) or
`session.redraw` (a block dragged by a widget) are re-uploaded. Headless tools (replay, tests,
bench) run without a renderer, and this system then costs nothing. A renderer is any object with
`update_block(entity, mesh, alive, wall=...)` (wall: the block's wall kind, whose colour the
renderer bakes in) and `draw(engine)`. One with a `preview` (engine/render/preview.py, the desktop
app's) has it updated first: the faded block the ink looks like, which reads the world and never
enters it (no entity, no command, nothing in the digest or the recording).
"""
from __future__ import annotations

import esper

from buildingsketch.components import Primitive, Transform
from buildingsketch.engine.palette import wall_kind
from buildingsketch.engine.placement import pose
from buildingsketch.systems import System


class RenderSystem(System):
    name = "render"

    def process(self, dt: float) -> None:
        s = self.session
        changed = list(dict.fromkeys(s.dirty_blocks + s.redraw))
        s.dirty_blocks.clear()
        s.redraw.clear()
        r = self.engine.renderer
        if r is None:
            return
        preview = getattr(r, "preview", None)
        if preview is not None:  # the live preview reads the world, writes only to the renderer
            preview.update(self.engine)
        for e in changed:
            p = esper.component_for_entity(e, Primitive)
            r.update_block(e, p.mesh, p.alive, wall=wall_kind(p.appearance),
                           pose=pose(p, esper.component_for_entity(e, Transform)))
            p.dirty = False
        r.draw(self.engine)
