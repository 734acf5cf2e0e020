"""The segmenter reads a closed loop as a cycle (features.segment_features, seg_loop_end)."""
from __future__ import annotations

import shutil

import numpy as np
import pytest

from buildingsketch.engine.recognition import Recognizer, get_recognizer
from buildingsketch.engine.recognition import features as F
from buildingsketch.engine.recognition.data import builtin_registry
from buildingsketch.engine.recognition.runtime import model_dir

SCALE_COL = 5 + 3 * 2  # cosine of the turning at the 3rd scale (2% of the stroke)


def _square(n_side=40, size=0.3, start=0.0, extra=0.0):
    """A square loop in the horizontal plane, started `start` of the way along its first side,
    going on `extra` of the perimeter past its start (an overshoot; negative: a gap)."""
    corners = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float) * size
    t = np.linspace(0, 1, n_side, endpoint=False)[:, None]
    ring = np.concatenate([a + t * (b - a) for a, b in zip(corners, np.roll(corners, -1, axis=0))])
    k = int(round(start * n_side))
    m = len(ring)
    idx = np.arange(k, k + m + 1 + int(round(extra * m))) % m
    p = ring[idx]
    return np.stack([p[:, 0], np.full(len(p), 1.0), p[:, 1]], 1)


def test_a_corner_where_the_loop_starts_is_seen():
    closed = F.segment_features(_square())
    # the first point sits on a corner: read across the seam it turns (90 degrees)
    assert closed[0, -1] == 1.0 and closed[:, -1].all()
    assert abs(closed[0, SCALE_COL]) < 0.3
    # the same path without its last side is an open stroke: its end points have no turn to see
    opened = F.segment_features(_square()[:121])
    assert not opened[:, -1].any()
    assert opened[0, SCALE_COL] == pytest.approx(-1.0)
    # away from the seam the turning reads the same (a straight side)
    assert closed[20, SCALE_COL] == pytest.approx(-1.0) and opened[20, SCALE_COL] == pytest.approx(-1.0)


def test_overshoot_points_keep_the_open_reading():
    p = _square(start=0.5, extra=0.08)  # ~13 points past the start
    f = F.segment_features(p)
    e = F.seg_loop_end(p, np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]))
    assert 150 <= e <= len(p) - 10
    assert f[:e + 1, -1].all() and not f[e + 1:, -1].any()


def test_h_drawn_from_its_waist_is_not_cut():
    # an H outline started at its waist passes near its start half way round: no overshoot
    v = np.array([[0, 0.4], [0, 0], [0.3, 0], [0.3, 0.4], [0.6, 0.4], [0.6, 0], [0.9, 0], [0.9, 1.0],
                  [0.6, 1.0], [0.6, 0.6], [0.3, 0.6], [0.3, 1.0], [0, 1.0], [0, 0.6], [0, 0.4]]) * 0.3
    t = np.linspace(0, 1, 12, endpoint=False)[:, None]
    ring = np.concatenate([a + t * (b - a) for a, b in zip(v[:-1], v[1:])] + [v[-1:]])
    p = np.stack([ring[:, 0], np.full(len(ring), 1.0), ring[:, 1]], 1)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    assert F.seg_loop_end(p, s) == len(p) - 1


def test_open_curve_is_not_a_loop():
    t = np.linspace(0, np.pi, 80)
    p = np.stack([np.cos(t), np.full(80, 1.0), np.sin(t)], 1) * 0.2
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    assert F.seg_loop_end(p, s) == -1
    assert not F.segment_features(p)[:, -1].any()


def test_square_started_at_a_corner_has_four_corners():
    rec = get_recognizer(builtin_registry())
    for start in (0.0, 0.5):
        lab = rec.segment(_square(start=start))
        runs = [(int(v), i) for i, v in enumerate(lab) if i == 0 or lab[i - 1] != v]
        corner_runs = [i for v, i in runs if v == 0]
        # a corner at the seam shows at both ends of the stroke: one corner of the footprint
        seam = lab[0] == 0 and lab[-1] == 0
        assert len(corner_runs) - int(seam) == 4, (start, "".join(map(str, lab)))
        assert set(np.unique(lab)) <= {0, 1}  # straight sides: no curve


def test_segmenter_of_another_feature_width_is_a_clear_error(tmp_path):
    onnx = pytest.importorskip("onnx")
    from onnx import TensorProto, helper

    d = tmp_path / "models"
    shutil.copytree(model_dir(), d)
    x = helper.make_tensor_value_info("x", TensorProto.FLOAT, ["batch", "points", F.SEG_FEATURES - 1])
    mask = helper.make_tensor_value_info("mask", TensorProto.FLOAT, ["batch", "points"])
    out = helper.make_tensor_value_info("logits", TensorProto.FLOAT, ["batch", "points", F.SEG_FEATURES - 1])
    g = helper.make_graph([helper.make_node("Identity", ["x"], ["logits"])], "old", [x, mask], [out])
    m = helper.make_model(g, opset_imports=[helper.make_opsetid("", 17)])
    m.ir_version = 8
    onnx.save(m, str(d / "segmenter.onnx"))
    with pytest.raises(RuntimeError, match="features per point"):
        Recognizer(builtin_registry(), models=d)
