"""Shape of IDENT's damping profiles on the benchmark's records, and where their
combination lands against the truth (docs/diagnosis.md, *Fit*: the damping likelihood).

For the ``none`` and ``aerodynamic_damping`` cases of the full withheld-effect run (the
same draw as ``bench_diagnosis.py --full``: every effect, ``--cases`` per effect), the
records are simulated and identified as in the benchmark. Per mode (both planes):

- the share of blocks whose 95 % profile interval closes below (two-sided); among the
  one-sided ones the share whose truth lies above their 95 % end; and the medians of
  ``(u95 − ζ_ml)/(ζ_ml − lo)`` (1 for a profile symmetric in ζ) and
  ``ln(u95/ζ_ml)/ln(ζ_ml/lo)`` (1 for one symmetric in ln ζ) over the two-sided blocks;
- the maximum-likelihood factor k in ``ζ = k ζ_truth`` per (case, mode, plane) under
  the diagnosis's likelihood (:class:`model.diagnosis.fit.DampingProfiles`), from the
  two-sided blocks alone and from all blocks: the median of ln k over cases and planes.

The truth's damping is Rayleigh ``α/(2ω) + βω/2`` plus the linearised drag's
``ρ C_D D U/(4π m f)`` (exact for the benchmark's truth, model/linear_response.py).

``--width-factors`` repeats the last column for other values of
``fit.CENSORED_WIDTH_FACTOR`` (how much wider than IDENT's its one-sided profiles are
taken), the calibration of that factor.

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python bench/damping_profile_shape.py --cases 10
    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python bench/damping_profile_shape.py --seed 1 \
        --width-factors 1 1.5 2
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.optimize import minimize_scalar

from model.diagnosis import fit, model_context
from model.diagnosis.benchmark import (
    BenchmarkConfig,
    benchmark_cable,
    draw_cases,
    identify_case_blocks,
    simulate_case_records,
)
from model.diagnosis.effects import aerodynamic_damping_ratio
from model.diagnosis.features import stack_features
from model.diagnosis.fit import DampingProfiles


def _ln_k(prof: DampingProfiles, zt: np.ndarray) -> float:
    def cost(lk: float) -> float:
        r, _ = prof.residuals(np.exp(lk) * zt)
        return 0.5 * float(r @ r)

    return float(minimize_scalar(cost, bounds=(-3.0, 3.0), method="bounded").x)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cases", type=int, default=10, help="cases per effect (as the full run)")
    ap.add_argument("--effects", default="none,aerodynamic_damping")
    ap.add_argument("--width-factors", type=float, nargs="*", default=[])
    args = ap.parse_args()
    widths = [fit.CENSORED_WIDTH_FACTOR, *args.width_factors]
    cfg = BenchmarkConfig()
    cable = benchmark_cable(cfg)
    ctx = model_context(cable, n_modes=cfg.n_modes, continuum=False)
    want = args.effects.split(",")
    stats: dict[int, dict[str, list]] = {
        n: {"two": [], "lin": [], "log": [], "k_two": [], "above": [], **{w: [] for w in widths}}
        for n in range(1, cfg.n_modes + 1)
    }
    for c in draw_cases(args.cases, args.seed):
        if c.effect not in want:
            continue
        records, conds, dt = simulate_case_records(c, cfg)
        blocks = identify_case_blocks(records, conds, dt, cfg, ctx.f0_out.tolist())
        o, _ = stack_features(blocks, n_max=cfg.n_modes)
        f0 = ctx.f0(o)
        w = 2 * np.pi * f0
        zt = c.inherent[0] / (2 * w) + c.inherent[1] * w / 2
        zt = zt + aerodynamic_damping_ratio(
            o, f0, c.params.get("C_D", 0.0), cfg.diameter_m, ctx.m_kg_per_m, ctx.inclination_rad
        )
        for n in range(1, cfg.n_modes + 1):
            for plane in (False, True):
                sel = (o.n == n) & (o.plane_out == plane) & (o.has_damping | o.has_bound)
                if not sel.any():
                    continue
                two = sel & o.has_damping
                s = stats[n]
                s["two"].append(two.sum() / sel.sum())
                ml, lo, hi = o.zeta[two], o.zeta_lower95[two], o.zeta_upper95[two]
                ok = (lo > 0) & (lo < ml) & (ml < hi)
                s["lin"] += list((hi[ok] - ml[ok]) / (ml[ok] - lo[ok]))
                s["log"] += list(np.log(hi[ok] / ml[ok]) / np.log(ml[ok] / lo[ok]))
                one = sel & o.has_bound & (o.zeta_ml < o.zeta_upper95)
                s["above"] += list(zt[one] > o.zeta_upper95[one])
                if two.any():
                    s["k_two"].append(_ln_k(DampingProfiles.of(o, two), zt[two]))
                for wf in widths:
                    fit.CENSORED_WIDTH_FACTOR = wf
                    s[wf].append(_ln_k(DampingProfiles.of(o, sel), zt[sel]))
                fit.CENSORED_WIDTH_FACTOR = widths[0]
        print(f"case {c.case_id} ({c.effect}) done", flush=True)
    print(
        "mode  two-sided  (u95-ml)/(ml-lo)  ln(u95/ml)/ln(ml/lo)  one-sided: truth>u95"
        + "  ln k: two-sided only"
        + "".join(f"  all, W={w:g}" for w in widths)
    )
    for n, s in stats.items():
        if not s[widths[0]]:
            continue
        med = lambda v: float(np.median(v)) if len(v) else float("nan")  # noqa: E731
        print(
            f"{n:4d}  {np.mean(s['two']):9.2f}  {med(s['lin']):16.2f}  {med(s['log']):20.2f}"
            f"  {np.mean(s['above']) if s['above'] else float('nan'):20.2f}"
            f"  {med(s['k_two']):+20.3f}" + "".join(f"  {med(s[w]):+10.3f}" for w in widths)
        )


if __name__ == "__main__":
    main()
