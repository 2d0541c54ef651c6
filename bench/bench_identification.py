"""Identification: accuracy and speed, ours against pyOMA2 (FDD, EFDD, SSI-cov) and KOMA (covssi).

Records: ``model.synthetic.synthetic_windows`` of the seed's cable, 60 Hz,
16-s windows, SNR 20 dB, sensor at 2 m, axes y and z (pyOMA2's EFDD needs
two channels), white modal excitation; 20 seeds x {1, 4} contiguous windows
x ζ in {0.3, 0.5, 2, 7.8} %. Scored on modes 2-5 (their true frequencies are
the same on y and z to 0.1 mHz), z axis for us.

Every method gets the same prior frequencies (``--prior model``, the default):
``f_prior,n = f_true,n (1 + ε_c)(1 + ε_n)`` with ``ε_c ~ N(0, 1 %)`` per record
(mass and tension known to 1-2 % before calibration, f ∝ sqrt(T/m)) and
``ε_n ~ N(0, 0.2 %)`` per mode (dispersion the model misses), drawn from the
record's seed — what the service passes (the cable model's frequencies), never
exact. ``--prior truth`` hands every method the true frequencies instead (the
older table): an estimator that returns its prior then scores the prior, not a
measurement. The peers pick their modes next to the prior (pyOMA2
``mpe(sel_freq=...)``; KOMA: the stable poles within ±3 % of it, median), and 4
contiguous windows are given to them as one 64-s record (contiguous, so no
joints). Ours gets the same prior as ``prior_hz``, and the windows with their
start times, and (``--prior-rel-std``, default :data:`PRIOR_REL_STD`) the prior's
own spread as ``prior_rel_std``: information the peers have no way to use
(broad modes only: ``model.harmonic_series.series_joint_fit``); ``--prior-rel-std
0`` withholds it, other values show what a misspecified std does. A mode a
method does not return counts as not found. The targets table at the top is
blind (no prior).

    PYTHONPATH=. .venv/bin/python bench/bench_identification.py [--seeds 20] [--quick]
        [--no-targets] [--zetas 0.003,0.005] [--windows 1] [--methods ours,ssicov]
        [--prior model|truth] [--prior-rel-std 0.0102] [--coverage]
    PYTHONPATH=. .venv/bin/python bench/bench_identification.py --crb
    PYTHONPATH=. .venv/bin/python bench/bench_identification.py --timing-only \
        [--compare F] [--stages]
    PYTHONPATH=. .venv/bin/python bench/bench_identification.py --jit
    PYTHONPATH=. .venv/bin/python bench/bench_identification.py --compare-modes OLD.py
    PYTHONPATH=. .venv/bin/python bench/bench_identification.py --compare-modes OLD_DIR \
        --zetas 0.02,0.078 [--windows 1,4] [--seeds 4] [--runs 3] [--peer-records]
        (OLD_DIR: ``git archive REV model | tar -x -C D`` then D/model; broad-mode records,
        prior and none, and the joint fit's time)

Prints one table row per (method, ζ, windows): median |f error| [mHz] and in
units of the floor sqrt(ζ f/(2π T)), median |ζ error| / ζ over the cases
where a damping number is reported with its Monte-Carlo noise (bootstrap
std of that median), the share of cases with a number, and the time per
16-s window. Needs the optional extra ``peers``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import logging
import math
import time
import warnings

import numpy as np

from model.cable import preset
from model.identification import frequency_floor_hz, identify_modes
from model.synthetic import synthetic_windows

CABLE = preset("papaloapan-sh7-c12")
FS = 60.0
MODES = (2, 3, 4, 5)


PRIOR_SCALE_SD = 0.01
"""Std of the prior's common factor per record (mass/tension known to ~1-2 %)."""
PRIOR_MODE_SD = 0.002
"""Std of the prior's per-mode factor (dispersion the cable model does not capture)."""


def model_prior(truth: np.ndarray, seed: int) -> np.ndarray:
    """The prior every method gets: ``f_true,n (1 + ε_c)(1 + ε_n)``, drawn from ``seed``.

    ``ε_c ~ N(0, PRIOR_SCALE_SD)`` once per record, ``ε_n ~ N(0, PRIOR_MODE_SD)``
    per mode; the stream is the record's seed (and a fixed tag), so every method
    and every run sees the same prior for the same record.
    """
    rng = np.random.default_rng([int(seed), 20261213])
    eps_c = rng.normal(0.0, PRIOR_SCALE_SD)
    eps_n = rng.normal(0.0, PRIOR_MODE_SD, np.size(truth))
    return np.asarray(truth, dtype=float) * (1.0 + eps_c) * (1.0 + eps_n)


PRIOR_REL_STD = math.hypot(PRIOR_SCALE_SD, PRIOR_MODE_SD)
"""The prior's own relative 1σ, sqrt(1² + 0.2²) % ≈ 1.02 %: ours is told it (``prior_rel_std``)."""

_OURS = {"prior_rel_std": PRIOR_REL_STD}
"""Options of our runs set from the command line (``--prior-rel-std``)."""


