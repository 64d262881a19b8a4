"""The leaderboard's index.html in headless Chromium: one row per submission, a click on a
column header re-sorts the table, the plots load from relative links; a screenshot is saved.

Drives Debian's ``chromium`` through the DevTools protocol over a websocket
(``websocket-client``, in the ``dev`` extra). Skipped only when no Chromium binary exists and
this is not CI: in CI (``CI`` set; ``.ci/run`` installs chromium) a missing browser fails.
"""

import base64
import json
import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest

from tests.test_leaderboard import REFERENCES, THIRD_PARTY, TINY, make_board
from timegen.leaderboard import build

CHROMIUM = next(filter(None, map(shutil.which, ("chromium", "chromium-browser"))), None)
FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--hide-scrollbars", "--window-size=1280,1400", "--remote-debugging-port=0",
)  # fmt: skip

IN_CI = bool(os.environ.get("CI"))
pytestmark = pytest.mark.skipif(
    CHROMIUM is None and not IN_CI,
    reason="no chromium binary on PATH (Debian: apt-get install chromium)",
)


class DevTools:
    """A minimal DevTools-protocol client: one websocket, one request at a time."""

    def __init__(self, url: str):
        import websocket

        self.ws = websocket.create_connection(url, timeout=30, suppress_origin=True)
        self.last = 0

    def call(self, method: str, **params):
        """Send a command and return its result (events in between are skipped)."""
        self.last += 1
        self.ws.send(json.dumps({"id": self.last, "method": method, "params": params}))
        while True:
            message = json.loads(self.ws.recv())
            if message.get("id") == self.last:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message["result"]

    def js(self, expression: str):
        """The value of a JavaScript expression in the page."""
        result = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def click(self, x: float, y: float) -> None:
        """A real left click at viewport coordinates."""
        for kind in ("mousePressed", "mouseReleased"):
            self.call("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left", clickCount=1)


@pytest.fixture
def browser(tmp_path):
    """A headless Chromium with a fresh profile; yields the browser's DevTools URL base."""
    assert CHROMIUM is not None, "CI must run the browser test: install Debian's chromium"
    profile = tmp_path / "profile"
    process = subprocess.Popen(
        [CHROMIUM, *FLAGS, f"--user-data-dir={profile}", "about:blank"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        port_file = profile / "DevToolsActivePort"
        deadline = time.monotonic() + 30
        while not (port_file.is_file() and len(port_file.read_text().split()) == 2):
            assert process.poll() is None, f"chromium exited with {process.returncode}"
            assert time.monotonic() < deadline, "chromium did not open its DevTools port"
            time.sleep(0.1)
        port, path = port_file.read_text().split()
        yield f"ws://127.0.0.1:{port}", path
    finally:
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def open_page(browser, url: str) -> DevTools:
    """Open ``url`` in a new tab and wait until it and its images have loaded."""
    base, browser_path = browser
    target = DevTools(base + browser_path).call("Target.createTarget", url=url)["targetId"]
    page = DevTools(f"{base}/devtools/page/{target}")
    deadline = time.monotonic() + 30
    # a new tab starts as a complete about:blank: wait for the page itself to have loaded
    while page.js("document.URL") != url or page.js("document.readyState") != "complete":
        assert time.monotonic() < deadline, f"{url} did not finish loading"
        time.sleep(0.1)
    return page


def column(page: DevTools, index: int) -> list[str]:
    """Cell texts of column ``index`` of the task table, top to bottom."""
    return page.js(
        f"Array.from(document.querySelectorAll('#table-CartPole-v1 tbody tr'))"
        f".map(r => r.children[{index}].textContent)"
    )


def names(page: DevTools) -> list[str]:
    """The submissions of the task table's rows, top to bottom."""
    return page.js(
        "Array.from(document.querySelectorAll('#table-CartPole-v1 tbody tr'))"
        ".map(r => r.dataset.submission)"
    )


def click_header(page: DevTools, text: str) -> None:
    """Scroll the header cell whose text starts with ``text`` into view and click it."""
    x, y = page.js(
        "(() => { const th = Array.from(document.querySelectorAll('#table-CartPole-v1 th'))"
        f".find(h => h.textContent.startsWith({json.dumps(text)}));"
        "th.scrollIntoView({block: 'center'}); const r = th.getBoundingClientRect();"
        "return [r.x + r.width / 2, r.y + r.height / 2]; })()"
    )
    page.click(x, y)


def test_index_html_sorts_by_a_clicked_header(tmp_path, browser):
    root = make_board(tmp_path / "board")
    report = build(root, protocols=TINY)
    assert report.ok, report.problems
    page = open_page(browser, (root / "index.html").as_uri())

    ranked = names(page)
    assert sorted(ranked) == sorted([*REFERENCES, THIRD_PARTY])  # one row per submission
    assert ranked[0] == THIRD_PARTY and column(page, 0) == ["1", "2", "3"]
    assert column(page, 2)[0] == "linear_controller (third-party)"  # a readable agent name
    assert page.js("Array.from(document.images).every(i => i.complete && i.naturalWidth > 0)")
    assert page.js("document.images.length") == 2
    assert page.js("document.querySelectorAll('figcaption').length") == 2
    links = page.js(
        "Array.from(document.querySelectorAll('#table-CartPole-v1 td.entry a'))"
        ".map(a => decodeURI(a.href))"
    )
    assert len(links) == 6  # each entry: its submission file and its results folder
    for link in links:
        assert Path(link.removeprefix("file://")).exists(), link

    click_header(page, "Submission")
    by_name = names(page)
    assert by_name == sorted(ranked) and by_name != ranked
    click_header(page, "Submission")
    assert names(page) == sorted(ranked, reverse=True)
    sorted_by = page.js(
        "Array.from(document.querySelectorAll('#table-CartPole-v1 th'))"
        ".map(h => [h.textContent.trim(), h.getAttribute('aria-sort')])"
    )
    assert [name for name, sort in sorted_by if sort] == ["Submission"]  # only the clicked one
    assert dict(sorted_by)["Submission"] == "descending"

    click_header(page, "Rank")
    assert names(page) == ranked
    page.js("window.scrollTo(0, 0)")
    shot = page.call("Page.captureScreenshot", format="png", captureBeyondViewport=True)
    screenshot = tmp_path / "leaderboard.png"
    screenshot.write_bytes(base64.b64decode(shot["data"]))
    assert (
        screenshot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and screenshot.stat().st_size > 10_000
    )
