"""Built-in stairs, attached outside the nearest facade (BuildingSketch §4.3).

Registered through the public entry-point group `buildingsketch.blocks`, like any third party."""
from buildingsketch.engine.plugin_api import BlockType
from buildingsketch.plugins.stairs import generators, templates


def block_types() -> list[BlockType]:
    return [
        BlockType("stairs", "stairs", templates.stairs, generators.stairs,
                  fits_onto=("cuboid", "cylinder", "freeform"),
                  description="switchback stairs beside a facade, one turn per floor, from a wave stroke"),
    ]
