"""The engine's one control path, on a real engine with the embedded default's sources
(no devices here, so the webcam, rig and microphone wait): every number is checked, the
layer keys have the config's bounds, unknown fields are errors, failures stay inside
their source, and reload reads only the daemon's own config folder."""

from __future__ import annotations

import math
from pathlib import Path

import msgpack
import numpy as np
import pytest

from faced import config
from faced.core.frame import Sample
from faced.core.fusion import Layer
from faced.runtime.engine import Engine
from faced.sources.base import Source


@pytest.fixture
def engine(tmp_path: Path):
    cfg_file = tmp_path / "faced.toml"
    cfg_file.write_text("[sinks.zmq]\nendpoints = []\n[sinks.vmc]\ntargets = []\n"
                        "[sources.webcam]\nenabled = false\n[sources.rig]\nenabled = true\n"
                        "[daemon]\nreload_min_interval_s = 0.0\n")
    eng = Engine(config.load(cfg_file))
    eng.start()
    try:
        yield eng
    finally:
        eng.stop()


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 1e300, 10**400])
def test_non_finite_and_huge_numbers_are_refused_and_status_still_works(engine, bad):
    for req in ({"cmd": "rig.point", "x": bad, "y": 0.5},
                {"cmd": "source.command", "name": "rig", "command": "point", "args": {"args": [bad, 0.0]}},
                {"cmd": "constant.set", "weights": {"jawOpen": bad}},
                {"cmd": "source.set", "name": "idle", "weight": bad}):
        reply = engine.handle(req)
        assert reply["ok"] is False, req
        assert "finite" in reply["error"] or "magnitude" in reply["error"], reply
    # nothing was put in a state that breaks the tick or status
    frame = engine.tick(1.0)
    assert np.isfinite(frame.values).all()
    st = engine.handle({"cmd": "status"})
    assert st["ok"], st
    assert st["status"]["counters"]["control"]["errors"] == 4


def test_a_nan_sent_over_msgpack_is_refused(engine):
    # msgpack carries NaN as a float64, exactly as a hostile client would send it
    req = msgpack.unpackb(msgpack.packb({"cmd": "rig.point", "x": float("nan"), "y": 0.5}))
    reply = engine.handle(req)
    assert not reply["ok"] and "x: got nan" in reply["error"]


def test_source_set_has_the_config_bounds(engine):
    # the same bounds as [sources.NAME] in a file (stale_ms >= 1, fade_ms <= 60000)
    for key, value, allowed in (("stale_ms", 0, "1.0 .. 3600000.0"), ("fade_ms", 3.6e6, "0.0 .. 60000.0"),
                                ("priority", 5000, "-1000 .. 1000"), ("mode", "blend", "'override'")):
        reply = engine.handle({"cmd": "source.set", "name": "idle", key: value})
        assert not reply["ok"]
        assert f"source.set.{key}: got {value!r}" in reply["error"] and allowed in reply["error"], reply
        with pytest.raises(config.ConfigErrors) as err:
            config.load(user={"sources": {"idle": {key: value}}})
        assert allowed in str(err.value)
    ok = engine.handle({"cmd": "source.set", "name": "idle", "fade_ms": 100, "mask": ["eyes"]})
    assert ok["ok"] and ok["layer"]["fade_ms"] == 100.0 and ok["layer"]["mask"] == ["eyes"]


def test_required_fields_are_named(engine):
    for cmd, field in (("source.enable", "name"), ("source.disable", "name"), ("source.command", "command")):
        reply = engine.handle({"cmd": cmd, "name": "rig"} if field == "command" else {"cmd": cmd})
        assert not reply["ok"] and f"{cmd}: '{field}' is required" in reply["error"], reply
        assert "internal error" not in reply["error"]


