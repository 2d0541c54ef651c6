"""The withheld-effect check of the diagnosis (``shm gap-benchmark``).

Each case is a field-like record set generated from a truth that contains one
effect (or none) with parameters drawn at random from the physical ranges of
:data:`TRUTH_RANGES`; the diagnosis runs blind on it and the named effect,
the recovered parameters and the held-out shrink are compared with the truth.

The truth is *not* the diagnosis's effect model: it is the full lumped-mass
model (CORE :func:`model.dynamics.build_model`, 51 nodes) linearised about its
static state and integrated in time, with

- ``bending_stiffness`` / ``boundary_restraint``: EI in the dynamics (FD bending,
  pinned / rotational end springs);
- ``damper``: physical dashpots (:class:`model.dynamics.Damper`) at the drawn
  distance, acting along z and along the in-plane normal (a guide-pipe ring);
- ``aerodynamic_damping``: quasi-steady relative-velocity drag under synthesised
  turbulent wind (WIND :func:`model.wind.wind_load`, Kaimal, TI 15 %), linearised
  about the mean wind of each block: the full 3×3 nodal damping ``−∂F/∂V`` and the
  buffeting force ``2 k Ū |Pe| Pe u'`` (tested against CORE's nonlinear drag:
  modal damping within 1e-4, the record within 5-6 % of its wind-induced part);
- ``temperature_tension``: tension changed through thermal strain, one
  ``build_model(temperature_delta_k=…)`` per block;
- ``support_excitation``: a narrow-band vertical motion of the lower anchorage
  (:class:`model.dynamics.SupportMotion`);
- ``sag_extensibility``: the effective axial stiffness changed (L0 re-chosen so
  the tension stays), which changes λ²;

ambient excitation by random nodal forces, inherent Rayleigh damping drawn per
case, accelerometer noise, the sensor at the cable's ``sensor_s_m``; the records
(a monitored day: :func:`day_climate`; several days: :func:`multi_day_climate`) are
identified by IDENT's :func:`model.identification.identify_modes` exactly like field
data (blocks of consecutive 16-s windows at 60 Hz).

Numerics of the truth: the trapezoidal rule (Newmark average acceleration) at
``dt = 1/240 s``, computed exactly mode by mode (:mod:`model.linear_response`:
the same numbers as CORE ``simulate(method="newmark", nonlinear=False)`` to
roundoff, ≈ 15× less CPU per 160-s block). For a linear system the
trapezoidal rule is exactly the bilinear map ``z = (1 + sΔt/2)/(1 − sΔt/2)``
of every pole, so the
identified poles are mapped back exactly, ``s = (2/Δt) tanh(s̃Δt/2)``
(:func:`dewarp_pole`); what is left is the identification's own error. The
baseline given to the diagnosis uses the truth's node count, so the FD
dispersion (−0.4 % at n = 5 with 51 nodes, REFERENCES §1.9) is common to both
and not mistaken for an effect.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace

import numpy as np

from model.cable import Cable, preset
from model.diagnosis import DEFAULT_N_MODES, diagnose, identify_block
from model.diagnosis.effects import EFFECTS
from model.diagnosis.features import Conditions, WindowFeatures
from model.errors import ModelInputError

EI_MAX = 2.5e5
"""Solid-section EI of a 40 cm² stay (I = A²/4π), REFERENCES §1.2."""


@dataclass(frozen=True)
class Range:
    """A drawn parameter: ``lo..hi`` (log-uniform when ``log``), with its source."""

    name: str
    lo: float
    hi: float
    log: bool
    source: str
    about: float | None = None
    """No-effect value inside a log range (``lo < about < hi``): the magnitude is then
    the distance ``|ln(value/about)|`` as a fraction of that side's ``ln(hi/about)``
    or ``ln(about/lo)``, and the side is drawn (a factor 0.5 is as large as 2)."""

    def draw(self, u: float, side: float = 1.0) -> float:
        """Value at the fraction ``u`` ∈ [0, 1] of the range (of the side ``side`` > 0
        above ``about``, else below, when ``about`` is set)."""
        if self.about is not None:
            end = self.hi if side > 0 else self.lo
            return self.about * (end / self.about) ** u
        if self.log:
            return math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo)))
        return self.lo + u * (self.hi - self.lo)


TRUTH_RANGES: dict[str, tuple[Range, ...]] = {
    "none": (),
    "bending_stiffness": (
        Range(
            "EI_nm2",
            1.2e3,
            EI_MAX,
            False,
            "EI_min (204 loose 5-mm wires) .. EI_max (solid 40 cm² section), REFERENCES §1.2",
        ),
    ),
    "boundary_restraint": (
        Range(
            "fixity",
            0.3,
            1.0,
            False,
            "χ = k_r/(k_r+sqrt(EI T)) from a hinge-like socket to a clamped one, "
            "EI = 0.5 EI_max known (REFERENCES §1.2, Mehrabi & Tabatabai 1998)",
        ),
    ),
    "sag_extensibility": (
        Range(
            "EA_factor",
            0.5,
            2.0,
            True,
            "effective axial stiffness of cable + anchorages/supports vs the model's "
            "(support compliance lowers it; Irvine 1981); magnitude |log2 factor|",
            about=1.0,
        ),
    ),
    "temperature_tension": (
        Range(
            "alpha_fraction",
            0.1,
            1.0,
            False,
            "effective (cable − structure) thermal strain as a fraction of the strand's "
            "α = 1.2e-5/K, the rigid-support bound, REFERENCES §1.5",
        ),
    ),
    "damper": (
        Range(
            "c_ns_per_m",
            1.0e4,
            3.0e5,
            True,
            "guide-pipe / neoprene ring / small dashpot at the anchorage exit, up to "
            "≈ c_opt,1 (3e5 at a/L = 1 %), REFERENCES §1.3",
        ),
        Range(
            "a_m",
            0.5,
            1.5,
            False,
            "a/L = 0.5-1.6 %: rings and guide pipes sit at the anchorage exit, REFERENCES §1.3",
        ),
    ),
    "aerodynamic_damping": (
        Range(
            "C_D",
            0.3,
            1.2,
            False,
            "critical-regime 0.3 .. subcritical 1.2 on an HDPE pipe D = 0.16 m, "
            "REFERENCES §1.4 (Roshko 1961)",
        ),
    ),
    "support_excitation": (
        Range(
            "accel_rms_ms2",
            0.003,
            0.03,
            True,
            "deck vertical ambient acceleration 0.3-3 milli-g at a deck mode "
            "(Caetano 2007), REFERENCES §1.5",
        ),
        Range("f_s_hz", 0.5, 1.2, False, "first vertical deck modes of cable-stayed bridges"),
    ),
}
"""Effect -> the drawn parameters. The first one is the effect's magnitude."""


