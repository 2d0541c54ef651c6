"""Job kinds used by the job tests (top level, importable by any worker process)."""

from __future__ import annotations

import os
import time
from pathlib import Path

from model.errors import ModelInputError
from service.jobs import job


@job("test_sum")
def run_sum(params: dict, progress) -> dict:
    values = params["values"]
    for i, _ in enumerate(values):
        progress((i + 1) / len(values))
    return {"sum": float(sum(values)), "pid": os.getpid()}


@job("test_gate")
def run_gate(params: dict, progress) -> dict:
    """Report progress 0.5, then wait until the file params['gate'] exists."""
    progress(0.5)
    gate = Path(params["gate"])
    deadline = time.monotonic() + 60
    while not gate.exists():
        if time.monotonic() > deadline:
            raise TimeoutError("gate never opened")
        time.sleep(0.02)
    return {"opened": True}


@job("test_bad_input")
def run_bad_input(params: dict, progress) -> dict:
    raise ModelInputError("scenario", "wind speed must be >= 0")


@job("test_crash")
def run_crash(params: dict, progress) -> dict:
    os._exit(3)


@job("test_store", table="simulations")
def run_store(params: dict, progress) -> dict:
    return {"mcap": b"\x89MCAP0\r\n fake bytes", "peak_m": 0.12, "scenario": params["scenario"]}
