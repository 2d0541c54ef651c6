"""The library of candidate unmodelled effects (CONTRACT effect vocabulary).

Each effect is a physical model with one or two parameters, added to the
calibrated cable model. It predicts, for every mode observation of an
:class:`~model.diagnosis.features.ObservationSet`, the change of the log
frequency ``Δln f`` and the added damping ratio ``Δζ`` relative to the baseline
model. ``support_excitation`` acts on spectral peaks instead (see
:mod:`model.diagnosis.where`).

The closed forms used (REFERENCES.md §1.1-1.5, §2.2):

- ``bending_stiffness``: tensioned beam, pinned ends, exact:
  ``f_n = f_n^string sqrt(1 + n²π²/ξ²)``, ``ξ = L sqrt(T/EI)`` (§1.2).
- ``boundary_restraint``: rotational end springs on a tensioned beam. The
  boundary layer of length ``ℓ = sqrt(EI/T)`` shortens the vibrating length by
  ``χℓ`` per end, ``χ = k_r/(k_r + sqrt(EI T))`` (χ = 1 clamped): together with
  the bending term this is Mehrabi & Tabatabai's ``1 + 2/ξ + ...`` for χ = 1.
- ``sag_extensibility``: Irvine's symmetric in-plane equation
  ``tan(ω̄/2) = ω̄/2 − (4/λ²)(ω̄/2)³`` with ``λ²`` scaled by ``kappa`` (§1.1).
- ``temperature_tension``: ``ΔT = −(EA + T) α_eff ΔΘ/(1 + λ²/12)`` (§1.5; the
  strain on the unstretched length, Irvine's elastic-catenary compliance),
  ``Δln f = ½ ln(1 + ΔT/T)``, and on the odd in-plane modes Irvine's ratio at the
  new tension's ``λ² ∝ T⁻³``; ``T`` and ``λ²`` those at the records' reference
  temperature (:meth:`EffectContext.at_frequency_scale`); that the scale might be a
  mass error instead is in α's systematic std (:meth:`EffectContext.at_mass_scale`).
- ``damper``: a dashpot at distance ``a`` from the lower anchorage on a taut
  string, exact complex eigenvalue of ``−Tβ[cot βa + cot β(L−a)] = iωc``
  (Pacheco et al. 1993; Krenk 2000; §1.3); on the baseline's own FD chain
  (``EffectContext.fd_segments``, the benchmark) the chain's discrete analogue
  ``−(T/h) sin θ [cot θj + cot θ(K−j)] = iωc``.
- ``aerodynamic_damping``: quasi-steady drag with the relative velocity,
  linearised: damping per length ``½ρ C_D D (|U_n| + (U_n·e)²/|U_n|)`` for motion
  along ``e``, so ``ζ_a = ρ C_D D U/(4π m f)`` along the wind and half of it
  across (§1.4).
- ``support_excitation``: a narrow-band anchorage motion at ``f_s`` that puts a
  peak into the spectrum at a frequency that belongs to no cable mode.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

import numpy as np

from model.diagnosis.features import ObservationSet
from model.errors import ModelInputError

RHO_AIR = 1.225
"""Air density [kg/m³] (ISA sea level)."""


def wind_unit_vector(direction_deg: np.ndarray) -> np.ndarray:
    """Unit vectors (…, 3) of a horizontal wind blowing at ``direction_deg``.

    The direction is measured in the horizontal x-z plane from +x towards +z:
    0° blows along the chord's plan projection, 90° perpendicular to the
    cable's plane (the critical direction, CONTRACT frame).
    """
    th = np.radians(np.asarray(direction_deg, dtype=float))
    return np.stack([np.cos(th), np.zeros_like(th), np.sin(th)], axis=-1)


@dataclass(frozen=True)
class EffectContext:
    """What the effects need to know of the baseline model (cached per diagnosis).

    tension_n: tension along the chord [N]; m_kg_per_m: mass per stretched
    length [kg/m]; length_m: vibrating (stretched) length [m]; EA_n: axial
    stiffness [N]; alpha_per_k: strand thermal expansion [1/K]; diameter_m and
    C_D: drag diameter and the cable's nominal drag coefficient; inclination_rad:
    chord inclination; lambda2: Irvine's parameter of the baseline model;
    EI_nm2: bending stiffness already in the baseline model; f0_in, f0_out:
    baseline frequencies (n = 1, 2, …) per plane [Hz]; reference_temperature_c:
    temperature at which the baseline tension holds (a constant offset is
    absorbed by the frequency scale).
    """

    tension_n: float
    m_kg_per_m: float
    length_m: float
    EA_n: float
    alpha_per_k: float
    diameter_m: float
    C_D: float
    inclination_rad: float
    lambda2: float
    EI_nm2: float
    f0_in: np.ndarray
    f0_out: np.ndarray
    reference_temperature_c: float = 20.0
    rho_air: float = RHO_AIR
    zeta0_in: np.ndarray | None = None
    zeta0_out: np.ndarray | None = None
    fd_segments: int = 0
    fd_stretch: float = 1.0

    def bending_wavenumber_sq(self, n: np.ndarray) -> np.ndarray:
        """``k_n²`` of the bending term ``f_n/f_n^string = sqrt(1 + EI k_n²/T)`` [1/m²].

        Continuum (``fd_segments`` = 0, field data): ``(nπ/L)²``. On the baseline's
        own FD chain of ``k = fd_segments`` segments (the withheld-effect benchmark,
        whose truth is that chain): CORE's lumped masses with string stiffness
        ``T/h`` and FD curvature on the unstretched segment ``l0`` give exactly
        ``(2 − 2cos(nπ/k)) k²/L² · (h/l0)³`` for pinned ends (``fd_stretch = h/l0``):
        12 % below the continuum's at n = 20 with 50 segments.
        """
        n = np.asarray(n, dtype=float)
        if self.fd_segments <= 0:
            return (n * math.pi / self.length_m) ** 2
        k = float(self.fd_segments)
        return (2.0 - 2.0 * np.cos(n * math.pi / k)) * (k / self.length_m) ** 2 * self.fd_stretch**3

    def at_frequency_scale(self, s: float) -> EffectContext:
        """The context with the tension the frequency scale ``s`` (in ``ln f``) implies,
        ``T e^{2s}`` (``f ∝ sqrt(T/m)``, the mass per length known), and Irvine's
        ``λ² e^{−6s}`` (``λ² ∝ T⁻³`` at a fixed chord, REFERENCES §1.1).

        For effects whose closed form needs the tension at the records' own reference
        conditions (:attr:`Effect.tension_at_scale`): the baseline's tension holds at
        its own temperature (the benchmark's design cable at 20 °C), the records'
        reference is their mean temperature, and the difference is what the free scale
        absorbs in ``ln f`` — but not in ``d ln f/dΘ = ½ dT/dΘ / T``, whose ``T`` must be
        the tension at the reference (else ``α_eff`` is biased by ``T/T_ref − 1``:
        +1.3 % on the benchmark's case 46, its day's mean 25.9 °C against 20 °C).
        """
        if s == 0.0:
            return self
        g = math.exp(2.0 * s)
        return replace(self, tension_n=self.tension_n * g, lambda2=self.lambda2 * g**-3)

    def at_mass_scale(self, s: float) -> EffectContext:
        """The context with the frequency scale ``s`` read the other way, as a mass error
        with the tension known: ``m e^{−2s}`` (``f ∝ sqrt(T/m)``), ``T`` nominal, and
        Irvine's ``λ² e^{−4s}`` (``λ² = (mgL cos θ/H)² L/(H L_e/EA) ∝ m²`` at a fixed
        tension, REFERENCES §1.1).

        Frequencies alone cannot tell this reading from :meth:`at_frequency_scale`'s; the
        fit keeps that one and reports the difference the other makes to an effect's key
        parameter as a systematic std (:func:`model.diagnosis.fit.scale_reading_std`).
        """
        if s == 0.0:
            return self
        g = math.exp(2.0 * s)
        return replace(self, m_kg_per_m=self.m_kg_per_m / g, lambda2=self.lambda2 * g**-2)

    @property
    def n_max(self) -> int:
        """Highest mode number the baseline provides in both planes."""
        return int(min(len(self.f0_in), len(self.f0_out)))

    def f0(self, obs: ObservationSet) -> np.ndarray:
        """Baseline frequency of every observation [Hz]."""
        idx = obs.n - 1
        if np.any(idx < 0) or np.any(idx >= self.n_max):
            raise ModelInputError("modes", f"mode numbers must lie in 1..{self.n_max}")
        return np.where(obs.plane_out, self.f0_out[idx], self.f0_in[idx])

    @property
    def string_f1_hz(self) -> float:
        """Taut-string fundamental of the context's T, m, L [Hz]."""
        return math.sqrt(self.tension_n / self.m_kg_per_m) / (2.0 * self.length_m)


