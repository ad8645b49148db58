"""The server's CPU work, earliest deadline first, off the event loop.

Two pools do it: worker processes for what needs no session state (espeak-ng synthesis, the
face track, the FBA coder), so that it neither holds the event loop's GIL nor waits behind
another session's Python, and a few threads for what holds a session's state (its AAC
encoder, which runs without the GIL, and the boxes of its segments). Each pool runs at most
`slots` jobs at once; the others wait in a heap ordered by deadline, the loop time by which
their result is needed: the first segment of a text is wanted now, the next segment of a stream
when the stream sent so far would run out at the client. So a text that arrives while fifty
streams are being made does not wait behind segments that are due seconds later.
"""

from __future__ import annotations

import asyncio
import heapq
import itertools
from collections.abc import Callable
from concurrent.futures import Executor
from typing import Any, TypeVar

T = TypeVar("T")
NOW = float("-inf")  # the deadline of work a client is waiting for


class DeadlinePool:
    """An executor whose waiting jobs start in order of their deadlines."""

    def __init__(self, executor: Executor, slots: int) -> None:
        self.executor = executor
        self.free = slots
        self._waiting: list[tuple[float, int, asyncio.Future[None]]] = []
        self._order = itertools.count()

    @property
    def waiting(self) -> int:
        """Jobs waiting for a slot."""
        return sum(1 for _d, _n, gate in self._waiting if not gate.done())

    async def run(self, deadline: float, function: Callable[..., T], *args: Any) -> T:
        """`function(*args)` in the executor, once no job with an earlier deadline waits."""
        loop = asyncio.get_running_loop()
        if self.free > 0 and not self.waiting:
            self.free -= 1
        else:
            gate: asyncio.Future[None] = loop.create_future()
            heapq.heappush(self._waiting, (deadline, next(self._order), gate))
            try:
                await gate
            except asyncio.CancelledError:
                if gate.done() and not gate.cancelled():  # the slot was handed over: pass it on
                    self._release()
                raise
        try:
            return await loop.run_in_executor(self.executor, function, *args)
        finally:
            self._release()

    def _release(self) -> None:
        """Hand the slot to the waiting job with the earliest deadline, or free it."""
        while self._waiting:
            _deadline, _number, gate = heapq.heappop(self._waiting)
            if not gate.done():
                gate.set_result(None)
                return
        self.free += 1
