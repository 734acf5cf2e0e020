"""Built-in building masses: cuboid, cylinder, freeform (BuildingSketch §4.3).

Registered through the public entry-point group `buildingsketch.blocks`, like any third party."""
from buildingsketch.engine.plugin_api import BlockType
from buildingsketch.plugins.masses import generators, templates


def block_types() -> list[BlockType]:
    return [
        BlockType("cuboid", "mass", templates.cuboid, generators.cuboid,
                  description="box mass from a 4-corner top outline",
                  outline_template=templates.cuboid_with_labels, segmentation_weight=0.15),
        BlockType("cylinder", "mass", templates.cylinder, generators.cylinder,
                  description="elliptic cylinder mass from a smooth closed top outline",
                  outline_template=templates.cylinder_with_labels, segmentation_weight=0.15),
        BlockType("freeform", "mass", templates.freeform, generators.freeform,
                  description="prism from a free top outline of straight and curved runs",
                  outline_template=templates.freeform_with_labels, segmentation_weight=0.7),
    ]
