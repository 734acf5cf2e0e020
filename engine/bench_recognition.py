"""Recognition benchmarks: accuracy and latency of the shipped models (one thread).

`run(quick=False) -> list[dict]`, each {"name", "value", "unit", "target"}. Samples come from the
registered types' templates with the held-out (harder) augmentation and seeds of their own.
"""
from __future__ import annotations

import time

import numpy as np


def _resample_count(p: np.ndarray, n: int) -> np.ndarray:
    idx = np.linspace(0, len(p) - 1, n)
    return np.stack([np.interp(idx, np.arange(len(p)), p[:, k]) for k in range(3)], 1).astype(np.float32)


def run(quick: bool = False) -> list[dict]:
    from buildingsketch.engine.recognition import augment as aug
    from buildingsketch.engine.recognition import get_recognizer, recognize
    from buildingsketch.engine.recognition.data import builtin_registry, segmentation_sample

    reg = builtin_registry()
    rec = get_recognizer(reg)
    per_class = 20 if quick else 100
    n_seg = 40 if quick else 200
    n_lat = 200 if quick else 1000

    # held-out accuracy
    samples, truth = [], []
    for i, t in enumerate(reg):
        rng = np.random.default_rng([90210, i])
        for _ in range(per_class):
            samples.append(aug.augment(t.template(rng), rng, t.category, "test"))
            truth.append(t.name)
    preds = rec.predict_many(samples)
    acc = float(np.mean([p.label == y for p, y in zip(preds, truth)]))

    # segmentation accuracy
    rng = np.random.default_rng(90211)
    segs = [segmentation_sample(rng, "test") for _ in range(n_seg)]
    ok = sum(int((rec.segment(p) == lab).sum()) for p, lab in segs)
    seg_acc = ok / sum(len(lab) for _, lab in segs)

    # latency: 1-5 strokes of 100-600 points each, after warm-up
    rng = np.random.default_rng(90212)
    inputs = []
    types = list(reg)
    for k in range(n_lat):
        t = types[k % len(types)]
        st = aug.augment(t.template(rng), rng, t.category, "test")
        n_strokes = int(rng.integers(1, 6))
        st = (st * n_strokes)[:n_strokes]
        inputs.append([_resample_count(s, int(rng.integers(100, 601))) for s in st])
    for s in inputs[:20]:
        recognize(s, registry=reg)
    lat = []
    for s in inputs:
        t0 = time.perf_counter()
        recognize(s, registry=reg)
        lat.append(time.perf_counter() - t0)
    lat = np.asarray(lat) * 1000
    seg_in = [_resample_count(p, int(rng.integers(100, 601))) for p, _ in segs]
    seg_in = (seg_in * (n_lat // max(len(seg_in), 1) + 1))[:n_lat // 2]
    for p in seg_in[:10]:
        rec.segment(p)
    slat = []
    for p in seg_in:
        t0 = time.perf_counter()
        rec.segment(p)
        slat.append(time.perf_counter() - t0)
    slat = np.asarray(slat) * 1000
    return [
        {"name": "recognition held-out accuracy", "value": round(acc, 4), "unit": "fraction", "target": ">= 0.99"},
        {"name": "segmentation per-point accuracy", "value": round(seg_acc, 4), "unit": "fraction", "target": ">= 0.97"},
        {"name": "recognize() latency p50 (1-5 strokes, 100-600 pts)", "value": round(float(np.percentile(lat, 50)), 3), "unit": "ms", "target": "<= 1"},
        {"name": "recognize() latency p99 (1-5 strokes, 100-600 pts)", "value": round(float(np.percentile(lat, 99)), 3), "unit": "ms", "target": "<= 3"},
        {"name": "segment() latency p50 (100-600 pts)", "value": round(float(np.percentile(slat, 50)), 3), "unit": "ms", "target": "<= 5"},
        {"name": "segment() latency p99 (100-600 pts)", "value": round(float(np.percentile(slat, 99)), 3), "unit": "ms", "target": "<= 5"},
    ]


if __name__ == "__main__":
    import json
    import sys

    print(json.dumps(run(quick="--quick" in sys.argv), indent=1))
