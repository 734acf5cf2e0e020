"""The honest evaluation: a held-out set from the *shifted* human drawing model plus negatives,
per class and per phenomenon, and the $P point-cloud recognizer lifted to 3D as a baseline.

    rows = shifted_set(reg, per_class, seed)          # [(strokes, truth, info)]
    negs = negative_set(reg, n, seed)                  # [strokes] that are no block
    table = phenomena(rows, labels)                    # [(phenomenon, n, accuracy)]
    base = DollarP3D(reg, per_class=16, seed=...)     # templates: train-level data only

The shifted generator (human.MOTOR["shifted"]) uses other ranges and other models of several
effects than training (see human.py); its seeds (SHIFTED_SEED...) are used nowhere else. The
negatives are half the training kinds at the harder test level (two blocks at once, truncated
outlines, smooth scribbles, line bundles) and half kinds training never saw: open human-drawn
curves (35-65% of a loop), hatching scribbles, and two human-drawn blocks side by side.
"""
from __future__ import annotations

import numpy as np

from buildingsketch.engine.recognition import augment as aug
from buildingsketch.engine.recognition import human

SHIFTED_SEED = 20261216  # fresh for the final figures: 424242 was used while the models were chosen
NEG_SEED = 434343
CAL_SEED = 454545

PHENOMENA = [
    ("rounded corners (fillet >= 8% of a side)", lambda t, i: i.get("rounding", 0) >= 0.08),
    ("gap at closure (>= 5% of the perimeter)", lambda t, i: i.get("gap", 0) <= -0.05),
    ("overshoot (>= 5%)", lambda t, i: i.get("gap", 0) >= 0.05 and not i.get("retrace")),
    ("re-traced side", lambda t, i: bool(i.get("retrace"))),
    ("skewed quad (an angle off by >= 15 deg)", lambda t, i: i.get("skew", 0) >= 15),
    ("bowed sides (>= 4% of a side)", lambda t, i: i.get("bow", 0) >= 0.04 and t == "cuboid"),
    ("loop started mid-side (>= 5% of the perimeter from a corner)", lambda t, i: i.get("start_from_corner", 0) >= 0.05),
    ("fast (peak speed >= 1.3 x (size + 5 cm) / s)", lambda t, i: i.get("speed", 0) >= 1.3),
    ("slow (<= 0.6 x (size + 5 cm) / s)", lambda t, i: 0 < i.get("speed", 0) <= 0.6),
    ("corner pauses >= 0.2 s", lambda t, i: i.get("pause_max", 0) >= 0.2),
    ("sampled <= 60 Hz", lambda t, i: 0 < i.get("hz", 0) <= 60 and not i.get("mouse")),
    ("sampled >= 180 Hz", lambda t, i: i.get("hz", 0) >= 180),
    ("mouse (planar, pixel steps)", lambda t, i: bool(i.get("mouse"))),
    ("tracker dropouts", lambda t, i: bool(i.get("dropout"))),
    ("drawing plane tilted >= 10 deg", lambda t, i: i.get("tilt", 0) >= 10),
    ("small (<= 10 cm)", lambda t, i: 0 < i.get("size", 1) <= 0.10),
    ("stairs wave axis 0-30 deg (horizontal)", lambda t, i: t == "stairs" and i["wave_angle"] < 30),
    ("stairs wave axis 30-60 deg (diagonal)", lambda t, i: t == "stairs" and 30 <= i["wave_angle"] < 60),
    ("stairs wave axis 60-90 deg (vertical)", lambda t, i: t == "stairs" and i["wave_angle"] >= 60),
]


def shifted_set(reg, per_class: int, seed: int = SHIFTED_SEED):
    """[(strokes, truth, info)]: `per_class` drawings of every built-in registered type by the
    shifted human drawing model."""
    rows = []
    for ci, name in enumerate(human.TYPES):
        if name not in reg:
            continue
        rng = np.random.default_rng([seed, ci])
        for _ in range(per_class):
            s, info = human.draw(name, rng, "shifted")
            rows.append((s, name, info))
    return rows


