"""Synthetic records: exact SDOF statistics, modal superposition, truth, seeding, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from model.cable import preset
from model.errors import ModelInputError
from model.identification import expected_periodogram
from model.synthetic import (
    _acceleration_autocov,
    _sdof_acceleration,
    irvine_symmetric_factor,
    kaimal_shape,
    string_frequencies_hz,
    synthetic_windows,
)

CABLE = preset("papaloapan-sh7-c12")


def _accel_autocov(f, z, tau):
    """White-force acceleration autocovariance at τ > 0 (unit intensity), its white part left
    out (docs/identification.md, "The acceleration kernel")."""
    w = 2 * math.pi * f
    a, b = z * w, w * math.sqrt(1 - z * z)
    g = z * (3 - 4 * z * z) / math.sqrt(1 - z * z)
    return (
        w / (4 * z) * np.exp(-a * tau) * ((1 - 4 * z * z) * np.cos(b * tau) - g * np.sin(b * tau))
    )


def test_generator_autocovariance_is_the_acceleration_kernel():
    """The state-space γ(k) = c Φ^k (P cᵀ + B) is the partial fraction's closed form at every
    lag k ≥ 1 (two derivations of one quantity), and lag 0 adds the white part 1/Δt."""
    dt = 1 / 60
    for f, z in ((0.3, 2e-4), (2.0, 0.01), (4.4, 0.02), (20.0, 0.3)):
        g = _acceleration_autocov(f, z, dt, 40)
        k = np.arange(40)
        closed = _accel_autocov(f, z, k * dt)
        assert g[1:] == pytest.approx(closed[1:], rel=1e-9, abs=1e-9 * abs(closed[0]))
        assert g[0] - closed[0] == pytest.approx(1 / dt, rel=1e-9)


def test_sdof_acceleration_has_the_exact_autocovariance():
    """The generated ARMA(2, 2) record has the target autocovariance: lags 0-8 relative to
    lag 1 (the mode's slow amplitude fluctuation, common to all lags, cancels)."""
    f, z, dt = 2.0, 0.01, 1 / 60
    acc = _sdof_acceleration(f, z, dt, 1_000_000, np.random.default_rng(1))
    k = np.arange(9)
    r = np.array([np.mean(acc[: acc.size - j] * acc[j:]) for j in k])
    g = _acceleration_autocov(f, z, dt, 9)
    # seeds 0-5: at most 0.0065 off; the white part is 0.19 of the lag-0 ratio (1.23), a
    # white part of 4/Δt would make it 1.8, the displacement shape moves lag 8 by 0.04
    assert r / r[1] == pytest.approx(g / g[1], abs=0.012)


def test_windows_start_in_the_stationary_state():
    """The first samples are as large as the later ones (no start-up transient)."""
    x = np.stack(
        [_sdof_acceleration(1.5, 0.002, 1 / 60, 600, np.random.default_rng(s)) for s in range(300)]
    )
    early, late = x[:, :60].var(), x[:, -60:].var()
    assert early == pytest.approx(late, rel=0.2)


@pytest.mark.parametrize("z", [0.005, 0.02])
def test_expected_periodogram_matches_the_generator(z):
    """The generator's mean periodogram is ``(ω/4ζ)`` × the identification's exact expected
    periodogram, white part included, over ±45 % of f (the (f/f_n)⁴ tilt included)."""
    dt, n, f = 1 / 60, 960, 4.4
    x = _sdof_acceleration(f, z, dt, n * 400, np.random.default_rng(0)).reshape(400, n)
    mean_i = (np.abs(np.fft.rfft(x, axis=1)) ** 2).mean(axis=0) * dt / n
    fr = np.fft.rfftfreq(n, dt)
    sl = (fr > 0.55 * f) & (fr < 1.45 * f)
    ratio = mean_i[sl] / ((2 * math.pi * f) / (4 * z) * expected_periodogram(fr[sl], f, z, n, dt))
    # 400 windows: one ordinate average is ±5 % (1σ); the median of ~100 of them ±0.6 %
    assert np.median(ratio) == pytest.approx(1.0, abs=0.03)
    assert np.all(np.abs(ratio - 1) < 0.22)


def test_string_frequencies_match_the_opensees_reference():
    """DESIGN.md: out of plane 1.46834 Hz ... (OpenSees, 100 elements); in plane mode 1 +0.143 %.

    The OpenSees chain carries the lumped-mass discretisation factor
    (2N/nπ) sin(nπ/2N), N = 100 (REFERENCES §1.9); the string here is continuous.
    """
    f = string_frequencies_hz(CABLE, 4)
    n = np.arange(1, 5)
    fd = 200 / (n * math.pi) * np.sin(n * math.pi / 200)
    assert f["out"] * fd == pytest.approx([1.46834, 2.93632, 4.40358, 5.86974], rel=1e-4)
    assert f["in"][0] / f["out"][0] - 1 == pytest.approx(0.00143, abs=0.0001)
    assert f["in"][1] == f["out"][1]  # antisymmetric in-plane modes untouched by sag


def test_irvine_factor_limits():
    assert irvine_symmetric_factor(0.0, 1) == 1.0
    # λ² = 4π² is Irvine's crossover: the first symmetric mode reaches 2 × the string's
    assert irvine_symmetric_factor(4 * math.pi**2, 1) == pytest.approx(2.0, rel=1e-6)


def test_synthetic_windows_shapes_truth_and_seed():
    r = synthetic_windows(CABLE, n_windows=3, axes=("x", "y", "z"), seed=5, n_modes=6)
    assert len(r.windows) == 3 and r.windows[0].shape == (3, 960)
    assert r.axes == ("x", "y", "z") and r.sample_rate_hz == 60.0
    assert r.start_s.tolist() == [0.0, 16.0, 32.0]
    assert r.true_frequencies_hz["z"] == pytest.approx(string_frequencies_hz(CABLE, 6)["out"])
    assert r.true_frequencies_hz["x"] == pytest.approx(r.true_frequencies_hz["y"])
    assert r.true_damping["z"] == pytest.approx([0.005] * 6)
    again = synthetic_windows(CABLE, n_windows=3, axes=("x", "y", "z"), seed=5, n_modes=6)
    assert all(np.array_equal(a, b) for a, b in zip(r.windows, again.windows, strict=True))
    other = synthetic_windows(CABLE, n_windows=3, axes=("x", "y", "z"), seed=6, n_modes=6)
    assert not np.array_equal(r.windows[0], other.windows[0])


def test_in_plane_axes_are_projections_of_one_motion():
    """x and y see the same in-plane modal motion: x/y = −tan θ before noise."""
    r = synthetic_windows(CABLE, n_windows=1, axes=("x", "y"), snr_db=80.0, seed=1)
    x, y = r.windows[0]
    assert np.corrcoef(x, y)[0, 1] == pytest.approx(-1.0, abs=1e-6)
    assert np.std(x) / np.std(y) == pytest.approx(math.tan(CABLE.inclination_rad), rel=1e-3)


def test_snr_sets_the_noise_level():
    clean = synthetic_windows(CABLE, n_windows=2, axes=("z",), snr_db=200.0, seed=2)
    noisy = synthetic_windows(CABLE, n_windows=2, axes=("z",), snr_db=10.0, seed=2)
    sig = np.concatenate([w[0] for w in clean.windows])
    noise = np.concatenate([w[0] for w in noisy.windows]) - sig
    assert 10 * math.log10(sig.var() / noise.var()) == pytest.approx(10.0, abs=0.3)


def test_sensor_shape_weakens_the_low_modes():
    """Mode n's amplitude at 2 m ∝ sin(nπ·2/L0): the fundamental is the weakest (DESIGN.md)."""
    r = synthetic_windows(CABLE, n_windows=40, axes=("z",), snr_db=200.0, n_modes=3, seed=3)
    x = np.stack([w[0] for w in r.windows])
    spec = (np.abs(np.fft.rfft(x, axis=1)) ** 2).mean(axis=0)
    fr = np.fft.rfftfreq(960, 1 / 60)
    power = [spec[np.abs(fr - f) < 0.3].sum() for f in r.true_frequencies_hz["z"]]
    n = np.arange(1, 4)
    expected = np.sin(n * math.pi * 2 / CABLE.L0_m) ** 2 * n  # shape² × ω/ζ (equal ζ)
    # 40 windows: each modal power is known to about ±15 %
    assert np.array(power) / power[0] == pytest.approx(expected / expected[0], rel=0.4)


def test_wind_excitation_and_independent_windows():
    r = synthetic_windows(CABLE, n_windows=2, excitation="wind", contiguous=False, seed=4)
    assert r.start_s[1] - r.start_s[0] > 16.0
    assert kaimal_shape(np.array([0.0]))[0] == 1.0
    assert kaimal_shape(np.array([10.0]))[0] < kaimal_shape(np.array([1.0]))[0]


def test_given_frequencies_and_per_mode_damping():
    f = [1.4, 2.8, 4.2]
    r = synthetic_windows(CABLE, n_modes=3, frequencies_hz=f, damping=[0.001, 0.002, 0.003])
    assert r.true_frequencies_hz["z"].tolist() == f
    assert r.true_damping["y"].tolist() == [0.001, 0.002, 0.003]


def test_modes_above_nyquist_are_dropped():
    r = synthetic_windows(CABLE, n_modes=30, sample_rate_hz=20.0, axes=("z",))
    assert r.true_frequencies_hz["z"].max() < 0.95 * 10.0


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"n_windows": 0}, "n_windows"),
        ({"sample_rate_hz": -1.0}, "sample_rate_hz"),
        ({"duration_s": 0.0}, "duration_s"),
        ({"axes": ("q",)}, "axes"),
        ({"axes": ("z", "z")}, "axes"),
        ({"excitation": "quake"}, "excitation"),
        ({"damping": 0.0}, "damping"),
        ({"damping": [0.01, 0.02, 0.03]}, "damping"),
        ({"frequencies_hz": [1.0, -2.0]}, "frequencies_hz"),
        ({"snr_db": float("nan")}, "snr_db"),
    ],
)
def test_bad_input_names_the_field(kwargs, field):
    with pytest.raises((ModelInputError, ValueError)) as exc:
        synthetic_windows(CABLE, n_modes=2, **kwargs)
    if isinstance(exc.value, ModelInputError):
        assert exc.value.field == field
