"""Recalibration of a cable's mass (and inherent damping) against identified modes.

The seed (§5) changed the mass per unit length "until the model's modal
frequencies matched the experimental values". Here that is a weighted least
squares over every identified mode of one plane, on the nonlinear model's
linearised modes (:func:`model.modes.modes`: the elastic-catenary static
state re-solved for each mass, so the tension's dependence on m through the
sag is included):

    minimise  χ²(m) = Σ_n [(f_n^meas − f_n^model(m)) / σ_n]²

The measured frequencies are those of a continuous cable, while the lumped
FD chain on N nodes is softer by its dispersion (REFERENCES §1.9: −0.10 % at
n = 5, −0.41 % at n = 10 for 100 segments), which would calibrate m low by
twice that. So f^model is the FD model extrapolated to the continuum
(Richardson, meshes N and 2N − 1, second order: :func:`continuum_frequencies_hz`);
the per-mode correction is reported (``discretisation_pct``).

It is a one-parameter problem, solved by Gauss-Newton in ``ln m`` with the
sensitivity ``∂ ln f_n / ∂ ln m`` from one finite difference (≈ −1/2 for a
taut string): five or six evaluations of the model in all (one of them on
the 2N − 1 mesh, ≈ 5× the cost of one on N nodes). The standard
deviation of m comes from the same linearisation, inflated by the Birge
ratio ``sqrt(χ²/(k − 1))`` when the modes disagree with each other more than
their stds allow. When the measured values are FFT bin centres
(``bin_width_hz``), each carries a uniform quantisation error (std
``Δf/√12``) and the answer also gives the range of m for which every model
frequency falls inside its bin.

The inherent damping is fitted to the resolvable identified damping ratios
as Rayleigh damping ``ζ_n = α/(2ω_n) + β ω_n/2`` (non-negative least
squares, weights 1/σ_ζ²), together with the seed's mass-proportional nodal
dashpot alone (``β = 0``: ``c_node = α m_node``) and a constant ratio, so a
user sees which form the data support (measured stays do not show the
``1/n`` of a nodal dashpot).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import nnls

from model.cable import Cable
from model.errors import ModelInputError
from model.identification import Identification
from model.modes import modes as linearised_modes
from model.static import static_state

PLANE_AXES = {"out": ("z",), "in": ("y", "x")}
"""Record axes that see each plane's modes."""

MASS_BOUNDS = (0.5, 2.0)
"""The calibrated mass must stay within these factors of the nominal one."""

FREQUENCY_DRIFT_REL = 0.005
"""Relative 1σ by which a cable's frequencies move between the calibration's records and
later ones without any change of the cable: tension with temperature and live load.
0.5 % is ±3 °C at the rigid-support bound of −0.17 %/°C (docs/diagnosis.md, *Drawn
ranges*; REFERENCES §1.5). Part of :attr:`Calibration.frequency_rel_std`."""


@dataclass(frozen=True)
class CalibratedMode:
    """One mode used by the calibration.

    ``residual_pct`` = 100 (measured − model)/model at the calibrated mass;
    ``nominal_hz`` is the model at the nominal mass. ``model_hz`` and
    ``nominal_hz`` are the model extrapolated to the continuum
    (:func:`continuum_frequencies_hz`); ``discretisation_pct`` = 100
    (f_FD − f_∞)/f_∞ is what the FD model on ``cable.nodes`` nodes would have
    been off by (negative: the lumped chain is softer).
    """

    n: int
    plane: str
    measured_hz: float
    measured_std_hz: float
    model_hz: float
    residual_pct: float
    nominal_hz: float | None = None
    discretisation_pct: float | None = None


