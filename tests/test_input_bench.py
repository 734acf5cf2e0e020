"""The input benchmark runs quickly and meets its targets on its synthetic data."""
from __future__ import annotations

from buildingsketch.engine import bench_input


def test_bench_input_quick():
    rows = bench_input.run(quick=True)
    assert all(set(r) == {"name", "value", "unit", "target"} for r in rows)
    by = {r["name"]: r["value"] for r in rows}
    assert by["input.strokes_detected_ratio"] == 1.0
    assert by["input.false_splits_per_100"] == 0 and by["input.false_merges_per_100"] == 0
    assert 0 < by["input.filter_latency_ms"] <= 15
    assert by["input.jitter_filtered_mm"] < by["input.jitter_raw_mm"]
    assert by["input.frame_ms_input_pinch_capture"] > 0


def test_match_strokes_counts_splits_and_merges():
    drawn = [(0, 1), (2, 3), (4, 5)]
    m = bench_input.match_strokes([(0, 0.4), (0.6, 1), (2, 5)], drawn)
    assert m == {"splits": 1, "merges": 1, "missed": 0, "spurious": 0}
