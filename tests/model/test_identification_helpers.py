"""The compiled small helpers of model.identification against their numpy forms.

The helpers replaced numpy code for speed (docs/benchmarks.md, dc07f30 → h/speed4)
and must give the same numbers: the references below are that numpy code. Exact
equality where the arithmetic is the same (medians, peak indices, half-power
widths on the same operations); 1e-12 relative for the inverse (a different
elimination order). Random inputs from fixed seeds, including masked ordinates,
empty rows and a matrix that needs row pivoting.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.ndimage import median_filter, percentile_filter
from scipy.signal import find_peaks

from model.identification import (
    _band_arrays,
    _dominant_pair,
    _dominant_pair_fast,
    _find_peaks_hd,
    _gauss_jordan_inverse,
    _grid_search,
    _grid_trials,
    _half_power_width,
    _harmonic_scores,
    _inverse,
    _inverse5,
    _masked_median,
    _median,
    _peaks_near,
    _rank_filter_nearest,
    _ssi_band_spectra,
    _ssi_order2,
    expected_periodogram,
)


def _ref_half_power_width(f, y, m):
    yy = np.where(m > 0, y, -np.inf)
    k = np.argmax(yy, axis=1)
    c, J = y.shape
    rows = np.arange(c)
    half = 0.5 * yy[rows, k]
    j = np.arange(J)[None, :]
    below = (yy < half[:, None]) & (m > 0)
    left = np.where(below & (j < k[:, None]), j, -1).max(axis=1)
    right = np.where(below & (j > k[:, None]), j, J).min(axis=1)
    ok = (left >= 0) & (right < J)
    left_c, right_c = np.clip(left, 0, J - 2), np.clip(right, 1, J - 1)

    def cross(i0, i1):
        y0, y1 = y[rows, i0], y[rows, i1]
        t = (half - y0) / np.where(y1 != y0, y1 - y0, 1.0)
        return f[rows, i0] + t * (f[rows, i1] - f[rows, i0])

    return np.where(ok, cross(right_c - 1, right_c) - cross(left_c, left_c + 1), np.nan)


def _ref_peaks_near(freq, p, f, tol):
    df = freq[1] - freq[0]
    nf = freq.size
    lo = np.maximum(1, np.floor((f - tol) / df).astype(int))
    hi = np.minimum(nf - 2, np.ceil((f + tol) / df).astype(int))
    width = max(1, int(np.max(hi - lo)) + 1)
    idx = lo[:, None] + np.arange(width)[None, :]
    rows = np.arange(f.size)
    vals = np.where(idx <= hi[:, None], p[rows[:, None], np.clip(idx, 0, nf - 1)], -np.inf)
    k = lo + np.argmax(vals, axis=1)
    kc = np.clip(k, 1, nf - 2)
    y0, y1, y2 = (np.log(np.maximum(p[rows, kc + d], 1e-300)) for d in (-1, 0, 1))
    den = y0 - 2 * y1 + y2
    d = np.where(den < 0, 0.5 * (y0 - y2) / np.where(den < 0, den, -1.0), 0.0)
    fk = freq[kc] + np.clip(d, -0.5, 0.5) * df
    bad = hi < lo
    return np.where(bad, -1, k), np.where(bad, f, fk)


def _ref_harmonic_scores(fp, wp, f0, df):
    n = np.maximum(np.rint(fp[None, :] / f0[:, None]), 1.0)
    tol = np.maximum(2 * df, 0.015 * fp[None, :])
    hit = (np.abs(fp[None, :] - n * f0[:, None]) <= tol) & (tol <= 0.25 * f0[:, None])
    gain = np.sum(hit * wp[None, :], axis=1)
    top = np.max(np.where(hit, n, 0.0), axis=1)
    present = np.zeros((f0.size, int(np.max(n)) + 1), dtype=bool)
    rows = np.broadcast_to(np.arange(f0.size)[:, None], n.shape)
    present[rows[hit], n.astype(int)[hit]] = True
    matched = present.sum(axis=1)
    cnt = hit.sum(axis=1)
    srt = np.sort(np.where(hit, wp[None, :], np.inf), axis=1)
    r_ = np.arange(f0.size)
    mid = 0.5 * (srt[r_, np.maximum(cnt - 1, 0) // 2] + srt[r_, cnt // 2 - (cnt == 0)])
    med = np.where(cnt > 0, mid, 0.0)
    return 2.0 * gain - med * np.maximum(top - matched, 0.0), matched


def test_medians_equal_numpy():
    rng = np.random.default_rng(11)
    for n in range(1, 30):
        v = np.exp(rng.normal(size=n))
        assert _median(v) == np.median(v)
    y = rng.exponential(size=(40, 25))
    m = (rng.random((40, 25)) > 0.4).astype(float)
    m[0] = 0.0  # no unmasked ordinate: NaN
    ys = np.sort(np.where(m > 0, y, np.inf), axis=1)
    cnt = np.sum(m > 0, axis=1)
    lo, hi = np.maximum(cnt - 1, 0) // 2, np.minimum(cnt // 2, 24)
    ref = np.where(cnt > 0, 0.5 * (ys[np.arange(40), lo] + ys[np.arange(40), hi]), np.nan)
    np.testing.assert_array_equal(_masked_median(y, m), ref)


def test_half_power_width_equals_numpy_form():
    rng = np.random.default_rng(12)
    f = np.linspace(2.0, 3.0, 31)[None, :].repeat(60, axis=0)
    centre = rng.uniform(2.2, 2.8, (60, 1))
    y = 1.0 / (1.0 + ((f - centre) / rng.uniform(0.01, 0.3, (60, 1))) ** 2)
    y += 0.05 * rng.random(y.shape)
    m = np.ones_like(y)
    m[:20, -4:] = 0.0  # masked edges; some widths run out of the band (NaN)
    got, ref = _half_power_width(f, y, m), _ref_half_power_width(f, y, m)
    assert np.isfinite(ref).sum() > 30 and np.isnan(ref).sum() > 0
    np.testing.assert_array_equal(got, ref)


def test_peaks_near_equals_numpy_form():
    rng = np.random.default_rng(13)
    freq = np.arange(481) / 16.0
    p = rng.exponential(size=(3, 481)) * (1.0 + 50.0 * (np.sin(freq) ** 40))[None, :]
    rows = rng.integers(0, 3, 50)
    f = rng.uniform(-0.5, 30.5, 50)  # some windows fall off the grid: k = -1
    tol = rng.uniform(0.05, 0.5, 50)
    k, fk = _peaks_near(freq, p, f, tol, rows)
    k_ref, fk_ref = _ref_peaks_near(freq, p[rows], f, tol)
    assert np.any(k_ref == -1)
    np.testing.assert_array_equal(k, k_ref)
    np.testing.assert_array_equal(fk, fk_ref)


def test_harmonic_scores_equal_numpy_form():
    rng = np.random.default_rng(14)
    df = 1.0 / 16.0
    f0_true = 1.03
    fp = np.concatenate([f0_true * np.arange(1, 12) * (1 + 0.002 * rng.normal(size=11)),
                         rng.uniform(0.5, 20.0, 6)])  # fmt: skip
    wp = rng.uniform(0.5, 8.0, fp.size)
    f0 = np.arange(0.3, 12.0, 0.25 * df)
    score, matched = _harmonic_scores(fp, wp, f0, df)
    s_ref, m_ref = _ref_harmonic_scores(fp, wp, f0, df)
    np.testing.assert_array_equal(matched, m_ref)
    # the same terms; the sums' order may differ (numpy sums pairwise)
    np.testing.assert_allclose(score, s_ref, rtol=1e-13, atol=1e-12)
    assert abs(f0[np.argmax(score)] - f0_true) < 2 * df


def test_gauss_jordan_inverse_matches_lapack():
    rng = np.random.default_rng(15)
    A = rng.normal(size=(60, 5, 5))
    F = A @ np.swapaxes(A, 1, 2) + 0.1 * np.eye(5)
    np.testing.assert_allclose(_inverse5(F), _inverse(F), rtol=1e-12, atol=1e-12)
    P = np.array([[0.0, 2.0, 1.0], [1.0, 0.0, 0.0], [3.0, 1.0, 4.0]])  # needs pivoting
    np.testing.assert_allclose(_gauss_jordan_inverse(P) @ P, np.eye(3), atol=1e-14)


def test_pentadiagonal_and_rank4_blocks_equal_their_dense_products():
    """The exact stage's structured products (h/speed5) against dense numpy: the
    background's pentadiagonal T diag(d) Tᵀ times C⁻¹ and its trace with H, and the
    rank-4/rank-8 blocks of the band covariance and its derivatives (1e-12 relative:
    a different summation order)."""
    from model.identification import (
        _add_penta,
        _penta,
        _rank4_blocks,
        _re_tr_penta,
        _times_penta,
    )

    rng = np.random.default_rng(5)
    for J in (1, 2, 3, 5, 21):
        cplx = lambda *s: rng.standard_normal(s) + 1j * rng.standard_normal(s)  # noqa: E731
        d = rng.uniform(0.1, 2.0, J + 2)
        m = (rng.uniform(size=J) > 0.2).astype(float)
        P = np.zeros((J, J), dtype=complex)
        _add_penta(P, d, m)
        p0, p1, p2 = _penta(d, m)
        A = cplx(J, J)
        out = np.empty((J, J), dtype=complex)
        _times_penta(A, p0, p1, p2, out)
        np.testing.assert_allclose(out, A @ P, rtol=1e-12, atol=1e-12 * np.abs(A @ P).max())
        ref = float(np.real(np.trace(A @ P)))
        assert abs(_re_tr_penta(A, p0, p1, p2) - ref) <= 1e-12 * (1.0 + abs(ref))
        TU, TW, TdU, TdW = cplx(J, 4), cplx(J, 4), cplx(2 * J, 4), cplx(2 * J, 4)
        D0, Dfz = np.empty((J, J), dtype=complex), np.empty((J, 2 * J), dtype=complex)
        _rank4_blocks(TU, TdU, TW, TdW, D0, Dfz)
        np.testing.assert_allclose(D0, TU @ TW.T, rtol=1e-12, atol=1e-13)
        for k in range(2):
            ref_k = TdU[k * J : (k + 1) * J] @ TW.T + TU @ TdW[k * J : (k + 1) * J].T
            np.testing.assert_allclose(Dfz[:, k * J : (k + 1) * J], ref_k, rtol=1e-12, atol=1e-12)


def test_rank_filter_equals_scipy_including_ties_and_short_arrays():
    """The sliding sorted window returns scipy's order statistics exactly (percentile
    20 over 49 samples as in the harmonic vote, the running median of prior_scale, and
    random sizes/ranks, rounded data with ties and plateaus, arrays shorter than the
    window)."""
    rng = np.random.default_rng(3)
    x = rng.exponential(size=370)
    np.testing.assert_array_equal(
        _rank_filter_nearest(x, 49, 9), percentile_filter(x, 20, size=49, mode="nearest")
    )
    np.testing.assert_array_equal(
        _rank_filter_nearest(x, 17, 8), median_filter(x, size=17, mode="nearest")
    )
    for t in range(300):
        n, size = int(rng.integers(1, 200)), int(rng.integers(1, 60))
        rank = int(rng.integers(0, size))
        v = rng.exponential(size=n)
        if t % 2:
            v = np.round(v, 1)
        np.testing.assert_array_equal(
            _rank_filter_nearest(v, size, rank),
            percentile_filter(v, 100.0 * (rank + 0.5) / size, size=size, mode="nearest"),
        )


def test_find_peaks_equals_scipy():
    """Height and distance selection as scipy's (plateaus included: data rounded to
    0.1 give flat tops; without the distance rule, where equal heights cannot reorder)."""
    rng = np.random.default_rng(4)
    for t in range(400):
        x = rng.exponential(size=int(rng.integers(1, 400)))
        h = float(rng.uniform(0.0, 2.0))
        if t % 2:
            np.testing.assert_array_equal(
                _find_peaks_hd(x, h, 3), find_peaks(x, height=h, distance=3)[0]
            )
        else:
            x = np.round(x, 1)
            np.testing.assert_array_equal(_find_peaks_hd(x, h, 1), find_peaks(x, height=h)[0])
    assert _find_peaks_hd(np.array([0.0, 2.0, 1.0, 3.0, 0.0]), 0.5, 3).tolist() == [3]


@pytest.mark.parametrize("fn", [_dominant_pair, _dominant_pair_fast])
def test_dominant_pair_spans_lapack_dominant_subspace(fn):
    """The two eigenpairs of largest |λ| of symmetric (Hankel, random, near-degenerate
    ±λ, a dominant pair well above the rest) matrices: eigenvalues to 1e-13 of ||H||,
    H v = λ v and orthonormal vectors to 1e-13, the same invariant subspace as LAPACK's
    eigh where it is well separated (the subspace iteration of _dominant_pair_fast
    converges on the last kind and falls back to _dominant_pair on the others)."""
    rng = np.random.default_rng(5)
    for t in range(300):
        p = int(rng.integers(3, 20))
        if t % 3 == 0:
            r = rng.normal(size=2 * p - 1)
            H = r[np.add.outer(np.arange(p), np.arange(p))]
        elif t % 3 == 1:
            A = rng.normal(size=(p, p))
            H = A + A.T
        else:
            U, _ = np.linalg.qr(rng.normal(size=(p, p)))
            lam = rng.uniform(-1.0, 1.0, p)
            lam[:2] = [5.0, -5.0 + 1e-9] if t % 2 else [20.0, -3.0 * rng.uniform(1.0, 5.0)]
            lam[2:] *= 0.1 if t % 2 == 0 else 1.0
            H = (U * lam) @ U.T
        lam, V = fn(H)
        ref, W = np.linalg.eigh(H)
        order = np.argsort(-np.abs(ref))
        scale = np.abs(ref).max()
        assert abs(lam[0]) >= abs(lam[1])
        np.testing.assert_allclose(np.sort(lam), np.sort(ref[order[:2]]), atol=1e-13 * scale)
        np.testing.assert_allclose(H @ V, V * lam, atol=1e-13 * scale)
        np.testing.assert_allclose(V.T @ V, np.eye(2), atol=1e-13)
        gap = abs(ref[order[1]]) - abs(ref[order[2]])
        if gap > 1e-3 * scale:
            P = W[:, order[:2]] @ W[:, order[:2]].T
            np.testing.assert_allclose(V @ V.T, P, atol=1e-10)


def _ref_ssi_spectra(corr, rows, lo, hi, n, dt):
    """The former numpy form of the SSI band spectra (a7a67cb _ssi_crosscheck)."""
    bin2 = 1.0 / (2 * n * dt)
    k_lo = np.maximum(1, np.ceil(lo / bin2).astype(int))
    k_hi = np.minimum(n - 1, np.floor(hi / bin2).astype(int))
    k = k_lo[:, None] + np.arange(max(1, int(np.max(k_hi - k_lo)) + 1))[None, :]
    t = np.clip((k * bin2 - lo[:, None]) / (hi - lo)[:, None], 0.0, 1.0)
    edge = np.clip(np.minimum(t, 1.0 - t) / 0.25, 0.0, 1.0)
    taper = np.where(k <= k_hi[:, None], np.sin(0.5 * np.pi * edge) ** 2, 0.0)
    return np.take_along_axis(corr[rows], np.minimum(k, n), axis=1) * taper, k


def _ref_ssi_order2(spec, k, d, n, p, dt, fc):
    """Order-2 covariance SSI with LAPACK's eigh (the former form of _ssi_order2)."""
    f_out, z_out = np.full(fc.size, np.nan), np.full(fc.size, np.nan)
    for i in range(fc.size):
        lag = d[i] * np.arange(1, 2 * p)
        r = (spec[i][None, :] * np.cos(np.pi * np.outer(lag, k[i]) / n)).sum(axis=1)
        r /= n * (1.0 - lag / n)
        H = r[np.add.outer(np.arange(p), np.arange(p))]
        lam, V = np.linalg.eigh(H)
        o = np.argsort(-np.abs(lam))[:2]
        O = V[:, o] * np.sqrt(np.abs(lam[o]))
        A = np.linalg.solve(O[:-1].T @ O[:-1], O[:-1].T @ O[1:])
        best = np.inf
        for mu in np.linalg.eigvals(A).astype(complex):
            s = np.log(mu) / (d[i] * dt)
            fr, zr = abs(s) / (2 * np.pi), -s.real / abs(s)
            score = abs(fr - fc[i]) + 1e9 * (zr <= 0) + 1e9 * (s.imag < 0)
            if score < best:
                best, f_out[i], z_out[i] = score, fr, zr
    return f_out, z_out


