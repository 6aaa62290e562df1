"""examples/record_video.py records a learned policy through RecordVideo and moviepy."""

from __future__ import annotations

import pytest
from _scripts import load_script

pytest.importorskip("moviepy")
pytest.importorskip("pygame")


def test_record_video_writes_an_mp4(tmp_path, capsys):
    module = load_script("examples/record_video.py")
    video = module.main(["--out", str(tmp_path / "videos"), "--max-steps", "40"])
    data = video.read_bytes()
    assert video.suffix == ".mp4" and b"ftyp" in data[:16] and len(data) > 2_000  # an MP4 with frames
    assert f"video: {video}" in capsys.readouterr().out
