"""3D geometrically nonlinear lumped-mass model of a stay cable (seed eqs. 4-7, 31-36).

The cable is a chain of ``N`` nodes (node 0 at the lower anchorage, node
``N-1`` at the upper one) joined by ``N-1`` straight segments of
unstretched length ``l0 = L0/(N-1)``. Each segment carries the exact
(geometrically nonlinear) tension

    T_j = EA (|X_{j+1} - X_j| / l0 - 1),

each interior node the lumped mass ``m l0`` and its weight. About the
static state the tangent stiffness of a segment is

    k_j = EA/l0 e⊗e + T_j/ℓ_j (I - e⊗e) = T_j/ℓ_j I + EA/ℓ_j e⊗e,

(the two forms are equal because ``EA/l0 - EA/ℓ = T/ℓ``), which is exactly
the flux ``H ∂u/∂x + h`` of the seed's eqs. 4-7 with ``h`` from eq. 7,
differenced on the stretched static grid: see :func:`seed_fd_operator` and
``docs/physics.md``.

Free degrees of freedom are the interior nodes, interleaved
``[x1, y1, z1, x2, ...]`` so that every matrix of the model is banded
(half-bandwidth 5, or 8 with bending stiffness). Banded matrices use
LAPACK's upper storage ``ab[kd + i - j, j] = A[i, j]`` (as
:func:`scipy.linalg.cholesky_banded` and :func:`scipy.linalg.eig_banded`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from model.cable import Cable, G
from model.errors import ConvergenceError, ModelInputError
from model.static import StaticState, profile, static_state

# ---------------------------------------------------------------------------
# Dampers
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Damper:
    """A linear damper between one cable node and a fixed point (seed eqs. 34-36).

    The force on the cable node is ``-(k δ + c δ̇) a`` with ``δ = a·U`` the
    elongation of the damper along its unit axis ``a``. The seed writes the
    viscous term as ``c ∂u/∂x``; a dashpot's force is proportional to the
    velocity (∂/∂t) of its end, projected on its axis (erratum, docs/physics.md).

    Attributes
    ----------
    s_m: attachment, distance along the cable from the lower anchorage
        (unstretched), snapped to the nearest node.
    c_ns_per_m: dashpot coefficient [N s/m].
    k_n_per_m: parallel spring [N/m].
    axis: unit vector of the damper's line of action (normalised here).
    anchor_m: fixed end; if given, the axis is the unit vector from the
        node's static position to the anchor.
    """

    s_m: float
    c_ns_per_m: float
    k_n_per_m: float = 0.0
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    anchor_m: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        for name in ("s_m", "c_ns_per_m", "k_n_per_m"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ModelInputError("damper", f"{name} must be a finite number, got {v!r}")
            if v < 0:
                raise ModelInputError("damper", f"{name} must be >= 0, got {v!r}")
        a = np.asarray(self.axis, dtype=float)
        if a.shape != (3,) or not np.all(np.isfinite(a)) or np.linalg.norm(a) == 0:
            raise ModelInputError("damper", f"axis must be a non-zero 3-vector, got {self.axis!r}")
        if self.anchor_m is not None:
            b = np.asarray(self.anchor_m, dtype=float)
            if b.shape != (3,) or not np.all(np.isfinite(b)):
                raise ModelInputError(
                    "damper", f"anchor_m must be a 3-vector, got {self.anchor_m!r}"
                )


_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def parse_damper_spec(spec: str) -> tuple[Damper, ...]:
    """Parse ``"s=METRES,c=NS_PER_M[,k=N_PER_M][,axis=z|y|both]"`` (CONTRACT.md).

    ``axis`` defaults to ``z``; ``both`` gives one damper in ``y`` and one in ``z``
    at the same node, each with the given ``c`` and ``k``.

    Raises
    ------
    ModelInputError
        ``field="damper"`` with the reason, for any malformed spec.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise ModelInputError("damper", "empty damper spec (expected s=METRES,c=NS_PER_M,...)")
    values: dict[str, str] = {}
    for part in spec.split(","):
        part = part.strip()
        if "=" not in part:
            raise ModelInputError("damper", f"{part!r} is not key=value in {spec!r}")
        key, _, val = part.partition("=")
        key, val = key.strip().lower(), val.strip()
        if key not in ("s", "c", "k", "axis"):
            raise ModelInputError("damper", f"unknown key {key!r} in {spec!r} (use s, c, k, axis)")
        if key in values:
            raise ModelInputError("damper", f"key {key!r} given twice in {spec!r}")
        values[key] = val
    for key in ("s", "c"):
        if key not in values:
            raise ModelInputError("damper", f"missing {key}= in {spec!r}")
    nums: dict[str, float] = {}
    for key in ("s", "c", "k"):
        if key in values:
            try:
                nums[key] = float(values[key])
            except ValueError:
                raise ModelInputError(
                    "damper", f"{key}={values[key]!r} is not a number in {spec!r}"
                ) from None
            if not math.isfinite(nums[key]) or nums[key] < 0:
                raise ModelInputError("damper", f"{key} must be finite and >= 0 in {spec!r}")
    axis = values.get("axis", "z").lower()
    if axis == "both":
        axes = [_AXES["y"], _AXES["z"]]
    elif axis in ("y", "z"):
        axes = [_AXES[axis]]
    else:
        raise ModelInputError("damper", f"axis must be z, y or both, got {axis!r}")
    return tuple(
        Damper(s_m=nums["s"], c_ns_per_m=nums["c"], k_n_per_m=nums.get("k", 0.0), axis=a)
        for a in axes
    )