def _ident(rec, prior):
    rel = _OURS["prior_rel_std"] if prior is not None else None
    return identify_modes(
        rec.windows, FS, rec.axes, f_max_hz=13.0, start_s=rec.start_s, prior_hz=prior,
        prior_rel_std=rel or None,
    )  # fmt: skip


def ours(rec, prior):
    ident = _ident(rec, prior)
    out = {}
    for m in ident.by_axis("z"):
        if m.n in MODES:
            out[m.n] = (m.frequency_hz, m.damping_ratio, m.frequency_std_hz, m.damping_std)
    return out


def ours_ml(rec, prior):
    """Our ML damping (runs to the search range's lower edge when the likelihood is flat)."""
    ident = _ident(rec, prior)
    return {m.n: (m.frequency_hz, m.damping_ml) for m in ident.by_axis("z") if m.n in MODES}


def ours_half_power(rec, prior):
    """The seed's estimator as we report it (leakage-corrected, or no number)."""
    ident = _ident(rec, prior)
    return {m.n: (m.frequency_hz, m.half_power_damping) for m in ident.by_axis("z") if m.n in MODES}


def seed_half_power(rec, prior):
    """The seed's estimator as the seed used it: raw half-power on the averaged periodogram."""
    ident = _ident(rec, prior)
    return {m.n: (m.frequency_hz, m.half_power_raw) for m in ident.by_axis("z") if m.n in MODES}


def _joined(rec) -> np.ndarray:
    return np.concatenate(rec.windows, axis=1).T  # (n_samples, channels)


def pyoma(rec, prior, algo: str):
    from pyoma2.algorithms import EFDD, FDD, SSI
    from pyoma2.setup import SingleSetup

    data = _joined(rec)
    sel = [float(prior[n - 1]) for n in MODES]
    with (
        contextlib.redirect_stdout(io.StringIO()),
        contextlib.redirect_stderr(io.StringIO()),
        warnings.catch_warnings(),
    ):
        warnings.simplefilter("ignore")
        ss = SingleSetup(data, fs=FS)
        if algo == "FDD":
            a = FDD(name="a", nxseg=960, method_SD="per", pov=0.5)
        elif algo == "EFDD":
            a = EFDD(name="a", nxseg=960, method_SD="cor")
        else:
            a = SSI(
                name="a",
                br=40,
                ordmin=2,
                ordmax=60,
                step=2,
                method="cov",
                hc={"xi_max": 0.5, "mpc_lim": 0.0, "mpd_lim": 1.0, "CoV_max": np.inf},
            )
        ss.add_algorithms(a)
        ss.run_all()
        if algo == "SSIcov":
            ss.mpe("a", sel_freq=sel, order_in=40, rtol=0.05)
        else:
            ss.mpe("a", sel_freq=sel)
        res = a.result
    fn = np.atleast_1d(res.Fn)
    xi = np.atleast_1d(res.Xi) if getattr(res, "Xi", None) is not None else [None] * len(fn)
    out = {}
    for n, f, z in zip(MODES, fn, xi, strict=False):
        if f is not None and np.isfinite(f):
            out[n] = (float(f), None if z is None or not np.isfinite(z) else float(z))
    return out


def koma(rec, prior):
    from koma.oma import covssi, find_stable_poles

    data = _joined(rec)
    orders = np.arange(2, 62, 2)
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lambd, phi, orders_flat = covssi(data, FS, 40, orders, showinfo=False)
        lam_s, _, _, _ = find_stable_poles(
            lambd,
            phi,
            orders_flat,
            3,
            stabcrit={"freq": 0.05, "damping": 0.5, "mac": 0.5},
            valid_range={"freq": [0.3, 29.0], "damping": [0.0, 0.5], "mpc": [0.0, 1.01]},
            indicator="freq",
        )
    wn = np.abs(lam_s)
    f = wn / (2 * np.pi)
    z = -np.real(lam_s) / wn
    out = {}
    for n in MODES:
        near = np.abs(f - prior[n - 1]) < 0.03 * prior[n - 1]
        if np.any(near):
            out[n] = (float(np.median(f[near])), float(np.median(z[near])))
    return out


METHODS = {
    "ours": ours,
    "ours, ML zeta": ours_ml,
    "ours: half-power, corrected": ours_half_power,
    "seed: half-power, raw": seed_half_power,
    "pyOMA2 FDD": lambda r, t: pyoma(r, t, "FDD"),
    "pyOMA2 EFDD": lambda r, t: pyoma(r, t, "EFDD"),
    "pyOMA2 SSIcov": lambda r, t: pyoma(r, t, "SSIcov"),
    "KOMA covssi": koma,
}


