"""What a .ttsi file holds, and its problems, for `mp4fba info` and `mp4fba check`.

Same interface as the other reporters: ``info_report(data, name, **options) -> dict``,
``format_report(report) -> str`` and ``check(data, name, **options) -> list[Mp4fbaError]``.
"""

from __future__ import annotations

from typing import Any

from mp4fba.errors import Mp4fbaError
from mp4fba.tts.ttsi import decode_config, decode_sentence
from mp4fba.tts.ttsi_file import FILE_MAGIC, parse_ttsi

TEXT_PREVIEW = 60


def is_ttsi(data: bytes) -> bool:
    """True when `data` starts like a .ttsi file."""
    return data[:4] == FILE_MAGIC


def info_report(data: bytes, name: str, **_options: Any) -> dict[str, Any]:
    """The configuration and the sentences of a .ttsi file."""
    try:
        stream = parse_ttsi(data)
    except Mp4fbaError as error:
        raise error.located(file=name) from None
    config = decode_config(stream.config)
    sequence = config.sequence
    sentences = []
    for time, au in stream.sentences:
        sentence = decode_sentence(au, sequence)
        sentences.append(
            {
                "time_ms": time,
                "bytes": len(au),
                "id": sentence.TTS_Sentence_ID,
                "silence": sentence.Silence,
                "text": sentence.TTS_Text,
                "bookmarks": [mark.tag() for mark in sentence.bookmarks],
            }
        )
    duration = stream.duration_ms
    payload = sum(len(au) for _t, au in stream.sentences)
    return {
        "file": name,
        "kind": "ttsi",
        "sequence": {
            "TTS_Sequence_ID": sequence.TTS_Sequence_ID,
            "Language_Code": sequence.Language_Code,
            "language": sequence.language,
            **sequence.flags(),
        },
        "sampling_frequency": config.sampling_frequency,
        "channels": config.channels,
        "duration_ms": duration,
        "sentences": sentences,
        "au_bytes": payload,
        "kbit_per_s": (payload * 8 / duration) if duration else None,
    }


def format_report(report: dict[str, Any]) -> str:
    """The report as text."""
    sequence = report["sequence"]
    flags = [
        key.removesuffix("_Enable")
        for key, value in sequence.items()
        if key.endswith("_Enable") and value
    ]
    duration = report["duration_ms"]
    lines = [
        f"{report['file']}: TTSI stream (ISO/IEC 14496-3 subpart 6)",
        (
            f"  language {sequence['language'] or '?'} "
            f"(Language_Code {sequence['Language_Code']}), "
            f"TTS_Sequence_ID {sequence['TTS_Sequence_ID']}, enabled: {', '.join(flags) or 'none'}"
        ),
        f"  {len(report['sentences'])} sentences, {report['au_bytes']} bytes, "
        + (
            f"{duration / 1000:.3f} s, {report['kbit_per_s']:.3f} kbit/s"
            if duration
            else "duration unknown"
        ),
    ]
    for sentence in report["sentences"]:
        text = sentence["text"].replace("\n", " ")
        if len(text) > TEXT_PREVIEW:
            text = text[: TEXT_PREVIEW - 3] + "..."
        what = "silence" if sentence["silence"] else repr(text)
        lines.append(
            f"  {sentence['time_ms']:10.1f} ms  #{sentence['id']:<4} "
            f"{sentence['bytes']:5d} B  {what}"
            + (f"  [{len(sentence['bookmarks'])} bookmarks]" if sentence["bookmarks"] else "")
        )
    return "\n".join(lines)


def check(data: bytes, name: str, **_options: Any) -> list[Mp4fbaError]:
    """Problems of a .ttsi file: the first syntax error of its container, config or sentences
    (each AU is decoded with the stream's TTS_Sequence), or none."""
    try:
        parse_ttsi(data)
    except Mp4fbaError as error:
        return [error.located(file=name)]
    return []