@dataclass(frozen=True)
class SupportMotion:
    """Prescribed displacement of the anchorages (support excitation).

    Displacements are linearly interpolated in time and held at the last
    sample after ``t_s[-1]``. ``None`` keeps that anchorage fixed.
    """

    t_s: np.ndarray
    lower_m: np.ndarray | None = None
    upper_m: np.ndarray | None = None

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, dtype=float)
        if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
            raise ModelInputError("support.t_s", "must be >= 2 increasing finite times")
        for name in ("lower_m", "upper_m"):
            v = getattr(self, name)
            if v is not None:
                v = np.asarray(v, dtype=float)
                if v.shape != (t.size, 3) or not np.all(np.isfinite(v)):
                    raise ModelInputError(f"support.{name}", f"must be finite, shape ({t.size}, 3)")

    def displacement(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) anchorage displacement at time ``t`` [m]."""
        out = []
        for v in (self.lower_m, self.upper_m):
            if v is None:
                out.append(np.zeros(3))
            else:
                v = np.asarray(v, dtype=float)
                tt = np.asarray(self.t_s, dtype=float)
                out.append(np.array([np.interp(t, tt, v[:, k]) for k in range(3)]))
        return out[0], out[1]


# ---------------------------------------------------------------------------
# The assembled model
# ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class CableModel:
    """Lumped-mass model assembled about its own discrete static equilibrium.

    Attributes beyond the published ones: ``l0_m`` segment unstretched length,
    ``EA_n``, ``gravity_n`` (N, 3) nodal weights, ``static_residual_n`` (N, 3)
    the residual of the discrete equilibrium (subtracted in the dynamics so
    that a model at rest stays exactly at rest), ``damper_nodes``,
    ``damper_axes`` (nd, 3), ``damper_c``, ``damper_k``, ``bending`` the
    (3N, 3N) bending stiffness (``None`` without EI), ``static_iterations``,
    ``segment_vectors_m`` (N-1, 3) the static segment vectors (the dynamics
    adds displacement differences to them, which keeps the digits that
    ``X0 + U`` would lose).
    """

    cable: Cable
    nodes: int
    p_m: np.ndarray
    X0: np.ndarray
    mass_kg: np.ndarray
    static: StaticState
    dampers: tuple[Damper, ...]
    EI_nm2: float
    end_rotational_stiffness_nm_per_rad: float
    c_node_kg_per_s: float
    rayleigh_alpha_per_s: float
    rayleigh_beta_s: float
    segment_tension_n: np.ndarray
    l0_m: float
    EA_n: float
    gravity_n: np.ndarray
    static_residual_n: np.ndarray
    damper_nodes: np.ndarray
    damper_axes: np.ndarray
    damper_c: np.ndarray
    damper_k: np.ndarray
    bending: sp.csr_matrix | None
    static_iterations: int
    segment_vectors_m: np.ndarray

    @property
    def n_free(self) -> int:
        """Number of free degrees of freedom, 3 (N - 2)."""
        return 3 * (self.nodes - 2)

    @property
    def half_bandwidth(self) -> int:
        """Upper half-bandwidth of the free-DOF matrices (5, or 8 with bending)."""
        return 8 if self.bending is not None else 5

    @property
    def stretched_length_m(self) -> float:
        """Length of the discrete chain at rest [m]."""
        return float(np.sum(np.linalg.norm(np.diff(self.X0, axis=0), axis=1)))


def segment_state(model: CableModel, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Segment vectors ``d`` (N-1, 3), lengths ``ℓ`` (N-1,) and tensions ``T`` (N-1,).

    ``T_j = EA (ℓ_j / l0 - 1)`` (exact stretch; compression allowed, i.e. no slackening).
    """
    d = X[1:] - X[:-1]
    ell = np.sqrt(np.einsum("ij,ij->i", d, d))
    T = model.EA_n * (ell / model.l0_m - 1.0)
    return d, ell, T


