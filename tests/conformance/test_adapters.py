"""Every source and sink kind this installation has passes its interface's conformance suite."""

import pytest

from faced import config, sinks, sources
from faced.testing import check_sink, check_source, free_port, free_udp_port

DEFAULTS = config.load()


def _source_options(kind):
    for spec in DEFAULTS.sources.values():
        if spec.kind == kind:
            return spec.options
    return None


@pytest.mark.parametrize("kind", sources.kinds())
def test_source_conformance(kind):
    check_source(sources.load(kind), _source_options(kind))


def _sink_options(kind):
    cls = sinks.load(kind)
    fields = {f for f in cls.Options.__dataclass_fields__}
    o = {}
    if "endpoints" in fields:
        o["endpoints"] = [f"tcp://127.0.0.1:{free_port()}"]
    if "targets" in fields:
        o["targets"] = [f"127.0.0.1:{free_udp_port()}"]
    return cls.Options(**o)


@pytest.mark.parametrize("kind", sinks.kinds())
def test_sink_conformance(kind):
    check_sink(sinks.load(kind), _sink_options(kind))
