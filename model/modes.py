"""Linearised modes of the cable model about its static state (real and complex).

Undamped or proportionally damped models (nodal dashpot, Rayleigh terms):
the symmetric banded problem ``M^{-1/2} K M^{-1/2} ψ = ω² ψ`` is solved for
its lowest eigenvalues only (LAPACK ``dsbevx`` through
:func:`scipy.linalg.eig_banded`); the modal damping of proportional damping
is exact: ``ζ = (c_node/m_node + α)/(2ω) + β ω/2``.

Non-proportional damping (dampers): the state-space eigenproblem
``[[0, I], [-M⁻¹K, -M⁻¹C]]`` is solved by shift-invert Arnoldi about 0
(ARPACK), whose operator ``A⁻¹`` needs one banded Cholesky solve with
``K`` per application: the low complex modes exactly, in O(n) per
iteration; when no damper couples z with x-y the two planes are solved
apart. Frequencies are damped frequencies ``Im λ / 2π``, damping ratios
``-Re λ / |λ|``; overdamped (real) roots are not modes and are left out.

Modes are classified by the mass-weighted share of their motion: ``out``
(z-dominant) or ``in`` (x-y plane); in-plane modes whose motion is mainly
along the cable (axial modes, ≳ 25 Hz for the seed's cable) are left out.
``n`` counts modes within their plane by frequency; ``symmetric`` is the
sign of the correlation of the transverse shape with its mirror image about
mid-cable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from model.cable import Cable
from model.dynamics import (
    CableModel,
    banded_matvec,
    banded_to_sparse,
    build_model,
    damping_banded,
    is_classically_damped,
    sparse_to_banded,
    tangent_stiffness_banded,
)
from model.errors import ConvergenceError, ModelInputError
from model.static import StaticState

PLANES = ("in", "out")

DENSE_BANDED_MAX_DOF = 700
"""Above this many free DOFs, shift-invert Lanczos replaces LAPACK's dsbevx (O(n³) vectors)."""


@dataclass(frozen=True, eq=False)
class Mode:
    """One mode: ``n`` within its ``plane``, frequency, damping ratio, symmetry, shape.

    ``shape`` (N, 3) includes the anchorages (zero); real when the damping is
    proportional, complex otherwise; scaled so that its largest component is 1
    (real, positive).
    """

    n: int
    plane: str
    frequency_hz: float
    damping_ratio: float
    symmetric: bool
    shape: np.ndarray

    @property
    def pole(self) -> complex:
        """The eigenvalue ``λ = ω(−ζ + i sqrt(1 − ζ²))`` [1/s], with
        ``ω = 2π frequency_hz / sqrt(1 − ζ²)`` (``frequency_hz`` is the damped one)."""
        s = math.sqrt(1.0 - self.damping_ratio**2)
        w = 2.0 * math.pi * self.frequency_hz / s
        return complex(-self.damping_ratio * w, w * s)

    def to_dict(self) -> dict[str, Any]:
        """The CONTRACT form ``{"n", "plane", "frequency_hz", "damping_ratio", "symmetric"}``."""
        return {
            "n": self.n,
            "plane": self.plane,
            "frequency_hz": self.frequency_hz,
            "damping_ratio": self.damping_ratio,
            "symmetric": self.symmetric,
        }


@dataclass(frozen=True, eq=False)
class Modes:
    """The modes of a model, ``n_modes`` per plane, sorted by plane then ``n``."""

    modes: tuple[Mode, ...]
    static: StaticState
    nodes: int

    def _plane(self, plane: str) -> list[Mode]:
        if plane not in PLANES:
            raise ModelInputError("plane", f"must be 'in' or 'out', got {plane!r}")
        return sorted((m for m in self.modes if m.plane == plane), key=lambda m: m.n)

    def frequencies(self, plane: str) -> np.ndarray:
        """Frequencies [Hz] of ``plane``'s modes, sorted by ``n``."""
        return np.array([m.frequency_hz for m in self._plane(plane)])

    def damping(self, plane: str) -> np.ndarray:
        """Damping ratios of ``plane``'s modes, sorted by ``n``."""
        return np.array([m.damping_ratio for m in self._plane(plane)])

    def mode(self, plane: str, n: int) -> Mode:
        """Mode ``n`` of ``plane``."""
        for m in self._plane(plane):
            if m.n == n:
                return m
        raise ModelInputError("n", f"no mode {n} in plane {plane!r}")


