"""`mp4fba scene encode|decode`: XMT-A scenes to binary BIFS access units and back.

The scene as streams (`scene_streams`, `read_bifs_file`, `decoded_document`) is
`mp4fba.systems.scene`; this module parses the arguments and prints.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mp4fba.cli._common import add_command, report_stream
from mp4fba.errors import Mp4fbaError
from mp4fba.inputs import read_input, sniff_kind
from mp4fba.outputs import check_outputs, write_bytes_atomic, write_outputs

DESCRIPTION = """\
encode  reads an XMT-A scene and writes its BIFS access units (ISO/IEC 14496-11) to one
        .bifs file, which holds the BIFSConfig and every AU with its time (format in
        docs/decisions.md). --config also writes the BIFSConfig bytes (the decoder specific
        info of the scene stream), --split DIR writes each AU as DIR/au_NNN.bin.
        The config is BIFSv2Config (objectTypeIndication 2) when a node of BIFS version 2
        or later (Body, BAP, BDP, ...) or a PROTO is present; --gpac-v1 writes a v1 config as
        MP4Box does (v2 only with PROTOs). --use-names keeps the DEF names in the stream
        (MP4Box -def).
decode  reads a .bifs file (or raw AUs with --config) and writes the scene as XMT-A, its OD
        access units as ObjectDescriptorUpdate/Remove and ES_DescriptorUpdate/Remove.

