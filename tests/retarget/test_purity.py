"""The retargeting core runs without the adapters' libraries: only numpy (and scipy for
the fit).  OpenCV is needed for head pose and pupils only, and its absence is a clear
error naming the package."""

from __future__ import annotations

import subprocess
import sys
import textwrap


def run_blocked(code: str) -> subprocess.CompletedProcess:
    prelude = textwrap.dedent("""
        import importlib.abc, sys
        BLOCKED = {"cv2", "dlib", "mediapipe", "matplotlib", "zmq", "skvideo", "menpo"}
        class Block(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in BLOCKED:
                    raise ImportError(f"blocked for the test: {name}")
                return None
        sys.meta_path.insert(0, Block())
    """)
    return subprocess.run([sys.executable, "-c", prelude + textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=60)


def test_core_modules_import_and_run_without_opencv() -> None:
    proc = run_blocked("""
        import numpy as np
        import faced.retarget.action_units, faced.retarget.filters, faced.retarget.mapping
        import faced.retarget.neutral, faced.retarget.gaze, faced.retarget.pipeline, faced.retarget.fit
        import faced.retarget.offline, faced.retarget.plot, faced.retarget.pose
        from faced.retarget.options import RetargetOptions, PoseOptions, NeutralOptions
        from faced.retarget.pipeline import Retargeter
        from faced.retarget.types import Landmarks
        from faced.retarget.pose import FACE_MODEL
        face = FACE_MODEL[:, :2] * [1, -1] * 3 + [320, 240]
        rt = Retargeter(RetargetOptions(pose=PoseOptions(enabled=False), compensate_rotation=False,
                                        neutral=NeutralOptions(load_at_start=False, save_on_capture=False)))
        for i in range(25):
            res = rt.update(Landmarks(face, 1.0, (640, 480), i / 30), i / 30)
        assert res.calibrated and res.face, res
        assert "cv2" not in sys.modules
        print("ok")
    """)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ok"


def test_head_pose_without_opencv_is_a_clear_error() -> None:
    proc = run_blocked("""
        from faced.errors import DeviceError
        from faced.retarget.pipeline import Retargeter
        try:
            Retargeter()
        except DeviceError as err:
            print(err)
    """)
    assert proc.returncode == 0, proc.stderr
    assert "opencv-contrib-python-headless" in proc.stdout and "pose.enabled = false" in proc.stdout