@dataclass(frozen=True)
class BenchmarkConfig:
    """Size and numerics of the benchmark: by default a monitored day, 24 hourly blocks
    of 10 consecutive 16-s windows (the climate of :func:`day_climate`; blocks spanning
    more than a day take :func:`multi_day_climate`'s)."""

    n_blocks: int = 24
    windows_per_block: int = 10
    window_s: float = 16.0
    sample_rate_hz: float = 60.0
    dt_s: float = 1.0 / 240.0
    nodes: int = 51
    n_modes: int = DEFAULT_N_MODES
    noise_ms2: float = 0.002
    force_n_per_node: float = 30.0
    force_dt_s: float = 1.0 / 40.0  # ambient force sampled at 40 Hz, linear in between
    spinup_s: float = 60.0  # from rest before the first block (≈ 1/(ζ ω) of mode 1)
    block_spacing_s: float = 3600.0  # hourly blocks: a day in 24
    norte_probability: float = 0.5  # a norte sets in during the day (Oct-Mar season)
    # several days (multi_day_climate): a norte lasts 1-3 days and sets in with this
    # probability on a day not inside one: ≈ 20 a 151-day season, 0.13 per calendar day
    norte_days: tuple[float, float] = (1.0, 3.0)
    norte_onset_per_day: float = 0.18
    diameter_m: float = 0.16
    sensor_s_m: float = (
        6.0  # at the seed's 2 m a damper at the anchorage exit would sit on the sensor
    )
    n_folds: int = 4
    # the diagnosis told how well the model's frequency scale (T/m) is known [%] (its
    # --scale-prior-pct); None: not at all, as in the field. The truth's scale is the
    # model's own, so any value is a correct prior here: what the effects need of it
    scale_prior_pct: float | None = None


@dataclass(frozen=True)
class TruthCase:
    """One withheld-effect case."""

    case_id: int
    effect: str
    magnitude: float  # fraction of the first range, 0..1
    params: dict[str, float]
    seed: int
    inherent: tuple[float, float] = (0.03, 5e-5)  # Rayleigh α [1/s], β [s]


def benchmark_cable(config: BenchmarkConfig) -> Cable:
    """The preset cable at the benchmark's node count, HDPE pipe diameter, no nodal dashpots."""
    return preset("papaloapan-sh7-c12").with_(
        nodes=config.nodes,
        c_node_kg_per_s=0.0,
        D_m=config.diameter_m,
        sensor_s_m=config.sensor_s_m,
    )


