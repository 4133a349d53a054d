"""Control commands: one registry and one validation path for every caller.

Consumes request maps (``{"cmd": name, ...fields}``) from the control endpoint, the OSC
input and sources (gamepad buttons); emits exactly one reply map per request:
``{"ok": true, ...}`` or ``{"ok": false, "error": why}``.

* Every number anywhere in a request must be finite and of magnitude at most
  :data:`MAX_MAGNITUDE` (NaN, infinities and absurd values are refused with the field).
* A core command declares its fields as a dataclass; they are validated by
  :func:`faced.schema.build_fields`, the same code and bounds the config file goes through,
  and unknown fields are errors.
* ``<source>.<command>`` (or ``<kind>.<command>``) is routed to the source named (or the
  source of that kind; ``name`` picks one of several) when the command is one of the
  source's declared ``COMMANDS``; the source checks its own arguments.
* A failure is contained: a bad request gets its error; anything unexpected is logged
  once with its traceback, counted and answered as an internal error.  Nothing here can
  raise into the caller's thread.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from faced import schema
from faced.errors import ConfigError, ConfigErrors, ControlError, FacedError
from faced.runtime.stats import Counters

log = logging.getLogger("faced.control")

#: numbers in requests are refused beyond this magnitude (no channel, time or position
#: faced takes comes near it; it keeps overflowing values out of every handler)
MAX_MAGNITUDE = 1e12
_MAX_DEPTH = 16

Handler = Callable[[dict[str, Any]], Any]


def check_numbers(obj: Any, path: str = "", depth: int = 0) -> None:
    """Refuse non-finite or huge numbers and absurd nesting anywhere in ``obj``."""
    if depth > _MAX_DEPTH:
        raise ControlError(f"{path or 'request'}: nested deeper than {_MAX_DEPTH} levels")
    if isinstance(obj, bool):
        return
    if isinstance(obj, (int, float)):
        bad = (isinstance(obj, float) and not math.isfinite(obj)) or abs(obj) > MAX_MAGNITUDE
        if bad:
            raise ControlError(f"{path or 'request'}: got {obj!r}; allowed: a finite number of magnitude "
                               f"<= {MAX_MAGNITUDE:g}")
    elif isinstance(obj, Mapping):
        for k, v in obj.items():
            check_numbers(v, f"{path}.{k}" if path else str(k), depth + 1)
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            check_numbers(v, f"{path}[{i}]", depth + 1)


def source_reply(name: str, result: Any) -> dict[str, Any]:
    """A source command's reply: ``{name, result}``, and a map result's keys beside them
    (``constant.set`` answers ``weights`` at the top, as protocol/README.md says)."""
    out = {k: v for k, v in result.items() if k not in ("ok", "name", "result", "error")} \
        if isinstance(result, dict) else {}
    return {**out, "name": name, "result": result}


@dataclass(frozen=True)
class Command:
    name: str
    doc: str
    handler: Handler
    #: a dataclass whose fields are the request's fields (None: the command takes none)
    fields: type | None = None
    #: which of ``fields``' fields may be given (None: all)
    allowed: tuple[str, ...] | None = None


class CommandRegistry:
    """Core commands registered by the engine; source commands found on the sources.

    ``sources()`` returns the current ``{name: source}`` map (read at each request, so a
    reload's sources are routed at once)."""

    def __init__(self, sources: Callable[[], Mapping[str, Any]], counters: Counters) -> None:
        self._commands: dict[str, Command] = {}
        self._sources = sources
        self._counters = counters

    def add(self, name: str, doc: str, handler: Handler, fields: type | None = None,
            allowed: tuple[str, ...] | None = None) -> None:
        if name in self._commands:
            raise ValueError(f"command {name!r} registered twice")
        self._commands[name] = Command(name, doc, handler, fields, allowed)

    def docs(self) -> dict[str, str]:
        out = {c.name: c.doc for c in self._commands.values()}
        for name, src in self._sources().items():
            for cmd, doc in src.COMMANDS.items():
                out.setdefault(f"{src.kind}.{cmd}", f"{doc} (source {name})")
        return out

    def handle(self, req: Any) -> dict[str, Any]:
        """Run one request; always returns exactly one reply map."""
        try:
            if not isinstance(req, dict):
                raise ControlError(f"a request is a map with 'cmd', got {type(req).__name__}")
            cmd = req.get("cmd")
            if not isinstance(cmd, str) or not cmd:
                raise ControlError(f"'cmd' must be a command name, got {cmd!r}; try 'help'")
            fields = {k: v for k, v in req.items() if k != "cmd"}
            check_numbers(fields, cmd)   # the path names the command: 'source.set.stale_ms: got 1e+20'
            out = self._run(cmd, fields)
            self._counters.count("control", "ok")
            return {"ok": True, **(out if isinstance(out, dict) else {"result": out})}
        except (ControlError, ConfigError, ConfigErrors) as err:
            self._counters.count("control", "errors")
            return {"ok": False, "error": str(err)}
        except FacedError as err:
            self._counters.count("control", "errors")
            return {"ok": False, "error": f"{type(err).__name__}: {err}"}
        except Exception as err:  # the daemon keeps running; the reply says why
            self._counters.count("control", "errors")
            self._counters.count("control", "internal_errors")
            log.exception("control request %r failed", req)
            return {"ok": False, "error": f"internal error: {type(err).__name__}: {err}"}

    def _run(self, cmd: str, fields: dict[str, Any]) -> Any:
        command = self._commands.get(cmd)
        if command is not None:
            if command.fields is None:
                if fields:
                    raise ControlError(f"{cmd}: takes no fields; got " + ", ".join(map(repr, fields)))
                return command.handler({})
            args = schema.build_fields(command.fields, fields, cmd, command.allowed)
            missing = [f.name for f in dataclasses.fields(command.fields)
                       if f.init and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
                       and f.name not in args and (command.allowed is None or f.name in command.allowed)]
            if missing:
                raise ControlError(f"{cmd}: " + ", ".join(repr(m) for m in missing) + " is required; "
                                   "fields: " + ", ".join(command.allowed or [f.name for f in
                                                                                 dataclasses.fields(command.fields)]))
            return command.handler(args)
        if "." in cmd:
            prefix, rest = cmd.split(".", 1)
            target, fields = self._target(prefix, fields)
            if target is not None:
                return source_reply(target.name, target.command(rest, fields))
        raise ControlError(f"unknown command {cmd!r}; commands: " + ", ".join(sorted(self.docs())))

    def _target(self, prefix: str, fields: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
        """The source a ``prefix.command`` goes to: the source named ``prefix``, else a
        source of kind ``prefix`` (the request's ``name`` chooses among several)."""
        sources = self._sources()
        if prefix in sources:
            name = fields.get("name")
            other = sources.get(name) if isinstance(name, str) and name != prefix else None
            if other is not None and other.kind == prefix:   # the kind's name is also its first source's
                return other, {k: v for k, v in fields.items() if k != "name"}
            return sources[prefix], fields
        of_kind = [s for s in sources.values() if s.kind == prefix]
        if not of_kind:
            return None, fields
        name = fields.get("name")
        if name is not None:
            for s in of_kind:
                if s.name == name:
                    return s, {k: v for k, v in fields.items() if k != "name"}
            raise ControlError(f"{prefix}: no {prefix} source named {name!r}; "
                               f"{prefix} sources: " + ", ".join(s.name for s in of_kind))
        return of_kind[0], fields


__all__ = ["MAX_MAGNITUDE", "Command", "CommandRegistry", "check_numbers", "source_reply"]
