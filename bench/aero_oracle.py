"""What limits aerodynamic_damping's held-out shrink and biases its C_D: an oracle trace.

For the benchmark's ``aerodynamic_damping`` cases (the full run's draw, ``--cases`` per
effect), the records are simulated and identified as in the benchmark (``--days D`` for
D days of hourly blocks; ``--cache DIR`` keeps the identified blocks), and per case:

- **form**: the truth's own damping, the poles of the truth model (the 51-node chain,
  Rayleigh, the linearised drag's 3×3 blocks on the per-node tangents for each block's
  mean wind; ``trapezoid_modes``' continuous poles, each pair of mode n assigned to the
  planes by its larger share of modal energy) against the effect model at the true C_D
  (:func:`model.diagnosis.effects.aerodynamic_damping_ratio`, one inclination): the sum
  of the added damping per plane over every observation;
- **identification**: the maximum-likelihood ``k`` in ``ζ = k ζ_truth(poles)`` from
  every block's profile (censored ones included, as the fit takes them:
  :class:`model.diagnosis.fit.DampingProfiles`), per mode group, plane and wind-speed
  tercile (calm / mid / windy): a ``k`` falling with the wind compresses the damping's
  rise with U, which is what C_D is read from; and in the norte's blocks (where the
  poles and the effect model split the planes differently) ``k`` against either form;
- **held-out gap** (the diagnosis's folds, footprint and grouping): before (baseline),
  after (C_D fitted), after with C_D held at the truth (the calibration refitted on
  each fold), after with the poles' form (a free factor ``k`` on the poles' added
  damping), and the truth's damping itself (no calibration; the identification's
  per-mode bias the calibration cannot take), with each grouping's ``Σz² − n`` over its
  null sd ``√(2n)`` in brackets;
- C_D fitted with the censored width factor at ``--width-factor`` (default: the fit's).

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python bench/aero_oracle.py --days 7 --cache /tmp/aero

docs/diagnosis.md, *h/aero*.
"""

from __future__ import annotations

import argparse
import math
import pickle
from dataclasses import replace
from pathlib import Path

import numpy as np

import model.diagnosis.fit as fit_mod
from model.diagnosis import effects as eff
from model.diagnosis import model_context
from model.diagnosis.benchmark import (
    BenchmarkConfig,
    _truth_model_kwargs,
    benchmark_cable,
    draw_cases,
    identify_case_blocks,
    simulate_case_records,
)
from model.diagnosis.features import stack_features
from model.diagnosis.fit import (
    GROUPINGS,
    DampingProfiles,
    HeldOut,
    _group_keys,
    _noise_groups,
    _score,
    condition_bins,
    damping_noise_by_mode,
    fit_class,
    predict,
    time_folds,
)
from model.dynamics import build_model
from model.linear_response import trapezoid_modes
from model.wind import WindScenario, wind_load


def pole_table(case, cable, cfg, obs, n_max, C_D):
    """(U, direction) -> ζ[n − 1, plane] of the truth model's poles at that mean wind."""
    model = build_model(cable, **_truth_model_kwargs(case, cable))
    th = cable.inclination_rad
    e_in = np.array([-math.sin(th), math.cos(th), 0.0])
    out = {}
    for U, d in sorted(set(zip(obs.wind_ms.tolist(), obs.wind_dir_deg.tolist(), strict=True))):
        sc = WindScenario(U_ms=U, direction_deg=d, C_D=C_D, D_m=cfg.diameter_m, TI=0.0)
        tm = trapezoid_modes(model, cfg.dt_s, wind_load(model, sc).aerodynamic_damping_blocks())
        S = tm.shape_u.reshape(-1, 3, tm.poles.size)
        e_i = np.sum(np.abs(np.einsum("njk,j->nk", S, e_in)) ** 2, axis=0)
        e_o = np.sum(np.abs(S[:, 2, :]) ** 2, axis=0)
        frac = e_o / (e_i + e_o)
        z = -tm.poles.real / np.abs(tm.poles)
        pairs = np.argsort(np.abs(tm.poles))[: 2 * n_max].reshape(n_max, 2)
        pairs = np.take_along_axis(pairs, np.argsort(frac[pairs], axis=1), axis=1)
        out[(U, d)] = z[pairs]
    return out


def lookup(tab, obs) -> np.ndarray:
    keys = zip(obs.wind_ms, obs.wind_dir_deg, obs.n, obs.plane_out, strict=True)
    return np.array([tab[(U, d)][n - 1, int(p)] for U, d, n, p in keys])