def test_ssi_band_spectra_and_poles_equal_the_lapack_form():
    """The compiled SSI cross-check (band spectra, the dominant pair of the 16 × 16
    Hankel matrix instead of LAPACK's full eigh) against its former numpy/LAPACK form
    on the averaged 2N-grid periodogram of noisy damped modes: spectra to 1e-14, the
    poles' frequency and damping to 1e-9 relative; and the poles are the modes'."""
    rng = np.random.default_rng(6)
    n, dt = 960, 1.0 / 60
    t = np.arange(n) * dt
    f_true = np.array([1.47, 2.94, 4.41, 7.35])
    z_true = 0.02
    corr = []
    for _ in range(3):  # three axes, 8 windows each of free decays + noise
        acc = np.zeros(n + 1)
        for _w in range(8):
            x = 0.05 * rng.normal(size=n)
            for f in f_true:
                wd = 2 * np.pi * f * np.sqrt(1 - z_true**2)
                a = rng.normal(size=2)
                env = np.exp(-z_true * 2 * np.pi * f * t)
                x += env * (a[0] * np.cos(wd * t) + a[1] * np.sin(wd * t))
            acc += np.abs(np.fft.rfft(x - x.mean(), n=2 * n)) ** 2 * dt / n
        corr.append(acc / 8)
    corr = np.array(corr)
    rows = np.repeat(np.arange(3), f_true.size)
    fc = np.tile(f_true, 3) * (1 + 0.002 * rng.normal(size=rows.size))
    hb = np.full(rows.size, 0.6)
    lo, hi = fc - hb, fc + hb
    spec, k = _ssi_band_spectra(corr, rows, lo, hi, n, dt)
    ref_spec, ref_k = _ref_ssi_spectra(corr, rows, lo, hi, n, dt)
    np.testing.assert_array_equal(k, ref_k)
    np.testing.assert_allclose(spec, ref_spec, rtol=1e-14, atol=0)
    d = np.maximum(1, np.floor(0.4 / (dt * (fc + hb)))).astype(int)
    f_s, z_s = _ssi_order2(spec, k, d, n, 16, dt, fc)
    f_r, z_r = _ref_ssi_order2(spec, k, d, n, 16, dt, fc)
    np.testing.assert_allclose(f_s, f_r, rtol=1e-9)
    np.testing.assert_allclose(z_s, z_r, rtol=1e-9)
    np.testing.assert_allclose(f_s, np.tile(f_true, 3), rtol=0.01)
    assert np.all((z_s > 0.005) & (z_s < 0.08))


