"""Recognition benchmarks: accuracy and latency of the shipped models (one thread).

`run(quick=False) -> list[dict]`, each {"name", "value", "unit", "target"}:
  * template held-out: the templates with the harder augmentation, seeds of their own;
  * shifted held-out (the honest figure): the human drawing model's *shifted* parameter set
    (engine/recognition/evaluation.py, human.py), overall, per class and per phenomenon;
  * negatives rejected (training kinds at the test level + kinds training never saw);
  * the $P point-cloud recognizer lifted to 3-D on the same sets, as a baseline;
  * sampling invariance: one shape at 30-240 Hz, as 5-80 points per edge, as its corners;
  * latency of recognize() for every stroke count 1-5 (real drawings, not repeated strokes);
  * segmentation per point and per outline.
"""
from __future__ import annotations

import time

import numpy as np


def _resample_count(p: np.ndarray, n: int) -> np.ndarray:
    idx = np.linspace(0, len(p) - 1, n)
    return np.stack([np.interp(idx, np.arange(len(p)), p[:, k]) for k in range(3)], 1).astype(np.float32)


def _row(name, value, unit, target=""):
    return {"name": name, "value": round(float(value), 4), "unit": unit, "target": target}


def sampling_variants(seed: int = 5) -> list[tuple[str, list[list[np.ndarray]]]]:
    """Clean shapes given in many samplings: (truth, [strokes per variant])."""
    rng = np.random.default_rng(seed)
    out = []

    def edges(v, k, y=0.3):
        v = np.vstack([v, v[:1]])
        pts = [v[:1]]
        for a, b in zip(v[:-1], v[1:]):
            pts.append(a + (b - a) * (np.arange(1, k + 1) / k)[:, None])
        p = np.concatenate(pts)
        return np.stack([p[:, 0], np.full(len(p), y), p[:, 1]], 1)

    def by_time(v, hz, y=0.3, speed=0.4):
        p = edges(v, 400, y)
        s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
        t = np.arange(0, s[-1] / speed, 1 / hz) * speed
        t = np.append(t, s[-1])
        return np.stack([np.interp(t, s, p[:, k]) for k in range(3)], 1)

    for _ in range(4):
        a, b = rng.uniform(0.08, 0.4, 2)
        yaw = rng.uniform(0, np.pi)
        R = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
        quad = np.array([[0, 0], [a, 0], [a, b], [0, b]]) @ R.T
        hexa = np.stack([np.cos(np.arange(6) * np.pi / 3), np.sin(np.arange(6) * np.pi / 3)], 1) * a / 2 @ R.T
        tee = np.array([[0, 0], [3, 0], [3, 1], [2, 1], [2, 3], [1, 3], [1, 1], [0, 1]], float) * a / 3 @ R.T
        th = np.linspace(0, 2 * np.pi, 64, endpoint=False)
        ell = np.stack([a / 2 * np.cos(th), b / 2 * np.sin(th)], 1) @ R.T
        for truth, v in (("cuboid", quad), ("freeform", hexa), ("freeform", tee), ("cylinder", ell)):
            var = [[edges(v, k)] for k in ((1, 5, 10, 20, 40, 80) if len(v) < 20 else (1, 2, 4))]
            var += [[by_time(v, hz)] for hz in (30, 60, 90, 144, 240)]
            out.append((truth, var))
    return out