def ml_ratio(prof: DampingProfiles, zt: np.ndarray) -> float:
    ks = np.exp(np.linspace(-0.6, 0.6, 241))
    return float(ks[int(np.argmin([np.sum(prof.residuals(k * zt)[0] ** 2) for k in ks]))])


def blocks_of(case, cfg, ctx0, cache: Path | None, days: int):
    path = cache / f"d{days}_c{case.case_id}.pkl" if cache else None
    if path is not None and path.exists():
        with path.open("rb") as fh:
            return pickle.load(fh)[1]
    records, conds, dt = simulate_case_records(case, cfg)
    ws = identify_case_blocks(records, conds, dt, cfg, ctx0.f0_out.tolist())
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("wb") as fh:
            pickle.dump((case, ws, dt), fh)
    return ws


def trace(case, cable, cfg, ws) -> None:
    ref = float(np.mean([w.conditions.temperature_c for w in ws]))
    ctx = model_context(cable, n_modes=cfg.n_modes, reference_temperature_c=ref, continuum=False)
    obs, _ = stack_features(ws, n_max=ctx.n_max)
    C_D = case.params["C_D"]
    tab = pole_table(case, cable, cfg, obs, ctx.n_max, C_D)
    tab0 = pole_table(case, cable, cfg, obs, ctx.n_max, 1e-9)
    f0 = ctx.f0(obs)
    w = 2 * np.pi * f0
    z_inh = case.inherent[0] / (2 * w) + case.inherent[1] * w / 2
    aero_model = eff.aerodynamic_damping_ratio(
        obs, f0, C_D, cfg.diameter_m, ctx.m_kg_per_m, ctx.inclination_rad
    )
    z_model = z_inh + aero_model
    z_poles = lookup(tab, obs)
    aero_poles = z_poles - lookup(tab0, obs)
    U = np.array([x.conditions.wind_speed_ms for x in ws])
    print(
        f"case {case.case_id}: C_D {C_D:.3f}, {len(ws)} blocks, hourly U {U.min():.1f}-"
        f"{U.max():.1f} m/s (sd {U.std():.2f})"
    )
    form = [
        aero_poles[obs.plane_out == p].sum() / aero_model[obs.plane_out == p].sum() for p in (0, 1)
    ]
    print(
        f"  form: added damping, truth's poles / effect model: in {form[0]:.3f}, out {form[1]:.3f}"
    )
    sel = obs.has_damping | obs.has_bound
    edges = np.quantile(obs.wind_ms, [1 / 3, 2 / 3])
    terc = np.searchsorted(edges, obs.wind_ms)
    cells = []
    for lo, hi in ((1, 1), (2, 3), (4, 8), (9, 14)):
        for p in (0, 1):
            ks = []
            for t in range(3):
                m = sel & (obs.n >= lo) & (obs.n <= hi) & (obs.plane_out == p) & (terc == t)
                ks.append(f"{ml_ratio(DampingProfiles.of(obs, m), z_poles[m]):.2f}")
            cells.append(f"{lo}-{hi}{'o' if p else 'i'} " + "/".join(ks))
    print(f"  identification k (calm/mid/windy, U terciles at {edges[0]:.1f}, {edges[1]:.1f} m/s):")
    print("    " + "  ".join(cells))
    # which form the per-axis identification follows: in a norte (U > 8 m/s from < 70°) the
    # degenerate pairs (n ≥ 2) are along/across U_n, and the poles split the planes apart
    norte = sel & (obs.wind_ms > 8.0) & (obs.wind_dir_deg < 70.0) & (obs.n >= 2) & (obs.n <= 8)
    cells = []
    for p in (0, 1):
        m = norte & (obs.plane_out == p)
        if m.sum() >= 20:
            prof = DampingProfiles.of(obs, m)
            cells.append(
                f"{'out' if p else 'in'} (N {m.sum()}) poles {ml_ratio(prof, z_poles[m]):.3f}, "
                f"effect model {ml_ratio(prof, z_model[m]):.3f}"
            )
    if cells:
        print("  norte blocks, modes 2-8, identification k against: " + "; ".join(cells))

    def _poles_effect(_ctx, o, p):
        return np.zeros(len(o.n)), p["k"] * (lookup(tab, o) - lookup(tab0, o))

    eff.EFFECTS["_aero_true"] = replace(
        eff.EFFECTS["aerodynamic_damping"],
        name="_aero_true",
        parameters=(eff.Parameter("C_D", "-", C_D * (1 - 1e-7), C_D * (1 + 1e-7)),),
        starts=((C_D,),),
    )
    eff.EFFECTS["_aero_poles"] = replace(
        eff.EFFECTS["aerodynamic_damping"],
        name="_aero_poles",
        parameters=(eff.Parameter("k", "-", 0.0, 3.0),),
        predict=_poles_effect,
        key="k",
        starts=((1.0,),),
    )
    try:
        classes = [(), ("aerodynamic_damping",), ("_aero_true",), ("_aero_poles",)]
        full = {c: fit_class(ctx, obs, list(c)) for c in classes}
        bins = condition_bins(obs)
        folds = time_folds(obs.start_s, cfg.n_folds)
        tau_d = damping_noise_by_mode(obs, _noise_groups(obs, folds, bins))
        held = {c: HeldOut(scale=tau_d) for c in classes}
        h_model, h_poles = HeldOut(scale=tau_d), HeldOut(scale=tau_d)
        all_w = np.arange(obs.n_windows)
        fold_cd = []
        for fi, test_w in enumerate(folds):
            in_test = np.isin(obs.window, test_w)
            tr, te = obs.subset(np.setdiff1d(all_w, test_w)), obs.subset(test_w)
            gk = _group_keys(te, fi, tuple(b[in_test] for b in bins))
            base = None
            for c in classes:
                f = fit_class(ctx, tr, list(c), extra_starts=[full[c].x], only_extra_starts=True)
                base = f if not c else base
                _score(ctx, f, te, f.tau, held[c], gk, base)
                if c == ("aerodynamic_damping",):
                    fold_cd.append(f"{f.params['C_D']:.3f}")
            s = te.has_damping | te.has_bound
            prof = DampingProfiles.of(te)
            h_model.add_profiles("damping", z_model[in_test][s], prof, gk[s])
            h_poles.add_profiles("damping", z_poles[in_test][s], prof, gk[s])
    finally:
        eff.EFFECTS.pop("_aero_true", None)
        eff.EFFECTS.pop("_aero_poles", None)
    fe, fp_ = full[("aerodynamic_damping",)], full[("_aero_poles",)]
    print(
        f"  C_D fitted {fe.params['C_D']:.3f} ± {fe.param_std['C_D']:.3f} "
        f"({fe.params['C_D'] / C_D:.2f}x; folds {', '.join(fold_cd)}); poles' form: "
        f"k = {fp_.params['k']:.3f} ± {fp_.param_std['k']:.3f}"
    )
    _, z = predict(ctx, fe, obs)
    _, z0 = predict(ctx, replace(fe, effects=()), obs)
    dz = np.abs(z - z0)
    on = dz >= 0.1 * dz.max()
    fp = frozenset(zip(obs.n[on].tolist(), obs.plane_out[on].astype(int).tolist(), strict=True))
    h0 = held[()]
    g = max(GROUPINGS, key=lambda k: h0.gap("damping", k, fp) or 0.0)
    names = ("before", "after", "C_D true", "poles' form", "truth (model)", "truth (poles)")
    hs = [held[c] for c in classes] + [h_model, h_poles]
    before = h0.gap("damping", g, fp)
    cells = []
    for name, h in zip(names, hs, strict=True):
        gap = h.gap("damping", g, fp)
        mean, sd = h._group_means("damping", g, fp)
        exc = (np.sum((mean / sd) ** 2) - len(mean)) / math.sqrt(2 * len(mean))
        shr = f", {100 * (1 - gap / before):.0f} %" if before and h is not h0 else ""
        cells.append(f"{name} {gap:.4f} ({exc:+.1f}{shr})")
    print(f"  held-out damping gap [pp], grouping {g}: " + "; ".join(cells), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cases", type=int, default=10, help="cases per effect (as the full run)")
    ap.add_argument("--days", type=int, default=1)
    ap.add_argument("--only", help="comma-separated case ids")
    ap.add_argument("--cache", type=Path, help="directory of identified blocks (read/write)")
    ap.add_argument("--width-factor", type=float, help="CENSORED_WIDTH_FACTOR to use")
    args = ap.parse_args()
    if args.width_factor is not None:
        fit_mod.CENSORED_WIDTH_FACTOR = args.width_factor
    cfg = BenchmarkConfig(n_blocks=24 * args.days)
    cable = benchmark_cable(cfg)
    ctx0 = model_context(cable, n_modes=cfg.n_modes, continuum=False)
    only = {int(x) for x in args.only.split(",")} if args.only else None
    for case in draw_cases(args.cases, args.seed):
        if case.effect != "aerodynamic_damping" or (only and case.case_id not in only):
            continue
        trace(case, cable, cfg, blocks_of(case, cfg, ctx0, args.cache, args.days))


if __name__ == "__main__":
    main()
