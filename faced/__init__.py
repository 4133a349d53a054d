"""faced: a headless facial-animation daemon.

It fuses webcam retargeting, a valence-arousal face rig and speech-driven lip-sync
into blendshape frames and publishes them over ZeroMQ (msgpack) and OSC (VMC).
Nothing runs at import time.
"""

from faced._version import PROTOCOL_VERSION, __version__

__all__ = ["__version__", "PROTOCOL_VERSION"]
