"""Where the broad-mode path's time per window goes (issue 3, h/speedL).

The records of ``bench/bench_identification.py``'s peer table (two axes y, z, eight
modes, the model prior with its std, ``f_max_hz`` 13) at the given ζ and window
counts. Prints, per (ζ, windows):

- compile: the first call's wall time minus a warm call's (numba's cache load or
  compilation; run after ``rm -f model/__pycache__/*.nb*`` for the cold figure);
- the warm time per record and per window (``time.perf_counter``, all seeds);
- cProfile of the warm calls: the functions of most own time and most cumulative time;
- the Levenberg-Marquardt calls by caller (the free joint fit's stages, the series
  fit's starts / stage 1 / stage 2, the f0 profile, the nested likelihood ratios), their
  CPU time, and the likelihood evaluations inside them (``_joint_nll_into`` calls: counted
  by running ``_joint_lm``'s Python body with the compiled ``_joint_nll_into`` and
  ``_joint_derivs_into``; the counts only, the times are the compiled run's).

    PYTHONPATH=. OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/profile_broad.py \
        --zetas 0.02,0.078 --windows 1,4 --seeds 20
"""

from __future__ import annotations

import argparse
import cProfile
import io
import logging
import pstats
import sys
import time
from collections import defaultdict

import numpy as np

import model.identification as ident
from model.synthetic import synthetic_windows

sys.path.insert(0, "bench")

import bench_identification as bi


def records(zeta: float, nw: int, seeds: range) -> list:
    """The peer table's records and priors (``bench_identification.main``)."""
    out = []
    for s in seeds:
        r = synthetic_windows(
            bi.CABLE, n_windows=nw, axes=("y", "z"), damping=zeta, n_modes=8, seed=s
        )
        out.append((r, bi.model_prior(r.true_frequencies_hz["z"], s)))
    return out


def _caller() -> str:
    """The function that called ``_levenberg_marquardt`` (and, for the nested ratios,
    which fit they belong to)."""
    f = sys._getframe(2)
    if f.f_code.co_name == "lm" and f.f_back.f_code.co_name == "_nested_lr":
        f = f.f_back  # _nested_lr's own closure (h/speedM)
    name = f.f_code.co_name
    if name == "_nested_lr":
        name = f"_nested_lr<{f.f_back.f_code.co_name}>"
    elif name in ("point", "_profile_walks"):
        name = "_profile_f0"  # its walks' refits and restart (h/profile)
    return name


