"""`mp4fba serve` on loopback: sessions, load, faults and bad input, files, clean stops.

Every test runs a server on 127.0.0.1 (port chosen by the system) with bounded loops and
time-outs, and checks what each client receives and that the log holds no traceback.
"""

from __future__ import annotations

import asyncio
import base64
import contextlib
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import pytest

aiohttp = pytest.importorskip("aiohttp")
pytest.importorskip("av")

from mp4fba.server.app import (  # noqa: E402
    LiveServer,
    ServerConfig,
    ServerLimits,
    bound_port,
    resolve_inside,
)
from mp4fba.systems.boxes import read_boxes  # noqa: E402
from mp4fba.systems.check import check  # noqa: E402
from mp4fba.systems.demux import read_mp4, samples  # noqa: E402
from tests.conftest import REPO  # noqa: E402

SENTENCE = "Hello <FAP 2 1 40 400>there, how are you?"
TIMEOUT = 60.0


@contextlib.asynccontextmanager
async def running(config: ServerConfig | None = None) -> AsyncIterator[tuple[str, LiveServer]]:
    """A server on 127.0.0.1 and a free port, stopped (sessions closed) at the end."""
    config = config or ServerConfig(port=0)
    server = LiveServer(config)
    runner = aiohttp.web.AppRunner(server.app(), access_log=None, handle_signals=False)
    await runner.setup()
    site = aiohttp.web.TCPSite(runner, "127.0.0.1", 0)
    await site.start()
    try:
        yield f"http://127.0.0.1:{bound_port(site, 0)}", server
    finally:
        await runner.cleanup()


class Client:
    """One session as a test sees it: JSON messages and segments, in arrival order."""

    def __init__(self, ws: Any) -> None:
        self.ws = ws
        self.events: list[dict[str, Any]] = []
        self.segments: list[bytes] = []
        self.close_code: int | None = None
        self._taken: set[int] = set()

    async def say(self, text: str, tag: str | None = None) -> None:
        message: dict[str, Any] = {"type": "say", "text": text}
        if tag is not None:
            message["id"] = tag
        await self.ws.send_str(json.dumps(message))

    async def read_until(self, kind: str, limit: float = TIMEOUT) -> dict[str, Any]:
        """The next JSON message of `kind` not taken yet, reading on if need be (segments are
        kept)."""
        for index, event in enumerate(self.events):
            if event["type"] == kind and index not in self._taken:
                self._taken.add(index)
                return event
        deadline = time.monotonic() + limit
        while time.monotonic() < deadline:
            message = await self.ws.receive(timeout=deadline - time.monotonic())
            if message.type == aiohttp.WSMsgType.BINARY:
                self.segments.append(message.data)
            elif message.type == aiohttp.WSMsgType.TEXT:
                event = json.loads(message.data)
                self.events.append(event)
                if event["type"] == kind:
                    self._taken.add(len(self.events) - 1)
                    return event
            else:
                self.close_code = self.ws.close_code
                raise ConnectionError(f"closed ({self.ws.close_code}) before {kind!r}")
        raise TimeoutError(f"no {kind!r} within {limit} s")

    async def read_to_close(self, limit: float = TIMEOUT) -> None:
        with contextlib.suppress(ConnectionError):
            await self.read_until("never", limit)


def sequence_numbers(segments: list[bytes]) -> list[int]:
    numbers = []
    for segment in segments:
        moof = next(b for b in read_boxes(segment) if b.name == "moof")
        numbers.append(int(moof.first("mfhd").fields["sequence_number"]))
    return numbers


def no_tracebacks(caplog: pytest.LogCaptureFixture) -> None:
    for record in caplog.records:
        assert record.exc_info is None and "Traceback" not in record.getMessage(), record


