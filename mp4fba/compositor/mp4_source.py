"""An MP4 file as a presentation: the demuxed scene, FBA and TTSI tracks decoded and bound.

Binding (14496-11 does not say how a Face finds its FBA stream): the first FBA
stream drives the scene's Face and Body; the speech is the TTSI stream of the object descriptor
that the Face's ttsSource AudioSource names (url od:N, resolved through the OD track), else the
first TTSI stream.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from mp4fba.compositor.presentation import Presentation
from mp4fba.compositor.scene_animation import animate_from_scene, animated_parts
from mp4fba.compositor.scene_models import default_models, first_root, models_from_scene
from mp4fba.compositor.streams import decode_fba, speech_from_ttsi, speech_track
from mp4fba.errors import Mp4fbaError

if TYPE_CHECKING:
    from mp4fba.systems.demux import Mp4File, Mp4Track
    from mp4fba.systems.stream import Sample, StreamKind


def load_mp4(path: str | Path, bap_steps: str = "std") -> Presentation:
    """Demux an MP4, decode its scene, FBA (BAPs with the `bap_steps` table) and TTSI
    streams, and bind them."""
    from mp4fba.systems.demux import open_mp4, samples
    from mp4fba.systems.kinds.fba import fba_stream_of
    from mp4fba.systems.stream import StreamKind

    name = str(path)
    mp4 = open_mp4(path)
    presentation = Presentation()
    by_kind: dict[StreamKind, list[Mp4Track]] = {}
    for track in mp4.tracks:
        by_kind.setdefault(track.kind, []).append(track)
    fba_tracks = by_kind.get(StreamKind.FBA, [])
    tts_tracks = by_kind.get(StreamKind.TTSI, [])
    if fba_tracks:
        track = fba_tracks[0]
        units = samples(mp4, track)
        data = fba_stream_of([u.data for u in units])
        first = float(units[0].cts_ms or 0) / 1000.0 if units else 0.0
        try:
            presentation.track, presentation.times = decode_fba(data, name, first, bap_steps)
        except Mp4fbaError as error:
            raise error.located(file=name, path=f"FBA track {track.track_id}") from None
        if len(fba_tracks) > 1:
            presentation.notes.append(
                f"the file has {len(fba_tracks)} FBA tracks; the first one is played"
            )
    else:
        presentation.notes.append(
            "the file has no FBA stream: the face and body do not move "
            "except as the speech drives the face"
        )
    scene = _decode_scene_track(mp4, by_kind.get(StreamKind.BIFS, []), name)
    if tts_tracks:
        track = _bound_tts_track(mp4, by_kind, scene, presentation.notes)
        units = samples(mp4, track)
        presentation.speech = speech_from_ttsi(
            track.decoder_specific_info,
            [(float(u.cts_ms or 0), u.data) for u in units],
            name,
            _stream_end_ms(track, units),
            presentation.notes,
        )
    else:
        presentation.notes.append("the file has no TTSI stream, so the video is silent")
    if scene is not None:
        doc, root = scene
        if animate_from_scene(doc, root, presentation) == "ignored":
            presentation.notes.append(
                "the scene's FAP/BAP commands are not played: the FBA stream drives the avatar"
            )
    has_faps, has_baps = animated_parts(presentation)
    if scene is not None:
        models_from_scene(
            root,
            presentation,
            want_face=has_faps or bool(tts_tracks),
            want_body=has_baps,
            base=Path(path).parent,
        )
    else:
        presentation.notes.append("the file has no scene (BIFS): the default avatar is shown")
        default_models(presentation, has_faps or bool(tts_tracks), has_baps)
    if presentation.track is None and presentation.speech is not None and tts_tracks:
        presentation.notes.append("the face follows the speech's visemes (no FBA stream)")
        speech_track(presentation)
    if presentation.face is None and presentation.body is None:
        raise Mp4fbaError("the file has neither a face nor a body to show", file=name)
    if (
        presentation.face is not None
        and presentation.track is not None
        and presentation.track.face is None
    ):
        presentation.notes.append("the FBA stream has no FAPs: the face keeps its neutral pose")
    if presentation.body is not None and (
        presentation.track is None or presentation.track.body is None
    ):
        presentation.notes.append("the FBA stream has no BAPs: the body keeps its default pose")
    if presentation.body is None:
        presentation.notes.append("the scene has no body")
    return presentation


def _stream_end_ms(track: Mp4Track, units: list[Sample]) -> float | None:
    """Where the track says its stream ends: the last sample's time plus its duration (ms)."""
    if not units:
        return None
    last = track.layout.last_duration * 1000.0 / track.timescale if track.timescale else 0.0
    return float(units[-1].dts_ms or 0) + last


