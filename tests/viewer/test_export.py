"""Takes -> glTF animation and CSV: values survive, the validator accepts, bad takes say where."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from faced.channels import ARKIT_NAMES, euler_to_quat
from faced.character import build_head
from faced.character.glb import read_accessor, read_glb
from faced.export import TakeError, export_animation, read_take, write_csv
from faced.export.animation import qmul
from faced.export.take import header
from viewer_testlib import make_take_lines, tiny_glb, validate


@pytest.fixture(scope="module")
def head() -> bytes:
    return build_head()


def test_read_take_arrays():
    take, stop = read_take(make_take_lines(90))
    assert stop is None and take.n == 90
    assert take.times[0] == 0 and np.all(np.diff(take.times) > 0)
    assert take.weights.shape == (90, 52)
    assert take.weights[-1, ARKIT_NAMES.index("eyeBlinkLeft")] == pytest.approx(1.0)
    assert not take.gaze_known.any()


def test_truncated_take_stops_at_the_bad_line():
    lines = make_take_lines(50)
    text = "\n".join(lines)
    cut = text[: len(text) - 40]                  # the last line is cut mid-way
    take, stop = read_take(cut.splitlines(keepends=True))
    assert stop is not None and stop.line == 51     # header is line 1, frames 2..51
    assert "not valid JSON" in stop.reason
    assert take.n == 49 and take.last_line == 50


def test_corrupt_line_in_the_middle_and_bad_values():
    lines = make_take_lines(20)
    bad = json.loads(lines[10])
    bad["frame"]["weights"]["jawOpen"] = "wide"
    take, stop = read_take(lines[:10] + [json.dumps(bad)] + lines[11:])
    assert stop.line == 11 and "jawOpen" in stop.reason and "'wide'" in stop.reason
    assert take.n == 9


def test_take_without_frames_is_an_error():
    with pytest.raises(TakeError, match="no valid frame"):
        read_take([json.dumps(header("x", 0, "t", 1)), "{not json"])
    with pytest.raises(TakeError, match="no valid frame"):
        read_take([])


def test_repeated_times_are_skipped():
    lines = make_take_lines(10)
    take, stop = read_take(lines + [lines[-1]])
    assert stop is None and take.n == 10 and take.dropped_times == 1


def test_export_on_reference_head_is_valid_and_keeps_values(head, tmp_path):
    take, _ = read_take(make_take_lines(120, gaze=True))
    data, report = export_animation(take, head)
    path = tmp_path / "take.glb"
    path.write_bytes(data)
    rep = validate(path)
    assert rep["errors"] == 0, rep["messages"]
    assert rep["info"]["animationCount"] == 1
    assert report.morph_nodes == ["Face"] and report.head_node == "Head"
    assert report.eye_nodes == ["EyeLeft", "EyeRight"] and not report.unmatched

    doc, blob = read_glb(data)
    anim = doc["animations"][0]
    by_path = {(doc["nodes"][c["target"]["node"]]["name"], c["target"]["path"]): anim["samplers"][c["sampler"]]
               for c in anim["channels"]}
    s = by_path[("Face", "weights")]
    times = read_accessor(doc, blob, s["input"])
    np.testing.assert_allclose(times, take.times, atol=1e-5)
    w = read_accessor(doc, blob, s["output"]).reshape(len(times), 52)
    np.testing.assert_allclose(w, take.weights, atol=1e-6)
    # head: the Head node has no rest rotation, so the keys are the frames' quaternions
    q = read_accessor(doc, blob, by_path[("Head", "rotation")]["output"])
    dots = np.abs(np.einsum("ij,ij->i", q, take.head_quat))
    assert dots.min() > 1 - 1e-6
    # eyes follow the recorded gaze (yaw 10 -> a rotation about +Y of 10 degrees, then pitch)
    e = read_accessor(doc, blob, by_path[("EyeLeft", "rotation")]["output"])[0]
    expected = euler_to_quat(10.0, -5.0, 0.0)
    assert abs(np.dot(e, expected)) > 1 - 1e-6


def test_export_composes_with_a_rest_rotation_and_maps_names(tmp_path):
    # a character whose head bone has a rest rotation and _L/_R target names
    glb = tiny_glb(["jawOpen", "eyeBlink_L", "Facial_Blends.mouthSmile_R", "Sparkle"], node_name="Head")
    doc, blob = read_glb(glb)
    rest = [0.0, 0.0, math.sin(math.radians(45)), math.cos(math.radians(45))]
    doc["nodes"][0]["rotation"] = rest
    from faced.character.glb import write_glb
    glb = write_glb(doc, blob)
    take, _ = read_take(make_take_lines(30))
    data, report = export_animation(take, glb)
    assert report.unmatched == {"Tiny": ["Sparkle"]} and report.matched == {"Tiny": 3}
    path = tmp_path / "tiny.glb"
    path.write_bytes(data)
    assert validate(path)["errors"] == 0
    d2, b2 = read_glb(data)
    anim = d2["animations"][0]
    rot = next(s for s, c in zip(anim["samplers"], anim["channels"]) if c["target"]["path"] == "rotation")
    local = read_accessor(d2, b2, rot["output"])
    want = qmul(take.head_quat, np.array(rest))      # no parent: local = q * rest
    assert np.abs(np.einsum("ij,ij->i", local, want)).min() > 1 - 1e-6
    wts = next(s for s, c in zip(anim["samplers"], anim["channels"]) if c["target"]["path"] == "weights")
    w = read_accessor(d2, b2, wts["output"]).reshape(take.n, 4)
    np.testing.assert_allclose(w[:, 0], take.weights[:, ARKIT_NAMES.index("jawOpen")], atol=1e-6)
    np.testing.assert_allclose(w[:, 1], take.weights[:, ARKIT_NAMES.index("eyeBlinkLeft")], atol=1e-6)
    assert np.all(w[:, 3] == 0)


def test_export_on_a_glb_without_morph_targets_or_head_fails_clearly():
    take, _ = read_take(make_take_lines(5))
    from faced.character.glb import GltfError
    with pytest.raises(GltfError, match="nothing to animate"):
        export_animation(take, tiny_glb(None))
    with pytest.raises(GltfError, match="not a glb"):
        export_animation(take, b"this is not a glb file at all")


def test_csv_table(tmp_path):
    take, _ = read_take(make_take_lines(12, gaze=True))
    path = tmp_path / "take.csv"
    with open(path, "w", newline="") as f:
        assert write_csv(take, f) == 12
    rows = list(csv.DictReader(open(path)))
    assert len(rows) == 12
    assert float(rows[-1]["eyeBlinkLeft"]) == pytest.approx(1.0)
    assert float(rows[3]["time_s"]) == pytest.approx(3 / 60, abs=1e-5)
    assert float(rows[0]["eyeYawLeft"]) == pytest.approx(10.0)
    assert float(rows[0]["headPitch"]) == pytest.approx(5.0)


def test_export_command_on_a_truncated_take(tmp_path):
    lines = make_take_lines(40)
    text = "\n".join(lines)
    take_path = tmp_path / "take.jsonl"
    take_path.write_text(text[:-25])
    head_path = tmp_path / "head.glb"
    head_path.write_bytes(build_head())
    out = tmp_path / "take.glb"
    proc = subprocess.run([sys.executable, "-m", "faced", "export", str(take_path), "--character",
                           str(head_path), "--out", str(out), "--csv", str(tmp_path / "t.csv")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "line 41" in proc.stderr and "not valid JSON" in proc.stderr and "39 frames" in proc.stderr
    assert validate(out)["errors"] == 0
    assert len(open(tmp_path / "t.csv").read().splitlines()) == 40


def test_export_command_errors(tmp_path):
    empty = tmp_path / "empty.jsonl"
    empty.write_text("")
    proc = subprocess.run([sys.executable, "-m", "faced", "export", str(empty), "--out", str(tmp_path / "x.glb")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "no valid frame" in proc.stderr
    proc = subprocess.run([sys.executable, "-m", "faced", "export", str(tmp_path / "missing.jsonl"),
                           "--out", str(tmp_path / "x.glb")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "missing.jsonl" in proc.stderr


def test_vrm0_avatar_rotations_are_turned_into_its_frame():
    from faced.character.glb import write_glb
    doc, blob = read_glb(tiny_glb(["jawOpen"], node_name="Head"))
    doc["extensions"] = {"VRM": {"exporterVersion": "test"}}
    take, _ = read_take(make_take_lines(10))
    data, report = export_animation(take, write_glb(doc, blob))
    assert any("VRM 0.x" in w for w in report.warnings)
    d2, b2 = read_glb(data)
    anim = d2["animations"][0]
    rot = next(s for s, c in zip(anim["samplers"], anim["channels"]) if c["target"]["path"] == "rotation")
    local = read_accessor(d2, b2, rot["output"])
    q = take.head_quat
    want = np.stack([-q[:, 0], q[:, 1], -q[:, 2], q[:, 3]], 1)   # pitch and roll axes flip, yaw stays
    assert np.abs(np.einsum("ij,ij->i", local, want)).min() > 1 - 1e-6


def _limited(nbytes):
    import resource

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))
    return limit


def test_export_past_a_file_size_limit_says_so_and_leaves_no_half_file(tmp_path):
    """Past a file size limit (ulimit -f) the glb was cut at the limit, with a traceback
    and exit 1; now the error names --out, the animation's size and why, and the file that
    was there stays whole."""
    take_path = tmp_path / "take.jsonl"
    take_path.write_text("\n".join(make_take_lines(60)) + "\n")
    out = tmp_path / "take.glb"
    out.write_bytes(b"the previous export")
    proc = subprocess.run([sys.executable, "-m", "faced", "export", str(take_path), "--out", str(out)],
                          capture_output=True, text=True, timeout=120, preexec_fn=_limited(64 * 1024))
    assert proc.returncode == 2, proc.stderr
    line = proc.stderr.strip().splitlines()[-1]
    assert line.startswith(f"faced export: error: --out: got {str(out)!r}; allowed: a writable file with room "
                           "for the animation's "), line
    size = int(line.split("animation's ")[1].split(" bytes")[0])
    assert size > 64 * 1024 and "File too large" in line and "Traceback" not in proc.stderr, proc.stderr
    assert out.read_bytes() == b"the previous export"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["take.glb", "take.jsonl"]
    # without the limit: the whole file, of the size the message says
    proc = subprocess.run([sys.executable, "-m", "faced", "export", str(take_path), "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and f"({size} bytes; " in proc.stdout, proc.stdout + proc.stderr
    assert out.stat().st_size == size and validate(out)["errors"] == 0


def test_eyes_without_gaze_angles_take_the_gazes_look_max(head):
    """A take without gaze angles (eyeLook* alone): the eye nodes turn look_max degrees per eyeLook*
    weight, the gaze stage's own convention (weight = angle / look_max; round 35: 44 deg for both axes,
    before 30 for the yaw and 25 for the pitch)."""
    from faced.retarget.options import GazeOptions
    lines = _looks_without_angles()
    take, _ = read_take(lines)
    data, report = export_animation(take, head)
    assert "EyeLeft" in report.eye_nodes
    lm = GazeOptions().look_max
    assert abs(np.dot(_eye_left(data), euler_to_quat(0.5 * lm, 0.25 * lm, 0.0))) > 1 - 1e-6


def _looks_without_angles() -> list[str]:
    """A 4-frame take whose frames carry eyeLookOutLeft 0.5 and eyeLookUpLeft 0.25 and no gaze angles."""
    lines = make_take_lines(4)
    for k in range(1, len(lines)):
        d = json.loads(lines[k])
        w = d["frame"]["weights"]
        w["eyeLookOutLeft"], w["eyeLookUpLeft"] = 0.5, 0.25
        lines[k] = json.dumps(d)
    return lines


def _eye_left(path_or_bytes) -> np.ndarray:
    data = path_or_bytes if isinstance(path_or_bytes, bytes) else path_or_bytes.read_bytes()
    doc, blob = read_glb(data)
    anim = doc["animations"][0]
    by_path = {(doc["nodes"][c["target"]["node"]]["name"], c["target"]["path"]): anim["samplers"][c["sampler"]]
               for c in anim["channels"]}
    return read_accessor(doc, blob, by_path[("EyeLeft", "rotation")]["output"])[0]


def test_eyes_without_gaze_angles_take_the_configs_look_max(tmp_path, head):
    """The fallback's degrees per eyeLook* weight are the gaze stage's look_max as configured, not the
    LOOK_MAX constant (review 12): export_animation's look_max, and `faced export --config FILE` takes
    the config's webcam gaze look_max (25 here; the default 44 without --config)."""
    lines = _looks_without_angles()
    take, _ = read_take(lines)
    data, _ = export_animation(take, head, look_max=30.0)
    assert abs(np.dot(_eye_left(data), euler_to_quat(15.0, 7.5, 0.0))) > 1 - 1e-6
    take_path = tmp_path / "take.jsonl"
    take_path.write_text("\n".join(lines) + "\n")
    cfg = tmp_path / "faced.toml"
    cfg.write_text("[sources.webcam.retarget.gaze]\nlook_max = 25.0\n")
    for extra, lm in (([], 44.0), (["--config", str(cfg)], 25.0)):
        out = tmp_path / f"take{lm:.0f}.glb"
        proc = subprocess.run([sys.executable, "-m", "faced", "export", str(take_path), "--out", str(out), *extra],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert abs(np.dot(_eye_left(out), euler_to_quat(0.5 * lm, 0.25 * lm, 0.0))) > 1 - 1e-6, lm
