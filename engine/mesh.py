"""Triangle meshes with a material id per face: the currency between generators, the renderer
and the exporters. Plain numpy arrays, no GL and no world needed."""
from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

# Material ids are indices into this table. Exporters and the renderer map them to colours.
MATERIALS: tuple[str, ...] = ("wall", "glass", "frame", "roof", "stairs", "ground")
MATERIAL_ID = {name: i for i, name in enumerate(MATERIALS)}


@dataclass
class Mesh:
    vertices: np.ndarray  # float32 (V, 3), workspace metres, Y up
    faces: np.ndarray  # int32 (F, 3), counter-clockwise seen from outside
    materials: np.ndarray  # uint8 (F,), ids into MATERIALS

    def __post_init__(self):
        self.vertices = np.ascontiguousarray(self.vertices, dtype=np.float32).reshape(-1, 3)
        self.faces = np.ascontiguousarray(self.faces, dtype=np.int32).reshape(-1, 3)
        m = np.asarray(self.materials, dtype=np.uint8).reshape(-1)
        if m.size == 1 and len(self.faces) != 1:
            m = np.full(len(self.faces), m[0], dtype=np.uint8)
        self.materials = np.ascontiguousarray(m)
        if len(self.materials) != len(self.faces):
            raise ValueError(f"{len(self.materials)} material ids for {len(self.faces)} faces")

    @classmethod
    def empty(cls) -> "Mesh":
        return cls(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))

    @property
    def triangle_count(self) -> int:
        return int(len(self.faces))

    @staticmethod
    def concat(meshes: list["Mesh"]) -> "Mesh":
        meshes = [m for m in meshes if len(m.faces)]
        if not meshes:
            return Mesh.empty()
        offs = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
        return Mesh(
            np.concatenate([m.vertices for m in meshes]),
            np.concatenate([m.faces + o for m, o in zip(meshes, offs)]),
            np.concatenate([m.materials for m in meshes]),
        )

    def transformed(self, translation=(0.0, 0.0, 0.0), yaw: float = 0.0, pivot=(0.0, 0.0, 0.0)) -> "Mesh":
        """Rotate about the vertical axis through `pivot`, then translate."""
        c, s = np.cos(yaw), np.sin(yaw)
        p = np.asarray(pivot, dtype=np.float64)
        v = self.vertices.astype(np.float64) - p
        x = c * v[:, 0] + s * v[:, 2]
        z = -s * v[:, 0] + c * v[:, 2]
        out = np.stack([x, v[:, 1], z], axis=1) + p + np.asarray(translation, dtype=np.float64)
        return Mesh(out, self.faces.copy(), self.materials.copy())

    def bbox(self) -> np.ndarray:
        if not len(self.vertices):
            return np.zeros((2, 3))
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    def digest_update(self, h: "hashlib._Hash") -> None:
        h.update(self.vertices.tobytes())
        h.update(self.faces.tobytes())
        h.update(self.materials.tobytes())

    def is_watertight(self) -> bool:
        """Every undirected edge is shared by exactly two faces, used once in each direction."""
        if not len(self.faces):
            return False
        f = self.faces
        e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
        key = e[:, 0].astype(np.int64) * (len(self.vertices) + 1) + e[:, 1]
        rev = e[:, 1].astype(np.int64) * (len(self.vertices) + 1) + e[:, 0]
        uniq, counts = np.unique(key, return_counts=True)
        if (counts != 1).any():
            return False
        return bool(np.isin(rev, uniq).all())
