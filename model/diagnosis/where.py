"""Where the gap lies: breakdown by quantity, mode, axis and condition, with its
statistical weight against the measurement uncertainty, and pattern tests.

Residuals are those of the calibrated baseline (the ``none`` model class of
:mod:`model.diagnosis.fit`: frequency scale and inherent damping fitted, no
effect): ``r_f = ln f_meas − ln f_model`` (≈ relative error) and
``r_ζ = ζ_meas − ζ_model``. Each breakdown row carries the weighted mean
residual, its standard error from the identification's standard deviations
(inflated by the observed scatter when that is larger) and ``z = mean/se``.

Pattern tests (REFERENCES §2.2) are weighted least-squares regressions of the
residuals on one regressor each, reported as slope ± se and ``t``:

- ``f_over_n_rising``: r_f on n² (bending stiffness, pinned or fixed ends);
- ``frequency_vs_temperature``: r_f on Θ (temperature → tension);
- ``damping_vs_wind``: r_ζ on U/f (aerodynamic damping);
- ``damping_nonmonotonic_in_n``: quadratic in n of the per-mode damping
  residuals, significant negative curvature with its vertex inside the
  observed modes (a damper's Krenk curve);
- ``odd_in_plane``: r_f of odd in-plane modes minus the others (sag);
- ``unexplained_peaks``: spectral peaks present in most windows at frequencies
  that belong to no cable mode (support excitation).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy.special import polygamma

from model.diagnosis.features import ObservationSet, WindowFeatures

# ---------------------------------------------------------------------------
# spectral peaks that belong to no cable mode

BACKGROUND_HALF_WIDTH = 16
"""Bins each side of a test bin from which its background is fitted."""
BACKGROUND_GUARD = 2
"""Bins each side of the test bin left out of its background (a line's own leakage)."""


@dataclass(frozen=True)
class PeakFeatures:
    """Block spectra per axis and the cable's broadband background under them.

    psd: (n_windows, n_axes, nf) each block's averaged periodogram divided by its
    broadband level ``levels`` (n_windows, n_axes) (the mean over the off-mode bins
    relative to the pooled spectrum: the ambient response changes between blocks
    ×10, a deck mode's line does not, so blocks are compared on their own level); counts:
    (n_windows,) periodograms per block; background: (n_axes, nf) the pooled
    spectrum's local background at every bin (:func:`spectral_background`),
    leverage: (n_axes, nf) its relative variance in units of one pooled bin's;
    off_mode: (nf,) bins in the search band and far (≥ :func:`mode_tolerance_hz`)
    from every cable mode; inflation: (n_axes,) the spread of the pooled
    statistic on off-mode bins against its sampling theory (≥ 1).
    """

    frequency_hz: np.ndarray
    psd: np.ndarray
    counts: np.ndarray
    background: np.ndarray
    leverage: np.ndarray
    off_mode: np.ndarray
    inflation: np.ndarray
    axes: tuple[str, ...] = ()
    levels: np.ndarray | None = None

    @property
    def n_windows(self) -> int:
        """Windows (blocks) with a spectrum."""
        return int(self.psd.shape[0])

    @property
    def n_tests(self) -> int:
        """Bins × axes searched (the look-elsewhere count)."""
        return int(self.off_mode.sum()) * int(self.psd.shape[1])


def mode_tolerance_hz(f_hz: np.ndarray, df_hz: float) -> np.ndarray:
    """Half-width of the band around a model mode within which a peak is that mode's:
    3 bins or 3 % of the frequency (damper and bending shifts stay below it)."""
    return np.maximum(3.0 * df_hz, 0.03 * np.asarray(f_hz))


def spectral_background(
    frequency_hz: np.ndarray,
    psd: np.ndarray,
    usable: np.ndarray,
    mode_hz: np.ndarray,
    *,
    half_width: int = BACKGROUND_HALF_WIDTH,
    guard: int = BACKGROUND_GUARD,
) -> tuple[np.ndarray, np.ndarray]:
    """Local background of a spectrum at every bin, and its leverage.

    Around each bin k, the bins ``k ± (guard+1 .. half_width)`` that are ``usable``
    (off the cable modes) are fitted by weighted least squares (weights 1/P²: relative
    errors) with ``b0 + b1 (f − f_k) + Σ c_n/(f − f_n)²`` over the nearest cable mode
    below and above: the tail of a lightly damped mode, its Lorentzian and the boxcar
    window's leakage alike, falls as ``1/(f − f_n)²``, so a bin a few bins from a mode
    is compared with the mode's tail there, not with a flat floor. Returns the
    background at k, ``b0 + Σ c_n/(f_k − f_n)²``, and its leverage (the variance of
    that prediction relative to one bin's). Bins with fewer than 8 usable neighbours
    get NaN.
    """
    f = np.asarray(frequency_hz, dtype=float)
    p = np.maximum(np.asarray(psd, dtype=float), np.finfo(float).tiny)
    nf = len(f)
    df = float(f[1] - f[0])
    off = np.arange(-half_width, half_width + 1)
    idx = np.arange(nf)[:, None] + off[None, :]
    ok = (idx >= 0) & (idx < nf) & (np.abs(off)[None, :] > guard)
    idx = np.clip(idx, 0, nf - 1)
    ok &= usable[idx]
    mh = np.sort(np.asarray(mode_hz, dtype=float))
    below = np.searchsorted(mh, f) - 1
    cols = [np.ones(idx.shape), (f[idx] - f[:, None]) / (half_width * df)]
    at_k = [np.ones(nf), np.zeros(nf)]
    for j in (below, below + 1):
        has = (j >= 0) & (j < len(mh))
        fn = mh[np.clip(j, 0, len(mh) - 1)]
        scale = (half_width * df) ** 2
        with np.errstate(divide="ignore"):
            c = np.where(has[:, None], scale / np.maximum((f[idx] - fn[:, None]) ** 2, 1e-12), 0.0)
            ck = np.where(has, scale / np.maximum((f - fn) ** 2, 1e-12), 0.0)
        cols.append(c)
        at_k.append(ck)
    A = np.stack(cols, axis=-1)  # (nf, m, q)
    x0 = np.stack(at_k, axis=-1)  # (nf, q)
    y = p[idx]
    w = np.where(ok, 1.0 / y, 0.0)  # sqrt of the 1/P² weights
    Aw = A * w[..., None]
    yw = y * w
    # column scaling keeps the tail columns (which can be ~0 far from modes) well posed
    norm = np.sqrt(np.sum(Aw**2, axis=1)) + 1e-30  # (nf, q)
    An = Aw / norm[:, None, :]
    AtA = np.einsum("kmi,kmj->kij", An, An) + 1e-10 * np.eye(A.shape[-1])
    Atb = np.einsum("kmi,km->ki", An, yw)
    coef = np.linalg.solve(AtA, Atb[..., None])[..., 0] / norm
    bg = np.einsum("kq,kq->k", x0, coef)
    inv = np.linalg.inv(AtA)
    xn = x0 / norm
    # relative variance of the prediction: xᵀ(AᵀWA)⁻¹x with unit relative errors, over bg²
    bad = (ok.sum(axis=1) < 8) | ~(bg > 0)
    lev = np.einsum("ki,kij,kj->k", xn, inv, xn) / np.where(bad, 1.0, bg) ** 2
    bad |= ~np.isfinite(lev)
    return np.where(bad, np.nan, bg), np.where(bad, np.nan, lev)


def _logratio_sd(counts: float) -> float:
    """Standard deviation of ln of a mean of ``counts`` periodogram ordinates (ψ'(K))."""
    return math.sqrt(float(polygamma(1, max(counts, 1.0))))


def peak_features(
    windows: Sequence[WindowFeatures],
    model_frequencies_hz: np.ndarray,
    *,
    f_min_hz: float = 0.3,
    f_max_hz: float | None = None,
) -> PeakFeatures | None:
    """Spectra and background of the windows (None when a window carries no spectrum).

    The spectra are put on the first window's frequency grid. The cable modes whose
    tails the background models sit where the pooled spectrum of each axis peaks
    within each model mode's band (:func:`mode_tolerance_hz`); bins near either the
    model's or that peak are no test bins.
    """
    grid = None
    rows, counts, axes = [], [], ()
    for w in windows:
        if w.psd is None or w.frequency_hz is None:
            return None
        f = np.asarray(w.frequency_hz, dtype=float)
        psd = np.atleast_2d(np.asarray(w.psd, dtype=float))
        if grid is None:
            grid, axes = f, tuple(w.axes)
        if psd.shape[0] != len(axes) or tuple(w.axes) != axes:
            return None  # axes differ between windows: no common spectrum
        if len(f) != len(grid) or not np.allclose(f, grid):
            psd = np.stack([np.interp(grid, f, p) for p in psd])
        rows.append(psd)
        counts.append(max(int(w.n_spectra), 1))
    if grid is None or len(grid) < 4 * BACKGROUND_HALF_WIDTH:
        return None
    psd = np.array(rows)
    counts = np.array(counts, dtype=float)
    df = float(grid[1] - grid[0])
    mf = np.unique(np.asarray(model_frequencies_hz, dtype=float))
    tol = mode_tolerance_hz(mf, df)
    near = np.any(np.abs(grid[:, None] - mf[None, :]) < tol[None, :], axis=1)
    # where the modes' peaks sit in these spectra (the model's or the identification's
    # frequency can be off by a calibration error, a simulator's period elongation...):
    # the pooled spectrum's maximum within each mode's band, per axis, sub-bin
    pooled0 = np.einsum("w,waf->af", counts, psd) / counts.sum()
    mode_hz = []
    for a in range(psd.shape[1]):
        lp = np.log(np.maximum(pooled0[a], 1e-300))
        found = []
        for fm, t in zip(mf, tol, strict=True):
            idx = np.flatnonzero(np.abs(grid - fm) < t)
            if len(idx) == 0:
                found.append(fm)
                continue
            k = int(idx[np.argmax(lp[idx])])
            if 0 < k < len(grid) - 1:
                d2 = lp[k - 1] - 2 * lp[k] + lp[k + 1]
                shift = 0.5 * (lp[k - 1] - lp[k + 1]) / d2 if d2 < 0 else 0.0
                found.append(grid[k] + float(np.clip(shift, -0.5, 0.5)) * df)
            else:
                found.append(grid[k])
        mode_hz.append(np.array(found))
        near |= np.any(np.abs(grid[:, None] - mode_hz[-1][None, :]) < tol[None, :], axis=1)
    hi = f_max_hz if f_max_hz is not None else float(grid[-1])
    usable = (grid >= min(f_min_hz, 0.2)) & ~near
    band = (grid >= f_min_hz) & (grid <= hi) & ~near
    if band.sum() < 10:
        return None
    # each block's broadband level: mean ratio to the pooled spectrum on the band's
    # bins, ratios clipped at 5x their median (a line must not set the level)
    pooled = np.einsum("w,waf->af", counts, psd) / counts.sum()
    ratio = psd[:, :, band] / np.maximum(pooled[None][:, :, band], 1e-300)
    med = np.median(ratio, axis=-1, keepdims=True)
    levels = np.mean(np.minimum(ratio, 5.0 * med), axis=-1)
    levels = levels / np.exp(np.mean(np.log(levels), axis=0, keepdims=True))
    psd = psd / levels[:, :, None]
    pooled = np.einsum("w,waf->af", counts, psd) / counts.sum()
    bgs, levs = [], []
    for a in range(psd.shape[1]):
        bg, lev = spectral_background(grid, pooled[a], usable, mode_hz[a])
        bgs.append(bg)
        levs.append(lev)
    bg, lev = np.array(bgs), np.array(levs)
    off = band & np.all(np.isfinite(bg), axis=0)
    if off.sum() < 10:
        return None
    pf = PeakFeatures(grid, psd, counts, bg, lev, off, np.ones(psd.shape[1]), axes, levels)
    z, _ = pooled_statistic(pf)
    infl = []
    for a in range(psd.shape[1]):
        v = z[a, off]
        infl.append(max(1.0, 1.4826 * float(np.median(np.abs(v - np.median(v))))))
    return replace(pf, inflation=np.array(infl))


def pooled_statistic(
    pf: PeakFeatures, windows: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(z, ln ratio), each (n_axes, nf): the windows' pooled spectrum over the background.

    ``ln ratio = ln(Σ K_b Q_b / (ΣK_b B))``, ``Q_b`` each block's spectrum over its
    broadband level; ``z`` divides it by its sampling spread
    ``sqrt(ψ'(ΣK) + ψ'(K_all) h)`` (h: the background's leverage) times the axis's
    inflation (the spread of z on the off-mode bins when it exceeds 1).
    """
    w = np.arange(pf.n_windows) if windows is None else np.asarray(windows)
    K = pf.counts[w]
    num = np.einsum("w,waf->af", K, pf.psd[w]) / K.sum()
    with np.errstate(invalid="ignore", divide="ignore"):
        lr = np.log(num / pf.background)
    sd = np.sqrt(_logratio_sd(K.sum()) ** 2 + _logratio_sd(pf.counts.sum()) ** 2 * pf.leverage)
    z = lr / (sd * pf.inflation[:, None])
    return np.where(pf.off_mode[None, :], z, np.nan), lr


def block_log_ratios(
    pf: PeakFeatures, frequency_hz: float, axis: int, windows: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per block at one bin and axis: ``x_b = ln(Q_b/B)`` and its sampling sd."""
    i = int(np.argmin(np.abs(pf.frequency_hz - frequency_hz)))
    w = np.asarray(windows)
    x = np.log(np.maximum(pf.psd[w, axis, i], 1e-300) / pf.background[axis, i])
    sd = np.array([_logratio_sd(k) for k in pf.counts[w]]) * pf.inflation[axis]
    return x, sd


@dataclass(frozen=True)
class Peak:
    """A spectral peak that belongs to no cable mode."""

    frequency_hz: float
    mean_excess_db: float
    fraction_of_windows: float
    z: float
    axis: str = ""
    axis_index: int = 0


DB_PER_NEPER = 10.0 / math.log(10.0)
"""dB of power per unit of natural-log power ratio."""


def unexplained_peaks(
    pf: PeakFeatures,
    windows: np.ndarray | None = None,
    *,
    z_min: float = 4.5,
    min_fraction: float = 0.6,
    max_peaks: int = 3,
) -> list[Peak]:
    """Peaks on off-mode bins of the windows' pooled spectrum.

    A bin qualifies when its pooled statistic (:func:`pooled_statistic`) is above
    ``z_min`` (4.5: one-sided p = 3.4e-6 per bin and axis, so with ≈ 250-500 of them
    searched a false alarm in ≈ 1 record set of 1000; on the benchmark's record sets
    without a deck mode the largest z is 2.2-2.8) and it stands above its background in at least
    ``min_fraction`` of the blocks (persistent, not one transient); local maxima over
    ±2 bins only, the best axis per frequency.
    """
    w = np.arange(pf.n_windows) if windows is None else np.asarray(windows)
    if len(w) == 0:
        return []
    z, lr = pooled_statistic(pf, w)
    zz = np.nan_to_num(z, nan=-np.inf)
    best_axis = np.argmax(zz, axis=0)
    zb = zz[best_axis, np.arange(zz.shape[1])]
    peaks = []
    for i in np.flatnonzero(zb > z_min):
        lo, hi = max(i - 2, 0), min(i + 3, len(zb))
        if zb[i] < zb[lo:hi].max():
            continue
        a = int(best_axis[i])
        x, _ = block_log_ratios(pf, float(pf.frequency_hz[i]), a, w)
        frac = float(np.mean(x > 0))
        if frac < min_fraction:
            continue
        peaks.append(
            Peak(
                float(pf.frequency_hz[i]),
                float(DB_PER_NEPER * lr[a, i]),
                frac,
                float(zb[i]),
                pf.axes[a] if a < len(pf.axes) else str(a),
                a,
            )
        )
    peaks.sort(key=lambda p: -p.z)
    return peaks[:max_peaks]


# ---------------------------------------------------------------------------
# breakdown and patterns


def _wmean(r: np.ndarray, s: np.ndarray) -> tuple[float, float, float]:
    """Weighted mean, its standard error (inflated by the scatter), and χ²/dof."""
    w = 1.0 / s**2
    mean = float(np.sum(w * r) / np.sum(w))
    se = math.sqrt(1.0 / np.sum(w))
    dof = max(len(r) - 1, 1)
    chi2 = float(np.sum(w * (r - mean) ** 2)) / dof
    se *= math.sqrt(max(chi2, 1.0)) if len(r) > 1 else 1.0
    return mean, se, chi2


def _regress(x: np.ndarray, r: np.ndarray, s: np.ndarray) -> tuple[float, float, float]:
    """Weighted LS slope of r on x (with intercept): slope, se (scatter-inflated), t."""
    ok = np.isfinite(x) & np.isfinite(r)
    x, r, s = x[ok], r[ok], s[ok]
    if len(x) < 3 or np.ptp(x) == 0:
        return math.nan, math.nan, 0.0
    w = 1.0 / s**2
    A = np.stack([np.ones_like(x), x], axis=1)
    Aw = A * np.sqrt(w)[:, None]
    coef, *_ = np.linalg.lstsq(Aw, r * np.sqrt(w), rcond=None)
    res = (r - A @ coef) * np.sqrt(w)
    chi2 = float(res @ res) / max(len(x) - 2, 1)
    cov = np.linalg.inv(Aw.T @ Aw) * max(chi2, 1.0)
    se = math.sqrt(cov[1, 1])
    return float(coef[1]), se, float(coef[1] / se) if se > 0 else 0.0


@dataclass(frozen=True)
class Residuals:
    """Residuals of the calibrated baseline per observation."""

    obs: ObservationSet
    r_f: np.ndarray  # ln f_meas - ln f_model
    s_f: np.ndarray  # relative frequency std
    r_z: np.ndarray  # zeta_meas - zeta_model (NaN when not resolved)
    s_z: np.ndarray
    f_model_hz: np.ndarray
    zeta_model: np.ndarray
    damping_offset: Mapping[tuple[str, int], tuple[float, float, float, int]] | None = None
    """Per (axis, mode): the damping's offset from the model over *every* block's profile
    likelihood, censored ones included, with its standard error, χ²/dof and the number of
    blocks (``fit.damping_offsets_by_mode``); used instead of the mean of the resolved
    blocks, which at the low modes are those whose maximum came out high."""


def breakdown(res: Residuals, *, z_significant: float = 3.0) -> list[dict]:
    """Rows {quantity, mode, axis, residual_pct, residual_std_pct, z, n_obs, significant},
    sorted by |z|. Damping residuals are percentage points of critical damping
    (``residual_pct`` = 100·(ζ_meas − ζ_model)) with ``relative_pct`` against the model."""
    obs = res.obs
    rows = []
    for axis in np.unique(obs.axis):
        for n in np.unique(obs.n):
            sel = (obs.axis == axis) & (obs.n == n)
            if not np.any(sel):
                continue
            mean, se, chi2 = _wmean(res.r_f[sel], res.s_f[sel])
            rows.append(
                {
                    "quantity": "frequency",
                    "mode": int(n),
                    "axis": str(axis),
                    "plane": "out" if obs.plane_out[sel][0] else "in",
                    "residual_pct": 100.0 * mean,
                    "residual_std_pct": 100.0 * se,
                    "z": mean / se,
                    "scatter_chi2": chi2,
                    "n_obs": int(sel.sum()),
                    "significant": bool(abs(mean / se) > z_significant),
                }
            )
            dsel = sel & np.isfinite(res.r_z)
            if np.sum(dsel) >= 2:
                mean, se, chi2 = _wmean(res.r_z[dsel], res.s_z[dsel])
                n_obs = int(dsel.sum())
                prof = (res.damping_offset or {}).get((str(axis), int(n)))
                if prof is not None:
                    mean, se, chi2, n_obs = prof
                    se *= math.sqrt(max(chi2, 1.0))
                zm = float(np.mean(res.zeta_model[dsel]))
                rows.append(
                    {
                        "quantity": "damping",
                        "mode": int(n),
                        "axis": str(axis),
                        "plane": "out" if obs.plane_out[sel][0] else "in",
                        "residual_pct": 100.0 * mean,
                        "residual_std_pct": 100.0 * se,
                        "relative_pct": 100.0 * mean / zm if zm > 0 else None,
                        "z": mean / se,
                        "scatter_chi2": chi2,
                        "n_obs": n_obs,
                        "significant": bool(abs(mean / se) > z_significant),
                    }
                )
    rows.sort(key=lambda r: -abs(r["z"]))
    return rows


def by_condition(res: Residuals) -> list[dict]:
    """Mean residuals in wind-speed bins and temperature terciles."""
    obs = res.obs
    out = []
    U = obs.wind_ms
    if np.any(np.isfinite(U)):
        for lo, hi in ((0.0, 5.0), (5.0, 10.0), (10.0, math.inf)):
            sel = np.isfinite(U) & (U >= lo) & (U < hi)
            for q, r, s in (("frequency", res.r_f, res.s_f), ("damping", res.r_z, res.s_z)):
                ok = sel & np.isfinite(r)
                if np.sum(ok) >= 2:
                    mean, se, _ = _wmean(r[ok], s[ok])
                    out.append(
                        {
                            "condition": "wind_speed_ms",
                            "bin": [lo, None if math.isinf(hi) else hi],
                            "quantity": q,
                            "residual_pct": 100 * mean,
                            "residual_std_pct": 100 * se,
                            "n_obs": int(ok.sum()),
                        }
                    )
    T = obs.temperature_c
    if np.sum(np.isfinite(T)) >= 6:
        edges = np.nanquantile(T, [0.0, 1 / 3, 2 / 3, 1.0])
        for i in range(3):
            sel = (
                np.isfinite(T)
                & (T >= edges[i])
                & ((T <= edges[i + 1]) if i == 2 else (T < edges[i + 1]))
            )
            ok = sel & np.isfinite(res.r_f)
            if np.sum(ok) >= 2:
                mean, se, _ = _wmean(res.r_f[ok], res.s_f[ok])
                out.append(
                    {
                        "condition": "temperature_c",
                        "bin": [float(edges[i]), float(edges[i + 1])],
                        "quantity": "frequency",
                        "residual_pct": 100 * mean,
                        "residual_std_pct": 100 * se,
                        "n_obs": int(ok.sum()),
                    }
                )
    return out


def patterns(
    res: Residuals, peaks: Sequence[Peak] = (), *, t_significant: float = 3.0
) -> list[dict]:
    """The pattern tests of the module docstring, each with ``present`` (|t| above
    ``t_significant`` with the sign the effect would give)."""
    obs = res.obs
    out = []

    def add(
        name: str, slope: float, se: float, t: float, unit: str, sign: int, effect: str
    ) -> None:
        present = bool(np.isfinite(t) and t * sign > t_significant)
        out.append(
            {
                "pattern": name,
                "slope": slope,
                "slope_std": se,
                "unit": unit,
                "t": t,
                "present": present,
                "suggests": effect,
            }
        )

    n2 = obs.n.astype(float) ** 2
    s, se, t = _regress(n2, res.r_f, res.s_f)
    add("f_over_n_rising", 100 * s, 100 * se, t, "%/n²", +1, "bending_stiffness")
    if np.sum(np.isfinite(obs.temperature_c)) >= 3:
        s, se, t = _regress(obs.temperature_c, res.r_f, res.s_f)
        add("frequency_vs_temperature", 100 * s, 100 * se, t, "%/°C", -1, "temperature_tension")
    dmask = np.isfinite(res.r_z)
    if np.sum(dmask & np.isfinite(obs.wind_ms)) >= 3:
        x = obs.wind_ms / res.f_model_hz
        s, se, t = _regress(x[dmask], res.r_z[dmask], res.s_z[dmask])
        add("damping_vs_wind", 100 * s, 100 * se, t, "%·Hz/(m/s)", +1, "aerodynamic_damping")
    # damping non-monotonic in n: per-mode means, quadratic fit
    if np.sum(dmask) >= 6:
        ns = np.unique(obs.n[dmask])
        if len(ns) >= 4:
            means, ses = [], []
            for n in ns:
                sel = dmask & (obs.n == n)
                m_, s_, _ = _wmean(res.r_z[sel], res.s_z[sel])
                means.append(m_)
                ses.append(s_)
            means, ses = np.array(means), np.array(ses)
            x = ns.astype(float)
            A = np.stack([np.ones_like(x), x, x**2], axis=1) / ses[:, None]
            coef, *_ = np.linalg.lstsq(A, means / ses, rcond=None)
            cov = np.linalg.inv(A.T @ A)
            c2, se2 = coef[2], math.sqrt(cov[2, 2])
            vertex = -coef[1] / (2 * c2) if c2 != 0 else math.nan
            inside = bool(np.isfinite(vertex) and x[0] < vertex < x[-1])
            t2 = c2 / se2
            row = {
                "pattern": "damping_nonmonotonic_in_n",
                "slope": 100 * c2,
                "slope_std": 100 * se2,
                "unit": "%/n² (curvature)",
                "t": t2,
                "vertex_n": vertex,
                "present": bool(t2 < -t_significant and inside),
                "suggests": "damper",
            }
            out.append(row)
    odd_in = (~obs.plane_out) & (obs.n % 2 == 1)
    if np.any(odd_in) and np.any(~odd_in):
        s, se, t = _regress(odd_in.astype(float), res.r_f, res.s_f)
        add("odd_in_plane", 100 * s, 100 * se, t, "%", +1, "sag_extensibility")
    out.append(
        {
            "pattern": "unexplained_peaks",
            "peaks": [p.__dict__ for p in peaks],
            "present": bool(peaks),
            "suggests": "support_excitation",
        }
    )
    return out


__all__ = [
    "Peak",
    "PeakFeatures",
    "Residuals",
    "block_log_ratios",
    "breakdown",
    "by_condition",
    "mode_tolerance_hz",
    "patterns",
    "peak_features",
    "pooled_statistic",
    "spectral_background",
    "unexplained_peaks",
]
