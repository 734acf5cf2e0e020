"""What a generator returns is checked before it enters the world, for built-in and third-party
plug-ins alike: a result that fails is the plug-in's error (`PluginError`), never the user's.

- `params` become plain data (numpy scalars and arrays are converted; anything else is refused),
  because they are saved, digested and written to report.json;
- the mesh: face indices in range, a known material id per face, finite vertices, and a solid
  that manifold3d accepts as manifold (every edge shared by exactly two faces, wound
  consistently) with positive volume (not inside out).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from buildingsketch.engine.geometry import csg
from buildingsketch.engine.mesh import MATERIALS, Mesh
from buildingsketch.engine.plugin_api import Generated, PluginError

MAX_PARAMS_DEPTH = 16
MAX_PARAMS_ITEMS = 100_000


class _NotPlain(ValueError):
    pass


def plain_data(obj: Any, _depth: int = 0, _count: list | None = None) -> Any:
    """A copy of `obj` made of dict (str keys), list, str, int, float, bool and None only."""
    count = _count if _count is not None else [0]
    count[0] += 1
    if _depth > MAX_PARAMS_DEPTH or count[0] > MAX_PARAMS_ITEMS:
        raise _NotPlain("params are nested too deep or too large")
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        if not -(1 << 63) <= int(obj) < (1 << 63):  # msgpack (recordings, scenes) holds 64-bit ints
            raise _NotPlain(f"params hold an integer beyond 64 bits ({int(obj)})")
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        if not math.isfinite(v):
            raise _NotPlain(f"params hold a non-finite number ({v})")
        return v
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind not in "biuf":
            raise _NotPlain(f"params hold an array of {obj.dtype}")
        return plain_data(obj.tolist(), _depth + 1, count)
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            if not isinstance(k, str):
                raise _NotPlain(f"params key {k!r} is not a string")
            out[k] = plain_data(v, _depth + 1, count)
        return out
    if isinstance(obj, (list, tuple)):
        return [plain_data(v, _depth + 1, count) for v in obj]
    raise _NotPlain(f"params hold a {type(obj).__name__}, not plain data")


def mesh_problem(mesh: Mesh) -> str | None:
    """None for a valid closed solid; otherwise one line saying what is wrong."""
    v, f, m = mesh.vertices, mesh.faces, mesh.materials
    if len(f) == 0:
        return "mesh is empty"
    if not np.isfinite(v).all():
        return "mesh has non-finite vertices"
    if f.min() < 0 or f.max() >= len(v):
        return f"face indices out of range (0..{len(v) - 1})"
    if int(m.max()) >= len(MATERIALS):
        return f"unknown material id {int(m.max())} (known: 0..{len(MATERIALS) - 1})"
    try:
        man = csg.solid(v, f)
    except csg.CSGError as e:
        return f"mesh is not a closed, consistently wound solid (manifold3d: {e})"
    if man.volume() <= 0:
        return "mesh is inside out or flat (non-positive volume)"
    return None


def checked_generated(plugin: str, out: Any) -> Generated:
    """`out` if it is a valid Generated (with params made plain), else PluginError naming `plugin`."""
    if not isinstance(out, Generated) or not isinstance(out.mesh, Mesh):
        raise PluginError(plugin, f"generator returned {type(out).__name__}, not Generated with a Mesh")
    problem = mesh_problem(out.mesh)
    if problem is not None:
        raise PluginError(plugin, f"generator returned an invalid mesh: {problem}")
    try:
        params = plain_data(out.params if out.params is not None else {})
    except _NotPlain as e:
        raise PluginError(plugin, f"generator returned bad params: {e}") from None
    if not isinstance(params, dict):
        raise PluginError(plugin, f"params must be a dict, not {type(out.params).__name__}")
    try:
        fp = np.asarray(out.footprint, dtype=np.float64).reshape(-1, 2)
        base, top = float(out.base_y), float(out.top_y)
    except (TypeError, ValueError):
        raise PluginError(plugin, "footprint must be (K, 2) numbers and base_y/top_y numbers") from None
    if len(fp) < 3 or not np.isfinite(fp).all() or not (math.isfinite(base) and math.isfinite(top)):
        raise PluginError(plugin, "footprint needs 3+ finite points and base_y/top_y must be finite")
    if out.parent is not None and not isinstance(out.parent, (int, np.integer)):
        raise PluginError(plugin, f"parent must be a block id or None, not {type(out.parent).__name__}")
    return Generated(params, out.mesh, fp, base, top, None if out.parent is None else int(out.parent))
