"""`mp4fba serve`: the live avatar over HTTP and WebSocket (aiohttp), and MP4 files on demand.

Routes (docs/serve.md is the protocol):
  GET /            what the server offers, as JSON
  GET /init.mp4    the init segment every live session's segments follow
  GET /session     WebSocket: one live session (JSON text messages both ways, media segments
                   as binary messages from the server)
  GET /files/      the MP4 files of --files DIR (JSON); GET /files/PATH one of them, with ranges

Each session runs one producer task: it speaks the texts the client sends, one after the other,
and between them keeps the avatar at rest, one fragment ahead of the wall clock. The slow work
runs off the event loop, in worker processes that hold the sessions' streams
(`mp4fba.server.workers`: espeak-ng, the face track, the FBA and AAC coders, the boxes), each
worker's jobs earliest deadline first (`mp4fba.server.work`), so the event loop only moves
messages. Every failure that belongs to one client ends as a JSON
error to that client (and at most one line in the log), never as a traceback, and never
touches another session.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import json
import logging
import signal
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any, TypeVar

from aiohttp import WSCloseCode, WSMsgType, web

from mp4fba.errors import Mp4fbaError
from mp4fba.server.live import (
    LiveSettings,
    check_text,
    session_init_segment,
    stream_close,
    stream_final,
    stream_idle,
    stream_open,
    stream_speech,
    stream_text,
)
from mp4fba.server.player import PlayerRoutes
from mp4fba.server.work import NOW, DeadlinePool
from mp4fba.server.workers import WorkerProcess, WorkerStopped

LOG = logging.getLogger("mp4fba.serve")
MEDIA_TYPES = {
    ".mp4": "video/mp4",
    ".m4s": "video/iso.segment",
    ".m4a": "audio/mp4",
    ".m4v": "video/mp4",
}
PROTOCOL = "mp4fba-live-1"
STOP_TIMEOUT_S = 10.0  # a session asked to stop has this long to send its last segment
IDLE_LEAD_S = 0.2  # at rest, the next segment is made when the stream is this far ahead
SPEECH_LEAD_S = 1.0  # a text is sent as fast as it is made until it is this far ahead
T = TypeVar("T")


@dataclass(frozen=True)
class ServerLimits:
    """What one server allows."""

    max_sessions: int = 64
    max_text_chars: int = 2000
    max_queued_texts: int = 4
    send_timeout_s: float = 10.0  # a client that takes no segment for this long is dropped
    heartbeat_s: float = 30.0  # ping this often; no pong within half of it: dropped
    workers: int = 2  # threads for the HTTP routes' file work
    processes: int = 2  # worker processes that make the sessions' streams

    @property
    def max_message_bytes(self) -> int:
        """The largest WebSocket message read (a text at the limit, in UTF-8, plus JSON)."""
        return 4 * self.max_text_chars + 65536


@dataclass
class ServerConfig:
    """Everything `mp4fba serve` was told."""

    host: str = "127.0.0.1"
    port: int = 8080
    files: Path | None = None
    live: LiveSettings = field(default_factory=LiveSettings)
    limits: ServerLimits = field(default_factory=ServerLimits)


class ClientError(Exception):
    """A request of one client that cannot be met: a code for programs, a sentence for people."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code
        self.message = message


# --- files ------------------------------------------------------------------------------------


def resolve_inside(root: Path, relative: str) -> Path | None:
    """The regular MP4 file `relative` names inside `root`, or None: never a path outside it
    (no '..', no absolute path, no symlink that leads out), never a hidden or other file."""
    if not relative or "\0" in relative or "\\" in relative or relative.startswith("/"):
        return None
    parts = PurePosixPath(relative).parts
    if any(part in ("..", ".") or part.startswith(".") for part in parts):
        return None
    try:
        base = root.resolve(strict=True)
        target = base.joinpath(*parts).resolve(strict=True)
    except (OSError, RuntimeError):
        return None
    if not target.is_relative_to(base) or not target.is_file():
        return None
    return target if target.suffix.lower() in MEDIA_TYPES else None


def list_files(root: Path, limit: int = 1000) -> list[str]:
    """The MP4 files under `root` that `resolve_inside` serves (at most `limit`)."""
    found = []
    for path in sorted(root.rglob("*")):
        relative = path.relative_to(root).as_posix()
        if resolve_inside(root, relative) is not None:
            found.append(relative)
            if len(found) >= limit:
                break
    return found


# --- one session ------------------------------------------------------------------------------


