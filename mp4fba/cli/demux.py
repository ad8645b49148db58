"""`mp4fba demux`: every stream of an MP4 file back out as .fba, .ttsi and .bifs files."""

from __future__ import annotations

import argparse

from mp4fba.cli._common import add_command

DESCRIPTION = """\
Extracts each track of an MP4 file into DIR: FBA tracks as .fba streams, TTSI tracks as
.ttsi files (AudioSpecificConfig and every TTS_Sentence with its time), the scene track as
a .bifs file (BIFSConfig, BIFS access units and the OD access units with their ES_ID_Refs
resolved back to ES_Descriptors), and DIR/tracks.json with every track's descriptors and
each sample's DTS, CTS, size and sync flag.

FBA samples hold whole planes without start codes (the sample table frames them); the .fba
gets back the fba_object_start_code, the planes bit-contiguous, next_start_code() and the end
code: byte for byte the stream `mp4fba encode` wrote, and with --start-codes byte for byte the
stream `mp4fba encode --start-codes` wrote (`mux` says so when its input was in neither
layout). Files muxed with one sample per plane and start codes inside give their samples back
joined, as they were.

Example:
  mp4fba demux build/face.mp4 -d build/face_streams"""


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add `mp4fba demux`."""
    parser = add_command(subparsers, "demux", "extract the streams of an MP4 file", DESCRIPTION)
    parser.add_argument("input", help="an .mp4 file")
    parser.add_argument("-d", "--dir", required=True, metavar="DIR", help="output folder")
    parser.add_argument(
        "--start-codes",
        action="store_true",
        help="write next_start_code() and a plane start code before every FBA "
        "plane (the layout of `encode --start-codes`)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Demux one file and list what was written."""
    from mp4fba.systems.demux import open_mp4
    from mp4fba.systems.sources import extract

    mp4 = open_mp4(args.input)
    for track in mp4.tracks:
        oti = f"0x{track.object_type:02X}" if track.object_type is not None else "-"
        print(
            f"track {track.track_id}: {track.kind} ({track.handler}/{track.sample_entry}, "
            f"streamType {track.stream_type}, OTI {oti}), {len(track.layout.sizes)} samples, "
            f"{int(track.layout.sizes.sum())} bytes"
        )
    for path in extract(mp4, args.dir, start_codes=args.start_codes):
        print(f"wrote {path}")
    return 0
