"""The readers under fuzzing: one function per reader, taking the input bytes.

Each target feeds the bytes to one parser (and what a user would run next on its result). It
may raise Mp4fbaError, the project's error for bad input; anything else escaping is a bug. The
same targets run under atheris (`tests/fuzz/run.py`, `make fuzz`), over the kept regression
inputs (`test_regressions.py`) and over mutated valid files (`test_mutations.py`).
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Callable
from pathlib import Path
from typing import Any

MAX_RETARGET_JOINTS = 64  # a parsed BVH this small is also retargeted (and its FK run)
MAX_RETARGET_FRAMES = 40
CORPUS = Path(__file__).resolve().parent / "corpus"
# targets that read the same files as another one share its seeds
SEEDS_OF = {"fba_python": "fba", "mp4_streams": "mp4", "bvh_retarget": "bvh"}


def seed_files(target: str) -> list[Path]:
    """The committed seeds of `target` (tests/fuzz/corpus/FOLDER/)."""
    return sorted((CORPUS / SEEDS_OF.get(target, target)).glob("*"))


def fba(data: bytes) -> None:
    """The FBA decoder (the compiled arithmetic decoder), then `check`'s value rules."""
    _fba(data, pure_python=False)


def fba_python(data: bytes) -> None:
    """The FBA decoder with the pure-Python arithmetic decoder, whose branches then guide the
    fuzzer (several times slower than `fba`: run for fewer executions)."""
    _fba(data, pure_python=True)


def _fba(data: bytes, pure_python: bool) -> None:
    # `mp4fba check`'s steps: decode (both step tables decode the same syntax), value rules
    from mp4fba.fba.check import decoded_problems
    from mp4fba.fba.decoder import decode

    decoded = decode(data, bap_steps="visage", name="fuzz.fba", pure_python=pure_python)
    _raise_first(decoded_problems(decoded, "fuzz.fba"))


def fap(data: bytes) -> None:
    """The .fap reader."""
    from mp4fba.formats.fapfile import parse_fap

    parse_fap(data, name="fuzz.fap")


def bap(data: bytes) -> None:
    """The .bap reader, as written and with VREng's degree unit."""
    from mp4fba.formats.bapfile import parse_bap

    parse_bap(data, name="fuzz.bap")
    with contextlib.suppress(_project_error()):  # 296-value masks refuse the degree unit
        parse_bap(data, units="vreng_deg", name="fuzz.bap")


def bvh(data: bytes) -> None:
    """The BVH reader."""
    from mp4fba.formats.bvh import read_bvh

    read_bvh(data, "fuzz.bvh")


def bvh_retarget(data: bytes) -> None:
    """The BVH reader; a small file read is then retargeted onto the H-Anim skeleton (and its
    FK run), some hundred times slower than reading: run for fewer executions."""
    from mp4fba.formats.bvh import read_bvh
    from mp4fba.mocap.retarget import bvh_to_track

    parsed = read_bvh(data, "fuzz.bvh")
    if len(parsed.joints) <= MAX_RETARGET_JOINTS and parsed.n_frames <= MAX_RETARGET_FRAMES:
        with contextlib.suppress(_project_error()):  # no built-in rig fits, most often
            bvh_to_track(parsed)


def xmt(data: bytes) -> None:
    """The XMT-A reader, then the semantic checks `mp4fba check` runs."""
    from bifs.check import check

    _raise_first(check(data, "fuzz.xmt"))


@functools.cache
def _bifs_config() -> tuple[int, bytes]:
    """The objectTypeIndication and BIFSConfig of the bundled avatar scene's first seed."""
    from bifs.codec.container import parse_bifs_file

    seed = CORPUS / "bifs_file" / "face_fdp.bifs"
    content = parse_bifs_file(seed.read_bytes(), seed.name)
    return content.object_type_indication, content.config