def snapped_position_m(cable: Cable, s_m: float) -> float:
    """Where CORE puts a damper asked for at ``s_m``: the nearest interior node."""
    l0 = cable.L0_m / (cable.nodes - 1)
    j = min(max(round(s_m / l0), 1), cable.nodes - 2)
    return j * l0


def draw_cases(
    n_per_effect: int, seed: int, effects: Sequence[str] | None = None
) -> list[TruthCase]:
    """Cases with magnitudes spread over each range (stratified: one per sub-interval)."""
    rng = np.random.default_rng(seed)
    names = list(effects) if effects is not None else list(TRUTH_RANGES)
    cases = []
    cid = 0
    for name in names:
        if name not in TRUTH_RANGES:
            raise ModelInputError("effects", f"unknown effect {name!r}")
        for k in range(n_per_effect):
            u0 = (k + rng.uniform()) / n_per_effect
            params = {}
            for j, r in enumerate(TRUTH_RANGES[name]):
                side = float(rng.choice((-1.0, 1.0))) if r.about is not None else 1.0
                params[r.name] = r.draw(u0 if j == 0 else float(rng.uniform()), side)
            inherent = (float(rng.uniform(0.02, 0.05)), float(rng.uniform(2e-5, 8e-5)))
            cases.append(
                TruthCase(
                    cid,
                    name,
                    u0 if TRUTH_RANGES[name] else 0.0,
                    params,
                    int(rng.integers(2**31)),
                    inherent,
                )
            )
            cid += 1
    return cases


def dewarp_pole(f_hz: float, zeta: float, dt_s: float) -> tuple[float, float]:
    """Continuous pole behind a pole of the trapezoidal-rule discretisation.

    The trapezoidal rule maps ``s`` to ``z = (1 + sΔt/2)/(1 − sΔt/2)``; a pole
    identified as ``s̃ = ln z/Δt`` came from ``s = (2/Δt) tanh(s̃ Δt/2)``.
    """
    w = 2 * math.pi * f_hz
    z = min(max(zeta, 0.0), 0.99)
    s_t = complex(-z * w, w * math.sqrt(1 - z * z))
    s = (2.0 / dt_s) * np.tanh(s_t * dt_s / 2.0)
    wn = abs(s)
    return wn / (2 * math.pi), -s.real / wn


@dataclass(frozen=True)
class DayClimate:
    """Hourly conditions of one monitored day at the bridge (per block, in time order)."""

    temperature_c: np.ndarray
    wind_speed_ms: np.ndarray
    wind_direction_deg: np.ndarray
    norte_onset_h: float | None
    norte_hours: tuple[tuple[float, float], ...] = ()
    """Every norte's (onset, end) in hours from the first block (several days only:
    :func:`multi_day_climate`; a day's norte holds to its end)."""