def targets(seeds: range) -> None:
    """Issue 3's targets, as the tests check them (z axis only, modes 2-5, ζ = 0.5 %)."""
    print("issue-3 targets: z axis, modes 2-5, zeta 0.5 %, blind, contiguous windows")
    print(
        f"{'win':>3s} {'found':>6s} {'med|df|/floor':>14s} {'|df|<2std':>10s} "
        f"{'zeta resolved':>14s} {'|dz|<2std':>10s} {'upper>=true':>12s} {'med|dz|/z':>10s}"
    )
    for nw in (1, 4, 36):
        rows = []
        for s in seeds:
            r = synthetic_windows(CABLE, n_windows=nw, axes=("z",), n_modes=6, seed=s)
            ident = identify_modes(r.windows, FS, r.axes, f_max_hz=9.5, start_s=r.start_s)
            tf = r.true_frequencies_hz["z"]
            rows += [(m, tf[m.n - 1]) for m in ident.by_axis("z") if 2 <= m.n <= 5]
        err = [abs(m.frequency_hz - f) / frequency_floor_hz(f, 0.005, 16.0 * nw) for m, f in rows]
        cov = np.mean([abs(m.frequency_hz - f) <= 2 * m.frequency_std_hz for m, f in rows])
        res = [m for m, _ in rows if m.resolvable]
        unres = [m for m, _ in rows if not m.resolvable]
        zc = (
            np.mean([abs(m.damping_ratio - 0.005) <= 2 * m.damping_std for m in res])
            if res
            else math.nan
        )
        ub = np.mean([m.damping_upper_bound >= 0.005 for m in unres]) if unres else math.nan
        dz = np.median([abs(m.damping_ratio / 0.005 - 1) for m in res]) if res else math.nan
        print(
            f"{nw:3d} {len(rows) / (4 * len(seeds)):6.0%} {np.median(err):14.2f} {cov:10.0%} "
            f"{len(res) / len(rows):14.0%} {zc:10.0%} {ub:12.0%} {dz:10.0%}"
        )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--quick", action="store_true", help="5 seeds, ζ 0.5 %% only")
    ap.add_argument("--timing-only", action="store_true", help="only the speed table")
    ap.add_argument("--no-targets", action="store_true", help="skip the blind targets table")
    ap.add_argument(
        "--crb", action="store_true", help="only the Cramér–Rao bounds, overlapping modes"
    )
    ap.add_argument(
        "--zetas", help="comma-separated damping ratios (default 0.003,0.005,0.02,0.078)"
    )
    ap.add_argument("--windows", default="1,4", help="comma-separated window counts")
    ap.add_argument("--methods", help="comma-separated substrings of the method names to run")
    ap.add_argument(
        "--prior",
        choices=("model", "truth"),
        default="model",
        help="prior every method gets: the model's (truth × 1 %% scale × 0.2 %% per mode "
        "errors, the default) or the true frequencies (the older table)",
    )
    ap.add_argument(
        "--prior-rel-std",
        type=float,
        default=PRIOR_REL_STD,
        help="prior_rel_std ours is told (default the prior's own spread, 0.0102; 0: none)",
    )
    ap.add_argument(
        "--compare",
        metavar="PATH",
        help="also time identify_modes from this file (`git show REV:model/identification.py`)",
    )
    ap.add_argument(
        "--stages",
        action="store_true",
        help="CPU time per stage of one 16-s three-axis window (with --timing-only)",
    )
    ap.add_argument(
        "--jit",
        action="store_true",
        help="only numba's first-call compile time and the cached load (fresh interpreters)",
    )
    ap.add_argument(
        "--compare-modes",
        metavar="PATH",
        help="only the 36-record old-vs-new check of identify_modes from this file (or a "
        "directory with identification.py and harmonic_series.py); with --zetas the "
        "broad-mode check instead (three axes, --windows, --seeds (default 4), prior and none)",
    )
    ap.add_argument(
        "--runs", type=int, default=3, help="timing runs of the broad-mode --compare-modes check"
    )
    ap.add_argument(
        "--peer-records",
        action="store_true",
        help="the broad-mode --compare-modes check on the peer table's records and call",
    )
    args = ap.parse_args()
    _OURS["prior_rel_std"] = args.prior_rel_std
    logging.disable(logging.WARNING)
    if args.jit:
        jit_cost()
        return
    if args.compare_modes:
        if args.zetas:
            compare_broad(
                args.compare_modes,
                tuple(float(v) for v in args.zetas.split(",")),
                tuple(int(v) for v in args.windows.split(",")),
                range(args.seeds if args.seeds != 20 else 4),
                args.runs,
                args.peer_records,
            )
        else:
            compare_modes(args.compare_modes)
        return
    if args.timing_only:
        if args.stages:
            stages()
        timing(args.compare)
        return
    if args.crb:
        crb()
        return
    if not args.no_targets:
        targets(range(args.seeds))
    seeds = range(5 if args.quick else args.seeds)
    zetas = (0.005,) if args.quick else (0.003, 0.005, 0.02, 0.078)
    if args.zetas:
        zetas = tuple(float(v) for v in args.zetas.split(","))
    methods = METHODS
    if args.methods:
        keys = [k.strip().lower() for k in args.methods.split(",")]
        methods = {n: f for n, f in METHODS.items() if any(k in n.lower() for k in keys)}
    print(
        f"prior given to every method: {args.prior}; ours told prior_rel_std {args.prior_rel_std}"
    )
    print(
        f"{'method':30s} {'zeta':>6s} {'win':>3s} {'|df| mHz':>9s} {'(se)':>6s} {'/floor':>7s} "
        f"{'|dz|/z':>7s} {'(se)':>6s} {'z given':>8s} {'ms/win':>8s}"
    )
    for zeta in zetas:
        for nw in (int(v) for v in args.windows.split(",")):
            recs = [
                synthetic_windows(
                    CABLE, n_windows=nw, axes=("y", "z"), damping=zeta, n_modes=8, seed=s
                )
                for s in seeds
            ]
            per_case: dict[str, dict] = {}
            prior_err: dict[tuple[int, int], float] = {}
            for name, fn in methods.items():
                df, fl, dz, given, total, t = [], [], [], 0, 0, 0.0
                cov_f, cov_z = [], []
                cases = per_case.setdefault(name, {})
                for seed, rec in zip(seeds, recs, strict=True):
                    truth = rec.true_frequencies_hz["z"]
                    prior = truth if args.prior == "truth" else model_prior(truth, seed)
                    t0 = time.perf_counter()
                    try:
                        res = fn(rec, prior)
                    except Exception:
                        res = {}
                    t += time.perf_counter() - t0
                    for n in MODES:
                        total += 1
                        prior_err[(seed, n)] = abs(prior[n - 1] - truth[n - 1])
                        if n not in res:
                            continue
                        f, z = res[n][:2]
                        df.append(abs(f - truth[n - 1]))
                        cases[(seed, n)] = (df[-1], None if z is None else abs(z / zeta - 1))
                        fl.append(frequency_floor_hz(truth[n - 1], zeta, 16.0 * nw))
                        if len(res[n]) > 2 and res[n][2] is not None:
                            cov_f.append(abs(f - truth[n - 1]) <= 2 * res[n][2])
                        if z is not None:
                            given += 1
                            dz.append(abs(z / zeta - 1))
                            if len(res[n]) > 3 and res[n][3] is not None:
                                cov_z.append(abs(z - zeta) <= 2 * res[n][3])
                found = len(df) / total
                mdf = 1e3 * np.median(df) if df else math.nan
                mfl = np.median(np.array(df) / np.array(fl)) if df else math.nan
                mdz = np.median(dz) if dz else math.nan
                print(
                    f"{name:30s} {100 * zeta:5.1f}% {nw:3d} {mdf:9.2f} "
                    f"{1e3 * _median_se(df):6.1f} {mfl:7.2f} "
                    f"{mdz:7.0%} {_median_se(dz):6.1%} {given / total:8.0%} "
                    f"{1e3 * t / (len(recs) * nw):8.1f}"
                    + ("" if found == 1 else f"  (modes found {found:.0%})")
                    + (
                        f"  (f within ±2 std {np.mean(cov_f):.0%}"
                        + (f", ζ {np.mean(cov_z):.0%})" if cov_z else ")")
                        if cov_f
                        else ""
                    )
                )
            if len(per_case) > 1 and any(len(c) < len(prior_err) for c in per_case.values()):
                paired(per_case, prior_err)
    timing(args.compare)


