"""The live preview: a faded copy of the block the strokes being drawn look like (issue 11).

While there is ink waiting for Generate (the open stroke and the pending ones),
`BlockPreview.update(engine)` has a block type's plug-in generate the block from the ink on a
worker thread of its own, and the renderer draws the newest result faded and translucent, with
its label and confidence as text above it (engine/render/renderer.py; the text is
engine/render/guides.py `text_rows`). Which type: while a stroke is open, the session's live
prediction (`session.live_prediction`, what the status line shows); once every stroke is
finished, the preview recognizes them itself on the worker, as Generate will (the live
prediction was made mid-stroke), and `prediction` holds that for the status line.

Display only. The preview reads the world and writes nothing back to it: no entity, no
component, no command, no message, no event, and its generator gets a random generator of its
own, never the engine's. It runs only where a renderer is attached (the render system calls
`update`), so a headless replay never makes one, and the digest and the recording are the same
with or without it.

Cheap on the frame loop: `update` compares a key (label, strokes and their sample counts,
appearance) with the last one it generated for and at most starts a job; it never waits. A job
is started only when none is running and, while the pen moves, `interval` seconds after the
last one began (so a generator is not run 60 times a second mid-stroke). Mid-stroke the block is
generated without windows (the massing: about a twentieth of the generator's time, which on the
worker still competes with the frame loop for the interpreter), once every stroke is finished
with the session's appearance, as Generate will make it. What `update` costs the frame loop is
kept in `update_ms`.
"""
from __future__ import annotations

import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, replace

import numpy as np

PREVIEW_ALPHA = 0.42  # how opaque the faded block is
PREVIEW_FADE = 0.45  # how far its colours are mixed towards white


@dataclass(frozen=True)
class Shown:
    """The preview on show: the generated block and what it was recognized as."""

    mesh: object  # engine.mesh.Mesh, workspace coordinates
    wall: str
    label: str
    confidence: float
    version: int  # bumped per new result: the renderer re-uploads when it changes

    @property
    def text(self) -> str:
        return f"{self.label} {self.confidence:.2f}"

    def anchor(self) -> np.ndarray:
        """Where the label goes: above the middle of the block's top."""
        lo, hi = self.mesh.bbox()
        return np.array([(lo[0] + hi[0]) / 2.0, hi[1] + 0.02, (lo[2] + hi[2]) / 2.0])


def _ink(engine) -> list[tuple[int, object]]:
    """The ink waiting for Generate, [(id, Stroke)]: pending strokes (less those a Generate press
    is already turning into a block) and the open one once it has two samples."""
    from buildingsketch.components import Stroke

    s = engine.session
    busy = {e for r in s.generate_requests for e in r.stroke_ids}  # pressed Generate: on their way
    busy.update(e for job in s.in_flight for e in job[0].stroke_ids)
    ids = [e for e in s.pending_strokes if e not in busy]
    if s.active_stroke is not None:
        ids.append(s.active_stroke)
    out = []
    for e in ids:
        st = engine.try_component(e, Stroke)
        if st is not None and (st.state == "done" or (st.state == "drawing" and len(st.samples) >= 2)):
            out.append((e, st))
    return out


def _arrays(st) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(points, raw, times or None) copied off a stroke: the open one's samples (the worker runs
    them through the stroke pipeline), a finished one's processed points."""
    if st.state == "drawing":
        return (np.array([x[1] for x in st.samples], dtype=np.float64).reshape(-1, 3),
                np.array([x[2] for x in st.samples], dtype=np.float32).reshape(-1, 3),
                np.array([x[0] for x in st.samples], dtype=np.float64))
    return st.points.copy(), st.raw.copy(), None


