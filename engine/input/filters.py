"""The 1€ filter (Casiez, Roussel & Vogel, CHI 2012) for 3D points with uneven frame timing.

A first-order low-pass whose cutoff rises with speed: at rest it removes tracker jitter
(`min_cutoff`), while moving it follows the hand with little lag (`beta` raises the cutoff per
m/s of speed). The speed itself is low-passed at `d_cutoff`. Pure numpy, deterministic; the
state is plain data so a detector can keep one per hand.
"""
from __future__ import annotations

import math

import numpy as np


def smoothing_factor(dt: float, cutoff: float) -> float:
    """alpha of a first-order low-pass at `cutoff` Hz for a step of `dt` seconds."""
    if dt <= 0.0:
        return 1.0
    r = 2.0 * math.pi * cutoff * dt
    return r / (r + 1.0)


class OneEuroFilter:
    """Vector 1€ filter. `filter(t, x)` returns the filtered x; `reset()` forgets the past."""

    def __init__(self, min_cutoff: float = 4.0, beta: float = 30.0, d_cutoff: float = 8.0):
        self.min_cutoff = float(min_cutoff)
        self.beta = float(beta)
        self.d_cutoff = float(d_cutoff)
        self.reset()

    def reset(self) -> None:
        self.t: float | None = None
        self.x: np.ndarray | None = None
        self.dx: np.ndarray | None = None

    def filter(self, t: float, x) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        if self.t is None or self.x is None:
            self.t, self.x, self.dx = float(t), x.copy(), np.zeros_like(x)
            return x.copy()
        dt = float(t) - self.t
        if dt <= 0.0:  # same or older time stamp: nothing to learn
            return self.x.copy()
        dx = (x - self.x) / dt
        a_d = smoothing_factor(dt, self.d_cutoff)
        self.dx = self.dx + a_d * (dx - self.dx)
        cutoff = self.min_cutoff + self.beta * float(np.linalg.norm(self.dx))
        a = smoothing_factor(dt, cutoff)
        self.x = self.x + a * (x - self.x)
        self.t = float(t)
        return self.x.copy()

    __call__ = filter


def filter_path(times, points, **params) -> np.ndarray:
    """Run a fresh 1€ filter over a whole (N, 3) path (benchmarks, tests)."""
    f = OneEuroFilter(**params)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return np.array([f(t, p) for t, p in zip(times, pts)]).reshape(-1, 3)
