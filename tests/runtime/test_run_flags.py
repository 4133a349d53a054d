"""``faced run``'s flags become config overrides: ``--loop`` alone loops the video the
config file names (it was ignored without ``--video``)."""

import pytest

from faced.cli import build_parser
from faced.commands.run import overrides_from


@pytest.mark.parametrize("argv, webcam", [
    (["--loop"], {"loop": True}),
    (["--video", "a.mp4"], {"video": "a.mp4", "loop": False}),
    (["--video", "a.mp4", "--loop"], {"video": "a.mp4", "loop": True}),
    ([], None),
])
def test_video_and_loop_flags(argv, webcam):
    o = overrides_from(build_parser().parse_args(["run", *argv]))
    assert o.get("sources", {}).get("webcam") == webcam, o
