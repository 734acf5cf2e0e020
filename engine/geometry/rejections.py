"""One place that turns geometry failures into the plug-in API's `Rejected`.

The built-in generators raise FitError (the strokes cannot be fitted) or CSGError (a boolean
failed); the user sees either as a one-line rejection reason and keeps the strokes. Anything
else a generator raises (AttributeError, TypeError, ...) is a bug, not the user's fault: it is
let through, and the generation system reports it as a `plugin_error` with its traceback logged.
"""
from __future__ import annotations

from typing import Any, Callable

from buildingsketch.engine.geometry.csg import CSGError
from buildingsketch.engine.geometry.fitting import FitError
from buildingsketch.engine.plugin_api import Rejected


def rejecting(fn: Callable[..., Any], *args: Any) -> Any:
    try:
        return fn(*args)
    except Rejected:
        raise
    except (FitError, CSGError) as e:
        raise Rejected(str(e)) from None
