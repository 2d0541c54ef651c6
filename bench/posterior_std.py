"""The diagnosis's parameter std and evidence: posterior covariance against the old pinv.

Usage (from the repository root):

    python bench/posterior_std.py [--seed 0] [--cases 10] [--effects none,damper]
                                  [--cache DIR] [--out FILE.json]

Each case of the withheld-effect benchmark (``shm gap-benchmark``'s draw) is
simulated and identified once (its blocks kept in ``--cache``, reused on a
re-run), then diagnosed twice on the same blocks: with the fit's covariance as it
is (``fit.posterior_covariance``: ``(JᵀJ + P)⁻¹``, the priors' Gaussian
equivalents) and with the covariance before it, ``pinv(JᵀJ)`` (patched in), which
drops a near-null direction. Both enter the reported std and the evidence's
``½ ln det Σ``, so the verdicts, confidences and evidences of the two runs differ
only by that. Prints the cases whose verdict, confidence (> 0.005) or best-row
evidence moved, the largest std changes, and writes both benchmark reports
(``summarise``'s format, ``bench_diagnosis.py --markdown`` prints them).
"""

from __future__ import annotations

import argparse
import json
import pickle
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

import model.diagnosis.benchmark as bm
import model.diagnosis.fit as fit
from model.diagnosis.benchmark import BenchmarkConfig, draw_cases, summarise


def _pinv_covariance(J: np.ndarray, prior_precision: np.ndarray) -> np.ndarray:
    """The covariance before: pinv(JᵀJ), no prior."""
    return np.linalg.pinv(J.T @ J)


_REAL = (bm.simulate_case_records, bm.identify_case_blocks)  # before any patching


def _cached_blocks(cache: Path, case_id: int):
    """The benchmark's record and identification steps, through the case's cached blocks."""
    path = cache / f"case_{case_id:03d}.pkl"
    real_sim, real_ident = _REAL

    def sim(case, config):
        if path.exists():
            return [], [], 0.0
        return real_sim(case, config)

    def ident(records, conds, dt, config, prior_hz=None):
        if path.exists():
            return pickle.loads(path.read_bytes())
        blocks = real_ident(records, conds, dt, config, prior_hz)
        path.write_bytes(pickle.dumps(blocks))
        return blocks

    return sim, ident


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cases", type=int, default=10)
    ap.add_argument("--effects", default=None, help="comma-separated truths (default: all)")
    ap.add_argument("--cache", default="/tmp/posterior_std_blocks")
    ap.add_argument("--out", default="/tmp/posterior_std.json")
    args = ap.parse_args()
    cache = Path(args.cache)
    cache.mkdir(parents=True, exist_ok=True)
    config = BenchmarkConfig()
    effects = args.effects.split(",") if args.effects else None
    cases = draw_cases(args.cases, args.seed, effects)
    new_cov = fit.posterior_covariance
    res = {"new": [], "old": []}
    for case in cases:
        bm.simulate_case_records, bm.identify_case_blocks = _cached_blocks(cache, case.case_id)
        for which, cov in (("new", new_cov), ("old", _pinv_covariance)):
            fit.posterior_covariance = cov
            res[which].append(bm._run_case_star((case, config)))
        fit.posterior_covariance = new_cov
        a, b = res["new"][-1], res["old"][-1]
        moved = (
            a["named"] != b["named"]
            or abs(a["confidence"] - b["confidence"]) > 0.005
            or abs((a.get("evidence") or 0.0) - (b.get("evidence") or 0.0)) > 0.05
        )
        stds = "; ".join(
            f"{k} {v['fitted']:.3g}: ± {b['recovery'][k]['std']:.2g} → ± {v['std']:.2g}"
            f" ({v.get('status')})"
            for k, v in a.get("recovery", {}).items()
            if v.get("std") is not None and b["recovery"].get(k, {}).get("std") is not None
        )
        ev = (
            ""
            if a.get("evidence") is None
            else f"evidence {b['evidence']:.2f} → {a['evidence']:.2f}"
        )
        print(
            f"{'*' if moved else ' '} case {case.case_id:3d} {case.effect:20s} "
            f"named {b['named']} → {a['named']}, confidence {b['confidence']:.2f} → "
            f"{a['confidence']:.2f}, {ev}; {stds}",
            flush=True,
        )
        reps = {w: summarise(r, seed=args.seed, config=config) for w, r in res.items()}
        Path(args.out).write_text(json.dumps(reps, indent=1, default=float))


if __name__ == "__main__":
    main()
