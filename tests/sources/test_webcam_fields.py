"""The webcam's commands take no field: one given is an error, in the isolated process
too (the request crosses to it and the refusal comes back)."""

import pytest

from faced.testing import DaemonProcess


@pytest.mark.parametrize("isolate", [True, False], ids=["isolated", "in-process"])
def test_a_field_the_webcam_commands_do_not_take_is_refused(isolate, tmp_path):
    extra = f'[sources.webcam]\nisolate = {str(isolate).lower()}\nvideo = "{tmp_path / "none.mp4"}"\n'
    with DaemonProcess(extra=extra) as d:
        reply = d.ctl("webcam.reset", now=True)
        assert reply == {"ok": False, "error": "webcam.reset: unknown field(s) ['now']; allowed: none"}, reply
        assert d.ctl("webcam.reset")["ok"]
