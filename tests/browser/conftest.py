"""Fixtures of the browser tests: a real service on 127.0.0.1, demo data, headless chromium.

The service runs as its own process (uvicorn on the app factory, a random
free port) on a temporary SQLite database migrated by Alembic; the demo data
goes in through the public API. The browser is Debian's chromium driven by
Playwright's Python package (never a downloaded browser). Without
``/usr/bin/chromium`` the tests are skipped locally and fail when ``CI=true``.
"""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import pytest

from tests.browser.demo import Demo, load_demo
from tests.browser.helpers import (
    CHROMIUM,
    CHROMIUM_ARGS,
    Server,
    browser_available,
    start_server,
    stop_server,
)


@pytest.fixture(scope="session")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    browser_available()
    srv = start_server(tmp_path_factory.mktemp("svc"))
    yield srv
    stop_server(srv)


@pytest.fixture(scope="session")
def demo(server: Server) -> Demo:
    with server.client() as c:
        return load_demo(c)


@pytest.fixture(scope="session")
def api(server: Server) -> Iterator[httpx.Client]:
    with server.client() as c:
        yield c


@pytest.fixture(scope="session")
def browser() -> Iterator:
    browser_available()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture
def page(browser, request: pytest.FixtureRequest) -> Iterator:
    """A fresh page; JavaScript errors on it fail the test."""
    ctx = browser.new_context(viewport={"width": 1400, "height": 1000})
    pg = ctx.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.on(
        "console",
        lambda m: (
            errors.append(m.text) if m.type == "error" and "Failed to load" not in m.text else None
        ),
    )
    pg.set_default_timeout(30_000)
    yield pg
    ctx.close()
    assert not errors, f"JavaScript errors on the page: {errors}"