class Session:
    """One WebSocket client: its stream, its queue of texts and its producer task."""

    def __init__(
        self,
        number: int,
        ws: web.WebSocketResponse,
        server: LiveServer,
        transport: asyncio.Transport | None = None,
    ) -> None:
        self.id = f"s{number}"
        self.ws = ws
        self.transport = transport
        self.server = server
        self.worker = server.assign_worker()
        self.time_ms = 0.0  # the media time of the segments sent so far
        self.texts: asyncio.Queue[tuple[str, str]] = asyncio.Queue(
            server.config.limits.max_queued_texts
        )
        self.task: asyncio.Task[None] | None = None
        self.closing = False
        self.stop_reason = "bye"
        self.close_code: int = WSCloseCode.OK
        self.wake = asyncio.Event()
        self.started = asyncio.get_running_loop().time()
        self.segments_sent = 0
        self._text_numbers = itertools.count(1)

    async def send_json(self, message: dict[str, Any]) -> None:
        """One JSON text message (nothing when the socket is already closing)."""
        if not self.ws.closed:
            await asyncio.wait_for(
                self.ws.send_str(json.dumps(message)), self.server.config.limits.send_timeout_s
            )

    async def send_error(self, code: str, message: str) -> None:
        """A JSON error that the client can show; the session goes on."""
        await self.send_json({"type": "error", "code": code, "message": message})

    async def send_segment(self, segment: bytes) -> None:
        """One media segment; a client that does not take it in time is dropped."""
        if self.ws.closed:
            raise ConnectionResetError("the client has gone")
        try:
            await asyncio.wait_for(
                self.ws.send_bytes(segment), self.server.config.limits.send_timeout_s
            )
        except TimeoutError:
            raise ClientError(
                "slow-reader",
                f"the client took no segment for {self.server.config.limits.send_timeout_s:g} s",
            ) from None
        self.segments_sent += 1

    # the client's messages

    def accept_text(self, message: Any) -> tuple[str, str]:
        """A 'say' message checked: (id, text); raises ClientError."""
        text = message.get("text")
        if not isinstance(text, str):
            raise ClientError("bad-message", "a 'say' message needs a 'text' string")
        limit = self.server.config.limits.max_text_chars
        if len(text) > limit:
            raise ClientError(
                "text-too-long",
                f"the text has {len(text)} characters; this "
                f"server takes at most {limit} in one message",
            )
        try:
            check_text(text)
        except Mp4fbaError as error:
            raise ClientError("bad-text", str(error)) from None
        tag = message.get("id")
        return (str(tag)[:64] if tag is not None else str(next(self._text_numbers))), text

    async def handle(self, raw: str) -> None:
        """One text message from the client."""
        try:
            message = json.loads(raw)
        except (ValueError, RecursionError):
            raise ClientError("bad-message", "a message must be one JSON object") from None
        if not isinstance(message, dict):
            raise ClientError("bad-message", "a message must be one JSON object")
        kind = message.get("type")
        if kind == "say":
            entry = self.accept_text(message)
            try:
                self.texts.put_nowait(entry)
            except asyncio.QueueFull:
                raise ClientError(
                    "busy",
                    f"{self.texts.maxsize} texts are already waiting; "
                    "send the next when one is done",
                ) from None
            self.wake.set()
            await self.send_json({"type": "queued", "id": entry[0]})
        elif kind == "bye":
            self.request_stop("bye")
        else:
            raise ClientError("bad-message", f"unknown message type {kind!r} (say, bye)")

    # the producer

    def request_stop(self, reason: str, code: int = WSCloseCode.OK) -> None:
        """Ask the producer to end the stream after the segment it is making."""
        if not self.closing:
            self.closing, self.stop_reason, self.close_code = True, reason, code
        self.wake.set()

    async def produce(self) -> None:
        """Speak each queued text; between texts keep the avatar at rest, just ahead of the
        wall clock. On a stop request: one last segment (FBA end code), 'bye', close."""
        await self.make(NOW, stream_open, self.id, self.server.config.live)
        while not self.closing:
            if not self.texts.empty():
                await self.speak(*self.texts.get_nowait())
                continue
            if await self.wait_while_ahead(IDLE_LEAD_S):
                continue
            await self.send_made(await self.make(self.due(), stream_idle, self.id))
        await self.send_made(await self.make(NOW, stream_final, self.id))
        await self.send_json({"type": "bye", "reason": self.stop_reason})
        await self.ws.close(code=self.close_code, message=self.stop_reason.encode()[:120])

    async def make(self, deadline: float, function: Callable[..., T], *args: Any) -> T:
        """`function(*args)` in the worker that holds this session's stream, by `deadline`."""
        return await self.server.in_worker(self.worker, deadline, function, *args)

    async def send_made(self, made: tuple[bytes, float]) -> None:
        """A segment the worker made, and the media time after it."""
        segment, self.time_ms = made
        await self.send_segment(segment)

    def due(self) -> float:
        """The loop time at which the stream sent so far runs out at the client: the deadline
        of its next segment."""
        return self.started + self.time_ms / 1000

    def ahead_s(self) -> float:
        """How far the stream sent so far runs ahead of the wall clock, in seconds."""
        return self.time_ms / 1000 - (asyncio.get_running_loop().time() - self.started)

    async def wait_while_ahead(self, lead: float) -> bool:
        """Wait (for a text, a stop, or the clock) while the stream is more than `lead` s
        ahead; True if it waited."""
        ahead = self.ahead_s()
        if ahead <= lead:
            return False
        self.wake.clear()
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(self.wake.wait(), ahead - lead)
        return True

    async def speak(self, tag: str, text: str) -> None:
        """The segments of one text, sent as they are made (cut short by a stop request): the
        first sentence's synthesis and the first segment now, the others when the stream
        needs them."""
        try:
            start_ms, (segment, self.time_ms, over) = await self.make(
                NOW, stream_text, self.id, text
            )
        except Mp4fbaError as error:
            await self.send_error("bad-text", str(error))
            return
        await self.send_json({"type": "speaking", "id": tag, "start_ms": start_ms})
        await self.send_segment(segment)
        while not over:
            while not self.closing and await self.wait_while_ahead(SPEECH_LEAD_S):
                pass
            if self.closing:
                return
            segment, self.time_ms, over = await self.make(self.due(), stream_speech, self.id)
            await self.send_segment(segment)
        await self.send_json({"type": "done", "id": tag, "end_ms": self.time_ms})

    async def close_now(self, code: int, reason: str) -> None:
        """Close the socket without ending the stream (the client is gone or misbehaves); a
        client that does not even take the close frame is cut off."""
        self.closing = True
        try:
            await asyncio.wait_for(
                self.ws.close(code=code, message=reason.encode()[:120]),
                self.server.config.limits.send_timeout_s,
            )
        except Exception:
            if self.transport is not None:
                self.transport.abort()