def _ref_grid_trials(f_band, y, m, bg, f, zeta, n, dt):
    """The trials' profiled-amplitude Whittle NLL and log A with the numpy kernel
    (:func:`expected_periodogram` on the band's Fourier-grid ordinates), one trial at
    a time, the sums and logs term by term (the form of _amplitude_newton, 33160fb)."""
    nll, las = [], []
    for fp, zp in zip(f, zeta, strict=True):
        K = expected_periodogram(f_band, np.array(fp), np.array(zp), n, dt)
        pk = np.max(np.where(m > 0, y, 0.0))
        la = np.log(max(pk - bg, bg) / K.max())
        for _ in range(4):
            AK = np.exp(la) * K
            E = AK + bg
            q = AK / E
            g = np.sum(m * (1.0 - y / E) * q)
            h = np.sum(m * q * q)
            la = la - np.clip(g / max(h, 1e-300), -3.0, 3.0)
        E = np.exp(la) * K + bg
        nll.append(np.sum(m * (np.log(E) + y / E)))
        las.append(la)
    return np.array(nll), np.array(las)


def test_grid_trials_equal_the_numpy_form():
    # a band of 21 ordinates around a trial frequency, one masked inside, the
    # periodogram from a random draw; the start grid's trials (5 offsets x 4 zetas)
    rng = np.random.default_rng(11)
    n, dt = 960, 1.0 / 60.0
    bin_hz = 1.0 / (n * dt)
    idx = np.arange(100, 121)
    f_band = idx * bin_hz
    ph = np.exp(1j * 2 * np.pi * f_band * dt)
    m = np.ones(idx.size)
    m[7] = 0.0
    fc = 110.3 * bin_hz
    bg = 2e-4
    y = bg + 3e-2 * expected_periodogram(f_band, np.array(fc), np.array(0.004), n, dt)
    y = y * rng.exponential(size=idx.size)
    f = np.repeat(fc + np.linspace(-1, 1, 5) * bin_hz, 4)
    zeta = np.tile([1e-3, 4e-3, 1.6e-2, 6.4e-2], 5)
    P = f.size
    K, la, nll, wk = np.empty((idx.size, P)), np.empty(P), np.empty(P), np.empty((9, P))
    _grid_trials(ph, y, m, bg, f, zeta, n, dt, P, K, la, nll, wk)
    nll_r, la_r = _ref_grid_trials(f_band, y, m, bg, f, zeta, n, dt)
    np.testing.assert_allclose(nll, nll_r, rtol=1e-12)
    np.testing.assert_allclose(la, la_r, rtol=1e-12, atol=1e-12)
    # the same best trial, and the grid search picks it (then refines at its zeta)
    b = int(np.argmin(nll_r))
    out = _grid_search(
        ph[None, :], y[None, :], m[None, :], np.array([fc]), np.array([bg]),
        np.linspace(-1, 1, 5) * bin_hz, np.array([1e-3, 4e-3, 1.6e-2, 6.4e-2]),
        np.array([-0.25, -0.125, 0.125, 0.25]) * bin_hz, n, dt,
    )  # fmt: skip
    assert out[0, 1] == np.log(zeta[b])
    f2 = f[b] + np.array([-0.25, -0.125, 0.125, 0.25]) * bin_hz
    nll2, _ = _ref_grid_trials(f_band, y, m, bg, f2, np.full(4, zeta[b]), n, dt)
    k2 = int(np.argmin(nll2))
    f_best = f2[k2] if nll2[k2] < nll_r[b] else f[b]
    assert abs(out[0, 0] - f_best) < 1e-12 * f_best


