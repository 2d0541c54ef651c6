"""Is IDENT's damping of the low modes biased on the benchmark's blocks? A controlled study.

Records from :mod:`model.synthetic`'s exact SDOF accelerations (modal superposition, no
time-domain truth): the benchmark cable (sensor at 6 m), modes 1-16 per plane at the
taut-string-with-sag frequencies, white modal forces of equal intensity (the benchmark's
independent nodal forces: the same force on every mode), scaled so that mode 1's
resonant RMS is the benchmark's (≈ 0.09 m/s² at the sensor, ``--scale``), white sensor
noise of the benchmark's 0.002 m/s² (× ``--noise``), per block 10 contiguous 16-s windows
at 60 Hz on y and z, identified as the benchmark identifies a block
(:func:`model.diagnosis.identify_block` with the model's frequencies as the prior).
Damping per mode: a Rayleigh law ``α/(2ω) + βω/2`` (``--level calm``: the benchmark's
calm hours, ζ₁ ≈ 0.28 %; ``windy``: the drag's added damping of a windy hour on top,
ζ₁ ≈ 0.45 %), the same in both planes.

Per mode and axis over ``--blocks`` blocks:

- found: the share of blocks that report the mode; cens: the share of those whose
  profile is one-sided (95 % lower end 0);
- med ml: the median of ``ζ_ml/ζ`` (one block's ML);
- k exact: the ML ``k`` of ``ζ = k ζ_true`` under the sum of the blocks' own profile
  NLLs (IDENT's grid, interpolated in ln ζ by a monotone cubic): what pooling the
  profiles gives before the diagnosis's approximation (on the default grid itself
  coarse: its 7-point core is up to 2 apart in ln ζ);
- k 1.5 / k 1.0: the same through the diagnosis's approximation of the profiles
  (:class:`model.diagnosis.fit.DampingProfiles`, censored ones widened by
  ``CENSORED_WIDTH_FACTOR`` 1.5 or 1.0);
- cover: the share of blocks whose 95 % interval holds ζ; above: the share whose
  95 % upper end lies below ζ (nominal 2.5 %).

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. .venv/bin/python bench/zeta_bias_study.py \
        --level calm --blocks 1000 [--noise 10] [--core 41]

``--core N`` puts N points (instead of 7) in IDENT's profile core around the ML value:
the reference for what a dense profile gives (docs/diagnosis.md, *h/zbias*).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from scipy.interpolate import PchipInterpolator

import model.diagnosis.fit as fit_mod
import model.identification as ident_mod
from model.diagnosis import identify_block, model_context
from model.diagnosis.benchmark import BenchmarkConfig, benchmark_cable
from model.diagnosis.features import Conditions, stack_features
from model.diagnosis.fit import DampingProfiles
from model.synthetic import _sdof_acceleration, string_frequencies_hz

# Rayleigh α [1/s], β [s] of the benchmark's inherent damping (the middle of its draw,
# α 0.02-0.05, β 2e-5-8e-5) and, for a windy hour, the drag's added damping of modes 1-3
# of a case at C_D ≈ 1.1, U ≈ 7 m/s (≈ +0.11, +0.06, +0.04 pp, falling as 1/n)
LEVELS = {
    "calm": (0.041, 6.7e-5, 0.0),
    "windy": (0.041, 6.7e-5, 0.0011),
}
N_MODES = 16


def dampings(level: str, f_hz: np.ndarray) -> np.ndarray:
    a, b, aero1 = LEVELS[level]
    w = 2 * np.pi * f_hz
    n = np.arange(1, f_hz.size + 1)
    return a / (2 * w) + b * w / 2 + aero1 / n


def block(cable, f_pl, z_pl, scale, noise, rng, n_win=10, fs=60.0, win_s=16.0):
    """One block: (y, z) windows of modal superposition plus sensor noise."""
    dt = 1.0 / fs
    n = round(win_s * fs) * n_win
    shape = np.sin(np.arange(1, N_MODES + 1) * math.pi * cable.sensor_s_m / cable.L0_m)
    th = cable.inclination_rad
    sig = {}
    for p in ("in", "out"):
        s = np.zeros(n)
        for i in range(N_MODES):
            s += shape[i] * _sdof_acceleration(float(f_pl[p][i]), float(z_pl[p][i]), dt, n, rng)
        sig[p] = scale * s
    rec = np.stack([math.cos(th) * sig["in"], sig["out"]])
    rec = rec + noise * rng.standard_normal(rec.shape)
    return np.split(rec, n_win, axis=1)


class Capture:
    """IDENT's per-candidate ζ grid and profile NLL (wrapping ``_profile_summary``)."""

    def __init__(self) -> None:
        self.rows: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._orig = ident_mod._profile_summary

    def __enter__(self):
        def wrap(zgrid, prof, nll):
            self.rows.append((zgrid.copy(), prof.copy(), nll.copy()))
            return self._orig(zgrid, prof, nll)

        ident_mod._profile_summary = wrap
        return self

    def __exit__(self, *a):
        ident_mod._profile_summary = self._orig


