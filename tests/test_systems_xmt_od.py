"""XMT-A object descriptors onto the 14496-1 dataclasses, and a whole XMT scene against MP4Box."""

from __future__ import annotations

import json

import pytest

from bifs.scene import (
    Descriptor,
    ESDescriptorRemove,
    ObjectDescriptorRemove,
    ObjectDescriptorUpdate,
)
from mp4fba.errors import Mp4fbaError
from mp4fba.systems import descriptors as od
from mp4fba.systems import xmt_od
from mp4fba.systems.demux import read_mp4, samples
from mp4fba.systems.mux import mux_bytes
from mp4fba.systems.sources import scene_input
from mp4fba.systems.stream import ElementaryStream, Sample
from tests.conftest import shared_path

R3 = ("spec", "bifs", "reference", "r3_fit_tts_od")


def element(name: str, children: list[Descriptor] | None = None, **attributes: str) -> Descriptor:
    return Descriptor(name, dict(attributes), children or [])


def esd_element(**attributes: str) -> Descriptor:
    dcd = element(
        "DecoderConfigDescriptor",
        [
            element(
                "decSpecificInfo",
                [
                    element(
                        "DecoderSpecificInfo",
                        type="auto",
                        src="data:application/octet-string,%00%00%01%B0c",
                    )
                ],
            )
        ],
        objectTypeIndication="MPEG4Visual",
        streamType="Visual",
        bufferSizeDB="100",
        maxBitRate="800",
        avgBitRate="400",
        upStream="false",
    )
    slc = element(
        "SLConfigDescriptor",
        [
            element(
                "custom",
                useAccessUnitStartFlag="true",
                useTimeStampsFlag="true",
                timeStampResolution="1000",
                timeStampLength="32",
            )
        ],
    )
    return element(
        "ES_Descriptor",
        [element("decConfigDescr", [dcd]), element("slConfigDescr", [slc])],
        **attributes,
    )


def test_es_descriptor_fields_names_and_data_urls() -> None:
    names = xmt_od.Names()
    esd = xmt_od.es_descriptor(
        esd_element(ES_ID="face", streamPriority="4", URLstring="http://x/face"), names
    )
    assert esd.ES_ID == 1  # no binaryID and no digits: the next free ES_ID
    assert (esd.streamPriority, esd.URLstring) == (4, b"http://x/face")
    dcd = esd.decConfigDescr
    assert (
        dcd.objectTypeIndication,
        dcd.streamType,
        dcd.bufferSizeDB,
        dcd.maxBitrate,
        dcd.avgBitrate,
    ) == (0x20, 4, 100, 800, 400)
    assert dcd.decSpecificInfo.data == b"\x00\x00\x01\xb0c"
    slc = esd.slConfigDescr
    assert (
        slc.predefined,
        slc.useAccessUnitStartFlag,
        slc.useTimeStampsFlag,
        slc.timeStampResolution,
        slc.timeStampLength,
    ) == (0, True, True, 1000, 32)
    later = xmt_od.es_descriptor(esd_element(ES_ID="es7", dependsOn_ES_ID="face"), names)
    assert (later.ES_ID, later.dependsOn_ES_ID) == (7, 1)
    assert od.parse_descriptor(od.build_descriptor(later)) == later


def test_od_commands_resolve_names() -> None:
    names = xmt_od.Names()
    od_element = element(
        "ObjectDescriptor",
        [element("Descr", [element("esDescr", [esd_element(ES_ID="es20", binaryID="20")])])],
        objectDescriptorID="od5",
        binaryID="12",
    )
    commands = xmt_od.od_commands(
        [
            ObjectDescriptorUpdate([od_element]),
            ObjectDescriptorRemove(["od5"]),
            ESDescriptorRemove("od5", ["es20"]),
        ],
        names,
    )
    assert commands[0].OD[0].ObjectDescriptorID == 12
    assert commands[0].OD[0].esDescr[0].ES_ID == 20
    assert commands[1] == od.ObjectDescriptorRemove([12])
    assert commands[2].objectDescriptorId == 12 and commands[2].ES_ID == [20]
    with pytest.raises(Mp4fbaError, match="not a number"):
        xmt_od.es_descriptor(esd_element(ES_ID="es1", streamPriority="high"), names)


@pytest.mark.shared
def test_the_r3_scene_muxes_as_mp4box_stores_it() -> None:
    """XMT -> our BIFS coder -> our muxer: the BIFS AUs and the stored OD AU are MP4Box's."""
    folder = shared_path(*R3)
    config = json.loads((folder / "r3_fit_tts_od.config.json").read_text())
    scene = scene_input(folder / "r3_fit_tts_od.xmt")
    assert scene.od is not None and scene.iod is not None
    tts = ElementaryStream("tts", bytes.fromhex("638805387200"), [Sample(b"\x00\x00", 0)])
    data, result = mux_bytes([scene.bifs, scene.od, tts], iod=scene.iod)
    mp4 = read_mp4(data)
    assert [t.track_id for t in mp4.tracks] == [1, 2, 20]
    units = [u for u in config["access_units"] if u["stream"] == "bifs"]
    assert [s.data for s in samples(mp4, mp4.track(1))] == [
        (folder / u["file"]).read_bytes() for u in units
    ]
    assert [s.dts_ms for s in samples(mp4, mp4.track(1))] == [u["dts_ms"] for u in units]
    stored = (folder / "r3_fit_tts_od.od.au001.stored.bin").read_bytes()
    assert samples(mp4, mp4.track(2))[0].data == stored
    assert mp4.track(2).references == {"mpod": [20]}
    assert [i.Track_ID for i in mp4.iod.esIdIncDescr] == [1, 2]
    assert any("URL dropped" in note for note in result.notes)


def test_the_xmt_spelling_of_each_field_is_the_models() -> None:
    """The descriptor model says how XMT-A spells a field (GPAC's maxBitRate for 14496-1's
    maxBitrate, timescale for timeScale) and in which child element it sits; reader and writer
    both follow it, so an element written is read back to the same descriptor."""
    esd = od.ES_Descriptor(
        ES_ID=3,
        streamPriority=2,
        decConfigDescr=od.DecoderConfigDescriptor(0x20, 4, maxBitrate=9000, bufferSizeDB=77),
        slConfigDescr=od.SLConfigDescriptor(
            predefined=0, durationFlag=True, timeScale=30000, useAccessUnitStartFlag=True
        ),
    )
    written = xmt_od.es_descriptor_element(esd)
    dcd = written.children[0].children[0]
    assert dcd.attributes == {
        "objectTypeIndication": "32",
        "streamType": "4",
        "bufferSizeDB": "77",
        "maxBitRate": "9000",
    }
    custom = written.children[1].children[0].children[0]
    assert custom.attributes["useAccessUnitStartFlag"] == "true"
    assert custom.children[0].element == "Duration"
    assert custom.children[0].attributes["timescale"] == "30000"
    assert xmt_od.es_descriptor(written, xmt_od.Names()) == esd
