"""The one version source: the package, the protocol spec and every client read it."""

__version__ = "0.1.0"
#: Wire protocol version, sent as ``v`` in every ZeroMQ message (see protocol/README.md).
PROTOCOL_VERSION = 1


__all__ = ["PROTOCOL_VERSION"]
