"""What the systems layer knows about one kind of elementary stream, in one object: how it is
stored in MP4 (handler, streamType, objectTypeIndication, sample entry, ISO/IEC 14496-14 §3.1
and 14496-1 §7.2.6.6), how a track of it is recognised, checked, described and written back to
its own file. Each kind is one module of `systems/kinds/` and registered once, in
`systems/kinds/__init__.py` (as libavformat registers its formats)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from mp4fba.errors import Mp4fbaError
from mp4fba.systems.boxes import Box
from mp4fba.systems.stream import ElementaryStream, StreamKind


@dataclass(frozen=True)
class Kind:
    """One kind of elementary stream. The methods are the hooks the muxer, demuxer, checker,
    reporter and extractor call; a kind overrides those it needs."""

    kind: StreamKind
    handler: str  # 'hdlr' handler_type (14496-12 §8.4.3)
    stream_type: int  # DecoderConfigDescriptor streamType (14496-1 §7.2.6.6.2, Table 6)
    object_type: int  # objectTypeIndication the muxer writes (14496-1 Table 5)
    sample_entry: str  # the 'stsd' entry (14496-14 §3.1.3)
    media_header: str  # 'vmhd', 'smhd' or 'nmhd' (14496-12 §8.4.5)
    label: str  # the name in notes and track names ("FBA")
    in_scene_description: bool = False  # the IOD declares it (BIFS, OD), not an OD stream
    scene_media: bool = False  # an object descriptor of the scene points at it (FBA, TTSI)
    # the IOD's profile-level fields the stream sets when mp4fba writes the IOD itself
    profile_levels: Mapping[str, int] = field(default_factory=dict)
    checked_with_container: bool = False  # `check --no-streams` still reads its samples
    file_suffix: str | None = None  # the file its stream is written back to by `demux`
    file_kind: str | None = None  # mp4fba.inputs.sniff_kind of that file, if it is checked
    file_checker: str | None = None  # module with `check(data, name, **options)` for it
    file_reporter: str | None = None  # module with `info_report` and `format_report` for it

    def claims(self, decoder_specific_info: bytes) -> bool:
        """Whether a track of this kind's streamType with this DecoderSpecificInfo is of this
        kind (a visual track may hold another visual object; an audio track another audio
        object type). A DecoderSpecificInfo that cannot be read claims nothing."""
        return True

    def sample_entry_fields(self, stream: ElementaryStream) -> dict[str, Any]:
        """The sample entry's own fields (sizes for 'mp4v', rate for 'mp4a')."""
        return {}

    def picture_size(self) -> tuple[int, int] | None:
        """The width and height of a visual track (tkhd), None for others."""
        return None

    def stream_bytes(self, samples: Sequence[bytes]) -> int | None:
        """The size of the elementary stream the samples give back, when the muxer reports the
        track's overhead over it (None: no such report)."""
        return None

    def decoder_specific_info_problems(self, data: bytes) -> list[tuple[str, str]]:
        """(message, rule) for each problem of a DecoderSpecificInfo of this kind's streamType
        and objectTypeIndication; raises Mp4fbaError where it cannot be read."""
        return []

    def check_track(self, mp4: Any, track: Any, trak: Box, bap_steps: str) -> list[Mp4fbaError]:
        """Every problem of the stream a demuxed track carries, placed in its samples."""
        return []

    def report(self, mp4: Any, track: Any) -> dict[str, Any]:
        """What `mp4fba info` adds to a track's entry for this kind."""
        return {}

    def report_lines(self, track_report: Mapping[str, Any]) -> list[str]:
        """The text lines of what `report` added."""
        return []

    def stream_file(
        self,
        mp4: Any,
        track: Any,
        stream: ElementaryStream,
        demuxed: Sequence[tuple[Any, ElementaryStream]],
        *,
        start_codes: bool = False,
    ) -> bytes | str | None:
        """The content of the file `demux` writes the stream back to (None: no file);
        `demuxed` is every (track, stream) of the file."""
        return None
