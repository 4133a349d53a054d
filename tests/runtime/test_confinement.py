"""Control is confined (issue 13 item 2) and every request gets a clear answer (item 1):
checked against a running daemon.  Both are the engine's (the lead's room); what has not
landed yet is marked xfail(strict), so it turns red the day it does."""

import json
import random

import zmq

from faced.fuzz import control_requests
from faced.testing import DaemonProcess

INTERNAL = ("lead's room (engine dispatch): a request without a required field ends in an internal error "
            "with a logged traceback instead of a clear error: {\"cmd\": \"source.disable\"} and "
            "{\"cmd\": \"source.enable\"} -> 'internal error: KeyError: 'name''")


def _reload(d, **kw):
    """A reload request, repeated while the daemon says reloads are rate-limited."""
    import time

    for _ in range(50):
        r = d.ctl("reload", **kw)
        if r["ok"] or "again in" not in r.get("error", ""):
            return r
        time.sleep(0.1)
    raise AssertionError(f"reload stayed rate-limited: {r}")


def test_reload_is_confined_to_the_config_and_never_echoes_values(tmp_path):
    secret = tmp_path / "other.toml"
    secret.write_text('[daemon]\napi_token = "s3cr3t"\n')
    with DaemonProcess() as d:
        r = _reload(d, path=str(secret))
        assert not r["ok"] and "s3cr3t" not in json.dumps(r), r
        missing = _reload(d, path=str(tmp_path / "nope.toml"))
        assert not missing["ok"] and missing["error"] == r["error"].replace(str(secret), str(tmp_path / "nope.toml"))
        r = _reload(d, args={"path": str(secret)})
        assert not r["ok"] and "args" in r["error"], r
        assert _reload(d)["ok"]                # its own file still reloads


def test_no_request_ends_in_an_internal_error():
    ctx = zmq.Context.instance()
    internal = []
    with DaemonProcess() as d:
        for payload in control_requests(random.Random(5), 300, finite=True):
            if b"reload" in payload:
                continue
            s = ctx.socket(zmq.REQ)
            s.setsockopt(zmq.LINGER, 0)
            s.connect(d.control_endpoint)
            s.send(payload)
            assert s.poll(10_000), payload
            reply = s.recv()
            s.close(0)
            if b"internal error" in reply:
                internal.append((payload[:120], reply[:160]))
        assert d.proc.poll() is None
        assert internal == [], internal[:5]
        assert "Traceback" not in d.log()


LIPSYNC = ("the lip-sync source's commands (faced/sources/lipsync.py): a wrong argument type raises TypeError, "
           "which the engine contains by faulting the whole source (state 'error' until re-enabled), so one bad "
           "request switches lip-sync off: {\"cmd\": \"lipsync.viseme\", \"args\": 5} -> \"command 'viseme' "
           "failed: TypeError: object of type 'int' has no len()\"")


def test_a_bad_command_does_not_take_its_source_offline():
    with DaemonProcess() as d:
        for req in ({"cmd": "lipsync.viseme", "args": 5}, {"cmd": "lipsync.shapes", "args": 3},
                    {"cmd": "lipsync.weights", "args": 1.5}):
            r = d.ctl(**req)
            assert not r["ok"], r
        h = d.ctl("status")["status"]["sources"]["lipsync"]
        assert h["state"] != "error", h["message"]