def _decode_scene_track(
    mp4: Mp4File, scenes: list[Mp4Track], name: str
) -> tuple[object, object] | None:
    """The first scene track's document and root node (None without a scene track)."""
    from bifs.codec import decode_scene
    from mp4fba.systems.demux import samples

    if not scenes:
        return None
    track = scenes[0]
    units = samples(mp4, track)
    try:
        doc = decode_scene(
            track.decoder_specific_info,
            [(float(u.cts_ms or 0) / 1000.0, u.data) for u in units],
            object_type_indication=track.object_type or 1,
        )
    except Mp4fbaError as error:
        raise error.located(file=name) from None
    return doc, first_root(doc, name)


def object_descriptor_streams(mp4: Mp4File) -> dict[int, list[int]]:
    """ObjectDescriptorID -> the ES_IDs (track IDs) of its streams, from every OD track."""
    from mp4fba.systems import descriptors as od
    from mp4fba.systems.demux import samples
    from mp4fba.systems.kinds.od import restore_od_access_unit
    from mp4fba.systems.stream import StreamKind

    streams: dict[int, list[int]] = {}
    for track in mp4.tracks:
        if track.kind != StreamKind.OD:
            continue
        for unit in samples(mp4, track):
            for command in od.parse_od_commands(restore_od_access_unit(mp4, track, unit.data)):
                if isinstance(command, od.ObjectDescriptorUpdate):
                    for item in command.OD:
                        if isinstance(item, od.ObjectDescriptor):
                            ids = [e.ES_ID for e in item.esDescr]
                            streams[item.ObjectDescriptorID] = ids
    return streams


def _bound_tts_track(
    mp4: Mp4File,
    by_kind: dict[StreamKind, list[Mp4Track]],
    scene: tuple[object, object] | None,
    notes: list[str],
) -> Mp4Track:
    """The TTSI track the Face's ttsSource names through its object descriptor, else the first."""
    from bifs.nodes import Node, Use
    from mp4fba.compositor.scene import defs_of, find_nodes
    from mp4fba.systems.stream import StreamKind

    tts_tracks = by_kind[StreamKind.TTSI]
    if scene is None:
        return tts_tracks[0]
    root = scene[1]
    defs = defs_of(root)  # type: ignore[arg-type]
    for face in find_nodes(root, "Face"):  # type: ignore[arg-type]
        source = face.get("ttsSource")
        if isinstance(source, Use):
            source = source.node or defs.get(source.name)
        if not isinstance(source, Node) or not source.type.has_field("url"):
            continue
        od_ids = [u for u in source.get("url") if isinstance(u, int)]
        if not od_ids:
            continue
        es_ids = object_descriptor_streams(mp4).get(od_ids[0], [])
        for track in tts_tracks:
            if track.track_id in es_ids:
                notes.append(
                    f"speech: the TTSI stream of object descriptor {od_ids[0]} "
                    f"(track {track.track_id}), which the Face's ttsSource names"
                )
                return track
        notes.append(
            f"the Face's ttsSource names object descriptor {od_ids[0]}, which holds "
            "no TTSI stream; the file's first TTSI stream is spoken"
        )
    return tts_tracks[0]
