"""The cable's harmonic series as a constraint on overlapping modes.

A taut string has ``f_n = n f0``; bending stiffness raises the higher modes,
``f_n ≈ n f0 (1 + B n²)`` with ``B = π² EI / (2 T L²)`` to first order
(REFERENCES §1.2, DESIGN.md). Written as ``f_n = a1 n + a3 n³``
(``a1 = f0``, ``a3 = f0 B``) the series is *linear* in its two parameters,
``f = N a`` with ``N = [n, n³]``, so a model in the modal frequencies becomes a
model in ``a`` by the exact chain rule ``g_a = Nᵀ g_f``, ``F_a = Nᵀ F_f N``.

Why: when the modes overlap (ζ of several per cent, half-power bandwidths of
the order of the spacing) one sensor cannot tell each mode's frequency from
its neighbours' (the per-mode Cramér–Rao bound at ζ = 7.8 % from one 16-s
window is 275-650 mHz, ``bench_identification.py --crb``). The series pools
the information of every mode in the band into two parameters, and each
mode's frequency std follows from their covariance, ``var f_n = N_n Σ_a N_nᵀ``.
A series-constrained frequency is then *not* a measurement of that mode's own
deviation from the series (it has none, by construction): the answer says so
(``IdentifiedMode.frequency_source = "series"``), and the diagnosis does not
read it as a per-mode frequency.

The series is used only when the data do not reject it: the joint fit with
one free frequency per mode and the series-constrained fit are compared by
their likelihood ratio (χ² with K − 2 degrees of freedom, :data:`SERIES_REJECT_P`).

Detection at a known place. A blind search (or a ±2 % search around a prior)
tests amplitude, damping *and* frequency, over a range of frequencies: the
look-elsewhere effect is why the local detection threshold is a likelihood
ratio of 20 (:data:`model.identification.DETECTION_LR`). With the frequency
fixed by the series (two parameters shared by all the modes of the band), the
test for mode n is of its amplitude and damping only, at a known place: the
amplitude sits on its boundary under "no mode" (a half χ²₁) and the damping is
a nuisance defined only under the alternative, whose sup over ln ζ adds a
Davies term of order e^{−u/2}; :data:`DETECTION_LR_SERIES` = −2 ln 10⁻³ = 13.8
(the χ²₂ tail at 10⁻³) keeps both at about 10⁻³ per mode. Measured on records
without that mode (``bench/false_detections.py``: 15 seeds × modes 2-5, two axes,
the prior still listing it, no prior std; docs/identification.md): 0 false
detections in 60 cases per setting (ζ = 2 % from one and from four windows, 7.8 %
from four), the absent mode's own statistic at most 5.6 (with the nested ratio's
converged refits).

A prior of stated uncertainty. Where the modes are too broad for the series on
the record alone (:data:`SERIES_ZETA_MAX`: its Cramér–Rao bound at ζ = 7.8 % is
about the spread of a 1 % prior), :func:`series_joint_fit` can take the prior's f0
as a Gaussian term in the likelihood (``prior_rel_std``); the answer is then the
posterior, ``IdentifiedMode.frequency_source = "series_prior"``. Its detection
statistic is a nested likelihood ratio (:func:`_nested_lr`), summed over the axes
where one axis alone falls short (``model.identification._across_axes``): measured
on ζ = 7.8 % records without the mode, 0 false detections in 60 cases per setting
(absent on both axes or on z only, one and four windows; the absent mode's own ratio
at most 7.0, ``bench/false_detections.py``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from model.errors import ModelInputError

DETECTION_LR_SERIES = -2.0 * math.log(1e-3)
"""Likelihood ratio above which a series-constrained mode is reported (χ²₂ tail 10⁻³)."""

SERIES_B_MAX = 1e-3
"""Largest |B| of ``f_n = n f0 (1 + B n²)`` the fit may take (6.4 % at n = 8)."""

SERIES_B_SD = 5e-5
"""Std of the series' B about the prior's B (what the model's bending leaves uncertain,
on top of |B_prior| itself: a strand's EI lies between its wires' and its full
section's): 0.3 % at n = 8. One sensor on overlapping modes does not measure B (free,
it wandered to ±1e-3 at ζ = 7.8 %, trading with f0), so the prior's B is a prior."""

SERIES_ZETA_MAX = 0.04
"""Median fitted damping of an axis's modes above which the series is not used. At
ζ = 7.8 % from one 16-s window the Fisher std of f0 was 2-4 × too small (truth within
±2 std for 5 of 12 records; from 16 windows 6 of 6, z std 0.8: a small-sample
effect, not a bias of the model); with the profile-likelihood std
(:func:`_profile_f0`, then its 15-point grid of 10-step refits; not re-measured with
the walk of h/profile, whose stds are within 1 % of a dense converged reference where
the grid's were up to 14 % short) the interval reached the ±3 % range in 26 of 30
one-window and 17 of 30 four-window records (not reported), and the remaining f0 were
within ±2 std in 3 of 4 and 11 of 13 — not the ≥ 90 % the answer promises.
docs/identification.md.
Not applied when the prior's f0 is in the likelihood (``prior_rel_std`` of
:func:`series_joint_fit`): the prior supplies what the record cannot."""

SERIES_F0_RANGE = 0.03
"""How far (±, relative) the series' f0 may move from the target's (its bound)."""

SERIES_REJECT_P = 1e-3
"""Tail probability of the free-vs-series likelihood ratio below which the series is rejected."""


