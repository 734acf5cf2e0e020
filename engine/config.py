"""Engine configuration: plain data, stored in every recording's header so a replay runs with the
settings the session was made with."""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Any


SNAP_DEFAULTS: dict[str, Any] = {"enabled": True, "support_fraction": 0.25, "facade_distance": 0.01,
                                  "facade_angle_deg": 12.0, "contact": 0.002}


@dataclass
class Config:
    tick_hz: float = 90.0  # fixed simulation step when frames carry no usable time delta
    drawing_hand: str = "right"
    model_scale: float = 100.0  # real metres per workspace metre (1:100)
    seed: int = 0
    live_recognition_every: int = 9  # frames between `recognized` updates while drawing (10 Hz)
    generation_worker: bool = True  # generate on a worker thread while frames go on
    # Results are applied exactly this many frames after Generate (100 ms at 90 Hz): live, the
    # worker has that long before the frame loop would wait for it; a replay (which runs far
    # faster than real time) waits instead, so blocks land on the same frame either way.
    generation_latency_frames: int = 9
    min_stroke_points: int = 5
    min_stroke_length: float = 0.01  # metres
    pinch: dict[str, Any] = field(default_factory=dict)  # pinch detector overrides
    pipeline: dict[str, Any] = field(default_factory=dict)  # stroke pipeline overrides
    # A system that raises is reported (Engine.errors, a message) and the frame goes on with the
    # next system; strict mode re-raises instead (for debugging and the engine's own tests).
    strict: bool = False
    recognition_threshold: float | None = None  # None: the calibrated one shipped with the model
    # Assembly (docs/assembly.md): a base within support_fraction × its height of the ground or a
    # block top rests there; a mass facade within facade_distance (m) and facade_angle_deg of a
    # neighbour's turns and moves flush; contact (m) is the touch tolerance for the hierarchy.
    snapping: dict[str, Any] = field(default_factory=dict)

    def snap(self, key: str):
        return {**SNAP_DEFAULTS, **(self.snapping or {})}[key]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any] | None) -> "Config":
        d = d or {}
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in known})
