"""Training for the recognizer and the segmenter (`buildingsketch train`; needs torch).

    buildingsketch train [--out DIR] [--seed 0] [--quick] [--minutes 10] [--human 0.5]
                         [--part all|classifier|segmenter|outline|arbiter|eval] [--member K]

1. Data, all from the registry: every registered type's template, augmented (augment.py, train
   level), and for the built-ins a share (`--human`) drawn by the human drawing model instead
   (human.py, train level); `__none__` negatives (augment.negative: two blocks at once, truncated outlines,
   scribbles, line bundles); and `--aux` (96) auxiliary shape families (random polylines and
   curves, half of them flattened into a horizontal, vertical or random plane; each family a
   fixed random shape plus per-sample variation). The auxiliary families
   are never predicted: they teach the embedding to separate shapes in general, so that a
   third-party type's prototype lands in its own place (see docs/recognition.md).
2. The classifier: LSTM(11 -> 48) over the resampled sequence, [last output, mean output] ->
   FC 64 -> leaky ReLU -> FC 32 -> L2 normalisation = the embedding; a cosine head (CosFace,
   scale 16, margin 0.15), cross entropy, Adam (BuildingSketch §4.1, 5.1).
3. The segmenter: PointNet (per-point input layer 26-48, three dilated 1-D convolutions along
   the drawing order, global max feature 96, per-point head 144-48-3) on labelled top outlines
   (freeform 70%, cuboid and cylinder 15% each), zero-padded to 500 points with a mask
   (BuildingSketch §4.2).
4. The outline model (outline_model.py): a cyclic 1-D CNN on the mass outlines' rings (turning
   at 4 scales, radius, bridge flag), 8,000 human-model outlines per mass + 2,000 templates.
5. The mass arbiter (geometry.py): a small MLP on outline fits + the LSTM's mass log-ratios +
   the outline model's log-probabilities, fitted (scipy L-BFGS) on fresh samples against the
   exported networks.
   `--member K` (K >= 1) trains another member of the classifier ensemble (its own seed:
   `--seed`), written as recognizer_K.onnx with its head in recognizer.json's "members"; the
   run-time probabilities are the mean over all members (runtime.Recognizer.scores). With
   `--part segmenter` it writes segmenter_K.onnx, averaged alike.
6. Export the networks to ONNX (single file, dynamic length, checked against torch), calibrate the
   confidence threshold on held-out samples plus negatives, evaluate on a separate held-out test
   set (its own seeds, harder noise) and write metrics.json, confusion.png and SHA256SUMS.
Deterministic for a seed (single thread).
"""
from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

import numpy as np

from buildingsketch.engine.recognition import augment as aug
from buildingsketch.engine.recognition import features as F
from buildingsketch.engine.recognition import human
from buildingsketch.engine.recognition.outline_model import OUTLINE_FILE, OutlineModel, ring_channels
from buildingsketch.engine.recognition.runtime import NONE_CLASS, model_dir

DIM = 32
HIDDEN = 48
SEQ = (52, 10, 102)  # classifier sequence layout, stored in recognizer.json
SCALE = 16.0
MARGIN = 0.15
SEG_C = 48
OUTLINE_C = 32


# ----------------------------------------------------------------------------- data
def aux_family(seed: int):
    """A random shape family: fixed control shape, per-sample variation. -> f(rng) strokes."""
    from buildingsketch.engine.geometry.templates import densify, sample

    r = np.random.default_rng(seed)
    n_strokes = int(r.choice([1, 2, 3], p=[0.6, 0.3, 0.1]))
    shapes = []
    for _ in range(n_strokes):
        k = int(r.integers(3, 8))
        ctrl = r.uniform(-0.5, 0.5, (k, 3))
        u = r.random()
        if u < 0.5:  # flatten: most drawings are planar, horizontal (like outlines) or vertical
            if u < 0.25:
                nrm = np.array([0.0, 1.0, 0.0])
            elif u < 0.4:
                a = r.uniform(0, np.pi)
                nrm = np.array([np.cos(a), 0.0, np.sin(a)])
            else:
                nrm = r.normal(size=3)
            nrm /= np.linalg.norm(nrm)
            ctrl -= np.outer(ctrl @ nrm, nrm)
        closed = r.random() < 0.2
        if closed:
            ctrl = np.vstack([ctrl, ctrl[:1]])
        shapes.append((ctrl, r.random() < 0.5))

    def f(rng: np.random.Generator):
        size = rng.uniform(0.05, 0.6)
        yaw = rng.uniform(0, 2 * np.pi)
        c, s = np.cos(yaw), np.sin(yaw)
        R = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
        origin = np.array([rng.uniform(-0.3, 0.3), rng.uniform(0.05, 0.6), rng.uniform(-0.3, 0.3)])
        out = []
        for ctrl, smooth in shapes:
            p = ctrl + rng.normal(scale=0.04, size=ctrl.shape)
            if smooth:
                t = np.linspace(0, 1, len(p))
                tt = np.linspace(0, 1, 200)
                p = np.stack([np.interp(tt, t, p[:, j]) for j in range(3)], 1)
                for _ in range(6):  # Chaikin-like smoothing
                    p[1:-1] = 0.25 * p[:-2] + 0.5 * p[1:-1] + 0.25 * p[2:]
                corners = []
            else:
                corners = None
            dense, vidx = densify(p * size)
            corners = list(vidx[1:-1]) if corners is None else []
            out.append(sample(dense @ R.T + origin, corners, rng, size=size))
        return out

    return f


def _progress(it, total, desc, enabled=True):
    if not enabled:
        return it
    try:
        from tqdm import tqdm

        return tqdm(it, total=total, desc=desc, leave=False, file=sys.stderr, mininterval=1.0)
    except ImportError:
        return it


