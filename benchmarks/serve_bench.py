"""`mp4fba serve` under load, on loopback: latency, memory, and the cost of fragments.

Run: .venv/bin/python benchmarks/serve_bench.py [--sessions 50] [--seconds 30] [--texts 20]

1. One session sends `--texts` one-sentence texts, one after the other: the latency from a text
   sent to its first segment received (p50/p95; target p95 < 300 ms).
2. `--sessions` sessions at once, each speaking one-sentence texts until it has spoken
   `--seconds` s of speech: the same latency under load, whether every segment arrived in order
   (mfhd sequence numbers 1, 2, 3 ... in each session), how many arrived after their media time
   had begun on the session's clock (a player would stall), and the server's memory.

Both print the server's CPU time (user + sys of the server and its worker processes) and the
load average before and after: the machine may be shared, so compare CPU time, not wall time.
3. Offline: the bytes 'moof'/'trun' add to the FBA track at 0.5 s fragments, for the live
   stream (one FBA sample per segment) and for `mux --fragment 500` of a file (one sample per
   frame); target: the FBA track within 10 % of its elementary-stream bitrate.

The server runs as its own process (`python -m mp4fba serve --port 0`) on 127.0.0.1; every
loop is bounded in count and time.
"""

from __future__ import annotations

import argparse
import asyncio
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import aiohttp
import numpy as np

from mp4fba.server.live import FBA_TRACK, TIMESCALE
from mp4fba.systems.boxes import Box, read_boxes

SENTENCES = [
    "Hello <FAP 2 1 40 400>there, it is good to see you today.",
    "The weather is fine and the shop is open until six.",
    "Would you like to hear about our <FAP 2 6 30 300>new offers?",
    "I can help you find what you are looking for.",
    "Thank you for visiting, and have a <FAP 2 1 50 500>lovely afternoon.",
]
TIMEOUT = 600.0
LATE_S = 0.1  # a segment that comes this long after its media time began is late


def start_server(max_sessions: int) -> tuple[subprocess.Popen[str], str]:
    """The server process and its URL (once it listens)."""
    root = Path(__file__).resolve().parent.parent
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mp4fba",
            "serve",
            "--port",
            "0",
            "--max-sessions",
            str(max_sessions),
        ],
        cwd=root,
        env={**os.environ, "PYTHONPATH": str(root)},
        stderr=subprocess.PIPE,
        text=True,
    )
    assert process.stderr is not None
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        line = process.stderr.readline()
        if "listening on" in line:
            return process, line.split("listening on ")[1].split(" ")[0].rstrip("/")
        if not line and process.poll() is not None:
            break
    process.kill()
    raise SystemExit("the server did not start")


def process_tree(pid: int) -> list[int]:
    """`pid` and its child processes (the server's workers)."""
    found = [pid]
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


def memory_mib(pid: int) -> dict[str, float]:
    """VmRSS and VmHWM (peak) of the server process, and VmRSS of it with its workers, MiB."""
    found: dict[str, float] = {"tree": 0.0}
    for process in process_tree(pid):
        try:
            lines = Path(f"/proc/{process}/status").read_text().splitlines()
        except OSError:
            continue
        for line in lines:
            key, _, value = line.partition(":")
            if key == "VmRSS":
                found["tree"] += int(value.split()[0]) / 1024
            if process == pid and key in ("VmRSS", "VmHWM"):
                found[key] = int(value.split()[0]) / 1024
    return found


