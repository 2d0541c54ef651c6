"""`shm diagnose` and `shm gap-benchmark` (the diagnosis area)."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

from model.cable import PRESETS
from model.diagnosis import DEFAULT_N_MODES
from service.cli.common import (
    DEFAULT_CABLE,
    BadInput,
    add_cable_argument,
    add_command,
    load_cable,
    progress,
    table,
)


def _diagnose(args: argparse.Namespace) -> tuple[dict, str]:
    from service.api.diagnosis import diagnose_records
    from service.records import read_record_file

    files = list(args.files)
    spec = args.cable
    if _is_record_file(spec):  # `shm diagnose FILE...`: CABLE omitted
        files.insert(0, spec)
        spec = DEFAULT_CABLE
    cable = load_cable(spec)
    records = []
    for f in files:
        p = Path(f)
        if not p.exists():
            raise BadInput(f"FILE: {f} does not exist")
        for name, rec in read_record_file(p):
            if name is not None and name != cable.name:
                continue  # an MCAP log may hold other cables
            records.append(rec)
    if not records:
        raise BadInput(f"no records of cable {cable.name!r} in the files given")
    options: dict[str, Any] = {
        "n_modes": args.modes,
        "block_windows": args.block_windows,
        "n_folds": args.folds,
    }
    if args.candidates:
        options["candidates"] = [c.strip() for c in args.candidates.split(",") if c.strip()]
    if args.scale_prior_pct is not None:
        options["scale_prior_pct"] = args.scale_prior_pct
    progress(f"diagnosing {len(records)} records of {cable.name}")
    ans = diagnose_records(cable, records, options)
    return ans, format_diagnosis(ans)


def _is_record_file(spec: str) -> bool:
    """Whether the CABLE argument is in fact a record file (CSV, MCAP, record JSON)."""
    if spec in PRESETS:
        return False
    p = Path(spec)
    if p.suffix.lower() in (".csv", ".mcap"):
        return True
    if p.suffix.lower() == ".json" and p.exists():
        try:
            data = json.loads(p.read_text())
        except (OSError, ValueError):
            return False
        return isinstance(data, list) or (isinstance(data, dict) and "axes" in data)
    return False


def _fmt(v: Any, spec: str = ".3g") -> str:
    return "" if v is None else format(v, spec) if isinstance(v, (int, float)) else str(v)


def format_parameters(
    params: dict, std: dict | None, status: dict | None, systematic: dict | None = None
) -> str:
    """``name=value ± std`` per parameter, with the answer's ``parameter_status``
    in brackets where the std is not the measurement's (``identified``: none), and the
    std's systematic part (``parameter_std_systematic``, in it) where there is one."""
    std, status, systematic = std or {}, status or {}, systematic or {}
    parts = []
    for k, x in params.items():
        sd, st, sy = std.get(k), status.get(k), systematic.get(k)
        parts.append(
            f"{k}={_fmt(x)}"
            + (f" ± {_fmt(sd, '.2g')}" if isinstance(sd, (int, float)) else "")
            + (f" (systematic {_fmt(sy, '.2g')})" if isinstance(sy, (int, float)) and sy else "")
            + (f" [{st}]" if st and st != "identified" else "")
        )
    return ", ".join(parts)


def format_diagnosis(ans: dict) -> str:
    """The diagnosis for a person: verdict, baseline, where, effects."""
    v = ans["verdict"]
    b = ans["baseline"]
    lines = [
        f"verdict: {' + '.join(v['effects'])}  (confidence {v['confidence']:.2f})"
        + (
            "  parameters "
            + format_parameters(
                v["parameters"],
                v.get("parameter_std"),
                v.get("parameter_status"),
                v.get("parameter_std_systematic"),
            )
            if v["parameters"]
            else ""
        ),
        f"baseline (calibrated): frequency RMS {_fmt(b['frequency_rms_pct'])} % "
        f"(noise {_fmt(b['frequency_noise_rms_pct'])} %), "
        f"damping RMS {_fmt(b['damping_rms_pct'])} % of the model's; "
        f"{ans['n_windows']} blocks, {ans['folds']} time folds",
        "",
        "where (largest first):",
    ]
    rows = [r for r in ans["where"] if r.get("significant")][:12] or ans["where"][:6]
    lines.append(
        table(
            rows,
            ["quantity", "mode", "axis", "residual_pct", "residual_std_pct", "z", "n_obs"],
            ".3g",
        )
    )
    pats = [p for p in ans["patterns"] if p.get("present")]
    if pats:
        lines += ["", "patterns: " + ", ".join(f"{p['pattern']} (→ {p['suggests']})" for p in pats)]
    lines += ["", "effects (best first):"]
    erows = [
        {
            "effect": e["effect"],
            "evidence": e["evidence"],
            "holdout_gain": e["holdout_log_predictive_gain"],
            "gap_before": e["holdout_gap_before"],
            "gap_after": e["holdout_gap_after"],
            "unit": e["gap_unit"],
            "shrink_pct": e["shrink_pct"],
            "parameters": format_parameters(
                e["parameters"],
                e.get("parameter_std"),
                e.get("parameter_status"),
                e.get("parameter_std_systematic"),
            ),
            "flags": ",".join(e["flags"]),
        }
        for e in ans["effects"]
    ]
    lines.append(
        table(
            erows,
            [
                "effect",
                "evidence",
                "holdout_gain",
                "gap_before",
                "gap_after",
                "unit",
                "shrink_pct",
                "parameters",
                "flags",
            ],
            ".3g",
        )
    )
    for e in ans.get("not_identifiable", []):
        need = e.get("scale_prior_pct_needed")
        lines.append(
            f"not testable with these records: {e['effect']} ({e['parameter']}): {e['reason']}"
            + (f"; testable with the frequency scale known to ±{need:.2g} %" if need else "")
        )
    return "\n".join(lines)


