"""The main fits' Levenberg-Marquardt runs: plain vs refit steps (issue 3, h/mainlm).

On the peer table's records (``bench/profile_broad.py``'s ``records``), every
``_levenberg_marquardt`` call of the main fits (``series_joint_fit``'s stage-1 starts,
its stage 1 and stage 2; ``_joint_fit``'s stage-1 starts; ``_free_joint_stage2``'s
stage 1 and stage 2) is run from the same start with

- ``plain``: the call as it is (the plain LM: the step scaled down to its largest
  component's limit);
- ``refit``: ``refit=True`` (held components, Nielsen damping, the stop in nats
  :data:`~model.identification.REFIT_STOP_NATS`) and the same step count;
- ``refit0``: ``refit=True``, ``stop_nats=0`` (the predicted-decrease stop only), the same
  step count;
- ``ref``: ``refit=True``, ``stop_nats=0``, ``--ref-steps`` (400) steps: the reference.

and the NLL reached and the likelihood evaluations used (``_joint_nll_into`` calls,
counted on ``_joint_lm``'s Python body). The pipeline goes on with the ``--pipeline``
variant's result (``plain``: today's; ``refit``: every main call with refit steps),
so the later stages start where that pipeline would put them. Also, for each pair of
stage-1 starts: whether plain and refit pick the same start, and which start's
reference is lower.

    PYTHONPATH=. OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/main_lm_study.py \
        --zetas 0.02,0.078 --windows 1,4 --seeds 20 --first-seed 100 [--pipeline refit]
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections import defaultdict

import numpy as np

import model.identification as ident

sys.path.insert(0, "bench")

import bench_identification as bi
import profile_broad as pb

MAIN = {"series_joint_fit", "_joint_fit", "_free_joint_stage2"}
LABEL = {
    ("series_joint_fit", 8): "series starts (8)",
    ("series_joint_fit", 25): "series stage 1 (25)",
    ("series_joint_fit", 30): "series stage 2 (30)",
    ("_joint_fit", 8): "free starts (8)",
    ("_free_joint_stage2", 25): "free stage 1 (25)",
    ("_free_joint_stage2", 30): "free stage 2 (30)",
}


def study(recs, pipeline: str, ref_steps: int, stop_nats: float | None = None):
    saved = ident._levenberg_marquardt
    jn, jl = ident._joint_nll_into, ident._joint_lm
    count = [0]

    def cnll(*a):
        count[0] += 1
        return jn(*a)

    rows: dict[str, list] = defaultdict(list)
    starts: list = []  # per pair of starts: (label, plain nll, refit nll, ref nll) per start
    pend: list = []
    sn = ident.REFIT_STOP_NATS if stop_nats is None else stop_nats

    def run(a, iters, refit, stop):
        n0 = count[0]
        res = saved(a[0], a[1], a[2], a[3], a[4], iters, refit, stop)
        return res, count[0] - n0

    def wrapped(*a, **k):
        name = sys._getframe(1).f_code.co_name
        if name not in MAIN or k or len(a) not in (6, 7):
            ident._joint_lm = jl  # the other callers compiled: not counted
            try:
                return saved(*a, **k)
            finally:
                ident._joint_lm = jl.py_func
        iters = a[5]
        lab = LABEL[(name, iters)]
        rp, ep = run(a, iters, False, 0.0)
        rr, er = run(a, iters, True, sn)
        r0, e0 = run(a, iters, True, 0.0)
        rf, ef = run(a, ref_steps, True, 0.0)
        rows[lab].append((rp[1], ep, rr[1], er, r0[1], e0, rf[1], ef, rp[3], rr[3]))
        if iters == 8:
            pend.append((lab, rp, rr, rf))
            if len(pend) == 2:
                starts.append(list(pend))
                pend.clear()
        return {"plain": rp, "refit": rr}[pipeline]

    for r, prior in recs:  # compiled (or loaded) before the counting patch
        bi._ident(r, prior)
    ident._joint_nll_into = cnll
    ident._joint_lm = jl.py_func
    ident._levenberg_marquardt = wrapped
    try:
        for r, prior in recs:
            pend.clear()
            bi._ident(r, prior)
    finally:
        ident._joint_nll_into = jn
        ident._joint_lm = jl
        ident._levenberg_marquardt = saved
    return rows, starts


def report(rows, starts, tol: float) -> None:
    print(
        f"{'call':22s} {'n':>4s} {'plain ev':>8s} {'refit ev':>8s} {'r0 ev':>6s} {'ref ev':>6s}"
        f" | {'med gap plain':>13s} {'med gap refit':>13s} {'med gap r0':>10s}"
        f" | {'plain>tol':>9s} {'refit>tol':>9s} {'r0>tol':>6s} | {'refit<plain':>11s}"
        f" {'refit>plain+tol':>15s} {'max(r-p)':>8s} {'min(r-p)':>8s}"
    )
    for lab in LABEL.values():
        v = rows.get(lab)
        if not v:
            continue
        x = np.array([[float(c) for c in row] for row in v])
        ok = np.isfinite(x[:, 0]) & np.isfinite(x[:, 2]) & np.isfinite(x[:, 6])
        x = x[ok]
        gp, gr, g0 = x[:, 0] - x[:, 6], x[:, 2] - x[:, 6], x[:, 4] - x[:, 6]
        d = x[:, 2] - x[:, 0]
        print(
            f"{lab:22s} {len(x):4d} {x[:, 1].mean():8.1f} {x[:, 3].mean():8.1f}"
            f" {x[:, 5].mean():6.1f} {x[:, 7].mean():6.1f}"
            f" | {np.median(gp):13.4f} {np.median(gr):13.4f} {np.median(g0):10.4f}"
            f" | {np.mean(gp > tol):9.2f} {np.mean(gr > tol):9.2f} {np.mean(g0 > tol):6.2f}"
            f" | {np.mean(d < -tol):11.2f} {np.mean(d > tol):15.2f} {d.max():8.3f} {d.min():8.3f}"
        )
    by = defaultdict(lambda: [0, 0, 0, 0])
    for pair in starts:
        lab = pair[0][0]
        ip = int(np.argmin([p[1][1] if p[1][3] else np.inf for p in pair]))
        ir = int(np.argmin([p[2][1] if p[2][3] else np.inf for p in pair]))
        iref = int(np.argmin([p[3][1] for p in pair]))
        b = by[lab]
        b[0] += 1
        b[1] += ip == ir
        b[2] += ip == iref
        b[3] += ir == iref
    for lab, (n, same, p_ok, r_ok) in by.items():
        print(
            f"{lab}: {n} pairs of starts; plain and refit pick the same start {same}; "
            f"plain picks the start of lower reference NLL {p_ok}, refit {r_ok}"
        )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--zetas", default="0.02,0.078")
    ap.add_argument("--windows", default="1,4")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=100)
    ap.add_argument("--pipeline", default="plain", choices=("plain", "refit"))
    ap.add_argument("--ref-steps", type=int, default=400)
    ap.add_argument("--tol", type=float, default=0.01, help="nats")
    ap.add_argument("--stop-nats", type=float, default=None)
    args = ap.parse_args()
    logging.disable(logging.WARNING)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    for zeta in (float(v) for v in args.zetas.split(",")):
        for nw in (int(v) for v in args.windows.split(",")):
            recs = pb.records(zeta, nw, seeds)
            rows, starts = study(recs, args.pipeline, args.ref_steps, args.stop_nats)
            print(
                f"\n=== zeta {zeta}, {nw} window(s), seeds {seeds.start}-{seeds.stop - 1},"
                f" pipeline {args.pipeline}: per call, mean NLL evaluations; NLL gap to the"
                f" {args.ref_steps}-step refit reference (nats); tol {args.tol} nats ==="
            )
            report(rows, starts, args.tol)


if __name__ == "__main__":
    main()