def series_matrix(n: np.ndarray) -> np.ndarray:
    """``N = [n, n³]`` (K, 2): ``f = N a`` for ``a = (f0, f0 B)``."""
    n = np.asarray(n, dtype=float)
    return np.stack([n, n**3], axis=1)


def series_frequencies(n: np.ndarray, f0: float, b: float) -> np.ndarray:
    """``f_n = n f0 (1 + B n²)`` [Hz]."""
    n = np.asarray(n, dtype=float)
    return n * f0 * (1.0 + b * n * n)


def series_covariance(n: np.ndarray, cov_a: np.ndarray) -> np.ndarray:
    """Covariance (K, K) of the series frequencies from that of ``a = (f0, f0 B)``."""
    N = series_matrix(n)
    return N @ np.asarray(cov_a, dtype=float) @ N.T


@dataclass(frozen=True)
class SeriesFit:
    """Weighted least-squares fit of ``f_n = a1 n + a3 n³`` to per-mode frequencies.

    f0, b: ``a1`` and ``a3/a1`` (``B``); cov_a: covariance of ``(a1, a3)``;
    f0_std, b_std: their stds (``b_std`` by the delta method); chi2, dof: the
    fit's χ² and degrees of freedom (K − 2, or K − 1 with ``B`` held at 0).
    """

    f0: float
    b: float
    cov_a: np.ndarray
    f0_std: float
    b_std: float
    chi2: float
    dof: int

    def frequencies(self, n: np.ndarray) -> np.ndarray:
        """The series' frequencies of modes ``n`` [Hz]."""
        return series_frequencies(n, self.f0, self.b)

    def frequency_std(self, n: np.ndarray) -> np.ndarray:
        """Std of the series' frequencies of modes ``n`` [Hz] (through f0 and B)."""
        return np.sqrt(np.diag(series_covariance(n, self.cov_a)))


def fit_series(
    n: np.ndarray, f_hz: np.ndarray, std_hz: np.ndarray, bending: bool = True
) -> SeriesFit:
    """Closed-form WLS of ``f_n = a1 n + a3 n³`` (weights ``1/σ_n²``).

    ``bending`` false holds ``B = 0`` (``f_n = n f0``). Needs at least two
    distinct modes (three with bending) with finite positive stds.

    Raises
    ------
    ModelInputError
        Too few modes, mismatched lengths, non-positive or non-finite values.
    """
    n = np.asarray(n, dtype=float).ravel()
    f = np.asarray(f_hz, dtype=float).ravel()
    s = np.asarray(std_hz, dtype=float).ravel()
    if not (n.size == f.size == s.size):
        raise ModelInputError("f_hz", "n, f_hz and std_hz must have the same length")
    if np.any(~np.isfinite(f)) or np.any(f <= 0) or np.any(~np.isfinite(s)) or np.any(s <= 0):
        raise ModelInputError("std_hz", "frequencies and stds must be positive and finite")
    if np.any(n < 1) or np.any(n != np.round(n)):
        raise ModelInputError("n", "mode numbers must be integers >= 1")
    need = 3 if bending else 2
    if np.unique(n).size < need:
        raise ModelInputError("n", f"need at least {need} distinct modes, got {np.unique(n).size}")
    N = series_matrix(n) if bending else n[:, None]
    w = 1.0 / s**2
    F = N.T @ (w[:, None] * N)
    cov = np.linalg.inv(F)
    a = cov @ (N.T @ (w * f))
    chi2 = float(np.sum(w * (f - N @ a) ** 2))
    if not bending:
        a = np.array([a[0], 0.0])
        cov = np.array([[cov[0, 0], 0.0], [0.0, 0.0]])
    a1, a3 = float(a[0]), float(a[1])
    # B = a3/a1: gradient (−a3/a1², 1/a1)
    gb = np.array([-a3 / a1**2, 1.0 / a1])
    return SeriesFit(
        f0=a1,
        b=a3 / a1,
        cov_a=cov,
        f0_std=math.sqrt(cov[0, 0]),
        b_std=math.sqrt(max(float(gb @ cov @ gb), 0.0)),
        chi2=chi2,
        dof=int(n.size - (2 if bending else 1)),
    )


Score = Callable[[np.ndarray], tuple[float, np.ndarray, np.ndarray]]


