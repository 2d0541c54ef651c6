"""Builders shared by the service tests (records, field logs)."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import numpy as np

T0 = datetime(2003, 5, 14, 10, 0, tzinfo=UTC)


def record_body(
    k: int = 0, n: int = 960, fs: float = 60.0, seed: int | None = None, **over
) -> dict:
    """A valid CONTRACT record: a 1.44 Hz + 2.9 Hz sine pair in noise, window ``k``."""
    rng = np.random.default_rng(k if seed is None else seed)
    t = np.arange(n) / fs
    y = 0.01 * np.sin(2 * np.pi * 1.44 * t) + 0.002 * rng.normal(size=n)
    z = 0.02 * np.sin(2 * np.pi * 2.88 * t) + 0.002 * rng.normal(size=n)
    body = {
        "start": (T0 + timedelta(seconds=16 * k)).isoformat().replace("+00:00", "Z"),
        "sample_rate_hz": fs,
        "units": "m/s^2",
        "axes": {"y": y.tolist(), "z": z.tolist()},
        "conditions": {"wind_speed_ms": 6.1, "wind_direction_deg": 90.0, "temperature_c": 27.5},
        "source": "test-logger",
    }
    body.update(over)
    return body
