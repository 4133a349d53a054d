"""The protocols faced's parts are written against, in one place.

:class:`Tracker`: consumes BGR frames in capture order and emits
:class:`faced.core.landmarks.Landmarks` (or None when it sees no face).  Every tracker in
``faced.devices.trackers`` (dlib, mediapipe, replay) satisfies it through
:class:`faced.devices.trackers.base.Tracker`; any other object with these methods can be
handed to the webcam source or ``faced process`` as well.

:class:`SourceLike` and :class:`SinkLike`: what the engine needs of a source and a sink.
:class:`faced.sources.base.Source` and :class:`faced.sinks.base.Sink` are the base
classes that implement them (public methods check state, adapters override private
hooks); the engine and the conformance suites (faced.testing) are written against these.

:data:`Handler`: the one callable the tick loop, the control endpoint, the OSC input and
the sources are given to act on the daemon: a request map in, one reply map out.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

if TYPE_CHECKING:
    import numpy as np

    from faced.core.frame import FusedFrame, Sample
    from faced.core.landmarks import Landmarks

__all__ = ["Handler", "SinkLike", "SourceLike", "Tracker"]

#: ``handle(request) -> reply``: ``{"cmd": ..., ...}`` in, ``{"ok": bool, ...}`` out
Handler = Callable[[Any], dict[str, Any]]


@runtime_checkable
class Tracker(Protocol):
    """A face tracker: ``track`` one frame (``None`` only for trackers that replay
    landmarks), ``reset`` to forget the followed face, ``close`` to free the model;
    ``stats.summary()`` says what it counted (frames, faces, detections, times)."""

    name: str
    stats: Any

    def track(self, frame_bgr: np.ndarray | None, t: float) -> Landmarks | None: ...

    def reset(self) -> None: ...

    def close(self) -> None: ...


@runtime_checkable
class SourceLike(Protocol):
    """A source: started and stopped by the engine, sampled on the tick thread (never
    blocking), asked for its health off the tick and for its declared commands."""

    name: str
    kind: str
    COMMANDS: ClassVar[dict[str, str]]

    @property
    def started(self) -> bool: ...

    @property
    def faulted(self) -> bool: ...

    def start(self) -> None: ...

    def stop(self) -> None: ...

    def sample(self, now: float) -> Sample | None: ...

    def health(self) -> dict[str, Any]: ...

    def command(self, name: str, args: dict[str, Any]) -> Any: ...

    def fault(self, where: str, err: BaseException) -> None: ...


@runtime_checkable
class SinkLike(Protocol):
    """A sink: opened and closed by the engine, handed every frame and status map on the
    tick thread; it never blocks (it drops and counts)."""

    name: str
    kind: str

    def open(self) -> None: ...

    def close(self) -> None: ...

    def send(self, frame: FusedFrame) -> None: ...

    def prepare_status(self, status: dict[str, Any]) -> None: ...

    def send_status(self, status: dict[str, Any]) -> None: ...

    def health(self) -> dict[str, Any]: ...
