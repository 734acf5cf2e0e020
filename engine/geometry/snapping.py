"""Contact and snapping between blocks (BuildingSketch §4.3): pure functions on footprints
((K, 2) x,z arrays, CCW from above) and levels (base, top). The snapping and hierarchy systems
call them; nothing here knows about the world.

- A block *rests on* another when its base is within `contact` of the other's top and their
  footprints overlap (by area, through shapely), and is *beside* it when their footprints are
  within `contact` of each other and their height ranges overlap.
- *Support*: a block whose base is within `fraction` of its own height of the ground or of the
  top of an overlapping block drops or lifts onto it exactly (the nearest such level).
- *Facade snap*: a mass whose facade is nearly parallel (within `angle_deg`) and close (within
  `distance`) to a neighbour's facade turns to be parallel and moves to be flush with it.
"""
from __future__ import annotations

import math

import numpy as np
import shapely

MIN_OVERLAP = 1e-7  # m²: footprints touching along an edge do not "overlap"


def polygon(fp: np.ndarray) -> shapely.Polygon:
    p = shapely.Polygon(np.asarray(fp, dtype=np.float64))
    return p if p.is_valid else shapely.make_valid(p).buffer(0)


def overlap_areas(fp: np.ndarray, others: list) -> np.ndarray:
    """Area of intersection of footprint `fp` with each shapely geometry in `others`."""
    if not others:
        return np.zeros(0)
    return shapely.area(shapely.intersection(polygon(fp), np.asarray(others, dtype=object)))


def distances(fp: np.ndarray, others: list) -> np.ndarray:
    if not others:
        return np.zeros(0)
    return shapely.distance(polygon(fp), np.asarray(others, dtype=object))


def support_offset(base: float, top: float, fp: np.ndarray, tops: np.ndarray, polys: list,
                   fraction: float) -> tuple[float, int | None]:
    """(dy, index) that puts the base exactly on the nearest support level within `fraction` ×
    height: index into `tops`/`polys` of the supporting block, or None for the ground (or for no
    support: then dy is 0 and the caller decides whether the block floats)."""
    window = fraction * max(top - base, 1e-9)
    best_dy, best_i = (-base if abs(base) <= window else None), None
    if len(tops):
        near = np.nonzero(np.abs(tops - base) <= window)[0]
        if len(near):
            areas = overlap_areas(fp, [polys[i] for i in near])
            for i, a in zip(near, areas):
                dy = float(tops[i] - base)
                if a > MIN_OVERLAP and (best_dy is None or abs(dy) < abs(best_dy)
                                        or (abs(dy) == abs(best_dy) and best_i is None)):
                    best_dy, best_i = dy, int(i)
    return (0.0, None) if best_dy is None else (best_dy, best_i)


def _edges(fp: np.ndarray):
    a = np.asarray(fp, dtype=np.float64)
    b = np.roll(a, -1, axis=0)
    d = b - a
    ln = np.linalg.norm(d, axis=1)
    keep = ln > 1e-9
    return a[keep], b[keep], d[keep] / ln[keep, None], ln[keep]


def facade_snap(fp: np.ndarray, pivot: np.ndarray, neighbours: list[np.ndarray], distance: float,
                angle_deg: float) -> tuple[float, np.ndarray] | None:
    """(dyaw, (dx, dz)) that makes the footprint's closest nearly-parallel edge flush with a
    neighbour's edge, rotating about `pivot` ((2,) x,z) by dyaw (the engine's yaw convention,
    placement.py) then translating; None when no facade is close enough."""
    best = None
    ea, eb, ed, el = _edges(fp)
    if not len(ea):
        return None
    for nfp in neighbours:
        na, nb, nd, nl = _edges(nfp)
        for j in range(len(na)):
            normal = np.array([nd[j, 1], -nd[j, 0]])  # outward for a CCW-from-above (x, z) outline
            cos = -(ed @ nd[j])  # facing facades of two CCW outlines run in opposite directions
            ok = cos >= math.cos(math.radians(angle_deg))
            if not ok.any():
                continue
            mid = 0.5 * (ea + eb)
            sd = (mid - na[j]) @ normal  # signed distance of each edge's middle from the line
            along = (mid - na[j]) @ nd[j]
            half = 0.5 * el * cos
            overlap = (along + half > 0) & (along - half < nl[j])  # the facades face each other
            cand = np.nonzero(ok & overlap & (np.abs(sd) <= distance))[0]
            for i in cand:
                score = abs(float(sd[i]))
                if best is None or score < best[0] - 1e-12:
                    best = (score, i, j, nd[j], normal, na[j])
    if best is None:
        return None
    _, i, j, ndir, normal, origin = best
    # the turn that makes edge i antiparallel (or parallel) to the neighbour's edge
    ang_e = math.atan2(ed[i, 1], ed[i, 0])
    ang_n = math.atan2(-ndir[1], -ndir[0])
    turn = (ang_n - ang_e + math.pi) % (2 * math.pi) - math.pi  # standard (counter-clockwise) angle
    dyaw = -turn  # placement.py's yaw turns the other way (x' = c x + s z)
    c, s = math.cos(dyaw), math.sin(dyaw)
    mid = 0.5 * (ea[i] + eb[i]) - pivot
    mid = np.array([c * mid[0] + s * mid[1], -s * mid[0] + c * mid[1]]) + pivot
    sd = float((mid - origin) @ normal)
    return dyaw, -sd * normal
