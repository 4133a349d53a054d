"""The gaze relative to the head, as ARKit's eyeLook* are (docs/fidelity.md round 34): a head that
turns while its eyes stay on the camera counter-rotates its eyes in the head; a head that turns
with its eyes fixed in it reads no look.

The face: MediaPipe's canonical mesh at the 68 points (independent of faced's pose model), with an
eyeball per eye: 12 mm radius, its centre 6.4 mm behind the eye corners' midpoint (the sphere of that
radius fitted to the mesh's 16 lid vertices per eye), the iris on its plane 10.4 mm from the centre
(a 6 mm iris radius on the sphere), the straight look's iris 0.17 half eye widths above the corners'
midpoint (MediaPipe's irises' prior, GAZE_PRIOR).  The irises are projected with the face and reach the
pipeline as the tracker's irises (Landmarks.iris), at 30 frames a second with 0.3 px of jitter."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from faced.core.landmarks import Landmarks
from faced.retarget import pose
from faced.retarget.gaze import LOOK_NAMES
from faced.retarget.options import NeutralOptions, RetargetOptions
from faced.retarget.pipeline import Retargeter

SIZE = (640, 480)
DISTANCE = np.array([0.0, 0.0, 550.0])
BEHIND, IRIS = 6.4, 10.4           # mm: the eyeball's centre behind the corners' midpoint; iris from centre


@pytest.fixture(scope="module")
def face(face_landmarker_task: Path) -> np.ndarray:
    from faced.devices.trackers.mediapipe_face import canonical_face
    return np.asarray(canonical_face(face_landmarker_task), dtype=float)


def _eyes(face: np.ndarray) -> list[np.ndarray]:
    """Eyeball centres, rows [subject's left, subject's right] (head frame, mm)."""
    out = []
    for a, b in ((42, 45), (36, 39)):
        m = (face[a] + face[b]) / 2.0
        half = np.linalg.norm(face[b] - face[a]) / 2.0
        out.append(m + np.array([0.0, 0.17 * half, -BEHIND]))
    return out


def _rotation(angles) -> np.ndarray:
    return pose.R0 @ pose.head_rotation(*angles)


def _at_camera(face: np.ndarray, angles) -> list[np.ndarray]:
    """Each eye's direction (head frame) when it looks at the camera with the head at ``angles``."""
    cam = _rotation(angles).T @ -DISTANCE
    return [(cam - c) / np.linalg.norm(cam - c) for c in _eyes(face)]


def _frame(face: np.ndarray, angles, looks: list[np.ndarray], rng) -> tuple[np.ndarray, np.ndarray]:
    irises = [c + IRIS * d / np.linalg.norm(d) for c, d in zip(_eyes(face), looks)]
    uv = pose.project(np.vstack([face, irises]), _rotation(angles), DISTANCE, pose.camera_matrix(SIZE))
    uv = uv + rng.normal(0.0, 0.3, uv.shape)
    return uv[:68], uv[68:]


def _results(face: np.ndarray, script, seed: int = 1):
    """Each frame's RetargetResult for ``script`` [(angles, looks)], through one new Retargeter."""
    rt = Retargeter(RetargetOptions(neutral=NeutralOptions(load_at_start=False, save_on_capture=False)))
    rng = np.random.default_rng(seed)
    for i, (angles, looks) in enumerate(script):
        pts, iris = _frame(face, angles, looks, rng)
        yield rt.update(Landmarks(pts, 1.0, SIZE, i / 30.0, iris=iris), i / 30.0)


def _play(face: np.ndarray, script, seed: int = 1) -> np.ndarray:
    """eyeLook* (LOOK_NAMES) averaged over the last second of ``script`` [(angles, looks)]."""
    out = [[res.weights.get(n, 0.0) for n in LOOK_NAMES] for res in _results(face, script, seed)]
    return np.asarray(out)[-30:].mean(axis=0)


def _ramp(i: int) -> float:
    return min(1.0, i / 15.0)


