"""The recognizer at run time: onnxruntime, numpy and the numba kernels of features.py and
geometry.py (torch is a training-time dependency).

Models (in `buildingsketch/assets/models/`, made by `buildingsketch train`):
  * recognizer.onnx: an LSTM embedding network, input `x` float32 (B, T, 11) with T dynamic,
    output `embedding` float32 (B, 32), L2-normalised.
  * recognizer.json: the trained cosine-classifier head (one unit vector per trained class,
    including the background class `__none__`), the logit scale and the calibrated threshold;
    "members": the heads of the other networks of the classifier ensemble, recognizer_K.onnx
    (`buildingsketch train --part classifier --member K`), same input and output. The
    probabilities are the mean of the members' softmaxes.
  * segmenter.onnx: a PointNet, inputs `x` float32 (B, N, 27) and `mask` float32 (B, N), output
    `logits` float32 (B, N, 3); N dynamic (up to 500 points; more are subsampled); beside it
    any segmenter_K.onnx (`buildingsketch train --part segmenter --member K`), averaged alike.
    Post-processing: each run between corners takes its majority label, then tiny runs are
    merged (§4.2).
  * outline.onnx: the outline model (outline_model.py), input `x` float32 (B, 6, 128), output
    `logits` (B, 3) for cuboid / cylinder / freeform: a third input of the mass arbiter, loaded
    where recognizer.json's arbiter was fitted with it (`buildingsketch train --part outline`).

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
from numba import njit

from buildingsketch.engine.recognition import features as F
from buildingsketch.engine.recognition import geometry as G
from buildingsketch.engine.recognition.outline_model import OUTLINE_FILE, OutlineModel, ring_channels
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
    # one line for the user: the two closest types and, for a rejection, what was missing
    reason: str = ""


MASS_TYPES = ("cuboid", "cylinder", "freeform")
OPEN_GAP = 0.3  # end-to-start distance / length above which an outline is open, not a mass
MIN_SOLIDITY = 0.1  # signed enclosed area / convex hull area below which a loop crosses itself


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


@dataclass
class _Member:
    """One network of the classifier ensemble: its session and its head (trained unit vectors
    by class name; W / WT / mask over the registered types are set by _build_prototypes)."""
    file: str
    sess: object
    inp: str
    scale: float
    dim: int
    trained: dict
    W: np.ndarray | None = None
    valid: np.ndarray | None = None
    WT: np.ndarray | None = None
    mask: np.ndarray | None = None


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


SEG_MIN_CORNER = (3, 0.02)  # corner runs shorter than max(3 points, 2% of the stroke) are noise


def drop_short_corners(labels: np.ndarray, min_corner: tuple = SEG_MIN_CORNER) -> np.ndarray:
    """Corner runs shorter than max(min_corner[0], min_corner[1] x N) points are noise (a
    flicker of the corner class at a stroke's ends or on a bumpy side, where a real corner
    spans ~2.5% of the perimeter on either side): they take the label of the neighbouring
    line / curve run (the left one where both exist). (Chosen on tuning seeds of the
    segmentation generator, not the benchmark's: outlines with every facade segment right
    0.72 -> 0.77 with the 24-epoch segmenter)."""
    lab = labels.copy()
    n = len(lab)
    lim = max(int(min_corner[0]), int(min_corner[1] * n))
    change = np.flatnonzero(np.diff(lab)) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [n]])
    for a, b in zip(starts, ends):
        if lab[a] != 0 or b - a >= lim:
            continue
        left = lab[a - 1] if a > 0 else 0
        right = lab[b] if b < n else 0
        lab[a:b] = left if left != 0 else (right if right != 0 else 1)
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
        self.seq = tuple(int(v) for v in self._meta.get("seq", F.SEQ_DEFAULT))
        self.threshold = float(self._meta.get("threshold", 0.5))
        # the classifier ensemble: recognizer.onnx with the head in recognizer.json, then the
        # members trained with `buildingsketch train --member K` (each its own LSTM and head);
        # the probabilities are the mean over the members (independently trained networks err on
        # different drawings)
        heads = [{"onnx": "recognizer.onnx", **self._meta}] + [m for m in self._meta.get("members", []) if m]
        self._members = []
        for h in heads:
            path = self.dir / str(h["onnx"])
            if Path(str(h["onnx"])).name != str(h["onnx"]) or not path.exists():
                raise FileNotFoundError(f"recognizer ensemble member {h['onnx']!r} missing in {self.dir}")
            sess = _session(path, threads)
            self._members.append(_Member(str(h["onnx"]), sess, sess.get_inputs()[0].name, float(h["scale"]),
                                         int(h.get("dim", self._meta["dim"])),
                                         {n: np.asarray(w, dtype=np.float32) for n, w in zip(h["classes"], h["weights"])}))
        arb = self._meta.get("arbiter")
        self.arbiter = G.MassArbiter(arb) if arb and int(arb.get("features", -1)) == G.GEO_FEATURES else None
        # the outline model, the arbiter's third opinion (outline_model.py), where it was fitted with one
        self.outline = None
        if self.arbiter is not None and self.arbiter.uses_outline:
            path = self.dir / OUTLINE_FILE
            if not path.exists():
                raise FileNotFoundError(f"outline model {OUTLINE_FILE} missing in {self.dir} (its arbiter uses it)")
            self.outline = OutlineModel(_session(path, threads))
        # the segmenter, and the other members of its ensemble (segmenter_K.onnx, `buildingsketch
        # train --part segmenter --member K`): per-point probabilities are their mean
        seg = self.dir / "segmenter.onnx"
        self._segs = []
        for path in ([seg] + sorted(self.dir.glob("segmenter_*.onnx"))) if seg.exists() else []:
            sess = _session(path, threads)
            width = sess.get_inputs()[0].shape[-1]
            if isinstance(width, int) and width != F.SEG_FEATURES:
                raise RuntimeError(f"{path} was trained with {width} features per point, this code computes "
                                   f"{F.SEG_FEATURES}: retrain (`buildingsketch train --part segmenter`)")
            self._segs.append(sess)
        self.names = list(registry.names)
        if before_compile is not None and kernels_cached() is False:
            before_compile()
        self._build_prototypes()
        self._warm_up()

    # ------------------------------------------------------------------ internals
    def _warm_up(self):
        """Run the models and the compiled kernels once, so that the user's first stroke does not
        pay for it: onnxruntime's first runs, and numba's compilation (seconds) or loading from
        its cache (features.py, geometry.py, _not_downward), by a full predict of a cuboid."""
        for m in self._members:
            for T in (F.seq_len(1, self.seq), F.seq_len(5, self.seq)):
                m.sess.run(None, {m.inp: np.zeros((1, T, F.CLS_FEATURES), np.float32)})
        for sess in self._segs:
            for n in (100, 500):
                sess.run(None, {"x": np.zeros((1, n, F.SEG_FEATURES), np.float32),
                                "mask": np.ones((1, n), np.float32)})
        self._warm_up_error = None
        try:  # a failure here must not break creation: the first predict would show it
            t = np.linspace(0.0, 0.4, 25)[:-1]
            o, h = np.zeros_like(t), np.full_like(t, 0.4)
            ring = np.concatenate([np.stack([t, o], 1), np.stack([h, t], 1), np.stack([0.4 - t, h], 1),
                                   np.stack([o, 0.4 - t], 1), [[0.0, 0.0]]])
            top = np.stack([ring[:, 0], np.full(len(ring), 1.0), ring[:, 1]], 1)
            y = np.linspace(1.0, 0.6, 20)
            cuboid = [top] + [np.stack([np.full(20, x), y, np.zeros(20)], 1) for x in (0.0, 0.4)]
            self.predict(cuboid)
            G.outline_features(F.as_strokes(cuboid))  # the path without a kept outline
        except Exception as e:  # pragma: no cover - a broken kernel
            self._warm_up_error = f"{type(e).__name__}: {e}"

    def embed(self, feats: list[np.ndarray], member: int = 0) -> np.ndarray:
        """Embeddings (K, D) of one ensemble member for classifier feature sequences (batched
        by length)."""
        m = self._members[member]
        out = np.zeros((len(feats), m.dim), np.float32)
        by_len: dict[int, list[int]] = {}
        for i, f in enumerate(feats):
            by_len.setdefault(len(f), []).append(i)
        for T, idx in sorted(by_len.items()):
            x = np.stack([feats[i] for i in idx]).astype(np.float32)
            out[idx] = m.sess.run(None, {m.inp: x})[0]
        return out

    def _mean_probabilities(self, emb_of) -> np.ndarray:
        """The mean over the ensemble's members of probabilities(emb_of(k), k): the members'
        logits stacked into one (members, K, C) array, so that the softmax is one set of numpy
        calls (for one drawing that is most of its cost), then summed in member order."""
        ms = self._members
        L = np.concatenate([(emb_of(k) @ m.WT + m.mask)[None] for k, m in enumerate(ms)])  # np.stack: slower
        L -= L.max(axis=2, keepdims=True)
        np.exp(L, out=L)
        L /= L.sum(axis=2, keepdims=True)
        P = L[0].copy()
        for k in range(1, len(ms)):
            P += L[k]
        return P * (1.0 / len(ms))

    def scores(self, feats: list[np.ndarray]) -> np.ndarray:
        """(K, n_types + 1) probabilities over the registered types plus the background class:
        the mean over the ensemble's members."""
        return self._mean_probabilities(lambda k: self.embed(feats, k))

    def _prototype(self, t, member: int = 0) -> np.ndarray | None:
        from buildingsketch.engine.recognition import augment

        key = _type_key(t) + (self.model_hashes().get(self._members[member].file, ""),)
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
            e = self.embed(feats, member).mean(axis=0)
            proto = (e / max(np.linalg.norm(e), 1e-9)).astype(np.float32)
        elif not self.errors or t.name not in self.errors[-1]:
            self.errors.append(f"plug-in {t.name!r}: template gave too few usable samples")
        with _PROTO_LOCK:
            _PROTO_CACHE[key] = proto
        return proto

    def _build_prototypes(self):
        self.prototype_source = {}
        for k, m in enumerate(self._members):
            rows = []
            for t in self.registry:
                if t.name in m.trained:
                    rows.append(m.trained[t.name])
                    src = "trained"
                else:
                    p = self._prototype(t, k)
                    rows.append(p if p is not None else np.full(m.dim, np.nan, np.float32))
                    src = "template" if p is not None else "failed"
                if k == 0 or src == "failed":
                    self.prototype_source[t.name] = src
            rows.append(m.trained[NONE_CLASS])
            W = np.stack(rows).astype(np.float32)
            valid = np.isfinite(W).all(axis=1)
            W[~valid] = 0.0
            m.W, m.valid = W, valid
            m.WT = np.ascontiguousarray((m.scale * W).T)  # scaled, for one matmul
            m.mask = np.where(valid, 0.0, -np.inf).astype(np.float32)[None]
        # the mass types the arbiter knows, by their index among the registered types
        self._mass_idx = None
        if self.arbiter is not None and all(n in self.names for n in self.arbiter.classes):
            self._mass_idx = np.array([self.names.index(n) for n in self.arbiter.classes])

    def _empty(self, st=None) -> Prediction:
        if not self.names:
            why = "unrecognized: no block types are installed"
        elif st is not None and len([s for s in st if len(s)]) > F.MAX_STROKES:
            why = (f"unrecognized: {len(st)} strokes; a block is at most {F.MAX_STROKES} "
                   "(press Generate after each block)")
        else:
            why = "unrecognized: nothing to recognize (no stroke with any extent)"
        return Prediction(None, 0.0, {n: 0.0 for n in self.names}, why)

    def probabilities(self, emb: np.ndarray, member: int = 0) -> np.ndarray:
        """(K, n_types + 1) softmax over registered types plus the background class, for one
        ensemble member's embeddings."""
        m = self._members[member]
        logits = emb @ m.WT + m.mask
        p = np.exp(logits - logits.max(axis=1, keepdims=True))
        return p / p.sum(axis=1, keepdims=True)

    # ------------------------------------------------------------------ API
    def predict(self, strokes) -> Prediction:
        """The block type `strokes` (a list of (N, 3) arrays) means; label None if unsure.
        Raises ValueError only for input of the wrong structure (not a list of (N, 3))."""
        st = F.as_strokes(strokes)
        keep: dict = {}
        f = F.classifier_features(st, self.seq, keep)
        if f is None or not self.names:
            return self._empty(st)
        x = f[None]  # one drawing: each session run directly (embed's batching costs ~10 us a member)
        ms = self._members
        p = self._mean_probabilities(lambda k: ms[k].sess.run(None, {ms[k].inp: x})[0])[0]
        return self._decide(p, st, keep)

    def _second_opinion(self, p: np.ndarray, st, top=None) -> tuple[np.ndarray, np.ndarray | None]:
        """The geometric arbiter (geometry.py) re-divides the probability the LSTM gives the
        mass types among them: a rough quadrilateral's rectangle fit outweighs a rounded
        corner, a hexagon's six corners an oval look. Other types' scores are unchanged."""
        if self._mass_idx is None:
            return p, None
        pm = p[self._mass_idx]
        tot = float(pm.sum())
        if tot < 0.02:  # not a mass: save the fits (they are a third of the run time)
            return p, None
        ring = np.empty((3, G.RING)) if self.outline is not None else None
        geo = G.outline_features(st, top, ring)
        if geo is None:
            return p, None
        lo = self.outline.log_probs(ring_channels(ring)) if self.outline is not None else None
        q = self.arbiter.probs(self.arbiter.inputs(geo, pm, lo))
        p = p.copy()
        p[self._mass_idx] = tot * q
        return p, geo

    def _decide(self, p: np.ndarray, st=None, keep: dict | None = None) -> Prediction:
        keep = keep or {}
        top = keep.get("top")
        geo = None
        if st is not None:
            p, geo = self._second_opinion(p, st, top)
        pl = p.tolist()
        scores = dict(zip(self.names, pl))
        k = int(np.argmax(p[:-1]))
        conf = pl[k]
        label = self.names[k] if conf >= self.threshold else None
        extra = None
        if label in MASS_TYPES and geo is not None and geo[2] > OPEN_GAP:
            label = None  # a mass needs a closed outline (the stroke language allows ~10% gaps)
        elif label in MASS_TYPES and geo is not None and geo[19] < MIN_SOLIDITY:
            # the enclosed area nearly cancels out: a loop that crosses itself (a figure 8)
            label, extra = None, "the outline crosses itself (a figure 8?): draw one simple loop for a mass"
        elif label in MASS_TYPES and st is not None and len(st) > 1:
            extra = _not_downward(keep.get("strokes") or st)
            if extra:
                label = None  # a mass is one outline plus downward strokes, nothing else
        if label is None and geo is None and st:
            geo = G.outline_features(st, top)  # for the hint only (rejections are rare)
        reason = _reason(label, scores, pl[-1], st, geo, self.threshold, extra)
        return Prediction(label, min(max(conf, 0.0), 1.0), scores, reason)

    def predict_many(self, samples) -> list[Prediction]:
        feats, idx = [], []
        out: list[Prediction | None] = [None] * len(samples)
        for i, s in enumerate(samples):
            st = F.as_strokes(s)
            keep: dict = {}
            f = F.classifier_features(st, self.seq, keep)
            if f is None:
                out[i] = self._empty(st)
            else:
                feats.append(f)
                idx.append((i, st, keep))
        if feats:
            P = self.scores(feats)
            for (i, st, keep), p in zip(idx, P):
                out[i] = self._decide(p, st, keep)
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
        if not self._segs:
            out[ok] = straw.segment(q)
            return out
        idx = F.seg_subsample(len(q))
        prob = self._seg_probs(q[idx])
        if clean:
            lab = clean_runs(drop_short_corners(run_majority(prob)))
        else:
            lab = np.argmax(prob, axis=1).astype(np.int8)
        if len(idx) < len(q):
            pos = np.searchsorted(idx, np.arange(len(q)))
            pos = np.clip(pos, 0, len(idx) - 1)
            prev = np.clip(pos - 1, 0, len(idx) - 1)
            nearer = np.where(np.abs(idx[prev] - np.arange(len(q))) <= np.abs(idx[pos] - np.arange(len(q))), prev, pos)
            lab = lab[nearer]
        out[ok] = lab
        return out

    def _seg_probs(self, q: np.ndarray) -> np.ndarray:
        """Per-point class probabilities (N, 3) for one stroke: the mean over the segmenters."""
        feed = {"x": F.segment_features(q)[None], "mask": np.ones((1, len(q)), np.float32)}
        out = None
        for sess in self._segs:
            logits = sess.run(None, feed)[0][0]
            e = np.exp(logits - logits.max(axis=1, keepdims=True))
            e /= e.sum(axis=1, keepdims=True)
            out = e if out is None else out + e
        return out * (1.0 / len(self._segs))

    def model_hashes(self) -> dict[str, str]:
        if not hasattr(self, "_hashes"):
            self._hashes = {p.name: _sha256(p) for p in sorted(self.dir.glob("*"))
                            if p.suffix in (".onnx", ".json") and p.name != "metrics.json"}
        return dict(self._hashes)


