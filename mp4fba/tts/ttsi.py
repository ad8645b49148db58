"""TTSI elementary stream (ISO/IEC 14496-3 subpart 6): TTS_Sequence, TTS_Sentence, .ttsi files.

The grammars run over the bit-expanded stream (one byte per bit, as numpy.unpackbits gives),
so fields of any width follow each other as in the syntax tables of 14496-3 subpart 6.
TTS_Sequence is complete in the public sources; TTS_Sentence is complete up to
Energy_Contour_Enable, and the rest (phonemes, prosody, video, lip shapes) follows the field
names of the semantics with widths the project chose (docs/decisions.md). Each access unit is
one TTS_Sentence, padded with zero bits to a whole byte.

The decoder configuration is an AudioSpecificConfig with audioObjectType 12 (TTSI) whose
TTSSpecificConfig is the TTS_Sequence (14496-3 §1.6.2.1), padded with zero bits to whole bytes.

The ``.ttsi`` file is in `mp4fba.tts.ttsi_file`; a stream of synthesized speech is made in
`mp4fba.tts.ttsi_speech`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from construct import (
    Adapter,
    Array,
    BitsInteger,
    Bytes,
    ConstructError,
    Flag,
    If,
    PrefixedArray,
    Rebuild,
    Struct,
    Tell,
    this,
)

from mp4fba.bitgrammar import Record, check_padding, expand_bits, fields_of, pack_bits, record_of
from mp4fba.errors import Mp4fbaError
from mp4fba.tts.bookmarks import Bookmark, parse_text

AUDIO_OBJECT_TYPE_TTSI = 12
SAMPLING_FREQUENCIES = (
    96000,
    88200,
    64000,
    48000,
    44100,
    32000,
    24000,
    22050,
    16000,
    12000,
    11025,
    8000,
    7350,
)
SEQUENCE_FLAGS = (
    "Gender_Enable",
    "Age_Enable",
    "Speech_Rate_Enable",
    "Prosody_Enable",
    "Video_Enable",
    "Lip_Shape_Enable",
    "Trick_Mode_Enable",
)


def _speaking_and(*names: str, unless: str | None = None) -> Callable[[Any], bool]:
    """A condition: the sentence is not silent, and the TTS_Sequence flags (parse parameters)
    `names` are set and `unless` is not."""

    def condition(ctx: Any) -> bool:
        sequence = ctx._root._params
        return (
            not ctx.Silence
            and all(sequence[n] for n in names)
            and not (unless and sequence[unless])
        )

    return condition


class _BitBytes(Adapter):  # type: ignore[misc]
    """Whole bytes inside a bit-expanded stream (8 bit-bytes each)."""

    def _decode(self, obj: bytes, context: Any, path: str) -> bytes:
        return pack_bits(obj)

    def _encode(self, obj: bytes, context: Any, path: str) -> bytes:
        return expand_bits(obj)


def _byte_string(length: Callable[[Any], int]) -> _BitBytes:
    return _BitBytes(Bytes(lambda ctx: 8 * length(ctx)))


# 14496-3 subpart 6: TTSSpecificConfig() = TTS_Sequence().
TTS_Sequence = Struct(
    "TTS_Sequence_ID" / BitsInteger(5),
    "Language_Code" / BitsInteger(18),
    "Gender_Enable" / Flag,
    "Age_Enable" / Flag,
    "Speech_Rate_Enable" / Flag,
    "Prosody_Enable" / Flag,
    "Video_Enable" / Flag,
    "Lip_Shape_Enable" / Flag,
    "Trick_Mode_Enable" / Flag,
)

# 14496-3 §1.6.2.1 AudioSpecificConfig() for audioObjectType 12.
AudioSpecificConfig = Struct(
    "audioObjectType" / BitsInteger(5),
    "samplingFrequencyIndex" / BitsInteger(4),
    "samplingFrequency" / If(this.samplingFrequencyIndex == 15, BitsInteger(24)),
    "channelConfiguration" / BitsInteger(4),
    "TTSSpecificConfig" / TTS_Sequence,
    "end" / Tell,
)

# ---- the Python model ------------------------------------------------------------------


def language_code(iso639: str) -> int:
    """Language_Code for a three-letter ISO 639-2 code: 6 bits per letter, a = 1 (decisions.md)."""
    letters = iso639.lower()
    if len(letters) != 3 or not all("a" <= c <= "z" for c in letters):
        raise Mp4fbaError(f"a language is named by three letters a..z (ISO 639-2), not {iso639!r}")
    return sum((ord(c) - 0x60) << shift for c, shift in zip(letters, (12, 6, 0), strict=True))


def language_letters(code: int) -> str | None:
    """The ISO 639-2 letters of a Language_Code, or None if it holds no three letters."""
    values = [(code >> shift) & 0x3F for shift in (12, 6, 0)]
    if not all(1 <= v <= 26 for v in values):
        return None
    return "".join(chr(0x60 + v) for v in values)


@dataclass(frozen=True)
class TtsSequence:
    """TTS_Sequence, the decoder configuration of a TTSI stream: the fields of the grammar
    `TTS_Sequence` under its names."""

    TTS_Sequence_ID: int = 0
    Language_Code: int = 0
    Gender_Enable: bool = False
    Age_Enable: bool = False
    Speech_Rate_Enable: bool = False
    Prosody_Enable: bool = False
    Video_Enable: bool = False
    Lip_Shape_Enable: bool = False
    Trick_Mode_Enable: bool = False

    @property
    def language(self) -> str | None:
        """The ISO 639-2 letters of Language_Code (None when it holds none)."""
        return language_letters(self.Language_Code)

    def flags(self) -> dict[str, bool]:
        """The seven *_Enable flags (the parameters TTS_Sentence is parsed with)."""
        return {name: getattr(self, name) for name in SEQUENCE_FLAGS}


@dataclass(frozen=True)
class F0Point:
    """One point of a phoneme's F0 contour."""

    F0_contour_each_phoneme: int
    F0_contour_time: int