def _full_shape(model: CableModel, vec: np.ndarray) -> np.ndarray:
    shape = np.zeros((model.nodes, 3), dtype=vec.dtype)
    shape[1:-1] = vec.reshape(-1, 3)
    return shape


def _normalise(shape: np.ndarray) -> np.ndarray:
    k = int(np.argmax(np.abs(shape)))
    ref = shape.reshape(-1)[k]
    return shape / ref


def _classify(model: CableModel, shape: np.ndarray, tangents: np.ndarray) -> tuple[str, bool]:
    """Plane ('in', 'out' or 'axial') and symmetry of a shape (N, 3)."""
    m = model.mass_kg
    a2 = np.abs(shape) ** 2
    e_z = float(np.sum(m * a2[:, 2]))
    e_xy = float(np.sum(m * (a2[:, 0] + a2[:, 1])))
    if e_z >= e_xy:
        plane = "out"
        q = shape[:, 2]
    else:
        along = np.einsum("ij,ij->i", shape[:, :2], tangents[:, :2])
        normal = shape[:, 1] * tangents[:, 0] - shape[:, 0] * tangents[:, 1]
        if float(np.sum(m * np.abs(along) ** 2)) > float(np.sum(m * np.abs(normal) ** 2)):
            return "axial", False
        plane, q = "in", normal
    corr = float(np.real(np.sum(q * np.conj(q[::-1]))))
    return plane, corr > 0


def _tangents(model: CableModel) -> np.ndarray:
    d = np.diff(model.X0, axis=0)
    e = d / np.linalg.norm(d, axis=1)[:, None]
    t = np.empty_like(model.X0)
    t[0], t[-1] = e[0], e[-1]
    t[1:-1] = e[:-1] + e[1:]
    return t / np.linalg.norm(t, axis=1)[:, None]


def _assign(
    model: CableModel,
    n_modes: int,
    cand: list[tuple[float, float, np.ndarray]],
) -> tuple[list[Mode], dict[str, int]]:
    tang = _tangents(model)
    counts = {"in": 0, "out": 0}
    out: list[Mode] = []
    for f, z, vec in sorted(cand, key=lambda c: c[0]):
        shape = _normalise(_full_shape(model, vec))
        if not np.iscomplexobj(vec):
            shape = shape.real
        plane, sym = _classify(model, shape, tang)
        if plane == "axial":
            continue
        counts[plane] += 1
        if counts[plane] <= n_modes:
            out.append(Mode(counts[plane], plane, float(f), float(z), bool(sym), shape))
    return out, counts


