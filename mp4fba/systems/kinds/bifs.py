"""The BIFS stream kind (ISO/IEC 14496-11 scene description): an 'sdsm' track ('mp4s',
streamType 3, objectTypeIndication 1 or 2 by the BIFSConfig's version) that the IOD declares.
A scene file (XMT-A, coded here, or a `.bifs` container) gives the BIFS stream, its OD stream
and the IOD; `demux` writes the BIFS and OD streams back into one `.bifs` file."""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mp4fba.errors import Mp4fbaError
from mp4fba.inputs import sniff_file, sniff_kind
from mp4fba.systems import descriptors as od
from mp4fba.systems.boxes import Box
from mp4fba.systems.descriptors import InitialObjectDescriptor
from mp4fba.systems.kinds.base import Kind
from mp4fba.systems.kinds.od import OD, restore_od_access_unit
from mp4fba.systems.problems import TrackSamples, bit_of, samples_of
from mp4fba.systems.stream import ElementaryStream, Sample, StreamKind

if TYPE_CHECKING:
    from mp4fba.fba.fill import FitRule

RULE_BIFS_VERSION = "ISO/IEC 14496-1 objectTypeIndication (0x01 BIFS v1, 0x02 BIFS v2)"
_BIFS_AU = re.compile(r"BIFS access unit (\d+)")


@dataclass
class SceneInput:
    """What a scene gives the muxer."""

    bifs: ElementaryStream
    od: ElementaryStream | None
    iod: InitialObjectDescriptor | None


def _seconds_to_samples(units: Sequence[tuple[float, bytes]], rap_first: bool) -> list[Sample]:
    out = []
    for index, (seconds, data) in enumerate(units):
        ms = round(seconds * 1000)
        out.append(Sample(data, ms, ms, index == 0 or not rap_first))
    return out


# what a file given as the scene is instead, by its kind, and the option that takes it
_NOT_A_SCENE = {"fba": ("an FBA stream", "--fba"), "ttsi": ("a TTSI stream", "--tts")}


def _refuse_other_streams_as_scene(path: Path) -> None:
    """A sentence for an FBA or TTSI stream (or an MP4 file) given where a scene belongs."""
    try:
        with open(path, "rb") as handle:
            head = handle.read(12)
    except OSError:
        return  # the scene reader says why it cannot be read
    kind = sniff_kind(head)
    if kind in _NOT_A_SCENE:
        what, option = _NOT_A_SCENE[kind]
        raise Mp4fbaError(
            f"this is {what}, not a scene (XMT-A or .bifs): give it with {option}",
            file=str(path),
            byte=0,
        )
    if head[4:8] in (b"ftyp", b"moov", b"mdat"):
        raise Mp4fbaError(
            "this is an MP4 file, not a scene (XMT-A or .bifs)", file=str(path), byte=0
        )


def scene_input(path: str | os.PathLike[str], fit_rules: Sequence[FitRule] = ()) -> SceneInput:
    """An XMT-A scene (coded here, its Faces given a FIT with `fit_rules`) or a `.bifs` file
    as BIFS + OD streams and the IOD."""
    from mp4fba.systems import scene, xmt_od  # the BIFS codec, only when a scene is read

    path = Path(path)
    _refuse_other_streams_as_scene(path)
    kind = sniff_file(path)
    if kind not in ("bifs", "xml"):
        raise Mp4fbaError(
            "this is not a scene: give an XMT-A document (.xmt) or a .bifs file "
            "from `mp4fba scene encode`",
            file=str(path),
            byte=0,
        )
    if kind == "bifs":
        if fit_rules:
            raise Mp4fbaError(
                "a FIT can be put into an XMT-A scene only: give the scene as "
                ".xmt, not as coded BIFS",
                file=str(path),
            )
        content = scene.read_bifs_file(path)
        bifs = ElementaryStream(
            StreamKind.BIFS,
            content.config,
            _seconds_to_samples(content.access_units, True),
            object_type=content.object_type_indication,
            name="mp4fba BIFS",
        )
        ods = (
            ElementaryStream(
                StreamKind.OD,
                b"",
                _seconds_to_samples(content.od_access_units, False),
                name="mp4fba OD",
            )
            if content.od_access_units
            else None
        )
        return SceneInput(bifs, ods, None)
    coded = scene.scene_streams(path, fit_rules=fit_rules)
    names = xmt_od.Names()
    iod = xmt_od.initial_object_descriptor(coded.iod, names) if coded.iod is not None else None
    bifs = ElementaryStream(
        StreamKind.BIFS,
        coded.config,
        _seconds_to_samples(coded.access_units, True),
        object_type=coded.object_type_indication,
        name="mp4fba BIFS",
    )
    od_samples = []
    for unit in coded.od_access_units:
        ms = round(unit.time * 1000)
        try:
            data = od.build_od_commands(xmt_od.od_commands(unit.commands, names))
        except Mp4fbaError as error:
            raise error.located(file=str(path)) from None
        od_samples.append(Sample(data, ms, ms, False))
    ods = ElementaryStream(StreamKind.OD, b"", od_samples, name="mp4fba OD") if od_samples else None
    if iod is not None:
        _bind_iod_to_streams(iod, bifs, ods)
    return SceneInput(bifs, ods, iod)


