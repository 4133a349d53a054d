"""What a reload changes: ``reconcile(old, new)`` compares two configs and says which
sources and sinks to stop, start or keep.

Pure: consumes two :class:`faced.config.Config` objects, emits a :class:`ReloadPlan`;
it opens nothing.  A source or sink is kept (with its device, its subscribers and its
fade state) when its kind, options and process placement are unchanged; a changed one
is replaced.  Layer settings (priority, weight, mask...) never need a restart: the new
stack takes them at the swap.
"""

from __future__ import annotations

from dataclasses import dataclass

from faced.config import Config, SinkSpec, SourceSpec


@dataclass(frozen=True)
class ReloadPlan:
    #: sources to stop (removed or replaced), by name
    stop_sources: tuple[str, ...]
    #: sources to build and start (new or replacements)
    start_sources: tuple[SourceSpec, ...]
    #: kept sources whose layer is enabled in the new config (start them if stopped)
    keep_sources: tuple[str, ...]
    #: sinks to close (removed or replaced)
    close_sinks: tuple[str, ...]
    #: sinks to open (new or replacements)
    open_sinks: tuple[SinkSpec, ...]

    @property
    def empty(self) -> bool:
        return not (self.stop_sources or self.start_sources or self.close_sinks or self.open_sinks)


def _same_source(a: SourceSpec, b: SourceSpec) -> bool:
    return a.cls is b.cls and a.options == b.options and a.isolate == b.isolate


def _same_sink(a: SinkSpec, b: SinkSpec) -> bool:
    return a.kind == b.kind and a.options == b.options


def reconcile(old: Config, new: Config) -> ReloadPlan:
    stop = tuple(n for n, s in old.sources.items() if n not in new.sources or not _same_source(s, new.sources[n]))
    start = tuple(s for n, s in new.sources.items() if n not in old.sources or n in stop)
    keep = tuple(n for n, s in new.sources.items() if n in old.sources and n not in stop and s.layer.enabled)
    close = tuple(n for n, s in old.sinks.items() if n not in new.sinks or not _same_sink(s, new.sinks[n]))
    open_ = tuple(s for n, s in new.sinks.items() if n not in old.sinks or n in close)
    return ReloadPlan(stop, start, keep, close, open_)


__all__ = ["ReloadPlan", "reconcile"]
