"""Helpers of the browser tests: start/stop the service, wait for a view, screenshots."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
ROOT = Path(__file__).resolve().parents[2]
SCREENSHOTS = ROOT / "test-artifacts" / "screenshots"


def browser_available() -> None:
    missing = []
    if not os.access(CHROMIUM, os.X_OK):
        missing.append(f"{CHROMIUM} (run scripts/ensure-browser.sh as root)")
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        missing.append("the playwright Python package (pip install -e '.[test]')")
    if missing:
        reason = "browser tests need " + " and ".join(missing)
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(reason + " — required when CI=true", pytrace=False)
        pytest.skip(reason)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Server:
    """A running service: its base URL, database, log file and process."""

    url: str
    db_url: str
    log: Path
    proc: subprocess.Popen
    api_key: str | None = None

    def client(self) -> httpx.Client:
        headers = {"X-API-Key": self.api_key} if self.api_key else {}
        return httpx.Client(base_url=self.url, timeout=120.0, headers=headers)


def start_server(tmp: Path, env_extra: dict[str, str] | None = None) -> Server:
    """Migrate a fresh SQLite database and start the service on a free port."""
    db_url = f"sqlite:///{tmp / 'shm.db'}"
    env = {k: v for k, v in os.environ.items() if not k.startswith("SHM_")}
    env = {
        **env,
        "SHM_DATABASE_URL": db_url,
        "SHM_JOB_WORKERS": "1",
        "PYTHONPATH": str(ROOT),
        **(env_extra or {}),
    }
    subprocess.run(
        [sys.executable, "-c", f"from service.migrate import upgrade; upgrade({db_url!r})"],
        check=True,
        cwd=ROOT,
        env=env,
        timeout=120,
    )
    port = _free_port()
    log = tmp / "server.log"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "uvicorn",
            "service.api.app:create_app",
            "--factory",
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
            "--log-level",
            "warning",
        ],
        cwd=ROOT,
        env=env,
        stdout=log.open("w"),
        stderr=subprocess.STDOUT,
    )
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while True:
        if proc.poll() is not None:
            raise RuntimeError(f"the service exited: {log.read_text()[-3000:]}")
        try:
            if httpx.get(f"{url}/api/v1/health", timeout=2).status_code == 200:
                break
        except httpx.HTTPError:
            pass
        if time.monotonic() > deadline:
            proc.kill()
            raise RuntimeError(f"the service did not start: {log.read_text()[-3000:]}")
        time.sleep(0.2)
    return Server(url=url, db_url=db_url, log=log, proc=proc)


def stop_server(server: Server) -> None:
    server.proc.terminate()
    try:
        server.proc.wait(timeout=15)
    except subprocess.TimeoutExpired:
        server.proc.kill()


def wait_rendered(pg) -> None:
    """Until the current view has finished rendering (main[aria-busy=false])."""
    pg.wait_for_function(
        "document.querySelector('#main')?.getAttribute('aria-busy') === 'false'"
        " && document.querySelector('#main').dataset.rendered !== undefined"
    )


def screenshot(pg, name: str) -> Path:
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    path = SCREENSHOTS / f"{name}.png"
    pg.screenshot(path=str(path), full_page=True)
    return path
