"""Synthetic accelerometer windows of a stay cable by modal superposition.

Used by the tests and benchmarks of the identification and calibration: the
truth (frequencies, damping per mode and plane) is known exactly.

Each mode is a single-degree-of-freedom oscillator driven by white force,
and its record is its *acceleration*, generated exactly: the sampled process
whose autocovariance is the continuous acceleration's at every lag but 0,
with the force's white part band-limited to Nyquist (as an ideal
anti-alias filter passes it), an ARMA(2, 2) whose poles are the exact
``e^{λΔt}`` (:func:`_sdof_acceleration`), started from a draw of its
stationary state, so every window is a stretch of a stationary process. Its
spectrum carries the ``(ω/ω_n)⁴`` of an accelerometer (1 ± 4ζ across the
half-power band) and the mass line above the resonance; it is the
identification's kernel (:func:`model.identification.expected_periodogram`)
times ``ω_n/4ζ`` (tested). Mode ``n`` is seen at the sensor
through its shape ``sin(nπ s/L0)`` (``s`` = sensor distance from the lower
anchorage) and projected on the axes: out-of-plane modes on ``z``,
in-plane modes on ``y`` (× cos θ) and ``x`` (× −sin θ).

Frequencies (when not given): taut string with sag (DESIGN.md): the mean
static tension, the chord length and the mass per *stretched* length
``m L0/S``; the symmetric in-plane modes (odd n) raised by Irvine's
equation with the cable's λ² (REFERENCES.md §1.1).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from model.cable import Cable
from model.errors import ModelInputError
from model.static import static_state

AXES = ("x", "y", "z")
"""Axis names of a record (CONTRACT frame)."""

PLANE_OF_AXIS = {"x": "in", "y": "in", "z": "out"}
"""The plane whose modes an axis sees (``x``, ``y``: in-plane; ``z``: out-of-plane)."""

KAIMAL_WIND_SPEED_MS = 8.0
"""Mean wind speed of the ``"wind"`` excitation's Kaimal spectrum [m/s]."""

KAIMAL_LENGTH_M = 100.0
"""Integral length scale of the ``"wind"`` excitation's Kaimal spectrum [m]."""


@dataclass(frozen=True)
class SyntheticRecords:
    """Generated windows and their truth.

    Attributes
    ----------
    windows: list of arrays ``(n_axes, n_samples)`` [m/s²].
    axes: axis names, one per row of each window.
    sample_rate_hz: sample rate [Hz].
    true_frequencies_hz, true_damping: per axis, mode ``n`` at index ``n - 1``.
    start_s: start time of each window [s] (contiguous windows follow each other).
    """

    windows: list[np.ndarray]
    axes: tuple[str, ...]
    sample_rate_hz: float
    true_frequencies_hz: dict[str, np.ndarray]
    true_damping: dict[str, np.ndarray]
    start_s: np.ndarray


def irvine_symmetric_factor(lambda2: float, k: int) -> float:
    """Ratio of the k-th symmetric in-plane frequency to the taut string's ``(2k-1) f1``.

    Root of Irvine's equation ``tan(ω̄/2) = ω̄/2 − (4/λ²)(ω̄/2)³`` in
    ``((2k−1)π, (2k+1)π)`` (Irvine 1981; REFERENCES.md §1.1), divided by
    ``(2k−1)π``.
    """
    if lambda2 <= 0:
        return 1.0
    lo, hi = (2 * k - 1) * math.pi, (2 * k + 1) * math.pi

    def g(w: float) -> float:
        h = 0.5 * w
        # tan(h) - h + 4 h^3 / λ², written as sin - cos·(...) to avoid the pole
        return math.sin(h) - math.cos(h) * (h - 4.0 * h**3 / lambda2)

    a, b = lo + 1e-9, hi - 1e-9
    return brentq(g, a, b, xtol=1e-14) / lo


