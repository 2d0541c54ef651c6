"""Wind on a stay cable: Table 4 scenarios, turbulence synthesis, drag (seed eq. 30).

Drag (seed eq. 30, written with the relative velocity). Per unit length of
cable, ``f = ½ ρ C_D D |v_n| v_n`` with ``v_n`` the component of the wind
velocity relative to the cable, ``W − u̇``, normal to the cable axis. With
the relative velocity the along-wind aerodynamic damping ``ρ C_D D U`` and
the across-wind ``½ ρ C_D D U`` (REFERENCES.md §1.4) come in by themselves;
with the absolute wind speed (as the seed prints eq. 30) they would be
missing. ``C_D`` and ``D`` come from the cable (``Cable.C_D``,
``Cable.diameter_m``) unless the scenario overrides them.

Direction convention. ``direction_deg`` is the horizontal direction the
wind blows *towards*, in the cable frame of CONTRACT.md, measured from
``+x`` (along the chord's plan projection, towards the tower) towards ``+z``
(out of the semi-harp plane). 90° is the critical direction of the seed
(perpendicular to the semi-harp plane). ``sense = -1`` reverses it. Stored
``wind_direction_deg`` conditions are read in this same convention.

Turbulence (REFERENCES.md §1.6). Along-wind fluctuation ``u`` only (it
carries the ``2 U u`` term of the drag); one-sided Kaimal
``S(f) = σ² (4 L/U) / (1 + 6 f L/U)^{5/3}`` or von Kármán
``S(f) = σ² (4 L/U) / (1 + 70.8 (f L/U)²)^{5/6}`` with ``σ = TI·U``;
Davenport coherence between nodes ``γ = exp(−f √((C_v Δy)² + (C_l Δh)²)/U)``
(Δy vertical, Δh horizontal and normal to the wind). Synthesis by the
spectral representation (Shinozuka & Deodatis 1991): per frequency the
coherence matrix is Cholesky-factorised, ``u_j(t) = Re Σ_k Σ_m L_jm(f_k)
√(2 S(f_k) Δf) e^{i(2π f_k t + φ_mk)}``, summed by one inverse real FFT.
Nothing is rescaled afterwards; the tests check the synthesised PSD and
coherence against the targets. The mean speed is uniform along the cable.

Scenario SPEC (``shm simulate --scenario``, the API's ``scenario`` string)
-----------------------------------------------------------------------
A comma-separated list; the first item may be the time behaviour alone::

    fluctuating,U=12,TI=0.15,dir=90,duration=60
    constant,U=20,dir=90
    growing,U=25,rise=30
    instantaneous,load=point,F=2000,s=46.7,pulse=0.2
    fluctuating,U=15,dirvar=20,dirperiod=30,spectrum=vonkarman,Lu=150,seed=3

=============  =====================================================  =========
key            meaning                                                default
=============  =====================================================  =========
(first) time   instantaneous | constant | growing | fluctuating       fluctuating
load           distributed (wind drag) | point (a force at one node)  distributed
U              mean wind speed [m/s] (distributed)                    10
F              force magnitude [N] (point)                            required
s              point-load position along the cable from the deck [m]  mid-length
dir            direction the wind blows towards [deg] (see above)     90
sense          + or − (reverses the direction)                        +
dirvar         amplitude of a sinusoidal direction swing [deg]        0 (fixed)
dirperiod      period of that swing [s]                               60
duration       simulated time [s]                                     60
rise           ramp time of ``growing`` [s]                           duration
pulse          length of ``instantaneous`` [s]                        0.1
TI             turbulence intensity σ_u/U (fluctuating)               0.15
spectrum       kaimal | vonkarman                                     kaimal
Lu             integral length scale [m]                              100
cv, cl         Davenport decay, vertical / lateral                    10, 7
fmax           highest synthesised frequency [Hz]                     10
rho            air density [kg/m³]                                    1.225
CD, D          drag coefficient, diameter [m]                         the cable's
seed           random seed of the turbulence                          0
=============  =====================================================  =========

Time behaviour (Table 4 "application time"): ``instantaneous`` acts for
``pulse`` seconds then stops (free vibration follows, still damped by the
air); ``constant`` is applied in full at t = 0 (a step); ``growing`` ramps
the wind speed linearly from 0 to ``U`` over ``rise`` s and holds;
``fluctuating`` is the mean plus turbulence, meant to start from the
static deflection under the mean wind (:meth:`WindLoad.mean_force`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from model.errors import ModelInputError

TIME_KINDS = ("instantaneous", "constant", "growing", "fluctuating")
LOAD_KINDS = ("distributed", "point")
SPECTRA = ("kaimal", "vonkarman")

RHO_AIR = 1.225
"""Air density at 15 °C, sea level [kg/m³]."""


@dataclass(frozen=True)
class WindScenario:
    """One Table 4 scenario (seed §6): load type, time behaviour, vector, direction dynamics.

    Attributes
    ----------
    time: ``instantaneous`` | ``constant`` | ``growing`` | ``fluctuating``.
    load: ``distributed`` (drag along the whole cable) | ``point`` (a force at one node).
    U_ms: mean wind speed [m/s] (distributed).
    force_n: force magnitude [N] (point).
    s_m: point-load position along the cable from the lower anchorage [m]; None = mid-length.
    direction_deg: direction the wind blows towards, from +x towards +z [deg].
    sense: +1 or −1 (reverses the direction).
    direction_amplitude_deg, direction_period_s: sinusoidal swing of the direction
        (amplitude 0 = fixed direction, Table 4 "Fix"; > 0 = "Variable").
    duration_s: simulated time [s].
    rise_s: ramp time of ``growing`` [s]; None = duration.
    pulse_s: duration of ``instantaneous`` [s].
    TI: turbulence intensity σ_u / U.
    spectrum: ``kaimal`` | ``vonkarman``.
    length_scale_m: integral length scale of the spectrum [m].
    coherence_vertical, coherence_lateral: Davenport decay coefficients.
    f_max_hz: highest synthesised turbulence frequency [Hz].
    rho_kg_m3: air density.
    C_D, D_m: drag coefficient and diameter overriding the cable's (None = the cable's).
    seed: seed of the turbulence realisation.
    speed_history, direction_history: ``((t_s, value), ...)`` replayed from stored
        conditions (the mean speed / direction then follow these, linearly interpolated).
    """

    time: str = "fluctuating"
    load: str = "distributed"
    U_ms: float = 10.0
    force_n: float | None = None
    s_m: float | None = None
    direction_deg: float = 90.0
    sense: int = 1
    direction_amplitude_deg: float = 0.0
    direction_period_s: float = 60.0
    duration_s: float = 60.0
    rise_s: float | None = None
    pulse_s: float = 0.1
    TI: float = 0.15
    spectrum: str = "kaimal"
    length_scale_m: float = 100.0
    coherence_vertical: float = 10.0
    coherence_lateral: float = 7.0
    f_max_hz: float = 10.0
    rho_kg_m3: float = RHO_AIR
    C_D: float | None = None
    D_m: float | None = None
    seed: int = 0
    speed_history: tuple[tuple[float, float], ...] = field(default=(), repr=False)
    direction_history: tuple[tuple[float, float], ...] = field(default=(), repr=False)

    def __post_init__(self) -> None:
        def bad(key: str, reason: str) -> ModelInputError:
            return ModelInputError("scenario", f"{key}: {reason}")

        if self.time not in TIME_KINDS:
            raise bad("time", f"must be one of {', '.join(TIME_KINDS)}, got {self.time!r}")
        if self.load not in LOAD_KINDS:
            raise bad("load", f"must be one of {', '.join(LOAD_KINDS)}, got {self.load!r}")
        if self.spectrum not in SPECTRA:
            raise bad("spectrum", f"must be one of {', '.join(SPECTRA)}, got {self.spectrum!r}")
        if self.sense not in (1, -1):
            raise bad("sense", f"must be + or -, got {self.sense!r}")
        for name, key, lo, strict in (
            ("U_ms", "U", 0.0, False),
            ("duration_s", "duration", 0.0, True),
            ("pulse_s", "pulse", 0.0, True),
            ("TI", "TI", 0.0, False),
            ("length_scale_m", "Lu", 0.0, True),
            ("coherence_vertical", "cv", 0.0, False),
            ("coherence_lateral", "cl", 0.0, False),
            ("f_max_hz", "fmax", 0.0, True),
            ("rho_kg_m3", "rho", 0.0, True),
            ("direction_period_s", "dirperiod", 0.0, True),
            ("direction_amplitude_deg", "dirvar", 0.0, False),
        ):
            v = getattr(self, name)
            ok = (
                isinstance(v, (int, float)) and math.isfinite(v) and (v > lo if strict else v >= lo)
            )
            if not ok:
                raise bad(key, f"must be a finite number {'>' if strict else '>='} {lo}, got {v!r}")
        if not math.isfinite(self.direction_deg):
            raise bad("dir", f"must be finite, got {self.direction_deg!r}")
        if self.TI > 1.0:
            raise bad("TI", f"must be <= 1 (a turbulence intensity), got {self.TI!r}")
        if self.U_ms > 100.0:
            raise bad("U", f"must be <= 100 m/s, got {self.U_ms!r}")
        if self.duration_s > 3600.0:
            raise bad("duration", f"must be <= 3600 s, got {self.duration_s!r}")
        for name, key in (("rise_s", "rise"), ("C_D", "CD"), ("D_m", "D"), ("force_n", "F")):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise bad(key, f"must be a finite number > 0, got {v!r}")
        if (
            isinstance(self.seed, bool)
            or not isinstance(self.seed, (int, np.integer))
            or not 0 <= self.seed < 2**63
        ):
            raise bad("seed", f"must be an integer >= 0, got {self.seed!r}")
        if self.s_m is not None and not (math.isfinite(self.s_m) and self.s_m >= 0):
            raise bad("s", f"must be a finite distance >= 0, got {self.s_m!r}")
        if self.load == "point" and self.force_n is None:
            raise bad("F", "a point load needs its force magnitude F [N]")
        for name, hist in (
            ("speed_history", self.speed_history),
            ("direction_history", self.direction_history),
        ):
            if hist:
                arr = np.asarray(hist, dtype=float)
                if arr.ndim != 2 or arr.shape[1] != 2 or not np.all(np.isfinite(arr)):
                    raise bad(name, "must be a sequence of finite (t_s, value) pairs")
                if np.any(np.diff(arr[:, 0]) < 0):
                    raise bad(name, "times must not decrease")
                if name == "speed_history" and np.any(arr[:, 1] < 0):
                    raise bad(name, "speeds must be >= 0")

    @property
    def sigma_u_ms(self) -> float:
        """Standard deviation of the along-wind turbulence, TI·U [m/s]."""
        return self.TI * self.reference_speed_ms

    @property
    def reference_speed_ms(self) -> float:
        """Mean speed used for the spectrum and coherence (history mean when replaying)."""
        if self.speed_history:
            return float(np.mean([v for _, v in self.speed_history]))
        return float(self.U_ms)

    @property
    def direction_dynamics(self) -> str:
        """Table 4 "dynamic of the force": ``fixed`` or ``variable``."""
        varying = self.direction_amplitude_deg > 0 or len(self.direction_history) > 1
        return "variable" if varying else "fixed"

    def with_(self, **changes: Any) -> WindScenario:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)


# SPEC keys -> (field, converter)
_SPEC_KEYS: dict[str, tuple[str, Any]] = {
    "time": ("time", str),
    "load": ("load", str),
    "u": ("U_ms", float),
    "f": ("force_n", float),
    "s": ("s_m", float),
    "dir": ("direction_deg", float),
    "sense": ("sense", None),
    "dirvar": ("direction_amplitude_deg", float),
    "dirperiod": ("direction_period_s", float),
    "duration": ("duration_s", float),
    "rise": ("rise_s", float),
    "pulse": ("pulse_s", float),
    "ti": ("TI", float),
    "spectrum": ("spectrum", str),
    "lu": ("length_scale_m", float),
    "cv": ("coherence_vertical", float),
    "cl": ("coherence_lateral", float),
    "fmax": ("f_max_hz", float),
    "rho": ("rho_kg_m3", float),
    "cd": ("C_D", float),
    "d": ("D_m", float),
    "seed": ("seed", int),
}
_FIELD_TO_KEY = {v[0]: k for k, v in _SPEC_KEYS.items()}
_KEY_SPELLING = {
    "u": "U", "f": "F", "ti": "TI", "lu": "Lu", "cd": "CD", "d": "D",
}  # fmt: skip


def _convert(key: str, conv: Any, raw: Any) -> Any:
    if conv is None:  # sense
        text = str(raw).strip()
        if text in ("+", "+1", "1", "positive"):
            return 1
        if text in ("-", "-1", "negative", "−"):
            return -1
        raise ModelInputError("scenario", f"sense: must be + or -, got {raw!r}")
    if conv is str:
        text = str(raw).strip().lower()
        return text if key == "time" else text.replace("_", "").replace("-", "")
    if isinstance(raw, bool):
        raise ModelInputError(
            "scenario", f"{_KEY_SPELLING.get(key, key)}: must be a number, got {raw!r}"
        )
    try:
        value = conv(raw)
    except (TypeError, ValueError):
        kind = "an integer" if conv is int else "a number"
        raise ModelInputError(
            "scenario", f"{_KEY_SPELLING.get(key, key)}: must be {kind}, got {raw!r}"
        ) from None
    if conv is int and isinstance(raw, float) and raw != int(raw):
        raise ModelInputError("scenario", f"{key}: must be an integer, got {raw!r}")
    return value


def scenario_from_mapping(
    data: Mapping[str, Any], base: WindScenario | None = None
) -> WindScenario:
    """A scenario from SPEC keys (case-insensitive), e.g. ``{"time": "constant", "U": 20}``.

    Unknown keys are refused (a typo must not silently fall back to a default).
    """
    if not isinstance(data, Mapping):
        raise ModelInputError("scenario", "must be a SPEC string or an object of SPEC keys")
    changes: dict[str, Any] = {}
    for raw_key, raw in data.items():
        key = str(raw_key).strip().lower()
        if key not in _SPEC_KEYS:
            known = ", ".join(sorted(_KEY_SPELLING.get(k, k) for k in _SPEC_KEYS))
            raise ModelInputError("scenario", f"unknown key {raw_key!r} (known: {known})")
        name, conv = _SPEC_KEYS[key]
        changes[name] = _convert(key, conv, raw)
    base = base or WindScenario()
    try:
        return replace(base, **changes)
    except TypeError as exc:  # pragma: no cover - defensive
        raise ModelInputError("scenario", str(exc)) from None


def parse_scenario_spec(spec: str, base: WindScenario | None = None) -> WindScenario:
    """Parse a scenario SPEC string (grammar in the module docstring).

    Raises
    ------
    ModelInputError("scenario", reason) on anything unusable.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise ModelInputError("scenario", "must be a non-empty SPEC such as 'fluctuating,U=12'")
    items = [p.strip() for p in spec.split(",") if p.strip()]
    data: dict[str, Any] = {}
    for i, item in enumerate(items):
        if "=" not in item:
            if i == 0 and item.lower() in TIME_KINDS:
                data["time"] = item.lower()
                continue
            if item.lower() in LOAD_KINDS:
                data["load"] = item.lower()
                continue
            raise ModelInputError(
                "scenario",
                f"item {item!r} is not KEY=VALUE "
                f"(the first item may be one of {', '.join(TIME_KINDS)})",
            )
        key, _, value = item.partition("=")
        if key.strip().lower() in {k.lower() for k in data}:
            raise ModelInputError("scenario", f"key {key.strip()!r} given twice")
        data[key.strip()] = value.strip()
    return scenario_from_mapping(data, base)


