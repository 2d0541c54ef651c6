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
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import median_filter

from model.diagnosis.features import ObservationSet, WindowFeatures

# ---------------------------------------------------------------------------
# spectral peaks that belong to no cable mode


@dataclass(frozen=True)
class PeakFeatures:
    """Per-window spectral excess over the local floor, on a common grid.

    excess_db: (n_windows, nf) ``10 log10(psd/floor)``, maximum over the axes
    and over ±1 bin; off_mode: (nf,) bins far (≥ tolerance) from every baseline
    mode; noise_mu_db, noise_sd_db: mean and spread of ``excess_db`` on
    off-mode bins (what a bin with no peak looks like).
    """

    frequency_hz: np.ndarray
    excess_db: np.ndarray
    off_mode: np.ndarray
    noise_mu_db: float
    noise_sd_db: float

    @property
    def n_windows(self) -> int:
        """Windows with a spectrum."""
        return int(self.excess_db.shape[0])


def mode_tolerance_hz(f_hz: np.ndarray, df_hz: float) -> np.ndarray:
    """Half-width of the band around a model mode within which a peak is that mode's:
    3 bins or 3 % of the frequency (damper and bending shifts stay below it)."""
    return np.maximum(3.0 * df_hz, 0.03 * np.asarray(f_hz))


def peak_features(
    windows: Sequence[WindowFeatures],
    model_frequencies_hz: np.ndarray,
    *,
    f_min_hz: float = 0.2,
    f_max_hz: float | None = None,
    floor_width_hz: float = 1.0,
) -> PeakFeatures | None:
    """Spectral excess of every window (None when no window carries a spectrum).

    The floor is a running median of the spectrum over ``floor_width_hz``; the
    spectra are put on the first window's frequency grid.
    """
    grid = None
    rows = []
    for w in windows:
        if w.psd is None or w.frequency_hz is None:
            return None
        f = np.asarray(w.frequency_hz, dtype=float)
        if grid is None:
            grid = f
        psd = np.atleast_2d(w.psd)
        if len(f) != len(grid) or not np.allclose(f, grid):
            psd = np.stack([np.interp(grid, f, p) for p in psd])
        rows.append(psd)
    if grid is None or len(grid) < 8:
        return None
    df = float(grid[1] - grid[0])
    width = max(5, round(floor_width_hz / df) | 1)
    excess = []
    for psd in rows:
        p = np.maximum(psd, np.finfo(float).tiny)
        floor = median_filter(p, size=(1, width), mode="nearest")
        e = 10.0 * np.log10(p / floor)
        e = e.max(axis=0)
        e3 = np.maximum(e, np.maximum(np.roll(e, 1), np.roll(e, -1)))
        excess.append(e3)
    excess = np.array(excess)
    hi = f_max_hz if f_max_hz is not None else float(grid[-1])
    band = (grid >= f_min_hz) & (grid <= hi)
    mf = np.asarray(model_frequencies_hz, dtype=float)
    tol = mode_tolerance_hz(mf, df)
    near = np.any(np.abs(grid[:, None] - mf[None, :]) < tol[None, :], axis=1)
    off = band & ~near
    vals = excess[:, off]
    if vals.size < 10:
        return None
    mu = float(np.median(vals))
    sd = float(1.4826 * np.median(np.abs(vals - mu)))  # robust: peaks must not inflate it
    return PeakFeatures(grid, excess, off, mu, max(sd, 1e-3))


@dataclass(frozen=True)
class Peak:
    """A spectral peak that belongs to no cable mode."""

    frequency_hz: float
    mean_excess_db: float
    fraction_of_windows: float
    z: float


def unexplained_peaks(
    pf: PeakFeatures,
    windows: np.ndarray | None = None,
    *,
    z_min: float = 6.0,
    min_fraction: float = 0.5,
    max_peaks: int = 3,
) -> list[Peak]:
    """Peaks on off-mode bins, persistent over the given windows.

    A bin qualifies when its mean excess over the windows is ``z_min`` standard
    errors above the noise and it stands ``2σ`` above the noise in at least
    ``min_fraction`` of them; neighbouring bins are merged (local maxima only).
    """
    e = pf.excess_db if windows is None else pf.excess_db[windows]
    nw = e.shape[0]
    if nw == 0:
        return []
    mean = e.mean(axis=0)
    z = (mean - pf.noise_mu_db) / (pf.noise_sd_db / math.sqrt(nw))
    frac = np.mean(e > pf.noise_mu_db + 2.0 * pf.noise_sd_db, axis=0)
    ok = pf.off_mode & (z > z_min) & (frac >= min_fraction)
    peaks = []
    for i in np.flatnonzero(ok):
        lo, hi = max(i - 2, 0), min(i + 3, len(mean))
        if mean[i] < mean[lo:hi].max():
            continue
        peaks.append(Peak(float(pf.frequency_hz[i]), float(mean[i]), float(frac[i]), float(z[i])))
    peaks.sort(key=lambda p: -p.z)
    return peaks[:max_peaks]


def peak_residuals(pf: PeakFeatures, frequency_hz: float, windows: np.ndarray) -> np.ndarray:
    """Normalised excess ``(e − μ0)/σ0`` at ``frequency_hz`` in the given windows."""
    i = int(np.argmin(np.abs(pf.frequency_hz - frequency_hz)))
    return (pf.excess_db[windows, i] - pf.noise_mu_db) / pf.noise_sd_db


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
                        "n_obs": int(dsel.sum()),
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
    "breakdown",
    "by_condition",
    "mode_tolerance_hz",
    "patterns",
    "peak_features",
    "peak_residuals",
    "unexplained_peaks",
]
