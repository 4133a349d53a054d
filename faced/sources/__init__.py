"""Source adapters, loaded by kind name.

A kind ``K`` is the module ``faced.sources.K`` exposing ``SOURCE`` (a Source subclass).
Optional libraries are imported only inside their adapter module.
"""

from __future__ import annotations

import functools
import importlib
import pkgutil

from faced.errors import ConfigError
from faced.sources.base import NoOptions, Source, SourceContext

__all__ = ["Source", "SourceContext", "NoOptions", "kinds", "load"]

_NOT_KINDS = {"base"}


def kinds() -> list[str]:
    """Every source kind this installation has (listed once per process)."""
    return list(_kinds())


@functools.cache
def _kinds() -> tuple[str, ...]:
    return tuple(sorted(m.name for m in pkgutil.iter_modules(__path__)
                        if not m.name.startswith("_") and m.name not in _NOT_KINDS))


def load(kind: str, path: str = "kind") -> type[Source]:
    """The Source class for ``kind``; ConfigError naming the allowed kinds otherwise."""
    if kind not in kinds():
        raise ConfigError(path, kind, "one of " + ", ".join(kinds()))
    module = importlib.import_module(f"faced.sources.{kind}")
    return module.SOURCE
