"""faced ctl and faced monitor against a real daemon; the embedded default on its real ports."""

import functools
import json
import os
import signal
import socket
import subprocess
import sys

import pytest

from faced.client import Subscriber
from faced.testing import DaemonProcess, die_with_parent, free_port
from support.cli import faced_cli


cli = functools.partial(faced_cli, timeout=30)


def test_ctl_cli_round_trip():
    with DaemonProcess(disable=("idle",), extra="[sources.constant]\nfade_ms = 0\n") as d, \
            d.subscriber(("frame",)) as sub:
        ep = ["--endpoint", d.control_endpoint]
        r = cli("ctl", *ep, "constant", "jawOpen=0.5", "mouthSmile_L=0.25")
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout)["weights"] == {"jawOpen": 0.5, "mouthSmileLeft": 0.25}
        assert sub.wait_for(lambda f: f["weights"]["jawOpen"] == 0.5 and f["weights"]["mouthSmileLeft"] == 0.25, 3)
        r = cli("ctl", *ep, "set", "constant", "--weight", "0.5", "--mask", "mouth,jaw")
        assert r.returncode == 0 and json.loads(r.stdout)["layer"]["weight"] == 0.5
        assert sub.wait_for(lambda f: f["weights"]["jawOpen"] == 0.25, 3)
        r = cli("ctl", *ep, "status")
        st = json.loads(r.stdout)["status"]
        assert st["sources"]["constant"]["weight"] == 0.5 and st["rate_hz"] == 60.0
        r = cli("ctl", *ep, "disable", "nosuch")
        assert r.returncode == 1 and json.loads(r.stdout)["error"].startswith(
            "source.disable.name: got 'nosuch'; allowed: a configured source")
        r = cli("ctl", *ep, "raw", '{"cmd": "help"}')
        assert "source.set" in json.loads(r.stdout)["commands"]
        r = cli("ctl", *ep, "send", "source.command", "name=constant", "command=clear")
        assert r.returncode == 0, r.stdout
        assert sub.wait_for(lambda f: f["weights"]["jawOpen"] == 0.0, 3)


def test_ctl_without_daemon_says_so():
    from faced.testing import free_port

    r = cli("ctl", "--endpoint", f"tcp://127.0.0.1:{free_port()}", "--timeout", "0.5", "status")
    assert r.returncode == 2 and "no reply" in r.stderr and "is faced running?" in r.stderr


def test_monitor_once_shows_bars_drivers_and_rate():
    with DaemonProcess(disable=("idle",), extra="[sources.constant]\nfade_ms = 0\nweights = { jawOpen = 0.5 }\n") as d:
        r = cli("monitor", "--endpoint", d.zmq_endpoint, "--once")
        assert r.returncode == 0, r.stderr
        out = r.stdout
        assert "fps" in out and "jaw:constant" in out
        line = next(ln for ln in out.splitlines() if ln.startswith("jawOpen"))
        assert "#" * 15 + "." * 15 in line and "0.50" in line


def _port_free(port):
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
            return True
        except OSError:
            return False


def test_embedded_default_needs_no_config_file(tmp_path):
    """`faced run` with no file: the README's first command, on the documented ports."""
    if not all(_port_free(p) for p in (5570, 5571)):
        pytest.skip("the default ports are taken on this machine")
    env = {**os.environ, "XDG_STATE_HOME": str(tmp_path), "XDG_CONFIG_HOME": str(tmp_path)}
    proc = subprocess.Popen([sys.executable, "-m", "faced", "run"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, env=env, start_new_session=True,
                            preexec_fn=die_with_parent())
    try:
        with Subscriber("tcp://127.0.0.1:5570") as sub:
            f = sub.next_frame(timeout=30)
            assert f is not None and len(f["weights"]) == 52
            st = sub.next_status(timeout=5)
            assert {"idle", "constant", "external"} <= set(st["sources"])
    finally:
        os.kill(proc.pid, signal.SIGTERM)
        out = proc.communicate(timeout=15)[0].decode()
    assert proc.returncode == 0, out
    assert "faced running: 60 Hz" in out


def test_latest_frame_skips_what_a_slow_reader_left_queued():
    # A reader that stopped reading while the daemon published: next_frame hands it the oldest
    # queued frame, latest_frame the newest (everything older skipped), then the live ones.
    with DaemonProcess() as d, d.subscriber(("frame",)) as slow, d.subscriber(("frame",)) as fast:
        first = slow.next_frame(10)
        assert first is not None
        seen = fast.wait_for(lambda f: f["seq"] >= first["seq"] + 30, 20)
        assert seen is not None
        oldest = slow.next_frame(1)
        assert oldest is not None and oldest["seq"] < first["seq"] + 5, (first["seq"], oldest["seq"])
        newest = slow.latest_frame(1)      # the backlog (~30 frames) skipped, not read one by one
        assert newest is not None and newest["seq"] > oldest["seq"] + 10, (oldest["seq"], newest["seq"], seen["seq"])
        after = slow.next_frame(2)         # nothing older was left queued: the very next frame
        assert after is not None and after["seq"] == newest["seq"] + 1, (newest["seq"], after["seq"])
        assert slow.errors == 0


def test_ctl_send_hex_digits_reach_rig_hid_report_as_hex():
    """``faced ctl send rig.hid_report hex=10`` sends the JSON number 10 (key=JSON); the
    command took only text and refused it ('give hex = ...'), while descriptor took numbers."""
    with DaemonProcess(disable=("idle",)) as d:
        ep = ["--endpoint", d.control_endpoint]
        as_number = cli("ctl", *ep, "send", "rig.hid_report", "hex=10", "profile=dualshock4")
        as_text = cli("ctl", *ep, "send", "rig.hid_report", 'hex="10"', "profile=dualshock4")
        assert json.loads(as_text.stdout)["ok"], as_text.stdout
        assert json.loads(as_number.stdout) == json.loads(as_text.stdout), as_number.stdout
        r = cli("ctl", *ep, "send", "rig.hid_report", "hex=1.5")
        assert r.returncode == 1 and json.loads(r.stdout)["error"] == (
            "rig.hid_report: hex = 1.5; allowed: the bytes in hex, as text ('01 80 80 ...')"), r.stdout


def test_ctl_actions_refuse_arguments_they_do_not_take():
    """``faced ctl reload a.toml b.toml`` reloaded a.toml, ``faced ctl calibrate now`` and
    ``status extra`` sent their command: the rest was dropped without a word (``rig switch a
    b`` said 'expected key=value, got 'a'')."""
    ep = ["--endpoint", f"tcp://127.0.0.1:{free_port()}", "--timeout", "0.2"]   # nothing listens: never sent
    for args, says in [(["status", "extra"], "faced ctl status: takes no arguments; got 'extra'"),
                       (["calibrate", "now"], "faced ctl calibrate: takes no arguments; got 'now'"),
                       (["reload", "a.toml", "b.toml"],
                        "faced ctl reload: takes at most one PATH; got 'a.toml b.toml'"),
                       (["rig", "switch", "a", "b"],
                        "faced ctl rig switch: give one NAME (a rig name, a rig file, next or prev); got 'a b'")]:
        r = cli("ctl", *ep, *args)
        assert r.returncode == 1 and r.stderr.strip() == says, (args, r.returncode, r.stderr)