def series_score(
    score: Score,
    n: np.ndarray,
    a3_prior: tuple[float, float] | None = None,
    a1_prior: tuple[float, float] | None = None,
) -> tuple[Score, np.ndarray]:
    """A score in the modal frequencies made a score in the series' ``a = (a1, a3)``.

    ``score(r) -> (nll, g, F)`` takes ``r = [f (K), rest]``; the returned score
    takes ``p = [a1, a3, rest]`` with ``r = T p``, ``T = diag(N, I)`` (exact: the
    map is linear). ``a3_prior = (mean, std)`` adds a Gaussian prior on ``a3``
    (``−ln p`` to the NLL, its precision to the Fisher information), ``a1_prior``
    one on ``a1`` (the two independent). Also returns ``T``.
    The compiled joint score (``model.identification._JointScore``) comes back as one
    too, its parameter map composed with ``T`` (the same numbers, compiled).
    """
    N = series_matrix(n)
    K = N.shape[0]
    priors = [
        (i, float(pr[0]), float(pr[1]))
        for i, pr in ((1, a3_prior), (0, a1_prior))
        if pr is not None
    ]
    if hasattr(score, "transformed"):  # the compiled joint score: the same map, compiled
        T = _transform(N, score.P.shape[1] - K)
        return score.transformed(T, priors), _transform(N, 0)

    def wrapped(p: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        r = np.concatenate([N @ p[:2], p[2:]])
        nll, g, F = score(r)
        T = _transform(N, r.size - K)
        g, F = T.T @ g, T.T @ F @ T
        for i, m, sd in priors:
            z = (p[i] - m) / sd
            nll = nll + 0.5 * z * z
            g[i] += z / sd
            F[i, i] += 1.0 / sd**2
        return nll, g, F

    return wrapped, _transform(N, 0)


def _transform(N: np.ndarray, rest: int) -> np.ndarray:
    """``T = diag(N, I_rest)``: (K + rest, 2 + rest)."""
    K = N.shape[0]
    T = np.zeros((K + rest, 2 + rest))
    T[:K, :2] = N
    T[K:, 2:] = np.eye(rest)
    return T


@dataclass(frozen=True)
class SeriesJointFit:
    """Result of :func:`series_joint_fit` for one axis (K modes, ordered by n).

    r: the joint model's parameters ``[f (K), ln A (K), ln ζ (K), b0, b1]`` with
    ``f`` on the series; nll: its Whittle NLL over the band; var_f: each
    frequency's variance through ``(a1, a3)``; var_u: each ln ζ's variance;
    lr: each mode's likelihood ratio against the same fit without it (its
    neighbours' amplitude and damping and the background re-fitted, frequencies
    held on the series; both fits refitted on the same ordinates, :func:`_nested_lr`,
    so ≥ 0); f0, b, cov_a: the series; at_bound: whether f0 or B
    ended on its bound, or (without a prior on f0) the modes are broader than
    :data:`SERIES_ZETA_MAX` (then the series is not used); converged: whether any
    step was accepted; too_broad: whether the median fitted damping exceeds
    :data:`SERIES_ZETA_MAX`; data_share: with a prior on f0, ``1 − σ_post²/σ_prior²``
    of f0 (the share of its information that came from the record; ``None``
    without one); nll_prior: the f0 prior's ``½ z²`` at the fit (included in ``nll``).
    ``lr`` is ``None`` when the fit was asked for without its ratios
    (``ratios=False``): :func:`series_ratios` computes them from ``ratio_inputs``.
    """

    r: np.ndarray
    nll: float
    var_f: np.ndarray
    var_u: np.ndarray
    lr: np.ndarray | None
    f0: float
    b: float
    cov_a: np.ndarray
    at_bound: bool
    converged: bool
    too_broad: bool = False
    data_share: float | None = None
    nll_prior: float = 0.0
    ratio_inputs: tuple | None = field(default=None, repr=False, compare=False)


SERIES_PRIOR_RANGE = 0.1
"""Largest half-range (relative) of f0 about the prior's with a prior std: the range is
±max(:data:`SERIES_F0_RANGE`, 4 σ_prior), at most this (the prior's own scale search,
``model.identification.PRIOR_SCALE_RANGE``)."""


def series_joint_fit(
    n: np.ndarray,
    f_target: np.ndarray,
    f_start: np.ndarray,
    data: tuple,
    fj: np.ndarray,
    band: tuple[float, float],
    peak: np.ndarray,
    bg0: float,
    bin_hz: float,
    start_zetas: tuple[float, ...],
    f_prior: np.ndarray | None = None,
    prior_rel_std: float | None = None,
    ratios: bool = True,
) -> SeriesJointFit:
    """Joint debiased-Whittle fit of K overlapping modes whose frequencies are a series.

    ``E_j = Σ_i A_i K_N(f_j; f_i, ζ_i) + exp(b0 + b1 x_j)`` with
    ``f_i = a1 n_i + a3 n_i³`` (:func:`series_matrix`), the model of
    :func:`model.identification._joint_score` through :func:`series_score`.
    Damping as in the free joint fit: stage 1 a power law over the axis
    (``ln ζ_i = q0 + q1 ln(f_i/f_ref)``) from each of ``start_zetas`` (eight
    Levenberg-Marquardt steps each, the best on to convergence), stage 2 one ζ
    per mode, kept only when its likelihood ratio against the power law exceeds
    the ``1 − SERIES_REJECT_P`` point of χ²(K − 2). ``a1`` is held within
    ±:data:`SERIES_F0_RANGE` of the targets' series, ``B`` has a Gaussian prior
    about the targets' own B (:data:`SERIES_B_SD`) within ±:data:`SERIES_B_MAX`.
    The frequencies' covariance is ``N Σ_a Nᵀ`` with ``Σ_a`` from the inverse
    Fisher information of all the parameters (amplitudes, damping and background
    marginalised), scaled up where the profile likelihood of f0 is wider
    (:func:`_profile_f0`).

    ``data`` = ``(ph, xm, y, M, n_samples, dt)`` of the band (as for
    ``_joint_score``), ``fj`` its frequencies, ``band`` its ends, ``peak`` the
    smoothed spectrum at ``f_start``, ``bg0`` a background level.

    Prior of stated uncertainty. With ``prior_rel_std`` (and ``f_prior``, the prior's
    own frequencies of these modes, before any data-derived scale) the likelihood
    gets a Gaussian term on f0, ``a1 ~ N(a1_p, (σ a1_p)²)`` with ``a1_p`` the prior's
    series (:func:`fit_series` of ``f_prior``) and ``σ = prior_rel_std``: to first
    order in σ the Gaussian on ``ln a1`` (within ±3σ the two ``z`` differ by
    ``δ²/2σ`` ≤ 0.05 at σ = 1 %). ``a1`` is then held within
    ±max(:data:`SERIES_F0_RANGE`, 4σ) of ``a1_p`` (at most :data:`SERIES_PRIOR_RANGE`).
    The covariance (inverse Fisher information with the prior's precision added,
    widened to the profile of the posterior where that is wider) is the posterior's
    (Laplace at the MAP); the broad-damping refusal (:data:`SERIES_ZETA_MAX`) does
    not apply, the prior supplying what the record cannot (docs/identification.md).

    ``ratios=False``: the detection statistics are left out (``lr`` is ``None``; they
    are nearly half the fit's time on broad modes and nothing else in the fit reads
    them): a caller that keeps the fit computes them with :func:`series_ratios`, the
    same numbers.
    """
    from model import identification as ident

    n = np.asarray(n, dtype=float)
    K = n.size
    u_lo, u_hi = math.log(ident.ZETA_MIN), math.log(ident.ZETA_MAX)
    N = series_matrix(n)
    bending = K >= 3
    sf_t = fit_series(n, f_target, np.ones(K), bending)
    a1_t = sf_t.f0
    a_lo = np.array([a1_t * (1 - SERIES_F0_RANGE), -SERIES_B_MAX * a1_t if bending else 0.0])
    a_hi = np.array([a1_t * (1 + SERIES_F0_RANGE), SERIES_B_MAX * a1_t if bending else 0.0])
    a1_prior = None
    if prior_rel_std is not None:
        if f_prior is None:
            raise ModelInputError("f_prior", "a prior std needs the prior's frequencies")
        # the prior's own series: a scale found in the same spectrum is data, not prior
        a1_p = fit_series(n, f_prior, np.ones(K), bending).f0
        a1_prior = (a1_p, prior_rel_std * a1_p)
        half = min(max(SERIES_F0_RANGE, 4.0 * prior_rel_std), SERIES_PRIOR_RANGE)
        a_lo[0], a_hi[0] = a1_p * (1 - half), a1_p * (1 + half)
    # B: a Gaussian prior about the targets' (the cable model's) series shape
    b_p = sf_t.b
    a3_prior = (a1_t * b_p, a1_t * math.hypot(SERIES_B_SD, b_p)) if bending else None
    a_s = np.array([float(np.sum(n * f_start) / np.sum(n * n)), a1_t * b_p])
    a_s = np.clip(a_s, a_lo, a_hi)
    f_s = N @ a_s
    n_top = float(n.max())
    xl = np.log(f_target / math.exp(np.mean(np.log(f_target))))
    L_pow = np.stack([np.ones(K), xl], axis=1)
    score1, _ = series_score(ident._joint_score(L_pow, *data), n, a3_prior, a1_prior)
    free = np.ones(2 + K + 4, dtype=bool)
    free[1] = bending
    free[2 + K + 1] = K >= 3  # the power-law exponent needs three modes or more
    best = None
    for z0 in start_zetas:
        Kp = ident.expected_periodogram(f_s, f_s, np.full(K, z0), data[4], data[5])
        la_s = np.log(np.maximum(peak - bg0, 0.1 * peak) / Kp)
        p = np.concatenate([a_s, la_s, [math.log(z0), 0.0, math.log(bg0), 0.0]])
        bounds = (
            np.concatenate([a_lo, la_s - 12.0, [u_lo, -3.0, -np.inf, -np.inf]]),
            np.concatenate([a_hi, np.full(K, np.inf), [u_hi, 3.0, np.inf, np.inf]]),
        )
        step_a1 = max(0.3 * bin_hz, 0.2 * z0 * float(f_s.max())) / n_top
        lim = np.concatenate([[step_a1, step_a1 / n_top**2], np.full(K, 2.0), [0.7, 0.5, 2.0, 2.0]])
        res = ident._levenberg_marquardt(score1, p, lim, bounds, free, 8)
        if res[3] and (best is None or res[1] < best[2]):
            best = (res[0], bounds, res[1], lim)
    if best is None:
        r = np.concatenate([f_s, np.zeros(K), np.full(K, u_lo), [math.log(bg0), 0.0]])
        inf = np.full(K, np.inf)
        return SeriesJointFit(
            r, math.inf, inf, inf, np.zeros(K), a_s[0], 0.0, np.zeros((2, 2)), False, False
        )
    p1, b1, _, lim1 = best
    p1, nll1, _, _ = ident._levenberg_marquardt(score1, p1, lim1, b1, free, 25)
    free1 = free
    # stage 2: one damping ratio per mode, from the power law's
    score_r2 = ident._joint_score(np.eye(K), *data)
    score2, _ = series_score(score_r2, n, a3_prior, a1_prior)
    u1 = np.clip(L_pow @ p1[2 + K : 2 + K + 2], u_lo, u_hi)
    p = np.concatenate([p1[: 2 + K], u1, p1[-2:]])
    bounds = (
        np.concatenate([b1[0][: 2 + K], np.full(K, u_lo), b1[0][-2:]]),
        np.concatenate([b1[1][: 2 + K], np.full(K, u_hi), b1[1][-2:]]),
    )
    lim = np.concatenate([lim1[:2], np.full(K, 2.0), np.full(K, 0.7), [2.0, 2.0]])
    free = np.ones(2 + 2 * K + 2, dtype=bool)
    free[1] = bending
    p2, nll2, _, _ = ident._levenberg_marquardt(score2, p, lim, bounds, free, 30)
    per_mode = _chi2_exceeds(2.0 * (nll1 - nll2), K - 2)
    # the data ask for one damping ratio per mode, or the power law is enough (fewer
    # nuisance parameters trading with the frequencies)
    fit = (score2, p2, nll2, bounds, lim, free) if per_mode else (score1, p1, nll1, b1, lim1, free1)
    if a1_prior is None:
        pf = fit[1]
        u_f = pf[2 + K : 2 + 2 * K] if per_mode else np.clip(L_pow @ pf[2 + K : 4 + K], u_lo, u_hi)
        if float(np.median(np.exp(u_f))) > SERIES_ZETA_MAX:
            # refused as too broad (at_bound) before f0's profile, which could not
            # make it usable: nothing of this fit is then read but that refusal
            r = np.concatenate([N @ pf[:2], pf[2 : 2 + K], u_f, pf[-2:]])
            inf = np.full(K, np.inf)
            return SeriesJointFit(
                r, float(fit[2]), inf, inf, np.zeros(K), float(pf[0]), float(pf[1] / pf[0]),
                np.full((2, 2), np.inf), True, True, True,
            )  # fmt: skip
    pc, nll, cov, a1_sd = _profile_f0(*fit, (a_lo[0], a_hi[0]))
    if per_mode:
        p = pc
        var_u = np.diag(cov)[2 + K : 2 + 2 * K]
    else:
        p = np.concatenate([pc[: 2 + K], np.clip(L_pow @ pc[2 + K : 4 + K], u_lo, u_hi), pc[-2:]])
        cq = cov[2 + K : 4 + K, 2 + K : 4 + K] * np.outer(
            free1[2 + K : 4 + K], free1[2 + K : 4 + K]
        )
        var_u = np.einsum("kq,qr,kr->k", L_pow, cq, L_pow)
    cov_a = cov[:2, :2] * np.outer(free[:2], free[:2])
    # the profile-likelihood width of f0, where wider than the Fisher std (the
    # likelihood of a short record of overlapping modes is far from quadratic)
    if math.isfinite(a1_sd) and a1_sd**2 > cov_a[0, 0] > 0:
        cov_a = cov_a * (a1_sd**2 / cov_a[0, 0])
    elif not math.isfinite(a1_sd):
        cov_a = np.full((2, 2), np.inf)
    var_f = np.diag(N @ cov_a @ N.T)
    r = np.concatenate([N @ p[:2], p[2:]])
    # detection: each mode against the same fit without it, at its series frequency
    eye_b = (
        np.concatenate([N @ a_lo, bounds[0][2:]]),
        np.concatenate([N @ a_hi, bounds[1][2:]]),
    )
    lim_r = np.concatenate([np.full(K, 0.3 * bin_hz), lim[2:]])
    ratio_inputs = (r, bounds[0][2 : 2 + K], eye_b, lim_r, data, fj, band)
    width = a_hi - a_lo
    too_broad = float(np.median(np.exp(r[2 * K : 3 * K]))) > SERIES_ZETA_MAX
    share, nll_p = None, 0.0
    if a1_prior is not None:
        nll_p = 0.5 * ((p[0] - a1_prior[0]) / a1_prior[1]) ** 2
        if math.isfinite(cov_a[0, 0]):
            share = float(np.clip(1.0 - cov_a[0, 0] / a1_prior[1] ** 2, 0.0, 1.0))
    at_bound = (
        (too_broad and a1_prior is None)
        or not np.all(np.isfinite(var_f))
        or bool(
            np.any(free[:2] & ((p[:2] - a_lo <= 0.005 * width) | (a_hi - p[:2] <= 0.005 * width)))
        )
    )
    sj = SeriesJointFit(
        r, float(nll), var_f, var_u, None, float(p[0]), float(p[1] / p[0]), cov_a, at_bound, True,
        too_broad, share, float(nll_p), ratio_inputs,
    )  # fmt: skip
    if not ratios:
        return sj
    return dataclasses.replace(sj, lr=series_ratios(sj))


def series_ratios(sj: SeriesJointFit) -> np.ndarray:
    """Each mode's detection statistic of the series fit ``sj`` (:func:`series_joint_fit`):
    the nested likelihood ratio (:func:`_nested_lr`) against the same fit without it, at
    its series frequency, refitted over the ordinates between its neighbours (their
    amplitude and damping and the background free). Its ``lr`` when it has them."""
    if sj.lr is not None:
        return sj.lr
    if sj.ratio_inputs is None:  # not converged: nothing was fitted
        return np.zeros(sj.r.size // 3)
    from model import identification as ident

    r, la_lo, eye_b, lim_r, data, fj, (f_lo, f_hi) = sj.ratio_inputs
    K = la_lo.size
    lr = np.zeros(K)
    for k in range(K):
        r0 = r.copy()
        r0[K + k] = la_lo[k]
        fr = np.zeros(3 * K + 2, dtype=bool)
        fr[-2:] = True
        for nb in (k - 1, k + 1):
            if 0 <= nb < K:
                fr[[K + nb, 2 * K + nb]] = True
        sel = (fj >= (r[k - 1] if k > 0 else f_lo)) & (fj <= (r[k + 1] if k < K - 1 else f_hi))
        sc = ident._joint_score(np.eye(K), *data, sel)
        lr[k] = _nested_lr(sc, r, r0, k, K, lim_r, eye_b, fr)
    return lr


NESTED_ITER = 60
"""Most Levenberg-Marquardt steps of each refit of :func:`_nested_lr`. The refits are
:func:`model.identification._levenberg_marquardt`'s ``refit`` steps (a component past
its step limit or bound held there and the others re-solved, the gain-ratio damping) and
stop when converged: a full scoring step would gain less than 0.005, or the last
:data:`~model.identification.REFIT_STOP_STEPS` accepted steps gained less than
:data:`~model.identification.REFIT_STOP_NATS` in all. The plain LM (every step scaled
down to its largest component's limit) did not converge here: where a weakly determined
parameter heads for a floor (an amplitude, a neighbour's damping, the background) the
others crawl, 363 of 512 refits of the peer benchmark's ζ = 7.8 % one-window records
ended at 60 steps, and its ratios were upper bounds, up to 2,330 above a 400-step
reference (ratios of 59-401 where the converged refits give 1.2-6.5); the refits are
within 5e-4-8e-4 of that reference at the median (``bench/nested_convergence.py``,
docs/benchmarks.md h/speedM, h/refit)."""


def _nested_lr(sc, r, r0, k, K, lim, bounds, fr) -> float:
    """Likelihood ratio of mode ``k`` as a nested test on the ordinates of ``sc``
    (those between its neighbours): ``2 (NLL₀ − NLL₁)`` with both hypotheses fitted
    on the same ordinates and the same free parameters (the neighbours' amplitude and
    damping, their frequencies too on the free joint fit, and the background: ``fr``),
    NLL₁ also with mode k's amplitude and damping free (its frequency held at the main
    fit's: on the series, or the free fit's). Every joint-fit path's statistic (the
    series with or without a prior std, the free joint fit:
    :func:`model.identification._free_joint_stage2`) is this one. The main fit ``r`` is
    optimal over the whole band, not over these ordinates: the background and the
    neighbours refitted here beat it locally by up to 3 in NLL on ζ = 7.8 % records,
    which made the old ratio (refit without the mode against ``r`` as it stands)
    negative down to −4.9; and five steps of the null left it 2-25 above its optimum
    (ratios 2-50 too high).
    Each hypothesis is fitted from two starts and the better kept: the null from
    ``r0`` (``r`` without the mode) and from the alternative's optimum without the
    mode; the alternative from ``r`` and from the null's optimum with the mode's
    amplitude and damping put back; the null's optimum itself is a point of the
    alternative (amplitude at its floor), so NLL₁ ≤ NLL₀ and the ratio is ≥ 0 by
    construction (Wilks: the alternative's space contains the null's)."""
    from model import identification as ident

    fa = fr.copy()
    fa[[K + k, 2 * K + k]] = True

    def lm(start, free):
        return ident._levenberg_marquardt(sc, start, lim, bounds, free, NESTED_ITER, True)

    q0, nll0, _, _ = lm(r0, fr)
    q1, nll1, _, _ = lm(r, fa)
    q = q1.copy()
    q[K + k] = r0[K + k]
    _, v, _, _ = lm(q, fr)
    nll0 = min(nll0, v)
    q = q0.copy()
    q[[K + k, 2 * K + k]] = r[[K + k, 2 * K + k]]
    _, v, _, _ = lm(q, fa)
    nll1 = min(nll1, v, nll0)
    return 2.0 * (nll0 - nll1)


PROFILE_ITER = 60
"""Most Levenberg-Marquardt steps of one profile point's refit (converged refits,
``refit=True`` of :func:`model.identification._levenberg_marquardt`, warm-started)."""
PROFILE_END_ROUNDS = 3
"""Most evaluations of the f0 profile at an interval end as read from its bracket (the
point joins the bracket, which then brackets the end more closely), made only while the
bracket's outer point is above :data:`_PROFILE_TIGHT` × the level in the signed root:
there the profile is far narrower than the Fisher std foretold and the straight line
from the inner point is a poor guide (a 1-window ζ = 7.8 % three-axis record: σ_F 2.3 %
of f0, the profile's 0.3 %, read 3.5 × too wide from the bracket alone). Otherwise
none: read from the bracket alone the std was within 1.1 % of the dense reference's where
one evaluation more put it within 0.3 %, at 1.4-1.6 × the profile's time
(bench/f0_profile_study.py, seeds 100-139)."""
_PROFILE_TIGHT = 1.5
"""Signed root of the bracket's outer point, in units of the level's (1.96), above which
its end is refined (:data:`PROFILE_END_ROUNDS`): ΔNLL 4.3 where the level is 1.92; a
quadratic profile as wide as its Fisher std gives 1.17 at the first point."""
_PROFILE_LEVEL = 1.920729
"""ΔNLL of the 95 % profile interval (half the χ²₁ 0.95 quantile)."""
_PROFILE_FIRST = 2.3
"""First profile point on each side, in Fisher stds of f0 from the optimum: past the
95 % end of a quadratic profile (1.96) and of most of the broad records' profiles, which
are up to ~1.15 × wider than the Fisher std, so that one point brackets the end (chosen
on seeds 100-119 of the peer records from 2.0, 2.3, 2.5)."""
_PROFILE_REACH = 1.1
"""Each further point's place: this × the distance at which the signed root, extrapolated
linearly through the last two points, would reach the level (overshoot to bracket it)."""
_PROFILE_GROW = 4.0
"""Largest growth of the distance from the optimum from one point to the next."""
_PROFILE_POINTS = 10
"""Most points of one side's walk before its end is read as not bracketed (the range's
end is reached well within this many with the growth above)."""


def _profile_f0(score, p, nll, bounds, lim, free, a1_range) -> tuple:
    """Profile likelihood of the series' f0 (``a1``): the 95 % interval's ends found
    by walking out from the optimum on each side, the other parameters re-fitted at
    each point (converged refits, warm-started from the previous point's optimum).

    First the optimum's own f0 is re-fitted (the fit's plain steps may stop a little
    short of the minimum; ΔNLL is from the least NLL of the profile's points). Each side
    starts at ``â1 ± 2.3 σ_F`` (:data:`_PROFILE_FIRST`); while the profile is below
    ΔNLL = 1.92 there, the next point is where the signed root ``s = sqrt(2 ΔNLL)``,
    extrapolated linearly through the last two points (``s = 0`` at the optimum),
    reaches 1.96, × :data:`_PROFILE_REACH` (at most :data:`_PROFILE_GROW` × as far
    out), up to the end of ``a1_range``. The end is read by interpolating ``s``
    linearly in ``a1`` between the last point below the level and the next (exact for a
    quadratic profile; :func:`_profile_width`), refined where the bracket is loose
    (:data:`PROFILE_END_ROUNDS`, :data:`_PROFILE_TIGHT`).
    A point more than 0.5 below the optimum's NLL (another optimum) replaces the fit,
    which is refitted from it and profiled again (once). Returns the parameters, NLL,
    covariance (inverse Fisher, at the optimum) and the std of ``a1`` from the
    profile's 95 % interval (half its width / 1.96), or inf when that interval reaches
    the range's ends (the record does not bound f0 within the search: nothing is
    reported).

    No scan of the whole range: the 7-point 1 % grid used before h/profile never found
    a better optimum on the peer records of seeds 100-139 (its ±1-4 σ_F points did,
    twice) nor a second region below the level (docs/benchmarks.md, *h/profile*). Not
    found either way: a second basin of the nuisance parameters that brings the profile
    below the level again beyond the bracket (seed 127, ζ = 7.8 %, four windows: ΔNLL
    2.45 at 2.25 σ_F, 0.61 at 2.5, reached only by 400-step refits walked through it;
    a check point 1.5 × beyond the end, warm or from the optimum, did not reach it in 60
    steps and changed no other std)."""
    return _profile_walks(score, p, nll, bounds, lim, free, a1_range, _cov_at(score, p, free), 1)


def _cov_at(score, p, free) -> np.ndarray:
    """Inverse Fisher information at ``p`` (the held parameters' rows the identity)."""
    from model import identification as ident

    fm = free.astype(float)
    F = score(p)[2] * fm[:, None] * fm[None, :] + np.diag(1.0 - fm)
    return ident._inverse(F[None])[0]


def _profile_walks(score, p, nll, bounds, lim, free, a1_range, cov, restarts) -> tuple:
    """:func:`_profile_f0`'s walks from the fit ``p`` of covariance ``cov``; from a
    better optimum found on the way, ``restarts`` times more."""
    from model import identification as ident

    lo, hi = a1_range
    sd_f = math.sqrt(max(cov[0, 0], 1e-30))
    fr = free.copy()
    fr[0] = False
    s_lvl = math.sqrt(2.0 * _PROFILE_LEVEL)
    best = (nll, p)
    pts: list[tuple[float, float]] = []  # (a1, NLL) of every point

    def point(q0, a1):
        nonlocal best
        q = q0.copy()
        q[0] = a1
        q, v, _, _ = ident._levenberg_marquardt(score, q, lim, bounds, fr, PROFILE_ITER, True)
        pts.append((a1, v))
        if v < best[0] - 0.5:
            best = (v, q)
        return q, v

    q_c, v_c = point(p, p[0])
    base = min(nll, v_c)

    def root(v):
        return math.sqrt(2.0 * max(v - base, 0.0))

    def cross(d_in, s_in, d, s):  # distance where s reaches the level between two points
        return d_in + (s_lvl - s_in) / (s - s_in) * (d - d_in)

    for side, edge in ((-1.0, lo), (1.0, hi)):
        d_in, s_in, q_in = 0.0, 0.0, q_c  # the last point below the level
        d = _PROFILE_FIRST * sd_f
        out = None
        for _ in range(_PROFILE_POINTS):
            a = min(max(p[0] + side * d, lo), hi)
            d = abs(a - p[0])
            q, v = point(q_in, a)
            s = root(v)
            if s >= s_lvl:
                out = (d, s)
                break
            if a == edge:
                break
            slope = (s - s_in) / (d - d_in)
            reach = d + (s_lvl - s) / slope if slope > 0 else math.inf
            d_in, s_in, q_in = d, s, q
            d = min(_PROFILE_REACH * reach, _PROFILE_GROW * d)
        if out is None:
            continue
        d_out, s_out = out
        for _ in range(PROFILE_END_ROUNDS):
            if s_out <= _PROFILE_TIGHT * s_lvl:
                break
            q, v = point(q_in, p[0] + side * cross(d_in, s_in, d_out, s_out))
            s = root(v)
            if s >= s_lvl:
                d_out, s_out = abs(pts[-1][0] - p[0]), s
            else:
                d_in, s_in, q_in = abs(pts[-1][0] - p[0]), s, q
    if best[1] is not p:  # a better optimum elsewhere: refit from it, profile it again
        p, nll, _, _ = ident._levenberg_marquardt(score, best[1], lim, bounds, free, 30)
        cov = _cov_at(score, p, free)
        if restarts > 0:
            return _profile_walks(score, p, nll, bounds, lim, free, a1_range, cov, restarts - 1)
    return p, nll, cov, _profile_width(p[0], nll, pts)


def _profile_width(a0: float, nll: float, pts: list) -> float:
    """The std of ``a1`` from profile points ``pts`` ((a1, NLL) pairs) about the optimum
    ``(a0, nll)``: ΔNLL from the least NLL seen (a refit may go a little below the
    optimum's), on each side the outermost point below 1.92 (or the optimum) and the next
    one out, the end between them interpolated linearly in the signed root; inf when a
    side has no point above the level beyond its last one below (the interval reaches
    the range)."""
    base = min([nll] + [v for _, v in pts])
    s_lvl = math.sqrt(2.0 * _PROFILE_LEVEL)
    v0 = min([nll] + [v for a, v in pts if a == a0])
    ends = []
    for side in (-1.0, 1.0):
        out = sorted((side * (a - a0), math.sqrt(2.0 * max(v - base, 0.0))) for a, v in pts)
        row = [(0.0, math.sqrt(2.0 * max(v0 - base, 0.0))), *(x for x in out if x[0] > 0)]
        below = [i for i, (_, s) in enumerate(row) if s < s_lvl]
        if not below or below[-1] == len(row) - 1:
            return math.inf
        j = below[-1]
        (d_in, s_in), (d, s) = row[j], row[j + 1]
        ends.append(a0 + side * (d_in + (s_lvl - s_in) / (s - s_in) * (d - d_in)))
    return 0.5 * (ends[1] - ends[0]) / 1.96


def _profile_f0_dense(
    score, p, nll, bounds, lim, free, a1_range, n_core=49, n_range=61, iterations=400
) -> tuple[float, float]:
    """The long reference of :func:`_profile_f0`'s std (tests, bench/f0_profile_study.py):
    the profile on ``n_core`` points over ``â1 ± 6 σ_F`` and ``n_range`` over the whole
    ``a1_range``, each refit converged (``iterations`` steps at most) both from its
    neighbour's optimum (walking out from the optimum) and from the optimum itself, the
    lower kept; ΔNLL from the least NLL seen; the 95 % interval from the outermost points
    below 1.92 (a second region below it included), its ends interpolated in the signed
    root. Returns the std (half-width / 1.96; inf when the interval reaches the range) and
    the least NLL of the profile."""
    from model import identification as ident

    lo, hi = a1_range
    sd_f = math.sqrt(max(_cov_at(score, p, free)[0, 0], 1e-30))
    grid = np.concatenate(
        [np.linspace(lo, hi, n_range), p[0] + sd_f * np.linspace(-6.0, 6.0, n_core)]
    )
    grid = np.unique(np.clip(grid, lo, hi))
    fr = free.copy()
    fr[0] = False
    prof = np.full(grid.size, np.inf)
    i0 = int(np.searchsorted(grid, p[0]))
    for idx in (range(i0 - 1, -1, -1), range(i0, grid.size)):
        q_prev = p
        for i in idx:
            for start in (q_prev, p):
                q = start.copy()
                q[0] = grid[i]
                q, v, _, _ = ident._levenberg_marquardt(score, q, lim, bounds, fr, iterations, True)
                if v < prof[i]:
                    prof[i], q_best = v, q
            q_prev = q_best
    a = np.concatenate([grid, [p[0]]])
    v = np.concatenate([prof, [nll]])
    order = np.argsort(a, kind="stable")
    a, v = a[order], v[order] - min(nll, float(prof.min()))
    inside = np.nonzero(v < _PROFILE_LEVEL)[0]
    if inside[0] == 0 or inside[-1] == a.size - 1:
        return math.inf, float(prof.min())
    s_lvl = math.sqrt(2.0 * _PROFILE_LEVEL)
    ends = []
    for j, k in ((inside[0], inside[0] - 1), (inside[-1], inside[-1] + 1)):
        s_in, s_out = math.sqrt(2.0 * max(v[j], 0.0)), math.sqrt(2.0 * v[k])
        ends.append(a[j] + (s_lvl - s_in) / (s_out - s_in) * (a[k] - a[j]))
    return 0.5 * (ends[1] - ends[0]) / 1.96, float(prof.min())


def _chi2_exceeds(stat: float, dof: int, p: float = SERIES_REJECT_P) -> bool:
    """Whether ``stat`` exceeds the ``1 − p`` quantile of χ² with ``dof`` (≥ 1) dof."""
    from scipy.special import gammainccinv

    return bool(stat > 2.0 * float(gammainccinv(0.5 * max(dof, 1), p)))


def series_rejected(nll_series: float, nll_free: float, k: int) -> bool:
    """Whether the data reject the series: ``2 (NLL_series − NLL_free)`` beyond the
    ``1 − SERIES_REJECT_P`` quantile of χ² with ``k − 2`` degrees of freedom."""
    from scipy.special import gammainccinv

    dof = max(k - 2, 1)
    crit = 2.0 * float(gammainccinv(0.5 * dof, SERIES_REJECT_P))
    return bool(2.0 * (nll_series - nll_free) > crit)


__all__ = [
    "DETECTION_LR_SERIES",
    "SERIES_B_MAX",
    "SERIES_F0_RANGE",
    "SERIES_PRIOR_RANGE",
    "SERIES_REJECT_P",
    "SERIES_ZETA_MAX",
    "SeriesFit",
    "SeriesJointFit",
    "fit_series",
    "series_covariance",
    "series_frequencies",
    "series_joint_fit",
    "series_matrix",
    "series_ratios",
    "series_rejected",
    "series_score",
]