def test_a_session_speaks_and_its_segments_make_a_valid_file(caplog) -> None:
    caplog.set_level(logging.INFO)

    async def scenario() -> tuple[bytes, Client]:
        async with running() as (url, _server), aiohttp.ClientSession() as http:
            init = await (await http.get(f"{url}/init.mp4")).read()
            index = await (await http.get(f"{url}/")).json()
            assert index["init"] == "/init.mp4" and index["tracks"]["aac"] == 3
            async with http.ws_connect(f"{url}/session") as ws:
                client = Client(ws)
                ready = await client.read_until("ready")
                assert ready["fragment_ms"] == 500
                await client.say(SENTENCE, "greeting")
                assert (await client.read_until("queued"))["id"] == "greeting"
                speaking = await client.read_until("speaking")
                done = await client.read_until("done")
                assert done["end_ms"] > speaking["start_ms"] + 1000
                await ws.send_str(json.dumps({"type": "bye"}))
                await client.read_to_close()
            return init, client

    init, client = asyncio.run(scenario())
    numbers = sequence_numbers(client.segments)
    assert numbers == list(range(1, len(numbers) + 1))  # every segment, in order
    assert client.events[-1]["type"] == "bye"
    data = init + b"".join(client.segments)
    assert check(data, "session.mp4") == []  # FBA decodes, TTSI parses, fragments continue
    mp4 = read_mp4(data)
    assert [t.kind for t in mp4.tracks] == ["fba", "tts", "aac"]
    from mp4fba.tts.ttsi import decode_sentence

    sentences = [
        decode_sentence(s.data, mp4.tracks[1].decoder_specific_info)
        for s in samples(mp4, mp4.tracks[1])
    ]
    assert any("how are you?" in s.TTS_Text for s in sentences)
    assert any(s.Silence for s in sentences)  # the rest before the speech
    no_tracebacks(caplog)


def test_many_sessions_at_once_each_get_every_segment_in_order(caplog) -> None:
    caplog.set_level(logging.INFO)
    sessions = 8

    async def one(url: str, http: Any, number: int) -> list[bytes]:
        async with http.ws_connect(f"{url}/session") as ws:
            client = Client(ws)
            await client.read_until("ready")
            await client.say(f"Session {number} says hello. And then goodbye.")
            await client.read_until("done")
            await ws.send_str(json.dumps({"type": "bye"}))
            await client.read_to_close()
            return client.segments

    async def scenario() -> tuple[bytes, list[list[bytes]]]:
        async with running() as (url, _server), aiohttp.ClientSession() as http:
            init = await (await http.get(f"{url}/init.mp4")).read()
            results = await asyncio.wait_for(
                asyncio.gather(*(one(url, http, n) for n in range(sessions))), 240
            )
            return init, results

    init, results = asyncio.run(scenario())
    for segments in results:
        numbers = sequence_numbers(segments)
        assert numbers == list(range(1, len(numbers) + 1))
        assert check(init + b"".join(segments), "s.mp4", streams=False) == []
    no_tracebacks(caplog)


