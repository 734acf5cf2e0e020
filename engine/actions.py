"""Scripted actions on existing blocks (the `sketch` file's action entries, benchmarks, tests):
the same paths the widgets and panels take, so a scripted move settles, snaps and undoes
exactly as a dragged one. Call inside nothing; each function switches to the engine's world
and queues work that the next frame's systems carry out."""
from __future__ import annotations

import numpy as np

from buildingsketch.components import Appearance, Primitive, Transform
from buildingsketch.engine.commands import DeleteBlock, subtree
from buildingsketch.engine.placement import pivot


def move_block(engine, block: int, by=(0.0, 0.0, 0.0), yaw: float = 0.0) -> None:
    """Drag `block` (and what rests on it) by `by` metres and turn it by `yaw` radians about its
    footprint centre, then release: the snapping system settles it on the next frame and
    records one command."""
    from buildingsketch.systems.widgets import drag_subtree

    with engine.active():
        before = {e: (engine.component(e, Transform).translation, engine.component(e, Transform).yaw)
                  for e in subtree(block)}
        p, tr = engine.component(block, Primitive), engine.component(block, Transform)
        c = pivot(p)[[0, 2]] + np.array([tr.translation[0], tr.translation[2]])
        drag_subtree(before, np.asarray(by, dtype=np.float64), float(yaw), c)
        engine.session.move_releases.append((block, before))


def delete_block(engine, block: int) -> None:
    with engine.active():
        engine.commands.push(DeleteBlock(block))


def restyle_block(engine, block: int, appearance: dict, entry: int = 0) -> None:
    """Apply an appearance (any of floor_height, window, wall) to one block: regenerated on the
    next frame as one undoable command."""
    p = engine.component(block, Primitive)
    new = Appearance(**{**p.appearance.as_dict(), **appearance})
    engine.session.restyle_requests.append((block, new, entry))


def cut_openings(engine, block_id: int, face: int, shapes: list[dict], source: str = "image") -> list[str]:
    """Cut windows and doors into facade `face` of a mass (edge k of its footprint, from vertex k
    to k+1, the footprint counter-clockwise from above) now, all as ONE undoable command.
    `shapes`: {"shape": "rect"|"triangle"|"circle"|"custom", "kind": "window"|"door",
    "outline": [[u, v], ...]} with u, v in 0..1 of the facade (u left to right seen from
    outside, v bottom to top of the wall). Returns a one-line reason for each shape refused
    (larger than the wall, past its edge, across a floor slab, overlapping another opening, a
    malformed shape); empty when every shape was cut. docs/openings.md has the contract."""
    from buildingsketch.systems.openings import cut_shapes

    if isinstance(block_id, bool) or not isinstance(block_id, (int, np.integer)):
        return [f"block {block_id!r} does not exist"]
    with engine.active():
        return cut_shapes(engine, int(block_id), face, shapes, source)
