"""The ζ profile's inner iteration converges (issue 3: honest damping intervals).

At each grid ζ the profile re-optimises log A and the background offset. It used a
fixed five Fisher-scoring steps, which left the profile NLL up to 5.5 above its
converged value (1.3 near the profile minimum, where the 95/99 % interval ends are
read), nearly always too high: intervals too narrow. Now each grid point iterates to
a Newton-decrement tolerance (:func:`_profile_newton`).

On the 21 candidates of the timing record (one 16-s three-axis window, seed 1, the
record of ``bench_identification.py --stages``), against a numpy reference of the
former iteration (the same start and clipped Fisher steps, a fixed count): the new
profile must be no higher than the 30-step reference by more than 1e-6 at any grid
point, nor than the five-step one by more than 10× the stopping rule's 1e-7 (it only
goes further down the same path, each step lowering the NLL); and iterating it further
(cap 100, tolerance 0) must lower it by less than 1e-6.
"""

from __future__ import annotations

import numpy as np
import pytest

import model.identification as ident
from model.cable import preset
from model.synthetic import synthetic_windows

CABLE = preset("papaloapan-sh7-c12")
FS = 60.0


@pytest.fixture(scope="module")
def calls():
    """The (th, grid, stacked bands, dt) of every ``_profile_zeta`` call on the timing record."""
    got = []
    orig = ident._profile_zeta

    def spy(th, bands, dt, grid, *a, **k):
        got.append(
            (
                np.array(th, dtype=float),
                np.array(grid, dtype=float),
                ident._stacked(bands, False),
                float(dt),
            )
        )
        return orig(th, bands, dt, grid, *a, **k)

    mp = pytest.MonkeyPatch()
    mp.setattr(ident, "_profile_zeta", spy)
    try:
        r = synthetic_windows(CABLE, n_windows=1, axes=("x", "y", "z"), seed=1)
        ident.identify_modes(r.windows, FS, r.axes, start_s=r.start_s)
    finally:
        mp.undo()
    assert got and sum(c[0].shape[0] for c in got) >= 10
    return got


def _fixed_steps(th, grid, st, dt, steps):
    """The former profile (numpy): ``steps`` clipped Fisher steps in (log A, db) from the
    ML amplitude scaled by ζ / ζ_ml (above the bin's resolution) and the ML background."""
    ph, x, y, m, _, _, _, lo, hi, n, count = st
    c, G = grid.shape
    prof = np.empty((c, G))
    for i in range(c):
        res = 1.0 / (2 * np.pi * th[i, 0] * n[0] * dt)
        z = grid[i]
        la = th[i, 2] + np.log(np.maximum(z, res) / max(np.exp(th[i, 1]), res))
        db = np.zeros(G)
        parts = []
        for gi in range(n.size):
            s = slice(lo[gi, i], hi[gi, i])
            phr = np.ascontiguousarray(np.repeat(ph[gi, i, s][None], G, axis=0))
            K = ident._kernel_terms(phr, np.full(G, th[i, 0]), z.copy(), n[gi], dt, False)[0]
            mm = m[gi, i, s][None]
            bg = np.exp(th[i, 3] + th[i, 4] * x[gi, i, s])[None] * mm
            parts.append((count[gi], K, bg, mm, y[gi, i, s][None]))
        for it in range(steps + 1):
            sums = np.zeros((6, G))
            for M, K, bg0, mm, yy in parts:
                AK = np.exp(la)[:, None] * K
                bg = bg0 * np.exp(db)[:, None]
                E = AK + bg + (1.0 - mm)
                r = mm / E * (1.0 - yy / E)
                w = mm / E**2
                sums += M * np.array(
                    [
                        (r * AK).sum(1),
                        (r * bg).sum(1),
                        (w * AK * AK).sum(1),
                        (w * AK * bg).sum(1),
                        (w * bg * bg).sum(1),
                        (mm * (np.log(E) + yy / E)).sum(1),
                    ]
                )
            if it == steps:
                break
            g1, g2, h11, h12, h22 = sums[:5]
            det = h11 * h22 - h12 * h12
            la = la - np.clip((h22 * g1 - h12 * g2) / det, -3.0, 3.0)
            db = db - np.clip((h11 * g2 - h12 * g1) / det, -2.0, 2.0)
        prof[i] = sums[5]
    return prof


def test_profile_is_converged_and_never_above_the_fixed_step_one(calls):
    for th, grid, st, dt in calls:
        ph, x, y, m, _, _, _, lo, hi, n, count = st
        args = (th, grid, ph, x, y, m, lo, hi, n, count, dt)
        new, steps = ident._profile_rows(*args, ident._PROFILE_CAP, ident._PROFILE_TOL)
        assert np.all(np.isfinite(new))
        five = _fixed_steps(th, grid, st, dt, 5)
        thirty = _fixed_steps(th, grid, st, dt, 30)
        # never above the former profile by more than the stopping rule allows
        assert np.max(new - five) <= 10 * ident._PROFILE_TOL
        assert np.max(new - thirty) <= 1e-6
        longer, _ = ident._profile_rows(*args, 100, 0.0)
        assert np.max(new - longer) <= 1e-6
        assert np.all(steps <= ident._PROFILE_CAP)
        # the former profile was not converged on this record (the issue)
        assert np.max(five - new) > 1e-3
