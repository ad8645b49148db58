"""The server's work off the event loop: earliest deadline first, worker processes that keep
espeak-ng started, and a worker that dies failing one text only."""

from __future__ import annotations

import asyncio
import multiprocessing
import threading
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import pytest

pytest.importorskip("av")

from mp4fba.server.live import (
    LiveSettings,
    LiveStream,
    code_face,
    piece_of,
    prepare_speech,
    speech_pieces,
    start_worker,
)
from mp4fba.server.work import NOW, DeadlinePool
from mp4fba.systems.check import check


def test_waiting_jobs_start_earliest_deadline_first_and_a_cancelled_one_frees_its_turn() -> None:
    async def scenario() -> tuple[list[str], int]:
        pool = DeadlinePool(ThreadPoolExecutor(1), 1)
        release = threading.Event()
        order: list[str] = []
        busy = asyncio.ensure_future(pool.run(NOW, release.wait, 10))
        await asyncio.sleep(0.05)
        jobs = {name: asyncio.ensure_future(pool.run(deadline, order.append, name))
                for name, deadline in (("late", 30.0), ("soon", 10.0), ("dropped", 5.0),
                                       ("middle", 20.0))}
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


def test_a_worker_process_speaks_and_codes_the_first_piece_for_its_frame() -> None:
    settings = LiveSettings()
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                             initializer=start_worker, initargs=(settings,)) as pool:
        first = pool.submit(prepare_speech, "Hello <FAP 2 1 40 400>there.", settings, 30)
        second = pool.submit(prepare_speech, "Good to see you.", settings, 0)
        utterance, other = first.result(timeout=120), second.result(timeout=120)
    start, stop = speech_pieces(utterance.frames, settings.fragment_frames)[0]
    assert utterance.coded_from == 30 and utterance.first_piece == code_face(
        piece_of(utterance, start, stop), 30, settings.fap_quant)  # the idle motion of 30..
    assert other.frames > 20 and len(utterance.sentences) == 1
    stream = LiveStream(settings)
    segments = [stream.init_segment, stream.idle_segment(), stream.idle_segment()]
    segments += list(stream.speech_segments(utterance))  # from frame 30: the first piece as made
    segments += list(stream.speech_segments(other))  # from another frame: coded again
    segments.append(stream.final_segment())
    assert check(b"".join(segments), "live.mp4") == []


def test_a_worker_that_dies_fails_that_text_only(caplog) -> None:
    aiohttp = pytest.importorskip("aiohttp")
    from tests.test_server import SENTENCE, Client, no_tracebacks, running

    async def scenario() -> tuple[dict[str, object], dict[str, object]]:
        async with running() as (url, server), aiohttp.ClientSession() as http, \
                http.ws_connect(f"{url}/session") as ws:
            client = Client(ws)
            await client.read_until("ready")
            await server.start_workers()
            for process in list(server.processes.executor._processes.values()):
                process.kill()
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
