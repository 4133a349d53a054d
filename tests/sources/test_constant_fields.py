"""A mistyped field of ``constant.set`` is an error, not ignored (``replcae = true`` set
the weights without replacing the others)."""

from faced.testing import DaemonProcess


def test_a_mistyped_field_is_refused_and_changes_nothing():
    with DaemonProcess(disable=("idle",)) as d:
        assert d.ctl("constant.set", weights={"jawOpen": 0.5})["ok"]
        reply = d.ctl("constant.set", weights={"mouthSmileLeft": 0.25}, replcae=True)
        assert reply == {"ok": False, "error": "constant.set: unknown field(s) ['replcae']; "
                                               "allowed: name, replace, weights"}, reply
        assert d.ctl("constant.clear", all=True)["error"] == "constant.clear: unknown field(s) ['all']; allowed: name"
        assert d.ctl("status")["status"]["sources"]["constant"]["weights"] == {"jawOpen": 0.5}
        # the fields it takes still work, and the request names the source
        assert d.ctl("constant.set", weights={"mouthSmileLeft": 0.25}, replace=True, name="constant")["ok"]
        assert d.ctl("status")["status"]["sources"]["constant"]["weights"] == {"mouthSmileLeft": 0.25}
        assert d.ctl("constant.clear")["ok"]
