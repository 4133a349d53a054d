"""The control endpoint's refusals read as the standard asks (what, the value, what is
allowed), in words a user knows: no Python type names."""

from faced.testing import DaemonProcess


def test_source_command_args_that_are_not_a_table():
    with DaemonProcess() as d:
        reply = d.ctl("source.command", name="lipsync", command="viseme", args=["aa"])
        assert reply == {"ok": False, "error": "source.command.args: got ['aa']; allowed: a table (name = value)"}, \
            reply
        assert d.ctl("status")["status"]["counters"]["control"]["errors"] >= 1
