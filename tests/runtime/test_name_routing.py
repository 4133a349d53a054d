"""``name`` picks one of several sources of a kind (protocol/README): with the default
``constant`` source and a second one, ``constant.set name=constant2`` goes to the second,
even though ``constant`` is also the first one's name; a ``name`` that is no source of
that kind (``rig.switch name=chewing``: a rig) stays a field of the command."""

from __future__ import annotations

from faced.testing import DaemonProcess


def test_name_picks_another_source_of_the_kind():
    with DaemonProcess(extra='[sources.constant2]\nkind = "constant"\n', disable=("idle",)) as d:
        reply = d.ctl("constant.set", name="constant2", weights={"jawOpen": 0.7})
        assert reply["ok"] and reply["name"] == "constant2", reply
        assert reply["weights"] == {"jawOpen": 0.7}, reply
        assert d.ctl("constant.set", weights={"jawOpen": 0.2})["name"] == "constant"
        assert d.ctl("constant.set", name="constant", weights={"jawOpen": 0.3})["name"] == "constant"
        assert d.ctl("constant.clear", name="constant2")["name"] == "constant2"
        reply = d.ctl("rig.switch", name="chewing")
        assert reply["ok"] and reply["name"] == "rig" and reply["rig"] == "chewing", reply