def _bind_iod_to_streams(
    iod: od.InitialObjectDescriptor, bifs: ElementaryStream, ods: ElementaryStream | None
) -> None:
    """The scene and OD streams take the ES_IDs the IOD gives them."""
    for esd in iod.esDescr:
        stream_type = esd.decConfigDescr.streamType if esd.decConfigDescr else None
        if stream_type == BIFS.stream_type and bifs.es_id is None:
            bifs.es_id = esd.ES_ID
        elif stream_type == OD.stream_type and ods is not None and ods.es_id is None:
            ods.es_id = esd.ES_ID


def check_bifs_track(track: TrackSamples) -> list[Mp4fbaError]:
    """Every access unit decoded with the config's objectTypeIndication, whose BIFS version
    must cover the nodes the scene uses."""
    from bifs.codec import decode_scene, required_version

    oti = track.track.object_type or 1
    times = [cts / track.track.timescale for cts in track.cts]
    try:
        doc = decode_scene(
            track.track.decoder_specific_info,
            list(zip(times, track.data)),
            object_type_indication=oti,
        )
    except Mp4fbaError as error:
        found = _BIFS_AU.search(error.path or "")
        number = int(found.group(1)) if found else 0
        if not 1 <= number <= len(track.data):
            where = f" ({error.path})" if error.path else ""
            return [
                track.in_track(
                    f"the BIFS stream cannot be decoded{where}: {error.message}",
                    error.rule or "ISO/IEC 14496-11 BIFS",
                )
            ]
        return [
            track.at(
                number,
                bit_of(error) or 0,
                f"BIFS access unit: {error.message}",
                error.rule or "ISO/IEC 14496-11 BIFS",
            )
        ]
    needed = required_version(doc)
    if needed > oti:
        return [
            track.in_track(
                f"the scene uses BIFS version {needed} nodes but the objectTypeIndication is {oti}",
                RULE_BIFS_VERSION,
            )
        ]
    return []


def _seconds(ms: float) -> float:
    return ms / 1000


@dataclass(frozen=True)
class BifsKind(Kind):
    """The scene description stream."""

    def check_track(self, mp4: Any, track: Any, trak: Box, bap_steps: str) -> list[Mp4fbaError]:
        return check_bifs_track(samples_of(mp4, track, trak))

    def stream_file(
        self,
        mp4: Any,
        track: Any,
        stream: ElementaryStream,
        demuxed: Sequence[tuple[Any, ElementaryStream]],
        *,
        start_codes: bool = False,
    ) -> bytes | str | None:
        """The `.bifs` container: this BIFS stream and every OD track's AUs in terminal form."""
        from bifs.codec.container import BifsFile, build_bifs_file

        od_units = [
            (_seconds(float(s.dts_ms)), restore_od_access_unit(mp4, t, s.data))
            for t, st in demuxed
            if t.kind == StreamKind.OD
            for s in st.samples
        ]
        od_units.sort(key=lambda unit: unit[0])
        return build_bifs_file(
            BifsFile(
                track.object_type or 1,
                stream.decoder_specific_info,
                [(_seconds(float(s.dts_ms)), s.data) for s in stream.samples],
                od_units,
            )
        )


BIFS = BifsKind(
    StreamKind.BIFS,
    handler="sdsm",
    stream_type=0x03,
    object_type=0x01,
    sample_entry="mp4s",
    media_header="nmhd",
    label="BIFS",
    in_scene_description=True,
    profile_levels={
        "sceneProfileLevelIndication": 0xFE,
        "graphicsProfileLevelIndication": 0xFE,
    },
    file_suffix=".bifs",
    file_kind="bifs",
)
