"""One place that turns geometry failures into the plug-in API's `Rejected`.

The built-in generators raise FitError (the strokes cannot be fitted) or CSGError (a boolean
failed); the user sees either as a one-line rejection reason and keeps the strokes. Anything
else a generator raises is a bug, reported the same way, with its type, rather than as a crash.
"""
from __future__ import annotations

from typing import Any, Callable

from buildingsketch.engine.geometry.csg import CSGError
from buildingsketch.engine.geometry.fitting import FitError
from buildingsketch.engine.plugin_api import Rejected


def rejecting(what: str, fn: Callable[..., Any], *args: Any) -> Any:
    try:
        return fn(*args)
    except Rejected:
        raise
    except (FitError, CSGError) as e:
        raise Rejected(str(e)) from None
    except Exception as e:  # safety net: a generator only ever raises Rejected
        raise Rejected(f"{what} generation failed: {type(e).__name__}: {e}") from None
