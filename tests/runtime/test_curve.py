"""Remote use is authenticated: CURVE on the control endpoint and the frame publisher
(real libzmq CURVE handshakes on loopback), check-config refuses a non-loopback bind
without it, and OSC /faced/... control is taken only from the allowed senders."""

import json
import socket
import subprocess
import sys
import time

from pythonosc.osc_message_builder import OscMessageBuilder

from faced import config
from faced.client import Control, ControlTimeout, Subscriber
from faced.testing import DaemonProcess


def test_allowed_client_gets_frames_and_replies_others_get_nothing(keys, curve_daemon):
    alice = keys.client("alice")
    mallory = keys.client("mallory", allow=False)
    d = curve_daemon(alice, extra=keys.toml())
    with Subscriber(d.zmq_endpoint, ("frame",), curve=alice) as sub:
        assert sub.next_frame(timeout=5.0) is not None, d.log()
    with Control(d.control_endpoint, curve=alice) as c:
        r = c.request("status")
        assert r["ok"] and r["status"]["seq"] > 0

    # an unknown key and a client without CURVE get no frame and no reply
    for who in (mallory, None):
        with Subscriber(d.zmq_endpoint, ("frame",), curve=who) as sub:
            assert sub.next_frame(timeout=2.0) is None
        with Control(d.control_endpoint, timeout=1.5, curve=who) as c:
            try:
                c.request("status")
            except ControlTimeout:
                pass
            else:
                raise AssertionError(f"control answered a client with key {who!r}")

    # a key copied into the allow-list directory is taken without a restart
    keys.allow("mallory")
    deadline = time.monotonic() + 10
    got = None
    while got is None and time.monotonic() < deadline:
        with Subscriber(d.zmq_endpoint, ("frame",), curve=mallory) as sub:
            got = sub.next_frame(timeout=1.0)
    assert got is not None, "a newly allowed key should get frames"
    assert d.proc.poll() is None


