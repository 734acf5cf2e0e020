"""The input benchmark runs quickly and meets its targets on its synthetic data."""
from __future__ import annotations

from buildingsketch.engine.bench import input as bench_input


def test_bench_input_quick():
    rows = bench_input.run(quick=True)
    assert all(set(r) == {"name", "value", "unit", "target"} for r in rows)
    assert all(isinstance(r["target"], str) and isinstance(r["value"], float) for r in rows)
    by = {r["name"]: r["value"] for r in rows}
    assert by["strokes detected / drawn"] == 1.0
    assert by["false splits per 100 strokes"] == 0 and by["false merges per 100 strokes"] == 0
    assert 0 < by["1€ filter added latency at 0.3 m/s"] <= 15
    assert by["jitter off-path, filtered"] < by["jitter off-path, raw"]
    assert by["input+pinch+capture per frame"] > 0
    assert by["rectangle corner error p90 (filter + pipeline)"] <= 4


def test_match_strokes_counts_splits_and_merges():
    drawn = [(0, 1), (2, 3), (4, 5)]
    m = bench_input.match_strokes([(0, 0.4), (0.6, 1), (2, 5)], drawn)
    assert m == {"splits": 1, "merges": 1, "missed": 0, "spurious": 0}