def _hatching(rng):
    """A scribble: 6-14 overlapping back-and-forth lines in a small area."""
    size = rng.uniform(0.03, 0.2)
    k = int(rng.integers(6, 15))
    t = np.linspace(0, 1, k * 12)
    sway = size * np.abs(((t * k) % 2) - 1)  # triangle wave, amplitude = size
    adv = size * rng.uniform(0.05, 0.4) * t
    ang = rng.uniform(0, np.pi)
    u = np.stack([sway * np.cos(ang) - adv * np.sin(ang), sway * np.sin(ang) + adv * np.cos(ang)], 1)
    o = np.array([rng.uniform(-0.3, 0.3), rng.uniform(0.1, 0.5), rng.uniform(-0.3, 0.3)])
    e1 = rng.normal(size=3)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(e1, rng.normal(size=3))
    e2 /= np.linalg.norm(e2)
    p = o + u[:, :1] * e1 + u[:, 1:] * e2
    return [p + rng.normal(scale=0.0008, size=p.shape)]


def human_negative(rng):
    kind = rng.random()
    if kind < 0.4:  # an open curve: 35-65% of a human-drawn outline
        s, _ = human.draw(str(rng.choice(human.MASSES)), rng, "shifted")
        top = max(s, key=lambda a: float(a[:, 1].mean()))
        n = len(top)
        m = max(6, int(n * rng.uniform(0.35, 0.65)))
        st = int(rng.integers(0, max(1, n - m)))
        return [top[st:st + m]]
    if kind < 0.7:
        return _hatching(rng)
    # two human-drawn blocks side by side (a mass outline and another type)
    a, _ = human.draw(str(rng.choice(human.MASSES)), rng, "shifted")
    b, _ = human.draw(str(rng.choice(human.TYPES)), rng, "shifted")
    a = [max(a, key=lambda x: float(x[:, 1].mean()))]
    ca, cb = np.concatenate(a).mean(axis=0), np.concatenate(b).mean(axis=0)
    shift = np.array([rng.uniform(-0.15, 0.15), rng.uniform(0.0, 0.15), rng.uniform(-0.15, 0.15)])
    return a + [(x - cb + ca + shift).astype(np.float32) for x in b]


def negative_set(reg, n: int, seed: int = NEG_SEED):
    types = list(reg)

    def sample_fn(i, rng):
        return types[i].template(rng), types[i].category

    rng = np.random.default_rng([seed, 1])
    out = []
    for k in range(n):
        if k % 2 == 0:
            out.append(aug.augment(aug.negative(rng, sample_fn, len(types)), rng, "other", "test"))
        else:
            s = human_negative(rng)
            out.append([np.maximum(x, [-10, 0, -10]).astype(np.float32) for x in s])
    return out


def phenomena(rows, labels) -> list[tuple[str, int, float]]:
    out = []
    for name, pred in PHENOMENA:
        hit = [lab == t for (_, t, i), lab in zip(rows, labels) if pred(t, i)]
        if hit:
            out.append((name, len(hit), float(np.mean(hit))))
    return out


def per_class(rows, labels) -> dict[str, float]:
    res: dict[str, list] = {}
    for (_, t, _), lab in zip(rows, labels):
        res.setdefault(t, []).append(lab == t)
    return {k: float(np.mean(v)) for k, v in res.items()}


def confusions(rows, labels, top: int = 6) -> list[tuple[str, str, int]]:
    c: dict[tuple, int] = {}
    for (_, t, _), lab in zip(rows, labels):
        if lab != t:
            c[(t, str(lab))] = c.get((t, str(lab)), 0) + 1
    return [(a, b, n) for (a, b), n in sorted(c.items(), key=lambda kv: -kv[1])[:top]]


