"""The engine's event bus (the Sketch API paper's event handler, §5.2).

esper's own events hold weak references and call handlers in no fixed order; replay needs a fixed
order, and applications expect a lambda to stay subscribed. So: strong references, called in
subscription order, each call isolated (a raising handler is reported, the others still run).
"""
from __future__ import annotations

import logging
from collections import defaultdict
from typing import Any, Callable

log = logging.getLogger("buildingsketch.events")

EVENTS = (
    "sketch_begin",  # stroke entity id
    "sketching",  # stroke entity id, each frame while drawing
    "sketch_end",  # stroke entity id
    "sketch_closed",  # stroke entity id (a closed loop was detected)
    "stroke_dropped",  # reason (too short, ...)
    "stroke_deleted",  # stroke entity id
    "drawing_plane_changed",  # plane description dict
    "recognized",  # Prediction (continuous, while drawing)
    "block_generated",  # block entity id
    "block_rejected",  # Rejection
    "block_moved",  # block entity id
    "block_deleted",  # block entity id
    "mode_changed",  # old, new
    "plugin_error",  # PluginError
)


class EventBus:
    def __init__(self):
        self._handlers: dict[str, list[Callable[..., Any]]] = defaultdict(list)
        self.errors: list[str] = []

    def subscribe(self, name: str, handler: Callable[..., Any]) -> Callable[..., Any]:
        if name not in EVENTS:
            raise ValueError(f"unknown event {name!r}; events are: {', '.join(EVENTS)}")
        self._handlers[name].append(handler)
        return handler

    def unsubscribe(self, name: str, handler: Callable[..., Any]) -> None:
        hs = self._handlers.get(name, [])
        for i, h in enumerate(hs):
            if h == handler:  # == so bound methods compare by (self, func)
                del hs[i]
                return

    def emit(self, name: str, *args: Any) -> None:
        for h in list(self._handlers.get(name, ())):
            try:
                h(*args)
            except Exception as e:  # an application's handler must not break the frame loop
                msg = f"handler {getattr(h, '__qualname__', h)!r} for {name} raised {type(e).__name__}: {e}"
                log.warning(msg)
                self.errors.append(msg)
