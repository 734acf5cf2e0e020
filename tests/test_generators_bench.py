"""The generation benchmark module's contract (engine/bench/generation.py)."""
from __future__ import annotations

import math

from buildingsketch.engine.bench import generation as bench_generation


def test_bench_generation_quick_contract():
    rows = bench_generation.run(quick=True)
    names = [r["name"] for r in rows]
    assert len(names) == len(set(names))
    for r in rows:
        assert set(r) == {"name", "value", "unit", "target"}
        assert isinstance(r["name"], str) and isinstance(r["unit"], str) and isinstance(r["target"], str)
        assert isinstance(r["value"], float) and math.isfinite(r["value"])
    by = {r["name"]: r["value"] for r in rows}
    assert by["generation.footprint_iou_median"] >= 0.95
    assert by["generation.height_error_median"] <= 5.0
    assert any(n.startswith("generation.mass_10floors_") for n in names)
    # the facade grammar's rows: many facades, triangles per ms of the detailed facades, and
    # every benchmarked mass a closed 2-manifold
    assert sum(n.startswith("generation.facade_crenellated") for n in names) == 2
    tpm = [r for r in rows if r["name"].startswith("generation.tris_per_ms.")]
    assert len(tpm) == 5 and all(r["value"] > 0 and r["target"] == ">= 400" for r in tpm)
    assert by["generation.meshes_not_closed_manifold"] == 0.0
