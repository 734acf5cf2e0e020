"""Rigid poses for the device adapters: 7-number poses (x, y, z, qx, qy, qz, qw) <-> 4x4 matrices.

Conventions: right-handed, Y up, metres; quaternions xyzw, unit length; matrices act on column
vectors (p_world = M @ [p, 1]).
"""
from __future__ import annotations

import numpy as np


def quat_to_matrix(q) -> np.ndarray:
    x, y, z, w = (float(c) for c in q)
    n = x * x + y * y + z * z + w * w
    if n < 1e-12:
        return np.eye(3)
    s = 2.0 / n
    return np.array([
        [1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)],
        [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)],
        [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)],
    ])


def matrix_to_quat(m) -> tuple[float, float, float, float]:
    """Rotation part of a 3x3 (or 3x4/4x4) matrix -> unit quaternion xyzw (w >= 0)."""
    m = np.asarray(m, dtype=np.float64)[:3, :3]
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = np.sqrt(tr + 1.0) * 2
        w, x, y, z = 0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        w, x, y, z = (m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        w, x, y, z = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        w, x, y, z = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s
    q = np.array([x, y, z, w])
    q /= np.linalg.norm(q)
    if q[3] < 0:
        q = -q
    return tuple(float(c) for c in q)


def pose_to_matrix(pose) -> np.ndarray:
    m = np.eye(4)
    if pose is None:
        return m
    p = [float(c) for c in pose]
    m[:3, :3] = quat_to_matrix(p[3:7])
    m[:3, 3] = p[:3]
    return m


def matrix_to_pose(m) -> tuple[float, ...]:
    m = np.asarray(m, dtype=np.float64)
    return tuple(float(c) for c in m[:3, 3]) + matrix_to_quat(m)


def transform_point(m, p) -> np.ndarray:
    m = np.asarray(m, dtype=np.float64)
    return m[:3, :3] @ np.asarray(p, dtype=np.float64) + m[:3, 3]


def as_matrix(m) -> np.ndarray:
    """None -> identity; a 7-number pose or a 3x4/4x4 matrix -> 4x4."""
    if m is None:
        return np.eye(4)
    a = np.asarray(m, dtype=np.float64)
    if a.shape == (7,):
        return pose_to_matrix(a)
    if a.shape == (3, 4):
        return np.vstack([a, [0.0, 0.0, 0.0, 1.0]])
    if a.shape == (4, 4):
        return a.copy()
    raise ValueError(f"expected a pose (7 numbers) or a 3x4/4x4 matrix, got shape {a.shape}")
