"""TTSI grammars (TTS_Sequence, TTS_Sentence), the .ttsi file, and malformed input."""

from __future__ import annotations

import contextlib
import math
import struct
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mp4fba.errors import Mp4fbaError
from mp4fba.tts.ttsi import (
    DEFAULT_SEQUENCE,
    F0Point,
    LipShape,
    PhonemeProsody,
    TtsProsody,
    TtsSentence,
    TtsSequence,
    TtsVideo,
    decode_config,
    decode_sentence,
    encode_sentence,
    encode_sequence,
    language_code,
    language_letters,
)
from mp4fba.tts.ttsi_file import (
    TtsiStream,
    format_ttsi,
    parse_ttsi,
    read_ttsi_file,
    write_ttsi_file,
)
from mp4fba.tts.ttsi_speech import speech_rate_level, voice_language

FLAGS = st.booleans()
SEQUENCES = st.builds(
    TtsSequence,
    st.integers(0, 31),
    st.integers(0, (1 << 18) - 1),
    FLAGS,
    FLAGS,
    FLAGS,
    FLAGS,
    FLAGS,
    FLAGS,
    FLAGS,
)
TEXT = st.text(st.characters(blacklist_characters="<>", blacklist_categories=("Cs",)), max_size=60)


def bits(n: int) -> st.SearchStrategy[int]:
    return st.integers(0, (1 << n) - 1)


@st.composite
def prosodies(draw: st.DrawFn) -> TtsProsody:
    dur, f0, energy = draw(FLAGS), draw(FLAGS), draw(FLAGS)
    phonemes = draw(
        st.lists(
            st.builds(
                PhonemeProsody,
                st.just(None) if not dur else bits(12),
                st.just(None)
                if not f0
                else st.lists(st.builds(F0Point, bits(8), bits(12)), max_size=4).map(tuple),
                st.just(None) if not energy else st.tuples(bits(8), bits(8), bits(8)),
            ),
            max_size=6,
        )
    )
    return TtsProsody(dur, f0, energy, draw(st.binary(max_size=20)), tuple(phonemes))


@st.composite
def sentences_for(draw: st.DrawFn, sequence: TtsSequence) -> TtsSentence:
    sentence_id = draw(bits(10))
    if draw(FLAGS):
        return TtsSentence(sentence_id, True, draw(bits(12)))
    text = draw(TEXT)
    if draw(FLAGS):
        text += draw(st.sampled_from(["<FAP 3 200 300>", "<FAP 2 4 10 50>", "<other>"])) + "x."
    return TtsSentence(
        sentence_id,
        False,
        None,
        Gender=draw(FLAGS) if sequence.Gender_Enable else None,
        Age=draw(bits(3)) if sequence.Age_Enable else None,
        Speech_Rate=(
            draw(bits(4)) if sequence.Speech_Rate_Enable and not sequence.Video_Enable else None
        ),
        TTS_Text=text,
        prosody=draw(prosodies()) if sequence.Prosody_Enable else None,
        video=(
            draw(st.builds(TtsVideo, bits(16), bits(16), bits(10)))
            if sequence.Video_Enable
            else None
        ),
        lip_shape=(
            tuple(draw(st.lists(st.builds(LipShape, bits(16), bits(8)), max_size=5)))
            if sequence.Lip_Shape_Enable
            else None
        ),
    )


@st.composite
def sequence_and_sentences(draw: st.DrawFn) -> tuple[TtsSequence, list[TtsSentence]]:
    sequence = draw(SEQUENCES)
    return sequence, draw(st.lists(sentences_for(sequence), min_size=1, max_size=4))


@settings(max_examples=150, deadline=None)
@given(sequence_and_sentences(), st.sampled_from([22050, 16000, 44100, 12345]))
def test_encode_then_decode_gives_back_every_field(
    case: tuple[TtsSequence, list[TtsSentence]], frequency: int
) -> None:
    sequence, sentences = case
    config = encode_sequence(sequence, frequency)
    decoded = decode_config(config)
    assert decoded.sequence == sequence
    assert (decoded.sampling_frequency, decoded.channels) == (frequency, 1)
    for sentence in sentences:
        au = encode_sentence(sentence, sequence)
        back = decode_sentence(au, config)
        assert back == sentence
        assert [m.tag() for m in back.bookmarks] == [
            tag for tag in ("<FAP 3 200 300>", "<FAP 2 4 10 50>") if tag in sentence.TTS_Text
        ]
        assert decode_sentence(au, sequence) == back


