"""Batch jobs over many inputs on Dask: a local cluster of processes or an existing scheduler.

The runner knows nothing of the commands: it is given tasks (one input, its outputs, the
arguments for the job) and a picklable function that does one task and returns an `Outcome`.
It decides which tasks are already done (outputs newer than the input), sends the rest to the
Dask workers, shows one progress bar, and writes the report as JSON and as an HTML table.
Workers on other machines must see the same paths (a shared file system).
"""

from __future__ import annotations

import glob
import html
import json
import os
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from mp4fba.errors import Mp4fbaError
from mp4fba.outputs import write_text_atomic

#: what an `Outcome.status` can be
DONE, SKIPPED, FAILED, PROBLEMS = "done", "skipped", "failed", "problems"


@dataclass(frozen=True)
class Task:
    """One input of a batch job: where it is, what it makes, and the job's arguments for it."""

    input: str
    outputs: tuple[str, ...]
    argv: tuple[str, ...]


@dataclass
class Outcome:
    """What became of one task: `status` is done, skipped, failed or problems (a check that
    found some); `message` is the project's sentence on failure; `log` what the job printed."""

    input: str
    status: str
    outputs: tuple[str, ...] = ()
    message: str = ""
    seconds: float = 0.0
    log: str = ""
    worker: str = ""


@dataclass
class Summary:
    """The counts of a finished batch, and how long it took as a whole."""

    total: int
    counts: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0
    workers: int = 0

    @property
    def ok(self) -> bool:
        """True when no input failed and no check found problems."""
        return not self.counts.get(FAILED) and not self.counts.get(PROBLEMS)


@dataclass(frozen=True)
class Input:
    """An input file, and the name its outputs take in the output folder: its path relative
    to the directory it was found in, or its file name when it was named by a glob, a list
    file or itself."""

    path: Path
    name: Path


def collect_inputs(sources: Sequence[str], suffixes: Iterable[str] | None = None) -> list[Input]:
    """The input files named by `sources`: each is a directory (searched recursively for files
    with one of `suffixes`), a glob pattern, a list file (`@list.txt`, one path a line), or a
    file. Duplicates are dropped; the order is sorted within each source."""
    wanted = tuple(s.lower() for s in suffixes) if suffixes is not None else None
    found: dict[Path, Input] = {}
    for source in sources:
        for item in _expand_source(source, wanted):
            found.setdefault(item.path, item)
    if not found:
        raise Mp4fbaError(f"no input files found in {', '.join(sources)}")
    return list(found.values())


def _expand_source(source: str, wanted: tuple[str, ...] | None) -> list[Input]:
    """The files one source names (see `collect_inputs`)."""
    if source.startswith("@"):
        return [_named(p) for p in _read_list_file(Path(source[1:]))]
    path = Path(source)
    if path.is_dir():
        return [
            Input(p.resolve(), p.relative_to(path))
            for p in sorted(path.rglob("*"))
            if p.is_file()
            and not p.name.startswith(".")
            and (wanted is None or p.suffix.lower() in wanted)
        ]
    if path.is_file():
        return [_named(path)]
    if glob.has_magic(source):
        return [
            _named(Path(p)) for p in sorted(glob.glob(source, recursive=True)) if Path(p).is_file()
        ]
    raise Mp4fbaError("no such file or directory", file=source)


def _named(path: Path) -> Input:
    """An input named on its own: its outputs take its file name."""
    return Input(path.resolve(), Path(path.name))


def _read_list_file(path: Path) -> list[Path]:
    """The paths of a list file: one a line, blank lines and `#` comments skipped; relative
    paths are relative to the list file's folder."""
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as error:
        raise Mp4fbaError(f"cannot read the list of inputs: {error}", file=str(path)) from None
    paths = []
    for number, line in enumerate(lines, start=1):
        entry = line.strip()
        if not entry or entry.startswith("#"):
            continue
        item = Path(entry) if Path(entry).is_absolute() else path.parent / entry
        if not item.is_file():
            raise Mp4fbaError(f"'{entry}' is not a file", file=str(path), line=number)
        paths.append(item)
    return paths


