"""The outline model: a small cyclic 1-D CNN that reads a mass's top outline as a loop and says
cuboid / cylinder / freeform, a third opinion for the mass arbiter (geometry.MassArbiter).

Why beside the LSTM and the fits: the LSTM reads the strokes as a sequence from wherever the
person started, and the fits summarise the outline in a few numbers; on a small drawing (5-10 cm,
where a hand's tremor is a few per cent of the size) both are swayed by noise. This model sees
the whole closed ring (geometry's, 128 points, gap bridged, overshoot cut) with circular
convolutions and a global pooling, so it does not care where the loop started, how it was
sampled or how it is turned, and it is trained on many more outlines than the LSTM sees.

Input per ring point (`ring_channels`, rotation-, scale- and mirror-free): the signed turning at
4 arc-length scales (1, 2, 4 and 8 ring steps), the radius from the centroid relative to its
mean, and whether the point lies on the bridge that closes the gap. The network is stored as
`outline.onnx` next to the recognizer (optional: without it the arbiter does without).
"""
from __future__ import annotations

import numpy as np

OUTLINE_SCALES = (1, 2, 4, 8)
OUTLINE_CHANNELS = len(OUTLINE_SCALES) + 2
OUTLINE_FILE = "outline.onnx"


def ring_channels(ring: np.ndarray) -> np.ndarray:
    """(OUTLINE_CHANNELS, n) float32 from geometry's ring (3, n): rows x, y, bridge flag."""
    x, y = ring[0], ring[1]
    if float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)) < 0:  # clockwise: mirror
        y = -y
    out = np.empty((OUTLINE_CHANNELS, ring.shape[1]), np.float32)
    for j, k in enumerate(OUTLINE_SCALES):
        ax, ay = x - np.roll(x, k), y - np.roll(y, k)
        bx, by = np.roll(x, -k) - x, np.roll(y, -k) - y
        out[j] = np.arctan2(ax * by - ay * bx, ax * bx + ay * by) / np.pi
    r = np.hypot(x - x.mean(), y - y.mean())
    out[-2] = r / max(float(r.mean()), 1e-12) - 1.0
    out[-1] = ring[2]
    return out


class OutlineModel:
    """outline.onnx at run time (an onnxruntime session, runtime._session's):
    `log_probs(channels)` -> log p(cuboid, cylinder, freeform), the arbiter's classes."""

    def __init__(self, sess):
        self.sess = sess
        self.inp = sess.get_inputs()[0].name

    def log_probs(self, channels: np.ndarray) -> np.ndarray:
        z = self.sess.run(None, {self.inp: channels[None]})[0][0].astype(np.float64)
        z = z - z.max()
        return z - np.log(np.exp(z).sum())