class LiveServer:
    """The application: the sessions, the thread pool, the routes."""

    def __init__(self, config: ServerConfig) -> None:
        self.config = config
        self.sessions: dict[str, Session] = {}
        limits = config.limits
        self.threads = DeadlinePool(
            ThreadPoolExecutor(limits.workers, thread_name_prefix="mp4fba"), limits.workers
        )
        self.workers = [
            DeadlinePool(WorkerProcess(config.live), 1) for _ in range(limits.processes)
        ]
        self._numbers = itertools.count(1)
        self.stopping = False

    def assign_worker(self) -> DeadlinePool:
        """The worker for a new session: the one with the fewest (a dead one is replaced)."""
        for number, pool in enumerate(self.workers):
            worker = pool.executor
            assert isinstance(worker, WorkerProcess)
            if not worker.alive:
                LOG.error("a worker process stopped; starting a new one")
                worker.shutdown(wait=False)
                self.workers[number] = DeadlinePool(WorkerProcess(self.config.live), 1)
        chosen = min(self.workers, key=lambda pool: getattr(pool.executor, "sessions", 0))
        assert isinstance(chosen.executor, WorkerProcess)
        chosen.executor.sessions += 1
        return chosen

    def release_worker(self, session: Session) -> None:
        """The session is over: its worker forgets its stream."""
        worker = session.worker.executor
        assert isinstance(worker, WorkerProcess)
        worker.sessions -= 1
        if worker.alive:
            worker.submit(stream_close, session.id)

    async def start_workers(self) -> None:
        """Wait until every worker process has started and warmed up."""
        for pool in self.workers:
            assert isinstance(pool.executor, WorkerProcess)
            await asyncio.wrap_future(pool.executor.ready)

    async def in_thread(self, deadline: float, function: Callable[..., T], *args: Any) -> T:
        """`function(*args)` in a thread, by `deadline` (loop time; NOW: at once)."""
        return await self.threads.run(deadline, function, *args)

    async def in_worker(
        self, pool: DeadlinePool, deadline: float, function: Callable[..., T], *args: Any
    ) -> T:
        """`function(*args)` in a worker process, by `deadline`; a worker that dies
        (espeak-ng crashed) fails its sessions only: new sessions get a new worker."""
        try:
            return await pool.run(deadline, function, *args)
        except WorkerStopped:
            raise ClientError(
                "internal", "the server's worker process stopped while making this session's stream"
            ) from None

    async def work(self, function: Callable[..., T], *args: Any) -> T:
        """`function(*args)` in a thread, at once."""
        return await self.in_thread(NOW, function, *args)

    def app(self) -> web.Application:
        """The aiohttp application."""
        app = web.Application(client_max_size=64 * 1024)
        app.router.add_get("/", self.index)
        app.router.add_get("/init.mp4", self.init_segment)
        app.router.add_get("/session", self.session)
        app.router.add_get("/status", self.status)
        if self.config.files is not None:
            app.router.add_get("/files/", self.file_list)
            app.router.add_get("/files/{path:.*}", self.file)
        PlayerRoutes(self.config.files, self.work, resolve_inside).add_to(app)
        app.on_shutdown.append(self.close_sessions)
        app.on_cleanup.append(self.close_pool)
        return app

    # HTTP

    async def index(self, request: web.Request) -> web.Response:
        """What this server offers (browsers are sent to the web player)."""
        if "text/html" in request.headers.get("Accept", ""):
            raise web.HTTPFound("/player/")
        live = self.config.live
        return web.json_response(
            {
                "protocol": PROTOCOL,
                "init": "/init.mp4",
                "session": "/session",
                "files": "/files/" if self.config.files is not None else None,
                "fragment_ms": live.fragment_ms,
                "voice": live.voice,
                "tracks": {"fba": 1, "ttsi": 2, "aac": 3},
                "limits": {
                    "max_sessions": self.config.limits.max_sessions,
                    "max_text_chars": self.config.limits.max_text_chars,
                },
            }
        )

    async def status(self, request: web.Request) -> web.Response:
        """How many sessions are open."""
        return web.json_response(
            {"sessions": len(self.sessions), "max_sessions": self.config.limits.max_sessions}
        )

    async def init_segment(self, request: web.Request) -> web.Response:
        """The init segment of every live session."""
        data = await self.work(session_init_segment, self.config.live)
        return web.Response(
            body=data, content_type="video/mp4", headers={"Cache-Control": "no-cache"}
        )

    async def file_list(self, request: web.Request) -> web.Response:
        """The MP4 files of --files DIR."""
        assert self.config.files is not None
        return web.json_response({"files": await self.work(list_files, self.config.files)})

    async def file(self, request: web.Request) -> web.StreamResponse:
        """One file of --files DIR, with byte ranges; 404 for anything outside it."""
        assert self.config.files is not None
        target = resolve_inside(self.config.files, request.match_info["path"])
        if target is None:
            return web.json_response(
                {"error": "not-found", "message": "no such MP4 file here"}, status=404
            )
        return web.FileResponse(
            target, headers={"Content-Type": MEDIA_TYPES[target.suffix.lower()]}
        )

    # WebSocket

    async def session(self, request: web.Request) -> web.StreamResponse:
        """One live session."""
        limits = self.config.limits
        if self.stopping:
            return web.json_response(
                {"error": "stopping", "message": "the server is stopping"}, status=503
            )
        if len(self.sessions) >= limits.max_sessions:
            return web.json_response(
                {
                    "error": "too-many-sessions",
                    "message": f"this server holds at most "
                    f"{limits.max_sessions} sessions; try again later",
                },
                status=503,
            )
        ws = web.WebSocketResponse(
            max_msg_size=limits.max_message_bytes,
            heartbeat=limits.heartbeat_s,
            protocols=(PROTOCOL,),
        )
        await ws.prepare(request)
        session = Session(next(self._numbers), ws, self, request.transport)
        self.sessions[session.id] = session
        LOG.info("session %s opened (%d open)", session.id, len(self.sessions))
        try:
            await self.run_session(session)
        finally:
            self.sessions.pop(session.id, None)
            self.release_worker(session)
            LOG.info(
                "session %s closed after %d segments (%d open)",
                session.id,
                session.segments_sent,
                len(self.sessions),
            )
        return ws

    async def run_session(self, session: Session) -> None:
        """Read the client's messages while the producer sends segments."""
        ws = session.ws
        live = self.config.live
        await session.send_json(
            {
                "type": "ready",
                "session": session.id,
                "init": "/init.mp4",
                "fragment_ms": live.fragment_ms,
                "tracks": {"fba": 1, "ttsi": 2, "aac": 3},
            }
        )
        task = session.task = asyncio.create_task(self.guard(session))
        try:
            async for message in ws:
                if message.type == WSMsgType.TEXT:
                    try:
                        await session.handle(message.data)
                    except ClientError as error:
                        await session.send_error(error.code, error.message)
                elif message.type == WSMsgType.BINARY:
                    await session.send_error(
                        "bad-message", "the server takes text (JSON) messages only"
                    )
                elif message.type == WSMsgType.ERROR:
                    LOG.info("session %s: %s", session.id, ws.exception())
                    break
        except (TimeoutError, ConnectionResetError):
            pass
        finally:
            if session.closing and not task.done():  # a 'bye' or a stop: let it end the stream
                with contextlib.suppress(Exception):
                    await asyncio.wait_for(asyncio.shield(task), STOP_TIMEOUT_S)
            if not task.done():  # the client has gone: nothing more to send
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await task
            await session.close_now(WSCloseCode.GOING_AWAY, "gone")

    async def guard(self, session: Session) -> None:
        """Run the producer; its failure ends this session only, with one line in the log."""
        try:
            await session.produce()
        except asyncio.CancelledError:
            raise
        except ClientError as error:
            LOG.info("session %s: %s", session.id, error.message)
            if error.code != "slow-reader":
                with contextlib.suppress(Exception):
                    await session.send_error(error.code, error.message)
            await session.close_now(WSCloseCode.POLICY_VIOLATION, error.code)
        except (TimeoutError, ConnectionResetError):
            await session.close_now(WSCloseCode.GOING_AWAY, "gone")
        except Exception as error:  # a server bug must not take the other sessions down
            LOG.error("session %s failed: %s: %s", session.id, type(error).__name__, error)
            with contextlib.suppress(Exception):
                await session.send_error("internal", "the server could not go on with this session")
            await session.close_now(WSCloseCode.INTERNAL_ERROR, "internal")

    async def close_sessions(self, app: web.Application) -> None:
        """On shutdown: every session gets its last segment and a 'bye', then is closed."""
        self.stopping = True
        open_sessions = list(self.sessions.values())
        for session in open_sessions:
            session.request_stop("server stopping", WSCloseCode.GOING_AWAY)
        tasks = [s.task for s in open_sessions if s.task is not None]
        if tasks:
            await asyncio.wait(tasks, timeout=STOP_TIMEOUT_S)
        for session in open_sessions:
            await session.close_now(WSCloseCode.GOING_AWAY, "server stopping")

    async def close_pool(self, app: web.Application) -> None:
        """On cleanup: the threads and the worker processes."""
        self.threads.executor.shutdown(wait=False, cancel_futures=True)
        for pool in self.workers:
            pool.executor.shutdown(wait=True)


