"""Wind simulations and damper studies as jobs (shared by the API routers and the CLI).

Two job kinds:

``simulation`` (table ``simulations``)
    A scenario on the cable (``model.wind``), integrated by CORE's implicit
    integrator from the static deflection under the mean wind. Stored: a
    summary (max displacement per node and direction, tension range and
    fatigue at both anchorages, RMS acceleration at the sensor) and the time
    series as an MCAP field log (acceleration at the sensor, wind
    conditions once a second) in ``simulations.mcap``: it opens like a field
    log (``service.mcap_io.read_field_log``, any MCAP viewer).

``damper_study`` (table ``damper_studies``)
    ``model.damper_study.run_damper_study``: configurations, linear screening,
    time-domain evaluation of the configurations, ranking and recommendation.
    The time-domain simulations are spread over processes: inside a Dask
    worker on the same cluster (``worker_client``), otherwise over a local
    spawned process pool of ``SHM_STUDY_WORKERS`` processes (default: the CPU
    count), BLAS limited to one thread per process.

Parameters are JSON (what the API body and the CLI flags give); they are
validated by :func:`simulation_inputs` / :func:`study_inputs`, which the
routers call before queueing so that bad input never becomes a job.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from datetime import UTC, datetime
from typing import Any

import numpy as np

from model.cable import Cable, cable_from_dict
from model.damper_study import (
    StudyOptions,
    TimeDomainSettings,
    parse_damper_choice,
    run_damper_study,
    static_wind_deflection,
    weights_from_mapping,
)
from model.errors import ModelInputError
from model.fatigue import anchorage_fatigue
from model.wind import (
    WindScenario,
    parse_scenario_spec,
    scenario_from_conditions,
    scenario_from_mapping,
    scenario_to_dict,
    wind_load,
)
from service.jobs import job

DEFAULT_SIMULATION_SCENARIO = "fluctuating,U=12,TI=0.15,dir=90,duration=60"
DEFAULT_STUDY_SCENARIO = "fluctuating,U=12,TI=0.15,dir=90,duration=60"


# ---------------------------------------------------------------- inputs
def scenario_input(
    value: str | Mapping[str, Any] | None,
    *,
    duration_s: float | None = None,
    conditions: Sequence[Mapping[str, Any]] | None = None,
    from_conditions: str | None = None,
    default: str = DEFAULT_SIMULATION_SCENARIO,
) -> WindScenario:
    """The scenario of a request: a SPEC string or an object of SPEC keys, or stored conditions.

    ``from_conditions`` (``design`` | ``replay``) builds it from ``conditions`` (the
    cable's records' conditions), the SPEC then giving the other parameters.
    """
    if value is None:
        base = parse_scenario_spec(default)
    elif isinstance(value, str):
        base = parse_scenario_spec(value)
    elif isinstance(value, Mapping):
        base = scenario_from_mapping(value)
    else:
        raise ModelInputError("scenario", "must be a SPEC string or an object of SPEC keys")
    if duration_s is not None:
        if isinstance(duration_s, bool) or not (
            isinstance(duration_s, (int, float)) and math.isfinite(duration_s) and duration_s > 0
        ):
            raise ModelInputError("duration_s", f"must be a number > 0, got {duration_s!r}")
        base = base.with_(duration_s=float(duration_s))
    if from_conditions is not None:
        if conditions is None:
            raise ModelInputError("from_conditions", "no stored conditions were given")
        base = scenario_from_conditions(conditions, mode=from_conditions, base=base)
    return base


def _int(params: Mapping[str, Any], key: str, default: int | None, lo: int, hi: int) -> int | None:
    v = params.get(key, default)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ModelInputError(key, f"must be an integer in [{lo}, {hi}], got {v!r}")
    return v


def _float(params: Mapping[str, Any], key: str, default: float | None, lo: float, hi: float):
    v = params.get(key, default)
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not (lo < v <= hi):
        raise ModelInputError(key, f"must be a number in ({lo}, {hi}], got {v!r}")
    return float(v)


def _finite(params: Mapping[str, Any], key: str, default: float) -> float:
    v = params.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ModelInputError(key, f"must be a finite number, got {v!r}")
    return float(v)


SIMULATION_STEPS_PER_SAMPLE = 10
"""Default integrator steps per output sample of a simulation (period error < 0.15 % to 12 Hz)."""


def _cable(params: Mapping[str, Any]) -> Cable:
    if "cable" not in params:
        raise ModelInputError("cable", "is required")
    return cable_from_dict(params["cable"])


def simulation_inputs(params: Mapping[str, Any]) -> dict[str, Any]:
    """Validate a simulation request; returns the parsed pieces (raises ModelInputError)."""
    from model.dynamics import parse_damper_spec

    cable = _cable(params)
    scenario = scenario_input(
        params.get("scenario"),
        duration_s=params.get("duration_s"),
        conditions=params.get("conditions"),
        from_conditions=params.get("from_conditions"),
    )
    rate = _float(params, "sample_rate_hz", 60.0, 0.0, 1000.0)
    dt = _float(params, "dt_s", None, 0.0, 0.1)
    if dt is None:
        # The implicit integrator lengthens periods by about (ω dt)²/12: at
        # 1/(2·rate) = 8.3 ms that is 1.2 % at mode 5 (7.3 Hz), which a field log
        # must not carry. Ten steps per output sample keep it below 0.15 % up
        # to 12 Hz (8 modes) for ~4 s of CPU per simulated minute.
        dt = 1.0 / (SIMULATION_STEPS_PER_SAMPLE * rate)
    every = max(1, round(1.0 / (rate * dt)))
    if abs(every * dt * rate - 1.0) > 1e-6:
        raise ModelInputError("dt_s", f"must divide the output period 1/{rate} s, got {dt}")
    nodes = _int(params, "nodes", cable.nodes, 5, 2001)
    dampers = parse_damper_spec(params["damper"]) if params.get("damper") else ()
    start = params.get("start")
    if start is None:
        start_dt = datetime(2000, 1, 1, tzinfo=UTC)
    else:
        try:
            start_dt = datetime.fromisoformat(str(start).replace("Z", "+00:00"))
        except ValueError:
            raise ModelInputError("start", f"must be an ISO 8601 time, got {start!r}") from None
    return {
        "cable": cable,
        "scenario": scenario,
        "dt_s": dt,
        "output_every": every,
        "sample_rate_hz": rate,
        "nodes": nodes,
        "dampers": dampers,
        "start": start_dt,
        "seed": _int(params, "seed", None, 0, 2**31 - 1),
    }


def study_inputs(params: Mapping[str, Any]) -> tuple[Cable, WindScenario, StudyOptions]:
    """Validate a damper-study request (raises ModelInputError naming the field)."""
    cable = _cable(params)
    scenario = scenario_input(
        params.get("scenario"),
        duration_s=params.get("duration_s"),
        conditions=params.get("conditions"),
        from_conditions=params.get("from_conditions"),
        default=DEFAULT_STUDY_SCENARIO,
    )
    points = params.get("points")
    if points is not None:
        if not isinstance(points, (list, tuple)) or not all(
            isinstance(p, int) and not isinstance(p, bool) for p in points
        ):
            raise ModelInputError("points", "must be a list of lower-point numbers 0-9")
        points = tuple(points)
    spacing = params.get("spacing_m")
    if spacing is not None:
        spacing = _float(params, "spacing_m", None, 0.0, 100.0)
    weights = params.get("weights")
    if weights is not None and not isinstance(weights, Mapping):
        raise ModelInputError("weights", "must be an object of weight names to numbers")
    settings = TimeDomainSettings(
        dt_s=_float(params, "dt_s", 0.025, 0.0, 0.1),
        output_every=_int(params, "output_every", 2, 1, 1000),
    )
    kw: dict[str, Any] = {
        "every": _int(params, "every", None, 1, 1000),
        "spacing_m": spacing,
        "z_limit_m": _float(params, "z_limit_m", 3.0, 0.0, 1000.0),
        "deck_y_m": _finite(params, "deck_y_m", 0.0),
        "damper": parse_damper_choice(params.get("damper")),
        "weights": weights_from_mapping(weights),
        "objective": params.get("objective", "dynamic_displacement"),
        "nodes": _int(params, "nodes", None, 5, 2001),
        "time_domain": str(params.get("time_domain", "auto")),
        "settings": settings,
        "seed": _int(params, "seed", None, 0, 2**31 - 1),
    }
    if points is not None:
        kw["points"] = points
    options = StudyOptions(**kw)
    if options.nodes is None and cable.nodes < 5:
        raise ModelInputError("nodes", "the cable needs at least 5 nodes")
    return cable, scenario, options


# ---------------------------------------------------------------- simulation
def simulation_summary(
    model: Any, r: Any, scenario: WindScenario, U_mean: np.ndarray | None
) -> dict[str, Any]:
    """Summary of one simulated response (what the API stores and answers)."""
    cable = model.cable
    absU = np.abs(r.U).max(axis=0)  # (N, 3)
    mag = np.sqrt(np.sum(r.U**2, axis=2))
    it, inode = np.unravel_index(int(np.argmax(mag)), mag.shape)
    fat = anchorage_fatigue(r.tension_n, cable.A_m2, duration_s=scenario.duration_s)
    acc = r.at(min(cable.sensor_s_m, float(model.p_m[-1])), "A")

    def anchorage(col: int, key: str) -> dict[str, Any]:
        T = r.tension_n[:, col]
        out = {
            "tension_min_n": float(T.min()),
            "tension_max_n": float(T.max()),
            "tension_range_n": float(np.ptp(T)),
            "static_tension_n": float(model.segment_tension_n[col]),
        }
        out.update(fat[key].to_dict())
        return out

    dyn_max = None
    if U_mean is not None:
        dyn_max = float(np.sqrt(np.sum((r.U - U_mean[None]) ** 2, axis=2)).max())
    return {
        "duration_s": scenario.duration_s,
        "samples": int(r.t_s.size),
        "p_m": model.p_m,
        "max_displacement_m": float(mag[it, inode]),
        "max_displacement_node": int(inode),
        "max_displacement_time_s": float(r.t_s[it]),
        "max_dynamic_displacement_m": dyn_max,
        "max_displacement_by_node_m": {ax: absU[:, i] for i, ax in enumerate("xyz")},
        "max_displacement_by_axis_m": {ax: float(absU[:, i].max()) for i, ax in enumerate("xyz")},
        "mean_wind_deflection_max_m": None
        if U_mean is None
        else float(np.sqrt(np.sum(U_mean**2, axis=1)).max()),
        "anchorages": {"lower": anchorage(0, "lower"), "upper": anchorage(-1, "upper")},
        "sensor": {
            "s_m": cable.sensor_s_m,
            "rms_acceleration_ms2": {
                ax: float(np.sqrt(np.mean((acc[:, i] - acc[:, i].mean()) ** 2)))
                for i, ax in enumerate("xyz")
            },
        },
    }


def simulate_scenario(
    params: Mapping[str, Any], progress: Callable[[float], None] | None = None
) -> tuple[dict[str, Any], bytes]:
    """Run one simulation; returns the JSON document and the MCAP field log bytes."""
    from model.dynamics import build_model
    from model.integrate import simulate
    from service.mcap_io import field_log_bytes

    inp = simulation_inputs(params)
    cable: Cable = inp["cable"]
    scenario: WindScenario = inp["scenario"]
    model = build_model(cable, nodes=inp["nodes"], dampers=inp["dampers"])
    load = wind_load(model, scenario, seed=inp["seed"])
    U0 = static_wind_deflection(model, load) if scenario.time == "fluctuating" else None
    with _single_blas_thread():
        r = simulate(
            model,
            load,
            scenario.duration_s,
            dt_s=inp["dt_s"],
            method="hht",
            output_every=inp["output_every"],
            U0=U0,
            progress=progress,
        )
    summary = simulation_summary(model, r, scenario, U0)
    acc = r.at(min(cable.sensor_s_m, float(model.p_m[-1])), "A")
    cond = []
    for t in np.arange(0.0, scenario.duration_s, 1.0):
        cond.append(
            (
                float(t),
                {
                    "wind_speed_ms": float(load.mean_speed(float(t))),
                    "wind_direction_deg": float(load.direction_deg(float(t)) % 360.0),
                },
            )
        )
    mcap = field_log_bytes(
        cable.name,
        inp["start"],
        inp["sample_rate_hz"],
        {ax: acc[:, i] for i, ax in enumerate("xyz")},
        cond,
    )
    doc = {
        "cable": cable.name,
        "scenario": scenario_to_dict(scenario),
        "nodes": inp["nodes"],
        "dampers": [
            {"s_m": d.s_m, "c_ns_per_m": d.c_ns_per_m, "k_n_per_m": d.k_n_per_m, "axis": d.axis}
            for d in inp["dampers"]
        ],
        "integrator": {"method": "hht", "dt_s": inp["dt_s"], "output_every": inp["output_every"]},
        "sample_rate_hz": inp["sample_rate_hz"],
        "start": inp["start"].isoformat(),
        "summary": summary,
        "mcap_bytes": len(mcap),
    }
    return doc, mcap


@job("simulation", table="simulations")
def run_simulation(params: dict, progress: Callable[[float], None]) -> dict:
    """Job: a wind scenario; the MCAP goes to ``simulations.mcap``."""
    doc, mcap = simulate_scenario(params, progress)
    doc["mcap"] = mcap
    return doc


# ---------------------------------------------------------------- damper study
@contextlib.contextmanager
def _single_blas_thread() -> Iterator[None]:
    """One BLAS thread: processes do the parallel work (threads would only fight)."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        yield