def profile_of(cap_rows, zml: float):
    """The captured profile (ln ζ grid, NLL − its minimum) whose ML point is ``zml``."""
    zg, pr, nll = cap_rows[-1]
    i = int(np.argmin(np.min(np.abs(np.log(zg) - math.log(zml)), axis=1)))
    lz = np.log(zg[i])
    p = pr[i] - min(nll[i], pr[i].min())
    keep = np.concatenate([[True], np.diff(lz) > 1e-12])
    return lz[keep], p[keep]


def pooled_k(profiles, zt: float) -> float:
    ks = np.exp(np.linspace(-0.7, 0.7, 281))
    tot = np.zeros(ks.size)
    for lz, p in profiles:
        x = np.clip(np.log(ks * zt), lz[0], lz[-1])
        tot += PchipInterpolator(lz, p)(x)
    return float(ks[int(np.argmin(tot))])


def dp_k(obs, mask, zt: float, factor: float) -> float:
    old = fit_mod.CENSORED_WIDTH_FACTOR
    fit_mod.CENSORED_WIDTH_FACTOR = factor
    try:
        prof = DampingProfiles.of(obs, mask)
        one = np.ones(prof.ml.size)
        ks = np.exp(np.linspace(-0.7, 0.7, 281))
        nll = [np.sum(prof.residuals(k * zt * one)[0] ** 2) for k in ks]
        return float(ks[int(np.argmin(nll))])
    finally:
        fit_mod.CENSORED_WIDTH_FACTOR = old


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--level", choices=sorted(LEVELS), default="calm")
    ap.add_argument("--blocks", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--scale", type=float, default=0.0135, help="record scale (mode 1 RMS)")
    ap.add_argument("--noise", type=float, default=1.0, help="× the benchmark's 0.002 m/s²")
    ap.add_argument("--modes", type=int, default=3, help="report modes 1..this")
    ap.add_argument("--core", type=int, help="points of IDENT's profile core (experiment)")
    args = ap.parse_args()
    if args.core:
        ident_mod._PROFILE_CORE = np.linspace(-1.0, 1.0, args.core)
    cfg = BenchmarkConfig()
    cable = benchmark_cable(cfg)
    ctx = model_context(cable, n_modes=cfg.n_modes, continuum=False)
    f_pl = string_frequencies_hz(cable, N_MODES)
    z_pl = {p: dampings(args.level, f_pl[p]) for p in f_pl}
    rng = np.random.default_rng(args.seed)
    ws, profs = [], {}
    amp = {}
    t0 = time.process_time()
    for b in range(args.blocks):
        wins = block(cable, f_pl, z_pl, args.scale, 0.002 * args.noise, rng)
        with Capture() as cap:
            feat = identify_block(
                wins,
                60.0,
                ("y", "z"),
                start_s=b * 3600.0,
                conditions=Conditions(1.0, 90.0, 20.0),
                n_modes=cfg.n_modes,
                prior_hz=ctx.f0_out.tolist(),
                window_starts_s=[b * 3600.0 + 16.0 * w for w in range(10)],
            )
        ws.append(feat)
        for m in feat.modes:
            if m.n <= args.modes and m.damping_ml:
                profs.setdefault((m.n, m.axis), []).append(profile_of(cap.rows, m.damping_ml))
    ident = ident_mod.identify_modes(
        wins, 60.0, ("y", "z"), n_modes=3, prior_hz=ctx.f0_out.tolist(),
        start_s=[16.0 * w for w in range(10)],
    )  # fmt: skip
    for m in ident.modes:
        amp[(m.n, m.axis)] = m.amplitude_rms
    obs, _ = stack_features(ws, n_max=args.modes)
    print(
        f"level {args.level}, {args.blocks} blocks, noise ×{args.noise}, seed {args.seed} "
        f"({time.process_time() - t0:.0f} s CPU); last block's mode-1 RMS "
        + ", ".join(f"{a} {amp.get((1, a), math.nan):.3f}" for a in ("y", "z"))
        + " m/s²"
    )
    print("mode axis  ζ true %  found  cens  med ml  k exact  k 1.5  k 1.0  cover  above")
    for n in range(1, args.modes + 1):
        for ax, p in (("y", "in"), ("z", "out")):
            zt = float(z_pl[p][n - 1])
            sel = (obs.n == n) & (obs.axis == ax)
            use = sel & (obs.has_damping | obs.has_bound)
            ml = obs.zeta_ml[use]
            cens = ~obs.has_damping[use]
            lo = np.where(cens, 0.0, obs.zeta_lower95[use])
            hi = obs.zeta_upper95[use]
            cover = np.mean((lo <= zt) & (zt <= hi))
            above = np.mean(hi < zt)
            print(
                f"{n:4d} {ax:4s}  {100 * zt:7.3f}  {sel.sum() / args.blocks:5.2f}  "
                f"{cens.mean():4.2f}  {np.median(ml / zt):6.3f}  "
                f"{pooled_k(profs.get((n, ax), []), zt):7.3f}  {dp_k(obs, sel, zt, 1.5):5.3f}  "
                f"{dp_k(obs, sel, zt, 1.0):5.3f}  {cover:5.2f}  {above:5.3f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