def scenario_to_spec(scenario: WindScenario) -> str:
    """The SPEC string of a scenario (non-default keys only); round-trips through the parser.

    Histories replayed from stored conditions are not expressible in a SPEC and are left out.
    """
    default = WindScenario()
    parts = [scenario.time]
    for f in fields(WindScenario):
        if f.name in ("time", "speed_history", "direction_history"):
            continue
        v = getattr(scenario, f.name)
        if v == getattr(default, f.name):
            continue
        key = _FIELD_TO_KEY[f.name]
        key = _KEY_SPELLING.get(key, key)
        if f.name == "sense":
            v = "+" if v > 0 else "-"
        parts.append(f"{key}={v}")
    return ",".join(parts)


def scenario_to_dict(scenario: WindScenario) -> dict[str, Any]:
    """JSON-able description of a scenario (all fields, SI)."""
    out = {f.name: getattr(scenario, f.name) for f in fields(WindScenario)}
    out["speed_history"] = [list(p) for p in scenario.speed_history]
    out["direction_history"] = [list(p) for p in scenario.direction_history]
    out["spec"] = scenario_to_spec(scenario)
    out["direction_dynamics"] = scenario.direction_dynamics
    return out


def scenario_from_conditions(
    conditions: Sequence[Mapping[str, Any]],
    *,
    mode: str = "design",
    base: WindScenario | None = None,
    segment_s: float | None = None,
) -> WindScenario:
    """A scenario from a cable's stored conditions (one mapping per record).

    Parameters
    ----------
    conditions:
        Each with ``wind_speed_ms`` and/or ``wind_direction_deg`` (CONTRACT.md
        record conditions; direction in this module's convention). Records
        without a wind speed are skipped.
    mode:
        ``design``: a fluctuating wind at the highest measured speed, blowing in
        the direction measured with it, direction swing = the circular spread of
        the measured directions (a "worst measured" scenario).
        ``replay``: the measured speeds and directions played one after another,
        each record lasting ``segment_s`` (default: duration / number of records),
        linearly interpolated, with turbulence on top if ``base.time`` is fluctuating.
    base:
        The other parameters (TI, spectrum, duration, seed ...); default :class:`WindScenario`.
    """
    base = base or WindScenario()
    rows = [c for c in conditions if c.get("wind_speed_ms") is not None]
    if not rows:
        raise ModelInputError("conditions", "no stored record carries a wind speed (wind_speed_ms)")
    speeds = np.array([float(c["wind_speed_ms"]) for c in rows])
    if not np.all(np.isfinite(speeds)) or np.any(speeds < 0):
        raise ModelInputError("conditions", "stored wind speeds must be finite and >= 0")
    dirs = np.array(
        [float(c.get("wind_direction_deg", base.direction_deg)) for c in rows], dtype=float
    )
    if mode == "design":
        i = int(np.argmax(speeds))
        ang = np.deg2rad(dirs)
        R = float(np.hypot(np.mean(np.cos(ang)), np.mean(np.sin(ang))))
        spread = (
            math.degrees(math.sqrt(max(0.0, -2.0 * math.log(max(R, 1e-12)))))
            if len(rows) > 1
            else 0.0
        )
        return replace(
            base,
            time="fluctuating",
            load="distributed",
            U_ms=float(speeds[i]),
            direction_deg=float(dirs[i]),
            direction_amplitude_deg=float(min(spread, 90.0)),
        )
    if mode == "replay":
        seg = segment_s if segment_s is not None else base.duration_s / len(rows)
        if not (math.isfinite(seg) and seg > 0):
            raise ModelInputError("segment_s", f"must be > 0, got {seg!r}")
        t = (np.arange(len(rows)) + 0.5) * seg
        return replace(
            base,
            load="distributed",
            U_ms=float(np.mean(speeds)),
            duration_s=float(seg * len(rows)),
            speed_history=tuple((float(a), float(b)) for a, b in zip(t, speeds, strict=True)),
            direction_history=tuple((float(a), float(b)) for a, b in zip(t, dirs, strict=True)),
        )
    raise ModelInputError("mode", f"must be 'design' or 'replay', got {mode!r}")


