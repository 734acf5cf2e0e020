"""buildingsketch: freehand mid-air sketching of buildings.

The import namespace root. The engine lives in buildingsketch.engine, systems in
buildingsketch.systems, components in buildingsketch.components, built-in block types in
buildingsketch.plugins.{masses,roofs,stairs}.
"""
__version__ = "0.1.0"


def recognize(strokes, registry=None):
    """Recognize the block type a list of (N, 3) strokes means. See interfaces.md.

    Returns a Prediction with `label` (None when unrecognized), `confidence` and `scores`."""
    from buildingsketch.engine.recognition import recognize as _recognize

    return _recognize(strokes, registry=registry)


__all__ = ["recognize", "__version__"]
