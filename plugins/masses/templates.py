"""Stroke templates for the built-in masses (see /work/shared/specs/stroke-language.md).

Each `f(rng) -> list[np.ndarray]` returns clean strokes (float32 (N, 3), metres, Y up): one closed,
horizontal top outline at y in [0.05, 0.6] drawn 5-60 cm across at a random yaw and position,
then 0-4 downward strokes from the outline (30% of samples have none). `*_with_labels(rng)`
returns `(strokes, labels)` with per-point labels for strokes[0] (0 corner, 1 line, 2 curve):
ground truth for the segmenter.
"""
from __future__ import annotations

import numpy as np

from buildingsketch.engine.geometry.templates import (CURVE, LINE, arclength, corner_labels, densify,
                                            downward_strokes, position, sample, yaw_matrix)


def _n_down(rng: np.random.Generator) -> int:
    return 0 if rng.random() < 0.3 else int(rng.integers(1, 5))


def _place(rng, loop_uw: np.ndarray, top_y: float) -> np.ndarray:
    """Closed 2-D loop (M, 2) in local (u, w) -> world (M, 3) at height top_y, random yaw and x, z."""
    yaw = rng.uniform(0, 2 * np.pi)
    x, z = position(rng)
    p = np.stack([loop_uw[:, 0], np.zeros(len(loop_uw)), loop_uw[:, 1]], 1) @ yaw_matrix(yaw).T
    p += np.array([x, top_y, z])
    return p


def _start_and_direction(rng, dense: np.ndarray, labels: np.ndarray, corner_idx: np.ndarray):
    """Start the loop at a random point (closed: last point == first), either direction."""
    m = len(dense) - 1  # dense[-1] == dense[0]
    k = int(rng.integers(0, m))
    order = np.concatenate([np.arange(k, m), np.arange(0, k + 1)])
    if rng.random() < 0.5:
        order = order[::-1]
    pos = np.empty(m, dtype=np.int64)
    pos[order[:-1]] = np.arange(m)
    new_corners = np.sort(pos[corner_idx % m])
    return dense[order], labels[order], new_corners


def _outline(rng, kind: str, top_y: float):
    """Returns (dense world path (M,3), dense labels (M,), corner indices, size)."""
    if kind == "cuboid":
        L = rng.uniform(0.05, 0.6)
        aspect = rng.uniform(1.0, 4.0)
        W = max(L / aspect, 0.02)
        if rng.random() < 0.5:
            L, W = W, L
        v = np.array([[-L / 2, -W / 2], [L / 2, -W / 2], [L / 2, W / 2], [-L / 2, W / 2], [-L / 2, -W / 2]])
        dense, vidx = densify(v)
        corner_idx = vidx[:4]
        size = max(L, W)
        s = arclength(dense)
        per = s[-1]
        lab = corner_labels(s, s[corner_idx], np.full(len(dense), LINE), 0.04 * min(L, W) + 0.01 * per, per)
    elif kind == "cylinder":
        a = rng.uniform(0.025, 0.3)
        b = a / rng.uniform(1.0, 2.5)
        if rng.random() < 0.5:
            a, b = b, a
        per = np.pi * (3 * (a + b) - np.sqrt((3 * a + b) * (a + 3 * b)))
        n = max(64, int(per / 0.001))
        t = np.linspace(0, 2 * np.pi, n + 1)
        dense = np.stack([a * np.cos(t), b * np.sin(t)], 1)
        corner_idx = np.zeros(0, dtype=np.int64)
        size = 2 * max(a, b)
        lab = np.full(len(dense), CURVE, dtype=np.int8)
    else:
        raise ValueError(kind)
    world = _place(rng, dense, top_y)
    return world, lab, corner_idx, size


def freeform_outline(rng: np.random.Generator):
    """A free closed 2-D outline: a star-shaped polygon of 3-8 corners whose edges are straight
    or bulging arcs, with 5+ corners or straight edges mixed with curved runs. Returns
    (dense (M, 2) closed, labels (M,), corner indices, size)."""
    while True:
        n = int(rng.choice([3, 4, 5, 6, 7, 8], p=[0.12, 0.2, 0.22, 0.2, 0.14, 0.12]))
        curved = rng.random(n) < rng.uniform(0.15, 0.6)
        if n < 5 and (curved.all() or not curved.any()):
            if n == 3 and not curved.any() and rng.random() < 0.5:
                pass  # plain triangle: closed, not a rectangle, not smooth
            else:
                continue
        # star-shaped polygon: angles with a minimum gap, radii 0.55-1
        gaps = rng.uniform(0.5, 1.5, n)
        ang = np.cumsum(gaps / gaps.sum() * 2 * np.pi) + rng.uniform(0, 2 * np.pi)
        rad = rng.uniform(0.55, 1.0, n)
        v = np.stack([rad * np.cos(ang), rad * np.sin(ang)], 1)
        # interior angles must be clearly corners (not nearly straight), edges not tiny
        e = np.roll(v, -1, 0) - v
        el = np.linalg.norm(e, axis=1)
        if el.min() < 0.25 * el.max():
            continue
        ein = np.roll(e, 1, 0)
        cosang = np.sum(-ein * e, 1) / (np.linalg.norm(ein, axis=1) * el)
        turn = np.degrees(np.arccos(np.clip(cosang, -1, 1)))  # interior angle
        if (turn > 150).any():
            continue
        break
    return _freeform_build(rng, n, v, curved)


