"""Modal identification of a stay cable from accelerometer windows, with uncertainty.

Pipeline (docs/identification.md gives the reasoning and the references):

1. **Spectra.** Per window and axis, the mean is removed and the boxcar
   periodogram ``I_j = Δt/N |Σ x_t e^{-iω_j t}|²`` is taken (no taper: the
   likelihood below models the boxcar's leakage exactly). Periodograms are
   averaged over windows; the spectrum used to find peaks sums the axes'
   averaged PSDs (one-sided, ``2 I_j``).
2. **Harmonic series.** Found blind: peaks above the running 20th
   percentile (and of a 7-bin smoothed copy, for broad peaks) vote for the
   candidate f0 (0.3 Hz .. f_max/2) of which they are multiples; unexplained
   peaks and missing harmonics cost weight, which removes the sub-harmonic
   and octave ambiguities. Each harmonic is then located near ``n f0``
   (±2 % for dispersion), or near the prior frequencies (``prior_hz``).
3. **Debiased Whittle fit per mode and axis** (Sykulski et al. 2019, JASA
   114:1023): the periodogram ordinates of a band around the peak are
   exponentially distributed about their expectation, which is the *exact
   expected periodogram of a record of N samples* of a mode's acceleration
   under white force plus a log-linear background:
   ``E_j = A K_N(f_j; f, ζ) + exp(b0 + b1 x_j)``,
   ``K_N = 4ζ/ω + Δt Σ_{|k|<N} (1 − |k|/N) R(kΔt) e^{−iω_j kΔt}`` with
   ``R(τ) = e^{−ζω|τ|}((1−4ζ²) cos ω_d τ − ζ(3−4ζ²)/√(1−ζ²) sin ω_d|τ|)``
   (the partial fraction of ``ω⁴|H|²``: :func:`_modal_weight`), summed in
   closed form (geometric series). Windows are independent (log-likelihoods
   summed; the averaged periodogram is the sufficient statistic); windows
   that follow each other without a gap (``start_s``) are joined into one
   record first. Fisher scoring per mode and axis (one compiled loop).
   Short records (bands of <= 64 ordinates) refine f and ζ on the *exact*
   likelihood of the band's Hann-tapered DFT coefficients
   (:func:`band_covariance`). Overlapping, heavily damped modes are fitted
   jointly per axis. Standard deviations from the inverse Fisher
   information. The damping reported is the posterior mean of ζ over its
   profile likelihood with a log-uniform prior on [ZETA_MIN, ZETA_MAX] (the
   ML value runs to 0 when a short record's likelihood is flat there), with
   the posterior std (widened so that ±2 std spans the central 95 %); the
   profile also gives the 95 % interval and the 99 % upper end
   (``damping_upper_bound``). ``resolvable`` is false (no number) only when
   the data do not bound ζ from above within the search range.
4. **Half-power bandwidth** (the seed's estimator) on the averaged
   periodogram, raw and corrected for the window's leakage by inverting the
   half-power width of the exact expected periodogram; reported only from an
   average of at least 4 windows, when the measured width spans at least 2.5
   bins and twice the window's own (else ``half_power_resolvable`` false).
5. **Cross-check:** covariance-driven SSI (order 2) on the averaged,
   band-limited, unbiased correlation of each mode (NExT), independent of
   the spectral fit.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields

import numpy as np
from numba import njit
from scipy.ndimage import maximum_filter1d, uniform_filter1d
from scipy.special import gammainccinv, gammaincinv

from model.errors import ModelInputError
from model.harmonic_series import (
    DETECTION_LR_SERIES,
    _nested_lr,
    series_joint_fit,
    series_ratios,
    series_rejected,
)

AXES = ("x", "y", "z")

ZETA_MIN = 2.0e-4
"""Lower edge of the damping search [-]: below it the fit treats ζ as 0."""

ZETA_MAX = 0.3
"""Upper edge of the damping search [-]."""

MIN_PERIODS = 5.0
"""A window must hold at least this many periods of the lowest frequency asked for."""

DETECTION_LR = 20.0
"""Likelihood-ratio statistic (mode vs background only) below which a peak is not a mode."""

EXACT_MAX_BINS = 64
"""Bands of at most this many ordinates use the exact likelihood of their DFT coefficients."""
EXACT_ITER = 5
EXACT_TOL = 0.1
"""The exact stage stops a candidate once its step is below 10 % of each std (it starts
from the Whittle estimate: a tenth of a std is far below the quoted uncertainty)."""

HALF_POWER_MIN_WINDOWS = 4
"""Averaged windows needed before a half-power damping is reported (REFERENCES §1.7)."""

_FASTMATH = {"contract", "reassoc", "nsz", "arcp"}
"""LLVM fast-math flags of the compiled sums: reassociation (vectorised reductions),
fused multiply-add, reciprocals; not ``nnan``/``ninf`` (NaN marks a failed Cholesky
and must propagate). Results move at the rounding level only."""


_CHI2_95_HALF = 1.920729  # half the 95 % quantile of χ²(1)
_CHI2_99_HALF = 3.317448  # half the 99 % quantile of χ²(1)
_PROFILE_GRID = np.geomspace(ZETA_MIN, ZETA_MAX, 11)
_POSTERIOR_GRID = np.geomspace(ZETA_MIN, ZETA_MAX, 17)
"""Fixed ζ grid over the whole search range (ln ζ steps of 0.46): with the ±4 std core
around the ML value it carries the profile likelihood that the posterior integrates."""
_LOG_POSTERIOR_GRID = np.log(_POSTERIOR_GRID)
_LOG_SEARCH_ENDS = np.array([math.log(ZETA_MIN), math.log(ZETA_MAX)])
_PROFILE_CORE = np.linspace(-1.0, 1.0, 7)


def _profile_grid(u_ml: np.ndarray, u_std: np.ndarray, whole_range: bool = True) -> np.ndarray:
    """Per-candidate ζ grids (c, G), sorted: 7 points over ±4 std (in log ζ, at least
    ±0.6) around the ML value, merged with the whole range [ZETA_MIN, ZETA_MAX] (17
    log-spaced points; G = 24) or, when ``whole_range`` is false (long records, whose
    likelihood is narrow), with its two ends only (G = 9)."""
    return _profile_grid_rows(
        np.ascontiguousarray(u_ml, dtype=float),
        np.ascontiguousarray(u_std, dtype=float),
        _LOG_POSTERIOR_GRID if whole_range else _LOG_SEARCH_ENDS,
        _PROFILE_CORE,
        _LOG_SEARCH_ENDS[0],
        _LOG_SEARCH_ENDS[1],
    )


@njit(cache=True)
def _profile_grid_rows(
    u_ml: np.ndarray, u_std: np.ndarray, rng: np.ndarray, k: np.ndarray, lo: float, hi: float
) -> np.ndarray:
    """Compiled body of :func:`_profile_grid` (the same arithmetic as its former numpy
    form): row i is ``exp(sort(clip([rng, u_ml + clip(4 u_std, 0.6, 6) k], lo, hi)))``."""
    c, R, C = u_ml.size, rng.size, k.size
    out = np.empty((c, R + C))
    row = np.empty(R + C)
    for i in range(c):
        half = min(max(4.0 * u_std[i], 0.6), 6.0)
        for j in range(R):
            row[j] = min(max(rng[j], lo), hi)
        for j in range(C):
            row[R + j] = min(max(u_ml[i] + half * k[j], lo), hi)
        out[i] = np.exp(np.sort(row))
    return out


@njit(cache=True)
def _profile_end(lz: np.ndarray, p: np.ndarray, i_min: int, level: float, up: bool) -> float:
    """ln ζ where the profile ``p`` (minimum 0 at ``i_min``) first rises above ``level``
    going up (``up``) or down from its minimum; NaN if it never does. Between the two
    grid points that bracket it, ``sqrt(p)`` (the signed root over √2) is interpolated
    linearly in ζ, in which the signed root is nearly linear (docs/identification.md
    item 5). The chord of ``p`` itself in ln ζ, used before h/zbias, lies above the convex
    profile: over a coarse grid it reached the level too close to the maximum, up to
    3-fold on one-sided profiles."""
    G = p.size
    s = np.sqrt(level)
    if up:
        for j in range(i_min + 1, G):
            if p[j] > level:
                a, b = np.sqrt(max(p[j - 1], 0.0)), np.sqrt(p[j])
                t = (s - a) / (b - a)
                za, zb = np.exp(lz[j - 1]), np.exp(lz[j])
                return np.log(za + t * (zb - za))
    else:
        for j in range(i_min - 1, -1, -1):
            if p[j] > level:
                a, b = np.sqrt(max(p[j + 1], 0.0)), np.sqrt(p[j])
                t = (s - a) / (b - a)
                za, zb = np.exp(lz[j + 1]), np.exp(lz[j])
                return np.log(za + t * (zb - za))
    return np.nan


@njit(cache=True)
def _profile_summary(zgrid: np.ndarray, prof: np.ndarray, nll: np.ndarray) -> np.ndarray:
    """Per candidate (rows of the ζ grid and profile NLL (c, G), NLL at the ML point
    (c,)): the 95 % interval's upper and lower ends, the 99 % upper end, and the
    posterior mean and std of ζ (c, 5) (compiled).

    Interval ends: where ``p = NLL(ζ) − min(NLL)`` crosses half the χ²(1) quantile on
    either side of its minimum, in ln ζ; ZETA_MAX when it never does above, 0 below
    (also when p is below the 95 % level at ZETA_MIN: the likelihood is flat towards 0).

    Posterior: ``p(ln ζ) ∝ exp(−NLL(ζ))`` on [ZETA_MIN, ZETA_MAX] (a log-uniform
    prior: scale-invariant, no damping value is preferred within the search range),
    integrated by the trapezoid rule on the sorted grid. The mean is the estimate of
    least expected squared error; unlike the ML value it does not run to the lower
    edge when the likelihood is flat towards 0 (a record shorter than a few time
    constants), and unlike a median in ln ζ it depends little on where that edge is.
    The std is the posterior's, widened where needed so that mean ± 2 std spans the
    central 95 % of the posterior (which is skewed to the right when the record is
    short).
    """
    c, G = zgrid.shape
    out = np.empty((c, 5))
    for i in range(c):
        lz = np.log(zgrid[i])
        pr = prof[i]
        i_min = int(np.argmin(pr))
        pmin = pr[i_min]
        p = pr - min(nll[i], pmin)
        u = _profile_end(lz, p, i_min, _CHI2_95_HALF, True)
        u99 = _profile_end(lz, p, i_min, _CHI2_99_HALF, True)
        lo = _profile_end(lz, p, i_min, _CHI2_95_HALF, False)
        out[i, 0] = ZETA_MAX if np.isnan(u) else np.exp(u)
        out[i, 1] = 0.0 if (np.isnan(lo) or p[0] < _CHI2_95_HALF) else np.exp(lo)
        out[i, 2] = ZETA_MAX if np.isnan(u99) else np.exp(u99)
        w = np.exp(-(pr - pmin))
        z = np.exp(lz)
        cdf = np.zeros(G)
        total = m1 = m2 = 0.0
        for j in range(G - 1):
            h = lz[j + 1] - lz[j]
            total += 0.5 * (w[j + 1] + w[j]) * h
            m1 += 0.5 * (w[j + 1] * z[j + 1] + w[j] * z[j]) * h
            m2 += 0.5 * (w[j + 1] * z[j + 1] ** 2 + w[j] * z[j] ** 2) * h
            cdf[j + 1] = total
        if not total > 0:
            out[i, 3] = out[i, 4] = z[i_min]
            continue
        m1 /= total
        m2 /= total
        sd = np.sqrt(max(m2 - m1 * m1, 0.0))
        q = np.exp(np.interp(np.array([0.025, 0.975]), cdf / total, lz))
        out[i, 3] = m1
        out[i, 4] = max(sd, 0.5 * (q[1] - m1), 0.5 * (m1 - q[0]))
    return out


@dataclass(frozen=True)
class IdentifiedMode:
    """One mode seen on one axis.

    Attributes
    ----------
    n: mode number in the harmonic series (1 = fundamental).
    frequency_hz, frequency_std_hz: maximum-likelihood frequency and its std.
    damping_ratio, damping_std: damping ratio and its std: the posterior mean
        and std of ζ over the profile likelihood with a log-uniform prior on
        [ZETA_MIN, ZETA_MAX], the std widened where needed so that ±2 std spans
        the central 95 % of the posterior (for jointly fitted overlapping
        modes: the ML value, with a std such that ±2 std spans the Fisher 95 %
        interval in ln ζ). ``None`` when not resolvable.
    axis: record axis (``x``, ``y`` or ``z``).
    resolvable: whether the record bounds the damping: false when the 99 %
        profile-likelihood upper end reaches the top of the search range (then
        the number would be the prior's, not the data's).
    damping_upper_bound: upper end of the 99 % profile-likelihood interval (a
        one-sided bound at 99.5 %).
    damping_interval: 95 % profile-likelihood interval (lower, upper); lower 0
        when the likelihood is flat towards 0.
    amplitude_rms: ``ω_n²`` × the RMS modal displacement on this axis, ``√A``
        [m/s²]: the RMS of the resonant part of the mode's acceleration (to
        2ζ²; its white mass-line part has no finite variance and is left out).
    snr_db: peak of the mode's expected PSD over the background [dB].
    half_power_raw: the seed's half-power ζ on the averaged periodogram,
        uncorrected (what a 16-s window's main lobe gives).
    half_power_damping: half-power ζ corrected for the window's leakage;
        ``None`` when the width is the window's own (``half_power_resolvable``).
    ssi_frequency_hz, ssi_damping: covariance-driven SSI cross-check.
    damping_ml: the maximum-likelihood damping ratio (runs to ZETA_MIN when
        the likelihood is flat towards 0; for comparisons).
    frequency_source: ``"mode"`` — the mode's own frequency (its band's fit,
        or the joint fit of overlapping modes with one free frequency each);
        ``"series"`` — overlapping modes with a prior, the frequency on the
        series ``n f0 (1 + B n²)`` fitted jointly to all the axis's modes
        (:mod:`model.harmonic_series`): its std comes from (f0, B), and it is
        not a measurement of the mode's own deviation from the series;
        ``"series_prior"`` — the same series where the modes are too broad for
        the record alone (median fitted ζ above ``SERIES_ZETA_MAX``), fitted with
        the prior's f0 as a Gaussian term of stated std (``prior_rel_std`` of
        :func:`identify_modes`) in the likelihood: the frequency and its std are
        the posterior's, and they contain the model's own prediction (the
        calibration leaves such modes out: circular).
    likelihood_ratio: the detection statistic 2 ln(L_mode / L_background) of
        the mode's band (the background-only model refitted to convergence;
        jointly fitted modes: the nested ratio against the same joint fit
        without the mode, :func:`~model.harmonic_series._nested_lr`, ≥ 0),
        the one compared with :data:`DETECTION_LR` (series modes:
        ``DETECTION_LR_SERIES``; a ``"series_prior"`` mode detected over its
        axes: the sum of their ratios, compared with :func:`detection_lr_axes`,
        :func:`_across_axes`).
    frequency_data_share: for ``"series_prior"`` modes, the share of the series'
        f0 information that came from the record, ``1 − σ_post²/σ_prior²`` (0:
        the prior alone, 1: the data alone); ``None`` otherwise.
    """

    n: int
    frequency_hz: float
    frequency_std_hz: float
    damping_ratio: float | None
    damping_std: float | None
    axis: str
    resolvable: bool
    damping_upper_bound: float | None = None
    damping_interval: tuple[float, float] | None = None
    amplitude_rms: float | None = None
    snr_db: float | None = None
    half_power_raw: float | None = None
    half_power_damping: float | None = None
    half_power_resolvable: bool = False
    ssi_frequency_hz: float | None = None
    ssi_damping: float | None = None
    damping_ml: float | None = None
    frequency_source: str = "mode"
    likelihood_ratio: float | None = None
    frequency_data_share: float | None = None


_MODE_FIELDS = tuple(f.name for f in fields(IdentifiedMode))


def _new_mode(**kw) -> IdentifiedMode:
    """``IdentifiedMode(**kw)`` with every field given, without the frozen dataclass's
    ``__init__`` (one ``object.__setattr__`` per field: 3.2 µs a mode; this 0.4 µs).
    The same object: the class has no ``__post_init__``; a missing or unknown field
    raises, as the constructor would."""
    if len(kw) != len(_MODE_FIELDS):
        return IdentifiedMode(**kw)
    obj = object.__new__(IdentifiedMode)
    d = obj.__dict__
    for name in _MODE_FIELDS:
        d[name] = kw[name]
    return obj


@dataclass(frozen=True)
class Identification:
    """Result of :func:`identify_modes`.

    ``frequency_hz``, ``psd``: the averaged one-sided spectrum summed over
    axes [(m/s²)²/Hz] used to find the peaks; ``fundamental_hz``: f0 of the
    harmonic series fitted to the identified modes (:func:`series_fundamental_hz`;
    the search's f0 when no mode was identified, ``None`` when no series was found).
    """

    modes: tuple[IdentifiedMode, ...]
    method: str
    frequency_hz: np.ndarray
    psd: np.ndarray
    axes: tuple[str, ...]
    n_windows: int
    window_s: float
    sample_rate_hz: float
    fundamental_hz: float | None

    def by_axis(self, axis: str) -> tuple[IdentifiedMode, ...]:
        """The modes identified on ``axis``, sorted by n."""
        return tuple(sorted((m for m in self.modes if m.axis == axis), key=lambda m: m.n))


METHOD = (
    "debiased Whittle ML (exact expected boxcar periodogram of an SDOF + log-linear "
    "background; contiguous windows joined, separate ones independent), Fisher std, "
    "profile-likelihood resolvability; "
    "harmonic-comb peak series; half-power with leakage correction; SSI-cov cross-check"
)


# ---------------------------------------------------------------------------
# input checks


def check_window(
    sample_rate_hz: float,
    n_samples: int,
    *,
    f_low_hz: float = 1.0,
    f_high_hz: float | None = None,
) -> None:
    """Refuse a window that cannot carry the band asked for.

    Raises
    ------
    ModelInputError
        ``sample_rate_hz`` not finite/positive or with its Nyquist frequency
        not above ``1.1 f_high_hz``; ``samples`` fewer than 16 or shorter than
        :data:`MIN_PERIODS` periods of ``f_low_hz``.
    """
    if not (isinstance(sample_rate_hz, (int, float)) and math.isfinite(sample_rate_hz)):
        raise ModelInputError("sample_rate_hz", f"must be a finite number, got {sample_rate_hz!r}")
    if sample_rate_hz <= 0:
        raise ModelInputError("sample_rate_hz", f"must be > 0, got {sample_rate_hz}")
    if not (f_low_hz > 0 and math.isfinite(f_low_hz)):
        raise ModelInputError("f_low_hz", f"must be > 0, got {f_low_hz!r}")
    if n_samples < 16:
        raise ModelInputError("samples", f"a window needs at least 16 samples, got {n_samples}")
    duration = n_samples / sample_rate_hz
    if duration * f_low_hz < MIN_PERIODS:
        raise ModelInputError(
            "samples",
            f"window of {duration:.3g} s holds {duration * f_low_hz:.2g} periods of "
            f"{f_low_hz:.3g} Hz; need at least {MIN_PERIODS:g} "
            f"(>= {MIN_PERIODS / f_low_hz:.3g} s)",
        )
    if f_high_hz is not None:
        if not (f_high_hz > 0 and math.isfinite(f_high_hz)):
            raise ModelInputError("f_max_hz", f"must be > 0, got {f_high_hz!r}")
        if 0.5 * sample_rate_hz < 1.1 * f_high_hz:
            raise ModelInputError(
                "sample_rate_hz",
                f"Nyquist {0.5 * sample_rate_hz:.4g} Hz is too low for a band up to "
                f"{f_high_hz:.4g} Hz (need >= {2.2 * f_high_hz:.4g} Hz)",
            )


def _validated(
    windows: Sequence[np.ndarray], axes: Sequence[str]
) -> tuple[list[np.ndarray], tuple[str, ...]]:
    axes = tuple(axes)
    if not axes or any(a not in AXES for a in axes) or len(set(axes)) != len(axes):
        raise ModelInputError("axes", f"must be 1-3 distinct names from {AXES}, got {axes!r}")
    if windows is None or len(windows) == 0:
        raise ModelInputError("windows", "at least one window is needed")
    out = []
    for i, w in enumerate(windows):
        try:
            a = np.asarray(w, dtype=float)
        except (TypeError, ValueError):
            raise ModelInputError("windows", f"window {i} is not numeric") from None
        if a.ndim == 1:
            a = a[None, :]
        if a.ndim != 2 or a.shape[0] != len(axes):
            raise ModelInputError(
                "windows",
                f"window {i} has shape {a.shape}; expected ({len(axes)}, n_samples) "
                "(one row per axis, equal lengths)",
            )
        # a finite sum has finite terms (a NaN or inf term makes it non-finite; only
        # a non-finite sum, which overflow can also give, needs the full check)
        if not math.isfinite(a.sum()) and not np.all(np.isfinite(a)):
            raise ModelInputError("windows", f"window {i} contains NaN or infinite samples")
        # two different first samples already make the window non-constant
        if not (a.shape[1] > 1 and a[0, 0] != a[0, 1]) and np.all(a == a[:, :1]):
            raise ModelInputError("windows", f"window {i} is constant (no vibration recorded)")
        out.append(a)
    return out, axes


# ---------------------------------------------------------------------------
# the exact expected periodogram of an SDOF process seen for N samples


def _triangle_sum(w: np.ndarray, n: int) -> np.ndarray:
    """``S(w) = Σ_{k=1}^{N-1} (1 − k/N) w^k`` in closed form (|w| <= 1)."""
    one_m = 1.0 - w
    wn = w**n
    g = (1.0 - wn) / one_m
    gp = (-n * wn / w * one_m + (1.0 - wn)) / (one_m * one_m)
    return (g - 1.0) - w * gp / n


def _modal_weight(zeta):
    """Complex weight ``α`` of the modal kernel and ``dα/dζ`` (scalars or arrays).

    ``R(τ) = Re(α e^{λ|τ|})``, ``λ = ω(−ζ + i√(1−ζ²))``, is the autocovariance
    of a mode's *acceleration* under white modal force, less its white part
    (docs/identification.md, "The acceleration kernel"): the
    acceleration spectrum ``ω⁴|H|²`` is ``1 + (2(1−2ζ²)ω_n²ω² − ω_n⁴)|H|²``,
    and the second term is the spectrum of ``(ω_n/4ζ)(1−4ζ²) e^{−ζω_n|τ|}(cos
    ω_d τ + β sin ω_d|τ|)`` with ``β = −(ζ/√(1−ζ²))(3−4ζ²)/(1−4ζ²)``. Scaled by
    ``4ζ/ω_n`` (so that the amplitude ``A = ω_n S_F/4ζ`` is ``ω_n⁴`` times the
    modal displacement's variance, as before): ``α = (1−4ζ²) + iζ(3−4ζ²)/√(1−ζ²)``,
    ``R(0) = 1 − 4ζ²``; the white part is then the flat level ``4ζ/ω_n``
    (:func:`expected_periodogram`). Plain arithmetic: used by numpy and
    compiled code alike.
    """
    z2 = zeta * zeta
    sq = np.sqrt(1.0 - z2)
    alpha = (1.0 - 4.0 * z2) + 1j * (zeta * (3.0 - 4.0 * z2) / sq)
    dalpha = -8.0 * zeta + 1j * ((3.0 - 12.0 * z2 + 8.0 * z2 * z2) / (sq * sq * sq))
    return alpha, dalpha


_modal_weight_c = njit(cache=True, inline="always")(_modal_weight)


def expected_periodogram(
    f_grid_hz: np.ndarray, f_hz: np.ndarray, zeta: np.ndarray, n: int, dt: float
) -> np.ndarray:
    """Expected boxcar periodogram of one mode's acceleration over ``n`` samples.

    ``K_N(f_j) = 4ζ/ω_n + Δt Σ_{|k|<N} (1 − |k|/N) R(kΔt) e^{−i 2π f_j kΔt}``
    with ``R(τ) = Re(α e^{λ|τ|}) = e^{−ζω|τ|}((1−4ζ²) cos ω_d τ −
    ζ(3−4ζ²)/√(1−ζ²) sin ω_d|τ|)`` (:func:`_modal_weight`): the acceleration
    of a white-force oscillator, ``ω⁴|H|²``, its damped-sinusoid part sampled
    exactly (aliasing and the record's leakage included: debiased Whittle,
    Sykulski et al. 2019) and its white part as band-limited white noise at
    the force's level (``4ζ/ω_n`` in these units), scaled so that ``A K_N``
    has ``A = ω_n⁴ Var(q_n)``. Non-negative (the white part is what makes
    it so below the resonance, where ``ω⁴|H|² → 0``). Arrays broadcast.
    """
    w0 = 2.0 * np.pi * f_hz
    a = zeta * w0
    b = w0 * np.sqrt(1.0 - zeta * zeta)
    z = np.exp((-a + 1j * b) * dt)
    alpha, _ = _modal_weight(zeta)
    ph = np.exp(1j * 2.0 * np.pi * f_grid_hz * dt)
    s = _triangle_sum(z * ph, n) + _triangle_sum(z / ph, n)
    return dt * np.real(alpha * (1.0 + s)) + 4.0 * zeta / w0


@njit(cache=True)
def _peak_kernel(f: np.ndarray, zeta: np.ndarray, n: int, dt: float) -> np.ndarray:
    """``expected_periodogram(f, f, zeta, n, dt)`` of 1-D arrays: each mode's expected
    periodogram at its own frequency (compiled, the same formula term by term; the
    complex power (repeated squaring; numpy's is exp(n log w)) and divisions are numba's: the
    values agree to 3e-11 relative)."""
    c = f.size
    out = np.empty(c)
    for i in range(c):
        zi = zeta[i]
        w0 = 2.0 * np.pi * f[i]
        z = np.exp(complex(-zi * w0, w0 * np.sqrt(1.0 - zi * zi)) * dt)
        alpha, _ = _modal_weight_c(zi)
        ph = np.exp(1j * 2.0 * np.pi * f[i] * dt)
        s = 0.0j
        for w in (z * ph, z / ph):
            one_m = 1.0 - w
            wn = w**n
            g = (1.0 - wn) / one_m
            gp = (-n * wn / w * one_m + (1.0 - wn)) / (one_m * one_m)
            s += (g - 1.0) - w * gp / n
        out[i] = dt * (alpha * (1.0 + s)).real + 4.0 * zi / w0
    return out


# ---------------------------------------------------------------------------
# spectra and the harmonic series


@dataclass(frozen=True)
class _Group:
    """Windows of one length: their averaged periodogram per axis."""

    n: int
    count: int
    freq: np.ndarray  # (nf,)
    mean_I: np.ndarray  # (n_axes, nf) two-sided periodogram ordinates, mean over windows
    corr: np.ndarray  # (n_axes, n+1) mean periodogram on the 2N zero-padded grid
    X: np.ndarray  # (count, n_axes, nf) DFTs scaled by sqrt(Δt/N)


def _groups(
    windows: list[np.ndarray], dt: float, dft: bool = True, corr: bool = True
) -> list[_Group]:
    """The windows grouped by length, largest group (in samples) first.

    Without ``dft`` the groups carry no scaled DFTs (``X`` of shape (0, 0, 0): only
    the exact stage reads them), without ``corr`` no 2N-grid periodogram (``corr``
    (0, 0): only the SSI cross-check of the separate windows reads it); both save
    work on the joined records of contiguous windows.
    """
    by_len: dict[int, list[np.ndarray]] = {}
    for w in windows:
        by_len.setdefault(w.shape[1], []).append(w)
    groups = []
    for n, ws in sorted(by_len.items(), key=lambda kv: -len(kv[1]) * kv[0]):
        x = np.stack(ws)
        x = x - x.mean(axis=-1, keepdims=True)
        X = np.fft.rfft(x, axis=-1)
        # the mean over one window is that window's (the same values)
        mean_I = (np.abs(X[0]) ** 2 if len(ws) == 1 else (np.abs(X) ** 2).mean(axis=0)) * dt / n
        if corr:
            Xp = np.fft.rfft(x, n=2 * n, axis=-1)
            cor = (np.abs(Xp[0]) ** 2 if len(ws) == 1 else (np.abs(Xp) ** 2).mean(axis=0)) * dt / n
        else:
            cor = np.zeros((0, 0))
        Xs = X * math.sqrt(dt / n) if dft else np.zeros((0, 0, 0), dtype=complex)
        groups.append(_Group(n, len(ws), np.fft.rfftfreq(n, dt), mean_I, cor, Xs))
    return groups


def _combined_psd(groups: list[_Group]) -> tuple[np.ndarray, np.ndarray]:
    """One-sided PSD summed over axes, averaged over windows (on the main group's grid)."""
    ref = groups[0]
    total = 2.0 * ref.mean_I.sum(axis=0) * ref.count
    count = ref.count
    for g in groups[1:]:
        total += 2.0 * np.interp(ref.freq, g.freq, g.mean_I.sum(axis=0)) * g.count
        count += g.count
    return ref.freq, total / count


@njit(cache=True)
def _harmonic_scores(
    fp: np.ndarray, wp: np.ndarray, f0: np.ndarray, df: float
) -> tuple[np.ndarray, np.ndarray]:
    """Score and matched-harmonic count of every candidate f0 (compiled body of
    :func:`_harmonic_fundamental`'s vote; the same arithmetic as its former numpy
    form, one candidate at a time instead of (candidates, peaks) arrays).

    Peak k (at ``fp``, weight ``wp``) is a hit of f0 when it lies within
    ``tol = max(2 df, 1.5 % fp)`` of ``n f0``, ``n = max(rint(fp/f0), 1)``, and
    ``tol <= f0/4``; score ``2 Σ_hits wp − med · missing``, med the median weight
    of the hits, missing the harmonics up to the highest hit without one.
    """
    P = fp.size
    C = f0.size
    nmax = 1  # n = rint(fp/f0) is largest at the smallest f0
    f0_min = np.min(f0)
    for k in range(P):
        nmax = max(nmax, int(max(np.rint(fp[k] / f0_min), 1.0)) + 1)
    score = np.empty(C)
    matched = np.zeros(C, dtype=np.int64)
    present = np.zeros(nmax, dtype=np.bool_)
    ws = np.empty(P)
    tols = np.empty(P)
    for k in range(P):
        tols[k] = max(2 * df, 0.015 * fp[k])
    for c in range(C):
        gain = 0.0
        top = 0.0
        cnt = 0
        present[:] = False
        f0c = f0[c]
        q0 = 0.25 * f0c
        inv = 1.0 / f0c  # fp/f0 as fp·(1/f0): rint can differ only within an ulp of a
        # half-integer, where |fp − n f0| ≈ f0/2 > f0/4 >= tol is no match either way
        for k in range(P):
            tol = tols[k]
            if tol > q0:
                continue
            n = max(np.rint(fp[k] * inv), 1.0)
            # a match is evidence only while the tolerance is a small part of the spacing
            # (else any peak, e.g. noise on a spectral tail, lies near some high multiple
            # of a small f0)
            if abs(fp[k] - n * f0c) <= tol:
                gain += wp[k]
                top = max(top, n)
                ni = int(n)
                if not present[ni]:
                    present[ni] = True
                    matched[c] += 1
                # insertion into the sorted weights of the hits (for their median)
                t = cnt
                while t > 0 and ws[t - 1] > wp[k]:
                    ws[t] = ws[t - 1]
                    t -= 1
                ws[t] = wp[k]
                cnt += 1
        med = 0.0
        if cnt > 0:
            med = 0.5 * (ws[(cnt - 1) // 2] + ws[cnt // 2])
        # unexplained peaks cost their weight, a missing harmonic the median weight of
        # the candidate's own matched peaks (what one of its harmonics weighs: many weak
        # spurious peaks, e.g. on a steep spectral tail, must not make gaps cheap):
        # score = gain - (total - gain) - med * missing / 2, i.e. (up to a constant)
        # 2 gain - med * missing
        missing = max(top - matched[c], 0.0)
        score[c] = 2.0 * gain - med * missing
    return score, matched


@njit(cache=True)
def _rank_filter_nearest(x: np.ndarray, size: int, rank: int) -> np.ndarray:
    """``scipy.ndimage.rank_filter(x, rank, size, mode="nearest")`` of a 1-D array
    (compiled; the same values: an order statistic is one of the window's own samples).

    The window of output i is ``x[i − size//2 .. i − size//2 + size − 1]``, indices
    clamped to the ends; it is kept sorted while it slides (the outgoing sample found by
    bisection and replaced by the incoming one, moved to its place), ``O(size)`` per
    output instead of a sort.
    """
    n = x.size
    h = size // 2
    out = np.empty(n)
    if n == 0:
        return out
    buf = np.empty(size)
    for t in range(size):
        buf[t] = x[min(max(t - h, 0), n - 1)]
    buf.sort()
    out[0] = buf[rank]
    for i in range(1, n):
        old = x[min(max(i - 1 - h, 0), n - 1)]
        new = x[min(max(i - h + size - 1, 0), n - 1)]
        k = np.searchsorted(buf, old)
        while k > 0 and buf[k - 1] > new:
            buf[k] = buf[k - 1]
            k -= 1
        while k < size - 1 and buf[k + 1] < new:
            buf[k] = buf[k + 1]
            k += 1
        buf[k] = new
        out[i] = buf[rank]
    return out


@njit(cache=True)
def _find_peaks_hd(x: np.ndarray, height: float, distance: int) -> np.ndarray:
    """``scipy.signal.find_peaks(x, height=height, distance=distance)[0]`` (compiled, the
    same algorithm): local maxima (a flat top counts once, at its middle, rounded down),
    those with ``x >= height``, then, from the highest down, each kept peak removes the
    lower ones closer than ``distance`` samples (of equal heights the order may differ
    from numpy's argsort; the spectra here have none)."""
    n = x.size
    pk = np.empty(max(n // 2, 1), dtype=np.int64)
    cnt = 0
    i = 1
    while i < n - 1:
        if x[i - 1] < x[i]:
            ia = i + 1
            while ia < n - 1 and x[ia] == x[i]:
                ia += 1
            if x[ia] < x[i]:
                if x[(i + ia - 1) // 2] >= height:
                    pk[cnt] = (i + ia - 1) // 2
                    cnt += 1
                i = ia
        i += 1
    pk = pk[:cnt]
    if distance <= 1 or cnt < 2:
        return pk
    keep = np.ones(cnt, dtype=np.bool_)
    order = np.argsort(x[pk])
    for t in range(cnt - 1, -1, -1):
        j = order[t]
        if not keep[j]:
            continue
        k = j - 1
        while k >= 0 and pk[j] - pk[k] < distance:
            keep[k] = False
            k -= 1
        k = j + 1
        while k < cnt and pk[k] - pk[j] < distance:
            keep[k] = False
            k += 1
    return pk[keep]


@njit(cache=True)
def _harmonic_peaks(
    freq: np.ndarray,
    full: np.ndarray,
    ps: np.ndarray,
    lo: int,
    width: int,
    scale: float,
    thresh: float,
    distance: int,
    fp: np.ndarray,
    wp: np.ndarray,
    cnt: int,
) -> int:
    """One pass of :func:`_harmonic_fundamental`'s peak search (compiled; the same
    values as its former numpy/Python form): the peaks of ``ps`` (the spectrum from
    ordinate ``lo``) over its running 20th percentile (``width`` ordinates) divided by
    ``scale`` standing above ``thresh``, at least ``distance`` apart, each at its
    log-parabolic position on ``full`` (:func:`_peaks_near_rows`, ±½ bin), appended to
    ``fp[:cnt]`` with weight ``min(ln ratio, 8)`` unless within 3 bins of one already
    there. Returns the new count."""
    mean_bg = _rank_filter_nearest(ps, width, int(float(width) * 20 / 100.0)) / scale
    ratio = ps / mean_bg
    pk = _find_peaks_hd(ratio, thresh, distance)
    if pk.size == 0:
        return cnt
    df = freq[1] - freq[0]
    f_pk = np.empty(pk.size)
    for t in range(pk.size):
        f_pk[t] = freq[lo + pk[t]]
    _, fks = _peaks_near_rows(
        freq,
        full.reshape((1, full.size)),
        np.zeros(pk.size, dtype=np.int64),
        f_pk,
        np.full(pk.size, 0.5 * df),
    )
    tol = 3 * df
    for t in range(pk.size):
        fk = fks[t]
        new = True
        for q in range(cnt):
            if not abs(fk - fp[q]) > tol:
                new = False
                break
        if new:
            fp[cnt] = fk
            wp[cnt] = min(math.log(ratio[pk[t]]), 8.0)
            cnt += 1
    return cnt


def _harmonic_fundamental(
    freq: np.ndarray, psd: np.ndarray, f_max: float, n_windows: int, f_min: float = 0.3
) -> float | None:
    """f0 of the strongest near-harmonic series in the spectrum.

    Peaks of the spectrum standing above its running 20th percentile (3 Hz wide) by
    more than the 1e-4 upper quantile of an average of ``n_windows``
    exponential ordinates vote, with weight ln(peak/background) (capped at 8),
    for every candidate f0 of which they lie within ±max(2 bins, 1.5 %) of a
    multiple (while that tolerance is at most f0/4: beyond it a match says
    nothing about f0); a peak that is not a multiple costs its weight, and each
    harmonic below the highest matched peak that has no peak costs the
    median weight of the peaks the candidate matched (not of all peaks: many
    weak spurious peaks, e.g. on the steep tail above the last mode of a
    long average, made gaps cheap and f0/2 won by matching them). This rules
    out sub-harmonics (f0/2 matches the same
    peaks but misses every other harmonic) and the octave above (2 f0 leaves
    the odd harmonics unexplained). f0 is then refined by least squares
    ``f_n = n f0`` over the matched peaks (sub-bin positions).
    """
    df = freq[1] - freq[0]
    M = max(1, n_windows)
    lo = max(1, math.ceil(0.9 * f_min / df))
    hi = math.floor(f_max / df)
    if hi - lo < 8:
        return None
    p = psd[lo : hi + 1]
    # background: the 20th percentile over 3 Hz (broad, heavily damped peaks do not
    # lift it), scaled to a mean by the same quantile of an average of M exponentials.
    # Peaks are sought on the spectrum and on its 7-bin moving average (which finds
    # broad peaks of heavily damped modes that one noisy periodogram hides).
    width = max(5, round(3.0 / df) | 1)
    fp_a, wp_a = np.empty(p.size + 2), np.empty(p.size + 2)  # at most p.size/2 per pass
    cnt = 0
    for smooth in (1, 7):
        ps = uniform_filter1d(p, smooth, mode="nearest") if smooth > 1 else p
        Ms = M * smooth
        # quantiles of the mean of Ms exponentials, Gamma(Ms, 1/Ms) (scipy.special: the
        # scipy.stats wrappers cost ~0.2 ms per call)
        full = psd if smooth == 1 else np.concatenate([psd[:lo], ps, psd[hi + 1 :]])
        cnt = _harmonic_peaks(
            freq, full, ps, lo, width, float(gammaincinv(Ms, 0.2) * (1.0 / Ms)),
            float(gammainccinv(Ms, 1e-3) * (1.0 / Ms)), max(1, int(0.6 * f_min / df)),
            fp_a, wp_a, cnt,
        )  # fmt: skip
    if cnt < 2:
        return None
    fp, wp = fp_a[:cnt].copy(), wp_a[:cnt].copy()
    f0 = np.arange(max(f_min, 2 * df), 0.5 * f_max, 0.25 * df)
    score, matched = _harmonic_scores(fp, wp, f0, float(df))
    i = int(np.argmax(score))
    if not score[i] > 0 or matched[i] < 2:
        return None
    n = np.maximum(np.rint(fp / f0[i]), 1.0)
    tol = np.maximum(2 * df, 0.015 * fp)
    h = (np.abs(fp - n * f0[i]) <= tol) & (tol <= 0.25 * f0[i])
    nn, ff, ww = n[h], fp[h], wp[h]
    return float(np.sum(ww * nn * ff) / np.sum(ww * nn * nn))


PRIOR_SCALE_RANGE = 0.1
"""How far (±, relative) the measured series may sit from the prior's."""

PRIOR_SCALE_MIN = 0.01
"""A series found closer than this to the prior is searched at the prior itself (the
±2 % search around each prior frequency covers it)."""


PRIOR_SCALE_MIN_PEAK = 1.0
"""Mean log height (natural log) of the spectrum over its 1-Hz running median at the
scaled prior frequencies below which the scale is not trusted (1 is kept): peaks as
wide as the median's window (ζ of several per cent) do not stand above it, and the
best factor is then noise (at ζ = 7.8 % it moved the series by up to ±8 %; measured
mean heights: 2.6-3.8 at ζ ≤ 0.5 %, 1.2-1.8 at 2 %, 0.4-1.1 at 7.8 %, 10 seeds)."""


def prior_scale(freq: np.ndarray, psd: np.ndarray, prior_hz: np.ndarray) -> float:
    """Common factor by which the measured series sits off the prior frequencies.

    A prior (the model's frequencies) fixes the *shape* of the series; its scale
    moves with the tension (a daily ±8 °C swing moves every mode by ∓1-2 %, a
    calibration error by more), which can put a mode outside the ±2 % search
    around its prior and let the fit take a neighbour. The factor ``s``
    (within ±:data:`PRIOR_SCALE_RANGE`) maximises ``Σ_n ℓ(s f_n)``, with ``ℓ``
    the log spectrum over its 1-Hz running median (3-bin maximum, so sub-bin
    positions count), on a grid that moves the highest prior mode by a quarter
    bin; 1 when the best factor is within :data:`PRIOR_SCALE_MIN` of 1, or when
    the peaks at the best factor stand on average less than
    :data:`PRIOR_SCALE_MIN_PEAK` above the running median (broad, overlapping peaks:
    the score does not locate the series).
    """
    prior_hz = np.asarray(prior_hz, dtype=float)
    if prior_hz.size < 2 or freq.size < 8:
        return 1.0
    df = float(freq[1] - freq[0])
    logp = np.log(np.maximum(psd, 1e-300))
    size = max(3, round(1.0 / df) | 1)
    # the running median (scipy.ndimage.median_filter, mode "nearest"): the compiled rank filter
    rel = maximum_filter1d(logp - _rank_filter_nearest(logp, size, size // 2), 3)
    step = 0.25 * df / float(prior_hz.max())
    s = 1.0 + np.arange(-PRIOR_SCALE_RANGE, PRIOR_SCALE_RANGE + step / 2, step)
    score = np.interp(s[:, None] * prior_hz[None, :], freq, rel).sum(axis=1)
    i_best = int(np.argmax(score))
    best = float(s[i_best])
    if score[i_best] / prior_hz.size < PRIOR_SCALE_MIN_PEAK:
        return 1.0
    return best if abs(best - 1.0) > PRIOR_SCALE_MIN else 1.0


def _median(v: np.ndarray) -> float:
    """``np.median`` of a 1-D array without NaN (the same value: the middle element, or
    the mean of the two middle ones; a sort instead of numpy's partition and checks,
    which cost ~30 µs per call)."""
    s = np.sort(v)
    k = s.size // 2
    return float(s[k]) if s.size % 2 else float((s[k - 1] + s[k]) / 2)


@njit(cache=True)
def _masked_median(y: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Median of each row of y (c, J) over its ordinates with m > 0 (NaN for none;
    compiled: the middle of the sorted unmasked ordinates, or the mean of the two
    middle ones, ``0.5 (a + b)``)."""
    c, J = y.shape
    out = np.full(c, np.nan)
    v = np.empty(J)
    for i in range(c):
        cnt = 0
        for j in range(J):
            if m[i, j] > 0:
                v[cnt] = y[i, j]
                cnt += 1
        if cnt == 0:
            continue
        s = np.sort(v[:cnt])
        out[i] = 0.5 * (s[(cnt - 1) // 2] + s[cnt // 2])
    return out


@njit(cache=True)
def _peaks_near_rows(
    freq: np.ndarray, p: np.ndarray, rows: np.ndarray, f: np.ndarray, tol: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Compiled body of :func:`_peaks_near`, candidate i on the row ``rows[i]`` of p."""
    df = freq[1] - freq[0]
    nf = freq.size
    c = f.size
    k_out = np.empty(c, dtype=np.int64)
    f_out = np.empty(c)
    for i in range(c):
        r = rows[i]
        lo = max(1, int(np.floor((f[i] - tol[i]) / df)))
        hi = min(nf - 2, int(np.ceil((f[i] + tol[i]) / df)))
        if hi < lo:
            k_out[i] = -1
            f_out[i] = f[i]
            continue
        k = lo
        for j in range(lo + 1, hi + 1):
            if p[r, j] > p[r, k]:
                k = j
        kc = min(max(k, 1), nf - 2)
        y0 = np.log(max(p[r, kc - 1], 1e-300))
        y1 = np.log(max(p[r, kc], 1e-300))
        y2 = np.log(max(p[r, kc + 1], 1e-300))
        den = y0 - 2 * y1 + y2
        d = 0.5 * (y0 - y2) / den if den < 0 else 0.0
        k_out[i] = k
        f_out[i] = freq[kc] + min(max(d, -0.5), 0.5) * df
    return k_out, f_out


def _peaks_near(
    freq: np.ndarray, p: np.ndarray, f: np.ndarray, tol: np.ndarray, rows: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Index of the largest ordinate of each row of p (c, nf) within ±tol of f (c,),
    and its log-parabolic sub-bin position: (k, f_peak); with ``rows`` (c,), candidate
    i searches the row ``p[rows[i]]`` instead (p then (R, nf)).

    k is −1 (and f_peak f) where the window ±tol holds no ordinate (compiled:
    :func:`_peaks_near_rows`).
    """
    f = np.ascontiguousarray(f, dtype=float)
    if rows is None:
        rows = np.arange(f.size)
    return _peaks_near_rows(
        np.ascontiguousarray(freq, dtype=float),
        np.ascontiguousarray(p, dtype=float),
        np.ascontiguousarray(rows, dtype=np.int64),
        f,
        np.ascontiguousarray(np.broadcast_to(tol, f.shape), dtype=float),
    )


# ---------------------------------------------------------------------------
# the batched debiased-Whittle fit


@dataclass
class _Bands:
    """Band ordinates of every (candidate, group): padded arrays with a mask."""

    f: list[np.ndarray]  # per group (c, J) frequencies
    y: list[np.ndarray]  # per group (c, J) mean periodogram
    m: list[np.ndarray]  # per group (c, J) mask (1 inside)
    x: list[np.ndarray]  # per group (c, J) normalised offset for the background slope
    ph: list[np.ndarray]  # per group (c, J) exp(i 2π f_j Δt)
    Y: list[
        np.ndarray | None
    ]  # per group (c, J, r): Y Yᴴ = mean of Xh Xhᴴ, Hann DFTs (None: Whittle)
    ph_e: list[np.ndarray | None]  # per group (c, J+2) exp(iω) of the band extended by one bin
    x_e: list[np.ndarray | None]  # per group (c, J+2) background offsets of the extended band
    count: list[int]
    n: list[int]


@njit(cache=True, inline="always")
def _recip(d: complex) -> complex:
    """``1/d`` as ``conj(d)/|d|²`` with one real division (half the time of numba's
    complex division, which guards against overflow that cannot occur here)."""
    q = 1.0 / (d.real * d.real + d.imag * d.imag)
    return complex(d.real * q, -d.imag * q)


@njit(cache=True, inline="always")
def _cdiv(z: complex, d: float) -> complex:
    """``z / d`` for a real ``d`` ≠ 0, part by part: what numba's complex division gives
    for a real divisor (its ``(a + b·0)/d``, ``(b − a·0)/d``: the same numbers for finite
    z), without that division's zero-divisor exception, whose raise path keeps the
    compiled callers' reference counts of their array arguments from being pruned."""
    return complex(z.real / d, z.imag / d)


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy", inline="always")
def _pole_terms(
    wr: float, wi: float, c1r: float, c1i: float, c2r: float, c2i: float
) -> tuple[float, float, float, float]:
    """One pole ``w`` (real and imaginary parts) of the kernel's closed form in real
    arithmetic: ``a (1 − c1 r)`` and ``a r (c2m − 2 c1 a)`` with ``r = 1/(1 − w)``,
    ``a = w r`` (:func:`_kernel_terms`; ``r`` as :func:`_recip`). Scalars only, so that
    the ordinate loops it is inlined into vectorise (:func:`_whittle_at`)."""
    dr = 1.0 - wr
    q = 1.0 / (dr * dr + wi * wi)
    rr = dr * q
    ri = wi * q
    ar = wr * rr - wi * ri
    ai = wr * ri + wi * rr
    tr = 1.0 - (c1r * rr - c1i * ri)
    ti = -(c1r * ri + c1i * rr)
    ur = c2r - 2.0 * (c1r * ar - c1i * ai)
    ui = c2i - 2.0 * (c1r * ai + c1i * ar)
    br = ar * rr - ai * ri
    bi = ar * ri + ai * rr
    return ar * tr - ai * ti, ar * ti + ai * tr, br * ur - bi * ui, br * ui + bi * ur


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy", inline="always")
def _pole_sum(wr: float, wi: float, c1r: float, c1i: float) -> tuple[float, float]:
    """The first two numbers of :func:`_pole_terms` alone, ``a (1 − c1 r)`` (the NLL's)."""
    dr = 1.0 - wr
    q = 1.0 / (dr * dr + wi * wi)
    rr = dr * q
    ri = wi * q
    ar = wr * rr - wi * ri
    ai = wr * ri + wi * rr
    tr = 1.0 - (c1r * rr - c1i * ri)
    ti = -(c1r * ri + c1i * rr)
    return ar * tr - ai * ti, ar * ti + ai * tr


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def _kernel_terms_into(
    ph: np.ndarray,
    rows: np.ndarray,
    f: np.ndarray,
    zeta: np.ndarray,
    n: int,
    dt: float,
    derivs: bool,
    K: np.ndarray,
    dKf: np.ndarray,
    dKu: np.ndarray,
) -> None:
    """Compiled body of :func:`_kernel` (:func:`_kernel_terms`): K, ∂K/∂f, ∂K/∂ log ζ
    (c, J) ((0, 0) without derivs).

    Per mode ``Σ_{k=1}^{N−1} (1 − k/N) w^k = a (1 − c1 r)`` with ``r = 1/(1 − w)``,
    ``a = w r``, ``c1 = (1 − w^N)/N``, and ``w d/dw`` of it ``= a r (1 − c2 − 2 c1 a)``,
    ``c2 = (1 − (N+1) w^N)/N`` (``w^N = z^N`` on the grid), over the two poles
    ``w = z ph`` and ``z conj(ph)``; the ordinate loop in real arithmetic
    (:func:`_pole_terms` / :func:`_pole_sum`: scalars only, one branch-free loop per mode
    that LLVM vectorises). Every kernel user: the Fisher scoring's expectations, the ζ
    grid's half-power widths and the joint fit (:func:`_joint_nll`, :func:`_joint_lm`).

    Row ``i`` of the results (written into K, dKf, dKu: at least (c, J), dKf and dKu
    unused without derivs) is the candidate ``(f[i], zeta[i])`` on the ordinates
    ``ph[rows[i]]`` (:func:`_kernel_terms`: ``rows`` all of ph's; the joint fit: its
    moving modes, without copying their rows of ph, into its buffers)."""
    c = rows.size
    J = ph.shape[1]
    for i in range(c):
        r = rows[i]
        w0 = 2.0 * np.pi * f[i]
        zi = zeta[i]
        sq = np.sqrt(1.0 - zi * zi)
        lam = w0 * (-zi + 1j * sq)
        z = np.exp(lam * dt)
        zN = np.exp(lam * (dt * n))
        alpha, dalpha_dz = _modal_weight_c(zi)
        c1 = _cdiv(1.0 - zN, float(n))
        c2m = 1.0 - _cdiv(1.0 - (n + 1) * zN, float(n))
        white = 4.0 * zi / w0
        zr, zim = z.real, z.imag
        c1r, c1i = c1.real, c1.imag
        ar_, ai_ = dt * alpha.real, dt * alpha.imag
        if derivs:
            c2r, c2i = c2m.real, c2m.imag
            # dt² α dλ/df, dt² α dλ/du (dλ/df = λ/f, dλ/du = ζ w0 (−1 − iζ/√(1−ζ²)))
            ef = dt * dt * alpha * _cdiv(lam, f[i])
            eu = dt * dt * alpha * (w0 * (-1.0 - 1j * zi / sq)) * zi
            du = dt * dalpha_dz * zi
            efr, efi, eur, eui, dur, dui = ef.real, ef.imag, eu.real, eu.imag, du.real, du.imag
            wf = white / f[i]
            for j in range(J):
                pr = ph[r, j].real
                pi_ = ph[r, j].imag
                s1r, s1i, d1r, d1i = _pole_terms(
                    zr * pr - zim * pi_, zr * pi_ + zim * pr, c1r, c1i, c2r, c2i
                )
                s2r, s2i, d2r, d2i = _pole_terms(
                    zr * pr + zim * pi_, zim * pr - zr * pi_, c1r, c1i, c2r, c2i
                )
                sr = 1.0 + s1r + s2r
                si = s1i + s2i
                tr = d1r + d2r
                ti = d1i + d2i
                K[i, j] = ar_ * sr - ai_ * si + white
                dKf[i, j] = efr * tr - efi * ti - wf
                dKu[i, j] = dur * sr - dui * si + eur * tr - eui * ti + white
        else:
            for j in range(J):
                pr = ph[r, j].real
                pi_ = ph[r, j].imag
                s1r, s1i = _pole_sum(zr * pr - zim * pi_, zr * pi_ + zim * pr, c1r, c1i)
                s2r, s2i = _pole_sum(zr * pr + zim * pi_, zim * pr - zr * pi_, c1r, c1i)
                K[i, j] = ar_ * (1.0 + s1r + s2r) - ai_ * (s1i + s2i) + white


@njit(cache=True)
def _kernel_terms_rows(
    ph: np.ndarray,
    rows: np.ndarray,
    f: np.ndarray,
    zeta: np.ndarray,
    n: int,
    dt: float,
    derivs: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_kernel_terms_into` into new arrays (c, J) ((0, 0) without derivs)."""
    c = rows.size
    J = ph.shape[1]
    K = np.empty((c, J))
    dKf = np.empty((c, J) if derivs else (0, 0))
    dKu = np.empty((c, J) if derivs else (0, 0))
    _kernel_terms_into(ph, rows, f, zeta, n, dt, derivs, K, dKf, dKu)
    return K, dKf, dKu


@njit(cache=True)
def _kernel_terms(
    ph: np.ndarray, f: np.ndarray, zeta: np.ndarray, n: int, dt: float, derivs: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """K, ∂K/∂f, ∂K/∂ log ζ (c, J) of the candidates ``(f, zeta)`` (c,) on the ordinates
    ``ph`` (c, J) ((0, 0) without derivs): :func:`_kernel_terms_rows` on every row."""
    return _kernel_terms_rows(ph, np.arange(ph.shape[0]), f, zeta, n, dt, derivs)


def _kernel(
    ph: np.ndarray, f: np.ndarray, zeta: np.ndarray, n: int, dt: float, derivs: bool
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """:func:`expected_periodogram` on Fourier-grid ordinates, with analytic derivatives.

    ``ph = exp(i 2π f_j Δt)`` (c, J) for grid frequencies ``f_j = j/(NΔt)``, so
    that ``ph^N = 1`` and ``w^N = z^N`` per candidate. Returns ``K`` (c, J)
    and, when ``derivs``, ``∂K/∂f`` and ``∂K/∂ log ζ`` from the closed forms
    of ``Σ k w^k`` and ``Σ k² w^k`` (:func:`_kernel_terms`, compiled: one loop
    per ordinate instead of ~20 numpy passes over the (c, J) arrays).
    """
    K, dKf, dKu = _kernel_terms(
        np.ascontiguousarray(ph, dtype=complex),
        np.ascontiguousarray(f, dtype=float),
        np.ascontiguousarray(zeta, dtype=float),
        int(n),
        float(dt),
        bool(derivs),
    )
    return (K, dKf, dKu) if derivs else (K, None, None)


@njit(cache=True, fastmath=_FASTMATH)
def _expectation(
    th: np.ndarray, ph: np.ndarray, x: np.ndarray, n: int, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Expectation E (c, J) and its derivatives dE (c, 5, J) for parameters th (c, 5).

    th = [f, log ζ, log A, b0, b1]; ``E = A K + exp(b0 + b1 x)`` (compiled).
    """
    c, J = ph.shape
    K, dKf, dKu = _kernel_terms(ph, th[:, 0].copy(), np.exp(th[:, 1]), n, dt, True)
    E = np.empty((c, J))
    dE = np.empty((c, 5, J))
    for i in range(c):
        A = np.exp(th[i, 2])
        for j in range(J):
            bg = np.exp(th[i, 3] + th[i, 4] * x[i, j])
            E[i, j] = A * K[i, j] + bg
            dE[i, 0, j] = A * dKf[i, j]
            dE[i, 1, j] = A * dKu[i, j]
            dE[i, 2, j] = A * K[i, j]
            dE[i, 3, j] = bg
            dE[i, 4, j] = bg * x[i, j]
    return E, dE


def _model(th: np.ndarray, bands: _Bands, gi: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_expectation` of group ``gi``'s band."""
    return _expectation(
        np.ascontiguousarray(th, dtype=float),
        np.ascontiguousarray(bands.ph[gi], dtype=complex),
        np.ascontiguousarray(bands.x[gi], dtype=float),
        int(bands.n[gi]),
        float(dt),
    )


@njit(cache=True, fastmath=_FASTMATH)
def _whittle_terms(
    th: np.ndarray, ph: np.ndarray, x: np.ndarray, y: np.ndarray, m: np.ndarray, n: int, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One group's Whittle ``Σ m (log E + y/E)`` (c,), gradient (c, 5), information (c, 5, 5).

    Gradient ``Σ m (1/E − y/E²) ∂E``, expected information ``Σ m ∂E ∂Eᵀ / E²``
    (compiled; E and ∂E as :func:`_expectation` forms them, ordinate by ordinate).
    """
    c, J = ph.shape
    K, dKf, dKu = _kernel_terms(ph, th[:, 0].copy(), np.exp(th[:, 1]), n, dt, True)
    nll = np.zeros(c)
    g = np.zeros((c, 5))
    F = np.zeros((c, 5, 5))
    d = np.empty(5)
    for i in range(c):
        A = np.exp(th[i, 2])
        for j in range(J):
            # E and ∂E as in _expectation, per ordinate (no (c, 5, J) array)
            bg = np.exp(th[i, 3] + th[i, 4] * x[i, j])
            d[0] = A * dKf[i, j]
            d[1] = A * dKu[i, j]
            d[2] = A * K[i, j]
            d[3] = bg
            d[4] = bg * x[i, j]
            e = max(A * K[i, j] + bg, 1e-300)
            mj = m[i, j]
            nll[i] += mj * (np.log(e) + y[i, j] / e)
            r = mj * (1.0 / e - y[i, j] / (e * e))
            w = mj / (e * e)
            for p in range(5):
                g[i, p] += d[p] * r
                wp = w * d[p]
                for q in range(p, 5):
                    F[i, p, q] += wp * d[q]
        for p in range(5):
            for q in range(p + 1, 5):
                F[i, q, p] = F[i, p, q]
    return nll, g, F


@njit(cache=True)
def _band_cov_half(
    ph: np.ndarray, f: float, zeta: float, n: int, dt: float
) -> tuple[np.ndarray, ...]:
    """:func:`_band_cov_half_into` with its own arrays: (U, δ, dU, dδ, cf)."""
    J = ph.shape[0]
    U = np.empty((J, 4), dtype=np.complex128)
    delta = np.empty(J)
    dU = np.empty((2, J, 4), dtype=np.complex128)
    ddelta = np.empty((2, J))
    cf = np.empty(3, dtype=np.complex128)
    _band_cov_half_into(ph, f, zeta, n, dt, U, delta, dU, ddelta, cf)
    return U, delta, dU, ddelta, cf


@njit(cache=True)
def _band_cov_half_into(
    ph: np.ndarray,
    f: float,
    zeta: float,
    n: int,
    dt: float,
    U: np.ndarray,
    delta: np.ndarray,
    dU: np.ndarray,
    ddelta: np.ndarray,
    cf: np.ndarray,
) -> None:
    """The U side of :func:`_band_cov_factors`: U (J, 4), δ (J,), dU (2, J, 4), dδ (2, J)
    and ``cf = (c, ∂_f c, ∂_{log ζ} c)`` (3,), ``c = −β(1 − q^N) q``, from which the W
    side follows: ``W = conj(U) E`` with E anti-diagonal, ``W[:, k] = e_k conj(U[:, 3−k])``,
    ``e = (c, c, c̄, c̄)`` (``U = [r1, p r2, r̄2, p r̄1]``, ``W = [c p̄ r1, c r2, c̄ p̄ r̄2,
    c̄ r̄1]``, p = e^{iω_j}), and ``∂W = conj(∂U) E + conj(U) ∂E``. So the diagonal of
    ``U Wᵀ`` is ``2 Re(c (p̄ r1² + p r2²))`` and δ needs no W. Written to the
    caller's arrays (no allocation)."""
    J = ph.shape[0]
    w0 = 2.0 * np.pi * f
    sq = np.sqrt(1.0 - zeta * zeta)
    lam = w0 * (-zeta + 1j * sq)
    z = np.exp(lam * dt)
    zN = np.exp(lam * (dt * n))
    alpha, dalpha_dz = _modal_weight_c(zeta)
    beta = 0.5 * alpha
    one_qN = 1.0 - zN
    coef = -beta * one_qN * z
    # ∂λ and ∂β by f and by log ζ
    dlam = (lam / f, zeta * w0 * (-1.0 - 1j * zeta / sq))
    db = (0.0 + 0.0j, 0.5 * dalpha_dz * zeta)
    white = 4.0 * zeta / w0 * n / dt  # the white part, diagonal (:func:`expected_periodogram`)
    dwhite = (-white / f, white)
    cf[0] = coef
    for k in range(2):
        e = dt * dlam[k]  # ∂q / q
        d_one = -n * zN * e
        cf[1 + k] = -(db[k] * one_qN * z + beta * d_one * z + beta * one_qN * z * e)
    for j in range(J):
        p = ph[j]
        em = np.conj(p)
        w1, w2 = z * em, z * p
        r1, r2 = _recip(1.0 - w1), _recip(1.0 - w2)
        cr1, cr2 = np.conj(r1), np.conj(r2)
        U[j, 0], U[j, 1], U[j, 2], U[j, 3] = r1, p * r2, cr2, p * cr1
        # Σ_{k=1}^{N−1} (1 − k/N) w^k = w r (1 − (1 − q^N) r / N), r = 1/(1 − w), w^N = q^N
        a1, a2 = w1 * r1, w2 * r2
        t1, t2 = 1.0 - one_qN * r1 / n, 1.0 - one_qN * r2 / n
        s12 = 1.0 + a1 * t1 + a2 * t2
        lk = em * r1 * r1 + p * r2 * r2  # U0 conj(U3) + U1 conj(U2)
        delta[j] = 2.0 * (beta * n * s12).real + white - 2.0 * (coef * lk).real
        for k in range(2):
            e = dt * dlam[k]  # ∂q / q
            dr1, dr2 = r1 * a1 * e, r2 * a2 * e  # ∂r = r² w ∂q/q
            d_one = -n * zN * e
            cdr1, cdr2 = np.conj(dr1), np.conj(dr2)
            dU[k, j, 0], dU[k, j, 1], dU[k, j, 2], dU[k, j, 3] = dr1, p * dr2, cdr2, p * cdr1
            ds1 = dr1 * t1 - a1 * (d_one * r1 + one_qN * dr1) / n
            ds2 = dr2 * t2 - a2 * (d_one * r2 + one_qN * dr2) / n
            ddiag = 2.0 * (db[k] * n * s12 + beta * n * (ds1 + ds2)).real
            dlk = 2.0 * (em * r1 * dr1 + p * r2 * dr2)
            ddelta[k, j] = ddiag + dwhite[k] - 2.0 * (cf[1 + k] * lk + coef * dlk).real


@njit(cache=True, inline="always")
def _flip_coefs(cf: np.ndarray, scale: float, ee: np.ndarray, de: np.ndarray) -> None:
    """``ee = scale (c, c, c̄, c̄)`` (4,) and ``de[k] = scale ∂_k(c, c, c̄, c̄)`` (2, 4), the
    anti-diagonal E of :func:`_band_cov_half` and its f and log-ζ derivatives."""
    for a in range(4):
        ee[a] = scale * (cf[0] if a < 2 else np.conj(cf[0]))
        for k in range(2):
            de[k, a] = scale * (cf[1 + k] if a < 2 else np.conj(cf[1 + k]))


@njit(cache=True, inline="always")
def _flip_conj(X: np.ndarray, ee: np.ndarray, de: np.ndarray, out: np.ndarray) -> None:
    """The W side from the U side (:func:`_band_cov_half`): for the first 12 columns of
    X = [M, ∂_f M, ∂_ζ M] (rows, 4 each) of a factor M of U (or of a real linear map of
    U), ``out = [conj(M) E, conj(∂_f M) E + conj(M) ∂_f E, conj(∂_ζ M) E + conj(M) ∂_ζ E]``
    with ``(M E)[:, a] = ee_a M[:, 3−a]``, ``ee`` (4,), ``de`` (2, 4) (any common scale
    folded in)."""
    for j in range(X.shape[0]):
        for a in range(4):
            xa = np.conj(X[j, 3 - a])
            out[j, a] = ee[a] * xa
            out[j, 4 + a] = ee[a] * np.conj(X[j, 7 - a]) + de[0, a] * xa
            out[j, 8 + a] = ee[a] * np.conj(X[j, 11 - a]) + de[1, a] * xa


@njit(cache=True)
def _band_cov_factors(
    ph: np.ndarray, f: float, zeta: float, n: int, dt: float
) -> tuple[np.ndarray, ...]:
    """Rank-4-plus-diagonal form of :func:`band_covariance` (before the Δt/N factor), one mode.

    Off the diagonal each geometric component (q = z, β = α/2 and their
    conjugates; ``r_j = 1 − q e^{−iω_j}``, ``s_j = 1 − q e^{iω_j}``) of
    ``C_jk = (H_j − H_k)/(1 − e^{−i(ω_j−ω_k)})`` is a product:
    ``−β(1−q^N) q e^{−iω_k}/(r_j r_k)`` and ``−β(1−q^N) q e^{iω_j}/(s_j s_k)``,
    because ``(e^{∓iω_j} − e^{∓iω_k})/(1 − e^{−i(ω_j−ω_k)})`` is ``−e^{−iω_k}``
    resp. ``e^{iω_j}``. So ``C = U Wᵀ + diag(δ)`` with U, W (J, 4) and δ (J,)
    the diagonal (:func:`expected_periodogram`) minus that of ``U Wᵀ``: a
    finite record of an SDOF process leaks coherently (low rank), the rest is
    diagonal. Also their derivatives by f and by log ζ, (2, J, 4), (2, J, 4),
    (2, J), analytic: through ``∂q = q Δt ∂λ``, ``∂q^N = N q^N Δt ∂λ``,
    ``∂r = r² w Δt ∂λ`` and ``∂β``. The conjugate component (q = z̄, β = ᾱ/2)
    has r₁' = conj(r₂), r₂' = conj(r₁) and contributes the conjugate diagonal.
    Compiled (numba): one candidate's factors are ~40 scalar operations per
    ordinate, below numpy's per-call overhead. The W side is U's conjugate
    flipped (:func:`_band_cov_half`, :func:`_flip_conj`);
    :func:`_exact_lowrank` uses the U side alone.
    """
    U, delta, dU, ddelta, cf = _band_cov_half(ph, f, zeta, n, dt)
    J = U.shape[0]
    ee = np.empty(4, dtype=np.complex128)
    de = np.empty((2, 4), dtype=np.complex128)
    _flip_coefs(cf, 1.0, ee, de)
    X = np.empty((J, 12), dtype=np.complex128)
    X[:, :4] = U
    X[:, 4:8] = dU[0]
    X[:, 8:] = dU[1]
    Y = np.empty((J, 12), dtype=np.complex128)
    _flip_conj(X, ee, de, Y)
    W = Y[:, :4].copy()
    dW = np.empty((2, J, 4), dtype=np.complex128)
    dW[0] = Y[:, 4:8]
    dW[1] = Y[:, 8:]
    return U, W, delta, dU, dW, ddelta


def band_covariance(
    ph: np.ndarray, f: np.ndarray, zeta: np.ndarray, n: int, dt: float
) -> np.ndarray:
    """Exact covariance of the band's DFT coefficients of one mode's acceleration.

    ``C_jk = (Δt/N) E[X_j X_k*]``, ``X_j = Σ_t x_t e^{−iω_j t}``, for Fourier-grid
    ordinates ``ph = exp(iω_j)`` (c, J); the diagonal is
    :func:`expected_periodogram`, whose white part is diagonal only. With
    ``R(d) = Re(α z^d)``, each geometric
    component gives ``C_jk ∝ [G(q e^{−iω_j}) − G(q e^{−iω_k}) + G(q e^{iω_k}) −
    G(q e^{iω_j})] / (1 − e^{−i(ω_j−ω_k)})`` off the diagonal, ``G(w) = (1 −
    q^N)/(1 − w)``, which is of rank 4 (:func:`_band_cov_factors`). Returns
    (c, J, J), Hermitian.
    """
    c, J = ph.shape
    C = np.empty((c, J, J), dtype=complex)
    ii = np.arange(J)
    for i in range(c):
        U, W, delta, _, _, _ = _band_cov_factors(
            np.ascontiguousarray(ph[i]), float(f[i]), float(zeta[i]), int(n), float(dt)
        )
        C[i] = U @ W.T
        C[i, ii, ii] += delta
    return C * (dt / n)


@njit(cache=True)
def _hann_rows_into(A: np.ndarray, m: np.ndarray, s: float, out: np.ndarray) -> None:
    """``out = s diag(m) T A`` (J+2, K) -> (J, K) in place, T the Hann map
    ``Xh_j = X_j/2 − (X_{j−1} + X_{j+1})/4`` of DFT ordinates."""
    J = A.shape[0] - 2
    for j in range(J):
        for k in range(A.shape[1]):
            out[j, k] = (0.5 * A[j + 1, k] - 0.25 * (A[j, k] + A[j + 2, k])) * (m[j] * s)


@njit(cache=True)
def _hann_rows(A: np.ndarray, m: np.ndarray, s: float) -> np.ndarray:
    """``s diag(m) T A`` (J+2, K) -> (J, K) (:func:`_hann_rows_into`, allocated)."""
    out = np.empty((A.shape[0] - 2, A.shape[1]), dtype=A.dtype)
    _hann_rows_into(A, m, s, out)
    return out


@njit(cache=True)
def _add_penta(out: np.ndarray, d: np.ndarray, m: np.ndarray) -> None:
    """``out += diag(m) T diag(d) Tᵀ diag(m)`` in place, (J, J), for the Hann map T, d (J+2,).

    T has the three diagonals (−1/4, 1/2, −1/4), so the product is pentadiagonal
    and symmetric: ``d_j/16 + d_{j+1}/4 + d_{j+2}/16`` on the diagonal,
    ``−(d_{j+1} + d_{j+2})/8`` next to it and ``d_{j+2}/16`` two off.
    """
    J = d.shape[0] - 2
    for j in range(J):
        out[j, j] += ((d[j] + d[j + 2]) / 16.0 + d[j + 1] / 4.0) * m[j]
        if j + 1 < J:
            one = -(d[j + 1] + d[j + 2]) / 8.0 * (m[j] * m[j + 1])
            out[j, j + 1] += one
            out[j + 1, j] += one
        if j + 2 < J:
            two = d[j + 2] / 16.0 * (m[j] * m[j + 2])
            out[j, j + 2] += two
            out[j + 2, j] += two


@njit(cache=True)
def _re_tr_prod(A: np.ndarray, B: np.ndarray) -> float:
    """``Re tr(A B)`` of two (J, J) matrices without forming the product."""
    s = 0.0
    J = A.shape[0]
    for j in range(J):
        for k in range(J):
            s += (A[j, k] * B[k, j]).real
    return s


@njit(cache=True, fastmath=_FASTMATH)
def _chol_inverse_into(C: np.ndarray, L: np.ndarray, Li: np.ndarray, Ci: np.ndarray) -> float:
    """``log det C`` and ``C⁻¹`` of a Hermitian positive definite (J, J) matrix by its
    Cholesky factor ``C = L Lᴴ``: ``C⁻¹ = L⁻ᴴ L⁻¹`` (compiled loops: at J ≈ 20 a third
    of LAPACK's LU inverse's time; every inner loop runs along rows — L⁻¹ by row
    updates, C⁻¹ by rank-one row updates — so that the sums vectorise). NaN where C is
    not positive definite. ``C⁻¹`` is written to ``Ci``; ``L``, ``Li`` (J, J) are work
    arrays (the caller's, reused: no allocation here); returns ``log det C``."""
    J = C.shape[0]
    logdet = 0.0
    for j in range(J):
        d = C[j, j].real
        for k in range(j):
            d -= L[j, k].real ** 2 + L[j, k].imag ** 2
        d = np.sqrt(d) if d > 0 else np.nan
        L[j, j] = d
        logdet += 2.0 * np.log(d)
        inv_d = 1.0 / d
        for i in range(j + 1, J):
            v = C[i, j]
            for k in range(j):
                v -= L[i, k] * np.conj(L[j, k])
            L[i, j] = v * inv_d
    for i in range(J):  # L⁻¹, lower triangular, row by row
        for q in range(i):
            Li[i, q] = 0.0
        inv_d = 1.0 / L[i, i].real
        Li[i, i] = inv_d
        for k in range(i):
            t = -L[i, k] * inv_d
            for q in range(k + 1):
                Li[i, q] += t * Li[k, q]
    for a in range(J):  # Σ_k conj(row k of L⁻¹)ᵀ (row k of L⁻¹)
        for b in range(a, J):
            Ci[a, b] = 0.0
    for k in range(J):
        for a in range(k + 1):
            c = np.conj(Li[k, a])
            for b in range(a, k + 1):
                Ci[a, b] += c * Li[k, b]
    for a in range(J):
        for b in range(a + 1, J):
            Ci[b, a] = np.conj(Ci[a, b])
    return logdet


@njit(cache=True)
def _chol_inverse(C: np.ndarray) -> tuple[float, np.ndarray]:
    """``log det C`` and ``C⁻¹`` (:func:`_chol_inverse_into`, with its own arrays)."""
    J = C.shape[0]
    L = np.zeros((J, J), dtype=np.complex128)
    Li = np.zeros((J, J), dtype=np.complex128)
    Ci = np.zeros((J, J), dtype=np.complex128)
    logdet = _chol_inverse_into(C, L, Li, Ci)
    return logdet, Ci


@njit(cache=True)
def _exact_work(J: int, R: int) -> np.ndarray:
    """Flat complex work array of :func:`_exact_one` for bands of up to J ordinates and
    R columns of Y (its blocks are carved from the front for the band's own J):
    allocated once per scoring loop (or group call) instead of ≈ 20 arrays per
    evaluation."""
    Je = J + 2
    dense = 24 * J + 12 * J * J + 2 * J * max(R, 1)
    lowrank = (  # :func:`_exact_lowrank`'s complex blocks, then its real ones (two a slot)
        2 * J * (12 + R)
        + J * (16 + R)
        + Je * (42 + R)
        + 527
        + 28 * R
        + (6 * J + 14 * Je + J * Je + 2 * Je * Je) // 2
        + 2
    )
    return np.empty(max(dense, lowrank), dtype=np.complex128)


@njit(cache=True, inline="always")
def _carve(wk: np.ndarray, off: int, rows: int, cols: int) -> tuple[np.ndarray, int]:
    """The C-ordered (rows, cols) block of ``wk`` at ``off`` and the offset after it."""
    end = off + rows * cols
    return wk[off:end].reshape(rows, cols), end


@njit(cache=True)
def _penta(d: np.ndarray, m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three diagonals (J,), (J−1,), (J−2,) of ``diag(m) T diag(d) Tᵀ diag(m)``
    (real symmetric pentadiagonal; the entries :func:`_add_penta` adds)."""
    J = d.shape[0] - 2
    p0 = np.empty(J)
    p1 = np.empty(max(J - 1, 0))
    p2 = np.empty(max(J - 2, 0))
    for j in range(J):
        p0[j] = ((d[j] + d[j + 2]) / 16.0 + d[j + 1] / 4.0) * m[j]
        if j + 1 < J:
            p1[j] = -(d[j + 1] + d[j + 2]) / 8.0 * (m[j] * m[j + 1])
        if j + 2 < J:
            p2[j] = d[j + 2] / 16.0 * (m[j] * m[j + 2])
    return p0, p1, p2


@njit(cache=True, fastmath=_FASTMATH)
def _times_penta(
    A: np.ndarray, p0: np.ndarray, p1: np.ndarray, p2: np.ndarray, out: np.ndarray
) -> None:
    """``out = A P`` (J, J) for P the symmetric pentadiagonal (p0, p1, p2) (:func:`_penta`):
    five columns of A per column of the product instead of a J³ product."""
    J = A.shape[0]
    for a in range(J):
        for b in range(J):
            v = A[a, b] * p0[b]
            if b >= 1:
                v += A[a, b - 1] * p1[b - 1]
            if b + 1 < J:
                v += A[a, b + 1] * p1[b]
            if b >= 2:
                v += A[a, b - 2] * p2[b - 2]
            if b + 2 < J:
                v += A[a, b + 2] * p2[b]
            out[a, b] = v


@njit(cache=True, fastmath=_FASTMATH)
def _re_tr_penta(H: np.ndarray, p0: np.ndarray, p1: np.ndarray, p2: np.ndarray) -> float:
    """``Re tr(H P)`` for P the symmetric pentadiagonal (p0, p1, p2) (:func:`_penta`)."""
    J = H.shape[0]
    s = 0.0
    for j in range(J):
        s += H[j, j].real * p0[j]
        if j + 1 < J:
            s += (H[j, j + 1].real + H[j + 1, j].real) * p1[j]
        if j + 2 < J:
            s += (H[j, j + 2].real + H[j + 2, j].real) * p2[j]
    return s


@njit(cache=True, fastmath=_FASTMATH)
def _rank4_blocks(
    TU: np.ndarray,
    TdU: np.ndarray,
    TW: np.ndarray,
    TdW: np.ndarray,
    D0: np.ndarray,
    Dfz: np.ndarray,
) -> None:
    """``D0 = TU TWᵀ`` (J, J) and ``Dfz = [TdU_f TWᵀ + TU TdW_fᵀ, TdU_ζ TWᵀ + TU TdW_ζᵀ]``
    (J, 2J), the rank-4 and rank-8 parts of the band covariance and its f and log-ζ
    derivatives, in one pass (``TdU``, ``TdW`` (2J, 4): the f rows, then the ζ rows;
    replaces two BLAS products of inner dimension 4 and the fill of their sums). Real
    arithmetic on split real and imaginary parts with the right factors transposed, so
    that the inner loop runs along a row and vectorises."""
    J = TU.shape[0]
    wr, wi = np.empty((4, J)), np.empty((4, J))
    fr, fi = np.empty((8, J)), np.empty((8, J))
    for r in range(4):
        for b in range(J):
            wr[r, b], wi[r, b] = TW[b, r].real, TW[b, r].imag
            fr[r, b], fi[r, b] = TdW[b, r].real, TdW[b, r].imag
            fr[4 + r, b], fi[4 + r, b] = TdW[J + b, r].real, TdW[J + b, r].imag
    # D0, D_f, D_ζ rows, real and imaginary parts (separate arrays: they vectorise)
    o0r, o0i, o1r, o1i = np.empty(J), np.empty(J), np.empty(J), np.empty(J)
    o2r, o2i = np.empty(J), np.empty(J)
    for a in range(J):
        o0r[:] = 0.0
        o0i[:] = 0.0
        o1r[:] = 0.0
        o1i[:] = 0.0
        o2r[:] = 0.0
        o2i[:] = 0.0
        for r in range(4):
            ur, ui = TU[a, r].real, TU[a, r].imag
            gr, gi = TdU[a, r].real, TdU[a, r].imag
            hr, hi = TdU[J + a, r].real, TdU[J + a, r].imag
            for b in range(J):
                xr, xi = wr[r, b], wi[r, b]
                o0r[b] += ur * xr - ui * xi
                o0i[b] += ur * xi + ui * xr
                yr, yi = fr[r, b], fi[r, b]
                o1r[b] += gr * xr - gi * xi + ur * yr - ui * yi
                o1i[b] += gr * xi + gi * xr + ur * yi + ui * yr
                yr, yi = fr[4 + r, b], fi[4 + r, b]
                o2r[b] += hr * xr - hi * xi + ur * yr - ui * yi
                o2i[b] += hr * xi + hi * xr + ur * yi + ui * yr
        for b in range(J):
            D0[a, b] = complex(o0r[b], o0i[b])
            Dfz[a, b] = complex(o1r[b], o1i[b])
            Dfz[a, J + b] = complex(o2r[b], o2i[b])


@njit(cache=True, fastmath=_FASTMATH)
def _band_cholesky(
    p0: np.ndarray, p1: np.ndarray, p2: np.ndarray, l0: np.ndarray, l1: np.ndarray, l2: np.ndarray
) -> float:
    """Cholesky factor ``P = L Lᵀ`` of a real symmetric pentadiagonal P (diagonals p0,
    p1, p2, as :func:`_penta`) into the diagonals l0 (J,), l1 (J−1,), l2 (J−2,) of L;
    returns ``log det P``, NaN when a pivot is not above 1e-10 of its diagonal entry
    (P not safely positive definite: the caller falls back to the dense path). O(J)."""
    J = p0.shape[0]
    logdet = 0.0
    for j in range(J):
        d = p0[j]
        if j >= 1:
            d -= l1[j - 1] * l1[j - 1]
        if j >= 2:
            d -= l2[j - 2] * l2[j - 2]
        if not d > 1e-10 * abs(p0[j]):
            return np.nan
        lj = np.sqrt(d)
        l0[j] = lj
        logdet += 2.0 * np.log(lj)
        if j + 1 < J:
            v = p1[j]
            if j >= 1:
                v -= l2[j - 1] * l1[j - 1]
            l1[j] = v / lj
        if j + 2 < J:
            l2[j] = p2[j] / lj
    return logdet


@njit(cache=True, fastmath=_FASTMATH)
def _band_solve(l0: np.ndarray, l1: np.ndarray, l2: np.ndarray, X: np.ndarray) -> None:
    """``X ← P⁻¹ X`` in place, (J, K) real, for ``P = L Lᵀ`` from :func:`_band_cholesky`
    (a complex right-hand side as its float view (J, 2K): P is real). O(J K)."""
    J, K = X.shape
    for j in range(J):  # L y = x
        inv = 1.0 / l0[j]
        if j >= 2:
            a, b = l1[j - 1], l2[j - 2]
            for k in range(K):
                X[j, k] = (X[j, k] - a * X[j - 1, k] - b * X[j - 2, k]) * inv
        elif j == 1:
            a = l1[0]
            for k in range(K):
                X[j, k] = (X[j, k] - a * X[j - 1, k]) * inv
        else:
            for k in range(K):
                X[j, k] *= inv
    for j in range(J - 1, -1, -1):  # Lᵀ x = y
        inv = 1.0 / l0[j]
        if j + 2 < J:
            a, b = l1[j], l2[j]
            for k in range(K):
                X[j, k] = (X[j, k] - a * X[j + 1, k] - b * X[j + 2, k]) * inv
        elif j + 1 < J:
            a = l1[j]
            for k in range(K):
                X[j, k] = (X[j, k] - a * X[j + 1, k]) * inv
        else:
            for k in range(K):
                X[j, k] *= inv


@njit(cache=True, fastmath=_FASTMATH)
def _hann_t_into(X: np.ndarray, m: np.ndarray, out: np.ndarray) -> None:
    """``out = Tᵀ diag(m) X`` (J, K) -> (J+2, K), the transpose of
    :func:`_hann_rows_into`'s map (real or complex X)."""
    J, K = X.shape
    for b in range(J + 2):  # the three terms in the order of the row updates
        if b >= 2:
            c0 = -0.25 * m[b - 2]
            for k in range(K):
                out[b, k] = c0 * X[b - 2, k]
        else:
            for k in range(K):
                out[b, k] = 0.0
        if 1 <= b <= J:
            c1 = 0.5 * m[b - 1]
            for k in range(K):
                out[b, k] += c1 * X[b - 1, k]
        if b < J:
            c0 = -0.25 * m[b]
            for k in range(K):
                out[b, k] += c0 * X[b, k]


@njit(cache=True)
def _inverse_det4(S: np.ndarray, Si: np.ndarray) -> complex:
    """``Si = S⁻¹`` of a small complex (p, p) matrix by Gauss-Jordan elimination with
    partial pivoting; returns ``det S`` (0 when a pivot vanishes, Si then undefined)."""
    p = S.shape[0]
    a = S.copy()
    for r in range(p):
        for q in range(p):
            Si[r, q] = 1.0 if r == q else 0.0
    det = 1.0 + 0.0j
    for k in range(p):
        piv = k
        big = abs(a[k, k])
        for r in range(k + 1, p):
            if abs(a[r, k]) > big:
                big = abs(a[r, k])
                piv = r
        if big == 0.0:
            return 0.0j
        if piv != k:
            det = -det
            for q in range(p):
                a[k, q], a[piv, q] = a[piv, q], a[k, q]
                Si[k, q], Si[piv, q] = Si[piv, q], Si[k, q]
        det *= a[k, k]
        d = 1.0 / a[k, k]
        for q in range(p):
            a[k, q] *= d
            Si[k, q] *= d
        for r in range(p):
            if r == k:
                continue
            t = a[r, k]
            for q in range(p):
                a[r, q] -= t * a[k, q]
                Si[r, q] -= t * Si[k, q]
    return det


@njit(cache=True, inline="always")
def _lr_pair(x: int, u: int) -> tuple[int, int]:
    """Columns (of R_all, of L_all) of the u-th (u < 8) rank-one term of ∂C by f (x 0)
    or log ζ (x 1): ``∂M = dA Bᵀ + A dBᵀ`` with ``L_all = [A, dA_f, dA_ζ]``,
    ``R_all = [B, dB_f, dB_ζ]`` (4 columns each)."""
    off = 4 + 4 * x
    return (u, off + u) if u < 4 else (off + u - 4, u - 4)


@njit(cache=True, inline="always")
def _amplitude_row(F: np.ndarray, tq: np.ndarray, mi: np.ndarray) -> None:
    """The amplitude's row and column of the exact term's information ``F`` (5, 5) from
    the others': ``C⁻¹∂_A C = diag(m) − C⁻¹∂_{level} C`` (the modal part scales with A,
    the background with its level, the identity at masked ordinates with neither), so
    ``F_Aq = tq_q − F_{level,q}`` and ``F_AA = Σm − 2 tq_level + F_{level,level}`` with
    ``tq_q = tr(diag(m) C⁻¹∂_qC)`` for q in (f, log ζ, level, slope) at rows (0, 1, 3, 4)."""
    oi = (0, 1, 3, 4)
    for p in range(4):
        F[2, oi[p]] = tq[p] - F[3, oi[p]]
        F[oi[p], 2] = F[2, oi[p]]
    F[2, 2] = np.sum(mi) - 2.0 * tq[2] + F[3, 3]


@njit(cache=True, fastmath=_FASTMATH)
def _exact_lowrank(
    th: np.ndarray,
    ph_e: np.ndarray,
    x_e: np.ndarray,
    mi: np.ndarray,
    Yr: np.ndarray,
    n: int,
    dt: float,
    wk: np.ndarray,
    g: np.ndarray,
    F: np.ndarray,
) -> float:
    """:func:`_exact_dense` by the structure of C instead of its dense Cholesky factor.

    ``C = P + A Bᵀ``: P real symmetric pentadiagonal (the modal diagonal δ and the
    background through the Hann map, identity at masked ordinates), ``A Bᵀ`` the
    modal rank-4 part (A = T U, B = T W, :func:`_band_cov_factors`). With P's banded
    Cholesky factor (O(J)) and the 4 × 4 capacitance ``S = I + Bᵀ P⁻¹ A``
    (Woodbury; the matrix determinant lemma):
    ``log det C = log det P + log det S``, ``G = C⁻¹ = P⁻¹ − Z (P⁻¹B)ᵀ`` with
    ``Z = P⁻¹A S⁻¹ = G A``. Every derivative of C is a rank-8 part ``L Rᵀ`` (f, log ζ;
    none for the background) plus ``T_m diag(d) T_mᵀ`` (T_m = diag(m) T) with d on the
    extended band, so with ``Ĝ = T_mᵀ G T_m`` ((J+2)², from ``T_mᵀ P⁻¹ T_m`` and Z):
    ``tr(G ∂C) = Σ_u (Rᵀ G L)_uu + Σ_b d_b Ĝ_bb``, ``vᴴ∂C v`` likewise, and
    ``Re tr(G ∂_xC G ∂_yC) = Re[tr((R_xᵀGL_y)(R_yᵀGL_x)) + Σ_b d_y,b E_x,b
    + Σ_b d_x,b E_y,b + Σ_bc d_x,b |Ĝ_bc|² d_y,c]``, ``E_x,b = Σ_u (T_mᵀ Gᵀ R_x)_bu
    (T_mᵀ G L_x)_bu``: thin products of J × 12 matrices and (J+2)² real sums instead
    of J³ complex ones. The amplitude's row follows from the level's as in
    :func:`_exact_dense`. The W side is U's conjugate flipped (``W = conj(U) E``,
    :func:`_band_cov_half`) and T_m, P are real, so ``B = conj(A) E``, ``P⁻¹B =
    conj(P⁻¹A) E``, and with G Hermitian (``Gᵀ = conj(G)``) ``Gᵀ R_all`` is ``G L_all``
    conjugated and flipped (:func:`_flip_conj`): only L_all and Y go through the Hann
    map and the banded solve (12 + r columns). Returns NaN (g, F undefined) when P is
    not safely positive definite or ``det S`` not positive; :func:`_exact_one` then
    takes the dense path."""
    J = mi.shape[0]
    R = Yr.shape[1]
    K = 12 + R
    Je = J + 2
    f, zeta = th[0], np.exp(th[1])
    scale = np.exp(th[2]) * (dt / n)
    U, o = _carve(wk, 0, Je, 4)  # the factors (:func:`_band_cov_half_into`)
    dU, o = _carve(wk, o, 2 * Je, 4)
    cf, o = _carve(wk, o, 1, 3)
    Ob, o = _carve(wk, o, J, K)  # [A, dA_f, dA_ζ, Y]
    Sb, o = _carve(wk, o, J, K)  # P⁻¹ of the same
    GL, o = _carve(wk, o, J, 12)  # G [A, dA_f, dA_ζ]
    V, o = _carve(wk, o, J, R)  # G Y
    TGL, o = _carve(wk, o, Je, 12)
    TGtR, o = _carve(wk, o, Je, 12)  # T_mᵀ Gᵀ [B, dB_f, dB_ζ]
    Pb, o = _carve(wk, o, J, 4)  # P⁻¹B, contiguous
    H, o = _carve(wk, o, 12, 12)  # L_allᴴ G L_all, Hermitian
    Mh, o = _carve(wk, o, 12, 12)  # L_allᴴ P⁻¹ L_all, Hermitian
    TPb, o = _carve(wk, o, Je, 4)
    TV, o = _carve(wk, o, Je, R)
    S, o = _carve(wk, o, 4, 4)
    Si, o = _carve(wk, o, 4, 4)
    Gam, o = _carve(wk, o, 12, 12)  # R_allᵀ G L_all
    PbX, o = _carve(wk, o, 4, K)  # (P⁻¹B)ᵀ [A, dA_f, dA_ζ, Y]
    aL, o = _carve(wk, o, R, 12)  # Yᴴ-side: V_rᴴ L_all
    bR, o = _carve(wk, o, R, 12)  # (R_allᵀ V_r)ᵀ
    E, o = _carve(wk, o, 2, Je)
    ee, o = _carve(wk, o, 1, 4)  # scale E of :func:`_band_cov_half`, and its derivatives
    de, o = _carve(wk, o, 2, 4)
    nr = 6 * J + 5 * Je + J * Je + 2 * Je * Je + 9 * Je  # the real blocks below
    if o + (nr + 1) // 2 > wk.size:
        raise ValueError("_exact_lowrank: work array too small")
    wr = wk[o : o + (nr + 1) // 2].view(np.float64)
    l0, r = _carve(wr, 0, 1, J)
    l1, r = _carve(wr, r, 1, J)
    l2, r = _carve(wr, r, 1, J)
    p0, r = _carve(wr, r, 1, J)
    p1, r = _carve(wr, r, 1, J)
    p2, r = _carve(wr, r, 1, J)
    dv, r = _carve(wr, r, 5, Je)  # d of ∂C by f, log ζ, level, slope; the modal δ
    Xr, r = _carve(wr, r, J, Je)  # P⁻¹ T_m
    Om, r = _carve(wr, r, Je, Je)  # T_mᵀ P⁻¹ T_m, then |Ĝ|²
    Nd, r = _carve(wr, r, 4, Je)  # |Ĝ|² d
    Gd, r = _carve(wr, r, 2, Je)  # Re Ĝ_bb, Σ_r |(T_mᵀ V)_br|²
    dl, r = _carve(wr, r, 1, Je)
    ddl, r = _carve(wr, r, 2, Je)
    l0, l1, l2, p0, p1, p2, ee = l0[0], l1[0], l2[0], p0[0], p1[0], p2[0], ee[0]
    dl, cf, dU = dl[0], cf[0], dU.reshape(2, Je, 4)
    _band_cov_half_into(ph_e, f, zeta, n, dt, U, dl, dU, ddl, cf)
    # the U-side factors through the Hann map (masked rows zero), and Y; the map is
    # real, so it runs on the float views (real and imaginary parts side by side). The
    # W side is not mapped: T_m is real, so B = T_m W scale = conj(A) E scale and
    # ∂B = (conj(∂A) E + conj(A) ∂E) scale (:func:`_band_cov_half`, :func:`_flip_conj`)
    Of, Uf = Ob.view(np.float64), U.view(np.float64)
    dUf = (dU[0].view(np.float64), dU[1].view(np.float64))  # 2-D C-ordered views
    for j in range(J):
        mj = mi[j]
        for c in range(8):
            Of[j, c] = (0.5 * Uf[j + 1, c] - 0.25 * (Uf[j, c] + Uf[j + 2, c])) * mj
        for k in range(2):
            Xu = dUf[k]
            for c in range(8):
                Of[j, 8 + 8 * k + c] = (0.5 * Xu[j + 1, c] - 0.25 * (Xu[j, c] + Xu[j + 2, c])) * mj
        for q in range(R):
            Ob[j, 12 + q] = Yr[j, q]
    _flip_coefs(cf, scale, ee, de)
    for b in range(Je):
        bg = np.exp(th[3] + th[4] * x_e[b])
        dv[0, b] = ddl[0, b] * scale
        dv[1, b] = ddl[1, b] * scale
        dv[2, b] = bg
        dv[3, b] = bg * x_e[b]
        dv[4, b] = dl[b] * scale
    # P = T_m diag(Aδ + bg) T_mᵀ + diag(1 − m), its banded factor
    for j in range(J):
        d0, d1, d2 = dv[4, j] + dv[2, j], dv[4, j + 1] + dv[2, j + 1], dv[4, j + 2] + dv[2, j + 2]
        p0[j] = ((d0 + d2) / 16.0 + d1 / 4.0) * mi[j] + (1.0 - mi[j])
        if j + 1 < J:
            p1[j] = -(d1 + d2) / 8.0 * (mi[j] * mi[j + 1])
        if j + 2 < J:
            p2[j] = d2 / 16.0 * (mi[j] * mi[j + 2])
    logdet = _band_cholesky(p0, p1, p2, l0, l1, l2)
    if not np.isfinite(logdet):
        return np.nan
    Sb[:] = Ob
    _band_solve(l0, l1, l2, Sb.view(np.float64))  # 12 + r columns (P real: P⁻¹B = conj(P⁻¹A) E)
    for j in range(J):
        for a in range(4):
            Pb[j, a] = ee[a] * np.conj(Sb[j, 3 - a])
    # (P⁻¹B)ᵀ [A, dA_f, dA_ζ, Y] in one pass (every sum over the ordinates runs
    # outermost: the inner loops run along rows); its first block gives the
    # capacitance S = I + Bᵀ P⁻¹ A, its inverse and determinant
    # M = L_allᴴ P⁻¹ L_all (Hermitian: its upper triangle); P real, so (P⁻¹B)ᵀ L_all =
    # E-wise flipped rows of M: PbX[a, c] = ee_a conj(M[c, 3−a]) = ee_a M[3−a, c]
    Mh[:] = 0.0
    for j in range(J):
        for i in range(12):
            ci = np.conj(Ob[j, i])
            for q in range(i, 12):
                Mh[i, q] += ci * Sb[j, q]
    for i in range(12):
        for q in range(i):
            Mh[i, q] = np.conj(Mh[q, i])
    for a in range(4):
        for c in range(12):
            PbX[a, c] = ee[a] * Mh[3 - a, c]
        for c in range(12, K):
            PbX[a, c] = 0.0
    for j in range(J):
        for a in range(4):
            pb = Pb[j, a]
            for c in range(12, K):
                PbX[a, c] += pb * Ob[j, c]
    for a in range(4):
        for c in range(4):
            S[a, c] = PbX[a, c] + (1.0 if a == c else 0.0)
    det = _inverse_det4(S, Si)
    if not det.real > 0.0:
        return np.nan
    logdet += np.log(abs(det))
    # Z = G A = P⁻¹A S⁻¹
    for j in range(J):
        for c in range(4):
            z = 0.0j
            for a in range(4):
                z += Sb[j, a] * Si[a, c]
            GL[j, c] = z
    # G dA = P⁻¹dA − Z (P⁻¹B)ᵀ dA, V = G Y likewise; C is Hermitian (Gᵀ = conj(G)),
    # so Gᵀ R_all = conj(G L_all) E-wise (:func:`_flip_conj`), below through T_mᵀ
    for j in range(J):
        for c in range(8):
            v = Sb[j, 4 + c]
            for a in range(4):
                v -= GL[j, a] * PbX[a, 4 + c]
            GL[j, 4 + c] = v
        for q in range(R):
            v = Sb[j, 12 + q]
            for a in range(4):
                v -= GL[j, a] * PbX[a, 12 + q]
            V[j, q] = v
    # tr(C⁻¹ Ŝ) = Σ_r y_rᴴ G y_r, plus 1 per masked ordinate (identity there)
    tr = 0.0
    for j in range(J):
        tr += 1.0 - mi[j]
        for q in range(R):
            tr += (np.conj(Ob[j, 12 + q]) * V[j, q]).real
    # R_allᵀ G L_all from the Hermitian L_allᴴ G L_all (its upper triangle, 78 of 144
    # sums): R_all is L_all conjugated and flipped (:func:`_flip_conj`)
    # (L_allᴴ G L_all = M S⁻¹ on A's columns, M − (M S⁻¹) PbX on dA's: O(12² · 4),
    # not O(J · 12²))
    for i in range(12):
        for c in range(4):
            h = 0.0j
            for a in range(4):
                h += Mh[i, a] * Si[a, c]
            H[i, c] = h
        for c in range(max(i, 4), 12):
            h = Mh[i, c]
            for a in range(4):
                h -= H[i, a] * PbX[a, c]
            H[i, c] = h
    for i in range(12):
        for q in range(i):
            H[i, q] = np.conj(H[q, i])
    for a in range(4):
        for q in range(12):
            h = H[3 - a, q]
            Gam[a, q] = ee[a] * h
            Gam[4 + a, q] = ee[a] * H[7 - a, q] + de[0, a] * h
            Gam[8 + a, q] = ee[a] * H[11 - a, q] + de[1, a] * h
    aL[:] = 0.0
    for j in range(J):
        for q in range(R):
            cv = np.conj(V[j, q])
            for i in range(12):
                aL[q, i] += cv * Ob[j, i]
    # R_allᵀ V_r = (V_rᴴ conj(R_all))^*: aL conjugated and flipped
    _flip_conj(aL, ee, de, bR)
    # through T_mᵀ: Ĝ = T_mᵀ P⁻¹ T_m − (T_mᵀ Z)(T_mᵀ P⁻¹B)ᵀ
    _hann_t_into(GL.view(np.float64), mi, TGL.view(np.float64))  # real maps, complex data
    _flip_conj(TGL, ee, de, TGtR)
    _hann_t_into(Pb.view(np.float64), mi, TPb.view(np.float64))
    _hann_t_into(V.view(np.float64), mi, TV.view(np.float64))
    for j in range(J):
        for b in range(Je):
            Xr[j, b] = 0.0
        Xr[j, j] = -0.25 * mi[j]
        Xr[j, j + 1] = 0.5 * mi[j]
        Xr[j, j + 2] = -0.25 * mi[j]
    _band_solve(l0, l1, l2, Xr)
    _hann_t_into(Xr, mi, Om)
    for b in range(Je):
        for c in range(b, Je):
            v = complex(Om[b, c], 0.0)
            for a in range(4):
                v -= TGL[b, a] * TPb[c, a]
            if c == b:
                Gd[0, b] = v.real
            Om[b, c] = v.real * v.real + v.imag * v.imag
        for c in range(b):
            Om[b, c] = Om[c, b]
        w = 0.0
        for q in range(R):
            w += TV[b, q].real ** 2 + TV[b, q].imag ** 2
        Gd[1, b] = w
    for x in range(4):
        for b in range(Je):
            s = 0.0
            for c in range(Je):
                s += Om[b, c] * dv[x, c]
            Nd[x, b] = s
    for x in range(2):
        for b in range(Je):
            s = 0.0j
            for u in range(8):
                ri, li = _lr_pair(x, u)
                s += TGtR[b, ri] * TGL[b, li]
            E[x, b] = s
    # gradient Re tr((G − V Vᴴ) ∂C) and tq = Re tr(G ∂C)
    oi = (0, 1, 3, 4)
    tq = np.zeros(4)
    for x in range(4):
        s_g, s_v = 0.0, 0.0
        for b in range(Je):
            s_g += dv[x, b] * Gd[0, b]
            s_v += dv[x, b] * Gd[1, b]
        if x < 2:
            for u in range(8):
                ri, li = _lr_pair(x, u)
                s_g += Gam[ri, li].real
                for q in range(R):
                    s_v += (bR[q, ri] * aL[q, li]).real
        tq[x] = s_g
        g[oi[x]] = s_g - s_v
    s_g = 0.0
    for b in range(Je):
        s_g += dv[4, b] * (Gd[0, b] - Gd[1, b])
    for a in range(4):
        s_g += Gam[a, a].real
        for q in range(R):
            s_g -= (bR[q, a] * aL[q, a]).real
    g[2] = s_g
    # information Re tr(G ∂_xC G ∂_yC), x, y in f, log ζ, level, slope
    for x in range(4):
        for y in range(x, 4):
            v = 0.0
            for b in range(Je):
                v += dv[x, b] * Nd[y, b]
            if x < 2:
                for b in range(Je):
                    v += (dv[y, b] * E[x, b]).real
            if y < 2:
                for b in range(Je):
                    v += (dv[x, b] * E[y, b]).real
                for u in range(8):
                    rx, lx = _lr_pair(x, u)
                    for w in range(8):
                        ry, ly = _lr_pair(y, w)
                        v += (Gam[rx, ly] * Gam[ry, lx]).real
            F[oi[x], oi[y]] = v
            F[oi[y], oi[x]] = v
    _amplitude_row(F, tq, mi)
    return logdet + tr


@njit(cache=True)
def _exact_one(
    th: np.ndarray,
    ph_e: np.ndarray,
    x_e: np.ndarray,
    mi: np.ndarray,
    Yr: np.ndarray,
    n: int,
    dt: float,
    wk: np.ndarray,
    g: np.ndarray,
    F: np.ndarray,
) -> float:
    """One candidate's term of :func:`_exact_band_terms`: returns ``log det C + tr(C⁻¹
    Ŝ)`` and writes its gradient to ``g`` (5,) and Fisher terms to ``F`` (5, 5); ``th``
    (5,), the band's ``ph_e``, ``x_e`` (J+2,), ``mi`` (J,), ``Yr`` (J, r); ``wk`` from
    :func:`_exact_work`. By the low-rank-plus-pentadiagonal structure of C
    (:func:`_exact_lowrank`), or by its dense Cholesky factor (:func:`_exact_dense`)
    where that declines (P not safely positive definite)."""
    v = _exact_lowrank(th, ph_e, x_e, mi, Yr, n, dt, wk, g, F)
    if np.isfinite(v):
        return v
    return _exact_dense(th, ph_e, x_e, mi, Yr, n, dt, wk, g, F)


@njit(cache=True)
def _exact_dense(
    th: np.ndarray,
    ph_e: np.ndarray,
    x_e: np.ndarray,
    mi: np.ndarray,
    Yr: np.ndarray,
    n: int,
    dt: float,
    wk: np.ndarray,
    g: np.ndarray,
    F: np.ndarray,
) -> float:
    """:func:`_exact_one` by the dense Cholesky factor of C (J³): the reference, and the
    path where :func:`_exact_lowrank` declines. The background's level and slope
    derivatives are pentadiagonal (:func:`_penta`): their products with C⁻¹ and traces
    use the five diagonals only."""
    J = mi.shape[0]
    R = Yr.shape[1]
    f, zeta = th[0], np.exp(th[1])
    scale = np.exp(th[2]) * (dt / n)
    U, W, dl, dU, dW, ddl = _band_cov_factors(ph_e, f, zeta, n, dt)
    TU, o = _carve(wk, 0, J, 4)
    TW, o = _carve(wk, o, J, 4)
    TdU, o = _carve(wk, o, 2 * J, 4)  # f rows, then log-ζ rows
    TdW, o = _carve(wk, o, 2 * J, 4)
    D0, o = _carve(wk, o, J, J)  # A K
    Dfz, o = _carve(wk, o, J, 2 * J)  # ∂C by f and by log ζ, side by side
    C, o = _carve(wk, o, J, J)
    Lw, o = _carve(wk, o, J, J)
    Liw, o = _carve(wk, o, J, J)
    Ci, o = _carve(wk, o, J, J)
    H, o = _carve(wk, o, J, J)
    Xfz, o = _carve(wk, o, J, 2 * J)  # C⁻¹ ∂C by f and log ζ
    X3, o = _carve(wk, o, J, J)  # C⁻¹ ∂C by the background's level
    X4, o = _carve(wk, o, J, J)  # ... and slope
    Yi, o = _carve(wk, o, J, R)
    V, o = _carve(wk, o, J, R)
    _hann_rows_into(U, mi, 1.0, TU)
    _hann_rows_into(W, mi, scale, TW)
    for k in range(2):
        _hann_rows_into(dU[k], mi, 1.0, TdU[k * J : (k + 1) * J])
        _hann_rows_into(dW[k], mi, scale, TdW[k * J : (k + 1) * J])
    _rank4_blocks(TU, TdU, TW, TdW, D0, Dfz)
    _add_penta(D0, dl * scale, mi)
    for k in range(2):
        _add_penta(Dfz[:, k * J : (k + 1) * J], ddl[k] * scale, mi)
    bge = np.exp(th[3] + th[4] * x_e)
    q30, q31, q32 = _penta(bge, mi)  # T diag(bg) Tᵀ
    q40, q41, q42 = _penta(bge * x_e, mi)  # T diag(bg x) Tᵀ
    C[:] = D0
    _add_penta(C, bge, mi)
    for j in range(J):
        C[j, j] += 1.0 - mi[j]
    logdet = _chol_inverse_into(C, Lw, Liw, Ci)
    Yi[:] = Yr
    np.dot(Ci, Yi, V)  # (J, r)
    # tr(C⁻¹ Ŝ) = Σ_r y_rᴴ C⁻¹ y_r, plus 1 per masked ordinate (identity there)
    tr = 0.0
    for j in range(J):
        tr += 1.0 - mi[j]
        for r in range(R):
            tr += (np.conj(Yi[j, r]) * V[j, r]).real
    H[:] = Ci  # C⁻¹ − C⁻¹ŜC⁻¹ = C⁻¹ − V Vᴴ
    for a in range(J):
        for r in range(R):
            va = V[a, r]
            for b in range(J):
                H[a, b] -= va * np.conj(V[b, r])
    g[0] = _re_tr_prod(H, Dfz[:, :J])
    g[1] = _re_tr_prod(H, Dfz[:, J:])
    g[2] = _re_tr_prod(H, D0)
    g[3] = _re_tr_penta(H, q30, q31, q32)
    g[4] = _re_tr_penta(H, q40, q41, q42)
    # C⁻¹∂C for f, log ζ and the background's level and slope; the amplitude's is
    # diag(m) − C⁻¹B₀, so its row of the information follows from the level's
    np.dot(Ci, Dfz, Xfz)  # (J, 2J)
    _times_penta(Ci, q30, q31, q32, X3)
    _times_penta(Ci, q40, q41, q42, X4)
    X = (Xfz[:, :J], Xfz[:, J:], X3[:, :J], X4[:, :J])  # one array type
    oi = (0, 1, 3, 4)
    tq = np.zeros(4)  # tr(diag(m) C⁻¹∂_qC)
    for k in range(4):
        for j in range(J):
            tq[k] += X[k][j, j].real * mi[j]
    for p in range(4):
        for q in range(p, 4):
            v = _re_tr_prod(X[p], X[q])
            F[oi[p], oi[q]] = v
            F[oi[q], oi[p]] = v
    _amplitude_row(F, tq, mi)
    return logdet + tr


@njit(cache=True)
def _exact_band_terms(
    th: np.ndarray,
    ph_e: np.ndarray,
    x_e: np.ndarray,
    m: np.ndarray,
    Y: np.ndarray,
    n: int,
    dt: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One group's ``log det C + tr(C⁻¹ Ŝ)`` (c,), its gradient (c, 5) and Fisher terms (c, 5, 5).

    Per candidate: ``C = T (A K + diag(bg)) Tᵀ`` with K = U Wᵀ + diag(δ)
    (:func:`_band_cov_factors`) on the band extended by one bin each side, the
    Hann taper T acting on the (J+2, 4) factors and on a pentadiagonal part;
    masked ordinates get identity rows. ∂C by f and log ζ is ``T(dU Wᵀ + U
    dWᵀ + diag(dδ))Tᵀ`` (rank 8 plus pentadiagonal), by log A it is ``A K``, by
    the background's level and slope ``T diag(bg) Tᵀ`` and ``T diag(bg x) Tᵀ``.
    Gradient ``Re tr((C⁻¹ − C⁻¹ŜC⁻¹) ∂C)`` with ``Ŝ = Y Yᴴ``; information
    ``Re tr(C⁻¹∂_pC C⁻¹∂_qC)``, the amplitude's ``C⁻¹ A K = diag(m) − C⁻¹ B₀``
    following from the background's. Per candidate :func:`_exact_one`.
    """
    c = th.shape[0]
    nll = np.zeros(c)
    g = np.zeros((c, 5))
    F = np.zeros((c, 5, 5))
    wk = _exact_work(m.shape[1], Y.shape[2])
    for i in range(c):
        nll[i] = _exact_one(th[i], ph_e[i], x_e[i], m[i], Y[i], n, dt, wk, g[i], F[i])
    return nll, g, F


def _score_exact(
    th: np.ndarray, bands: _Bands, dt: float, free: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact band likelihood: NLL = M [log det C + tr(C⁻¹ Ŝ)], gradient, Fisher information.

    Complex-Gaussian DFT coefficients of the band (pseudo-covariance neglected,
    the band being away from 0 and Nyquist); windows independent. With
    ``Ŝ = Y Yᴴ`` (Y: the band's tapered DFTs, or a factor of their mean
    product) the gradient ``M Re tr((C⁻¹ − C⁻¹ŜC⁻¹) ∂C)`` needs no matrix
    product; per group :func:`_exact_band_terms` (compiled).
    """
    th = np.ascontiguousarray(th, dtype=float)
    return _summed_over_groups(
        lambda gi: _exact_band_terms(
            th,
            np.ascontiguousarray(bands.ph_e[gi]),
            np.ascontiguousarray(bands.x_e[gi], dtype=float),
            np.ascontiguousarray(bands.m[gi], dtype=float),
            np.ascontiguousarray(bands.Y[gi], dtype=complex),
            int(bands.n[gi]),
            float(dt),
        ),
        th.shape[0],
        bands,
        free,
    )


def _summed_over_groups(
    terms: Callable[[int], tuple[np.ndarray, np.ndarray, np.ndarray]],
    c: int,
    bands: _Bands,
    free: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """NLL (c,), gradient (c, 5) and Fisher information (c, 5, 5) summed over the window
    groups (``terms(gi)`` gives one window's; a group of M alike windows counts M times),
    with the fixed parameters' rows and columns replaced by the identity."""
    nll = np.zeros(c)
    g = np.zeros((c, 5))
    F = np.zeros((c, 5, 5))
    for gi in range(len(bands.n)):
        M = bands.count[gi]
        n_g, g_g, F_g = terms(gi)
        nll += M * n_g
        g += M * g_g
        F += M * F_g
    fm = free.astype(float)
    g *= fm
    F = F * fm[:, :, None] * fm[:, None, :] + np.eye(5) * (1.0 - fm)[:, :, None]
    return nll, g, F


def _sandwich_whittle(th: np.ndarray, bands: _Bands, dt: float) -> np.ndarray:
    """Robust (sandwich) covariance F⁻¹ B F⁻¹ of the Whittle fit, B from per-ordinate scores.

    Guards the std against a misfit of the expectation (e.g. the background
    model) that the Fisher information alone would not see.
    """
    c = th.shape[0]
    F = np.zeros((c, 5, 5))
    B = np.zeros((c, 5, 5))
    for gi in range(len(bands.n)):
        E, dE = _model(th, bands, gi, dt)
        E = np.maximum(E, 1e-300)
        y, m, M = bands.y[gi], bands.m[gi], bands.count[gi]
        F += M * ((dE * (m / (E * E))[:, None, :]) @ np.swapaxes(dE, 1, 2))
        sj = (M * m * (1.0 / E - y / (E * E)))[:, None, :] * dE  # (c, 5, J)
        # one window's ordinates: their score variance is M times a single ordinate's
        B += sj @ np.swapaxes(sj, 1, 2)
    Fi = _inverse(F)
    return Fi @ B @ Fi


def _score_whittle(
    th: np.ndarray, bands: _Bands, dt: float, free: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Whittle NLL (c,), gradient (c, 5) and expected Fisher information (c, 5, 5)."""
    th = np.ascontiguousarray(th, dtype=float)
    return _summed_over_groups(
        lambda gi: _whittle_terms(
            th,
            np.ascontiguousarray(bands.ph[gi], dtype=complex),
            np.ascontiguousarray(bands.x[gi], dtype=float),
            np.ascontiguousarray(bands.y[gi], dtype=float),
            np.ascontiguousarray(bands.m[gi], dtype=float),
            int(bands.n[gi]),
            float(dt),
        ),
        th.shape[0],
        bands,
        free,
    )


def _score_background(
    th: np.ndarray, bands: _Bands, dt: float, free: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_score_whittle` of the background alone, ``E_j = exp(b0 + b1 x_j)`` (no mode).

    The detection's null model: the mode's parameters are not free and carry no
    kernel evaluation (with ``log A = −60`` its term was ~1e-26 of the ordinates).
    Fisher information of the log-linear model: ``M Σ m [1, x][1, x]ᵀ``.
    """
    c = th.shape[0]
    nll = np.zeros(c)
    g = np.zeros((c, 5))
    F = np.zeros((c, 5, 5))
    for gi in range(len(bands.n)):
        y, m, M, x = bands.y[gi], bands.m[gi], bands.count[gi], bands.x[gi]
        E = np.maximum(np.exp(th[:, 3:4] + th[:, 4:5] * x), 1e-300)
        yE = y / E
        nll += M * np.sum(m * (np.log(E) + yE), axis=1)
        r = m * (1.0 - yE)
        g[:, 3] += M * np.sum(r, axis=1)
        g[:, 4] += M * np.sum(r * x, axis=1)
        F[:, 3, 3] += M * np.sum(m, axis=1)
        F[:, 3, 4] += M * np.sum(m * x, axis=1)
        F[:, 4, 4] += M * np.sum(m * x * x, axis=1)
    F[:, 4, 3] = F[:, 3, 4]
    fm = free.astype(float)
    g *= fm
    F = F * fm[:, :, None] * fm[:, None, :] + np.eye(5) * (1.0 - fm)[:, :, None]
    return nll, g, F


def _solve(F: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Batched ``F⁻¹ g`` with a relative ridge (keeps a degenerate band finite)."""
    d = np.maximum(np.einsum("cii->ci", F), 1e-300)
    s = 1.0 / np.sqrt(d)
    Fs = F * s[:, :, None] * s[:, None, :] + 1e-10 * np.eye(F.shape[1])
    return np.linalg.solve(Fs, (g * s)[:, :, None])[:, :, 0] * s


def _inverse(F: np.ndarray) -> np.ndarray:
    """Batched inverse with the same scaling and ridge as :func:`_solve`."""
    d = np.maximum(np.einsum("cii->ci", F), 1e-300)
    s = 1.0 / np.sqrt(d)
    Fs = F * s[:, :, None] * s[:, None, :] + 1e-10 * np.eye(F.shape[1])
    return np.linalg.inv(Fs) * s[:, :, None] * s[:, None, :]


_STEP_LIMIT = np.array([np.nan, 0.7, 2.0, 2.0, 2.0])
_BACKTRACKS = 3  # quarterings of a Whittle scoring step that raises the NLL (1/4, 1/16, 1/64)


def _take(b: _Bands, idx: np.ndarray) -> _Bands:
    """The bands of the candidates ``idx`` only."""

    def t(lst: list) -> list:
        return [None if v is None else v[idx] for v in lst]

    return _Bands(
        t(b.f), t(b.y), t(b.m), t(b.x), t(b.ph), t(b.Y), t(b.ph_e), t(b.x_e), b.count, b.n
    )


@njit(cache=True, fastmath=_FASTMATH)
def _background_terms(
    th: np.ndarray, x: np.ndarray, y: np.ndarray, m: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One window's Whittle terms of the background alone, ``E_j = exp(b0 + b1 x_j)``
    (the detection's null model, no kernel evaluation): NLL (c,), gradient (c, 5) and
    Fisher information ``Σ m [1, x][1, x]ᵀ`` (c, 5, 5) (compiled; :func:`_score_background`)."""
    c, J = x.shape
    nll = np.zeros(c)
    g = np.zeros((c, 5))
    F = np.zeros((c, 5, 5))
    for i in range(c):
        for j in range(J):
            mj = m[i, j]
            xj = x[i, j]
            e = max(np.exp(th[i, 3] + th[i, 4] * xj), 1e-300)
            ye = y[i, j] / e
            nll[i] += mj * (np.log(e) + ye)
            r = mj * (1.0 - ye)
            g[i, 3] += r
            g[i, 4] += r * xj
            F[i, 3, 3] += mj
            F[i, 3, 4] += mj * xj
            F[i, 4, 4] += mj * xj * xj
        F[i, 4, 3] = F[i, 3, 4]
    return nll, g, F


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def _whittle_one(
    th: np.ndarray,
    ph: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    m: np.ndarray,
    n: int,
    dt: float,
    g: np.ndarray,
    F: np.ndarray,
) -> float:
    """:func:`_whittle_terms` of one candidate (``th`` (5,), its band's ordinates (J,)),
    without allocation: returns the NLL, writes the gradient to ``g`` (5,) and the
    information to ``F`` (5, 5) (:func:`_whittle_at` on the band as a stack of one)."""
    J = ph.shape[0]
    return _whittle_at(
        th, ph.reshape(1, 1, J), x.reshape(1, 1, J), y.reshape(1, 1, J), m.reshape(1, 1, J),
        0, 0, 0, J, n, dt, g, F, np.empty((2, J)),
    )  # fmt: skip


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy", inline="always")
def _whittle_at(
    th: np.ndarray,
    ph: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    m: np.ndarray,
    gi: int,
    i: int,
    j0: int,
    j1: int,
    n: int,
    dt: float,
    g: np.ndarray,
    F: np.ndarray,
    wv: np.ndarray,
) -> float:
    """:func:`_whittle_terms` of candidate ``i`` (``th`` (5,)) on the ordinates
    ``j0 .. j1 − 1`` of group ``gi``'s band in the stacked arrays (G, c, J) of
    :func:`_stacked`, without allocation: returns the NLL, writes the gradient to ``g``
    (5,) and the information to ``F`` (5, 5); ``wv`` (2, ≥ j1 − j0) is work space. The
    background's exponentials first (libm, one loop), then one branch-free loop over the
    ordinates: the kernel (:func:`_kernel_terms`) in real arithmetic
    (:func:`_pole_terms`), E, ∂E and the sums kept in scalars, which the compiler
    vectorises (h/speedK: 1.8 × per evaluation); ``Σ log E_j`` as the log of their
    product (one log), or, where that product leaves (1e-300, 1e300) or a weight is
    neither 0 nor 1, as ``Σ m_j log E_j`` from the E_j kept in ``wv``. No division
    raises (numpy's error model; :func:`_cdiv`) and the band is read by index (no slice).
    (Before this loop was vectorised, that left the caller it is inlined into without
    reference counts, :func:`_score_whittle1`; with the vectorised loop numba's pruning
    keeps 15 pairs of NRT_incref/NRT_decref of the arguments, and the Whittle stage of the
    timing record is still faster than without the vectorisation: 0.63 → 0.53 ms.)"""
    f = th[0]
    zi = np.exp(th[1])
    A = np.exp(th[2])
    w0 = 2.0 * np.pi * f
    sq = np.sqrt(1.0 - zi * zi)
    lam = w0 * (-zi + 1j * sq)
    z = np.exp(lam * dt)
    zN = np.exp(lam * (dt * n))
    alpha, dalpha_dz = _modal_weight_c(zi)
    c1 = _cdiv(1.0 - zN, n)
    c2m = 1.0 - _cdiv(1.0 - (n + 1) * zN, n)
    ad = alpha * _cdiv(lam, f)  # α ∂λ/∂f, α ∂λ/∂ζ
    az = alpha * (w0 * (-1.0 - _cdiv(1j * zi, sq)))
    white = 4.0 * zi / w0
    wf = white / f
    qr, qi = z.real, z.imag
    c1r, c1i, c2r, c2i = c1.real, c1.imag, c2m.real, c2m.imag
    j0 = max(j0, 0)  # (≥ 0 already: said, so that the indices need no wrap-around)
    J = j1 - j0
    b3, b4 = th[3], th[4]
    for j in range(J):
        wv[0, j] = np.exp(b3 + b4 * x[gi, i, j0 + j])
    nll = 0.0
    prod = 1.0  # Π E_j over the ordinates of weight 1
    nfrac = 0  # weights neither 0 nor 1
    g0 = g1 = g2 = g3 = g4 = 0.0
    f00 = f01 = f02 = f03 = f04 = f11 = f12 = f13 = f14 = 0.0
    f22 = f23 = f24 = f33 = f34 = f44 = 0.0
    for j in range(J):
        pc, ps = ph[gi, i, j0 + j].real, ph[gi, i, j0 + j].imag
        s1r, s1i, t1r, t1i = _pole_terms(qr * pc - qi * ps, qr * ps + qi * pc, c1r, c1i, c2r, c2i)
        s2r, s2i, t2r, t2i = _pole_terms(qr * pc + qi * ps, qi * pc - qr * ps, c1r, c1i, c2r, c2i)
        tsr, tsi = s1r + s2r, s1i + s2i
        tdr, tdi = dt * (t1r + t2r), dt * (t1i + t2i)
        K = dt * (alpha.real * (1.0 + tsr) - alpha.imag * tsi) + white
        dKf = dt * (tdr * ad.real - tdi * ad.imag) - wf
        dKu = (
            dt
            * (dalpha_dz.real * (1.0 + tsr) - dalpha_dz.imag * tsi + tdr * az.real - tdi * az.imag)
            * zi
            + white
        )
        bg = wv[0, j]
        xj = x[gi, i, j0 + j]
        d0 = A * dKf
        d1 = A * dKu
        d2 = A * K
        d3 = bg
        d4 = bg * xj
        e = max(A * K + bg, 1e-300)
        wv[1, j] = e
        mj = m[gi, i, j0 + j]
        ie = 1.0 / e
        ye = y[gi, i, j0 + j] * ie
        prod *= e if mj == 1.0 else 1.0
        nfrac += 0 if (mj == 0.0 or mj == 1.0) else 1
        nll += mj * ye
        r = mj * ie * (1.0 - ye)
        w = mj * ie * ie
        g0 += d0 * r
        g1 += d1 * r
        g2 += d2 * r
        g3 += d3 * r
        g4 += d4 * r
        w0_, w1_, w2_, w3_ = w * d0, w * d1, w * d2, w * d3
        f00 += w0_ * d0
        f01 += w0_ * d1
        f02 += w0_ * d2
        f03 += w0_ * d3
        f04 += w0_ * d4
        f11 += w1_ * d1
        f12 += w1_ * d2
        f13 += w1_ * d3
        f14 += w1_ * d4
        f22 += w2_ * d2
        f23 += w2_ * d3
        f24 += w2_ * d4
        f33 += w3_ * d3
        f34 += w3_ * d4
        f44 += w * d4 * d4
    g[0], g[1], g[2], g[3], g[4] = g0, g1, g2, g3, g4
    F[0, 0], F[1, 1], F[2, 2], F[3, 3], F[4, 4] = f00, f11, f22, f33, f44
    F[0, 1] = F[1, 0] = f01
    F[0, 2] = F[2, 0] = f02
    F[0, 3] = F[3, 0] = f03
    F[0, 4] = F[4, 0] = f04
    F[1, 2] = F[2, 1] = f12
    F[1, 3] = F[3, 1] = f13
    F[1, 4] = F[4, 1] = f14
    F[2, 3] = F[3, 2] = f23
    F[2, 4] = F[4, 2] = f24
    F[3, 4] = F[4, 3] = f34
    if nfrac == 0 and prod > 1e-300 and prod < 1e300:
        return nll + np.log(prod)
    for j in range(J):  # Σ m_j log E_j itself (no helper taking arrays: see above)
        mj = m[gi, i, j0 + j]
        if mj != 0.0:
            nll += mj * np.log(wv[1, j])
    return nll


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def _whittle_nll(
    th: np.ndarray,
    ph: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    m: np.ndarray,
    n: int,
    dt: float,
) -> float:
    """The NLL of :func:`_whittle_one` alone (:func:`_whittle_nll_at` on the band as a
    stack of one)."""
    J = ph.shape[0]
    return _whittle_nll_at(
        th, ph.reshape(1, 1, J), x.reshape(1, 1, J), y.reshape(1, 1, J), m.reshape(1, 1, J),
        0, 0, 0, J, n, dt, np.empty((2, J)),
    )  # fmt: skip


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy", inline="always")
def _whittle_nll_at(
    th: np.ndarray,
    ph: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    m: np.ndarray,
    gi: int,
    i: int,
    j0: int,
    j1: int,
    n: int,
    dt: float,
    wv: np.ndarray,
) -> float:
    """The NLL of :func:`_whittle_at` alone (no gradient, no information: the kernel
    without its derivatives, :func:`_pole_sum`), by the same operations in the same order,
    so equal to it to rounding (the compiled code differs: 1 ulp seen); for the scoring
    loop's trial points that it expects to reject (:func:`_scoring_loop`). Indices into the
    stacked arrays and work space ``wv`` as :func:`_whittle_at`."""
    f = th[0]
    zi = np.exp(th[1])
    A = np.exp(th[2])
    w0 = 2.0 * np.pi * f
    sq = np.sqrt(1.0 - zi * zi)
    lam = w0 * (-zi + 1j * sq)
    z = np.exp(lam * dt)
    zN = np.exp(lam * (dt * n))
    alpha, _ = _modal_weight_c(zi)
    c1 = _cdiv(1.0 - zN, n)
    white = 4.0 * zi / w0
    qr, qi = z.real, z.imag
    c1r, c1i = c1.real, c1.imag
    j0 = max(j0, 0)  # (≥ 0 already: said, so that the indices need no wrap-around)
    J = j1 - j0
    b3, b4 = th[3], th[4]
    for j in range(J):
        wv[0, j] = np.exp(b3 + b4 * x[gi, i, j0 + j])
    nll = 0.0
    prod = 1.0
    nfrac = 0
    for j in range(J):
        pc, ps = ph[gi, i, j0 + j].real, ph[gi, i, j0 + j].imag
        s1r, s1i = _pole_sum(qr * pc - qi * ps, qr * ps + qi * pc, c1r, c1i)
        s2r, s2i = _pole_sum(qr * pc + qi * ps, qi * pc - qr * ps, c1r, c1i)
        tsr, tsi = s1r + s2r, s1i + s2i
        K = dt * (alpha.real * (1.0 + tsr) - alpha.imag * tsi) + white
        e = max(A * K + wv[0, j], 1e-300)
        wv[1, j] = e
        mj = m[gi, i, j0 + j]
        ie = 1.0 / e
        ye = y[gi, i, j0 + j] * ie
        prod *= e if mj == 1.0 else 1.0
        nfrac += 0 if (mj == 0.0 or mj == 1.0) else 1
        nll += mj * ye
    if nfrac == 0 and prod > 1e-300 and prod < 1e300:
        return nll + np.log(prod)
    for j in range(J):  # Σ m_j log E_j itself (no helper taking arrays: see above)
        mj = m[gi, i, j0 + j]
        if mj != 0.0:
            nll += mj * np.log(wv[1, j])
    return nll


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def _background_one(
    th: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    m: np.ndarray,
    g: np.ndarray,
    F: np.ndarray,
    observed: bool = False,
) -> float:
    """:func:`_background_at` of one candidate's band (J,) as a stack of one."""
    J = x.shape[0]
    return _background_at(
        th, x.reshape(1, 1, J), y.reshape(1, 1, J), m.reshape(1, 1, J), 0, 0, 0, J, g, F,
        observed,
    )  # fmt: skip


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy", inline="always")
def _background_at(
    th: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    m: np.ndarray,
    gi: int,
    i: int,
    j0: int,
    j1: int,
    g: np.ndarray,
    F: np.ndarray,
    observed: bool,
) -> float:
    """:func:`_background_terms` of candidate ``i`` (``th`` (5,)) on the ordinates
    ``j0 .. j1 − 1`` of group ``gi``'s band (stacked arrays, as :func:`_whittle_at`), without
    allocation: returns the NLL, writes ``g`` (5,) and ``F`` (5, 5); ``log E_j`` is
    ``b0 + b1 x_j`` itself (no log per ordinate). ``observed``: ``F`` is the observed
    information (the NLL's Hessian) ``Σ m (y/E) [1, x][1, x]ᵀ`` instead of the expected
    one ``Σ m [1, x][1, x]ᵀ``: the NLL is convex in (b0, b1) (``log E`` linear, ``y/E``
    the exponential of a linear function), so Newton's steps converge quadratically,
    whereas scoring's converge only linearly where the log-linear null misfits the
    band's peak (``y/E`` far from 1)."""
    nll = 0.0
    g3 = g4 = f33 = f34 = f44 = 0.0
    for j in range(j0, j1):
        mj = m[gi, i, j]
        xj = x[gi, i, j]
        v = th[3] + th[4] * xj
        e = np.exp(v)
        if not e > 1e-300:  # log e = v but for the floor
            e = 1e-300
            v = np.log(1e-300)
        ye = y[gi, i, j] / e
        nll += mj * (v + ye)
        r = mj * (1.0 - ye)
        g3 += r
        g4 += r * xj
        w = mj * ye if observed else mj
        f33 += w
        f34 += w * xj
        f44 += w * xj * xj
    g[:] = 0.0
    F[:] = 0.0
    g[3], g[4] = g3, g4
    F[3, 3], F[4, 4] = f33, f44
    F[3, 4] = F[4, 3] = f34
    return nll


@njit(cache=True)
def _equilibrated(F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Diagonal scaling ``s = 1/sqrt(diag F)`` and ``S F S + 1e-10 I`` (compiled).

    The equilibration and ridge shared by :func:`_solve` and :func:`_inverse`.
    """
    p = F.shape[0]
    s = np.empty(p)
    Fs = np.empty((p, p))
    _equilibrated_into(F, s, Fs)
    return s, Fs


@njit(cache=True)
def _equilibrated_into(F: np.ndarray, s: np.ndarray, Fs: np.ndarray) -> None:
    """:func:`_equilibrated` into the caller's ``s`` (p,) and ``Fs`` (p, p)."""
    p = F.shape[0]
    for k in range(p):
        s[k] = 1.0 / math.sqrt(max(F[k, k], 1e-300))
    for a in range(p):
        for b in range(p):
            Fs[a, b] = F[a, b] * s[a] * s[b] + (1e-10 if a == b else 0.0)


@njit(cache=True)
def _inverse1(F: np.ndarray) -> np.ndarray:
    """:func:`_inverse` of one (5, 5) matrix (compiled)."""
    p = F.shape[0]
    Fi = np.empty((p, p))
    _inverse1_into(F, np.empty(p), np.empty((p, p)), Fi)
    return Fi


@njit(cache=True)
def _inverse1_into(F: np.ndarray, s: np.ndarray, a: np.ndarray, Fi: np.ndarray) -> None:
    """:func:`_inverse1` into the caller's ``Fi`` (p, p), with its work arrays ``s`` (p,)
    and ``a`` (p, p) (the scoring loop's: no allocation per step)."""
    p = F.shape[0]
    _equilibrated_into(F, s, a)
    _gauss_jordan_into(a, Fi)
    for x in range(p):
        for y in range(p):
            Fi[x, y] *= s[x] * s[y]


@njit(cache=True, error_model="numpy")
def _inverse5_into(F: np.ndarray, s: np.ndarray, a: np.ndarray, Fi: np.ndarray) -> None:
    """:func:`_inverse1_into` of a (5, 5) ``F``, the same operations in the same order
    with the size a constant (the scoring loop's step: the compiler unrolls the loops).
    numpy's error model: the pivots of the equilibrated, ridged (positive definite)
    matrix are not 0, and without the division's raise path the compiled call takes no
    reference counts of its four arrays."""
    for k in range(5):
        s[k] = 1.0 / math.sqrt(max(F[k, k], 1e-300))
    for r in range(5):
        for q in range(5):
            a[r, q] = F[r, q] * s[r] * s[q] + (1e-10 if r == q else 0.0)
    for r in range(5):
        for q in range(5):
            Fi[r, q] = 1.0 if r == q else 0.0
    for k in range(5):
        piv = k
        big = abs(a[k, k])
        for r in range(k + 1, 5):
            if abs(a[r, k]) > big:
                big = abs(a[r, k])
                piv = r
        if piv != k:
            for q in range(5):
                a[k, q], a[piv, q] = a[piv, q], a[k, q]
                Fi[k, q], Fi[piv, q] = Fi[piv, q], Fi[k, q]
        d = 1.0 / a[k, k]
        for q in range(5):
            a[k, q] *= d
            Fi[k, q] *= d
        for r in range(5):
            if r == k:
                continue
            t = a[r, k]
            if t == 0.0:
                continue
            for q in range(5):
                a[r, q] -= t * a[k, q]
                Fi[r, q] -= t * Fi[k, q]
    for r in range(5):
        for q in range(5):
            Fi[r, q] *= s[r] * s[q]


@njit(cache=True)
def _inverse5(F: np.ndarray) -> np.ndarray:
    """:func:`_inverse` of a batch (c, p, p) of the per-candidate informations, compiled
    (:func:`_inverse1` each: Gauss-Jordan instead of LAPACK, equal to rounding; for the
    small, well-scaled 5 × 5 matrices of the local fits — the joint fit's larger ones keep
    :func:`_inverse`)."""
    out = np.empty_like(F)
    for i in range(F.shape[0]):
        out[i] = _inverse1(F[i])
    return out


@njit(cache=True)
def _gauss_jordan_inverse(A: np.ndarray) -> np.ndarray:
    """Inverse of a small (p, p) matrix by Gauss-Jordan elimination with partial pivoting,
    in place on a copy (compiled; for p = 5 about a third of the time of
    ``np.linalg.inv`` in numba, which allocates LAPACK work arrays per call; equal to it
    to rounding)."""
    inv = np.empty(A.shape)
    _gauss_jordan_into(A.copy(), inv)
    return inv


@njit(cache=True)
def _gauss_jordan_into(a: np.ndarray, inv: np.ndarray) -> None:
    """:func:`_gauss_jordan_inverse` of ``a`` (p, p), destroyed, into ``inv``."""
    p = a.shape[0]
    for x in range(p):
        for y in range(p):
            inv[x, y] = 1.0 if x == y else 0.0
    for k in range(p):
        piv = k
        big = abs(a[k, k])
        for r in range(k + 1, p):
            if abs(a[r, k]) > big:
                big = abs(a[r, k])
                piv = r
        if piv != k:
            for q in range(p):
                a[k, q], a[piv, q] = a[piv, q], a[k, q]
                inv[k, q], inv[piv, q] = inv[piv, q], inv[k, q]
        d = 1.0 / a[k, k]
        for q in range(p):
            a[k, q] *= d
            inv[k, q] *= d
        for r in range(p):
            if r == k:
                continue
            t = a[r, k]
            if t == 0.0:
                continue
            for q in range(p):
                a[r, q] -= t * a[k, q]
                inv[r, q] -= t * inv[k, q]


@njit(cache=True, inline="always")
def _scaled_terms(M: float, nll: float, g: np.ndarray, F: np.ndarray) -> float:
    """One group's terms times its window count ``M``, in place (``0 + M x = M x``: the
    sum over the groups of :func:`_candidate_score` when there is one group)."""
    if M != 1.0:
        nll = M * nll
        for p in range(5):
            g[p] = M * g[p]
            for q in range(5):
                F[p, q] = M * F[p, q]
    return nll


@njit(cache=True, inline="always")
def _add_terms(
    gi: int,
    M: float,
    a: float,
    b: np.ndarray,
    c: np.ndarray,
    nll: float,
    g: np.ndarray,
    F: np.ndarray,
) -> float:
    """``nll + M a`` and ``g += M b``, ``F += M c`` (zeroed first at ``gi`` 0): group
    ``gi``'s terms added to the sum over the groups."""
    if gi == 0:
        nll = 0.0
        g[:] = 0.0
        F[:] = 0.0
    nll += M * a
    for p in range(5):
        g[p] += M * b[p]
        for q in range(5):
            F[p, q] += M * c[p, q]
    return nll


@njit(cache=True, inline="always")
def _fixed_rows(fr: np.ndarray, g: np.ndarray, F: np.ndarray) -> None:
    """Identity rows for the fixed parameters: ``g_p fr_p``, ``F_pq fr_p fr_q`` and
    ``1 − fr_p`` added on the diagonal; fr is 0 or 1, so the free parameters' rows
    (multiplied by 1) are left as they are."""
    for p in range(5):
        if fr[p] != 1.0:
            g[p] *= fr[p]
            for q in range(5):
                F[p, q] *= fr[p]
                if q != p:
                    F[q, p] *= fr[p]
            F[p, p] = F[p, p] * fr[p] + (1.0 - fr[p])


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def _score_whittle1(
    th1: np.ndarray,
    i: int,
    fr: np.ndarray,
    ph: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    m: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    n: np.ndarray,
    count: np.ndarray,
    dt: float,
    eb: np.ndarray,
    ec: np.ndarray,
    g: np.ndarray,
    F: np.ndarray,
    wv: np.ndarray,
) -> float:
    """:func:`_candidate_score` of the Whittle likelihood (kind 0) at ``th1`` (5,): each
    group's terms into ``eb`` (5,), ``ec`` (5, 5) and then into the sum (with one group
    ``0 + M x``, the number ``M x`` itself), fewer arguments carried through the scoring
    loop's evaluations. The bands are read in place (:func:`_whittle_at` inlined: no
    slice), one path for one or several groups and no call that can raise: fewer of the
    NRT_incref/NRT_decref of the arguments (atomic operations) that numba's
    reference-count pruning cannot remove (h/speedK: with the branch for one group, a slice
    or a callee's raise path all 14 pairs stayed; without them the timing record's Whittle
    stage went 0.95 → 0.63 ms)."""
    nll = 0.0
    for gi in range(n.size):
        a = _whittle_at(th1, ph, x, y, m, gi, i, lo[gi, i], hi[gi, i], n[gi], dt, eb, ec, wv)
        nll = _add_terms(gi, count[gi], a, eb, ec, nll, g, F)
    _fixed_rows(fr, g, F)
    return nll


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def _score_background1(
    th1: np.ndarray,
    i: int,
    fr: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    m: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    n: np.ndarray,
    count: np.ndarray,
    observed: bool,
    eb: np.ndarray,
    ec: np.ndarray,
    g: np.ndarray,
    F: np.ndarray,
) -> float:
    """:func:`_candidate_score` of the background-only likelihood (kinds 1 and 3,
    ``observed``), as :func:`_score_whittle1` (:func:`_background_at` inlined)."""
    nll = 0.0
    for gi in range(n.size):
        a = _background_at(th1, x, y, m, gi, i, lo[gi, i], hi[gi, i], eb, ec, observed)
        nll = _add_terms(gi, count[gi], a, eb, ec, nll, g, F)
    _fixed_rows(fr, g, F)
    return nll


@njit(cache=True, inline="always")
def _score_exact1(
    th1: np.ndarray,
    i: int,
    fr: np.ndarray,
    m: np.ndarray,
    ph_e: np.ndarray,
    x_e: np.ndarray,
    Y: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    n: np.ndarray,
    count: np.ndarray,
    dt: float,
    wk: np.ndarray,
    eb: np.ndarray,
    ec: np.ndarray,
    g: np.ndarray,
    F: np.ndarray,
) -> float:
    """:func:`_candidate_score` of the exact likelihood (kind 2) at ``th1`` (5,), as
    :func:`_score_whittle1`."""
    G = n.size
    nll = 0.0
    for gi in range(G):
        j0, j1 = lo[gi, i], hi[gi, i]
        b, c = (g, F) if G == 1 else (eb, ec)
        a = _exact_one(  # contiguous copies: the compiled loops vectorise
            th1,
            np.ascontiguousarray(ph_e[gi, i, j0 : j1 + 2]),
            np.ascontiguousarray(x_e[gi, i, j0 : j1 + 2]),
            np.ascontiguousarray(m[gi, i, j0:j1]),
            np.ascontiguousarray(Y[gi, i, j0:j1]),
            n[gi],
            dt,
            wk,
            b,
            c,
        )
        if G == 1:
            nll = _scaled_terms(count[0], a, g, F)
        else:
            nll = _add_terms(gi, count[gi], a, b, c, nll, g, F)
    _fixed_rows(fr, g, F)
    return nll


@njit(cache=True, inline="always")
def _candidate_score(
    kind: int,
    th1: np.ndarray,
    i: int,
    fr: np.ndarray,
    ph: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    m: np.ndarray,
    ph_e: np.ndarray,
    x_e: np.ndarray,
    Y: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    n: np.ndarray,
    count: np.ndarray,
    dt: float,
    wk: np.ndarray,
    ea: np.ndarray,
    eb: np.ndarray,
    ec: np.ndarray,
    g: np.ndarray,
    F: np.ndarray,
) -> float:
    """NLL, gradient ``g`` (5,) and information ``F`` (5, 5) of candidate ``i`` at ``th1`` (1, 5),
    summed over the window groups (arrays stacked (G, c, ...)), fixed parameters
    (``fr`` 0) given identity rows; ``kind`` 0 Whittle, 1 background only, 2 exact,
    3 background only with the observed information (:func:`_background_one`).
    Each group's band is cut to the ordinates ``lo .. hi − 1`` (G, c) that hold its
    unmasked ones (masked ordinates add nothing, or a constant, to either likelihood).
    ``wk`` (:func:`_exact_work`) and ``ea`` (1,), ``eb`` (1, 5), ``ec`` (1, 5, 5): one
    group's terms, the caller's work arrays (reused across evaluations; the Whittle and
    background terms by :func:`_whittle_one`, :func:`_background_one`, allocation-free).
    The scoring loop calls the per-likelihood forms (:func:`_score_whittle1`,
    :func:`_score_background1`, :func:`_score_exact1`) directly."""
    t = th1[0]
    if kind == 0:
        wv = np.empty((2, m.shape[2]))
        return _score_whittle1(t, i, fr, ph, x, y, m, lo, hi, n, count, dt, eb[0], ec[0], g, F, wv)
    if kind == 1 or kind == 3:
        return _score_background1(
            t, i, fr, x, y, m, lo, hi, n, count, kind == 3, eb[0], ec[0], g, F
        )
    return _score_exact1(t, i, fr, m, ph_e, x_e, Y, lo, hi, n, count, dt, wk, eb[0], ec[0], g, F)


@njit(cache=True, inline="always")
def _candidate_nll(
    th1: np.ndarray,
    i: int,
    ph: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    m: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    n: np.ndarray,
    count: np.ndarray,
    dt: float,
) -> float:
    """The Whittle NLL of :func:`_candidate_score` (kind 0) at ``th1`` (1, 5) alone
    (:func:`_nll_whittle1`)."""
    return _nll_whittle1(th1[0], i, ph, x, y, m, lo, hi, n, count, dt, np.empty((2, m.shape[2])))


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def _nll_whittle1(
    th1: np.ndarray,
    i: int,
    ph: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    m: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    n: np.ndarray,
    count: np.ndarray,
    dt: float,
    wv: np.ndarray,
) -> float:
    """The Whittle NLL of :func:`_score_whittle1` at ``th1`` (5,) alone, summed over the
    window groups in the same order (:func:`_whittle_nll_at`: no gradient or information,
    about half the cost of an evaluation). The fixed parameters do not enter the NLL."""
    nll = 0.0
    for gi in range(n.size):
        a = _whittle_nll_at(th1, ph, x, y, m, gi, i, lo[gi, i], hi[gi, i], n[gi], dt, wv)
        nll += count[gi] * a
    return nll


@njit(cache=True)
def _scoring_loop(
    kind: int,
    th: np.ndarray,
    free: np.ndarray,
    lim0: np.ndarray,
    iterations: int,
    tol: float,
    u_lo: float,
    u_hi: float,
    backtracks: int,
    ph: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    m: np.ndarray,
    ph_e: np.ndarray,
    x_e: np.ndarray,
    Y: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    n: np.ndarray,
    count: np.ndarray,
    dt: float,
    observed: bool,
    nll_first: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The compiled body of :func:`_fisher_scoring`, candidate by candidate; also returns
    per candidate (c, 4) the full likelihood evaluations, the scoring steps, 1 where the
    loop ended at its cap of ``iterations`` steps without converging, and the NLL-only
    evaluations (``nll_first``).

    The trial's ln ζ is clamped to ``[u_lo, u_hi]`` (a projected, active-set step at the
    bound was measured and not kept: docs/benchmarks.md, h/speedC). ``observed``
    (background only): the steps use the observed information (:func:`_background_one`:
    Newton on the convex null), the returned ``F`` is the expected one at the result.

    ``nll_first`` (Whittle only): a trial shortened fewer times than the last accepted
    one (where the likelihood is far from quadratic the full step and its first
    quarterings keep being rejected: docs/benchmarks.md, h/speedC) is first evaluated
    for its NLL alone (:func:`_candidate_nll`, half the cost) and only when accepted
    for its gradient and information too; the path, the accepted NLLs and the result
    are those of the loop without it (the decision is taken on the same NLL to
    rounding, then on the full evaluation's)."""
    c = th.shape[0]
    th_out = th.copy()
    nll_out = np.empty(c)
    F_out = np.empty((c, 5, 5))
    stats = np.zeros((c, 4), dtype=np.int64)
    step_kind = 3 if (kind == 1 and observed) else kind
    # the exact likelihood's work arrays, once for all candidates (bands up to the
    # stacked width)
    wk = _exact_work(m.shape[2] if kind == 2 else 1, Y.shape[3] if kind == 2 else 1)
    eb, ec = np.zeros(5), np.zeros((5, 5))  # one group's terms (several groups)
    wv = np.empty((2, m.shape[2]))  # the Whittle evaluations' work space
    Fi, ws, wa = np.empty((5, 5)), np.empty(5), np.empty((5, 5))  # F⁻¹ and its work
    # the current point's and the trial's parameters, gradient and information: two
    # buffers each, the trial's copied at an accepted step (no allocation per evaluation,
    # and no array variable rebound in the loop: no reference counts)
    t, trial = np.empty(5), np.empty(5)
    g, g_t = np.empty(5), np.empty(5)
    F, F_t = np.empty((5, 5)), np.empty((5, 5))
    step, last = np.empty(5), np.empty(5)
    for i in range(c):
        fr = free[i]
        for p in range(5):
            t[p] = th[i, p]
        if step_kind == 0:
            nll = _score_whittle1(t, i, fr, ph, x, y, m, lo, hi, n, count, dt, eb, ec, g, F, wv)
        elif step_kind == 2:
            nll = _score_exact1(t, i, fr, m, ph_e, x_e, Y, lo, hi, n, count, dt, wk, eb, ec, g, F)
        else:
            nll = _score_background1(
                t, i, fr, x, y, m, lo, hi, n, count, step_kind == 3, eb, ec, g, F
            )
        evals = 1
        nll_evals = 0
        _inverse5_into(F, ws, wa, Fi)
        steps = 0
        shrink = 0  # quarterings of the current scoring step so far
        k_last = 0  # quarterings of the last accepted step
        converged = False
        last[:] = 0.0
        active = iterations > 0
        while active:
            if shrink > 0:
                for p in range(5):
                    step[p] = 0.25 * last[p]
            else:
                for p in range(5):
                    s = 0.0
                    for q in range(5):
                        s -= Fi[p, q] * g[q]
                    step[p] = s
                scale = 1.0
                for p in range(5):
                    scale = max(scale, abs(step[p]) / lim0[i, p])
                for p in range(5):
                    step[p] /= scale
            last[:] = step
            for p in range(5):
                trial[p] = t[p] + step[p]
            trial[1] = min(max(trial[1], u_lo), u_hi)
            full = True
            if nll_first and step_kind == 0 and shrink < k_last:
                # the last step needed more quarterings than this trial has: the NLL
                # alone first, the gradient and information only if it is accepted
                nll_t = _nll_whittle1(trial, i, ph, x, y, m, lo, hi, n, count, dt, wv)
                nll_evals += 1
                full = nll_t <= nll + 1e-9
            if full:
                if step_kind == 0:
                    nll_t = _score_whittle1(
                        trial, i, fr, ph, x, y, m, lo, hi, n, count, dt, eb, ec, g_t, F_t, wv
                    )
                elif step_kind == 2:
                    nll_t = _score_exact1(
                        trial, i, fr, m, ph_e, x_e, Y, lo, hi, n, count, dt, wk, eb, ec, g_t, F_t
                    )
                else:
                    nll_t = _score_background1(
                        trial, i, fr, x, y, m, lo, hi, n, count, step_kind == 3, eb, ec, g_t, F_t
                    )
                evals += 1
            acc = nll_t <= nll + 1e-9
            again = (not acc) and shrink < backtracks
            small = True
            if acc:
                k_last = shrink
                _inverse5_into(F_t, ws, wa, Fi)
                # the mode's f, ζ, A decide; with none of them free (the background-only
                # fit of detection) the background's own parameters do
                bg_only = not (fr[0] or fr[1] or fr[2])
                for p in range(5 if bg_only else 3):
                    if bg_only and not fr[p]:
                        continue
                    sd = np.sqrt(max(Fi[p, p], 1e-300))
                    if not abs(trial[p] - t[p]) < tol * sd:
                        small = False
                for p in range(5):
                    t[p] = trial[p]
                    g[p] = g_t[p]
                    for q in range(5):
                        F[p, q] = F_t[p, q]
                nll = nll_t
            if shrink == 0:
                steps += 1
            # converged when a full scoring step is below tol of each std (with more than
            # one quartering a shortened one says only that the model is not quadratic
            # that far); when the last quartering increases the NLL too the candidate
            # stays where it is
            converged = small and acc and (shrink == 0 or backtracks == 1)
            done = converged or ((not acc) and not again)
            done = done or ((not again) and steps >= iterations)
            shrink = shrink + 1 if again else 0
            active = not done
        for p in range(5):
            th_out[i, p] = t[p]
        nll_out[i] = nll
        if step_kind != kind:  # the expected information at the result
            _score_background1(t, i, fr, x, y, m, lo, hi, n, count, False, eb, ec, g, F)
        F_out[i] = F
        stats[i, 0] = evals
        stats[i, 1] = steps
        stats[i, 2] = 1 if (iterations > 0 and steps >= iterations and not converged) else 0
        stats[i, 3] = nll_evals
    return th_out, nll_out, F_out, stats


def _stacked(bands: _Bands, exact: bool) -> tuple[np.ndarray, ...]:
    """The groups' band arrays stacked (G, c, J...), padded to the widest band with
    masked ordinates (which add nothing to either likelihood but a constant), and the
    range ``lo .. hi − 1`` (G, c) of each band's unmasked ordinates."""
    G = len(bands.n)
    c = bands.m[0].shape[0]
    J = max(a.shape[1] for a in bands.m)

    def pad(lst, width, fill, dtype):
        if G == 1 and lst[0].shape[1] == width:
            return np.ascontiguousarray(lst[0], dtype=dtype)[None]
        out = np.full((G, c, width), fill, dtype=dtype)
        for gi, a in enumerate(lst):
            out[gi, :, : a.shape[1]] = a
        return out

    ph = pad(bands.ph, J, 1.0, complex)
    x = pad(bands.x, J, 0.0, float)
    y = pad(bands.y, J, 1.0, float)
    m = pad(bands.m, J, 0.0, float)
    if exact:
        R = max(a.shape[2] for a in bands.Y)
        if G == 1:
            Y = np.ascontiguousarray(bands.Y[0], dtype=complex)[None]
            ph_e = np.ascontiguousarray(bands.ph_e[0], dtype=complex)[None]
            x_e = np.ascontiguousarray(bands.x_e[0], dtype=float)[None]
        else:
            Y = np.zeros((G, c, J, R), dtype=complex)
            for gi, a in enumerate(bands.Y):
                Y[gi, :, : a.shape[1], : a.shape[2]] = a
            ph_e = pad(bands.ph_e, J + 2, 1.0, complex)
            x_e = pad(bands.x_e, J + 2, 0.0, float)
    else:
        Y = np.zeros((G, c, 0, 0), dtype=complex)
        ph_e = np.zeros((G, c, 0), dtype=complex)
        x_e = np.zeros((G, c, 0))
    # each band's first and last unmasked ordinate (the whole band when none is)
    on = m > 0
    anyon = on.any(axis=2)
    lo = np.where(anyon, np.argmax(on, axis=2), 0)
    hi = np.where(anyon, J - np.argmax(on[:, :, ::-1], axis=2), J)
    n = np.asarray(bands.n, dtype=np.int64)
    count = np.asarray(bands.count, dtype=float)
    return ph, x, y, m, ph_e, x_e, Y, lo, hi, n, count


_SCORES = {"whittle": 0, "background": 1, "exact": 2}


def _fisher_scoring(
    th: np.ndarray,
    bands: _Bands,
    dt: float,
    bin_hz: np.ndarray,
    free: np.ndarray,
    iterations: int,
    score: str = "whittle",
    tol: float = 0.02,
    stacked: tuple[np.ndarray, ...] | None = None,
    stats: np.ndarray | None = None,
    observed: bool = True,
    nll_first: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fisher scoring per candidate with step limits and step halving on increase.

    Per candidate: at most ``iterations`` scoring steps; a step that increases
    the NLL is retried at a quarter of its length — on the Whittle likelihood
    up to ``_BACKTRACKS`` times (1/4, 1/16, 1/64), on the exact and the
    background-only ones once — and if the last increases it too the candidate
    stays where it is (and stops): the NLL never increases at an accepted step.
    A candidate stops when its actual step is below ``tol`` of each std of the
    mode's f, ζ, A (the background's, for the background-only fit); on the
    Whittle likelihood only a full (not shortened) step counts. ``score``: the likelihood,
    ``"whittle"`` (:func:`_score_whittle`), ``"background"``
    (:func:`_score_background`) or ``"exact"`` (:func:`_score_exact`); the
    whole iteration is compiled (:func:`_scoring_loop`). Returns the
    parameters, NLL and Fisher information (fixed parameters: identity rows).
    ``stacked``: ``_stacked(bands, score == "exact")`` when the caller has it already.
    The background-only fit takes Newton steps on its observed information
    (``observed``, :func:`_background_one`; False: scoring, the loop before h/speedC).
    ln ζ is clamped at its bounds (a projected step there was measured and not kept:
    +40 % Whittle evaluations for NLL gains of median 0.21; docs/benchmarks.md, h/speedC). ``stats``
    (c, 3) or (c, 4) int, when given, receives per candidate the full likelihood
    evaluations, the scoring steps, 1 where the cap of ``iterations`` steps ended the fit
    unconverged and (4th column) the NLL-only ones. ``nll_first`` (Whittle): trials that
    the last accepted step's quarterings predict to be rejected are evaluated for their
    NLL first (:func:`_scoring_loop`; the same path and result; False: the loop before
    h/speedF).
    """
    kind = _SCORES[score]
    lim0 = np.broadcast_to(_STEP_LIMIT, th.shape).copy()
    lim0[:, 0] = 0.3 * bin_hz
    arrays = _stacked(bands, kind == 2) if stacked is None else stacked
    th, nll, F, st = _scoring_loop(
        kind,
        np.ascontiguousarray(th, dtype=float),
        np.ascontiguousarray(free, dtype=float),
        lim0,
        int(iterations),
        float(tol),
        math.log(ZETA_MIN),
        math.log(ZETA_MAX),
        _BACKTRACKS if kind == 0 else 1,
        *arrays,
        float(dt),
        bool(observed),
        bool(nll_first),
    )
    if stats is not None:
        stats[...] = st[:, : stats.shape[1]]
    if kind == 2:  # the exact NLL counts 1 per masked ordinate and window: the cut ones'
        lo, hi, count = arrays[7], arrays[8], arrays[10]
        widths = np.array([mm.shape[1] for mm in bands.m])
        nll = nll + np.sum(count[:, None] * (widths[:, None] - (hi - lo)), axis=0)
    return th, nll, F


_START_OFFSETS = np.linspace(-1.0, 1.0, 5)
_START_ZETAS = np.array([1e-3, 4e-3, 1.6e-2, 6.4e-2])
_START_REFINE = np.array([-0.25, -0.125, 0.125, 0.25])


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def _grid_trials(
    ph: np.ndarray,
    y: np.ndarray,
    m: np.ndarray,
    bg: float,
    f: np.ndarray,
    zeta: np.ndarray,
    n: int,
    dt: float,
    P: int,
    K: np.ndarray,
    la: np.ndarray,
    nll: np.ndarray,
    wk: np.ndarray,
) -> None:
    """Whittle NLL ``nll[:P]`` and log amplitude ``la[:P]`` of the trial modes
    ``(f, zeta)[:P]`` on one candidate's band (ph, y, m (J,)), ``E = A K + bg`` with the
    background held at ``bg`` and A profiled (compiled; work arrays K (J, ≥P), wk (9, ≥P)).

    The kernel is :func:`_kernel_terms`' closed form. Start ``log A = log(max(peak − bg,
    bg) / max K)``; four Newton steps in log A on the gradient ``Σ m (1/E − y/E²) A K``
    and information ``Σ m (A K/E)²``, each step clipped to ±3. The trials are the inner
    (SIMD) index and every sum over the ordinates runs in their order, per trial. The
    final ``Σ m log E`` is ``log bg Σ m + log Π (1 + m A K/bg)`` (one log per trial instead
    of one per ordinate; the sum of logs where the product leaves [1e-300, 1e300]).
    """
    J = ph.size
    for p in range(P):
        zi = zeta[p]
        w0 = 2.0 * np.pi * f[p]
        sq = np.sqrt(1.0 - zi * zi)
        lam = w0 * (-zi + 1j * sq)
        z = np.exp(lam * dt)
        zN = np.exp(lam * (dt * n))
        alpha, _ = _modal_weight_c(zi)
        c1 = (1.0 - zN) / n
        wk[0, p] = z.real
        wk[1, p] = z.imag
        wk[2, p] = c1.real
        wk[3, p] = c1.imag
        wk[4, p] = alpha.real
        wk[5, p] = alpha.imag
        wk[6, p] = 4.0 * zi / w0  # the white part
    for j in range(J):
        phj = ph[j]
        phc = np.conj(phj)
        for p in range(P):
            z = complex(wk[0, p], wk[1, p])
            c1 = complex(wk[2, p], wk[3, p])
            alpha = complex(wk[4, p], wk[5, p])
            tot_s = 0.0j
            for w in (z * phj, z * phc):
                r = _recip(1.0 - w)
                a = w * r
                tot_s += a * (1.0 - c1 * r)
            K[j, p] = dt * (alpha * (1.0 + tot_s)).real + wk[6, p]
    pk = 0.0
    nm = 0.0
    for j in range(J):
        pk = max(pk, y[j] if m[j] > 0 else 0.0)
        nm += m[j]
    for p in range(P):
        kmax = -np.inf
        for j in range(J):
            kmax = max(kmax, K[j, p])
        la[p] = np.log(max(pk - bg, bg) / kmax)
    A, gs, h = wk[6], wk[7], wk[8]
    for _ in range(4):
        for p in range(P):
            A[p] = np.exp(la[p])
            gs[p] = 0.0
            h[p] = 0.0
        for j in range(J):
            mj, yj = m[j], y[j]
            for p in range(P):
                AK = A[p] * K[j, p]
                iE = 1.0 / (AK + bg)
                q = AK * iE  # A K / E
                gs[p] += mj * (1.0 - yj * iE) * q
                h[p] += mj * q * q
        for p in range(P):
            la[p] = la[p] - min(max(gs[p] / max(h[p], 1e-300), -3.0), 3.0)
    prod = gs
    ibg = 1.0 / bg
    for p in range(P):
        A[p] = np.exp(la[p])
        nll[p] = 0.0
        prod[p] = 1.0
    for j in range(J):
        mj, yj = m[j], y[j]
        for p in range(P):
            AK = A[p] * K[j, p]
            nll[p] += mj * (yj / (AK + bg))
            prod[p] *= 1.0 + mj * (AK * ibg)
    lbg = nm * np.log(bg)
    for p in range(P):
        if 1e-300 <= prod[p] <= 1e300:
            nll[p] += lbg + np.log(prod[p])
        else:
            for j in range(J):
                nll[p] += m[j] * np.log(A[p] * K[j, p] + bg)


@njit(cache=True, error_model="numpy")
def _grid_search(
    ph: np.ndarray,
    y: np.ndarray,
    m: np.ndarray,
    fc: np.ndarray,
    bg0: np.ndarray,
    f_off: np.ndarray,
    zetas: np.ndarray,
    refine: np.ndarray,
    n: int,
    dt: float,
) -> np.ndarray:
    """Compiled body of :func:`_grid_start`: per candidate (bands ph, y, m (c, J)) the
    best of the grid ``fc + f_off`` (offsets outer) × ``zetas`` (inner), then of the
    ``refine`` offsets around it at its damping (the first of equal NLLs, as
    ``np.argmin``; the refinement only where strictly better), by :func:`_grid_trials`.
    Returns (c, 5)."""
    c = fc.size
    no, nz = f_off.size, zetas.size
    out = np.zeros((c, 5))
    P1, R = no * nz, refine.size
    Pm = max(P1, R)
    J = m.shape[1]
    ft = np.empty(Pm)
    zt = np.empty(Pm)
    K = np.empty((J, Pm))
    wk = np.empty((9, Pm))
    nll = np.empty(Pm)
    la = np.empty(Pm)
    for i in range(c):
        for a in range(no):
            for b in range(nz):
                ft[a * nz + b] = fc[i] + f_off[a]
                zt[a * nz + b] = zetas[b]
        # the band's unmasked ordinates only: masked ones add exactly 0 to the sums and
        # the peak; the kernel's maximum (the start amplitude's scale) lies at the
        # ordinate nearest the trial frequency, within 1.25 bins of fc, inside the band
        # (its half width is at least 3 bins)
        j0, j1 = 0, J
        while j0 < j1 - 1 and not m[i, j0] > 0:
            j0 += 1
        while j1 > j0 + 1 and not m[i, j1 - 1] > 0:
            j1 -= 1
        phi, yi, mi = ph[i, j0:j1], y[i, j0:j1], m[i, j0:j1]
        _grid_trials(phi, yi, mi, bg0[i], ft, zt, n, dt, P1, K, la, nll, wk)
        b1 = int(np.argmin(nll[:P1]))
        fb, zb, lb, nb = ft[b1], zt[b1], la[b1], nll[b1]
        for r in range(R):
            ft[r] = fb + refine[r]
            zt[r] = zb
        _grid_trials(phi, yi, mi, bg0[i], ft, zt, n, dt, R, K, la, nll, wk)
        b2 = int(np.argmin(nll[:R]))
        if nll[b2] < nb:
            fb, lb = ft[b2], la[b2]
        out[i, 0] = fb
        out[i, 1] = np.log(zb)
        out[i, 2] = lb
        out[i, 3] = np.log(bg0[i])
    return out


def _grid_start(
    bands: _Bands, fc: np.ndarray, bg0: np.ndarray, dt: float, bin_hz: float
) -> np.ndarray:
    """Best (f, ζ) of a grid per candidate, amplitude profiled.

    Coarse to fine: ±1 bin around the peak's log-parabolic position in half
    bins × 4 damping values (0.1, 0.4, 1.6, 6.4 %), then the quarter- and
    eighth-bin neighbours of the best point at its damping (eighth-bin
    resolution around the best point at 24 kernel evaluations per candidate;
    ±1.5 bins, 32 evaluations, found the same optima: on 36 blind records the
    same modes, 3 of 466 frequencies moved, by ≤ 0.1 std; without the 6.4 %
    start one more broad mode was detected at ζ = 2 %). The background is held
    at ``bg0``. Returns start parameters (c, 5) (compiled: :func:`_grid_search`).
    """
    return _grid_search(
        np.ascontiguousarray(bands.ph[0], dtype=complex),
        np.ascontiguousarray(bands.y[0], dtype=float),
        np.ascontiguousarray(bands.m[0], dtype=float),
        np.ascontiguousarray(fc, dtype=float),
        np.ascontiguousarray(bg0, dtype=float),
        _START_OFFSETS * bin_hz,
        _START_ZETAS,
        _START_REFINE * bin_hz,
        int(bands.n[0]),
        float(dt),
    )


_PROFILE_TOL = 1e-10
"""Convergence rule of the ζ profile's inner iteration: stop when half the Newton
decrement (``gᵀ H⁻¹ g / 2``, the NLL decrease the next step predicts; Boyd &
Vandenberghe, Convex Optimization, §9.5.1) is below this. The last steps are 1-D
Newton steps on the background-to-amplitude ratio with the amplitude in closed form
(:func:`_profile_newton`), quadratically convergent: 1e-10 leaves every grid point
within 2e-10 of a 200-step run of the former 2-D iteration, in about 3.6 steps per
point (docs/benchmarks.md, "h/speedG")."""
_PROFILE_CAP = 30  # the most steps per grid point
_PROFILE_HALVINGS = 10  # halvings of a Fisher step that does not lower the NLL
_PROFILE_SCORING = 2  # the first steps: Fisher scoring in (log A, db), as the ML fit
_PROFILE_TAIL = 0.05
"""Relative tolerance of the test for a background running to zero (:func:`_profile_newton`)."""


@njit(cache=True, inline="always")
def _clip(v: float, lo: float, hi: float) -> float:
    """``np.clip`` of a scalar (NaN passes through, as in numpy)."""
    if v < lo:
        return lo
    if v > hi:
        return hi
    return v


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy", inline="always")
def _fisher_group(
    w: np.ndarray, K: np.ndarray, b: np.ndarray, y: np.ndarray, A: float, eb: float
) -> tuple[float, float, float, float, float, float, float]:
    """One group's sums of :func:`_profile_fisher_sums` and its product of E (compiled,
    vectorised: the loop from 0 over whole arrays)."""
    g1 = g2 = h11 = h12 = h22 = s = 0.0
    p = 1.0
    for j in range(K.size):
        AK = A * K[j]
        bg = b[j] * eb
        E = AK + bg
        p *= E
        iE = 1.0 / E
        yiE = y[j] * iE
        s += w[j] * yiE
        q = w[j] * iE
        r = q * (1.0 - yiE)  # w (1/E − y/E²)
        v = q * iE  # w / E²
        vA = v * AK
        g1 += r * AK
        g2 += r * bg
        h11 += vA * AK
        h12 += vA * bg
        h22 += v * bg * bg
    return g1, g2, h11, h12, h22, s, p


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def _log_of_product(p: float, v: np.ndarray) -> float:
    """``log p`` for ``p = Π v``, or ``Σ log v`` where p is outside (1e-300, 1e300)
    (under- or overflow of the product)."""
    if p > 1e-300 and p < 1e300:
        return np.log(p)
    s = 0.0
    for j in range(v.size):
        s += np.log(v[j])
    return s


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy", inline="always")
def _profile_fisher_sums(
    w: np.ndarray,
    K: np.ndarray,
    b: np.ndarray,
    y: np.ndarray,
    gs: np.ndarray,
    cw: np.ndarray,
    la: float,
    db: float,
) -> tuple[float, float, float, float, float, float]:
    """Gradient ``Σ w (1/E − y/E²) (A K, bg)``, information ``Σ w/E² (A K, bg)(A K,
    bg)ᵀ`` (three entries) and NLL ``Σ w (log E + y/E)`` of ``E = A K + b e^{db}`` (A =
    e^{la}) on one grid point's unmasked ordinates (weights w: the group's window count;
    group ``g`` at ``gs[g] .. gs[g+1] − 1``, weight ``cw[g]``). The logs as the log of
    each group's product of E (:func:`_log_of_product`; compiled)."""
    A = np.exp(la)
    eb = np.exp(db)
    if cw.size == 1:
        g1, g2, h11, h12, h22, s, p = _fisher_group(w, K, b, y, A, eb)
        if p > 1e-300 and p < 1e300:
            return g1, g2, h11, h12, h22, s + cw[0] * np.log(p)
        return g1, g2, h11, h12, h22, s + cw[0] * _log_of_product(p, A * K + b * eb)
    G1 = G2 = H11 = H12 = H22 = S = L = 0.0
    for gi in range(cw.size):
        a, e = gs[gi], gs[gi + 1]
        Kg, bg = K[a:e], b[a:e]
        g1, g2, h11, h12, h22, s, p = _fisher_group(w[a:e], Kg, bg, y[a:e], A, eb)
        G1 += g1
        G2 += g2
        H11 += h11
        H12 += h12
        H22 += h22
        S += s
        if p > 1e-300 and p < 1e300:
            L += cw[gi] * np.log(p)
        else:
            L += cw[gi] * _log_of_product(p, A * Kg + bg * eb)
    return G1, G2, H11, H12, H22, S + L


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy", inline="always")
def _profile_ratio_sums(
    w: np.ndarray, K: np.ndarray, b: np.ndarray, y: np.ndarray, r: float
) -> tuple[float, float, float, float, float]:
    """With ``D = K + r b``, ``B = r b``: ``Σ w B/D``, ``Σ w (B/D)²``, ``Σ w y/D``,
    ``Σ w y B/D²``, ``Σ w y B²/D³`` (:func:`_profile_newton`; compiled, vectorised)."""
    T1 = T2 = S0 = S1 = S2 = 0.0
    for j in range(w.size):
        B = r * b[j]
        iD = 1.0 / (K[j] + B)
        q = B * iD
        u = w[j] * y[j] * iD
        T1 += w[j] * q
        T2 += w[j] * q * q
        S0 += u
        S1 += u * q
        S2 += u * q * q
    return T1, T2, S0, S1, S2


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy", inline="always")
def _ratio_group(
    w: np.ndarray, K: np.ndarray, b: np.ndarray, y: np.ndarray, r: float
) -> tuple[float, float, float]:
    """One group's ``Σ w y/D``, ``Σ w`` and ``Π D`` (D = K + r b; compiled, vectorised)."""
    S0 = N = 0.0
    p = 1.0
    for j in range(K.size):
        D = K[j] + r * b[j]
        p *= D
        S0 += w[j] * y[j] / D
        N += w[j]
    return S0, N, p


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy", inline="always")
def _profile_ratio_nll(
    w: np.ndarray,
    K: np.ndarray,
    b: np.ndarray,
    y: np.ndarray,
    gs: np.ndarray,
    cw: np.ndarray,
    r: float,
) -> float:
    """The NLL minimised over the amplitude at ratio r: ``E = s (K + r b)``, ``s = Σ w
    y/D / N`` (N = Σ w), NLL ``= N log s + Σ w log D + N`` (the logs as in
    :func:`_profile_fisher_sums`; compiled)."""
    S0 = L = N = 0.0
    for gi in range(cw.size):
        a, e = gs[gi], gs[gi + 1]
        Kg, bg = K[a:e], b[a:e]
        s0, n, p = _ratio_group(w[a:e], Kg, bg, y[a:e], r)
        S0 += s0
        N += n
        if p > 1e-300 and p < 1e300:
            L += cw[gi] * np.log(p)
        else:
            L += cw[gi] * _log_of_product(p, Kg + r * bg)
    return N * np.log(S0 / N) + L + N


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy", inline="always")
def _profile_edge(
    w: np.ndarray, K: np.ndarray, b: np.ndarray, y: np.ndarray
) -> tuple[float, float]:
    """``∂NLL/∂r`` at r = 0 of :func:`_profile_ratio_nll` (``Σ w b/K − N Σ w y b/K² /
    Σ w y/K``) and the smallest K (compiled)."""
    a0 = a1 = a2 = N = 0.0
    kmin = np.inf
    for j in range(w.size):
        iK = 1.0 / K[j]
        u = w[j] * y[j] * iK
        a0 += w[j] * b[j] * iK
        a1 += u
        a2 += u * b[j] * iK
        N += w[j]
        kmin = min(kmin, K[j])
    return a0 - N * a2 / a1, kmin


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy", inline="always")
def _profile_newton(
    w: np.ndarray,
    K: np.ndarray,
    b: np.ndarray,
    y: np.ndarray,
    gs: np.ndarray,
    cw: np.ndarray,
    la: float,
    cap: int,
    tol: float,
) -> tuple[float, int]:
    """Minimise the NLL of ``E = A K + b e^{db}`` over (la = log A, db) at one grid point
    from ``(la, 0)``. Returns (NLL, steps taken) (compiled).

    First ``_PROFILE_SCORING`` Fisher-scoring steps in (la, db) (as the ML fit: robust
    far from the minimum and, the NLL having several minima along the background at ζ
    far from the ML value, the steps that pick the minimum; each clipped to (±3, ±2)
    and halved, up to ``_PROFILE_HALVINGS`` times, while it does not lower the NLL,
    then the unclipped step scaled into that box, halved likewise; stop when half the
    Newton decrement is below ``tol`` or no step lowers the NLL). Then the exact 1-D
    reduction: ``E = s (K + r b)`` with ``r = e^{db}/A`` has the closed-form optimal
    scale ``s = Σ w y/(K + r b) / N``, and the NLL minimised over s is a function of ρ
    = log r alone (:func:`_profile_ratio_nll`), whose first and second derivatives
    need no logs (:func:`_profile_ratio_sums`). Newton steps on ρ (clipped to ±2;
    where the curvature is not positive, 2 downhill), kept inside the bracket the
    signs of the derivative have set (else bisected), until half the Newton decrement
    is below ``tol``. A background running to zero (ρ → −∞, formerly 16-23 steps of a
    linearly converging walk) is recognised where the NLL is in its exponential tail
    (``f'' ≈ f' ≈ r f_r(0)`` within ``_PROFILE_TAIL``, ``f_r(0) > 0``: r = 0 is the
    minimum) and the NLL taken at r = 0."""
    g1, g2, h11, h12, h22, nll = _profile_fisher_sums(w, K, b, y, gs, cw, la, 0.0)
    db = 0.0
    steps = 0
    for _ in range(_PROFILE_SCORING):
        det = h11 * h22 - h12 * h12
        if not abs(det) > 1e-300:
            det = 1e-300
        d1 = (h22 * g1 - h12 * g2) / det
        d2 = (h11 * g2 - h12 * g1) / det
        if not 0.5 * (g1 * d1 + g2 * d2) > tol:  # converged (or a NaN)
            break
        moved = False
        for way in range(2):  # the clipped step, else the whole one scaled into the box
            if way == 0:
                e1, e2, t = _clip(d1, -3.0, 3.0), _clip(d2, -2.0, 2.0), 1.0
            else:
                e1, e2, t = d1, d2, 1.0 / max(1.0, abs(d1) / 3.0, abs(d2) / 2.0)
            for _h in range(_PROFILE_HALVINGS + 1):
                o = _profile_fisher_sums(w, K, b, y, gs, cw, la - t * e1, db - t * e2)
                if o[5] < nll:
                    moved = True
                    break
                t *= 0.5
            if moved:
                break
        if not moved:
            break
        la -= t * e1
        db -= t * e2
        g1, g2, h11, h12, h22, nll = o
        steps += 1
    N = 0.0
    for j in range(w.size):
        N += w[j]
    rho = db - la
    lo, hi = -np.inf, np.inf  # the bracket: f' < 0 at lo, > 0 at hi
    edge = False
    for _ in range(cap - steps):
        r = np.exp(rho)
        T1, T2, S0, S1, S2 = _profile_ratio_sums(w, K, b, y, r)
        R = S1 / S0
        g = T1 - N * R  # df/dρ
        h = T1 - T2 - N * ((S1 - 2.0 * S2) / S0 + R * R)  # d²f/dρ²
        if g > 0.0:
            hi = rho
            if abs(h - g) < _PROFILE_TAIL * g:
                c0, kmin = _profile_edge(w, K, b, y)
                if kmin > 0.0 and c0 > 0.0 and abs(g - r * c0) < _PROFILE_TAIL * g:
                    edge = True
                    break
        else:
            lo = rho
        if h > 0.0:
            if 0.5 * g * g / h < tol:
                break
            d = _clip(-g / h, -2.0, 2.0)
        else:
            d = -2.0 if g > 0.0 else 2.0
        new = rho + d
        if not (new > lo and new < hi):
            if lo > -np.inf and hi < np.inf:
                new = 0.5 * (lo + hi)
            else:
                new = rho + (-2.0 if g > 0.0 else 2.0)
        rho = new
        steps += 1
        if not np.isfinite(rho):
            break
    return _profile_ratio_nll(w, K, b, y, gs, cw, 0.0 if edge else np.exp(rho)), steps


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def _profile_kernel(
    pc: np.ndarray,
    ps: np.ndarray,
    f: float,
    z: np.ndarray,
    n: int,
    dt: float,
    out: np.ndarray,
    k0: int,
) -> None:
    """``_kernel_terms`` (K only) of one frequency f at the dampings z (G,) on the
    ordinates ``ph = pc + i ps`` (J,), into ``out[:, k0 : k0 + J]``: the same closed form
    in real arithmetic, the two reciprocals by one division (vectorised; compiled)."""
    J = pc.size
    w0 = 2.0 * np.pi * f
    for g in range(z.size):
        zi = z[g]
        lam = w0 * (-zi + 1j * np.sqrt(1.0 - zi * zi))
        zz = np.exp(lam * dt)
        zN = np.exp(lam * (dt * n))
        alpha, _ = _modal_weight_c(zi)
        c1 = (1.0 - zN) / n
        zr, zm = zz.real, zz.imag
        cr, cm = c1.real, c1.imag
        ar, am = alpha.real * dt, alpha.imag * dt
        base = ar + 4.0 * zi / w0
        for j in range(J):
            # w = z ph and z conj(ph); r = 1/(1 − w); Σ over both of w r (1 − c1 r)
            u1, u2, v1, v2 = zr * pc[j], zm * ps[j], zr * ps[j], zm * pc[j]
            wr1, wi1, wr2, wi2 = u1 - u2, v1 + v2, u1 + u2, v2 - v1
            dr1, dr2 = 1.0 - wr1, 1.0 - wr2
            n1 = dr1 * dr1 + wi1 * wi1
            n2 = dr2 * dr2 + wi2 * wi2
            inv = 1.0 / (n1 * n2)
            q1, q2 = n2 * inv, n1 * inv
            rr1, ri1, rr2, ri2 = dr1 * q1, wi1 * q1, dr2 * q2, wi2 * q2
            a_r1, a_i1 = wr1 * rr1 - wi1 * ri1, wr1 * ri1 + wi1 * rr1
            a_r2, a_i2 = wr2 * rr2 - wi2 * ri2, wr2 * ri2 + wi2 * rr2
            t_r1, t_i1 = 1.0 - (cr * rr1 - cm * ri1), -(cr * ri1 + cm * rr1)
            t_r2, t_i2 = 1.0 - (cr * rr2 - cm * ri2), -(cr * ri2 + cm * rr2)
            acc_r = a_r1 * t_r1 - a_i1 * t_i1 + a_r2 * t_r2 - a_i2 * t_i2
            acc_i = a_r1 * t_i1 + a_i1 * t_r1 + a_r2 * t_i2 + a_i2 * t_r2
            out[g, k0 + j] = base + ar * acc_r - am * acc_i


@njit(cache=True, fastmath=_FASTMATH, error_model="numpy")
def _profile_rows(
    th: np.ndarray,
    grid: np.ndarray,
    ph: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    m: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    n: np.ndarray,
    count: np.ndarray,
    dt: float,
    cap: int,
    tol: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Compiled body of :func:`_profile_zeta` on the stacked bands (:func:`_stacked`),
    candidate by candidate: the groups' unmasked ordinates (masked ones add exactly 0
    to every sum) gathered into flat arrays, weighted by their group's window count,
    the periodogram and the background divided by their weighted mean (the NLL then
    lower by N log of it, added back; the products of :func:`_profile_fisher_sums`
    near 1), the kernel of the candidate's G grid points there
    (:func:`_profile_kernel`), then the iteration in (log A, background offset) to
    convergence (:func:`_profile_newton`), each grid point started from the ML
    amplitude moved by ``log(max(ζ, res) / max(ζ_ml, res))`` (the peak height ∝ A / ζ
    is kept; res the bin's resolution in ζ) and the ML background. (Starting from the
    neighbouring grid point's optimum needs fewer steps but, the NLL in (log A, db)
    having several minima at ζ far from the ML value, can end in a higher one:
    measured in docs/benchmarks.md, h/zprof.) Returns the profile NLL and the steps
    taken, (c, G) each."""
    c, G = grid.shape
    NG = n.size
    prof = np.empty((c, G))
    steps = np.zeros((c, G), dtype=np.int64)
    Jt = 0
    for i in range(c):
        Ji = 0
        for gi in range(NG):
            for j in range(lo[gi, i], hi[gi, i]):
                if m[gi, i, j] > 0:
                    Ji += 1
        Jt = max(Jt, Ji)
    Ka = np.empty((G, Jt))
    ba, wa, ya = np.empty(Jt), np.empty(Jt), np.empty(Jt)
    pc, ps = np.empty(Jt), np.empty(Jt)
    gs = np.zeros(NG + 1, dtype=np.int64)
    for i in range(c):
        res = 1.0 / (2 * np.pi * th[i, 0] * n[0] * dt)
        zml = np.exp(th[i, 1])
        k = 0
        sy = sw = 0.0
        for gi in range(NG):
            for j in range(lo[gi, i], hi[gi, i]):
                if m[gi, i, j] > 0:
                    ba[k] = np.exp(th[i, 3] + th[i, 4] * x[gi, i, j])
                    wa[k] = count[gi]
                    ya[k] = y[gi, i, j]
                    pc[k] = ph[gi, i, j].real
                    ps[k] = ph[gi, i, j].imag
                    sy += count[gi] * y[gi, i, j]
                    sw += count[gi]
                    k += 1
            gs[gi + 1] = k
        J = k
        scale = sy / sw if sy > 0.0 else 1.0
        for j in range(J):
            ba[j] /= scale
            ya[j] /= scale
        for gi in range(NG):
            _profile_kernel(
                pc[gs[gi] : gs[gi + 1]], ps[gs[gi] : gs[gi + 1]], th[i, 0], grid[i],
                n[gi], dt, Ka, gs[gi],
            )  # fmt: skip
        w, b, yy = wa[:J], ba[:J], ya[:J]
        shift = sw * np.log(scale)
        for g in range(G):
            la = th[i, 2] + np.log(max(grid[i, g], res) / max(zml, res)) - np.log(scale)
            nll, steps[i, g] = _profile_newton(
                w, Ka[g, :J], b, yy, gs, count, la, cap, tol
            )  # fmt: skip
            prof[i, g] = nll + shift
    return prof, steps


def _profile_zeta(
    th: np.ndarray,
    bands: _Bands,
    dt: float,
    grid: np.ndarray,
    stacked: tuple[np.ndarray, ...] | None = None,
    cap: int = _PROFILE_CAP,
    tol: float = _PROFILE_TOL,
) -> np.ndarray:
    """Profile negative Whittle log-likelihood (c, G) of ζ on each candidate's ``grid`` (c, G).

    At each ζ the amplitude and the background level are re-optimised to convergence
    in (log A, background offset): two Fisher-scoring steps, halved while they do not
    lower the NLL, then Newton steps on the log ratio of background to amplitude with
    the amplitude in closed form, until half the Newton decrement is below ``tol`` (the
    NLL then within about ``tol`` of the point's minimum) or after ``cap`` steps
    (:func:`_profile_newton`, :func:`_profile_rows`). The frequency and the
    background slope stay at their ML values (their information is nearly orthogonal
    to ζ's for a symmetric peak). ``stacked``: ``_stacked(bands, False)`` when the
    caller has it.
    """
    st = _stacked(bands, False) if stacked is None else stacked
    ph, x, y, m, _, _, _, lo, hi, n, count = st
    return _profile_rows(
        np.ascontiguousarray(th, dtype=float),
        np.ascontiguousarray(grid, dtype=float),
        ph, x, y, m, lo, hi, n, count, float(dt), int(cap), float(tol),
    )[0]  # fmt: skip


PROFILE_END_ROUNDS = 2
"""Rounds of :func:`_refine_profile_ends`: the profile evaluated at its interval ends
as read from the grid, which then join the grid."""


def _refine_profile_ends(
    zgrid: np.ndarray,
    prof: np.ndarray,
    nll: np.ndarray,
    loc: np.ndarray,
    th: np.ndarray,
    su: np.ndarray,
    bands: _Bands,
    dt: float,
    stacked: tuple[np.ndarray, ...] | None,
) -> tuple[np.ndarray, np.ndarray]:
    """The ζ grid and profile with the 95 % interval's ends and the 99 % upper end added,
    :data:`PROFILE_END_ROUNDS` times: each round reads the ends off the grid
    (:func:`_profile_summary`), evaluates the profile there (the candidates ``loc``
    fitted in their own bands, :func:`_profile_zeta`; the others' quadratic in ln ζ of
    std ``su``) and merges the points into the grid, so that the ends are bracketed
    ever more closely. Why: the grid's core spans ±4 Fisher stds of ln ζ in 7 points,
    and where the profile is one-sided the Fisher std is large (the core up to ±6 in
    ln ζ, a step of 2): read off that grid, the 95 % upper end of the benchmark's
    mode 1 blocks lay below the truth in 8-11 % of them instead of 2.5 %
    (bench/zeta_bias_study.py, docs/diagnosis.md *h/zbias*)."""
    for _ in range(PROFILE_END_ROUNDS):
        s = _profile_summary(zgrid, prof, nll)
        new = np.stack([s[:, 0], np.where(s[:, 1] > 0.0, s[:, 1], s[:, 0]), s[:, 2]], axis=1)
        new = np.clip(new, ZETA_MIN, ZETA_MAX)
        pn = 0.5 * ((np.log(new) - th[:, 1:2]) / su) ** 2
        if loc.size:
            pn[loc] = _profile_zeta(th[loc], bands, dt, new[loc], stacked)
        zgrid = np.concatenate([zgrid, new], axis=1)
        prof = np.concatenate([prof, pn], axis=1)
        order = np.argsort(zgrid, axis=1, kind="stable")
        zgrid = np.take_along_axis(zgrid, order, axis=1)
        prof = np.take_along_axis(prof, order, axis=1)
    return zgrid, prof


@njit(cache=True)
def _half_power_width(f: np.ndarray, y: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Half-power bandwidth (c,) of band spectra y (c, J), linear interpolation; NaN if open.

    Per row: the largest unmasked ordinate k (the first of equal ones), the nearest
    unmasked ordinates on either side below half of it, and the frequencies where the
    straight line from each to its neighbour towards k crosses the half level (compiled).
    """
    c, J = y.shape
    out = np.full(c, np.nan)
    for i in range(c):
        k = 0
        top = -np.inf
        for j in range(J):
            v = y[i, j] if m[i, j] > 0 else -np.inf
            if v > top:
                top, k = v, j
        half = 0.5 * top
        left, right = -1, J
        for j in range(k - 1, -1, -1):
            if m[i, j] > 0 and y[i, j] < half:
                left = j
                break
        for j in range(k + 1, J):
            if m[i, j] > 0 and y[i, j] < half:
                right = j
                break
        if left < 0 or right >= J:
            continue
        i0, i1 = min(left, J - 2), min(left, J - 2) + 1
        y0, y1 = y[i, i0], y[i, i1]
        fl = f[i, i0] + (half - y0) / (y1 - y0 if y1 != y0 else 1.0) * (f[i, i1] - f[i, i0])
        i1 = max(right, 1)
        i0 = i1 - 1
        y0, y1 = y[i, i0], y[i, i1]
        fr = f[i, i0] + (half - y0) / (y1 - y0 if y1 != y0 else 1.0) * (f[i, i1] - f[i, i0])
        out[i] = fr - fl
    return out


_FASTMATH_SHORT = _FASTMATH - {"reassoc"}
"""Fast-math flags without reassociation, for loops of a few iterations: reassociation
lets LLVM vectorise the reductions, whose set-up and tails cost more than they save over
2-15 terms (:func:`_dominant_pair`: 15 -> 9 us per 16 x 16 matrix)."""


@njit(cache=True, fastmath=_FASTMATH_SHORT)
def _dominant_pair(H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two eigenpairs of largest |λ| of a small symmetric matrix ``H`` (p, p):
    (λ (2,), V (p, 2)), ``|λ₀| >= |λ₁|`` (compiled; the 16 × 16 LAPACK ``eigh`` of
    :func:`_ssi_order2` cost ~22 µs per band, mostly call overhead and the p − 2
    eigenvectors it does not use).

    Householder tridiagonalisation ``H = Q T Qᵀ`` (Golub & Van Loan, *Matrix
    Computations*, 4th ed., Alg. 8.3.1, reflectors kept), implicit symmetric QR
    steps with the Wilkinson shift on T (Alg. 8.3.2; deflation when
    ``|e_k| <= ε (|d_k| + |d_{k+1}|)``), the Givens rotations recorded, and only
    the two eigenvectors wanted formed: ``z = G₁ G₂ … G_m e_i`` (the rotations
    applied last first), then ``v = Q z``. The eigenvalues carry LAPACK's backward
    error (``ε ||H||``); the vectors' signs are arbitrary.
    """
    p = H.shape[0]
    A = H.copy()
    vs = np.zeros((p, p))
    betas = np.zeros(p)
    q = np.zeros(p)
    for k in range(p - 2):
        xn = 0.0
        for a in range(k + 1, p):
            xn += A[a, k] * A[a, k]
        xn = np.sqrt(xn)
        alpha = -xn if A[k + 1, k] >= 0 else xn
        vv = 0.0
        for a in range(k + 1, p):
            vs[k, a] = A[a, k]
        vs[k, k + 1] -= alpha
        for a in range(k + 1, p):
            vv += vs[k, a] * vs[k, a]
        if not vv > 0.0:
            continue  # the column is already reduced
        beta = 2.0 / vv
        betas[k] = beta
        # A ← P A P on the trailing block, P = I − β v vᵀ: A − v wᵀ − w vᵀ,
        # w = q − (β qᵀv / 2) v, q = β A v
        for a in range(k + 1, p):
            sa = 0.0
            for b in range(k + 1, p):
                sa += A[a, b] * vs[k, b]
            q[a] = beta * sa
        qv = 0.0
        for a in range(k + 1, p):
            qv += q[a] * vs[k, a]
        for a in range(k + 1, p):
            q[a] -= 0.5 * beta * qv * vs[k, a]
        for a in range(k + 1, p):
            for b in range(k + 1, p):
                A[a, b] -= vs[k, a] * q[b] + q[a] * vs[k, b]
        A[k + 1, k] = alpha
        A[k, k + 1] = alpha
    d = np.empty(p)
    e = np.zeros(p)
    for a in range(p):
        d[a] = A[a, a]
    for a in range(p - 1):
        e[a] = A[a + 1, a]
    # implicit QR on T (d, e), rotations recorded as (plane k, c, s)
    cap = 30 * p * p
    rk = np.empty(cap, dtype=np.int64)
    rc = np.empty(cap)
    rs = np.empty(cap)
    nr = 0
    eps = 2.220446049250313e-16
    h = p - 1
    sweeps = 0
    while h > 0 and sweeps < 30 * p:
        if abs(e[h - 1]) <= eps * (abs(d[h - 1]) + abs(d[h])):
            e[h - 1] = 0.0
            h -= 1
            continue
        lo = h - 1
        while lo > 0 and abs(e[lo - 1]) > eps * (abs(d[lo - 1]) + abs(d[lo])):
            lo -= 1
        sweeps += 1
        dd = 0.5 * (d[h - 1] - d[h])
        b = e[h - 1]
        r = np.sqrt(dd * dd + b * b)
        mu = d[h] - b * b / (dd + (r if dd >= 0 else -r))
        x = d[lo] - mu
        z = e[lo]
        for k in range(lo, h):
            r = np.sqrt(x * x + z * z)
            if r > 0.0:
                c, s = x / r, z / r
            else:
                c, s = 1.0, 0.0
            if k > lo:
                e[k - 1] = r
            dk, dk1, ek = d[k], d[k + 1], e[k]
            d[k] = c * c * dk + 2.0 * c * s * ek + s * s * dk1
            d[k + 1] = s * s * dk - 2.0 * c * s * ek + c * c * dk1
            e[k] = c * s * (dk1 - dk) + (c * c - s * s) * ek
            if k < h - 1:
                x = e[k]
                z = s * e[k + 1]
                e[k + 1] = c * e[k + 1]
            rk[nr], rc[nr], rs[nr] = k, c, s
            nr += 1
    i0, i1 = 0, -1
    for a in range(1, p):
        if abs(d[a]) > abs(d[i0]):
            i0 = a
    for a in range(p):
        if a != i0 and (i1 < 0 or abs(d[a]) > abs(d[i1])):
            i1 = a
    lam = np.array([d[i0], d[i1]])
    V = np.zeros((p, 2))
    V[i0, 0] = 1.0
    V[i1, 1] = 1.0
    for t in range(nr - 1, -1, -1):
        k, c, s = rk[t], rc[t], rs[t]
        for col in range(2):
            a, b = V[k, col], V[k + 1, col]
            V[k, col] = c * a - s * b
            V[k + 1, col] = s * a + c * b
    for k in range(p - 3, -1, -1):
        beta = betas[k]
        if beta == 0.0:
            continue
        for col in range(2):
            t = 0.0
            for a in range(k + 1, p):
                t += vs[k, a] * V[a, col]
            t *= beta
            for a in range(k + 1, p):
                V[a, col] -= t * vs[k, a]
    return lam, V


@njit(cache=True, fastmath=_FASTMATH_SHORT, inline="always")
def _orthonormal2(z0: np.ndarray, z1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> bool:
    """(q0, q1) = an orthonormal basis of (z0, z1) (modified Gram-Schmidt, twice);
    False where the pair is (numerically) dependent."""
    p = z0.size
    for a in range(p):
        q0[a] = z0[a]
        q1[a] = z1[a]
    for _ in range(2):
        n0 = 0.0
        for a in range(p):
            n0 += q0[a] * q0[a]
        n0 = np.sqrt(n0)
        if not n0 > 0.0:
            return False
        i0 = 1.0 / n0
        d = 0.0
        for a in range(p):
            q0[a] *= i0
            d += q0[a] * q1[a]
        n1 = 0.0
        for a in range(p):
            q1[a] -= d * q0[a]
            n1 += q1[a] * q1[a]
        n1 = np.sqrt(n1)
        if not n1 > 1e-8:
            return False
        i1 = 1.0 / n1
        for a in range(p):
            q1[a] *= i1
    return True


_SUBSPACE_TOL = 1e-14
"""Convergence of :func:`_dominant_pair_fast`: the Ritz pairs' residual ``||H V − V Λ||``
at most this times ``||H||_F`` (the floor of double arithmetic is a few 1e-16)."""
_SUBSPACE_ITER = 40


@njit(cache=True, fastmath=_FASTMATH_SHORT)
def _dominant_pair_fast(H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_dominant_pair` by subspace iteration where it converges and is certified,
    else by it (compiled; 8.0 -> 3.5 us per 16 x 16 SSI Hankel matrix).

    Two vectors (start: H's first two columns, which lie near the dominant pair's plane
    when the band carries a mode) multiplied by H and re-orthonormalised, with the 2 × 2
    Rayleigh-Ritz pairs (a Jacobi rotation) until their residual is below
    :data:`_SUBSPACE_TOL` ``||H||_F`` (8 iterations on average on the SSI bands: the
    ratio of the third |λ| to the second is 0.01-0.1 there). The pair is the dominant
    one when the rest of the spectrum cannot hold an |λ| as large:
    ``||H||_F² − λ₀² − λ₁² < min(λ₀², λ₁²)`` (else, or without convergence, the full
    tridiagonal QR). The same values as :func:`_dominant_pair` to rounding (vectors up
    to sign; the SSI poles do not depend on either).
    """
    p = H.shape[0]
    hn2 = 0.0
    for a in range(p):
        for b in range(p):
            hn2 += H[a, b] * H[a, b]
    hn = np.sqrt(hn2)
    z0 = np.empty(p)
    z1 = np.empty(p)
    q0 = np.empty(p)
    q1 = np.empty(p)
    for a in range(p):
        z0[a] = H[a, 0]
        z1[a] = H[a, 1]
    V = np.empty((p, 2))
    ok = p >= 3 and _orthonormal2(z0, z1, q0, q1)
    for _ in range(_SUBSPACE_ITER if ok else 0):
        for a in range(p):
            z0[a] = 0.0
            z1[a] = 0.0
        for b in range(p):  # Z = H Q by the columns of H (its rows: H is symmetric)
            u0, u1 = q0[b], q1[b]
            for a in range(p):
                z0[a] += H[b, a] * u0
                z1[a] += H[b, a] * u1
        t00 = 0.0
        t01 = 0.0
        t10 = 0.0
        t11 = 0.0
        for a in range(p):
            t00 += q0[a] * z0[a]
            t01 += q0[a] * z1[a]
            t10 += q1[a] * z0[a]
            t11 += q1[a] * z1[a]
        t01 = 0.5 * (t01 + t10)
        th = 0.5 * np.arctan2(2.0 * t01, t00 - t11)
        c, s = np.cos(th), np.sin(th)
        l0 = t00 * c * c + 2.0 * t01 * c * s + t11 * s * s
        l1 = t00 * s * s - 2.0 * t01 * c * s + t11 * c * c
        r = 0.0
        for a in range(p):
            v0 = c * q0[a] + s * q1[a]
            v1 = -s * q0[a] + c * q1[a]
            w0 = c * z0[a] + s * z1[a]
            w1 = -s * z0[a] + c * z1[a]
            V[a, 0] = v0
            V[a, 1] = v1
            r += (w0 - l0 * v0) ** 2 + (w1 - l1 * v1) ** 2
        if np.sqrt(r) <= _SUBSPACE_TOL * hn:
            if not hn2 - l0 * l0 - l1 * l1 < min(l0 * l0, l1 * l1):
                break  # not certified the dominant pair
            if abs(l1) > abs(l0):
                for a in range(p):
                    V[a, 0], V[a, 1] = V[a, 1], V[a, 0]
                return np.array([l1, l0]), V
            return np.array([l0, l1]), V
        if not _orthonormal2(z0, z1, q0, q1):
            break
    return _dominant_pair(H)


@njit(cache=True)
def _ssi_order2(
    spec: np.ndarray, k: np.ndarray, d: np.ndarray, n: int, p: int, dt: float, fc: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Order-2 covariance SSI per band (compiled; :func:`_ssi_crosscheck`): frequency and
    damping of the pole nearest ``fc`` (s,) from the band spectra ``spec`` at the 2N-grid
    ordinates ``k`` (s, K), lags decimated by ``d`` (s,), ``p`` block rows."""
    s_, K = spec.shape
    L = 2 * p - 1
    f_out = np.full(s_, np.nan)
    z_out = np.full(s_, np.nan)
    for i in range(s_):
        r = np.zeros(L)
        for j in range(K):
            if spec[i, j] == 0.0:
                continue
            th = np.pi * k[i, j] * d[i] / n
            c1 = np.cos(th)
            prev, cur = 1.0, c1  # cos(0 θ), cos(1 θ): Chebyshev recurrence in the lag
            for q in range(L):
                r[q] += spec[i, j] * cur
                prev, cur = cur, 2.0 * c1 * cur - prev
        for q in range(L):
            lag = d[i] * (q + 1)
            r[q] /= n * (1.0 - lag / n)
        H = np.empty((p, p))
        for a in range(p):
            for b in range(p):
                H[a, b] = r[a + b]
        lam_h, V = _dominant_pair_fast(H)
        O = np.empty((p, 2))
        for col in range(2):
            sv = np.sqrt(abs(lam_h[col]))
            for a in range(p):
                O[a, col] = V[a, col] * sv
        # the 2 × 2 normal equations O₁ᵀO₁, O₁ᵀO₂ (sums in row order; BLAS's call cost
        # more than these 4 × 15 products)
        G = np.zeros((2, 2))
        B = np.zeros((2, 2))
        for a in range(p - 1):
            for u in range(2):
                for v in range(2):
                    G[u, v] += O[a, u] * O[a, v]
                    B[u, v] += O[a, u] * O[a + 1, v]
        det_g = G[0, 0] * G[1, 1] - G[0, 1] * G[1, 0]
        if not det_g > 1e-15 * G[0, 0] * G[1, 1]:
            continue  # O₁ of rank < 2 (no band signal): no pole
        Ad = np.empty((2, 2))
        Ad[0] = (G[1, 1] * B[0] - G[0, 1] * B[1]) / det_g
        Ad[1] = (G[0, 0] * B[1] - G[1, 0] * B[0]) / det_g
        tr = Ad[0, 0] + Ad[1, 1]
        det = Ad[0, 0] * Ad[1, 1] - Ad[0, 1] * Ad[1, 0]
        root = np.sqrt(complex(0.25 * tr * tr - det))
        best = np.inf
        for mu in (0.5 * tr + root, 0.5 * tr - root):
            lam = np.log(mu) / (d[i] * dt)
            fr = abs(lam) / (2 * np.pi)
            zr = -lam.real / abs(lam)
            score = abs(fr - fc[i]) + 1e9 * (zr <= 0) + 1e9 * (lam.imag < 0)
            if score < best:
                best = score
                f_out[i] = fr
                z_out[i] = zr
    return f_out, z_out


@njit(cache=True)
def _ssi_band_spectra(
    corr: np.ndarray, rows: np.ndarray, lo: np.ndarray, hi: np.ndarray, n: int, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """The tapered band spectra (s, K) and their 2N-grid ordinates k (s, K) of
    :func:`_ssi_crosscheck` (compiled; the same arithmetic as its former numpy form):
    band i is ``corr[rows[i]]`` at ``k_lo .. k_hi`` (``k_lo = max(1, ⌈lo/bin⌉)``,
    ``k_hi = min(n − 1, ⌊hi/bin⌋)``, bin = 1/(2NΔt)) times the Tukey taper
    ``sin²(π/2 · min(1, min(t, 1 − t)/0.25))``, ``t`` the position in [lo, hi]; the
    rows padded with zeros (at the next ordinates) to the widest band."""
    s_ = lo.size
    bin2 = 1.0 / (2 * n * dt)
    k_lo = np.empty(s_, dtype=np.int64)
    k_hi = np.empty(s_, dtype=np.int64)
    width = 0
    for i in range(s_):
        k_lo[i] = max(1, int(np.ceil(lo[i] / bin2)))
        k_hi[i] = min(n - 1, int(np.floor(hi[i] / bin2)))
        width = max(width, k_hi[i] - k_lo[i])
    K = max(1, width + 1)
    spec = np.empty((s_, K))
    k = np.empty((s_, K), dtype=np.int64)
    for i in range(s_):
        span = hi[i] - lo[i]
        for j in range(K):
            kk = k_lo[i] + j
            k[i, j] = kk
            if kk > k_hi[i]:
                spec[i, j] = 0.0
                continue
            t = min(max((kk * bin2 - lo[i]) / span, 0.0), 1.0)
            edge = min(max(min(t, 1.0 - t) / 0.25, 0.0), 1.0)
            spec[i, j] = corr[rows[i], min(kk, n)] * np.sin(0.5 * np.pi * edge) ** 2
    return spec, k


def _ssi_crosscheck(
    groups: list[_Group], axis_idx: np.ndarray, fc: np.ndarray, half_band: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Covariance-driven SSI (order 2) on each mode's band-limited averaged correlation.

    The correlation (NExT) is the inverse transform of the averaged periodogram on
    the 2N zero-padded grid times a Tukey band (flat over the middle 50 %, cosine
    edges), unbiased by ``1/(1 − |k|/N)``, at the lags of the block-Hankel matrix only
    (``r_k = (1/N) Σ_j S_j cos(π j k/N)`` over the band's ordinates: the band is away
    from 0 and Nyquist). The lags are decimated to keep the band inside the decimated
    Nyquist; 16 block rows. The Hankel matrix of a scalar correlation is symmetric,
    so its SVD is its eigendecomposition (singular values |λ|); the observability
    matrix of order 2 is ``O = V₂ |λ|^½``, ``A = O₁⁺ O₂`` by the 2 × 2 normal
    equations, and the poles are A's eigenvalues (closed form; :func:`_ssi_order2`).
    """
    g = groups[0]
    n = g.n
    c = fc.size
    nf = np.full(c, np.nan)
    zf = np.full(c, np.nan)
    d = np.maximum(1, np.floor(0.4 / (dt * (fc + half_band)))).astype(int)
    p = 16
    sel = np.nonzero(d * (2 * p - 1) < n)[0]  # the largest lag must lie in the record
    if sel.size:
        lo, hi = fc[sel] - half_band[sel], fc[sel] + half_band[sel]
        spec, k = _ssi_band_spectra(
            g.corr, np.ascontiguousarray(axis_idx[sel], dtype=np.int64), lo, hi, n, dt
        )
        nf[sel], zf[sel] = _ssi_order2(spec, k, d[sel], n, p, dt, fc[sel])
    bad = ~(np.abs(nf - fc) < half_band) | ~(zf > 0)
    nf[bad], zf[bad] = np.nan, np.nan
    return nf, zf


# ---------------------------------------------------------------------------
# the public entry point


def _join_contiguous(ws: list[np.ndarray], start_s: Sequence[float], dt: float) -> list[np.ndarray]:
    """Join windows that follow each other without a gap (one record)."""
    st = np.asarray(start_s, dtype=float).ravel()
    if st.size != len(ws) or not np.all(np.isfinite(st)):
        raise ModelInputError("start_s", f"need {len(ws)} finite start times, got {st.size}")
    order = np.argsort(st, kind="stable")
    runs: list[list[np.ndarray]] = []
    end = -np.inf
    for i in order:
        if runs and abs(st[i] - end) < 0.5 * dt:
            runs[-1].append(ws[i])
        else:
            runs.append([ws[i]])
        end = st[i] + ws[i].shape[1] * dt
    return [np.concatenate(r, axis=1) for r in runs]


def identify_modes(
    windows: Sequence[np.ndarray],
    sample_rate_hz: float,
    axes: Sequence[str],
    *,
    n_modes: int | None = None,
    f_max_hz: float | None = None,
    prior_hz: Sequence[float] | None = None,
    start_s: Sequence[float] | None = None,
    prior_rel_std: float | None = None,
) -> Identification:
    """Identify the cable's modal frequencies and damping, with standard deviations.

    Parameters
    ----------
    windows: arrays ``(n_axes, n_samples)`` [m/s²], one per window (lengths may differ).
    sample_rate_hz: sample rate [Hz].
    axes: axis name of each row.
    n_modes: identify modes n = 1..n_modes (default: every harmonic below f_max).
    f_max_hz: upper end of the band (default 0.4 × sample rate).
    prior_hz: predicted frequencies of modes 1, 2, ... (e.g. the model's); the
        search for mode n is centred on ``s·prior_hz[n-1]`` instead of ``n f0``,
        with the series' common factor ``s`` found in the spectrum
        (:func:`prior_scale`: the prior gives the shape, the data the scale).
    start_s: start time of each window [s]. Windows that follow each other
        without a gap (next start = this start + its duration, within half a
        sample) are one record and are joined; all others are treated as
        independent (their log-likelihoods add). Without it every window is
        independent.
    prior_rel_std: the prior's common relative 1σ (e.g. the calibrated model's
        frequency uncertainty; 0 < x ≤ 0.2, needs ``prior_hz``). Where an axis's
        modes overlap and are too broad for the series fit on the record alone
        (ζ of several per cent: the Cramér–Rao bound of f0 is then about the
        prior's own spread), the series is fitted with the prior's f0 as a
        Gaussian term of this std (``frequency_source = "series_prior"``,
        :func:`model.harmonic_series.series_joint_fit`). Without it nothing changes.

    Raises
    ------
    ModelInputError
        For unusable input (see :func:`check_window`), NaN/inf samples,
        unequal axes, bad axis names, a bad prior.
    """
    ws, axes = _validated(windows, axes)
    n_input = len(ws)
    window_s_in = ws[0].shape[1] / sample_rate_hz if sample_rate_hz else 0.0
    if not (isinstance(sample_rate_hz, (int, float)) and math.isfinite(sample_rate_hz)):
        raise ModelInputError("sample_rate_hz", f"must be a finite number, got {sample_rate_hz!r}")
    fs = float(sample_rate_hz)
    if f_max_hz is None:
        f_max_hz = 0.4 * fs if fs > 0 else 1.0
    prior = None
    if prior_hz is not None:
        prior = np.asarray(prior_hz, dtype=float).ravel()
        if prior.size == 0 or np.any(~np.isfinite(prior)) or np.any(prior <= 0):
            raise ModelInputError("prior_hz", "must be positive finite frequencies")
    if prior_rel_std is not None:
        if prior is None:
            raise ModelInputError("prior_rel_std", "needs prior_hz (a std of which prior?)")
        ok = isinstance(prior_rel_std, (int, float)) and not isinstance(prior_rel_std, bool)
        if not ok or not (math.isfinite(prior_rel_std) and 0.0 < prior_rel_std <= 0.2):
            raise ModelInputError(
                "prior_rel_std", f"must be a number in (0, 0.2], got {prior_rel_std!r}"
            )
        prior_rel_std = float(prior_rel_std)
    if n_modes is not None and not (isinstance(n_modes, int) and n_modes >= 1):
        raise ModelInputError("n_modes", f"must be an integer >= 1, got {n_modes!r}")
    f_low = float(prior[0]) if prior is not None else 1.0
    for n in sorted({w.shape[1] for w in ws}):
        check_window(fs, n, f_low_hz=f_low, f_high_hz=f_max_hz)
    dt = 1.0 / fs
    joined = None
    if start_s is not None:
        runs = _join_contiguous(ws, start_s, dt)
        if len(runs) < len(ws):
            joined = _groups(runs, dt, dft=False, corr=False)
    groups = _groups(ws, dt, dft=joined is None)
    freq, psd = _combined_psd(groups)
    n_win = n_input
    window_s = window_s_in

    if prior is not None:
        targets = prior * prior_scale(freq, psd, prior[prior <= f_max_hz])
        f0 = float(_median(targets / np.arange(1, targets.size + 1)))
    else:
        f0 = _harmonic_fundamental(freq, psd, f_max_hz, n_win)
        if f0 is None:
            return Identification((), METHOD, freq, psd, axes, n_win, window_s, fs, None)
        targets = f0 * np.arange(1, int(f_max_hz / f0) + 1)
    if n_modes is not None:
        targets = targets[:n_modes]
    targets = targets[targets <= f_max_hz]
    if targets.size == 0:
        return Identification((), METHOD, freq, psd, axes, n_win, window_s, fs, f0)

    modes = _fit_modes(
        groups, axes, targets, f0, dt, joined, series=prior is not None,
        f_prior=prior if prior_rel_std is not None else None, prior_rel_std=prior_rel_std,
    )  # fmt: skip
    f0_fit = series_fundamental_hz(modes)
    if f0_fit is not None:  # the measured series' f0, not the search's (or the prior's)
        f0 = f0_fit
    return Identification(tuple(modes), METHOD, freq, psd, axes, n_win, window_s, fs, f0)


def series_fundamental_hz(modes: Sequence[IdentifiedMode]) -> float | None:
    """f0 of the harmonic series ``f_n = n f0`` fitted to identified modes.

    Weighted least squares with weights ``1/σ_n²``: ``f0 = Σ n f_n/σ_n² / Σ n²/σ_n²``
    (``σ_n`` = ``frequency_std_hz``). It is the measured series' spacing; sag (mode 1
    in-plane) and bending (``f_n/n`` rising with n, REFERENCES §1.2) make the single
    modes depart from it. ``None`` when no mode has a finite positive std.
    """
    rows = [
        (m.n, m.frequency_hz, m.frequency_std_hz)
        for m in modes
        if m.frequency_std_hz is not None
        and math.isfinite(m.frequency_std_hz)
        and m.frequency_std_hz > 0
    ]
    if not rows:
        return None
    n, f, s = (np.array(c, dtype=float) for c in zip(*rows, strict=True))
    w = 1.0 / s**2
    return float(np.sum(w * n * f) / np.sum(w * n * n))


BROAD_ZETA = 0.015
"""Median single-mode damping above which the modes are fitted jointly (overlapping peaks)."""


_JOINT_START_ZETAS = (0.02, 0.08)
"""Damping ratios (all modes alike) from which the joint fit is started; the best fit wins."""


@njit(cache=True, error_model="numpy")
def _lu_solve_into(a: np.ndarray, b: np.ndarray) -> None:
    """``a⁻¹ b`` into ``b`` by LU with partial pivoting (LAPACK ``getf2``'s order: pivot,
    row swap, column scaled, rank-one update; then the two triangular solves); ``a``
    (p, p) destroyed. For the joint fit's small equilibrated, ridged systems (no LAPACK
    call: its copies and checks cost more than the elimination at p ≤ 30)."""
    p = a.shape[0]
    for k in range(p):
        piv = k
        big = abs(a[k, k])
        for r in range(k + 1, p):
            if abs(a[r, k]) > big:
                big = abs(a[r, k])
                piv = r
        if piv != k:
            for q in range(p):
                a[k, q], a[piv, q] = a[piv, q], a[k, q]
            b[k], b[piv] = b[piv], b[k]
        d = 1.0 / a[k, k]
        for r in range(k + 1, p):
            a[r, k] *= d
        for r in range(k + 1, p):
            t = a[r, k]
            for q in range(k + 1, p):
                a[r, q] -= t * a[k, q]
    for r in range(p):
        t = b[r]
        for q in range(r):
            t -= a[r, q] * b[q]
        b[r] = t
    for r in range(p - 1, -1, -1):
        t = b[r]
        for q in range(r + 1, p):
            t -= a[r, q] * b[q]
        b[r] = t / a[r, r]


@njit(cache=True)
def _solve1(F: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Compiled :func:`_solve` of one system (the same scaling and ridge; the elimination
    :func:`_lu_solve_into`)."""
    s, Fs = _equilibrated(F)
    x = g * s
    _lu_solve_into(Fs, x)
    return x * s


@njit(cache=True)
def _joint_nll_into(
    p: np.ndarray,
    P: np.ndarray,
    ph: np.ndarray,
    xm: np.ndarray,
    y: np.ndarray,
    M: float,
    n: int,
    dt: float,
    u_lo: float,
    u_hi: float,
    modes: np.ndarray,
    E0: np.ndarray,
    A: np.ndarray,
    E: np.ndarray,
    bg: np.ndarray,
    Kk: np.ndarray,
    dKf: np.ndarray,
    dKu: np.ndarray,
) -> float:
    """Whittle NLL of the joint model at ``x = P p`` (``x = [f, ln ζ, ln A, b0, b1]``,
    ln ζ clipped to the search range): ``M Σ (ln E + y/E)``, ``E = E0 + Σ_{i ∈ modes}
    A_i K_i + background`` (``E0`` the other modes' sum, held: :func:`_joint_lm`);
    the modes' A, E, the background and the modes' kernel terms
    (:func:`_kernel_terms_into`) for :func:`_joint_derivs` are written into the buffers
    ``A`` (nm,), ``E``, ``bg`` (J,), ``Kk``, ``dKf``, ``dKu`` (nm, J): :func:`_joint_lm`
    reuses them from trial to trial (a trial's are read, if it is accepted, before the
    next overwrites them)."""
    K_ = ph.shape[0]
    J = ph.shape[1]
    nm = modes.size
    x = np.dot(P, p)
    for i in range(K_, 2 * K_):
        x[i] = min(max(x[i], u_lo), u_hi)
    f = np.empty(nm)
    z = np.empty(nm)
    for m in range(nm):
        f[m] = x[modes[m]]
        z[m] = math.exp(x[K_ + modes[m]])
        A[m] = math.exp(x[2 * K_ + modes[m]])
    _kernel_terms_into(ph, modes, f, z, n, dt, True, Kk, dKf, dKu)
    b0 = x[3 * K_]
    b1 = x[3 * K_ + 1]
    for j in range(J):
        bg[j] = math.exp(b0 + b1 * xm[j])
    E[:] = E0
    for m in range(nm):
        for j in range(J):
            E[j] += A[m] * Kk[m, j]
    s = 0.0
    for j in range(J):
        E[j] = max(E[j] + bg[j], 1e-300)
        s += math.log(E[j]) + y[j] / E[j]
    return M * s


@njit(cache=True)
def _joint_nll(
    p: np.ndarray,
    P: np.ndarray,
    ph: np.ndarray,
    xm: np.ndarray,
    y: np.ndarray,
    M: float,
    n: int,
    dt: float,
    u_lo: float,
    u_hi: float,
    modes: np.ndarray,
    E0: np.ndarray,
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_joint_nll_into` into new arrays: the NLL and the modes' A, E, the
    background and the modes' kernel terms (for :func:`_joint_derivs`)."""
    nm = modes.size
    J = ph.shape[1]
    A = np.empty(nm)
    E = np.empty(J)
    bg = np.empty(J)
    Kk = np.empty((nm, J))
    dKf = np.empty((nm, J))
    dKu = np.empty((nm, J))
    nll = _joint_nll_into(p, P, ph, xm, y, M, n, dt, u_lo, u_hi, modes, E0, A, E, bg, Kk, dKf, dKu)
    return nll, A, E, bg, Kk, dKf, dKu


@njit(cache=True)
def _joint_derivs_into(
    cp: np.ndarray,
    ri: np.ndarray,
    rv: np.ndarray,
    xm: np.ndarray,
    y: np.ndarray,
    M: float,
    A: np.ndarray,
    E: np.ndarray,
    bg: np.ndarray,
    Kk: np.ndarray,
    dKf: np.ndarray,
    dKu: np.ndarray,
    cols: np.ndarray,
    modes: np.ndarray,
    K_: int,
    qv: np.ndarray,
    w: np.ndarray,
    pos: np.ndarray,
    Dw: np.ndarray,
    g: np.ndarray,
    F: np.ndarray,
) -> None:
    """Gradient ``M Σ_j d_j (1 − y_j/E_j)`` and expected information ``M Σ_j d_j d_jᵀ``
    of :func:`_joint_nll` in p, ``d_j = Pᵀ ∂E_j/E_j`` (``∂E`` over x; P by its
    nonzeros, column by column: ``cp``, ``ri``, ``rv``), so that the information is
    one product of the (np, J) array instead of ``Pᵀ (D Dᵀ) P``; only the entries of
    the parameters ``cols`` (the others zero: the held parameters of a fit), with the
    kernel terms of ``modes`` only (the rows the other modes' parameters reach).

    Into ``g`` (np,) and ``F`` (np, np), with the work arrays ``qv``, ``w`` (J,),
    ``pos`` (K,) and ``Dw`` (at least ncols·J) (:func:`_joint_lm`'s, allocated once per
    fit; :func:`_joint_derivs`: new ones)."""
    J = E.size
    for j in range(J):
        q = 1.0 / E[j]
        qv[j] = q
        w[j] = 1.0 - y[j] * q
    pos[:] = -1  # a mode's row in the kernel terms
    for m in range(modes.size):
        pos[modes[m]] = m
    nc = cols.size
    # the rows of D = ∂E/E the parameters reach, formed where they are summed (no
    # (3K+2, J) array; the same products in the same order: the same numbers)
    Dp = Dw[: nc * J].reshape((nc, J))
    Dp[:] = 0.0
    for a in range(nc):
        c = cols[a]
        for k in range(cp[c], cp[c + 1]):
            v = rv[k]
            i = ri[k]
            if i == 3 * K_:
                for j in range(J):
                    Dp[a, j] += v * (bg[j] * qv[j])
            elif i == 3 * K_ + 1:
                for j in range(J):
                    Dp[a, j] += v * (bg[j] * xm[j] * qv[j])
            else:
                m = pos[i % K_]
                if m < 0:
                    continue  # a held mode's row: zero
                t = i // K_
                X = dKf if t == 0 else (dKu if t == 1 else Kk)
                Am = A[m]
                for j in range(J):
                    Dp[a, j] += v * (Am * qv[j] * X[m, j])
    gs = np.dot(Dp, w) * M
    Fs = np.dot(Dp, Dp.T) * M
    g[:] = 0.0
    F[:] = 0.0
    for a in range(nc):
        g[cols[a]] = gs[a]
        for b in range(nc):
            F[cols[a], cols[b]] = Fs[a, b]


@njit(cache=True)
def _joint_derivs(
    cp: np.ndarray,
    ri: np.ndarray,
    rv: np.ndarray,
    xm: np.ndarray,
    y: np.ndarray,
    M: float,
    A: np.ndarray,
    E: np.ndarray,
    bg: np.ndarray,
    Kk: np.ndarray,
    dKf: np.ndarray,
    dKu: np.ndarray,
    cols: np.ndarray,
    modes: np.ndarray,
    K_: int,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_joint_derivs_into` into new arrays: the gradient and information."""
    J = E.size
    npar = cp.size - 1
    g = np.empty(npar)
    F = np.empty((npar, npar))
    _joint_derivs_into(
        cp, ri, rv, xm, y, M, A, E, bg, Kk, dKf, dKu, cols, modes, K_, np.empty(J),
        np.empty(J), np.empty(K_, dtype=np.int64), np.empty(cols.size * J), g, F,
    )  # fmt: skip
    return g, F


@njit(cache=True)
def _joint_eval(
    p, P, cp, ri, rv, ph, xm, y, M, n, dt, u_lo, u_hi, prior_i, prior_m, prior_sd
) -> tuple[float, np.ndarray, np.ndarray]:  # fmt: skip
    """NLL, gradient and information of the joint model in ``p`` (:class:`_JointScore`)."""
    K_ = ph.shape[0]
    every = np.arange(K_)
    nll, A, E, bg, Kk, dKf, dKu = _joint_nll(
        p, P, ph, xm, y, M, n, dt, u_lo, u_hi, every, np.zeros(ph.shape[1])
    )
    g, F = _joint_derivs(
        cp, ri, rv, xm, y, M, A, E, bg, Kk, dKf, dKu, np.arange(cp.size - 1), every, K_
    )
    for q in range(prior_i.size):
        z = (p[prior_i[q]] - prior_m[q]) / prior_sd[q]
        nll = nll + 0.5 * z * z
        g[prior_i[q]] += z / prior_sd[q]
        F[prior_i[q], prior_i[q]] += 1.0 / prior_sd[q] ** 2
    return nll, g, F


@njit(cache=True)
def _solve_active_into(
    F: np.ndarray,
    g: np.ndarray,
    act: np.ndarray,
    lam: float,
    wa: np.ndarray,
    wb: np.ndarray,
    ws: np.ndarray,
    wx: np.ndarray,
    x: np.ndarray,
) -> None:
    """:func:`_solve_active` into ``x`` (k,), with the work arrays ``wa``, ``wb`` (k²,)
    and ``ws``, ``wx`` (k,) (the LM loop's, allocated once per fit): the same
    operations as :func:`_solve1` of the active block (its scaling :func:`_equilibrated_into`,
    its elimination :func:`_lu_solve_into`)."""
    na = act.size
    Fs = wa[: na * na].reshape((na, na))
    xs = wx[:na]
    for a in range(na):
        xs[a] = g[act[a]]
        for b in range(na):
            Fs[a, b] = F[act[a], act[b]]
        if lam > 0.0:
            Fs[a, a] = Fs[a, a] + lam * max(Fs[a, a], 1e-300)
    sv = ws[:na]
    Fe = wb[: na * na].reshape((na, na))
    _equilibrated_into(Fs, sv, Fe)
    for a in range(na):
        xs[a] = xs[a] * sv[a]
    _lu_solve_into(Fe, xs)
    x[:] = 0.0
    for a in range(na):
        x[act[a]] = xs[a] * sv[a]


@njit(cache=True)
def _solve_active(F: np.ndarray, g: np.ndarray, act: np.ndarray, lam: float) -> np.ndarray:
    """The LM system ``(F_a + λ diag(F_a)) x = g`` over the active parameters ``act``
    (the held ones get 0): :func:`_solve1` of the active block; the same as the masked
    full system ``F·act·actᵀ + diag(1 − act)``, which is block-diagonal
    (:func:`_solve_active_into` into new arrays)."""
    k = g.size
    x = np.empty(k)
    _solve_active_into(
        F, g, act, lam, np.empty(k * k), np.empty(k * k), np.empty(k), np.empty(k), x
    )
    return x


REFIT_STOP_NATS = 1e-3
"""A refit (:func:`_levenberg_marquardt` with ``refit``) also stops when its last
:data:`REFIT_STOP_STEPS` accepted steps lowered the NLL by less than this in all
(``stop_nats``; 0: only the predicted-decrease stop, as a long reference). Where a
parameter heads for a floor at which the NLL flattens (a vanishing amplitude, a damping
below the resolution, a background under the modes) its scoring step grows as its
sensitivity falls and keeps the predicted decrease ``gᵀF⁻¹g`` of order one: that stop
is never reached there. Chosen on seeds 100-105 of the peer records, not seed 0."""

REFIT_STOP_STEPS = 3


@njit(cache=True)
def _refit_step_into(
    F: np.ndarray, g: np.ndarray, act: np.ndarray, lam: float, lim: np.ndarray,
    p: np.ndarray, lo: np.ndarray, hi: np.ndarray, wa: np.ndarray, wb: np.ndarray,
    ws: np.ndarray, wx: np.ndarray, x: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """The LM step of a refit: the damped scoring step over the active parameters ``act``
    with each component that would pass its step limit ``lim`` or its bound held there
    and the others re-solved given it (the minimum of the damped quadratic model with
    those components fixed), repeated until none passes; instead of scaling the whole
    step down to its largest component's limit (one weakly determined parameter, an
    amplitude or a damping heading for its floor, then slows every other). Its solves
    :func:`_solve_active_into` with the work arrays ``wa``, ``wb``, ``ws``, ``wx`` and
    ``x`` (:func:`_refit_step`: new ones)."""
    k = g.size
    fixed = np.zeros(k, dtype=np.bool_)
    d = np.zeros(k)
    step = np.zeros(k)
    g2 = np.empty(k)
    for _ in range(act.size + 1):
        nr = 0
        rest = np.empty(act.size, dtype=np.int64)
        for i in act:
            if not fixed[i]:
                rest[nr] = i
                nr += 1
        rest = rest[:nr]
        for i in range(k):
            t = g[i]
            for j in act:
                if fixed[j]:
                    t += F[i, j] * d[j]
            g2[i] = t
        if nr > 0:
            _solve_active_into(F, g2, rest, lam, wa, wb, ws, wx, x)
            for i in range(k):
                step[i] = -x[i]
        else:
            step[:] = 0.0
        for j in act:
            if fixed[j]:
                step[j] = d[j]
        new = False
        for i in rest:
            t = step[i]
            held = abs(t) > lim[i]
            if held:
                t = lim[i] if t > 0 else -lim[i]
            if p[i] + t < lo[i]:
                t = lo[i] - p[i]
                held = True
            elif p[i] + t > hi[i]:
                t = hi[i] - p[i]
                held = True
            if held:
                d[i] = t
                fixed[i] = True
                new = True
        if not new:
            break
    return step


@njit(cache=True)
def _refit_step(
    F: np.ndarray, g: np.ndarray, act: np.ndarray, lam: float, lim: np.ndarray,
    p: np.ndarray, lo: np.ndarray, hi: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """:func:`_refit_step_into` with new work arrays."""
    k = g.size
    return _refit_step_into(
        F, g, act, lam, lim, p, lo, hi, np.empty(k * k), np.empty(k * k), np.empty(k),
        np.empty(k), np.empty(k),
    )  # fmt: skip


@njit(cache=True)
def _joint_lm(
    p, lim, lo, hi, free, iterations, refit, stop_nats, P, cp, ri, rv, ph, xm, y, M, n, dt,
    u_lo, u_hi, prior_i, prior_m, prior_sd,
) -> tuple[np.ndarray, float, np.ndarray, bool]:  # fmt: skip
    """Compiled body of :func:`_levenberg_marquardt` on a :class:`_JointScore`. Only the
    free parameters' gradient and information are formed (the others are held), a
    rejected trial's not at all, and the steps are solved over the active block. The
    evaluations and solves write into arrays allocated once per call
    (:func:`_joint_nll_into`, :func:`_joint_derivs_into`, :func:`_solve_active_into`,
    :func:`_refit_step_into`: the same operations as their allocating forms).
    ``refit``: the steps of :func:`_refit_step`, the damping updated by the ratio of the
    actual to the predicted decrease (Nielsen's rule, never raised on an accepted step),
    and the stop in nats ``stop_nats`` (:data:`REFIT_STOP_NATS`; none when 0) too."""
    k = p.size
    K_, J = ph.shape
    fm = free.astype(np.float64)
    cols = np.nonzero(free)[0]
    # the modes no free parameter reaches keep their kernel rows: summed once (E0)
    moving = np.zeros(K_, dtype=np.bool_)
    for c in cols:
        for q in range(cp[c], cp[c + 1]):
            if ri[q] < 3 * K_:
                moving[ri[q] % K_] = True
    inside = True
    for i in range(k):
        if not free[i] and not (lo[i] <= p[i] <= hi[i]):
            inside = False  # the first trial's clip would move a held parameter
    if not inside:
        moving[:] = True
    modes = np.nonzero(moving)[0]
    E0 = np.zeros(J)
    if modes.size < K_:
        held = np.nonzero(~moving)[0]
        x = np.dot(P, p)
        f = np.empty(held.size)
        z = np.empty(held.size)
        for m in range(held.size):
            f[m] = x[held[m]]
            z[m] = math.exp(min(max(x[K_ + held[m]], u_lo), u_hi))
        Kh = _kernel_terms_rows(ph, held, f, z, n, dt, False)[0]
        for m in range(held.size):
            a = math.exp(x[2 * K_ + held[m]])
            for j in range(J):
                E0[j] += a * Kh[m, j]
    # the evaluations' buffers (:func:`_joint_nll_into`)
    nm = modes.size
    A = np.empty(nm)
    E = np.empty(J)
    bg = np.empty(J)
    Kk = np.empty((nm, J))
    dKf = np.empty((nm, J))
    dKu = np.empty((nm, J))
    nll = _joint_nll_into(p, P, ph, xm, y, M, n, dt, u_lo, u_hi, modes, E0, A, E, bg, Kk, dKf, dKu)
    # the derivatives' (:func:`_joint_derivs_into`)
    qv = np.empty(J)
    wv = np.empty(J)
    pos = np.empty(K_, dtype=np.int64)
    Dw = np.empty(cols.size * J)
    gr = np.empty(k)
    F = np.empty((k, k))
    _joint_derivs_into(
        cp, ri, rv, xm, y, M, A, E, bg, Kk, dKf, dKu, cols, modes, K_, qv, wv, pos, Dw, gr, F
    )
    for q in range(prior_i.size):
        z = (p[prior_i[q]] - prior_m[q]) / prior_sd[q]
        nll = nll + 0.5 * z * z
        gr[prior_i[q]] += z / prior_sd[q]
        F[prior_i[q], prior_i[q]] += 1.0 / prior_sd[q] ** 2
    # the solves' work arrays (:func:`_solve_active_into`)
    wa = np.empty(k * k)
    wb = np.empty(k * k)
    ws = np.empty(k)
    wx = np.empty(k)
    xw = np.empty(k)
    lam = 1e-3
    nu = 2.0
    accepted = False
    gains = np.full(REFIT_STOP_STEPS, np.inf)
    n_acc = 0
    for _ in range(iterations):
        ia = np.empty(k, dtype=np.int64)
        na = 0
        for i in range(k):
            out = (p[i] <= lo[i] and gr[i] > 0) or (p[i] >= hi[i] and gr[i] < 0)
            if free[i] and not out:
                ia[na] = i
                na += 1
        act = ia[:na]
        ga = np.zeros(k)
        for i in act:
            ga[i] = gr[i]
        # converged when the full scoring step would gain less than 0.005 in NLL
        if accepted:
            _solve_active_into(F, ga, act, 0.0, wa, wb, ws, wx, xw)
            if np.dot(ga, xw) < 1e-2:
                break
        if refit and n_acc >= REFIT_STOP_STEPS and np.sum(gains) < stop_nats:
            break
        if refit:
            step = _refit_step_into(F, ga, act, lam, lim, p, lo, hi, wa, wb, ws, wx, xw)
        else:
            _solve_active_into(F, ga, act, lam, wa, wb, ws, wx, xw)
            step = -xw
            big = 1.0
            for i in range(k):
                big = max(big, abs(step[i]) / lim[i])
            step /= big
        trial = np.minimum(np.maximum(p + step, lo), hi)
        nll_t = _joint_nll_into(
            trial, P, ph, xm, y, M, n, dt, u_lo, u_hi, modes, E0, A, E, bg, Kk, dKf, dKu
        )
        for q in range(prior_i.size):
            z = (trial[prior_i[q]] - prior_m[q]) / prior_sd[q]
            nll_t = nll_t + 0.5 * z * z
        if not nll_t <= nll + 1e-9:
            if refit:
                lam *= nu
                nu *= 2.0
            else:
                lam *= 10.0
            if lam > 1e4:
                break
            continue
        if refit:
            st = trial - p
            pred = -(np.dot(ga, st) + 0.5 * np.dot(st, np.dot(F, st)))
            rho = (nll - nll_t) / pred if pred > 0.0 else 0.0
            fac = min(max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3), 1.0)
            gains[n_acc % REFIT_STOP_STEPS] = nll - nll_t
            n_acc += 1
        _joint_derivs_into(
            cp, ri, rv, xm, y, M, A, E, bg, Kk, dKf, dKu, cols, modes, K_, qv, wv, pos, Dw, gr,
            F,
        )  # fmt: skip
        for q in range(prior_i.size):
            z = (trial[prior_i[q]] - prior_m[q]) / prior_sd[q]
            gr[prior_i[q]] += z / prior_sd[q]
            F[prior_i[q], prior_i[q]] += 1.0 / prior_sd[q] ** 2
        p, nll = trial, nll_t
        accepted = True
        if refit:
            lam = max(fac * lam, 1e-7)
            nu = 2.0
        else:
            lam = max(0.1 * lam, 1e-7)
    Fo = np.empty((k, k))
    for i in range(k):
        for j in range(k):
            Fo[i, j] = F[i, j] * fm[i] * fm[j] + ((1.0 - fm[i]) if i == j else 0.0)
    return p, nll, Fo, accepted


def _snr_db(log_a: float, k_peak: float, log_bg: float) -> float:
    """``10 log10(A K / exp(log_bg))`` [dB], at least -120 dB, computed in logs: finite
    for any finite ``log_bg`` (a background fitted below exp's range, ``exp(log_bg) =
    0``, gives a large finite SNR, not a division by zero)."""
    if not k_peak > 0.0:
        return -120.0
    return max(10.0 * (log_a + math.log(k_peak) - log_bg) / math.log(10.0), -120.0)


def _nonzeros(P: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The nonzeros of ``P`` column by column: column pointers, rows, values."""
    cols, rows = np.nonzero(P.T)
    return np.searchsorted(cols, np.arange(P.shape[1] + 1)), rows, P[rows, cols]


@dataclass(frozen=True)
class _JointScore:
    """The joint model of K modes over one band as a score ``s(p) -> (nll, g, F)``.

    ``x = P p`` with ``x = [f (K), ln ζ (K), ln A (K), b0, b1]`` (ln ζ clipped to the
    search range), ``E_j = Σ_i A_i K_N(f_j; f_i, ζ_i) + exp(b0 + b1 x_j)``; optional
    independent Gaussian priors, ``p[prior_i[q]] ~ N(prior_m[q], prior_sd[q]²)`` (empty
    tuples: none). Compiled (:func:`_joint_eval`; :func:`_levenberg_marquardt` runs
    :func:`_joint_lm` on it).
    """

    P: np.ndarray
    ph: np.ndarray
    xm: np.ndarray
    y: np.ndarray
    M: float
    n: int
    dt: float
    prior_i: tuple[int, ...] = ()
    prior_m: tuple[float, ...] = ()
    prior_sd: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "_nz", _nonzeros(self.P))
        pr = (
            np.array(self.prior_i, dtype=np.int64),
            np.array(self.prior_m, dtype=float),
            np.array(self.prior_sd, dtype=float),
        )
        object.__setattr__(self, "_pr", pr)

    def args(self) -> tuple:
        cp, ri, rv = self._nz
        return (
            self.P, cp, ri, rv, self.ph, self.xm, self.y, self.M, self.n, self.dt,
            math.log(ZETA_MIN), math.log(ZETA_MAX), *self._pr,
        )  # fmt: skip

    def __call__(self, p: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        return _joint_eval(np.ascontiguousarray(p, dtype=float), *self.args())

    def transformed(self, T: np.ndarray, priors: Sequence[tuple[int, float, float]] = ()):
        """The same score in ``p'`` with ``p = T p'`` (exact: the map is linear), and
        independent Gaussian priors ``(index, mean, std)`` on ``p'``."""
        pi = tuple(int(q[0]) for q in priors)
        pm = tuple(float(q[1]) for q in priors)
        ps = tuple(float(q[2]) for q in priors)
        P = np.ascontiguousarray(self.P @ T)
        return _JointScore(P, self.ph, self.xm, self.y, self.M, self.n, self.dt, pi, pm, ps)


def _levenberg_marquardt(
    score: _JointScore,
    p: np.ndarray,
    lim: np.ndarray,
    bounds: tuple[np.ndarray, np.ndarray],
    free: np.ndarray,
    iterations: int = 60,
    refit: bool = False,
    stop_nats: float = REFIT_STOP_NATS,
) -> tuple[np.ndarray, float, np.ndarray, bool]:
    """Minimise ``score(p) -> (nll, gradient, Fisher)`` by Levenberg-Marquardt (Fisher
    scoring with an adaptive ridge ``λ diag(F)``), steps limited to ``lim``, parameters
    kept within ``bounds`` (a parameter at its bound that the gradient pushes outwards
    is held for that step: projected steps); parameters with ``free`` false stay put.
    Stops when a full scoring step would lower the NLL by less than 0.005. Returns the
    parameters, NLL, Fisher information (of the free parameters) and whether any step
    was accepted. Compiled (:func:`_joint_lm`) on a :class:`_JointScore`.

    ``refit`` (the nested likelihood ratios' refits,
    :func:`~model.harmonic_series._nested_lr`): a component that would pass its limit
    or bound is held there and the rest re-solved (:func:`_refit_step`) instead of the
    whole step scaled down, the damping follows the gain ratio, and it also stops when
    its last :data:`REFIT_STOP_STEPS` accepted steps gained less than ``stop_nats`` in
    all (:data:`REFIT_STOP_NATS`)."""
    lo, hi = bounds
    c = np.ascontiguousarray
    q, nll, F, accepted = _joint_lm(
        c(p, dtype=float), c(lim, dtype=float), c(lo, dtype=float), c(hi, dtype=float),
        c(free, dtype=np.bool_), int(iterations), bool(refit), float(stop_nats), *score.args(),
    )  # fmt: skip
    return q, float(nll), F, bool(accepted)


def _joint_score(
    L: np.ndarray,
    ph: np.ndarray,
    xm: np.ndarray,
    y: np.ndarray,
    M: int,
    n: int,
    dt: float,
    sel: np.ndarray | None = None,
) -> _JointScore:
    """Whittle NLL, gradient and Fisher information of the joint model of K modes.

    ``E_j = Σ_i A_i K_N(f_j; f_i, ζ_i) + exp(b0 + b1 x_j)`` with ``ln ζ = L q``
    (``L`` (K, nq): the identity for one ζ per mode, ``[1, ln(f_i/f_ref)]`` for a
    power law), in the parameters ``r = [f (K), ln A (K), q (nq), b0, b1]``; over
    the ordinates ``sel`` only, when given. Returns the score ``s(r) -> (nll, g, F)``
    (:class:`_JointScore`, compiled).
    """
    if sel is not None:
        ph, xm, y = ph[:, sel], xm[sel], y[sel]
    K_, nq = L.shape
    Jr = np.zeros((3 * K_ + 2, 2 * K_ + nq + 2))
    Jr[:K_, :K_] = np.eye(K_)
    Jr[K_ : 2 * K_, 2 * K_ : 2 * K_ + nq] = L
    Jr[2 * K_ : 3 * K_, K_ : 2 * K_] = np.eye(K_)
    Jr[3 * K_ :, 2 * K_ + nq :] = np.eye(2)
    c = np.ascontiguousarray
    return _JointScore(
        Jr, c(ph, dtype=complex), c(xm, dtype=float), c(y, dtype=float), float(M), int(n),
        float(dt),
    )  # fmt: skip


def _joint_fit(
    g: _Group,
    cand_n: np.ndarray,
    cand_a: np.ndarray,
    th: np.ndarray,
    f_start: np.ndarray,
    f0: float,
    dt: float,
    f_local: np.ndarray | None = None,
    series: bool = False,
    f_prior: np.ndarray | None = None,
    prior_rel_std: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Joint debiased-Whittle fit of all modes of each axis over one band (overlapping modes).

    ``E_j = Σ_i A_i K_N(f_j; f_i, ζ_i) + exp(b0 + b1 x_j)`` over
    [min f − f0/2, max f + f0/2]: the other modes' tails are modelled, not
    absorbed into a local background. Stage 1: the damping as a power law over
    the axis, ``ln ζ_i = q0 + q1 ln(f_i/f_ref)`` (two damping parameters instead
    of K: robust when the peaks overlap; constant, mass- and stiffness-like
    damping are all power laws), Levenberg-Marquardt from every start of
    :data:`_JOINT_START_ZETAS` (f at ``f_local`` where the local fits found the
    mode, else at the target; A from the smoothed spectrum), eight steps each,
    the start of least NLL then on to convergence. Stage 2: one ζ per mode,
    from there. Each frequency is held within ±max(2 %, 1.5 bins) of its
    target (the search window of the local fits). Each mode's detection
    statistic is the nested likelihood ratio against the same fit without it
    (both refitted over the ordinates between its neighbours, the neighbours and
    the background free: :func:`~model.harmonic_series._nested_lr`, ≥ 0).
    Returns parameters (c, 5), var(f), var(ln ζ) and the likelihood ratio per candidate.
    A mode at its frequency bound, or on an axis whose fit accepts no step at all (not
    converged: the start values are guesses, not estimates), gets infinite variances and
    a zero likelihood ratio (never reported).

    With ``series`` (a prior was given: the modes' places are known) and three
    or more modes on the axis, the same model with the frequencies on the
    cable's series ``f_n = n f0 (1 + B n²)`` is fitted too
    (:func:`model.harmonic_series.series_joint_fit`); where the data do not
    reject it against the free fit (likelihood ratio, χ² with K − 2 dof) it
    replaces the free fit on that axis, its frequencies' variances through
    (f0, B), its modes flagged in the fifth returned array (then detected at
    :data:`~model.harmonic_series.DETECTION_LR_SERIES`).

    With ``prior_rel_std`` (``f_prior``: the unscaled prior frequency of each
    candidate) an axis whose series fit is refused as too broad is fitted again
    with the prior's f0 in the likelihood (:func:`_series_instead`); the sixth
    returned array is then each such mode's data share (NaN elsewhere).
    """
    c = th.shape[0]
    th_out = th.copy()
    var_f = np.full(c, np.inf)
    var_u = np.full(c, np.inf)
    lr_out = np.zeros(c)
    src = np.zeros(c, dtype=bool)
    share = np.full(c, np.nan)
    bin_g = 1.0 / (g.n * dt)
    nyq = 0.5 / dt
    u_lo, u_hi = math.log(ZETA_MIN), math.log(ZETA_MAX)
    for a in np.unique(cand_a):
        idx = np.nonzero(cand_a == a)[0]
        idx = idx[np.argsort(cand_n[idx])]
        K_ = idx.size
        f_lo = max(2 * bin_g, f_start[idx].min() - 0.5 * f0)
        f_hi = min(nyq - 2 * bin_g, f_start[idx].max() + 0.5 * f0)
        j = np.arange(math.ceil(f_lo / bin_g), math.floor(f_hi / bin_g) + 1)
        fj = j * bin_g
        y = g.mean_I[a, j]
        ph = np.broadcast_to(np.exp(1j * 2 * np.pi * fj * dt), (K_, j.size))
        xm = (fj - 0.5 * (f_lo + f_hi)) / (0.5 * (f_hi - f_lo))
        f_t = f_start[idx]
        fb = np.maximum(0.02 * f_t, 1.5 * bin_g)
        f_s = f_t.copy()
        if f_local is not None:  # start from the local fits' estimates where they found one
            fl = f_local[idx]
            ok = np.isfinite(fl) & (np.abs(fl - f_t) < 0.5 * fb)
            f_s[ok] = fl[ok]
        ys = uniform_filter1d(y, max(1, round(0.1 / bin_g)), mode="nearest")
        bg0 = float(np.percentile(ys, 10))
        pk = np.interp(f_s, fj, ys)
        M = g.count

        # ln ζ = L q: stage 1 a power law over the axis, ln ζ_i = q0 + q1 ln(f_i / f_ref)
        # (robust with overlapping peaks: two damping parameters instead of K), stage 2
        # every mode its own ζ (L = I), started from stage 1
        xl = np.log(f_t / math.exp(np.mean(np.log(f_t))))
        L_pow = np.stack([np.ones(K_), xl], axis=1)

        data = (ph, xm, y, M, g.n, dt)
        score = _joint_score(L_pow, *data)
        free = np.ones(2 * K_ + 4, dtype=bool)
        free[2 * K_ + 1] = K_ >= 3  # the power-law exponent needs three modes or more
        best = None
        for z0 in _JOINT_START_ZETAS:
            z_s = np.full(K_, z0)
            Kp = expected_periodogram(f_s, f_s, z_s, g.n, dt)
            la_s = np.log(np.maximum(pk - bg0, 0.1 * pk) / Kp)
            r = np.concatenate([f_s, la_s, [math.log(z0), 0.0, math.log(bg0), 0.0]])
            bounds = (
                np.concatenate([f_t - fb, la_s - 12.0, [u_lo, -3.0, -np.inf, -np.inf]]),
                np.concatenate([f_t + fb, np.full(K_, np.inf), [u_hi, 3.0, np.inf, np.inf]]),
            )
            lim = np.concatenate(
                [np.maximum(0.3 * bin_g, 0.2 * z0 * f_s), np.full(K_, 2.0), [0.7, 0.5, 2.0, 2.0]]
            )
            # a few steps from each start, then only the best one on to convergence
            res = _levenberg_marquardt(score, r, lim, bounds, free, 8)
            if res[3] and (best is None or res[1] < best[2]):
                best = (res[0], bounds, res[1], lim)
        nll_free = math.inf
        pending = None
        if best is not None:  # else no start accepted a step: not converged, nothing reported
            nll_free, pending = _free_joint_stage2(
                best, score, free, L_pow, data, idx, K_, f_t, fb, fj, f_lo, f_hi, bin_g,
                th_out, var_f, var_u, lr_out,
            )  # fmt: skip
        replaced = False
        if series and K_ >= 3:
            replaced = _series_instead(
                cand_n[idx], f_t, f_s, data, fj, (f_lo, f_hi), pk, bg0, bin_g, nll_free,
                idx, th_out, var_f, var_u, lr_out, src, share,
                None if f_prior is None else f_prior[idx], prior_rel_std,
            )  # fmt: skip
        if pending is not None and not replaced:
            # the free fit's likelihood ratios (and its at-bound marks) only where the
            # series fit did not overwrite every output of the axis: the series fit reads
            # nothing of them (only the free fit's NLL), so this is the same result
            _free_joint_lr(*pending, data, idx, K_, f_t, fb, fj, f_lo, f_hi, var_f, var_u, lr_out)
    return th_out, var_f, var_u, lr_out, src, share


def _series_instead(
    n, f_t, f_s, data, fj, band, pk, bg0, bin_g, nll_free, idx, th_out, var_f, var_u, lr_out, src,
    share, f_prior=None, prior_rel_std=None,
) -> bool:  # fmt: skip
    """The series-constrained joint fit of one axis; replaces the free fit's output
    (in place, then returns True) unless it did not converge, ended on its f0/B bound, or
    the data reject the series against the free fit
    (:func:`~model.harmonic_series.series_rejected`).
    Refused only as too broad (:data:`~model.harmonic_series.SERIES_ZETA_MAX`) and with a
    prior std, fitted again with the prior's f0 in the likelihood; the rejection test
    then compares the data's likelihoods (the prior's term taken out), and ``share``
    gets the data share of f0."""
    # the detection statistics (series_ratios) only for the fit that is kept
    sj = series_joint_fit(
        n, f_t, f_s, data, fj, band, pk, bg0, bin_g, _JOINT_START_ZETAS, ratios=False
    )
    if sj.converged and sj.at_bound and sj.too_broad and prior_rel_std is not None:
        sj = series_joint_fit(
            n, f_t, f_s, data, fj, band, pk, bg0, bin_g, _JOINT_START_ZETAS, f_prior,
            prior_rel_std, ratios=False,
        )  # fmt: skip
    nll_data = sj.nll - sj.nll_prior
    if not sj.converged or sj.at_bound or series_rejected(nll_data, nll_free, n.size):
        return False
    K_ = n.size
    f_lo, f_hi = band
    r = sj.r
    th_out[idx, 0] = r[:K_]
    th_out[idx, 1] = r[2 * K_ : 3 * K_]
    th_out[idx, 2] = r[K_ : 2 * K_]
    th_out[idx, 3] = r[-2] + r[-1] * (r[:K_] - 0.5 * (f_lo + f_hi)) / (0.5 * (f_hi - f_lo))
    th_out[idx, 4] = 0.0
    var_f[idx] = sj.var_f
    var_u[idx] = sj.var_u
    lr_out[idx] = series_ratios(sj)
    src[idx] = True
    if sj.data_share is not None:
        share[idx] = sj.data_share
    return True


def _free_joint_stage2(
    best, score, free1, L_pow, data, idx, K_, f_t, fb, fj, f_lo, f_hi, bin_g,
    th_out, var_f, var_u, lr_out,
) -> tuple[float, tuple]:  # fmt: skip
    """Stage 2 of :func:`_joint_fit` for one axis (one ζ per mode, one frequency per mode);
    writes the estimates and variances into the output arrays, returns the NLL and the
    arguments of :func:`_free_joint_lr` (the likelihood ratios, run after the series fit
    only where that does not replace this one)."""
    u_lo, u_hi = math.log(ZETA_MIN), math.log(ZETA_MAX)
    r1, b1, _, lim1 = best
    r1 = _levenberg_marquardt(score, r1, lim1, b1, free1, 25)[0]
    # stage 2: one damping ratio per mode, from the power law's
    score = _joint_score(np.eye(K_), *data)
    u1 = np.clip(L_pow @ r1[2 * K_ : 2 * K_ + 2], u_lo, u_hi)
    r = np.concatenate([r1[: 2 * K_], u1, r1[-2:]])
    bounds = (
        np.concatenate([b1[0][: 2 * K_], np.full(K_, u_lo), b1[0][-2:]]),
        np.concatenate([b1[1][: 2 * K_], np.full(K_, u_hi), b1[1][-2:]]),
    )
    lim = np.concatenate([np.full(K_, 0.3 * bin_g), np.full(K_, 2.0), np.full(K_, 0.7), [2.0, 2.0]])
    free = np.ones(3 * K_ + 2, dtype=bool)
    r, nll_fit, F, _ = _levenberg_marquardt(score, r, lim, bounds, free, 30)
    cov = _inverse(F[None])[0]
    d = np.diag(cov)
    th_out[idx, 0] = r[:K_]
    th_out[idx, 1] = r[2 * K_ : 3 * K_]
    th_out[idx, 2] = r[K_ : 2 * K_]
    fc_ = r[:K_]
    th_out[idx, 3] = r[-2] + r[-1] * (fc_ - 0.5 * (f_lo + f_hi)) / (0.5 * (f_hi - f_lo))
    th_out[idx, 4] = 0.0
    var_f[idx] = d[:K_]
    var_u[idx] = d[2 * K_ : 3 * K_]
    return float(nll_fit), (r, bounds, lim)


def _free_joint_lr(
    r, bounds, lim, data, idx, K_, f_t, fb, fj, f_lo, f_hi, var_f, var_u, lr_out
) -> None:  # fmt: skip
    """Each mode's likelihood ratio of the free joint fit ``r`` of one axis
    (:func:`_free_joint_stage2`), and infinite variances and a zero ratio for the modes
    at their frequency bound; into the output arrays."""
    eye = np.eye(K_)
    for k in range(K_):
        # nested: the fit with and without mode k (its amplitude at its floor), both
        # refitted over the ordinates between the neighbours (the neighbours and the
        # background free): the modes further away hardly overlap it
        r0 = r.copy()
        r0[K_ + k] = bounds[0][K_ + k]
        fr = np.zeros(3 * K_ + 2, dtype=bool)
        fr[-2:] = True
        for nb in (k - 1, k + 1):
            if 0 <= nb < K_:
                fr[[nb, K_ + nb, 2 * K_ + nb]] = True
        sel = (fj >= (r[k - 1] if k > 0 else f_lo)) & (fj <= (r[k + 1] if k < K_ - 1 else f_hi))
        sc = _joint_score(eye, *data, sel)
        lr_out[idx[k]] = _nested_lr(sc, r, r0, k, K_, lim, bounds, fr)
    at_bound = np.abs(r[:K_] - f_t) >= 0.99 * fb
    var_f[idx[at_bound]] = np.inf
    var_u[idx[at_bound]] = np.inf
    lr_out[idx[at_bound]] = 0.0


def _across_axes(
    lr: np.ndarray, thr: np.ndarray, cand_n: np.ndarray, joint: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Detection of the ``joint`` candidates (``"series_prior"`` modes) over their axes.

    A candidate whose own likelihood ratio passes its threshold (13.8) is kept as it
    is. One below it, on an axis whose own ratio still exceeds
    :data:`DETECTION_LR_AXIS_OWN` (its amplitude shown at the 5 % level), is tested
    with the mode's other axes: its statistic becomes the sum of the ratios of the
    mode number's ``joint`` candidates, its threshold the ``1 − 10⁻³`` point of χ²
    with two degrees of freedom per axis (:func:`detection_lr_axes`, 18.5 for two).
    The axes' spectra are independent given the modes (each axis its own fit,
    frequencies, amplitudes and damping: sag acts on the in-plane modes only, so the
    planes' frequencies differ), so their log-likelihoods add; under "no mode n on any
    axis" each ratio is bounded by χ²₂ (amplitude on its boundary, damping a nuisance:
    :data:`~model.harmonic_series.DETECTION_LR_SERIES`) and the sum by χ²₂ₐ. The sum
    says the record holds mode n; the own-axis floor that this axis shows it (without
    it, an axis without the mode was reported in 21 of 60 four-window ζ = 7.8 % records
    whose other axis had it; 29 with the nested ratios' plain refits before h/refit).
    Returns the statistics and thresholds (copies)."""
    lr, thr = lr.copy(), thr.copy()
    own = lr.copy()
    for n in np.unique(cand_n[joint]):
        on = np.nonzero(joint & (cand_n == n))[0]
        if on.size < 2:
            continue
        total = float(np.sum(np.maximum(own[on], 0.0)))
        weak = on[(own[on] <= thr[on]) & (own[on] > DETECTION_LR_AXIS_OWN)]
        lr[weak] = total
        thr[weak] = detection_lr_axes(on.size)
    return lr, thr


DETECTION_LR_AXIS_OWN = -2.0 * math.log(0.05)
"""Own-axis likelihood ratio (χ²₂ tail 5 %, 5.99) a ``"series_prior"`` mode needs for the
detection over its axes (:func:`_across_axes`)."""


def detection_lr_axes(n_axes: int) -> float:
    """Threshold of a series mode's likelihood ratio summed over ``n_axes`` axes: the
    ``1 − 10⁻³`` point of χ² with ``2 n_axes`` degrees of freedom (13.8 for one axis,
    18.5 for two, 22.5 for three)."""
    from scipy.special import gammainccinv

    return 2.0 * float(gammainccinv(float(n_axes), 1e-3))


@njit(cache=True)
def _band_arrays(
    mean_I: np.ndarray,
    X: np.ndarray,
    cand: np.ndarray,
    fc: np.ndarray,
    hb: np.ndarray,
    bin_g: float,
    J: int,
    nyq: float,
    dt: float,
    ext: int,
    hann: bool,
) -> tuple[np.ndarray, ...]:
    """Compiled body of :func:`_build_bands` for one group (the same arithmetic as its
    former numpy form): ordinates ``idx = ⌊(fc − hb)/bin⌋ + 0..J−1``, extended by
    ``ext`` (0 or 1) on either side; returns f_b, y (1 where masked), m (float), x, ph
    (c, J), ph_e, x_e (c, J + 2 ext) and, with ``hann``, the Hann-tapered DFTs Xh
    (count, c, J) (zero where masked); ``ph = exp(i 2π (idx·bin) Δt)`` as (cos, sin)
    of that phase (its real part is 0)."""
    c = fc.size
    nf = mean_I.shape[1]
    Je = J + 2 * ext
    f_b = np.empty((c, J))
    y = np.empty((c, J))
    m = np.empty((c, J))
    x_e = np.empty((c, Je))
    ph_e = np.empty((c, Je), dtype=np.complex128)
    w = X.shape[0] if hann else 0
    Xh = np.zeros((w, c, J), dtype=np.complex128)
    tpi = 2 * np.pi
    lim = nyq - 0.5 * bin_g
    for i in range(c):
        k0 = int(np.floor((fc[i] - hb[i]) / bin_g))
        a = cand[i]
        for j in range(Je):
            fe = (k0 + j - ext) * bin_g
            x_e[i, j] = (fe - fc[i]) / hb[i]
            t = tpi * fe * dt
            ph_e[i, j] = complex(np.cos(t), np.sin(t))
        for j in range(J):
            k = k0 + j
            fj = k * bin_g
            f_b[i, j] = fj
            inside = abs(fj - fc[i]) <= hb[i] and k >= 1 and fj < lim
            m[i, j] = 1.0 if inside else 0.0
            y[i, j] = mean_I[a, min(max(k, 0), nf - 1)] if inside else 1.0
            if hann and inside:
                kl = min(max(k - 1, 0), nf - 1)
                kc = min(max(k, 0), nf - 1)
                kr = min(max(k + 1, 0), nf - 1)
                for q in range(w):
                    Xh[q, i, j] = 0.5 * X[q, a, kc] - 0.25 * (X[q, a, kl] + X[q, a, kr])
    if ext:
        x = np.ascontiguousarray(x_e[:, 1:-1])
        ph = np.ascontiguousarray(ph_e[:, 1:-1])
    else:
        x = x_e
        ph = ph_e
    return f_b, y, m, x, ph, ph_e, x_e, Xh


def _build_bands(
    groups: list[_Group],
    cand_a: np.ndarray,
    fc_a: np.ndarray,
    hb_a: np.ndarray,
    dt: float,
    dft: bool = True,
) -> _Bands:
    """Band ordinates around each candidate ``fc ± hb`` for every group of windows.

    With ``dft``, bands of at most :data:`EXACT_MAX_BINS` ordinates also carry the
    Hann-tapered DFT coefficients the exact likelihood needs (``Y``, else None).
    """
    nyq = 0.5 / dt
    cand = np.ascontiguousarray(cand_a, dtype=np.int64)
    fc = np.ascontiguousarray(fc_a, dtype=float)
    hb = np.ascontiguousarray(hb_a, dtype=float)
    bands = _Bands([], [], [], [], [], [], [], [], [], [])
    for g in groups:
        bin_g = 1.0 / (g.n * dt)
        J = int(np.ceil(2 * hb_a.max() / bin_g)) + 3
        exact = dft and J <= EXACT_MAX_BINS
        # the extended band (one ordinate more on either side) holds the band's phases
        # and offsets (the same products idx·bin); periodic Hann taper: Xh_j = X_j/2 −
        # (X_{j−1} + X_{j+1})/4 (sidelobes of the neighbouring modes fall as 1/k³
        # instead of 1/k)
        f_b, y, m, x, ph, ph_e, x_e, Xh = _band_arrays(
            g.mean_I, g.X if exact else np.zeros((0, 0, 0), dtype=complex),
            cand, fc, hb, bin_g, J, nyq, dt, 1 if exact else 0, exact,
        )  # fmt: skip
        bands.f.append(f_b)
        bands.y.append(y)
        bands.m.append(m)
        bands.x.append(x)
        bands.ph.append(ph)
        if exact:
            if g.count <= J:  # Ŝ = Y Yᴴ with the windows' DFTs as columns
                Yb = np.moveaxis(Xh, 0, -1) / math.sqrt(g.count)
            else:  # a factor of the mean product
                lam, U = np.linalg.eigh(np.einsum("wcj,wck->cjk", Xh, np.conj(Xh)) / g.count)
                Yb = U * np.sqrt(np.maximum(lam, 0.0))[:, None, :]
            bands.Y.append(Yb)
            bands.ph_e.append(ph_e)
            bands.x_e.append(x_e)
        else:
            bands.Y.append(None)
            bands.ph_e.append(None)
            bands.x_e.append(None)
        bands.count.append(g.count)
        bands.n.append(g.n)

    return bands


@njit(cache=True)
def _candidates(
    freq: np.ndarray, mean_I: np.ndarray, targets: np.ndarray, f0: float, bin0: float, na: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The candidates of :func:`_fit_modes`, every (mode, axis) with a peak near its
    target (compiled; the same arithmetic as its former numpy form): the half band
    ``max(0.45 min(spacing to either neighbour), 3 bins)`` (spacings of 0, the targets
    and ``last + f0``), the largest ordinate of the axis's mean periodogram within
    ``max(2 bins, 2 %)`` of the target and its log-parabolic position
    (:func:`_peaks_near_rows`), kept where that ordinate is above 0. Returns the mode
    numbers, axes, peak frequencies and half bands of the kept ones."""
    T = targets.size
    hb_t = np.empty(T)
    for t in range(T):
        lo = targets[t] - (targets[t - 1] if t > 0 else 0.0)
        hi = (targets[t + 1] if t + 1 < T else targets[T - 1] + f0) - targets[t]
        hb_t[t] = max(0.45 * min(lo, hi), 3 * bin0)
    C = T * na
    ti = np.empty(C, dtype=np.int64)
    ai = np.empty(C, dtype=np.int64)
    ft = np.empty(C)
    tol = np.empty(C)
    for t in range(T):
        for a in range(na):
            ti[t * na + a] = t
            ai[t * na + a] = a
            ft[t * na + a] = targets[t]
            tol[t * na + a] = max(2 * bin0, 0.02 * targets[t])
    k_pk, f_pk = _peaks_near_rows(freq, mean_I, ai, ft, tol)
    keep = np.nonzero(k_pk > 0)[0]
    return ti[keep] + 1, ai[keep], f_pk[keep], hb_t[ti[keep]]


def _fit_modes(
    groups: list[_Group],
    axes: tuple[str, ...],
    targets: np.ndarray,
    f0: float,
    dt: float,
    joined: list[_Group] | None = None,
    series: bool = False,
    f_prior: np.ndarray | None = None,
    prior_rel_std: float | None = None,
) -> list[IdentifiedMode]:
    g0 = groups[0]
    bin0 = 1.0 / (g0.n * dt)
    cand_n_a, cand_a_a, fc_a, hb_a = _candidates(
        g0.freq, g0.mean_I, np.ascontiguousarray(targets, dtype=float), float(f0), bin0,
        len(axes),
    )  # fmt: skip
    c = fc_a.size
    if c == 0:
        return []

    # the exact stage runs on separate windows only (contiguous ones are joined)
    bands = _build_bands(groups, cand_a_a, fc_a, hb_a, dt, dft=joined is None)

    # starting values: a grid over (f, ζ) with the amplitude profiled (the
    # likelihood in f is multimodal at the scale of a bin when ζ is small)
    y0, m0 = bands.y[0], bands.m[0]
    bg0 = _masked_median(y0, m0)
    th = _grid_start(bands, fc_a, bg0, dt, bin0)
    bins = np.full(c, bin0)
    free = np.ones((c, 5), dtype=bool)
    st_w = _stacked(bands, False)  # the same band arrays for the background-only fit
    th, nll_w, F = _fisher_scoring(th, bands, dt, bins, free, 30, stacked=st_w)
    cov_w = _inverse5(np.ascontiguousarray(F))
    # background-only likelihood (log-linear background, no mode) for detection, from
    # the constant background's ML (the band's mean), not from the mode fit's background:
    # where the mode's own tails fill the band, that one runs towards 0 and 10 steps of
    # the null from there did not arrive (statistic 1e5 instead of ~100)
    th0 = th.copy()
    th0[:, 2] = -60.0
    th0[:, 3] = np.log(np.maximum(np.sum(y0 * m0, axis=1) / np.sum(m0, axis=1), 1e-300))
    th0[:, 4] = 0.0
    free0 = np.zeros((c, 5), dtype=bool)
    free0[:, 3:] = True
    _, nll0, _ = _fisher_scoring(th0, bands, dt, bins, free0, 10, "background", stacked=st_w)
    lr = 2.0 * (nll0 - nll_w)
    det = lr > DETECTION_LR
    low = cand_n_a <= 5
    # Per axis: a median damping above BROAD_ZETA, or most of the low modes missing
    # (broad peaks hide in their neighbours' tails), means overlapping peaks that the
    # local bands cannot tell from their neighbours' tails. Decided axis by axis, so
    # an axis that sees the cable well is not dragged along by one that does not.
    from_series = np.zeros(c, dtype=bool)  # frequency from the series-constrained joint fit
    data_share = np.full(c, np.nan)  # the series with the prior's f0: the data's share
    # on Python lists (the same values: a dozen small numpy calls per axis cost more)
    ax_l, det_l, low_l = cand_a_a.tolist(), det.tolist(), low.tolist()
    z_l = np.exp(np.ascontiguousarray(th[:, 1])).tolist()
    broad_ax = {}
    for a in sorted(set(ax_l)):
        zs = sorted(z for z, d, b in zip(z_l, det_l, ax_l, strict=True) if d and b == a)
        dl = [d for d, lw, b in zip(det_l, low_l, ax_l, strict=True) if lw and b == a]
        k = len(zs) // 2
        med = (zs[k] if len(zs) % 2 else (zs[k - 1] + zs[k]) / 2) if zs else 0.0
        broad_ax[a] = bool((zs and med > BROAD_ZETA) or (dl and sum(dl) / len(dl) < 0.5))
    broad_c = np.array([broad_ax[a] for a in ax_l], dtype=bool)
    if broad_c.any():
        # overlapping, heavily damped modes: one joint fit per axis
        gj = joined[0] if joined is not None else groups[0]
        bi = np.nonzero(broad_c)[0]
        th_j, var_f, var_u, lr_j, src_j, share_j = _joint_fit(
            gj,
            cand_n_a[bi],
            cand_a_a[bi],
            th[bi],
            targets[cand_n_a[bi] - 1],
            f0,
            dt,
            np.where(det[bi], th[bi, 0], np.nan),
            series,
            None if f_prior is None else f_prior[cand_n_a[bi] - 1],
            prior_rel_std,
        )
        from_series[bi] = src_j
        data_share[bi] = share_j
        th = th.copy()
        th[bi] = th_j
        cov_w = cov_w.copy()
        cov_w[bi] = 0.0
        cov_w[bi, 0, 0], cov_w[bi, 1, 1] = var_f, var_u
        lr = lr.copy()
        lr[bi] = np.where(np.isfinite(var_f), lr_j, 0.0)
    # a series-constrained mode is tested at a known place (amplitude and damping
    # only: model.harmonic_series explains the lower threshold)
    thr = np.where(from_series, DETECTION_LR_SERIES, DETECTION_LR)
    lr, thr = _across_axes(lr, thr, cand_n_a, from_series & np.isfinite(data_share))
    keep = np.nonzero(lr > thr)[0]
    if keep.size == 0:
        return []
    if keep.size < c:
        bands = _take(bands, keep)
        th, nll_w, F, cov_w, lr = th[keep], nll_w[keep], F[keep], cov_w[keep], lr[keep]
        cand_n_a, cand_a_a, fc_a, hb_a = cand_n_a[keep], cand_a_a[keep], fc_a[keep], hb_a[keep]
        c = keep.size
        bins = bins[keep]
        free = free[keep]
        broad_c = broad_c[keep]
        from_series, thr, data_share = from_series[keep], thr[keep], data_share[keep]
        m0 = bands.m[0]
    loc = np.nonzero(~broad_c)[0]  # the candidates fitted in their own bands
    lb = bands if loc.size == c else _take(bands, loc)
    exact = all(Y is not None for Y in bands.Y) and joined is None and loc.size > 0
    th_w = th
    cov = cov_w.copy()
    pnll = np.zeros(c)
    pbands = lb
    # the profile's band arrays: the Whittle stage's, of the candidates kept and local
    pstack = tuple(a[:, keep[loc]] for a in st_w[:9]) + st_w[9:]
    if joined is not None and loc.size:
        # contiguous windows: refine on the joined records (one long record each),
        # debiased Whittle (efficient when the record spans many time constants)
        tl = th[loc]
        zf = np.exp(tl[:, 1]) * tl[:, 0]
        hb_j = np.minimum(hb_a[loc], np.maximum(0.3, 20.0 * zf))
        jb = _build_bands(joined, cand_a_a[loc], tl[:, 0], hb_j, dt, dft=False)
        tl = tl.copy()
        tl[:, 4] *= hb_j / hb_a[loc]  # same background slope per Hz
        jbin = np.full(loc.size, 1.0 / (joined[0].n * dt))
        tl, nll_j, F_j = _fisher_scoring(tl, jb, dt, jbin, free[loc], 30)
        cov_j = _inverse5(np.ascontiguousarray(F_j))
        sw = _sandwich_whittle(tl, jb, dt)
        cov_j[:, 0, 0] = np.maximum(cov_j[:, 0, 0], sw[:, 0, 0])
        th = th.copy()
        th[loc] = tl
        th_w = th
        cov[loc] = cov_j
        pbands, pnll[loc], pstack = jb, nll_j, None
    elif loc.size:
        pnll[loc] = nll_w[loc]
    if exact:
        # short records: the exact likelihood of the band's (Hann-tapered) DFT
        # coefficients locates the frequency better than Whittle (it keeps the
        # correlation between ordinates). It neglects the pseudo-covariance and
        # the other modes' coherent leakage, so its stds are quoted as the larger
        # of its and the Whittle Fisher bounds, and the damping interval and the
        # resolvability come from the Whittle profile, which is not overconfident.
        th_e, _, F_e = _fisher_scoring(
            th[loc], lb, dt, bins[loc], free[loc], EXACT_ITER, "exact", EXACT_TOL
        )
        cov_e = _inverse5(np.ascontiguousarray(F_e))
        th = th_w.copy()
        th[loc, :2] = th_e[:, :2]
        cov[loc, 0, 0] = np.maximum(cov_e[:, 0, 0], cov_w[loc, 0, 0])
        cov[loc, 1, 1] = np.maximum(cov_e[:, 1, 1], cov_w[loc, 1, 1])
    nll = pnll
    zgrid = _profile_grid(th_w[:, 1], np.sqrt(np.maximum(cov[:, 1, 1], 0.0)), joined is None)
    # broad modes: quadratic approximation of the joint likelihood in ln ζ
    su = np.sqrt(np.maximum(cov[:, 1, 1], 1e-300))[:, None]
    prof = 0.5 * ((np.log(zgrid) - th_w[:, 1:2]) / su) ** 2
    if loc.size:
        prof[loc] = _profile_zeta(th_w[loc], pbands, dt, zgrid[loc], pstack)
    zgrid, prof = _refine_profile_ends(zgrid, prof, nll, loc, th_w, su, pbands, dt, pstack)

    # half-power: raw on the averaged periodogram; corrected through the exact model
    hp_raw = _half_power_width(bands.f[0], bands.y[0], m0) / (2 * fc_a)
    bgfit = np.exp(th[:, 3:4] + th[:, 4:5] * bands.x[0])
    hp_meas = _half_power_width(bands.f[0], bands.y[0] - bgfit, m0)
    GH = _PROFILE_GRID.size
    if g0.count >= HALF_POWER_MIN_WINDOWS:
        # the exact expected periodogram at the band's (Fourier-grid) ordinates for each
        # ζ of the grid, (c·G, J): the compiled closed form (:func:`_kernel_terms`; the
        # numpy expected_periodogram of these (c, G, J) arrays cost ~3 ms per record)
        Kg = _kernel_terms(
            np.repeat(np.ascontiguousarray(bands.ph[0], dtype=complex), GH, axis=0),
            np.repeat(th[:, 0], GH),
            np.tile(_PROFILE_GRID, c),
            int(g0.n),
            float(dt),
            False,
        )[0]
        wg = _half_power_width(
            np.repeat(bands.f[0], GH, axis=0), Kg, np.repeat(m0, GH, axis=0)
        ).reshape(c, GH)
    else:  # too few windows for a half-power value (below): the width curve is not needed
        wg = np.full((c, GH), np.nan)

    ssi_f, ssi_z = _ssi_crosscheck(groups, cand_a_a, th[:, 0], hb_a, dt)
    Kpk = _peak_kernel(np.ascontiguousarray(th[:, 0]), np.exp(th[:, 1]), int(g0.n), float(dt))
    summary = _profile_summary(zgrid, prof, nll)

    # per mode as Python floats (one .tolist() per array instead of numpy scalars in the
    # loop: the same values)
    f_l, u_l, A_l, b_l = th[:, 0].tolist(), th[:, 1].tolist(), th[:, 2].tolist(), th[:, 3].tolist()
    vf_l, vu_l = cov[:, 0, 0].tolist(), cov[:, 1, 1].tolist()
    sm_l, lr_l, thr_l = summary.tolist(), lr.tolist(), thr.tolist()
    hpr_l, hpm_l, Kpk_l = hp_raw.tolist(), hp_meas.tolist(), Kpk.tolist()
    ssf_l, ssz_l = ssi_f.tolist(), ssi_z.tolist()
    n_l, a_l = cand_n_a.tolist(), cand_a_a.tolist()
    broad_l, series_l, share_l = broad_c.tolist(), from_series.tolist(), data_share.tolist()
    wg0_l = wg[:, 0].tolist()
    many = g0.count >= HALF_POWER_MIN_WINDOWS
    lzh_all = np.log(_PROFILE_GRID)
    out: list[IdentifiedMode] = []
    for i in range(c):
        if not (lr_l[i] > thr_l[i]):
            continue
        f_ml, z_ml = f_l[i], math.exp(u_l[i])
        f_std = math.sqrt(max(vf_l[i], 0.0))
        u_std = math.sqrt(max(vu_l[i], 0.0))
        upper, lower, upper99 = sm_l[i][:3]
        if broad_l[i]:
            # normal in ln ζ: the ML value (its median); the std such that ±2 std spans
            # its 95 % interval (at least the delta-method std ζ σ_u)
            z_est = z_ml
            z_sd = z_ml * max(u_std, 0.5 * math.expm1(1.96 * min(u_std, 100.0)))
        else:
            z_est, z_sd = sm_l[i][3], sm_l[i][4]
        # the data, not the search range, bound ζ from above (99 % profile end inside it)
        resolvable = bool(upper99 < 0.99 * ZETA_MAX and math.isfinite(z_sd))
        A = math.exp(A_l[i])
        # in logs: the background's level exp(b) has no lower bound (b0 of the joint
        # fits is free, and under broad modes a converged fit can drive it below exp's
        # range, where exp(b) is 0 and A K / exp(b) divided by zero); the same number
        # where exp(b) is representable, the old -120 dB floor kept
        snr = _snr_db(A_l[i], Kpk_l[i], b_l[i])
        # half-power correction by the model's width curve
        w_meas = hpm_l[i]
        # REFERENCES §1.7: a half-power width is only the cable's when it spans
        # several bins, well above the window's own, on an averaged periodogram
        hp_ok = bool(
            math.isfinite(w_meas)
            and math.isfinite(wg0_l[i])
            and many
            and w_meas >= 2.5 * bin0
            and w_meas > 2.0 * wg0_l[i]
        )
        hp_corr = None
        if hp_ok:
            wcurve = wg[i]
            ok_curve = np.isfinite(wcurve)
            wc, lzh = wcurve[ok_curve], lzh_all[ok_curve]
            order = np.argsort(wc)
            hp_corr = float(np.exp(np.interp(w_meas, wc[order], lzh[order])))
        out.append(
            _new_mode(
                n=n_l[i],
                frequency_hz=f_ml,
                frequency_std_hz=f_std,
                damping_ratio=z_est if resolvable else None,
                damping_std=z_sd if resolvable else None,
                axis=axes[a_l[i]],
                resolvable=resolvable,
                damping_upper_bound=upper99,
                damping_interval=(lower, upper),
                amplitude_rms=math.sqrt(A),
                snr_db=snr,
                half_power_raw=hpr_l[i] if math.isfinite(hpr_l[i]) else None,
                half_power_damping=hp_corr,
                half_power_resolvable=hp_ok,
                ssi_frequency_hz=ssf_l[i] if math.isfinite(ssf_l[i]) else None,
                ssi_damping=ssz_l[i] if math.isfinite(ssz_l[i]) else None,
                damping_ml=z_ml,
                frequency_source=(
                    ("series_prior" if math.isfinite(share_l[i]) else "series")
                    if series_l[i]
                    else "mode"
                ),
                likelihood_ratio=lr_l[i],
                frequency_data_share=share_l[i] if math.isfinite(share_l[i]) else None,
            )
        )
    out.sort(key=lambda m: (m.n, m.axis))
    return out


def frequency_floor_hz(f_hz: float, zeta: float, total_s: float) -> float:
    """Statistical floor ``σ_f ≈ sqrt(ζ f / (2π T))`` of a randomly excited mode.

    REFERENCES.md §1.7; ``T`` the total record length.
    """
    return math.sqrt(zeta * f_hz / (2 * math.pi * total_s))


def damping_floor(f_hz: float, zeta: float, total_s: float) -> float:
    """Statistical floor ``σ_ζ ≈ sqrt(ζ / (ω T))`` (REFERENCES §1.7)."""
    return math.sqrt(zeta / (2 * math.pi * f_hz * total_s))


__all__ = [
    "DETECTION_LR",
    "METHOD",
    "ZETA_MAX",
    "ZETA_MIN",
    "Identification",
    "IdentifiedMode",
    "check_window",
    "damping_floor",
    "expected_periodogram",
    "frequency_floor_hz",
    "identify_modes",
]