class BlockPreview:
    """Generates and holds the live preview (see the module docstring)."""

    def __init__(self, interval: float = 0.25, worker: bool = True):
        self.interval = float(interval)
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="preview") if worker else None
        self._job: tuple[tuple, Future] | None = None
        self._last_key: tuple | None = None
        self._last_start = -1e9
        self._version = 0
        self.shown: Shown | None = None
        # the finished ink's own recognition, (label, confidence): while no stroke is open the
        # session's live prediction is the one made mid-stroke, so the preview recognizes the
        # finished strokes itself (as Generate will) and the status line shows this instead
        self.prediction: tuple[str | None, float] | None = None
        self.update_ms = 0.0  # the last update's cost on the frame loop
        self.jobs = 0  # jobs started (tests)
        self.last_job_ms = 0.0  # the last job's own time (on the worker)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    # -- the frame loop's part --------------------------------------------------------------------
    def update(self, engine) -> None:
        t0 = time.perf_counter()
        try:
            self._update(engine)
        finally:
            self.update_ms = (time.perf_counter() - t0) * 1000.0

    def _update(self, engine) -> None:
        s = engine.session
        if self._job is not None and self._job[1].done():
            self._take(*self._job)
            self._job = None
        drawing = s.active_stroke is not None
        ink = _ink(engine)
        if not ink:  # no ink waiting for Generate (none, or it is being generated)
            self.shown = self.prediction = self._last_key = None
            return
        if drawing:  # the live prediction the status line shows
            self.prediction = None
            pred = s.live_prediction
            label, conf = getattr(pred, "label", None), float(getattr(pred, "confidence", 0.0))
            if label is None or label not in engine.registry:
                self.shown = None
                return
            if self.shown is not None and self.shown.label != label:
                self.shown = None  # another type now: the old block is not what the ink means
            elif self.shown is not None and self.shown.confidence != conf:
                self.shown = replace(self.shown, confidence=conf)  # the text follows the prediction
        else:
            label, conf = None, 0.0  # the job recognizes the finished strokes
        app = s.appearance.as_dict()
        key = (label, tuple(e for e, _ in ink), tuple(len(st.samples) if st.state == "drawing" else len(st.points) for _, st in ink),
               tuple(sorted(app.items())))
        now = time.monotonic()
        if self._job is not None or key == self._last_key or (drawing and now - self._last_start < self.interval):
            return
        self._last_key, self._last_start = key, now
        # mid-stroke the massing alone (no windows: a twentieth of the generator's time, and
        # regenerated a few times a second); once the strokes are finished, the block as it will be
        self._submit(engine, key, label, conf, [_arrays(st) for _, st in ink],
                     {**app, "window": "none"} if drawing else app)

    def _submit(self, engine, key, label, conf, strokes, app) -> None:
        from buildingsketch.engine.plugin_api import GenerateContext
        from buildingsketch.engine.validity import checked_generated

        gen = next((x for x in engine.systems if x.name == "generation"), None)
        cap = next((x for x in engine.systems if x.name == "capture"), None)
        blocks = tuple(gen.block_infos()) if gen is not None else ()
        pipeline = getattr(cap, "pipeline", None)
        cfg, registry = engine.config, engine.registry
        recognizer = engine.recognizer if label is None else None
        segment = getattr(engine._recognizer, "segment", None)

        def job():
            t0 = time.perf_counter()
            lab, cf = label, conf
            if recognizer is not None:  # the finished strokes, as Generate will recognize them
                try:
                    pred = recognizer.predict([raw for _, raw, _ in strokes])
                    lab, cf = pred.label, float(pred.confidence)
                except Exception:
                    lab, cf = None, 0.0
            if lab is None or lab not in registry:
                return "unrecognized", None, (time.perf_counter() - t0) * 1000.0, lab, cf, ""
            pts, raws = [], []
            for p, raw, times in strokes:
                if times is not None and pipeline is not None:  # the open stroke, as it will be
                    p = pipeline(p, times)[0]
                pts.append(np.asarray(p, dtype=np.float32).reshape(-1, 3))
                raws.append(raw)
            ctx = GenerateContext(strokes=pts, raw_strokes=raws, appearance=dict(app), blocks=blocks,
                                  model_scale=cfg.model_scale, rng=np.random.default_rng([cfg.seed, 0x9E37]),
                                  segment=segment)
            bt = registry[lab]
            try:  # quietly: the ink is often unfinished, and Generate reports a plug-in's errors
                out, status = checked_generated(bt.name, bt.generate(ctx)), "ok"
            except Exception as e:
                out, status = e, "rejected"
            return status, out, (time.perf_counter() - t0) * 1000.0, lab, cf, app.get("wall", "brick")

        self.jobs += 1
        if self._pool is None:
            fut: Future = Future()
            fut.set_result(job())
        else:
            fut = self._pool.submit(job)
        self._job = (key, fut)

    def _take(self, key, fut: Future) -> None:
        try:
            status, out, ms, label, conf, wall = fut.result()
        except Exception:  # a preview never breaks the frame loop
            return
        self.last_job_ms = ms
        final = key[0] is None  # the finished strokes' own recognition
        if final:
            self.prediction = (label, conf)
        if status == "ok":
            self._version += 1
            self.shown = Shown(out.mesh, wall, label, conf, self._version)
        elif final:
            self.shown = None  # what Generate would make now: nothing
        # mid-stroke, a rejection keeps what is shown: the ink may just be unfinished