# ---------------------------------------------------------------- spectra
def kaimal_psd(f_hz: np.ndarray, U_ms: float, sigma_ms: float, L_m: float) -> np.ndarray:
    """One-sided Kaimal spectrum S_u(f) [(m/s)²/Hz], ∫ S df = σ² (REFERENCES.md §1.6)."""
    f = np.asarray(f_hz, dtype=float)
    a = L_m / U_ms
    return sigma_ms**2 * 4.0 * a / (1.0 + 6.0 * f * a) ** (5.0 / 3.0)


VON_KARMAN_C = 4.0 * math.pi * (math.gamma(1.0 / 3.0) / math.gamma(5.0 / 6.0)) ** 2
"""70.78…: the constant that makes the von Kármán spectrum integrate to σ² (usually quoted 70.8)."""


def von_karman_psd(f_hz: np.ndarray, U_ms: float, sigma_ms: float, L_m: float) -> np.ndarray:
    """One-sided von Kármán spectrum S_u(f) [(m/s)²/Hz], ∫ S df = σ² (REFERENCES.md §1.6).

    ``σ² (4 L/U) / (1 + C (f L/U)²)^{5/6}`` with C = 4π Γ(1/3)²/Γ(5/6)² ≈ 70.78.
    """
    f = np.asarray(f_hz, dtype=float)
    a = L_m / U_ms
    return sigma_ms**2 * 4.0 * a / (1.0 + VON_KARMAN_C * (f * a) ** 2) ** (5.0 / 6.0)