def _reversals(s: np.ndarray) -> int:
    """Direction reversals along the stroke's main axis (a scribble has many): turns of the
    position along that axis by more than 15% of its range (hysteresis, so jitter is not one)."""
    if len(s) < 8:
        return 0
    c = s - s.mean(axis=0)
    ax = np.linalg.svd(c[:: max(1, len(c) // 64)], full_matrices=False)[2][0]
    u = np.interp(np.linspace(0, len(c) - 1, 120), np.arange(len(c)), c @ ax)
    h = 0.15 * float(np.ptp(u))
    n, hi, lo, direction = 0, u[0], u[0], 0
    for x in u[1:]:
        hi, lo = max(hi, x), min(lo, x)
        if direction >= 0 and x < hi - h:  # turned down
            n += direction > 0
            direction, lo = -1, x
        elif direction <= 0 and x > lo + h:  # turned up
            n += direction < 0
            direction, hi = 1, x
    return n


_NOT_DOWNWARD = (None, "besides the outline there is a stroke that does not go down: one block per Generate",
                 "a downward stroke does not start at the outline")


def _not_downward(st) -> str | None:
    """Why the strokes besides a mass's outline (features.outline_index) are not its downward
    strokes, or None if they are: each must run mostly down (the stroke language: vertical or
    tilted up to ~15 degrees) and start near the outline. (One compiled pass over the strokes
    concatenated: the numpy version was ~30 small calls.)"""
    st = [s for s in st if len(s) >= 2]
    if len(st) < 2:
        return None
    sizes = np.array([len(s) for s in st], dtype=np.int64)
    return _NOT_DOWNWARD[_not_downward_kernel(np.ascontiguousarray(np.concatenate(st), dtype=np.float64), sizes)]


@njit(cache=True, nogil=True)
def _not_downward_kernel(P, sizes):
    """_not_downward on the points P (N, 3) of strokes of `sizes` (>= 2) points: 0 (they are
    downward strokes), 1 (one does not go down) or 2 (one starts away from the outline)."""
    n = len(sizes)
    starts = np.zeros(n, np.int64)
    for s in range(1, n):
        starts[s] = starts[s - 1] + sizes[s - 1]
    ext = np.empty((n, 3))
    mh = np.empty(n)
    for s in range(n):
        a, b = starts[s], starts[s] + sizes[s]
        for k in range(3):
            ext[s, k] = P[a:b, k].max() - P[a:b, k].min()
        mh[s] = F._sum(np.ascontiguousarray(P[a:b, 1])) / sizes[s]  # np.mean
    w = np.maximum(ext[:, 0], ext[:, 2])
    k = F._outline_k(mh, w, np.ascontiguousarray(ext[:, 1]))
    size = w[k]
    step = max(1, sizes[k] // 64)
    for i in range(n):
        if i == k:
            continue
        if ext[i, 1] < 0.8 * np.hypot(ext[i, 0], ext[i, 2]):
            return 1
        a = starts[i]
        hi = a + np.argmax(P[a:a + sizes[i], 1])
        best = np.inf
        for j in range(starts[k], starts[k] + sizes[k], step):
            dx, dy, dz = P[j, 0] - P[hi, 0], P[j, 1] - P[hi, 1], P[j, 2] - P[hi, 2]
            best = min(best, np.sqrt(dx * dx + dy * dy + dz * dz))
        if best > 0.25 * size + 0.01:
            return 2
    return 0


def _reason(label, scores: dict, p_none: float, st, geo, threshold: float, extra: str | None = None) -> str:
    """One line for the user: for a label, the runner-up; for a rejection, the two closest
    types and what was missing (from the outline fits where there is an outline)."""
    ranked = sorted(scores.items(), key=lambda kv: -kv[1])
    if not ranked:
        return ""
    (a, pa), (b, pb) = ranked[0], (ranked[1] if len(ranked) > 1 else ("-", 0.0))
    if label is not None:
        return f"{label} {pa:.2f} (next: {b} {pb:.2f})"
    closest = f"closest {a} {pa:.2f}, {b} {pb:.2f}"
    st = [s for s in (st or []) if len(s) >= 2]
    masses = [n for n in (a, b) if n in MASS_TYPES]
    hint = extra
    if hint is not None:
        pass
    elif geo is not None and geo[2] > 0.2 and (masses or geo[1] > 0.85):
        # (a flat curve lying horizontally can only be meant as a mass's outline)
        hint = (f"looks like an open curve (the ends are {100 * geo[2]:.0f}% of its length apart): "
                "close the loop for a mass")
    elif geo is not None and masses and geo[1] < 0.8:
        hint = "the outline is not horizontal: draw a mass's top outline flat, then the downward strokes"
    elif st and max(_reversals(s) for s in st) >= 4:
        hint = "looks like a scribble (a scribble deletes what it covers)"
    elif len(st) >= 2:
        boxes = [(s.min(axis=0), s.max(axis=0)) for s in st]
        lo, hi = boxes[0]
        apart = any(np.any(b0 > hi + 0.02) or np.any(b1 < lo - 0.02) for b0, b1 in boxes[1:])
        if apart:
            hint = "the strokes are apart: is it two blocks? press Generate after each block"
    if hint is None:
        if p_none > max(pa, 0.5):
            hint = "it looks like none of the block types"
        else:
            hint = f"not sure between {a} and {b}: draw it larger and with clearer corners / curves"
    return f"unrecognized ({closest}): {hint}"


# called (no arguments) when a Recognizer is about to compile the kernels, i.e. on the first
# run on a machine; the command line sets it to say so (a library stays silent)
before_compile = None


def kernels_cached() -> bool | None:
    """Whether numba's on-disk cache already holds the recognizer's compiled kernels (the first
    Recognizer on a machine compiles them: about half a minute); None when it cannot tell."""
    try:
        import os

        from buildingsketch.engine.recognition.features import _cls_points
        from buildingsketch.engine.recognition.geometry import _outline_kernel

        return all(os.path.exists(k._cache._cache_file._index_path) for k in (_cls_points, _outline_kernel))
    except Exception:  # numba's cache layout is not a public API
        return None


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
