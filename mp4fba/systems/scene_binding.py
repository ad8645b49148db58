"""Binding the muxed streams to the scene's descriptors (14496-14 §3.1.2-3.1.4, as GPAC
does): each FBA/TTSI stream takes the ES_ID the scene's OD stream or IOD declares for its
streamType, an object descriptor is added for a stream the scene does not declare, the OD
stream's ES_Descriptors become ES_ID_Refs into 'mpod', and the root IOD lists the scene's
streams with ES_ID_Inc."""

from __future__ import annotations

import copy
from typing import Any, cast

from mp4fba.errors import Mp4fbaError
from mp4fba.systems import descriptors as od
from mp4fba.systems.kinds import OD, REGISTERED
from mp4fba.systems.mux_track import MuxTrack
from mp4fba.systems.stream import ElementaryStream, Sample, StreamKind


def _od_commands(stream: ElementaryStream) -> list[list[od.ODCommand]]:
    commands = []
    for number, sample in enumerate(stream.samples, 1):
        try:
            commands.append(od.parse_od_commands(sample.data))
        except Mp4fbaError as error:
            raise error.located(path=f"OD access unit {number}") from None
    return commands


def _declared_esds(commands: list[list[od.ODCommand]]) -> list[od.ES_Descriptor]:
    found: list[od.ES_Descriptor] = []
    for au in commands:
        for command in au:
            items: list[Any] = []
            if isinstance(command, od.ObjectDescriptorUpdate):
                for item in command.OD:
                    items += getattr(item, "esDescr", [])
            elif isinstance(command, od.ES_DescriptorUpdate):
                items = command.esDescr
            found += [item for item in items if isinstance(item, od.ES_Descriptor)]
    return found


def _stream_type_of(esd: od.ES_Descriptor) -> int | None:
    return esd.decConfigDescr.streamType if esd.decConfigDescr is not None else None


def _assign_track_ids(
    tracks: list[MuxTrack],
    iod: od.InitialObjectDescriptor | None,
    declared: list[od.ES_Descriptor],
    notes: list[str],
) -> None:
    taken = {t.track_id for t in tracks if t.track_id}
    claimed: set[int] = set()
    sources: list[od.ES_Descriptor] = list(iod.esDescr) if iod else []
    for track in tracks:
        if track.track_id:
            continue
        pool = sources if track.kind.in_scene_description else declared + sources
        for esd in pool:
            if (
                _stream_type_of(esd) == track.kind.stream_type
                and esd.ES_ID not in claimed
                and esd.ES_ID not in taken
                and esd.ES_ID
            ):
                track.track_id = esd.ES_ID
                track.scene_esd = esd
                claimed.add(esd.ES_ID)
                taken.add(esd.ES_ID)
                if track.kind.scene_media:
                    dropped = (
                        " (its URL dropped: the stream is now inside the file)"
                        if esd.URLstring is not None
                        else ""
                    )
                    notes.append(
                        f"{track.kind.label} stream bound to ES_ID {esd.ES_ID} declared "
                        f"by the scene{dropped}"
                    )
                break
    next_id = 1
    for track in tracks:
        if not track.track_id:
            while next_id in taken:
                next_id += 1
            track.track_id = next_id
            taken.add(next_id)
    for track in tracks:
        if not 1 <= track.track_id <= 0xFFFF:
            raise Mp4fbaError(f"ES_ID {track.track_id} is not a 16-bit ES_ID of 1 or more")


def _to_mp4_od(
    item: Any, mpod: list[int], tracks_by_id: dict[int, MuxTrack], notes: list[str]
) -> Any:
    """An OD (or IOD) with ES_Descriptors -> the MP4 form with ES_ID_Refs into `mpod`."""
    if not isinstance(item, (od.ObjectDescriptor, od.InitialObjectDescriptor)):
        return item
    result = copy.copy(item)
    if not isinstance(item, (od.MP4_OD, od.MP4_IOD)):
        result = od.mp4_form(result)
    result.esIdRefDescr = list(item.esIdRefDescr)
    for esd in item.esDescr:
        if esd.ES_ID not in tracks_by_id:
            notes.append(
                f"OD {item.ObjectDescriptorID}: ES_ID {esd.ES_ID} has no track in "
                "the file; its ES_Descriptor is dropped (as GPAC does)"
            )
            continue
        if esd.ES_ID not in mpod:
            mpod.append(esd.ES_ID)
        result.esIdRefDescr.append(od.ES_ID_Ref(mpod.index(esd.ES_ID) + 1))
    result.esDescr = []
    return result


def _rewrite_commands(
    au: list[od.ODCommand], mpod: list[int], tracks_by_id: dict[int, MuxTrack], notes: list[str]
) -> list[od.ODCommand]:
    out: list[od.ODCommand] = []
    for command in au:
        if isinstance(command, od.ObjectDescriptorUpdate):
            command = od.ObjectDescriptorUpdate(
                [_to_mp4_od(i, mpod, tracks_by_id, notes) for i in command.OD],
                size_field_bytes=command.size_field_bytes,
            )
        elif isinstance(command, od.ES_DescriptorUpdate):
            refs: list[od.Descriptor] = []
            for item in command.esDescr:
                if isinstance(item, od.ES_Descriptor):
                    if item.ES_ID not in tracks_by_id:
                        notes.append(
                            f"ES_DescriptorUpdate of OD {command.objectDescriptorId}: "
                            f"ES_ID {item.ES_ID} has no track; dropped"
                        )
                        continue
                    if item.ES_ID not in mpod:
                        mpod.append(item.ES_ID)
                    refs.append(od.ES_ID_Ref(mpod.index(item.ES_ID) + 1))
                else:
                    refs.append(item)
            command = od.ES_DescriptorUpdate(command.objectDescriptorId, refs, command.reserved)
        out.append(command)
    return out