@dataclass(frozen=True)
class Parameter:
    """One effect parameter with its plausible (prior) range.

    ``log``: the prior is uniform in ln(value) and the fit works in ln(value).
    """

    name: str
    unit: str
    lo: float
    hi: float
    log: bool = False
    description: str = ""

    def to_internal(self, value: float) -> float:
        """Physical value -> fit coordinate."""
        return math.log(value) if self.log else float(value)

    def to_physical(self, u: float) -> float:
        """Fit coordinate -> physical value."""
        return math.exp(u) if self.log else float(u)

    @property
    def bounds(self) -> tuple[float, float]:
        """Range in fit coordinates."""
        return (math.log(self.lo), math.log(self.hi)) if self.log else (self.lo, self.hi)

    @property
    def width(self) -> float:
        """Prior width in fit coordinates."""
        lo, hi = self.bounds
        return hi - lo


Prediction = tuple[np.ndarray, np.ndarray]
"""(Δln f, Δζ) per observation."""


@dataclass(frozen=True)
class Effect:
    """A candidate effect: parameters, what it acts on, and its prediction.

    predict(ctx, obs, params) -> (Δln f, Δζ), one value per observation.
    primary: the quantity the effect mainly changes ("frequency", "damping" or
    "peaks"), on which its held-out gap is quoted.
    needs: conditions the effect needs in the records ("temperature_c",
    "wind_speed_ms").
    """

    name: str
    parameters: tuple[Parameter, ...]
    primary: str
    predict: Callable[[EffectContext, ObservationSet, Mapping[str, float]], Prediction]
    signature: str
    needs: tuple[str, ...] = ()
    starts: tuple[tuple[float, ...], ...] = ()  # physical start values for multi-start fits
    key: str = ""  # the parameter that makes it this effect (must be separable)
    quantities: tuple[str, ...] = ()  # quantities it changes (default: the primary)
    lower_bounds: Callable[[EffectContext], Mapping[str, float]] | None = None
    """Physical lower bounds that depend on the baseline model (tighter than the
    parameters' prior ranges; the prior width and the at-bound test keep the ranges)."""
    signature_discrepancy: float = 0.0
    """Std of an identification error along the key parameter's own frequency signature,
    as a fraction of one block's frequency std (``f_std/f``, the median of the (mode,
    plane) where the signature is largest): added to the key parameter's reported std
    (not to the fit or its evidence), sized on `none`-like truths
    (:func:`model.diagnosis.fit.signature_discrepancy_std`)."""
    tension_at_scale: bool = False
    """The prediction needs the tension at the records' reference conditions: the fit
    passes the context at its fitted frequency scale
    (:meth:`EffectContext.at_frequency_scale`), and adds to the key parameter's reported
    std what reading the scale as a mass error instead would change
    (:meth:`EffectContext.at_mass_scale`, :func:`model.diagnosis.fit.scale_reading_std`;
    not to the fit or its evidence)."""

    @property
    def acts_on(self) -> tuple[str, ...]:
        """Quantities the effect changes."""
        return self.quantities or (self.primary,)