async def _raw_session(port: int, receive_buffer: int | None = None) -> socket.socket:
    """A WebSocket opened by hand (to misbehave below the library), upgrade response read."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    if receive_buffer is not None:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, receive_buffer)
    sock.settimeout(10)
    sock.connect(("127.0.0.1", port))
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall(
        (
            f"GET /session HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
            f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
            "Sec-WebSocket-Version: 13\r\n\r\n"
        ).encode()
    )
    head = b""
    while b"\r\n\r\n" not in head:
        head += await asyncio.to_thread(sock.recv, 1)
    assert head.startswith(b"HTTP/1.1 101"), head
    return sock


def _masked_frame(opcode: int, payload: bytes, fin: bool = True) -> bytes:
    mask = os.urandom(4)
    head = bytes([(0x80 if fin else 0) | opcode])
    head += (
        bytes([0x80 | len(payload)])
        if len(payload) < 126
        else bytes([0x80 | 126]) + len(payload).to_bytes(2, "big")
    )
    return head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload))


def test_faults_of_one_client_do_not_touch_another(caplog) -> None:
    """Disconnect mid-sentence, malformed frames, bad JSON and bookmarks, oversize text."""
    caplog.set_level(logging.INFO)
    config = ServerConfig(port=0, limits=ServerLimits(max_text_chars=200))

    async def scenario() -> tuple[Client, list[int], list[bytes], list[dict[str, Any]]]:
        async with running(config) as (url, server), aiohttp.ClientSession() as http:
            port = int(url.rsplit(":", 1)[1])
            async with http.ws_connect(f"{url}/session") as ws:
                steady = Client(ws)
                await steady.read_until("ready")
                await steady.say("I keep talking while the others misbehave, all the time.")
                # 1. a client that leaves in the middle of a sentence
                async with http.ws_connect(f"{url}/session") as gone:
                    leaver = Client(gone)
                    await leaver.read_until("ready")
                    await leaver.say("This sentence is cut off before it is done, sadly.")
                    await leaver.read_until("speaking")
                # 2. malformed frames: unmasked, reserved opcode, a continuation out of place
                codes, replies = [], []
                for frame in (
                    b"\x81\x05hello",
                    _masked_frame(0x3, b"x"),
                    _masked_frame(0x0, b"x"),
                    _masked_frame(0x1, b"\xff\xfe"),
                ):
                    sock = await _raw_session(port)
                    sock.sendall(frame)
                    data = b""
                    with contextlib.suppress(OSError):
                        while len(data) < 4096:
                            piece = await asyncio.to_thread(sock.recv, 4096)
                            if not piece:
                                break
                            data += piece
                    sock.close()
                    at = data.find(b"\x88\x02")  # the server's close frame
                    codes.append(int.from_bytes(data[at + 2 : at + 4], "big") if at >= 0 else 0)
                    replies.append(data)
                # 3. bad JSON, unknown type, binary, bad bookmarks, oversize text, all answered
                await ws.send_str("{not json")
                await ws.send_str(json.dumps({"type": "dance"}))
                await ws.send_bytes(b"\x00\x01")
                await steady.say("a broken <FAP 2 1> bookmark")
                await steady.say("x" * 201)
                errors = []
                for _ in range(5):
                    errors.append(await steady.read_until("error"))
                await steady.read_until("done")
                await steady.say("Still here.")
                await steady.read_until("done")
                assert len(server.sessions) == 1
                await ws.send_str(json.dumps({"type": "bye"}))
                await steady.read_to_close()
            return steady, codes, replies, errors

    steady, codes, replies, errors = asyncio.run(scenario())
    # an unmasked frame is read as the text it holds (and answered as a bad message); a
    # reserved opcode, a stray continuation and text that is not UTF-8 close with 1002/1007
    assert codes[1:] == [1002, 1002, 1007]
    assert codes[0] == 1002 or b'"bad-message"' in replies[0]
    assert [e["code"] for e in errors] == [
        "bad-message",
        "bad-message",
        "bad-message",
        "bad-text",
        "text-too-long",
    ]
    assert "a FAP bookmark has the form" in errors[3]["message"]
    numbers = sequence_numbers(steady.segments)
    assert numbers == list(range(1, len(numbers) + 1))
    no_tracebacks(caplog)


def test_a_message_over_the_size_limit_closes_that_session_only(caplog) -> None:
    config = ServerConfig(port=0, limits=ServerLimits(max_text_chars=10))

    async def scenario() -> tuple[int | None, int]:
        async with (
            running(config) as (url, server),
            aiohttp.ClientSession() as http,
            http.ws_connect(f"{url}/session") as ws,
            http.ws_connect(f"{url}/session") as other,
        ):
            client, bystander = Client(ws), Client(other)
            await client.read_until("ready")
            await bystander.read_until("ready")
            await ws.send_str(json.dumps({"type": "say", "text": "y" * 200000}))
            await client.read_to_close()
            await bystander.say("Fine.")
            await bystander.read_until("done")
            deadline = time.monotonic() + 20
            while len(server.sessions) > 1 and time.monotonic() < deadline:
                await asyncio.sleep(0.1)
            return ws.close_code, len(server.sessions)

    code, left = asyncio.run(scenario())
    assert code == 1009 and left == 1  # MESSAGE_TOO_BIG to that client; the other goes on
    no_tracebacks(caplog)


def test_a_flood_of_sessions_beyond_the_limit_is_refused_clearly() -> None:
    config = ServerConfig(port=0, limits=ServerLimits(max_sessions=3))

    async def scenario() -> tuple[list[int], list[dict[str, Any]], bool]:
        async with running(config) as (url, _server), aiohttp.ClientSession() as http:
            held = []
            for _ in range(3):
                ws = await http.ws_connect(f"{url}/session")
                await Client(ws).read_until("ready")
                held.append(ws)
            statuses, bodies = [], []
            for _ in range(5):
                try:
                    await http.ws_connect(f"{url}/session")
                    statuses.append(101)
                except aiohttp.WSServerHandshakeError as error:
                    statuses.append(error.status)
                response = await http.get(f"{url}/session")  # the body says why
                bodies.append(await response.json())
            first = Client(held[0])
            await first.say("Still served.")
            await first.read_until("done")
            for ws in held:
                await ws.close()
            return statuses, bodies, True

    statuses, bodies, served = asyncio.run(scenario())
    assert statuses == [503] * 5 and served
    assert bodies[0]["error"] == "too-many-sessions" and "at most 3" in bodies[0]["message"]


def test_a_slow_reader_is_served_and_a_stalled_one_dropped(caplog) -> None:
    caplog.set_level(logging.INFO)
    config = ServerConfig(port=0, limits=ServerLimits(send_timeout_s=2.0, heartbeat_s=6.0))

    async def scenario() -> tuple[bool, list[bytes], list[bytes]]:
        async with running(config) as (url, server), aiohttp.ClientSession() as http:
            port = int(url.rsplit(":", 1)[1])
            stalled = await _raw_session(port, receive_buffer=2048)  # never reads
            stalled.sendall(
                _masked_frame(
                    0x1, json.dumps({"type": "say", "text": "Nobody listens to this."}).encode()
                )
            )
            async with (
                http.ws_connect(f"{url}/session") as fast_ws,
                http.ws_connect(f"{url}/session") as slow_ws,
            ):
                fast, slow = Client(fast_ws), Client(slow_ws)
                await fast.read_until("ready")
                await slow.read_until("ready")
                await slow.say("I read slowly, one message at a time.")

                finished = asyncio.Event()

                async def read_slowly() -> None:  # until its text is done and the test ends
                    while not (finished.is_set() and any(e["type"] == "done" for e in slow.events)):
                        await asyncio.sleep(0.1)
                        message = await slow_ws.receive(timeout=TIMEOUT)
                        if message.type == aiohttp.WSMsgType.BINARY:
                            slow.segments.append(message.data)
                        elif message.type == aiohttp.WSMsgType.TEXT:
                            slow.events.append(json.loads(message.data))

                reader = asyncio.create_task(read_slowly())
                await fast.say("I read everything at once.")
                await fast.read_until("done")
                deadline = time.monotonic() + 60
                while len(server.sessions) > 2 and time.monotonic() < deadline:
                    with contextlib.suppress(TimeoutError):
                        await fast.read_until("never", 0.5)
                dropped = len(server.sessions) == 2
                finished.set()
                await asyncio.wait_for(reader, TIMEOUT)
                await fast.say("And I am still here.")
                await fast.read_until("done")
            stalled.close()
            return dropped, fast.segments, slow.segments

    dropped, fast, slow = asyncio.run(scenario())
    assert dropped
    for segments in (fast, slow):
        numbers = sequence_numbers(segments)
        assert numbers == list(range(1, len(numbers) + 1)) and len(numbers) > 4
    no_tracebacks(caplog)


@pytest.fixture
def media_folder(tmp_path: Path) -> Path:
    root = tmp_path / "media"
    (root / "sub").mkdir(parents=True)
    (root / "a.mp4").write_bytes(bytes(range(256)) * 4)
    (root / "sub" / "b.m4s").write_bytes(b"segment")
    (root / ".hidden.mp4").write_bytes(b"no")
    (root / "notes.txt").write_text("not media")
    (tmp_path / "secret.mp4").write_bytes(b"outside")
    (root / "link.mp4").symlink_to(tmp_path / "secret.mp4")
    (root / "inside.mp4").symlink_to(root / "a.mp4")
    return root


def test_resolve_inside_never_leaves_the_folder(media_folder: Path) -> None:
    assert resolve_inside(media_folder, "a.mp4") == (media_folder / "a.mp4").resolve()
    assert resolve_inside(media_folder, "sub/b.m4s") is not None
    assert resolve_inside(media_folder, "inside.mp4") is not None  # a link that stays inside
    for bad in (
        "../secret.mp4",
        "sub/../../secret.mp4",
        "/etc/passwd",
        str(media_folder / "a.mp4"),
        "link.mp4",
        ".hidden.mp4",
        "notes.txt",
        "sub",
        "",
        "a.mp4\0",
        "sub\\..\\..\\secret.mp4",
        "missing.mp4",
        "sub/../../media/a.mp4",
    ):
        assert resolve_inside(media_folder, bad) is None, bad


def test_files_are_served_with_ranges_and_never_from_outside(media_folder: Path) -> None:
    config = ServerConfig(port=0, files=media_folder)

    async def scenario() -> dict[str, Any]:
        found: dict[str, Any] = {}
        async with running(config) as (url, _server), aiohttp.ClientSession() as http:
            listing = await (await http.get(f"{url}/files/")).json()
            found["list"] = listing["files"]
            response = await http.get(f"{url}/files/a.mp4", headers={"Range": "bytes=10-19"})
            found["range"] = (
                response.status,
                await response.read(),
                response.headers.get("Content-Range"),
            )
            found["type"] = response.headers["Content-Type"]
            found["whole"] = len(await (await http.get(f"{url}/files/a.mp4")).read())
            statuses = []
            for path in (
                "../secret.mp4",
                "%2e%2e/secret.mp4",
                "sub/%2e%2e/%2e%2e/secret.mp4",
                "link.mp4",
                "%2Fetc%2Fpasswd",
                ".hidden.mp4",
                "notes.txt",
            ):
                response = await http.get(f"{url}/files/{path}")
                body = await response.read()
                assert b"outside" not in body
                statuses.append(response.status)
            found["statuses"] = statuses
        return found

    found = asyncio.run(scenario())
    assert found["list"] == ["a.mp4", "inside.mp4", "sub/b.m4s"]
    assert found["range"] == (206, bytes(range(10, 20)), "bytes 10-19/1024")
    assert found["type"] == "video/mp4" and found["whole"] == 1024
    assert all(status == 404 for status in found["statuses"]), found["statuses"]


@pytest.mark.parametrize("stop", [signal.SIGTERM, signal.SIGINT])
def test_the_server_stops_cleanly_on_a_signal(stop: signal.Signals, tmp_path: Path) -> None:
    process = subprocess.Popen(
        [sys.executable, "-m", "mp4fba", "serve", "--port", "0"],
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        url = ""
        deadline = time.monotonic() + 120
        assert process.stderr is not None
        while time.monotonic() < deadline and not url:
            line = process.stderr.readline()
            if "listening on" in line:
                url = line.split("listening on ")[1].split(" ")[0].rstrip("/")
        assert url, "the server did not start"

        async def scenario() -> Client:
            async with aiohttp.ClientSession() as http, http.ws_connect(f"{url}/session") as ws:
                client = Client(ws)
                await client.read_until("ready")
                await client.say("Goodbye to you.")
                await client.read_until("speaking")
                process.send_signal(stop)
                await client.read_to_close(30)
                return client

        client = asyncio.run(scenario())
        assert process.wait(timeout=30) == 0
        log = process.stderr.read()
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert client.events[-1] == {"type": "bye", "reason": "server stopping"}
    assert "Traceback" not in log and "stopped; 1 session(s) closed" in log


def test_serve_refuses_bad_options_before_it_starts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from mp4fba.cli import main

    assert main(["serve", "--fragment", "510"]) != 0
    assert "1..300 frames of 30 fps" in capsys.readouterr().err
    assert main(["serve", "--files", str(tmp_path / "missing")]) != 0
    assert "not a folder" in capsys.readouterr().err
    assert main(["serve", "--port", "70000"]) != 0
    assert "not a TCP port" in capsys.readouterr().err
    assert main(["serve", "--workers", "0"]) != 0
    assert "--workers 1..64" in capsys.readouterr().err


def test_a_long_text_is_sent_in_step_with_the_clock_once_ahead() -> None:
    from mp4fba.server.app import SPEECH_LEAD_S

    async def scenario() -> tuple[float, float]:
        async with (
            running() as (url, _server),
            aiohttp.ClientSession() as http,
            http.ws_connect(f"{url}/session") as ws,
        ):
            client = Client(ws)
            await client.read_until("ready")
            opened = time.monotonic()
            await client.say(
                "This text is long enough to run well ahead of the clock, so the "
                "server has to wait before it sends the rest of it to me."
            )
            await client.read_until("done")
            wall = time.monotonic() - opened
            media = client.events[-1]["end_ms"] / 1000
            await ws.send_str(json.dumps({"type": "bye"}))
            await client.read_to_close()
            return wall, media

    wall, media = asyncio.run(scenario())
    assert media > SPEECH_LEAD_S + 3
    assert wall >= media - SPEECH_LEAD_S - 0.6  # never more than the lead (plus a segment) ahead
