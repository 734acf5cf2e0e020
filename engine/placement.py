"""Where a block is: its generated geometry moved by its Transform (pure functions)."""
from __future__ import annotations

import numpy as np

from buildingsketch.components import Primitive, Transform
from buildingsketch.engine.mesh import Mesh


def pivot(p: Primitive) -> np.ndarray:
    """Blocks rotate about the vertical axis through their footprint's centroid."""
    fp = np.asarray(p.footprint, dtype=np.float64)
    c = fp.mean(axis=0) if len(fp) else np.zeros(2)
    return np.array([c[0], 0.0, c[1]])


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
