"""Stroke template for the built-in stairs (see /work/shared/specs/stroke-language.md).

`stairs(rng)` returns one open wave stroke, zig-zag or sine with 2-6 periods, drawn in a vertical
plane beside a facade: it climbs upward (axis within +-25 degrees of vertical) while swinging
left and right, like switchback flights seen from the front. 5-60 cm tall, random yaw, x, z
within +-0.3 m, starting at y in [0, 0.3].
"""
from __future__ import annotations

import numpy as np

from buildingsketch.engine.geometry.templates import densify, position, sample, to_world


def stairs(rng: np.random.Generator) -> list[np.ndarray]:
    yaw = rng.uniform(0, 2 * np.pi)
    x, z = position(rng)
    length = rng.uniform(0.05, 0.6)
    periods = float(rng.integers(2, 7)) if rng.random() < 0.7 else rng.uniform(2.0, 6.0)
    amp = length / periods * rng.uniform(0.35, 1.0)  # half swing width
    tilt = np.radians(rng.uniform(-25, 25))
    zigzag = rng.random() < 0.5
    if zigzag:
        k = int(round(periods * 2))
        t = np.arange(k + 1) / k
        sway = np.where(np.arange(k + 1) % 2 == 0, -amp, amp)
        along = t * length
        uv = np.stack([sway, along], 1)
        dense, vidx = densify(uv)
        corners = list(vidx[1:-1])
    else:
        t = np.linspace(0, 1, max(200, int(length / 0.001)))
        uv = np.stack([amp * np.sin(2 * np.pi * periods * t), t * length], 1)
        dense = uv
        corners = []
    # tilt the wave axis in its plane
    c, s = np.cos(tilt), np.sin(tilt)
    dense = dense @ np.array([[c, s], [-s, c]])
    if rng.random() < 0.5:
        dense = dense[::-1]
        corners = [len(dense) - 1 - i for i in corners]
    base = rng.uniform(0.0, 0.3)
    dense = dense - np.array([0.0, dense[:, 1].min()])
    p3 = np.stack([dense[:, 0], dense[:, 1], np.zeros(len(dense))], 1)
    return [sample(to_world(p3, yaw, np.array([x, base, z])), corners, rng, size=length)]