def string_frequencies_hz(
    cable: Cable, n_modes: int, *, m_kg_per_m: float | None = None
) -> dict[str, np.ndarray]:
    """Taut-string-with-sag frequencies ``{"in": (n_modes,), "out": (n_modes,)}`` [Hz].

    ``f_n = n/(2 L_c) sqrt(T/m_s)``, ``T`` the mean static tension re-solved
    for the mass ``m_kg_per_m`` (the static tension depends on m through the
    sag), ``m_s = m L0/S`` the mass per stretched length; odd in-plane modes
    multiplied by :func:`irvine_symmetric_factor`.
    """
    if n_modes < 1:
        raise ModelInputError("n_modes", f"must be >= 1, got {n_modes}")
    if m_kg_per_m is not None:
        cable = cable.with_(m_kg_per_m=float(m_kg_per_m))
    st = static_state(cable)
    m_s = cable.m_kg_per_m * cable.L0_m / st.stretched_length_m
    f1 = 0.5 / cable.chord_m * math.sqrt(st.mean_tension_n / m_s)
    n = np.arange(1, n_modes + 1, dtype=float)
    out = n * f1
    inp = out.copy()
    for i in range(0, n_modes, 2):
        inp[i] *= irvine_symmetric_factor(st.lambda2, i // 2 + 1)
    return {"in": inp, "out": out}


def kaimal_shape(f_hz: np.ndarray) -> np.ndarray:
    """Kaimal-type along-wind spectrum shape, normalised to 1 at f → 0.

    ``S(f) ∝ 1/(1 + 10.32 f L/U)^(5/3)`` with ``U`` =
    :data:`KAIMAL_WIND_SPEED_MS`, ``L`` = :data:`KAIMAL_LENGTH_M`
    (REFERENCES.md §1.6). Drag fluctuations scale with it.
    """
    x = np.asarray(f_hz, dtype=float) * KAIMAL_LENGTH_M / KAIMAL_WIND_SPEED_MS
    return 1.0 / (1.0 + 10.32 * x) ** (5.0 / 3.0)


def _sdof_discretisation(f_hz: float, zeta: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact transition ``Φ = expm(A dt)`` and stationary covariance ``P`` of a unit-intensity SDOF.

    State ``[q, q̇]``, ``q̈ + 2ζω q̇ + ω² q = w``, ``E[w(t) w(t')] = δ(t − t')``:
    ``P = diag(1/(4ζω³), 1/(4ζω))``.
    """
    w = 2.0 * math.pi * f_hz
    a = zeta * w
    wd = w * math.sqrt(1.0 - zeta * zeta)
    e = math.exp(-a * dt)
    c, s = math.cos(wd * dt), math.sin(wd * dt)
    phi = e * np.array(
        [[c + a / wd * s, s / wd], [-(w * w) / wd * s, c - a / wd * s]],
    )
    P = np.diag([1.0 / (4.0 * zeta * w**3), 1.0 / (4.0 * zeta * w)])
    return phi, P


def _acceleration_autocov(f_hz: float, zeta: float, dt: float, lags: int) -> np.ndarray:
    """Autocovariance ``γ(k)``, k = 0 … lags−1, of the sampled acceleration of a unit-intensity
    white-force SDOF: ``c Φ^k (P cᵀ + B)`` (``c = [−ω², −2ζω]``, ``B = [0, 1]ᵀ``: the
    continuous ``E[q̈(t+τ) q̈(t)]``, τ = kΔt > 0, the force's impulse response included), and
    at lag 0 its limit τ → 0⁺ plus the white part ``1/Δt`` (the force band-limited to Nyquist).
    """
    phi, P = _sdof_discretisation(f_hz, zeta, dt)
    w = 2.0 * math.pi * f_hz
    c = np.array([-(w * w), -2.0 * zeta * w])
    v = P @ c + np.array([0.0, 1.0])
    out = np.empty(lags)
    for k in range(lags):  # a handful of lags, not samples
        out[k] = c @ v
        v = phi @ v
    out[0] += 1.0 / dt
    return out


def _sdof_acceleration(
    f_hz: float, zeta: float, dt: float, n: int, rng: np.random.Generator
) -> np.ndarray:
    """``n`` exact samples of the stationary acceleration of a unit-intensity white-force SDOF.

    Forcing model: the sampled process whose autocovariance is the continuous
    acceleration's, ``E[q̈(t+τ) q̈(t)] = (ω/4ζ) e^{−ζωτ}((1−4ζ²) cos ω_d τ −
    ζ(3−4ζ²)/√(1−ζ²) sin ω_d τ)``, at every lag ``τ = kΔt ≠ 0``, and whose white
    part (the force's own, ``q̈ = w − 2ζω q̇ − ω² q``) is the force band-limited
    to Nyquist, variance ``1/Δt`` — what an ideal anti-alias filter passes of
    it (:func:`_acceleration_autocov`; the resonant part is point-sampled, its
    aliases of relative size ~(f/f_s)² kept, as in
    :func:`model.identification.expected_periodogram`). Its spectrum is at
    least ``ω⁴|H|²`` ≥ 0, so it is an ARMA(2, 2) process: AR polynomial
    ``det(I − Φ B)`` (poles ``e^{λΔt}``, exact), MA part by spectral
    factorisation of ``det(I − ΦB)γ`` (lags ≤ 2), run by
    ``scipy.signal.lfilter`` (no Python loop) from a draw of the stationary
    state (``lfiltic`` on a joint draw of two past outputs and shocks), so the
    record is stationary from its first sample.
    """
    from scipy.signal import lfilter, lfiltic

    gam = _acceleration_autocov(f_hz, zeta, dt, 5)
    phi, _ = _sdof_discretisation(f_hz, zeta, dt)
    tr, det = phi[0, 0] + phi[1, 1], phi[0, 0] * phi[1, 1] - phi[0, 1] * phi[1, 0]
    ar = np.array([1.0, -tr, det])
    cm = [
        sum(ar[i] * ar[j] * gam[abs(m - i + j)] for i in range(3) for j in range(3))
        for m in (0, 1, 2)
    ]
    roots = np.roots([cm[2], cm[1], cm[0], cm[1], cm[2]])
    outside = roots[np.argsort(-np.abs(roots))[:2]]  # the invertible factor's roots
    ma = np.real(np.poly(1.0 / outside))
    s2 = cm[0] / float(np.sum(ma * ma))
    psi1 = ma[1] + tr  # the impulse response's second term
    S = np.array(
        [
            [gam[0], gam[1], s2, s2 * psi1],
            [gam[1], gam[0], 0.0, s2],
            [s2, 0.0, s2, 0.0],
            [s2 * psi1, s2, 0.0, s2],
        ]
    )  # (y_{-1}, y_{-2}, ε_{-1}, ε_{-2})
    past = np.linalg.cholesky(S) @ rng.standard_normal(4)
    zi = lfiltic(ma, ar, y=past[:2], x=past[2:])
    return lfilter(ma, ar, math.sqrt(s2) * rng.standard_normal(n), zi=zi)[0]


def synthetic_windows(
    cable: Cable,
    *,
    n_windows: int = 1,
    duration_s: float = 16.0,
    sample_rate_hz: float = 60.0,
    damping: float | Sequence[float] = 0.005,
    n_modes: int = 8,
    axes: Sequence[str] = ("y", "z"),
    snr_db: float = 20.0,
    excitation: str = "white",
    frequencies_hz: Sequence[float] | Mapping[str, Sequence[float]] | None = None,
    contiguous: bool = True,
    seed: int = 0,
) -> SyntheticRecords:
    """Generate accelerometer windows at the cable's sensor by modal superposition.

    Parameters
    ----------
    cable: the cable (its ``sensor_s_m`` places the sensor; its mass and
        geometry give the frequencies unless ``frequencies_hz`` is given).
    n_windows, duration_s, sample_rate_hz: the windows to cut.
    damping: one damping ratio for every mode, or one per mode (length n_modes).
    n_modes: modes per plane (n = 1..n_modes); modes above 0.95 × Nyquist are dropped.
    axes: any of ``"x"``, ``"y"``, ``"z"``.
    snr_db: signal-to-noise ratio per axis, ``10 log10(var(signal)/var(noise))``,
        white Gaussian sensor noise.
    excitation: ``"white"`` (equal white modal forces) or ``"wind"`` (each
        mode's white force scaled by :func:`kaimal_shape` at its frequency: no
        tilt of the force across a mode's band).
    frequencies_hz: per-mode frequencies (both planes), or ``{"in": ..., "out": ...}``;
        default :func:`string_frequencies_hz`. Pass ``modes()`` frequencies here.
    contiguous: cut the windows from one long stationary realisation (correlated
        like consecutive field windows) or draw independent ones.
    seed: ``np.random.default_rng(seed)``.
    """
    if not (isinstance(n_windows, int) and n_windows >= 1):
        raise ModelInputError("n_windows", f"must be an integer >= 1, got {n_windows!r}")
    if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
        raise ModelInputError("sample_rate_hz", f"must be > 0, got {sample_rate_hz!r}")
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ModelInputError("duration_s", f"must be > 0, got {duration_s!r}")
    n_samples = round(duration_s * sample_rate_hz)
    if n_samples < 8:
        raise ModelInputError("duration_s", "gives fewer than 8 samples")
    axes = tuple(axes)
    if not axes or any(a not in AXES for a in axes) or len(set(axes)) != len(axes):
        raise ModelInputError("axes", f"must be distinct names from {AXES}, got {axes!r}")
    if excitation not in ("white", "wind"):
        raise ModelInputError("excitation", f"must be 'white' or 'wind', got {excitation!r}")
    if not math.isfinite(snr_db):
        raise ModelInputError("snr_db", "must be finite")
    zeta = np.asarray(damping, dtype=float).ravel()
    if zeta.size not in (1, n_modes):
        raise ModelInputError("damping", f"give one ratio or {n_modes}, got {zeta.size}")
    zeta = np.broadcast_to(zeta, (n_modes,)).copy()
    if np.any(~np.isfinite(zeta)) or np.any(zeta <= 0) or np.any(zeta >= 1):
        raise ModelInputError("damping", "damping ratios must lie in (0, 1)")

    if frequencies_hz is None:
        freqs = string_frequencies_hz(cable, n_modes)
    elif isinstance(frequencies_hz, Mapping):
        freqs = {p: np.asarray(frequencies_hz[p], dtype=float)[:n_modes] for p in ("in", "out")}
    else:
        f = np.asarray(frequencies_hz, dtype=float)[:n_modes]
        freqs = {"in": f, "out": f}
    for p, f in freqs.items():
        if f.shape != (n_modes,) or np.any(~np.isfinite(f)) or np.any(f <= 0):
            raise ModelInputError("frequencies_hz", f"need {n_modes} positive values ({p} plane)")

    rng = np.random.default_rng(seed)
    dt = 1.0 / sample_rate_hz
    nyq = 0.5 * sample_rate_hz
    theta = cable.inclination_rad
    proj = {"x": -math.sin(theta), "y": math.cos(theta), "z": 1.0}
    planes = sorted({PLANE_OF_AXIS[a] for a in axes})
    n_mode = np.arange(1, n_modes + 1)
    shape = np.sin(n_mode * math.pi * cable.sensor_s_m / cable.L0_m)

    if contiguous:
        segments = [(n_windows * n_samples, n_windows)]
    else:
        segments = [(n_samples, 1)] * n_windows

    windows: list[np.ndarray] = []
    for seg_len, seg_windows in segments:
        plane_signal = {}
        for p in planes:
            sig = np.zeros(seg_len)
            for i in range(n_modes):
                f = float(freqs[p][i])
                if f >= 0.95 * nyq:
                    continue
                intensity = 1.0 if excitation == "white" else float(kaimal_shape(f))
                acc = _sdof_acceleration(f, float(zeta[i]), dt, seg_len, rng)
                sig += shape[i] * math.sqrt(intensity) * acc
            plane_signal[p] = sig
        block = np.stack([proj[a] * plane_signal[PLANE_OF_AXIS[a]] for a in axes])
        windows.extend(np.split(block, seg_windows, axis=1))

    # one noise level per axis, from the signal variance over all windows
    var = np.mean([np.var(w, axis=1) for w in windows], axis=0)
    sigma = np.sqrt(var / 10.0 ** (snr_db / 10.0))
    windows = [w + sigma[:, None] * rng.standard_normal(w.shape) for w in windows]

    if contiguous:
        start = np.arange(n_windows) * duration_s
    else:  # independent draws: pretend a 10-minute gap between windows
        start = np.arange(n_windows) * (duration_s + 600.0)
    keep = {p: freqs[p] < 0.95 * nyq for p in planes}
    true_f = {a: freqs[PLANE_OF_AXIS[a]][keep[PLANE_OF_AXIS[a]]].copy() for a in axes}
    true_z = {a: zeta[keep[PLANE_OF_AXIS[a]]].copy() for a in axes}
    return SyntheticRecords(
        windows=windows,
        axes=axes,
        sample_rate_hz=float(sample_rate_hz),
        true_frequencies_hz=true_f,
        true_damping=true_z,
        start_s=start,
    )


__all__ = [
    "AXES",
    "PLANE_OF_AXIS",
    "SyntheticRecords",
    "irvine_symmetric_factor",
    "kaimal_shape",
    "string_frequencies_hz",
    "synthetic_windows",
]
