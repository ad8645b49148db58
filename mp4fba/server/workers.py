"""Worker processes that hold the live streams of their sessions.

A session's stream has state (its AAC encoder, its frame and sequence numbers, the text being
spoken), so every job of a session goes to the one worker that holds it; the server gives a
new session to the worker with the fewest. A worker runs one job at a time, in the order
sent; the server decides that order (`mp4fba.server.work.DeadlinePool`, one slot a worker).
Each worker is a fresh interpreter (spawned, not forked from the server with its threads and
sockets) that starts espeak-ng and the coders once (`mp4fba.server.live.start_worker`).

`WorkerProcess` is a `concurrent.futures.Executor`, so the event loop awaits its jobs with
`run_in_executor`; a reader thread turns the worker's answers into the jobs' results. A worker
that dies fails its waiting jobs with `WorkerStopped`.
"""

from __future__ import annotations

import contextlib
import itertools
import multiprocessing
import threading
from collections.abc import Callable
from concurrent.futures import Executor, Future
from multiprocessing.connection import Connection
from typing import Any

from mp4fba.server.live import LiveSettings, start_worker

STOP_TIMEOUT_S = 10.0


class WorkerStopped(Exception):
    """The worker process ended (or was stopped) before it answered."""


def _serve_jobs(connection: Connection, settings: LiveSettings) -> None:
    """The worker process: warm up, then run each job sent until told to stop."""
    start_worker(settings)
    connection.send(("ready", True, None))
    while True:
        try:
            message = connection.recv()
        except (EOFError, OSError):
            return
        if message is None:
            return
        number, function, args = message
        try:
            answer = (number, True, function(*args))
        except Exception as error:  # the job's failure goes back to the job
            answer = (number, False, error)
        try:
            connection.send(answer)
        except Exception as error:  # an answer that cannot be pickled
            connection.send((number, False, RuntimeError(f"{type(error).__name__}: {error}")))


class WorkerProcess(Executor):
    """One worker process; `submit(function, *args)` runs `function(*args)` there (the
    function must be importable by name, its arguments and result picklable)."""

    def __init__(self, settings: LiveSettings) -> None:
        context = multiprocessing.get_context("spawn")
        self._connection, child = context.Pipe()
        self.process = context.Process(
            target=_serve_jobs, args=(child, settings), name="mp4fba-worker", daemon=True
        )
        self.process.start()
        child.close()
        self.sessions = 0
        self.ready: Future[None] = Future()
        self._jobs: dict[int, Future[Any]] = {}
        self._numbers = itertools.count(1)
        self._lock = threading.Lock()
        self._stopped = False
        self._reader = threading.Thread(
            target=self._read_answers, name="mp4fba-worker-reader", daemon=True
        )
        self._reader.start()

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        """Send one job (keyword arguments are not taken)."""
        if kwargs:
            raise TypeError("a worker job takes positional arguments only")
        future: Future[Any] = Future()
        with self._lock:
            if self._stopped:
                future.set_exception(WorkerStopped("the worker process has stopped"))
                return future
            number = next(self._numbers)
            self._jobs[number] = future
            try:
                self._connection.send((number, fn, args))
            except (OSError, ValueError) as error:
                self._jobs.pop(number, None)
                future.set_exception(WorkerStopped(f"the worker process has stopped ({error})"))
        return future

    def _read_answers(self) -> None:
        while True:
            try:
                number, ok, value = self._connection.recv()
            except (EOFError, OSError):
                break
            if number == "ready":
                self.ready.set_result(None)
                continue
            with self._lock:
                future = self._jobs.pop(number, None)
            if future is not None and not future.cancelled():
                if ok:
                    future.set_result(value)
                else:
                    future.set_exception(value)
        self._fail_all()

    def _fail_all(self) -> None:
        with self._lock:
            self._stopped = True
            jobs, self._jobs = self._jobs, {}
        if not self.ready.done():
            self.ready.set_exception(WorkerStopped("the worker process did not start"))
        for future in jobs.values():
            if not future.done():
                future.set_exception(WorkerStopped("the worker process stopped"))

    @property
    def alive(self) -> bool:
        """Whether the worker still takes jobs."""
        return not self._stopped and self.process.is_alive()

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Ask the worker to stop after its job; kill it if it does not within the time-out."""
        with self._lock:
            if not self._stopped:
                with contextlib.suppress(OSError, ValueError):
                    self._connection.send(None)
        if wait:
            self.process.join(STOP_TIMEOUT_S)
        if self.process.is_alive():
            self.process.kill()
            self.process.join(STOP_TIMEOUT_S)
        self._connection.close()
        self._fail_all()