def run(quick: bool = False) -> list[dict]:
    from buildingsketch.engine.recognition import augment as aug
    from buildingsketch.engine.recognition import evaluation as E
    from buildingsketch.engine.recognition import get_recognizer, recognize
    from buildingsketch.engine.recognition.data import builtin_registry, segmentation_sample

    reg = builtin_registry()
    rec = get_recognizer(reg)
    per_class = 20 if quick else 100
    n_shift = 30 if quick else 500  # per type: at 200 one drawing is 0.5% of a class, the size of the differences we look for
    n_neg = 60 if quick else 600
    n_seg = 40 if quick else 200
    n_ff = 40 if quick else 1000  # freeform outlines for the facade-segment figure
    n_lat = 40 if quick else 200  # per stroke count
    rows = []

    # template held-out accuracy (the generator the model was trained from)
    samples, truth = [], []
    for i, t in enumerate(reg):
        rng = np.random.default_rng([90210, i])
        for _ in range(per_class):
            samples.append(aug.augment(t.template(rng), rng, t.category, "test"))
            truth.append(t.name)
    preds = rec.predict_many(samples)
    rows.append(_row("template held-out accuracy", np.mean([p.label == y for p, y in zip(preds, truth)]),
                     "fraction", ">= 0.99"))

    # shifted held-out: the honest figure
    sh = E.shifted_set(reg, n_shift)
    sp = rec.predict_many([s for s, _, _ in sh])
    lab = [p.label for p in sp]
    rows.append(_row("shifted held-out accuracy (human model, shifted ranges)",
                     np.mean([a == t for a, (_, t, _) in zip(lab, sh)]), "fraction", ">= 0.99"))
    for name, acc in E.per_class(sh, lab).items():
        rows.append(_row(f"  shifted {name}", acc, "fraction", ">= 0.98"))
    if n_shift > 200:  # the first 200 per type: the set of earlier figures (same drawings)
        first = [i for i in range(len(sh)) if i % n_shift < 200]
        rows.append(_row("  shifted, first 200 per type (earlier stops' set)",
                         np.mean([lab[i] == sh[i][1] for i in first]), "fraction"))
    for name, n, acc in E.phenomena(sh, lab):
        rows.append(_row(f"  shifted: {name} (n={n})", acc, "fraction"))
    negs = E.negative_set(reg, n_neg)
    npred = rec.predict_many(negs)
    rows.append(_row("negatives rejected", np.mean([p.label is None for p in npred]), "fraction", ">= 0.95"))
    for half, sel in (("training kinds, test level", slice(0, None, 2)), ("unseen kinds", slice(1, None, 2))):
        rows.append(_row(f"  negatives rejected: {half}", np.mean([p.label is None for p in npred[sel]]), "fraction"))

    # $P lifted to 3-D on the same sets (fewer samples: it is slow in numpy)
    dp = E.DollarP3D(reg, per_class=8 if quick else 16)
    cal = E.shifted_set(reg, 4 if quick else 10, seed=E.CAL_SEED)
    # calibration split for $P: train-level human data, like our threshold's
    from buildingsketch.engine.recognition import human as H

    calp = []
    for ci, t in enumerate(reg):
        rng = np.random.default_rng([E.CAL_SEED, 3, ci])
        for _ in range(4 if quick else 10):
            calp.append((H.draw(t.name, rng, "train")[0] if t.name in H.TYPES else
                         aug.augment(t.template(rng), rng, t.category, "train"), t.name))
    del cal
    calneg = E.negative_set(reg, 20 if quick else 60, seed=E.CAL_SEED)
    dp.calibrate(calp, calneg)
    sub = sh[:: max(1, len(sh) // (100 if quick else 600))]
    dres = [dp.classify(s) for s, _, _ in sub]
    rows.append(_row("$P-3D baseline: shifted accuracy, argmax", np.mean([l == t for (l, _), (_, t, _) in zip(dres, sub)]), "fraction"))
    dlab = [l if d <= dp.threshold else None for l, d in dres]
    rows.append(_row("$P-3D baseline: shifted accuracy, with its threshold", np.mean([l == t for l, (_, t, _) in zip(dlab, sub)]), "fraction"))
    for name, acc in E.per_class(sub, dlab).items():
        rows.append(_row(f"  $P-3D {name}", acc, "fraction"))
    for name, n, acc in E.phenomena(sub, dlab):
        rows.append(_row(f"  $P-3D: {name} (n={n})", acc, "fraction"))
    nsub = negs[:: max(1, len(negs) // (40 if quick else 200))]
    rows.append(_row("$P-3D baseline: negatives rejected", np.mean([dp.classify(s)[1] > dp.threshold for s in nsub]), "fraction"))

    # sampling invariance: the same clean shape in many samplings gets one label
    same = right = tot = 0
    for t, variants in sampling_variants():
        labs = [p.label for p in rec.predict_many(variants)]
        same += len(set(labs)) == 1
        right += sum(lb == t for lb in labs)
        tot += len(labs)
    nv = len(sampling_variants())
    rows.append(_row("sampling invariance: shapes with one label over all samplings", same / nv, "fraction", "1.0"))
    rows.append(_row("sampling invariance: variants labelled right", right / tot, "fraction"))

    # segmentation
    rng = np.random.default_rng(90211)
    segs = [segmentation_sample(rng, "test") for _ in range(n_seg)]
    outs = [rec.segment(p) for p, _ in segs]
    rows.append(_row("segmentation per-point accuracy", sum(int((o == lab).sum()) for o, (_, lab) in zip(outs, segs)) /
                     sum(len(lab) for _, lab in segs), "fraction", ">= 0.97"))
    rows.append(_row("segmentation outlines with every point right", np.mean([(o == lab).all() for o, (_, lab) in zip(outs, segs)]),
                     "fraction"))
    # freeform outlines only: every facade segment right (corners in order within 2% of the
    # perimeter, every line / curve run of the right kind: evaluation.segments_right)
    freeform_outline = reg["freeform"].outline_template
    # (1,000 outlines: at 200 one seed's figure moved by +-3%, more than the differences looked
    # for; the first 200 are the earlier stops' set, reported beside it)
    rng_f = np.random.default_rng(90213)
    ff = []
    for _ in range(n_ff):
        s, lab = freeform_outline(rng_f)
        ff.append(aug.augment_labeled(s[0], lab, rng_f, "test"))
    ok = [E.segments_right(rec.segment(p), lab) for p, lab in ff]
    rows.append(_row(f"segmentation: freeform outlines with every facade segment right ({n_ff})",
                     np.mean(ok), "fraction", ">= 0.8"))
    if n_ff > 200:
        rows.append(_row("  the same, first 200 (earlier stops' set)", np.mean(ok[:200]), "fraction"))

    # latency: real drawings with 1-5 strokes (the shifted set grouped by stroke count)
    pool = E.shifted_set(reg, 12 if quick else 60, seed=90212)
    by_n: dict[int, list] = {}
    for s, _, _ in pool:
        by_n.setdefault(len(s), []).append(s)
    for s, _, _ in pool[:20]:
        recognize(s, registry=reg)
    allat = []
    for k in range(1, 6):
        xs = by_n.get(k, [])
        if not xs:
            continue
        lat = []
        for j in range(n_lat):
            s = xs[j % len(xs)]
            t0 = time.perf_counter()
            recognize(s, registry=reg)
            lat.append(time.perf_counter() - t0)
        lat = np.asarray(lat) * 1000
        allat.append(lat)
        rows.append(_row(f"  recognize() p50 / p99, {k} stroke(s) ({len(xs)} drawings)", np.percentile(lat, 50), "ms",
                         f"p99 {np.percentile(lat, 99):.2f}"))
    lat = np.concatenate(allat)
    rows.insert(len(rows) - len(allat), _row("recognize() latency p50 (1-5 strokes, equal share)", np.percentile(lat, 50), "ms", "<= 1"))
    rows.insert(len(rows) - len(allat), _row("recognize() latency p99 (1-5 strokes, equal share)", np.percentile(lat, 99), "ms", "<= 3"))
    seg_in = [_resample_count(p, int(rng.integers(100, 601))) for p, _ in segs]
    for p in seg_in[:10]:
        rec.segment(p)
    slat = []
    for p in seg_in:
        t0 = time.perf_counter()
        rec.segment(p)
        slat.append(time.perf_counter() - t0)
    slat = np.asarray(slat) * 1000
    rows.append(_row("segment() latency p50 (100-600 pts)", np.percentile(slat, 50), "ms", "<= 5"))
    rows.append(_row("segment() latency p99 (100-600 pts)", np.percentile(slat, 99), "ms", "<= 5"))
    from buildingsketch.engine.recognition.runtime import model_dir

    rows.append(_row("model files (recognizer*.onnx + recognizer.json + segmenter.onnx + outline.onnx)",
                     sum(p.stat().st_size for p in model_dir().iterdir() if p.suffix in (".onnx", ".json")
                         and p.name != "metrics.json") / 1e6, "MB", "<= 1"))
    return rows


if __name__ == "__main__":
    import json
    import sys

    print(json.dumps(run(quick="--quick" in sys.argv), indent=1))
