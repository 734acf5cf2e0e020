"""Stroke templates for the built-in roofs (see /work/shared/specs/stroke-language.md).

Roofs are visible profiles drawn in a roughly vertical plane, at the height of a mass top
(base y in [0.05, 0.6]), 5-60 cm wide, at a random yaw and x, z within +-0.3 m. Each
`f(rng) -> list[np.ndarray]` returns clean float32 (N, 3) strokes, drawn from either side.
"""
from __future__ import annotations

import numpy as np

from buildingsketch.engine.geometry.templates import arc_points, densify, position, sample, to_world


def _frame(rng):
    yaw = rng.uniform(0, 2 * np.pi)
    x, z = position(rng)
    base_y = rng.uniform(0.05, 0.6)
    width = rng.uniform(0.05, 0.6)
    return yaw, np.array([x, base_y, z]), width


def _profile(rng, uv: np.ndarray, corners, yaw, origin, size) -> np.ndarray:
    """A profile polyline in the (u, y) plane -> one sampled world stroke, random direction."""
    dense, vidx = densify(uv)
    corner_idx = [vidx[i] for i in corners]
    if rng.random() < 0.5:
        dense = dense[::-1]
        corner_idx = [len(dense) - 1 - c for c in corner_idx]
    p3 = np.stack([dense[:, 0], dense[:, 1], np.zeros(len(dense))], 1)
    return sample(to_world(p3, yaw, origin), corner_idx, rng, size=size)


def _lambda_uv(rng, width):
    h = width * rng.uniform(0.25, 0.8)
    apex_u = width * rng.uniform(-0.12, 0.12)
    return np.array([[-width / 2, 0.0], [apex_u, h], [width / 2, 0.0]]), h


def gable(rng: np.random.Generator) -> list[np.ndarray]:
    """One Λ stroke: two straight slopes meeting at a sharp apex."""
    yaw, origin, w = _frame(rng)
    uv, _ = _lambda_uv(rng, w)
    return [_profile(rng, uv, [1], yaw, origin, w)]


def hip(rng: np.random.Generator) -> list[np.ndarray]:
    """One /‾\\ stroke: slope up, horizontal ridge 20-70% of the width, slope down."""
    yaw, origin, w = _frame(rng)
    ridge = w * rng.uniform(0.2, 0.7)
    h = w * rng.uniform(0.15, 0.5)
    off = (w - ridge) * rng.uniform(-0.15, 0.15)
    uv = np.array([[-w / 2, 0.0], [-ridge / 2 + off, h], [ridge / 2 + off, h], [w / 2, 0.0]])
    return [_profile(rng, uv, [1, 2], yaw, origin, w)]


def shed(rng: np.random.Generator) -> list[np.ndarray]:
    """One straight stroke sloped 10-45 degrees from horizontal."""
    yaw, origin, w = _frame(rng)
    slope = np.radians(rng.uniform(10, 45))
    L = w  # stroke length 5-60 cm
    uv = np.array([[-L / 2 * np.cos(slope), 0.0], [L / 2 * np.cos(slope), L * np.sin(slope)]])
    return [_profile(rng, uv, [], yaw, origin, L)]


def pyramid(rng: np.random.Generator) -> list[np.ndarray]:
    """Two Λ strokes in roughly perpendicular vertical planes, crossing at a shared apex."""
    yaw, origin, w = _frame(rng)
    h = w * rng.uniform(0.3, 0.8)
    w2 = w * rng.uniform(0.7, 1.3)
    uv1 = np.array([[-w / 2, 0.0], [0.0, h], [w / 2, 0.0]])
    uv2 = np.array([[-w2 / 2, 0.0], [0.0, h], [w2 / 2, 0.0]])
    yaw2 = yaw + np.pi / 2 + np.radians(rng.uniform(-15, 15))
    strokes = [_profile(rng, uv1, [1], yaw, origin, w), _profile(rng, uv2, [1], yaw2, origin, w2)]
    if rng.random() < 0.5:
        strokes.reverse()
    return strokes


def cone(rng: np.random.Generator) -> list[np.ndarray]:
    """Two straight strokes from a shared apex, down and outward, in one vertical plane."""
    yaw, origin, w = _frame(rng)
    h = w * rng.uniform(0.3, 1.0)
    apex = np.array([0.0, h])
    left = np.array([-w / 2 * rng.uniform(0.85, 1.15), 0.0])
    right = np.array([w / 2 * rng.uniform(0.85, 1.15), 0.0])
    s1 = _down(rng, apex, left, yaw, origin, w)
    s2 = _down(rng, apex, right, yaw, origin, w)
    return [s1, s2] if rng.random() < 0.5 else [s2, s1]


def _down(rng, apex, foot, yaw, origin, size):
    dense, _ = densify(np.stack([apex, foot]))
    p3 = np.stack([dense[:, 0], dense[:, 1], np.zeros(len(dense))], 1)
    return sample(to_world(p3, yaw, origin), [], rng, size=size)


def dome(rng: np.random.Generator) -> list[np.ndarray]:
    """One smooth ∩ arc: a half circle or half ellipse, no corner at the top."""
    yaw, origin, w = _frame(rng)
    a = w / 2
    b = a * rng.uniform(0.5, 1.3)
    uv = arc_points(np.array([0.0, 0.0]), a, b, 0.0, np.pi)
    if rng.random() < 0.5:
        uv = uv[::-1]
    p3 = np.stack([uv[:, 0], uv[:, 1], np.zeros(len(uv))], 1)
    return [sample(to_world(p3, yaw, origin), [], rng, size=w)]
