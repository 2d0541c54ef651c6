"""The series' f0 profile (``model.harmonic_series._profile_f0``) against the grid it
replaced and a long reference (issue 3, h/profile).

Runs ``identify_modes`` on the peer table's records (axes y, z, eight modes, the model
prior with its std, ``f_max_hz`` 13; ``--three-axis``: the three-axis records of
``bench_identification.py --compare-modes``, without a prior and with the model prior,
no prior std) with ``_profile_f0`` wrapped: at each call the grid before h/profile
(:func:`old_profile_f0`, a1 ± 1-4 Fisher stds and 7 points over the range, ten plain
LM steps each; its answer is the one returned, so the records follow today's path up to
the call), the new walk (:func:`model.harmonic_series._profile_f0`) and the dense
converged reference (:func:`model.harmonic_series._profile_f0_dense`) are all computed
on the same fit. Prints per (ζ, windows) the calls, how often the old grid's points
found a better optimum (its ``best`` replacement; core or range point), how often its
95 % set or the reference's was not one interval (a second region below the level),
the std ratios to the reference (5 / 50 / 95 % and the largest |ln ratio|; also of the
std the answer uses, the larger of the Fisher std and the profile's), the infinite-std
disagreements, the new's refits per call and the CPU time of the old and the new per call
(``time.process_time``, the same fits, interleaved).

    PYTHONPATH=. OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 .venv/bin/python \\
        bench/f0_profile_study.py --zetas 0.02,0.078 --windows 1,4 --seeds 100-119
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import time
from collections import defaultdict

import numpy as np

import model.harmonic_series as hs
from model import identification as ident
from model.synthetic import synthetic_windows

sys.path.insert(0, "bench")

import bench_identification as bi

_OLD_STEPS = np.array([-4.0, -3.0, -2.0, -1.0, 1.0, 2.0, 3.0, 4.0])


def old_profile_f0(score, p, nll, bounds, lim, free, a1_range, info: dict) -> tuple:
    """``_profile_f0`` as of 6ada086 (the same arithmetic), recording in ``info`` which
    points replaced the optimum and whether its 95 % set was one interval."""
    lo, hi = a1_range

    def cov_at(q):
        fm = free.astype(float)
        F = score(q)[2] * fm[:, None] * fm[None, :] + np.diag(1.0 - fm)
        return ident._inverse(F[None])[0]

    cov = cov_at(p)
    sd_f = math.sqrt(max(cov[0, 0], 1e-30))
    core = np.clip(p[0] + sd_f * _OLD_STEPS, lo, hi)
    grid = np.unique(np.clip(np.concatenate([core, np.linspace(lo, hi, 7)]), lo, hi))
    fr = free.copy()
    fr[0] = False
    prof = np.empty(grid.size)
    best = (nll, p)
    info["replaced_by"] = None
    for i, a1 in enumerate(grid):
        q = p.copy()
        q[0] = a1
        q, v, _, _ = ident._levenberg_marquardt(score, q, lim, bounds, fr, 10)
        prof[i] = v
        if v < best[0] - 0.5:
            best = (v, q)
            info["replaced_by"] = "core" if np.any(np.isclose(core, a1)) else "range"
    if best[1] is not p:
        p, nll, _, _ = ident._levenberg_marquardt(score, best[1], lim, bounds, free, 30)
        cov = cov_at(p)
    a = np.concatenate([grid, [p[0]]])
    v = np.concatenate([prof, [nll]])
    order = np.argsort(a)
    a, v = a[order], v[order] - min(nll, float(prof.min()))
    inside = np.nonzero(v < 1.920729)[0]
    info["split"] = bool(inside.size and inside[-1] - inside[0] + 1 != inside.size)
    if inside[0] == 0 or inside[-1] == a.size - 1:
        return p, nll, cov, math.inf
    i, j = inside[0], inside[-1]
    t_lo = (1.920729 - v[i]) / (v[i - 1] - v[i])
    t_hi = (1.920729 - v[j]) / (v[j + 1] - v[j])
    a_lo = a[i] + t_lo * (a[i - 1] - a[i])
    a_hi = a[j] + t_hi * (a[j + 1] - a[j])
    return p, nll, cov, 0.5 * (a_hi - a_lo) / 1.96


def _ratio(x: float, ref: float) -> float:
    if math.isinf(x) and math.isinf(ref):
        return 1.0
    if math.isinf(x) or math.isinf(ref):
        return math.nan
    return x / ref


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--zetas", default="0.02,0.078")
    ap.add_argument("--windows", default="1,4")
    ap.add_argument("--seeds", default="100-119", help="first-last")
    ap.add_argument("--three-axis", action="store_true")
    ap.add_argument("--no-reference", action="store_true", help="old vs new only")
    ap.add_argument("--verbose", action="store_true", help="one line per call")
    ap.add_argument(
        "--set", action="append", default=[], metavar="NAME=VALUE",
        help="a constant of model.harmonic_series for the new profile (variants)",
    )  # fmt: skip
    args = ap.parse_args()
    logging.disable(logging.WARNING)
    s0, s1 = (int(v) for v in args.seeds.split("-"))
    for kv in args.set:
        name, value = kv.split("=")
        setattr(hs, name, type(getattr(hs, name))(value))
    new_fn = hs._profile_f0
    lm = ident._levenberg_marquardt
    n_lm = [0]

    def counted(*a, **k):
        n_lm[0] += 1
        return lm(*a, **k)

    rows: dict = defaultdict(list)
    key = [None]

    def wrapped(score, p, nll, bounds, lim, free, a1_range):
        info: dict = {}
        t0 = time.process_time()
        res = old_profile_f0(score, p, nll, bounds, lim, free, a1_range, info)
        n_lm[0] = 0
        ident._levenberg_marquardt = counted
        t1 = time.process_time()
        new = new_fn(score, p, nll, bounds, lim, free, a1_range)
        t2 = time.process_time()
        ident._levenberg_marquardt = lm
        info["points"] = n_lm[0]
        ref = math.nan
        if not args.no_reference:
            ref, ref_min = hs._profile_f0_dense(score, p, nll, bounds, lim, free, a1_range)
            info["drop"] = nll - ref_min
        t3 = time.process_time()
        fm = free.astype(float)
        F = score(p)[2] * fm[:, None] * fm[None, :] + np.diag(1.0 - fm)
        sd_f = math.sqrt(ident._inverse(F[None])[0][0, 0])
        info.update(
            old=res[3], new=new[3], ref=ref, fisher=sd_f, t_old=t1 - t0, t_new=t2 - t1,
            moved=abs(new[0][0] - res[0][0]) / sd_f,
        )  # fmt: skip
        rows[key[0]].append(info)
        if args.verbose:
            print(
                f"  {key[0]}: fisher {sd_f:.4g} old {res[3]:.4g} new {new[3]:.4g} ref {ref:.4g}"
                f" (ref {t3 - t2:.2f} s, its profile {info.get('drop', 0):.3g} below the optimum)"
            )
        return res

    hs._profile_f0 = wrapped
    for zeta in (float(v) for v in args.zetas.split(",")):
        for nw in (int(v) for v in args.windows.split(",")):
            key[0] = (zeta, nw)
            for s in range(s0, s1 + 1):
                if args.three_axis:
                    r = synthetic_windows(
                        bi.CABLE, n_windows=nw, axes=("x", "y", "z"), damping=zeta, seed=s
                    )
                    for prior in (None, bi.model_prior(r.true_frequencies_hz["z"], s)):
                        ident.identify_modes(
                            r.windows, bi.FS, r.axes, start_s=r.start_s, prior_hz=prior
                        )
                else:
                    r = synthetic_windows(
                        bi.CABLE, n_windows=nw, axes=("y", "z"), damping=zeta, n_modes=8, seed=s
                    )
                    bi._ident(r, bi.model_prior(r.true_frequencies_hz["z"], s))
            rs = rows[key[0]]
            if not rs:
                print(f"zeta {zeta} {nw} win: no profile calls")
                continue
            rep = defaultdict(int)
            for x in rs:
                rep[x["replaced_by"]] += 1
            q = {}
            for x in rs:  # the std the answer uses: the larger of Fisher's and the profile's
                for name in ("old", "new", "ref"):
                    x[name + "*"] = max(x[name], x["fisher"])
            for name in ("old", "new", "fisher", "old*", "new*"):
                rat = np.array([_ratio(x[name], x["ref*" if "*" in name else "ref"]) for x in rs])
                fin = rat[np.isfinite(rat)]
                q[name] = (
                    np.percentile(fin, [5, 50, 95]) if fin.size else [math.nan] * 3,
                    float(np.max(np.abs(np.log(fin)))) if fin.size else math.nan,
                    int(np.sum(np.isnan(rat))),
                )
            t_old = sum(x["t_old"] for x in rs)
            t_new = sum(x["t_new"] for x in rs)
            n_inf = sum(math.isinf(x["ref"]) for x in rs)
            print(
                f"zeta {zeta} {nw} win: {len(rs)} calls ({n_inf} with the reference inf); "
                f"old grid's better optimum: {rep['core']} core, {rep['range']} range point; "
                f"old 95 % set split: {sum(x['split'] for x in rs)}; new optimum moved up to "
                f"{max(x['moved'] for x in rs):.2g} Fisher std"
            )
            clean = [x for x in rs if x.get("drop", 0.0) < 0.05]
            rat = np.array([_ratio(x["new"], x["ref"]) for x in clean])
            fin = rat[np.isfinite(rat)]
            if fin.size and len(clean) < len(rs):
                print(
                    f"    new/ref where the reference's profile is < 0.05 below the optimum "
                    f"({len(clean)} calls): {fin.min():.3f}-{fin.max():.3f}; the others' "
                    f"reference went {min(x['drop'] for x in rs if x not in clean):.2f}-"
                    f"{max(x['drop'] for x in rs if x not in clean):.2f} below it"
                )
            for name, (pc, mx, nan) in q.items():
                label = f"{name[:-1]} answer's" if "*" in name else name
                print(
                    f"    {label:6s}/ref std: 5/50/95 % {pc[0]:.3f} {pc[1]:.3f} {pc[2]:.3f}, "
                    f"max |ln| {mx:.3f}, finite/inf disagreements {nan}"
                )
            print(
                f"    time per call: old {1e3 * t_old / len(rs):.2f} ms, new "
                f"{1e3 * t_new / len(rs):.2f} ms ({t_old / t_new:.2f} x); the new's refits "
                f"per call {np.mean([x['points'] for x in rs]):.1f} (at most "
                f"{max(x['points'] for x in rs)})"
            )


if __name__ == "__main__":
    main()
