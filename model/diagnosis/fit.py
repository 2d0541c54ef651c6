"""Which effect, and how far the gap shrinks: fitting, held-out scoring, selection.

Every model class is the calibrated baseline plus zero, one or two effects of
:mod:`model.diagnosis.effects`. The baseline's own free parameters (the
*calibration*, common to all classes) are a frequency scale ``s`` (mass or
tension error: uniform in n and plane) and inherent damping
``ζ_inh(f) = d_0 + d_low f1/f + d_high f/f1`` (constant plus the Rayleigh family). Without them a
mass error would pass for an effect (Brynjarsdóttir & O'Hagan 2014).

Likelihood (REFERENCES §2.3): Gaussian in ``ln f`` with the identification's
relative standard deviation; for ``ζ`` the identification's profile likelihood
through its knots (:class:`DampingProfiles`: two-piece about its maximum where
resolved, one-sided where the profile is flat towards 0); the noise scale of each quantity
(``τ_f``, ``τ_ζ``) is profiled, so a mis-stated identification uncertainty
scales all classes alike. Fitting is weighted least squares (MAP with the
uniform priors of the parameters) with multiple starts.

Scores per class:

- ``evidence``: Laplace log evidence relative to ``none``:
  ``ln L(θ̂) + ln p(θ̂) + (k/2) ln 2π + ½ ln det Σ``, Beck & Yuen (2004), Σ the
  effect parameters' block of the posterior covariance ``(JᵀJ + P)⁻¹``
  (:func:`posterior_covariance`; P the uniform priors' Gaussian equivalents), which
  also gives ``param_std``. Σ ⪯ P⁻¹, so an unidentified parameter costs only
  ``½ ln(2π/12)`` and its std is its prior's (the Ockham factor's old cap at 0 no
  longer binds). An effect with a ``signature_discrepancy`` (bending stiffness: the
  identification's error along its n² signature) adds it to its key parameter's
  reported std in quadrature (:func:`signature_discrepancy_std`), not to the fit; so does
  one that reads the frequency scale as a tension change (temperature: the scale might
  be a mass error instead, :func:`scale_reading_std`).
- held-out: the windows are split in contiguous time blocks (neighbouring
  windows are correlated; random splits leak). Each class is fitted on the
  other blocks and scored on the held-out one: log predictive density, and the
  gap, the RMS of the held-out residuals in excess of their measurement noise
  ``sqrt(max(mean(r²) − mean(σ²), 0))`` — % of frequency, percentage points of
  damping, dB of spectral peak. ``shrink_pct = 100 (1 − after/before)``.
- plausibility (parameter inside its physical range, not pinned to a bound)
  and identifiability (|correlation| of the sensitivity columns of the
  Jacobian: > 0.98 with the calibration means the effect is not separable
  from a mass/tension or inherent-damping change with these modes).

Selection: an effect is *supported* when its evidence is ≥ 3 (strong on the
Kass-Raftery scale), its held-out log predictive gain is ≥ 2 nats and its key
parameter is separable from the calibration. (The held-out gap in physical
units is reported, not used to decide: near the detection limit its
noise-corrected estimate is itself noisy.)
The best supported effect (by evidence) is the verdict; ``none`` wins when no
effect is supported. A pair is tried when more than one effect is supported
and kept when it beats the best single by the same margins.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import least_squares

from model.diagnosis.effects import EFFECTS, Effect, EffectContext
from model.diagnosis.features import ObservationSet, WindowFeatures, stack_features
from model.diagnosis.where import (
    DB_PER_NEPER,
    PeakFeatures,
    Residuals,
    block_log_ratios,
    breakdown,
    by_condition,
    patterns,
    peak_features,
    unexplained_peaks,
)
from model.errors import ModelInputError

EVIDENCE_MIN = 3.0
HOLDOUT_GAIN_MIN = 2.0
CORR_MAX = 0.98
ZETA_INHERENT_MAX = 0.005
"""Prior bound of the calibration's inherent damping at every model mode: stays
have 0.05-0.5 % (REFERENCES §1.7); more than that is an effect to be explained
(a soft bound: σ = 10 % of it beyond)."""
ZETA_TERM_MAX = 0.02
SCALE_RANGE = 0.5
"""The free frequency scale's range, ``|s| ≤ 0.5`` in ``ln f`` (a uniform prior)."""
PRIOR_LIMITED_RATIO = 0.5
"""A parameter whose posterior std is more than half its prior's (``width/√12``) is
*prior-limited*: the data carry less than 3× the prior's information about it
(``1/ρ² − 1 < 3``), so its std says what the prior range is, not what the cable is."""
BOUND_SOFTNESS = 0.25  # σ of a damping upper bound, as a fraction of the bound
_Z95 = 1.959964  # √(2·1.92): normalised residual at the 95 % profile-likelihood bound
_Z99 = 2.575829  # √(2·3.32): at the 99 % bound
CENSORED_WIDTH_FACTOR = 1.0
"""How much wider than IDENT's the unresolved (one-sided) profiles are taken: 1, as IDENT
gives them, since h/zbias. Before, IDENT read its interval ends off a coarse ζ grid
(a chord in ln ζ over a core up to 2 apart on one-sided profiles) and its one-sided
profiles were too narrow above (seed 0: the truth above their 95 % end in 13-21 % at
modes 1-5), which the factor 1.5 made up for on seed 1 and over-corrected on the calm
blocks (docs/diagnosis.md, *h/aero*). With the ends on the profile
(:func:`model.identification._refine_profile_ends`) the factor is again the one at which
the maximum-likelihood k in ``ζ = k ζ_truth`` from every block's profile (per case, mode
and plane; :class:`DampingProfiles`) has the least bias at modes 1-4 on seed 1's
`none` and aero cases (median ln k +0.01, −0.03, −0.01, −0.00; at 1.5: +0.19, +0.12,
+0.09, +0.07; at 2.0: +0.27, +0.21, +0.14, +0.12), and on the controlled blocks of
``bench/zeta_bias_study.py`` (modes 1-3, calm and windy: k 0.97-1.02 against 1.03-1.20
at 1.5); checked on seed 0 (docs/diagnosis.md, *h/zbias*).
``bench/damping_profile_shape.py --seed 1 --width-factors 1 2``. (Before: 1.5 from the
same procedure on the old ends, at 2df982e 2.0 from the coverage of the 95 % end.)"""
CENSORED_OUTLIER_FRACTION = 0.05
"""Mixture weight of an outlier (a flat likelihood) in a censored observation: it caps
what one misjudged profile can cost at ``−ln ε`` (3 nats); 2.5-4.4 % of the true
dampings lie beyond ``ζ_ml + 3 (u95 − ζ_ml)`` (same cases)."""