def paired(per_case: dict[str, dict], prior_err: dict[tuple[int, int], float]) -> None:
    """Found shares differ, so the per-method medians above are over different cases.
    Two like-for-like readings: (a) on the cases both this method and ours report, the
    two medians of |Δf| [mHz] (and |Δζ|/ζ where both give ζ); (b) on every case, a
    mode a method does not report scored at the prior it was given (what an engineer
    would fall back on): the median |Δf| [mHz] of each method."""
    ref = "ours" if "ours" in per_case else next(iter(per_case))
    mine = per_case[ref]
    print(
        f"    like for like, against {ref!r}: (a) the cases both report; (b) every case, "
        "a mode not reported scored at the prior"
    )
    for name, cases in per_case.items():
        both = sorted(set(cases) & set(mine))
        fill = [cases[k][0] if k in cases else e for k, e in prior_err.items()]
        zb = [
            (cases[k][1], mine[k][1])
            for k in both
            if cases[k][1] is not None and mine[k][1] is not None
        ]
        a = (
            f"(a) {len(both):3d} cases: {1e3 * np.median([cases[k][0] for k in both]):7.2f} "
            f"vs {1e3 * np.median([mine[k][0] for k in both]):7.2f}"
            if both
            else "(a)   0 cases"
        )
        z = (
            f", zeta {np.median([u for u, _ in zb]):4.0%} vs {np.median([v for _, v in zb]):4.0%}"
            if zb
            else ""
        )
        print(f"    {name:30s} {a}{z}   (b) {1e3 * np.median(fill):7.2f}")
    pe = 1e3 * np.median(list(prior_err.values()))
    print(f"    {'the prior itself':30s} {'':28s}   (b) {pe:7.2f}")


_JIT_PROBE = """
import time
t0 = time.perf_counter()
import model.identification as ident
from model.cable import preset
from model.synthetic import synthetic_windows
t1 = time.perf_counter()
rec = synthetic_windows(preset("papaloapan-sh7-c12"), n_windows=1, axes=("x", "y", "z"), seed=1)
t2 = time.perf_counter()
ident.identify_modes(rec.windows, 60.0, rec.axes, start_s=rec.start_s)
t3 = time.perf_counter()
ident.identify_modes(rec.windows, 60.0, rec.axes, start_s=rec.start_s)
t4 = time.perf_counter()
print(f"import {t1 - t0:.2f} s, first call {t3 - t2:.2f} s, second call {1e3 * (t4 - t3):.1f} ms")
"""


