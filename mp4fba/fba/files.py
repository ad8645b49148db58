"""An FBA stream decoded to the files people read: a .fap file (FAPs, version 2.1), a .bap
file (BAPs, version 3.2, 296-value masks) and the reference decoder's text listing, all made
in memory and written all or none."""

from __future__ import annotations

import os
from pathlib import Path

from mp4fba.errors import Mp4fbaError
from mp4fba.fba.decoder import DecodedStream, decode
from mp4fba.fba.dectxt import format_dec_txt
from mp4fba.inputs import read_input
from mp4fba.outputs import check_outputs, write_outputs

PathLike = str | os.PathLike[str]


def decode_to_files(
    path: PathLike,
    *,
    fap: PathLike | None = None,
    bap: PathLike | None = None,
    dec_txt: PathLike | None = None,
    bap_steps: str = "std",
) -> tuple[DecodedStream, list[PathLike]]:
    """Decode the stream in `path` and write the files asked for (nothing unless the whole
    stream decodes); returns the decoded stream and the paths written."""
    name = os.fspath(path)
    check_outputs((fap, bap, dec_txt), [path])
    try:
        decoded = decode(read_input(path), bap_steps=bap_steps, name=Path(name).stem)
    except Mp4fbaError as error:
        raise error.located(file=name) from None
    files: list[tuple[PathLike, bytes | str]] = []
    if fap is not None:
        if decoded.face_rows is None:
            raise Mp4fbaError(
                "the stream carries no FAPs, so there is no .fap file to write", file=name
            )
        from mp4fba.fba.skips import held_track  # numpy: only for the files that need it
        from mp4fba.formats.fapfile import format_fap

        files.append((fap, format_fap(held_track(decoded))))  # one line per frame
    if bap is not None:
        if decoded.body_rows is None:
            raise Mp4fbaError(
                "the stream carries no BAPs, so there is no .bap file to write", file=name
            )
        from mp4fba.fba.skips import held_track
        from mp4fba.formats.bapfile import format_bap

        files.append((bap, format_bap(held_track(decoded), "3.2")))
    if dec_txt is not None:
        files.append((dec_txt, format_dec_txt(decoded, Path(name).name)))
    write_outputs(files, inputs=[path])
    return decoded, [target for target, _ in files]
