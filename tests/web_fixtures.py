"""Headless Chromium for the browser tests of the web pages.

Debian's ``chromium`` (``/usr/bin/chromium``) is driven by Playwright's Python
package through ``executable_path``; no browser is downloaded. The tests are skipped
with a reason when either is missing. Screenshots go to ``test-artifacts/screenshots``
under the repository (or ``GRASPSTRAT_SCREENSHOT_DIR``).

Fixtures: ``browser`` (one per module), ``web_server`` (a real ``graspstrat serve``
process with a bearer token, one per module) and ``new_page`` (a factory of pages
at 1280x800 that fail the test on uncaught page errors).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from tests.server_fixtures import ServerProcess

CHROMIUM = Path(os.environ.get("GRASPSTRAT_CHROMIUM", "/usr/bin/chromium"))
LAUNCH_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
WIDE = {"width": 1280, "height": 800}
NARROW = {"width": 420, "height": 900}
TOKEN = "web-pages-test-token"
TOKEN_KEY = "graspstrat.token"
SCREENSHOT_DIR = Path(os.environ.get("GRASPSTRAT_SCREENSHOT_DIR") or Path(__file__).resolve().parents[1] / "test-artifacts" / "screenshots")


def _playwright_or_skip():
    if not CHROMIUM.is_file() or not os.access(CHROMIUM, os.X_OK):
        pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("the playwright Python package is not installed (pip install playwright)")
    return sync_playwright


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    sync_playwright = _playwright_or_skip()
    pw = sync_playwright().start()
    try:
        b = pw.chromium.launch(executable_path=str(CHROMIUM), args=LAUNCH_ARGS, headless=True)
        try:
            yield b
        finally:
            b.close()
    finally:
        pw.stop()


@pytest.fixture(scope="module")
def web_server(browser, tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    """The service with a bearer token configured (mutations need it), fresh data
    directory. Depends on ``browser`` so that nothing starts when the browser is missing."""
    srv = ServerProcess(tmp_path_factory.mktemp("web") / "data", token=TOKEN).start()
    try:
        yield srv
    finally:
        srv.stop()


@pytest.fixture()
def new_page(browser, web_server: ServerProcess) -> Iterator[Callable[..., object]]:
    """``new_page(path, token=True)``: a fresh browser context and page at 1280x800,
    opened at ``path`` of the service. With ``token`` the bearer token is already in
    the tab's session storage; without it the page has to ask for it. Uncaught
    exceptions in the page fail the test."""
    contexts = []
    errors: list[str] = []

    def make(path: str = "/", *, token: bool = True):
        ctx = browser.new_context(viewport=WIDE, base_url=web_server.base_url, reduced_motion="reduce")
        if token:
            ctx.add_init_script(f"try {{ sessionStorage.setItem({TOKEN_KEY!r}, {TOKEN!r}); }} catch (e) {{}}")
        contexts.append(ctx)
        page = ctx.new_page()
        page.set_default_timeout(20_000)
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        page.goto(path)
        return page

    try:
        yield make
    finally:
        for ctx in contexts:
            ctx.close()
    assert not errors, f"uncaught errors in the page: {errors}"


def screenshots(page, name: str) -> list[Path]:
    """Write ``<name>-1280x800.png`` and ``<name>-420x900.png`` (full pages) and check
    that the narrow layout has no horizontal overflow. Returns the paths."""
    SCREENSHOT_DIR.mkdir(parents=True, exist_ok=True)
    out = []
    for size in (WIDE, NARROW):
        page.set_viewport_size(size)
        page.wait_for_timeout(150)  # let layout settle after the resize
        path = SCREENSHOT_DIR / f"{name}-{size['width']}x{size['height']}.png"
        page.screenshot(path=str(path), full_page=True)
        out.append(path)
        overflow = page.evaluate("document.documentElement.scrollWidth - document.documentElement.clientWidth")
        assert overflow <= 1, f"{name} at {size['width']} px scrolls sideways by {overflow} px"
    page.set_viewport_size(WIDE)
    return out
