"""How far the held-out damping gap can shrink on the benchmark's records at all.

For the damping effects' cases of the full withheld-effect run (the same draw as
``bench_diagnosis.py --full``: every effect, ``--cases`` per effect), the records are
simulated and identified as in the benchmark, and the held-out damping gap of the
effect's row (its footprint and grouping, as ``diagnose_features`` takes them) is
computed for the calibrated baseline (before), the fitted effect (after) and the
truth's own damping (the floor: what an exact effect model would leave, the
identification's per-mode bias): Rayleigh plus the linearised drag for
``aerodynamic_damping``, CORE's complex poles of the truth model (both dashpots) for
``damper``. Prints the gaps and the shrink reached against the attainable
``1 − truth/before``.

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python bench/attainable_shrink.py --cases 10

``--cache DIR`` keeps each case's identified blocks there (pickled, ``s<seed>_c<id>.pkl``)
and reads them back on the next run: simulating and identifying is most of the cost.
"""

from __future__ import annotations

import argparse
import pickle
from dataclasses import replace
from pathlib import Path

import numpy as np

from model.diagnosis import model_context
from model.diagnosis.benchmark import (
    BenchmarkConfig,
    _truth_model_kwargs,
    benchmark_cable,
    draw_cases,
    identify_case_blocks,
    simulate_case_records,
)
from model.diagnosis.effects import aerodynamic_damping_ratio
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
from model.modes import modes


def truth_damping(case, cable, ctx, obs, cfg) -> np.ndarray:
    """The truth's damping ratio of every observation."""
    if case.effect == "damper":
        ms = modes(cable, cfg.n_modes, **_truth_model_kwargs(case, cable))
        z = {}
        for p in ("in", "out"):
            lam = np.array([m.pole for m in ms.modes if m.plane == p])
            z[p] = -lam.real / np.abs(lam)
        return np.where(obs.plane_out, z["out"][obs.n - 1], z["in"][obs.n - 1])
    f0 = ctx.f0(obs)
    w = 2 * np.pi * f0
    zt = case.inherent[0] / (2 * w) + case.inherent[1] * w / 2
    return zt + aerodynamic_damping_ratio(
        obs, f0, case.params.get("C_D", 0.0), cfg.diameter_m, ctx.m_kg_per_m, ctx.inclination_rad
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cases", type=int, default=10, help="cases per effect (as the full run)")
    ap.add_argument("--effects", default="aerodynamic_damping,damper")
    ap.add_argument("--cache", type=Path, help="directory of identified blocks (read/write)")
    ap.add_argument(
        "--excess",
        action="store_true",
        help="also print, per grouping, Σz² − n of the group means over its null sd √(2n), "
        "and the truth's mean squared signed root over the resolved profiles",
    )
    args = ap.parse_args()
    cfg = BenchmarkConfig()
    cable = benchmark_cable(cfg)
    want = args.effects.split(",")
    print("case effect: grouping, held-out damping gap before / after / truth [pp]; shrink")
    for case in draw_cases(args.cases, args.seed):
        if case.effect not in want:
            continue
        ctx0 = model_context(cable, n_modes=cfg.n_modes, continuum=False)
        path = args.cache / f"s{args.seed}_c{case.case_id}.pkl" if args.cache else None
        if path is not None and path.exists():
            with path.open("rb") as fh:
                _, ws = pickle.load(fh)
        else:
            records, conds, dt = simulate_case_records(case, cfg)
            ws = identify_case_blocks(records, conds, dt, cfg, ctx0.f0_out.tolist())
            if path is not None:
                path.parent.mkdir(parents=True, exist_ok=True)
                with path.open("wb") as fh:
                    pickle.dump((case, ws), fh)
        ref = float(np.mean([w.conditions.temperature_c for w in ws]))
        ctx = model_context(
            cable, n_modes=cfg.n_modes, reference_temperature_c=ref, continuum=False
        )
        obs, _ = stack_features(ws, n_max=ctx.n_max)
        classes = [(), (case.effect,)]
        full = {c: fit_class(ctx, obs, list(c)) for c in classes}
        zt_all = truth_damping(case, cable, ctx, obs, cfg)
        bins = condition_bins(obs)
        folds = time_folds(obs.start_s, cfg.n_folds)
        tau_d = damping_noise_by_mode(obs, _noise_groups(obs, folds, bins))
        held = {c: HeldOut(scale=tau_d) for c in classes}
        h_truth = HeldOut(scale=tau_d)
        all_w = np.arange(obs.n_windows)
        for fi, test_w in enumerate(folds):
            in_test = np.isin(obs.window, test_w)
            tr, te = obs.subset(np.setdiff1d(all_w, test_w)), obs.subset(test_w)
            gk = _group_keys(te, fi, tuple(b[in_test] for b in bins))
            base = None
            for c in classes:
                f = fit_class(ctx, tr, list(c), extra_starts=[full[c].x], only_extra_starts=True)
                base = f if not c else base
                _score(ctx, f, te, f.tau, held[c], gk, base)
            sel = te.has_damping | te.has_bound
            h_truth.add_profiles("damping", zt_all[in_test][sel], DampingProfiles.of(te), gk[sel])
        # the effect's footprint, as diagnose_features takes it (damping changes ≥ 10 %)
        fit_e = full[(case.effect,)]
        _, z = predict(ctx, fit_e, obs)
        _, z0 = predict(ctx, replace(fit_e, effects=()), obs)
        dz = np.abs(z - z0)
        on = dz >= 0.1 * dz.max()
        fp = frozenset(zip(obs.n[on].tolist(), obs.plane_out[on].astype(int).tolist(), strict=True))
        h0, h1 = held[()], held[(case.effect,)]
        g = max(GROUPINGS, key=lambda k: h0.gap("damping", k, fp) or 0.0)
        b, a, t = (h.gap("damping", g, fp) for h in (h0, h1, h_truth))

        def pct(x: float, before: float = b) -> str:
            return f"{100 * (1 - x / before):4.0f} %" if before else "   -"

        print(
            f"{case.case_id:2d} {case.effect}: grouping {g}, {b:.4f} / {a:.4f} / {t:.4f}; "
            f"reached {pct(a)}, attainable {pct(t)}",
            flush=True,
        )
        if args.excess:
            sel = obs.has_damping | obs.has_bound
            prof = DampingProfiles.of(obs)
            r, _ = prof.residuals(zt_all[sel])
            two = ~prof.censored
            t = np.array([tau_d.get(int(k), 1.0) for k in obs.n[sel]])
            print(
                f"     the truth's mean r² over the {two.sum()} resolved profiles: "
                f"{np.mean(r[two] ** 2):.2f} as IDENT's, {np.mean((r / t)[two] ** 2):.2f} "
                "with the noise scale by mode"
            )
            for k in GROUPINGS:
                cells = []
                for h in (h0, h1, h_truth):
                    mean, sd = h._group_means("damping", k, fp)
                    n = len(mean)
                    cells.append(f"{(np.sum((mean / sd) ** 2) - n) / np.sqrt(2 * n):+6.1f}")
                head = f"     grouping {k}: excess/√(2n) before / after / truth "
                print(head + " / ".join(cells))


if __name__ == "__main__":
    main()