def _interp_signed_root(
    z: np.ndarray, knots: np.ndarray, values: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Piecewise-linear interpolation of each row's (knots, values) at ``z``, extrapolated
    with the end segments' slopes, and its slope (vectorised over rows; knots increasing
    within a row)."""
    k = knots.shape[1]
    seg = np.zeros(len(z), dtype=int)
    for j in range(1, k - 1):
        seg = np.where(z > knots[:, j], j, seg)
    rows = np.arange(len(z))
    x0, x1 = knots[rows, seg], knots[rows, seg + 1]
    y0, y1 = values[rows, seg], values[rows, seg + 1]
    slope = (y1 - y0) / (x1 - x0)
    return y0 + (z - x0) * slope, slope


@dataclass(frozen=True)
class DampingProfiles:
    """The damping observations' profile likelihoods, as the diagnosis approximates them.

    IDENT reports for each block and mode its profile likelihood of ζ through its
    maximum ``ζ_ml``, the 95 % interval ``[lo, u95]`` and the 99 % upper end ``u99``.
    The approximation is the profile's signed root ``r = ±sqrt(2 Δ(−ln L))``
    interpolated linearly in ζ through those knots: ``−1.96`` at ``lo``, 0 at
    ``ζ_ml``, 1.96 at ``u95``, 2.58 at ``u99``, extrapolated with the end segments'
    slopes — a two-piece normal about ``ζ_ml`` whose sides are the profile's own (the
    upper one bending to its 99 % end), not a Gaussian about a posterior mean. On the
    benchmark's records the profiles are close to symmetric *in ζ*: the median of
    ``(u95 − ζ_ml)/(ζ_ml − lo)`` is 1.01-1.22 by mode, while in ln ζ the sides differ
    by 1.2-2.7× (``ln(u95/ζ_ml)/ln(ζ_ml/lo)`` 0.37-0.82): so linear in ζ, not
    Gaussian in ln ζ (docs/diagnosis.md, *Fit*). Resolved observations without
    profile knots (other identifications) are Gaussian in ζ with their std.

    An unresolved damping (``lo`` = 0: the profile flat towards 0) is *censored*: no
    cost below ``ζ_ml``, the upper side as above widened by
    :data:`CENSORED_WIDTH_FACTOR` and mixed with a flat outlier term
    (:data:`CENSORED_OUTLIER_FRACTION`); without a usable profile (``ζ_ml ≥ u95``)
    a soft bound at the 99 % end (``σ = BOUND_SOFTNESS·u99``).

    :meth:`residuals` gives the normalised residual of each observation (positive when
    the prediction lies below the observation's maximum, like ``(ζ_obs − ζ_pred)/σ``)
    and its slope in the prediction; the fit's likelihood and the held-out gap
    (:class:`HeldOut`) both use them.
    """

    ml: np.ndarray  # (k,) the profile's maximum (a resolved damping's value)
    censored: np.ndarray  # (k,) bool
    knots: np.ndarray  # (k, 4): lo, ml, u95, u99 (two-sided) / ml, ml, u95, u99 (censored)
    gauss: np.ndarray  # (k,) bool: resolved without knots: Gaussian about ml with std
    std: np.ndarray  # (k,) the std of a Gaussian observation
    bound_only: np.ndarray  # (k,) bool: censored without a usable profile
    bound: np.ndarray  # (k,) the 99 % bound of those

    @classmethod
    def of(cls, obs: ObservationSet, mask: np.ndarray | None = None) -> DampingProfiles:
        """Profiles of the observations with a damping (resolved or bounded), ``mask``
        selecting among them (default: all)."""
        use = obs.has_damping | obs.has_bound
        if mask is not None:
            use = use & mask
        res = obs.has_damping[use]
        ml = np.where(res, obs.zeta[use], obs.zeta_ml[use])
        lo, u95, u99 = obs.zeta_lower95[use], obs.zeta_upper95[use], obs.zeta_upper[use]
        with np.errstate(invalid="ignore"):
            knotted = res & np.isfinite(lo) & np.isfinite(u95) & (lo < ml) & (ml < u95)
            prof = ~res & np.isfinite(ml) & np.isfinite(u95) & (ml < u95)
            has99 = np.isfinite(u99) & (u99 > u95)
        # u99 above u95 always (a fictitious knot continuing the 95 % side's slope if
        # IDENT's 99 % end is missing or not above it)
        u95f = np.where(knotted | prof, u95, ml + 1.0)
        u99f = np.where(has99, u99, u95f + (_Z99 - _Z95) / _Z95 * (u95f - ml))
        lof = np.where(knotted, lo, ml - (u95f - ml))
        knots = np.stack([lof, ml, u95f, u99f], axis=1)
        knots[~(knotted | prof)] = [0.0, 1.0, 2.0, 3.0]  # unused rows: any increasing knots
        return cls(
            ml=ml,
            censored=~res,
            knots=knots,
            gauss=res & ~knotted,
            std=np.where(res, obs.zeta_std[use], 1.0),
            bound_only=~res & ~prof,
            bound=np.where(~res & ~prof, u99, 1.0),
        )

    def residuals(self, zeta_pred: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Normalised residual of each observation at the predicted damping, and its
        derivative with respect to the prediction."""
        z = np.asarray(zeta_pred, dtype=float)
        vals = np.broadcast_to(np.array([-_Z95, 0.0, _Z95, _Z99]), self.knots.shape)
        r_p, slope = _interp_signed_root(z, self.knots, vals)  # signed root in the prediction
        # Gaussian observations without knots
        r_p = np.where(self.gauss, (z - self.ml) / self.std, r_p)
        slope = np.where(self.gauss, 1.0 / self.std, slope)
        # censored: flat below the maximum, widened above, outlier mixture
        rc = np.where(self.bound_only, (z - self.bound) / (BOUND_SOFTNESS * self.bound), r_p)
        sc = np.where(self.bound_only, 1.0 / (BOUND_SOFTNESS * self.bound), slope)
        rc = np.where(self.bound_only, rc, rc / CENSORED_WIDTH_FACTOR)
        sc = np.where(self.bound_only, sc, sc / CENSORED_WIDTH_FACTOR)
        sc = np.where(rc > 0, sc, 0.0)
        rc = np.maximum(rc, 0.0)
        eps = CENSORED_OUTLIER_FRACTION
        g = (1.0 - eps) * np.exp(-0.5 * rc * rc)
        rm = np.sqrt(-2.0 * np.log(g + eps))
        dm = np.divide(g * rc, rm * (g + eps), out=np.zeros_like(rm), where=rm > 0)
        r_p = np.where(self.censored, rm, r_p)
        slope = np.where(self.censored, dm * sc, slope)
        return -r_p, -slope


def censored_damping_residuals(zeta_pred: np.ndarray, obs: ObservationSet) -> np.ndarray:
    """Normalised one-sided residuals (≥ 0) of the unresolved damping observations
    (:class:`DampingProfiles`, censored rows). Order: the observations of
    ``obs.has_bound``."""
    bm = obs.has_bound
    r, _ = DampingProfiles.of(obs, bm).residuals(zeta_pred[bm])
    return -r


FREQUENCY_SYSTEMATIC_FRACTION = 0.05
"""A frequency error common to every block of one mode and plane (the identification's
bias), as a fraction of one block's std (the group's median ``f_std/f``). IDENT's
frequency of a lightly damped mode whose half-power band is narrower than a bin of the
block's record (mode 1 of the benchmark: 2ζf ≈ 0.005 Hz against 1/160 s) is biased by
an amount that depends on where the frequency falls between the bins: on synthetic
blocks of the benchmark's (10 × 16 s, ζ of its Rayleigh damping, exact frequencies) the
inverse-variance-weighted mean of mode 1 is off by 0.03-0.06 of a block's std (+0.006 ±
0.002 % in plane, −0.004 % out of plane, 6 720 blocks; other sub-bin positions in
docs/diagnosis.md, *h/weekfp*), and on the ten `none` weeks of the benchmark's truth by
+0.004 ± 0.004 % and −0.010 ± 0.004 %. It does not average out over blocks, so
after N blocks it is not ``σ/√N`` but ``σ·sqrt(1/N + ε²)``: :func:`systematic_whitening`."""

TAU_PRIOR_OBS = 4.0
"""Pseudo-observations of the all-modes frequency noise scale in each mode's own
(:func:`frequency_noise_by_mode`)."""
TAU_F_MIN = 0.15
"""Floor of a mode's frequency noise scale (against the identification's std)."""
NC = 4  # calibration parameters: frequency scale, ζ_0, ζ_low, ζ_high


@dataclass(frozen=True)
class ClassFit:
    """A fitted model class."""

    effects: tuple[str, ...]
    x: np.ndarray
    params: dict[str, float]
    param_std: dict[str, float]
    nuisance: dict[str, float]
    tau: dict[str, float]
    log_lik: float
    log_evidence: float
    max_corr_calibration: float
    max_corr_within: float
    at_bound: tuple[str, ...]
    success: bool
    inseparable: tuple[str, ...] = ()
    prior_limited: tuple[str, ...] = ()
    """Parameters whose posterior std exceeds PRIOR_LIMITED_RATIO of the prior's."""
    tau_f_mode: dict[int, float] = field(default_factory=dict)
    param_std_systematic: dict[str, float] = field(default_factory=dict)
    """The part of ``param_std`` that is not statistical: the effect's signature
    discrepancy (:func:`signature_discrepancy_std`) or the frequency scale's two readings
    (:func:`scale_reading_std`); ``param_std`` is the root sum of squares."""

    def tau_frequency(self, n: np.ndarray) -> np.ndarray:
        """The fitted frequency noise scale of observations of modes ``n``."""
        g = self.tau.get("frequency", 1.0)
        return np.array([self.tau_f_mode.get(int(k), g) for k in np.asarray(n)], dtype=float)


class _Problem:
    """Residuals of one model class on one set of observations."""

    def __init__(
        self,
        ctx: EffectContext,
        effects: Sequence[Effect],
        scale_prior: float | None,
    ) -> None:
        self.ctx = ctx
        self.effects = [e for e in effects if e.primary != "peaks"]
        self.params = [(e, p) for e in self.effects for p in e.parameters]
        self.scale_prior = scale_prior
        self.f1 = float(ctx.f0_out[0])
        self.f_modes = np.asarray(ctx.f0_out, dtype=float)
        self._profiles: dict[int, tuple[ObservationSet, DampingProfiles]] = {}
        self._fgroups: dict[int, tuple[ObservationSet, np.ndarray, np.ndarray]] = {}

    def inherent_penalty(self, x: np.ndarray) -> np.ndarray:
        """Soft prior: inherent damping at every model mode at most ZETA_INHERENT_MAX."""
        f = self.f_modes * math.exp(x[0])
        z = x[1] + x[2] * self.f1 / f + x[3] * f / self.f1
        return np.maximum(z - ZETA_INHERENT_MAX, 0.0) / (0.1 * ZETA_INHERENT_MAX)

    @property
    def k(self) -> int:
        return len(self.params)

    def unpack(self, x: np.ndarray) -> tuple[float, np.ndarray, list[dict[str, float]]]:
        s, d = x[0], x[1:NC]
        per = []
        i = NC
        for e in self.effects:
            vals = {}
            for p in e.parameters:
                vals[p.name] = p.to_physical(x[i])
                i += 1
            per.append(vals)
        return s, d, per

    def predict(self, x: np.ndarray, obs: ObservationSet) -> tuple[np.ndarray, np.ndarray]:
        """Predicted ln f and ζ of every observation."""
        s, d, per = self.unpack(x)
        f0 = self.ctx.f0(obs)
        lnf = np.log(f0) + s
        f = f0 * math.exp(s)
        zeta = d[0] + d[1] * self.f1 / f + d[2] * f / self.f1
        for e, p in zip(self.effects, per, strict=True):
            # the scale read as the tension at the records' reference (at_frequency_scale)
            ctx = self.ctx.at_frequency_scale(float(s)) if e.tension_at_scale else self.ctx
            dl, dz = e.predict(ctx, obs, p)
            lnf = lnf + dl
            zeta = zeta + dz
        return lnf, zeta

    def blocks(
        self, x: np.ndarray, obs: ObservationSet
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Un-scaled normalised residuals: frequency, resolved damping, bounds."""
        lnf, zeta = self.predict(x, obs)
        rf = (np.log(obs.f_hz) - lnf) / (obs.f_std_hz / obs.f_hz)
        prof = self.profiles(obs)
        r, _ = prof.residuals(zeta[obs.has_damping | obs.has_bound])
        return rf, r[~prof.censored], -r[prof.censored]

    def profiles(self, obs: ObservationSet) -> DampingProfiles:
        """The damping profiles of ``obs`` (built once per observation set)."""
        hit = self._profiles.get(id(obs))
        if hit is None or hit[0] is not obs:
            hit = (obs, DampingProfiles.of(obs))
            self._profiles[id(obs)] = hit
        return hit[1]

    def frequency_groups(self, obs: ObservationSet) -> tuple[np.ndarray, np.ndarray]:
        """:func:`frequency_groups` of ``obs`` (built once per observation set)."""
        hit = self._fgroups.get(id(obs))
        if hit is None or hit[0] is not obs:
            hit = (obs, *frequency_groups(obs))
            self._fgroups[id(obs)] = hit
        return hit[1], hit[2]

    def whitened_frequency(
        self, rf: np.ndarray, obs: ObservationSet, tf: np.ndarray | float
    ) -> tuple[np.ndarray, float]:
        """Frequency residuals ``rf/τ`` whitened for the systematic error per (mode, plane)
        (:func:`systematic_whitening`) and its log-determinant term."""
        inv, sig = self.frequency_groups(obs)
        tf = np.broadcast_to(np.asarray(tf, dtype=float), rf.shape)
        s = obs.f_std_hz / obs.f_hz * tf
        return systematic_whitening(rf / tf, s, inv, sig)

    def residuals(
        self,
        x: np.ndarray,
        obs: ObservationSet,
        tau: Mapping[str, float],
        tau_f: np.ndarray | None = None,
    ) -> np.ndarray:
        rf, rd, rb = self.blocks(x, obs)
        tf = tau["frequency"] if tau_f is None else tau_f
        rfw, _ = self.whitened_frequency(rf, obs, tf)
        parts = [rfw, rd / tau["damping"], rb, self.inherent_penalty(x)]
        if self.scale_prior is not None:
            parts.append(np.array([x[0] / self.scale_prior]))
        return np.concatenate(parts)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = [-SCALE_RANGE, 0.0, 0.0, 0.0] + [p.bounds[0] for _, p in self.params]
        hi = [SCALE_RANGE, ZETA_TERM_MAX, ZETA_TERM_MAX, ZETA_TERM_MAX] + [
            p.bounds[1] for _, p in self.params
        ]
        for j, (e, p) in enumerate(self.params):
            b = e.lower_bounds(self.ctx).get(p.name) if e.lower_bounds else None
            if b is not None:
                lo[NC + j] = max(lo[NC + j], p.to_internal(b))
        return np.array(lo, dtype=float), np.array(hi, dtype=float)

    def prior_precision(self) -> np.ndarray:
        """Diagonal precision of the Gaussian equivalents of the uniform priors, in fit
        coordinates: ``12/width²`` (a uniform prior's variance is width²/12) on the
        effect parameters (their prior ranges, not the fit's tighter ``lower_bounds``),
        on the free frequency scale (``±SCALE_RANGE``) and on the inherent-damping
        terms (``[0, ZETA_TERM_MAX]``). With a scale prior (``scale_prior``) the scale's
        Gaussian prior is already a residual row of the Jacobian, so its entry is 0."""
        w = [2.0 * SCALE_RANGE, ZETA_TERM_MAX, ZETA_TERM_MAX, ZETA_TERM_MAX]
        w += [p.width for _, p in self.params]
        prec = 12.0 / np.asarray(w, dtype=float) ** 2
        if self.scale_prior is not None:
            prec[0] = 0.0
        return prec


def posterior_covariance(J: np.ndarray, prior_precision: np.ndarray) -> np.ndarray:
    """Laplace covariance of the MAP fit, ``Σ = (JᵀJ + P)⁻¹`` (P diagonal, > 0 or 0).

    ``J`` is the Jacobian of the normalised residuals (``½‖r‖²`` = −ln L + const), so
    ``JᵀJ`` is the Gauss-Newton information; ``P`` the uniform priors' Gaussian
    equivalents (:meth:`_Problem.prior_precision`). Solved stably, not by forming and
    pseudo-inverting ``JᵀJ``: the columns are equilibrated, the stacked ``[J; P^½]`` is
    QR-factorised and ``Σ = R⁻¹R⁻ᵀ``. A pseudo-inverse *drops* a near-null direction
    of ``JᵀJ`` (a parameter aliased with the calibration: rcond 1e-15 against 5e9
    discards an eigenvalue of 2e-6), reporting a variance of ~0 along the direction
    the data do not determine at all; here the prior bounds it instead. Since
    ``JᵀJ ⪰ 0``, ``Σ ⪯ P⁻¹``: no std exceeds its prior's ``width/√12``.
    """
    A = np.vstack([np.asarray(J, dtype=float), np.diag(np.sqrt(prior_precision))])
    d = np.linalg.norm(A, axis=0)
    d = np.where(d > 0, d, 1.0)
    R = np.linalg.qr(A / d, mode="r")
    diag = np.abs(np.diag(R))
    if R.shape[0] < R.shape[1] or not np.all(diag > 1e-14 * max(diag.max(), 1e-300)):
        return np.full((A.shape[1], A.shape[1]), np.inf)
    Rinv = np.linalg.solve(R, np.eye(R.shape[0])) / d[:, None]
    return Rinv @ Rinv.T


def frequency_groups(obs: ObservationSet) -> tuple[np.ndarray, np.ndarray]:
    """Per observation its (mode, plane) group index, and per group the systematic
    frequency error's std in ``ln f``: :data:`FREQUENCY_SYSTEMATIC_FRACTION` × the
    group's median identification std (``f_std/f``)."""
    key = np.asarray(obs.n) * 2 + np.asarray(obs.plane_out, dtype=int)
    _, inv = np.unique(key, return_inverse=True)
    sf = np.asarray(obs.f_std_hz, dtype=float) / np.asarray(obs.f_hz, dtype=float)
    ng = int(inv.max()) + 1 if len(inv) else 0
    med = np.array([np.median(sf[inv == g]) for g in range(ng)])
    return inv, FREQUENCY_SYSTEMATIC_FRACTION * med


def systematic_whitening(
    r: np.ndarray, s: np.ndarray, inv: np.ndarray, sigma_sys: np.ndarray
) -> tuple[np.ndarray, float]:
    """Residuals whitened for an error common to each group, and the log-determinant term.

    ``r``: normalised residuals ``e_i/s_i`` (``e`` in ``ln f``, ``s`` its std); ``inv``
    each one's group; ``sigma_sys`` per group the std of an offset ``δ_g ~ N(0, σ_g²)``
    shared by the group's observations (:data:`FREQUENCY_SYSTEMATIC_FRACTION`). With the
    offset marginalised, a group's covariance is ``D + σ_g² 11ᵀ`` and, with ``W = Σ s_i⁻²``
    and ``ē`` the inverse-variance-weighted mean of ``e``,

        ``eᵀ(D + σ²11ᵀ)⁻¹e = Σ r_i² − W ē²·σ²W/(1 + σ²W)``,

    which is ``Σ r*_i²`` for ``r*_i = r_i − c ē/s_i``, ``c = 1 − (1 + σ²W)^-½`` (since
    ``Σ (e_i − ē)/s_i² = 0``): the group's mean is weighted as if known to
    ``sqrt(1/W + σ²)``, its scatter about the mean as before. Returns ``r*`` and
    ``−½ Σ_g ln(1 + σ_g² W_g)`` (the rest of the Gaussian's normalisation).
    """
    r = np.asarray(r, dtype=float)
    if not len(r):
        return r, 0.0
    w = 1.0 / s**2
    W = np.bincount(inv, weights=w, minlength=len(sigma_sys))
    ebar = np.bincount(inv, weights=r / s, minlength=len(sigma_sys)) / np.where(W > 0, W, 1.0)
    q = sigma_sys**2 * W
    c = 1.0 - 1.0 / np.sqrt(1.0 + q)
    return r - (c * ebar)[inv] / s, -0.5 * float(np.sum(np.log1p(q)))


def frequency_noise_by_mode(
    n: np.ndarray, r: np.ndarray, prior_obs: float = TAU_PRIOR_OBS
) -> tuple[np.ndarray, dict[int, float], float]:
    """Noise scale of the normalised frequency residuals ``r``, per mode number.

    The identification's frequency std is not equally right for every mode (on the
    benchmark's records it is 2-5x the block-to-block scatter for modes 1-4 and about
    right from mode 6 up), so one scale for all modes would weight the low modes
    down by up to 25x — among them the in-plane first mode, which carries the whole
    sag-extensibility signature. Each mode (both planes together) gets
    ``τ_n² = (Σ r² + ν τ²)/(N_n + ν)``, shrunk towards the all-modes ``τ²`` with
    ``ν`` = ``prior_obs`` pseudo-observations. Returns τ per observation, per mode,
    and the all-modes τ.
    """
    n = np.asarray(n)
    chi2 = max(float(r @ r) / len(r), 1e-12)
    modes, inv = np.unique(n, return_inverse=True)
    ss = np.bincount(inv, weights=r**2)
    cnt = np.bincount(inv)
    per = np.sqrt(np.maximum((ss + prior_obs * chi2) / (cnt + prior_obs), 1e-12))
    return per[inv], {int(m): float(t) for m, t in zip(modes, per, strict=True)}, math.sqrt(chi2)


def _profiled_log_lik(
    prob: _Problem, x: np.ndarray, obs: ObservationSet
) -> tuple[float, dict[str, float], np.ndarray, dict[int, float]]:
    """ln L with the noise scales estimated (frequency: per mode, damping: one), the
    τ found, the frequency τ per observation and per mode."""
    rf, rd, rb = prob.blocks(x, obs)
    ll = 0.0
    tau = {}
    tf_obs, tf_mode = np.ones(len(rf)), {}
    if len(rf):
        tf_obs, tf_mode, tau["frequency"] = frequency_noise_by_mode(obs.n, rf)
        rfw, logdet = prob.whitened_frequency(rf, obs, tf_obs)
        ll += float(np.sum(-0.5 * rfw**2 - np.log(tf_obs))) + logdet
    else:
        tau["frequency"] = 1.0
    for name, r in (("damping", rd),):
        if len(r):
            chi2 = max(float(r @ r) / len(r), 1e-12)
            tau[name] = math.sqrt(chi2)
            ll += -0.5 * len(r) * math.log(chi2) - 0.5 * len(r)
        else:
            tau[name] = 1.0
    ll += -0.5 * float(rb @ rb)
    pen = prob.inherent_penalty(x)
    ll += -0.5 * float(pen @ pen)
    if prob.scale_prior is not None:
        ll += -0.5 * (x[0] / prob.scale_prior) ** 2
    return ll, tau, tf_obs, tf_mode


def conditions_at_mean(obs: ObservationSet, needs: Sequence[str]) -> ObservationSet:
    """The observations with the given conditions (``wind_speed_ms``, ``temperature_c``)
    replaced by their mean over the windows that logged them: the twin of an effect
    that keeps its mean action but not its dependence on the condition."""
    col = {"wind_speed_ms": "wind_ms", "temperature_c": "temperature_c"}
    changes = {}
    for need in needs:
        v = getattr(obs, col[need])
        first = np.unique(obs.window, return_index=True)[1]
        mean = float(np.nanmean(v[first])) if np.any(np.isfinite(v)) else math.nan
        changes[col[need]] = np.where(np.isfinite(v), mean, v)
    return replace(obs, **changes)


def _starts(
    prob: _Problem, x_nuis: np.ndarray, extra: Sequence[np.ndarray] = ()
) -> list[np.ndarray]:
    """Start vectors: every effect's physical start values (grid over effects)."""
    if prob.k == 0:
        return [x_nuis]
    grids = []
    for e in prob.effects:
        sts = e.starts or (
            tuple(
                0.5 * (p.lo + p.hi) if not p.log else math.sqrt(p.lo * p.hi) for p in e.parameters
            ),
        )
        grids.append(
            [
                np.array([p.to_internal(v) for p, v in zip(e.parameters, st, strict=True)])
                for st in sts
            ]
        )
    out = []
    if len(grids) == 1:
        combos = [(g,) for g in grids[0]]
    else:
        combos = [(a, b) for a in grids[0][:3] for b in grids[1][:3]]
    for c in combos:
        out.append(np.concatenate([x_nuis, *c]))
    out.extend(extra)
    return out


def _initial_nuisance(ctx: EffectContext, obs: ObservationSet) -> np.ndarray:
    w = (obs.f_hz / obs.f_std_hz) ** 2
    s = float(np.sum(w * (np.log(obs.f_hz) - np.log(ctx.f0(obs)))) / np.sum(w))
    z = obs.zeta[obs.has_damping]
    z0 = float(np.clip(np.median(z), 1e-4, ZETA_INHERENT_MAX)) if len(z) else 2e-3
    return np.array([s, 0.6 * z0, 0.2 * z0, 0.2 * z0])


def fit_class(
    ctx: EffectContext,
    obs: ObservationSet,
    effect_names: Sequence[str],
    *,
    scale_prior: float | None = None,
    extra_starts: Sequence[np.ndarray] = (),
    only_extra_starts: bool = False,
) -> ClassFit:
    """Fit one model class (baseline + effects) to the observations.

    ``extra_starts`` are full parameter vectors tried besides the effects' own
    start values (``only_extra_starts``: instead of them, e.g. a fold started
    from the full-data optimum).
    """
    effects = [EFFECTS[n] for n in effect_names]
    prob = _Problem(ctx, effects, scale_prior)
    lo, hi = prob.bounds()
    x_nuis = _initial_nuisance(ctx, obs)
    tau = {"frequency": 1.0, "damping": 1.0}
    tau_f = None
    best = None
    raw = (
        list(extra_starts)
        if (only_extra_starts and extra_starts)
        else _starts(prob, x_nuis, extra_starts)
    )
    starts = [np.clip(x, lo + 1e-12, hi - 1e-12) for x in raw]
    for _pass in range(2):
        cands = starts if best is None else [best.x]
        results = []
        for x0 in cands:
            x0 = np.clip(x0, lo + 1e-9 * (hi - lo), hi - 1e-9 * (hi - lo))
            r = least_squares(
                prob.residuals,
                x0,
                bounds=(lo, hi),
                args=(obs, tau, tau_f),
                method="trf",
                x_scale="jac",
                max_nfev=200,
            )
            results.append(r)
        best = min(results, key=lambda r: r.cost)
        _, tau, tau_f, _ = _profiled_log_lik(prob, best.x, obs)
        tau = {k: max(v, 0.3) for k, v in tau.items()}
        tau_f = np.maximum(tau_f, TAU_F_MIN)
    x = best.x
    ll, tau_hat, _, tau_f_mode = _profiled_log_lik(prob, x, obs)
    # Laplace: the posterior covariance of the MAP fit from the τ-scaled Jacobian and
    # the priors' Gaussian equivalents (posterior_covariance)
    J = best.jac
    npar = len(x)
    cov = posterior_covariance(J, prob.prior_precision())
    k = prob.k
    params, pstd, psys, at_bound, prior_limited = {}, {}, {}, [], []
    occam = 0.0
    if k:
        idx = np.arange(NC, npar)
        ce = cov[np.ix_(idx, idx)]
        sign, logdet = np.linalg.slogdet(ce)
        widths = np.array([p.width for _, p in prob.params])
        if sign <= 0 or not np.isfinite(logdet):
            logdet = float(np.sum(np.log(widths**2 / 12.0)))
        occam = 0.5 * k * math.log(2 * math.pi) + 0.5 * logdet - float(np.sum(np.log(widths)))
        occam = min(occam, 0.0)
        for j, (e, p) in enumerate(prob.params):
            u = x[NC + j]
            val = p.to_physical(u)
            sd_u = math.sqrt(max(cov[NC + j, NC + j], 0.0))
            params[p.name] = val
            sys_u = 0.0
            if p.name == e.key and (e.signature_discrepancy > 0 or e.tension_at_scale):
                if e.signature_discrepancy > 0:
                    sys_u = signature_discrepancy_std(prob, x, obs, NC + j, e.signature_discrepancy)
                if e.tension_at_scale:  # the scale's other reading (a mass error)
                    sys_u = math.hypot(sys_u, scale_reading_std(prob, x, obs, NC + j))
                psys[p.name] = val * sys_u if p.log else sys_u
            tot_u = math.hypot(sd_u, sys_u)
            pstd[p.name] = val * tot_u if p.log else tot_u
            blo, bhi = p.bounds
            if min(u - blo, bhi - u) < 1e-3 * (bhi - blo):
                at_bound.append(p.name)
            if not sd_u <= PRIOR_LIMITED_RATIO * p.width / math.sqrt(12.0):
                prior_limited.append(p.name)
    # identifiability: correlation of sensitivity columns (data rows only)
    Jd = J[: J.shape[0] - len(prob.f_modes) - (1 if scale_prior is not None else 0)]
    norms = np.linalg.norm(Jd, axis=0)
    corr_cal, corr_within = 0.0, 0.0
    inseparable: list[str] = []
    qc = np.zeros((Jd.shape[0], 0))
    if k:
        Jn = Jd / np.where(norms > 0, norms, 1.0)
        C = np.abs(Jn.T @ Jn)
        live = norms > 0
        cal = [i for i in range(NC) if live[i]]
        for j in range(NC, npar):
            if not live[j]:  # the data do not depend on it: its std is the prior's
                continue
            for jj in range(NC, npar):
                if jj != j and live[jj]:
                    corr_within = max(corr_within, float(C[j, jj]))
        # separable at all? the smallest canonical correlation between the effect's
        # sensitivity columns and the calibration's (1: every direction the effect
        # can move the prediction, the calibration can move it too)
        cal_cols = [c for c in cal if scale_prior is None or c != 0]
        eff_cols = [j for j in range(NC, npar) if live[j]]
        if cal_cols and eff_cols:
            qc, _ = np.linalg.qr(Jd[:, cal_cols])
            qe, _ = np.linalg.qr(Jd[:, eff_cols])
            sv = np.linalg.svd(qc.T @ qe, compute_uv=False)
            corr_cal = float(np.min(sv)) if len(sv) == len(eff_cols) else 0.0
        elif not eff_cols:
            corr_cal = 1.0
        # each parameter alone: its column's projection on the calibration's span
        if cal_cols:
            for j in eff_cols:
                col = Jd[:, j]
                r = float(np.linalg.norm(qc.T @ col) / np.linalg.norm(col))
                if r > CORR_MAX:
                    inseparable.append(prob.params[j - NC][1].name)
    s, d, _ = prob.unpack(x)
    return ClassFit(
        effects=tuple(effect_names),
        x=x,
        params=params,
        param_std=pstd,
        nuisance={
            "frequency_scale_pct": 100 * (math.exp(s) - 1),
            "zeta_0": float(d[0]),
            "zeta_low": float(d[1]),
            "zeta_high": float(d[2]),
        },
        tau=tau_hat,
        tau_f_mode={k: max(v, TAU_F_MIN) for k, v in tau_f_mode.items()},
        log_lik=ll,
        log_evidence=ll + occam,
        max_corr_calibration=corr_cal,
        max_corr_within=corr_within,
        at_bound=tuple(at_bound),
        success=bool(best.success),
        inseparable=tuple(inseparable),
        prior_limited=tuple(prior_limited),
        param_std_systematic=psys,
    )


def signature_discrepancy_std(
    prob: _Problem, x: np.ndarray, obs: ObservationSet, j: int, fraction: float
) -> float:
    """Std of parameter ``j`` (fit coordinates) from an identification error along its own
    frequency signature.

    The error is taken as ``δ · g_i/|g_*|`` in ``ln f`` — the parameter's own sensitivity
    ``g_i = ∂ ln f_i/∂x_j`` (central difference at the fit) scaled to ``δ`` at the
    observation where it is largest — with ``δ ~ N(0, σ²)``, ``σ = fraction`` × the median
    ``f_std/f`` of that observation's (mode, plane): moving the data along the parameter's
    own column moves the fitted parameter by ``δ/|g_*|`` whatever the other columns, so its
    std is ``σ/|g_*|``. A model discrepancy of the identification (Kennedy & O'Hagan 2001),
    not a statistical error: it does not shrink with more blocks."""
    lo, hi = prob.bounds()
    h = 1e-4 * max(hi[j] - lo[j], 1e-12)
    xp, xm = x.copy(), x.copy()
    xp[j] = min(x[j] + h, hi[j])
    xm[j] = max(x[j] - h, lo[j])
    if xp[j] <= xm[j]:
        return 0.0
    g = (prob.predict(xp, obs)[0] - prob.predict(xm, obs)[0]) / (xp[j] - xm[j])
    if not len(g) or not np.any(np.abs(g) > 0):
        return 0.0
    i = int(np.argmax(np.abs(g)))
    same = (obs.n == obs.n[i]) & (obs.plane_out == obs.plane_out[i])
    sigma = fraction * float(np.median(obs.f_std_hz[same] / obs.f_hz[same]))
    return sigma / float(abs(g[i]))


SCALE_READING_FACTOR = 1.0 / math.sqrt(3.0)
"""The systematic std of a key parameter as a fraction of the difference ``D`` between
the frequency scale's two readings (tension change, reported; mass error): the scale is
some unknown mix of the two, its tension share ``u`` uniform on [0, 1] and the parameter
linear in ``u`` between them, so the error of the reported (tension) value has the rms
``D/√3`` — the uniform's ``D/√12`` about its mid-point and its ``D/2`` offset from the
end, in quadrature (the reported value is not moved to the mid-point: with the
benchmark's truth and any cable whose mass is known better than its tension, the
tension reading is the right one)."""


def scale_reading_std(prob: _Problem, x: np.ndarray, obs: ObservationSet, j: int) -> float:
    """Std of parameter ``j`` (fit coordinates) of an effect that reads the frequency
    scale ``s = x[0]`` as a tension change (:attr:`Effect.tension_at_scale`), from the
    other reading: a mass error (:meth:`EffectContext.at_mass_scale`).

    Frequencies alone cannot tell the two apart (``f ∝ sqrt(T/m)``). The parameter under
    the mass reading, ``x_m``, is the one whose prediction there reproduces the fitted
    prediction of the effect (its ``Δln f`` under the tension reading at ``x``) best in
    the observations' weights ``(f/f_std)²`` (Gauss-Newton to convergence; the other
    parameters and the scale as fitted). For ``temperature_tension`` with ``λ² = 0`` it is
    exact, ``α_m = α (EA + T e^{2s}) T/((EA + T) T e^{2s})`` (``≈ α e^{−2s}``, i.e. α biased
    by ≈ 2s); with sag Irvine's factors ``(1 + λ²/12)`` join, to within the sag term's
    change on the odd in-plane modes. Returns ``SCALE_READING_FACTOR |x_m − x_j|``: a
    model discrepancy, not a statistical error (it does not shrink with more blocks), so
    it goes into the reported std only — not into the fit, its evidence or its held-out
    score."""
    s = float(x[0])
    if s == 0.0:
        return 0.0
    e, par = prob.params[j - NC]
    vals = prob.unpack(x)[2][prob.effects.index(e)]
    target = e.predict(prob.ctx.at_frequency_scale(s), obs, vals)[0]
    ctx_m = prob.ctx.at_mass_scale(s)
    w = (obs.f_hz / obs.f_std_hz) ** 2

    def dl(u: float) -> np.ndarray:
        return e.predict(ctx_m, obs, {**vals, par.name: par.to_physical(u)})[0]

    h = 1e-4 * par.width
    u0 = float(x[j])
    u = u0
    for _ in range(30):
        g = (dl(u + h) - dl(u - h)) / (2.0 * h)
        den = float(np.sum(w * g * g))
        if not den > 0:
            return 0.0
        step = float(np.sum(w * g * (dl(u) - target))) / den
        u -= step
        if abs(step) <= 1e-13 * max(abs(u), h):
            break
    return SCALE_READING_FACTOR * abs(u - u0)


def predict(
    ctx: EffectContext, fit: ClassFit, obs: ObservationSet
) -> tuple[np.ndarray, np.ndarray]:
    """ln f and ζ predicted by a fitted class for any observations."""
    prob = _Problem(ctx, [EFFECTS[n] for n in fit.effects], None)
    return prob.predict(fit.x, obs)


def scale_prior_needed_pct(
    ctx: EffectContext, obs: ObservationSet, fit: ClassFit, effect: str
) -> float:
    """How well the frequency scale (tension and mass) would have to be known a priori
    for the effect's key parameter to be told from it [%, one standard deviation].

    A third of the frequency shift, inverse-variance averaged over the observations,
    that the key parameter makes from one end of its prior range to the other (the
    other parameters at their fitted values): with a scale prior that tight, the full
    effect stands 3σ above the prior's spread. For ``boundary_restraint`` the shift is
    the uniform ``2χ sqrt(EI/T)/L`` (docs/diagnosis.md "Limits").
    """
    eff = EFFECTS[effect]
    par = next(q for q in eff.parameters if q.name == eff.key)
    p = {q.name: fit.params.get(q.name, q.to_physical(0.5 * sum(q.bounds))) for q in eff.parameters}
    dl_lo, _ = eff.predict(ctx, obs, {**p, eff.key: par.lo})
    dl_hi, _ = eff.predict(ctx, obs, {**p, eff.key: par.hi})
    w = (obs.f_hz / obs.f_std_hz) ** 2
    shift = abs(float(np.sum(w * (dl_hi - dl_lo)) / np.sum(w)))
    return 100.0 * shift / 3.0


# ---------------------------------------------------------------------------
# held-out scoring


def time_folds(start_s: np.ndarray, n_folds: int = 5) -> list[np.ndarray]:
    """Contiguous time blocks of windows (indices in time order)."""
    nw = len(start_s)
    if nw < 4:
        raise ModelInputError("records", f"need at least 4 windows for held-out scoring, got {nw}")
    k = int(min(n_folds, nw // 2))
    order = np.argsort(start_s, kind="stable")
    return [np.sort(b) for b in np.array_split(order, k)]


OFFSET_RANGE = 0.3
"""Search range of a group's damping offset (± in ζ: IDENT's whole search range)."""
OFFSET_GRID = 33
"""Grid points across a group's bracket on which its offset's global minimum is sought
before the Newton refinement (the censored outlier mixture makes the cost non-convex)."""


def _profile_group_offsets(
    pred: np.ndarray, prof: DampingProfiles, groups: np.ndarray, keep: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Maximum-likelihood offset of each group's damping from its prediction, and its std.

    Every observation of the group enters with its profile (:meth:`DampingProfiles.residuals`):
    the offset δ minimises ``c(δ) = ½ Σ r_i(ζ_pred,i + δ)²``. Censored observations add
    their one-sided information, so a group's offset is not the mean of only the blocks
    whose profile happened to close below (at the low modes those are the blocks whose
    maximum came out high: on the benchmark's `none` and aero records, seed 0, the
    two-sided blocks alone put modes 1-3 at ln k = +0.50, +0.43, +0.27 of the truth, all
    blocks at +0.02 … +0.04; docs/diagnosis.md).

    δ is the root of ``c′(δ)`` (monotone for two-piece normal profiles, whose signed
    roots are increasing and piecewise linear; the censored outlier mixture makes it a
    local minimum), bracketed between the lowest profile maximum and the highest
    resolved one (outside, every term's slope has one sign; within ±:data:`OFFSET_RANGE`)
    and found by Newton steps, exact within a segment of every profile, with bisection
    where a step leaves the bracket (a minimum on a kink), started in the cell of the
    lowest cost on a grid of :data:`OFFSET_GRID` points across the bracket: the censored
    outlier mixture makes the cost non-convex, and a local minimum found from elsewhere
    moved the truth's held-out gap of aero case 67 (seed 0) by a factor 3. The std is the
    *secant* one,
    ``|δ|/sqrt(2 [c(0) − c(δ)])``: ``(δ/std)²`` is then the group's likelihood-ratio
    statistic against no offset, whatever side of each profile the prediction lies on.
    (Before, Gauss-Newton steps and the std ``(Σ r_i′²)^{-1/2}`` at δ: when δ landed on a
    profile's maximum — always for a group of one block — that was the slope of
    whichever side the last step left it on, and a profile whose lower side is 20× the
    narrower put one such group at z² ≈ 760, the whole held-out gap of grouping 2 on
    aero case 65 of seed 0.) For Gaussian observations both are the inverse-variance-
    weighted mean residual and its standard error; at δ = 0 the std is the curvature's.
    Only groups with at least one resolved observation are returned (groups in order of
    their keys among ``keep``)."""
    _, delta, sd = _group_offsets(pred, prof, groups, keep)
    return delta, sd


def _group_offsets(
    pred: np.ndarray, prof: DampingProfiles, groups: np.ndarray, keep: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_profile_group_offsets` with the groups' keys: (keys, offsets, stds)."""
    pred, g = pred[keep], groups[keep]
    sub = DampingProfiles(*(getattr(prof, f)[keep] for f in DampingProfiles.__dataclass_fields__))
    keys, inv = np.unique(g, return_inverse=True)
    nk = len(keys)
    n_two = np.bincount(inv, weights=(~sub.censored).astype(float), minlength=nk)

    def grad(d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r, sl = sub.residuals(pred + d[inv])
        return (
            np.bincount(inv, weights=r * sl, minlength=nk),
            np.bincount(inv, weights=sl * sl, minlength=nk),
            np.bincount(inv, weights=r * r, minlength=nk),
        )

    # bracket: below every profile's maximum (a bound's: the bound) each cost term is
    # non-increasing in δ (censored ones flat), above every resolved one's non-decreasing
    m = np.where(sub.bound_only, sub.bound, sub.ml) - pred
    m = np.where(np.isfinite(m), m, 0.0)
    lo = np.full(nk, OFFSET_RANGE)
    np.minimum.at(lo, inv, m)
    hi = np.full(nk, -OFFSET_RANGE)
    np.maximum.at(hi, inv, np.where(sub.censored, -OFFSET_RANGE, m))
    lo = np.clip(lo - 1e-9, -OFFSET_RANGE, OFFSET_RANGE)
    hi = np.clip(np.maximum(hi, lo) + 1e-9, -OFFSET_RANGE, OFFSET_RANGE)
    # the censored outlier mixture makes c non-convex: the global minimum's cell on a
    # grid of OFFSET_GRID points across the bracket first, then safeguarded Newton (exact
    # within a segment of every profile) with bisection where the step leaves the cell
    # (a minimum on a kink); only unfinished groups evaluated
    kg = OFFSET_GRID
    t = np.linspace(0.0, 1.0, kg)
    grid = lo[None, :] + t[:, None] * (hi - lo)[None, :]  # (kg, nk)
    tiled = DampingProfiles(
        *(
            np.tile(getattr(sub, f), (kg, 1)) if f == "knots" else np.tile(getattr(sub, f), kg)
            for f in DampingProfiles.__dataclass_fields__
        )
    )
    rg, _ = tiled.residuals(np.tile(pred, kg) + grid[:, inv].ravel())
    cg = np.bincount(
        (np.arange(kg)[:, None] * nk + inv[None, :]).ravel(), weights=rg * rg, minlength=kg * nk
    ).reshape(kg, nk)
    best = np.argmin(cg, axis=0)
    cols = np.arange(nk)
    delta = grid[best, cols]
    lo = grid[np.maximum(best - 1, 0), cols]
    hi = grid[np.minimum(best + 1, kg - 1), cols]
    act = np.ones(nk, bool)
    for _ in range(80):
        rows = act[inv]
        if not rows.any():
            break
        r, sl = DampingProfiles(
            *(getattr(sub, f)[rows] for f in DampingProfiles.__dataclass_fields__)
        ).residuals(pred[rows] + delta[inv[rows]])
        gr = np.bincount(inv[rows], weights=r * sl, minlength=nk)
        cv = np.bincount(inv[rows], weights=sl * sl, minlength=nk)
        up = act & (gr > 0)
        dn = act & (gr <= 0)
        hi = np.where(up, delta, hi)
        lo = np.where(dn, delta, lo)
        newton = delta - np.divide(gr, cv, out=np.zeros(nk), where=cv > 0)
        inside = (newton > lo) & (newton < hi) & (cv > 0)
        step = np.where(inside, newton, 0.5 * (lo + hi))
        fin = act & ((np.abs(step - delta) < 1e-13) | (hi - lo < 1e-10))  # ζ to 1e-10
        delta = np.where(act, step, delta)
        act = act & ~fin
    _, curv, c1 = grad(delta)
    c0 = grad(np.zeros(nk))[2]
    lr = np.maximum(c0 - c1, 0.0)  # 2 [c(0) − c(δ)]
    with np.errstate(divide="ignore", invalid="ignore"):
        sd_curv = 1.0 / np.sqrt(curv)
        sd_sec = np.abs(delta) / np.sqrt(lr)
    small = lr < 1e-12
    sd = np.where(small, sd_curv, sd_sec)
    sd = np.where(np.isfinite(sd) & (sd > 0), sd, np.inf)  # (no information: weight 0)
    ok = n_two > 0
    return keys[ok], delta[ok], sd[ok]


def damping_noise_by_mode(
    obs: ObservationSet, groups: np.ndarray, prior_obs: float = TAU_PRIOR_OBS
) -> dict[int, float]:
    """Noise scale of the damping profiles per mode number, from their own scatter.

    IDENT's profiles are too narrow, and not equally for every mode: on the benchmark's
    records the resolved blocks scatter about their group's own maximum-likelihood value
    (groups: ``groups``, e.g. fold × mode × plane × wind-speed tercile, within which
    neither an effect nor the conditions change the true damping much) by a median
    1.04-1.13× their profiles' width at modes 1-8 and 1.12-1.21× at modes 9-14 (by
    effect and seed; single cases up to 1.7), and the truth's mean squared signed root
    over them is 1.2-1.5 (damper cases 1.5; modes 9-14 1.8): scored with IDENT's widths,
    the truth itself kept a held-out "gap" of ``sqrt(τ² − 1)`` group-mean stds
    (docs/diagnosis.md, *Fit*). Per mode
    (both planes): ``τ_n² = (Σ r² + ν τ²)/(dof_n + ν)``, the signed roots r of the
    two-sided observations at their group's offset from 0 (:func:`_group_offsets`; the
    censored ones inform the offset), ``dof_n`` their count less one per group, shrunk
    towards the all-modes ``τ²`` with ``ν`` = ``prior_obs`` pseudo-observations (floor
    0.3, as the fit's). Model-free: no class's prediction enters, so it is the same for
    before and after and for every class. Modes without a resolved block are absent."""
    sel = obs.has_damping | obs.has_bound
    if not np.any(sel):
        return {}
    prof = DampingProfiles.of(obs)
    g = np.asarray(groups)[sel]
    n = obs.n[sel]
    keys, delta, _ = _group_offsets(np.zeros(len(g)), prof, g, np.ones(len(g), bool))
    if not len(keys):
        return {}
    pos = np.minimum(np.searchsorted(keys, g), len(keys) - 1)
    has = (keys[pos] == g) & ~prof.censored
    r, _ = prof.residuals(delta[pos])
    modes = np.unique(n[has])
    ss = np.array([np.sum(r[has & (n == m)] ** 2) for m in modes])
    cnt = np.array([np.sum(has & (n == m)) for m in modes], dtype=float)
    ng = np.array([len(np.unique(g[has & (n == m)])) for m in modes], dtype=float)
    dof = cnt - ng
    if dof.sum() <= 0:
        return {}
    chi2 = float(ss.sum() / dof.sum())
    tau = np.sqrt((ss + prior_obs * chi2) / (dof + prior_obs))
    return {int(m): max(float(t), 0.3) for m, t in zip(modes, tau, strict=True)}


def damping_offsets_by_mode(
    obs: ObservationSet, zeta_pred: np.ndarray
) -> dict[tuple[str, int], tuple[float, float, float, int]]:
    """Per (axis, mode): the damping's maximum-likelihood offset from ``zeta_pred`` over
    every block's profile (:func:`_profile_group_offsets`), its standard error, the χ²/dof
    of the profiles' residuals there (scatter: the caller inflates the error by it) and
    the number of blocks, for the pairs with at least one resolved block (the *where*
    breakdown, :func:`model.diagnosis.where.breakdown`)."""
    sel = obs.has_damping | obs.has_bound
    if not np.any(sel):
        return {}
    prof = DampingProfiles.of(obs)
    axes = sorted(set(obs.axis[sel].tolist()))
    code = np.array([axes.index(a) for a in obs.axis[sel]]) * 1000 + obs.n[sel]
    keep = np.ones(len(code), bool)
    mean, sd = _profile_group_offsets(zeta_pred[sel], prof, code, keep)
    keys = np.unique(code)
    n_two = np.array([np.sum((code == k) & ~prof.censored) for k in keys])
    keys = keys[n_two > 0]
    out = {}
    for k, m, e in zip(keys, mean, sd, strict=True):
        g = code == k
        r, _ = DampingProfiles(
            *(getattr(prof, f)[g] for f in DampingProfiles.__dataclass_fields__)
        ).residuals(zeta_pred[sel][g] + m)
        chi2 = float(r @ r) / max(int(g.sum()) - 1, 1)
        out[(axes[int(k) // 1000], int(k) % 1000)] = (float(m), float(e), chi2, int(g.sum()))
    return out


@dataclass
class HeldOut:
    """Held-out scores of one class, pooled over the folds.

    The gap is computed on *group means*: residuals are averaged within groups of
    one fold, mode, axis and condition bin (temperature and wind-speed terciles),
    so the measurement noise (which the excess estimate must subtract) is
    averaged down while every systematic pattern of §2.2 survives.
    """

    log_pred: float = 0.0
    parts: dict[str, list] = field(
        default_factory=lambda: {"frequency": [], "damping": [], "peaks": []}
    )
    profiles: dict[str, list] = field(default_factory=dict)
    scale: dict[int, float] = field(default_factory=dict)
    """Noise scale of the damping group means per mode number (:func:`damping_noise_by_mode`;
    the same for every class); 1 for modes not in it."""

    def add(self, quantity: str, r: np.ndarray, sigma: np.ndarray, groups: np.ndarray) -> None:
        """Add residuals ``r`` with standard deviations ``sigma`` (gap units) and group keys."""
        self.parts[quantity].append(
            (np.asarray(r, float), np.asarray(sigma, float), np.asarray(groups))
        )

    def add_profiles(
        self, quantity: str, pred: np.ndarray, prof: DampingProfiles, groups: np.ndarray
    ) -> None:
        """Add observations that bring a profile likelihood (:class:`DampingProfiles`, in
        the order of its rows) at the predictions ``pred`` [ζ]; their group means are the
        groups' maximum-likelihood offsets (:func:`_profile_group_offsets`), in pp."""
        self.profiles.setdefault(quantity, []).append((np.asarray(pred, float), prof, groups))

    @staticmethod
    def _keep(g: np.ndarray, footprint: frozenset) -> np.ndarray:
        base = g // 10  # (fold*100 + n)*2 + plane, see _group_keys
        return np.array([(int((b // 2) % 100), int(b % 2)) in footprint for b in base], dtype=bool)

    def _group_means(
        self, quantity: str, grouping: int, footprint: frozenset | None = None
    ) -> tuple[np.ndarray, np.ndarray] | None:
        if self.profiles.get(quantity):
            means, sds = [], []
            for pred, prof, g in self.profiles[quantity]:
                g = g[:, grouping]
                keep = np.ones(len(g), bool) if footprint is None else self._keep(g, footprint)
                if keep.any():
                    keys, m, sd = _group_offsets(pred, prof, g, keep)
                    mode = (keys // 10 // 2) % 100  # see _group_keys
                    sd = sd * np.array([self.scale.get(int(k), 1.0) for k in mode])
                    means.append(100.0 * m)
                    sds.append(100.0 * sd)
            if not means or not sum(len(m) for m in means):
                return None
            return np.concatenate(means), np.concatenate(sds)
        if not self.parts[quantity]:
            return None
        r = np.concatenate([p[0] for p in self.parts[quantity]])
        s = np.concatenate([p[1] for p in self.parts[quantity]])
        g = np.concatenate([p[2] for p in self.parts[quantity]])
        g = g[:, 0] if g.ndim == 1 else g[:, grouping]
        if footprint is not None and quantity != "peaks":
            keep = self._keep(g, footprint)
            if not keep.any():
                return None
            r, s, g = r[keep], s[keep], g[keep]
        _, inv = np.unique(g, return_inverse=True)
        w = 1.0 / s**2
        sw = np.bincount(inv, weights=w)
        mean = np.bincount(inv, weights=w * r) / sw
        return mean, 1.0 / np.sqrt(sw)

    def noise(self, quantity: str, grouping: int = 0) -> float | None:
        """Inverse-variance-weighted RMS standard deviation of the group means."""
        gm = self._group_means(quantity, grouping)
        if gm is None:
            return None
        return math.sqrt(len(gm[1]) / np.sum(1.0 / gm[1] ** 2))

    def gap(
        self, quantity: str, grouping: int = 0, footprint: frozenset | None = None
    ) -> float | None:
        """Held-out systematic residual in excess of the noise, inverse-variance weighted
        over the group means: ``sqrt(max(Σ(r̄/σ̄)² − n_groups, 0)/Σσ̄⁻²)`` (%, pp, dB).

        grouping 0: fold × mode × plane; 1: also temperature tercile; 2: also
        wind-speed tercile. ``footprint``: only the (mode, plane out) pairs given."""
        gm = self._group_means(quantity, grouping, footprint)
        if gm is None:
            return None
        mean, sd = gm
        z2 = float(np.sum((mean / sd) ** 2))
        return math.sqrt(max(z2 - len(mean), 0.0) / float(np.sum(1.0 / sd**2)))


GROUPINGS = (0, 1, 2)


def condition_bins(obs: ObservationSet) -> tuple[np.ndarray, np.ndarray]:
    """Per observation: temperature tercile and wind-speed tercile (0 when absent)."""
    out = []
    for col in (obs.temperature_c, obs.wind_ms):
        ok = np.isfinite(col)
        if np.sum(ok) >= 6 and np.nanstd(col) > 0:
            edges = np.nanquantile(col, [1 / 3, 2 / 3])
            out.append(np.where(ok, np.searchsorted(edges, np.nan_to_num(col)), 0))
        else:
            out.append(np.zeros(len(col), dtype=int))
    return out[0], out[1]


def _group_keys(test: ObservationSet, fold: int, bins: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """(n_obs, 3) group keys for the three groupings of :class:`HeldOut`."""
    base = (fold * 100 + test.n) * 2 + test.plane_out.astype(int)
    return np.stack([base * 10, base * 10 + 1 + bins[0], base * 10 + 5 + bins[1]], axis=1)


def _noise_groups(
    obs: ObservationSet, folds: Sequence[np.ndarray], bins: tuple[np.ndarray, np.ndarray]
) -> np.ndarray:
    """Per observation: its fold × mode × plane × wind-speed tercile, the groups within
    which :func:`damping_noise_by_mode` measures the damping profiles' own scatter."""
    fold_of = np.zeros(obs.n_windows, dtype=int)
    for fi, w in enumerate(folds):
        fold_of[w] = fi
    return ((fold_of[obs.window] * 100 + obs.n) * 2 + obs.plane_out.astype(int)) * 3 + bins[1]


def _score(
    ctx: EffectContext,
    fit: ClassFit,
    test: ObservationSet,
    train_tau: Mapping[str, float],
    h: HeldOut,
    groups: np.ndarray,
    baseline: ClassFit | None = None,
) -> None:
    """Held-out log predictive density and gap terms of one class on one fold.

    The gap's noise is the identification's std times the *baseline's* training
    noise scale of each mode (the same for every class, so before and after are in
    the same units): the identification's std alone is 2-5x the actual scatter of the
    low modes, which hid a gap confined to them (sag: the in-plane first mode).
    """
    lnf, zeta = predict(ctx, fit, test)
    sf = test.f_std_hz / test.f_hz
    r = np.log(test.f_hz) - lnf
    tf = fit.tau_frequency(test.n)  # the training fit's noise scale of each mode
    inv, sig = frequency_groups(test)  # the systematic error per (mode, plane), as in the fit
    rw, logdet = systematic_whitening(r / (sf * tf), sf * tf, inv, sig)
    h.log_pred += float(np.sum(-0.5 * rw**2 - np.log(tf))) + logdet
    gap_scale = baseline.tau_frequency(test.n) if baseline is not None else 1.0
    h.add("frequency", 100 * r, 100 * sf * gap_scale, groups)
    sel = test.has_damping | test.has_bound
    if np.any(sel):
        prof = DampingProfiles.of(test)
        r, _ = prof.residuals(zeta[sel])
        two, td = ~prof.censored, train_tau["damping"]
        h.log_pred += float(np.sum(-0.5 * (r[two] / td) ** 2 - math.log(td)))
        h.log_pred += float(np.sum(-0.5 * r[~two] ** 2))
        h.add_profiles("damping", zeta[sel], prof, groups[sel])


@dataclass(frozen=True)
class PeakFit:
    """support_excitation fitted on some blocks: the peak chosen, its level over the
    background (natural log of the power ratio, and in dB) and the spread of that
    level from block to block beyond the sampling spread (``tau``: a narrow-band
    anchorage motion's power changes between blocks; the model predicts that spread)."""

    frequency_hz: float | None
    level: float = 0.0
    level_std: float = 0.0
    tau: float = 0.0
    axis_index: int = 0

    @property
    def level_db(self) -> float:
        """Mean level over the background [dB]."""
        return DB_PER_NEPER * self.level

    @property
    def level_std_db(self) -> float:
        """Standard error of the mean level [dB]."""
        return DB_PER_NEPER * self.level_std


def fit_peaks(pf: PeakFeatures | None, windows: np.ndarray) -> PeakFit:
    """The strongest persistent unexplained peak of the blocks, its mean level and the
    block-to-block spread of its level (method of moments)."""
    if pf is None or len(windows) == 0:
        return PeakFit(None)
    peaks = unexplained_peaks(pf, windows)
    if not peaks:
        return PeakFit(None)
    p = peaks[0]
    x, sd = block_log_ratios(pf, p.frequency_hz, p.axis_index, windows)
    tau2 = max(float(np.var(x, ddof=1) - np.mean(sd**2)), 0.0) if len(x) > 1 else 0.0
    w = 1.0 / (sd**2 + tau2)
    level = float(np.sum(w * x) / np.sum(w))
    return PeakFit(
        p.frequency_hz, level, float(1.0 / math.sqrt(np.sum(w))), math.sqrt(tau2), p.axis_index
    )


def _peak_terms(
    pf: PeakFeatures, fit: PeakFit, ref: PeakFit, windows: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Residuals and their predictive sd at ``ref``'s peak: against ``fit``'s level
    (and spread) when it has a peak, against no peak (level 0) otherwise."""
    x, sd = block_log_ratios(pf, ref.frequency_hz, ref.axis_index, windows)
    if fit.frequency_hz is None:
        return x, sd
    return x - fit.level, np.sqrt(sd**2 + fit.tau**2)


def _score_peaks(
    pf: PeakFeatures, fit: PeakFit, ref: PeakFit, test: np.ndarray, h: HeldOut, fold: int
) -> None:
    """Held-out peak residuals at the frequency the *effect* fit chose on training."""
    if ref.frequency_hz is None:
        return
    r, sig = _peak_terms(pf, fit, ref, test)
    h.log_pred += float(np.sum(-0.5 * (r / sig) ** 2 - np.log(sig)))
    h.add("peaks", DB_PER_NEPER * r, DB_PER_NEPER * sig, np.full((len(r), 3), fold))


def peak_evidence(pf: PeakFeatures | None, pfit: PeakFit, windows: np.ndarray) -> float:
    """Laplace log evidence of a peak at ``pfit`` against none, on ``windows``.

    Gaussian in each block's log ratio: mean ``level`` and spread ``sqrt(sd² + τ²)``
    against mean 0 and the sampling sd; Ockham factor of the level on a prior 80 dB
    wide (and ½ ln n for a non-zero τ), and the look-elsewhere factor of every
    off-mode bin and axis searched.
    """
    if pf is None or pfit.frequency_hz is None:
        return 0.0
    x, sd = block_log_ratios(pf, pfit.frequency_hz, pfit.axis_index, windows)
    r1, s1 = _peak_terms(pf, pfit, pfit, windows)
    ll1 = float(np.sum(-0.5 * (r1 / s1) ** 2 - np.log(s1)))
    ll0 = float(np.sum(-0.5 * (x / sd) ** 2 - np.log(sd)))
    width = 80.0 / DB_PER_NEPER
    occam = math.log(max(pfit.level_std, 1e-6) * math.sqrt(2 * math.pi) / width)
    if pfit.tau > 0:
        occam -= 0.5 * math.log(len(x))
    occam -= math.log(max(pf.n_tests, 1))
    return ll1 - ll0 + min(occam, 0.0)


# ---------------------------------------------------------------------------
# the diagnosis


PARAMETER_STATUS = (
    "not_separable",
    "at_prior_bound",
    "prior_limited",
    "weakly_identified",
    "identified",
)
"""What a fitted parameter's ``± std`` means, first that applies:
``not_separable`` (its sensitivity lies in the calibration's span: the value is
whatever the calibration left, the std the prior's), ``at_prior_bound`` (the data
push it to the end of its range: the Laplace std of a truncated posterior is no
interval), ``prior_limited`` (posterior std > PRIOR_LIMITED_RATIO of the prior's:
the std restates the range), ``weakly_identified`` (std > 50 % of the value),
``identified`` (the std is the measurement's)."""


def parameter_status(
    params: Mapping[str, float], fitc: ClassFit, weak: Sequence[str] = ()
) -> dict[str, str]:
    """Each parameter's :data:`PARAMETER_STATUS` from the class fit's flags."""
    out = {}
    for name in params:
        if name in fitc.inseparable:
            out[name] = "not_separable"
        elif name in fitc.at_bound:
            out[name] = "at_prior_bound"
        elif name in fitc.prior_limited:
            out[name] = "prior_limited"
        elif name in weak:
            out[name] = "weakly_identified"
        else:
            out[name] = "identified"
    return out


def _pair_name(names: Sequence[str]) -> str:
    return "+".join(names)


def diagnose_features(
    ctx: EffectContext,
    windows: Sequence[WindowFeatures],
    *,
    candidates: Sequence[str] | None = None,
    n_folds: int = 5,
    scale_prior_pct: float | None = None,
    try_pairs: bool = True,
) -> dict:
    """The diagnosis answer (CONTRACT "Diagnosis answer") from window features.

    Parameters
    ----------
    ctx: the baseline model's context (:func:`model.diagnosis.context`).
    windows: features of every record window.
    candidates: effect names to try (default: all of the library).
    n_folds: time blocks for the held-out scoring.
    scale_prior_pct: standard deviation of the baseline's frequency scale, when
        tension and mass are known independently (e.g. lift-off tests); None (the
        default) leaves it free, as after a mass recalibration on these records.
    try_pairs: try two effects together when one does not explain the gap.
    """
    names = list(candidates) if candidates is not None else list(EFFECTS)
    for n in names:
        if n not in EFFECTS:
            raise ModelInputError(
                "candidates", f"unknown effect {n!r} (known: {', '.join(EFFECTS)})"
            )
    obs, ws = stack_features(windows, n_max=ctx.n_max)
    sp = None if scale_prior_pct is None else scale_prior_pct / 100.0
    # effects whose conditions are absent cannot be fitted
    skipped = {}
    for n in list(names):
        for need in EFFECTS[n].needs:
            col = {"temperature_c": obs.temperature_c, "wind_speed_ms": obs.wind_ms}[need]
            if np.sum(np.isfinite(col)) < 3 or np.nanstd(col) == 0:
                skipped[n] = f"needs {need} in the records' conditions (varying)"
                names.remove(n)
                break
    mode_f = np.concatenate([ctx.f0_in, ctx.f0_out])
    # the search for peaks that belong to no cable mode stops at the highest modelled
    # mode: above it lie the cable's own higher modes (n > n_max), which are not in
    # the model's list and would read as "unexplained" peaks
    pf = peak_features(ws, mode_f, f_max_hz=float(mode_f.max()))
    if "support_excitation" in names and pf is None:
        skipped["support_excitation"] = "needs the records' spectra"
        names.remove("support_excitation")
    folds = time_folds(obs.start_s, n_folds)
    classes: list[tuple[str, ...]] = [(), *[(n,) for n in names]]

    # full-data fits
    full = {
        c: fit_class(ctx, obs, [n for n in c if n != "support_excitation"], scale_prior=sp)
        for c in classes
    }
    all_w = np.arange(obs.n_windows)
    peak_full = fit_peaks(pf, all_w)
    # an effect that needs a condition is named for following it: its evidence against
    # its own twin fitted with that condition held at its mean (for aerodynamic damping,
    # ζ ∝ Ū/f: a damping excess that does not follow the wind, e.g. a damper's)
    condition_ev = {
        c: full[c].log_evidence
        - fit_class(
            ctx,
            conditions_at_mean(obs, EFFECTS[c[0]].needs),
            list(c),
            scale_prior=sp,
            extra_starts=[full[c].x],
        ).log_evidence
        for c in classes
        if len(c) == 1 and EFFECTS[c[0]].needs
    }

    # held-out
    bins = condition_bins(obs)
    tau_d = damping_noise_by_mode(obs, _noise_groups(obs, folds, bins))
    held = {c: HeldOut(scale=tau_d) for c in classes}
    base_fold: dict[int, ClassFit] = {}  # the baseline's training fit per fold
    for fi, test_w in enumerate(folds):
        train_w = np.setdiff1d(all_w, test_w)
        tr, te = obs.subset(train_w), obs.subset(test_w)
        gk = _group_keys(te, fi, tuple(b[np.isin(obs.window, test_w)] for b in bins))
        if len(te.n) == 0 or len(tr.n) == 0:
            continue
        pk_train = fit_peaks(pf, train_w)
        for c in classes:
            f = fit_class(
                ctx,
                tr,
                [n for n in c if n != "support_excitation"],
                scale_prior=sp,
                extra_starts=[full[c].x],
                only_extra_starts=True,
            )
            if not c:
                base_fold[fi] = f
            _score(ctx, f, te, f.tau, held[c], gk, base_fold.get(fi))
            if pf is not None:
                use = pk_train if "support_excitation" in c else PeakFit(None)
                _score_peaks(pf, use, pk_train, test_w, held[c], fi)

    def footprint(c: tuple[str, ...], fitc: ClassFit) -> frozenset | None:
        """(mode, plane out) pairs where the fitted effects change the frequency or the
        damping by ≥ 10 % of their largest change (None: every mode)."""
        pure = [n for n in c if n != "support_excitation"]
        if not pure:
            return None
        lnf, zeta = predict(ctx, fitc, obs)
        lnf0, zeta0 = predict(ctx, replace(fitc, effects=()), obs)
        d = np.maximum(np.abs(lnf - lnf0) / np.max(np.abs(lnf - lnf0) + 1e-300), 0.0)
        dz = np.abs(zeta - zeta0)
        d = np.maximum(d, dz / (np.max(dz) + 1e-300))
        on = d >= 0.1
        pairs = frozenset(
            zip(obs.n[on].tolist(), obs.plane_out[on].astype(int).tolist(), strict=True)
        )
        return pairs or None

    def summary(c: tuple[str, ...], fitc: ClassFit, h: HeldOut, h0: HeldOut, ev: float) -> dict:
        # the gap is quoted on the quantity (among those the effects act on) whose
        # baseline held-out gap is largest against its own noise
        acts = [q for n in c for q in EFFECTS[n].acts_on] if c else ["frequency"]

        def weight(q: str) -> float:
            g = h0.gap(q)
            noise = h0.noise(q)
            return (g or 0.0) / noise if noise else (g or 0.0)

        primary = max(dict.fromkeys(acts), key=weight)
        # the modes the class changes (its footprint, for before and after alike): an
        # effect confined to a few modes (sag: the in-plane first) is judged where it acts,
        # not diluted by the rest of the modes' residuals it does not claim to explain
        fp = footprint(c, fitc) if c else None
        # the grouping on which the baseline's gap shows most, for before and after alike
        grouping = max(GROUPINGS, key=lambda g: h0.gap(primary, g, fp) or 0.0)
        before, after = h0.gap(primary, grouping, fp), h.gap(primary, grouping, fp)
        shrink = None
        if before is not None and after is not None and before > 0:
            shrink = 100.0 * (1.0 - after / before)
        params = dict(fitc.params)
        pstd = dict(fitc.param_std)
        if "support_excitation" in c:
            params.pop("f_s_hz", None)
            params.update({"f_s_hz": peak_full.frequency_hz, "level_db": peak_full.level_db})
            pstd.update({"level_db": peak_full.level_std_db})
        flags = []
        if fitc.max_corr_calibration > CORR_MAX:
            flags.append("not_separable_from_calibration")
        for name in fitc.inseparable:
            flags.append(f"{name}_not_separable")
        if fitc.max_corr_within > 0.95:
            flags.append("parameters_correlated")
        for b in fitc.at_bound:
            flags.append(f"{b}_at_prior_bound")
        for b in fitc.prior_limited:
            flags.append(f"{b}_prior_limited")
        weak = []
        for n in c:
            eff = EFFECTS[n]
            for p in eff.parameters:
                v, sd = params.get(p.name), pstd.get(p.name)
                if v is not None and sd is not None and v and abs(sd / v) > 0.5:
                    flags.append(f"{p.name}_weakly_identified")
                    weak.append(p.name)
        status = parameter_status(params, fitc, weak)
        gain = h.log_pred - h0.log_pred
        return {
            "effect": _pair_name(c) if c else "none",
            "effects": list(c),
            "parameters": params,
            "parameter_std": pstd,
            "parameter_std_systematic": dict(fitc.param_std_systematic),
            "parameter_status": status,
            "holdout_gap_before": before,
            "holdout_gap_after": after,
            "gap_quantity": primary,
            "gap_unit": {"frequency": "%", "damping": "% of critical (pp)", "peaks": "dB"}[primary],
            "shrink_pct": shrink,
            "evidence": ev,
            "holdout_log_predictive_gain": gain,
            "holdout_gaps_after": {q: h.gap(q) for q in ("frequency", "damping", "peaks")},
            "calibration": fitc.nuisance,
            "max_sensitivity_correlation": fitc.max_corr_calibration,
            "flags": flags,
        }

    lnz0 = full[()].log_evidence
    rows = {}
    for c in classes:
        ev = full[c].log_evidence - lnz0
        if "support_excitation" in c:
            ev += peak_evidence(pf, peak_full, all_w)
        rows[c] = summary(c, full[c], held[c], held[()], ev)
        if c in condition_ev:
            rows[c]["condition_evidence"] = condition_ev[c]
            if condition_ev[c] < EVIDENCE_MIN:
                rows[c]["flags"].append(f"not_following_{EFFECTS[c[0]].needs[0]}")

    def supported(row: dict, ref_ev: float = 0.0, ref_gain: float = 0.0) -> bool:
        return (
            row["evidence"] - ref_ev >= EVIDENCE_MIN
            and row["holdout_log_predictive_gain"] - ref_gain >= HOLDOUT_GAIN_MIN
            and "not_separable_from_calibration" not in row["flags"]
            and not any(f"{EFFECTS[n].key}_not_separable" in row["flags"] for n in row["effects"])
            and not any(f.startswith("not_following_") for f in row["flags"])
        )

    sup = [c for c in classes if c and supported(rows[c])]
    sup.sort(key=lambda c: -rows[c]["evidence"])
    pair_row = None
    if try_pairs and len(sup) >= 2:
        b = sup[0]
        for other in sup[1:3]:
            c = (*b, *other)
            pure = [n for n in c if n != "support_excitation"]
            extra = []
            fb, fo = full[b], full[other]
            if len(pure) == 2:
                extra = [np.concatenate([fb.x, fo.x[NC:]])]
            fitc = fit_class(ctx, obs, pure, scale_prior=sp, extra_starts=extra)
            h = HeldOut(scale=tau_d)
            for fi, test_w in enumerate(folds):
                train_w = np.setdiff1d(all_w, test_w)
                tr, te = obs.subset(train_w), obs.subset(test_w)
                gk = _group_keys(te, fi, tuple(b[np.isin(obs.window, test_w)] for b in bins))
                f = fit_class(
                    ctx, tr, pure, scale_prior=sp, extra_starts=[fitc.x], only_extra_starts=True
                )
                _score(ctx, f, te, f.tau, h, gk, base_fold.get(fi))
                if pf is not None:
                    pk_train = fit_peaks(pf, train_w)
                    use = pk_train if "support_excitation" in c else PeakFit(None)
                    _score_peaks(pf, use, pk_train, test_w, h, fi)
            ev = (
                fitc.log_evidence
                - lnz0
                + (peak_evidence(pf, peak_full, all_w) if "support_excitation" in c else 0.0)
            )
            row = summary(c, fitc, h, held[()], ev)
            if supported(row, rows[b]["evidence"], rows[b]["holdout_log_predictive_gain"]):
                if pair_row is None or row["evidence"] > pair_row["evidence"]:
                    pair_row = row
    effects_rows = sorted(rows.values(), key=lambda r: -r["evidence"])
    if pair_row is not None:
        effects_rows.insert(0, pair_row)
    # verdict
    pool = [rows[()]] + [rows[c] for c in sup] + ([pair_row] if pair_row else [])
    lz = np.array([r["evidence"] for r in pool])
    prob = np.exp(lz - lz.max())
    prob /= prob.sum()
    if pair_row is not None:
        best_row = pair_row
    elif sup:
        best_row = rows[sup[0]]
    else:
        best_row = rows[()]
    conf = float(prob[[r is best_row for r in pool].index(True)])
    if best_row is rows[()]:
        # none: against every effect that predicts better out of sample at all
        alt = [
            rows[c]["evidence"] for c in classes if c and rows[c]["holdout_log_predictive_gain"] > 0
        ]
        lz = np.array([0.0, *alt])
        p = np.exp(lz - lz.max())
        conf = float(p[0] / p.sum())
    verdict = {
        "effect": best_row["effects"][0] if best_row["effects"] else "none",
        "effects": best_row["effects"] or ["none"],
        "confidence": conf,
        "parameters": best_row["parameters"],
        "parameter_std": best_row["parameter_std"],
        "parameter_std_systematic": best_row.get("parameter_std_systematic", {}),
        "parameter_status": best_row["parameter_status"],
        "shrink_pct": best_row["shrink_pct"],
    }
    # where: residuals of the calibrated baseline on all data
    f0 = full[()]
    lnf, zeta = predict(ctx, f0, obs)
    res = Residuals(
        obs=obs,
        r_f=np.log(obs.f_hz) - lnf,
        s_f=obs.f_std_hz / obs.f_hz,
        r_z=np.where(obs.has_damping, obs.zeta - zeta, np.nan),
        s_z=np.where(obs.has_damping, obs.zeta_std, np.nan),
        f_model_hz=np.exp(lnf),
        zeta_model=zeta,
        damping_offset=damping_offsets_by_mode(obs, zeta),
    )
    peaks = unexplained_peaks(pf) if pf is not None else []
    where = breakdown(res)
    for p in peaks:
        where.append(
            {
                "quantity": "peak",
                "mode": None,
                "axis": None,
                "frequency_hz": p.frequency_hz,
                "residual_pct": None,
                "peak_axis": p.axis,
                "excess_db": p.mean_excess_db,
                "fraction_of_windows": p.fraction_of_windows,
                "z": p.z,
                "significant": True,
            }
        )
    dm = obs.has_damping
    rel_d = (obs.zeta[dm] - zeta[dm]) / np.maximum(zeta[dm], 1e-6)
    baseline = {
        "frequency_rms_pct": 100.0 * float(np.sqrt(np.mean(res.r_f**2))),
        "frequency_noise_rms_pct": 100.0 * float(np.sqrt(np.mean(res.s_f**2))),
        "damping_rms_pct": 100.0 * float(np.sqrt(np.mean(rel_d**2))) if dm.any() else None,
        "damping_rms_pp": 100.0 * float(np.sqrt(np.mean((obs.zeta[dm] - zeta[dm]) ** 2)))
        if dm.any()
        else None,
        "damping_noise_rms_pp": 100.0 * float(np.sqrt(np.mean(obs.zeta_std[dm] ** 2)))
        if dm.any()
        else None,
        "calibration": f0.nuisance,
        "holdout_gaps": {q: held[()].gap(q) for q in ("frequency", "damping", "peaks")},
    }
    # effects these records cannot test at all: say so, and what would make them testable
    not_identifiable = []
    for c in classes:
        if len(c) != 1 or c[0] == "support_excitation":
            continue
        row, eff = rows[c], EFFECTS[c[0]]
        if not (
            "not_separable_from_calibration" in row["flags"]
            or f"{eff.key}_not_separable" in row["flags"]
        ):
            continue
        entry = {"effect": c[0], "parameter": eff.key}
        if eff.primary == "frequency":
            entry["reason"] = (
                "with these modes its effect on the frequencies is a uniform shift, which "
                "the free frequency scale (the mass/tension calibration) absorbs"
            )
            if scale_prior_pct is None:
                entry["scale_prior_pct_needed"] = scale_prior_needed_pct(ctx, obs, full[c], c[0])
        else:
            entry["reason"] = (
                "with these records its effect on the damping is what the inherent-damping "
                "calibration (constant + Rayleigh) already does"
            )
        not_identifiable.append(entry)
    return {
        "baseline": baseline,
        "where": where,
        "not_identifiable": not_identifiable,
        "patterns": patterns(res, peaks),
        "by_condition": by_condition(res),
        "effects": effects_rows,
        "verdict": verdict,
        "skipped": skipped,
        "n_windows": obs.n_windows,
        "n_observations": len(obs.n),
        "folds": len(folds),
        "scale_prior_pct": scale_prior_pct,
    }


__all__ = [
    "PARAMETER_STATUS",
    "ClassFit",
    "HeldOut",
    "PeakFit",
    "diagnose_features",
    "fit_class",
    "fit_peaks",
    "frequency_noise_by_mode",
    "parameter_status",
    "peak_evidence",
    "posterior_covariance",
    "predict",
    "scale_prior_needed_pct",
    "time_folds",
]