def _call_single_threaded(item: tuple[Callable[[Any], Any], Any]) -> Any:
    fn, arg = item
    with _single_blas_thread():
        return fn(arg)


def study_workers() -> int:
    """Processes for the time-domain evaluations (``SHM_STUDY_WORKERS``, default CPU count)."""
    raw = os.environ.get("SHM_STUDY_WORKERS")
    if raw:
        try:
            n = int(raw)
        except ValueError:
            raise ModelInputError("SHM_STUDY_WORKERS", f"must be an integer, got {raw!r}") from None
        return max(1, n)
    return max(1, os.cpu_count() or 1)


@contextlib.contextmanager
def parallel_map(workers: int | None = None) -> Iterator[Callable[..., Iterable[Any]]]:
    """A ``map(fn, items)`` over processes: the Dask cluster when inside a Dask worker,
    otherwise a spawned local pool (in order; serial for one worker)."""
    try:
        from distributed import get_worker, worker_client

        get_worker()
        in_dask = True
    except (ImportError, ValueError):
        in_dask = False
    if in_dask:
        with worker_client() as client:

            def dask_map(fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Any]:
                futures = client.map(_call_single_threaded, [(fn, x) for x in items], pure=False)
                for f in futures:
                    yield f.result()

            yield dask_map
        return
    n = workers or study_workers()
    if n <= 1:

        def serial(fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Any]:
            with _single_blas_thread():
                for x in items:
                    yield fn(x)

        yield serial
        return
    with ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("spawn")) as pool:

        def pool_map(fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[Any]:
            yield from pool.map(_call_single_threaded, [(fn, x) for x in items])

        yield pool_map


def damper_study(
    params: Mapping[str, Any],
    progress: Callable[[float], None] | None = None,
    *,
    workers: int | None = None,
    map_fn: Callable[..., Iterable[Any]] | None = None,
) -> dict[str, Any]:
    """Run a damper study from request parameters (JSON document)."""
    cable, scenario, options = study_inputs(params)
    if map_fn is not None:
        return run_damper_study(cable, scenario, options, map_fn=map_fn, progress=progress)
    with parallel_map(workers) as pmap, _single_blas_thread():
        return run_damper_study(cable, scenario, options, map_fn=pmap, progress=progress)


@job("damper_study", table="damper_studies")
def run_damper_study_job(params: dict, progress: Callable[[float], None]) -> dict:
    """Job: the damper placement sweep and recommendation."""
    return damper_study(params, progress)


__all__ = [
    "DEFAULT_SIMULATION_SCENARIO",
    "DEFAULT_STUDY_SCENARIO",
    "damper_study",
    "parallel_map",
    "run_damper_study_job",
    "run_simulation",
    "scenario_input",
    "simulate_scenario",
    "simulation_inputs",
    "simulation_summary",
    "study_inputs",
    "study_workers",
]
