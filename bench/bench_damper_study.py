"""Damper-study cost: screening, one time-domain configuration, the full study as a job.

Run from the repository root::

    OPENBLAS_NUM_THREADS=1 python bench/bench_damper_study.py            # everything
    OPENBLAS_NUM_THREADS=1 python bench/bench_damper_study.py --quick    # skips the full job

Prints plain tables: wall time (best of ``--repeat``), and ratios against the
baseline of each table measured in the same process. The machine's load
average is printed first: on a shared machine every figure scales with it.

Tables
------
1. Screening (frequency domain, all configurations at once) vs nodes and
   number of configurations (every 10th node / every node).
2. One time-domain configuration (CORE's implicit HHT, nonlinear) vs nodes,
   duration and time step.
3. The full study (seed geometry: 9 nodes × 9 or 10 lower points + baseline,
   60 s fluctuating wind) submitted as a ``damper_study`` job to the local
   executor (SQLite, spawned process pool), with the time-domain work spread
   over ``--workers`` processes.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from model.cable import cable_to_dict, preset
from model.damper_study import configurations, evaluate_configuration, screen
from model.dynamics import build_model
from model.wind import WindScenario, wind_load

CABLE = preset("papaloapan-sh7-c12")


def best_of(fn, repeat: int) -> tuple[float, float]:
    """(wall, CPU) seconds, best of ``repeat`` runs (CPU time is robust to a shared machine)."""
    walls, cpus = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return min(walls), min(cpus)


def table(rows: list[dict], cols: list[str]) -> str:
    def fmt(v):
        return f"{v:.3g}" if isinstance(v, float) else str(v)

    cells = [[fmt(r[c]) for c in cols] for r in rows]
    w = [max(len(c), *(len(x[i]) for x in cells)) for i, c in enumerate(cols)]
    out = ["  ".join(c.rjust(w[i]) for i, c in enumerate(cols))]
    out.append("  ".join("-" * x for x in w))
    out += ["  ".join(x[i].rjust(w[i]) for i in range(len(cols))) for x in cells]
    return "\n".join(out)


def bench_screening(repeat: int) -> None:
    rows = []
    base = None
    sc = WindScenario(U_ms=12.0, TI=0.15, duration_s=60.0, seed=0)
    for nodes in (51, 101, 201):
        m = build_model(CABLE, nodes=nodes)
        load = wind_load(m, sc)
        for every, label in ((max(1, (nodes - 1) // 10), "every 10th"), (1, "every node")):
            cfgs = configurations(m, every=every)
            wall, t = best_of(lambda m=m, c=cfgs, ld=load: screen(m, c, ld), repeat)
            base = base or t
            rows.append(
                {
                    "nodes": nodes,
                    "upper nodes": label,
                    "configurations": len(cfgs),
                    "wall_s": wall,
                    "cpu_s": t,
                    "ratio": t / base,
                    "ms_per_config": 1e3 * t / len(cfgs),
                }
            )
    print("\n1. screening (60 s fluctuating wind, all configurations, one process; ratio of CPU)")
    print(
        table(
            rows,
            ["nodes", "upper nodes", "configurations", "wall_s", "cpu_s", "ratio", "ms_per_config"],
        )
    )


def bench_time_domain(repeat: int) -> None:
    rows = []
    base = None
    cases = [(101, 60.0, 0.025), (51, 60.0, 0.025), (101, 30.0, 0.025), (101, 15.0, 0.025)]
    cases += [(101, 60.0, 0.02), (101, 60.0, 0.01), (201, 60.0, 0.025)]
    for nodes, dur, dt in cases:
        m = build_model(CABLE, nodes=nodes)
        sc = WindScenario(U_ms=12.0, TI=0.15, duration_s=dur, seed=0)
        load = wind_load(m, sc)
        cfg = next(c for c in configurations(m) if c.lower_point == 9)
        task = {
            "cable": cable_to_dict(CABLE),
            "nodes": nodes,
            "scenario": sc,
            "turbulence": load.turbulence,
            "config": cfg.public(),
            "settings": {"dt_s": dt, "output_every": 2},
        }
        wall, t = best_of(lambda task=task: evaluate_configuration(task), repeat)
        base = base or t
        rows.append(
            {
                "nodes": nodes,
                "duration_s": dur,
                "dt_s": dt,
                "steps": round(dur / dt),
                "wall_s": wall,
                "cpu_s": t,
                "ratio": t / base,
                "us_per_step": 1e6 * t / round(dur / dt),
            }
        )
    print("\n2. one time-domain configuration (HHT, nonlinear, damper, shared wind)")
    print(
        table(
            rows,
            ["nodes", "duration_s", "dt_s", "steps", "wall_s", "cpu_s", "ratio", "us_per_step"],
        )
    )


def _where(row: dict) -> str:
    return f"node {row['upper_node']} pt {row['lower_point']}"


def bench_full_study(workers: int, points: list[list[int]]) -> None:
    import service.study_jobs  # noqa: F401  (registers the damper_study job kind)
    from service import jobs
    from service.db import sessionmaker_for
    from service.migrate import upgrade
    from service.store import register_cable

    os.environ["SHM_STUDY_WORKERS"] = str(workers)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        url = f"sqlite:///{tmp}/bench.db"
        upgrade(url)
        jobs.set_executor(jobs.LocalExecutor(1))
        try:
            with sessionmaker_for(url)() as s:
                cable_row = register_cable(s, {"name": "SH7-C12", "preset": "papaloapan-sh7-c12"})
                s.commit()
                for pts in points:
                    params = {
                        "cable": cable_row.params,
                        "scenario": "fluctuating,U=12,TI=0.15,dir=90,duration=60,seed=0",
                        "points": pts,
                    }
                    t0 = time.perf_counter()
                    row = jobs.submit(s, "damper_study", params, cable_row.id)
                    done = jobs.wait(s, row.id, timeout_s=1800)
                    t = time.perf_counter() - t0
                    if done.state != "succeeded":
                        raise SystemExit(f"job failed: {done.error}")
                    doc = done.result
                    rec = doc["recommendation"]
                    best = doc["best_unconstrained"]
                    rows.append(
                        {
                            "configurations": len(doc["configurations"]),
                            "simulations": len(doc["configurations"]) + 1,
                            "workers": workers,
                            "wall_s": t,
                            "s_per_sim_per_core": t * workers / (len(doc["configurations"]) + 1),
                            "best_unconstrained": _where(best),
                            "recommendation": _where(rec),
                        }
                    )
        finally:
            jobs.set_executor(None)
    print("\n3. full study as a damper_study job (local executor, 60 s fluctuating wind)")
    cols = ["configurations", "simulations", "workers", "wall_s", "s_per_sim_per_core"]
    print(table(rows, [*cols, "best_unconstrained", "recommendation"]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="skip the full-study job")
    ap.add_argument("--study-only", action="store_true", help="only the full-study job")
    args = ap.parse_args()
    load = os.getloadavg()
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
        f"load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}; numpy {np.__version__}; "
        f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}"
    )
    if not args.study_only:
        bench_screening(args.repeat)
        bench_time_domain(1 if args.repeat < 2 else args.repeat - 1)
    if not args.quick:
        bench_full_study(args.workers, [list(range(9)), list(range(10))])


if __name__ == "__main__":
    main()
