"""Synthesize a hand-tracked session of the demo street (tests use `script`).

The bundled demo (assets/sessions/demo.bsrec) is recorded through the desktop app by
scripts/record_demo_desktop.py. This one is the mid-air counterpart: a scripted hand
(engine/input/synth.py) draws strokes from the built-in plug-ins' own stroke templates, placed
into the same small street and given a tracker's 1.5 mm jitter, and presses Generate after each
block. The engine records it exactly as it records a live session, footer digest included.

    python scripts/make_demo_session.py [--out hand_demo.bsrec]
"""
from __future__ import annotations

import argparse

import numpy as np

from buildingsketch.engine.bench.harness import template_strokes as placed
from buildingsketch.engine.config import Config
from buildingsketch.engine.input.synth import SessionScript
from buildingsketch.engine.world import Engine

GAP = 0.004  # roofs are drawn a few millimetres above the mass they sit on


def jitter(strokes, rng, sigma=0.0015):
    return [s + rng.normal(0, sigma, s.shape).astype(np.float32) for s in strokes]


def script(rng) -> SessionScript:
    sc = SessionScript()
    sc.idle(30)

    def block(kind, seed, appearance=None, **where):
        sc.generate(jitter(placed(kind, seed, **where), rng), appearance=appearance)

    # a 12-floor office tower with a hip roof
    block("cuboid", 11, {"wall": "concrete", "window": "rect", "floor_height": 3.0},
          at=(-0.02, 0.0), size=0.13, top=0.36, outline_only=True)
    block("hip", 12, at=(-0.02, 0.0), size=0.09, bottom=0.36 + GAP)
    # a brick house with a gable roof
    block("cuboid", 21, {"wall": "brick", "window": "rect", "floor_height": 3.0},
          at=(0.2, 0.04), size=0.11, top=0.07, outline_only=True)
    block("gable", 22, at=(0.2, 0.04), size=0.07, bottom=0.07 + GAP)
    # a stucco round tower with a dome
    block("cylinder", 31, {"wall": "stucco", "window": "arched", "floor_height": 3.5},
          at=(-0.25, 0.1), size=0.09, top=0.2, outline_only=True)
    block("dome", 32, at=(-0.25, 0.1), size=0.09, bottom=0.2 + GAP)
    # a freeform pavilion with ribbon windows
    block("freeform", 41, {"wall": "glass", "window": "ribbon", "floor_height": 4.0},
          at=(0.05, -0.25), size=0.17, top=0.12, outline_only=True)
    sc.idle(30)
    return sc


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="hand_demo.bsrec")
    args = ap.parse_args(argv)
    sc = script(np.random.default_rng(2026))
    eng = Engine(Config(seed=7))
    eng.start_recording(args.out)
    for f in sc.frames:
        eng.step(f)
    eng.stop_recording()
    print(f"wrote {args.out}: {len(sc.frames)} frames, {len(eng.blocks())} blocks, "
          f"{len(eng.session.rejected)} rejected, digest {eng.digest()[:16]}")
    for _, p in eng.blocks():
        print(f"  {p.block_type} conf {p.confidence:.2f}")
    for r in eng.session.rejected:
        print("  rejected:", r.reason)
    eng.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
