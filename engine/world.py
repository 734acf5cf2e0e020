"""The Engine: one esper world, the fixed system order, and the frame loop.

esper 3 keeps its world in module globals; every Engine gets a world of its own name and switches
to it (and back) around anything that touches esper, so engines in one process never share
entities. Time advances only with input frames.
"""
from __future__ import annotations

import contextlib
import hashlib
import itertools
import logging
import threading
from typing import Iterable, Iterator

import esper
import msgpack
import numpy as np

from buildingsketch.components import Hierarchy, Primitive, Stroke, Transform
from buildingsketch.engine.config import Config
from buildingsketch.engine.events import EventBus
from buildingsketch.engine.input.frames import InputFrame
from buildingsketch.engine.plugin_api import Registry, default_registry
from buildingsketch.engine.session import Session

log = logging.getLogger("buildingsketch")
_world_ids = itertools.count(1)
_esper_lock = threading.RLock()  # esper's globals are process-wide: one engine active at a time

# The declared system order (lower runs first). Every system is an esper.Processor.
SYSTEM_ORDER = (
    "input", "pinch", "capture", "recognition", "generation", "widgets", "snapping", "hierarchy", "render",
)


def _build_systems(engine: "Engine") -> list:
    from buildingsketch.systems.capture import CaptureSystem
    from buildingsketch.systems.generation import GenerationSystem
    from buildingsketch.systems.hierarchy import HierarchySystem
    from buildingsketch.systems.input import InputSystem
    from buildingsketch.systems.pinch import PinchSystem
    from buildingsketch.systems.recognition import RecognitionSystem
    from buildingsketch.systems.render import RenderSystem
    from buildingsketch.systems.snapping import SnappingSystem
    from buildingsketch.systems.widgets import WidgetSystem

    classes = {"input": InputSystem, "pinch": PinchSystem, "capture": CaptureSystem,
               "recognition": RecognitionSystem, "generation": GenerationSystem,
               "hierarchy": HierarchySystem, "widgets": WidgetSystem, "snapping": SnappingSystem,
               "render": RenderSystem}
    return [classes[name](engine) for name in SYSTEM_ORDER]


# The libraries whose versions shape results (meshes from manifold3d, scores from onnxruntime):
# recorded in each recording's header, so a replay with others says why its digest may differ.
RESULT_LIBRARIES = ("manifold3d", "numpy", "onnxruntime", "shapely", "scipy")


def library_versions() -> dict[str, str]:
    from importlib import metadata

    out = {}
    for name in RESULT_LIBRARIES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "none"
    return out