def make_classifier_data(reg, seed: int, per_class: int, n_aux: int, per_aux: int, n_neg: int,
                         level: str, progress=True, human_share: float = 0.0, mass_boost: float = 1.0):
    """Lists of (features (T, 9), class index). Classes: registry names, __none__, aux_*."""
    types = list(reg)
    names = [t.name for t in types] + [NONE_CLASS]
    # the masses (closed loops told apart by corners and curvature) are the hardest types
    jobs = [(i, int(per_class * (mass_boost if t.name in human.MASSES else 1.0))) for i, t in enumerate(types)]
    jobs += [(len(types), n_neg)]
    fams = [aux_family(seed * 7919 + 100 + a) for a in range(n_aux)]
    names += [f"aux_{a}" for a in range(n_aux)]
    jobs += [(len(types) + 1 + a, per_aux) for a in range(n_aux)]

    def sample_fn(i, rng):
        # negatives are built from template and from human-drawn samples alike
        if human_share > 0 and types[i].name in human.TYPES and rng.random() < human_share:
            return human.draw(types[i].name, rng, "train")[0], types[i].category
        return types[i].template(rng), types[i].category

    X, Y = [], []
    total = sum(n for _, n in jobs)
    bar = _progress(range(total), total, f"data[{level}]", progress)
    it = iter(bar)
    for c, n in jobs:
        rng = np.random.default_rng([seed, 17, c])
        for _ in range(n):
            next(it, None)
            if c < len(types) and human_share > 0 and types[c].name in human.TYPES and rng.random() < human_share:
                s = human.draw(types[c].name, rng, "train")[0]  # the human drawing model (human.py)
            elif c < len(types):
                s = aug.augment(types[c].template(rng), rng, types[c].category, level)
            elif c == len(types):
                s = aug.augment(aug.negative(rng, sample_fn, len(types)), rng, "other", level)
            else:
                s = aug.augment(fams[c - len(types) - 1](rng), rng, "other", level)
            f = F.classifier_features(F.as_strokes(s), SEQ)
            if f is not None:
                X.append(f)
                Y.append(c)
    return X, np.asarray(Y), names


def make_segmentation_data(seed: int, n: int, level: str, progress=True):
    from buildingsketch.engine.recognition.data import segmentation_sample

    rng = np.random.default_rng([seed, 29])
    X, Y, P = [], [], []
    for _ in _progress(range(n), n, f"seg[{level}]", progress):
        p, lab = segmentation_sample(rng, level)
        idx = F.seg_subsample(len(p))
        X.append(F.segment_features(p[idx]))
        Y.append(lab[idx])
        P.append((p, lab))
    return X, Y, P


# ----------------------------------------------------------------------------- models
def _torch_models():
    import torch
    from torch import nn

    class Embedder(nn.Module):
        def __init__(self):
            super().__init__()
            self.lstm = nn.LSTM(F.CLS_FEATURES, HIDDEN, batch_first=True)
            self.fc1 = nn.Linear(2 * HIDDEN, 64)
            self.fc2 = nn.Linear(64, DIM)
            self.act = nn.LeakyReLU(0.1)

        def forward(self, x):
            o, _ = self.lstm(x)
            h = torch.cat([o[:, -1], o.mean(dim=1)], dim=1)
            e = self.fc2(self.act(self.fc1(h)))
            return e / torch.sqrt((e * e).sum(dim=1, keepdim=True) + 1e-12)

    class PointNetSeg(nn.Module):
        """PointNet (per-point MLP, global max feature, per-point head) with a sequence-
        neighbourhood stage: three dilated 1-D convolutions along the drawing order (receptive
        field 25 points), the stroke analogue of PointNet++'s local grouping."""

        def __init__(self):
            super().__init__()
            self.a = nn.LeakyReLU(0.1)
            self.inp = nn.Linear(F.SEG_FEATURES, SEG_C)
            self.convs = nn.ModuleList([nn.Conv1d(SEG_C, SEG_C, 5, padding=2 * d, dilation=d) for d in (1, 2, 3)])
            self.glob = nn.Linear(SEG_C, 96)
            self.head1 = nn.Linear(SEG_C + 96, 48)
            self.head2 = nn.Linear(48, 3)

        def forward(self, x, mask):
            m = mask.unsqueeze(-1)
            h = self.a(self.inp(x)) * m  # (B, N, C); padded points stay exactly zero
            h = h.transpose(1, 2)
            mt = mask.unsqueeze(1)
            for conv in self.convs:
                h = (h + self.a(conv(h))) * mt
            loc = h.transpose(1, 2)
            g = self.a(self.glob(loc)) - (1.0 - m) * 1e4
            g = g.max(dim=1, keepdim=True).values
            g = g * torch.ones_like(loc[..., :1])
            return self.head2(self.a(self.head1(torch.cat([loc, g], dim=-1))))

    return Embedder, PointNetSeg


def _outline_net(width: int = None, stride: int = 1):
    """The outline model (outline_model.py): four circular 1-D convolutions (kernel 5, dilation
    1, 2, 4, 8: receptive field 61 of the ring's 128 points) with residuals, mean and max pooled
    around the loop, a linear layer to the three mass types. Circular padding is written out
    (slices and a concat) so that the ONNX graph is plain. `stride` 2: the input layer takes
    the ring's points in pairs (kernel 2, stride 2), so the convolutions run on 64 positions
    (half the cost; receptive field 61 of 64)."""
    import torch
    from torch import nn

    from buildingsketch.engine.recognition.outline_model import OUTLINE_CHANNELS

    C = int(width or OUTLINE_C)

    class OutlineNet(nn.Module):
        def __init__(self):
            super().__init__()
            self.a = nn.LeakyReLU(0.1)
            self.inp = nn.Conv1d(OUTLINE_CHANNELS, C, stride, stride=stride)
            self.dil = (1, 2, 4, 8)
            self.convs = nn.ModuleList([nn.Conv1d(C, C, 5, dilation=d) for d in self.dil])
            self.head = nn.Linear(2 * C, 3)

        def forward(self, x):
            h = self.a(self.inp(x))
            for d, conv in zip(self.dil, self.convs):
                p = 2 * d
                h = h + self.a(conv(torch.cat([h[..., -p:], h, h[..., :p]], dim=-1)))
            return self.head(torch.cat([h.mean(dim=-1), h.amax(dim=-1)], dim=1))

    return OutlineNet


