"""The recognizer at run time: onnxruntime + numpy only (torch is a training-time dependency).

Models (in `buildingsketch/assets/models/`, made by `buildingsketch train`):
  * recognizer.onnx: an LSTM embedding network, input `x` float32 (B, T, 11) with T dynamic,
    output `embedding` float32 (B, 32), L2-normalised.
  * recognizer.json: the trained cosine-classifier head (one unit vector per trained class,
    including the background class `__none__`), the logit scale and the calibrated threshold.
  * segmenter.onnx: a PointNet, inputs `x` float32 (B, N, 26) and `mask` float32 (B, N), output
    `logits` float32 (B, N, 3); N dynamic (up to 500 points; more are subsampled). Post-processing:
    each run between corners takes its majority label, then tiny runs are merged (§4.2).

How plug-in types join without retraining (docs/recognition.md): every registered type gets a
prototype, a unit vector in embedding space. A type the head was trained on uses its trained
vector; any other type (a third-party plug-in) gets the normalised mean embedding of 64 augmented
samples of its own template, computed when the Recognizer is created, seeded by the type's name,
provider and version, and cached per process. Scores are a softmax of scale x cosine over the
registered types plus the background class; the best type wins if its probability reaches the
calibrated threshold, otherwise the label is None.
"""
from __future__ import annotations

import hashlib
import json
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from buildingsketch.engine.recognition import features as F
from buildingsketch.engine.recognition import straw

NONE_CLASS = "__none__"
PROTOTYPE_SAMPLES = 64


def model_dir() -> Path:
    import buildingsketch.assets as assets

    return Path(assets.__file__).resolve().parent / "models"


@dataclass
class Prediction:
    label: str | None
    confidence: float
    scores: dict[str, float] = field(default_factory=dict)


def _session(path: Path, threads: int):
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads = int(threads)
    so.inter_op_num_threads = 1
    so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    so.add_session_config_entry("session.intra_op.allow_spinning", "0")
    so.use_deterministic_compute = True
    so.log_severity_level = 3
    return ort.InferenceSession(str(path), sess_options=so, providers=["CPUExecutionProvider"])


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


_PROTO_CACHE: dict[tuple, np.ndarray | None] = {}
_PROTO_LOCK = threading.Lock()


def _type_key(t) -> tuple:
    return (t.name, t.provider, t.version)


def _seed_for(t) -> int:
    h = hashlib.sha256(f"{t.name}|{t.provider}|{t.version}".encode()).digest()
    return int.from_bytes(h[:8], "little")


