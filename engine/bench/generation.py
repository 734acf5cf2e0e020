"""Generation benchmarks (called by `buildingsketch bench`).

`run(quick=False) -> list[dict]`, each {"name", "value", "unit", "target"}:
- plain mass generation p50 (cuboid, window 'none': fitting + mesh, a plain extrusion), ms,
  target <= 0.7
- typical mass p50 (cuboid 20 x 12 x 15 m real, default appearance), ms, target <= 50
- 10-floor cuboid with ~100 window openings p50, ms, target <= 30
- the facade grammar on many facades: a 128-corner crenellated outline (2 m teeth, 10 floors,
  window budget reached) and a 64-corner one, facade.build_mass p50, ms, target <= 50
- triangles per millisecond of the detailed facades (raised frame and sill per window, a
  cornice per floor line, plinth): typical, 10-floor, cylinder and crenellated, target >= 400
- masses whose mesh is not a closed 2-manifold (engine/validity.py) among those above, target 0
- roof p50 (gable fitted onto a cuboid), ms, target <= 5
- footprint IoU median vs the intended shape on synthetic noisy strokes (cuboid, cylinder,
  freeform L-shapes, and each type separately), target >= 0.95
- height error median, masses with 1-4 noisy downward strokes, %, target <= 5
- export of a 100-block scene (cuboids with default windows), model.glb + model.obj/.mtl as
  `write_outputs` writes them, ms, target <= 1000
Timings are wall-clock on the calling machine, single process; everything is deterministic.
"""
from __future__ import annotations

import time

import numpy as np

from buildingsketch.engine.geometry import polygon as pg
from buildingsketch.engine.geometry import synth
from buildingsketch.engine.plugin_api import BlockInfo, GenerateContext, Rejected


def _p50(fn, n: int, warm: int = 2) -> float:
    for _ in range(warm):
        fn()
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts) * 1000.0)


def _rect(cx, cz, L, W, yaw=0.3):
    u = np.array([np.cos(yaw), np.sin(yaw)])
    v = np.array([-u[1], u[0]])
    c = np.array([cx, cz])
    return pg.ensure_ccw(np.array([c + a * L / 2 * u + b * W / 2 * v for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]))


def _crenellated(teeth: int, r_out: float, r_in: float) -> np.ndarray:
    """A crenellated outline: `teeth` alternating outer and inner arcs, 2 * teeth corners."""
    pts = []
    for i in range(teeth):
        r = r_out if i % 2 == 0 else r_in
        for a in (2 * np.pi * i / teeth, 2 * np.pi * (i + 0.5) / teeth):
            pts.append((r * np.cos(a), r * np.sin(a)))
    return pg.ensure_ccw(np.array(pts))