def turbulence_psd(f_hz: np.ndarray, scenario: WindScenario) -> np.ndarray:
    """The scenario's along-wind spectrum at ``f_hz``."""
    U = max(scenario.reference_speed_ms, 1e-6)
    fn = kaimal_psd if scenario.spectrum == "kaimal" else von_karman_psd
    return fn(f_hz, U, scenario.sigma_u_ms, scenario.length_scale_m)


def wind_unit_vector(direction_deg: float | np.ndarray, sense: int = 1) -> np.ndarray:
    """Unit vector(s) the wind blows towards: sense·(cos θ, 0, sin θ), θ from +x towards +z."""
    th = np.deg2rad(np.asarray(direction_deg, dtype=float))
    e = np.stack([np.cos(th), np.zeros_like(th), np.sin(th)], axis=-1)
    e[np.abs(e) < 1e-15] = 0.0  # exact zeros at multiples of 90°
    return sense * e


def davenport_coherence(
    f_hz: np.ndarray,
    positions_m: np.ndarray,
    U_ms: float,
    *,
    direction_deg: float = 90.0,
    c_vertical: float = 10.0,
    c_lateral: float = 7.0,
) -> np.ndarray:
    """Davenport root-coherence between points, ``(nf, N, N)`` (REFERENCES.md §1.6).

    γ_ij(f) = exp(−f √((C_v Δy)² + (C_l Δh)²) / U), Δy the vertical and Δh the
    horizontal separation normal to the mean wind (along-wind separation ignored).
    """
    X = np.asarray(positions_m, dtype=float)
    e = wind_unit_vector(direction_deg)
    lateral = np.array([-e[2], 0.0, e[0]])  # horizontal, normal to the wind
    dy = X[:, None, 1] - X[None, :, 1]
    dh = (X @ lateral)[:, None] - (X @ lateral)[None, :]
    dist = np.sqrt((c_vertical * dy) ** 2 + (c_lateral * dh) ** 2)
    f = np.asarray(f_hz, dtype=float)
    return np.exp(-f[:, None, None] * dist[None] / max(U_ms, 1e-6))


