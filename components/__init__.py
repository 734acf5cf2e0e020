"""Plain-data components held in each engine's esper world.

Components carry data only; behaviour lives in systems (buildingsketch.systems). Systems change
components in place and flip flags rather than adding and removing marker components, because
every add/remove clears esper's query caches (see docs/architecture.md).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from buildingsketch.engine.mesh import Mesh


def _f32(a) -> np.ndarray:
    return np.asarray(a, dtype=np.float32).reshape(-1, 3)


@dataclass
class Stroke:
    """One pinch-held polyline. `points` are the processed points (pipeline output),
    `raw` the unfiltered samples; both float32 (N, 3) in workspace metres."""

    points: np.ndarray
    times: np.ndarray  # float64 (N,), seconds of simulation time
    hand: str = "right"
    state: str = "drawing"  # drawing | done | consumed (turned into a block) | deleted
    raw: np.ndarray | None = None
    closed: bool = False
    order: int = 0  # global drawing order (monotonic), for deterministic iteration
    rejected: bool = False  # part of a Generate that was rejected: kept, shown marked
    # While drawing: (t, pinch point, raw point) samples appended per frame; arrays on finish.
    samples: list = field(default_factory=list)

    def __post_init__(self):
        self.points = _f32(self.points)
        self.times = np.asarray(self.times, dtype=np.float64).reshape(-1)
        if self.raw is None:
            self.raw = self.points
        else:
            self.raw = _f32(self.raw)


@dataclass
class Transform:
    """Rigid placement of a block: translation (x, y, z) and yaw about +Y in radians.
    Block meshes are stored in world coordinates at generation; moving a block updates
    the transform and the mesh is re-placed from `Primitive.mesh_local`."""

    translation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw: float = 0.0


@dataclass
class Appearance:
    floor_height: float = 3.0  # metres, real-world (model scale applies)
    window: str = "rect"  # rect | arched | ribbon | none
    wall: str = "brick"  # brick | concrete | stucco | glass | wood

    def as_dict(self) -> dict[str, Any]:
        return {"floor_height": float(self.floor_height), "window": self.window, "wall": self.wall}


@dataclass
class Primitive:
    """A generated building block."""

    block_type: str
    params: dict[str, Any]
    mesh: Mesh
    footprint: np.ndarray  # float64 (K, 2) x,z counter-clockwise seen from above
    base_y: float
    top_y: float
    confidence: float = 0.0
    stroke_ids: tuple[int, ...] = ()
    appearance: Appearance = field(default_factory=Appearance)
    timings_ms: dict[str, float] = field(default_factory=dict)
    alive: bool = True
    dirty: bool = True  # renderer re-uploads when True
    entry: int = 0  # the Generate press (or sketch entry) that made it, counted from 1


@dataclass
class Hierarchy:
    """Place of a block in its building's hierarchy tree (BuildingSketch Fig. 7)."""

    parent: int | None = None  # the block it rests on or is attached to (None: a tree's root)
    children: list[int] = field(default_factory=list)
    tree: int = 0  # the root block's id
    attached_to: int | None = None  # the block its generator attached it to (a hint, kept)
    support: str = "ground"  # ground | block (rests on its parent) | attached (beside it) | none
    floating: bool = False  # nothing under it and not attached: flagged, never silently


@dataclass
class Widget:
    """A move/rotate handle attached to a block (Move mode)."""

    kind: str  # move | rotate
    target: int
    grabbed: bool = False
    grab_origin: tuple[float, float, float] | None = None


@dataclass
class Rejection:
    """A Generate press that produced no block; the strokes stay for the user to fix."""

    entry: int
    reason: str
    stroke_ids: tuple[int, ...] = ()
    # "unrecognized" | "rejected" (the generator said why: the user's to fix) |
    # "plugin_error" (a plug-in bug or invalid output: not the user's fault)
    kind: str = "rejected"


@dataclass
class Opening:
    """A window or door cut into one of a block's walls (docs/openings.md). `outline` is in
    facade-local coordinates: (u, v) with u 0..1 left to right across wall `face` seen from
    outside (beyond, onto the next walls of a curved facade) and v 0..1 bottom to top, so the
    opening survives regeneration and moves."""

    face: int
    kind: str  # window | door
    shape: str  # rect | triangle | circle | custom
    outline: list  # [[u, v], ...] counter-clockwise seen from outside
    source: str = "sketch"  # sketch | image
    entry: int = 0  # the Generate press (or sketch entry) that cut it; 0 from the API
    # the facade grammar's openings it took the place of: [face, "window" | "door"] each
    replaces: list = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return {"face": int(self.face), "kind": self.kind, "shape": self.shape,
                "outline": [[float(u), float(v)] for u, v in self.outline], "source": self.source,
                "entry": int(self.entry), "replaces": [[int(f), str(k)] for f, k in self.replaces]}


@dataclass
class Openings:
    """The openings cut into a block, oldest first (every block has this component; most have
    none). The block's mesh already has them cut; regeneration cuts them again."""

    items: list[Opening] = field(default_factory=list)
