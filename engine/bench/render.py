"""`buildingsketch bench --only render`: the renderer's per-frame cost with idle blocks.

The renderer's own work is measured at a 64x64 viewport, where there is almost no pixel fill
(issue 11: 1,000 blocks <= 2 ms and <= 1.5x the 10-block figure), twice: `Renderer.draw` alone
(the CPU work and GL submission: what used to be one draw call and ~20 us per block) and with
`ctx.finish()` (adds the driver's work; on Mesa llvmpipe that is vertex shading and triangle
setup on the CPU, which grows with the vertices drawn, reported beside it). Without MSAA: on
llvmpipe multisampled rasterization is per-triangle fill work (5 ms more at 300 blocks, 64x64). The full frame is the same at 1280x720
with 4x MSAA. Blocks are the cuboid plug-in's, generated through the engine (windows off), and
the frames are idle: nothing changed, so nothing is uploaded.
"""
from __future__ import annotations

import time

import numpy as np

from buildingsketch.engine.bench.harness import _row, populated_engine

COUNTS = (10, 100, 1000)


def _frame_times(renderer, eng, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(draw() alone: the CPU work and GL submission, draw() + finish: with the GL driver's own
    work, which on llvmpipe includes transforming every vertex on the CPU, draw() minus the time
    inside GL draw calls: the renderer's Python work), ms per frame."""
    ctx = renderer.ctx
    renderer.draw(eng)  # warm: shaders, the shadow map of this scene
    ctx.finish()
    cpu, out, py = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        renderer.draw(eng)
        t1 = time.perf_counter()
        ctx.finish()
        cpu[i], out[i] = (t1 - t0) * 1000.0, (time.perf_counter() - t0) * 1000.0
        py[i] = cpu[i] - renderer.gl_draw_ms
    return cpu, out, py


def _attach(renderer, eng) -> None:
    from buildingsketch.components import Transform
    from buildingsketch.engine.palette import wall_kind
    from buildingsketch.engine.placement import placed_mesh

    for e, p in eng.blocks():
        renderer.update_block(e, placed_mesh(p, eng.component(e, Transform)), True, wall=wall_kind(p.appearance))


def measure(counts=COUNTS, frames: int = 200, full_frames: int = 30) -> dict[int, dict[str, float]]:
    from buildingsketch.engine.render.renderer import Renderer

    res: dict[int, dict[str, float]] = {}
    for n in counts:
        eng = populated_engine(n)
        try:
            # no MSAA here: on llvmpipe multisampled rasterizing is fill work that grows with the
            # triangles, and the resolve blit waits for it (the full frame below has 4x MSAA)
            small = Renderer((64, 64), samples=0)
            try:
                _attach(small, eng)
                cpu, t, py = _frame_times(small, eng, frames)
                calls, verts = small.block_draw_calls, small._pool.end
            finally:
                small.release()
            big = Renderer((1280, 720), samples=4)
            try:
                _attach(big, eng)
                tf = _frame_times(big, eng, full_frames)[1]
            finally:
                big.release()
        finally:
            eng.close()
        res[n] = {"p50": float(np.median(t)), "p99": float(np.percentile(t, 99)), "vertices": verts,
                  "py_p50": float(np.median(py)),
                  "cpu_p50": float(np.median(cpu)), "cpu_p99": float(np.percentile(cpu, 99)),
                  "full_p50": float(np.median(tf)), "block_draw_calls": calls}
    return res


def run(quick: bool = False) -> list[dict]:
    from buildingsketch.engine.render.renderer import egl_available

    ok, why = egl_available()
    if not ok:
        return [_row(f"render: skipped ({why})", float("nan"), "")]
    res = measure(frames=60 if quick else 200, full_frames=10 if quick else 30)
    rows = []
    for n, r in res.items():
        target = "<= 2 ms, <= 1.5x the 10-block figure" if n == 1000 else ""
        rows.append(_row(f"renderer CPU (draw, no finish), 64x64 no MSAA, {n} idle blocks, p50", r["cpu_p50"], "ms", target))
        rows.append(_row(f"renderer CPU (draw, no finish), 64x64 no MSAA, {n} idle blocks, p99", r["cpu_p99"], "ms"))
        rows.append(_row(f"renderer Python work (draw minus time inside GL draw calls), {n} idle blocks, p50",
                         r["py_p50"], "ms"))
        rows.append(_row(f"draw + finish, 64x64 no MSAA, {n} idle blocks, p50", r["p50"], "ms"))
        rows.append(_row(f"draw + finish, 64x64 no MSAA, {n} idle blocks, p99", r["p99"], "ms"))
        rows.append(_row(f"vertices drawn per frame, {n} blocks", r["vertices"], "vertices"))
        rows.append(_row(f"full frame 1280x720 4x MSAA, {n} idle blocks, p50", r["full_p50"], "ms"))
        rows.append(_row(f"block draw calls per frame, {n} blocks", r["block_draw_calls"], "calls", "<= materials"))
    if 10 in res and 1000 in res:
        rows.append(_row("1000-block / 10-block renderer CPU (p50)", res[1000]["cpu_p50"] / max(res[10]["cpu_p50"], 1e-9),
                         "x", "<= 1.5"))
        rows.append(_row("1000-block / 10-block draw + finish (p50)", res[1000]["p50"] / max(res[10]["p50"], 1e-9), "x"))
    return rows