class Engine:
    """A running session. Feed it InputFrames with `step`; read blocks with `blocks()`."""

    def __init__(self, config: Config | None = None, registry: Registry | None = None,
                 recognizer=None, renderer=None):
        self.config = config or Config()
        self.registry = registry if registry is not None else default_registry()
        self.events = EventBus()
        self.world_name = f"buildingsketch-{next(_world_ids)}"
        self._recognizer = recognizer
        self.renderer = renderer  # set by apps that draw; the render system is a no-op without one
        self.recorder = None  # a RecordingWriter while recording
        self.rng = np.random.default_rng(self.config.seed)
        self.closed = False
        self.errors: list[str] = []  # systems that raised, one line each (newest last)
        from buildingsketch.engine.commands import CommandStack

        self.commands = CommandStack(self)
        with self.active():
            self.session_entity = esper.create_entity(Session())
            self.session: Session = esper.component_for_entity(self.session_entity, Session)
            # run by step() in this order (not esper.process(): one failing system must not
            # stop the others), so they are not also registered with esper
            self.systems = _build_systems(self)
        for err in self.registry.errors:
            self.session.say(str(err))

    # -- world context -----------------------------------------------------------------------
    @contextlib.contextmanager
    def active(self) -> Iterator[None]:
        """Switch esper to this engine's world for the duration of the block."""
        if self.closed:
            raise RuntimeError("engine is closed")
        with _esper_lock:
            previous = esper.current_world
            esper.switch_world(self.world_name)
            try:
                yield
            finally:
                esper.switch_world(previous)

    def close(self) -> None:
        if self.closed:
            return
        for s in self.systems:
            close = getattr(s, "close", None)
            if close:
                close()
        if self.recorder is not None:
            self.stop_recording()
        with _esper_lock:
            if esper.current_world == self.world_name:
                esper.switch_world("default")
            esper.delete_world(self.world_name)
        self.closed = True

    def __enter__(self) -> "Engine":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- recognizer (loaded lazily: tests that never recognize never load a model) -----------
    @property
    def recognizer(self):
        if self._recognizer is None:
            from buildingsketch.engine.recognition import Recognizer

            self._recognizer = Recognizer(self.registry, threads=1)
        return self._recognizer

    # -- frame loop --------------------------------------------------------------------------
    def step(self, frame: InputFrame) -> None:
        s = self.session
        dt = 1.0 / self.config.tick_hz
        if s.frame is not None:
            delta = frame.t - s.frame.t
            if delta <= 0:
                raise ValueError(f"frame time {frame.t} does not increase (previous {s.frame.t})")
            dt = delta
        s.frame, s.dt = frame, dt
        s.frame_index += 1
        if self.recorder is not None:
            self.recorder.write_frame(frame)
        with self.active():
            # esper.process(), but one failing system does not take the frame loop down
            esper.clear_dead_entities()
            for system in self.systems:
                try:
                    system.process(dt)
                except Exception as e:
                    if self.config.strict:
                        raise
                    msg = f"frame {s.frame_index}: system {system.name} failed: {type(e).__name__}: {e}"
                    log.exception(msg)
                    self.errors.append(msg)
                    del self.errors[:-100]
                    s.say(msg)

    def run(self, frames: Iterable[InputFrame]) -> None:
        for f in frames:
            self.step(f)
        self.finish()

    def finish(self) -> None:
        """Apply everything still in flight (end of a replay or a script)."""
        gen = self.systems[SYSTEM_ORDER.index("generation")]
        with self.active():
            self.systems[SYSTEM_ORDER.index("capture")].finish_open()
            gen.drain()
            for name in ("snapping", "hierarchy", "render"):
                self.systems[SYSTEM_ORDER.index(name)].process(0.0)

    # -- recording ---------------------------------------------------------------------------
    def start_recording(self, path) -> None:
        from buildingsketch.engine.io.recording import RecordingWriter

        self.recorder = RecordingWriter(path, self.recording_header())

    def stop_recording(self) -> None:
        if self.recorder is not None:
            self.finish()
            self.recorder.close(self.digest(), digest_exact=self.digest_exact(), blocks=len(self.blocks()))
            self.recorder = None

    def recording_header(self) -> dict:
        from buildingsketch import __version__

        try:
            models = self.recognizer.model_hashes()
        except Exception as e:  # no models: recorded as such; replay checks the same way
            models = {"error": f"{type(e).__name__}: {e}"}
        return {"engine": __version__, "plugins": self.registry.versions(), "models": models,
                "config": self.config.to_dict(), "seed": int(self.config.seed),
                "libraries": library_versions()}

    def reject(self, r, message: str) -> None:
        """A Generate, opening or scripted action refused: kept in the session's list, said to the
        user, and announced (`block_rejected`), the same way wherever it happens."""
        self.session.rejected.append(r)
        self.session.say(message)
        self.events.emit("block_rejected", r)

    # -- queries -----------------------------------------------------------------------------
    def component(self, entity: int, ctype):
        with self.active():
            return esper.component_for_entity(entity, ctype)

    def try_component(self, entity: int, ctype):
        with self.active():
            return esper.try_component(entity, ctype)

    def blocks(self, alive_only: bool = True) -> list[tuple[int, Primitive]]:
        """Blocks in creation order."""
        out = []
        with self.active():
            for e in self.session.blocks:
                p = esper.component_for_entity(e, Primitive)
                if p.alive or not alive_only:
                    out.append((e, p))
        return out

    def strokes(self, states: tuple[str, ...] = ("drawing", "done", "consumed")) -> list[tuple[int, Stroke]]:
        with self.active():
            items = [(e, s) for e, s in esper.get_component(Stroke) if s.state in states]
        return sorted(items, key=lambda es: es[1].order)

    def digest(self) -> str:
        """sha256 of what a user would call the same result (interfaces.md): block types, the
        entries that made them, stroke counts, hierarchy, triangle counts and material ids, and
        parameters, footprints and placements rounded to 1 mm. Blocks are named by creation
        order, not entity id. Reproducible across machines and instruction sets, where raw float
        bytes are not (the last bits of a boolean or a network output can differ)."""
        from buildingsketch.engine.digest import world_summary

        with self.active():
            summary = world_summary(self)
        return hashlib.sha256(msgpack.packb(summary)).hexdigest()

    def digest_exact(self) -> str:
        """sha256 over raw bytes of strokes, meshes and every field: for same-machine checks."""
        h = hashlib.sha256()
        for e, st in self.strokes(states=("done", "consumed", "drawing")):
            h.update(msgpack.packb([e, st.state, st.hand, st.order, st.closed]))
            h.update(st.points.tobytes())
        with self.active():
            for e in self.session.blocks:
                p = esper.component_for_entity(e, Primitive)
                hi = esper.component_for_entity(e, Hierarchy)
                tr = esper.component_for_entity(e, Transform)
                h.update(msgpack.packb([e, p.block_type, p.alive, p.params, float(p.base_y), float(p.top_y),
                                        list(p.stroke_ids), p.appearance.as_dict(), hi.parent,
                                        list(hi.children), hi.tree, [float(c) for c in tr.translation],
                                        float(tr.yaw)]))
                h.update(np.ascontiguousarray(p.footprint, dtype=np.float64).tobytes())
                p.mesh.digest_update(h)
            for r in self.session.rejected:
                h.update(msgpack.packb([r.entry, r.reason, list(r.stroke_ids)]))
        return h.hexdigest()