def _ref_band_arrays(g, cand, fc, hb, dt):
    """The former numpy form of one group's bands in _build_bands (33160fb), exact case."""
    bin_g = 1.0 / (g.n * dt)
    J = int(np.ceil(2 * hb.max() / bin_g)) + 3
    idx = np.floor((fc - hb) / bin_g).astype(int)[:, None] + np.arange(J)[None, :]
    f_b = idx * bin_g
    m = (np.abs(f_b - fc[:, None]) <= hb[:, None]) & (idx >= 1) & (f_b < 0.5 / dt - 0.5 * bin_g)
    y = np.where(m, g.mean_I[cand[:, None], np.clip(idx, 0, g.freq.size - 1)], 1.0)
    idx_e = np.concatenate([idx[:, :1] - 1, idx, idx[:, -1:] + 1], axis=1)
    ph_e = np.exp(1j * 2 * np.pi * (idx_e * bin_g) * dt)
    x_e = (idx_e * bin_g - fc[:, None]) / hb[:, None]
    Xe = g.X[:, cand[:, None], np.clip(idx_e, 0, g.freq.size - 1)]
    Xh = (0.5 * Xe[..., 1:-1] - 0.25 * (Xe[..., :-2] + Xe[..., 2:])) * m[None]
    return f_b, y, m.astype(float), x_e[:, 1:-1], ph_e[:, 1:-1], ph_e, x_e, Xh


