"""Input benchmarks: pinch detection and stroke capture on realistic synthetic hand data.

Synthetic sessions (`noisy_session`) imitate a tracked hand: 1–2 mm tip jitter, uneven frame
timing (±30 % around 90 Hz, with occasional doubled frames), the pinch closing and opening over a
few frames, short tracking dropouts (22–90 ms) inside strokes, and stray NaN frames. Measured:
  * strokes detected / drawn, false splits and false merges per 100 strokes (targets 1.0 / 0 / 0);
  * the 1€ filter's added latency at a steady 0.3 m/s (ms) and its jitter reduction (mm RMS);
  * how far captured rectangles' corners land from the true ones (p90, mm);
  * the per-frame cost of the input, pinch and capture systems together (ms).
`run(quick)` returns `[{"name", "value", "unit", "target"}]`.
"""
from __future__ import annotations

import time

import numpy as np

from buildingsketch.engine.config import Config
from buildingsketch.engine.input.filters import filter_path
from buildingsketch.engine.input.frames import Hand, InputFrame


class _NullRecognizer:
    """No model: the live preview gets 'unrecognized' (the benchmark never presses Generate)."""

    segment = None

    def predict(self, strokes):
        from types import SimpleNamespace

        return SimpleNamespace(label=None, confidence=0.0, scores={})

    def model_hashes(self):
        return {}


def random_stroke(rng, kind: str | None = None) -> np.ndarray:
    """A clean polyline at arm's reach: rectangle, circle, Λ or a straight line."""
    kind = kind or rng.choice(["rect", "circle", "gable", "line"])
    c = np.array([rng.uniform(-0.2, 0.2), rng.uniform(0.1, 0.5), rng.uniform(-0.2, 0.2)])
    r = rng.uniform(0.04, 0.2)
    if kind == "rect":
        a = r * rng.uniform(0.4, 1.0)
        k = np.array([[-r, -a], [r, -a], [r, a], [-r, a], [-r, -a]])
        pts = np.array([c + [x, 0.0, z] for x, z in k])
    elif kind == "circle":
        u = np.linspace(0, 2 * np.pi, 64)
        pts = c + np.stack([r * np.cos(u), np.zeros_like(u), r * np.sin(u)], axis=1)
    elif kind == "gable":
        pts = np.array([c + [-r, 0, 0], c + [0, r * 0.8, 0], c + [r, 0, 0]])
    else:
        pts = np.array([c - [r, 0, 0], c + [r, 0, 0.3 * r]])
    return pts


def _dense(poly: np.ndarray, speed: float, times0: float, rng, hz: float, timing: float):
    """Sample a polyline at tracker frames moving at ~speed m/s (slower near corners)."""
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = s[-1]
    out_t, out_p, t, pos = [], [], times0, 0.0
    while True:
        out_t.append(t)
        out_p.append(np.array([np.interp(pos, s, poly[:, k]) for k in range(3)]))
        if pos >= total:
            break
        near = np.min(np.abs(s - pos)) if len(s) > 2 else total
        v = speed * (0.35 + 0.65 * min(1.0, near / 0.03))  # corner slowing
        dt = (1.0 / hz) * (1.0 + rng.uniform(-timing, timing))
        if rng.random() < 0.02:
            dt *= 2.0  # a late frame
        t += dt
        pos = min(total, pos + v * dt)
    return out_t, out_p