def _fair_weather(
    config: BenchmarkConfig, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Hours of the blocks and their weather without a norte (drawn in this order): the
    diurnal temperature cycle (26 ± 6 °C, peak at 15 h, ±0.7 °C), the sea breeze
    (4 ± 2.5 m/s, peak at 16 h) with its hour-to-hour Weibull scatter, and its direction
    (65-115°)."""
    nb = config.n_blocks
    h = np.arange(nb) * config.block_spacing_s / 3600.0
    temp = 26.0 + 6.0 * np.sin(2 * np.pi * (h - 9.0) / 24.0) + rng.normal(0.0, 0.7, nb)
    breeze = 4.0 + 2.5 * np.sin(2 * np.pi * (h - 10.0) / 24.0)
    wind = breeze * rng.weibull(4.0, nb) / 0.906  # hour-to-hour scatter, CV 0.28
    direction = rng.uniform(65.0, 115.0, nb)
    return h, temp, wind, direction


def day_climate(config: BenchmarkConfig, rng: np.random.Generator) -> DayClimate:
    """Conditions of the blocks: a diurnal temperature cycle, a sea breeze, maybe a norte.

    Assumed climate of the lower Papaloapan (Gulf coast of Veracruz, stated in
    docs/diagnosis.md): cable temperature ``26 + 6 sin(2π(h − 9)/24)`` °C ± 0.7;
    an onshore sea breeze of ``4 + 2.5 sin(2π(h − 10)/24)`` m/s (hourly means
    scattered by a Weibull factor, k = 4, mean 1) blowing at 90 ± 25° to the
    cable plane; with probability ``config.norte_probability`` a *norte*
    (cold-front wind of the Gulf, Oct-Mar) sets in at a random hour: the speed
    ramps over 3 h to an hourly mean of 9-16 m/s and holds, from another direction
    (55 ± 10°), and the temperature drops by 6 °C (nortes: ≈ 20 a season, 1-3 days,
    sustained 30-45 km/h with gusts to 90-110 km/h, a 5-8 °C drop within hours).
    """
    nb = config.n_blocks
    h, temp, wind, direction = _fair_weather(config, rng)
    onset = None
    if rng.uniform() < config.norte_probability:
        onset = float(rng.uniform(0.0, max(h[-1], 1.0)))
        peak = float(rng.uniform(9.0, 16.0))
        ramp = np.clip((h - onset) / 3.0, 0.0, 1.0)
        gust = peak * (1.0 + 0.1 * rng.standard_normal(nb))
        wind = (1.0 - ramp) * wind + ramp * gust
        direction = np.where(ramp > 0, rng.uniform(45.0, 65.0, nb), direction)
        temp = temp - 6.0 * ramp
    wind = np.clip(wind, 0.3, 20.0)
    return DayClimate(temp, wind, direction, onset)


def multi_day_climate(config: BenchmarkConfig, rng: np.random.Generator) -> DayClimate:
    """Conditions of blocks spanning several days: each day by :func:`day_climate`'s rules,
    the nortes as events that last days.

    The diurnal temperature cycle, the sea breeze with its hour-to-hour Weibull scatter
    and its direction are :func:`day_climate`'s, hour by hour. Nortes: on every day that
    does not start inside one, a norte sets in with probability
    ``config.norte_onset_per_day`` at a uniformly drawn hour of that day; it lasts a
    uniformly drawn ``config.norte_days`` (1-3 days), ramping over 3 h to its own hourly
    mean of 9-16 m/s (±10 % per hour) from 55 ± 10° with the 6 °C drop (as in
    :func:`day_climate`), and dies out over its last 3 h back to the breeze. The onset
    probability is the season's (≈ 20 nortes in the 151 days of November-March lasting
    1-3 days, geo-mexico.com "Nortes" 2011: 0.13 onsets per calendar day, 0.18 per day not
    inside a norte), which gives about the windy-hour fraction of :func:`day_climate`'s
    single days (a norte on half of them from a random hour: ≈ 24 % of hours above
    8 m/s), so a week is more of the same weather, not a windier one.
    """
    nb = config.n_blocks
    h, temp, wind, direction = _fair_weather(config, rng)
    events: list[tuple[float, float]] = []
    end = -math.inf
    for day in range(math.ceil((h[-1] + 1e-9) / 24.0) or 1):
        t0 = 24.0 * day
        if end > t0 or rng.uniform() >= config.norte_onset_per_day:
            continue
        onset = t0 + float(rng.uniform(0.0, 24.0))
        end = onset + 24.0 * float(rng.uniform(*config.norte_days))
        peak = float(rng.uniform(9.0, 16.0))
        ramp = np.clip((h - onset) / 3.0, 0.0, 1.0) * np.clip((end - h) / 3.0, 0.0, 1.0)
        gust = peak * (1.0 + 0.1 * rng.standard_normal(nb))
        wind = (1.0 - ramp) * wind + ramp * gust
        direction = np.where(ramp > 0, rng.uniform(45.0, 65.0, nb), direction)
        temp = temp - 6.0 * ramp
        events.append((onset, end))
    wind = np.clip(wind, 0.3, 20.0)
    first = events[0][0] if events else None
    return DayClimate(temp, wind, direction, first, tuple(events))


def record_climate(config: BenchmarkConfig, rng: np.random.Generator) -> DayClimate:
    """The blocks' conditions: :func:`day_climate` when they span one day (the default
    24 hourly blocks), :func:`multi_day_climate` when they span more."""
    if config.n_blocks * config.block_spacing_s <= 86400.0 * (1 + 1e-9):
        return day_climate(config, rng)
    return multi_day_climate(config, rng)


def _truth_cable(case: TruthCase, cable: Cable) -> Cable:
    if case.effect == "sag_extensibility":
        from model.static import static_state

        k = case.params["EA_factor"]
        st = static_state(cable)
        T = st.mean_tension_n
        S = st.stretched_length_m
        L0 = S / (1.0 + T / (k * cable.EA_n))
        return cable.with_(E_pa=cable.E_pa * k, L0_m=L0)
    return cable


def _truth_model_kwargs(case: TruthCase, cable: Cable) -> dict:
    """``build_model`` arguments of the case's truth (all blocks; temperature per block)."""
    from model.dynamics import Damper

    th = cable.inclination_rad
    kwargs: dict = {
        "rayleigh_alpha_per_s": case.inherent[0],
        "rayleigh_beta_s": case.inherent[1],
    }
    if case.effect == "bending_stiffness":
        kwargs["EI_nm2"] = case.params["EI_nm2"]
    if case.effect == "boundary_restraint":
        EI = 0.5 * EI_MAX
        T = 2.78e6
        chi = min(case.params["fixity"], 0.999)
        kwargs["EI_nm2"] = EI
        kwargs["end_rotational_stiffness_nm_per_rad"] = (
            math.inf if chi >= 0.999 else chi / (1 - chi) * math.sqrt(EI * T)
        )
    if case.effect == "damper":
        # at the node CORE snaps it to; the first interior node when the drawn distance
        # is within half a segment of the anchorage (build_model refuses an anchorage node)
        a, c = snapped_position_m(cable, case.params["a_m"]), case.params["c_ns_per_m"]
        kwargs["dampers"] = (
            Damper(s_m=a, c_ns_per_m=c, axis=(0.0, 0.0, 1.0)),
            Damper(s_m=a, c_ns_per_m=c, axis=(-math.sin(th), math.cos(th), 0.0)),
        )
    return kwargs


