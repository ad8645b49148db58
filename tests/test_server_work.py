"""The server's work off the event loop: earliest deadline first, worker processes that hold
the sessions' streams, and a worker that dies failing its sessions only."""

from __future__ import annotations

import asyncio
import threading
from concurrent.futures import ThreadPoolExecutor

import pytest

pytest.importorskip("av")

from mp4fba.errors import Mp4fbaError
from mp4fba.server.live import (
    LiveSettings,
    session_init_segment,
    spoken_parts,
    stream_close,
    stream_final,
    stream_idle,
    stream_open,
    stream_speech,
    stream_text,
)
from mp4fba.server.work import NOW, DeadlinePool
from mp4fba.server.workers import WorkerProcess, WorkerStopped
from mp4fba.systems.check import check


def test_a_text_is_spoken_sentence_by_sentence_with_its_bookmarks() -> None:
    assert spoken_parts("<FAP 2 1 40 400>Hello there. How are you? <FAP 2 6 30 300>") == [
        "<FAP 2 1 40 400>Hello there. ",
        "How are you? <FAP 2 6 30 300>",
    ]
    assert spoken_parts("One. <FAP 2 1 40 400>. Two.") == ["One. ", "<FAP 2 1 40 400>. Two."]
    assert spoken_parts("No full stop") == ["No full stop"]


def test_waiting_jobs_start_earliest_deadline_first_and_a_cancelled_one_frees_its_turn() -> None:
    async def scenario() -> tuple[list[str], int]:
        pool = DeadlinePool(ThreadPoolExecutor(1), 1)
        release = threading.Event()
        order: list[str] = []
        busy = asyncio.ensure_future(pool.run(NOW, release.wait, 10))
        await asyncio.sleep(0.05)
        jobs = {
            name: asyncio.ensure_future(pool.run(deadline, order.append, name))
            for name, deadline in (
                ("late", 30.0),
                ("soon", 10.0),
                ("dropped", 5.0),
                ("middle", 20.0),
            )
        }
        await asyncio.sleep(0.05)
        assert pool.waiting == 4 and not order
        jobs["dropped"].cancel()
        release.set()
        await busy
        await asyncio.gather(jobs["late"], jobs["soon"], jobs["middle"])
        pool.executor.shutdown()
        return order, pool.free

    order, free = asyncio.run(scenario())
    assert order == ["soon", "middle", "late"] and free == 1


def test_a_worker_process_holds_streams_and_makes_their_segments() -> None:
    settings = LiveSettings()
    worker = WorkerProcess(settings)
    try:
        worker.ready.result(timeout=120)
        segments = [session_init_segment(settings)]
        for name in ("a", "b"):
            worker.submit(stream_open, name, settings).result(timeout=60)
        segments.append(worker.submit(stream_idle, "a").result(timeout=60)[0])
        other, _ms = worker.submit(stream_idle, "b").result(timeout=60)  # its own numbers
        start, (segment, end, over) = worker.submit(
            stream_text, "a", "Hello <FAP 2 1 40 400>there. How are you?"
        ).result(timeout=60)
        assert start == 500 and end == 500 + 5000 / 30 and not over  # 5 frames first
        segments.append(segment)
        for _ in range(40):
            segment, end, over = worker.submit(stream_speech, "a").result(timeout=60)
            segments.append(segment)
            if over:
                break
        assert over and len(segments) > 4
        segments.append(worker.submit(stream_final, "a").result(timeout=60)[0])
        with pytest.raises(Mp4fbaError, match="nothing to speak"):
            worker.submit(stream_text, "a", "   ").result(timeout=60)  # the job's own error
        worker.submit(stream_close, "a").result(timeout=60)
        with pytest.raises(KeyError):
            worker.submit(stream_idle, "a").result(timeout=60)
    finally:
        worker.shutdown()
    assert not worker.alive
    with pytest.raises(WorkerStopped):
        worker.submit(stream_idle, "b").result(timeout=60)
    assert check(b"".join(segments), "live.mp4") == []
    assert other.startswith(segments[1][:16])  # the same first segment layout, another stream
    assert end > start


def test_a_worker_that_dies_fails_its_sessions_only(caplog) -> None:
    aiohttp = pytest.importorskip("aiohttp")
    from tests.test_server import SENTENCE, Client, no_tracebacks, running

    async def scenario() -> tuple[dict[str, object], dict[str, object]]:
        async with (
            running() as (url, server),
            aiohttp.ClientSession() as http,
            http.ws_connect(f"{url}/session") as ws,
        ):
            client = Client(ws)
            await client.read_until("ready")
            await server.start_workers()
            for pool in server.workers:
                pool.executor.process.kill()
            await client.say(SENTENCE, "lost")
            error = await client.read_until("error")
            await client.read_to_close()
            async with http.ws_connect(f"{url}/session") as again:
                second = Client(again)
                await second.read_until("ready")
                await second.say(SENTENCE, "spoken")
                done = await second.read_until("done")
                await again.send_str('{"type": "bye"}')
                await second.read_to_close()
            return error, done

    error, done = asyncio.run(scenario())
    assert error["code"] == "internal" and "worker" in str(error["message"])
    assert done["id"] == "spoken"
    no_tracebacks(caplog)
