"""`shm static` and `shm modes`: the cable model from the command line."""

from __future__ import annotations

import argparse
import math
from typing import Any

from model.cable import KGF
from model.dynamics import build_model, parse_damper_spec
from model.modes import modes
from model.static import static_state
from service.cli.common import BadInput, add_cable_argument, add_command, load_cable, table


def _static(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    cable = load_cable(args.cable)
    st = static_state(cable)
    doc = {
        "cable": cable.name,
        "H_n": st.H_n,
        "V_n": st.V_upper_n,
        "V_lower_n": st.V_lower_n,
        "T_lower_n": st.T_lower_n,
        "T_upper_n": st.T_upper_n,
        "sag_m": st.sag_m,
        "stretched_length_m": st.stretched_length_m,
        "lambda2": st.lambda2,
        "table_H_n": cable.H_n,
        "table_V_n": cable.V_n,
    }
    rows = [
        {"quantity": "H [N]", "solved": st.H_n, "given": cable.H_n},
        {"quantity": "V upper [N]", "solved": st.V_upper_n, "given": cable.V_n},
        {"quantity": "V lower [N]", "solved": st.V_lower_n, "given": None},
        {"quantity": "T lower [N]", "solved": st.T_lower_n, "given": None},
        {"quantity": "T upper [N]", "solved": st.T_upper_n, "given": None},
        {"quantity": "sag normal to chord [m]", "solved": st.sag_m, "given": None},
        {"quantity": "Irvine lambda^2", "solved": st.lambda2, "given": None},
    ]
    text = f"static state of {cable.name} (elastic catenary, seed eqs. 2-3)\n" + table(
        rows, ["quantity", "solved", "given"]
    )
    if cable.H_n:
        text += (
            f"\nsolved H differs from the given by {st.H_n / cable.H_n - 1:+.2%} "
            f"({st.H_n / KGF:,.0f} kgf vs {cable.H_n / KGF:,.0f} kgf)"
        )
    return doc, text


def _positive_int(name: str, value: int | None) -> None:
    if value is not None and value < 1:
        raise BadInput(f"{name}: must be >= 1, got {value}")


def _modes(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    cable = load_cable(args.cable)
    _positive_int("--modes", args.modes)
    _positive_int("--nodes", args.nodes)
    if args.m is not None and not (math.isfinite(args.m) and args.m > 0):
        raise BadInput(f"--m: must be a finite mass per length > 0 [kg/m], got {args.m}")
    dampers = tuple(d for spec in args.damper or () for d in parse_damper_spec(spec))
    model = build_model(cable, nodes=args.nodes, m_kg_per_m=args.m, dampers=dampers)
    result = modes(cable, args.modes, model=model)
    rows = [m.to_dict() for m in result.modes]
    doc = {
        "cable": cable.name,
        "nodes": result.nodes,
        "m_kg_per_m": args.m if args.m is not None else cable.m_kg_per_m,
        "dampers": [
            {
                "s_m": d.s_m,
                "node": int(node),
                "c_ns_per_m": d.c_ns_per_m,
                "k_n_per_m": d.k_n_per_m,
                "axis": d.axis,
            }
            for d, node in zip(dampers, model.damper_nodes, strict=True)
        ],
        "static": {"H_n": result.static.H_n, "mean_tension_n": result.static.mean_tension_n},
        "modes": rows,
    }
    kind = "complex modes (dampers)" if dampers else "real modes"
    text = (
        f"linearised modes of {cable.name}: {result.nodes} nodes, "
        f"m = {doc['m_kg_per_m']:.4f} kg/m, {kind}\n"
        + table(rows, ["plane", "n", "frequency_hz", "damping_ratio", "symmetric"])
    )
    return doc, text


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``static`` and ``modes`` to ``sub``."""
    p = add_command(sub, "static", _static, "static solution: H, V, tension at both ends, sag")
    add_cable_argument(p)
    p = add_command(
        sub,
        "modes",
        _modes,
        "linearised modes: n, plane (in/out), frequency_hz, damping_ratio, symmetric",
    )
    add_cable_argument(p)
    p.add_argument("--modes", type=int, default=6, metavar="N", help="modes per plane (6)")
    p.add_argument("--nodes", type=int, default=None, metavar="N", help="FD nodes (cable's)")
    p.add_argument(
        "--m", type=float, default=None, metavar="KG_PER_M", help="mass per unstretched length"
    )
    p.add_argument(
        "--damper",
        action="append",
        metavar="SPEC",
        help="s=METRES,c=NS_PER_M[,k=N_PER_M][,axis=z|y|both] (repeatable)",
    )
