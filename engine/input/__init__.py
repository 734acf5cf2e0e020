"""Input: the InputFrame abstraction, device adapters (leap, openvr_input, desktop), the pinch
filter and the stroke pipeline. Device modules import their libraries lazily."""


def vr_unavailable_reason(*args, **kwargs):
    """One line saying what VR needs and is missing, or None (see engine/input/vr.py)."""
    from buildingsketch.engine.input.vr import vr_unavailable_reason as reason

    return reason(*args, **kwargs)
