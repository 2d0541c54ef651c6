"""The damping two versions of the model report on the compare-modes records (h/mainlm, h/freepow).

The records of ``bench/bench_identification.py --compare-modes`` without
``--peer-records`` (axes x, y, z, the default modes and ``f_max_hz``, each without a prior
and with the bench's model prior), seeds ``--first-seed`` on: per (prior or none, axis),
for ``identify_modes`` of ``OLD_DIR`` and of ``NEW_DIR`` (each ``git archive REV model |
tar -x -C D``, then D/model; NEW_DIR defaults to the working tree's model): how many modes
report a damping ratio, their median ``|ζ − ζ_true| / ζ_true``, the bias (median
``ln ζ/ζ_true``) and the share with ``|ζ − ζ_true| ≤ 2 std`` (coverage). Written for the
main fits' refit steps (h/mainlm: the free joint fit nearer its optimum reports worse
damping without a prior) and the free fit's power-law rule (h/freepow).

    PYTHONPATH=. OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/main_lm_zeta.py OLD_DIR \
        [--new NEW_DIR] --zeta 0.02 --windows 1 [--seeds 20] [--first-seed 100]
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections import defaultdict

import numpy as np

from model.identification import identify_modes
from model.synthetic import synthetic_windows

sys.path.insert(0, "bench")

import bench_identification as bi


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("old")
    ap.add_argument("--new", default=None)
    ap.add_argument("--zeta", type=float, default=0.02)
    ap.add_argument("--windows", type=int, default=1)
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=100)
    args = ap.parse_args()
    logging.disable(logging.WARNING)
    fns = (
        bi._load_module(args.old).identify_modes,
        bi._load_module(args.new).identify_modes if args.new else identify_modes,
    )
    zeta = args.zeta
    st: dict = defaultdict(lambda: ([], []))
    for s in range(args.first_seed, args.first_seed + args.seeds):
        r = synthetic_windows(
            bi.CABLE, n_windows=args.windows, axes=("x", "y", "z"), damping=zeta, seed=s
        )
        for prior in (None, bi.model_prior(r.true_frequencies_hz["z"], s)):
            for i, fn in enumerate(fns):
                for m in fn(r.windows, bi.FS, r.axes, start_s=r.start_s, prior_hz=prior).modes:
                    if m.damping_ratio is not None:
                        sd = m.damping_std if m.damping_std is not None else np.inf
                        st[(prior is not None, m.axis)][i].append(
                            (m.damping_ratio, abs(m.damping_ratio - zeta) <= 2.0 * sd)
                        )
    print(f"zeta {zeta}, {args.windows} window(s), seeds {args.first_seed}+{args.seeds}")
    print("  (modes, median |dz|/z, median ln z/z_true, ±2 std coverage) old | new")
    for (has_prior, axis), ab in sorted(st.items()):
        out = []
        for v in ab:
            z = np.array([x[0] for x in v])
            c = np.array([x[1] for x in v])
            if z.size:
                out.append(
                    f"{z.size:4d} {np.median(np.abs(z - zeta)) / zeta:.3f} "
                    f"{np.median(np.log(z / zeta)):+.3f} {c.mean():.0%}"
                )
            else:
                out.append("   0")
        print(f"  {'prior' if has_prior else 'none '} {axis}: {out[0]} | {out[1]}")


if __name__ == "__main__":
    main()
