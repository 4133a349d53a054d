"""Head pose on real video against an independent peer: our solvePnP on dlib's landmarks
versus MediaPipe's own facial transformation matrix on the same carphone frames (a
different tracker and a different 3D model).  Checks faced's angle convention end to end."""

from __future__ import annotations

import numpy as np

from faced.offline.video import LandmarkSource
from faced.retarget.pose import PoseSolver


def test_yaw_pitch_roll_follow_mediapipe_on_carphone(carphone) -> None:
    mp = [lm.pose if lm is not None and lm.pose else (np.nan,) * 3
          for _i, _t, lm, _im in LandmarkSource(carphone, "mediapipe")]
    solver = PoseSolver()
    ours = []
    for _i, _t, lm, _im in LandmarkSource(carphone, "dlib"):
        est = solver.solve(lm.points, lm.frame_size) if lm is not None and lm.confidence >= 0.3 else None
        if est is None:
            solver.reset()
        ours.append(est.angles if est is not None else (np.nan,) * 3)
    mp, ours = np.array(mp, dtype=float), np.array(ours, dtype=float)
    ok = np.isfinite(mp).all(axis=1) & np.isfinite(ours).all(axis=1)
    assert ok.sum() > 100
    r = [np.corrcoef(mp[ok, k], ours[ok, k])[0, 1] for k in range(3)]
    assert r[0] > 0.85 and r[2] > 0.85 and r[1] > 0.5, r          # yaw, roll, pitch
    # same signs and scale: the man tilts his head toward his right shoulder (roll > 0)
    assert np.median(ours[ok, 2]) > 10 and np.median(mp[ok, 2]) > 10
    assert np.abs(np.median(ours[ok] - mp[ok], axis=0)).max() < 8.0