def make_outline_data(reg, seed: int, n_human: int, n_template: int, progress=True):
    """(X (N, OUTLINE_CHANNELS, RING) float32, y) for the outline model: the top outlines of
    mass drawings by the human model (train level) and augmented templates, read exactly as at
    run time (the decluttered top stroke, geometry's ring). Seeds of their own."""
    from buildingsketch.engine.recognition import geometry as G
    from buildingsketch.engine.recognition.outline_model import ring_channels
    from buildingsketch.engine.recognition.runtime import MASS_TYPES

    types = {t.name: t for t in reg}
    X, y = [], []
    total = len(MASS_TYPES) * (n_human + n_template)
    jobs = [(ci, k) for ci in range(len(MASS_TYPES)) for k in range(n_human + n_template)]
    rngs = {ci: np.random.default_rng([seed, 79, ci]) for ci in range(len(MASS_TYPES))}
    ring = np.empty((3, G.RING))
    for ci, k in _progress(jobs, total, "outline data", progress):
        name, rng = MASS_TYPES[ci], rngs[ci]
        if k < n_human:
            s = human.draw(name, rng, "train")[0]
        else:
            t = types[name]
            s = aug.augment(t.template(rng), rng, t.category, "train")
        st = F.as_strokes(s)
        keep: dict = {}
        if F.classifier_features(st, SEQ, keep) is None or G.outline_features(st, keep.get("top"), ring) is None:
            continue
        X.append(ring_channels(ring))
        y.append(ci)
    return np.stack(X), np.asarray(y)


def train_outline(X, Y, seed, epochs, deadline, progress=True, log=print, width: int = None, stride: int = 1):
    import torch

    torch.manual_seed(seed + 2)
    model = _outline_net(width, stride)()
    opt = torch.optim.Adam(model.parameters(), lr=2e-3, weight_decay=1e-5)
    rng = np.random.default_rng([seed, 73])
    batch = 128
    steps = epochs * ((len(X) + batch - 1) // batch)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=4e-3, total_steps=steps, pct_start=0.1)
    Xt, Yt = torch.from_numpy(X), torch.as_tensor(Y)
    history, step = [], 0
    for ep in range(epochs):
        model.train()
        order = rng.permutation(len(X))
        tot, correct = 0.0, 0
        for k in _progress(range(0, len(X), batch), (len(X) + batch - 1) // batch, f"outline {ep + 1}/{epochs}", progress):
            b = order[k:k + batch]
            x = Xt[b]
            # the same loop read the other way round (the channels are mirror-free: only the order flips)
            flip = torch.from_numpy(rng.random(len(b)) < 0.5)
            x = torch.where(flip[:, None, None], torch.flip(x, dims=[-1]), x)
            z = model(x)
            loss = torch.nn.functional.cross_entropy(z, Yt[b])
            opt.zero_grad()
            loss.backward()
            opt.step()
            if step < steps - 1:
                sched.step()
            step += 1
            tot += float(loss.detach()) * len(b)
            correct += int((z.argmax(1) == Yt[b]).sum())
        history.append({"epoch": ep + 1, "loss": tot / len(X), "train_acc": correct / len(X)})
        log(f"outline epoch {ep + 1}: loss {tot / len(X):.4f} acc {correct / len(X):.4f}")
        if time.time() > deadline:
            log("outline: time budget reached")
            break
    model.eval()
    return model, history


def export_outline(model, out: Path, log=print) -> float:
    import onnxruntime as ort
    import torch

    from buildingsketch.engine.recognition.outline_model import OUTLINE_CHANNELS, OUTLINE_FILE

    from buildingsketch.engine.recognition import geometry as G

    _export(model, (torch.zeros(1, OUTLINE_CHANNELS, G.RING),), out / OUTLINE_FILE, ["x"],
            {"x": {0: "batch"}, "logits": {0: "batch"}}, ["logits"])
    sess = ort.InferenceSession(str(out / OUTLINE_FILE), providers=["CPUExecutionProvider"])
    x = np.random.default_rng(0).normal(size=(4, OUTLINE_CHANNELS, G.RING)).astype(np.float32)
    with torch.no_grad():
        d = float(np.abs(sess.run(None, {"x": x})[0] - model(torch.from_numpy(x)).numpy()).max())
    log(f"outline onnx vs torch max abs diff: {d}")
    if d > 1e-4:
        raise RuntimeError(f"ONNX export of the outline model differs from torch: {d}")
    return d


def _batches_by_length(X, Y, batch, rng):
    by = {}
    for i, x in enumerate(X):
        by.setdefault(len(x), []).append(i)
    out = []
    for T, idx in by.items():
        idx = np.asarray(idx)
        rng.shuffle(idx)
        for k in range(0, len(idx), batch):
            out.append(idx[k:k + batch])
    order = rng.permutation(len(out))
    return [out[i] for i in order]


def train_classifier(X, Y, n_classes, seed, epochs, deadline, progress=True, log=print):
    import torch

    Embedder, _ = _torch_models()
    torch.manual_seed(seed)
    model = Embedder()
    W = torch.nn.Parameter(torch.randn(n_classes, DIM) * 0.1)
    opt = torch.optim.Adam(list(model.parameters()) + [W], lr=2e-3)
    rng = np.random.default_rng([seed, 3])
    steps_per_epoch = len(_batches_by_length(X, Y, 64, np.random.default_rng(0)))
    total = epochs * steps_per_epoch
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=3e-3, total_steps=total, pct_start=0.1)
    Yt = torch.as_tensor(Y)
    history = []
    step = 0
    for ep in range(epochs):
        model.train()
        batches = _batches_by_length(X, Y, 64, rng)
        tot, correct, n = 0.0, 0, 0
        for b in _progress(batches, len(batches), f"classifier {ep + 1}/{epochs}", progress):
            x = torch.from_numpy(np.stack([X[i] for i in b]))
            y = Yt[b]
            e = model(x)
            cos = e @ torch.nn.functional.normalize(W, dim=1).T
            logits = SCALE * (cos - MARGIN * torch.nn.functional.one_hot(y, n_classes))
            loss = torch.nn.functional.cross_entropy(logits, y)
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(list(model.parameters()) + [W], 5.0)
            opt.step()
            if step < total - 1:
                sched.step()
            step += 1
            tot += float(loss.detach()) * len(b)
            correct += int((cos.argmax(1) == y).sum())
            n += len(b)
        history.append({"epoch": ep + 1, "loss": tot / n, "train_acc": correct / n})
        log(f"classifier epoch {ep + 1}: loss {tot / n:.4f} acc {correct / n:.4f}")
        if time.time() > deadline:
            log("classifier: time budget reached")
            break
    model.eval()
    return model, torch.nn.functional.normalize(W.detach(), dim=1).numpy(), history


def _pad(Xs, Ys, idx):
    n = max(len(Xs[i]) for i in idx)
    x = np.zeros((len(idx), n, F.SEG_FEATURES), np.float32)
    m = np.zeros((len(idx), n), np.float32)
    y = np.zeros((len(idx), n), np.int64)
    for k, i in enumerate(idx):
        L = len(Xs[i])
        x[k, :L] = Xs[i]
        m[k, :L] = 1
        y[k, :L] = Ys[i]
    return x, m, y


def train_segmenter(X, Y, seed, epochs, deadline, progress=True, log=print):
    import torch

    _, PointNetSeg = _torch_models()
    torch.manual_seed(seed + 1)
    model = PointNetSeg()
    opt = torch.optim.Adam(model.parameters(), lr=2e-3)
    rng = np.random.default_rng([seed, 5])
    bs = 32
    nb = (len(X) + bs - 1) // bs
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=3e-3, total_steps=epochs * nb, pct_start=0.1)
    lengths = np.array([len(x) for x in X])
    history = []
    step = 0
    for ep in range(epochs):
        model.train()
        # batches of similar length (less padding), in random order
        order = np.argsort(lengths + rng.uniform(0, 60, len(X)))
        batches = [order[k:k + bs] for k in range(0, len(order), bs)]
        rng.shuffle(batches)
        tot, corr, cnt = 0.0, 0, 0
        for b in _progress(batches, len(batches), f"segmenter {ep + 1}/{epochs}", progress):
            x, m, y = _pad(X, Y, b)
            x, m, y = torch.from_numpy(x), torch.from_numpy(m), torch.from_numpy(y)
            logits = model(x, m)
            l = torch.nn.functional.cross_entropy(logits.reshape(-1, 3), y.reshape(-1), reduction="none")
            mm = m.reshape(-1)
            loss = (l * mm).sum() / mm.sum()
            opt.zero_grad()
            loss.backward()
            opt.step()
            if step < epochs * nb - 1:
                sched.step()
            step += 1
            tot += float(loss.detach()) * float(mm.sum())
            corr += int(((logits.argmax(-1) == y).float() * m).sum())
            cnt += int(mm.sum())
        history.append({"epoch": ep + 1, "loss": tot / cnt, "train_point_acc": corr / cnt})
        log(f"segmenter epoch {ep + 1}: loss {tot / cnt:.4f} point acc {corr / cnt:.4f}")
        if time.time() > deadline:
            log("segmenter: time budget reached")
            break
    model.eval()
    return model, history