# ---------------------------------------------------------------------------
# closed forms


def bending_factor_pinned(
    n: np.ndarray,
    EI_nm2: float,
    tension_n: float,
    length_m: float,
    wavenumber_sq: np.ndarray | None = None,
) -> np.ndarray:
    """``f_n/f_n^string = sqrt(1 + n²π² EI/(T L²))`` for a pinned tensioned beam (§1.2);
    with ``wavenumber_sq`` (:meth:`EffectContext.bending_wavenumber_sq`) in place of
    ``(nπ/L)²``."""
    n = np.asarray(n, dtype=float)
    k2 = (n * math.pi / length_m) ** 2 if wavenumber_sq is None else wavenumber_sq
    return np.sqrt(1.0 + k2 * EI_nm2 / tension_n)


def end_restraint_shortening(EI_nm2: float, k_r_nm_per_rad: float, tension_n: float) -> float:
    """Effective shortening of the vibrating length at one end, ``χ sqrt(EI/T)`` [m].

    Boundary layer of a tensioned beam with a rotational spring ``k_r`` at the
    end: ``y = θ∞ [x − χℓ(1 − e^{−x/ℓ})]``, ``ℓ = sqrt(EI/T)``; the moment
    condition ``EI y''(0) = k_r y'(0)`` gives ``χ = k_r/(k_r + sqrt(EI T))``.
    χ = 1 (clamped) reproduces the 2/ξ term of Mehrabi & Tabatabai (1998).
    """
    if EI_nm2 <= 0:
        return 0.0
    ell = math.sqrt(EI_nm2 / tension_n)
    chi = k_r_nm_per_rad / (k_r_nm_per_rad + math.sqrt(EI_nm2 * tension_n))
    return chi * ell


