"""IFC 4 export (`model.ifc`) through ifcopenshell, the optional `ifc` extra (work in progress)."""
from __future__ import annotations

MISSING = "IFC export needs ifcopenshell: pip install buildingsketch[ifc]"


class IfcUnavailable(RuntimeError):
    """ifcopenshell is not installed (the message says what to install)."""


def require_ifcopenshell():
    """The ifcopenshell module, or IfcUnavailable with MISSING."""
    try:
        import ifcopenshell
        import ifcopenshell.api  # noqa: F401
    except ImportError:
        raise IfcUnavailable(MISSING) from None
    return ifcopenshell


def write_ifc(engine, path) -> None:
    require_ifcopenshell()
    raise IfcUnavailable("IFC export is not finished yet")
