"""`mp4fba batch JOB INPUT... -o DIR [options]`: one command over many inputs, on Dask."""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from mp4fba.cli._common import add_command
from mp4fba.errors import Mp4fbaError

if TYPE_CHECKING:
    from mp4fba import batch

DESCRIPTION = """\
Runs one of the commands below over many inputs, one output per input in -o DIR, named after
the input (inputs under one folder keep their sub-folders). The job's own options follow the
inputs and are given to every run of it, for example

    mp4fba batch encode takes/ -o out/ --fap-quant 4 --report out/report.json

INPUT is a directory (searched recursively for the job's input kinds), a glob pattern in
quotes ('takes/**/*.bvh'), a list file (@list.txt, one path a line) or a file.

Jobs and what each makes of one input:
  encode   .fap/.bap/.bvh/.csv -> .fba      bvh      .bvh -> .bap
  mux      .fba -> .mp4 (--fba IN; --scene, --tts as the job's options)
  render   .mp4 -> .mp4 video and a .sheet.png contact sheet (a thumbnail in the report)
  check    .xmt/.fba/.ttsi/.mp4/.bifs -> nothing (its findings go into the report)
  export   .xmt/.bifs/.mp4 -> .glb (where the export command is installed)

It runs on Dask: a local cluster of --workers processes (default 2), or the workers of an
existing dask.distributed scheduler (--scheduler tcp://HOST:PORT; they must see the same
paths). A second run skips inputs whose outputs exist and are newer than the input (--force
redoes them). Each input's failure is its own: the project's sentence is printed and
recorded, and the rest goes on. The report (--report R.json, default DIR/report.json) has one
record per input and a summary, and R.html beside it a table with links to the outputs.
Exit status 0 when every input is done or skipped, 1 when any failed (or a check found
problems), 2 for a usage error. Needs the [batch] extra (dask[distributed])."""


@dataclass(frozen=True)
class Job:
    """How a batch job turns one input into the arguments of its command."""

    suffixes: tuple[str, ...]
    output_suffix: str | None
    arguments: Callable[[str, list[str]], list[str]]  # (input, outputs) -> the command's argv
    extra_outputs: tuple[str, ...] = ()  # suffixes of further outputs beside the main one


JOBS: dict[str, Job] = {
    "encode": Job((".fap", ".bap", ".bvh", ".csv"), ".fba", lambda i, o: [i, "-o", o[0]]),
    "bvh": Job((".bvh",), ".bap", lambda i, o: [i, "-o", o[0]]),
    "mux": Job((".fba",), ".mp4", lambda i, o: ["--fba", i, "-o", o[0]]),
    "render": Job(
        (".mp4",),
        ".mp4",
        lambda i, o: [i, "-o", o[0], "--sheet", o[1]],
        extra_outputs=(".sheet.png",),
    ),
    "check": Job((".xmt", ".fba", ".ttsi", ".mp4", ".bifs"), None, lambda i, o: [i]),
    "export": Job((".xmt", ".bifs", ".mp4"), ".glb", lambda i, o: [i, "-o", o[0]]),
}

# options of batch itself, and how many values each takes; everything else is the job's
BATCH_OPTIONS = {
    "-o": 1,
    "--output": 1,
    "--workers": 1,
    "--scheduler": 1,
    "--report": 1,
    "--force": 0,
    "--no-progress": 0,
}


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add `mp4fba batch`."""
    parser = add_command(subparsers, "batch", "run a command over many inputs on Dask", DESCRIPTION)
    parser.add_argument("job", choices=sorted(JOBS), help="the command to run on each input")
    parser.add_argument(
        "rest",
        nargs=argparse.REMAINDER,
        metavar="INPUT... [OPTIONS]",
        help="inputs, then -o DIR, --workers N, --scheduler ADDR, --report R,"
        " --force, --no-progress, and the job's own options",
    )
    parser.set_defaults(func=run)


@dataclass
class BatchArguments:
    """The command line of one batch, split into its inputs, its own options and the job's."""

    inputs: list[str]
    job_options: list[str]
    output: str | None = None
    workers: int = 2
    scheduler: str | None = None
    report: str | None = None
    force: bool = False
    progress: bool = True


