"""A scene as the systems layer carries it: XMT-A -> BIFS, OD and IOD streams, and back.

`scene_streams` gives everything a muxer needs from an XMT-A file (BIFSConfig and timed AUs,
the OD AUs, the InitialObjectDescriptor); `read_bifs_file` and `bifs_file_of` read and make the
`.bifs` container; `decoded_document` turns a `.bifs` file back into a scene whose OD AUs are
XMT-A OD commands.
"""

from __future__ import annotations

from collections.abc import Sequence
from copy import deepcopy
from dataclasses import dataclass, field
from pathlib import Path

from bifs.codec import EncodedScene, config_descriptor, decode_scene, encode_scene, gpac_version
from bifs.codec.container import BifsFile, parse_bifs_file
from bifs.scene import AccessUnit, Descriptor, SceneDocument
from bifs.xmt import read_xmt_file
from mp4fba.errors import Mp4fbaError
from mp4fba.fba.fill import FitRule
from mp4fba.inputs import read_input
from mp4fba.systems import descriptors, xmt_od


@dataclass
class SceneStreams:
    """What a muxer needs from one scene: the coded BIFS stream, the OD AUs and the IOD."""

    object_type_indication: int
    config: bytes
    access_units: list[tuple[float, bytes]]
    od_access_units: list[AccessUnit] = field(default_factory=list)
    iod: Descriptor | None = None
    document: SceneDocument | None = None


def scene_streams(
    path: str | Path,
    *,
    gpac_v1: bool = False,
    use_names: bool | None = None,
    fit_rules: Sequence[FitRule] = (),
) -> SceneStreams:
    """Read an XMT-A file and code its BIFS stream: config, timed AUs, OD AUs (`bifs.scene`
    commands) and the IOD, whose scene ES now carries the coded OTI and BIFSConfig. With
    `fit_rules`, every Face of the scene gets a FIT node holding them first."""
    doc = read_xmt_file(str(path))
    if fit_rules:
        from mp4fba.fba.fit import put_fit_into_scene

        if not put_fit_into_scene(doc, fit_rules):
            raise Mp4fbaError("the scene has no Face node to hold the FIT", file=str(path))
    coded = encode_scene(doc, version=gpac_version(doc) if gpac_v1 else None, use_names=use_names)
    iod = iod_with_config(doc.iod, coded) if doc.iod is not None else None
    return SceneStreams(
        coded.object_type_indication,
        coded.config,
        coded.access_units,
        coded.od_access_units,
        iod,
        doc,
    )


def iod_with_config(iod: Descriptor, coded: EncodedScene) -> Descriptor:
    """A copy of `iod` whose scene-description ES (streamType 3) says the coded OTI and
    holds the coded BIFSConfig (the XMT may ask for another version; the content decides)."""
    copy = deepcopy(iod)
    for dcd in copy.iter("DecoderConfigDescriptor"):
        if dcd.attributes.get("streamType", "").strip() not in ("3", "SceneDescription"):
            continue
        dcd.attributes["objectTypeIndication"] = str(coded.object_type_indication)
        holder = dcd.find("decSpecificInfo")
        if holder is None:
            holder = Descriptor("decSpecificInfo")
            dcd.children.append(holder)
        holder.children = [
            c for c in holder.children if c.element not in ("BIFSConfig", "BIFSv2Config")
        ]
        holder.children.insert(0, config_descriptor(coded.bifs_config))
    return copy


def od_units_bytes(doc: SceneDocument, units: list[AccessUnit]) -> list[tuple[float, bytes]]:
    """The OD access units of a scene as 14496-1 OD command bytes (mp4fba.systems)."""
    names = xmt_od.Names()
    if doc.iod is not None:
        xmt_od.initial_object_descriptor(doc.iod, names)
    return [
        (unit.time, descriptors.build_od_commands(xmt_od.od_commands(unit.commands, names)))
        for unit in units
    ]


def read_bifs_file(path: str | Path) -> BifsFile:
    """A `.bifs` file: `.object_type_indication`, `.config`, `.access_units` [(time_s, bytes)],
    `.od_access_units` [(time_s, bytes)]."""
    return parse_bifs_file(read_input(path), str(path))


def bifs_file_of(coded: EncodedScene, doc: SceneDocument | None = None) -> BifsFile:
    """The `.bifs` content of a coded scene; with `doc`, its OD AUs are coded in too."""
    od_units = od_units_bytes(doc, coded.od_access_units) if doc is not None else []
    return BifsFile(coded.object_type_indication, coded.config, coded.access_units, od_units)


def decoded_document(content: BifsFile) -> SceneDocument:
    """The scene of a `.bifs` file: its BIFS AUs decoded, and its OD AUs as XMT-A OD commands
    (`stream="od"`), OD before BIFS at equal times."""
    doc = decode_scene(
        content.config, content.access_units, object_type_indication=content.object_type_indication
    )
    od_units = [
        AccessUnit(float(time), xmt_od.xmt_od_commands(data, unit=index), "od")
        for index, (time, data) in enumerate(content.od_access_units, start=1)
    ]
    order = {"od": 0, "bifs": 1}
    doc.access_units = sorted(
        [*od_units, *doc.access_units], key=lambda au: (au.time, order[au.stream])
    )
    return doc