def run_majority(prob: np.ndarray) -> np.ndarray:
    """Labels from per-point probabilities (N, 3): corners where corner is most likely; every
    maximal run between corners then becomes all line or all curve, whichever has the larger
    summed log-probability (a run between two corners is one straight or one curved piece)."""
    lab = np.argmax(prob, axis=1).astype(np.int8)
    nc = lab != 0
    if not nc.any():
        return lab
    d = np.diff(np.concatenate([[0], nc.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    ll = np.log(np.maximum(prob[:, 1:], 1e-9))
    cs = np.concatenate([np.zeros((1, 2)), np.cumsum(ll, axis=0)])
    for a, b in zip(starts, ends):
        tot = cs[b] - cs[a]
        lab[a:b] = 1 if tot[0] >= tot[1] else 2
    return lab


def clean_runs(labels: np.ndarray, min_run: int = 3) -> np.ndarray:
    """BuildingSketch §4.2 noise removal: line/curve runs shorter than `min_run` points take the
    label of their longer neighbouring run (corner runs are kept)."""
    lab = labels.copy()
    n = len(lab)
    if n == 0:
        return lab
    change = np.flatnonzero(np.diff(lab)) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [n]])
    for k, (a, b) in enumerate(zip(starts, ends)):
        if lab[a] == 0 or b - a >= min_run:
            continue
        left = (ends[k - 1] - starts[k - 1], lab[starts[k - 1]]) if k > 0 else (0, None)
        right = (ends[k + 1] - starts[k + 1], lab[starts[k + 1]]) if k + 1 < len(starts) else (0, None)
        cand = [c for c in (left, right) if c[1] is not None and c[1] != 0]
        if cand:
            lab[a:b] = max(cand, key=lambda c: c[0])[1]
    return lab


class Recognizer:
    """Classify strokes into the registered block types and segment freeform outlines.

    `registry` defaults to the installed plug-ins; `threads` is onnxruntime's intra-op thread
    count (1 is fastest for these small models, and deterministic)."""

    def __init__(self, registry=None, threads: int = 1, models: Path | str | None = None):
        if registry is None:
            from buildingsketch.engine.plugin_api import default_registry

            registry = default_registry()
        self.registry = registry
        self.threads = threads
        self.dir = Path(models) if models is not None else model_dir()
        self.errors: list[str] = []
        rec = self.dir / "recognizer.onnx"
        meta = self.dir / "recognizer.json"
        if not rec.exists() or not meta.exists():
            raise FileNotFoundError(f"recognizer model missing in {self.dir} (run `buildingsketch train`)")
        self._meta = json.loads(meta.read_text())
        if int(self._meta.get("features", F.CLS_FEATURES)) != F.CLS_FEATURES:
            raise RuntimeError(f"{meta} was trained with {self._meta.get('features')} features, this code "
                               f"computes {F.CLS_FEATURES}: retrain (`buildingsketch train`)")
        self._sess = _session(rec, threads)
        self._in = self._sess.get_inputs()[0].name
        self.scale = float(self._meta["scale"])
        self.seq = tuple(int(v) for v in self._meta.get("seq", F.SEQ_DEFAULT))
        self.threshold = float(self._meta.get("threshold", 0.5))
        self._trained = {n: np.asarray(w, dtype=np.float32) for n, w in
                         zip(self._meta["classes"], self._meta["weights"])}
        seg = self.dir / "segmenter.onnx"
        self._seg = _session(seg, threads) if seg.exists() else None
        self._warm_up()
        self.names = list(registry.names)
        self._build_prototypes()

    # ------------------------------------------------------------------ internals
    def _warm_up(self):
        for T in (F.seq_len(1, self.seq), F.seq_len(5, self.seq)):
            self._sess.run(None, {self._in: np.zeros((1, T, F.CLS_FEATURES), np.float32)})
        if self._seg is not None:
            for n in (100, 500):
                self._seg.run(None, {"x": np.zeros((1, n, F.SEG_FEATURES), np.float32),
                                     "mask": np.ones((1, n), np.float32)})

    def embed(self, feats: list[np.ndarray]) -> np.ndarray:
        """Embeddings (K, D) for classifier feature sequences (batched by length)."""
        out = np.zeros((len(feats), int(self._meta["dim"])), np.float32)
        by_len: dict[int, list[int]] = {}
        for i, f in enumerate(feats):
            by_len.setdefault(len(f), []).append(i)
        for T, idx in sorted(by_len.items()):
            x = np.stack([feats[i] for i in idx]).astype(np.float32)
            out[idx] = self._sess.run(None, {self._in: x})[0]
        return out

    def _prototype(self, t) -> np.ndarray | None:
        from buildingsketch.engine.recognition import augment

        key = _type_key(t) + (self.model_hashes().get("recognizer.onnx", ""),)
        with _PROTO_LOCK:
            if key in _PROTO_CACHE:
                return _PROTO_CACHE[key]
        rng = np.random.default_rng(_seed_for(t))
        feats = []
        try:
            for _ in range(PROTOTYPE_SAMPLES):
                s = augment.augment(t.template(rng), rng, t.category, "train")
                f = F.classifier_features(F.as_strokes(s), self.seq)
                if f is not None:
                    feats.append(f)
        except Exception as e:  # a third party's template that raises: isolate it
            self.errors.append(f"plug-in {t.name!r}: template failed: {type(e).__name__}: {e}")
            feats = []
        proto = None
        if len(feats) >= 8:
            e = self.embed(feats).mean(axis=0)
            proto = (e / max(np.linalg.norm(e), 1e-9)).astype(np.float32)
        elif not self.errors or t.name not in self.errors[-1]:
            self.errors.append(f"plug-in {t.name!r}: template gave too few usable samples")
        with _PROTO_LOCK:
            _PROTO_CACHE[key] = proto
        return proto

    def _build_prototypes(self):
        rows, self.prototype_source = [], {}
        for t in self.registry:
            if t.name in self._trained:
                rows.append(self._trained[t.name])
                self.prototype_source[t.name] = "trained"
            else:
                p = self._prototype(t)
                rows.append(p if p is not None else np.full(int(self._meta["dim"]), np.nan, np.float32))
                self.prototype_source[t.name] = "template" if p is not None else "failed"
        rows.append(self._trained[NONE_CLASS])
        self._W = np.stack(rows).astype(np.float32) if rows else np.zeros((0, int(self._meta["dim"])), np.float32)
        self._valid = np.isfinite(self._W).all(axis=1)
        self._W[~self._valid] = 0.0
        self._WT = np.ascontiguousarray((self.scale * self._W).T)  # scaled, for one matmul
        self._mask = np.where(self._valid, 0.0, -np.inf).astype(np.float32)[None]

    def _empty(self) -> Prediction:
        return Prediction(None, 0.0, {n: 0.0 for n in self.names})

    def probabilities(self, emb: np.ndarray) -> np.ndarray:
        """(K, n_types + 1) softmax over registered types plus the background class."""
        logits = emb @ self._WT + self._mask
        p = np.exp(logits - logits.max(axis=1, keepdims=True))
        return p / p.sum(axis=1, keepdims=True)

    # ------------------------------------------------------------------ API
    def predict(self, strokes) -> Prediction:
        """The block type `strokes` (a list of (N, 3) arrays) means; label None if unsure.
        Raises ValueError only for input of the wrong structure (not a list of (N, 3))."""
        st = F.as_strokes(strokes)
        f = F.classifier_features(st, self.seq)
        if f is None or not self.names:
            return self._empty()
        e = self._sess.run(None, {self._in: f[None]})[0]
        return self._decide(self.probabilities(e)[0])

    def _decide(self, p: np.ndarray) -> Prediction:
        pl = p.tolist()
        scores = dict(zip(self.names, pl))
        k = int(np.argmax(p[:-1]))
        conf = pl[k]
        label = self.names[k] if conf >= self.threshold else None
        return Prediction(label, min(max(conf, 0.0), 1.0), scores)

    def predict_many(self, samples) -> list[Prediction]:
        feats, idx = [], []
        out: list[Prediction | None] = [None] * len(samples)
        for i, s in enumerate(samples):
            f = F.classifier_features(F.as_strokes(s), self.seq)
            if f is None:
                out[i] = self._empty()
            else:
                feats.append(f)
                idx.append(i)
        if feats:
            P = self.probabilities(self.embed(feats))
            for i, p in zip(idx, P):
                out[i] = self._decide(p)
        return out  # type: ignore[return-value]

    def segment(self, points, clean: bool = True) -> np.ndarray:
        """Per-point labels int8 (N,) for one stroke: 0 corner, 1 line, 2 curve (PointNet;
        the straw corner finder when no segmenter model is installed)."""
        p = np.asarray(points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"points must have shape (N, 3), got {p.shape}")
        if len(p) > F.MAX_POINTS:
            raise ValueError(f"too many points (more than {F.MAX_POINTS})")
        n = len(p)
        out = np.full(n, 1, dtype=np.int8)
        ok = np.isfinite(p).all(axis=1)
        q = p[ok]
        if len(q) < 3 or np.ptp(q, axis=0).max() < 1e-6:
            return out
        if self._seg is None:
            out[ok] = straw.segment(q)
            return out
        idx = F.seg_subsample(len(q))
        x = F.segment_features(q[idx])[None]
        logits = self._seg.run(None, {"x": x, "mask": np.ones((1, len(idx)), np.float32)})[0][0]
        if clean:
            e = np.exp(logits - logits.max(axis=1, keepdims=True))
            lab = clean_runs(run_majority(e / e.sum(axis=1, keepdims=True)))
        else:
            lab = np.argmax(logits, axis=1).astype(np.int8)
        if len(idx) < len(q):
            pos = np.searchsorted(idx, np.arange(len(q)))
            pos = np.clip(pos, 0, len(idx) - 1)
            prev = np.clip(pos - 1, 0, len(idx) - 1)
            nearer = np.where(np.abs(idx[prev] - np.arange(len(q))) <= np.abs(idx[pos] - np.arange(len(q))), prev, pos)
            lab = lab[nearer]
        out[ok] = lab
        return out

    def model_hashes(self) -> dict[str, str]:
        if not hasattr(self, "_hashes"):
            self._hashes = {p.name: _sha256(p) for p in sorted(self.dir.glob("*"))
                            if p.suffix in (".onnx", ".json") and p.name != "metrics.json"}
        return dict(self._hashes)


_CACHE: dict[tuple, Recognizer] = {}
_CACHE_LOCK = threading.Lock()


def get_recognizer(registry=None, threads: int = 1) -> Recognizer:
    """One Recognizer per (registry contents, threads), per process."""
    if registry is None:
        from buildingsketch.engine.plugin_api import default_registry

        registry = default_registry()
    key = (id(registry), tuple(_type_key(t) for t in registry), threads)
    with _CACHE_LOCK:
        r = _CACHE.get(key)
        if r is None:
            r = Recognizer(registry, threads)
            _CACHE[key] = r
        return r


def recognize(strokes, registry=None) -> Prediction:
    """Recognize the block type a list of (N, 3) strokes means (see interfaces.md)."""
    return get_recognizer(registry).predict(strokes)
