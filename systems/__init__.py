"""The systems that run every frame, in the order declared in buildingsketch.engine.world.

Each is an esper.Processor with one `process(dt)`. Systems talk through components (mostly the
engine's `Session`) and events, never by calling each other, and they work on change: an idle
scene costs almost nothing per frame whatever its size.
"""
from __future__ import annotations

import esper


class System(esper.Processor):
    name = "system"

    def __init__(self, engine):
        super().__init__()
        self.engine = engine

    @property
    def session(self):
        return self.engine.session

    def process(self, dt: float) -> None:  # pragma: no cover - every system overrides it
        raise NotImplementedError
