"""Depth for 2D input (the Sketch API paper §5.1.3 / §6.1): pixel -> ray -> 3D point.

Pure numpy functions. A `Camera` holds OpenGL-convention view and projection matrices (column
vectors, right-handed, NDC z in [-1, 1]) and the viewport size; pixels have their origin at the
top-left corner, y down. Targets a ray can hit:
  * `Plane` — the drawing plane (horizontal at a height, or vertical);
  * `ExtrudedSurface` — a polyline swept along a vector (a quad strip);
  * meshes — `(vertices, faces)` pairs or objects with `.vertices` / `.faces` (block meshes),
    hit with a vectorised Möller–Trumbore ray/triangle test.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

EPS = 1e-12


# -- cameras ---------------------------------------------------------------------------------
def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    """A right-handed view matrix (gluLookAt)."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    f = target - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    if np.linalg.norm(s) < 1e-9:  # looking straight along `up`
        s = np.cross(f, [0.0, 0.0, -1.0] if abs(f[1]) > 0.9 else [0.0, 1.0, 0.0])
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fovy_deg: float, aspect: float, near: float = 0.01, far: float = 100.0) -> np.ndarray:
    f = 1.0 / np.tan(np.radians(fovy_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2], m[2, 3] = (far + near) / (near - far), 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def orthographic(half_height: float, aspect: float, near: float = 0.01, far: float = 100.0) -> np.ndarray:
    m = np.eye(4)
    m[0, 0], m[1, 1] = 1.0 / (half_height * aspect), 1.0 / half_height
    m[2, 2], m[2, 3] = -2.0 / (far - near), -(far + near) / (far - near)
    return m


@dataclass
class Camera:
    view: np.ndarray  # 4x4 world -> eye
    proj: np.ndarray  # 4x4 eye -> clip
    width: int
    height: int

    def __post_init__(self):
        self.view = np.asarray(self.view, dtype=np.float64).reshape(4, 4)
        self.proj = np.asarray(self.proj, dtype=np.float64).reshape(4, 4)

    @classmethod
    def looking_at(cls, eye, target, width=1280, height=800, fovy=50.0) -> "Camera":
        return cls(look_at(eye, target), perspective(fovy, width / height), width, height)

    @property
    def eye(self) -> np.ndarray:
        return np.linalg.inv(self.view)[:3, 3]

    def forward(self) -> np.ndarray:
        return -np.linalg.inv(self.view)[:3, 2]

    def to_pixel(self, point) -> tuple[float, float]:
        """World point -> pixel (for tests and overlays)."""
        p = self.proj @ self.view @ np.append(np.asarray(point, dtype=np.float64), 1.0)
        ndc = p[:3] / p[3]
        return (ndc[0] + 1.0) * 0.5 * self.width, (1.0 - ndc[1]) * 0.5 * self.height


def pixel_ray(camera: Camera, px: float, py: float) -> tuple[np.ndarray, np.ndarray]:
    """The world-space ray (origin on the near plane, unit direction) through a pixel."""
    x = 2.0 * float(px) / camera.width - 1.0
    y = 1.0 - 2.0 * float(py) / camera.height
    inv = np.linalg.inv(camera.proj @ camera.view)
    near = inv @ np.array([x, y, -1.0, 1.0])
    far = inv @ np.array([x, y, 1.0, 1.0])
    near, far = near[:3] / near[3], far[:3] / far[3]
    d = far - near
    return near, d / np.linalg.norm(d)


# -- targets ---------------------------------------------------------------------------------
@dataclass
class Plane:
    point: np.ndarray
    normal: np.ndarray

    def __post_init__(self):
        self.point = np.asarray(self.point, dtype=np.float64).reshape(3)
        n = np.asarray(self.normal, dtype=np.float64).reshape(3)
        norm = np.linalg.norm(n)
        if not np.isfinite(norm) or norm < 1e-9:
            raise ValueError("a plane needs a non-zero normal")
        self.normal = n / norm

    @classmethod
    def horizontal(cls, height: float) -> "Plane":
        return cls((0.0, float(height), 0.0), (0.0, 1.0, 0.0))

    @classmethod
    def vertical(cls, point, facing) -> "Plane":
        """Vertical plane through `point` whose normal is `facing` flattened to horizontal."""
        f = np.asarray(facing, dtype=np.float64).copy()
        f[1] = 0.0
        if np.linalg.norm(f) < 1e-9:
            f = np.array([0.0, 0.0, 1.0])
        return cls(point, f)

    def describe(self) -> dict:
        kind = "horizontal" if abs(self.normal[1]) > 0.999 else ("vertical" if abs(self.normal[1]) < 1e-3 else "tilted")
        return {"mode": "plane", "kind": kind, "point": [float(v) for v in self.point],
                "normal": [float(v) for v in self.normal]}


@dataclass
class ExtrudedSurface:
    """`profile` (K, 3) swept by `direction` (its length is the sweep length) starting `offset`
    times the direction before the profile (offset -0.5 centres the sweep on the profile)."""

    profile: np.ndarray
    direction: np.ndarray
    offset: float = 0.0

    def __post_init__(self):
        self.profile = np.asarray(self.profile, dtype=np.float64).reshape(-1, 3)
        self.direction = np.asarray(self.direction, dtype=np.float64).reshape(3)
        if len(self.profile) < 2 or np.linalg.norm(self.direction) < 1e-9:
            raise ValueError("an extruded surface needs 2+ profile points and a non-zero direction")

    def triangles(self) -> np.ndarray:
        a = self.profile[:-1] + self.offset * self.direction
        b = self.profile[1:] + self.offset * self.direction
        c, d = b + self.direction, a + self.direction
        return np.concatenate([np.stack([a, b, c], axis=1), np.stack([a, c, d], axis=1)])

    def describe(self) -> dict:
        return {"mode": "extruded", "profile_points": int(len(self.profile)),
                "direction": [float(v) for v in self.direction]}


def intersect_plane(origin, direction, plane: Plane) -> np.ndarray | None:
    o, d = np.asarray(origin, dtype=np.float64), np.asarray(direction, dtype=np.float64)
    den = float(d @ plane.normal)
    if abs(den) < 1e-9:
        return None
    t = float((plane.point - o) @ plane.normal) / den
    if t < 0.0:
        return None
    return o + t * d


def ray_triangles(origin, direction, tris) -> tuple[float, int] | None:
    """Nearest hit (distance along the unit direction, triangle index) of a ray with (M, 3, 3)
    triangles, both faces counted; None when it misses them all."""
    tris = np.asarray(tris, dtype=np.float64).reshape(-1, 3, 3)
    if not len(tris):
        return None
    o, d = np.asarray(origin, dtype=np.float64), np.asarray(direction, dtype=np.float64)
    v0, e1, e2 = tris[:, 0], tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > EPS
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = o - v0
    u = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    v = (q @ d) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    hit = ok & (u >= -1e-9) & (v >= -1e-9) & (u + v <= 1.0 + 1e-9) & (t > 1e-9)
    if not hit.any():
        return None
    idx = np.flatnonzero(hit)
    best = idx[np.argmin(t[idx])]
    return float(t[best]), int(best)


def _mesh_triangles(mesh) -> np.ndarray:
    if isinstance(mesh, tuple):
        v, f = mesh
    else:
        v, f = mesh.vertices, mesh.faces
    v = np.asarray(v, dtype=np.float64).reshape(-1, 3)
    f = np.asarray(f, dtype=np.int64).reshape(-1, 3)
    return v[f] if len(f) else np.zeros((0, 3, 3))


def ray_meshes(origin, direction, meshes) -> tuple[np.ndarray, int] | None:
    """Nearest hit point of a ray with any of `meshes`, and which mesh it hit."""
    best = None
    for i, m in enumerate(meshes):
        h = ray_triangles(origin, direction, _mesh_triangles(m))
        if h is not None and (best is None or h[0] < best[0]):
            best = (h[0], i)
    if best is None:
        return None
    return np.asarray(origin, dtype=np.float64) + best[0] * np.asarray(direction, dtype=np.float64), best[1]


def project_pixel(camera: Camera, px: float, py: float, target) -> np.ndarray | None:
    """Pixel -> 3D point on `target`: a Plane, an ExtrudedSurface, or a list of meshes."""
    o, d = pixel_ray(camera, px, py)
    if isinstance(target, Plane):
        return intersect_plane(o, d, target)
    if isinstance(target, ExtrudedSurface):
        h = ray_triangles(o, d, target.triangles())
        return None if h is None else o + h[0] * d
    h = ray_meshes(o, d, target)
    return None if h is None else h[0]


def project_onto_plane(points, plane: Plane) -> np.ndarray:
    """Orthogonal projection of 3D points onto a plane (the pipeline's `project` stage)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return p - np.outer((p - plane.point) @ plane.normal, plane.normal)


def fit_plane(points) -> Plane:
    """Least-squares plane through points (PCA); a line or a point gets a horizontal plane."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    c = p.mean(axis=0)
    if len(p) < 3:
        return Plane(c, (0.0, 1.0, 0.0))
    _, sv, vt = np.linalg.svd(p - c, full_matrices=False)
    if sv[1] < 1e-9:
        return Plane(c, (0.0, 1.0, 0.0))
    n = vt[2]
    if n[1] < 0 or (abs(n[1]) < 1e-12 and n[2] < 0):
        n = -n
    return Plane(c, n)
