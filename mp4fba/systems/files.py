"""Which layer reads a file: its kind (`mp4fba.inputs.sniff_kind`) -> the module that checks it
and the module that describes it, so `check`, `info` and the demo ask here instead of keeping
their own tables."""

from __future__ import annotations

import importlib
from typing import Any

from mp4fba.errors import Mp4fbaError
from mp4fba.inputs import looks_like, sniff_kind
from mp4fba.systems.kinds import REGISTERED

# kind -> module whose `check(data: bytes, name: str, **options) -> list[Mp4fbaError]` returns
# every problem found, each with its place and the rule it breaks: the scene, each stream kind's
# own file (systems/kinds/), the MP4 file
CHECKERS = {
    "xml": "bifs.check",
    **{k.file_kind: k.file_checker for k in REGISTERED if k.file_kind and k.file_checker},
    "mp4": "mp4fba.systems.check",
}
# kind -> module whose `info_report(data, name, **options) -> dict` and `format_report(dict)
# -> str` describe it
REPORTERS = {
    **{k.file_kind: k.file_reporter for k in REGISTERED if k.file_kind and k.file_reporter},
    "mp4": "mp4fba.systems.report",
}


def can_check(data: bytes) -> bool:
    """True when some layer checks files of this kind."""
    return sniff_kind(data) in CHECKERS


def check_file(data: bytes, name: str, *, bap_steps: str = "std") -> list[Mp4fbaError]:
    """Every problem of one file (XMT-A scene, FBA stream, .ttsi, MP4), each placed in it."""
    kind = sniff_kind(data)
    if kind not in CHECKERS:
        raise Mp4fbaError(
            "not an XMT-A scene, an FBA stream, a .ttsi file or an MP4 file", file=name, byte=0
        )
    checker = importlib.import_module(CHECKERS[kind])
    problems: list[Mp4fbaError] = checker.check(data, name, bap_steps=bap_steps)
    return [problem.located(file=name) for problem in problems]


def describe_file(
    data: bytes,
    name: str,
    *,
    bap_steps: str = "std",
) -> tuple[dict[str, Any], str]:
    """What an FBA stream, a .ttsi file or an MP4 file holds: the report and its text."""
    kind = sniff_kind(data)
    if kind not in REPORTERS:
        what = looks_like(data)
        if len(data):
            what = (
                "info describes FBA streams (which begin with 000001BA), .ttsi files and MP4 "
                f"files (a box such as ftyp first); {what}"
            )
        raise Mp4fbaError(what, file=name, byte=0)
    module = importlib.import_module(REPORTERS[kind])
    report: dict[str, Any] = module.info_report(data, name, bap_steps=bap_steps)
    return report, str(module.format_report(report))
