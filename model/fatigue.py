"""Fatigue at the anchorages: rainflow counting, an S-N curve and Miner's rule.

Why these curves. The seed's reason for a damper is fatigue at the cable
anchorages (§1, §7). The cable (A = 40.4 cm², E ≈ 197 GPa) is a bundle of
parallel 7-wire strands anchored in a deck/tower anchorage, so the default
is the Eurocode curve for tension components of that kind:

``EN1993_1_11_STRANDS`` — EN 1993-1-11 §9 (Table 9.1, Fig. 9.1), detail
category ΔσC = 160 MPa at N_C = 2·10⁶ cycles (bundles of parallel strands
with their anchorages), slope m₁ = 4 down to the knee at N_D = 2·10⁶, m₂ =
6 beyond it, cut-off at N_L = 10⁸ (ranges below the cut-off do no damage),
partial factor γ_Mf = 1.0 by default (the national annex typically asks
1.0-1.35). The standard was not at hand when this was written: the numbers
are the commonly quoted ones; check them against your edition and set them
with :class:`SNCurve` if they differ. It is consistent with the PTI DC45.1
acceptance test of stay-cable systems (2·10⁶ cycles at 158 MPa).

``EN1992_STRAND`` — the prestressing-strand curve of EN 1992-1-1 Table
6.4N (N* = 10⁶, ΔσRsk = 185 MPa, k₁ = 5, k₂ = 9, γ_s,fat = 1.15), often
used for the free length of strand stays; offered for comparison.

The stress is the axial stress of the end segments, tension / A (CORE's
``Response.tension_n[:, 0]`` at the deck, ``[:, -1]`` at the tower). The
bending stress of the wires at the anchorage, which often governs in
practice, needs EI and a local model and is not included.

Because wind ranges are often below the cut-off (zero Miner damage), the
damage-equivalent range at N_C with slope m₁ and no cut-off is reported as
well: it keeps a ranking meaningful when the damage is zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import rainflow

from model.errors import ModelInputError

SECONDS_PER_YEAR = 365.25 * 86400.0


@dataclass(frozen=True)
class SNCurve:
    """A bilinear S-N curve with an optional cut-off.

    ``N(Δσ) = N_C (ΔσC/(γ Δσ))^m₁`` above the knee stress (N ≤ N_D), then slope m₂
    (continuous at the knee), infinite life below the cut-off stress at N_L.

    Attributes
    ----------
    name: what the curve is and where it comes from.
    delta_sigma_c_pa: reference stress range ΔσC at N_C cycles [Pa].
    N_c: cycles at the reference range.
    m1, m2: slopes above and below the knee (m2 None = no knee).
    N_d: cycles at the knee.
    N_l: cycles at the cut-off (None = no cut-off).
    gamma_mf: partial factor on the fatigue resistance.
    """

    name: str
    delta_sigma_c_pa: float
    N_c: float = 2e6
    m1: float = 4.0
    m2: float | None = 6.0
    N_d: float = 2e6
    N_l: float | None = 1e8
    gamma_mf: float = 1.0

    def __post_init__(self) -> None:
        for key in ("delta_sigma_c_pa", "N_c", "m1", "N_d", "gamma_mf"):
            v = getattr(self, key)
            if not (math.isfinite(v) and v > 0):
                raise ModelInputError(f"sn_curve.{key}", f"must be a finite number > 0, got {v!r}")
        if self.m2 is not None and not (math.isfinite(self.m2) and self.m2 > 0):
            raise ModelInputError("sn_curve.m2", f"must be > 0 or None, got {self.m2!r}")
        if self.N_l is not None and not (self.N_l >= self.N_d):
            raise ModelInputError("sn_curve.N_l", "the cut-off must lie beyond the knee")

    @property
    def knee_pa(self) -> float:
        """Stress range at the knee N_D [Pa] (design value, γ applied)."""
        return self.delta_sigma_c_pa / self.gamma_mf * (self.N_c / self.N_d) ** (1.0 / self.m1)

    @property
    def cutoff_pa(self) -> float:
        """Stress range below which no damage accrues [Pa] (0 without cut-off)."""
        if self.N_l is None:
            return 0.0
        m = self.m2 if self.m2 is not None else self.m1
        return self.knee_pa * (self.N_d / self.N_l) ** (1.0 / m)

    def cycles_to_failure(self, delta_sigma_pa: np.ndarray) -> np.ndarray:
        """N(Δσ) for stress ranges [Pa]; ``inf`` below the cut-off or for Δσ = 0."""
        ds = np.asarray(delta_sigma_pa, dtype=float)
        ref = self.delta_sigma_c_pa / self.gamma_mf
        with np.errstate(divide="ignore"):
            n_upper = self.N_c * (ref / ds) ** self.m1
            if self.m2 is None:
                n = n_upper
            else:
                n_lower = self.N_d * (self.knee_pa / ds) ** self.m2
                n = np.where(ds >= self.knee_pa, n_upper, n_lower)
        n = np.where(ds > 0, n, np.inf)
        if self.N_l is not None:
            n = np.where(ds < self.cutoff_pa, np.inf, n)
        return n


EN1993_1_11_STRANDS = SNCurve(
    name="EN 1993-1-11 tension components, detail 160 (parallel strands with anchorages): "
    "m1=4 to 2e6, m2=6, cut-off 1e8",
    delta_sigma_c_pa=160e6,
    N_c=2e6,
    m1=4.0,
    m2=6.0,
    N_d=2e6,
    N_l=1e8,
)
EN1992_STRAND = SNCurve(
    name="EN 1992-1-1 Table 6.4N prestressing strand: 185 MPa at 1e6, k1=5, k2=9, gamma 1.15",
    delta_sigma_c_pa=185e6,
    N_c=1e6,
    m1=5.0,
    m2=9.0,
    N_d=1e6,
    N_l=None,
    gamma_mf=1.15,
)
CURVES = {"en1993-1-11": EN1993_1_11_STRANDS, "en1992-strand": EN1992_STRAND}
DEFAULT_CURVE = EN1993_1_11_STRANDS


def sn_curve(name: str) -> SNCurve:
    """A shipped curve by name (``en1993-1-11`` default, ``en1992-strand``)."""
    try:
        return CURVES[name]
    except KeyError:
        raise ModelInputError(
            "sn_curve", f"unknown curve {name!r} (known: {', '.join(CURVES)})"
        ) from None


def rainflow_cycles(series: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rainflow ranges and counts (ASTM E1049 via the ``rainflow`` package).

    Returns ``(ranges, counts)``; counts are 1 for full cycles and 0.5 for half cycles.
    """
    x = np.asarray(series, dtype=float)
    if x.ndim != 1:
        raise ModelInputError("stress", "must be a one-dimensional history")
    if not np.all(np.isfinite(x)):
        raise ModelInputError("stress", "contains non-finite values")
    if x.size < 2:
        return np.zeros(0), np.zeros(0)
    cyc = list(rainflow.count_cycles(x))
    if not cyc:
        return np.zeros(0), np.zeros(0)
    r, c = np.array(cyc, dtype=float).T
    return r, c


