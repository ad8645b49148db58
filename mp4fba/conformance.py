"""Conformance results as data: which checker reads which kind of file, every problem as a
record (place, rule, clause, severity), a summary per file, and the exit status of a run.

The checkers themselves live with their layer (`bifs.check`, `mp4fba.fba.check`,
`mp4fba.tts.report`, `mp4fba.systems.check`); each returns every problem it finds as an
`Mp4fbaError` with its place. This module turns those into what `mp4fba check --json` prints.
"""

from __future__ import annotations

import importlib
import re
from dataclasses import dataclass, field
from typing import Any

from mp4fba.errors import Mp4fbaError
from mp4fba.inputs import looks_like
from mp4fba.systems.files import CHECKERS  # which module checks which kind of file

EXIT_CLEAN = 0  # every file conforms
EXIT_PROBLEMS = 1  # some file breaks a rule
EXIT_UNREADABLE = 2  # a usage error, or a file that cannot be read or is of no kind checked

# every problem a checker returns breaks a rule of the standard (or of XML / our schema): the
# checkers report no advice, so every record is an error
SEVERITY = "error"

_STANDARD = re.compile(r"(?:ISO/IEC\s+)?(14496-\d+)")
_CLAUSE = re.compile(r"(§\s*[\w.\-]+|Annex\s+[A-Z]\b[\w.]*)")
_PLACE_FIELDS = (
    "line",
    "column",
    "byte",
    "bit",
    "path",
    "box_path",
    "track_id",
    "sample",
    "sample_bit",
)


@dataclass
class FileResult:
    """What checking one file found: its kind and problems, or why it could not be checked."""

    file: str
    kind: str | None
    problems: list[Mp4fbaError] = field(default_factory=list)
    unreadable: str | None = None

    @property
    def status(self) -> str:
        """ "clean", "problems" or "unreadable"."""
        if self.unreadable is not None:
            return "unreadable"
        return "problems" if self.errors else "clean"

    @property
    def errors(self) -> list[Mp4fbaError]:
        """The problems that fail the check (not the warnings)."""
        return [p for p in self.problems if getattr(p, "severity", SEVERITY) == "error"]


def check_data(data: bytes, name: str, kind: str, **options: Any) -> FileResult:
    """Run the checker of `kind` (a key of CHECKERS) over a file's bytes."""
    if kind not in CHECKERS:
        what = looks_like(data)
        if len(data):
            what = f"not an XMT-A scene, an FBA stream, a .ttsi file or an MP4 file: {what}"
        return FileResult(name, kind, unreadable=what)
    checker = importlib.import_module(CHECKERS[kind])
    problems: list[Mp4fbaError] = checker.check(data, name, **options)
    return FileResult(name, kind, [problem.located(file=name) for problem in problems])


def standard_and_clause(rule: str | None) -> tuple[str | None, str | None]:
    """The standard a rule text names ("ISO/IEC 14496-12") and its clause ("§8.4.2",
    "Annex N"), each None where the text gives none."""
    if not rule:
        return None, None
    standard = _STANDARD.search(rule)
    clause = _CLAUSE.search(rule)
    return (
        f"ISO/IEC {standard.group(1)}" if standard else None,
        re.sub(r"§\s+", "§", clause.group(1)) if clause else None,
    )


def problem_record(problem: Mp4fbaError) -> dict[str, Any]:
    """One problem as JSON data: message, place, rule, standard, clause, severity, and the
    line `mp4fba check` prints for it."""
    place: dict[str, Any] = {}
    for name in _PLACE_FIELDS:
        value = getattr(problem, name, None)
        if value is not None:
            place[name] = value
    if problem.bit is not None:
        place["byte"] = problem.bit // 8
        place["bit_in_byte"] = problem.bit % 8
    standard, clause = standard_and_clause(problem.rule)
    return {
        "message": problem.message,
        "file": problem.file,
        "place": place,
        "rule": problem.rule,
        "standard": standard,
        "clause": clause,
        "severity": getattr(problem, "severity", SEVERITY),
        "text": str(problem),
    }


def file_record(result: FileResult) -> dict[str, Any]:
    """One file's result as JSON data, with its summary."""
    return {
        "file": result.file,
        "kind": result.kind,
        "status": result.status,
        "unreadable": result.unreadable,
        "problems": [problem_record(p) for p in result.problems],
        "summary": {
            "problems": len(result.problems),
            "errors": sum(
                1 for p in result.problems if getattr(p, "severity", SEVERITY) == "error"
            ),
            "rules": sorted({p.rule for p in result.problems if p.rule}),
        },
    }


def exit_status(results: list[FileResult]) -> int:
    """2 if a file could not be checked, else 1 if a file has problems, else 0."""
    if any(r.unreadable is not None for r in results):
        return EXIT_UNREADABLE
    return EXIT_PROBLEMS if any(r.errors for r in results) else EXIT_CLEAN


def report(results: list[FileResult]) -> dict[str, Any]:
    """The whole run as JSON data: every file, a summary, and the exit status."""
    return {
        "files": [file_record(r) for r in results],
        "summary": {
            "files": len(results),
            "clean": sum(r.status == "clean" for r in results),
            "with_problems": sum(r.status == "problems" for r in results),
            "unreadable": sum(r.status == "unreadable" for r in results),
            "problems": sum(len(r.problems) for r in results),
        },
        "exit_status": exit_status(results),
    }