def _undamped(model: CableModel, n_modes: int) -> list[Mode]:
    n = model.n_free
    K = tangent_stiffness_banded(model)
    kd = K.shape[0] - 1
    s = 1.0 / np.sqrt(np.repeat(model.mass_kg[1:-1], 3))
    A = K.copy()
    for k in range(kd + 1):
        A[kd - k, k:] *= s[k:] * s[: n - k]
    classical = is_classically_damped(model)
    m_node = float(model.mass_kg[1])
    a_eff = model.c_node_kg_per_s / m_node + model.rayleigh_alpha_per_s
    b_eff = model.rayleigh_beta_s
    want = min(2 * n_modes + 4, n)
    factor = None
    while True:
        if n <= DENSE_BANDED_MAX_DOF:
            w2, psi = sla.eig_banded(A, lower=False, select="i", select_range=(0, want - 1))
        else:
            if factor is None:
                try:
                    factor = sla.cholesky_banded(A, lower=False)
                except np.linalg.LinAlgError:
                    raise ConvergenceError(
                        "linearised stiffness is not positive definite"
                    ) from None
            w2, psi = _lanczos_lowest(A, factor, want)
        if np.any(w2 <= 0):
            raise ConvergenceError("linearised stiffness is not positive definite")
        omega = np.sqrt(w2)
        cand = []
        for k in range(w2.size):
            z = (a_eff / (2 * omega[k]) + b_eff * omega[k] / 2) if classical else 0.0
            f = omega[k] * math.sqrt(max(1.0 - z * z, 0.0)) / (2 * math.pi)
            if z >= 1.0:
                continue  # overdamped: no oscillatory mode
            cand.append((f, z, s * psi[:, k]))
        found, counts = _assign(model, n_modes, cand)
        if min(counts.values()) >= n_modes or want >= n:
            return found
        want = min(2 * want, n)


