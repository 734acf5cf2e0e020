"""bsarch: an archway / gateway block type for BuildingSketch (a third-party plug-in example).

Registered through the entry-point group ``buildingsketch.blocks`` (see pyproject.toml); the
engine finds it with ``buildingsketch.engine.plugin_api.discover()`` once the package is installed.
"""
from __future__ import annotations

from buildingsketch.engine.plugin_api import BlockType

from bsarch.generator import arch as generate_arch
from bsarch.template import arch as template_arch

__all__ = ["block_types", "generate_arch", "template_arch"]
__version__ = "0.1.0"


def block_types() -> list[BlockType]:
    return [BlockType(
        "arch", "other", template_arch, generate_arch,
        description="archway / gateway: a wall with a round-topped opening, from one ∩ stroke whose legs reach the ground")]
