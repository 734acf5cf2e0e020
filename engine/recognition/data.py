"""Data sources for training, calibration, tests and benchmarks.

Everything comes from the registered plug-ins' templates (`BlockType.template`, and
`BlockType.outline_template` for the outline segmenter), so a new block type brings its own data
and the built-ins are found the way third-party types are: through the entry-point group.
"""
from __future__ import annotations

import numpy as np

from buildingsketch.engine.plugin_api import BlockType, Registry, default_registry
from buildingsketch.engine.recognition import augment as aug


def builtin_registry() -> Registry:
    """The discovered block types (the built-ins and any installed plug-ins)."""
    return default_registry()


def builtin_names(reg: Registry | None = None) -> tuple[str, ...]:
    """Names of the types this package itself provides (its own entry points), sorted."""
    reg = builtin_registry() if reg is None else reg
    return tuple(sorted(t.name for t in reg if t.provider == "buildingsketch"))


def outline_types(reg: Registry | None = None) -> list[BlockType]:
    reg = builtin_registry() if reg is None else reg
    return [t for t in reg if t.outline_template is not None and t.segmentation_weight > 0]


def segmentation_sample(rng: np.random.Generator, level: str = "train", reg: Registry | None = None):
    """One labelled top outline: (points float32 (N,3), labels int8 (N,)), from the outline types
    in proportion to their `segmentation_weight` (built-ins: 70% freeform, 15% cuboid, 15%
    cylinder), augmented (without hooks)."""
    types = sorted(outline_types(reg), key=lambda t: -t.segmentation_weight)
    w = np.cumsum([t.segmentation_weight for t in types])
    r = rng.random() * w[-1]
    t = types[min(int(np.searchsorted(w, r, side="right")), len(types) - 1)]
    strokes, lab = t.outline_template(rng)
    return aug.augment_labeled(strokes[0], lab, rng, level)


def type_sample(t: BlockType, rng: np.random.Generator, level: str = "train"):
    return aug.augment(t.template(rng), rng, t.category, level)
