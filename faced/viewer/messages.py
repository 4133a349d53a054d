"""What the bridge sends to the page: JSON text built from decoded faced messages.

Consumes decoded ``(topic, map)`` pairs (:func:`faced.wire.frames.decode`); emits JSON
strings with a ``type`` key (``frame``, ``status``, ``bridge``, ``rig``).  Non-finite
floats become null (JSON has no NaN).  Pure module.
"""

from __future__ import annotations

import json
import math
from typing import Any

from faced.errors import ProtocolError


def _clean(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (bytes, bytearray)):
        return obj.hex()
    return obj


def dumps(obj: dict[str, Any]) -> str:
    try:
        return json.dumps(obj, separators=(",", ":"), allow_nan=False)
    except (ValueError, TypeError):
        return json.dumps(_clean(obj), separators=(",", ":"), allow_nan=False, default=str)


def check_frame(body: dict[str, Any]) -> None:
    """Raise ProtocolError unless ``body`` has what the page needs from a frame."""
    weights = body.get("weights")
    if not isinstance(weights, dict):
        raise ProtocolError(f"frame without a 'weights' map (got {type(weights).__name__}); "
                            "allowed: a map of ARKit name -> float")
    for name, value in weights.items():
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise ProtocolError(f"frame weight {name!r} = {value!r}; allowed: a number in [0, 1]")
    head = body.get("head")
    if head is not None and not isinstance(head, dict):
        raise ProtocolError(f"frame 'head' = {head!r}; allowed: a map with yaw, pitch, roll, quat")


def frame_message(body: dict[str, Any]) -> str:
    check_frame(body)
    return dumps({**body, "type": "frame"})


def status_message(body: dict[str, Any]) -> str:
    return dumps({**body, "type": "status"})


def bridge_message(zmq_endpoint: str, daemon: bool, counters: dict[str, int]) -> str:
    return dumps({"type": "bridge", "zmq": zmq_endpoint, "daemon": daemon, "counters": counters})


def rig_names_in(body: dict[str, Any]) -> list[tuple[str, str]]:
    """(source name, rig name) for each ``extra`` entry that carries a rig point."""
    out = []
    for source, e in (body.get("extra") or {}).items():
        if isinstance(e, dict) and isinstance(e.get("rig"), str) and isinstance(e.get("point"), list):
            out.append((source, e["rig"]))
    return out


def rig_message(source: str, rig: Any) -> str:
    """The layout of a rig (``faced.core.rig.Rig``): sites, bounds and axis labels."""
    return dumps({"type": "rig", "source": source, "name": rig.name,
                  "sites": {e.name: list(e.position) for e in rig.expressions},
                  "bounds": list(rig.bounds), "labels": list(rig.labels)})


__all__ = ["dumps", "check_frame", "frame_message", "status_message", "bridge_message", "rig_names_in", "rig_message"]