def test_band_arrays_equal_the_numpy_form():
    # two windows of three axes; bands reaching below ordinate 1 and above Nyquist
    from model.identification import _groups

    rng = np.random.default_rng(5)
    dt = 1.0 / 60.0
    groups = _groups([rng.standard_normal((3, 960)) for _ in range(2)], dt)
    g = groups[0]
    fc = np.array([0.2, 2.7, 5.1, 14.2, 29.8])
    hb = np.array([0.5, 0.5, 0.4, 0.25, 1.5])
    cand = np.array([0, 1, 2, 0, 1])
    bin_g = 1.0 / (g.n * dt)
    J = int(np.ceil(2 * hb.max() / bin_g)) + 3
    got = _band_arrays(g.mean_I, g.X, cand, fc, hb, bin_g, J, 0.5 / dt, dt, 1, True)
    for a, b in zip(got, _ref_band_arrays(g, cand, fc, hb, dt), strict=True):
        assert a.shape == b.shape
        np.testing.assert_array_equal(a, b)


def test_new_mode_is_the_dataclass():
    import dataclasses

    import pytest

    from model.identification import IdentifiedMode, _new_mode

    kw = {f.name: i + 0.5 for i, f in enumerate(dataclasses.fields(IdentifiedMode))}
    kw.update(n=2, axis="z", resolvable=True, damping_interval=(0.1, 0.2))
    a, b = _new_mode(**kw), IdentifiedMode(**kw)
    assert type(a) is IdentifiedMode and a == b and hash(a) == hash(b) and repr(a) == repr(b)
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.n = 3
    # fewer fields: the constructor's defaults
    del kw["frequency_data_share"]
    assert _new_mode(**kw) == IdentifiedMode(**kw)


def test_peak_kernel_equals_expected_periodogram():
    from model.identification import _peak_kernel

    rng = np.random.default_rng(3)
    f = rng.uniform(0.5, 24.0, 40)
    z = np.exp(rng.uniform(np.log(1e-4), np.log(0.3), 40))
    for n in (960, 1000, 4321):
        ref = expected_periodogram(f, f, z, n, 1.0 / 60.0)
        np.testing.assert_allclose(_peak_kernel(f, z, n, 1.0 / 60.0), ref, rtol=1e-10)


def _kernel_terms_complex(ph, f, zeta, n, dt):
    """The kernel's closed form in plain complex numpy (the reference of
    ``_kernel_terms``): K, ∂K/∂f, ∂K/∂ ln ζ over the two poles ``z ph`` and ``z conj(ph)``."""
    from model.identification import _modal_weight_c

    w0 = 2.0 * np.pi * f[:, None]
    zi = zeta[:, None]
    sq = np.sqrt(1.0 - zi * zi)
    lam = w0 * (-zi + 1j * sq)
    z = np.exp(lam * dt)
    zN = np.exp(lam * (dt * n))
    ad = [_modal_weight_c(float(v)) for v in zeta]
    alpha = np.array([a for a, _ in ad])[:, None]
    dalpha = np.array([d for _, d in ad])[:, None]
    c1 = (1.0 - zN) / n
    c2m = 1.0 - (1.0 - (n + 1) * zN) / n
    tot_s = np.zeros(ph.shape, complex)
    tot_d = np.zeros(ph.shape, complex)
    for w in (z * ph, z * np.conj(ph)):
        r = 1.0 / (1.0 - w)
        a = w * r
        tot_s += a * (1.0 - c1 * r)
        tot_d += a * r * (c2m - 2.0 * c1 * a)
    white = 4.0 * zi / w0
    K = dt * (alpha * (1.0 + tot_s)).real + white
    tot_d = dt * tot_d
    dKf = dt * (alpha * tot_d * lam / f[:, None]).real - white / f[:, None]
    dlam_dz = w0 * (-1.0 - 1j * zi / sq)
    dKu = dt * (dalpha * (1.0 + tot_s) + alpha * tot_d * dlam_dz).real * zi + white
    return K, dKf, dKu


def test_real_kernel_equals_the_complex_kernel_and_expected_periodogram():
    """The kernel in real arithmetic (``_kernel_terms``) against its complex form
    (:func:`_kernel_terms_complex`, 1e-12 of each row's largest value), K against the
    numpy form (``expected_periodogram``, 1e-10) and its derivatives in f and ln ζ
    against central differences of it (1e-5 of each row's largest, step 1e-6)."""
    from model.identification import _kernel_terms

    rng = np.random.default_rng(11)
    dt = 1.0 / 60.0
    for n in (960, 3840, 1001):
        j = np.arange(round(0.4 * n * dt), round(14.0 * n * dt))
        fj = j / (n * dt)
        c = 9
        f = np.sort(rng.uniform(1.0, 13.0, c))
        z = np.exp(rng.uniform(np.log(1e-3), np.log(0.3), c))
        ph = np.ascontiguousarray(np.broadcast_to(np.exp(2j * np.pi * fj * dt), (c, fj.size)))
        K, dKf, dKu = _kernel_terms(ph, f, z, n, dt, True)
        K0 = _kernel_terms(ph, f, z, n, dt, False)[0]
        ref = _kernel_terms_complex(ph, f, z, n, dt)
        scale = np.max(np.abs(ref[0]), axis=1, keepdims=True)
        for got, want in zip((K, dKf, dKu, K0), (*ref, ref[0]), strict=True):
            s = np.max(np.abs(want), axis=1, keepdims=True)
            assert np.all(np.abs(got - want) <= 1e-12 * s)
        for i in range(c):
            np.testing.assert_allclose(
                K[i], expected_periodogram(fj, f[i], z[i], n, dt), rtol=1e-10, atol=0
            )
            h = 1e-6
            num_f = (
                expected_periodogram(fj, f[i] + h, z[i], n, dt)
                - expected_periodogram(fj, f[i] - h, z[i], n, dt)
            ) / (2 * h)
            num_u = (
                expected_periodogram(fj, f[i], z[i] * np.exp(h), n, dt)
                - expected_periodogram(fj, f[i], z[i] * np.exp(-h), n, dt)
            ) / (2 * h)
            ds = np.max(np.abs(num_f))
            assert np.max(np.abs(dKf[i] - num_f)) <= 1e-5 * ds
            assert np.max(np.abs(dKu[i] - num_u)) <= 1e-5 * max(np.max(np.abs(num_u)), scale[i, 0])


