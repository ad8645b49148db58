"""The OD stream kind (ISO/IEC 14496-1 §7.2.5 object descriptor stream): an 'odsm' track
('mp4s', streamType 1) whose ES_Descriptors are ES_ID_Refs into the 'mpod' track reference in
MP4 (14496-14 §3.1.4); checked with the container, shown command by command by `info`."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from mp4fba.errors import Mp4fbaError
from mp4fba.systems import descriptors as od
from mp4fba.systems.boxes import Box
from mp4fba.systems.describe import descriptor_lines, to_json
from mp4fba.systems.kinds.base import Kind
from mp4fba.systems.problems import ISO14, bit_of, problem, samples_of
from mp4fba.systems.stream import StreamKind, track_samples


def restore_od_access_unit(mp4: Any, od_track: Any, data: bytes) -> bytes:
    """An OD AU with each ES_ID_Ref replaced by the referenced track's ES_Descriptor.

    This is the form a 14496-1 terminal sees (GPAC `Media_RewriteODFrame`): MP4_OD becomes
    ObjectDescriptor, and the ES_Descriptor gets ES_ID = track ID. Unresolvable refs are dropped.
    `mp4` and `od_track` are a demuxed file and its OD track (systems.demux).
    """
    mpod = od_track.references.get("mpod", [])
    by_id = {t.track_id: t for t in mp4.tracks}

    def resolve(refs: list[od.ES_ID_Ref]) -> list[od.ES_Descriptor]:
        found = []
        for ref in refs:
            if 1 <= ref.ref_index <= len(mpod) and mpod[ref.ref_index - 1] in by_id:
                track = by_id[mpod[ref.ref_index - 1]]
                if track.es_descriptor is not None:
                    found.append(dataclasses.replace(track.es_descriptor, ES_ID=track.track_id))
        return found

    commands = od.parse_od_commands(data)
    for command in commands:
        if isinstance(command, od.ObjectDescriptorUpdate):
            for index, item in enumerate(command.OD):
                if isinstance(item, (od.MP4_OD, od.MP4_IOD)):
                    item.esDescr = item.esDescr + resolve(item.esIdRefDescr)
                    item.esIdRefDescr = []
                    command.OD[index] = od.mp4_form(item, mp4=False)
        elif isinstance(command, od.ES_DescriptorUpdate):
            refs = [e for e in command.esDescr if isinstance(e, od.ES_ID_Ref)]
            others = [e for e in command.esDescr if not isinstance(e, od.ES_ID_Ref)]
            command.esDescr = [*others, *resolve(refs)]
    return od.build_od_commands(commands)


def check_od_track(mp4: Any, track: Any, trak: Box) -> list[Mp4fbaError]:
    """The OD track's 'mpod' and every OD command: ES_ID_Refs inside 'mpod', no ES_Descriptors."""
    problems = []
    mpod = track.references.get("mpod", [])
    ids = {t.track_id for t in mp4.tracks}
    for target in mpod:
        if target not in ids:
            problems.append(
                problem(
                    f"'mpod' names track {target}, which does not exist",
                    trak,
                    rule=f"{ISO14} §3.1.4",
                )
            )
    found = samples_of(mp4, track, trak)
    for number, data in enumerate(found.data, 1):
        where: dict[str, Any] = {"path": f"{trak.path} sample {number}"}
        try:
            commands = od.parse_od_commands(data)
        except Mp4fbaError as error:
            problems.append(
                found.at(
                    number,
                    bit_of(error) or 0,
                    f"OD access unit: {error.message}",
                    "ISO/IEC 14496-1 §7.2.5",
                )
            )
            continue
        for command in commands:
            items = command.OD if isinstance(command, od.ObjectDescriptorUpdate) else []
            for item in items:
                if not isinstance(item, (od.ObjectDescriptor, od.InitialObjectDescriptor)):
                    continue
                if item.esDescr:
                    problems.append(
                        problem(
                            f"OD {item.ObjectDescriptorID} holds ES_Descriptors; in MP4 files "
                            "they are ES_ID_Refs into 'mpod'",
                            rule=f"{ISO14} §3.1.4",
                            **where,
                        )
                    )
                for ref in item.esIdRefDescr:
                    if not 1 <= ref.ref_index <= len(mpod):
                        problems.append(
                            problem(
                                f"OD {item.ObjectDescriptorID}: ES_ID_Ref {ref.ref_index} is "
                                f"outside 'mpod' ({len(mpod)} entries)",
                                rule=f"{ISO14} §3.1.4",
                                **where,
                            )
                        )
    return problems


@dataclass(frozen=True)
class OdKind(Kind):
    """The object descriptor stream of a scene."""

    def check_track(self, mp4: Any, track: Any, trak: Box, bap_steps: str) -> list[Mp4fbaError]:
        return check_od_track(mp4, track, trak)

    def report(self, mp4: Any, track: Any) -> dict[str, Any]:
        units = []
        for sample in track_samples(mp4, track):
            try:
                commands: Any = to_json(od.parse_od_commands(sample.data))
            except Mp4fbaError as error:
                commands = f"unreadable: {error}"
            units.append({"dts_ms": sample.dts_ms, "size": len(sample.data), "commands": commands})
        return {"od_access_units": units}

    def report_lines(self, track_report: Mapping[str, Any]) -> list[str]:
        lines = []
        for unit in track_report.get("od_access_units", []):
            lines.append(f"  OD AU at {unit['dts_ms']} ms ({unit['size']} bytes):")
            commands = unit["commands"]
            for command in commands if isinstance(commands, list) else [commands]:
                lines += descriptor_lines(command, 2)
        return lines


OD = OdKind(
    StreamKind.OD,
    handler="odsm",
    stream_type=0x01,
    object_type=0x01,
    sample_entry="mp4s",
    media_header="nmhd",
    label="OD",
    in_scene_description=True,
    profile_levels={"ODProfileLevelIndication": 0xFE},
    checked_with_container=True,
)
