"""Schemas of every untrusted input file: sketch `.json`, hand-frame `.jsonl` lines, `.bsrec`
headers, frames and footers, `.bsscene` documents, and the engine config they carry.

Validation uses msgspec: types, ranges and sizes are declared once here, and a typed decode
never recurses deeper than the schema, so a file nested 200,000 levels deep fails at the first
level the schema does not expect instead of overflowing the stack. Readers turn the first error
into their own one-line "FILE: problem" message with `problem()`.

Frames are checked for types and sizes only: a tracker may record NaN joints or out-of-range
confidences, and the input system sanitizes those (as dropouts) the same way live and on replay.
"""
from __future__ import annotations

import math
from typing import Annotated, Any, Literal, Union

import msgspec
from msgspec import UNSET, Meta, Struct, UnsetType

from buildingsketch.engine.palette import WALL_LOOKS

# -- building blocks -----------------------------------------------------------------------------
BIG = 1e9  # any coordinate, time or setting beyond this is not data but an attack or a bug
Finite = Annotated[float, Meta(ge=-BIG, le=BIG)]  # NaN fails both bounds
Name = Annotated[str, Meta(max_length=128)]
Vec3 = tuple[Finite, Finite, Finite]
# sketch strokes and moves are in workspace metres (strokes are 5-60 cm across): beyond a
# kilometre the stroke pipeline would resample a single stroke into terabytes
Coord = Annotated[float, Meta(ge=-1_000.0, le=1_000.0)]
WorkspaceVec = tuple[Coord, Coord, Coord]
AnyVec3 = tuple[float, float, float]  # tracker data: NaN allowed (sanitized later)
Pose = tuple[float, float, float, float, float, float, float]
Count = Annotated[int, Meta(ge=0, le=1 << 40)]

# the appearance panel's choices: geometry/facade.py's WINDOWS (not imported: it pulls in the
# CSG stack; tests/test_hostile_files.py keeps the two equal) and the palette's wall looks
WINDOWS = Literal["rect", "arched", "ribbon", "none"]
WALLS = Literal[tuple(WALL_LOOKS)]
MAX_ENTRY_POINTS = 100_000  # what the recognizer takes in one Generate (recognition/features.py)
MAX_STROKES_PER_ENTRY = 1_000
MAX_ENTRIES = 10_000


def problem(e: Exception, prefix: str = "") -> str:
    """msgspec's "Expected `float`, got `str` - at `$.blocks[0].by[1]`" -> one line
    "blocks[0].by[1]: expected float, got str" (`prefix` names where the checked value sits)."""
    msg = str(e).replace("`", "").replace("\n", " ").strip()
    where = ""
    if " - at $" in msg:
        msg, where = msg.split(" - at $", 1)
        where = where.lstrip(".")
    elif " - at key in $" in msg:  # a map key of the wrong type
        msg, where = msg.split(" - at key in $", 1)
        where = (where.lstrip(".") + " (a key)").lstrip()
    if not msg:
        msg = "invalid"
    elif not msg[1:2].isupper():  # "Expected ..." -> "expected ...", but "JSON ..." stays
        msg = msg[:1].lower() + msg[1:]
    if prefix:
        where = f"{prefix}.{where}" if where and not where.startswith("[") else prefix + where
    out = f"{where}: {msg}" if where else msg
    return out if len(out) <= 300 else out[:297] + "..."  # a hostile key or value stays one short line


# -- appearance and config -----------------------------------------------------------------------
class AppearanceSchema(Struct, forbid_unknown_fields=True):
    """A full or partial appearance: only the keys given change (UNSET ones are left out)."""
    # the same range the appearance panel enforces (systems/input.py)
    floor_height: Annotated[float, Meta(ge=0.5, le=20.0)] | UnsetType = UNSET
    window: WINDOWS | UnsetType = UNSET
    wall: WALLS | UnsetType = UNSET


class FrameAppearance(Struct):
    """An appearance change inside a frame: typed, but the input system judges the values
    (and says "ignored ...") exactly as it does live."""
    floor_height: float | None = None
    window: Name | None = None
    wall: Name | None = None


