"""Static state of an elastic catenary (seed eqs. 1-3, 12, 16-19; Irvine 1981).

The seed (after Irvine) measures the unstretched coordinate ``s`` from the
*upper* anchorage, where the cable carries the vertical force ``V``; the
vertical force at the lower anchorage is ``V - W``. The public functions
here speak the frame of ``CONTRACT.md``: ``p`` is the unstretched length
from the *lower* anchorage, ``x`` horizontal towards the tower, ``y`` up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from model.cable import Cable, G
from model.errors import ConvergenceError, ModelInputError

MAX_MEAN_STRAIN = 0.02
"""Validity limit: a mean strain above 2 % is far beyond the elastic range of steel strand."""


@dataclass(frozen=True)
class StaticState:
    """Solved static equilibrium of one cable.

    Attributes
    ----------
    H_n: horizontal tension component (constant along the cable) [N].
    V_upper_n: vertical force the upper anchorage exerts on the cable [N]
        (the seed's ``V``).
    V_lower_n: vertical force at the lower anchorage, ``V - W`` [N].
    T_upper_n, T_lower_n: tension at the two anchorages [N] (eq. 12).
    sag_m: largest distance of the profile below the chord, normal to it [m].
    stretched_length_m: length of the cable under its static tension [m].
    lambda2: Irvine's sag-extensibility parameter for the inclined cable.
    iterations: Newton iterations used.
    """

    cable: Cable
    H_n: float
    V_upper_n: float
    V_lower_n: float
    T_upper_n: float
    T_lower_n: float
    sag_m: float
    stretched_length_m: float
    lambda2: float
    iterations: int

    @property
    def V_n(self) -> float:
        """The seed's V: vertical force at the upper anchorage [N]."""
        return self.V_upper_n

    @property
    def mean_tension_n(self) -> float:
        """Mean of the anchorage tensions [N]."""
        return 0.5 * (self.T_upper_n + self.T_lower_n)

    @property
    def chord_tension_n(self) -> float:
        """Irvine's H*: tension component along the chord, H / cos θ [N]."""
        return self.H_n / math.cos(self.cable.inclination_rad)


def _residual_and_jacobian(H: float, V: float, cable: Cable) -> tuple[np.ndarray, np.ndarray]:
    """Residual of eqs. 2-3 and its analytic Jacobian d(L, R)/d(H, V)."""
    EA, L0, W = cable.EA_n, cable.L0_m, cable.weight_n
    a, b = V / H, (V - W) / H
    ra, rb = math.sqrt(1.0 + a * a), math.sqrt(1.0 + b * b)
    L = H * L0 / EA + H * L0 / W * (math.asinh(a) - math.asinh(b))
    R = W * L0 / EA * (V / W - 0.5) + H * L0 / W * (ra - rb)
    dL_dH = L0 / EA + L0 / W * (math.asinh(a) - math.asinh(b) - a / ra + b / rb)
    dL_dV = L0 / W * (1.0 / ra - 1.0 / rb)
    dR_dH = L0 / W * (1.0 / ra - 1.0 / rb)
    dR_dV = L0 / EA + L0 / W * (a / ra - b / rb)
    res = np.array([L - cable.L_m, R - cable.R_m])
    jac = np.array([[dL_dH, dL_dV], [dR_dH, dR_dV]])
    return res, jac


def _initial_guess(cable: Cable) -> tuple[float, float]:
    """Taut-chord guess, or a parabolic-sag guess for a slack cable."""
    chord = cable.chord_m
    strain = chord / cable.L0_m - 1.0
    cos_t, sin_t = cable.L_m / chord, cable.R_m / chord
    if strain > 1e-5:
        T = cable.EA_n * strain
    else:
        # Slack: choose the sag d from the excess length of a parabola,
        # S - chord = 8 d² / (3 chord), then T ≈ w chord² cos θ / (8 d).
        excess = max(cable.L0_m - chord, 1e-6 * chord)
        d = math.sqrt(3.0 * chord * excess / 8.0)
        T = cable.m_kg_per_m * G * chord * chord * cos_t / (8.0 * d)
    H = T * cos_t
    V = T * sin_t + 0.5 * cable.weight_n
    return H, V


def static_state(cable: Cable, *, tol: float = 1e-10, max_iter: int = 60) -> StaticState:
    """Solve H, V of the elastic catenary from span ``L``, rise ``R`` (seed eqs. 2-3).

    Newton's method with the analytic Jacobian and a backtracking line search
    that keeps ``H > 0``.

    Raises
    ------
    ModelInputError
        When the geometry asks for a mean strain beyond :data:`MAX_MEAN_STRAIN`
        (the unstretched length is far too short for the span).
    ConvergenceError
        When Newton does not reach ``tol`` (relative to the chord) in ``max_iter``.
    """
    chord = cable.chord_m
    if chord / cable.L0_m - 1.0 > MAX_MEAN_STRAIN:
        raise ModelInputError(
            "L0_m",
            f"unstretched length {cable.L0_m} m is too short for a chord of {chord:.4f} m "
            f"(mean strain {chord / cable.L0_m - 1.0:.3%} > {MAX_MEAN_STRAIN:.0%})",
        )
    H, V = _initial_guess(cable)
    scale = chord
    for it in range(1, max_iter + 1):
        res, jac = _residual_and_jacobian(H, V, cable)
        norm = float(np.max(np.abs(res))) / scale
        if norm < tol:
            return _state_from(cable, H, V, it - 1)
        step = np.linalg.solve(jac, -res)
        t = 1.0
        while t > 1e-6:
            Hn, Vn = H + t * step[0], V + t * step[1]
            if Hn > 0:
                res_n, _ = _residual_and_jacobian(Hn, Vn, cable)
                if float(np.max(np.abs(res_n))) / scale < (1.0 - 0.25 * t) * norm or t < 1e-3:
                    break
            t *= 0.5
        H, V = H + t * step[0], V + t * step[1]
        if not (H > 0 and math.isfinite(H) and math.isfinite(V)):
            break
    raise ConvergenceError(
        f"elastic catenary did not converge for cable {cable.name!r} "
        f"(L={cable.L_m}, R={cable.R_m}, L0={cable.L0_m})"
    )


def _state_from(cable: Cable, H: float, V: float, iterations: int) -> StaticState:
    W = cable.weight_n
    p = np.linspace(0.0, cable.L0_m, 2001)
    x, y, _, _ = _profile_arrays(cable, H, V, p)
    chord = cable.chord_m
    # distance below the chord, normal to it (positive when below)
    dist = (x * cable.R_m - y * cable.L_m) / chord
    sag = float(np.max(dist))
    tension = np.hypot(H, V - W * (cable.L0_m - p) / cable.L0_m)
    stretched = cable.L0_m + float(np.trapezoid(tension, p)) / cable.EA_n
    # Irvine's λ² for the inclined cable (REFERENCES §1.1), H* = H / cos θ.
    cos_t = cable.L_m / chord
    H_star = H / cos_t
    q = cable.m_kg_per_m * G * chord * cos_t / H_star
    L_e = chord * (1.0 + q * q / 8.0)
    lambda2 = q * q * chord / (H_star * L_e / cable.EA_n)
    return StaticState(
        cable=cable,
        H_n=H,
        V_upper_n=V,
        V_lower_n=V - W,
        T_upper_n=math.hypot(H, V),
        T_lower_n=math.hypot(H, V - W),
        sag_m=sag,
        stretched_length_m=stretched,
        lambda2=lambda2,
        iterations=iterations,
    )


def _profile_arrays(
    cable: Cable, H: float, V: float, p: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """x, y, dy/dx, T at unstretched distance ``p`` from the lower anchorage."""
    EA, L0, W = cable.EA_n, cable.L0_m, cable.weight_n
    s = L0 - p  # seed's coordinate, from the upper anchorage
    a = V / H
    b = (V - W * s / L0) / H
    x_seed = H * s / EA + H * L0 / W * (np.arcsinh(a) - np.arcsinh(b))  # eq. 17
    y_seed = W * s / EA * (V / W - s / (2.0 * L0)) + H * L0 / W * (
        math.sqrt(1.0 + a * a) - np.sqrt(1.0 + b * b)
    )  # eq. 18 (y measured down from the upper anchorage)
    x = cable.L_m - x_seed
    y = cable.R_m - y_seed
    dydx = b  # eq. 16; the sign is unchanged by the double reflection
    T = H * np.sqrt(1.0 + b * b)  # eq. 12
    return x, y, dydx, T


@dataclass(frozen=True)
class Profile:
    """Static profile sampled at unstretched positions ``p`` (from the lower anchorage)."""

    p_m: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    dydx: np.ndarray
    tension_n: np.ndarray


def profile(state: StaticState, p_m: np.ndarray | None = None) -> Profile:
    """Profile x(p), y(p), dy/dx, T(p) (eqs. 12, 16-18) at unstretched positions ``p_m``.

    ``p_m`` defaults to the cable's ``nodes`` equally spaced points.
    """
    cable = state.cable
    if p_m is None:
        p_m = np.linspace(0.0, cable.L0_m, cable.nodes)
    p_m = np.asarray(p_m, dtype=float)
    if np.any(p_m < -1e-12) or np.any(p_m > cable.L0_m + 1e-9):
        raise ModelInputError("p_m", f"positions must lie in [0, {cable.L0_m}] m")
    x, y, dydx, T = _profile_arrays(cable, state.H_n, state.V_upper_n, p_m)
    return Profile(p_m=p_m, x_m=x, y_m=y, dydx=dydx, tension_n=T)


__all__ = ["MAX_MEAN_STRAIN", "Profile", "StaticState", "profile", "static_state"]
