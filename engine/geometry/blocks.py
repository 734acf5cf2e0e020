"""Shapes of blocks already in the scene, as plug-ins read them (a roof fitting onto a mass, stairs
keeping clear of it). Public: third-party generators use these as the built-ins do."""
from __future__ import annotations

import numpy as np


def _rigid_2d(a, b):
    """The rotation and shift that best move points `a` onto `b` (Kabsch, 2D, no reflection)."""
    ca, cb = a.mean(0), b.mean(0)
    Hm = (a - ca).T @ (b - cb)
    U, _, Vt = np.linalg.svd(Hm)
    R = (U @ Vt).T
    if np.linalg.det(R) < 0:
        Vt[-1] *= -1
        R = (U @ Vt).T
    return R, cb - ca @ R.T


def top_outline(b) -> np.ndarray:
    """A block's top outline: params['top_outline'] moved like its footprint (blocks can be moved
    and rotated after generation), else the footprint."""
    fp = np.asarray(b.footprint, dtype=np.float64).reshape(-1, 2)
    params = b.params or {}
    tp, bp = params.get("top_outline"), params.get("base_outline")
    if tp is None or bp is None:
        return fp
    tp = np.asarray(tp, dtype=np.float64).reshape(-1, 2)
    bp = np.asarray(bp, dtype=np.float64).reshape(-1, 2)
    if len(bp) != len(fp) or len(bp) < 3 or len(tp) < 3:
        return fp
    if np.allclose(bp, fp, atol=1e-9):
        return tp
    R, t = _rigid_2d(bp, fp)
    return tp @ R.T + t
