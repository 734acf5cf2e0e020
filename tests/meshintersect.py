"""Test helper: does a closed triangle mesh cross itself? (manifold3d and trimesh check topology
and winding, not that the surface never passes through itself; a mesh built directly, without a
boolean, needs this too.)"""
from __future__ import annotations

import numpy as np


def crossing_pairs(mesh, limit: int = 10, chunk: int = 256) -> list[tuple[int, int]]:
    """Up to `limit` pairs of triangles that share no vertex and whose interiors cross (an edge
    of one passes strictly through the other). Coplanar overlaps are not looked for."""
    V = np.asarray(mesh.vertices, dtype=np.float64)
    F = np.asarray(mesh.faces, dtype=np.int64)
    T = V[F]  # (N, 3, 3)
    lo, hi = T.min(axis=1), T.max(axis=1)
    order = np.argsort(lo[:, 0], kind="stable")  # sweep along x
    F, T, lo, hi = F[order], T[order], lo[order], hi[order]
    scale = float(np.abs(V).max()) or 1.0
    eps = 1e-9 * scale
    n = len(F)
    found: list[tuple[int, int]] = []
    for s in range(0, n, chunk):
        e = min(n, s + chunk)
        stop = int(np.searchsorted(lo[:, 0], hi[s:e, 0].max(), side="right"))
        cand = np.arange(s, max(stop, e))
        # boxes that overlap (strictly: triangles that only touch along a shared plane of
        # their boxes are neighbours, not crossings), pairs i < j only
        ov = ((lo[s:e, None, :] < hi[None, cand, :] - eps) & (hi[s:e, None, :] > lo[None, cand, :] + eps)).all(axis=2)
        ov &= np.arange(s, e)[:, None] < cand[None, :]
        a, b = np.nonzero(ov)
        a, b = a + s, cand[b]
        if not len(a):
            continue
        share = (F[a][:, :, None] == F[b][:, None, :]).any(axis=(1, 2))
        a, b = a[~share], b[~share]
        if not len(a):
            continue
        hit = _edges_cross(T[a], T[b], eps) | _edges_cross(T[b], T[a], eps)
        for i, j in zip(a[hit], b[hit]):
            found.append((int(order[i]), int(order[j])))
            if len(found) >= limit:
                return found
    return found


def _edges_cross(P, Q, eps):
    """Per pair: does an edge of triangle P pass strictly through the interior of triangle Q?"""
    q0, q1, q2 = Q[:, 0], Q[:, 1], Q[:, 2]
    nq = np.cross(q1 - q0, q2 - q0)
    ln = np.linalg.norm(nq, axis=1)
    ok = ln > 0
    nq = nq / np.maximum(ln, 1e-300)[:, None]
    out = np.zeros(len(P), dtype=bool)
    for u, v in ((0, 1), (1, 2), (2, 0)):
        a, b = P[:, u], P[:, v]
        da = ((a - q0) * nq).sum(1)
        db = ((b - q0) * nq).sum(1)
        cross = ok & (((da > eps) & (db < -eps)) | ((da < -eps) & (db > eps)))
        t = da / np.where(cross, da - db, 1.0)
        x = a + t[:, None] * (b - a)
        # strictly inside Q: on the inner side of all three edges, by more than eps
        inside = np.ones(len(P), dtype=bool)
        for c0, c1 in ((q0, q1), (q1, q2), (q2, q0)):
            edge = c1 - c0
            side = (np.cross(edge, x - c0) * nq).sum(1) / np.maximum(np.linalg.norm(edge, axis=1), 1e-300)
            inside &= side > eps
        out |= cross & inside
    return out