@dataclass(frozen=True)
class PhonemeProsody:
    """One phoneme's prosody: duration (ms), F0 points and 3 energy values (start, middle,
    end); each is there when the prosody part enables it."""

    Dur_each_phoneme: int | None = None
    F0: tuple[F0Point, ...] | None = None
    Energy_contour_each_phoneme: tuple[int, int, int] | None = None


@dataclass(frozen=True)
class TtsProsody:
    """The prosody part of a TTS_Sentence: phoneme symbols and per-phoneme values."""

    Dur_Enable: bool
    F0_Contour_Enable: bool
    Energy_Contour_Enable: bool
    Phoneme_Symbols: bytes
    phonemes: tuple[PhonemeProsody, ...]


@dataclass(frozen=True)
class TtsVideo:
    """The Video_Enable part of a TTS_Sentence."""

    Sentence_Duration: int
    Position_in_Sentence: int
    Offset: int


@dataclass(frozen=True)
class LipShape:
    """One lip shape of the Lip_Shape_Enable part: its time in the sentence and its shape."""

    Lip_Shape_in_Sentence: int
    Lip_Shape: int


@dataclass(frozen=True)
class TtsSentence:
    """TTS_Sentence: one access unit, its fields under the syntax's names. ``bookmarks`` are
    the FAP bookmarks in ``TTS_Text`` (the text, UTF-8 in the stream).

    Fields the TTS_Sequence does not enable are None. Units (decisions.md): Silence_Duration
    in ms, Gender True = female, Speech_Rate 0..15 with 8 normal, Age the code of Table 6.3.
    """

    TTS_Sentence_ID: int = 0
    Silence: bool = False
    Silence_Duration: int | None = None
    Gender: bool | None = None
    Age: int | None = None
    Speech_Rate: int | None = None
    TTS_Text: str = ""
    prosody: TtsProsody | None = None
    video: TtsVideo | None = None
    lip_shape: tuple[LipShape, ...] | None = None
    bookmarks: tuple[Bookmark, ...] = field(default=(), compare=False)


