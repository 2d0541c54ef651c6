"""What the wind of each benchmark day tells of C_D (docs/diagnosis.md, Limits).

For the ``aerodynamic_damping`` cases of the full withheld-effect run (the same draw
as ``bench_diagnosis.py --full``: every effect, ``--cases`` per effect, so the case
ids and truths match its report), the records are simulated and identified as in the
benchmark, and a two-part drag is fitted with the diagnosis's likelihood
(``fit.fit_class``): ``ζ = C_mean ζ_a(Ū) + C_var (ζ_a(U) − ζ_a(Ū))``, ζ_a the
``aerodynamic_damping`` closed form at C_D = 1 and Ū the day's mean speed. The mean
part is what the inherent damping's ``ζ_low f1/f`` (and the plane asymmetry) sees, the
varying part is what the twin test (``condition_evidence``) asks for. Prints per case
the day's wind, both fitted parts with their std, the pull of ``C_var`` on the truth,
and the hour-to-hour change of ζ_a over one sd of U at modes 1-3 out of plane against
those modes' median per-block damping std.

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python bench/aero_wind_variation.py --cases 10
"""

from __future__ import annotations

import argparse

import numpy as np

from model.diagnosis import effects as fx
from model.diagnosis import model_context
from model.diagnosis.benchmark import (
    TRUTH_RANGES,
    BenchmarkConfig,
    benchmark_cable,
    draw_cases,
    simulate_case_blocks,
)
from model.diagnosis.features import stack_features
from model.diagnosis.fit import conditions_at_mean, fit_class

NAME = "_aero_mean_and_varying"


def _predict(ctx, obs, p):
    f = ctx.f0(obs)
    args = (ctx.diameter_m, ctx.m_kg_per_m, ctx.inclination_rad, ctx.rho_air)
    z_mean = fx.aerodynamic_damping_ratio(conditions_at_mean(obs, ["wind_speed_ms"]), f, 1.0, *args)
    z = fx.aerodynamic_damping_ratio(obs, f, 1.0, *args)
    return np.zeros(len(f)), p["C_mean"] * z_mean + p["C_var"] * (z - z_mean)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cases", type=int, default=10, help="cases per effect (as the full run)")
    args = ap.parse_args()
    cfg = BenchmarkConfig()
    cable = benchmark_cable(cfg)
    ctx = model_context(cable, n_modes=cfg.n_modes, continuum=False)
    fx.EFFECTS[NAME] = fx.Effect(
        name=NAME,
        parameters=(fx.Parameter("C_mean", "-", 0.0, 3.0), fx.Parameter("C_var", "-", -3.0, 6.0)),
        primary="damping",
        predict=_predict,
        key="C_var",
        signature="",
        starts=((0.5, 0.5), (1.2, 1.2)),
    )
    pulls = []
    try:
        cases = draw_cases(args.cases, args.seed, list(TRUTH_RANGES))
        for c in [c for c in cases if c.effect == "aerodynamic_damping"]:
            blocks = simulate_case_blocks(c, cfg, prior_hz=ctx.f0_out.tolist())
            obs, _ = stack_features(blocks, n_max=ctx.n_max)
            fit = fit_class(ctx, obs, [NAME])
            cd = c.params["C_D"]
            cv, sv = fit.params["C_var"], fit.param_std["C_var"]
            pulls.append((cv - cd) / sv)
            u = np.array([b.conditions.wind_speed_ms for b in blocks])
            zc = fx.aerodynamic_damping_ratio(
                obs, ctx.f0(obs), cd, ctx.diameter_m, ctx.m_kg_per_m, ctx.inclination_rad
            )
            per = []
            for n in (1, 2, 3):
                m = (obs.n == n) & obs.plane_out
                r = m & obs.has_damping
                dz = 100 * np.mean(zc[m] / obs.wind_ms[m]) * u.std()
                sd = 100 * np.median(obs.zeta_std[r]) if r.any() else float("nan")
                per.append(f"n={n}: {dz:.3f}/{sd:.2f} pp ({r.sum()}/{m.sum()} res.)")
            print(
                f"case {c.case_id} C_D {cd:.2f}  U {u.min():.1f}-{u.max():.1f} m/s sd {u.std():.1f}"
                f"  C_mean {fit.params['C_mean']:.2f} ± {fit.param_std['C_mean']:.2f}"
                f"  C_var {cv:.2f} ± {sv:.2f} (pull {pulls[-1]:+.2f})  Δζ_a(1 sd U)/std: "
                + ", ".join(per),
                flush=True,
            )
    finally:
        fx.EFFECTS.pop(NAME, None)
    print(f"pull of C_var: mean {np.mean(pulls):+.2f}, sd {np.std(pulls):.2f} ({len(pulls)} cases)")


if __name__ == "__main__":
    main()