def irvine_symmetric_ratio(k: np.ndarray, lambda2: float | np.ndarray) -> np.ndarray:
    """ω̄_k/((2k−1)π) for the k-th symmetric in-plane mode of Irvine's equation (§1.1).

    Solves ``tan(u) = u − (4/λ²)u³`` (u = ω̄/2) by Newton from the small-λ² root
    ``u ≈ u0 + λ²/(4u0³)``, ``u0 = (2k−1)π/2``. λ² = 0 gives 1 (taut string).
    Valid below the first crossover (λ² < 4π²). ``lambda2`` may be an array (one per
    entry of ``k``, broadcast).
    """
    k = np.asarray(k, dtype=float)
    u0 = (2.0 * k - 1.0) * math.pi / 2.0
    lam = np.asarray(lambda2, dtype=float)
    if np.any(lam >= 4 * math.pi**2):
        raise ModelInputError("lambda2", "beyond the first crossover (λ² ≥ 4π²)")
    if lam.ndim:
        u0, lam = np.broadcast_arrays(u0, lam)
        out = np.ones(u0.shape)
        live = lam > 0
        if np.any(live):
            out[live] = _irvine_newton(u0[live], lam[live])
        return out
    if lambda2 <= 0:
        return np.ones_like(u0)
    return _irvine_newton(u0, float(lambda2))


def _irvine_newton(u0: np.ndarray, lambda2: float | np.ndarray) -> np.ndarray:
    """Newton for :func:`irvine_symmetric_ratio` (λ² > 0)."""
    # write as g(u) = sin u - cos u (u - 4u³/λ²) = 0 (no poles)
    u = u0 + lambda2 / (4.0 * u0**3)
    for _ in range(30):
        c, s = np.cos(u), np.sin(u)
        p = u - 4.0 * u**3 / lambda2
        dp = 1.0 - 12.0 * u**2 / lambda2
        g = s - c * p
        dg = c + s * p - c * dp
        step = g / dg
        u = u - step
        if np.all(np.abs(step) < 1e-14):
            break
    return u / u0