def run(quick: bool = False) -> list[dict]:
    from buildingsketch.plugins.masses import generators as masses
    from buildingsketch.plugins.roofs import generators as roofs

    n_time = 7 if quick else 25
    n_acc = 12 if quick else 60
    rng = np.random.default_rng(20261213)
    out: list[dict] = []

    from buildingsketch.engine import validity
    from buildingsketch.engine.geometry import facade

    meshes = []  # (name, mesh, p50 ms): triangles per ms and validity rows below

    plain = GenerateContext(strokes=[synth.noisy_loop(_rect(0, 0, 0.2, 0.12), 0.15, rng)], appearance={"window": "none"})
    out.append({"name": "generation.mass_plain_p50", "value": _p50(lambda: masses.cuboid(plain), n_time),
                "unit": "ms", "target": "<= 0.7"})
    typical = GenerateContext(strokes=[synth.noisy_loop(_rect(0, 0, 0.2, 0.12), 0.15, rng)], appearance={})
    ms = _p50(lambda: masses.cuboid(typical), n_time)
    meshes.append(("typical", masses.cuboid(typical).mesh, ms))
    out.append({"name": "generation.mass_typical_p50", "value": ms, "unit": "ms",
                "target": "<= 50 (20x12x15 m, rect windows)"})

    # 10 floors (30 m at 3 m), 9.5 x 6.5 m: 3 + 2 + 3 + 2 tiles per floor -> ~100 openings
    big = GenerateContext(strokes=[synth.noisy_loop(_rect(0.05, 0.0, 0.095, 0.065), 0.30, rng, jitter=0.0005)],
                          appearance={"floor_height": 3.0, "window": "rect", "wall": "brick"})
    g = masses.cuboid(big)
    ms = _p50(lambda: masses.cuboid(big), n_time)
    meshes.append(("10floors", g.mesh, ms))
    out.append({"name": f"generation.mass_10floors_{g.params['windows']}windows_p50",
                "value": ms, "unit": "ms", "target": "<= 30"})

    # many facades: crenellated outlines (teeth 2 m deep), 10 floors, default appearance
    style = facade.Style.from_appearance({"floor_height": 3.0}, 100.0)
    for corners in (128, 64):
        top = _crenellated(corners // 2, 0.2 if corners == 128 else 0.12, 0.18 if corners == 128 else 0.10)
        mesh, info = facade.build_mass(top, top, 0.0, 0.3, style)
        ms = _p50(lambda: facade.build_mass(top, top, 0.0, 0.3, style), max(3, n_time // 3))
        meshes.append((f"crenellated{corners}", mesh, ms))
        out.append({"name": f"generation.facade_crenellated{corners}_{info['windows']}windows_p50", "value": ms,
                    "unit": "ms", "target": "<= 50"})

    base = masses.cuboid(GenerateContext(strokes=[synth.noisy_loop(_rect(0, 0, 0.2, 0.12, 0.0), 0.15, rng)], appearance={}))
    blk = BlockInfo(1, "cuboid", "mass", base.footprint, base.base_y, base.top_y, base.params)
    lam = synth.noisy_polyline([[-0.1, 0.15, 0.0], [0.0, 0.21, 0.0], [0.1, 0.15, 0.0]], rng)
    roof_ctx = GenerateContext(strokes=[lam], appearance={}, blocks=[blk])
    out.append({"name": "generation.roof_p50", "value": _p50(lambda: roofs.gable(roof_ctx), n_time),
                "unit": "ms", "target": "<= 5"})

    t = np.arange(128) * (2 * np.pi / 128)
    ell = pg.ensure_ccw(np.stack([0.08 * np.cos(t), 0.05 * np.sin(t)], 1))
    cyl = GenerateContext(strokes=[synth.noisy_loop(ell, 0.15, rng)], appearance={})
    ms = _p50(lambda: masses.cylinder(cyl), n_time)
    meshes.append(("cylinder", masses.cylinder(cyl).mesh, ms))
    out.append({"name": "generation.cylinder_typical_p50", "value": ms,
                "unit": "ms", "target": "<= 50 (16x10x15 m, rect windows)"})
    for name, mesh, ms in meshes:
        out.append({"name": f"generation.tris_per_ms.{name}_{mesh.triangle_count}tris",
                    "value": mesh.triangle_count / ms, "unit": "tri/ms", "target": ">= 400"})
    out.append({"name": "generation.meshes_not_closed_manifold",
                "value": float(sum(validity.mesh_problem(m) is not None for _, m, _ in meshes)), "unit": "count",
                "target": "== 0"})
    from buildingsketch.plugins.stairs import generators as stairs_gen

    tt = np.linspace(0, 1, 240)
    wave = np.column_stack([0.01 * np.sin(2 * np.pi * 4 * tt), 0.02 + 0.12 * tt, np.full(240, 0.07)]).astype(np.float32)
    st_ctx = GenerateContext(strokes=[wave], appearance={}, blocks=[blk])
    out.append({"name": "generation.stairs_p50", "value": _p50(lambda: stairs_gen.stairs(st_ctx), max(3, n_time // 3)),
                "unit": "ms", "target": "info (5 floors)"})

    # footprint accuracy
    ious = {"cuboid": [], "cylinder": [], "freeform": []}
    rejected = 0
    for i in range(n_acc):
        for kind, shape in (("cuboid", synth.rectangle), ("cylinder", synth.ellipse), ("freeform", synth.l_shape)):
            truth = shape(rng)
            y = float(rng.uniform(0.05, 0.6))
            s = synth.noisy_loop(truth, y, rng)
            try:
                gen = getattr(masses, kind)(GenerateContext(strokes=[s], appearance={"window": "none"}))
                ious[kind].append(pg.iou(gen.footprint, truth))
            except Rejected:
                rejected += 1
                ious[kind].append(0.0)
    allv = [v for vs in ious.values() for v in vs]
    out.append({"name": "generation.footprint_iou_median", "value": float(np.median(allv)), "unit": "IoU",
                "target": ">= 0.95"})
    for kind, vs in ious.items():
        out.append({"name": f"generation.footprint_iou_median.{kind}", "value": float(np.median(vs)), "unit": "IoU",
                    "target": ">= 0.95"})
    out.append({"name": "generation.footprint_rejected", "value": float(rejected), "unit": "count",
                "target": "info"})

    # height from downward strokes
    errs = []
    for i in range(n_acc):
        truth = synth.rectangle(rng)
        top_y = float(rng.uniform(0.05, 0.6))
        H = top_y * float(rng.uniform(0.3, 1.0))
        strokes = [synth.noisy_loop(truth, top_y, rng)]
        for k in rng.choice(4, size=int(rng.integers(1, 5)), replace=False):
            strokes.append(synth.downward([truth[k][0], top_y, truth[k][1]], H, rng))
        order = rng.permutation(len(strokes))
        try:
            gen = masses.cuboid(GenerateContext(strokes=[strokes[j] for j in order], appearance={"window": "none"}))
            errs.append(abs((gen.top_y - gen.base_y) - H) / H * 100.0)
        except Rejected:
            errs.append(100.0)
    out.append({"name": "generation.height_error_median", "value": float(np.median(errs)), "unit": "%",
                "target": "<= 5"})
    out.append({"name": "generation.height_error_p90", "value": float(np.percentile(errs, 90)), "unit": "%",
                "target": "info"})
    from buildingsketch.engine.bench import openings as openings_bench

    out += openings_bench.run(n_time)  # one sketched opening cut into a 10-floor block, target <= 30 ms
    out += export_rows(max(2, n_time // 5))
    return out


def export_rows(n: int) -> list[dict]:
    """Export time of a 100-block scene (glb + obj, files written), each run from scratch."""
    import os
    import tempfile

    from buildingsketch.engine.io import export
    from buildingsketch.engine.bench.harness import _grid_entries
    from buildingsketch.engine.config import Config
    from buildingsketch.engine.io.sketch import run_entries
    from buildingsketch.engine.world import Engine

    eng = Engine(Config(generation_worker=False))
    try:
        entries = [dict(e, appearance={}) for e in _grid_entries(100)]  # default windows, not the bare grid
        run_entries(eng, entries)
        blocks = len(eng.blocks())
        tris = sum(p.mesh.triangle_count for _, p in eng.blocks())
        with tempfile.TemporaryDirectory() as d:
            def once():
                export.clear_cache()  # the glb's preparation serves the obj, not the next run
                export.write_glb(eng, os.path.join(d, "model.glb"))
                export.write_obj(eng, os.path.join(d, "model.obj"))
            ms = _p50(once, n, warm=1)
    finally:
        eng.close()
    return [{"name": f"export.scene_{blocks}blocks_{tris}tris_glb_obj_p50", "value": ms, "unit": "ms",
             "target": "<= 1000"}]


if __name__ == "__main__":  # pragma: no cover
    import sys

    for r in run(quick="--quick" in sys.argv):
        print(f"{r['name']:<48} {r['value']:10.3f} {r['unit']:<6} target {r['target']}")