def jit_cost() -> None:
    """Wall time of numba's compile on the first call, and of the cached load.

    Two fresh interpreters share an empty ``NUMBA_CACHE_DIR``: the first
    compiles the kernels (and writes the cache), the second loads them.
    """
    import os
    import subprocess
    import sys
    import tempfile

    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for label in ("empty cache", "cached"):
            out = subprocess.run(
                [sys.executable, "-c", _JIT_PROBE], env=env, capture_output=True, text=True
            )
            print(f"jit, {label:11s}: {out.stdout.strip() or out.stderr.strip()}")


def compare_modes(path: str, seeds: int = 12) -> None:
    """Old vs new ``identify_modes`` on 36 blind two-axis records: same modes, moves, coverage.

    ``seeds`` seeds × {1 window ζ 0.5 %, 4 windows ζ 0.5 %, 1 window ζ 2 %},
    axes y and z, no prior. Prints whether every record gives the same
    (axis, n) modes, how far the matched frequencies moved (in their std), the
    largest relative change of any number of the matched modes and whether any
    flag changed (:func:`_field_diff`: the check of a speed-up that must not
    change results), and the share of modes with the truth within ±2 std, per
    row, for both.
    """
    old = _load_module(path)
    rows: dict[tuple[str, str], list[bool]] = {}
    moved: list[float] = []
    same = True
    worst = {"rel": 0.0, "std": 0.0, "flags": 0, "field": ""}
    cases = (("1 window 0.5 %", 1, 0.005), ("4 windows 0.5 %", 4, 0.005), ("1 window 2 %", 1, 0.02))
    for name, nw, zeta in cases:
        for seed in range(seeds):
            r = synthetic_windows(CABLE, n_windows=nw, axes=("y", "z"), damping=zeta, seed=seed)
            out = {}
            for tag, fn in (("old", old.identify_modes), ("new", identify_modes)):
                ident = fn(r.windows, FS, r.axes, start_s=r.start_s)
                ms = sorted((m.axis, m.n, m.frequency_hz, m.frequency_std_hz) for m in ident.modes)
                out[tag] = ms
                out[tag + " modes"] = sorted(ident.modes, key=lambda m: (m.axis, m.n))
                for ax, _, f, s in ms:
                    tf = np.asarray(r.true_frequencies_hz[ax])
                    rows.setdefault((name, tag), []).append(
                        abs(f - tf[np.argmin(np.abs(tf - f))]) <= 2 * s
                    )
            if [m[:2] for m in out["old"]] != [m[:2] for m in out["new"]]:
                same = False
                print(f"{name}, seed {seed}: different modes")
            else:
                moved += [
                    abs(a[2] - b[2]) / a[3] for a, b in zip(out["old"], out["new"], strict=True)
                ]
                for a, b in zip(out["old modes"], out["new modes"], strict=True):
                    _field_diff(a, b, worst)
    mv = np.array(moved)
    print(f"same modes in every record: {same}; {mv.size} matched estimates, ", end="")
    print(f"{int(np.sum(mv > 0.01))} moved by > 0.01 std, largest move {mv.max():.2g} std")
    print(
        f"every field of the matched modes: largest relative change {worst['rel']:.2g} "
        f"({worst['field']}), frequency/damping moves up to {worst['std']:.2g} of their std, "
        f"{worst['flags']} flags or None-ness changed"
    )
    for name, _, _ in cases:
        o, n = rows[(name, "old")], rows[(name, "new")]
        print(
            f"  {name:16s} modes {len(o)} -> {len(n)}, within ±2 std "
            f"{100 * np.mean(o):.1f} % -> {100 * np.mean(n):.1f} %"
        )