def _tangent_turn_ok(pieces, min_turn_deg: float = 40.0) -> bool:
    """Every junction of consecutive pieces turns by at least min_turn_deg (a visible corner)."""
    n = len(pieces)
    for i in range(n):
        a, b = pieces[i], pieces[(i + 1) % n]
        t0 = a[-1] - a[-4]
        t1 = b[3] - b[0]
        c = np.dot(t0, t1) / (np.linalg.norm(t0) * np.linalg.norm(t1) + 1e-12)
        if np.degrees(np.arccos(np.clip(c, -1, 1))) < min_turn_deg:
            return False
    return True


def _freeform_build(rng, n, v, curved):
    size_target = rng.uniform(0.05, 0.6)
    pieces, labs = [], []
    for i in range(n):
        a, b = v[i], v[(i + 1) % n]
        if curved[i]:
            chord = b - a
            L = np.linalg.norm(chord)
            sag = L * rng.uniform(0.15, 0.4) * (1 if rng.random() < 0.75 else -1)
            # circular arc through a, b with sagitta sag (positive bulges outward for CCW)
            normal = np.array([chord[1], -chord[0]]) / L  # right of a->b = outward for CCW
            R = (L * L / 4 + sag * sag) / (2 * abs(sag))
            mid = (a + b) / 2
            centre = mid - normal * np.sign(sag) * (R - abs(sag))
            a0 = np.arctan2(*(a - centre)[::-1])
            half = np.arcsin(min(1.0, L / (2 * R)))
            span = 2 * half if abs(sag) <= R else 2 * np.pi - 2 * half
            # choose the direction that passes through the bulge point
            bulge = mid + normal * sag
            ab = np.arctan2(*(bulge - centre)[::-1])
            d = (ab - a0 + np.pi) % (2 * np.pi) - np.pi
            direction = 1.0 if d > 0 else -1.0
            m = max(16, int(span * R * size_target / 2 / 0.001))
            t = a0 + direction * np.linspace(0, span, m + 1)
            seg = np.stack([centre[0] + R * np.cos(t), centre[1] + R * np.sin(t)], 1)
            seg[0], seg[-1] = a, b
            lab = CURVE
        else:
            seg, _ = densify(np.stack([a, b]), step=0.002 / max(size_target, 0.05))
            lab = LINE
        pieces.append(seg[:-1])
        labs.append(np.full(len(seg) - 1, lab, dtype=np.int8))
    if not _tangent_turn_ok([np.vstack([p, v[(i + 1) % n][None]]) for i, p in enumerate(pieces)]):
        return freeform_outline(rng)  # a corner got smoothed away by its arcs: draw another
    dense = np.concatenate(pieces + [v[:1]])
    lab = np.concatenate(labs + [labs[0][:1]])
    corner_idx = np.cumsum([0] + [len(p) for p in pieces[:-1]])
    # scale to the drawing size
    ext = np.ptp(dense, axis=0).max()
    dense = dense * (size_target / ext)
    s = arclength(dense)
    per = s[-1]
    seglen = np.diff(np.append(s[corner_idx], per))
    prevlen = np.roll(seglen, 1)
    radius = np.minimum(0.025 * per, 0.3 * np.minimum(seglen, prevlen))
    lab = corner_labels(s, s[corner_idx], lab, radius, per)
    return dense, lab, corner_idx, size_target


def _mass(rng, kind: str, with_labels: bool):
    top_y = rng.uniform(0.05, 0.6)
    if kind == "freeform":
        dense2, lab, corner_idx, size = freeform_outline(rng)
        dense = _place(rng, dense2, top_y)
    else:
        dense, lab, corner_idx, size = _outline(rng, kind, top_y)
    dense, lab, corner_idx = _start_and_direction(rng, dense, lab, corner_idx)
    top, top_lab = sample(dense, corner_idx, rng, size=size, labels=lab, closed=True)
    top[:, 1] = np.float32(top_y)
    m_corner = None
    if len(corner_idx):
        m_corner = [int(np.argmin(np.linalg.norm(top - dense[c].astype(np.float32), axis=1)))
                    for c in corner_idx]
    strokes = [top] + downward_strokes(rng, top.astype(np.float64), top_y, _n_down(rng), m_corner)
    if with_labels:
        return strokes, top_lab
    return strokes


def cuboid(rng: np.random.Generator) -> list[np.ndarray]:
    """Rectangle top outline (aspect 1:1 to 1:4), sharp corners, plus 0-4 downward strokes."""
    return _mass(rng, "cuboid", False)


def cylinder(rng: np.random.Generator) -> list[np.ndarray]:
    """Circle or ellipse top outline (aspect up to 1:2.5), plus 0-4 downward strokes."""
    return _mass(rng, "cylinder", False)


def freeform(rng: np.random.Generator) -> list[np.ndarray]:
    """Free closed top outline (straight and curved runs, 3-8 corners), plus 0-4 downward strokes."""
    return _mass(rng, "freeform", False)


def cuboid_with_labels(rng: np.random.Generator):
    return _mass(rng, "cuboid", True)


def cylinder_with_labels(rng: np.random.Generator):
    return _mass(rng, "cylinder", True)


def freeform_with_labels(rng: np.random.Generator):
    """`(strokes, labels)`: like `freeform`, with int8 per-point labels for strokes[0]."""
    return _mass(rng, "freeform", True)
