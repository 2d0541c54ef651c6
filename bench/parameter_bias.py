"""The fitted parameters' biases on the withheld-effect benchmark, traced noise-free
(docs/diagnosis.md, *h/pbias*).

For each case (seed-0 ids of :func:`model.diagnosis.benchmark.draw_cases`, 10 per
effect): the truth's records simulated and identified exactly as
:func:`model.diagnosis.benchmark.run_case` does (dewarped), then the effect's class
fitted (:func:`model.diagnosis.fit.fit_class`, the full-data fit the diagnosis reports)

- on the identified features (``ident``: the benchmark's ``truth -> fitted ± std``), and
- on *noise-free* features (``truth``): the same observations with every frequency and
  damping replaced by the truth model's own linearised pole (CORE :func:`model.modes.modes`
  of the case's ``build_model``, per block's temperature), the identification's stds and
  profile widths kept (every damping two-sided).

A bias on ``truth`` is the effect model's; one on ``ident`` only, the identification's.
``--by-mode`` prints per (plane, mode) the weighted mean of ``ln(f_id/f_truth)`` over the
blocks (with its standard error and as a fraction of the median block std), the median
``ζ_id/ζ_truth − 1`` of the resolved blocks, and the projection of the frequency pattern
on the bending signature (``½ k_n² ΔEI/T`` with a free scale): the ΔEI the identification
alone reads. ``--cache DIR`` keeps the identified blocks (a week's case is ≈ 20-40 s).

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python bench/parameter_bias.py --cases 40,46,10,50 --days 7
    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python bench/parameter_bias.py --cases 0,1 --days 7 \
        --by-mode
"""

from __future__ import annotations

import argparse
import math
import os
import pickle
from dataclasses import replace

import numpy as np

from model.diagnosis import model_context
from model.diagnosis.benchmark import (
    BenchmarkConfig,
    _truth_cable,
    _truth_model_kwargs,
    benchmark_cable,
    draw_cases,
    identify_case_blocks,
    simulate_case_records,
    truth_effect_values,
)
from model.diagnosis.features import ObservationSet, stack_features
from model.diagnosis.fit import fit_class
from model.dynamics import build_model
from model.modes import modes

_Z95, _Z99 = 1.959964, 2.575829


def case_blocks(case, cfg: BenchmarkConfig, cache: str | None):
    """The case's identified, dewarped blocks (as run_case makes them)."""
    path = None
    if cache:
        os.makedirs(cache, exist_ok=True)
        path = os.path.join(cache, f"blocks_{case.case_id}_{cfg.n_blocks}.pkl")
        if os.path.exists(path):
            with open(path, "rb") as fh:
                return pickle.load(fh)
    ctx = model_context(benchmark_cable(cfg), n_modes=cfg.n_modes, continuum=False)
    rec, conds, dt = simulate_case_records(case, cfg)
    blocks = identify_case_blocks(rec, conds, dt, cfg, prior_hz=ctx.f0_out.tolist())
    if path:
        with open(path, "wb") as fh:
            pickle.dump(blocks, fh)
    return blocks


