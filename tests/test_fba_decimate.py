"""encode --fps: temporal decimation, and the interpolation that sets it beside its input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mp4fba.animation import BodyTrack, FaceTrack, Track
from mp4fba.cli import main
from mp4fba.compare import compare
from mp4fba.compositor.timeline import BodySchedule, FaceSchedule
from mp4fba.errors import Mp4fbaError
from mp4fba.fba import decode
from mp4fba.fba.decimate import decimate, interpolate_to
from mp4fba.formats.fapfile import format_fap


def jaw_track(n: int = 90, fps: float = 30.0) -> Track:
    face = FaceTrack.empty(n)
    face.mask[:, 2] = True
    face.values[:, 2] = np.arange(n) * 10  # open_jaw: a ramp, exact under interpolation
    return Track(fps, face=face, name="jaw")


def test_decimation_keeps_the_nearest_frames_and_interpolation_gives_them_back() -> None:
    track = jaw_track()
    low = decimate(track, 10.0)
    assert low.fps == 10.0 and low.n_frames == 30
    assert low.face is not None and list(low.face.values[:4, 2]) == [0, 30, 60, 90]
    back = interpolate_to(low, 30.0, 88)
    assert back.face is not None and np.array_equal(back.face.values[:, 2], np.arange(88) * 10)
    with pytest.raises(Mp4fbaError, match="only lowers"):
        decimate(track, 60.0)
    with pytest.raises(Mp4fbaError, match="positive"):
        decimate(track, 0.0)


def test_encode_fps_writes_the_lower_rate_and_compare_interpolates(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fap = tmp_path / "jaw.fap"
    fap.write_text(format_fap(jaw_track(91)), encoding="utf-8")  # the last frame is kept
    out = tmp_path / "jaw.fba"
    assert main(["encode", str(fap), "-o", str(out), "--fps", "10"]) == 0
    assert "decimated from 30 to 10 frames/s: 91 -> 31 frames" in capsys.readouterr().out
    decoded = decode(out.read_bytes())
    last = decoded.frames[-1]
    assert decoded.track.fps == 10.0 and last.number + last.skip == 30
    result = compare(fap, out)
    assert result.fps == 10.0 and result.frames == 31
    assert result.max_steps <= 0.5 + 1e-9  # the ramp comes back between the kept frames
    plain = tmp_path / "plain.fba"
    assert main(["encode", str(fap), "-o", str(plain)]) == 0
    assert decode(plain.read_bytes()).track.fps == 30.0  # off unless asked


def test_the_compositor_interpolates_between_adjacent_frames_only_when_told() -> None:
    face = FaceTrack.empty(3)
    face.mask[:, 2] = True
    face.values[:, 2] = [100, 300, 300]
    times = np.array([0.0, 0.1, 0.5])  # frames 2..4 of the 10 frames/s stream are skipped
    held = FaceSchedule(face, times)
    smooth = FaceSchedule(face, times, step=0.1)
    assert held.at(0.05)[2] == 100
    assert smooth.at(0.05)[2] == pytest.approx(200)
    assert smooth.at(0.3)[2] == 300  # across skipped frames the decoder holds
    body = BodyTrack(np.ones((2, 296), bool), np.zeros((2, 296), np.int64))
    body.values[1, 0] = 1000
    values, known = BodySchedule(body, np.array([0.0, 0.1]), step=0.1).at(0.025)
    assert values[0] == pytest.approx(250) and known.all()