def job_parser(job: str) -> argparse.ArgumentParser:
    """The job's own argument parser, as `mp4fba JOB` builds it."""
    import importlib

    try:
        module = importlib.import_module(f"mp4fba.cli.{job}")
    except ImportError:
        raise Mp4fbaError(f"the {job} command is not part of this installation") from None
    holder = argparse.ArgumentParser(prog="mp4fba")
    subparsers = holder.add_subparsers()
    module.register(subparsers)
    parser: argparse.ArgumentParser = subparsers.choices[job]
    return parser


def split_arguments(job: str, rest: list[str]) -> BatchArguments:
    """Tell the inputs, batch's own options and the job's options apart: an option the job's
    parser knows takes as many values as it says there; anything else that is not an option
    is an input."""
    parser = job_parser(job)
    own: dict[str, str | None] = {}
    inputs: list[str] = []
    job_options: list[str] = []
    tokens = list(rest)
    while tokens:
        token = tokens.pop(0)
        name, has_value, inline = token.partition("=")
        if name in BATCH_OPTIONS:
            if BATCH_OPTIONS[name] and not has_value:
                if not tokens:
                    raise Mp4fbaError(f"{name} needs a value")
                inline = tokens.pop(0)
            own[name.lstrip("-")] = inline if BATCH_OPTIONS[name] else None
        elif token.startswith("-") and len(token) > 1:
            job_options.append(token)
            action = parser._option_string_actions.get(name)
            if action is None:
                raise Mp4fbaError(f"the {job} command has no option {name}")
            if not has_value:
                job_options.extend(_option_values(action, tokens))
        else:
            inputs.append(token)
    if not inputs:
        raise Mp4fbaError("name at least one input (a directory, a glob, @list.txt or a file)")
    workers = own.get("workers") or "2"
    if not workers.isdigit() or int(workers) < 1:
        raise Mp4fbaError(f"--workers takes a whole number of at least 1, not '{workers}'")
    return BatchArguments(
        inputs,
        job_options,
        own.get("o") or own.get("output"),
        int(workers),
        own.get("scheduler"),
        own.get("report"),
        "force" in own,
        "no-progress" not in own,
    )


def _option_values(action: argparse.Action, tokens: list[str]) -> list[str]:
    """Take from `tokens` the values an option of the job's parser consumes."""
    nargs = action.nargs
    if action.nargs == 0 or isinstance(
        action, argparse._StoreConstAction | argparse._CountAction | argparse._StoreTrueAction
    ):
        return []
    if nargs is None:
        count = 1
    elif isinstance(nargs, int):
        count = nargs
    elif nargs == "?":
        count = 1 if tokens and not tokens[0].startswith("-") else 0
    else:  # "*" or "+": up to the next option
        count = next((i for i, t in enumerate(tokens) if t.startswith("-")), len(tokens))
    taken, tokens[:count] = tokens[:count], []
    return taken


def run(args: argparse.Namespace) -> int:
    """Plan the tasks, run them on Dask, print failures and a summary, write the report."""
    from mp4fba import batch

    job = JOBS[args.job]
    options = split_arguments(args.job, list(args.rest))
    if job.output_suffix is not None and options.output is None:
        raise Mp4fbaError(f"batch {args.job} needs -o DIR for its outputs")
    out_dir = Path(options.output) if options.output else None
    if out_dir is not None and out_dir.exists() and not out_dir.is_dir():
        raise Mp4fbaError(
            "-o names a file; batch writes its outputs into a directory", file=str(out_dir)
        )
    inputs = batch.collect_inputs(options.inputs, job.suffixes)
    tasks = plan_tasks(args.job, inputs, out_dir, options.job_options)
    _validate_job_options(args.job, tasks[0])

    def print_failure(outcome: batch.Outcome) -> None:
        print(_failure_line(outcome), file=sys.stderr)

    outcomes, summary = batch.run(
        tasks,
        run_task,
        workers=options.workers,
        scheduler=options.scheduler,
        force=options.force,
        progress=options.progress and sys.stderr.isatty(),
        on_failure=print_failure,
    )
    for outcome in outcomes:
        if outcome.status == batch.PROBLEMS:
            print(_failure_line(outcome), file=sys.stderr)
    report = options.report or (str(out_dir / "report.json") if out_dir else None)
    if report is not None:
        batch.write_report(Path(report), args.job, outcomes, summary, _thumbnail)
    counts = ", ".join(f"{n} {status}" for status, n in sorted(summary.counts.items()))
    where = f"; report {report}" if report else ""
    print(
        f"batch {args.job}: {summary.total} inputs in {summary.seconds:.1f} s on "
        f"{summary.workers} workers: {counts}{where}"
    )
    return 0 if summary.ok else 1