def synthesise_turbulence(
    positions_m: np.ndarray,
    scenario: WindScenario,
    sample_rate_hz: float,
    *,
    seed: int | None = None,
    chunk: int = 128,
) -> tuple[np.ndarray, np.ndarray]:
    """Along-wind turbulence ``u`` at the points, spectral representation with Cholesky.

    Parameters
    ----------
    positions_m: ``(N, 3)`` point coordinates.
    scenario: gives U, TI, spectrum, length scale, coherence, f_max and duration.
    sample_rate_hz: output rate; must exceed 2·f_max.
    seed: overrides ``scenario.seed``.
    chunk: frequencies factorised per batch (memory bound ``chunk·N²``).

    Returns
    -------
    t_s: ``(M,)`` with M = round(duration·rate), period = duration.
    u: ``(M, N)`` zero-mean fluctuations [m/s] (Gaussian, ergodic over the period).
    """
    X = np.asarray(positions_m, dtype=float)
    if X.ndim != 2 or X.shape[1] != 3:
        raise ModelInputError("positions_m", "must be an (N, 3) array")
    if sample_rate_hz <= 2.0 * scenario.f_max_hz:
        raise ModelInputError(
            "sample_rate_hz",
            f"must exceed 2·fmax = {2 * scenario.f_max_hz} Hz, got {sample_rate_hz}",
        )
    N = X.shape[0]
    T = scenario.duration_s
    M = max(4, round(T * sample_rate_hz))
    fs = M / T
    t = np.arange(M) / fs
    nfreq = M // 2 + 1
    f = np.arange(nfreq) / T
    rng = np.random.default_rng(scenario.seed if seed is None else seed)
    # One independent phase per (frequency, Cholesky column): drawn for all rfft bins so that a
    # realisation does not depend on fmax for the bins both share.
    phases = rng.uniform(0.0, 2.0 * np.pi, size=(nfreq, N))
    spec = np.zeros((nfreq, N), dtype=complex)
    use = np.nonzero((f > 0) & (f <= scenario.f_max_hz) & (np.arange(nfreq) < M / 2))[0]
    U = max(scenario.reference_speed_ms, 1e-6)
    if scenario.sigma_u_ms > 0 and use.size:
        amp = np.sqrt(2.0 * turbulence_psd(f[use], scenario) / T)  # √(2 S Δf)
        jitter = 1e-10 * np.eye(N)
        for lo in range(0, use.size, chunk):
            idx = use[lo : lo + chunk]
            gamma = davenport_coherence(
                f[idx],
                X,
                U,
                direction_deg=scenario.direction_deg,
                c_vertical=scenario.coherence_vertical,
                c_lateral=scenario.coherence_lateral,
            )
            Lc = np.linalg.cholesky(gamma + jitter)
            spec[idx] = (
                np.einsum("kjm,km->kj", Lc, np.exp(1j * phases[idx])) * amp[lo : lo + chunk, None]
            )
    # u_j(t) = Re Σ_k B_jk e^{i2πf_k t}; irfft computes (1/M)[B_0 + 2 Re Σ B_k e^{...}]
    u = np.fft.irfft(spec * (M / 2.0), n=M, axis=0)
    return t, u