@dataclass(frozen=True)
class Calibration:
    """Result of :func:`calibrate_mass`.

    Attributes
    ----------
    m_kg_per_m, m_std_kg_per_m: calibrated mass per (unstretched) length and its std.
    m_range_kg_per_m: masses consistent with the data: every model frequency
        inside its FFT bin when ``bin_width_hz`` is given, else ±2 std.
    tension_at_nominal_mass_n: mean static tension that would give the same
        frequencies with the nominal mass (f ∝ sqrt(T/m)).
    modes: per-mode measured, model and residual.
    cable: the cable with the calibrated mass (and fitted nodal damping).
    damping: fitted inherent damping (see :func:`fit_inherent_damping`).
    chi2: χ² of the frequency fit; evaluations: model evaluations used.
    frequency_rel_std: relative 1σ of the calibrated model's frequencies as a prior for
        the next identification (:func:`model_frequency_rel_std`: the mass's std, the
        modes' scatter the model does not explain, and :data:`FREQUENCY_DRIFT_REL`);
        ``identify_modes(..., prior_rel_std=...)``.
    """

    m_kg_per_m: float
    m_std_kg_per_m: float
    m_range_kg_per_m: tuple[float, float]
    tension_at_nominal_mass_n: float
    modes: tuple[CalibratedMode, ...]
    cable: Cable
    damping: dict
    chi2: float = 0.0
    nominal_m_kg_per_m: float = 0.0
    tension_calibrated_n: float = 0.0
    evaluations: int = 0
    frequency_rel_std: float = 0.0


def model_frequency_rel_std(
    dlnf_dlnm: np.ndarray,
    sd_lnm: float,
    rel_residuals: np.ndarray,
    rel_std: np.ndarray,
    drift: float = FREQUENCY_DRIFT_REL,
) -> float:
    """Relative 1σ of a calibrated model's frequency, as a prior for later records.

    ``σ² = (|∂ln f/∂ln m| σ_ln m)² + d² + drift²``: the calibrated mass's uncertainty
    carried to the frequencies (mean sensitivity; ≈ ½ for a taut cable, f ∝ m^-1/2),
    the dispersion ``d`` the one-parameter model leaves between the modes — the
    residuals' excess over their measurement std, ``d² = max(0, Σr²/(k − 1) − mean σ²)``
    for k ≥ 2 modes (one parameter fitted), 0 for one mode — and the drift between the
    calibration's records and the next ones. Overstating is the safe side: told half
    the true spread the identification's coverage falls to 61-73 %, told double it
    holds (docs/benchmarks.md, h/broad).
    """
    r = np.asarray(rel_residuals, dtype=float)
    sig = np.asarray(rel_std, dtype=float)
    k = r.size
    d2 = max(0.0, float(np.sum(r**2)) / (k - 1) - float(np.mean(sig**2))) if k > 1 else 0.0
    mass = float(np.mean(np.abs(dlnf_dlnm))) * sd_lnm
    return math.sqrt(mass**2 + d2 + drift**2)