def _failure_line(outcome: batch.Outcome) -> str:
    """One line for an input that failed: the command's sentence, led by the input's path
    unless the sentence names it already."""
    if outcome.message.startswith(outcome.input):
        return outcome.message
    return f"{outcome.input}: {outcome.message}"


def plan_tasks(
    job_name: str, inputs: list[batch.Input], out_dir: Path | None, job_options: list[str]
) -> list[batch.Task]:
    """One task per input: its outputs in `out_dir` and the job's argv for it."""
    from mp4fba import batch

    job = JOBS[job_name]
    if job.output_suffix is None or out_dir is None:
        outputs: list[list[str]] = [[] for _ in inputs]
    else:
        mains = batch.output_names(inputs, out_dir, job.output_suffix)
        outputs = [[str(m)] + [str(m.with_suffix(s)) for s in job.extra_outputs] for m in mains]
    return [
        batch.Task(
            str(item.path),
            tuple(outs),
            (job_name, *job.arguments(str(item.path), outs), *job_options),
        )
        for item, outs in zip(inputs, outputs)
    ]


def _validate_job_options(job_name: str, task: batch.Task) -> None:
    """Parse one task's argv with the job's parser here, so that a usage error shows once,
    before any worker starts (argparse prints it and exits with status 2)."""
    job_parser(job_name).parse_args(list(task.argv[1:]))


def run_task(task: batch.Task) -> batch.Outcome:
    """Do one task in a worker: run the job's command in this process, its output captured.
    Exit status 0 is done; a check's status 1 without an error is problems; anything else
    failed, with the command's own sentence as the message."""
    from mp4fba import batch
    from mp4fba.cli import main

    stdout, stderr = io.StringIO(), io.StringIO()
    started = time.perf_counter()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        try:
            code = main(list(task.argv))
        except SystemExit as stop:  # a usage error inside the job's parser
            code = stop.code if isinstance(stop.code, int) else 2
        except Exception as error:  # a bug: recorded for this input, the batch goes on
            print(
                f"mp4fba {task.argv[0]}: internal error: {type(error).__name__}: {error}",
                file=sys.stderr,
            )
            code = 70
    seconds = time.perf_counter() - started
    log = stdout.getvalue() + stderr.getvalue()
    errors = [
        line
        for line in stderr.getvalue().splitlines()
        if ": error: " in line or "internal error" in line
    ]
    if code == 0:
        status, message = batch.DONE, ""
    elif task.argv[0] == "check" and code == 1 and not errors:
        lines = stdout.getvalue().strip().splitlines()
        status, message = batch.PROBLEMS, lines[-1] if lines else "problems found"
    else:
        status = batch.FAILED
        message = (
            errors[-1].split(": error: ", 1)[-1]
            if errors
            else (log.strip().splitlines() or [f"exit status {code}"])[-1]
        )
    outputs = tuple(o for o in task.outputs if os.path.exists(o))
    return batch.Outcome(
        task.input, status, outputs, message, seconds, log[-4000:], f"pid {os.getpid()}"
    )


def _thumbnail(outcome: batch.Outcome) -> str | None:
    """The contact sheet a render left beside its video, as the report's thumbnail."""
    sheets = [o for o in outcome.outputs if o.endswith(".sheet.png")]
    return sheets[0] if sheets else None