def miner_damage(
    ranges_pa: np.ndarray, counts: np.ndarray, curve: SNCurve = DEFAULT_CURVE
) -> float:
    """Palmgren-Miner damage Σ nᵢ / N(Δσᵢ)."""
    r = np.asarray(ranges_pa, dtype=float)
    if r.size == 0:
        return 0.0
    return float(np.sum(np.asarray(counts, dtype=float) / curve.cycles_to_failure(r)))


def equivalent_stress_range(
    ranges_pa: np.ndarray, counts: np.ndarray, curve: SNCurve = DEFAULT_CURVE
) -> float:
    """Damage-equivalent range at N_C with slope m₁, no cut-off: (Σ n Δσ^m₁ / N_C)^{1/m₁} [Pa]."""
    r = np.asarray(ranges_pa, dtype=float)
    if r.size == 0:
        return 0.0
    s = float(np.sum(np.asarray(counts, dtype=float) * r**curve.m1))
    return (s / curve.N_c) ** (1.0 / curve.m1)


@dataclass(frozen=True)
class FatigueResult:
    """Fatigue of one stress history.

    Attributes
    ----------
    damage: Miner damage of the history.
    damage_per_year: damage extrapolated to a year of this loading
        (× exposure fraction of the year), None when the duration is unknown.
    max_range_pa: largest rainflow range [Pa]; stress_range_pa: max − min of the history [Pa].
    equivalent_range_pa: damage-equivalent range at N_C (no cut-off) [Pa].
    cycles: number of counted cycles (half cycles count 0.5).
    curve: name of the S-N curve.
    """

    damage: float
    damage_per_year: float | None
    max_range_pa: float
    stress_range_pa: float
    equivalent_range_pa: float
    cycles: float
    curve: str

    def to_dict(self) -> dict[str, float | str | None]:
        """JSON-able form."""
        return {
            "damage": self.damage,
            "damage_per_year": self.damage_per_year,
            "max_range_pa": self.max_range_pa,
            "stress_range_pa": self.stress_range_pa,
            "equivalent_range_pa": self.equivalent_range_pa,
            "cycles": self.cycles,
            "curve": self.curve,
        }