# ----------------------------------------------------------------------------- export
def _export(model, args, path: Path, input_names, dynamic_axes, output_names):
    import onnx
    import torch

    tmp = path.with_suffix(".tmp.onnx")
    with torch.no_grad():
        torch.onnx.export(model, args, str(tmp), input_names=input_names, output_names=output_names,
                          dynamic_axes=dynamic_axes, opset_version=17, dynamo=False,
                          do_constant_folding=True)
    m = onnx.load(str(tmp))
    onnx.checker.check_model(m)
    for inp in m.graph.input:
        dims = inp.type.tensor_type.shape.dim
        for ax in dynamic_axes.get(inp.name, {}):
            if not dims[ax].dim_param:
                raise RuntimeError(f"{path.name}: input {inp.name} axis {ax} is static after export")
    m.producer_name = "buildingsketch-train"
    onnx.save_model(m, str(path), save_as_external_data=False)
    tmp.unlink()
    data = path.with_suffix(".onnx.data")
    if data.exists():
        raise RuntimeError(f"{path.name}: exporter wrote external data")


def member_file(member: int, kind: str = "recognizer") -> str:
    """The ONNX file of ensemble member `member` of the classifier ("recognizer") or the
    segmenter (0: the first, recognizer.onnx / segmenter.onnx)."""
    return f"{kind}.onnx" if member == 0 else f"{kind}_{member}.onnx"


def export_models(emb, seg, out: Path, log=print, member: int = 0):
    import onnxruntime as ort
    import torch

    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    worst = {}
    with torch.no_grad():
        if emb is not None:
            _export(emb, (torch.zeros(1, 64, F.CLS_FEATURES),), out / member_file(member), ["x"],
                    {"x": {0: "batch", 1: "seq"}, "embedding": {0: "batch"}}, ["embedding"])
            # check onnxruntime against torch at several lengths
            s1 = ort.InferenceSession(str(out / member_file(member)), providers=["CPUExecutionProvider"])
            worst["recognizer"] = 0.0
            for T in (1, 8, 64, 96, 300):
                x = rng.normal(size=(2, T, F.CLS_FEATURES)).astype(np.float32)
                d = np.abs(s1.run(None, {"x": x})[0] - emb(torch.from_numpy(x)).numpy()).max()
                worst["recognizer"] = max(worst["recognizer"], float(d))
        if seg is not None:
            _export(seg, (torch.zeros(1, 100, F.SEG_FEATURES), torch.ones(1, 100)), out / member_file(member, "segmenter"),
                    ["x", "mask"], {"x": {0: "batch", 1: "points"}, "mask": {0: "batch", 1: "points"},
                                    "logits": {0: "batch", 1: "points"}}, ["logits"])
            s2 = ort.InferenceSession(str(out / member_file(member, "segmenter")), providers=["CPUExecutionProvider"])
            worst["segmenter"] = 0.0
            for N in (1, 3, 100, 500):
                x = rng.normal(size=(1, N, F.SEG_FEATURES)).astype(np.float32)
                m = np.ones((1, N), np.float32)
                a = s2.run(None, {"x": x, "mask": m})[0]
                b = seg(torch.from_numpy(x), torch.from_numpy(m)).numpy()
                # relative to the logits' magnitude (float32 sums of ~10^2 terms)
                d = np.abs(a - b).max() / max(1.0, np.abs(b).max())
                worst["segmenter"] = max(worst["segmenter"], float(d))
    log(f"onnx vs torch max abs diff: {worst}")
    if max(worst.values()) > 1e-4:
        raise RuntimeError(f"ONNX export differs from torch: {worst}")
    return worst