def compare_broad(
    path: str,
    zetas: tuple[float, ...],
    windows: tuple[int, ...],
    seeds: range,
    runs: int,
    peer: bool = False,
) -> None:
    """Old vs new ``identify_modes`` on broad-mode records (the joint fit's speed-up check).

    ζ in ``zetas`` × ``windows`` contiguous 16-s windows × ``seeds``, axes x y z, each
    without a prior and with :func:`model_prior` (the series path). Prints whether
    every record gives the same (axis, n) modes, the largest relative change of any
    field of the matched modes (:func:`_field_diff`, also with the ``damping_interval``
    ends left out), the flags that changed, and the CPU time of the old and the new
    over all the records (``time.process_time``, interleaved record by record) for each
    of ``runs`` runs, with the median ratio.

    ``peer``: the peer table's records and call instead (axes y, z, eight modes,
    ``f_max_hz`` 13, the model prior with ``prior_rel_std``: :func:`_ident`).
    """
    old_ident = _load_module(path)
    recs = []
    for zeta in zetas:
        for nw in windows:
            for s in seeds:
                if peer:
                    r = synthetic_windows(
                        CABLE, n_windows=nw, axes=("y", "z"), damping=zeta, n_modes=8, seed=s
                    )
                    priors = (model_prior(r.true_frequencies_hz["z"], s),)
                else:
                    r = synthetic_windows(
                        CABLE, n_windows=nw, axes=("x", "y", "z"), damping=zeta, seed=s
                    )
                    priors = (None, model_prior(r.true_frequencies_hz["z"], s))
                for prior in priors:
                    recs.append(
                        (f"zeta {zeta} {nw} win seed {s} prior {prior is not None}", r, prior)
                    )

    def run(fn, r, prior):
        if peer:
            rel = _OURS["prior_rel_std"] or None
            return fn(
                r.windows, FS, r.axes, f_max_hz=13.0, start_s=r.start_s, prior_hz=prior,
                prior_rel_std=rel,
            )  # fmt: skip
        return fn(r.windows, FS, r.axes, start_s=r.start_s, prior_hz=prior)

    worst = {"rel": 0.0, "std": 0.0, "flags": 0, "field": ""}
    worst_ni = {"rel": 0.0, "std": 0.0, "flags": 0, "field": ""}
    same, n_modes = True, 0
    for name, r, prior in recs:
        a = sorted(run(old_ident.identify_modes, r, prior).modes, key=lambda m: (m.axis, m.n))
        b = sorted(run(identify_modes, r, prior).modes, key=lambda m: (m.axis, m.n))
        if [(m.axis, m.n) for m in a] != [(m.axis, m.n) for m in b]:
            same = False
            print(f"{name}: different modes")
            continue
        n_modes += len(a)
        for ma, mb in zip(a, b, strict=True):
            _field_diff(ma, mb, worst)
            _field_diff(ma, mb, worst_ni, skip=("damping_interval",))
    print(
        f"broad records: {len(recs)}, same modes in every record: {same} ({n_modes} modes); "
        f"largest relative change {worst['rel']:.2g} ({worst['field']}), without the "
        f"damping_interval ends {worst_ni['rel']:.2g} ({worst_ni['field']}); frequency/damping "
        f"moves up to {worst['std']:.2g} std; {worst['flags']} flags or None-ness changed"
    )
    import model.identification as new_mod

    mods = {"old": getattr(old_ident, "module", old_ident), "new": new_mod}
    saved = {tag: m._joint_fit for tag, m in mods.items()}
    ratios, ratios_j = [], []
    try:
        for k in range(runs):
            t = {"old": 0.0, "new": 0.0}
            tj = {"old": 0.0, "new": 0.0}
            for tag, m in mods.items():

                def timed(*a, _fn=saved[tag], _tag=tag, _tj=tj, **kw):
                    t0 = time.process_time()
                    try:
                        return _fn(*a, **kw)
                    finally:
                        _tj[_tag] += time.process_time() - t0

                m._joint_fit = timed
            for _, r, prior in recs:
                for tag, fn in (("old", old_ident.identify_modes), ("new", identify_modes)):
                    t0 = time.process_time()
                    run(fn, r, prior)
                    t[tag] += time.process_time() - t0
            ratios.append(t["old"] / t["new"])
            # records that never take the joint path (zeta <= 0.5 %) time it at 0
            ratios_j.append(tj["old"] / tj["new"] if tj["new"] > 0 else float("nan"))
            nr = len(recs)
            print(
                f"  run {k + 1}: per record old {1e3 * t['old'] / nr:.1f} ms (joint fit "
                f"{1e3 * tj['old'] / nr:.1f}), new {1e3 * t['new'] / nr:.1f} ms (joint fit "
                f"{1e3 * tj['new'] / nr:.1f}): {ratios[-1]:.2f} x faster, joint fit "
                f"{ratios_j[-1]:.2f} x"
            )
    finally:
        for tag, m in mods.items():
            m._joint_fit = saved[tag]
    print(
        f"  median of {runs} runs: {np.median(ratios):.2f} x faster, the joint fit "
        f"{np.median(ratios_j):.2f} x"
    )


def _field_diff(a, b, worst: dict, skip: tuple[str, ...] = ()) -> None:
    """Update ``worst`` with the differences of two IdentifiedMode's fields: the largest
    relative change of a number (and which field), the largest move of the frequency and
    damping in units of their std, and the count of booleans/strings/None that differ."""
    import dataclasses

    for fld in dataclasses.fields(a):
        if fld.name in skip:
            continue
        va, vb = getattr(a, fld.name), getattr(b, fld.name)
        if isinstance(va, tuple) and isinstance(vb, tuple):
            pairs = list(zip(va, vb, strict=True))
        else:
            pairs = [(va, vb)]
        for x, y in pairs:
            if isinstance(x, (bool, str)) or x is None or y is None:
                worst["flags"] += x != y
                continue
            rel = abs(x - y) / max(abs(x), 1e-300) if x != y else 0.0
            if rel > worst["rel"]:
                worst["rel"], worst["field"] = rel, fld.name
    for v, s in (("frequency_hz", "frequency_std_hz"), ("damping_ratio", "damping_std")):
        x, y, sd = getattr(a, v), getattr(b, v), getattr(a, s)
        if x is not None and y is not None and sd:
            worst["std"] = max(worst["std"], abs(x - y) / sd)


