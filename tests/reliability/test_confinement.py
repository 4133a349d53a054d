"""Control is confined (issue 13 item 2) and every request gets a clear answer (item 1):
checked against a running daemon.  These are the engine's (the lead's room); they are
marked xfail(strict) while its fix has not landed, so they turn red the day it does."""

import json
import random

import pytest
import zmq

from faced.fuzz import control_requests
from faced.testing import DaemonProcess

CONFINE = ("lead's room (engine reload, issue 13 item 2): reload reads any path it is given, echoes the "
           "file's values in its error and ignores unknown request fields")
INTERNAL = ("lead's room (engine dispatch) and the sources' commands: some wrong types end in "
            "'internal error: TypeError ...' with a logged traceback instead of a clear error, e.g. "
            "{'cmd': 'constant.clear', 'name': {}} and {'cmd': 'lipsync.weights', 'args': 1.5}")


@pytest.mark.xfail(strict=True, reason=CONFINE)
def test_reload_is_confined_to_the_config_and_never_echoes_values(tmp_path):
    secret = tmp_path / "other.toml"
    secret.write_text('[daemon]\napi_token = "s3cr3t"\n')
    with DaemonProcess() as d:
        r = d.ctl("reload", path=str(secret))
        assert not r["ok"] and "s3cr3t" not in json.dumps(r), r
        missing = d.ctl("reload", path=str(tmp_path / "nope.toml"))
        assert not missing["ok"] and missing["error"] == r["error"].replace(str(secret), str(tmp_path / "nope.toml"))
        r = d.ctl("reload", args={"path": str(secret)})
        assert not r["ok"] and "args" in r["error"], r
        assert d.ctl("reload")["ok"]           # its own file still reloads


@pytest.mark.xfail(strict=True, reason=INTERNAL)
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
