"""`buildingsketch bench --only session`: memory over a long session (issue: an hour of drawing,
about 320,000 frames and 200 blocks, must hold memory flat apart from the blocks themselves).

A scripted hand draws a block every 18 s of simulated time (cuboids, cylinders, gables from the
plug-ins' templates), scrawls and cancels a stroke every fifth block, and idles in between;
RSS is read from /proc at 10 and 60 simulated minutes (10 and 20 with --quick).
"""
from __future__ import annotations

import time

import numpy as np

PER_BLOCK_S = 18.0  # 200 blocks an hour


def _rss_mb() -> float:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def long_session(marks_min: tuple[float, ...]) -> list[tuple[float, float, int, int, float]]:
    """(minutes, RSS MB, blocks, frames, wall s) at each mark."""
    from buildingsketch.engine.bench.harness import template_strokes
    from buildingsketch.engine.config import Config
    from buildingsketch.engine.input.synth import SessionScript
    from buildingsketch.engine.world import Engine

    out = []
    with Engine(Config(generation_worker=False)) as eng:
        eng.recognizer  # loaded before the clock starts, as an app does
        t, k, t0 = 0.0, 0, time.perf_counter()
        todo = list(marks_min)
        while todo:
            sc = SessionScript()
            sc.t = t
            kind = ("cuboid", "cylinder", "gable")[k % 3]
            at = (0.2 * (k % 20), 0.2 * (k // 20))
            strokes = template_strokes(kind, k, at=at, size=0.1, top=None if kind == "gable" else 0.12,
                                       outline_only=kind != "gable")
            sc.generate(strokes)
            if k % 5 == 4:  # a stray stroke, cancelled: deleted strokes must not pile up
                rng = np.random.default_rng(k)
                sc.draw(np.cumsum(rng.normal(0, 0.003, (60, 3)), axis=0) + [at[0], 0.5, at[1]]).press("cancel")
            sc.idle(max(1, int((t + PER_BLOCK_S - sc.t) * 90)))
            for f in sc.frames:
                eng.step(f)
            t, k = sc.t, k + 1
            while todo and t >= todo[0] * 60:
                out.append((todo.pop(0), _rss_mb(), len(eng.blocks()), eng.session.frame_index + 1,
                            time.perf_counter() - t0))
    return out


def run(quick: bool = False) -> list[dict]:
    from buildingsketch.engine.bench.harness import _row

    marks = (10.0, 20.0) if quick else (10.0, 60.0)
    res = long_session(marks)
    rows = []
    for m, rss, blocks, frames, wall in res:
        rows.append(_row(f"RSS after {m:g} simulated minutes ({frames} frames, {blocks} blocks)", rss, "MB", "info"))
    (m0, r0, b0, _, _), (m1, r1, b1, _, wall) = res[0], res[-1]
    rows.append(_row(f"RSS growth {m0:g} -> {m1:g} min per block added ({b1 - b0} blocks)",
                     (r1 - r0) / max(b1 - b0, 1) * 1024.0, "kB/block", "info"))
    rows.append(_row(f"long session replay wall time ({m1:g} simulated minutes)", wall, "s", "info"))
    return rows
