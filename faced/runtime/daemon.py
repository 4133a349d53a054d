"""The daemon: engine + tick loop + control endpoint + OSC input + service glue.

``Daemon(config).run()`` blocks until SIGTERM/SIGINT; SIGHUP reloads the config file
(an invalid reload keeps the running config and logs why).  Endpoints that cannot be
bound (a port already in use) are reported and retried; the tick loop keeps publishing.
A reload that moves the control endpoint or the OSC input to another port restarts it on
the main thread; the old one keeps serving until the new one binds.
"""

from __future__ import annotations

import logging
import signal
import sys
import threading
import time

from faced.config import Config
from faced.errors import DeviceError, FacedError
from faced.runtime.control import ControlServer
from faced.runtime.engine import Engine
from faced.runtime.loop import TickLoop
from faced.runtime.osc_input import Carry, OscInput
from faced.runtime.service import Notifier
from faced.runtime.stats import LoopStats

log = logging.getLogger("faced.daemon")


class Daemon:
    def __init__(self, cfg: Config, overrides: dict | None = None) -> None:
        self.config = cfg
        d = cfg.daemon
        stats = LoopStats(int(d.rate_hz * d.stats_window_s))
        self.engine = Engine(cfg, overrides=overrides, on_reload=self._on_reload, stats=stats)
        self.notifier = Notifier()
        self.loop = TickLoop(self.engine.tick, d.rate_hz, on_tick=self.notifier.watchdog_due, stats=stats,
                             fresh=self.engine.fresh, publish=d.publish, max_rate_hz=d.max_rate_hz,
                             on_error=lambda: self.engine.count("engine", "tick_errors"))
        self.engine.on_fresh = self.loop.notify  # fresh data is published on the source's thread
        self.control: ControlServer | None = None
        self.osc_in: OscInput | None = None
        self._osc_carry: Carry | None = None   # a replaced OSC input's leftovers, while the new one cannot bind
        self._stop = threading.Event()
        self._reload = threading.Event()
        self._retry: dict[str, float] = {}
        # endpoints a reload moved; restarted on the main thread (a reload asked for over the
        # control endpoint or the OSC input runs on that endpoint's own thread, which cannot join itself)
        self._moved: set[str] = set()
        self._moved_lock = threading.Lock()

    # endpoints that may fail to bind are retried from the main thread; one a reload moved to
    # another address keeps serving at the old one until the new one binds
    def _start_control(self, rebind_s: float = 0.0) -> None:
        c, old = self.config.control, self.control
        if old is not None and (not c.enabled or _port(old.endpoint) == _port(c.endpoint)):
            old.stop()   # off, or the same address (CURVE switched on or off): the old one goes first
            self.control = old = None
        if not c.enabled:
            return
        srv = ControlServer(self.engine.handle, self.engine.counters, c.endpoint, c.curve_secret_key, c.curve_clients)
        try:
            srv.start(rebind_s)
        except DeviceError as err:
            self.engine.count("engine", "control_bind_errors")
            if "control" not in self._retry:
                log.error("%s; retrying every 2 s%s", err, f" (serving at {old.bound} until then)" if old else "")
            self._retry["control"] = time.monotonic() + 2.0
            return
        if old is not None:
            old.stop()
        self.control = srv
        self._retry.pop("control", None)
        log.info("control endpoint on %s", srv.bound)

    def _start_osc(self) -> None:
        """Start the OSC input, or replace it with one of new settings: the new one takes
        the old one's socket (the same address) or the datagrams left in its buffer, and
        its queued /faced/ requests, so a reload loses none of them."""
        o, old = self.config.osc_input, self.osc_in
        if old is not None and not o.enabled:
            old.stop()
            self.osc_in = old = None
        if not o.enabled:
            self._osc_carry = None
            return
        carry, self._osc_carry = self._osc_carry, None
        if old is not None and old.port == o.port:   # the same port: the old one must let go first
            carry = old.hand_over(keep_socket=old.host == o.host)
            self.osc_in = old = None
        srv = OscInput(self.engine.handle, self.engine.counters, o.host, o.port, o.max_datagram, o.external_source,
                       o.control_from)
        try:
            srv.start(carry)
        except DeviceError as err:
            self._osc_carry = carry   # taken by the next try
            self.engine.count("engine", "osc_bind_errors")
            if "osc" not in self._retry:
                log.error("%s; retrying every 2 s%s", err,
                          f" (listening on {old.host}:{old.bound_port} until then)" if old else "")
            self._retry["osc"] = time.monotonic() + 2.0
            return
        if old is not None:
            srv.adopt(old.hand_over(keep_socket=False))
        self.osc_in = srv
        self._retry.pop("osc", None)
        log.info("OSC input on %s:%d", o.host, srv.bound_port)

    def _on_reload(self, new: Config) -> None:
        old = self.config
        self.config = new
        nd, od = new.daemon, old.daemon
        if (nd.rate_hz, nd.publish, nd.max_rate_hz) != (od.rate_hz, od.publish, od.max_rate_hz):
            self.loop.set_rate(nd.rate_hz, nd.publish, nd.max_rate_hz)
        moved = {name for name, changed in (("control", new.control != old.control),
                                            ("osc", new.osc_input != old.osc_input)) if changed}
        if moved:
            with self._moved_lock:
                self._moved |= moved
            if threading.current_thread() is threading.main_thread():
                self._restart_moved()

    def _restart_moved(self) -> None:
        with self._moved_lock:
            moved, self._moved = self._moved, set()
        if "control" in moved:
            was = self.control.endpoint if self.control else None
            self._retry.pop("control", None)
            # the same address again: the old listener may still be closing in libzmq's I/O thread
            same = was is not None and _port(was) == _port(self.config.control.endpoint)
            self._start_control(rebind_s=2.0 if same else 0.0)
        if "osc" in moved:
            self._retry.pop("osc", None)
            self._start_osc()

    def start(self) -> None:
        # Device threads (trackers, audio) hold the GIL in bursts; a short switch interval
        # lets the tick thread take it back within half a millisecond instead of 5 ms.
        sys.setswitchinterval(0.0005)
        self.engine.start()
        self._start_control()
        self._start_osc()
        self.loop.start()
        n_src = len(self.engine.sources)
        self.notifier.ready(f"publishing at {self.config.daemon.rate_hz:g} Hz, {n_src} sources")
        log.info("faced running: %g Hz, sources %s, sinks %s", self.config.daemon.rate_hz,
                 ", ".join(self.engine.sources), ", ".join(self.engine.sinks))

    def stop(self) -> None:
        self.notifier.stopping()
        self.loop.stop()
        if self.control:
            self.control.stop()
        if self.osc_in:
            self.osc_in.stop()
        self.engine.stop()
        self.notifier.close()

    def request_stop(self, *_: object) -> None:
        self._stop.set()

    def request_reload(self, *_: object) -> None:
        self._reload.set()

    def run(self) -> int:
        signal.signal(signal.SIGTERM, self.request_stop)
        signal.signal(signal.SIGINT, self.request_stop)
        signal.signal(signal.SIGHUP, self.request_reload)
        self.start()
        try:
            while not self._stop.wait(min(0.2, self.config.daemon.status_interval_s / 4)):
                self.engine.prepare_status(time.monotonic())
                if self._reload.is_set():
                    self._reload.clear()
                    self.notifier.reloading()
                    try:
                        self.engine.reload()
                    except FacedError as err:  # logged by the engine; the running config stays
                        log.warning("SIGHUP reload: %s", err)
                    self.notifier.ready("reloaded")
                if self._moved:
                    self._restart_moved()
                now = time.monotonic()
                if "control" in self._retry and now >= self._retry["control"]:
                    self._start_control()
                if "osc" in self._retry and now >= self._retry["osc"]:
                    self._start_osc()
                if int(now) % 5 == 0:
                    self.notifier.status(f"seq {self.engine.seq}, missed {self.loop.stats.missed}")
        finally:
            log.info("stopping")
            self.stop()
        return 0


def _port(endpoint: str) -> str:
    """What two binds of one machine can collide on: a tcp endpoint's port, else the endpoint."""
    return endpoint.rsplit(":", 1)[-1] if endpoint.startswith("tcp://") else endpoint


__all__ = ["Daemon"]
