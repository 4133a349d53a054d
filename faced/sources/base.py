"""The source interface: every input (idle, constant, external, webcam, rig, lip-sync)
is an adapter behind these few methods.

A source consumes whatever its device or peer gives it and emits :class:`Sample`
objects (partial frames with a timestamp and a confidence).  Device work runs on the
source's own threads, started in ``_open``; those threads call ``_push(sample)``, which
keeps only the newest sample.  The tick loop calls ``sample(now)``, which must return
at once (it never blocks on a device).  Time-driven sources (idle) override
``_sample_at(now)`` instead of pushing.

Subclasses set ``kind``, ``Options`` (a frozen dataclass: the source's own config keys)
and optionally ``LAYER_DEFAULTS`` (default priority, mode, mask... for the fusion layer),
and override the private hooks ``_open``, ``_close``, ``_sample_at``, ``_command``.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

from faced.core.frame import Sample
from faced.errors import ConfigError, ControlError
from faced.schema import NoOptions

log = logging.getLogger("faced.source")

State = Literal["starting", "ok", "waiting", "error", "stopped"]


@dataclass(frozen=True)
class SourceContext:
    """What the runtime offers a source.

    ``request(command, args)`` runs a control command exactly as the control endpoint
    would (``{"cmd": "source.enable", "name": "webcam"}`` ...), returning the reply
    map; a gamepad button uses it to switch rigs or calibrate.  ``clock`` is the
    monotonic clock the tick loop uses.  ``notify(name)`` tells the engine a fresh
    sample is there (``_push`` calls it), so it is published without waiting for a tick;
    the frame may be published right inside that call, on the calling thread, so call it
    holding no lock that ``sample`` takes.
    """

    request: Callable[[str, dict], dict] = lambda cmd, args: {"ok": False, "error": "no runtime"}
    clock: Callable[[], float] = time.monotonic
    #: called with the source's name when it has a fresh sample (the engine publishes at once)
    notify: Callable[[str], None] = lambda name: None
    #: True in the child process of an isolated source (``isolate = true``): a slow start
    #: (a model load holding the GIL) there stalls nothing but that source
    isolated: bool = False


class Source:
    kind: ClassVar[str] = "?"
    Options: ClassVar[type] = NoOptions
    #: Defaults for this kind's fusion layer (priority, mode, weight, mask, fade_ms, stale_ms).
    LAYER_DEFAULTS: ClassVar[dict[str, Any]] = {}
    #: True for sources that push samples from their own threads and so can run in a
    #: child process (layer key ``isolate``; see faced/runtime/isolated.py).
    ISOLATABLE: ClassVar[bool] = False
    #: The control commands this source handles, ``{name: what it does}``; the engine
    #: routes ``<source name or kind>.<name>`` here (``rig.point``, ``webcam.calibrate``).
    COMMANDS: ClassVar[dict[str, str]] = {}

    def __init__(self, name: str, options: Any = None, context: SourceContext | None = None) -> None:
        self.name = name
        self.options = options if options is not None else self.Options()
        self.context = context or SourceContext()
        self._lock = threading.Lock()
        self._latest: Sample | None = None
        self._state: State = "stopped"
        self._message = ""
        self._counters: dict[str, int] = {}
        self._started = False
        self._faulted = False
        self._before_bad: tuple[State, str] | None = None

    @property
    def started(self) -> bool:
        return self._started

    # ---- public API (checks state, then calls the hooks) -------------------------------
    def start(self) -> None:
        """Open the device or peer and start any threads.  Never raises for a missing
        device: the source reports ``waiting`` and attaches when the device appears."""
        if self._started:
            return
        self._started = True
        self._faulted = False
        self._set_state("starting")
        try:
            self._open()
        except Exception as err:  # noqa: BLE001 - reported through health, daemon keeps running
            self._set_state("error", f"{type(err).__name__}: {err}")
            self.count("errors")
            return
        if self._state == "starting":
            self._set_state("ok")

    def stop(self) -> None:
        """Stop threads and release the device.  Idempotent."""
        if not self._started:
            return
        self._started = False
        try:
            self._close()
        finally:
            self._set_state("stopped")

    def sample(self, now: float) -> Sample | None:
        """The newest sample at tick time ``now`` (monotonic seconds), or None.  Never blocks."""
        if self._faulted:
            return None
        try:
            return self._sample_at(now)
        except Exception as err:  # noqa: BLE001 - contained to this source, the tick goes on
            self.count("errors")
            self.fault("sample", err)
            return None

    def health(self) -> dict[str, Any]:
        """``{"state", "message", "counters", ...}`` for status; adapters may add keys via
        ``_health``.  Never raises: a failing ``_health`` puts the source in ``error``."""
        try:
            extra = self._health()
        except Exception as err:  # noqa: BLE001 - contained to this source, reported in status
            self.fault("health", err)
            extra = {}
        with self._lock:
            out = {"kind": self.kind, "state": self._state, "message": self._message,
                   "counters": dict(self._counters)}
        out.update(extra)
        return out

    def command(self, name: str, args: dict[str, Any]) -> Any:
        """Run one of this source's control commands (a key of ``COMMANDS``).  A bad request
        raises ControlError.  Any other failure of the command is contained: the caller gets
        a ControlError saying what failed, it is counted (``command_errors``) and logged, and
        the source keeps running (a bad request must not switch it off; failures of its
        sampling or health do fault it, see :meth:`fault`)."""
        for prefix in (f"{self.name}.", f"{self.kind}."):
            if name.startswith(prefix) and name not in self.COMMANDS:
                name = name[len(prefix):]
        if name not in self.COMMANDS:
            known = ", ".join(sorted(self.COMMANDS)) or "none"
            raise ControlError(f"source {self.name!r} ({self.kind}) has no command {name!r}; its commands: {known}")
        try:
            return self._command(name, args)
        except (ControlError, ConfigError):
            raise
        except Exception as err:  # contained to this command
            self.count("command_errors")
            log.warning("source %s (%s): command %r failed: %s: %s", self.name, self.kind, name,
                        type(err).__name__, err)
            log.debug("command %r of source %s", name, self.name, exc_info=True)
            raise ControlError(f"source {self.name!r}: command {name!r} failed: {type(err).__name__}: {err}; "
                               "check its arguments (help lists them)") from err

    def fault(self, where: str, err: BaseException) -> None:
        """Contain a failure of this source: state ``error`` with the reason; the engine
        takes no more samples from it (its layer fades out) until it is restarted."""
        self.count("faults")
        self._set_state("error", f"{where} failed: {type(err).__name__}: {err}")
        with self._lock:
            self._faulted = True

    def bad_sample(self, why: str) -> None:
        """The engine dropped this source's sample (``why``); shown as ``error`` until
        :meth:`good_sample`.  Unlike :meth:`fault`, the source keeps running."""
        self.count("bad_samples")
        with self._lock:
            self._before_bad = (self._state, self._message)
        self._set_state("error", why)

    def good_sample(self) -> None:
        """Samples are valid again after :meth:`bad_sample`: the state before it comes back."""
        with self._lock:
            before, self._before_bad = self._before_bad, None
        if before is not None and self._state == "error" and not self._faulted:
            self._set_state(*before)

    @property
    def faulted(self) -> bool:
        return self._faulted

    # ---- for adapters -------------------------------------------------------------------
    def _push(self, sample: Sample) -> None:
        """Publish a new sample (thread-safe); the newest replaces any unread one."""
        with self._lock:
            self._latest = sample
            self._counters["samples"] = self._counters.get("samples", 0) + 1
        self.context.notify(self.name)

    def count(self, counter: str, n: int = 1) -> None:
        """Increment a health counter (thread-safe)."""
        with self._lock:
            self._counters[counter] = self._counters.get(counter, 0) + n

    def _set_state(self, state: State, message: str = "", log_change: bool = True) -> None:
        """Change the reported state; logs once per change, not per occurrence (``log_change``
        False: the state comes from where it was logged, an isolated source's process)."""
        with self._lock:
            changed = (state, message) != (self._state, self._message)
            self._state, self._message = state, message
        if changed and log_change and state not in ("starting",):
            level = logging.WARNING if state in ("error", "waiting") else logging.INFO
            log.log(level, "source %s (%s): %s%s", self.name, self.kind, state,
                    f": {message}" if message else "")

    # ---- hooks --------------------------------------------------------------------------
    def _open(self) -> None:
        """Start device threads.  Call ``self._set_state("waiting", why)`` if the device is absent."""

    def _close(self) -> None:
        """Stop device threads."""

    def _sample_at(self, now: float) -> Sample | None:
        with self._lock:
            return self._latest

    def _command(self, name: str, args: dict[str, Any]) -> Any:
        raise ControlError(f"source {self.name!r} ({self.kind}) has no command {name!r}")

    def _health(self) -> dict[str, Any]:
        return {}


__all__ = ["NoOptions", "Source", "SourceContext", "State"]
