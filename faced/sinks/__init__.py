"""Sink adapters, loaded by kind name: ``faced.sinks.K`` exposing ``SINK``."""

from __future__ import annotations

import functools
import importlib
import pkgutil

from faced.errors import ConfigError
from faced.sinks.base import Sink

__all__ = ["Sink", "kinds", "load"]


def kinds() -> list[str]:
    """Every sink kind this installation has (listed once per process)."""
    return list(_kinds())


@functools.cache
def _kinds() -> tuple[str, ...]:
    return tuple(sorted(m.name for m in pkgutil.iter_modules(__path__)
                        if not m.name.startswith("_") and m.name != "base"))


def load(kind: str, path: str = "kind") -> type[Sink]:
    if kind not in kinds():
        raise ConfigError(path, kind, "one of " + ", ".join(kinds()))
    return importlib.import_module(f"faced.sinks.{kind}").SINK