def _measured(
    identified: Identification | Sequence[tuple[int, float, float | None]],
    plane: str,
    bin_width_hz: float | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[tuple[int, float, float]]]:
    """(n, f, σ) arrays of the modes to fit and the resolvable (n, ζ, σ_ζ) list."""
    damping: list[tuple[int, float, float]] = []
    rows: list[tuple[int, float, float]] = []
    if isinstance(identified, Identification):
        axes = PLANE_AXES[plane]
        best: dict[int, Any] = {}
        prior_made = 0
        for m in identified.modes:
            if m.axis not in axes:
                continue
            # a frequency fitted with the prior's f0 in its likelihood ("series_prior")
            # contains the model's own prediction: fitting the model to it is circular
            if getattr(m, "frequency_source", "mode") == "series_prior":
                prior_made += 1
                continue
            if m.n not in best or m.frequency_std_hz < best[m.n].frequency_std_hz:
                best[m.n] = m
        if not best and prior_made:
            raise ModelInputError(
                "identified",
                f"the {plane}-of-plane modes ({prior_made}) all have frequencies fitted with "
                "the prior's f0 (frequency_source 'series_prior'): calibrating the model to "
                "its own prediction would be circular",
            )
        if not best:
            raise ModelInputError(
                "identified",
                f"no identified modes on the {plane}-of-plane axis "
                f"({'/'.join(axes)}); identified axes: {', '.join(identified.axes) or 'none'}",
            )
        # frequencies on a fitted series (overlapping modes, model.harmonic_series) are
        # correlated through (f0, B): K of them hold about the information of one, so
        # each counts with its std × sqrt(K) (conservative for the common scale)
        k_series = sum(getattr(m, "frequency_source", "mode") == "series" for m in best.values())
        for n in sorted(best):
            m = best[n]
            sd = m.frequency_std_hz
            if getattr(m, "frequency_source", "mode") == "series":
                sd *= math.sqrt(k_series)
            rows.append((n, m.frequency_hz, sd))
            if m.resolvable and m.damping_ratio is not None and m.damping_std:
                damping.append((n, m.damping_ratio, m.damping_std))
    else:
        try:
            items = list(identified)
        except TypeError:
            raise ModelInputError(
                "identified", "must be an Identification or (n, f, std) rows"
            ) from None
        if not items:
            raise ModelInputError("frequencies", "at least one measured frequency is needed")
        for k, item in enumerate(items):
            try:
                n, f, s = item
            except (TypeError, ValueError):
                raise ModelInputError("frequencies", f"row {k} must be (n, f_hz, std_hz)") from None
            if isinstance(n, bool) or int(n) != n or int(n) < 1:
                raise ModelInputError(
                    "frequencies", f"row {k}: mode number must be an integer >= 1"
                )
            f = float(f)
            if not (math.isfinite(f) and f > 0):
                raise ModelInputError("frequencies", f"row {k}: frequency must be > 0, got {f}")
            s = 0.0 if s is None else float(s)
            if not (math.isfinite(s) and s >= 0):
                raise ModelInputError("frequencies", f"row {k}: std must be >= 0, got {s}")
            rows.append((int(n), f, s))
        if len({r[0] for r in rows}) != len(rows):
            raise ModelInputError("frequencies", "each mode number may appear once")
    n = np.array([r[0] for r in rows])
    f = np.array([r[1] for r in rows])
    s = np.array([r[2] for r in rows])
    if bin_width_hz is not None:
        s = np.sqrt(s * s + bin_width_hz**2 / 12.0)
    if np.any(s <= 0):
        raise ModelInputError(
            "frequencies",
            "every measured frequency needs a std > 0 (or give bin_width_hz for FFT-bin values)",
        )
    return n, f, s, damping


def model_frequencies_hz(
    cable: Cable, m_kg_per_m: float, n_max: int, plane: str, *, nodes: int | None = None
) -> np.ndarray:
    """Frequencies of modes 1..n_max of ``plane`` of the FD model for mass ``m_kg_per_m``.

    From :func:`model.modes.modes` (the static state re-solved for that mass)
    on ``nodes`` nodes (default ``cable.nodes``). When ``nodes`` differs from
    ``cable.nodes`` the seed's per-node dashpot is rescaled with the node
    spacing (``c_node ∝ 1/(N − 1)``) so the damping per unit length, hence
    every modal damping ratio, is the same on both meshes.
    """
    n_nodes = cable.nodes if nodes is None else int(nodes)
    kw: dict[str, Any] = {}
    if n_nodes != cable.nodes and cable.c_node_kg_per_s:
        kw["c_node_kg_per_s"] = cable.c_node_kg_per_s * (cable.nodes - 1) / (n_nodes - 1)
    md = linearised_modes(cable, n_max, m_kg_per_m=float(m_kg_per_m), nodes=n_nodes, **kw)
    return md.frequencies(plane)[:n_max]


def refined_nodes(nodes: int) -> int:
    """Nodes of the mesh with half the spacing: ``2N − 1`` (every old node kept)."""
    return 2 * nodes - 1


