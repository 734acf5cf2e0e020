"""A model of how a hand draws in mid-air, for training and for a *shifted* held-out set (numpy).

The built-in templates (plugins/*/templates.py) are clean, canonical shapes; this module draws
each built-in type the way people do, from an ideal path plus motor-control effects. Every
effect and its range is listed in docs/recognition.md ("Human drawing model"). Two parameter
sets: `MOTOR["train"]` (wide: wider than what we expect people to do) and `MOTOR["shifted"]`
(the held-out set: other ranges and, for several effects, another *model* of the effect: a
different bow profile, corner fillet, drift process, tremor spectrum, sampling, pixel
quantisation), so that the evaluation measures generalisation rather than the generator.

    strokes, info = draw(name, rng, level)   # name: a built-in type; info: the phenomena used

Effects (ideal path -> trajectory -> samples):
  * shape roughness: quadrilaterals skewed / tapered / corner-jittered (angles off by up to
    25-30 degrees), bowed sides, wobbly ellipses; polygon families for freeform;
  * corners: a hand either stops at a corner (a pause of 0-350 ms, little rounding) or flows
    through it, rounding it more the faster it moves (radius ~ speed);
  * speed: minimum-jerk (Flash & Hogan 1985) between stops, capped on curves by the
    two-thirds power law v = K * curvature^(-beta), beta ~ 1/3 (Lacquaniti et al. 1983);
  * loops start anywhere, run either way, end with a gap or an overshoot, sometimes re-trace a
    side; pen-down / pen-up hooks; tremor (6-12 Hz), slow drift, jitter; drawing-plane tilt;
  * sampling at 30-240 Hz (tracker or mouse), with dropouts in the shifted set.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Motor:
    hz: tuple[float, float]
    size: tuple[float, float]          # drawing extent, metres
    speed: tuple[float, float]          # peak speed per metre of size + 0.05 m (isochrony)
    beta: tuple[float, float]           # power-law exponent
    p_stop: tuple[float, float]         # probability that the hand stops at a corner
    pause_s: tuple[float, float]        # dwell at a stop corner
    round_flow: tuple[float, float]     # fillet of a flowing corner, fraction of the shorter side, at unit speed
    round_stop: tuple[float, float]     # fillet of a stop corner, fraction
    skew_deg: float                     # max angle error of a quadrilateral
    bow: float                          # max sagitta / side of a bowed side
    aspect_quad: tuple[float, float]
    aspect_ellipse: tuple[float, float]
    wobble: float                       # ellipse radial wobble (fraction)
    gap: tuple[float, float]            # loop end: gap (<0) or overshoot (>0), fraction of perimeter
    p_retrace: float                    # re-trace past the start by a whole side (or more)
    hook_mm: tuple[float, float]
    p_hook: float
    tremor_mm: tuple[float, float]
    tremor_hz: tuple[float, float]
    drift_mm: tuple[float, float]
    jitter_mm: tuple[float, float]
    tilt_deg: float
    wave_angle: tuple[float, float]     # stairs axis from horizontal, degrees
    bow_profile: str                    # "sine" or "parabola-skewed"
    fillet: str                         # "bezier" or "arc-ish" (cubic)
    drift_model: str                    # "ramp" or "walk"
    p_mouse: float                      # pixel-quantised, planar, constant-rate samples
    p_dropout: float                    # tracker dropouts (runs of missing samples)
    # quadrilateral kinds, cumulative: parallelogram / rhombus-like, trapezoid, corner-jittered
    # (the rest clean rectangles)
    quad_mix: tuple[float, float, float] = (0.3, 0.55, 0.85)


MOTOR = {
    "train": Motor(hz=(25, 250), size=(0.045, 0.65), speed=(1.2, 6.0), beta=(0.28, 0.40),
                   p_stop=(0.0, 1.0), pause_s=(0.0, 0.35), round_flow=(0.03, 0.16), round_stop=(0.0, 0.06),
                   skew_deg=30.0, bow=0.10, aspect_quad=(1.0, 4.5), aspect_ellipse=(1.0, 2.8), wobble=0.06,
                   gap=(-0.18, 0.18), p_retrace=0.15, hook_mm=(1.0, 9.0), p_hook=0.6,
                   tremor_mm=(0.0, 1.8), tremor_hz=(6.0, 12.0), drift_mm=(0.0, 12.0), jitter_mm=(0.2, 2.4),
                   tilt_deg=15.0, wave_angle=(-8.0, 98.0), bow_profile="sine", fillet="bezier",
                   drift_model="ramp", p_mouse=0.15, p_dropout=0.0, quad_mix=(0.4, 0.7, 0.9)),
    # held-out: other ranges, other models of several effects (see the module docstring)
    "shifted": Motor(hz=(30, 240), size=(0.05, 0.6), speed=(1.0, 7.0), beta=(0.25, 0.42),
                     p_stop=(0.0, 1.0), pause_s=(0.05, 0.45), round_flow=(0.02, 0.14), round_stop=(0.0, 0.08),
                     skew_deg=25.0, bow=0.08, aspect_quad=(1.0, 4.0), aspect_ellipse=(1.0, 2.5), wobble=0.05,
                     gap=(-0.15, 0.15), p_retrace=0.2, hook_mm=(2.0, 10.0), p_hook=0.7,
                     tremor_mm=(0.2, 1.5), tremor_hz=(5.0, 13.0), drift_mm=(1.0, 10.0), jitter_mm=(0.5, 2.0),
                     tilt_deg=12.0, wave_angle=(0.0, 90.0), bow_profile="parabola-skewed", fillet="cubic",
                     drift_model="walk", p_mouse=0.25, p_dropout=0.3),
}

DENSE = 0.0008  # metres between points of the ideal path


# ----------------------------------------------------------------------------- ideal paths
def _densify(v: np.ndarray, step: float) -> np.ndarray:
    out = [v[:1]]
    for a, b in zip(v[:-1], v[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out.append(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
    return np.concatenate(out)


def _arclen(p: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])


def polygon_path(v: np.ndarray, closed: bool, m: Motor, rng, bow: float = 0.0,
                 rounding=None, step: float = DENSE):
    """Dense 2-D path through the vertices `v` (K, 2) with bowed sides and rounded corners.
    `rounding`: per corner (every vertex of a loop, the interior ones of an open path), the
    fillet's reach as a fraction of the shorter adjacent side. Returns (points (M, 2), the
    index of every corner in it: the middle of its fillet)."""
    v = np.asarray(v, dtype=np.float64)
    K = len(v)
    ns = K if closed else K - 1
    ends = [(v[i], v[(i + 1) % K]) for i in range(ns)]
    lens = np.array([np.linalg.norm(b - a) for a, b in ends])
    d = np.zeros(K)
    corner_v = list(range(K)) if closed else list(range(1, K - 1))
    if rounding is not None:
        for j, i in enumerate(corner_v):
            prev_len = lens[(i - 1) % ns] if closed or i > 0 else lens[0]
            d[i] = min(float(rounding[j % len(rounding)]) * min(prev_len, lens[i % ns]), 0.45 * min(prev_len, lens[i % ns]))
    sides = []
    for i, (a, b) in enumerate(ends):
        bw = rng.uniform(-bow, bow) if bow > 0 else 0.0
        L = max(lens[i], 1e-12)
        t0, t1 = d[i] / L, 1 - d[(i + 1) % K] / L
        n = max(2, int(np.ceil((t1 - t0) * L / step)) + 1)
        t = np.linspace(t0, t1, n)
        if m.bow_profile == "sine":
            prof = np.sin(np.pi * t)
        else:  # a lopsided bulge: the hand bends early or late on the side
            mm = rng.uniform(0.3, 0.7)
            prof = np.where(t < mm, t / mm, (1 - t) / (1 - mm))
            prof = 1 - (1 - prof) ** 2
        dd = (b - a) / L
        nrm = np.array([-dd[1], dd[0]])
        sides.append(a[None] + (b - a)[None] * t[:, None] + nrm[None] * (bw * L) * prof[:, None])
    pieces, corners, n = [], [], 0

    def fillet(P0, P1, P2):
        r = np.linalg.norm(P1 - P0) + np.linalg.norm(P2 - P1)
        k = max(3, int(r / step))
        t = np.linspace(0, 1, k + 1)[1:-1, None]
        if m.fillet == "bezier":
            return (1 - t) ** 2 * P0 + 2 * (1 - t) * t * P1 + t ** 2 * P2
        c1, c2 = P0 + (P1 - P0) * 0.66, P2 + (P1 - P2) * 0.66  # rounder, arc-like
        return (1 - t) ** 3 * P0 + 3 * (1 - t) ** 2 * t * c1 + 3 * (1 - t) * t ** 2 * c2 + t ** 3 * P2

    for i, sd in enumerate(sides):
        pieces.append(sd)
        n += len(sd)
        j = (i + 1) % K
        if not closed and i == ns - 1:
            break
        nxt = sides[(i + 1) % ns]
        f = fillet(sd[-1], v[j], nxt[0])
        corners.append(n + len(f) // 2 - (1 if not len(f) else 0))
        pieces.append(f)
        n += len(f)
    path = np.concatenate(pieces)
    if closed:
        path = np.vstack([path, path[:1]])
    corners = [min(max(c, 0), len(path) - 1) for c in corners]
    return path, np.asarray(corners, dtype=np.int64)


def _quad(m: Motor, rng, size):
    """A rough quadrilateral: a rectangle skewed, tapered or corner-jittered (every interior
    angle within skew_deg of 90)."""
    for _ in range(50):
        asp = np.exp(rng.uniform(0, np.log(m.aspect_quad[1])))
        a, b = 1.0, 1.0 / asp
        v = np.array([[-a, -b], [a, -b], [a, b], [-a, b]]) / 2
        kind = rng.random()
        lim = np.radians(m.skew_deg)
        if kind < m.quad_mix[0]:  # parallelogram / rhombus-like
            sh = np.tan(rng.uniform(-lim, lim))
            v[:, 0] += sh * v[:, 1]
        elif kind < m.quad_mix[1]:  # trapezoid
            tp = rng.uniform(-1, 1) * np.tan(lim) * b
            v[2, 0] -= tp
            v[3, 0] += tp
        elif kind < m.quad_mix[2]:  # every corner moved
            v += rng.uniform(-1, 1, v.shape) * rng.uniform(0.02, 0.14) * min(a, b) * 1.5
        # else: a clean rectangle (drawn roughly by the motor model)
        ang = []
        for i in range(4):
            p, c, n = v[i - 1], v[i], v[(i + 1) % 4]
            e1, e2 = p - c, n - c
            ang.append(np.degrees(np.arccos(np.clip(e1 @ e2 / np.linalg.norm(e1) / np.linalg.norm(e2), -1, 1))))
        if max(abs(np.asarray(ang) - 90)) <= m.skew_deg:
            break
    v *= size / np.ptp(v, axis=0).max()
    return v, float(max(abs(np.asarray(ang) - 90)))


def _regular(k, rng, irregular=0.15):
    """A rough k-gon whose every corner stays distinct (turns by at least 30 degrees): a
    pentagon with one flat corner is a quadrilateral."""
    for _ in range(50):
        a = np.sort(rng.uniform(0, 2 * np.pi) + np.arange(k) * 2 * np.pi / k + rng.uniform(-irregular, irregular, k))
        r = 1.0 + rng.uniform(-irregular, irregular, k)
        v = np.stack([r * np.cos(a), r * np.sin(a)], 1)
        e = np.roll(v, -1, axis=0) - v
        ang = np.arctan2(e[:, 1], e[:, 0])
        turn = np.abs(np.angle(np.exp(1j * (ang - np.roll(ang, 1)))))
        if turn.min() >= np.radians(30):
            break
    return v


def _orthogonal(rng):
    """L, T, U, Z / step, cross or plus-like orthogonal outlines (6-12 corners)."""
    kind = rng.choice(["L", "T", "U", "step", "plus", "H"])
    a, b = rng.uniform(0.25, 0.45), rng.uniform(0.25, 0.45)
    if kind == "L":
        v = [[0, 0], [1, 0], [1, a], [b, a], [b, 1], [0, 1]]
    elif kind == "T":
        v = [[0, 1 - a], [1, 1 - a], [1, 1], [0, 1]]
        c0, c1 = 0.5 - b / 2, 0.5 + b / 2
        v = [[c0, 0], [c1, 0], [c1, 1 - a], [1, 1 - a], [1, 1], [0, 1], [0, 1 - a], [c0, 1 - a]]
    elif kind == "U":
        v = [[0, 0], [1, 0], [1, 1], [1 - a, 1], [1 - a, b], [a, b], [a, 1], [0, 1]]
    elif kind == "step":
        v = [[0, 0], [1, 0], [1, a], [0.5 + b / 2, a], [0.5 + b / 2, 1], [0, 1]]
        v = [[0, 0], [0.6, 0], [0.6, a], [1, a], [1, 1], [0.4, 1], [0.4, 1 - a], [0, 1 - a]]
    elif kind == "plus":
        c0, c1 = 0.5 - a / 2, 0.5 + a / 2
        v = [[c0, 0], [c1, 0], [c1, c0], [1, c0], [1, c1], [c1, c1], [c1, 1], [c0, 1], [c0, c1], [0, c1], [0, c0], [c0, c0]]
    else:  # H
        v = [[0, 0], [a, 0], [a, 0.4], [1 - a, 0.4], [1 - a, 0], [1, 0], [1, 1], [1 - a, 1], [1 - a, 0.6], [a, 0.6], [a, 1], [0, 1]]
    v = np.asarray(v, dtype=np.float64)
    v[:, 0] *= rng.uniform(0.6, 1.6)
    return v - v.mean(axis=0), str(kind)


def _d_shape(rng, step):
    """Long straight edges mixed with a long curved run (a D, a stadium end, a fan)."""
    w, h = 1.0, rng.uniform(0.5, 1.2)
    kind = rng.random()
    # the curved run is long and deep: a slightly rounded rectangle is a cuboid, not a D
    if kind < 0.5:  # D: a straight side + a half ellipse
        t = np.linspace(-np.pi / 2, np.pi / 2, 200)
        arc = np.stack([w * 0.5 + rng.uniform(0.5, 0.8) * h * np.cos(t), h / 2 * np.sin(t)], 1)
        v = np.vstack([[[-w * 0.5, -h / 2], [w * 0.5, -h / 2]], arc, [[w * 0.5, h / 2], [-w * 0.5, h / 2], [-w * 0.5, -h / 2]]])
    else:  # a rectangle with one side replaced by an inward or outward arc
        t = np.linspace(0, np.pi, 200)
        depth = rng.choice([-1, 1]) * rng.uniform(0.3, 0.5) * h
        arc = np.stack([w / 2 * np.cos(t), h / 2 + depth * np.sin(t)], 1)
        v = np.vstack([[[-w / 2, -h / 2], [w / 2, -h / 2], [w / 2, h / 2]], arc[1:-1], [[-w / 2, h / 2], [-w / 2, -h / 2]]])
    return v


def _ellipse(m: Motor, rng, size, step):
    asp = np.exp(rng.uniform(0, np.log(m.aspect_ellipse[1])))
    n = max(200, int(np.pi * size / step))
    t = np.linspace(0, 2 * np.pi, n + 1)
    r = np.ones_like(t)
    for k in (2, 3, 4):
        r += rng.uniform(-m.wobble, m.wobble) / k * np.cos(k * t + rng.uniform(0, 2 * np.pi))
    p = np.stack([r * np.cos(t), r * np.sin(t) / asp], 1)
    p[-1] = p[0]
    return p * size / np.ptp(p, axis=0).max()


# ----------------------------------------------------------------------------- motor model
def _speed_params(m: Motor, rng, size):
    vpk = rng.uniform(*m.speed) * (size + 0.05) * 0.25  # m/s
    return vpk


def _timing(path: np.ndarray, stops, pauses, m: Motor, rng, vpk: float):
    """Time of every dense point: minimum-jerk pieces between stops (the ends and the stop
    corners), each capped by the two-thirds power law on its curves; pauses added at stops."""
    s = _arclen(path)
    L = s[-1]
    if L <= 0:
        return np.zeros(len(path))
    beta = rng.uniform(*m.beta)
    # curvature from the turning over +-3 mm
    k = max(1, int(0.003 / DENSE))
    i = np.arange(len(path))
    a = path[np.clip(i - k, 0, len(path) - 1)] - path
    b = path[np.clip(i + k, 0, len(path) - 1)] - path
    cross = np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]) if path.shape[1] == 2 else np.linalg.norm(np.cross(a, b), axis=1)
    chord = np.linalg.norm(a - b, axis=1)
    curv = 2 * cross / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1) * chord, 1e-12)
    Kpl = vpk * (0.02 ** beta)  # v_peak reached at a radius of 2 cm... the law caps only curves
    v_pl = np.minimum(vpk, Kpl * np.maximum(curv, 1e-6) ** (-beta))
    bnd = sorted(set([0] + [int(x) for x in stops] + [len(path) - 1]))
    v_mj = np.empty(len(path))
    for lo, hi in zip(bnd[:-1], bnd[1:]):
        seg_s = s[lo:hi + 1] - s[lo]
        Lp = max(seg_s[-1], 1e-9)
        tau = np.linspace(0, 1, 400)
        pos = 10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5
        vel = 30 * tau ** 2 - 60 * tau ** 3 + 30 * tau ** 4  # peak 1.875 at tau = 0.5
        # a short piece does not reach the peak speed (peak grows with the length)
        vp = vpk * min(1.0, np.sqrt(Lp / 0.05))
        v_mj[lo:hi + 1] = np.interp(seg_s / Lp, pos, vel / 1.875 * vp)
    v = np.maximum(np.minimum(v_mj, v_pl), 0.02 * vpk + 0.002)
    dt = np.diff(s) * 0.5 * (1 / v[:-1] + 1 / v[1:])
    t = np.concatenate([[0.0], np.cumsum(dt)])
    for st, ps in zip(stops, pauses):
        t[int(st):] += ps
    return t


def _sample_times(t: np.ndarray, m: Motor, rng, mouse: bool):
    hz = rng.uniform(*m.hz) if not mouse else rng.choice([60.0, 125.0, 144.0]) * rng.uniform(0.9, 1.1)
    ph = rng.uniform(0, 1 / hz)
    ts = np.arange(ph, t[-1], 1 / hz)
    ts = np.concatenate([[0.0], ts, [t[-1]]])
    drop = m.p_dropout and rng.random() < m.p_dropout and len(ts) > 20
    if drop:
        for _ in range(int(rng.integers(1, 4))):  # runs of 2-6 lost samples
            a = int(rng.integers(1, len(ts) - 8))
            ts = np.delete(ts, np.arange(a, a + int(rng.integers(2, 7))))
    return ts, hz, bool(drop)


def _interp(ts, t, p):
    return np.stack([np.interp(ts, t, p[:, j]) for j in range(p.shape[1])], 1)


def _hook(p, at_end: bool, m: Motor, rng, size: float):
    """A pen-down / pen-up hook: a short curl, 1-10 mm, drawn in the first / last moments."""
    # a few millimetres, and small against the drawing (at most 10% of its size)
    L = min(rng.uniform(*m.hook_mm) / 1000, 0.1 * size)
    k = max(3, int(L / DENSE))
    if at_end:
        d = p[-1] - p[-min(len(p), 8)]
    else:
        d = p[0] - p[min(len(p) - 1, 7)]
    d = d / max(np.linalg.norm(d), 1e-12)
    side = rng.normal(size=p.shape[1])
    side -= side.dot(d) * d
    side /= max(np.linalg.norm(side), 1e-12)
    w = np.linspace(0, 1, k + 1)[1:, None]
    h = (d * rng.uniform(0.2, 0.7) + side * rng.uniform(0.5, 1.0)) * L * w + side * L * 0.4 * w ** 2
    base = p[-1] if at_end else p[0]
    return np.concatenate([p, base + h]) if at_end else np.concatenate([(base + h)[::-1], p])


def _noise(p, ts, m: Motor, rng, size):
    out = p.copy()
    T = max(ts[-1], 1e-9)
    # drift: at most 8% of the drawing's size (a hand drawing a 5 cm square does not wander 1 cm)
    drift = min(rng.uniform(*m.drift_mm) / 1000, 0.08 * size)
    if drift > 0:
        if m.drift_model == "ramp":  # a steady ramp, plus a slow sway of the arm (0.1-0.5 Hz)
            d = rng.normal(size=3)
            out += d / np.linalg.norm(d) * drift * (ts / T)[:, None] ** rng.uniform(0.7, 1.5)
            d = rng.normal(size=3)
            out += d / np.linalg.norm(d) * drift * rng.uniform(0, 0.6) * \
                np.sin(2 * np.pi * rng.uniform(0.1, 0.5) * ts + rng.uniform(0, 6.3))[:, None]
        else:  # a smooth random walk (sum of slow sinusoids)
            w = np.zeros((len(ts), 3))
            for _ in range(3):
                f = rng.uniform(0.05, 0.25)  # a hand wanders slowly
                w += rng.normal(size=3)[None] * np.sin(2 * np.pi * f * ts + rng.uniform(0, 6.3))[:, None]
            w -= w[:1]
            out += w / max(np.abs(w).max(), 1e-9) * drift
    amp = rng.uniform(*m.tremor_mm) / 1000
    if amp > 0:
        env = 1.0 if m.drift_model == "ramp" else (1 + 0.5 * np.sin(2 * np.pi * rng.uniform(0.2, 1) * ts))[:, None]
        for _ in range(2):
            f = rng.uniform(*m.tremor_hz)
            d = rng.normal(size=3)
            out += env * d / np.linalg.norm(d) * amp / 2 * np.sin(2 * np.pi * f * ts + rng.uniform(0, 6.3))[:, None]
    sig = rng.uniform(*m.jitter_mm) / 1000 / np.sqrt(3)
    out += rng.normal(scale=sig, size=out.shape)
    return out


def stroke(path2: np.ndarray, corners, closed: bool, frame, m: Motor, rng, size: float,
           info: dict | None = None, stop_prob: float | None = None, mouse: bool = False,
           speed: float | None = None):
    """Draw one stroke: 2-D ideal path (M, 2) in the plane `frame` = (origin, e_u, e_v) ->
    sampled noisy 3-D points (N, 3)."""
    path = np.asarray(path2, dtype=np.float64)
    corners = [int(c) for c in corners]
    if closed:
        # start anywhere on the loop, either direction; then gap / overshoot / re-trace
        loop = path[:-1] if np.linalg.norm(path[-1] - path[0]) < 1e-9 else path
        n = len(loop)
        k = int(rng.integers(0, n))
        loop = np.roll(loop, -k, axis=0)
        corners = sorted(((c - k) % n) for c in corners)
        if rng.random() < 0.5:
            loop = loop[::-1]
            corners = sorted(((n - 1 - c) % n) for c in corners)
        s = _arclen(np.vstack([loop, loop[:1]]))
        P = s[-1]
        if info is not None:
            # how far from the nearest corner the loop starts, as a fraction of the perimeter
            info["start_from_corner"] = float(min([min(abs(c - k), n - abs(c - k)) for c in corners] or [n / 2]) / n)
        g = rng.uniform(*m.gap)
        if rng.random() < m.p_retrace:
            side = P / max(len(corners), 4)  # a side, or a quarter of an oval
            g = rng.uniform(0.6, 1.2) * side / P
            if info is not None:
                info["retrace"] = True
        full = np.vstack([loop, loop[:1]])
        if g < 0:
            cut = int(np.searchsorted(s, P * (1 + g)))
            path = full[:max(cut, 3)]
        else:
            ext = int(np.searchsorted(s, P * g))
            path = np.vstack([full, loop[1:ext + 1]])
            corners = corners + [c + n for c in corners if 0 < c <= ext]
        corners = [c for c in corners if 0 < c < len(path) - 1]
        if info is not None:
            info["gap"] = float(g)
    pstop = rng.uniform(*m.p_stop) if stop_prob is None else stop_prob
    stops = [c for c in corners if rng.random() < pstop]
    pauses = [rng.uniform(*m.pause_s) for _ in stops]
    # peak speed: the drawing's own (its corner rounding was chosen for it) or a fresh one
    vpk = _speed_params(m, rng, size) if speed is None else speed * (size + 0.05) * 0.25
    t = _timing(path, stops, pauses, m, rng, vpk)
    ts, hz, dropped = _sample_times(t, m, rng, mouse)
    q = _interp(ts, t, path)
    o, eu, ev = frame
    p3 = o[None] + q[:, :1] * eu[None] + q[:, 1:2] * ev[None]
    for end in (0, 1):
        if rng.random() < m.p_hook / 2 and len(p3) > 8:
            p3 = _hook(p3, bool(end), m, rng, size)
    ts = np.arange(len(p3)) / hz
    if mouse:  # a mouse draws on a screen plane: no tremor / drift in depth, pixel steps
        p3 = p3 + rng.normal(scale=0.0003, size=p3.shape)
        px = rng.uniform(0.0004, 0.0012)
        p3 = np.round(p3 / px) * px
    else:
        p3 = _noise(p3, ts, m, rng, size)
    if info is not None:
        info.setdefault("hz", float(hz))
        info.setdefault("speed", float(vpk / (size + 0.05)))
        info.setdefault("stop_frac", float(len(stops) / max(len(corners), 1)) if corners else 0.0)
        info["mouse"] = bool(mouse)
        info["dropout"] = info.get("dropout", False) or dropped
        info["pause_max"] = max([info.get("pause_max", 0.0)] + pauses)
    return p3.astype(np.float32)


# ----------------------------------------------------------------------------- the types
def _tilted(R0: np.ndarray, m: Motor, rng, info=None):
    ax = rng.normal(size=3)
    ax[1] = 0
    ax /= max(np.linalg.norm(ax), 1e-9)
    a = np.radians(rng.uniform(0, m.tilt_deg))
    if info is not None:
        info["tilt"] = float(np.degrees(a))
    K = np.array([[0, -ax[2], ax[1]], [ax[2], 0, -ax[0]], [-ax[1], ax[0], 0]])
    return (np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K) @ R0


def _yaw(rng):
    y = rng.uniform(0, 2 * np.pi)
    c, s = np.cos(y), np.sin(y)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _horizontal_frame(rng, m, y, info=None):
    R = _tilted(_yaw(rng), m, rng, info)
    o = np.array([rng.uniform(-0.3, 0.3), y, rng.uniform(-0.3, 0.3)])
    return o, R @ np.array([1.0, 0, 0]), R @ np.array([0, 0, 1.0])


def _vertical_frame(rng, m, y, info=None):
    R = _tilted(_yaw(rng), m, rng, info)
    o = np.array([rng.uniform(-0.3, 0.3), y, rng.uniform(-0.3, 0.3)])
    return o, R @ np.array([1.0, 0, 0]), R @ np.array([0, 1.0, 0])


def _mass(kind, rng, m: Motor, info):
    size = np.exp(rng.uniform(np.log(m.size[0]), np.log(m.size[1])))
    top = rng.uniform(0.05, 0.6)
    mouse = rng.random() < m.p_mouse
    vpk_n = rng.uniform(*m.speed)  # speed class of this drawing, for the rounding
    info["rounding"] = 0.0
    info["size"] = float(size)
    if kind == "cylinder":
        path = _ellipse(m, rng, size, DENSE)
        corners = []
    else:
        if kind == "cuboid":
            v, info["skew"] = _quad(m, rng, size)
            bow = rng.uniform(0, m.bow)
            info["shape"] = "quad"
        else:
            r = rng.random()
            if r < 0.45:
                v, info["shape"] = _orthogonal(rng)
            elif r < 0.75:
                k = int(rng.integers(5, 8))  # an octagon with rounded corners is an oval
                v, info["shape"] = _regular(k, rng), f"{k}-gon"
            else:
                v, info["shape"] = None, "D"
            bow = rng.uniform(0, m.bow * 0.5)
        if v is not None:
            v = v * size / np.ptp(v, axis=0).max()
            nc = len(v)
            # corners stay distinct: a many-cornered outline rounded away is an oval
            rf = np.clip(rng.uniform(*m.round_flow) * (vpk_n / 3.0), 0, 0.3 if nc == 4 else 0.08)
            stop = rng.random(nc) < rng.uniform(*m.p_stop)
            rnd = np.where(stop, rng.uniform(*m.round_stop, nc), rf * rng.uniform(0.7, 1.3, nc))
            info["rounding"] = float(rnd.max())
            path, corners = polygon_path(v, True, m, rng, bow=bow, rounding=rnd)
            info["bow"] = float(bow)
        else:
            d = _d_shape(rng, DENSE) * size
            d = d * size / np.ptp(d, axis=0).max()
            path, corners = polygon_path(d, False, m, rng)
            # corners: where the D's straight edges meet the arc (sharp turns)
            tt = np.diff(path, axis=0)
            ang = np.arctan2(tt[:, 1], tt[:, 0])
            turn = np.abs(np.angle(np.exp(1j * (ang[2:] - ang[:-2]))))
            corners = list(np.flatnonzero(turn > np.radians(25)) + 1)
            corners = [c for j, c in enumerate(corners) if j == 0 or c - corners[j - 1] > 5]
            path = path[:-1]
    frame = _horizontal_frame(rng, m, top, info)
    out = [stroke(path, corners, True, frame, m, rng, size, info, mouse=mouse, speed=vpk_n)]
    # 0-4 downward strokes from the outline
    nd = 0 if rng.random() < 0.35 else int(rng.integers(1, 5))
    o, eu, ev = frame
    pts = out[0]
    for j in range(nd):
        p0 = pts[int(rng.integers(0, len(pts)))].astype(np.float64)
        h = top * (1.0 if rng.random() < 0.5 else rng.uniform(0.35, 0.95))
        radial = p0 - pts.mean(axis=0)
        radial[1] = 0
        radial /= max(np.linalg.norm(radial), 1e-9)
        tilt = np.tan(np.radians(rng.uniform(-15, 15))) if rng.random() < 0.5 else 0.0
        p1 = p0 + np.array([0, -h, 0]) + radial * tilt * h
        p1[1] = max(p1[1], 0.0)
        line = _densify(np.stack([[0.0, 0.0], [np.linalg.norm(p1 - p0), 0.0]]), DENSE)
        e = (p1 - p0) / max(np.linalg.norm(p1 - p0), 1e-9)
        side = np.cross(e, np.array([0, 0, 1.0]))
        side /= max(np.linalg.norm(side), 1e-9)
        out.append(stroke(line, [], False, (p0, e, side), m, rng, max(h, 0.03), None, mouse=mouse))
    info["strokes"] = len(out)
    return out


def _roof(kind, rng, m: Motor, info):
    w = np.exp(rng.uniform(np.log(m.size[0]), np.log(m.size[1])))
    info["size"] = float(w)
    base = rng.uniform(0.05, 0.6)
    mouse = rng.random() < m.p_mouse
    frame = _vertical_frame(rng, m, base, info)

    def draw(v, closed=False, fr=frame, corners=None, smooth=False):
        sp = rng.uniform(*m.speed)
        if smooth:
            path, cs = np.asarray(v), []
        else:  # a stop at the apex (sharp), or a flowing apex rounded more the faster
            rnd = rng.uniform(*m.round_stop, max(len(v) - 2, 1)) if rng.random() < 0.5 else \
                rng.uniform(*m.round_flow, max(len(v) - 2, 1)) * 0.6 * sp / 3.0
            path, cs = polygon_path(np.asarray(v, float), False, m, rng, bow=rng.uniform(0, m.bow * 0.3), rounding=rnd)
        if rng.random() < 0.5:
            path, cs = path[::-1], [len(path) - 1 - c for c in cs]
        return stroke(path, cs, False, fr, m, rng, w, info, mouse=mouse, speed=sp)

    if kind in ("gable", "pyramid"):
        h = w * rng.uniform(0.2, 0.85)
        ax = w * rng.uniform(-0.15, 0.15)
        v = [[-w / 2, 0], [ax, h], [w / 2, 0]]
        out = [draw(v)]
        if kind == "pyramid":
            w2 = w * rng.uniform(0.7, 1.3)
            o, eu, ev = frame
            a = np.radians(90 + rng.uniform(-18, 18))
            eu2 = np.cos(a) * eu + np.sin(a) * np.cross(ev, eu)
            o2 = o + eu * ax
            out.append(draw([[-w2 / 2, 0], [0, h], [w2 / 2, 0]], fr=(o2, eu2, ev)))
            rng.shuffle(out)
    elif kind == "hip":
        ridge = w * rng.uniform(0.2, 0.7)
        h = w * rng.uniform(0.12, 0.5)
        off = (w - ridge) * rng.uniform(-0.15, 0.15)
        out = [draw([[-w / 2, 0], [-ridge / 2 + off, h], [ridge / 2 + off, h], [w / 2, 0]])]
    elif kind == "shed":
        sl = np.radians(rng.uniform(10, 45))
        out = [draw([[-w / 2 * np.cos(sl), 0], [w / 2 * np.cos(sl), w * np.sin(sl)]])]
    elif kind == "cone":
        h = w * rng.uniform(0.3, 1.0)
        out = [draw([[0, h], [-w / 2 * rng.uniform(0.85, 1.15), 0]]), draw([[0, h], [w / 2 * rng.uniform(0.85, 1.15), 0]])]
        rng.shuffle(out)
    else:  # dome
        a = w / 2
        b = a * rng.uniform(0.5, 1.3)
        t = np.linspace(0, np.pi, max(100, int(np.pi * a / DENSE)))
        r = 1 + rng.uniform(-m.wobble, m.wobble) * np.sin(2 * t + rng.uniform(0, 6.3))
        out = [draw(np.stack([a * r * np.cos(t), b * r * np.sin(t)], 1), smooth=True)]
    info["strokes"] = len(out)
    return out


def _stairs(rng, m: Motor, info):
    L = np.exp(rng.uniform(np.log(m.size[0]), np.log(m.size[1])))
    periods = float(rng.integers(2, 7)) if rng.random() < 0.6 else rng.uniform(2.0, 6.0)
    amp = L * rng.uniform(0.05, 0.5) / 2  # amplitude 5-50% of the length (peak to peak)
    ang = rng.uniform(*m.wave_angle)
    info["wave_angle"] = float(ang)
    info["size"] = float(L)
    mouse = rng.random() < m.p_mouse
    style = rng.random()
    sp = rng.uniform(*m.speed)
    if style < 0.5:  # zig-zag
        k = int(round(periods * 2))
        along = np.arange(k + 1) / k * L
        sway = np.where(np.arange(k + 1) % 2 == 0, -amp, amp)
        sway[0] *= rng.uniform(0, 1)
        sway[-1] *= rng.uniform(0, 1)
        rnd = rng.uniform(*m.round_flow, k - 1) * 0.8 * sp / 3.0
        path, corners = polygon_path(np.stack([along, sway], 1), False, m, rng, rounding=rnd)
    elif style < 0.85:  # sine
        t = np.linspace(0, 1, max(200, int(L * 3 / DENSE)))
        path = np.stack([t * L, amp * np.sin(2 * np.pi * periods * t + rng.choice([0, np.pi / 2]))], 1)
        corners = []
    else:  # a step profile (risers and treads), turned so that its axis is horizontal
        k = max(2, int(round(periods)))
        st = L / k / np.sqrt(2)
        v = [[0.0, 0.0]]
        for i in range(k):
            v += [[i * st, (i + 1) * st], [(i + 1) * st, (i + 1) * st]]
        v = np.asarray(v) @ np.array([[np.cos(np.pi / 4), -np.sin(np.pi / 4)], [np.sin(np.pi / 4), np.cos(np.pi / 4)]])
        path, corners = polygon_path(v, False, m, rng, rounding=rng.uniform(*m.round_stop, len(v) - 2))
    a = np.radians(ang)
    R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    path = path @ R.T
    if rng.random() < 0.5:
        path = path * np.array([-1.0, 1.0])  # rising to the left
    path = path - np.array([0.0, path[:, 1].min()])
    if rng.random() < 0.5:
        path, corners = path[::-1], [len(path) - 1 - c for c in corners]
    frame = _vertical_frame(rng, m, rng.uniform(0.0, 0.3), info)
    info["strokes"] = 1
    return [stroke(path, corners, False, frame, m, rng, L, info, mouse=mouse, speed=sp)]


MASSES = ("cuboid", "cylinder", "freeform")
ROOFS = ("gable", "hip", "shed", "pyramid", "cone", "dome")
TYPES = MASSES + ROOFS + ("stairs",)


def draw(name: str, rng: np.random.Generator, level: str = "train"):
    """Strokes (list of float32 (N, 3)) of built-in type `name` as a person draws it, and a dict
    of the phenomena used (for per-phenomenon evaluation)."""
    m = MOTOR[level]
    info: dict = {}
    if name in MASSES:
        out = _mass(name, rng, m, info)
    elif name in ROOFS:
        out = _roof(name, rng, m, info)
    elif name == "stairs":
        out = _stairs(rng, m, info)
    else:
        raise KeyError(name)
    out = [np.asarray(s, dtype=np.float32) for s in out if len(s) >= 2]
    miny = min(float(s[:, 1].min()) for s in out)
    if miny < 0:
        out = [s - np.array([0, miny, 0], np.float32) for s in out]
    order = rng.permutation(len(out))
    return [out[i] for i in order], info
