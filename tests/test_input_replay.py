"""A hand-frame session (.jsonl) drawing several blocks replays to the same blocks as the same
strokes handed to `sketch` (one Generate per block), with the toy registry and recognizer."""
from __future__ import annotations

import json

import numpy as np
import pytest

from buildingsketch.engine.bench.input import noisy_session
from buildingsketch.engine.config import Config
from buildingsketch.engine.input.frames import InputFrame
from buildingsketch.engine.input.synth import SessionScript
from buildingsketch.engine.io.sketch import replay, sketch
from conftest import ToyRecognizer, square

BLOCKS = [
    [square(cx=0.0, cz=0.0, y=0.3, half=0.06)],
    [square(cx=0.25, cz=0.1, y=0.2, half=0.05)],
    [square(cx=0.0, cz=0.0, y=0.45, half=0.03)],  # stacked on the first
    [square(cx=-0.2, cz=-0.15, y=0.15, half=0.04)],
]


def write_jsonl(path, frames):
    with open(path, "w") as f:
        for fr in frames:
            f.write(json.dumps(fr.to_record()) + "\n")


def write_sketch(path, blocks):
    with open(path, "w") as f:
        json.dump({"blocks": [{"strokes": [np.asarray(s).tolist() for s in b]} for b in blocks]}, f)


def summary(eng):
    out = []
    for _, p in eng.blocks():
        fp = np.asarray(p.footprint)
        out.append((p.block_type, fp.min(axis=0), fp.max(axis=0), p.base_y, p.top_y))
    return out


def assert_same_blocks(a, b, tol):
    assert len(a) == len(b) == len(BLOCKS)
    for (ta, lo_a, hi_a, ba, topa), (tb, lo_b, hi_b, bb, topb) in zip(a, b):
        assert ta == tb
        assert lo_a == pytest.approx(lo_b, abs=tol) and hi_a == pytest.approx(hi_b, abs=tol)
        assert ba == pytest.approx(bb, abs=tol) and topa == pytest.approx(topb, abs=tol)


def noisy_frames(seed=3):
    rng = np.random.default_rng(seed)
    frames, t = [], 0.0
    for strokes in BLOCKS:
        fr, _ = noisy_session(strokes, rng, t0=t, dropout_rate=0.7, nan_rate=0.02)
        frames += fr
        t = fr[-1].t + 1 / 90
        frames.append(InputFrame(t=round(t, 6), press="generate"))
        for _ in range(3):
            t += 1 / 90
            frames.append(InputFrame(t=round(t, 6)))
    return frames


def test_clean_session_replays_to_the_sketch_blocks(tmp_path, toy_registry):
    sc = SessionScript()
    for b in BLOCKS:
        sc.generate(b)
    write_jsonl(tmp_path / "s.jsonl", sc.frames)
    write_sketch(tmp_path / "s.json", BLOCKS)
    r1 = replay(tmp_path / "s.jsonl", config=Config(), registry=toy_registry, recognizer=ToyRecognizer())
    r2 = sketch(tmp_path / "s.json", config=Config(), registry=toy_registry, recognizer=ToyRecognizer())
    try:
        assert_same_blocks(summary(r1.engine), summary(r2.engine), tol=0.004)  # the 1€ filter's end lag
        assert r1.engine.blocks()[2][1].base_y == pytest.approx(r1.engine.blocks()[0][1].top_y)
    finally:
        r1.engine.close()
        r2.engine.close()


def test_noisy_session_with_dropouts_and_nans_replays_to_the_sketch_blocks(tmp_path, toy_registry):
    frames = noisy_frames()
    assert any(not fr.hands for fr in frames)  # dropouts are in there
    write_jsonl(tmp_path / "n.jsonl", frames)
    text = (tmp_path / "n.jsonl").read_text()
    assert "NaN" in text  # and NaN joints
    write_sketch(tmp_path / "n.json", BLOCKS)
    r1 = replay(tmp_path / "n.jsonl", config=Config(), registry=toy_registry, recognizer=ToyRecognizer())
    r2 = sketch(tmp_path / "n.json", config=Config(), registry=toy_registry, recognizer=ToyRecognizer())
    try:
        assert_same_blocks(summary(r1.engine), summary(r2.engine), tol=0.006)  # 1-2 mm jitter, filtered
        # one stroke per block: no splits, no merges
        assert [len(p.stroke_ids) for _, p in r1.engine.blocks()] == [1, 1, 1, 1]
        # replaying the file again gives the same world, bit for bit
        r3 = replay(tmp_path / "n.jsonl", config=Config(), registry=toy_registry, recognizer=ToyRecognizer())
        assert r3.engine.digest() == r1.engine.digest()
        r3.engine.close()
    finally:
        r1.engine.close()
        r2.engine.close()
