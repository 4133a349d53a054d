"""Face retargeting: 68 landmarks -> action units (the paper's Tables I and II and
beyond) -> ARKit blendshape weights, head pose and gaze.

Pure numpy code except :mod:`faced.retarget.pose` and the pupil finder, which use
OpenCV.  Nothing is imported at package import time beyond the light data types.
"""

from faced.retarget.types import Landmarks, RetargetResult

__all__ = ["Landmarks", "RetargetResult"]
