"""Benchmark of cutting one sketched opening into a 10-floor block (docs/openings.md).

A 10-floor cuboid (default appearance: ~100 grammar windows) is built through the engine; a
window loop is drawn on one of its facades and cut, then undone, repeatedly. Timed: what the
Generate press costs for it, finding the wall the loop is on (systems/openings.facade_loops),
classifying and beautifying it, the CSG cut and the command, p50 over the runs.
"""
from __future__ import annotations

import time

import numpy as np


def facade_loop(wall_a, wall_b, y0: float, y1: float, inset: float, rng, n: int = 120, jitter: float = 0.0003) -> np.ndarray:
    """A hand-drawn-looking rectangular loop on the vertical wall from (x, z) `wall_a` to
    `wall_b`, `inset` (0..0.5) of the wall's length in from each side, between heights y0, y1."""
    a, b = np.asarray(wall_a, dtype=np.float64), np.asarray(wall_b, dtype=np.float64)
    p, q = a + inset * (b - a), b - inset * (b - a)
    c = np.array([[p[0], y0, p[1]], [q[0], y0, q[1]], [q[0], y1, q[1]], [p[0], y1, p[1]]])
    seg = np.vstack([c, c[:1]])
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(seg, axis=0), axis=1))])
    t = np.linspace(0.0, s[-1], n)
    pts = np.column_stack([np.interp(t, s, seg[:, k]) for k in range(3)])
    return (pts + rng.normal(0.0, jitter, pts.shape)).astype(np.float32)


def run(n: int = 25) -> list[dict]:
    from buildingsketch.engine.bench.generation import _rect
    from buildingsketch.engine.config import Config
    from buildingsketch.engine.geometry import synth
    from buildingsketch.engine.io.sketch import run_entries
    from buildingsketch.engine.world import Engine
    from buildingsketch.systems.openings import OpeningRequest, cut_loops, facade_loops

    rng = np.random.default_rng(20261216)
    eng = Engine(Config(generation_worker=False))
    try:
        outline = _rect(0.05, 0.0, 0.095, 0.065)  # 9.5 x 6.5 m, 30 m: 10 floors at 3 m
        run_entries(eng, [{"strokes": [synth.noisy_loop(outline, 0.30, rng, jitter=0.0005)],
                           "appearance": {"floor_height": 3.0, "window": "rect", "wall": "brick"}}])
        (block, p), = eng.blocks()
        fp = np.asarray(p.footprint)
        loop = facade_loop(fp[0], fp[1], 0.123, 0.141, 0.3, rng)  # a window on the 5th floor
        run_entries(eng, [{"strokes": [loop]}])
        if not eng.session.messages or "cut 1 opening" not in eng.session.messages[-1]:
            raise RuntimeError(f"benchmark opening was not cut: {eng.session.messages[-1:]}")
        with eng.active():
            eng.commands.undo()  # the loop is pending again; each run cuts it and undoes it
        tris = p.mesh.triangle_count
        windows = int(p.params.get("windows", 0))
        ts = []
        with eng.active():
            for i in range(n + 2):
                t0 = time.perf_counter()
                loops, _rest = facade_loops(eng, tuple(eng.session.pending_strokes))
                cut_loops(eng, OpeningRequest(entry=99, stroke_ids=tuple(lp[0] for lp in loops), label=None,
                                              confidence=1.0, scores={}, appearance=p.appearance, loops=tuple(loops)))
                ts.append(time.perf_counter() - t0)
                if len(eng.commands.done) == 0 or eng.commands.done[-1].name != "cut openings":
                    raise RuntimeError(f"benchmark opening was not cut: {eng.session.messages[-1:]}")
                eng.commands.undo()
    finally:
        eng.close()
    return [{"name": f"openings.cut_one_into_10floors_{windows}windows_{tris}tris_p50",
             "value": float(np.median(ts[2:]) * 1000.0), "unit": "ms", "target": "<= 30"}]
