"""One error hierarchy for faced.

Every message says what failed, the value, and what is allowed.  Wrap lower-level
errors with ``raise ... from err``.
"""

from __future__ import annotations

from typing import Any


class FacedError(Exception):
    """Base of every error faced raises on purpose."""


class ConfigError(FacedError):
    """A configuration value is wrong.

    ``path`` is the dotted key path (``sources.idle.priority``), ``value`` the offending
    value and ``allowed`` a human description of what is accepted.
    """

    def __init__(self, path: str, value: Any, allowed: str, source: str | None = None) -> None:
        self.path = path
        self.value = value
        self.allowed = allowed
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{path}: got {value!r}; allowed: {allowed}")


class ConfigErrors(FacedError):
    """Several configuration problems found in one pass (``faced check-config``)."""

    def __init__(self, errors: list[ConfigError]) -> None:
        self.errors = errors
        super().__init__("; ".join(str(e) for e in errors))


class ProtocolError(FacedError):
    """A packet or message could not be decoded or does not follow the protocol."""


class ControlError(FacedError):
    """A control request is invalid (unknown command, bad arguments)."""


class DeviceError(FacedError):
    """A device is missing, busy, unplugged or not permitted."""


class SourceError(FacedError):
    """A source failed in a way its health report should show."""


__all__ = ["FacedError", "ConfigError", "ConfigErrors", "ProtocolError", "ControlError", "DeviceError", "SourceError"]