def _scripts(face: np.ndarray, turn):
    """3 s at the front looking at the camera, then over 0.5 s to ``turn`` (yaw, pitch, roll), held 3.5 s:
    (the head turned, its eyes on the camera), (the head at the front, its eyes turned in it as far as
    the first's), (the head turned, its eyes fixed in it)."""
    front = (0.0, 0.0, 0.0)
    ahead = _at_camera(face, front)
    start = [(front, ahead)] * 90
    n = 105

    def posed(i):
        return tuple(_ramp(i) * a for a in turn)

    at_camera = start + [(posed(i), _at_camera(face, posed(i))) for i in range(n)]
    target = _at_camera(face, turn)
    eyes_only = start + [(front, [a + _ramp(i) * (b - a) for a, b in zip(ahead, target)]) for i in range(n)]
    fixed = start + [(posed(i), ahead) for i in range(n)]
    return at_camera, eyes_only, fixed


@pytest.mark.parametrize("yaw", [20.0, -20.0])
def test_a_turned_head_looking_at_the_camera_counter_rotates_its_eyes(face, yaw: float) -> None:
    """Turned 20 deg toward the subject's left (yaw > 0) with the eyes on the camera, the eyes turn
    ~20 deg to the subject's right in the head: eyeLookInLeft and eyeLookOutRight, as large (within
    0.06) as the same rotation of the eyes under a head at the front (0.37); turned with the eyes fixed
    in the head, no look (<= 0.05).  Before round 34 the offsets were the image's: 0.19 for the first
    (half the rotation: only the iris's own depth behind the turn) and 0.13 for the fixed eyes."""
    at_camera, eyes_only, fixed = (_play(face, s) for s in _scripts(face, (yaw, 0.0, 0.0)))
    inward, outward = ("eyeLookInLeft", "eyeLookOutRight") if yaw > 0 else ("eyeLookOutLeft", "eyeLookInRight")
    names = list(LOOK_NAMES)
    assert eyes_only[names.index(inward)] > 0.25 and eyes_only[names.index(outward)] > 0.25, eyes_only
    assert np.abs(at_camera - eyes_only).max() <= 0.06, (at_camera.round(3), eyes_only.round(3))
    sideways = [names.index(n) for n in names if "In" in n or "Out" in n]
    assert fixed[sideways].max() <= 0.05, fixed.round(3)


@pytest.mark.parametrize("pitch", [12.0, -12.0])
def test_a_pitched_head_looking_at_the_camera_counter_rotates_its_eyes(face, pitch: float) -> None:
    """The same for a head pitched 12 deg up (down) with the eyes on the camera: eyeLookDown (Up) as
    for the eyes alone turned as far (0.12-0.13, within 0.03); pitched with the eyes fixed, the
    vertical look <= 0.02.  Before round 34: 0.07 and 0.04."""
    at_camera, eyes_only, fixed = (_play(face, s) for s in _scripts(face, (0.0, pitch, 0.0)))
    names = list(LOOK_NAMES)
    vertical = [names.index(n) for n in names if "Up" in n or "Down" in n]
    look = [names.index(n) for n in (("eyeLookDownLeft", "eyeLookDownRight") if pitch > 0
                                     else ("eyeLookUpLeft", "eyeLookUpRight"))]
    assert eyes_only[look].min() > 0.1, eyes_only.round(3)
    assert np.abs(at_camera - eyes_only)[vertical].max() <= 0.03, (at_camera.round(3), eyes_only.round(3))
    assert fixed[vertical].max() <= 0.02, fixed.round(3)


def test_head_relative_takes_the_heads_parallax_off() -> None:
    """An iris k half widths in front of the corners: the head's yaw moves h by k tan(yaw), its pitch v
    (image down) by -k sin(pitch); k = 0 (pupils found in the frame) leaves the offsets as they are."""
    from faced.retarget.gaze import head_relative
    offsets = [(0.1, -0.2), (-0.05, -0.15)]
    got = head_relative(offsets, 30.0, -10.0, 0.4)
    dh, dv = 0.4 * np.tan(np.radians(30.0)), 0.4 * np.sin(np.radians(10.0))
    assert np.allclose(got, [(0.1 - dh, -0.2 - dv), (-0.05 - dh, -0.15 - dv)])
    assert head_relative(offsets, 30.0, -10.0, 0.0) is offsets