def output_names(inputs: Sequence[Input], out_dir: Path, suffix: str) -> list[Path]:
    """One output path per input in `out_dir`: the input's name with `suffix`. Two inputs
    that would share an output are refused before anything runs."""
    outputs: list[Path] = []
    seen: dict[Path, Path] = {}
    for item in inputs:
        target = (out_dir / item.name.parent / (item.name.stem + suffix)).resolve()
        if target in seen:
            raise Mp4fbaError(f"{seen[target]} and {item.path} would both be written to {target}")
        seen[target] = item.path
        outputs.append(target)
    return outputs


def is_up_to_date(task: Task) -> bool:
    """True when every output of `task` exists and is no older than its input."""
    if not task.outputs:
        return False
    source_time = Path(task.input).stat().st_mtime
    for output in task.outputs:
        try:
            if Path(output).stat().st_mtime < source_time:
                return False
        except FileNotFoundError:
            return False
    return True


def run(
    tasks: Sequence[Task],
    work: Callable[[Task], Outcome],
    *,
    workers: int = 2,
    scheduler: str | None = None,
    force: bool = False,
    progress: bool = True,
    on_failure: Callable[[Outcome], None] | None = None,
) -> tuple[list[Outcome], Summary]:
    """Do `work` for every task not already up to date (all of them with `force`) on Dask:
    a LocalCluster of `workers` processes, or the scheduler at `scheduler` (tcp://HOST:PORT).
    Returns the outcomes in the tasks' order and the summary."""
    started = time.perf_counter()
    outcomes: dict[int, Outcome] = {}
    pending: list[int] = []
    for index, task in enumerate(tasks):
        if not force and is_up_to_date(task):
            outcomes[index] = Outcome(
                task.input, SKIPPED, task.outputs, "outputs are newer than the input"
            )
        else:
            pending.append(index)
    used_workers = 0
    if pending:
        used_workers = _run_on_dask(
            tasks,
            pending,
            work,
            outcomes,
            workers=workers,
            scheduler=scheduler,
            progress=progress,
            on_failure=on_failure,
        )
    ordered = [outcomes[i] for i in range(len(tasks))]
    counts: dict[str, int] = {}
    for outcome in ordered:
        counts[outcome.status] = counts.get(outcome.status, 0) + 1
    summary = Summary(len(tasks), counts, time.perf_counter() - started, used_workers)
    return ordered, summary


def _run_on_dask(
    tasks: Sequence[Task],
    pending: list[int],
    work: Callable[[Task], Outcome],
    outcomes: dict[int, Outcome],
    *,
    workers: int,
    scheduler: str | None,
    progress: bool,
    on_failure: Callable[[Outcome], None] | None,
) -> int:
    """Submit the pending tasks, gather their outcomes as they finish; returns the number of
    workers that served them."""
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise Mp4fbaError(
            "batch runs on Dask: install it with pip install 'mp4fba[batch]'"
        ) from None
    from tqdm import tqdm

    cluster = None
    try:
        if scheduler is None:
            if workers < 1:
                raise Mp4fbaError(f"--workers must be at least 1, not {workers}")
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
                silence_logs=40,
            )  # logging.ERROR
            client = Client(cluster)
        else:
            client = _connect(scheduler)
        with client:
            used = len(client.scheduler_info().get("workers", {}))
            futures = {
                client.submit(
                    work, tasks[i], key=f"mp4fba-batch-{i}-{time.time_ns()}", pure=False
                ): i
                for i in pending
            }
            bar = tqdm(total=len(pending), unit="input", disable=not progress, leave=False)
            for future in as_completed(futures):
                index = futures[future]
                outcome = _outcome_of(future, tasks[index])
                outcomes[index] = outcome
                bar.update(1)
                if outcome.status == FAILED and on_failure is not None:
                    bar.clear()
                    on_failure(outcome)
            bar.close()
            return used
    finally:
        if cluster is not None:
            cluster.close()