def simulate_case_records(
    case: TruthCase, config: BenchmarkConfig
) -> tuple[list[list[np.ndarray]], list[Conditions], float]:
    """The case's records: per block its windows (2, n) of (y, z) acceleration, its
    conditions, and the integration step.

    The blocks are one continuous simulation: each block starts from the state
    the previous one ended in (after a spin-up from rest before the first), so the
    response is stationary apart from the slowly changing conditions. Each block
    is the linearised model integrated by the trapezoidal rule at ``config.dt_s``,
    computed exactly mode by mode (:mod:`model.linear_response`, the same numbers
    as CORE ``simulate(method="newmark", nonlinear=False)``); the records are the
    absolute acceleration at the sensor (the anchorage motion included), plus noise.
    """
    from model.dynamics import SupportMotion, build_model
    from model.linear_response import linear_trapezoid_response, trapezoid_modes

    rng = np.random.default_rng(case.seed)
    base = benchmark_cable(config)
    cable = _truth_cable(case, base)
    kwargs = _truth_model_kwargs(case, cable)
    climate = record_climate(config, rng)
    fs = config.sample_rate_hz
    every = round(1.0 / (fs * config.dt_s))
    dt = 1.0 / (fs * every)
    nwin = round(config.window_s * fs)
    U = V = None
    records: list[list[np.ndarray]] = []
    conds: list[Conditions] = []
    cache: dict = {}
    if case.effect == "support_excitation":
        # a deck mode: narrow band, 8 sinusoids within ±1 % of f_s with random phases,
        # one process for the whole day and continuous in the simulation's time (a jump
        # of the anchorage between blocks would ring every cable mode)
        f_s = case.params["f_s_hz"]
        a_rms = case.params["accel_rms_ms2"]
        fk = f_s * (1 + rng.uniform(-0.01, 0.01, 8))
        ph = rng.uniform(0, 2 * np.pi, 8)
        amp = a_rms * math.sqrt(2.0 / 8) / (2 * np.pi * fk) ** 2
    t_sim = 0.0
    for b in range(config.n_blocks):
        cond = Conditions(
            wind_speed_ms=float(climate.wind_speed_ms[b]),
            wind_direction_deg=float(climate.wind_direction_deg[b]),
            temperature_c=float(climate.temperature_c[b]),
        )
        kw = dict(kwargs)
        if case.effect == "temperature_tension":
            kw["temperature_delta_k"] = case.params["alpha_fraction"] * (cond.temperature_c - 20.0)
        key = kw.get("temperature_delta_k", 0.0)
        if key not in cache:
            cache.clear()
            model = build_model(cable, **kw)
            cache[key] = (
                model,
                None if case.effect == "aerodynamic_damping" else trapezoid_modes(model, dt),
            )
        model, modes = cache[key]
        spin = config.spinup_s if b == 0 else 0.0
        duration = spin + config.windows_per_block * config.window_s
        N = model.nodes
        # ambient forcing: independent per node, band-limited (sampled at force_dt_s and
        # interpolated linearly: spectrum ∝ sinc⁴, little above 30 Hz to alias into the band)
        tf = np.arange(0.0, duration + config.force_dt_s, config.force_dt_s)
        F = rng.standard_normal((len(tf), N, 3)) * config.force_n_per_node
        F[:, 0] = F[:, -1] = 0.0
        if case.effect == "aerodynamic_damping":
            from model.wind import WindScenario, wind_load

            sc = WindScenario(
                time="fluctuating",
                U_ms=cond.wind_speed_ms,
                direction_deg=cond.wind_direction_deg,
                duration_s=duration,
                C_D=case.params["C_D"],
                D_m=config.diameter_m,
                seed=int(rng.integers(2**31)),
            )
            wl = wind_load(model, sc)
            # quasi-steady drag linearised about the mean relative wind: the damping
            # −∂F/∂V at the mean wind and the buffeting 2 k Ū |Pe| Pe u'; the mean drag
            # (a static deflection) is left out: the hourly mean speed changes slowly in
            # the field, not as a step between blocks (tests/model/test_diagnosis_benchmark.py
            # checks this against CORE's nonlinear relative-velocity drag)
            F = F + wl.linear_force_history(tf) - wl.mean_force()[None]
            modes = trapezoid_modes(model, dt, wl.aerodynamic_damping_blocks())
        support = None
        if case.effect == "support_excitation":
            # tabulated at every step (a coarser table would put images of the deck
            # acceleration near its rate)
            ts = np.arange(round(duration / dt) + 1) * dt
            # faded in over the first half of the spin-up (the cable starts at rest)
            fade = 0.5 * (1 - np.cos(np.pi * np.clip((ts + t_sim) / (0.5 * config.spinup_s), 0, 1)))
            y = fade * np.sum(
                amp[None, :] * np.sin(2 * np.pi * fk[None, :] * (ts[:, None] + t_sim) + ph),
                axis=1,
            )
            lower = np.zeros((ts.size, 3))
            lower[:, 1] = y
            support = SupportMotion(t_s=ts, lower_m=lower)
        rec = linear_trapezoid_response(
            model,
            modes,
            duration,
            force_t_s=tf,
            force_n=F,
            output_every=every,
            U0=U,
            V0=V,
            support=support,
            points_m=[cable.sensor_s_m],
        )
        U, V = rec.U_end, rec.V_end
        t_sim += duration
        acc = rec.A[:, 0]  # (nt_out, 3): absolute acceleration at the sensor
        skip = round(spin * fs)
        windows = []
        for w in range(config.windows_per_block):
            seg = acc[skip + w * nwin : skip + (w + 1) * nwin]
            wrec = np.stack([seg[:, 1], seg[:, 2]])
            wrec = wrec + config.noise_ms2 * rng.standard_normal(wrec.shape)
            windows.append(wrec)
        records.append(windows)
        conds.append(cond)
    return records, conds, dt


