"""`buildingsketch bench`: the benchmark harness. Prints figures; never asserts them.

Each group is a module with `run(quick) -> list[{"name", "value", "unit", "target"}]`:
engine (this module), input, recognition, generation. A group that fails to run is reported
as such, and the others still run.
"""
from __future__ import annotations

import importlib
import json
import time

import numpy as np

GROUPS = {
    "engine": "buildingsketch.engine.bench.harness",
    "input": "buildingsketch.engine.bench.input",
    "recognition": "buildingsketch.engine.bench.recognition",
    "generation": "buildingsketch.engine.bench.generation",
    "session": "buildingsketch.engine.bench.session",
    "render": "buildingsketch.engine.bench.render",
}


def _row(name, value, unit, target=""):
    return {"name": name, "value": round(float(value), 4), "unit": unit, "target": target}


def template_strokes(block_type: str, seed: int, at=None, size: float | None = None, top: float | None = None,
                     bottom: float | None = None, outline_only: bool = False, registry=None) -> list[np.ndarray]:
    """A plug-in template's strokes, placed: footprint centre moved to `at` (x, z), scaled
    uniformly so the footprint is `size` across, then shifted so the highest point is at `top`
    or the lowest at `bottom`. `outline_only` keeps just the highest stroke (a mass's top
    outline without downward strokes, so the block reaches the ground)."""
    from buildingsketch.engine.plugin_api import default_registry

    reg = registry or default_registry()
    strokes = [np.asarray(s, dtype=np.float64) for s in reg[block_type].template(np.random.default_rng(seed))]
    if outline_only:
        strokes = [max(strokes, key=lambda s: float(s[:, 1].mean()))]
    pts = np.concatenate(strokes)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    c = (lo + hi) / 2.0
    k = 1.0 if size is None else size / max(float((hi - lo)[[0, 2]].max()), 1e-6)
    at = c[[0, 2]] if at is None else np.asarray(at, dtype=np.float64)
    dy = 0.0
    if top is not None:
        dy = top - hi[1]
    elif bottom is not None:
        dy = bottom - (hi[1] + (lo[1] - hi[1]) * k)
    out = []
    for s in strokes:
        v = s.copy()
        v[:, [0, 2]] = (v[:, [0, 2]] - c[[0, 2]]) * k + at
        v[:, 1] = hi[1] + (v[:, 1] - hi[1]) * k + dy
        out.append(v.astype(np.float32))
    return out