def bound_port(site: web.TCPSite, asked: int) -> int:
    """The port the site listens on (the one the system chose for port 0)."""
    server = site._server
    sockets = getattr(server, "sockets", None) or []
    return int(sockets[0].getsockname()[1]) if sockets else asked


def warm_up(settings: LiveSettings) -> None:
    """Make the init segment once, before the first client (the worker processes start
    espeak-ng and the coders themselves)."""
    session_init_segment(settings)


async def run(config: ServerConfig, ready: Callable[[str], None] | None = None) -> None:
    """Serve until SIGINT or SIGTERM; sessions are closed cleanly first."""
    server = LiveServer(config)
    runner = web.AppRunner(
        server.app(), access_log=None, handle_signals=False, shutdown_timeout=5.0
    )
    await runner.setup()
    site = web.TCPSite(runner, config.host, config.port)
    try:
        await site.start()
    except OSError as error:
        await runner.cleanup()
        raise Mp4fbaError(
            f"cannot listen on {config.host}:{config.port}: {error.strerror}"
        ) from None
    await server.start_workers()
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for name in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(name, stop.set)
    port = bound_port(site, config.port)
    if ready is not None:
        ready(f"http://{config.host}:{port}/")
    try:
        await stop.wait()
    finally:
        for name in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(name)
        open_sessions = len(server.sessions)
        await runner.cleanup()
        LOG.info("stopped; %d session(s) closed", open_sessions)