def fatigue_damage(
    stress_history_pa: np.ndarray,
    curve: SNCurve = DEFAULT_CURVE,
    *,
    duration_s: float | None = None,
    exposure: float = 1.0,
) -> FatigueResult:
    """Rainflow + S-N + Miner on one stress history.

    Parameters
    ----------
    stress_history_pa: ``(nt,)`` stress [Pa] (static part included or not: ranges only).
    curve: the S-N curve (default EN 1993-1-11 detail 160).
    duration_s: time the history spans, to extrapolate the damage to a year.
    exposure: fraction of a year this loading is assumed to act (0..1).
    """
    if not (0.0 <= exposure <= 1.0):
        raise ModelInputError("exposure", f"must lie in [0, 1], got {exposure!r}")
    x = np.asarray(stress_history_pa, dtype=float)
    ranges, counts = rainflow_cycles(x)
    dmg = miner_damage(ranges, counts, curve)
    per_year = None
    if duration_s is not None:
        if not (duration_s > 0):
            raise ModelInputError("duration_s", f"must be > 0, got {duration_s!r}")
        per_year = dmg * SECONDS_PER_YEAR * exposure / duration_s
    return FatigueResult(
        damage=dmg,
        damage_per_year=per_year,
        max_range_pa=float(ranges.max()) if ranges.size else 0.0,
        stress_range_pa=float(np.ptp(x)) if x.size else 0.0,
        equivalent_range_pa=equivalent_stress_range(ranges, counts, curve),
        cycles=float(counts.sum()),
        curve=curve.name,
    )


def anchorage_fatigue(
    tension_n: np.ndarray,
    A_m2: float,
    curve: SNCurve = DEFAULT_CURVE,
    *,
    duration_s: float | None = None,
    exposure: float = 1.0,
) -> dict[str, FatigueResult]:
    """Fatigue at both anchorages from segment tensions ``(nt, N-1)`` [N].

    The stress is the end segment's tension over the steel area: segment 0 at the
    lower (deck) anchorage, segment N-2 at the upper (tower) anchorage.
    """
    T = np.asarray(tension_n, dtype=float)
    if T.ndim != 2 or T.shape[1] < 1:
        raise ModelInputError("tension_n", "must be an (nt, N-1) array of segment tensions")
    if not (A_m2 > 0):
        raise ModelInputError("A_m2", f"must be > 0, got {A_m2!r}")
    return {
        "lower": fatigue_damage(T[:, 0] / A_m2, curve, duration_s=duration_s, exposure=exposure),
        "upper": fatigue_damage(T[:, -1] / A_m2, curve, duration_s=duration_s, exposure=exposure),
    }


__all__ = [
    "CURVES",
    "DEFAULT_CURVE",
    "EN1992_STRAND",
    "EN1993_1_11_STRANDS",
    "SECONDS_PER_YEAR",
    "FatigueResult",
    "SNCurve",
    "anchorage_fatigue",
    "equivalent_stress_range",
    "fatigue_damage",
    "miner_damage",
    "rainflow_cycles",
    "sn_curve",
]
