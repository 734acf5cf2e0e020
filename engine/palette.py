"""Material colours shared by the exporters and the renderer.

Material ids index `mesh.MATERIALS`; the colour of "wall" depends on the block's appearance
(`Appearance.wall`: brick, concrete, stucco, glass, wood). Colours are linear-ish sRGB triples in
[0, 1] with an alpha, plus PBR metallic/roughness factors for glTF.
"""
from __future__ import annotations

from dataclasses import dataclass

from buildingsketch.engine.mesh import MATERIALS


@dataclass(frozen=True)
class Look:
    rgba: tuple[float, float, float, float]
    metallic: float = 0.0
    roughness: float = 0.9

    @property
    def translucent(self) -> bool:
        return self.rgba[3] < 1.0


WALL_LOOKS: dict[str, Look] = {
    "brick": Look((0.64, 0.30, 0.22, 1.0), 0.0, 0.9),
    "concrete": Look((0.66, 0.66, 0.64, 1.0), 0.0, 0.95),
    "stucco": Look((0.90, 0.86, 0.76, 1.0), 0.0, 0.85),
    "glass": Look((0.52, 0.68, 0.80, 0.7), 0.3, 0.1),
    "wood": Look((0.56, 0.40, 0.24, 1.0), 0.0, 0.8),
}
DEFAULT_WALL = "brick"

LOOKS: dict[str, Look] = {
    "wall": WALL_LOOKS[DEFAULT_WALL],
    "glass": Look((0.55, 0.72, 0.86, 0.45), 0.1, 0.05),  # windows: bluish, translucent
    "frame": Look((0.16, 0.16, 0.18, 1.0), 0.4, 0.5),
    "roof": Look((0.34, 0.37, 0.42, 1.0), 0.0, 0.8),  # slate: reads apart from every wall kind (brick too)
    "stairs": Look((0.52, 0.52, 0.54, 1.0), 0.0, 0.9),
    "ground": Look((0.44, 0.52, 0.36, 1.0), 0.0, 1.0),
}
assert set(LOOKS) == set(MATERIALS)

GROUND_RGB = (0.80, 0.82, 0.80)  # the renderer's ground plane
GRID_RGB = (0.62, 0.65, 0.63)
BACKGROUND_RGB = (0.93, 0.95, 0.98)


def wall_kind(appearance) -> str:
    """The wall kind of an Appearance, a dict with 'wall', or None (default brick)."""
    if appearance is None:
        return DEFAULT_WALL
    kind = appearance.get("wall") if isinstance(appearance, dict) else getattr(appearance, "wall", None)
    return kind if kind in WALL_LOOKS else DEFAULT_WALL


def material_key(material_id: int, wall: str = DEFAULT_WALL) -> str:
    """The name an exported material gets: `wall_<kind>` for walls, the MATERIALS name otherwise."""
    name = MATERIALS[int(material_id)]
    return f"wall_{wall if wall in WALL_LOOKS else DEFAULT_WALL}" if name == "wall" else name


def look(material_id: int, wall: str = DEFAULT_WALL) -> Look:
    name = MATERIALS[int(material_id)]
    if name == "wall":
        return WALL_LOOKS.get(wall, WALL_LOOKS[DEFAULT_WALL])
    return LOOKS[name]


def palette(wall: str = DEFAULT_WALL) -> list[tuple[float, float, float, float]]:
    """One RGBA per material id (the renderer's per-block uniform)."""
    return [look(i, wall).rgba for i in range(len(MATERIALS))]