def noisy_session(strokes, rng, hz: float = 90.0, jitter: float = 0.001, timing: float = 0.3,
                  dropout_rate: float = 0.6, nan_rate: float = 0.01, side: str = "right", speed: float = 0.3,
                  t0: float = 0.0, start=(0.0, 0.3, 0.3)):
    """Frames for a hand drawing `strokes` (times after `t0`); returns (frames, spans) with each
    stroke's pinched time span (t_first, t_last) as drawn."""
    frames: list[InputFrame] = []
    spans: list[tuple[float, float]] = []
    t = float(t0)
    here = np.asarray(start, dtype=np.float64)

    def hand(p, gap):
        th = p - [gap / 2, 0, 0] + rng.normal(0, jitter, 3)
        ix = p + [gap / 2, 0, 0] + rng.normal(0, jitter, 3)
        palm = p + [0.0, 0.05, 0.06] + rng.normal(0, jitter, 3)
        return Hand(side=side, thumb_tip=tuple(th), index_tip=tuple(ix), palm=tuple(palm), confidence=0.95)

    def emit(p, gap, drop=False, nan=False):
        nonlocal t
        t += (1.0 / hz) * (1.0 + rng.uniform(-timing, timing))
        if drop:
            frames.append(InputFrame(t=round(t, 6)))
        elif nan:
            h = hand(p, gap)
            h.index_tip = (float("nan"), h.index_tip[1], h.index_tip[2])
            frames.append(InputFrame(t=round(t, 6), hands=[h]))
        else:
            frames.append(InputFrame(t=round(t, 6), hands=[hand(p, gap)]))

    for poly in strokes:
        poly = np.asarray(poly, dtype=np.float64)
        for a in np.linspace(0, 1, int(rng.integers(15, 30))):  # travel there, hand open
            emit(here + a * (poly[0] - here), 0.08)
        for g in np.linspace(0.07, 0.012, 5):  # close the pinch
            emit(poly[0], g)
        ts, ps = _dense(poly, speed * rng.uniform(0.7, 1.3), t, rng, hz, timing)
        # replace the sampler's times by emitted frames; inject dropouts and NaNs
        drop_at = int(rng.integers(5, max(6, len(ps) - 5))) if rng.random() < dropout_rate and len(ps) > 12 else -1
        drop_len = int(rng.integers(2, 8))  # 22-90 ms at 90 Hz
        first = None
        for i, p in enumerate(ps):
            drop = drop_at >= 0 and drop_at <= i < drop_at + drop_len
            nan = not drop and 0 < i < len(ps) - 1 and rng.random() < nan_rate
            emit(p, 0.012, drop=drop, nan=nan)
            if first is None:
                first = frames[-1].t
        spans.append((first, frames[-1].t))
        for g in np.linspace(0.02, 0.08, 5):  # open the pinch
            emit(ps[-1], g)
        here = ps[-1]
        for _ in range(int(rng.integers(5, 15))):
            emit(here, 0.08)
    return frames, spans


def match_strokes(captured: list[tuple[float, float]], drawn: list[tuple[float, float]]) -> dict:
    """Splits: drawn strokes overlapped by 2+ captured ones; merges: captured strokes overlapping
    2+ drawn ones; missed: drawn strokes overlapped by none."""
    def overlaps(a, b):
        return a[0] <= b[1] and b[0] <= a[1]

    per_drawn = [sum(overlaps(c, d) for c in captured) for d in drawn]
    per_capt = [sum(overlaps(c, d) for d in drawn) for c in captured]
    return {"splits": sum(n > 1 for n in per_drawn), "merges": sum(n > 1 for n in per_capt),
            "missed": sum(n == 0 for n in per_drawn), "spurious": sum(n == 0 for n in per_capt)}


def _engine(cfg: Config | None = None):
    from buildingsketch.engine.plugin_api import Registry
    from buildingsketch.engine.world import Engine

    return Engine(cfg or Config(generation_worker=False), registry=Registry([]), recognizer=_NullRecognizer())


def capture_run(frames, cfg: Config | None = None, timed: bool = False):
    """Run frames through an engine; (captured spans, ms per frame for input+pinch+capture)."""
    eng = _engine(cfg)
    spent = [0.0]
    if timed:
        for sysm in eng.systems[:3]:
            inner = sysm.process

            def wrapped(dt, inner=inner):
                t0 = time.perf_counter()
                inner(dt)
                spent[0] += time.perf_counter() - t0

            sysm.process = wrapped
    try:
        for f in frames:
            eng.step(f)
        spans = [(float(st.times[0]), float(st.times[-1])) for _, st in eng.strokes(states=("done",))]
    finally:
        eng.close()
    return spans, spent[0] * 1000.0 / max(len(frames), 1)


