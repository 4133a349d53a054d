"""Configuration: TOML (stdlib tomllib) -> validated, frozen config objects.

The embedded default (faced/defaults.toml) gives every key a value; a user file is merged
over it table by table.  Every problem is reported with its key path, the value and what
is allowed; unknown keys are errors.

Layout::

    [daemon]      rate_hz, status_interval_s, log_level, log_format, stats_window_s
    [control]     enabled, endpoint
    [osc_input]   enabled, host, port, max_datagram, external_source
    [sinks.NAME]  kind (default: NAME) + the sink kind's options
    [sources.NAME] kind (default: NAME) + layer keys (enabled, priority, mode, weight,
                   mask, fade_ms, stale_ms) + the source kind's options
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Literal

from faced import schema, sinks, sources
from faced.config_clash import check_collisions, check_hosts, endpoint_problem
from faced.core.fusion import LAYER_KEYS, Layer
from faced.errors import ConfigError, ConfigErrors
from faced.schema import opt


@dataclass(frozen=True)
class DaemonConfig:
    rate_hz: float = opt(60.0, "frames published per second", min=1.0, max=1000.0)
    status_interval_s: float = opt(1.0, "seconds between 'status' messages", min=0.05, max=3600.0)
    log_level: Literal["debug", "info", "warning", "error"] = opt("info", "log level")
    log_format: Literal["journal", "plain"] = opt(
        "journal", "journal: '<N>level: msg' lines for journald; plain: with timestamps")
    stats_window_s: float = opt(60.0, "window for the tick-timing statistics in status", min=1.0, max=3600.0)
    publish: Literal["on_data", "fixed"] = opt(
        "on_data", "on_data: a fresh sample (webcam, lip-sync, external, rig) is fused and published at once, "
        "the fixed tick fills in at rate_hz; fixed: only the fixed tick publishes")
    max_rate_hz: float = opt(240.0, "with publish = on_data, frames per second at most", min=1.0, max=2000.0)
    reload_min_interval_s: float = opt(0.05, "reloads closer together than this are refused (rate limit)",
                                       min=0.0, max=60.0)


@dataclass(frozen=True)
class ControlConfig:
    enabled: bool = opt(True, "serve the control endpoint")
    endpoint: str = opt("tcp://127.0.0.1:5571", "ZeroMQ REP endpoint for control requests")
    curve_secret_key: str = opt("", "the daemon's secret key file (faced keys); with curve_clients, clients "
                                "must authenticate with CURVE (needed for a non-loopback endpoint)")
    curve_clients: str = opt("", "directory of the public key files (NAME.key) of the clients allowed in")


@dataclass(frozen=True)
class OscInputConfig:
    enabled: bool = opt(True, "listen for OSC (VMC from other tools, /faced/... control)")
    host: str = opt("127.0.0.1", "address to listen on")
    port: int = opt(39540, "UDP port (39540 is the VMC Assistant port)", min=0, max=65535)
    max_datagram: int = opt(16384, "larger datagrams are rejected and counted", min=64, max=65507)
    external_source: str = opt("external", "the source that receives /VMC/Ext/Blend/* and Bone/Pos")
    control_from: list[str] = opt(["127.0.0.1", "::1"], "sender addresses or networks (CIDR) whose "
                                  "/faced/... control messages are taken; VMC data is taken from anyone")


@dataclass(frozen=True)
class SourceKeys:
    """The keys of a ``[sources.NAME]`` table besides its layer keys and the kind's options."""

    kind: str = opt("", "which adapter: idle, constant, external, webcam, rig, lipsync (defaults to the table name)")
    isolate: bool = opt(False, "run the source in its own process (trackers: no GIL contention with the "
                               "tick, a crash restarts only the source)")


@dataclass(frozen=True)
class SourceSpec:
    name: str
    kind: str
    layer: Layer
    options: Any
    cls: type = field(repr=False, compare=False, default=object)
    isolate: bool = False


@dataclass(frozen=True)
class SinkSpec:
    name: str
    kind: str
    options: Any
    cls: type = field(repr=False, compare=False, default=object)


@dataclass(frozen=True)
class Config:
    daemon: DaemonConfig
    control: ControlConfig
    osc_input: OscInputConfig
    sources: dict[str, SourceSpec]
    sinks: dict[str, SinkSpec]
    source_file: str | None = None
    raw: dict = field(default_factory=dict, repr=False, compare=False)


_LAYER_KEYS = set(LAYER_KEYS)
_SOURCE_KEYS = {f.name for f in dataclasses.fields(SourceKeys)}
_TOP_KEYS = {"daemon": DaemonConfig, "control": ControlConfig, "osc_input": OscInputConfig}


@functools.cache
def _default_data() -> dict:
    return tomllib.loads(resources.files("faced").joinpath("defaults.toml").read_text())


def default_data() -> dict:
    """The embedded default as plain data (parsed once; each caller gets its own copy)."""
    return copy.deepcopy(_default_data())


