"""Benchmark of the diagnosis: cost of its parts, and the full withheld-effect run.

Usage (from the repository root):

    python bench/bench_diagnosis.py                 # timings only (~1 min)
    python bench/bench_diagnosis.py --full [--cases 10] [--workers 2] [--out FILE.json]

Timings are wall-clock on this machine, printed as a table with ratios to the
first row (the baseline ``modes()`` call measured in the same process). The
full run is ``shm gap-benchmark``'s: it prints the confusion matrix, accuracy by
magnitude, recovery and shrink, and writes the JSON report.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from model.diagnosis import model_context
from model.diagnosis.benchmark import (
    BenchmarkConfig,
    TruthCase,
    benchmark_cable,
    gap_benchmark,
    identify_case_blocks,
    simulate_case_records,
)
from model.diagnosis.effects import string_damper_eigen
from model.diagnosis.fit import diagnose_features
from model.dynamics import build_model
from model.integrate import NodalLoad, simulate
from model.linear_response import linear_trapezoid_response, trapezoid_modes
from model.modes import modes


def _time(fn, repeat: int = 3) -> tuple[float, float]:
    """Best (wall, CPU) seconds of ``repeat`` calls (CPU: what a quiet core would take)."""
    best = (float("inf"), float("inf"))
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        fn()
        best = min(best, (time.perf_counter() - t, time.process_time() - c))
    return best


def _once(fn) -> tuple[float, float]:
    return _time(fn, 1)


def timings() -> list[tuple[str, tuple[float, float]]]:
    cfg = BenchmarkConfig()
    cable = benchmark_cable(cfg)
    rows = [("modes(cable, 8), 51 nodes", _time(lambda: modes(cable, 8)))]
    ctx = model_context(cable)
    rows.append(
        (
            "string_damper_eigen, 8 modes",
            _time(
                lambda: string_damper_eigen(
                    np.arange(1, 9), 1e5, 1.5, ctx.tension_n, ctx.m_kg_per_m, ctx.length_m
                ),
                20,
            ),
        )
    )
    # one block of the truth (10 x 16 s): CORE's step loop vs the modal trapezoidal rule
    model = build_model(cable, rayleigh_alpha_per_s=0.03, rayleigh_beta_s=5e-5)
    rng = np.random.default_rng(0)
    T = cfg.windows_per_block * cfg.window_s
    tf = np.arange(0.0, T + cfg.force_dt_s, cfg.force_dt_s)
    F = rng.standard_normal((tf.size, model.nodes, 3)) * cfg.force_n_per_node
    rows.append(
        (
            f"truth, one {T:.0f}-s block: CORE simulate(newmark, nonlinear=False)",
            _time(
                lambda: simulate(
                    model,
                    NodalLoad(tf, F),
                    T,
                    dt_s=cfg.dt_s,
                    method="newmark",
                    output_every=4,
                    nonlinear=False,
                ),
                1,
            ),
        )
    )
    rows.append(
        (
            f"truth, one {T:.0f}-s block: trapezoid_modes + linear_trapezoid_response",
            _time(
                lambda: linear_trapezoid_response(
                    model,
                    trapezoid_modes(model, cfg.dt_s),
                    T,
                    force_t_s=tf,
                    force_n=F,
                    output_every=4,
                    points_m=[cable.sensor_s_m],
                )
            ),
        )
    )
    case = TruthCase(0, "temperature_tension", 0.8, {"alpha_fraction": 0.8}, 7)
    out: dict = {}
    rows.append(
        (
            f"truth: a day, {cfg.n_blocks} blocks x {cfg.windows_per_block} x 16 s (thermal)",
            _once(lambda: out.update(day=simulate_case_records(case, cfg))),
        )
    )
    records, conds, dt = out["day"]
    aero = TruthCase(1, "aerodynamic_damping", 0.8, {"C_D": 1.0}, 8)
    rows.append(
        (
            "truth: the same day, aerodynamic_damping (wind per block)",
            _once(lambda: simulate_case_records(aero, cfg)),
        )
    )
    prior = ctx.f0_out.tolist()
    rows.append(
        (
            f"identification of the day ({cfg.n_blocks} blocks)",
            _once(
                lambda: out.update(
                    blocks=identify_case_blocks(records, conds, dt, cfg, prior_hz=prior)
                )
            ),
        )
    )
    blocks = out["blocks"]
    rows.append(
        (
            f"diagnose_features, {cfg.n_blocks} blocks, all effects",
            _time(lambda: diagnose_features(ctx, blocks, n_folds=cfg.n_folds), 1),
        )
    )
    return rows


SHORT = {
    "none": "none",
    "bending_stiffness": "bend",
    "boundary_restraint": "bound",
    "sag_extensibility": "sag",
    "temperature_tension": "temp",
    "damper": "damper",
    "aerodynamic_damping": "aero",
    "support_excitation": "support",
}


def markdown_report(rep: dict) -> str:
    """The benchmark report as the Markdown tables of docs/diagnosis.md."""
    labels = list(rep["labels"])
    conf = rep["confusion"]
    out = ["Confusion matrix (rows: truth, columns: named):", ""]
    out.append("| truth \\ named | " + " | ".join(SHORT.get(x, x) for x in labels) + " |")
    out.append("|---" * (len(labels) + 1) + "|")
    for t in labels:  # confusion: {truth: {named: count}}
        out.append(f"| {t} | " + " | ".join(str(conf[t].get(n, 0)) for n in labels) + " |")
    out += ["", "Per effect:", ""]
    out.append(
        "| truth | cases | named right | upper half: cases, named right "
        "| by magnitude quarter (cases) | median shrink when named % |"
    )
    out.append("|---|---|---|---|---|---|")
    for name, e in rep["per_effect"].items():
        quarters = ", ".join(
            f"{q['magnitude'][0]:.2f}-{q['magnitude'][1]:.2f}: "
            f"{100 * q['accuracy']:.0f} % ({q['n']})"
            for q in e["by_magnitude"]
        )
        shrink = e["median_shrink_pct_when_named"]
        out.append(
            f"| {name} | {e['n']} | {100 * e['accuracy']:.0f} % | {e['upper_half_n']}, "
            f"{100 * e['upper_half_accuracy']:.0f} % | {quarters or '-'} | "
            f"{'-' if shrink is None else f'{shrink:.0f}'} |"
        )
    out += ["", "Every case:", ""]
    out.append(
        "| case | truth | magnitude | named | confidence | shrink % "
        "| recovery (truth → fitted ± std) |"
    )
    out.append("|---|---|---|---|---|---|---|")
    for c in rep["cases"]:
        rec = "; ".join(
            f"{k} {v['truth']:.3g} → "
            + ("-" if v.get("fitted") is None else f"{v['fitted']:.3g}")
            + ("" if v.get("std") is None else f" ± {v['std']:.2g}")
            + ("" if v.get("status") in (None, "identified") else f" ({v['status']})")
            for k, v in (c.get("recovery") or {}).items()
        )
        sh = c.get("shrink_pct")
        out.append(
            f"| {c['case_id']} | {c['effect']} | {c['magnitude']:.2f} | {c['named']} | "
            f"{c['confidence']:.2f} | {'-' if sh is None else f'{sh:.0f}'} | {rec} |"
        )
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true")
    ap.add_argument("--cases", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="bench/gap_benchmark.json")
    ap.add_argument("--markdown", metavar="REPORT.json", help="print a saved report as Markdown")
    args = ap.parse_args()
    if args.markdown:
        print(markdown_report(json.loads(Path(args.markdown).read_text())))
        return
    rows = timings()
    base = rows[0][1][1]
    print(f"{'what':72s} {'wall s':>9s} {'CPU s':>9s} {'CPU x modes()':>14s}")
    for name, (wall, cpu) in rows:
        print(f"{name:72s} {wall:9.4f} {cpu:9.4f} {cpu / base:14.1f}")
    if args.full:
        from service.cli.diag_cmds import format_benchmark

        t = time.perf_counter()
        rep = gap_benchmark(
            n_per_effect=args.cases,
            seed=args.seed,
            workers=args.workers,
            progress=lambda f: print(
                f"  {100 * f:.0f} % ({time.perf_counter() - t:.0f} s)", file=sys.stderr, flush=True
            ),
        )
        rep["wall_s"] = time.perf_counter() - t
        Path(args.out).write_text(json.dumps(rep, indent=1, default=str))
        print(format_benchmark(rep))
        print(f"wall time {rep['wall_s']:.0f} s, report in {args.out}")


if __name__ == "__main__":
    main()
