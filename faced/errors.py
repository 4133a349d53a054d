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
        super().__init__(self.line())

    def line(self) -> str:
        """``path: got value; allowed: what`` (the form every config problem is printed in)."""
        return f"{self.path}: got {self.value!r}; allowed: {self.allowed}"

    def __str__(self) -> str:   # the file is named once it is known (build sets it after the check)
        return f"{self.source}: {self.line()}" if self.source else self.line()


class ConfigErrors(FacedError):
    """Several configuration problems found in one pass (``faced check-config``)."""

    def __init__(self, errors: list[ConfigError]) -> None:
        self.errors = errors
        super().__init__("; ".join(str(e) for e in errors))

    def __str__(self) -> str:
        return "; ".join(str(e) for e in self.errors)


class ProtocolError(FacedError):
    """A packet or message could not be decoded or does not follow the protocol."""


class ControlError(FacedError):
    """A control request is invalid (unknown command, bad arguments)."""


class DeviceError(FacedError):
    """A device is missing, busy, unplugged or not permitted."""


class SourceError(FacedError):
    """A source failed in a way its health report should show."""


__all__ = ["FacedError", "ConfigError", "ConfigErrors", "ProtocolError", "ControlError", "DeviceError", "SourceError"]
