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
from numba import njit

OUTLINE_SCALES = (1, 2, 4, 8)
OUTLINE_CHANNELS = len(OUTLINE_SCALES) + 2
OUTLINE_FILE = "outline.onnx"


def ring_channels(ring: np.ndarray) -> np.ndarray:
    """(OUTLINE_CHANNELS, n) float32 from geometry's ring (3, n): rows x, y, bridge flag."""
    ring = np.ascontiguousarray(ring, dtype=np.float64)
    out = np.empty((OUTLINE_CHANNELS, ring.shape[1]), np.float32)
    _channels_kernel(ring, np.asarray(OUTLINE_SCALES, np.int64), out)
    return out


# A kernel because it runs on every mass drawing inside recognize(): as numpy rolls it cost
# ~0.2 ms, about as much as the outline network itself.
@njit(cache=True, nogil=True)
def _channels_kernel(ring, scales, out):
    n = ring.shape[1]
    x = ring[0]
    area = 0.0
    for i in range(n):
        j = (i + 1) % n
        area += x[i] * ring[1, j] - x[j] * ring[1, i]
    sy = -1.0 if area < 0 else 1.0  # clockwise: mirror, so that the turning's sign means the same
    for c in range(scales.shape[0]):
        k = scales[c]
        for i in range(n):
            p, q = (i - k) % n, (i + k) % n
            ax, ay = x[i] - x[p], sy * (ring[1, i] - ring[1, p])
            bx, by = x[q] - x[i], sy * (ring[1, q] - ring[1, i])
            out[c, i] = np.arctan2(ax * by - ay * bx, ax * bx + ay * by) / np.pi
    mx = 0.0
    my = 0.0
    for i in range(n):
        mx += x[i]
        my += ring[1, i]
    mx /= n
    my /= n
    r = np.empty(n)
    rm = 0.0
    for i in range(n):
        r[i] = np.hypot(x[i] - mx, ring[1, i] - my)
        rm += r[i]
    rm = max(rm / n, 1e-12)
    for i in range(n):
        out[c + 1, i] = r[i] / rm - 1.0
        out[c + 2, i] = ring[2, i]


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