class _Utf8(Adapter):  # type: ignore[misc]
    """TTS_Text: UTF-8 bytes in the stream, text in the model."""

    def _decode(self, obj: bytes, context: Any, path: str) -> str:
        try:
            return obj.decode("utf-8")
        except UnicodeDecodeError as error:
            raise Mp4fbaError(
                f"TTS_Text is not UTF-8 text ({error.reason})", byte=error.start
            ) from None

    def _encode(self, obj: str, context: Any, path: str) -> bytes:
        return obj.encode("utf-8")


# Per phoneme, inside the prosody part (widths chosen by the project, decisions.md).
Phoneme_Prosody = Struct(
    "Dur_each_phoneme" / If(this._.Dur_Enable, BitsInteger(12)),
    "F0"
    / If(
        this._.F0_Contour_Enable,
        PrefixedArray(  # Num_F0, then the points
            BitsInteger(5),
            Record(
                F0Point,
                Struct(
                    "F0_contour_each_phoneme" / BitsInteger(8),
                    "F0_contour_time" / BitsInteger(12),
                ),
            ),
        ),
    ),
    "Energy_contour_each_phoneme" / If(this._.Energy_Contour_Enable, Array(3, BitsInteger(8))),
)

Prosody = Struct(
    "Dur_Enable" / Flag,
    "F0_Contour_Enable" / Flag,
    "Energy_Contour_Enable" / Flag,
    "Number_of_Phonemes" / Rebuild(BitsInteger(10), lambda c: len(c.phonemes)),
    "Phonemes_Symbols_Length" / Rebuild(BitsInteger(13), lambda c: len(c.Phoneme_Symbols)),
    "Phoneme_Symbols" / _byte_string(this.Phonemes_Symbols_Length),
    "phonemes" / Array(this.Number_of_Phonemes, Record(PhonemeProsody, Phoneme_Prosody)),
)

Video_Sync = Struct(
    "Sentence_Duration" / BitsInteger(16),
    "Position_in_Sentence" / BitsInteger(16),
    "Offset" / BitsInteger(10),
)

# Number_of_Lip_Shape, then the lip shapes
Lip_Shapes = PrefixedArray(
    BitsInteger(10),
    Record(
        LipShape, Struct("Lip_Shape_in_Sentence" / BitsInteger(16), "Lip_Shape" / BitsInteger(8))
    ),
)

# 14496-3 subpart 6 TTS_Sentence() (parse with the TTS_Sequence flags as parameters).
TTS_Sentence = Struct(
    "TTS_Sentence_ID" / BitsInteger(10),
    "Silence" / Flag,
    "Silence_Duration" / If(this.Silence, BitsInteger(12)),
    "Gender" / If(_speaking_and("Gender_Enable"), Flag),
    "Age" / If(_speaking_and("Age_Enable"), BitsInteger(3)),
    "Speech_Rate" / If(_speaking_and("Speech_Rate_Enable", unless="Video_Enable"), BitsInteger(4)),
    "Length_of_Text"
    / If(
        lambda c: not c.Silence,
        Rebuild(BitsInteger(12), lambda c: len(c.TTS_Text.encode("utf-8"))),
    ),
    "TTS_Text" / If(lambda c: not c.Silence, _Utf8(_byte_string(this.Length_of_Text))),
    "prosody" / If(_speaking_and("Prosody_Enable"), Record(TtsProsody, Prosody)),
    "video" / If(_speaking_and("Video_Enable"), Record(TtsVideo, Video_Sync)),
    "lip_shape" / If(_speaking_and("Lip_Shape_Enable"), Lip_Shapes),
    "end" / Tell,
)


def _ranged(value: int | None, bits: int, name: str) -> None:
    if value is not None and not 0 <= value < (1 << bits):
        raise Mp4fbaError(f"{name} = {value} does not fit in {bits} bits")


def _parse(grammar: Struct, bits: bytes, what: str, **parameters: Any) -> Any:
    try:
        return grammar.parse(bits, **parameters)
    except ConstructError as error:
        path = (getattr(error, "path", "") or "").replace("(parsing) -> ", "").strip()
        field_name = f" (in {path})" if path else ""
        raise Mp4fbaError(
            f"the {what} ends before it is complete{field_name}", bit=len(bits)
        ) from None


