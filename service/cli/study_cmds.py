"""``shm simulate`` and ``shm damper-study``: wind scenarios and damper placement.

Both call the same functions as the API's jobs (:mod:`service.study_jobs`),
in this process; progress goes to stderr, the answer to stdout.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from model.cable import cable_to_dict
from service.cli.common import BadInput, add_cable_argument, add_command, load_cable, table
from service.study_jobs import (
    DEFAULT_SIMULATION_SCENARIO,
    DEFAULT_STUDY_SCENARIO,
    damper_study,
    simulate_scenario,
)


class _Progress:
    """Progress on stderr, at most every 10 %."""

    def __init__(self, what: str, quiet: bool) -> None:
        self.what, self.quiet, self.last = what, quiet, -1

    def __call__(self, fraction: float) -> None:
        step = int(fraction * 10)
        if not self.quiet and step > self.last:
            self.last = step
            sys.stderr.write(f"{self.what}: {fraction:4.0%}\n")
            sys.stderr.flush()


def _simulate(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    cable = load_cable(args.cable)
    params: dict[str, Any] = {"cable": cable_to_dict(cable), "scenario": args.scenario}
    for key in ("duration_s", "nodes", "dt_s", "sample_rate_hz", "damper", "seed"):
        v = getattr(args, key)
        if v is not None:
            params[key] = v
    if args.out is not None and args.out.suffix.lower() != ".mcap":
        raise BadInput(f"--out: must end in .mcap, got {args.out}")
    doc, mcap = simulate_scenario(params, _Progress("simulate", args.quiet))
    if args.out is not None:
        try:
            args.out.write_bytes(mcap)
        except OSError as exc:
            raise BadInput(f"--out: cannot write {args.out}: {exc}") from None
        doc["mcap_path"] = str(args.out)
    s = doc["summary"]
    rows = [
        {"quantity": "max displacement [m]", "value": s["max_displacement_m"]},
        {"quantity": "  at node", "value": s["max_displacement_node"]},
        {"quantity": "max dynamic displacement [m]", "value": s["max_dynamic_displacement_m"]},
    ]
    rows += [
        {"quantity": f"max |{a}| [m]", "value": s["max_displacement_by_axis_m"][a]} for a in "xyz"
    ]
    for end in ("lower", "upper"):
        a = s["anchorages"][end]
        rows.append({"quantity": f"tension range {end} [N]", "value": a["tension_range_n"]})
        rows.append({"quantity": f"fatigue damage {end}", "value": a["damage"]})
    rows += [
        {"quantity": f"RMS acceleration {a} at sensor [m/s2]", "value": v}
        for a, v in s["sensor"]["rms_acceleration_ms2"].items()
    ]
    text = f"simulation of {cable.name}: {doc['scenario']['spec']}\n" + table(
        rows, ["quantity", "value"]
    )
    if args.out is not None:
        text += f"\nfield log written to {args.out} ({doc['mcap_bytes']} bytes)"
    return doc, text


def _weights(text: str | None) -> dict[str, float] | None:
    if not text:
        return None
    out: dict[str, float] = {}
    for part in text.split(","):
        key, eq, value = part.partition("=")
        if not eq:
            raise BadInput(f"--weights: {part!r} is not NAME=NUMBER")
        try:
            out[key.strip()] = float(value)
        except ValueError:
            raise BadInput(f"--weights: {value!r} is not a number") from None
    return out


def _points(text: str | None) -> list[int] | None:
    if not text:
        return None
    try:
        return [int(p) for p in text.split(",")]
    except ValueError:
        raise BadInput(f"--points: {text!r} is not a comma-separated list of 0-9") from None


def _damper_study(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    cable = load_cable(args.cable)
    params: dict[str, Any] = {"cable": cable_to_dict(cable), "scenario": args.scenario}
    if args.every_node:
        params["every"] = 1
    for key in (
        "duration_s",
        "every",
        "spacing_m",
        "z_limit_m",
        "damper",
        "objective",
        "nodes",
        "time_domain",
        "dt_s",
        "seed",
    ):
        v = getattr(args, key)
        if v is not None:
            params[key] = v
    if (w := _weights(args.weights)) is not None:
        params["weights"] = w
    if (p := _points(args.points)) is not None:
        params["points"] = p
    doc = damper_study(params, _Progress("damper-study", args.quiet), workers=args.workers)
    cols = ["rank", "upper_node", "seed_node", "s_m", "lower_point", "within_limit"]
    cols += ["max_displacement_m", "max_dynamic_displacement_m", "feasibility", "score"]
    head = doc["configurations"][: args.top]
    rows = [{c: r.get(c) for c in cols} for r in head]
    text = (
        f"damper study of {cable.name}: {doc['scenario']['spec']}, "
        f"damper {doc['damper']['reading']}, "
        f"{len(doc['configurations'])} configurations ({doc['evaluated']})\n"
        + table(rows, cols, floatfmt=".4g")
    )
    for key, label in (
        ("best_unconstrained", "best unconstrained"),
        ("best_within_limit", f"best within {doc['geometry']['z_limit_m']} m"),
        ("recommendation", "recommendation"),
    ):
        r = doc.get(key)
        if r:
            text += (
                f"\n{label}: node {r['upper_node']} (seed node {r['seed_node']}, "
                f"s = {r['s_m']:.2f} m), lower point {r['lower_point']}, "
                f"max displacement {r['max_displacement_m']:.4g} m, score {r['score']:.4g}"
            )
            if key == "recommendation" and not r.get("effective", True):
                text += " (reduces the response by less than 1 %: nothing within the limit helps)"
        elif key != "best_unconstrained":
            text += (
                f"\n{label}: none (no configuration has its lower end within "
                f"{doc['geometry']['z_limit_m']} m of the cable plane)"
            )
    return doc, text


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``simulate`` and ``damper-study``."""
    p = add_command(sub, "simulate", _simulate, "wind scenario (CORE's implicit integrator)")
    add_cable_argument(p)
    p.add_argument(
        "--scenario",
        default=DEFAULT_SIMULATION_SCENARIO,
        metavar="SPEC",
        help="e.g. 'fluctuating,U=12,TI=0.15,dir=90' (docs/wind_and_dampers.md)",
    )
    p.add_argument("--duration", dest="duration_s", type=float, metavar="S")
    p.add_argument("--out", type=Path, metavar="FILE.mcap", help="write the field log here")
    p.add_argument("--nodes", type=int)
    p.add_argument("--dt", dest="dt_s", type=float, metavar="S", help="time step")
    p.add_argument("--rate", dest="sample_rate_hz", type=float, metavar="HZ", help="output rate")
    p.add_argument("--damper", metavar="SPEC", help="s=METRES,c=NS_PER_M[,k=..][,axis=z|y|both]")
    p.add_argument("--seed", type=int)
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")

    p = add_command(sub, "damper-study", _damper_study, "damper placement sweep and recommendation")
    add_cable_argument(p)
    p.add_argument("--scenario", default=DEFAULT_STUDY_SCENARIO, metavar="SPEC")
    p.add_argument("--duration", dest="duration_s", type=float, metavar="S")
    p.add_argument("--every", type=int, metavar="K", help="upper end at every K-th node")
    p.add_argument("--every-node", action="store_true", help="search every node")
    p.add_argument("--points", metavar="LIST", help="lower points, e.g. 0,3,9 (default 0-9)")
    p.add_argument("--spacing", dest="spacing_m", type=float, metavar="M")
    p.add_argument("--z-limit", dest="z_limit_m", type=float, metavar="M")
    p.add_argument(
        "--damper", metavar="CHOICE", help="optimal | table-si | table-kgf | c=NS_PER_M[,k=..]"
    )
    p.add_argument("--weights", metavar="K=V,...", help="length, height, angle, cost weights")
    p.add_argument("--objective", choices=["dynamic_displacement", "displacement", "stress_range"])
    p.add_argument("--nodes", type=int)
    p.add_argument("--time-domain", dest="time_domain", metavar="auto|all|none|top:K")
    p.add_argument("--dt", dest="dt_s", type=float, metavar="S")
    p.add_argument("--seed", type=int)
    p.add_argument("--workers", type=int, help="processes (default SHM_STUDY_WORKERS or CPUs)")
    p.add_argument("--top", type=int, default=15, help="rows in the table")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
