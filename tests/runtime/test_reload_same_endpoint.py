"""A reload that changes the control endpoint's settings but not its address (CURVE
switched on or off on a running daemon): the endpoint is rebound at the same address
at once, every time; its old listener, still closing in libzmq's I/O thread, must not
make the rebind fail ('Address already in use', control then dead until the 2 s retry)."""

from __future__ import annotations

from faced.client import Control
from faced.testing import DaemonProcess
from support.wait import until


def _answers(endpoint: str, curve) -> bool:
    try:
        with Control(endpoint, timeout=0.5, curve=curve) as c:
            return bool(c.request("help").get("ok"))
    except Exception:  # noqa: BLE001 - a timeout: not (yet) in this mode
        return False


def test_toggling_curve_on_the_same_endpoint_rebinds_it_every_time(keys):
    alice = keys.client("alice")
    with DaemonProcess(extra="[daemon]\nreload_min_interval_s = 0.0\n") as d:
        plain = d.config_text()
        d.extra += "\n" + keys.toml(("control",))
        with_curve = d.config_text()
        curve = None
        for i in range(10):
            d.config_path.write_text(with_curve if curve is None else plain)
            with Control(d.control_endpoint, timeout=5.0, curve=curve) as c:
                reply = c.request("reload")
            assert reply["ok"], reply
            curve = alice if curve is None else None
            assert until(lambda k=curve: _answers(d.control_endpoint, k), 10.0), (i, d.log()[-3000:])
        with Control(d.control_endpoint, timeout=5.0, curve=curve) as c:
            counters = c.request("status")["status"]["counters"]
        assert counters["engine"].get("control_bind_errors", 0) == 0, (counters["engine"], d.log()[-3000:])
        assert "cannot bind" not in d.log()