def filter_latency(speed: float = 0.3, hz: float = 90.0, params: dict | None = None) -> float:
    """Steady-state lag (ms) of the pinch filter on a straight line at `speed` m/s."""
    from buildingsketch.systems.pinch import DEFAULTS

    p = params or {"min_cutoff": DEFAULTS["filter_min_cutoff"], "beta": DEFAULTS["filter_beta"],
                   "d_cutoff": DEFAULTS["filter_d_cutoff"]}
    t = np.arange(int(hz * 1.5)) / hz
    x = np.stack([speed * t, np.zeros_like(t), np.zeros_like(t)], axis=1)
    y = filter_path(t, x, **p)
    tail = slice(len(t) // 2, None)
    return float(np.mean(x[tail, 0] - y[tail, 0]) / speed * 1000.0)


def filter_jitter(jitter: float = 0.001, hz: float = 90.0, speed: float = 0.2, seed: int = 0,
                  params: dict | None = None) -> tuple[float, float]:
    """RMS distance (mm) to the true line, raw vs filtered, lag removed (shape noise only)."""
    from buildingsketch.systems.pinch import DEFAULTS

    p = params or {"min_cutoff": DEFAULTS["filter_min_cutoff"], "beta": DEFAULTS["filter_beta"],
                   "d_cutoff": DEFAULTS["filter_d_cutoff"]}
    rng = np.random.default_rng(seed)
    t = np.arange(int(hz * 2)) / hz
    true = np.stack([speed * t, np.zeros_like(t), np.zeros_like(t)], axis=1)
    raw = true + rng.normal(0, jitter, true.shape)
    filt = filter_path(t, raw, **p)

    def off_line(a):  # perpendicular error (along-line lag is latency, measured separately)
        return float(np.sqrt(np.mean(a[len(a) // 4:, 1:] ** 2)) * 1000.0)

    return off_line(raw), off_line(filt)


def corner_error(n: int = 30, seed: int = 3) -> float:
    """p90 distance (mm) from a drawn rectangle's true corners to the captured Stroke.points:
    how faithful filter + default pipeline keep corners (1 mm jitter, no dropouts)."""
    rng = np.random.default_rng(seed)
    errs = []
    for _ in range(n):
        poly = random_stroke(rng, "rect")
        frames, _ = noisy_session([poly], rng, dropout_rate=0.0, nan_rate=0.0)
        eng = _engine()
        try:
            for f in frames:
                eng.step(f)
            for _, st in eng.strokes(states=("done",)):
                errs += [float(np.min(np.linalg.norm(st.points - c, axis=1))) for c in poly[1:-1]]
        finally:
            eng.close()
    return float(np.percentile(errs, 90) * 1000.0) if errs else float("nan")


def run(quick: bool = False) -> list[dict]:
    rng = np.random.default_rng(1234)
    n = 20 if quick else 100
    strokes = [random_stroke(rng) for _ in range(n)]
    frames, drawn = noisy_session(strokes, rng)
    captured, ms = capture_run(frames, timed=True)
    m = match_strokes(captured, drawn)
    per100 = 100.0 / n
    raw_mm, filt_mm = filter_jitter()
    def row(name, value, unit, target=""):
        return {"name": name, "value": round(float(value), 4), "unit": unit, "target": target}

    return [
        row("strokes detected / drawn", len(captured) / n, "ratio", "1.0"),
        row("false splits per 100 strokes", m["splits"] * per100, "/100", "0"),
        row("false merges per 100 strokes", m["merges"] * per100, "/100", "0"),
        row("missed strokes per 100", m["missed"] * per100, "/100", "0"),
        row("1€ filter added latency at 0.3 m/s", filter_latency(), "ms", "<= 15"),
        row("jitter off-path, raw", raw_mm, "mm RMS", "info (1 mm per axis)"),
        row("jitter off-path, filtered", filt_mm, "mm RMS", "< raw"),
        row("rectangle corner error p90 (filter + pipeline)", corner_error(8 if quick else 30), "mm", "<= 4"),
        row("input+pinch+capture per frame", ms, "ms", "< 1"),
        row(f"frames simulated ({n} strokes)", len(frames), "frames", "info"),
    ]


def main(quick: bool = False) -> int:  # pragma: no cover - convenience
    for r in run(quick):
        print(f"{r['name']:48s} {r['value']:>10.4g} {r['unit']:8s} target {r['target']}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    main()