def merge(base: dict, over: dict) -> dict:
    """Deep-merge ``over`` into a copy of ``base`` (tables merge, other values replace)."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def parse_text(text: str, source: str = "<config>") -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigErrors([ConfigError("<toml>", source, f"valid TOML ({err})", source)]) from err


def read_file(path: str | Path) -> dict:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigErrors([ConfigError("<file>", str(p), f"a readable file ({err.strerror})")]) from err
    except UnicodeDecodeError as err:
        line = err.object[:err.start].count(b"\n") + 1
        raise ConfigErrors([ConfigError("<file>", str(p), f"UTF-8 text (TOML); line {line} has the byte "
                                        f"{err.object[err.start:err.start + 1]!r}")]) from err
    return parse_text(text, str(p))


def load(path: str | Path | None = None, overrides: dict | None = None,
         user: dict | None = None) -> Config:
    """Build the config: embedded defaults, then the file at ``path`` (or the data
    ``user``), then ``overrides`` (from command-line flags)."""
    data = default_data()
    src = None
    if path is not None:
        data = merge(data, read_file(path))
        src = str(path)
    if user is not None:
        data = merge(data, user)
    if overrides:
        data = merge(data, overrides)
    return build(data, src)


def _split_table(kind_cls: Any, table: dict, path: str, errors: list[ConfigError],
                 layer_defaults: dict | None = None) -> tuple[Layer | None, Any]:
    """Split a ``[sources.NAME]`` / ``[sinks.NAME]`` table into its layer (sources only)
    and the kind's options, each validated; ``kind`` and ``isolate`` are read by the caller."""
    opt_fields = {f.name for f in dataclasses.fields(kind_cls.Options)}
    layer_data = {**(layer_defaults or {})}
    opt_data = {}
    spec_keys = _SOURCE_KEYS if layer_defaults is not None else {"kind"}
    for k, v in table.items():
        if layer_defaults is not None and k in _LAYER_KEYS:
            layer_data[k] = v
        elif k in opt_fields:
            opt_data[k] = v
        elif k in spec_keys:
            continue
        else:
            allowed = sorted(opt_fields | spec_keys | (_LAYER_KEYS if layer_defaults is not None else set()))
            errors.append(ConfigError(f"{path}.{k}", v, "known keys: " + ", ".join(allowed) + " (unknown key)"))
    layer = None
    if layer_defaults is not None:
        name = path.split(".", 1)[1]
        try:
            layer = schema.build(Layer, {"name": name, **layer_data}, path)
        except ConfigErrors as err:
            errors.extend(err.errors)
        except ConfigError as err:  # the mask names an unknown region or channel
            errors.append(err)
        if layer_data.get("mode") == "audiovisual" and kind_cls.kind != "lipsync":
            errors.append(ConfigError(f"{path}.mode", "audiovisual", "'override' or 'additive' (audiovisual fuses "
                                      "a lipsync source with the webcam)"))
    try:
        options = schema.build(kind_cls.Options, opt_data, path)
    except ConfigErrors as err:
        errors.extend(err.errors)
        options = None
    except ConfigError as err:
        errors.append(ConfigError(f"{path}.{err.path}", err.value, err.allowed))
        options = None
    return layer, options


