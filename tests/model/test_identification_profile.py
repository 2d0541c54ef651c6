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
(cap 100, tolerance 0) must lower it by less than 1e-6. Against the former 2-D
iteration run to convergence (200 steps, half the Newton decrement below 1e-13): within
1e-9 at every grid point (the bar was 2e-7; measured 1.6e-10 on 13,000 grid points of
42 records, docs/benchmarks.md "h/speedG").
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


def _band_parts(th, i, z, st, dt):
    """Candidate i's terms per window group for the reference profiles: (window count,
    the kernel at each grid ζ (G, J), the ML background on the band, its mask, the
    ordinates)."""
    ph, x, y, m, _, _, _, lo, hi, n, count = st
    parts = []
    for gi in range(n.size):
        s = slice(lo[gi, i], hi[gi, i])
        phr = np.ascontiguousarray(np.repeat(ph[gi, i, s][None], z.size, axis=0))
        K = ident._kernel_terms(phr, np.full(z.size, th[i, 0]), z.copy(), n[gi], dt, False)[0]
        mm = m[gi, i, s]
        bg = np.exp(th[i, 3] + th[i, 4] * x[gi, i, s]) * mm
        parts.append((count[gi], K, bg, mm, y[gi, i, s]))
    return parts


def _fixed_steps(th, grid, st, dt, steps):
    """The former profile (numpy): ``steps`` clipped Fisher steps in (log A, db) from the
    ML amplitude scaled by ζ / ζ_ml (above the bin's resolution) and the ML background."""
    n = st[9]
    c, G = grid.shape
    prof = np.empty((c, G))
    for i in range(c):
        res = 1.0 / (2 * np.pi * th[i, 0] * n[0] * dt)
        z = grid[i]
        la = th[i, 2] + np.log(np.maximum(z, res) / max(np.exp(th[i, 1]), res))
        db = np.zeros(G)
        parts = _band_parts(th, i, z, st, dt)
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


def _former_newton(th, grid, st, dt, cap=200, tol=1e-13):
    """The former iteration (numpy, per grid point): from the same start, two Fisher
    steps then Newton steps (the Hessian where positive definite) in (log A, db), each
    clipped to (±3, ±2) and halved up to 10 times while it does not lower the NLL (then
    the unclipped step scaled into the box), until half the Newton decrement is below
    ``tol`` or ``cap`` steps."""
    n = st[9]
    c, G = grid.shape
    prof = np.empty((c, G))
    for i in range(c):
        res = 1.0 / (2 * np.pi * th[i, 0] * n[0] * dt)
        z = grid[i]
        parts = _band_parts(th, i, z, st, dt)

        def sums(g, la, db, parts=parts):
            out = np.zeros(9)
            for M, K, bg0, mm, yy in parts:
                AK = np.exp(la) * K[g]
                bg = bg0 * np.exp(db)
                E = AK + bg + (1.0 - mm)
                r = mm / E * (1.0 - yy / E)
                w = mm / E**2
                v = w * (2.0 * yy / E - 1.0)
                g1, g2 = (r * AK).sum(), (r * bg).sum()
                out += M * np.array(
                    [
                        g1,
                        g2,
                        (w * AK * AK).sum(),
                        (w * AK * bg).sum(),
                        (w * bg * bg).sum(),
                        (mm * (np.log(E) + yy / E)).sum(),
                        (v * AK * AK).sum() + g1,
                        (v * AK * bg).sum(),
                        (v * bg * bg).sum() + g2,
                    ]
                )
            return out

        for g in range(G):
            la = th[i, 2] + np.log(max(z[g], res) / max(np.exp(th[i, 1]), res))
            db = 0.0
            out = sums(g, la, db)
            for step in range(cap):
                g1, g2 = out[0], out[1]
                h11, h12, h22 = out[6], out[7], out[8]
                det = h11 * h22 - h12 * h12
                if step < 2 or not (h11 > 0 and det > 1e-12 * h11 * h22):
                    h11, h12, h22 = out[2], out[3], out[4]
                    det = h11 * h22 - h12 * h12
                d1 = (h22 * g1 - h12 * g2) / det
                d2 = (h11 * g2 - h12 * g1) / det
                if not 0.5 * (g1 * d1 + g2 * d2) > tol:
                    break
                new = None
                for way in range(2):
                    if way == 0:
                        e1, e2, t = np.clip(d1, -3, 3), np.clip(d2, -2, 2), 1.0
                    else:
                        e1, e2, t = d1, d2, 1.0 / max(1.0, abs(d1) / 3.0, abs(d2) / 2.0)
                    for _ in range(11):
                        o = sums(g, la - t * e1, db - t * e2)
                        if o[5] < out[5]:
                            new = o
                            break
                        t *= 0.5
                    if new is not None:
                        break
                if new is None:
                    break
                la, db, out = la - t * e1, db - t * e2, new
            prof[i, g] = out[5]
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
        # the former 2-D iteration's minimum at every grid point
        former = _former_newton(th, grid, st, dt)
        assert np.max(np.abs(new - former)) <= 1e-9


def test_groups_and_the_scale_do_not_change_the_profile(calls):
    """One group split into two halves of its window count gives the same sums (the
    groups' path of the compiled sums), and the periodogram and background scaled by
    1e6 (the amplitude with them) move the profile by exactly N log 1e6."""
    th, grid, st, dt = calls[0]
    ph, x, y, m, _, _, _, lo, hi, n, count = st
    args = (th, grid, ph, x, y, m, lo, hi, n, count, dt)
    one, _ = ident._profile_rows(*args, ident._PROFILE_CAP, ident._PROFILE_TOL)

    def two(a):
        return np.ascontiguousarray(np.concatenate([a, a]))

    split = (th, grid, two(ph), two(x), two(y), two(m), two(lo), two(hi), two(n))
    halves, _ = ident._profile_rows(
        *split, two(count / 2.0), dt, ident._PROFILE_CAP, ident._PROFILE_TOL
    )
    assert np.max(np.abs(halves - one)) <= 1e-9 * np.max(np.abs(one))
    k = 1e6
    th_k = th.copy()
    th_k[:, 2:4] += np.log(k)
    scaled, _ = ident._profile_rows(
        th_k, grid, ph, x, y * k, m, lo, hi, n, count, dt, ident._PROFILE_CAP, ident._PROFILE_TOL
    )
    N = np.array([count @ (m[:, i] > 0).sum(axis=1) for i in range(th.shape[0])])
    assert np.max(np.abs(scaled - N[:, None] * np.log(k) - one)) <= 1e-9 * np.max(np.abs(one))


def test_the_log_of_a_product_falls_back_to_a_sum_of_logs():
    v = np.full(400, 1e-3)
    p = np.prod(v)  # underflows to 0
    assert p == 0.0
    assert ident._log_of_product(p, v) == pytest.approx(400 * np.log(1e-3), rel=1e-12)
    assert ident._log_of_product(np.prod(v[:10]), v[:10]) == pytest.approx(
        10 * np.log(1e-3), rel=1e-12
    )