def _lanczos_lowest(A: np.ndarray, factor: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Lowest ``k`` eigenpairs of banded SPD ``A`` by shift-invert Lanczos about 0."""
    n = A.shape[1]
    op = spla.LinearOperator((n, n), matvec=lambda v: banded_matvec(A, np.ravel(v)), dtype=float)
    inv = spla.LinearOperator(
        (n, n),
        matvec=lambda v: sla.cho_solve_banded((factor, False), np.ravel(v), check_finite=False),
        dtype=float,
    )
    w2, psi = spla.eigsh(op, k=min(k, n - 1), sigma=0.0, OPinv=inv, which="LM", tol=1e-13)
    order = np.argsort(w2)
    return w2[order], psi[:, order]


def _state_space_lowest(
    K: sp.csr_matrix, C: sp.csr_matrix, mvec: np.ndarray, k_pairs: int
) -> tuple[np.ndarray, np.ndarray]:
    """Lowest ``k_pairs`` oscillatory eigenpairs of ``λ² M + λ C + K`` (Im λ > 0).

    Shift-invert Arnoldi about 0 on the state-space form; ``A⁻¹`` costs one
    banded Cholesky solve with ``K``. Dense ``eig`` when most of the spectrum
    is wanted or ARPACK fails.
    """
    n = K.shape[0]
    coo = K.tocoo()
    kd = int(np.max(coo.col - coo.row)) if coo.nnz else 0
    try:
        cK = sla.cholesky_banded(sparse_to_banded(K, kd), lower=False)
    except np.linalg.LinAlgError:
        raise ConvergenceError("linearised stiffness is not positive definite") from None

    def apply_inverse(v: np.ndarray) -> np.ndarray:
        v1, v2 = v[:n], v[n:]
        x1 = -sla.cho_solve_banded((cK, False), C @ v1 + mvec * v2, check_finite=False)
        return np.concatenate([x1, v1])

    k = min(2 * k_pairs, 2 * n - 2)
    lam = vecs = None
    if k < n:
        op = spla.LinearOperator((2 * n, 2 * n), matvec=apply_inverse, dtype=float)
        try:
            mu, vecs = spla.eigs(
                op, k=k, which="LM", ncv=min(2 * n, max(2 * k + 1, k + 40)), tol=1e-11
            )
            lam = 1.0 / mu
        except spla.ArpackNoConvergence:  # pragma: no cover - dense fallback below
            lam = None
    if lam is None:
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -K.toarray() / mvec[:, None]
        A[n:, n:] = -C.toarray() / mvec[:, None]
        lam, vecs = np.linalg.eig(A)
    keep = lam.imag > 1e-9 * np.abs(lam)
    lam, vecs = lam[keep], vecs[:n, keep]
    order = np.argsort(np.abs(lam))
    return lam[order], vecs[:, order]


def _decoupled(model: CableModel) -> bool:
    """True when no damper couples z with x-y (the static state lies in the x-y plane)."""
    for a in model.damper_axes:
        if abs(a[2]) > 0 and (abs(a[0]) > 0 or abs(a[1]) > 0):
            return False
    return True


def _complex(model: CableModel, n_modes: int) -> list[Mode]:
    n = model.n_free
    K_struct = tangent_stiffness_banded(model, include_dampers=False)
    K = banded_to_sparse(tangent_stiffness_banded(model))
    C = banded_to_sparse(damping_banded(model, K_struct))
    mvec = np.repeat(model.mass_kg[1:-1], 3)
    allidx = np.arange(n)
    if _decoupled(model):
        # out-of-plane and in-plane problems are independent: solve them apart
        # (no near-degenerate pairs across the planes, smaller Arnoldi problems)
        groups = [
            [allidx[2::3], ("out",), n_modes + 2],
            [np.sort(np.concatenate([allidx[0::3], allidx[1::3]])), ("in",), n_modes + 4],
        ]
    else:
        groups = [[allidx, ("in", "out"), 2 * n_modes + 4]]
    results: list[list | None] = [None] * len(groups)
    while True:
        for g, (idx, _, want) in enumerate(groups):
            if results[g] is not None:
                continue
            lam, vecs = _state_space_lowest(
                K[idx][:, idx], C[idx][:, idx], mvec[idx], min(want, idx.size - 1)
            )
            cand = []
            for j in range(lam.size):
                zeta = -lam[j].real / abs(lam[j])
                zeta = 0.0 if abs(zeta) < 1e-12 else zeta  # roundoff of undamped modes
                full = np.zeros(n, dtype=complex)
                full[idx] = vecs[:, j]
                cand.append((lam[j].imag / (2 * math.pi), zeta, full))
            results[g] = cand
        found, counts = _assign(model, n_modes, [c for r in results for c in r])
        short = False
        for g, (idx, planes, want) in enumerate(groups):
            if any(counts[p] < n_modes for p in planes) and want < idx.size - 1:
                groups[g][2] = min(2 * want, idx.size - 1)
                results[g] = None
                short = True
        if not short:
            return found


def modes(
    cable: Cable, n_modes: int = 6, *, model: CableModel | None = None, **build_model_kwargs: Any
) -> Modes:
    """Modes of ``cable`` linearised about its static state, ``n_modes`` per plane.

    Parameters
    ----------
    cable: the cable.
    n_modes: modes per plane (``in`` and ``out``).
    model: an already assembled model (then ``build_model_kwargs`` must be empty).
    build_model_kwargs: passed to :func:`model.dynamics.build_model` (``nodes``,
        ``dampers``, ``m_kg_per_m``, ``EI_nm2``, ...).

    Returns
    -------
    Modes, with real shapes and exact modal damping for proportional damping,
    complex shapes and damping ratios from the state-space eigenproblem with dampers.
    """
    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) or n_modes < 1:
        raise ModelInputError("n_modes", f"must be an integer >= 1, got {n_modes!r}")
    if model is None:
        model = build_model(cable, **build_model_kwargs)
    elif build_model_kwargs:
        raise ModelInputError(
            "model", "give either an assembled model or build_model arguments, not both"
        )
    if n_modes > (model.nodes - 2) // 2:
        raise ModelInputError(
            "n_modes",
            f"at most {(model.nodes - 2) // 2} modes per plane with {model.nodes} nodes "
            f"(a chain resolves about a wavelength per 2 segments); got {n_modes}",
        )
    found = _undamped(model, n_modes) if is_classically_damped(model) else _complex(model, n_modes)
    found.sort(key=lambda m: (PLANES.index(m.plane), m.n))
    return Modes(modes=tuple(found), static=model.static, nodes=model.nodes)


__all__ = ["PLANES", "Mode", "Modes", "modes"]