def test_lu_solve_equals_lapack_on_equilibrated_systems():
    """``_lu_solve_into`` (the joint fit's step, partial pivoting) against
    ``np.linalg.solve`` on equilibrated, ridged Fisher matrices of p = 1 … 30 (including
    ill-conditioned ones, condition up to 1e10: residual 1e-13 of ‖b‖, the solutions to
    1e-12 × the condition number) and a non-symmetric matrix that needs row swaps."""
    from model.identification import _lu_solve_into, _solve1

    rng = np.random.default_rng(5)
    for p in (1, 2, 5, 8, 13, 20, 30):
        for cond in (1.0, 1e4, 1e10):
            Q, _ = np.linalg.qr(rng.standard_normal((p, p)))
            ev = np.geomspace(1.0, 1.0 / cond, p)
            F = (Q * ev) @ Q.T
            d = np.sqrt(np.diag(F))
            F = F / np.outer(d, d) + 1e-10 * np.eye(p)
            b = rng.standard_normal(p)
            x = b.copy()
            _lu_solve_into(F.copy(), x)
            ref = np.linalg.solve(F, b)
            assert (
                np.max(np.abs(F @ x - b))
                <= 1e-13 * max(1.0, cond * 1e-3) * np.max(np.abs(b)) + 1e-12
            )
            assert np.max(np.abs(x - ref)) <= 1e-12 * cond * max(1.0, np.max(np.abs(ref)))
            # _solve1: the same scaling and ridge as _solve's numpy form
            G = F * np.outer(d, d)
            s = 1.0 / np.sqrt(np.diag(G))
            want = np.linalg.solve(G * np.outer(s, s) + 1e-10 * np.eye(p), b * s) * s
            got = _solve1(G, b)
            assert np.max(np.abs(got - want)) <= 1e-12 * cond * max(1.0, np.max(np.abs(want)))
    A = np.array([[1e-3, 2.0, 0.5], [3.0, 1.0, -1.0], [0.5, -2.0, 4.0]])
    b = np.array([1.0, -2.0, 0.5])
    x = b.copy()
    _lu_solve_into(A.copy(), x)
    np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-13, atol=0)


def test_refit_step_is_the_minimum_of_the_damped_model_with_the_limits_held():
    """``_refit_step`` (the nested refits' LM step): each active component within its
    step limit and bound, the held parameters 0; the components that did not reach a
    limit solve the damped model given the ones held there,
    ``g_r + (F s)_r + λ diag(F)_r s_r = 0`` (to 1e-8 of ‖g‖: the 1e-10 ridge of the
    equilibrated solve); and with limits that do not bind it is the plain damped step."""
    from model.identification import _refit_step, _solve_active

    rng = np.random.default_rng(11)
    n_bound = 0
    for k in (3, 8, 14):
        for trial in range(20):
            A = rng.standard_normal((3 * k, k)) * np.geomspace(1.0, 1e-3, k)
            F = A.T @ A
            g = rng.standard_normal(k) * np.sqrt(np.diag(F)) * 3.0
            act = np.sort(rng.choice(k, size=max(1, k - 1 - trial % 3), replace=False))
            lam = (0.0, 1e-3, 0.1)[trial % 3]
            lim = rng.uniform(0.2, 2.0, k)
            p = rng.uniform(-1.0, 1.0, k)
            lo, hi = p - rng.uniform(0.0, 3.0, k), p + rng.uniform(0.0, 3.0, k)
            s = _refit_step(F, g, act, lam, lim, p, lo, hi)
            off = np.setdiff1d(np.arange(k), act)
            assert np.all(s[off] == 0.0)
            assert np.all(np.abs(s[act]) <= lim[act] * (1 + 1e-12))
            assert np.all(p[act] + s[act] >= lo[act] - 1e-12)
            assert np.all(p[act] + s[act] <= hi[act] + 1e-12)
            at = (np.abs(np.abs(s) - lim) <= 1e-12 * lim) | (np.abs(p + s - lo) <= 1e-12)
            at |= np.abs(p + s - hi) <= 1e-12
            rest = np.array([i for i in act if not at[i]], dtype=int)
            n_bound += int(np.sum(at[act]))
            if rest.size:
                res = g[rest] + (F @ s)[rest] + lam * np.diag(F)[rest] * s[rest]
                assert np.max(np.abs(res)) <= 1e-8 * np.max(np.abs(g))
            big = np.full(k, 1e12)
            s2 = _refit_step(F, g, act, lam, big, p, p - 1e12, p + 1e12)
            tol = 1e-12 * np.max(np.abs(s2))
            np.testing.assert_allclose(s2, -_solve_active(F, g, act, lam), rtol=0, atol=tol)
    assert n_bound > 20  # the limits did bind in these draws