def dewarp_features(feat: WindowFeatures, dt_s: float) -> WindowFeatures:
    """A block's features with every identified pole mapped back through the trapezoidal
    rule (:func:`dewarp_pole`): the frequency and its std, and each point of the damping's
    profile (its maximum and its 95 %/99 % ends) through the same map."""
    modes = []
    for m in feat.modes:
        z = m.damping_ratio if m.damping_ratio is not None else 0.0
        f_c, z_c = dewarp_pole(m.frequency_hz, z, dt_s)
        r = f_c / m.frequency_hz

        def dz(v: float | None, f: float = m.frequency_hz) -> float | None:
            # every point of the damping's profile through the same map
            return None if v is None else dewarp_pole(f, v, dt_s)[1]

        modes.append(
            replace(
                m,
                frequency_hz=f_c,
                frequency_std_hz=m.frequency_std_hz * r,
                damping_ratio=z_c if m.damping_ratio is not None else None,
                damping_ml=dz(m.damping_ml),
                damping_lower95=dz(m.damping_lower95),
                damping_upper95=dz(m.damping_upper95),
                damping_upper_bound=dz(m.damping_upper_bound),
            )
        )
    return replace(feat, modes=tuple(modes))


def identify_case_blocks(
    records: Sequence[Sequence[np.ndarray]],
    conditions: Sequence[Conditions],
    dt_s: float,
    config: BenchmarkConfig,
    prior_hz: Sequence[float] | None = None,
) -> list[WindowFeatures]:
    """Identify each block like field data, then map the poles back through the trapezoidal
    rule (:func:`dewarp_pole`)."""
    out = []
    for b, (windows, cond) in enumerate(zip(records, conditions, strict=True)):
        feat = identify_block(
            list(windows),
            config.sample_rate_hz,
            ("y", "z"),
            start_s=b * config.block_spacing_s,
            conditions=cond,
            n_modes=config.n_modes,
            prior_hz=prior_hz,
            window_starts_s=[
                b * config.block_spacing_s + w * config.window_s for w in range(len(windows))
            ],
        )
        out.append(dewarp_features(feat, dt_s))
    return out


def simulate_case_blocks(
    case: TruthCase, config: BenchmarkConfig, prior_hz: Sequence[float] | None = None
) -> list[WindowFeatures]:
    """Generate the case's record blocks in time order and identify each one."""
    records, conds, dt = simulate_case_records(case, config)
    return identify_case_blocks(records, conds, dt, config, prior_hz)


