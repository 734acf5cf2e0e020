"""Built-in roofs: gable, hip, shed, pyramid, cone, dome (BuildingSketch §4.3, Fig. 9).

Registered through the public entry-point group `buildingsketch.blocks`, like any third party."""
from buildingsketch.engine.plugin_api import BlockType
from buildingsketch.plugins.roofs import generators, templates

_BOX = ("cuboid", "freeform")
_ROUND = ("cylinder",)


def block_types() -> list[BlockType]:
    return [
        BlockType("gable", "roof", templates.gable, generators.gable, fits_onto=_BOX,
                  description="two slopes meeting at a ridge, from one Λ stroke"),
        BlockType("hip", "roof", templates.hip, generators.hip, fits_onto=_BOX,
                  description="four slopes and a short ridge, from one /‾\\ stroke"),
        BlockType("shed", "roof", templates.shed, generators.shed, fits_onto=_BOX,
                  description="mono-pitch roof from one sloped straight stroke"),
        BlockType("pyramid", "roof", templates.pyramid, generators.pyramid, fits_onto=_BOX,
                  description="four slopes to one apex, from two crossing Λ strokes"),
        BlockType("cone", "roof", templates.cone, generators.cone, fits_onto=_ROUND,
                  description="conical roof from two strokes down from an apex"),
        BlockType("dome", "roof", templates.dome, generators.dome, fits_onto=_ROUND,
                  description="dome from one smooth ∩ arc"),
    ]
