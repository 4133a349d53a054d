"""Config files a user may really have: not UTF-8 (a Latin-1 comment, a binary file saved
as .toml), several problems in one table.  check-config names each, a running daemon
refuses the reload with the reason and keeps publishing."""


import pytest

from faced import config
from faced.errors import ConfigErrors
from faced.testing import DaemonProcess
from support.cli import faced_cli as run_cli


LATIN1 = "# caf\u00e9 config\n[daemon]\nrate_hz = 30\n".encode("latin-1")


def test_check_config_names_a_file_that_is_not_utf8(tmp_path):
    f = tmp_path / "latin1.toml"
    f.write_bytes(LATIN1)
    r = run_cli("check-config", str(f))
    assert r.returncode == 1, r.stderr
    assert "Traceback" not in r.stderr, r.stderr
    assert f"<file>: got '{f}'; allowed: UTF-8 text (TOML); line 1 has the byte b'\\xe9'" in r.stdout, r.stdout


def test_every_problem_of_one_layer_is_named():
    with pytest.raises(ConfigErrors) as ei:
        config.load(user={"sources": {"idle": {"weight": 2, "fade_ms": -1, "mask": ["eyes", "nope"]}}})
    paths = sorted(e.path for e in ei.value.errors)
    assert paths == ["sources.idle.fade_ms", "sources.idle.mask[1]", "sources.idle.weight"], paths


def test_reload_of_a_file_that_is_not_utf8_is_refused_and_publishing_goes_on(seq_recorder):
    with DaemonProcess() as d:
        rec = seq_recorder(d.zmq_endpoint)
        assert rec.wait_frames(5)
        first = rec.seqs[0]
        bad = d.dir / "latin1.toml"
        bad.write_bytes(LATIN1)
        reply = d.ctl("reload", path=str(bad))
        assert not reply["ok"]
        assert reply["error"].startswith("reload rejected, the running config stays: <file>: allowed: UTF-8 text"), \
            reply
        st = d.ctl("status")["status"]
        assert st["counters"]["engine"]["reload_errors"] == 1, st["counters"]
        assert st["counters"]["control"].get("internal_errors", 0) == 0, st["counters"]
        assert rec.wait_frames(30, timeout=10)
        assert [g for g in rec.gaps() if g[0] >= first] == []


def test_an_unknown_rig_is_named_once():
    with pytest.raises(ConfigErrors) as ei:
        config.load(user={"sources": {"rig": {"rig": "nosuch"}}})
    (err,) = ei.value.errors
    assert str(err).startswith("sources.rig.rig: got 'nosuch'; allowed: a rig name (chewing, emotions)"), str(err)
    assert "allowed: rig:" not in str(err)


def test_audiovisual_is_the_lipsync_sources_mode():
    # on another source it fused that source as if it were audio, with no camera to weigh it against
    with pytest.raises(ConfigErrors) as ei:
        config.load(user={"sources": {"webcam": {"mode": "audiovisual"}}})
    assert [str(e) for e in ei.value.errors] == [
        "sources.webcam.mode: got 'audiovisual'; allowed: 'override' or 'additive' (audiovisual fuses a lipsync "
        "source with the webcam)"]
    config.load(user={"sources": {"lipsync": {"mode": "audiovisual"}}})
    with DaemonProcess() as d:
        reply = d.ctl("source.set", name="idle", mode="audiovisual")
        assert not reply["ok"] and reply["error"].startswith("source.set.mode: got 'audiovisual' for 'idle' (idle)")
        assert d.ctl("source.set", name="lipsync", mode="audiovisual")["ok"]
        assert {s["name"]: s["layer"]["mode"] for s in d.ctl("sources")["sources"]}["idle"] == "additive"


@pytest.mark.parametrize("data, path, allowed", [
    ({"control": {"endpoint": "tcp://127.0.0.1:5570"}}, "sinks.zmq.endpoints[0]",
     "an endpoint nothing else binds (control.endpoint binds it)"),
    ({"sinks": {"z2": {"kind": "zmq", "endpoints": ["tcp://127.0.0.1:5570"]}}}, "sinks.z2.endpoints[0]",
     "an endpoint nothing else binds (sinks.zmq.endpoints[0] binds it)"),
    ({"osc_input": {"port": 39539}}, "sinks.vmc.targets[0]",
     "a receiver's address, not faced's own OSC input (osc_input.port = 39539): the daemon would take its own "
     "frames back as input"),
    ({"osc_input": {"host": "0.0.0.0", "port": 39541}, "sinks": {"vmc": {"targets": ["localhost:39541"]}}},
     "sinks.vmc.targets[0]", "a receiver's address, not faced's own OSC input (osc_input.port = 39541)"),
], ids=["control-and-zmq", "two-zmq-sinks", "vmc-to-own-osc-input", "localhost-to-wildcard"])
def test_parts_that_would_collide_are_named(data, path, allowed):
    # the second bind failed forever at run time; a VMC sink aimed at the OSC input fed the daemon its own
    # frames, the external layer (priority 45) then over the rig, the idle motion and the webcam
    with pytest.raises(ConfigErrors) as ei:
        config.load(user=data)
    (err,) = ei.value.errors
    assert err.path == path and err.allowed.startswith(allowed), str(err)


def test_a_vmc_receiver_on_another_host_or_port_is_fine():
    config.load(user={"osc_input": {"port": 39540}, "sinks": {"vmc": {"targets": ["127.0.0.1:39539",
                                                                                  "192.0.2.7:39540"]}}})
