"""Speak a text and animate a face in sync with it: the WAV, the TTSI stream, the FAPs (as a
.fap file and as an FBA stream), all made from one synthesis (paper section 2.2)."""

from __future__ import annotations

from collections.abc import Callable

from mp4fba.animation import Track
from mp4fba.errors import Mp4fbaError
from mp4fba.fba import EncoderSettings, encode
from mp4fba.fba.rate import fba_frame_rate
from mp4fba.formats.fapfile import format_fap
from mp4fba.outputs import check_outputs, write_outputs
from mp4fba.tts.converter import speech_to_track
from mp4fba.tts.espeak import DEFAULT_RATE_WPM, DEFAULT_VOICE, Speech, synthesize, wav_bytes
from mp4fba.tts.ttsi_file import format_ttsi
from mp4fba.tts.ttsi_speech import ttsi_stream

MOUTH_MODES = ("both", "visemes", "faps")
POLICIES = ("efficient", "reference")


def speak(
    text: str,
    *,
    output: str | None = None,
    wav: str | None = None,
    ttsi: str | None = None,
    fap: str | None = None,
    fps: float = 30.0,
    voice: str = DEFAULT_VOICE,
    rate_wpm: int = DEFAULT_RATE_WPM,
    fap_quant: int = 1,
    mouth: str = "both",
    progress: Callable[[int, int], None] | None = None,
    policy: str = "reference",
) -> tuple[Speech, Track]:
    """Synthesize `text` and write the requested outputs; returns the speech and the track.
    The FBA stream follows `policy`: "reference" (the reference encoder's choices, a plane
    start code before every frame) or "efficient" (`mp4fba.fba.speech`: visemes alone where
    that is cheaper, within half a step of every value)."""
    if not any((output, wav, ttsi, fap)):
        raise Mp4fbaError("nothing to write: give -o OUT.fba, --fap, --wav or --ttsi")
    if not 0 <= fap_quant <= 31:
        raise Mp4fbaError(f"fap_quant must be 0..31, not {fap_quant}")
    if policy not in POLICIES:
        raise Mp4fbaError(f"policy must be 'efficient' or 'reference', not {policy!r}")
    check_outputs((output, wav, ttsi, fap))  # before the synthesis
    offset = 0
    if output:  # animate on the very time base the stream will carry
        fps, offset = fba_frame_rate(fps)
    speech = synthesize(text, voice=voice, rate_wpm=rate_wpm, progress=progress)
    if not speech.words and not speech.bookmarks:
        raise Mp4fbaError("the text has nothing to speak")
    track = speech_to_track(speech, fps, visemes=mouth != "faps", mouth_faps=mouth != "visemes")
    files: list[tuple[str, bytes | str]] = []  # everything is made first, then written
    if output and policy == "efficient":
        from mp4fba.fba.speech import encode_speech

        files.append((output, encode_speech(track, fap_quant=fap_quant, frequency_offset=offset)))
    elif output:
        files.append(
            (
                output,
                encode(
                    track,
                    EncoderSettings(fap_quant=fap_quant, start_codes=True, frequency_offset=offset),
                ),
            )
        )
    if fap:
        files.append((fap, format_fap(track)))
    if wav:
        files.append((wav, wav_bytes(speech)))
    if ttsi:
        files.append((ttsi, format_ttsi(ttsi_stream(speech))))
    write_outputs(files)
    return speech, track