def encode_sequence(
    sequence: TtsSequence, sampling_frequency: int = 22050, channels: int = 1
) -> bytes:
    """The AudioSpecificConfig (decoder specific info) carrying `sequence`."""
    _ranged(sequence.TTS_Sequence_ID, 5, "TTS_Sequence_ID")
    _ranged(sequence.Language_Code, 18, "Language_Code")
    _ranged(channels, 4, "channelConfiguration")
    index = (
        SAMPLING_FREQUENCIES.index(sampling_frequency)
        if sampling_frequency in SAMPLING_FREQUENCIES
        else 15
    )
    _ranged(sampling_frequency if index == 15 else None, 24, "samplingFrequency")
    bits = AudioSpecificConfig.build(
        {
            "audioObjectType": AUDIO_OBJECT_TYPE_TTSI,
            "samplingFrequencyIndex": index,
            "samplingFrequency": sampling_frequency if index == 15 else None,
            "channelConfiguration": channels,
            "TTSSpecificConfig": fields_of(sequence),
        }
    )
    return pack_bits(bits)


@dataclass(frozen=True)
class TtsConfig:
    """A decoded AudioSpecificConfig of a TTSI stream."""

    sequence: TtsSequence
    sampling_frequency: int
    channels: int


def decode_config(config: bytes) -> TtsConfig:
    """The TTS_Sequence and audio header of an AudioSpecificConfig with audioObjectType 12."""
    bits = expand_bits(config)
    object_type = int("".join(str(b) for b in bits[:5]) or "0", 2)
    if len(bits) >= 5 and object_type != AUDIO_OBJECT_TYPE_TTSI:
        raise Mp4fbaError(f"audioObjectType is {object_type}, not 12 (TTSI)", bit=0)
    parsed = _parse(AudioSpecificConfig, bits, "AudioSpecificConfig")
    index = parsed.samplingFrequencyIndex
    if index == 15:
        frequency = parsed.samplingFrequency
    elif index < len(SAMPLING_FREQUENCIES):
        frequency = SAMPLING_FREQUENCIES[index]
    else:
        raise Mp4fbaError(f"samplingFrequencyIndex {index} is reserved", bit=5)
    check_padding(bits, parsed.end, "AudioSpecificConfig")
    sequence = record_of(TtsSequence, parsed.TTSSpecificConfig)
    return TtsConfig(sequence, frequency, parsed.channelConfiguration)


def _sequence_of(config: TtsSequence | bytes | None) -> TtsSequence:
    if config is None:
        return DEFAULT_SEQUENCE
    if isinstance(config, TtsSequence):
        return config
    return decode_config(config).sequence


def _check_sentence(sentence: TtsSentence, sequence: TtsSequence) -> None:
    _ranged(sentence.TTS_Sentence_ID, 10, "TTS_Sentence_ID")
    if sentence.Silence:
        _ranged(sentence.Silence_Duration, 12, "Silence_Duration")
        if sentence.Silence_Duration is None:
            raise Mp4fbaError("a silent TTS_Sentence needs its Silence_Duration")
        return
    present = {
        "Gender": (sentence.Gender, sequence.Gender_Enable),
        "Age": (sentence.Age, sequence.Age_Enable),
        "Speech_Rate": (
            sentence.Speech_Rate,
            sequence.Speech_Rate_Enable and not sequence.Video_Enable,
        ),
        "the prosody part": (sentence.prosody, sequence.Prosody_Enable),
        "the video part": (sentence.video, sequence.Video_Enable),
        "the lip shapes": (sentence.lip_shape, sequence.Lip_Shape_Enable),
    }
    for name, (value, wanted) in present.items():
        if (value is not None) != wanted:
            state = "enables" if wanted else "does not enable"
            raise Mp4fbaError(
                f"the TTS_Sequence {state} {name}, and the sentence "
                f"{'lacks' if wanted else 'has'} it"
            )
    _ranged(sentence.Age, 3, "Age")
    _ranged(sentence.Speech_Rate, 4, "Speech_Rate")
    length = len(sentence.TTS_Text.encode("utf-8"))
    if length > 4095:
        raise Mp4fbaError(f"TTS_Text is {length} bytes; Length_of_Text allows 4095")
    if sentence.prosody is not None:
        _check_prosody(sentence.prosody)
    if sentence.video is not None:
        _ranged(sentence.video.Sentence_Duration, 16, "Sentence_Duration")
        _ranged(sentence.video.Position_in_Sentence, 16, "Position_in_Sentence")
        _ranged(sentence.video.Offset, 10, "Offset")
    if sentence.lip_shape is not None:
        _ranged(len(sentence.lip_shape), 10, "Number_of_Lip_Shape")
        for shape in sentence.lip_shape:
            _ranged(shape.Lip_Shape_in_Sentence, 16, "Lip_Shape_in_Sentence")
            _ranged(shape.Lip_Shape, 8, "Lip_Shape")


