"""faced: a headless facial-animation daemon.

It fuses webcam retargeting, a valence-arousal face rig and speech-driven lip-sync
into blendshape frames and publishes them over ZeroMQ (msgpack) and OSC (VMC).

The public API is re-exported here and loaded on first use, so ``import faced`` runs
nothing and imports no adapter library:

* ``faced.load_config(path=None)``: the validated config (embedded default, file, overrides);
* ``faced.Subscriber`` / ``faced.Control``: the ZeroMQ client (frames, status, commands);
* ``faced.Source``, ``faced.Sink``, ``faced.Sample``, ``faced.FusedFrame``: to write adapters;
* ``faced.Fusion``, ``faced.Layer``: the pure priority fusion;
* ``faced.Engine``, ``faced.Daemon``: the running stack, in process;
* ``faced.FacedError`` and its subclasses: one error hierarchy.
"""

from __future__ import annotations

import importlib
from typing import Any

from faced._version import PROTOCOL_VERSION, __version__

_EXPORTS = {
    "load_config": ("faced.config", "load"),
    "Config": ("faced.config", "Config"),
    "Subscriber": ("faced.client", "Subscriber"),
    "Control": ("faced.client", "Control"),
    "Source": ("faced.sources.base", "Source"),
    "SourceContext": ("faced.sources.base", "SourceContext"),
    "Sink": ("faced.sinks.base", "Sink"),
    "Sample": ("faced.core.frame", "Sample"),
    "FusedFrame": ("faced.core.frame", "FusedFrame"),
    "Fusion": ("faced.core.fusion", "Fusion"),
    "Layer": ("faced.core.fusion", "Layer"),
    "Engine": ("faced.runtime.engine", "Engine"),
    "Daemon": ("faced.runtime.daemon", "Daemon"),
    "FacedError": ("faced.errors", "FacedError"),
    "ConfigError": ("faced.errors", "ConfigError"),
    "ConfigErrors": ("faced.errors", "ConfigErrors"),
    "ControlError": ("faced.errors", "ControlError"),
    "DeviceError": ("faced.errors", "DeviceError"),
    "ProtocolError": ("faced.errors", "ProtocolError"),
}

__all__ = ["PROTOCOL_VERSION", "__version__", *_EXPORTS]


def __getattr__(name: str) -> Any:
    try:
        module, attr = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'faced' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), attr)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
