"""The block-type plug-in API: what a plug-in registers, how the engine discovers it.

A plug-in package declares an entry point in the group ``buildingsketch.blocks`` whose object is
either a BlockType, or a callable returning an iterable of BlockType. The built-in masses, roofs
and stairs use exactly this group (see pyproject.toml); nothing is registered any other way.

    [project.entry-points."buildingsketch.blocks"]
    bridge = "my_package:block_types"

A broken plug-in (import error, bad metadata, a template or generator that raises) is reported by
name as a PluginError and isolated; the engine keeps running with the others.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from buildingsketch.engine.mesh import Mesh

ENTRY_POINT_GROUP = "buildingsketch.blocks"
CATEGORIES = ("mass", "roof", "stairs", "other")
_NAME_RE = re.compile(r"^[a-z][a-z0-9_]{1,31}$")


class PluginError(Exception):
    """A plug-in could not be loaded or misbehaved. `plugin` names it."""

    def __init__(self, plugin: str, message: str):
        super().__init__(f"plug-in {plugin!r}: {message}")
        self.plugin = plugin
        self.message = message


class Rejected(Exception):
    """Raised by a generator when the strokes cannot make a valid block. The message is the
    one-line reason shown to the user and written to report.json; the strokes are kept."""


@dataclass(frozen=True)
class BlockInfo:
    """What a generator may know about a block already in the scene (read-only)."""

    id: int
    block_type: str
    category: str
    footprint: np.ndarray  # (K, 2) x,z counter-clockwise from above
    base_y: float
    top_y: float
    params: dict[str, Any]


@dataclass
class GenerateContext:
    """Everything a generator gets. Strokes are float32 (N, 3) arrays in drawing order."""

    strokes: list[np.ndarray]
    appearance: dict[str, Any]  # floor_height (m, real world), window, wall
    blocks: Sequence[BlockInfo] = ()
    model_scale: float = 100.0  # real metres per workspace metre (1:100)
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    # Freeform segmentation from the recognition subsystem: (N, 3) points -> per-point labels
    # 0 corner, 1 line, 2 curve. None when no segmenter is available.
    segment: Callable[[np.ndarray], np.ndarray] | None = None
    raw_strokes: list[np.ndarray] | None = None  # unfiltered points, same order


@dataclass
class Generated:
    """A generator's result. The mesh is in workspace coordinates (Y up)."""

    params: dict[str, Any]
    mesh: Mesh
    footprint: np.ndarray  # (K, 2) base outline (roofs: eave outline), CCW from above
    base_y: float
    top_y: float
    parent: int | None = None  # id of the block it rests on / is attached to


TemplateFn = Callable[[np.random.Generator], list[np.ndarray]]
GenerateFn = Callable[[GenerateContext], Generated]


@dataclass(frozen=True)
class BlockType:
    """One block type. `template(rng)` returns clean example strokes in the stroke language
    (a list of float32 (N, 3) arrays, workspace metres, about 90 Hz sampling), drawn with
    parameters chosen by `rng`: training data, docs and tests come from it. `generate(ctx)`
    returns a Generated or raises Rejected."""

    name: str
    category: str
    template: TemplateFn
    generate: GenerateFn
    fits_onto: tuple[str, ...] = ()  # block types it attaches to (e.g. roofs onto masses)
    description: str = ""
    # Optional, for outline types: rng -> (strokes, int8 labels per point of strokes[0]: 0 corner,
    # 1 line, 2 curve). Types that have one feed the outline segmenter's training and its figure,
    # drawn in proportion to `segmentation_weight`.
    outline_template: Callable | None = None
    segmentation_weight: float = 1.0
    # filled in by discovery:
    provider: str = ""
    version: str = ""

    def validate(self) -> None:
        if not isinstance(self.name, str) or not _NAME_RE.match(self.name):
            raise PluginError(str(self.name), "name must match [a-z][a-z0-9_]{1,31}")
        if self.category not in CATEGORIES:
            raise PluginError(self.name, f"category {self.category!r} is not one of {CATEGORIES}")
        if not callable(self.template) or not callable(self.generate):
            raise PluginError(self.name, "template and generate must be callable")


class Registry:
    """The block types an engine knows, in a stable order (by name)."""

    def __init__(self, types: Iterable[BlockType] = (), errors: Iterable[PluginError] = ()):
        self._types: dict[str, BlockType] = {}
        self.errors: list[PluginError] = list(errors)
        for t in types:
            self.add(t)

    def add(self, t: BlockType) -> None:
        try:
            t.validate()
        except PluginError as e:
            self.errors.append(e)
            return
        if t.name in self._types:
            self.errors.append(PluginError(t.name, f"duplicate block type (already from {self._types[t.name].provider})"))
            return
        self._types[t.name] = t
        self._types = dict(sorted(self._types.items()))

    def __contains__(self, name: str) -> bool:
        return name in self._types

    def __getitem__(self, name: str) -> BlockType:
        return self._types[name]

    def __iter__(self):
        return iter(self._types.values())

    def __len__(self) -> int:
        return len(self._types)

    @property
    def names(self) -> list[str]:
        return list(self._types)

    def versions(self) -> dict[str, str]:
        return {t.name: f"{t.provider} {t.version}".strip() for t in self}


def _types_from_object(obj: Any, ep_name: str) -> list[BlockType]:
    if isinstance(obj, BlockType):
        return [obj]
    if callable(obj):
        obj = obj()
    if isinstance(obj, BlockType):
        return [obj]
    try:
        items = list(obj)
    except TypeError:
        raise PluginError(ep_name, f"entry point gave {type(obj).__name__}, not BlockType(s)") from None
    for it in items:
        if not isinstance(it, BlockType):
            raise PluginError(ep_name, f"entry point gave {type(it).__name__}, not BlockType")
    return items


def discover(group: str = ENTRY_POINT_GROUP, entry_points=None) -> Registry:
    """Load every entry point of `group`. Errors are collected in `Registry.errors`, never raised."""
    eps = list(entry_points if entry_points is not None else metadata.entry_points(group=group))
    eps.sort(key=lambda e: (e.name, e.value))
    reg = Registry()
    for ep in eps:
        dist = getattr(ep, "dist", None)
        provider = dist.metadata["Name"] if dist is not None else ep.value.split(":")[0].split(".")[0]
        version = dist.version if dist is not None else ""
        try:
            obj = ep.load()
            types = _types_from_object(obj, ep.name)
        except PluginError as e:
            reg.errors.append(e)
            continue
        except Exception as e:  # an import error or anything a third party's code raises
            reg.errors.append(PluginError(ep.name, f"failed to load {ep.value}: {type(e).__name__}: {e}"))
            continue
        for t in types:
            reg.add(BlockType(**{**t.__dict__, "provider": provider, "version": version}))
    return reg


_default: Registry | None = None


def default_registry() -> Registry:
    """The registry of installed plug-ins, discovered once per process."""
    global _default
    if _default is None:
        _default = discover()
    return _default