def build(data: dict, source_file: str | None = None) -> Config:
    """Validate plain data (defaults already merged) into a Config; ConfigErrors otherwise."""
    errors: list[ConfigError] = []
    for k in data:
        if k not in _TOP_KEYS and k not in ("sources", "sinks"):
            errors.append(ConfigError(k, data[k],
                                      "known tables: daemon, control, osc_input, sources, sinks (unknown key)"))
    top = {}
    for k, cls in _TOP_KEYS.items():
        try:
            v = data.get(k, {})
            if not isinstance(v, dict):
                raise ConfigErrors([ConfigError(k, v, "a table")])
            top[k] = schema.build(cls, v, k)
        except ConfigErrors as err:
            errors.extend(err.errors)
    srcs: dict[str, SourceSpec] = {}
    for name, table in (data.get("sources") or {}).items():
        path = f"sources.{name}"
        if not isinstance(table, dict):
            errors.append(ConfigError(path, table, "a table"))
            continue
        kind = table.get("kind", name) or name
        try:
            cls = sources.load(kind, f"{path}.kind")
        except ConfigError as err:
            errors.append(err)
            continue
        except ImportError as err:
            errors.append(ConfigError(f"{path}.kind", kind, f"an installed source kind ({err})"))
            continue
        defaults = cls.LAYER_DEFAULTS
        layer, options = _split_table(cls, table, path, errors,
                                      {k: v for k, v in defaults.items() if k in _LAYER_KEYS})
        try:
            keys = schema.build(SourceKeys, {**{k: v for k, v in defaults.items() if k in _SOURCE_KEYS},
                                             **{k: v for k, v in table.items() if k in _SOURCE_KEYS}}, path)
        except ConfigErrors as err:
            errors.extend(err.errors)
            continue
        if keys.isolate and not cls.ISOLATABLE:
            errors.append(ConfigError(f"{path}.isolate", True, f"false: the {kind} source computes its samples in "
                                      "the daemon; only sources that push from their own threads (webcam) can "
                                      "run in their own process"))
            continue
        if layer is not None and options is not None:
            srcs[name] = SourceSpec(name, kind, layer, options, cls, keys.isolate)
    snks: dict[str, SinkSpec] = {}
    for name, table in (data.get("sinks") or {}).items():
        path = f"sinks.{name}"
        if not isinstance(table, dict):
            errors.append(ConfigError(path, table, "a table"))
            continue
        kind = table.get("kind", name) or name
        try:
            cls = sinks.load(kind, f"{path}.kind")
        except ConfigError as err:
            errors.append(err)
            continue
        _, options = _split_table(cls, table, path, errors, None)
        if options is not None:
            snks[name] = SinkSpec(name, kind, options, cls)
    osc = top.get("osc_input")
    if osc is not None and osc.enabled and osc.external_source not in (data.get("sources") or {}):
        errors.append(ConfigError("osc_input.external_source", osc.external_source,
                                  "the name of a configured source (" + ", ".join(data.get("sources") or {}) + ")"))
    _check_remote_access(top.get("control"), top.get("osc_input"), snks, errors)
    check_collisions(top.get("control"), top.get("osc_input"), snks, errors)
    if errors:
        for e in errors:
            e.source = e.source or source_file
        raise ConfigErrors(errors)
    return Config(top["daemon"], top["control"], top["osc_input"], srcs, snks, source_file, data)


def _check_remote_access(control: ControlConfig | None, osc: OscInputConfig | None,
                         snks: dict[str, SinkSpec], errors: list[ConfigError]) -> None:
    """Control and frame endpoints reachable from other machines need CURVE (a key file
    and an allow-list directory, both given and usable); control_from must parse."""
    import ipaddress

    from faced.runtime import curve

    servers = [("control", [control.endpoint], control)] if control is not None and control.enabled else []
    servers += [(f"sinks.{n}", list(s.options.endpoints), s.options) for n, s in snks.items()
                if s.kind == "zmq" and s.options is not None]
    for path, endpoints, o in servers:
        for i, ep in enumerate(endpoints):
            problem = endpoint_problem(ep)
            if problem:
                errors.append(ConfigError("control.endpoint" if path == "control" else f"{path}.endpoints[{i}]",
                                          ep, problem))
        endpoints = [ep for ep in endpoints if not endpoint_problem(ep)]
        if o.curve_secret_key or o.curve_clients:
            if not (o.curve_secret_key and o.curve_clients):
                missing = "curve_clients" if o.curve_secret_key else "curve_secret_key"
                errors.append(ConfigError(f"{path}.{missing}", "", "set with the other curve_ key: the daemon's "
                                          "secret key file and the directory of allowed clients' public keys"))
                continue
            problem = curve.check_server_files(o.curve_secret_key, o.curve_clients, path)
            if problem:
                key = "curve_clients" if ".curve_clients:" in problem else "curve_secret_key"
                errors.append(ConfigError(f"{path}.{key}", getattr(o, key), "a key file and a directory made with "
                                          f"`faced keys` ({problem.split(': ', 1)[1]})"))
            continue
        for ep in endpoints:
            if not curve.is_local_endpoint(ep):
                setting = f"{path}.endpoint" if path == "control" else f"{path}.endpoints"
                errors.append(ConfigError(setting, ep, f"a loopback address (127.0.0.1, [::1], localhost, ipc://), "
                                          f"or set {path}.curve_secret_key and {path}.curve_clients "
                                          "(faced keys) so that only listed clients get in"))
    if osc is not None:
        for i, net in enumerate(osc.control_from):
            try:
                ipaddress.ip_network(net, strict=False)
            except ValueError:
                errors.append(ConfigError(f"osc_input.control_from[{i}]", net,
                                          "an IP address or network (192.168.1.20, 192.168.1.0/24, ::1)"))


def check_file(path: str | Path) -> list[ConfigError]:
    """Every problem in a config file (empty when it is valid), its hosts looked up here
    (config_clash.check_hosts: a target that does not resolve, an address not of this machine)."""
    try:
        cfg = load(path)
    except ConfigErrors as err:
        return err.errors
    errors = check_hosts(cfg.control, cfg.osc_input, cfg.sinks)
    for e in errors:
        e.source = str(path)
    return errors


__all__ = ["DaemonConfig",
           "ControlConfig",
           "OscInputConfig",
           "SourceKeys",
           "SourceSpec",
           "SinkSpec",
           "Config",
           "default_data",
           "merge",
           "parse_text",
           "read_file",
           "load",
           "build",
           "check_file"]