class TruthPoles:
    """The truth model's linearised poles (natural frequency, damping ratio) per plane."""

    def __init__(self, case, cfg: BenchmarkConfig) -> None:
        self.case, self.cfg, self._cache = case, cfg, {}

    def __call__(self, temperature_c: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        case = self.case
        key = round(temperature_c, 9) if case.effect == "temperature_tension" else None
        if key not in self._cache:
            cable = _truth_cable(case, benchmark_cable(self.cfg))
            kw = _truth_model_kwargs(case, cable)
            if case.effect == "temperature_tension":
                kw["temperature_delta_k"] = case.params["alpha_fraction"] * (temperature_c - 20.0)
            md = modes(cable, self.cfg.n_modes, model=build_model(cable, **kw))
            self._cache[key] = {
                pl: (np.asarray(md.frequencies(pl)), np.asarray(md.damping(pl)))
                for pl in ("in", "out")
            }
        return self._cache[key]


def noise_free(obs: ObservationSet, poles: TruthPoles) -> ObservationSet:
    """``obs`` with every frequency and damping the truth's pole (stds and widths kept)."""
    f = np.empty(len(obs.n))
    z = np.empty(len(obs.n))
    for i in range(len(f)):
        p = poles(float(obs.temperature_c[i]))["out" if obs.plane_out[i] else "in"]
        f[i], z[i] = p[0][obs.n[i] - 1], p[1][obs.n[i] - 1]
    res = np.isfinite(obs.zeta)
    up = np.where(res, obs.zeta_upper95 - obs.zeta, obs.zeta_upper95 - obs.zeta_ml)
    up = np.where(np.isfinite(up) & (up > 0), up, 0.3 * z)
    lo = np.where(res, obs.zeta - obs.zeta_lower95, up)
    lo = np.minimum(np.where(np.isfinite(lo) & (lo > 0), lo, up), 0.95 * z)
    return replace(
        obs,
        f_hz=f,
        zeta=z,
        zeta_std=(up + lo) / (2 * _Z95),
        zeta_ml=z,
        zeta_lower95=z - lo,
        zeta_upper95=z + up,
        zeta_upper=z + up * _Z99 / _Z95,
    )


def _fit_line(case, fc, truth: dict[str, float]) -> str:
    parts = []
    for k, v in truth.items():
        got, sd = fc.params[k], fc.param_std[k]
        sys = fc.param_std_systematic.get(k)
        extra = f", of it systematic {sys:.2g}" if sys else ""
        parts.append(
            f"{k}: {v:.4g} -> {got:.4g} ± {sd:.2g}{extra} ({100 * (got / v - 1):+.2f} %, "
            f"{(got - v) / sd:+.1f} sd)"
        )
    return "  ".join(parts)


def by_mode(obs: ObservationSet, nf: ObservationSet, ctx) -> None:
    e = np.log(obs.f_hz / nf.f_hz)
    s = obs.f_std_hz / obs.f_hz
    zc = np.where(np.isfinite(obs.zeta), obs.zeta, obs.zeta_ml)
    print("  plane n  blocks  mean ln(f_id/f_truth) [ppm] ± se  /block std  resolved  dζ/ζ")
    rows = []
    for po in (False, True):
        for n in range(1, ctx.n_max + 1):
            m = (obs.plane_out == po) & (obs.n == n)
            if not np.any(m):
                continue
            w = 1 / s[m] ** 2
            mean, se = float(np.sum(w * e[m]) / np.sum(w)), float(math.sqrt(1 / np.sum(w)))
            r = m & np.isfinite(obs.zeta)
            dz = float(np.median(zc[r] / nf.zeta[r] - 1)) if np.any(r) else math.nan
            rows.append((n, mean, se))
            print(
                f"  {'out' if po else 'in':3s} {n:2d} {int(m.sum()):5d}  {1e6 * mean:+8.1f} ± "
                f"{1e6 * se:5.1f}  {mean / np.median(s[m]):+.3f}  {int(r.sum()):5d}  {dz:+.3f}"
            )
    n = np.array([r[0] for r in rows])
    b = np.array([r[1] for r in rows])
    se = np.array([r[2] for r in rows])
    k2 = ctx.bending_wavenumber_sq(n)
    A = np.column_stack([np.ones_like(b), 0.5 * k2 / ctx.tension_n]) / se[:, None]
    coef, *_ = np.linalg.lstsq(A, b / se, rcond=None)
    sd = math.sqrt(np.linalg.inv(A.T @ A)[1, 1])
    print(f"  on the bending signature: ΔEI = {coef[1]:+.0f} ± {sd:.0f} N m²")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", required=True, help="seed-0 case ids, e.g. 40,46,10,50")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--days", type=int, default=1)
    ap.add_argument("--cache", default=None)
    ap.add_argument("--by-mode", action="store_true")
    args = ap.parse_args()
    cases = draw_cases(10, args.seed)
    cfg = BenchmarkConfig(n_blocks=24 * args.days)
    cable = benchmark_cable(cfg)
    for cid in (int(x) for x in args.cases.split(",")):
        case = cases[cid]
        blocks = case_blocks(case, cfg, args.cache)
        ref = float(np.mean([b.conditions.temperature_c for b in blocks]))
        ctx = model_context(
            cable, n_modes=cfg.n_modes, reference_temperature_c=ref, continuum=False
        )
        obs, _ = stack_features(blocks, n_max=ctx.n_max)
        nf = noise_free(obs, TruthPoles(case, cfg))
        truth = truth_effect_values(case, cable)
        print(f"case {cid} ({case.effect}), {args.days} d:")
        if case.effect != "none":
            for name, o in (("ident", obs), ("truth", nf)):
                fc = fit_class(ctx, o, [case.effect])
                print(f"  {name}: {_fit_line(case, fc, truth)}", flush=True)
        if args.by_mode:
            by_mode(obs, nf, ctx)


if __name__ == "__main__":
    main()
