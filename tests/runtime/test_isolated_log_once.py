"""An isolated source's state changes are logged once each: by its process, where they
happen (the daemon, which learns them from the process's health, logged each again)."""

from faced.testing import DaemonProcess
from support.wait import until


def test_each_state_change_of_an_isolated_source_is_logged_once(tmp_path):
    missing = tmp_path / "missing.mp4"
    extra = f'[sources.webcam]\nisolate = true\nvideo = "{missing}"\nretry_min_s = 60\nretry_max_s = 60\n'
    with DaemonProcess(extra=extra) as d:
        said = f"source webcam (webcam): waiting: video file {missing} does not exist"
        assert until(lambda: said in d.log() and d.ctl("status")["status"]["sources"]["webcam"]["message"]
                     .startswith(f"video file {missing} does not exist"), 20.0), d.log()[-3000:]
        lines = [ln for ln in d.log().splitlines() if "source webcam (webcam): " in ln]
        assert sum(said in ln for ln in lines) == 1, lines
        assert sum("waiting: loading the face model" in ln for ln in lines) == 1, lines


def test_an_isolated_source_that_stops_logs_stopped_once(tmp_path):
    """Its process logs 'stopped' as its source stops; the daemon logged it again."""
    missing = tmp_path / "missing.mp4"
    extra = f'[sources.webcam]\nisolate = true\nvideo = "{missing}"\nretry_min_s = 60\nretry_max_s = 60\n'
    with DaemonProcess(extra=extra) as d:
        assert until(lambda: d.ctl("status")["status"]["sources"]["webcam"]["state"] == "waiting", 20.0)
        assert d.ctl("source.disable", name="webcam")["ok"]
        assert until(lambda: d.ctl("status")["status"]["sources"]["webcam"]["state"] == "stopped"
                     and d.ctl("status")["status"]["sources"]["webcam"]["process"]["pid"] is None, 20.0), \
            d.log()[-3000:]
        lines = [ln for ln in d.log().splitlines() if "source webcam (webcam): stopped" in ln]
        assert len(lines) == 1, lines
