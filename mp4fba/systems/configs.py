"""DecoderSpecificInfo contents for the FBA (14496-2) and TTSI (14496-3) elementary streams.

FBA: no public example exists (docs/reference/standards.md); the DSI is the
visual object sequence header and the visual object header with visual_object_type = FBA, as
for any 14496-2 object (docs/decisions.md). TTSI: AudioSpecificConfig with audioObjectType 12
followed by TTSSpecificConfig = TTS_Sequence (14496-3 §1.6.2.1, subpart 6), whose one grammar is
in mp4fba.tts.ttsi.
"""

from __future__ import annotations

from dataclasses import dataclass

from mp4fba.bitgrammar import fields_of
from mp4fba.bits import BitReader, BitWriter
from mp4fba.errors import Mp4fbaError
from mp4fba.tts.ttsi import (
    AUDIO_OBJECT_TYPE_TTSI,
    SAMPLING_FREQUENCIES,
    TtsSequence,
    decode_config,
    encode_sequence,
)

VISUAL_OBJECT_SEQUENCE_START_CODE = b"\x00\x00\x01\xb0"
VISUAL_OBJECT_START_CODE = b"\x00\x00\x01\xb5"
VISUAL_OBJECT_TYPE_FBA = 0x4  # 14496-2 §6.2.2 visual_object_type "FBA ID"
SIMPLE_FBA_L1 = 0x63  # profile_and_level_indication, 14496-2 Annex G
SIMPLE_FBA_L2 = 0x64

TTS_SAMPLING_FREQUENCY_INDEX = 7  # 22050 Hz, espeak-ng's rate (docs/decisions.md)
TTS_CHANNEL_CONFIGURATION = 1  # mono (docs/decisions.md)


def fba_decoder_specific_info(profile_and_level_indication: int = SIMPLE_FBA_L1) -> bytes:
    """VisualObjectSequence header + VisualObject header (visual_object_type FBA), 14496-2 §6.2.2.

    The VisualObject byte is is_visual_object_identifier = 0, visual_object_type = 0100 and
    next_start_code() stuffing 0 11: 0x23 (the bytes MP4Box and Bento4 accept).
    """
    visual_object = BitWriter()
    visual_object.write(0, 1)  # is_visual_object_identifier
    visual_object.write(VISUAL_OBJECT_TYPE_FBA, 4)
    visual_object.write(0b011, 3)  # next_start_code() stuffing
    return (
        VISUAL_OBJECT_SEQUENCE_START_CODE
        + bytes([profile_and_level_indication])
        + VISUAL_OBJECT_START_CODE
        + visual_object.getvalue()
    )


@dataclass
class FbaVisualConfig:
    """What the DSI of an FBA stream says."""

    profile_and_level_indication: int
    visual_object_type: int


def parse_fba_decoder_specific_info(data: bytes) -> FbaVisualConfig:
    """Read back the profile and visual_object_type of an FBA stream's DSI."""
    if (
        len(data) < 10
        or data[:4] != VISUAL_OBJECT_SEQUENCE_START_CODE
        or data[5:9] != VISUAL_OBJECT_START_CODE
    ):
        raise Mp4fbaError(
            "the DecoderSpecificInfo is not a 14496-2 visual object sequence "
            "header (000001B0 pl 000001B5 ...)",
            byte=0,
        )
    header = BitReader(data, start_bit=9 * 8)
    if header.read_bool("is_visual_object_identifier"):
        if len(data) <= 10:
            return FbaVisualConfig(data[4], -1)
        header.read(7, "visual_object_verid and visual_object_priority")
    return FbaVisualConfig(data[4], header.read(4, "visual_object_type"))


def tts_audio_specific_config(tts_sequence: dict[str, int | bool]) -> bytes:
    """AudioSpecificConfig (AOT 12, 22050 Hz mono) carrying `tts_sequence` (the TTS_Sequence
    field names); the syntax is mp4fba.tts.ttsi's."""
    try:
        sequence = TtsSequence(**tts_sequence)  # type: ignore[arg-type]
    except TypeError as error:
        raise Mp4fbaError(f"cannot write the TTS_Sequence: {error}") from None
    return encode_sequence(
        sequence, SAMPLING_FREQUENCIES[TTS_SAMPLING_FREQUENCY_INDEX], TTS_CHANNEL_CONFIGURATION
    )


def parse_audio_specific_config(data: bytes) -> dict[str, int | bool]:
    """audioObjectType, samplingFrequencyIndex, channelConfiguration and (AOT 12) TTS_Sequence."""
    if not data:
        raise Mp4fbaError("the AudioSpecificConfig is empty", byte=0)
    head = BitReader(data[:2].ljust(2, b"\0"))
    aot = head.read(5, "audioObjectType")
    if aot != AUDIO_OBJECT_TYPE_TTSI:
        return dict(
            audioObjectType=aot,
            samplingFrequencyIndex=head.read(4),
            channelConfiguration=head.read(4),
        )
    config = decode_config(data)
    frequency = config.sampling_frequency
    index = SAMPLING_FREQUENCIES.index(frequency) if frequency in SAMPLING_FREQUENCIES else 15
    return dict(
        audioObjectType=aot,
        samplingFrequencyIndex=index,
        channelConfiguration=config.channels,
        **fields_of(config.sequence),
    )


def audio_object_type(data: bytes) -> int | None:
    """The audioObjectType of an AudioSpecificConfig (14496-3 §1.6.2.1), None when it cannot be
    read."""
    try:
        return int(parse_audio_specific_config(data)["audioObjectType"])
    except Mp4fbaError:
        return None