def test_a_tts_sequence_is_30_bits_in_a_6_byte_config() -> None:
    config = encode_sequence(TtsSequence(1, language_code("eng"), *([True] * 7)))
    assert len(config) == 6
    value = int.from_bytes(config, "big") >> 5  # 43 bits used, 5 bits of padding
    assert value >> 38 == 12  # audioObjectType TTSI
    assert (value >> 34) & 0xF == 7  # 22050 Hz
    assert (value >> 30) & 0xF == 1  # mono
    assert value & ((1 << 30) - 1) == (1 << 25) | (language_code("eng") << 7) | 0x7F


def test_a_text_sentence_has_the_standard_bit_layout() -> None:
    au = encode_sentence(
        TtsSentence(TTS_Sentence_ID=5, Speech_Rate=8, TTS_Text="Hi"), DEFAULT_SEQUENCE
    )
    # TTS_Sentence_ID 10 | Silence 1 | Speech_Rate 4 | Length_of_Text 12 | "Hi" | 5 pad bits
    expected = (5 << 33) | (0 << 32) | (8 << 28) | (2 << 16) | (ord("H") << 8) | ord("i")
    assert au == (expected << 5).to_bytes(6, "big")


def test_language_codes() -> None:
    assert language_code("eng") == (5 << 12) | (14 << 6) | 7
    assert language_letters(language_code("deu")) == "deu"
    assert language_letters(0) is None
    assert voice_language("en-us") == "eng" and voice_language("de") == "deu"
    assert voice_language("xx") == "und"
    with pytest.raises(Mp4fbaError):
        language_code("en")
    assert [speech_rate_level(w) for w in (80, 175, 200, 450)] == [4, 8, 9, 15]


@pytest.mark.parametrize(
    ("sentence", "words"),
    [
        (TtsSentence(TTS_Text="x" * 4096, Speech_Rate=8), "4095"),
        (TtsSentence(TTS_Text="x"), "Speech_Rate"),
        (TtsSentence(TTS_Text="x", Speech_Rate=8, Age=3), "Age"),
        (TtsSentence(TTS_Text="x", Speech_Rate=16), "Speech_Rate = 16"),
        (TtsSentence(TTS_Sentence_ID=1024, TTS_Text="x", Speech_Rate=8), "TTS_Sentence_ID"),
        (TtsSentence(Silence=True), "Silence_Duration"),
    ],
)
def test_sentences_that_do_not_fit_the_sequence_are_refused(
    sentence: TtsSentence, words: str
) -> None:
    with pytest.raises(Mp4fbaError) as caught:
        encode_sentence(sentence, DEFAULT_SEQUENCE)
    assert words in caught.value.message


def test_truncated_padded_and_bad_access_units_are_errors() -> None:
    au = encode_sentence(TtsSentence(TTS_Text="Hello there.", Speech_Rate=8))
    for cut in range(len(au)):
        with pytest.raises(Mp4fbaError):
            decode_sentence(au[:cut])
    with pytest.raises(Mp4fbaError, match="follow the end"):
        decode_sentence(au + b"\0")
    with pytest.raises(Mp4fbaError, match="must be 0"):
        decode_sentence(au[:-1] + bytes([au[-1] | 1]))
    not_utf8 = ((8 << 28) | (2 << 16) | 0xFFFE) << 5  # Length_of_Text 2, bytes FF FE
    with pytest.raises(Mp4fbaError, match="UTF-8"):
        decode_sentence(not_utf8.to_bytes(6, "big"))
    with pytest.raises(Mp4fbaError, match="in TTS_Text"):
        decode_sentence(encode_sentence(TtsSentence(TTS_Text="<FAP 99 1 1>", Speech_Rate=8)))
    with pytest.raises(Mp4fbaError, match="audioObjectType is 2"):
        decode_config(b"\x12\x10")


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=40), SEQUENCES)
def test_random_bytes_decode_or_fail_cleanly(data: bytes, sequence: TtsSequence) -> None:
    for action in (
        lambda: decode_sentence(data, sequence),
        lambda: decode_config(data),
        lambda: parse_ttsi(b"TTSI\x01" + data),
    ):
        with contextlib.suppress(Mp4fbaError):
            action()