def truth_effect_values(case: TruthCase, cable: Cable | None = None) -> dict[str, float]:
    """The truth in the diagnosis's parameters (for the recovery table); the damper
    at the node CORE snapped it to, on the stretched chain the diagnosis's ``a`` lives on
    (:func:`model.diagnosis.effects.string_damper_eigen`: node ``j`` at ``j S/K``, the
    stretched segment; CORE places it at ``j l0`` on the unstretched length, 0.35 % less
    on the benchmark cable, which the fit on the truth's own poles recovers)."""
    p = case.params
    if case.effect == "bending_stiffness":
        return {"EI_nm2": p["EI_nm2"]}
    if case.effect == "damper":
        a = p["a_m"]
        if cable is not None:
            from model.static import static_state

            stretch = static_state(cable).stretched_length_m / cable.L0_m
            a = snapped_position_m(cable, a) * stretch
        return {"c_ns_per_m": p["c_ns_per_m"], "a_m": a}
    if case.effect == "aerodynamic_damping":
        return {"C_D": p["C_D"]}
    if case.effect == "temperature_tension":
        return {"alpha_eff_per_k": p["alpha_fraction"] * 1.2e-5}
    if case.effect == "support_excitation":
        return {"f_s_hz": p["f_s_hz"]}
    if case.effect == "sag_extensibility":
        return {"kappa": p["EA_factor"]}  # λ² ∝ EA at constant tension
    if case.effect == "boundary_restraint":
        return {"fixity": p["fixity"]}
    return {}


def run_case(case: TruthCase, config: BenchmarkConfig) -> dict:
    """Generate, identify and diagnose one case (top level: runs in a worker process)."""
    import time

    from model.diagnosis import model_context

    cable = benchmark_cable(config)
    if case.effect == "boundary_restraint":
        cable = cable.with_(EI_nm2=0.5 * EI_MAX)  # EI known to the model, the ends are not
    # The truth is simulated on the benchmark cable's own mesh, so the reference model
    # is that mesh too (continuum=False): the simulator's spatial dispersion is not an
    # unmodelled effect of the "real" cable here (field data use the continuum).
    ctx = model_context(cable, n_modes=config.n_modes, continuum=False)
    clock = [(time.perf_counter(), time.process_time())]
    records, conds, dt = simulate_case_records(case, config)
    clock.append((time.perf_counter(), time.process_time()))
    blocks = identify_case_blocks(records, conds, dt, config, prior_hz=ctx.f0_out.tolist())
    clock.append((time.perf_counter(), time.process_time()))
    ans = diagnose(
        cable, blocks, n_modes=config.n_modes, n_folds=config.n_folds, continuum=False,
        scale_prior_pct=config.scale_prior_pct,
    )  # fmt: skip
    clock.append((time.perf_counter(), time.process_time()))
    phases = ("truth", "identification", "diagnosis")
    named = ans["verdict"]["effect"]
    row = next((r for r in ans["effects"] if r["effects"] == [case.effect]), None)
    truth = truth_effect_values(case, cable)
    recovered = {}
    if row is not None:
        for k, v in truth.items():
            got = row["parameters"].get(k)
            recovered[k] = {
                "truth": v,
                "fitted": got,
                "std": row["parameter_std"].get(k),
                "std_systematic": row.get("parameter_std_systematic", {}).get(k),
                "status": row.get("parameter_status", {}).get(k),
            }
    return {
        "case_id": case.case_id,
        "effect": case.effect,
        "magnitude": case.magnitude,
        "params": case.params,
        "named": named,
        "named_effects": ans["verdict"]["effects"],
        "confidence": ans["verdict"]["confidence"],
        "correct": named == case.effect,
        "recovery": recovered,
        "shrink_pct": row["shrink_pct"] if row else None,
        "holdout_gap_before": row["holdout_gap_before"] if row else None,
        "holdout_gap_after": row["holdout_gap_after"] if row else None,
        "gap_quantity": row["gap_quantity"] if row else None,
        "evidence": row["evidence"] if row else None,
        "verdict_shrink_pct": ans["verdict"]["shrink_pct"],
        "n_modes_identified": int(np.mean([len(b.modes) for b in blocks])),
        "baseline": ans["baseline"],
        # wall and CPU seconds of each phase (CPU = the wall time on a quiet core)
        "timing_s": {k: clock[i + 1][0] - clock[i][0] for i, k in enumerate(phases)},
        "cpu_s": {k: clock[i + 1][1] - clock[i][1] for i, k in enumerate(phases)},
    }


def _run_case_star(args: tuple[TruthCase, BenchmarkConfig]) -> dict:
    case, config = args
    try:
        return run_case(case, config)
    except Exception as exc:
        return {
            "case_id": case.case_id,
            "effect": case.effect,
            "magnitude": case.magnitude,
            "params": case.params,
            "named": "error",
            "named_effects": ["error"],
            "confidence": 0.0,
            "correct": False,
            "recovery": {},
            "shrink_pct": None,
            "error": f"{type(exc).__name__}: {exc}",
        }