# ----------------------------------------------------------------------------- second opinion
def arbiter_data(rec, reg, seed: int, n_human: int, n_template: int):
    """(X, y) for the mass arbiter: geometric outline features plus the LSTM's mass log-ratios,
    on fresh samples (not the LSTM's training seeds, so its probabilities are honest): human
    drawing model at the train level and augmented templates."""
    from buildingsketch.engine.recognition import geometry as G
    from buildingsketch.engine.recognition.runtime import MASS_TYPES

    types = {t.name: t for t in reg}
    idx = np.array([rec.names.index(n) for n in MASS_TYPES])
    S, y = [], []
    for ci, name in enumerate(MASS_TYPES):
        rng = np.random.default_rng([seed, 61, ci])
        for k in range(n_human + n_template):
            if k < n_human:
                S.append(human.draw(name, rng, "train")[0])
            else:
                t = types[name]
                S.append(aug.augment(t.template(rng), rng, t.category, "train"))
            y.append(ci)
    feats, tops = [], []
    for s in S:  # exactly the run-time path (runtime.Recognizer.predict)
        keep: dict = {}
        feats.append(F.classifier_features(F.as_strokes(s), rec.seq, keep))
        tops.append(keep.get("top"))
    P = rec.scores(feats)
    X = []
    for s, t, p in zip(S, tops, P):
        ring = np.empty((3, G.RING))
        geo = G.outline_features(F.as_strokes(s), t, ring)
        lo = rec.outline.log_probs(ring_channels(ring)) if rec.outline is not None else None
        X.append(G.MassArbiter.inputs(geo, p[idx], lo))
    return np.stack(X), np.asarray(y)


# "When in doubt, the simpler type" (stroke-language.md): a lumpy small circle that the fits
# find as close to a rounded 5-7-gon as to an oval is a cylinder. Log-odds added to the fitted
# arbiter's outputs; chosen on the tuning seeds 424242 / 515151 of the shifted generator (not the
# benchmark's): cylinder 97.3 / 96.3% -> 97.7 / 98.0%, freeform 96.0 / 99.7% -> 96.0 / 99.3%.
ARBITER_PRIOR = {"cuboid": 0.0, "cylinder": 1.0, "freeform": 0.0}


def fit_arbiter(X, y, n_classes: int = 3, hidden: int = 24, l2: float = 1e-3, seed: int = 0,
                outline: bool = False) -> dict:
    """A one-hidden-layer MLP (tanh) with a softmax, fitted by L-BFGS (scipy) on standardised
    inputs with L2 weight decay; deterministic for a seed (fixed initialisation)."""
    from scipy.optimize import minimize

    from buildingsketch.engine.recognition import geometry as G
    from buildingsketch.engine.recognition.runtime import MASS_TYPES

    mean = X.mean(axis=0)
    std = X.std(axis=0) + 1e-6
    Z = (X - mean) / std
    n, d = Z.shape
    Y = np.eye(n_classes)[y]
    shapes = [(d, hidden), (hidden,), (hidden, n_classes), (n_classes,)]
    sizes = [int(np.prod(s)) for s in shapes]

    def unpack(w):
        out, k = [], 0
        for s, m in zip(shapes, sizes):
            out.append(w[k:k + m].reshape(s))
            k += m
        return out

    def loss(w):
        W1, b1, W2, b2 = unpack(w)
        H = np.tanh(Z @ W1 + b1)
        z = H @ W2 + b2
        z -= z.max(axis=1, keepdims=True)
        lp = z - np.log(np.exp(z).sum(axis=1, keepdims=True))
        P = np.exp(lp)
        L = -(Y * lp).sum() / n + l2 * ((W1 * W1).sum() + (W2 * W2).sum())
        G2 = (P - Y) / n
        gW2 = H.T @ G2 + 2 * l2 * W2
        gb2 = G2.sum(axis=0)
        GH = (G2 @ W2.T) * (1 - H * H)
        gW1 = Z.T @ GH + 2 * l2 * W1
        gb1 = GH.sum(axis=0)
        return L, np.concatenate([gW1.ravel(), gb1, gW2.ravel(), gb2])

    rng = np.random.default_rng([seed, 67])
    w0 = np.concatenate([rng.normal(scale=1 / np.sqrt(d), size=sizes[0]), np.zeros(sizes[1]),
                         rng.normal(scale=1 / np.sqrt(hidden), size=sizes[2]), np.zeros(sizes[3])])
    r = minimize(loss, w0, jac=True, method="L-BFGS-B", options={"maxiter": 3000})
    W1, b1, W2, b2 = unpack(r.x)
    acc = float((np.argmax(np.tanh(Z @ W1 + b1) @ W2 + b2, axis=1) == y).mean())
    rnd = lambda a: np.round(a, 6).tolist()  # noqa: E731
    return {"classes": list(MASS_TYPES), "features": G.GEO_FEATURES,
            "inputs": list(G.GEO_NAMES) + [f"lstm_log_{c}" for c in MASS_TYPES]
            + ([f"outline_log_{c}" for c in MASS_TYPES] if outline else []),
            "mean": rnd(mean), "std": rnd(std), "W1": rnd(W1), "b1": rnd(b1), "W2": rnd(W2), "b2": rnd(b2),
            "log_prior": [ARBITER_PRIOR[c] for c in MASS_TYPES],
            "train_accuracy": acc, "samples": int(n)}


def train_arbiter(out: Path, reg, seed: int, n_human: int, n_template: int, log=print) -> dict:
    """Fit the mass arbiter against the LSTM in `out` and store it in recognizer.json."""
    from buildingsketch.engine.recognition import runtime

    meta_path = out / "recognizer.json"
    meta = json.loads(meta_path.read_text())
    meta.pop("arbiter", None)
    meta_path.write_text(json.dumps(meta))
    runtime._PROTO_CACHE.clear()
    rec = runtime.Recognizer(reg, threads=1, models=out)
    if (out / OUTLINE_FILE).exists():  # the outline model's opinion becomes three more inputs
        rec.outline = OutlineModel(runtime._session(out / OUTLINE_FILE, 1))
    X, y = arbiter_data(rec, reg, seed + 300, n_human, n_template)
    arb = fit_arbiter(X, y, outline=rec.outline is not None)
    meta["arbiter"] = arb
    meta_path.write_text(json.dumps(meta))
    log(f"mass arbiter: {arb['samples']} samples, train accuracy {arb['train_accuracy']:.4f}")
    return arb