# ---------------------------------------------------------------- drag
def cable_tangents(X0: np.ndarray) -> np.ndarray:
    """Unit tangents at the nodes of a static profile ``(N, 3)`` (central differences)."""
    X0 = np.asarray(X0, dtype=float)
    d = np.gradient(X0, axis=0)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def tributary_lengths(X0: np.ndarray) -> np.ndarray:
    """Length of cable each node represents: half of each adjacent segment [m]."""
    seg = np.linalg.norm(np.diff(np.asarray(X0, dtype=float), axis=0), axis=1)
    out = np.zeros(len(seg) + 1)
    out[:-1] += 0.5 * seg
    out[1:] += 0.5 * seg
    return out


def _normal_relative(
    W: np.ndarray, V: np.ndarray, tangents: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Relative velocity normal to the cable, v_n = P (W − V), and its magnitude."""
    rel = W - V
    vn = rel - np.einsum("ij,ij->i", rel, tangents)[:, None] * tangents
    return vn, np.sqrt(np.einsum("ij,ij->i", vn, vn))


def drag_force(
    W: np.ndarray, V: np.ndarray, tangents: np.ndarray, k_n_s2_per_m2: np.ndarray
) -> np.ndarray:
    """Nodal drag ``k |v_n| v_n``, v_n = (W − V) normal to the tangents (seed eq. 30).

    ``k = ½ ρ C_D D ℓ`` per node [kg/m]; W, V ``(N, 3)`` [m/s]; returns ``(N, 3)`` [N].
    """
    vn, mag = _normal_relative(W, V, tangents)
    return (k_n_s2_per_m2 * mag)[:, None] * vn


def drag_jacobian(
    W: np.ndarray,
    V: np.ndarray,
    tangents: np.ndarray,
    k_n_s2_per_m2: np.ndarray,
    *,
    full: bool = False,
) -> np.ndarray:
    """dF/dV of :func:`drag_force`: ``−k (|v_n| P + v_n v_nᵀ/|v_n|)``, P = I − ττᵀ.

    Returns the diagonal ``(N, 3)`` (what the implicit integrator takes) or, with
    ``full=True``, the ``(N, 3, 3)`` blocks (the aerodynamic damping matrix is minus them).
    """
    vn, mag = _normal_relative(W, V, tangents)
    safe = np.where(mag > 1e-12, mag, 1.0)
    if full:
        P = np.eye(3)[None] - tangents[:, :, None] * tangents[:, None, :]
        outer = vn[:, :, None] * vn[:, None, :] / safe[:, None, None]
        outer[mag <= 1e-12] = 0.0
        return -k_n_s2_per_m2[:, None, None] * (mag[:, None, None] * P + outer)
    diagP = 1.0 - tangents**2
    outer = np.where(mag[:, None] > 1e-12, vn**2 / safe[:, None], 0.0)
    return -k_n_s2_per_m2[:, None] * (mag[:, None] * diagP + outer)


class WindLoad:
    """A scenario on a cable model: CORE's ``Load`` protocol (force, velocity_jacobian).

    Parameters
    ----------
    X0: ``(N, 3)`` static node positions of the discrete model.
    scenario: the :class:`WindScenario`.
    C_D, D_m: the cable's drag coefficient and diameter (the scenario may override them).
    p_m: unstretched node positions from the deck (to place a point load); default from X0.
    sample_rate_hz: rate of the precomputed wind field (linear interpolation between samples).
    seed: overrides the scenario's seed.
    turbulence: a precomputed ``(t_s, u)`` realisation to share between models with the
        same nodes (the damper study uses one realisation for every configuration).
    """

    def __init__(
        self,
        X0: np.ndarray,
        scenario: WindScenario,
        *,
        C_D: float,
        D_m: float,
        p_m: np.ndarray | None = None,
        sample_rate_hz: float | None = None,
        seed: int | None = None,
        turbulence: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        self.scenario = scenario
        self.X0 = np.asarray(X0, dtype=float)
        N = self.X0.shape[0]
        self.tangents = cable_tangents(self.X0)
        self.lengths_m = tributary_lengths(self.X0)
        cd = scenario.C_D if scenario.C_D is not None else C_D
        d = scenario.D_m if scenario.D_m is not None else D_m
        self.C_D, self.D_m = float(cd), float(d)
        self.k = 0.5 * scenario.rho_kg_m3 * self.C_D * self.D_m * self.lengths_m
        rate = sample_rate_hz or max(40.0, 4.0 * scenario.f_max_hz)
        T = scenario.duration_s
        if scenario.time == "fluctuating" and scenario.load == "distributed" and scenario.TI > 0:
            if turbulence is None:
                turbulence = synthesise_turbulence(self.X0, scenario, rate, seed=seed)
            t_u, u = turbulence
            if u.shape[1] != N:
                raise ModelInputError("turbulence", f"has {u.shape[1]} points, the model {N}")
            self._t = np.append(t_u, T)  # periodic: close the period for interpolation
            self._u = np.vstack([u, u[:1]])
        elif scenario.time == "fluctuating" and scenario.load == "point" and scenario.TI > 0:
            if turbulence is None:
                mid = self.X0[[N // 2]]
                turbulence = synthesise_turbulence(mid, scenario, rate, seed=seed)
            t_u, u = turbulence
            self._t = np.append(t_u, T)
            self._u = np.vstack([u[:, :1], u[:1, :1]])
        else:
            self._t = np.array([0.0, T])
            self._u = np.zeros((2, 1))
        self._dtg = float(self._t[1] - self._t[0])
        self._cache: dict[float, np.ndarray] = {}
        fixed = not scenario.direction_history and scenario.direction_amplitude_deg == 0
        self._e0 = wind_unit_vector(scenario.direction_deg, scenario.sense) if fixed else None
        if scenario.load == "point":
            p = (
                np.asarray(p_m, dtype=float)
                if p_m is not None
                else np.concatenate(
                    [[0.0], np.cumsum(np.linalg.norm(np.diff(self.X0, axis=0), axis=1))]
                )
            )
            s = scenario.s_m if scenario.s_m is not None else 0.5 * p[-1]
            if s > p[-1] * (1 + 1e-9):
                raise ModelInputError("scenario", f"s: {s} m is beyond the cable ({p[-1]:.3f} m)")
            self.point_node = int(np.clip(np.argmin(np.abs(p - s)), 1, N - 2))
        else:
            self.point_node = None

    @property
    def turbulence(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The realisation ``(t_s, u (M, N))`` of a distributed fluctuating wind, else None.

        Pass it as ``turbulence=`` to another model with the same nodes to share it.
        """
        if self.scenario.time != "fluctuating" or self.scenario.load != "distributed":
            return None
        if self._u.shape[1] != self.X0.shape[0]:
            return None
        return self._t[:-1], self._u[:-1]

    # time functions -------------------------------------------------
    def mean_speed(self, t: float) -> float:
        """Mean wind speed at time t (the scenario's time behaviour) [m/s]."""
        sc = self.scenario
        if sc.speed_history:
            h = np.asarray(sc.speed_history)
            base = float(np.interp(t, h[:, 0], h[:, 1]))
        else:
            base = sc.U_ms
        if sc.time == "instantaneous":
            return base if t < sc.pulse_s else 0.0
        if sc.time == "growing":
            rise = sc.rise_s if sc.rise_s is not None else sc.duration_s
            return base * min(1.0, max(t, 0.0) / rise)
        return base

    def direction_deg(self, t: float) -> float:
        """Wind direction at time t [deg]."""
        sc = self.scenario
        if sc.direction_history:
            h = np.asarray(sc.direction_history)
            # unwrap so that 350° -> 10° interpolates through 0°
            return float(np.interp(t, h[:, 0], np.rad2deg(np.unwrap(np.deg2rad(h[:, 1])))))
        return sc.direction_deg + sc.direction_amplitude_deg * math.sin(
            2.0 * math.pi * t / sc.direction_period_s
        )

    def point_factor(self, t: float) -> float:
        """Time factor of a point load: pulse, 1, ramp, or (1 + u/U)² (drag-like gusts)."""
        sc = self.scenario
        if sc.time == "instantaneous":
            return 1.0 if t < sc.pulse_s else 0.0
        if sc.time == "growing":
            rise = sc.rise_s if sc.rise_s is not None else sc.duration_s
            return min(1.0, max(t, 0.0) / rise)
        if sc.time == "fluctuating" and sc.U_ms > 0:
            return (1.0 + float(self._fluct(t)[0]) / sc.U_ms) ** 2
        return 1.0

    def _fluct(self, t: float) -> np.ndarray:
        T = self.scenario.duration_s
        tt = t % T if t >= 0 else 0.0
        x = tt / self._dtg
        i = min(int(x), self._u.shape[0] - 2)
        w = x - i
        return (1.0 - w) * self._u[i] + w * self._u[i + 1]

    def _fluct_many(self, t_s: np.ndarray) -> np.ndarray:
        """:meth:`_fluct` at many times at once ``(nt, points)`` (same periodic interpolation)."""
        t = np.asarray(t_s, dtype=float)
        tt = np.where(t >= 0, np.mod(t, self.scenario.duration_s), 0.0)
        x = tt / self._dtg
        i = np.minimum(x.astype(int), self._u.shape[0] - 2)
        w = (x - i)[:, None]
        return (1.0 - w) * self._u[i] + w * self._u[i + 1]

    def _directions_deg(self, t_s: np.ndarray) -> np.ndarray:
        """:meth:`direction_deg` at many times at once ``(nt,)``."""
        sc = self.scenario
        t = np.asarray(t_s, dtype=float)
        if sc.direction_history:
            h = np.asarray(sc.direction_history)
            return np.interp(t, h[:, 0], np.rad2deg(np.unwrap(np.deg2rad(h[:, 1]))))
        return sc.direction_deg + sc.direction_amplitude_deg * np.sin(
            2.0 * np.pi * t / sc.direction_period_s
        )

    def _unit(self, t: float) -> np.ndarray:
        sc = self.scenario
        if self._e0 is not None:
            return self._e0
        th = math.radians(self.direction_deg(t))
        return sc.sense * np.array([math.cos(th), 0.0, math.sin(th)])

    def wind_velocity(self, t: float) -> np.ndarray:
        """Wind velocity at the nodes ``(N, 3)`` [m/s] (distributed loads)."""
        W = self._cache.get(t)
        if W is not None:
            return W
        mean = self.mean_speed(t)
        e = self._unit(t)
        if self.scenario.time == "fluctuating":
            W = (mean + self._fluct(t))[:, None] * e[None, :]
            if W.shape[0] != self.X0.shape[0]:  # a single-point realisation
                W = np.broadcast_to(W, self.X0.shape)
        else:
            W = np.broadcast_to(mean * e, self.X0.shape)
        if len(self._cache) >= 4:  # the integrator revisits a few recent times
            self._cache.pop(next(iter(self._cache)))
        self._cache[t] = W
        return W

    # Load protocol --------------------------------------------------
    def force(self, t: float, U: np.ndarray, V: np.ndarray) -> np.ndarray:
        """External nodal forces ``(N, 3)`` [N] at time t for velocities V."""
        if self.scenario.load == "point":
            F = np.zeros_like(self.X0)
            e = wind_unit_vector(self.direction_deg(t), self.scenario.sense)
            F[self.point_node] = self.scenario.force_n * self.point_factor(t) * e
            return F
        return drag_force(self.wind_velocity(t), np.asarray(V), self.tangents, self.k)

    def velocity_jacobian(self, t: float, U: np.ndarray, V: np.ndarray) -> np.ndarray | None:
        """Diagonal dF/dV ``(N, 3)`` (≤ 0); None for a point load (a prescribed force)."""
        if self.scenario.load == "point":
            return None
        return drag_jacobian(self.wind_velocity(t), np.asarray(V), self.tangents, self.k)

    # helpers for static and frequency-domain work ------------------
    def mean_force(self) -> np.ndarray:
        """Nodal force ``(N, 3)`` of the mean wind on the cable at rest (t = 0 direction)."""
        if self.scenario.load == "point":
            F = np.zeros_like(self.X0)
            F[self.point_node] = self.scenario.force_n * wind_unit_vector(
                self.direction_deg(0.0), self.scenario.sense
            )
            return F
        W = self._mean_wind()
        return drag_force(W, np.zeros_like(W), self.tangents, self.k)

    def _mean_wind(self) -> np.ndarray:
        e = wind_unit_vector(self.direction_deg(0.0), self.scenario.sense)
        return np.full(self.X0.shape[0], self.scenario.reference_speed_ms)[:, None] * e[None, :]

    def aerodynamic_damping_blocks(self) -> np.ndarray:
        """Linearised aerodynamic damping ``(N, 3, 3)`` [N s/m] about the mean wind, −dF/dV."""
        if self.scenario.load == "point":
            return np.zeros((self.X0.shape[0], 3, 3))
        W = self._mean_wind()
        return -drag_jacobian(W, np.zeros_like(W), self.tangents, self.k, full=True)

    def force_history(self, t_s: np.ndarray) -> np.ndarray:
        """Nodal forces ``(nt, N, 3)`` on the cable at rest (the wind's own forcing)."""
        zero = np.zeros_like(self.X0)
        return np.stack([self.force(float(t), zero, zero) for t in np.asarray(t_s, dtype=float)])

    def linear_force_history(self, t_s: np.ndarray) -> np.ndarray:
        """Forcing linearised about the mean wind for the frequency-domain screening ``(nt, N, 3)``.

        ``F ≈ F̄ + ρ C_D D ℓ |Ū_n| u_n`` (the ``2 Ū u`` term of the drag), with the
        aerodynamic damping taken separately by :meth:`aerodynamic_damping_blocks`.
        With a wind ``W = (Ū + u) e`` of direction ``e(t)`` and ``P = I − ττᵀ``,
        ``F̄ = k Ū² |Pe| Pe`` and ``dF/du = 2 k Ū |Pe| Pe``: both follow the direction
        and the (replayed) mean speed at each time, so a swinging or replayed wind is
        part of the forcing.
        """
        if self.scenario.load == "point" or self.scenario.time != "fluctuating":
            return self.force_history(t_s)
        t = np.asarray(t_s, dtype=float)
        sc = self.scenario
        if sc.speed_history:  # replayed mean speeds follow the records
            h = np.asarray(sc.speed_history)
            U = np.interp(t, h[:, 0], h[:, 1])[:, None, None]
        else:
            U = np.full((t.size, 1, 1), float(sc.U_ms))
        if self._e0 is not None:
            e = np.broadcast_to(self._e0, (t.size, 3))
        else:
            e = wind_unit_vector(self._directions_deg(t), self.scenario.sense)  # (nt, 3)
        tau = self.tangents
        Pe = e[:, None, :] - np.einsum("tj,nj->tn", e, tau)[:, :, None] * tau[None]  # (nt, N, 3)
        kPe = self.k[None, :, None] * np.linalg.norm(Pe, axis=2, keepdims=True) * Pe
        u = self._fluct_many(t)  # (nt, N) or (nt, 1)
        return kPe * U * (U + 2.0 * u[:, :, None])


def wind_load(
    model: Any, scenario: WindScenario, seed: int | None = None, **kwargs: Any
) -> WindLoad:
    """The scenario on a :class:`model.dynamics.CableModel` (its X0, p_m, cable C_D and D)."""
    cable = model.cable
    return WindLoad(
        model.X0,
        scenario,
        C_D=cable.C_D,
        D_m=cable.diameter_m,
        p_m=getattr(model, "p_m", None),
        seed=seed,
        **kwargs,
    )


__all__ = [
    "LOAD_KINDS",
    "RHO_AIR",
    "SPECTRA",
    "TIME_KINDS",
    "WindLoad",
    "WindScenario",
    "cable_tangents",
    "davenport_coherence",
    "drag_force",
    "drag_jacobian",
    "kaimal_psd",
    "parse_scenario_spec",
    "scenario_from_conditions",
    "scenario_from_mapping",
    "scenario_to_dict",
    "scenario_to_spec",
    "synthesise_turbulence",
    "tributary_lengths",
    "turbulence_psd",
    "von_karman_psd",
    "wind_load",
    "wind_unit_vector",
]
