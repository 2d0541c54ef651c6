"""The PostgreSQL half of the suite cannot silently vanish in CI (tests/conftest.py)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
UNREACHABLE = "postgresql+psycopg://postgres@127.0.0.1:1/test"  # port 1: nothing listens


def _run_postgres_half(ci: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "CI": ci, "SHM_TEST_POSTGRES_URL": UNREACHABLE}
    return subprocess.run(
        [
            sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
            "tests/service/test_api_no_5xx.py", "-k", "postgresql and nested",
        ],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip


@pytest.mark.parametrize(("ci", "fails"), [("true", True), ("", False)])
def test_unreachable_postgres_fails_in_ci_and_skips_locally(ci, fails):
    out = _run_postgres_half(ci)
    text = out.stdout + out.stderr
    if fails:
        assert out.returncode != 0, text
        assert "CI must exercise PostgreSQL" in text
    else:
        assert out.returncode == 0, text
        assert "1 skipped" in text
