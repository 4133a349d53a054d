"""The conformance suites FAIL on broken adapters (their negative controls).

The broken adapters are defined here: each is a real sink or source with one fault
(sends raise, every frame dropped, nothing sent, wrong bytes, no samples...), and the
suite must reject each one with an AssertionError."""

from __future__ import annotations

import numpy as np
import pytest

from faced import channels
from faced.core.frame import Sample
from faced.errors import ControlError
from faced.sinks.livelink import LiveLinkSink
from faced.sinks.vmc import VmcSink
from faced.sinks.zmq import ZmqSink
from faced.sources.base import Source
from faced.sources.constant import ConstantOptions, ConstantSource
from faced.testing import UdpReceiver, ZmqReceiver, check_sink, check_source, decode_livelink, decode_vmc


class RaisingZmq(ZmqSink):
    def _send(self, frame):
        raise OSError("the network is down")


class DroppingZmq(ZmqSink):
    def _send(self, frame):
        return False


class SilentZmq(ZmqSink):
    """Counts every frame as delivered and sends nothing."""

    def _send(self, frame):
        return True


class StaleZmq(ZmqSink):
    """Sends, but always the first frame it was given."""

    def _send(self, frame):
        self._first = getattr(self, "_first", frame)
        return super()._send(self._first)


class SwappedVmc(VmcSink):
    """Sends the right bundle for a frame with two channels swapped."""

    def encode(self, frame):
        v = frame.values.copy()
        a, b = channels.INDEX["jawOpen"], channels.INDEX["mouthClose"]
        v[[a, b]] = v[[b, a]]
        frame.values = v
        return super().encode(frame)


class EveryOtherLiveLink(LiveLinkSink):
    """Loses every second frame but counts it as sent."""

    def _send(self, frame):
        self._n = getattr(self, "_n", 0) + 1
        return True if self._n % 2 == 0 else super()._send(frame)


@pytest.mark.parametrize("cls", [RaisingZmq, DroppingZmq, SilentZmq, StaleZmq])
def test_sink_suite_rejects_a_broken_zmq_sink(cls):
    with ZmqReceiver() as r:
        with pytest.raises(AssertionError):
            check_sink(cls, cls.Options(endpoints=[r.endpoint]), r, timeout=2.0)


@pytest.mark.parametrize("cls,decode", [(SwappedVmc, decode_vmc), (EveryOtherLiveLink, decode_livelink)])
def test_sink_suite_rejects_a_broken_udp_sink(cls, decode):
    with UdpReceiver(decode) as r:
        with pytest.raises(AssertionError):
            check_sink(cls, cls.Options(targets=[r.target]), r, timeout=2.0)


def test_sink_suite_rejects_a_sink_sending_elsewhere():
    with UdpReceiver(decode_vmc) as r, UdpReceiver(decode_vmc) as elsewhere:
        with pytest.raises(AssertionError, match="arrived"):
            check_sink(VmcSink, VmcSink.Options(targets=[elsewhere.target]), r, timeout=1.0)


def test_the_suites_pass_the_unbroken_parents():
    """The controls above differ from a passing adapter only by their fault."""
    with ZmqReceiver() as r:
        check_sink(ZmqSink, ZmqSink.Options(endpoints=[r.endpoint]), r)
    check_source(ConstantSource, ConstantOptions(weights={"jawOpen": 0.5}))


class NeverSource(Source):
    kind = "never"


class OutOfBounds(Source):
    kind = "oob"

    def _sample_at(self, now):
        return Sample(np.full(channels.N_CHANNELS, 2.0), np.ones(channels.N_CHANNELS, bool), now)


class Empty(Source):
    kind = "empty"

    def _sample_at(self, now):
        return Sample(np.zeros(channels.N_CHANNELS), np.zeros(channels.N_CHANNELS, bool), now)


class NonFinite(Source):
    kind = "nan"

    def _sample_at(self, now):
        return Sample.from_weights({"jawOpen": float("nan")}, now)


class LaxCommands(Source):
    kind = "lax"

    def _sample_at(self, now):
        return Sample.from_weights({"jawOpen": 0.5}, now)

    def _command(self, name, args):
        return None   # an unknown command must raise ControlError


# LaxCommands is not among them: Source.command itself refuses a command the source does
# not declare in COMMANDS, so no adapter can answer an unknown one (see the next test).
@pytest.mark.parametrize("cls", [NeverSource, OutOfBounds, Empty, NonFinite])
def test_source_suite_rejects_a_broken_source(cls):
    with pytest.raises(AssertionError):
        check_source(cls, timeout=0.5)


def test_source_suite_rejects_constant_without_weights():
    """The embedded default constant source has no weights and so yields nothing."""
    with pytest.raises(AssertionError, match="0 of 3 samples"):
        check_source(ConstantSource, ConstantOptions(), timeout=0.5)


def test_an_undeclared_command_is_refused_by_the_interface_itself():
    src = LaxCommands("lax")
    with pytest.raises(ControlError, match="has no command 'no.such'; its commands: none"):
        src.command("no.such", {})