def crb(seeds: int = 6) -> None:
    """Cramér–Rao bound of each frequency in the joint model of overlapping modes.

    z axis, 8 modes, one ζ per mode; amplitudes and background fitted at the
    true f and ζ, then ``inv(F)`` of the joint Whittle likelihood
    (``model.identification._joint_score``). Printed with the isolated-mode floor,
    and the bound of the series-constrained frequencies (``model.harmonic_series``:
    the same information in ``f_n = a1 n + a3 n³``, with ``B = 0`` held and with
    ``B`` under its prior).
    """
    import model.harmonic_series as hs
    import model.identification as ident

    dt = 1.0 / FS
    for zeta, nw in ((0.078, 1), (0.078, 4), (0.02, 1), (0.02, 4)):
        sds = []
        sds_s: dict[str, list] = {}
        for s in range(seeds):
            rec = synthetic_windows(CABLE, n_windows=nw, axes=("z",), damping=zeta, seed=s)
            g = ident._groups([np.concatenate(rec.windows, axis=1)], dt)[0]
            tf = rec.true_frequencies_hz["z"][:8]
            k = tf.size
            bin_g = 1.0 / (g.n * dt)
            f_lo, f_hi = max(2 * bin_g, tf.min() - 0.5 * tf[0]), tf.max() + 0.5 * tf[0]
            j = np.arange(math.ceil(f_lo / bin_g), math.floor(f_hi / bin_g) + 1)
            fj, y = j * bin_g, g.mean_I[0, j]
            ph = np.broadcast_to(np.exp(1j * 2 * np.pi * fj * dt), (k, j.size))
            xm = (fj - 0.5 * (f_lo + f_hi)) / (0.5 * (f_hi - f_lo))
            score = ident._joint_score(np.eye(k), ph, xm, y, g.count, g.n, dt)
            kp = ident.expected_periodogram(tf, tf, np.full(k, zeta), g.n, dt)
            la = np.log(np.interp(tf, fj, y) / kp)
            r = np.concatenate(
                [tf, la, np.full(k, math.log(zeta)), [math.log(np.percentile(y, 10)), 0]]
            )
            free = np.zeros(r.size, dtype=bool)
            free[k : 2 * k] = True
            free[-2:] = True
            big = np.full(r.size, np.inf)
            r = ident._levenberg_marquardt(score, r, np.full(r.size, 2.0), (-big, big), free)[0]
            F = score(r)[2]
            sds.append(np.sqrt(np.diag(np.linalg.inv(F)))[1:5])
            # the same information in the series parameters (a1, a3) instead of K
            # frequencies: F_p = Tᵀ F T; with B = 0 held (taut string) and with B free
            # under its prior (SERIES_B_SD about the prior's B)
            n = np.arange(1, k + 1, dtype=float)
            T = np.zeros((r.size, r.size - k + 2))
            T[:k, :2] = hs.series_matrix(n)
            T[k:, 2:] = np.eye(r.size - k)
            Fp = T.T @ F @ T
            for tag, drop_b in (("B=0", True), ("B prior", False)):
                Fq = Fp.copy()
                if drop_b:
                    Fq = np.delete(np.delete(Fq, 1, 0), 1, 1)
                    cov_a = np.zeros((2, 2))
                    cov_a[0, 0] = np.linalg.inv(Fq)[0, 0]
                else:
                    Fq[1, 1] += 1.0 / (tf[0] * hs.SERIES_B_SD) ** 2
                    cov_a = np.linalg.inv(Fq)[:2, :2]
                sds_s.setdefault(tag, []).append(
                    np.sqrt(np.diag(hs.series_covariance(n, cov_a)))[1:5]
                )
        floor = [frequency_floor_hz(f, zeta, 16.0 * nw) for f in tf[1:5]]
        print(
            f"CRB zeta {100 * zeta:.1f} %, {nw} window(s): f of modes 2-5 "
            f"{np.round(1e3 * np.median(sds, axis=0)).astype(int).tolist()} mHz "
            f"(isolated-mode floor {np.round(1e3 * np.array(floor)).astype(int).tolist()} mHz)"
        )
        for tag, v in sds_s.items():
            print(
                f"    series-constrained ({tag}): f of modes 2-5 "
                f"{np.round(1e3 * np.median(v, axis=0), 1).tolist()} mHz"
            )


def _median_se(values: list[float], reps: int = 400) -> float:
    """Monte-Carlo noise of a median: bootstrap std over the mode-seed cases."""
    if len(values) < 2:
        return math.nan
    v = np.asarray(values)
    rng = np.random.default_rng(0)
    return float(np.std(np.median(rng.choice(v, (reps, v.size)), axis=1)))


