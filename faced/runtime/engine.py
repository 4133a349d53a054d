"""The engine: sources, fusion and sinks, driven one tick at a time.

Consumes a :class:`faced.config.Config` and tick times; emits :class:`FusedFrame`s to its
sinks and a status map about once a second.  It owns no thread: the tick loop calls
:meth:`tick`, the control endpoint and the OSC input call :meth:`handle` from their own
threads (a lock keeps both consistent; ticks never wait on a device).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

from faced import channels, config as config_mod
from faced._version import PROTOCOL_VERSION, __version__
from faced.config import Config, SinkSpec, SourceSpec
from faced.core.frame import FusedFrame
from faced.core.fusion import Fusion, Layer
from faced.errors import ConfigError, ConfigErrors, ControlError, FacedError
from faced.runtime.stats import Rolling
from faced.sinks.base import Sink
from faced.sources.base import Source, SourceContext

log = logging.getLogger("faced.engine")

COMMANDS = {
    "help": "list commands",
    "status": "daemon status: sources, sinks, counters, tick timing",
    "sources": "every source with its layer settings and health",
    "source.enable": "{name}: enable a source (fades in)",
    "source.disable": "{name}: disable a source (fades out)",
    "source.set": "{name, priority?, weight?, mode?, mask?, fade_ms?, stale_ms?}: change a layer",
    "source.command": "{name, command, args?}: a source-specific command",
    "constant.set": "{weights: {channel: value}, replace?: bool, name?: 'constant'}: set constant weights",
    "constant.clear": "{name?}: clear the constant source",
    "calibrate": "re-capture the neutral face of every webcam source",
    "reload": "{path?}: reload the config file (keeps subscribers); an invalid config keeps the running one",
    "<source>.<command>": "route a command to the source (or kind) named before the dot, e.g. rig.point {x, y}",
}


def layer_from(spec: SourceSpec) -> Layer:
    lc = spec.layer
    return Layer(spec.name, priority=lc.priority, mode=lc.mode, weight=lc.weight,
                 mask=channels.mask_for(lc.mask, f"sources.{spec.name}.mask"),
                 fade_s=lc.fade_ms / 1000.0, stale_s=lc.stale_ms / 1000.0, enabled=lc.enabled)


class Engine:
    def __init__(self, cfg: Config, clock: Callable[[], float] = time.monotonic,
                 wallclock: Callable[[], float] = time.time) -> None:
        self.config = cfg
        self.clock = clock
        self.wallclock = wallclock
        self.lock = threading.RLock()
        self.sources: dict[str, Source] = {}
        self.sinks: dict[str, Sink] = {}
        self._sink_retry: dict[str, float] = {}
        self.fusion = Fusion()
        self.seq = 0
        self.started_at = clock()
        self._next_status = 0.0
        #: True: tick() builds the status map itself when due.  The daemon sets False and
        #: calls prepare_status() from its main thread, so the tick only sends it.
        self.status_in_tick = True
        self._status_out: dict[str, Any] | None = None
        self._rate_snapshot: tuple[float, int, dict[str, int]] | None = None
        self.counters: dict[str, dict[str, int]] = {"control": {}, "osc_input": {}, "engine": {}}
        self._counter_lock = threading.Lock()
        self.lateness = Rolling(int(cfg.daemon.rate_hz * cfg.daemon.stats_window_s))
        self.durations = Rolling(int(cfg.daemon.rate_hz * cfg.daemon.stats_window_s))
        self.missed_ticks = 0
        self.last_frame: FusedFrame | None = None
        self.reload_hook: Callable[[Config], None] | None = None
        self.config_path: str | None = cfg.source_file
        self.config_overrides: dict = {}
        self.last_reload_error: str | None = None

    # ---- lifecycle ---------------------------------------------------------------------
    def start(self) -> None:
        with self.lock:
            for spec in self.config.sources.values():
                self._start_source(spec)
            self.fusion.set_layers([layer_from(s) for s in self.config.sources.values()])
            for spec in self.config.sinks.values():
                self._open_sink(spec)

    def stop(self) -> None:
        with self.lock:
            for src in self.sources.values():
                try:
                    src.stop()
                except Exception as err:  # noqa: BLE001 - stopping goes on for the others
                    log.warning("stopping source %s: %s", src.name, err)
            for sink in self.sinks.values():
                sink.close()

    def _context(self) -> SourceContext:
        return SourceContext(request=lambda cmd, args: self.handle({"cmd": cmd, **args}), clock=self.clock)

    def _start_source(self, spec: SourceSpec) -> None:
        if spec.layer.isolate:
            from faced.runtime.isolated import IsolatedSource

            src: Source = IsolatedSource(spec.cls, spec.name, spec.options, self._context())
        else:
            src = spec.cls(spec.name, spec.options, self._context())
        self.sources[spec.name] = src
        if spec.layer.enabled:
            src.start()

    def _open_sink(self, spec: SinkSpec) -> None:
        sink = spec.cls(spec.name, spec.options)
        self.sinks[spec.name] = sink
        try:
            sink.open()
            self._sink_retry.pop(spec.name, None)
        except FacedError as err:
            sink.count("open_errors")
            sink._last_error = str(err)  # noqa: SLF001 - shown in status
            log.error("sink %s: %s; retrying every 2 s", spec.name, err)
            self._sink_retry[spec.name] = self.clock() + 2.0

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
                    sink._last_error = str(err)  # noqa: SLF001
                    self._sink_retry[name] = now + 2.0

    # ---- the tick ------------------------------------------------------------------------
    def tick(self, now: float | None = None) -> FusedFrame:
        """Fuse the newest samples and publish one frame.  Never blocks on a device."""
        t_start = time.perf_counter()
        now = self.clock() if now is None else now
        with self.lock:
            samples = {name: src.sample(now) for name, src in self.sources.items() if src.started}
            result = self.fusion.step(now, samples)
            extra = {n: s.extra for n, s in samples.items() if s is not None and s.extra
                     and result.alphas.get(n, 0.0) > 0.0}
            self.seq += 1
            frame = FusedFrame(self.seq, self.wallclock(), now, result.values, result.covered,
                               result.drivers, result.alphas, extra)
            self.last_frame = frame
            for sink in self.sinks.values():
                sink.send(frame)
            if self._sink_retry:
                self._retry_sinks(now)
            status = self._status_out
            if status is not None:
                self._status_out = None
            elif self.status_in_tick and now >= self._next_status:
                self._next_status = now + self.config.daemon.status_interval_s
                status = self.status()
            if status is not None:
                for sink in self.sinks.values():
                    sink.send_status(status)
        self.durations.add(time.perf_counter() - t_start)
        return frame

    # ---- counters and status ----------------------------------------------------------------
    def count(self, group: str, name: str, n: int = 1) -> None:
        with self._counter_lock:
            g = self.counters.setdefault(group, {})
            g[name] = g.get(name, 0) + n

    def _rates(self, seq: int, srcs: dict[str, dict[str, Any]]) -> dict[str, Any]:
        """Measured rates since the previous status: frames published per second and
        samples per second of each source."""
        now = self.clock()
        samples = {n: h.get("counters", {}).get("samples", 0) for n, h in srcs.items()}
        prev = self._rate_snapshot
        self._rate_snapshot = (now, seq, samples)
        if prev is None or now <= prev[0]:
            return {"frames_hz": None, "sources_hz": {}}
        dt = now - prev[0]
        return {"frames_hz": (seq - prev[1]) / dt,
                "sources_hz": {n: (c - prev[2].get(n, 0)) / dt for n, c in samples.items()}}

    def prepare_status(self, now: float) -> None:
        """Build the status map off the tick thread when due; the next tick publishes it."""
        if now >= self._next_status:
            self._next_status = now + self.config.daemon.status_interval_s
            self._status_out = self.status()

    def status(self) -> dict[str, Any]:
        """The status map.  Only the snapshot of layers, sources and sinks is taken under
        the engine lock; health reports are gathered outside it, so a tick never waits."""
        with self.lock:
            layers = {layer.name: layer for layer in self.fusion.layers}
            frame = self.last_frame
            sources = list(self.sources.items())
            sinks = list(self.sinks.items())
            seq, missed = self.seq, self.missed_ticks
        srcs = {}
        for name, src in sources:
            layer = layers.get(name)
            srcs[name] = {
                **src.health(),
                "enabled": bool(layer.enabled) if layer else False,
                "priority": layer.priority if layer else None,
                "mode": layer.mode if layer else None,
                "weight": layer.weight if layer else None,
                "alpha": float(frame.alphas.get(name, 0.0)) if frame else 0.0,
            }
        with self._counter_lock:
            counters = {g: dict(c) for g, c in self.counters.items()}
        rates = self._rates(seq, srcs)
        return {
            "t": self.wallclock(),
            "version": __version__,
            "protocol": PROTOCOL_VERSION,
            "uptime_s": self.clock() - self.started_at,
            "seq": seq,
            "rate_hz": self.config.daemon.rate_hz,
            "rates": rates,
            "tick": {"lateness_ms": self.lateness.summary(1000.0),
                     "duration_ms": self.durations.summary(1000.0),
                     "missed": missed},
            "sources": srcs,
            "sinks": {n: s.health() for n, s in sinks},
            "drivers": dict(frame.drivers) if frame else {},
            "counters": counters,
            "config": self.config_path,
            "last_reload_error": self.last_reload_error,
        }

    # ---- control -----------------------------------------------------------------------------
    def handle(self, req: Any) -> dict[str, Any]:
        """Run one control request; always returns exactly one reply map.

        ``{"ok": true, ...}`` on success, ``{"ok": false, "error": why}`` otherwise.
        """
        try:
            if not isinstance(req, dict):
                raise ControlError(f"a request is a map with 'cmd', got {type(req).__name__}")
            cmd = req.get("cmd")
            if not isinstance(cmd, str) or not cmd:
                raise ControlError(f"'cmd' must be a command name, got {cmd!r}; try 'help'")
            out = self._dispatch(cmd, req)
            self.count("control", "ok")
            return {"ok": True, **(out if isinstance(out, dict) else {"result": out})}
        except (ControlError, ConfigError, ConfigErrors) as err:
            self.count("control", "errors")
            return {"ok": False, "error": str(err)}
        except FacedError as err:
            self.count("control", "errors")
            return {"ok": False, "error": f"{type(err).__name__}: {err}"}
        except Exception as err:  # noqa: BLE001 - the daemon keeps running; the reply says why
            self.count("control", "errors")
            log.exception("control request %r failed", req)
            return {"ok": False, "error": f"internal error: {type(err).__name__}: {err}"}

    def _source(self, req: dict) -> Source:
        name = req.get("name")
        if name not in self.sources:
            raise ControlError(f"unknown source {name!r}; sources: " + ", ".join(self.sources))
        return self.sources[name]

    def _dispatch(self, cmd: str, req: dict) -> Any:
        if cmd == "help":
            return {"commands": COMMANDS}
        if cmd == "status":
            return {"status": self.status()}
        if cmd == "sources":
            st = self.status()["sources"]
            with self.lock:
                return {"sources": [{"name": n, "layer": {
                    "priority": layer.priority, "mode": layer.mode, "weight": layer.weight,
                    "mask": self.config.sources[n].layer.mask if n in self.config.sources else [],
                    "fade_ms": layer.fade_s * 1000, "stale_ms": layer.stale_s * 1000,
                    "enabled": layer.enabled}, **st[n]} for n, layer in
                    ((lay.name, lay) for lay in self.fusion.layers)]}
        if cmd in ("source.enable", "source.disable"):
            src = self._source(req)
            enable = cmd == "source.enable"
            with self.lock:
                self.fusion.update_layer(src.name, enabled=enable)
                if enable:
                    src.start()
            if not enable:
                # stop the device after the fade-out; the layer already holds its last values
                threading.Timer(self._layer(src.name).fade_s + 0.05, self._stop_if_disabled, (src.name,)).start()
            return {"name": src.name, "enabled": enable}
        if cmd == "source.set":
            src = self._source(req)
            changes = self._layer_changes(src.name, req)
            with self.lock:
                layer = self.fusion.update_layer(src.name, **changes)
            return {"name": src.name, "layer": {"priority": layer.priority, "mode": layer.mode,
                                                "weight": layer.weight, "enabled": layer.enabled,
                                                "fade_ms": layer.fade_s * 1000, "stale_ms": layer.stale_s * 1000}}
        if cmd == "source.command":
            src = self._source(req)
            c = req.get("command")
            if not isinstance(c, str):
                raise ControlError(f"'command' must be a string, got {c!r}")
            args = req.get("args", {})
            if not isinstance(args, dict):
                raise ControlError(f"'args' must be a map, got {args!r}")
            return {"name": src.name, "result": src.command(c, args)}
        if cmd in ("constant.set", "constant.clear"):
            name = req.get("name", "constant")
            src = self.sources.get(name)
            if src is None or src.kind != "constant":
                raise ControlError(f"{cmd}: no constant source named {name!r}")
            args = {k: v for k, v in req.items() if k not in ("cmd", "name")}
            return {"name": name, **src.command(cmd.split(".")[1], args)}
        if cmd == "calibrate":
            hits = [s for s in self.sources.values() if s.kind == "webcam"]
            if not hits:
                raise ControlError("calibrate: no webcam source is configured")
            return {"calibrated": {s.name: s.command("calibrate", {k: v for k, v in req.items() if k != "cmd"})
                                   for s in hits}}
        if cmd == "reload":
            return self.reload(req.get("path"))
        if "." in cmd:
            prefix, rest = cmd.split(".", 1)
            target = self.sources.get(prefix) or next(
                (s for s in self.sources.values() if s.kind == prefix), None)
            if target is not None:
                args = {k: v for k, v in req.items() if k != "cmd"}
                try:
                    return {"name": target.name, "result": target.command(cmd, args)}
                except ControlError as first:
                    if "has no command" not in str(first):
                        raise
                    return {"name": target.name, "result": target.command(rest, args)}
        raise ControlError(f"unknown command {cmd!r}; commands: " + ", ".join(COMMANDS))

    def _layer(self, name: str) -> Layer:
        return next(lay for lay in self.fusion.layers if lay.name == name)

    def _stop_if_disabled(self, name: str) -> None:
        with self.lock:
            if not self._layer(name).enabled and name in self.sources:
                self.sources[name].stop()

    def _layer_changes(self, name: str, req: dict) -> dict[str, Any]:
        changes: dict[str, Any] = {}
        known = {"priority", "weight", "mode", "mask", "fade_ms", "stale_ms", "enabled"}
        for k, v in req.items():
            if k in ("cmd", "name"):
                continue
            if k not in known:
                raise ControlError(f"source.set: unknown key {k!r}; allowed: " + ", ".join(sorted(known)))
            path = f"source.set.{k}"
            if k == "priority":
                if not isinstance(v, int) or isinstance(v, bool) or not -1000 <= v <= 1000:
                    raise ControlError(f"{path}: got {v!r}; allowed: an integer in -1000 .. 1000")
                changes["priority"] = v
            elif k == "weight":
                if not isinstance(v, (int, float)) or isinstance(v, bool) or not 0 <= v <= 1:
                    raise ControlError(f"{path}: got {v!r}; allowed: a number in 0 .. 1")
                changes["weight"] = float(v)
            elif k == "mode":
                if v not in ("override", "additive"):
                    raise ControlError(f"{path}: got {v!r}; allowed: 'override' or 'additive'")
                changes["mode"] = v
            elif k == "mask":
                if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
                    raise ControlError(f"{path}: got {v!r}; allowed: a list of region or channel names")
                changes["mask"] = channels.mask_for(v, path)
            elif k in ("fade_ms", "stale_ms"):
                if not isinstance(v, (int, float)) or isinstance(v, bool) or v < 0 or v > 3.6e6:
                    raise ControlError(f"{path}: got {v!r}; allowed: milliseconds in 0 .. 3600000")
                changes[k.replace("_ms", "_s")] = float(v) / 1000.0
            elif k == "enabled":
                if not isinstance(v, bool):
                    raise ControlError(f"{path}: got {v!r}; allowed: true or false")
                changes["enabled"] = v
        if not changes:
            raise ControlError("source.set: nothing to change; give priority, weight, mode, mask, fade_ms or stale_ms")
        return changes

    # ---- reload --------------------------------------------------------------------------------
    def reload(self, path: str | None = None) -> dict[str, Any]:
        """Reload the config file; keeps unchanged sinks (and their subscribers) and sources."""
        path = path or self.config_path
        try:
            new = config_mod.load(path, overrides=self.config_overrides)
        except ConfigErrors as err:
            self.last_reload_error = str(err)
            log.error("reload rejected, keeping the running config: %s", err)
            self.count("engine", "reload_errors")
            raise
        self.apply_config(new)
        self.config_path = path
        self.last_reload_error = None
        self.count("engine", "reloads")
        log.info("config reloaded from %s", path or "the embedded default")
        return {"reloaded": path or "<embedded default>", "sources": list(new.sources), "sinks": list(new.sinks)}

    def apply_config(self, new: Config) -> None:
        with self.lock:
            old = self.config
            for name, spec in old.sources.items():
                if name not in new.sources or new.sources[name].options != spec.options \
                        or new.sources[name].cls is not spec.cls \
                        or new.sources[name].layer.isolate != spec.layer.isolate:
                    self.sources.pop(name).stop()
            for name, spec in new.sources.items():
                if name not in self.sources:
                    self._start_source(spec)
                elif spec.layer.enabled:
                    self.sources[name].start()
            self.fusion.set_layers([layer_from(s) for s in new.sources.values()])
            for name, spec in old.sinks.items():
                if name not in new.sinks or new.sinks[name].options != spec.options \
                        or new.sinks[name].kind != spec.kind:
                    self.sinks.pop(name).close()
                    self._sink_retry.pop(name, None)
            for name, spec in new.sinks.items():
                if name not in self.sinks:
                    self._open_sink(spec)
            self.config = new
        if self.reload_hook is not None:
            self.reload_hook(new)


__all__ = ["Engine", "COMMANDS", "layer_from"]