def test_cli_clients_take_keys(keys, curve_daemon):
    alice = keys.client("alice")
    d = curve_daemon(alice, extra=keys.toml())
    sec = str(keys.root / "clients" / "alice.key_secret")
    base = [sys.executable, "-m", "faced"]
    out = subprocess.run(base + ["ctl", "--endpoint", d.control_endpoint, "--curve-key", sec,
                                 "--server-key", keys.server_public, "status"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["status"]["seq"] > 0
    out = subprocess.run(base + ["monitor", "--once", "--endpoint", d.zmq_endpoint, "--curve-key", sec,
                                 "--server-key", keys.server_public], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "faced monitor  seq" in out.stdout, out.stderr
    # without keys: a timeout that says what may be missing
    out = subprocess.run(base + ["ctl", "--endpoint", d.control_endpoint, "--timeout", "1", "status"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "--curve-key" in out.stderr, out.stderr
    out = subprocess.run(base + ["ctl", "--endpoint", d.control_endpoint, "--curve-key", sec, "status"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "--server-key" in out.stderr, out.stderr


def test_check_config_refuses_remote_bind_without_curve(tmp_path, keys):
    f = tmp_path / "remote.toml"
    f.write_text('[control]\nendpoint = "tcp://0.0.0.0:5571"\n[sinks.zmq]\nendpoints = ["tcp://*:5570"]\n')
    errs = {e.path: e for e in config.check_file(f)}
    assert set(errs) == {"control.endpoint", "sinks.zmq.endpoints"}, errs
    assert "control.curve_secret_key" in errs["control.endpoint"].allowed
    assert "sinks.zmq.curve_clients" in errs["sinks.zmq.endpoints"].allowed
    out = subprocess.run([sys.executable, "-m", "faced", "check-config", str(f)], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 1 and "control.endpoint: got 'tcp://0.0.0.0:5571'" in out.stdout, out.stdout

    for ep, local in (("tcp://127.0.0.1:1", True), ("tcp://[::1]:1", True), ("tcp://localhost:1", True),
                      ("ipc:///tmp/x", True), ("tcp://eth0:1", False), ("tcp://192.168.1.2:1", False),
                      ("tcp://[::]:1", False), ("tcp://example.org:1", False)):
        f.write_text(f'[control]\nendpoint = "{ep}"\n')
        assert (config.check_file(f) == []) is local, ep

    f.write_text(keys.toml().replace("[control]\n", '[control]\nendpoint = "tcp://0.0.0.0:5571"\n')
                 .replace("[sinks.zmq]\n", '[sinks.zmq]\nendpoints = ["tcp://*:5570"]\n'))
    assert config.check_file(f) == []
    # half a CURVE setting, a public key given as the secret one, a missing directory
    f.write_text(f'[control]\nendpoint = "tcp://0.0.0.0:5571"\ncurve_secret_key = "{keys.server_public}"\n'
                 f'curve_clients = "{tmp_path}/nowhere"\n[sinks.zmq]\ncurve_clients = "{keys.allowed}"\n')
    errs = {e.path: e for e in config.check_file(f)}
    assert set(errs) == {"control.curve_secret_key", "sinks.zmq.curve_secret_key"}, errs
    assert "no secret key" in errs["control.curve_secret_key"].allowed


def _osc(address, *args):
    b = OscMessageBuilder(address=address)
    for a in args:
        b.add_arg(a)
    return b.build().dgram


def test_osc_control_only_from_allowed_senders_vmc_from_anyone():
    # 127.0.0.2 plays "another host on the LAN": only 127.0.0.1 may send /faced/... control
    extra = '[osc_input]\ncontrol_from = ["127.0.0.1/32"]\n[sources.external]\nstale_ms = 60000\n'
    with DaemonProcess(extra=extra, disable=("idle",)) as d, d.subscriber(("frame",)) as sub:
        lan = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        lan.bind(("127.0.0.2", 0))
        try:
            lan.sendto(_osc("/faced/source/disable", "rig"), ("127.0.0.1", d.osc_in_port))
            lan.sendto(_osc("/VMC/Ext/Blend/Val", "jawOpen", 0.7), ("127.0.0.1", d.osc_in_port))
            lan.sendto(_osc("/VMC/Ext/Blend/Apply"), ("127.0.0.1", d.osc_in_port))
            f = sub.wait_for(lambda fr: abs(fr["weights"]["jawOpen"] - 0.7) < 1e-6, timeout=5.0)
            assert f is not None, d.log()
        finally:
            lan.close()
        st = d.ctl("status")["status"]
        assert st["counters"]["osc_input"]["control_refused"] == 1
        assert st["sources"]["rig"]["enabled"] is True
        assert "refused" in d.log() and "127.0.0.2" in d.log()
        d.send_osc(_osc("/faced/source/disable", "rig"))   # from 127.0.0.1: taken
        deadline = time.monotonic() + 5
        while d.ctl("status")["status"]["sources"]["rig"]["enabled"] and time.monotonic() < deadline:
            time.sleep(0.05)
        assert d.ctl("status")["status"]["sources"]["rig"]["enabled"] is False


def test_faced_keys_makes_a_pair_and_never_replaces_one(tmp_path):
    import stat

    import zmq.auth

    base = [sys.executable, "-m", "faced", "keys", str(tmp_path / "k"), "--name", "studio"]
    out = subprocess.run(base, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    pub, sec = tmp_path / "k" / "studio.key", tmp_path / "k" / "studio.key_secret"
    assert stat.S_IMODE(sec.stat().st_mode) == 0o600
    p1, s1 = zmq.auth.load_certificate(str(sec))
    p2, s2 = zmq.auth.load_certificate(str(pub))
    assert p1 == p2 and len(s1) == 40 and s2 is None
    before = sec.read_bytes()
    out = subprocess.run(base, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "never replaces a key" in out.stderr, out.stderr
    assert sec.read_bytes() == before
    out = subprocess.run(base[:-1] + ["../evil"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "--name" in out.stderr, out.stderr
