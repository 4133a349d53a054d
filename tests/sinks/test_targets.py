"""One host:port parser for every UDP sink (vmc, livelink): same rule, same errors."""

import pytest

from faced.errors import ConfigErrors
from faced.schema import build
from faced.sinks.base import parse_target
from faced.sinks.livelink import LiveLinkOptions
from faced.sinks.vmc import VmcOptions


def test_host_port_and_bracketed_ipv6():
    assert parse_target("127.0.0.1:39539") == ("127.0.0.1", 39539)
    assert parse_target("[::1]:11111") == ("::1", 11111)
    assert parse_target("studio.local:1") == ("studio.local", 1)


@pytest.mark.parametrize("options", [VmcOptions, LiveLinkOptions])
@pytest.mark.parametrize("bad", ["localhost", "::1:5", "host:0", "host:65536", ":39539", "[::1]5"])
def test_both_sinks_reject_the_same_targets(options, bad):
    with pytest.raises(ConfigErrors) as info:
        build(options, {"targets": ["127.0.0.1:9", bad]})
    err = info.value.errors[0]
    assert err.path == "targets[1]" and "1..65535" in err.allowed
