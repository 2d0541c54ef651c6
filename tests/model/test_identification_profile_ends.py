"""The damping's 95/99 % interval ends lie on the profile likelihood (issue 6 through issue 3).

IDENT read the ends off its ζ grid (a core of 7 points over ±4 Fisher stds of ln ζ, up
to ±6, and the search range's ends) by interpolating the profile linearly in ln ζ. On a
one-sided profile (the benchmark's low modes in a 160-s block) the Fisher std is large,
the core's step up to 2 in ln ζ, and the chord crossed 1.92 well short of the profile:
the 95 % upper end lay below the true damping in 8-11 % of mode 1's blocks instead of
2.5 % (bench/zeta_bias_study.py). Now the ends are bracketed by evaluating the profile
at them (:func:`model.identification._refine_profile_ends`) and interpolated in the
signed root (:func:`model.identification._profile_end`).

Records: benchmark-like blocks (the benchmark cable, sensor at 6 m, 10 contiguous 16-s
windows at 60 Hz on y and z, 16 modes per plane under equal white modal forces, the
Rayleigh damping of the benchmark's calm hours, ζ₁ = 0.25 %), the model's frequencies as
the prior, as the diagnosis identifies a block.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import model.identification as ident
from model.diagnosis import model_context
from model.diagnosis.benchmark import BenchmarkConfig, benchmark_cable
from model.synthetic import string_frequencies_hz, synthetic_windows

CFG = BenchmarkConfig()
CABLE = benchmark_cable(CFG)
N_MODES = 16


def _zeta() -> np.ndarray:
    w = 2 * np.pi * string_frequencies_hz(CABLE, N_MODES)["out"]
    return 0.041 / (2 * w) + 6.7e-5 * w / 2


def _block(seed: int):
    return synthetic_windows(
        CABLE,
        n_windows=10,
        damping=_zeta(),
        n_modes=N_MODES,
        axes=("y", "z"),
        snr_db=40.0,
        seed=seed,
    )


@pytest.fixture(scope="module")
def prior():
    return model_context(CABLE, n_modes=CFG.n_modes, continuum=False).f0_out.tolist()


def _identify(r, prior):
    return ident.identify_modes(
        r.windows, 60.0, r.axes, n_modes=CFG.n_modes, prior_hz=prior, start_s=r.start_s
    )


def test_interval_ends_lie_on_the_profile_levels(prior):
    """At the reported 95 % ends and the 99 % upper end of modes 1-5, the profile NLL
    (recomputed there) is 1.92 / 3.32 above its minimum within 0.15 — before, the upper
    95 % end of the one-sided profiles sat as low as 1.0-1.5 above it."""
    got = {}
    orig_z, orig_s = ident._profile_zeta, ident._profile_summary

    def spy_z(th, bands, dt, grid, stacked=None, *a, **k):
        got.setdefault("z", (np.array(th), bands, dt, stacked))
        return orig_z(th, bands, dt, grid, stacked, *a, **k)

    def spy_s(zgrid, prof, nll):
        got["s"] = (zgrid.copy(), prof.copy(), nll.copy())
        return orig_s(zgrid, prof, nll)

    checked = 0
    for seed in range(4):
        got.clear()
        mp = pytest.MonkeyPatch()
        mp.setattr(ident, "_profile_zeta", spy_z)
        mp.setattr(ident, "_profile_summary", spy_s)
        try:
            modes = _identify(_block(seed), prior).modes
        finally:
            mp.undo()
        th, bands, dt, stacked = got["z"]
        zgrid, prof, nll = got["s"]
        assert th.shape[0] == zgrid.shape[0]  # every candidate is fitted in its own band
        rows, pts, levels = [], [], []
        for m in modes:
            if m.n > 5:
                continue
            i = int(np.argmin(np.abs(th[:, 1] - math.log(m.damping_ml))))
            lo, hi = m.damping_interval
            for z, lev in ((hi, ident._CHI2_95_HALF), (m.damping_upper_bound, ident._CHI2_99_HALF)):
                if z < 0.99 * ident.ZETA_MAX:
                    rows.append(i), pts.append(z), levels.append(lev)
            if lo > 0:
                rows.append(i), pts.append(lo), levels.append(ident._CHI2_95_HALF)
        grid = np.tile(zgrid[:, :1], (1, len(pts)))
        grid[rows, np.arange(len(pts))] = pts
        p = orig_z(th, bands, dt, grid, stacked)
        base = np.minimum(nll, prof.min(axis=1))
        d = p[rows, np.arange(len(pts))] - base[rows] - np.array(levels)
        assert np.max(np.abs(d)) < 0.15, d
        checked += len(pts)
    assert checked >= 60


def test_the_upper_end_covers_the_true_damping_of_the_low_modes(prior):
    """Over 120 blocks the true damping of modes 1-2 (480 mode-axis cases, ≈ half of
    them one-sided) lies above the 95 % upper end in at most 5 % (nominal 2.5 %; before
    the fix 8-11 % at mode 1 and ≈ 5 % at mode 2, bench/zeta_bias_study.py)."""
    z = _zeta()
    above = total = 0
    for seed in range(100, 220):
        for m in _identify(_block(seed), prior).modes:
            if m.n <= 2:
                total += 1
                above += m.damping_interval[1] < z[m.n - 1]
    assert total >= 450
    assert above / total <= 0.05, (above, total)