def cpu_seconds(pid: int) -> tuple[float, float]:
    """User + sys CPU time of the server process and of its workers (with their finished
    children)."""
    own = workers = 0
    for process in process_tree(pid):
        try:
            fields = Path(f"/proc/{process}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if process == pid:
            own += sum(int(x) for x in fields[11:13])  # utime stime
            workers += sum(int(x) for x in fields[13:15])  # cutime cstime
        else:
            workers += sum(int(x) for x in fields[11:15])
    tick = os.sysconf("SC_CLK_TCK")
    return own / tick, workers / tick


def load_average() -> str:
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def sequence_and_start(segment: bytes) -> tuple[int, float]:
    """The segment's mfhd sequence number and the media time (s) its FBA samples begin."""
    moof = next(b for b in read_boxes(segment) if b.name == "moof")
    mfhd = moof.first("mfhd")
    assert mfhd is not None and mfhd.fields is not None
    start = 0.0
    for traf in moof.all("traf"):
        tfhd, tfdt = traf.first("tfhd"), traf.first("tfdt")
        assert tfhd is not None and tfhd.fields is not None
        if int(tfhd.fields["track_ID"]) == FBA_TRACK and tfdt is not None and tfdt.fields:
            start = int(tfdt.fields["baseMediaDecodeTime"]) / TIMESCALE
    return int(mfhd.fields["sequence_number"]), start


async def session(
    http: aiohttp.ClientSession, url: str, texts: int, seconds: float, number: int
) -> dict[str, Any]:
    """One client: texts one after the other until `texts` are said or `seconds` spoken."""
    latencies: list[float] = []
    numbers: list[int] = []
    lateness: list[float] = []
    spoken = 0.0
    opened = time.perf_counter()

    def arrived(segment: bytes) -> None:
        number, start = sequence_and_start(segment)
        numbers.append(number)
        lateness.append(time.perf_counter() - opened - start)

    async with http.ws_connect(f"{url}/session") as ws:
        opened = time.perf_counter()
        said = 0
        sent_at: float | None = None
        waiting_first = speaking = False
        start = 0.0
        while said < texts and spoken < seconds:
            text = SENTENCES[(number + said) % len(SENTENCES)]
            await ws.send_str(json.dumps({"type": "say", "text": text}))
            sent_at, waiting_first = time.perf_counter(), True
            while True:
                message = await ws.receive(timeout=TIMEOUT)
                if message.type == aiohttp.WSMsgType.BINARY:
                    arrived(message.data)
                    if waiting_first and speaking:  # the first segment of the text
                        latencies.append(time.perf_counter() - sent_at)
                        waiting_first = False
                    continue
                if message.type != aiohttp.WSMsgType.TEXT:
                    raise ConnectionError(f"session {number} closed ({ws.close_code})")
                event = json.loads(message.data)
                speaking = event["type"] == "speaking"
                if event["type"] == "speaking":
                    start = event["start_ms"]
                elif event["type"] == "done":
                    spoken += (event["end_ms"] - start) / 1000
                    said += 1
                    break
                elif event["type"] == "error":
                    raise ConnectionError(f"session {number}: {event}")
        await ws.send_str(json.dumps({"type": "bye"}))
        async for message in ws:
            if message.type == aiohttp.WSMsgType.BINARY:
                arrived(message.data)
    return {
        "latencies": latencies,
        "in_order": numbers == list(range(1, len(numbers) + 1)),
        "segments": len(numbers),
        "spoken": spoken,
        "lateness": lateness,
    }


async def load(url: str, sessions: int, texts: int, seconds: float, pid: int) -> dict[str, Any]:
    peak: dict[str, float] = {}

    async def watch() -> None:
        while True:
            for key, value in memory_mib(pid).items():
                peak[key] = max(peak.get(key, 0.0), value)
            await asyncio.sleep(0.5)

    watcher = asyncio.create_task(watch())
    started = time.perf_counter()
    cpu, load_before = cpu_seconds(pid), load_average()
    connector = aiohttp.TCPConnector(limit=0)
    async with aiohttp.ClientSession(connector=connector) as http:
        results = await asyncio.gather(
            *(session(http, url, texts, seconds, n) for n in range(sessions)),
            return_exceptions=True,
        )
    watcher.cancel()
    failures = [r for r in results if isinstance(r, BaseException)]
    done = [r for r in results if not isinstance(r, BaseException)]
    return {
        "results": done,
        "failures": failures,
        "wall": time.perf_counter() - started,
        "memory": peak,
        "cpu": [b - a for a, b in zip(cpu, cpu_seconds(pid))],
        "load": f"{load_before} before, {load_average()} after",
    }


def percentiles(values: list[float]) -> str:
    if not values:
        return "no samples"
    array = np.array(values) * 1000
    return (
        f"p50 {np.percentile(array, 50):.0f} ms, p95 {np.percentile(array, 95):.0f} ms, "
        f"max {array.max():.0f} ms over {len(array)} texts"
    )


def report_load(title: str, outcome: dict[str, Any]) -> None:
    results = outcome["results"]
    latencies = [x for r in results for x in r["latencies"]]
    print(f"{title}: {percentiles(latencies)}")
    print(
        f"  {len(results)} sessions finished, {len(outcome['failures'])} failed"
        f"{': ' + str(outcome['failures'][0]) if outcome['failures'] else ''}; "
        f"every segment in order: {all(r['in_order'] for r in results)}; "
        f"{sum(r['segments'] for r in results)} segments, "
        f"{sum(r['spoken'] for r in results):.0f} s of speech in {outcome['wall']:.1f} s"
    )
    lateness = np.array([x for r in results for x in r["lateness"]])
    late = lateness[lateness > LATE_S]
    print(
        f"  segments after their media time began (> {LATE_S * 1000:.0f} ms, a player would "
        f"stall): {len(late)} of {len(lateness)}"
        + (f", worst {late.max() * 1000:.0f} ms" if len(late) else "")
    )
    memory = outcome["memory"]
    print(
        f"  server memory: {memory.get('VmRSS', 0):.0f} MiB resident at most "
        f"(peak {memory.get('VmHWM', 0):.0f} MiB), {memory.get('tree', 0):.0f} MiB with its "
        f"worker processes"
    )
    own, workers = outcome["cpu"]
    spoken = sum(r["spoken"] for r in results)
    print(
        f"  server CPU time (user+sys): {own:.1f} s in the server process, {workers:.1f} s "
        f"in its workers = {1000 * (own + workers) / max(spoken, 1e-9):.0f} ms a second of "
        f"speech; load average {outcome['load']}"
    )


# --- overhead -----------------------------------------------------------------------------------


def _fba_share(segments: list[bytes], track_id: int) -> tuple[int, int, int]:
    """(FBA sample bytes, the bytes of its 'traf's, and those plus an even share of each
    segment's 'styp', 'moof' header, 'mfhd' and 'mdat' header between the track fragments)."""
    payload = own = 0
    overhead = 0.0
    for segment in segments:
        boxes = read_boxes(segment)
        moof = next(b for b in boxes if b.name == "moof")
        trafs = moof.all("traf")
        shared = sum(b.size for b in boxes if b.name == "styp") + 8 + 16 + 8
        for traf in trafs:
            tfhd = traf.first("tfhd")
            assert tfhd is not None and tfhd.fields is not None
            if int(tfhd.fields["track_ID"]) != track_id:
                continue
            overhead += traf.size + shared / len(trafs)
            own += traf.size
            payload += _traf_bytes(traf, tfhd)
    return payload, own, round(overhead)


def _traf_bytes(traf: Box, tfhd: Box) -> int:
    total = 0
    for trun in traf.all("trun"):
        assert trun.fields is not None and tfhd.fields is not None
        records = trun.fields["samples"]
        if records is not None and "sample_size" in (records.dtype.names or ()):
            total += int(np.asarray(records["sample_size"], np.int64).sum())
        else:
            total += int(tfhd.fields["default_sample_size"]) * int(trun.fields["sample_count"])
    return total


def overhead_report() -> None:
    from mp4fba.fba import EncoderSettings, encode
    from mp4fba.server.live import FBA_TRACK, LiveSettings, LiveStream, prepare_utterance
    from mp4fba.systems import sources
    from mp4fba.systems.fragmenter import write_fragmented
    from mp4fba.tts import speech_to_track, synthesize

    text = " ".join(s for s in SENTENCES)
    stream = LiveStream(LiveSettings())
    segments = [stream.idle_segment() for _ in range(4)]
    segments += list(stream.speech_segments(prepare_utterance(text, stream.settings)))
    segments += [stream.idle_segment() for _ in range(4)]
    seconds = stream.time_ms / 1000
    payload, own, extra = _fba_share(segments, FBA_TRACK)
    print(
        f"live stream at 0.5 s segments ({seconds:.1f} s): FBA elementary stream "
        f"{payload * 8 / seconds / 1000:.2f} kbit/s; its 'traf's add "
        f"{own * 8 / seconds / 1000:.2f} kbit/s = {100 * own / payload:.1f} %, with an even "
        f"share of each segment's moof/mfhd/mdat headers "
        f"{extra * 8 / seconds / 1000:.2f} kbit/s = {100 * extra / payload:.1f} %"
    )

    speech = synthesize(text)
    data = encode(speech_to_track(speech, 30.0), EncoderSettings(start_codes=True, intra_period=15))
    buffer = io.BytesIO()
    write_fragmented([sources.fba_stream(data)], buffer, fragment_ms=500)
    boxes = read_boxes(buffer.getvalue())
    pieces = [
        b"".join(_raw(b) for b in boxes[i : i + 2]) for i, b in enumerate(boxes) if b.name == "moof"
    ]
    payload, own, extra = _fba_share(pieces, 1)
    seconds = speech.duration
    print(
        f"mux --fragment 500 of the same speech as a file (one sample per frame): FBA "
        f"{payload * 8 / seconds / 1000:.2f} kbit/s; its 'traf's add "
        f"{own * 8 / seconds / 1000:.2f} kbit/s = {100 * own / payload:.1f} %, with the "
        f"moof/mfhd/mdat headers {100 * extra / payload:.1f} %"
    )


def _raw(box: Box) -> bytes:
    from mp4fba.systems.boxes import build_box

    return build_box(box)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, default=50, help="0: the one-session run only")
    parser.add_argument(
        "--seconds", type=float, default=30.0, help="seconds of speech each session says under load"
    )
    parser.add_argument("--texts", type=int, default=20, help="texts of the one-session run")
    parser.add_argument("--no-overhead", action="store_true", help="skip part 3")
    args = parser.parse_args()
    if not args.no_overhead:
        overhead_report()
    process, url = start_server(args.sessions + 5)
    try:
        single = asyncio.run(load(url, 1, args.texts, 1e9, process.pid))
        report_load("1 session, one sentence at a time", single)
        if args.sessions > 0:
            texts = int(args.seconds) + 1  # a sentence is 2-4 s: the seconds bound stops first
            under_load = asyncio.run(load(url, args.sessions, texts, args.seconds, process.pid))
            report_load(
                f"{args.sessions} sessions at once, {args.seconds:g} s of speech each", under_load
            )
    finally:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(timeout=60)
        except subprocess.TimeoutExpired:
            process.kill()


if __name__ == "__main__":
    main()
