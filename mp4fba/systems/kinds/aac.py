"""The AAC stream kind: the speech as AAC-LC (`systems/speech_audio.py`) in an audio track
('soun', 'mp4a', streamType 5, objectTypeIndication 0x40) that any player plays beside TTSI."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from mp4fba.systems.configs import audio_object_type
from mp4fba.systems.kinds.base import Kind
from mp4fba.systems.stream import ElementaryStream, StreamKind

AUDIO_OBJECT_TYPES_AAC = (2, 5, 29)  # AAC LC, SBR (HE-AAC), PS (HE-AAC v2), 14496-3 Table 1.17


@dataclass(frozen=True)
class AacKind(Kind):
    """AAC audio: read by players, not by mp4fba's compositor."""

    def claims(self, decoder_specific_info: bytes) -> bool:
        return audio_object_type(decoder_specific_info) in AUDIO_OBJECT_TYPES_AAC

    def sample_entry_fields(self, stream: ElementaryStream) -> dict[str, Any]:
        # the media timescale is the sampling rate (14496-14 §3.1.3: AudioSampleEntry)
        return {"channelcount": 1, "samplesize": 16, "samplerate": stream.timescale << 16}


AAC = AacKind(
    StreamKind.AAC,
    handler="soun",
    stream_type=0x05,
    object_type=0x40,
    sample_entry="mp4a",
    media_header="smhd",
    label="AAC",
)
