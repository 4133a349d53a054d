"""The webcam status's ``sees`` line (faced/sources/_webcam_sees.py) from the counters a
retargeter keeps; the live daemon's is tested in test_webcam_daemon.py."""

from __future__ import annotations

from faced.sources._webcam_sees import Sees


def test_the_line_names_the_causes_counted_since_the_previous_report() -> None:
    sees = Sees()
    assert sees.report(None, 0, "", {})["text"] == "nothing yet (no frame processed)"
    first = sees.report(True, 1, "", {"frames": 10, "faces": 10})
    assert first["text"] == "a face" and first["recent"] == {}
    cut = sees.report(False, 1, "face cut by the frame's edge: ...", {"frames": 12, "faces": 10, "face_cut": 2})
    assert cut["text"] == "a face, not usable (cut by the frame's edge)" and cut["recent"] == {"face_cut": 2}
    held = sees.report(True, 2, "", {"frames": 20, "faces": 18, "face_cut": 2, "several_faces": 8,
                                     "implausible_mouth": 3})
    assert held["text"] == "2 faces, following one (mouth implausible, held)"
    assert held["recent"] == {"several_faces": 8, "implausible_mouth": 3}     # face_cut: none since
    dark = sees.report(False, 0, "no face", {"frames": 25, "faces": 18, "face_cut": 2, "several_faces": 8,
                                              "implausible_mouth": 3, "no_face": 5, "dark_frames": 5})
    assert dark["text"] == "no face (dark frames)" and not dark["face"] and dark["faces"] == 0


def test_a_face_followed_counts_at_least_one() -> None:
    """dlib's face count is its last detection's: a doubtful frame whose check found nothing
    keeps the fitted face (at half confidence) with a count of 0; status said
    ``{"face": true, "faces": 0}`` (seen on carphone through `faced run`)."""
    seen = Sees().report(True, 0, "", {"frames": 5, "faces": 5})
    assert seen["face"] and seen["faces"] == 1 and seen["text"] == "a face"
    gone = Sees().report(False, 0, "no face", {"frames": 5, "faces": 4, "no_face": 1})
    assert gone["faces"] == 0 and gone["text"] == "no face"