def _chain_forces(EA: float, l0: float, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nodal forces (N, 3) and tensions of the chain from its segment vectors ``d`` (N-1, 3)."""
    ell = np.sqrt(np.einsum("ij,ij->i", d, d))
    T = EA * (ell / l0 - 1.0)
    q = (T / ell)[:, None] * d
    F = np.zeros((d.shape[0] + 1, 3))
    F[:-1] += q
    F[1:] -= q
    return F, T


def segment_stiffness(EA: float, l0: float, X: np.ndarray) -> np.ndarray:
    """Tangent stiffness of every segment, (N-1, 3, 3): EA/l0 e⊗e + T/ℓ (I - e⊗e)."""
    d = X[1:] - X[:-1]
    ell = np.sqrt(np.einsum("ij,ij->i", d, d))
    T = EA * (ell / l0 - 1.0)
    e = d / ell[:, None]
    ee = e[:, :, None] * e[:, None, :]
    geo = (T / ell)[:, None, None]
    return (EA / l0) * ee + geo * (np.eye(3)[None] - ee)


def blocks_to_banded(
    diag: np.ndarray, off: np.ndarray, off2: np.ndarray | None = None, kd: int | None = None
) -> np.ndarray:
    """Upper banded storage of a symmetric block-banded matrix with 3×3 blocks.

    ``diag`` (n, 3, 3) diagonal blocks, ``off`` (n-1, 3, 3) blocks (a, a+1),
    ``off2`` (n-2, 3, 3) blocks (a, a+2) or ``None``.
    """
    n = diag.shape[0]
    if kd is None:
        kd = 8 if off2 is not None else 5
    ab = np.zeros((kd + 1, 3 * n))
    for i in range(3):
        for j in range(3):
            if i <= j:
                ab[kd + i - j, j::3] = diag[:, i, j]
            if n > 1:
                ab[kd + i - j - 3, 3 + j :: 3] = off[:, i, j]
            if off2 is not None and n > 2:
                ab[kd + i - j - 6, 6 + j :: 3] = off2[:, i, j]
    return ab


def sparse_to_banded(A: sp.spmatrix, kd: int) -> np.ndarray:
    """Upper banded storage of a symmetric sparse matrix with half-bandwidth ``kd``."""
    A = sp.csr_matrix(A)
    n = A.shape[0]
    ab = np.zeros((kd + 1, n))
    for k in range(kd + 1):
        ab[kd - k, k:] = A.diagonal(k)
    return ab


def banded_to_sparse(ab: np.ndarray) -> sp.csr_matrix:
    """Symmetric sparse matrix from upper banded storage."""
    kd = ab.shape[0] - 1
    n = ab.shape[1]
    diags, offs = [], []
    for k in range(kd + 1):
        band = ab[kd - k, k:]
        diags.append(band)
        offs.append(k)
        if k:
            diags.append(band)
            offs.append(-k)
    return sp.diags(diags, offs, shape=(n, n), format="csr")


def banded_matvec(ab: np.ndarray, x: np.ndarray) -> np.ndarray:
    """y = A x for symmetric A in upper banded storage."""
    kd = ab.shape[0] - 1
    y = ab[kd] * x
    for k in range(1, kd + 1):
        band = ab[kd - k, k:]
        y[:-k] += band * x[k:]
        y[k:] += band * x[:-k]
    return y


def _tangent_blocks(model: CableModel, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ks = segment_stiffness(model.EA_n, model.l0_m, X)
    return ks[:-1] + ks[1:], -ks[1:-1]


def tangent_stiffness_banded(
    model: CableModel, U: np.ndarray | None = None, *, include_dampers: bool = True
) -> np.ndarray:
    """Tangent stiffness on the free DOFs at displacement ``U`` (banded, kd = 5 or 8).

    Chain tangent (material + geometric) + bending (if EI > 0) + damper springs.
    """
    X = model.X0 if U is None else model.X0 + U
    diag, off = _tangent_blocks(model, X)
    if include_dampers and model.damper_nodes.size:
        for node, a, k in zip(model.damper_nodes, model.damper_axes, model.damper_k, strict=True):
            diag[node - 1] += k * np.outer(a, a)
    kd = model.half_bandwidth
    ab = blocks_to_banded(diag, off, kd=kd)
    if model.bending is not None:
        ab += _bending_banded(model)
    return ab


def _bending_banded(model: CableModel) -> np.ndarray:
    assert model.bending is not None
    n = 3 * model.nodes
    Kb = model.bending[3 : n - 3, 3 : n - 3]
    return sparse_to_banded(Kb, 8)


def restoring_force(model: CableModel, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nodal restoring force (N, 3) at displacement ``U`` from static, and segment tensions.

    ``F(U) = f_chain(X0 + U) + W - r0 - K_b U - Σ k (a·U) a`` where ``r0`` is the
    residual of the discrete static solution, so that ``F(0) = 0`` exactly.
    The bending and damper-spring parts are linear in ``U`` (small rotations).
    """
    # segment vectors from the static ones: no loss of digits in X0 + U
    d = model.segment_vectors_m + (U[1:] - U[:-1])
    F, T = _chain_forces(model.EA_n, model.l0_m, d)
    F += model.gravity_n
    F -= model.static_residual_n
    if model.bending is not None:
        F -= (model.bending @ U.reshape(-1)).reshape(U.shape)
    for node, a, k in zip(model.damper_nodes, model.damper_axes, model.damper_k, strict=True):
        if k:
            F[node] -= k * float(a @ U[node]) * a
    return F, T


def linear_restoring_force(model: CableModel, U: np.ndarray, ks: np.ndarray) -> np.ndarray:
    """``-K0 U`` on all nodes with the static segment stiffness ``ks`` (linearised model)."""
    d = U[1:] - U[:-1]
    q = np.einsum("jab,jb->ja", ks, d)
    F = np.zeros_like(U)
    F[:-1] += q
    F[1:] -= q
    if model.bending is not None:
        F -= (model.bending @ U.reshape(-1)).reshape(U.shape)
    for node, a, k in zip(model.damper_nodes, model.damper_axes, model.damper_k, strict=True):
        if k:
            F[node] -= k * float(a @ U[node]) * a
    return F


# ---------------------------------------------------------------------------
# Bending (finite differences of the curvature on node triplets)
# ---------------------------------------------------------------------------


def _node_tangents(X: np.ndarray) -> np.ndarray:
    d = np.diff(X, axis=0)
    e = d / np.linalg.norm(d, axis=1)[:, None]
    t = np.empty_like(X)
    t[0], t[-1] = e[0], e[-1]
    t[1:-1] = e[:-1] + e[1:]
    return t / np.linalg.norm(t, axis=1)[:, None]


def end_shift_m(EI: float, tension_n: float, k_rot: float) -> float:
    """Far-field shift δ of the pinned point by an end restraint of a tensioned beam.

    Near an end with a rotational spring ``k_rot`` the deflection of a beam
    under tension T is ``w = θ [x - δ (1 - e^{-x/ℓ_b})]``, ``ℓ_b = √(EI/T)``;
    the condition ``EI w''(0) = k_rot w'(0)`` gives
    ``δ = ℓ_b κ/(1 + κ)``, ``κ = k_rot ℓ_b / EI`` (clamped: ``δ = ℓ_b``). Far from
    the end the cable is a string pinned at ``x = δ``: the origin of the
    ``2/ξ`` term of the clamped-end frequency formula.
    """
    if EI <= 0 or k_rot <= 0:
        return 0.0
    lb = math.sqrt(EI / tension_n)
    if math.isinf(k_rot):
        return lb
    kappa = k_rot * lb / EI
    return lb * kappa / (1.0 + kappa)


def _chain_end_shift(l0: float, EI: float, T: float, node: int, k_s: float) -> float:
    """Far-field shift of the chain (string + pinned FD bending) with a spring at ``node``."""
    lb = math.sqrt(EI / T)
    M = node + max(30, math.ceil(12 * lb / l0))
    K = np.zeros((M, M))  # unknowns w_1 .. w_M, w_0 = 0
    for j in range(M):  # segments j -> j+1 (nodes j, j+1), node 0 fixed
        a, b = j - 1, j
        K[b, b] += T / l0
        if a >= 0:
            K[a, a] += T / l0
            K[a, b] -= T / l0
            K[b, a] -= T / l0
    c = EI / l0**3
    st = np.array([1.0, -2.0, 1.0])
    for i in range(1, M):  # curvature at nodes 1..M-1 (pinned: none at node 0 or M)
        idx = [i - 2, i - 1, i]
        for p_, ip in enumerate(idx):
            for q_, iq in enumerate(idx):
                if ip >= 0 and iq >= 0:
                    K[ip, iq] += c * st[p_] * st[q_]
    K[node - 1, node - 1] += k_s
    f = np.zeros(M)
    f[-1] = T  # far-field slope 1
    w = np.linalg.solve(K, f)
    return M * l0 - w[-1]


def matched_end_spring(l0: float, EI: float, T: float, k_rot: float) -> tuple[int, float]:
    """Node and transverse spring that give the chain the exact far-field end shift.

    The clamped boundary layer ``ℓ_b = √(EI/T)`` (0.3 m for the seed's cable at
    EI = 2.5e5 N m²) is shorter than a segment at 101 nodes, so a ghost-node FD
    of the clamped end under-estimates its stiffening (by ≈ 45 % at 101 nodes).
    Instead, a transverse spring at the first node ``k`` with ``k l0 > δ`` is
    chosen (by root finding on a local static problem of the same discrete
    chain) so that the chain's far field is pinned at exactly
    :func:`end_shift_m`'s ``δ``. Returns ``(node, k_s)``; ``(1, 0.0)`` when pinned.
    """
    delta = end_shift_m(EI, T, k_rot)
    if delta <= 0:
        return 1, 0.0
    node = 1
    while _chain_end_shift(l0, EI, T, node, 1e6 * T / l0) < 1.02 * delta:
        node += 1
    lo, hi = 0.0, T / l0
    while _chain_end_shift(l0, EI, T, node, hi) < delta:
        hi *= 4.0
    from scipy.optimize import brentq

    k_s = brentq(lambda k: _chain_end_shift(l0, EI, T, node, k) - delta, lo, hi, xtol=1e-9 * hi)
    return node, float(k_s)


def bending_stiffness(
    X0: np.ndarray,
    l0: float,
    EI: float,
    k_rot: float,
    end_tension_n: tuple[float, float] | None = None,
) -> sp.csr_matrix:
    """Bending stiffness (3N, 3N) of the chain about ``X0``.

    Energy ``½ EI Σ_i l0 κ_iᵀ P_i κ_i`` with the FD curvature
    ``κ_i = (U_{i+1} - 2U_i + U_{i-1}) / l0²`` at interior nodes, ``P_i`` the
    projector normal to the static tangent (bending acts on transverse motion
    only); no curvature at the end nodes (pinned). An end rotational restraint
    ``k_rot`` (``inf`` = clamped) adds at each end the transverse spring of
    :func:`matched_end_spring` (with that end's tension), which reproduces the
    exact far-field effect of the restraint's boundary layer at any mesh size.
    """
    N = X0.shape[0]
    t = _node_tangents(X0)
    P = np.eye(3)[None] - t[:, :, None] * t[:, None, :]
    scale = EI / l0**3
    st = np.array([1.0, -2.0, 1.0])
    i = np.arange(1, N - 1)
    nodes = np.stack([i - 1, i, i + 1], axis=1)  # (n, 3)
    coef = scale * st[:, None] * st[None, :]  # (3, 3) a, b
    # block (a, b) of triplet i: coef[a, b] * P[i]; entries (3 na + r, 3 nb + c)
    r = np.arange(3)
    rows = 3 * nodes[:, :, None, None, None] + r[None, None, None, :, None]
    cols = 3 * nodes[:, None, :, None, None] + r[None, None, None, None, :]
    vals = coef[None, :, :, None, None] * P[i][:, None, None, :, :]
    rows = np.broadcast_to(rows, vals.shape).ravel()
    cols = np.broadcast_to(cols, vals.shape).ravel()
    vals = vals.ravel()
    K = sp.csr_matrix((vals, (rows, cols)), shape=(3 * N, 3 * N))
    if k_rot > 0:
        if end_tension_n is None:
            raise ModelInputError("end_tension_n", "needed for an end rotational restraint")
        extra = sp.lil_matrix((3 * N, 3 * N))
        for end, T in ((0, end_tension_n[0]), (N - 1, end_tension_n[1])):
            k, k_s = matched_end_spring(l0, EI, T, k_rot)
            if k >= N // 2:
                raise ModelInputError(
                    "nodes", "too few nodes for the end restraint's boundary layer"
                )
            node = k if end == 0 else N - 1 - k
            extra[3 * node : 3 * node + 3, 3 * node : 3 * node + 3] = k_s * P[node]
        K = K + extra.tocsr()
    return K


# ---------------------------------------------------------------------------
# Building the model
# ---------------------------------------------------------------------------


def _solve_discrete_static(
    EA: float, l0: float, X: np.ndarray, gravity: np.ndarray, *, max_iter: int = 30
) -> tuple[np.ndarray, np.ndarray, int]:
    """Newton on ``f_chain(X) + W = 0`` at the free nodes, from the catenary at the nodes."""
    X = X.copy()
    N = X.shape[0]
    # residual tolerance: 1e-6 of a nodal weight, floored at the roundoff of the axial forces
    scale = float(np.max(np.abs(X))) / l0
    tol = max(1e-6 * float(np.max(np.abs(gravity))), 16 * np.finfo(float).eps * EA * scale)
    for it in range(1, max_iter + 1):
        F, _ = _chain_forces(EA, l0, np.diff(X, axis=0))
        res = F + gravity
        res[0] = res[-1] = 0.0
        if float(np.max(np.abs(res))) < tol:
            return X, res, it - 1
        ks = segment_stiffness(EA, l0, X)
        ab = blocks_to_banded(ks[:-1] + ks[1:], -ks[1:-1])
        try:
            cb = sla.cholesky_banded(ab, lower=False)
        except np.linalg.LinAlgError:
            raise ConvergenceError("discrete static equilibrium: tangent not positive") from None
        dx = sla.cho_solve_banded((cb, False), res[1:-1].reshape(-1))
        X[1:-1] += dx.reshape(N - 2, 3)
    raise ConvergenceError("discrete static equilibrium did not converge")


def build_model(
    cable: Cable,
    *,
    nodes: int | None = None,
    dampers: Sequence[Damper] = (),
    m_kg_per_m: float | None = None,
    EI_nm2: float | None = None,
    end_rotational_stiffness_nm_per_rad: float = 0.0,
    temperature_delta_k: float = 0.0,
    c_node_kg_per_s: float | None = None,
    rayleigh_alpha_per_s: float = 0.0,
    rayleigh_beta_s: float = 0.0,
) -> CableModel:
    """Assemble the lumped-mass model about its own discrete static equilibrium.

    Parameters
    ----------
    cable: the cable (SI).
    nodes: number of nodes, anchorages included (default ``cable.nodes``).
    dampers: dampers (snapped to the nearest interior node).
    m_kg_per_m: override of the mass per unstretched length.
    EI_nm2: bending stiffness (default ``cable.EI_nm2``).
    end_rotational_stiffness_nm_per_rad: 0 pinned, ``math.inf`` clamped, else a
        rotational spring at both ends (only meaningful with EI > 0).
    temperature_delta_k: uniform heating of the cable relative to rigid
        anchorages: ``L0 -> L0 (1 + α ΔT)`` at constant total mass; static state re-solved.
    c_node_kg_per_s: the seed's nodal dashpot (default ``cable.c_node_kg_per_s``).
    rayleigh_alpha_per_s, rayleigh_beta_s: Rayleigh damping ``α M + β K``.

    Notes
    -----
    The static state is the elastic catenary (seed eqs. 2-3) for the model's
    cable; the nodes are placed on it at ``p_j = j l0`` and moved to the exact
    equilibrium of the chain by Newton (the two differ by O(l0²)).
    """
    if nodes is None:
        nodes = cable.nodes
    if isinstance(nodes, bool) or not isinstance(nodes, (int, np.integer)) or nodes < 5:
        raise ModelInputError("nodes", f"must be an integer >= 5, got {nodes!r}")
    nodes = int(nodes)
    if nodes > 20001:
        raise ModelInputError("nodes", f"at most 20001 nodes, got {nodes}")
    for name, v in (
        ("m_kg_per_m", m_kg_per_m),
        ("EI_nm2", EI_nm2),
        ("c_node_kg_per_s", c_node_kg_per_s),
    ):
        if v is not None and (isinstance(v, bool) or not math.isfinite(v) or v < 0):
            raise ModelInputError(name, f"must be a finite number >= 0, got {v!r}")
    if m_kg_per_m is not None and m_kg_per_m <= 0:
        raise ModelInputError("m_kg_per_m", f"must be > 0, got {m_kg_per_m!r}")
    k_rot = float(end_rotational_stiffness_nm_per_rad)
    if math.isnan(k_rot) or k_rot < 0:
        raise ModelInputError(
            "end_rotational_stiffness_nm_per_rad", f"must be >= 0 (inf = clamped), got {k_rot!r}"
        )
    for name, v in (
        ("rayleigh_alpha_per_s", rayleigh_alpha_per_s),
        ("rayleigh_beta_s", rayleigh_beta_s),
        ("temperature_delta_k", temperature_delta_k),
    ):
        if not math.isfinite(v):
            raise ModelInputError(name, f"must be finite, got {v!r}")
    if rayleigh_alpha_per_s < 0 or rayleigh_beta_s < 0:
        raise ModelInputError("rayleigh", "Rayleigh coefficients must be >= 0")

    base = cable if m_kg_per_m is None else cable.with_(m_kg_per_m=float(m_kg_per_m))
    eff = base
    if temperature_delta_k:
        grow = 1.0 + base.alpha_per_k * temperature_delta_k
        if grow <= 0.5:
            raise ModelInputError("temperature_delta_k", f"unphysical expansion {grow}")
        eff = base.with_(L0_m=base.L0_m * grow, m_kg_per_m=base.m_kg_per_m / grow)
    st = static_state(eff)
    EA = eff.EA_n
    l0 = eff.L0_m / (nodes - 1)
    p = np.linspace(0.0, eff.L0_m, nodes)
    prof = profile(st, p)
    X = np.column_stack([prof.x_m, prof.y_m, np.zeros(nodes)])
    X[0] = (0.0, 0.0, 0.0)
    X[-1] = (eff.L_m, eff.R_m, 0.0)
    mass = np.full(nodes, eff.m_kg_per_m * l0)
    mass[0] = mass[-1] = 0.5 * eff.m_kg_per_m * l0
    gravity = np.zeros((nodes, 3))
    gravity[:, 1] = -mass * G
    X0, res, its = _solve_discrete_static(EA, l0, X, gravity)
    _, _, T = _segment_state_raw(EA, l0, X0)

    EI = base.EI_nm2 if EI_nm2 is None else float(EI_nm2)
    bending = bending_stiffness(X0, l0, EI, k_rot, (float(T[0]), float(T[-1]))) if EI > 0 else None

    dnodes, daxes, dc, dk = [], [], [], []
    for dmp in dampers:
        if not isinstance(dmp, Damper):
            raise ModelInputError("damper", f"expected a Damper, got {type(dmp).__name__}")
        if not 0.0 < dmp.s_m < eff.L0_m:
            raise ModelInputError(
                "damper", f"s={dmp.s_m} m must lie strictly inside the cable (0..{eff.L0_m:.3f} m)"
            )
        node = round(dmp.s_m / l0)
        if node <= 0 or node >= nodes - 1:
            raise ModelInputError(
                "damper",
                f"s={dmp.s_m} m snaps to an anchorage node with {nodes} nodes "
                f"(segment {l0:.3f} m): move it inside or use more nodes",
            )
        if dmp.anchor_m is not None:
            a = np.asarray(dmp.anchor_m, dtype=float) - X0[node]
            if np.linalg.norm(a) == 0:
                raise ModelInputError("damper", "anchor coincides with the cable node")
        else:
            a = np.asarray(dmp.axis, dtype=float)
        dnodes.append(node)
        daxes.append(a / np.linalg.norm(a))
        dc.append(float(dmp.c_ns_per_m))
        dk.append(float(dmp.k_n_per_m))

    return CableModel(
        cable=base,
        nodes=nodes,
        p_m=p,
        X0=X0,
        mass_kg=mass,
        static=st,
        dampers=tuple(dampers),
        EI_nm2=EI,
        end_rotational_stiffness_nm_per_rad=k_rot,
        c_node_kg_per_s=base.c_node_kg_per_s if c_node_kg_per_s is None else float(c_node_kg_per_s),
        rayleigh_alpha_per_s=float(rayleigh_alpha_per_s),
        rayleigh_beta_s=float(rayleigh_beta_s),
        segment_tension_n=T,
        l0_m=l0,
        EA_n=EA,
        gravity_n=gravity,
        static_residual_n=res,
        damper_nodes=np.asarray(dnodes, dtype=int),
        damper_axes=np.asarray(daxes, dtype=float).reshape(-1, 3),
        damper_c=np.asarray(dc, dtype=float),
        damper_k=np.asarray(dk, dtype=float),
        bending=bending,
        static_iterations=its,
        segment_vectors_m=np.diff(X0, axis=0),
    )


def _segment_state_raw(
    EA: float, l0: float, X: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    d = X[1:] - X[:-1]
    ell = np.sqrt(np.einsum("ij,ij->i", d, d))
    return d, ell, EA * (ell / l0 - 1.0)


# ---------------------------------------------------------------------------
# Linearised matrices
# ---------------------------------------------------------------------------


def damping_banded(model: CableModel, K_struct_ab: np.ndarray | None = None) -> np.ndarray:
    """Damping matrix on the free DOFs (banded): c_node I + α M + β K + dampers' dashpots.

    ``K`` in the Rayleigh term is the structural tangent (chain + bending, no damper springs).
    """
    kd = model.half_bandwidth
    n = model.n_free
    ab = np.zeros((kd + 1, n))
    mvec = np.repeat(model.mass_kg[1:-1], 3)
    ab[kd] += model.c_node_kg_per_s + model.rayleigh_alpha_per_s * mvec
    if model.rayleigh_beta_s:
        if K_struct_ab is None:
            K_struct_ab = tangent_stiffness_banded(model, include_dampers=False)
        ab += model.rayleigh_beta_s * K_struct_ab
    for node, a, c in zip(model.damper_nodes, model.damper_axes, model.damper_c, strict=True):
        blk = c * np.outer(a, a)
        base = 3 * (node - 1)
        for i in range(3):
            for j in range(i, 3):
                ab[kd + i - j, base + j] += blk[i, j]
    return ab


def is_classically_damped(model: CableModel) -> bool:
    """True when the damping is proportional (nodal dashpot, Rayleigh): real modes are exact.

    All free nodes carry the same mass, so ``c_node I`` is mass-proportional.
    """
    if np.any(model.damper_c > 0):
        return False
    return not (np.any(model.damper_k > 0) and model.rayleigh_beta_s > 0)


def linearised_matrices(model: CableModel) -> tuple[sp.csr_matrix, sp.csr_matrix, sp.csr_matrix]:
    """``M, C, K`` on the free DOFs (3(N-2) square, sparse CSR, interleaved x, y, z per node).

    ``M ü + C u̇ + K u = f`` is the linearisation of the model about its static state.
    """
    K_struct = tangent_stiffness_banded(model, include_dampers=False)
    K = tangent_stiffness_banded(model)
    C = damping_banded(model, K_struct)
    M = sp.diags(np.repeat(model.mass_kg[1:-1], 3), format="csr")
    return M, banded_to_sparse(C), banded_to_sparse(K)


def sensor_node_weights(model: CableModel, s_m: float) -> tuple[int, int, float]:
    """Interpolation at distance ``s_m`` (unstretched, from the lower anchorage).

    Returns ``(i, j, w)``: the quantity at ``s_m`` is ``(1 - w) q_i + w q_j`` with ``j = i + 1``.
    """
    L0 = model.p_m[-1]
    if isinstance(s_m, bool) or not math.isfinite(s_m) or not 0.0 <= s_m <= L0 + 1e-9:
        raise ModelInputError("s_m", f"must lie on the cable (0..{L0:.3f} m), got {s_m!r}")
    x = min(max(s_m / model.l0_m, 0.0), model.nodes - 1.0)
    i = min(math.floor(x), model.nodes - 2)
    return i, i + 1, float(x - i)


# ---------------------------------------------------------------------------
# The seed's finite-difference operator (eqs. 4-7), built independently
# ---------------------------------------------------------------------------


def seed_fd_operator(
    model: CableModel, *, geometry: str = "chain", mass: str = "stretched"
) -> tuple[np.ndarray, sp.csr_matrix]:
    """Finite-difference form of the seed's linear eqs. 4-7, on the model's free DOFs.

    At node j, with half-steps ``Δx_{j±½}``,
    ``(1/√(1+y'²)) [Φ_{j+½} - Φ_{j-½}] / Δx̄_j = m ü_j`` with the flux vector
    ``Φ = H ΔU/Δx + h (1, y', z')``, ``h = EA/(1+y'²+z'²)^{3/2} (Δu + y'Δw + z'Δv)/Δx``
    (eq. 7). Multiplying by ``Δs̄_j = √(1+y'²) Δx̄_j`` gives the nodal form
    ``M_j ü_j = Φ_{j+½} - Φ_{j-½}`` with ``M_j = m Δs̄_j``.

    Parameters
    ----------
    geometry: ``"chain"`` uses the discrete static positions (Δx, Δy of each
        segment and the segment's horizontal force as ``H``); ``"catenary"``
        uses the continuous profile (eqs. 12, 16-18) at the nodes and at the
        segment midpoints, independently of the chain.
    mass: ``"stretched"``: ``m`` per stretched length ``m L0/S`` times the
        stretched arc ``Δs̄`` (= ``m l0`` per node, mass conservation);
        ``"unstretched"``: the seed's m per unstretched length times ``Δs̄``.

    Returns
    -------
    mass vector (3(N-2),) and stiffness (sparse, 3(N-2) square).
    """
    N = model.nodes
    cab = model.static.cable
    if geometry == "chain":
        X = model.X0
        dx = np.diff(X[:, 0])
        dy = np.diff(X[:, 1])
        slope = dy / dx
        _, ell, T = segment_state(model, X)
        H = T * dx / ell  # horizontal force of each segment (constant up to roundoff)
    elif geometry == "catenary":
        prof = profile(model.static, model.p_m)
        pm = 0.5 * (model.p_m[1:] + model.p_m[:-1])
        pmid = profile(model.static, pm)
        dx = np.diff(prof.x_m)
        slope = pmid.dydx
        H = np.full(N - 1, model.static.H_n)
    else:
        raise ModelInputError("geometry", "must be 'chain' or 'catenary'")
    ds_dx = np.sqrt(1.0 + slope**2)
    EA = cab.EA_n
    # flux per segment: Φ = [H/Δx I + EA/(ds/dx)^3 /Δx g gᵀ] ΔU, g = (1, y', 0)
    g = np.column_stack([np.ones(N - 1), slope, np.zeros(N - 1)])
    kseg = (H / dx)[:, None, None] * np.eye(3)[None] + (EA / ds_dx**3 / dx)[:, None, None] * (
        g[:, :, None] * g[:, None, :]
    )
    ab = blocks_to_banded(kseg[:-1] + kseg[1:], -kseg[1:-1])
    K = banded_to_sparse(ab)
    ds = dx * ds_dx  # stretched arc length of each segment
    if mass == "stretched":
        S = float(np.sum(ds))
        m_s = cab.m_kg_per_m * cab.L0_m / S
    elif mass == "unstretched":
        m_s = cab.m_kg_per_m
    else:
        raise ModelInputError("mass", "must be 'stretched' or 'unstretched'")
    Mj = m_s * 0.5 * (ds[:-1] + ds[1:])
    return np.repeat(Mj, 3), K


__all__ = [
    "CableModel",
    "Damper",
    "SupportMotion",
    "banded_matvec",
    "banded_to_sparse",
    "bending_stiffness",
    "blocks_to_banded",
    "build_model",
    "damping_banded",
    "end_shift_m",
    "is_classically_damped",
    "linear_restoring_force",
    "linearised_matrices",
    "matched_end_spring",
    "parse_damper_spec",
    "restoring_force",
    "seed_fd_operator",
    "segment_state",
    "segment_stiffness",
    "sensor_node_weights",
    "sparse_to_banded",
    "tangent_stiffness_banded",
]