def lm_split(recs: list) -> dict:
    """CPU time and calls of ``_levenberg_marquardt`` by caller (compiled run), and the
    likelihood evaluations (counted on a second, Python-bodied run)."""
    saved = ident._levenberg_marquardt
    stats: dict[str, list[float]] = defaultdict(lambda: [0, 0.0, 0, 0])

    def timed(*a, **k):
        c = _caller()
        t0 = time.perf_counter()
        try:
            return saved(*a, **k)
        finally:
            st = stats[c]
            st[0] += 1
            st[1] += time.perf_counter() - t0

    ident._levenberg_marquardt = timed
    try:
        for r, prior in recs:
            bi._ident(r, prior)
    finally:
        ident._levenberg_marquardt = saved
    # the evaluations: _joint_lm's Python body, its compiled callees counted (since
    # h/evalcost it calls the buffer-writing _joint_nll_into / _joint_derivs_into)
    counts = {"nll": 0, "derivs": 0, "t_nll": 0.0, "t_derivs": 0.0, "t_kernel": 0.0, "ords": 0}
    into = hasattr(ident, "_joint_nll_into")
    nll_name = "_joint_nll_into" if into else "_joint_nll"
    der_name = "_joint_derivs_into" if into else "_joint_derivs"
    jn, jd, jl = getattr(ident, nll_name), getattr(ident, der_name), ident._joint_lm
    # the joint fit's kernel (named _kernel_terms_real at h/speedL, _kernel_terms since;
    # on the moving modes' rows by index, _kernel_terms_rows, since h/evalcost)
    rows_kern = getattr(ident, "_kernel_terms_rows", None)
    kern = getattr(ident, "_kernel_terms_real", ident._kernel_terms)

    def cnll(p, P, ph, xm, y, M, n, dt, u_lo, u_hi, modes, E0, *bufs):
        counts["nll"] += 1
        t0 = time.perf_counter()
        out = jn(p, P, ph, xm, y, M, n, dt, u_lo, u_hi, modes, E0, *bufs)
        t1 = time.perf_counter()
        # the kernel alone on the same modes (the part of _joint_nll it takes)
        K_ = ph.shape[0]
        x = P @ p
        f = x[modes]
        z = np.exp(np.clip(x[K_ + modes], u_lo, u_hi))
        if rows_kern is not None:

            def k():
                return rows_kern(ph, modes, f, z, n, dt, True)
        else:
            phm = ph if modes.size == K_ else ph[modes]

            def k():
                return kern(phm, f, z, n, dt, True)

        if counts["nll"] == 1:  # the first call from Python compiles or loads its entry
            k()
        t2 = time.perf_counter()
        k()
        t3 = time.perf_counter()
        counts["t_nll"] += t1 - t0
        counts["t_kernel"] += t3 - t2
        counts["ords"] += modes.size * ph.shape[1]
        return out

    def cder(*a):
        counts["derivs"] += 1
        t0 = time.perf_counter()
        try:
            return jd(*a)
        finally:
            counts["t_derivs"] += time.perf_counter() - t0

    def counted(*a, **k):
        c = _caller()
        n0, d0 = counts["nll"], counts["derivs"]
        try:
            return saved(*a, **k)
        finally:
            stats[c][2] += counts["nll"] - n0
            stats[c][3] += counts["derivs"] - d0

    setattr(ident, nll_name, cnll)
    setattr(ident, der_name, cder)
    ident._joint_lm = jl.py_func
    ident._levenberg_marquardt = counted
    try:
        for r, prior in recs:
            bi._ident(r, prior)
    finally:
        setattr(ident, nll_name, jn)
        setattr(ident, der_name, jd)
        ident._joint_lm = jl
        ident._levenberg_marquardt = saved
    return dict(stats), counts


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--zetas", default="0.02,0.078")
    ap.add_argument("--windows", default="1,4")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--top", type=int, default=18)
    args = ap.parse_args()
    logging.disable(logging.WARNING)
    first = True
    for zeta in (float(v) for v in args.zetas.split(",")):
        for nw in (int(v) for v in args.windows.split(",")):
            recs = records(zeta, nw, range(args.seeds))
            # the first pass over the records compiles (or loads from numba's cache) what
            # these records reach; the second is the warm time
            t0 = time.perf_counter()
            for rec in recs:
                bi._ident(*rec)
            t1 = time.perf_counter()
            for rec in recs:
                bi._ident(*rec)
            t = (time.perf_counter() - t1) / len(recs)
            if first:
                print(f"compile / cache load (first pass - warm): {t1 - t0 - t * len(recs):.1f} s")
                first = False
            print(
                f"\n=== zeta {zeta}, {nw} window(s), {len(recs)} records: "
                f"{1e3 * t:.1f} ms per record, {1e3 * t / nw:.1f} ms per window ==="
            )
            pr = cProfile.Profile()
            pr.enable()
            for rec in recs:
                bi._ident(*rec)
            pr.disable()
            for key in ("tottime", "cumulative"):
                s = io.StringIO()
                pstats.Stats(pr, stream=s).sort_stats(key).print_stats(args.top)
                lines = s.getvalue().splitlines()
                start = next(i for i, ln in enumerate(lines) if "ncalls" in ln)
                print(f"-- cProfile by {key} (per {len(recs)} records) --")
                print("\n".join(lines[start : start + args.top + 1]))
            st, cn = lm_split(recs)
            tot = sum(v[1] for v in st.values())
            k = len(recs)
            print(
                f"-- Levenberg-Marquardt by caller (per record; all LM {1e3 * tot / k:.1f} ms"
                f" = {100 * tot / (t * k):.0f} % of the record) --"
            )
            print(
                f"{'caller':40s} {'calls':>7s} {'ms':>7s} {'nll evals':>10s} {'derivs':>7s}"
                f" {'us/nll':>7s}"
            )
            for c, (n, tc, ne, nd) in sorted(st.items(), key=lambda kv: -kv[1][1]):
                print(
                    f"{c:40s} {n / k:7.1f} {1e3 * tc / k:7.2f} {ne / k:10.1f} {nd / k:7.1f}"
                    f" {1e6 * tc / max(ne, 1):7.1f}"
                )
            ne, nd = cn["nll"], cn["derivs"]
            print(
                f"   per evaluation (Python-bodied pass, each compiled call timed with its "
                f"dispatch): _joint_nll {1e6 * cn['t_nll'] / max(ne, 1):.2f} us "
                f"(of it the kernel {1e6 * cn['t_kernel'] / max(ne, 1):.2f} us, "
                f"{cn['ords'] / max(ne, 1):.0f} mode-ordinates), _joint_derivs "
                f"{1e6 * cn['t_derivs'] / max(nd, 1):.2f} us; per record "
                f"{ne / k:.0f} NLL, {nd / k:.0f} derivative evaluations"
            )


if __name__ == "__main__":
    main()
