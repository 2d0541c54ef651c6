"""Where the damper's (c, a) recovery goes wrong on the benchmark (docs/diagnosis.md, Limits).

For the ``damper`` cases of the full withheld-effect run (the same draw as
``bench_diagnosis.py --full``: every effect, ``--cases`` per effect), the records are
simulated and identified as in the benchmark and compared with the truth's exact
poles (CORE's linearised chain with both dashpots and the case's Rayleigh damping,
complex eigenvalues):

- the identification's frequency and damping error per mode (weighted mean over the
  blocks minus the exact pole), out of plane;
- the damping "floor": ``sqrt(max(Σ z² − N, 0)/Σ w)`` over the N (mode, plane) pairs of
  the identified dampings' weighted means against the exact poles (what an exact
  effect model would still leave as held-out damping gap, in pp);
- the damper class fitted by the diagnosis's likelihood (``fit.fit_class``) on
  frequency and damping, on damping alone (frequency std × 100) and on frequency alone,
  with (c, a), their std and their correlation.

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python bench/damper_recovery.py --cases 10
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace

import numpy as np

from model.diagnosis import model_context
from model.diagnosis.benchmark import (
    TRUTH_RANGES,
    BenchmarkConfig,
    _truth_model_kwargs,
    benchmark_cable,
    draw_cases,
    simulate_case_blocks,
    truth_effect_values,
)
from model.diagnosis.features import stack_features
from model.diagnosis.fit import fit_class
from model.modes import modes


def truth_poles(cable, kwargs: dict, n_modes: int) -> dict[str, np.ndarray]:
    """The truth model's under-damped poles per plane, in order of frequency."""
    ms = modes(cable, n_modes, **kwargs)
    return {p: np.array([m.pole for m in ms.modes if m.plane == p]) for p in ("out", "in")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cases", type=int, default=10, help="cases per effect (as the full run)")
    args = ap.parse_args()
    cfg = BenchmarkConfig()
    cable = benchmark_cable(cfg)
    ctx = model_context(cable, n_modes=cfg.n_modes, continuum=False)
    cases = draw_cases(args.cases, args.seed, list(TRUTH_RANGES))
    for c in [c for c in cases if c.effect == "damper"]:
        blocks = simulate_case_blocks(c, cfg, prior_hz=ctx.f0_out.tolist())
        obs, _ = stack_features(blocks, n_max=ctx.n_max)
        poles = truth_poles(cable, _truth_model_kwargs(c, cable), cfg.n_modes)
        t = truth_effect_values(c, cable)
        print(f"case {c.case_id}: c {t['c_ns_per_m']:.3g} N s/m, a {t['a_m']:.3f} m")
        z2 = sw = 0.0
        npairs = 0
        rows = []
        for n in range(1, cfg.n_modes + 1):
            for plane, po in (("in", False), ("out", True)):
                lam = poles[plane][n - 1]
                f_t, z_t = abs(lam) / (2 * math.pi), -lam.real / abs(lam)
                m = (obs.n == n) & (obs.plane_out == po)
                wf = (obs.f_hz[m] / obs.f_std_hz[m]) ** 2
                f_id = math.exp(float(np.sum(wf * np.log(obs.f_hz[m])) / np.sum(wf)))
                r = m & obs.has_damping
                w = 1.0 / (100 * obs.zeta_std[r]) ** 2
                if r.any():
                    z_id = float(np.sum(w * 100 * obs.zeta[r]) / np.sum(w))
                    z2 += (z_id - 100 * z_t) ** 2 * float(np.sum(w))
                    sw += float(np.sum(w))
                    npairs += 1
                else:
                    z_id = math.nan
                if po:
                    rows.append(
                        f"n={n}: ζ {100 * z_t:.2f} %, f {100 * (f_id / f_t - 1):+.3f} %, "
                        f"ζ {100 * (z_id / (100 * z_t) - 1):+.1f} %"
                    )
        print("  identified − exact (out of plane): " + "; ".join(rows[:6]) + "; …")
        floor = math.sqrt(max(z2 - npairs, 0) / sw)
        print(f"  damping floor (identified vs exact poles): {floor:.4f} pp")
        for name, o in (
            ("frequency + damping", obs),
            ("damping only", replace(obs, f_std_hz=obs.f_std_hz * 100.0)),
            ("frequency only", replace(obs, zeta=obs.zeta * np.nan, zeta_upper=obs.zeta * np.nan)),
        ):
            f = fit_class(ctx, o, ["damper"])
            p, s = f.params, f.param_std
            print(
                f"  {name:20s} c {p['c_ns_per_m']:.3g} ± {s['c_ns_per_m']:.2g} "
                f"({p['c_ns_per_m'] / t['c_ns_per_m']:.2f}×), a {p['a_m']:.3f} ± {s['a_m']:.3f} m, "
                f"c·a {p['c_ns_per_m'] * p['a_m'] / (t['c_ns_per_m'] * t['a_m']):.2f}×, "
                f"corr(c, a) {f.max_corr_within:.2f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
