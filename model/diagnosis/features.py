"""Per-window features the gap diagnosis works on, and their stacked form.

A window's features are what the identification found in it (modal
frequencies per axis with their standard deviation, damping with its
standard deviation or only an upper bound), the conditions it was recorded
under (wind speed and direction, temperature), and its averaged spectrum,
from which peaks that belong to no cable mode are read.

The diagnosis never looks at raw samples: field records and the benchmark's
simulated records reach it through the same identification
(:func:`model.identification.identify_modes`) and
:func:`features_from_identification`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from model.errors import ModelInputError

AXIS_PLANE = {"x": "in", "y": "in", "z": "out"}
"""Plane of the modes an accelerometer axis sees: y (vertical) and x lie in the
cable's x-y plane ("in"), z is out of plane ("out")."""


@dataclass(frozen=True)
class Conditions:
    """Mean conditions over one window (NaN when not logged).

    wind_speed_ms: mean wind speed [m/s].
    wind_direction_deg: direction of the wind in the horizontal x-z plane,
        measured from +x towards +z: 90° blows along +z, perpendicular to the
        cable's plane (:func:`model.diagnosis.effects.wind_unit_vector`).
    temperature_c: cable (or air) temperature [°C].
    """

    wind_speed_ms: float = math.nan
    wind_direction_deg: float = math.nan
    temperature_c: float = math.nan

    @classmethod
    def from_mapping(cls, data: Mapping[str, float] | None) -> Conditions:
        """From the CONTRACT ``conditions`` object (each field optional)."""
        data = data or {}
        out = {}
        for key in ("wind_speed_ms", "wind_direction_deg", "temperature_c"):
            value = data.get(key)
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ModelInputError(f"conditions.{key}", f"must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ModelInputError(f"conditions.{key}", "must be finite")
            out[key] = float(value)
        if out.get("wind_speed_ms", 0.0) < 0:
            raise ModelInputError("conditions.wind_speed_ms", "must be >= 0")
        return cls(**out)


@dataclass(frozen=True)
class ModeObservation:
    """One identified mode in one window.

    ``damping_ratio``/``damping_std`` are None when the window could not resolve
    the damping; ``damping_upper_bound`` (the 99 % profile-likelihood upper end)
    then says what the window still tells, and ``damping_ml`` (the maximum of the
    profile likelihood) with ``damping_upper95`` (its 95 % upper end) describe the
    one-sided profile: flat below ``damping_ml`` down to the search floor, rising
    above it (IDENT's :class:`~model.identification.IdentifiedMode`). A resolved
    damping (two-sided profile) also keeps its 95 % lower end ``damping_lower95``:
    with ``damping_ml``, ``damping_upper95`` and ``damping_upper_bound`` these are the
    knots of the profile's signed root that the diagnosis's likelihood interpolates
    (:class:`model.diagnosis.fit.DampingProfiles`).
    """

    n: int
    axis: str
    frequency_hz: float
    frequency_std_hz: float
    damping_ratio: float | None = None
    damping_std: float | None = None
    damping_upper_bound: float | None = None
    damping_ml: float | None = None
    damping_upper95: float | None = None
    damping_lower95: float | None = None

    @property
    def plane(self) -> str:
        """ "in" or "out": the plane of the modes this axis sees."""
        return AXIS_PLANE[self.axis]


@dataclass(frozen=True)
class WindowFeatures:
    """Everything the diagnosis uses from one record window.

    start_s: window start [s] (any epoch; only the order and the spacing matter,
        for the time-blocked folds).
    modes: identified modes.
    conditions: mean conditions.
    frequency_hz, psd: the window's averaged spectrum per axis (optional), used
        for peaks that belong to no cable mode; ``psd`` has shape (n_axes, nf).
    axes: the axes of ``psd``'s rows.
    n_spectra: how many periodograms ``psd`` averages (the windows of the block):
        sets its sampling spread, ``var ln P̂ = ψ'(n_spectra)``.
    """

    start_s: float
    modes: tuple[ModeObservation, ...]
    conditions: Conditions = field(default_factory=Conditions)
    frequency_hz: np.ndarray | None = None
    psd: np.ndarray | None = None
    axes: tuple[str, ...] = ()
    n_spectra: int = 1


def averaged_spectra(
    windows: Sequence[np.ndarray], sample_rate_hz: float
) -> tuple[np.ndarray, np.ndarray]:
    """One-sided periodogram per axis [(unit)²/Hz], averaged over the windows.

    ``windows``: arrays (n_axes, n_samples); the mean of each window and axis is
    removed (boxcar, as the identification's spectrum). Windows of another length
    than the first are interpolated onto its grid. Returns (frequency_hz, psd) with
    psd of shape (n_axes, nf).
    """
    if not windows:
        raise ModelInputError("windows", "no windows given")
    dt = 1.0 / float(sample_rate_hz)
    n0 = np.asarray(windows[0]).shape[-1]
    grid = np.fft.rfftfreq(n0, dt)
    total = None
    for w in windows:
        x = np.atleast_2d(np.asarray(w, dtype=float))
        x = x - x.mean(axis=-1, keepdims=True)
        n = x.shape[-1]
        p = 2.0 * np.abs(np.fft.rfft(x, axis=-1)) ** 2 * dt / n
        if n != n0:
            f = np.fft.rfftfreq(n, dt)
            p = np.stack([np.interp(grid, f, row) for row in p])
        total = p if total is None else total + p
    return grid, total / len(windows)


def _positive_or_none(value: object) -> float | None:
    if value is None or isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    return float(value) if math.isfinite(value) and value > 0 else None


def _damping_likelihood(m: object) -> tuple[float | None, float | None]:
    """A window's damping as a *likelihood* (value, std), or (None, None) when censored.

    IDENT reports ``damping_ratio`` as a posterior mean under a log-uniform prior
    (the best single-window answer); blocks combined by the diagnosis must each
    bring their likelihood, not a posterior (its prior would be counted once per
    block, and the shrinkage flattens any trend, e.g. damping rising with wind).
    So: the profile maximum ``damping_ml`` with the std of its two-sided 95 %
    profile interval, ``(upper − lower)/(2·1.96)``; a one-sided interval (lower end
    at 0) is censored (``damping_ml`` and the upper ends are kept). Objects without a
    profile (other identifications) give their ``damping_ratio``/``damping_std``.
    """
    ml = _positive_or_none(getattr(m, "damping_ml", None))
    interval = getattr(m, "damping_interval", None)
    if ml is not None and interval is not None:
        lo, hi = (float(v) for v in interval)
        two_sided = lo > 0 and math.isfinite(hi) and hi > lo and getattr(m, "resolvable", True)
        return (ml, (hi - lo) / (2 * 1.959964)) if two_sided else (None, None)
    z = m.damping_ratio if getattr(m, "resolvable", True) else None  # type: ignore[attr-defined]
    zs = m.damping_std if z is not None else None  # type: ignore[attr-defined]
    return z, zs


def features_from_identification(
    identification: object,
    start_s: float,
    conditions: Conditions | Mapping[str, float] | None = None,
) -> WindowFeatures:
    """Features of one window from IDENT's ``Identification`` of that window.

    Modes whose frequency or its standard deviation is not finite and positive
    are dropped (they carry no information). A damping estimate flagged
    unresolvable keeps its upper bounds (99 % and 95 %) and the profile maximum.
    Modes whose frequency comes from the harmonic series fitted jointly to
    overlapping modes (``frequency_source == "series"``, heavily damped records
    with a prior) are dropped too: their frequencies are ``n f0 (1 + B n²)``,
    fully correlated through (f0, B), not measurements of each mode's own
    deviation, which is what the diagnosis reads (records with ζ ≤ 0.5 % never
    take that path); and ``"series_prior"`` modes (the same series fitted with the
    prior's f0 in the likelihood) for the same reason, and because their frequency
    holds the model's own prediction.
    """
    if not isinstance(conditions, Conditions):
        conditions = Conditions.from_mapping(conditions)
    obs = []
    for m in identification.modes:  # type: ignore[attr-defined]
        f, sf = float(m.frequency_hz), float(m.frequency_std_hz)
        if not (math.isfinite(f) and f > 0 and math.isfinite(sf) and sf > 0):
            continue
        if m.axis not in AXIS_PLANE:
            continue
        if getattr(m, "frequency_source", "mode") in ("series", "series_prior"):
            continue
        z, zs = _damping_likelihood(m)
        if z is not None and not (
            math.isfinite(z) and zs is not None and math.isfinite(zs) and zs > 0
        ):
            z, zs = None, None
        ub = getattr(m, "damping_upper_bound", None)
        if ub is not None and not (math.isfinite(ub) and ub > 0):
            ub = None
        ml = _positive_or_none(getattr(m, "damping_ml", None))
        interval = getattr(m, "damping_interval", None)
        u95 = _positive_or_none(interval[1]) if interval is not None else None
        lo95 = _positive_or_none(interval[0]) if interval is not None and z is not None else None
        obs.append(ModeObservation(int(m.n), m.axis, f, sf, z, zs, ub, ml, u95, lo95))
    freq = getattr(identification, "frequency_hz", None)
    psd = getattr(identification, "psd", None)
    axes = tuple(getattr(identification, "axes", ()))
    if psd is not None:
        psd = np.atleast_2d(np.asarray(psd, dtype=float))
        if psd.shape[0] != len(axes):
            # one averaged spectrum over all axes
            axes = ("+".join(axes),) if axes else ("all",)
            psd = psd[:1]
    return WindowFeatures(
        start_s=float(start_s),
        modes=tuple(obs),
        conditions=conditions,
        frequency_hz=None if freq is None else np.asarray(freq, dtype=float),
        psd=psd,
        axes=axes,
        n_spectra=max(int(getattr(identification, "n_windows", 1) or 1), 1),
    )


@dataclass(frozen=True)
class ObservationSet:
    """All mode observations of a set of windows, stacked into flat arrays.

    Index ``i`` is one (window, axis, mode) observation. ``window`` indexes the
    window in time order; conditions are broadcast to every observation of
    their window.
    """

    window: np.ndarray  # (no,) int
    n: np.ndarray  # (no,) int
    plane_out: np.ndarray  # (no,) bool: True for out-of-plane
    axis: np.ndarray  # (no,) str
    f_hz: np.ndarray
    f_std_hz: np.ndarray
    zeta: np.ndarray  # NaN when not resolved
    zeta_std: np.ndarray  # NaN when not resolved
    zeta_upper: np.ndarray  # NaN when no bound
    zeta_ml: np.ndarray  # profile-likelihood maximum of an unresolved damping (NaN: unknown)
    zeta_upper95: np.ndarray  # its 95 % upper end (NaN: unknown)
    zeta_lower95: np.ndarray  # 95 % lower end of a resolved damping's profile (NaN: unknown)
    wind_ms: np.ndarray
    wind_dir_deg: np.ndarray
    temperature_c: np.ndarray
    start_s: np.ndarray  # (nw,) window start times
    n_windows: int

    def subset(self, windows: np.ndarray) -> ObservationSet:
        """The observations of the given windows (indices into this set's windows)."""
        keep = np.isin(self.window, windows)
        kw = {k: getattr(self, k)[keep] for k in _OBS_FIELDS}
        return ObservationSet(**kw, start_s=self.start_s, n_windows=self.n_windows)

    @property
    def has_damping(self) -> np.ndarray:
        """Observations with a resolved damping estimate."""
        return np.isfinite(self.zeta)

    @property
    def has_bound(self) -> np.ndarray:
        """Observations with only an upper bound on damping."""
        return ~np.isfinite(self.zeta) & np.isfinite(self.zeta_upper)


_OBS_FIELDS = (
    "window",
    "n",
    "plane_out",
    "axis",
    "f_hz",
    "f_std_hz",
    "zeta",
    "zeta_std",
    "zeta_upper",
    "zeta_ml",
    "zeta_upper95",
    "zeta_lower95",
    "wind_ms",
    "wind_dir_deg",
    "temperature_c",
)


def stack_features(
    windows: Sequence[WindowFeatures], n_max: int | None = None
) -> tuple[ObservationSet, list[WindowFeatures]]:
    """Sort windows by start time and stack their mode observations.

    Returns the stacked set and the windows in the order used. Modes above
    ``n_max`` are left out. Raises ``ModelInputError("records", ...)`` when there
    is nothing to diagnose.
    """
    if not windows:
        raise ModelInputError("records", "no records given")
    order = sorted(range(len(windows)), key=lambda i: windows[i].start_s)
    ws = [windows[i] for i in order]
    rows: dict[str, list] = {k: [] for k in _OBS_FIELDS}
    for w_index, w in enumerate(ws):
        c = w.conditions
        for m in w.modes:
            if n_max is not None and m.n > n_max:
                continue
            rows["window"].append(w_index)
            rows["n"].append(m.n)
            rows["plane_out"].append(m.plane == "out")
            rows["axis"].append(m.axis)
            rows["f_hz"].append(m.frequency_hz)
            rows["f_std_hz"].append(m.frequency_std_hz)
            rows["zeta"].append(math.nan if m.damping_ratio is None else m.damping_ratio)
            rows["zeta_std"].append(math.nan if m.damping_std is None else m.damping_std)
            rows["zeta_upper"].append(
                math.nan if m.damping_upper_bound is None else m.damping_upper_bound
            )
            rows["zeta_ml"].append(math.nan if m.damping_ml is None else m.damping_ml)
            rows["zeta_upper95"].append(
                math.nan if m.damping_upper95 is None else m.damping_upper95
            )
            rows["zeta_lower95"].append(
                math.nan if m.damping_lower95 is None else m.damping_lower95
            )
            rows["wind_ms"].append(c.wind_speed_ms)
            rows["wind_dir_deg"].append(c.wind_direction_deg)
            rows["temperature_c"].append(c.temperature_c)
    if not rows["n"]:
        raise ModelInputError("records", "no identified modes in the records")
    arrays = {k: np.asarray(v) for k, v in rows.items()}
    arrays["window"] = arrays["window"].astype(int)
    arrays["n"] = arrays["n"].astype(int)
    arrays["plane_out"] = arrays["plane_out"].astype(bool)
    arrays["axis"] = arrays["axis"].astype(str)
    for k in _OBS_FIELDS[4:]:
        arrays[k] = arrays[k].astype(float)
    return (
        ObservationSet(
            **arrays,
            start_s=np.array([w.start_s for w in ws], dtype=float),
            n_windows=len(ws),
        ),
        ws,
    )


__all__ = [
    "AXIS_PLANE",
    "Conditions",
    "ModeObservation",
    "ObservationSet",
    "WindowFeatures",
    "averaged_spectra",
    "features_from_identification",
    "stack_features",
]
