"""Demo data loaded through the public API, for the browser tests and the dashboard bench.

A registered preset cable and some days of 16 s, 60 Hz windows (y and z)
whose frequencies follow the cable's temperature (the model's modes of the
cable heated by ΔT) and whose damping grows with the wind, each day
identified, then the mass calibrated from the last identification.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from typing import Any

import httpx

from model.cable import preset
from model.modes import modes
from model.synthetic import synthetic_windows

CABLE = "SH7-C12"
PRESET = "papaloapan-sh7-c12"
START = datetime(2025, 3, 1, 10, 0, tzinfo=UTC)


@dataclass
class Demo:
    """What was loaded: ids by day, the identifications and the calibration."""

    cable: str
    record_ids: list[list[int]] = field(default_factory=list)
    identification_ids: list[int] = field(default_factory=list)
    calibration_id: int | None = None


def conditions_of_day(day: int) -> dict[str, float]:
    """Temperature and wind of day ``day`` (smooth, varied, reproducible)."""
    return {
        "temperature_c": round(24.0 + 6.0 * math.sin(day * 0.9), 2),
        "wind_speed_ms": round(3.0 + 2.5 * (1.0 + math.cos(day * 1.7)), 2),
        "wind_direction_deg": 90.0,
    }


def _check(resp: httpx.Response, what: str) -> Any:
    if resp.status_code >= 300:
        raise RuntimeError(f"{what}: HTTP {resp.status_code}: {resp.text[:500]}")
    return resp.json()


def load_demo(
    client: httpx.Client,
    *,
    days: int = 6,
    windows_per_day: int = 3,
    identify: bool = True,
    calibrate: bool = True,
    cable: str = CABLE,
) -> Demo:
    """Register the cable and load ``days`` days of records through ``client`` (base URL set)."""
    name = cable
    model_cable = preset(PRESET)
    _check(client.post("/api/v1/cables", json={"name": name, "preset": PRESET}), "cable")
    demo = Demo(cable=name)
    for day in range(days):
        cond = conditions_of_day(day)
        md = modes(model_cable, 8, temperature_delta_k=cond["temperature_c"] - 24.0)
        freqs = {"in": list(md.frequencies("in")), "out": list(md.frequencies("out"))}
        rec = synthetic_windows(
            model_cable,
            n_windows=windows_per_day,
            frequencies_hz=freqs,
            damping=0.004 + 0.0004 * cond["wind_speed_ms"],
            seed=1000 + day,
            snr_db=20.0,
        )
        ids = []
        for k, w in enumerate(rec.windows):
            start = START + timedelta(days=day, seconds=float(rec.start_s[k]))
            body = {
                "start": start.isoformat().replace("+00:00", "Z"),
                "sample_rate_hz": rec.sample_rate_hz,
                "units": "m/s^2",
                "axes": {a: w[i].tolist() for i, a in enumerate(rec.axes)},
                "conditions": cond,
                "source": "demo",
            }
            ids.append(
                _check(client.post(f"/api/v1/cables/{name}/records", json=body), "record")["id"]
            )
        demo.record_ids.append(ids)
        if identify:
            ans = _check(
                client.post(f"/api/v1/cables/{name}/identification", json={"record_ids": ids}),
                "identification",
            )
            demo.identification_ids.append(ans["id"])
    if calibrate and demo.identification_ids:
        ans = _check(
            client.post(
                f"/api/v1/cables/{name}/calibration",
                json={"identification_id": demo.identification_ids[-1]},
            ),
            "calibration",
        )
        demo.calibration_id = ans["id"]
    return demo


def get(client: httpx.Client, path: str, params: Mapping[str, Any] | None = None) -> Any:
    """GET a JSON document or fail loudly."""
    return _check(client.get(path, params=params), f"GET {path}")