def _load_module(path: str):
    """An identification module from a file (e.g. an older commit's, for a before/after).

    ``path`` may also be a directory holding ``identification.py`` and
    ``harmonic_series.py`` (``git archive REV model | tar -x -C DIR``, then
    ``DIR/model``): the two call each other, so the old pair is loaded together and
    its ``identify_modes`` runs with ``model.identification`` and
    ``model.harmonic_series`` pointing at the old files for the duration of each call.
    """
    import contextlib
    import importlib.util
    import os
    import sys

    import model
    import model.harmonic_series

    def load(name, file):
        spec = importlib.util.spec_from_file_location(name, file)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
        return mod

    if not os.path.isdir(path):
        return load("ident_compare", path)

    @contextlib.contextmanager
    def swapped(ident, hs):
        saved = {k: sys.modules[k] for k in ("model.identification", "model.harmonic_series")}
        sys.modules["model.identification"], sys.modules["model.harmonic_series"] = ident, hs
        model.identification, model.harmonic_series = ident, hs
        try:
            yield
        finally:
            sys.modules.update(saved)
            model.identification = saved["model.identification"]
            model.harmonic_series = saved["model.harmonic_series"]

    hs_old = load("hs_compare", os.path.join(path, "harmonic_series.py"))
    with swapped(sys.modules["model.identification"], hs_old):
        ident_old = load("ident_compare", os.path.join(path, "identification.py"))

    class Old:
        module = ident_old

        @staticmethod
        def identify_modes(*a, **k):
            with swapped(ident_old, hs_old):
                return ident_old.identify_modes(*a, **k)

    return Old


_STAGES = (
    "_harmonic_fundamental",
    "_build_bands",
    "_grid_start",
    "_fisher_scoring",
    "_joint_fit",
    "_profile_zeta",
    "_ssi_crosscheck",
)


def stages(reps: int = 20) -> None:
    """CPU time per stage of ``identify_modes`` on one 16-s three-axis window.

    Wraps the module's stage functions with ``time.process_time`` counters
    (inclusive: ``_fisher_scoring`` contains its compiled loop and score calls), mean over
    ``reps`` calls after one warm-up, then restores them.
    """
    import model.identification as ident

    rec = synthetic_windows(CABLE, n_windows=1, axes=("x", "y", "z"), seed=1)
    acc = dict.fromkeys(_STAGES, 0.0)
    calls = dict.fromkeys(_STAGES, 0)
    saved = {name: getattr(ident, name) for name in _STAGES if hasattr(ident, name)}

    def wrap(name, fn):
        def timed(*a, **k):
            t0 = time.process_time()
            try:
                return fn(*a, **k)
            finally:
                acc[name] += time.process_time() - t0
                calls[name] += 1

        return timed

    try:
        for name, fn in saved.items():
            setattr(ident, name, wrap(name, fn))
        ident.identify_modes(rec.windows, FS, rec.axes, start_s=rec.start_s)
        acc.update(dict.fromkeys(acc, 0.0))
        calls.update(dict.fromkeys(calls, 0))
        t0 = time.process_time()
        for _ in range(reps):
            ident.identify_modes(rec.windows, FS, rec.axes, start_s=rec.start_s)
        total = (time.process_time() - t0) / reps
    finally:
        for name, fn in saved.items():
            setattr(ident, name, fn)
    print(f"stages, three axes, 1 window: total {1e3 * total:.2f} ms per call")
    for name in sorted(saved, key=lambda n: -acc[n]):
        t = acc[name] / reps
        share = 100 * t / total
        print(f"  {name:24s} {1e3 * t:7.2f} ms  {share:5.1f} %  ({calls[name] / reps:.0f} calls)")


def timing(compare: str | None = None, reps: int = 30) -> None:
    """Time per identify_modes call: one 16-s three-axis window, and 36 contiguous ones.

    CPU time of this process (``time.process_time``, min over ``reps``: the
    machine is shared), interleaved with the baselines so they see the same
    load: the seed's spectrum (``scipy.signal.welch`` of the same window, per
    axis) and, with ``compare``, another implementation of ``identify_modes``.
    """
    from scipy.signal import welch

    impls = {"identify_modes": identify_modes}
    if compare:
        impls["compare: " + compare] = _load_module(compare).identify_modes
    for nw in (1, 36):
        rec = synthetic_windows(CABLE, n_windows=nw, axes=("x", "y", "z"), seed=1)

        def run_welch(rec=rec):
            for w in rec.windows:
                welch(w, fs=FS, nperseg=512, axis=-1)

        calls = {"welch (baseline)": run_welch}
        for name, fn in impls.items():
            calls[name] = lambda fn=fn, rec=rec: fn(rec.windows, FS, rec.axes, start_s=rec.start_s)
        best = dict.fromkeys(calls, math.inf)
        for fn in calls.values():
            fn()
        for _ in range(reps if nw == 1 else max(3, reps // 10)):
            for name, fn in calls.items():
                t0 = time.process_time()
                fn()
                best[name] = min(best[name], time.process_time() - t0)
        ref = best["welch (baseline)"]
        for name, t in best.items():
            print(
                f"speed, three axes, {nw:2d} window(s): {name:40s} {1e3 * t:8.2f} ms per call "
                f"{1e3 * t / nw:7.2f} ms/window  {t / ref:7.1f} x welch"
                + (
                    f"  {best[name] / best['identify_modes']:5.2f} x ours"
                    if "compare" in name
                    else ""
                )
            )


if __name__ == "__main__":
    main()
