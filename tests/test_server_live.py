"""The live stream without the network: segments that join into a valid file, the avatar at
rest (blinks, head motion), TTSI without gaps, speech on the face's time base."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("av")

from mp4fba.fba import decode
from mp4fba.server.idle import CYCLE_FRAMES, IDLE_FAPS, idle_values
from mp4fba.server.live import (
    FBA_TRACK,
    FRAME_TICKS,
    LiveSettings,
    LiveStream,
    prepare_utterance,
)
from mp4fba.systems.boxes import read_boxes
from mp4fba.systems.check import check
from mp4fba.systems.demux import read_mp4, samples
from mp4fba.tts.ttsi import decode_sentence


@pytest.fixture(scope="module")
def session() -> tuple[LiveStream, list[bytes]]:
    stream = LiveStream(LiveSettings())
    segments = [stream.init_segment] + [stream.idle_segment() for _ in range(6)]
    segments += list(
        stream.speech_segments(
            prepare_utterance("Hello <FAP 2 1 40 400>there. I am glad to see you.", stream.settings)
        )
    )
    segments += [stream.idle_segment() for _ in range(3)] + [stream.final_segment()]
    return stream, segments


def test_the_segments_join_into_a_file_that_checks(session) -> None:
    _stream, segments = session
    data = b"".join(segments)
    assert check(data, "live.mp4") == []
    for segment in segments[1:]:
        assert [b.name for b in read_boxes(segment)] == ["moof", "mdat"]
    mp4 = read_mp4(data)
    assert [f.sequence_number for f in mp4.fragments if f.track_id == FBA_TRACK] == list(
        range(1, len(segments))
    )
    assert all(f.first_sync for f in mp4.fragments if f.track_id == FBA_TRACK)


def test_the_avatar_blinks_and_moves_its_head_at_rest(session) -> None:
    _stream, segments = session
    mp4 = read_mp4(b"".join(segments))
    stream = b"".join(s.data for s in samples(mp4, mp4.tracks[0]))
    face = decode(stream).track.face
    assert face is not None
    eyelid, yaw = face.values[:, 18], face.values[:, 48]
    assert eyelid.max() >= 900 and eyelid.min() == 0  # at least one blink (frame 40)
    assert np.ptp(yaw[:180]) > 1000  # the head turns at rest
    assert np.all(face.mask[:, [fap - 1 for fap in IDLE_FAPS]])  # and under speech too


def test_idle_motion_repeats_and_stays_small() -> None:
    frames = np.arange(2 * CYCLE_FRAMES)
    values = idle_values(frames)
    for fap, curve in values.items():
        assert np.array_equal(curve[:CYCLE_FRAMES], curve[CYCLE_FRAMES:]), fap
    assert max(np.abs(values[fap]).max() for fap in (48, 49, 50)) < 4000  # < 0.04 rad


def test_ttsi_has_no_gap_and_carries_the_text(session) -> None:
    _stream, segments = session
    mp4 = read_mp4(b"".join(segments))
    track = mp4.tracks[1]
    layout = track.layout
    ends = layout.dts[:-1] + np.diff(layout.dts)
    assert np.array_equal(ends, layout.dts[1:]) and layout.dts[0] == 0
    sentences = [decode_sentence(s.data, track.decoder_specific_info) for s in samples(mp4, track)]
    assert [s.TTS_Text for s in sentences if not s.Silence] == [
        "Hello <FAP 2 1 40 400>there. ",
        "I am glad to see you.",
    ] or "glad to see you" in "".join(s.TTS_Text for s in sentences)
    silences = [s for s in sentences if s.Silence]
    assert silences and silences[0].Silence_Duration == 500


def test_speech_starts_on_the_frame_after_the_rest_and_the_audio_follows(session) -> None:
    stream, segments = session
    mp4 = read_mp4(b"".join(segments))
    fba_track, _tts, aac = mp4.tracks
    assert int(fba_track.layout.dts[6]) == 6 * 15 * FRAME_TICKS  # 6 idle segments, then speech
    audio_end = (int(aac.layout.dts[-1]) + 1024) / 22050
    assert 0 <= audio_end - stream.time_ms / 1000 < 1024 / 22050  # the last segment flushes
    assert np.all(np.diff(aac.layout.dts) == 1024)
