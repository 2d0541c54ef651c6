"""Closed forms the cable model is checked against (REFERENCES.md §1.1-1.3).

- taut string: ``f_n = n/(2L) √(T/m)``;
- Irvine (1974, 1981) symmetric in-plane modes: ``tan(ω̄/2) = ω̄/2 - (4/λ²)(ω̄/2)³``,
  ``ω̄ = ω L / √(T/m)``;
- Mehrabi & Tabatabai (1998) clamped-end bending factor ``1 + 2/ξ + (4 + n²π²/2)/ξ²``,
  ``ξ = L √(T/EI)``;
- Krenk (2000) asymptotic damping of a taut string by a viscous damper at ``x_c``
  from an anchorage: ``ζ_n = (x_c/L) η/(1 + η²)``, ``η = (c/√(T m)) n π x_c/L``,
  optimum ``c = √(T m)/(n π x_c/L)`` giving ``ζ = x_c/(2L)``;
- the exact taut-string damper equation (complex root), as a sharper anchor;
- Kirchhoff-Carrier hardening of a large-amplitude mode (the nonlinear stretch).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from model.errors import ModelInputError


def _positive(name: str, value: float) -> float:
    v = float(value)
    if not math.isfinite(v) or v <= 0:
        raise ModelInputError(name, f"must be a finite number > 0, got {value!r}")
    return v


def _orders(n: int | np.ndarray) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(n))
    if arr.size == 0 or np.any(arr < 1) or not np.all(np.equal(np.mod(arr, 1), 0)):
        raise ModelInputError("n", f"mode orders must be integers >= 1, got {n!r}")
    return arr.astype(float)


def taut_string_hz(
    n: int | np.ndarray, tension_n: float, m_kg_per_m: float, length_m: float
) -> np.ndarray:
    """Taut-string frequencies ``n/(2L) √(T/m)`` [Hz]."""
    T = _positive("tension_n", tension_n)
    m = _positive("m_kg_per_m", m_kg_per_m)
    L = _positive("length_m", length_m)
    return _orders(n) / (2.0 * L) * math.sqrt(T / m)


def irvine_symmetric_hz(
    lambda2: float, tension_n: float, m_kg_per_m: float, length_m: float, n_roots: int = 1
) -> np.ndarray:
    """Frequencies [Hz] of the first ``n_roots`` symmetric in-plane modes (Irvine).

    Roots of ``tan(x) = x - (4/λ²) x³`` with ``x = ω̄/2``; the k-th root lies
    in ``((2k-1)π/2, (2k+1)π/2)``. For an inclined cable pass Irvine's
    ``H* = H/cos θ`` (or the mean tension), the chord length and ``λ²`` of the
    inclined cable (REFERENCES.md §1.1). ``λ² → 0`` gives the taut-string odd modes.
    """
    lam2 = _positive("lambda2", lambda2)
    T = _positive("tension_n", tension_n)
    m = _positive("m_kg_per_m", m_kg_per_m)
    L = _positive("length_m", length_m)
    if isinstance(n_roots, bool) or not isinstance(n_roots, (int, np.integer)) or n_roots < 1:
        raise ModelInputError("n_roots", f"must be an integer >= 1, got {n_roots!r}")

    def g(x: float) -> float:
        # tan(x) - x + 4 x³/λ², multiplied by cos(x) to remove the poles
        return math.sin(x) - math.cos(x) * (x - 4.0 * x**3 / lam2)

    out = []
    for k in range(1, n_roots + 1):
        a, b = (2 * k - 1) * math.pi / 2, (2 * k + 1) * math.pi / 2
        eps = 1e-12
        # g has a root at each pole-free crossing; bracket on (a, b)
        x = brentq(g, a + eps, b - eps, xtol=1e-15, rtol=1e-15, maxiter=200)
        out.append(2.0 * x)
    wbar = np.array(out)
    return wbar * math.sqrt(T / m) / L / (2.0 * math.pi)


def clamped_bending_factor(n: int | np.ndarray, xi: float) -> np.ndarray:
    """Mehrabi & Tabatabai clamped-end factor ``1 + 2/ξ + (4 + n²π²/2)/ξ²``, ``ξ = L √(T/EI)``."""
    x = _positive("xi", xi)
    nn = _orders(n)
    return 1.0 + 2.0 / x + (4.0 + nn**2 * math.pi**2 / 2.0) / x**2


def krenk_damping_ratio(
    n: int | np.ndarray,
    c_ns_per_m: float,
    x_c_m: float,
    length_m: float,
    tension_n: float,
    m_kg_per_m: float,
) -> np.ndarray:
    """Krenk's asymptotic modal damping ``(x_c/L) η/(1+η²)``, ``η = (c/√(Tm)) n π x_c/L``."""
    c = float(c_ns_per_m)
    if not math.isfinite(c) or c < 0:
        raise ModelInputError("c_ns_per_m", f"must be a finite number >= 0, got {c_ns_per_m!r}")
    xc = _positive("x_c_m", x_c_m)
    L = _positive("length_m", length_m)
    if xc >= L:
        raise ModelInputError("x_c_m", "must be shorter than the cable")
    T = _positive("tension_n", tension_n)
    m = _positive("m_kg_per_m", m_kg_per_m)
    eta = c / math.sqrt(T * m) * _orders(n) * math.pi * xc / L
    return (xc / L) * eta / (1.0 + eta**2)


