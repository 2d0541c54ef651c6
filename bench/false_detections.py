"""False detections of the broad-mode path on records without the mode (issue 3).

The peer table's records (``bench/bench_identification.py``: axes y, z, eight modes,
16-s windows, ζ = 7.8 % or ``--zeta``, the model prior with its std ``prior_rel_std``
1.02 %; ``--prior-rel-std 0``: none), generated without mode k (k = 2…5) on both axes
or on z only (its frequency put above the Nyquist frequency:
``synthetic_windows(frequencies_hz=...)``), the prior still listing it; the records of
``tests/model/test_series_prior.py::_without``. Per setting (windows, planes without the
mode) over the seeds × modes: how often mode k is reported where it is absent (z; and y
too when absent on both), the absent mode's own likelihood ratio on z (the joint fit's,
before the sum over the axes: median, 90 % point, maximum), and when it is absent on z
only, how often y, which carries it, reports it.

    PYTHONPATH=. OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/false_detections.py \
        [--seeds 15] [--first-seed 0] [--windows 1,4] [--zeta 0.078] [--prior-rel-std 0]
        [--planes both,z]
"""

from __future__ import annotations

import argparse
import logging

import numpy as np

import model.identification as ident
from model.cable import preset
from model.synthetic import string_frequencies_hz, synthetic_windows

CABLE = preset("papaloapan-sh7-c12")


def case(
    seed: int, k: int, planes: tuple, nw: int, zeta: float = 0.078, prior_std: float = 0.0102
) -> tuple[set, float]:
    """The axes reporting mode k, and its own ratio on z (the joint fit's)."""
    f8 = string_frequencies_hz(CABLE, 8)
    fh = {p: f8[p].copy() for p in ("in", "out")}
    for p in planes:
        fh[p][k - 1] = 1e3  # above the Nyquist frequency: not generated
    r = synthetic_windows(
        CABLE, n_windows=nw, axes=("y", "z"), damping=zeta, n_modes=8, seed=seed,
        frequencies_hz=fh,
    )  # fmt: skip
    rng = np.random.default_rng([seed, 20261213])
    prior = f8["out"] * (1 + rng.normal(0, 0.01)) * (1 + rng.normal(0, 0.002, 8))
    own = []
    orig = ident._joint_fit

    def spy(g, cand_n, cand_a, *a, **kw):
        out = orig(g, cand_n, cand_a, *a, **kw)
        z = r.axes.index("z")
        own.extend(out[3][(cand_n == k) & (cand_a == z)].tolist())
        return out

    ident._joint_fit = spy
    try:
        res = ident.identify_modes(
            r.windows, 60.0, r.axes, f_max_hz=13.0, start_s=r.start_s, prior_hz=prior,
            prior_rel_std=prior_std or None,
        )  # fmt: skip
    finally:
        ident._joint_fit = orig
    return {m.axis for m in res.modes if m.n == k}, (max(own) if own else float("nan"))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=15)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--windows", default="1,4")
    ap.add_argument("--zeta", type=float, default=0.078)
    ap.add_argument("--prior-rel-std", type=float, default=0.0102, help="0: none")
    ap.add_argument("--planes", default="both,z", help="where the mode is absent")
    args = ap.parse_args()
    logging.disable(logging.WARNING)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    for nw in (int(v) for v in args.windows.split(",")):
        for planes, name in ((("in", "out"), "both axes"), (("out",), "z only")):
            if name.split()[0] not in args.planes.split(","):
                continue
            found, lrs = [], []
            for s in seeds:
                for k in (2, 3, 4, 5):
                    axes, lr = case(s, k, planes, nw, args.zeta, args.prior_rel_std)
                    found.append(axes)
                    lrs.append(lr)
            lr = np.array(lrs)
            z = sum("z" in a for a in found)
            y = sum("y" in a for a in found)
            q = np.nanquantile(lr, [0.5, 0.9])
            line = (
                f"ζ {args.zeta}, {nw} window(s), absent on {name}: reported on z {z} of "
                f"{len(found)}"
                f"{f', on y {y}' if len(planes) == 2 else ''}; own ratio on z median "
                f"{q[0]:.3g}, 90 % {q[1]:.3g}, max {np.nanmax(lr):.3g}"
            )
            if len(planes) == 1:
                line += f"; y (carries it) reports it in {y} of {len(found)}"
            print(line, flush=True)


if __name__ == "__main__":
    main()