# ----------------------------------------------------------------------------- evaluation
# Share of the calibration split's correctly classified positives the threshold must accept. It
# was 99.5%; with the outline model the arbiter is sharper, the calibration split's 0.5% quantile
# rose from 0.41 to 0.63, and that threshold rejected 0.2% more of the tuning seeds' (424242 /
# 515151) shifted drawings for no more rejected negatives there: 99.8%, chosen on those seeds.
# With two ensemble members instead of three (issue 9's sixth round) the low tail of correct
# confidences is longer: 99.8% gave 0.200, which rejected only 94.2 / 94.5% of the tuning seeds'
# 600 negatives each; 99.7% gives 0.443 (shifted 99.40 / 99.43%, negatives 96.2 / 96.5% there,
# against 99.50 / 99.43% at 0.200), chosen on those seeds.
ACCEPT_CORRECT = 0.997


def calibrate_threshold(conf_pos, correct, conf_neg, tol: float = 0.003, accept: float = ACCEPT_CORRECT):
    """Threshold maximising (accepted-and-correct positives + rejected negatives) / 2, with at
    least `accept` of the correctly classified positives accepted; among thresholds within `tol`
    of the best score, the lowest."""
    conf_pos = np.asarray(conf_pos)
    correct = np.asarray(correct, bool)
    conf_neg = np.asarray(conf_neg)
    cands = np.unique(np.concatenate([conf_pos, conf_neg, [0.0]]))
    floor = np.quantile(conf_pos[correct], 1.0 - accept) if correct.any() else 0.0
    cands = cands[cands <= floor]
    acc = np.array([(correct & (conf_pos >= t)).mean() for t in cands])
    rej = np.array([(conf_neg < t).mean() if len(conf_neg) else 1.0 for t in cands])
    score = 0.5 * (acc + rej)
    # the lowest threshold within `tol` of the best score: no stricter than the data justify,
    # which leaves room for plug-in types whose prototypes give wider confidence spreads
    ok = np.flatnonzero(score >= score.max() - tol)
    return float(cands[ok[0]])


def _confusion_png(cm, rows, cols, path: Path, title: str):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(1 + 0.6 * len(cols), 1 + 0.5 * len(rows)))
        norm = cm / np.maximum(cm.sum(axis=1, keepdims=True), 1)
        ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
        ax.set_xticks(range(len(cols)), cols, rotation=45, ha="right")
        ax.set_yticks(range(len(rows)), rows)
        for i in range(cm.shape[0]):
            for j in range(cm.shape[1]):
                if cm[i, j]:
                    ax.text(j, i, int(cm[i, j]), ha="center", va="center", fontsize=7,
                            color="white" if norm[i, j] > 0.5 else "black")
        ax.set_xlabel("predicted")
        ax.set_ylabel("true")
        ax.set_title(title, fontsize=9)
        fig.tight_layout()
        fig.savefig(path, dpi=90)
        plt.close(fig)
    except ImportError:
        from PIL import Image

        norm = cm / np.maximum(cm.sum(axis=1, keepdims=True), 1)
        img = (255 * (1 - norm)).astype(np.uint8)
        Image.fromarray(img).resize((40 * cm.shape[1], 40 * cm.shape[0]), Image.NEAREST).save(path)


