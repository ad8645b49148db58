"""`mp4fba info` for MP4 files: box tree, tracks, descriptors, sample tables and bitrates."""

from __future__ import annotations

from typing import Any

import numpy as np

from mp4fba.systems import kinds
from mp4fba.systems.boxes import Box
from mp4fba.systems.demux import Mp4File, Mp4Track, read_mp4
from mp4fba.systems.describe import descriptor_lines, to_json

STREAM_TYPES = {
    1: "ObjectDescriptor",
    2: "ClockReference",
    3: "SceneDescription",
    4: "Visual",
    5: "Audio",
    6: "MPEG7",
    7: "IPMP",
    8: "OCI",
    9: "MPEGJ",
    10: "Interaction",
}
OBJECT_TYPES = {
    1: "MPEG-4 Systems v1",
    2: "MPEG-4 Systems v2",
    0x20: "MPEG-4 Visual",
    0x40: "MPEG-4 Audio",
}


def _box_tree(boxes: list[Box]) -> list[dict[str, Any]]:
    return [
        {
            "type": b.name,
            "offset": b.offset,
            "size": b.size,
            **({"children": _box_tree(b.children)} if b.children else {}),
        }
        for b in boxes
    ]


def _table_summary(track: Mp4Track) -> dict[str, Any]:
    layout = track.layout
    count = len(layout.sizes)
    deltas = np.diff(layout.dts) if count > 1 else np.zeros(0, np.int64)
    return {
        "samples": count,
        "sync_samples": int(layout.sync.sum()),
        "chunks": layout.chunk_count,
        "bytes": int(layout.sizes.sum()),
        "min_size": int(layout.sizes.min()) if count else 0,
        "max_size": int(layout.sizes.max()) if count else 0,
        "first_dts": int(layout.dts[0]) + track.start if count else None,
        "last_dts": int(layout.dts[-1]) + track.start if count else None,
        "distinct_deltas": sorted({int(d) for d in np.unique(deltas)})[:8],
        "has_composition_offsets": bool(np.any(layout.cts != layout.dts)),
    }


def _kbit_per_second(track: Mp4Track) -> float:
    layout = track.layout
    if not len(layout.sizes):
        return 0.0
    duration = int(layout.dts[-1]) + layout.last_duration
    seconds = duration / track.timescale
    return round(float(layout.sizes.sum()) * 8 / 1000 / seconds, 3) if seconds else 0.0


def _track_report(mp4: Mp4File, track: Mp4Track) -> dict[str, Any]:
    report = {
        "track_id": track.track_id,
        "kind": track.kind,
        "handler": track.handler,
        "name": track.name,
        "sample_entry": track.sample_entry,
        "timescale": track.timescale,
        "duration_ms": round(track.duration * 1000 / track.timescale, 3),
        "stream_type": track.stream_type,
        "object_type_indication": track.object_type,
        "decoder_specific_info": track.decoder_specific_info.hex(),
        "es_descriptor": to_json(track.es_descriptor),
        "references": track.references,
        "sample_table": _table_summary(track),
        "kbit_per_s": _kbit_per_second(track),
    }
    kind = kinds.find(track.kind)
    if kind is not None:
        report.update(kind.report(mp4, track))
    return report


def info_report(data: bytes, name: str, **options: Any) -> dict[str, Any]:
    """Everything `mp4fba info` says about an MP4 file, as a JSON-ready dict."""
    mp4 = read_mp4(data)
    return {
        "file": name,
        "size": len(data),
        "major_brand": mp4.major_brand,
        "compatible_brands": mp4.compatible_brands,
        "boxes": _box_tree(mp4.boxes),
        "iod": to_json(mp4.iod),
        "tracks": [_track_report(mp4, t) for t in mp4.tracks],
        "movie_fragments": len({id(f.moof) for f in mp4.fragments}),
        "segment_indexes": [
            _segment_index(box)
            for box in mp4.boxes
            if box.name == "sidx" and box.fields is not None
        ],
    }


def _segment_index(sidx: Any) -> dict[str, Any]:
    """One top-level 'sidx': the track it indexes and its references (14496-12 §8.16.3)."""
    fields = sidx.fields
    return {
        "offset": sidx.offset,
        "reference_ID": int(fields["reference_ID"]),
        "timescale": int(fields["timescale"]),
        "earliest_presentation_time": int(fields["earliest_presentation_time"]),
        "references": int(fields["reference_count"]),
    }


def _tree_lines(boxes: list[dict[str, Any]], depth: int = 0) -> list[str]:
    lines = []
    for box in boxes:
        lines.append(f"{'  ' * depth}{box['type']:<4}  {box['size']:>10} bytes at {box['offset']}")
        lines += _tree_lines(box.get("children", []), depth + 1)
    return lines


def format_report(report: dict[str, Any]) -> str:
    """The report as text: box tree, IOD, then one block per track."""
    lines = [
        f"{report['file']}: {report['size']} bytes, brand {report['major_brand']} "
        f"({', '.join(report['compatible_brands'])})",
        "",
        "boxes:",
    ]
    lines += ["  " + line for line in _tree_lines(report["boxes"])]
    if report.get("movie_fragments"):
        lines += [
            "",
            f"fragmented: {report['movie_fragments']} movie fragments ('moof'); the "
            "sample counts below include their samples",
        ]
    indexes = report.get("segment_indexes") or []
    if indexes:
        tracks = sorted({index["reference_ID"] for index in indexes})
        lines.append(
            f"segment index: {len(indexes)} 'sidx' box(es), "
            f"{sum(index['references'] for index in indexes)} references, indexing "
            f"track {', '.join(map(str, tracks))} (`mp4fba check` verifies them "
            "against the fragments)"
        )
    if report["iod"] is not None:
        lines += ["", "iods:"] + descriptor_lines(report["iod"], 1)
    for track in report["tracks"]:
        table = track["sample_table"]
        stream = STREAM_TYPES.get(track["stream_type"], track["stream_type"])
        oti = track["object_type_indication"]
        oti_text = f"0x{oti:02X} {OBJECT_TYPES.get(oti, '')}".strip() if oti is not None else "-"
        lines += [
            "",
            f"track {track['track_id']}: {track['kind']} ({track['handler']}/"
            f"{track['sample_entry']}), streamType {stream}, OTI {oti_text}",
            f"  {table['samples']} samples ({table['sync_samples']} sync) in {table['chunks']} "
            f"chunks, {table['bytes']} bytes ({table['min_size']}..{table['max_size']} each), "
            f"{track['duration_ms']} ms at {track['timescale']}/s, {track['kbit_per_s']} kbit/s",
            f"  decoder specific info: {track['decoder_specific_info'] or '(none)'}",
        ]
        if track["references"]:
            lines.append(f"  references: {track['references']}")
        if track["es_descriptor"] is not None:
            lines += descriptor_lines(track["es_descriptor"], 1)
        kind = kinds.find(track["kind"])
        if kind is not None:
            lines += kind.report_lines(track)
    return "\n".join(lines)