def _angles(face: np.ndarray, script, seed: int = 1) -> np.ndarray:
    """The published gaze angles [yaw_L, pitch_L, yaw_R, pitch_R] averaged over the last second."""
    out = [[*res.gaze["left"], *res.gaze["right"]] if res.gaze is not None else [np.nan] * 4
           for res in _results(face, script, seed)]
    return np.asarray(out)[-30:].mean(axis=0)


@pytest.mark.parametrize("turn", [(20.0, 0.0, 0.0), (-20.0, 0.0, 0.0), (30.0, 0.0, 0.0), (0.0, 12.0, 0.0),
                                  (0.0, -12.0, 0.0)])
def test_the_published_angle_is_the_eyes_rotation_in_the_head(face, turn) -> None:
    """The eyes turned in a head at the front as far as a head turned by ``turn`` needs to keep them on
    the camera (20.8-30.9 deg of yaw, ~12.3 of pitch), and the head turned with its eyes on the
    camera: the published angles (the VMC eye bones', the glTF export's, Live Link's) are that rotation,
    within 10 % for the eyes alone and 15 % for the turned head (round 35: 0.93-0.99 and 0.92-1.14, the
    head's parallax GAZE_PARALLAX 0.38 being the clips' where this mesh's is 0.30), the other axis within
    2.5 deg.  Before round 35 the gain was 30 (yaw) and 20 (pitch) degrees per half eye width: 0.38 and
    0.25 of the rotation."""
    front = (0.0, 0.0, 0.0)
    ahead, target = _at_camera(face, front), _at_camera(face, turn)
    true = np.degrees(np.arccos(np.clip(np.dot(ahead[0], target[0]), -1.0, 1.0)))
    axis, other = (0, 1) if turn[0] else (1, 0)
    sign = -np.sign(turn[axis])          # a head turned (pitched) one way: the eyes counter-rotate
    at_camera, eyes_only, _ = _scripts(face, turn)
    for got, tol in ((_angles(face, eyes_only), 0.10), (_angles(face, at_camera), 0.15)):
        for e in (0, 2):
            assert abs(got[e + axis] * sign / true - 1.0) <= tol, (got.round(2), true)
            assert abs(got[e + other]) <= 2.5, (got.round(2), true)


def test_head_relative_takes_no_correction_from_a_pose_it_cannot_trust() -> None:
    """A pose that is not finite moves no offset on its axis (the tracker's pose of a lost face, a
    failed solve); a yaw beyond GAZE_SEEN_YAW (40 deg: the iris looking at the camera goes behind the
    far corner) corrects as 40 deg, no more (review 12: 45-80 deg corrected 29-90 deg of eye rotation)."""
    from faced.retarget.gaze import GAZE_SEEN_YAW, head_relative
    offsets = [(0.1, -0.2), (-0.05, -0.15)]
    k = 0.38
    dv = k * np.sin(np.radians(10.0))
    assert np.allclose(head_relative(offsets, float("nan"), 10.0, k), [(0.1, -0.2 + dv), (-0.05, -0.15 + dv)])
    dh = k * np.tan(np.radians(20.0))
    assert np.allclose(head_relative(offsets, 20.0, float("nan"), k), [(0.1 - dh, -0.2), (-0.05 - dh, -0.15)])
    assert np.allclose(head_relative(offsets, float("nan"), float("nan"), k), offsets)
    assert GAZE_SEEN_YAW == 40.0
    for wild, limit in ((89.9, 40.0), (-89.9, -40.0), (45.0, 40.0), (-70.0, -40.0), (40.0, 40.0)):
        assert np.allclose(head_relative(offsets, wild, 0.0, k), head_relative(offsets, limit, 0.0, k))
    assert abs(head_relative(offsets, 39.0, 0.0, k)[0][0] - 0.1 + k * np.tan(np.radians(39.0))) < 1e-12
    assert abs(head_relative(offsets, 70.0, 0.0, k)[0][0] - 0.1) < k * np.tan(np.radians(40.01))