def _joint_problem(seed: int = 3):
    """A small joint model for the evaluation tests: three modes on a 16-s grid, the
    first and third sharing ln ζ (one column of P reaching two rows), the second mode's
    parameters held (its kernel rows summed once: E0), the background free."""
    from model.identification import ZETA_MAX, ZETA_MIN, _kernel_terms, _nonzeros

    rng = np.random.default_rng(seed)
    dt, n, K_ = 1.0 / 60.0, 960, 3
    j = np.arange(round(1.5 * n * dt), round(4.0 * n * dt))
    fj = j / (n * dt)
    xm = (fj - fj.mean()) / np.ptp(fj)
    ph = np.ascontiguousarray(np.broadcast_to(np.exp(2j * np.pi * fj * dt), (K_, fj.size)))
    # p = [f0, f1, f2, u02, u1, a0, a1, a2, b0, b1] -> x = [f (3), ln ζ (3), ln A (3), b0, b1]
    P = np.zeros((3 * K_ + 2, 10))
    for r, c in ((0, 0), (1, 1), (2, 2), (3, 3), (5, 3), (4, 4), (6, 5), (7, 6), (8, 7)):
        P[r, c] = 1.0
    P[9, 8], P[10, 9] = 1.0, 1.0
    p = np.array([2.0, 2.6, 3.3, np.log(0.03), np.log(0.05), 0.0, -0.5, 0.3, -3.0, 0.4])
    p[:3] += rng.uniform(-0.02, 0.02, 3)
    x = P @ p
    K = _kernel_terms(ph, x[:K_].copy(), np.exp(x[K_ : 2 * K_]), n, dt, False)[0]
    E_true = np.exp(x[2 * K_ : 3 * K_]) @ K + np.exp(x[9] + x[10] * xm)
    y = E_true * rng.exponential(size=fj.size)
    free = np.ones(10, dtype=bool)
    free[[1, 4, 6]] = False
    modes, held = np.array([0, 2]), np.array([1])
    E0 = (
        np.exp(x[2 * K_ + 1])
        * _kernel_terms(
            np.ascontiguousarray(ph[held]), x[held], np.exp(x[K_ + held]), n, dt, False
        )[0][0]
    )
    cp, ri, rv = _nonzeros(P)
    u = (np.log(ZETA_MIN), np.log(ZETA_MAX))
    return dict(p=p, P=P, ph=ph, xm=xm, y=y, M=2.0, n=n, dt=dt, u=u, modes=modes,
                E0=E0, free=free, cp=cp, ri=ri, rv=rv, K_=K_)  # fmt: skip


def test_joint_evaluations_equal_the_dense_reference_and_finite_differences():
    """The joint fit's evaluations (``_joint_nll``, ``_joint_derivs``: the moving modes'
    kernel rows by index, the parameters' rows of ∂E/E formed where they are summed)
    against their plain numpy form: the kernel rows equal ``_kernel_terms`` of the copied
    rows to 1e-13 of each row's largest value, the NLL to 1e-13; the gradient and
    information to 1e-12 of their largest entry against the dense ``Pᵀ D`` of
    ``D = ∂E/E`` (3K+2, J) (the formula before h/evalcost), zero off the free
    parameters; the gradient against central differences of the NLL (1e-6 of its
    largest entry)."""
    from model.identification import _joint_derivs, _joint_nll, _kernel_terms

    q = _joint_problem()
    p, P, ph, xm, y, M, n, dt, K_ = (
        q[k] for k in ("p", "P", "ph", "xm", "y", "M", "n", "dt", "K_")
    )
    modes, E0, cols = q["modes"], q["E0"], np.nonzero(q["free"])[0]

    def nll_at(pp):
        return _joint_nll(pp, P, ph, xm, y, M, n, dt, *q["u"], modes, E0)

    nll, A, E, bg, Kk, dKf, dKu = nll_at(p)
    x = P @ p
    z = np.array([math.exp(v) for v in x[K_ + modes]])  # libm's exp, as compiled (not numpy's)
    ref = _kernel_terms(np.ascontiguousarray(ph[modes]), x[modes], z, n, dt, True)
    for got, want in zip((Kk, dKf, dKu), ref, strict=True):
        # not bit for bit: K's fast-math loop compiled inside the NLL rounds differently
        # from the standalone function's in the last bit (before h/evalcost too)
        s = np.max(np.abs(want), axis=1, keepdims=True)
        assert np.all(np.abs(got - want) <= 1e-13 * s)
    E_ref = E0 + np.exp(x[2 * K_ + modes]) @ ref[0] + np.exp(x[3 * K_] + x[3 * K_ + 1] * xm)
    np.testing.assert_allclose(E, E_ref, rtol=1e-14)
    np.testing.assert_allclose(nll, M * np.sum(np.log(E_ref) + y / E_ref), rtol=1e-13)
    g, F = _joint_derivs(
        q["cp"], q["ri"], q["rv"], xm, y, M, A, E, bg, Kk, dKf, dKu, cols, modes, K_
    )
    D = np.zeros((3 * K_ + 2, E.size))
    for m, i in enumerate(modes):
        D[i], D[K_ + i], D[2 * K_ + i] = A[m] * np.array([dKf[m], dKu[m], Kk[m]]) / E
    D[3 * K_], D[3 * K_ + 1] = bg / E, bg * xm / E
    Dp = (P.T @ D)[cols]
    g_ref, F_ref = np.zeros(p.size), np.zeros((p.size, p.size))
    g_ref[cols] = M * Dp @ (1.0 - y / E)
    F_ref[np.ix_(cols, cols)] = M * Dp @ Dp.T
    assert np.max(np.abs(g - g_ref)) <= 1e-12 * np.max(np.abs(g_ref))
    assert np.max(np.abs(F - F_ref)) <= 1e-12 * np.max(np.abs(F_ref))
    h = 1e-6
    num = np.zeros(p.size)
    for c in cols:
        e = np.zeros(p.size)
        e[c] = h
        num[c] = (nll_at(p + e)[0] - nll_at(p - e)[0]) / (2 * h)
    assert np.max(np.abs(g - num)) <= 1e-6 * np.max(np.abs(num))


