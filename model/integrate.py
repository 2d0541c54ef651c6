"""Time integration of the nonlinear cable model (seed §3: RK4; implicit HHT-α).

Equation of motion of the free nodes (displacements ``U`` from the static state):

    M Ü + C U̇ - F_r(U) = F_ext(t, U, U̇),

``F_r`` the exact nonlinear restoring force of :func:`model.dynamics.restoring_force`
(``F_r(0) = 0``), ``C`` the nodal dashpots, Rayleigh terms and dampers.

Methods
-------
``"rk4"``
    The seed's classical Runge-Kutta. Explicit: the axial waves
    (``√(EA/m) ≈ 4 700 m/s``) limit its step to ``2.78/ω_max`` with
    ``ω_max ≤ 2 √(EA/(l0 m l0))`` (about 2.8e-4 s at 101 nodes); each output
    step ``dt_s`` is split into as many equal substeps as needed.
``"hht"`` (default) / ``"newmark"``
    Hilber-Hughes-Taylor α (``γ = ½ + α``, ``β = (1 + α)²/4``; default
    ``α = 0.05``) or Newmark average acceleration (``α = 0``), unconditionally
    stable, second-order accurate. Each step solves the nonlinear residual by
    Newton on the free DOFs, interleaved so that the effective matrix
    ``M/(β dt²) + (1 - α)[γ/(β dt) (C - ∂F/∂V) + K_t]`` is banded (half-bandwidth
    5, or 8 with EI): a modified Newton with the banded Cholesky factor
    (LAPACK ``dpbtrf``/``dpbtrs``) of the tangent at the static state, refreshed
    at the current state only when the residual contracts slowly.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from scipy.linalg.lapack import dpbtrf, dpbtrs

from model.cable import G
from model.dynamics import (
    CableModel,
    SupportMotion,
    banded_matvec,
    damping_banded,
    linear_restoring_force,
    restoring_force,
    segment_stiffness,
    sensor_node_weights,
    tangent_stiffness_banded,
)
from model.errors import ConvergenceError, ModelInputError

METHODS = ("hht", "newmark", "rk4")


@runtime_checkable
class Load(Protocol):
    """External nodal forces ``F(t, U, V)`` (N, 3) [N], U, V from the static state."""

    def force(self, t: float, U: np.ndarray, V: np.ndarray) -> np.ndarray:
        """External nodal forces (N, 3) [N]."""
        ...

    def velocity_jacobian(self, t: float, U: np.ndarray, V: np.ndarray) -> np.ndarray | None:
        """Diagonal ``∂F/∂V`` (N, 3) (≤ 0 for drag), or ``None`` if F does not depend on V."""
        ...


@dataclass(frozen=True, eq=False)
class NodalLoad:
    """Tabulated nodal forces ``F_n`` (nt, N, 3) at times ``t_s`` (nt,), linear in time.

    Held at the first/last sample outside ``[t_s[0], t_s[-1]]``.
    """

    t_s: np.ndarray
    F_n: np.ndarray

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, dtype=float)
        F = np.asarray(self.F_n, dtype=float)
        if t.ndim != 1 or t.size < 1 or np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
            raise ModelInputError("load.t_s", "must be increasing finite times")
        if F.ndim != 3 or F.shape[0] != t.size or F.shape[2] != 3 or not np.all(np.isfinite(F)):
            raise ModelInputError("load.F_n", f"must be finite, shape ({t.size}, N, 3)")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "F_n", F)

    def force(self, t: float, U: np.ndarray, V: np.ndarray) -> np.ndarray:
        """Linear interpolation in time."""
        ts = self.t_s
        if t <= ts[0]:
            return self.F_n[0]
        if t >= ts[-1]:
            return self.F_n[-1]
        i = int(np.searchsorted(ts, t))
        w = (t - ts[i - 1]) / (ts[i] - ts[i - 1])
        return (1.0 - w) * self.F_n[i - 1] + w * self.F_n[i]

    def velocity_jacobian(self, t: float, U: np.ndarray, V: np.ndarray) -> None:
        """Independent of the velocity."""
        return None


class _NoLoad:
    """No external force."""

    def force(self, t: float, U: np.ndarray, V: np.ndarray) -> np.ndarray:
        return np.zeros_like(U)

    def velocity_jacobian(self, t: float, U: np.ndarray, V: np.ndarray) -> None:
        return None


NO_LOAD: Load = _NoLoad()
"""A load that is zero at all times."""


@dataclass(frozen=True, eq=False)
class Response:
    """Time response at the output steps.

    ``U, V, A`` (nt, N, 3) displacement, velocity, acceleration from the static
    state; ``tension_n`` (nt, N-1) segment tensions (static + dynamic);
    ``reaction_lower_n``/``reaction_upper_n`` (nt, 3) forces of the cable on the
    anchorages (segment force + end-node weight - end-node inertia); ``p_m`` (N,)
    node positions; ``newton_iterations`` total (implicit methods),
    ``substeps`` per output step (RK4).
    """

    t_s: np.ndarray
    U: np.ndarray
    V: np.ndarray
    A: np.ndarray
    tension_n: np.ndarray
    reaction_lower_n: np.ndarray
    reaction_upper_n: np.ndarray
    p_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    method: str = ""
    dt_s: float = 0.0
    newton_iterations: int = 0
    tangent_refreshes: int = 0
    substeps: int = 1

    def at(self, s_m: float, quantity: str = "A") -> np.ndarray:
        """``quantity`` ("U", "V" or "A") at distance ``s_m`` along the cable, (nt, 3)."""
        if quantity not in ("U", "V", "A"):
            raise ModelInputError("quantity", f"must be 'U', 'V' or 'A', got {quantity!r}")
        L0 = float(self.p_m[-1])
        N = self.p_m.size
        if isinstance(s_m, bool) or not math.isfinite(s_m) or not 0.0 <= s_m <= L0 + 1e-9:
            raise ModelInputError("s_m", f"must lie on the cable (0..{L0:.3f} m), got {s_m!r}")
        x = min(max(s_m / (L0 / (N - 1)), 0.0), N - 1.0)
        i = min(math.floor(x), N - 2)
        w = x - i
        q = getattr(self, quantity)
        return (1.0 - w) * q[:, i] + w * q[:, i + 1]


def mechanical_energy(model: CableModel, U: np.ndarray, V: np.ndarray) -> float:
    """Kinetic + strain + gravity + bending + damper-spring energy from the static state [J].

    Conserved by the undamped, unforced nonlinear model (fixed anchorages).
    """
    m = model.mass_kg
    ke = 0.5 * float(np.sum(m[:, None] * V * V))
    d0 = np.diff(model.X0, axis=0)
    dU = np.diff(U, axis=0)
    ell0 = np.sqrt(np.einsum("ij,ij->i", d0, d0))
    d = d0 + dU
    ell = np.sqrt(np.einsum("ij,ij->i", d, d))
    dl = (2.0 * np.einsum("ij,ij->i", d0, dU) + np.einsum("ij,ij->i", dU, dU)) / (ell + ell0)
    strain = 0.5 * model.EA_n / model.l0_m * float(np.sum(dl * (ell + ell0 - 2 * model.l0_m)))
    pot = -float(np.sum((model.gravity_n - model.static_residual_n) * U))
    extra = 0.0
    if model.bending is not None:
        u = U.reshape(-1)
        extra += 0.5 * float(u @ (model.bending @ u))
    for node, a, k in zip(model.damper_nodes, model.damper_axes, model.damper_k, strict=True):
        extra += 0.5 * k * float(a @ U[node]) ** 2
    return ke + strain + pot + extra


def _check_initial(model: CableModel, X: np.ndarray | None, name: str) -> np.ndarray:
    if X is None:
        return np.zeros((model.nodes, 3))
    X = np.array(X, dtype=float)
    if X.shape != (model.nodes, 3) or not np.all(np.isfinite(X)):
        raise ModelInputError(name, f"must be finite with shape ({model.nodes}, 3)")
    return X


class _Damping:
    """``C v`` on the free DOFs, diagonal fast path when there is nothing banded."""

    def __init__(self, model: CableModel) -> None:
        self.ab = damping_banded(model)
        kd = self.ab.shape[0] - 1
        self.diagonal = not np.any(self.ab[:kd])
        self.d = self.ab[kd].copy()

    def __call__(self, v: np.ndarray) -> np.ndarray:
        if self.diagonal:
            return self.d * v
        return banded_matvec(self.ab, v)


def simulate(
    model: CableModel,
    load: Load | None,
    duration_s: float,
    *,
    dt_s: float = 0.005,
    method: str = "hht",
    output_every: int = 1,
    U0: np.ndarray | None = None,
    V0: np.ndarray | None = None,
    support: SupportMotion | None = None,
    nonlinear: bool = True,
    progress: Callable[[float], None] | None = None,
    hht_alpha: float = 0.05,
    newton_tol: float = 1e-7,
    max_newton: int = 30,
) -> Response:
    """Integrate the model for ``duration_s`` from ``(U0, V0)`` (default: at rest, static).

    Parameters
    ----------
    model: the assembled model.
    load: external nodal forces, or ``None``.
    duration_s: simulated time [s]; ``round(duration_s / dt_s)`` steps.
    dt_s: time step (implicit) or output step (RK4, split into stable substeps).
    method: ``"hht"``, ``"newmark"`` or ``"rk4"``.
    output_every: keep every k-th step (the initial state is always kept).
    U0, V0: initial displacement/velocity from the static state (N, 3); their
        anchorage rows are overwritten by the support motion (zero if fixed).
    support: prescribed anchorage displacements.
    nonlinear: exact segment stretch (True) or the model linearised about the
        static state (False).
    progress: called with the completed fraction (0..1) about 100 times.
    hht_alpha: HHT α in [0, 1/3] (``"hht"`` only).
    newton_tol: Newton converges when the largest residual is below
        ``newton_tol × m_node g`` (≈ 3e-5 N for the seed's cable).
    max_newton: iterations per step before :class:`ConvergenceError`.
    """
    if method not in METHODS:
        raise ModelInputError("method", f"must be one of {', '.join(METHODS)}, got {method!r}")
    for name, v in (("duration_s", duration_s), ("dt_s", dt_s)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ModelInputError(name, f"must be a finite number > 0, got {v!r}")
    if isinstance(output_every, bool) or not isinstance(output_every, int) or output_every < 1:
        raise ModelInputError("output_every", f"must be an integer >= 1, got {output_every!r}")
    if not 0.0 <= hht_alpha <= 1.0 / 3.0:
        raise ModelInputError("hht_alpha", f"must lie in [0, 1/3], got {hht_alpha!r}")
    n_steps = round(duration_s / dt_s)
    if n_steps < 1:
        raise ModelInputError("duration_s", f"shorter than one step of {dt_s} s")
    if n_steps > 50_000_000:
        raise ModelInputError("dt_s", "too many steps")
    load = NO_LOAD if load is None else load
    if not callable(getattr(load, "force", None)):
        raise ModelInputError("load", "must provide force(t, U, V)")
    U = _check_initial(model, U0, "U0")
    V = _check_initial(model, V0, "V0")
    if support is not None and not isinstance(support, SupportMotion):
        raise ModelInputError("support", "must be a SupportMotion")
    runner = _rk4 if method == "rk4" else _implicit
    alpha = 0.0 if method == "newmark" else hht_alpha
    return runner(
        model,
        load,
        n_steps,
        float(dt_s),
        output_every,
        U,
        V,
        support,
        nonlinear,
        progress,
        alpha=alpha,
        newton_tol=newton_tol,
        max_newton=max_newton,
        method=method,
    )


def _support_state(support: SupportMotion | None, t: float, dt: float):
    """Displacement and acceleration of both anchorages at t."""
    if support is None:
        z = np.zeros(3)
        return z, z, z, z
    lo, up = support.displacement(t)
    lo_m, up_m = support.displacement(t - dt)
    lo_p, up_p = support.displacement(t + dt)
    return lo, up, (lo_p - 2 * lo + lo_m) / dt**2, (up_p - 2 * up + up_m) / dt**2


class _Output:
    def __init__(self, model: CableModel, n_out: int) -> None:
        N = model.nodes
        self.model = model
        self.t = np.zeros(n_out)
        self.U = np.zeros((n_out, N, 3))
        self.V = np.zeros((n_out, N, 3))
        self.A = np.zeros((n_out, N, 3))
        self.T = np.zeros((n_out, N - 1))
        self.k = 0

    def store(self, t, U, V, A, T, a_lo, a_up) -> None:
        k = self.k
        self.t[k] = t
        self.U[k], self.V[k], self.A[k], self.T[k] = U, V, A, T
        self.A[k, 0], self.A[k, -1] = a_lo, a_up
        self.k += 1

    def reactions(self) -> tuple[np.ndarray, np.ndarray]:
        """Forces of the cable on the anchorages: segment force + end weight - end inertia."""
        model, k = self.model, self.k
        sv = model.segment_vectors_m
        U, A, T = self.U[:k], self.A[:k], self.T[:k]
        d0 = sv[0] + U[:, 1] - U[:, 0]
        d1 = sv[-1] + U[:, -1] - U[:, -2]
        d0 /= np.linalg.norm(d0, axis=1)[:, None]
        d1 /= np.linalg.norm(d1, axis=1)[:, None]
        m0, m1 = model.mass_kg[0], model.mass_kg[-1]
        lower = T[:, :1] * d0 + model.gravity_n[0] - m0 * A[:, 0]
        upper = -T[:, -1:] * d1 + model.gravity_n[-1] - m1 * A[:, -1]
        return lower, upper

    def response(self, method: str, dt: float, **extra: Any) -> Response:
        """The stored samples as a :class:`Response` (``extra``: integrator statistics)."""
        k = self.k
        lower, upper = self.reactions()
        return Response(
            t_s=self.t[:k],
            U=self.U[:k],
            V=self.V[:k],
            A=self.A[:k],
            tension_n=self.T[:k],
            reaction_lower_n=lower,
            reaction_upper_n=upper,
            p_m=self.model.p_m,
            method=method,
            dt_s=dt,
            **extra,
        )


def _implicit(
    model: CableModel,
    load: Load,
    n_steps: int,
    dt: float,
    every: int,
    U: np.ndarray,
    V: np.ndarray,
    support: SupportMotion | None,
    nonlinear: bool,
    progress: Callable[[float], None] | None,
    *,
    alpha: float,
    newton_tol: float,
    max_newton: int,
    method: str,
) -> Response:
    N = model.nodes
    gamma = 0.5 + alpha
    beta = 0.25 * (1.0 + alpha) ** 2
    mvec = np.repeat(model.mass_kg[1:-1], 3)
    damp = _Damping(model)
    ks0 = segment_stiffness(model.EA_n, model.l0_m, model.X0)
    # tolerance, floored at the roundoff of the axial forces
    floor = 16 * np.finfo(float).eps * model.EA_n / model.l0_m * model.l0_m * 1.01
    atol = max(newton_tol * float(model.mass_kg[1]) * G, floor)

    sv = model.segment_vectors_m
    e0 = sv / np.linalg.norm(sv, axis=1)[:, None]
    k_ax = model.EA_n / model.l0_m

    def restoring(Uf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if nonlinear:
            return restoring_force(model, Uf)
        F = linear_restoring_force(model, Uf, ks0)
        dU = Uf[1:] - Uf[:-1]
        T = model.segment_tension_n + k_ax * np.einsum("ij,ij->i", e0, dU)
        return F, T

    c1 = 1.0 / (beta * dt * dt)
    c2 = (1.0 - alpha) * gamma / (beta * dt)

    def factor(Ut: np.ndarray | None, jac: np.ndarray | None) -> np.ndarray:
        Kt = tangent_stiffness_banded(model, Ut)
        S = (1.0 - alpha) * Kt + c2 * damp.ab
        kd = S.shape[0] - 1
        S[kd] += c1 * mvec
        if jac is not None:
            S[kd] -= c2 * jac[1:-1].reshape(-1)
        cb, info = dpbtrf(S, lower=0)
        if info != 0:
            raise ConvergenceError(f"effective matrix not positive definite (info={info})")
        return cb

    cb = factor(None, None)
    refreshes = 0

    lo, up, a_lo, a_up = _support_state(support, 0.0, dt)
    U[0], U[-1] = lo, up
    if support is not None:
        V[0] = (support.displacement(dt)[0] - support.displacement(-dt)[0]) / (2 * dt)
        V[-1] = (support.displacement(dt)[1] - support.displacement(-dt)[1]) / (2 * dt)
    else:
        V[0] = V[-1] = 0.0
    Fr, T = restoring(U)
    Fe = np.asarray(load.force(0.0, U, V), dtype=float)
    A = np.zeros((N, 3))
    A[1:-1] = ((Fr + Fe)[1:-1].reshape(-1) - damp(V[1:-1].reshape(-1))).reshape(-1, 3) / (
        mvec.reshape(-1, 3)
    )
    A[0], A[-1] = a_lo, a_up
    n_out = n_steps // every + 1
    out = _Output(model, n_out)
    out.store(0.0, U, V, A, T, a_lo, a_up)
    # old-step part of the HHT residual: α (C v_n - F_r(u_n) - F_n)
    old = alpha * (damp(V[1:-1].reshape(-1)) - (Fr + Fe)[1:-1].reshape(-1))
    iters_total = 0
    report = max(1, n_steps // 100)
    U1 = U.copy()
    V1 = V.copy()
    A1 = A.copy()
    for step in range(1, n_steps + 1):
        t1 = step * dt
        u0 = U[1:-1].reshape(-1)
        v0 = V[1:-1].reshape(-1)
        a0 = A[1:-1].reshape(-1)
        u_pred = u0 + dt * v0 + dt * dt * (0.5 - beta) * a0
        v_pred = v0 + dt * (1.0 - gamma) * a0
        lo, up, a_lo, a_up = _support_state(support, t1, dt)
        U1[0], U1[-1] = lo, up
        if support is not None:
            V1[0] = (U1[0] - U[0]) / dt
            V1[-1] = (U1[-1] - U[-1]) / dt
        u1 = U1[1:-1].reshape(-1)
        v1 = V1[1:-1].reshape(-1)
        a1 = A1[1:-1].reshape(-1)
        a1[:] = a0
        u1[:] = u_pred + beta * dt * dt * a1
        v1[:] = v_pred + gamma * dt * a1
        r_prev = math.inf
        for it in range(1, max_newton + 1):
            Fr, T = restoring(U1)
            Fe = np.asarray(load.force(t1, U1, V1), dtype=float)
            new = damp(v1) - (Fr + Fe)[1:-1].reshape(-1)
            R = mvec * a1 + (1.0 - alpha) * new + old
            rn = float(np.max(np.abs(R)))
            if rn <= atol:
                break
            if it == max_newton:
                raise ConvergenceError(
                    f"Newton did not converge at t = {t1:.6g} s (residual {rn:.3g} N); reduce dt_s"
                )
            if it > 1 and rn > 0.2 * r_prev:
                jac = load.velocity_jacobian(t1, U1, V1)
                cb = factor(U1 if nonlinear else None, None if jac is None else np.asarray(jac))
                refreshes += 1
            r_prev = rn
            du, _ = dpbtrs(cb, R, lower=0)
            u1 -= du
            a1[:] = (u1 - u_pred) * c1
            v1[:] = v_pred + gamma * dt * a1
            iters_total += 1
            if not nonlinear and load.velocity_jacobian(t1, U1, V1) is None and it == 1:
                # linear model and load: one exact solve
                Fr, T = restoring(U1)
                Fe = np.asarray(load.force(t1, U1, V1), dtype=float)
                new = damp(v1) - (Fr + Fe)[1:-1].reshape(-1)
                break
        A1[0], A1[-1] = a_lo, a_up
        old = alpha * new
        U, U1 = U1, U
        V, V1 = V1, V
        A, A1 = A1, A
        if step % every == 0:
            out.store(t1, U, V, A, T, a_lo, a_up)
        if progress is not None and step % report == 0:
            progress(step / n_steps)
    return out.response(method, dt, newton_iterations=iters_total, tangent_refreshes=refreshes)


def rk4_stable_step(model: CableModel) -> float:
    """Largest RK4 step for the undamped chain, 2.785/ω_max, with a Gershgorin bound on ω_max."""
    K = tangent_stiffness_banded(model)
    kd = K.shape[0] - 1
    n = K.shape[1]
    rows = np.abs(K[kd]).copy()
    for k in range(1, kd + 1):
        band = np.abs(K[kd - k, k:])
        rows[:-k] += band
        rows[k:] += band
    mvec = np.repeat(model.mass_kg[1:-1], 3)
    lam = float(np.max(rows / mvec))
    damp = damping_banded(model)
    cmax = float(np.max(np.abs(damp[kd]) / mvec)) if n else 0.0
    return 2.785 / (math.sqrt(lam) + cmax)


def _rk4(
    model: CableModel,
    load: Load,
    n_steps: int,
    dt: float,
    every: int,
    U: np.ndarray,
    V: np.ndarray,
    support: SupportMotion | None,
    nonlinear: bool,
    progress: Callable[[float], None] | None,
    **_: object,
) -> Response:
    mvec3 = model.mass_kg[1:-1, None]
    damp = _Damping(model)
    ks0 = segment_stiffness(model.EA_n, model.l0_m, model.X0)
    n_sub = max(1, math.ceil(dt / (0.9 * rk4_stable_step(model))))
    h = dt / n_sub

    def ends(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        if support is None:
            z = np.zeros(3)
            return z, z, z, z
        lo, up = support.displacement(t)
        lo1, up1 = support.displacement(t + 1e-6)
        lo0, up0 = support.displacement(t - 1e-6)
        return lo, up, (lo1 - lo0) / 2e-6, (up1 - up0) / 2e-6

    def accel(t: float, Uf: np.ndarray, Vf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lo, up, vlo, vup = ends(t)
        Uf[0], Uf[-1] = lo, up
        Vf[0], Vf[-1] = vlo, vup
        if nonlinear:
            Fr, T = restoring_force(model, Uf)
        else:
            Fr, T = linear_restoring_force(model, Uf, ks0), None
        Fe = load.force(t, Uf, Vf)
        Af = np.zeros_like(Uf)
        Af[1:-1] = (Fr[1:-1] + Fe[1:-1] - damp(Vf[1:-1].reshape(-1)).reshape(-1, 3)) / mvec3
        return Af, T

    def tension(Uf: np.ndarray) -> np.ndarray:
        _, T = restoring_force(model, Uf)
        if nonlinear:
            return T
        e0 = np.diff(model.X0, axis=0)
        e0 /= np.linalg.norm(e0, axis=1)[:, None]
        return model.segment_tension_n + model.EA_n / model.l0_m * np.einsum(
            "ij,ij->i", e0, np.diff(Uf, axis=0)
        )

    n_out = n_steps // every + 1
    out = _Output(model, n_out)
    A, _ = accel(0.0, U, V)
    _, _, a_lo, a_up = _support_state(support, 0.0, dt)
    A[0], A[-1] = a_lo, a_up
    out.store(0.0, U, V, A, tension(U), a_lo, a_up)
    report = max(1, n_steps // 100)
    t = 0.0
    for step in range(1, n_steps + 1):
        for sub in range(n_sub):
            t = (step - 1) * dt + sub * h
            k1v, _ = accel(t, U, V)
            k1u = V
            U2, V2 = U + 0.5 * h * k1u, V + 0.5 * h * k1v
            k2v, _ = accel(t + 0.5 * h, U2, V2)
            U3, V3 = U + 0.5 * h * V2, V + 0.5 * h * k2v
            k3v, _ = accel(t + 0.5 * h, U3, V3)
            U4, V4 = U + h * V3, V + h * k3v
            k4v, _ = accel(t + h, U4, V4)
            U = U + h / 6.0 * (k1u + 2 * V2 + 2 * V3 + V4)
            V = V + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        t1 = step * dt
        if step % every == 0:
            A, _ = accel(t1, U, V)
            _lo, _up, a_lo, a_up = _support_state(support, t1, dt)
            A[0], A[-1] = a_lo, a_up
            out.store(t1, U, V, A, tension(U), a_lo, a_up)
        if progress is not None and step % report == 0:
            progress(step / n_steps)
    return out.response("rk4", dt, substeps=n_sub)


__all__ = [
    "METHODS",
    "NO_LOAD",
    "Load",
    "NodalLoad",
    "Response",
    "mechanical_energy",
    "rk4_stable_step",
    "sensor_node_weights",
    "simulate",
]