def _check_prosody(prosody: TtsProsody) -> None:
    _ranged(len(prosody.phonemes), 10, "Number_of_Phonemes")
    _ranged(len(prosody.Phoneme_Symbols), 13, "Phonemes_Symbols_Length")
    for phoneme in prosody.phonemes:
        for flag, value, name in (
            (prosody.Dur_Enable, phoneme.Dur_each_phoneme, "Dur_each_phoneme"),
            (prosody.F0_Contour_Enable, phoneme.F0, "the F0 contour"),
            (
                prosody.Energy_Contour_Enable,
                phoneme.Energy_contour_each_phoneme,
                "the energy contour",
            ),
        ):
            if flag != (value is not None):
                raise Mp4fbaError(f"{name} of a phoneme must be given exactly when it is enabled")
        _ranged(phoneme.Dur_each_phoneme, 12, "Dur_each_phoneme")
        if phoneme.F0 is not None:
            _ranged(len(phoneme.F0), 5, "Num_F0")
            for point in phoneme.F0:
                _ranged(point.F0_contour_each_phoneme, 8, "F0_contour_each_phoneme")
                _ranged(point.F0_contour_time, 12, "F0_contour_time")
        if phoneme.Energy_contour_each_phoneme is not None:
            if len(phoneme.Energy_contour_each_phoneme) != 3:
                raise Mp4fbaError("a phoneme's energy contour has 3 values (start, middle, end)")
            for value in phoneme.Energy_contour_each_phoneme:
                _ranged(value, 8, "Energy_contour_each_phoneme")


def encode_sentence(sentence: TtsSentence, config: TtsSequence | bytes | None = None) -> bytes:
    """One access unit: `sentence` as TTS_Sentence under the sequence flags, byte-padded."""
    sequence = _sequence_of(config)
    _check_sentence(sentence, sequence)
    return pack_bits(TTS_Sentence.build(fields_of(sentence), **sequence.flags()))


def decode_sentence(au: bytes, config: TtsSequence | bytes | None = None) -> TtsSentence:
    """A TTS_Sentence access unit, with the FAP bookmarks of its text.

    `config` is the stream's TTS_Sequence or AudioSpecificConfig (default: DEFAULT_SEQUENCE).
    """
    sequence = _sequence_of(config)
    bits = expand_bits(au)
    parsed = _parse(TTS_Sentence, bits, "TTS_Sentence", **sequence.flags())
    check_padding(bits, parsed.end, "TTS_Sentence")
    bookmarks: tuple[Bookmark, ...] = ()
    if not parsed.Silence:
        try:
            bookmarks = parse_text(parsed.TTS_Text).bookmarks
        except Mp4fbaError as error:
            error.message = f"in TTS_Text: {error.message}"
            raise
    return record_of(TtsSentence, parsed, bookmarks=bookmarks)


DEFAULT_SEQUENCE = TtsSequence(Language_Code=language_code("eng"), Speech_Rate_Enable=True)