def _connect(scheduler: str) -> Any:
    """A client of an existing dask.distributed scheduler, or a sentence saying why not."""
    from dask.distributed import Client

    try:
        return Client(scheduler, timeout=10)
    except (OSError, TimeoutError, ValueError) as error:
        raise Mp4fbaError(f"cannot reach the Dask scheduler at {scheduler}: {error}") from None


def _outcome_of(future: Any, task: Task) -> Outcome:
    """The outcome a finished future holds; a worker that died or raised becomes a failure
    of that input alone."""
    try:
        outcome: Outcome = future.result()
        return outcome
    except Exception as error:  # a worker lost or a bug outside the project's errors
        return Outcome(
            task.input, FAILED, (), f"the worker failed: {type(error).__name__}: {error}"
        )


def report_data(job: str, outcomes: Sequence[Outcome], summary: Summary) -> dict[str, Any]:
    """The report as a JSON-ready dict: the job, the summary and one record per input."""
    return {
        "job": job,
        "summary": {
            "total": summary.total,
            "seconds": round(summary.seconds, 3),
            "workers": summary.workers,
            **summary.counts,
        },
        "inputs": [asdict(o) | {"outputs": list(o.outputs)} for o in outcomes],
    }


def write_report(
    path: Path,
    job: str,
    outcomes: Sequence[Outcome],
    summary: Summary,
    thumbnails: Callable[[Outcome], str | None] | None = None,
) -> list[Path]:
    """Write the report as JSON at `path` and as an HTML table beside it (same name, .html);
    returns both paths. `thumbnails` gives an image for an outcome (render's contact sheet)."""
    data = report_data(job, outcomes, summary)
    html_path = path.with_suffix(".html")
    write_text_atomic(path, json.dumps(data, indent=2) + "\n")
    write_text_atomic(html_path, _html_table(job, outcomes, summary, html_path.parent, thumbnails))
    return [path, html_path]


def _html_table(
    job: str,
    outcomes: Sequence[Outcome],
    summary: Summary,
    base: Path,
    thumbnails: Callable[[Outcome], str | None] | None,
) -> str:
    """A self-contained HTML page: the counts, then a row per input with links to its outputs."""
    counts = ", ".join(f"{n} {status}" for status, n in sorted(summary.counts.items()))
    rows = []
    for outcome in outcomes:
        links = " ".join(
            f'<a href="{html.escape(_relative(o, base))}">{html.escape(Path(o).name)}</a>'
            for o in outcome.outputs
            if Path(o).exists()
        )
        image = thumbnails(outcome) if thumbnails is not None else None
        thumb = (
            f'<img src="{html.escape(_relative(image, base))}" width="160" alt="">' if image else ""
        )
        rows.append(
            f'<tr class="{outcome.status}"><td>{html.escape(outcome.input)}</td>'
            f"<td>{outcome.status}</td><td>{outcome.seconds:.2f}</td><td>{links}</td>"
            f"<td>{thumb}</td><td>{html.escape(outcome.message)}</td></tr>"
        )
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>mp4fba batch {html.escape(job)}</title>
<style>body{{font-family:sans-serif}} td{{padding:2px 8px;vertical-align:top}}
tr.failed,tr.problems{{background:#fdd}} tr.skipped{{color:#777}}</style></head><body>
<h1>mp4fba batch {html.escape(job)}</h1>
<p>{summary.total} inputs in {summary.seconds:.1f} s on {summary.workers} workers: {counts}</p>
<table><tr><th>input</th><th>status</th><th>seconds</th><th>outputs</th><th></th>
<th>message</th></tr>
{chr(10).join(rows)}
</table></body></html>
"""


def _relative(target: str, base: Path) -> str:
    """`target` relative to the report's folder, for links that survive moving the folder."""
    return os.path.relpath(target, base)