def _gap_benchmark(args: argparse.Namespace) -> tuple[dict, str]:
    from model.diagnosis.benchmark import BenchmarkConfig, gap_benchmark

    if args.scale_prior_pct is not None and not args.scale_prior_pct > 0:
        raise BadInput(
            f"--scale-prior-pct (scale_prior_pct): must be > 0, got {args.scale_prior_pct}"
        )
    sizes = {
        "n_blocks": args.blocks,
        "windows_per_block": args.windows,
        "scale_prior_pct": args.scale_prior_pct,
    }
    if args.blocks:  # the blocks of a day are spread over it
        sizes["block_spacing_s"] = 86400.0 / args.blocks
    if args.days and args.days != 1:  # that many monitored days, each like the first
        sizes["n_blocks"] = args.days * (args.blocks or BenchmarkConfig.n_blocks)
    cfg = BenchmarkConfig(**{k: v for k, v in sizes.items() if v is not None})
    effects = [e.strip() for e in args.effects.split(",")] if args.effects else None
    run = [e.strip() for e in args.run.split(",")] if args.run else None
    workers = args.workers or max(1, min(2, os.cpu_count() or 1))
    rep = gap_benchmark(
        n_per_effect=args.cases,
        seed=args.seed,
        effects=effects,
        config=cfg,
        workers=workers,
        progress=lambda f: progress(f"gap-benchmark: {100 * f:.0f} %"),
        run_effects=run,
    )
    return rep, format_benchmark(rep)


def format_benchmark(rep: dict) -> str:
    """Confusion matrix, per-effect accuracy and shrink, and every case."""
    labels = rep["labels"]
    lines = ["confusion (rows: truth, columns: named):"]
    lines.append(
        table([{"truth": t, **row} for t, row in rep["confusion"].items()], ["truth", *labels])
    )
    lines += ["", "per effect:"]
    lines.append(
        table(
            [
                {"effect": e, **{k: v for k, v in p.items() if k != "by_magnitude"}}
                for e, p in rep["per_effect"].items()
            ],
            [
                "effect",
                "n",
                "accuracy",
                "upper_half_n",
                "upper_half_accuracy",
                "median_shrink_pct_when_named",
            ],
            ".3g",
        )
    )
    lines += [
        "",
        f"false positives on none: {rep['false_positives_on_none']}",
        f"median held-out shrink when named right: {_fmt(rep['median_shrink_pct_when_named'])} %",
        *(
            [
                "CPU time per case (median s): "
                + ", ".join(f"{k} {_fmt(v)}" for k, v in rep["median_time_per_case_s"].items())
                + f"; total {_fmt(rep.get('total_cpu_s'))} s"
            ]
            if rep.get("median_time_per_case_s")
            else []
        ),
        "",
        "cases:",
    ]
    crow = []
    for c in rep["cases"]:
        rec = "; ".join(
            f"{k} {_fmt(v['truth'])}→{_fmt(v['fitted'])}" for k, v in c["recovery"].items()
        )
        crow.append(
            {
                "case": c["case_id"],
                "truth": c["effect"],
                "magnitude": c["magnitude"],
                "named": "+".join(c["named_effects"]),
                "confidence": c["confidence"],
                "shrink_pct": c["shrink_pct"],
                "recovery (truth→fitted)": rec,
            }
        )
    lines.append(
        table(
            crow,
            [
                "case",
                "truth",
                "magnitude",
                "named",
                "confidence",
                "shrink_pct",
                "recovery (truth→fitted)",
            ],
            ".3g",
        )
    )
    return "\n".join(lines)


def register(sub: argparse._SubParsersAction) -> None:
    """Add this area's subcommands to ``sub``."""
    p = add_command(sub, "diagnose", _diagnose, "sim-to-real gap diagnosis (answer as in the API)")
    add_cable_argument(p)
    p.add_argument("files", nargs="+", metavar="FILE", help="record files (JSON, CSV or MCAP)")
    p.add_argument(
        "--modes",
        type=int,
        default=DEFAULT_N_MODES,
        help=f"modes per plane (default {DEFAULT_N_MODES})",
    )
    p.add_argument(
        "--block-windows", type=int, default=6, help="consecutive windows pooled per block"
    )
    p.add_argument("--folds", type=int, default=5, help="time-blocked folds for held-out scoring")
    p.add_argument("--candidates", help="comma-separated effects to try (default: all)")
    p.add_argument("--scale-prior-pct", type=float, help="how well the model's T/m is known [%%]")
    p = add_command(
        sub, "gap-benchmark", _gap_benchmark, "the withheld-effect check of the diagnosis"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the drawn cases (default 0)")
    p.add_argument("--cases", type=int, default=5, help="cases per effect (default 5)")
    p.add_argument("--effects", help="comma-separated truths (default: none and every effect)")
    p.add_argument(
        "--blocks", type=int, help="record blocks per day of a case (default 24: hourly)"
    )
    p.add_argument(
        "--days",
        type=int,
        default=1,
        help="monitored days per case (default 1; several: nortes lasting 1-3 days)",
    )
    p.add_argument(
        "--run",
        help="comma-separated truths to run out of the draw of --effects (the same cases "
        "and ids as the whole draw)",
    )
    p.add_argument("--windows", type=int, help="consecutive 16-s windows per block (default 10)")
    p.add_argument(
        "--scale-prior-pct",
        type=float,
        help="the diagnosis told the model's T/m to this [%%] (default: not at all, as in the "
        "field; the truth's is the model's, so any value is right: what the effects need)",
    )
    p.add_argument("--workers", type=int, help="processes (default: up to 2)")
