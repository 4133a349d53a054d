"""The learned depths (faced/retarget/depth.py): a regularised estimate that stays a face's.

On MediaPipe's canonical face mesh (an independent 3D face, test_fidelity.py's fixture) the
true depths are known; on py-feat's wolfgang (a real woman, dlib's points) the learned depths
are compared with the generic face's and with what they do to her weights.
"""

from __future__ import annotations

import numpy as np
import pytest

from faced.retarget import pose
from faced.retarget.depth import DepthLearner
from faced.retarget.pipeline import Retargeter

from . import test_fidelity as tf
from .test_fidelity import SIZE, default_options

mediapipe_face = tf.mediapipe_face        # the fixtures (MediaPipe's canonical face, wolfgang tracked)
wolfgang_full = tf.wolfgang_full

#: the points learned in every version (the chin, brows, nose, eyes and lips)
ON_FACE = np.r_[8, 17:68]


def _sweep(face: np.ndarray) -> Retargeter:
    """test_fidelity's pose sweep (test_fidelity.pose_sweep) run to its end: the retargeter."""
    rt = Retargeter(default_options())
    for _ in tf.pose_sweep(face, rt):
        pass
    return rt


def test_the_learned_depths_of_an_independent_face_stay_near_its_own(mediapipe_face) -> None:
    """MediaPipe's canonical face (neutral, rigid) through the pose sweep: the generic face's
    depths are within 1.9 mm of the mesh's (median; 90th percentile 3.7, worst 7.0, the
    mesh's depths shifted to the generic mean).  Learned depths that follow the data alone
    drifted away from it (median 7.2, 90th percentile 13.4, worst 20.0 mm: the mouth and
    chin tilted back, making up for the pose's error); the regularised estimate stays within
    3.1 / 6.0 / 10.7 mm: 90th percentile <= 8, worst <= 14."""
    rt = _sweep(mediapipe_face)
    assert rt._depth is not None
    z = rt._depth.model[:, 2]
    true = mediapipe_face[:, 2] - mediapipe_face[ON_FACE, 2].mean() + pose.FACE_MODEL[ON_FACE, 2].mean()
    err = np.abs(z - true)[ON_FACE]
    assert np.percentile(err, 90) <= 8.0 and err.max() <= 14.0, (np.percentile(err, 90), err.max())


def _true_frames(model: np.ndarray, n: int, rng: np.random.Generator):
    """n views of ``model`` at yaw +-20 degrees (alternating) with their true pose."""
    k = pose.camera_matrix(SIZE)
    t = np.array([0.0, 0.0, 550.0])
    for i in range(n):
        r = pose.R0 @ pose.head_rotation(-20.0 if i % 2 else 20.0, 5.0, 0.0)
        yield pose.project(model, r, t, k) + rng.normal(0, 0.3, (68, 2)), r, t, k


@pytest.mark.parametrize("kernel", [True, False])
def test_one_depth_moves_far_only_when_many_views_agree(kernel) -> None:
    """The generic face with its nose tip (30) 8 mm further forwards, seen at +-20 degree
    turns with its true pose: after 5 updates (15 frames) the learned nose tip has moved less
    than 5.5 mm (measured 4.7; the unregularised step 6.65), after 300 views within 1.5 mm of
    the truth (7.0: the prior keeps 1 mm of the generic face).  Points whose depth is right
    stay within 1 mm."""
    truth = pose.FACE_MODEL.copy()
    truth[30, 2] += 8.0
    rng = np.random.default_rng(1)
    learner = DepthLearner(pose.FACE_MODEL, kernel=kernel)
    for i, (pts, r, t, k) in enumerate(_true_frames(truth, 300, rng), 1):
        learner.add(pts, r, t, k)
        if i == 15:
            early = learner.model[30, 2] - pose.FACE_MODEL[30, 2]
            assert 0.0 < early < 5.5, early
    z = learner.model[:, 2]
    assert abs(z[30] - truth[30, 2]) <= 1.5, z[30] - truth[30, 2]
    others = np.setdiff1d(np.arange(68), [30])
    assert np.abs(z[others] - truth[others, 2]).max() <= 1.0, np.abs(z[others] - truth[others, 2]).max()


def _reversed(tracked: list, width: int) -> tuple[Retargeter, np.ndarray]:
    """wolfgang backwards and mirrored (the daemon starts on her laugh): the retargeter at
    the end and (eyeSquintLeft, eyeSquintRight) per frame."""
    rt = Retargeter(default_options())
    squint = [(res.weights["eyeSquintLeft"], res.weights["eyeSquintRight"])
              for _, res in tf.play(tracked, width, reverse=True, rt=rt)]
    return rt, np.array(squint)


def test_a_laughing_start_leaves_her_nose_a_nose_and_her_open_eyes_unsquinted(wolfgang_full) -> None:
    """wolfgang reversed and mirrored, no calibration.  The nose base's (33) learned depth
    ended 12.8 mm behind the generic face's 18 mm (5 mm from the face: the depth and the
    head's pitch trade off, and nothing held it); now 3.4: within 6 mm.  Her eyes wide open
    above her hand (frames 264-312, her head turned and pitched: MediaPipe's squint 0.1-0.3)
    read eyeSquintRight 1.0 through her lower lid's learned depth (7-13 template units above
    her usual lid); now <= 0.03: at most 0.3."""
    rt, squint = _reversed(*wolfgang_full)
    assert rt._depth is not None
    nose = rt._depth.model[33, 2] - pose.FACE_MODEL[33, 2]
    assert abs(nose) <= 6.0, nose
    assert squint[264:313].max() <= 0.3, squint[264:313].max(axis=0)