def _grid_entries(n: int) -> list[dict]:
    """n separate cuboids on a grid, drawn from the cuboid plug-in's own stroke template."""
    side = int(np.ceil(np.sqrt(max(n, 1))))
    return [{"strokes": template_strokes("cuboid", i, at=(0.15 * (i % side), 0.15 * (i // side)), size=0.1),
             "appearance": {"window": "none"}} for i in range(n)]


def populated_engine(n: int, registry=None, recognizer=None):
    from buildingsketch.engine.config import Config
    from buildingsketch.engine.io.sketch import run_entries
    from buildingsketch.engine.world import Engine

    eng = Engine(Config(generation_worker=False), registry=registry, recognizer=recognizer)
    if n:
        run_entries(eng, _grid_entries(n))
    return eng


def idle_frames(eng, n: int):
    from buildingsketch.engine.input.synth import SessionScript

    sc = SessionScript.continuing(eng)
    sc.idle(n)
    return sc.frames


def frame_cost(eng, n_frames: int) -> tuple[float, float]:
    frames = idle_frames(eng, n_frames)
    times = []
    for f in frames:
        t0 = time.perf_counter()
        eng.step(f)
        times.append(time.perf_counter() - t0)
    ms = np.array(times[10:]) * 1000.0
    return float(np.median(ms)), float(np.percentile(ms, 99))


def replay_speed(quick: bool) -> tuple[float, float]:
    """Frames per second replaying a drawing session without Generate presses (no rendering)."""
    from buildingsketch.engine.config import Config
    from buildingsketch.engine.input.synth import SessionScript
    from buildingsketch.engine.world import Engine

    sc = SessionScript()
    for i in range(6 if quick else 20):
        for st in template_strokes(("cuboid", "gable", "cylinder")[i % 3], 1000 + i):
            sc.draw(st).idle(30)
    eng = Engine(Config())
    eng.recognizer  # load outside the timing, as an app does at start
    t0 = time.perf_counter()
    eng.run(sc.frames)
    dt = time.perf_counter() - t0
    eng.close()
    fps = len(sc.frames) / dt
    return fps, fps / 90.0


def live_generate_stall(quick: bool) -> tuple[float, float]:
    """Frames paced at 90 Hz of wall-clock time, as in a live session, around Generate presses of
    windowed masses: the slowest frame (ms), how many frames overran 11.1 ms, of how many."""
    from buildingsketch.engine.config import Config
    from buildingsketch.engine.input.synth import SessionScript
    from buildingsketch.engine.world import Engine

    sc = SessionScript()
    for kind, seed in (("cuboid", 5), ("cylinder", 6)) if quick else (("cuboid", 5), ("cylinder", 6), ("freeform", 7)):
        sc.generate(template_strokes(kind, seed, at=(0.0, 0.0), size=0.2, top=0.3, outline_only=True))
        sc.idle(20)
    eng = Engine(Config())
    eng.recognizer
    times = []
    t_next = time.perf_counter()
    for f in sc.frames:
        t0 = time.perf_counter()
        eng.step(f)
        times.append((time.perf_counter() - t0) * 1000.0)
        t_next += 1.0 / 90.0
        time.sleep(max(0.0, t_next - time.perf_counter()))
    n = len(eng.blocks())
    eng.close()
    return max(times), sum(t > 1000.0 / 90.0 for t in times), len(times), n


def move_release_cost(n_blocks: int, n_moves: int) -> tuple[float, float, int]:
    """CPU time of the frame that releases a move (support, snapping and hierarchy update) in a
    scene of n_blocks cuboids: p50 and max over n_moves moves (ms), and the blocks built."""
    from buildingsketch.engine.actions import move_block
    from buildingsketch.engine.input.frames import InputFrame

    eng = populated_engine(n_blocks)
    try:
        ids = [e for e, _ in eng.blocks()]
        rng = np.random.default_rng(0)
        times = []
        for k in range(n_moves):
            e = ids[int(rng.integers(len(ids)))]
            move_block(eng, e, by=(float(rng.uniform(-0.02, 0.02)), 0.0, float(rng.uniform(-0.02, 0.02))),
                       yaw=float(rng.uniform(-0.2, 0.2)))
            t0 = time.thread_time()
            eng.step(InputFrame(t=eng.session.frame.t + 1 / 90))
            times.append((time.thread_time() - t0) * 1000.0)
        return float(np.median(times)), float(max(times)), len(ids)
    finally:
        eng.close()


def run(quick: bool = False) -> list[dict]:
    rows = []
    n_frames = 200 if quick else 1000
    base = None
    for n in (0, 100, 1000):
        eng = populated_engine(n)
        try:
            if n and len(eng.blocks()) < n * 0.9:
                rows.append(_row(f"idle frame, {n} blocks: only {len(eng.blocks())} generated", 0, ""))
            p50, p99 = frame_cost(eng, n_frames)
        finally:
            eng.close()
        if base is None:
            base = p50
        target = "" if n == 0 else ("<= 1 ms, <= 1.2x empty" if n == 1000 else "")
        rows.append(_row(f"idle frame, {n} blocks, p50", p50, "ms", target))
        rows.append(_row(f"idle frame, {n} blocks, p99", p99, "ms"))
        if n:
            rows.append(_row(f"idle frame, {n} blocks / empty (p50)", p50 / base, "x", "<= 1.2" if n == 1000 else ""))
    p50, worst_move, nb = move_release_cost(100 if quick else 500, 10 if quick else 40)
    rows.append(_row(f"move release frame (support, snapping, hierarchy), {nb} blocks, CPU p50", p50, "ms", "<= 2"))
    rows.append(_row(f"move release frame, {nb} blocks, CPU max", worst_move, "ms", "info"))
    worst, over, total, n = live_generate_stall(quick)
    rows.append(_row(f"live at 90 Hz, {n} Generate presses: slowest frame", worst, "ms", "info"))
    rows.append(_row(f"live at 90 Hz, {n} Generate presses: frames over 11.1 ms (of {total})", over, "frames", "0"))
    fps, rt = replay_speed(quick)
    rows.append(_row("replay speed, drawing session, no Generate", fps, "frames/s"))
    rows.append(_row("replay speed vs real time at 90 Hz", rt, "x", ">= 50"))
    return rows


def main(json_out: bool = False, quick: bool = False, only=None) -> int:
    results = {}
    for group, modname in GROUPS.items():
        if only and group not in only:
            continue
        t0 = time.perf_counter()
        try:
            rows = importlib.import_module(modname).run(quick=quick)
        except Exception as e:  # one group failing must not hide the others
            rows = [{"name": f"group failed: {type(e).__name__}: {e}", "value": float("nan"), "unit": "", "target": ""}]
        results[group] = {"rows": rows, "seconds": round(time.perf_counter() - t0, 2)}
        if not json_out:
            _print_group(group, results[group])
    if json_out:
        print(json.dumps(results, indent=1))
    return 0


def _print_group(group: str, res: dict) -> None:
    try:
        from rich.console import Console
        from rich.table import Table

        t = Table(title=f"{group} ({res['seconds']} s)")
        for c in ("benchmark", "value", "unit", "target"):
            t.add_column(c, justify="right" if c == "value" else "left")
        for r in res["rows"]:
            t.add_row(r["name"], f"{r['value']:.4g}", r["unit"], r["target"])
        Console().print(t)
    except ImportError:
        print(f"== {group} ({res['seconds']} s)")
        for r in res["rows"]:
            print(f"  {r['name']:<55} {r['value']:>10.4g} {r['unit']:<8} {r['target']}")