Examples:
  mp4fba scene encode examples/face_fdp.xmt -o build/face.bifs --config build/face.cfg \
      --split build/face_aus
  mp4fba scene decode build/face.bifs -o build/face_back.xmt"""


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add `mp4fba scene` with its `encode` and `decode` subcommands."""
    parser = add_command(
        subparsers, "scene", "encode XMT-A scenes to BIFS and decode them", DESCRIPTION
    )
    actions = parser.add_subparsers(dest="action", metavar="ACTION")
    encode = actions.add_parser(
        "encode",
        help="XMT-A scene -> .bifs access units",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    encode.add_argument("input", help="XMT-A scene (.xmt)")
    encode.add_argument(
        "-o", "--output", required=True, help="the .bifs file to write (- for standard output)"
    )
    encode.add_argument("--config", help="also write the BIFSConfig bytes to this file")
    encode.add_argument("--split", metavar="DIR", help="also write each AU as DIR/au_NNN.bin")
    encode.add_argument(
        "--gpac-v1",
        action="store_true",
        help="write a v1 BIFSConfig (OTI 1) even for v2 nodes, as MP4Box does "
        "(v2 only for a scene with PROTOs)",
    )
    encode.add_argument(
        "--use-names",
        action="store_true",
        help="keep DEF names in the stream (USENAMES, MP4Box -def)",
    )
    encode.set_defaults(func=run_encode)
    decode = actions.add_parser(
        "decode",
        help=".bifs access units -> XMT-A scene",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    decode.add_argument("input", help="a .bifs file (or one raw AU when --config is given)")
    decode.add_argument("--config", help="BIFSConfig bytes to use instead of the file's")
    decode.add_argument(
        "--oti",
        type=int,
        choices=(1, 2),
        help="objectTypeIndication for --config with a raw AU (default 1)",
    )
    decode.add_argument(
        "-o", "--output", required=True, help="the XMT-A file to write (- for standard output)"
    )
    decode.set_defaults(func=run_decode)
    parser.set_defaults(func=lambda args: _print_help(parser))


def _print_help(parser: argparse.ArgumentParser) -> int:
    """`mp4fba scene` without an action: show the help, exit status 2."""
    parser.print_help()
    return 2


def run_encode(args: argparse.Namespace) -> int:
    """Encode one XMT-A file; write the .bifs file, and the config and split AUs if asked
    (all of them or none)."""
    from bifs.codec import encode_scene, gpac_version
    from bifs.codec.container import build_bifs_file
    from bifs.xmt import read_xmt_file
    from mp4fba.systems.scene import bifs_file_of

    check_outputs((args.output, args.config), [args.input])
    doc = read_xmt_file(args.input)
    coded = encode_scene(
        doc,
        version=gpac_version(doc) if args.gpac_v1 else None,
        use_names=True if args.use_names else None,
    )
    content = bifs_file_of(coded, doc)
    files: list[tuple[str | Path, bytes | str]] = [(args.output, build_bifs_file(content))]
    if args.config:
        files.append((args.config, coded.config))
    if args.split:
        folder = Path(args.split)
        files += [
            (folder / f"au_{index:03d}.bin", data)
            for index, (_, data) in enumerate(coded.access_units, start=1)
        ]
    write_outputs(files, inputs=[args.input])
    total = sum(len(data) for _, data in coded.access_units)
    print(
        f"{args.output}: {len(coded.access_units)} BIFS access units ({total} bytes), "
        f"{len(content.od_access_units)} OD access units, BIFS v"
        f"{coded.object_type_indication} config {coded.config.hex()}",
        file=report_stream(args.output, args.config),
    )
    return 0


def run_decode(args: argparse.Namespace) -> int:
    """Decode a .bifs file (or a raw AU with --config) and write XMT-A."""
    from bifs.codec.container import BifsFile, parse_bifs_file
    from bifs.xmt import write_xmt
    from mp4fba.systems.scene import decoded_document

    check_outputs([args.output], [args.input, args.config])
    data = read_input(args.input)
    if sniff_kind(data) == "bifs":
        content = parse_bifs_file(data, args.input)
        if args.oti and not args.config:
            raise Mp4fbaError(
                f"--oti goes with --config: a .bifs file says its own "
                f"objectTypeIndication ({content.object_type_indication}), "
                "which is used with its own config",
                file=args.input,
            )
        if args.config:
            content.config = read_input(args.config)
            if args.oti:
                content.object_type_indication = args.oti
    elif args.config:
        content = BifsFile(args.oti or 1, read_input(args.config), [(0.0, data)])
    else:
        raise Mp4fbaError(
            "not a .bifs file; give --config to decode a raw access unit", file=args.input, byte=0
        )
    try:
        doc = decoded_document(content)
    except Mp4fbaError as error:
        in_config = args.config and (error.path or "").startswith("BIFSConfig")
        raise error.located(file=args.config if in_config else args.input) from None
    write_outputs([(args.output, write_xmt(doc))], inputs=[args.input, args.config])
    print(
        f"{args.output}: {len(doc.stream_units('bifs'))} BIFS and "
        f"{len(doc.stream_units('od'))} OD access units decoded",
        file=report_stream(args.output),
    )
    return 0


def demo_step(examples: Path, out: Path) -> list[str]:
    """Encode every examples/*.xmt to BIFS, decode it back and compare the scenes (BIFS and
    OD streams)."""
    from bifs.codec import encode_scene
    from bifs.codec.container import build_bifs_file, parse_bifs_file
    from bifs.scene import canonical
    from bifs.xmt import read_xmt, read_xmt_file, write_xmt
    from mp4fba.systems.scene import bifs_file_of, decoded_document

    lines: list[str] = []
    folder = out / "scene"
    for path in sorted(examples.glob("*.xmt")):
        doc = read_xmt_file(str(path))
        coded = encode_scene(doc)
        content = bifs_file_of(coded, doc)
        target = folder / f"{path.stem}.bifs"
        write_bytes_atomic(target, build_bifs_file(content))
        write_bytes_atomic(folder / f"{path.stem}.cfg", coded.config)
        back = decoded_document(parse_bifs_file(build_bifs_file(content), str(target)))
        write_bytes_atomic(folder / f"{path.stem}.decoded.xmt", write_xmt(back))
        source = read_xmt(path.read_bytes(), str(path))
        same = canonical(back, header=False) == canonical(source, header=False)
        total = sum(len(data) for _, data in coded.access_units)
        lines.append(
            f"{path.name}: {len(coded.access_units)} BIFS AUs, {total} bytes, "
            f"{len(content.od_access_units)} OD AUs, "
            f"OTI {coded.object_type_indication} -> {target} "
            f"(decoded back: {'same scene' if same else 'DIFFERENT scene'})"
        )
    if not lines:
        lines.append(f"no .xmt scene in {examples}")
    return lines