def test_found_pupils_take_no_parallax_correction(face) -> None:
    """Pupils found in the frame (Landmarks.extra["pupils"]) take GAZE_PARALLAX["pupil"] = 0 (round 34):
    the head turned 20 deg with its eyes on the camera, the same frames read as found pupils publish
    pupil_yaw_gain times the irises' yaw less the irises' parallax correction, yaw_range x 0.38 tan(20
    deg) = 10.5 deg (11.3 on main: the pupils' dead zone; 2.9 if the pupils took the irises' correction)."""
    from faced.retarget.gaze import GAZE_PARALLAX
    from faced.retarget.options import GazeOptions
    at_camera, _, _ = _scripts(face, (20.0, 0.0, 0.0))
    g = GazeOptions()

    def run(pupils: bool) -> float:
        rt = Retargeter(RetargetOptions(neutral=NeutralOptions(load_at_start=False, save_on_capture=False)))
        rng = np.random.default_rng(3)
        yaw = []
        for i, (angles, looks) in enumerate(at_camera):
            pts, iris = _frame(face, angles, looks, rng)
            lm = Landmarks(pts, 1.0, SIZE, i / 30.0, iris=iris, extra={"pupils": True} if pupils else {})
            res = rt.update(lm, i / 30.0)
            yaw.append(res.gaze["left"][0] if res.gaze is not None else np.nan)
        return float(np.mean(yaw[-30:]))

    yaw_p, yaw_i = run(True), run(False)
    assert GAZE_PARALLAX["pupil"] == 0.0 and yaw_i < -15.0, yaw_i      # the irises' corrected: ~-21 deg
    correction = g.yaw_range * GAZE_PARALLAX["iris"] * np.tan(np.radians(20.0))
    assert abs(yaw_p / g.pupil_yaw_gain - yaw_i - correction) <= 2.5, (yaw_p, yaw_i, correction)


def test_a_failed_pose_solve_keeps_the_last_pose_for_the_parallax(face) -> None:
    """A replay without the tracker's pose whose solve fails on a frame (the face's outline mirrored
    about its middle, the eyes' points and irises as they were): the pose falls back to (0, 0, 0), and
    the parallax correction with it, so the eyes of a head turned 15 deg looking at the camera jumped
    yaw_range x 0.38 tan(15 deg) = 7.7 deg on that frame (review 12).  The correction now takes the
    last solved pose until the face is lost: the unfiltered yaw over the failed frames stays within 2 deg
    of the 10 frames' before (1.2; 5.8 on main, the last pose a wrong solve; the jitter here ~1 deg)."""
    from faced.retarget.options import FilterOptions
    at_camera, _, _ = _scripts(face, (15.0, 0.0, 0.0))
    rt = Retargeter(RetargetOptions(neutral=NeutralOptions(load_at_start=False, save_on_capture=False),
                                    filters=FilterOptions(enabled=False)))
    rng = np.random.default_rng(1)
    outline = [j for j in range(68) if not 36 <= j < 48]
    before, failed = [], []
    for i, (angles, looks) in enumerate(at_camera[:160]):
        pts, iris = _frame(face, angles, looks, rng)
        if i >= 150:
            pts[outline, 0] = 2 * pts[outline, 0].mean() - pts[outline, 0]
        n = rt.counters.get("pose_failed", 0)
        res = rt.update(Landmarks(pts, 1.0, SIZE, i / 30.0, iris=iris), i / 30.0)
        assert res.face and res.gaze is not None
        yaw = (res.gaze["left"][0] + res.gaze["right"][0]) / 2.0
        if 140 <= i < 150:
            before.append(yaw)
        if rt.counters.get("pose_failed", 0) > n:
            failed.append(yaw)
    assert abs(np.mean(before) + 15.0) < 2.0, before      # the counter-rotation, once the rest is learned
    assert len(failed) >= 5
    assert abs(np.mean(failed) - np.mean(before)) < 2.0, (np.mean(failed), np.mean(before))