Setting = Union[None, bool, int, float, Name,
                Annotated[list[Union[int, float, Name, Annotated[list[Union[int, float]], Meta(max_length=16)]]],
                          Meta(max_length=16)],
                Annotated[dict[Name, Union[None, bool, int, float, Name,
                                           Annotated[list[Union[int, float]], Meta(max_length=16)]]],
                          Meta(max_length=32)]]
Settings = Annotated[dict[Name, Setting], Meta(max_length=64)]


class ConfigSchema(Struct):
    """engine/config.py's Config as stored in recordings and scenes. Unknown keys are ignored
    (Config.from_dict drops them too), so newer files still load."""
    tick_hz: Annotated[float, Meta(ge=1.0, le=10_000.0)] = 90.0
    drawing_hand: Literal["left", "right"] = "right"
    model_scale: Annotated[float, Meta(gt=0.0, le=1e6)] = 100.0
    seed: Annotated[int, Meta(ge=0, le=(1 << 63) - 1)] = 0
    live_recognition_every: Annotated[int, Meta(ge=1, le=1_000_000)] = 9
    generation_worker: bool = True
    generation_latency_frames: Annotated[int, Meta(ge=0, le=10_000)] = 9
    min_stroke_points: Annotated[int, Meta(ge=0, le=1_000_000)] = 5
    min_stroke_length: Annotated[float, Meta(ge=0.0, le=1_000.0)] = 0.01
    pinch: Settings = {}
    pipeline: Settings = {}
    strict: bool = False
    recognition_threshold: Annotated[float, Meta(ge=0.0, le=1.0)] | None = None
    snapping: Settings = {}


def _kind(v: Any) -> str:
    if isinstance(v, bool):
        return "bool"
    if isinstance(v, (int, float)):
        return "number"
    if isinstance(v, (list, tuple)):
        return "list"
    if isinstance(v, dict):
        return "object"
    return type(v).__name__


def _check_settings(section: str, given: dict, defaults: dict) -> None:
    """A known setting must have the kind of its default (a number where the default is a
    number, ...); unknown ones are reported and ignored by the systems themselves."""
    for k, v in given.items():
        if k not in defaults or defaults[k] is None:
            continue
        want, got = _kind(defaults[k]), _kind(v)
        if want != got:
            raise msgspec.ValidationError(f"Expected {want}, got {got} - at `$.{section}.{k}`")
        if want == "number" and not math.isfinite(float(v)):
            raise msgspec.ValidationError(f"Expected a finite number - at `$.{section}.{k}`")
        if want == "list" and defaults[k]:
            kinds = {_kind(x) for x in defaults[k]}
            for j, x in enumerate(v):
                if _kind(x) not in kinds or _kind(x) == "number" and not math.isfinite(float(x)):
                    raise msgspec.ValidationError(f"Expected {' or '.join(sorted(kinds))} - at `$.{section}.{k}[{j}]`")


def validate_config(d: Any) -> dict[str, Any]:
    """A config dict from a file -> a dict Config.from_dict accepts, or msgspec.ValidationError.

    `strict` is forced off: it makes a raising system abort the run, which is for the engine's
    own tests, never something a file may switch on."""
    if d is None:
        d = {}
    cfg = msgspec.convert(d, ConfigSchema, strict=True)
    from buildingsketch.engine import config as config_module
    from buildingsketch.engine.input.pipeline import DEFAULTS as PIPELINE_DEFAULTS
    from buildingsketch.systems.capture import CAPTURE_DEFAULTS
    from buildingsketch.systems.pinch import DEFAULTS as PINCH_DEFAULTS

    _check_settings("pinch", cfg.pinch, PINCH_DEFAULTS)
    _check_settings("pipeline", cfg.pipeline, {**CAPTURE_DEFAULTS, **PIPELINE_DEFAULTS})
    _check_settings("snapping", cfg.snapping, getattr(config_module, "SNAP_DEFAULTS", {}))
    # settings whose size sets how much work one stroke is: a 1e-9 m resample spacing would turn
    # a 30 cm stroke into 3e8 points (values the pipeline refuses itself, <= 0, are its to report)
    for key, lo, hi in (("resample", 1e-4, 1.0), ("smooth_samples", 1, 64)):
        v = cfg.pipeline.get(key)
        if isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0 and not lo <= v <= hi:
            raise msgspec.ValidationError(f"Expected a number in [{lo}, {hi}] - at `$.pipeline.{key}`")
    # the dict as given (keys this schema does not know are Config.from_dict's to drop)
    return {**d, "strict": False}


