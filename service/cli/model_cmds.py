"""`shm static` and `shm modes`: the cable model from the command line."""

from __future__ import annotations

import argparse
from typing import Any

from model.cable import KGF
from model.static import static_state
from service.cli.common import add_cable_argument, add_command, load_cable, table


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


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``static`` (and ``modes``) to ``sub``."""
    p = add_command(sub, "static", _static, "static solution: H, V, tension at both ends, sag")
    add_cable_argument(p)