# ----------------------------------------------------------------------------- $P baseline
class DollarP3D:
    """$P (Vatavu, Anthony, Wobbrock 2012) with points in 3-D: every drawing is resampled to
    N points over all its strokes, centred, scaled by its largest extent and turned about Y to
    its principal horizontal axis (the same yaw canonicalisation as ours, so the comparison is
    about the matching, not the pose); greedy cloud matching with epsilon 0.5. Templates come
    from the training-level data (half templates, half the human model's train level); a
    rejection threshold on the match distance is calibrated like ours."""

    N = 32

    def __init__(self, reg, per_class: int = 16, seed: int = 7):
        self.names = []
        clouds = []
        for ci, t in enumerate(reg):
            rng = np.random.default_rng([seed, 71, ci])
            for k in range(per_class):
                if t.name in human.TYPES and k % 2:
                    s = human.draw(t.name, rng, "train")[0]
                else:
                    s = aug.augment(t.template(rng), rng, t.category, "train")
                c = self.cloud(s)
                if c is not None:
                    clouds.append(c)
                    self.names.append(t.name)
        self.T = np.stack(clouds)  # (K, N, 3)
        self.threshold = np.inf

    @classmethod
    def cloud(cls, strokes) -> np.ndarray | None:
        st = [np.asarray(s, np.float64) for s in strokes if len(s) >= 1]
        if not st:
            return None
        seg = [np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(s, axis=0), axis=1))]) for s in st]
        tot = sum(s[-1] for s in seg)
        if tot <= 0:
            return None
        off, xs, ps = 0.0, [], []
        for s, a in zip(st, seg):
            xs.append(a + off)
            ps.append(s)
            off += a[-1] + 1e-9
        x = np.concatenate(xs)
        p = np.concatenate(ps)
        t = np.linspace(0, x[-1], cls.N)
        q = np.stack([np.interp(t, x, p[:, k]) for k in range(3)], 1)
        q -= q.mean(axis=0)
        th = 0.5 * np.arctan2(2 * q[:, 0] @ q[:, 2], q[:, 0] @ q[:, 0] - q[:, 2] @ q[:, 2])
        c, s = np.cos(th), np.sin(th)
        u = q[:, 0] * c + q[:, 2] * s
        if (u ** 3).sum() < 0:
            c, s, u = -c, -s, -u
        q = np.stack([u, q[:, 1], q[:, 2] * c - q[:, 0] * s], 1)
        return q / max(np.ptp(q, axis=0).max(), 1e-9)

    def distances(self, cloud: np.ndarray) -> np.ndarray:
        """Greedy cloud distance to every template (K,)."""
        n = self.N
        D = np.sqrt(((cloud[None, :, None, :] - self.T[:, None, :, :]) ** 2).sum(-1))  # (K, n, n)
        best = np.full(len(self.T), np.inf)
        step = max(1, int(np.floor(n ** 0.5)))
        for M in (D, D.transpose(0, 2, 1)):
            for start in range(0, n, step):
                matched = np.zeros((len(self.T), n), bool)
                tot = np.zeros(len(self.T))
                for j in range(n):
                    i = (start + j) % n
                    row = np.where(matched, np.inf, M[:, i, :])
                    k = np.argmin(row, axis=1)
                    tot += (1 - j / n) * row[np.arange(len(self.T)), k]
                    matched[np.arange(len(self.T)), k] = True
                best = np.minimum(best, tot)
        return best

    def classify(self, strokes) -> tuple[str | None, float]:
        c = self.cloud(strokes)
        if c is None:
            return None, np.inf
        d = self.distances(c)
        k = int(np.argmin(d))
        return self.names[k], float(d[k])

    def calibrate(self, pos, neg) -> float:
        """Distance threshold maximising (correct-and-accepted positives + rejected negatives)/2
        on a calibration split (train-level data with seeds of its own)."""
        pr = [self.classify(s) for s, _ in pos]
        nd = np.array([self.classify(s)[1] for s in neg])
        pd = np.array([d for _, d in pr])
        ok = np.array([lab == t for (lab, _), (_, t) in zip(pr, pos)])
        cands = np.unique(np.concatenate([pd, nd]))
        score = [((ok & (pd <= c)).mean() + (nd > c).mean()) / 2 for c in cands]
        self.threshold = float(cands[int(np.argmax(score))])
        return self.threshold


# ----------------------------------------------------------------------------- segmentation
def _runs(lab: np.ndarray) -> list[tuple[int, int, int]]:
    lab = np.asarray(lab)
    if not len(lab):
        return []
    cut = np.flatnonzero(np.diff(lab)) + 1
    a = np.concatenate([[0], cut])
    b = np.concatenate([cut, [len(lab)]])
    return [(int(x), int(y), int(lab[x])) for x, y in zip(a, b)]


def segments_right(pred: np.ndarray, truth: np.ndarray, tol: float = 0.02) -> bool:
    """Is every facade segment of a segmented outline right? The same corners, in order, each
    predicted corner within `tol` of the perimeter (or 3 points) of a true one, and every true
    line / curve run mostly labelled with its kind. Looser than 'every point right' (corner
    zones' exact ends are fuzzy and do not change the footprint), stricter than a point rate."""
    pred, truth = np.asarray(pred), np.asarray(truth)
    n = len(truth)
    tc = [((a + b - 1) / 2) for a, b, v in _runs(truth) if v == 0]
    pc = [((a + b - 1) / 2) for a, b, v in _runs(pred) if v == 0]
    if len(tc) != len(pc):
        return False
    lim = max(3.0, tol * n)
    if any(abs(x - y) > lim for x, y in zip(tc, pc)):
        return False
    for a, b, v in _runs(truth):
        if v == 0:
            continue
        seg = pred[a:b]
        seg = seg[seg != 0]
        if len(seg) and np.mean(seg == v) < 0.5:
            return False
    return True
