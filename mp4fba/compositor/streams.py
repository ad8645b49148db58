"""The compositor's streams decoded: an FBA stream into a track with frame times, and the speech
from a text (espeak-ng), a TTSI stream or a WAV file; the face driven by the synthesized
speech's phonemes and bookmarks where no FBA stream does."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mp4fba.animation import Track
from mp4fba.compositor.presentation import Presentation, Speech
from mp4fba.errors import Mp4fbaError


def decode_fba(
    data: bytes, name: str, first_time: float = 0.0, bap_steps: str = "std"
) -> tuple[Track, np.ndarray]:
    """Decode an FBA stream (BAPs with the `bap_steps` table): its track and each frame's time
    in seconds."""
    from mp4fba.fba.decoder import decode

    try:
        decoded = decode(data, name=name, bap_steps=bap_steps)
    except Mp4fbaError as error:
        raise error.located(file=name) from None
    pts = np.array([f.pts_ms for f in decoded.frames], np.float64) / 1000.0
    if len(pts) and pts[0] != 0:
        pts = pts - pts[0]
    return decoded.track, pts + first_time


def speech_from_text(text: str, voice: str | None = None) -> Speech:
    """Synthesize a text (bookmarks allowed) with espeak-ng."""
    from mp4fba.tts.espeak import DEFAULT_VOICE, synthesize

    spoken = synthesize(text, voice=voice or DEFAULT_VOICE)
    return Speech(np.asarray(spoken.samples, np.int16), int(spoken.sample_rate), "espeak-ng")


def speech_from_ttsi(
    config: bytes,
    sentences: list[tuple[float, bytes]],
    name: str,
    end_ms: float | None = None,
    notes: list[str] | None = None,
) -> Speech:
    """Decode the TTS_Sentences of a TTSI stream and speak each at its own time (in ms), as
    ``speech.py`` lays them out; `end_ms` is the stream's stated end, notes go to `notes`."""
    from mp4fba.compositor.speech import lay_out, voice_for
    from mp4fba.tts.ttsi import decode_config, decode_sentence

    try:
        tts_config = decode_config(config)
    except Mp4fbaError as error:
        raise error.located(file=name, path="TTSI AudioSpecificConfig") from None
    decoded = []
    for index, (time, au) in enumerate(sentences):
        try:
            decoded.append((time, decode_sentence(au, config)))
        except Mp4fbaError as error:
            raise error.located(file=name, path=f"TTS_Sentence {index + 1}") from None
    language = tts_config.sequence.language
    timed = lay_out(
        decoded,
        language=language,
        sample_rate=tts_config.sampling_frequency or 22050,
        end_ms=end_ms,
        name=name,
    )
    if notes is not None:
        notes.extend(timed.notes)
    spoken = any(not item.silent for item in timed.placed)
    source = f"TTSI ({voice_for(language)})" if spoken else "silence"
    return Speech(timed.samples, timed.rate, source, timed.spoken)


def speech_from_ttsi_file(path: str | Path, notes: list[str] | None = None) -> Speech:
    """A .ttsi file spoken on its own time base (its duration, when stated, is its end)."""
    from mp4fba.tts.ttsi_file import read_ttsi_file

    stream = read_ttsi_file(path)
    end = stream.duration_ms
    return speech_from_ttsi(
        stream.config,
        stream.sentences,
        str(path),
        end if end is not None and np.isfinite(end) else None,
        notes,
    )


def read_wav(path: str | Path) -> Speech:
    """A 16-bit PCM WAV file (mono, or the first channel)."""
    import wave

    try:
        with wave.open(str(path), "rb") as w:
            if w.getsampwidth() != 2:
                raise Mp4fbaError("only 16-bit PCM WAV is read", file=str(path))
            frames = w.readframes(w.getnframes())
            samples = np.frombuffer(frames, "<i2").reshape(-1, w.getnchannels())[:, 0]
            return Speech(samples.copy(), w.getframerate(), str(path))
    except (wave.Error, EOFError, OSError) as error:
        raise Mp4fbaError(f"not a readable WAV file: {error}", file=str(path)) from None


def speech_track(presentation: Presentation) -> None:
    """Drive the face from the TTS stream's phonemes and bookmarks (paper Figure 2), each
    sentence's where it plays."""
    from mp4fba.tts.converter import speech_to_track
    from mp4fba.tts.espeak import Speech as Spoken

    spoken = presentation.speech.synthesized if presentation.speech is not None else None
    if isinstance(spoken, Spoken):
        presentation.track = speech_to_track(spoken, 30.0)
        presentation.times = np.arange(presentation.track.n_frames) / 30.0
