"""Face trackers: frames in, 68-point iBUG landmarks out (see :mod:`.base`).

``create(name, options)`` builds one by name: ``dlib`` (default), ``mediapipe``,
``replay``.  Each tracker module imports its library only when it is built.
"""

from faced.devices.trackers.base import TRACKERS, Tracker, TrackerError, create, tracker_class

__all__ = ["TRACKERS", "Tracker", "TrackerError", "create", "tracker_class"]