def test_unknown_fields_are_errors(engine):
    reply = engine.handle({"cmd": "reload", "args": {"path": "/etc/passwd"}})
    assert not reply["ok"] and "reload.args" in reply["error"] and "unknown key" in reply["error"]
    reply = engine.handle({"cmd": "source.enable", "name": "idle", "colour": "red"})
    assert not reply["ok"] and "source.enable.colour" in reply["error"]
    reply = engine.handle({"cmd": "calibrate", "frames": 3})
    assert not reply["ok"] and "takes no fields" in reply["error"]


def test_source_commands_are_routed_by_what_sources_declare(engine):
    assert engine.handle({"cmd": "constant.set", "weights": {"jawOpen": 0.4}})["weights"] == {"jawOpen": 0.4}
    engine.tick(2.0)
    frame = engine.tick(2.5)  # past the constant layer's fade-in
    assert frame.weights()["jawOpen"] == pytest.approx(0.4)
    reply = engine.handle({"cmd": "constant.explode"})
    assert not reply["ok"] and "its commands: clear, set" in reply["error"]
    reply = engine.handle({"cmd": "nosuchsource.point"})
    assert not reply["ok"] and "unknown command" in reply["error"]


def test_reload_reads_only_the_config_folder_and_never_echoes_values(engine, tmp_path):
    secret_dir = tmp_path / "elsewhere"
    secret_dir.mkdir()
    secret = secret_dir / "secret.toml"
    secret.write_text('[daemon]\nlog_level = "s3cr3t"\n')
    r1 = engine.handle({"cmd": "reload", "path": str(secret)})
    r2 = engine.handle({"cmd": "reload", "path": str(secret_dir / "missing.toml")})
    assert not r1["ok"] and "refused" in r1["error"]
    # the reply does not tell whether the file exists
    assert r1["error"].replace("secret", "missing") == r2["error"]
    assert not engine.handle({"cmd": "reload", "path": "../elsewhere/secret.toml"})["ok"]
    # a bad file inside the folder: keys and allowed values, but not the file's values
    (tmp_path / "bad.toml").write_text('[daemon]\nlog_level = "s3cr3t"\n')
    r3 = engine.handle({"cmd": "reload", "path": "bad.toml"})
    assert not r3["ok"] and "daemon.log_level" in r3["error"] and "s3cr3t" not in r3["error"]
    assert engine.config.daemon.log_level == "info"
    (tmp_path / "good.toml").write_text("[sinks.zmq]\nendpoints = []\n[sinks.vmc]\ntargets = []\n"
                                        "[daemon]\nrate_hz = 30\n")
    r4 = engine.handle({"cmd": "reload", "path": "good.toml"})
    assert r4["ok"], r4
    assert engine.config.daemon.rate_hz == 30


def test_reloads_are_rate_limited(tmp_path):
    f = tmp_path / "faced.toml"
    f.write_text("[sinks.zmq]\nendpoints = []\n[sinks.vmc]\ntargets = []\n[daemon]\nreload_min_interval_s = 60\n")
    eng = Engine(config.load(f))
    eng.start()
    try:
        assert eng.handle({"cmd": "reload"})["ok"]
        reply = eng.handle({"cmd": "reload"})
        assert not reply["ok"] and "rate-limited" in reply["error"] and "reload_min_interval_s" in reply["error"]
        assert eng.status()["counters"]["engine"]["reloads_refused"] == 1
    finally:
        eng.stop()


class _BrokenHealth(Source):
    """A negative control: an adapter whose health report and commands raise."""

    kind = "broken"
    COMMANDS = {"boom": "raises"}

    def _sample_at(self, now: float) -> Sample | None:
        return Sample.from_weights({"jawOpen": 0.9}, now)

    def _health(self) -> dict:
        raise RuntimeError("health exploded")

    def _command(self, name: str, args: dict) -> object:
        raise ZeroDivisionError("command exploded")