def bifs_au(data: bytes) -> None:
    """The BIFS command decoder on one access unit, with a real scene's BIFSConfig."""
    from bifs.codec import decode_scene

    oti, config = _bifs_config()
    decode_scene(config, [(0.0, data)], object_type_indication=oti)


def bifs_config(data: bytes) -> None:
    """The BIFSConfig reader, as v1 and as v2: refused only when neither reads it."""
    from bifs.codec.config import decode_config

    try:
        decode_config(data, 1)
    except _project_error():
        decode_config(data, 2)


def bifs_file(data: bytes) -> None:
    """A .bifs file, read and decoded to a scene (its BIFS and OD access units)."""
    from bifs.codec.container import parse_bifs_file
    from mp4fba.systems.scene import decoded_document

    decoded_document(parse_bifs_file(data, "fuzz.bifs"))


def od(data: bytes) -> None:
    """OD commands (an OD access unit) and a descriptor list (IOD, ES_Descriptor)."""
    from mp4fba.systems import descriptors

    with contextlib.suppress(_project_error()):
        descriptors.parse_od_commands(data)
    descriptors.parse_descriptors(data)


def mp4(data: bytes) -> None:
    """ISO BMFF boxes (plain and fragmented), the tracks' sample tables and samples, then
    `check`'s container rules (boxes, tables, descriptors, fragments, the OD stream).

    The FBA, BIFS and TTSI samples have their own targets; `mp4_streams` decodes them too.
    """
    _mp4(data, streams=False)


def mp4_streams(data: bytes) -> None:
    """`mp4` with every stream's samples decoded and checked, as `mp4fba check` does."""
    _mp4(data, streams=True)


def _mp4(data: bytes, streams: bool) -> None:
    # `check` reports a reader that fails with anything but Mp4fbaError as a problem of the
    # file (so that a user still sees the rest): here that is a bug, raised as such
    from mp4fba.systems.check import READER_FAILURE, check_file
    from mp4fba.systems.demux import read_mp4, samples

    parsed = read_mp4(data)
    with contextlib.suppress(_project_error()):
        for track in parsed.tracks:
            samples(parsed, track)
    problems = check_file(parsed, "fuzz.mp4", streams=streams)
    failures = [p for p in problems if p.rule == READER_FAILURE]
    if failures:
        raise AssertionError(failures[0].message)
    _raise_first(problems)


def ttsi(data: bytes) -> None:
    """A TTS_Sentence access unit, with the default TTS_Sequence and as an AudioSpecificConfig."""
    from mp4fba.tts.ttsi import decode_config, decode_sentence

    with contextlib.suppress(_project_error()):
        decode_config(data)
    decode_sentence(data)


def ttsi_file(data: bytes) -> None:
    """A .ttsi file, read and every sentence decoded, then `check` of it."""
    from mp4fba.tts.report import check
    from mp4fba.tts.ttsi_file import parse_ttsi

    parse_ttsi(data).decoded()
    _raise_first(check(data, "fuzz.ttsi"))


def _raise_first(problems: list[Any]) -> None:
    """A checker returns its problems: the first is raised, as a reader would."""
    if problems:
        raise problems[0]


def _project_error() -> type[Exception]:
    from mp4fba.errors import Mp4fbaError

    return Mp4fbaError


TARGETS: dict[str, Callable[[bytes], None]] = {
    "fba": fba,
    "fba_python": fba_python,
    "fap": fap,
    "bap": bap,
    "bvh": bvh,
    "bvh_retarget": bvh_retarget,
    "xmt": xmt,
    "bifs_au": bifs_au,
    "bifs_config": bifs_config,
    "bifs_file": bifs_file,
    "od": od,
    "mp4": mp4,
    "mp4_streams": mp4_streams,
    "ttsi": ttsi,
    "ttsi_file": ttsi_file,
}


def run_target(name: str, data: bytes) -> None:
    """Run target `name` on `data`; the project's error is a clean outcome, anything else
    propagates (a bug)."""
    with contextlib.suppress(_project_error()):
        TARGETS[name](data)