# -- sketch files ----------------------------------------------------------------------------------
Stroke = Annotated[list[WorkspaceVec], Meta(min_length=1, max_length=MAX_ENTRY_POINTS)]
# a block that does not exist (yet) is the runner's per-entry rejection, not a file error
BlockNo = Annotated[int, Meta(ge=1, le=(1 << 31) - 1)]
# which optional fields each kind of entry needs (and may have); None: a strokes entry
_NEEDS: dict[str | None, tuple[str, ...]] = {
    None: ("strokes",), "move": ("block", "by"), "rotate": ("block", "yaw_deg"), "delete": ("block",),
    "undo": (), "redo": (), "appearance": ("block", "appearance")}
_MAY: dict[str | None, tuple[str, ...]] = {None: ("strokes", "appearance")}


class SketchEntry(Struct):
    """One entry of a sketch file's `blocks`: strokes (one Generate press) or an action.
    Unknown keys are ignored, as before actions existed."""
    action: Literal["move", "rotate", "delete", "undo", "redo", "appearance"] | None = None
    strokes: Annotated[list[Stroke], Meta(max_length=MAX_STROKES_PER_ENTRY)] | None = None
    appearance: AppearanceSchema | None = None
    block: BlockNo | None = None
    by: WorkspaceVec | None = None
    yaw_deg: Finite | None = None


class SketchDoc(Struct):
    blocks: Annotated[list[SketchEntry], Meta(max_length=MAX_ENTRIES)]


def sketch_entry_problem(i: int, e: SketchEntry) -> str | None:
    """What is wrong with entry i's combination of fields, or None."""
    needs = _NEEDS[e.action]
    may = set(_MAY.get(e.action, needs))
    if e.action is None:
        if not e.strokes:
            return f"blocks[{i}] needs a non-empty 'strokes' list (or an 'action')"
        n = sum(len(st) for st in e.strokes)
        if n > MAX_ENTRY_POINTS:
            return f"blocks[{i}] has {n} points in its strokes; one Generate takes at most {MAX_ENTRY_POINTS}"
    for k in needs:
        if getattr(e, k) is None:
            return f"blocks[{i}]: action '{e.action}' needs '{k}'"
    for k in ("strokes", "appearance", "block", "by", "yaw_deg"):
        if k not in may and getattr(e, k) is not None:
            what = f"action '{e.action}'" if e.action else "a strokes entry"
            return f"blocks[{i}]: '{k}' does not belong in {what}"
    return None


SKETCH_DECODER = msgspec.json.Decoder(SketchDoc)
NESTED = "nested too deeply"  # RecursionError: only ever from keys the schema does not know


# -- hand frames (.jsonl lines and .bsrec frames) ------------------------------------------------
class HandSchema(Struct):
    side: Name = "right"
    tracked: bool = True
    thumb_tip: AnyVec3 | None = None
    index_tip: AnyVec3 | None = None
    palm: AnyVec3 | None = None
    confidence: float = 1.0
    joints: Annotated[dict[Name, AnyVec3], Meta(max_length=64)] | None = None


class ControllerSchema(Struct):
    side: Name
    pose: Pose | None = None
    trigger: float | None = None
    buttons: Annotated[list[Name], Meta(max_length=32)] | None = None


class MouseSchema(Struct):
    type: Name
    x: float
    y: float
    button: Name | None = None


class FrameSchema(Struct):
    """Unknown keys are ignored: a newer engine may record more per frame."""
    t: Finite
    hands: Annotated[list[HandSchema], Meta(max_length=4)] | None = None
    press: Name | None = None  # the names are checked by InputFrame.from_record
    head: Pose | None = None
    controllers: Annotated[list[ControllerSchema], Meta(max_length=8)] | None = None
    mouse: Annotated[list[MouseSchema], Meta(max_length=1_000)] | None = None
    keys: Annotated[list[Name], Meta(max_length=256)] | None = None
    appearance: FrameAppearance | None = None
    target: Count | None = None  # the block an "apply" press restyles


def check_frame(d: Any) -> None:
    """Raise msgspec.ValidationError unless `d` is a well-typed frame record."""
    msgspec.convert(d, FrameSchema, strict=True)