def gap_benchmark(
    *,
    n_per_effect: int = 6,
    seed: int = 0,
    effects: Sequence[str] | None = None,
    config: BenchmarkConfig | None = None,
    workers: int = 1,
    progress: Callable[[float], None] | None = None,
    run_effects: Sequence[str] | None = None,
) -> dict:
    """Run the withheld-effect benchmark: cases, confusion matrix, recovery, shrink.

    ``workers`` > 1 runs cases in a process pool (each case is one sequential
    simulation of its blocks). ``run_effects`` runs only those truths' cases out of
    the draw of ``effects`` (the same cases, ids and seeds as the whole draw's).
    """
    config = config or BenchmarkConfig()
    cases = draw_cases(n_per_effect, seed, effects)
    if run_effects is not None:
        unknown = set(run_effects) - {c.effect for c in cases}
        if unknown:
            raise ModelInputError("run_effects", f"not in the draw: {sorted(unknown)}")
        cases = [c for c in cases if c.effect in set(run_effects)]
    results: list[dict] = []
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            for i, r in enumerate(ex.map(_run_case_star, [(c, config) for c in cases])):
                results.append(r)
                if progress:
                    progress((i + 1) / len(cases))
    else:
        for i, c in enumerate(cases):
            results.append(_run_case_star((c, config)))
            if progress:
                progress((i + 1) / len(cases))
    return summarise(results, seed=seed, config=config)


def summarise(results: Sequence[dict], *, seed: int, config: BenchmarkConfig) -> dict:
    """Confusion matrix, accuracy by magnitude, upper-half accuracy, shrink, recovery."""
    labels = ["none", *EFFECTS, "error"]
    truths = [e for e in labels if any(r["effect"] == e for r in results)]
    named_labels = sorted(
        {r["named"] for r in results} | set(truths),
        key=lambda x: labels.index(x) if x in labels else 99,
    )
    confusion = {t: {n: 0 for n in named_labels} for t in truths}
    for r in results:
        confusion[r["effect"]][r["named"]] += 1
    per_effect = {}
    for t in truths:
        rs = [r for r in results if r["effect"] == t]
        upper = [r for r in rs if r["magnitude"] >= 0.5] if t != "none" else rs
        bins = []
        for lo in (0.0, 0.25, 0.5, 0.75):
            b = [
                r
                for r in rs
                if lo <= r["magnitude"] < lo + 0.25 or (lo == 0.75 and r["magnitude"] == 1.0)
            ]
            if b and t != "none":
                bins.append(
                    {
                        "magnitude": [lo, lo + 0.25],
                        "n": len(b),
                        "accuracy": float(np.mean([r["correct"] for r in b])),
                    }
                )
        shrinks = [r["shrink_pct"] for r in rs if r["correct"] and r["shrink_pct"] is not None]
        per_effect[t] = {
            "n": len(rs),
            "accuracy": float(np.mean([r["correct"] for r in rs])),
            "upper_half_n": len(upper),
            "upper_half_accuracy": float(np.mean([r["correct"] for r in upper])) if upper else None,
            "by_magnitude": bins,
            "median_shrink_pct_when_named": float(np.median(shrinks)) if shrinks else None,
        }
    none_rs = [r for r in results if r["effect"] == "none"]
    all_shrinks = [
        r["shrink_pct"]
        for r in results
        if r["correct"] and r["effect"] != "none" and r["shrink_pct"] is not None
    ]
    timed = [r["cpu_s"] for r in results if r.get("cpu_s")]
    median_time = {k: float(np.median([t[k] for t in timed])) for k in timed[0]} if timed else None
    total_cpu = float(sum(sum(t.values()) for t in timed)) if timed else None
    return {
        "seed": seed,
        "config": config.__dict__,
        "median_time_per_case_s": median_time,  # CPU s per phase
        "total_cpu_s": total_cpu,
        "cases": list(results),
        "labels": named_labels,
        "confusion": confusion,
        "per_effect": per_effect,
        "false_positives_on_none": sum(1 for r in none_rs if r["named"] != "none"),
        "median_shrink_pct_when_named": float(np.median(all_shrinks)) if all_shrinks else None,
    }


__all__ = [
    "EI_MAX",
    "TRUTH_RANGES",
    "BenchmarkConfig",
    "DayClimate",
    "Range",
    "TruthCase",
    "benchmark_cable",
    "day_climate",
    "dewarp_pole",
    "draw_cases",
    "gap_benchmark",
    "identify_case_blocks",
    "multi_day_climate",
    "record_climate",
    "run_case",
    "simulate_case_blocks",
    "simulate_case_records",
    "summarise",
]
