"""`buildingsketch bench --only render`: the renderer's per-frame cost with idle blocks.

The renderer's own work is measured at a 64x64 viewport, where there is almost no pixel fill
(issue 11: 1,000 blocks <= 2 ms and <= 1.5x the 10-block figure), twice: `Renderer.draw` alone
(the CPU work and GL submission: what used to be one draw call and ~20 us per block) and with
`ctx.finish()` (adds the driver's work; on Mesa llvmpipe that is vertex shading and triangle
setup on the CPU, which grows with the vertices drawn, reported beside it). Without MSAA: on
llvmpipe multisampled rasterization is per-triangle fill work (5 ms more at 300 blocks, 64x64). The full frame is the same at 1280x720
with 4x MSAA. Blocks are the cuboid plug-in's, generated through the engine (windows off), and
the frames are idle: nothing changed, so nothing is uploaded. Idle frames with the camera still
copy the renderer's kept scene layer (sky, ground, blocks) instead of drawing every block again;
the same figures with the camera moving (every block drawn each frame) are reported beside them.
Then a Move mode drag (one block following the pinch), the live preview's cost to the frame
loop while drawing, and the whole desktop app's frame rate under Xvfb with 10 and 1,000 blocks.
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
    """Per block count: idle frames (the camera still: after two equal frames the renderer
    copies its kept scene layer instead of drawing the blocks) and frames with the camera
    moving (`scene_cache` off: every block drawn every frame, what an orbit costs)."""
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
                cached = small.scene_cached
                small.scene_cache = False
                mcpu, mt, _ = _frame_times(small, eng, frames)
                calls, verts = small.block_draw_calls, small._pool.end
            finally:
                small.release()
            big = Renderer((1280, 720), samples=4)
            try:
                _attach(big, eng)
                tf = _frame_times(big, eng, full_frames)[1]
                big.scene_cache = False
                mtf = _frame_times(big, eng, full_frames)[1]
            finally:
                big.release()
        finally:
            eng.close()
        res[n] = {"p50": float(np.median(t)), "p99": float(np.percentile(t, 99)), "vertices": verts,
                  "py_p50": float(np.median(py)),
                  "cpu_p50": float(np.median(cpu)), "cpu_p99": float(np.percentile(cpu, 99)),
                  "full_p50": float(np.median(tf)), "block_draw_calls": calls, "cached": bool(cached),
                  "moving_cpu_p50": float(np.median(mcpu)), "moving_p50": float(np.median(mt)),
                  "moving_full_p50": float(np.median(mtf))}
    return res


def measure_preview(reps: int = 2, hz: float = 60.0) -> dict[str, float]:
    """The live preview's cost to the frame loop while drawing (engine/render/preview.py): real
    plug-ins and recognizer, a 64x64 renderer, three 150-sample square outlines drawn at `hz`
    (paced like the app), with and without the preview, alternating. Its own work per frame
    (`update_ms`) and the frame times' p50 / p95 both ways (the worker competes for the
    interpreter and the cores)."""
    import time as _t

    from buildingsketch.engine.input.synth import SessionScript
    from buildingsketch.engine.render.preview import BlockPreview
    from buildingsketch.engine.render.renderer import Renderer
    from buildingsketch.engine.world import Engine

    def square(cx, y=0.3, half=0.06, n=150):
        u = np.linspace(0.0, 4.0, n, endpoint=False)
        c = np.array([(-1, -1), (1, -1), (1, 1), (-1, 1), (-1, -1)], dtype=np.float64)
        xz = c[u.astype(int)] + (c[u.astype(int) + 1] - c[u.astype(int)]) * (u - u.astype(int))[:, None]
        pts = np.stack([cx + half * xz[:, 0], np.full(n, y), half * xz[:, 1]], axis=1)
        return np.concatenate([pts, pts[:1]])

    def run(with_preview: bool):
        eng = Engine()
        r = Renderer((64, 64), samples=0)
        r.preview = BlockPreview() if with_preview else None
        eng.renderer = r
        sc = SessionScript(hz=hz)
        for k in range(3):
            sc.draw(square(0.2 * k - 0.2)).idle(20)
        ms, upd = [], []
        nxt = _t.perf_counter()
        try:
            for f in sc.frames:
                t0 = _t.perf_counter()
                eng.step(f)
                r.ctx.finish()
                ms.append((_t.perf_counter() - t0) * 1000.0)
                if with_preview:
                    upd.append(r.preview.update_ms)
                nxt += 1.0 / hz
                _t.sleep(max(nxt - _t.perf_counter(), 0.0))
            jobs = r.preview.jobs if with_preview else 0
        finally:
            eng.renderer = None
            eng.close()
            r.release()
        return np.array(ms), np.array(upd), jobs

    off, on, upd, jobs = [], [], [], 0
    for _ in range(reps):
        off.append(run(False)[0])
        m, u, j = run(True)
        on.append(m)
        upd.append(u)
        jobs += j
    off, on, upd = np.concatenate(off), np.concatenate(on), np.concatenate(upd)
    return {"update_p50": float(np.median(upd)), "update_max": float(upd.max()), "jobs": jobs / reps,
            "off_p50": float(np.median(off)), "off_p95": float(np.percentile(off, 95)),
            "on_p50": float(np.median(on)), "on_p95": float(np.percentile(on, 95))}


def measure_drag(counts=(10, 1000), frames: int = 60) -> dict[int, dict[str, float]]:
    """Move mode (issue 11): engine step + draw + finish per frame at 64x64, no MSAA, while a
    pinch drags one block's move handle (the block moves every frame) and, for comparison, with
    the hand still (idle: the kept scene layer is copied). `handles_p50`: the handle rows'
    share of a drag frame (engine/render/guides.py handle_rows). A drag frame draws the scene
    layer and, as a block changed, the sun's shadow map again: on llvmpipe the shadow map is
    most of what a drag frame costs beyond a frame with the camera moving."""
    from buildingsketch.engine.input.synth import SessionScript
    from buildingsketch.engine.render import guides
    from buildingsketch.engine.render.renderer import Renderer

    res: dict[int, dict[str, float]] = {}
    real = guides.handle_rows
    for n in counts:
        eng = populated_engine(n)
        r = Renderer((64, 64), samples=0)
        spent: list[float] = []

        def timed(*a, **k):
            t0 = time.perf_counter()
            out = real(*a, **k)
            spent.append((time.perf_counter() - t0) * 1000.0)
            return out

        guides.handle_rows = timed
        try:
            _attach(r, eng)
            eng.renderer = r
            _, p = eng.blocks()[0]
            c = p.footprint.mean(axis=0)
            start = np.array([c[0], p.top_y, c[1]])
            sc = SessionScript.continuing(eng, hand_at=start)
            sc.press("move").idle(5 + frames)
            d0 = len(sc.frames)
            sc.draw(start + np.outer(np.arange(frames + 5), [0.002, 0.0, 0.001]))
            ms, hms = [], []
            for f in sc.frames:
                del spent[:]
                t0 = time.perf_counter()
                eng.step(f)
                r.ctx.finish()
                ms.append((time.perf_counter() - t0) * 1000.0)
                hms.append(sum(spent))
            ms, hms = np.array(ms), np.array(hms)
            drag = slice(d0 + 5, d0 + 5 + frames)  # pinched, the block following it
            res[n] = {"idle_p50": float(np.median(ms[d0 - frames:d0])), "drag_p50": float(np.median(ms[drag])),
                      "drag_p95": float(np.percentile(ms[drag], 95)), "handles_p50": float(np.median(hms[drag]))}
        finally:
            guides.handle_rows = real
            eng.renderer = None
            eng.close()
            r.release()
    return res


def measure_demo_png(reps: int = 3) -> dict[str, float]:
    """Headless render of the bundled demo's model to PNG, as `buildingsketch demo` does it:
    a renderer created, the blocks uploaded, drawn with shadows and AO, encoded and written
    (render.png alone, and with render_top.png). Seconds, median of `reps`."""
    import tempfile

    from buildingsketch.engine.cli import demo_session_path
    from buildingsketch.engine.io.sketch import replay
    from buildingsketch.engine.render.renderer import render_pngs

    res = replay(demo_session_path())
    out = {}
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for key, top in (("one", False), ("both", True)):
                ts = []
                for _ in range(reps):
                    t0 = time.perf_counter()
                    render_pngs(res.engine, tmp, top=top)
                    ts.append(time.perf_counter() - t0)
                out[key] = float(np.median(ts))
    finally:
        res.engine.close()
    return out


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
        rows.append(_row(f"idle frames copy the kept scene layer, {n} blocks", float(r["cached"]), "yes=1"))
        rows.append(_row(f"camera moving (every block drawn): draw, no finish, 64x64, {n} blocks, p50",
                         r["moving_cpu_p50"], "ms"))
        rows.append(_row(f"camera moving: draw + finish, 64x64, {n} blocks, p50", r["moving_p50"], "ms"))
        rows.append(_row(f"vertices drawn per frame (camera moving), {n} blocks", r["vertices"], "vertices"))
        rows.append(_row(f"full frame 1280x720 4x MSAA, {n} idle blocks, p50", r["full_p50"], "ms"))
        rows.append(_row(f"full frame 1280x720 4x MSAA, camera moving, {n} blocks, p50", r["moving_full_p50"], "ms"))
        rows.append(_row(f"block draw calls per frame (camera moving), {n} blocks", r["block_draw_calls"], "calls",
                         "<= materials"))
    if 10 in res and 1000 in res:
        rows.append(_row("1000-block / 10-block renderer CPU, idle (p50)", res[1000]["cpu_p50"] / max(res[10]["cpu_p50"], 1e-9),
                         "x", "<= 1.5"))
        rows.append(_row("1000-block / 10-block draw + finish, idle (p50)", res[1000]["p50"] / max(res[10]["p50"], 1e-9), "x"))
        rows.append(_row("1000-block / 10-block renderer CPU, camera moving (p50)",
                         res[1000]["moving_cpu_p50"] / max(res[10]["moving_cpu_p50"], 1e-9), "x"))
    for n, d in measure_drag(frames=30 if quick else 60).items():
        rows.append(_row(f"Move mode, dragging a block: step + draw + finish, 64x64, {n} blocks, p50", d["drag_p50"], "ms"))
        rows.append(_row(f"Move mode, dragging a block: frame p95, {n} blocks", d["drag_p95"], "ms"))
        rows.append(_row(f"Move mode, dragging a block: handle rows' share, {n} blocks, p50", d["handles_p50"], "ms"))
        rows.append(_row(f"Move mode, hand still: step + draw + finish, 64x64, {n} blocks, p50", d["idle_p50"], "ms"))
    png = measure_demo_png(reps=1 if quick else 3)
    rows.append(_row("headless render of the demo to render.png (renderer made, drawn with AO, encoded, written)",
                     png["one"], "s", "<= 1"))
    rows.append(_row("the same with render_top.png too (as `buildingsketch demo`)", png["both"], "s"))
    pv = measure_preview(reps=1 if quick else 2)
    rows.append(_row("live preview: its own work per frame while drawing (update), p50", pv["update_p50"], "ms"))
    rows.append(_row("live preview: its own work per frame while drawing (update), max", pv["update_max"], "ms",
                     "a few ms"))
    rows.append(_row("live preview: generator jobs per 3 drawn outlines", pv["jobs"], "jobs"))
    rows.append(_row("frame while drawing, 64x64, without the preview, p50", pv["off_p50"], "ms"))
    rows.append(_row("frame while drawing, 64x64, with the preview, p50", pv["on_p50"], "ms"))
    rows.append(_row("frame while drawing, 64x64, without the preview, p95", pv["off_p95"], "ms"))
    rows.append(_row("frame while drawing, 64x64, with the preview, p95", pv["on_p95"], "ms"))
    fps = desktop_fps(quick=quick)
    for n, r in fps.items():
        if "error" in r:
            rows.append(_row(f"desktop app under Xvfb, {n} blocks: not measured ({r['error']})", float("nan"), ""))
            continue
        rows.append(_row(f"desktop app under Xvfb 1280x800 4x MSAA, {n} blocks, pointer moving: fps (p50 frame)",
                         r["fps"], "fps", "60" if n == 1000 else ""))
        rows.append(_row(f"desktop app under Xvfb, {n} blocks, pointer moving: frame p95", r["p95"], "ms"))
    return rows


_DESKTOP_FPS = r"""
import json, sys, time, types
import numpy as np
from buildingsketch.engine.apps import desktop as apps
stamps = []
def on_frame(k, eng, renderer):
    stamps.append(time.perf_counter())
