"""Cable description in SI units and the shipped presets.

The field names follow the cable form of ``CONTRACT.md``. The only preset,
``papaloapan-sh7-c12``, is Table 2 of the seed paper (kgf, kgf/cm², cm²)
converted with standard gravity g = 9.80665 m/s².
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from model.errors import ModelInputError

G = 9.80665
"""Standard gravity [m/s²], used for weights and the kgf conversions."""

KGF = G
"""One kilogram-force in newtons."""


@dataclass(frozen=True)
class Cable:
    """One stay cable, SI units, in the frame of ``CONTRACT.md``.

    Origin at the lower anchorage (deck), ``x`` along the plan projection of
    the chord towards the tower, ``y`` vertical up, ``z`` out of the
    semi-harp plane. The upper anchorage is at ``(L_m, R_m, 0)``.

    Attributes
    ----------
    name: cable identifier, e.g. ``"SH7-C12"``.
    E_pa: Young's modulus of the strand [Pa].
    A_m2: steel cross-section [m²].
    m_kg_per_m: mass per unstretched unit length [kg/m].
    L_m, R_m: horizontal span and rise between the anchorages [m].
    L0_m: unstretched length [m].
    c_node_kg_per_s: the seed's viscous damping per node [kg/s] (eqs. 4-6's c).
    nodes: number of finite-difference nodes, anchorages included.
    H_n, V_n: the tension components given with the cable (e.g. Table 2),
        for comparison only; the static solver computes its own.
    D_m: outer diameter for wind drag; defaults to a solid section of A_m2.
    sensor_s_m: accelerometer position along the cable from the lower
        anchorage [m].
    EI_nm2: bending stiffness [N m²]; 0 for the seed's perfectly flexible cable.
    C_D: drag coefficient of the section (seed eq. 30's C).
    alpha_per_k: thermal expansion coefficient of the strand [1/K].
    """

    name: str
    E_pa: float
    A_m2: float
    m_kg_per_m: float
    L_m: float
    R_m: float
    L0_m: float
    c_node_kg_per_s: float = 0.0
    nodes: int = 101
    H_n: float | None = None
    V_n: float | None = None
    D_m: float | None = None
    sensor_s_m: float = 2.0
    EI_nm2: float = 0.0
    C_D: float = 1.2
    alpha_per_k: float = 1.2e-5
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("E_pa", "A_m2", "m_kg_per_m", "L_m", "L0_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ModelInputError(name, f"must be a finite number > 0, got {value!r}")
        for name in ("R_m", "c_node_kg_per_s", "sensor_s_m", "EI_nm2", "C_D", "alpha_per_k"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ModelInputError(name, f"must be a finite number, got {value!r}")
        for name in ("c_node_kg_per_s", "EI_nm2", "C_D", "alpha_per_k"):
            if getattr(self, name) < 0:
                raise ModelInputError(name, f"must be >= 0, got {getattr(self, name)!r}")
        if not isinstance(self.nodes, int) or self.nodes < 3:
            raise ModelInputError("nodes", f"must be an integer >= 3, got {self.nodes!r}")
        if self.D_m is not None and not (math.isfinite(self.D_m) and self.D_m > 0):
            raise ModelInputError("D_m", f"must be a finite number > 0, got {self.D_m!r}")
        if not 0.0 <= self.sensor_s_m <= self.L0_m:
            raise ModelInputError(
                "sensor.s_m", f"must lie on the cable (0..{self.L0_m} m), got {self.sensor_s_m!r}"
            )
        if not self.name or not isinstance(self.name, str):
            raise ModelInputError("name", "must be a non-empty string")

    # Derived quantities -------------------------------------------------
    @property
    def EA_n(self) -> float:
        """Axial stiffness E·A [N]."""
        return self.E_pa * self.A_m2

    @property
    def diameter_m(self) -> float:
        """Outer diameter for drag: ``D_m`` or the solid section of ``A_m2``."""
        return self.D_m if self.D_m is not None else math.sqrt(4.0 * self.A_m2 / math.pi)

    @property
    def chord_m(self) -> float:
        """Chord length between the anchorages [m]."""
        return math.hypot(self.L_m, self.R_m)

    @property
    def weight_n(self) -> float:
        """Total weight W = m g L0 [N] (seed §2.1)."""
        return self.m_kg_per_m * G * self.L0_m

    @property
    def inclination_rad(self) -> float:
        """Chord inclination above the horizontal [rad]."""
        return math.atan2(self.R_m, self.L_m)

    def with_(self, **changes: Any) -> Cable:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)


_CONTRACT_FIELDS = (
    "name",
    "E_pa",
    "A_m2",
    "m_kg_per_m",
    "L_m",
    "R_m",
    "L0_m",
    "c_node_kg_per_s",
    "nodes",
    "H_n",
    "V_n",
    "D_m",
    "EI_nm2",
    "C_D",
    "alpha_per_k",
)


def cable_to_dict(cable: Cable) -> dict[str, Any]:
    """The cable in the JSON form of ``CONTRACT.md``."""
    out = {k: getattr(cable, k) for k in _CONTRACT_FIELDS}
    out["D_m"] = cable.diameter_m
    out["sensor"] = {
        "s_m": cable.sensor_s_m,
        "note": "distance along the cable from the lower anchorage",
    }
    return out


def cable_from_dict(data: Mapping[str, Any]) -> Cable:
    """Build a :class:`Cable` from the JSON form, naming the field at fault.

    Unknown keys are refused so that a typo (``"m_kg_m"``) is not silently
    replaced by a default.
    """
    if not isinstance(data, Mapping):
        raise ModelInputError("cable", "must be a JSON object")
    allowed = set(_CONTRACT_FIELDS) | {"sensor", "preset"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ModelInputError(unknown[0], f"unknown field (allowed: {', '.join(sorted(allowed))})")
    kwargs: dict[str, Any] = {}
    required = ("name", "E_pa", "A_m2", "m_kg_per_m", "L_m", "R_m", "L0_m")
    for key in required:
        if key not in data:
            raise ModelInputError(key, "is required")
    for key in _CONTRACT_FIELDS:
        if key not in data or data[key] is None:
            continue
        value = data[key]
        if key == "name":
            if not isinstance(value, str):
                raise ModelInputError("name", "must be a string")
        elif key == "nodes":
            if isinstance(value, bool) or not isinstance(value, int):
                raise ModelInputError("nodes", f"must be an integer, got {value!r}")
        elif isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ModelInputError(key, f"must be a number, got {value!r}")
        else:
            value = float(value)
        kwargs[key] = value
    sensor = data.get("sensor")
    if sensor is not None:
        if not isinstance(sensor, Mapping) or "s_m" not in sensor:
            raise ModelInputError("sensor", 'must be an object with "s_m"')
        s = sensor["s_m"]
        if isinstance(s, bool) or not isinstance(s, (int, float)):
            raise ModelInputError("sensor.s_m", f"must be a number, got {s!r}")
        kwargs["sensor_s_m"] = float(s)
    return Cable(**kwargs)


def _papaloapan_sh7_c12() -> Cable:
    """Seed Table 2 converted to SI (g = 9.80665 m/s²)."""
    return Cable(
        name="SH7-C12",
        E_pa=2_010_000.0 * KGF * 1e4,  # kgf/cm² -> Pa
        A_m2=40.4115e-4,  # cm² -> m²
        m_kg_per_m=36.7584,
        L_m=85.13,
        R_m=39.25,
        L0_m=93.4175,
        c_node_kg_per_s=7.8,
        nodes=101,
        H_n=252_230.0 * KGF,
        V_n=118_014.0 * KGF,
        sensor_s_m=2.0,
    )


PRESETS = {"papaloapan-sh7-c12": _papaloapan_sh7_c12}
"""Preset name -> factory. Factories, not instances: no shared mutable state."""


def preset(name: str) -> Cable:
    """The preset cable ``name`` (e.g. ``"papaloapan-sh7-c12"``)."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise ModelInputError(
            "preset", f"unknown preset {name!r} (known: {', '.join(sorted(PRESETS))})"
        ) from None


__all__ = [
    "KGF",
    "PRESETS",
    "Cable",
    "G",
    "cable_from_dict",
    "cable_to_dict",
    "preset",
]