def continuum_frequencies_hz(
    cable: Cable, m_kg_per_m: float, n_max: int, plane: str
) -> tuple[np.ndarray, np.ndarray]:
    """Model frequencies extrapolated to the continuum, and the FD model's own.

    Richardson extrapolation of the second-order finite-difference scheme from
    the meshes of ``N = cable.nodes`` and ``2N − 1`` nodes (spacing h and h/2):

        f_∞ ≈ f_{h/2} + (f_{h/2} − f_h)/(2² − 1) = (4 f_{h/2} − f_h)/3.

    For a taut string the lumped chain gives
    ``f_h/f = (2N_s/nπ) sin(nπ/2N_s) = 1 − (nπ/N_s)²/24 + O(N_s⁻⁴)``
    (REFERENCES §1.9, ``N_s = N − 1`` segments), so the leading error is h²
    and the extrapolated value is in error by O(h⁴) (order checked
    numerically in tests/model/test_calibration.py, with sag, EI and a
    damper too). Dampers snap to the same nodes on both meshes (the fine mesh
    keeps every coarse node) and the per-node dashpot is rescaled (see
    :func:`model_frequencies_hz`).

    Returns
    -------
    (f_continuum, f_model): both ``(n_max,)`` [Hz]; ``f_model`` on ``cable.nodes``.
    """
    f_h = model_frequencies_hz(cable, m_kg_per_m, n_max, plane)
    f_h2 = model_frequencies_hz(cable, m_kg_per_m, n_max, plane, nodes=refined_nodes(cable.nodes))
    return (4.0 * f_h2 - f_h) / 3.0, f_h


def fit_inherent_damping(
    cable: Cable, n: np.ndarray, f_hz: np.ndarray, zeta: np.ndarray, zeta_std: np.ndarray
) -> dict[str, Any]:
    """Fit inherent damping to identified damping ratios of modes ``n``.

    Returns a dict with three forms (each with its χ²):
    ``rayleigh`` {alpha_per_s, beta_s, stds}: ``ζ = α/(2ω) + βω/2`` (NNLS);
    ``nodal`` {c_node_kg_per_s, std}: the seed's dashpot per node, mass
    proportional (``α = c_node/m_node``, ζ ∝ 1/ω);
    ``constant`` {zeta, std}: one ratio for every mode (weighted mean);
    and ``preferred``: the form with the smallest χ² per degree of freedom.
    """
    k = len(n)
    if k == 0:
        return {
            "resolvable": False,
            "n_modes": 0,
            "note": "no identified mode has a resolvable damping ratio; see the "
            "identification's damping_upper_bound per mode",
        }
    w = 2 * np.pi * np.asarray(f_hz, float)
    z = np.asarray(zeta, float)
    s = np.asarray(zeta_std, float)
    m_node = cable.m_kg_per_m * cable.L0_m / (cable.nodes - 1)
    out: dict[str, Any] = {"resolvable": True, "n_modes": k, "modes": [int(v) for v in n]}
    # constant ratio
    wt = 1.0 / s**2
    zc = float(np.sum(wt * z) / np.sum(wt))
    out["constant"] = {
        "zeta": zc,
        "zeta_std": float(1.0 / math.sqrt(np.sum(wt))),
        "chi2": float(np.sum(wt * (z - zc) ** 2)),
        "dof": k - 1,
    }
    # mass-proportional (nodal dashpot)
    a1 = 1.0 / (2 * w)
    alpha = float(np.sum(wt * a1 * z) / np.sum(wt * a1 * a1))
    alpha_std = float(1.0 / math.sqrt(np.sum(wt * a1 * a1)))
    out["nodal"] = {
        "c_node_kg_per_s": alpha * m_node,
        "c_node_std_kg_per_s": alpha_std * m_node,
        "chi2": float(np.sum(wt * (z - alpha * a1) ** 2)),
        "dof": k - 1,
    }
    if k >= 2:
        A = np.stack([a1, w / 2], axis=1) / s[:, None]
        coef, _ = nnls(A, z / s)
        cov = np.linalg.pinv(A.T @ A)
        out["rayleigh"] = {
            "alpha_per_s": float(coef[0]),
            "beta_s": float(coef[1]),
            "alpha_std_per_s": float(math.sqrt(max(cov[0, 0], 0.0))),
            "beta_std_s": float(math.sqrt(max(cov[1, 1], 0.0))),
            "chi2": float(np.sum((A @ coef - z / s) ** 2)),
            "dof": k - 2,
        }
    forms = [f for f in ("constant", "nodal", "rayleigh") if f in out]
    out["preferred"] = min(
        forms,
        key=lambda f: out[f]["chi2"] / max(out[f]["dof"], 1) + (0.01 if f == "rayleigh" else 0),
    )
    return out