def _stream() -> TtsiStream:
    config = encode_sequence(DEFAULT_SEQUENCE)
    aus = [
        encode_sentence(TtsSentence(i, TTS_Text=t, Speech_Rate=8))
        for i, t in enumerate(["Hello <FAP 3 100 200>world. ", "Grüße! "])
    ]
    return TtsiStream(config, [(0.0, aus[0]), (1234.5, aus[1])], 2500.25)


def test_ttsi_file_round_trip(tmp_path: Path) -> None:
    stream = _stream()
    path = tmp_path / "a.ttsi"
    write_ttsi_file(path, stream)
    back = read_ttsi_file(path)
    assert back == stream
    assert [s.TTS_Text for _t, s in back.decoded()] == ["Hello <FAP 3 100 200>world. ", "Grüße! "]
    assert back.sequence == DEFAULT_SEQUENCE
    unknown = TtsiStream(stream.config, stream.sentences, None)
    assert parse_ttsi(format_ttsi(unknown)).duration_ms is None


def test_ttsi_file_damage_is_reported_with_its_byte(tmp_path: Path) -> None:
    data = format_ttsi(_stream())
    for cut in (0, 3, 7, 20, len(data) - 1):
        with pytest.raises(Mp4fbaError):
            parse_ttsi(data[:cut])
    with pytest.raises(Mp4fbaError, match="follow the last sentence"):
        parse_ttsi(data + b"x")
    with pytest.raises(Mp4fbaError, match=r"not a .ttsi file"):
        parse_ttsi(b"RIFF" + data[4:])
    huge_count = data[: 4 + 3 + 6 + 8] + struct.pack(">I", 10**9) + data[4 + 3 + 6 + 12 :]
    with pytest.raises(Mp4fbaError, match="more than its size allows") as caught:
        parse_ttsi(huge_count)
    assert caught.value.byte == 21
    backwards = TtsiStream(_stream().config, list(reversed(_stream().sentences)), None)
    with pytest.raises(Mp4fbaError, match="never decrease"):
        format_ttsi(backwards)
    with pytest.raises(Mp4fbaError, match="never decrease"):
        format_ttsi(TtsiStream(_stream().config, [(math.nan, b"")], None))
    (tmp_path / "bad.ttsi").write_bytes(data[:-1])
    with pytest.raises(Mp4fbaError) as caught:
        read_ttsi_file(tmp_path / "bad.ttsi")
    assert caught.value.file == str(tmp_path / "bad.ttsi")


def test_report_and_check_of_a_ttsi_file() -> None:
    from mp4fba.tts.report import check, format_report, info_report, is_ttsi

    data = format_ttsi(_stream())
    assert is_ttsi(data) and not is_ttsi(b"\0\0\1\xba")
    report = info_report(data, "a.ttsi")
    assert report["sequence"]["language"] == "eng" and report["sampling_frequency"] == 22050
    assert [s["bookmarks"] for s in report["sentences"]] == [["<FAP 3 100 200>"], []]
    assert report["kbit_per_s"] == pytest.approx(
        sum(len(au) for _t, au in _stream().sentences) * 8 / 2500.25
    )
    text = format_report(report)
    assert "2 sentences" in text and "'Grüße! '" in text and "1234.5 ms" in text
    assert check(data, "a.ttsi") == []
    (problem,) = check(data[:-3], "a.ttsi")
    assert problem.file == "a.ttsi" and "sentence 1" in problem.message
    with pytest.raises(Mp4fbaError):
        info_report(b"TTSI\2", "b.ttsi")
