"""Synthesize the bundled demo session (assets/sessions/demo.bsrec).

Until a real session is recorded in the desktop or VR app, the demo is synthesized: a scripted
hand (engine/input/synth.py) draws strokes from the built-in plug-ins' own stroke templates, with
the hand jitter a tracker gives, and presses Generate after each block. The engine records it
exactly as it records a live session, footer digest included.

    python scripts/make_demo_session.py [--out assets/sessions/demo.bsrec]
"""
from __future__ import annotations

import argparse

import numpy as np

from buildingsketch.engine.bench import template_strokes
from buildingsketch.engine.config import Config
from buildingsketch.engine.input.synth import SessionScript
from buildingsketch.engine.world import Engine


def jitter(strokes, rng, sigma=0.0015):
    return [s + rng.normal(0, sigma, s.shape).astype(np.float32) for s in strokes]


def lift(strokes, dy):
    return [s + np.array([0, dy, 0], dtype=np.float32) for s in strokes]


def script(rng) -> SessionScript:
    sc = SessionScript()
    sc.idle(30)
    # 1. a cuboid tower with a gable roof on it
    tower = template_strokes("cuboid", 11, at=(0.0, 0.0), size=0.16)
    sc.generate(jitter(tower, rng), appearance={"wall": "brick", "window": "rect", "floor_height": 3.0})
    top = max(float(s[:, 1].max()) for s in tower)
    roof = template_strokes("gable", 12, at=(0.0, 0.0), size=0.16)
    base = min(float(s[:, 1].min()) for s in roof)
    sc.generate(jitter(lift(roof, top - base + 0.004), rng))
    # 2. a cylinder beside it with a cone roof
    cyl = template_strokes("cylinder", 13, at=(0.3, 0.05), size=0.12)
    sc.generate(jitter(cyl, rng), appearance={"wall": "stucco", "window": "arched"})
    top = max(float(s[:, 1].max()) for s in cyl)
    cone = template_strokes("cone", 14, at=(0.3, 0.05), size=0.12)
    base = min(float(s[:, 1].min()) for s in cone)
    sc.generate(jitter(lift(cone, top - base + 0.004), rng))
    # 3. a freeform block
    sc.generate(jitter(template_strokes("freeform", 15, at=(-0.3, 0.1), size=0.18), rng),
                appearance={"wall": "concrete", "window": "ribbon"})
    sc.idle(30)
    return sc


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="assets/sessions/demo.bsrec")
    args = ap.parse_args(argv)
    sc = script(np.random.default_rng(2026))
    eng = Engine(Config(seed=7))
    eng.start_recording(args.out)
    for f in sc.frames:
        eng.step(f)
    eng.stop_recording()
    print(f"wrote {args.out}: {len(sc.frames)} frames, {len(eng.blocks())} blocks, "
          f"{len(eng.session.rejected)} rejected, digest {eng.digest()[:16]}")
    for r in eng.session.rejected:
        print("  rejected:", r.reason)
    eng.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