def string_damper_eigen(
    n: np.ndarray,
    c_ns_per_m: float,
    a_m: float,
    tension_n: float,
    m_kg_per_m: float,
    length_m: float,
    k_n_per_m: float = 0.0,
    segments: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Frequency ratio ``|ω|/ω_n`` and damping ratio of mode n of a taut string
    with a dashpot ``c`` (and spring ``k``) at distance ``a`` from one end.

    Continuum (``segments`` = 0): the exact complex eigenvalue of
    ``−Tβ[cot βa + cot β(L−a)] = k + iωc``, ``β = ω sqrt(m/T)``, time dependence
    ``e^{iωt}`` (REFERENCES §1.3).

    Chain of ``K = segments`` equal segments ``h = L/K`` (CORE's lumped masses
    ``m h`` joined by the string stiffness ``T/h``; the withheld-effect benchmark's
    truth), the dashpot at node ``j = a/h``: on each side of it the mode is
    ``sin(θ i)`` and ``sin(θ(K − i))`` with ``ω = (2v/h) sin(θ/2)``, and the force
    balance at node j gives ``−(T/h) sin θ [cot θj + cot θ(K−j)] = k + iωc`` — the
    continuum's equation with ``β → θ/h`` in the cotangents and ``β → sin θ/h`` in
    front. The chain's damper damps its higher modes less than the continuum's
    (−15 % at n = 14 of 50 segments with the damper at the first node, a = L/50):
    fitting the continuum form to the chain biased a low and c high.

    Found by Newton from Krenk's asymptotic eigenvalue (continued in c from 0
    where that wanders off, so the right branch is followed).
    """
    n = np.asarray(n, dtype=float)
    v = math.sqrt(tension_n / m_kg_per_m)
    if c_ns_per_m <= 0 and k_n_per_m <= 0:
        return np.ones_like(n), np.zeros_like(n)
    if not 0 < a_m < length_m / 2:
        raise ModelInputError("a_m", f"damper position must lie in (0, L/2), got {a_m!r}")
    L, T = length_m, tension_n
    if segments:
        if segments < 2 or np.any(n >= segments):
            raise ModelInputError("segments", f"need modes below {segments!r} segments")
        K = float(segments)
        h = L / K
        j = a_m / h
        xn = n * math.pi / K  # θ_n

        def omega(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return 2.0 * v / h * np.sin(0.5 * x), v / h * np.cos(0.5 * x)

        def F(x: np.ndarray, c: float, k: float) -> tuple[np.ndarray, np.ndarray]:
            cot_a, cot_b = 1.0 / np.tan(x * j), 1.0 / np.tan(x * (K - j))
            w, dw = omega(x)
            s, co = np.sin(x), np.cos(x)
            f = T / h * s * (cot_a + cot_b) + k + 1j * w * c
            df = (
                T / h * (co * (cot_a + cot_b) - s * (j * (1 + cot_a**2) + (K - j) * (1 + cot_b**2)))
                + 1j * c * dw
            )
            return f, df

    else:
        xn = n * math.pi / L  # β_n

        def omega(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return v * x, np.full(np.shape(x), v, dtype=complex)

        def F(x: np.ndarray, c: float, k: float) -> tuple[np.ndarray, np.ndarray]:
            cot_a, cot_b = 1.0 / np.tan(x * a_m), 1.0 / np.tan(x * (L - a_m))
            f = T * x * (cot_a + cot_b) + k + 1j * v * x * c
            df = (
                T * (cot_a + cot_b)
                - T * x * (a_m * (1 + cot_a**2) + (L - a_m) * (1 + cot_b**2))
                + 1j * v * c
            )
            return f, df

    def newton(x: np.ndarray, c: float, k: float, iters: int) -> tuple[np.ndarray, np.ndarray]:
        """Damped Newton with backtracking on |F| (stays on the branch it starts on)."""
        mag = np.full(x.shape, np.inf)
        f, df = F(x, c, k)
        for _ in range(iters):
            step = f / df
            mag = np.abs(step)
            lim = 0.05 * xn
            step = np.where(mag > lim, step * (lim / np.maximum(mag, 1e-300)), step)
            t = np.ones(x.shape)
            for _bt in range(8):
                x_new = x - t * step
                f_new, df_new = F(x_new, c, k)
                worse = np.abs(f_new) > np.abs(f) * (1.0 - 1e-4 * t) + 1e-300
                if not np.any(worse):
                    break
                t = np.where(worse, 0.5 * t, t)
            x, f, df = x_new, f_new, df_new
            if np.all(mag < 1e-12 * xn):
                break
        return x, mag

    # start from Krenk's asymptotic eigenvalue (a/L ≪ 1), which lies on the right
    # branch; fall back to a continuation in c where Newton wanders off
    eps = a_m / L
    eta = c_ns_per_m / math.sqrt(T * m_kg_per_m) * n * math.pi * eps
    x0 = xn * (1.0 + eps * (eta**2 + 1j * eta) / (1.0 + eta**2))
    x, mag = newton(x0.astype(complex), c_ns_per_m, k_n_per_m, 12)
    bad = ~(mag < 1e-9 * xn) | (np.abs(x - x0) > 0.5 * eps * xn + 1e-6 * xn)
    if np.any(bad):
        c_opt = math.sqrt(T * m_kg_per_m) * L / (math.pi * a_m)
        c_start = min(c_ns_per_m, 0.01 * c_opt) if c_ns_per_m > 0 else 0.0
        if c_ns_per_m > 0:
            steps = max(2, math.ceil(math.log(c_ns_per_m / c_start) / math.log(1.6)) + 1)
            path = np.geomspace(c_start, c_ns_per_m, steps)
        else:
            path = np.zeros(4)
        xb = xn.astype(complex)
        for i, c in enumerate(path):
            xb, _ = newton(xb, c, k_n_per_m * (i + 1) / len(path), 30)
        x = np.where(bad, xb, x)
    w, _ = omega(x)
    wn, _ = omega(xn.astype(complex))
    ratio = np.abs(w) / np.abs(wn)
    zeta = np.imag(w) / np.abs(w)
    return ratio, zeta


def aerodynamic_damping_ratio(
    obs: ObservationSet,
    f_hz: np.ndarray,
    C_D: float,
    diameter_m: float,
    m_kg_per_m: float,
    inclination_rad: float,
    rho_air: float = RHO_AIR,
) -> np.ndarray:
    """Quasi-steady aerodynamic damping ratio of every observed mode (§1.4).

    The drag ``½ρC_D D |U_n − u̇|(U_n − u̇)`` on a section moving with ``u̇``
    (normal to the cable) has the damping matrix
    ``½ρ C_D D (|U_n| I + U_n U_nᵀ/|U_n|)``; a mode moving along ``e`` (in-plane
    normal or z) gets ``ζ = e·C·e/(2 m ω)``: ``ρC_D D U/(4π m f)`` when it moves
    along the wind, half of that across it. Observations without wind
    conditions get 0.
    """
    U = np.nan_to_num(obs.wind_ms, nan=0.0)
    direction = np.nan_to_num(obs.wind_dir_deg, nan=90.0)
    wvec = wind_unit_vector(direction) * U[:, None]
    th = inclination_rad
    t = np.array([math.cos(th), math.sin(th), 0.0])
    Un = wvec - (wvec @ t)[:, None] * t[None, :]
    Un_mag = np.linalg.norm(Un, axis=1)
    e_in = np.array([-math.sin(th), math.cos(th), 0.0])
    e_out = np.array([0.0, 0.0, 1.0])
    e = np.where(obs.plane_out[:, None], e_out[None, :], e_in[None, :])
    proj = np.einsum("ij,ij->i", Un, e)
    with np.errstate(invalid="ignore", divide="ignore"):
        along = np.where(Un_mag > 0, proj**2 / Un_mag, 0.0)
    c_per_len = 0.5 * rho_air * C_D * diameter_m * (Un_mag + along)
    return c_per_len / (4.0 * math.pi * m_kg_per_m * f_hz)


# ---------------------------------------------------------------------------
# effect predictions


def _zero(obs: ObservationSet) -> np.ndarray:
    return np.zeros(obs.n.shape, dtype=float)


def _bending(ctx: EffectContext, obs: ObservationSet, p: Mapping[str, float]) -> Prediction:
    EI0 = ctx.EI_nm2
    EI = EI0 + p["EI_nm2"]
    k2 = ctx.bending_wavenumber_sq(obs.n)
    dl = np.log(bending_factor_pinned(obs.n, EI, ctx.tension_n, ctx.length_m, k2))
    dl -= np.log(bending_factor_pinned(obs.n, EI0, ctx.tension_n, ctx.length_m, k2))
    return dl, _zero(obs)


def _boundary(ctx: EffectContext, obs: ObservationSet, p: Mapping[str, float]) -> Prediction:
    EI0 = ctx.EI_nm2
    EI = EI0 + p["EI_nm2"]
    chi = p["fixity"]
    ell = math.sqrt(EI / ctx.tension_n) if EI > 0 else 0.0
    dl = -math.log(1.0 - 2.0 * chi * ell / ctx.length_m) * np.ones(obs.n.shape)
    k2 = ctx.bending_wavenumber_sq(obs.n)
    dl += np.log(bending_factor_pinned(obs.n, EI, ctx.tension_n, ctx.length_m, k2))
    dl -= np.log(bending_factor_pinned(obs.n, EI0, ctx.tension_n, ctx.length_m, k2))
    return dl, _zero(obs)


def _sag(ctx: EffectContext, obs: ObservationSet, p: Mapping[str, float]) -> Prediction:
    dl = _zero(obs)
    sym = (~obs.plane_out) & (obs.n % 2 == 1)
    if np.any(sym):
        k = (obs.n[sym] + 1) // 2
        kappa = p["kappa"]
        new = irvine_symmetric_ratio(k, min(kappa * ctx.lambda2, 4 * math.pi**2 * 0.999))
        old = irvine_symmetric_ratio(k, ctx.lambda2)
        dl[sym] = np.log(new / old)
    return dl, _zero(obs)


def thermal_tension_change(
    alpha_eff_per_k: float,
    d_theta_k: np.ndarray,
    EA_n: float,
    tension_n: float,
    lambda2: float,
) -> np.ndarray:
    """Tension change of a cable heated by ``ΔΘ`` relative to its anchorages [N].

    CORE's strain is on the unstretched length, ``T = EA (S/L0 − 1)`` (seed eqs. 2-3);
    heating lengthens it, ``L0 → L0 (1 + α ΔΘ)``, and with the stretched length ``S``
    held by the chord ``dT = −EA (S/L0) α ΔΘ = −(EA + T) α ΔΘ``; the sag's geometric
    compliance lowers that by Irvine's ``1/(1 + λ²/12)`` (Irvine 1981, §1.5):
    ``ΔT = −(EA + T) α ΔΘ/(1 + λ²/12)``. Against CORE's elastic catenary re-solved at
    ``L0 (1 + α ΔΘ)`` (the benchmark's truth): within 0.03 % of ``ΔT`` over ±12 °C, where
    ``−EA α ΔΘ/(1 + λ²/12)`` is 0.35 % short (``T/EA``).
    """
    d_theta_k = np.asarray(d_theta_k, dtype=float)
    return -(EA_n + tension_n) * alpha_eff_per_k * d_theta_k / (1.0 + lambda2 / 12.0)


def _temperature(ctx: EffectContext, obs: ObservationSet, p: Mapping[str, float]) -> Prediction:
    """``Δln f = ½ ln(1 + ΔT/T)`` (:func:`thermal_tension_change`), and on the odd in-plane
    modes the sag term's change with the tension: Irvine's ratio
    (:func:`irvine_symmetric_ratio`) at ``λ² (1 + ΔT/T)⁻³`` against ``λ²`` (``λ² ∝ T⁻³``,
    §1.1): −0.86 % of mode 1's in-plane slope at λ² = 0.035. ``T``, ``λ²`` at the
    records' reference temperature (the fit's context at its scale,
    :meth:`EffectContext.at_frequency_scale`)."""
    dT = np.nan_to_num(obs.temperature_c - ctx.reference_temperature_c, nan=0.0)
    dtension = thermal_tension_change(
        p["alpha_eff_per_k"], dT, ctx.EA_n, ctx.tension_n, ctx.lambda2
    )
    ratio = np.maximum(1.0 + dtension / ctx.tension_n, 1e-6)
    dl = 0.5 * np.log(ratio)
    sym = (~obs.plane_out) & (obs.n % 2 == 1) & (dT != 0.0)
    if np.any(sym) and 0.0 < ctx.lambda2:
        k = (obs.n[sym] + 1) // 2
        lam_new = np.minimum(ctx.lambda2 * ratio[sym] ** -3, 4 * math.pi**2 * 0.999)
        old = irvine_symmetric_ratio(k, ctx.lambda2)
        dl[sym] += np.log(irvine_symmetric_ratio(k, lam_new) / old)
    return dl, _zero(obs)


def _damper(ctx: EffectContext, obs: ObservationSet, p: Mapping[str, float]) -> Prediction:
    nu = np.unique(obs.n)
    ratio, zeta = string_damper_eigen(
        nu,
        p["c_ns_per_m"],
        p["a_m"],
        ctx.tension_n,
        ctx.m_kg_per_m,
        ctx.length_m,
        segments=ctx.fd_segments,
    )
    idx = np.searchsorted(nu, obs.n)
    return np.log(ratio[idx]), zeta[idx]


def _damper_lower_bounds(ctx: EffectContext) -> dict[str, float]:
    """On the baseline's own FD chain (``fd_segments``) a dashpot sits at a node: none
    lies between the anchorage and the first node (CORE snaps it there), and the chain
    eigenvalue of :func:`string_damper_eigen` only extrapolates below it."""
    return {"a_m": ctx.length_m / ctx.fd_segments} if ctx.fd_segments else {}


def _aero(ctx: EffectContext, obs: ObservationSet, p: Mapping[str, float]) -> Prediction:
    f = ctx.f0(obs)
    z = aerodynamic_damping_ratio(
        obs, f, p["C_D"], ctx.diameter_m, ctx.m_kg_per_m, ctx.inclination_rad, ctx.rho_air
    )
    return _zero(obs), z


def _support(ctx: EffectContext, obs: ObservationSet, p: Mapping[str, float]) -> Prediction:
    # acts on spectral peaks only (model.diagnosis.where.PeakFeatures)
    return _zero(obs), _zero(obs)


BENDING_SIGNATURE_DISCREPANCY = 0.13
"""The identification's frequency error along the bending signature, as a fraction of a
block's std at the highest mode: IDENT's block means at modes 7-14 are mostly low (11-16
of the 16 (mode, plane) groups, down to −0.26 of a block's std) on the benchmark's week
truths *without* any effect as with one, shared by those modes (not averaging out over
blocks, not independent per mode), so the n² pattern they make reads as a bending
stiffness. Projected on the signature (``½ k_n² ΔEI/T`` with a free scale, weighted by the
group means' standard errors) it is ΔEI = −750, −2 690, −1 870, −1 470 N m² on the
seed-0 `none` weeks 0-3 (≈ 0.09, 0.17, 0.09, 0.17 of the n = 14 block std; rms 0.13), and
−1 400, −1 170, −2 130 N m² on the bending weeks 10, 14, 18, whose fits are low by
−1 720, −1 240, −2 400 N m² (the fit on the truth's own poles: within 0.1 %);
docs/diagnosis.md, *h/pbias*."""

EI_RANGE = (1.0e2, 2.0e6)
"""Prior range of EI [N m²]: from well below EI_min of a strand bundle (≈ 1.2e3
for 204 loose 5-mm wires, REFERENCES §1.2) to 8× EI_max of a 40 cm² solid
section (2.5e5): wide enough for larger stays."""

EFFECTS: dict[str, Effect] = {
    "bending_stiffness": Effect(
        name="bending_stiffness",
        parameters=(
            Parameter("EI_nm2", "N m²", *EI_RANGE, log=True, description="added bending stiffness"),
        ),
        primary="frequency",
        predict=_bending,
        key="EI_nm2",
        signature="f_n/n rising with n: Δf/f ≈ n²π² EI/(2 T L²), both planes",
        starts=((1e3,), (3e4,), (5e5,)),
        signature_discrepancy=BENDING_SIGNATURE_DISCREPANCY,
    ),
    "boundary_restraint": Effect(
        name="boundary_restraint",
        parameters=(
            Parameter("EI_nm2", "N m²", *EI_RANGE, log=True, description="bending stiffness"),
            Parameter(
                "fixity",
                "-",
                0.0,
                1.0,
                description="χ = k_r/(k_r + sqrt(EI T)): 0 pinned, 1 clamped",
            ),
        ),
        primary="frequency",
        predict=_boundary,
        key="fixity",
        signature="uniform rise 2χ/ξ plus the n² bending term: needs the tension known",
        starts=((3e4, 0.5), (3e5, 0.9)),
    ),
    "sag_extensibility": Effect(
        name="sag_extensibility",
        parameters=(
            Parameter(
                "kappa", "-", 0.0, 3.0, description="λ²/λ²_model (extensibility incl. supports)"
            ),
        ),
        primary="frequency",
        predict=_sag,
        key="kappa",
        signature="odd in-plane modes only, rise ≈ Δλ²/24 on mode 1",
        starts=((0.2,), (1.5,), (2.8,)),
    ),
    "temperature_tension": Effect(
        name="temperature_tension",
        parameters=(
            Parameter(
                "alpha_eff_per_k",
                "1/K",
                -2.0e-5,
                3.0e-5,
                description="effective (cable minus structure) thermal strain per K",
            ),
        ),
        primary="frequency",
        predict=_temperature,
        key="alpha_eff_per_k",
        signature="uniform in n, falling with temperature (≤ 0.17 %/°C)",
        needs=("temperature_c",),
        starts=((0.0,), (6e-6,)),
        tension_at_scale=True,
    ),
    "damper": Effect(
        name="damper",
        parameters=(
            Parameter("c_ns_per_m", "N s/m", 1.0e3, 1.0e7, log=True, description="dashpot"),
            Parameter("a_m", "m", 0.2, 4.0, description="distance from the lower anchorage"),
        ),
        primary="damping",
        quantities=("damping", "frequency"),
        predict=_damper,
        lower_bounds=_damper_lower_bounds,
        key="c_ns_per_m",
        signature="ζ_n on Krenk's curve (a/L) η_n/(1+η_n²), non-monotonic in n; f rising",
        starts=((3e4, 1.0), (3e5, 1.0), (1e5, 3.0)),
    ),
    "aerodynamic_damping": Effect(
        name="aerodynamic_damping",
        parameters=(
            Parameter("C_D", "-", 0.0, 3.0, description="drag coefficient on the cable's D_m"),
        ),
        primary="damping",
        predict=_aero,
        key="C_D",
        signature="ζ rising with wind speed ∝ U/f, along-wind twice across",
        needs=("wind_speed_ms",),
        starts=((0.3,), (1.2,)),
    ),
    "support_excitation": Effect(
        name="support_excitation",
        parameters=(
            Parameter("f_s_hz", "Hz", 0.05, 30.0, description="anchorage motion frequency"),
            Parameter("level_db", "dB", 0.0, 80.0, description="peak above the spectral floor"),
        ),
        primary="peaks",
        predict=_support,
        key="level_db",
        signature="a spectral peak that belongs to no cable mode, in most windows",
    ),
}
"""Effect name (CONTRACT vocabulary) -> effect."""

EFFECT_NAMES = ("none", *EFFECTS)


__all__ = [
    "EFFECTS",
    "EFFECT_NAMES",
    "EI_RANGE",
    "RHO_AIR",
    "Effect",
    "EffectContext",
    "Parameter",
    "aerodynamic_damping_ratio",
    "bending_factor_pinned",
    "end_restraint_shortening",
    "irvine_symmetric_ratio",
    "string_damper_eigen",
    "thermal_tension_change",
    "wind_unit_vector",
]