def krenk_optimal_c(
    n: int, x_c_m: float, length_m: float, tension_n: float, m_kg_per_m: float
) -> float:
    """Krenk's optimal dashpot for mode ``n``: ``√(T m) / (n π x_c/L)`` [N s/m]."""
    xc = _positive("x_c_m", x_c_m)
    L = _positive("length_m", length_m)
    T = _positive("tension_n", tension_n)
    m = _positive("m_kg_per_m", m_kg_per_m)
    nn = float(_orders(n)[0])
    return math.sqrt(T * m) / (nn * math.pi * xc / L)


def large_amplitude_shift(
    n: int | np.ndarray, amplitude_m: float, EA_n: float, tension_n: float, length_m: float
) -> np.ndarray:
    """Relative frequency rise of mode ``n`` of a taut elastic string at amplitude ``a``.

    Kirchhoff-Carrier: the stretch adds ``ΔT = EA (nπa/L)²/4 sin²``, a Duffing
    term; first-order Lindstedt: ``Δf/f = 3 EA (nπa)² / (32 L² T)``
    (axial inertia neglected: axial modes far above ``2 f_n``).
    """
    a = float(amplitude_m)
    if not math.isfinite(a) or a < 0:
        raise ModelInputError("amplitude_m", f"must be a finite number >= 0, got {amplitude_m!r}")
    EA = _positive("EA_n", EA_n)
    T = _positive("tension_n", tension_n)
    L = _positive("length_m", length_m)
    return 3.0 * EA * (_orders(n) * math.pi * a) ** 2 / (32.0 * L * L * T)


def damped_string_exact(
    n: int,
    c_ns_per_m: float,
    x_c_m: float,
    length_m: float,
    tension_n: float,
    m_kg_per_m: float,
    k_n_per_m: float = 0.0,
) -> tuple[float, float]:
    """Exact complex eigenvalue of a taut string with a dashpot (and spring) at ``x_c``.

    Solves ``T β [cot(β a) + cot(β (L - a))] + k + λ c = 0`` with ``β = -iλ √(m/T)``
    (REFERENCES.md §1.3) by Newton from mode ``n`` of the undamped string.

    Returns
    -------
    (damped frequency [Hz], damping ratio ``-Re λ/|λ|``).
    """
    c = float(c_ns_per_m)
    T = _positive("tension_n", tension_n)
    m = _positive("m_kg_per_m", m_kg_per_m)
    L = _positive("length_m", length_m)
    a = _positive("x_c_m", x_c_m)
    nn = float(_orders(n)[0])
    v = math.sqrt(T / m)

    # Continuation in c from 0 (undamped string root ω = nπv/L, exact for k = 0).
    lam = 1j * nn * math.pi * v / L * (1 + 1e-9)
    for frac in np.linspace(0.0, 1.0, 41)[1:]:
        cc = c * frac

        def G(lm: complex, cc: float = cc, frac: float = frac) -> complex:
            beta = lm / v / 1j
            return (
                T * beta * (1 / np.tan(beta * a) + 1 / np.tan(beta * (L - a)))
                + k_n_per_m * frac
                + lm * cc
            )

        for _ in range(60):
            h = 1e-7 * abs(lam)
            d = (G(lam + h) - G(lam - h)) / (2 * h)
            step = G(lam) / d
            lam = lam - step
            if abs(step) < 1e-13 * abs(lam):
                break
    return float(lam.imag / (2 * math.pi)), float(-lam.real / abs(lam))


__all__ = [
    "clamped_bending_factor",
    "damped_string_exact",
    "irvine_symmetric_hz",
    "krenk_damping_ratio",
    "krenk_optimal_c",
    "large_amplitude_shift",
    "taut_string_hz",
]
