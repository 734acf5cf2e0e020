"""Clean example strokes for `arch`, in BuildingSketch's stroke language.

One open stroke in a vertical plane shaped like an upside-down U: a straight leg up from the
ground, a rounded top (a half circle or a slightly flattened / raised half ellipse) and a straight
leg back down to the ground. Unlike the built-in `dome` (a bare ∩ arc), the legs are long: at
least as long as the arch is wide. Float32 (N, 3) workspace metres, Y up, 5-60 cm tall, random
yaw and x, z within +-0.3 m, drawn in either direction, sampled at about 90 Hz by a hand that
slows down at both ends and a little where the legs meet the curve. No jitter (clean).
"""
from __future__ import annotations

import numpy as np

HZ = 90.0


def _polyline(uv_parts: list[np.ndarray]) -> np.ndarray:
    return np.concatenate([p if i == 0 else p[1:] for i, p in enumerate(uv_parts)])


def _line(a, b, step=0.001) -> np.ndarray:
    a, b = np.asarray(a, float), np.asarray(b, float)
    n = max(2, int(np.ceil(np.linalg.norm(b - a) / step)) + 1)
    return a + (b - a) * np.linspace(0.0, 1.0, n)[:, None]


def _sample(dense: np.ndarray, slow_at: list[float], rng: np.random.Generator, size: float) -> np.ndarray:
    """Resample a dense (M, 3) path at 90 Hz with a hand speed that drops near `slow_at`
    (arc-length positions) and at both ends."""
    seg = np.linalg.norm(np.diff(dense, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = float(s[-1])
    speed = rng.uniform(0.8, 1.6) * size + 0.05
    brake = max(0.006, 0.05 * size) * rng.uniform(0.7, 1.3)
    stops = np.array([0.0, total] + list(slow_at))
    slow = np.array([rng.uniform(0.15, 0.35)] * 2 + [rng.uniform(0.5, 0.8)] * len(slow_at))
    dist = np.abs(s[:, None] - stops[None, :])
    factor = np.min(slow + (1.0 - slow) * (1.0 - np.exp(-dist / brake)), axis=1)
    v = speed * factor
    t = np.concatenate([[0.0], np.cumsum(seg * 0.5 * (1.0 / v[:-1] + 1.0 / v[1:]))])
    ts = np.arange(int(np.floor(t[-1] * HZ)) + 1) / HZ
    if ts[-1] < t[-1]:
        ts = np.append(ts, t[-1])
    return np.stack([np.interp(ts, t, dense[:, k]) for k in range(3)], axis=1).astype(np.float32)


def arch(rng: np.random.Generator) -> list[np.ndarray]:
    """One ∩ stroke with straight legs down to the ground (y = 0)."""
    height = rng.uniform(0.05, 0.6)  # the drawing's largest dimension
    width = height * rng.uniform(0.3, 0.55)  # legs = height - rise >= width
    a = width / 2.0
    rise = a * rng.uniform(0.7, 1.15)
    spring = height - rise
    left = _line((-a, 0.0), (-a, spring))
    ang = np.linspace(np.pi, 0.0, max(16, int(np.ceil(np.pi * max(a, rise) / 0.001))) + 1)
    top = np.stack([a * np.cos(ang), spring + rise * np.sin(ang)], axis=1)
    right = _line((a, spring), (a, 0.0))
    uv = _polyline([left, top, right])
    slow_at = [spring, spring + float(np.sum(np.linalg.norm(np.diff(top, axis=0), axis=1)))]
    if rng.random() < 0.5:  # drawn right to left
        total = float(np.sum(np.linalg.norm(np.diff(uv, axis=0), axis=1)))
        uv = uv[::-1]
        slow_at = [total - x for x in slow_at[::-1]]
    yaw = rng.uniform(0.0, 2.0 * np.pi)
    c, s = np.cos(yaw), np.sin(yaw)
    x0, z0 = rng.uniform(-0.3, 0.3, 2)
    world = np.stack([x0 + c * uv[:, 0], uv[:, 1], z0 - s * uv[:, 0]], axis=1)
    return [_sample(world, slow_at, rng, size=height)]
