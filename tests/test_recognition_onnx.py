"""ONNX export matches torch (skipped without torch: CI does not install it)."""
from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("onnx")
ort = pytest.importorskip("onnxruntime")

from buildingsketch.engine.recognition import features as F  # noqa: E402
from buildingsketch.engine.recognition import train  # noqa: E402


def test_export_matches_torch(tmp_path):
    torch.set_num_threads(1)
    torch.manual_seed(0)
    Embedder, PointNetSeg = train._torch_models()
    emb, seg = Embedder().eval(), PointNetSeg().eval()
    train.export_models(emb, seg, tmp_path, log=lambda m: None)
    assert not list(tmp_path.glob("*.data"))
    s1 = ort.InferenceSession(str(tmp_path / "recognizer.onnx"), providers=["CPUExecutionProvider"])
    s2 = ort.InferenceSession(str(tmp_path / "segmenter.onnx"), providers=["CPUExecutionProvider"])
    assert isinstance(s1.get_inputs()[0].shape[1], str)  # dynamic sequence length
    rng = np.random.default_rng(1)
    with torch.no_grad():
        for B, T in [(1, 1), (1, 7), (3, 64), (1, 96), (2, 250)]:
            x = rng.normal(size=(B, T, F.CLS_FEATURES)).astype(np.float32)
            np.testing.assert_allclose(s1.run(None, {"x": x})[0], emb(torch.from_numpy(x)).numpy(), atol=1e-4)
        for N in (2, 50, 500):
            x = rng.normal(size=(1, N, F.SEG_FEATURES)).astype(np.float32)
            m = np.ones((1, N), np.float32)
            np.testing.assert_allclose(s2.run(None, {"x": x, "mask": m})[0],
                                       seg(torch.from_numpy(x), torch.from_numpy(m)).numpy(), atol=1e-4)


def test_shipped_model_runs_at_several_lengths():
    from buildingsketch.engine.recognition.runtime import model_dir

    s = ort.InferenceSession(str(model_dir() / "recognizer.onnx"), providers=["CPUExecutionProvider"])
    for T in (1, 16, 64, 96, 400):
        out = s.run(None, {"x": np.zeros((1, T, F.CLS_FEATURES), np.float32)})[0]
        assert out.shape == (1, 32) and np.isfinite(out).all()


@pytest.mark.parametrize("width,stride", [(32, 1), (16, 2)])
def test_outline_model_export_matches_torch_and_stride_halves_the_positions(tmp_path, width, stride):
    from buildingsketch.engine.recognition import geometry as G
    from buildingsketch.engine.recognition.outline_model import OUTLINE_CHANNELS, OUTLINE_FILE

    torch.set_num_threads(1)
    torch.manual_seed(0)
    net = train._outline_net(width, stride)().eval()
    x = torch.from_numpy(np.random.default_rng(2).normal(size=(2, OUTLINE_CHANNELS, G.RING)).astype(np.float32))
    assert net.a(net.inp(x)).shape == (2, width, G.RING // stride)
    train.export_outline(net, tmp_path, log=lambda m: None)  # raises where ONNX and torch differ
    s = ort.InferenceSession(str(tmp_path / OUTLINE_FILE), providers=["CPUExecutionProvider"])
    with torch.no_grad():
        np.testing.assert_allclose(s.run(None, {"x": x.numpy()})[0], net(x).numpy(), atol=1e-4)
