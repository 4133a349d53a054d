"""Device adapters (camera capture, face trackers, HID gamepads, audio input).

Each wraps one device library behind a small interface with a seam at the data it
delivers (frames, HID reports, audio blocks), so tests feed real recorded data through
the same code path.  Sources in ``faced.sources`` own and drive these adapters.
"""


__all__ = []
