"""The web player's own frame rate in headless Chromium (software WebGL) at 640x480.

    .venv/bin/python benchmarks/player_bench.py [--seconds S] [--config NAME]

Starts `mp4fba serve` on loopback with an MP4 of the default avatar (face and body: the
bundled joy expression on the face, the wave on the body), opens the page, plays it in a loop
and reads the frames/s the page prints once a second. Target: 30 frames/s. Then prints where
a frame's time goes: the page's own stages (script time, from the page's FrameStats), and the
CPU time of all the browser's processes per frame, which holds what happens outside the
page's script (software WebGL rasterising, compositing the page).

Two browser set-ups, each as a user would run headless Chromium without a GPU:
  software   Chromium's own choice when there is no GPU: WebGL on SwiftShader, the page
             composited in software (`--enable-unsafe-swiftshader`, no `--use-angle`)
  tests      the browser tests' flags: `--use-angle=swiftshader` besides, which makes Chromium
             composite the page with SwiftShader too
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from mp4fba.animation import BodyTrack, Track  # noqa: E402
from mp4fba.fba import EncoderSettings, encode  # noqa: E402
from mp4fba.formats.bapfile import read_bap  # noqa: E402
from mp4fba.formats.fapfile import read_fap  # noqa: E402
from mp4fba.systems.sources import mux_files  # noqa: E402
from tests.browser import BROWSER_FLAGS, Server, chromium, open_page  # noqa: E402

CONFIGS = {
    "software": tuple(f for f in BROWSER_FLAGS if not f.startswith("--use-angle")),
    "tests": BROWSER_FLAGS,
}
SETUPS = {
    "software": "WebGL on SwiftShader, the page composited in software",
    "tests": "--use-angle=swiftshader: WebGL and compositing on SwiftShader",
}
# the animation on the wall clock, round and round, so the avatar moves the whole time
LOOP = """const p = window.mp4fbaPlayer;
p.now = () => (performance.now() / 1000) % p.animation.duration;
p.play();"""


def face_and_body(folder: Path) -> Path:
    """An MP4 of the default avatar's scene with a face and a body animation."""
    face = read_fap(REPO / "examples" / "xface_joy.fap")
    body = read_bap(REPO / "examples" / "wave.bap").body
    assert face.face is not None and body is not None
    n = face.face.n_frames
    track = Track(face.fps, face=face.face, body=BodyTrack(body.mask[:n], body.values[:n]))
    (folder / "talk.fba").write_bytes(encode(track, EncoderSettings()))
    mux_files(
        folder / "talk.mp4", scene=REPO / "examples" / "face_body_tts.xmt", fba=folder / "talk.fba"
    )
    return folder / "talk.mp4"


def browser_cpu_seconds() -> float | None:
    """User + system CPU seconds of every Chromium process so far (Linux /proc; else None)."""
    proc = Path("/proc")
    if not (proc / "self" / "stat").exists():
        return None
    tick = os.sysconf("SC_CLK_TCK")
    total = 0
    for entry in proc.iterdir():
        if not entry.name.isdigit():
            continue
        try:
            command = (entry / "cmdline").read_bytes()
            if b"chromium" not in command or b"chromedriver" in command:
                continue
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += int(fields[11]) + int(fields[12])
    return total / tick


def measure(url: str, flags: tuple[str, ...], seconds: float) -> dict[str, object]:
    """Play the page for `seconds`; its frames/s readings, stage times and browser CPU."""
    driver = chromium(flags)
    rates: list[float] = []
    try:
        open_page(driver, url)
        driver.execute_script(LOOP)  # type: ignore[attr-defined]
        time.sleep(1.5)
        driver.execute_script("window.mp4fbaPlayer.stats.reset()")  # type: ignore[attr-defined]
        cpu_before = browser_cpu_seconds()
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            text = driver.execute_script(  # type: ignore[attr-defined]
                "return document.getElementById('fps').textContent"
            )
            if text:
                rates.append(float(str(text).split()[0]))
            time.sleep(1.0)
        cpu_after = browser_cpu_seconds()
        stats = driver.execute_script(  # type: ignore[attr-defined]
            "const s = window.mp4fbaPlayer.stats; return [s.frames, s.perFrame()]"
        )
    finally:
        driver.quit()  # type: ignore[attr-defined]
    frames, stages = int(stats[0]), {str(name): float(ms) for name, ms in stats[1]}
    cpu = None
    if cpu_before is not None and cpu_after is not None and frames:
        cpu = 1000 * (cpu_after - cpu_before) / frames
    return {"rates": rates, "frames": frames, "stages": stages, "cpu": cpu}


def report(name: str, result: dict[str, object]) -> None:
    rates = result["rates"]
    assert isinstance(rates, list)
    print(f"\n{name} ({SETUPS[name]}):")
    if not rates:
        print("  the page showed no frame rate while playing")
        return
    median = statistics.median(rates)
    print(
        f"  frames/s: median {median:.1f}, min {min(rates):.0f}, max {max(rates):.0f} "
        f"over {len(rates)} s (target 30)"
    )
    stages = result["stages"]
    assert isinstance(stages, dict)
    script = sum(stages.values())
    print(
        f"  per frame, ms ({result['frames']} frames): frame interval {1000 / median:.1f}, "
        f"page script {script:.2f}"
    )
    for stage, ms in stages.items():
        print(f"    {stage:14s} {ms:6.2f}")
    if result["cpu"] is not None:
        print(
            f"  browser CPU (all processes, user+sys) {result['cpu']:.1f} ms per frame: "
            "the page's script, software WebGL and compositing"
        )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="how long to play each")
    parser.add_argument(
        "--config",
        choices=[*CONFIGS, "both"],
        default="both",
        help="which browser set-up (see above)",
    )
    args = parser.parse_args()
    names = list(CONFIGS) if args.config == "both" else [args.config]
    load_before = " ".join(load_average())
    with tempfile.TemporaryDirectory() as tmp:
        mp4 = face_and_body(Path(tmp))
        server = Server(Path(tmp))
        try:
            results = {
                name: measure(f"{server.url}/player/?file={mp4.name}", CONFIGS[name], args.seconds)
                for name in names
            }
        finally:
            server.stop()
    print(
        "web player, default avatar (face and body), 640x480, headless Chromium, "
        "software WebGL (SwiftShader)"
    )
    print(f"load average before: {load_before}, after: {' '.join(load_average())}")
    for name, result in results.items():
        report(name, result)
    return 0 if all(r["rates"] for r in results.values()) else 1


def load_average() -> list[str]:
    try:
        return Path("/proc/loadavg").read_text().split()[:3]
    except OSError:
        return ["?"]


if __name__ == "__main__":
    raise SystemExit(main())