# -- recordings ------------------------------------------------------------------------------------
class RecordingHeader(Struct):
    engine: Name | None = None
    plugins: Annotated[dict[Name, Name | None], Meta(max_length=10_000)] | None = None
    models: Annotated[dict[Name, Annotated[str, Meta(max_length=4096)]], Meta(max_length=1_000)] | None = None
    libraries: Annotated[dict[Name, Name | None], Meta(max_length=1_000)] | None = None
    config: dict[str, Any] | None = None  # checked by validate_config
    seed: int | None = None


class RecordingFooter(Struct):
    frames: Count | None = None
    digest: Annotated[str, Meta(max_length=256)] | None = None
    digest_exact: Annotated[str, Meta(max_length=256)] | None = None
    blocks: Count | None = None


# -- scenes ----------------------------------------------------------------------------------------
Dim = Annotated[int, Meta(ge=0, le=1 << 31)]
ArrayRec = tuple[Literal["<f4", "<f8", "<i4", "|u1", "<i8"], Annotated[list[Dim], Meta(max_length=4)], bytes]
Id = Annotated[int, Meta(ge=-(1 << 62), le=1 << 62)]


class SceneStroke(Struct):
    id: Id
    order: Annotated[int, Meta(ge=0, le=1 << 40)]
    state: Literal["done", "consumed", "deleted"]  # a "drawing" stroke has no samples to go on with
    hand: Literal["left", "right"]
    closed: bool
    points: ArrayRec
    raw: ArrayRec
    times: ArrayRec
    rejected: bool = False


class SceneOpening(Struct, forbid_unknown_fields=True):
    """A window or door cut into a block's wall, in facade coordinates (docs/openings.md)."""
    face: Annotated[int, Meta(ge=0, le=1 << 20)]
    kind: Literal["window", "door"]
    shape: Literal["rect", "triangle", "circle", "custom"]
    outline: Annotated[list[tuple[Annotated[float, Meta(ge=-1e3, le=1e3)], Annotated[float, Meta(ge=-1e3, le=1e3)]]],
                       Meta(min_length=3, max_length=4096)]
    source: Literal["sketch", "image"] = "sketch"
    entry: Annotated[int, Meta(ge=0, le=1 << 40)] = 0
    replaces: Annotated[list[tuple[Annotated[int, Meta(ge=0, le=1 << 20)], Literal["window", "door"]]],
                        Meta(max_length=4096)] = []


class SceneBlock(Struct):
    id: Id
    type: Name
    alive: bool
    params: dict[str, Any]
    vertices: ArrayRec
    faces: ArrayRec
    materials: ArrayRec
    footprint: ArrayRec
    base_y: Finite
    top_y: Finite
    confidence: Annotated[float, Meta(ge=0.0, le=1.0)]
    strokes: Annotated[list[Id], Meta(max_length=100_000)]
    appearance: AppearanceSchema
    timings_ms: dict[Name, float]
    translation: Vec3
    yaw: Finite
    parent: Id | None
    tree: Id
    entry: Annotated[int, Meta(ge=0, le=1 << 40)] = 0
    attached_to: Id | None = None
    openings: Annotated[list[SceneOpening], Meta(max_length=100_000)] = []  # absent before openings existed


class SceneRejection(Struct):
    entry: Annotated[int, Meta(ge=0, le=1 << 40)]
    reason: Annotated[str, Meta(max_length=10_000)]
    strokes: Annotated[list[Id], Meta(max_length=100_000)]
    kind: Literal["unrecognized", "rejected", "plugin_error", "action"] = "rejected"


class SceneDoc(Struct):
    format: str
    version: tuple[Annotated[int, Meta(ge=0, le=1 << 31)], Annotated[int, Meta(ge=0, le=1 << 31)]]
    config: dict[str, Any] | None = None  # checked by validate_config
    appearance: AppearanceSchema = msgspec.field(default_factory=AppearanceSchema)
    pending: Annotated[list[Id], Meta(max_length=1_000_000)] = []
    entry_counter: Annotated[int, Meta(ge=0, le=1 << 40)] = 0
    strokes: Annotated[list[SceneStroke], Meta(max_length=1_000_000)] = []
    blocks: Annotated[list[SceneBlock], Meta(max_length=1_000_000)] = []
    rejected: Annotated[list[SceneRejection], Meta(max_length=1_000_000)] = []
