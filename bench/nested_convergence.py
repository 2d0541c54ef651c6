"""Whether the nested likelihood ratios' refits converge (issue 3, h/speedM).

Every detection statistic of the broad-mode path is :func:`model.harmonic_series._nested_lr`:
four Levenberg-Marquardt refits (the null and the alternative, two starts each) of at
most ``NESTED_ITER`` steps. This script takes the peer table's records
(``bench/bench_identification.py``: axes y, z, eight modes, the model prior with its std,
``f_max_hz`` 13), captures every ``_nested_lr`` call of the answer as it is, and computes
each ratio three ways on the same inputs:

- plain: the LM's plain steps (``_levenberg_marquardt(refit=False)``: scaled down to
  their largest component's limit, ``NESTED_ITER`` steps), what the answer computed
  before h/refit;
- refit: as the answer does (``_levenberg_marquardt(refit=True)``: components past
  their limit or bound held there and the rest re-solved, the gain-ratio damping, the
  stop in nats ``REFIT_STOP_NATS``);
- reference: the refit steps without the nats stop, 400 steps per refit.

It prints, per (ζ, windows), how far plain and refit are from the reference (quantiles
of the absolute difference), how many ratios sit on the other side of the series'
detection threshold (13.8) from the reference, the CPU time of the refits; then the
answer with the plain refits ("off") and as it is ("on"): the modes reported (all axes,
and modes 2-5 of z, the peer table's scored ones) and the time per record
(``process_time``, the two interleaved record by record in this process).

    PYTHONPATH=. OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/nested_convergence.py \
        --zetas 0.02,0.078 --windows 1,4 --seeds 20
"""

from __future__ import annotations

import argparse
import logging
import sys
import time

import numpy as np

import model.harmonic_series as hs
import model.identification as ident
from model.synthetic import synthetic_windows

sys.path.insert(0, "bench")

import bench_identification as bi

REF_ITER = 400
"""Steps per refit of the reference."""

_NESTED_LR = hs._nested_lr
"""The statistic itself (``answers`` swaps the module's name for a plain one)."""


def _lr(inp: tuple, refit: bool, iters: int, stop_nats: float) -> tuple[float, float]:
    """One ``_nested_lr`` on captured inputs with the given LM options; (ratio, CPU s)."""
    saved = (hs.NESTED_ITER, ident._levenberg_marquardt)
    lm = saved[1]

    def forced(score, p, lim, bounds, free, iterations=60, refit_=True, stop=0.0):
        return lm(score, p, lim, bounds, free, iterations, refit, stop_nats)

    hs.NESTED_ITER, ident._levenberg_marquardt = iters, forced
    try:
        t0 = time.process_time()
        v = _NESTED_LR(*inp)
        return v, time.process_time() - t0
    finally:
        hs.NESTED_ITER, ident._levenberg_marquardt = saved


def capture(recs: list) -> list:
    """The inputs of every ``_nested_lr`` call of the answers."""
    calls = []
    orig = hs._nested_lr

    def grab(*a):
        calls.append(a)
        return orig(*a)

    hs._nested_lr = ident._nested_lr = grab
    try:
        for r, prior in recs:
            bi._ident(r, prior)
    finally:
        hs._nested_lr = ident._nested_lr = orig
    return calls


def answers(recs: list, refit: bool) -> tuple[list, float]:
    """The answers' (axis, n) sets, as they are (``refit``) or with ``_nested_lr``'s
    refits the plain LM's (h/speedM's ``NESTED_REFIT`` off), and CPU time."""
    orig = hs._nested_lr

    def plain(*a):
        return _lr(a, False, hs.NESTED_ITER, ident.REFIT_STOP_NATS)[0]

    if not refit:
        hs._nested_lr = ident._nested_lr = plain
    out, t = [], 0.0
    try:
        for r, prior in recs:
            t0 = time.process_time()
            a = bi._ident(r, prior)
            t += time.process_time() - t0
            out.append({(m.axis, m.n) for m in a.modes})
    finally:
        hs._nested_lr = ident._nested_lr = orig
    return out, t


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--zetas", default="0.02,0.078")
    ap.add_argument("--windows", default="1,4")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--max-calls", type=int, default=400, help="ratios per row (a subset)")
    args = ap.parse_args()
    logging.disable(logging.WARNING)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    thr = hs.DETECTION_LR_SERIES
    for zeta in (float(v) for v in args.zetas.split(",")):
        for nw in (int(v) for v in args.windows.split(",")):
            recs = []
            for s in seeds:
                r = synthetic_windows(
                    bi.CABLE, n_windows=nw, axes=("y", "z"), damping=zeta, n_modes=8, seed=s
                )
                recs.append((r, bi.model_prior(r.true_frequencies_hz["z"], s)))
            bi._ident(*recs[0])  # compile / load what these records reach
            calls = capture(recs)
            sub = calls[:: max(1, len(calls) // args.max_calls)][: args.max_calls]
            rows = []
            for inp in sub:
                p, tp = _lr(inp, False, hs.NESTED_ITER, ident.REFIT_STOP_NATS)
                f, tf = _lr(inp, True, hs.NESTED_ITER, ident.REFIT_STOP_NATS)
                ref, _ = _lr(inp, True, REF_ITER, 0.0)
                rows.append((p, f, ref, tp, tf))
            a = np.array(rows)
            ref = a[:, 2]
            print(
                f"\n=== zeta {zeta}, {nw} window(s), {len(recs)} records: {len(calls)} ratios,"
                f" {len(sub)} computed three ways ==="
            )
            qr = np.round(np.quantile(ref, [0.1, 0.5, 0.9]), 2)
            print(f"reference ratios: quantiles 10/50/90 % {qr}")
            for name, col in (("plain", 0), ("refit", 1)):
                d = a[:, col] - ref
                q = np.quantile(np.abs(d), [0.5, 0.9, 0.99])
                side = int(np.sum((a[:, col] > thr) != (ref > thr)))
                print(
                    f"  {name}: |ratio - reference| median {q[0]:.3g}, 90 % {q[1]:.3g}, 99 % "
                    f"{q[2]:.3g}, max {np.abs(d).max():.3g} (signed {d.min():.3g} .. "
                    f"{d.max():.3g}); other side of {thr:.1f} from the reference: {side}"
                )
            print(
                f"  CPU of the refits: plain {1e3 * a[:, 3].sum():.1f} ms, refit "
                f"{1e3 * a[:, 4].sum():.1f} ms ({a[:, 3].sum() / a[:, 4].sum():.2f} x)"
            )
            t_off = t_on = 0.0
            for _ in range(2):  # interleaved: off, on, off, on
                off, t = answers(recs, False)
                t_off += t
                on, t = answers(recs, True)
                t_on += t
            n_off = sum(len(m) for m in off)
            n_on = sum(len(m) for m in on)
            z_off = sum(len({(ax, n) for ax, n in m if ax == "z" and 2 <= n <= 5}) for m in off)
            z_on = sum(len({(ax, n) for ax, n in m if ax == "z" and 2 <= n <= 5}) for m in on)
            diff = sum(m0 != m1 for m0, m1 in zip(off, on, strict=True))
            k = 2 * len(recs)
            print(
                f"  answers: modes reported off {n_off}, on {n_on} (z modes 2-5: {z_off} -> "
                f"{z_on} of {4 * len(recs)}); records with other modes {diff} of {len(recs)};"
                f" ms per window off {1e3 * t_off / k / nw:.1f}, on {1e3 * t_on / k / nw:.1f}"
                f" ({t_off / t_on:.2f} x)"
            )


if __name__ == "__main__":
    main()