def calibrate_mass(
    cable: Cable,
    identified: Identification | Sequence[tuple[int, float, float]],
    *,
    bin_width_hz: float | None = None,
    plane: str = "out",
) -> Calibration:
    """Recalibrate the mass per unit length so the model's frequencies match the identified ones.

    Parameters
    ----------
    cable: the nominal cable.
    identified: an :class:`~model.identification.Identification` (its modes on
        the plane's axes are used: ``z`` for ``out``, ``y``/``x`` for ``in``;
        the most precise per mode) or rows ``(n, f_hz, std_hz)``.
    bin_width_hz: the measured values are FFT bin centres of this width
        (e.g. the seed's Table 1: 0.0625 Hz): their quantisation is added to
        the stds and the answer gives the masses consistent with the bins.
    plane: ``"out"`` or ``"in"``.

    Raises
    ------
    ModelInputError
        Bad rows, no modes on the plane, a bad ``bin_width_hz``, or a mass that
        would leave :data:`MASS_BOUNDS` of the nominal one.
    """
    if plane not in PLANE_AXES:
        raise ModelInputError("plane", f"must be 'out' or 'in', got {plane!r}")
    if bin_width_hz is not None and not (math.isfinite(bin_width_hz) and bin_width_hz > 0):
        raise ModelInputError("bin_width_hz", f"must be > 0, got {bin_width_hz!r}")
    n, f, s, damping_rows = _measured(identified, plane, bin_width_hz)
    n_max = int(n.max())
    cap = (cable.nodes - 2) // 2
    if n_max > cap:
        raise ModelInputError(
            "frequencies",
            f"mode {n_max} is beyond what a {cable.nodes}-node model resolves ({cap})",
        )
    m0 = cable.m_kg_per_m
    evals = 0

    def model_at(m: float) -> np.ndarray:
        nonlocal evals
        evals += 1
        return model_frequencies_hz(cable, m, n_max, plane)[n - 1]

    def fine_at(m: float) -> np.ndarray:
        nonlocal evals
        evals += 1
        fine = refined_nodes(cable.nodes)
        return model_frequencies_hz(cable, m, n_max, plane, nodes=fine)[n - 1]

    # first guess from the nominal model (f ∝ m^-1/2), then Gauss-Newton in ln m
    f_nom = model_at(m0)
    w = (f / s) ** 2  # weights for residuals in ln f: σ_ln f = σ/f
    r0 = np.log(f / f_nom)
    lnm = math.log(m0) - 2.0 * float(np.sum(w * r0) / np.sum(w))
    h = 2e-3
    f_a = model_at(math.exp(lnm))
    # discretisation: Richardson extrapolation (h, h/2) to the continuum, once at the
    # first estimate; the ratio f_∞/f_h is a property of the mesh and the mode
    # shapes and does not move with m to the precision that matters (checked in tests)
    f_cont = (4.0 * fine_at(math.exp(lnm)) - f_a) / 3.0
    disc = f_cont / f_a  # multiplies every FD-model frequency below
    f_nom = f_nom * disc
    f_a = f_a * disc
    f_b = model_at(math.exp(lnm + h)) * disc
    J = (np.log(f_b) - np.log(f_a)) / h  # ∂ ln f / ∂ ln m per mode
    f_cur = f_a
    for _ in range(3):
        r = np.log(f / f_cur)
        step = float(np.sum(w * J * r) / np.sum(w * J * J))
        lnm += step
        if not (MASS_BOUNDS[0] * m0 < math.exp(lnm) < MASS_BOUNDS[1] * m0):
            raise ModelInputError(
                "frequencies",
                f"the measured frequencies need a mass of {math.exp(lnm):.4g} kg/m, outside "
                f"{MASS_BOUNDS[0]}..{MASS_BOUNDS[1]} x the nominal {m0:.4g} kg/m: check the mode "
                "numbers and the cable",
            )
        f_cur = model_at(math.exp(lnm)) * disc
        if abs(step) < 1e-7:
            break
    m_cal = math.exp(lnm)
    resid = (f - f_cur) / s
    chi2 = float(np.sum(resid**2))
    k = n.size
    info = float(np.sum(w * J * J))
    sd_lnm = 1.0 / math.sqrt(info)
    if k > 1:
        sd_lnm *= math.sqrt(max(1.0, chi2 / (k - 1)))
    m_std = m_cal * sd_lnm

    if bin_width_hz is not None:
        lo, hi = -np.inf, np.inf
        for i in range(k):
            a = (math.log(f[i] - 0.5 * bin_width_hz) - math.log(f_cur[i])) / J[i]
            b = (math.log(f[i] + 0.5 * bin_width_hz) - math.log(f_cur[i])) / J[i]
            lo, hi = max(lo, min(a, b)), min(hi, max(a, b))
        if lo <= hi:
            m_range = (m_cal * math.exp(lo), m_cal * math.exp(hi))
        else:  # the bins are mutually inconsistent: fall back on ±2 std
            m_range = (m_cal - 2 * m_std, m_cal + 2 * m_std)
    else:
        m_range = (m_cal - 2 * m_std, m_cal + 2 * m_std)

    st_cal = static_state(cable.with_(m_kg_per_m=m_cal))
    tension_nominal = st_cal.mean_tension_n * m0 / m_cal

    cal_modes = tuple(
        CalibratedMode(
            n=int(n[i]),
            plane=plane,
            measured_hz=float(f[i]),
            measured_std_hz=float(s[i]),
            model_hz=float(f_cur[i]),
            residual_pct=float(100.0 * (f[i] - f_cur[i]) / f_cur[i]),
            nominal_hz=float(f_nom[i]),
            discretisation_pct=float(100.0 * (1.0 / disc[i] - 1.0)),
        )
        for i in range(k)
    )
    if damping_rows:
        dn = np.array([d[0] for d in damping_rows])
        fz = np.array([f[list(n).index(v)] for v in dn])
        damping = fit_inherent_damping(
            cable.with_(m_kg_per_m=m_cal),
            dn,
            fz,
            np.array([d[1] for d in damping_rows]),
            np.array([d[2] for d in damping_rows]),
        )
    else:
        damping = fit_inherent_damping(
            cable, np.array([]), np.array([]), np.array([]), np.array([])
        )
    new_cable = cable.with_(m_kg_per_m=m_cal)
    if damping.get("resolvable"):
        new_cable = new_cable.with_(c_node_kg_per_s=max(damping["nodal"]["c_node_kg_per_s"], 0.0))
    return Calibration(
        m_kg_per_m=m_cal,
        m_std_kg_per_m=m_std,
        m_range_kg_per_m=(float(m_range[0]), float(m_range[1])),
        tension_at_nominal_mass_n=float(tension_nominal),
        modes=cal_modes,
        cable=new_cable,
        damping=damping,
        chi2=chi2,
        nominal_m_kg_per_m=m0,
        tension_calibrated_n=float(st_cal.mean_tension_n),
        evaluations=evals,
        frequency_rel_std=model_frequency_rel_std(J, sd_lnm, np.log(f / f_cur), s / f),
    )


__all__ = [
    "FREQUENCY_DRIFT_REL",
    "MASS_BOUNDS",
    "PLANE_AXES",
    "CalibratedMode",
    "Calibration",
    "calibrate_mass",
    "continuum_frequencies_hz",
    "fit_inherent_damping",
    "model_frequencies_hz",
    "model_frequency_rel_std",
    "refined_nodes",
]