def script(k):  # the pointer wanders over the scene: the cursor and the plane move every frame
    return [{"type": "move", "x": 640 + 200 * np.sin(k / 15.0), "y": 420 + 80 * np.cos(k / 11.0)}], []
args = types.SimpleNamespace(record=None, save=None, open=sys.argv[1])
apps.run_desktop(args, max_frames=int(sys.argv[2]), script=script, on_frame=on_frame)
args.engine.close()
dt = np.diff(np.array(stamps)[20:]) * 1000.0
print(json.dumps({"fps": float(1000.0 / np.median(dt)), "p50": float(np.median(dt)), "p95": float(np.percentile(dt, 95))}))
"""


def desktop_fps(counts=(10, 1000), quick: bool = False) -> dict[int, dict]:
    """The whole desktop app (engine step, renderer, panels, the copy to the window) in a real
    window under Xvfb (started here when there is no DISPLAY), with a scene of `n` cuboids and
    the pointer moving every frame, in a subprocess (a GLX window and EGL contexts must not share
    a process). Frames per second from the median frame time."""
    import json
    import os
    import shutil
    import subprocess
    import sys
    import tempfile
    import time as _t

    from buildingsketch.engine.io.scene import save_scene

    env, xvfb = dict(os.environ), None
    if not env.get("DISPLAY"):
        if not shutil.which("Xvfb"):
            return {n: {"error": "no DISPLAY and no Xvfb"} for n in counts}
        disp = f":{600 + os.getpid() % 300}"
        xvfb = subprocess.Popen(["Xvfb", disp, "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        _t.sleep(1.0)
        env["DISPLAY"] = disp
    out: dict[int, dict] = {}
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for n in counts:
                path = os.path.join(tmp, f"s{n}.bsscene")
                eng = populated_engine(n)
                try:
                    save_scene(eng, path)
                finally:
                    eng.close()
                r = subprocess.run([sys.executable, "-c", _DESKTOP_FPS, path, str(80 if quick else 200)],
                                   capture_output=True, text=True, env=env, timeout=600)
                lines = [l for l in r.stdout.splitlines() if l.startswith("{")]
                if r.returncode != 0 or not lines:
                    out[n] = {"error": (r.stderr.strip().splitlines() or ["failed"])[-1][:120]}
                else:
                    out[n] = json.loads(lines[-1])
    finally:
        if xvfb is not None:
            xvfb.terminate()
            xvfb.wait()
    return out
