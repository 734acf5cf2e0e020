"""The per-engine session state: one `Session` component on one entity, read and written by the
systems (the ECS equivalent of Bevy's resources). Plain data only."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from buildingsketch.components import Appearance, Rejection
from buildingsketch.engine.input.frames import InputFrame

MODES = ("draw", "move")


@dataclass
class GenerateRequest:
    """One press of Generate on some strokes, produced by the recognition system."""

    entry: int  # 1-based count of Generate presses
    stroke_ids: tuple[int, ...]
    label: str | None
    confidence: float
    scores: dict[str, float]
    appearance: Appearance
    recognition_ms: float = 0.0
    frame: int = 0
    hint: str = ""  # the recognizer's one-line reason when unrecognized (what was missing)
    # strokes kept from an earlier rejected Generate that this request leaves out: set aside
    # (still shown, marked rejected) when it succeeds, so they cannot spoil later Generates
    set_aside: tuple[int, ...] = ()


@dataclass
class Session:
    frame: InputFrame | None = None
    frame_index: int = -1
    dt: float = 0.0
    mode: str = "draw"
    # presses of this frame, for the systems that act on them (set by the input system)
    press: str | None = None
    appearance: Appearance = field(default_factory=Appearance)
    # strokes drawn since the last Generate, in drawing order (entity ids)
    pending_strokes: list[int] = field(default_factory=list)
    active_stroke: int | None = None
    # finished strokes handed in whole (the `sketch` command, scripts): (points, times) pairs,
    # turned into Stroke entities by the capture system through the same pipeline
    injected: list[Any] = field(default_factory=list)
    stroke_counter: int = 0
    entry_counter: int = 0
    # queues between systems
    generate_requests: list[GenerateRequest] = field(default_factory=list)
    in_flight: list[Any] = field(default_factory=list)  # (request, future, submit_frame)
    # blocks in creation order (entity ids, alive or not); systems iterate this, not esper queries
    blocks: list[int] = field(default_factory=list)
    dirty_blocks: list[int] = field(default_factory=list)  # changed this frame: hierarchy/render
    redraw: list[int] = field(default_factory=list)  # moved while dragged: render only
    rejected: list[Rejection] = field(default_factory=list)
    # for the snapping system: blocks just generated, and released moves (root, poses before)
    snap_new: list[int] = field(default_factory=list)
    # Apply (appearance panel) or a scripted appearance action: (block, Appearance, entry)
    restyle_requests: list[Any] = field(default_factory=list)
    move_releases: list[Any] = field(default_factory=list)
    plugin_errors: list[str] = field(default_factory=list)  # generator bugs this session, one line each
    live_prediction: Any = None  # the last `recognized` Prediction while drawing
    messages: list[str] = field(default_factory=list)  # user-facing feedback, newest last
    pinch: dict[str, Any] = field(default_factory=dict)  # per-hand pinch detector state

    def say(self, msg: str) -> None:
        self.messages.append(msg)
        del self.messages[:-50]
