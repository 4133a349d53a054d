"""``faced view``: the web viewer's server and ZeroMQ -> WebSocket bridge.

One asyncio process serves the page (clients/web, three.js from its node_modules), the
character glb and ``/config.json`` over HTTP, and forwards the daemon's ``frame`` and
``status`` messages to every page over a WebSocket at ``/ws`` on the same port.
See :mod:`faced.viewer.server`.
"""

from __future__ import annotations

__all__ = ["ViewerServer", "ViewerOptions"]


def __getattr__(name: str):
    if name in __all__:
        from faced.viewer import server
        return getattr(server, name)
    raise AttributeError(name)
