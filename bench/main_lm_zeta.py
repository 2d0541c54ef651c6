"""The damping reported by two versions of the model on the compare-modes records (h/mainlm).

The records of ``bench/bench_identification.py --compare-modes`` without
``--peer-records`` (axes x, y, z, the default modes and ``f_max_hz``, each without a prior
and with the bench's model prior), seeds ``--first-seed`` on: per (prior or none, axis),
how many modes report a damping ratio and their median ``|ζ − ζ_true| / ζ_true``, for
``identify_modes`` of ``OLD_DIR`` and of ``NEW_DIR`` (each ``git archive REV model | tar
-x -C D``, then D/model; NEW_DIR defaults to the working tree's model). Written for the
main fits' refit steps (h/mainlm): the free joint fit nearer its optimum reports worse
damping without a prior.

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
                        st[(prior is not None, m.axis)][i].append(
                            abs(m.damping_ratio - zeta) / zeta
                        )
    print(f"zeta {zeta}, {args.windows} window(s), seeds {args.first_seed}+{args.seeds}")
    for (has_prior, axis), (a, b) in sorted(st.items()):
        ma = np.median(a) if a else np.nan
        mb = np.median(b) if b else np.nan
        print(
            f"  {'prior' if has_prior else 'none '} {axis}: old {len(a):4d} modes, median "
            f"|dz|/z {ma:.3f} | new {len(b):4d} modes, {mb:.3f}"
        )


if __name__ == "__main__":
    main()