def test_a_failing_source_is_contained(engine):
    src = _BrokenHealth("broken")
    src.start()
    with engine.lock:
        engine.sources["broken"] = src
    reply = engine.handle({"cmd": "broken.boom"})
    assert not reply["ok"] and "ZeroDivisionError" in reply["error"]
    # a failing command is answered and counted; it does not switch the source off
    assert src.sample(2.5) is not None
    st = engine.status()["sources"]["broken"]    # the failing health report does fault it
    assert st["counters"]["command_errors"] == 1
    assert st["state"] == "error" and "exploded" in st["message"]
    # a faulted source yields nothing more: its layer (if it had one) fades out
    assert src.sample(3.0) is None
    engine.tick(3.0)


class _NaNSource(Source):
    """A negative control: NaN on its own channel until ``fixed``, garbage outside its mask."""

    kind = "nan"
    fixed = False

    def _sample_at(self, now: float) -> Sample | None:
        s = Sample.from_weights({"jawOpen": 0.7 if self.fixed else float("nan")}, now)
        s.values[0] = float("nan")  # eyeBlinkLeft: not in the mask
        return s


def test_nan_samples_are_dropped_and_the_source_recovers(engine):
    src = _NaNSource("nan")
    src.start()
    with engine.lock:
        engine.sources["nan"] = src
        engine.fusion.set_layers([*engine.fusion.layers, Layer("nan", priority=900, fade_ms=0)])
    frame = engine.tick(4.0)
    assert np.isfinite(frame.values).all()
    h = src.health()
    assert h["state"] == "error" and "non-finite" in h["message"]
    assert engine.status()["counters"]["engine"]["bad_samples"] == 1
    src.fixed = True  # good values on its channel; the NaN outside its mask is cleared
    frame = engine.tick(4.1)
    assert np.isfinite(frame.values).all()
    assert frame.weights()["jawOpen"] == pytest.approx(0.7)
    assert src.health()["state"] == "ok"


class _ReusingSource(Source):
    """Hands out the same arrays tick after tick (as a constant source does): good ones,
    bad ones, or the good ones again with a bad time."""

    kind = "reuse"
    GOOD = Sample.from_weights({"jawOpen": 0.4}, 0.0)
    BAD = Sample.from_weights({"jawOpen": float("nan")}, 0.0)
    which = "good"

    def _sample_at(self, now: float) -> Sample | None:
        base = self.BAD if self.which == "bad" else self.GOOD
        return Sample(base.values, base.mask, float("nan") if self.which == "bad_t" else now)


def test_a_sample_reusing_checked_arrays_is_still_checked_after_a_bad_one(engine):
    src = _ReusingSource("reuse")
    src.start()
    with engine.lock:
        engine.sources["reuse"] = src
        engine.fusion.set_layers([*engine.fusion.layers, Layer("reuse", priority=900, fade_ms=0)])
    bad = engine.counters.snapshot().get("engine", {}).get("bad_samples", 0)
    for k, (which, state, jaw) in enumerate([("good", "ok", 0.4), ("good", "ok", 0.4), ("bad", "error", None),
                                            ("good", "ok", 0.4), ("bad_t", "error", None), ("good", "ok", 0.4)]):
        src.which = which
        frame = engine.tick(5.0 + 0.1 * k)
        assert np.isfinite(frame.values).all()
        assert src.health()["state"] == state, which
        if jaw is not None:
            assert frame.weights()["jawOpen"] == pytest.approx(jaw)
        else:
            assert frame.alphas["reuse"] == 0.0       # dropped: the layer is off (fade 0)
    assert engine.counters.snapshot()["engine"]["bad_samples"] == bad + 2


def test_a_huge_number_is_named_with_its_command():
    """'stale_ms: got 1e+20' did not say which command's stale_ms."""
    from faced.testing import DaemonProcess

    with DaemonProcess(disable=("idle",)) as d:
        reply = d.ctl("source.set", name="idle", stale_ms=1e20)
        assert reply == {"ok": False, "error": "source.set.stale_ms: got 1e+20; allowed: a finite number of "
                                               "magnitude <= 1e+12"}, reply
        reply = d.ctl("constant.set", weights={"jawOpen": 1e300})
        assert reply["error"].startswith("constant.set.weights.jawOpen: got 1e+300; allowed: a finite"), reply
