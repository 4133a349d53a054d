"""What a user mistypes on the command line of the clients (faced ctl, monitor, record,
view): a one-line message naming the argument, the value and what is allowed, a non-zero
exit, never a traceback.  None of these reach a daemon, so none is started."""

import socket

import pytest
from support.cli import faced_cli as cli


@pytest.mark.parametrize("args, message", [
    (("rig", "point", "a", "b"), "faced ctl rig point: got 'a b'; allowed: two numbers X Y"),
    (("rig", "point", "0.5"), "faced ctl rig point: got '0.5'; allowed: two numbers X Y"),
    (("raw", "{cmd: status}"), "faced ctl raw: '{cmd: status}' is not JSON (Expecting property name"),
])
def test_ctl_arguments_that_are_not_a_request(args, message):
    r = cli("ctl", "--endpoint", "tcp://127.0.0.1:9", *args)
    assert r.returncode == 1 and "Traceback" not in r.stderr, r.stderr
    assert message in r.stderr, r.stderr


@pytest.mark.parametrize("args, message", [
    (("ctl", "--endpoint", "localhost:5571", "status"), "faced ctl: error: cannot connect to 'localhost:5571'"),
    (("monitor", "--endpoint", "5570", "--once"), "faced monitor: error: cannot connect to '5570'"),
    (("record", "--zmq", "127.0.0.1:5570", "--out", "{out}", "--frames", "1"),
     "faced record: error: --zmq: cannot connect to '127.0.0.1:5570'"),
    (("view", "--zmq", "tcp//127.0.0.1:5570", "--port", "0"), "faced view: error: --zmq: got 'tcp//127.0.0.1:5570'"),
])
def test_an_endpoint_that_is_not_one_is_named(args, message, tmp_path):
    r = cli(*(a.format(out=tmp_path / "take.jsonl") for a in args))
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert message in r.stderr and "allowed:" in r.stderr and "tcp://HOST:PORT" in r.stderr, r.stderr


@pytest.mark.parametrize("args, message", [
    (("monitor", "--fps", "0"), "faced monitor: error: argument --fps: got '0'; allowed: a finite number > 0"),
    (("monitor", "--once", "--timeout", "nan"), "argument --timeout: got 'nan'; allowed: a finite number > 0"),
    (("ctl", "--timeout", "nan", "status"), "faced ctl: error: argument --timeout: got 'nan'; allowed:"),
    (("ctl", "--timeout", "-1", "status"), "faced ctl: error: argument --timeout: got '-1'; allowed:"),
    (("record", "--out", "{out}", "--wait", "-1"), "faced record: error: argument --wait: got '-1'; allowed:"),
])
def test_a_time_or_rate_that_is_not_positive_is_refused_at_once(args, message, tmp_path):
    # each would have tracebacked (ZeroDivisionError, ValueError) or waited forever
    r = cli(*(a.format(out=tmp_path / "take.jsonl") for a in args), timeout=30)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert message in r.stderr, r.stderr


def test_view_names_the_host_or_the_port_that_cannot_be_bound():
    # a host not on this machine was reported as '--port: got 0; allowed: a free port on ...'
    r = cli("view", "--host", "192.0.2.1", "--port", "0", timeout=30)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert "faced view: error: --host: got '192.0.2.1'; allowed: an address of this machine" in r.stderr, r.stderr
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        r = cli("view", "--port", str(port), timeout=30)
    assert r.returncode == 2 and f"faced view: error: --port: got {port}; allowed: a free port on 127.0.0.1" \
        in r.stderr, r.stderr


def test_process_names_an_unwritable_plot_before_the_work(tmp_path, speech48):
    # it processed the whole input and wrote --out, then failed on --plot
    out = tmp_path / "out.jsonl"
    r = cli("process", "--audio", str(speech48), "--out", str(out), "--plot", str(tmp_path / "no" / "p.png"),
            timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert f"faced process: error: --plot: got '{tmp_path / 'no' / 'p.png'}'; allowed: a writable image path" \
        in r.stderr, r.stderr
    assert not out.exists()
