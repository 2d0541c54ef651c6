"""IDENT's frequency and damping of broad (heavily damped) modes (docs/diagnosis.md, Limits).

Sums of independent single-mode acceleration responses (modes n f1, n = 1..10, the
same ζ for all, each forced by its own white noise held over 1/240 s — the exact
zero-order-hold discretisation, so the poles are exact — weighted by
``sin(nπ·6/93.7)`` as at the benchmark's sensor) on two axes, 160 s at 60 Hz after
60 s of spin-up, cut into 10 consecutive 16-s windows and identified by
:func:`model.identification.identify_modes` with the exact frequencies as prior.
Prints the mean relative frequency error per mode (with its standard error) and the
mean identified damping, for each ζ given. ``--force-tilt s`` shapes each mode's force
spectrum as ``(max(f, f1/2)/f1)^s`` (periodic FFT filter of the white sequence, so still
stationary; wind buffeting in the inertial range is s = −5/3), which the identification's
white-force kernel does not model: the residual bias of a force tilt. The records' white
part is 4 × the force's level (the hold over 1/240 s, sampled at 60 Hz): flat, the
background's.

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python bench/ident_broad_peak_bias.py --zeta 0.01 0.002
    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python bench/ident_broad_peak_bias.py --zeta 0.02 \
        --force-tilt -1.6667
"""

from __future__ import annotations

import argparse
import math

import numpy as np
from scipy.signal import cont2discrete, lfilter, ss2tf

from model.identification import identify_modes

F1_HZ = 1.4682
FS_SIM, FS = 240, 60
RECORD_S, SPINUP_S, WINDOW_S = 160, 60, 16


def force(nt: int, rng: np.random.Generator, tilt: float) -> np.ndarray:
    """``nt`` samples of unit white noise at FS_SIM, its spectrum shaped by ``f^tilt``."""
    x = rng.standard_normal(nt)
    if tilt == 0.0:
        return x
    f = np.fft.rfftfreq(nt, 1 / FS_SIM)
    g = (np.maximum(f, 0.5 * F1_HZ) / F1_HZ) ** (0.5 * tilt)
    return np.fft.irfft(np.fft.rfft(x) * g, nt)


def response(zeta: float, n_modes: int, rng: np.random.Generator, tilt: float = 0.0) -> np.ndarray:
    """(2, n) acceleration records at FS of the summed single-mode responses."""
    nt = (RECORD_S + SPINUP_S) * FS_SIM
    sig = np.zeros((2, nt))
    for ax in range(2):
        for n in range(1, n_modes + 1):
            w = 2 * math.pi * n * F1_HZ
            A = np.array([[0.0, 1.0], [-w * w, -2 * zeta * w]])
            B = np.array([[0.0], [1.0]])
            C = np.array([[-w * w, -2 * zeta * w]])
            Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, C, np.array([[1.0]])), 1 / FS_SIM, "zoh")
            num, den = ss2tf(Ad, Bd, Cd, Dd)
            phi = math.sin(n * math.pi * 6 / 93.7)
            sig[ax] += lfilter(num[0], den, force(nt, rng, tilt) * phi)
    return sig[:, SPINUP_S * FS_SIM :: FS_SIM // FS]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--zeta", type=float, nargs="+", default=[0.01, 0.002])
    ap.add_argument("--reps", type=int, default=12)
    ap.add_argument("--modes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--force-tilt", type=float, default=0.0, help="force spectrum ∝ f^s")
    args = ap.parse_args()
    nwin = WINDOW_S * FS
    for zeta in args.zeta:
        rng = np.random.default_rng(args.seed)
        err = {n: [] for n in range(1, args.modes + 1)}
        zid = {n: [] for n in range(1, args.modes + 1)}
        for _ in range(args.reps):
            sig = response(zeta, args.modes, rng, args.force_tilt)
            wins = [sig[:, k * nwin : (k + 1) * nwin] for k in range(RECORD_S // WINDOW_S)]
            ident = identify_modes(
                wins,
                FS,
                ("y", "z"),
                n_modes=args.modes,
                prior_hz=[n * F1_HZ for n in range(1, args.modes + 1)],
                start_s=[float(WINDOW_S * k) for k in range(len(wins))],
            )
            for m in ident.modes:
                if m.axis == "z":
                    err[m.n].append(m.frequency_hz / (m.n * F1_HZ) - 1)
                    if m.damping_ratio is not None:
                        zid[m.n].append(m.damping_ratio)
        for n in range(1, args.modes + 1):
            e = np.array(err[n])
            z = f"{100 * np.mean(zid[n]):.3f} %" if zid[n] else "-"
            print(
                f"ζ {100 * zeta:.2f} %  n={n:2d}  f error {100 * e.mean():+.3f} ± "
                f"{100 * e.std() / math.sqrt(len(e)):.3f} %  identified ζ {z}",
                flush=True,
            )


if __name__ == "__main__":
    main()
