"""Data sources for training, calibration, tests and benchmarks.

Everything comes from the registered plug-ins' templates (`BlockType.template`), so a new block
type brings its own data. `builtin_registry()` is the default registry when it has the built-ins;
if the built-in plug-ins cannot be imported (e.g. a generator module is broken or missing) it
falls back to their template modules alone, so recognition keeps working and can be trained.
"""
from __future__ import annotations

import importlib
import importlib.util
import sys
from pathlib import Path

import numpy as np

from buildingsketch.engine.plugin_api import BlockType, Registry, Rejected, default_registry
from buildingsketch.engine.recognition import augment as aug

BUILTINS = {
    "masses": ("mass", ("cuboid", "cylinder", "freeform")),
    "roofs": ("roof", ("gable", "hip", "shed", "pyramid", "cone", "dome")),
    "stairs": ("stairs", ("stairs",)),
}
BUILTIN_NAMES = tuple(sorted(n for _, names in BUILTINS.values() for n in names))


def _template_module(pkg: str):
    name = f"buildingsketch.plugins.{pkg}.templates"
    if name in sys.modules:
        return sys.modules[name]
    try:
        return importlib.import_module(name)
    except Exception:
        path = Path(__file__).resolve().parents[2] / "plugins" / pkg / "templates.py"
        spec = importlib.util.spec_from_file_location(f"_bs_templates_{pkg}", path)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod


def _no_generate(ctx):
    raise Rejected("generator not available")


def builtin_registry() -> Registry:
    reg = default_registry()
    if all(n in reg for n in BUILTIN_NAMES):
        return reg
    types = [t for t in reg]
    for pkg, (cat, names) in BUILTINS.items():
        mod = _template_module(pkg)
        for n in names:
            if n not in reg:
                types.append(BlockType(n, cat, getattr(mod, n), _no_generate, provider="buildingsketch",
                                       version="templates-only"))
    return Registry(types)


def segmentation_sample(rng: np.random.Generator, level: str = "train"):
    """One labelled top outline: (points float32 (N,3), labels int8 (N,)). 70% freeform, 15%
    cuboid, 15% cylinder outlines, augmented (without hooks)."""
    mod = _template_module("masses")
    r = rng.random()
    f = mod.freeform_with_labels if r < 0.7 else (mod.cuboid_with_labels if r < 0.85 else mod.cylinder_with_labels)
    strokes, lab = f(rng)
    return aug.augment_labeled(strokes[0], lab, rng, level)


def type_sample(t: BlockType, rng: np.random.Generator, level: str = "train"):
    return aug.augment(t.template(rng), rng, t.category, level)
