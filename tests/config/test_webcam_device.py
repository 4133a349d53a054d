"""A video file given as the webcam's ``device`` is refused naming ``video``, where a file
goes (the refusal listed only camera forms; the file's place was documented nowhere)."""

from support.cli import faced_cli as run_cli


def test_a_video_file_as_device_is_pointed_to_video(tmp_path):
    bad = tmp_path / "device.toml"
    bad.write_text('[sources.webcam]\ndevice = "video.mp4"\n')
    r = run_cli("check-config", str(bad))
    assert r.returncode == 1, r.stdout
    assert ("  sources.webcam.device: got 'video.mp4'; allowed: 'auto', a camera index ('0') or a device path "
            "('/dev/video0'); a video file, image folder or stream URL goes in video (video = 'video.mp4', or "
            "faced run --video FILE)") in r.stdout.splitlines(), r.stdout
    good = tmp_path / "video.toml"
    good.write_text('[sources.webcam]\nvideo = "video.mp4"\n')
    r = run_cli("check-config", str(good))
    assert r.returncode == 0, r.stdout
