"""Recognition system: what do the strokes mean?

While the user draws, it recognizes the pending strokes plus the open one every
`live_recognition_every` frames and emits `recognized`, so the user sees the type before pressing
Generate. On Generate it recognizes the strokes drawn since the last Generate and queues a
GenerateRequest for the generation system. It reads the strokes' raw samples: the recognizer
was trained on tracker-rate samples (slow at corners), not on the pipeline's resampled points.
An unrecognized result still becomes a request (with label None): the generation system reports
it and keeps the strokes, marked rejected.

No cascade after a rejection: strokes kept from a rejected Generate are tried once more together
with the new ones (the user may have added what was missing). If that whole set is
unrecognized, the new strokes are recognized on their own; when they make a block, the old
rejected strokes are set aside (still visible, marked; a scribble deletes them) instead of being
mixed into every later Generate.

Closed loops drawn on an existing mass's wall are not recognized at all: they become one
OpeningRequest (systems/openings.py) that the generation system cuts into that wall. While a
stroke is drawn on a wall, the live prediction says so (label "opening").
"""
from __future__ import annotations

import time

import esper
import numpy as np

from buildingsketch.components import Appearance, Stroke
from buildingsketch.engine.placement import PlacedCache
from buildingsketch.engine.recognition.runtime import Prediction
from buildingsketch.engine.session import GenerateRequest
from buildingsketch.systems import System
from buildingsketch.systems.openings import OpeningRequest, facade_loops, wall_under


class RecognitionSystem(System):
    name = "recognition"

    def __init__(self, engine):
        super().__init__(engine)
        self._since_live = 0
        self._placed = PlacedCache()  # blocks' placed boxes, for finding the wall a loop is on

    def _predict(self, strokes: list[np.ndarray]):
        return self.engine.recognizer.predict(strokes)

    def process(self, dt: float) -> None:
        s = self.session
        if s.press == "generate":
            self._generate()
            return
        if s.active_stroke is None:
            self._since_live = 0
            return
        self._since_live += 1
        if self._since_live < self.engine.config.live_recognition_every:
            return
        self._since_live = 0
        strokes = [esper.component_for_entity(e, Stroke).raw for e in s.pending_strokes]
        samples = esper.component_for_entity(s.active_stroke, Stroke).samples
        open_pts = np.array([x[2] for x in samples], dtype=np.float32)
        if len(open_pts) < 5:
            return
        on_wall = wall_under(self.engine, np.array([x[1] for x in samples]), self._placed)
        if on_wall is not None:  # drawing on a facade: Generate will cut an opening there
            pred = Prediction("opening", 1.0, {}, f"an opening in block {on_wall[0]}'s facade {on_wall[1]['face']}")
        else:
            try:
                pred = self._predict(strokes + [open_pts])
            except Exception as e:  # never break the frame loop for a live preview
                s.say(f"live recognition unavailable: {type(e).__name__}: {e}")
                return
        s.live_prediction = pred
        self.engine.events.emit("recognized", pred)

    def _generate(self) -> None:
        s = self.session
        if not s.pending_strokes:
            s.say("generate: no strokes drawn since the last Generate")
            return
        s.entry_counter += 1
        ids = tuple(s.pending_strokes)
        # loops drawn on a facade are openings, not blocks (docs/openings.md): the generation
        # system cuts them; whatever else was drawn is recognized as before
        loops, rest = facade_loops(self.engine, ids, self._placed)
        if loops:
            s.generate_requests.append(OpeningRequest(
                entry=s.entry_counter, stroke_ids=tuple(lp[0] for lp in loops), label=None, confidence=1.0,
                scores={}, appearance=Appearance(**s.appearance.as_dict()), frame=s.frame_index, loops=tuple(loops)))
            if not rest:
                return
            ids = tuple(rest)
        comps = {e: esper.component_for_entity(e, Stroke) for e in ids}
        fresh = tuple(e for e in ids if not comps[e].rejected)
        t0 = time.perf_counter()
        label, conf, scores, hint = self._recognize([comps[e].raw for e in ids])
        set_aside: tuple[int, ...] = ()
        if label is None and fresh and len(fresh) < len(ids) and "error" not in scores:
            label2, conf2, scores2, hint2 = self._recognize([comps[e].raw for e in fresh])
            if label2 is not None:  # the new strokes make a block on their own
                set_aside = tuple(e for e in ids if e not in fresh)
                ids, label, conf, scores, hint = fresh, label2, conf2, scores2, hint2
            else:  # report what the new strokes alone look like, and reject those
                ids, scores, hint = fresh, scores2, hint2
        ms = (time.perf_counter() - t0) * 1000.0
        s.generate_requests.append(GenerateRequest(
            entry=s.entry_counter, stroke_ids=ids, label=label, confidence=conf, scores=scores,
            appearance=Appearance(**s.appearance.as_dict()), recognition_ms=ms, frame=s.frame_index,
            hint=hint, set_aside=set_aside))

    def _recognize(self, strokes: list[np.ndarray]) -> tuple[str | None, float, dict, str]:
        try:
            pred = self._predict(strokes)
            return pred.label, float(pred.confidence), dict(pred.scores), str(getattr(pred, "reason", "") or "")
        except Exception as e:
            return None, 0.0, {"error": f"recognizer unavailable: {type(e).__name__}: {e}"}, ""