def evaluate(out: Path, reg, seed: int, n_test: int, n_neg: int, n_seg: int, progress=True, log=print):
    """Calibrate the threshold (its own seeds) and measure everything on the held-out test set
    (other seeds, harder noise) through the exported ONNX models. Updates recognizer.json."""
    from buildingsketch.engine.recognition import runtime, straw
    from buildingsketch.engine.recognition.data import segmentation_sample

    meta_path = out / "recognizer.json"
    meta = json.loads(meta_path.read_text())
    meta["threshold"] = 0.0
    meta_path.write_text(json.dumps(meta))
    runtime._PROTO_CACHE.clear()
    rec = runtime.Recognizer(reg, threads=1, models=out)
    names = rec.names
    types = list(reg)

    def sample_fn(i, rng):
        return types[i].template(rng), types[i].category

    def pos_set(base, n, level, n_human=0):
        S, Y = [], []
        for i, t in enumerate(types):
            rng = np.random.default_rng([base, 41, i])
            for _ in range(n):
                S.append(aug.augment(t.template(rng), rng, t.category, level))
                Y.append(i)
            if t.name in human.TYPES:  # the human drawing model at its (wide) train level
                for _ in range(n_human):
                    S.append(human.draw(t.name, rng, "train")[0])
                    Y.append(i)
        return S, np.asarray(Y)

    def neg_set(base, n, level):
        rng = np.random.default_rng([base, 43])
        return [aug.augment(aug.negative(rng, sample_fn, len(types)), rng, "other", level) for _ in range(n)]

    # calibration split (seed + 500), test split (seed + 1000), both at the harder test level
    cs, cy = pos_set(seed + 500, max(50, n_test // 2), "test", n_human=max(50, n_test // 2))
    cn = neg_set(seed + 500, n_neg, "test")
    cp = rec.predict_many(cs)
    pn = rec.predict_many(cn)
    conf = np.array([max(p.scores.values()) for p in cp])
    best = np.array([max(p.scores, key=p.scores.get) for p in cp])
    correct = best == np.array([names[i] for i in cy])
    nconf = np.array([max(p.scores.values()) if p.scores else 0.0 for p in pn])
    thr = calibrate_threshold(conf, correct, nconf)
    meta["threshold"] = thr
    meta_path.write_text(json.dumps(meta))
    rec.threshold = thr
    log(f"calibrated threshold {thr:.3f}")

    ts, ty = pos_set(seed + 1000, n_test, "test")
    tn = neg_set(seed + 1000, n_neg, "test")
    t0 = time.perf_counter()
    tp = rec.predict_many(ts)
    log(f"held-out prediction: {(time.perf_counter() - t0) / len(ts) * 1000:.3f} ms/sample (batched)")
    tnp = rec.predict_many(tn)
    cols = names + ["(none)"]
    cm = np.zeros((len(names), len(cols)), np.int64)
    argmax_ok = []
    for p, y in zip(tp, ty):
        j = names.index(p.label) if p.label is not None else len(names)
        cm[y, j] += 1
        argmax_ok.append(max(p.scores, key=p.scores.get) == names[y])
    per_class = {n: float(cm[i, i] / max(cm[i].sum(), 1)) for i, n in enumerate(names)}
    acc = float(np.trace(cm[:, :len(names)]) / cm.sum())
    neg_rej = float(np.mean([p.label is None for p in tnp]))
    # training-distribution accuracy (train-level noise, fresh seeds)
    trs, trY = pos_set(seed + 2000, max(30, n_test // 5), "train")
    trp = rec.predict_many(trs)
    train_acc = float(np.mean([p.label == names[y] for p, y in zip(trp, trY)]))

    # segmentation
    rng = np.random.default_rng([seed + 1000, 47])
    segs = [segmentation_sample(rng, "test") for _ in range(n_seg)]
    res = {}
    for meth in ("pointnet", "pointnet_raw", "straw"):
        pt_ok, pt_n, full = 0, 0, 0
        conf3 = np.zeros((3, 3), np.int64)
        for p, lab in segs:
            if meth == "straw":
                pr = straw.segment(p)
            else:
                pr = rec.segment(p, clean=(meth == "pointnet"))
            pt_ok += int((pr == lab).sum())
            pt_n += len(lab)
            full += int((pr == lab).all())
            np.add.at(conf3, (lab, pr), 1)
        res[meth] = {"point_accuracy": pt_ok / pt_n, "stroke_fully_correct": full / len(segs),
                     "confusion": conf3.tolist()}
    # the honest figure: the shifted human drawing model and negatives of unseen kinds too
    from buildingsketch.engine.recognition import evaluation as E

    sh = E.shifted_set(reg, max(20, n_test // 2))
    slab = [p.label for p in rec.predict_many([s for s, _, _ in sh])]
    sneg = rec.predict_many(E.negative_set(reg, n_neg))
    shifted = {"samples": len(sh), "accuracy": float(np.mean([a == t for a, (_, t, _) in zip(slab, sh)])),
               "per_class": E.per_class(sh, slab),
               "phenomena": [{"phenomenon": a, "n": b, "accuracy": c} for a, b, c in E.phenomena(sh, slab)],
               "confusions": E.confusions(sh, slab, 10),
               "negatives": len(sneg), "negatives_rejected": float(np.mean([p.label is None for p in sneg]))}
    log(f"shifted held-out accuracy {shifted['accuracy']:.4f}, negatives rejected {shifted['negatives_rejected']:.3f}")
    log(f"held-out accuracy {acc:.4f} (argmax {np.mean(argmax_ok):.4f}), negatives rejected {neg_rej:.3f}, "
        f"segmentation {res['pointnet']['point_accuracy']:.4f} (straw {res['straw']['point_accuracy']:.4f})")
    _confusion_png(cm, names, cols, out / "confusion.png",
                   f"held-out (test noise), n={int(cm.sum())}, acc={acc:.4f}, threshold={thr:.2f}")
    return {
        "classes": names,
        "heldout_accuracy": acc,
        "heldout_argmax_accuracy": float(np.mean(argmax_ok)),
        "heldout_samples": int(cm.sum()),
        "per_class_accuracy": per_class,
        "confusion_matrix": {"rows": names, "cols": cols, "counts": cm.tolist()},
        "train_level_accuracy": train_acc,
        "threshold": thr,
        "calibration": {"positives": len(cs), "negatives": len(cn),
                        "positives_accepted": float(np.mean(conf >= thr)),
                        "negatives_rejected": float(np.mean(nconf < thr))},
        "heldout_negatives_rejected": neg_rej,
        "shifted_heldout": shifted,
        "heldout_negatives": len(tn),
        "segmentation": {"heldout_strokes": n_seg, "labels": ["corner", "line", "curve"], **res},
    }


# ----------------------------------------------------------------------------- CLI
def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: the package's assets/models)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--quick", action="store_true", help="tiny data and few epochs (smoke test)")
    parser.add_argument("--minutes", type=float, default=10.0, help="wall-clock budget for training")
    parser.add_argument("--per-class", type=int, default=2400)
    parser.add_argument("--aux", type=int, default=96, help="auxiliary shape families")
    parser.add_argument("--epochs", type=int, default=14)
    parser.add_argument("--seg-samples", type=int, default=6000)
    parser.add_argument("--seg-epochs", type=int, default=20)
    parser.add_argument("--part", choices=("all", "classifier", "segmenter", "outline", "arbiter", "eval"), default="all",
                        help="train only one model (the others are kept from --out; the arbiter is refitted after "
                             "the classifier or the outline model), only the mass arbiter, or only re-evaluate")
    parser.add_argument("--outline-samples", type=int, default=8000,
                        help="human-model outlines per mass type for the outline model (plus a quarter as many from templates)")
    parser.add_argument("--outline-epochs", type=int, default=12)
    parser.add_argument("--outline-width", type=int, default=OUTLINE_C,
                        help="channels of the outline model's convolutions (its cost grows with the square)")
    parser.add_argument("--outline-stride", type=int, default=1, choices=(1, 2),
                        help="2: the outline model's input layer takes the ring's points in pairs, so that its "
                             "convolutions run on 64 positions instead of 128 (half the cost)")
    parser.add_argument("--arbiter-samples", type=int, default=1500,
                        help="human-model samples per mass type for the arbiter (plus half as many from templates)")
    parser.add_argument("--human", type=float, default=0.7,
                        help="share of built-in samples drawn by the human drawing model (human.py) instead of templates")
    parser.add_argument("--mass-boost", type=float, default=1.0,
                        help="samples of the built-in mass types, as a multiple of --per-class")
    parser.add_argument("--member", type=int, default=0,
                        help="with --part classifier or segmenter: which member of that ensemble to train "
                             "(0: recognizer.onnx / segmenter.onnx; K >= 1: recognizer_K.onnx / segmenter_K.onnx; "
                             "give it its own --seed)")
    parser.add_argument("--no-progress", action="store_true")


def run(args) -> int:
    part = getattr(args, "part", "all")
    member = int(getattr(args, "member", 0) or 0)
    if member < 0 or (member > 0 and part not in ("classifier", "segmenter")):
        print("buildingsketch train: --member K (K >= 1) goes with --part classifier or segmenter", file=sys.stderr)
        return 2
    import torch

    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    from buildingsketch.engine.recognition.data import builtin_registry

    t_start = time.time()
    out = Path(args.out) if args.out is not None else model_dir()
    out.mkdir(parents=True, exist_ok=True)
    progress = not args.no_progress
    q = args.quick
    per_class = 60 if q else args.per_class
    n_aux = 8 if q else args.aux
    per_aux = 20 if q else max(40, args.per_class // 32)
    n_neg = 100 if q else args.per_class
    epochs = 2 if q else args.epochs
    seg_n = 200 if q else args.seg_samples
    seg_epochs = 2 if q else args.seg_epochs
    out_n = 60 if q else getattr(args, "outline_samples", 8000)
    out_epochs = 2 if q else getattr(args, "outline_epochs", 12)
    budget = args.minutes * 60
    log_lines = []

    def log(msg):
        log_lines.append(msg)
        print(msg, file=sys.stderr, flush=True)

    reg = builtin_registry()
    if len(reg) == 0:
        log("no registered block types")
        return 2
    if member > 0 and part == "classifier" and not (out / "recognizer.json").exists():
        log(f"--member {member}: {out} has no recognizer.json (train member 0 first)")
        return 2
    log(f"training ({part}) on {len(reg)} types: {', '.join(reg.names)}")
    emb = seg = None
    hist_c = hist_s = []
    prev = {}
    if (out / "metrics.json").exists():
        try:
            prev = json.loads((out / "metrics.json").read_text())
        except ValueError:
            prev = {}
    if part in ("all", "classifier"):
        X, Y, cls_names = make_classifier_data(reg, args.seed, per_class, n_aux, per_aux, n_neg, "train", progress,
                                               human_share=args.human, mass_boost=args.mass_boost)
        log(f"classifier data: {len(X)} samples, {len(cls_names)} classes ({time.time() - t_start:.0f} s)")
    if part in ("all", "segmenter"):
        SX, SY, _ = make_segmentation_data(args.seed, seg_n, "train", progress)
        log(f"segmentation data: {len(SX)} strokes ({time.time() - t_start:.0f} s)")
    remaining = budget - (time.time() - t_start)
    if part in ("all", "classifier"):
        share = 0.6 if part == "all" else 1.0
        emb, W, hist_c = train_classifier(X, Y, len(cls_names), args.seed, epochs,
                                          time.time() + share * remaining, progress, log)
    if part in ("all", "segmenter"):
        seg, hist_s = train_segmenter(SX, SY, args.seed, seg_epochs, t_start + budget, progress, log)
    diffs = export_models(emb, seg, out, log, member) if part in ("all", "classifier", "segmenter") else {}
    onet = None
    if part in ("all", "outline"):
        OX, OY = make_outline_data(reg, args.seed, out_n, out_n // 4, progress)
        log(f"outline data: {len(OX)} outlines ({time.time() - t_start:.0f} s)")
        onet, hist_o = train_outline(OX, OY, args.seed, out_epochs, time.time() + max(budget - (time.time() - t_start), 60),
                                     progress, log, getattr(args, "outline_width", OUTLINE_C),
                                     getattr(args, "outline_stride", 1))
        diffs["outline"] = export_outline(onet, out, log)
    if emb is not None:
        head = {"classes": cls_names[:len(reg) + 1], "weights": np.round(W[:len(reg) + 1], 6).tolist(),
                "scale": SCALE, "dim": DIM, "seed": args.seed}
        old = json.loads((out / "recognizer.json").read_text()) if (out / "recognizer.json").exists() else {}
        if member == 0:
            meta = {"format": 1, "features": F.CLS_FEATURES, "seq": list(SEQ), "margin": MARGIN, "hidden": HIDDEN,
                    **head, "threshold": 0.5, "trained_on": reg.versions()}
            if old.get("members") and old.get("features") == F.CLS_FEATURES and old.get("seq") == list(SEQ):
                meta["members"] = old["members"]  # the other members stay valid: each has its own head
        else:
            meta = old
            members = list(meta.get("members", []))
            members += [None] * (member - len(members))
            members[member - 1] = {"onnx": member_file(member), **head}
            meta["members"] = members
        (out / "recognizer.json").write_text(json.dumps(meta))
    if part in ("all", "classifier", "outline", "arbiter"):
        na = 40 if q else args.arbiter_samples
        arb = train_arbiter(out, reg, args.seed, na, na // 2, log)
        prev["arbiter"] = {k: arb[k] for k in ("samples", "train_accuracy")}
    n_test = 40 if q else 300
    metrics = evaluate(out, reg, args.seed, n_test, 60 if q else 600, 60 if q else 400, progress, log)
    metrics.update({"seed": args.seed, "quick": bool(q)})
    # training records: one per network (ensemble members under "<kind>_member_K"); the ones not
    # trained in this run are kept from the previous metrics.json
    for k in prev:
        if k.startswith(("classifier", "segmenter")):
            metrics[k] = prev[k]
    if emb is not None:
        metrics["classifier" if member == 0 else f"classifier_member_{member}"] = {
            "samples": len(X), "classes_trained": len(cls_names), "aux_families": n_aux, "epochs": len(hist_c),
            "history": hist_c, "params": int(sum(p.numel() for p in emb.parameters())),
            "train_seconds": round(time.time() - t_start, 1)}
    if seg is not None:
        metrics["segmenter" if member == 0 else f"segmenter_member_{member}"] = {
            "samples": len(SX), "history": hist_s, "epochs": len(hist_s),
            "params": int(sum(p.numel() for p in seg.parameters())),
            "train_seconds": round(time.time() - t_start, 1)}
    if onet is not None:
        metrics["outline"] = {"samples": len(OX), "history": hist_o, "epochs": len(hist_o),
                              "params": int(sum(p.numel() for p in onet.parameters())),
                              "train_seconds": round(time.time() - t_start, 1)}
    elif "outline" in prev:
        metrics["outline"] = prev["outline"]
    if "arbiter" in prev:
        metrics["arbiter"] = prev["arbiter"]
    metrics["onnx_vs_torch_max_abs_diff"] = {**prev.get("onnx_vs_torch_max_abs_diff", {}), **diffs}
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1))
    sums = []
    for name in ["recognizer.onnx", "recognizer.json", "segmenter.onnx", OUTLINE_FILE] + sorted(
            p.name for p in out.glob("recognizer_*.onnx")) + sorted(p.name for p in out.glob("segmenter_*.onnx")):
        if (out / name).exists():
            sums.append(f"{hashlib.sha256((out / name).read_bytes()).hexdigest()}  {name}")
    (out / "SHA256SUMS").write_text("\n".join(sums) + "\n")
    log(f"wrote {out} in {time.time() - t_start:.0f} s")
    return 0


def train_main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="buildingsketch train", description=__doc__.split("\n")[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(train_main())
