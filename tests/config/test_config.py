"""Config loading: embedded defaults, precise errors with key paths, check-config, reload."""

import signal
import time

import pytest

from faced import config
from faced.errors import ConfigErrors
from faced.testing import DaemonProcess
from support.wait import until
from support.cli import faced_cli as run_cli


def test_embedded_default_needs_no_file():
    c = config.load()
    assert c.daemon.rate_hz == 60.0
    assert c.control.endpoint == "tcp://127.0.0.1:5571"
    assert c.osc_input.port == 39540
    assert c.sinks["zmq"].options.endpoints == ["tcp://127.0.0.1:5570"]
    assert c.sinks["vmc"].options.targets == ["127.0.0.1:39539"]
    assert {"idle", "constant", "external"} <= set(c.sources)
    assert c.sources["idle"].layer.mode == "additive"


def errors_of(data):
    with pytest.raises(ConfigErrors) as ei:
        config.load(user=data)
    return [str(e) for e in ei.value.errors]


def test_every_problem_is_reported_with_path_value_and_allowed():
    errs = errors_of({
        "daemon": {"rate_hz": 5000, "colour": "red"},
        "sources": {"idle": {"priority": "high", "blink_duration_s": -1, "mask": ["eyes", "elbows"]},
                    "constant": {"isolate": True},
                    "cam": {"kind": "telepathy"}},
        "sinks": {"vmc": {"targets": ["nohost"], "profile": "nobody"}},
        "extra_table": {},
    })
    text = "\n".join(errs)
    assert "daemon.rate_hz: got 5000.0; allowed: a number in 1.0 .. 1000.0" in text
    assert "daemon.colour: got 'red'; allowed: known keys:" in text
    assert "sources.idle.priority: got 'high'; allowed: an integer" in text
    assert "sources.idle.blink_duration_s: got -1.0; allowed: a number in 0.05 .. 2.0" in text
    assert "sources.idle.mask[1]: got 'elbows'" in text
    assert "sources.cam.kind: got 'telepathy'; allowed: one of" in text
    assert "targets[0]: got 'nohost'; allowed: host:port" in text
    assert "extra_table: got {}; allowed: known tables" in text
    assert "sources.constant.isolate: got True; allowed: false: the constant source computes" in text


def test_user_file_merges_over_defaults(tmp_path):
    f = tmp_path / "f.toml"
    f.write_text('[daemon]\nrate_hz = 240\n[sources.idle]\nsway = false\n[sinks.vmc]\nprofile = "vrm"\n')
    c = config.load(f)
    assert c.daemon.rate_hz == 240.0 and c.control.enabled
    assert c.sources["idle"].options.sway is False and c.sources["idle"].options.blink is True
    assert c.sinks["vmc"].options.profile == "vrm"


def test_check_config_cli(tmp_path):
    good = tmp_path / "good.toml"
    good.write_text("[daemon]\nrate_hz = 120\n")
    r = run_cli("check-config", str(good))
    assert r.returncode == 0 and "ok" in r.stdout
    bad = tmp_path / "bad.toml"
    bad.write_text('[daemon]\nrate_hz = "fast"\n[sources.idle]\nbogus = 1\n')
    r = run_cli("check-config", str(bad))
    assert r.returncode == 1
    assert "2 problem(s)" in r.stdout
    assert "daemon.rate_hz: got 'fast'; allowed: a number" in r.stdout
    assert "sources.idle.bogus: got 1; allowed: known keys:" in r.stdout
    broken = tmp_path / "broken.toml"
    broken.write_text("[daemon\n")
    r = run_cli("check-config", str(broken))
    assert r.returncode == 1 and "valid TOML" in r.stdout
    r = run_cli("check-config", str(tmp_path / "missing.toml"))
    assert r.returncode == 1 and "readable file" in r.stdout


def test_run_with_invalid_config_exits_with_reasons(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[osc_input]\nport = 70000\n")
    r = run_cli("run", "--config", str(bad))
    assert r.returncode == 2
    assert "osc_input.port: got 70000; allowed: a number in 0 .. 65535" in r.stderr


def test_version_and_help():
    r = run_cli("--version")
    assert r.returncode == 0 and r.stdout.startswith("faced ")
    r = run_cli("--help")
    assert r.returncode == 0
    for cmd in ("run", "ctl", "monitor", "check-config"):
        assert cmd in r.stdout


def test_sighup_reload_keeps_subscribers_and_rejects_invalid():
    with DaemonProcess(disable=("idle",),
                       extra="[sources.constant]\nfade_ms = 0\nweights = { jawOpen = 0.25 }\n") as d, \
            d.subscriber(("frame",)) as sub:
        assert sub.wait_for(lambda f: f["weights"]["jawOpen"] == 0.25, 3.0)
        d.extra = "[sources.constant]\nfade_ms = 0\nweights = { jawOpen = 0.75 }\n"
        d.config_path.write_text(d.config_text())
        d.signal(signal.SIGHUP)
        f = sub.wait_for(lambda f: f["weights"]["jawOpen"] == 0.75, 5.0)
        assert f is not None, d.log()  # the same SUB socket keeps receiving: no subscriber dropped
        seq_before = f["seq"]
        d.config_path.write_text("[daemon]\nrate_hz = -3\n")
        d.signal(signal.SIGHUP)
        # the signal is handled on the daemon's own time: wait for the rejection it logs
        assert until(lambda: "reload rejected, keeping the running config" in d.log(), 30), d.log()
        f = sub.next_frame(timeout=2.0)
        assert f["weights"]["jawOpen"] == 0.75 and f["seq"] > seq_before
        st = d.ctl("status")["status"]
        assert "daemon.rate_hz: got -3.0" in st["last_reload_error"]
        assert st["counters"]["engine"]["reload_errors"] == 1
        assert "reload rejected, keeping the running config" in d.log()
        time.sleep(0.05)     # daemon.reload_min_interval_s since that reload: not refused as too soon
        r = d.ctl("reload")
        assert r["ok"] is False and "daemon.rate_hz" in r["error"]


def test_no_source_option_shadows_a_layer_or_spec_key():
    """A source table holds layer keys, spec keys and the kind's options side by side, so a
    kind's option with a layer key's name (fade_ms, mask...) could never be set."""
    import dataclasses

    from faced import sources
    from faced.config import SourceKeys
    from faced.core.fusion import LAYER_KEYS

    reserved = set(LAYER_KEYS) | {f.name for f in dataclasses.fields(SourceKeys)}
    clashes = {kind: sorted(reserved & {f.name for f in dataclasses.fields(sources.load(kind).Options)})
               for kind in sources.kinds()}
    assert {k: v for k, v in clashes.items() if v} == {}
