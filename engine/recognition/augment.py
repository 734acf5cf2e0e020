"""Augmentation: turn a template's clean strokes into what a wobbly hand draws (numpy only).

`augment(strokes, rng, category, level)` applies, per the stroke language: rotation about Y,
rescaling to 5-60 cm, a tilted drawing plane, uneven sampling, 1-2 mm jitter, hand tremor, drift,
end hooks, loop gaps / overshoots of ~10% of the perimeter, reversed direction, shuffled stroke
order, and for masses dropping some downward strokes. `level="test"` is the held-out setting:
harder noise (more tilt, jitter, drift, larger gaps) and, by convention, its own seeds.

`augment_labeled(points, labels, rng, level)` does the per-stroke part for one segmentation
stroke, keeping per-point labels aligned.

`negative(rng, sample_fn)` makes strokes that are *not* one block: two blocks' strokes at once,
truncated loops, deleting scribbles (back and forth), random smooth curves, bundles of lines.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

HZ = 90.0


@dataclass(frozen=True)
class Level:
    tilt_deg: float
    jitter_mm: tuple[float, float]
    tremor_mm: tuple[float, float]
    drift_mm: tuple[float, float]
    gap: float  # max |gap or overshoot| as a fraction of the perimeter
    hook_mm: tuple[float, float]
    warp: float  # unevenness of sampling
    small: float = 0.0  # extra share of drawings rescaled to 5-12 cm (training only)


LEVELS = {
    "train": Level(8.0, (0.3, 1.8), (0.0, 1.2), (0.0, 6.0), 0.12, (1.0, 6.0), 0.5, 0.2),
    "test": Level(12.0, (0.8, 2.0), (0.5, 1.5), (1.0, 8.0), 0.15, (2.0, 8.0), 0.7),
    "none": Level(0.0, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 0.0, (0.0, 0.0), 0.0),
}


def _rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_axis(axis, a):
    axis = axis / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


def _arclen(p):
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])


def is_closed(p: np.ndarray) -> bool:
    L = _arclen(p)[-1]
    return L > 0 and np.linalg.norm(p[-1] - p[0]) < 0.05 * L


def _gap(p, lab, rng, frac_max):
    """Loop gap (trim the end) or overshoot (continue past the start), up to frac_max of the
    perimeter."""
    s = _arclen(p)
    L = s[-1]
    f = rng.uniform(-frac_max, frac_max)
    if f < 0:
        keep = s <= L * (1 + f)
        keep[:2] = True
        return p[keep], (lab[keep] if lab is not None else None)
    k = int(np.searchsorted(s, f * L))
    if k < 1:
        return p, lab
    ext = p[1:k + 1]
    p2 = np.concatenate([p, ext])
    lab2 = np.concatenate([lab, lab[1:k + 1]]) if lab is not None else None
    return p2, lab2


def _warp(p, lab, rng, amount):
    """Uneven re-sampling: random, smoothly varying sample spacing (in time), and the density
    changes by up to 40% either way."""
    n = len(p)
    if n < 3 or amount <= 0:
        return p, lab
    density = rng.uniform(1 - 0.4 * amount, 1 + 0.4 * amount)
    m = max(3, int(round(n * density)))
    steps = rng.gamma(4.0, 1.0, m - 1)
    k = max(1, m // 8)
    steps = np.convolve(steps, np.ones(k) / k, mode="same") * (1 + amount * rng.uniform(-0.5, 0.5, m - 1))
    steps = np.maximum(steps, 1e-3)
    t = np.concatenate([[0.0], np.cumsum(steps)])
    t = t / t[-1] * (n - 1)
    idx = np.arange(n)
    q = np.stack([np.interp(t, idx, p[:, j]) for j in range(3)], 1)
    if lab is None:
        return q, None
    return q, lab[np.clip(np.round(t).astype(int), 0, n - 1)]


def _hooks(p, lab, rng, mm):
    """Small flicks at the ends, 2-5 points, a few millimetres, in a random direction."""
    for end in (0, 1):
        if rng.random() < 0.5 or len(p) < 4:
            continue
        length = rng.uniform(*mm) / 1000.0
        k = int(rng.integers(2, 6))
        if end == 0:
            tdir = p[0] - p[min(3, len(p) - 1)]
        else:
            tdir = p[-1] - p[-min(4, len(p))]
        tn = np.linalg.norm(tdir)
        tdir = tdir / tn if tn > 1e-9 else np.array([1.0, 0.0, 0.0])
        side = rng.normal(size=3)
        side -= side.dot(tdir) * tdir
        side /= max(np.linalg.norm(side), 1e-9)
        w = np.linspace(0, 1, k + 1)[1:, None]
        hook = (tdir * 0.4 + side * 0.9) * length * w + side * length * 0.3 * w ** 2
        if end == 0:
            p = np.concatenate([(p[0] + hook)[::-1], p])
            if lab is not None:
                lab = np.concatenate([np.full(k, lab[0], lab.dtype), lab])
        else:
            p = np.concatenate([p, p[-1] + hook])
            if lab is not None:
                lab = np.concatenate([lab, np.full(k, lab[-1], lab.dtype)])
    return p, lab


def _noise(p, rng, lv: Level):
    n = len(p)
    t = np.arange(n) / HZ
    out = p.copy()
    # drift: a slow random walk of the whole hand, a few millimetres over the stroke (at most
    # 10% of the stroke's extent: a hand drawing a 5 cm square does not wander by 1 cm)
    ext = float(np.ptp(p, axis=0).max()) if n > 1 else 0.0
    drift = min(rng.uniform(*lv.drift_mm) / 1000.0, 0.1 * ext)
    if drift > 0 and n > 1:
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        out += d[None] * drift * (t / max(t[-1], 1e-9))[:, None] ** rng.uniform(0.7, 1.5)
    # tremor: 6-12 Hz oscillation
    amp = rng.uniform(*lv.tremor_mm) / 1000.0
    if amp > 0:
        for _ in range(2):
            f = rng.uniform(6, 12)
            ph = rng.uniform(0, 2 * np.pi)
            d = rng.normal(size=3)
            d /= np.linalg.norm(d)
            out += d[None] * amp / 2 * np.sin(2 * np.pi * f * t + ph)[:, None]
    # jitter: 1-2 mm per point
    sig = rng.uniform(*lv.jitter_mm) / 1000.0 / np.sqrt(3)
    if sig > 0:
        out += rng.normal(scale=sig, size=out.shape)
    return out


def augment_stroke(p, rng, lv: Level, lab=None, allow_gap=True):
    p = np.asarray(p, dtype=np.float64)
    if allow_gap and lv.gap > 0 and len(p) > 8 and is_closed(p):
        p, lab = _gap(p, lab, rng, lv.gap)
    p, lab = _warp(p, lab, rng, lv.warp)
    if lv.hook_mm[1] > 0:
        p, lab = _hooks(p, lab, rng, lv.hook_mm)
    p = _noise(p, rng, lv)
    return p, lab


def _global(strokes, rng, lv: Level, yaw=True):
    allp = np.concatenate(strokes)
    c = allp.mean(axis=0)
    R = _rot_y(rng.uniform(0, 2 * np.pi)) if yaw else np.eye(3)
    if lv.tilt_deg > 0:
        ax = rng.normal(size=3)
        ax[1] = 0
        R = _rot_axis(ax, np.radians(rng.uniform(0, lv.tilt_deg))) @ R
    ext = np.ptp(allp, axis=0).max()
    if rng.random() < lv.small:  # small drawings are the hardest (noise is in millimetres): more of them
        target = rng.uniform(0.05, 0.12)
    else:
        target = np.clip(ext * rng.uniform(0.7, 1.4), 0.05, 0.6)
    k = target / max(ext, 1e-9)
    out = []
    for s in strokes:
        q = (s - c) @ R.T * k + c
        out.append(q)
    # keep above ground
    miny = min(q[:, 1].min() for q in out)
    if miny < 0:
        out = [q - np.array([0.0, miny, 0.0]) for q in out]
    return out


def augment(strokes, rng: np.random.Generator, category: str = "other", level: str = "train"):
    """Noisy copy of clean template strokes; returns a list of float32 (N, 3) arrays."""
    lv = LEVELS[level]
    strokes = [np.asarray(s, dtype=np.float64) for s in strokes if len(s) >= 2]
    if category == "mass" and len(strokes) > 1 and rng.random() < 0.2:
        keep = rng.random(len(strokes) - 1) < 0.5
        strokes = [strokes[0]] + [s for s, k in zip(strokes[1:], keep) if k]
    strokes = _global(strokes, rng, lv)
    out = []
    for s in strokes:
        if rng.random() < 0.5:
            s = s[::-1]
        q, _ = augment_stroke(s, rng, lv)
        out.append(q.astype(np.float32))
    rng.shuffle(out)
    return out


def augment_labeled(points, labels, rng: np.random.Generator, level: str = "train"):
    """One segmentation stroke: (points float32 (N,3), labels int8 (N,)) with noise, aligned."""
    lv = LEVELS[level]
    p = _global([np.asarray(points, dtype=np.float64)], rng, lv)[0]
    lab = np.asarray(labels, dtype=np.int8)
    if rng.random() < 0.5:
        p, lab = p[::-1], lab[::-1]
    p, lab = augment_stroke(p, rng, lv, lab)
    return p.astype(np.float32), lab.astype(np.int8)


# ---------------------------------------------------------------- negatives (not one block)

def _smooth_curve(rng, n, size):
    t = np.linspace(0, 1, n)
    p = np.zeros((n, 3))
    for k in range(1, 5):
        p += rng.normal(size=3)[None] / k * np.sin(2 * np.pi * k * t[:, None] * rng.uniform(0.5, 1.5)
                                                   + rng.uniform(0, 6.3, 3)[None])
    p -= p.mean(axis=0)
    p *= size / max(np.ptp(p, axis=0).max(), 1e-9)
    return p


def negative(rng: np.random.Generator, sample_fn, n_types: int) -> list[np.ndarray]:
    """Strokes that should be unrecognized. `sample_fn(i, rng) -> (strokes, category)` draws a
    clean template sample of registered type i (0 <= i < n_types)."""
    kind = rng.random()
    centre = np.array([rng.uniform(-0.3, 0.3), rng.uniform(0.1, 0.5), rng.uniform(-0.3, 0.3)])
    if kind < 0.35 and n_types >= 2:
        # two blocks at once: the top/profile of one type plus the strokes of another
        i, j = rng.choice(n_types, 2, replace=False)
        a, ca = sample_fn(int(i), rng)
        b, cb = sample_fn(int(j), rng)
        if ca == "mass":
            a = a[:1]
        if cb == "mass":
            b = b[:1]
        shift = np.array([rng.uniform(-0.1, 0.1), rng.uniform(0.0, 0.15), rng.uniform(-0.1, 0.1)])
        ca_ = np.concatenate(a).mean(axis=0)
        cb_ = np.concatenate(b).mean(axis=0)
        strokes = list(a) + [s - cb_ + ca_ + shift for s in b]
    elif kind < 0.6:
        # a truncated closed outline: 40-65% of a loop (an open straight run or arc is not
        # a negative: it may be a shed, a dome, a third-party type)
        closed = []
        for _ in range(6):
            a, _ = sample_fn(int(rng.integers(0, n_types)), rng)
            closed = [s for s in a if is_closed(s)]
            if closed:
                break
        if not closed:
            return negative(rng, sample_fn, n_types)
        s = closed[0]
        n = len(s)
        m = max(4, int(n * rng.uniform(0.4, 0.65)))
        st = int(rng.integers(0, max(1, n - m)))
        strokes = [s[st:st + m]]
    elif kind < 0.65:
        # a deleting scribble (stroke language: 4+ reversals within a small area): a smooth
        # back-and-forth whose swing is much larger than its advance, 2-6 overlapping passes
        size = rng.uniform(0.03, 0.25)
        k = rng.uniform(2.5, 8.0)
        n = int(rng.integers(80, 400))
        t = np.linspace(0, 1, n)
        sway = size / 2 * np.sin(2 * np.pi * k * t) * (1 + 0.2 * rng.normal(size=1))
        adv = size * rng.uniform(0.1, 0.6) * (t + 0.2 * np.sin(2 * np.pi * rng.uniform(0.5, 2) * t))
        e1, e2 = rng.normal(size=3), rng.normal(size=3)
        e1 /= np.linalg.norm(e1)
        e2 -= e2.dot(e1) * e1
        e2 /= np.linalg.norm(e2)
        strokes = [centre + sway[:, None] * e1 + adv[:, None] * e2]
    elif kind < 0.85:
        # random smooth scribbles, 1-3 strokes
        size = rng.uniform(0.05, 0.5)
        strokes = []
        for _ in range(int(rng.integers(1, 4))):
            n = int(rng.integers(40, 300))
            strokes.append(_smooth_curve(rng, n, size) + centre + rng.normal(scale=size / 4, size=3))
    else:
        # a bundle of 3-7 random straight lines
        size = rng.uniform(0.05, 0.5)
        strokes = []
        for _ in range(int(rng.integers(3, 8))):
            a = centre + rng.uniform(-size / 2, size / 2, 3)
            b = centre + rng.uniform(-size / 2, size / 2, 3)
            n = int(rng.integers(10, 60))
            strokes.append(a + (b - a) * np.linspace(0, 1, n)[:, None])
    strokes = [np.asarray(s, dtype=np.float64) for s in strokes if len(s) >= 2]
    for s in strokes:
        s[:, 1] = np.maximum(s[:, 1], 0.0)
    return strokes