def _same(a, b) -> bool:
    """Equal to rounding: 1e-12 of the array's largest entry (the allocating and the
    buffer-writing forms are separate compilations, which numba may give different
    instruction choices, e.g. after a cache reload: the last bits can differ; a leaked
    buffer entry or a NaN is off by far more)."""
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return bool(np.array_equal(a, b))
    scale = max(float(np.max(np.abs(b), initial=0.0)), 1e-300)
    return bool(np.all(np.abs(a - b) <= 1e-12 * scale))


def test_joint_buffers_give_the_allocating_functions_numbers():
    """The LM loop's buffer-writing evaluations and solves (``_joint_nll_into``,
    ``_joint_derivs_into``, ``_solve_active_into``, ``_refit_step_into``), given buffers
    that hold an earlier call's numbers or NaN, return exactly what their allocating
    forms (``_joint_nll``, ``_joint_derivs``, ``_solve_active``, ``_refit_step``) do, to
    rounding (:func:`_same`): nothing of a buffer's old content leaks into a result."""
    from model.identification import (
        _joint_derivs,
        _joint_derivs_into,
        _joint_nll,
        _joint_nll_into,
        _refit_step,
        _refit_step_into,
        _solve_active,
        _solve_active_into,
    )

    q = _joint_problem(5)
    P, ph, xm, y, M, n, dt, K_ = (q[k] for k in ("P", "ph", "xm", "y", "M", "n", "dt", "K_"))
    modes, E0, cols, k = q["modes"], q["E0"], np.nonzero(q["free"])[0], q["p"].size
    J, nm = ph.shape[1], modes.size
    rng = np.random.default_rng(2)
    bufs = [np.full(nm, np.nan), *(np.full(J, np.nan) for _ in range(2))]
    bufs += [np.full((nm, J), np.nan) for _ in range(3)]
    dw = [np.full(J, np.nan), np.full(J, np.nan), np.full(K_, 7, dtype=np.int64)]
    dw += [np.full(cols.size * J, np.nan), np.full(k, np.nan), np.full((k, k), np.nan)]
    sw = [np.full(k * k, np.nan), np.full(k * k, np.nan), *(np.full(k, np.nan) for _ in range(3))]
    for _ in range(3):  # the second and third calls see the buffers of the one before
        p = q["p"] + rng.normal(0.0, 0.01, k)
        args = (p, P, ph, xm, y, M, n, dt, *q["u"], modes, E0)
        want = _joint_nll(*args)
        assert _same(_joint_nll_into(*args, *bufs), want[0])
        for got, w in zip(bufs, want[1:], strict=True):
            assert _same(got, w)
        dargs = (q["cp"], q["ri"], q["rv"], xm, y, M, *want[1:], cols, modes, K_)
        g, F = _joint_derivs(*dargs)
        _joint_derivs_into(*dargs, *dw)
        assert _same(dw[4], g) and _same(dw[5], F)
        Fr = F + np.diag(~q["free"]).astype(float)
        act = cols[rng.random(cols.size) < 0.8]
        for lam in (0.0, 1e-3):
            _solve_active_into(Fr, g, act, lam, *sw)
            assert _same(sw[4], _solve_active(Fr, g, act, lam))
        lim = np.full(k, 0.01)
        lo, hi = p - 0.05, p + 0.05
        s_ref = _refit_step(Fr, g, act, 1e-3, lim, p, lo, hi)
        assert _same(_refit_step_into(Fr, g, act, 1e-3, lim, p, lo, hi, *sw), s_ref)


def test_kernel_rows_by_index_equal_the_kernel_of_the_copied_rows():
    """``_kernel_terms_rows`` (the joint fit's kernel on its moving modes' rows of ph, by
    index) gives ``_kernel_terms`` of those rows copied (to rounding, :func:`_same`),
    with and without the derivatives, on rows of different ordinates."""
    from model.identification import _kernel_terms, _kernel_terms_rows

    rng = np.random.default_rng(4)
    dt, n = 1.0 / 60.0, 3840
    fj = np.arange(100, 700) / (n * dt)
    ph = np.exp(2j * np.pi * (fj[None, :] + rng.uniform(0, 0.1, (6, 1))) * dt)
    f = rng.uniform(2.0, 10.0, 6)
    z = np.exp(rng.uniform(np.log(1e-3), np.log(0.2), 6))
    for rows in (np.array([0, 2, 5]), np.array([4]), np.arange(6)):
        for derivs in (True, False):
            want = _kernel_terms(np.ascontiguousarray(ph[rows]), f[rows], z[rows], n, dt, derivs)
            got = _kernel_terms_rows(ph, rows, f[rows], z[rows], n, dt, derivs)
            for a, b in zip(got, want, strict=True):
                assert _same(a, b)


def test_snr_is_the_peak_over_the_background_in_logs_and_never_divides_by_zero():
    """``_snr_db`` (the answer's ``snr_db``): ``10 log10(A K / exp(b))`` to 1e-12 where
    ``exp(b)`` is representable, the -120 dB floor kept; a background fitted below exp's
    range (b0 has no lower bound: ``exp(-800) == 0``, where the old division raised
    ZeroDivisionError) gives the same expression's finite value, and a zero peak kernel
    the floor."""
    import math

    from model.identification import _snr_db

    rng = np.random.default_rng(7)
    cases = zip(rng.normal(0, 5, 50), rng.uniform(1e-3, 10, 50), rng.normal(0, 5, 50), strict=True)
    for la, k, b in cases:
        direct = 10 * math.log10(max(math.exp(la) * k / math.exp(b), 1e-12))
        assert _snr_db(la, k, b) == pytest.approx(direct, rel=1e-12, abs=1e-10)
    assert _snr_db(0.0, 1.0, 30.0) == -120.0  # 10 log10(e^-30) = -130.3 dB: the floor
    assert math.exp(-800.0) == 0.0
    v = _snr_db(-3.0, 0.5, -800.0)
    assert math.isfinite(v)
    assert v == pytest.approx(10 * (-3.0 + math.log(0.5) + 800.0) / math.log(10.0), rel=1e-12)
    assert _snr_db(-3.0, 0.0, -800.0) == -120.0
