"""How the MP4 checker places a problem: in a box (path and byte offset), or inside a track's
stream (track, sample numbered from 1 as in 'stss', bit in the sample and in the file). Shared by
`systems/check.py` (the container) and the stream kinds' checks (`systems/kinds/`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from mp4fba.errors import Mp4fbaError
from mp4fba.systems.boxes import Box

ISO14 = "ISO/IEC 14496-14"


def problem(message: str, box: Box | None = None, rule: str = ISO14, **where: Any) -> Mp4fbaError:
    """A problem of `box` (its path and offset), breaking `rule`."""
    if box is not None:
        where.setdefault("path", box.path)
        where.setdefault("byte", box.offset)
    return Mp4fbaError(message, rule=rule, **where)


class StreamProblem(Mp4fbaError):
    """A problem inside a track's stream: the track, the sample (numbered from 1 as in 'stss')
    and the bit inside that sample; `bit`/`byte` are the same place counted in the file."""

    def __init__(
        self,
        message: str,
        *,
        track_id: int,
        sample: int,
        sample_bit: int,
        file_bit: int,
        trak_path: str,
        rule: str | None = None,
    ) -> None:
        self.track_id = track_id
        self.sample = sample
        self.sample_bit = sample_bit
        self.box_path = trak_path
        path = (
            f"{trak_path} (track {track_id}) sample {sample} at sample bit {sample_bit} "
            f"(sample byte {sample_bit // 8}, bit {sample_bit % 8}); in the file"
        )
        super().__init__(message, byte=file_bit // 8, bit=file_bit, path=path, rule=rule)


@dataclass
class TrackSamples:
    """One track's samples as the checker sees them: bytes, file offsets, sync flags, times."""

    track: Any  # the demuxed track (systems.demux.Mp4Track)
    trak: Box
    data: list[bytes]
    offsets: list[int]
    sync: list[bool]
    cts: list[int]  # media ticks, edit shift included

    def at(self, number: int, sample_bit: int, message: str, rule: str | None) -> StreamProblem:
        """A problem at bit `sample_bit` of sample `number` (from 1)."""
        return StreamProblem(
            message,
            track_id=self.track.track_id,
            sample=number,
            sample_bit=sample_bit,
            file_bit=8 * self.offsets[number - 1] + sample_bit,
            trak_path=self.trak.path,
            rule=rule,
        )

    def in_track(self, message: str, rule: str | None) -> Mp4fbaError:
        """A problem of the track as a whole (no sample to point at)."""
        return problem(message, self.trak, rule=rule or ISO14)


def samples_of(mp4: Any, track: Any, trak: Box) -> TrackSamples:
    """The samples of `track` (a demuxed track of the file `mp4`) for the checker."""
    layout = track.layout
    offsets = [int(o) for o in layout.offsets.tolist()]
    sizes = [int(s) for s in layout.sizes.tolist()]
    return TrackSamples(
        track,
        trak,
        [bytes(mp4.data[o : o + n]) for o, n in zip(offsets, sizes)],
        offsets,
        [bool(s) for s in layout.sync.tolist()],
        [track.start + int(t) for t in layout.cts.tolist()],
    )


def bit_of(error: Mp4fbaError) -> int | None:
    """Where `error` is, in bits (its bit, else its byte times 8)."""
    if error.bit is not None:
        return error.bit
    return None if error.byte is None else 8 * error.byte
