"""The engine: the running stack of sources and sinks, and what may be done to it.

Consumes a :class:`faced.config.Config`; offers three things and nothing else:

* ``tick(now)`` (the tick loop's thread): sources -> fusion -> sinks (faced/runtime/tick.py);
* ``handle(request)`` (control endpoint, OSC input, sources): one reply map per request,
  through one registry and one validation path (faced/runtime/commands.py);
* ``status()`` (read-only, built off the tick thread).

A reload is prepared off the tick thread (new sources built and started, new sinks
opened) and swapped in under the lock in one step (faced/runtime/reconcile.py says what
changes), so ticks never wait on a device.  The engine owns no thread.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from faced import config as config_mod
from faced._version import PROTOCOL_VERSION, __version__
from faced.config import Config, SinkSpec, SourceSpec
from faced.core.frame import FusedFrame
from faced.core.fusion import LAYER_KEYS, Fusion, Layer
from faced.errors import ConfigErrors, ControlError, FacedError
from faced.runtime.commands import CommandRegistry, source_reply
from faced.runtime.reconcile import ReloadPlan, reconcile
from faced.runtime.stats import Counters, LoopStats
from faced.runtime.tick import Ticker
from faced.sinks.base import Sink
from faced.sources.base import Source, SourceContext

log = logging.getLogger("faced.engine")

_SINK_RETRY_S = 2.0


@dataclass(frozen=True)
class _Name:
    name: str


@dataclass(frozen=True)
class _SourceCommand:
    name: str
    command: str
    args: dict[str, Any] | None = None


@dataclass(frozen=True)
class _Reload:
    path: str | None = None


def _stop_all(sources: list[Source]) -> None:
    """Stop each source; one that fails to stop is logged and the others still stop."""
    for src in sources:
        try:
            src.stop()
        except Exception as err:  # noqa: BLE001 - stopping goes on for the others
            log.warning("stopping source %s: %s", src.name, err)


class Engine:
    def __init__(self, cfg: Config, clock: Callable[[], float] = time.monotonic,
                 wallclock: Callable[[], float] = time.time, overrides: dict | None = None,
                 on_reload: Callable[[Config], None] | None = None, stats: LoopStats | None = None,
                 fresh: threading.Event | None = None) -> None:
        self.config = cfg
        self.clock = clock
        self.overrides = overrides or {}
        self.on_reload = on_reload
        #: set when a source has a fresh sample (the loop publishes at once)
        self.fresh = fresh or threading.Event()
        #: called instead of ``fresh.set()`` when a source has a fresh sample: the tick
        #: loop's ``notify``, which publishes on the source's thread when it may
        self.on_fresh: Callable[[], None] | None = None
        self.loop_stats = stats or LoopStats(int(cfg.daemon.rate_hz * cfg.daemon.stats_window_s))
        self.counters = Counters()
        self.lock = threading.RLock()
        self.sources: dict[str, Source] = {}
        self.sinks: dict[str, Sink] = {}
        self._sink_retry: dict[str, float] = {}
        self.fusion = Fusion()
        self.ticker = Ticker(self.fusion, self.counters, wallclock,
                             int(cfg.daemon.rate_hz * cfg.daemon.stats_window_s))
        self.started_at = clock()
        self.wallclock = wallclock
        self.config_path: str | None = cfg.source_file
        self.last_reload_error: str | None = None
        self._last_reload = -1e9
        self._reload_lock = threading.Lock()
        self._next_status = 0.0
        self._status_out: dict[str, Any] | None = None
        self._rate_snapshot: tuple[float, int, dict[str, int]] | None = None
        self.commands = CommandRegistry(lambda: self.sources, self.counters)
        self._register_commands()

    # ---- lifecycle ---------------------------------------------------------------------
    def start(self) -> None:
        built = {spec.name: self._build_source(spec) for spec in self.config.sources.values()}
        with self.lock:
            self.sources.update(built)
            self.fusion.set_layers([s.layer for s in self.config.sources.values()])
        for spec in self.config.sinks.values():
            self._add_sink(spec)

    def stop(self) -> None:
        with self.lock:
            sources, sinks = list(self.sources.values()), list(self.sinks.values())
        _stop_all(sources)
        for sink in sinks:
            sink.close()

    @property
    def seq(self) -> int:
        return self.ticker.seq

    @property
    def last_frame(self) -> FusedFrame | None:
        return self.ticker.last_frame

    def count(self, group: str, name: str, n: int = 1) -> None:
        self.counters.count(group, name, n)

    def _notify(self, name: str) -> None:
        hook = self.on_fresh
        if hook is not None:
            hook()
        else:
            self.fresh.set()

    def _context(self) -> SourceContext:
        return SourceContext(request=lambda cmd, args: self.handle({"cmd": cmd, **args}), clock=self.clock,
                             notify=self._notify)

    def _build_source(self, spec: SourceSpec) -> Source:
        """Construct (and start, when enabled) a source; never under the lock."""
        if spec.isolate:
            from faced.runtime.isolated import IsolatedSource

            src: Source = IsolatedSource(spec.cls, spec.name, spec.options, self._context())
        else:
            src = spec.cls(spec.name, spec.options, self._context())
        if spec.layer.enabled:
            src.start()
        return src

    def _add_sink(self, spec: SinkSpec) -> None:
        """Open a sink (off the lock) and add it to the stack; a sink that cannot open is
        added all the same and retried every 2 s from the tick."""
        sink = spec.cls(spec.name, spec.options)
        ok = self._try_open(sink)
        with self.lock:
            self.sinks[spec.name] = sink
            if not ok:
                self._sink_retry[spec.name] = self.clock() + _SINK_RETRY_S

    def _try_open(self, sink: Sink) -> bool:
        try:
            sink.open()
            return True
        except FacedError as err:
            sink.count("open_errors")
            sink.note_error(str(err))
            log.error("sink %s: %s; retrying every %g s", sink.name, err, _SINK_RETRY_S)
            return False

    def _retry_sinks(self, now: float) -> None:
        for name, due in list(self._sink_retry.items()):
            if now >= due:
                sink = self.sinks[name]
                try:
                    sink.open()
                    log.info("sink %s: open", name)
                    del self._sink_retry[name]
                except FacedError as err:
                    sink.count("open_errors")
                    sink.note_error(str(err))
                    self._sink_retry[name] = now + _SINK_RETRY_S

    # ---- the tick ------------------------------------------------------------------------
    def tick(self, now: float | None = None) -> FusedFrame:
        """Fuse the newest samples and publish one frame.  Never blocks on a device."""
        now = self.clock() if now is None else now
        with self.lock:
            frame = self.ticker.step(now, self.sources, self.sinks)
            if self._sink_retry:
                self._retry_sinks(now)
            status = self._status_out
            self._status_out = None
            if status is not None:
                for sink in self.sinks.values():
                    sink.send_status(status)
        return frame

    # ---- status --------------------------------------------------------------------------------
    def prepare_status(self, now: float) -> None:
        """Build the status map off the tick thread when due; the next tick publishes it."""
        if now >= self._next_status:
            self._next_status = now + self.config.daemon.status_interval_s
            status = self.status()
            with self.lock:
                sinks = list(self.sinks.values())
            for sink in sinks:          # encoded here, so the tick only sends it
                sink.prepare_status(status)
            self._status_out = status

    def _rates(self, seq: int, srcs: dict[str, dict[str, Any]]) -> dict[str, Any]:
        """Frames published per second and samples per second of each source, since the
        previous status."""
        now = self.clock()
        samples = {n: h.get("counters", {}).get("samples", 0) for n, h in srcs.items()}
        prev = self._rate_snapshot
        self._rate_snapshot = (now, seq, samples)
        if prev is None or now <= prev[0]:
            return {"frames_hz": None, "sources_hz": {}}
        dt = now - prev[0]
        return {"frames_hz": (seq - prev[1]) / dt,
                "sources_hz": {n: (c - prev[2].get(n, 0)) / dt for n, c in samples.items()}}

    def status(self) -> dict[str, Any]:
        """The status map.  Only a snapshot is taken under the lock; health reports are
        gathered outside it (each source contains its own failures), so a tick never waits."""
        with self.lock:
            layers = {layer.name: layer for layer in self.fusion.layers}
            frame = self.ticker.last_frame
            sources = list(self.sources.items())
            sinks = list(self.sinks.items())
            seq = self.ticker.seq
            delays = dict(self.ticker.delays)
        srcs = {}
        for name, src in sources:
            layer = layers.get(name)
            srcs[name] = {
                **src.health(),
                **({"enabled": layer.enabled, "priority": layer.priority, "mode": layer.mode,
                    "weight": layer.weight} if layer else
                   {"enabled": False, "priority": None, "mode": None, "weight": None}),
                "alpha": float(frame.alphas.get(name, 0.0)) if frame else 0.0,
            }
            if name in delays:
                srcs[name]["delay_ms"] = delays[name].summary(1000.0)
        rates = self._rates(seq, srcs)
        return {
            "t": self.wallclock(),
            "version": __version__,
            "protocol": PROTOCOL_VERSION,
            "uptime_s": self.clock() - self.started_at,
            "seq": seq,
            "rate_hz": self.config.daemon.rate_hz,
            "publish": self.config.daemon.publish,
            "rates": rates,
            "tick": self.loop_stats.summary(),
            "sources": srcs,
            "sinks": {n: s.health() for n, s in sinks},
            "drivers": dict(frame.drivers) if frame else {},
            "counters": self.counters.snapshot(),
            "config": self.config_path,
            "last_reload_error": self.last_reload_error,
        }

    # ---- control -----------------------------------------------------------------------------
    def handle(self, req: Any) -> dict[str, Any]:
        """Run one control request; always returns exactly one reply map."""
        return self.commands.handle(req)

    def _register_commands(self) -> None:
        add = self.commands.add
        add("help", "list commands", lambda a: {"commands": self.commands.docs()})
        add("status", "daemon status: sources, sinks, counters, tick timing", lambda a: {"status": self.status()})
        add("sources", "every source with its layer settings and health", self._cmd_sources)
        add("source.enable", "{name}: enable a source (fades in; clears an error)",
            lambda a: self._cmd_enable(a["name"], True), _Name)
        add("source.disable", "{name}: disable a source (fades out)", lambda a: self._cmd_enable(a["name"], False),
            _Name)
        add("source.set", "{name, priority?, weight?, mode?, mask?, fade_ms?, stale_ms?, enabled?}: change a layer "
            "(the same keys and bounds as the config file)", self._cmd_set, Layer, ("name", *LAYER_KEYS))
        add("source.command", "{name, command, args?}: one of a source's own commands", self._cmd_source_command,
            _SourceCommand)
        add("calibrate", "re-capture the neutral face of every source that has a 'calibrate' command",
            self._cmd_calibrate)
        add("reload", "{path?}: reload the daemon's config file (or a .toml in its folder); keeps subscribers; "
            "an invalid config keeps the running one", lambda a: self.reload(a.get("path"), remote=True), _Reload)

    def _source(self, name: str, cmd: str) -> Source:
        src = self.sources.get(name)
        if src is None:
            raise ControlError(f"{cmd}.name: got {name!r}; allowed: a configured source: " + ", ".join(self.sources))
        return src

    def _layer(self, name: str) -> Layer:
        return next(lay for lay in self.fusion.layers if lay.name == name)

    def _cmd_sources(self, _: dict) -> dict:
        st = self.status()["sources"]
        with self.lock:
            layers = list(self.fusion.layers)
        return {"sources": [{"name": lay.name, "layer": lay.settings(), **st.get(lay.name, {})} for lay in layers]}

    def _cmd_enable(self, name: str, enable: bool) -> dict:
        src = self._source(name, "source.enable" if enable else "source.disable")
        with self.lock:
            self.fusion.update_layer(name, enabled=enable)
        if enable:
            if src.faulted:
                src.stop()
            src.start()
        else:
            # stop the device after the fade-out; the layer holds its last values meanwhile
            timer = threading.Timer(self._layer(name).fade_s + 0.05, self._stop_if_disabled, (name,))
            timer.daemon = True
            timer.start()
        return {"name": name, "enabled": enable}

    def _stop_if_disabled(self, name: str) -> None:
        with self.lock:
            src = self.sources.get(name)
            disabled = src is not None and not self._layer(name).enabled
        if disabled and src is not None:
            src.stop()

    def _cmd_set(self, fields: dict) -> dict:
        name = fields.get("name")
        if name is None:
            raise ControlError("source.set: 'name' (a source name) is required")
        src = self._source(name, "source.set")
        changes = {k: v for k, v in fields.items() if k != "name"}
        if changes.get("mode") == "audiovisual" and src.kind != "lipsync":
            raise ControlError(f"source.set.mode: got 'audiovisual' for {name!r} ({src.kind}); allowed: "
                               "'override' or 'additive' (audiovisual fuses a lipsync source with the webcam)")
        if not changes:
            raise ControlError("source.set: nothing to change; give " + ", ".join(LAYER_KEYS))
        with self.lock:
            try:
                layer = self.fusion.update_layer(name, **changes)
            except ValueError as err:
                raise ControlError(f"source.set: {err}") from err
        return {"name": name, "layer": layer.settings()}

    def _cmd_source_command(self, a: dict) -> dict:
        src = self._source(a["name"], "source.command")
        return source_reply(src.name, src.command(a["command"], a.get("args") or {}))

    def _cmd_calibrate(self, _: dict) -> dict:
        hits = [s for s in self.sources.values() if "calibrate" in s.COMMANDS and s.started]
        if not hits:
            raise ControlError("calibrate: no running source can calibrate (a webcam source does)")
        return {"calibrated": {s.name: s.command("calibrate", {}) for s in hits}}

    # ---- reload --------------------------------------------------------------------------------
    def _confine(self, path: str | None) -> str | None:
        """The file a reload may read: the daemon's own config file, or a ``.toml`` file in
        its folder.  Anything else is refused before it is opened."""
        if path is None:
            return self.config_path
        if self.config_path is None:
            raise ControlError("reload.path: refused; this daemon runs on the embedded default, so reload "
                               "takes no path (start it with --config FILE to reload files from that folder)")
        folder = Path(self.config_path).resolve().parent
        want = Path(path) if Path(path).is_absolute() else folder / path
        resolved = want.resolve()
        if resolved.parent != folder or resolved.suffix != ".toml":
            raise ControlError(f"reload.path: refused; allowed: the daemon's config file or a .toml file in "
                               f"its folder {str(folder)!r}")
        return str(resolved)

    def reload(self, path: str | None = None, remote: bool = False) -> dict[str, Any]:
        """Reload the config file; keeps unchanged sinks (and their subscribers) and sources.

        ``remote``: the request came over the network; errors then name the keys and what
        is allowed but never echo the file's values (they are in the daemon's log)."""
        if not self._reload_lock.acquire(blocking=False):
            self.count("engine", "reloads_refused")
            raise ControlError("reload: another reload is in progress; try again")
        try:
            now = self.clock()
            gap = self.config.daemon.reload_min_interval_s
            if now - self._last_reload < gap:
                self.count("engine", "reloads_refused")
                raise ControlError(f"reload: rate-limited (daemon.reload_min_interval_s = {gap:g} s); "
                                   f"try again in {(gap - (now - self._last_reload)) * 1000:.0f} ms")
            self._last_reload = now
            path = self._confine(path) if remote else (path or self.config_path)
            try:
                new = config_mod.load(path, overrides=self.overrides)
            except ConfigErrors as err:
                self.last_reload_error = str(err)
                self.count("engine", "reload_errors")
                log.error("reload rejected, keeping the running config: %s", err)
                if remote:
                    raise ControlError("reload rejected, the running config stays: " + "; ".join(
                        f"{e.path}: allowed: {e.allowed}" for e in err.errors) + " (values in the daemon's log)"
                    ) from None
                raise
            self.apply_config(new)
            self.config_path = path
            self.last_reload_error = None
            self.count("engine", "reloads")
            log.info("config reloaded from %s", path or "the embedded default")
            return {"reloaded": path or "<embedded default>", "sources": list(new.sources), "sinks": list(new.sinks)}
        finally:
            self._reload_lock.release()

    def apply_config(self, new: Config) -> ReloadPlan:
        """Prepare what ``new`` changes off the lock, swap it in at once, then stop and
        close what went away."""
        plan = reconcile(self.config, new)
        # 1. replaced or removed sinks close first (a replacement may bind the same port)
        with self.lock:
            closing = [self.sinks.pop(n) for n in plan.close_sinks if n in self.sinks]
            for n in plan.close_sinks:
                self._sink_retry.pop(n, None)
        for sink in closing:
            sink.close()
        # 2. new sources are built and started, new sinks opened: slow work, off the lock
        built = {spec.name: self._build_source(spec) for spec in plan.start_sources}
        for spec in plan.open_sinks:
            self._add_sink(spec)
        # 3. one swap
        with self.lock:
            stopping = [self.sources.pop(n) for n in plan.stop_sources if n in self.sources]
            for n in plan.stop_sources:
                self.ticker.forget(n)
            self.sources.update(built)
            self.fusion.set_layers([s.layer for s in new.sources.values()])
            kept = [self.sources[n] for n in plan.keep_sources if n in self.sources]
            self.config = new
        # 4. what went away stops outside the lock; kept sources enabled anew start
        _stop_all(stopping)
        for src in kept:
            src.start()
        if self.on_reload is not None:
            self.on_reload(new)
        return plan


__all__ = ["Engine"]
