"""Where a block is: its generated geometry moved by its Transform (pure functions)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from buildingsketch.components import Primitive, Transform
from buildingsketch.engine.geometry import snapping
from buildingsketch.engine.mesh import Mesh


def pivot(p: Primitive) -> np.ndarray:
    """Blocks rotate about the vertical axis through their footprint's centroid."""
    fp = np.asarray(p.footprint, dtype=np.float64)
    c = fp.mean(axis=0) if len(fp) else np.zeros(2)
    return np.array([c[0], 0.0, c[1]])


def pose(p: Primitive, tr: Transform) -> tuple:
    """(translation, yaw, pivot): how `placed_mesh` places the generated mesh (the renderer
    places its memoized vertex data the same way)."""
    return tr.translation, tr.yaw, pivot(p)


def placed_mesh(p: Primitive, tr: Transform) -> Mesh:
    if tr.translation == (0.0, 0.0, 0.0) and tr.yaw == 0.0:
        return p.mesh
    return p.mesh.transformed(tr.translation, tr.yaw, pivot(p))


def placed_footprint(p: Primitive, tr: Transform) -> np.ndarray:
    fp = np.asarray(p.footprint, dtype=np.float64).reshape(-1, 2)
    if tr.translation == (0.0, 0.0, 0.0) and tr.yaw == 0.0:
        return fp
    c, s = np.cos(tr.yaw), np.sin(tr.yaw)
    pv = pivot(p)[[0, 2]]
    v = fp - pv
    out = np.stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1]], axis=1) + pv
    return out + np.array([tr.translation[0], tr.translation[2]])


def placed_levels(p: Primitive, tr: Transform) -> tuple[float, float]:
    return float(p.base_y + tr.translation[1]), float(p.top_y + tr.translation[1])


def rotate_xz(v: np.ndarray, yaw: float) -> np.ndarray:
    """(x, z) vectors turned by `yaw` the way a Transform turns a block (x' = c x + s z)."""
    c, s = np.cos(yaw), np.sin(yaw)
    v = np.asarray(v, dtype=np.float64)
    return np.stack([c * v[..., 0] + s * v[..., 1], -s * v[..., 0] + c * v[..., 1]], axis=-1)


def moved_pose(p: Primitive, tr: Transform, shift, dyaw: float = 0.0, center=None) -> tuple[tuple[float, float, float], float]:
    """The pose of a block after its placed geometry is turned by `dyaw` about the vertical axis
    through `center` ((x, z); default its own pivot) and then shifted by `shift` (x, y, z): how a
    subtree moves with the block that is dragged or rotated."""
    pv = pivot(p)[[0, 2]]
    t = np.asarray(tr.translation, dtype=np.float64)
    here = pv + t[[0, 2]]  # where the pivot is now
    c = here if center is None else np.asarray(center, dtype=np.float64)
    there = rotate_xz(here - c, dyaw) + c
    d = np.asarray(shift, dtype=np.float64)
    new = (float(there[0] - pv[0] + d[0]), float(t[1] + d[1]), float(there[1] - pv[1] + d[2]))
    return new, float(tr.yaw + dyaw)


def group_poses(blocks: dict, shift, dyaw: float, center) -> dict:
    """Poses of a rigid group (a block and what rests on it), each block given as
    `id: (Primitive, (translation, yaw) to move from)`: turned by `dyaw` about `center`, shifted,
    then lifted as a whole so that no base goes below the ground (the ground is a floor)."""
    poses = {e: moved_pose(p, Transform(*pose), shift, dyaw, center) for e, (p, pose) in blocks.items()}
    low = min(p.base_y + poses[e][0][1] for e, (p, _pose) in blocks.items())
    if low < 0:
        poses = {e: ((t[0], t[1] - low, t[2]), y) for e, (t, y) in poses.items()}
    return poses


@dataclass(frozen=True)
class Placed:
    """A block's placed outline and levels, with its shapely polygon and its box
    (min x, y, z, max x, y, z) for quick contact queries."""

    footprint: np.ndarray
    base: float
    top: float
    polygon: object
    box: np.ndarray


class PlacedCache:
    """`Placed` per block, recomputed only when its pose or generated geometry changes (the
    snapping and hierarchy systems ask for every block around a change, every time)."""

    def __init__(self):
        self._hit: dict[int, tuple[tuple, Placed]] = {}

    def get(self, e: int, p: Primitive, tr: Transform) -> Placed:
        key = (tr.translation, tr.yaw, id(p.footprint), p.base_y, p.top_y)
        hit = self._hit.get(e)
        if hit is None or hit[0] != key:
            fp = placed_footprint(p, tr)
            b, t = placed_levels(p, tr)
            box = np.array([fp[:, 0].min(), b, fp[:, 1].min(), fp[:, 0].max(), t, fp[:, 1].max()])
            hit = self._hit[e] = (key, Placed(fp, b, t, snapping.polygon(fp), box))
        return hit[1]