def bind_scene(
    tracks: list[MuxTrack], iod: od.InitialObjectDescriptor | None, notes: list[str]
) -> od.InitialObjectDescriptor:
    """Give each track its ES_ID, rewrite the OD stream for MP4, add what the scene lacks
    (notes say so); returns the root IOD for 'iods'."""
    od_tracks = [t for t in tracks if t.kind is OD]
    commands = [_od_commands(t.stream) for t in od_tracks]
    declared = [esd for c in commands for esd in _declared_esds(c)]
    _assign_track_ids(tracks, iod, declared, notes)
    tracks_by_id = {t.track_id: t for t in tracks}
    bound = {t.scene_esd.ES_ID for t in tracks if t.scene_esd is not None}
    has_scene = any(t.kind.in_scene_description for t in tracks)

    for track, track_commands in zip(od_tracks, commands):
        mpod = track.references.setdefault("mpod", [])
        for number, (sample, au) in enumerate(zip(track.samples, track_commands)):
            if not _declared_esds([au]):
                continue  # nothing to rewrite: the bytes stay exactly as given
            rewritten = _rewrite_commands(au, mpod, tracks_by_id, notes)
            track.samples[number] = Sample(
                od.build_od_commands(rewritten), sample.dts_ms, sample.cts_ms, sample.is_sync
            )
        if not mpod:
            del track.references["mpod"]

    media = [t for t in tracks if t.kind.scene_media]
    referenced = {i for t in od_tracks for i in t.references.get("mpod", [])}
    unbound = [t for t in media if t.track_id not in bound | referenced and t.scene_esd is None]
    if has_scene and unbound:
        _add_object_descriptors(tracks, od_tracks, commands, unbound, notes)
    return _root_descriptor(tracks, iod, has_scene, notes)


def _add_object_descriptors(
    tracks: list[MuxTrack],
    od_tracks: list[MuxTrack],
    commands: list[list[list[od.ODCommand]]],
    unbound: list[MuxTrack],
    notes: list[str],
) -> None:
    used = {
        getattr(item, "ObjectDescriptorID", 0)
        for c in commands
        for au in c
        for command in au
        if isinstance(command, od.ObjectDescriptorUpdate)
        for item in command.OD
    }
    if not od_tracks:
        stream = ElementaryStream(StreamKind.OD, b"", [], name="OD stream added by mp4fba mux")
        track = MuxTrack(stream, OD, 0, [])
        taken = {t.track_id for t in tracks}
        track.track_id = next(i for i in range(1, 0x10000) if i not in taken)
        tracks.append(track)
        od_tracks = [track]
        notes.append(f"the scene has no OD stream: added one as track {track.track_id}")
    target = od_tracks[0]
    mpod = target.references.setdefault("mpod", [])
    added: list[od.Descriptor] = []
    next_od = 2  # OD 1 is the IOD by convention
    for track in unbound:
        while next_od in used:
            next_od += 1
        used.add(next_od)
        mpod.append(track.track_id)
        added.append(od.MP4_OD(next_od, esIdRefDescr=[od.ES_ID_Ref(len(mpod))]))
        notes.append(
            f"the scene declares no {track.kind.label} ES: added OD {next_od} for "
            f"track {track.track_id} (ES_ID {track.track_id})"
        )
    update = od.build_od_commands([od.ObjectDescriptorUpdate(added)])
    if target.samples and target.samples[0].dts_ms == 0:
        first = target.samples[0]
        target.samples[0] = Sample(first.data + update, 0, first.cts_ms, first.is_sync)
    else:
        target.samples.insert(0, Sample(update, 0, 0, True))


def _root_descriptor(
    tracks: list[MuxTrack],
    iod: od.InitialObjectDescriptor | None,
    has_scene: bool,
    notes: list[str],
) -> od.InitialObjectDescriptor:
    if iod is None:
        # every profile-level indication 0xFF ("no capability required", 14496-1 §7.2.6.4)
        # but those the kinds present set
        root = od.InitialObjectDescriptor(ObjectDescriptorID=1)
        for kind in REGISTERED:
            if any(t.kind is kind for t in tracks):
                for name, level in kind.profile_levels.items():
                    setattr(root, name, level)
        listed = [t for t in tracks if t.kind.in_scene_description] if has_scene else tracks
        if not has_scene:
            notes.append("no scene: the IOD lists the tracks directly")
    else:
        root = copy.copy(iod)
        ids = {esd.ES_ID for esd in iod.esDescr}
        listed = [t for t in tracks if t.track_id in ids]
        for esd in iod.esDescr:
            if esd.ES_ID not in {t.track_id for t in tracks}:
                notes.append(f"IOD: ES_ID {esd.ES_ID} has no track in the file; dropped")
        root.esDescr = []
    root = cast(od.InitialObjectDescriptor, od.mp4_form(root))
    root.esIdIncDescr = list(root.esIdIncDescr) + [od.ES_ID_Inc(t.track_id) for t in listed]
    return root
