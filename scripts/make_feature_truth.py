"""Write tests/data/classifier_features_truth.npz: inputs and outputs of the recognizer's
feature extraction (features.classifier_features with its `keep` dict, runtime._not_downward)
as computed by the numpy code of commit 43c8e98, before it was ported to numba. The kernels'
test (tests/test_recognition_kernels.py) compares the current code with it.

    python scripts/make_feature_truth.py [OUT]

(The file was written by this script at 43c8e98, from a git worktree of that commit; the
numba code writes the same file, bit for bit, on the machine that made it.)

Drawings: the smallest of the shifted human drawings of every built-in type (the file stays
small), a few negatives, a typical drawing of two types, and degenerate polylines (a 5-point
square, a 2-point line, a single point, duplicate points, a 240 Hz stroke). Inputs are stored
as float32 (what the drawing model gives; as_strokes makes them float64).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from buildingsketch.engine.recognition import evaluation as E
from buildingsketch.engine.recognition import features as F
from buildingsketch.engine.recognition.data import builtin_registry
from buildingsketch.engine.recognition.runtime import _not_downward

SEQ = (60, 12, 120)


def drawings() -> list[list[np.ndarray]]:
    reg = builtin_registry()
    rows = E.shifted_set(reg, 24, seed=616161)
    by_type: dict[str, list] = {}
    for s, name, _ in rows:
        by_type.setdefault(name, []).append(s)
    out = []
    for name, xs in by_type.items():
        xs = sorted(xs, key=lambda s: sum(len(p) for p in s))
        out += xs[:3]  # the smallest three (by points)
        if name in ("cuboid", "stairs"):
            out.append(xs[len(xs) // 2])  # and a typical one (a 240 Hz one is 6000 points: too big to store)
    negs = sorted(E.negative_set(reg, 24, seed=626262), key=lambda s: sum(len(p) for p in s))
    out += negs[:5]
    rng = np.random.default_rng(5)
    sq = np.array([[0, 1, 0], [0.4, 1, 0], [0.4, 1, 0.4], [0, 1, 0.4], [0, 1, 0]], float)
    t = np.linspace(0, 1, 240)  # one second at 240 Hz: a jittery arc
    dense = np.stack([0.3 * np.cos(3 * t), 0.8 + 0.01 * t, 0.3 * np.sin(3 * t)], 1)
    dense += rng.normal(scale=0.0007, size=(240, 3))
    down = np.array([[0, 1, 0], [0, 0.6, 0]], float)
    out += [
        [sq],  # a square given by its corners
        [sq, down, down + [0.4, 0, 0]],  # a cuboid of polylines
        [sq, np.array([[0.1, 1.0, 0.1], [0.3, 1.0, 0.1]])],  # a second flat stroke: not downward
        [np.array([[0, 0.5, 0], [0.3, 0.5, 0.1]])],  # a 2-point line
        [np.array([[0.1, 0.2, 0.3]])],  # a single point (no extent)
        [np.array([[0.1, 0.2, 0.3]]), np.array([[0.1, 0.2, 0.3], [0.5, 0.2, 0.3]])],  # a point and a line
        [np.repeat(sq, 3, axis=0)],  # every corner three times
        [np.array([[0.2, 0.4, 0.1]] * 30)],  # 30 times the same point
        [np.concatenate([np.array([[0.0, 0.3, 0.0]] * 20), np.linspace([0, 0.3, 0], [0.2, 0.3, 0.0], 20)])],
        [dense],
        [dense, dense[::-1] + [0, -0.3, 0]],
        [sq + 100.0, down + 100.0],  # far from the origin
    ]
    return [[np.asarray(p, np.float32) for p in s] for s in out]


def main(path: Path):
    pts, sizes, nstk = [], [], []
    T, feats, ksizes, kpts, ktop, nd_keep, nd_raw = [], [], [], [], [], [], []
    for s in drawings():
        pts += s
        sizes += [len(p) for p in s]
        nstk.append(len(s))
        st = F.as_strokes(s)
        keep: dict = {}
        f = F.classifier_features(st, SEQ, keep)
        if f is None:
            T.append(-1)
            ksizes.append(0)
            ktop.append(-1)
            nd_keep.append("<none>")
        else:
            T.append(len(f))
            feats.append(f)
            ks = keep["strokes"]
            ksizes.append(len(ks))
            kpts += ks
            tops = [i for i, a in enumerate(ks) if a.shape == keep["top"].shape and np.array_equal(a, keep["top"])]
            ktop.append(tops[0])
            nd_keep.append(_not_downward(ks) or "")
        nd_raw.append(_not_downward(st) or "")
    np.savez_compressed(
        path, pts=np.concatenate(pts).astype(np.float32), sizes=np.array(sizes, np.int64),
        nstrokes=np.array(nstk, np.int64), seq=np.array(SEQ, np.int64), T=np.array(T, np.int64),
        feats=np.concatenate(feats).astype(np.float32), keep_nstrokes=np.array(ksizes, np.int64),
        keep_sizes=np.array([len(a) for a in kpts], np.int64), keep_pts=np.concatenate(kpts),
        keep_top=np.array(ktop, np.int64), not_downward_keep=np.array(nd_keep), not_downward_raw=np.array(nd_raw))
    print(f"{len(nstk)} drawings, {len(pts)} strokes, {sum(sizes)} points -> {path} "
          f"({path.stat().st_size // 1024} KB)")


if __name__ == "__main__":
    default = Path(__file__).resolve().parents[1] / "tests/data/classifier_features_truth.npz"
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else default)
