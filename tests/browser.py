"""Fixtures for the web player's tests: `mp4fba serve` on loopback in its own process, and
headless Chromium (Debian's chromium and chromium-driver, through selenium)."""

from __future__ import annotations

import base64
import io
import os
import re
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
BROWSER_FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--disable-background-timer-throttling",
    "--disable-renderer-backgrounding",
    "--disable-backgrounding-occluded-windows",
    "--enable-unsafe-swiftshader",
    "--autoplay-policy=no-user-gesture-required",
    "--window-size=1200,800",
)


def require(thing: object, what: str) -> None:
    """Skip without `thing` in a user's clone; fail in CI, which installs it."""
    if not thing:
        if os.environ.get("MP4FBA_REQUIRE_SHARED"):
            pytest.fail(f"{what} is missing, and CI installs it for the web player's tests")
        pytest.skip(f"the web player's tests need {what}")


class Server:
    """`mp4fba serve --files DIR` on 127.0.0.1, a free port, stopped when the test ends."""

    def __init__(self, files: Path) -> None:
        require(
            (REPO / "mp4fba" / "web" / "node_modules" / "three").is_dir(),
            "the npm packages of mp4fba/web (npm ci --prefix mp4fba/web)",
        )
        env = dict(os.environ, PYTHONPATH=str(REPO))
        self.process = subprocess.Popen(
            [sys.executable, "-m", "mp4fba", "serve", "--port", "0", "--files", str(files)],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
        )
        self.url = ""
        deadline = time.monotonic() + 120
        assert self.process.stdout is not None
        while time.monotonic() < deadline:
            line = self.process.stdout.readline()
            if not line:
                break
            found = re.search(r"listening on (http://127\.0\.0\.1:\d+)/", line)
            if found:
                self.url = found.group(1)
                break
        if not self.url:
            self.stop()
            pytest.fail("mp4fba serve did not start within 120 s")

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.process.kill()


def chromium(flags: tuple[str, ...] = BROWSER_FLAGS) -> object:
    """A headless Chromium driven by selenium, started with `flags`."""
    require(CHROMIUM and CHROMEDRIVER, "chromium and chromium-driver")
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    options = Options()
    for flag in flags:
        options.add_argument(flag)
    options.binary_location = str(CHROMIUM)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    driver.set_script_timeout(120)
    return driver


def open_page(driver: object, url: str) -> None:
    """Load the page and wait until its start-up (tables, the ?file=) is done."""
    driver.get(url)  # type: ignore[attr-defined]
    deadline = time.monotonic() + 60
    while not driver.execute_script("return !!(window.mp4fbaPlayer && window.mp4fbaPlayer.ready)"):  # type: ignore[attr-defined]
        assert time.monotonic() < deadline, "the page did not start"
        time.sleep(0.1)
    driver.execute_async_script("window.mp4fbaPlayer.ready.then(arguments[0])")  # type: ignore[attr-defined]


def canvas_at(driver: object, t: float) -> np.ndarray:
    """The page's picture at time t, as the canvas holds it (height, width, 3)."""
    from PIL import Image

    url = driver.execute_script(  # type: ignore[attr-defined]
        f"window.mp4fbaPlayer.draw({t}); return document.getElementById('view').toDataURL()"
    )
    data = base64.b64decode(url.split(",", 1)[1])
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"), np.int16)


def message(driver: object) -> str:
    """The page's visible error message ('' when none shows)."""
    return str(
        driver.execute_script(  # type: ignore[attr-defined]
            "const m = document.getElementById('message'); return m.hidden ? '' : m.textContent"
        )
    )


def run_in_page(driver: object, script: str) -> object:
    """Await an async function body in the page and return its value."""
    return driver.execute_async_script(  # type: ignore[attr-defined]
        f"const done = arguments[0]; (async () => {{ {script} }})().then(done, e => done('ERR ' + e))"
    )


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    driver = chromium()
    try:
        yield driver
    finally:
        driver.quit()  # type: ignore[attr-defined]
